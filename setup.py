"""Build hook: a wheel carries the book's sources (``_config.yml``, ``_toc.yml``, ``book/``, ``notebooks/`` and the
vendored offline scripts in ``_assets/vendor`` when built) as package data in ``imuvib/_bookfiles``, so that
``imuvib report`` works from any folder without a checkout (:mod:`imuvib.resources`). Editable installs use the
checkout itself. Everything else is in pyproject.toml."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
BOOK_FILES = ("_config.yml", "_toc.yml", "book", "notebooks", "_assets/vendor")


class BuildWithBook(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        dest = Path(self.build_lib) / "imuvib" / "_bookfiles"
        for name in BOOK_FILES:
            src = HERE / name
            if src.is_dir():
                shutil.copytree(src, dest / name, dirs_exist_ok=True,
                                ignore=shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__"))
            elif src.is_file():
                (dest / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dest / name)


setup(cmdclass={"build_py": BuildWithBook})
