"""imuvib.progress: a bar on a terminal, nothing off a terminal or when forced off."""

import fcntl
import io
import os
import pty
import select
import struct
import termios

import pytest

from imuvib import progress as P


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_quiet_off_a_terminal(monkeypatch, capsys):
    monkeypatch.delenv(P.ENV, raising=False)
    assert not P.enabled(io.StringIO())
    # pytest captures stderr: not a terminal, so no bar and nothing written
    assert list(P.progress(range(5), desc="x")) == [0, 1, 2, 3, 4]
    with P.progress(total=3) as bar:
        bar.update(2)
        assert bar.n == 2
    assert capsys.readouterr().err == ""


def test_terminal_detection_and_override(monkeypatch):
    monkeypatch.delenv(P.ENV, raising=False)
    assert P.enabled(_Tty())
    monkeypatch.setenv(P.ENV, "0")
    assert not P.enabled(_Tty())
    monkeypatch.setenv(P.ENV, "1")
    assert P.enabled(io.StringIO())


def test_bar_drawn_on_a_real_pty(monkeypatch):
    monkeypatch.delenv(P.ENV, raising=False)
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a real terminal has a size
    term = os.fdopen(slave, "w")
    try:
        assert P.enabled(term)
        monkeypatch.setattr(P.sys, "stderr", term)
        for _ in P.progress(range(3), desc="unit-test-bar", mininterval=0, leave=True):
            pass
        term.flush()
        out = b""
        while select.select([master], [], [], 0.5)[0]:
            out += os.read(master, 65536)
        out = out.decode(errors="replace")
    finally:
        term.close()
        os.close(master)
    assert "unit-test-bar" in out and "3/3" in out


def test_quiet_in_a_notebook_kernel(monkeypatch):
    monkeypatch.delenv(P.ENV, raising=False)
    monkeypatch.setattr(P, "_in_notebook", lambda: True)
    assert not P.enabled(_Tty())
