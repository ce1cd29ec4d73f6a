"""The closed loop's engines and its behaviour on synthetic motions (issue 17, issue 14 item 4).

Every log here is simulated from a known attitude history (:func:`imuvib.simulate.kinematics`: exact body rates,
Earth rate and specific force), so the truth is independent of the code under test.
"""

import math

import numpy as np
import pandas as pd
import pytest

from imuvib import attitude as att
from imuvib.attitude import mechanization, prepare
from imuvib.rotations import wrap_angle
from imuvib.simulate import kinematics

DEG = math.pi / 180
LAT = 50.08
G = att.normal_gravity(LAT)


def sim_log(duration, fs, euler_fn, accel_fn=None, *, bias=(0.0, 0.0, 0.0), noise=0.0, seed=0):
    """A log of the motion ``euler_fn(t) -> (roll, pitch, yaw)`` [rad] (NED acceleration ``accel_fn``), with a
    constant gyro bias [rad/s] and white gyro noise [rad/s], and its true attitude in ``ref_*``."""
    n = int(round(duration * fs))
    t, gyro, acc, ang = kinematics(n, fs, euler_fn, accel_fn, lat_deg=LAT)
    gyro = gyro + np.asarray(bias)
    if noise:
        gyro = gyro + noise * np.random.default_rng(seed).standard_normal(gyro.shape)
    log = pd.DataFrame(np.column_stack([gyro, acc, ang]), index=pd.Index(t - t[0], name="t"),
                       columns=att.GYRO + att.ACC + ["ref_roll", "ref_pitch", "ref_yaw"])
    log.attrs["fs"] = fs
    return log


def ramp(t, t0, t1):
    """Smooth 0 → 1 between t0 and t1 (raised cosine)."""
    s = np.clip((np.asarray(t) - t0) / (t1 - t0), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def wobble(t):
    """Handheld-like rotation after 20 s of rest: roll/pitch swings of 20–30° and a slow yaw."""
    on = ramp(t, 20.0, 22.0)
    return (on * 30 * DEG * np.sin(2 * np.pi * 0.3 * t), on * 20 * DEG * np.sin(2 * np.pi * 0.23 * t + 1.0),
            on * 40 * DEG * np.sin(2 * np.pi * 0.05 * t))


def tilt_error(out, log):
    """Roll/pitch error [rad] per sample (wrapped)."""
    return np.hypot(wrap_angle(np.asarray(out["roll"] - log["ref_roll"])),
                    wrap_angle(np.asarray(out["pitch"] - log["ref_pitch"])))


# -------------------------------------------------------------------------------------------- the two engines


@pytest.mark.parametrize("fb", [att.Feedback(0.7, 20.0), att.Feedback(0.5, 5.0, error="navigation", rest_bias=True),
                                att.Feedback(1.0, 3.0, bias_gain=0.05, adaptive=True),
                                att.Feedback(0.5, 4.0, error="navigation", bias_gain=0.02, adaptive=True,
                                             integration="rectangular"),
                                att.Feedback(1.0, 12.0, error="navigation", rest_bias=True, scale_gain=0.03,
                                             integration="rectangular")])
def test_fast_engine_equals_the_reference_loop(fb):
    log = sim_log(60, 100, wobble, bias=(0.3 * DEG, -0.2 * DEG, 0.1 * DEG), noise=0.01)
    rng = np.random.default_rng(1)
    log.index = pd.Index(log.index.to_numpy() + rng.uniform(-2e-3, 2e-3, len(log)), name="t")  # non-uniform
    pre = prepare.prepare(log, fb.integration or "trapezoidal", LAT)
    q_fast, b_fast = mechanization.closed_loop(pre, fb, engine="fast")
    q_ref, b_ref = mechanization.closed_loop(pre, fb, engine="reference")
    # the same rotation: the angle of q_fast ⊗ q_ref* below 1e-6 rad
    from imuvib import quaternion as quat
    d = quat.multiply(q_fast, quat.conjugate(q_ref))
    angle = 2 * np.arcsin(np.clip(np.linalg.norm(d[:, 1:], axis=1), 0, 1))
    assert angle.max() < 1e-6
    np.testing.assert_allclose(b_fast, b_ref, atol=1e-9)
    with pytest.raises(ValueError, match="engine"):
        mechanization.closed_loop(pre, fb, engine="gpu")


def test_invalid_parameters_raise_value_error():
    for kw in (dict(gain=-1.0), dict(rise_time=0.0), dict(bias_gain=-0.1), dict(scale_gain=-0.01), dict(error="body"),
               dict(integration="simpson"), dict(gain=float("inf"))):
        with pytest.raises(ValueError):
            att.Feedback(**kw)


# -------------------------------------------------------------------------------------------- bias and scale


def test_constant_gyro_bias_is_recovered_at_rest_and_by_the_integral_term():
    bias = np.array([0.4, -0.25, 0.3]) * DEG
    log = sim_log(120, 100, wobble, bias=bias, noise=0.002)
    # rest bias: estimated over the initial 20 s rest
    rest = att.mechanize(log, feedback=att.Feedback(0.5, 5.0, error="navigation", rest_bias=True))
    np.testing.assert_allclose(rest.loc[19.5, ["bias_x", "bias_y", "bias_z"]], bias, atol=0.01 * DEG)
    # the integral term alone, during the motion (no rest bias): x and y are observable through the tilt, and with
    # the yaw swings z as well, over the run
    pi = att.mechanize(log, feedback=att.Feedback(0.5, 5.0, bias_gain=0.05, error="navigation"))
    np.testing.assert_allclose(pi[["bias_x", "bias_y"]].iloc[-2000:].mean(), bias[:2], atol=0.05 * DEG)


def tumble(t):
    """Rest for 20 s, then a steady roll at 30 °/s (full turns) with a small pitch swing."""
    on = ramp(t, 20.0, 25.0)
    roll = np.cumsum(on) * (t[1] - t[0]) * 30 * DEG
    return roll, on * 10 * DEG * np.sin(2 * np.pi * 0.05 * t), np.zeros_like(t)


def test_scale_factor_error_is_bounded_by_the_loop():
    """A 2 % gyro scale-factor error while tumbling at 30 °/s: the open-loop roll error grows by 0.6 °/s, the loop
    keeps the tilt error bounded, within a small multiple of |s ω| / k (the steady error of a type-0 loop for a
    constant rate error s ω; the error vector turns with the body here, so that is only its scale) and not growing.
    (The loop does not estimate a scale factor; it only bounds its effect.)"""
    log = sim_log(200, 100, tumble)
    scaled = log.copy()
    scaled[att.GYRO] = log[att.GYRO].to_numpy() * 1.02
    k = 1.0
    fb = att.Feedback(k, 12.0, error="navigation")
    open_ = tilt_error(att.mechanize(scaled), log)
    closed = tilt_error(att.mechanize(scaled, feedback=fb), log)
    rate_error = 0.02 * np.linalg.norm(log[att.GYRO].to_numpy(), axis=1).max()
    t = log.index.to_numpy()
    assert open_[-5000:].max() > 20 * closed[-5000:].max()
    assert closed[t > 60].max() < 4 * rate_error / k
    assert closed[t > 150].max() < 1.2 * closed[(t > 60) & (t < 110)].max()


# -------------------------------------------------------------------------------------------- robustness


def test_scale_factor_error_is_recovered():
    """A known 2 % scale-factor error on the roll gyro while tumbling: the estimate converges to it (within 10 %), the
    axes that hardly turn stay near zero, and the tilt error falls well below the loop's without the estimate."""
    log = sim_log(300, 100, tumble)
    scaled = log.copy()
    scaled[att.GYRO] = log[att.GYRO].to_numpy() * np.array([1.02, 1.0, 1.0])
    fb = att.Feedback(1.0, 12.0, error="navigation", scale_gain=0.03)
    out = att.mechanize(scaled, feedback=fb)
    # the gyro reads (1 + 0.02) ω, the estimate removes s ω: s → 0.02 / 1.02 of the reading
    assert out["scale_x"].iloc[-1000:].mean() == pytest.approx(0.02 / 1.02, rel=0.1)
    assert abs(out["scale_y"].iloc[-1]) < 0.01 and abs(out["scale_z"].iloc[-1]) < 0.01
    without = att.mechanize(scaled, feedback=att.Feedback(1.0, 12.0, error="navigation"))
    t = log.index.to_numpy()
    assert tilt_error(out, log)[t > 200].max() < 0.2 * tilt_error(without, log)[t > 200].max()


def coordinated_turn(t, bank=30 * DEG, t_in=60.0, t_out=240.0, speed=50.0):
    """A long level turn at constant bank with the yaw rate ``g tan φ / V`` that keeps the specific force on body
    z (no sideslip), rolled in and out over 5 s."""
    phi = bank * (ramp(t, t_in, t_in + 5.0) - ramp(t, t_out, t_out + 5.0))
    yaw_rate = G * np.tan(phi) / speed
    yaw = np.cumsum(yaw_rate) * (t[1] - t[0])
    return phi, np.zeros_like(t), yaw


def turn_accel(t, speed=50.0, **kw):
    phi, _, yaw = coordinated_turn(t, **kw)
    a = G * np.tan(phi)  # centripetal, towards the turn's centre: perpendicular to the velocity (cos ψ, sin ψ, 0)
    return np.column_stack([-a * np.sin(yaw), a * np.cos(yaw), np.zeros_like(t)])


def test_coordinated_turn_specific_force_stays_on_body_z():
    log = sim_log(300, 50, coordinated_turn, turn_accel)
    f = log[att.ACC].to_numpy()
    assert np.abs(f[:, :2]).max() < 0.02 * G  # what makes the turn invisible to the accelerometers
    assert (-f[:, 2]).max() == pytest.approx(G / math.cos(30 * DEG), rel=1e-3)


def test_adaptive_gain_does_not_wind_up_through_a_long_turn():
    log = sim_log(400, 50, coordinated_turn, turn_accel, bias=(0.05 * DEG, -0.05 * DEG, 0.0), noise=0.001)
    after = (log.index > 245.0) & (log.index < 400.0)
    err = {}
    for adaptive in (False, True):
        out = att.mechanize(log, feedback=att.Feedback(0.7, 20.0, adaptive=adaptive))
        err[adaptive] = np.abs(wrap_angle(np.asarray(out["roll"] - log["ref_roll"])))
    assert err[True][after].max() <= err[False][after].max()
    # and inside the turn the paused loop keeps the gyro attitude, far better than the fixed gain
    turn = (log.index > 90.0) & (log.index < 240.0)
    assert np.sqrt(np.mean(err[True][turn] ** 2)) < 0.5 * np.sqrt(np.mean(err[False][turn] ** 2))


REC = att.Feedback(1.0, 12.0, error="navigation", rest_bias=True, integration="rectangular")


def _bounded(log, truth, fb=REC):
    """Tilt error of the loop on ``log`` scored against ``truth``'s reference."""
    return tilt_error(att.mechanize(log, feedback=fb), truth)


def test_tapping_and_motor_vibration_leave_the_loop_bounded():
    log = sim_log(120, 200, wobble, noise=0.002)
    base = _bounded(log, log)
    t = log.index.to_numpy()
    tapped = log.copy()
    # a tap on the case every second: ±5 g on two successive samples (the case moves and stops: zero mean)
    taps = (np.arange(len(t)) % 200 == 0) & (t > 30)
    for sign, sel in ((1.0, taps), (-1.0, np.roll(taps, 1))):
        tapped.loc[sel, "acc_x"] += sign * 5 * G
        tapped.loc[sel, "acc_z"] -= sign * 5 * G
    vib = log.copy()
    for i, c in enumerate(att.ACC):  # phone-motor buzz: 0.5 g at 83 Hz on the accelerometers, 1 °/s on the gyros
        vib[c] += 0.5 * G * np.sin(2 * np.pi * 83.0 * t + i)
    for i, c in enumerate(att.GYRO):
        vib[c] += 1 * DEG * np.sin(2 * np.pi * 83.0 * t + 2 * i)
    for disturbed in (tapped, vib):
        err = _bounded(disturbed, log)
        assert np.all(np.isfinite(err))
        assert err[t > 30].max() < base[t > 30].max() + 1.0 * DEG


def test_a_magnet_near_the_sensor_does_not_matter():
    log = sim_log(60, 100, wobble)
    log[["mag_x", "mag_y", "mag_z"]] = 20.0
    magnet = log.copy()
    magnet.loc[magnet.index > 30, ["mag_x", "mag_y", "mag_z"]] = 5000.0  # a magnet at the case: 100× Earth's field
    a, b = att.mechanize(log, feedback=REC), att.mechanize(magnet, feedback=REC)
    np.testing.assert_array_equal(a[["roll", "pitch", "yaw"]].to_numpy(), b[["roll", "pitch", "yaw"]].to_numpy())


def test_recovers_from_a_10_s_gap_without_a_larger_transient():
    log = sim_log(160, 100, wobble, bias=(0.1 * DEG, 0.1 * DEG, 0.0), noise=0.002)
    t = log.index.to_numpy()
    gap = log[(t < 80) | (t >= 90)]  # 10 s of samples lost
    err = _bounded(gap, gap)
    tg = gap.index.to_numpy()
    before = err[(tg > 30) & (tg < 80)].max()
    assert err[tg >= 90].max() <= max(before, 0.5 * DEG) * 1.5
    assert err[tg > 130].max() <= before * 1.5


def test_recovers_from_a_saturated_gyro():
    fast = lambda t: tuple(2.5 * np.asarray(a) for a in wobble(t))  # roll rate peaks near 140 °/s  # noqa: E731
    log = sim_log(160, 200, fast, noise=0.002)
    sat = log.copy()
    t = log.index.to_numpy()
    window = (t > 60) & (t < 62)
    sat.loc[window, att.GYRO] = np.clip(sat.loc[window, att.GYRO], -75 * DEG, 75 * DEG)  # clipped for 2 s
    clipped = float(np.abs(log.loc[window, att.GYRO].to_numpy() - sat.loc[window, att.GYRO].to_numpy()).max())
    assert clipped > 20 * DEG  # the saturation really happened
    err = _bounded(sat, log)
    before = err[(t > 30) & (t < 60)].max()
    # the clipped rate leaves an attitude jump the loop then removes: some tens of seconds later the error is back
    # to its size before the saturation
    assert err[t > 120].max() <= 1.5 * before
    assert np.all(np.isfinite(err))


def test_compiled_rest_bias_equals_the_numpy_one():
    log = sim_log(90, 100, wobble, bias=(0.3 * DEG, -0.2 * DEG, 0.1 * DEG), noise=0.003)
    t = log.index.to_numpy()
    pause = (t > 50) & (t < 55)  # a pause in the motion: the sensor held still for 5 s
    log.loc[pause, att.GYRO] = log.loc[pause, att.GYRO].to_numpy().mean(axis=0)
    pre = prepare.prepare(log)
    np.testing.assert_allclose(mechanization.bias_from_rest(pre, engine="fast"),
                               mechanization.bias_from_rest(pre, engine="reference"), atol=1e-12)


def test_compiled_open_loop_equals_the_numpy_scan():
    from imuvib import quaternion as quat
    from imuvib.attitude import fast, openloop

    log = sim_log(60, 100, wobble, noise=0.01)
    t = log.index.to_numpy()
    log = log[(t < 30) | (t > 31)]  # with a gap
    for rule in ("rectangular", "trapezoidal"):
        pre = prepare.prepare(log, rule)
        a, b = fast.open_loop_fast(pre, pre.gyro), openloop.open_loop(pre, pre.gyro)
        d = quat.multiply(a, quat.conjugate(b))
        assert (2 * np.arcsin(np.clip(np.linalg.norm(d[:, 1:], axis=1), 0, 1))).max() < 1e-9


def test_saturation_mask_marks_runs_at_the_rail_only():
    from imuvib.attitude import events

    g = np.zeros((20, 3))
    g[:, 0] = np.linspace(-1.0, 0.5, 20)
    g[5:9, 1] = 2.0  # 4 samples at the y rail
    g[12, 1] = 2.0  # a single sample at the rail: not a saturation
    g[15:17, 2] = -3.0  # 2 samples: shorter than SATURATION_RUN
    m = events.saturation_mask(g)
    assert m.tolist() == [i in range(5, 9) for i in range(20)]
    assert not events.saturation_mask(g * 0.01).any()  # below SATURATION_MIN_RATE no rail is recognised
    r = events.reset_mask(np.full(19, 0.01), g)
    assert np.flatnonzero(r).tolist() == [9]
