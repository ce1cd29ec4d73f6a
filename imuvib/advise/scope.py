"""What a log can show the recommender: the rate the firmware filters at, the band the log sees, which of its lines
are real (not aliases of lines above its Nyquist frequency), and why a log cannot support advice.

The firmware's filters run at its gyro loop rate, which the log's parameters give (PX4: ``vehicle_imu_status``'s raw
gyro rate, ``attrs["gyro_raw_rate_hz"]``, with ``IMU_GYRO_RATEMAX`` the rate it publishes at; ArduPilot:
``INS_GYRO_RATE`` with ``INS_FAST_SAMPLE``, else 1 kHz; Betaflight: ``looptime``/``pid_process_denom``). A log
recorded at a lower rate (decimated, often without an anti-alias filter) sees content only up to its own Nyquist
frequency, and a line above it folds down: a spectrum line of such a log is taken as real only when RPM telemetry
puts a motor's harmonic there, or when it is the fundamental or a harmonic of a series whose members stand at
integer multiples (an alias of a line above the Nyquist frequency does not bring its harmonics along).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..firmware import filter_rate

__all__ = ["MIN_NYQUIST_HZ", "LOGGING", "loop_rate", "decimated", "real_lines", "logging_advice"]

#: A log whose Nyquist frequency [Hz] lies below this and that shows no real line is refused as too slow: the
#: hover lines of multicopters lie at 60–250 Hz, their harmonics higher.
MIN_NYQUIST_HZ = 250.0

#: The logging parameters that give a log the recommender can use, per firmware and problem.
LOGGING = {
    "px4": {"rate": "log the raw FIFO gyro (SDLOG_PROFILE bit 8, 'Raw FIFO high-rate IMU', sensor_gyro_fifo) or at "
                    "least the high-rate profile (SDLOG_PROFILE bit 4)",
            "raw": "log the raw FIFO gyro (SDLOG_PROFILE bit 8, sensor_gyro_fifo)",
            "long": "log a hover of 10 s or more"},
    "ardupilot": {"rate": "log the batch sampler before the filters (INS_LOG_BAT_MASK = 1, INS_LOG_BAT_OPT = 0) or "
                          "the fast raw IMU (INS_RAW_LOG_OPT bit 0, LOG_BITMASK IMU_RAW)",
                  "raw": "log the gyro before the filters (INS_LOG_BAT_OPT = 0, or INS_RAW_LOG_OPT bit 3 for pre "
                         "and post together)",
                  "long": "log a hover of 10 s or more (INS_LOG_BAT_CNT, INS_LOG_BAT_LGCT for more batches)"},
    "betaflight": {"rate": "log at the full PID rate (blackbox_sample_rate = 1/1, or set_blackbox_p_ratio 1)",
                   "raw": "log the unfiltered gyro (4.5+: the gyroUnfilt field; up to 4.4: debug_mode = GYRO_SCALED)",
                   "long": "log a hover of 10 s or more"},
}


def loop_rate(log: pd.DataFrame, firmware: str) -> tuple[float | None, str]:
    """The rate [Hz] the firmware's gyro filters ran at, and where it comes from (None, reason when unknown).

    Parameters
    ----------
    log : DataFrame
        A flight log (``attrs["params"]``, and ``attrs["gyro_raw_rate_hz"]`` for PX4).
    firmware : {"px4", "ardupilot", "betaflight"}

    Returns
    -------
    rate : float or None
        [Hz].
    how : str
        The parameters it was read from.
    """
    params = dict(log.attrs.get("params") or {})
    if firmware == "px4":
        r = log.attrs.get("gyro_raw_rate_hz")
        if r:
            pub = params.get("IMU_GYRO_RATEMAX")
            extra = f", published at most at IMU_GYRO_RATEMAX = {pub:g} Hz" if pub is not None else ""
            return float(r), f"PX4 filters at the raw gyro rate (vehicle_imu_status, {float(r):.0f} Hz){extra}"
        return None, "the log does not give PX4's raw gyro rate (no vehicle_imu_status)"
    r = filter_rate(params, firmware)
    if r is None:
        return None, {"ardupilot": "the log has neither INS_GYRO_RATE nor INS_FAST_SAMPLE",
                      "betaflight": "the header has no looptime"}[firmware]
    if firmware == "ardupilot":
        how = (f"ArduPilot filters at the backend rate: INS_FAST_SAMPLE = {params.get('INS_FAST_SAMPLE', 0):g}, "
               f"INS_GYRO_RATE = {params.get('INS_GYRO_RATE', 0):g} → {r:g} Hz")
    else:
        how = (f"Betaflight filters at the PID rate: looptime = {float(params['looptime']):g} µs, "
               f"pid_process_denom = {float(params.get('pid_process_denom', 1)):g} → {r:g} Hz")
    return float(r), how


def decimated(fs: float, loop: float | None) -> bool:
    """Whether a log at ``fs`` [Hz] holds every ``loop``-rate sample's fate only in part (logged slower than the
    filters run, by more than 2 %)."""
    return loop is not None and fs < 0.98 * loop


def real_lines(lines: pd.DataFrame, fs: float, loop: float | None) -> np.ndarray:
    """Which lines of :func:`imuvib.advise.lines.find_lines` are real at their frequency, not possibly aliases.

    Every line of a log logged at the filter rate is real. In a decimated log (:func:`decimated`): a line placed by
    RPM telemetry is; a line of a spectrum-tracked rotation is when at least two harmonics of it (the fundamental
    among them) were found; a lone steady peak is not.

    Returns
    -------
    ndarray of bool, one per row of ``lines``
    """
    if not len(lines):
        return np.zeros(0, bool)
    if not decimated(fs, loop):
        return np.ones(len(lines), bool)
    ok = (lines["source"] == "rpm").to_numpy().copy()
    tracked = lines[(lines["source"] != "rpm") & (lines["harmonic"] > 0)]
    series = len(tracked) >= 2 and 1 in set(tracked["harmonic"])
    if series:
        ok |= ((lines["source"] != "rpm") & (lines["harmonic"] > 0)).to_numpy()
    return ok


def logging_advice(firmware: str, problem: str) -> str:
    """The logging parameters to change for ``problem`` (``"rate"``, ``"raw"``, ``"long"``) on ``firmware``."""
    return LOGGING[firmware][problem]
