"""EuRoC / TUM-VI ``imu0/data.csv``: ``#timestamp [ns]``, ``w_RS_S_x y z`` [rad/s], ``a_RS_S_x y z`` [m/s²].

The axes are the IMU's sensor frame S (the dataset's ``sensor.yaml`` gives ``T_BS``), not necessarily x forward,
y right, z down: they are kept as logged and ``attrs["frame"]`` says so; pass ``to_body=R`` to
:func:`imuvib.io.load_log` for a body frame. Time is the nanosecond stamp made relative to the first row
(``attrs["t0_unix_s"]`` keeps it), in integer arithmetic so no precision is lost.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .generic_csv import header_of, read_mapped
from .streams import frame_attrs

__all__ = ["FORMAT", "sniff", "read"]

FORMAT = "euroc-csv"
_COLUMNS = {**{f"gyro_{a}": f"w_RS_S_{a} [rad s^-1]" for a in "xyz"},
            **{f"acc_{a}": f"a_RS_S_{a} [m s^-2]" for a in "xyz"}}


def sniff(path: Path, head: bytes) -> bool:
    """Whether the first line is the EuRoC IMU header."""
    first = head.split(b"\n", 1)[0]
    return first.startswith(b"#timestamp") and b"w_RS_S_x" in first and b"a_RS_S_x" in first


def read(path, *, fs: float | None = None) -> pd.DataFrame:
    """Read an EuRoC / TUM-VI IMU CSV in its sensor frame (see the module text).

    Parameters
    ----------
    path : str or Path
        The ``imu0/data.csv`` file.
    fs : float, optional
        Nominal rate [Hz] (default: the median rate of the stamps).

    Returns
    -------
    pandas.DataFrame
        The log; ``attrs["format"] = "euroc-csv"``.

    Raises
    ------
    LogFormatError
        For a missing column, an empty value, or stamps that repeat or go back (naming the line).
    """
    path = Path(path)
    names, _ = header_of(path)
    columns = {k: next((n for n in names if n.split(" ")[0] == v.split(" ")[0]), v) for k, v in _COLUMNS.items()}
    time_column = names[0]
    frame = frame_attrs("EuRoC IMU sensor frame S as logged (not rotated: pass to_body=R, e.g. from the "
                        "T_BS of sensor.yaml)", np.eye(3))
    log = read_mapped(path, columns, time_column=time_column, time_unit="ns", units={"gyro": "rad/s", "acc": "m/s^2"},
                      fs=fs, fmt=FORMAT, frame=frame, sensor="EuRoC imu0", t_relative=True)
    with open(path) as fh:
        fh.readline()
        log.attrs["t0_unix_s"] = int(fh.readline().split(",")[0]) * 1e-9
    return log
