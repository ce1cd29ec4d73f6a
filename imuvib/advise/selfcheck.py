"""Does the chain the log's parameters describe match the chain that ran? A check on logs with both gyro streams.

Where a log holds the raw and the filtered gyro at the same rate (Betaflight ``debug`` with ``debug_mode``
GYRO_SCALED or ``gyroUnfilt`` beside ``gyroADC``; PX4 ``sensor_gyro_fifo`` beside ``vehicle_angular_velocity``;
ArduPilot pre- and post-filter gyro), the transfer function measured between them (cross-spectrum over the raw
auto-spectrum, per axis) is compared with the replayed chain's response, frozen at the log's median operating point,
over the bins where the two streams are coherent (magnitude-squared coherence ≥ :data:`MIN_COHERENCE`). The
residual is the median absolute difference (measured − modelled) in dB over those bins: above :data:`MAX_RESIDUAL_DB` the logged
parameters do not describe the chain that ran. A log decimated without an anti-alias filter (a blackbox log of an
8 kHz loop at 250 Hz–1 kHz) loses the coherence above a few tens of hertz: with fewer than :data:`MIN_BINS`
coherent bins above :data:`MIN_BAND_HZ` it cannot show the chain's response, and the check says so instead.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import signal

from ..conventions import GYRO

__all__ = ["MIN_COHERENCE", "MAX_RESIDUAL_DB", "MIN_BAND_HZ", "MIN_BINS", "selfcheck", "partner_stream"]

#: Magnitude-squared coherence a bin needs to count.
MIN_COHERENCE = 0.9
#: Median residual [dB] above which the logged parameters are said not to describe the chain that ran.
MAX_RESIDUAL_DB = 3.0
#: The check needs coherent bins above this frequency [Hz] (below it every low-pass passes nearly everything).
MIN_BAND_HZ = 20.0
#: ... and at least this many of them.
MIN_BINS = 5


def partner_stream(log: pd.DataFrame) -> pd.DataFrame | None:
    """The log's other gyro stream (filtered for a raw log, raw for a filtered one) at the same rate (within 2 %),
    read from ``attrs["source"]``, its masked values filled as the chapters fill them
    (:func:`imuvib.formats.sanity.fill_masked`); None when the file has none (or cannot be read again)."""
    from ..formats.sanity import fill_masked
    from ..io import list_streams, load_log  # data layer, imported late: only this check reads the file again

    src, stream, kind = log.attrs.get("source"), log.attrs.get("stream"), str(log.attrs.get("kind", ""))
    if not src or not stream or kind not in ("raw", "filtered"):
        return None
    try:
        table = list_streams(src)
    except Exception:  # noqa: BLE001 - a file that cannot be listed again has no partner to offer
        return None
    fs = float(log.attrs.get("fs") or 0)
    want = "filtered" if kind == "raw" else "raw"
    prefix = str(stream).split("/")[0] + "/" if "/" in str(stream) else ""
    rows = table[(table["kind"] == want) & (np.abs(table["rate_hz"] / fs - 1) < 0.02)]
    if prefix:
        rows = rows[rows["stream"].str.startswith(prefix)]
    if not len(rows):
        return None
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return fill_masked(load_log(src, stream=rows["stream"].iloc[0]), where=str(src))
    except Exception:  # noqa: BLE001
        return None


def selfcheck(raw: pd.DataFrame, filtered: pd.DataFrame, chain) -> dict:
    """Compare the transfer function measured from ``raw`` to ``filtered`` with ``chain``'s response.

    Parameters
    ----------
    raw, filtered : DataFrame
        The two gyro streams of one log [rad/s], at the same rate; aligned by their time index (nearest sample).
    chain : imuvib.firmware.chain.Chain
        The chain the log's parameters configure (at the firmware's loop rate).

    Returns
    -------
    dict
        ``residual_db`` (median absolute difference measured − modelled, dB, over the coherent bins, NaN when there are too few),
        ``band_hz`` (lowest and highest coherent bin), ``bins``, ``coherent_above_hz`` (count above
        :data:`MIN_BAND_HZ`), ``verdict`` (``"agrees"``, ``"differs"``, ``"cannot show"``) and ``sentence``.
    """
    fs = float(raw.attrs.get("fs") or 1.0 / np.median(np.diff(np.asarray(raw.index, float))))
    t = np.asarray(raw.index, float)
    tf = np.asarray(filtered.index, float)
    j = np.clip(np.searchsorted(tf, t), 0, len(tf) - 1)
    x = raw[list(GYRO)].to_numpy(float)
    y = filtered[list(GYRO)].to_numpy(float)[j]
    nper = int(min(len(x), 2 ** int(np.ceil(np.log2(fs / 2)))))  # about 2 Hz bins
    f, coh = signal.coherence(x, y, fs=fs, nperseg=nper, axis=0)
    _, pxy = signal.csd(x, y, fs=fs, nperseg=nper, axis=0)
    _, pxx = signal.welch(x, fs=fs, nperseg=nper, axis=0)
    measured = 20 * np.log10(np.maximum(np.abs(pxy) / np.maximum(pxx, 1e-300), 1e-12))
    model = 20 * np.log10(np.maximum(np.abs(chain.response(f)), 1e-12))[:, None]
    ok = (coh >= MIN_COHERENCE) & (f[:, None] > 0)
    above = int((ok & (f[:, None] >= MIN_BAND_HZ)).sum())
    out = {"bins": int(ok.sum()), "coherent_above_hz": above}
    if above < MIN_BINS:
        hi = float(f[ok.any(axis=1)].max()) if ok.any() else 0.0
        out.update(residual_db=float("nan"), band_hz=(0.0, hi), verdict="cannot show",
                   sentence=(f"the raw and filtered gyro of this log are coherent (≥ {MIN_COHERENCE:g}) only up to "
                             f"{hi:.0f} Hz ({above} bins above {MIN_BAND_HZ:g} Hz): decimated without an anti-alias "
                             f"filter, the log cannot show the chain's response, so the logged parameters are neither "
                             f"confirmed nor contradicted"))
        return out
    res = float(np.median(np.abs(measured - model)[ok]))
    band = (float(f[ok.any(axis=1)].min()), float(f[ok.any(axis=1)].max()))
    verdict = "differs" if res > MAX_RESIDUAL_DB else "agrees"
    sentence = (f"the chain replayed from the log's parameters matches the logged raw → filtered response to "
                f"{res:.2f} dB (median over {ok.sum()} coherent bins, {band[0]:.0f}–{band[1]:.0f} Hz)")
    if verdict == "differs":
        sentence += (f": more than {MAX_RESIDUAL_DB:g} dB, so the logged parameters do not describe the chain that "
                     f"ran (a setting changed in flight, or a filter the model lacks) — treat the advice with care")
    out.update(residual_db=res, band_hz=band, verdict=verdict, sentence=sentence)
    return out
