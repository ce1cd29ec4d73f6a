"""Tuning the loop's gain and rise time on a log with a reference (:func:`tune_feedback`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import quaternion as quat
from ..rotations import wrap_angle
from .adaptive import gain_weight
from .feedback import Feedback
from .loop import loop_inputs
from .mechanization import bias_from_rest
from .openloop import open_loop
from .prepare import prepare
from .scoring import reference_angles

__all__ = ["tune_feedback"]


def tune_feedback(log, *, gains, rise_times, angles=("roll", "pitch"), reference="auto", bias_gain=0.0,
                  adaptive=False, error="euler", rest_bias=False, integration="trapezoidal", latitude_deg=50.08,
                  longitude_deg=14.42, height_m=0.0, heading0=0.0, gyro_filter=None, acc_filter=None,
                  calibration=None, batch=400) -> pd.DataFrame:
    """RMS attitude error of the closed loop over a grid of gains × rise times, and the best pair.

    The log is prepared, rest-debiased and mechanized open loop once; the compiled loop
    (:func:`imuvib.attitude.fast.run_fast`) then runs once per grid point. The result equals
    :func:`~imuvib.attitude.mechanize` with ``Feedback(gain, rise_time, ...)`` scored by
    :func:`~imuvib.attitude.rms_error` against :func:`~imuvib.attitude.reference_angles`.

    Parameters
    ----------
    log : DataFrame
        A log (see :func:`~imuvib.attitude.mechanize`).
    gains, rise_times : array_like
        ``k`` [1/s] and ``T_r`` [s] values; every pair is run.
    angles : str or sequence
        Non-empty subset of ``("roll", "pitch")`` pooled into ``rms``.
    reference : {"auto", "log", "initial"}
        See :func:`~imuvib.attitude.reference_angles`.
    bias_gain, adaptive, error, rest_bias
        As in :class:`~imuvib.attitude.Feedback`.
    integration, latitude_deg, longitude_deg, height_m, heading0, gyro_filter, acc_filter, calibration
        As in :func:`~imuvib.attitude.mechanize`.
    batch : int
        Unused (the earlier engine ran the grid in batches of this size); kept so that old calls still work.

    Returns
    -------
    DataFrame
        Indexed by ``(gain, rise_time)`` with columns ``rms``, ``roll``, ``pitch`` [rad] and ``damping`` (ζ of the
        linear loop); ``attrs['best']`` is ``{"gain", "rise_time", "rms"}`` at the minimum ``rms``.

    Raises
    ------
    ValueError
        For bad parameters, a bad log, or no finite reference sample.
    """
    from .fast import run_fast

    gains = np.atleast_1d(np.asarray(gains, float))
    rise_times = np.atleast_1d(np.asarray(rise_times, float))
    if isinstance(angles, str):
        angles = (angles,)
    if not angles or not set(angles) <= {"roll", "pitch"}:
        raise ValueError(f"angles must be a non-empty subset of ('roll', 'pitch'), got {angles!r}")
    grid = [Feedback(float(g), float(r), bias_gain=bias_gain, adaptive=adaptive, error=error, rest_bias=rest_bias)
            for g in gains for r in rise_times]  # validates every point
    pre = prepare(log, integration, latitude_deg, height_m, heading0, gyro_filter, acc_filter, calibration)
    G = open_loop(pre, pre.gyro - bias_from_rest(pre) if rest_bias else pre.gyro)
    ref = _reference(log, pre, reference)
    inp = loop_inputs(pre, G)
    weight = gain_weight(pre) if adaptive else np.ones(len(G))
    rows = []
    for fb in grid:
        p, _ = run_fast(inp, fb.gain, fb.rise_time, fb.bias_gain, error == "navigation", weight)
        rows.append(_squared_errors(quat.multiply(p, G), ref))
    sq = np.array([r[0] for r in rows])  # (points, 2)
    cnt = rows[0][1]
    if np.any(cnt == 0):
        raise ValueError("no finite reference samples to score")
    use = [i for i, a in enumerate(("roll", "pitch")) if a in angles]
    rms = np.sqrt(sq[:, use].sum(1) / cnt[use].sum())
    idx = pd.MultiIndex.from_tuples([(fb.gain, fb.rise_time) for fb in grid], names=["gain", "rise_time"])
    out = pd.DataFrame({"rms": rms, "roll": np.sqrt(sq[:, 0] / cnt[0]), "pitch": np.sqrt(sq[:, 1] / cnt[1]),
                        "damping": [fb.damping for fb in grid]}, index=idx)
    i = int(np.argmin(rms))
    out.attrs["best"] = dict(gain=grid[i].gain, rise_time=grid[i].rise_time, rms=float(rms[i]))
    out.attrs["reference"] = reference
    return out


def _reference(log, pre, reference) -> np.ndarray:
    """Reference roll and pitch ``(N, 2)`` [rad] (NaN where missing)."""
    fake = pd.DataFrame(index=log.index)
    fake.attrs["alignment"] = dict(roll=pre.extra["roll0"], pitch=pre.extra["pitch0"], yaw=pre.extra["yaw0"])
    return reference_angles(log, fake, reference)[["roll", "pitch"]].to_numpy()


def _squared_errors(q: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sums of squared wrapped roll and pitch errors and their sample counts (NaN reference samples skipped)."""
    c = quat.to_dcm(q)
    est = np.column_stack([np.arctan2(c[:, 2, 1], c[:, 2, 2]), -np.arcsin(np.clip(c[:, 2, 0], -1.0, 1.0))])
    d = wrap_angle(est - ref)
    ok = np.isfinite(d)
    return np.where(ok, d, 0.0).__pow__(2).sum(0), ok.sum(0).astype(float)
