"""Seeded damage for the reader fuzz tests, and the outcome of loading a damaged copy.

Five kinds of damage, as logs meet them on SD cards that lost power, half-copied downloads and radios: one flipped
byte, 50 random bytes overwritten, a zeroed 4 KiB block, a truncation, an 8 KiB block copied over another place.
:func:`outcome` loads a damaged copy and classifies what happened: ``"data"`` (a log came back), ``"format"`` (a
:class:`~imuvib.schema.LogFormatError`), ``"other"`` (any other exception: a failure), ``"insane"`` (a log came
back that breaks the sanity rules: time not strictly increasing, a duration past the undamaged log's, or values
beyond the range a sensor can report, :data:`RANGE`).

Run by hand on the real logs (``python tests/fuzzing.py [copies per file]``): prints the counts per format.
"""

from __future__ import annotations

import collections
import os
import sys
import traceback
import zlib
import warnings
from pathlib import Path

import numpy as np

#: The widest range a sensor can report, twice that of the widest part on flight controllers (TDK ICM-20649:
#: ±4000 °/s, ±30 g) [rad/s, m/s²]; a Betaflight log's acc_1G narrows the accelerometer's to 32768 / acc_1G g.
RANGE = (2 * np.deg2rad(4000.0), 2 * 30 * 9.80665)
KINDS = ("flip1", "random50", "zero4k", "truncate", "copy8k")


def damage(data: bytes, kind: str, rng: np.random.Generator, *, protect: int = 0) -> bytes:
    """A damaged copy of ``data`` (bytes before ``protect`` kept: e.g. the magic the format is recognised by).

    Parameters
    ----------
    data : bytes
        The undamaged file.
    kind : str
        One of :data:`KINDS`.
    rng : numpy.random.Generator
        The seeded source of positions and values.
    protect : int
        Leading bytes left as they are.
    """
    b = bytearray(data)
    n = len(b)
    lo = min(protect, n - 1)
    if kind == "flip1":
        i = int(rng.integers(lo, n))
        b[i] ^= 1 << int(rng.integers(0, 8))
    elif kind == "random50":
        idx = rng.integers(lo, n, 50)
        b_arr = np.frombuffer(bytes(b), np.uint8).copy()
        b_arr[idx] = rng.integers(0, 256, 50, dtype=np.uint8)
        b = bytearray(b_arr.tobytes())
    elif kind == "zero4k":
        i = int(rng.integers(lo, max(lo + 1, n - 4096)))
        b[i:i + 4096] = bytes(len(b[i:i + 4096]))
    elif kind == "truncate":
        b = b[:int(rng.integers(max(lo, 1), n))]
    elif kind == "copy8k":
        src = int(rng.integers(lo, max(lo + 1, n - 8192)))
        dst = int(rng.integers(lo, max(lo + 1, n - 8192)))
        block = bytes(b[src:src + 8192])
        b[dst:dst + len(block)] = block
    else:
        raise ValueError(f"unknown damage {kind!r}")
    return bytes(b)


def sane(log, reference) -> str | None:
    """Why a loaded log breaks the sanity rules (None when it keeps them).

    Parameters
    ----------
    log : pandas.DataFrame
        The log read from the damaged copy.
    reference : pandas.DataFrame or callable
        The log read from the undamaged file (its time span bounds the damaged one's), or a function of the
        stream name giving it.
    """
    t = np.asarray(log.index, float)
    if not np.all(np.isfinite(t)):
        return "time not finite"
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        return "time not strictly increasing"
    if callable(reference):                     # the undamaged log of the same stream
        reference = reference(log.attrs.get("stream"))
    t_ref = np.asarray(reference.index, float)
    span = t_ref[-1] - t_ref[0]
    if len(t) and (t[-1] - t[0]) > 1.05 * span + 1.0:
        return f"{t[-1] - t[0]:.6g} s long, the undamaged log {span:.6g} s"
    gyro_max, acc_max = RANGE
    one_g = (log.attrs.get("params") or {}).get("acc_1G")
    if log.attrs.get("format") == "betaflight-blackbox" and one_g:
        acc_max = 32768 / one_g * 9.80665
    for cols, bound, what in ((["gyro_x", "gyro_y", "gyro_z"], gyro_max, "rad/s"),
                              (["acc_x", "acc_y", "acc_z"], acc_max, "m/s²")):
        v = log[cols].to_numpy(float)
        if np.any(np.abs(v[np.isfinite(v)]) > bound):
            return f"a value of {np.nanmax(np.abs(v)):.3g} {what} (range {bound:.3g})"
    return None


def outcome(path: Path, reference, **options) -> tuple[str, str]:
    """Load ``path`` and classify the result: (``"data"`` | ``"format"`` | ``"other"`` | ``"insane"``, detail)."""
    from imuvib import io
    from imuvib.schema import LogFormatError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            log = io.load_log(path, **options)
        except LogFormatError as e:
            return "format", str(e)
        except Exception as e:  # noqa: BLE001 - the point is to catch what must not happen
            tb = traceback.extract_tb(e.__traceback__)[-1]
            return "other", f"{type(e).__name__}: {e} ({Path(tb.filename).name}:{tb.lineno})"
    why = sane(log, reference)
    return ("insane", why) if why else ("data", f"{len(log)} samples")


def fuzz(path: Path, out_dir: Path, copies: int, *, seed: int = 0, protect: int = 16, **options) -> collections.Counter:
    """Load ``copies`` damaged copies of ``path`` (the kinds in turn), seeded; count the outcomes.

    Returns a Counter of outcomes, plus ``"examples"``: a dict outcome → list of (kind, detail) (first five each).
    """
    from imuvib import io

    refs = {}

    def reference(stream):
        if stream not in refs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    refs[stream] = io.load_log(path, **dict(options, stream=stream))
                except Exception:  # noqa: BLE001 - a stream only the damage made up: the file's default
                    refs[stream] = io.load_log(path, **options)
        return refs[stream]

    data = Path(path).read_bytes()
    rng = np.random.default_rng(seed)
    counts = collections.Counter()
    examples = collections.defaultdict(list)
    for k in range(copies):
        kind = KINDS[k % len(KINDS)]
        target = Path(out_dir) / f"d{k}{Path(path).suffix}"
        target.write_bytes(damage(data, kind, rng, protect=protect))
        res, detail = outcome(target, reference, **options)
        counts[res] += 1
        if len(examples[res]) < 5:
            examples[res].append((kind, detail))
        target.unlink()
    counts.examples = dict(examples)
    return counts


def _main(argv) -> None:  # pragma: no cover - run by hand
    import tempfile

    copies = int(argv[1]) if len(argv) > 1 else 20
    root = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "data" / "flightlogs"
    total = collections.Counter()
    with tempfile.TemporaryDirectory() as tmp:
        for p in sorted(root.glob("*/*")):
            if p.suffix.lower() not in (".ulg", ".bin", ".bag", ".bbl", ".bfl"):
                continue
            c = fuzz(p, Path(tmp), copies, seed=zlib.crc32(p.name.encode()))
            total.update(c)
            print(f"{p.parent.name}/{p.name}: {dict(c)}")
            for res in ("other", "insane"):
                for kind, detail in c.examples.get(res, []):
                    print(f"    {res} [{kind}] {detail[:200]}")
    print(f"total: loads {sum(total.values())}, {dict(total)}")


if __name__ == "__main__":  # pragma: no cover
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    _main(sys.argv)
