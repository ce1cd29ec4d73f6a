"""Noise models exported for VIO and calibration tools (Kalibr, VINS, ORB-SLAM3), continuous time."""

from __future__ import annotations

import math

from .logs import NoiseAnalysis, _analysis
from .terms import NoiseTerms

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
    return max(axes, key=lambda a: exported(an.terms[a], term)[0])


def exported(nt: NoiseTerms, term: str) -> tuple:
    """(value, how) that an export writes for ``term``: the fitted value when resolved; for the white noise N
    the PSD plateau's density when the fit leaves N a bound and the density is known; else the bound."""
    t = getattr(nt, term)
    if t.resolved:
        return t.value, "fitted"
    if term == "random_walk" and math.isfinite(nt.psd_density):
        lo, hi = nt.psd_band
        return nt.psd_density, (f"white-noise density of the PSD plateau {lo:.3g}-{hi:.3g} Hz (the Allan fit leaves "
                                f"N a bound, <= {t.bound:.3e})")
    return t.bound, "upper bound (not resolved by this log)"


def _export_value(an, kind, term, axis, inflight):
    """(value, comment) of one exported quantity."""
    a = _pick_axis(an, kind, term, axis)
    nt = an.terms[a]
    v, how = exported(nt, term)
    if not nt.adequate:
        how += f"; fit not adequate (p = {nt.p_value:.2g})"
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
    with its unit, the axis it came from and whether it is fitted or a bound (:func:`exported`: where the fit
    leaves N a bound, the white-noise density of the PSD plateau is written, labelled as such). Formats:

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


__all__ = ["noise_model", "kalibr_yaml", "exported"]
