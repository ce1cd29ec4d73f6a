"""The attitude mechanization of a log, open or closed loop (:func:`mechanize`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import quaternion as quat
from .adaptive import gain_weight
from .feedback import Feedback
from .loop import loop_inputs, run_reference
from .openloop import open_loop
from .prepare import Prepared, prepare
from .rest import REST_MIN, rest_bias, rest_mask

__all__ = ["mechanize", "bias_from_rest", "closed_loop", "ENGINES"]

#: The loop engines: the compiled one (default) and the per-sample Python reference.
ENGINES = ("fast", "reference")


def bias_from_rest(pre: Prepared) -> np.ndarray:
    """Gyro bias [rad/s] per sample from rest detection (``Feedback(rest_bias=True)``).

    Starts from the mean over the initial rest minus the Earth rate seen at the initial attitude (when that rest
    lasts at least :data:`~imuvib.attitude.REST_MIN` s; zero otherwise), then tracks the gyro during every
    detected rest (:func:`~imuvib.attitude.rest_mask`, :func:`~imuvib.attitude.rest.rest_bias`).

    Parameters
    ----------
    pre : Prepared
        The prepared log.

    Returns
    -------
    ndarray, shape (N, 3)
    """
    rest = rest_mask(pre.gyro, pre.acc, pre.fs)
    w_ie_b = quat.to_dcm(pre.q0).T @ pre.w_ie  # Earth rate seen at the initial attitude
    init = pre.gyro[: pre.n_align].mean(axis=0) - w_ie_b if pre.n_align >= REST_MIN * pre.fs else np.zeros(3)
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
        The compiled engine (:mod:`imuvib.attitude.fast`) or the per-sample Python one
        (:func:`imuvib.attitude.loop.run_reference`).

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
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    gyro = pre.gyro
    bias = np.zeros_like(gyro)
    if feedback.rest_bias:
        bias = bias_from_rest(pre)
        gyro = gyro - bias
    G = open_loop(pre, gyro)
    weight = gain_weight(pre) if feedback.adaptive else np.ones(len(G))
    if engine == "fast":
        from .fast import run_fast as run
    else:
        run = run_reference
    p, b_loop = run(loop_inputs(pre, G), feedback.gain, feedback.rise_time, feedback.bias_gain,
                    feedback.error == "navigation", weight)
    if b_loop is not None:
        bias = bias + b_loop
    return quat.multiply(p, G), bias


def mechanize(log, *, integration=None, latitude_deg=50.08, longitude_deg=14.42, height_m=0.0, heading0=0.0,
              gyro_filter=None, acc_filter=None, feedback=None, calibration=None) -> pd.DataFrame:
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
    heading0 : float
        Initial yaw [rad] (the accelerometers cannot observe it).
    gyro_filter, acc_filter : object with ``apply(x, axis=0)``, optional
        Filters applied to the gyro and accelerometer signals (e.g. from :func:`imuvib.filters.thesis_filters`).
    feedback : Feedback, optional
        Drift-correction loop; ``None`` is open loop (and is evaluated without a per-sample loop).
    calibration : dict, optional
        ``{"gyro": M_g, "acc": M_a}`` 3×3 misalignment/scale matrices (and optional ``"gyro_bias"``, ``"acc_bias"``
        3-vectors): ``x ← M (x − b)``.

    Returns
    -------
    DataFrame
        On the log's index with ``roll pitch yaw`` (gyro mechanization) and ``acc_roll acc_pitch`` [rad]; with
        feedback also ``bias_x bias_y bias_z`` [rad/s] (the gyro bias in use). ``attrs`` holds ``fs``,
        ``alignment`` (roll, pitch, yaw [rad] and ``samples``), ``integration`` and ``feedback``.

    Raises
    ------
    ValueError
        For a bad log or argument (the message names it).
    """
    if feedback is not None and not isinstance(feedback, Feedback):
        raise ValueError(f"feedback must be a Feedback or None, got {type(feedback).__name__}")
    if integration is None:
        integration = (feedback.integration if feedback is not None else None) or "trapezoidal"
    pre = prepare(log, integration, latitude_deg, height_m, heading0, gyro_filter, acc_filter, calibration)
    if feedback is None:
        q, bias = open_loop(pre, pre.gyro), None
    else:
        q, bias = closed_loop(pre, feedback)
    roll, pitch, yaw = quat.to_euler(q)
    out = pd.DataFrame({"roll": roll, "pitch": pitch, "yaw": yaw, "acc_roll": pre.acc_angles[:, 0],
                        "acc_pitch": pre.acc_angles[:, 1]}, index=log.index.copy())
    if bias is not None:
        out[["bias_x", "bias_y", "bias_z"]] = bias
    out.attrs.update(fs=pre.fs, integration=integration, feedback=feedback,
                     alignment=dict(roll=pre.extra["roll0"], pitch=pre.extra["pitch0"], yaw=pre.extra["yaw0"],
                                    samples=pre.n_align))
    return out
