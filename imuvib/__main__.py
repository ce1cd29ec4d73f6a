"""``python -m imuvib COMMAND``: the same as the ``imuvib`` command (:mod:`imuvib.cli`)."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
