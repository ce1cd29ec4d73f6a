"""Chapter "Recording a session" (notebooks/06_acquisition.ipynb): a real acquisition run against the device
emulator on a pseudo-terminal, and the comparison of what the host counted with what the emulator injected."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import adis16405 as adis
from .. import emulator
from .. import plots as ip
from ..io import load_log

__all__ = ["Session", "record_emulated", "loss_table", "session_facts", "loss_sentence", "plot_intervals",
           "factory_filter_cutoff"]


@dataclass(frozen=True)
class Session:
    """One recording through the emulator.

    Attributes
    ----------
    log : pandas.DataFrame
        The recorded log as :func:`imuvib.io.load_log` reads it.
    summary : dict
        The acquisition's JSON summary.
    injected : dict
        The faults the emulator injected (its ``--fault-log``).
    command : str
        The acquisition command line, as a user would type it.
    last_line : str
        The acquisition's closing status line.
    returncode : int
        Its exit code.
    """

    log: pd.DataFrame
    summary: dict
    injected: dict
    command: str
    last_line: str
    returncode: int


def record_emulated(duration: float, rate: float, faults: str, seed: int, *, timeout: float = 30.0) -> Session:
    """Run ``python -m imuvib.emulator`` on a pseudo-terminal and ``python -m imuvib.acquire`` on it.

    Parameters
    ----------
    duration : float
        Seconds to record.
    rate : float
        Requested sample rate [Hz].
    faults : str
        The emulator's ``--faults`` (probability per frame of each fault).
    seed : int
        Seed of the emulator's noise and faults.
    timeout : float
        Seconds allowed beyond ``duration`` for each step, so the page cannot hang.

    Returns
    -------
    Session
        Everything the chapter reports; the temporary files are removed.
    """
    workdir = Path(tempfile.mkdtemp(prefix="imuvib-acq-"))
    link, out, fault_log = workdir / "ttyADIS", workdir / "session.csv", workdir / "injected.json"
    args = ["--port", str(link), "--rate", str(rate), "--duration", str(duration), "--out", str(out)]
    try:
        emu = emulator.spawn(link, "--faults", faults, "--seed", seed, "--fault-log", fault_log, timeout=20)
        try:
            run = subprocess.run([sys.executable, "-m", "imuvib.acquire", *args], capture_output=True, text=True,
                                 timeout=duration + timeout)
        finally:
            emu.terminate()
            try:
                emu.wait(timeout=10)
            except subprocess.TimeoutExpired:
                emu.kill()
                emu.wait()
        with warnings.catch_warnings():  # lost samples are reported as gaps in time: the chapter shows them
            warnings.simplefilter("ignore")
            log = load_log(out)
        summary = json.loads(out.with_suffix(".json").read_text())
        injected = json.loads(fault_log.read_text())
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    command = "python -m imuvib.acquire " + " ".join(a.replace(str(workdir) + "/", "") for a in args)
    last = run.stderr.strip().splitlines()[-1].replace(str(workdir) + "/", "") if run.stderr.strip() else ""
    return Session(log, summary, injected, command, last, run.returncode)


def loss_table(session: Session) -> pd.DataFrame:
    """What the host counted beside what the emulator injected, one row per kind of loss."""
    s, inj = session.summary, session.injected
    gone = set(inj["dropped"]) | {c[0] for c in inj["corrupted"]} | set(inj["tx_overflow"])
    return pd.DataFrame({
        "host counted": [s["lost_frames"], s["skipped_bytes"], s["stale"], s["missed_drdy"]],
        "emulator injected": [sum(q < s["last_seq"] for q in gone),
                              sum(g[1] for g in inj["garbage"]) + 45 * len(inj["corrupted"]),
                              len(set(inj["stale"]) - gone),
                              sum(d < s["last_drdy"] for d in inj["missed_drdy"])],
    }, index=["lost frames (sequence gaps)", "skipped bytes (garbage + corrupted frames)", "stale samples (ND = 0)",
              "missed data-ready edges"])


def loss_sentence(table: pd.DataFrame) -> str:
    """Whether the host's counts are exactly the injected faults, as a sentence for the prose."""
    differ = table.index[table["host counted"] != table["emulator injected"]].tolist()
    if not differ:
        return ("exactly the ones the emulator dropped or corrupted, as the table shows, and every byte it skipped is "
                "a byte of garbage or of a corrupted frame")
    return "but the counts differ from what the emulator injected for: " + "; ".join(differ)


def session_facts(session: Session) -> dict:
    """The numbers the chapter's prose cites (counts, rates [Hz], the clock error of the fit [ppm])."""
    log, s, inj = session.log, session.summary, session.injected
    return {"n_crc": s["crc_errors"], "n_corrupted": len(inj["corrupted"]), "n_samples": len(log),
            "fs_measured": log.attrs["fs"], "fs_nominal": log.attrs["fs_nominal"], "n_lost": s["lost_frames"],
            "n_gaps": len(log.attrs["gaps"]), "clock_ppm": (log.attrs["fs"] / inj["fs"] - 1) * 1e6,
            "losses": loss_sentence(loss_table(session))}


def factory_filter_cutoff() -> float:
    """−3 dB frequency [Hz] of the factory-default on-chip filter (4 taps per stage) at 819.2 Hz."""
    return adis.filter_cutoff(4, adis.FS_MAX)


def plot_intervals(log: pd.DataFrame):
    """The time between consecutive samples [ms] against time [s], with the nominal period; returns (fig, ax)."""
    dt = np.diff(log.index.to_numpy())
    fig, ax = ip.subplots(title="Time between consecutive samples")
    ax.plot(log.index[1:], dt * 1e3, ".", ms=3, color=ip.COLORS["raw"], label="bridge timestamps")
    ax.axhline(1e3 / log.attrs["fs_nominal"], color=ip.COLORS["limit"], ls="--", lw=1, label="nominal period")
    ip.label(ax, "time [s]", "interval [ms]", "each step above one period is a lost frame")
    ax.legend(loc="center right")
    return fig, ax
