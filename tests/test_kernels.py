"""imuvib.kernels: the compiled biquad, slew and running-median kernels against scipy and plain loops."""

import numpy as np
import pytest
from scipy import signal

from imuvib.firmware import biquad
from imuvib.kernels import biquad_df1, running_median, slew_limit
from lfilter_peer import lfilter_blocks

FS = 1000.0


def test_fixed_coefficients_equal_lfilter():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((5000, 3))
    b, a = signal.butter(2, 80.0, fs=FS)
    y = biquad_df1(x, np.tile(b, (len(x), 1)), np.tile(a, (len(x), 1)))
    np.testing.assert_allclose(y, signal.lfilter(b, a, x, axis=0), rtol=0, atol=1e-12)


def test_moving_notch_equals_lfilter_block_by_block():
    rng = np.random.default_rng(1)
    x = rng.standard_normal((8000, 2))
    starts = np.arange(0, len(x), 8)
    f = 120 + 40 * np.sin(np.arange(len(starts)) / 60)
    b, a = biquad.rbj_notch(FS, f, 5.0)
    lengths = np.diff(np.append(starts, len(x)))
    y = biquad_df1(x, np.repeat(b, lengths, axis=0), np.repeat(a, lengths, axis=0))
    np.testing.assert_allclose(y, lfilter_blocks(x, starts, b, a), rtol=0, atol=1e-11)
    np.testing.assert_allclose(biquad.run_blocks(x, starts, b, a, init="zero"), y, rtol=0, atol=1e-12)


def test_reset_restarts_from_the_steady_state_of_that_sample():
    rng = np.random.default_rng(2)
    x = rng.standard_normal(3000) + 2.0
    b, a = signal.butter(2, 50.0, fs=FS)
    k = 1234
    rs = np.zeros(len(x), bool)
    rs[k] = True
    g = np.sum(b) / np.sum(a)  # the DC gain
    y = biquad_df1(x, np.tile(b, (len(x), 1)), np.tile(a, (len(x), 1)), reset=rs, gain=np.full(len(x), g))
    np.testing.assert_allclose(y[:k], signal.lfilter(b, a, x[:k]), atol=1e-12)
    zi = signal.lfilter_zi(b, a) * x[k]
    np.testing.assert_allclose(y[k:], signal.lfilter(b, a, x[k:], zi=zi)[0], atol=1e-12)
    # a constant input stays at its steady state from a steady start
    c = biquad.run_tv(np.full((500, 1), 3.0), np.tile(b, (500, 1)), np.tile(a, (500, 1)), init="steady")
    np.testing.assert_allclose(c, 3.0, rtol=1e-12)


def test_biquad_checks_the_coefficient_shapes():
    with pytest.raises(ValueError, match=r"\(10, 3\)"):
        biquad_df1(np.zeros(10), np.zeros((9, 3)), np.zeros((10, 3)))


def test_slew_limit_equals_the_plain_loop():
    rng = np.random.default_rng(3)
    c = 100 * np.exp(np.cumsum(0.1 * rng.standard_normal((400, 3)), axis=0))
    c[rng.random(c.shape) < 0.05] = np.nan
    ref = c.copy()
    for j in range(1, len(ref)):
        for i in range(ref.shape[1]):
            p, v = ref[j - 1, i], ref[j, i]
            if np.isfinite(p) and np.isfinite(v):
                ref[j, i] = min(max(v, 0.95 * p), p / 0.95)
    got = slew_limit(c, 0.95)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(c))
    np.testing.assert_allclose(got, ref, rtol=1e-15)
    steps = got[1:] / got[:-1]
    assert np.nanmax(steps) <= 1 / 0.95 * (1 + 1e-12) and np.nanmin(steps) >= 0.95 * (1 - 1e-12)
    np.testing.assert_allclose(slew_limit(c[:, 0], 0.95), ref[:, 0], rtol=1e-15)


@pytest.mark.parametrize("n, size", [(129, 77), (5, 7), (1, 3), (50, 1), (200, 201), (30, 9)])
def test_running_median_equals_ndimage_median_filter(n, size):
    from scipy import ndimage

    rng = np.random.default_rng(n + size)
    for x in (rng.random((n, 4)) ** 4, np.round(rng.random((n, 3, 2)) * 4)):  # continuous values, and many ties
        want = ndimage.median_filter(x, size=(size,) + (1,) * (x.ndim - 1), mode="nearest")
        np.testing.assert_array_equal(running_median(x, size), want)


def test_running_median_checks_its_input():
    with pytest.raises(ValueError, match="odd"):
        running_median(np.zeros(10), 4)
    with pytest.raises(ValueError, match="finite"):
        running_median(np.array([1.0, np.nan, 2.0]), 3)
