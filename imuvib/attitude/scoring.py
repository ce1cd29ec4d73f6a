"""Scoring an attitude estimate: RMS of wrapped angle errors, the reference to score against, the initial heading."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..rotations import wrap_angle
from ..conventions import ANGLES, REF

__all__ = ["rms_error", "initial_heading", "reference_angles"]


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


def reference_angles(log: pd.DataFrame, mech: pd.DataFrame, reference: str = "auto") -> pd.DataFrame:
    """The reference attitude for scoring ``mech`` (a :func:`mechanize` result) of ``log``.

    ``reference``: ``"auto"`` uses the log's ``ref_*`` columns when present, else ``"initial"``: the initial
    accelerometer alignment (``mech.attrs['alignment']``) held constant — the thesis's choice for the RC model;
    ``"log"`` requires the columns.

    Parameters
    ----------
    log : DataFrame
        The log.
    mech : DataFrame
        Its mechanization (for ``attrs['alignment']``).
    reference : {"auto", "log", "initial"}
        Which reference.

    Returns
    -------
    DataFrame
        ``roll pitch yaw`` [rad] on the log's index; ``attrs['kind']`` is ``"log"`` or ``"initial"``.

    Raises
    ------
    ValueError
        For an unknown ``reference`` or ``"log"`` without reference columns.
    """
    has = all(c in log.columns for c in REF)
    if reference not in ("auto", "log", "initial"):
        raise ValueError(f"reference must be 'auto', 'log' or 'initial', got {reference!r}")
    if reference == "log" and not has:
        raise ValueError(f"the log has no reference columns {REF}")
    if has and reference in ("auto", "log"):
        ref = pd.DataFrame({a: log["ref_" + a].to_numpy(float) for a in ANGLES}, index=log.index)
        ref.attrs["kind"] = "log"
    else:
        al = mech.attrs["alignment"]
        ref = pd.DataFrame({a: np.full(len(log), al[a]) for a in ANGLES}, index=log.index)
        ref.attrs["kind"] = "initial"
    return ref


