"""Several static runs of one sensor compared: per-run terms, between-run spread, first/second-half stationarity."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.stats

from .estimator import AllanDeviation, allan_deviation
from .fit import fit_noise_terms
from .logs import _AXES, _log_axes, analyse_log, to_display
from .terms import NoiseTerm

@dataclass(frozen=True)
class RunComparison:
    """Result of :func:`compare_runs` (display units of :data:`DISPLAY_UNITS`).

    Attributes
    ----------
    per_run : pandas.DataFrame
        One row per (run, axis): N, B (fitted, NaN if unresolved), floor, K and their half-widths.
    spread : pandas.DataFrame
        Per axis and term: mean over runs, between-run std, relative std, and χ²/dof of the runs against their own
        intervals (≫ 1: the intervals understate the run-to-run spread).
    halves : pandas.DataFrame
        Per (run, axis) for runs given as logs: N and K (or its bound) of the first and second half, their ratio;
        ``changed`` when the random walks of the halves differ by more than :data:`CHANGE_SIGMAS` combined standard
        errors (warm-up, non-stationarity).
    """

    per_run: object
    spread: object
    halves: object


def _run_terms(res: AllanDeviation, axis_name: str) -> dict:
    nt = fit_noise_terms(res)
    row = {}
    for term, s in (("random_walk", "N"), ("bias_instability", "B"), ("rate_random_walk", "K")):
        t = getattr(nt, term)
        (v, lo, hi, bd), _ = to_display(axis_name, term, [t.value, t.low, t.high, t.bound])
        row[s], row[f"{s} ±"], row[f"{s} bound"] = float(v), float((hi - lo) / 2) if t.resolved else np.nan, float(bd)
    (f, fl, fh), _ = to_display(axis_name, "bias_instability", [nt.floor.value, nt.floor.low, nt.floor.high])
    row["floor"], row["floor ±"] = float(f), float((fh - fl) / 2)
    row["adequate"] = nt.adequate
    return row


#: Two estimates differ when their log difference exceeds this many combined standard errors.
CHANGE_SIGMAS = 3.0


def _differ(t1: NoiseTerm, t2: NoiseTerm, confidence: float) -> bool:
    """Whether two resolved terms differ by more than :data:`CHANGE_SIGMAS` combined (log) standard errors."""
    z = scipy.stats.norm.ppf(0.5 + confidence / 2)
    se = [(math.log(t.high) - math.log(t.low)) / (2 * z) for t in (t1, t2)]
    return abs(math.log(t2.value / t1.value)) > CHANGE_SIGMAS * math.hypot(*se)


def compare_runs(results, *, names=None) -> RunComparison:
    """Compare several static runs of one sensor: per-run terms, between-run spread, stationarity.

    Parameters
    ----------
    results : sequence of pandas.DataFrame or AllanDeviation
        Static logs, or Allan deviations (one or several columns; columns are named like the log's axes if
        there are six, else ``col0``, ``col1``, ...). The half-split stationarity check needs logs.
    names : sequence of str, optional
        Run names (default ``run1``, ``run2``, ...).

    Returns
    -------
    RunComparison

    Raises
    ------
    ValueError
        Fewer than two runs.
    """
    import pandas as pd

    results = list(results)
    if len(results) < 2:
        raise ValueError(f"compare_runs needs at least two runs, got {len(results)}")
    names = list(names) if names is not None else [f"run{i + 1}" for i in range(len(results))]
    rows, halves = [], []
    for name, item in zip(names, results):
        if isinstance(item, AllanDeviation):
            k = item.n_columns
            labels = list(_AXES) if k == 6 else [f"col{j}" for j in range(k)]
            cols = {lab: item.column(j) for j, lab in enumerate(labels)}
        else:
            axes, fs = _log_axes(item)
            res = allan_deviation(item[axes].to_numpy(dtype=float), fs)
            cols = {a: res.column(j) for j, a in enumerate(axes)}
            n2 = len(item) // 2
            first = analyse_log(item.iloc[:n2])
            second = analyse_log(item.iloc[n2:])
            for a in axes:
                h = {"run": name, "axis": a}
                for term, s in (("random_walk", "N"), ("rate_random_walk", "K")):
                    t1, t2 = getattr(first.terms[a], term), getattr(second.terms[a], term)
                    h[f"{s} first"] = float(to_display(a, term, t1.quoted)[0])
                    h[f"{s} second"] = float(to_display(a, term, t2.quoted)[0])
                    h[f"{s} ratio"] = h[f"{s} second"] / h[f"{s} first"]
                t1, t2 = first.terms[a].random_walk, second.terms[a].random_walk
                h["changed"] = bool(t1.resolved and t2.resolved and _differ(t1, t2, first.terms[a].confidence))
                halves.append(h)
        for a, r in cols.items():
            rows.append({"run": name, "axis": a, **_run_terms(r, a if a in _AXES else "gyro_x")})
    per_run = pd.DataFrame(rows).set_index(["run", "axis"])
    spread = []
    for a, g in per_run.groupby(level="axis", sort=False):
        for s in ("N", "B", "floor"):
            v, e = g[s].to_numpy(float), g[f"{s} ±"].to_numpy(float)
            ok = np.isfinite(v) & np.isfinite(e) & (e > 0)
            w = 1 / e[ok] ** 2
            mean_w = float(np.sum(w * v[ok]) / np.sum(w)) if ok.sum() else np.nan
            chi2 = float(np.sum(((v[ok] - mean_w) / e[ok]) ** 2) / (ok.sum() - 1)) if ok.sum() > 1 else np.nan
            finite = v[np.isfinite(v)]
            spread.append({"axis": a, "term": s, "runs": len(finite),
                           "mean": float(finite.mean()) if len(finite) else np.nan,
                           "std": float(finite.std(ddof=1)) if len(finite) > 1 else np.nan,
                           "rel std": float(finite.std(ddof=1) / finite.mean()) if len(finite) > 1 else np.nan,
                           "chi2/dof": chi2})
    halves_df = pd.DataFrame(halves).set_index(["run", "axis"]) if halves else pd.DataFrame()
    return RunComparison(per_run=per_run, spread=pd.DataFrame(spread).set_index(["axis", "term"]), halves=halves_df)


__all__ = ["CHANGE_SIGMAS", "RunComparison", "compare_runs"]
