"""Helpers for the notebooks as book pages (myst-nb glue)."""

from __future__ import annotations

import numpy as np

__all__ = ["glue", "glue_figure"]


def glue(name: str, value, *, display: bool = False):
    """``myst_nb.glue`` for numbers and objects, with numpy scalars turned into Python ones.

    myst-nb formats a glued number from its ``repr``; a numpy scalar's repr (``np.float64(1.3)``) would not format,
    so it is converted first. In prose, cite it with the ``glue:text`` role of MyST, e.g. with the format ``.3g``.
    """
    from myst_nb import glue as _glue

    if isinstance(value, np.generic):
        value = value.item()
    return _glue(name, value, display=display)


def glue_figure(name: str, fig):
    """Glue a matplotlib figure for ``{glue:figure}`` and close it, so it is not shown twice."""
    import matplotlib.pyplot as plt

    glue(name, fig)
    plt.close(fig)
