"""Helpers for the notebooks as book pages (myst-nb glue)."""

from __future__ import annotations

import re

import numpy as np

__all__ = ["glue", "glue_figure", "glue_all", "MISSING", "number", "display_table", "setup"]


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


#: What a rendered table shows for a missing value (with a footnote in the prose where it matters).
MISSING = "–"


def number(x: float, decimals: int = 2) -> str:
    """``x`` with ``decimals`` decimals, never ``-0.00``: a value that rounds to zero prints unsigned.

    Parameters
    ----------
    x : float
        The value.
    decimals : int
        Digits after the decimal point.

    Returns
    -------
    str
        The formatted number, or :data:`MISSING` for NaN or None.
    """
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return MISSING
    v = round(float(x), decimals)
    return f"{(0.0 if v == 0 else v):.{decimals}f}"


def display_table(table, decimals: int | dict = 2):
    """A table ready to render: numbers rounded (``decimals``: one for all, or column → digits), missing values
    (NaN, None) as :data:`MISSING`, booleans as "yes"/"no", no ``-0.00``.

    Parameters
    ----------
    table : pandas.DataFrame
        The table of numbers.
    decimals : int or dict of str to int
        Digits after the decimal point, for all float columns or per column (others: 2).

    Returns
    -------
    pandas.DataFrame
        A table of strings with the same index and columns.

    Raises
    ------
    TypeError
        If ``table`` is not a DataFrame.
    """
    import pandas as pd

    if not isinstance(table, pd.DataFrame):
        raise TypeError(f"table must be a pandas DataFrame, got {type(table).__name__}")

    def cell(v, d):
        if v is None or (isinstance(v, (float, np.floating)) and not np.isfinite(v)):
            return MISSING
        if isinstance(v, (bool, np.bool_)):
            return "yes" if v else "no"
        if isinstance(v, (int, np.integer)):
            return str(int(v))
        if isinstance(v, (float, np.floating)):
            return number(float(v), d)
        return str(v)

    out = table.copy().astype(object)
    for col in table.columns:
        d = decimals.get(col, 2) if isinstance(decimals, dict) else decimals
        out[col] = [cell(v, d) for v in table[col].tolist()]
    return out


def glue_all(facts: dict, *, prefix: str = "", skip=()) -> None:
    """Glue every number and string of ``facts`` under ``prefix + key`` (other values, and keys in ``skip``, are
    left out: tables and figures are shown, not glued).

    Parameters
    ----------
    facts : dict
        Name → value, as the chapter modules' ``*_facts`` functions return them.
    prefix : str
        Prepended to every name.
    skip : iterable of str
        Keys not to glue.
    """
    for key, value in facts.items():
        if key in skip:
            continue
        if isinstance(value, (str, int, float, np.integer, np.floating)) and not isinstance(value, bool):
            glue(prefix + key, value)


def setup(app):
    """Sphinx extension of the book (listed in ``_config.yml``): a figure without an alt text gets the one stored in
    its PNG (the Description that :func:`imuvib.plots.use_style` writes for every figure a notebook draws), so the
    page says what the figure shows instead of repeating its file name."""
    app.connect("doctree-read", _alt_from_png)
    app.connect("build-finished", _alt_in_html)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


def _alt_from_png(app, doctree) -> None:
    from docutils import nodes

    for node in doctree.findall(nodes.image):
        uri = node.get("uri", "")
        if node.get("alt") or not uri.endswith(".png"):
            continue
        try:
            from PIL import Image

            with Image.open(app.env.relfn2path(uri, app.env.docname)[1]) as im:
                alt = im.text.get("Description", "")
        except (OSError, ValueError, ImportError, AttributeError):
            continue  # no file yet, or no text chunk: Sphinx's default alt stays
        if alt:
            node["alt"] = alt


def _alt_in_html(app, exc) -> None:
    """After an HTML build: an ``<img>`` whose alt is still its own file name (a notebook output whose file did not
    exist when its page was read) gets the Description stored in the PNG it shows."""
    import html
    from pathlib import Path

    if exc is not None or getattr(app.builder, "format", "") != "html":
        return
    try:
        from PIL import Image
    except ImportError:
        return
    pattern = re.compile(r'<img alt="([^"]*)" src="([^"]*\.png)"')

    def described(page: Path, m) -> str:
        alt, src = m.group(1), m.group(2)
        if alt != src:
            return m.group(0)
        try:
            with Image.open((page.parent / src).resolve()) as im:
                text = im.text.get("Description", "")
        except (OSError, ValueError, AttributeError):
            return m.group(0)
        return f'<img alt="{html.escape(text, quote=True)}" src="{src}"' if text else m.group(0)

    for page in Path(app.outdir).rglob("*.html"):
        page_text = page.read_text(encoding="utf-8")
        new_text = pattern.sub(lambda m: described(page, m), page_text)
        if new_text != page_text:
            page.write_text(new_text, encoding="utf-8")
