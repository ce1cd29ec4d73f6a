"""Throughput of the bridge-frame parser (imuvib.protocol.Parser) against named peers, in one run.

Requirement (issue 7): at least 100 000 frames/s (the sensor's maximum is 819.2 frames/s).

Peers:
* a naive per-byte state-machine parser in pure Python (same checks: sync, header, CRC, resync);
* ``struct.iter_unpack`` over clean, aligned data with a CRC per frame (no resynchronisation possible: the upper
  bound of a per-frame Python loop that does the same checks);
* ``struct.iter_unpack`` alone (no CRC, no checks).

Run: ``.venv/bin/python benchmarks/bench_parser.py [n_frames]``.
"""

from __future__ import annotations

import binascii
import struct
import sys
import time

import numpy as np

from imuvib import protocol as P


def make_stream(n, faults=0.0, seed=0):
    rng = np.random.default_rng(seed)
    seq = np.arange(n)
    data = bytearray(P.encode_samples(seq, 1221 * seq, seq, rng.integers(0, 65536, (n, 12))))
    if faults:
        for j in np.flatnonzero(rng.random(n) < faults):  # corrupt
            data[j * P.SAMPLE_SIZE + int(rng.integers(0, P.SAMPLE_SIZE))] ^= 0x04
        pieces, last = [], 0
        for j in np.flatnonzero(rng.random(n) < faults):  # garbage
            pieces += [data[last:j * P.SAMPLE_SIZE], rng.integers(0, 256, 32, dtype=np.uint8).tobytes()]
            last = j * P.SAMPLE_SIZE
        data = b"".join(pieces + [data[last:]])
    return bytes(data)


class NaiveParser:
    """Per-byte state machine: the textbook way (hunt sync, collect header, collect payload, check CRC)."""

    def __init__(self):
        self.state, self.frame, self.need, self.out = 0, bytearray(), 0, []

    def feed(self, data):
        for b in data:
            if self.state == 0:  # hunting A5
                if b == 0xA5:
                    self.frame = bytearray([b])
                    self.state = 1
            elif self.state == 1:  # expecting 5A
                if b == 0x5A:
                    self.frame.append(b)
                    self.state = 2
                else:
                    self.state = 1 if b == 0xA5 else 0
            else:
                self.frame.append(b)
                if len(self.frame) == 5:
                    n = P.PAYLOAD_LEN.get(self.frame[3])
                    if self.frame[2] != 1 or n != self.frame[4]:
                        self._resync()
                        continue
                    self.need = P.OVERHEAD + n
                elif len(self.frame) > 5 and len(self.frame) == self.need:
                    f = self.frame
                    if binascii.crc_hqx(bytes(f[2:-2]), 0xFFFF) == f[-2] | (f[-1] << 8):
                        self.out.append(struct.unpack_from("<IIHI12H", f, 5))
                        self.state = 0
                    else:
                        self._resync()

    def _resync(self):  # slide one byte: re-feed everything after the first byte
        rest = bytes(self.frame[1:])
        self.state, self.frame = 0, bytearray()
        self.feed(rest)


def rate(fn, n_frames, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        got = fn()
        best = min(best, time.perf_counter() - t)
    return n_frames / best, best, got


def main(n=100_000):
    clean = make_stream(n)
    faulty = make_stream(n, faults=0.01, seed=1)

    def imuvib_whole():
        return len(P.Parser().feed(clean)[0])

    def imuvib_chunks():  # as the acquisition reads: 4096-byte chunks
        p = P.Parser()
        return sum(len(p.feed(clean[i:i + 4096])[0]) for i in range(0, len(clean), 4096))

    def imuvib_faulty():
        p = P.Parser()
        return sum(len(p.feed(faulty[i:i + 4096])[0]) for i in range(0, len(faulty), 4096))

    hdr = struct.Struct("<2sBBBIIHI12HH")
    crc = binascii.crc_hqx

    def iter_unpack_crc():
        k = 0
        mv = memoryview(clean)
        for i, rec in enumerate(hdr.iter_unpack(clean)):
            o = i * P.SAMPLE_SIZE
            if rec[0] == P.SYNC and crc(mv[o + 2:o + 43], 0xFFFF) == rec[-1]:
                k += 1
        return k

    def iter_unpack_only():
        return sum(1 for _ in hdr.iter_unpack(clean))

    def pipeline():  # what the acquisition does per read: parse, check the stream, write CSV rows
        import os
        import tempfile

        from imuvib import acquire as A

        with tempfile.TemporaryDirectory() as d:
            p, tr = P.Parser(), A.StreamTracker()
            w = A.LogWriter(os.path.join(d, "bench.csv"), {})
            for i in range(0, len(clean), 4096):
                rows, td = tr.update(p.feed(clean[i:i + 4096])[0], 0.0)
                w.write(rows, td, 0.0)
            w.close()
        return tr.samples

    n_naive = min(n, 20_000)
    naive_data = clean[:n_naive * P.SAMPLE_SIZE]

    def naive():
        p = NaiveParser()
        p.feed(naive_data)
        return len(p.out)

    rows = [("imuvib Parser, one 4.5 MB buffer", *rate(imuvib_whole, n)),
            ("imuvib Parser, 4096-byte chunks", *rate(imuvib_chunks, n)),
            ("imuvib Parser, 4096-byte chunks, 1 % corrupt + 1 % garbage", *rate(imuvib_faulty, n)),
            ("peer: naive per-byte Python parser", *rate(naive, n_naive, repeat=1)),
            ("(not a peer) parse + stream checks + CSV writing", *rate(pipeline, n, repeat=1)),
            ("peer: struct.iter_unpack + CRC per frame (clean only)", *rate(iter_unpack_crc, n)),
            ("peer: struct.iter_unpack, no checks (clean only)", *rate(iter_unpack_only, n))]
    assert rows[0][3] == rows[1][3] == rows[4][3] == rows[6][3] == n and rows[3][3] == n_naive
    ours = rows[1][1]
    print(f"{n} frames of {P.SAMPLE_SIZE} bytes; requirement 100000 frames/s; sensor maximum 819.2 frames/s")
    print(f"{'case':62s} {'frames/s':>12s} {'time [s]':>9s} {'imuvib chunks / this':>21s}")
    for name, fps, t, got in rows:
        print(f"{name:62s} {fps:12.0f} {t:9.4f} {ours / fps:21.2f}")
    print(f"imuvib (4096-byte chunks) vs naive per-byte parser: {ours / rows[3][1]:.1f}x faster; "
          f"vs iter_unpack+CRC: {ours / rows[5][1]:.2f}x; margin over 100000 frames/s: {ours / 1e5:.1f}x; "
          f"over 819.2 Hz: {ours / 819.2:.0f}x")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
