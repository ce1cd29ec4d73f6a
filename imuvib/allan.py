"""Overlapping Allan deviation, its confidence intervals and the five IEEE Std 952 noise terms.

The estimator is the usual overlapping Allan deviation of *rate* samples ``x`` (angular rate, specific force, ...)
sampled at ``fs``: with the integrated signal θ[i] = Σ_{k<i} (x_k − x̄) (θ[0] = 0, length N + 1) and the cluster
size m (τ = m/fs),

    σ²(τ) = Σ_{i=0}^{n−1} (θ[i+2m] − 2θ[i+m] + θ[i])² / (2 m² n),      n = N − 2m + 1 terms,

which is what ``allantools.oadev(x, rate=fs, data_type="freq")`` computes (tested to 1e-9 relative). The result
carries the units of ``x``. Two numerical routes give the same numbers:

* *direct* (grids up to :data:`DIRECT_MAX_TAUS` cluster sizes): per m one fused, compiled pass over θ
  (:func:`imuvib.adev.sums_direct`);
* *FFT* (dense grids such as ``taus="all"``): the sum of squares is expanded into prefix sums of θ², the full
  autocorrelation of θ (one FFT) and the "head/tail" partial autocorrelations Σ_{i<m} θ[i]θ[i+m], computed for
  every m at once by a divide-and-conquer of batched FFTs (O(N log² N)). A linear trend of ``x`` is removed first
  and its exact contribution added back, and every m whose a-priori rounding-error bound exceeds
  :data:`imuvib.adev.FFT_RTOL` of its sum is recomputed directly, so the result stays within ~1e-10 of the
  direct route.

Columns (axes) run in parallel threads. Given a log file's path, :func:`allan_deviation` streams it
(:class:`imuvib.adev.LogColumns`: a Parquet log row group by row group, θ in memory-mapped temporary files) and
gives the same bits as on the columns in memory.

Confidence intervals (:attr:`AllanDeviation.ci_low`, ``ci_high``)
    The equivalent degrees of freedom (EDF) of the *overlapping* estimator depend on the noise type. For each τ
    the dominant power-law noise S_x(f) ∝ f^α is identified by the lag-1 autocorrelation method of Riley &
    Greenhall (2004, as in Stable32): the rate is averaged in non-overlapping clusters of m samples, linearly
    detrended, and differenced (at most twice) until the lag-1 autocorrelation r₁ gives δ = r₁/(1 + r₁) < 0.25;
    then α = −round(2δ) − 2d ∈ {2, 1, 0, −1, −2} (white PM/quantization, flicker PM, white rate (ARW/VRW),
    flicker rate (bias instability), rate random walk). Identification needs at least 32 clusters; for longer τ
    the last identified α is kept (capped at 0). Identification runs on at most 40 log-spaced τ; the others take
    the nearest one's α. The EDF then follows the closed forms of NIST SP 1065
    (Riley 2008), Table 5 (Howe, Allan & Barnes 1981), with N + 1 phase points, and the interval is the χ² one,
    σ̂·√(edf/χ²_{(1±c)/2}(edf)) with c = 68.27 % by default (SP 1065 eq. 45). For white rate noise and the
    thesis's log this is ±0.9 % at 1 s, −8/+10 % at 100 s and −21/+57 % at 1000 s, against the constant-width
    ±0.1 % that ``allantools`` returns as its error.

The non-overlapping estimator (``overlapping=False``) uses K = ⌊N/m⌋ cluster means, n = K − 1 differences and
EDF = K − 1, the same independence assumption as the thesis's eq. 4.1.

Noise terms (:func:`fit_noise_terms`)
    σ²(τ) = 3Q²/τ² + N²/τ + (2 ln2/π) B² + K² τ/3 + R² τ²/2, all coefficients ≥ 0, fitted by weighted non-negative
    least squares on σ² with weights from the EDF (re-weighted on the model), and error bars from the sandwich
    covariance that includes the strong correlation of neighbouring overlapping estimates (see the function).
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import scipy.interpolate
import scipy.optimize
import scipy.stats

from . import adev

#: Largest cluster size of the built-in grids, as a fraction of the record: m ≤ N / STOP_RATIO. At m = N/4 the
#: overlapping estimator still averages N/2 + 1 terms but has only ~2–4 degrees of freedom (thesis eq. 4.1 error
#: 41 %); beyond it the estimate is mostly noise. This is the limit recommended by Stable32 and the allantools
#: maintainer for the overlapping ADEV.
STOP_RATIO = 4
#: Number of distinct, log-spaced cluster sizes of the default grid (fewer if the record is short).
DEFAULT_NUM_TAUS = 100
#: Fewest samples accepted.
MIN_SAMPLES = 16
#: Grids with more cluster sizes than this use the FFT route.
DIRECT_MAX_TAUS = 1500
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



# --------------------------------------------------------------------------------------------- result type


@dataclass(frozen=True)
class AllanDeviation:
    """Allan deviation of one or more columns of rate samples.

    Attributes
    ----------
    tau : ndarray, shape (T,)
        Averaging times τ = m/fs [s].
    adev : ndarray, shape (T,) or (T, k)
        Allan deviation, in the units of ``x``.
    m : ndarray of int, shape (T,)
        Cluster sizes (samples per average).
    n : ndarray of int, shape (T,)
        Number of terms in each sum: N − 2m + 1 (overlapping) or ⌊N/m⌋ − 1 (non-overlapping).
    ci_low, ci_high : ndarray, like ``adev``
        Confidence interval (level ``confidence``, 68.27 % by default) from the EDF and the χ² distribution.
    error : ndarray, shape (T,)
        The thesis's eq. 4.1 fractional error 1/√(2(N/m − 1)) of σ (El-Sheimy et al. 2008).
    edf : ndarray, like ``adev``
        Equivalent degrees of freedom used for the interval.
    alpha : ndarray of int, like ``adev``
        Identified noise exponent α of S_x(f) ∝ f^α at each τ (2 white PM/quantization, 1 flicker PM,
        0 white rate, −1 flicker rate, −2 rate random walk).
    fs : float
        Sample rate [Hz].
    n_samples : int
        Number of samples N.
    overlapping : bool
        Which estimator.
    confidence : float
        Level of ``ci_low``/``ci_high``.
    """

    tau: np.ndarray
    adev: np.ndarray
    m: np.ndarray
    n: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    error: np.ndarray
    edf: np.ndarray = field(repr=False, default=None)
    alpha: np.ndarray = field(repr=False, default=None)
    fs: float = float("nan")
    n_samples: int = 0
    overlapping: bool = True
    confidence: float = ONE_SIGMA

    @property
    def avar(self) -> np.ndarray:
        """Allan variance σ² (units of ``x`` squared)."""
        return self.adev**2

    @property
    def n_columns(self) -> int:
        """Number of columns (1 for a 1-D input)."""
        return 1 if self.adev.ndim == 1 else self.adev.shape[1]

    def column(self, j: int = 0) -> "AllanDeviation":
        """The result for column ``j`` alone (1-D arrays)."""
        if self.adev.ndim == 1:
            if j != 0:
                raise IndexError(f"column {j} out of range: the result has one column")
            return self
        if not -self.n_columns <= j < self.n_columns:
            raise IndexError(f"column {j} out of range: the result has {self.n_columns} columns")
        return AllanDeviation(tau=self.tau, adev=self.adev[:, j], m=self.m, n=self.n, ci_low=self.ci_low[:, j],
                              ci_high=self.ci_high[:, j], error=self.error, edf=self.edf[:, j],
                              alpha=self.alpha[:, j], fs=self.fs, n_samples=self.n_samples,
                              overlapping=self.overlapping, confidence=self.confidence)


# --------------------------------------------------------------------------------------------- grids


def cluster_sizes(n_samples: int, fs: float, taus=None, *, overlapping: bool = True) -> np.ndarray:
    """Cluster sizes m for a record of ``n_samples`` at ``fs`` [Hz].

    ``taus`` is ``None`` (:data:`DEFAULT_NUM_TAUS` distinct log-spaced m from 1 to N/:data:`STOP_RATIO`),
    ``"octave"`` (m = 1, 2, 4, ... up to the same stop), ``"all"`` (every m up to the stop) or an array of
    averaging times [s], rounded to whole cluster sizes (duplicates removed, sorted); explicit τ may go up to the
    estimator's own limit, m ≤ (N − 1)/2 (at least two terms; overlapping) or m ≤ N/3 (non-overlapping).
    """
    n = int(n_samples)
    m_stop = max(1, n // STOP_RATIO)
    if taus is None:
        if m_stop <= DEFAULT_NUM_TAUS:
            return np.arange(1, m_stop + 1)
        num = DEFAULT_NUM_TAUS
        while True:
            m = np.unique(np.round(np.geomspace(1, m_stop, num)).astype(np.int64))
            if len(m) >= DEFAULT_NUM_TAUS:
                return m
            num += DEFAULT_NUM_TAUS - len(m)
    if isinstance(taus, str):
        if taus == "octave":
            return 2 ** np.arange(int(math.floor(math.log2(m_stop))) + 1, dtype=np.int64)
        if taus == "all":
            return np.arange(1, m_stop + 1, dtype=np.int64)
        raise ValueError(f"taus={taus!r}: expected None, 'octave', 'all' or an array of averaging times [s]")
    t = np.asarray(taus, dtype=float).ravel()
    if t.size == 0:
        raise ValueError("taus is empty")
    if not np.all(np.isfinite(t)) or np.any(t <= 0):
        raise ValueError("taus must be finite and positive [s]")
    m = np.unique(np.round(t * fs).astype(np.int64))
    m_lim = (n - 1) // 2 if overlapping else n // 3
    bad = t[(np.round(t * fs) < 1) | (np.round(t * fs) > m_lim)]
    if bad.size:
        raise ValueError(f"taus {bad[:5].tolist()} [s] outside the computable range "
                         f"[{1 / fs:.6g}, {m_lim / fs:.6g}] s for {n} samples at {fs:g} Hz "
                         "(fewer than a few clusters)")
    return m


# --------------------------------------------------------------------------------------------- input checks


def _constant_columns(cols: np.ndarray) -> np.ndarray:
    """Which columns hold one value only (checked on a sample first: a varying column shows it at once)."""
    head = cols[:4096]
    maybe = np.all(head == head[0], axis=0)
    out = np.zeros(cols.shape[1], bool)
    for j in np.flatnonzero(maybe):
        out[j] = np.ptp(cols[:, j]) == 0
    return out


def _check_input(x, fs):
    try:
        fs = float(fs)
    except (TypeError, ValueError):
        raise ValueError(f"fs must be a number [Hz], got {fs!r}") from None
    if not math.isfinite(fs) or fs <= 0:
        raise ValueError(f"fs must be finite and positive [Hz], got {fs}")
    a = np.asarray(x)
    if a.dtype == object or not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
        raise ValueError(f"x must be a numeric array, got dtype {a.dtype}")
    if np.iscomplexobj(a):
        raise ValueError("x must be real")
    if a.ndim not in (1, 2):
        raise ValueError(f"x must have shape (N,) or (N, k) (samples along axis 0), got shape {a.shape}")
    a = np.asarray(a, dtype=np.float64)
    cols = a if a.ndim == 2 else a[:, None]
    if cols.shape[1] == 0:
        raise ValueError(f"x has no columns (shape {a.shape})")
    if a.ndim == 2 and cols.shape[1] > cols.shape[0]:
        raise ValueError(f"x has shape {a.shape}: more columns than samples; pass samples along axis 0 "
                         "(transpose it)")
    n = cols.shape[0]
    if n < MIN_SAMPLES:
        raise ValueError(f"x has {n} samples: at least {MIN_SAMPLES} are needed for a few clusters")
    finite = np.isfinite(cols.sum(axis=0)).all() or np.isfinite(cols)  # one pass when all is well
    if not np.all(finite):
        i, j = np.argwhere(~finite)[0]
        count = int((~finite).sum())
        raise ValueError(f"x contains {count} NaN/inf value(s), first at sample {i} (column {j}); "
                         "the Allan deviation needs gap-free data (split the record or fill the gap)")
    const = np.all(cols == cols[0], axis=0) if n * cols.shape[1] < 1 << 16 else _constant_columns(cols)
    if const.any():
        raise ValueError(f"column(s) {np.flatnonzero(const).tolist()} of x are constant: the Allan deviation "
                         "is identically zero")
    return cols, fs


# --------------------------------------------------------------------------------------------- kernels


# The sums of squared second differences (direct and FFT routes, θ from streamed columns) are in imuvib.adev.
_integrate = adev.integrate
_sums_direct = adev.sums_direct
_sums_fft = adev.sums_fft


# --------------------------------------------------------------------------------------------- noise ID, EDF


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


# --------------------------------------------------------------------------------------------- main entry


def _from_theta(th, ms, overlapping, route):
    """(adev, alpha) of one column from its θ."""
    N = len(th) - 1
    if overlapping:
        s = _sums_fft(th, ms) if route == "fft" else _sums_direct(th, ms)
        nterm = N + 1 - 2 * ms
    else:
        s = np.empty(len(ms))
        for j, m in enumerate(ms):
            K = N // int(m)
            y = np.diff(th[:K * m + 1:m])
            dy = np.diff(y)
            s[j] = np.einsum("i,i->", dy, dy)
        nterm = N // ms - 1
    avar = s / (2.0 * ms.astype(float) ** 2 * nterm)
    return np.sqrt(np.maximum(avar, 0.0)), noise_id(th, ms)


def _one_column(col, ms, overlapping, route):
    return _from_theta(_integrate(col), ms, overlapping, route)


def allan_deviation(x, fs: float | None = None, taus=None, *, overlapping: bool = True,
                    confidence: float = ONE_SIGMA, workers: int | None = None, columns=None) -> AllanDeviation:
    """Allan deviation of rate samples, with EDF-based confidence intervals.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, k), or str or Path
        Rate samples (one column per axis), any units; gap-free, finite. Or a log file's path: its columns are
        streamed from the file (a Parquet log in row groups, in bounded memory; other formats are loaded whole),
        with the same result as on the columns in memory.
    fs : float
        Sample rate [Hz]; required for arrays; for a file it is the file's (if given, it must agree).
    taus : None, "octave", "all" or array_like
        Averaging-time grid, see :func:`cluster_sizes`: ``None`` = 100 log-spaced cluster sizes from 1 sample to
        N/4 samples (:data:`STOP_RATIO`), ``"octave"`` = powers of two to N/4, ``"all"`` = every m to N/4, or
        averaging times in seconds (rounded to whole cluster sizes).
    overlapping : bool
        Overlapping estimator (default; = ``allantools.oadev``) or the non-overlapping one (= ``allantools.adev``).
    confidence : float
        Level of the confidence interval (default 68.27 %).
    workers : int, optional
        Threads over columns (default: the CPU count).
    columns : list of str, optional
        For a file: the columns to analyse (default its gyro and accelerometer axes, in
        :data:`imuvib.conventions.GYRO` + ``ACC`` order; the result's columns follow this order).

    Returns
    -------
    AllanDeviation

    Raises
    ------
    ValueError
        NaN/inf in ``x``, fewer than :data:`MIN_SAMPLES` samples, a constant column, a wrong shape, a gap in a
        log's time, or τ outside the computable range.
    TypeError
        ``fs`` missing for an array, or ``columns`` given for an array.
    FileNotFoundError, imuvib.schema.LogFormatError
        For a missing or malformed log file.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if isinstance(x, (str, os.PathLike)):
        return _from_file(x, fs, taus, overlapping, confidence, workers, columns)
    if fs is None:
        raise TypeError("allan_deviation: fs [Hz] is required for an array (a log file's path carries its own)")
    if columns is not None:
        raise TypeError("allan_deviation: columns= applies to a log file's path; select the array's columns instead")
    cols, fs = _check_input(x, fs)
    N, k = cols.shape
    ms = cluster_sizes(N, fs, taus, overlapping=overlapping)
    route = "fft" if (overlapping and len(ms) > DIRECT_MAX_TAUS) else "direct"
    results = _run_columns(_one_column, [(np.ascontiguousarray(cols[:, j]), ms, overlapping, route)
                                         for j in range(k)], workers)
    return _assemble(results, ms, N, fs, overlapping, confidence, one_d=np.ndim(x) == 1)


def _run_columns(fn, args, workers):
    from .progress import progress

    workers = max(1, min(len(args), workers or os.cpu_count() or 1))
    with progress(total=len(args), desc="Allan deviation", unit="column") as bar:
        def run(a):
            r = fn(*a)
            bar.update()
            return r

        if workers == 1:
            return [run(a) for a in args]
        with ThreadPoolExecutor(workers) as ex:
            return list(ex.map(run, args))


def _from_file(path, fs, taus, overlapping, confidence, workers, columns) -> AllanDeviation:
    import tempfile

    src = adev.LogColumns(path, columns=columns, fs=fs)
    N = src.n
    if N < MIN_SAMPLES:
        raise ValueError(f"{src.path}: {N} samples: at least {MIN_SAMPLES} are needed for a few clusters")
    ms = cluster_sizes(N, src.fs, taus, overlapping=overlapping)
    route = "fft" if (overlapping and len(ms) > DIRECT_MAX_TAUS) else "direct"
    with tempfile.TemporaryDirectory(prefix="imuvib-adev-") as tmp:
        thetas = src.thetas(tmp)
        results = _run_columns(_from_theta, [(th, ms, overlapping, route) for th in thetas], workers)
        del thetas
    return _assemble(results, ms, N, src.fs, overlapping, confidence, one_d=False)


def _assemble(results, ms, N, fs, overlapping, confidence, *, one_d) -> AllanDeviation:
    k = len(results)
    adev = np.column_stack([r[0] for r in results])
    alpha = np.column_stack([r[1] for r in results])
    if overlapping:
        nterm = N + 1 - 2 * ms
        edf = np.column_stack([edf_overlapping(alpha[:, j], ms, N) for j in range(k)])
    else:
        nterm = N // ms - 1
        edf = np.repeat(np.maximum(nterm, 1).astype(float)[:, None], k, axis=1)
    lo, hi = chi2_interval(adev, edf, confidence)
    error = 1.0 / np.sqrt(2.0 * (N / ms - 1.0))
    if one_d:
        adev, lo, hi, edf, alpha = adev[:, 0], lo[:, 0], hi[:, 0], edf[:, 0], alpha[:, 0]
    return AllanDeviation(tau=ms / fs, adev=adev, m=ms, n=nterm, ci_low=lo, ci_high=hi, error=error, edf=edf,
                          alpha=alpha, fs=fs, n_samples=N, overlapping=overlapping, confidence=confidence)


# --------------------------------------------------------------------------------------------- noise terms

#: Names of the five IEEE Std 952 terms, in model order.
TERMS = ("quantization", "random_walk", "bias_instability", "rate_random_walk", "rate_ramp")
#: An unresolved term's upper bound is at least this many standard errors above its estimate (97.7 % one-sided).
UPPER_BOUND_SIGMAS = 2.0
#: A fitted term counts as resolved when its σ²-coefficient exceeds this many standard errors.
RESOLVE_SIGMAS = 2.0
# Correlation of overlapping Allan-variance estimates at two cluster sizes with ratio r ≥ 1, per noise type α:
# ρ = c + (1 − c)·r^(−β). Fitted to Monte-Carlo correlation matrices of 300 realisations of each power-law noise
# (2^15 samples, the default grid): white PM ≈ 0.47 for any distinct pair, white FM 0.5/0.14 at r = 2/4,
# flicker FM 0.65/0.25, random-walk FM 0.86/0.63/0.45 at r = 2/4/8.
_CORR = {2: (0.47, 2.0), 1: (0.25, 1.2), 0: (0.0, 1.1), -1: (0.0, 0.75), -2: (0.0, 0.45)}


@dataclass(frozen=True)
class NoiseTerm:
    """One fitted noise term.

    Attributes
    ----------
    value : float
        Best estimate (``nan`` when the data do not resolve the term).
    low, high : float
        Confidence interval (level of the fit). For an unresolved term ``low = 0`` and ``high`` is an upper bound.
    tau_range : tuple of float
        Averaging times [s] over which this term dominates the fitted σ² (``(nan, nan)`` if it never does).
    resolved : bool
        Whether the term is resolved (coefficient above :data:`RESOLVE_SIGMAS` standard errors).
    """

    value: float
    low: float
    high: float
    tau_range: tuple
    resolved: bool = True

    @property
    def upper_bound(self) -> bool:
        """True when only an upper bound (``high``) is known."""
        return not self.resolved


@dataclass(frozen=True)
class NoiseTerms:
    """The five IEEE Std 952 terms fitted to an Allan deviation (units of x = the rate's units).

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
    adev_min : float
        Minimum of the measured Allan deviation [x] (Analog Devices' "in-run bias stability").
    tau_adev_min : float
        τ of that minimum [s].
    coefficients, covariance : ndarray
        Fitted σ² coefficients (Q², N², B², K², R²) and their covariance.
    tau_window : tuple of float
        τ range [s] used in the fit.
    confidence : float
        Level of the term intervals.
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
    tau_window: tuple = (float("nan"), float("nan"))
    confidence: float = ONE_SIGMA

    def __iter__(self):
        return iter((name, getattr(self, name)) for name in TERMS)

    @property
    def bias_instability_ieee(self) -> float:
        """ADEV minimum / 0.664 [x] (IEEE Std 952 / MathWorks convention for B)."""
        return self.adev_min / BI_FACTOR

    def adev(self, tau, terms=None) -> np.ndarray:
        """Fitted Allan deviation at ``tau`` [s]; ``terms`` (names) restricts it to some terms."""
        tau = np.asarray(tau, dtype=float)
        g = _design(tau)
        c = np.array(self.coefficients, dtype=float)
        if terms is not None:
            keep = np.array([t in terms for t in TERMS])
            c = np.where(keep, c, 0.0)
        return np.sqrt(g @ c)


def _design(tau):
    """Columns of the σ² model: 3/τ², 1/τ, 2ln2/π, τ/3, τ²/2 (coefficients Q², N², B², K², R²)."""
    tau = np.asarray(tau, dtype=float)
    return np.stack([3.0 / tau**2, 1.0 / tau, np.full_like(tau, BI_FACTOR**2), tau / 3.0, tau**2 / 2.0], axis=-1)


def _correlation(tau, alpha):
    """Model correlation matrix of overlapping Allan-variance estimates (see :data:`_CORR`)."""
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
    w, v = np.linalg.eigh(rho)
    rho = (v * np.maximum(w, 1e-9)) @ v.T
    d = np.sqrt(np.diag(rho))
    return rho / np.outer(d, d)


def fit_noise_terms(adev: AllanDeviation, *, axis: int = 0, tau_min: float | None = None,
                    tau_max: float | None = None, confidence: float | None = None) -> NoiseTerms:
    """Fit σ²(τ) = 3Q²/τ² + N²/τ + (2 ln2/π)B² + K²τ/3 + R²τ²/2 to an Allan deviation.

    Method: non-negative weighted least squares on σ² (``scipy.optimize.nnls`` on rows divided by the standard
    deviation of each σ̂², 2σ⁴/EDF, evaluated on the model and iterated), over every τ of the result within
    [``tau_min``, ``tau_max``]. Each coefficient's standard error is the sandwich estimate (GᵀWG)⁻¹GᵀW·Σ·WG(GᵀWG)⁻¹
    with Σ the covariance of the σ̂² including the strong correlation of overlapping estimates at nearby τ (model
    correlation per identified noise type, from simulations; see :data:`_CORR`), so a dense τ grid does not
    shrink the error bars. A term whose coefficient is below :data:`RESOLVE_SIGMAS` standard errors (or is
    pinned at zero) is *unresolved*: ``value = nan``, ``low = 0`` and ``high`` an upper bound, the estimate plus
    max(z, :data:`UPPER_BOUND_SIGMAS`) standard errors (one-sided ≥ 97.7 %). Standard errors come from the fit
    with all five terms free, so trade-offs between neighbouring terms (N–B, K–R) widen them. In simulations
    (tests/test_allan.py) the standardised errors of the five coefficients have spreads of 0.8–0.95, i.e. the
    error bars are honest to slightly conservative.

    Parameters
    ----------
    adev : AllanDeviation
        Result of :func:`allan_deviation`.
    axis : int
        Column of a multi-column result to fit.
    tau_min, tau_max : float, optional
        τ window [s] of the fit (default: every τ).
    confidence : float, optional
        Level of the term intervals (default: the level of ``adev``'s intervals, 68.27 %).

    Returns
    -------
    NoiseTerms
    """
    if not isinstance(adev, AllanDeviation):
        raise TypeError("fit_noise_terms expects an AllanDeviation (from allan_deviation)")
    res = adev.column(axis)
    conf = res.confidence if confidence is None else float(confidence)
    if not 0 < conf < 1:
        raise ValueError(f"confidence must be in (0, 1), got {conf}")
    z = scipy.stats.norm.ppf(0.5 + conf / 2)
    tau = res.tau
    sel = np.ones(len(tau), bool)
    if tau_min is not None:
        sel &= tau >= tau_min
    if tau_max is not None:
        sel &= tau <= tau_max
    if sel.sum() < 5:
        raise ValueError(f"only {int(sel.sum())} τ in the fit window: at least 5 are needed")
    t = tau[sel]
    y = res.adev[sel] ** 2
    edf = res.edf[sel]
    G = _design(t)
    rel_sd = np.sqrt(2.0 / edf)
    scale = np.sqrt((G**2).sum(axis=0))
    Gs = G / scale
    model = y.copy()
    for _ in range(6):
        sd = np.maximum(model, 1e-300) * rel_sd
        cs, _ = scipy.optimize.nnls(Gs / sd[:, None], y / sd, maxiter=50 * G.shape[1])
        new = Gs @ cs
        if np.allclose(new, model, rtol=1e-6, atol=0):
            break
        model = np.maximum(new, 1e-3 * y)
    c = cs / scale
    sd = np.maximum(Gs @ cs, 1e-300) * rel_sd
    Sigma = _correlation(t, res.alpha[sel]) * np.outer(sd, sd)
    wts = 1.0 / sd**2

    def sandwich(cols):
        Ga = Gs[:, cols]
        M = Ga.T @ (Ga * wts[:, None])
        A = (np.linalg.pinv(M) @ (Ga * wts[:, None]).T) / scale[cols][:, None]
        return A, A @ Sigma @ A.T

    # standard errors from the fit with all five terms free: a term pinned at zero by the constraint would
    # otherwise hide its trade-off with its neighbours (K against R at long τ, N against B)
    A_all, cov = sandwich(np.arange(5))
    c_unc = A_all @ y
    se = np.sqrt(np.maximum(np.diag(cov), 0))
    model_terms = G * c
    share = model_terms / np.maximum(model_terms.sum(axis=1, keepdims=True), 1e-300)
    terms = {}
    for j, name in enumerate(TERMS):
        dom = share[:, j] >= 0.5
        rng = (float(t[dom].min()), float(t[dom].max())) if dom.any() else (float("nan"), float("nan"))
        if c[j] > 0 and c[j] >= RESOLVE_SIGMAS * se[j]:
            lo = math.sqrt(max(c[j] - z * se[j], 0.0))
            hi = math.sqrt(c[j] + z * se[j])
            terms[name] = NoiseTerm(math.sqrt(c[j]), lo, hi, rng, True)
        else:
            top = max(c[j], c_unc[j], 0.0) + max(z, UPPER_BOUND_SIGMAS) * se[j]
            terms[name] = NoiseTerm(float("nan"), 0.0, math.sqrt(top), rng, False)
    k = int(np.argmin(res.adev))
    return NoiseTerms(**terms, adev_min=float(res.adev[k]), tau_adev_min=float(res.tau[k]), coefficients=c,
                      covariance=cov, tau_window=(float(t.min()), float(t.max())), confidence=conf)


# --------------------------------------------------------------------------------------------- logs, tables

#: Display units of the thesis's Tables 4.1/4.2 and the factor from SI (multiply the SI value).
_H = 3600.0
_DEG = 180.0 / math.pi
DISPLAY_UNITS = {
    "gyro": {"quantization": ("°", _DEG), "random_walk": ("°/√h", _DEG * 60.0),
             "bias_instability": ("°/h", _DEG * _H), "rate_random_walk": ("°/h/√h", _DEG * _H * 60.0),
             "rate_ramp": ("°/h²", _DEG * _H**2)},
    "acc": {"quantization": ("m/s", 1.0), "random_walk": ("m/s/√h", 60.0), "bias_instability": ("m/s/h", _H),
            "rate_random_walk": ("m/s/h/√h", _H * 60.0), "rate_ramp": ("m/s/h²", _H**2)},
}
_SHORT = {"quantization": "Q", "random_walk": "N", "bias_instability": "B", "rate_random_walk": "K",
          "rate_ramp": "R"}
_AXES = ("gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z")


@dataclass(frozen=True)
class NoiseAnalysis:
    """Allan deviations and fitted noise terms of every inertial axis of a log.

    ``adev[axis]`` is the one-column :class:`AllanDeviation`, ``terms[axis]`` the :class:`NoiseTerms` (SI).
    """

    adev: dict
    terms: dict
    fs: float
    duration: float


def analyse_log(log, taus=None, **fit_kw) -> NoiseAnalysis:
    """Allan deviation (all six axes at once, default grid) and :func:`fit_noise_terms` for each axis of a log."""
    axes = [a for a in _AXES if a in getattr(log, "columns", ())]
    if not axes:
        raise ValueError(f"log has none of the columns {', '.join(_AXES)}")
    fs = float(log.attrs["fs"]) if "fs" in log.attrs else None
    if fs is None:
        raise ValueError("log.attrs has no 'fs' [Hz]")
    res = allan_deviation(log[axes].to_numpy(dtype=float), fs, taus)
    cols = {a: res.column(j) for j, a in enumerate(axes)}
    terms = {a: fit_noise_terms(r, **fit_kw) for a, r in cols.items()}
    return NoiseAnalysis(adev=cols, terms=terms, fs=fs, duration=len(log) / fs)


def to_display(axis: str, term: str, value):
    """SI → thesis display units for ``axis`` ("gyro_*" or "acc_*") and a term name; returns (value, unit)."""
    kind = "gyro" if axis.startswith("gyro") else "acc"
    unit, k = DISPLAY_UNITS[kind][term]
    return np.asarray(value) * k, unit


def noise_table(log, *, analysis: NoiseAnalysis | None = None):
    """One row per axis: the five terms with their intervals in the thesis's display units.

    Accelerometers: Q [m/s], N [m/s/√h], B [m/s/h], K [m/s/h/√h], R [m/s/h²]; gyroscopes: Q [°], N [°/√h],
    B [°/h], K [°/h/√h], R [°/h²] (column ``units`` lists them). Each term ``X`` has columns ``X``, ``X low``,
    ``X high``; an unresolved term has ``X`` = NaN and only its upper bound ``X high``. Bias instability is also
    given both ways from the ADEV minimum: ``B (ADEV min)`` (Analog Devices' datasheet convention, "in-run bias
    stability") and ``B (min/0.664)`` (IEEE Std 952 / MathWorks), with ``τ at min [s]``.
    """
    import pandas as pd

    an = analysis if analysis is not None else analyse_log(log)
    rows = []
    for axis, nt in an.terms.items():
        row = {"axis": axis}
        units = []
        for term in TERMS:
            t = getattr(nt, term)
            s = _SHORT[term]
            (v, lo, hi), unit = to_display(axis, term, [t.value, t.low, t.high])
            row[s], row[f"{s} low"], row[f"{s} high"] = float(v), float(lo), float(hi)
            units.append(unit)
        bmin, unit_b = to_display(axis, "bias_instability", nt.adev_min)
        row["B (ADEV min)"] = float(bmin)
        row["B (min/0.664)"] = float(bmin) / BI_FACTOR
        row["τ at min [s]"] = nt.tau_adev_min
        row["units"] = ", ".join(f"{_SHORT[t]} [{u}]" for t, u in zip(TERMS, units))
        rows.append(row)
    return pd.DataFrame(rows).set_index("axis")


def kalibr_yaml(log, *, analysis: NoiseAnalysis | None = None, rostopic: str = "/imu0") -> str:
    """The Kalibr ``imu.yaml`` noise block, continuous-time, from a static log.

    ``*_noise_density`` is the white-noise density N [rad/s/√Hz, m/s²/√Hz] (the −½ line at τ = 1 s) and
    ``*_random_walk`` the bias random walk K [rad/s²/√Hz, m/s³/√Hz] (the +½ line at τ = 3 s); Kalibr discretises
    them itself (σ_d = N·√fs, σ_bd = K/√fs). Each value is the worst of the three axes. When K is not resolved
    the upper bound is written (and a comment says so): a filter tuned with it is conservative.
    """
    an = analysis if analysis is not None else analyse_log(log)
    lines = ["# IMU noise model (Kalibr imu.yaml), continuous time, from imuvib.allan (worst axis of three)"]
    for kind, key, units in (("acc", "accelerometer", ("m/s^2/sqrt(Hz)", "m/s^3/sqrt(Hz)")),
                             ("gyro", "gyroscope", ("rad/s/sqrt(Hz)", "rad/s^2/sqrt(Hz)"))):
        axes = [a for a in an.terms if a.startswith(kind)]
        if not axes:
            continue
        nd = [an.terms[a].random_walk for a in axes]
        rw = [an.terms[a].rate_random_walk for a in axes]
        n_val = max(t.value if t.resolved else t.high for t in nd)
        k_val = max(t.value if t.resolved else t.high for t in rw)
        k_note = "" if all(t.resolved for t in rw) else " (upper bound: not resolved by this log)"
        lines.append(f"{key}_noise_density: {n_val:.6e}  # {units[0]}")
        lines.append(f"{key}_random_walk: {k_val:.6e}  # {units[1]}{k_note}")
    lines.append(f"rostopic: {rostopic}")
    lines.append(f"update_rate: {an.fs:.6g}  # Hz")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------- plotting


def plot_adev(ax, res: AllanDeviation, *, column: int = 0, terms: NoiseTerms | None = None, scale: float = 1.0,
              color=None, label: str | None = None, band: bool = True):
    """Allan deviation (times ``scale``, for display units) on log-log axes, with its confidence band and, if
    ``terms`` is given, the fitted model and its resolved term lines (dashed)."""
    r = res.column(column)
    line, = ax.loglog(r.tau, r.adev * scale, color=color, label=label or "Allan deviation")
    c = line.get_color()
    if band:
        ax.fill_between(r.tau, r.ci_low * scale, r.ci_high * scale, color=c, alpha=0.2, lw=0,
                        label=f"{100 * r.confidence:.0f} % interval")
    if terms is not None:
        tt = np.geomspace(r.tau[0], r.tau[-1], 200)
        ax.loglog(tt, terms.adev(tt) * scale, color="k", lw=0.9, label="5-term fit")
        styles = dict(quantization=":", random_walk="--", bias_instability="-.", rate_random_walk=(0, (5, 2, 1, 2)),
                      rate_ramp=(0, (1, 3)))
        for name in TERMS:
            if getattr(terms, name).resolved:
                ax.loglog(tt, terms.adev(tt, terms=(name,)) * scale, color="0.35", lw=0.8, ls=styles[name],
                          label=_SHORT[name])
    return line
