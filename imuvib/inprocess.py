"""Execute a chapter notebook's report cells in the calling process, without a kernel: the fast path the tests take to
run every chapter on many logs (a kernel per notebook costs seconds; the chapters' logic lives in
:mod:`imuvib.chapters` and is the same either way).

:func:`execute` runs the code cells a report keeps (:func:`imuvib.report.report_notebook`: the cells tagged
``bundled`` left out) in one namespace, with the ``parameters`` cell's names overridden, and returns what the page
would show: the text each cell prints or displays, the names it glues, and every Python warning raised — a page
must show none. The markdown cells' ``{glue:text}`` references are checked against the glued names (a missing one
would break the book build).
"""

from __future__ import annotations

import ast
import contextlib
import gc
import io
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["PageRun", "execute", "glue_references"]

_GLUE_REF = re.compile(r"\{glue(?::text|:md|:figure|)?\}`([A-Za-z0-9_]+)")


@dataclass
class PageRun:
    """What one notebook's executed report cells produced.

    Attributes
    ----------
    notebook : str
        The notebook's stem.
    text : list of str
        Per code cell: its printed output and the text (``repr``, or the HTML of a table) of its last expression.
    glued : dict
        Every name glued with :func:`imuvib.book.glue`, and its value.
    warnings : list of str
        Every Python warning raised while the cells ran (``category: message``).
    missing : list of str
        Names a markdown cell cites with ``{glue:text}`` that no cell glued.
    namespace : dict
        The notebook's variables after the last cell.
    """

    notebook: str
    text: list = field(default_factory=list)
    glued: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    missing: list = field(default_factory=list)
    namespace: dict = field(default_factory=dict)


def glue_references(markdown: str) -> list[str]:
    """The names a markdown cell cites with the ``{glue:text}`` (``{glue}``, ``{glue:md}``, ``{glue:figure}``) roles."""
    return _GLUE_REF.findall(markdown)


def _shown(value) -> str:
    """The text a notebook would show for a cell's last value."""
    if value is None:
        return ""
    html = getattr(value, "_repr_html_", None)
    if callable(html):
        with contextlib.suppress(Exception):
            return str(html() or "")
    data = getattr(value, "data", None)  # IPython.display.HTML and friends
    if isinstance(data, str):
        return data
    return repr(value)


def execute(notebook: str | Path, parameters: dict, *, full: bool = False, root: Path | None = None) -> PageRun:
    """Run the report cells of ``notebook`` (a stem of ``notebooks/`` or a path) in this process.

    Parameters
    ----------
    notebook : str or Path
        ``"02_vibration_spectra"`` or the notebook's path.
    parameters : dict
        Names set after the ``parameters`` cell (as papermill's injected cell does), e.g. ``{"log": "/x.ulg"}``.
    full : bool
        Also run the cells tagged ``bundled``.
    root : Path, optional
        The book's folder (default :func:`imuvib.resources.book_root`).

    Returns
    -------
    PageRun
        The cells' output text, glued names, warnings and unresolved glue references.

    Raises
    ------
    Exception
        Whatever a cell raises, with a note naming the notebook and the cell index.
    """
    import matplotlib
    import matplotlib.pyplot as plt
    import myst_nb.ext.glue as mnb_glue
    import nbformat

    from .report import report_notebook
    from .resources import book_root

    path = Path(notebook)
    if path.suffix != ".ipynb":
        path = (book_root() if root is None else Path(root)) / "notebooks" / f"{notebook}.ipynb"
    nb = report_notebook(nbformat.read(path, as_version=4), full=full)
    run = PageRun(path.stem)
    ns: dict = {"__name__": "__main__", "display": lambda *a, **k: run.text.append(" ".join(map(_shown, a)))}
    real_glue = mnb_glue.glue

    def glue(name, variable, display=True):
        run.glued[name] = variable

    backend = matplotlib.get_backend()
    matplotlib.use("Agg")
    cited: list[str] = []
    mnb_glue.glue = glue
    try:
        gc.collect()  # what earlier code left for the collector is not this page's (an unclosed event loop, ...)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            warnings.simplefilter("ignore", ResourceWarning)  # the collector's, raised wherever it happens to run
            for index, cell in enumerate(nb.cells):
                if cell.cell_type == "markdown":
                    cited += glue_references(cell.source)
                    continue
                if cell.cell_type != "code":
                    continue
                tree = ast.parse(cell.source)
                last = tree.body.pop() if tree.body and isinstance(tree.body[-1], ast.Expr) else None
                out = io.StringIO()
                try:
                    with contextlib.redirect_stdout(out):
                        exec(compile(tree, f"<{path.stem} cell {index}>", "exec"), ns)
                        value = (eval(compile(ast.Expression(last.value), f"<{path.stem} cell {index}>", "eval"), ns)
                                 if last is not None else None)
                        if "parameters" in cell.metadata.get("tags", []):
                            ns.update(parameters)
                except Exception as e:
                    e.add_note(f"in {path.stem}, cell {index}")
                    raise
                run.text.append(out.getvalue() + _shown(value))
                plt.close("all")
        run.warnings = [f"{w.category.__name__}: {w.message}" for w in caught]
    finally:
        mnb_glue.glue = real_glue
        plt.close("all")
        matplotlib.use(backend)
    run.missing = sorted(set(cited) - set(run.glued))
    run.namespace = ns
    return run
