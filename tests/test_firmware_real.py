"""The Betaflight chain replayed against a real blackbox log that holds both the raw and the filtered gyro.

``shared/data/flightlogs/blackbox/fcbb_LOG00037.BFL`` (Betaflight 4.2.0, 8 kHz gyro and PID loop, logged at 1 kHz)
carries the unfiltered gyro in ``debug[0..2]`` (``debug_mode`` 6, GYRO_SCALED) and the filtered one in ``gyroADC``,
from the same loop iteration. The log is decimated 1:8, so a sample-by-sample replay at the firmware's 8 kHz is not
possible (the notes, §5): the check is in spectrum. The transfer function measured between the two logged signals
(cross-spectrum over auto-spectrum, where their coherence exceeds 0.9) is compared with the chain that the log's own
header configures, at the 8 kHz the header states, frozen at the median throttle.

Measured (with the readers of the ``readers`` branch): the magnitudes agree to within 0.04–0.27 dB (median over the
coherent bins of 5–100 Hz, per axis; 90 % of the bins within 0.5–0.9 dB). The phase does not: the logged pair shows
a phase delay of 2.3–2.8 ms at 4–16 Hz, nearly constant up to 60 Hz (cross-correlation lag 2–4 samples at 1 kHz),
where the chain has 0.9 ms. A remainder that stays constant over frequency behaves like a time offset between the
``debug`` and ``gyroADC`` fields, not like a filter (the dynamic notch, left out here, adds about 0.4 ms per notch
at low frequency); it is reported, not asserted.

Skips when the data or the flight-log readers are absent.
"""

import os
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from imuvib.firmware import filter_rate, firmware_chain

SHARED = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared"))
BFL = SHARED / "data" / "flightlogs" / "blackbox" / "fcbb_LOG00037.BFL"


def _pair():
    if not BFL.exists():
        pytest.skip(f"{BFL} absent")
    from imuvib import io

    if not hasattr(io, "list_streams"):
        pytest.skip("the flight-log readers (io.list_streams) are not in this tree")
    try:
        streams = io.list_streams(BFL)
    except Exception as e:  # no blackbox reader yet
        pytest.skip(f"no blackbox reader: {e}")
    raw = streams[streams["kind"] == "raw"]["stream"].tolist()
    filt = streams[streams["kind"] == "filtered"]["stream"].tolist()
    if not raw or not filt:
        pytest.skip("the reader gives no raw/filtered pair for this log")
    return io.load_log(BFL, stream=raw[0]), io.load_log(BFL, stream=filt[0])


def test_betaflight_chain_magnitude_matches_the_logged_raw_to_filtered_transfer():
    raw, filt = _pair()
    fs = raw.attrs["fs"]
    params = dict(raw.attrs.get("params") or {})
    fw_rate = filter_rate(params, "betaflight")
    assert fw_rate == pytest.approx(8000.0)
    chain = firmware_chain({**params, "dyn_notch_count": 0}, "betaflight", fw_rate)
    thr = float(np.median(raw["throttle"])) if "throttle" in raw.columns else 0.0
    checked = 0
    for ax in ("gyro_x", "gyro_y", "gyro_z"):
        x, y = raw[ax].to_numpy(), filt[ax].to_numpy()
        f, pxy = signal.csd(x, y, fs=fs, nperseg=1024)
        _, pxx = signal.welch(x, fs=fs, nperseg=1024)
        _, coh = signal.coherence(x, y, fs=fs, nperseg=1024)
        band = (f >= 5) & (f <= 100) & (coh > 0.9)
        if band.sum() < 8:
            continue
        diff = 20 * np.log10(np.abs(pxy[band] / pxx[band])) - 20 * np.log10(
            np.abs(chain.response(f[band], throttle=thr)))
        assert abs(np.median(diff)) < 0.5, (ax, np.median(diff))
        assert np.percentile(np.abs(diff), 90) < 1.5, (ax, np.percentile(np.abs(diff), 90))
        checked += 1
    assert checked >= 2
