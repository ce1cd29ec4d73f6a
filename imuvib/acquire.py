"""Record an ADIS16405 through its serial bridge into an imuvib acquisition log.

Command line (a contract)::

    python -m imuvib.acquire --port PORT [--baud 921600] [--rate HZ] [--filter-taps N]
                             [--duration S] --out FILE [--force]

``PORT`` is a device path (``/dev/ttyACM0``, ``COM3``) or any pyserial URL (``socket://host:port``, ``spy://...``).
On start the host stops a bridge that may still be streaming, asks for the bridge info, checks PRODUCT_ID
(0x4015; 0x4010, an ADIS16400, is accepted with a warning), writes SMPL_PRD (nearest rate to ``--rate``, default
819.2 Hz) and SENS_AVG (±300 °/s, ``--filter-taps`` taps per Bartlett stage, default 1 = no on-chip filtering) and
reads both back, reads DIAG_STAT (which clears it), then streams until ``--duration`` seconds have passed (default:
until Ctrl-C).

Output: ``FILE`` (CSV, see :func:`imuvib.formats.acquisition_csv.read_acquisition_csv`) written as it goes, flushed and fsync'd every
0.25 s, so Ctrl-C, a crash or a pulled cable leaves a valid log of every sample received; and ``FILE`` with suffix
``.json``: a summary (counts of lost frames, missed data-ready edges, stale samples, CRC errors, skipped bytes,
measured and nominal rate, device, settings), rewritten every 2 s and at the end. An existing output is refused unless
``--force``.

Exit codes: 0 done, 2 usage error or output exists, 3 port cannot be opened or failed, 4 device problem (silent
bridge, wrong PRODUCT_ID, register read-back mismatch, stream stalled), 130 / 143 interrupted by SIGINT / SIGTERM
(the log is complete up to that point).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from imuvib import __version__
from imuvib import adis16405 as adis
from imuvib import protocol as P

__all__ = ["EXIT_OK", "EXIT_USAGE", "EXIT_PORT", "EXIT_DEVICE", "FLUSH_INTERVAL", "SUMMARY_INTERVAL",
           "AcquisitionError", "summary_path", "open_port", "Bridge", "configure", "RateFit", "StreamTracker",
           "LogWriter", "ParquetLogWriter", "PARQUET_FLUSH_INTERVAL", "write_json_atomic", "record", "main"]

EXIT_OK, EXIT_USAGE, EXIT_PORT, EXIT_DEVICE = 0, 2, 3, 4
_M32 = (1 << 32) - 1
FLUSH_INTERVAL = 0.25  #: s between flush + fsync of the CSV
SUMMARY_INTERVAL = 2.0  #: s between rewrites of the JSON summary


class AcquisitionError(RuntimeError):
    """A failure with a message for the user and the process exit code to use."""

    def __init__(self, message: str, exit_code: int = EXIT_DEVICE):
        super().__init__(message)
        self.exit_code = exit_code


def summary_path(out) -> Path:
    """The JSON summary next to a log: same name, suffix ``.json``."""
    return Path(out).with_suffix(".json")


# ------------------------------------------------------------------------------------------------ port + bridge
def open_port(port: str, baud: int = 921600):
    """Open ``port`` (a device or pyserial URL) in raw 8N1 with a 50 ms read timeout; clear errors otherwise."""
    import serial

    try:
        return serial.serial_for_url(port, baudrate=baud, timeout=0.05, write_timeout=1.0, exclusive=True)
    except serial.SerialException as exc:
        err = getattr(exc, "errno", None)
        text = str(exc)
        if err == 2 or "No such file" in text:
            msg = f"serial port {port} does not exist (is the bridge plugged in? check `ls /dev/tty*`)"
        elif err == 13 or "Permission denied" in text:
            msg = (f"permission denied opening {port}: add your user to the 'dialout' (or 'uucp') group and log in "
                   "again")
        elif err in (11, 16) or "busy" in text.lower() or "lock" in text.lower():
            msg = f"serial port {port} is busy (opened by another program?): {text}"
        else:
            msg = f"cannot open serial port {port}: {text}"
        raise AcquisitionError(msg, EXIT_PORT) from None
    except (ValueError, OSError) as exc:
        raise AcquisitionError(f"cannot open serial port {port}: {exc}", EXIT_PORT) from None


class Bridge:
    """Host side of :mod:`imuvib.protocol` on an open pyserial port.

    :meth:`request` sends a command and waits for its reply (matched by seq); SAMPLE frames that arrive meanwhile are
    handed to ``on_samples`` (or discarded during configuration).
    """

    def __init__(self, ser, port: str = "?"):
        self.ser = ser
        self.port = port
        self.parser = P.Parser()
        self._seq = 0
        self.on_samples = None

    def send(self, type, payload: bytes = b"") -> int:
        self._seq = (self._seq + 1) & _M32
        self.ser.write(P.encode(type, self._seq, 0, 0, payload))
        self.ser.flush()
        return self._seq

    def read(self, size: int = 4096):
        """One read from the port → ``(samples, frames, t_host, nbytes)`` (``t_host``: ``time.monotonic()`` after it).

        Waits up to the port timeout (50 ms) for ``size`` bytes but returns whatever is waiting beyond that.
        """
        data = self.ser.read(max(self.ser.in_waiting, size))
        t = time.monotonic()
        samples, frames = self.parser.feed(data)
        return samples, frames, t, len(data)

    def request(self, type, payload: bytes = b"", *, reply=(P.T.ACK,), timeout: float = 0.5,
                retries: int = 3) -> P.Frame:
        name = P.T(type).name
        for _ in range(retries):
            seq = self.send(type, payload)
            t_end = time.monotonic() + timeout
            while time.monotonic() < t_end:
                samples, frames, t, _ = self.read(1)  # return as soon as anything arrives
                if len(samples) and self.on_samples is not None:
                    self.on_samples(samples, t)
                for fr in frames:
                    if fr.seq != seq:
                        continue
                    if fr.type in reply:
                        return fr
                    if fr.type == P.T.ACK:
                        cmd, status = fr.ack()
                        raise AcquisitionError(f"bridge on {self.port} refused {name} "
                                               f"(status {P.Status(status).name if status < 4 else status})")
        raise AcquisitionError(
            f"no reply from the bridge on {self.port} to {name} after {retries} tries ({retries * timeout:g} s): "
            "is the bridge powered and running the imuvib bridge firmware, at the right baud rate?", EXIT_DEVICE)

    def read_reg(self, name: str) -> int:
        addr = adis.REGISTERS[name]
        fr = self.request(P.T.READ_REG, bytes([addr]), reply=(P.T.REG_VALUE,))
        a, value = fr.reg_value()
        if a != addr:
            raise AcquisitionError(f"bridge answered register 0x{a:02X} when asked for {name} (0x{addr:02X})")
        return value

    def write_reg(self, name: str, value: int):
        fr = self.request(P.T.WRITE_REG, P.reg_payload(adis.REGISTERS[name], value))
        cmd, status = fr.ack()
        if status != P.Status.OK:
            raise AcquisitionError(f"bridge refused to write {name} = 0x{value:04X} (status {status})")

    def info(self) -> dict:
        return self.request(P.T.GET_INFO, reply=(P.T.INFO,)).info()


def configure(bridge: Bridge, smpl_prd: int, sens_avg: int, warn=print) -> dict:
    """Stop streaming, check PRODUCT_ID, write and read back SMPL_PRD and SENS_AVG, clear DIAG_STAT.

    Returns the device description for the log header. Raises :class:`AcquisitionError` on a silent bridge, a wrong
    PRODUCT_ID or a read-back mismatch.
    """
    bridge.on_samples = None
    bridge.request(P.T.STOP)  # in case a previous session left it streaming
    bridge.ser.reset_input_buffer()
    bridge.parser = P.Parser()
    info = bridge.info()
    pid = bridge.read_reg("PRODUCT_ID")
    if pid in (0x0000, 0xFFFF):
        raise AcquisitionError(f"PRODUCT_ID reads 0x{pid:04X}: no sensor answers on the bridge's SPI bus "
                               "(check sensor power and the SPI wiring; MISO floating?)")
    if pid == adis.PRODUCT_ID_ADIS16400:
        warn("warning: PRODUCT_ID 0x4010 is an ADIS16400 (no magnetometer); continuing")
    elif pid != adis.PRODUCT_ID:
        raise AcquisitionError(f"wrong PRODUCT_ID 0x{pid:04X} (expected 0x{adis.PRODUCT_ID:04X} for an ADIS16405): "
                               "wrong sensor or SPI errors")
    for name, value in (("SMPL_PRD", smpl_prd), ("SENS_AVG", sens_avg)):
        bridge.write_reg(name, value)
        back = bridge.read_reg(name)
        if back != value:
            raise AcquisitionError(f"{name} read back as 0x{back:04X} after writing 0x{value:04X}")
    diag = bridge.read_reg("DIAG_STAT")
    if diag:
        warn(f"warning: DIAG_STAT was 0x{diag:04X} at start ({', '.join(adis.decode_diag_stat(diag))}); cleared")
    return {"product_id": f"0x{pid:04X}", "firmware": info["firmware"], "timer_hz": info["timer_hz"],
            "spi_hz": info["spi_hz"], "diag_stat_at_start": f"0x{diag:04X}"}


# ------------------------------------------------------------------------------------------------ stream checks
class RateFit:
    """Online least-squares fit of time [s] against sample index; pooled within segments (bridge restarts)."""

    def __init__(self):
        self._pool_xx = self._pool_xy = 0.0
        self._reset()

    def _reset(self):
        self.n, self.mx, self.my, self.cxx, self.cxy = 0, 0.0, 0.0, 0.0, 0.0

    def update(self, x, y):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        nb = len(x)
        if nb == 0:
            return
        mxb, myb = x.mean(), y.mean()
        xc = x - mxb
        cxx_b, cxy_b = float(xc @ xc), float(xc @ (y - myb))
        n = self.n + nb
        dx, dy = mxb - self.mx, myb - self.my
        f = self.n * nb / n
        self.cxx += cxx_b + dx * dx * f
        self.cxy += cxy_b + dx * dy * f
        self.mx += dx * nb / n
        self.my += dy * nb / n
        self.n = n

    def new_segment(self):
        self._pool_xx += self.cxx
        self._pool_xy += self.cxy
        self._reset()

    @property
    def fs(self) -> float:
        """1 / slope [Hz] (NaN with fewer than 2 samples)."""
        xy = self._pool_xy + self.cxy
        return (self._pool_xx + self.cxx) / xy if xy > 0 else float("nan")


class StreamTracker:
    """Checks a stream of SAMPLE records: sequence gaps, missed data-ready edges, stale samples, timestamp unwrap.

    :meth:`update` returns the rows to write (duplicates and samples with a non-increasing time removed) with
    ``t_dev_us``: bridge timestamps unwrapped across the 32-bit wrap (71.6 min at 1 MHz), 0 at the first sample.
    Counts: ``samples``, ``lost_frames`` (sequence gaps: link loss, bridge TX overflow), ``missed_drdy`` (data-ready
    edges the bridge missed), ``stale`` (ND clear), ``error_flag`` (EA set), ``duplicates``, ``bad_time``,
    ``restarts`` (sequence went backwards: the bridge restarted; a new segment starts, its time offset taken from the
    host clock).
    """

    def __init__(self, timer_hz: int = 1_000_000):
        self.us_per_tick = 1e6 / timer_hz
        self.last_seq = -1  # START resets seq and drdy to 0: frame 0 is expected first
        self.last_drdy = -1
        self.last_t = None  # raw ticks of the last accepted sample
        self.t_dev = 0  # unwrapped ticks of the last accepted sample
        self.x = -1  # unwrapped data-ready index of the last accepted sample
        self.last_host = None
        self.first_seq = self.final_seq = None
        self.fit = RateFit()
        for k in ("samples", "lost_frames", "missed_drdy", "stale", "error_flag", "duplicates", "bad_time",
                  "restarts", "flags_seen"):
            setattr(self, k, 0)

    def counts(self) -> dict:
        return {k: int(getattr(self, k)) for k in ("samples", "lost_frames", "missed_drdy", "stale", "error_flag",
                                                    "duplicates", "bad_time", "restarts", "flags_seen")}

    def update(self, s: np.ndarray, t_host: float):
        """Check records ``s`` (:data:`imuvib.protocol.SAMPLE_DTYPE`) received at host time ``t_host`` [s].

        Returns ``(rows, t_dev_ticks)``: the accepted records and their unwrapped times [timer ticks].
        """
        if len(s) == 0:
            return s, np.zeros(0, np.int64)
        seq = s["seq"].astype(np.int64)
        drdy = s["drdy"].astype(np.int64)
        t = s["t_us"].astype(np.int64)
        dseq = (seq - np.concatenate([[self.last_seq], seq[:-1]])) & _M32
        ddr = (drdy - np.concatenate([[self.last_drdy], drdy[:-1]])) & _M32
        if self.last_t is None:
            dt = np.concatenate([[0], (t[1:] - t[:-1]) & _M32])
            first = True
        else:
            dt = (t - np.concatenate([[self.last_t], t[:-1]])) & _M32
            first = False
        half = 1 << 31
        fast = ((dseq > 0) & (dseq < half) & (ddr >= dseq) & (ddr < half) & (dt < half)).all() and \
            (dt[1:] > 0).all() and (first or dt[0] > 0)
        if fast:
            keep = np.ones(len(s), bool)
            t_dev = self.t_dev + np.cumsum(dt)
            x = self.x + np.cumsum(ddr)
            self.lost_frames += int((dseq - 1).sum())
            self.missed_drdy += int((ddr - dseq).sum())
        else:
            keep, t_dev, x = self._slow(seq, drdy, t, t_host)
        rows = s[keep]
        t_dev = t_dev[keep]
        x = x[keep]
        if len(rows):
            if self.first_seq is None:
                self.first_seq = int(rows["seq"][0])
            self.final_seq = int(rows["seq"][-1])
            self.last_seq, self.last_drdy, self.last_t = int(seq[-1]), int(drdy[-1]), int(rows["t_us"][-1])
            self.t_dev, self.x = int(t_dev[-1]), int(x[-1])
            self.fit.update(x, t_dev * (self.us_per_tick * 1e-6))
            nd, ea = adis.burst_flags(rows["words"])
            self.stale += int((~nd).sum())
            self.error_flag += int(ea.sum())
            self.flags_seen |= int(np.bitwise_or.reduce(rows["flags"]))
            self.samples += len(rows)
        self.last_host = t_host
        return rows, t_dev

    def _slow(self, seq, drdy, t, t_host):
        n = len(seq)
        keep = np.zeros(n, bool)
        t_dev = np.zeros(n, np.int64)
        x = np.zeros(n, np.int64)
        ls, ld, lt, td, lx = self.last_seq, self.last_drdy, self.last_t, self.t_dev, self.x
        half = 1 << 31
        for i in range(n):
            d = (int(seq[i]) - ls) & _M32
            dd = (int(drdy[i]) - ld) & _M32
            if d == 0:
                self.duplicates += 1
                continue
            if d >= half or dd >= half:  # sequence went backwards: bridge restarted
                self.restarts += 1
                self.fit.new_segment()
                gap = (t_host - self.last_host) if self.last_host is not None else 0.0
                td += max(1, int(round(gap * 1e6 / self.us_per_tick)))
                lx += 1
            else:
                self.lost_frames += d - 1
                self.missed_drdy += max(dd - d, 0)
                if lt is None:
                    dt = 0
                else:
                    dt = (int(t[i]) - lt) & _M32
                    if dt == 0 or dt >= half:
                        self.bad_time += 1
                        ls, ld = int(seq[i]), int(drdy[i])
                        continue
                td += dt
                lx += dd
            ls, ld, lt = int(seq[i]), int(drdy[i]), int(t[i])
            keep[i], t_dev[i], x[i] = True, td, lx
        return keep, t_dev, x


# ------------------------------------------------------------------------------------------------ output
class LogWriter:
    """CSV log (header with metadata, one row per sample), flushed and fsync'd every :data:`FLUSH_INTERVAL`."""

    def __init__(self, path, meta: dict, force: bool = False, us_per_tick: float = 1.0):
        self.path = Path(path)
        self.us_per_tick = us_per_tick
        self.f = open(self.path, "w" if force else "x", newline="", encoding="utf-8")
        self.f.write(f"{adis.LOG_MAGIC} v{adis.LOG_VERSION}\n")
        self.f.write("# meta: " + json.dumps(meta) + "\n")
        self.f.write(",".join(adis.LOG_COLUMNS) + "\n")
        self.rows = 0
        self.flush()

    def write(self, rows: np.ndarray, t_dev_ticks: np.ndarray, t_host: float):
        if len(rows) == 0:
            return
        counts = adis.burst_counts(rows["words"])
        nd, ea = adis.burst_flags(rows["words"])
        t_dev = t_dev_ticks if self.us_per_tick == 1.0 else np.rint(t_dev_ticks * self.us_per_tick)
        left = np.column_stack([rows["seq"], rows["drdy"], rows["t_us"], t_dev]).astype(np.int64).tolist()
        right = np.column_stack([counts, nd, ea, rows["flags"]]).astype(np.int64).tolist()
        th = f"{t_host:.4f}"
        self.f.write("".join(f"{a},{b},{c},{d},{th},{','.join(map(str, r))}\n" for (a, b, c, d), r in zip(left, right)))
        self.rows += len(rows)

    def flush(self):
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self):
        if not self.f.closed:
            self.flush()
            self.f.close()


#: Seconds between the appends of a Parquet log (one Arrow record batch each, a row group of the Parquet file it
#: becomes; a crash loses at most this much).
PARQUET_FLUSH_INTERVAL = 5.0


class ParquetLogWriter:
    """Parquet log (:mod:`imuvib.formats.parquet`, SI units, the stale samples left out as the CSV reader does),
    one batch appended every :data:`PARQUET_FLUSH_INTERVAL` s to the recording's Arrow IPC stream (readable
    after each append; converted to Parquet on close, or on its first reading after a crash).

    Same calls as :class:`LogWriter`; ``tracker`` gives the measured rate and the counts for the final attrs.
    """

    NAMES = [f"{s}_{a}" for s in ("gyro", "acc", "mag") for a in "xyz"] + ["temp"]

    def __init__(self, path, meta: dict, force: bool = False, us_per_tick: float = 1.0, tracker=None):
        from .formats.parquet import Appender

        self.path = Path(path)
        if self.path.exists() and not force:
            raise FileExistsError(f"{self.path} exists")
        self.meta, self.us_per_tick, self.tracker = meta, us_per_tick, tracker
        self.rows = self.kept = self.stale = 0
        self._t0 = None
        self._buf: list[tuple[np.ndarray, np.ndarray]] = []
        self._last = time.monotonic()
        self._app = Appender(self.path, self.NAMES, self._attrs())

    def _attrs(self) -> dict:
        m = self.meta
        fs_nom = float(m.get("fs_nominal", float("nan")))
        fs = self.tracker.fit.fs if self.tracker is not None else float("nan")
        c = self.tracker.counts() if self.tracker is not None else {}
        return {"fs": fs if np.isfinite(fs) else fs_nom, "fs_nominal": fs_nom, "sensor": "ADIS16405",
                "source": str(self.path),
                "description": (f"ADIS16405 serial acquisition ({m.get('port', '?')}, started "
                                f"{m.get('start_utc', '?')}, SMPL_PRD {m.get('smpl_prd', '?')}, "
                                f"SENS_AVG {m.get('sens_avg', '?')})"),
                "n_samples": self.kept, "n_lost": c.get("lost_frames", 0), "n_missed_drdy": c.get("missed_drdy", 0),
                "n_stale": self.stale, "mounting": np.eye(3).tolist(), "meta": m}

    def write(self, rows: np.ndarray, t_dev_ticks: np.ndarray, t_host: float):
        if len(rows) == 0:
            return
        counts = adis.burst_counts(rows["words"])
        nd, _ = adis.burst_flags(rows["words"])
        t_dev = np.asarray(t_dev_ticks, dtype=float)
        t_dev = t_dev if self.us_per_tick == 1.0 else np.rint(t_dev * self.us_per_tick)
        if self._t0 is None:
            self._t0 = t_dev[0]
        keep = np.asarray(nd, bool)
        si = adis.counts_to_si(counts[keep], gyro_lsb=float(self.meta.get("gyro_lsb", adis.GYRO_LSB)))
        self._buf.append(((t_dev[keep] - self._t0) * 1e-6, np.column_stack([si[k] for k in self.NAMES])))
        self.rows += len(rows)
        self.kept += int(keep.sum())
        self.stale += int((~keep).sum())

    def _append(self):
        if self._buf:
            t = np.concatenate([b[0] for b in self._buf])
            v = np.vstack([b[1] for b in self._buf])
            self._buf = []
            self._app.append(t, v, self._attrs())  # a crash keeps the rate measured so far
        self._last = time.monotonic()

    def flush(self):
        if time.monotonic() - self._last >= PARQUET_FLUSH_INTERVAL:
            self._append()

    def close(self):
        self._append()
        self._app.close(self._attrs())


def write_json_atomic(path, obj):
    tmp = Path(f"{path}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(obj, f, indent=2)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


# ------------------------------------------------------------------------------------------------ recording
def _check_outputs(out, force: bool) -> tuple[Path, Path]:
    """The log path and its summary's; refuses a ``.json`` log name and, without ``force``, existing files."""
    out = Path(out)
    jpath = summary_path(out)
    if out.suffix.lower() == ".json":
        raise AcquisitionError(f"--out {out} must not end in .json (the summary is written next to it)", EXIT_USAGE)
    if not force:
        for p in (out, jpath):
            if p.exists():
                raise AcquisitionError(f"{p} exists; use --force to overwrite it", EXIT_USAGE)
    return out, jpath


def _register_settings(rate: float, filter_taps: int, duration, err) -> tuple[int, float, int]:
    """``(SMPL_PRD, nominal rate [Hz], SENS_AVG)`` for the requested rate and filter; usage errors raised."""
    try:
        smpl_prd, fs_nominal = adis.smpl_prd_for_rate(rate)
        sens = adis.sens_avg(filter_taps)
    except ValueError as exc:
        raise AcquisitionError(str(exc), EXIT_USAGE) from None
    if duration is not None and not duration > 0:
        raise AcquisitionError(f"--duration must be positive, got {duration}", EXIT_USAGE)
    if abs(fs_nominal - rate) > 1e-3 * rate:
        print(f"note: {rate:g} Hz is not an ADIS16405 rate; using {fs_nominal:.4f} Hz (SMPL_PRD 0x{smpl_prd:02X})",
              file=err)
    return smpl_prd, fs_nominal, sens


def _log_meta(port: str, baud: int, device: dict, settings: dict, gyro_range_dps: int) -> dict:
    """The ``# meta:`` header of an acquisition log: where, when, the device, the settings and the scale factors."""
    start_utc = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")
    return {"format": adis.LOG_VERSION, "port": port, "baud": baud, "start_utc": start_utc, **device, **settings,
            "gyro_lsb": adis.gyro_lsb(gyro_range_dps), "acc_lsb": adis.ACC_LSB, "mag_lsb": adis.MAG_LSB,
            "temp_lsb": adis.TEMP_LSB, "temp_offset": adis.TEMP_OFFSET, "supply_lsb": adis.SUPPLY_LSB,
            "aux_lsb": adis.AUX_LSB,
            "units": {"counts": "raw register counts (sign-extended)", "gyro_lsb": "rad/s", "acc_lsb": "m/s^2",
                      "mag_lsb": "uT", "temp": "degC = temp_offset + temp_lsb * TEMP_OUT",
                      "t_dev_us": "bridge data-ready time, unwrapped, us", "t_host_s": "host monotonic, s"},
            "mounting": "identity: sensor axes = body axes (x forward, y right, z down)",
            "imuvib": __version__}


class _Session:
    """One recording: the bridge, the stream tracker, the log writer, and what the summary reports."""

    def __init__(self, bridge: Bridge, out: Path, jpath: Path, meta: dict, device: dict, settings: dict,
                 force: bool, err, warnings: list, fmt: str = "csv"):
        self.bridge, self.out, self.jpath, self.meta = bridge, out, jpath, meta
        self.device, self.settings, self.err, self.warnings = device, settings, err, warnings
        self.tty = hasattr(err, "isatty") and err.isatty()
        self.tracker = StreamTracker(device["timer_hz"])
        if fmt == "parquet":
            self.writer = ParquetLogWriter(out, meta, force=force, us_per_tick=self.tracker.us_per_tick,
                                           tracker=self.tracker)
        else:
            self.writer = LogWriter(out, meta, force=force, us_per_tick=self.tracker.us_per_tick)
        self.status, self.t0, self.summary = "complete", None, {}
        self.temp = float("nan")
        self._prog_prev = (0, 0.0)

    def warn(self, msg: str) -> None:
        self.warnings.append(msg)
        print(msg, file=self.err)

    def take(self, samples, t_host: float) -> None:
        """Track and write the samples received at host time ``t_host`` [s, monotonic]."""
        rows, t_dev = self.tracker.update(samples, t_host - self.t0)
        if len(rows):
            self.writer.write(rows, t_dev, t_host - self.t0)
            self.temp = adis.TEMP_OFFSET + adis.TEMP_LSB * float(adis.burst_counts(rows["words"][-1])[10])

    def write_summary(self, final: bool = False) -> dict:
        tr, pc = self.tracker, self.bridge.parser.counts()
        c = tr.counts()
        fs, fs_nominal = tr.fit.fs, self.settings["fs_nominal"]
        span = tr.t_dev * tr.us_per_tick * 1e-6
        self.summary.update({
            "log": str(self.out), "status": self.status if final else "recording", "port": self.meta["port"],
            "baud": self.meta["baud"], "start_utc": self.meta["start_utc"],
            "duration_s": (time.monotonic() - self.t0) if self.t0 else 0.0, "device": self.device,
            "settings": self.settings, "samples": c["samples"], "rows_written": self.writer.rows,
            "lost_frames": c["lost_frames"], "missed_drdy": c["missed_drdy"], "stale": c["stale"],
            "error_flag": c["error_flag"], "duplicates": c["duplicates"], "bad_time": c["bad_time"],
            "restarts": c["restarts"], "bridge_flags_seen": c["flags_seen"],
            "crc_errors": pc["crc_errors"], "bad_headers": pc["bad_headers"],
            "skipped_bytes": pc["skipped_bytes"], "bytes_received": pc["bytes_in"],
            "first_seq": tr.first_seq, "last_seq": tr.final_seq, "last_drdy": tr.last_drdy if tr.samples else None,
            "fs_measured": fs if np.isfinite(fs) else None, "fs_nominal": fs_nominal,
            "fs_mean": (tr.x / span) if span > 0 else None,
            "clock_error_ppm": (fs / fs_nominal - 1) * 1e6 if np.isfinite(fs) else None,
            "warnings": self.warnings,
        })
        write_json_atomic(self.jpath, self.summary)
        return self.summary

    def print_progress(self, now: float) -> None:
        tr, parser = self.tracker, self.bridge.parser
        n, te = tr.x, tr.t_dev * tr.us_per_tick * 1e-6
        fs_win = (n - self._prog_prev[0]) / (te - self._prog_prev[1]) if te > self._prog_prev[1] else float("nan")
        self._prog_prev = (n, te)
        lost = tr.lost_frames + tr.missed_drdy
        pct = 100.0 * lost / max(1, lost + tr.samples)
        line = (f"{now - self.t0:7.1f} s  {tr.samples:9d} samples  {fs_win:8.2f} Hz  lost {lost} ({pct:.2f} %)  "
                f"crc {parser.crc_errors}  skipped {parser.skipped_bytes} B  {self.temp:.1f} °C")
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=self.err, flush=True)

    def stream(self, stop: threading.Event, duration, stall_timeout: float) -> None:
        """START, then read, write, flush and report until ``duration``, ``stop`` or a stall."""
        self.write_summary()
        self.t0 = time.monotonic()
        self.bridge.on_samples = self.take  # samples that arrive while waiting for a reply (START, STOP)
        self.bridge.request(P.T.START)
        last_data = last_flush = last_summary = last_progress = time.monotonic()
        progress_every = 0.5 if self.tty else 10.0
        while True:
            now = time.monotonic()
            if stop.is_set():
                self.status = "interrupted"
                return
            if duration is not None and now - self.t0 >= duration:
                return
            if now - last_data > stall_timeout:
                self.status = "stalled"
                self.warn(f"error: no sample from {self.meta['port']} for {stall_timeout:g} s; stopping (log kept)")
                return
            samples, _, t_host, nbytes = self.bridge.read()
            if nbytes:
                last_data = t_host
            self.take(samples, t_host)
            now = time.monotonic()
            if now - last_flush >= FLUSH_INTERVAL:
                self.writer.flush()
                last_flush = now
            if now - last_summary >= SUMMARY_INTERVAL:
                self.write_summary()
                last_summary = now
            if now - last_progress >= progress_every:
                self.print_progress(now)
                last_progress = now

    def finish(self, port_ok: bool) -> dict:
        """STOP the stream (keeping samples still in flight), close the log, write the final summary."""
        import serial

        if port_ok and self.t0 is not None:
            try:
                self.bridge.request(P.T.STOP, timeout=0.5, retries=2)
            except (AcquisitionError, serial.SerialException, OSError) as exc:
                self.warn(f"warning: could not stop the stream cleanly: {exc}")
        self.writer.close()
        if self.tty:
            print(file=self.err)
        fs, fs_nominal = self.tracker.fit.fs, self.settings["fs_nominal"]
        if np.isfinite(fs) and abs(fs / fs_nominal - 1) > 0.05:
            self.warn(f"warning: measured rate {fs:.3f} Hz differs from nominal {fs_nominal:.3f} Hz by "
                      f"{100 * (fs / fs_nominal - 1):+.1f} % (the ADIS16405 clock is specified ±3 %)")
        s = self.write_summary(final=True)
        fs_txt = f"{s['fs_measured']:.4f}" if s["fs_measured"] else "?"
        print(f"{self.status}: {s['samples']} samples in {self.out} ({fs_txt} Hz measured, {fs_nominal:.4f} nominal; "
              f"lost {s['lost_frames']}, missed data-ready {s['missed_drdy']}, stale {s['stale']}, "
              f"CRC errors {s['crc_errors']}, skipped {s['skipped_bytes']} B); summary {self.jpath}", file=self.err)
        return s


def record(port: str, out, *, baud: int = 921600, rate: float = adis.FS_MAX, filter_taps: int = 1,
           duration: float | None = None, force: bool = False, stop: threading.Event | None = None,
           progress=None, stall_timeout: float = 2.0, format: str | None = None) -> dict:
    """Configure the sensor, stream into ``out`` (CSV) and its JSON summary; return the summary dict.

    Parameters
    ----------
    port : str
        Serial device or pyserial URL.
    out : str or Path
        CSV log to write; the summary goes to :func:`summary_path` ``(out)``.
    baud : int
        Baud rate (ignored by USB CDC and pseudo-terminals).
    rate : float
        Requested sample rate [Hz]; the nearest SMPL_PRD rate is used (``fs_nominal``).
    filter_taps : int
        Taps per stage of the on-chip Bartlett filter (power of two, 1–64; 1 = none).
    duration : float, optional
        Seconds to stream (host clock); None: until ``stop`` is set or Ctrl-C.
    force : bool
        Overwrite an existing log and summary.
    stop : threading.Event, optional
        Set it (e.g. from a signal handler) to end the recording cleanly.
    progress : file-like, optional
        Where to print progress (default ``sys.stderr``; a status line every 0.5 s on a terminal, every 10 s
        otherwise).
    stall_timeout : float
        Seconds without any sample after which the stream counts as stalled.
    format : {"csv", "parquet"}, optional
        Log format (default: ``parquet`` for a ``.parquet`` path, else the acquisition CSV). Parquet writes the
        SI log directly (for long recordings): an Arrow IPC stream while recording, a batch every
        :data:`PARQUET_FLUSH_INTERVAL` s, converted to Parquet when the recording ends.

    Returns
    -------
    dict
        The summary, as written to the JSON file beside the log.

    Raises
    ------
    AcquisitionError
        With ``exit_code``: usage (output exists, bad settings), port, device (silent, wrong PRODUCT_ID, read-back
        mismatch). A stall, a port failure or ``stop`` during streaming end the recording normally (the summary's
        ``status`` says why) and leave a valid log.
    """
    err = progress if progress is not None else sys.stderr
    stop = stop if stop is not None else threading.Event()
    out, jpath = _check_outputs(out, force)
    fmt = format or ("parquet" if out.suffix.lower() == ".parquet" else "csv")
    if fmt not in ("csv", "parquet"):
        raise AcquisitionError(f"--format {fmt!r}: expected csv or parquet", EXIT_USAGE)
    smpl_prd, fs_nominal, sens = _register_settings(rate, filter_taps, duration, err)
    warnings: list[str] = []

    def warn(msg):
        warnings.append(msg)
        print(msg, file=err)

    ser = open_port(port, baud)
    import serial

    try:
        bridge = Bridge(ser, port)
        try:
            device = configure(bridge, smpl_prd, sens, warn=warn)
        except serial.SerialException as exc:
            raise AcquisitionError(f"serial port {port} failed during configuration: {exc}", EXIT_PORT) from None
        g_range, taps = adis.decode_sens_avg(sens)
        settings = {"smpl_prd": f"0x{smpl_prd:02X}", "sens_avg": f"0x{sens:04X}", "filter_taps": taps,
                    "gyro_range_dps": g_range, "fs_nominal": fs_nominal, "rate_requested": rate,
                    "filter_cutoff_hz": adis.filter_cutoff(taps, fs_nominal)}
        session = _Session(bridge, out, jpath, _log_meta(port, baud, device, settings, g_range), device, settings,
                           force, err, warnings, fmt)
        port_ok = True
        try:
            session.stream(stop, duration, stall_timeout)
        except serial.SerialException as exc:
            session.status = f"port error: {exc}"
            port_ok = False
            session.warn(f"error: serial port {port} failed: {exc} (log kept)")
        finally:
            session.finish(port_ok)
        return session.summary
    finally:
        ser.close()


# ------------------------------------------------------------------------------------------------ CLI
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m imuvib.acquire",
                                 description="Record an ADIS16405 through its serial bridge into an imuvib log.")
    ap.add_argument("--port", required=True, help="serial device or pyserial URL")
    ap.add_argument("--baud", type=int, default=921600, help="baud rate (default 921600)")
    ap.add_argument("--rate", type=float, default=adis.FS_MAX, metavar="HZ",
                    help="sample rate; the nearest SMPL_PRD rate is used (default 819.2)")
    ap.add_argument("--filter-taps", type=int, default=1, metavar="N",
                    help="taps per on-chip Bartlett stage, power of two 1-64 (default 1: no filtering)")
    ap.add_argument("--duration", type=float, default=None, metavar="S", help="seconds to record (default: Ctrl-C)")
    ap.add_argument("--out", required=True, metavar="FILE", help="CSV log to write (summary: FILE with .json)")
    ap.add_argument("--force", action="store_true", help="overwrite an existing log")
    ap.add_argument("--format", choices=("csv", "parquet"), default=None,
                    help="log format (default: parquet for a .parquet FILE, else csv)")
    a = ap.parse_args(argv)

    stop = threading.Event()
    got = []

    def handler(signum, frame):
        got.append(signum)
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        record(a.port, a.out, baud=a.baud, rate=a.rate, filter_taps=a.filter_taps, duration=a.duration,
               force=a.force, stop=stop, format=a.format)
    except AcquisitionError as exc:
        print(f"imuvib.acquire: error: {exc}", file=sys.stderr)
        return exc.exit_code
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    summary = json.loads(summary_path(a.out).read_text())
    if got:
        return 128 + got[0]
    if summary["status"] == "stalled":
        return EXIT_DEVICE
    if summary["status"].startswith("port error"):
        return EXIT_PORT
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
