"""Scoring an attitude estimate: RMS of wrapped angle errors, the reference to score against, the initial heading.

What counts as an error (:func:`reference_angles`, ``reference="measured"``): against the log's own reference
(``ref_*``) where it has one; otherwise only roll and pitch, and only where the log is at rest (:func:`rest_mask`),
against the gravity direction the accelerometers measure there (:func:`rest_reference`). Between rests the sensor
may be moved on purpose, and yaw is seen by no sensor of an IMU without a magnetometer: neither is called error.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import signal

from ..rotations import wrap_angle
from ..conventions import ACC, ANGLES, GYRO, REF
from .rest import REST_ACC, REST_GYRO, REST_MIN, rest_deviation

__all__ = ["rms_error", "initial_heading", "reference_angles", "rest_reference", "still_mask", "mounting_angle", "REFERENCES",
           "MOUNTING_LIMIT_DEG",
           "REST_SMOOTH_HZ", "REST_SMOOTH_ORDER", "STILL_G_TOL"]

#: Low-pass [Hz] and order of the signals :func:`still_mask` looks at (the motion, not the vibration: an engine
#: running on the ground leaves the vehicle still), and the largest relative departure of the specific force's
#: magnitude from the log's gravity on a still sample (an acceleration along the way shows there).
REST_SMOOTH_HZ = 5.0
REST_SMOOTH_ORDER = 2
STILL_G_TOL = 0.02

#: A log is mounted level when its median specific force lies within this angle [°] of body −z; roll and pitch
#: of a frame further off are not the vehicle's (and near ±90° of pitch roll is not defined), so they are not scored.
MOUNTING_LIMIT_DEG = 30.0

#: The references :func:`reference_angles` offers.
REFERENCES = ("auto", "log", "initial", "rest", "measured")


def rms_error(est: pd.DataFrame, ref: pd.DataFrame, angles=("roll", "pitch"), *, source: str = "gyro") -> float:
    """RMS [rad] of the wrapped differences between estimated and reference angles, pooled over ``angles``.

    ``est`` has columns ``roll pitch yaw`` (and ``acc_roll acc_pitch``: use ``source="acc"``); ``ref`` has columns
    ``roll pitch yaw`` or ``ref_roll ref_pitch ref_yaw`` (a log). ``angles`` is one name or a sequence; the result
    is ``√(mean over samples and angles of wrap(est − ref)²)``, ignoring samples where the reference is NaN. The two
    frames are aligned on their index (they must share it).

    Parameters
    ----------
    est, ref : DataFrame
        Estimate and reference [rad].
    angles : str or sequence of str
        Among ``roll pitch yaw``.
    source : {"gyro", "acc"}
        Score the gyro attitude or the accelerometer one.

    Returns
    -------
    float
        RMS error [rad].

    Raises
    ------
    ValueError
        For unknown angles or sources, missing columns, unequal lengths or no finite reference sample.
    """
    if isinstance(angles, str):
        angles = (angles,)
    if source not in ("gyro", "acc"):
        raise ValueError(f"source must be 'gyro' or 'acc', got {source!r}")
    if source == "acc" and "yaw" in angles:
        raise ValueError("the accelerometer attitude has no yaw")
    if len(est) != len(ref):
        raise ValueError(f"est and ref differ in length ({len(est)} vs {len(ref)})")
    total, count = 0.0, 0
    for a in angles:
        if a not in ANGLES:
            raise ValueError(f"unknown angle {a!r}; use roll, pitch, yaw")
        ecol = a if source == "gyro" else "acc_" + a
        if ecol not in est.columns:
            raise ValueError(f"est has no column {ecol!r}")
        rcol = a if a in ref.columns else "ref_" + a
        if rcol not in ref.columns:
            raise ValueError(f"ref has no column {a!r} or {'ref_' + a!r}")
        d = wrap_angle(np.asarray(est[ecol], float) - np.asarray(ref[rcol], float))
        ok = np.isfinite(d)
        total += float(np.sum(d[ok] ** 2))
        count += int(ok.sum())
    if count == 0:
        raise ValueError("no finite reference samples to score")
    return math.sqrt(total / count)


def initial_heading(log: pd.DataFrame) -> float:
    """Initial yaw [rad] to start a mechanization with: the log's first finite ``ref_yaw``, else 0.

    The accelerometers cannot observe heading, so without a reference the solution starts at yaw 0 (north).

    Parameters
    ----------
    log : DataFrame
        A log.

    Returns
    -------
    float
        Yaw [rad].
    """
    if "ref_yaw" in log.columns:
        yaw = np.asarray(log["ref_yaw"], float)
        ok = np.flatnonzero(np.isfinite(yaw))
        if ok.size:
            return float(yaw[ok[0]])
    return 0.0


def _smoothed(x, fs):
    """``x`` low-passed at :data:`REST_SMOOTH_HZ` (at most 0.4·fs), zero phase: the motion, not the vibration."""
    sos = signal.butter(REST_SMOOTH_ORDER, min(REST_SMOOTH_HZ, 0.4 * fs), fs=fs, output="sos")
    return signal.sosfiltfilt(sos, x, axis=0)


def still_mask(gyro, acc, fs) -> np.ndarray:
    """Where the gravity direction is known from the accelerometers: True on the samples of every stretch of at
    least :data:`~imuvib.attitude.REST_MIN` s in which the gyros and the specific force, low-passed at
    :data:`REST_SMOOTH_HZ` (an engine running on the ground leaves the vehicle still), read steadily (deviations from
    their own τ = :data:`~imuvib.attitude.REST_TAU` s low-pass below :data:`~imuvib.attitude.REST_GYRO` and
    :data:`~imuvib.attitude.REST_ACC`), and the specific force's magnitude stays within :data:`STILL_G_TOL` of
    the gravity the log's accelerometers read when steady (their median magnitude there).

    Unlike :func:`imuvib.attitude.rest_mask` (the feedback's bias estimator, which needs the gyros to read no
    rotation), a gyro bias does not hide a rest here, and a slow turn or tilt counts: the gravity direction, not
    the stillness of the gyros, is what scoring roll and pitch needs.

    Parameters
    ----------
    gyro, acc : array_like, shape (N, 3)
        Angular rate [rad/s] and specific force [m/s²].
    fs : float
        Sample rate [Hz].

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    gyro = np.asarray(gyro, float)
    acc = np.asarray(acc, float)
    n = len(acc)
    need = max(2, int(round(REST_MIN * fs)))
    if n < max(need, 3 * REST_SMOOTH_ORDER * 4):
        return np.zeros(n, bool)
    f = _smoothed(acc, fs)
    norm = np.linalg.norm(f, axis=1)
    steady = (rest_deviation(_smoothed(gyro, fs), fs)[1] < REST_GYRO) & (rest_deviation(f, fs)[1] < REST_ACC)
    if not steady.any():
        return steady
    steady &= np.abs(norm / np.median(norm[steady]) - 1.0) <= STILL_G_TOL
    out = np.zeros(n, bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], steady.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        out[a:b] = b - a >= need
    return out


def mounting_angle(log: pd.DataFrame) -> float:
    """The angle [°] between the specific force at the log's first rest (:func:`still_mask`; the whole log's median
    when it never rests) and body −z: 0 for an IMU mounted level, 180 upside down, 90 on its side; NaN when the
    specific force is zero."""
    acc = log[list(ACC)].to_numpy(float)
    still = still_mask(log[list(GYRO)].to_numpy(float), acc, float(log.attrs["fs"])) if len(log) > 1 else []
    if np.any(still):
        first = int(np.argmax(still))
        end = first + int(np.argmin(still[first:])) if not still[first:].all() else len(still)
        acc = acc[first:end]
    f = np.nanmedian(acc, axis=0)
    norm = float(np.linalg.norm(f))
    return float(np.degrees(np.arccos(np.clip(-f[2] / norm, -1.0, 1.0)))) if norm > 0 else float("nan")


def rest_reference(log: pd.DataFrame) -> pd.DataFrame:
    """Roll and pitch [rad] of the gravity direction the accelerometers measure where ``log`` is still
    (:func:`still_mask`), NaN elsewhere; yaw NaN throughout.

    Each still sample gets the coarse alignment of the low-passed specific force f̄ (:func:`still_mask`'s):
    roll = atan2(−f̄_y, −f̄_z), pitch = atan2(f̄_x, √(f̄_y² + f̄_z²)). Unaccelerated, the specific force is −g in the
    body frame, so this is the attitude itself, up to the accelerometer's bias (a few mrad for a MEMS part).

    Parameters
    ----------
    log : DataFrame
        The log (``gyro_*`` [rad/s], ``acc_*`` [m/s²], ``attrs["fs"]`` [Hz]).

    Returns
    -------
    DataFrame
        ``roll pitch yaw`` [rad] on the log's index; ``attrs["kind"]`` is ``"rest"`` (``"none"`` when the log is
        never still), ``attrs["rest_s"]`` the time still [s] and ``attrs["rests"]`` the number of stretches.
    """
    fs = float(log.attrs["fs"])
    acc = log[list(ACC)].to_numpy(float)
    rest = still_mask(log[list(GYRO)].to_numpy(float), acc, fs)
    roll = np.full(len(log), np.nan)
    pitch = np.full(len(log), np.nan)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rest.astype(np.int8), [0]])))
    if rest.any():
        f = _smoothed(acc, fs)[rest]
        roll[rest] = np.arctan2(-f[:, 1], -f[:, 2])
        pitch[rest] = np.arctan2(f[:, 0], np.hypot(f[:, 1], f[:, 2]))
    ref = pd.DataFrame({"roll": roll, "pitch": pitch, "yaw": np.full(len(log), np.nan)}, index=log.index)
    ref.attrs.update(kind="rest" if rest.any() else "none", rest_s=float(rest.sum()) / fs, rests=len(edges) // 2)
    return ref


def reference_angles(log: pd.DataFrame, mech: pd.DataFrame, reference: str = "auto") -> pd.DataFrame:
    """The reference attitude for scoring ``mech`` (a :func:`mechanize` result) of ``log``.

    ``reference``: ``"auto"`` uses the log's ``ref_*`` columns when present, else ``"initial"``: the initial
    accelerometer alignment (``mech.attrs['alignment']``) held constant — the thesis's choice for the RC model;
    ``"log"`` requires the columns; ``"rest"`` is :func:`rest_reference`; ``"measured"`` — what a report scores —
    is ``"log"`` when the log has the columns, else ``"rest"``: only what is an error — and nothing (kind
    ``"unlevel"``) for a log without them whose mounting is more than :data:`MOUNTING_LIMIT_DEG` off level
    (:func:`mounting_angle`): its roll and pitch are not the vehicle's until the frame is turned (``to_body``).

    Parameters
    ----------
    log : DataFrame
        The log.
    mech : DataFrame
        Its mechanization (for ``attrs['alignment']``).
    reference : {"auto", "log", "initial", "rest", "measured"}
        Which reference.

    Returns
    -------
    DataFrame
        ``roll pitch yaw`` [rad] on the log's index (NaN where nothing is known); ``attrs['kind']`` is ``"log"``,
        ``"initial"``, ``"rest"``, ``"none"`` (no rest and no reference: nothing to score) or ``"unlevel"`` (see
        above; ``attrs["mounting_deg"]``).

    Raises
    ------
    ValueError
        For an unknown ``reference`` or ``"log"`` without reference columns.
    """
    has = all(c in log.columns for c in REF)
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {', '.join(map(repr, REFERENCES))}, got {reference!r}")
    if reference == "log" and not has:
        raise ValueError(f"the log has no reference columns {REF}")
    if reference == "measured" and not has and mounting_angle(log) > MOUNTING_LIMIT_DEG:
        ref = pd.DataFrame({a: np.full(len(log), np.nan) for a in ANGLES}, index=log.index)
        ref.attrs.update(kind="unlevel", mounting_deg=mounting_angle(log))
        return ref
    if reference == "rest" or (reference == "measured" and not has):
        return rest_reference(log)
    if has and reference in ("auto", "log", "measured"):
        ref = pd.DataFrame({a: log["ref_" + a].to_numpy(float) for a in ANGLES}, index=log.index)
        ref.attrs["kind"] = "log"
    else:
        al = mech.attrs["alignment"]
        ref = pd.DataFrame({a: np.full(len(log), al[a]) for a in ANGLES}, index=log.index)
        ref.attrs["kind"] = "initial"
    return ref


