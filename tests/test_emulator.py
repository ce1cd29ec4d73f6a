"""The bridge + sensor emulator: registers, signal model, protocol over a real pseudo-terminal, CLI."""

import json
import os
import signal
import sys
import time

import numpy as np
import pandas as pd
import pytest
import serial

from imuvib import adis16405 as adis
from imuvib import emulator as E
from imuvib import protocol as P

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs POSIX pseudo-terminals")


def test_parse_faults():
    assert E.parse_faults("drop=0.01,corrupt=0.02, garbage=0") == {"drop": 0.01, "corrupt": 0.02, "garbage": 0.0}
    assert E.parse_faults("") == {}
    for bad in ("drop", "loss=0.1", "drop=x", "drop=1.5", "drop=-0.1"):
        with pytest.raises(ValueError):
            E.parse_faults(bad)


def test_registers():
    r = E.SensorRegisters()
    assert r.read(0x56) == 0x4015 and r.read(0x36) == 0x0001 and r.read(0x38) == 0x0402  # Table 8 defaults
    r.regs[0x3C] = 0x0011
    assert r.read(0x3C) == 0x0011 and r.read(0x3C) == 0  # DIAG_STAT clears on read
    r.write(0x56, 0x1234)  # read-only: ignored
    assert r.read(0x56) == 0x4015
    r.write_byte(0x39, 0x02)  # byte-wise: upper byte of SENS_AVG
    r.write_byte(0x38, 0x06)
    assert r.read(0x38) == 0x0206 and r.gyro_lsb == pytest.approx(adis.gyro_lsb(150))
    r.write(0x36, 0x0003)
    assert r.smpl_prd == 3
    r.write(0x3E, 0x0080)  # GLOB_CMD software reset restores defaults
    assert r.read(0x36) == 0x0001 and r.read(0x38) == 0x0402


def test_stationary_model_is_index_pure():
    m = E.StationaryModel(seed=5)
    a = m.counts(0, 3000, 819.2)
    assert np.array_equal(a[1000:2100], E.StationaryModel(seed=5).counts(1000, 2100, 819.2))
    assert not np.array_equal(a, E.StationaryModel(seed=6).counts(0, 3000, 819.2))


def test_stationary_model_noise_levels():
    # closed form: white noise of density N sampled at fs has std N·sqrt(fs) (datasheet: ARW 2 °/√h, VRW 0.2 m/s/√h)
    fs = 819.2
    c = E.StationaryModel(seed=1).counts(0, 40_000, fs)
    si = adis.counts_to_si(c)
    gyro = np.column_stack([si[f"gyro_{a}"] for a in "xyz"])
    acc = np.column_stack([si[f"acc_{a}"] for a in "xyz"])
    arw = np.deg2rad(2.0) / 60  # rad/s/√Hz
    vrw = 0.2 / 60  # m/s²/√Hz
    assert np.allclose(gyro.std(axis=0), arw * np.sqrt(fs), rtol=0.03)
    assert np.allclose(acc.std(axis=0), vrw * np.sqrt(fs), rtol=0.03)
    assert np.allclose(acc.mean(axis=0), [0, 0, -9.80665], atol=0.01)  # level, at rest: (0, 0, −g)
    assert np.allclose(gyro.mean(axis=0), 0, atol=3 * arw * np.sqrt(fs) / np.sqrt(len(c)))
    assert np.rad2deg(gyro.std()) == pytest.approx(0.9, rel=0.1)  # datasheet "0.9 °/s rms, no filtering"


def test_replay_model_counts():
    t = np.arange(100) / 320.0
    log = pd.DataFrame({"gyro_x": np.deg2rad(10.0) * np.sin(2 * np.pi * 5 * t), "gyro_y": 0.0, "gyro_z": 0.1,
                        "acc_x": 0.0, "acc_y": 1.0, "acc_z": -9.81}, index=pd.Index(t, name="t"))
    log.attrs["fs"] = 320.0
    m = E.ReplayModel(log)
    assert m.fs == 320.0
    si = adis.counts_to_si(m.counts(0, 200, 320.0))
    assert np.allclose(si["gyro_x"][:100], log["gyro_x"], atol=adis.GYRO_LSB / 2 + 1e-12)
    assert np.allclose(si["gyro_x"][100:], log["gyro_x"], atol=adis.GYRO_LSB / 2 + 1e-12)  # loops
    assert np.allclose(si["acc_y"], 1.0, atol=adis.ACC_LSB / 2)
    assert np.allclose(si["temp"], 25.0)


class Host:
    """Minimal protocol client for tests (independent of imuvib.acquire)."""

    def __init__(self, port):
        self.ser = serial.Serial(port, 921600, timeout=0.05)
        self.parser = P.Parser()
        self.seq = 100
        self.samples = []

    def ask(self, type, payload=b"", reply=P.T.ACK, timeout=2.0):
        self.seq += 1
        self.ser.write(P.encode(type, self.seq, 0, 0, payload))
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            s, frames = self.parser.feed(self.ser.read(4096))
            self.samples.append(s)
            for f in frames:
                if f.seq == self.seq and f.type == reply:
                    return f
        raise AssertionError(f"no reply to {P.T(type).name}")

    def read_for(self, seconds):
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.samples.append(self.parser.feed(self.ser.read(4096))[0])


def test_tx_overflow_when_host_does_not_read():
    with E.pty_emulator(rate=8000.0, seed=1) as (port, emu):
        h = Host(port)
        h.ask(P.T.START)
        time.sleep(0.6)  # 360 kB/s·0.6 s = 216 kB > pty buffer + 64 kB bridge buffer
        h.read_for(0.3)  # drain; frames after the overflow carry the flag
        h.ask(P.T.STOP)
        s = np.concatenate(h.samples)
        h.ser.close()
    over = emu.log["tx_overflow"]
    assert len(over) > 0
    assert set(s["seq"].tolist()) == set(range(emu.log["frames_built"])) - set(over)
    gap = np.flatnonzero(np.diff(s["seq"].astype(np.int64)) > 1)
    assert len(gap) and all(s["flags"][g + 1] & P.Flag.TX_OVERFLOW for g in gap)


def test_protocol_over_pty_rate_follows_smpl_prd():
    with E.pty_emulator(rate=4000.0, t0_us=2**32 - 100_000) as (port, emu):
        h = Host(port)
        info = h.ask(P.T.GET_INFO, reply=P.T.INFO).info()
        assert info["timer_hz"] == 1_000_000
        assert h.ask(P.T.READ_REG, bytes([0x56]), reply=P.T.REG_VALUE).reg_value() == (0x56, 0x4015)
        assert h.ask(P.T.READ_REG, bytes([0x57]), reply=P.T.ACK).ack()[1] == P.Status.BAD_REGISTER
        assert h.ask(P.T.WRITE_REG, P.reg_payload(0x36, 0x0003)).ack() == (P.T.WRITE_REG, P.Status.OK)
        h.samples.clear()
        h.ask(P.T.START)
        h.read_for(0.3)
        assert h.ask(P.T.WRITE_REG, P.reg_payload(0x36, 0x0001)).ack()[1] == P.Status.BUSY
        h.ask(P.T.STOP)
        s = np.concatenate(h.samples)
        h.ser.close()
    fs = 4000.0 * adis.sample_rate(3) / adis.sample_rate(1)  # SMPL_PRD 3: half the SMPL_PRD-1 rate
    assert len(s) == emu.log["frames_sent"] > 0.2 * fs
    assert np.array_equal(s["seq"], np.arange(len(s))) and np.array_equal(s["drdy"], np.arange(len(s)))
    t = s["t_us"].astype(np.int64)
    dt = (np.diff(t) + 2**32) % 2**32  # the timer wraps 0.1 s after start
    assert (t[1:] < t[:-1]).sum() == 1
    assert np.abs(dt - 1e6 / fs).max() <= 1.0
    assert adis.burst_flags(s["words"])[0].all()


def test_fault_injection_is_recorded():
    with E.pty_emulator(rate=8000.0, faults="drop=0.05,corrupt=0.05,garbage=0.05,miss=0.05", seed=2) as (port, emu):
        h = Host(port)
        h.ask(P.T.START)
        h.read_for(0.4)
        h.ask(P.T.STOP)
        s = np.concatenate(h.samples)
        skipped = h.parser.skipped_bytes
        h.ser.close()
    log = emu.log
    lost = set(log["dropped"]) | {c[0] for c in log["corrupted"]} | set(log["tx_overflow"])
    assert set(s["seq"].tolist()) == set(range(log["frames_built"])) - lost
    assert skipped == sum(g[1] for g in log["garbage"]) + 45 * len(log["corrupted"])
    assert log["edges"] == log["frames_built"] + len(log["missed_drdy"])
    assert not set(log["missed_drdy"]) & set(s["drdy"].tolist())
    assert min(len(log["dropped"]), len(log["corrupted"]), len(log["garbage"]), len(log["missed_drdy"])) > 0


def test_cli_pty_link(tmp_path):
    link = tmp_path / "tty"
    flog = tmp_path / "faults.json"
    proc = E.spawn(link, "--rate", "2000", "--product-id", "0x4010", "--fault-log", flog)
    try:
        assert os.path.islink(link)
        h = Host(str(link))
        assert h.ask(P.T.READ_REG, bytes([0x56]), reply=P.T.REG_VALUE).reg_value() == (0x56, 0x4010)
        h.ask(P.T.START)
        time.sleep(0.1)
        h.ask(P.T.STOP)
        h.ser.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
    assert proc.returncode == 0
    assert not os.path.lexists(link)  # removed on exit
    log = json.loads(flog.read_text())
    assert log["rate"] == 2000.0 and log["frames_sent"] > 0


def test_cli_bad_faults(tmp_path):
    import subprocess

    r = subprocess.run([sys.executable, "-m", "imuvib.emulator", "--pty-link", str(tmp_path / "t"),
                        "--faults", "loss=0.1"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "loss=0.1" in r.stderr
    with pytest.raises(RuntimeError, match="not a symlink"):
        (tmp_path / "file").write_text("x")
        E.spawn(tmp_path / "file")
