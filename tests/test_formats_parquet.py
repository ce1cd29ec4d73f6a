"""Parquet logs (imuvib.formats.parquet) and the fast CSV writer: exact round trips, crash-safe appends."""

import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from imuvib import formats
from imuvib.formats import parquet as P
from imuvib.formats import project_csv
from imuvib.io import LogFormatError, load_log, make_log, save_log

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from pandas_csv import write_pandas_csv  # noqa: E402  (the pandas writer: the oracle)


def _log(n=3000, fs=819.2, seed=0):
    rng = np.random.default_rng(seed)
    ref = rng.normal(0, 1, (n, 3))
    ref[100:140, 1] = np.nan  # a reference may drop out
    log = make_log(np.arange(n) / fs, gyro=rng.normal(0, 3e-3, (n, 3)) * 10.0 ** rng.uniform(-3, 1, (n, 3)),
                   acc=rng.normal([0, 0, -9.81], 0.05, (n, 3)), ref=ref, temp=rng.normal(25, 1, n),
                   rpm=np.round(rng.uniform(0, 7000, n)), fs=fs, sensor="ADIS16405", source="unit test",
                   description="multi\nline, with \"quotes\" and ünïcode")
    log.attrs["truth"] = {"gyro_x": {"random_walk": 1e-4 / 3, "bias": -0.1}, "list": [1, 2.5, None]}
    return log


def test_parquet_round_trip_exact(tmp_path):
    log = _log()
    p = save_log(log, tmp_path / "a.parquet")
    assert p.read_bytes()[:4] == b"PAR1" and formats.reader_for(p, p.read_bytes()[:64]) is P
    back = load_log(p)
    pd.testing.assert_frame_equal(back, log, check_exact=True)
    assert back.attrs["format"] == P.FORMAT
    for key in ("fs", "sensor", "source", "description", "truth"):
        assert back.attrs[key] == log.attrs[key]
    # pyarrow itself (an independent reader) sees the same doubles and our attrs as JSON metadata
    tab = pq.read_table(p)
    np.testing.assert_array_equal(tab.column("gyro_x").to_numpy(), log["gyro_x"].to_numpy())
    assert P.read_attrs(p)["description"] == log.attrs["description"]


def test_parquet_chunks_cover_the_log(tmp_path):
    log = _log(5000)
    p = P.write(log, tmp_path / "c.parquet", row_group_rows=777)
    parts = list(P.iter_chunks(p, ["acc_z", "gyro_x"]))
    assert len(parts) == -(-5000 // 777)
    t = np.concatenate([a for a, _ in parts])
    v = np.vstack([b for _, b in parts])
    np.testing.assert_array_equal(t, log.index.to_numpy())
    np.testing.assert_array_equal(v, log[["acc_z", "gyro_x"]].to_numpy())
    assert P.num_rows(p) == 5000 and P.column_names(p)[:6] == list(log.columns[:6])
    with pytest.raises(LogFormatError, match="no column"):
        next(P.iter_chunks(p, ["mag_x"]))


def test_parquet_bad_files(tmp_path):
    trunc = tmp_path / "trunc.parquet"
    good = save_log(_log(), tmp_path / "g.parquet").read_bytes()
    trunc.write_bytes(good[: len(good) // 2])
    with pytest.raises(LogFormatError, match="trunc.parquet.*not a readable Parquet"):
        load_log(trunc)
    foreign = tmp_path / "foreign.parquet"
    pq.write_table(pd.DataFrame({"t": [0.0, 0.1], "gyro_x": [1.0, 2.0]}).pipe(
        lambda d: __import__("pyarrow").Table.from_pandas(d, preserve_index=False)), foreign)
    with pytest.raises(LogFormatError, match="without imuvib attrs"):
        load_log(foreign)


def test_appender_is_a_valid_log_after_every_append(tmp_path):
    log = _log(2000)
    cols = list(log.columns)
    p = tmp_path / "app.parquet"
    app = P.Appender(p, cols, {"fs": log.attrs["fs"], "sensor": "s"})
    assert P.num_rows(p) == 0
    edges = [0, 1, 300, 301, 1200, 2000]
    for a, b in zip(edges[:-1], edges[1:]):
        app.append(log.index[a:b], log.iloc[a:b].to_numpy())
        part = load_log(p)  # read as it stands, while the recording goes on (an Arrow stream until closed)
        assert len(part) == b and p.read_bytes()[:4] != b"PAR1"
        np.testing.assert_array_equal(part.index.to_numpy(), log.index[:b])
    app.close({k: v for k, v in log.attrs.items() if k != "gaps"})
    assert p.read_bytes()[:4] == b"PAR1"
    back = load_log(p)
    pd.testing.assert_frame_equal(back, log, check_exact=True)
    assert pq.ParquetFile(p).metadata.num_row_groups == 5


def test_appender_survives_a_kill(tmp_path):
    """A writer process killed with SIGKILL mid-run leaves a readable log of every row appended so far."""
    p = tmp_path / "killed.parquet"
    code = textwrap.dedent(f"""
        import numpy as np, sys
        from imuvib.formats.parquet import Appender
        app = Appender({str(p)!r}, ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"], {{"fs": 100.0}})
        k = 0
        while True:
            t = (np.arange(50) + 50 * k) / 100.0
            app.append(t, np.full((50, 6), float(k)))
            k += 1
            print(k, flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    for _ in range(20):
        proc.stdout.readline()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert p.read_bytes()[:4] != b"PAR1"                 # the recording's Arrow stream, as the kill left it
    back = load_log(p)
    assert p.read_bytes()[:4] == b"PAR1"                 # converted to Parquet by its first reading
    n = len(back)
    assert n >= 20 * 50 and n % 50 == 0
    pd.testing.assert_frame_equal(load_log(p), back)
    np.testing.assert_array_equal(back.index.to_numpy(), np.arange(n) / 100.0)
    np.testing.assert_array_equal(back["gyro_x"].to_numpy(), np.repeat(np.arange(n // 50), 50).astype(float))


# --------------------------------------------------------------------------------------------- fast CSV writer


def test_csv_writer_bytes_equal_pandas(tmp_path, monkeypatch):
    monkeypatch.setattr(project_csv, "WRITE_CHUNK", 1000)  # several chunks
    log = _log(4321)
    rng = np.random.default_rng(5)
    # values across every magnitude and the notation switches of repr (1e-4, 1e16), whole numbers, signed zero
    log["gyro_y"] = rng.standard_normal(len(log)) * 10.0 ** rng.integers(-12, 20, len(log))
    log.iloc[:12, 1] = [0.0, -0.0, 1e-4, 9.99999e-5, 1e16, 9999999999999998.0, 1e10, 9999999999.5, 5e-324,
                        1.7976931348623157e308, 3.0, -7.0]
    ours = project_csv.write(log, tmp_path / "new.csv").read_bytes()
    theirs = write_pandas_csv(log, tmp_path / "old.csv").read_bytes()
    assert ours == theirs
    pd.testing.assert_frame_equal(load_log(tmp_path / "new.csv"), log, check_exact=True)


def test_format_column_is_repr():
    rng = np.random.default_rng(9)
    x = np.concatenate([rng.standard_normal(50_000) * 10.0 ** rng.uniform(-30, 30, 50_000), [np.nan, np.inf, -np.inf]])
    x = np.concatenate([x, np.round(x)])
    got = project_csv.format_column(x).to_pylist()
    assert got == [repr(v) if v == v else "" for v in x.tolist()]
