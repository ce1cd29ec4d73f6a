"""Tests of imuvib.allan against independent truth: allantools as an oracle, closed forms, simulations."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from imuvib import allan

allantools = pytest.importorskip("allantools")

FS = 231.5859


def _drifty(n, seed=0, k=1):
    """White + rate random walk + ramp + bias + coarse quantization: a hard case for rounding."""
    rng = np.random.default_rng(seed)
    x = (0.01 * np.sqrt(FS) * rng.standard_normal((n, k)) + np.cumsum(2e-4 * rng.standard_normal((n, k)), axis=0)
         + 1e-6 * np.arange(n)[:, None] + 3.0)
    return np.round(x / 1e-3) * 1e-3


# --------------------------------------------------------------------------------------------- oracle


@pytest.mark.parametrize("taus", [None, "octave"])
def test_matches_allantools_oadev(taus):
    x = _drifty(200_000, k=2)
    r = allan.allan_deviation(x, FS, taus)
    for j in range(2):
        t, ad, _, ns = allantools.oadev(x[:, j], rate=FS, data_type="freq", taus=r.tau)
        np.testing.assert_allclose(t, r.tau, rtol=1e-12)
        np.testing.assert_allclose(r.adev[:, j], ad, rtol=1e-9, atol=0)
        np.testing.assert_array_equal(r.n, ns)


def test_default_grid_documented():
    r = allan.allan_deviation(np.random.default_rng(1).standard_normal(100_000), 100.0)
    assert len(r.m) == allan.DEFAULT_NUM_TAUS
    assert r.m[0] == 1 and r.m[-1] == 100_000 // allan.STOP_RATIO
    assert np.all(np.diff(r.m) > 0)
    np.testing.assert_allclose(r.tau, r.m / 100.0)
    np.testing.assert_allclose(r.error, 1 / np.sqrt(2 * (100_000 / r.m - 1)))  # thesis eq. 4.1


def test_explicit_taus_rounded_and_matching():
    x = _drifty(50_000, seed=3)[:, 0]
    taus = np.array([0.01, 0.0101, 0.5, 1.0, 7.3, 50.0])
    r = allan.allan_deviation(x, FS, taus)
    np.testing.assert_array_equal(r.m, np.unique(np.round(taus * FS).astype(int)))
    _, ad, _, _ = allantools.oadev(x, rate=FS, data_type="freq", taus=r.tau)
    np.testing.assert_allclose(r.adev, ad, rtol=1e-9)


def test_all_grid_fft_route_matches_allantools():
    x = _drifty(12_000, seed=5)[:, 0]
    r = allan.allan_deviation(x, FS, "all")
    assert len(r.m) > allan.DIRECT_MAX_TAUS  # the FFT route
    assert np.array_equal(r.m, np.arange(1, 12_000 // 4 + 1))
    _, ad, _, _ = allantools.oadev(x, rate=FS, data_type="freq", taus=r.tau)
    np.testing.assert_allclose(r.adev, ad, rtol=1e-9)


@pytest.mark.parametrize("kind", ["ramp", "sine", "rrw"])
def test_fft_route_on_drifting_signals(kind):
    rng = np.random.default_rng(7)
    n = 40_000
    t = np.arange(n) / FS
    x = 0.01 * rng.standard_normal(n)
    if kind == "ramp":
        x += 0.05 * t
    elif kind == "sine":
        x += 0.5 * np.sin(2 * np.pi * 1.0 * t)
    else:
        x += np.cumsum(0.01 * rng.standard_normal(n))
    th = allan._integrate(x)
    ms = np.arange(1, n // 4 + 1)
    fast = allan._sums_fft(th, ms, x)
    pick = np.unique(np.concatenate([np.arange(1, 60), ms[::97]]))
    _, ad, _, _ = allantools.oadev(x, rate=FS, data_type="freq", taus=pick / FS)
    got = np.sqrt(fast[pick - 1] / (2.0 * pick**2 * (n + 1 - 2 * pick)))
    np.testing.assert_allclose(got, ad, rtol=1e-9)


def test_non_overlapping_matches_allantools_adev():
    x = _drifty(100_000, seed=2)[:, 0]
    r = allan.allan_deviation(x, FS, overlapping=False)
    _, ad, _, ns = allantools.adev(x, rate=FS, data_type="freq", taus=r.tau)
    np.testing.assert_allclose(r.adev, ad, rtol=1e-9)
    np.testing.assert_array_equal(r.n, ns)


# --------------------------------------------------------------------------------------------- closed forms


def test_white_noise_follows_n_over_sqrt_tau():
    n_dens = 0.01
    x = n_dens * math.sqrt(FS) * np.random.default_rng(11).standard_normal(2**19)
    r = allan.allan_deviation(x, FS)
    theory = n_dens / np.sqrt(r.tau)
    assert np.all(r.alpha[r.tau < 50] == 0)  # identified as white rate noise
    r3 = allan.allan_deviation(x, FS, confidence=0.997)
    inside3 = (r3.ci_low <= theory) & (theory <= r3.ci_high)
    assert inside3.mean() >= 0.95
    inside1 = (r.ci_low <= theory) & (theory <= r.ci_high)
    assert 0.4 <= inside1.mean() <= 0.97  # 68 % intervals, strongly correlated points
    short = r.tau <= 1.0
    assert np.max(np.abs(r.adev[short] / theory[short] - 1)) < 0.02
    fit = allan.fit_noise_terms(r, confidence=0.997)
    assert fit.random_walk.resolved
    assert fit.random_walk.low <= n_dens <= fit.random_walk.high
    assert abs(fit.random_walk.value / n_dens - 1) < 0.01
    assert fit.random_walk.high / fit.random_walk.low < 1.04  # 99.7 %, with the scatter between passing windows


def test_sinusoid_closed_form():
    a, f0 = 0.3, 7.3
    t = np.arange(400_000) / FS
    x = a * np.sin(2 * np.pi * f0 * t + 0.4)
    r = allan.allan_deviation(x, FS)
    u = np.pi * f0 * r.tau
    closed = a * np.sin(u) ** 2 / u
    assert np.max(np.abs(r.adev - closed)) < 0.005 * a
    fine = allan.allan_deviation(x, FS, np.arange(0.3, 0.45, 0.0005) / f0)
    k = np.argmax(fine.adev)
    assert abs(fine.adev[k] / (0.7246 * a) - 1) < 0.005
    assert abs(fine.tau[k] * f0 / 0.371 - 1) < 0.03


def test_quantization_and_ramp_closed_forms():
    n, fs = 100_000, 100.0
    q = 0.002
    e = q * np.random.default_rng(4).standard_normal(n + 1)
    r = allan.allan_deviation(np.diff(e) * fs, fs, "octave")
    np.testing.assert_allclose(r.adev, np.sqrt(3) * q / r.tau, rtol=0.05)
    ramp = 1e-3 * np.arange(n) / fs
    r = allan.allan_deviation(ramp, fs, "octave")
    np.testing.assert_allclose(r.adev, 1e-3 * r.tau / np.sqrt(2), rtol=1e-9)


# --------------------------------------------------------------------------------------------- EDF, CI, noise ID


@pytest.mark.parametrize("alpha", [2, 1, 0, -1, -2])
def test_edf_matches_sp1065_table5(alpha):
    from allantools import ci

    n = 10_000
    for m in [2, 7, 50, 400, 2500]:
        ours = allan.edf_overlapping(alpha, m, n)
        ref = ci.edf_simple(n + 1, m, alpha)
        assert ours == pytest.approx(ref, rel=1e-12)
        lo, hi = allan.chi2_interval(1.0, ours)
        rlo, rhi = ci.confidence_interval(1.0, ref)
        assert (lo, hi) == pytest.approx((rlo, rhi), rel=1e-10)


def test_edf_anchor_white_fm_thesis_geometry():
    # Greenhall EDF for white FM, N = 1.08 M at 231.5859 Hz: 6980 at 1 s, 67.7 at 100 s (research notes, §4)
    n = 1_080_000
    assert allan.edf_overlapping(0, round(1 * FS), n) == pytest.approx(6980, rel=0.02)
    assert allan.edf_overlapping(0, round(100 * FS), n) == pytest.approx(67.7, rel=0.05)


def test_noise_identification():
    rng = np.random.default_rng(8)
    n = 2**17
    m = np.array([1, 4, 16, 64, 256])
    cases = {2: np.diff(rng.standard_normal(n + 1)), 0: rng.standard_normal(n), -2: np.cumsum(rng.standard_normal(n))}
    w = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n)
    s = np.zeros_like(f)
    s[1:] = f[1:] ** -0.5
    cases[-1] = np.fft.irfft(w * s, n)
    for alpha, x in cases.items():
        got = allan.noise_id(allan._integrate(x), m)
        assert np.mean(got == alpha) >= 0.8, (alpha, got)


# --------------------------------------------------------------------------------------------- 5-term fit

TRUTH = dict(quantization=2.6e-3, random_walk=1e-2, bias_instability=4.8e-3, rate_random_walk=3.9e-4,
             rate_ramp=9.1e-6)


def _five_terms(seed, n=2**19, fs=50.0, truth=TRUTH):
    """Independent generator: white angle noise differenced (Q), white rate (N), flicker by FFT shaping of a 4×
    longer record, middle part (B: one-sided PSD B²/(πf)), integrated white noise (K), a ramp (R)."""
    rng = np.random.default_rng(seed)
    x = np.diff(truth["quantization"] * rng.standard_normal(n + 1)) * fs
    x += truth["random_walk"] * math.sqrt(fs) * rng.standard_normal(n)
    big = 4 * n
    spec = np.fft.rfft(rng.standard_normal(big))
    f = np.fft.rfftfreq(big, 1 / fs)
    shape = np.zeros_like(f)
    shape[1:] = np.sqrt(truth["bias_instability"] ** 2 / (np.pi * f[1:]) / (2 / fs))
    x += np.fft.irfft(spec * shape, big)[(big - n) // 2:(big - n) // 2 + n]
    x += np.cumsum(truth["rate_random_walk"] / math.sqrt(fs) * rng.standard_normal(n))
    x += truth["rate_ramp"] * np.arange(n) / fs
    return x, fs


@pytest.fixture(scope="module")
def five_term_fits():
    out = []
    for seed in (0, 1, 2, 3):
        x, fs = _five_terms(seed)
        r = allan.allan_deviation(x, fs)
        out.append((allan.fit_noise_terms(r), allan.fit_noise_terms(r, confidence=0.997)))
    return out


def test_fit_recovers_known_terms(five_term_fits):
    for fit68, fit3 in five_term_fits:
        for name, true in TRUTH.items():
            term = getattr(fit3, name)
            assert term.low <= true <= term.high, (name, term, true)
        for name in ("quantization", "random_walk", "bias_instability"):
            assert getattr(fit68, name).resolved
        assert not fit68.rate_ramp.resolved  # 2.9 h cannot resolve this ramp: only an upper bound
        assert math.isnan(fit68.rate_ramp.value) and fit68.rate_ramp.high > 0


def test_fit_intervals_are_honest(five_term_fits):
    hits = [getattr(f68, k).low <= v <= getattr(f68, k).high for f68, _ in five_term_fits for k, v in TRUTH.items()]
    assert 0.45 <= np.mean(hits) <= 1.0
    widths = [getattr(f68, "random_walk").high / getattr(f68, "random_walk").low - 1 for f68, _ in five_term_fits]
    # N is pinned down to a few per cent, not a vacuous interval (wider than the old fit by the scatter between
    # the windows that pass, on purpose: issue 13)
    assert max(widths) < 0.10


def test_fit_unresolved_term_is_nan_or_bound():
    x = 0.01 * math.sqrt(100.0) * np.random.default_rng(3).standard_normal(2**18)
    fit = allan.fit_noise_terms(allan.allan_deviation(x, 100.0))
    for name in ("quantization", "bias_instability", "rate_random_walk", "rate_ramp"):
        t = getattr(fit, name)
        assert not t.resolved and math.isnan(t.value) and t.low == 0 and t.high > 0
    assert fit.random_walk.tau_range[0] == pytest.approx(0.01) and fit.random_walk.tau_range[1] > 100


def test_fit_column_selection():
    x, fs = _five_terms(5, n=2**17)
    y = 0.01 * math.sqrt(fs) * np.random.default_rng(0).standard_normal(len(x))
    r = allan.allan_deviation(np.column_stack([x, y]), fs)
    f1 = allan.fit_noise_terms(r, axis=1)
    assert f1.random_walk.low <= 0.01 <= f1.random_walk.high
    with pytest.raises(IndexError):
        allan.fit_noise_terms(r, axis=2)
    with pytest.raises(TypeError):
        allan.fit_noise_terms(r.adev)


# --------------------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("bad, match", [
    (lambda x: np.where(np.arange(len(x)) == 500, np.nan, x), "NaN"),
    (lambda x: np.where(np.arange(len(x)) == 7, np.inf, x), "NaN/inf"),
    (lambda x: x[:10], "at least"),
    (lambda x: np.full_like(x, 0.3), "constant"),
    (lambda x: x.reshape(10, 10, 10), "shape"),
    (lambda x: np.column_stack([x, x]).T, "transpose"),
    (lambda x: np.column_stack([x, np.ones_like(x)]), "constant"),
    (lambda x: np.array(["a"] * len(x)), "numeric"),
])
def test_bad_input_raises(bad, match):
    x = np.random.default_rng(0).standard_normal(1000)
    with pytest.raises(ValueError, match=match):
        allan.allan_deviation(bad(x), 100.0)


def test_bad_parameters_raise():
    x = np.random.default_rng(0).standard_normal(1000)
    for fs in (0, -1, np.nan, "fast"):
        with pytest.raises(ValueError, match="fs"):
            allan.allan_deviation(x, fs)
    with pytest.raises(ValueError, match="taus"):
        allan.allan_deviation(x, 100.0, "decade")
    with pytest.raises(ValueError, match="outside"):
        allan.allan_deviation(x, 100.0, [0.1, 6.0])  # 600 samples: fewer than two terms
    with pytest.raises(ValueError, match="outside"):
        allan.allan_deviation(x, 100.0, [0.001])


# --------------------------------------------------------------------------------------------- tables


def _static_log(n=2**18, fs=100.0):
    rng = np.random.default_rng(21)
    t = np.arange(n) / fs
    gyro_n = np.deg2rad(2.0) / 60  # 2 °/√h in rad/√s
    acc_n = 0.2 / 60  # 0.2 m/s/√h in m/s²/√Hz
    gyro = gyro_n * math.sqrt(fs) * rng.standard_normal((n, 3))
    acc = acc_n * math.sqrt(fs) * rng.standard_normal((n, 3)) + [0, 0, -9.81]
    df = pd.DataFrame(np.column_stack([gyro, acc]), columns=["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"],
                      index=pd.Index(t, name="t"))
    df.attrs.update(fs=fs, sensor="test", source="test", description="white noise")
    return df


def test_noise_table_display_units():
    log = _static_log()
    tab = allan.noise_table(log)
    assert list(tab.index) == ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"]
    for axis, true in [("gyro_x", 2.0), ("gyro_y", 2.0), ("acc_z", 0.2)]:
        row = tab.loc[axis]
        assert row["N low"] <= true * 1.002 and row["N high"] >= true * 0.998
        assert abs(row["N"] / true - 1) < 0.01
    assert "°/√h" in tab.loc["gyro_x", "units"] and "m/s/√h" in tab.loc["acc_x", "units"]
    np.testing.assert_allclose(tab["B (min/0.664)"], tab["B (ADEV min)"] / 0.664282, rtol=1e-5)
    assert tab["K"].isna().all()  # white noise only: no rate random walk claimed


def test_kalibr_yaml_continuous_units():
    log = _static_log()
    text = allan.kalibr_yaml(log)
    vals = {}
    for line in text.splitlines():
        if line and not line.startswith("#") and ":" in line:
            k, v = line.split(":", 1)
            vals[k.strip()] = v.split("#")[0].strip()
    assert float(vals["gyroscope_noise_density"]) == pytest.approx(np.deg2rad(2.0) / 60, rel=0.02)
    assert float(vals["accelerometer_noise_density"]) == pytest.approx(0.2 / 60, rel=0.02)
    assert float(vals["update_rate"]) == pytest.approx(100.0)
    for key in ("accelerometer_random_walk", "gyroscope_random_walk"):
        assert float(vals[key]) > 0
    assert "upper bound" in text


# --------------------------------------------------------------------------------------------- real data (optional)

_SHARED = Path(os.environ["IMUVIB_SHARED"]) if "IMUVIB_SHARED" in os.environ else next(
    (p / "shared" for p in Path(__file__).resolve().parents[1:4] if (p / "shared" / "data").exists()),
    Path(__file__).resolve().parents[2] / "shared")  # a worktree sits one level deeper than the main checkout
REAL = _SHARED / "data" / "adis16405-static" / "adis16405_static_run1_counts.npz"


@pytest.mark.skipif(not REAL.exists(), reason="real ADIS16405 static log not available")
def test_real_adis16405_log_matches_allantools():
    d = np.load(REAL)
    x = d["counts"][:, 0] * np.deg2rad(float(d["scale"][0]))
    fs = float(d["fs_hz"])
    r = allan.allan_deviation(x, fs)
    _, ad, _, _ = allantools.oadev(x, rate=fs, data_type="freq", taus=r.tau)
    np.testing.assert_allclose(r.adev, ad, rtol=1e-9)
    fit = allan.fit_noise_terms(r)
    arw = fit.random_walk.value * np.rad2deg(1) * 60
    assert 0.5 < arw < 10  # ADIS16405 datasheet ARW 2 °/√h
