"""Mounting from gravity (issue 23 item 6): an IMU upside down, on its side or tilted is reported by ``load_log``
(naming ``to_body=``), and ``to_body="gravity"`` levels it from the first rest, heading kept. Truth: logs built in
the body frame (at rest (0, 0, −g)) and turned into a known mounting frame, ``v_mount = M.T @ v_body``."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import flightlog_writers as fw  # noqa: E402

from imuvib import io, mounting  # noqa: E402
from imuvib.conventions import ACC, GYRO  # noqa: E402
from imuvib.rotations import euler_to_dcm  # noqa: E402
from imuvib.schema import make_log  # noqa: E402

G = 9.80665
FS = 200.0

#: mounting -> body-to-mounting rotation M (v_body = M @ v_mount)
MOUNTS = {
    "upside_down": euler_to_dcm(math.pi, 0.0, 0.0),                  # rolled 180°: f at rest along +z
    "on_its_side": euler_to_dcm(math.radians(90.0), 0.0, 0.0),       # rolled 90°: f at rest along y
    "nose_up": euler_to_dcm(0.0, math.radians(-90.0), 0.0),          # pitched 90°: f at rest along x
    "z_down_tilted": euler_to_dcm(math.radians(8.0), math.radians(-5.0), 0.0),   # a normal, slightly tilted mount
}


def _body_log(seed=0, rest_s=2.0, seconds=5.0, fs=FS):
    """At rest and level for rest_s (noise, a 120 Hz vibration of 3 m/s² on z: idling motors), then rolling."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fs)) / fs
    gyro = 0.01 * rng.standard_normal((len(t), 3))
    acc = 0.05 * rng.standard_normal((len(t), 3))
    acc[:, 2] += -G + 3.0 * np.sin(2 * np.pi * 120.0 * t)
    moving = t >= rest_s
    gyro[moving, 0] += 1.5 * np.sin(2 * np.pi * 1.0 * (t[moving] - rest_s))
    acc[moving, 1] += 4.0 * np.sin(2 * np.pi * 1.3 * t[moving])
    return t, gyro, acc


def _write(tmp_path, name, M, **kw):
    t, gyro, acc = _body_log(**kw)
    log = make_log(t, gyro=gyro @ M, acc=acc @ M, fs=FS, sensor="test", source=name, description=name)  # M.T @ v
    return io.save_log(log, tmp_path / f"{name}.imuvib.csv"), gyro, acc


@pytest.mark.parametrize("name", ["upside_down", "on_its_side", "nose_up"])
def test_odd_mounting_warns_and_gravity_levels_it(tmp_path, name):
    M = MOUNTS[name]
    path, gyro_b, acc_b = _write(tmp_path, name, M)
    with pytest.warns(UserWarning, match=r"to_body=.*gravity") as rec:
        log = io.load_log(path)
    msg = [str(w.message) for w in rec if "body -z" in str(w.message)]
    assert len(msg) == 1 and str(path) in msg[0]
    found = log.attrs["mounting"]
    true_f = M.T @ np.array([0.0, 0.0, -G])
    assert np.allclose(found["specific_force"], true_f, atol=0.05)
    assert found["angle_from_down_deg"] == pytest.approx(
        math.degrees(math.acos(-true_f[2] / G)), abs=0.5) and found["odd"]
    assert found["rest_s"][0] == pytest.approx(0.0, abs=0.01) and found["rest_s"][1] < 2.0

    with warnings.catch_warnings():
        warnings.simplefilter("error")                       # levelled: no mounting warning
        lv = io.load_log(path, to_body="gravity")
    rest = np.asarray(lv.index) < 1.9
    assert np.allclose(lv.loc[rest, ACC].to_numpy().mean(axis=0), [0.0, 0.0, -G], atol=0.03)
    assert lv.attrs["mounting"]["angle_from_down_deg"] < 0.3 and not lv.attrs["mounting"]["odd"]
    R = np.asarray(lv.attrs["frame"]["rotation"])
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.linalg.det(R) == pytest.approx(1.0)
    assert lv.attrs["frame"]["levelled"]["rest_s"] == found["rest_s"]
    if name == "nose_up":
        return                       # pitched 90°: roll and heading are one rotation about z, not separable
    # roll only: the levelled frame is the body frame (these mountings have no yaw), so the motion written in the
    # body frame comes back (within the tilt error of a noisy rest)
    assert np.allclose(R, M, atol=0.01)
    assert np.max(np.abs(lv[GYRO].to_numpy() - gyro_b)) < 0.02 * 1.5 + 1e-9
    assert np.max(np.abs(lv[ACC].to_numpy() - acc_b)) < 0.01 * 15.0


def test_z_down_mounting_is_quiet_and_explicit_matrix_applies(tmp_path):
    M = MOUNTS["z_down_tilted"]
    path, gyro_b, acc_b = _write(tmp_path, "zdown", M)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = io.load_log(path)
        lv = io.load_log(path, to_body="gravity")
    assert log.attrs["mounting"]["angle_from_down_deg"] == pytest.approx(
        math.degrees(math.acos(math.cos(math.radians(8.0)) * math.cos(math.radians(5.0)))), abs=0.3)
    rest = np.asarray(lv.index) < 1.9
    assert np.allclose(lv.loc[rest, ACC].to_numpy().mean(axis=0), [0.0, 0.0, -G], atol=0.03)
    # an explicit rotation (the known mounting) gives back the body-frame signals exactly
    up = MOUNTS["upside_down"]
    p2, gyro_b, acc_b = _write(tmp_path, "up", up)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        known = io.load_log(p2, to_body=up)
    assert np.allclose(known[GYRO].to_numpy(), gyro_b, atol=1e-12)
    assert np.allclose(np.asarray(known.attrs["frame"]["rotation"]), up)


def test_heading_is_kept_when_levelling_a_yawed_tilt():
    """A tilt with yaw: levelling turns f to −z and leaves the x axis in the vertical plane it was in."""
    C = euler_to_dcm(math.radians(150.0), math.radians(20.0), math.radians(35.0))
    f = C.T @ np.array([0.0, 0.0, -G])
    R = mounting.levelling_rotation(f)
    assert np.allclose(R @ f, [0.0, 0.0, -G], atol=1e-9)
    x_new = R @ np.array([1.0, 0.0, 0.0])
    assert abs(x_new[1]) < 1e-9 and x_new[0] > 0                 # x of the levelled frame stays "forward"


def test_gravity_without_rest_is_an_error_and_bad_to_body(tmp_path):
    t = np.arange(600) / FS
    rng = np.random.default_rng(1)
    gyro = np.column_stack([2.0 * np.sin(2 * np.pi * 0.7 * t), rng.standard_normal(len(t)), np.ones(len(t))])
    acc = np.column_stack([np.zeros(len(t)), np.zeros(len(t)), -G + 5 * np.sin(2 * np.pi * 0.3 * t)])
    p = io.save_log(make_log(t, gyro=gyro, acc=acc, fs=FS, sensor="s", source="m", description="d"),
                    tmp_path / "moving.imuvib.csv")
    log = io.load_log(p)
    assert log.attrs["mounting"] is None
    with pytest.raises(io.LogFormatError, match=r"moving\.imuvib\.csv.*never rests"):
        io.load_log(p, to_body="gravity")
    with pytest.raises(ValueError, match="gravity"):
        io.load_log(p, to_body="level")


def test_flight_log_reader_upside_down_ulog(tmp_path):
    """The same through a flight-log reader: a ULog whose accelerometer reads +g on z (mounted upside down)."""
    log0 = io.load_log(fw.write_ulog(tmp_path / "u.ulg", gap=None, esc=False))
    assert not log0.attrs["mounting"]["odd"]
    # the same file with the IMU rolled 180° (y and z negated)
    orig = fw.signal

    def flipped(t, rpm):
        g, a = orig(t, rpm)
        return g * [1, -1, -1], a * [1, -1, -1]
    fw.signal = flipped
    try:
        p2 = fw.write_ulog(tmp_path / "up.ulg", gap=None, esc=False)
    finally:
        fw.signal = orig
    with pytest.warns(UserWarning, match="to_body="):
        log = io.load_log(p2)
    assert log.attrs["mounting"]["angle_from_down_deg"] == pytest.approx(180.0, abs=1.0)
    lv = io.load_log(p2, to_body="gravity")
    assert np.allclose(lv[ACC].to_numpy()[:200].mean(axis=0), [0.0, 0.0, -G], atol=0.05)


FLIGHTLOGS = Path(__import__("os").environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared")) \
    / "data" / "flightlogs"
#: real logs whose specific force at rest is far from body −z: EuRoC's sensor frame (x up), the hand-held Razor
ODD_REAL = {"csv/euroc_V1_01_easy_imu0.csv", "rosbag/imu_tools_sparkfun_razor.bag"}


@pytest.mark.skipif(not FLIGHTLOGS.is_dir(), reason="../shared/data/flightlogs not present")
def test_real_logs_mounting():
    files = sorted(str(p.relative_to(FLIGHTLOGS)) for p in FLIGHTLOGS.glob("*/*")
                   if p.suffix.lower() in {".ulg", ".bin", ".bag", ".bbl", ".bfl", ".csv"} and "instinct" not in p.name)
    assert len(files) == 14
    for rel in files:
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            io.load_log(FLIGHTLOGS / rel)  # for its warnings
        said = [w for w in rec if "to_body=" in str(w.message)]
        assert (len(said) == 1) == (rel in ODD_REAL), rel
        if rel in ODD_REAL:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                lv = io.load_log(FLIGHTLOGS / rel, to_body="gravity")
            a, b = lv.attrs["mounting"]["rest_s"]
            f = lv.loc[a:b, ACC].to_numpy().mean(axis=0)
            assert abs(f[0]) < 0.05 and abs(f[1]) < 0.05 and f[2] < -9.5, rel
