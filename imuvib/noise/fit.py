"""The noise-term fit: a weighted log-space fit of the term model to an Allan deviation, its window, goodness of
fit, intervals and the resolution rule (see :func:`fit_noise_terms`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.special
import scipy.stats

from .estimator import STOP_RATIO, AllanDeviation
from .intervals import BI_FACTOR, chi2_interval, edf_overlapping
from .terms import (_NAN2, EXTRA_KINDS, TERMS, NoiseTerm, NoiseTerms, _design, gauss_markov_avar,
                    sinusoid_avar)

#: Family-wise one-sided level of the data's upper confidence limit (:func:`upper_limit`), used by the resolution
#: rule and the model-free bounds.
UPPER_LEVEL = 0.977
#: Kept for compatibility: an unresolved term's bound is one-sided at this many sigmas (97.7 %).
UPPER_BOUND_SIGMAS = 2.0
#: Dropping a resolved term must raise the (misfit-scaled) χ² by more than this (≈ 3 σ for one parameter).
RESOLVE_DELTA_CHI2 = 9.0
#: A resolved term supplies at least half the model variance over at least this factor in τ.
RESOLVE_TAU_FACTOR = 2.0
#: Kept for compatibility (old name of the resolution threshold, in standard errors).
RESOLVE_SIGMAS = 2.0
#: Candidate starts of the fit window, in samples (the smallest whose fit passes is used).
TAU_MIN_SAMPLES = (1, 2, 5, 10, 20, 50, 100, 200, 500)
#: The scatter of a term over the passing windows that start within this factor of the chosen start (and in which
#: the term dominates) is added to its interval as a systematic error.
WINDOW_SCATTER_SPAN = 10.0
#: A fit is adequate when its goodness-of-fit p-value is at least this.
ADEQUATE_P = 0.01
#: The floor (ADEV minimum) is searched over τ ≤ T / FLOOR_RATIO only (beyond, 2–3 degrees of freedom remain).
FLOOR_RATIO = 10
#: The curve counts as a plateau around the floor when some stretch of PLATEAU_DECADES that contains the floor has a
#: log-log slope (one straight-line fit over the stretch) below PLATEAU_SLOPE in magnitude.
PLATEAU_SLOPE = 0.1
PLATEAU_DECADES = 0.5
# Correlation of overlapping Allan-variance estimates at two cluster sizes with ratio r ≥ 1, per noise type α:
# ρ = c + (1 − c)·r^(−β). Fitted to Monte-Carlo correlation matrices of 300 realisations of each power-law noise
# (2^15 samples, the default grid): white PM ≈ 0.47 for any distinct pair, white FM 0.5/0.14 at r = 2/4,
# flicker FM 0.65/0.25, random-walk FM 0.86/0.63/0.45 at r = 2/4/8.
_CORR = {2: (0.47, 2.0), 1: (0.25, 1.2), 0: (0.0, 1.1), -1: (0.0, 0.75), -2: (0.0, 0.45)}


def _raw_correlation(tau, alpha):
    """ρ = c + (1 − c)·r^(−β) per pair of τ, the weaker noise type of the two deciding c and β."""
    lt = np.log(tau)
    dist = np.abs(lt[:, None] - lt[None, :])
    a = np.minimum(alpha[:, None], alpha[None, :])
    c = np.zeros_like(dist)
    beta = np.zeros_like(dist)
    for al, (cc, bb) in _CORR.items():
        sel = a == al
        c[sel] = cc
        beta[sel] = bb
    rho = c + (1 - c) * np.exp(-beta * dist)
    np.fill_diagonal(rho, 1.0)
    return rho


# ---- the log-space fit


@dataclass
class _Fit:
    """One weighted log-space fit on one window (internal)."""

    p: np.ndarray          # log parameters: ln c_j (5), then per extra process two logs
    q: float               # Σ r²
    r: np.ndarray          # standardised residuals
    jac: np.ndarray        # d r / d p
    parts: np.ndarray      # σ² of each process at the window's τ (n × (5 + extras))
    kinds: tuple
    dof: float = float("nan")
    scale: float = 1.0     # Satterthwaite scale c of q ≈ c χ²_dof
    p_value: float = float("nan")
    r_max: float = float("nan")  # largest |r| a correct model gives with probability 1 − ADEQUATE_P
    passed: bool = False


def _smoothed_alpha(res) -> np.ndarray:
    """Noise exponents without identification glitches: a running median over 9 τ, then made non-increasing with
    τ (the inertial-sensor terms go from quantization through white noise and flicker to random walks as τ grows;
    with few clusters the lag-1 method can return α = 1 at long τ, which would make the EDF 40× too large)."""
    a = np.asarray(res.alpha, dtype=float)
    pad = np.pad(a, 4, mode="edge")
    med = np.median(np.lib.stride_tricks.sliding_window_view(pad, 9), axis=1).round()
    return np.minimum.accumulate(med).astype(np.int64)


def _fit_edf(res) -> np.ndarray:
    """EDF per τ for the fit: SP 1065 Table 5 on the smoothed noise exponents (overlapping estimator)."""
    if not res.overlapping:
        return np.asarray(res.edf, float)
    return edf_overlapping(_smoothed_alpha(res), res.m, res.n_samples)


def _ln_chi2_stats(edf):
    """Mean and standard deviation of ln(χ²_ν/ν), ν = ``edf`` (digamma/trigamma)."""
    h = np.asarray(edf, float) / 2.0
    return scipy.special.digamma(h) - np.log(h), np.sqrt(scipy.special.polygamma(1, h))


def _process_parts(p, kinds, t, fs):
    """σ² of every process (columns) at τ = ``t`` for log parameters ``p``."""
    cols = [_design(t) * np.exp(p[:5])]
    k = 5
    for kind in kinds:
        a, b = math.exp(p[k]), math.exp(p[k + 1])
        if kind == "gauss_markov":
            cols.append(gauss_markov_avar(t, math.sqrt(a), b, fs)[:, None])
        else:
            cols.append(sinusoid_avar(t, math.sqrt(a), b)[:, None])
        k += 2
    return np.concatenate(cols, axis=1)


#: Relative step of the forward difference in an extra process's log time constant / log frequency (√ε, as
#: scipy's "2-point" Jacobian takes).
_FD_STEP = math.sqrt(np.finfo(float).eps)


def _solve(t, ly, sd, fs, kinds, p0, lo, hi, fixed=()):
    """Minimise Σ((ln σ̂² − ln σ²_model)/sd)² over the log parameters, some held at their lower bound."""
    free = np.ones(len(p0), bool)
    free[list(fixed)] = False
    p_fix = np.where(free, p0, lo)

    def resid(pf):
        p = p_fix.copy()
        p[free] = pf
        return (ly - np.log(np.maximum(_process_parts(p, kinds, t, fs).sum(axis=1), 1e-300))) / sd

    def jac(pf):
        # d r / d ln c = −(share of the process)/sd: exact for the five power-law coefficients and an extra process's
        # variance; an extra process's time constant or frequency by a forward difference of that process alone
        p = p_fix.copy()
        p[free] = pf
        parts = _process_parts(p, kinds, t, fs)
        total = np.maximum(parts.sum(axis=1), 1e-300)
        d = np.empty((len(t), len(p)))
        d[:, :5] = parts[:, :5]
        for j, kind in enumerate(kinds):
            k = 5 + 2 * j
            d[:, k] = parts[:, 5 + j]
            h = _FD_STEP * max(1.0, abs(p[k + 1]))
            a, b = math.sqrt(math.exp(p[k])), math.exp(p[k + 1] + h)
            moved = gauss_markov_avar(t, a, b, fs) if kind == "gauss_markov" else sinusoid_avar(t, a, b)
            d[:, k + 1] = (moved - parts[:, 5 + j]) / h
        return -(d / total[:, None])[:, free] / sd[:, None]

    x0 = np.clip(p0[free], lo[free] + 1e-9, hi[free] - 1e-9)
    sol = scipy.optimize.least_squares(resid, x0, jac=jac, bounds=(lo[free], hi[free]), method="trf", x_scale=1.0,
                                       max_nfev=400 * len(x0))
    p = p_fix.copy()
    p[free] = sol.x
    jac = np.zeros((len(t), len(p0)))
    jac[:, free] = sol.jac
    return _Fit(p=p, q=float(sol.fun @ sol.fun), r=sol.fun, jac=jac, parts=_process_parts(p, kinds, t, fs),
                kinds=tuple(kinds))


def _limits(t, y, kinds, fs, t_all):
    """Bounds of the log parameters: each coefficient from 'negligible everywhere' to '10× the data'."""
    g = _design(t)
    cmax = np.min(y[:, None] / g, axis=0)
    lo = list(np.log(cmax * 1e-10))
    hi = list(np.log(np.max(y[:, None] / g, axis=0) * 10))
    for kind in kinds:
        if kind == "gauss_markov":
            lo += [math.log(y.min() * 1e-8), math.log(t.min() / 20)]
            hi += [math.log(y.max() * 1e4), math.log(t_all.max() * 10)]
        else:
            lo += [math.log(y.min() * 1e-8), math.log(0.1 / t.max())]
            hi += [math.log(y.max() * 1e2), math.log(min(0.5 * fs, 2.0 / t.min()))]
    return np.array(lo), np.array(hi)


def _extra_starts(fit, kind, t, y):
    """Starting points (full log-parameter vectors) for one more process: centred at the largest positive residual
    and at six τ across the window (there carrying the excess of the data over the model, or a fifth of the data);
    for a Gauss–Markov process also one that takes over the white noise (τ_c at the window start), which is how a
    short-τ averaging filter shows."""
    model = fit.parts.sum(axis=1)
    idx = sorted({int(np.argmax(fit.r))} | set(np.linspace(0, len(t) - 1, 6).round().astype(int).tolist()))
    starts = []
    for k in idx:
        excess = max(y[k] - model[k], 0.2 * y[k])
        if kind == "gauss_markov":
            tau_c = t[k] / 1.89
            extra = [math.log(excess / gauss_markov_avar(t[k], 1.0, tau_c)), math.log(tau_c)]
        else:
            extra = [math.log(excess / 0.525), math.log(0.371 / t[k])]
        starts.append(np.concatenate([fit.p, extra]))
    if kind == "gauss_markov":
        tau_c = t[0] / 2
        p = np.concatenate([fit.p, [math.log(0.9 * math.exp(fit.p[1]) / (2 * tau_c)), math.log(tau_c)]])
        p[1] += math.log(0.1)
        starts.append(p)
    return starts


def _fit_window(res, sel, extra_terms, fs):
    """Fit the five terms (and the extra processes, added one at a time) on the τ selected by ``sel``."""
    t = res.tau[sel]
    y = res.adev[sel] ** 2
    bias, sd = _ln_chi2_stats(_fit_edf(res)[sel])
    ly = np.log(y) - bias
    lo, hi = _limits(t, y, (), fs, res.tau)
    cmax = np.min(y[:, None] / _design(t), axis=0)
    best = None
    for frac in (0.3, 0.03):
        f = _solve(t, ly, sd, fs, (), np.log(cmax * frac), lo, hi)
        best = f if best is None or f.q < best.q else best
    for n_kind in range(len(extra_terms)):
        kinds = tuple(extra_terms[:n_kind + 1])
        lo, hi = _limits(t, y, kinds, fs, res.tau)
        tries = [_solve(t, ly, sd, fs, kinds, np.clip(p0, lo, hi), lo, hi)
                 for p0 in _extra_starts(best, kinds[-1], t, y)]
        best = min(tries, key=lambda f: f.q)
    _goodness(best, t, _smoothed_alpha(res)[sel])
    return best, (t, ly, sd, lo, hi)


def _goodness(fit, t, alpha):
    """Effective dof (Satterthwaite with the ADEV-point correlation), scale and p-value of ``fit.q``."""
    R = _raw_correlation(t, alpha)
    n = len(t)
    tr1, tr2 = float(np.trace(R)), float(np.sum(R * R))
    k = len(fit.p)
    fit.scale = tr2 / tr1
    fit.dof = max(1.0, tr1**2 / tr2 * (n - k) / n)
    fit.p_value = float(scipy.stats.chi2.sf(fit.q / fit.scale, fit.dof))
    fit.r_max = float(scipy.stats.norm.isf(ADEQUATE_P / (2 * n)))
    fit.passed = bool(fit.p_value >= ADEQUATE_P and np.max(np.abs(fit.r)) <= fit.r_max)


def _birge(fit) -> float:
    return max(1.0, fit.q / fit.scale / fit.dof)


def _log_cov(fit, t, alpha):
    """Sandwich covariance of the log parameters with the ADEV-point correlation, times the Birge factor."""
    J = fit.jac
    M = np.linalg.pinv(J.T @ J)
    return M @ J.T @ _raw_correlation(t, alpha) @ J @ M * _birge(fit)  # (an eigendecomposition costs more than the fit)


def upper_limit(adev: AllanDeviation, *, axis: int = 0, tau_min: float | None = None) -> np.ndarray:
    """The data's upper confidence limit per τ, at a family-wise one-sided level of :data:`UPPER_LEVEL`.

    A line (a term of a fit, or a bound) is "below the data" when it stays under this curve at every τ. Over a
    whole curve a per-point 97.7 % limit would be crossed somewhere by the true curve itself most of the time, so
    the per-point level is 1 − 0.023/n for the n points from ``tau_min`` on (Bonferroni; conservative, as the
    points are correlated). The EDF come from the noise exponents after a running median over 9 τ and made
    non-increasing with τ (see :func:`fit_noise_terms`), so that mis-identified points do not make their
    intervals too narrow.

    Parameters
    ----------
    adev : AllanDeviation
        Result of :func:`allan_deviation`.
    axis : int
        Column.
    tau_min : float, optional
        First τ [s] of the stretch the limit is used on (default: the whole curve).

    Returns
    -------
    ndarray
        Upper limit per τ of ``adev.tau`` [units of x].
    """
    res = adev.column(axis)
    use = res.tau >= (res.tau[0] if tau_min is None else tau_min * (1 - 1e-9))
    tail = (1 - UPPER_LEVEL) / max(1, int(use.sum()))
    edf = _fit_edf(res)
    return res.adev * np.sqrt(edf / scipy.stats.chi2.ppf(tail, edf))


def _upper_limit(res, tau_min=None):
    return upper_limit(res, tau_min=tau_min)


def _model_free_bounds(tau, hi) -> np.ndarray:
    """Largest value of each term whose line stays below ``hi`` at every τ given (Q, N, B, K, R)."""
    return np.array([np.min(hi * tau / math.sqrt(3)), np.min(hi * np.sqrt(tau)), np.min(hi / BI_FACTOR),
                     np.min(hi * np.sqrt(3 / tau)), np.min(hi * math.sqrt(2) / tau)])


def _dominance(parts, t, j):
    """τ range where process ``j`` supplies ≥ half the model σ², and its extent as a ratio."""
    share = parts[:, j] / np.maximum(parts.sum(axis=1), 1e-300)
    dom = share >= 0.5
    if not dom.any():
        return _NAN2, 1.0
    rng = (float(t[dom].min()), float(t[dom].max()))
    return rng, rng[1] / rng[0]


def _is_resolved(j, fit, window_data, res, upper, fs):
    """The resolution rule: needed (Δχ²), dominant over ≥ 2× in τ, line below the data's upper limit."""
    t, ly, sd, lo, hi = window_data
    _, extent = _dominance(fit.parts, t, j)
    if extent < RESOLVE_TAU_FACTOR:
        return False
    longer = res.tau >= t[0]
    line = _design(res.tau[longer])[:, j] * math.exp(fit.p[j])
    if np.any(np.sqrt(line) > upper[longer]):
        return False
    dropped = _solve(t, ly, sd, fs, fit.kinds, fit.p, lo, hi, fixed=(j,))
    return (dropped.q - fit.q) / (fit.scale * _birge(fit)) > RESOLVE_DELTA_CHI2


def _floor(res, confidence):
    """ADEV minimum over τ ≤ T/10 with its interval, and the plateau flag."""
    T = res.n_samples / res.fs
    ok = np.flatnonzero(res.tau <= T / FLOOR_RATIO)
    if not len(ok):
        ok = np.arange(len(res.tau))
    k = int(ok[np.argmin(res.adev[ok])])
    lo, hi = chi2_interval(res.adev[k], res.edf[k], confidence)
    floor = NoiseTerm(float(res.adev[k]), float(lo), float(hi), (float(res.tau[k]),) * 2, True,
                      float(_upper_limit(res)[k]))
    lt, la = np.log10(res.tau), np.log10(res.adev)
    plateau = False
    for shift in np.linspace(0.0, PLATEAU_DECADES, 11):  # every 0.5-decade stretch that contains the floor
        w = (lt >= lt[k] - PLATEAU_DECADES + shift - 1e-9) & (lt <= lt[k] + shift + 1e-9)
        if w.sum() >= 4 and lt[w].max() - lt[w].min() >= PLATEAU_DECADES - 0.05:
            if abs(np.polyfit(lt[w], la[w], 1)[0]) < PLATEAU_SLOPE:
                plateau = True
                break
    return floor, plateau


def _window_candidates(res, tau_min, tau_max, n_par):
    """Windows (boolean masks) to try: the given one, or each start of :data:`TAU_MIN_SAMPLES` to ``tau_max``."""
    T = res.n_samples / res.fs
    top = T / STOP_RATIO * (1 + 1e-9) if tau_max is None else float(tau_max)
    starts = [float(tau_min)] if tau_min is not None else [s / res.fs for s in TAU_MIN_SAMPLES]
    out = []
    for s in starts:
        sel = (res.tau >= s * (1 - 1e-9)) & (res.tau <= top)
        if sel.sum() >= n_par + 4:
            out.append(sel)
    if not out:
        raise ValueError(f"fewer than {n_par + 4} τ of the Allan deviation fall in the fit window "
                         f"[{starts[0]:.4g}, {top:.4g}] s: the record is too short for this fit "
                         f"({res.n_samples} samples)")
    return out


def fit_noise_terms(adev: AllanDeviation, *, axis: int = 0, tau_min: float | None = None,
                    tau_max: float | None = None, extra_terms=(), confidence: float | None = None) -> NoiseTerms:
    """Fit the five IEEE Std 952 terms (and optional extra processes) to an Allan deviation, honestly.

    The steps:

    1. **Window.** τ_max = T/4 (or ``tau_max``); τ_min is ``tau_min`` or, by default, the smallest of
       :data:`TAU_MIN_SAMPLES`/fs whose fit passes the goodness-of-fit test (the on-chip averaging filter and
       vibration lines of a real part make the first samples non-white; there the intervals are 0.1 % wide and a
       few-percent shape mismatch would dominate the fit). If none passes, the largest window that could be
       fitted is used and the fit is flagged ``adequate = False``.
    2. **Fit in log space.** Minimise Σ[(ln σ̂² − b − ln σ²_model)/s]² with s² = ψ₁(ν/2) and b = ψ(ν/2) − ln(ν/2)
       the variance and mean of ln(χ²_ν/ν) (ν = the EDF of each point), over the logarithms of the coefficients
       (positive by construction). Overshoot and undershoot cost the same.
    3. **Goodness of fit.** q = Σ r²; an effective dof from the correlation of neighbouring overlapping ADEV
       points (Satterthwaite, minus the parameters); p-value; ``adequate`` = p ≥ :data:`ADEQUATE_P` and no
       standardised residual beyond the n-point Bonferroni limit at the same level (``|r|`` ≤ Φ⁻¹(1 − 0.01/2n),
       ≈ 3.9 for 100 points): the correlated curve carries few independent pieces of information, so a
       localised misfit at one end (the on-chip filter's roll-off) barely moves the p-value.
    4. **Intervals.** Sandwich covariance of the log coefficients with that correlation, times the Birge factor
       max(1, χ²/dof), plus (automatic window) the scatter of the term over the passing windows that start within
       :data:`WINDOW_SCATTER_SPAN` of the chosen start, in quadrature;
       asymmetric and never negative.
    5. **Resolution.** A term is resolved only if dropping it raises the misfit-scaled χ² by more than
       :data:`RESOLVE_DELTA_CHI2`, it supplies ≥ half the model σ² over at least a factor 2 in τ, and its own line
       stays below the data's upper limit (:func:`upper_limit`, 97.7 % family-wise) at every τ from τ_min on. Otherwise ``value`` is NaN and the
       model-free ``bound`` is quoted: Q ≤ min σ_hi·τ/√3, N ≤ min σ_hi·√τ, B ≤ min σ_hi/0.664,
       K ≤ min σ_hi·√(3/τ), R ≤ min σ_hi·√2/τ.
    6. **Floor.** The ADEV minimum over τ ≤ T/10 with its interval, floor/0.664 and a plateau flag.

    ``extra_terms`` adds, in order, first-order Gauss–Markov processes (exact AR(1) Allan variance,
    :func:`gauss_markov_avar`) and sinusoids (:func:`sinusoid_avar`), e.g. ``("gauss_markov", "sinusoid")`` or
    ``("gauss_markov",) * 3``, for data the five terms cannot describe; each is added to the fit before it from
    several starting points (the best kept, see :func:`_extra_starts`).

    Parameters
    ----------
    adev : AllanDeviation
        Result of :func:`allan_deviation`.
    axis : int
        Column of a multi-column result to fit.
    tau_min, tau_max : float, optional
        τ window [s] of the fit (default: automatic τ_min, τ_max = T/4).
    extra_terms : sequence of str
        Extra processes, each one of :data:`EXTRA_KINDS`.
    confidence : float, optional
        Level of the term intervals (default: the level of ``adev``'s intervals, 68.27 %).

    Returns
    -------
    NoiseTerms

    Raises
    ------
    TypeError
        ``adev`` is not an :class:`AllanDeviation`.
    ValueError
        Unknown extra term, a confidence outside (0, 1), or too few τ in the window.
    """
    if not isinstance(adev, AllanDeviation):
        raise TypeError("fit_noise_terms expects an AllanDeviation (from allan_deviation)")
    extra_terms = (extra_terms,) if isinstance(extra_terms, str) else tuple(extra_terms)
    bad = [e for e in extra_terms if e not in EXTRA_KINDS]
    if bad:
        raise ValueError(f"extra_terms {bad}: each must be one of {EXTRA_KINDS}")
    res = adev.column(axis)
    conf = res.confidence if confidence is None else float(confidence)
    if not 0 < conf < 1:
        raise ValueError(f"confidence must be in (0, 1), got {conf}")
    fs = float(res.fs)
    fits = [(sel,) + _fit_window(res, sel, extra_terms, fs)
            for sel in _window_candidates(res, tau_min, tau_max, 5 + 2 * len(extra_terms))]
    passing = [f for f in fits if f[1].passed]
    sel, fit, wdata = passing[0] if passing else fits[-1]
    return _assemble(res, sel, fit, wdata, passing, conf, extra_terms)


def _assemble(res, sel, fit, wdata, passing, conf, extra_terms) -> NoiseTerms:
    """Intervals, resolution, floor and goodness of fit of the chosen window's fit, as :class:`NoiseTerms`."""
    t = wdata[0]
    fs = float(res.fs)
    z = scipy.stats.norm.ppf(0.5 + conf / 2)
    cov = _log_cov(fit, t, _smoothed_alpha(res)[sel])
    se = np.sqrt(np.maximum(np.diag(cov)[:5], 0.0))
    near = [f for f in passing if f[2][0][0] <= WINDOW_SCATTER_SPAN * t[0]]
    for j in range(5):  # the scatter between windows that pass and measure the term is a systematic error
        vals = [f[1].p[j] for f in near if _dominance(f[1].parts, f[2][0], j)[1] >= RESOLVE_TAU_FACTOR]
        if len(vals) > 1:
            se[j] = math.sqrt(se[j] ** 2 + np.var(vals, ddof=1))
    upper = _upper_limit(res, t[0])
    longer = res.tau >= t[0]
    bounds = _model_free_bounds(res.tau[longer], upper[longer])
    terms = {}
    for j, name in enumerate(TERMS):
        rng, _ = _dominance(fit.parts, t, j)
        if _is_resolved(j, fit, wdata, res, upper, fs):
            v = math.exp(fit.p[j] / 2)
            terms[name] = NoiseTerm(v, v * math.exp(-z * se[j] / 2), v * math.exp(z * se[j] / 2), rng, True,
                                    float(bounds[j]))
        else:
            terms[name] = NoiseTerm(float("nan"), 0.0, float(bounds[j]), rng, False, float(bounds[j]))
    c = np.exp(fit.p[:5])
    extra, k = [], 5
    for kind in fit.kinds:
        a, b = math.exp(fit.p[k] / 2), math.exp(fit.p[k + 1])
        extra.append(dict(kind=kind, sigma=a, tau_c=b, fs=fs) if kind == "gauss_markov"
                     else dict(kind=kind, amplitude=a, frequency=b))
        k += 2
    floor, plateau = _floor(res, conf)
    return NoiseTerms(**terms, adev_min=floor.value, tau_adev_min=floor.tau_range[0], coefficients=c,
                      covariance=cov[:5, :5] * np.outer(c, c), tau_window=(float(t.min()), float(t.max())),
                      confidence=conf, chi2=fit.q / fit.scale, dof=fit.dof, p_value=fit.p_value,
                      adequate=fit.passed, residuals=fit.r, residual_tau=t, floor=floor,
                      floor_ieee=floor.value / BI_FACTOR, plateau=plateau, extra=tuple(extra),
                      extra_terms=tuple(extra_terms))


__all__ = ["UPPER_LEVEL", "UPPER_BOUND_SIGMAS", "RESOLVE_DELTA_CHI2", "RESOLVE_TAU_FACTOR", "RESOLVE_SIGMAS",
           "TAU_MIN_SAMPLES", "WINDOW_SCATTER_SPAN", "ADEQUATE_P", "FLOOR_RATIO", "PLATEAU_SLOPE", "PLATEAU_DECADES",
           "fit_noise_terms", "upper_limit"]
