"""imuvib.chapters.vibration_spectra: the mount and rocking sentences against the numbers they are built from, the
spectrogram tracks only where the engine runs, the units of the colour bar, and the line facts on a synthetic tone."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

from imuvib import spectra
from imuvib.chapters import vibration_spectra as vs
from imuvib.io import ACC, GYRO

FS = 320.0


def _mount(g, a, share=None):
    m = dict(rig_ratio_gyro=g, rig_ratio_acc=a, pad_f0_lo=40.0, pad_f0_hi=110.0, rotip_f0_lo=40.0, rotip_f0_hi=110.0,
             mount_lo=75.0, mount_hi=150.0)
    if share is not None:
        m["mount_share"] = share
    return m


def test_mount_text_quotes_the_measured_factors_not_a_decade():
    s = vs.mount_text(_mount(3.7, 1.9, 82.0))
    assert "factor of 3.7 in the gyroscopes and 1.9 in the accelerometers" in s
    assert "more than these factors" in s and "82 %" in s and "gyroscopes' vibration power" in s
    assert "the one of the pad, swept over the same 40–110 Hz" in s
    assert "which these factors match" in vs.mount_text(_mount(10.5, 9.0))


def _engine_log(seconds=20.0, f0=100.0, off_s=5.0):
    n = int(seconds * FS)
    t = np.arange(n) / FS
    on = t >= off_s
    rng = np.random.default_rng(0)
    x = 0.01 * rng.standard_normal((n, 6))
    for k, amp in ((1, 1.0), (2, 0.5)):
        x += (amp * on * np.sin(2 * np.pi * k * f0 * t))[:, None] * np.array([0.05, 0.02, 0.03, 2.0, 1.0, 1.5])
    log = pd.DataFrame(x, index=pd.Index(t, name="t"), columns=GYRO + ACC)
    log["rpm"] = np.where(on, 60 * f0, 0.0)
    log.attrs["fs"] = FS
    return log


def test_spectrogram_tracks_only_where_the_engine_runs_and_units_are_squared_properly():
    import matplotlib.pyplot as plt

    log = _engine_log()
    h = spectra.harmonics(log[GYRO + ACC].to_numpy(), FS, rpm=log["rpm"].to_numpy())
    fig = vs.spectrogram_pair(log, "synthetic", h, ("acc_x", "gyro_x"))
    running = h.f0 > vs.RUNNING_HZ
    assert running.any() and (~running).any()
    for ax in fig.axes[:2]:
        for line in ax.get_lines():
            y = np.asarray(line.get_ydata(), float)
            assert not np.isfinite(y[~running]).any()  # nothing drawn while the motor is off
    labels = [a.get_ylabel() for a in fig.axes[2:]]
    assert "PSD [dB re 1 (m/s²)²/Hz]" in labels and "PSD [dB re 1 (°/s)²/Hz]" in labels
    assert not any("²²" in lab for lab in labels)
    plt.close(fig)


def test_line_facts_and_glue_on_a_synthetic_engine():
    log = _engine_log()
    label = "RC model, varying thrust"
    logs = {label: log, "motor on the pad": log, "motor on the RoTiP": log, "RC model, high RPM": log}
    tracks, by_rpm, table = vs.track_check({label: log})
    assert table.loc[label, "median |error| [Hz]"] < 0.5
    facts = vs.line_facts({k: log for k in logs}, {k: tracks[label] for k in logs}, {k: by_rpm[label] for k in logs})
    assert facts.loc[label, "f0 min"] == pytest.approx(100.0) and facts.loc[label, "gyro snr1"] > 5
    g = vs.line_glue(facts)
    assert g["var_rpm_med"] == pytest.approx(6000.0) and g["rotip_f0_max2"] == pytest.approx(200.0)
    assert g["var_vs_pad_gyro"] == pytest.approx(1.0)


def test_rocking_text():
    facts = pd.DataFrame({"gyro_y peak 12-20 Hz": [15.94], "gyro_y peak / median": [92.8]}, index=["r"])
    assert vs.rocking_text(facts, "r") == ("between 12 and 20 Hz the gyro y spectrum peaks at 15.9 Hz, 93 times the "
                                           "median amplitude density of that band")


def test_mount_text_says_when_the_background_caps_the_accelerometer_factor():
    s = vs.mount_text(dict(_mount(5.3, 2.0, 80.0), acc_snr1=1.2, gyro_snr1=1.8))
    assert "only 1.8 (gyroscope) and 1.2 (accelerometer) times above the background" in s
    assert "times above" not in vs.mount_text(dict(_mount(5.3, 2.0), acc_snr1=4.0, gyro_snr1=5.0))


def test_one_log_section_at_50_hz_says_no_line_was_looked_for():
    from imuvib.io import make_log

    rng = np.random.default_rng(5)
    n = 3000
    log = make_log(np.arange(n) / 50.0, gyro=rng.normal(0, 1e-3, (n, 3)), acc=rng.normal([0, 0, -9.8], 0.01, (n, 3)),
                   fs=50.0, sensor="test", source="test", description="50 Hz")
    lines, facts = vs.one_log_lines(log, "slow.csv")
    assert facts["source"] == "not looked for (see below)" and facts["rule_text"] == ""
    assert "No engine line is looked for in this log" in facts["detect_text"] and "(25 Hz)" in facts["detect_text"]
    table, text = vs.one_log_line_table(log, "slow.csv", lines)
    assert table.iloc[0, 0] == "not looked for" and "was looked for" in text
    _, text = vs.one_log_exposure(lines, "slow.csv")
    assert "cannot be answered" in text


def test_one_log_source_names_per_motor_speeds_when_there_is_no_single_rpm():
    from imuvib.io import make_log

    rng = np.random.default_rng(6)
    n = 4000
    log = make_log(np.arange(n) / 200.0, gyro=rng.normal(0, 1e-3, (n, 3)), acc=rng.normal([0, 0, -9.8], 0.01, (n, 3)),
                   fs=200.0, sensor="test", source="test", description="4 motors", rpm_1=np.full(n, 9000.0),
                   rpm_2=np.full(n, 9100.0))
    _, facts = vs.one_log_lines(log, "quad.ulg")
    assert "per-motor speeds (rpm_1, rpm_2)" in facts["source"] and "motor by motor" in facts["source"]
