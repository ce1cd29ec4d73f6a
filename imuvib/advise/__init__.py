"""Recommend a flight controller's gyro filter parameters from the user's own log — PX4, ArduPilot, Betaflight.

:func:`recommend` finds the log's motor lines (:mod:`.lines`), picks the filter that serves each (:mod:`.rules`),
chooses the low-pass cutoff as high as the residual vibration allows for the ``goal``, and compares the result with
the chain the log's own parameters configure (:func:`imuvib.firmware.firmware_chain`): attenuation of each line
and group delay. :func:`write_params` writes the firmware's parameter file; ``python -m imuvib advise`` is the CLI.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .. import spectra
from ..firmware import (FIRMWARES, MODULES, Chain, complete_params, filter_rate, firmware_chain, firmware_of,
                        log_rate)
from ..firmware import biquad
from ..conventions import GYRO
from . import rules
from .lines import find_lines, frame_spectra, track_amplitude
from .paramfile import write_params
from .cli import main

__all__ = ["Recommendation", "recommend", "too_short", "MIN_SAMPLES", "MIN_SECONDS", "write_params", "firmware_chain", "guard_violations", "main",
           "DELAY_FREQS", "RESIDUAL_TARGET", "DELAY_CAP_MS"]

#: Frequencies [Hz] at which the delay is reported.
DELAY_FREQS = (10.0, 20.0)
#: Residual vibration (amplitude ratio in the vibration band, after / before) each goal accepts.
RESIDUAL_TARGET = {"low_delay": 0.3, "balanced": 0.1, "max_attenuation": 0.03}
#: Group delay at 10 Hz [ms] each goal allows the low-pass to bring the chain to (when the notches leave room).
DELAY_CAP_MS = {"low_delay": 2.0, "balanced": 5.0, "max_attenuation": 10.0}
#: At most this much of a log [s] is replayed to choose the low-pass.
MAX_REPLAY_S = 60.0


@dataclass
class Recommendation:
    """What to set, and what it changes.

    Attributes
    ----------
    firmware, goal : str
    fs : float
        Rate [Hz] the chains run at (the log's).
    params : dict
        Parameter name → value to set (only what differs from the log's parameters, defaults filled in).
    chain, current : Chain
        The recommended chain and the one the log's own parameters configure.
    lines : DataFrame
        One row per line: ``frequency_hz`` (median where tracked), ``harmonic``, ``source`` (``"rpm"``,
        ``"throttle"``, ``"spectrum"``), ``amplitude`` [rad/s], and ``motor``, ``f_low_hz``, ``f_high_hz``,
        ``snr_db``, ``steady``, ``filter`` (the stage that serves it).
    attenuation : DataFrame
        Indexed like ``lines``: ``current_db``, ``recommended_db`` (dB removed at the line, the chains frozen where
        the line is at its median: a motor's notches on it) and ``current_replay_db``, ``recommended_replay_db``
        (measured on the replayed log along the line's track).
    delay_ms : DataFrame
        Group delay [ms] at :data:`DELAY_FREQS` (index ``frequency_hz``), columns ``current``, ``recommended``.
    warnings : list of str
    residual : DataFrame
        The low-pass sweep: ``cutoff_hz``, ``residual`` (amplitude ratio in the vibration band), ``delay_10hz_ms``.
    band_hz : tuple of float
        The vibration band of the sweep [Hz]: from 0.7× the lowest line (or fs/8, at least 30 Hz, without lines) to
        fs/2.
    """

    firmware: str
    goal: str
    fs: float
    params: dict
    chain: Chain
    current: Chain
    lines: pd.DataFrame
    attenuation: pd.DataFrame
    delay_ms: pd.DataFrame
    warnings: list = field(default_factory=list)
    residual: pd.DataFrame | None = None
    band_hz: tuple = (0.0, 0.0)


def _db(h):
    return -20 * np.log10(np.maximum(np.abs(h), 1e-6))  # at most 120 dB: an infinite notch exactly on the line


def guard_violations(params: dict, firmware: str, fs: float) -> list[str]:
    """The guard rails a parameter set breaks at filter rate ``fs`` [Hz]: values outside the firmware's ranges,
    notch centres at or above its limit, an ArduPilot notch whose ``REF`` is 0 in a tracking mode or whose ``FREQ``
    is at most half its ``BW``.

    Parameters
    ----------
    params : dict
        Parameter name → value (the others take the firmware's defaults).
    firmware : {"px4", "ardupilot", "betaflight"}
    fs : float
        Rate the filters run at [Hz].

    Returns
    -------
    list of str
        One message per violation ([] when none).
    """
    mod = MODULES[firmware]
    out = []
    for k, v in params.items():
        r = mod.RANGES.get(k)
        if r is not None and not (r[0] <= float(v) <= r[1]):
            out.append(f"{k} = {v} is outside its range {r[0]:g}–{r[1]:g}")
    p = complete_params(params, firmware)
    if firmware == "px4":
        for k in ("IMU_GYRO_NF0_FRQ", "IMU_GYRO_NF1_FRQ"):
            if float(p[k]) >= fs / 2:
                out.append(f"{k} = {p[k]} Hz is at or above fs/2 = {fs / 2:g} Hz (PX4 turns the notch off)")
    elif firmware == "ardupilot":
        for b in MODULES["ardupilot"].BANKS:
            if not int(p[b + "ENABLE"]):
                continue
            if float(p[b + "FREQ"]) >= 0.48 * fs:
                out.append(f"{b}FREQ = {p[b + 'FREQ']} Hz is at or above 0.48·fs = {0.48 * fs:g} Hz")
            if int(p[b + "MODE"]) != 0 and float(p[b + "REF"]) <= 0:
                out.append(f"{b}MODE = {p[b + 'MODE']} tracks, but {b}REF = 0 holds the notch at FREQ")
            if float(p[b + "FREQ"]) <= float(p[b + "BW"]) / 2:
                out.append(f"{b}FREQ = {p[b + 'FREQ']} Hz is at most BW/2: the notch is off")
    else:
        for i in (1, 2):
            hz, cut = float(p[f"gyro_notch{i}_hz"]), float(p[f"gyro_notch{i}_cutoff"])
            if hz > 0 and (hz >= 0.48 * fs or not 0 < cut < hz):
                out.append(f"gyro_notch{i}_hz/cutoff = {hz:g}/{cut:g} Hz: off (needs 0 < cutoff < hz < 0.48·fs)")
    return out


def _lowpass_params(firmware, c):
    if firmware == "betaflight":
        return {"gyro_lpf1_dyn_min_hz": int(round(c)), "gyro_lpf1_dyn_max_hz": int(min(1000, round(2 * c)))}
    return {rules.lowpass_param(firmware): float(round(c))}


def _lowpass_off(firmware):
    if firmware == "betaflight":
        return {"gyro_lpf1_dyn_min_hz": 0, "gyro_lpf1_static_hz": 0}
    return {rules.lowpass_param(firmware): 0.0}


def _lowpass_sections(chain):
    return [s for st in chain.stages if st.kind in ("lowpass", "dynamic_lowpass") for s in st.frozen(chain.point)]


def _band(lines, fs):
    lo = 0.7 * float((lines["f_low_hz"]).min()) if len(lines) else max(30.0, fs / 8)
    return max(lo, 5.0), fs / 2


def _band_power(f, P, band):
    m = (f >= band[0]) & (f <= band[1])
    return float(np.trapezoid(P[m], f[m])) if m.sum() > 1 else 0.0


def _choose_cutoff(log, fw, fs, base, goal, band):
    """Sweep the low-pass over its range on the notched log; the highest cutoff whose residual meets the goal."""
    crop = log.iloc[: int(MAX_REPLAY_S * fs)]
    notched = firmware_chain({**base, **_lowpass_off(fw)}, fw, fs, log=crop).apply(crop)
    nper = int(min(len(crop), 2 ** int(np.ceil(np.log2(fs)))))
    f, P_raw = spectra.psd(crop[list(GYRO)].to_numpy(float), fs, nperseg=nper)
    _, P_n = spectra.psd(notched.to_numpy(float), fs, nperseg=nper)
    P_raw, P_n = P_raw.sum(axis=1), P_n.sum(axis=1)
    ref = max(_band_power(f, P_raw, band), 1e-300)
    lo, hi = rules.lowpass_bounds(fw, fs)
    rows = []
    for c in np.arange(lo, hi + 1e-9, 5.0 if hi - lo <= 400 else 10.0):
        ch = firmware_chain({**base, **_lowpass_params(fw, c)}, fw, fs, log=crop)
        h2 = np.abs(biquad.frequency_response(_lowpass_sections(ch), f, fs)) ** 2
        rows.append(dict(cutoff_hz=float(c), residual=float(np.sqrt(_band_power(f, P_n * h2, band) / ref)),
                         delay_10hz_ms=float(ch.group_delay([10.0])[0] * 1e3)))
    sweep = pd.DataFrame(rows)
    capped = sweep[sweep["delay_10hz_ms"] <= DELAY_CAP_MS[goal]]
    pool = capped if len(capped) else sweep  # the notches alone may already exceed the cap
    ok = pool[pool["residual"] <= RESIDUAL_TARGET[goal]]
    chosen = float(ok["cutoff_hz"].max()) if len(ok) else float(pool["cutoff_hz"].min())
    return chosen, sweep, not len(ok)


def _line_rpm(chain, line):
    """Motor speeds [rev/min] that put a line tracked from a motor's RPM at its ``frequency_hz``: that motor at
    ``frequency_hz/harmonic``, the others at their medians (None for other lines: the chain's median point)."""
    mh = chain.point.get("motor_hz") if chain.point else None
    if line.source != "rpm" or mh is None:
        return None
    rpm = np.array(mh, float) * 60.0
    rpm[int(line.motor) - 1] = line.frequency_hz / line.harmonic * 60.0
    return rpm


def _line_db(chain, line) -> float:
    """dB a chain removes on a line, frozen where the line is at its ``frequency_hz`` (:func:`_line_rpm`)."""
    return float(_db(chain.response([line.frequency_hz], rpm=_line_rpm(chain, line)))[0])


def _serving(chain, lines):
    """Name of the stage that serves each line: the stage with the most attenuation at the line's frequency."""
    out = []
    for r in lines.itertuples():
        best, name = 0.0, "—"
        point = chain.point_at(_line_rpm(chain, r), None)
        for st in chain.stages:
            secs = st.frozen(point)
            if not secs:
                continue
            d = float(_db(biquad.frequency_response(secs, [r.frequency_hz], chain.fs))[0])
            if d > best + 1e-9:
                best, name = d, st.name
        out.append(name)
    return out


def _replay_db(log, fs, chain, lines, info):
    """dB removed on each line along its track, measured on the replayed log (median over frames)."""
    y = chain.apply(log).to_numpy(float)
    f, _, a_in = frame_spectra(log[list(GYRO)].to_numpy(float), fs)
    _, _, a_out = frame_spectra(y, fs)
    out = []
    for tr in info["tracks"]:
        ai, _ = track_amplitude(f, a_in, tr)
        ao, _ = track_amplitude(f, a_out, tr)
        with np.errstate(divide="ignore", invalid="ignore"):
            out.append(float(np.nanmedian(20 * np.log10(ai / ao))))
    return out


def _warnings(log, fs, fw, lines, info, params_log):
    w = []
    if str(log.attrs.get("kind", "")).lower() == "filtered":
        w.append("the log's gyro is the firmware's filtered output: lines the current filters remove are hidden; "
                 "log the raw gyro (" + {"px4": "SDLOG_PROFILE bit 8, sensor_gyro_fifo",
                                         "ardupilot": "INS_LOG_BAT_MASK=1 with INS_LOG_BAT_OPT=0, or INS_RAW_LOG_OPT",
                                         "betaflight": "blackbox field gyroUnfilt (debug_mode GYRO_SCALED before 4.5)"}[fw]
                 + ")")
    fr = filter_rate(params_log, fw)
    if fr and abs(fr - fs) > 0.02 * fr:
        w.append(f"the firmware filters at {fr:g} Hz, the log is at {fs:g} Hz: the chains are replayed at the log's "
                 f"rate (notch widths of un-prewarped notches differ slightly at {fr:g} Hz)")
    cols = [c for c in log.columns if isinstance(c, str) and (c.startswith("rpm"))]
    if cols:
        f1 = np.nanmedian(np.abs(log[cols].to_numpy(float))) / 60
        above = [k for k in range(1, 4) if k * f1 >= 0.48 * fs]
        if above:
            w.append(f"at the median speed, harmonic(s) {', '.join(map(str, above))} of the {f1:.0f} Hz rotation lie at "
                     f"or above 0.48·fs = "
                     f"{0.48 * fs:g} Hz of the log: they alias in it and cannot be notched at this rate — "
                     + {"px4": "log at a higher rate (SDLOG_PROFILE high-rate bit 4 or raw FIFO bit 8)",
                        "ardupilot": "log the batch sampler (INS_LOG_BAT_MASK, INS_LOG_BAT_OPT)",
                        "betaflight": "log at the full rate (blackbox_sample_rate = 1/1)"}[fw])
    elif not len(lines):
        w.append("no motor line stands out in the log's spectrum: nothing to notch (is the log rate high enough to "
                 "see the motors? a hover log at the full gyro rate is best)")
    if info.get("poles"):
        name = {"px4": "MOT_POLE_COUNT", "ardupilot": "SERVO_BLH_POLES", "betaflight": "motor_poles"}[fw]
        w.append(f"the RPM telemetry sits off the lines by the factor {info['pole_ratio']:.3g}: the motors have "
                 f"{info['poles']} poles, set {name} = {info['poles']}")
    if info.get("rpm_jitter", 0) > 0.005:
        w.append(f"the RPM telemetry scatters by {100 * info['rpm_jitter']:.1f} % about its running mean: the "
                 "notches are widened to keep the lines inside them")
    return w


#: A log shorter than both of these is too short to find its motor lines: samples, and seconds.
MIN_SAMPLES, MIN_SECONDS = 1024, 2.0


def too_short(log: pd.DataFrame) -> str | None:
    """Why ``log`` is too short for :func:`recommend` (fewer than :data:`MIN_SAMPLES` samples *and* less than
    :data:`MIN_SECONDS` of record), or None when it is long enough."""
    fs = log_rate(log)
    if len(log) < MIN_SECONDS * fs and len(log) < MIN_SAMPLES:
        return (f"the log is too short ({len(log)} samples, {len(log) / fs:.2f} s) to find its motor lines: "
                f"{MIN_SECONDS:g} s or {MIN_SAMPLES} samples are needed")
    return None


def recommend(log: pd.DataFrame, *, firmware: str | None = None, goal: str = "balanced") -> Recommendation:
    """The gyro filter parameters to set on ``firmware`` for the vibration of ``log``.

    Parameters
    ----------
    log : DataFrame
        A log (``gyro_*`` [rad/s]; optional ``rpm_1 … rpm_n`` [rev/min], ``throttle`` [0–1],
        ``attrs["params"]``).
    firmware : {"px4", "ardupilot", "betaflight"}, optional
        Default: from ``log.attrs["format"]``.
    goal : {"low_delay", "balanced", "max_attenuation"}
        How much residual vibration the low-pass may leave (:data:`RESIDUAL_TARGET`), how much delay it may add
        (:data:`DELAY_CAP_MS`) and how wide the notches are. The cutoff is the highest within the delay cap that
        meets the residual target, else the lowest within the cap.

    Returns
    -------
    Recommendation

    Raises
    ------
    TypeError
        If ``log`` is not a DataFrame.
    ValueError
        For an unknown firmware or goal, a log without a gyro or too short to analyse, or no firmware given for a
        log whose format does not say it.
    """
    if not isinstance(log, pd.DataFrame):
        raise TypeError(f"log must be a pandas DataFrame, got {type(log).__name__}")
    if goal not in rules.GOALS:
        raise ValueError(f"goal must be one of {', '.join(rules.GOALS)}, got {goal!r}")
    fw = firmware or firmware_of(log)
    if fw is None:
        raise ValueError(f"the log's format ({log.attrs.get('format', 'unknown')!r}) does not say which firmware "
                         f"made it: pass firmware= one of {', '.join(FIRMWARES)}")
    fw = fw.lower()
    if fw not in FIRMWARES:
        raise ValueError(f"unknown firmware {fw!r}; known: {', '.join(FIRMWARES)}")
    fs = log_rate(log)
    short = too_short(log)
    if short:
        raise ValueError(short)
    params_log = dict(log.attrs.get("params") or {})
    current = firmware_chain(params_log, fw, fs, log=log)
    poles_key = {"px4": "MOT_POLE_COUNT", "ardupilot": "SERVO_BLH_POLES", "betaflight": "motor_poles"}[fw]
    lines, info = find_lines(log, fs, poles=int(current.params.get(poles_key, 14)))
    info["firmware_rate"] = filter_rate(params_log, fw)
    notch_p, notes = {"px4": rules.notches_px4, "ardupilot": rules.notches_ardupilot,
                      "betaflight": rules.notches_betaflight}[fw](lines, info, fs, goal, current.params)
    base = {**params_log, **notch_p}
    if fw == "betaflight":
        base["simplified_gyro_filter"] = 0
    band = _band(lines, fs)
    cutoff, sweep, short = _choose_cutoff(log, fw, fs, base, goal, band)
    new = {**notch_p, **_lowpass_params(fw, cutoff)}
    if fw == "betaflight":
        new["simplified_gyro_filter"] = 0
    changed = {k: v for k, v in new.items() if k not in current.params or float(current.params[k]) != float(v)}
    chain = firmware_chain({**params_log, **new}, fw, fs, log=log)
    warnings = _warnings(log, fs, fw, lines, info, params_log) + notes
    if short:
        left = float(sweep.set_index("cutoff_hz").loc[cutoff, "residual"])
        warnings.append(f"no low-pass cutoff within the {goal} delay cap ({DELAY_CAP_MS[goal]:g} ms at 10 Hz) brings the "
                        f"vibration under {100 * RESIDUAL_TARGET[goal]:g} %: {cutoff:g} Hz leaves {100 * left:.0f} % — "
                        f"the rest is for the notches or the frame (soft mounting, balanced props) to remove")
    warnings += guard_violations(new, fw, fs)
    att = pd.DataFrame({"current_db": [_line_db(current, r) for r in lines.itertuples()],
                        "recommended_db": [_line_db(chain, r) for r in lines.itertuples()]}, index=lines.index)
    f = lines["frequency_hz"].to_numpy(float)
    if len(f):
        att["current_replay_db"] = _replay_db(log, fs, current, lines, info)
        att["recommended_replay_db"] = _replay_db(log, fs, chain, lines, info)
    lines = lines.assign(filter=_serving(chain, lines))
    d = pd.DataFrame({"current": current.group_delay(DELAY_FREQS) * 1e3,
                      "recommended": chain.group_delay(DELAY_FREQS) * 1e3},
                     index=pd.Index(DELAY_FREQS, name="frequency_hz"))
    return Recommendation(firmware=fw, goal=goal, fs=fs, params=changed, chain=chain, current=current, lines=lines,
                          attenuation=att, delay_ms=d, warnings=warnings, residual=sweep, band_hz=band)
