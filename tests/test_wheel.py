"""The package installs from a built wheel (not editable) into a fresh venv, and ``imuvib report`` then works from
an unrelated folder: the notebooks, the book's configuration and prose and the offline scripts travel inside it."""

import os
import site
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from imuvib import io
from imuvib.conventions import G0

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd, **kw):
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with imuvib installed from its wheel; the dependencies come from this interpreter's
    site-packages through a path file (not processed as a site directory, so the editable checkout is not seen)."""
    if not (ROOT / "_assets" / "vendor" / ".installed").exists():
        pytest.skip("the offline assets are not built (make assets)")
    tmp = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(tmp / "dist"),
          str(ROOT)])
    wheel = next((tmp / "dist").glob("imuvib-*.whl"))
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    py = venv / "bin" / "python"
    purelib = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    (purelib / "_imuvib_test_deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", "--no-index", str(wheel)])
    return venv


def test_installed_package_is_not_the_checkout(installed):
    out = _run([str(installed / "bin" / "python"), "-c", "import imuvib, imuvib.resources as r; "
                "print(imuvib.__file__); print(r.in_checkout()); print(r.book_root())"], cwd="/").stdout.split()
    assert not out[0].startswith(str(ROOT / "imuvib")), out
    assert out[1] == "False"
    assert out[2].endswith("imuvib/_bookfiles")


def test_console_script_lists_the_commands(installed):
    out = _run([str(installed / "bin" / "imuvib"), "--help"], cwd="/").stdout
    for cmd in ("report", "acquire", "emulator", "simulate"):
        assert cmd in out


def test_report_runs_from_any_folder(installed, tmp_path):
    rng = np.random.default_rng(3)
    n, fs = 60_000, 100.0  # 10 min of a level, static sensor with white noise
    gyro = rng.normal(0.0, 2e-3, (n, 3))
    acc = rng.normal(0.0, 5e-3, (n, 3)) + [0.0, 0.0, -G0]
    log = io.make_log(np.arange(n) / fs, gyro=gyro, acc=acc, fs=fs, sensor="test", source="wheel test",
                      description="white noise, static")
    path = io.save_log(log, tmp_path / "static.csv")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    env.pop("IMUVIB_CACHE", None)
    proc = _run([str(installed / "bin" / "imuvib"), "report", "--static", str(path), "--out", "out"],
                cwd=tmp_path, env=env)
    assert (tmp_path / "out" / "_build" / "html" / "index.html").is_file(), proc.stdout
    assert (tmp_path / "out" / "_build" / "html" / "notebooks" / "01_noise_analysis.html").is_file()


def test_wheel_carries_the_explorer_engine(tmp_path):
    """The explorer's JavaScript is package data: a wheel built from the checkout holds engine.js and callback.js
    beside imuvib/explorer/__init__.py (without them the explorer page cannot be built from an installed package)."""
    import zipfile

    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(tmp_path),
          str(ROOT)])
    names = zipfile.ZipFile(next(tmp_path.glob("imuvib-*.whl"))).namelist()
    for f in ("imuvib/explorer/__init__.py", "imuvib/explorer/engine.js", "imuvib/explorer/callback.js"):
        assert f in names
