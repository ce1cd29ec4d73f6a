"""Feedback tuning speed and accuracy (issue 6).

* ``tune_feedback`` over a 20 × 20 gain × rise-time grid on the 2183.54 s / 100 Hz flight (target: under 60 s on
  2 cores), against the naive way — one ``mechanize(feedback=...)`` per grid point (timed on a few points and
  scaled to 400).
* Speed of the closed loop (issue 17): ``mechanize(log, feedback=Feedback.recommended())`` against ``vqf.VQF``
  (6D, ``updateBatch`` on the same samples, and ``evaluate.standard_filter(log, "VQF")`` with its frame
  conversions) and against open-loop ``mechanize``, best of 5 in the same run, on each BROAD trial (or on the
  bundled flight when BROAD is absent); target: ratio to ``vqf.VQF`` ≤ 1.5.
* When the BROAD trials are present (``../shared/data/broad``, or ``$IMUVIB_SHARED/data/broad``): mean
  inclination RMSE and run time of ``Feedback.recommended()`` against ``ahrs`` Madgwick and Mahony and ``vqf``
  VQF / offline VQF (6D, defaults).

* Issue 29, when the BROAD trials are present: per trial, the causal ``Feedback.recommended()`` and the
  after-the-fact ``mechanize(..., smoother=True)`` against ``vqf.VQF`` and ``vqf.offlineVQF``, in-sample and with
  leave-one-out choice of the settings (the smoother's cut-off over ``SMOOTHER_CUTOFFS``; the causal loop over
  ``preset_candidates()``); run-time ratios smoother/offlineVQF (target ≤ 3) and causal/VQF (target ≤ 1.5), best of
  5 in the same run.

  With it, the causal ideas of issue 29 item 2 (weights from the specific-force norm and spread and from the
  rate) scored per trial, and, with ``--vibration``, the rotor-vibration overlay with Madgwick on every trial.

Run: ``.venv/bin/python benchmarks/bench_feedback.py [--skip-grid] [--skip-broad] [--skip-speed]
[--skip-smoother] [--vibration]``.
"""

import os
import sys
import time
from pathlib import Path

import numpy as np

from imuvib import attitude as att
from imuvib import broad, data, evaluate as ev

from _timing import best_of

BROAD = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "data" / "broad"


def speed(logs):
    import vqf

    rec = att.Feedback.recommended()
    att.mechanize(next(iter(logs.values())), feedback=rec)  # compile (cached on disk afterwards)
    print("closed-loop speed (best of 5, same run):")
    ratios, totals = [], [0.0, 0.0]
    for name, lg in logs.items():
        fs = float(lg.attrs["fs"])
        gs = np.ascontiguousarray(lg[att.GYRO].to_numpy() @ np.diag([1.0, -1.0, -1.0]))
        as_ = np.ascontiguousarray(lg[att.ACC].to_numpy() @ np.diag([1.0, -1.0, -1.0]))
        t_fb, _ = best_of(lambda: att.mechanize(lg, feedback=rec), repeat=5)
        t_open, _ = best_of(lambda: att.mechanize(lg), repeat=5)
        t_vqf, _ = best_of(lambda: vqf.VQF(1.0 / fs).updateBatch(gs, as_), repeat=5)
        t_vqf_df, _ = best_of(lambda: ev.standard_filter(lg, "VQF"), repeat=5)
        ratios.append(t_fb / t_vqf)
        totals[0] += t_fb
        totals[1] += t_vqf
        print(f"  {name:36s} {len(lg):7d} samples: recommended {t_fb:6.3f} s, open loop {t_open:6.3f} s, "
              f"vqf.VQF.updateBatch {t_vqf:6.3f} s, standard_filter('VQF') {t_vqf_df:6.3f} s   "
              f"ratio recommended/VQF = {t_fb / t_vqf:4.2f} (to standard_filter {t_fb / t_vqf_df:4.2f})")
    worst = max(ratios)
    print(f"  ratio of the summed times to vqf.VQF: {totals[0] / totals[1]:.2f}; worst single log: {worst:.2f} "
          f"(target <= 1.5: {'OK' if worst <= 1.5 else 'MISSED'}; on a loaded machine a single log's ratio is noisy)")


def grid(fl, h0):
    gains = np.logspace(-2.5, 0.5, 20)
    rts = np.logspace(0.0, 2.5, 20)
    for kw in (dict(error="euler"), dict(error="navigation", rest_bias=True)):
        t0 = time.perf_counter()
        tab = att.tune_feedback(fl, gains=gains, rise_times=rts, heading_rad=h0, **kw)
        t_grid = time.perf_counter() - t0
        # naive: one mechanize per point, timed on 3 points
        pts = [(gains[0], rts[0]), (gains[10], rts[10]), (gains[-1], rts[-1])]
        t0 = time.perf_counter()
        for g, r in pts:
            att.mechanize(fl, heading_rad=h0, feedback=att.Feedback(g, r, **kw))
        t_one = (time.perf_counter() - t0) / len(pts)
        b = tab.attrs["best"]
        print(f"tune_feedback 20×20 ({kw}): {t_grid:6.1f} s   naive 400 × mechanize ≈ {400 * t_one:6.1f} s "
              f"({t_one:.2f} s each)   ratio naive/batched = {400 * t_one / t_grid:.1f}   "
              f"best k={b['gain']:.4f} /s, Tr={b['rise_time']:.1f} s, RMS {np.rad2deg(b['rms']):.2f}°   "
              f"target < 60 s: {'OK' if t_grid < 60 else 'MISSED'}")


def _reference(lg):
    """Feedback.recommended() through the per-sample Python loop (the reference engine), as a frame."""
    import pandas as pd

    from imuvib import quaternion as quat
    from imuvib.attitude import mechanization, prepare

    rec = att.Feedback.recommended()
    q, _ = mechanization.closed_loop(prepare.prepare(lg, rec.integration), rec, engine="reference")
    roll, pitch, yaw = quat.to_euler(q)
    return pd.DataFrame({"roll": roll, "pitch": pitch, "yaw": yaw}, index=lg.index)


def broad_scores():
    logs = {k: broad.load_trial(p) for k, p in broad.trials(BROAD).items()}
    methods = {
        "imuvib Feedback.recommended()": lambda lg: att.mechanize(lg, feedback=att.Feedback.recommended()),
        "imuvib thesis loop (k 0.7, Tr 20)": lambda lg: att.mechanize(lg, feedback=att.Feedback(0.7, 20.0)),
        "imuvib recommended, reference engine": lambda lg: _reference(lg),
        "ahrs Madgwick": lambda lg: ev.standard_filter(lg, "Madgwick"),
        "ahrs Mahony": lambda lg: ev.standard_filter(lg, "Mahony"),
        "vqf VQF": lambda lg: ev.standard_filter(lg, "VQF"),
        "vqf offlineVQF (non-causal)": lambda lg: ev.standard_filter(lg, "offline VQF"),
    }
    tab = ev.compare_methods(logs, methods, score=broad.inclination_rmse)
    per = (tab["rms"].unstack("log") * 180 / np.pi)
    summ = tab.groupby(level="method", sort=False).agg({"rms": "mean", "time": "sum", "samples": "sum"})
    print(f"BROAD ({len(logs)} trials, {int(summ['samples'].iloc[0])} samples): mean inclination RMSE and run time")
    ref = summ.loc["imuvib Feedback.recommended()", "time"]
    for m, row in summ.iterrows():
        trials = "  ".join(f"{v:5.2f}" for v in per.loc[m])
        print(f"  {m:36s} {np.rad2deg(row['rms']):6.3f}°  [{trials}]  {row['time']:7.2f} s  "
              f"(time ratio to recommended {row['time'] / ref:6.2f})")


def smoother_section(logs):
    from imuvib.attitude import smoother as sm

    rec = att.Feedback.recommended()
    deg = 180 / np.pi
    score = broad.inclination_rmse
    rows = {}
    for name, lg in logs.items():
        rows[name] = {
            "causal recommended": score(att.mechanize(lg, feedback=rec), lg) * deg,
            "smoother (default cut-off)": score(att.mechanize(lg, feedback=rec, smoother=True), lg) * deg,
            "vqf.VQF": score(ev.standard_filter(lg, "VQF"), lg) * deg,
            "vqf.offlineVQF": score(ev.standard_filter(lg, "offline VQF"), lg) * deg,
        }
    sm_tab = att.score_smoother(logs, rec, sm.SMOOTHER_CUTOFFS, score) * deg
    sm_loo = att.leave_one_out(sm_tab)
    cands = att.preset_candidates()
    c_tab = att.score_grid(logs, cands, score) * deg
    c_loo = att.leave_one_out(c_tab)
    for name in logs:
        rows[name]["smoother leave-one-out"] = sm_loo.loc[name, "score"]
        rows[name]["smoother in-sample best"] = sm_tab[name].min()
        rows[name]["causal leave-one-out"] = c_loo.loc[name, "score"]
        rows[name]["causal in-sample best"] = c_tab[name].min()
    import pandas as pd

    tab = pd.DataFrame(rows)
    tab["mean"] = tab.mean(axis=1)
    print("issue 29: inclination RMSE [deg] per BROAD trial (columns) and mean")
    with pd.option_context("display.width", 200, "display.max_columns", 10):
        print(tab.round(3).to_string())
    print(f"  smoother mean over the trials' in-sample best cut-off: {sm_tab.mean(axis=1).min():.3f} "
          f"(one cut-off for all, {sm_tab.mean(axis=1).idxmin()} Hz); causal preset grid best mean "
          f"{c_tab.mean(axis=1).min():.3f} ({c_tab.mean(axis=1).idxmin()})")
    print("  smoother leave-one-out choices:", dict(sm_loo["choice"]))
    print("  causal leave-one-out choices:", dict(c_loo["choice"]))
    off, loo = tab.loc["vqf.offlineVQF", "mean"], tab.loc["smoother leave-one-out", "mean"]
    print(f"  smoother leave-one-out {loo:.3f} vs offlineVQF {off:.3f}: {'OK' if loo <= off else 'MISSED'}; "
          f"causal leave-one-out {tab.loc['causal leave-one-out', 'mean']:.3f} (target <= 0.60: "
          f"{'OK' if tab.loc['causal leave-one-out', 'mean'] <= 0.60 else 'MISSED'})")
    import vqf

    print("  run time, best of 5, same run:")
    r_s, r_c = [], []
    for name, lg in logs.items():
        fs = float(lg.attrs["fs"])
        gs = np.ascontiguousarray(lg[att.GYRO].to_numpy() @ np.diag([1.0, -1.0, -1.0]))
        as_ = np.ascontiguousarray(lg[att.ACC].to_numpy() @ np.diag([1.0, -1.0, -1.0]))
        t_s, _ = best_of(lambda: att.mechanize(lg, feedback=rec, smoother=True), repeat=5)
        t_c, _ = best_of(lambda: att.mechanize(lg, feedback=rec), repeat=5)
        t_off, _ = best_of(lambda: vqf.offlineVQF(gs, as_, None, 1.0 / fs), repeat=5)
        t_v, _ = best_of(lambda: vqf.VQF(1.0 / fs).updateBatch(gs, as_), repeat=5)
        r_s.append(t_s / t_off)
        r_c.append(t_c / t_v)
        print(f"    {name:36s} smoother {t_s:6.3f} s, vqf.offlineVQF {t_off:6.3f} s (ratio {t_s / t_off:4.2f}); "
              f"causal {t_c:6.3f} s, vqf.VQF {t_v:6.3f} s (ratio {t_c / t_v:4.2f})")
    print(f"  worst ratio smoother/offlineVQF {max(r_s):.2f} (target <= 3: {'OK' if max(r_s) <= 3 else 'MISSED'}); "
          f"worst causal/VQF {max(r_c):.2f} (target <= 1.5: {'OK' if max(r_c) <= 1.5 else 'MISSED'})")


def causal_ideas(logs):
    """Issue 29 item 2's ideas for the causal loop, measured on the BROAD trials: the accelerometer weighted by how
    far its norm and its short-window spread are from rest, and a smaller gain at high rate, as a weight
    ``1/(1 + (d/s)²)`` on the recommended loop (the weight scales its gain and its error filter's update)."""
    import itertools

    import pandas as pd

    from imuvib.attitude import fast, mechanization, prepare
    from imuvib.attitude.events import gap_mask, reset_mask
    from imuvib.attitude.lowpass import lowpass

    rec = att.Feedback.recommended()
    rows = {}
    for name, lg in logs.items():
        pre = prepare.prepare(lg, rec.integration)
        gyro = pre.gyro - mechanization.bias_from_rest(pre, engine="fast")
        gaps = gap_mask(pre.dt)
        reset = reset_mask(pre.dt, pre.gyro, gaps)
        dt, tau = 1.0 / pre.fs, 0.25
        la = lowpass(pre.acc, tau, dt, pre.acc[0])
        spread = np.sqrt(lowpass(np.sum((pre.acc - la) ** 2, axis=1)[:, None], tau, dt, [0.0])[:, 0]) / pre.g
        norm = lowpass((np.abs(np.linalg.norm(pre.acc, axis=1) - pre.g) / pre.g)[:, None], tau, dt, [0.0])[:, 0]
        rate = np.linalg.norm(lowpass(pre.gyro, tau, dt, pre.gyro[0]), axis=1)
        for sn, ss, sr in itertools.product((0, 0.1, 0.2), (0, 0.1, 0.2), (0, 2.0, 4.0)):
            w = np.ones(len(gyro))
            for d, s_ in ((norm, sn), (spread, ss), (rate, sr)):
                if s_:
                    w = w / (1 + (d / s_) ** 2)
            _, euler, _, _ = fast.mechanize_fast(pre, gyro, rec, w, reset, gaps)
            est = pd.DataFrame({"roll": euler[:, 0], "pitch": euler[:, 1]}, index=lg.index)
            rows.setdefault(f"norm {sn:g}, spread {ss:g}, rate {sr:g} rad/s", {})[name] = (
                broad.inclination_rmse(est, lg) * 180 / np.pi)
    tab = pd.DataFrame(rows).T
    loo = att.leave_one_out(tab)
    print("issue 29 item 2: weights on the causal loop (s of 1/(1 + (d/s)^2); 0: not used), mean inclination RMSE "
          f"[deg]; best five of {len(tab)}, and leave-one-out {loo['score'].mean():.3f}:")
    print(tab.assign(mean=tab.mean(axis=1)).sort_values("mean").head(5).round(3).to_string())


def vibration_tilt_loo(logs, tilts_deg=(0.25, 0.5, 1.0, 2.0, 4.0), levels=(0.5, 1.0, 2.0, 4.0)):
    """Issue 29 item 3: the vibration weight's θ_ref (``VIB_TILT``) chosen leave-one-out over the BROAD trials,
    scored per trial as the mean inclination RMSE over the overlay levels (``Feedback(vibration=True)`` on the
    recommended loop; the weight computed as inside ``mechanize`` but with each θ_ref)."""
    from dataclasses import replace

    import pandas as pd

    from imuvib.attitude import fast, mechanization, prepare, vibration as vb
    from imuvib.attitude.events import gap_mask, reset_mask

    fb = replace(att.Feedback.recommended(), vibration=True)
    rows = {}
    for name, lg in logs.items():
        for level in levels:
            o = vb.rotor_overlay(lg, level, start_s=10.0)
            pre = prepare.prepare(o, fb.integration)
            gyro = pre.gyro - mechanization.bias_from_rest(pre, engine="fast")
            gaps = gap_mask(pre.dt)
            reset = reset_mask(pre.dt, pre.gyro, gaps)
            vib = vb.acc_vibration(pre.acc, pre.fs)
            for tilt in tilts_deg:
                w = vb.vibration_weight(pre.acc, pre.fs, pre.g, fb.gain, fb.rise_time, tilt=np.radians(tilt), vib=vib)
                _, euler, _, _ = fast.mechanize_fast(pre, gyro, fb, w, reset, gaps, w * w)
                est = pd.DataFrame({"roll": euler[:, 0], "pitch": euler[:, 1]}, index=lg.index)
                rows.setdefault(tilt, {}).setdefault(name, []).append(broad.inclination_rmse(est, lg) * 180 / np.pi)
    tab = pd.DataFrame({t: {n: float(np.mean(v)) for n, v in d.items()} for t, d in rows.items()}).T
    tab.index.name = "tilt_deg"
    loo = att.leave_one_out(tab)
    print(f"issue 29 item 3: VIB_TILT (deg) against the mean inclination RMSE over the overlay levels {levels} g, "
          f"per trial; in-sample best {tab.mean(axis=1).idxmin()} deg ({tab.mean(axis=1).min():.3f}); "
          f"leave-one-out {loo['score'].mean():.3f}, choices {dict(loo['choice'])}")
    print(tab.assign(mean=tab.mean(axis=1)).round(3).to_string())


def vibration_section(logs):
    """Issue 29 item 3 on BROAD with Madgwick on every trial and level (slow: about 12 s per trial and level)."""
    from imuvib.chapters import feedback_tuning as ch

    tab = ch.vibration_table(logs, broad.inclination_rmse, madgwick=True)
    print("issue 29 item 3: inclination RMSE [deg] against the rotor-vibration overlay (mean of the BROAD trials):")
    print(tab.groupby(level="level_g").mean().round(3).to_string())


def main(argv):
    if "--skip-speed" not in argv:
        if BROAD.is_dir():
            speed({k: broad.load_trial(p) for k, p in broad.trials(BROAD).items()})
        else:
            speed({"flight": data.load("flight")})
    if "--skip-grid" not in argv:
        fl = data.load("flight")
        grid(fl, float(fl["ref_yaw"].iloc[0]))
    if "--skip-smoother" not in argv and BROAD.is_dir():
        smoother_section({k: broad.load_trial(p) for k, p in broad.trials(BROAD).items()})
        causal_ideas({k: broad.load_trial(p) for k, p in broad.trials(BROAD).items()})
    if "--vibration" in argv and BROAD.is_dir():
        vibration_tilt_loo({k: broad.load_trial(p) for k, p in broad.trials(BROAD).items()})
        vibration_section({k: broad.load_trial(p) for k, p in broad.trials(BROAD).items()})
    if "--skip-broad" not in argv:
        if BROAD.is_dir():
            broad_scores()
        else:
            print("BROAD trials not found; skipped")


if __name__ == "__main__":
    main(sys.argv[1:])
