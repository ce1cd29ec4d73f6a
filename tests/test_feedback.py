"""Tests of the drift-correction feedback: Feedback, loop_poles, tune_feedback (and BROAD when present)."""

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import signal

from imuvib import attitude as att

DEG = math.pi / 180
G = att.normal_gravity(50.08)
W_IE = att.earth_rate_ned(50.08)
BROAD = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "data" / "broad"


def static_log(duration, fs, bias=(0.0, 0.0, 0.0), kick=None, noise=0.0, seed=0):
    """Level static log; the gyro senses the Earth rate plus ``bias`` [rad/s]; ``kick=(t, axis, angle)`` adds a
    one-sample rate impulse that turns the gyro attitude by ``angle`` [rad] without moving the sensor."""
    n = int(round(duration * fs))
    t = np.arange(n) / fs
    gyro = np.tile(W_IE + np.asarray(bias), (n, 1))
    if kick is not None:
        tk, axis, angle = kick
        i = int(round(tk * fs))
        # with the rectangular rule this sample's increment is exactly `angle` (the trapezoidal rule halves it
        # over two samples)
        gyro[i, axis] += angle * fs
    acc = np.tile([0.0, 0.0, -G], (n, 1))
    if noise:
        rng = np.random.default_rng(seed)
        gyro = gyro + noise * rng.standard_normal((n, 3))
    log = pd.DataFrame(np.column_stack([gyro, acc]), index=pd.Index(t, name="t"), columns=att.GYRO + att.ACC)
    log.attrs["fs"] = fs
    return log


# -------------------------------------------------------------------------------------------- parameters


def test_invalid_parameters_raise():
    with pytest.raises(ValueError, match="gain"):
        att.Feedback(gain=-0.1)
    with pytest.raises(ValueError, match="rise_time"):
        att.Feedback(rise_time=0.0)
    with pytest.raises(ValueError, match="rise_time"):
        att.Feedback(rise_time=-3.0)
    with pytest.raises(ValueError, match="bias_gain"):
        att.Feedback(bias_gain=-1.0)
    with pytest.raises(ValueError, match="error"):
        att.Feedback(error="body")
    with pytest.raises(ValueError, match="gain"):
        att.Feedback(gain=float("nan"))
    with pytest.raises(ValueError, match="rise_time"):
        att.loop_poles(0.7, 0.0, 100.0)
    with pytest.raises(ValueError, match="gain"):
        att.loop_poles(-1.0, 10.0, 100.0)
    with pytest.raises(TypeError, match="feedback"):
        att.mechanize(static_log(2, 50), feedback=0.7)
    with pytest.raises(ValueError, match="angles"):
        att.tune_feedback(static_log(2, 50), gains=[0.1], rise_times=[1.0], angles=("yaw",))


def test_defaults_are_the_thesis_values():
    fb = att.Feedback()
    assert (fb.gain, fb.rise_time, fb.bias_gain, fb.adaptive, fb.error) == (0.7, 20.0, 0.0, False, "euler")
    assert fb.a == pytest.approx(math.log(9) / 20.0)
    # ζ of the thesis's k = 0.7, Tr = 12 s (the notes quote ≈ 0.26)
    assert att.Feedback(0.7, 12.0).damping == pytest.approx(0.256, abs=0.002)


@pytest.mark.parametrize("rise_time,fs", [(20.0, 100.0), (2.0, 320.0), (0.5, 50.0)])
def test_rise_time_relation_on_a_step(rise_time, fs):
    b, a = att.Feedback(0.7, rise_time).discrete(fs)
    n = int(6 * rise_time * fs)
    y = signal.lfilter(b, a, np.ones(n))
    t = np.arange(n) / fs
    t10 = np.interp(0.1, y, t)
    t90 = np.interp(0.9, y, t)
    assert t90 - t10 == pytest.approx(rise_time, abs=1.5 / fs)
    assert y[-1] == pytest.approx(1.0, abs=1e-5)  # unit DC gain


# -------------------------------------------------------------------------------------------- equivalences


def test_feedback_off_equals_open_loop_exactly():
    log = static_log(30, 100, bias=(0.01, -0.02, 0.005), noise=0.002)
    open_ = att.mechanize(log)
    for error in ("euler", "navigation"):
        off = att.mechanize(log, feedback=att.Feedback(0.0, 5.0, error=error))
        np.testing.assert_array_equal(off[["roll", "pitch", "yaw", "acc_roll", "acc_pitch"]].to_numpy(),
                                      open_[["roll", "pitch", "yaw", "acc_roll", "acc_pitch"]].to_numpy())


def test_adaptive_gain_is_zero_under_large_specific_force():
    log = static_log(20, 100, bias=(0.02, 0.01, 0.0))
    log[att.ACC] *= 1.5  # |f| = 1.5 g throughout: the adaptive weight is 0, the loop is open
    open_ = att.mechanize(log)
    adapt = att.mechanize(log, feedback=att.Feedback(1.0, 2.0, adaptive=True))
    np.testing.assert_array_equal(adapt[["roll", "pitch", "yaw"]].to_numpy(), open_[["roll", "pitch", "yaw"]].to_numpy())
    fixed = att.mechanize(log, feedback=att.Feedback(1.0, 2.0))
    assert np.abs(fixed["roll"]).iloc[-1] < 0.5 * np.abs(open_["roll"]).iloc[-1]


@pytest.mark.parametrize("error", ["euler", "navigation"])
def test_tune_feedback_equals_mechanize(error):
    fs = 50.0
    n = 1500
    log = static_log(n / fs, fs, bias=(0.05 * DEG, -0.03 * DEG, 0.02 * DEG), noise=0.003)
    log["ref_roll"], log["ref_pitch"], log["ref_yaw"] = 0.0, 0.0, 0.0
    gains, rts = [0.2, 1.0], [1.0, 8.0]
    tab = att.tune_feedback(log, gains=gains, rise_times=rts, error=error, bias_gain=0.01)
    assert tab.shape[0] == 4
    for g in gains:
        for r in rts:
            out = att.mechanize(log, feedback=att.Feedback(g, r, error=error, bias_gain=0.01))
            assert tab.loc[(g, r), "rms"] == pytest.approx(att.rms_error(out, log), rel=1e-9)
            assert tab.loc[(g, r), "roll"] == pytest.approx(att.rms_error(out, log, "roll"), rel=1e-9)
    best = tab.attrs["best"]
    assert tab.loc[(best["gain"], best["rise_time"]), "rms"] == tab["rms"].min()


# -------------------------------------------------------------------------------------------- the loop


def _linear_sim(gain, rise_time, fs, n, eps0=1.0, bias_gain=0.0, drift=0.0):
    """Direct simulation of the documented linear loop (one axis)."""
    T = 1 / fs
    al = math.exp(-math.log(9) / rise_time * T)
    eps, x, b = eps0, 0.0, 0.0
    out = []
    for _ in range(n):
        eps = eps + T * (gain * x - b + drift)
        x = al * x - (1 - al) * eps
        b = b - bias_gain * T * x
        out.append((eps, x, b))
    return np.array(out)


@pytest.mark.parametrize("gain,rise_time,fs,bias_gain", [(0.7, 12.0, 100.0, 0.0), (5.0, 1.0, 50.0, 0.0),
                                                         (0.3, 4.0, 100.0, 0.02), (2000.0, 0.05, 100.0, 0.0)])
def test_loop_poles_match_a_direct_linear_simulation(gain, rise_time, fs, bias_gain):
    z = att.loop_poles(gain, rise_time, fs, bias_gain=bias_gain)
    order = len(z)
    assert order == (3 if bias_gain else 2)
    # the simulated error obeys a linear recurrence whose characteristic roots are the poles: fit it
    sim = _linear_sim(gain, rise_time, fs, 10 if np.abs(z[0]) > 1 else 200, bias_gain=bias_gain)[:, 0]
    rows = np.column_stack([sim[i:len(sim) - order + i] for i in range(order)])
    coef, *_ = np.linalg.lstsq(rows, sim[order:], rcond=None)
    roots = np.roots(np.concatenate([[1.0], -coef[::-1]]))
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(z), atol=1e-6)
    # and the long-run behaviour: a stable loop decays, an unstable one grows
    long = np.abs(_linear_sim(gain, rise_time, fs, 100 if np.abs(z[0]) > 1 else 20000, bias_gain=bias_gain)[:, 0])
    if np.abs(z[0]) < 1:
        assert long[-1000:].max() < 0.05
    else:
        assert long[-1] > 1e6


def test_loop_poles_continuous_limit_and_oscillation_onset():
    k, tr = 0.7, 12.0
    a = math.log(9) / tr
    s = np.log(att.loop_poles(k, tr, 10000.0)) * 10000.0
    roots = np.roots([1.0, a, a * k])
    np.testing.assert_allclose(np.sort_complex(s), np.sort_complex(roots), rtol=1e-3)
    # complex poles (oscillation) only above k = a/4
    assert np.all(np.isreal(att.loop_poles(0.9 * a / 4, tr, 100.0)))
    assert np.any(np.iscomplex(att.loop_poles(1.1 * a / 4, tr, 100.0)))
    assert len(att.loop_poles(0.3, 4.0, 100.0, bias_gain=0.01)) == 3


@pytest.mark.parametrize("error", ["euler", "navigation"])
def test_mechanize_follows_the_linear_loop_after_a_kick(error):
    fs, k, tr = 50.0, 0.5, 3.0
    kick = 0.5 * DEG
    log = static_log(60, fs, kick=(2.0, 0, kick))
    out = att.mechanize(log, feedback=att.Feedback(k, tr, error=error), integration="rectangular")
    i0 = int(2.0 * fs)
    roll = out["roll"].to_numpy()[i0:]
    pred = _linear_sim(k, tr, fs, len(roll), eps0=roll[0])[:, 0]  # its first step is the kick sample itself
    assert roll[0] == pytest.approx(kick, rel=1e-3)
    np.testing.assert_allclose(roll, pred, atol=2e-3 * kick)  # small-angle: the nonlinear loop is the linear one
    assert abs(roll[-1]) < 0.02 * kick


@pytest.mark.parametrize("error", ["euler", "navigation"])
def test_proportional_loop_leaves_bias_over_gain_and_the_integral_removes_it(error):
    fs = 50.0
    bias = np.array([0.5, -0.3, 0.0]) * DEG
    log = static_log(400, fs, bias=bias)
    k, tr = 0.5, 2.0
    p_only = att.mechanize(log, feedback=att.Feedback(k, tr, error=error))
    # type-0 loop: the steady attitude error is bias/k (roll from x, pitch from y)
    assert p_only["roll"].iloc[-1] == pytest.approx(bias[0] / k, rel=0.01)
    assert p_only["pitch"].iloc[-1] == pytest.approx(bias[1] / k, rel=0.01)
    pi = att.mechanize(log, feedback=att.Feedback(k, tr, bias_gain=0.1, error=error))
    np.testing.assert_allclose(pi[["bias_x", "bias_y"]].iloc[-1], bias[:2], rtol=0.01)
    assert abs(pi["roll"].iloc[-1]) < 0.01 * abs(bias[0] / k)


def test_rest_bias_estimates_the_bias_at_rest():
    bias = np.array([0.3, -0.2, 0.4]) * DEG
    log = static_log(30, 100, bias=bias, noise=0.002)
    out = att.mechanize(log, feedback=att.Feedback(0.3, 4.0, error="navigation", rest_bias=True))
    np.testing.assert_allclose(out[["bias_x", "bias_y", "bias_z"]].iloc[-1], bias, atol=0.02 * DEG)
    assert abs(out["yaw"].iloc[-1]) < 0.05 * DEG  # yaw is unobservable, but the bias is gone


def test_rest_mask_detects_rest_and_motion():
    fs = 100.0
    n = 1000
    gyro = np.zeros((n, 3))
    gyro[500:700, 0] = 0.5  # rotating
    acc = np.tile([0.0, 0.0, -G], (n, 1))
    m = att.rest_mask(gyro, acc, fs)
    assert not m[:149].any() and m[151:500].all()  # on after 1.5 s of rest
    assert not m[500:700].any() and m[-10:].all()


# -------------------------------------------------------------------------------------------- BROAD


@pytest.mark.skipif(not BROAD.is_dir(), reason="BROAD trials not available")
def test_recommended_preset_on_broad():
    from imuvib import broad
    scores = [broad.inclination_rmse(att.mechanize(log, feedback=att.Feedback.recommended()), log)
              for log in (broad.load_trial(p) for p in broad.trials(BROAD).values())]
    assert len(scores) == 4
    assert np.rad2deg(np.mean(scores)) < 1.0


def test_nonuniform_sampling_engines_agree():
    log = static_log(20, 50, bias=(0.02, -0.01, 0.0), noise=0.002)
    rng = np.random.default_rng(3)
    t = np.arange(len(log)) / 50.0 + rng.uniform(-0.004, 0.004, len(log))
    log.index = pd.Index(t, name="t")
    log["ref_roll"], log["ref_pitch"], log["ref_yaw"] = 0.0, 0.0, 0.0
    open_ = att.mechanize(log)
    off = att.mechanize(log, feedback=att.Feedback(0.0, 2.0))
    np.testing.assert_array_equal(off["roll"].to_numpy(), open_["roll"].to_numpy())
    for error in ("euler", "navigation"):
        tab = att.tune_feedback(log, gains=[0.5], rise_times=[2.0], error=error)
        out = att.mechanize(log, feedback=att.Feedback(0.5, 2.0, error=error))
        assert tab["rms"].iloc[0] == pytest.approx(att.rms_error(out, log), rel=1e-9)
        assert abs(out["roll"].iloc[-1]) < 0.5 * abs(open_["roll"].iloc[-1])
