"""Speed of imuvib.allan.allan_deviation against allantools.oadev (same run, same data, same τ).

Workload: the thesis's static log size, 1.08 M samples × 6 axes at 231.5859 Hz (the bundled simulated ``static``
log when it can be loaded, otherwise white noise of that size). Prints wall times (best of ``--repeat``) and ratios:

1. default grid (100 τ, m = 1 … N/4): imuvib (all six axes in one call) vs allantools.oadev axis by axis, with the
   maximum relative difference;
2. ``taus="all"`` (every m up to N/4, ≈ 270 000 τ per axis): imuvib's time; allantools is timed on a subset of
   τ spread over the range and extrapolated (running it on every τ would take most of an hour);
3. optionally the real ADIS16405 static log (../shared/data/adis16405-static beside the repository, 1 M samples × 6 at 100 Hz).

Run: ``.venv/bin/python benchmarks/bench_allan.py [--repeat 3] [--no-all]``
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from imuvib import allan
from _timing import best_of

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "adis16405-static" / "adis16405_static_run1_counts.npz"




def thesis_log():
    try:
        import imuvib.data as data

        df = data.load("static")
        cols = ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"]
        return df[cols].to_numpy(), float(df.attrs["fs"]), "simulated static log"
    except Exception as e:  # pragma: no cover - fallback when the data set cannot be built
        rng = np.random.default_rng(0)
        return rng.standard_normal((1_083_822, 6)), 231.5859, f"white noise (static log unavailable: {e})"


def compare_default(x, fs, repeat, label):
    import allantools

    t_ours, res = best_of(lambda: allan.allan_deviation(x, fs), repeat)

    def peer():
        return [allantools.oadev(x[:, j], rate=fs, data_type="freq", taus=res.tau)[1] for j in range(x.shape[1])]

    t_peer, ref = best_of(peer, repeat)
    rel = max(float(np.max(np.abs(res.adev[:, j] / ref[j] - 1))) for j in range(x.shape[1]))
    print(f"[{label}] {x.shape[0]:,} samples x {x.shape[1]} axes, default grid ({len(res.tau)} tau)")
    print(f"  imuvib.allan.allan_deviation : {t_ours:8.3f} s")
    print(f"  allantools.oadev (per axis)  : {t_peer:8.3f} s")
    print(f"  ratio allantools / imuvib    : {t_peer / t_ours:8.2f} x   (max relative difference {rel:.1e})")
    return res


def all_grid(x, fs, repeat):
    import allantools

    t_ours, res = best_of(lambda: allan.allan_deviation(x, fs, "all"), repeat)
    n_tau = len(res.tau)
    sub = np.unique(np.round(np.linspace(1, res.m[-1], 40)).astype(int))
    t0 = time.perf_counter()
    ref = allantools.oadev(x[:, 0], rate=fs, data_type="freq", taus=sub / fs)[1]
    t_sub = time.perf_counter() - t0
    per_tau = t_sub / len(sub)
    extrap = per_tau * n_tau * x.shape[1]
    rel = float(np.max(np.abs(res.adev[sub - 1, 0] / ref - 1)))
    print(f"  taus='all' ({n_tau:,} tau per axis, {x.shape[1]} axes)")
    print(f"  imuvib.allan.allan_deviation : {t_ours:8.2f} s")
    print(f"  allantools.oadev, measured on {len(sub)} tau of one axis: {1e3 * per_tau:.2f} ms per tau"
          f" -> extrapolated {extrap:8.0f} s ({extrap / 60:.0f} min) for all tau x {x.shape[1]} axes")
    print(f"  ratio allantools / imuvib    : {extrap / t_ours:8.0f} x   (max relative difference on the subset"
          f" {rel:.1e})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-all", action="store_true", help="skip the taus='all' case")
    args = ap.parse_args(argv)
    print(f"cpus: {os.cpu_count()}, numpy {np.__version__}")
    x, fs, label = thesis_log()
    compare_default(x, fs, args.repeat, label)
    if not args.no_all:
        all_grid(x, fs, 1)
    if REAL.exists():
        d = np.load(REAL)
        scale = np.where(np.char.startswith(d["units"].astype(str), "deg"), np.pi / 180, 9.80665) * d["scale"]
        xr = d["counts"].astype(float) * scale
        compare_default(xr, float(d["fs_hz"]), args.repeat, "real ADIS16405 static log")
    else:
        print(f"(real log {REAL} not found: skipped)")


if __name__ == "__main__":
    main()
