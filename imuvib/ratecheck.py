"""Is a log's rate high enough for the vibration it must show? Plain warnings a user can act on.

:func:`check_rate` compares the log's Nyquist frequency with the vibration it should resolve — the motor lines
when the log has ``rpm_*`` columns (the rotation frequency and its second harmonic, and where each folds to when
it lies above Nyquist), else the band the firmware's own vibration filters are set to (ArduPilot harmonic notch,
PX4 dynamic notch / FFT range, Betaflight dynamic notch) — and reports irregular sampling, gaps, and the logging
parameter to change in the firmware that wrote the log.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .conventions import RPM
from .schema import find_gaps

__all__ = ["check_rate", "alias_frequency", "firmware_band", "LOGGING_ADVICE", "JITTER_LIMIT"]

#: Relative spread of the sample intervals above which the sampling is called irregular.
JITTER_LIMIT = 0.05

#: What to change in each firmware to log faster (``attrs["format"]`` -> advice).
LOGGING_ADVICE = {
    "px4-ulog": "PX4: set SDLOG_PROFILE bit 8 (+256, raw FIFO high-rate gyro) and bit 9 (+512, accel) to log "
                "sensor_gyro_fifo/sensor_accel_fifo at the sensor rate, or bit 4 (+16, high rate) for the "
                "controller topics; IMU_GYRO_RATEMAX sets the filtered-gyro rate",
    "ardupilot-dataflash": "ArduPilot: INS_LOG_BAT_MASK=1 and INS_LOG_BAT_OPT (bit 0 sensor-rate, bit 1 "
                           "post-filter, bit 2 pre- and post-filter) log the batch sampler at the sensor rate; "
                           "INS_RAW_LOG_OPT logs GYR/ACC at the full rate (LOG_BITMASK IMU_RAW)",
    "betaflight-blackbox": "Betaflight: set blackbox_sample_rate to 1/1 (or 1/2) of the PID loop and "
                           "debug_mode = GYRO_SCALED for the pre-filter gyro",
}


def alias_frequency(f, fs: float):
    """Where a line appears after sampling.

    Parameters
    ----------
    f : float or array_like
        Line frequency [Hz].
    fs : float
        Sample rate [Hz].

    Returns
    -------
    numpy.ndarray or float
        The apparent frequency in [0, fs/2] [Hz]: ``|f - m fs|`` for the nearest multiple ``m``.
    """
    f = np.asarray(f, float) % fs
    return np.where(f > fs / 2, fs - f, f)


def firmware_band(params: dict) -> tuple[float, float, str] | None:
    """The vibration band [Hz] the firmware's own filters are set to, from the logged parameters, or None.

    Returns
    -------
    (low, high, source) or None
        ``source`` names the parameters.
    """
    p = params or {}
    if p.get("INS_HNTCH_ENABLE"):
        f = float(p.get("INS_HNTCH_FREQ", 0))
        harmonics = int(p.get("INS_HNTCH_HMNCS", 1)) or 1
        top = max(k + 1 for k in range(8) if harmonics >> k & 1) if harmonics else 1
        if f > 0:
            return f, f * top, "INS_HNTCH_FREQ x INS_HNTCH_HMNCS"
    if p.get("IMU_GYRO_FFT_EN"):
        return float(p.get("IMU_GYRO_FFT_MIN", 30)), float(p.get("IMU_GYRO_FFT_MAX", 150)), "IMU_GYRO_FFT_MIN/MAX"
    for lo, hi in (("dyn_notch_min_hz", "dyn_notch_max_hz"),):
        if p.get(hi):
            return float(p.get(lo, 0)), float(p[hi]), "dyn_notch_min_hz/max_hz"
    return None


def _fold_sentence(name: str, k: int, f_hz: np.ndarray, typ: float, hi: float, fs: float) -> str:
    """The sentence on harmonic ``k`` of motor speeds ``f_hz`` [Hz] (median ``typ``, 95th percentile ``hi``) at
    rate ``fs``: which lines lie above Nyquist and where they fold to; the median line is said to fold only when it
    is itself above Nyquist."""
    nyq = fs / 2
    lines = k * np.asarray(f_hz, float)
    above = lines[lines > nyq]
    head = (f"{name} lines reach {k * hi:.0f} Hz (median {k * typ:.0f} Hz, from the rpm columns), above the Nyquist "
            f"frequency {nyq:.4g} Hz of this {fs:.4g} Hz log")
    if k * typ > nyq:
        where = f"the median line folds to {float(alias_frequency(k * typ, fs)):.1f} Hz"
    else:
        seen = alias_frequency(above, fs)
        where = (f"the median line ({k * typ:.0f} Hz) lies below it and appears in place, but in the "
                 f"{100 * above.size / lines.size:.0f} % of the samples where the line lies above it, it appears "
                 f"folded at {float(seen.min()):.1f}–{float(seen.max()):.1f} Hz")
    return (head + ": " + where + ", where a line no longer gives the motor's speed and cannot be told by its "
            "frequency from a genuine component there")


def check_rate(log: pd.DataFrame) -> list[str]:
    """Warnings about a log's sampling, against the vibration it must show.

    Parameters
    ----------
    log : pandas.DataFrame
        A log (``attrs["fs"]`` [Hz]; ``rpm_*`` [rev/min], ``attrs["params"]`` and ``attrs["format"]`` used when
        present).

    Returns
    -------
    list of str
        One sentence each: motor lines (and 2nd harmonics) above Nyquist and where they fold to; the firmware's
        vibration band above Nyquist; irregular sampling (relative spread of intervals over
        :data:`JITTER_LIMIT`); gaps; and, with any rate warning, the firmware parameter to change. Empty when
        nothing is wrong.

    Raises
    ------
    TypeError
        If ``log`` is not a DataFrame.
    """
    if not isinstance(log, pd.DataFrame):
        raise TypeError(f"check_rate takes a log DataFrame, got {type(log).__name__}")
    fs = float(log.attrs.get("fs") or 0.0)
    t = np.asarray(log.index, float)
    if not fs and len(t) > 1:
        fs = float(1.0 / np.median(np.diff(t)))
    nyq = fs / 2
    out = []
    rate_problem = False
    rpm_cols = [c for c in ["rpm"] + RPM if c in log.columns]
    if rpm_cols:
        rpm = log[rpm_cols].to_numpy(float)
        rpm = rpm[np.isfinite(rpm) & (rpm > 0)]
        if rpm.size:
            lo, typ, hi = (np.percentile(rpm, q) / 60.0 for q in (5, 50, 95))
            for k, name in ((1, "motor rotation"), (2, "its 2nd harmonic")):
                if k * hi > nyq:
                    rate_problem = True
                    out.append(_fold_sentence(name, k, rpm / 60.0, typ, hi, fs))
    band = firmware_band(log.attrs.get("params") or {})
    if band and band[1] > nyq:
        rate_problem = True
        lo, hi, src = band
        out.append(f"the firmware expects vibration at {lo:.0f}-{hi:.0f} Hz ({src}), but this {fs:.4g} Hz log "
                   f"shows only up to {nyq:.4g} Hz: a line at {lo:.0f} Hz appears at {float(alias_frequency(lo, fs)):.1f} Hz, "
                   f"one at {hi:.0f} Hz at {float(alias_frequency(hi, fs)):.1f} Hz")
    jit = (log.attrs.get("jitter") or {}).get("relative_std")
    if jit is None and len(t) > 2:
        dt = np.diff(t)
        dt = dt[dt <= 1.5 / fs]
        jit = float(np.std(dt) / np.median(dt)) if dt.size else 0.0
    if jit and jit > JITTER_LIMIT:
        out.append(f"irregular sampling: the sample intervals spread by {100 * jit:.1f} % (std/median); a spectrum "
                   "that assumes a fixed rate smears its lines: resample, or use the timestamps")
    gaps = log.attrs.get("gaps")
    if gaps is None:
        gaps = find_gaps(t, fs)
    if gaps:
        total = sum(b - a for a, b in gaps)
        longest = max(b - a for a, b in gaps)
        out.append(f"{len(gaps)} gap(s) in time, {total:.3g} s in all (longest {longest:.3g} s): analyses work "
                   "within the contiguous runs (imuvib.schema.contiguous_runs)")
    if rate_problem and log.attrs.get("format") in LOGGING_ADVICE:
        out.append("to log faster — " + LOGGING_ADVICE[log.attrs["format"]])
    return out
