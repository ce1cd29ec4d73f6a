"""The drift-correction loop's parameters (:class:`Feedback`, thesis section 4.4, Fig. 4.28) and its linear analysis
(:func:`loop_poles`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .prepare import INTEGRATIONS

__all__ = ["LN9", "ERRORS", "SCALE_NORM", "Feedback", "loop_poles"]

LN9 = math.log(9.0)
#: Regularisation [rad²] of the scale-factor estimate's normalised step: the step is divided by
#: ``SCALE_NORM + |ξ_j|²``, so an axis that is not turned (ξ_j ≈ 0) is hardly updated.
SCALE_NORM = 1e-2
#: The ways of forming the error (see :class:`Feedback`).
ERRORS = ("euler", "navigation")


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
    scale_gain : float
        Step ``k_s`` [1/s] (≥ 0) of an on-line gyro scale-factor error estimate ``s`` (per body axis; the gyro rate
        is taken as ``(1 − s) ω``, i.e. ``s ⊙ ω`` is removed with the bias). It is a normalised gradient step on
        ``|x|²``: the sensitivities of the attitude error and of ``x`` to ``s_j`` (``σ_j``, ``ξ_j``) follow the
        loop's own linearised dynamics driven by ``−C e_j ω_j``, and ``s_j ← s_j − k_s Δt (ξ_j · x) / (SCALE_NORM +
        |ξ_j|²)``. Only axes that turn while the accelerometers see the tilt are observable; the others stay
        near zero.
    adaptive : bool
        Lower the gain while the specific force departs from gravity or the rotation is fast: the gain is scaled by
        ``w = w_acc · w_rate``, each falling linearly from 1 to 0 over :data:`~imuvib.attitude.ADAPT_ACC`
        (``|‖f‖ − g|/g``) and :data:`~imuvib.attitude.ADAPT_RATE` (``‖ω‖`` [rad/s]) — after Calusdian, Yun &
        Bachmann (2011). The same weight scales the error filter's update, ``x_k = x_{k−1} + w_k (1 − α)(e_k −
        x_{k−1})``, so that the filter is frozen where the loop is paused and does not wind up through a long turn.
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
    vibration : bool
        Weight the accelerometer by the vibration measured on the log itself (issue 29 item 3,
        :mod:`imuvib.attitude.vibration`): the loop is scaled by ``w = min(1, √(S_ref/S_eff))`` from the
        in-band broadband floor and line power of the accelerometer's spectrogram (causal: the last frame that has
        ended), paused while an accelerometer axis clips, and the scale-factor step by ``w²``. On a log without
        vibration ``w = 1`` and the loop is unchanged.
    integration : {None, "rectangular", "trapezoidal"}
        The gyro increment rule the loop was chosen with; :func:`~imuvib.attitude.mechanize` uses it when its own
        ``integration`` argument is left at None (None here: the thesis's trapezoidal rule).

    The linearised single-axis loop is ``ε̇ = k x (+ gyro error)``, ``ẋ = a(−ε − x)``: characteristic polynomial
    ``s² + a s + a k``, natural frequency ``√(a k)``, damping ``ζ = ½ √(a / k)``; it oscillates (complex poles) for
    ``k > a/4``. The thesis's ``k = 0.7``, ``T_r = 12 s`` gives ζ ≈ 0.26.
    """

    gain: float = 0.7
    rise_time: float = 20.0
    bias_gain: float = 0.0
    scale_gain: float = 0.0
    adaptive: bool = False
    error: str = "euler"
    rest_bias: bool = False
    integration: str | None = None
    vibration: bool = False

    def __init__(self, gain: float = 0.7, rise_time: float = 20.0, *, bias_gain: float = 0.0, adaptive: bool = False,
                 error: str = "euler", rest_bias: bool = False, integration: str | None = None,
                 scale_gain: float = 0.0, vibration: bool = False):
        for name, v in (("gain", gain), ("rise_time", rise_time), ("bias_gain", bias_gain),
                        ("scale_gain", scale_gain)):
            if not isinstance(v, (int, float, np.number)) or not math.isfinite(v):
                raise ValueError(f"Feedback {name} must be a finite number, got {v!r}")
        if gain < 0:
            raise ValueError(f"Feedback gain must be >= 0 [1/s], got {gain}")
        if rise_time <= 0:
            raise ValueError(f"Feedback rise_time must be > 0 [s], got {rise_time}")
        if bias_gain < 0:
            raise ValueError(f"Feedback bias_gain must be >= 0 [1/s²], got {bias_gain}")
        if scale_gain < 0:
            raise ValueError(f"Feedback scale_gain must be >= 0 [1/s], got {scale_gain}")
        if error not in ERRORS:
            raise ValueError(f"Feedback error must be 'euler' or 'navigation', got {error!r}")
        if integration is not None and integration not in INTEGRATIONS:
            raise ValueError(f"Feedback integration must be None, 'rectangular' or 'trapezoidal', got {integration!r}")
        object.__setattr__(self, "gain", float(gain))
        object.__setattr__(self, "rise_time", float(rise_time))
        object.__setattr__(self, "bias_gain", float(bias_gain))
        object.__setattr__(self, "scale_gain", float(scale_gain))
        object.__setattr__(self, "adaptive", bool(adaptive))
        object.__setattr__(self, "error", error)
        object.__setattr__(self, "rest_bias", bool(rest_bias))
        object.__setattr__(self, "integration", integration)
        object.__setattr__(self, "vibration", bool(vibration))

    @property
    def a(self) -> float:
        """Corner of the low-pass, ``a = ln 9 / T_r`` [rad/s]."""
        return LN9 / self.rise_time

    @property
    def damping(self) -> float:
        """Damping ratio ``ζ = ½ √(a/k)`` of the linearised continuous loop (``inf`` for ``k = 0``)."""
        return math.inf if self.gain == 0 else 0.5 * math.sqrt(self.a / self.gain)

    def discrete(self, fs: float) -> tuple[np.ndarray, np.ndarray]:
        """``(b, a)`` of the discretised low-pass at ``fs`` [Hz] for ``scipy.signal.lfilter``.

        Zero-order-hold equivalent of ``a/(s + a)``: ``x_k = α x_{k−1} + (1 − α) e_k``, ``α = exp(−a/fs)``.

        Parameters
        ----------
        fs : float
            Sample rate [Hz].

        Returns
        -------
        (b, a) : ndarrays
            Numerator and denominator.

        Raises
        ------
        ValueError
            If ``fs`` is not positive.
        """
        if not fs > 0:
            raise ValueError(f"fs must be positive, got {fs}")
        alpha = math.exp(-self.a / fs)
        return np.array([1.0 - alpha]), np.array([1.0, -alpha])

    @classmethod
    def recommended(cls) -> "Feedback":
        """The preset the book recommends for general use (fixed; never tuned on the log at hand).

        Error formed in the N-frame from the un-normalised specific force, gyro bias from rest detection, the
        rectangular increment rule, the on-line scale-factor estimate (``k_s = 0.03 /s``), no adaptive gain and no
        integral bias term, ``k = 0.7 /s`` with ``T_r = 12 s`` (``a = 0.18 /s``, ζ ≈ 0.26, natural frequency
        ``√(a k)`` ≈ 0.36 rad/s ≈ 0.057 Hz).

        How it was chosen: the grid :func:`imuvib.attitude.tuning.preset_candidates` (144 loops: both increment
        rules, k 0.3…2 /s, T_r 3…30 s, without and with the scale-factor estimate) was scored on the four BROAD
        trials (Laidig et al. 2021; real motion with optical ground truth; inclination RMSE) and this is the loop
        with the lowest mean (0.534° in-sample, against 0.573° for VQF, on 2026-12-17). Scored leave-one-out (each
        trial with the loop chosen on the other three, :func:`imuvib.attitude.leave_one_out`) the same search gives
        0.555°; chapter 5 recomputes both on every build. Long, sustained accelerations that do not average out
        within a few loop periods (coordinated turns of the bundled flight) still bias it: see chapter 5.

        Returns
        -------
        Feedback
        """
        return cls(gain=0.7, rise_time=12.0, error="navigation", rest_bias=True, integration="rectangular",
                   scale_gain=0.03)


def loop_poles(gain: float, rise_time: float, fs: float, *, bias_gain: float = 0.0) -> np.ndarray:
    """Poles (z-plane, per axis) of the linearised, discretised closed loop at the sample rate ``fs`` [Hz].

    Small-angle, level, one axis, sample period ``T = 1/fs``, ``α = exp(−a T)``, ``a = ln 9 / rise_time``; in the
    order of :func:`mechanize`: ``ε_k = ε_{k−1} + T (k x_{k−1} − b_{k−1})``, ``x_k = α x_{k−1} − (1 − α) ε_k``,
    ``b_k = b_{k−1} − k_b T x_k``, where ``ε`` is the gyro attitude error, ``x`` the filtered error and ``b`` the
    integral bias estimate (only with ``bias_gain > 0``). Returns the 2 (or 3) eigenvalues of that map, sorted by
    decreasing modulus. The loop is stable when all ``|z| < 1`` and oscillates when a pair is complex; ``ln(z)·fs``
    gives the continuous-time equivalents, which approach the roots of ``s² + a s + a k`` (times ``s`` plus
    ``a k_b`` with the bias term) as ``fs → ∞``.

    Parameters
    ----------
    gain : float
        ``k`` [1/s], ≥ 0.
    rise_time : float
        ``T_r`` [s], > 0.
    fs : float
        Sample rate [Hz], > 0.
    bias_gain : float
        ``k_b`` [1/s²], ≥ 0.

    Returns
    -------
    ndarray of complex, shape (2,) or (3,)

    Raises
    ------
    ValueError
        For a parameter out of range.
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


