"""One reader per log file format; :func:`imuvib.io.load_log` picks the reader from the file's content.

Each format module has ``FORMAT`` (the name written to ``attrs["format"]``), ``sniff(path, head) -> bool`` (whether
the file is of that format, from its path and its first :data:`HEAD_BYTES` bytes), and
``read(path, **options) -> DataFrame`` (the log, see :mod:`imuvib.schema`). A module may also have
``list_streams(path) -> DataFrame`` when its files hold several IMU streams. :data:`READERS` lists the modules in
the order they are tried; the first whose ``sniff`` says yes reads the file.
"""

from __future__ import annotations

from types import ModuleType

from . import (acquisition_csv, adis_eval_csv, ardupilot_dataflash, betaflight_blackbox, euroc_csv, generic_csv, mcap,
               parquet, project_csv, px4_ulog, ros1_bag, ros2_bag)

__all__ = ["READERS", "HEAD_BYTES", "reader_for", "by_name"]

#: Bytes of the file's head given to each ``sniff``.
HEAD_BYTES = 64 * 1024

#: The format modules, in the order they are tried. Magic lines and binary signatures first (the project's CSV,
#: Parquet, the acquisition CSV, flight-controller and robot logs), then the CSVs recognised by their column header
#: (EuRoC, the evaluation software), and last any other delimited text (:mod:`generic_csv`, which needs the
#: caller's column mapping).
#:
#: :meta hide-value:
READERS: list[ModuleType] = [project_csv, parquet, acquisition_csv, px4_ulog, ardupilot_dataflash, ros1_bag, ros2_bag,
                             mcap, betaflight_blackbox, euroc_csv, adis_eval_csv, generic_csv]


def by_name(name: str) -> ModuleType:
    """The format module whose ``FORMAT`` is ``name``; ValueError naming the known ones otherwise."""
    for module in READERS:
        if module.FORMAT == name:
            return module
    raise ValueError(f"unknown log format {name!r}; known: {', '.join(m.FORMAT for m in READERS)}")


def reader_for(path, head: bytes) -> ModuleType | None:
    """The first format module of :data:`READERS` that recognises the file, or None."""
    for module in READERS:
        if module.sniff(path, head):
            return module
    return None
