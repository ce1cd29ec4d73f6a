"""Tests of imuvib.evaluate (performance tables, standard filters) and the BROAD loader."""

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from imuvib import attitude as att
from imuvib import evaluate as ev
from imuvib import plots as ip
from imuvib.rotations import euler_to_dcm

DEG = math.pi / 180
G = att.normal_gravity(50.08)
BROAD = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "data" / "broad"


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
    out = att.mechanize(log, heading_rad=float(log["ref_yaw"].iloc[0]))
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


def test_best_filters_ranks_each_mechanization():
    idx = pd.MultiIndex.from_tuples([("a", "no filter"), ("a", "f1"), ("a", "f2"),
                                     ("b", "no filter"), ("b", "f1"), ("b", "f2")], names=["dataset", "filter"])
    tab = pd.DataFrame({"gyro": [1.0, 0.7, 0.9, 0.2, 0.3, 0.2], "acc": [2.0, 2.5, 1.2, 1.0, 0.4, 0.6]}, index=idx)
    tab["mean"] = 0.5 * (tab["gyro"] + tab["acc"])
    best = ev.best_filters(tab)
    assert list(best.index) == [("a", "gyro"), ("a", "acc"), ("b", "gyro"), ("b", "acc")]
    assert best.loc[("a", "gyro"), "best filter"] == "f1"
    assert best.loc[("a", "gyro"), "improvement"] == pytest.approx(0.3)
    assert best.loc[("a", "acc"), "best filter"] == "f2"
    assert best.loc[("a", "acc"), "no filter"] == pytest.approx(2.0)
    # a tie keeps the unfiltered solution (no gain from filtering)
    assert best.loc[("b", "gyro"), "best filter"] == "no filter"
    assert best.loc[("b", "gyro"), "improvement"] == 0.0
    assert best.loc[("b", "acc"), "best"] == pytest.approx(0.4)
    assert ev.best_filters(tab, ("mean",)).loc[("a", "mean"), "best filter"] == "f2"
    with pytest.raises(ValueError, match="no column"):
        ev.best_filters(tab, ("yaw",))
    with pytest.raises(ValueError, match="no filter"):
        ev.best_filters(tab.drop(index=("a", "no filter")))
    with pytest.raises(ValueError, match="performance_table"):
        ev.best_filters(tab.reset_index())


def test_best_filters_on_a_performance_table():
    tab = ev.performance_table({"roll": _rolling_log(noise=0.002)}, {"mean": _Mean()})
    best = ev.best_filters(tab)
    # the smoothing filter lowers the accelerometer error of the noisy log (see above): it is the best there
    assert best.loc[("roll", "acc"), "best filter"] == "mean"
    assert best.loc[("roll", "acc"), "improvement"] == pytest.approx(
        tab.loc[("roll", "no filter"), "acc"] - tab.loc[("roll", "mean"), "acc"])


def _engine_log(fs, seconds, f_lo, f_hi, seed=1):
    """A level, still sensor whose gyro_x carries an engine line at a fundamental ramping from f_lo to f_hi [Hz]."""
    t = np.arange(int(seconds * fs)) / fs
    f0 = f_lo + (f_hi - f_lo) * t / seconds
    ph = 2 * math.pi * np.cumsum(f0) / fs
    w = np.zeros((len(t), 3))
    w[:, 0] = 0.05 * np.cos(ph) + 0.02 * np.cos(2 * ph) + 0.01 * np.cos(3 * ph)
    log = _log(t, np.repeat(np.eye(3)[None], len(t), axis=0), w, ref=False)
    log["rpm"] = 60 * f0
    return log


@pytest.mark.parametrize("f_hi, slow", [(52.0, True), (120.0, False)])
def test_rpm_notch_auto_update_rate(f_hi, slow):
    log = _engine_log(1000.0, 10.0, 50.0, f_hi)
    auto = ev.rpm_notch(log, update_hz="auto")
    fixed = ev.rpm_notch(log)  # harmonic_notch's default update rate
    # the fundamental moves by (f_hi - 50)/10 Hz/s: the third harmonic three times as fast
    shift_per_s = 3 * (f_hi - 50.0) / 10.0
    assert auto.info["update_hz"] == pytest.approx(
        min(max(shift_per_s / (ev.AUTO_SHIFT * 8.0), ev.AUTO_UPDATE_HZ[0]), ev.AUTO_UPDATE_HZ[1]), rel=0.05)
    assert (auto.info["update_hz"] < 5) == slow
    x = log["gyro_x"].to_numpy()
    sl = slice(2000, None)
    pad = int(att.FILTER_PAD * 1000.0)  # the notch is timed for mechanize, which starts filters FILTER_PAD s early
    for flt in (auto, fixed):
        y = flt.apply(np.concatenate([np.zeros(pad), x])[:, None])[pad:, 0]
        assert 10 * np.log10(np.mean(y[sl] ** 2) / np.mean(x[sl] ** 2)) < -20.0  # the engine line is removed
    assert ev.rpm_notch(log.drop(columns="rpm"), update_hz="auto") is None
    with pytest.raises(ValueError, match="update_hz"):
        ev.rpm_notch(log, update_hz="fast")


def test_plot_runs_thins_long_runs_and_checks_lengths():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(50001) / 100.0
    a = pd.DataFrame({"roll": np.sin(t), "pitch": np.cos(t)}, index=pd.Index(t, name="t"))
    b = a * 0.5
    fig, axes = plt.subplots(2, 1)
    ip.plot_runs(axes, {"a": a, "b": b}, ref=a, colors={"b": "red"}, max_points=1000)
    lines = axes[0].get_lines()
    assert [ln.get_label() for ln in lines] == ["reference", "a", "b"]
    assert all(len(ln.get_xdata()) <= 1000 for ln in lines)
    # thinned, not resampled: every plotted point is a sample (in degrees)
    x, y = lines[2].get_data()
    np.testing.assert_allclose(y, np.degrees(0.5 * np.sin(x)), atol=1e-9)
    assert lines[2].get_color() == "red"
    assert axes[1].get_ylabel() == "pitch [°]"
    with pytest.raises(ValueError, match="length"):
        ip.plot_runs(axes, {"a": a, "short": b.iloc[:10]})
    plt.close(fig)
