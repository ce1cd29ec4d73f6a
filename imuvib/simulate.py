"""Physically modelled, seeded simulations of the thesis's experiments (the bundled data sets).

The thesis's own recordings are not public, so the book runs on logs simulated here and calibrated to the numbers
the thesis publishes. Each data set is a function ``name(seed) -> log`` listed in :data:`DATASETS`; the same seed
gives the same log, bit for bit.

The sensor model (:func:`sensor_noise`, :func:`adis_output`) adds, per axis, the five Allan-variance noise terms
of IEEE Std 952 — quantization Q, random walk N, bias instability B, rate random walk K, rate ramp R — to the true
signal, plus a constant bias, then quantizes to the ADIS16405's LSB and clips to its range:

* quantization: white noise of std Q on the *integral* of the signal, differenced (σ²(τ) = 3Q²/τ²);
* random walk: white noise of std N·√fs (σ² = N²/τ);
* bias instability: flicker noise with one-sided PSD B²/(π f), made by shaping white noise in the frequency
  domain (σ ≈ 0.664·B on the plateau);
* rate random walk: integrated white noise, increments of std K/√fs (σ² = K²τ/3);
* rate ramp: R·t (σ² = R²τ²/2).

Kinematics: Euler-angle histories (roll, pitch, yaw) are sampled 8× faster than the output rate, differentiated
by central differences and converted to body rates, then decimated by picking samples; the gyro measures
ω_ib^b = ω_nb^b + C_nb ω_ie^n (Earth rate at the site; the transport rate, under 10 % of it at these speeds, is
left out, as in the mechanization), the accelerometer the specific force f_b = C_nb (a_n − g_n).

The ADIS16405 data sets (:func:`adis_noise`) follow the real part at short τ: the white noise is generated at the
part's internal rate (819.2 Hz, SMPL_PRD = 0x01), passed through the on-chip SENS_AVG filter (two cascaded
4-tap moving averages, the factory default 0x0402, the model of :func:`imuvib.emulator.bartlett_filter`) and read
at the output instants (the latest internal sample, as the evaluation board's asynchronous reads did), so
neighbouring samples are correlated and the per-sample noise is what the part outputs; the slow terms (B, K, R)
are generated at the output rate. The thesis's quantization coefficients are *not* used: taken literally they
would make the accelerometers 4–10× noisier per sample than the datasheet's 9 mg rms (see
:func:`per_sample_noise`).

Vibration is a sum of harmonics of a (time-varying) fundamental, evaluated at the sampling instants, so harmonics
above the Nyquist frequency alias exactly as they would in an ideally sampled sensor (the on-chip filter is applied
to the sensor noise only, not to the vibration).

Run ``python -m imuvib.simulate --all --out DIR`` to write every data set as the project's CSV.
"""

from __future__ import annotations

import argparse
import zlib
from pathlib import Path

import numpy as np
import scipy.fft

from . import datasheet as adis
from .conventions import DEG2RAD, G0, HOUR
from .earth import EARTH_RATE, normal_gravity
from .io import save_log
from .schema import make_log
from .rotations import euler_rates_to_body, euler_to_dcm, wrap_angle

#: Bumped whenever a data set changes, so cached files are regenerated.
#: 8: ADIS16405 noise through the on-chip SENS_AVG filter at 819.2 Hz, no thesis quantization term (issue 14).
#: 9: the RoTiP mount one decade weaker than the pad, the Bellanca's rocking as roll (issue 14); rpm_1 (issue 16).
#: 10: flicker noise shaped on a fast FFT length (at least four times the record; a length with a large prime
#: factor made the static log's FFTs 20x slower).
VERSION = 10

#: The thesis's site (CTU Prague) [deg, deg, m].
SITE = (50.08, 14.42, 250.0)


# Thesis Table 4.1 (accelerometers) in display units: Q [m/s], VRW [m/s/√h], BI [m/s/h], RRW [m/s/h/√h],
# ramp [m/s/h²]; and Table 4.2 (gyroscopes): Q [°], ARW [°/√h], BI [°/h], RRW [°/h/√h], ramp [°/h²].
# "/" (not found) is 0 here.
THESIS_TABLE_4_1 = {
    "acc_x": dict(quantization=0.0010630, random_walk=0.587, bias_instability=10.05, rate_random_walk=149.0, rate_ramp=0.0),
    "acc_y": dict(quantization=0.0022030, random_walk=0.370, bias_instability=9.66, rate_random_walk=0.0, rate_ramp=87.0),
    "acc_z": dict(quantization=0.002439, random_walk=0.341, bias_instability=11.3, rate_random_walk=0.0, rate_ramp=36.0),
}
THESIS_TABLE_4_2 = {
    "gyro_x": dict(quantization=0.0, random_walk=2.029, bias_instability=33.1, rate_random_walk=0.0, rate_ramp=0.0),
    "gyro_y": dict(quantization=0.0, random_walk=1.783, bias_instability=46.6, rate_random_walk=340.0, rate_ramp=0.0),
    "gyro_z": dict(quantization=0.0, random_walk=4.39, bias_instability=54.0, rate_random_walk=0.0, rate_ramp=0.0),
}
#: Display-unit → SI factors per term, for accelerometers and gyroscopes.
TO_SI = {
    "acc": dict(quantization=1.0, random_walk=1 / 60.0, bias_instability=1 / HOUR, rate_random_walk=1 / HOUR / 60.0,
                rate_ramp=1 / HOUR**2),
    "gyro": dict(quantization=DEG2RAD, random_walk=DEG2RAD / 60.0, bias_instability=DEG2RAD / HOUR,
                 rate_random_walk=DEG2RAD / HOUR / 60.0, rate_ramp=DEG2RAD / HOUR**2),
}


def thesis_noise_si() -> dict[str, dict[str, float]]:
    """Tables 4.1 and 4.2 in SI: ``{axis: {term: value}}`` (Q in m/s or rad, N in m/s/√s or rad/√s, ...)."""
    out = {}
    for table in (THESIS_TABLE_4_2, THESIS_TABLE_4_1):
        for axis, terms in table.items():
            kind = axis.split("_")[0]
            out[axis] = {k: v * TO_SI[kind][k] for k, v in terms.items()}
    return out


def _rng(name: str, seed: int | None) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(name.encode()) if seed is None else seed)


# --------------------------------------------------------------------------------------------- noise model


def flicker_noise(n: int, fs: float, b: float, rng: np.random.Generator) -> np.ndarray:
    """Flicker (1/f) noise with one-sided PSD b²/(π f) [units²/Hz]: Allan plateau ≈ 0.664·b.

    Shaped in the frequency domain on a record at least four times longer than asked (a fast FFT length), of which
    the middle is kept: a record of length T alone has no power below 1/T and would flatten the Allan deviation at
    long τ.
    """
    if b == 0:
        return np.zeros(n)
    big = scipy.fft.next_fast_len(4 * n, real=True)
    w = scipy.fft.rfft(rng.standard_normal(big))
    f = np.fft.rfftfreq(big, 1.0 / fs)
    shape = np.zeros_like(f)
    shape[1:] = np.sqrt(b**2 / (np.pi * f[1:]) / (2.0 / fs))
    x = scipy.fft.irfft(w * shape, big)
    return x[(big - n) // 2:(big - n) // 2 + n]


def sensor_noise(n: int, fs: float, rng: np.random.Generator, *, quantization=0.0, random_walk=0.0,
                 bias_instability=0.0, rate_random_walk=0.0, rate_ramp=0.0) -> np.ndarray:
    """The five IEEE Std 952 noise terms for one axis, ``n`` samples at ``fs`` [Hz], SI coefficients."""
    x = np.zeros(n)
    if quantization:
        e = quantization * rng.standard_normal(n + 1)
        x += np.diff(e) * fs
    if random_walk:
        x += random_walk * np.sqrt(fs) * rng.standard_normal(n)
    x += flicker_noise(n, fs, bias_instability, rng)
    if rate_random_walk:
        x += np.cumsum(rate_random_walk / np.sqrt(fs) * rng.standard_normal(n))
    if rate_ramp:
        x += rate_ramp * np.arange(n) / fs
    return x


def adis_output(gyro: np.ndarray, acc: np.ndarray):
    """Quantize to the ADIS16405's LSBs (0.05 °/s, 3.33 mg) and clip to its ranges (±300 °/s, ±18 g)."""
    g = np.clip(np.round(gyro / adis.GYRO_LSB), -(2**13), 2**13 - 1) * adis.GYRO_LSB
    a = np.clip(np.round(acc / adis.ACC_LSB), -(2**13), 2**13 - 1) * adis.ACC_LSB
    g = np.clip(g, -adis.GYRO_RANGE, adis.GYRO_RANGE)
    a = np.clip(a, -adis.ACC_RANGE, adis.ACC_RANGE)
    return g, a


# --------------------------------------------------------------------------------------------- kinematics

_OVERSAMPLE = 8


def kinematics(n: int, fs: float, euler_fn, accel_n_fn=None, *, lat_deg=SITE[0], h=SITE[2], oversample=_OVERSAMPLE):
    """True body rate, specific force and attitude for Euler histories ``euler_fn(t) -> (roll, pitch, yaw)``.

    ``accel_n_fn(t) -> (N, 3)`` is the kinematic acceleration in NED [m/s²] (zero when omitted). ``oversample`` is
    the factor of the differentiation grid (1 is exact for a constant attitude).
    Returns ``(t, gyro, acc, euler)`` with ``euler`` of shape (n, 3), yaw wrapped to [−π, π).
    """
    k = oversample
    tf = np.arange(n * k + 2) / (fs * k) - 1.0 / (fs * k)  # one extra sample each side for the differences
    ang = np.column_stack(euler_fn(tf))
    ang[:, 2] = np.unwrap(ang[:, 2])
    rates = (ang[2:] - ang[:-2]) * (fs * k / 2.0)
    ang = ang[1:-1][::k]
    rates = rates[::k]
    t = tf[1:-1][::k]
    w_nb = euler_rates_to_body(ang[:, 0], ang[:, 1], rates[:, 0], rates[:, 1], rates[:, 2])
    c_bn = euler_to_dcm(ang[:, 0], ang[:, 1], ang[:, 2])
    lat = np.deg2rad(lat_deg)
    w_ie_n = EARTH_RATE * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    gyro = w_nb + np.einsum("nji,j->ni", c_bn, w_ie_n)
    a_n = np.zeros((n, 3)) if accel_n_fn is None else accel_n_fn(t)
    g_n = np.array([0.0, 0.0, float(normal_gravity(lat_deg, h))])
    acc = np.einsum("nji,nj->ni", c_bn, a_n - g_n)
    ang[:, 2] = wrap_angle(ang[:, 2])
    return t, gyro, acc, ang


def harmonic_vibration(t: np.ndarray, f0: np.ndarray, amplitudes: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Sum of harmonics of a time-varying fundamental ``f0`` [Hz], sampled at ``t`` [s].

    ``amplitudes`` has shape (n_harmonics, 3): amplitude of harmonic h (h = 1, 2, ...) on each axis. Each harmonic
    and axis gets a random phase; the sampling at ``t`` aliases harmonics above Nyquist.
    """
    phase = 2 * np.pi * np.concatenate([[0.0], np.cumsum(0.5 * (f0[1:] + f0[:-1]) * np.diff(t))])
    out = np.zeros((len(t), 3))
    for h, amp in enumerate(np.asarray(amplitudes, float), start=1):
        ph = rng.uniform(0, 2 * np.pi, 3)
        out += amp[None, :] * np.sin(h * phase[:, None] + ph[None, :])
    return out


def _smooth_steps(t: np.ndarray, times, values, width: float) -> np.ndarray:
    """Piecewise-linear schedule through (times, values), then smoothed by a moving average ``width`` [s] wide."""
    y = np.interp(t, times, values)
    if width <= 0:
        return y
    dt = t[1] - t[0]
    m = max(1, int(round(width / dt)))
    pad = np.concatenate([np.full(m, y[0]), y, np.full(m, y[-1])])
    c = np.cumsum(np.concatenate([[0.0], pad]))
    ma = (c[m:] - c[:-m]) / m
    off = m // 2
    return ma[m - off: m - off + len(t)]


#: The ADIS16405's internal sample rate [Hz] (SMPL_PRD = 0x01) and the factory-default SENS_AVG taps per stage.
INTERNAL_FS = 819.2
SENS_AVG_TAPS = 4


def sens_avg_kernel(taps: int = SENS_AVG_TAPS) -> np.ndarray:
    """Impulse response of the on-chip SENS_AVG filter: two cascaded ``taps``-point moving averages (DC gain 1)."""
    return np.convolve(np.ones(taps), np.ones(taps)) / taps**2


def onchip_white_noise(n: int, fs: float, density: float, rng: np.random.Generator, *,
                       internal_fs: float = INTERNAL_FS, taps: int = SENS_AVG_TAPS) -> np.ndarray:
    """White noise of density ``density`` [x/√Hz] as the ADIS16405 outputs it at ``fs`` [Hz].

    Generated at ``internal_fs`` (std density·√internal_fs), filtered by :func:`sens_avg_kernel` and read at the
    output instants k/fs (the latest internal sample). The filter has unit DC gain, so the long-τ random walk stays
    ``density``, while the per-sample std drops to density·√internal_fs·√Σh² (×0.41 for 4 taps) and neighbouring
    output samples are correlated.
    """
    if density == 0:
        return np.zeros(n)
    h = sens_avg_kernel(taps)
    idx = np.floor(np.arange(n) * (internal_fs / fs)).astype(np.int64) + len(h) - 1
    w = density * np.sqrt(internal_fs) * rng.standard_normal(int(idx[-1]) + 1)
    return np.convolve(w, h, mode="full")[idx]


def per_sample_noise(terms: dict, fs: float) -> float:
    """Per-sample std [x] of white quantization + random walk at ``fs`` implied by IEEE Std 952 coefficients
    taken literally: √(3Q²·fs² + N²·fs) (the σ(τ) model at τ = 1/fs)."""
    return float(np.sqrt(3 * terms.get("quantization", 0.0) ** 2 * fs**2 + terms.get("random_walk", 0.0) ** 2 * fs))


def adis_noise(n: int, fs: float, rng: np.random.Generator, axis_terms: dict, *, onchip: bool = True) -> np.ndarray:
    """Noise of one ADIS16405 axis: N through the on-chip filter (:func:`onchip_white_noise`), B, K, R at ``fs``.

    ``axis_terms`` are SI coefficients by term name; a ``quantization`` entry is ignored when ``onchip`` (the
    part's short-τ behaviour comes from its filter, see the module notes).
    """
    slow = {k: v for k, v in axis_terms.items() if k not in ("quantization", "random_walk")}
    if not onchip:
        return sensor_noise(n, fs, rng, **axis_terms)
    return onchip_white_noise(n, fs, axis_terms.get("random_walk", 0.0), rng) + sensor_noise(n, fs, rng, **slow)


def bundled_noise_si() -> dict[str, dict[str, float]]:
    """The noise terms the bundled ADIS16405 data sets are made with (SI): the thesis's Tables 4.1/4.2 without
    the quantization term."""
    return {a: dict(t, quantization=0.0) for a, t in thesis_noise_si().items()}


def _adis_noise(n, fs, rng, scale=1.0):
    """ADIS16405 noise for six axes at the thesis's levels (Tables 4.1, 4.2, no Q), times ``scale``; plus biases."""
    terms = bundled_noise_si()
    noise = np.column_stack([adis_noise(n, fs, rng, {k: v * scale for k, v in terms[a].items()})
                             for a in ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"]])
    bias = np.concatenate([np.deg2rad([0.12, -0.08, 0.05]), np.array([0.06, -0.04, 0.09])])
    return noise + bias, terms, bias


# --------------------------------------------------------------------------------------------- data sets

FS_STATIC = 231.5859
FS_ADIS = 320.0


def static(seed: int | None = None):
    """1.3 h static run at 231.5859 Hz on a foam pad (thesis §4.1): N, B, K, R of Tables 4.1/4.2 through the on-chip
    SENS_AVG filter (no thesis Q term), ADIS LSB quantization."""
    rng = _rng("static", seed)
    fs = FS_STATIC
    n = int(round(1.3 * 3600 * fs))
    roll0, pitch0, yaw0 = 0.3 * DEG2RAD, -0.5 * DEG2RAD, 30 * DEG2RAD
    t, gyro, acc, _ = kinematics(n, fs, lambda tt: (np.full_like(tt, roll0), np.full_like(tt, pitch0),
                                                    np.full_like(tt, yaw0)), oversample=1)
    noise, terms, bias = _adis_noise(n, fs, rng)
    gyro, acc = adis_output(gyro + noise[:, :3], acc + noise[:, 3:])
    temp = 25.6 + 1.5 * (1 - np.exp(-t / 1500.0)) + 0.05 * rng.standard_normal(n)
    temp = adis.TEMP_OFFSET + np.round((temp - adis.TEMP_OFFSET) / adis.TEMP_LSB) * adis.TEMP_LSB
    truth = {a: dict(terms[a], bias=float(b)) for a, b in zip(["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"], bias)}
    log = make_log(t, gyro=gyro, acc=acc, temp=temp, fs=fs, sensor="ADIS16405 (simulated)", source="imuvib.simulate.static",
                   description="Static 1.3 h run on a soft foam pad (thesis section 4.1): per-axis N, B, K, R of "
                               "thesis Tables 4.1 and 4.2 (no quantization term), white noise through the on-chip "
                               "SENS_AVG filter (4 taps at 819.2 Hz), constant biases, 1.5 degC warm-up, ADIS16405 LSB "
                               "quantization.")
    truth.update(_bias_truth(bias))
    log.attrs.update(truth=truth, attitude=dict(roll=roll0, pitch=pitch0, yaw=yaw0))
    return log


def _bias_truth(bias) -> dict:
    return dict(gyro_bias=[float(b) for b in bias[:3]], acc_bias=[float(b) for b in bias[3:]])


def _level_rest(n, fs):
    return kinematics(n, fs, lambda tt: (np.zeros_like(tt), np.zeros_like(tt), np.zeros_like(tt)))


#: The eccentric motor's speed range [Hz] (thesis section 4.2: 40-110 Hz) and its harmonic amplitudes on a soft pad
#: at full speed, per harmonic and axis (accelerometers [m/s²], gyroscopes [rad/s]).
PAD_F0 = (40.0, 110.0)
PAD_ACC = ((1.5, 2.5, 1.0), (0.5, 0.8, 0.4))
PAD_GYRO = ((0.10, 0.06, 0.12), (0.03, 0.02, 0.04))
#: The RoTiP mount: a resonance [Hz] and quality factor, and an overall damping against the soft pad, chosen so that
#: the vibration on the table is one decade weaker than on the pad over the sweep (thesis section 4.2).
MOUNT_RESONANCE_HZ, MOUNT_Q, MOUNT_DAMPING = 110.0, 2.0, 0.125


def mount_gain(f):
    """Gain [1] of the stiff RoTiP mount at vibration frequency ``f`` [Hz]: a second-order band-pass around
    :data:`MOUNT_RESONANCE_HZ` with quality factor :data:`MOUNT_Q` (1 at the resonance, 0.2 at 40 Hz)."""
    r = np.asarray(f, dtype=float) / MOUNT_RESONANCE_HZ
    return 1.0 / np.sqrt(1.0 + MOUNT_Q**2 * (r - 1.0 / r) ** 2)


def motor_pad(seed: int | None = None):
    """Eccentric-motor rig on a soft pad at 320 Hz (thesis Figs 4.6–4.9): 1 s PWM steps, then a ramp up and down."""
    rng = _rng("motor_pad", seed)
    fs = FS_ADIS
    steps = np.linspace(*PAD_F0, 8)
    rest, step_len, ramp = 2.0, 1.0, 25.0
    duration = rest + len(steps) * step_len + 2 * ramp + rest
    n = int(round(duration * fs))
    t, gyro, acc, _ = _level_rest(n, fs)
    f0 = np.zeros(n)
    for k, f in enumerate(steps):
        f0[(t >= rest + k * step_len) & (t < rest + (k + 1) * step_len)] = f
    t_r = rest + len(steps) * step_len
    up = (t >= t_r) & (t < t_r + ramp)
    down = (t >= t_r + ramp) & (t < t_r + 2 * ramp)
    f0[up] = 40 + 70 * (t[up] - t_r) / ramp
    f0[down] = 110 - 70 * (t[down] - t_r - ramp) / ramp
    on = (f0 > 0).astype(float)
    f0_safe = np.where(f0 > 0, f0, 40.0)
    # the eccentric mass: force grows with speed squared; a soft pad passes it all
    grow = (f0_safe / 110.0) ** 2 * on
    vib_acc = harmonic_vibration(t, f0_safe, PAD_ACC, rng) * grow[:, None]
    vib_gyro = harmonic_vibration(t, f0_safe, PAD_GYRO, rng) * grow[:, None]
    noise, _, bias = _adis_noise(n, fs, rng)
    g, a = adis_output(gyro + vib_gyro + noise[:, :3], acc + vib_acc + noise[:, 3:])
    log = make_log(t, gyro=g, acc=a, rpm=f0 * 60.0, fs=fs, sensor="ADIS16405 (simulated)", source="imuvib.simulate.motor_pad",
                   description="Eccentric-motor vibration rig on a soft pad (thesis Figs 4.6-4.9): eight ~1 s PWM power "
                               "steps with the fundamental from 40 to 110 Hz, then a continuous ramp up and down; rpm "
                               "column = motor speed (0 while off).")
    log.attrs["truth"] = _bias_truth(bias)
    return log


def _rotip_profile():
    """RoTiP schedule (thesis §4.2): roll 40°, pitch 20°, yaw 60° and back at 10 °/s, 5 s rests between."""
    rate, rest, acc_t = 10.0, 5.0, 0.5  # °/s, s, s (velocity ramps of the table)
    legs = [(0, 40), (0, -40), (1, 20), (1, -20), (2, 60), (2, -60)]
    knots = [[0.0, 0.0, 0.0]]
    times = [0.0]
    t = rest
    for axis, delta in legs:
        times.append(t)
        knots.append(knots[-1])
        move = abs(delta) / rate
        t += move
        nxt = list(knots[-1])
        nxt[axis] += delta
        times.append(t)
        knots.append(nxt)
        t += rest
    times.append(t)
    knots.append(knots[-1])
    return np.array(times), np.array(knots) * DEG2RAD, acc_t, t


def _rotip(name: str, vibration: bool, seed):
    rng = _rng(name, seed)
    fs = FS_ADIS
    times, knots, acc_t, duration = _rotip_profile()
    n = int(round(duration * fs))

    def euler(tt):  # constant-rate legs; the moving average turns each corner into a 0.5 s velocity ramp
        return tuple(_smooth_steps(tt, times, knots[:, k], acc_t) for k in range(3))

    t, gyro, acc, ang = kinematics(n, fs, euler)
    noise, _, bias = _adis_noise(n, fs, rng)
    extra = {}
    if vibration:
        # the same motor as on the pad, its speed swept 40-110 Hz and back over the run; the stiff mount on the table
        # passes its vibration through the mount's resonance (thesis section 4.2: "dampened the vibrations by one
        # decade and shifted the harmonics to the range of approximately 75 Hz to 150 Hz")
        f0 = PAD_F0[0] + (PAD_F0[1] - PAD_F0[0]) * 0.5 * (1 - np.cos(2 * np.pi * t / duration))
        grow = (f0 / PAD_F0[1]) ** 2
        vib_acc = np.zeros((n, 3))
        vib_gyro = np.zeros((n, 3))
        for k, (amp_acc, amp_gyro) in enumerate(zip(PAD_ACC, PAD_GYRO), start=1):
            gain = (MOUNT_DAMPING * mount_gain(k * f0) * grow)[:, None]
            vib_acc += harmonic_vibration(t, k * f0, [amp_acc], rng) * gain
            vib_gyro += harmonic_vibration(t, k * f0, [amp_gyro], rng) * gain
        vib_gyro += 0.004 * rng.standard_normal((n, 3))
        gyro, acc = gyro + vib_gyro, acc + vib_acc
        extra["rpm"] = f0 * 60.0
    g, a = adis_output(gyro + noise[:, :3], acc + noise[:, 3:])
    desc = ("RoTiP calibration table (thesis section 4.2, Fig. 4.13): roll to 40 deg, pitch to 20 deg, yaw to 60 deg and "
            "back at 10 deg/s with 5 s rests; ref_* = the table's angles. ")
    desc += ("The pad's motor attached, swept 40-110 Hz and back; the stiff mount passes its harmonics through a "
             "resonance near 110 Hz (most energy 75-150 Hz, aliased above 160 Hz) about a decade weaker than the pad, "
             "plus broadband gyro vibration; rpm = motor speed." if vibration else "No vibration source.")
    log = make_log(t, gyro=g, acc=a, ref=ang, fs=fs, sensor="ADIS16405 (simulated)", source=f"imuvib.simulate.{name}",
                   description=desc, **extra)
    log.attrs["truth"] = _bias_truth(bias)
    return log


def rotip_still(seed: int | None = None):
    """RoTiP table run without vibration (thesis Fig. 4.20, 4.22)."""
    return _rotip("rotip_still", False, seed)


def rotip_vibration(seed: int | None = None):
    """RoTiP table run with the motor attached (thesis Figs 4.10–4.12, 4.23)."""
    return _rotip("rotip_vibration", True, seed)


#: MVVS 58S: 6700 RPM maximum (thesis §4.2); two-stroke, one firing per revolution.
MAX_RPM = 6700.0
PITCH_BELLANCA = 8.0 * DEG2RAD  # tail-dragger on its wheels, nose up (aircraft pitch)
ROLL_BELLANCA = 0.4 * DEG2RAD  # the engine torque's slight roll (aircraft roll)
HEADING_BELLANCA = 90.0 * DEG2RAD  # nose east, so that the sensor's x axis points north
ROCK_HZ = 16.0
#: Sensor axes in the aircraft frame (columns x_s, y_s, z_s): y along the fuselage (forward), x to the left, z down
#: (thesis section 4.2: the fuselage's roll "captured ... in the gyroscope y signal").
BELLANCA_MOUNT = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def sensor_euler(roll, pitch, yaw, mount=None):
    """Euler angles [rad] of the Bellanca's sensor for the aircraft's ``roll``, ``pitch``, ``yaw`` [rad].

    ``mount`` (default :data:`BELLANCA_MOUNT`) holds the sensor axes in the aircraft frame; the sensor's
    body-to-NED matrix is ``C_bn(aircraft) @ mount``. Returns ``(roll, pitch, yaw)`` of the sensor (arrays or floats).
    """
    mount = BELLANCA_MOUNT if mount is None else np.asarray(mount, dtype=float)
    c = euler_to_dcm(roll, pitch, yaw) @ mount
    return (np.arctan2(c[..., 2, 1], c[..., 2, 2]), -np.arcsin(np.clip(c[..., 2, 0], -1.0, 1.0)),
            np.arctan2(c[..., 1, 0], c[..., 0, 0]))


def _bellanca(name: str, duration: float, rpm_times, rpm_values, seed):
    rng = _rng(name, seed)
    fs = FS_ADIS
    n = int(round(duration * fs))
    rock_amp = 0.05 * DEG2RAD

    def euler(tt):
        # the wingless fuselage rocks in roll near 16 Hz (thesis Fig. 4.19), the engine torque rolls it slightly;
        # the sensor, mounted with its y axis along the fuselage, sees that roll on gyro y
        env = 0.6 + 0.4 * np.sin(2 * np.pi * tt / 7.0)
        roll = ROLL_BELLANCA + rock_amp * env * np.sin(2 * np.pi * ROCK_HZ * tt)
        return sensor_euler(roll, np.full_like(tt, PITCH_BELLANCA), np.full_like(tt, HEADING_BELLANCA))

    t, gyro, acc, ang = kinematics(n, fs, euler)
    rpm = _smooth_steps(t, rpm_times, rpm_values, 1.0)
    rpm = rpm * (1 + 0.004 * np.sin(2 * np.pi * 0.7 * t))  # carburettor hunting
    f0 = rpm / 60.0
    load = (rpm / MAX_RPM) ** 2
    vib_acc = harmonic_vibration(t, f0, [[4.0, 2.5, 6.0], [1.5, 1.0, 2.5], [0.6, 0.4, 0.8]], rng) * load[:, None]
    vib_gyro = harmonic_vibration(t, f0, [[0.25, 0.15, 0.20], [0.08, 0.05, 0.07], [0.03, 0.02, 0.03]], rng) * load[:, None]
    noise, _, bias = _adis_noise(n, fs, rng)
    g, a = adis_output(gyro + vib_gyro + noise[:, :3], acc + vib_acc + noise[:, 3:])
    log = make_log(t, gyro=g, acc=a, rpm=rpm, fs=fs, sensor="ADIS16405 (simulated)", source=f"imuvib.simulate.{name}",
                   description=f"RC model Bellanca Super Decathlon XXL on the ground, no wings (thesis section 4.2, Figs "
                               f"4.14-4.19): MVVS 58S engine harmonics (fundamental = rpm/60, aliased above 160 Hz), "
                               f"16 Hz fuselage rocking in roll, seen in gyro y (the sensor's y axis is along the "
                               f"fuselage), no reference attitude.")
    s_roll, s_pitch, s_yaw = sensor_euler(ROLL_BELLANCA, PITCH_BELLANCA, HEADING_BELLANCA)
    log.attrs["truth"] = dict(roll=float(s_roll), pitch=float(s_pitch), yaw=float(s_yaw),
                              aircraft=dict(roll=float(ROLL_BELLANCA), pitch=float(PITCH_BELLANCA),
                                            yaw=float(HEADING_BELLANCA)),
                              mounting=BELLANCA_MOUNT.tolist(), **_bias_truth(bias))
    return log


def bellanca_varying(seed: int | None = None):
    """RC model, varying throttle, 122.41 s (thesis Figs 4.16, 4.17, 4.24; Table 4.4 'longer')."""
    times = [0, 8, 25, 35, 50, 62, 75, 88, 100, 112, 122.41]
    rpm = [2500, 2500, 6700, 6700, 3500, 5200, 6200, 3000, 6500, 2500, 2500]
    return _bellanca("bellanca_varying", 122.41, times, rpm, seed)


def bellanca_high_rpm(seed: int | None = None):
    """RC model at high constant RPM, 23.90 s (thesis Figs 4.18, 4.19, 4.25; Table 4.4 'shorter')."""
    return _bellanca("bellanca_high_rpm", 23.90, [0, 23.90], [6200, 6200], seed)


FS_FLIGHT = 100.0


def flight(seed: int | None = None):
    """A 2183.54 s aircraft flight at 100 Hz (thesis §4.3–4.4, Figs 4.26–4.30; MicroStrain 3DM-GX2 in the thesis).

    Ground rest, taxi, take-off, climb with a turn, cruise and descent with coordinated turns of 30-40 s at
    15-25° of bank, landing; light turbulence. The gyros carry biases (0.08, 0.025, −0.03 °/s) and noise that make open-loop integration drift by
    tens of degrees; the reference is the true attitude.
    """
    rng = _rng("flight", seed)
    fs = FS_FLIGHT
    duration = 2183.54
    n = int(round(duration * fs))
    # schedules: airspeed V [m/s], flight-path angle gamma [deg], bank phi [deg], ground yaw rate [deg/s]
    tv = [0, 150, 185, 215, 260, 700, 760, 1700, 1760, 2080, 2110, 2150, duration]
    vv = [0, 0, 5, 33, 36, 38, 50, 50, 42, 35, 28, 3, 0]
    tg = [0, 215, 225, 700, 740, 1700, 1740, 2075, 2090, duration]
    gg = [0, 0, 6, 6, 0, 0, -3.5, -3.5, 0, 0]
    # coordinated turns of 30-40 s (headings change by 60-150 deg), rolled into and out of over 8 s
    turns = [(330, 35, 20), (900, 35, 25), (1100, 30, -20), (1300, 40, 25), (1500, 25, -20), (1800, 30, 15),
             (1950, 30, -15)]
    tb, bb = [0.0], [0.0]
    for start, length, bank in turns:
        tb += [start, start + 8, start + 8 + length, start + 16 + length]
        bb += [0, bank, bank, 0]
    tb.append(duration)
    bb.append(0.0)
    ty = [0, 150, 155, 165, 170, 175, 180, duration]
    yy = [0, 0, 6, 6, -6, -6, 0, 0]
    turb = [_smooth_steps(np.arange(int(duration) + 1) * 1.0, np.arange(int(duration) + 1),
                          rng.standard_normal(int(duration) + 1), 3.0) for _ in range(3)]

    def airborne(tt):
        return np.clip((tt - 215.0) / 10.0, 0, 1) * np.clip((2110.0 - tt) / 10.0, 0, 1)

    def sched(tt):
        v = _smooth_steps(tt, tv, vv, 4.0) if len(tt) > 2 else np.interp(tt, tv, vv)
        gam = np.interp(tt, tg, gg) * DEG2RAD
        phi = np.interp(tt, tb, bb) * DEG2RAD
        return v, gam, phi

    k = _OVERSAMPLE
    tf = np.arange(n * k + 2) / (fs * k) - 1.0 / (fs * k)
    v, gam, phi = sched(tf)
    air = airborne(tf)
    smooth = lambda y: _smooth_steps(tf, tf, y, 2.0)  # noqa: E731
    gam, phi = smooth(gam) * air, smooth(phi) * air
    alpha = 2.5 * DEG2RAD * air
    ground_rate = np.interp(tf, ty, yy) * DEG2RAD
    yaw_rate = np.where(air > 0, G0 * np.tan(phi) / np.maximum(v, 5.0), 0.0) * air + ground_rate * (1 - air)
    yaw = np.cumsum(yaw_rate) / (fs * k) + 40 * DEG2RAD
    tsec = np.arange(len(turb[0]))
    turb_a = [np.interp(tf, tsec, tr) * a * DEG2RAD * air for tr, a in zip(turb, (1.2, 0.8, 0.5))]
    roll = phi + turb_a[0]
    pitch = gam + alpha + turb_a[1]
    yaw = yaw + turb_a[2]
    vel = v[:, None] * np.column_stack([np.cos(gam) * np.cos(yaw), np.cos(gam) * np.sin(yaw), -np.sin(gam)])
    a_n = np.gradient(vel, 1.0 / (fs * k), axis=0)

    def euler_fn(tt):
        return (np.interp(tt, tf, roll), np.interp(tt, tf, pitch), np.interp(tt, tf, yaw))

    def accel_fn(tt):
        return np.column_stack([np.interp(tt, tf, a_n[:, j]) for j in range(3)])

    t, gyro, acc, ang = kinematics(n, fs, euler_fn, accel_fn)
    # engine: 2400 RPM in flight, 900 at idle; two-blade propeller (2nd harmonic strong); sampled at 100 Hz it aliases
    rpm = np.interp(t, [0, 150, 185, 215, 700, 760, 1700, 1760, 2110, 2150, duration],
                    [900, 900, 1800, 2600, 2600, 2400, 2400, 1800, 1500, 900, 900])
    vib_acc = harmonic_vibration(t, rpm / 60.0, [[0.3, 0.2, 0.6], [0.4, 0.3, 0.8]], rng)
    vib_gyro = harmonic_vibration(t, rpm / 60.0, [[0.01, 0.008, 0.006], [0.012, 0.01, 0.008]], rng)
    gyro_bias = np.deg2rad([0.08, 0.025, -0.03])
    gyro_noise = np.column_stack([sensor_noise(n, fs, rng, random_walk=np.deg2rad(3.0) / 60, bias_instability=np.deg2rad(20) / HOUR,
                                               rate_random_walk=np.deg2rad(30) / HOUR / 60) for _ in range(3)])
    acc_bias = np.array([0.03, -0.02, 0.05])
    acc_noise = np.column_stack([sensor_noise(n, fs, rng, random_walk=0.05 / 60, bias_instability=5e-3)
                                 for _ in range(3)]) + acc_bias
    g = gyro + vib_gyro + gyro_noise + gyro_bias
    a = acc + vib_acc + acc_noise
    log = make_log(t, gyro=g, acc=a, ref=ang, rpm=rpm, fs=fs, sensor="MicroStrain 3DM-GX2 (simulated)",
                   source="imuvib.simulate.flight",
                   description="35-minute aircraft flight at 100 Hz (thesis sections 4.3-4.4, Figs 4.26-4.30): ground rest, "
                               "taxi, take-off, climb, cruise and descent with seven coordinated turns (30-40 s, 15-25 deg of bank), landing, "
                               "light turbulence; gyro biases 0.08, 0.025, -0.03 deg/s; ref_* = true attitude; rpm = engine.")
    log.attrs["truth"] = _bias_truth(np.concatenate([gyro_bias, acc_bias]))
    return log


#: The bundled data sets by name.
DATASETS = {
    "static": static,
    "motor_pad": motor_pad,
    "rotip_still": rotip_still,
    "rotip_vibration": rotip_vibration,
    "bellanca_varying": bellanca_varying,
    "bellanca_high_rpm": bellanca_high_rpm,
    "flight": flight,
}


def generate(name: str, seed: int | None = None):
    """Simulate the data set ``name`` (see :data:`DATASETS`)."""
    if name not in DATASETS:
        raise KeyError(f"unknown data set {name!r}; known: {', '.join(DATASETS)}")
    log = DATASETS[name](seed)
    if "rpm" in log.columns:  # the engine is motor 1 of the per-motor convention (chapter 07 reads rpm_1)
        log.insert(log.columns.get_loc("rpm") + 1, "rpm_1", log["rpm"].to_numpy())
    log.attrs.update(dataset=name, simulator_version=VERSION)
    return log


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m imuvib.simulate", description="Write the bundled simulated data sets as CSV logs.")
    p.add_argument("names", nargs="*", help=f"data sets ({', '.join(DATASETS)})")
    p.add_argument("--all", action="store_true", help="every data set")
    p.add_argument("--out", default=".", help="output directory (default: .)")
    p.add_argument("--seed", type=int, default=None, help="override the data set's fixed seed")
    args = p.parse_args(argv)
    names = list(DATASETS) if args.all else args.names
    if not names:
        p.error("name data sets or pass --all")
    for name in names:
        path = save_log(generate(name, args.seed), Path(args.out) / f"{name}.csv")
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = [
    "VERSION", "SITE", "THESIS_TABLE_4_1", "THESIS_TABLE_4_2", "TO_SI", "INTERNAL_FS", "SENS_AVG_TAPS",
    "thesis_noise_si", "bundled_noise_si", "flicker_noise", "sensor_noise", "sens_avg_kernel",
    "onchip_white_noise", "per_sample_noise", "adis_noise", "adis_output", "kinematics", "harmonic_vibration",
    "FS_STATIC", "FS_ADIS", "FS_FLIGHT", "static", "motor_pad", "rotip_still", "rotip_vibration",
    "bellanca_varying", "bellanca_high_rpm", "flight", "DATASETS", "generate", "main",
]
