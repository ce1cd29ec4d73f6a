"""PX4's gyro filter chain (``VehicleAngularVelocity::FilterAngularVelocity``, main 2026-03).

Order, all at the raw FIFO rate: ESC-RPM notches (each ESC, harmonics 1…``IMU_GYRO_DNF_HMC``) → FFT notches →
``IMU_GYRO_NF0`` → ``IMU_GYRO_NF1`` → ``LowPassFilter2p(IMU_GYRO_CUTOFF)``.

* Notches: :func:`~imuvib.firmware.biquad.px4_notch` (infinite depth, exact −3 dB width), off at ``f0 ≥ fs/2``;
  started in the steady state of the first sample. A moving notch is updated once per FIFO message
  (``fs/IMU_GYRO_RATEMAX`` samples) when its centre moved by more than 0.1 Hz, keeping its state, and is reset
  (steady state of the current sample) when it jumps by more than its width.
* ESC-RPM harmonic k sits at ``max(k·f_esc, max(DNF_MIN, DNF_BW) + (k−1)·DNF_BW/2)``: *parked*, not disabled, at
  low RPM; every harmonic has the width ``IMU_GYRO_DNF_BW``. ``esc_rpm`` is mechanical (the DShot driver divides by
  ``MOT_POLE_COUNT/2``).
* FFT notches sit at the spectrum peaks above 10 Hz (:mod:`~imuvib.firmware.tracker`, 3 peaks, common to the three
  axes here; PX4 tracks each axis), width ``clamp(fs/IMU_GYRO_FFT_LEN, 8, 30)``.
* The low-pass switches itself off (pass-through) at ``fc ≥ fs/2`` or ``fc ≤ 0``; it is not clamped.

Not modelled: an ESC silent for 3 s (its notches are disabled; here the last telemetry is held), the limit of one
newly initialised notch per update.
"""

from __future__ import annotations

import numpy as np

from . import biquad
from .chain import Stage, run_bank, static_stage, update_starts

__all__ = ["DEFAULTS", "RANGES", "INTEGER", "build", "rate", "dnf_centres"]

#: Defaults (``imu_gyro_parameters.c``, ``gyro_fft/parameters.c``, ``dshot/module.yaml``).
DEFAULTS = {
    "IMU_GYRO_CUTOFF": 40.0, "IMU_DGYRO_CUTOFF": 20.0,
    "IMU_GYRO_NF0_FRQ": 0.0, "IMU_GYRO_NF0_BW": 20.0, "IMU_GYRO_NF1_FRQ": 0.0, "IMU_GYRO_NF1_BW": 20.0,
    "IMU_GYRO_RATEMAX": 400, "IMU_GYRO_DNF_EN": 0, "IMU_GYRO_DNF_BW": 15.0, "IMU_GYRO_DNF_HMC": 3,
    "IMU_GYRO_DNF_MIN": 25.0, "IMU_GYRO_FFT_EN": 0, "IMU_GYRO_FFT_MIN": 30.0, "IMU_GYRO_FFT_MAX": 150.0,
    "IMU_GYRO_FFT_LEN": 512, "IMU_GYRO_FFT_SNR": 10.0, "MOT_POLE_COUNT": 14,
}
#: Parameter ranges (the metadata's min–max).
RANGES = {
    "IMU_GYRO_CUTOFF": (0.0, 1000.0), "IMU_DGYRO_CUTOFF": (0.0, 1000.0),
    "IMU_GYRO_NF0_FRQ": (0.0, 1000.0), "IMU_GYRO_NF1_FRQ": (0.0, 1000.0),
    "IMU_GYRO_NF0_BW": (0.0, 100.0), "IMU_GYRO_NF1_BW": (0.0, 100.0), "IMU_GYRO_RATEMAX": (100, 2000),
    "IMU_GYRO_DNF_EN": (0, 3), "IMU_GYRO_DNF_BW": (5.0, 30.0), "IMU_GYRO_DNF_HMC": (1, 7),
    "IMU_GYRO_DNF_MIN": (0.0, 1000.0), "IMU_GYRO_FFT_MIN": (1.0, 1000.0), "IMU_GYRO_FFT_MAX": (1.0, 1000.0),
    "IMU_GYRO_FFT_SNR": (1.0, 30.0), "MOT_POLE_COUNT": (2, 400),
}
#: Parameters stored as INT32 (MAVLink type 6); the others are REAL32 (type 9).
INTEGER = {"IMU_GYRO_RATEMAX", "IMU_GYRO_DNF_EN", "IMU_GYRO_DNF_HMC", "IMU_GYRO_FFT_EN", "IMU_GYRO_FFT_LEN",
           "MOT_POLE_COUNT", "SDLOG_PROFILE"}
FFT_LENGTHS = (256, 512, 1024, 4096)


def rate(params: dict) -> float | None:
    """The filter rate [Hz] the parameters imply: PX4 runs at the raw FIFO rate, which no parameter states (None).

    Parameters
    ----------
    params : dict
        Parameter name → value.

    Returns
    -------
    float or None
        [Hz].
    """
    return None


def dnf_centres(f_esc, harmonics: int, bw: float, f_min: float) -> np.ndarray:
    """Centres [Hz] of the ESC-RPM notches: ``max(k·f_esc, max(f_min, bw) + (k−1)·bw/2)`` for k = 1…harmonics.

    Parameters
    ----------
    f_esc : array, shape (...,)
        Mechanical rotation rates [Hz].

    Returns
    -------
    ndarray, shape (..., harmonics)
    """
    k = np.arange(1, int(harmonics) + 1)
    floor = max(f_min, bw) + (k - 1) * bw / 2.0
    return np.maximum(np.asarray(f_esc, float)[..., None] * k, floor)


def _notch(fs, f0, bw):
    """PX4 notch sections with the firmware's enable rule, vectorised: off (identity) where f0 ≥ fs/2 or ≤ 0."""
    f0 = np.maximum(np.asarray(f0, float), 0.001 * fs)
    bw = max(float(bw), 0.001 * fs)
    b, a = biquad.px4_notch(fs, f0, bw)
    off = ~np.isfinite(f0) | (f0 >= fs / 2) | (np.asarray(f0) <= 0)
    b[off], a[off] = biquad.IDENTITY
    return b, a, ~off


def _moving(fs, centres, bw):
    """Apply PX4's update rules to per-update centres (nb, S): move only when |Δf| > 0.1 Hz, reset when |Δf| > bw.

    Returns per-block coefficients (nb, S, 3) ×2 and the reset flags (nb, S)."""
    nb, S = centres.shape
    applied = np.full(S, np.nan)
    used = np.empty_like(centres)
    reset = np.zeros((nb, S), bool)
    for j in range(nb):
        c = centres[j]
        on = np.isfinite(c) & (c < fs / 2)
        jump = np.abs(c - applied)
        move = on & ~(np.isfinite(applied) & (jump <= 0.1))
        reset[j] = on & np.isfinite(applied) & (jump > bw)
        applied = np.where(move, c, np.where(on, applied, np.nan))
        used[j] = applied
    b, a, _ = _notch(fs, used, bw)
    return b, a, reset


def _dnf_stage(p, fs, has_rpm):
    bw, H, fmin = float(p["IMU_GYRO_DNF_BW"]), int(np.clip(p["IMU_GYRO_DNF_HMC"], 1, 10)), float(p["IMU_GYRO_DNF_MIN"])
    enabled = bool(int(p["IMU_GYRO_DNF_EN"]) & 1) and has_rpm
    settings = dict(bandwidth_hz=bw, harmonics=H, min_hz=fmin, telemetry=has_rpm)
    every = max(1, int(round(fs / float(p["IMU_GYRO_RATEMAX"]))))

    def frozen(point):
        if not enabled or point.get("motor_hz") is None:
            return []
        b, a, on = _notch(fs, dnf_centres(point["motor_hz"], H, bw, fmin).ravel(), bw)
        return [(b[i], a[i]) for i in range(len(b)) if on[i]]

    def run(x, drive):
        if not enabled or drive.motor_hz is None:
            return x
        starts = update_starts(drive.n, every)
        c = dnf_centres(drive.motor_hz[starts], H, bw, fmin).reshape(len(starts), -1)  # ESC-major, then harmonic
        B, A, reset = _moving(fs, c, bw)
        return run_bank(x, starts, B, A, init="steady", reset=reset)

    return Stage("IMU_GYRO_DNF (ESC RPM)", "rpm_notch", dict(settings, enabled=enabled), frozen, run)


def _fft_args(p, fs):
    return dict(f_min=max(float(p["IMU_GYRO_FFT_MIN"]), 10.0), f_max=min(float(p["IMU_GYRO_FFT_MAX"]), fs / 2),
                count=3, nperseg=int(p["IMU_GYRO_FFT_LEN"]), snr_db=float(p["IMU_GYRO_FFT_SNR"]))


def _fft_stage(p, fs):
    enabled = bool(int(p["IMU_GYRO_DNF_EN"]) & 2) and bool(int(p["IMU_GYRO_FFT_EN"]))
    bw = float(np.clip(fs / float(p["IMU_GYRO_FFT_LEN"]), 8.0, 30.0))
    args = _fft_args(p, fs)
    every = max(1, int(round(fs / float(p["IMU_GYRO_RATEMAX"]))))

    def frozen(point):
        drive = point.get("drive")
        if not enabled or drive is None:
            return []
        pk = drive.peaks(**args)
        med = np.array([np.nanmedian(c) if np.any(np.isfinite(c)) else np.nan for c in pk.T])
        b, a, on = _notch(fs, np.where(med > 10, med, np.nan), bw)
        return [(b[i], a[i]) for i in range(len(b)) if on[i]]

    def run(x, drive):
        if not enabled:
            return x
        starts = update_starts(drive.n, every)
        pk = drive.peaks(**args)[starts]
        B, A, reset = _moving(fs, np.where(pk > 10, pk, np.nan), bw)
        return run_bank(x, starts, B, A, init="steady", reset=reset)

    return Stage("IMU_GYRO_FFT (dynamic notch)", "fft_notch", dict(bandwidth_hz=bw, **args, enabled=enabled),
                 frozen, run)


def build(params: dict, fs: float, *, has_rpm: bool = False) -> list[Stage]:
    """The stages of PX4's chain at the filter rate ``fs`` [Hz] for ``params`` (complete: defaults filled in).

    Parameters
    ----------
    params : dict
        Parameter name → value (all of :data:`DEFAULTS`).
    fs : float
        Filter rate [Hz].
    has_rpm : bool
        Whether ESC RPM telemetry exists (without it the ESC-RPM notches never start).

    Returns
    -------
    list of Stage
    """
    stages = [_dnf_stage(params, fs, has_rpm), _fft_stage(params, fs)]
    for i in (0, 1):
        f0, bw = float(params[f"IMU_GYRO_NF{i}_FRQ"]), float(params[f"IMU_GYRO_NF{i}_BW"])
        secs = []
        if f0 > 0 and bw > 0 and f0 < fs / 2:
            b, a, _ = _notch(fs, np.array([f0]), bw)
            secs = [(b[0], a[0])]
        stages.append(static_stage(f"IMU_GYRO_NF{i}", "notch", dict(frequency_hz=f0, bandwidth_hz=bw), secs, "steady"))
    fc = float(params["IMU_GYRO_CUTOFF"])
    secs = []
    if 0 < fc < fs / 2:
        b, a = biquad.butter2(fs, max(fc, 0.001 * fs))
        secs = [(b, a)]
    stages.append(static_stage("IMU_GYRO_CUTOFF", "lowpass", dict(cutoff_hz=fc, type="butter2"), secs, "steady"))
    return stages
