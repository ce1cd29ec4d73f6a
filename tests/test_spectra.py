"""imuvib.spectra against closed forms: white-noise density, sinusoid power, aliasing, a tracked engine sweep."""

import numpy as np
import pytest

from imuvib import spectra as S

FS = 320.0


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
