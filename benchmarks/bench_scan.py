"""Throughput of ``imuvib scan``: logs per second on a folder of generated logs, with 1 and 2 worker processes.

Workload: ``--logs`` (default 200) generated logs, 60 s each at 320 Hz (a mix: static, engine vibration with an
RPM column, a short vibration burst, a clipped gyro; CSV and Parquet alternating), written once into a temporary
folder. Each configuration scans the folder once end to end (process start-up included) and prints logs/s; the
ratio is 2 workers against 1 in the same run.

Run: ``python benchmarks/bench_scan.py [--logs 200]``
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

FS = 320.0


def make_logs(folder: Path, count: int, seconds: float = 60.0) -> None:
    from imuvib.datasheet import GYRO_RANGE
    from imuvib.io import make_log, save_log

    n = int(seconds * FS)
    t = np.arange(n) / FS
    for k in range(count):
        rng = np.random.default_rng(k)
        gyro = 1e-3 * rng.standard_normal((n, 3))
        acc = 0.02 * rng.standard_normal((n, 3)) + [0.0, 0.0, -9.80665]
        extra = {}
        kind = k % 4
        if kind == 1:
            rpm = 2400 + 600 * rng.random()
            acc[:, 2] += 2.0 * np.sin(2 * np.pi * 2 * rpm / 60 * t)
            extra["rpm"] = np.full(n, rpm)
        elif kind == 2:
            acc[3200:3520, 0] += 12.0 * np.sin(2 * np.pi * 60.0 * t[3200:3520])
        elif kind == 3:
            gyro[100:110, 1] = GYRO_RANGE
        log = make_log(t, gyro=gyro, acc=acc, fs=FS, sensor="sim", source="bench_scan", description=f"log {k}",
                       **extra)
        save_log(log, folder / f"log{k:03d}.{'csv' if k % 2 else 'parquet'}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=200)
    args = ap.parse_args(argv)
    from imuvib import scan

    print(f"cpus: {os.cpu_count()}")
    with tempfile.TemporaryDirectory(prefix="imuvib-bench-scan-") as d:
        logs = Path(d) / "logs"
        logs.mkdir()
        t0 = time.perf_counter()
        make_logs(logs, args.logs)
        print(f"{args.logs} logs of 60 s at {FS:g} Hz generated in {time.perf_counter() - t0:.0f} s")
        rates = {}
        for jobs in (1, 2):
            t0 = time.perf_counter()
            table = scan.scan(logs, Path(d) / f"summary{jobs}.parquet", jobs=jobs)
            wall = time.perf_counter() - t0
            rates[jobs] = len(table) / wall
            bad = int((table["verdict"] == "error").sum())
            print(f"  --jobs {jobs}: {len(table)} logs in {wall:6.1f} s = {rates[jobs]:6.2f} logs/s ({bad} errors)")
        print(f"  ratio 2 workers / 1 worker: {rates[2] / rates[1]:.2f} x")


if __name__ == "__main__":
    main()
