"""The Allan deviation drawn on given matplotlib axes, with its band and the fitted term lines.

It imports no plotting library itself (the caller passes the axes), so it stays in the analysis layer beside the
result types it draws."""

from __future__ import annotations

import numpy as np

from .estimator import AllanDeviation
from .terms import _SHORT, TERMS, NoiseTerms


def plot_adev(ax, res: AllanDeviation, *, column: int = 0, terms: NoiseTerms | None = None, scale: float = 1.0,
              color=None, label: str | None = None, band: bool = True):
    """Allan deviation (times ``scale``, for display units) on log-log axes, with its confidence band and, if
    ``terms`` is given, the fitted model and its resolved term lines (dashed)."""
    r = res.column(column)
    line, = ax.loglog(r.tau, r.adev * scale, color=color, label=label or "Allan deviation")
    c = line.get_color()
    if band:
        ax.fill_between(r.tau, r.ci_low * scale, r.ci_high * scale, color=c, alpha=0.2, lw=0,
                        label=f"{100 * r.confidence:.0f} % interval")
    if terms is not None:
        tt = np.geomspace(r.tau[0], r.tau[-1], 200)
        tt = np.geomspace(terms.window[0], terms.window[1], 200) if np.isfinite(terms.window[0]) else tt
        ax.loglog(tt, terms.adev(tt) * scale, color="k", lw=0.9,
                  label="fit" + (" (+ extra terms)" if terms.extra else " (5 terms)"))
        styles = dict(quantization=":", random_walk="--", bias_instability="-.", rate_random_walk=(0, (5, 2, 1, 2)),
                      rate_ramp=(0, (1, 3)))
        for name in TERMS:
            if getattr(terms, name).resolved:
                ax.loglog(tt, terms.adev(tt, terms=(name,)) * scale, color="0.35", lw=0.8, ls=styles[name],
                          label=_SHORT[name])
    return line

__all__ = ["plot_adev"]
