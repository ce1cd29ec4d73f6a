"""Tests of the honest noise fit of issue 13 (imuvib.allan.fit_noise_terms and its tables, exports, planner)
against independent truth: simulations with known parameters, closed forms, Monte Carlo, the real ADIS16405 run."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from imuvib import allan
from imuvib.simulate import flicker_noise
from imuvib.io import LogFormatError, make_log

_HERE = Path(__file__).resolve()
SHARED = Path(os.environ["IMUVIB_SHARED"]) if "IMUVIB_SHARED" in os.environ else next(
    (p / "shared" for p in _HERE.parents[1:4] if (p / "shared" / "data").exists()), _HERE.parents[2] / "shared")
REAL = SHARED / "data" / "adis16405-static" / "adis16405_static_run1_counts.npz"
DEG = math.pi / 180


def _flicker(n, fs, b, rng):
    return flicker_noise(n, fs, b, rng)


def _onchip(seed, n=2**20, white=0.01, b=2e-3, line=(3e-3, 19.0)):
    """The failure of a real part, without real data: white noise through a 10-tap boxcar at 819.2 Hz, every 8th
    sample kept (lag-1 autocorrelation ≈ 0.2, as on the ADIS16405), plus flicker noise of known B and a line."""
    rng = np.random.default_rng(seed)
    fi, k = 819.2, 8
    fs = fi / k
    w = white * math.sqrt(fi) * rng.standard_normal(n * k + 9)
    x = np.convolve(w, np.ones(10) / 10, mode="valid")[: n * k: k]
    x = x + _flicker(n, fs, b, rng) + line[0] * np.sin(2 * np.pi * line[1] * np.arange(n) / fs + 0.3)
    # long-τ white level after the decimation: N² τ0 Σγ(h), γ(0) = σ²/10, γ(±1) = 2σ²/100
    n_eff = white * math.sqrt(fi / fs * (1 / 10 + 2 * 2 / 100))
    return x, fs, n_eff


@pytest.fixture(scope="module")
def onchip_fits():
    out = []
    for seed in (0, 1):
        x, fs, n_eff = _onchip(seed)
        r = allan.allan_deviation(x, fs)
        out.append((r, allan.fit_noise_terms(r), allan.fit_noise_terms(r, confidence=0.997), n_eff))
    return out


def test_onchip_filter_and_line_b_inside_no_spurious_k(onchip_fits):
    # the fit of the previous version (σ² least squares from one sample) gave B = 1.78-1.96x the truth here,
    # with an interval of ±4 % that excluded it
    for r, fit, fit3, n_eff in onchip_fits:
        assert fit.adequate
        assert fit.window[0] > 1.5 / r.fs  # the first, filtered samples are left out
        b = fit3.bias_instability
        assert b.resolved and b.low <= 2e-3 <= b.high
        assert abs(fit.bias_instability.value / 2e-3 - 1) < 0.15
        assert not fit.rate_random_walk.resolved and not fit.rate_ramp.resolved  # no spurious K or R
        assert abs(fit.random_walk.value / n_eff - 1) < 0.03


def test_onchip_fit_from_one_sample_is_flagged(onchip_fits):
    r = onchip_fits[0][0]
    forced = allan.fit_noise_terms(r, tau_min=1 / r.fs)
    assert not forced.adequate and forced.p_value < allan.ADEQUATE_P


def test_five_term_simulation_is_adequate_and_residuals_standardised(onchip_fits):
    rng = np.random.default_rng(4)
    fs, n = 50.0, 2**19
    x = 0.01 * math.sqrt(fs) * rng.standard_normal(n) + _flicker(n, fs, 4.8e-3, rng)
    x += np.cumsum(3.9e-4 / math.sqrt(fs) * rng.standard_normal(n))
    fit = allan.fit_noise_terms(allan.allan_deviation(x, fs))
    assert fit.adequate and fit.p_value >= 0.01
    assert len(fit.residuals) == len(fit.residual_tau)
    assert np.mean(np.abs(fit.residuals) <= 3) >= 0.9
    assert fit.dof < len(fit.residuals) / 3  # neighbouring ADEV points are strongly correlated


def test_terms_never_exceed_data_upper_limit(onchip_fits):
    for r, fit, _, _ in onchip_fits:
        up = allan.upper_limit(r, tau_min=fit.window[0])
        sel = r.tau >= fit.window[0]
        for name, t in fit:
            if t.resolved:
                assert np.all(fit.adev(r.tau[sel], terms=(name,)) <= up[sel]), name
            else:
                assert math.isnan(t.value) and t.high == t.bound > 0


def test_floor_and_plateau_flag():
    rng = np.random.default_rng(2)
    fs, n = 100.0, 2**19
    b = 1e-3
    flat = allan.fit_noise_terms(allan.allan_deviation(_flicker(n, fs, b, rng) + 1e-4 * rng.standard_normal(n), fs))
    assert flat.plateau
    assert flat.floor.tau_range[0] <= n / fs / allan.FLOOR_RATIO
    assert flat.floor.low <= flat.floor.value <= flat.floor.high
    assert flat.floor_ieee == pytest.approx(flat.floor.value / 0.664282, rel=1e-5)
    assert 0.85 < flat.floor.value / (0.664 * b) < 1.05  # the plateau of pure flicker noise is 0.664·B
    white = allan.fit_noise_terms(allan.allan_deviation(rng.standard_normal(2**16), fs))
    assert not white.plateau


# --------------------------------------------------------------------------------------------- extra terms


def _ar1_avar_brute(m, sigma, phi):
    """Allan variance of an AR(1) from its autocovariance by direct double sums (independent of the code)."""
    g = lambda h: sigma**2 * phi ** np.abs(h)  # noqa: E731
    i = np.arange(m)
    var_mean = g(i[:, None] - i[None, :]).sum() / m**2
    cov = g((i + m)[:, None] - i[None, :]).sum() / m**2
    return var_mean - cov


@pytest.mark.parametrize("tau_c", [0.05, 1.0, 30.0])
def test_gauss_markov_avar_exact_ar1(tau_c):
    fs, sigma = 100.0, 0.3
    phi = math.exp(-1 / (fs * tau_c))
    for m in (1, 3, 17, 150):
        got = allan.gauss_markov_avar(m / fs, sigma, tau_c, fs)
        assert got == pytest.approx(_ar1_avar_brute(m, sigma, phi), rel=1e-6)


def test_extra_gauss_markov_recovers_process():
    rng = np.random.default_rng(9)
    fs, n, sigma, tau_c = 50.0, 2**19, 0.02, 20.0
    phi = math.exp(-1 / (fs * tau_c))
    from scipy import signal
    gm = signal.lfilter([math.sqrt(1 - phi**2) * sigma], [1, -phi], rng.standard_normal(n + 5000))[5000:]
    x = 0.01 * math.sqrt(fs) * rng.standard_normal(n) + gm
    r = allan.allan_deviation(x, fs)
    plain = allan.fit_noise_terms(r)
    fit = allan.fit_noise_terms(r, extra_terms=("gauss_markov",))
    assert fit.chi2 <= plain.chi2
    assert fit.adequate
    (e,) = fit.extra
    assert e["kind"] == "gauss_markov"
    assert 0.6 < e["tau_c"] / tau_c < 1.6 and 0.75 < e["sigma"] / sigma < 1.3
    with pytest.raises(ValueError, match="extra_terms"):
        allan.fit_noise_terms(r, extra_terms=("pink",))


def test_sinusoid_avar_closed_form():
    a, f0 = 0.3, 7.3
    x = a * np.sin(2 * np.pi * f0 * np.arange(400_000) / 231.5859 + 0.4)
    r = allan.allan_deviation(x, 231.5859)
    assert np.max(np.abs(np.sqrt(allan.sinusoid_avar(r.tau, a, f0)) - r.adev)) < 0.005 * a


# --------------------------------------------------------------------------------------------- real run


@pytest.fixture(scope="module")
def real_run():
    if not REAL.exists():
        pytest.skip("real ADIS16405 static run not available (../shared/data)")
    d = np.load(REAL)
    x = d["counts"] * np.asarray(d["scale"], float)
    x[:, :3] *= DEG
    x[:, 3:] *= 9.80665
    fs = float(d["fs_hz"])
    r = allan.allan_deviation(x, fs)
    return r, [allan.fit_noise_terms(r, axis=j) for j in range(6)]


def test_real_run_resolved_terms_below_data(real_run):
    r, fits = real_run
    for j, fit in enumerate(fits):
        rc = r.column(j)
        up = allan.upper_limit(rc, tau_min=fit.window[0])
        sel = rc.tau >= fit.window[0]
        for name, t in fit:
            if t.resolved:
                assert np.all(fit.adev(rc.tau[sel], terms=(name,)) <= up[sel]), (j, name)


def test_real_run_goodness_of_fit_and_floor(real_run):
    r, fits = real_run
    T = r.n_samples / r.fs
    for fit in fits:
        assert (not fit.adequate) or np.mean(np.abs(fit.residuals) <= 3) >= 0.9
        assert fit.floor.tau_range[0] <= T / 10
        if fit.bias_instability.resolved:  # B may not run above the measured curve (the old failure)
            assert 0.664282 * fit.bias_instability.value <= fit.floor.high


def test_real_run_arw_matches_half_slope_fit(real_run):
    r, fits = real_run
    for j in range(3):
        rc = r.column(j)
        sel = (rc.tau >= 0.2) & (rc.tau <= 2.0)
        n_half = math.exp(np.mean(np.log(rc.adev[sel] * np.sqrt(rc.tau[sel]))))  # σ = N/√τ, slope fixed at −½
        n = fits[j].random_walk
        assert n.resolved
        assert abs(n.value / n_half - 1) < 0.03, (j, n.value / n_half)  # issue 27: 3 %


def test_real_run_n_resolved_on_every_axis_and_accelerometers_at_the_psd_plateau(real_run):
    # issue 27: the default model selection resolves N on all six axes; on the accelerometers (a 0.53 Hz bench
    # disturbance and coarse counts) within 7 % of the PSD plateau (median of the Welch PSD over 2-8 Hz, √(S/2))
    from scipy import signal

    r, fits = real_run
    d = np.load(REAL)
    x = d["counts"][:, 3:] * np.asarray(d["scale"], float)[3:] * 9.80665
    for j, fit in enumerate(fits):
        assert fit.random_walk.resolved, j
    for j in range(3):
        f, s = signal.welch(x[:, j] - x[:, j].mean(), fs=r.fs, nperseg=4096)
        plateau = math.sqrt(np.median(s[(f >= 2) & (f <= 8)]) / 2)
        assert abs(fits[3 + j].random_walk.value / plateau - 1) < 0.07, (j, fits[3 + j].random_walk.value / plateau)


def test_real_run_no_line_above_the_data_over_the_whole_curve(real_run):
    # B, K and R (the terms that do not fall with τ) stay below the data's upper limit at every τ of the curve
    r, fits = real_run
    for j, fit in enumerate(fits):
        rc = r.column(j)
        up = allan.upper_limit(rc, tau_min=fit.window[0])
        for name in ("bias_instability", "rate_random_walk", "rate_ramp"):
            if getattr(fit, name).resolved:
                assert np.all(fit.adev(rc.tau, terms=(name,)) <= up), (j, name)


# --------------------------------------------------------------------------------------------- planner


@pytest.mark.parametrize("term, alpha", [("random_walk", 0), ("rate_random_walk", -2)])
def test_required_duration_monte_carlo(term, alpha):
    fs, rel = 100.0, 0.05
    value = 0.01
    T = allan.required_duration({term: value}, fs=fs, rel_error=rel, confidence=0.68)[term]
    n = int(round(T * fs))
    # the plan is for the first point (it dominates everywhere; the shortest τ has the most degrees of freedom):
    # check by Monte Carlo that σ(τ0) of logs that long is within ±rel about 68 % of the time
    rng = np.random.default_rng(1)
    true = value * math.sqrt(fs) if term == "random_walk" else value * math.sqrt(0.5 / fs)  # exact at m = 1
    hits = []
    for _ in range(300):
        w = rng.standard_normal(n)
        x = w * value * math.sqrt(fs) if term == "random_walk" else np.cumsum(w * value / math.sqrt(fs))
        s = allan.allan_deviation(x, fs, [1 / fs]).adev[0]
        hits.append(abs(s / true - 1) <= rel)
    assert 0.58 <= np.mean(hits) <= 0.8
    # eq. 4.1 (non-overlapping, independent clusters) at the same length and τ asks for a comparable record
    eq41 = 1 / math.sqrt(2 * (n - 1))
    assert 0.5 * rel < eq41 < 1.5 * rel


def test_required_duration_inf_where_never_dominant_and_errors():
    d = allan.required_duration({"random_walk": 5.8e-4, "bias_instability": 1.8e-4}, fs=100.0)
    assert math.isinf(d["rate_random_walk"]) and math.isinf(d["rate_ramp"])
    assert np.isfinite(d["bias_instability"]) and d["bias_instability"] > d["random_walk"]
    tighter = allan.required_duration({"random_walk": 5.8e-4, "bias_instability": 1.8e-4}, fs=100.0, rel_error=0.1)
    assert tighter["bias_instability"] > d["bias_instability"]
    with pytest.raises(ValueError, match="unknown term"):
        allan.required_duration({"arw": 1.0}, fs=100.0)
    with pytest.raises(TypeError):
        allan.required_duration([1.0], fs=100.0)


# --------------------------------------------------------------------------------------------- exports


def _white_log(n=2**17, fs=100.0, seed=0, gyro_n=2.0 * DEG / 60, acc_n=0.2 / 60, extra=None):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    gyro = gyro_n * math.sqrt(fs) * rng.standard_normal((n, 3))
    acc = acc_n * math.sqrt(fs) * rng.standard_normal((n, 3)) + [0, 0, -9.81]
    if extra is not None:
        gyro, acc = extra(t, gyro, acc, rng)
    return make_log(t, gyro=gyro, acc=acc, fs=fs, sensor="test", source="test", description="white noise")


@pytest.mark.parametrize("fmt, keys", [
    ("kalibr", ("gyroscope_noise_density", "accelerometer_noise_density", "gyroscope_random_walk",
                "accelerometer_random_walk", "update_rate")),
    ("vins", ("gyr_n", "acc_n", "gyr_w", "acc_w")),
    ("orbslam3", ("IMU.NoiseGyro", "IMU.NoiseAcc", "IMU.GyroWalk", "IMU.AccWalk", "IMU.Frequency")),
])
def test_noise_model_yaml_round_trip(fmt, keys):
    an = allan.analyse_log(_white_log())
    text = allan.noise_model(an, format=fmt)
    data = yaml.safe_load(text)
    assert set(keys) <= set(data)
    assert data[keys[0]] == pytest.approx(2.0 * DEG / 60, rel=0.03)
    assert data[keys[1]] == pytest.approx(0.2 / 60, rel=0.03)
    lines = {ln.split(":")[0]: ln for ln in text.splitlines() if not ln.startswith("#")}
    assert "rad/s/sqrt(Hz)" in lines[keys[0]] and "m/s^2/sqrt(Hz)" in lines[keys[1]]
    assert "continuous-time" in lines[keys[0]]
    assert "fitted" in lines[keys[0]] and "upper bound" not in lines[keys[0]]  # the density is a fitted value
    assert "upper bound" in lines[keys[2]]  # white noise only: K is a bound, and says so
    one = yaml.safe_load(allan.noise_model(an, format=fmt, axis="y"))
    assert one[keys[0]] == pytest.approx(an.terms["gyro_y"].random_walk.value, rel=1e-6)
    with pytest.raises(ValueError, match="format"):
        allan.noise_model(an, format="rovio")
    from_terms = yaml.safe_load(allan.noise_model(an.terms, format=fmt, fs=100.0))
    assert from_terms == data or fmt == "kalibr" and from_terms["update_rate"] == data["update_rate"]


def test_kalibr_upper_bound_only_when_written_value_is_one():
    an = allan.analyse_log(_white_log())
    text = allan.kalibr_yaml(an)
    for line in text.splitlines():
        if line.startswith(("gyroscope_noise_density", "accelerometer_noise_density")):
            assert "upper bound" not in line


def _flight_extra(factor):
    def add(t, gyro, acc, rng):
        motion = 0.3 * np.sin(2 * np.pi * 0.2 * t)[:, None]
        line = 0.05 * np.sin(2 * np.pi * 13.0 * t)[:, None]
        k = math.sqrt(factor**2 - 1)
        return (gyro * (1 + 0 * k) + k * gyro[rng.permutation(len(t))] + motion + line,
                acc + k * acc[rng.permutation(len(t))] - k * np.array([0, 0, -9.81]) + motion + line)
    return add


def test_inflight_noise_factor_one_and_injected():
    static = _white_log(seed=1)
    flight = _white_log(seed=2, extra=_flight_extra(1.0))
    flight["rpm"] = 780.0  # the 13 Hz engine line
    f1 = allan.inflight_noise(flight, static)
    assert list(f1.columns[:3]) == ["static_density", "flight_density", "factor"]
    np.testing.assert_allclose(f1["factor"], 1.0, atol=0.1)
    f3 = allan.inflight_noise(_white_log(seed=3, extra=_flight_extra(3.0)), allan.noise_table(static))
    np.testing.assert_allclose(f3["factor"], 3.0, rtol=0.1)
    inflated = yaml.safe_load(allan.noise_model(allan.analyse_log(static), format="kalibr", inflight=f3))
    plain = yaml.safe_load(allan.noise_model(allan.analyse_log(static), format="kalibr"))
    assert inflated["gyroscope_noise_density"] / plain["gyroscope_noise_density"] == pytest.approx(3.0, rel=0.12)


# --------------------------------------------------------------------------------------------- runs, bad input


def test_compare_runs_spread_and_halves():
    runs = [_white_log(n=2**16, seed=s) for s in (1, 2, 3)]

    def warm(t, gyro, acc, rng):  # the first half twice as noisy
        gyro[: len(t) // 2] *= 2
        return gyro, acc
    runs.append(_white_log(n=2**16, seed=4, extra=warm))
    cmp = allan.compare_runs(runs[:3] + [allan.allan_deviation(runs[0][["gyro_x"]].to_numpy(), 100.0)])
    assert set(cmp.per_run.index.get_level_values("run")) == {"run1", "run2", "run3", "run4"}
    sp = cmp.spread.loc[("gyro_x", "N")]
    assert sp["rel std"] < 0.05 and sp["chi2/dof"] < 5
    assert not cmp.halves["changed"].any()
    warmed = allan.compare_runs(runs[2:])
    assert warmed.halves.loc[("run2", "gyro_x"), "changed"]
    assert warmed.halves.loc[("run2", "gyro_x"), "N ratio"] == pytest.approx(0.5, rel=0.1)
    with pytest.raises(ValueError, match="two runs"):
        allan.compare_runs(runs[:1])


@pytest.mark.parametrize("spoil, match", [
    (lambda df: df.iloc[:100], "at least"),
    (lambda df: df.assign(gyro_y=np.where(np.arange(len(df)) == 77, np.nan, df["gyro_y"])), "'gyro_y'.*NaN"),
    (lambda df: df.assign(acc_x=0.5), "'acc_x' is constant"),
])
def test_bad_logs_raise_clear_errors(spoil, match):
    log = spoil(_white_log(n=4096))
    with pytest.raises(LogFormatError, match=match):
        allan.noise_table(log)
    with pytest.raises(LogFormatError, match=match):
        allan.noise_model(log, format="kalibr")


def test_bad_fit_arguments():
    r = allan.allan_deviation(np.random.default_rng(0).standard_normal(32), 100.0)
    with pytest.raises(ValueError, match="too short"):
        allan.fit_noise_terms(r)
    with pytest.raises(TypeError):
        allan.noise_table([1, 2, 3])
