"""Attitude mechanization (thesis chapter 3) and the gyro drift-correction feedback (thesis section 4.4).

Conventions: body frame x forward, y right, z down; navigation frame north-east-down (NED); z-y-x Euler angles
roll φ, pitch θ, yaw ψ [rad]; quaternions ``[w, x, y, z]`` for ``C_b^n`` (see :mod:`imuvib.quaternion`). At rest
and level the accelerometers read the specific force ``(0, 0, −g)``.

The mechanization (:func:`mechanize`)
-------------------------------------
1. Optional calibration ``x ← M (x − b)`` per sensor, then the optional filters (each started in steady state on
   the initial rest: the signal is prefixed with :data:`FILTER_PAD` s of its initial mean, which is then dropped).
2. Initial rest: the prefix in which the gyro, low-passed with τ = :data:`ALIGN_TAU` s, stays below
   :data:`ALIGN_RATE` (at most :data:`ALIGN_MAX` s, at least one sample). Coarse alignment of its mean specific
   force gives roll and pitch; yaw is ``heading0``.
3. Gyro mechanization: the increment of sample k is ``ω_k Δt_k`` (rectangular rule) or
   ``(ω_{k−1} + ω_k) Δt_k / 2`` (trapezoidal rule); its rotation-vector quaternion updates the attitude,
   ``q_k = q_ie,k* ⊗ q_{k−1} ⊗ q(Δθ_k)``, where ``q_ie,k`` turns the N-frame by the Earth rate
   ``ω_ie^n = Ω (cos L, 0, −sin L)`` over ``Δt_k`` (the measured Earth rate is removed; transport rate is
   neglected: the vehicle is taken as stationary). Open loop this is evaluated without a Python loop: the
   N-frame rotations commute, so ``q_k = q(−ω_ie^n (t_k − t_0)) ⊗ q_0 ⊗ Π q(Δθ_j)`` with the product formed by
   a blocked scan (:func:`imuvib.quaternion.cumulative_product`).
4. Accelerometer attitude: the initial offset (the part of the mean initial specific force that departs from the
   local normal gravity, along its direction; only when under :data:`OFFSET_MAX` of g) is subtracted, a causal moving average of :data:`ACC_AVERAGE` s is
   applied, and every sample is coarse-aligned.

The feedback (:class:`Feedback`)
--------------------------------
The error between the accelerometer and the gyro attitude is low-pass filtered by ``T(s) = a/(s + a)``, multiplied
by the gain ``k`` [1/s] and fed back into the gyro integration as an angular rate. See :class:`Feedback` for the two
ways of forming the error, the discretisation and the options, and :func:`loop_poles` for the linearised loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import signal

from . import quaternion as quat
from .rotations import wrap_angle
from .earth import EARTH_RATE, earth_rate_ned, normal_gravity

GYRO = ["gyro_x", "gyro_y", "gyro_z"]
ACC = ["acc_x", "acc_y", "acc_z"]
REF = ["ref_roll", "ref_pitch", "ref_yaw"]
ANGLES = ("roll", "pitch", "yaw")

#: Initial-rest detection for the coarse alignment: low-pass time constant [s], rate threshold [rad/s], longest
#: window [s].
ALIGN_TAU = 0.1
ALIGN_RATE = math.radians(2.0)
ALIGN_MAX = 10.0
#: Largest relative departure of the initial specific-force norm from g that is removed as an offset.
OFFSET_MAX = 0.05
#: Length of the accelerometer attitude's short moving average [s].
ACC_AVERAGE = 0.05
#: Steady-state start of the filters: seconds of initial mean put in front of the signal.
FILTER_PAD = 2.0
#: Rest detection for the gyro bias (:class:`Feedback` with ``rest_bias=True``): low-pass τ [s], thresholds on the
#: gyro deviation and the low-passed gyro [rad/s] and on the specific-force deviation [m/s²], minimum duration [s],
#: bias-tracking low-pass τ [s].
REST_TAU = 0.5
REST_GYRO = math.radians(2.0)
REST_ACC = 0.5
REST_MIN = 1.5
REST_BIAS_TAU = 2.0
#: Adaptive gain (``adaptive=True``, after Calusdian, Yun & Bachmann 2011): the gain falls linearly to zero as
#: ``|‖f‖ − g|/g`` goes from 0.02 to 0.06 and as ``‖ω‖`` goes from 1.5 to 4.5 °/s, both low-passed with a time
#: constant of ADAPT_TAU [s] before the norms are taken, so that noise and vibration do not gate the loop. A coordinated turn of 15° of bank
#: (‖f‖ = 1.035 g, a turn rate of a few °/s) is where the accelerometer stops indicating the vertical.
ADAPT_ACC = (0.02, 0.06)
ADAPT_RATE = (math.radians(1.5), math.radians(4.5))
ADAPT_TAU = 0.5

LN9 = math.log(9.0)


# ------------------------------------------------------------------------------------------------- gravity, alignment


def coarse_alignment(acc):
    """Roll and pitch [rad] from specific force: ``(N, 3)`` arrays give arrays, a 3-vector gives floats.

    With body axes x forward, y right, z down, a sensor at rest measures ``f = −C_n^b g^n``:
    ``roll = atan2(−f_y, −f_z)``, ``pitch = atan2(f_x, √(f_y² + f_z²))``. Only the direction of ``f`` matters.
    """
    f = np.asarray(acc, dtype=float)
    if f.shape[-1:] != (3,) or f.ndim > 2:
        raise ValueError(f"acc must be a 3-vector or an (N, 3) array, got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("acc contains NaN or infinite values")
    roll = np.arctan2(-f[..., 1], -f[..., 2])
    pitch = np.arctan2(f[..., 0], np.hypot(f[..., 1], f[..., 2]))
    if f.ndim == 1:
        return float(roll), float(pitch)
    return roll, pitch


# ------------------------------------------------------------------------------------------------------- feedback


@dataclass(frozen=True)
class Feedback:
    """The drift-correction loop of the thesis (Fig. 4.28), with optional extensions.

    Parameters
    ----------
    gain : float
        Feedback strength ``k`` [1/s] (≥ 0): the filtered attitude error [rad] times ``k`` is the corrective
        angular rate [rad/s]. ``0`` disables the correction (the result then equals open loop exactly).
    rise_time : float
        10–90 % rise time ``T_r`` [s] (> 0) of the first-order low-pass ``T(s) = a/(s + a)`` on the error. Its step
        response ``1 − e^{−a t}`` passes 10 % at ``ln(10/9)/a`` and 90 % at ``ln 10/a``, hence ``a = ln 9 / T_r``.
        Discretisation at the log's rate (zero-order hold, exact for a piecewise-constant error):
        ``x_k = α x_{k−1} + (1 − α) e_k`` with ``α = exp(−a Δt_k)``; see :meth:`discrete`.
    bias_gain : float
        Integral gain ``k_b`` [1/s²] (≥ 0) of an on-line gyro-bias estimate ``b``: ``ḃ = −k_b C_n^b v`` where ``v`` is
        the filtered error as an N-frame rate; ``b`` is subtracted from the gyro. The linear loop stays stable for
        ``k_b < a k`` (see :func:`loop_poles`).
    adaptive : bool
        Lower the gain while the specific force departs from gravity or the rotation is fast: the gain is scaled by
        ``w = w_acc · w_rate``, each falling linearly from 1 to 0 over :data:`ADAPT_ACC` (``|‖f‖ − g|/g``) and
        :data:`ADAPT_RATE` (``‖ω‖`` [rad/s]) — after Calusdian, Yun & Bachmann (2011).
    error : {"euler", "navigation"}
        How the error is formed. ``"euler"`` (the thesis): accelerometer roll/pitch minus gyro roll/pitch; the
        filtered Euler errors are fed back as roll and pitch rates (turned into an angular rate about the body x axis
        and the horizontal pitch axis). ``"navigation"``: the un-normalised specific force is rotated into the N-frame
        with the current gyro attitude, ``f_n = C_b^n f``, the error is ``e_n = (f_n/g) × (0, 0, −1)`` (≈ the tilt
        error vector, small-angle), it is filtered in the N-frame and ``k x_n`` is applied as an N-frame rate. Linear
        acceleration then integrates to a bounded velocity, so the filter leaves gravity.
    rest_bias : bool
        Estimate the gyro bias while the sensor is at rest (see :func:`rest_mask`): the gyro is tracked by a
        low-pass of τ = :data:`REST_BIAS_TAU` s during rest and the estimate held otherwise (starting from the mean
        over the initial rest when it is at least :data:`REST_MIN` s long).

    The linearised single-axis loop is ``ε̇ = k x (+ gyro error)``, ``ẋ = a(−ε − x)``: characteristic polynomial
    ``s² + a s + a k``, natural frequency ``√(a k)``, damping ``ζ = ½ √(a / k)``; it oscillates (complex poles) for
    ``k > a/4``. The thesis's ``k = 0.7``, ``T_r = 12 s`` gives ζ ≈ 0.26.
    """

    gain: float = 0.7
    rise_time: float = 20.0
    bias_gain: float = 0.0
    adaptive: bool = False
    error: str = "euler"
    rest_bias: bool = False

    def __init__(self, gain: float = 0.7, rise_time: float = 20.0, *, bias_gain: float = 0.0, adaptive: bool = False,
                 error: str = "euler", rest_bias: bool = False):
        for name, v in (("gain", gain), ("rise_time", rise_time), ("bias_gain", bias_gain)):
            if not isinstance(v, (int, float, np.number)) or not math.isfinite(v):
                raise ValueError(f"Feedback {name} must be a finite number, got {v!r}")
        if gain < 0:
            raise ValueError(f"Feedback gain must be >= 0 [1/s], got {gain}")
        if rise_time <= 0:
            raise ValueError(f"Feedback rise_time must be > 0 [s], got {rise_time}")
        if bias_gain < 0:
            raise ValueError(f"Feedback bias_gain must be >= 0 [1/s²], got {bias_gain}")
        if error not in ("euler", "navigation"):
            raise ValueError(f"Feedback error must be 'euler' or 'navigation', got {error!r}")
        object.__setattr__(self, "gain", float(gain))
        object.__setattr__(self, "rise_time", float(rise_time))
        object.__setattr__(self, "bias_gain", float(bias_gain))
        object.__setattr__(self, "adaptive", bool(adaptive))
        object.__setattr__(self, "error", error)
        object.__setattr__(self, "rest_bias", bool(rest_bias))

    @property
    def a(self) -> float:
        """Corner of the low-pass, ``a = ln 9 / T_r`` [rad/s]."""
        return LN9 / self.rise_time

    @property
    def damping(self) -> float:
        """Damping ratio ``ζ = ½ √(a/k)`` of the linearised continuous loop (``inf`` for ``k = 0``)."""
        return math.inf if self.gain == 0 else 0.5 * math.sqrt(self.a / self.gain)

    def discrete(self, fs: float):
        """``(b, a)`` of the discretised low-pass at ``fs`` [Hz] for ``scipy.signal.lfilter``.

        Zero-order-hold equivalent of ``a/(s + a)``: ``x_k = α x_{k−1} + (1 − α) e_k``, ``α = exp(−a/fs)``.
        """
        if not fs > 0:
            raise ValueError(f"fs must be positive, got {fs}")
        alpha = math.exp(-self.a / fs)
        return np.array([1.0 - alpha]), np.array([1.0, -alpha])

    @classmethod
    def recommended(cls) -> "Feedback":
        """The preset the book recommends for general use (fixed; never tuned on the log at hand).

        Error formed in the N-frame from the un-normalised specific force, gyro bias from rest detection, no
        adaptive gain and no integral term, ``k = 0.5 /s`` with ``T_r = 5 s`` (``a = 0.44 /s``, ζ ≈ 0.47, natural
        frequency ``√(a k)`` ≈ 0.47 rad/s ≈ 0.075 Hz). Chosen while the book was written, from a coarse search
        (k ∈ 0.3…1 /s, ζ ∈ 0.4…0.7) scored on the four BROAD trials (real motion with optical ground truth; mean
        inclination RMSE ≈ 0.71° there, against 0.57° for VQF, on 2026-12-11); chapter 5 scores the preset afresh on
        every build, on the bundled logs and on BROAD when it is present. Long, sustained accelerations that do
        not average out within a few loop periods (coordinated turns of the bundled flight) still bias it: see
        chapter 5 for a slower setting for that case.
        """
        return cls(gain=0.5, rise_time=5.0, error="navigation", rest_bias=True)


def loop_poles(gain, rise_time, fs, *, bias_gain=0.0) -> np.ndarray:
    """Poles (z-plane, per axis) of the linearised, discretised closed loop at the sample rate ``fs`` [Hz].

    Small-angle, level, one axis, sample period ``T = 1/fs``, ``α = exp(−a T)``, ``a = ln 9 / rise_time``; in the
    order of :func:`mechanize`: ``ε_k = ε_{k−1} + T (k x_{k−1} − b_{k−1})``, ``x_k = α x_{k−1} − (1 − α) ε_k``,
    ``b_k = b_{k−1} − k_b T x_k``, where ``ε`` is the gyro attitude error, ``x`` the filtered error and ``b`` the
    integral bias estimate (only with ``bias_gain > 0``). Returns the 2 (or 3) eigenvalues of that map, sorted by
    decreasing modulus. The loop is stable when all ``|z| < 1`` and oscillates when a pair is complex; ``ln(z)·fs``
    gives the continuous-time equivalents, which approach the roots of ``s² + a s + a k`` (times ``s`` plus
    ``a k_b`` with the bias term) as ``fs → ∞``.
    """
    if not (np.isfinite(gain) and gain >= 0):
        raise ValueError(f"gain must be >= 0, got {gain}")
    if not (np.isfinite(rise_time) and rise_time > 0):
        raise ValueError(f"rise_time must be > 0, got {rise_time}")
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be > 0, got {fs}")
    if not (np.isfinite(bias_gain) and bias_gain >= 0):
        raise ValueError(f"bias_gain must be >= 0, got {bias_gain}")
    T = 1.0 / fs
    alpha = math.exp(-LN9 / rise_time * T)
    k, kb, c = float(gain), float(bias_gain), 1.0 - alpha
    # rows: eps_k, x_k, b_k as functions of (eps, x, b)_{k-1}
    A = np.array([
        [1.0, T * k, -T],
        [-c, alpha - c * T * k, c * T],
        [kb * T * c, -kb * T * (alpha - c * T * k), 1.0 - kb * T * c * T],
    ])
    if kb == 0.0:
        A = A[:2, :2]
    z = np.linalg.eigvals(A)
    return z[np.argsort(-np.abs(z), kind="stable")]


# ---------------------------------------------------------------------------------------------- input handling


def _check_log(log) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(log, pd.DataFrame):
        raise ValueError(f"log must be a pandas DataFrame indexed by time, got {type(log).__name__}")
    missing = [c for c in GYRO + ACC if c not in log.columns]
    if missing:
        raise ValueError(f"log is missing column(s) {', '.join(missing)}")
    if len(log) < 2:
        raise ValueError(f"log needs at least 2 samples, got {len(log)}")
    t = np.asarray(log.index, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("log time index contains NaN or infinite values")
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise ValueError(f"log time index must be strictly increasing (row {i}, t={t[i]!r})")
    out = []
    for cols in (GYRO, ACC):
        x = log[cols].to_numpy(dtype=float)
        bad = ~np.isfinite(x)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ValueError(f"log column {cols[j]!r} has a NaN or infinite value at row {i} (t={t[i]!r})")
        out.append(x)
    return t, out[0], out[1]


def _calibrate(gyro, acc, calibration):
    if calibration is None:
        return gyro, acc
    if not isinstance(calibration, dict):
        raise ValueError("calibration must be a dict with optional keys 'gyro', 'acc' (3×3 matrices) and "
                         "'gyro_bias', 'acc_bias' (3-vectors)")
    unknown = set(calibration) - {"gyro", "acc", "gyro_bias", "acc_bias"}
    if unknown:
        raise ValueError(f"unknown calibration key(s) {sorted(unknown)}; allowed: gyro, acc, gyro_bias, acc_bias")
    res = []
    for name, x in (("gyro", gyro), ("acc", acc)):
        m = np.asarray(calibration.get(name, np.eye(3)), dtype=float)
        b = np.asarray(calibration.get(name + "_bias", np.zeros(3)), dtype=float)
        if m.shape != (3, 3) or not np.all(np.isfinite(m)):
            raise ValueError(f"calibration[{name!r}] must be a finite 3×3 matrix, got shape {m.shape}")
        if b.shape != (3,) or not np.all(np.isfinite(b)):
            raise ValueError(f"calibration[{name + '_bias'!r}] must be a finite 3-vector, got shape {b.shape}")
        res.append((x - b) @ m.T)
    return res[0], res[1]


def _apply_filter(filt, x, fs):
    """Apply ``filt.apply(x, axis=0)`` started in steady state on the initial mean (see :data:`FILTER_PAD`)."""
    if filt is None:
        return x
    if not hasattr(filt, "apply"):
        raise ValueError(f"filters must have an .apply(x, axis=0) method, got {type(filt).__name__}")
    n_pad = int(round(FILTER_PAD * fs))
    head = x[: max(1, int(round(0.25 * fs)))].mean(axis=0)
    xp = np.concatenate([np.tile(head, (n_pad, 1)), x])
    y = np.asarray(filt.apply(xp, axis=0), dtype=float)
    if y.shape != xp.shape:
        raise ValueError(f"filter {getattr(filt, 'name', filt)!r} changed the signal shape {xp.shape} -> {y.shape}")
    return y[n_pad:]


def _lowpass(x, tau, dt, init):
    """First-order causal low-pass (ZOH) with time constant ``tau`` [s], started at ``init``."""
    alpha = math.exp(-dt / tau)
    zi = (alpha * np.atleast_1d(init))[None, :]
    y, _ = signal.lfilter([1 - alpha], [1, -alpha], x, axis=0, zi=zi)
    return y


def _align_window(gyro, fs) -> int:
    """Number of samples of the initial rest (see the module docstring)."""
    n = len(gyro)
    head = gyro[: max(1, int(round(0.5 * fs)))].mean(axis=0)
    m = min(n, max(1, int(round(ALIGN_MAX * fs))))
    lp = _lowpass(gyro[:m], ALIGN_TAU, 1.0 / fs, head)
    moving = np.linalg.norm(lp, axis=1) >= ALIGN_RATE
    return max(1, int(np.argmax(moving)) if moving.any() else m)


def rest_mask(gyro, acc, fs) -> np.ndarray:
    """Causal rest detection: True where the sensor has been at rest for at least :data:`REST_MIN` s.

    A sample is a rest candidate when the deviation of the gyro [rad/s] and of the specific force [m/s²] from their
    own low-pass (τ = :data:`REST_TAU` s) stays below :data:`REST_GYRO` and :data:`REST_ACC`, and each component of
    the low-passed gyro below :data:`REST_GYRO` (after VQF's rest detection).
    """
    gyro = np.asarray(gyro, dtype=float)
    acc = np.asarray(acc, dtype=float)
    dt = 1.0 / fs
    lg = _lowpass(gyro, REST_TAU, dt, gyro[0])
    la = _lowpass(acc, REST_TAU, dt, acc[0])
    cand = ((np.linalg.norm(gyro - lg, axis=1) < REST_GYRO) & (np.abs(lg).max(axis=1) < REST_GYRO)
            & (np.linalg.norm(acc - la, axis=1) < REST_ACC))
    # run length of consecutive candidates
    idx = np.arange(len(cand))
    last_break = np.maximum.accumulate(np.where(~cand, idx, -1))
    run = idx - last_break
    return run >= max(1, int(round(REST_MIN * fs)))


def _rest_bias(gyro, rest, fs, init):
    """Gyro bias tracked by a low-pass during rest and held otherwise [rad/s], ``(N, 3)``."""
    n = len(gyro)
    out = np.empty_like(gyro)
    alpha = math.exp(-1.0 / (fs * REST_BIAS_TAU))
    b = np.asarray(init, dtype=float)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rest.astype(np.int8), [0]])))
    pos = 0
    for s, e in zip(edges[::2], edges[1::2]):
        out[pos:s] = b
        y, _ = signal.lfilter([1 - alpha], [1, -alpha], gyro[s:e], axis=0, zi=(alpha * b)[None, :])
        out[s:e] = y
        b = y[-1]
        pos = e
    out[pos:n] = b
    return out


def _moving_average(x, n):
    """Causal moving average of ``n`` samples; the first outputs average what has arrived (thesis ``mov_aver``)."""
    if n <= 1:
        return x
    c = np.cumsum(x, axis=0)
    y = np.empty_like(x)
    y[:n] = c[:n] / np.arange(1, min(n, len(x)) + 1)[:, None]
    y[n:] = (c[n:] - c[:-n]) / n
    return y


@dataclass
class _Prepared:
    t: np.ndarray
    dt: np.ndarray
    fs: float
    gyro: np.ndarray
    acc: np.ndarray  # accelerometer signal after offset removal (no averaging): the N-frame error uses it
    acc_angles: np.ndarray  # (N, 2) roll, pitch
    q0: np.ndarray
    n_align: int
    g: float
    w_ie: np.ndarray
    integration: str
    extra: dict = field(default_factory=dict)


def _prepare(log, integration, latitude_deg, height_m, heading0, gyro_filter, acc_filter, calibration) -> _Prepared:
    if integration not in ("rectangular", "trapezoidal"):
        raise ValueError(f"integration must be 'rectangular' or 'trapezoidal', got {integration!r}")
    if not np.isfinite(heading0):
        raise ValueError(f"heading0 must be finite, got {heading0!r}")
    t, gyro, acc = _check_log(log)
    dt = np.diff(t)
    fs = float(log.attrs.get("fs") or 1.0 / np.median(dt))
    gyro, acc = _calibrate(gyro, acc, calibration)
    gyro = _apply_filter(gyro_filter, gyro, fs)
    acc = _apply_filter(acc_filter, acc, fs)
    g = normal_gravity(latitude_deg, height_m)
    n_align = _align_window(gyro, fs)
    f0 = acc[:n_align].mean(axis=0)
    if np.linalg.norm(f0) < 1e-6 * g:
        raise ValueError("the initial specific force is zero: cannot align (is the accelerometer in m/s²?)")
    roll0, pitch0 = coarse_alignment(f0)
    q0 = quat.from_euler(roll0, pitch0, float(heading0))
    # initial offset: the departure of the mean initial specific force from normal gravity, along its direction;
    # removed only when plausible (within OFFSET_MAX of g), i.e. when the initial window really is at rest
    ratio = np.linalg.norm(f0) / g
    offset = f0 * (1.0 - 1.0 / ratio) if abs(ratio - 1.0) < OFFSET_MAX else np.zeros(3)
    facc = _moving_average(acc - offset, max(1, int(round(ACC_AVERAGE * fs))))
    acc_roll, acc_pitch = coarse_alignment(facc)
    return _Prepared(t=t, dt=dt, fs=fs, gyro=gyro, acc=acc - offset, acc_angles=np.column_stack([acc_roll, acc_pitch]),
                     q0=q0, n_align=n_align, g=g, w_ie=earth_rate_ned(latitude_deg), integration=integration,
                     extra=dict(roll0=roll0, pitch0=pitch0, yaw0=float(heading0)))


def _open_loop(pre: _Prepared, gyro) -> np.ndarray:
    """Open-loop attitude quaternions ``(N, 4)`` from the (bias-corrected) gyro."""
    if pre.integration == "rectangular":
        inc = gyro[1:] * pre.dt[:, None]
    else:
        inc = 0.5 * (gyro[1:] + gyro[:-1]) * pre.dt[:, None]
    dq = quat.from_rotvec(inc)
    body = quat.cumulative_product(np.concatenate([pre.q0[None], dq]))
    earth = quat.from_rotvec(-(pre.t - pre.t[0])[:, None] * pre.w_ie[None, :])
    return quat.normalize(quat.multiply(earth, body))


def _adaptive_weight(pre: _Prepared) -> np.ndarray:
    from scipy.signal import lfilter

    alpha = math.exp(-1.0 / (ADAPT_TAU * pre.fs))

    def lowpass(x):  # causal first order per column, started at the first value (vibration averages out first)
        return lfilter([1 - alpha], [1, -alpha], x, axis=0, zi=alpha * x[:1])[0]

    em = np.abs(np.linalg.norm(lowpass(pre.acc), axis=1) - pre.g) / pre.g
    rate = np.linalg.norm(lowpass(pre.gyro), axis=1)
    wa = np.clip((ADAPT_ACC[1] - em) / (ADAPT_ACC[1] - ADAPT_ACC[0]), 0.0, 1.0)
    wr = np.clip((ADAPT_RATE[1] - rate) / (ADAPT_RATE[1] - ADAPT_RATE[0]), 0.0, 1.0)
    return wa * wr


# ----------------------------------------------------------------------------------------------- the loop engine

# C(p) entries as quadratic forms of the quaternion p: C_ij = Σ_ab Q[i, j, a, b] p_a p_b (unit p).
_Q = np.zeros((3, 3, 4, 4))
for (_i, _j), _terms in {
    (0, 0): [(0, 0, 1), (1, 1, 1), (2, 2, -1), (3, 3, -1)],
    (0, 1): [(1, 2, 2), (0, 3, -2)], (0, 2): [(1, 3, 2), (0, 2, 2)],
    (1, 0): [(1, 2, 2), (0, 3, 2)], (1, 1): [(0, 0, 1), (1, 1, -1), (2, 2, 1), (3, 3, -1)],
    (1, 2): [(2, 3, 2), (0, 1, -2)], (2, 0): [(1, 3, 2), (0, 2, -2)], (2, 1): [(2, 3, 2), (0, 1, 2)],
    (2, 2): [(0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, 1)],
}.items():
    for _a, _b, _c in _terms:
        _Q[_i, _j, _a, _b] += _c
# Left multiplication by the pure quaternions (0, e_x), (0, e_y), (0, e_z): (0, e_i) ⊗ p = L[i] @ p.
_L = np.array([quat.multiply(np.r_[0.0, e], np.eye(4)).T for e in np.eye(3)])


def _conj_matrix(rotvec) -> np.ndarray:
    """4×4 matrix of ``p ↦ r ⊗ p ⊗ r*`` for the rotation vector ``rotvec``."""
    r = quat.from_rotvec(rotvec)
    return quat.multiply(quat.multiply(r, np.eye(4)), quat.conjugate(r)).T


def _run_loop(pre: _Prepared, G, gains, rise_times, bias_gains, mode, weight, ref=None, store=True):
    """Closed-loop mechanization for P parameter sets at once.

    The attitude is written ``q_k = p_k ⊗ G_k`` with ``G`` the open-loop attitude; ``p`` is the accumulated N-frame
    correction, updated per sample by ``p_k = q(T u_k) ⊗ q_ie* ⊗ p_{k−1} ⊗ q_ie`` with ``u_k`` the corrective N-frame
    rate from the state after sample k−1. Returns ``(p, b)`` with ``p`` of shape ``(N, 4)`` for P = 1 when
    ``store``, or the sums of squared wrapped errors against ``ref`` ``(N, 2)`` (roll, pitch; NaN skipped) and
    their counts.
    """
    n = len(G)
    P = len(gains)
    gains = np.asarray(gains, float)
    a = LN9 / np.asarray(rise_times, float)
    kb = np.asarray(bias_gains, float)
    use_bias = bool(np.any(kb > 0))
    dt = pre.dt
    uniform = np.allclose(dt, dt[0], rtol=1e-9, atol=0)
    T0 = float(dt[0])
    alpha0 = np.exp(-a * T0)
    CG = quat.to_dcm(G)  # (N, 3, 3)
    # coefficients of C(q_k) = C(p) C(G_k) as quadratic forms of p: K_k[i, j, ab] = Σ_m Q[i, m, ab] CG_k[m, j]
    Qf = _Q.reshape(3, 3, 16)
    Me = _conj_matrix(-pre.w_ie * T0)
    ML = np.concatenate([Me, np.einsum("iab,bc->iac", _L, Me).reshape(12, 4)])  # (16, 4)
    facc = pre.acc / pre.g
    acc_ang = pre.acc_angles
    p = np.zeros((4, P))
    p[0] = 1.0
    x = np.zeros((3, P))  # filtered error as an N-frame rate direction
    xe = np.zeros((2, P))  # filtered Euler errors (mode "euler")
    b = np.zeros((3, P))
    if store:
        p_out = np.empty((n, 4, P))
        b_out = np.empty((n, 3, P)) if use_bias else None
    else:
        sq = np.zeros((2, P))
        cnt = np.zeros(2)
    half_gain = 0.5 * gains
    for k in range(n):
        if k > 0:
            Tk = dt[k - 1]
            if not uniform:
                Me_k = _conj_matrix(-pre.w_ie * Tk)
                ML = np.concatenate([Me_k, np.einsum("iab,bc->iac", _L, Me_k).reshape(12, 4)])
            # corrective N-frame rate u from the state after sample k-1 (x: N-frame rate direction)
            h = (half_gain * (weight[k - 1] * Tk)) * x
            if use_bias:
                h -= (0.5 * Tk) * np.einsum("ijp,jp->ip", Cq, b)
            m = ML @ p
            p = m[:4] + (h[:, None, :] * m[4:].reshape(3, 4, P)).sum(0)
            p /= np.sqrt((p * p).sum(0))
        # attitude C(q_k) = C(p_k) C(G_k)
        pp = (p[:, None, :] * p[None, :, :]).reshape(16, P)
        K = np.einsum("imz,mj->ijz", Qf, CG[k]).reshape(9, 16)
        Cq = (K @ pp).reshape(3, 3, P)
        if mode == "navigation":
            fn = np.einsum("ijp,j->ip", Cq[:2], facc[k])
            e = np.stack([-fn[1], fn[0]])
        else:
            roll = np.arctan2(Cq[2, 1], Cq[2, 2])
            pitch = -np.arcsin(np.clip(Cq[2, 0], -1.0, 1.0))
            e = np.stack([wrap_angle(acc_ang[k, 0] - roll), acc_ang[k, 1] - pitch])
        al = alpha0 if uniform or k == 0 else np.exp(-a * dt[k - 1])
        if mode == "navigation":
            x[:2] = al * x[:2] + (1.0 - al) * e
            xf = x
        else:
            # filtered Euler errors, kept in xe; x is the N-frame rate direction they imply
            xe = al * xe + (1.0 - al) * e
            c00, c10, c20 = Cq[0, 0], Cq[1, 0], Cq[2, 0]
            hn = np.sqrt(c00 * c00 + c10 * c10)
            hn = np.where(hn < 1e-12, 1.0, hn)
            x = np.stack([xe[0] * c00 - xe[1] * c10 / hn, xe[0] * c10 + xe[1] * c00 / hn, xe[0] * c20])
            xf = x
        if use_bias and k > 0:
            b -= (kb * dt[k - 1]) * np.einsum("jip,jp->ip", Cq, xf)
        if store:
            p_out[k] = p
            if use_bias:
                b_out[k] = b
        elif ref is not None:
            if mode == "navigation":
                roll = np.arctan2(Cq[2, 1], Cq[2, 2])
                pitch = -np.arcsin(np.clip(Cq[2, 0], -1.0, 1.0))
            r0, r1 = ref[k]
            if r0 == r0:
                sq[0] += wrap_angle(roll - r0) ** 2
                cnt[0] += 1
            if r1 == r1:
                sq[1] += wrap_angle(pitch - r1) ** 2
                cnt[1] += 1
    if store:
        return p_out, b_out
    return sq, cnt


def _run_loop_scalar(pre: _Prepared, G, gain, rise_time, bias_gain, mode, weight):
    """The loop of :func:`_run_loop` for one parameter set, in plain Python floats (the reference version).

    Returns ``(p, b)``: the N-frame correction quaternions ``(N, 4)`` and the integral bias ``(N, 3)`` or None.
    """
    n = len(G)
    a = LN9 / rise_time
    kb = float(bias_gain)
    use_bias = kb > 0
    dt = pre.dt.tolist()
    w_ie = pre.w_ie
    CG = quat.to_dcm(G)
    cg = CG.reshape(n, 9).tolist()
    fg = (np.einsum("nij,nj->ni", CG, pre.acc) / pre.g).tolist()
    acc_ang = pre.acc_angles.tolist()
    wt = np.asarray(weight, float).tolist()
    uniform = np.allclose(pre.dt, pre.dt[0], rtol=1e-9, atol=0)

    def earth(T):
        r = quat.to_dcm(quat.from_rotvec(-w_ie * T)).ravel().tolist()
        return r, math.exp(-a * T)

    (r00, r01, r02, r10, r11, r12, r20, r21, r22), alpha = earth(float(pre.dt[0]))
    exp, sqrt, atan2, asin, pi, tau = math.exp, math.sqrt, math.atan2, math.asin, math.pi, 2 * math.pi
    pw, px, py, pz = 1.0, 0.0, 0.0, 0.0
    x0 = x1 = x2 = 0.0  # N-frame rate direction of the filtered error
    e0f = e1f = 0.0  # filtered Euler errors (mode "euler")
    b0 = b1 = b2 = 0.0
    q00 = q01 = q02 = q10 = q11 = q12 = q20 = q21 = q22 = 0.0
    p_out = [None] * n
    b_out = [None] * n if use_bias else None
    navigation = mode == "navigation"
    for k in range(n):
        if k > 0:
            T = dt[k - 1]
            if not uniform:
                (r00, r01, r02, r10, r11, r12, r20, r21, r22), alpha = earth(T)
            # Earth-rate conjugation of p (w unchanged, vector part rotated)
            px, py, pz = r00 * px + r01 * py + r02 * pz, r10 * px + r11 * py + r12 * pz, r20 * px + r21 * py + r22 * pz
            c = 0.5 * gain * wt[k - 1] * T
            hx, hy, hz = c * x0, c * x1, c * x2
            if use_bias:
                ht = 0.5 * T
                hx -= ht * (q00 * b0 + q01 * b1 + q02 * b2)
                hy -= ht * (q10 * b0 + q11 * b1 + q12 * b2)
                hz -= ht * (q20 * b0 + q21 * b1 + q22 * b2)
            pw, px, py, pz = (pw - hx * px - hy * py - hz * pz, px + hx * pw + hy * pz - hz * py,
                              py - hx * pz + hy * pw + hz * px, pz + hx * py - hy * px + hz * pw)
            s = 1.0 / sqrt(pw * pw + px * px + py * py + pz * pz)
            pw, px, py, pz = pw * s, px * s, py * s, pz * s
        elif not uniform:
            alpha = exp(-a * dt[0])
        p_out[k] = (pw, px, py, pz)
        # C(p)
        xx, yy, zz = px * px, py * py, pz * pz
        xy, xz, yz, wx, wy, wz = px * py, px * pz, py * pz, pw * px, pw * py, pw * pz
        c00, c01, c02 = 1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)
        c10, c11, c12 = 2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)
        c20, c21, c22 = 2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)
        beta = 1.0 - alpha
        if navigation:
            f0, f1, f2 = fg[k]
            fn0 = c00 * f0 + c01 * f1 + c02 * f2
            fn1 = c10 * f0 + c11 * f1 + c12 * f2
            x0 = alpha * x0 - beta * fn1
            x1 = alpha * x1 + beta * fn0
            x2 = 0.0
            if use_bias:
                g00, g01, g02, g10, g11, g12, g20, g21, g22 = cg[k]
                q00, q01, q02 = c00 * g00 + c01 * g10 + c02 * g20, c00 * g01 + c01 * g11 + c02 * g21, c00 * g02 + c01 * g12 + c02 * g22
                q10, q11, q12 = c10 * g00 + c11 * g10 + c12 * g20, c10 * g01 + c11 * g11 + c12 * g21, c10 * g02 + c11 * g12 + c12 * g22
                q20, q21, q22 = c20 * g00 + c21 * g10 + c22 * g20, c20 * g01 + c21 * g11 + c22 * g21, c20 * g02 + c21 * g12 + c22 * g22
        else:
            g00, g01, g02, g10, g11, g12, g20, g21, g22 = cg[k]
            q00, q10, q20 = c00 * g00 + c01 * g10 + c02 * g20, c10 * g00 + c11 * g10 + c12 * g20, c20 * g00 + c21 * g10 + c22 * g20
            q21, q22 = c20 * g01 + c21 * g11 + c22 * g21, c20 * g02 + c21 * g12 + c22 * g22
            if use_bias:
                q01, q02 = c00 * g01 + c01 * g11 + c02 * g21, c00 * g02 + c01 * g12 + c02 * g22
                q11, q12 = c10 * g01 + c11 * g11 + c12 * g21, c10 * g02 + c11 * g12 + c12 * g22
            ar, ap = acc_ang[k]
            er = (ar - atan2(q21, q22) + pi) % tau - pi
            ep = ap + asin(min(1.0, max(-1.0, q20)))
            e0f = alpha * e0f + beta * er
            e1f = alpha * e1f + beta * ep
            hn = sqrt(q00 * q00 + q10 * q10)
            if hn < 1e-12:
                hn = 1.0
            x0 = e0f * q00 - e1f * q10 / hn
            x1 = e0f * q10 + e1f * q00 / hn
            x2 = e0f * q20
        if use_bias:
            if k > 0:
                kt = kb * dt[k - 1]
                b0 -= kt * (q00 * x0 + q10 * x1 + q20 * x2)
                b1 -= kt * (q01 * x0 + q11 * x1 + q21 * x2)
                b2 -= kt * (q02 * x0 + q12 * x1 + q22 * x2)
            b_out[k] = (b0, b1, b2)
    return np.array(p_out), (np.array(b_out) if use_bias else None)


# ------------------------------------------------------------------------------------------------- mechanize


def mechanize(log, *, integration="trapezoidal", latitude_deg=50.08, longitude_deg=14.42, height_m=0.0,
              heading0=0.0, gyro_filter=None, acc_filter=None, feedback=None, calibration=None) -> pd.DataFrame:
    """Attitude mechanization of a log (thesis chapter 3; see the module docstring for the algorithm).

    Parameters
    ----------
    log : DataFrame
        A log (index ``t`` [s]; ``gyro_*`` [rad/s], ``acc_*`` [m/s²]); ``attrs['fs']`` [Hz] if known.
    integration : {"trapezoidal", "rectangular"}
        Rule for the gyro increment.
    latitude_deg, longitude_deg, height_m : float
        Site [°, °, m]: latitude sets the Earth-rate vector and, with height, the normal gravity; longitude does not
        enter the attitude equations (kept for the record).
    heading0 : float
        Initial yaw [rad] (the accelerometers cannot observe it).
    gyro_filter, acc_filter : object with ``apply(x, axis=0)``, optional
        Filters applied to the gyro and accelerometer signals (e.g. from :func:`imuvib.filters.thesis_filters`).
    feedback : Feedback, optional
        Drift-correction loop; ``None`` is open loop (and is evaluated without a per-sample Python loop).
    calibration : dict, optional
        ``{"gyro": M_g, "acc": M_a}`` 3×3 misalignment/scale matrices (and optional ``"gyro_bias"``, ``"acc_bias"``
        3-vectors): ``x ← M (x − b)``.

    Returns
    -------
    DataFrame on the log's index with ``roll pitch yaw`` (gyro mechanization) and ``acc_roll acc_pitch`` [rad];
    with feedback also ``bias_x bias_y bias_z`` [rad/s] (the gyro bias in use). ``attrs`` holds ``fs``,
    ``alignment`` (roll, pitch, yaw [rad] and ``samples``), ``integration`` and ``feedback``.
    """
    if feedback is not None and not isinstance(feedback, Feedback):
        raise ValueError(f"feedback must be a Feedback or None, got {type(feedback).__name__}")
    pre = _prepare(log, integration, latitude_deg, height_m, heading0, gyro_filter, acc_filter, calibration)
    gyro = pre.gyro
    bias = None
    if feedback is not None and feedback.rest_bias:
        bias = _bias_from_rest(pre)
        gyro = gyro - bias
    G = _open_loop(pre, gyro)
    if feedback is not None:
        weight = _adaptive_weight(pre) if feedback.adaptive else np.ones(len(G))
        p, bl = _run_loop_scalar(pre, G, feedback.gain, feedback.rise_time, feedback.bias_gain, feedback.error,
                                 weight)
        q = quat.multiply(p, G)
        total = np.zeros_like(gyro) if bias is None else bias.copy()
        if bl is not None:
            total += bl
        bias = total
    else:
        q = G
    roll, pitch, yaw = quat.to_euler(q)
    out = pd.DataFrame({"roll": roll, "pitch": pitch, "yaw": yaw, "acc_roll": pre.acc_angles[:, 0],
                        "acc_pitch": pre.acc_angles[:, 1]}, index=log.index.copy())
    if bias is not None:
        out[["bias_x", "bias_y", "bias_z"]] = bias
    out.attrs.update(fs=pre.fs, integration=integration, feedback=feedback,
                     alignment=dict(roll=pre.extra["roll0"], pitch=pre.extra["pitch0"], yaw=pre.extra["yaw0"],
                                    samples=pre.n_align))
    return out


def _bias_from_rest(pre: _Prepared) -> np.ndarray:
    rest = rest_mask(pre.gyro, pre.acc, pre.fs)
    w_ie_b = quat.to_dcm(pre.q0).T @ pre.w_ie  # Earth rate seen at the initial attitude
    init = pre.gyro[: pre.n_align].mean(axis=0) - w_ie_b if pre.n_align >= REST_MIN * pre.fs else np.zeros(3)
    return _rest_bias(pre.gyro - w_ie_b, rest, pre.fs, init)


# ------------------------------------------------------------------------------------------------- scoring


def rms_error(est, ref, angles=("roll", "pitch"), *, source="gyro") -> float:
    """RMS [rad] of the wrapped differences between estimated and reference angles, pooled over ``angles``.

    ``est`` has columns ``roll pitch yaw`` (and ``acc_roll acc_pitch``: use ``source="acc"``); ``ref`` has columns
    ``roll pitch yaw`` or ``ref_roll ref_pitch ref_yaw`` (a log). ``angles`` is one name or a sequence; the result
    is ``√(mean over samples and angles of wrap(est − ref)²)``, ignoring samples where the reference is NaN. The two
    frames are aligned on their index (they must share it).
    """
    if isinstance(angles, str):
        angles = (angles,)
    if source not in ("gyro", "acc"):
        raise ValueError(f"source must be 'gyro' or 'acc', got {source!r}")
    if source == "acc" and "yaw" in angles:
        raise ValueError("the accelerometer attitude has no yaw")
    if len(est) != len(ref):
        raise ValueError(f"est and ref differ in length ({len(est)} vs {len(ref)})")
    total, count = 0.0, 0
    for a in angles:
        if a not in ANGLES:
            raise ValueError(f"unknown angle {a!r}; use roll, pitch, yaw")
        ecol = a if source == "gyro" else "acc_" + a
        if ecol not in est.columns:
            raise ValueError(f"est has no column {ecol!r}")
        rcol = a if a in ref.columns else "ref_" + a
        if rcol not in ref.columns:
            raise ValueError(f"ref has no column {a!r} or {'ref_' + a!r}")
        d = wrap_angle(np.asarray(est[ecol], float) - np.asarray(ref[rcol], float))
        ok = np.isfinite(d)
        total += float(np.sum(d[ok] ** 2))
        count += int(ok.sum())
    if count == 0:
        raise ValueError("no finite reference samples to score")
    return math.sqrt(total / count)


def initial_heading(log) -> float:
    """Initial yaw [rad] to start a mechanization with: the log's first finite ``ref_yaw``, else 0.

    The accelerometers cannot observe heading, so without a reference the solution starts at yaw 0 (north).
    """
    if "ref_yaw" in log.columns:
        yaw = np.asarray(log["ref_yaw"], float)
        ok = np.flatnonzero(np.isfinite(yaw))
        if ok.size:
            return float(yaw[ok[0]])
    return 0.0


def reference_angles(log, mech, reference="auto") -> pd.DataFrame:
    """The reference attitude for scoring ``mech`` (a :func:`mechanize` result) of ``log``.

    ``reference``: ``"auto"`` uses the log's ``ref_*`` columns when present, else ``"initial"``: the initial
    accelerometer alignment (``mech.attrs['alignment']``) held constant — the thesis's choice for the RC model;
    ``"log"`` requires the columns. Returns a frame with ``roll pitch yaw`` [rad] and ``attrs['kind']``.
    """
    has = all(c in log.columns for c in REF)
    if reference not in ("auto", "log", "initial"):
        raise ValueError(f"reference must be 'auto', 'log' or 'initial', got {reference!r}")
    if reference == "log" and not has:
        raise ValueError(f"the log has no reference columns {REF}")
    if has and reference in ("auto", "log"):
        ref = pd.DataFrame({a: log["ref_" + a].to_numpy(float) for a in ANGLES}, index=log.index)
        ref.attrs["kind"] = "log"
    else:
        al = mech.attrs["alignment"]
        ref = pd.DataFrame({a: np.full(len(log), al[a]) for a in ANGLES}, index=log.index)
        ref.attrs["kind"] = "initial"
    return ref


# ------------------------------------------------------------------------------------------------- tuning


def tune_feedback(log, *, gains, rise_times, angles=("roll", "pitch"), reference="auto", bias_gain=0.0,
                  adaptive=False, error="euler", rest_bias=False, integration="trapezoidal", latitude_deg=50.08,
                  longitude_deg=14.42, height_m=0.0, heading0=0.0, gyro_filter=None, acc_filter=None,
                  calibration=None, batch=400) -> pd.DataFrame:
    """RMS attitude error of the closed loop over a grid of gains × rise times, and the best pair.

    All grid points run in one pass over the log (the per-sample loop is vectorised across parameter sets, at
    most ``batch`` at a time); the result equals :func:`mechanize` with ``Feedback(gain, rise_time, ...)`` scored
    by :func:`rms_error` against :func:`reference_angles`. ``angles`` ⊆ {roll, pitch}.

    Returns a DataFrame indexed by ``(gain, rise_time)`` with columns ``rms``, ``roll``, ``pitch`` [rad] and
    ``damping`` (ζ of the linear loop); ``attrs['best']`` is ``{"gain", "rise_time", "rms"}`` at the minimum ``rms``.
    """
    gains = np.atleast_1d(np.asarray(gains, float))
    rise_times = np.atleast_1d(np.asarray(rise_times, float))
    if isinstance(angles, str):
        angles = (angles,)
    if not set(angles) <= {"roll", "pitch"} or not angles:
        raise ValueError(f"angles must be a non-empty subset of ('roll', 'pitch'), got {angles!r}")
    grid = [(float(g), float(r)) for g in gains for r in rise_times]
    for g, r in grid:
        Feedback(g, r, bias_gain=bias_gain, adaptive=adaptive, error=error, rest_bias=rest_bias)  # validates
    proto = Feedback(1.0, 1.0, bias_gain=bias_gain, adaptive=adaptive, error=error, rest_bias=rest_bias)
    pre = _prepare(log, integration, latitude_deg, height_m, heading0, gyro_filter, acc_filter, calibration)
    gyro = pre.gyro - _bias_from_rest(pre) if proto.rest_bias else pre.gyro
    G = _open_loop(pre, gyro)
    fake = pd.DataFrame(index=log.index)
    fake.attrs["alignment"] = dict(roll=pre.extra["roll0"], pitch=pre.extra["pitch0"], yaw=pre.extra["yaw0"])
    ref = reference_angles(log, fake, reference)[["roll", "pitch"]].to_numpy()
    weight = _adaptive_weight(pre) if adaptive else np.ones(len(G))
    sq = np.zeros((2, len(grid)))
    cnt = np.zeros(2)
    for s in range(0, len(grid), batch):
        part = grid[s:s + batch]
        sq_p, cnt = _run_loop(pre, G, [g for g, _ in part], [r for _, r in part], [bias_gain] * len(part), error,
                              weight, ref=ref, store=False)
        sq[:, s:s + batch] = sq_p
    if np.any(cnt == 0):
        raise ValueError("no finite reference samples to score")
    rms_axis = np.sqrt(sq / cnt[:, None])
    use = [i for i, a in enumerate(("roll", "pitch")) if a in angles]
    rms = np.sqrt(sq[use].sum(0) / cnt[use].sum())
    idx = pd.MultiIndex.from_tuples(grid, names=["gain", "rise_time"])
    damping = [Feedback(g, r).damping for g, r in grid]
    out = pd.DataFrame({"rms": rms, "roll": rms_axis[0], "pitch": rms_axis[1], "damping": damping}, index=idx)
    i = int(np.argmin(rms))
    out.attrs["best"] = dict(gain=grid[i][0], rise_time=grid[i][1], rms=float(rms[i]))
    out.attrs["reference"] = reference
    return out


__all__ = ["EARTH_RATE", "normal_gravity", "earth_rate_ned", "coarse_alignment", "Feedback", "loop_poles", "mechanize",
           "rms_error", "reference_angles", "tune_feedback", "rest_mask"]
