"""Tuning the loop's gain and rise time on a log with a reference (:func:`tune_feedback`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..checks import renamed
from ..rotations import wrap_angle
from .adaptive import gain_weight
from .feedback import Feedback
from .events import gap_mask, reset_mask
from .mechanization import bias_from_rest
from .prepare import prepare
from .scoring import reference_angles

__all__ = ["tune_feedback", "score_grid", "score_smoother", "leave_one_out", "PRESET_GAINS", "PRESET_RISE_TIMES", "PRESET_SCALE_GAINS",
           "preset_candidates"]

#: The grid :meth:`~imuvib.attitude.Feedback.recommended` was chosen from: gains [1/s] and rise times [s] (each with
#: both increment rules, the N-frame error and the rest bias).
PRESET_GAINS = (0.3, 0.5, 0.7, 1.0, 1.5, 2.0)
PRESET_RISE_TIMES = (3.0, 5.0, 8.0, 12.0, 20.0, 30.0)
#: ... and without or with the scale-factor estimate (its step [1/s]).
PRESET_SCALE_GAINS = (0.0, 0.03)


def tune_feedback(log, *, gains, rise_times, angles=("roll", "pitch"), reference="auto", bias_gain=0.0,
                  adaptive=False, error="euler", rest_bias=False, integration="trapezoidal", latitude_deg=50.08,
                  longitude_deg=14.42, height_m=0.0, heading_rad=0.0, gyro_filter=None, acc_filter=None,
                  calibration=None, batch=400, heading0=None) -> pd.DataFrame:
    """RMS attitude error of the closed loop over a grid of gains × rise times, and the best pair.

    The log is prepared and rest-debiased once; the compiled loop (:func:`imuvib.attitude.fast.mechanize_fast`)
    then runs once per grid point. The result equals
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
    integration, latitude_deg, longitude_deg, height_m, heading_rad, gyro_filter, acc_filter, calibration
        As in :func:`~imuvib.attitude.mechanize` (``heading0``: the deprecated name of ``heading_rad``).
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
    from .fast import mechanize_fast

    heading_rad = renamed("heading0", heading0, "heading_rad", heading_rad, default=0.0, where="tune_feedback")
    gains = np.atleast_1d(np.asarray(gains, float))
    rise_times = np.atleast_1d(np.asarray(rise_times, float))
    if isinstance(angles, str):
        angles = (angles,)
    if not angles or not set(angles) <= {"roll", "pitch"}:
        raise ValueError(f"angles must be a non-empty subset of ('roll', 'pitch'), got {angles!r}")
    grid = [Feedback(float(g), float(r), bias_gain=bias_gain, adaptive=adaptive, error=error, rest_bias=rest_bias)
            for g in gains for r in rise_times]  # validates every point
    pre = prepare(log, integration, latitude_deg, height_m, heading_rad, gyro_filter, acc_filter, calibration)
    gyro = pre.gyro - bias_from_rest(pre, engine="fast") if rest_bias else pre.gyro
    ref = _reference(log, pre, reference)
    weight = gain_weight(pre) if adaptive else np.ones(len(gyro))
    reset, gaps = reset_mask(pre.dt, pre.gyro), gap_mask(pre.dt)
    rows = []
    for fb in grid:
        _, euler, _, _ = mechanize_fast(pre, gyro, fb, weight, reset, gaps)
        rows.append(_squared_errors(euler[:, :2], ref))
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


def _squared_errors(est: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sums of squared wrapped roll and pitch errors and their sample counts (NaN reference samples skipped)."""
    d = wrap_angle(est - ref)
    ok = np.isfinite(d)
    return np.where(ok, d, 0.0).__pow__(2).sum(0), ok.sum(0).astype(float)


def preset_candidates(gains=PRESET_GAINS, rise_times=PRESET_RISE_TIMES,
                      integrations=("rectangular", "trapezoidal"), scale_gains=PRESET_SCALE_GAINS) -> dict:
    """The candidate loops of the preset search, by name (``"rectangular, k 1, T_r 12, k_s 0.03"``).

    Parameters
    ----------
    gains, rise_times : sequence of float
        ``k`` [1/s] and ``T_r`` [s].
    integrations : sequence of str
        Increment rules.
    scale_gains : sequence of float
        Steps of the scale-factor estimate [1/s] (0: none).

    Returns
    -------
    dict
        Name → :class:`~imuvib.attitude.Feedback` (N-frame error, rest bias).
    """
    return {f"{rule}, k {g:g}, T_r {r:g}, k_s {s:g}": Feedback(g, r, error="navigation", rest_bias=True,
                                                               integration=rule, scale_gain=s)
            for rule in integrations for g in gains for r in rise_times for s in scale_gains}


def score_grid(logs: dict, candidates: dict, score) -> pd.DataFrame:
    """Score every candidate loop on every log.

    Parameters
    ----------
    logs : dict
        Name → log.
    candidates : dict
        Name → :class:`~imuvib.attitude.Feedback`.
    score : callable
        ``score(mechanize_result, log) -> float`` (e.g. :func:`imuvib.broad.inclination_rmse`) [rad].

    Returns
    -------
    DataFrame
        Candidates × logs of scores [rad].

    Raises
    ------
    ValueError
        If ``logs`` or ``candidates`` is empty or a candidate is not a Feedback.
    """
    if not logs or not candidates:
        raise ValueError("logs and candidates must be non-empty dicts")
    for name, fb in candidates.items():
        if not isinstance(fb, Feedback):
            raise ValueError(f"candidate {name!r} is not a Feedback")
    from .mechanization import mechanize

    return pd.DataFrame({lname: {cname: float(score(mechanize(log, feedback=fb), log)) for cname, fb in
                                 candidates.items()} for lname, log in logs.items()})


def score_smoother(logs: dict, feedback: Feedback, cutoffs, score) -> pd.DataFrame:
    """Score the after-the-fact estimate (:mod:`imuvib.attitude.smoother`) at every zero-phase cut-off on every log.

    The two passes are run once per log; only the zero-phase correction changes with the cut-off. Each entry
    equals ``score(mechanize(log, feedback=feedback, smoother=True), log)`` with
    :data:`~imuvib.attitude.smoother.SMOOTHER_CUTOFF` set to that cut-off.

    Parameters
    ----------
    logs : dict
        Name → log.
    feedback : Feedback
        The loop of both passes.
    cutoffs : sequence of float
        Cut-offs [Hz].
    score : callable
        ``score(estimate, log) -> float`` [rad]; the estimate is a frame with ``roll pitch yaw`` [rad].

    Returns
    -------
    DataFrame
        Cut-offs (index, named ``cutoff_hz``) × logs of scores [rad].
    """
    from .. import quaternion as quat
    from .smoother import smooth, zero_phase_correction

    if not logs or len(cutoffs) == 0:
        raise ValueError("logs and cutoffs must be non-empty")
    cols = {}
    for lname, log in logs.items():
        pre = prepare(log, feedback.integration or "trapezoidal")
        avg = smooth(pre, feedback).average
        col = {}
        for fc in cutoffs:
            roll, pitch, yaw = quat.to_euler(zero_phase_correction(pre, avg, float(fc)))
            est = pd.DataFrame({"roll": roll, "pitch": pitch, "yaw": yaw}, index=log.index)
            col[float(fc)] = float(score(est, log))
        cols[lname] = col
    out = pd.DataFrame(cols)
    out.index.name = "cutoff_hz"
    return out


def leave_one_out(scores: pd.DataFrame) -> pd.DataFrame:
    """Leave-one-out choice over a :func:`score_grid` table: for each log, the candidate with the lowest mean score
    on the *other* logs, and its score on the log left out.

    Parameters
    ----------
    scores : DataFrame
        Candidates (index) × logs (columns), lower is better; at least two logs.

    Returns
    -------
    DataFrame
        Indexed by the left-out log, with ``choice`` (candidate name), ``score`` (its score on the left-out log),
        ``training`` (its mean on the others) and ``in_sample`` (the best score any candidate reaches on the
        left-out log: what an in-sample choice would claim).

    Raises
    ------
    ValueError
        With fewer than two logs or a non-finite score.
    """
    if not isinstance(scores, pd.DataFrame) or scores.shape[1] < 2 or scores.shape[0] < 1:
        raise ValueError("scores must be a DataFrame of candidates × at least two logs")
    if not np.all(np.isfinite(scores.to_numpy(float))):
        raise ValueError("scores must be finite")
    rows = {}
    for out in scores.columns:
        train = scores.drop(columns=out).mean(axis=1)
        choice = train.idxmin()
        rows[out] = dict(choice=choice, score=float(scores.loc[choice, out]), training=float(train[choice]),
                         in_sample=float(scores[out].min()))
    res = pd.DataFrame(rows).T
    res.index.name = "left out"
    return res.astype({"score": float, "training": float, "in_sample": float})
