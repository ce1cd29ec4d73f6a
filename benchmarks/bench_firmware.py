"""Replay speed of the firmware chains (imuvib.firmware) on a synthetic 20 s quadcopter flight at 2 kHz (4 motors,
RPM telemetry, throttle), against peers measured in the same run:

* the moving-notch runner ``biquad.run_blocks`` (coefficients per update block, run by the compiled DF1
  recursion ``imuvib.kernels.biquad_df1``) against the same blocks through ``scipy.signal.lfilter`` one block at
  a time (state carried between calls), on one slot of Betaflight's RPM filter (1 ms updates), and against
  ``lfilter`` of the fixed section (the floor);
* each firmware's whole recommended chain (``Chain.apply``) against ``scipy.signal.sosfilt`` of the same number of
  fixed biquads.

Run: ``.venv/bin/python benchmarks/bench_firmware.py``.
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import signal

from _timing import best_of
from imuvib.firmware import biquad, firmware_chain

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from lfilter_peer import lfilter_blocks  # noqa: E402  (the peer, shared with tests/test_kernels.py)


def flight(fs=2000.0, T=20.0, seed=0):
    rng = np.random.default_rng(seed)
    n = int(T * fs)
    t = np.arange(n) / fs
    thr = 0.45 + 0.12 * np.sin(2 * np.pi * 0.15 * t)
    cols, g = {}, 0.003 * rng.standard_normal((n, 3))
    for i in range(4):
        f = 120 * (1 + 0.02 * (i - 1.5)) * np.sqrt(thr / 0.45)
        ph = 2 * np.pi * np.cumsum(f) / fs
        g += sum(a * np.sin(k * ph)[:, None] for k, a in ((1, 0.05), (2, 0.03), (3, 0.01)))
        cols[f"rpm_{i + 1}"] = f * 60
    df = pd.DataFrame({"gyro_x": g[:, 0], "gyro_y": g[:, 1], "gyro_z": g[:, 2], **cols, "throttle": thr},
                      index=pd.Index(t, name="t"))
    df.attrs["fs"] = fs
    return df


def main() -> None:
    log = flight()
    fs = log.attrs["fs"]
    x = log[["gyro_x", "gyro_y", "gyro_z"]].to_numpy()
    starts = np.arange(0, len(x), 2)  # Betaflight: every 1 ms at 2 kHz
    f = 120 + 20 * np.sin(np.arange(len(starts)) / 500)
    b, a = biquad.rbj_notch(fs, f, 5.0)
    t_scan, y_scan = best_of(lambda: biquad.run_blocks(x, starts, b, a, init="zero"), repeat=3)
    t_peer, y_peer = best_of(lambda: lfilter_blocks(x, starts, b, a), repeat=1)
    t_floor, _ = best_of(lambda: signal.lfilter(b[0], a[0], x, axis=0), repeat=3)
    err = float(np.max(np.abs(y_scan - y_peer)))
    print(f"one moving notch, {len(x)} samples × 3, {len(starts)} coefficient updates:")
    print(f"  run_blocks (compiled):    {t_scan * 1e3:8.1f} ms")
    print(f"  lfilter per block (peer): {t_peer * 1e3:8.1f} ms   ratio peer/ours = {t_peer / t_scan:.1f}   "
          f"(max |difference| {err:.1e})")
    print(f"  lfilter, fixed (floor):   {t_floor * 1e3:8.1f} ms   ratio ours/floor = {t_scan / t_floor:.1f}")
    params = {"px4": {"IMU_GYRO_DNF_EN": 1, "IMU_GYRO_CUTOFF": 120.0},
              "ardupilot": {"INS_HNTCH_ENABLE": 1, "INS_HNTCH_MODE": 3, "INS_HNTCH_REF": 1.0, "INS_HNTCH_FREQ": 80.0,
                            "INS_HNTCH_BW": 40.0, "INS_HNTCH_HMNCS": 7, "INS_HNTCH_OPTS": 2, "INS_GYRO_FILTER": 120.0},
              "betaflight": {"rpm_filter_min_hz": 60, "dyn_notch_count": 0}}
    for fw, p in params.items():
        ch = firmware_chain(p, fw, fs, log=log)
        secs = ch.sections()
        sos = np.array([np.concatenate([bb, aa]) for bb, aa in secs])
        t_ch, _ = best_of(lambda: ch.apply(log), repeat=2)
        t_sos, _ = best_of(lambda: signal.sosfilt(sos, x, axis=0), repeat=3)
        print(f"{fw:10s} chain, {len(secs):2d} biquads: apply {t_ch * 1e3:8.1f} ms   fixed sosfilt {t_sos * 1e3:6.1f} ms   "
              f"ratio {t_ch / t_sos:.0f}")


if __name__ == "__main__":
    main()
