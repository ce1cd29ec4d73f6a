"""Small flight-log writers for the reader tests: ULog and DataFlash per their format specifications (struct),
ROS 1 / ROS 2 / MCAP with rosbags' writers. Each writes a known signal: a 2 Hz rotation about one axis and a motor
vibration line at a known RPM on one accelerometer axis, level and at rest otherwise."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

G0 = 9.80665
ROT_HZ = 2.0          # rotation-rate oscillation [Hz]
ROT_AMP = 0.5         # its amplitude [rad/s]
VIB_AMP = 2.0         # motor-line amplitude on acc_y [m/s²]
ROS_RPM = 600.0       # the ROS fixtures' line: 10 Hz


def signal(t, rpm):
    """gyro (N,3) [rad/s] and acc (N,3) [m/s²] in FRD: 2 Hz rate about x, motor line at rpm/60 Hz on acc_y."""
    t = np.asarray(t, float)
    gyro = np.zeros((len(t), 3))
    gyro[:, 0] = ROT_AMP * np.sin(2 * np.pi * ROT_HZ * t)
    acc = np.zeros((len(t), 3))
    acc[:, 1] = VIB_AMP * np.sin(2 * np.pi * rpm / 60.0 * t)
    acc[:, 2] = -G0
    return gyro, acc


# ---------------------------------------------------------------- ULog (docs.px4.io "ULog File Format")

def _msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def _info(key: str, value: bytes, kind=b"I") -> bytes:
    k = key.encode()
    return _msg(kind, bytes([len(k)]) + k + value)


class ULogWriter:
    """Definitions, then ``add`` topics and ``data`` rows; ``dropout(ms)``; ``bytes()`` the file."""

    def __init__(self, params=None):
        self.defs = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 0))
        self.defs += _msg(b"B", bytes(16) + bytes(24))
        self.defs += _info("char[8] sys_name", b"PX4test\x00")
        for name, value in (params or {}).items():
            self.defs += _info(f"float {name}", struct.pack("<f", value), b"P")
        self.body = bytearray()
        self.ids = {}

    def format(self, spec: str):
        self.defs += _msg(b"F", spec.encode())

    def add(self, name: str, multi_id: int = 0) -> int:
        msg_id = len(self.ids)
        self.ids[(name, multi_id)] = msg_id
        self.body += _msg(b"A", struct.pack("<BH", multi_id, msg_id) + name.encode())
        return msg_id

    def data(self, msg_id: int, payload: bytes):
        self.body += _msg(b"D", struct.pack("<H", msg_id) + payload)

    def dropout(self, ms: int):
        self.body += _msg(b"O", struct.pack("<H", ms))

    def bytes(self) -> bytes:
        return bytes(self.defs + self.body)


SENSOR_COMBINED = ("sensor_combined:uint64_t timestamp;float[3] gyro_rad;uint32_t gyro_integral_dt;"
                   "int32_t accelerometer_timestamp_relative;float[3] accelerometer_m_s2;"
                   "uint32_t accelerometer_integral_dt;")
FIFO = "{}:uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float dt;float scale;uint8_t samples;" \
       "int16_t[32] x;int16_t[32] y;int16_t[32] z;"


def write_ulog(path: Path, *, fs=250.0, seconds=4.0, rpm=6000.0, gap=(1.0, 1.2), fifo_fs=None, esc=True,
               truncate_at=None, fifo_acc_fs=None, fifo_drop=None) -> Path:
    """A ULog with sensor_combined at ``fs`` (one gap: no samples in ``gap`` [s]), esc_status at 10 Hz with
    4 motors at ``rpm``, k+1 times 100 rpm apart, vehicle_thrust_setpoint 0.4; optionally the gyro/accel FIFO
    at ``fifo_fs`` (the accelerometer at ``fifo_acc_fs``, default the same; 32 samples per message, scale 1e-3
    rad/s and 1e-2 m/s² per count). ``fifo_drop = {"gyro": [...], "accel": [...]}`` lists FIFO messages (by
    number) not written: logging dropouts at different places in the two topics."""
    w = ULogWriter(params={"IMU_GYRO_RATEMAX": 400.0, "SDLOG_PROFILE": 1.0})
    w.format(SENSOR_COMBINED)
    w.format("esc_report:uint64_t timestamp;int32_t esc_rpm;")
    w.format("esc_status:uint64_t timestamp;uint8_t esc_count;esc_report[4] esc;")
    w.format("vehicle_thrust_setpoint:uint64_t timestamp;float[3] xyz;")
    if fifo_fs:
        w.format(FIFO.format("sensor_gyro_fifo"))
        w.format(FIFO.format("sensor_accel_fifo"))
    sc = w.add("sensor_combined")
    es = w.add("esc_status") if esc else None
    th = w.add("vehicle_thrust_setpoint")
    t0 = 1.0
    rows = []
    t = t0 + np.arange(int(seconds * fs)) / fs
    t = t[~((t - t0 >= gap[0]) & (t - t0 < gap[1]))] if gap else t
    g, a = signal(t - t0, rpm)
    for k in range(len(t)):
        rows.append((t[k], sc, struct.pack("<Q3fIi3fI", int(round(t[k] * 1e6)), *g[k], 4000, 0, *a[k], 4000)))
    if esc:
        for tk in t0 + np.arange(0, seconds, 0.1):
            reports = b"".join(struct.pack("<Qi", int(tk * 1e6), int(rpm + 100 * m)) for m in range(4))
            rows.append((tk, es, struct.pack("<QB", int(tk * 1e6), 4) + reports))
    for tk in t0 + np.arange(0, seconds, 0.05):
        rows.append((tk, th, struct.pack("<Q3f", int(tk * 1e6), 0.0, 0.0, -0.4)))
    if fifo_fs:
        gf, af = w.add("sensor_gyro_fifo"), w.add("sensor_accel_fifo")
        drop = fifo_drop or {}
        for msg_id, rate, which, scale in ((gf, fifo_fs, 0, 1e-3), (af, fifo_acc_fs or fifo_fs, 1, 1e-2)):
            tf = t0 + np.arange(int(seconds * rate)) / rate
            v = signal(tf - t0, rpm)[which]
            skip = set(drop.get("gyro" if which == 0 else "accel", ()))
            for m, s in enumerate(range(0, len(tf) - 31, 32)):
                if m in skip:
                    continue
                counts = np.round(v[s:s + 32] / scale).astype("<i2")
                t_last = int(round(tf[s + 31] * 1e6))           # timestamp_sample: the newest sample
                rows.append((tf[s + 31], msg_id, struct.pack("<QQIffB", t_last + 50, t_last, 1,
                                                             1e6 / rate, scale, 32)
                             + counts[:, 0].tobytes() + counts[:, 1].tobytes() + counts[:, 2].tobytes()))
    rows.sort(key=lambda r: r[0])
    for _, msg_id, payload in rows:
        w.data(msg_id, payload)
    data = w.bytes()
    if truncate_at is not None:
        data = data[:int(len(data) * truncate_at)]
    path.write_bytes(data)
    return path


# ---------------------------------------------------------------- DataFlash (ArduPilot "LogStructure.h" FMT records)

_FMT_LEN = 89


class DataFlashWriter:
    """FMT-described records: ``fmt(type, name, format, columns)``, then ``rec(name, *values)``."""

    _STRUCT = {"Q": "Q", "B": "B", "H": "H", "f": "f", "I": "I", "h": "h", "N": "16s", "a": "32h", "b": "b"}

    def __init__(self):
        self.out = bytearray()
        self.types = {}
        self.fmt(0x80, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns", length=_FMT_LEN)

    def fmt(self, type_id, name, fmt, columns, length=None):
        st = "<" + "".join({"n": "4s", "Z": "64s"}.get(c, self._STRUCT.get(c, c)) for c in fmt)
        length = length or struct.calcsize(st) + 3
        self.types[name] = (type_id, st)
        body = struct.pack("<BB4s16s64s", type_id, length, name.encode(), fmt.encode(), columns.encode())
        self.out += b"\xa3\x95\x80" + body

    def rec(self, name, *values):
        type_id, st = self.types[name]
        flat = []
        for v in values:
            flat.extend(v if isinstance(v, (list, tuple, np.ndarray)) else [v])
        self.out += bytes([0xA3, 0x95, type_id]) + struct.pack(st, *flat)


def write_dataflash(path: Path, *, imu_fs=50.0, seconds=4.0, rpm=6000.0, batch_rate=2000.0, bursts=3,
                    mul=1000, bat_opt=0, truncate_bytes=0, esc=True, raw_fs=None) -> Path:
    """A DataFlash log: IMU[0] at ``imu_fs``; ``bursts`` gyro batches of 1024 samples at ``batch_rate``, one per
    second from t=0.5 s (value = raw / ``mul``); ESC[0..3] at 10 Hz (rpm, +100 per motor); CTUN.ThO 0.35;
    PARM INS_LOG_BAT_OPT=``bat_opt``; with ``raw_fs``, GYR[0] and ACC[0] at that rate (ACC half a sample later);
    the last ``truncate_bytes`` bytes cut off."""
    w = DataFlashWriter()
    w.fmt(129, "PARM", "QNf", "TimeUS,Name,Value")
    w.fmt(130, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
    w.fmt(131, "ISBH", "QHBBHHQf", "TimeUS,N,type,instance,mul,smp_cnt,SampleUS,smp_rate")
    w.fmt(132, "ISBD", "QHHaaa", "TimeUS,N,seqno,x,y,z")
    w.fmt(133, "ESC", "QBf", "TimeUS,Instance,RPM")
    w.fmt(134, "CTUN", "Qf", "TimeUS,ThO")
    w.fmt(135, "GYR", "QBQfff", "TimeUS,I,SampleUS,GyrX,GyrY,GyrZ")
    w.fmt(136, "ACC", "QBQfff", "TimeUS,I,SampleUS,AccX,AccY,AccZ")
    for name, value in (("INS_LOG_BAT_OPT", bat_opt), ("INS_LOG_BAT_MASK", 1), ("INS_HNTCH_ENABLE", 0)):
        w.rec("PARM", 1000, name.encode(), float(value))
    t0 = 2.0
    rows = []
    ti = t0 + np.arange(int(seconds * imu_fs)) / imu_fs
    g, a = signal(ti - t0, rpm)
    for k, tk in enumerate(ti):
        rows.append((tk, "IMU", (int(round(tk * 1e6)), 0, *g[k], *a[k])))
    if esc:
        for tk in t0 + np.arange(0, seconds, 0.1):
            for m in range(4):
                rows.append((tk, "ESC", (int(tk * 1e6), m, rpm + 100 * m)))
    for tk in t0 + np.arange(0, seconds, 0.1):
        rows.append((tk, "CTUN", (int(tk * 1e6), 0.35)))
    if raw_fs:
        tr = t0 + np.arange(int(seconds * raw_fs)) / raw_fs
        gr, _ = signal(tr - t0, rpm)
        _, ar = signal(tr + 0.5 / raw_fs - t0, rpm)
        for k, tk in enumerate(tr):
            rows.append((tk, "GYR", (int(round(tk * 1e6)) + 300, 0, int(round(tk * 1e6)), *gr[k])))
            ta = tk + 0.5 / raw_fs
            rows.append((ta, "ACC", (int(round(ta * 1e6)) + 300, 0, int(round(ta * 1e6)), *ar[k])))
    for n in range(bursts):
        start = t0 + 0.5 + n
        tb = start + np.arange(1024) / batch_rate
        gb, _ = signal(tb - t0, rpm)
        raw = np.round(gb * mul).astype(int)
        rows.append((start + 1.03, "ISBH", (int((start + 1.03) * 1e6), n, 1, 0, mul, 1024, int(round(start * 1e6)),
                                            batch_rate)))
        for s in range(32):
            chunk = raw[32 * s:32 * s + 32]
            rows.append((start + 1.03 + 1e-4 * (s + 1), "ISBD", (int((start + 1.03) * 1e6) + 100 * (s + 1), n, s,
                                                                  chunk[:, 0], chunk[:, 1], chunk[:, 2])))
    rows.sort(key=lambda r: r[0])
    for _, name, values in rows:
        w.rec(name, *values)
    data = bytes(w.out)
    if truncate_bytes:
        data = data[:-truncate_bytes]
    path.write_bytes(data)
    return path


# ---------------------------------------------------------------- ROS (rosbags writers)

def write_ros(path: Path, kind: str, *, fs=100.0, seconds=3.0, topics=("/imu/data",), t0_ns=1_700_000_000_000_000_000,
              shuffle_stamps=False, recv_batch=1) -> Path:
    """A bag of sensor_msgs/Imu in REP-103 FLU: the signal of :func:`signal` given in FRD, turned to FLU.

    ``kind`` is ``"ros1"`` (a .bag file), ``"ros2"`` (a sqlite3 bag directory) or ``"ros2-mcap"`` (a directory with
    MCAP storage). Header stamps are ``t0_ns`` + k/fs; the recording time is 1 ms later, or with ``recv_batch`` > 1
    the messages arrive in batches of that many, 0.1 ms apart, 1 ms after the last of the batch was stamped (a
    serial driver that publishes a buffer at once).
    """
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    Imu = store.types["sensor_msgs/msg/Imu"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    Quaternion = store.types["geometry_msgs/msg/Quaternion"]
    t = np.arange(int(seconds * fs)) / fs
    gyro, acc = signal(t, ROS_RPM)
    flu = np.diag([1.0, -1.0, -1.0])
    gyro, acc = gyro @ flu.T, acc @ flu.T
    stamps = t0_ns + np.round(t * 1e9).astype(np.int64)
    if shuffle_stamps:
        stamps[[10, 11]] = stamps[[11, 10]]
    cov = np.zeros(9)
    if kind == "ros1":
        from rosbags.rosbag1 import Writer
        writer, serialize = Writer(path), store.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        plugin = StoragePlugin.MCAP if kind == "ros2-mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer(path, version=8, storage_plugin=plugin), store.serialize_cdr
    with writer:
        conns = [writer.add_connection(tp, Imu.__msgtype__, typestore=store) for tp in topics]
        for k in range(len(t)):
            ns = int(stamps[k])
            msg = Imu(header=Header(**({"seq": k} if kind == "ros1" else {}),
                                    stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="base_link"),
                      orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=cov,
                      angular_velocity=Vector3(x=gyro[k, 0], y=gyro[k, 1], z=gyro[k, 2]),
                      angular_velocity_covariance=cov,
                      linear_acceleration=Vector3(x=acc[k, 0], y=acc[k, 1], z=acc[k, 2]),
                      linear_acceleration_covariance=cov)
            last = min(len(t) - 1, (k // recv_batch + 1) * recv_batch - 1)
            recv = t0_ns + t[last] * 1e9 + 1e6 + (k % recv_batch) * 1e5 if recv_batch > 1 else t0_ns + t[k] * 1e9 + 1e6
            for c in conns:
                writer.write(c, int(recv), serialize(msg, Imu.__msgtype__))
    return path


# ---------------------------------------------------------------- Betaflight blackbox ("Blackbox internals" doc)

def _uvb(v: int) -> bytes:
    """Unsigned variable-byte (7 bits per byte, low first) — field encoding 1."""
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        out.append(b | (0x80 if v else 0))
        if not v:
            return bytes(out)


def _svb(v: int) -> bytes:
    """Signed variable-byte (zig-zag, then unsigned) — field encoding 0."""
    return _uvb(((v << 1) ^ (v >> 31)) & 0xFFFFFFFF)


def write_blackbox(path: Path, *, fs=1000.0, seconds=2.0, erpm_hundreds=(100, 110, 120, 130), poles=14,
                   acc_1g=2048, debug_mode=0, skip=()) -> Path:
    """A Betaflight log of I-frames only (predictor 0, variable-byte encodings), in the flight controller's FLU
    frame: gyroADC [°/s] = the FRD signal of :func:`signal` turned to FLU (integer °/s), accSmooth in counts of
    ``acc_1g`` per g, eRPM[k] in hundreds of eRPM, rcCommand[3] = 1500 (half throttle). The frames numbered in
    ``skip`` are left out (an overloaded loop skipping frames)."""
    names = ["loopIteration", "time", "gyroADC[0]", "gyroADC[1]", "gyroADC[2]", "accSmooth[0]", "accSmooth[1]",
             "accSmooth[2]", "rcCommand[3]"] + [f"eRPM[{k}]" for k in range(len(erpm_hundreds))]
    signed = [0, 0, 1, 1, 1, 1, 1, 1, 0] + [0] * len(erpm_hundreds)
    enc = [1 if s == 0 else 0 for s in signed]
    head = ["Product:Blackbox flight data recorder by Nicholas Sherlock", "Data version:2", "I interval:1",
            "P interval:1/1", "P ratio:1", f"Field I name:{','.join(names)}",
            f"Field I signed:{','.join(map(str, signed))}", f"Field I predictor:{','.join('0' * len(names))}",
            f"Field I encoding:{','.join(map(str, enc))}", f"Field P predictor:{','.join('0' * len(names))}",
            f"Field P encoding:{','.join(map(str, enc))}", "Firmware type:Cleanflight",
            "Firmware revision:Betaflight 4.3.0 (test)", "gyro_scale:0x3f800000", f"acc_1G:{acc_1g}",
            f"motor_poles:{poles}", f"debug_mode:{debug_mode}", "looptime:125", "gyro_lowpass_hz:200"]
    out = bytearray("".join(f"H {h}\n" for h in head).encode())
    t = np.arange(int(seconds * fs)) / fs
    gyro, acc = signal(t, 0.0)
    flu = np.diag([1.0, -1.0, -1.0])
    g_deg = np.round(np.degrees(gyro @ flu.T)).astype(int)
    a_cnt = np.round(acc @ flu.T / G0 * acc_1g).astype(int)
    skip = set(int(k) for k in skip)
    for k in range(len(t)):
        if k in skip:
            continue
        vals = [k, 1_000_000 + int(round(t[k] * 1e6)), *g_deg[k], *a_cnt[k], 1500, *erpm_hundreds]
        out += b"I" + b"".join((_svb if s else _uvb)(int(v)) for v, s in zip(vals, signed))
    out += b"E\xffEnd of log\x00"
    path.write_bytes(bytes(out))
    return path
