"""Speed of the attitude mechanization (issue 5).

* One open-loop mechanization of the 2183.54 s / 100 Hz flight (target: well under 2 s), against
  ``ahrs.filters.Madgwick`` and ``vqf.offlineVQF`` on the same log (both 6D, library defaults).
* The whole performance grid of chapter 4 (4 data sets × 18 filters; target: under 60 s).

Run: ``.venv/bin/python benchmarks/bench_attitude.py [--skip-ahrs]``.
"""

import sys
import time

import numpy as np

from imuvib import attitude as att
from imuvib import data, evaluate as ev, filters
from _timing import best_of




def main(argv):
    fl = data.load("flight")
    n = len(fl)
    h0 = float(fl["ref_yaw"].iloc[0])
    att.mechanize(fl.iloc[:1000])  # compile the integration first (cached on disk afterwards)
    t_mech, out = best_of(lambda: att.mechanize(fl, heading_rad=h0))
    print(f"flight: {n} samples at {fl.attrs['fs']:.0f} Hz")
    print(f"imuvib.attitude.mechanize (open loop)     {t_mech:8.3f} s  ({t_mech / n * 1e6:.2f} µs/sample)"
          f"   roll/pitch RMS {np.rad2deg(att.rms_error(out, fl)):.2f}°")
    t_vqf, q = best_of(lambda: ev.standard_filter(fl, "offline VQF"))
    print(f"vqf.offlineVQF                            {t_vqf:8.3f} s  ({t_vqf / n * 1e6:.2f} µs/sample)"
          f"   ratio vqf/imuvib = {t_vqf / t_mech:.2f}")
    att.mechanize(fl.iloc[:1000], feedback=att.Feedback.recommended())  # compile first
    t_fb, _ = best_of(lambda: att.mechanize(fl, heading_rad=h0, feedback=att.Feedback.recommended()), repeat=3)
    print(f"imuvib.attitude.mechanize (with feedback) {t_fb:8.3f} s  ({t_fb / n * 1e6:.2f} µs/sample, compiled loop)")
    if "--skip-ahrs" not in argv:
        t_mad, _ = best_of(lambda: ev.standard_filter(fl, "Madgwick"), repeat=1)
        print(f"ahrs.filters.Madgwick                     {t_mad:8.3f} s  ({t_mad / n * 1e6:.2f} µs/sample)"
              f"   ratio Madgwick/imuvib = {t_mad / t_mech:.1f}, Madgwick/imuvib-with-feedback = {t_mad / t_fb:.1f}")
    print("target: open loop < 2 s:", "OK" if t_mech < 2.0 else "MISSED")

    # the performance grid of notebook 04
    t0 = time.perf_counter()
    names = ["rotip_still", "rotip_vibration", "bellanca_varying", "bellanca_high_rpm"]
    logs = {k: data.load(k) for k in names}
    t_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    fset = filters.thesis_filters(320.0)
    cells = 0
    for k, log in logs.items():
        fl_k = dict(fset)
        notch = ev.rpm_notch(log)
        if notch is not None:
            fl_k["notch bank"] = notch
        kw = {"heading_rad": float(log["ref_yaw"].iloc[0])} if "ref_yaw" in log else {}
        tab = ev.performance_table({k: log}, fl_k, **kw)
        cells += len(tab)
    t_grid = time.perf_counter() - t0
    print(f"performance grid: {cells} mechanizations (4 data sets × filters incl. design) in {t_grid:.2f} s "
          f"(+ {t_load:.2f} s loading); target < 60 s:", "OK" if t_grid < 60 else "MISSED")


if __name__ == "__main__":
    main(sys.argv[1:])
