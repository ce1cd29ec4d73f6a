"""Acquisition into a Parquet log (--format parquet), end to end through pseudo-terminals, as the CSV path is tested."""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

from imuvib import acquire as A
from imuvib import adis16405 as adis
from imuvib import emulator as E
from imuvib.datasheet import counts_to_si
from imuvib.formats.parquet import num_row_groups
from imuvib.io import load_log

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs POSIX pseudo-terminals")
QUIET = open(os.devnull, "w")  # noqa: SIM115


def test_clean_run_into_parquet(tmp_path, monkeypatch):
    monkeypatch.setattr(A, "PARQUET_FLUSH_INTERVAL", 0.2)  # several row groups in a short run
    rate = 8192.0
    out = tmp_path / "clean.parquet"
    with E.pty_emulator(rate=rate, seed=11, t0_us=2**32 - 300_000) as (port, emu):
        s = A.record(port, out, duration=0.8, progress=QUIET)
    assert s["status"] == "complete" and s["lost_frames"] == s["stale"] == 0
    df = load_log(out)
    assert df.attrs["format"] == "imuvib-parquet" and pq.ParquetFile(out).metadata.num_row_groups >= 2
    assert len(df) == s["samples"] == s["rows_written"] and df.index.is_monotonic_increasing
    assert np.allclose(np.diff(df.index), 1 / rate, atol=1.1e-6)  # across the timer wrap
    assert df.attrs["fs"] == pytest.approx(rate, rel=1e-6) and df.attrs["n_samples"] == len(df)
    # every value is the emulator model's counts for that data-ready edge, in SI
    expect = counts_to_si(E.StationaryModel(11).counts(0, s["samples"], rate), gyro_lsb=df.attrs["meta"]["gyro_lsb"])
    for c in ("gyro_x", "acc_z", "mag_y", "temp"):
        np.testing.assert_array_equal(df[c].to_numpy(), expect[c])
    summary = json.loads(A.summary_path(out).read_text())
    assert summary["samples"] == len(df)


def test_hard_kill_leaves_loadable_parquet(tmp_path, emulator_link):
    link = emulator_link("--rate", "4096")
    out = tmp_path / "kill.parquet"
    proc = subprocess.Popen([sys.executable, "-m", "imuvib.acquire", "--port", link, "--out", out,
                             "--format", "parquet"], stderr=subprocess.DEVNULL)
    try:
        t_end = time.monotonic() + 40
        groups = 0
        while time.monotonic() < t_end and groups < 2:  # wait for two appended row groups
            time.sleep(0.1)
            try:
                groups = num_row_groups(out)         # the recording's batches so far, while it goes on
            except Exception:  # not created yet
                groups = 0
        proc.kill()
        proc.wait(10)
    finally:
        proc.kill()
    assert groups >= 2
    df = load_log(out)  # the batches written before the kill; converted to Parquet on this first reading
    assert pq.ParquetFile(out).metadata.num_row_groups >= 2
    assert len(df) >= 2 * 4096 * A.PARQUET_FLUSH_INTERVAL * 0.5
    assert df.attrs["fs"] == pytest.approx(4096.0, rel=1e-4)  # the rate measured up to the last append
    assert np.allclose(np.diff(df.index), 1 / 4096.0, atol=1.1e-6)
