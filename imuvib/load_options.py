"""``--load-options FILE``: the keyword arguments of :func:`imuvib.io.load_log` from a JSON or YAML file, for the
``report``, ``advise`` and ``scan`` commands alike.

A CSV log that is not in a known layout needs its column mapping, and a log in the sensor's frame a rotation; on the
command line they come from a small file, e.g. (YAML)::

    columns: {gyro_x: wx, gyro_y: wy, gyro_z: wz, acc_x: ax, acc_y: ay, acc_z: az}
    time_column: stamp
    time_unit: ms
    units: {gyro: deg/s, acc: g}

:func:`read` parses the file and checks it against :data:`KEYS` (each key's expected type), so that a typo fails
with the file's name and the key before any log is read; :func:`add_argument` gives the three commands the same
option and help text.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["KEYS", "LoadOptionsError", "read", "add_argument", "merged"]

#: The keys a load-options file may hold (the keyword arguments of :func:`imuvib.io.load_log` that make sense for a
#: whole command) and what each must be.
KEYS = {
    "columns": "a mapping of log column → the file's column name",
    "time_column": "the name of the file's time column",
    "time_unit": "the time column's unit (s, ms, us, ns)",
    "units": "a mapping of sensor or column → unit",
    "stream": "the IMU stream to read (a value of imuvib.io.list_streams's stream column)",
    "to_body": '"gravity" or a 3×3 rotation matrix (v_body = to_body @ v_file)',
    "fs": "the sample rate [Hz], for a file without a time column",
    "duration": "the record length [s], for a file without a time column",
}

_MAPPINGS = ("columns", "units")
_STRINGS = ("time_column", "time_unit", "stream")
_NUMBERS = ("fs", "duration")


class LoadOptionsError(ValueError):
    """A load-options file that cannot be read or holds a key or value :func:`imuvib.io.load_log` does not take;
    the message names the file and the key."""


def _check(path: Path, key: str, value) -> None:
    def bad(why: str):
        raise LoadOptionsError(f"{path}: load option {key!r} {why} (expected {KEYS[key]})")

    if key in _MAPPINGS:
        if not isinstance(value, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in value.items()):
            bad(f"must map names to names, got {value!r}")
    elif key in _STRINGS:
        if not isinstance(value, str) or not value:
            bad(f"must be a non-empty string, got {value!r}")
    elif key in _NUMBERS:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            bad(f"must be a positive number, got {value!r}")
    elif key == "to_body":
        if isinstance(value, str):
            if value != "gravity":
                bad(f"must be \"gravity\" or a matrix, got {value!r}")
        elif not (isinstance(value, list) and len(value) == 3 and all(
                isinstance(row, list) and len(row) == 3 and all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) for x in row) for row in value)):
            bad(f"must be \"gravity\" or a 3×3 list of numbers, got {value!r}")


def read(path) -> dict:
    """The keyword arguments of :func:`imuvib.io.load_log` held by a JSON (``.json``) or YAML file.

    Parameters
    ----------
    path : str or Path
        The file; a suffix other than ``.json`` is read as YAML (JSON is YAML too).

    Returns
    -------
    dict
        Key → value, every key one of :data:`KEYS` and every value of its type (``to_body`` a list of lists or
        ``"gravity"``).

    Raises
    ------
    LoadOptionsError
        If the file is missing, does not parse, is not a mapping, or holds an unknown key or a value of the wrong
        type; the message names the file and the key.
    """
    import yaml

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise LoadOptionsError(f"{path}: cannot read the load-options file ({e.strerror or e})") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as e:
        kind = "JSON" if path.suffix.lower() == ".json" else "YAML"
        raise LoadOptionsError(f"{path}: not valid {kind}: {str(e).splitlines()[0]}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise LoadOptionsError(f"{path}: a load-options file holds a mapping of load_log keywords, got "
                               f"{type(data).__name__}")
    for key, value in data.items():
        if key not in KEYS:
            raise LoadOptionsError(f"{path}: unknown load option {key!r}: the keys are {', '.join(KEYS)}")
        _check(path, key, value)
    return dict(data)


def merged(options: dict | None, **given) -> dict:
    """``options`` with the command's own flags (``given``, None = not given) over them, e.g. ``--to-body``."""
    return {**(options or {}), **{k: v for k, v in given.items() if v is not None}}


def add_argument(parser) -> None:
    """Add ``--load-options FILE`` to an ``argparse`` parser (the same for every command)."""
    parser.add_argument("--load-options", metavar="FILE", default=None,
                        help="JSON or YAML file of imuvib.io.load_log keyword arguments (" + ", ".join(KEYS) +
                             "), e.g. the column mapping of a CSV")
