"""Reading and writing logs: one entry point for every file format.

A **log** is a :class:`pandas.DataFrame` indexed by time ``t`` [s], with ``gyro_x gyro_y gyro_z`` [rad/s] and
``acc_x acc_y acc_z`` [m/s²] in the body frame (x forward, y right, z down) and the optional columns of
:data:`imuvib.conventions.UNITS`; ``attrs`` hold at least ``fs`` [Hz], ``sensor``, ``source``, ``description``
and ``format``. The representation and its checks are in :mod:`imuvib.schema`.

File formats read by :func:`load_log` (one module each in :mod:`imuvib.formats`, recognised from the content):

(a) **the project's CSV** (written by :func:`save_log`), :mod:`imuvib.formats.project_csv`;
(b) **a CSV written by the ADIS16405 evaluation software**, :mod:`imuvib.formats.adis_eval_csv` (no time column:
    pass ``fs=`` or ``duration=``);
(c) **the acquisition script's CSV**, :mod:`imuvib.formats.acquisition_csv`;
(d) **the project's Parquet log** (written by :func:`save_log` for a ``.parquet`` path, and by the acquisition
    script with ``--format parquet``), :mod:`imuvib.formats.parquet`, readable in row groups;
(e) **PX4 ULog** (:mod:`~imuvib.formats.px4_ulog`), **ArduPilot DataFlash** (:mod:`~imuvib.formats.ardupilot_dataflash`),
    **ROS 1 / ROS 2 bags and MCAP** (:mod:`~imuvib.formats.ros_bags`), **Betaflight blackbox**
    (:mod:`~imuvib.formats.betaflight_blackbox`, own MIT decoder), **EuRoC CSV** (:mod:`~imuvib.formats.euroc_csv`)
    and **any CSV given a column mapping** (:mod:`~imuvib.formats.generic_csv`).

A flight log may hold several IMU streams: :func:`list_streams` lists them and ``load_log(path, stream=...)`` picks
one; ``attrs`` then also hold ``stream``, ``kind`` (raw/filtered), ``params``, ``jitter`` and ``frame``, and motor
speed / throttle come as ``rpm_1`` … [rev/min] and ``throttle`` [0–1] on the IMU time base. :func:`check_rate`
says whether the logged rate shows the vibration.

Malformed input raises :class:`LogFormatError`, naming the file and the line or column. Rows are never dropped
silently; gaps in time (a step over 1.5 sample periods) are listed in ``attrs["gaps"]`` and reported by a warning.
A flight log's dropouts of 1 to 3 samples are filled when it is read (linear interpolation,
:func:`imuvib.schema.fill_dropouts`, counted in ``attrs["filled"]``), so an overloaded loop that skips a frame now
and then does not cut the log into pieces; a companion sensor put onto the stream's time base keeps its own rate
in ``attrs["rates"]`` (the spectra analyse it there, :func:`imuvib.spectra.sensor_runs`) and its gaps are gaps of
the log; ``attrs["range"]`` holds the measuring range the log states, where it states one. ``attrs["mounting"]``
says where gravity points at the log's first rest (:mod:`imuvib.mounting`); a log far from z down is reported and
can be levelled with ``to_body="gravity"``.

A damaged binary flight log gives either a log (what the damage touched left out, one warning saying what was
lost, the counts in ``attrs["damage"]``: :mod:`imuvib.formats.sanity`) or a :class:`LogFormatError` — never
another exception.
"""

from __future__ import annotations

import copy
import inspect
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from . import formats
from .conventions import ACC, BODY_FRAME, COLUMNS, GYRO, MAG, NULLABLE, REF, REQUIRED, UNITS
from .formats.streams import stream_table
from .mounting import REST_WINDOW_S, levelling_rotation, mounting
from .ratecheck import check_rate
from .formats.project_csv import MAGIC
from .schema import GAP_FACTOR, LogFormatError, find_gaps, make_log, validate_log

__all__ = ["load_log", "save_log", "list_streams", "check_rate", "rotate_log", "LogFormatError", "validate_log", "find_gaps", "make_log",
           "GYRO", "ACC", "MAG", "REF", "REQUIRED", "UNITS", "COLUMNS", "NULLABLE", "MAGIC", "GAP_FACTOR"]


def save_log(df: pd.DataFrame, path) -> Path:
    """Write ``df`` as the project's CSV, or as Parquet when ``path`` ends in ``.parquet``; return the path.

    CSV values are written in their shortest exact representation and Parquet stores the doubles themselves, so
    ``load_log(save_log(df, p))`` gives back the same values and attrs either way (Parquet keeps the attrs in the
    file's metadata). The output is deterministic (same frame → same bytes).

    Parameters
    ----------
    df : pandas.DataFrame
        A log (see :mod:`imuvib.schema`).
    path : str or Path
        The file to write (replaced atomically).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    LogFormatError
        If ``df`` is not a valid log.
    """
    if Path(path).suffix.lower() == ".parquet":
        return formats.parquet.write(df, path)
    return formats.project_csv.write(df, path)


def load_log(path, *, stream: str | None = None, fs: float | None = None, duration: float | None = None,
             to_body=None, **options) -> pd.DataFrame:
    """Read a log file in any format of :mod:`imuvib.formats`, recognised from the file's content.

    Parameters
    ----------
    path : str or Path
        The file (a ROS 2 bag may be its directory).
    stream : str, optional
        Which IMU stream of the file to read (a value of :func:`list_streams`'s ``stream`` column); default the
        file's default stream.
    fs : float, optional
        Sample rate [Hz]: for files without a time column, or the nominal rate to record in ``attrs["fs"]``.
    duration : float, optional
        Length [s] of a file without a time column (instead of ``fs``).
    to_body : array_like, shape (3, 3), or ``"gravity"``, optional
        Rotation applied to the vector columns after reading, ``v_body = to_body @ v_file`` (e.g. the EuRoC sensor
        frame to a body frame); ``"gravity"``: level the frame from the log's first rest (roll and pitch only, the
        heading of x kept; :func:`imuvib.mounting.levelling_rotation`). ``attrs["frame"]`` records the rotation.
        Without it, a log whose specific force at its first rest is more than 30° from body −z (an IMU upside down,
        on its side, in a sensor frame) loads with a warning naming ``to_body=``; ``attrs["mounting"]`` holds what
        was found at rest (:func:`imuvib.mounting.mounting`, None when the log never rests).
    **options
        Passed to the format's reader: e.g. ``fs`` [Hz] and ``duration`` [s] for files without a time column (the
        evaluation software's CSV; for the project's CSV ``fs``, if given, must agree with the file), ``keep_stale``
        and ``mounting`` for acquisition logs. An option the file's reader does not take raises TypeError.

    Returns
    -------
    pandas.DataFrame
        The log; ``attrs['format']`` names the format read.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    LogFormatError
        Naming the file and the line or column at fault, or saying that no format recognises the file.
    TypeError
        For an option the format's reader does not take.
    """
    path = Path(path)
    reader = _reader(path)
    options = {k: v for k, v in dict(options, stream=stream, fs=fs, duration=duration).items() if v is not None}
    accepted = inspect.signature(reader.read).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in accepted.values()):
        unknown = [k for k in options if k not in accepted]
        if unknown:
            raise TypeError(f"load_log: option(s) {', '.join(unknown)} do not apply to {reader.FORMAT} files "
                            f"({path})")
    try:
        log = reader.read(path, **options)
    except (LogFormatError, FileNotFoundError, ImportError, TypeError):
        raise
    except Exception as e:  # noqa: BLE001 - a damaged file must not surface as a library's own exception
        raise LogFormatError(f"{path}: not a readable {reader.FORMAT} file ({type(e).__name__}: {e})") from None
    return _to_body(log, to_body, path)


def _to_body(log: pd.DataFrame, to_body, path: Path) -> pd.DataFrame:
    """Apply ``to_body`` (a rotation, ``"gravity"`` or None), record the mounting found at rest, warn if odd."""
    if isinstance(to_body, str):
        if to_body != "gravity":
            raise ValueError(f"to_body must be a 3x3 rotation matrix or 'gravity', got {to_body!r}")
        found = mounting(log)
        if found is None:
            raise LogFormatError(f"{path}: to_body='gravity' needs a rest (a {REST_WINDOW_S:g} s window with the "
                                 "angular rate and the specific force steady) to level from, and the log never "
                                 "rests; pass to_body=R (3x3) instead")
        log = rotate_log(log, levelling_rotation(found["specific_force"]))
        log.attrs["frame"]["levelled"] = {"from": "gravity at the first rest", "rest_s": found["rest_s"],
                                          "specific_force_before": found["specific_force"],
                                          "angle_from_down_deg_before": found["angle_from_down_deg"]}
    elif to_body is not None:
        log = rotate_log(log, to_body)
    found = mounting(log)
    log.attrs["mounting"] = found
    if found is not None and found["odd"]:
        f = found["specific_force"]
        axis = "xyz"[int(np.argmax(np.abs(f)))]
        sign = "-" if f["xyz".index(axis)] < 0 else "+"
        warnings.warn(f"{path}: at rest (t = {found['rest_s'][0]:.3g}–{found['rest_s'][1]:.3g} s) the specific "
                      f"force is ({f[0]:.2f}, {f[1]:.2f}, {f[2]:.2f}) m/s², {found['angle_from_down_deg']:.0f}° from "
                      f"body -z (it points along {sign}{axis}; level and upright it points along -z): the IMU is mounted upside down, "
                      "on its side or logged in another frame than x forward, y right, z down; pass "
                      "to_body='gravity' to level it from this rest, or to_body=R (a 3x3 rotation) for a known "
                      "mounting", stacklevel=3)
    return log


def _reader(path: Path):
    """The format module that recognises ``path`` (a file, or a ROS 2 bag directory)."""
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such log file")
    if path.is_dir():
        head = b""
    else:
        with open(path, "rb") as fh:
            head = fh.read(formats.HEAD_BYTES)
        if not head.strip():
            raise LogFormatError(f"{path}: empty file")
    reader = formats.reader_for(path, head)
    if reader is None:
        known = ", ".join(m.FORMAT for m in formats.READERS)
        raise LogFormatError(f"{path}: not a recognised log: no format recognises its content (known: {known}); "
                             "a CSV of the ADIS16405 evaluation software needs a header naming the registers "
                             "(XGYRO, XACCL, ...)")
    return reader


def list_streams(path) -> pd.DataFrame:
    """Every IMU stream in a log file, one row each.

    Parameters
    ----------
    path : str or Path
        The log file (any format of :func:`load_log`).

    Returns
    -------
    pandas.DataFrame
        Columns ``stream`` (the value for ``load_log(path, stream=...)``), ``kind`` (``"raw"``: before the flight
        controller's filters, ``"filtered"``: after them), ``rate_hz`` [Hz], ``samples``, ``duration_s`` [s] and
        ``default`` (bool: the stream :func:`load_log` reads without ``stream=``: the highest-rate raw stream, or
        the highest-rate stream when none is raw). A format with one stream per file gives one row.

    Raises
    ------
    FileNotFoundError, LogFormatError
        As :func:`load_log`.
    """
    path = Path(path)
    reader = _reader(path)
    if hasattr(reader, "list_streams"):
        return reader.list_streams(path)
    if "duration" in inspect.signature(reader.read).parameters:
        return stream_table([dict(stream=reader.FORMAT, kind="raw", rate_hz=float("nan"), samples=0,
                                  duration_s=float("nan"))])
    log = reader.read(path)
    t = np.asarray(log.index, float)
    return stream_table([dict(stream=log.attrs.get("stream", reader.FORMAT), kind=log.attrs.get("kind", "raw"),
                              rate_hz=float(log.attrs["fs"]), samples=len(log), duration_s=float(t[-1] - t[0]))])


def rotate_log(log: pd.DataFrame, rotation) -> pd.DataFrame:
    """The log with its vector columns turned into another frame: ``v_new = rotation @ v``.

    Parameters
    ----------
    log : pandas.DataFrame
        A log.
    rotation : array_like, shape (3, 3)
        A proper rotation matrix (orthonormal, determinant +1), e.g. sensor to body.

    Returns
    -------
    pandas.DataFrame
        A copy; ``attrs["frame"]["rotation"]`` composes ``rotation`` with what the reader applied.

    Raises
    ------
    ValueError
        If ``rotation`` is not a 3×3 rotation matrix.
    """
    R = np.asarray(rotation, float)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"to_body must be a 3x3 rotation matrix (orthonormal, det +1), got {R.tolist()}")
    out = log.copy()
    out.attrs = copy.deepcopy(log.attrs)
    for cols in (GYRO, ACC, MAG):
        if all(c in out.columns for c in cols):
            out[cols] = out[cols].to_numpy(float) @ R.T
    frame = dict(out.attrs.get("frame") or {"logged": "as read", "rotation": np.eye(3).tolist()})
    frame["rotation"] = (R @ np.asarray(frame.get("rotation", np.eye(3)), float)).tolist()
    frame["to_body"] = R.tolist()
    frame["body"] = BODY_FRAME
    out.attrs["frame"] = frame
    return out
