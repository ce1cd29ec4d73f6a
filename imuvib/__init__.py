"""imuvib — noise and vibration in MEMS inertial sensors (ADIS16405), filters and attitude feedback.

Conventions used throughout the package:

* SI units inside: angular rate in rad/s, specific force in m/s², time in s, frequency in Hz, angles in rad.
  Conversion to display units (°/h, mg, ...) happens only in tables and figures.
* Body frame: x forward, y right, z down. Navigation frame: north-east-down (NED).
* Attitude: roll, pitch, yaw (z-y-x Euler angles, rad). At rest and level, the accelerometers read the specific
  force (0, 0, −g).
* A *log* is a :class:`pandas.DataFrame` indexed by time ``t`` [s]; see :mod:`imuvib.io`.
"""

__version__ = "0.1.0"
