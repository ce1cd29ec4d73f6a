"""ADIS16405 facts and pure decoding (datasheet Rev. B, 7/09).

Shared by the simulator, the acquisition (:mod:`imuvib.acquire`), the device emulator (:mod:`imuvib.emulator`) and
the reader of acquisition logs (:func:`read_acquisition_csv`).

Conventions
-----------
* Output registers are 16-bit words: bit 15 is ND (new data), bit 14 is EA (error/alarm, any DIAG_STAT flag set),
  the value sits in the low 14 bits (12 bits for TEMP_OUT and AUX_ADC). Gyro, accelerometer, magnetometer and
  temperature are two's complement; SUPPLY_OUT and AUX_ADC are unsigned.
* *Counts* are the sign-extended integer register values; SI values are ``counts * LSB`` (temperature:
  ``TEMP_OFFSET + counts * TEMP_LSB``).
* **Mounting.** The sensor axes (the x/y/z arrows printed on the ADIS16405 package) are assumed aligned with the
  body frame (x forward, y right, z down), i.e. :data:`MOUNTING` is the identity: ``v_body = MOUNTING @ v_sensor``.
  Mount the package with its z arrow pointing down, or pass ``mounting=`` to :func:`read_acquisition_csv`. The
  accelerometers measure specific force, so a level sensor at rest reads (0, 0, −g) in this frame.
"""

from __future__ import annotations

import io as _io
import json
import warnings
from pathlib import Path

import numpy as np

# --------------------------------------------------------------------------------------------- scale factors
G0 = 9.80665  #: standard gravity [m/s²]
#: Gyroscope scale [rad/s per LSB] (0.05 °/s, 14-bit two's complement, ±300 °/s range).
GYRO_LSB = np.deg2rad(0.05)
#: Accelerometer scale [m/s² per LSB] (3.33 mg, ±18 g range).
ACC_LSB = 3.33e-3 * G0
#: Magnetometer scale [µT per LSB] (0.5 mgauss = 0.05 µT).
MAG_LSB = 0.05
#: Temperature scale [°C per LSB] and offset (0 LSB = 25 °C, typical).
TEMP_LSB = 0.14
TEMP_OFFSET = 25.0
#: Power supply scale [V per LSB] (14-bit unsigned) and auxiliary ADC scale [V per LSB] (12-bit unsigned).
SUPPLY_LSB = 2.418e-3
AUX_LSB = 806e-6
#: Dynamic ranges.
GYRO_RANGE = np.deg2rad(300.0)  #: rad/s
ACC_RANGE = 18.0 * G0  #: m/s²
#: Internal sample rate with SMPL_PRD = 0x01 [Hz].
FS_MAX = 819.2
#: PRODUCT_ID register value of the ADIS16405 (the part number in decimal, 16405 = 0x4015).
PRODUCT_ID = 0x4015
#: PRODUCT_ID of the ADIS16400 (same register map, no magnetometer); accepted with a warning.
PRODUCT_ID_ADIS16400 = 0x4010

#: Datasheet noise figures (Table 1) in SI: angle random walk [rad/s/√Hz] (2.0 °/√h), velocity random walk
#: [m/s²/√Hz] (0.2 m/s/√h), magnetometer output noise [µT rms] (1.25 mgauss, no filtering).
ARW = np.deg2rad(2.0) / 60.0
VRW = 0.2 / 60.0
MAG_NOISE = 0.125

#: Sensor-to-body rotation (``v_body = MOUNTING @ v_sensor``); identity: package axes = body axes.
MOUNTING = np.eye(3)

# --------------------------------------------------------------------------------------------- register map
#: Register byte addresses (lower byte; the upper byte is at address + 1), datasheet Table 8.
REGISTERS = {
    "FLASH_CNT": 0x00, "SUPPLY_OUT": 0x02,
    "XGYRO_OUT": 0x04, "YGYRO_OUT": 0x06, "ZGYRO_OUT": 0x08,
    "XACCL_OUT": 0x0A, "YACCL_OUT": 0x0C, "ZACCL_OUT": 0x0E,
    "XMAGN_OUT": 0x10, "YMAGN_OUT": 0x12, "ZMAGN_OUT": 0x14,
    "TEMP_OUT": 0x16, "AUX_ADC": 0x18,
    "XGYRO_OFF": 0x1A, "YGYRO_OFF": 0x1C, "ZGYRO_OFF": 0x1E,
    "XACCL_OFF": 0x20, "YACCL_OFF": 0x22, "ZACCL_OFF": 0x24,
    "XMAGN_HIF": 0x26, "YMAGN_HIF": 0x28, "ZMAGN_HIF": 0x2A,
    "XMAGN_SIF": 0x2C, "YMAGN_SIF": 0x2E, "ZMAGN_SIF": 0x30,
    "GPIO_CTRL": 0x32, "MSC_CTRL": 0x34, "SMPL_PRD": 0x36, "SENS_AVG": 0x38, "SLP_CNT": 0x3A,
    "DIAG_STAT": 0x3C, "GLOB_CMD": 0x3E,
    "ALM_MAG1": 0x40, "ALM_MAG2": 0x42, "ALM_SMPL1": 0x44, "ALM_SMPL2": 0x46, "ALM_CTRL": 0x48,
    "AUX_DAC": 0x4A, "PRODUCT_ID": 0x56,
}
#: Power-on defaults of the writable registers (Table 8).
DEFAULTS = {"MSC_CTRL": 0x0006, "SMPL_PRD": 0x0001, "SENS_AVG": 0x0402,
            "XMAGN_SIF": 0x0800, "YMAGN_SIF": 0x0800, "ZMAGN_SIF": 0x0800}

#: The 12 words of a burst read (DIN = 0x3E00), in transmission order.
BURST_WORDS = ("SUPPLY_OUT", "XGYRO_OUT", "YGYRO_OUT", "ZGYRO_OUT", "XACCL_OUT", "YACCL_OUT", "ZACCL_OUT",
               "XMAGN_OUT", "YMAGN_OUT", "ZMAGN_OUT", "TEMP_OUT", "AUX_ADC")
#: Value width [bits] and signedness of each burst word.
_WORD_BITS = np.array([14, 14, 14, 14, 14, 14, 14, 14, 14, 14, 12, 12])
_WORD_SIGNED = np.array([False] + [True] * 10 + [False])

ND_BIT = 0x8000  #: new data
EA_BIT = 0x4000  #: error / alarm

#: DIAG_STAT bit meanings (Table 23).
DIAG_STAT_BITS = {
    0: "supply < 4.75 V", 1: "supply > 5.25 V", 2: "flash update failure", 3: "SPI communication failure",
    4: "sensor over-range", 5: "self-test error", 6: "flash checksum", 8: "alarm 1", 9: "alarm 2",
    10: "X gyro self-test fail", 11: "Y gyro self-test fail", 12: "Z gyro self-test fail",
    13: "X accel self-test fail", 14: "Y accel self-test fail", 15: "Z accel self-test fail",
}

#: First line of an acquisition log written by :mod:`imuvib.acquire`.
LOG_MAGIC = "# imuvib-adis16405-log"
LOG_VERSION = 1
#: Data columns of an acquisition log (raw counts use the datasheet register names).
LOG_COLUMNS = ("seq", "drdy", "t_us", "t_dev_us", "t_host_s") + BURST_WORDS + ("nd", "ea", "flags")


# --------------------------------------------------------------------------------------------- decoding
def sign_extend(value, bits: int):
    """Sign-extend the low ``bits`` of ``value`` (int or integer array) as two's complement."""
    v = np.asarray(value).astype(np.int64) & ((1 << bits) - 1)
    out = np.where(v & (1 << (bits - 1)), v - (1 << bits), v)
    return int(out) if np.ndim(out) == 0 else out


def burst_counts(words) -> np.ndarray:
    """Integer counts of burst words.

    Parameters
    ----------
    words : array_like, shape (..., 12)
        Raw 16-bit burst words in :data:`BURST_WORDS` order (ND/EA bits may be set).

    Returns
    -------
    numpy.ndarray of int64, same shape
        Values with flags masked off; two's complement fields sign-extended.
    """
    w = np.asarray(words).astype(np.int64)
    if w.shape[-1:] != (12,):
        raise ValueError(f"burst words must have a last axis of length 12, got shape {w.shape}")
    masked = w & ((1 << _WORD_BITS) - 1)
    half = 1 << (_WORD_BITS - 1)
    return np.where(_WORD_SIGNED & (masked & half).astype(bool), masked - (1 << _WORD_BITS), masked)


def burst_flags(words) -> tuple[np.ndarray, np.ndarray]:
    """ND and EA of burst words: ``nd`` true when *every* word has ND set, ``ea`` true when *any* has EA set."""
    w = np.asarray(words).astype(np.int64)
    return (w & ND_BIT).astype(bool).all(axis=-1), (w & EA_BIT).astype(bool).any(axis=-1)


def encode_burst(counts, nd=True, ea=False) -> np.ndarray:
    """Inverse of :func:`burst_counts`: counts (..., 12) → uint16 words with the ND/EA bits.

    Counts outside a field's range are clipped (the sensor saturates).
    """
    c = np.asarray(counts).astype(np.int64)
    if c.shape[-1:] != (12,):
        raise ValueError(f"counts must have a last axis of length 12, got shape {c.shape}")
    lo = np.where(_WORD_SIGNED, -(1 << (_WORD_BITS - 1)), 0)
    hi = np.where(_WORD_SIGNED, (1 << (_WORD_BITS - 1)) - 1, (1 << _WORD_BITS) - 1)
    c = np.clip(c, lo, hi) & ((1 << _WORD_BITS) - 1)
    flags = (ND_BIT if nd is True else 0) if np.ndim(nd) == 0 else np.where(nd, ND_BIT, 0)[..., None]
    eflags = (EA_BIT if ea is True else 0) if np.ndim(ea) == 0 else np.where(ea, EA_BIT, 0)[..., None]
    return (c | flags | eflags).astype(np.uint16)


def counts_to_si(counts, gyro_lsb: float = GYRO_LSB, mounting=None) -> dict[str, np.ndarray]:
    """Burst counts (n, 12) → SI columns of a log (sensor axes rotated by ``mounting`` into the body frame).

    Returns a dict with ``gyro_x..z`` [rad/s], ``acc_x..z`` [m/s²], ``mag_x..z`` [µT], ``temp`` [°C],
    ``supply`` [V] and ``aux`` [V].
    """
    c = np.atleast_2d(np.asarray(counts, dtype=float))
    R = None if mounting is None else _check_mounting(mounting)

    def rotate(v):  # v_body = R @ v_sensor for each row, written out (a (n, 3) @ (3, 3) matmul is slow in BLAS)
        if R is None or np.array_equal(R, np.eye(3)):
            return v
        return np.column_stack([v[:, 0] * R[i, 0] + v[:, 1] * R[i, 1] + v[:, 2] * R[i, 2] for i in range(3)])

    gyro = rotate(c[:, 1:4] * gyro_lsb)
    acc = rotate(c[:, 4:7] * ACC_LSB)
    mag = rotate(c[:, 7:10] * MAG_LSB)
    out = {}
    for name, block in (("gyro", gyro), ("acc", acc), ("mag", mag)):
        for i, ax in enumerate("xyz"):
            out[f"{name}_{ax}"] = block[:, i]
    out["temp"] = TEMP_OFFSET + c[:, 10] * TEMP_LSB
    out["supply"] = c[:, 0] * SUPPLY_LSB
    out["aux"] = c[:, 11] * AUX_LSB
    return out


def _check_mounting(mounting) -> np.ndarray:
    R = np.asarray(mounting, dtype=float)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"mounting must be a 3x3 rotation matrix (orthonormal, det +1), got {R.tolist()}")
    return R


def decode_diag_stat(value: int) -> list[str]:
    """Names of the DIAG_STAT flags set in ``value`` (empty list when healthy)."""
    return [name for bit, name in DIAG_STAT_BITS.items() if value & (1 << bit)]


# --------------------------------------------------------------------------------------------- settings
_TB_FAST = 1.0 / 1638.4  # time base [s], SMPL_PRD bit 7 = 0 (0.61035 ms)
_TB_SLOW = 18.921e-3  # time base [s], SMPL_PRD bit 7 = 1


def sample_rate(smpl_prd: int) -> float:
    """Nominal internal sample rate [Hz] for a SMPL_PRD value: ``1 / (t_B (N_S + 1))``.

    0x01 → 819.2 Hz (the maximum), 0x04 → 327.68 Hz. The sensor clock is only ±3 % accurate, so the acquisition
    measures the true rate from bridge timestamps.
    """
    smpl_prd = int(smpl_prd)
    if not 0 < smpl_prd <= 0xFF or (smpl_prd & 0x7F) == 0:
        raise ValueError(f"SMPL_PRD 0x{smpl_prd:02X} does not select an internal sample clock (N_S must be ≥ 1)")
    tb = _TB_SLOW if smpl_prd & 0x80 else _TB_FAST
    return 1.0 / (tb * ((smpl_prd & 0x7F) + 1))


def smpl_prd_for_rate(rate: float) -> tuple[int, float]:
    """SMPL_PRD value whose nominal rate is nearest (relatively) to ``rate`` [Hz]; returns ``(smpl_prd, fs)``."""
    rate = float(rate)
    if not np.isfinite(rate) or rate <= 0:
        raise ValueError(f"sample rate must be a positive number of Hz, got {rate}")
    if rate > FS_MAX * 1.0001:
        raise ValueError(f"sample rate {rate:g} Hz is above the ADIS16405 maximum of {FS_MAX} Hz")
    lowest = sample_rate(0xFF)
    if rate < lowest * 0.9999:
        raise ValueError(f"sample rate {rate:g} Hz is below the ADIS16405 minimum of {lowest:.3f} Hz")
    best = min((abs(np.log(sample_rate(v) / rate)), v) for v in range(1, 256) if v & 0x7F)
    return best[1], sample_rate(best[1])


_RANGE_BITS = {300: 0b100, 150: 0b010, 75: 0b001}


def sens_avg(filter_taps: int = 1, gyro_range_dps: int = 300) -> int:
    """SENS_AVG value for ``filter_taps`` N = 2**M taps per Bartlett stage (1 = no filtering) and a gyro range.

    The datasheet requires M ≥ 2 (N ≥ 4) for ±150 °/s and M ≥ 4 (N ≥ 16) for ±75 °/s; ±300 °/s works with any M.
    Program the range before the filter: the bridge's WRITE_REG writes the upper byte (range) first, then the lower
    byte (filter), see :mod:`imuvib.protocol`.
    """
    n = int(filter_taps)
    if n < 1 or n > 64 or n & (n - 1):
        raise ValueError(f"filter taps must be a power of two from 1 to 64, got {filter_taps}")
    if gyro_range_dps not in _RANGE_BITS:
        raise ValueError(f"gyro range must be one of {sorted(_RANGE_BITS)} °/s, got {gyro_range_dps}")
    min_taps = {300: 1, 150: 4, 75: 16}[gyro_range_dps]
    if n < min_taps:
        raise ValueError(f"gyro range ±{gyro_range_dps} °/s needs at least {min_taps} filter taps, got {n}")
    return (_RANGE_BITS[gyro_range_dps] << 8) | (n.bit_length() - 1)


def decode_sens_avg(value: int) -> tuple[int, int]:
    """``(gyro_range_dps, filter_taps)`` from a SENS_AVG value (unknown range bits → 300 °/s)."""
    bits = (int(value) >> 8) & 0x7
    rng = {v: k for k, v in _RANGE_BITS.items()}.get(bits, 300)
    return rng, 1 << (int(value) & 0x7)


def gyro_lsb(gyro_range_dps: int = 300) -> float:
    """Gyro scale [rad/s per LSB] for a range: 0.05 °/s at ±300, 0.025 at ±150, 0.0125 at ±75 °/s."""
    if gyro_range_dps not in _RANGE_BITS:
        raise ValueError(f"gyro range must be one of {sorted(_RANGE_BITS)} °/s, got {gyro_range_dps}")
    return GYRO_LSB * gyro_range_dps / 300.0


def filter_cutoff(filter_taps: int, fs: float = FS_MAX) -> float:
    """−3 dB frequency [Hz] of the on-chip filter: two cascaded ``filter_taps``-point moving averages at ``fs``.

    Returns ``fs / 2`` for ``filter_taps = 1`` (no filtering). N = 4 (factory default) at 819.2 Hz → ≈ 67 Hz.
    """
    n = int(filter_taps)
    if n <= 1:
        return fs / 2.0
    lo, hi = 1e-9 * fs, fs / n  # gain falls monotonically from 1 to 0 on (0, fs/n]
    for _ in range(60):  # bisection on |H|² = ((sin(nπf/fs)) / (n sin(πf/fs)))⁴ = 1/2
        mid = 0.5 * (lo + hi)
        x = np.pi * mid / fs
        if (np.sin(n * x) / (n * np.sin(x))) ** 2 > 1.0 / np.sqrt(2.0):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------------------------- log reader
def _log_format_error():
    try:
        from imuvib.io import LogFormatError
    except ImportError:  # imuvib.io not there yet
        return _LogFormatError
    return LogFormatError


class _LogFormatError(ValueError):
    """Fallback for :class:`imuvib.io.LogFormatError` when :mod:`imuvib.io` is missing."""


def _fail(path, line, msg):
    raise _log_format_error()(f"{path}, line {line}: {msg}")


def read_acquisition_csv(path, *, keep_stale: bool = False, mounting=None):
    """Read a log written by ``python -m imuvib.acquire`` into an imuvib log.

    Parameters
    ----------
    path : str or Path
        CSV file whose first line starts with ``# imuvib-adis16405-log``.
    keep_stale : bool
        Keep samples whose ND flag was clear (a repeated, stale read). Dropped by default.
    mounting : (3, 3) array_like, optional
        Sensor-to-body rotation, ``v_body = mounting @ v_sensor``; default the identity (:data:`MOUNTING`).

    Returns
    -------
    pandas.DataFrame
        Index ``t`` [s]: device (bridge) data-ready timestamps, unwrapped, 0 at the first sample, strictly
        increasing. Columns ``gyro_x gyro_y gyro_z`` [rad/s], ``acc_x acc_y acc_z`` [m/s²],
        ``mag_x mag_y mag_z`` [µT], ``temp`` [°C]. ``attrs``: ``fs`` (measured: least-squares slope of
        timestamps against the data-ready counter), ``fs_nominal`` (from SMPL_PRD), ``sensor`` = "ADIS16405",
        ``source``, ``description``, counts ``n_samples``, ``n_lost`` (sequence gaps), ``n_missed_drdy``,
        ``n_stale``, ``n_error_flag``, ``meta`` (the acquisition settings), and ``gaps`` (intervals where samples
        are missing, from :func:`imuvib.io.validate_log`, which also warns about them).

    Raises
    ------
    imuvib.io.LogFormatError
        A ``ValueError`` naming the file and line, for a missing header, a malformed row or a log without samples.
        A truncated last line (the writer was killed mid-line) is dropped with a warning instead.
    """
    import pandas as pd

    path = Path(path)
    meta, columns, header_line = {}, None, 0
    with open(path, "rb") as fh:
        while True:  # comment lines, then the header row
            raw = fh.readline()
            if not raw:
                break
            header_line += 1
            line = raw.decode("utf-8", errors="replace")
            if header_line == 1 and not line.startswith(LOG_MAGIC):
                _fail(path, 1, f"not an imuvib ADIS16405 acquisition log (first line must start with {LOG_MAGIC!r})")
            if not line.endswith("\n"):
                break
            if line.startswith("# meta:"):
                try:
                    meta = json.loads(line[len("# meta:"):])
                except json.JSONDecodeError as exc:
                    _fail(path, header_line, f"bad meta JSON: {exc}")
            elif not line.startswith("#"):
                columns = line.strip().split(",")
                break
        if header_line == 0:
            _fail(path, 1, "empty file")
        if columns is None:
            _fail(path, header_line, "header row missing (file truncated?)")
        body = fh.read()
    missing = [c for c in LOG_COLUMNS if c not in columns]
    if missing:
        _fail(path, header_line, f"header lacks columns {missing}")
    first = header_line + 1  # line number of the first data row
    cut = body.rfind(b"\n") + 1
    if cut < len(body):  # the last line has no newline: the writer was interrupted mid-line
        lineno = first + body.count(b"\n", 0, cut)
        warnings.warn(f"{path}, line {lineno}: dropped a truncated last line "
                      "(acquisition interrupted mid-write)", RuntimeWarning, stacklevel=2)
        body = body[:cut]

    def line_text(k):
        return body.split(b"\n")[k][:80].decode("utf-8", errors="replace")

    ncol = len(columns)
    if body:
        try:
            df = pd.read_csv(_io.BytesIO(body), header=None, names=columns, dtype="float64",
                             skip_blank_lines=False, engine="c")
        except pd.errors.ParserError as exc:  # too many fields: "... Expected 20 fields in line 7, saw 21"
            import re

            m = re.search(r"line (\d+), saw (\d+)", str(exc))
            if not m:
                _fail(path, first, f"cannot parse rows: {exc}")
            k = int(m.group(1)) - 1
            _fail(path, first + k, f"expected {ncol} comma-separated fields, got {m.group(2)}: {line_text(k)!r}")
        except ValueError as exc:  # non-numeric field: find the line
            for k, row in enumerate(body.split(b"\n")):
                try:
                    [float(x) for x in row.split(b",")]
                except ValueError:
                    _fail(path, first + k, f"non-numeric field in {line_text(k)!r}")
            _fail(path, first, f"cannot parse rows: {exc}")
        values = df[list(LOG_COLUMNS)].to_numpy()
        nan_rows = np.flatnonzero(np.isnan(values).any(axis=1))
        if nan_rows.size:
            k = int(nan_rows[0])
            got = line_text(k)
            n = len(got.split(",")) if got else 0
            what = f"expected {ncol} comma-separated fields, got {n}" if n != ncol else "empty field"
            _fail(path, first + k, f"{what}: {got!r}")
    else:
        values = np.empty((0, len(LOG_COLUMNS)))
    col = {c: values[:, i] for i, c in enumerate(LOG_COLUMNS)}
    t_us = col["t_dev_us"]
    nonincr = np.flatnonzero(np.diff(t_us) <= 0)
    if nonincr.size:
        k = nonincr[0] + 1
        _fail(path, first + k, f"device time t_dev_us {t_us[k]:.0f} does not increase (previous {t_us[k - 1]:.0f})")

    seq = col["seq"].astype(np.int64)
    drdy = col["drdy"].astype(np.int64)
    nd = col["nd"].astype(bool)
    dseq = np.diff(seq) % (1 << 32)
    ddr = np.diff(drdy) % (1 << 32)
    ok = (dseq > 0) & (dseq < (1 << 31))
    # START resets seq and drdy to 0, so the first row's values count what was lost before it
    n_lost = int((dseq[ok] - 1).sum()) + (int(seq[0]) if len(seq) else 0)
    n_missed = int(np.clip(ddr[ok] - dseq[ok], 0, None).sum()) + (int(drdy[0] - seq[0]) if len(seq) else 0)
    fs = _fit_rate(drdy, t_us * 1e-6, ok)

    keep = np.ones(len(seq), bool) if keep_stale else nd
    counts = np.column_stack([col[w] for w in BURST_WORDS])[keep]
    glsb = float(meta.get("gyro_lsb", GYRO_LSB))
    si = counts_to_si(counts, gyro_lsb=glsb, mounting=mounting)
    names = [f"{s}_{a}" for s in ("gyro", "acc", "mag") for a in "xyz"] + ["temp"]
    t = (t_us[keep] - (t_us[0] if len(t_us) else 0.0)) * 1e-6
    df = pd.DataFrame({k: si[k] for k in names}, index=pd.Index(t, name="t"))
    fs_nom = float(meta["fs_nominal"]) if meta.get("fs_nominal") is not None else float("nan")
    df.attrs.update({
        "fs": fs if np.isfinite(fs) else fs_nom,
        "fs_nominal": fs_nom,
        "sensor": "ADIS16405",
        "source": str(path),
        "description": (f"ADIS16405 serial acquisition ({meta.get('port', '?')}, started "
                        f"{meta.get('start_utc', '?')}, SMPL_PRD {meta.get('smpl_prd', '?')}, "
                        f"SENS_AVG {meta.get('sens_avg', '?')})"),
        "n_samples": int(len(df)),
        "n_lost": n_lost,
        "n_missed_drdy": n_missed,
        "n_stale": int((~nd).sum()),
        "n_error_flag": int(col["ea"].astype(bool).sum()),
        "mounting": (np.eye(3) if mounting is None else np.asarray(mounting, float)).tolist(),
        "meta": meta,
    })
    try:
        from imuvib.io import validate_log
    except ImportError:  # imuvib.io not there yet
        return df
    lines_of_rows = first + np.flatnonzero(keep)
    return validate_log(df, where=str(path), line_of=lambda i: f"line {lines_of_rows[i]}")


def _fit_rate(drdy, t, ok) -> float:
    """Sample rate [Hz] = 1 / slope of t [s] against the data-ready counter (pooled over restart segments)."""
    if len(t) < 2:
        return float("nan")
    cuts = np.flatnonzero(~ok) + 1
    sxx = sxy = 0.0
    for x, y in zip(np.split(drdy, cuts), np.split(t, cuts)):
        if len(x) < 2:
            continue
        x = np.cumsum(np.concatenate([[0], np.diff(x) % (1 << 32)])).astype(float)
        xc, yc = x - x.mean(), y - y.mean()
        sxx += float(xc @ xc)
        sxy += float(xc @ yc)
    return sxx / sxy if sxy > 0 else float("nan")
