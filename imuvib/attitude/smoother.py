"""The after-the-fact attitude (``mechanize(log, feedback=..., smoother=True)``): a forward–backward pass of the
drift-correction loop, then a zero-phase correction of what is left.

A log analysed after the flight is at hand as a whole, so the estimate at time t may use the samples after t.
This estimate is **non-causal**; label it so wherever it is shown. Three steps:

1. **Forward pass**: the causal loop (:func:`imuvib.attitude.mechanization.closed_loop`) with the given
   :class:`~imuvib.attitude.Feedback`, except that the on-line scale-factor estimate is left out (``scale_gain =
   0``: on the four BROAD trials it made the smoothed result worse, 0.491° against 0.485° mean, while it helps
   the causal loop).
2. **Backward pass**: the same loop run on the time-reversed log (the gyro negated, the Earth rate negated, the
   rest detection and the rest bias run in reverse time), started from the forward pass's last attitude and bias.
   For a constant gyro bias ``b`` the forward loop settles at the tilt error ``b/k`` and the backward one at
   ``−b/k``; for a tilt ramp of rate ``r`` seen only by the accelerometer the forward one lags by ``r/k`` and the
   backward one leads by as much. The two are averaged sample by sample (normalised quaternion mean; they differ
   by a fraction of a degree).
3. **Zero-phase correction**: the specific force rotated into the N-frame by the averaged attitude gives the
   remaining tilt error ``e_n = (f_n/g) × (0, 0, −1)`` (the loop's own error signal); it is low-passed forward and
   backward (a 2nd-order Bessel low-pass of cut-off :data:`SMOOTHER_CUTOFF` Hz through
   ``scipy.signal.sosfiltfilt``: zero phase, so a ramp passes unchanged) and the attitude is turned by it. Linear
   acceleration integrates to a bounded velocity, so its low-passed part is small; what the gyro left (bias, scale
   factor, lag) is slow and is removed.

The cut-off was chosen on the four BROAD trials by leave-one-out over :data:`SMOOTHER_CUTOFFS` (chapter 5
recomputes the choice and its leave-one-out score). With ``Feedback(vibration=True)`` it is scaled by the median
vibration weight.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import signal

from .. import quaternion as quat
from .events import gap_mask, reset_mask
from .feedback import Feedback
from .prepare import Prepared

__all__ = ["SMOOTHER_CUTOFF", "SMOOTHER_CUTOFFS", "SMOOTHER_ORDER", "Smoothed", "smooth", "reverse_prepared",
           "zero_phase_correction"]

#: Cut-off [Hz] of the zero-phase Bessel low-pass on the remaining tilt error (step 3), and its order.
SMOOTHER_CUTOFF = 0.1
SMOOTHER_ORDER = 2
#: The cut-offs [Hz] the leave-one-out choice of :data:`SMOOTHER_CUTOFF` is made from (chapter 5).
SMOOTHER_CUTOFFS = (0.06, 0.08, 0.1, 0.12, 0.15)


@dataclasses.dataclass
class Smoothed:
    """The passes of :func:`smooth`: attitude quaternions ``C_b^n`` ``(N, 4)`` of the forward (causal) and backward
    passes, their average, and the final smoothed attitude; the gyro bias [rad/s] ``(N, 3)`` each pass used; the
    cut-off [Hz] of the zero-phase correction (0: none)."""

    forward: np.ndarray
    backward: np.ndarray
    average: np.ndarray
    smoothed: np.ndarray
    bias_forward: np.ndarray
    bias_backward: np.ndarray
    cutoff: float = SMOOTHER_CUTOFF


def reverse_prepared(pre: Prepared, q_start: np.ndarray) -> Prepared:
    """The prepared log in reverse time, started at the attitude ``q_start`` (the forward pass's last one).

    Sample ``j`` of the result is sample ``N−1−j`` of ``pre``; the gyro is negated, and so is the Earth rate. With
    the rectangular rule the increment from sample ``k+1`` back to ``k`` is the inverse of ``q(ω_{k+1} Δt)``, so
    the reversed gyro is also shifted by one sample (``g_j = −ω_{N−j}``); the trapezoidal rule needs no shift.

    Parameters
    ----------
    pre : Prepared
        The prepared log.
    q_start : ndarray, shape (4,)
        Attitude at the last sample of ``pre``.

    Returns
    -------
    Prepared
    """
    g = -pre.gyro[::-1]
    if pre.integration == "rectangular":
        g = np.concatenate([g[-1:], g[:-1]])
    return dataclasses.replace(pre, t=-pre.t[::-1], dt=np.ascontiguousarray(pre.dt[::-1]),
                               gyro=np.ascontiguousarray(g), acc=np.ascontiguousarray(pre.acc[::-1]),
                               acc_angles=np.ascontiguousarray(pre.acc_angles[::-1]),
                               q0=np.asarray(q_start, float), n_align=0, w_ie=-np.asarray(pre.w_ie, float))


def _pass(pre: Prepared, gyro: np.ndarray, feedback: Feedback, reset_gyro: np.ndarray) -> np.ndarray:
    """One compiled pass of the loop on ``gyro`` (bias already removed); the attitude ``(N, 4)``."""
    from .fast import mechanize_fast
    from .mechanization import loop_weights

    weight, _ = loop_weights(pre, feedback)
    gaps = gap_mask(pre.dt)
    q, _, _, _ = mechanize_fast(pre, gyro, feedback, weight, reset_mask(pre.dt, reset_gyro, gaps), gaps)
    return q


def zero_phase_correction(pre: Prepared, q: np.ndarray, cutoff: float = SMOOTHER_CUTOFF,
                          order: int = SMOOTHER_ORDER) -> np.ndarray:
    """Step 3 of :mod:`imuvib.attitude.smoother`: ``q`` turned by the zero-phase low-passed N-frame tilt error.

    Parameters
    ----------
    pre : Prepared
        The prepared log (its specific force, gravity and rate).
    q : ndarray, shape (N, 4)
        Attitude ``C_b^n``.
    cutoff : float
        Cut-off [Hz] of the Bessel low-pass (below the Nyquist rate).
    order : int
        Its order (the forward–backward application doubles it).

    Returns
    -------
    ndarray, shape (N, 4)

    Raises
    ------
    ValueError
        For a cut-off not in (0, fs/2).
    """
    if not 0 < cutoff < 0.5 * pre.fs:
        raise ValueError(f"smoother cutoff must be in (0, {0.5 * pre.fs:g}) Hz, got {cutoff!r}")
    fn = np.einsum("nij,nj->ni", quat.to_dcm(q), pre.acc) / pre.g
    e = np.column_stack([-fn[:, 1], fn[:, 0], np.zeros(len(fn))])
    sos = signal.bessel(order, cutoff, fs=pre.fs, output="sos", norm="mag")
    d = signal.sosfiltfilt(sos, e, axis=0, padlen=min(3 * (2 * len(sos) + 1), len(e) - 1))
    return quat.multiply(quat.from_rotvec(d), q)


def smooth(pre: Prepared, feedback: Feedback, *, cutoff: float = SMOOTHER_CUTOFF) -> Smoothed:
    """The forward–backward estimate of a prepared log (the steps in :mod:`imuvib.attitude.smoother`).

    Parameters
    ----------
    pre : Prepared
        The prepared log.
    feedback : Feedback
        The loop of both passes (its ``scale_gain`` is not used). With ``vibration=True`` the passes weight the
        accelerometer by the vibration (:mod:`imuvib.attitude.vibration`) and the cut-off is scaled by the median
        of the forward pass's vibration weight, as the weight scales the loop's own bandwidth (on BROAD with the
        rotor overlay at 2 and 4 g the fixed cut-off let the vibration through).
    cutoff : float
        Cut-off [Hz] of the zero-phase correction.

    Returns
    -------
    Smoothed
    """
    from .fast import rest_bias_fast
    from .mechanization import bias_from_rest, rest_start

    fb = dataclasses.replace(feedback, scale_gain=0.0) if feedback.scale_gain else feedback
    zero = np.zeros_like(pre.gyro)
    bf = bias_from_rest(pre, engine="fast") if fb.rest_bias else zero
    qf = _pass(pre, pre.gyro - bf, fb, pre.gyro)
    if fb.rest_bias:
        w_ie_b, _ = rest_start(pre)
        # the bias of the reversed (negated) gyro, tracked in reverse time from the forward pass's last estimate
        bb = -rest_bias_fast(-pre.gyro[::-1], pre.acc[::-1], pre.fs, -bf[-1], -w_ie_b)[::-1]
    else:
        bb = zero
    rev = reverse_prepared(dataclasses.replace(pre, gyro=pre.gyro - bb), qf[-1])
    qb = _pass(rev, rev.gyro, fb, -pre.gyro[::-1])[::-1]
    sign = np.where(np.einsum("ij,ij->i", qf, qb) < 0, -1.0, 1.0)[:, None]
    qa = quat.normalize(0.5 * (qf + sign * qb))
    if fb.vibration:
        from .vibration import vibration_weight

        cutoff = cutoff * float(np.median(vibration_weight(pre.acc, pre.fs, pre.g, fb.gain, fb.rise_time)))
    qs = zero_phase_correction(pre, qa, cutoff) if cutoff > 0 else qa
    return Smoothed(forward=qf, backward=qb, average=qa, smoothed=qs, bias_forward=bf, bias_backward=bb,
                    cutoff=float(cutoff))
