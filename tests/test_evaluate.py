"""Tests of imuvib.evaluate (performance tables, standard filters) and the BROAD loader."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from imuvib import attitude as att
from imuvib import evaluate as ev
from imuvib.rotations import euler_to_dcm

DEG = math.pi / 180
G = att.normal_gravity(50.08)
BROAD = Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"


def _log(t, c, w, ref=True, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    gyro = w + noise * rng.standard_normal(w.shape)
    acc = np.einsum("nji,j->ni", c, np.array([0.0, 0.0, -G])) + 30 * noise * rng.standard_normal(w.shape)
    log = pd.DataFrame(np.column_stack([gyro, acc]), index=pd.Index(t, name="t"), columns=att.GYRO + att.ACC)
    if ref:
        r = Rotation.from_matrix(c).as_euler("ZYX")
        log["ref_roll"], log["ref_pitch"], log["ref_yaw"] = r[:, 2], r[:, 1], r[:, 0]
    log.attrs["fs"] = 1.0 / (t[1] - t[0])
    return log


def _rolling_log(ref=True, noise=0.0):
    fs = 100.0
    t = np.arange(3000) / fs
    ang = 0.3 * np.sin(2 * math.pi * 0.2 * t) * (t > 5)
    c = Rotation.from_rotvec(np.column_stack([ang, 0 * t, 0 * t])).as_matrix()
    # a roll-only motion: the body rate is the analytic derivative of the roll angle
    rate = 0.3 * 2 * math.pi * 0.2 * np.cos(2 * math.pi * 0.2 * t) * (t > 5)
    return _log(t, c, np.column_stack([rate, 0 * t, 0 * t]), ref=ref, noise=noise)


class _Ident:
    name = "identity"

    def apply(self, x, axis=0):
        return np.array(x, copy=True)


class _Mean:
    """Stand-in low-pass: a centred moving average of 21 samples (zero phase)."""

    def apply(self, x, axis=0):
        k = np.ones(21) / 21
        xp = np.pad(x, ((10, 10), (0, 0)), mode="edge")
        return np.column_stack([np.convolve(xp[:, j], k, mode="valid") for j in range(x.shape[1])])


def test_performance_table_structure_and_values():
    logs = {"with ref": _rolling_log(noise=0.002), "no ref": _rolling_log(ref=False, noise=0.002)}
    tab = ev.performance_table(logs, {"ident": _Ident(), "mean": _Mean()})
    assert list(tab.index.get_level_values("filter")[:3]) == ["no filter", "ident", "mean"]
    assert set(tab.columns) >= {"gyro", "acc", "mean", "reference"}
    np.testing.assert_allclose(tab["mean"], 0.5 * (tab["gyro"] + tab["acc"]))
    assert tab.loc[("with ref", "no filter"), "reference"] == "log"
    assert tab.loc[("no ref", "no filter"), "reference"] == "initial"
    # an identity filter changes nothing
    np.testing.assert_allclose(tab.loc[("with ref", "ident"), ["gyro", "acc"]].to_numpy(float),
                               tab.loc[("with ref", "no filter"), ["gyro", "acc"]].to_numpy(float), rtol=1e-9)
    # the same numbers from mechanize + rms_error directly
    log = logs["with ref"]
    out = att.mechanize(log, heading0=float(log["ref_yaw"].iloc[0]))
    assert tab.loc[("with ref", "no filter"), "gyro"] == pytest.approx(att.rms_error(out, log, ("roll", "pitch", "yaw")))
    assert tab.loc[("with ref", "no filter"), "acc"] == pytest.approx(att.rms_error(out, log, source="acc"))
    # with no reference, the score is the departure from the initial attitude: the 0.3 rad roll swing
    assert tab.loc[("no ref", "no filter"), "acc"] > 0.1
    # noise-free mechanization of the motion against its reference is nearly exact; the smoothing filter
    # reduces the accelerometer noise
    assert tab.loc[("with ref", "no filter"), "gyro"] < 0.5 * DEG
    assert tab.loc[("with ref", "mean"), "acc"] < tab.loc[("with ref", "no filter"), "acc"]


def test_performance_table_rejects_bad_input():
    with pytest.raises(ValueError, match="datasets"):
        ev.performance_table({}, {})
    with pytest.raises(ValueError, match="apply"):
        ev.performance_table({"a": _rolling_log()}, {"bad": 3})


@pytest.mark.parametrize("method", ["Madgwick", "Mahony", "VQF", "offline VQF"])
def test_standard_filters_are_converted_to_body_ned(method):
    fs = 100.0
    t = np.arange(1500) / fs
    c = np.repeat(euler_to_dcm(20 * DEG, -10 * DEG, 0.0)[None], len(t), axis=0)
    log = _log(t, c, np.zeros((len(t), 3)))
    out = ev.standard_filter(log, method)
    assert out["roll"].iloc[-1] == pytest.approx(20 * DEG, abs=0.5 * DEG)
    assert out["pitch"].iloc[-1] == pytest.approx(-10 * DEG, abs=0.5 * DEG)
    with pytest.raises(ValueError, match="unknown method"):
        ev.standard_filter(log, "Kalman")


@pytest.mark.skipif(not BROAD.is_dir(), reason="BROAD trials not available")
def test_broad_loader_frames_and_score():
    from imuvib import broad
    trials = broad.trials(BROAD)
    log = broad.load_trial(next(iter(trials.values())))
    rest = log.iloc[: int(5 * log.attrs["fs"])]
    f = rest[att.ACC].to_numpy().mean(0)
    assert f[2] < -9.0  # z down: (0, 0, −g) when level
    # the reference tilt agrees with the accelerometer's at rest
    r, p = att.coarse_alignment(f)
    assert r == pytest.approx(rest["ref_roll"].mean(), abs=2 * DEG)
    assert p == pytest.approx(rest["ref_pitch"].mean(), abs=2 * DEG)
    # a perfect estimate scores zero; a heading offset does not count
    est = log[["ref_roll", "ref_pitch", "ref_yaw"]].rename(columns=lambda s: s[4:]).ffill().bfill()
    assert broad.inclination_rmse(est, log) < 1e-6
    est2 = est.assign(yaw=est["yaw"] + 0.7)
    assert broad.inclination_rmse(est2, log) < 1e-6


@pytest.mark.parametrize("rate_dps, f_over_g, expected", [
    (0.0, 1.0, 1.0),     # level rest: full gain
    (3.0, 1.0, 0.5),     # halfway along the 1.5-4.5 deg/s ramp
    (0.0, 1.04, 0.5),    # halfway along the 0.02-0.06 specific-force ramp
    (3.0, 1.04, 0.25),   # the two ramps multiply
    (0.0, 1 / math.cos(math.radians(30)), 0.0),  # a steady 30 deg coordinated turn: |f| = g / cos(bank)
])
def test_adaptive_weight_closed_form_on_steady_inputs(rate_dps, f_over_g, expected):
    n = 3000
    t = np.arange(n) / 100.0
    # 12 s of level rest (longer than the longest alignment window, whose offset removal would absorb the step)
    on = (t >= 12.0)[:, None]
    gyro = np.where(on, [0.0, 0.0, rate_dps * DEG], 0.0)
    acc = np.where(on, [0.0, 0.0, -G * f_over_g], [0.0, 0.0, -G])
    log = pd.DataFrame(np.column_stack([gyro, acc]), index=pd.Index(t, name="t"), columns=att.GYRO + att.ACC)
    log.attrs["fs"] = 100.0
    w = ev.adaptive_weight(log)
    assert w.index.equals(log.index) and w.name == "weight"
    assert w.iloc[-1] == pytest.approx(expected, abs=1e-6)
