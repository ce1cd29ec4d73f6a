"""imuvib.spectra against closed forms: white-noise density, sinusoid power, aliasing, a tracked engine sweep."""

import numpy as np
import pytest

from imuvib import spectra as S

FS = 320.0


@pytest.mark.parametrize("shape, axis", [((10_000,), 0), ((9_999, 3), 0), ((3, 7_777), 1)])
@pytest.mark.parametrize("nperseg, overlap", [(256, 0.5), (255, 0.75), (1024, 0.0), (100, 0.9)])
@pytest.mark.parametrize("scaling, detrend", [("density", "constant"), ("spectrum", False)])
def test_psd_equals_scipy_welch(shape, axis, nperseg, overlap, scaling, detrend):
    # the bulk Welch of imuvib.spectra against scipy.signal.welch itself (the oracle)
    from scipy import signal

    x = np.random.default_rng(0).standard_normal(shape) + 2.0
    f, P = S.psd(x, 320.0, nperseg=nperseg, overlap=overlap, scaling=scaling, detrend=detrend, axis=axis)
    f2, P2 = signal.welch(x, fs=320.0, window="hann", nperseg=nperseg, noverlap=int(overlap * nperseg),
                          scaling=scaling, detrend=detrend, axis=axis)
    np.testing.assert_array_equal(f, f2)
    assert P.shape == P2.shape
    np.testing.assert_allclose(P, P2, rtol=0, atol=1e-13 * np.max(P2))


def test_psd_white_noise_level_and_defaults():
    rng = np.random.default_rng(0)
    sigma = 0.02
    x = sigma * rng.standard_normal((200_000, 3))
    f, P = S.psd(x, FS)
    assert P.shape == (513, 3) and f[1] - f[0] == pytest.approx(FS / 1024)
    # one-sided density of white noise: 2σ²/fs
    np.testing.assert_allclose(P[1:-1].mean(axis=0), 2 * sigma**2 / FS, rtol=0.02)
    f1, P1 = S.psd(x[:, 1], FS)
    np.testing.assert_allclose(P1, P[:, 1])
    f2, _ = S.psd(x[:500, 0], FS)  # shorter than 1024: one segment of the whole record
    assert f2[1] - f2[0] == pytest.approx(FS / 500)


def test_band_power_of_sinusoid_and_noise():
    t = np.arange(int(100 * FS)) / FS
    a = 0.7
    x = a * np.sin(2 * np.pi * 103.3 * t) + 0.01 * np.random.default_rng(1).standard_normal(t.size)
    assert S.band_power(x, FS, 100.0, 106.0) == pytest.approx(a**2 / 2, rel=0.01)
    # white noise over a band: σ²·(f2 − f1)/(fs/2)
    n = 0.05 * np.random.default_rng(2).standard_normal(t.size)
    assert S.band_power(n, FS, 10.0, 50.0) == pytest.approx(0.05**2 * 40 / 160, rel=0.05)
    assert S.power_ratio_db(0.1 * x, x, FS, 40, 150) == pytest.approx(-20.0, abs=1e-9)
    with pytest.raises(ValueError, match="band"):
        S.band_power(x, FS, 50.0, 200.0)


@pytest.mark.parametrize("f,fs,expected", [
    (335.0, 320.0, 15.0), (335.0, 327.68, 7.32), (100.0, 320.0, 100.0), (200.0, 320.0, 120.0),
    (160.0, 320.0, 160.0), (320.0, 320.0, 0.0), (6700 / 60 * 3, 320.0, 15.0), (4000 / 60 * 5, 320.0, 13.3333333),
])
def test_alias_frequency(f, fs, expected):
    assert float(S.alias_frequency(f, fs)) == pytest.approx(expected, abs=1e-6)
    # the sampled tone is indistinguishable from one at the alias frequency
    n = np.arange(64)
    np.testing.assert_allclose(np.cos(2 * np.pi * f * n / fs), np.cos(2 * np.pi * expected * n / fs), atol=1e-6)


def test_spectrogram_follows_chirp():
    t = np.arange(int(20 * FS)) / FS
    f_inst = 30 + 5 * t  # 30 → 130 Hz
    x = np.sin(2 * np.pi * np.cumsum(f_inst) / FS)
    f, tt, Sx = S.spectrogram(x, FS)
    ridge = f[np.argmax(Sx, axis=0)]
    assert np.max(np.abs(ridge - (30 + 5 * tt))) <= 1.5 * (f[1] - f[0])
    with pytest.raises(ValueError):
        S.spectrogram(np.ones((100, 3)), FS)


def engine(seconds=40.0, seed=0):
    """Engine sweep 80 → 112 Hz (2nd harmonic folds, 3rd folds to ~96 → 16 Hz) plus motion and 16 Hz rocking."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * FS)) / FS
    f0 = 80 + 32 * t / seconds
    ph = 2 * np.pi * np.cumsum(f0) / FS
    amps = (0.2, 0.08, 0.05)
    x = sum(a * np.cos((k + 1) * ph) for k, a in enumerate(amps))
    x = x + 0.5 * np.sin(2 * np.pi * 0.4 * t) + 0.05 * np.sin(2 * np.pi * 16.0 * t) + 0.003 * rng.standard_normal(t.size)
    return t, f0, x, amps


def test_harmonics_tracks_engine_with_aliases():
    t, f0, x, amps = engine()
    h = S.harmonics(x, FS, orders=(1, 2, 3))
    truth = np.interp(h.t, t, f0)
    err = np.abs(h.f0 - truth)
    # (the worst frames are where the 2nd harmonic's alias crosses the fundamental, at 320/3 = 106.7 Hz)
    assert np.median(err) < 0.2 and np.percentile(err, 95) < 0.5 and np.max(err) < 1.5
    np.testing.assert_allclose(h.freq, np.outer(h.f0, [1, 2, 3]))
    assert np.all(h.folded[:, 1]) and np.all(h.folded[:, 2]) and not np.any(h.folded[:, 0])
    np.testing.assert_allclose(h.alias[:, 1], 320 - 2 * h.f0)
    np.testing.assert_allclose(h.alias[:, 2], np.abs(3 * h.f0 - 320))
    inner = slice(3, -3)
    for i, a in enumerate(amps):
        assert np.median(h.amplitude[inner, i]) == pytest.approx(a, rel=0.1)
    # per-sample interpolation
    assert h.per_sample(t.size).shape == t.shape
    assert np.median(np.abs(h.per_sample(t.size) - f0)) < 0.3


def test_harmonics_from_known_rpm():
    t, f0, x, _ = engine()
    h = S.harmonics(x, FS, rpm=60 * f0)
    inner = slice(2, -2)
    np.testing.assert_allclose(h.f0[inner], np.interp(h.t, t, f0)[inner], atol=0.05)
    assert h.source == "rpm"
    h2 = S.harmonics(x, FS, rpm=120 * f0, rpm_ratio=0.5)
    np.testing.assert_allclose(h2.f0, h.f0)
    with pytest.raises(ValueError, match="rpm"):
        S.harmonics(x, FS, rpm=f0[:10])


def test_bad_input():
    with pytest.raises(ValueError, match="fs"):
        S.psd(np.ones(100), -1.0)
    with pytest.raises(ValueError, match="NaN"):
        S.psd(np.array([1.0, np.nan, 2.0]), FS)
    with pytest.raises(ValueError, match="f_range"):
        S.harmonics(np.random.default_rng(0).standard_normal(2000), FS, f_range=(100.0, 300.0))


def test_harmonics_pools_channels():
    # a weak line buried in noise on one channel is tracked when a second channel sees the same source
    rng = np.random.default_rng(4)
    t, f0, x, _ = engine()
    noisy = 0.02 * x + 0.05 * rng.standard_normal(t.size)
    both = np.column_stack([noisy, 1e3 * x])  # units differ by 1000: must not matter
    h = S.harmonics(both, FS)
    assert np.median(np.abs(h.f0 - np.interp(h.t, t, f0))) < 0.2
    assert h.amplitude.shape == (h.t.size, 3, 2)


# ------------------------------------------------------------------------------- engine lines of one record


@pytest.mark.parametrize("fs,n,nperseg", [(320.0, 20_000, 256), (100.0, 2_000, 128), (1000.0, 20_000, 1024),
                                          (100.0, 100, 100)])
def test_frame_layout_frames_and_bounded_count(fs, n, nperseg):
    nps, ov = S.frame_layout(n, fs)
    assert nps == nperseg
    if n > 4 * nps:
        assert ov == 0.75
    _, t, _ = S.spectrogram(np.zeros(n), fs, nperseg=nps, overlap=ov)
    assert t.size >= 1
    # a 40-minute record at 1 kHz stays within max_frames
    nps, ov = S.frame_layout(2_400_000, 1000.0, max_frames=4000)
    hop = nps - int(ov * nps)
    assert (2_400_000 - nps) // hop + 1 <= 4000
    with pytest.raises(ValueError, match="short"):
        S.frame_layout(4, fs)


def test_line_contrast_of_a_tone_matches_closed_form():
    # Hann-windowed density periodogram of a bin-centred tone of amplitude a: a²·N/(3·fs); the background is the
    # median of a white-noise periodogram, (2σ²/fs)·ln 2 (an exponential variable's median)
    rng = np.random.default_rng(5)
    n_seg, a, sigma = 256, 0.1, 0.01
    f_line = 100 * FS / n_seg  # bin 100: 125 Hz
    t = np.arange(int(60 * FS)) / FS
    x = a * np.sin(2 * np.pi * f_line * t) + sigma * rng.standard_normal(t.size)
    h = S.harmonics(x, FS, rpm=np.full(t.size, 60 * f_line), orders=(1,), nperseg=n_seg, overlap=0.75)
    c = S.line_contrast(x, FS, h, nperseg=n_seg, overlap=0.75)
    expected = 10 * np.log10(a**2 * n_seg / (3 * FS) / (2 * sigma**2 / FS * np.log(2)))
    assert np.median(c[:, 0]) == pytest.approx(expected, abs=1.0)
    # pure noise at a position fixed in advance: a few dB only
    h0 = S.harmonics(rng.standard_normal((t.size, 2)), FS, rpm=np.full(t.size, 6000.0), nperseg=n_seg,
                     overlap=0.75)
    c0 = S.line_contrast(rng.standard_normal((t.size, 2)), FS, h0, nperseg=n_seg, overlap=0.75)
    assert np.median(c0) < 6.0
    with pytest.raises(ValueError, match="frames"):
        S.line_contrast(x[:5000], FS, h, nperseg=n_seg, overlap=0.75)


@pytest.mark.parametrize("fs", [100.0, 320.0, 1000.0])
def test_engine_lines_not_found_in_noise(fs):
    rng = np.random.default_rng(int(fs))
    x = rng.standard_normal((int(120 * fs), 6)) * [0.01, 0.01, 0.01, 0.1, 0.1, 0.1]
    x[:, 3:] += 0.5 * np.sin(2 * np.pi * 0.3 * np.arange(x.shape[0]) / fs)[:, None]  # slow motion
    lines = S.engine_lines(x, fs)
    assert lines.source == "tracked" and not lines.detected and lines.threshold_db >= 8.0
    assert lines.running_share < 0.02 and not np.any(lines.present)
    with pytest.raises(ValueError, match="no engine lines"):
        S.line_table(lines, {"x": x})
    # a threshold set below the noise finds 'lines' everywhere: the decision is the threshold's
    assert S.engine_lines(x, fs, threshold_db=0.0).running_share > 0.9


def test_engine_lines_found_where_engine_runs():
    t, f0, x, amps = engine(seconds=60.0)
    x = x.copy()
    off = t < 20.0  # engine off for the first 20 s
    x[off] = 0.5 * np.sin(2 * np.pi * 0.4 * t[off]) + 0.003 * np.random.default_rng(9).standard_normal(off.sum())
    rpm = np.where(off, 0.0, 60 * f0)
    for r in (None, rpm):
        lines = S.engine_lines(x, FS, rpm=r)
        assert lines.detected and lines.source == ("tracked" if r is None else "rpm")
        h = lines.harmonics
        assert np.mean(lines.running[h.t < 18.0]) < 0.1 and np.mean(lines.running[h.t > 22.0]) > 0.95
        assert lines.running_share == pytest.approx(2 / 3, abs=0.05)
        assert np.all(lines.present)
    # an unusable speed record (NaN) falls back to tracking
    bad = rpm.copy()
    bad[5] = np.nan
    assert S.engine_lines(x, FS, rpm=bad).source == "tracked"
    with pytest.raises(ValueError, match="rpm"):
        S.engine_lines(x, FS, rpm=rpm[:10])


def test_line_table_and_pass_band_exposure_of_a_steady_engine():
    # f0 = 110 Hz at 320 Hz: the 2nd harmonic is seen at 100 Hz, the 3rd at 10 Hz (330 − 320)
    rng = np.random.default_rng(3)
    t = np.arange(int(40 * FS)) / FS
    amps = (0.2, 0.05, 0.1)
    x = sum(a * np.cos(2 * np.pi * (k + 1) * 110.0 * t) for k, a in enumerate(amps)) + 0.003 * rng.standard_normal(t.size)
    lines = S.engine_lines(x, FS, rpm=np.full(t.size, 6600.0))
    tab = S.line_table(lines, {"x": x, "10x": 10 * x})
    assert list(tab.index) == ["1×f0", "3×f0", "2×f0"]  # by contrast, i.e. by amplitude here
    assert tab.loc["3×f0", "seen at [Hz]"] == pytest.approx(10.0) and tab.loc["3×f0", "seen as"] == "alias"
    assert tab.loc["1×f0", "seen as"] == "direct" and tab.loc["2×f0", "true [Hz]"] == pytest.approx(220.0)
    for k, a in zip(("1×f0", "2×f0", "3×f0"), amps):  # a sinusoid's power a²/2
        assert tab.loc[k, "band power x"] == pytest.approx(a**2 / 2, rel=0.05)
        assert tab.loc[k, "band power 10x"] == pytest.approx(100 * tab.loc[k, "band power x"])
    exp = S.pass_band_exposure(lines, (6.0, 16.0))
    assert exp.loc["3×f0", "< 16 Hz [%]"] == 100.0 and exp.loc["3×f0", "< 6 Hz [%]"] == 0.0
    assert exp.loc["1×f0", "< 16 Hz [%]"] == 0.0 and exp.loc["2×f0", "< 16 Hz [%]"] == 0.0
    assert exp.loc["3×f0", "< 16 Hz [s]"] == pytest.approx(40.0, abs=1.5)


def test_visible_keeps_present_orders_where_running():
    t, f0, x, _ = engine(seconds=40.0)
    x = x.copy()
    x[t < 15.0] = 0.003 * np.random.default_rng(2).standard_normal(int((t < 15.0).sum()))
    lines = S.engine_lines(x, FS, rpm=60 * f0)
    v = lines.visible()
    assert v.orders.tolist() == lines.harmonics.orders[lines.present].tolist()
    assert np.all(np.isnan(v.alias[~lines.running])) and np.all(np.isfinite(v.alias[lines.running]))
    np.testing.assert_allclose(v.alias[lines.running], lines.harmonics.alias[lines.running][:, lines.present])
    assert not np.any(v.folded[~lines.running])


def test_coinciding_aliases_are_not_claimed_as_lines():
    # at 100 Hz a 40 Hz engine's 2nd (80 Hz) and 3rd (120 Hz) harmonics both appear at 20 Hz; only the first two
    # orders exist here, so the 3rd must not be reported present from the 2nd's line
    fs = 100.0
    t = np.arange(int(120 * fs)) / fs
    f0 = np.where(t < 60, 40.0, 36.0)  # at 36 Hz they separate: 2nd at 28 Hz, 3rd at 8 Hz
    ph = 2 * np.pi * np.cumsum(f0) / fs
    x = 0.2 * np.cos(ph) + 0.1 * np.cos(2 * ph) + 0.003 * np.random.default_rng(1).standard_normal(t.size)
    lines = S.engine_lines(x, fs, rpm=60 * f0)
    assert lines.present.tolist() == [True, True, False]
    h = lines.harmonics
    cruise = (h.t > 5) & (h.t < 55)  # 2nd and 3rd on top of each other: the line is credited to the 2nd
    assert np.all(lines.distinct[cruise, :2]) and not np.any(lines.distinct[cruise, 2])
    tab = S.line_table(lines, {"x": x})
    assert tab.loc["2×f0", "band power x"] == pytest.approx(0.1**2 / 2, rel=0.1)
    assert tab.loc["3×f0", "band power x"] < 0.01 * 0.1**2 / 2
    assert tab.index[-1] == "3×f0"


def test_line_power_takes_the_frames_of_engine_lines():
    # at 100 Hz engine_lines picks its own frame layout; line_power must use it, and equals a direct sum
    fs = 100.0
    t = np.arange(int(60 * fs)) / fs
    x = 0.2 * np.sin(2 * np.pi * 31.0 * t) + 0.01 * np.random.default_rng(3).standard_normal(t.size)
    lines = S.engine_lines(x, fs, rpm=np.full(t.size, 31.0 * 60))
    assert lines.detected
    p = S.line_power(x, fs, lines)
    assert p == S.line_power(x, fs, lines.harmonics, nperseg=lines.nperseg, overlap=lines.overlap)
    # most of the sinusoid's power (0.02) is within ±2 Hz of its line (1st harmonic; 2nd and 3rd alias elsewhere)
    assert 0.8 * 0.02 < p < 1.3 * 0.02


def test_engine_lines_say_why_no_search_runs_below_the_search_floor():
    # at 50 Hz the fundamental's search range (30 Hz and up) lies above Nyquist: nothing is tracked, and it says so
    fs = 50.0
    x = np.random.default_rng(4).standard_normal((3000, 3))
    lines = S.engine_lines(x, fs)
    assert not lines.detected and lines.source == "none" and not lines.running.any()
    assert "Nyquist frequency (25 Hz)" in lines.note and "30 Hz" in lines.note
    assert np.isnan(lines.harmonics.f0).all() and lines.harmonics.t.size == lines.contrast_db.shape[0]
    assert lines.visible().orders.size == 0
    # with a motor speed the lines are placed (as aliases) and judged as usual
    t = np.arange(3000) / fs
    y = x + 3.0 * np.sin(2 * np.pi * (fs - 8.0) * t)[:, None]  # a 42 Hz motor line, seen at 8 Hz
    placed = S.engine_lines(y, fs, rpm=np.full(3000, 60 * (fs - 8.0)))
    assert placed.note == "" and placed.source == "rpm"
