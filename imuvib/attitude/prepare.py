"""Input handling of the mechanization: log checks, calibration, filters, alignment and the accelerometer attitude.

:func:`prepare` turns a log into a :class:`Prepared` record, the common input of the loop engines
(:mod:`imuvib.attitude.loop`, :mod:`imuvib.attitude.batch`) and of :func:`imuvib.attitude.mechanize`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .. import quaternion as quat
from ..conventions import ACC, GYRO
from ..earth import earth_rate_ned, normal_gravity
from .alignment import align_window, coarse_alignment
from .lowpass import moving_average

__all__ = ["OFFSET_MAX", "ACC_AVERAGE", "FILTER_PAD", "INTEGRATIONS", "log_arrays",
           "calibrate", "apply_filter", "Prepared", "prepare"]

#: Largest relative departure of the initial specific-force norm from g that is removed as an offset.
OFFSET_MAX = 0.05
#: Length of the accelerometer attitude's short moving average [s].
ACC_AVERAGE = 0.05
#: Steady-state start of the filters: seconds of initial mean put in front of the signal.
FILTER_PAD = 2.0
#: The gyro increment rules.
INTEGRATIONS = ("rectangular", "trapezoidal")


def log_arrays(log) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time [s], gyro [rad/s] and accelerometer [m/s²] arrays of a log, checked.

    Parameters
    ----------
    log : DataFrame
        Index ``t`` [s] strictly increasing; columns ``gyro_*``, ``acc_*`` finite.

    Returns
    -------
    t : ndarray, shape (N,)
    gyro, acc : ndarray, shape (N, 3)

    Raises
    ------
    ValueError
        If ``log`` is not a DataFrame, lacks columns, has fewer than 2 samples, a bad time index or a non-finite
        sample (the message names the column, row and time).
    """
    if not isinstance(log, pd.DataFrame):
        raise ValueError(f"log must be a pandas DataFrame indexed by time, got {type(log).__name__}")
    missing = [c for c in GYRO + ACC if c not in log.columns]
    if missing:
        raise ValueError(f"log is missing column(s) {', '.join(missing)}")
    if len(log) < 2:
        raise ValueError(f"log needs at least 2 samples, got {len(log)}")
    t = np.asarray(log.index, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("log time index contains NaN or infinite values")
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise ValueError(f"log time index must be strictly increasing (row {i}, t={t[i]!r})")
    out = []
    for cols in (GYRO, ACC):
        x = np.column_stack([log[c].to_numpy(dtype=float) for c in cols])  # (faster than log[cols])
        bad = ~np.isfinite(x)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ValueError(f"log column {cols[j]!r} has a NaN or infinite value at row {i} (t={t[i]!r})")
        out.append(x)
    return t, out[0], out[1]


def calibrate(gyro: np.ndarray, acc: np.ndarray, calibration) -> tuple[np.ndarray, np.ndarray]:
    """Apply ``x ← M (x − b)`` per sensor.

    Parameters
    ----------
    gyro, acc : ndarray, shape (N, 3)
        Angular rate [rad/s] and specific force [m/s²].
    calibration : dict or None
        Optional keys ``"gyro"``, ``"acc"`` (3×3 matrices) and ``"gyro_bias"``, ``"acc_bias"`` (3-vectors, SI).

    Returns
    -------
    gyro, acc : ndarray, shape (N, 3)

    Raises
    ------
    ValueError
        For an unknown key or a matrix/vector of the wrong shape or with non-finite entries.
    """
    if calibration is None:
        return gyro, acc
    if not isinstance(calibration, dict):
        raise ValueError("calibration must be a dict with optional keys 'gyro', 'acc' (3×3 matrices) and "
                         "'gyro_bias', 'acc_bias' (3-vectors)")
    unknown = set(calibration) - {"gyro", "acc", "gyro_bias", "acc_bias"}
    if unknown:
        raise ValueError(f"unknown calibration key(s) {sorted(unknown)}; allowed: gyro, acc, gyro_bias, acc_bias")
    res = []
    for name, x in (("gyro", gyro), ("acc", acc)):
        m = np.asarray(calibration.get(name, np.eye(3)), dtype=float)
        b = np.asarray(calibration.get(name + "_bias", np.zeros(3)), dtype=float)
        if m.shape != (3, 3) or not np.all(np.isfinite(m)):
            raise ValueError(f"calibration[{name!r}] must be a finite 3×3 matrix, got shape {m.shape}")
        if b.shape != (3,) or not np.all(np.isfinite(b)):
            raise ValueError(f"calibration[{name + '_bias'!r}] must be a finite 3-vector, got shape {b.shape}")
        res.append((x - b) @ m.T)
    return res[0], res[1]


def apply_filter(filt, x: np.ndarray, fs: float) -> np.ndarray:
    """Apply ``filt.apply(x, axis=0)`` started in steady state on the initial mean (see :data:`FILTER_PAD`).

    Parameters
    ----------
    filt : object with ``apply(x, axis=0)`` or None
        The filter (None: ``x`` unchanged).
    x : ndarray, shape (N, 3)
        Samples.
    fs : float
        Sample rate [Hz].

    Returns
    -------
    ndarray, shape (N, 3)

    Raises
    ------
    ValueError
        If ``filt`` has no ``apply`` method or changes the signal's shape.
    """
    if filt is None:
        return x
    if not hasattr(filt, "apply"):
        raise ValueError(f"filters must have an .apply(x, axis=0) method, got {type(filt).__name__}")
    n_pad = int(round(FILTER_PAD * fs))
    head = x[: max(1, int(round(0.25 * fs)))].mean(axis=0)
    xp = np.concatenate([np.tile(head, (n_pad, 1)), x])
    y = np.asarray(filt.apply(xp, axis=0), dtype=float)
    if y.shape != xp.shape:
        raise ValueError(f"filter {getattr(filt, 'name', filt)!r} changed the signal shape {xp.shape} -> {y.shape}")
    return y[n_pad:]


@dataclass
class Prepared:
    """A log made ready for the mechanization (SI units, body frame, N-frame NED).

    ``acc`` is the accelerometer signal after the initial offset removal and without averaging (the N-frame error
    uses it); ``acc_angles`` the accelerometer roll and pitch ``(N, 2)`` [rad]; ``q0`` the initial attitude;
    ``n_align`` the samples of the initial rest; ``g`` the normal gravity [m/s²]; ``w_ie`` the Earth rate in the
    N-frame [rad/s]; ``extra`` the initial roll, pitch and yaw [rad].
    """

    t: np.ndarray
    dt: np.ndarray
    fs: float
    gyro: np.ndarray
    acc: np.ndarray
    acc_angles: np.ndarray
    q0: np.ndarray
    n_align: int
    g: float
    w_ie: np.ndarray
    integration: str
    extra: dict = field(default_factory=dict)


def prepare(log, integration: str = "trapezoidal", latitude_deg: float = 50.08, height_m: float = 0.0,
            heading_rad: float = 0.0, gyro_filter=None, acc_filter=None, calibration=None) -> Prepared:
    """Steps 1, 2 and 4 of :func:`imuvib.attitude.mechanize`: checks, calibration, filters, coarse alignment and
    the accelerometer attitude.

    Parameters
    ----------
    log : DataFrame
        See :func:`log_arrays`; ``attrs['fs']`` [Hz] if known (else the median sample period is used).
    integration : {"rectangular", "trapezoidal"}
        Gyro increment rule (kept in the record).
    latitude_deg, height_m : float
        Site latitude [°] and height [m] (Earth rate, normal gravity).
    heading_rad : float
        Initial yaw [rad].
    gyro_filter, acc_filter : object with ``apply(x, axis=0)``, optional
        Filters (see :func:`apply_filter`).
    calibration : dict, optional
        See :func:`calibrate`.

    Returns
    -------
    Prepared

    Raises
    ------
    ValueError
        For a bad log, rule, heading, filter, calibration, or a zero initial specific force.
    """
    if integration not in INTEGRATIONS:
        raise ValueError(f"integration must be 'rectangular' or 'trapezoidal', got {integration!r}")
    if not np.isfinite(heading_rad):
        raise ValueError(f"heading_rad must be finite, got {heading_rad!r}")
    t, gyro, acc = log_arrays(log)
    dt = np.diff(t)
    fs = float(log.attrs.get("fs") or 1.0 / np.median(dt))
    gyro, acc = calibrate(gyro, acc, calibration)
    gyro = apply_filter(gyro_filter, gyro, fs)
    acc = apply_filter(acc_filter, acc, fs)
    g = normal_gravity(latitude_deg, height_m)
    n_align = align_window(gyro, fs)
    f0 = acc[:n_align].mean(axis=0)
    if np.linalg.norm(f0) < 1e-6 * g:
        raise ValueError("the initial specific force is zero: cannot align (is the accelerometer in m/s²?)")
    roll0, pitch0 = coarse_alignment(f0)
    q0 = quat.from_euler(roll0, pitch0, float(heading_rad))
    acc = acc - _initial_offset(f0, g)
    facc = moving_average(acc, max(1, int(round(ACC_AVERAGE * fs))))
    acc_roll, acc_pitch = coarse_alignment(facc)
    return Prepared(t=t, dt=dt, fs=fs, gyro=gyro, acc=acc, acc_angles=np.column_stack([acc_roll, acc_pitch]),
                    q0=q0, n_align=n_align, g=g, w_ie=earth_rate_ned(latitude_deg), integration=integration,
                    extra=dict(roll0=roll0, pitch0=pitch0, yaw0=float(heading_rad)))


def _initial_offset(f0: np.ndarray, g: float) -> np.ndarray:
    """The departure of the mean initial specific force from normal gravity, along its direction; zero unless
    plausible (within :data:`OFFSET_MAX` of g), i.e. unless the initial window really is at rest."""
    ratio = np.linalg.norm(f0) / g
    return f0 * (1.0 - 1.0 / ratio) if abs(ratio - 1.0) < OFFSET_MAX else np.zeros(3)
