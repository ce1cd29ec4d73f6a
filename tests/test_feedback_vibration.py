"""Vibration-aware accelerometer weighting (issue 29 item 3): the spectral analysis against injected lines and
floors, the weight's law and its causality, and the weighted loop against the unweighted one under vibration.

The motion is simulated (:func:`imuvib.simulate.kinematics`) and the vibration added by
:func:`imuvib.attitude.vibration.rotor_overlay` with known line amplitudes and noise density.
"""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from imuvib import attitude as att
from imuvib.attitude import vibration as V
from imuvib.simulate import kinematics

DEG = math.pi / 180
LAT = 50.08
FS = 285.7142857142857  # BROAD's rate: the 2nd and 3rd harmonics of 80 Hz fold to 125.7 and 45.7 Hz


def wobble(t):
    on = np.clip((t - 5.0) / 2.0, 0, 1)
    return (on * 25 * DEG * np.sin(2 * np.pi * 0.2 * t), on * 15 * DEG * np.sin(2 * np.pi * 0.13 * t + 1.0),
            on * 60 * DEG * np.sin(2 * np.pi * 0.03 * t))


def sim(duration, seed=0):
    n = int(duration * FS)
    t, gyro, acc, ang = kinematics(n, FS, wobble, lat_deg=LAT)
    rng = np.random.default_rng(seed)
    gyro = gyro + np.array([0.05, -0.04, 0.03]) * DEG + 0.002 * rng.standard_normal(gyro.shape)
    log = pd.DataFrame(np.column_stack([gyro, acc, ang]), index=pd.Index(t - t[0], name="t"),
                       columns=att.GYRO + att.ACC + ["ref_roll", "ref_pitch", "ref_yaw"])
    log.attrs["fs"] = FS
    return log


@pytest.fixture(scope="module")
def log60():
    return sim(60.0)


@pytest.fixture(scope="module")
def log120():
    return sim(120.0)


@pytest.mark.parametrize("level, seed", [(0.5, 0), (4.0, 1), (2.0, 6)])
def test_injected_lines_and_floor_are_recovered(log120, level, seed):
    # lines carrying 80 % of the overlay's power: the weakest (1/4 of the fundamental's amplitude) then stands a few
    # times above the floor within its ±3 bins, and 120 s of frames bring its statistical scatter well below 2 %
    o = V.rotor_overlay(log120, level, line_share=0.8, seed=seed)
    truth = o.attrs["overlay"]
    vib = V.acc_vibration(o[att.ACC].to_numpy(), FS)
    peaks = vib.line_peaks(3)
    expect_f = [80.0, FS - 160.0, FS - 240.0]  # the 2nd and 3rd harmonics alias
    for (f, amp), f_true, a_true in zip(peaks, expect_f, truth["line_amplitude"]):
        assert f == pytest.approx(f_true, rel=0.02)
        assert amp == pytest.approx(a_true, rel=0.02)
    assert vib.floor.mean() == pytest.approx(truth["noise_density"], rel=0.05)


def test_weight_follows_the_square_root_law_and_is_one_without_vibration(log60):
    rec = att.Feedback.recommended()
    quiet = V.vibration_weight(log60[att.ACC].to_numpy(), FS, 9.81, rec.gain, rec.rise_time)
    np.testing.assert_array_equal(quiet, 1.0)
    B = V.loop_bandwidth(rec.gain, rec.rise_time)
    s_ref = 9.81 ** 2 * V.VIB_TILT ** 2 / B
    for level in (1.0, 4.0):
        o = V.rotor_overlay(log60, level, line_share=0.0, seed=1)
        w = V.vibration_weight(o[att.ACC].to_numpy(), FS, 9.81, rec.gain, rec.rise_time)
        late = w[int(5 * FS):]
        expect = math.sqrt(s_ref / o.attrs["overlay"]["noise_density"])
        assert np.median(late) == pytest.approx(expect, rel=0.1)
        assert np.all(w[: int(0.5 * FS)] == 1.0)  # before the first frame has ended: nothing measured yet


def test_loop_bandwidth_is_the_integral_of_the_squared_response():
    from imuvib.attitude.feedback import LN9
    k, tr = 0.7, 12.0
    a = LN9 / tr
    f = np.linspace(0, 50, 2_000_001)
    h2 = (a * k) ** 2 / ((a * k - (2 * np.pi * f) ** 2) ** 2 + (a * 2 * np.pi * f) ** 2)
    assert V.loop_bandwidth(k, tr) == pytest.approx(np.trapezoid(h2, f), rel=1e-3)


def test_clipping_pauses_the_accelerometer_and_the_detection_is_causal(log60):
    o = V.rotor_overlay(log60, 4.0, clip_g=8.0, seed=2)
    acc = o[att.ACC].to_numpy()
    clip = V.clip_mask(acc)
    at_rail = np.abs(acc) >= 8.0 * 9.80665 * (1 - 1e-12)
    assert clip.any() and not (clip & ~at_rail.any(axis=1)).any()
    w = V.vibration_weight(acc, FS, 9.81, 0.7, 12.0)
    assert np.all(w[clip] == 0.0)
    cut = len(acc) // 2
    other = acc.copy()
    other[cut:] *= 3.0  # a louder future
    np.testing.assert_array_equal(V.clip_mask(other)[:cut], clip[:cut])
    w2 = V.vibration_weight(other, FS, 9.81, 0.7, 12.0)
    np.testing.assert_array_equal(w2[:cut], w[:cut])


@pytest.mark.parametrize("level", [2.0, 4.0])
def test_weighted_loop_beats_the_unweighted_one_under_vibration(level):
    log = sim(150.0, seed=5)
    o = V.rotor_overlay(log, level, start_s=5.0, seed=7)  # the motors start after the initial alignment
    rec = att.Feedback.recommended()
    plain = att.rms_error(att.mechanize(o, feedback=rec), log)
    weighted = att.rms_error(att.mechanize(o, feedback=dataclasses.replace(rec, vibration=True)), log)
    assert weighted < 0.7 * plain
    clean = att.mechanize(log, feedback=dataclasses.replace(rec, vibration=True))
    np.testing.assert_array_equal(clean["roll"].to_numpy(), att.mechanize(log, feedback=rec)["roll"].to_numpy())


def test_vibration_weighted_loop_engines_agree():
    from imuvib import quaternion as quat
    from imuvib.attitude import mechanization, prepare
    log = V.rotor_overlay(sim(20.0, seed=1), 2.0, start_s=5.0, seed=4)
    fb = dataclasses.replace(att.Feedback.recommended(), vibration=True)
    pre = prepare.prepare(log, fb.integration, LAT)
    w, ws = mechanization.loop_weights(pre, fb)
    assert w.min() < 0.2 and np.allclose(ws, w * w)
    q_fast, b_fast = mechanization.closed_loop(pre, fb, engine="fast")
    q_ref, b_ref = mechanization.closed_loop(pre, fb, engine="reference")
    d = quat.multiply(q_fast, quat.conjugate(q_ref))
    assert (2 * np.arcsin(np.clip(np.linalg.norm(d[:, 1:], axis=1), 0, 1))).max() < 1e-6
    np.testing.assert_allclose(b_fast, b_ref, atol=1e-9)


def test_a_signal_rising_to_new_maxima_is_not_clipping():
    t = np.arange(2000) / FS
    acc = np.column_stack([40.0 * np.sin(2 * np.pi * 0.5 * t) * t, 0 * t, -9.81 + 0 * t])  # growing swings
    assert not V.clip_mask(acc).any()
    railed = acc.copy()
    railed[:, 0] = np.clip(railed[:, 0], -100.0, 100.0)
    m = V.clip_mask(railed)
    assert m.any() and np.all(np.abs(railed[m, 0]) == 100.0)


def test_after_the_fact_estimate_scales_its_cutoff_by_the_vibration_weight():
    from imuvib.attitude import prepare, smoother
    log = sim(60.0, seed=2)
    o = V.rotor_overlay(log, 2.0, start_s=5.0, seed=3)
    fb = dataclasses.replace(att.Feedback.recommended(), vibration=True)
    pre = prepare.prepare(o, fb.integration, LAT)
    res = smoother.smooth(pre, fb)
    w = V.vibration_weight(pre.acc, pre.fs, pre.g, fb.gain, fb.rise_time)
    assert res.cutoff == pytest.approx(smoother.SMOOTHER_CUTOFF * np.median(w), rel=1e-12) and res.cutoff < 0.05
    out = att.mechanize(o, feedback=fb, smoother=True, latitude_deg=LAT)
    assert out.attrs["smoother"]["cutoff"] == res.cutoff
    plain = att.mechanize(o, feedback=att.Feedback.recommended(), smoother=True, latitude_deg=LAT)
    assert att.rms_error(out, log) < att.rms_error(plain, log)
