"""The simulator's calibration against the thesis's numbers, checked by independent estimates."""

import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

import imuvib.data as data
from imuvib import simulate
from imuvib.io import ACC, GYRO, REF


@pytest.fixture(scope="module")
def static():
    return data.load("static")


def _welch(x, fs):
    return signal.welch(x - x.mean(), fs=fs, nperseg=8192, detrend=False)


@pytest.mark.parametrize("axis", GYRO + ACC)
def test_static_white_noise_density_matches_thesis_random_walk(static, axis):
    # below the on-chip filter's roll-off (|H|² > 0.99 under 8 Hz) the one-sided PSD of white rate noise N is 2N²
    # (flicker < 1 % above 3 Hz; LSB quantization adds LSB²/(6 fs), included)
    fs = static.attrs["fs"]
    f, p = _welch(static[axis].to_numpy(), fs)
    band = (f > 3) & (f < 8)
    kind = "gyro" if axis.startswith("gyro") else "acc"
    table = simulate.THESIS_TABLE_4_2 if kind == "gyro" else simulate.THESIS_TABLE_4_1
    n_true = table[axis]["random_walk"] * simulate.TO_SI[kind]["random_walk"]
    lsb = np.deg2rad(0.05) if kind == "gyro" else 0.00333 * 9.80665
    n_est = np.sqrt((p[band].mean() - lsb**2 / (6 * fs)) / 2)
    assert n_est == pytest.approx(n_true, rel=0.04)


def _pick_lags(fs, fi=819.2, n=20000):
    idx = np.floor(np.arange(n) * fi / fs).astype(int)
    return np.diff(idx)


@pytest.mark.parametrize("axis", GYRO + ACC)
def test_static_per_sample_noise_and_correlation_follow_the_onchip_filter(static, axis):
    # white noise at 819.2 Hz through two cascaded 4-tap moving averages (kernel 1 2 3 4 3 2 1 / 16), read at
    # 231.5859 Hz: per-sample std N·√819.2·√(Σh²), Σh² = 44/256; lag-1 correlation = mean over the actual
    # internal lags d between reads of Σh_k h_(k+d) / Σh²
    fs = static.attrs["fs"]
    x = static[axis].to_numpy()
    k = int(fs)
    slow = np.convolve(x, np.ones(k) / k, mode="same")
    resid = (x - slow)[k:-k]
    kind = "gyro" if axis.startswith("gyro") else "acc"
    table = simulate.THESIS_TABLE_4_2 if kind == "gyro" else simulate.THESIS_TABLE_4_1
    n_true = table[axis]["random_walk"] * simulate.TO_SI[kind]["random_walk"]
    lsb = np.deg2rad(0.05) if kind == "gyro" else 0.00333 * 9.80665
    expect = np.sqrt((n_true * np.sqrt(819.2)) ** 2 * 44 / 256 + lsb**2 / 12)
    assert resid.std() == pytest.approx(expect, rel=0.03)
    h = np.array([1, 2, 3, 4, 3, 2, 1]) / 16
    ac = {d: np.sum(h[:len(h) - d] * h[d:]) / np.sum(h * h) if d < len(h) else 0.0 for d in range(10)}
    rho = np.mean([ac[d] for d in _pick_lags(fs)]) * (expect**2 - lsb**2 / 12) / expect**2
    r1 = np.corrcoef(resid[:-1], resid[1:])[0, 1]
    assert r1 == pytest.approx(rho, abs=0.03)


def test_static_accelerometers_per_sample_near_datasheet_not_thesis_q(static):
    # datasheet output noise 9 mg rms (no filtering, 819.2 Hz); the thesis's Q taken literally would give 40-100 mg
    fs = static.attrs["fs"]
    for axis in ACC:
        x = static[axis].to_numpy()
        s = np.std(np.diff(x)) / np.sqrt(2) / 9.80665 * 1e3  # mg; differences remove the slow terms
        implied = simulate.per_sample_noise(simulate.thesis_noise_si()[axis], fs) / 9.80665 * 1e3
        assert s < 2 * 9.0 < implied / 2


def test_sens_avg_kernel_is_the_emulators_filter():
    from imuvib import emulator
    impulse = np.zeros((40, 12), np.int64)
    impulse[20, 1:7] = 16 * 1000
    out = emulator.bartlett_filter(impulse, simulate.SENS_AVG_TAPS)[:, 1]
    np.testing.assert_allclose(out[20:27], simulate.sens_avg_kernel() * 16 * 1000, atol=0.5)


def test_static_is_quantized_to_adis_lsb_and_warms_up(static):
    from imuvib import adis16405 as adis
    counts = static["gyro_x"].to_numpy() / adis.GYRO_LSB
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    counts = static["acc_z"].to_numpy() / adis.ACC_LSB
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    rise = static["temp"].iloc[-5000:].mean() - static["temp"].iloc[:5000].mean()
    assert 1.2 < rise < 1.8
    assert static.attrs["fs"] == 231.5859
    assert abs(static.index[-1] - 1.3 * 3600) < 1.0
    # gravity on −z: the mean specific force is about (0, 0, −g), plus the bias
    assert static["acc_z"].mean() - static.attrs["truth"]["acc_z"]["bias"] == pytest.approx(-9.811, abs=0.02)


@pytest.mark.parametrize("name", ["bellanca_high_rpm", "bellanca_varying"])
def test_bellanca_fundamental_sits_at_its_rpm(name):
    log = data.load(name)
    fs = log.attrs["fs"]
    # the strongest line of acc_z in a 2 s window around the rpm's maximum lies at rpm/60 (resolution 0.5 Hz)
    i = int(np.argmax(log["rpm"].to_numpy()))
    w = slice(max(0, i - int(fs)), min(len(log), i + int(fs)))
    x = log["acc_z"].to_numpy()[w]
    f, p = signal.periodogram(x - x.mean(), fs=fs, window="hann", nfft=4 * len(x))
    f_peak = f[np.argmax(p)]
    assert f_peak == pytest.approx(log["rpm"].to_numpy()[w].mean() / 60, abs=0.6)


def test_bellanca_rocks_at_16_hz_in_gyro_y():
    log = data.load("bellanca_high_rpm")
    f, p = signal.welch(log["gyro_y"].to_numpy(), fs=log.attrs["fs"], nperseg=2048)
    low = (f > 5) & (f < 40)
    assert f[low][np.argmax(p[low])] == pytest.approx(16.0, abs=0.5)


@pytest.mark.parametrize("name", ["rotip_still", "rotip_vibration"])
def test_rotip_accelerometer_tilt_matches_reference_at_rest(name):
    log = data.load(name)
    ref_rate = np.abs(np.gradient(log[REF].to_numpy(), axis=0)).max(axis=1) * log.attrs["fs"]
    rest = np.flatnonzero(ref_rate < 1e-6)
    f = log[ACC].to_numpy() - log.attrs["truth"]["acc_bias"]
    # the tilt of the mean specific force over each rest (white noise and vibration average out; the slow noise
    # terms of Table 4.1 leave a few hundredths of a degree) is the table's angle
    segments = np.split(rest, np.flatnonzero(np.diff(rest) > 1) + 1)
    assert len(segments) == 7
    for seg in segments:
        fx, fy, fz = f[seg].mean(axis=0)
        assert np.arctan2(-fy, -fz) == pytest.approx(log["ref_roll"].to_numpy()[seg].mean(), abs=np.deg2rad(0.15))  # bias instability and rate random walk
        assert np.arctan2(fx, np.hypot(fy, fz)) == pytest.approx(log["ref_pitch"].to_numpy()[seg].mean(), abs=np.deg2rad(0.15))  # bias instability and rate random walk
    assert np.rad2deg(log["ref_roll"].max()) == pytest.approx(40, abs=0.01)
    assert np.rad2deg(log["ref_pitch"].max()) == pytest.approx(20, abs=0.01)
    assert np.rad2deg(log["ref_yaw"].max()) == pytest.approx(60, abs=0.01)


def test_rotip_rate_is_10_deg_per_s():
    log = data.load("rotip_still")
    rate = np.gradient(log["ref_roll"].to_numpy()) * log.attrs["fs"]
    assert np.rad2deg(np.abs(rate).max()) == pytest.approx(10.0, rel=0.02)


def test_flight_rest_shows_gyro_bias_and_length():
    log = data.load("flight")
    assert log.attrs["fs"] == 100.0
    assert log.index[-1] + 0.01 == pytest.approx(2183.54, abs=0.011)
    bias = np.array(log.attrs["truth"]["gyro_bias"])
    rest = log.loc[:140.0, GYRO].to_numpy().mean(axis=0)  # engine running, aircraft still
    # plus the Earth rate (≤ 0.004 °/s) and the noise: the flicker term (B = 20 °/h) wanders by about
    # B·√(ln(fs·T)/π) ≈ 0.01 °/s, so allow 3σ
    assert np.rad2deg(rest) == pytest.approx(np.rad2deg(bias), abs=0.035)
    assert np.argmax(np.abs(rest)) == 0  # the large x bias dominates


@pytest.mark.parametrize("name", data.NAMES)
def test_every_data_set_loads_with_documented_columns(name):
    log = data.load(name)
    assert list(log.columns[:6]) == GYRO + ACC
    assert log.index.name == "t" and np.all(np.diff(log.index) > 0)
    assert log.attrs["fs"] > 0 and log.attrs["dataset"] == name
    assert all(log.attrs[k] for k in ("sensor", "source", "description"))
    has_ref = name.startswith("rotip") or name == "flight"
    assert all(c in log.columns for c in REF) == has_ref
    assert data.path(name).exists()


def test_generation_is_deterministic():
    a, b = simulate.generate("bellanca_high_rpm"), simulate.generate("bellanca_high_rpm")
    np.testing.assert_array_equal(a.to_numpy(), b.to_numpy())


def test_cli_writes_byte_identical_files(tmp_path):
    out = []
    for k in range(2):
        d = tmp_path / str(k)
        subprocess.run([sys.executable, "-m", "imuvib.simulate", "bellanca_high_rpm", "motor_pad", "--out", str(d)],
                       check=True, capture_output=True)
        out.append([(d / f"{n}.csv").read_bytes() for n in ("bellanca_high_rpm", "motor_pad")])
    assert out[0] == out[1]


def test_unknown_data_set_is_a_clear_error():
    with pytest.raises(KeyError, match="unknown data set 'nope'"):
        data.path("nope")


# ------------------------------------------------------------------------ the vibration rigs as the thesis describes them


def test_rotip_motor_is_the_pads_motor_and_the_mount_shifts_the_spectrum():
    """Thesis 4.2: the same motor (40-110 Hz) on the table; the mount moved the harmonics to about 75-150 Hz."""
    from imuvib import simulate

    pad, rot = data.load("motor_pad"), data.load("rotip_vibration")
    f_pad = pad["rpm"].to_numpy()[pad["rpm"].to_numpy() > 0] / 60.0
    f_rot = rot["rpm"].to_numpy() / 60.0
    assert f_rot.min() == pytest.approx(f_pad.min(), abs=0.5) and f_rot.max() == pytest.approx(f_pad.max(), abs=0.5)
    # the mount's gain: a band-pass that favours 75-150 Hz over the bottom of the motor's range
    assert simulate.mount_gain(110.0) == pytest.approx(1.0)
    assert simulate.mount_gain(40.0) < 0.3 < 0.5 < simulate.mount_gain(75.0) and simulate.mount_gain(150.0) > 0.5
    # on the gyroscopes (where the table's weak vibration stands above the noise) most of the vibration power lies at
    # 75-150 Hz as seen, and its density there is well above that at 30-75 Hz, where the motor's fundamental spends
    # half the sweep
    fs = rot.attrs["fs"]
    still = data.load("rotip_still")
    for col in GYRO:
        f, p_vib = signal.welch(rot[col].to_numpy(), fs=fs, nperseg=1024)
        _, p_still = signal.welch(still[col].to_numpy(), fs=fs, nperseg=1024)
        extra = np.clip(p_vib - p_still, 0, None)
        hi, lo = (f >= 75) & (f <= 150), (f >= 30) & (f < 75)
        assert extra[hi].sum() / extra[f >= 30].sum() > 0.7, col
        assert extra[hi].mean() > 1.5 * extra[lo].mean(), col


def test_bellanca_rocking_is_roll_seen_on_gyro_y_through_the_mounting():
    from imuvib import simulate

    # an aircraft roll of d is a rotation about the sensor's y axis (the fuselage axis): sensor pitch d
    r, p, y = simulate.sensor_euler(np.deg2rad(1.0), 0.0, np.deg2rad(90.0))
    assert np.rad2deg(p) == pytest.approx(1.0, abs=1e-9) and abs(r) < 1e-12 and abs(y) < 1e-12
    # the nose-up attitude of the tail-dragger is a rotation about the sensor's x axis
    r, p, _ = simulate.sensor_euler(0.0, np.deg2rad(8.0), np.deg2rad(90.0))
    assert np.rad2deg(r) == pytest.approx(-8.0, abs=1e-9) and abs(p) < 1e-12
    log = data.load("bellanca_high_rpm")
    truth = log.attrs["truth"]
    assert truth["aircraft"]["pitch"] == pytest.approx(np.deg2rad(8.0)) and truth["roll"] == pytest.approx(-np.deg2rad(8.0), abs=1e-4)
    # the 16 Hz line is on gyro y only: amplitude density at 15.5-16.5 Hz over the median of 12-20 Hz
    fs = log.attrs["fs"]
    peaks = {}
    for col in ("gyro_x", "gyro_y"):
        f, pw = signal.welch(log[col].to_numpy(), fs=fs, nperseg=2048)
        band, line = (f > 12) & (f < 20), (f > 15.5) & (f < 16.5)
        peaks[col] = np.sqrt(pw[line].max() / np.median(pw[band]))
    assert peaks["gyro_y"] > 5 and peaks["gyro_x"] < 2
