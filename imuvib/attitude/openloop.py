"""Open-loop gyro mechanization, evaluated without a Python loop (step 3 of :func:`imuvib.attitude.mechanize`)."""

from __future__ import annotations

import numpy as np

from .. import quaternion as quat
from .events import gap_mask
from .prepare import Prepared

__all__ = ["increments", "open_loop"]


def increments(gyro: np.ndarray, dt: np.ndarray, integration: str) -> np.ndarray:
    """Rotation-vector increments ``(N−1, 3)`` [rad] of the gyro samples.

    Parameters
    ----------
    gyro : ndarray, shape (N, 3)
        Angular rate [rad/s].
    dt : ndarray, shape (N−1,)
        Sample intervals [s].
    integration : {"rectangular", "trapezoidal"}
        ``ω_k Δt_k`` or ``(ω_{k−1} + ω_k) Δt_k / 2``.

    Returns
    -------
    ndarray, shape (N−1, 3)
        Zero over the gaps (:func:`imuvib.attitude.events.gap_mask`), where the rotation is unknown.
    """
    if integration == "rectangular":
        inc = gyro[1:] * dt[:, None]
    else:
        inc = 0.5 * (gyro[1:] + gyro[:-1]) * dt[:, None]
    gaps = gap_mask(dt)
    if gaps.any():
        inc[gaps] = 0.0
    return inc


def open_loop(pre: Prepared, gyro: np.ndarray) -> np.ndarray:
    """Open-loop attitude quaternions ``(N, 4)`` (``C_b^n``) from the (bias-corrected) gyro [rad/s].

    The N-frame rotations by the Earth rate commute, so ``q_k = q(−ω_ie^n (t_k − t_0)) ⊗ q_0 ⊗ Π q(Δθ_j)``, the
    product formed by a blocked scan (:func:`imuvib.quaternion.cumulative_product`).

    Parameters
    ----------
    pre : Prepared
        The prepared log (rule, times, initial attitude, Earth rate).
    gyro : ndarray, shape (N, 3)
        Angular rate [rad/s].

    Returns
    -------
    ndarray, shape (N, 4)
    """
    dq = quat.from_rotvec(increments(gyro, pre.dt, pre.integration))
    body = quat.cumulative_product(np.concatenate([pre.q0[None], dq]))
    earth = quat.from_rotvec(-(pre.t - pre.t[0])[:, None] * pre.w_ie[None, :])
    return quat.normalize(quat.multiply(earth, body))
