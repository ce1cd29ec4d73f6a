"""The closed loop, per sample, in plain Python floats: the reference engine the compiled one is tested against.

The attitude is written ``q_k = p_k ⊗ G_k`` with ``G`` the open-loop attitude
(:func:`imuvib.attitude.openloop.open_loop`) and ``p`` the accumulated N-frame correction. Per sample k:

1. **turn** ``p`` with the N-frame (Earth-rate conjugation over ``Δt``; ``G`` already holds the Earth rate);
2. **correct**: ``p ← q(h) ⊗ p`` with the half rotation vector ``h = ½ Δt (w k x − C b)`` from the state after
   sample k−1 (``x`` the filtered error as an N-frame rate direction, ``b`` the integral bias, ``w`` the adaptive
   weight), then normalise;
3. **attitude**: ``C(q_k) = C(p_k) C(G_k)``;
4. **error and filter**: the N-frame error ``e_n = (C(p) C(G) f / g) × (0, 0, −1)`` (or the Euler-angle error of
   the thesis, turned into an N-frame rate direction) through ``x ← x + w (1 − α)(e − x)``;
5. **bias and scale factor**: ``b ← b − k_b Δt C(q_k)ᵀ x`` (with an integral gain) and, with a scale-factor gain,
   the sensitivities ``σ_j ← σ_j + Δt (w k ξ_j − C e_j ω_j)``, ``ξ_j ← ξ_j + w (1 − α)(−σ_j − ξ_j)`` (horizontal
   parts) and ``s_j ← s_j − k_s Δt (ξ_j · x) / (SCALE_NORM + |ξ_j|²)``; step 2 then also removes ``C (s ⊙ ω)``.

At the samples flagged by :func:`imuvib.attitude.events.reset_mask` (after a gap or a saturated gyro), step 3 is
followed by a **re-levelling**: ``p`` is turned by the smallest rotation that brings the specific force onto the
vertical, and the error filter restarts from zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import quaternion as quat
from .events import reset_mask
from .feedback import LN9, SCALE_NORM
from .prepare import Prepared

__all__ = ["LoopInputs", "loop_inputs", "earth_turn", "run_reference"]


@dataclass
class LoopInputs:
    """What the loop engines need of a prepared log and its open-loop attitude ``G``.

    ``dt`` sample intervals [s] ``(N−1,)``; ``uniform`` whether they are all equal; ``gyro`` the rate ``G`` was
    integrated from [rad/s] ``(N, 3)``; ``reset`` the samples where the
    attitude is re-levelled ``(N,)`` (:func:`~imuvib.attitude.events.reset_mask`); ``cg`` ``C(G_k)`` ``(N, 3, 3)``;
    ``fg`` the specific force in the open-loop N-frame over g, ``C(G_k) f_k / g`` ``(N, 3)``; ``acc_angles``
    accelerometer roll and pitch ``(N, 2)`` [rad]; ``w_ie`` the Earth rate in the N-frame [rad/s].
    """

    dt: np.ndarray
    uniform: bool
    gyro: np.ndarray
    reset: np.ndarray
    cg: np.ndarray
    fg: np.ndarray
    acc_angles: np.ndarray
    w_ie: np.ndarray


def loop_inputs(pre: Prepared, G: np.ndarray, gyro: np.ndarray) -> LoopInputs:
    """The :class:`LoopInputs` of a prepared log and its open-loop quaternions ``G`` ``(N, 4)``.

    Parameters
    ----------
    pre : Prepared
        The prepared log.
    G : ndarray, shape (N, 4)
        Open-loop attitude.
    gyro : ndarray, shape (N, 3)
        The angular rate [rad/s] ``G`` was integrated from.

    Returns
    -------
    LoopInputs
    """
    cg = quat.to_dcm(G)
    fg = np.einsum("nij,nj->ni", cg, pre.acc) / pre.g
    uniform = bool(np.allclose(pre.dt, pre.dt[0], rtol=1e-9, atol=0))
    return LoopInputs(dt=np.ascontiguousarray(pre.dt, float), uniform=uniform,
                      gyro=np.ascontiguousarray(gyro, float), reset=reset_mask(pre.dt, pre.gyro),
                      cg=np.ascontiguousarray(cg),
                      fg=np.ascontiguousarray(fg), acc_angles=np.ascontiguousarray(pre.acc_angles, float),
                      w_ie=np.asarray(pre.w_ie, float))


def earth_turn(w_ie: np.ndarray, T: float) -> np.ndarray:
    """Rotation matrix ``C(q(−ω_ie T))`` that turns the correction's vector part over ``T`` [s].

    Parameters
    ----------
    w_ie : ndarray, shape (3,)
        Earth rate in the N-frame [rad/s].
    T : float
        Interval [s].

    Returns
    -------
    ndarray, shape (3, 3)
    """
    return quat.to_dcm(quat.from_rotvec(-np.asarray(w_ie) * T))


# ------------------------------------------------------------------------------------------------ the steps


def _turn(R, p):
    pw, px, py, pz = p
    return (pw, R[0][0] * px + R[0][1] * py + R[0][2] * pz, R[1][0] * px + R[1][1] * py + R[1][2] * pz,
            R[2][0] * px + R[2][1] * py + R[2][2] * pz)


def _half_rotation(c, x, T, Cq, b, s, w):
    h = [c * x[0], c * x[1], c * x[2]]
    if b is not None:
        r = [b[j] + s[j] * w[j] for j in range(3)]
        for i in range(3):
            h[i] -= 0.5 * T * (Cq[i][0] * r[0] + Cq[i][1] * r[1] + Cq[i][2] * r[2])
    return h


def _sensitivities(sig, xi, Cq, w, T, kw):
    """σ_j ← σ_j + T (k w ξ_j − C e_j ω_j): the attitude error's sensitivity to s_j, through the loop."""
    return [[sig[j][i] + T * (kw * xi[j][i] - Cq[i][j] * w[j]) for i in range(3)] for j in range(3)]


def _scale_step(s, sig, xi, x, c, st):
    """ξ_j through the error filter, then the normalised gradient step on s_j."""
    xi = [[xi[j][0] + c * (-sig[j][0] - xi[j][0]), xi[j][1] + c * (-sig[j][1] - xi[j][1]), 0.0] for j in range(3)]
    s = [s[j] - st * (xi[j][0] * x[0] + xi[j][1] * x[1]) / (SCALE_NORM + xi[j][0] ** 2 + xi[j][1] ** 2)
         for j in range(3)]
    return s, xi


def _correct(p, h):
    pw, px, py, pz = p
    hx, hy, hz = h
    pw, px, py, pz = (pw - hx * px - hy * py - hz * pz, px + hx * pw + hy * pz - hz * py,
                      py - hx * pz + hy * pw + hz * px, pz + hx * py - hy * px + hz * pw)
    s = 1.0 / math.sqrt(pw * pw + px * px + py * py + pz * pz)
    return pw * s, px * s, py * s, pz * s


def _dcm(p):
    pw, px, py, pz = p
    xx, yy, zz = px * px, py * py, pz * pz
    xy, xz, yz, wx, wy, wz = px * py, px * pz, py * pz, pw * px, pw * py, pw * pz
    return ((1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)),
            (2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)),
            (2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)))


def _compose(C, D):
    return tuple(tuple(C[i][0] * D[0][j] + C[i][1] * D[1][j] + C[i][2] * D[2][j] for j in range(3)) for i in range(3))


def _level(p, C, f):
    """``p`` turned (N-frame) by the smallest rotation taking ``C f`` onto the up direction ``(0, 0, −1)``."""
    fn = [C[i][0] * f[0] + C[i][1] * f[1] + C[i][2] * f[2] for i in range(3)]
    norm = math.sqrt(fn[0] ** 2 + fn[1] ** 2 + fn[2] ** 2)
    ax, ay = -fn[1] / norm, fn[0] / norm  # (C f/|C f|) × (0, 0, −1)
    s = math.sqrt(ax * ax + ay * ay)
    if s < 1e-12:
        return p
    angle = math.atan2(s, -fn[2] / norm)
    h = math.sin(0.5 * angle) / s
    rw, rx, ry = math.cos(0.5 * angle), ax * h, ay * h
    pw, px, py, pz = p
    return (rw * pw - rx * px - ry * py, rw * px + rx * pw + ry * pz, rw * py - rx * pz + ry * pw,
            rw * pz + rx * py - ry * px)


def _filter_navigation(x, C, f, c):
    """N-frame error ``(f_n/g) × (0, 0, −1) = (−f_n,y, f_n,x, 0)`` through the (weighted) low-pass."""
    fn0 = C[0][0] * f[0] + C[0][1] * f[1] + C[0][2] * f[2]
    fn1 = C[1][0] * f[0] + C[1][1] * f[1] + C[1][2] * f[2]
    return [x[0] + c * (-fn1 - x[0]), x[1] + c * (fn0 - x[1]), 0.0]


def _filter_euler(xe, Cq, acc_angles, c):
    """Euler-angle error (accelerometer minus gyro roll/pitch) through the (weighted) low-pass, and the N-frame rate
    direction it implies (roll about the body x axis, pitch about the horizontal pitch axis)."""
    ar, ap = acc_angles
    er = (ar - math.atan2(Cq[2][1], Cq[2][2]) + math.pi) % (2 * math.pi) - math.pi
    ep = ap + math.asin(min(1.0, max(-1.0, Cq[2][0])))
    xe = (xe[0] + c * (er - xe[0]), xe[1] + c * (ep - xe[1]))
    hn = math.sqrt(Cq[0][0] ** 2 + Cq[1][0] ** 2)
    if hn < 1e-12:
        hn = 1.0
    x = [xe[0] * Cq[0][0] - xe[1] * Cq[1][0] / hn, xe[0] * Cq[1][0] + xe[1] * Cq[0][0] / hn, xe[0] * Cq[2][0]]
    return xe, x


def _integrate_bias(b, Cq, x, kt):
    return [b[j] - kt * (Cq[0][j] * x[0] + Cq[1][j] * x[1] + Cq[2][j] * x[2]) for j in range(3)]


# ------------------------------------------------------------------------------------------------ the engine


def run_reference(inp: LoopInputs, gain: float, rise_time: float, bias_gain: float, navigation: bool,
                  weight: np.ndarray, scale_gain: float = 0.0, scale_weight: np.ndarray | None = None):
    """The closed loop for one parameter set, one sample at a time (steps in the module docstring).

    Parameters
    ----------
    inp : LoopInputs
        See :func:`loop_inputs`.
    gain, rise_time, bias_gain : float
        ``k`` [1/s], ``T_r`` [s], ``k_b`` [1/s²] (see :class:`~imuvib.attitude.Feedback`).
    navigation : bool
        Error formed in the N-frame (else the thesis's Euler-angle error).
    weight : ndarray, shape (N,)
        Adaptive weight per sample (ones for a fixed gain).
    scale_gain : float
        ``k_s`` [1/s] of the scale-factor estimate.
    scale_weight : ndarray, shape (N,), optional
        Multiplier of the scale-factor step per sample (ones when omitted).

    Returns
    -------
    p : ndarray, shape (N, 4)
        The N-frame correction quaternions.
    b, s : ndarray, shape (N, 3), or None
        The integral bias estimate [rad/s] and the scale-factor error estimate [1] (None without an integral or a
        scale-factor gain).
    """
    n = len(inp.cg)
    a = LN9 / rise_time
    kb, ks = float(bias_gain), float(scale_gain)
    dt = inp.dt.tolist()
    gyro = inp.gyro.tolist()
    cg = inp.cg.tolist()
    fg = inp.fg.tolist()
    acc_angles = inp.acc_angles.tolist()
    wt = np.asarray(weight, float).tolist()
    ws = np.ones(n).tolist() if scale_weight is None else np.asarray(scale_weight, float).tolist()
    R, alpha = earth_turn(inp.w_ie, dt[0]).tolist(), math.exp(-a * dt[0])
    p = (1.0, 0.0, 0.0, 0.0)
    x, xe = [0.0, 0.0, 0.0], (0.0, 0.0)
    b = [0.0, 0.0, 0.0] if kb > 0 or ks > 0 else None
    s = [0.0, 0.0, 0.0]
    sig, xi = [[0.0] * 3 for _ in range(3)], [[0.0] * 3 for _ in range(3)]
    Cq = None
    p_out = [None] * n
    b_out = [None] * n
    s_out = [None] * n
    for k in range(n):
        if k > 0:
            T = dt[k - 1]
            if not inp.uniform:
                R, alpha = earth_turn(inp.w_ie, T).tolist(), math.exp(-a * T)
            p = _correct(_turn(R, p), _half_rotation(0.5 * gain * wt[k - 1] * T, x, T, Cq, b, s, gyro[k]))
            if ks > 0:
                sig = _sensitivities(sig, xi, Cq, gyro[k], T, gain * wt[k - 1])
        C = _dcm(p)
        if inp.reset[k]:
            p = _level(p, C, fg[k])
            C = _dcm(p)
            x, xe = [0.0, 0.0, 0.0], (0.0, 0.0)
        Cq = _compose(C, cg[k])
        c = (1.0 - alpha) * wt[k]
        if navigation:
            x = _filter_navigation(x, C, fg[k], c)
        else:
            xe, x = _filter_euler(xe, Cq, acc_angles[k], c)
        if b is not None:
            if k > 0:
                b = _integrate_bias(b, Cq, x, kb * dt[k - 1])
                if ks > 0:
                    s, xi = _scale_step(s, sig, xi, x, c, ks * ws[k] * dt[k - 1])
            b_out[k], s_out[k] = b, s
        p_out[k] = p
    if b is None:
        return np.array(p_out), None, None
    return np.array(p_out), np.array(b_out), np.array(s_out)
