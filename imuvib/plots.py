"""One figure style for every notebook of the book.

Call :func:`use_style` once at the top of a notebook; then build figures with :func:`subplots` and finish each axes
with :func:`label`. Semantic colours (:data:`COLORS`) keep the same meaning across chapters: the raw signal is grey,
the filtered or estimated one blue, the reference black, limits and specifications red dashed.

Units are converted only here, for display: use :data:`DEG` (rad → °) and friends when plotting.
"""

from __future__ import annotations

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np

from .conventions import G0, MG_PER_MPS2, RAD2DEG  # noqa: F401 - G0 re-exported for the notebooks
from .schema import break_at_gaps

__all__ = ["DEG", "MG", "COLORS", "AXIS_COLORS", "COLUMN_WIDTH_IN", "STYLE", "use_style", "alt_text", "subplots",
           "label", "plot_log", "plot_attitude", "plot_runs"]

#: Display conversions (multiply an SI value by these): rad → ° and m/s² → mg (from :mod:`imuvib.conventions`).
DEG = RAD2DEG
MG = MG_PER_MPS2

#: Semantic colours shared by all chapters.
COLORS = {
    "raw": "0.55",
    "filtered": "C0",
    "estimate": "C0",
    "reference": "k",
    "limit": "C3",
    "accel": "C1",
    "gyro": "C0",
    "x": "C0",
    "y": "C1",
    "z": "C2",
    "alt": "C4",
}

#: Axis colours in x, y, z order.
AXIS_COLORS = (COLORS["x"], COLORS["y"], COLORS["z"])

#: The widest figure [in] the book draws: at the style's 110 dpi, 748 px, inside the 772 px text column of the
#: rendered book (with room for a tight bounding box), so a figure is shown at its own size and never shrunk (its
#: labels stay legible).
COLUMN_WIDTH_IN = 6.8

STYLE = {
    "figure.figsize": (COLUMN_WIDTH_IN, 3.6),
    "figure.dpi": 110,
    "savefig.dpi": 110,
    "figure.constrained_layout.use": True,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linestyle": "-",
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.titlesize": 11,
    "axes.titleweight": "bold",
    "axes.labelsize": 10,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "legend.fontsize": 9,
    "legend.frameon": False,
    "lines.linewidth": 1.2,
    "font.family": "DejaVu Sans",
    "image.cmap": "viridis",
}


def use_style() -> None:
    """Apply the book's figure style (matplotlib rcParams); in a notebook, also give every figure the page shows an
    alt text (:func:`alt_text`), stored as the PNG's Description, which the book's Sphinx extension
    (:func:`imuvib.book.setup`) writes into the page."""
    mpl.rcParams.update(STYLE)
    _alt_text_in_notebooks()


def alt_text(fig) -> str:
    """What a figure shows, for its alt text: the figure's title, then each panel's title and axis labels.

    Parameters
    ----------
    fig : matplotlib.figure.Figure

    Returns
    -------
    str
        E.g. ``"static: 1.3 h at rest. Panels: angular rate [°/s] against time [s]; ..."``; "Figure" when it has no
        title and no labelled axes.
    """
    sup = fig.get_suptitle() if hasattr(fig, "get_suptitle") else ""
    panels = []
    for ax in fig.axes:
        title, x, y = ax.get_title(), ax.get_xlabel(), ax.get_ylabel()
        what = " against ".join(t for t in (y, x) if t)
        text = ": ".join(t for t in (title, what) if t)
        if text and text not in panels:
            panels.append(text)
    parts = [sup] if sup else []
    if panels:
        parts.append("Panels: " + "; ".join(panels[:12]) + ("; …" if len(panels) > 12 else ""))
    return ". ".join(parts) or "Figure"


#: The rendered book's text column [px]: no figure is shown wider (:data:`COLUMN_WIDTH_IN` draws inside it).
COLUMN_PX = 772


def _wrap_titles(fig) -> None:
    """Break each panel title into lines that fit its panel (about 0.6 em per character of the title's font)."""
    import textwrap

    fig.canvas.draw()
    for ax in fig.axes:
        t = ax.title
        text = t.get_text()
        if not text:
            continue
        width_px = ax.get_window_extent().width
        per_char = 0.6 * t.get_fontsize() * fig.dpi / 72
        n = max(12, int(width_px / per_char))
        if len(text) > n:
            t.set_text(textwrap.fill(text.replace("\n", " "), n))


def _png_width(data) -> int:
    """Width [px] of a PNG given as bytes or base64 text (the IHDR chunk)."""
    import base64

    raw = data if isinstance(data, bytes) else base64.b64decode(data[:48])
    return int.from_bytes(raw[16:20], "big")


def _alt_text_in_notebooks() -> None:
    """Wrap IPython's PNG formatter for figures so that it writes :func:`alt_text` into the PNG (Description), and
    never a PNG wider than :data:`COLUMN_PX` (titles are wrapped first; the figure's own box is the last resort)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return
    shell = get_ipython()
    if shell is None or not hasattr(shell, "display_formatter"):
        return
    from matplotlib.figure import Figure

    plt.close(plt.figure())  # load the inline backend now: it registers its PNG formatter when loaded
    png = shell.display_formatter.formatters["image/png"]
    try:
        current = png.lookup_by_type(Figure)
    except KeyError:
        return
    if getattr(current, "_imuvib_alt", False):
        return

    def with_alt(fig):
        meta = {"metadata": {"Description": alt_text(fig)}}   # the PNG's own text chunk: imuvib.book sets it as alt
        data = current(fig, **meta)
        if data and _png_width(data) > COLUMN_PX:
            # a panel title or legend reaches past the figure and the tight box grows with it: wrap the titles,
            # and if that is not enough, render the figure's own box (the column width) rather than a wider one
            _wrap_titles(fig)
            data = current(fig, **meta)
            if _png_width(data) > COLUMN_PX:
                from IPython.core.pylabtools import print_figure

                data = print_figure(fig, fmt="png", base64=True, bbox_inches=None, **meta)
        return data

    with_alt._imuvib_alt = True
    png.for_type(Figure, with_alt)


def subplots(nrows: int = 1, ncols: int = 1, *, title: str | None = None, height: float | None = None,
             width: float | None = None, **kwargs):
    """``plt.subplots`` in the book's style; ``title`` becomes the figure's suptitle (wrapped to the figure's width).

    ``height`` defaults to 2.6 in per row (at least 4 in); ``width`` defaults to, and is capped at,
    :data:`COLUMN_WIDTH_IN` (the book's column), so no figure is drawn wider than the page shows it.
    """
    use_style()
    h = height if height is not None else max(4.0, 2.6 * nrows)
    w = min(width, COLUMN_WIDTH_IN) if width is not None else COLUMN_WIDTH_IN
    fig, axes = plt.subplots(nrows, ncols, figsize=(w, h), **kwargs)
    if title:
        fig.suptitle(title, fontweight="bold", wrap=True)
    return fig, axes


def label(ax, xlabel: str, ylabel: str, title: str | None = None, *, legend: bool = False) -> None:
    """Label an axes; every label should carry its unit, e.g. ``"time [s]"``."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend and ax.get_legend_handles_labels()[0]:  # a panel with nothing labelled draws no empty legend
        ax.legend(loc=_legend_loc(ax))


def _legend_loc(ax) -> str:
    """matplotlib's "best" corner for a few thousand points; a fixed one above that, where "best" is slow and
    prints a warning on the page."""
    n = sum(len(line.get_xdata()) for line in ax.get_lines())
    return "best" if n <= 20000 else "upper right"


def _stride(n: int, max_points: int) -> int:
    return max(1, int(np.ceil(n / max_points)))


def plot_log(log, *, title: str | None = None, max_points: int = 20000, t0: float | None = None,
             t1: float | None = None):
    """Time series of a log, one panel per quantity: gyroscopes [°/s], accelerometers [m/s²], and when present the
    reference attitude [°], the engine/motor speed [rev/min] and the temperature [°C].

    Long logs are thinned to about ``max_points`` samples per line for drawing (every k-th sample; the x label says
    so), which keeps the envelope of noise and vibration visible. ``t0``, ``t1`` [s] select a time window.
    """
    part = log.loc[(t0 if t0 is not None else log.index[0]):(t1 if t1 is not None else log.index[-1])]
    k = _stride(len(part), max_points)
    part = part.iloc[::k]
    panels = [(("gyro_x", "gyro_y", "gyro_z"), DEG, "angular rate [°/s]"),
              (("acc_x", "acc_y", "acc_z"), 1.0, "specific force [m/s²]")]
    if all(c in part.columns for c in ("ref_roll", "ref_pitch", "ref_yaw")):
        panels.append((("ref_roll", "ref_pitch", "ref_yaw"), DEG, "reference attitude [°]"))
    speeds = tuple(c for c in part.columns if c == "rpm" or c.startswith("rpm_"))
    if speeds:
        panels.append((speeds, 1.0, "speed [rev/min]"))
    if "temp" in part.columns:
        panels.append((("temp",), 1.0, "temperature [°C]"))
    fig, axes = subplots(len(panels), 1, sharex=True, squeeze=False,
                         title=title or log.attrs.get("dataset", log.attrs.get("source", "")),
                         height=2.0 * len(panels) + 0.8)
    axes = axes[:, 0]
    gaps = log.attrs.get("gaps") or []
    for ax, (cols, scale, ylabel) in zip(axes, panels):
        colors = AXIS_COLORS if len(cols) == 3 else ("k",) if len(cols) == 1 else (None,) * len(cols)
        for c, color in zip(cols, colors):
            t, y = break_at_gaps(part.index.to_numpy(), part[c].to_numpy() * scale, gaps)  # lines break at gaps
            ax.plot(t, y, color=color, lw=0.5, alpha=0.75 if len(cols) == 3 else 1.0, label=c.split("_")[-1])
        label(ax, "", ylabel)
        if len(cols) == 3:
            ax.legend(ncol=3, loc="upper right", frameon=True, framealpha=0.85)
    axes[-1].set_xlabel("time [s]" + (f"  (every {k}th sample drawn)" if k > 1 else ""))
    return fig, axes


def plot_attitude(axes, out, ref=None, *, angles=("roll", "pitch", "yaw"), acc=True, t_range=None):
    """Gyro (and accelerometer) attitude against a reference on one axes per angle, in degrees."""
    t = np.asarray(out.index, float)
    sel = slice(None) if t_range is None else (t >= t_range[0]) & (t <= t_range[1])
    for ax, a in zip(np.atleast_1d(axes), angles):
        if acc and "acc_" + a in out.columns:
            ax.plot(t[sel], DEG * out["acc_" + a].to_numpy()[sel], color=COLORS["accel"], lw=0.6,
                    alpha=0.7, label="accelerometers")
        ax.plot(t[sel], DEG * out[a].to_numpy()[sel], color=COLORS["gyro"], label="gyroscopes")
        if ref is not None:
            ax.plot(t[sel], DEG * ref[a].to_numpy()[sel], color=COLORS["reference"], lw=0.9, ls="--",
                    label="reference")
        label(ax, "time [s]", f"{a} [°]")
    # a fixed corner: loc="best" searches every point of long runs and warns ("can be slow") on the page
    np.atleast_1d(axes)[0].legend(loc="upper right", framealpha=0.85, frameon=True)


def plot_runs(axes, runs, ref=None, *, angles=("roll", "pitch"), colors=None, max_points=20000):
    """Several attitude estimates (and a reference) on one axes per angle, in degrees.

    ``runs``: label → frame with the ``angles`` columns [rad] on a common time index (e.g. :func:`imuvib.attitude.mechanize`
    or :func:`imuvib.evaluate.standard_filter` results); ``ref``: a frame with the same columns, drawn black dashed; ``colors``:
    label → colour (default the matplotlib cycle). Long runs are thinned for display to at most ``max_points``
    samples per line (every k-th sample; the scores are computed on all of them elsewhere).
    """
    axes = np.atleast_1d(axes)
    frames = list(runs.values()) + ([ref] if ref is not None else [])
    if not frames:
        raise ValueError("nothing to plot: runs is empty and there is no reference")
    n = len(frames[0])
    if any(len(f) != n for f in frames):
        raise ValueError("runs and ref must share one time index (equal lengths)")
    k = max(1, int(np.ceil(n / max_points)))
    t = np.asarray(frames[0].index, float)[::k]
    colors = colors or {}
    for ax, a in zip(axes, angles):
        if ref is not None:
            ax.plot(t, DEG * ref[a].to_numpy(float)[::k], color=COLORS["reference"], lw=0.9, ls="--",
                    label="reference")
        for i, (name, out) in enumerate(runs.items()):
            ax.plot(t, DEG * out[a].to_numpy(float)[::k], color=colors.get(name, f"C{i}"), lw=0.8, label=name)
        label(ax, "time [s]", f"{a} [°]")
    axes[0].legend(loc="upper right", fontsize=8, framealpha=0.85, frameon=True)
