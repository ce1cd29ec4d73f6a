"""Tests of imuvib.attitude: exact synthetic motions, with scipy's Rotation and solve_ivp as oracles."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from imuvib import attitude as att
from imuvib.rotations import euler_to_dcm, wrap_angle

LAT = 50.08
G = att.normal_gravity(LAT)
W_IE = att.EARTH_RATE * np.array([math.cos(math.radians(LAT)), 0.0, -math.sin(math.radians(LAT))])
DEG = math.pi / 180


def make_log(t, c_bn, w_nb):
    """Log of a stationary-site motion: C_b^n (N,3,3) and body rate w.r.t. the N-frame (N,3) [rad/s]."""
    gyro = w_nb + np.einsum("nji,j->ni", c_bn, W_IE)  # the gyro also senses the Earth rate
    acc = np.einsum("nji,j->ni", c_bn, np.array([0.0, 0.0, -G]))
    log = pd.DataFrame(np.column_stack([gyro, acc]), index=pd.Index(t, name="t"), columns=att.GYRO + att.ACC)
    log.attrs["fs"] = 1.0 / (t[1] - t[0])
    return log


def est_dcm(out):
    return euler_to_dcm(out["roll"].to_numpy(), out["pitch"].to_numpy(), out["yaw"].to_numpy())


def max_angle_deg(c_est, c_true):
    """Largest rotation angle between two DCM series [°]."""
    return np.rad2deg(Rotation.from_matrix(np.einsum("nji,njk->nik", c_est, c_true)).magnitude().max())


# ------------------------------------------------------------------------------------------------ gravity


def test_normal_gravity_wgs84_equator_and_poles():
    assert att.normal_gravity(0.0) == pytest.approx(9.7803253359, abs=1e-10)
    assert att.normal_gravity(90.0) == pytest.approx(9.8321849378, abs=1e-9)
    assert att.normal_gravity(-90.0) == pytest.approx(9.8321849378, abs=1e-9)
    # free-air gradient ≈ −0.3086 mGal/m, i.e. −3.086e-6 s⁻²
    assert (att.normal_gravity(45.0, 1000.0) - att.normal_gravity(45.0)) / 1000.0 == pytest.approx(-3.086e-6, rel=0.01)
    g = att.normal_gravity(np.array([0.0, 45.0, 90.0]))
    assert np.all(np.diff(g) > 0)
    with pytest.raises(ValueError, match="latitude"):
        att.normal_gravity(91.0)


def test_earth_rate_value():
    assert att.EARTH_RATE == pytest.approx(2 * math.pi / 86164.0905, rel=1e-6)  # one sidereal day


# ------------------------------------------------------------------------------------------------ alignment


def test_coarse_alignment_recovers_known_roll_pitch():
    rng = np.random.default_rng(0)
    roll = rng.uniform(-math.pi * 0.99, math.pi * 0.99, 200)
    pitch = rng.uniform(-1.5, 1.5, 200)
    yaw = rng.uniform(-math.pi, math.pi, 200)
    f = np.einsum("nji,j->ni", euler_to_dcm(roll, pitch, yaw), np.array([0.0, 0.0, -9.81]))
    r, p = att.coarse_alignment(f)
    np.testing.assert_allclose(wrap_angle(r - roll), 0.0, atol=1e-12)
    np.testing.assert_allclose(p, pitch, atol=1e-12)
    r1, p1 = att.coarse_alignment([0.0, 0.0, -9.81])
    assert isinstance(r1, float) and r1 == 0.0 and p1 == 0.0
    r2, p2 = att.coarse_alignment(f[3] * 3.0)  # only the direction matters
    assert r2 == pytest.approx(roll[3]) and p2 == pytest.approx(pitch[3])
    with pytest.raises(ValueError, match="shape"):
        att.coarse_alignment(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN"):
        att.coarse_alignment([np.nan, 0, -9.8])


def test_initial_alignment_of_a_tilted_static_log():
    t = np.arange(2000) / 100.0
    c = np.repeat(euler_to_dcm(12 * DEG, -7 * DEG, 0.0)[None], len(t), axis=0)
    out = att.mechanize(make_log(t, c, np.zeros((len(t), 3))))
    al = out.attrs["alignment"]
    assert al["roll"] == pytest.approx(12 * DEG, abs=1e-12) and al["pitch"] == pytest.approx(-7 * DEG, abs=1e-12)
    assert al["samples"] == 1000  # the whole 10 s cap of rest
    np.testing.assert_allclose(out["acc_roll"], 12 * DEG, atol=1e-12)
    np.testing.assert_allclose(out["acc_pitch"], -7 * DEG, atol=1e-12)


# ------------------------------------------------------------------------------------------------ exact motions


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_constant_rate_about_each_axis(axis):
    fs, dur = 200.0, 20.0
    t = np.arange(int(dur * fs)) / fs
    w = np.zeros(3)
    w[axis] = 30 * DEG  # 600° in all: through the Euler singularity for pitch
    c0 = euler_to_dcm(3 * DEG, -2 * DEG, 10 * DEG)
    c = c0 @ Rotation.from_rotvec(t[:, None] * w).as_matrix()
    for rule in ("trapezoidal", "rectangular"):
        out = att.mechanize(make_log(t, c, np.tile(w, (len(t), 1))), integration=rule, heading_rad=10 * DEG)
        assert max_angle_deg(est_dcm(out), c) < 0.01, rule


def _pulse(t, t0, dur, angle):
    """Raised-cosine rate pulse turning by ``angle`` between t0 and t0 + dur [rad/s]."""
    s = (t - t0) / dur
    return np.where((s >= 0) & (s <= 1), angle / dur * (1 - np.cos(2 * math.pi * s)), 0.0)


def _pulse_angle(t, t0, dur, angle):
    s = np.clip((t - t0) / dur, 0, 1)
    return angle * (s - np.sin(2 * math.pi * s) / (2 * math.pi))


def test_sequential_rotations():
    fs = 200.0
    t = np.arange(int(9.0 * fs)) / fs
    # 90° about body x, then 90° about body y, then 90° about body z, each a smooth 2 s pulse after a 1 s rest
    starts = [1.0, 3.5, 6.0]
    w = np.column_stack([_pulse(t, s, 2.0, math.pi / 2) for s in starts])
    ang = [_pulse_angle(t, s, 2.0, math.pi / 2) for s in starts]
    rot = (Rotation.from_rotvec(np.column_stack([ang[0], 0 * t, 0 * t]))
           * Rotation.from_rotvec(np.column_stack([0 * t, ang[1], 0 * t]))
           * Rotation.from_rotvec(np.column_stack([0 * t, 0 * t, ang[2]])))
    c = rot.as_matrix()
    out = att.mechanize(make_log(t, c, w))
    assert max_angle_deg(est_dcm(out), c) < 0.01
    final = Rotation.from_euler("XYZ", [90, 90, 90], degrees=True).as_matrix()
    assert max_angle_deg(est_dcm(out)[-1:], final[None]) < 0.01


def _coning(t, beta, om):
    """Coning: q = (cos β/2, 0, sin β/2 cos Ωt, sin β/2 sin Ωt) and its exact body rate (2 q* ⊗ q̇)."""
    c, s = math.cos(beta / 2), math.sin(beta / 2)
    q = np.column_stack([np.full_like(t, c), 0 * t, s * np.cos(om * t), s * np.sin(om * t)])
    qd = np.column_stack([0 * t, 0 * t, -s * om * np.sin(om * t), s * om * np.cos(om * t)])
    w, x, y, z = q.T  # q* ⊗ qd, vector part, written out
    dw, dx, dy, dz = qd.T
    rate = 2 * np.column_stack([w * dx - x * dw - (y * dz - z * dy),
                                w * dy - y * dw - (z * dx - x * dz),
                                w * dz - z * dw - (x * dy - y * dx)])
    return Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix(), rate


def test_coning_motion():
    fs = 400.0
    t = np.arange(int(20 * fs)) / fs
    c, rate = _coning(t, 10 * DEG, 2 * math.pi * 1.0)
    out = att.mechanize(make_log(t, c, rate))
    # the accelerometer attitude follows the tilt too (lagging by the short moving average)
    assert max_angle_deg(est_dcm(out), c) < 0.01


def _truth_ode(t, w_fn):
    """C_b^n by a tight ODE solve of q̇ = ½ q ⊗ ω_ib − ½ ω_ie ⊗ q (an oracle independent of the mechanization)."""
    def rhs(tt, q):
        w = w_fn(tt)
        qw, qx, qy, qz = q
        body = 0.5 * np.array([-qx * w[0] - qy * w[1] - qz * w[2], qw * w[0] + qy * w[2] - qz * w[1],
                               qw * w[1] - qx * w[2] + qz * w[0], qw * w[2] + qx * w[1] - qy * w[0]])
        e = W_IE
        nav = 0.5 * np.array([-e[0] * qx - e[1] * qy - e[2] * qz, e[0] * qw + e[1] * qz - e[2] * qy,
                              e[1] * qw - e[0] * qz + e[2] * qx, e[2] * qw + e[0] * qy - e[1] * qx])
        return body - nav
    sol = solve_ivp(rhs, (t[0], t[-1]), [1.0, 0, 0, 0], t_eval=t, rtol=1e-12, atol=1e-13, method="DOP853")
    q = sol.y.T
    return Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()


def test_convergence_order_rectangular_vs_trapezoidal():
    def w_fn(tt):
        return np.array([0.8 * np.sin(1.3 * tt), 0.6 * np.cos(2.1 * tt), 0.5 * np.sin(0.7 * tt + 0.3)])

    errs = {"rectangular": [], "trapezoidal": []}
    rates = [25.0, 50.0, 100.0, 200.0]
    for fs in rates:
        t = np.arange(int(10 * fs) + 1) / fs
        c = _truth_ode(t, w_fn)
        gyro = np.array([w_fn(tt) for tt in t])
        acc = np.einsum("nji,j->ni", c, np.array([0.0, 0.0, -G]))
        log = pd.DataFrame(np.column_stack([gyro, acc]), index=pd.Index(t, name="t"), columns=att.GYRO + att.ACC)
        log.attrs["fs"] = fs
        for rule in errs:
            out = att.mechanize(log, integration=rule)
            errs[rule].append(max_angle_deg(est_dcm(out)[-1:], c[-1:]))
    slope = {r: np.polyfit(np.log(1 / np.array(rates)), np.log(e), 1)[0] for r, e in errs.items()}
    assert 0.85 < slope["rectangular"] < 1.15, errs
    assert 1.85 < slope["trapezoidal"] < 2.15, errs
    assert errs["trapezoidal"][-1] < errs["rectangular"][-1] / 10


# ------------------------------------------------------------------------------------------------ Earth rate


def test_static_log_drifts_at_the_earth_rate_when_the_gyro_does_not_sense_it():
    fs = 10.0
    t = np.arange(int(3600 * fs)) / fs
    n = len(t)
    log = pd.DataFrame(np.column_stack([np.zeros((n, 3)), np.tile([0, 0, -G], (n, 1))]),
                       index=pd.Index(t, name="t"), columns=att.GYRO + att.ACC)
    log.attrs["fs"] = fs
    out = att.mechanize(log)
    # removing the Earth rate the gyro did not measure turns the N-frame attitude by −ω_ie t
    c_true = Rotation.from_rotvec(-t[:, None] * W_IE).as_matrix()
    assert max_angle_deg(est_dcm(out), c_true) < 1e-7
    # initial roll rate −Ω cos L ≈ −9.66 °/h, yaw rate +Ω sin L ≈ +11.54 °/h
    i = int(60 * fs)
    assert np.rad2deg(out["roll"].iloc[i]) * 60 == pytest.approx(-15.041 * math.cos(math.radians(LAT)), rel=1e-3)
    assert np.rad2deg(out["yaw"].iloc[i]) * 60 == pytest.approx(15.041 * math.sin(math.radians(LAT)), rel=1e-3)


def test_static_log_sensing_the_earth_rate_stays_put():
    fs = 10.0
    t = np.arange(int(3600 * fs)) / fs
    c = np.repeat(euler_to_dcm(5 * DEG, 2 * DEG, 30 * DEG)[None], len(t), axis=0)
    out = att.mechanize(make_log(t, c, np.zeros((len(t), 3))), heading_rad=30 * DEG, latitude_deg=LAT)
    assert max_angle_deg(est_dcm(out), c) < 1e-6


# ------------------------------------------------------------------------------------------------ inputs


def _static(n=500, fs=100.0):
    t = np.arange(n) / fs
    return make_log(t, np.repeat(np.eye(3)[None], n, axis=0), np.zeros((n, 3)))


def test_nan_and_missing_column_give_clear_errors():
    log = _static()
    bad = log.copy()
    bad.iloc[17, bad.columns.get_loc("gyro_y")] = np.nan
    with pytest.raises(ValueError, match="gyro_y.*row 17"):
        att.mechanize(bad)
    with pytest.raises(ValueError, match="acc_z"):
        att.mechanize(log.drop(columns="acc_z"))
    with pytest.raises(ValueError, match="strictly increasing"):
        att.mechanize(log.iloc[::-1])
    with pytest.raises(ValueError, match="integration"):
        att.mechanize(log, integration="simpson")
    with pytest.raises(ValueError, match="DataFrame"):
        att.mechanize(log.to_numpy())
    with pytest.raises(ValueError, match="calibration"):
        att.mechanize(log, calibration={"gyro": np.eye(2)})
    with pytest.raises(ValueError, match="apply"):
        att.mechanize(log, gyro_filter=object())


class _Scale:
    """Stand-in filter: multiplies the signal."""

    def __init__(self, k):
        self.k = k

    def apply(self, x, axis=0):
        return np.asarray(x) * self.k


def test_filters_are_applied_to_their_own_sensor():
    fs = 100.0
    t = np.arange(1000) / fs
    w = np.array([20 * DEG, 0, 0])
    c = Rotation.from_rotvec(t[:, None] * w).as_matrix()
    log = make_log(t, c, np.tile(w, (len(t), 1)))
    base = att.mechanize(log)
    same = att.mechanize(log, gyro_filter=_Scale(1.0), acc_filter=_Scale(1.0))
    np.testing.assert_allclose(same.to_numpy(), base.to_numpy(), atol=1e-12)
    dead = att.mechanize(log, gyro_filter=_Scale(0.0))  # no rotation sensed: only the Earth-rate removal moves it
    assert np.ptp(dead["roll"]) < 1e-3
    assert dead["roll"].iloc[0] == pytest.approx(dead.attrs["alignment"]["roll"], abs=1e-12)
    np.testing.assert_allclose(dead["acc_roll"], base["acc_roll"], atol=1e-12)

    class Shrink:
        def apply(self, x, axis=0):
            return x[:-1]
    with pytest.raises(ValueError, match="shape"):
        att.mechanize(log, acc_filter=Shrink())


def test_calibration_matrix_is_applied():
    fs = 100.0
    t = np.arange(1000) / fs
    w = np.array([0, 0, 15 * DEG])
    c = Rotation.from_rotvec(t[:, None] * w).as_matrix()
    log = make_log(t, c, np.tile(w, (len(t), 1)))
    base = att.mechanize(log)
    ident = att.mechanize(log, calibration={"gyro": np.eye(3), "acc": np.eye(3)})
    np.testing.assert_array_equal(ident.to_numpy(), base.to_numpy())
    m = np.array([[1.0, 0.02, 0.0], [0.0, 0.98, 0.01], [0.0, 0.0, 2.0]])  # misalignment and scale
    b = np.array([0.001, -0.002, 0.003])
    cal = att.mechanize(log, calibration={"gyro": m, "gyro_bias": b, "acc": m.T})
    manual = log.copy()
    manual[att.GYRO] = (log[att.GYRO].to_numpy() - b) @ m.T
    manual[att.ACC] = log[att.ACC].to_numpy() @ m
    np.testing.assert_allclose(cal.to_numpy(), att.mechanize(manual).to_numpy(), atol=1e-12)
    # doubling the z gyro scale doubles the yaw (up to the Earth rate it also doubles: < 1e-3 rad in 10 s)
    double = att.mechanize(log, calibration={"gyro": np.diag([1.0, 1.0, 2.0])})
    np.testing.assert_allclose(np.unwrap(double["yaw"]), 2 * np.unwrap(base["yaw"]), atol=1e-3)


# ------------------------------------------------------------------------------------------------ scoring


def test_rms_error_pools_wraps_and_skips_nan():
    idx = pd.Index(np.arange(4.0), name="t")
    est = pd.DataFrame({"roll": [0.1] * 4, "pitch": [0.2] * 4, "yaw": [math.pi - 0.01] * 4,
                        "acc_roll": [0.0] * 4, "acc_pitch": [0.3] * 4}, index=idx)
    ref = pd.DataFrame({"ref_roll": [0.0] * 4, "ref_pitch": [0.0, 0.0, 0.0, np.nan], "ref_yaw": [-math.pi + 0.01] * 4},
                       index=idx)
    assert att.rms_error(est, ref, "roll") == pytest.approx(0.1)
    assert att.rms_error(est, ref) == pytest.approx(math.sqrt((4 * 0.01 + 3 * 0.04) / 7))
    assert att.rms_error(est, ref, "yaw") == pytest.approx(0.02)
    assert att.rms_error(est, ref, ("pitch",), source="acc") == pytest.approx(0.3)
    with pytest.raises(ValueError, match="yaw"):
        att.rms_error(est, ref, ("yaw",), source="acc")
    with pytest.raises(ValueError, match="angle"):
        att.rms_error(est, ref, ("heading",))


def test_reference_angles_auto_falls_back_to_initial_alignment():
    log = _static()
    out = att.mechanize(log, heading_rad=0.3)
    ref = att.reference_angles(log, out)
    assert ref.attrs["kind"] == "initial"
    np.testing.assert_allclose(ref["yaw"], 0.3)
    with pytest.raises(ValueError, match="reference columns"):
        att.reference_angles(log, out, "log")


def test_initial_heading_from_reference_or_zero():
    t = np.arange(5) / 100.0
    log = pd.DataFrame({"ref_yaw": [np.nan, 0.5, 0.6, 0.7, 0.8]}, index=t)
    assert att.initial_heading(log) == 0.5
    assert att.initial_heading(pd.DataFrame({"gyro_x": np.zeros(5)}, index=t)) == 0.0
    assert att.initial_heading(pd.DataFrame({"ref_yaw": np.full(5, np.nan)}, index=t)) == 0.0


def test_heading0_is_the_deprecated_name_of_heading_rad():
    t = np.arange(0, 5, 0.01)
    log = make_log(t, np.tile(np.eye(3), (len(t), 1, 1)), np.zeros((len(t), 3)))
    new = att.mechanize(log, heading_rad=0.3)
    with pytest.warns(DeprecationWarning, match="heading_rad"):
        old = att.mechanize(log, heading0=0.3)
    assert np.array_equal(new["yaw"].to_numpy(), old["yaw"].to_numpy())
    with pytest.raises(TypeError, match="not both"):
        att.mechanize(log, heading0=0.3, heading_rad=0.2)
    with pytest.raises(TypeError, match="Feedback"):
        att.mechanize(log, feedback="recommended")
