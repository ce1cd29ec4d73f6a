"""ADIS16405 facts and pure decoding (datasheet Rev. B, 7/09).

The register protocol of the part, shared by the acquisition (:mod:`imuvib.acquire`) and the device emulator
(:mod:`imuvib.emulator`). The data-sheet facts (scale factors, ranges, noise) live in :mod:`imuvib.datasheet`
and the acquisition-log reader in :mod:`imuvib.formats.acquisition_csv`; both are re-exported here.

Conventions
-----------
* Output registers are 16-bit words: bit 15 is ND (new data), bit 14 is EA (error/alarm, any DIAG_STAT flag set),
  the value sits in the low 14 bits (12 bits for TEMP_OUT and AUX_ADC). Gyro, accelerometer, magnetometer and
  temperature are two's complement; SUPPLY_OUT and AUX_ADC are unsigned.
* *Counts* are the sign-extended integer register values; SI values are ``counts * LSB`` (temperature:
  ``TEMP_OFFSET + counts * TEMP_LSB``).
* **Mounting.** The sensor axes (the x/y/z arrows printed on the ADIS16405 package) are assumed aligned with the
  body frame (x forward, y right, z down), i.e. :data:`imuvib.datasheet.MOUNTING` is the identity: ``v_body = MOUNTING @ v_sensor``.
  Mount the package with its z arrow pointing down, or pass ``mounting=`` to :func:`imuvib.formats.acquisition_csv.read_acquisition_csv`. The
  accelerometers measure specific force, so a level sensor at rest reads (0, 0, −g) in this frame.
"""

from __future__ import annotations

import numpy as np

from .datasheet import (ACC_LSB, ACC_RANGE, ARW, AUX_LSB, BURST_WORDS, FS_MAX, GYRO_LSB, GYRO_RANGE,  # noqa: F401
                        MAG_LSB, MAG_NOISE, MOUNTING, PRODUCT_ID, PRODUCT_ID_ADIS16400, SUPPLY_LSB, TEMP_LSB,
                        TEMP_OFFSET, VRW, check_mounting, counts_to_si)
from .formats.acquisition_csv import LOG_COLUMNS, LOG_MAGIC, LOG_VERSION, read_acquisition_csv  # noqa: F401

__all__ = ["REGISTERS", "DEFAULTS", "ND_BIT", "EA_BIT", "DIAG_STAT_BITS", "sign_extend", "burst_counts",
           "burst_flags", "encode_burst", "decode_diag_stat", "sample_rate", "smpl_prd_for_rate", "sens_avg",
           "decode_sens_avg", "gyro_lsb", "filter_cutoff"]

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
        Raw 16-bit burst words in :data:`imuvib.datasheet.BURST_WORDS` order (ND/EA bits may be set).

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
