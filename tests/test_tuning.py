"""imuvib.tuning: the panel's plain callback, and the widget panel driven without a kernel."""

import numpy as np
import pytest
from scipy import signal

from imuvib import filters as F
from imuvib import tuning as T

FS = 320.0


@pytest.fixture(scope="module")
def data():
    t = np.arange(int(30 * FS)) / FS
    motion = 0.3 * np.sin(2 * np.pi * 1.0 * t)
    vib = 0.1 * np.cos(2 * np.pi * 90.0 * t) + 0.03 * np.cos(2 * np.pi * 180.0 * t)  # 2nd harmonic at 140 Hz
    return t, motion, vib, motion + vib


def welch_band(x, lo, hi):
    f, P = signal.welch(x, fs=FS, nperseg=1024)
    sel = (f >= lo) & (f <= hi)
    return np.sum(P[sel])


@pytest.mark.parametrize("family", T.FAMILIES)
def test_tune_every_family(data, family):
    t, motion, vib, x = data
    order = {"FIR": 150, "Moving average": 20}.get(family, 0)  # 0: automatic
    r = T.tune(x, FS, family=family, order=order, f0=90.0)
    assert r.y.shape == x.shape and r.H.shape == r.f.shape
    np.testing.assert_allclose(r.y, r.filter.apply(x))
    # residual power recomputed with scipy.signal.welch directly
    expect = 10 * np.log10(welch_band(r.y, 40, 150) / welch_band(x, 40, 150))
    assert r.residual_db == pytest.approx(expect, abs=1e-9)
    assert r.delay_ms["2 Hz"] == pytest.approx(r.filter.group_delay(2.0)[0] * 1e3)


def test_tune_numbers_make_sense(data):
    t, motion, vib, x = data
    lp = T.tune(x, FS)  # default: elliptic 16/24 Hz
    assert lp.residual_db < -60 and abs(lp.low_band_db) < 1.0
    notch = T.tune(x, FS, family="Notch bank", f0=90.0, harmonics=(1, 2))
    assert notch.residual_db < -40 and abs(notch.low_band_db) < 0.01
    assert notch.delay_ms["2 Hz"] < 2.0 < lp.delay_ms["2 Hz"]
    zp = T.tune(x, FS, zero_phase=True)
    assert zp.delay_ms["2 Hz"] == 0.0
    sl = slice(int(3 * FS), -int(3 * FS))
    A = np.column_stack([np.sin(2 * np.pi * t[sl]), np.cos(2 * np.pi * t[sl])])
    c, s = np.linalg.lstsq(A, zp.y[sl], rcond=None)[0]
    assert abs(np.arctan2(s, c)) < 1e-3  # zero phase at 1 Hz
    assert 10 ** (-2 / 20) - 1e-6 <= np.hypot(c, s) / 0.3 <= 1 + 1e-6  # forward-backward: ripple doubles to 2 dB
    ma = T.tune(x, FS, family="Moving average", order=32)  # nulls at multiples of 10 Hz: 90 Hz removed
    assert ma.filter.order == 32 and ma.residual_db < -40


def test_tune_errors(data):
    x = data[3]
    with pytest.raises(ValueError, match="f0"):
        T.tune(x, FS, family="Notch bank")
    with pytest.raises(ValueError, match="family"):
        T.tune(x, FS, family="Kalman")
    with pytest.raises(ValueError, match="f_stop"):
        T.tune(x, FS, f_pass=30.0, f_stop=20.0)


def test_plot_tune(data):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = T.plot_tune(T.tune(data[3], FS), unit="rad/s")
    axes = fig.axes
    assert len(axes) == 3 and all(ax.get_xlabel() and ax.get_ylabel() for ax in axes)
    assert fig._suptitle is not None
    plt.close(fig)


def test_panel_callback_without_kernel(data):
    pytest.importorskip("ipywidgets")
    x = data[3]
    p = T.build_panel(x, FS, f0=90.0, draw=False)
    assert p.result.settings == T.Settings(band=F.vibration_band(FS))  # the band resolved for the rate
    p.controls["family"].value = "FIR"
    p.controls["f_pass"].value = 10.0
    p.controls["f_stop"].value = 20.0
    assert p.result.filter.kind == "fir" and p.result.filter.info["f_stop"] == 20.0
    ref = F.fir_lowpass(FS, 10.0, 20.0, max_order=150)
    np.testing.assert_allclose(p.result.filter.b, ref.b)
    p.controls["family"].value = "Notch bank"
    p.controls["harmonics"].value = (1,)
    assert p.result.filter.info["harmonics"] == (1,)
    before = p.result
    p.controls["family"].value = "IIR ellip"
    p.controls["f_pass"].value = 25.0  # above f_stop: error shown, last result kept
    assert "f_stop" in p.status.value and p.result.filter.kind == "iir"
    assert before.filter.kind == "notch"


def test_default_orders_are_automatic(data):
    x = data[3]
    assert T.tune(x, FS).filter.order == F.iir_lowpass(FS, 16.0, 24.0).order  # minimum-order elliptic: 7
    assert T.tune(x, FS, family="FIR").filter.order == F.fir_lowpass(FS, 16.0, 24.0).order
    assert T.tune(x, FS, family="Moving average").filter.order == 100


def test_default_band_follows_the_sample_rate():
    # at 100 Hz the 40–150 Hz band does not exist: the residual is taken in 25–50 Hz (filters.vibration_band)
    fs = 100.0
    t = np.arange(int(60 * fs)) / fs
    x = 0.3 * np.sin(2 * np.pi * t) + 0.1 * np.cos(2 * np.pi * 35.0 * t)
    r = T.tune(x, fs)
    assert r.settings.band == (25.0, 50.0)
    f, P = signal.welch(x, fs=fs, nperseg=1024)
    _, Py = signal.welch(r.y, fs=fs, nperseg=1024)
    sel = (f >= 25.0) & (f <= 50.0)
    assert r.residual_db == pytest.approx(10 * np.log10(Py[sel].sum() / P[sel].sum()), abs=1e-9)
    assert r.residual_db < -60  # the elliptic 16/24 Hz default removes the 35 Hz line
    assert T.tune(x[: 3200], 320.0).settings.band == (40.0, 150.0)
