"""``python -m imuvib report`` on a 35-minute 100 Hz flight (issue 18: target under 30 s on 2 cores; issue 8 asked 90 s).

The bundled flight (2183.54 s at 100 Hz, with reference attitude and rpm) is saved to CSV, so it goes through the
same path as a user's file, and the report is run through its command line — the default (the chapters' analysis
of the given log only) and, as the peer, ``--full`` (every chapter re-run whole, the thesis reproduction on the
bundled data included, which is what a report did before the ``bundled`` tags). Each run builds the HTML too; the
per-notebook times are the report's own.

Run: ``.venv/bin/python benchmarks/bench_report.py [--skip-full]``.
"""

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from imuvib import data
from imuvib.io import save_log


def run(log_file: Path, out: Path, *extra) -> tuple[float, dict[str, float]]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "imuvib", "report", "--log", str(log_file), "--out", str(out), *extra],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"report failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    per = {m.group(1): float(m.group(2)) for m in re.finditer(r"^\s+(\d\d_\w+)\s+([\d.]+) s$", proc.stdout, re.M)}
    render = re.search(r"rendered in ([\d.]+) s", proc.stdout)
    per["(render)"] = float(render.group(1)) if render else float("nan")
    return wall, per


def main() -> None:
    flight = data.load("flight")
    with tempfile.TemporaryDirectory() as tmp:
        log_file = save_log(flight, Path(tmp) / "flight.csv")
        print(f"log: {len(flight)} samples, {flight.index[-1] - flight.index[0]:.1f} s at {flight.attrs['fs']:g} Hz")
        wall, per = run(log_file, Path(tmp) / "rep")
        print(f"report (default):  {wall:6.1f} s wall   target < 30 s: {'met' if wall < 30 else 'MISSED'}")
        for k, v in per.items():
            print(f"    {k:26s} {v:6.1f} s")
        if "--skip-full" not in sys.argv:
            wall_full, per_full = run(log_file, Path(tmp) / "rep_full", "--full")
            print(f"report --full:     {wall_full:6.1f} s wall")
            for k, v in per_full.items():
                print(f"    {k:26s} {v:6.1f} s")
            print(f"ratio --full / default = {wall_full / wall:.2f}")


if __name__ == "__main__":
    main()
