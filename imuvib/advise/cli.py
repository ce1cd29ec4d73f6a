"""``python -m imuvib advise --log FLIGHT [--firmware px4|ardupilot|betaflight] [--goal ...] [--out FILE]``.

Prints the log's lines, the attenuation of each by the current and the recommended chain, the group delay at 10 and
20 Hz, the parameters to set and the warnings; writes the firmware's parameter file with ``--out``. Exit status 0,
or 2 for a log that cannot be read or analysed (the message names the file).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main", "render"]


def render(rec) -> str:
    """The text the command prints for a :class:`~imuvib.advise.Recommendation`.

    Parameters
    ----------
    rec : Recommendation

    Returns
    -------
    str
        The lines with the dB each chain removes, the delays [ms], the parameters to set and the warnings.
    """
    import pandas as pd

    out = [f"firmware {rec.firmware}, goal {rec.goal}, filters replayed at {rec.fs:g} Hz", "", "lines:"]
    if len(rec.lines):
        t = rec.lines[["frequency_hz", "harmonic", "source", "motor", "amplitude", "filter"]].join(rec.attenuation)
        with pd.option_context("display.width", 200, "display.max_columns", 20):
            out.append(t.round(2).to_string())
    else:
        out.append("  (none found)")
    out += ["", "group delay [ms]:", rec.delay_ms.round(2).to_string(), "", "parameters to set:"]
    out += [f"  {k} = {v}" for k, v in sorted(rec.params.items())] or ["  (no change)"]
    if rec.warnings:
        out += ["", "warnings:"] + [f"  - {w}" for w in rec.warnings]
    return "\n".join(out)


def main(argv=None) -> int:
    """Run the command.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``advise`` (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 2 for a log that cannot be read or analysed (the message names the file).
    """
    from .. import load_options
    from ..firmware import FIRMWARES
    from ..io import LogFormatError, load_log
    from . import recommend, write_params
    from .rules import GOALS

    ap = argparse.ArgumentParser(prog="python -m imuvib advise",
                                 description="Recommend a flight controller's gyro filter parameters from a log.")
    ap.add_argument("--log", required=True, help="flight log (any format imuvib.io.load_log reads)")
    ap.add_argument("--firmware", choices=FIRMWARES, help="default: from the log's format")
    ap.add_argument("--goal", choices=GOALS, default="balanced")
    ap.add_argument("--out", help="write the firmware's parameter file here")
    load_options.add_argument(ap)
    a = ap.parse_args(argv)
    try:
        options = load_options.read(a.load_options) if a.load_options else {}
    except load_options.LoadOptionsError as e:
        print(f"imuvib advise: {e}", file=sys.stderr)
        return 2
    try:
        log = load_log(a.log, **options)
        rec = recommend(log, firmware=a.firmware, goal=a.goal)
    except (LogFormatError, ValueError, OSError, TypeError) as e:
        print(f"imuvib advise: {a.log}: {e}", file=sys.stderr)
        return 2
    print(render(rec))
    if a.out:
        p = write_params(rec, a.out)
        print(f"\nwrote {p}")
    return 0
