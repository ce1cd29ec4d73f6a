"""imuvib.explorer: the in-browser engine (run under node) against imuvib.filters, imuvib.spectra and scipy.

The engine is the JavaScript the book page runs; here it runs under node on the same inputs as the Python side.
Truths: the package's designs and responses (grid and browser families must agree to 1e-6), scipy's
``butter``/``iirnotch``/``welch`` and the firmware formulas written out below (PX4, ArduPilot, Betaflight).
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import signal

from imuvib import explorer as X
from imuvib import filters as F

sys.path.insert(0, str(Path(__file__).parent))
from node_engine import NODE, run_js  # noqa: E402

FS = 320.0
needs_node = pytest.mark.skipif(NODE is None, reason="node is not installed")


def arr(v):
    return np.array([np.nan if e is None else e for e in v], dtype=float)


def synthetic(seconds=8.0, f0=90.0, name="synthetic", fs=FS):
    """1 Hz motion, engine lines at f0 and 2 f0 (aliased above fs/2), white noise: SI units (rad/s)."""
    t = np.arange(int(seconds * fs)) / fs
    rng = np.random.default_rng(1)
    x = 0.3 * np.sin(2 * np.pi * t) + 0.1 * np.cos(2 * np.pi * f0 * t) + 0.03 * np.cos(2 * np.pi * 2 * f0 * t)
    return X.Excerpt(name=name, channel="gyro_y", fs=fs, t0=0.0, x=x + 0.01 * rng.standard_normal(t.size), f0=f0)


@pytest.fixture(scope="module")
def ex():
    return synthetic()


@pytest.fixture(scope="module")
def page(ex):
    return X.spec({ex.name: ex})


# ------------------------------------------------------------------------------------------ grid vs the package


@needs_node
def test_grid_responses_agree_with_filters(page):
    """Every precomputed design, evaluated by the engine, has the response and group delay of the
    imuvib.filters design at that grid point (designed anew here), to 1e-6."""
    g = page["grids"]["320"]
    f = np.linspace(0.0, FS / 2, 161)
    calls, refs = [], []
    for kind in ("fir", "iir"):
        for ie, (fp, fst) in enumerate(zip(g[kind]["f_pass"], g[kind]["f_stop"])):
            for io, n in enumerate(g[kind]["orders"]):
                d = g[kind]["designs"][ie][io]
                calls.append(["response", [{k: d[k] for k in ("b", "sos") if k in d}, f.tolist(), FS]])
                refs.append(F.fir_lowpass(FS, fp, fst, order=n) if kind == "fir"
                            else F.iir_lowpass(FS, fp, fst, family="ellip", order=n))
    assert len(calls) == len(X.GRID_EDGES) * (len(X.FIR_ORDERS) + len(X.IIR_ORDERS))
    for got, ref in zip(run_js(*calls), refs):
        h = ref.response(f)
        np.testing.assert_allclose(arr(got["re"]) + 1j * arr(got["im"]), h, rtol=0, atol=1e-6, err_msg=ref.name)
        live = np.abs(h) > 1e-3  # away from the stop-band zeros, where the delay formula is singular
        np.testing.assert_allclose(arr(got["gd"])[live], ref.group_delay(f)[live], rtol=1e-6, atol=1e-9,
                                   err_msg=ref.name)


def test_grid_records_what_the_designs_reach(page):
    g = page["grids"]["320"]
    # the thesis's IIR#3 (elliptic 16/24 Hz) is the minimum-order design at that edge, and meets the spec there
    ie = g["iir"]["f_pass"].index(16.0)
    assert g["iir"]["order_min"][ie] == F.iir_lowpass(FS, 16.0, 24.0).order
    io = g["iir"]["orders"].index(g["iir"]["order_min"][ie])
    assert g["iir"]["designs"][ie][io]["meets_spec"] and not g["iir"]["designs"][ie][io - 1]["meets_spec"]
    # FIR: 4/10 Hz cannot meet 1 dB / 80 dB within 150 (the thesis's FIR#1 is capped)
    assert g["fir"]["order_min"][0] is None


# ---------------------------------------------------------------------------- whole page states vs the package

STATES = [dict(family="iir", cutoff=16, order=7), dict(family="fir", cutoff=26, order=110),
          dict(family="fir", cutoff=5, order=47), dict(family="ma", order=37), dict(family="ma", order=2),
          dict(family="notch", f0=90.0, width=8.0, harmonics=3), dict(family="notch", f0=4.0, width=2.0, harmonics=2),
          dict(family="notch", f0=150.0, width=3.5, harmonics=1),
          dict(family="chain_biquad", cutoff=40, f0=90.0, width=8.0, harmonics=2),
          dict(family="chain_pt1", cutoff=25, f0=113.5, width=12.0, harmonics=3)]


@needs_node
def test_engine_evaluates_every_family_as_the_package(ex, page):
    """For each family the engine's response, delay, filtered signal, spectra, band power and delays at 2 and
    10 Hz agree with imuvib.filters + imuvib.spectra (:func:`explorer.evaluate`) to 1e-6."""
    states = [X.State(dataset=ex.name, **s) for s in STATES]
    got = run_js(*[["evaluate", [page, vars(s)]] for s in states])
    for s, js in zip(states, got):
        py = X.evaluate(ex, X.reference_filter(ex, s))
        msg = f"{s}"
        np.testing.assert_allclose(arr(js["f"]), py["f"], rtol=1e-12, err_msg=msg)
        np.testing.assert_allclose(arr(js["mag"]), py["mag"], rtol=0, atol=1e-6, err_msg=msg)
        live = py["mag"] > 1e-3
        np.testing.assert_allclose(arr(js["gd"])[live], py["gd"][live], rtol=1e-6, atol=1e-9, err_msg=msg)
        np.testing.assert_allclose(arr(js["y"]), py["y"], rtol=1e-6, atol=1e-9, err_msg=msg)
        np.testing.assert_allclose(arr(js["psd_f"]), py["psd_f"], rtol=1e-12, err_msg=msg)
        for k in ("psd_raw", "psd_filt"):
            np.testing.assert_allclose(arr(js[k]), py[k], rtol=1e-6, atol=1e-15, err_msg=f"{k} {msg}")
        for k in ("band_raw", "band_filt"):
            assert js[k] == pytest.approx(py[k], rel=1e-6), f"{k} {msg}"
        assert js["residual_db"] == pytest.approx(py["residual_db"], abs=1e-6), msg
        np.testing.assert_allclose(arr(js["delays"]), py["delays"], rtol=1e-6, atol=1e-9, err_msg=msg)
        np.testing.assert_allclose(arr(js["gains"]), py["gains"], rtol=0, atol=1e-6, err_msg=msg)


@needs_node
def test_engine_snaps_grid_controls_to_the_nearest_design(ex, page):
    (d,) = run_js(["design", [page, vars(X.State(dataset=ex.name, family="fir", cutoff=17.4, order=64))]])
    assert d["label"] == "equiripple FIR 16/24 Hz, order 60"
    assert np.allclose(d["b"], F.fir_lowpass(FS, 16.0, 24.0, order=60).b, rtol=0, atol=1e-15)


# --------------------------------------------------------------------------- the firmware formulas, the oracles


@needs_node
def test_biquad_lowpass_is_px4_lowpassfilter2p():
    """PX4/ArduPilot LowPassFilter2p: Omega = tan(pi fc/fs), c = 1 + 2cos(pi/4) Omega + Omega², b0 = Omega²/c, ...;
    the same as scipy's second-order Butterworth; PX4 passes the signal through at fc >= fs/2."""
    cases = [(40.0, 320.0), (20.0, 100.0), (150.0, 8000.0), (30.0, 1000.0)]
    got = run_js(*[["biquadLowpass", [fc, fs]] for fc, fs in cases], ["biquadLowpass", [200.0, 320.0]])
    for (fc, fs), sec in zip(cases, got):
        om = np.tan(np.pi * fc / fs)
        c = 1 + 2 * np.cos(np.pi / 4) * om + om**2
        a2 = (1 - 2 * np.cos(np.pi / 4) * om + om**2) / c
        px4 = [om**2 / c, 2 * om**2 / c, om**2 / c, 1.0, 2 * (om**2 - 1) / c, a2]
        np.testing.assert_allclose(sec, px4, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sec, signal.butter(2, fc, fs=fs, output="sos")[0], rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(sec, X.biquad_lowpass(fs, fc).sos[0], rtol=1e-10, atol=1e-15)
    assert got[-1] == [1, 0, 0, 1, 0, 0]


@needs_node
def test_pt1_is_betaflight_pt1():
    """Betaflight pt1FilterGain k = w/(w+1), w = 2 pi fc dt, and y += k (x − y), run sample by sample here."""
    fs, fc = 320.0, 25.0
    x = np.random.default_rng(2).standard_normal(500)
    (sec,) = run_js(["pt1Lowpass", [fc, fs]])
    k = (2 * np.pi * fc / fs) / (2 * np.pi * fc / fs + 1)
    assert sec[0] == pytest.approx(k, rel=1e-15) and sec[4] == pytest.approx(k - 1, rel=1e-15)
    y, state = np.empty_like(x), x[0]  # started in the steady state of the first sample
    for i, xi in enumerate(x):
        state += k * (xi - state)
        y[i] = state
    (y_js,) = run_js(["sosfilt", [[sec], x.tolist(), True]])
    np.testing.assert_allclose(y_js, y, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(X.pt1_lowpass(fs, fc).apply(x), y, rtol=1e-12, atol=1e-14)


@needs_node
def test_notch_is_iirnotch_with_the_px4_width():
    """PX4 NotchFilter = scipy.signal.iirnotch(f0, f0/bw, fs); 150/15 Hz at 8 kHz is −3 dB at 142.7 and 157.7 Hz
    (the research notes' check), infinitely deep at the centre."""
    cases = [(150.0, 15.0, 8000.0), (90.0, 8.0, 320.0), (15.1, 2.0, 320.0)]
    got = run_js(*[["notch", list(c)] for c in cases])
    for (fc, bw, fs), sec in zip(cases, got):
        b, a = signal.iirnotch(fc, fc / bw, fs=fs)
        np.testing.assert_allclose(sec, np.r_[b, a], rtol=1e-12, atol=1e-15)
    (r,) = run_js(["response", [{"sos": [got[0]]}, [142.7, 150.0, 157.7], 8000.0]])
    mag = np.hypot(r["re"], r["im"])
    assert mag[0] == pytest.approx(2**-0.5, abs=2e-3) and mag[2] == pytest.approx(2**-0.5, abs=2e-3)
    assert mag[1] < 1e-12


@needs_node
def test_notch_centres_fold_and_switch_off_like_harmonic_notch():
    fs = 320.0
    for f0, h in ((111.7, 3), (4.0, 3), (159.9, 2), (60.0, 3)):
        (c,) = run_js(["centres", [f0, h, fs, X.NOTCH_FMIN]])
        ref = F.harmonic_notch(fs, f0, harmonics=tuple(range(1, h + 1))).info["centres_nominal"]
        np.testing.assert_allclose(c, ref[np.isfinite(ref)], rtol=1e-12)
    (c,) = run_js(["centres", [111.7, 3, fs, 10.0]])
    np.testing.assert_allclose(c, [111.7, 320 - 223.4, 335.1 - 320], rtol=1e-12)  # alias of 223.4 and 335.1 Hz


@needs_node
def test_welch_and_moving_average_against_their_definitions():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(1000) + 2.0
    (w, ma) = run_js(["welch", [x.tolist(), 200.0, 128]], ["movingAverage", [7, x.tolist()]])
    f, P = signal.welch(x, fs=200.0, nperseg=128)
    np.testing.assert_allclose(w["f"], f, rtol=1e-12)
    np.testing.assert_allclose(w["P"], P, rtol=1e-9, atol=1e-18)
    thesis = [np.mean(x[max(0, i - 6):i + 1]) for i in range(x.size)]  # mov_aver: the mean of what has arrived
    np.testing.assert_allclose(ma, thesis, rtol=1e-12)


# ------------------------------------------------------------------------------------------------ Python side


def test_excerpt_takes_the_steadiest_window_with_a_running_engine():
    fs = 100.0
    t = np.arange(int(60 * fs)) / fs
    rpm = np.where(t < 20, 0.0, np.where(t < 40, 3000 + 600 * np.sin(t), 4200.0))  # off, hunting, steady
    log = pd.DataFrame({"gyro_y": np.sin(t), "rpm": rpm}, index=pd.Index(t, name="t"))
    log.attrs["fs"] = fs
    ex = X.excerpt(log, seconds=5.0, name="steps")
    assert ex.t0 >= 40.0 and ex.f0 == 70.0 and ex.x.size == 500 and ex.fs == fs
    np.testing.assert_array_equal(ex.x, np.sin(t[int(ex.t0 * fs):int(ex.t0 * fs) + 500]))
    # without rpm: the strongest line in the vibration band (25–50 Hz at 100 Hz)
    log2 = pd.DataFrame({"gyro_y": np.sin(2 * np.pi * 31.25 * t)}, index=pd.Index(t, name="t"))
    log2.attrs["fs"] = fs
    assert X.excerpt(log2, seconds=8.0).f0 == pytest.approx(31.25, abs=0.2)


def test_bad_input_is_named():
    with pytest.raises(TypeError, match="data set name"):
        X.excerpt(3.0)
    log = pd.DataFrame({"gyro_y": np.zeros(10)})
    log.attrs["fs"] = 100.0
    with pytest.raises(ValueError, match="gyro_x"):
        X.excerpt(log, channel="gyro_x")
    with pytest.raises(ValueError, match="seconds"):
        X.excerpt(log, seconds=0)
    with pytest.raises(ValueError, match="cutoff"):
        X.biquad_lowpass(320.0, 160.0)
    with pytest.raises(ValueError, match="cutoff"):
        X.pt1_lowpass(320.0, -1.0)
    with pytest.raises(ValueError, match="family"):
        X.reference_filter(synthetic(), X.State(dataset="synthetic", family="kalman"))
    with pytest.raises(ValueError, match="at least one"):
        X.spec({})
    with pytest.raises(ValueError, match="too short"):
        X.spec({"s": synthetic(seconds=2.5)})
    with pytest.raises(ValueError, match="0.45 fs"):
        X.design_grid(10.0)


def test_grid_keeps_edges_below_the_rate():
    g = X.design_grid(50.0, fir_orders=(20,), iir_orders=(4,))
    assert g["fir"]["f_stop"] == [10.0, 14.0, 16.0, 18.0, 20.0] and len(g["iir"]["designs"][0]) == 1


def test_page_is_offline_and_small():
    """The fragment loads BokehJS from the book, not a CDN, and the page stays under 5 MB with the vendored JS."""
    from pathlib import Path

    import bokeh

    sets = X.excerpts("bellanca_varying")
    frag = X.html(sets)
    assert '<script type="text/javascript" src="../_static/vendor/bokeh/bokeh.min.js">' in frag
    assert "http://" not in frag and "https://" not in frag and "cdn.bokeh.org" not in frag
    js = Path(bokeh.__file__).parent / "server" / "static" / "js"
    total = len(frag.encode()) + sum((js / f).stat().st_size for f in X.BOKEH_FILES)
    assert total < 5e6, f"{total / 1e6:.2f} MB"
    assert list(sets)[0] == "bellanca_varying" and set(X.DATASETS) <= set(sets)


def _table():
    rows = [("fir", "F1", -30.0, 40.0, -0.1), ("fir", "F2", -25.0, 20.0, -3.0),  # F2 attenuates the motion
            ("iir", "I1", -22.0, 9.0, -0.5), ("iir", "I2", -10.0, 2.0, -0.1), ("notch", "N", -12.0, 0.5, 0.0),
            ("chain_pt1", "C", -21.0, 12.5, -0.2)]
    return pd.DataFrame(rows, columns=["family", "setting", "residual [dB]", "delay 2 Hz [ms]", "gain 2 Hz [dB]"])


def test_cheapest_and_its_sentence():
    best = X.cheapest(_table(), -20.0)
    assert list(best["setting"]) == ["I1", "C", "F1"]
    text = X.cheapest_sentence(_table(), "pad", -20.0)
    assert text.startswith("On pad, the least delay that leaves -20 dB or less in the band is 9.0 ms at 2 Hz, "
                           "with the elliptic IIR (I1, -22.0 dB)")
    assert "12.5 ms (notches + PT1 chain, C), 40.0 ms (equiripple FIR, F1)" in text
    assert text.endswith("Never reaching it while passing the motion: notch bank.")
    assert X.cheapest_sentence(_table(), "pad", -50.0) == ("On pad, no setting the explorer offers leaves -50 dB or "
                                                          "less in the band.")


def test_overview_covers_every_family(ex):
    tab = X.overview(ex)
    assert set(tab["family"]) == set(X.FAMILIES)
    assert (tab["family"] == "fir").sum() == len(X.GRID_EDGES) * len(X.FIR_ORDERS)
    row = tab[tab["setting"] == "MA 100"].iloc[0]  # 100 samples at 320 Hz: delay (100 − 1)/2 samples
    assert row["delay 2 Hz [ms]"] == pytest.approx(1e3 * 99 / 2 / FS, rel=1e-9)


# ------------------------------------------------------------------- the firmware chains (chapter 07's explorer)


@needs_node
def test_biquad_chain_is_the_px4_chain_built_by_imuvib_firmware(ex, page):
    """The explorer's notches + biquad chain at f0 with two harmonics is PX4's IMU_GYRO_NF0/NF1 + IMU_GYRO_CUTOFF
    chain (imuvib.firmware.firmware_chain, dynamic notches off): the engine's response and group delay agree with
    the firmware chain's to 1e-6."""
    from imuvib.firmware import firmware_chain

    f0, width, fc = 60.0, 8.0, 40.0  # both harmonics below fs/2 (PX4's static notches do not fold)
    chain = firmware_chain({"IMU_GYRO_NF0_FRQ": f0, "IMU_GYRO_NF0_BW": width, "IMU_GYRO_NF1_FRQ": 2 * f0,
                            "IMU_GYRO_NF1_BW": width, "IMU_GYRO_CUTOFF": fc}, "px4", FS)
    f = np.linspace(0.0, FS / 2, 161)
    state = X.State(dataset=ex.name, family="chain_biquad", cutoff=fc, f0=f0, width=width, harmonics=2)
    (d,) = run_js(["design", [page, vars(state)]])
    (r,) = run_js(["response", [{"sos": d["sos"]}, f.tolist(), FS]])
    h = chain.response(f)
    np.testing.assert_allclose(arr(r["re"]) + 1j * arr(r["im"]), h, rtol=0, atol=1e-6)
    live = np.abs(h) > 1e-3
    np.testing.assert_allclose(arr(r["gd"])[live], chain.group_delay(f)[live], rtol=1e-6, atol=1e-9)


def test_families_restrict_the_page(ex):
    """Only the offered families reach the page; without FIR/IIR no grid is designed (a 30 s grid saved)."""
    p = X.spec({ex.name: ex}, families=X.FIRMWARE_FAMILIES)
    assert list(p["families"]) == ["chain_biquad", "chain_pt1"] and p["grids"] == {}
    doc = X.build({ex.name: ex}, families=X.FIRMWARE_FAMILIES)
    fam = doc.select_one({"name": "explorer-family"})
    assert fam.value == "chain_biquad" and [k for k, _ in fam.options] == ["chain_biquad", "chain_pt1"]
    with pytest.raises(ValueError, match="does not offer"):
        X.build({ex.name: ex}, state=X.State(ex.name, "iir"), families=X.FIRMWARE_FAMILIES)
    with pytest.raises(ValueError, match="subset"):
        X.spec({ex.name: ex}, families=("chain_biquad", "kalman"))
    with pytest.raises(TypeError):
        X.spec({ex.name: ex}, families="chain_pt1")


def test_unusable_names_the_rate_and_the_length():
    slow = synthetic(seconds=30.0, f0=12.0, fs=30.0)
    assert "30 Hz, is below 40 Hz" in X.unusable(slow)
    assert X.unusable(synthetic(seconds=20.0, f0=12.0, fs=40.0)) is None
    assert "too short" in X.unusable(synthetic(seconds=2.5))
    assert X.unusable(synthetic()) is None
