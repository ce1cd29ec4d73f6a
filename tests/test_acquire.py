"""Acquisition end to end through real pseudo-terminals, checked against what the emulator sent and injected."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
import tty

import numpy as np
import pandas as pd
import pytest

from imuvib import acquire as A
from imuvib import adis16405 as adis
from imuvib import emulator as E
from imuvib import protocol as P

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs POSIX pseudo-terminals")
QUIET = open(os.devnull, "w")  # noqa: SIM115  (progress output of in-process runs)
FAULTS = "drop=0.01,corrupt=0.01,garbage=0.01,stale=0.01,miss=0.01"


def raw_rows(path):
    return pd.read_csv(path, comment="#")


# ------------------------------------------------------------------------------------------------ unit
def records(seq, drdy, t_us, nd=True):
    n = len(seq)
    r = np.zeros(n, P.SAMPLE_DTYPE)
    r["seq"], r["drdy"], r["t_us"] = np.asarray(seq) % 2**32, np.asarray(drdy) % 2**32, np.asarray(t_us) % 2**32
    r["words"] = adis.encode_burst(np.zeros((n, 12), int), nd=nd)
    return r


def test_tracker_wrap_gaps_and_rate():
    fs = 819.2
    k = np.arange(5000)
    keep = np.ones(len(k), bool)
    keep[[10, 11, 300]] = False  # link losses
    t = 2**32 - 1_000_000 + np.rint(k * 1e6 / fs).astype(np.int64)  # wraps after ~1 s
    seq = np.cumsum(keep) - 1
    drdy = k.copy()
    missed = np.zeros(len(k), bool)
    missed[[50, 51, 52]] = True  # bridge misses edges: no frame built, seq not consumed
    sel = keep & ~missed
    seq = np.cumsum(~missed) - 1
    rec = records(seq[sel], drdy[sel], t[sel])
    tr = A.StreamTracker()
    out_t = []
    for chunk in np.array_split(np.arange(sel.sum()), 7):
        rows, td = tr.update(rec[chunk], 0.0)
        out_t.append(td)
    td = np.concatenate(out_t)
    assert tr.samples == sel.sum() and tr.lost_frames == 3 and tr.missed_drdy == 3 and tr.restarts == 0
    assert np.array_equal(td, (t[sel] - t[sel][0]))  # unwrapped across 2**32
    fit = np.polyfit(drdy[sel], td * 1e-6, 1)[0]  # oracle: numpy least squares
    assert tr.fit.fs == pytest.approx(1 / fit, rel=1e-10)
    assert tr.fit.fs == pytest.approx(fs, rel=1e-7)


def test_tracker_duplicates_restart_and_lost_first():
    tr = A.StreamTracker()
    rows, td = tr.update(records([2, 3, 3, 4], [2, 3, 3, 4], [100, 200, 200, 300]), 0.0)
    assert len(rows) == 3 and tr.duplicates == 1 and tr.lost_frames == 2  # frames 0 and 1 never arrived
    assert td.tolist() == [0, 100, 200]
    rows, td = tr.update(records([0, 1], [0, 1], [5, 105]), 0.5)  # bridge restarted
    assert tr.restarts == 1 and len(rows) == 2 and (np.diff(np.concatenate([[200], td])) > 0).all()
    rows, _ = tr.update(records([2, 3], [2, 3], [205, 205], nd=False), 0.6)  # a timestamp that does not advance
    assert tr.bad_time == 1 and len(rows) == 1 and tr.stale == 1


def test_rate_fit_pooled_segments():
    f = A.RateFit()
    x = np.arange(100)
    f.update(x, 0.001 * x + 5)
    f.new_segment()
    f.update(x[:50] + 1000, 0.001 * x[:50] - 7)  # another segment with its own offset
    assert f.fs == pytest.approx(1000.0)


# ------------------------------------------------------------------------------------------------ end to end
def test_clean_run_across_timer_wrap(tmp_path):
    rate = 8192.0
    out = tmp_path / "clean.csv"
    with E.pty_emulator(rate=rate, seed=11, t0_us=2**32 - 300_000) as (port, emu):
        s = A.record(port, out, duration=0.8, progress=QUIET)
        log = emu.log
    assert s["status"] == "complete"
    assert s["lost_frames"] == s["missed_drdy"] == s["stale"] == s["crc_errors"] == s["skipped_bytes"] == 0
    assert s["samples"] == s["rows_written"] == log["frames_sent"] == log["edges"] > 0.5 * rate
    assert s["fs_measured"] == pytest.approx(rate, rel=1e-6)  # virtual clock: µs-exact timestamps
    assert s["fs_nominal"] == pytest.approx(819.2) and s["settings"]["smpl_prd"] == "0x01"
    raw = raw_rows(out)
    assert raw["seq"].tolist() == list(range(s["samples"]))
    assert (raw["t_us"].diff() < 0).sum() == 1  # the raw timer wrapped once ...
    df = adis.read_acquisition_csv(out)  # ... the log's time did not
    assert len(df) == s["samples"] and df.index.is_monotonic_increasing and df.index.is_unique
    assert np.allclose(np.diff(df.index), 1 / rate, atol=1.1e-6)
    assert df.attrs["fs"] == pytest.approx(rate, rel=1e-6) and df.attrs["n_lost"] == 0
    # every value is what the emulator's model generated for that data-ready edge
    expect = E.StationaryModel(11).counts(0, s["samples"], rate)
    assert np.array_equal(raw[list(adis.BURST_WORDS)].to_numpy(), expect)
    assert df["acc_z"].mean() == pytest.approx(-9.80665, abs=0.05)
    summary = json.loads(A.summary_path(out).read_text())
    assert summary["samples"] == s["samples"] and summary["device"]["product_id"] == "0x4015"


def test_faults_counted_exactly(tmp_path):
    out = tmp_path / "faults.csv"
    with E.pty_emulator(rate=8192.0, faults=FAULTS, seed=4) as (port, emu):
        s = A.record(port, out, duration=1.0, progress=QUIET, rate=409.6, filter_taps=4)
        log = emu.log
    raw = raw_rows(out)
    last = s["last_seq"]
    fs = 8192.0 / 2  # SMPL_PRD 0x03 halves the emulated rate
    assert s["settings"]["smpl_prd"] == "0x03" and s["settings"]["sens_avg"] == "0x0402"
    assert s["fs_measured"] == pytest.approx(fs, rel=1e-5)
    gone = set(log["dropped"]) | {c[0] for c in log["corrupted"]} | set(log["tx_overflow"])
    assert min(len(log[k]) for k in ("dropped", "corrupted", "garbage", "stale", "missed_drdy")) > 5
    # every loss the host counted is one the emulator injected, and vice versa
    assert s["lost_frames"] == sum(q < last for q in gone)
    assert s["missed_drdy"] == sum(d < raw["drdy"].iloc[-1] for d in log["missed_drdy"])
    assert s["stale"] == len(set(log["stale"]) - gone)
    assert s["skipped_bytes"] == sum(g[1] for g in log["garbage"]) + P.SAMPLE_SIZE * len(log["corrupted"])
    assert s["crc_errors"] >= sum(c[1] >= 5 for c in log["corrupted"])  # flips after the header fail the CRC
    # no corrupt sample reaches the file: exactly the intact frames, with the values the model generated
    assert set(raw["seq"]) == set(range(last + 1)) - gone
    # (through the factory on-chip filter, 4 taps, per data-ready edge; restated independently in the filter test)
    model = E.StationaryModel(4).counts(0, int(raw["drdy"].max()) + 1, fs)
    expect = E.bartlett_filter(model, 4)[raw["drdy"].to_numpy()]
    got = raw[list(adis.BURST_WORDS)].to_numpy()
    fresh = raw["nd"].to_numpy() == 1
    assert np.array_equal(got[fresh], expect[fresh])
    stale_pos = np.flatnonzero(~fresh)
    assert np.array_equal(raw["seq"].to_numpy()[stale_pos], sorted(set(log["stale"]) - gone))
    with pytest.warns(UserWarning, match="gap"):  # lost samples show up as gaps in time
        df = adis.read_acquisition_csv(out)
    assert df.attrs["n_lost"] == s["lost_frames"] and df.attrs["n_missed_drdy"] == s["missed_drdy"]
    assert len(df) == s["samples"] - s["stale"]


def test_stall_and_pulled_cable_keep_the_log(tmp_path):
    with E.pty_emulator(rate=4000.0) as (port, emu):
        def halt():  # the bridge stops sending after 200 frames
            while emu.log["frames_sent"] < 200:
                time.sleep(0.01)
            emu.streaming = False

        threading.Thread(target=halt, daemon=True).start()
        s = A.record(port, tmp_path / "stall.csv", duration=10, progress=QUIET, stall_timeout=0.4)
    assert s["status"] == "stalled" and s["samples"] > 0
    assert len(adis.read_acquisition_csv(tmp_path / "stall.csv")) == s["samples"]

    master, slave = os.openpty()
    tty.setraw(slave)
    emu = E.Emulator(master, rate=4000.0)
    stop = threading.Event()
    th = threading.Thread(target=emu.run, args=(stop,), daemon=True)
    th.start()

    def pull():
        stop.set()
        th.join()
        os.close(master)  # the device end disappears

    threading.Timer(0.4, pull).start()
    try:
        s = A.record(os.ttyname(slave), tmp_path / "pulled.csv", duration=10, progress=QUIET)
    finally:
        os.close(slave)
    assert s["status"].startswith("port error") and s["samples"] > 0
    assert len(adis.read_acquisition_csv(tmp_path / "pulled.csv")) == s["samples"]


# ------------------------------------------------------------------------------------------------ CLI contract
def run_cli(*args, timeout=30):
    return subprocess.run([sys.executable, "-m", "imuvib.acquire", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def test_sigint_leaves_loadable_log(tmp_path, emulator_link):
    link = emulator_link("--rate", "4096")
    out = tmp_path / "int.csv"
    proc = subprocess.Popen([sys.executable, "-m", "imuvib.acquire", "--port", link, "--out", out],
                            stderr=subprocess.PIPE, text=True)
    try:
        t_end = time.monotonic() + 20
        while time.monotonic() < t_end and (not out.exists() or out.read_text().count("\n") < 500):
            time.sleep(0.05)  # wait until rows are being written (flushed ≥ twice a second)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    df = adis.read_acquisition_csv(out)
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["status"] == "interrupted" and summary["samples"] == len(df) >= 500
    assert summary["lost_frames"] == 0 and df.index.is_monotonic_increasing
    try:
        from imuvib.io import load_log
    except ImportError:
        return
    assert len(load_log(out)) == len(df)


def test_hard_kill_leaves_loadable_log(tmp_path, emulator_link):
    link = emulator_link("--rate", "4096")
    out = tmp_path / "kill.csv"
    proc = subprocess.Popen([sys.executable, "-m", "imuvib.acquire", "--port", link, "--out", out],
                            stderr=subprocess.DEVNULL)
    t_end = time.monotonic() + 20
    while time.monotonic() < t_end and (not out.exists() or out.read_text().count("\n") < 500):
        time.sleep(0.05)
    proc.kill()
    proc.wait(10)
    with _maybe_warns():
        df = adis.read_acquisition_csv(out)
    assert len(df) >= 497


class _maybe_warns:
    """A truncated last line may or may not be left by a hard kill; either way the file must load."""

    def __enter__(self):
        import warnings

        self._cm = warnings.catch_warnings(record=True)
        self.caught = self._cm.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._cm.__exit__(*exc)
        for w in self.caught:
            assert "truncated last line" in str(w.message) and "kill.csv:" in str(w.message)
        return False


def test_cli_clean_run_and_force(tmp_path, emulator_link):
    link = emulator_link("--rate", "4096")
    out = tmp_path / "run.csv"
    r = run_cli("--port", link, "--duration", "0.3", "--out", out, "--rate", "819.2", "--filter-taps", "1",
                "--baud", "921600")
    assert r.returncode == 0, r.stderr
    first = out.read_text()
    r = run_cli("--port", link, "--duration", "0.3", "--out", out)
    assert r.returncode == 2 and "exists" in r.stderr and "--force" in r.stderr
    assert out.read_text() == first  # untouched
    r = run_cli("--port", link, "--duration", "0.3", "--out", out, "--force")
    assert r.returncode == 0 and out.read_text() != first


def test_missing_port(tmp_path, capsys):
    assert A.main(["--port", str(tmp_path / "nope"), "--out", str(tmp_path / "a.csv"), "--duration", "1"]) == 3
    err = capsys.readouterr().err
    assert "nope" in err and "does not exist" in err
    assert not (tmp_path / "a.csv").exists()


@pytest.mark.parametrize("pid, code, msg", [(0x1234, 4, "wrong PRODUCT_ID 0x1234"), (0xFFFF, 4, "no sensor"),
                                            (0x4010, 0, "ADIS16400")])
def test_product_id_check(tmp_path, capsys, pid, code, msg):
    with E.pty_emulator(rate=4096.0, product_id=pid) as (port, _):
        rc = A.main(["--port", port, "--out", str(tmp_path / "a.csv"), "--duration", "0.2"])
    assert rc == code and msg in capsys.readouterr().err
    assert (tmp_path / "a.csv").exists() == (code == 0)


def test_silent_device(tmp_path, capsys):
    master, slave = os.openpty()  # a port where nobody answers
    tty.setraw(slave)
    try:
        rc = A.main(["--port", os.ttyname(slave), "--out", str(tmp_path / "a.csv"), "--duration", "1"])
    finally:
        os.close(master)
        os.close(slave)
    assert rc == 4 and "no reply from the bridge" in capsys.readouterr().err


@pytest.mark.parametrize("args, msg", [(["--filter-taps", "3"], "power of two"), (["--rate", "2000"], "maximum"),
                                       (["--duration", "0"], "duration")])
def test_bad_settings(tmp_path, capsys, args, msg):
    assert A.main(["--port", "/dev/null", "--out", str(tmp_path / "a.csv"), *args]) == 2
    assert msg in capsys.readouterr().err


def test_replay_source_log_through_cli_emulator(tmp_path, emulator_link):
    io = pytest.importorskip("imuvib.io")
    fs = 1000.0
    t = np.arange(3000) / fs
    gyro = np.column_stack([np.deg2rad(50.0) * np.sin(2 * np.pi * 7 * t), np.zeros_like(t), np.full_like(t, 0.2)])
    acc = np.column_stack([np.zeros_like(t), 2.0 * np.cos(2 * np.pi * 3 * t), np.full_like(t, -9.80665)])
    src = io.make_log(t, gyro=gyro, acc=acc, fs=fs, sensor="test", source="test", description="replay source")
    path = io.save_log(src, tmp_path / "src.csv")
    link = emulator_link("--source", path)  # replays at the log's rate (at SMPL_PRD 0x01)
    out = tmp_path / "replayed.csv"
    r = run_cli("--port", link, "--duration", "0.5", "--out", out)
    assert r.returncode == 0, r.stderr
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["fs_measured"] == pytest.approx(fs, rel=1e-5)
    df = io.load_log(out)
    k = np.arange(len(df)) % len(src)  # no faults: row i is source row i
    assert np.allclose(df["gyro_x"], src["gyro_x"].to_numpy()[k], atol=adis.GYRO_LSB / 2 + 1e-12)
    assert np.allclose(df["acc_y"], src["acc_y"].to_numpy()[k], atol=adis.ACC_LSB / 2 + 1e-12)
    assert np.allclose(df.index, t[k], atol=1e-6)


@pytest.mark.parametrize("taps", [4, 16])
def test_on_chip_filter_through_the_emulator(tmp_path, taps):
    # --filter-taps N sets SENS_AVG; the emulated part then outputs its model's counts through two cascaded N-point
    # moving averages. Restated here with numpy: pad with the first edge, two np.convolve passes, round.
    rate = 8192.0
    out = tmp_path / "filtered.csv"
    with E.pty_emulator(rate=rate, seed=3) as (port, _):
        s = A.record(port, out, duration=0.6, filter_taps=taps, progress=QUIET)
    assert s["status"] == "complete" and s["lost_frames"] == 0
    raw = raw_rows(out)
    n = s["samples"]
    model = E.StationaryModel(3).counts(0, n, rate).astype(float)
    x = np.concatenate([np.repeat(model[:1], 2 * taps - 2, axis=0), model])
    ma = np.ones(taps) / taps
    expect = np.rint(np.stack([np.convolve(np.convolve(x[:, j], ma, "valid"), ma, "valid") for j in range(1, 7)], 1))
    assert np.array_equal(raw[list(adis.BURST_WORDS[1:7])].to_numpy(), expect)
    assert np.array_equal(raw[list(adis.BURST_WORDS[7:])].to_numpy(), model[:, 7:])  # magnetometer etc. untouched
    # white noise through the filter: variance × Σh² = (2N² + 1) / (3N³) (after the start-up, whose window holds the
    # first edge repeated)
    ratio = raw["XGYRO_OUT"].to_numpy()[2 * taps:].std() / model[2 * taps:, 1].std()
    assert ratio == pytest.approx(np.sqrt((2 * taps**2 + 1) / (3 * taps**3)), rel=0.1)
