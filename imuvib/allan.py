"""Overlapping Allan deviation, its confidence intervals and the five IEEE Std 952 noise terms: the public face.

The estimator and its two numerical routes, the EDF and χ² confidence intervals (Riley & Greenhall 2004; NIST SP
1065) are described in ``imuvib.noise.estimator`` and ``imuvib.noise.intervals``; the term model
σ²(τ) = 3Q²/τ² + N²/τ + (2 ln2/π) B² + K² τ/3 + R² τ²/2 (plus Gauss–Markov processes and sinusoids, chosen by
the data) and its fit in :func:`fit_noise_terms`; tables and exports (:func:`noise_table`,
:func:`noise_model` for Kalibr, VINS, ORB-SLAM3), the static-log planner :func:`required_duration`,
:func:`compare_runs` and :func:`inflight_noise` in their own modules.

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
