"""ADIS16405 data-sheet facts (Rev. B, 7/09): scale factors, ranges, rates, noise figures, the burst word order.

The facts every layer needs — the log readers, the simulator, the hardware modules — without the register
protocol (that is :mod:`imuvib.adis16405`). SI units.
"""

from __future__ import annotations

import numpy as np

from .conventions import G0

__all__ = ["GYRO_LSB", "ACC_LSB", "MAG_LSB", "TEMP_LSB", "TEMP_OFFSET", "SUPPLY_LSB", "AUX_LSB", "GYRO_RANGE",
           "ACC_RANGE", "FS_MAX", "PRODUCT_ID", "PRODUCT_ID_ADIS16400", "ARW", "VRW", "MAG_NOISE", "MOUNTING",
           "BURST_WORDS", "PART_RANGES", "counts_to_si", "check_mounting"]

# --------------------------------------------------------------------------------------------- scale factors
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
#: Full-scale ranges (gyro [rad/s], accelerometer [m/s²]) of the ADIS16405 and of IMU parts common on flight
#: controllers, at their widest setting (manufacturers' data sheets: TDK InvenSense MPU-6000 and ICM-42688-P
#: ±2000 °/s, ±16 g; ICM-20649 ±4000 °/s, ±30 g; Bosch BMI088 ±2000 °/s, ±24 g). A value beyond twice the widest
#: of these is no sensor reading (:mod:`imuvib.formats.sanity`).
PART_RANGES = {
    "ADIS16405": (np.deg2rad(300.0), 18.0 * G0),
    "MPU-6000": (np.deg2rad(2000.0), 16.0 * G0),
    "ICM-42688-P": (np.deg2rad(2000.0), 16.0 * G0),
    "ICM-20649": (np.deg2rad(4000.0), 30.0 * G0),
    "BMI088": (np.deg2rad(2000.0), 24.0 * G0),
}
#: Internal sample rate with SMPL_PRD = 0x01 [Hz].
FS_MAX = 819.2
#: PRODUCT_ID register value of the ADIS16405 (the part number in decimal, 16405 = 0x4015).
PRODUCT_ID = 0x4015
#: PRODUCT_ID of the ADIS16400 (same register map, no magnetometer); accepted with a warning.
PRODUCT_ID_ADIS16400 = 0x4010

#: Datasheet noise figures (Table 1) in SI. Angle random walk [rad/s/√Hz] (2.0 °/√h), velocity random walk
#: [m/s²/√Hz] (0.2 m/s/√h), magnetometer output noise [µT rms] (1.25 mgauss, no filtering).
ARW = np.deg2rad(2.0) / 60.0
VRW = 0.2 / 60.0
MAG_NOISE = 0.125

#: Sensor-to-body rotation (``v_body = MOUNTING @ v_sensor``); identity: package axes = body axes.
MOUNTING = np.eye(3)

#: The 12 words of a burst read (DIN = 0x3E00), in transmission order.
BURST_WORDS = ("SUPPLY_OUT", "XGYRO_OUT", "YGYRO_OUT", "ZGYRO_OUT", "XACCL_OUT", "YACCL_OUT", "ZACCL_OUT",
               "XMAGN_OUT", "YMAGN_OUT", "ZMAGN_OUT", "TEMP_OUT", "AUX_ADC")


def counts_to_si(counts, gyro_lsb: float = GYRO_LSB, mounting=None) -> dict[str, np.ndarray]:
    """Burst counts (n, 12) → SI columns of a log (sensor axes rotated by ``mounting`` into the body frame).

    Returns a dict with ``gyro_x..z`` [rad/s], ``acc_x..z`` [m/s²], ``mag_x..z`` [µT], ``temp`` [°C],
    ``supply`` [V] and ``aux`` [V].
    """
    c = np.atleast_2d(np.asarray(counts, dtype=float))
    R = None if mounting is None else check_mounting(mounting)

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


def check_mounting(mounting) -> np.ndarray:
    """``mounting`` as a 3×3 rotation matrix (sensor → body), or a ValueError."""
    R = np.asarray(mounting, dtype=float)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"mounting must be a 3x3 rotation matrix (orthonormal, det +1), got {R.tolist()}")
    return R
