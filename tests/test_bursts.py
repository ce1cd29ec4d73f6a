"""Bursts, dropouts and mixed rates (issue 23 item 4): PX4 FIFO topics with dropouts at different places, each sensor
at its own rate, spectra and spectrogram frames within contiguous runs, plots broken at gaps. Truth: the signals the
fixtures write (closed forms), Welch of each burst alone (scipy), the gap intervals written."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import signal as ss

sys.path.insert(0, str(Path(__file__).parent))
import flightlog_writers as fw  # noqa: E402

from imuvib import io, spectra  # noqa: E402
from imuvib.conventions import ACC, G0, GYRO  # noqa: E402
from imuvib.schema import break_at_gaps, contiguous_runs, make_log  # noqa: E402


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def test_px4_fifo_with_dropouts_in_both_topics_loads(tmp_path):
    """Gyro FIFO at 8 kHz, accel FIFO at 4 kHz, each with logging dropouts, one pair overlapping in time: the log
    loads (main raised "column 'acc_x' has a missing or non-finite value"), on the gyro's time base, with every
    dropout of either topic a gap, and each sensor's values those written at its own times."""
    fg, fa, t0 = 8000.0, 4000.0, 1.0
    drop = {"gyro": [100, 101, 102, 300], "accel": [48, 49, 50, 51, 52, 220]}
    p = fw.write_ulog(tmp_path / "fifo.ulg", fifo_fs=fg, fifo_acc_fs=fa, seconds=2.0, gap=None, fifo_drop=drop)
    with pytest.warns(UserWarning, match="gaps of the accelerometer"):
        log = io.load_log(p)
    assert log.attrs["stream"] == "sensor_gyro_fifo[0]"
    assert log.attrs["fs"] == pytest.approx(fg, rel=1e-6)
    assert log.attrs["rates"]["gyro"] == pytest.approx(fg, rel=1e-6)
    assert log.attrs["rates"]["acc"] == pytest.approx(fa, rel=1e-6)
    # the dropped messages, as time intervals [first missing sample, last missing sample]
    lost = [(t0 + m * 32 / fg, t0 + (m * 32 + 31) / fg) for m in drop["gyro"]]
    lost += [(t0 + m * 32 / fa, t0 + (m * 32 + 31) / fa) for m in drop["accel"]]
    t = np.asarray(log.index)
    for a, b in lost:
        assert not np.any((t > a + 0.5 / fa) & (t < b - 0.5 / fa)), (a, b)   # no sample made up inside a dropout
    gaps = log.attrs["gaps"]
    for a, b in lost:                                                     # and each lies in a gap of the log
        assert any(ga <= a + 1e-9 and b - 1e-9 <= gb for ga, gb in gaps), (a, b, gaps)
    assert len(gaps) == 3                     # gyro 100-102 and accel 48-52 overlap: one gap; gyro 300; accel 220
    expected_g, expected_a = fw.signal(t - t0, 6000.0)
    assert np.max(np.abs(log["gyro_x"].to_numpy() - expected_g[:, 0])) <= 0.5e-3 + 1e-9          # 1e-3 counts
    # the accelerometer interpolated from its own 4 kHz samples: 100 Hz line of 2 m/s², linear interpolation error;
    # within half an accelerometer period of a gap's edge its nearest sample (hold error)
    err = np.abs(log["acc_y"].to_numpy() - expected_a[:, 1])
    near_gap = np.zeros(len(t), bool)
    for a, b in gaps:
        near_gap |= ((t >= a - 1 / fa) & (t <= a)) | ((t >= b) & (t <= b + 1 / fa))
    assert near_gap.any() and (~near_gap).sum() > 0.99 * len(t)
    assert np.max(err[~near_gap]) <= fw.VIB_AMP * (2 * np.pi * 100 / fa) ** 2 / 8 + 0.5e-2 + 1e-9
    assert np.max(err[near_gap]) <= fw.VIB_AMP * 2 * np.pi * 100 * 0.5 / fa + 0.5e-2 + 1e-9
    # its spectrum at its own rate: up to 2 kHz, the 100 Hz line where it was written
    f, P = spectra.psd_log(log, ACC)
    assert f[-1] == pytest.approx(fa / 2, rel=0.01)
    assert f[np.argmax(P[:, 1])] == pytest.approx(100.0, abs=f[1] - f[0])


def _batch_log(n_bursts=8, n=1024, fs=2000.0, f_line=125.0, imu_fs=25.0, seed=0):
    """Gyro bursts of n samples, 1.27 s apart (the batch sampler), each with a random phase of a 125 Hz line plus
    white noise; the accelerometer at 25 Hz interpolated onto the burst times, rates recorded."""
    from imuvib.formats.streams import build_log

    rng = np.random.default_rng(seed)
    t = np.concatenate([k * 1.27 + np.arange(n) / fs for k in range(n_bursts)])
    phase = np.repeat(rng.uniform(0, 2 * np.pi, n_bursts), n)
    gyro = 1e-3 * rng.standard_normal((len(t), 3))
    gyro[:, 0] += 0.2 * np.sin(2 * np.pi * f_line * t + phase)
    ti = np.arange(-1.0, n_bursts * 1.27 + 1.0, 1.0 / imu_fs)
    acc_i = np.column_stack([np.zeros_like(ti), 0.5 * np.sin(2 * np.pi * 3.0 * ti), np.full_like(ti, -G0)])
    acc_i += 1e-3 * rng.standard_normal(acc_i.shape)
    acc = np.column_stack([np.interp(t, ti, acc_i[:, k]) for k in range(3)])
    return _quiet(build_log, t, gyro, acc, fs=fs, path="batch", fmt="test", stream="ISBH/gyro[0]", kind="raw",
                  sensor="", description="", rates={"acc": imu_fs})


def test_bursts_welch_per_burst_equals_the_average_of_each_burst():
    log = _batch_log()
    assert len(log.attrs["gaps"]) == 7
    f, P = spectra.psd_log(log, "gyro_x")
    x = log["gyro_x"].to_numpy()
    each = [ss.welch(x[r], fs=2000.0, nperseg=1024, noverlap=512)[1] for r in contiguous_runs(log)]
    assert np.allclose(P, np.mean(each, axis=0), rtol=1e-9)
    # joined end to end, the phase jumps at the joins raise the floor far above the white noise (2e-6/2000 /Hz)
    fj, Pj = spectra.psd(x, 2000.0)
    band = (f > 400) & (f < 900)
    floor = 2 * 1e-6 / 2000.0
    assert np.median(P[band]) == pytest.approx(floor, rel=0.15)
    assert np.median(Pj[(fj > 400) & (fj < 900)]) > 3 * floor


def test_accelerometer_at_its_own_rate_in_bursts():
    log = _batch_log(n_bursts=6, n=2048)
    assert spectra.own_rate(log, ACC) == pytest.approx(25.0)
    assert spectra.own_rate(log, GYRO) == pytest.approx(2000.0)
    with pytest.raises(ValueError, match="different rates"):
        spectra.psd_log(log, GYRO + ACC)
    runs, starts, fs = spectra.sensor_runs(log, ACC)
    assert fs == 25.0 and len(runs) == 6 and all(len(r) == 26 for r in runs)   # 1.02 s of burst at 25 Hz
    f, P = spectra.psd_log(log, ACC)
    assert f[-1] <= 12.5                                                       # nothing above its own Nyquist
    assert f[np.argmax(P[:, 1])] == pytest.approx(3.0, abs=f[1] - f[0])


def test_spectrogram_frames_never_span_a_gap():
    """Two runs with different tones: with runs every frame holds one tone only; joined, frames mix them."""
    fs = 1000.0
    t1 = np.arange(3000) / fs
    t2 = 5.0 + np.arange(3000) / fs
    t = np.r_[t1, t2]
    x = np.r_[np.sin(2 * np.pi * 100 * t1), np.sin(2 * np.pi * 300 * t2)]
    log = _quiet(make_log, t, gyro=np.column_stack([x, x, x]), acc=np.tile([0, 0, -G0], (len(t), 1)), fs=fs,
                 sensor="", source="two", description="")
    runs = spectra.log_runs(log)
    assert runs == [(0, 3000, 0.0), (3000, 6000, 5.0)]
    f, tt, S = spectra.spectrogram(x, fs, nperseg=256, overlap=0.75, runs=runs)
    i100, i300 = np.argmin(abs(f - 100)), np.argmin(abs(f - 300))
    mixed = (S[i100] > 1e-3 * S[i100].max()) & (S[i300] > 1e-3 * S[i300].max())
    assert not mixed.any()
    assert np.all((tt < 3.0) | (tt > 5.0))                                      # frame centres inside the runs
    f, tj, Sj = spectra.spectrogram(x, fs, nperseg=256, overlap=0.75)
    assert ((Sj[i100] > 1e-3 * Sj[i100].max()) & (Sj[i300] > 1e-3 * Sj[i300].max())).any()
    lines = spectra.engine_lines(np.column_stack([x, x]), fs, runs=runs, threshold_db=10.0)
    assert np.all((lines.harmonics.t < 3.0) | (lines.harmonics.t > 5.0))


def test_plots_break_at_gaps():
    t = np.r_[np.arange(10) / 10.0, 5.0 + np.arange(10) / 10.0]
    y = np.arange(20.0)
    tb, yb = break_at_gaps(t, y, [[0.9, 5.0]])
    assert len(tb) == 21 and np.isnan(yb[10]) and 0.9 < tb[10] < 5.0
    assert np.array_equal(yb[~np.isnan(yb)], y)
    tb, yb = break_at_gaps(t, np.column_stack([y, y]), [[0.9, 5.0], [99.0, 100.0]])   # outside: ignored
    assert yb.shape == (21, 2) and np.isnan(yb[10]).all()


@pytest.mark.parametrize("kind", ["ros1", "ros2", "ros2-mcap"])
def test_list_streams_rate_is_the_header_stamp_rate(tmp_path, kind):
    """A 20 Hz IMU whose driver publishes 10 messages at once (received 0.1 ms apart): the recording times say
    ~10 kHz, the header stamps 20 Hz; list_streams reports what load_log uses."""
    p = fw.write_ros(tmp_path / ("b.bag" if kind == "ros1" else "b"), kind, fs=20.0, seconds=10.0, recv_batch=10)
    st = io.list_streams(p)
    log = _quiet(io.load_log, p)
    assert st["rate_hz"].iloc[0] == pytest.approx(20.0, rel=1e-6)
    assert st["rate_hz"].iloc[0] == pytest.approx(log.attrs["fs"], rel=1e-9)
    assert st["samples"].iloc[0] == len(log) == 200
    assert st["duration_s"].iloc[0] == pytest.approx(float(log.index[-1] - log.index[0]), abs=1e-9)


def test_plot_log_lines_break_at_gaps():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from imuvib import plots

    fs = 100.0
    t = np.r_[np.arange(200) / fs, 10.0 + np.arange(200) / fs]
    g = np.column_stack([np.sin(t), np.cos(t), t])
    log = _quiet(make_log, t, gyro=g, acc=np.tile([0, 0, -G0], (len(t), 1)), fs=fs, sensor="", source="gap",
                 description="")
    fig, axes = plots.plot_log(log)
    for ax in axes:
        for line in ax.get_lines():
            x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
            assert np.isnan(y).sum() == 1 and 1.99 < x[np.isnan(y)][0] < 10.0     # one break, inside the gap
    plt.close(fig)


def test_chapter02_on_bursts_with_a_slow_accelerometer():
    """Chapter 02's one-log section on batch bursts: line search on the 2 kHz gyro only, frames inside bursts, the
    accelerometer's spectrum at its 25 Hz, and the sentences say so with the numbers of the log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from imuvib.chapters import vibration_spectra as vs

    log = _batch_log(n_bursts=10, n=1024)
    assert vs.line_columns(log) == GYRO
    lines, facts = vs.one_log_lines(log, "batch")
    assert lines.runs is not None and len(lines.runs) == 10
    starts = np.array([t0 for _, _, t0 in lines.runs])
    inside = [np.any((t >= starts) & (t <= starts + 1024 / 2000.0)) for t in lines.harmonics.t]
    assert all(inside)                                            # every frame centre lies within a burst
    assert facts["runs"] == 10 and "10 contiguous runs" in facts["runs_text"]
    assert "25 Hz" in facts["rates_text"]
    fig = vs.one_log_spectra(log, "batch")
    assert fig.axes[1].get_xlim()[1] <= 12.5 * 1.06                  # the accelerometer panel ends at its Nyquist
    plt.close(fig)
    plt.close(vs.one_log_spectrogram(log, "batch", lines))


@pytest.mark.parametrize("fs,n_run,n_runs", [(5.0, 5, 6), (5.0, 10, 1), (50.0, 7, 20), (8000.0, 100, 5)])
def test_chapter02_on_logs_cut_into_short_runs(fs, n_run, n_runs):
    """Runs shorter than a spectrogram frame (or a whole log of 2 s at 5 Hz): the one-log section says why there is
    no line search instead of raising."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from imuvib.chapters import vibration_spectra as vs

    rng = np.random.default_rng(0)
    t = np.concatenate([k * 10.0 + np.arange(n_run) / fs for k in range(n_runs)])
    log = _quiet(make_log, t, gyro=0.01 * rng.standard_normal((len(t), 3)),
                 acc=[0, 0, -G0] + 0.01 * rng.standard_normal((len(t), 3)), fs=fs, sensor="", source="e",
                 description="")
    lines, facts = _quiet(vs.one_log_lines, log, "e")
    if n_run < 8:
        assert lines.note.startswith("no contiguous stretch") and lines.harmonics.t.size == 0
        assert "8 samples" in facts["detect_text"]
    for fig in (vs.one_log_spectra(log, "e"), vs.one_log_spectrogram(log, "e", lines)):
        plt.close(fig)
    vs.one_log_line_table(log, "e", lines)
    vs.one_log_exposure(lines, "e")
