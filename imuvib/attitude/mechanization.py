"""The attitude mechanization of a log, open or closed loop (:func:`mechanize`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import quaternion as quat
from ..checks import renamed
from .adaptive import gain_weight
from .feedback import Feedback
from .loop import loop_inputs, run_reference
from .events import gap_mask, reset_mask
from .openloop import open_loop
from .prepare import Prepared, prepare
from .rest import REST_MIN, rest_bias, rest_mask

__all__ = ["mechanize", "bias_from_rest", "rest_start", "closed_loop", "loop_weights", "ENGINES"]

#: The loop engines: the compiled one (default) and the per-sample Python reference.
ENGINES = ("fast", "reference")


def rest_start(pre: Prepared):
    """The Earth rate seen at the initial attitude, and the bias estimate before the first rest [rad/s]."""
    w_ie_b = quat.to_dcm(pre.q0).T @ pre.w_ie
    init = pre.gyro[: pre.n_align].mean(axis=0) - w_ie_b if pre.n_align >= REST_MIN * pre.fs else np.zeros(3)
    return w_ie_b, init


def bias_from_rest(pre: Prepared, *, engine: str = "reference") -> np.ndarray:
    """Gyro bias [rad/s] per sample from rest detection (``Feedback(rest_bias=True)``).

    Starts from the mean over the initial rest minus the Earth rate seen at the initial attitude (when that rest
    lasts at least :data:`~imuvib.attitude.REST_MIN` s; zero otherwise), then tracks the gyro during every
    detected rest (:func:`~imuvib.attitude.rest_mask`, :func:`~imuvib.attitude.rest.rest_bias`).

    Parameters
    ----------
    pre : Prepared
        The prepared log.
    engine : {"reference", "fast"}
        numpy (:func:`~imuvib.attitude.rest_mask`, :func:`~imuvib.attitude.rest.rest_bias`) or the same in one
        compiled pass (:func:`imuvib.attitude.fast.rest_bias_fast`).

    Returns
    -------
    ndarray, shape (N, 3)
    """
    w_ie_b, init = rest_start(pre)
    if engine == "fast":
        from .fast import rest_bias_fast

        return rest_bias_fast(pre.gyro, pre.acc, pre.fs, init, w_ie_b)
    rest = rest_mask(pre.gyro, pre.acc, pre.fs)
    return rest_bias(pre.gyro - w_ie_b, rest, pre.fs, init)


def closed_loop(pre: Prepared, feedback: Feedback, *, engine: str = "fast"):
    """The closed-loop attitude of a prepared log.

    Parameters
    ----------
    pre : Prepared
        The prepared log (its ``integration`` rule is used).
    feedback : Feedback
        The loop.
    engine : {"fast", "reference"}
        The compiled engine (:func:`imuvib.attitude.fast.mechanize_fast`, with the compiled rest bias) or the
        per-sample Python one (:func:`imuvib.attitude.loop.run_reference` on the open-loop attitude, with the numpy
        rest bias).

    Returns
    -------
    q : ndarray, shape (N, 4)
        Attitude quaternions ``C_b^n``.
    bias : ndarray, shape (N, 3)
        Gyro bias in use [rad/s] (rest bias plus the integral term; zeros without either).

    Raises
    ------
    ValueError
        For an unknown engine.
    """
    q, bias, _, _ = _closed_loop(pre, feedback, engine)
    return q, bias


def loop_weights(pre: Prepared, feedback: Feedback) -> tuple[np.ndarray, np.ndarray]:
    """The loop's weight per sample (the adaptive weight times, with ``vibration=True``, the vibration weight
    :func:`imuvib.attitude.vibration.vibration_weight`) and the scale-factor step's multiplier (the vibration weight
    squared: a noisy error must not random-walk the scale factor; ones otherwise), both ``(N,)``."""
    n = len(pre.gyro)
    weight = gain_weight(pre) if feedback.adaptive else np.ones(n)
    if not feedback.vibration:
        return weight, np.ones(n)
    from .vibration import vibration_weight

    wv = vibration_weight(pre.acc, pre.fs, pre.g, feedback.gain, feedback.rise_time)
    return weight * wv, wv * wv


def _open(pre: Prepared, gyro: np.ndarray, engine: str) -> np.ndarray:
    """Open-loop attitude by the compiled integration or the numpy scan."""
    if engine == "fast":
        from .fast import open_loop_fast

        return open_loop_fast(pre, gyro)
    return open_loop(pre, gyro)


def _closed_loop(pre: Prepared, feedback: Feedback, engine: str):
    """:func:`closed_loop`, and the Euler angles ``(N, 3)`` [rad] (compiled engine) or None."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    gyro = pre.gyro
    bias = np.zeros_like(gyro)
    if feedback.rest_bias:
        bias = bias_from_rest(pre, engine=engine)
        gyro = gyro - bias
    weight, scale_weight = loop_weights(pre, feedback)
    zero = np.zeros_like(gyro)
    if feedback.bias_gain == 0 and feedback.scale_gain == 0 and (feedback.gain == 0 or not weight.any()):
        return _open(pre, gyro, engine), bias, None, zero  # a loop that never corrects is the open loop, exactly
    if engine == "fast":
        from .fast import mechanize_fast

        gaps = gap_mask(pre.dt)
        q, euler, b_loop, scale = mechanize_fast(pre, gyro, feedback, weight, reset_mask(pre.dt, pre.gyro, gaps), gaps,
                                                 scale_weight)
        return q, bias + b_loop, euler, scale
    G = open_loop(pre, gyro)
    p, b_loop, scale = run_reference(loop_inputs(pre, G, gyro), feedback.gain, feedback.rise_time,
                                     feedback.bias_gain, feedback.error == "navigation", weight, feedback.scale_gain,
                                     scale_weight)
    if b_loop is not None:
        bias = bias + b_loop
    return quat.multiply(p, G), bias, None, (zero if scale is None else scale)


def mechanize(log, *, integration=None, latitude_deg=50.08, longitude_deg=14.42, height_m=0.0, heading_rad=0.0,
              gyro_filter=None, acc_filter=None, feedback=None, calibration=None, heading0=None,
              smoother=False) -> pd.DataFrame:
    """Attitude mechanization of a log (thesis chapter 3; see :mod:`imuvib.attitude` for the algorithm).

    Parameters
    ----------
    log : DataFrame
        A log (index ``t`` [s]; ``gyro_*`` [rad/s], ``acc_*`` [m/s²]); ``attrs['fs']`` [Hz] if known.
    integration : {None, "trapezoidal", "rectangular"}
        Rule for the gyro increment; None: the rule the feedback names (:attr:`Feedback.integration`), else the
        thesis's trapezoidal rule.
    latitude_deg, longitude_deg, height_m : float
        Site [°, °, m]: latitude sets the Earth-rate vector and, with height, the normal gravity; longitude does not
        enter the attitude equations (kept for the record).
    heading_rad : float
        Initial yaw [rad] (the accelerometers cannot observe it).
    gyro_filter, acc_filter : object with ``apply(x, axis=0)``, optional
        Filters applied to the gyro and accelerometer signals (e.g. from :func:`imuvib.filters.thesis_filters`).
    feedback : Feedback, optional
        Drift-correction loop; ``None`` is open loop (integrated by :func:`imuvib.attitude.fast.open_loop_fast`;
        :func:`imuvib.attitude.openloop.open_loop` is the same as a numpy scan).
    calibration : dict, optional
        ``{"gyro": M_g, "acc": M_a}`` 3×3 misalignment/scale matrices (and optional ``"gyro_bias"``, ``"acc_bias"``
        3-vectors): ``x ← M (x − b)``.
    heading0 : float, optional
        The old name of ``heading_rad`` (deprecated: it warns).
    smoother : bool or float
        After the fact (**non-causal**): the forward–backward estimate of :mod:`imuvib.attitude.smoother` (the loop
        run forward and on the time-reversed log, averaged, then a zero-phase correction of the remaining tilt
        error); needs a ``feedback``. True uses the cut-off :data:`~imuvib.attitude.smoother.SMOOTHER_CUTOFF`; a
        number is the cut-off [Hz]. Its ``bias_*`` columns are the mean of the two passes' rest biases; it has no
        ``scale_*`` columns. False (the default): the causal loop, which uses no sample after the one it
        estimates.

    Returns
    -------
    DataFrame
        On the log's index with ``roll pitch yaw`` (gyro mechanization) and ``acc_roll acc_pitch`` [rad]; with
        feedback also ``bias_x bias_y bias_z`` [rad/s] (the gyro bias in use) and, with a scale-factor gain,
        ``scale_x scale_y scale_z`` [1] (the scale-factor error estimate: the rate used is ``(1 − s) ω``). ``attrs`` holds ``fs``,
        ``alignment`` (roll, pitch, yaw [rad] and ``samples``), ``integration``, ``feedback`` and ``smoother``
        (None, or ``{"cutoff": Hz, "causal": False}``, the cut-off in use).

    Raises
    ------
    ValueError
        For a bad log or argument (the message names it).
    """
    heading_rad = renamed("heading0", heading0, "heading_rad", heading_rad, default=0.0, where="mechanize")
    if feedback is not None and not isinstance(feedback, Feedback):
        raise TypeError(f"feedback must be a Feedback or None, got {type(feedback).__name__}")
    if integration is None:
        integration = (feedback.integration if feedback is not None else None) or "trapezoidal"
    if not isinstance(smoother, (bool, int, float, np.number)) or (smoother is not True and smoother < 0):
        raise ValueError(f"smoother must be True, False or a cut-off [Hz] > 0, got {smoother!r}")
    if smoother and feedback is None:
        raise ValueError("smoother=True needs a feedback (e.g. Feedback.recommended()): it runs that loop both ways")
    pre = prepare(log, integration, latitude_deg, height_m, heading_rad, gyro_filter, acc_filter, calibration)
    smoothed = None
    if smoother:
        from .smoother import SMOOTHER_CUTOFF, smooth

        cutoff = SMOOTHER_CUTOFF if smoother is True else float(smoother)
        res = smooth(pre, feedback, cutoff=cutoff)
        q, bias, euler, scale = res.smoothed, 0.5 * (res.bias_forward + res.bias_backward), None, None
        smoothed = dict(cutoff=res.cutoff, causal=False)
    elif feedback is None:
        q, bias, euler, scale = _open(pre, pre.gyro, "fast"), None, None, None
    else:
        q, bias, euler, scale = _closed_loop(pre, feedback, "fast")
    roll, pitch, yaw = quat.to_euler(q) if euler is None else euler.T
    cols = {"roll": roll, "pitch": pitch, "yaw": yaw, "acc_roll": pre.acc_angles[:, 0],
            "acc_pitch": pre.acc_angles[:, 1]}
    if bias is not None:
        cols.update(bias_x=bias[:, 0], bias_y=bias[:, 1], bias_z=bias[:, 2])
    if feedback is not None and feedback.scale_gain > 0 and not smoother:
        cols.update(scale_x=scale[:, 0], scale_y=scale[:, 1], scale_z=scale[:, 2])
    out = pd.DataFrame(cols, index=log.index.copy())
    out.attrs.update(fs=pre.fs, integration=integration, feedback=feedback, smoother=smoothed,
                     alignment=dict(roll=pre.extra["roll0"], pitch=pre.extra["pitch0"], yaw=pre.extra["yaw0"],
                                    samples=pre.n_align))
    return out
