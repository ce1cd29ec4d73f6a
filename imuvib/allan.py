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
    σ²(τ) = 3Q²/τ² + N²/τ + (2 ln2/π) B² + K² τ/3 + R² τ²/2 (optionally plus Gauss–Markov processes and
    sinusoids), fitted to ln σ² with weights from the variance of ln χ²_ν/ν, from an automatic τ_min chosen by a
    goodness-of-fit test; terms are resolved only when the data need them, otherwise a model-free bound is given;
    the floor (ADEV minimum over τ ≤ T/10) is reported with its τ, interval and a plateau flag (see the function).
    Tables and exports: :func:`noise_table`, :func:`noise_model` (Kalibr, VINS, ORB-SLAM3), the static-log
    planner :func:`required_duration`, :func:`compare_runs`, :func:`inflight_noise`.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import scipy.interpolate
import scipy.optimize
import scipy.special
import scipy.stats

from . import adev
from .conventions import DISPLAY_UNITS  # re-exported: allan.DISPLAY_UNITS is conventions.DISPLAY_UNITS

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
    results = _run_columns(_one_column, [(cols[:, j], ms, overlapping, route)
                                         for j in range(k)], workers)
    return _adev_result(results, ms, N, fs, overlapping, confidence, one_d=np.ndim(x) == 1)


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
    return _adev_result(results, ms, N, src.fs, overlapping, confidence, one_d=False)


def _adev_result(results, ms, N, fs, overlapping, confidence, *, one_d) -> AllanDeviation:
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
#: Kinds accepted in ``extra_terms`` of :func:`fit_noise_terms` (each entry adds one process).
EXTRA_KINDS = ("gauss_markov", "sinusoid")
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
#: Noise exponent α (S ∝ f^α) that each term produces, for the EDF of the planner.
TERM_ALPHA = {"quantization": 2, "random_walk": 0, "bias_instability": -1, "rate_random_walk": -2, "rate_ramp": -2}
# Correlation of overlapping Allan-variance estimates at two cluster sizes with ratio r ≥ 1, per noise type α:
# ρ = c + (1 − c)·r^(−β). Fitted to Monte-Carlo correlation matrices of 300 realisations of each power-law noise
# (2^15 samples, the default grid): white PM ≈ 0.47 for any distinct pair, white FM 0.5/0.14 at r = 2/4,
# flicker FM 0.65/0.25, random-walk FM 0.86/0.63/0.45 at r = 2/4/8.
_CORR = {2: (0.47, 2.0), 1: (0.25, 1.2), 0: (0.0, 1.1), -1: (0.0, 0.75), -2: (0.0, 0.45)}
_NAN2 = (float("nan"), float("nan"))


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
    """

    value: float
    low: float
    high: float
    tau_range: tuple
    resolved: bool = True
    bound: float = float("nan")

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
        Whether the curve is flat (``|slope| < 0.1`` over a 0.5-decade stretch that contains the floor); without a plateau
        ``floor_ieee`` is only the upper end of B.
    extra : tuple of dict
        Extra processes fitted (``{"kind": "gauss_markov", "sigma": [x], "tau_c": [s]}``,
        ``{"kind": "sinusoid", "amplitude": [x], "frequency": [Hz]}``).
    extra_terms : tuple of str
        What was asked for.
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

    def __iter__(self):
        return iter((name, getattr(self, name)) for name in TERMS)

    @property
    def window(self) -> tuple:
        """τ range [s] of the fit (τ_min, τ_max)."""
        return self.tau_window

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


def _correlation(tau, alpha):
    """Model correlation matrix of overlapping Allan-variance estimates (see :data:`_CORR`), made positive
    definite."""
    rho = _raw_correlation(tau, alpha)
    w, v = np.linalg.eigh(rho)
    rho = (v * np.maximum(w, 1e-9)) @ v.T
    d = np.sqrt(np.diag(rho))
    return rho / np.outer(d, d)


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


# --------------------------------------------------------------------------------------------- logs, tables

_SHORT = {"quantization": "Q", "random_walk": "N", "bias_instability": "B", "rate_random_walk": "K",
          "rate_ramp": "R"}
_AXES = ("gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z")
#: Fewest samples per axis :func:`analyse_log` accepts (a few clusters at the longest τ of a useful fit).
MIN_LOG_SAMPLES = 256


@dataclass(frozen=True)
class NoiseAnalysis:
    """Allan deviations and fitted noise terms of every inertial axis of a log.

    ``adev[axis]`` is the one-column :class:`AllanDeviation`, ``terms[axis]`` the :class:`NoiseTerms` (SI).
    """

    adev: dict
    terms: dict
    fs: float
    duration: float


def _log_axes(log) -> tuple[list, float]:
    """Inertial columns and sample rate of a log, with clear errors naming the column."""
    import pandas as pd

    from .io import LogFormatError

    if not isinstance(log, pd.DataFrame):
        raise TypeError(f"expected a log (pandas.DataFrame from imuvib.io.load_log), got {type(log).__name__}")
    axes = [a for a in _AXES if a in log.columns]
    if not axes:
        raise LogFormatError(f"log has none of the columns {', '.join(_AXES)}")
    if "fs" not in log.attrs:
        raise LogFormatError("log.attrs has no 'fs' [Hz]")
    fs = float(log.attrs["fs"])
    if len(log) < MIN_LOG_SAMPLES:
        raise LogFormatError(f"log has {len(log)} samples: the noise fit needs at least {MIN_LOG_SAMPLES} (a few "
                             "clusters at the longest averaging time); record a longer static log")
    for a in axes:
        x = log[a].to_numpy(dtype=float)
        bad = ~np.isfinite(x)
        if bad.any():
            raise LogFormatError(f"column {a!r} has {int(bad.sum())} NaN/inf value(s), first at row "
                                 f"{int(np.argmax(bad))}: the Allan deviation needs gap-free data")
        if np.ptp(x) == 0:
            raise LogFormatError(f"column {a!r} is constant ({x[0]:g}): no noise to analyse (sensor not running, "
                                 "or a column of zeros)")
    return axes, fs


def analyse_log(log, taus=None, **fit_kw) -> NoiseAnalysis:
    """Allan deviation (all inertial axes at once) and :func:`fit_noise_terms` for each axis of a log.

    Parameters
    ----------
    log : pandas.DataFrame
        A static log (:func:`imuvib.io.load_log`), SI units, ``attrs["fs"]`` [Hz].
    taus : optional
        τ grid, see :func:`allan_deviation`.
    **fit_kw
        Passed to :func:`fit_noise_terms` (``tau_min``, ``tau_max``, ``extra_terms``, ``confidence``).

    Returns
    -------
    NoiseAnalysis

    Raises
    ------
    TypeError
        ``log`` is not a DataFrame.
    imuvib.io.LogFormatError
        No inertial column, no ``fs``, too few samples, NaN/inf or a constant column (named).
    """
    axes, fs = _log_axes(log)
    log = longest_run(log)
    res = allan_deviation(log[axes].to_numpy(dtype=float), fs, taus)
    cols = {a: res.column(j) for j, a in enumerate(axes)}
    terms = {a: fit_noise_terms(r, **fit_kw) for a, r in cols.items()}
    return NoiseAnalysis(adev=cols, terms=terms, fs=fs, duration=len(log) / fs)


def _analysis(log, analysis):
    if analysis is not None:
        return analysis
    if isinstance(log, NoiseAnalysis):
        return log
    return analyse_log(log)


def longest_run(log):
    """The log itself when it has no gap; else its longest contiguous run, with a warning that says so.

    A cluster of the Allan variance must not span a gap (the missing samples are not zero rate), so a log with
    gaps is analysed on its longest gap-free stretch (:func:`imuvib.schema.contiguous_runs`).
    """
    import warnings

    from .schema import contiguous_runs

    runs = contiguous_runs(log)
    if len(runs) <= 1:
        return log
    best = max(runs, key=lambda r: r.stop - r.start)
    n = best.stop - best.start
    warnings.warn(f"{log.attrs.get('source') or 'log'}: {len(runs) - 1} gap(s): the Allan deviation uses the longest "
                  f"contiguous run, {n} of {len(log)} samples from t={float(log.index[best.start]):.6g} s "
                  "(no cluster spans a gap)", stacklevel=3)
    out = log.iloc[best]
    out.attrs = {**log.attrs, "gaps": []}
    return out


def to_display(axis: str, term: str, value):
    """SI → thesis display units for ``axis`` ("gyro_*" or "acc_*") and a term name.

    Parameters
    ----------
    axis : str
        Column name.
    term : str
        One of :data:`TERMS`.
    value : array_like
        Value(s) in SI units.

    Returns
    -------
    (ndarray, str)
        The value(s) in display units and the unit.
    """
    kind = "gyro" if axis.startswith("gyro") else "acc"
    unit, k = DISPLAY_UNITS[kind][term]
    return np.asarray(value) * k, unit


def noise_table(log, *, analysis: NoiseAnalysis | None = None):
    """One row per axis: the five terms, the floor and the goodness of fit, in the thesis's display units.

    Accelerometers: Q [m/s], N [m/s/√h], B [m/s/h], K [m/s/h/√h], R [m/s/h²]; gyroscopes: Q [°], N [°/√h],
    B [°/h], K [°/h/√h], R [°/h²] (column ``units`` lists them). Each term ``X`` has columns ``X``, ``X low``,
    ``X high`` and ``X bound``; an unresolved term has ``X`` = NaN, ``X low`` = 0 and ``X high`` = its model-free
    bound. Bias instability is given from the floor (the ADEV minimum over τ ≤ T/10, never at the last τ of the
    grid): ``floor``, ``floor low``, ``floor high``, ``τ floor [s]``, ``floor/0.664``, ``plateau``; the fitted
    ``B`` only when resolved. ``B (ADEV min)``, ``B (min/0.664)``, ``τ at min [s]`` are the same floor under
    their former names. The fit is described by ``window min [s]``, ``window max [s]``, ``chi2/dof``, ``p``
    and ``adequate``.

    Parameters
    ----------
    log : pandas.DataFrame or NoiseAnalysis
        A static log, or an analysis already made.
    analysis : NoiseAnalysis, optional
        Reuse an analysis of ``log``.

    Returns
    -------
    pandas.DataFrame
        Indexed by axis.
    """
    import pandas as pd

    an = _analysis(log, analysis)
    rows = []
    for axis, nt in an.terms.items():
        row = {"axis": axis}
        units = []
        for term in TERMS:
            t = getattr(nt, term)
            s = _SHORT[term]
            (v, lo, hi, bd), unit = to_display(axis, term, [t.value, t.low, t.high, t.bound])
            row[s], row[f"{s} low"], row[f"{s} high"], row[f"{s} bound"] = float(v), float(lo), float(hi), float(bd)
            units.append(unit)
        (fv, fl, fh), _ = to_display(axis, "bias_instability", [nt.floor.value, nt.floor.low, nt.floor.high])
        row.update({"floor": float(fv), "floor low": float(fl), "floor high": float(fh),
                    "τ floor [s]": nt.floor.tau_range[0], "floor/0.664": float(fv) / BI_FACTOR,
                    "plateau": nt.plateau, "B (ADEV min)": float(fv), "B (min/0.664)": float(fv) / BI_FACTOR,
                    "τ at min [s]": nt.floor.tau_range[0], "window min [s]": nt.window[0],
                    "window max [s]": nt.window[1], "chi2/dof": nt.chi2 / nt.dof, "p": nt.p_value,
                    "adequate": nt.adequate})
        row["units"] = ", ".join(f"{_SHORT[t]} [{u}]" for t, u in zip(TERMS, units))
        rows.append(row)
    return pd.DataFrame(rows).set_index("axis")


# --------------------------------------------------------------------------------------------- exports

#: Keys of each export format: (noise density gyro, acc; random walk gyro, acc; rate key).
_FORMATS = {
    "kalibr": ("gyroscope_noise_density", "accelerometer_noise_density", "gyroscope_random_walk",
               "accelerometer_random_walk", "update_rate"),
    "vins": ("gyr_n", "acc_n", "gyr_w", "acc_w", None),
    "orbslam3": ("IMU.NoiseGyro", "IMU.NoiseAcc", "IMU.GyroWalk", "IMU.AccWalk", "IMU.Frequency"),
}
_EXPORT_UNITS = {("gyro", "random_walk"): "rad/s/sqrt(Hz)", ("acc", "random_walk"): "m/s^2/sqrt(Hz)",
                 ("gyro", "rate_random_walk"): "rad/s^2/sqrt(Hz)", ("acc", "rate_random_walk"): "m/s^3/sqrt(Hz)"}


def _pick_axis(an: NoiseAnalysis, kind: str, term: str, axis) -> str | None:
    """The axis a value comes from: ``axis`` (0–2, "x"/"y"/"z" or a column name) or the worst (largest quoted)."""
    axes = [a for a in an.terms if a.startswith(kind)]
    if not axes:
        return None
    if axis is not None:
        suffix = {0: "x", 1: "y", 2: "z"}.get(axis, str(axis).split("_")[-1])
        name = f"{kind}_{suffix}"
        if name not in an.terms:
            raise ValueError(f"axis={axis!r}: the log has no column {name!r} (has {', '.join(an.terms)})")
        return name
    return max(axes, key=lambda a: getattr(an.terms[a], term).quoted)


def _export_value(an, kind, term, axis, inflight):
    """(value, comment) of one exported quantity."""
    a = _pick_axis(an, kind, term, axis)
    nt = an.terms[a]
    t = getattr(nt, term)
    how = "fitted" if t.resolved else "upper bound (not resolved by this log)"
    if not nt.adequate:
        how += f"; fit not adequate (p = {nt.p_value:.2g})"
    v = t.quoted
    if inflight is not None and term == "random_walk":
        f = float(inflight.loc[a, "factor"])
        v *= f
        how += f"; x {f:.3g} in-flight factor (imuvib.allan.inflight_noise)"
    pick = "chosen axis" if axis is not None else "worst axis"
    return v, f"{_EXPORT_UNITS[(kind, term)]}, continuous-time; {a} ({pick}); {how}"


def noise_model(log_or_terms, *, format: str, axis=None, inflight=None, rostopic: str = "/imu0",
                fs: float | None = None) -> str:
    """The noise parameters as the text a VIO/calibration tool reads (YAML).

    Every value is continuous-time (a white-noise density N [rad/s/√Hz, m/s²/√Hz] and a bias random walk
    K [rad/s²/√Hz, m/s³/√Hz]; the tool discretises them itself: σ_d = N·√fs, σ_bd = K/√fs) and carries a comment
    with its unit, the axis it came from and whether it is fitted or a bound. Formats:

    * ``"kalibr"`` — Kalibr ``imu.yaml`` (also read by OpenVINS): ``*_noise_density``, ``*_random_walk``,
      ``update_rate``, ``rostopic``;
    * ``"vins"`` — VINS-Mono / VINS-Fusion ``acc_n gyr_n acc_w gyr_w`` (paste into the config; its OpenCV
      ``%YAML:1.0`` header is left out);
    * ``"orbslam3"`` — ORB-SLAM3 ``IMU.NoiseGyro IMU.NoiseAcc IMU.GyroWalk IMU.AccWalk IMU.Frequency``.

    Parameters
    ----------
    log_or_terms : pandas.DataFrame, NoiseAnalysis or dict
        A static log, its :func:`analyse_log` result, or ``{axis: NoiseTerms}`` (column names as keys).
    format : str
        One of ``"kalibr"``, ``"vins"``, ``"orbslam3"``.
    axis : int or str, optional
        0/1/2, "x"/"y"/"z": take every value from that axis (default: the worst axis of each quantity).
    inflight : pandas.DataFrame, optional
        :func:`inflight_noise` result: multiply the noise densities by its ``factor`` per axis.
    rostopic : str
        Kalibr's ``rostopic``.
    fs : float, optional
        IMU rate [Hz] for the rate key when ``log_or_terms`` is a dict of terms (else the log's).

    Returns
    -------
    str
        YAML text.

    Raises
    ------
    ValueError
        Unknown format or axis.
    TypeError
        A dict whose values are not :class:`NoiseTerms`.
    """
    if format not in _FORMATS:
        raise ValueError(f"format={format!r}: expected one of {', '.join(_FORMATS)}")
    if isinstance(log_or_terms, dict):
        if not all(isinstance(v, NoiseTerms) for v in log_or_terms.values()):
            raise TypeError("a dict given to noise_model must map axis names to NoiseTerms")
        an = NoiseAnalysis(adev={}, terms=dict(log_or_terms), fs=float("nan") if fs is None else float(fs),
                           duration=float("nan"))
    else:
        an = _analysis(log_or_terms, None)
    keys = _FORMATS[format]
    src = (f"static log, {an.duration / 3600:.2f} h at {an.fs:g} Hz" if math.isfinite(an.duration)
           else "fitted terms")
    lines = [f"# IMU noise model for {format}, from imuvib.allan ({src})"]
    for key, kind, term in ((keys[0], "gyro", "random_walk"), (keys[1], "acc", "random_walk"),
                            (keys[2], "gyro", "rate_random_walk"), (keys[3], "acc", "rate_random_walk")):
        if not any(a.startswith(kind) for a in an.terms):
            continue
        v, note = _export_value(an, kind, term, axis, inflight)
        lines.append(f"{key}: {v:.6e}  # {note}")
    if keys[4] and math.isfinite(an.fs):
        lines.append(f"{keys[4]}: {an.fs:.6g}  # Hz, the IMU's sample rate")
    elif keys[4]:
        lines.append(f"# {keys[4]}: set the IMU's sample rate [Hz] (not known from the terms; pass fs=)")
    if format == "kalibr":
        lines.append(f"rostopic: {rostopic}")
    return "\n".join(lines) + "\n"


def kalibr_yaml(log, *, analysis: NoiseAnalysis | None = None, rostopic: str = "/imu0") -> str:
    """The Kalibr ``imu.yaml`` noise block (continuous time, worst axis): ``noise_model(..., format="kalibr")``.

    A key is marked "upper bound" only when the value written is one (the worst axis's term is not resolved).

    Parameters
    ----------
    log : pandas.DataFrame or NoiseAnalysis
        A static log, or its analysis.
    analysis : NoiseAnalysis, optional
        Reuse an analysis of ``log``.
    rostopic : str
        Kalibr's ``rostopic``.

    Returns
    -------
    str
        YAML text.
    """
    return noise_model(_analysis(log, analysis), format="kalibr", rostopic=rostopic)


# --------------------------------------------------------------------------------------------- planner


def _required_edf(rel_error: float, confidence: float) -> float:
    """EDF ν at which the χ² interval of σ at ``confidence`` spans ±``rel_error`` (the wider side)."""
    def width(nu):
        lo, hi = chi2_interval(1.0, nu, confidence)
        return max(hi - 1.0, 1.0 - lo) - rel_error
    hi = 10.0
    while width(hi) > 0:
        hi *= 4
    return float(scipy.optimize.brentq(width, 0.5, hi, xtol=1e-6, rtol=1e-9))


def _term_values(terms) -> dict:
    if isinstance(terms, NoiseTerms):
        return {name: (t.value if t.resolved else t.bound) for name, t in terms}
    if isinstance(terms, dict):
        bad = [k for k in terms if k not in TERMS]
        if bad:
            raise ValueError(f"unknown term(s) {bad}: expected names among {TERMS}")
        vals = {k: float(v) for k, v in terms.items()}
        if any(not math.isfinite(v) or v < 0 for v in vals.values()):
            raise ValueError(f"term values must be finite and ≥ 0 (SI units), got {vals}")
        return vals
    raise TypeError(f"terms must be a NoiseTerms or a dict of SI values, got {type(terms).__name__}")


def required_duration(terms, *, fs: float, rel_error: float = 0.25, confidence: float = 0.68):
    """How long a static log sampled at ``fs`` must be to estimate each term to ±``rel_error``.

    For each of ``random_walk``, ``bias_instability``, ``rate_random_walk`` and ``rate_ramp``: over the τ where
    that term supplies at least half of the model σ² (from the given values), the shortest record T whose
    overlapping-ADEV point at that τ has enough degrees of freedom (NIST SP 1065 Table 5 EDF for the term's noise
    type, with τ ≤ T/4) for a χ² interval of ±``rel_error`` at ``confidence``. ``inf`` where the term never
    dominates (or has no value). An unresolved term of a :class:`NoiseTerms` is planned with its bound, so its
    duration is a lower limit.

    Parameters
    ----------
    terms : NoiseTerms or dict
        Fitted terms, or SI values by term name (e.g. datasheet values; missing terms are 0).
    fs : float
        Sample rate of the planned log [Hz].
    rel_error : float
        Wanted fractional half-width of the interval on σ at that τ.
    confidence : float
        Level of the interval.

    Returns
    -------
    pandas.Series
        Duration [s] per term name.

    Raises
    ------
    TypeError, ValueError
        Wrong ``terms``; ``fs``, ``rel_error`` or ``confidence`` out of range.
    """
    import pandas as pd

    vals = _term_values(terms)
    fs = float(fs)
    if not math.isfinite(fs) or fs <= 0:
        raise ValueError(f"fs must be finite and positive [Hz], got {fs}")
    if not 0 < rel_error < 1 or not 0 < confidence < 1:
        raise ValueError(f"rel_error and confidence must be in (0, 1), got {rel_error}, {confidence}")
    nu = _required_edf(rel_error, confidence)
    tau = np.geomspace(1.0 / fs, 1e8, 400)
    c = np.array([vals.get(k, 0.0) or 0.0 for k in TERMS]) ** 2
    parts = _design(tau) * c
    total = parts.sum(axis=1)
    out = {}
    for j, name in enumerate(TERMS[1:], start=1):
        dom = np.flatnonzero((parts[:, j] >= 0.5 * total) & (c[j] > 0))
        best = math.inf
        for k in dom:
            m = max(1.0, round(tau[k] * fs))
            n_lo = max(STOP_RATIO * m, 3 * m + 3)
            f = lambda n: edf_overlapping(TERM_ALPHA[name], m, n) - nu  # noqa: E731
            if f(n_lo) >= 0:
                n_req = n_lo
            else:
                n_hi = 2 * n_lo
                while f(n_hi) < 0:
                    n_hi *= 2
                n_req = scipy.optimize.brentq(f, n_lo, n_hi, xtol=0.5)
            best = min(best, n_req / fs)
        out[name] = best
    return pd.Series(out, name="duration [s]")


# --------------------------------------------------------------------------------------------- several runs


@dataclass(frozen=True)
class RunComparison:
    """Result of :func:`compare_runs` (display units of :data:`DISPLAY_UNITS`).

    Attributes
    ----------
    per_run : pandas.DataFrame
        One row per (run, axis): N, B (fitted, NaN if unresolved), floor, K and their half-widths.
    spread : pandas.DataFrame
        Per axis and term: mean over runs, between-run std, relative std, and χ²/dof of the runs against their own
        intervals (≫ 1: the intervals understate the run-to-run spread).
    halves : pandas.DataFrame
        Per (run, axis) for runs given as logs: N and K (or its bound) of the first and second half, their ratio;
        ``changed`` when the random walks of the halves differ by more than :data:`CHANGE_SIGMAS` combined standard
        errors (warm-up, non-stationarity).
    """

    per_run: object
    spread: object
    halves: object


def _run_terms(res: AllanDeviation, axis_name: str) -> dict:
    nt = fit_noise_terms(res)
    row = {}
    for term, s in (("random_walk", "N"), ("bias_instability", "B"), ("rate_random_walk", "K")):
        t = getattr(nt, term)
        (v, lo, hi, bd), _ = to_display(axis_name, term, [t.value, t.low, t.high, t.bound])
        row[s], row[f"{s} ±"], row[f"{s} bound"] = float(v), float((hi - lo) / 2) if t.resolved else np.nan, float(bd)
    (f, fl, fh), _ = to_display(axis_name, "bias_instability", [nt.floor.value, nt.floor.low, nt.floor.high])
    row["floor"], row["floor ±"] = float(f), float((fh - fl) / 2)
    row["adequate"] = nt.adequate
    return row


#: Two estimates differ when their log difference exceeds this many combined standard errors.
CHANGE_SIGMAS = 3.0


def _differ(t1: NoiseTerm, t2: NoiseTerm, confidence: float) -> bool:
    """Whether two resolved terms differ by more than :data:`CHANGE_SIGMAS` combined (log) standard errors."""
    z = scipy.stats.norm.ppf(0.5 + confidence / 2)
    se = [(math.log(t.high) - math.log(t.low)) / (2 * z) for t in (t1, t2)]
    return abs(math.log(t2.value / t1.value)) > CHANGE_SIGMAS * math.hypot(*se)


def compare_runs(results, *, names=None) -> RunComparison:
    """Compare several static runs of one sensor: per-run terms, between-run spread, stationarity.

    Parameters
    ----------
    results : sequence of pandas.DataFrame or AllanDeviation
        Static logs, or Allan deviations (one or several columns; columns are named like the log's axes if
        there are six, else ``col0``, ``col1``, ...). The half-split stationarity check needs logs.
    names : sequence of str, optional
        Run names (default ``run1``, ``run2``, ...).

    Returns
    -------
    RunComparison

    Raises
    ------
    ValueError
        Fewer than two runs.
    """
    import pandas as pd

    results = list(results)
    if len(results) < 2:
        raise ValueError(f"compare_runs needs at least two runs, got {len(results)}")
    names = list(names) if names is not None else [f"run{i + 1}" for i in range(len(results))]
    rows, halves = [], []
    for name, item in zip(names, results):
        if isinstance(item, AllanDeviation):
            k = item.n_columns
            labels = list(_AXES) if k == 6 else [f"col{j}" for j in range(k)]
            cols = {lab: item.column(j) for j, lab in enumerate(labels)}
        else:
            axes, fs = _log_axes(item)
            res = allan_deviation(item[axes].to_numpy(dtype=float), fs)
            cols = {a: res.column(j) for j, a in enumerate(axes)}
            n2 = len(item) // 2
            first = analyse_log(item.iloc[:n2])
            second = analyse_log(item.iloc[n2:])
            for a in axes:
                h = {"run": name, "axis": a}
                for term, s in (("random_walk", "N"), ("rate_random_walk", "K")):
                    t1, t2 = getattr(first.terms[a], term), getattr(second.terms[a], term)
                    h[f"{s} first"] = float(to_display(a, term, t1.quoted)[0])
                    h[f"{s} second"] = float(to_display(a, term, t2.quoted)[0])
                    h[f"{s} ratio"] = h[f"{s} second"] / h[f"{s} first"]
                t1, t2 = first.terms[a].random_walk, second.terms[a].random_walk
                h["changed"] = bool(t1.resolved and t2.resolved and _differ(t1, t2, first.terms[a].confidence))
                halves.append(h)
        for a, r in cols.items():
            rows.append({"run": name, "axis": a, **_run_terms(r, a if a in _AXES else "gyro_x")})
    per_run = pd.DataFrame(rows).set_index(["run", "axis"])
    spread = []
    for a, g in per_run.groupby(level="axis", sort=False):
        for s in ("N", "B", "floor"):
            v, e = g[s].to_numpy(float), g[f"{s} ±"].to_numpy(float)
            ok = np.isfinite(v) & np.isfinite(e) & (e > 0)
            w = 1 / e[ok] ** 2
            mean_w = float(np.sum(w * v[ok]) / np.sum(w)) if ok.sum() else np.nan
            chi2 = float(np.sum(((v[ok] - mean_w) / e[ok]) ** 2) / (ok.sum() - 1)) if ok.sum() > 1 else np.nan
            finite = v[np.isfinite(v)]
            spread.append({"axis": a, "term": s, "runs": len(finite),
                           "mean": float(finite.mean()) if len(finite) else np.nan,
                           "std": float(finite.std(ddof=1)) if len(finite) > 1 else np.nan,
                           "rel std": float(finite.std(ddof=1) / finite.mean()) if len(finite) > 1 else np.nan,
                           "chi2/dof": chi2})
    halves_df = pd.DataFrame(halves).set_index(["run", "axis"]) if halves else pd.DataFrame()
    return RunComparison(per_run=per_run, spread=pd.DataFrame(spread).set_index(["axis", "term"]), halves=halves_df)


# --------------------------------------------------------------------------------------------- in flight

#: Default band [Hz] of :func:`inflight_noise` as fractions of fs: above attitude motion, below the roll-off.
INFLIGHT_BAND = (0.08, 0.2)
#: Half-width [Hz] cut around every engine harmonic (and its aliases) when the log has an ``rpm`` column.
INFLIGHT_LINE_HALF_WIDTH = 1.5
#: Number of engine harmonics cut (the median of the PSD is robust to the weaker ones left).
INFLIGHT_HARMONICS = 4


def _broadband_density(x: np.ndarray, fs: float, band, rpm=None) -> float:
    """White-noise density N [x/√Hz] = √(S/2) from the median of the one-sided Welch PSD S over ``band``,
    without the bins near engine harmonics (median: robust to lines that remain)."""
    from scipy import signal

    nper = int(min(len(x), 2 ** round(math.log2(max(64, 4 * fs)))))
    f, s = signal.welch(x - np.mean(x), fs=fs, nperseg=nper)
    keep = (f >= band[0]) & (f <= band[1])
    if rpm is not None and np.any(np.asarray(rpm) > 0):
        f0 = np.asarray(rpm, float)
        f0 = f0[f0 > 0] / 60.0
        for h in range(1, INFLIGHT_HARMONICS + 1):
            for fr in np.unique(np.round(h * np.percentile(f0, [25, 50, 75]), 1)):
                a = abs(((fr + fs / 2) % fs) - fs / 2)  # alias into [0, fs/2]
                keep &= np.abs(f - a) > INFLIGHT_LINE_HALF_WIDTH
    if keep.sum() < 5:
        raise ValueError(f"fewer than 5 PSD bins in the band {band} Hz free of engine lines: give another band")
    return math.sqrt(float(np.median(s[keep])) / 2)


def inflight_noise(flight_log, static, *, band=None):
    """Broadband noise density of a flight against the static one, per axis (for VIO configurations).

    The flight's density is √(S/2) of the median Welch PSD over ``band`` (default 8–20 % of fs: above the
    attitude motion, below the on-chip filter's roll-off), leaving out the engine harmonics and their aliases
    when the log has an ``rpm`` column; the static one is measured the same way on a static log, or taken from a
    :func:`noise_table` (its N, or its bound).

    Parameters
    ----------
    flight_log : pandas.DataFrame
        The user's flight (SI units, ``attrs["fs"]``).
    static : pandas.DataFrame
        A static log of the same sensor, or its :func:`noise_table`.
    band : (float, float), optional
        Frequency band [Hz].

    Returns
    -------
    pandas.DataFrame
        Index axis; columns ``static_density``, ``flight_density`` (both [rad/s/√Hz] or [m/s²/√Hz]),
        ``factor`` (flight / static), ``band [Hz]``.
    """
    import pandas as pd

    axes, fs = _log_axes(flight_log)
    band = tuple(band) if band is not None else (INFLIGHT_BAND[0] * fs, INFLIGHT_BAND[1] * fs)
    rpm = flight_log["rpm"].to_numpy(float) if "rpm" in flight_log.columns else None
    table = static if isinstance(static, pd.DataFrame) and "N" in static.columns else None
    if table is None:
        s_axes, s_fs = _log_axes(static)
    rows = []
    for a in axes:
        fl = _broadband_density(flight_log[a].to_numpy(float), fs, band, rpm)
        if table is not None:
            n = table.loc[a, "N"] if np.isfinite(table.loc[a, "N"]) else table.loc[a, "N bound"]
            st = float(n) / DISPLAY_UNITS["gyro" if a.startswith("gyro") else "acc"]["random_walk"][1]
        else:
            srpm = static["rpm"].to_numpy(float) if "rpm" in static.columns else None
            st = _broadband_density(static[a].to_numpy(float), s_fs, band, srpm)
        rows.append({"axis": a, "static_density": st, "flight_density": fl, "factor": fl / st,
                     "band [Hz]": f"{band[0]:.3g}–{band[1]:.3g}"})
    return pd.DataFrame(rows).set_index("axis")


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
        tt = np.geomspace(terms.window[0], terms.window[1], 200) if np.isfinite(terms.window[0]) else tt
        ax.loglog(tt, terms.adev(tt) * scale, color="k", lw=0.9,
                  label="fit" + (" (+ extra terms)" if terms.extra else " (5 terms)"))
        styles = dict(quantization=":", random_walk="--", bias_instability="-.", rate_random_walk=(0, (5, 2, 1, 2)),
                      rate_ramp=(0, (1, 3)))
        for name in TERMS:
            if getattr(terms, name).resolved:
                ax.loglog(tt, terms.adev(tt, terms=(name,)) * scale, color="0.35", lw=0.8, ls=styles[name],
                          label=_SHORT[name])
    return line


__all__ = [
    "STOP_RATIO", "DEFAULT_NUM_TAUS", "MIN_SAMPLES", "ONE_SIGMA", "BI_FACTOR", "TERMS", "EXTRA_KINDS",
    "UPPER_LEVEL", "ADEQUATE_P", "FLOOR_RATIO", "TAU_MIN_SAMPLES", "DISPLAY_UNITS", "MIN_LOG_SAMPLES",
    "AllanDeviation", "NoiseTerm", "NoiseTerms", "NoiseAnalysis", "RunComparison",
    "allan_deviation", "cluster_sizes", "noise_id", "edf_overlapping", "chi2_interval",
    "fit_noise_terms", "upper_limit", "gauss_markov_avar", "sinusoid_avar",
    "analyse_log", "longest_run", "to_display", "noise_table", "noise_model", "kalibr_yaml", "required_duration",
    "compare_runs", "inflight_noise", "plot_adev",
]
