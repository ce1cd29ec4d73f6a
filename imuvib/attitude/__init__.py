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
   force gives roll and pitch; yaw is ``heading_rad``.
3. Gyro mechanization: the increment of sample k is ``ω_k Δt_k`` (rectangular rule) or
   ``(ω_{k−1} + ω_k) Δt_k / 2`` (trapezoidal rule; the default unless the feedback names a rule); its
   rotation-vector quaternion updates the attitude, ``q_k = q_ie,k* ⊗ q_{k−1} ⊗ q(Δθ_k)``, where ``q_ie,k`` turns
   the N-frame by the Earth rate ``ω_ie^n = Ω (cos L, 0, −sin L)`` over ``Δt_k`` (the measured Earth rate is
   removed; transport rate is neglected: the vehicle is taken as stationary). The increment over a gap (an interval
   over :data:`~imuvib.attitude.events.GAP_FACTOR` median periods) is taken as zero. The integration is compiled
   (:mod:`imuvib.attitude.fast`); :func:`imuvib.attitude.openloop.open_loop` evaluates the same product as a numpy
   scan: the N-frame rotations commute, so ``q_k = q(−ω_ie^n (t_k − t_0)) ⊗ q_0 ⊗ Π q(Δθ_j)``.
4. Accelerometer attitude: the initial offset (the part of the mean initial specific force that departs from the
   local normal gravity, along its direction; only when under :data:`OFFSET_MAX` of g) is subtracted, a causal moving average of :data:`ACC_AVERAGE` s is
   applied, and every sample is coarse-aligned.

The feedback (:class:`Feedback`)
--------------------------------
The error between the accelerometer and the gyro attitude is low-pass filtered by ``T(s) = a/(s + a)``, multiplied
by the gain ``k`` [1/s] and fed back into the gyro integration as an angular rate. See :class:`Feedback` for the two
ways of forming the error, the discretisation and the options, and :func:`loop_poles` for the linearised loop.
``Feedback(vibration=True)`` weights the accelerometer by the vibration measured on the log
(:mod:`imuvib.attitude.vibration`).

After the fact
--------------
``mechanize(log, feedback=..., smoother=True)`` is the **non-causal** estimate of :mod:`imuvib.attitude.smoother`:
the loop run forward and on the time-reversed log, averaged, then a zero-phase correction of the remaining tilt
error. Without ``smoother`` every estimate uses no sample after its own.
"""

from __future__ import annotations

from ..conventions import ACC, ANGLES, GYRO, REF
from ..earth import EARTH_RATE, earth_rate_ned, normal_gravity
from .adaptive import ADAPT_ACC, ADAPT_RATE, ADAPT_TAU, adaptive_weight
from .alignment import ALIGN_MAX, ALIGN_RATE, ALIGN_TAU, coarse_alignment
from .feedback import LN9, Feedback, loop_poles
from .mechanization import mechanize
from .prepare import ACC_AVERAGE, FILTER_PAD, OFFSET_MAX
from .rest import REST_ACC, REST_BIAS_TAU, REST_GYRO, REST_MIN, REST_TAU, rest_mask
from .scoring import initial_heading, reference_angles, rms_error
from .tuning import leave_one_out, preset_candidates, score_grid, score_smoother, tune_feedback

__all__ = ["EARTH_RATE", "normal_gravity", "earth_rate_ned", "coarse_alignment", "Feedback", "loop_poles", "mechanize",
           "rms_error", "reference_angles", "initial_heading", "tune_feedback", "score_grid", "score_smoother", "leave_one_out", "preset_candidates", "rest_mask", "adaptive_weight",
           "GYRO", "ACC", "REF", "ANGLES", "LN9", "ALIGN_TAU", "ALIGN_RATE", "ALIGN_MAX", "OFFSET_MAX", "ACC_AVERAGE",
           "FILTER_PAD", "REST_TAU", "REST_GYRO", "REST_ACC", "REST_MIN", "REST_BIAS_TAU", "ADAPT_ACC", "ADAPT_RATE",
           "ADAPT_TAU"]
