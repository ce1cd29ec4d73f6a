"""The project's conventions, in one place: log column names and units, physical constants, unit conversions.

* SI units inside: angular rate [rad/s], specific force [m/s²], time [s], frequency [Hz], angles [rad].
  Conversion to display units (°/h, mg, ...) happens only in tables and figures, with the factors below.
* Body frame: x forward, y right, z down. Navigation frame: north-east-down (NED). At rest and level the
  accelerometers read the specific force (0, 0, −g).
* Attitude: roll, pitch, yaw (z-y-x Euler angles) [rad].
"""

from __future__ import annotations

import math

__all__ = [
    "GYRO", "ACC", "MAG", "REF", "IMU", "RPM", "ANGLES", "UNITS", "COLUMNS", "NULLABLE", "REQUIRED",
    "G0", "RAD2DEG", "DEG2RAD", "MG_PER_MPS2", "HOUR", "DISPLAY_UNITS", "BODY_FRAME", "NAV_FRAME",
]

#: Angular-rate columns [rad/s], body frame.
GYRO = ["gyro_x", "gyro_y", "gyro_z"]
#: Specific-force columns [m/s²], body frame.
ACC = ["acc_x", "acc_y", "acc_z"]
#: Magnetic-field columns [µT], body frame.
MAG = ["mag_x", "mag_y", "mag_z"]
#: Reference-attitude columns [rad] (roll, pitch, yaw).
REF = ["ref_roll", "ref_pitch", "ref_yaw"]
#: The six inertial axes, gyro first.
IMU = GYRO + ACC
#: Per-motor speed columns [rev/min] (``rpm_1`` … ``rpm_8``).
RPM = [f"rpm_{k}" for k in range(1, 9)]
#: Euler angle names, in the order of :data:`REF`.
ANGLES = ("roll", "pitch", "yaw")
#: Columns every log has.
REQUIRED = IMU

#: Every column a log may have, in canonical order, with its unit (as written in the project's CSV header).
UNITS = {
    **{c: "rad/s" for c in GYRO},
    **{c: "m/s^2" for c in ACC},
    **{c: "uT" for c in MAG},
    "temp": "degC",
    "rpm": "1/min",
    **{c: "1/min" for c in RPM},
    "throttle": "1",
    **{c: "rad" for c in REF},
}
#: All allowed columns, canonical order.
COLUMNS = list(UNITS)
#: Columns where a missing value (NaN) is allowed, since a reference or a telemetry value may drop out; a sensor sample
#: may not.
NULLABLE = frozenset(REF) | {"rpm", "throttle", *RPM}

#: Standard gravity [m/s²] (the unit "g" of accelerometer data sheets).
G0 = 9.80665
#: Multiply an angle in rad by this to get degrees.
RAD2DEG = 180.0 / math.pi
#: Multiply an angle in degrees by this to get rad.
DEG2RAD = math.pi / 180.0
#: Multiply a specific force in m/s² by this to get mg.
MG_PER_MPS2 = 1000.0 / G0
#: One hour [s].
HOUR = 3600.0

#: Display units of the Allan-deviation noise terms (Tables 4.1/4.2 of the thesis). ``DISPLAY_UNITS[kind][term]``
#: is ``(unit, factor)``; multiply the SI value by ``factor``.
DISPLAY_UNITS = {
    "gyro": {"quantization": ("°", RAD2DEG), "random_walk": ("°/√h", RAD2DEG * 60.0),
             "bias_instability": ("°/h", RAD2DEG * HOUR), "rate_random_walk": ("°/h/√h", RAD2DEG * HOUR * 60.0),
             "rate_ramp": ("°/h²", RAD2DEG * HOUR**2)},
    "acc": {"quantization": ("m/s", 1.0), "random_walk": ("m/s/√h", 60.0), "bias_instability": ("m/s/h", HOUR),
            "rate_random_walk": ("m/s/h/√h", HOUR * 60.0), "rate_ramp": ("m/s/h²", HOUR**2)},
}

#: Axis conventions, as text for ``attrs["frame"]`` and documentation.
BODY_FRAME = "body FRD (x forward, y right, z down)"
NAV_FRAME = "NED (north, east, down)"
