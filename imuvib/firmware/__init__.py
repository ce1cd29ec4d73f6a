"""Flight-controller gyro filter chains — PX4, ArduPilot, Betaflight — implemented as the firmware does.

:func:`firmware_chain` builds the :class:`~imuvib.firmware.chain.Chain` that a parameter set configures on a
firmware at a filter rate; the chain replays a log (``apply``) and has a frequency response and group delay frozen at
an operating point. One module per firmware (:mod:`.px4`, :mod:`.ardupilot`, :mod:`.betaflight`) on a shared biquad
core (:mod:`.biquad`); the formulas, update rules and defaults are those of
``shared/research/firmware-filters-notes.md``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import ardupilot, betaflight, biquad, px4
from .chain import Chain, Drive, Stage, drive_from_log, log_rate, operating_point, rpm_columns

__all__ = ["FIRMWARES", "MODULES", "firmware_chain", "firmware_of", "complete_params", "filter_rate", "Chain",
           "Stage", "Drive", "rpm_columns", "log_rate"]

FIRMWARES = ("px4", "ardupilot", "betaflight")
MODULES = {"px4": px4, "ardupilot": ardupilot, "betaflight": betaflight}
_FORMATS = {"px4": "px4", "ulog": "px4", "ardupilot": "ardupilot", "dataflash": "ardupilot", "betaflight": "betaflight",
            "blackbox": "betaflight"}


def _check_firmware(firmware) -> str:
    if not isinstance(firmware, str):
        raise TypeError(f"firmware must be a string, got {type(firmware).__name__}")
    fw = firmware.lower()
    if fw not in FIRMWARES:
        raise ValueError(f"unknown firmware {firmware!r}; known: {', '.join(FIRMWARES)}")
    return fw


def firmware_of(log: pd.DataFrame) -> str | None:
    """The firmware a log comes from, by its ``attrs["format"]`` (``"px4-ulog"`` → ``"px4"``, …), else None."""
    fmt = str(log.attrs.get("format", "")).lower()
    for key, fw in _FORMATS.items():
        if key in fmt:
            return fw
    return None


def complete_params(params: dict | None, firmware: str) -> dict:
    """``params`` over the firmware's defaults (Betaflight names normalised), as plain numbers.

    Raises
    ------
    TypeError
        If ``params`` is not a dict (or None).
    """
    fw = _check_firmware(firmware)
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise TypeError(f"params must be a dict of name -> value, got {type(params).__name__}")
    mod = MODULES[fw]
    given = betaflight.normalise(params) if fw == "betaflight" else dict(params)
    out = dict(mod.DEFAULTS)
    out.update({k: v for k, v in given.items()})
    return out


def filter_rate(params: dict | None, firmware: str) -> float | None:
    """The rate [Hz] the firmware's gyro filters run at, as the parameters say (None when they do not)."""
    fw = _check_firmware(firmware)
    p = betaflight.normalise(params or {}) if fw == "betaflight" else (params or {})
    return MODULES[fw].rate(p)


def firmware_chain(params: dict | None, firmware: str, fs: float, *, log: pd.DataFrame | None = None) -> Chain:
    """The gyro filter chain that ``params`` configures on ``firmware`` at the filter rate ``fs``.

    Parameters
    ----------
    params : dict or None
        Parameter name → value, as in ``log.attrs["params"]``; missing ones take the firmware's defaults (an empty
        dict gives the default chain).
    firmware : {"px4", "ardupilot", "betaflight"}
    fs : float
        Rate the chain runs at [Hz] (to replay a log: the log's rate).
    log : DataFrame, optional
        A log whose ``rpm_*``/``throttle`` columns say whether RPM telemetry exists and whose medians (and spectrum
        peaks) set the default operating point of ``response``/``group_delay``.

    Returns
    -------
    Chain

    Raises
    ------
    TypeError
        For a non-dict ``params`` or a non-DataFrame ``log``.
    ValueError
        For an unknown firmware or a non-positive ``fs``.
    """
    fw = _check_firmware(firmware)
    fs = float(fs)
    if not np.isfinite(fs) or fs <= 0:
        raise ValueError(f"fs must be a positive rate in Hz, got {fs}")
    if log is not None and not isinstance(log, pd.DataFrame):
        raise TypeError(f"log must be a pandas DataFrame, got {type(log).__name__}")
    p = complete_params(params, fw)
    n_rpm = len(rpm_columns(log)) if log is not None else 0
    if fw == "px4":
        stages = px4.build(p, fs, has_rpm=n_rpm > 0)
    elif fw == "ardupilot":
        stages = ardupilot.build(p, fs, n_motors=n_rpm)
    else:
        stages = betaflight.build(p, fs, has_rpm=n_rpm > 0)
    point = operating_point(drive_from_log(log, fs) if log is not None else None)
    return Chain(firmware=fw, fs=fs, stages=stages, params=p, point=point)
