"""The first page of a report: what the user's log is, what each chapter found in it, and the notes on it in plain
words.

* :func:`log_facts` — format, stream, rate, duration, gaps, mounting (the median specific force against body −z),
  frame, and the damage counts of ``attrs["damage"]`` when the reader recorded any.
* :func:`verdicts` — one row per chapter, ``finding`` and ``basis`` (the threshold or reference it was judged by),
  built from the numbers and sentences the chapter glued on its own page (so the first page says nothing its
  chapter does not show).
* :func:`plain` — a warning or a printed line as a reader should see it: no Python warning class, no folder path.
* :func:`install_warning_log` — called by a hidden cell of every report notebook: Python warnings go to a file the
  report collects into the "Notes on this log" box instead of onto the page.
* :func:`intro_page` — the page itself (MyST markdown).
"""

from __future__ import annotations

import ast
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from .advise.lines import MIN_SNR_DB
from .attitude.scoring import MOUNTING_LIMIT_DEG, mounting_angle
from .conventions import ACC
from .formats.sanity import MASK_FILL_RULE, masked_values
from .formats.sanity import summary as damage_summary

__all__ = ["log_facts", "verdicts", "glued_values", "plain", "strip_paths", "install_warning_log", "intro_page"]


# an absolute POSIX or Windows path (not a URL: no scheme before it); its last part is kept
_PATH = re.compile(r"(?<![\w:/.])(?:[A-Za-z]:\\|/)(?:[^\s'\"<>:,;()\[\]]+[/\\])+([^\s'\"<>:,;()\[\]/\\]*)")
_WARNING_CLASS = re.compile(r"\b(?:[A-Za-z_.]*\.)?(?:User|Runtime|Deprecation|Future|Resource|Syntax)?Warning: ")


def plain(text: str) -> str:
    """``text`` as a page shows it: folder paths reduced to the file name, Python warning classes and
    ``file.py:123:`` locations dropped, whitespace collapsed.

    Parameters
    ----------
    text : str

    Returns
    -------
    str
    """
    text = re.sub(r"\S+\.py:\d+: ", "", str(text))
    text = _WARNING_CLASS.sub("", text)
    text = re.sub(r"^\s*warnings\.warn\(.*$", "", strip_paths(text), flags=re.M)
    return " ".join(text.split())


def strip_paths(text: str) -> str:
    """``text`` with every absolute folder path reduced to its last part (the file name), layout kept."""
    return _PATH.sub(lambda m: m.group(1) or "the folder", str(text))


def install_warning_log(path) -> None:
    """Send every Python warning raised from now on to ``path`` (one plain line each) instead of the cell's output.

    Parameters
    ----------
    path : str or Path
        The file to append to (created if needed).
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)

    def showwarning(message, category, filename, lineno, file=None, line=None):
        with open(out, "a", encoding="utf-8") as fh:
            fh.write(plain(str(message)) + "\n")

    warnings.showwarning = showwarning
    warnings.simplefilter("default")


def log_facts(log: pd.DataFrame, name: str) -> dict:
    """What the first page says about one log.

    Parameters
    ----------
    log : pandas.DataFrame
        The log as :func:`imuvib.io.load_log` reads it (values a damaged log's reader masked are NaN: the notes
        count them and say how the chapters fill them).
    name : str
        Its file name.

    Returns
    -------
    dict
        ``file``, ``format``, ``stream``, ``samples``, ``fs`` [Hz], ``duration`` [s], ``gaps`` (count and total
        length), ``mounting`` (a sentence: the angle of the median specific force from body −z), ``frame`` and
        ``damage`` (the sentence of :func:`imuvib.formats.sanity.summary`, as ``scan``'s rows give it; empty when
        nothing was lost), and ``notes`` (sentences for the notes box: a mounting that is not level, a log in its
        sensor's frame, values masked on reading and how the chapters fill them).
    """
    fs = float(log.attrs["fs"])
    t = log.index.to_numpy(float)
    notes: list[str] = []
    gaps = list(log.attrs.get("gaps") or [])
    lost = float(sum(b - a for a, b in gaps))
    f = np.nanmedian(log[list(ACC)].to_numpy(float), axis=0)
    norm = float(np.linalg.norm(f))
    if norm > 0:
        angle = mounting_angle(log)
        where = "level" if angle <= MOUNTING_LIMIT_DEG else "not level: see the notes"
        mounting = f"median specific force {norm:.2f} m/s², {angle:.0f}° from body −z ({where})"
        if angle > MOUNTING_LIMIT_DEG:
            notes.append(f"The median specific force of {name} lies {angle:.0f}° from body −z (more than "
                         f"{MOUNTING_LIMIT_DEG:g}°): the IMU is not mounted level in the body frame, and the attitude "
                         "chapters start that far off. Read it with to_body=\"gravity\" (--to-body gravity) or a "
                         "rotation matrix.")
    else:
        mounting = "no specific force to judge the mounting by"
    frame = log.attrs.get("frame")
    if isinstance(frame, dict):
        frame = frame.get("logged") or frame.get("body") or ""
    if frame and "sensor" in str(frame).lower():
        notes.append(f"{name} is in its sensor's frame ({plain(str(frame).split('(')[0]).strip()}), not a vehicle's "
                     "body frame: roll and pitch in the attitude chapters are the sensor's. Give the rotation with "
                     "--to-body (a 3×3 matrix, or gravity to level it from the first rest).")
    _, damage = damage_summary(log.attrs.get("damage"))  # the sentence scan's rows carry, too
    masked = masked_values(log)
    if masked:
        notes.append(f"{masked} gyro/accelerometer value{'s' if masked != 1 else ''} of {name} lay beyond the "
                     f"sensor's range and {'were' if masked != 1 else 'was'} set to NaN when it was read (load_log "
                     f"keeps {'them' if masked != 1 else 'it'} so); in the chapters {MASK_FILL_RULE}.")
    return {
        "file": name,
        "format": str(log.attrs.get("format", "")) or "–",
        "stream": str(log.attrs.get("stream", "")) or "–",
        "samples": len(log),
        "fs": fs,
        "duration": float(t[-1] - t[0] + 1.0 / fs) if len(t) else 0.0,
        "gaps": f"{len(gaps)} ({lost:.3g} s in all)" if gaps else "none",
        "mounting": mounting,
        "frame": plain(str(frame)) if frame else "body (x forward, y right, z down), as read",
        "damage": "" if damage == damage_summary(None)[1] else _sentence(damage),
        "notes": notes,
    }


def glued_values(nb) -> dict:
    """The values an executed notebook glued (``myst_nb.glue``), read back from its outputs: numbers and strings
    from their ``text/plain`` form, other objects left out."""
    found = {}
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            meta = out.get("metadata", {}).get("scrapbook")
            if not meta:
                continue
            text = out.get("data", {}).get(meta.get("mime_prefix", "") + "text/plain")
            if text is None:
                continue
            try:
                value = ast.literal_eval(text)
            except (ValueError, SyntaxError):
                continue
            if isinstance(value, (str, int, float)):
                found[meta["name"]] = value
    return found


def _f(g: dict, key: str, fmt: str = ".2f") -> str:
    v = g.get(key)
    return format(v, fmt) if isinstance(v, (int, float)) and np.isfinite(v) else "–"


def _unscored(g: dict) -> str:
    """Why a chapter scored nothing (empty when it scored): its reference is "nothing (why)"."""
    kind = str(g.get("one_ref_kind_text", ""))
    if not kind.startswith("nothing"):
        return ""
    if "level" in kind:
        return ("Not scored: the IMU is not mounted level and the log has no reference attitude; --to-body would "
                "allow it")
    return "Not scored: the log never rests and has no reference attitude, so no error can be told from motion"


def _sentence(text) -> str:
    text = str(text or "").strip()
    return text[:1].upper() + text[1:] if text else ""


def _data(g):
    n = g.get("rate_warnings", 0)
    return (f"{n} sampling warning{'s' if n != 1 else ''}: see the notes" if n else
            "No sampling warning: the rate, the jitter and the gaps do not limit the chapters"), \
        "imuvib.io.check_rate: motor lines and the firmware's vibration band against the Nyquist frequency, jitter, gaps"


def _noise(g):
    return _sentence(g.get("ds_datasheet_text")), "Allan deviation; the ADIS16405 datasheet's ARW, VRW and bias stability"


def _spectra(g):
    thr = g.get("one_thr")
    basis = (f"a harmonic is a motor line where its median SNR over the frames reaches {MIN_SNR_DB:g} dB over the "
             "local background (the one line detector, imuvib.advise.lines, as in the flight-controller chapter)"
             + (f"; the spectrogram's tracker marks the frames where a track stands {thr:g} dB over it"
                if isinstance(thr, (int, float)) else ""))
    return _sentence(g.get("one_detect_text") or g.get("one_rule_text")), basis


def _design(g):
    parts = [g.get("one_best_band_text"), g.get("one_quick_text")]
    return _sentence("; ".join(p for p in parts if p)), \
        f"gyro power left in {g.get('one_band', 'the vibration band')} (filtered over raw), delay at 2 Hz"


def _performance(g):
    if _unscored(g):
        return _unscored(g), "roll and pitch at rest against gravity, or the log's reference"
    found = f"best gyro filter {g.get('one_gyro_best', '–')}, best accelerometer filter {g.get('one_acc_best', '–')}"
    return _sentence(found + f"; unfiltered gyro roll/pitch error {_f(g, 'one_gyro_roll')}°/{_f(g, 'one_gyro_pitch')}°"), \
        f"RMS error against {g.get('one_ref_kind_text', 'the reference')}"


def _feedback(g):
    if _unscored(g):
        return _unscored(g), "roll and pitch at rest against gravity, or the log's reference"
    return (f"Roll/pitch RMS error: no feedback {_f(g, 'one_rms_nofb')}°, thesis loop {_f(g, 'one_rms_th')}°, "
            f"recommended preset {_f(g, 'one_rms_rec')}°, VQF {_f(g, 'one_rms_vqf')}°"), \
        "RMS of roll and pitch against " + (g.get("one_ref_kind_text") or "the chapter's reference")


def _fc(g):
    return _sentence(g.get("one_sentence")), f"the {g.get('one_firmware', 'firmware')} chain replayed on the log"


_VERDICTS = {"00_data": _data, "01_noise_analysis": _noise, "02_vibration_spectra": _spectra, "03_filter_design": _design,
             "04_filter_performance": _performance, "05_feedback_tuning": _feedback,
             "07_flight_controller_filters": _fc}

#: The chapters' titles, as the first page names them.
TITLES = {"00_data": "The data", "01_noise_analysis": "Noise", "02_vibration_spectra": "Vibration spectra",
          "03_filter_design": "Filter design", "04_filter_performance": "Filter performance",
          "05_feedback_tuning": "Drift-correction feedback", "07_flight_controller_filters": "Flight-controller filters"}


def verdicts(glued: dict[str, dict], skipped: dict[str, str] | None = None) -> pd.DataFrame:
    """The table of what each chapter found.

    Parameters
    ----------
    glued : dict
        Notebook stem → the values its page glued (:func:`glued_values`, or :class:`imuvib.inprocess.PageRun`'s).
    skipped : dict, optional
        Notebook stem → why the chapter was left out.

    Returns
    -------
    pandas.DataFrame
        Indexed by chapter title, columns ``finding`` and ``judged by``.
    """
    rows = {}
    for stem, g in glued.items():
        rule = _VERDICTS.get(stem)
        if rule is None:
            continue
        finding, basis = rule(g)
        rows[TITLES.get(stem, stem)] = {"finding": plain(finding) or "see the chapter", "judged by": plain(basis)}
    for stem, why in (skipped or {}).items():
        rows[TITLES.get(stem, stem)] = {"finding": "left out: " + plain(why), "judged by": "–"}
    order = list(TITLES.values())
    return pd.DataFrame.from_dict(rows, orient="index", columns=["finding", "judged by"]).reindex(
        [t for t in order if t in rows] + [t for t in rows if t not in order])


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def intro_page(facts: dict[str, dict], table: pd.DataFrame, notes: list[str], chapters: list[str]) -> str:
    """The report's first page (MyST markdown).

    Parameters
    ----------
    facts : dict
        Role (``motion``, ``static``) → :func:`log_facts`.
    table : pandas.DataFrame
        :func:`verdicts`.
    notes : list of str
        The notes on the logs, in plain words (duplicates are dropped).
    chapters : list of str
        The notebook stems of the chapters that ran, in order.
    """
    lines = ["# imuvib report", "", "What this report is about: the log" + ("s" if len(facts) > 1 else "") +
             " below, and what each chapter found in " + ("them" if len(facts) > 1 else "it") +
             ". Every number is computed from the log; the chapters that follow show how.", ""]
    keys = [("format", "format"), ("stream", "stream"), ("samples", "samples"), ("fs", "rate [Hz]"),
            ("duration", "duration [s]"), ("gaps", "gaps"), ("mounting", "mounting"), ("frame", "frame")]
    if any(f["damage"] for f in facts.values()):
        keys.append(("damage", "damage repaired on reading"))
    roles = list(facts)
    lines += ["| | " + " | ".join(f"{r} log: `{facts[r]['file']}`" for r in roles) + " |",
              "| --- |" + " --- |" * len(roles)]
    for key, label in keys:
        cells = []
        for r in roles:
            v = facts[r][key]
            cells.append(f"{v:.6g}" if isinstance(v, float) else _cell(v or "–"))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "## What each chapter found", "", "| chapter | finding | judged by |", "| --- | --- | --- |"]
    for title, row in table.iterrows():
        lines.append(f"| {title} | {_cell(row['finding'])} | {_cell(row['judged by'])} |")
    unique = list(dict.fromkeys(n for n in (plain(x) for x in notes) if n))
    lines += ["", "```{admonition} Notes on this log", ":class: note", ""]
    lines += [f"- {n}" for n in unique] if unique else ["Nothing to note: the log read without a warning."]
    lines += ["```", "", "Chapters: " + ", ".join(f"{{doc}}`notebooks/{c}`" for c in chapters) + "."]
    return "\n".join(lines) + "\n"
