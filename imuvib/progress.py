"""Progress bars for long operations: a tqdm bar on a terminal, silence in a notebook or off a terminal.

Every operation that can take more than a few seconds on a big log (loading, the Allan deviation of a long log,
``report`` per chapter, ``scan`` per log) wraps its steps in :func:`progress`. The bar is drawn on standard
error only when standard error is an interactive terminal and the code is not running inside a Jupyter kernel
(where a text bar would be written into the saved notebook). ``IMUVIB_PROGRESS=1`` forces bars on (``0`` forces
them off), e.g. for a CI log.

Example::

    from imuvib.progress import progress
    with progress(total=n_chunks, desc="Allan deviation", unit="chunk") as bar:
        for chunk in chunks:
            ...
            bar.update()

    for path in progress(paths, desc="scan", unit="log"):
        ...
"""

from __future__ import annotations

import os
import sys
from typing import Iterable

__all__ = ["progress", "enabled", "NullBar"]

#: Environment variable that forces bars on ("1") or off ("0").
ENV = "IMUVIB_PROGRESS"


def _in_notebook() -> bool:
    """Whether the code runs in a Jupyter (IPython) kernel."""
    ipy = sys.modules.get("IPython")
    if ipy is None:
        return False
    try:
        shell = ipy.get_ipython()
    except Exception:  # pragma: no cover - IPython half-imported
        return False
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


def enabled(stream=None) -> bool:
    """Whether a bar would be shown on ``stream`` (default standard error).

    Parameters
    ----------
    stream : file-like, optional
        The stream the bar would be drawn on.

    Returns
    -------
    bool
        ``IMUVIB_PROGRESS`` if set to 0/1; otherwise True on an interactive terminal outside a Jupyter kernel.
    """
    forced = os.environ.get(ENV, "").strip()
    if forced in ("0", "1"):
        return forced == "1"
    stream = sys.stderr if stream is None else stream
    try:
        tty = bool(stream.isatty())
    except (AttributeError, ValueError):
        tty = False
    return tty and not _in_notebook()


class NullBar:
    """A stand-in for a tqdm bar that shows nothing (same ``update``/``set_postfix_str``/``close`` calls)."""

    def __init__(self, iterable: Iterable | None = None, **_):
        self._iterable = iterable
        self.n = 0

    def __iter__(self):
        return iter(self._iterable if self._iterable is not None else ())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def update(self, n: float = 1) -> None:
        """Count ``n`` more steps (nothing shown)."""
        self.n += n

    def set_description(self, desc: str | None = None, refresh: bool = True) -> None:
        """Ignored."""

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        """Ignored."""

    def close(self) -> None:
        """Nothing to close."""


def progress(iterable: Iterable | None = None, *, total: float | None = None, desc: str | None = None,
             unit: str = "it", leave: bool = False, show: bool | None = None, **kwargs):
    """A progress bar over ``iterable`` (or a manual one with ``total`` steps).

    Parameters
    ----------
    iterable : iterable, optional
        Items to iterate over; omit it for a manual bar driven by ``update(n)``.
    total : float, optional
        Number of steps (taken from ``len(iterable)`` when possible).
    desc : str, optional
        Label in front of the bar.
    unit : str
        Name of one step.
    leave : bool
        Keep the finished bar on screen (default: erase it).
    show : bool, optional
        Force the bar on or off; default :func:`enabled`.
    **kwargs
        Passed to :class:`tqdm.tqdm`.

    Returns
    -------
    tqdm.tqdm or NullBar
        Usable as an iterator and as a context manager.
    """
    if show is None:
        show = enabled()
    if not show:
        return NullBar(iterable)
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=leave, file=sys.stderr, dynamic_ncols=True,
                **kwargs)
