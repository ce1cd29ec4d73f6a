"""Where the project's files are: the book's sources (a checkout, or the copy inside an installed package), the
cache of generated data sets, and the real recordings used for development.

In a checkout the book's sources are the repository's ``_config.yml``, ``_toc.yml``, ``book/``, ``notebooks/`` and
``_assets/``; an installed package (``pip install .``) carries a copy of them as package data in
``imuvib/_bookfiles/`` (see ``setup.py``). The functions below return the one that is there, so ``imuvib report``
works from any folder.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["book_root", "in_checkout", "cache_root", "shared_data"]

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parent
#: Name of the folder, inside the installed package, that holds the book's sources.
BOOKFILES = "_bookfiles"


def in_checkout() -> bool:
    """Whether the package runs from a source checkout (its parent folder holds the book's ``_toc.yml``)."""
    return (_CHECKOUT / "_toc.yml").is_file() and (_CHECKOUT / "notebooks").is_dir()


def book_root() -> Path:
    """The folder with ``_config.yml``, ``_toc.yml``, ``book/``, ``notebooks/`` and (once built) ``_assets/``.

    Raises
    ------
    FileNotFoundError
        If neither a checkout nor the installed package data has them.
    """
    if in_checkout():
        return _CHECKOUT
    packaged = _PACKAGE / BOOKFILES
    if (packaged / "_toc.yml").is_file():
        return packaged
    raise FileNotFoundError("the book's sources are missing: neither a checkout around the package nor "
                            f"{packaged} (reinstall imuvib from a built wheel or a checkout)")


def cache_root() -> Path:
    """Folder for generated files: ``data/cache`` in a checkout, else the user cache (``$XDG_CACHE_HOME/imuvib`` or
    ``~/.cache/imuvib``)."""
    if in_checkout():
        return _CHECKOUT / "data" / "cache"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "imuvib"


def shared_data() -> Path:
    """The folder of real recordings for development (``$IMUVIB_SHARED_DATA``, else ``../shared/data`` beside the
    checkout). It may not exist: callers skip what needs it."""
    env = os.environ.get("IMUVIB_SHARED_DATA")
    return Path(env) if env else _CHECKOUT.parent / "shared" / "data"
