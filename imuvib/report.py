"""Re-run the book's chapters on a new log and render them as a static HTML report.

``python -m imuvib report --log FILE [--static FILE] [--out DIR] [--timeout S]``

* ``--log`` — a motion log (a flight, a vibration test): runs the data chapter (the log's time series and
  metadata), the spectra chapter (spectra, tracked engine harmonics and their aliases), the filter-design chapter
  (the filters designed at the log's rate, its residual vibration in ``filters.vibration_band`` of that rate, and
  the tuning panel's default view on it) and the filter-performance and
  feedback chapters (error tables against the log's ``ref_*`` attitude, or
  against the initial accelerometer alignment held constant when it has none), and the flight-controller chapter
  (the PX4, ArduPilot and Betaflight gyro chains replayed on the log, and the parameters recommended for it; it
  needs 2 s or 1024 samples of log, :func:`imuvib.advise.too_short`). A chapter a log cannot feed is left out, and
  the command says why.
* ``--static`` — a static log: runs the noise-analysis chapter on it. At least one of the two is needed.
* ``--out`` — output folder (default ``report/``): the executed notebooks in ``DIR/notebooks/`` and the book in
  ``DIR/_build/html/``.
* ``--timeout`` — the per-cell execution limit [s] (default 600).
* ``--jobs`` — chapters executed at a time, each in its own kernel (default one more than the CPU count).
* ``--full`` — also re-run each chapter's sections on the bundled data (the thesis reproduction). By default a
  report leaves out the cells tagged ``bundled``, which do not depend on the given log, so it shows the chapter's
  introduction and its analysis of the given log only (the thesis comparison is the same in every report and is in
  the book).

Any file :func:`imuvib.io.load_log` reads works, including the acquisition script's output. Each log is read
and checked before anything runs: a broken log ends the command at once with the loader's message (exit 2) and
writes nothing. A failing cell ends it with exit 1, naming the notebook and the cell; the partial notebook stays
in ``DIR/notebooks/`` for inspection, and no HTML is rendered (an older ``DIR/_build`` is removed) so that nothing
half-done is presented as a result.

The notebooks run through papermill with their ``parameters`` cell overridden; the book is then built from the
executed notebooks with Jupyter Book (execution off), offline, with the same configuration as the main book.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pandas as pd
import yaml

from .advise import too_short
from .filters import THESIS_EDGES
from .io import check_rate, load_log
from .progress import NullBar, progress
from .resources import book_root

__all__ = ["Chapter", "CHAPTERS", "BUNDLED_TAG", "report_notebook", "ReportError", "applicable", "run", "main"]



@dataclass(frozen=True)
class Chapter:
    """A notebook, the kind of log it applies to (``"motion"`` or ``"static"``) and its log parameter's name."""

    notebook: str
    kind: str
    param: str = "log"
    #: The chapter needs a sample rate [Hz] above this (0: any): the filters it designs need their stop edges below
    #: the Nyquist frequency.
    min_fs: float = 0.0
    #: Why the chapter cannot run on a log (``check(log) -> reason or None``), for conditions other than the rate.
    check: Callable[[pd.DataFrame], str | None] | None = None


#: The chapters a report can run, in book order. Each has a ``log`` parameter: the noise chapter analyses it
#: throughout; the others reproduce the thesis on the bundled data (cells tagged ``bundled``) and apply their
#: analysis to ``log`` in a section of their own ("The analysis on one log"; in the data chapter "The selected log
#: in detail"; the filter-design chapter also in its panel).
CHAPTERS = (
    Chapter("00_data", "motion"),
    Chapter("01_noise_analysis", "static"),
    Chapter("02_vibration_spectra", "motion"),
    # all 16 filters of Table 4.3 (FIR/IIR#5 stop at 44 Hz)
    Chapter("03_filter_design", "motion", min_fs=2 * max(f for _, f in THESIS_EDGES)),
    Chapter("04_filter_performance", "motion", min_fs=2 * max(f for _, f in THESIS_EDGES)),
    # the thesis's filter pair (IIR#3 stops at 24 Hz)
    Chapter("05_feedback_tuning", "motion", min_fs=2 * THESIS_EDGES[2][1]),
    # the firmware chains and the recommendation for the log (imuvib.advise)
    Chapter("07_flight_controller_filters", "motion", check=too_short),
)


#: Cell tag of the cells that work on the bundled data sets only (the thesis reproduction): a report leaves them out.
BUNDLED_TAG = "bundled"


#: A MyST link to a chapter notebook: ``{doc}`04_filter_performance``` (optionally ``../notebooks/``).
_DOC_LINK = re.compile(r"\{doc\}`(?:\.\./notebooks/)?(\d\d[a-z]?_[a-z_]+)`")


def _unlink_absent(nb, present, titles) -> None:
    """Turn links to chapters the report leaves out into their titles (a link to a page that is not built fails the
    build: "unknown document")."""
    for c in nb.cells:
        if c.cell_type == "markdown" and "{doc}" in c.source:
            c.source = _DOC_LINK.sub(lambda m: m.group(0) if m.group(1) in present
                                     else f"“{titles(m.group(1))}” (a chapter of the imuvib book)", c.source)


def _title(root: Path, notebook: str) -> str:
    """The first heading of a chapter notebook of the book, or its file name."""
    import nbformat

    try:
        nb = nbformat.read(root / "notebooks" / f"{notebook}.ipynb", as_version=4)
    except OSError:
        return notebook
    for c in nb.cells:
        m = re.search(r"^# (.+)$", c.source, re.M) if c.cell_type == "markdown" else None
        if m:
            return m.group(1).strip()
    return notebook


def report_notebook(nb, *, full: bool = False, present=None, root: Path | None = None):
    """The notebook a report executes: ``nb`` (an ``nbformat`` notebook, modified in place and returned) without the
    cells tagged :data:`BUNDLED_TAG`, and with a note after the title saying so. With ``full`` it is left whole.
    Given ``present`` (the notebook names the report holds), links to other chapters become their titles."""
    import nbformat

    if present is not None:
        _unlink_absent(nb, set(present), lambda name: _title(book_root() if root is None else root, name))
    if full:
        return nb
    kept = [c for c in nb.cells if BUNDLED_TAG not in c.metadata.get("tags", [])]
    dropped = len(nb.cells) - len(kept)
    if dropped:
        note = nbformat.v4.new_markdown_cell(
            f"*In this report {dropped} of the chapter's cells, those on the bundled data sets (the thesis "
            "reproduction), are left out: what follows is computed from the given log. Run `python -m imuvib report` "
            "with `--full` to include them.*")
        first_md = next((i for i, c in enumerate(kept) if c.cell_type == "markdown"), -1)
        kept.insert(first_md + 1, note)  # after the title cell (at the top when there is no markdown)
    nb.cells = kept
    return nb


class ReportError(RuntimeError):
    """A chapter failed; the message names the notebook and the cell."""


def applicable(logs: dict[str, Path], root: Path | None = None, skipped: list | None = None,
               frames: dict | None = None) -> list[tuple[Chapter, Path]]:
    """Chapters that exist in the book and apply to the given logs: ``[(chapter, log_path)]``.

    A chapter whose ``min_fs`` the log's rate does not exceed is left out; with ``skipped`` (a list) a line saying
    so is appended for each. ``root`` is the book's folder (default :func:`imuvib.resources.book_root`); ``frames``
    holds logs already read, by path (the others are read here)."""
    root = book_root() if root is None else Path(root)
    out = []
    loaded = {} if frames is None else frames
    for ch in CHAPTERS:
        log = logs.get(ch.kind)
        if log is None or not (root / "notebooks" / f"{ch.notebook}.ipynb").exists():
            continue
        if ch.min_fs or ch.check:
            if log not in loaded:
                loaded[log] = load_log(log)
            frame = loaded[log]
            fs = frame.attrs["fs"]
            reason = (f"it needs a sample rate above {ch.min_fs:g} Hz ({log.name}: {fs:.6g} Hz)"
                      if ch.min_fs and fs <= ch.min_fs else ch.check(frame) if ch.check else None)
            if reason:
                if skipped is not None:
                    skipped.append(f"{ch.notebook} left out: {reason}")
                continue
        out.append((ch, log))
    return out


def _write_book_files(out: Path, chapters: list[tuple[Chapter, Path]], logs: dict[str, Path], frames: dict) -> None:
    root = book_root()
    config = yaml.safe_load((root / "_config.yml").read_text())
    config["title"] = "imuvib report: " + ", ".join(p.name for p in logs.values())
    config["execute"]["execute_notebooks"] = "off"
    config["bibtex_bibfiles"] = ["references.bib"]
    (out / "_config.yml").write_text(yaml.safe_dump(config, sort_keys=False, allow_unicode=True))
    toc = {"format": "jb-book", "root": "intro",
           "chapters": [{"file": f"notebooks/{ch.notebook}"} for ch, _ in chapters] + [{"file": "references"}]}
    (out / "_toc.yml").write_text(yaml.safe_dump(toc, sort_keys=False))
    shutil.copy(root / "book" / "references.bib", out / "references.bib")
    shutil.copy(root / "book" / "references.md", out / "references.md")
    lines = ["# imuvib report", "",
             "The chapters of the imuvib book, re-executed on the logs below. Each chapter's first cell shows the "
             "parameters it ran with (the cell papermill injected).", "",
             "| role | file | format | stream | samples | fs [Hz] | duration [s] | sensor |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    advice = []
    for kind, path in logs.items():
        log = frames[path]
        lines.append(f"| {kind} | `{path}` | {log.attrs.get('format', '')} | {log.attrs.get('stream', '')} | "
                     f"{len(log)} | {log.attrs['fs']:.6g} | {log.index[-1] - log.index[0]:.2f} | "
                     f"{log.attrs.get('sensor', '')} |")
        advice += [f"- {kind}: {w}" for w in check_rate(log)]
    if advice:
        lines += ["", "Rate check (`imuvib.io.check_rate`):", "", *advice]
    lines += ["", "Chapters: " + ", ".join(f"{{doc}}`notebooks/{ch.notebook}`" for ch, _ in chapters) + "."]
    (out / "intro.md").write_text("\n".join(lines) + "\n")
    shutil.copytree(root / "_assets", out / "_assets", dirs_exist_ok=True)
    shutil.copytree(root / "book" / "_static", out / "book" / "_static", dirs_exist_ok=True)  # the book's CSS


def run(logs: dict[str, Path], out: Path, *, timeout: float = 600.0, build: bool = True, full: bool = False,
        echo=print, jobs: int | None = None) -> Path:
    """Execute the applicable chapters on ``logs`` (``{"motion": path, "static": path}``) into ``out``.

    Without ``full`` the cells tagged ``bundled`` are left out (:func:`report_notebook`). ``jobs`` chapters run at
    a time, each in its own kernel (default: one more than the CPU count: a kernel waits while it starts).

    Returns the path of the rendered ``index.html`` (or of the notebooks folder when ``build`` is false).
    Raises :class:`imuvib.io.LogFormatError` for an unreadable log, :class:`ReportError` for a failing cell.
    """
    import nbformat
    import papermill as pm

    logs = {k: Path(v).resolve() for k, v in logs.items() if v is not None}
    if not logs:
        raise ValueError("give a motion log (--log) and/or a static log (--static)")
    frames = {path: load_log(path) for path in logs.values()}  # a broken log fails here, before anything is written
    root = book_root()
    if build and not (root / "_assets" / "vendor" / ".installed").exists():
        raise ReportError("the offline MathJax and widget scripts are missing: run `make assets` (or `make book`) first")
    skipped: list[str] = []
    chapters = applicable(logs, skipped=skipped, frames=frames)
    for line in skipped:
        echo(line)
    if not chapters:
        raise ValueError("no chapter of the book applies to these logs")
    out = Path(out).resolve()
    nb_dir = out / "notebooks"
    nb_dir.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out / "_build", ignore_errors=True)
    jobs = max(1, min(len(chapters), jobs or (os.cpu_count() or 1) + 1))
    bar = progress(total=len(chapters), desc="report", unit="chapter")  # on a terminal only
    if not isinstance(bar, NullBar) and echo is print:
        def echo(*args, end="\n", flush=False, **kw):  # noqa: F811 - whole lines printed above the bar
            bar.write(" ".join(map(str, args)))
    echo(f"running {len(chapters)} chapter(s), {jobs} at a time ...", flush=True)

    def execute(k, ch, log):
        src = root / "notebooks" / f"{ch.notebook}.ipynb"
        dst = nb_dir / src.name
        t0 = time.perf_counter()
        nbformat.write(report_notebook(nbformat.read(src, as_version=4), full=full,
                                       present={c.notebook for c, _ in chapters}, root=root), dst)
        try:
            pm.execute_notebook(str(dst), str(dst), parameters={ch.param: str(log)}, cwd=str(root / "notebooks"),
                                kernel_name="python3", execution_timeout=timeout, progress_bar=False,
                                report_mode=False, log_output=False)
        except pm.PapermillExecutionError as e:
            echo(f"[{k}/{len(chapters)}] {ch.notebook} on {log.name}: failed")
            raise ReportError(f"{dst.relative_to(out)}: cell {e.cell_index} (execution count {e.exec_count}) raised "
                              f"{e.ename}: {e.evalue} — the partial notebook is at {dst}") from None
        dt = time.perf_counter() - t0
        echo(f"[{k}/{len(chapters)}] {ch.notebook} on {log.name}: {dt:.1f} s", flush=True)
        bar.update()
        return ch.notebook, dt

    # chapters run in parallel kernels (each is a separate process); the first failure, in book order, is reported
    with ThreadPoolExecutor(jobs) as pool:
        futures = [pool.submit(execute, k, ch, log) for k, (ch, log) in enumerate(chapters, start=1)]
        try:
            times = [f.result() for f in futures]
        except ReportError:
            for f in futures:
                f.cancel()
            raise
    bar.close()
    _write_book_files(out, chapters, logs, frames)
    if not build:
        return nb_dir
    echo("rendering the book ...", flush=True)
    t0 = time.perf_counter()
    # Jupyter Book's command line, run by this interpreter (an installed package has no jupyter-book script beside
    # it when its dependencies come from elsewhere)
    jb = [sys.executable, "-c", "import sys; from jupyter_book.cli.main import main; sys.argv[0] = 'jupyter-book'; main()"]
    proc = subprocess.run([*jb, "build", str(out), "-W", "-n", "--keep-going"], capture_output=True, text=True)
    if proc.returncode != 0:
        shutil.rmtree(out / "_build" / "html", ignore_errors=True)
        raise ReportError("the book build failed:\n" + (proc.stdout + proc.stderr)[-4000:])
    echo(f"rendered in {time.perf_counter() - t0:.1f} s")
    for name, dt in times:
        echo(f"  {name:28s} {dt:6.1f} s")
    return out / "_build" / "html" / "index.html"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m imuvib report", description=__doc__.split("\n\n")[0])
    p.add_argument("--log", help="a motion log: data, spectra, filter design, filter performance and feedback chapters")
    p.add_argument("--static", help="a static log: the noise-analysis chapter")
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.add_argument("--timeout", type=float, default=600.0, help="per-cell execution limit in seconds (default 600)")
    p.add_argument("--jobs", type=int, default=None,
                   help="chapters executed at a time, each in its own kernel (default: the CPU count + 1)")
    p.add_argument("--full", action="store_true",
                   help="also re-run the chapters' sections on the bundled data (the thesis reproduction)")
    args = p.parse_args(argv)
    if not (args.log or args.static):
        p.error("give --log FILE and/or --static FILE")
    from .io import LogFormatError

    try:
        index = run({"motion": args.log, "static": args.static}, Path(args.out), timeout=args.timeout,
                    full=args.full, jobs=args.jobs)
    except (LogFormatError, FileNotFoundError) as e:
        print(f"report: cannot read the log: {e}", file=sys.stderr)
        return 2
    except ReportError as e:
        print(f"report: {e}", file=sys.stderr)
        return 1
    except ValueError as e:
        print(f"report: {e}", file=sys.stderr)
        return 2
    print(f"report: {index}")
    return 0
