"""The closed loop compiled with numba: the same steps as :func:`imuvib.attitude.loop.run_reference` (see
:mod:`imuvib.attitude.loop`), on arrays, compiled on first use (and cached on disk).

numba is used because the loop is sequential by nature: each sample's correction depends on the filtered error of
the one before it. Its result agrees with the reference engine to rounding (tested to 1e-6 rad).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .feedback import LN9
from .loop import LoopInputs

__all__ = ["run_fast"]


@njit(cache=True, inline="always")
def _earth_turn(w, T, R):
    # R = C(q(−w T)), via the quaternion of the rotation vector −w T
    vx, vy, vz = -w[0] * T, -w[1] * T, -w[2] * T
    ang = math.sqrt(vx * vx + vy * vy + vz * vz)
    if ang > 0.0:
        s = math.sin(0.5 * ang) / ang
        qw, qx, qy, qz = math.cos(0.5 * ang), vx * s, vy * s, vz * s
    else:
        qw, qx, qy, qz = 1.0, 0.0, 0.0, 0.0
    _dcm(qw, qx, qy, qz, R)


@njit(cache=True, inline="always")
def _dcm(pw, px, py, pz, C):
    xx, yy, zz = px * px, py * py, pz * pz
    xy, xz, yz, wx, wy, wz = px * py, px * pz, py * pz, pw * px, pw * py, pw * pz
    C[0, 0], C[0, 1], C[0, 2] = 1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)
    C[1, 0], C[1, 1], C[1, 2] = 2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)
    C[2, 0], C[2, 1], C[2, 2] = 2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)


@njit(cache=True, inline="always")
def _level(pw, px, py, pz, C, f0, f1, f2):
    # p turned by the smallest N-frame rotation that takes C f onto the up direction (0, 0, -1)
    fn0 = C[0, 0] * f0 + C[0, 1] * f1 + C[0, 2] * f2
    fn1 = C[1, 0] * f0 + C[1, 1] * f1 + C[1, 2] * f2
    fn2 = C[2, 0] * f0 + C[2, 1] * f1 + C[2, 2] * f2
    norm = math.sqrt(fn0 * fn0 + fn1 * fn1 + fn2 * fn2)
    ax, ay = -fn1 / norm, fn0 / norm
    s = math.sqrt(ax * ax + ay * ay)
    if s < 1e-12:
        return pw, px, py, pz
    angle = math.atan2(s, -fn2 / norm)
    h = math.sin(0.5 * angle) / s
    rw, rx, ry = math.cos(0.5 * angle), ax * h, ay * h
    return (rw * pw - rx * px - ry * py, rw * px + rx * pw + ry * pz, rw * py - rx * pz + ry * pw,
            rw * pz + rx * py - ry * px)


@njit(cache=True)
def _kernel(dt, uniform, reset, w_ie, cg, fg, acc_ang, wt, gain, a, kb, navigation, p_out, b_out):
    n = cg.shape[0]
    R = np.empty((3, 3))
    C = np.empty((3, 3))
    Cq = np.zeros((3, 3))
    h = np.zeros(3)
    x = np.zeros(3)
    b = np.zeros(3)
    xe0 = xe1 = 0.0
    _earth_turn(w_ie, dt[0], R)
    alpha = math.exp(-a * dt[0])
    pw, px, py, pz = 1.0, 0.0, 0.0, 0.0
    use_bias = kb > 0.0
    for k in range(n):
        if k > 0:
            T = dt[k - 1]
            if not uniform:
                _earth_turn(w_ie, T, R)
                alpha = math.exp(-a * T)
            # 1. turn with the N-frame
            px, py, pz = (R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz, R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz,
                          R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz)
            # 2. correct by the half rotation vector from the state after sample k-1
            c = 0.5 * gain * wt[k - 1] * T
            for i in range(3):
                h[i] = c * x[i]
                if use_bias:
                    h[i] -= 0.5 * T * (Cq[i, 0] * b[0] + Cq[i, 1] * b[1] + Cq[i, 2] * b[2])
            pw, px, py, pz = (pw - h[0] * px - h[1] * py - h[2] * pz, px + h[0] * pw + h[1] * pz - h[2] * py,
                              py - h[0] * pz + h[1] * pw + h[2] * px, pz + h[0] * py - h[1] * px + h[2] * pw)
            s = 1.0 / math.sqrt(pw * pw + px * px + py * py + pz * pz)
            pw, px, py, pz = pw * s, px * s, py * s, pz * s
        # 3. attitude C(q_k) = C(p_k) C(G_k), re-levelled after a gap or a saturation
        _dcm(pw, px, py, pz, C)
        if reset[k]:
            pw, px, py, pz = _level(pw, px, py, pz, C, fg[k, 0], fg[k, 1], fg[k, 2])
            _dcm(pw, px, py, pz, C)
            x[0] = x[1] = x[2] = 0.0
            xe0 = xe1 = 0.0
        for i in range(3):
            for j in range(3):
                Cq[i, j] = C[i, 0] * cg[k, 0, j] + C[i, 1] * cg[k, 1, j] + C[i, 2] * cg[k, 2, j]
        # 4. error and its (weighted) low-pass
        c = (1.0 - alpha) * wt[k]
        if navigation:
            fn0 = C[0, 0] * fg[k, 0] + C[0, 1] * fg[k, 1] + C[0, 2] * fg[k, 2]
            fn1 = C[1, 0] * fg[k, 0] + C[1, 1] * fg[k, 1] + C[1, 2] * fg[k, 2]
            x[0] += c * (-fn1 - x[0])
            x[1] += c * (fn0 - x[1])
            x[2] = 0.0
        else:
            er = (acc_ang[k, 0] - math.atan2(Cq[2, 1], Cq[2, 2]) + math.pi) % (2 * math.pi) - math.pi
            ep = acc_ang[k, 1] + math.asin(min(1.0, max(-1.0, Cq[2, 0])))
            xe0 += c * (er - xe0)
            xe1 += c * (ep - xe1)
            hn = math.sqrt(Cq[0, 0] * Cq[0, 0] + Cq[1, 0] * Cq[1, 0])
            if hn < 1e-12:
                hn = 1.0
            x[0] = xe0 * Cq[0, 0] - xe1 * Cq[1, 0] / hn
            x[1] = xe0 * Cq[1, 0] + xe1 * Cq[0, 0] / hn
            x[2] = xe0 * Cq[2, 0]
        # 5. integral bias
        if use_bias:
            if k > 0:
                kt = kb * dt[k - 1]
                b0 = b[0] - kt * (Cq[0, 0] * x[0] + Cq[1, 0] * x[1] + Cq[2, 0] * x[2])
                b1 = b[1] - kt * (Cq[0, 1] * x[0] + Cq[1, 1] * x[1] + Cq[2, 1] * x[2])
                b2 = b[2] - kt * (Cq[0, 2] * x[0] + Cq[1, 2] * x[1] + Cq[2, 2] * x[2])
                b[0], b[1], b[2] = b0, b1, b2
            b_out[k, 0], b_out[k, 1], b_out[k, 2] = b[0], b[1], b[2]
        p_out[k, 0], p_out[k, 1], p_out[k, 2], p_out[k, 3] = pw, px, py, pz


def run_fast(inp: LoopInputs, gain: float, rise_time: float, bias_gain: float, navigation: bool,
             weight: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The closed loop for one parameter set, compiled (same arguments and result as
    :func:`imuvib.attitude.loop.run_reference`).

    Parameters
    ----------
    inp : LoopInputs
        See :func:`imuvib.attitude.loop.loop_inputs`.
    gain, rise_time, bias_gain : float
        ``k`` [1/s], ``T_r`` [s], ``k_b`` [1/s²].
    navigation : bool
        Error formed in the N-frame (else the thesis's Euler-angle error).
    weight : ndarray, shape (N,)
        Adaptive weight per sample.

    Returns
    -------
    p : ndarray, shape (N, 4)
    b : ndarray, shape (N, 3) or None
    """
    n = len(inp.cg)
    p = np.empty((n, 4))
    b = np.empty((n, 3))
    _kernel(inp.dt, inp.uniform, inp.reset, inp.w_ie, inp.cg, inp.fg, inp.acc_angles,
            np.ascontiguousarray(weight, dtype=float), float(gain), LN9 / float(rise_time), float(bias_gain),
            bool(navigation), p, b)
    return p, (b if bias_gain > 0 else None)
