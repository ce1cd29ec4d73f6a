"""Attitude kinematics shared by the simulator and the mechanization.

Conventions: body frame x forward, y right, z down; navigation frame north-east-down; Euler angles roll φ,
pitch θ, yaw ψ in the z-y-x (yaw, then pitch, then roll) sequence, in rad. ``C_bn`` rotates body vectors into the
navigation frame (v_n = C_bn v_b); its transpose ``C_nb`` rotates navigation vectors into the body frame.
"""

from __future__ import annotations

import numpy as np

__all__ = ["euler_to_dcm", "euler_rates_to_body", "wrap_angle"]


def euler_to_dcm(roll, pitch, yaw) -> np.ndarray:
    """Body-to-navigation DCM ``C_bn`` for Euler angles [rad]; scalars give (3, 3), arrays (N, 3, 3)."""
    roll, pitch, yaw = np.broadcast_arrays(*(np.asarray(a, float) for a in (roll, pitch, yaw)))
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    c = np.empty(roll.shape + (3, 3))
    c[..., 0, 0] = cp * cy
    c[..., 0, 1] = sr * sp * cy - cr * sy
    c[..., 0, 2] = cr * sp * cy + sr * sy
    c[..., 1, 0] = cp * sy
    c[..., 1, 1] = sr * sp * sy + cr * cy
    c[..., 1, 2] = cr * sp * sy - sr * cy
    c[..., 2, 0] = -sp
    c[..., 2, 1] = sr * cp
    c[..., 2, 2] = cr * cp
    return c


def euler_rates_to_body(roll, pitch, droll, dpitch, dyaw) -> np.ndarray:
    """Body angular rate ω_nb^b [rad/s] (N, 3) from Euler angles [rad] and their rates [rad/s]."""
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    p = droll - dyaw * sp
    q = dpitch * cr + dyaw * sr * cp
    r = -dpitch * sr + dyaw * cr * cp
    return np.stack([p, q, r], axis=-1)


def wrap_angle(a):
    """Wrap angles [rad] to [−π, π)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
