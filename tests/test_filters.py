"""imuvib.filters checked independently: sinusoid amplitudes, scipy.signal on the coefficients, the thesis's
moving-average definition, a tracking notch on a swept tone."""

import numpy as np
import pytest
from scipy import signal

from imuvib import filters as F
from imuvib import spectra

FS = 320.0


def tone_response(flt, f, fs=FS, seconds=20.0, zero_phase=False):
    """Complex gain of ``flt`` on a unit cosine at ``f`` [Hz], fitted over the middle half (transients excluded)."""
    t = np.arange(int(seconds * fs)) / fs
    x = np.cos(2 * np.pi * f * t)
    y = flt.apply(x, zero_phase=zero_phase)
    sl = slice(t.size // 4, 3 * t.size // 4)
    A = np.column_stack([np.cos(2 * np.pi * f * t[sl]), np.sin(2 * np.pi * f * t[sl])])
    c, s = np.linalg.lstsq(A, y[sl], rcond=None)[0]
    return c - 1j * s


def spec_ok(h_pass, h_stop, ripple_db, atten_db):
    rip = 20 * np.log10(np.max(np.abs(h_pass)) / np.min(np.abs(h_pass)))
    att = -20 * np.log10(np.max(np.abs(h_stop)))
    return rip, att


# ------------------------------------------------------------------------------------------------------------ FIR


@pytest.mark.parametrize("fp,fst", [(16.0, 24.0), (6.0, 14.0)])
def test_fir_meets_spec_checked_by_freqz_and_sinusoids(fp, fst):
    flt = F.fir_lowpass(FS, fp, fst)
    assert flt.kind == "fir" and flt.order == flt.b.size - 1 <= 150
    fpass, fstop = np.linspace(0, fp, 3000), np.linspace(fst, FS / 2, 3000)
    hp = signal.freqz(flt.b, 1, worN=fpass, fs=FS)[1]
    hs = signal.freqz(flt.b, 1, worN=fstop, fs=FS)[1]
    rip, att = spec_ok(hp, hs, 1.0, 80.0)
    assert rip <= 1.0 + 1e-6 and att >= 80.0 - 1e-6
    assert flt.info["meets_spec"] and not flt.info["capped"]
    # filtered sinusoids: pass band within the ripple, stop band below −80 dB
    gains = [abs(tone_response(flt, f)) for f in (0.5, 2.0, 0.9 * fp)]
    assert 20 * np.log10(max(gains) / min(gains)) <= 1.0
    assert all(abs(20 * np.log10(g)) <= 1.0 for g in gains)
    for f in (fst + 1.0, 60.0, 111.0, 150.0):
        assert 20 * np.log10(abs(tone_response(flt, f))) <= -80.0
    # smallest order: the next lower order (designed here with remez directly) fails the spec
    dp, ds = (10 ** (1 / 20) - 1) / (10 ** (1 / 20) + 1), 1e-4
    h = signal.remez(flt.order, [0, fp, fst, FS / 2], [1, 0], weight=[1, dp / ds], fs=FS, maxiter=100)
    rip2, att2 = spec_ok(signal.freqz(h, 1, worN=fpass, fs=FS)[1], signal.freqz(h, 1, worN=fstop, fs=FS)[1], 1, 80)
    assert rip2 > 1.0 or att2 < 80.0


def test_fir_capped_reports_what_it_reaches():
    flt = F.fir_lowpass(FS, 4.0, 10.0, max_order=150)
    assert flt.order == 150 and flt.info["capped"] and not flt.info["meets_spec"]
    hp = signal.freqz(flt.b, 1, worN=np.linspace(0, 4, 4000), fs=FS)[1]
    hs = signal.freqz(flt.b, 1, worN=np.linspace(10, FS / 2, 4000), fs=FS)[1]
    rip, att = spec_ok(hp, hs, 1, 80)
    assert flt.info["ripple_achieved_db"] == pytest.approx(rip, abs=0.01)
    assert flt.info["atten_achieved_db"] == pytest.approx(att, abs=0.1)
    assert rip > 1.0 or att < 80.0


def test_fir_group_delay_is_half_the_order():
    flt = F.fir_lowpass(FS, 16.0, 24.0)
    np.testing.assert_allclose(flt.b, flt.b[::-1], atol=1e-12)  # linear phase
    np.testing.assert_allclose(flt.group_delay([2.0, 10.0]), flt.order / 2 / FS, rtol=1e-9)
    # the phase of a filtered sinusoid agrees
    ph = -np.angle(tone_response(flt, 2.0))
    assert ph / (2 * np.pi * 2.0) == pytest.approx(flt.order / 2 / FS, rel=1e-4)
    # zero phase: no phase shift, squared magnitude
    h0 = tone_response(flt, 2.0, zero_phase=True)
    assert abs(np.angle(h0)) < 1e-6
    assert abs(h0) == pytest.approx(abs(flt.response(2.0)[0]) ** 2, rel=1e-6)


# ------------------------------------------------------------------------------------------------------------ IIR


@pytest.mark.parametrize("family", F.FAMILIES)
def test_iir_meets_spec_and_is_minimal(family):
    fp, fst = 16.0, 24.0
    flt = F.iir_lowpass(FS, fp, fst, family=family)
    assert flt.sos.shape[1] == 6 and flt.kind == "iir"
    fpass, fstop = np.linspace(0, fp, 3000), np.linspace(fst, FS / 2, 3000)
    rip, att = spec_ok(signal.freqz_sos(flt.sos, worN=fpass, fs=FS)[1],
                       signal.freqz_sos(flt.sos, worN=fstop, fs=FS)[1], 1, 80)
    assert rip <= 1.0 + 1e-3 and att >= 80.0 - 1e-3
    for f in (1.0, 8.0, 15.0):
        assert -1.0 - 1e-3 <= 20 * np.log10(abs(tone_response(flt, f))) <= 1e-3
    for f in (30.0, 111.0):
        assert 20 * np.log10(abs(tone_response(flt, f))) <= -80.0 + 1e-3
    # one order less (same natural frequency) cannot meet the spec
    lower = signal.iirfilter(flt.order - 1, flt.info["wn"], rp=1, rs=80, btype="lowpass", ftype=family, fs=FS,
                             output="sos")
    rip2, att2 = spec_ok(signal.freqz_sos(lower, worN=fpass, fs=FS)[1],
                         signal.freqz_sos(lower, worN=fstop, fs=FS)[1], 1, 80)
    assert rip2 > 1.0 + 1e-6 or att2 < 80.0 - 1e-6


def test_iir_group_delay_matches_phase_derivative():
    flt = F.iir_lowpass(FS, 16.0, 24.0, family="ellip")
    f = np.array([2.0, 10.0])
    d = 1e-3
    ph = np.unwrap(np.angle(signal.freqz_sos(flt.sos, worN=np.concatenate([f - d, f + d]), fs=FS)[1]))
    numeric = -(np.angle(np.exp(1j * (ph[2:] - ph[:2])))) / (2 * np.pi * 2 * d)
    np.testing.assert_allclose(flt.group_delay(f), numeric, rtol=1e-4)
    # and the fitted sinusoid phase agrees with the response
    h = tone_response(flt, 10.0)
    assert h == pytest.approx(flt.response(10.0)[0], abs=1e-6)


# ------------------------------------------------------------------------------------------------- moving average


def mov_aver(data_in, span):
    """Line-by-line port of the thesis's MATLAB mov_aver (1-based indices shifted)."""
    n_ = len(data_in)
    out = np.zeros(n_)
    for n in range(1, span + 1):
        out[n - 1] = np.sum(data_in[:n]) / n
    for n in range(span + 1, n_ + 1):
        out[n - 1] = np.sum(data_in[n - span:n]) / span
    return out


@pytest.mark.parametrize("order", [2, 10, 50, 300])
def test_moving_average_is_the_thesis_definition(order):
    rng = np.random.default_rng(order)
    x = rng.standard_normal((1000, 3)) + [0.0, 5.0, -9.81]
    flt = F.moving_average(order, fs=FS)
    y = flt.apply(x)
    for j in range(3):
        np.testing.assert_allclose(y[:, j], mov_aver(x[:, j], order), atol=1e-12)
    np.testing.assert_allclose(flt.apply(x[:, 1]), y[:, 1])


def test_moving_average_response_closed_form():
    n = 100
    flt = F.moving_average(n, fs=FS)
    f = np.array([0.5, 2.0, 10.0, 111.0])
    w = np.pi * f / FS
    np.testing.assert_allclose(np.abs(flt.response(f)), np.abs(np.sin(n * w) / (n * np.sin(w))), atol=1e-12)
    np.testing.assert_allclose(flt.group_delay([2.0]), (n - 1) / 2 / FS, rtol=1e-9)
    assert abs(flt.response(FS / n)[0]) < 1e-12  # nulls at multiples of fs/N


def test_moving_average_shorter_signal_than_its_length():
    # (the thesis's MATLAB function would index past the end; the first loop's rule, the running mean, continues)
    x = np.arange(5.0)
    np.testing.assert_allclose(F.moving_average(10).apply(x), np.cumsum(x) / np.arange(1, 6))


# -------------------------------------------------------------------------------------------------------- notch


def sweep(fs, seconds, f_lo, f_hi):
    t = np.arange(int(seconds * fs)) / fs
    f0 = f_lo + (f_hi - f_lo) * 0.5 * (1 - np.cos(2 * np.pi * t / seconds))
    return t, f0, 2 * np.pi * np.cumsum(f0) / fs


def lockin(y, t, f):
    A = np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)])
    c, s = np.linalg.lstsq(A, y, rcond=None)[0]
    return c - 1j * s


@pytest.mark.parametrize("source", ["known", "tracked"])
def test_tracking_notch_removes_swept_tone_and_keeps_motion(source):
    t, f0, ph = sweep(FS, 40.0, 56.0, 76.0)  # 2nd harmonic 112–152 Hz, 3rd folds to 152–92 Hz
    vib = 0.3 * np.cos(ph) + 0.1 * np.cos(2 * ph + 0.4) + 0.05 * np.cos(3 * ph + 1.0)
    motion = 0.5 * np.cos(2 * np.pi * 2.0 * t)
    x = motion + vib
    track = f0 if source == "known" else spectra.harmonics(x, FS)
    flt = F.harmonic_notch(FS, track, harmonics=(1, 2, 3), bandwidth_hz=8.0)
    y = flt.apply(x)
    sl = slice(int(2 * FS), -int(2 * FS))
    # vibration: what is left after removing the (linear) 2 Hz motion path
    h2 = lockin(y[sl], t[sl], 2.0) / 0.5
    resid = y[sl] - np.real(0.5 * h2 * np.exp(2j * np.pi * 2.0 * t[sl]))
    atten = 10 * np.log10(np.mean(resid**2) / np.mean(vib[sl] ** 2))
    assert atten <= -20.0
    assert abs(20 * np.log10(abs(h2))) < 0.05  # 2 Hz motion: amplitude within 0.05 dB
    assert abs(np.degrees(np.angle(h2))) < 1.0  # and phase within 1°


def test_notch_folds_harmonics_above_nyquist():
    t = np.arange(int(20 * FS)) / FS
    f0 = 111.0
    x = np.cos(2 * np.pi * 3 * f0 * t)  # 333 Hz, sampled: appears at 13 Hz
    sl = slice(int(2 * FS), None)
    folded = F.harmonic_notch(FS, f0, harmonics=(3,), bandwidth_hz=4.0, f_min=5.0).apply(x)
    unfolded = F.harmonic_notch(FS, f0, harmonics=(3,), bandwidth_hz=4.0, fold=False).apply(x)
    assert np.sqrt(np.mean(folded[sl] ** 2)) < 1e-3
    np.testing.assert_allclose(unfolded, x)


def test_fixed_notch_response_is_iirnotch_product():
    flt = F.harmonic_notch(FS, 50.0, harmonics=(1, 2), bandwidth_hz=10.0)
    f = np.linspace(0, FS / 2, 300)
    h = np.ones_like(f, dtype=complex)
    for fc in (50.0, 100.0):
        b, a = signal.iirnotch(fc, fc / 10.0, fs=FS)
        h *= signal.freqz(b, a, worN=f, fs=FS)[1]
    np.testing.assert_allclose(flt.response(f), h, atol=1e-12)
    # -3 dB width of each notch is the bandwidth
    for fc in (50.0, 100.0):
        b, a = signal.iirnotch(fc, fc / 10.0, fs=FS)
        ff = np.linspace(fc - 20, fc + 20, 40001)
        g = np.abs(signal.freqz(b, a, worN=ff, fs=FS)[1])
        below = ff[g < 1 / np.sqrt(2)]
        assert below.max() - below.min() == pytest.approx(10.0, abs=0.01)
    # a fixed notch starts in steady state: no transient on a constant
    np.testing.assert_allclose(flt.apply(np.full(100, 3.0)), 3.0, atol=1e-12)


def test_time_varying_notch_with_constant_track_equals_fixed():
    rng = np.random.default_rng(5)
    x = rng.standard_normal((3000, 3))
    fixed = F.harmonic_notch(FS, 70.0, harmonics=(1, 2)).apply(x)
    tv = F.harmonic_notch(FS, np.full(3000, 70.0), harmonics=(1, 2)).apply(x)
    np.testing.assert_allclose(tv, fixed, atol=1e-10)
    np.testing.assert_allclose(F.harmonic_notch(FS, 70.0).apply(x[:, 0]), F.harmonic_notch(FS, 70.0).apply(x)[:, 0])


# ------------------------------------------------------------------------------------------------ thesis set, API


def test_thesis_filters_set():
    fl = F.thesis_filters(FS)
    assert list(fl) == [f"FIR#{i}" for i in range(1, 6)] + [f"IIR#{i}" for i in range(1, 6)] + \
        [f"MA#{i}" for i in range(1, 6)] + ["Wavelet"]
    assert [fl[f"MA#{i}"].order for i in range(1, 6)] == [10, 50, 100, 200, 300]
    assert all(fl[f"FIR#{i}"].order <= 150 for i in range(1, 6))
    assert fl["FIR#3"].info["f_pass"] == 16.0 and fl["IIR#5"].info["f_stop"] == 44.0
    assert fl["Wavelet"].info["rule"] == "minimaxi" and fl["Wavelet"].info["wavelet"] == "db8"
    assert [F.thesis_filters(160.0)[f"MA#{i}"].order for i in range(1, 6)] == [5, 25, 50, 100, 150]
    x = np.random.default_rng(0).standard_normal((2000, 3))
    for flt in fl.values():
        y = flt.apply(x)
        assert y.shape == x.shape and np.all(np.isfinite(y))
        np.testing.assert_allclose(flt.apply(x[:, 2]), y[:, 2], atol=1e-12)
        np.testing.assert_allclose(flt.apply(x.T, axis=1), y.T, atol=1e-12)


def test_summary_table():
    fl = F.thesis_filters(FS)
    tab = F.summary(fl)
    assert list(tab.index) == list(fl)
    assert tab.loc["MA#3", "delay 2 Hz [ms]"] == pytest.approx(99 / 2 / FS * 1e3)
    assert tab.loc["FIR#1", "meets spec"] is False or tab.loc["FIR#1", "meets spec"] == False  # noqa: E712


def test_cascade_adds_delays():
    a, b = F.moving_average(10, fs=FS), F.harmonic_notch(FS, 80.0)
    c = F.cascade(a, b)
    f = np.array([2.0, 10.0])
    np.testing.assert_allclose(c.group_delay(f), a.group_delay(f) + b.group_delay(f))
    np.testing.assert_allclose(c.response(f), a.response(f) * b.response(f))


@pytest.mark.parametrize("call,match", [
    (lambda: F.fir_lowpass(FS, 24.0, 16.0), "f_stop"),
    (lambda: F.fir_lowpass(FS, 16.0, 16.0), "f_stop"),
    (lambda: F.iir_lowpass(FS, 24.0, 10.0), "f_stop"),
    (lambda: F.fir_lowpass(FS, 150.0, 170.0), "Nyquist"),
    (lambda: F.iir_lowpass(FS, 100.0, 160.0), "Nyquist"),
    (lambda: F.fir_lowpass(FS, 4.0, 10.0, max_order=1), "max_order"),
    (lambda: F.fir_lowpass(FS, 4.0, 10.0, order=1), "order"),
    (lambda: F.iir_lowpass(FS, 4.0, 10.0, order=1), "order"),
    (lambda: F.moving_average(1), "order"),
    (lambda: F.moving_average(2.5), "order"),
    (lambda: F.iir_lowpass(FS, 4.0, 10.0, family="bessel"), "family"),
    (lambda: F.harmonic_notch(FS, 80.0, bandwidth_hz=0.0), "bandwidth"),
    (lambda: F.harmonic_notch(FS, np.ones(10)).apply(np.ones(20)), "per-sample"),
    (lambda: F.moving_average(5).apply(np.ones((2, 2, 2))), "shape"),
])
def test_bad_arguments_raise(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize("fs", [100.0, 320.0])
def test_thesis_recommended_is_the_tables_iir3_and_ma3(fs):
    gyro_f, acc_f = F.thesis_recommended(fs)
    full = F.thesis_filters(fs)
    f = np.linspace(0.0, fs / 2, 257)
    for mine, ref in ((gyro_f, full["IIR#3"]), (acc_f, full["MA#3"])):
        assert mine.name == ref.name and mine.order == ref.order
        np.testing.assert_allclose(mine.response(f), ref.response(f), rtol=0, atol=1e-12)
    # IIR#3 passes 16 Hz within the 1 dB ripple and stops 24 Hz by 80 dB
    assert 20 * np.log10(abs(gyro_f.response(np.array([16.0]))[0])) > -1.0 - 1e-6
    assert 20 * np.log10(abs(gyro_f.response(np.array([24.0]))[0])) < -80.0 + 1e-6


def test_vibration_band_follows_nyquist():
    assert F.vibration_band(320.0) == (40.0, 150.0) and F.vibration_band(1000.0) == (40.0, 150.0)
    assert F.vibration_band(200.0) == (40.0, 100.0)
    assert F.vibration_band(100.0) == (25.0, 50.0)
    assert F.vibration_band(2000.0 / 7) == (40.0, 142.8)  # 285.714 Hz: the Nyquist edge rounded down
    with pytest.raises(ValueError, match="fs"):
        F.vibration_band(0.0)


def test_vibration_table_default_band_at_100_hz():
    fs = 100.0
    t = np.arange(int(60 * fs)) / fs
    x = 0.2 * np.sin(2 * np.pi * 1.0 * t) + 0.1 * np.cos(2 * np.pi * 35.0 * t)
    tab = F.vibration_table(F.thesis_filters(fs), x, fs)
    assert "residual 25–50 Hz [dB]" in tab.columns
    # IIR#3 (16/24 Hz, 80 dB) removes the 35 Hz line; IIR#5 (36/44 Hz) passes it
    assert tab.loc["IIR#3", "residual 25–50 Hz [dB]"] < -60 < tab.loc["IIR#5", "residual 25–50 Hz [dB]"]
    assert "min atten 25–50 Hz [dB]" in F.summary(F.thesis_filters(fs)).columns


def test_flight_controller_filters():
    fs = 320.0
    fc = F.flight_controller_filters(fs, 70.0)
    assert list(fc) == ["notch bank (tracked)", "notch bank, 4 Hz wide, down to 5 Hz", "light low-pass",
                        "notch bank + light low-pass"]
    f = np.array([2.0, 70.0, 140.0])
    h = np.abs(fc["notch bank + light low-pass"].response(f))
    np.testing.assert_allclose(h, np.abs(fc["notch bank (tracked)"].response(f) * fc["light low-pass"].response(f)))
    assert abs(fc["notch bank (tracked)"].response(np.array([70.0]))[0]) < 1e-3  # a notch on the fundamental
    # the light low-pass: Butterworth, order 3 (20 Hz pass, 20 dB at 60 Hz)
    assert fc["light low-pass"].order == 3
    assert 20 * np.log10(abs(fc["light low-pass"].response(np.array([60.0]))[0])) <= -20 + 1e-6
    assert list(F.flight_controller_filters(fs)) == ["light low-pass"]


def test_flight_controller_filters_at_100_hz():
    fc = F.flight_controller_filters(100.0, 30.0)  # 60 Hz is above Nyquist: the stop edge moves to 45 Hz
    lp = fc["light low-pass"]
    assert lp.info["f_pass"] == 20.0 and lp.info["f_stop"] == 45.0 and lp.info["meets_spec"]
    x = np.random.default_rng(1).standard_normal((4000, 3))
    assert all(np.all(np.isfinite(f.apply(x))) for f in fc.values())


def test_time_varying_notch_equals_a_per_sample_df1_loop():
    # an independent restatement: direct-form-I biquads whose coefficients change at each block's start, the centre
    # taken at the block middle; a track with steps (blocks merge) and a ramp (no two blocks alike)
    fs, n = 320.0, 2400
    t = np.arange(n) / fs
    track = np.where(t < 2.5, 70.0, 90.0) + np.where(t > 5.0, 8.0 * (t - 5.0), 0.0)
    x = np.random.default_rng(4).standard_normal((n, 2))
    flt = F.harmonic_notch(fs, track, harmonics=(1, 2), bandwidth_hz=6.0, update_hz=64.0)
    block = int(round(fs / 64.0))
    y = x.copy()
    for k in (1, 2):
        xin, out = y.copy(), np.empty_like(y)
        x1 = x2 = xin[0]
        y1 = y2 = xin[0]
        for i in range(n):
            s0 = i - i % block
            fc = spectra.alias_frequency(k * track[min(s0 + block // 2, n - 1)], fs)
            if 10.0 <= fc <= 0.499 * fs:
                b, a = signal.iirnotch(fc, fc / 6.0, fs=fs)
                out[i] = b[0] * xin[i] + b[1] * x1 + b[2] * x2 - a[1] * y1 - a[2] * y2
            else:
                out[i] = xin[i]
            x2, x1, y2, y1 = x1, xin[i], y1, out[i]
        y = out
    np.testing.assert_allclose(flt.apply(x), y, atol=1e-10)


def test_notch_coefficients_are_scipys_iirnotch():
    fs, bw = 320.0, 8.0
    fc = np.array([12.0, 55.5, 140.0, np.nan])
    b, a = F._notch_coefficients(fc, bw, fs)
    for i in range(3):
        bs, as_ = signal.iirnotch(fc[i], fc[i] / bw, fs=fs)
        np.testing.assert_allclose(b[i], bs, rtol=0, atol=1e-14)
        np.testing.assert_allclose(a[i], as_, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(b[3], [1, 0, 0])
    np.testing.assert_array_equal(a[3], [1, 0, 0])


# ------------------------------------------------------------------------------------------------ DC gain (issue 14)


def _steady_output_of_constant(flt, fs=FS, seconds=8.0):
    """What the filter makes of a constant 1 after its transient: the independent measure of the gain at 0 Hz."""
    y = flt.apply(np.ones(int(seconds * fs)))
    return float(np.mean(y[-int(fs):]))


def test_dc_gain_is_what_a_constant_comes_out_as():
    designed = F.thesis_filters(FS, unit_dc=False)
    for name, flt in designed.items():
        if name == "Wavelet":
            continue
        assert flt.dc_gain == pytest.approx(_steady_output_of_constant(flt), abs=1e-6), name
    # an even-order elliptic low-pass sits at the bottom of its 1 dB ripple at 0 Hz (closed form: 10^(-1/20))
    for name in ("IIR#2", "IIR#4"):
        assert designed[name].order % 2 == 0
        assert designed[name].dc_gain == pytest.approx(10 ** (-1 / 20), rel=1e-6)
    # an odd-order one at the top (unit gain)
    assert designed["IIR#3"].order % 2 == 1 and designed["IIR#3"].dc_gain == pytest.approx(1.0, abs=1e-9)
    # the equiripple FIRs: anywhere within their ripple; the taps' sum is the DC gain
    for i in range(1, 6):
        b = designed[f"FIR#{i}"].b
        assert designed[f"FIR#{i}"].dc_gain == pytest.approx(float(np.sum(b)), rel=1e-12)
    assert max(abs(designed[f"FIR#{i}"].dc_gain - 1) for i in range(1, 6)) > 0.03  # the artefact the default removes


def test_thesis_filters_default_to_unit_dc_gain_with_the_design_shape():
    designed, unit = F.thesis_filters(FS, unit_dc=False), F.thesis_filters(FS)
    f = np.linspace(0.0, FS / 2, 301)
    for name in designed:
        if name == "Wavelet":
            continue
        assert _steady_output_of_constant(unit[name]) == pytest.approx(1.0, abs=1e-6), name
        g0 = designed[name].dc_gain
        np.testing.assert_allclose(unit[name].response(f), designed[name].response(f) / g0, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(unit[name].group_delay(np.array([2.0, 10.0])),
                                   designed[name].group_delay(np.array([2.0, 10.0])), rtol=1e-9)
    assert unit["IIR#2"].info["dc_gain_designed"] == pytest.approx(10 ** (-1 / 20))
    # scaling up by 1 dB costs 1 dB of stop-band attenuation: the elliptic 80 dB designs reach 79 dB
    assert unit["IIR#2"].info["atten_achieved_db"] == pytest.approx(79.0, abs=1e-3)
    gyro, _ = F.thesis_recommended(FS)
    assert gyro.dc_gain == pytest.approx(1.0, abs=1e-9)


def test_unit_dc_integrated_rate_gives_the_true_angle():
    """What chapter 04 missed: integrated, a DC gain g turns a constant rate's angle into g times the angle."""
    rate, seconds = np.deg2rad(1.0), 60.0
    x = np.full(int(seconds * FS), rate)
    for unit_dc in (False, True):
        fl = F.thesis_filters(FS, unit_dc=unit_dc)
        for name in ("FIR#1", "FIR#3", "IIR#2"):
            angle = np.sum(fl[name].apply(x)) / FS
            expect = rate * seconds - rate * fl[name].group_delay(np.array([0.0]))[0]  # the delay's lag
            g = 1.0 if unit_dc else fl[name].dc_gain
            assert angle == pytest.approx(g * expect, rel=2e-3), (name, unit_dc)


def test_unit_dc_gain_rejects_misuse():
    with pytest.raises(TypeError, match="Filter"):
        F.unit_dc_gain("FIR#1")
    notch = F.harmonic_notch(FS, 80.0)
    assert F.unit_dc_gain(notch) is notch


def test_summary_has_the_design_grid_and_the_0_hz_gain():
    tab = F.summary(F.thesis_filters(FS, unit_dc=False))
    for i, (fp, fst) in enumerate(F.THESIS_EDGES, 1):
        for kind in ("FIR", "IIR"):
            assert tab.loc[f"{kind}#{i}", "pass edge [Hz]"] == fp and tab.loc[f"{kind}#{i}", "stop edge [Hz]"] == fst
    assert tab.loc["IIR#2", "gain 0 Hz [dB]"] == pytest.approx(-1.0, abs=1e-6)
    assert np.isnan(tab.loc["MA#3", "pass edge [Hz]"])
    assert tab.loc["MA#3", "DC gain"] == pytest.approx(1.0)
