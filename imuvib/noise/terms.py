"""The noise-term model: the five IEEE Std 952 terms, the extra processes (first-order Gauss–Markov, sinusoid)
and the result types of a fit.

    σ²(τ) = 3Q²/τ² + N²/τ + (2 ln2/π) B² + K² τ/3 + R² τ²/2  (+ Σ Gauss–Markov + Σ sinusoids).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .intervals import BI_FACTOR, ONE_SIGMA

#: Names of the five IEEE Std 952 terms, in model order.
TERMS = ("quantization", "random_walk", "bias_instability", "rate_random_walk", "rate_ramp")
#: Kinds accepted in ``extra_terms`` of :func:`fit_noise_terms` (each entry adds one process).
EXTRA_KINDS = ("gauss_markov", "sinusoid")
#: Noise exponent α (S ∝ f^α) that each term produces, for the EDF of the planner.
TERM_ALPHA = {"quantization": 2, "random_walk": 0, "bias_instability": -1, "rate_random_walk": -2, "rate_ramp": -2}
_NAN2 = (float("nan"), float("nan"))
_SHORT = {"quantization": "Q", "random_walk": "N", "bias_instability": "B", "rate_random_walk": "K",
          "rate_ramp": "R"}


@dataclass(frozen=True)
class NoiseTerm:
    """One noise term of a fit.

    Attributes
    ----------
    value : float
        Best estimate (``nan`` when the data do not resolve the term).
    low, high : float
        Confidence interval (level of the fit), widened by the misfit. For an unresolved term ``low = 0`` and
        ``high`` = ``bound``.
    tau_range : tuple of float
        Averaging times [s] over which this term supplies at least half the fitted σ² (``(nan, nan)`` if never).
    resolved : bool
        Whether the data resolve the term (the rule of :func:`fit_noise_terms`).
    bound : float
        Model-free upper bound from the data's upper confidence limit (:func:`upper_limit`) over the fit window
        and longer τ; given for every term, the number to quote when the term is not resolved.
    trade_off : str
        For a term the data support (it dominates and its line stays below the data) but that another term or
        extra process can take over: that one's name (e.g. K with ``"rate_ramp"``, B with ``"gauss_markov"``); the
        pair is needed, neither alone. The one of the pair whose refit without the other misfits less is reported
        resolved (its value from that refit), the other not. ``""`` otherwise.
    """

    value: float
    low: float
    high: float
    tau_range: tuple
    resolved: bool = True
    bound: float = float("nan")
    trade_off: str = ""

    @property
    def upper_bound(self) -> bool:
        """True when only an upper bound (``high``) is known."""
        return not self.resolved

    @property
    def quoted(self) -> float:
        """The value when resolved, else the bound (what an export writes)."""
        return self.value if self.resolved else self.bound


@dataclass(frozen=True)
class NoiseTerms:
    """The five IEEE Std 952 terms fitted to an Allan deviation (units of x = the rate's units), with the fit's
    window, goodness of fit and the model-free floor.

    Attributes
    ----------
    quantization : NoiseTerm
        Q [x·s] (σ = √3·Q/τ).
    random_walk : NoiseTerm
        N [x·√s] (σ = N/√τ; angle or velocity random walk; = the white-noise density in x/√Hz).
    bias_instability : NoiseTerm
        B [x] from the fit (σ_flat = 0.664·B).
    rate_random_walk : NoiseTerm
        K [x/√s] (σ = K·√(τ/3)).
    rate_ramp : NoiseTerm
        R [x/s] (σ = R·τ/√2).
    adev_min, tau_adev_min : float
        The floor's value [x] and τ [s] (same as ``floor.value``, ``floor.tau_range[0]``).
    coefficients, covariance : ndarray
        Fitted σ² coefficients (Q², N², B², K², R²) and their covariance (delta method from the log fit).
    tau_window, window : tuple of float
        τ range [s] of the fit (τ_min, τ_max).
    confidence : float
        Level of the term intervals.
    chi2 : float
        Σ r² of the standardised log residuals in the window.
    dof : float
        Effective degrees of freedom of ``chi2`` (Satterthwaite, with the correlation of neighbouring ADEV points,
        minus the fitted parameters).
    p_value : float
        Probability of a χ² at least this large if the model were right.
    adequate : bool
        ``p_value`` ≥ :data:`ADEQUATE_P` and every ``|residual|`` within the Bonferroni limit at that level.
    residuals, residual_tau : ndarray
        Standardised residuals (ln σ̂² − ln σ²_model)/sd per τ of the window, and those τ [s].
    floor : NoiseTerm
        ADEV minimum over τ ≤ T/10 with its interval, ``tau_range = (τ, τ)``.
    floor_ieee : float
        floor / 0.664 [x] (IEEE Std 952 reading of B).
    plateau : bool
        Whether the curve is flat (``|slope| < 0.1`` over a 0.5-decade stretch that contains the floor, and below
        0.25 on each half of it) and the fitted B supplies at least 70 % of the fitted variance at the floor; without
        a plateau ``floor_ieee`` is only the upper end of B.
    extra : tuple of dict
        Extra processes fitted (``{"kind": "gauss_markov", "sigma": [x], "tau_c": [s]}``,
        ``{"kind": "sinusoid", "amplitude": [x], "frequency": [Hz]}``).
    extra_terms : tuple of str
        What was asked for (``("auto",)`` for the model selection).
    model : tuple of str
        The chosen model's terms: the resolved IEEE terms, those that trade off against another, and the extra
        processes (``"sinusoid"``, ``"gauss_markov"``, ``"gauss_markov 2"``).
    candidates : tuple of dict
        With ``extra_terms="auto"``: one row per model tried (``model``, ``extra``, ``parameters``, ``window min [s]``,
        ``window max [s]``, ``chi2/dof``, ``p``, ``adequate``, ``admissible``, ``criterion``, ``first passing window
        [s]``, ``chosen``); :attr:`candidate_table` gives it as a DataFrame.
    psd_density : float
        White-noise density [x/√Hz] from the PSD plateau, √(S/2) of the median one-sided PSD S over ``psd_band``
        (set by :func:`imuvib.allan.analyse_log`, which has the samples; NaN otherwise).
    psd_band : tuple of float
        The plateau band [Hz] of ``psd_density``.
    """

    quantization: NoiseTerm
    random_walk: NoiseTerm
    bias_instability: NoiseTerm
    rate_random_walk: NoiseTerm
    rate_ramp: NoiseTerm
    adev_min: float = float("nan")
    tau_adev_min: float = float("nan")
    coefficients: np.ndarray = field(repr=False, default=None)
    covariance: np.ndarray = field(repr=False, default=None)
    tau_window: tuple = _NAN2
    confidence: float = ONE_SIGMA
    chi2: float = float("nan")
    dof: float = float("nan")
    p_value: float = float("nan")
    adequate: bool = False
    residuals: np.ndarray = field(repr=False, default=None)
    residual_tau: np.ndarray = field(repr=False, default=None)
    floor: NoiseTerm = None
    floor_ieee: float = float("nan")
    plateau: bool = False
    extra: tuple = ()
    extra_terms: tuple = ()
    model: tuple = ()
    candidates: tuple = ()
    psd_density: float = float("nan")
    psd_band: tuple = _NAN2

    def __iter__(self):
        return iter((name, getattr(self, name)) for name in TERMS)

    @property
    def window(self) -> tuple:
        """τ range [s] of the fit (τ_min, τ_max)."""
        return self.tau_window

    @property
    def candidate_table(self):
        """:attr:`candidates` as a pandas DataFrame indexed by model (empty without model selection)."""
        import pandas as pd

        df = pd.DataFrame(list(self.candidates))
        return df.set_index("model") if len(df) else df

    @property
    def bias_instability_ieee(self) -> float:
        """Floor / 0.664 [x] (IEEE Std 952 / MathWorks convention for B)."""
        return self.floor_ieee

    def adev(self, tau, terms=None) -> np.ndarray:
        """Fitted Allan deviation at ``tau`` [s]; ``terms`` (names, or ``"extra"``) restricts it to some terms."""
        tau = np.asarray(tau, dtype=float)
        c = np.array(self.coefficients, dtype=float)
        if terms is not None:
            c = np.where(np.array([t in terms for t in TERMS]), c, 0.0)
        var = _design(tau) @ c
        if terms is None or "extra" in terms:
            var = var + sum((_extra_avar(e, tau) for e in self.extra), np.zeros_like(tau))
        return np.sqrt(var)


def _design(tau):
    """Columns of the σ² model: 3/τ², 1/τ, 2ln2/π, τ/3, τ²/2 (coefficients Q², N², B², K², R²)."""
    tau = np.asarray(tau, dtype=float)
    return np.stack([3.0 / tau**2, 1.0 / tau, np.full_like(tau, BI_FACTOR**2), tau / 3.0, tau**2 / 2.0], axis=-1)


# ---- extra processes (first-order Gauss–Markov = AR(1), sinusoid)


def gauss_markov_avar(tau, sigma: float, tau_c: float, fs: float | None = None) -> np.ndarray:
    """Allan variance of a first-order Gauss–Markov process of std ``sigma`` [x] and correlation time ``tau_c`` [s].

    With ``fs`` the exact AR(1) result for cluster size m = τ·fs (φ = exp(−1/(fs·τ_c)), stationary variance σ²):
    AVAR = σ²/m² [m + (2φ(m(1−φ) − (1−φ^m)) − φ(1−φ^m)²)/(1−φ)²]; without ``fs`` (or where m(1−φ) < 10⁻⁴, where
    the two agree to O(1−φ) and the exact form would cancel) the continuous-time form (2σ²τ_c/τ)[1 − (τ_c/2τ)(3 − 4e^(−τ/τ_c) + e^(−2τ/τ_c))].

    Parameters
    ----------
    tau : array_like
        Averaging times [s].
    sigma : float
        Stationary standard deviation of the process [x].
    tau_c : float
        Correlation time [s].
    fs : float, optional
        Sample rate [Hz] for the exact discrete (AR(1)) form.

    Returns
    -------
    ndarray
        Allan variance [x²].
    """
    tau = np.asarray(tau, dtype=float)
    x = tau / tau_c
    with np.errstate(all="ignore"):
        cont = np.where(x < 1e-3, x**2 / 3 - x**3 / 4,
                        1 - (3 - 4 * np.exp(-x) + np.exp(-2 * x)) / (2 * np.maximum(x, 1e-300)))
        out = 2 * sigma**2 * tau_c / tau * cont
        if fs is not None:
            m = tau * fs
            u = -math.expm1(-1.0 / (fs * tau_c))
            phi = 1.0 - u
            e = -np.expm1(-m / (fs * tau_c))
            disc = sigma**2 / m**2 * (m + (2 * phi * (m * u - e) - phi * e**2) / u**2)
            out = np.where(m * u >= 1e-4, disc, out)
    return np.maximum(out, 0.0)


def sinusoid_avar(tau, amplitude: float, frequency: float) -> np.ndarray:
    """Allan variance A² sin⁴(πf₀τ)/(πf₀τ)² of a sinusoid of amplitude ``amplitude`` [x] at ``frequency`` [Hz].

    Parameters
    ----------
    tau : array_like
        Averaging times [s].
    amplitude : float
        Amplitude A [x].
    frequency : float
        Frequency f₀ [Hz].

    Returns
    -------
    ndarray
        Allan variance [x²].
    """
    u = np.pi * frequency * np.asarray(tau, dtype=float)
    return amplitude**2 * np.sin(u) ** 4 / u**2


def _extra_avar(e: dict, tau) -> np.ndarray:
    if e["kind"] == "gauss_markov":
        return gauss_markov_avar(tau, e["sigma"], e["tau_c"], e.get("fs"))
    return sinusoid_avar(tau, e["amplitude"], e["frequency"])


__all__ = ["TERMS", "EXTRA_KINDS", "TERM_ALPHA", "NoiseTerm", "NoiseTerms", "gauss_markov_avar", "sinusoid_avar"]
