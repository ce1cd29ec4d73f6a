"""Attitude without a reference (issue 23 item 5): a user's log is scored only on what is an error — roll and pitch
where it rests, against the gravity direction measured there, or against its own reference — never on deliberate
motion or yaw. Truth: a simulated hand-turned IMU with exact rates and specific force (closed-form attitude)."""

from __future__ import annotations

import numpy as np
import pytest

from imuvib import attitude as att
from imuvib import evaluate as ev
from imuvib import inprocess
from imuvib.attitude.scoring import mounting_angle
from imuvib.chapters import filter_performance as fp
from imuvib.io import save_log
from imuvib.schema import make_log

G0 = 9.80665
FS = 100.0
ROLL = np.deg2rad(30.0)
YAW = np.deg2rad(90.0)


def _smooth(t, t0, t1, total):
    """Angle and rate of a cosine-smoothed move by ``total`` between ``t0`` and ``t1``."""
    u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    inside = (t > t0) & (t < t1)
    return total * (1 - np.cos(np.pi * u)) / 2, np.where(inside, total * np.pi / 2 / (t1 - t0) * np.sin(np.pi * u), 0.0)


def hand_turned(*, ref=False, frame=None, noise=0.0, seed=0):
    """Rest 4 s level; roll to 30° in 2 s; rest 4 s; yaw by 90° in 2 s (about the vertical); rest 4 s. Exact body
    rates and specific force (no Earth rate), optional white noise; ``ref``: the true attitude as ``ref_*``."""
    t = np.arange(int(16 * FS)) / FS
    roll, droll = _smooth(t, 4.0, 6.0, ROLL)
    yaw, dyaw = _smooth(t, 10.0, 12.0, YAW)
    gyro = np.column_stack([droll, dyaw * np.sin(roll), dyaw * np.cos(roll)])  # pitch 0: ω = (φ', ψ' sφ, ψ' cφ)
    acc = np.column_stack([np.zeros_like(t), -G0 * np.sin(roll), -G0 * np.cos(roll)])
    rng = np.random.default_rng(seed)
    gyro = gyro + rng.normal(0, noise * 1e-3, gyro.shape)
    acc = acc + rng.normal(0, noise * 1e-2, acc.shape)
    cols = {"ref": np.column_stack([roll, np.zeros_like(t), yaw])} if ref else {}
    log = make_log(t, gyro=gyro, acc=acc, fs=FS, sensor="sim", source="test", description="hand-turned", **cols)
    if frame:
        log.attrs["frame"] = frame
    return log, roll


def test_rest_reference_is_gravity_at_each_rest_and_nothing_between():
    log, roll = hand_turned(noise=1.0)
    ref = att.reference_angles(log, None, "rest")
    assert ref.attrs["kind"] == "rest" and ref.attrs["rests"] == 3
    t = log.index.to_numpy()
    rest = np.isfinite(ref["roll"].to_numpy())
    moving = ((t > 4.5) & (t < 6.0)) | ((t > 10.5) & (t < 12.0))
    assert not np.any(rest & moving)  # the motion (past its first, slowest moments) is never a reference sample
    assert np.isnan(ref["yaw"]).all()  # yaw: no sensor sees it
    # closed form: the roll of each rest (0°, 30°, 30°), pitch 0, to the noise of the 5 Hz low-passed accelerometers
    np.testing.assert_allclose(ref["roll"].to_numpy()[rest], roll[rest], atol=np.deg2rad(0.1))  # every sample used
    np.testing.assert_allclose(ref["pitch"].to_numpy()[rest], 0.0, atol=np.deg2rad(0.1))
    assert ref.attrs["rest_s"] > 3 * 1.5  # three rests of 4 s, less the detector's 1.5 s and its lag after motion
    # with ref_* the log's own reference wins
    with_ref, _ = hand_turned(ref=True)
    assert att.reference_angles(with_ref, None, "measured").attrs["kind"] == "log"


def test_deliberate_motion_and_yaw_are_not_called_error():
    log, _ = hand_turned()
    out = att.mechanize(log, heading_rad=0.0)
    measured = att.reference_angles(log, out, "measured")
    held = att.reference_angles(log, out, "initial")  # the thesis's yardstick: the start held constant
    # exact sensors: the open-loop solution is right (up to the Earth rate it removes, ~0.06° over 16 s) ...
    assert np.rad2deg(ev.scored_rms(out, measured)) < 0.1
    # ... yet against the initial attitude held constant the 30° roll and the 90° turn would count as error
    assert np.rad2deg(att.rms_error(out, held, ("roll", "pitch", "yaw"))) > 20.0
    # the chapter's sentences follow the rule
    fig, facts = fp.one_log_mechanization(log, "hand.csv")
    assert facts["gyro_roll"] < 0.1 and facts["ref_kind_text"].startswith("gravity at rest")
    assert "yaw is not scored" in facts["yaw_text"] and "deliberate" in facts["ref_text"]


def test_a_gyro_bias_is_an_error_at_the_later_rests():
    # a constant x-gyro bias after the initial alignment: the roll drifts by b·t; at the rests that is error
    log, roll = hand_turned()
    b = np.deg2rad(0.2)  # °/s
    t = log.index.to_numpy()
    log["gyro_x"] += np.where(t > 3.0, b, 0.0)
    out = att.mechanize(log, heading_rad=0.0)
    ref = att.reference_angles(log, out, "measured")
    rest = np.isfinite(ref["roll"].to_numpy())
    err = att.rms_error(out, ref, "roll")
    drift = att.rms_error(out.assign(roll=np.where(rest, roll, np.nan)), ref, "roll")
    assert drift < np.deg2rad(0.1)  # the reference itself is right
    late = rest & (t > 6.0)
    assert err > np.deg2rad(0.5) and np.rad2deg(np.abs(out["roll"].to_numpy() - roll)[late]).min() > 0.5


def test_a_log_in_the_sensor_frame_says_so():
    frame = {"logged": "EuRoC IMU sensor frame S as logged (not rotated: pass to_body=R)", "body": "body FRD"}
    log, _ = hand_turned(frame=frame)
    _, facts = fp.one_log_mechanization(log, "imu0.csv")
    assert "sensor's frame" in facts["ref_text"] and "to_body" in facts["ref_text"]


def test_a_log_that_never_rests_is_not_scored_and_both_chapters_render(tmp_path):
    rng = np.random.default_rng(4)
    t = np.arange(int(12 * 200.0)) / 200.0
    gyro = np.column_stack([0.5 * np.sin(2 * np.pi * 0.5 * t), rng.normal(0, 0.05, t.size), np.full(t.size, 0.3)])
    acc = rng.normal([0, 0, -G0], 2.0, (t.size, 3))  # vibration all along
    path = save_log(make_log(t, gyro=gyro, acc=acc, fs=200.0, sensor="sim", source="test", description="no rest"),
                    tmp_path / "always_moving.csv")
    for nb in ("04_filter_performance", "05_feedback_tuning"):
        run = inprocess.execute(nb, {"log": str(path)})
        assert not run.warnings and not run.missing, (nb, run.warnings, run.missing)
        assert "nothing is scored" in run.glued["one_ref_text"] or "never rests" in run.glued["one_ref_text"]
    assert run.glued["one_best_text"].startswith("nothing is scored")


@pytest.mark.parametrize("reference", ["measured", "rest"])
def test_performance_table_takes_the_measured_reference(reference):
    log, _ = hand_turned(noise=1.0)
    table = ev.performance_table({"hand": log}, {}, reference=reference)
    assert table.loc[("hand", "no filter"), "reference"] == "rest"
    assert np.rad2deg(table.loc[("hand", "no filter"), "gyro"]) < 0.2


@pytest.mark.parametrize("turn", [np.diag([1.0, -1.0, -1.0]), np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])],
                         ids=["upside-down", "on-its-side"])
def test_an_imu_not_mounted_level_is_not_scored_without_a_reference(turn):
    # the same hand-turned run, the IMU mounted upside down or on its side: without a reference its roll and pitch
    # are not the vehicle's (180° or 90° off), so nothing is called error; with the log's reference it is scored
    log, _ = hand_turned()
    for kind in ("gyro", "acc"):
        cols = [f"{kind}_{a}" for a in "xyz"]
        log[cols] = log[cols].to_numpy() @ turn.T
    assert mounting_angle(log) == pytest.approx(180.0 if turn[1, 1] < 0 else 90.0, abs=1.0)  # at the first rest
    ref = att.reference_angles(log, None, "measured")
    assert ref.attrs["kind"] == "unlevel" and np.isnan(ref.to_numpy()).all()
    _, facts = fp.one_log_mechanization(log, "mounted.csv")
    assert "not mounted level" in facts["ref_text"] and "to_body" in facts["ref_text"]
    assert np.isnan(facts["gyro_roll"])
    with_ref, _ = hand_turned(ref=True)
    for kind in ("gyro", "acc"):
        cols = [f"{kind}_{a}" for a in "xyz"]
        with_ref[cols] = with_ref[cols].to_numpy() @ turn.T
    assert att.reference_angles(with_ref, None, "measured").attrs["kind"] == "log"
