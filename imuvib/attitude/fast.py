"""The closed loop compiled with numba (compiled on first use, cached on disk): the gyro integration, the
correction, the error filter and the bias in one pass per sample, and the rest-bias estimate in one pass.

It integrates the attitude directly, ``q_k = q(h) ⊗ E ⊗ q_{k−1} ⊗ q(Δθ_k)``, where the reference engine
(:mod:`imuvib.attitude.loop`) writes it as a correction ``p_k`` of the open-loop attitude ``G_k`` (``q_k = p_k ⊗
G_k``): the two forms are equal in exact arithmetic, and the tests hold them to 1e-6 rad. numba is used because the
loop is sequential by nature: each sample's correction depends on the filtered error of the sample before.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .feedback import LN9, SCALE_NORM

__all__ = ["mechanize_fast", "rest_bias_fast", "open_loop_fast"]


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


@njit(cache=True, inline="always")
def _rotvec_quat(vx, vy, vz):
    th = math.sqrt(vx * vx + vy * vy + vz * vz)
    if th < 1e-4:
        s = 0.5 - th * th / 48.0 + th ** 4 / 3840.0
    else:
        s = math.sin(0.5 * th) / th
    return math.cos(0.5 * th), vx * s, vy * s, vz * s


@njit(cache=True, inline="always")
def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@njit(cache=True, inline="always")
def _increment(gyro, k, T, rectangular):
    # the rotation of sample k: q(ω_k T) or q((ω_{k-1} + ω_k) T / 2)
    if rectangular:
        return _rotvec_quat(gyro[k, 0] * T, gyro[k, 1] * T, gyro[k, 2] * T)
    return _rotvec_quat(0.5 * (gyro[k - 1, 0] + gyro[k, 0]) * T, 0.5 * (gyro[k - 1, 1] + gyro[k, 1]) * T,
                        0.5 * (gyro[k - 1, 2] + gyro[k, 2]) * T)


@njit(cache=True, inline="always")
def _correct(qw, qx, qy, qz, C, x, b, c, T, use_bias, h):
    # q <- q(h) ⊗ q, h = c x − T/2 C b (the state after the previous sample; C = C(q_{k-1})), normalised
    for i in range(3):
        h[i] = c * x[i]
        if use_bias:
            h[i] -= 0.5 * T * (C[i, 0] * b[0] + C[i, 1] * b[1] + C[i, 2] * b[2])
    qw, qx, qy, qz = _qmul(1.0, h[0], h[1], h[2], qw, qx, qy, qz)
    s = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return qw * s, qx * s, qy * s, qz * s


@njit(cache=True, inline="always")
def _filter_navigation(C, f, c, x):
    # N-frame error (C f / g) × (0, 0, −1) through the weighted low-pass, in place
    fn0 = C[0, 0] * f[0] + C[0, 1] * f[1] + C[0, 2] * f[2]
    fn1 = C[1, 0] * f[0] + C[1, 1] * f[1] + C[1, 2] * f[2]
    x[0] += c * (-fn1 - x[0])
    x[1] += c * (fn0 - x[1])
    x[2] = 0.0


@njit(cache=True, inline="always")
def _filter_euler(C, acc_roll, acc_pitch, c, xe0, xe1, x):
    # Euler-angle error through the weighted low-pass; x (in place) the N-frame rate direction it implies
    er = (acc_roll - math.atan2(C[2, 1], C[2, 2]) + math.pi) % (2 * math.pi) - math.pi
    ep = acc_pitch + math.asin(min(1.0, max(-1.0, C[2, 0])))
    xe0 += c * (er - xe0)
    xe1 += c * (ep - xe1)
    hn = math.sqrt(C[0, 0] * C[0, 0] + C[1, 0] * C[1, 0])
    if hn < 1e-12:
        hn = 1.0
    x[0] = xe0 * C[0, 0] - xe1 * C[1, 0] / hn
    x[1] = xe0 * C[1, 0] + xe1 * C[0, 0] / hn
    x[2] = xe0 * C[2, 0]
    return xe0, xe1


@njit(cache=True, inline="always")
def _integrate_bias(C, x, kt, b):
    # b <- b − k_b T Cᵀ x, in place
    b0 = b[0] - kt * (C[0, 0] * x[0] + C[1, 0] * x[1] + C[2, 0] * x[2])
    b1 = b[1] - kt * (C[0, 1] * x[0] + C[1, 1] * x[1] + C[2, 1] * x[2])
    b2 = b[2] - kt * (C[0, 2] * x[0] + C[1, 2] * x[1] + C[2, 2] * x[2])
    b[0], b[1], b[2] = b0, b1, b2


@njit(cache=True)
def _mechanize_kernel(dt, gaps, reset, gyro, facc, acc_ang, q0, w_ie, rectangular, wt, gain, a, kb, navigation,
                      q_out, euler_out, b_out, ks, s_norm, s_out, ws):
    n = gyro.shape[0]
    C = np.empty((3, 3))
    h = np.zeros(3)
    x = np.zeros(3)
    b = np.zeros(3)
    xe0 = xe1 = 0.0
    qw, qx, qy, qz = q0[0], q0[1], q0[2], q0[3]
    use_bias = kb > 0.0 or ks > 0.0
    sf = np.zeros(3)  # scale-factor error estimate per body axis
    sig = np.zeros((3, 3))  # sensitivity of the attitude error (N-frame) to sf[j], row j
    xi = np.zeros((3, 3))  # sensitivity of the filtered error x to sf[j]
    r = np.zeros(3)
    alpha = math.exp(-a * dt[0])
    T_last = -1.0
    ew = ex = ey = ez = 0.0
    for k in range(n):
        if k > 0:
            T = dt[k - 1]
            if T != T_last:  # Earth-rate turn of the N-frame over T, and the filter's pole
                ew, ex, ey, ez = _rotvec_quat(-w_ie[0] * T, -w_ie[1] * T, -w_ie[2] * T)
                alpha = math.exp(-a * T)
                T_last = T
            # 1. gyro increment (none over a gap) and Earth turn: q <- E ⊗ q ⊗ q(Δθ)
            if not gaps[k - 1]:
                dw, dx, dy, dz = _increment(gyro, k, T, rectangular)
                qw, qx, qy, qz = _qmul(qw, qx, qy, qz, dw, dx, dy, dz)
            qw, qx, qy, qz = _qmul(ew, ex, ey, ez, qw, qx, qy, qz)
            # 2. correction from the state after sample k-1
            for j in range(3):
                r[j] = b[j] + sf[j] * gyro[k, j]
            qw, qx, qy, qz = _correct(qw, qx, qy, qz, C, x, r, 0.5 * gain * wt[k - 1] * T, T, use_bias, h)
            if ks > 0.0:  # the sensitivities follow the loop's own dynamics, driven by −C e_j ω_j
                for j in range(3):
                    for i in range(3):
                        sig[j, i] += T * (gain * wt[k - 1] * xi[j, i] - C[i, j] * gyro[k, j])
        # 3. attitude, re-levelled after a gap or a saturation
        _dcm(qw, qx, qy, qz, C)
        if reset[k]:
            qw, qx, qy, qz = _level(qw, qx, qy, qz, C, facc[k, 0], facc[k, 1], facc[k, 2])
            _dcm(qw, qx, qy, qz, C)
            x[:] = 0.0
            xe0 = xe1 = 0.0
        # 4. error and its (weighted) low-pass
        c = (1.0 - alpha) * wt[k]
        if navigation:
            _filter_navigation(C, facc[k], c, x)
        else:
            xe0, xe1 = _filter_euler(C, acc_ang[k, 0], acc_ang[k, 1], c, xe0, xe1, x)
        # 5. integral bias and scale factor (normalised gradient step along the sensitivities)
        if use_bias and k > 0:
            _integrate_bias(C, x, kb * dt[k - 1], b)
            if ks > 0.0:
                for j in range(3):
                    xi[j, 0] += c * (-sig[j, 0] - xi[j, 0])
                    xi[j, 1] += c * (-sig[j, 1] - xi[j, 1])
                    nrm = s_norm + xi[j, 0] * xi[j, 0] + xi[j, 1] * xi[j, 1]
                    sf[j] -= ks * ws[k] * dt[k - 1] * (xi[j, 0] * x[0] + xi[j, 1] * x[1]) / nrm
        b_out[k, 0], b_out[k, 1], b_out[k, 2] = b[0], b[1], b[2]
        s_out[k, 0], s_out[k, 1], s_out[k, 2] = sf[0], sf[1], sf[2]
        q_out[k, 0], q_out[k, 1], q_out[k, 2], q_out[k, 3] = qw, qx, qy, qz
        euler_out[k, 0] = math.atan2(C[2, 1], C[2, 2])
        euler_out[k, 1] = -math.asin(min(1.0, max(-1.0, C[2, 0])))
        euler_out[k, 2] = math.atan2(C[1, 0], C[0, 0])


@njit(cache=True)
def _rest_kernel(gyro, acc, fs, tau, th_gyro, th_acc, n_min, bias_tau, init, offset, out):
    # rest detection (rest.rest_mask) and the bias tracked during rest (rest.rest_bias) in one pass
    n = gyro.shape[0]
    al = math.exp(-1.0 / (fs * tau))
    ab = math.exp(-1.0 / (fs * bias_tau))
    lg = gyro[0].copy()
    la = acc[0].copy()
    b = init.copy()
    run = 0
    for k in range(n):
        dg = 0.0
        da = 0.0
        big = False
        for j in range(3):
            lg[j] = al * lg[j] + (1.0 - al) * gyro[k, j]
            la[j] = al * la[j] + (1.0 - al) * acc[k, j]
            dg += (gyro[k, j] - lg[j]) ** 2
            da += (acc[k, j] - la[j]) ** 2
            if abs(lg[j]) >= th_gyro:
                big = True
        if math.sqrt(dg) < th_gyro and math.sqrt(da) < th_acc and not big:
            run += 1
        else:
            run = 0
        if run >= n_min:
            for j in range(3):
                b[j] = ab * b[j] + (1.0 - ab) * (gyro[k, j] - offset[j])
        for j in range(3):
            out[k, j] = b[j]


def rest_bias_fast(gyro: np.ndarray, acc: np.ndarray, fs: float, init, offset) -> np.ndarray:
    """:func:`imuvib.attitude.rest.rest_bias` of :func:`imuvib.attitude.rest.rest_mask`, compiled, in one pass.

    Parameters
    ----------
    gyro : ndarray, shape (N, 3)
        Angular rate for the rest detection [rad/s].
    acc : ndarray, shape (N, 3)
        Specific force [m/s²].
    fs : float
        Sample rate [Hz].
    init : array_like, shape (3,)
        Bias before the first rest [rad/s].
    offset : array_like, shape (3,)
        Subtracted from ``gyro`` before the tracking (the Earth rate) [rad/s].

    Returns
    -------
    ndarray, shape (N, 3)
        The bias of ``gyro − offset`` in use at each sample [rad/s].
    """
    from .rest import REST_ACC, REST_BIAS_TAU, REST_GYRO, REST_MIN, REST_TAU

    out = np.empty_like(gyro)
    _rest_kernel(np.ascontiguousarray(gyro, float), np.ascontiguousarray(acc, float), float(fs), REST_TAU, REST_GYRO,
                 REST_ACC, max(1, int(round(REST_MIN * fs))), REST_BIAS_TAU, np.asarray(init, float),
                 np.asarray(offset, float), out)
    return out


def mechanize_fast(pre, gyro: np.ndarray, feedback, weight: np.ndarray, reset: np.ndarray, gaps: np.ndarray,
                   scale_weight: np.ndarray | None = None):
    """The closed-loop mechanization integrated directly in one compiled pass: ``q_k = q(h) ⊗ E ⊗ q_{k−1} ⊗
    q(Δθ_k)`` (E the Earth-rate turn, h the correction of :mod:`imuvib.attitude.loop`), equal to the reference's
    ``p_k ⊗ G_k`` up to rounding.

    Parameters
    ----------
    pre : Prepared
        The prepared log.
    gyro : ndarray, shape (N, 3)
        Angular rate to integrate (rest bias removed) [rad/s].
    feedback : Feedback
        The loop.
    weight : ndarray, shape (N,)
        Adaptive weight.
    reset, gaps : ndarray of bool, shapes (N,) and (N−1,)
        Re-levelling samples and gap intervals (:mod:`imuvib.attitude.events`).
    scale_weight : ndarray, shape (N,), optional
        Multiplier of the scale-factor step per sample (ones when omitted; the vibration weight squared with
        ``Feedback(vibration=True)``).

    Returns
    -------
    q : ndarray, shape (N, 4)
    euler : ndarray, shape (N, 3)
        Roll, pitch, yaw [rad].
    b : ndarray, shape (N, 3)
        Integral bias [rad/s] (zeros without an integral gain).
    s : ndarray, shape (N, 3)
        Gyro scale-factor error estimate [1] (zeros without a scale-factor gain).
    """
    n = len(gyro)
    q = np.empty((n, 4))
    euler = np.empty((n, 3))
    b = np.empty((n, 3))
    s = np.empty((n, 3))
    ws = np.ones(n) if scale_weight is None else np.ascontiguousarray(scale_weight, float)
    _mechanize_kernel(np.ascontiguousarray(pre.dt, float), gaps, reset, np.ascontiguousarray(gyro, float),
                      np.ascontiguousarray(pre.acc / pre.g), np.ascontiguousarray(pre.acc_angles, float),
                      np.asarray(pre.q0, float), np.asarray(pre.w_ie, float), pre.integration == "rectangular",
                      np.ascontiguousarray(weight, float), feedback.gain, LN9 / feedback.rise_time,
                      feedback.bias_gain, feedback.error == "navigation", q, euler, b, feedback.scale_gain, SCALE_NORM, s,
                      ws)
    return q, euler, b, s


@njit(cache=True)
def _open_loop_kernel(dt, gaps, gyro, q0, w_ie, rectangular, q_out):
    n = gyro.shape[0]
    qw, qx, qy, qz = q0[0], q0[1], q0[2], q0[3]
    q_out[0, 0], q_out[0, 1], q_out[0, 2], q_out[0, 3] = qw, qx, qy, qz
    T_last = -1.0
    ew = ex = ey = ez = 0.0
    for k in range(1, n):
        T = dt[k - 1]
        if T != T_last:
            ew, ex, ey, ez = _rotvec_quat(-w_ie[0] * T, -w_ie[1] * T, -w_ie[2] * T)
            T_last = T
        if not gaps[k - 1]:
            dw, dx, dy, dz = _increment(gyro, k, T, rectangular)
            qw, qx, qy, qz = _qmul(qw, qx, qy, qz, dw, dx, dy, dz)
        qw, qx, qy, qz = _qmul(ew, ex, ey, ez, qw, qx, qy, qz)
        s = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * s, qx * s, qy * s, qz * s
        q_out[k, 0], q_out[k, 1], q_out[k, 2], q_out[k, 3] = qw, qx, qy, qz


def open_loop_fast(pre, gyro: np.ndarray) -> np.ndarray:
    """Open-loop attitude ``(N, 4)`` integrated sample by sample, compiled: ``q_k = E ⊗ q_{k−1} ⊗ q(Δθ_k)``, the
    same as :func:`imuvib.attitude.openloop.open_loop` (a blocked scan) up to rounding.

    Parameters
    ----------
    pre : Prepared
        The prepared log.
    gyro : ndarray, shape (N, 3)
        Angular rate [rad/s].

    Returns
    -------
    ndarray, shape (N, 4)
    """
    from .events import gap_mask

    q = np.empty((len(gyro), 4))
    _open_loop_kernel(np.ascontiguousarray(pre.dt, float), gap_mask(pre.dt), np.ascontiguousarray(gyro, float),
                      np.asarray(pre.q0, float), np.asarray(pre.w_ie, float), pre.integration == "rectangular", q)
    return q
