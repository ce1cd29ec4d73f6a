"""The peer of the time-varying biquad (imuvib.kernels.biquad_df1, firmware.biquad.run_blocks): scipy's ``lfilter``
called once per block of constant coefficients, the direct-form-I history (two inputs, two outputs) carried into
each block's initial state. Used by tests/test_kernels.py and benchmarks/bench_firmware.py."""

import numpy as np
from scipy import signal


def lfilter_blocks(x, starts, b, a):
    """Filter ``x`` (N, m) with coefficients ``b[i], a[i]`` from sample ``starts[i]`` on, from a zero history."""
    n = len(x)
    ends = np.append(starts[1:], n)
    y = np.empty_like(x)
    x1 = x2 = y1 = y2 = np.zeros(x.shape[1:])
    for i, (s, e) in enumerate(zip(starts, ends)):
        bb, aa = b[i], a[i]
        zi = np.stack([bb[1] * x1 + bb[2] * x2 - aa[1] * y1 - aa[2] * y2, bb[2] * x1 - aa[2] * y1])
        y[s:e] = signal.lfilter(bb, aa, x[s:e], axis=0, zi=zi)[0]
        x1, x2 = x[e - 1], x[e - 2] if e - s >= 2 else x1
        y1, y2 = y[e - 1], y[e - 2] if e - s >= 2 else y1
    return y
