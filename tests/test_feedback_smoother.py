"""The after-the-fact estimate, ``mechanize(..., smoother=True)`` (issue 29 item 1), against closed forms.

The logs are simulated from a known attitude history (:func:`imuvib.simulate.kinematics`), so the truth does not
come from the code under test. The closed forms are those of the linearised loop ``s² + a s + a k``: a constant gyro
bias ``b`` leaves the causal loop at the tilt error ``b/k``; a tilt ramp of rate ``r`` that only the accelerometer
sees leaves it ``r/k`` behind. Run in reverse time the same loop settles at ``−b/k`` and ``r/k`` ahead.
"""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from imuvib import attitude as att
from imuvib import quaternion as quat
from imuvib.attitude import mechanization, prepare
from imuvib.attitude.smoother import reverse_prepared, smooth
from imuvib.rotations import wrap_angle
from imuvib.simulate import kinematics

DEG = math.pi / 180
LAT = 50.08


def _log(t, gyro, acc, ang, fs):
    log = pd.DataFrame(np.column_stack([gyro, acc, ang]), index=pd.Index(t - t[0], name="t"),
                       columns=att.GYRO + att.ACC + ["ref_roll", "ref_pitch", "ref_yaw"])
    log.attrs["fs"] = fs
    return log


def _roll(q):
    return quat.to_euler(q)[0]


def _angle(p, q):
    """Rotation angle [rad] between attitudes, per sample."""
    d = quat.multiply(p, quat.conjugate(q))
    return 2 * np.arcsin(np.clip(np.linalg.norm(d[:, 1:], axis=1), 0, 1))


def wobble(t):
    on = np.clip((t - 5.0) / 2.0, 0, 1)
    return (on * 25 * DEG * np.sin(2 * np.pi * 0.3 * t), on * 15 * DEG * np.sin(2 * np.pi * 0.23 * t + 1.0),
            on * 40 * DEG * np.sin(2 * np.pi * 0.05 * t))


@pytest.mark.parametrize("rule", ["rectangular", "trapezoidal"])
def test_backward_pass_retraces_the_forward_integration(rule):
    # without a correction the reversed log, started at the last attitude, must give back every attitude
    n, fs = 3000, 100.0
    t, gyro, acc, ang = kinematics(n, fs, wobble, lat_deg=LAT)
    gyro = gyro + 0.01 * np.random.default_rng(0).standard_normal(gyro.shape)
    pre = prepare.prepare(_log(t, gyro, acc, ang, fs), rule, LAT)
    from imuvib.attitude.fast import open_loop_fast
    qf = open_loop_fast(pre, pre.gyro)
    rev = reverse_prepared(pre, qf[-1])
    qb = open_loop_fast(rev, rev.gyro)[::-1]
    assert _angle(qf, qb).max() < 1e-9
    assert _angle(qf, quat.from_euler(*ang.T)).max() > 0.005  # the noise made the open loop drift: not trivial


def test_constant_bias_forward_settles_at_b_over_k_backward_at_minus_b_over_k_smoothed_at_zero():
    n, fs = 10000, 50.0
    t, gyro, acc, ang = kinematics(n, fs, lambda t: (0 * t, 0 * t, 0 * t), lat_deg=LAT)
    b = np.array([0.5, -0.3, 0.0]) * DEG
    log = _log(t, gyro + b, acc, ang, fs)
    fb = att.Feedback(0.5, 2.0, error="navigation")
    res = smooth(prepare.prepare(log, "trapezoidal", LAT), fb)
    mid = slice(n // 5, 4 * n // 5)
    roll_f, roll_b = _roll(res.forward)[mid], _roll(res.backward)[mid]
    pitch_f = quat.to_euler(res.forward)[1][mid]
    np.testing.assert_allclose(roll_f, b[0] / fb.gain, rtol=0.01)
    np.testing.assert_allclose(pitch_f, b[1] / fb.gain, rtol=0.01)
    np.testing.assert_allclose(roll_b, -b[0] / fb.gain, rtol=0.01)
    err = _angle(res.smoothed[mid], quat.from_euler(*ang[mid].T))
    assert err.max() < 0.01 * np.hypot(*b[:2]) / fb.gain
    out = att.mechanize(log, feedback=fb, smoother=True)
    np.testing.assert_allclose(out["roll"].to_numpy(), _roll(res.smoothed), atol=1e-12)
    assert out.attrs["smoother"]["causal"] is False


def test_tilt_ramp_seen_by_the_accelerometer_only_lags_r_over_k_and_the_smoother_removes_the_lag():
    n, fs = 12000, 50.0
    r = 0.2 * DEG  # roll rate [rad/s] from t = 20 s
    t, gyro, acc, ang = kinematics(n, fs, lambda t: (r * np.clip(t - 20.0, 0, None), 0 * t, 0 * t), lat_deg=LAT)
    blind = gyro.copy()
    blind[:, 0] -= np.where(t > 20.0, r, 0.0)  # pure roll at zero pitch: the body x rate is dφ/dt; take it away
    log = _log(t, blind, acc, ang, fs)
    fb = att.Feedback(0.5, 2.0, error="navigation")
    res = smooth(prepare.prepare(log, "trapezoidal", LAT), fb)
    mid = slice(n // 3, 5 * n // 6)
    lag_f = wrap_angle(ang[mid, 0] - _roll(res.forward)[mid])
    lag_b = wrap_angle(ang[mid, 0] - _roll(res.backward)[mid])
    np.testing.assert_allclose(lag_f, r / fb.gain, rtol=0.02)
    np.testing.assert_allclose(lag_b, -r / fb.gain, rtol=0.02)
    err = np.abs(wrap_angle(ang[mid, 0] - _roll(res.smoothed)[mid]))
    assert err.max() < 0.02 * r / fb.gain


def test_forward_pass_is_the_causal_loop_and_the_passes_meet_at_the_last_sample():
    n, fs = 4000, 100.0
    t, gyro, acc, ang = kinematics(n, fs, wobble, lat_deg=LAT)
    log = _log(t, gyro + np.array([0.2, -0.1, 0.3]) * DEG, acc, ang, fs)
    rec = att.Feedback.recommended()
    pre = prepare.prepare(log, rec.integration, LAT)
    res = smooth(pre, rec)
    q_causal, _ = mechanization.closed_loop(pre, dataclasses.replace(rec, scale_gain=0.0))
    np.testing.assert_array_equal(res.forward, q_causal)
    assert _angle(res.backward[-1:], res.forward[-1:])[0] < 1e-12
    assert _angle(res.backward, res.forward).max() > 1e-4  # the backward pass is not a copy


def test_causal_loop_uses_no_future_sample_and_the_smoother_does():
    n, fs = 4000, 100.0
    t, gyro, acc, ang = kinematics(n, fs, wobble, lat_deg=LAT)
    rng = np.random.default_rng(4)
    gyro = gyro + 0.005 * rng.standard_normal(gyro.shape)
    log = _log(t, gyro, acc, ang, fs)
    other = log.copy()
    cut = n // 2
    other.iloc[cut:, :6] += 0.5 * rng.standard_normal((n - cut, 6))  # a different future
    rec = att.Feedback.recommended()
    for fb in (rec, att.Feedback(0.7, 8.0, adaptive=True, bias_gain=0.01), dataclasses.replace(rec, vibration=True)):
        a, b = att.mechanize(log, feedback=fb), att.mechanize(other, feedback=fb)
        np.testing.assert_array_equal(a.iloc[:cut].to_numpy(), b.iloc[:cut].to_numpy())
        assert not np.array_equal(a.iloc[cut:].to_numpy(), b.iloc[cut:].to_numpy())
    sa, sb = att.mechanize(log, feedback=rec, smoother=True), att.mechanize(other, feedback=rec, smoother=True)
    assert np.abs(sa["roll"].iloc[:cut].to_numpy() - sb["roll"].iloc[:cut].to_numpy()).max() > 1e-6


def test_smoother_needs_a_feedback_and_a_valid_cutoff():
    n, fs = 500, 50.0
    t, gyro, acc, ang = kinematics(n, fs, wobble, lat_deg=LAT)
    log = _log(t, gyro, acc, ang, fs)
    with pytest.raises(ValueError, match="needs a feedback"):
        att.mechanize(log, smoother=True)
    pre = prepare.prepare(log, "trapezoidal", LAT)
    from imuvib.attitude.smoother import zero_phase_correction
    with pytest.raises(ValueError, match="cutoff"):
        zero_phase_correction(pre, np.tile(pre.q0, (n, 1)), cutoff=30.0)


def test_score_smoother_equals_mechanize_at_each_cutoff_and_leave_one_out_reads_it():
    fs = 50.0
    logs = {}
    for i, amp in enumerate((1.0, 0.6, 1.4)):
        t, gyro, acc, ang = kinematics(1500, fs, lambda t, a=amp: tuple(a * x for x in wobble(t)), lat_deg=LAT)
        logs[f"log{i}"] = _log(t, gyro + np.array([0.3, -0.2, 0.1]) * DEG * amp, acc, ang, fs)
    fb = att.Feedback(0.7, 8.0, error="navigation", rest_bias=True)

    def score(est, log):
        return att.rms_error(est, log)

    tab = att.score_smoother(logs, fb, (0.05, 0.2), score)
    assert tab.shape == (2, 3)
    for name, log in logs.items():
        for fc in (0.05, 0.2):
            out = att.mechanize(log, feedback=fb, smoother=fc, latitude_deg=50.08)
            assert tab.loc[fc, name] == pytest.approx(score(out, log), rel=1e-12)
    loo = att.leave_one_out(tab)
    assert set(loo["choice"]) <= {0.05, 0.2}
    with pytest.raises(ValueError, match="smoother must be"):
        att.mechanize(logs["log0"], feedback=fb, smoother="yes")


def test_bootstrap_interval_of_the_mean_over_trials():
    from imuvib.chapters.feedback_tuning import bootstrap_mean
    assert bootstrap_mean([0.5, 0.5, 0.5]) == (0.5, 0.5)
    lo, hi = bootstrap_mean([0.0, 1.0], n=4000, level=0.5)
    # the mean of two draws is 0, 0.5 or 1 with probabilities 1/4, 1/2, 1/4: the central half is {0.5}
    assert lo == 0.5 and hi == 0.5
    lo, hi = bootstrap_mean(np.arange(10.0), n=4000, level=0.9)
    se = np.std(np.arange(10.0)) / np.sqrt(10)
    assert lo == pytest.approx(4.5 - 1.645 * se, abs=0.25) and hi == pytest.approx(4.5 + 1.645 * se, abs=0.25)
