"""Fixtures shared by several test files."""

import pytest

from imuvib import emulator as E


@pytest.fixture
def emulator_link(tmp_path):
    """Start the emulator as a separate process on --pty-link (its own fault log): ``start(*args) -> link``;
    every process started is terminated at the end of the test."""
    procs = []

    def start(*args):
        link = tmp_path / f"tty{len(procs)}"
        procs.append(E.spawn(link, "--fault-log", tmp_path / f"faults{len(procs)}.json", *args))
        return link

    yield start
    for p in procs:
        p.terminate()
        p.wait(10)
