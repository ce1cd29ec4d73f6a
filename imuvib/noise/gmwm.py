"""The generalized method of wavelet moments (GMWM; Guerrier, Skaloud, Stebler & Victoria-Feser, "Wavelet-variance-
based estimation for composite stochastic processes", JASA 108(503), 2013), over the same term model and model
selection as the Allan fit. Written from the paper (MIT); no code of the AGPL R packages was read.

The Haar wavelet variance at scale m samples is half the Allan variance at τ = m/fs: the MODWT Haar coefficient
is W_t = (x̄_{t−m+1..t} − x̄_{t−2m+1..t−m})/2, so ν²(τ) = E[W²] = σ²_A(τ)/2 (the overlapping estimators agree term by
term: ν̂² = σ̂²_A/2 with the same N − 2m + 1 coefficients, :func:`haar_wavelet_variance` computes it from the
samples). The scales are the dyadic ones, m = 2^(j−1), taken from the Allan deviation's grid (the point nearest
each power of two, within a factor √2).

Estimator: θ̂ = argmin (ν̂ − ν(θ))ᵀ Ω (ν̂ − ν(θ)) with ν(θ) the model's wavelet variance (the term model of
:mod:`imuvib.noise.terms`: the five IEEE terms, Gauss–Markov processes and sinusoids, each in closed form) and Ω
the inverse of the estimated covariance of ν̂. Here Ω is diagonal, 1/var(ν̂ⱼ²) with var(ν̂ⱼ²) = 2ν̂ⱼ⁴/ηⱼ and
ηⱼ = max(Mⱼ/2^j, 1) (Percival & Walden 2000, §8.4, the "η₃" equivalent degrees of freedom; Mⱼ = N − 2m + 1
coefficients): the cross-scale correlation of ν̂ is not estimated (an open refinement). The parameters are the
logarithms of the model's coefficients (positive by construction); the objective is minimised by the same
bounded Levenberg–Marquardt as the Allan fit, from the same starting points.

Goodness of fit: the minimised objective J is ≈ χ² with (scales − parameters) degrees of freedom under the model.
Model selection: the candidates of :data:`imuvib.noise.fit.AUTO_MODELS`, each admissible (no parameter at a bound
that keeps a process inside the scale range) and needed (dropping any extra process raises J by more than
:data:`~imuvib.noise.fit.RESOLVE_DELTA_CHI2`), by the wavelet-variance information criterion WVIC = J + 2k (the
optimism of J is 2k when Ω is the inverse covariance of ν̂) with the parsimony rule of the Allan fit
(:data:`~imuvib.noise.fit.MODEL_MARGIN`). Intervals: asymptotic, (DᵀΩD)⁻¹ with D = ∂ν/∂ ln θ, times the Birge
factor max(1, J/dof). Resolution of the five terms: the rule of :func:`imuvib.noise.fit.fit_noise_terms`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.stats

from .estimator import AllanDeviation
from .fit import (ADEQUATE_P, AUTO_MODELS, MODEL_MARGIN, SCREEN_ITER, _admissible, _assemble, _extra_starts,
                  _five_term_starts, _limits, _needed, _solve)


def haar_wavelet_variance(x, fs: float, m) -> np.ndarray:
    """Haar (MODWT, no boundary coefficients) wavelet variance of rate samples ``x`` at scales of ``m`` samples.

    Parameters
    ----------
    x : array_like
        Rate samples.
    fs : float
        Sample rate [Hz] (the result is in the units of x squared; τ = m/fs).
    m : array_like of int
        Half-widths of the Haar filter [samples], each ≤ len(x)/2.

    Returns
    -------
    ndarray
        ν̂²(m) = mean over t of W_t², W_t = (mean of the last m samples − mean of the m before them)/2.
    """
    x = np.asarray(x, dtype=float)
    c = np.concatenate([[0.0], np.cumsum(x - x.mean())])
    out = []
    for mm in np.asarray(m, dtype=int):
        w = (c[2 * mm:] - 2 * c[mm:-mm] + c[:-2 * mm]) / (2.0 * mm)
        out.append(float(np.mean(w * w)))
    return np.array(out)


def wavelet_variance(adev: AllanDeviation, *, axis: int = 0):
    """The Haar wavelet variance at the dyadic scales of an Allan deviation's grid, with its variance.

    Returns
    -------
    (ndarray of int, ndarray, ndarray, ndarray)
        Indices into ``adev.tau`` of the scales used, τ [s], ν̂² (units of x squared) and var(ν̂²) = 2ν̂⁴/η.
    """
    res = adev.column(axis)
    m = np.asarray(res.m, dtype=float)
    targets = 2.0 ** np.arange(0, int(math.floor(math.log2(m.max()))) + 1)
    idx = []
    for tg in targets:
        k = int(np.argmin(np.abs(np.log(m / tg))))
        if abs(math.log(m[k] / tg)) <= math.log(2) / 2 and k not in idx:
            idx.append(k)
    idx = np.array(sorted(idx), dtype=int)
    nu2 = res.adev[idx] ** 2 / 2
    eta = np.maximum((res.n_samples - 2 * m[idx] + 1) / (2 * m[idx]), 1.0)
    return idx, res.tau[idx], nu2, 2 * nu2**2 / eta


def _goodness_linear(fit, n):
    """χ² goodness of fit of the GMWM objective (independent moments: scale 1, dof = scales − parameters)."""
    fit.scale = 1.0
    fit.dof = max(1.0, n - len(fit.p))
    fit.p_value = float(scipy.stats.chi2.sf(fit.q, fit.dof))
    fit.r_max = float(scipy.stats.norm.isf(ADEQUATE_P / (2 * n)))
    fit.passed = bool(fit.p_value >= ADEQUATE_P and np.max(np.abs(fit.r)) <= fit.r_max)


def fit_gmwm(res: AllanDeviation, *, extra_terms="auto", tau_min=None, tau_max=None, confidence=None):
    """GMWM fit of one column (see the module notes); called by ``fit_noise_terms(..., method="gmwm")``."""
    fs = float(res.fs)
    conf = res.confidence if confidence is None else float(confidence)
    idx, tau, nu2, var = wavelet_variance(res)
    keep = np.ones(len(idx), bool)
    if tau_min is not None:
        keep &= tau >= tau_min * (1 - 1e-9)
    if tau_max is not None:
        keep &= tau <= tau_max * (1 + 1e-9)
    models = AUTO_MODELS if isinstance(extra_terms, str) else (tuple(extra_terms),)
    if keep.sum() < 5 + 2 * max(len(m) for m in models) + 2:
        raise ValueError(f"{int(keep.sum())} dyadic scales in the GMWM window: too few for the model "
                         f"({res.n_samples} samples)")
    idx = idx[keep]
    sel = np.zeros(len(res.tau), bool)
    sel[idx] = True
    t = res.tau[sel]
    y = 2 * nu2[keep]                       # in Allan-variance units: σ² = 2ν²
    sd = 2 * np.sqrt(var[keep])
    out = {}
    for m in sorted({mm[:k] for mm in models for k in range(len(mm) + 1)}, key=len):
        lo, hi = _limits(t, y, m, fs, res.tau)
        if not m:
            starts = _five_term_starts(t, y)
        else:
            starts = _extra_starts(out[m[:-1]][0], m[-1], t, y, n_spread=3, bumps=3)
        fit = min((_solve(t, y, sd, fs, m, np.clip(p0, lo, hi), lo, hi, max_iter=SCREEN_ITER, space="linear")
                   for p0 in starts), key=lambda f: f.q)
        fit = _solve(t, y, sd, fs, m, fit.p, lo, hi, space="linear")
        _goodness_linear(fit, len(t))
        out[m] = (fit, (t, y, sd, lo, hi, "linear"))
    wvic = {m: out[m][0].q + 2 * len(out[m][0].p) for m in models}
    ok = [m for m in models if _admissible(*out[m], fs) and (not m or _needed(*out[m], fs))]
    if ok:
        best = min(wvic[m] for m in ok)
        model = min((m for m in ok if wvic[m] <= best + MODEL_MARGIN), key=lambda m: (len(m), wvic[m]))
    else:
        model = models[0]
    rows = [{"model": "IEEE" + "".join(f" + {k}" for k in m), "extra": m, "parameters": len(out[m][0].p),
             "window min [s]": float(t[0]), "window max [s]": float(t[-1]),
             "chi2/dof": out[m][0].q / out[m][0].dof, "p": out[m][0].p_value, "adequate": out[m][0].passed,
             "admissible": m in ok or _admissible(*out[m], fs), "needed": m in ok, "criterion": wvic[m],
             "chosen": m == model, "fitted": True, "method": "gmwm"} for m in models]
    fit, wdata = out[model]
    asked = extra_terms if isinstance(extra_terms, str) else tuple(extra_terms)
    return _assemble(res, sel, fit, wdata, [], conf, asked, candidates=tuple(rows))


__all__ = ["haar_wavelet_variance", "wavelet_variance", "fit_gmwm"]
