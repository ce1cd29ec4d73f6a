"""ADIS16405 facts and decoding, and the acquisition-log reader, against datasheet values and closed forms."""

import json
import warnings

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from imuvib import adis16405 as adis


# ------------------------------------------------------------------------------------------------ decoding
def test_datasheet_gyro_example():
    # datasheet: XGYRO_OUT = 0x3B4A -> -1206 LSB -> -60.3 °/s; ND/EA bits must not change the value
    for word in (0x3B4A, 0x3B4A | 0x8000, 0x3B4A | 0xC000):
        assert adis.sign_extend(word, 14) == -1206
    assert np.rad2deg(-1206 * adis.GYRO_LSB) == pytest.approx(-60.3)


def test_burst_counts_widths_and_signedness():
    w = np.zeros(12, int)
    w[0] = 0x8814  # SUPPLY_OUT 0x0814 = 5 V (datasheet), ND set
    w[1] = 0x3FFF  # -1 (14-bit)
    w[4] = 0x2000  # most negative 14-bit: -8192
    w[10] = 0x0FFF  # TEMP_OUT 12-bit: -1
    w[11] = 0x04D9  # AUX_ADC 1 V (unsigned 12-bit)
    c = adis.burst_counts(w)
    assert c[0] == 0x0814 and c[1] == -1 and c[4] == -8192 and c[10] == -1 and c[11] == 0x04D9
    si = adis.counts_to_si(c[None])
    assert si["supply"][0] == pytest.approx(5.0, abs=2e-3)
    assert si["aux"][0] == pytest.approx(1.0, abs=2e-3)
    assert si["temp"][0] == pytest.approx(25.0 - 0.14)
    with pytest.raises(ValueError, match="12"):
        adis.burst_counts(np.zeros(11))


@given(st.lists(st.integers(-8192, 8191), min_size=12, max_size=12), st.booleans(), st.booleans())
def test_encode_decode_roundtrip(vals, nd, ea):
    c = np.array(vals)
    c[0] = abs(c[0])  # unsigned 14-bit
    c[10] = np.clip(c[10], -2048, 2047)
    c[11] = abs(c[11]) % 4096
    w = adis.encode_burst(c, nd=nd, ea=ea)
    assert np.array_equal(adis.burst_counts(w), c)
    fnd, fea = adis.burst_flags(w)
    assert bool(fnd) == nd and bool(fea) == ea


def test_encode_clips_to_range():
    c = np.array([-5, 9000, -9000, 0, 0, 0, 0, 0, 0, 0, 3000, 5000])
    back = adis.burst_counts(adis.encode_burst(c))
    assert back[0] == 0 and back[1] == 8191 and back[2] == -8192 and back[10] == 2047 and back[11] == 4095


def test_scale_constants_match_datasheet():
    assert np.rad2deg(adis.GYRO_LSB) == pytest.approx(0.05)
    assert adis.ACC_LSB / 9.80665 == pytest.approx(3.33e-3)
    assert adis.MAG_LSB == pytest.approx(0.5e-3 * 100)  # 0.5 mgauss, 1 gauss = 100 µT
    assert np.rad2deg(adis.GYRO_RANGE) == pytest.approx(300)
    assert adis.PRODUCT_ID == 16405


# ------------------------------------------------------------------------------------------------ settings
def test_sample_rates():
    # t_S = t_B (N_S + 1), t_B = 0.61035 ms or 18.921 ms (datasheet); 0x01 -> 819.2 SPS
    assert adis.sample_rate(0x01) == pytest.approx(819.2, rel=1e-4)
    for ns in range(1, 11):
        assert adis.sample_rate(ns) == pytest.approx(1 / (0.61035e-3 * (ns + 1)), rel=1e-4)
    assert adis.sample_rate(0x81) == pytest.approx(1 / (18.921e-3 * 2), rel=1e-6)
    with pytest.raises(ValueError, match="SMPL_PRD"):
        adis.sample_rate(0x00)


def test_smpl_prd_for_rate():
    assert adis.smpl_prd_for_rate(819.2) == (0x01, pytest.approx(819.2))
    v, fs = adis.smpl_prd_for_rate(320.0)  # the thesis's ~320 Hz: nearest internal rate is 327.68 Hz
    assert v == 0x04 and fs == pytest.approx(327.68)
    assert adis.smpl_prd_for_rate(1.0)[1] == pytest.approx(1.0, rel=0.05)
    for bad in (1000.0, 0.0, -1.0, 0.1, float("nan")):
        with pytest.raises(ValueError, match="rate"):
            adis.smpl_prd_for_rate(bad)


def test_sens_avg():
    assert adis.sens_avg(4) == 0x0402  # the factory default: ±300 °/s, N = 4
    assert adis.sens_avg(1) == 0x0400
    assert adis.sens_avg(16, 75) == 0x0104
    assert adis.decode_sens_avg(0x0402) == (300, 4)
    assert adis.decode_sens_avg(0x0206) == (150, 64)
    assert np.rad2deg(adis.gyro_lsb(150)) == pytest.approx(0.025)
    for args in ((3,), (0,), (128,), (1, 150), (4, 75), (4, 200)):
        with pytest.raises(ValueError):
            adis.sens_avg(*args)


@pytest.mark.parametrize("taps", [2, 4, 8, 16, 64])
def test_filter_cutoff_vs_scipy(taps):
    # oracle: the FIR kernel itself (two cascaded N-point averages) through scipy.signal.freqz
    fs = 819.2
    h = np.convolve(np.ones(taps) / taps, np.ones(taps) / taps)
    f, H = scipy.signal.freqz(h, worN=200_000, fs=fs)
    f3 = f[np.argmax(np.abs(H) < 1 / np.sqrt(2))]
    assert adis.filter_cutoff(taps, fs) == pytest.approx(f3, abs=fs / 200_000 * 2)
    assert adis.filter_cutoff(1, fs) == fs / 2


def test_decode_diag_stat():
    assert adis.decode_diag_stat(0) == []
    assert adis.decode_diag_stat(0x0011) == ["supply < 4.75 V", "sensor over-range"]


def test_mounting_rotation():
    c = np.zeros((1, 12))
    c[0, 4:7] = [0, 0, -300]  # level, z down: (0, 0, -g)
    c[0, 1:4] = [10, 0, 0]
    flip = np.diag([1.0, -1.0, -1.0])  # package mounted upside down: 180° about x
    si = adis.counts_to_si(c, mounting=flip)
    assert si["acc_z"][0] == pytest.approx(300 * adis.ACC_LSB)
    assert si["gyro_x"][0] == pytest.approx(10 * adis.GYRO_LSB)
    with pytest.raises(ValueError, match="rotation"):
        adis.counts_to_si(c, mounting=np.diag([1.0, 1.0, -1.0]))


# ------------------------------------------------------------------------------------------------ log reader
META = {"fs_nominal": 819.2, "gyro_lsb": float(adis.GYRO_LSB), "port": "test", "smpl_prd": "0x01"}
HEADER = ",".join(adis.LOG_COLUMNS)


def row(seq, drdy, t_dev, gx=0, az=-300, temp=36, nd=1, ea=0):
    words = [2068, gx, 0, 0, 0, 0, az, 400, 0, 880, temp, 0]
    return f"{seq},{drdy},{(1000 + t_dev) % 2**32},{t_dev},0.1," + ",".join(map(str, words)) + f",{nd},{ea},0"


def write_log(path, rows, tail="\n"):
    text = f"# imuvib-adis16405-log v1\n# meta: {json.dumps(META)}\n{HEADER}\n" + "\n".join(rows) + tail
    path.write_text(text)
    return path


def test_read_acquisition_csv_values_and_attrs(tmp_path):
    period = 1e6 / 800.0
    # 6 samples; seq 3 lost on the link; edge 5 missed by the bridge; seq 5 stale
    spec = [(0, 0), (1, 1), (2, 2), (4, 4), (5, 6), (6, 7)]
    rows = [row(s, d, round(d * period), gx=100 + s, nd=0 if s == 5 else 1) for s, d in spec]
    p = write_log(tmp_path / "a.csv", rows)
    with pytest.warns(UserWarning, match="gap"):  # samples lost: a gap in time is reported
        df = adis.read_acquisition_csv(p)
    assert list(df.columns) == ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z",
                                "temp"]
    assert len(df) == 5  # stale row dropped
    assert np.allclose(df.index, np.array([0, 1, 2, 4, 7]) * period * 1e-6, atol=1e-6)
    assert df["gyro_x"].iloc[0] == pytest.approx(np.deg2rad(0.05 * 100))
    assert df["acc_z"].iloc[0] == pytest.approx(-300 * 3.33e-3 * 9.80665)
    assert df["mag_x"].iloc[0] == pytest.approx(20.0)
    assert df["temp"].iloc[0] == pytest.approx(25 + 36 * 0.14)
    a = df.attrs
    assert a["fs"] == pytest.approx(800.0, rel=1e-5)
    assert a["fs_nominal"] == 819.2 and a["sensor"] == "ADIS16405" and a["source"] == str(p)
    assert (a["n_lost"], a["n_missed_drdy"], a["n_stale"]) == (1, 1, 1)
    with pytest.warns(UserWarning, match="gap"):
        assert len(adis.read_acquisition_csv(p, keep_stale=True)) == 6
    assert df.attrs["gaps"]  # where samples are missing


def test_read_acquisition_csv_lost_first_frames(tmp_path):
    rows = [row(s, s, s * 1000) for s in range(3, 10)]
    df = adis.read_acquisition_csv(write_log(tmp_path / "a.csv", rows))
    assert df.attrs["gaps"] == []
    assert df.attrs["n_lost"] == 3


def test_read_acquisition_csv_without_samples(tmp_path):
    with pytest.raises(ValueError, match="no samples"):
        adis.read_acquisition_csv(write_log(tmp_path / "a.csv", [], tail=""))


def test_truncated_last_line_dropped_with_warning(tmp_path):
    rows = [row(s, s, s * 1000) for s in range(5)]
    p = write_log(tmp_path / "a.csv", rows + [row(5, 5, 5000)[:17]], tail="")
    with pytest.warns(RuntimeWarning, match=r"a\.csv, line 9: .*truncated"):
        df = adis.read_acquisition_csv(p)
    assert len(df) == 5


@pytest.mark.parametrize("bad, msg", [("1,2,3", "fields"), (row(2, 2, 2000).replace(",36,", ",x,"), "non-numeric"),
                                      ("", "fields"), (row(2, 2, 2000).replace(",36,", ",,"), "empty"),
                                      (row(2, 2, 2000) + ",7", "expected 20 .* got 21")])
def test_malformed_row_names_file_and_line(tmp_path, bad, msg):
    rows = [row(0, 0, 0), row(1, 1, 1000), bad, row(3, 3, 3000)]
    p = write_log(tmp_path / "m.csv", rows)
    with pytest.raises(ValueError, match=rf"m\.csv, line 6: .*{msg}"):
        adis.read_acquisition_csv(p)


def test_truncated_header(tmp_path):
    p = tmp_path / "h.csv"
    p.write_text("# imuvib-adis16405-log v1\n# meta: {}\nseq,drdy,t_")
    with pytest.raises(ValueError, match=r"h\.csv, line 3: header row missing"):
        adis.read_acquisition_csv(p)


def test_non_increasing_time_rejected(tmp_path):
    p = write_log(tmp_path / "m.csv", [row(0, 0, 0), row(1, 1, 1000), row(2, 2, 1000)])
    with pytest.raises(ValueError, match=r"m\.csv, line 6: .*does not increase"):
        adis.read_acquisition_csv(p)


def test_not_a_log(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("t,gyro_x\n0,1\n")
    with pytest.raises(ValueError, match=r"x\.csv, line 1: not an imuvib ADIS16405"):
        adis.read_acquisition_csv(p)
    p.write_text("# imuvib-adis16405-log v1\n# meta: {}\nseq,drdy\n")
    with pytest.raises(ValueError, match="header lacks columns"):
        adis.read_acquisition_csv(p)


def test_log_format_error_class():
    io = pytest.importorskip("imuvib.io")
    if not hasattr(io, "LogFormatError"):
        pytest.skip("imuvib.io.LogFormatError not defined yet")
    assert issubclass(io.LogFormatError, ValueError)


def test_reader_no_warning_on_clean_file(tmp_path):
    p = write_log(tmp_path / "a.csv", [row(s, s, s * 1000) for s in range(3)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        adis.read_acquisition_csv(p)


@settings(max_examples=30, deadline=None)
@given(fs=st.floats(0.5, 1000.0), n=st.integers(10, 400), t0=st.integers(0, 2**32 - 1))
def test_reader_rate_fit_closed_form(tmp_path_factory, fs, n, t0):
    # exact integer µs timestamps of a clock at fs: the fitted rate equals fs to µs rounding
    k = np.arange(n)
    t = np.rint(k * 1e6 / fs).astype(np.int64)
    rows = [f"{i},{i},{(t0 + ti) % 2**32},{ti},0.0,2068,0,0,0,0,0,-300,0,0,0,0,0,1,0,0" for i, ti in zip(k, t)]
    p = write_log(tmp_path_factory.mktemp("r") / "r.csv", rows)
    df = adis.read_acquisition_csv(p)
    assert df.attrs["fs"] == pytest.approx(fs, rel=2e-6 * fs / n + 1e-9)
    assert df.index.is_monotonic_increasing and df.index.is_unique
