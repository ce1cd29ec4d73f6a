"""Confidence intervals of the Allan deviation: noise identification, EDF and the χ² interval.

For each τ the dominant power-law noise S_x(f) ∝ f^α is identified by the lag-1 autocorrelation method of Riley &
Greenhall (2004); the EDF of the overlapping estimator follows NIST SP 1065 Table 5; the interval is the χ² one
(SP 1065 eq. 45). See :mod:`imuvib.noise.estimator` for the estimator itself.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.interpolate
import scipy.stats

from .. import adev

#: One-sigma (68.27 %) confidence level.
ONE_SIGMA = math.erf(1 / math.sqrt(2))
#: Minimum number of non-overlapping clusters for the lag-1 noise identification.
NOISE_ID_MIN_CLUSTERS = 32
#: The noise identification uses at most this many clusters (the first ones): millions give r₁ to ±0.001 already,
#: and a day-long log's θ then needs no full-length temporaries.
NOISE_ID_MAX_CLUSTERS = 1 << 21
#: At most this many log-spaced cluster sizes get their own noise identification (it changes slowly with τ).
NOISE_ID_POINTS = 40
#: Bias-instability plateau factor √(2 ln2/π) = 0.664: σ_flat = 0.664·B.
BI_FACTOR = math.sqrt(2 * math.log(2) / math.pi)


def _lag1_alpha(z: np.ndarray) -> int:
    """Riley–Greenhall lag-1 autocorrelation noise identification on (cluster-averaged) rate data."""
    k = np.arange(len(z), dtype=float)
    kc = k - k.mean()
    z = z - z.mean()
    z = z - kc * (np.einsum("i,i->", kc, z) / np.einsum("i,i->", kc, kc))
    d = 0
    while True:
        zc = z - z.mean()
        den = np.einsum("i,i->", zc, zc)
        r1 = np.einsum("i,i->", zc[:-1], zc[1:]) / den if den > 0 else 0.0
        rho = r1 / (1.0 + r1)
        if rho < 0.25 or d >= 2:
            return int(np.clip(-np.round(2 * rho) - 2 * d, -2, 2))
        z = np.diff(z)
        d += 1


def noise_id(th: np.ndarray, ms: np.ndarray) -> np.ndarray:
    """Noise exponent α per cluster size from θ (see the module notes); long τ keep the last α (capped at 0)."""
    N = len(th) - 1
    ms = np.asarray(ms)
    ok = N // ms >= NOISE_ID_MIN_CLUSTERS
    alpha = np.zeros(len(ms), dtype=np.int64)
    ids = np.flatnonzero(ok)
    if len(ids) > NOISE_ID_POINTS:  # identify on a log-spaced subset, nearest neighbour in log m elsewhere
        pick = np.unique(np.round(np.geomspace(1, len(ids), NOISE_ID_POINTS)).astype(int) - 1)
        sub = ids[pick]
    else:
        sub = ids
    vals = []
    for j in sub:
        m = int(ms[j])
        K = min(N // m, NOISE_ID_MAX_CLUSTERS)
        fast = adev.lag1_alpha(th, m, K)
        vals.append(fast if fast is not None else _lag1_alpha(np.diff(th[:K * m + 1:m]) / m))
    vals = np.asarray(vals, dtype=np.int64)
    if len(sub):
        pos = np.searchsorted(np.log(ms[sub]), np.log(ms[ids]))
        pos = np.clip(pos, 0, len(sub) - 1)
        lo = np.clip(pos - 1, 0, len(sub) - 1)
        use_lo = np.abs(np.log(ms[sub][lo]) - np.log(ms[ids])) < np.abs(np.log(ms[sub][pos]) - np.log(ms[ids]))
        alpha[ids] = np.where(use_lo, vals[lo], vals[pos])
        last = min(int(vals[-1]), 0)
    else:
        last = 0
    alpha[~ok] = last
    return alpha


def edf_overlapping(alpha, m, n_samples) -> np.ndarray:
    """EDF of the overlapping Allan variance, NIST SP 1065 Table 5 (N + 1 phase points, cluster size m).

    ``alpha`` ∈ {2, 1, 0, −1, −2}: white PM, flicker PM, white FM (white rate), flicker FM, random-walk FM.
    The flicker-FM m = 1 case uses 2(N−2)²/(2.3N − 4.9) (SP 1065; allantools' ``edf_simple`` drops the square).
    """
    alpha, m = np.broadcast_arrays(np.asarray(alpha), np.asarray(m, dtype=float))
    N = float(n_samples) + 1.0
    with np.errstate(all="ignore"):
        e_wp = (N + 1) * (N - 2 * m) / (2 * (N - m))
        e_fp = np.exp(np.sqrt(np.log((N - 1) / (2 * m)) * np.log((2 * m + 1) * (N - 1) / 4)))
        e_wf = (3 * (N - 1) / (2 * m) - 2 * (N - 2) / N) * 4 * m**2 / (4 * m**2 + 5)
        e_ff = np.where(m == 1, 2 * (N - 2) ** 2 / (2.3 * N - 4.9), 5 * N**2 / (4 * m * (N + 3 * m)))
        e_rf = (N - 2) / (m * (N - 3) ** 2) * ((N - 1) ** 2 - 3 * m * (N - 1) + 4 * m**2)
    edf = np.select([alpha >= 2, alpha == 1, alpha == 0, alpha == -1], [e_wp, e_fp, e_wf, e_ff], e_rf)
    return np.maximum(np.nan_to_num(edf, nan=1.0), 0.5)


#: Above this many EDF values (dense grids) the χ² quantiles are interpolated (cubic spline in log–log over
#: :data:`CHI2_NODES` exact values; relative error < 1e-9, tested) instead of inverted one by one (~4 µs each).
CHI2_EXACT_MAX = 4096
CHI2_NODES = 4096


def _chi2_ppf(q: float, edf) -> np.ndarray:
    edf = np.asarray(edf, dtype=float)
    if edf.size <= CHI2_EXACT_MAX:
        return scipy.stats.chi2.ppf(q, edf)
    lo, hi = float(edf.min()), float(edf.max())
    if hi <= lo * (1 + 1e-12):
        return np.full(edf.shape, scipy.stats.chi2.ppf(q, lo))
    nodes = np.geomspace(lo, hi, CHI2_NODES)
    spline = scipy.interpolate.CubicSpline(np.log(nodes), np.log(scipy.stats.chi2.ppf(q, nodes)))
    return np.exp(spline(np.log(edf)))


def chi2_interval(dev, edf, confidence: float = ONE_SIGMA):
    """χ² confidence interval (low, high) of a deviation with ``edf`` degrees of freedom (SP 1065 eq. 45)."""
    lo_q = (1 - confidence) / 2
    chi_lo = _chi2_ppf(lo_q, edf)
    chi_hi = _chi2_ppf(1 - lo_q, edf)
    dev = np.asarray(dev)
    return dev * np.sqrt(edf / chi_hi), dev * np.sqrt(edf / chi_lo)


__all__ = ["ONE_SIGMA", "BI_FACTOR", "NOISE_ID_MIN_CLUSTERS", "NOISE_ID_MAX_CLUSTERS", "NOISE_ID_POINTS",
           "CHI2_EXACT_MAX", "CHI2_NODES", "noise_id", "edf_overlapping", "chi2_interval"]
