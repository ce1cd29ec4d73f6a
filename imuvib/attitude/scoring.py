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
from .rest import rest_mask

__all__ = ["rms_error", "initial_heading", "reference_angles", "rest_reference", "REFERENCES", "REST_SMOOTH_HZ",
           "REST_SMOOTH_ORDER"]

#: Low-pass [Hz] and order of the signals :func:`rest_reference` detects rests on (motion, not vibration).
REST_SMOOTH_HZ = 5.0
REST_SMOOTH_ORDER = 2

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


def rest_reference(log: pd.DataFrame) -> pd.DataFrame:
    """Roll and pitch [rad] of the gravity direction the accelerometers measure where ``log`` is at rest, NaN
    elsewhere; yaw NaN throughout.

    Each contiguous rest (:func:`imuvib.attitude.rest_mask` on the signals low-passed at :data:`REST_SMOOTH_HZ`
    (at most 0.4·fs), zero phase, so that vibration does not hide a rest: gyro and specific force steady, no
    rotation, for :data:`~imuvib.attitude.REST_MIN` s) gets the coarse alignment of its mean specific force f̄:
    roll = atan2(−f̄_y, −f̄_z), pitch = atan2(f̄_x, √(f̄_y² + f̄_z²)). At rest the specific force is −g in the body
    frame, so this is the attitude itself, up to the accelerometer's bias (a few mrad for a MEMS part).

    Parameters
    ----------
    log : DataFrame
        The log (``gyro_*`` [rad/s], ``acc_*`` [m/s²], ``attrs["fs"]`` [Hz]).

    Returns
    -------
    DataFrame
        ``roll pitch yaw`` [rad] on the log's index; ``attrs["kind"]`` is ``"rest"`` (``"none"`` when the log has
        no rest), ``attrs["rest_s"]`` the time at rest [s] and ``attrs["rests"]`` the number of rests.
    """
    fs = float(log.attrs["fs"])
    acc = log[list(ACC)].to_numpy(float)
    gyro = log[list(GYRO)].to_numpy(float)
    if len(log) > 3 * REST_SMOOTH_ORDER * 4:
        # the vehicle's motion, not its vibration: an engine running on the ground is a rest
        sos = signal.butter(REST_SMOOTH_ORDER, min(REST_SMOOTH_HZ, 0.4 * fs), fs=fs, output="sos")
        rest = rest_mask(signal.sosfiltfilt(sos, gyro, axis=0), signal.sosfiltfilt(sos, acc, axis=0), fs)
    else:
        rest = np.zeros(len(log), bool)
    roll = np.full(len(log), np.nan)
    pitch = np.full(len(log), np.nan)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rest.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        fx, fy, fz = acc[a:b].mean(axis=0)
        roll[a:b] = math.atan2(-fy, -fz)
        pitch[a:b] = math.atan2(fx, math.hypot(fy, fz))
    ref = pd.DataFrame({"roll": roll, "pitch": pitch, "yaw": np.full(len(log), np.nan)}, index=log.index)
    ref.attrs.update(kind="rest" if rest.any() else "none", rest_s=float(rest.sum()) / fs, rests=len(edges) // 2)
    return ref


def reference_angles(log: pd.DataFrame, mech: pd.DataFrame, reference: str = "auto") -> pd.DataFrame:
    """The reference attitude for scoring ``mech`` (a :func:`mechanize` result) of ``log``.

    ``reference``: ``"auto"`` uses the log's ``ref_*`` columns when present, else ``"initial"``: the initial
    accelerometer alignment (``mech.attrs['alignment']``) held constant — the thesis's choice for the RC model;
    ``"log"`` requires the columns; ``"rest"`` is :func:`rest_reference`; ``"measured"`` — what a report scores —
    is ``"log"`` when the log has the columns, else ``"rest"``: only what is an error.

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
        ``"initial"``, ``"rest"`` or ``"none"`` (no rest and no reference: nothing to score).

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


