"""How the IMU is mounted, from gravity: the first rest of a log, the tilt of its specific force from body −z, and
the rotation that levels it.

At rest the specific force in the body frame (x forward, y right, z down) of a level vehicle is (0, 0, −g). A log
whose specific force at rest is far from −z was logged in another frame (an IMU mounted upside down, on its side, a
sensor frame such as EuRoC's, REP-103 axes taken as FRD). :func:`first_rest` finds where the log rests,
:func:`mounting` reports the tilt there, and :func:`levelling_rotation` gives the rotation that turns the specific
force at rest into −z by roll and pitch only (the x axis keeps its heading).

**Rest** is a window of :data:`REST_WINDOW_S` s (at least :data:`REST_MIN_SAMPLES` samples) within one contiguous
run where the mean angular rate is below :data:`REST_GYRO` and the norm of the mean specific force is within
:data:`REST_G_TOL` of g, and the mean specific force moves less than :data:`REST_G_TOL` between the window's two
halves. Means, not deviations, are tested, so a vehicle with its motors idling on the ground (vibration of several
m/s²) still rests.
"""

from __future__ import annotations

import math

import numpy as np

from .conventions import ACC, G0 as G, GYRO
from .rotations import euler_to_dcm

__all__ = ["REST_WINDOW_S", "REST_MIN_SAMPLES", "REST_GYRO", "REST_G_TOL", "MOUNT_WARN_DEG", "first_rest",
           "mounting", "levelling_rotation"]

#: Length of a rest window [s].
REST_WINDOW_S = 1.0
#: Fewest samples in a rest window (at low rates the window is longer).
REST_MIN_SAMPLES = 8
#: Largest mean angular rate at rest [rad/s] (5 °/s).
REST_GYRO = math.radians(5.0)
#: Largest distance of the norm of the mean specific force from g, and its drift within the window [m/s²].
REST_G_TOL = 0.1 * G
#: A specific force at rest more than this far [°] from body −z is reported as an odd mounting.
MOUNT_WARN_DEG = 30.0


def first_rest(log) -> tuple[int, int] | None:
    """Row positions ``(start, stop)`` of the first rest window of a log, or None when it never rests.

    Parameters
    ----------
    log : pandas.DataFrame
        A log (``gyro_*`` [rad/s], ``acc_*`` [m/s²], ``attrs["fs"]`` [Hz]); rest windows never span a gap.

    Returns
    -------
    tuple of int or None
    """
    from .schema import contiguous_runs

    fs = float(log.attrs["fs"])
    w = max(REST_MIN_SAMPLES, int(round(REST_WINDOW_S * fs)))
    gyro = log[GYRO].to_numpy(float)
    acc = log[ACC].to_numpy(float)
    for run in contiguous_runs(log):
        n = run.stop - run.start
        if n < REST_MIN_SAMPLES:
            continue
        width = min(w, n)
        step = 64 * width                      # in chunks: the first rest is found without a pass over a long log
        for a0 in range(run.start, run.stop - width + 1, step):
            b0 = min(run.stop, a0 + step + width - 1)
            k = _first_window(gyro[a0:b0], acc[a0:b0], width)
            if k is not None:
                return a0 + k, a0 + k + width
    return None


def _first_window(gyro: np.ndarray, acc: np.ndarray, width: int) -> int | None:
    """Offset of the first rest window of ``width`` rows in the arrays, or None."""
    g = _window_means(gyro, width)
    half = max(1, width // 2)
    a1 = _window_means(acc, half)
    a = _window_means(acc, width)
    m = min(len(a), len(a1) - half)
    if m <= 0:
        return None
    ok = ((np.linalg.norm(g[:m], axis=1) < REST_GYRO) & (np.abs(np.linalg.norm(a[:m], axis=1) - G) < REST_G_TOL)
          & (np.linalg.norm(a1[:m] - a1[half:half + m], axis=1) < REST_G_TOL))
    return int(np.flatnonzero(ok)[0]) if ok.any() else None


def _window_means(x: np.ndarray, width: int) -> np.ndarray:
    """Means of every window of ``width`` rows (a running mean), shape (N − width + 1, 3)."""
    c = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    return (c[width:] - c[:-width]) / width


def mounting(log) -> dict | None:
    """The specific force at the first rest and its angle from body −z.

    Parameters
    ----------
    log : pandas.DataFrame
        A log.

    Returns
    -------
    dict or None
        ``rest_s`` ([t_start, t_end] [s]), ``specific_force`` (mean, [m/s²]), ``angle_from_down_deg`` (angle
        between it and (0, 0, −1) [°]) and ``odd`` (angle over :data:`MOUNT_WARN_DEG`); None when the log never
        rests (nothing can be said).
    """
    rest = first_rest(log)
    if rest is None:
        return None
    a, b = rest
    f = log[ACC].to_numpy(float)[a:b].mean(axis=0)
    angle = math.degrees(math.acos(float(np.clip(-f[2] / np.linalg.norm(f), -1.0, 1.0))))
    t = np.asarray(log.index, float)
    return {"rest_s": [float(t[a]), float(t[b - 1])], "specific_force": [float(v) for v in f],
            "angle_from_down_deg": angle, "odd": angle > MOUNT_WARN_DEG}


def levelling_rotation(specific_force) -> np.ndarray:
    """The rotation ``R`` (``v_level = R @ v``) that turns a specific force at rest into (0, 0, −|f|) by roll and
    pitch only: ``R = C_bn(roll, pitch, 0)`` with roll = atan2(−f_y, −f_z), pitch = atan2(f_x, √(f_y² + f_z²))
    (the z-y-x Euler convention of :mod:`imuvib.rotations`), so the heading of x is kept.

    Parameters
    ----------
    specific_force : array_like, shape (3,)
        Mean specific force at rest [m/s²] in the frame as logged.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
    """
    fx, fy, fz = (float(v) for v in specific_force)
    roll = math.atan2(-fy, -fz)
    pitch = math.atan2(fx, math.hypot(fy, fz))
    return euler_to_dcm(roll, pitch, 0.0)
