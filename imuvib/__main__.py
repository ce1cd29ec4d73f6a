"""``python -m imuvib COMMAND``: ``report`` (re-run the book on a new log), ``simulate`` (write the data sets), ``scan`` (summarise a folder of logs)."""

import sys


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    commands = {"report": "imuvib.report", "simulate": "imuvib.simulate", "scan": "imuvib.scan"}
    if not argv or argv[0] not in commands:
        print("usage: python -m imuvib {report,simulate,scan} ...  (see python -m imuvib COMMAND --help)", file=sys.stderr)
        return 2
    import importlib

    return importlib.import_module(commands[argv[0]]).main(argv[1:])


if __name__ == "__main__":
    raise SystemExit(main())
