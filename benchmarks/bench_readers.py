"""Load rate of the flight-log readers (samples/s) against the plain reader loop of each format's library, in one run.

Files are written first (tests/flightlog_writers.py, same signals as the tests): a ULog with the gyro/accel FIFO
at 1 kHz, a DataFlash log with IMU at 1 kHz, a ROS 1 bag at 400 Hz. For each, ``imuvib.io.load_log`` (the whole
log: stream choice, accelerometer and rpm/throttle on the IMU time base, validation) is timed against the plain
loop a user writes with the library:

* ULog — ``pyulog.ULog(path, topics)`` and the arrays of the FIFO topic (the parse alone: the peer is the floor);
* DataFlash — ``DFReader_binary`` + ``recv_match(type="IMU")`` in a loop, one Python object per record, values
  appended to lists (imuvib decodes the indexed records with numpy instead);
* ROS 1 — ``AnyReader.messages`` + ``deserialize`` per message, values appended to lists.

Then the blackbox decode rate (frames/s, every field of every I/P frame): imuvib's own decoder
(``imuvib.formats.blackbox_decode.parse``) against ``orangebox`` 0.4.0 (``Parser.load`` + ``frames()``, the GPL
decoder it replaces, installed in the dev environment as the test oracle), in the same run, on a written log
(I frames only) and on the real files of ``../shared/data/flightlogs/blackbox`` when present (``IMUVIB_SHARED``).

Run: ``.venv/bin/python benchmarks/bench_readers.py [seconds_of_log]`` (default 120).
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import flightlog_writers as fw  # noqa: E402
from _timing import best_of  # noqa: E402

from imuvib import io  # noqa: E402
from imuvib.formats import blackbox_decode  # noqa: E402

SHARED = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared"))


def _load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return io.load_log(path, **kw)


def peer_ulog(path):
    from pyulog import ULog

    u = ULog(str(path), ["sensor_gyro_fifo", "sensor_accel_fifo", "esc_status", "vehicle_thrust_setpoint"])
    d = u.get_dataset("sensor_gyro_fifo").data
    return int(np.sum(d["samples"]))


def peer_dataflash(path):
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(path))
    t, g, a = [], [], []
    while (m := r.recv_match(type="IMU")) is not None:
        t.append(m.TimeUS)
        g.append((m.GyrX, m.GyrY, m.GyrZ))
        a.append((m.AccX, m.AccY, m.AccZ))
    r.close()
    return len(t)


def peer_ros1(path):
    from rosbags.highlevel import AnyReader

    t, g, a = [], [], []
    with AnyReader([Path(path)]) as reader:
        for conn, _, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            t.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
            g.append((m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z))
            a.append((m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z))
    return len(t)


def peer_orangebox(path):
    from orangebox import Parser

    logging.getLogger("orangebox").setLevel(logging.ERROR)
    parser = Parser.load(str(path), 1)
    n = 0
    for k in range(1, parser.reader.log_count + 1):
        parser = Parser.load(str(path), k)
        n += sum(1 for _ in parser.frames())
    return n


def ours_blackbox(path):
    return sum(len(lg.frames) for lg in blackbox_decode.parse(path))


def bench_blackbox(paths):
    """Frames/s of imuvib's blackbox decoder and orangebox's, in this run, per file."""
    try:
        import orangebox  # noqa: F401  (the peer)
    except ImportError:
        print("blackbox decode: orangebox not installed, no comparison")
        return
    print(f"{'blackbox file':38s} {'frames':>9s} {'imuvib [frames/s]':>19s} {'orangebox [frames/s]':>23s} "
          f"{'ratio':>6s}")
    for name, path in paths:
        t_ours, n = best_of(lambda: ours_blackbox(path))
        t_peer, n_peer = best_of(lambda: peer_orangebox(path), repeat=2)
        print(f"{name:38s} {n:9d} {n / t_ours:19.3g} {n_peer / t_peer:23.3g} {(n / t_ours) / (n_peer / t_peer):6.2f}")


def main(seconds: float = 120.0):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cases = [
            ("PX4 ULog, sensor_gyro_fifo 1 kHz", fw.write_ulog(tmp / "b.ulg", seconds=seconds, fifo_fs=1000.0,
                                                                gap=None), {}, peer_ulog),
            ("ArduPilot DataFlash, IMU 1 kHz", fw.write_dataflash(tmp / "b.bin", imu_fs=1000.0, seconds=seconds,
                                                                  bursts=0), {"stream": "IMU[0]"}, peer_dataflash),
            ("ROS 1 bag, sensor_msgs/Imu 400 Hz", fw.write_ros(tmp / "b.bag", "ros1", fs=400.0, seconds=seconds),
             {}, peer_ros1),
        ]
        print(f"{'log':38s} {'samples':>9s} {'imuvib [samples/s]':>19s} {'plain loop [samples/s]':>23s} {'ratio':>6s}")
        for name, path, kw, peer in cases:
            t_ours, log = best_of(lambda: _load(path, **kw))
            t_peer, n_peer = best_of(lambda: peer(path))
            n = len(log)
            print(f"{name:38s} {n:9d} {n / t_ours:19.3g} {n_peer / t_peer:23.3g} {(n / t_ours) / (n_peer / t_peer):6.2f}")
        bb = [(f"written, I frames 1 kHz, {seconds:g} s", fw.write_blackbox(tmp / "b.bbl", seconds=seconds))]
        real = SHARED / "data" / "flightlogs" / "blackbox"
        bb += [(p.name, p) for p in sorted(real.glob("fcbb_*")) if p.suffix.lower() in (".bbl", ".bfl")]
        bench_blackbox(bb)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 120.0)
