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

The code lives in the :mod:`imuvib.noise` package, one module per job; this module is its public face and
re-exports every name (``imuvib.allan.X`` is ``imuvib.noise.X``).
"""

from __future__ import annotations

from . import adev
from .noise import *  # noqa: F401,F403 -- the public face of imuvib.noise
from .noise import __all__  # noqa: F401

# Kept for the tests of the kernels that reach them through this module.
_integrate = adev.integrate
_sums_direct = adev.sums_direct
_sums_fft = adev.sums_fft
