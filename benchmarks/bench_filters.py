"""Filter speed on the 35-minute flight (218,354 samples × 3 gyros at 100 Hz) and the RC model at 320 Hz.

* The tracking notch bank (``filters.harmonic_notch`` on the harmonics placed from the log's rpm, coefficients
  updated every ``round(fs/64)`` samples, run as a per-sample DF1 biquad by a vectorised scan) against two peers
  measured in the same run: a fixed bank at the median speed through ``scipy.signal.sosfilt`` (the floor: the
  same number of biquads, no updates) and a per-sample direct-form-I loop in Python (the obvious way to write a
  time-varying biquad; timed on a slice and scaled).
* The 16 filters of Table 4.3 applied to the same signal, each against ``scipy.signal.sosfilt``/``lfilter`` of the
  same coefficients where that is what it runs (a check that the wrapper adds nothing).

Run: ``.venv/bin/python benchmarks/bench_filters.py``.
"""

import numpy as np
from scipy import signal

from _timing import best_of
from imuvib import data, filters, spectra
from imuvib.io import ACC, GYRO


def df1_loop(x, fs, track, harmonics=(1, 2, 3), bw=8.0, block=2, f_min=10.0):
    """Per-sample time-varying notch cascade (DF1), centres from ``track`` at each block's middle."""
    y = np.array(x, float)
    n = len(y)
    for k in harmonics:
        xin, out = y.copy(), np.empty_like(y)
        x1 = x2 = xin[0]
        y1 = y2 = xin[0]
        b = a = None
        for i in range(n):
            if i % block == 0:
                fc = spectra.alias_frequency(k * track[min(i + block // 2, n - 1)], fs)
                b, a = signal.iirnotch(fc, fc / bw, fs=fs) if f_min <= fc <= 0.499 * fs else (None, None)
            if b is None:
                out[i] = xin[i]
            else:
                out[i] = b[0] * xin[i] + b[1] * x1 + b[2] * x2 - a[1] * y1 - a[2] * y2
            x2, x1, y2, y1 = x1, xin[i], y1, out[i]
        y = out
    return y


def main() -> None:
    fl = data.load("flight")
    fs = fl.attrs["fs"]
    x = fl[GYRO].to_numpy()
    lines = spectra.engine_lines(fl[GYRO + ACC].to_numpy(), fs, rpm=fl["rpm"].to_numpy())
    h = lines.harmonics
    bank = filters.harmonic_notch(fs, h)
    block = max(1, int(round(fs / bank.info["update_hz"])))
    t_bank, _ = best_of(lambda: bank.apply(x), repeat=3)
    f_med = float(np.median(h.f0))
    fixed = filters.harmonic_notch(fs, f_med)
    t_fixed, _ = best_of(lambda: fixed.apply(x), repeat=3)
    m = 20000
    track = h.per_sample(len(fl), 0.0)
    t_loop, y_loop = best_of(lambda: df1_loop(x[:m, 0], fs, track[:m], block=block), repeat=1)
    t_loop_all = t_loop * len(x) / m * 3
    # the loop is a restatement: it must give the bank's output
    err = float(np.max(np.abs(y_loop - filters.harmonic_notch(fs, track[:m], harmonics=(1, 2, 3)).apply(x[:m, 0]))))
    print(f"flight: {len(x)} samples × 3 at {fs:g} Hz, fundamental from rpm (median {f_med:.1f} Hz)")
    print(f"  tracking notch bank (3 harmonics, centres updated every {block} samples): {t_bank:6.2f} s")
    print(f"  fixed bank, scipy.signal.sosfilt (floor):         {t_fixed:6.2f} s   ratio bank/fixed = {t_bank / t_fixed:.1f}")
    print(f"  per-sample DF1 loop in Python (scaled from {m}):  {t_loop_all:6.1f} s   ratio loop/bank = "
          f"{t_loop_all / t_bank:.0f}   (max |difference| on the slice {err:.1e})")

    rc = data.load("bellanca_varying")
    fs_rc = rc.attrs["fs"]
    xr = rc[GYRO].to_numpy()
    print(f"RC model, varying thrust: {len(xr)} samples × 3 at {fs_rc:g} Hz")
    for name, flt in filters.thesis_filters(fs_rc).items():
        t, _ = best_of(lambda: flt.apply(xr), repeat=3)
        if flt.sos is not None:
            t_ref, _ = best_of(lambda: signal.sosfilt(flt.sos, xr, axis=0), repeat=3)
            peer = f"sosfilt {t_ref * 1e3:7.1f} ms   ratio {t / t_ref:4.2f}"
        elif getattr(flt, "b", None) is not None:
            t_ref, _ = best_of(lambda: signal.lfilter(flt.b, [1.0], xr, axis=0), repeat=3)
            peer = f"lfilter {t_ref * 1e3:7.1f} ms   ratio {t / t_ref:4.2f}"
        else:
            peer = "(no linear peer)"
        print(f"  {name:8s} order {flt.order:4d}: {t * 1e3:8.1f} ms   {peer}")


if __name__ == "__main__":
    main()
