"""Analyses that take a log respect its gaps: Welch segments within runs, Allan deviation on a gap-free run,
mechanization not integrating through a gap (the attitude package's own gap handling). Truth: closed forms (Parseval for a sine, integrated constant rate)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import flightlog_writers as fw  # noqa: E402

from imuvib import allan, attitude, io, spectra  # noqa: E402
from imuvib.conventions import G0  # noqa: E402
from imuvib.schema import DROPOUT_MAX, contiguous_runs  # noqa: E402


def _log(t, gyro, acc, fs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return io.make_log(t, gyro=gyro, acc=acc, fs=fs, sensor="", source="test", description="")


def _bursts(n_bursts=6, n=1024, fs=2000.0, f=125.0, amp=0.3, seed=0):
    rng = np.random.default_rng(seed)
    t = np.concatenate([k * 1.0 + np.arange(n) / fs for k in range(n_bursts)])
    phase = np.repeat(rng.uniform(0, 2 * np.pi, n_bursts), n)
    gyro = np.zeros((len(t), 3))
    gyro[:, 0] = amp * np.sin(2 * np.pi * f * t + phase)
    acc = np.tile([0.0, 0.0, -G0], (len(t), 1))
    return _log(t, gyro, acc, fs)


def test_psd_log_averages_within_runs():
    log = _bursts()
    assert len(log.attrs["gaps"]) == 5
    f, P = spectra.psd_log(log, "gyro_x")
    assert f[np.argmax(P)] == pytest.approx(125.0, abs=2.0)
    assert np.trapezoid(P, f) == pytest.approx(0.3 ** 2 / 2, rel=0.02)       # Parseval: A²/2
    with pytest.raises(ValueError, match="no contiguous run"):
        spectra.psd_log(log, "gyro_x", nperseg=2048)


def test_psd_log_equals_psd_without_gaps():
    t = np.arange(5000) / 1000.0
    g = np.column_stack([np.sin(2 * np.pi * 50 * t), np.zeros_like(t), np.zeros_like(t)])
    log = _log(t, g, np.tile([0.0, 0.0, -G0], (len(t), 1)), 1000.0)
    f1, P1 = spectra.psd_log(log, ["gyro_x"])
    f2, P2 = spectra.psd(log[["gyro_x"]].to_numpy(), 1000.0)
    assert np.allclose(P1, P2)


def test_allan_uses_the_longest_run_only():
    rng = np.random.default_rng(3)
    t = np.r_[np.arange(3000), 5000 + np.arange(7000)] / 100.0
    log = _log(t, rng.normal(0, 0.01, (10000, 3)), rng.normal(0, 0.01, (10000, 3)) + [0, 0, -G0], 100.0)
    with pytest.warns(UserWarning, match="longest contiguous run, 7000 of 10000 samples"):
        an = allan.analyse_log(log)
    assert an.duration == pytest.approx(70.0)


def test_mechanization_does_not_integrate_through_a_gap():
    fs, rate = 100.0, 0.1
    t = np.r_[np.arange(1000), 2000 + np.arange(1000)] / fs           # 10 s, a 10 s gap, 10 s
    gyro = np.zeros((2000, 3))
    gyro[:, 2] = rate
    gyro[:100, 2] = 0.0                                                  # 1 s at rest to align
    acc = np.tile([0.0, 0.0, -G0], (2000, 1))
    log = _log(t, gyro, acc, fs)
    out = attitude.mechanize(log)            # the attitude package takes the rotation over a gap as unknown (zero)
    # yaw grows only while samples exist: 9 s + 10 s at 0.1 rad/s (not 29 s through the gap); Earth rate is small
    assert out["yaw"].iloc[-1] == pytest.approx(rate * (9.0 + 9.99), abs=0.01)
    assert len(out) == len(log) and np.isfinite(out["roll"]).all()


def test_skipped_frames_are_filled_not_gaps(tmp_path):
    """A 2 kHz Betaflight log whose loop skips single frames (57 per second, as the 4.4 log of issue 23 that got 833
    "gaps" in 14.6 s) and once loses 40 frames: the single skips are filled (counted in attrs["filled"]), only the
    long loss is a gap, and the filled samples lie on the signal written (linear interpolation of a 2 Hz sine)."""
    fs, seconds = 2000.0, 3.0
    rng = np.random.default_rng(4)
    n = int(fs * seconds)
    singles = np.unique(rng.choice(np.arange(10, n - 10, 3), size=170, replace=False))
    long_loss = np.arange(4000, 4040)
    singles = singles[(singles < 3990) | (singles > 4050)]
    doubles = np.array([1001, 1002, 2001, 2002, 2003])            # 2 and 3 missing: still dropouts
    singles = singles[~np.isin(singles, np.r_[doubles, doubles - 1, doubles + 1, 1000, 1003, 2000, 2004])]
    p = fw.write_blackbox(tmp_path / "skip.bbl", fs=fs, seconds=seconds, skip=np.r_[singles, long_loss, doubles])
    with pytest.warns(UserWarning, match="dropout"):
        log = io.load_log(p)
    assert log.attrs["fs"] == pytest.approx(fs, rel=1e-6)
    assert len(log.attrs["gaps"]) == 1
    a, b = log.attrs["gaps"][0]
    assert (b - a) * fs == pytest.approx(41.0, abs=1e-3)
    filled = log.attrs["filled"]
    assert filled["dropouts"] == len(singles) + 2 and filled["samples"] == len(singles) + len(doubles)
    assert filled["max_missing"] == DROPOUT_MAX >= 3
    assert len(log) == n - len(long_loss)
    runs = contiguous_runs(log)
    assert [r.stop - r.start for r in runs] == [4000, n - 4040]
    t = np.asarray(log.index) - 1.0
    assert np.allclose(np.diff(t[runs[0]]), 1 / fs, atol=1e-6)
    expected, _ = fw.signal(t, 0.0)
    # °/s integer quantisation of the writer, plus the interpolation error of a 2 Hz, 0.5 rad/s sine over 2 ms
    assert np.max(np.abs(log["gyro_x"].to_numpy() - expected[:, 0])) < np.radians(0.5) + 1e-4
