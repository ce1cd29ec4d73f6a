"""The one line detector on burst logs (issue 23 items 3 and 4): :func:`imuvib.advise.lines.find_lines` frames its
spectra within the log's contiguous runs, never across the gap between two ArduPilot batch-sampler bursts. Truth:
the lines written (closed forms) and a per-burst reference computed here with scipy alone (Welch of each burst,
averaged; a peak counts when it stands 10 dB over the median of the band 0.6–1.4× around it)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import signal as ss

from imuvib import io
from imuvib.advise.lines import MIN_SNR_DB, find_lines, frame_spectra
from imuvib.conventions import G0
from imuvib.resources import shared_data
from imuvib.schema import contiguous_runs

FS, N_BURST = 2000.0, 1024


def _batch(lines=((125.0, 0.05), (250.0, 0.01)), n=N_BURST, n_bursts=8, sweep=0.0, seed=0):
    """Gyro bursts of n samples 1.27 s apart (the batch sampler): each line with a new random phase in every burst
    (the sampler restarts), ``sweep`` [Hz/s] moving them, white noise 1e-3 rad/s and a slow 0.3 Hz rotation (a
    different level in every burst)."""
    from imuvib.formats.streams import build_log

    rng = np.random.default_rng(seed)
    t = np.concatenate([k * 1.27 + np.arange(n) / FS for k in range(n_bursts)])
    gyro = 1e-3 * rng.standard_normal((len(t), 3))
    for f0, a in lines:
        phase = np.repeat(rng.uniform(0, 2 * np.pi, n_bursts), n)
        gyro[:, 0] += a * np.sin(2 * np.pi * (f0 * t + 0.5 * sweep * t ** 2) + phase)
    gyro[:, 1] += 0.5 * np.sin(2 * np.pi * 0.3 * t)
    acc = np.tile([0.0, 0.0, -G0], (len(t), 1)) + 1e-3 * rng.standard_normal((len(t), 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_log(t, gyro, acc, fs=FS, path="batch", fmt="test", stream="ISBH/gyro[0]", kind="raw",
                         sensor="", description="")


def _bursts(log):
    """The gyro of each burst, cut where the time steps by more than 10 samples (numpy only)."""
    g = log[["gyro_x", "gyro_y", "gyro_z"]].to_numpy()
    t = np.asarray(log.index)
    return np.split(g, np.flatnonzero(np.diff(t) > 10 / float(log.attrs["fs"])) + 1)


def _reference_peaks(parts, fs=FS, f_min=15.0, nperseg=None):
    """Per-burst reference, independent of imuvib's spectra: scipy Welch (Hann, ``nperseg`` default the longest
    burst; shorter bursts left out) of each burst's three gyro axes, summed over the axes and averaged over the
    bursts; local maxima ≥ 10 dB over the median of the band 0.6–1.4× around them."""
    nperseg = nperseg or max(len(p) for p in parts)
    P = np.mean([ss.welch(p, fs, nperseg=nperseg, axis=0)[1].sum(axis=1) for p in parts if len(p) >= nperseg],
                axis=0)
    f = np.fft.rfftfreq(nperseg, 1 / fs)
    df = f[1] - f[0]
    out = []
    for i in range(2, len(f) - 2):
        if not (f_min <= f[i] < 0.48 * fs) or not (P[i] > P[i - 1] and P[i] >= P[i + 1]):
            continue
        band = (f >= 0.6 * f[i]) & (f <= 1.4 * f[i]) & (np.abs(f - f[i]) > 3 * df)
        if band.sum() >= 3 and 10 * np.log10(P[i] / np.median(P[band])) >= MIN_SNR_DB:
            out.append(f[i])
    return np.array(out), df


def test_frames_lie_within_the_bursts():
    log = _batch()
    runs = [(r.start, r.stop) for r in contiguous_runs(log)]
    assert len(runs) == 8
    f, centres, amp = frame_spectra(log["gyro_x"].to_numpy(), FS, runs=runs)
    L = 2 * (len(f) - 1)
    assert L == N_BURST  # the frame is at most the longest run, not the 2048 the resolution asks for
    assert all(any(a <= c - L // 2 and c + L // 2 <= b for a, b in runs) for c in centres)


@pytest.mark.parametrize("n", [N_BURST, 700])
def test_burst_lines_are_the_per_burst_reference(n):
    """Two lines present only in the bursts are found at their frequencies, as the per-burst reference has them;
    framed across the joins (one run, the old behaviour) the phase jumps split the 125 Hz line into two false
    lines either side of it and bury the 250 Hz one — the test fails there."""
    log = _batch(n=n)
    ref, df = _reference_peaks(_bursts(log))
    assert ref == pytest.approx([125.0, 250.0], abs=df)  # the reference sees the two written lines, nothing else
    lines, info = find_lines(log, FS)
    assert sorted(lines["frequency_hz"]) == pytest.approx(list(ref), abs=df)
    assert (lines["snr_db"] >= MIN_SNR_DB).all() and not info["folded"]
    joined, _ = find_lines(log, FS, runs=[(0, len(log), 0.0)])
    assert sorted(joined["frequency_hz"]) != pytest.approx(list(ref), abs=df)  # what the runs fix


def test_noise_bursts_have_no_lines():
    """White noise and a slow rotation in bursts: the steps between bursts are no line, as the reference agrees."""
    log = _batch(lines=())
    ref, _ = _reference_peaks(_bursts(log))
    assert not len(ref)
    lines, info = find_lines(log, FS)
    assert not len(lines) and not info["folded"]


UOB = shared_data() / "flightlogs" / "dataflash" / "uob_2023-07-06_10-12-18.bin"


@pytest.mark.skipif(not UOB.exists(), reason="needs ../shared (real ArduPilot batch-sampler log)")
def test_real_batch_log_lines_are_the_per_burst_reference():
    """The UoB ArduPilot log: gyro bursts of 1024 and 256 samples at 1975 Hz. Every line the detector claims is a
    peak of the per-burst reference (scipy, the detector's 1024-sample frame): framed across the joins it claimed a
    104.8 Hz line at 15.5 dB where the bursts hold nothing (reference ≈ 1 dB there). The reference's one peak, an
    11 dB hump some 12 Hz wide at 125 Hz, stays below the detector's stated rule (median over the frames 7 dB)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = io.load_log(UOB)
    fs = float(log.attrs["fs"])
    ref, df = _reference_peaks(_bursts(log), fs, nperseg=1024)
    lines, info = find_lines(log, fs)
    assert all(np.any(np.abs(ref - fl) <= df) for fl in lines["frequency_hz"]) and not info["folded"]
    assert not np.any(np.abs(lines["frequency_hz"] - 104.8) < 2 * df)


@pytest.mark.parametrize("n_bursts", [1, 4])
def test_a_slower_accelerometer_is_searched_at_its_own_rate(n_bursts):
    """An accelerometer logged at 250 Hz with a 60 Hz line, put onto a 2 kHz gyro time base by linear interpolation
    (in one run, or in bursts): at 2 kHz its images (250k ± 60 Hz, 45 dB) were claimed as seven more lines; searched
    at its own rate only the written 60 Hz line is a line (the accelerometer search of ``imuvib scan``)."""
    from imuvib.conventions import ACC
    from imuvib.formats.streams import build_log

    rng = np.random.default_rng(1)
    fa, T = 250.0, 8.0 / n_bursts
    t = np.concatenate([k * (T + 0.5) + np.arange(int(T * FS)) / FS for k in range(n_bursts)])
    ta = np.concatenate([k * (T + 0.5) + np.arange(int(T * fa)) / fa for k in range(n_bursts)])
    acc_a = np.column_stack([0.5 * np.sin(2 * np.pi * 60.0 * ta), 0.01 * rng.standard_normal(ta.size),
                             -G0 + 0.01 * rng.standard_normal(ta.size)])
    acc = np.column_stack([np.interp(t, ta, acc_a[:, k]) for k in range(3)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = build_log(t, 1e-3 * rng.standard_normal((t.size, 3)), acc, fs=FS, path="x", fmt="test", stream="s",
                        kind="raw", sensor="", description="", rates={"acc": fa})
    lines, info = find_lines(log, FS, f_min=2.0, columns=ACC)
    assert info["fs"] == fa and lines["frequency_hz"].tolist() == pytest.approx([60.0], abs=fa / 256)


def test_advice_on_a_burst_log_measures_its_lines_along_the_same_frames():
    """``recommend`` on the burst log (filter loop at the log's 2 kHz): the lines of the bursts, and the attenuation
    measured on the replayed log along their tracks — frames within the bursts, as the detector's — agrees with the
    chain's frequency response at each line to 1 dB (this raised a shape error while the replay framed the joined
    log)."""
    from imuvib.advise import recommend
    from imuvib.firmware import MODULES

    log = _batch()
    params = dict(MODULES["ardupilot"].DEFAULTS, INS_FAST_SAMPLE=1, INS_GYRO_RATE=1)
    log.attrs.update(params=params, format="ardupilot-dataflash", kind="raw")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = recommend(log, firmware="ardupilot")
    assert rec.lines["frequency_hz"].tolist() == pytest.approx([125.0, 250.0], abs=FS / N_BURST)
    att = rec.attenuation
    assert np.all(np.abs(att["current_replay_db"] - att["current_db"]) < 1.0)
