"""Chapter 06's helpers: a recording through the emulator, and the host's counts against the injected faults."""

import numpy as np
import pandas as pd
import pytest

from imuvib.chapters import acquisition as ch


@pytest.fixture(scope="module")
def session():
    return ch.record_emulated(1.0, 819.2, "drop=0.02,corrupt=0.02,garbage=0.02", 5)


def test_the_host_counts_exactly_what_the_emulator_injected(session):
    table = ch.loss_table(session)
    assert session.returncode == 0
    assert table.loc["lost frames (sequence gaps)", "emulator injected"] > 0  # faults were injected at all
    assert (table["host counted"] == table["emulator injected"]).all(), table
    assert ch.loss_sentence(table).startswith("exactly")


def test_facts_follow_the_log(session):
    f = ch.session_facts(session)
    assert f["n_samples"] == len(session.log)
    assert f["fs_measured"] == pytest.approx(819.2, rel=1e-4)
    assert f["n_gaps"] == len(session.log.attrs["gaps"]) and f["n_gaps"] > 0
    assert "temp" in session.log.columns


def test_loss_sentence_names_what_differs():
    table = pd.DataFrame({"host counted": [1, 5], "emulator injected": [1, 4]}, index=["a", "b"])
    s = ch.loss_sentence(table)
    assert "differ" in s and "b" in s and not s.startswith("exactly")


def test_factory_filter_cutoff_is_below_the_vibration_band():
    assert 0 < ch.factory_filter_cutoff() < 100


def test_plot_intervals_draws_the_nominal_period(session):
    fig, ax = ch.plot_intervals(session.log)
    nominal = [line for line in ax.get_lines() if line.get_label() == "nominal period"]
    assert nominal and np.allclose(nominal[0].get_ydata(), 1e3 / session.log.attrs["fs_nominal"])
