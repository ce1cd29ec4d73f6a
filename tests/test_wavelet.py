"""imuvib.wavelet (MATLAB wden semantics) against an independent re-computation.

The oracle re-states MATLAB's algorithm from its documented definitions, without pywt.wavedec/waverec:
``dwt`` = half-point symmetric extension by lf−1, 'valid' convolution, keep samples 2, 4, … up to lx+lf−1;
``idwt`` = ``upsconv1``: zeros interleaved (dyadup(x,0)), full convolution, central part (wkeep1 'c');
thresholds from the textbook definitions (minimax table fit, universal threshold, SURE minimised by brute force).
"""

import numpy as np
import pytest
import pywt

from imuvib import wavelet as wv
from imuvib.filters import measured_response, wavelet_denoise, wavelet_filter

# ------------------------------------------------------------------------------------------- independent oracle


def m_dwt(x, lo, hi):
    lf, lx = len(lo), len(x)
    y = np.pad(x, lf - 1, mode="symmetric")
    a = np.convolve(y, lo, "valid")[1:lx + lf - 1:2]
    d = np.convolve(y, hi, "valid")[1:lx + lf - 1:2]
    return a, d


def m_upsconv(x, f, s):
    up = np.zeros(2 * len(x) - 1)
    up[::2] = x
    y = np.convolve(up, f)
    first = (len(y) - s) // 2
    return y[first:first + s]


def m_wavedec(x, n, w):
    lengths, details, a = [len(x)], [], np.asarray(x, float)
    for _ in range(n):
        a, d = m_dwt(a, w.dec_lo, w.dec_hi)
        details.append(d)  # finest first
        lengths.append(len(d))
    return a, details, lengths


def m_waverec(a, details, lengths, w):
    for k in range(len(details) - 1, -1, -1):
        s = lengths[k]
        a = m_upsconv(a, w.rec_lo, s) + m_upsconv(details[k], w.rec_hi, s)
    return a


def sure_threshold(x):
    """argmin over t in {|x_i|} of SURE(t) = n − 2·#{|x| ≤ t} + Σ min(x², t²) (Donoho & Johnstone)."""
    ax = np.abs(x)
    risks = [x.size - 2 * np.sum(ax <= t) + np.sum(np.minimum(x**2, t**2)) for t in ax]
    return ax[int(np.argmin(risks))]


def oracle_threshold(d_norm, n_all, rule):
    if rule == "minimaxi":
        return 0.0 if n_all <= 32 else 0.3936 + 0.1829 * np.log(n_all) / np.log(2)
    if rule == "sqtwolog":
        return np.sqrt(2 * np.log(n_all))
    n = d_norm.size
    rig = sure_threshold(d_norm)
    if rule == "rigrsure":
        return rig
    univ = np.sqrt(2 * np.log(n))
    snr = (np.sum(d_norm**2) - n) / n
    return univ if snr < np.log2(n) ** 1.5 / np.sqrt(n) else min(rig, univ)


def oracle_wden(x, rule, mode, rescale, n, wname):
    w = pywt.Wavelet(wname)
    a, det, lengths = m_wavedec(x, n, w)
    n_all = a.size + sum(d.size for d in det)
    sig = [np.median(np.abs(d)) / 0.6745 for d in det]
    s = {"one": [1.0] * n, "sln": [sig[0]] * n, "mln": sig}[rescale]
    out, thr = [], []
    for k, d in enumerate(det):
        if rule in ("minimaxi", "sqtwolog"):
            t = oracle_threshold(None, n_all, rule)
        elif s[k] < np.sqrt(np.finfo(float).eps) * d.max():
            t = 0.0
        else:
            t = oracle_threshold(d / s[k], n_all, rule)
        thr.append(t * s[k])
        # hard: keep |c| > t, decided on the normalised coefficients (from which SURE thresholds are taken)
        out.append(np.where(np.abs(d / s[k]) > t, d, 0.0) if mode == "hard"
                   else np.sign(d) * np.clip(np.abs(d) - t * s[k], 0, None))
    return m_waverec(a, out, lengths, w), np.array(thr)


def noisy_signal(n, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 320.0
    return scale * (2 * np.sin(2 * np.pi * 0.7 * t) + 0.8 * np.sign(np.sin(2 * np.pi * 3 * t))
                    + 0.5 * rng.standard_normal(n) + 0.6 * np.sin(2 * np.pi * 100 * t))


# --------------------------------------------------------------------------------------------------------- tests


@pytest.mark.parametrize("rule", wv.RULES)
@pytest.mark.parametrize("rescale", wv.RESCALES)
@pytest.mark.parametrize("mode", wv.MODES)
@pytest.mark.parametrize("n", [2000, 2001])
def test_wden_matches_independent_restatement(rule, rescale, mode, n):
    x = noisy_signal(n, seed=n)
    ref, thr = oracle_wden(x, rule, mode, rescale, 6, "db8")
    res = wv.wden(x, rule=rule, mode=mode, rescale=rescale, level=6, wavelet="db8")
    assert res.x.shape == x.shape
    np.testing.assert_allclose(res.thresholds, thr, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res.x, ref, rtol=0, atol=1e-10)


def test_matlab_restatement_is_perfect_reconstruction():
    # sanity of the oracle itself: no thresholding gives back the signal
    x = noisy_signal(1001)
    w = pywt.Wavelet("db8")
    a, det, lengths = m_wavedec(x, 6, w)
    np.testing.assert_allclose(m_waverec(a, det, lengths, w), x, atol=1e-10)


def test_minimaxi_uses_numel_C_pinned():
    # research note: N = 19200, db8, level 6 -> numel(C) = 19287 and thr = 0.3936 + 0.1829 log2(19287) = 2.99724
    x = noisy_signal(19200)
    res = wv.wden(x)
    assert res.n_coeffs == 19287
    np.testing.assert_allclose(res.thresholds, 2.99724, atol=5e-6)
    assert np.ptp(res.thresholds) == 0.0  # one threshold for every level with 'one'


def test_thselect_closed_forms():
    assert wv.thselect(np.zeros(32), "minimaxi") == 0.0
    assert wv.thselect(np.zeros(33), "minimaxi") == pytest.approx(0.3936 + 0.1829 * np.log2(33))
    assert wv.thselect(np.zeros(1000), "sqtwolog") == pytest.approx(np.sqrt(2 * np.log(1000)))
    rng = np.random.default_rng(3)
    x = rng.standard_normal(500) + (rng.random(500) < 0.05) * 8.0
    assert wv.thselect(x, "rigrsure") == pytest.approx(sure_threshold(x), rel=1e-12)


def test_zero_threshold_is_exact_reconstruction():
    x = np.random.default_rng(1).standard_normal(16)
    res = wv.wden(x, wavelet="db1", level=1)  # numel(C) = 16 <= 32 -> threshold 0
    assert res.thresholds[0] == 0.0
    np.testing.assert_allclose(res.x, x, atol=1e-12)


def test_absolute_threshold_depends_on_units_but_mln_does_not():
    x = noisy_signal(4096) * np.deg2rad(1.0)  # "rad/s"
    deg = np.rad2deg(x)
    one_rad, one_deg = wavelet_denoise(x), wavelet_denoise(deg)
    assert not np.allclose(np.rad2deg(one_rad), one_deg, atol=1e-3)
    mln_rad, mln_deg = wavelet_denoise(x, rescale="mln"), wavelet_denoise(deg, rescale="mln")
    np.testing.assert_allclose(np.rad2deg(mln_rad), mln_deg, atol=1e-9)


def test_wavelet_denoise_columns():
    x = np.column_stack([noisy_signal(1500, s) for s in range(3)])
    y = wavelet_denoise(x, rule="heursure", rescale="sln")
    for j in range(3):
        np.testing.assert_array_equal(y[:, j], wv.wden(x[:, j], rule="heursure", rescale="sln").x)
    np.testing.assert_array_equal(wavelet_denoise(x.T, rule="heursure", rescale="sln", axis=1), y.T)


def test_measured_response_recovers_a_linear_filter():
    from scipy import signal

    b = signal.firwin(31, 40.0, fs=320.0)
    f = np.array([0.0, 5.0, 33.3, 80.0, 150.0])
    h_meas = measured_response(lambda p: signal.lfilter(b, 1, p), 320.0, f, amplitude=2.0)
    h_true = signal.freqz(b, 1, worN=f, fs=320.0)[1]
    np.testing.assert_allclose(h_meas, h_true, atol=1e-6)


def test_wavelet_filter_response_depends_on_amplitude():
    big = wavelet_filter(320.0, probe_amplitude=1e3)
    small = wavelet_filter(320.0, probe_amplitude=1e-3)
    f = np.array([1.0, 100.0])
    hb, hs = big.response(f), small.response(f)
    np.testing.assert_allclose(np.abs(hb), 1.0, atol=2e-3)  # far above the threshold: passes
    assert abs(hs[1]) < 1e-3  # far below it, in D1 (80–160 Hz): removed
    assert abs(hs[0]) > 0.9  # the level-6 approximation (0–2.5 Hz) is never thresholded
    assert big.causal is False and big.order == 6


def test_bad_arguments():
    x = noisy_signal(100)
    for kw in (dict(rule="bayes"), dict(mode="garrote"), dict(rescale="two"), dict(wavelet="nope"), dict(level=0)):
        with pytest.raises(ValueError):
            wv.wden(x, **kw)
    with pytest.raises(ValueError):
        wv.wden(np.ones((10, 2)))
