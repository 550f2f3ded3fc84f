"""The helper process that draws a plane's figure (gearsim.plot.process): it draws what this
process would draw, and when it cannot (dead, a failing call, unpicklable arguments) the figure
is drawn here, so nothing is lost; it never outlives its parent's interest in it."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from gearfmu import fmu_path

from gearsim.plot.process import FigureProcess
from gearsim.studies.plane import run_plane

SCRIPTS = pathlib.Path(__file__).resolve().parents[2] / "scripts"
PLANE = ["--x", "En:0.1:0.6:3", "--y", "omega:0.7:0.9:2", "--transient", "20", "--record",
         "40", "--set", "steps_per_period=32"]


def _pixels(path: pathlib.Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


@pytest.fixture
def no_matplotlib_here(monkeypatch):
    """The helper is started only where matplotlib is not imported yet: hide it for the
    test (the modules stay loaded, only the check sees them missing)."""
    for name in [n for n in sys.modules if n == "matplotlib.figure"]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setenv("GEARSIM_FIGURE_PROCESS", "1")


def _helper_alive(fp: FigureProcess) -> bool:
    return fp.proc is not None and fp.proc.poll() is None


def test_gear_plane_draws_in_the_helper_what_it_draws_in_process(tmp_path):
    fmu = str(fmu_path())
    runs = {}
    for name, flag in (("helper", "1"), ("here", "0")):
        env = {**os.environ, "GEARSIM_FIGURE_PROCESS": flag}
        r = subprocess.run([str(SCRIPTS / "gear"), "plane", fmu, *PLANE, "--no-progress",
                            "--out", str(tmp_path / name)], capture_output=True, text=True,
                           timeout=300, env=env)
        assert r.returncode == 0, r.stderr
        runs[name] = _pixels(tmp_path / name / "plane.png")
    assert runs["helper"].shape == runs["here"].shape
    assert np.array_equal(runs["helper"], runs["here"])
    assert (tmp_path / "helper" / "plane.csv").read_text() == \
        (tmp_path / "here" / "plane.csv").read_text()


def test_run_plane_draws_in_the_helper(tmp_path, no_matplotlib_here):
    fp = FigureProcess()
    assert _helper_alive(fp), fp.fallback
    with fp:
        run_plane(str(fmu_path()), "En:0.1:0.6:3", "omega:0.7:0.9:2", transient=20, record=40,
                  settings={"steps_per_period": 32}, workers=0, progress=False,
                  out=tmp_path / "p", figures=fp)
    assert fp.fallback is None  # the helper drew it
    assert fp.proc is None      # and is gone
    run_plane(str(fmu_path()), "En:0.1:0.6:3", "omega:0.7:0.9:2", transient=20, record=40,
              settings={"steps_per_period": 32}, workers=0, progress=False,
              out=tmp_path / "q", figures=None)
    assert np.array_equal(_pixels(tmp_path / "p" / "plane.png"),
                          _pixels(tmp_path / "q" / "plane.png"))


def _source(tmp_path) -> pathlib.Path:
    """A file to copy: the calls below are ``shutil.copyfile``, which the helper imports as
    any other module-level function, and whose effect shows."""
    src = tmp_path / "source.txt"
    src.write_text("drawn")
    return src


def test_a_dead_helper_loses_nothing(tmp_path, no_matplotlib_here):
    fp = FigureProcess(modules=())
    assert _helper_alive(fp), fp.fallback
    fp.proc.kill()
    fp.proc.wait()
    fp.submit(shutil.copyfile, _source(tmp_path), tmp_path / "a.txt").wait()
    assert (tmp_path / "a.txt").read_text() == "drawn"  # made here instead
    assert fp.fallback is not None and ("exited" in fp.fallback or "failed" in fp.fallback)
    assert fp.proc is None


def test_a_helper_that_cannot_import_the_harness_exits_quietly(tmp_path, no_matplotlib_here,
                                                               monkeypatch):
    import gearsim.plot.process as process

    monkeypatch.setattr(process, "_BOOT", _NO_HARNESS)
    fp = FigureProcess(modules=())
    fp.submit(shutil.copyfile, _source(tmp_path), tmp_path / "a.txt").wait()
    assert (tmp_path / "a.txt").read_text() == "drawn"
    assert fp.fallback == "the helper exited with status 3 before answering"


#: The helper's program where the harness is not importable (as process._BOOT then does).
_NO_HARNESS = """import sys
try:
    import gearsim_not_installed_here
except ImportError:
    sys.exit(3)
"""


def test_a_call_that_fails_in_the_helper_raises_here(tmp_path, no_matplotlib_here):
    fp = FigureProcess(modules=())
    assert _helper_alive(fp), fp.fallback
    with pytest.raises(FileNotFoundError):
        fp.submit(shutil.copyfile, tmp_path / "missing.txt", tmp_path / "b.txt").wait()
    assert fp.fallback.startswith("the helper's call failed: FileNotFoundError")
    assert fp.proc is None


def test_a_call_that_does_not_pickle_is_made_here(tmp_path, no_matplotlib_here):
    fp = FigureProcess(modules=())
    proc = fp.proc
    job = fp.submit(shutil.copyfile, _source(tmp_path), tmp_path / "c.txt", unused=lambda: 0)
    assert "does not pickle" in fp.fallback
    assert proc.poll() is not None  # stopped at once
    with pytest.raises(TypeError):  # the call itself, made here: its own error
        job.wait()


def test_a_second_call_is_made_here(tmp_path, no_matplotlib_here):
    fp = FigureProcess(modules=())
    src = _source(tmp_path)
    first = fp.submit(shutil.copyfile, src, tmp_path / "d.txt")
    second = fp.submit(shutil.copyfile, src, tmp_path / "e.txt")
    assert fp.fallback == "one call per helper"
    first.wait()
    assert fp.fallback is None  # the helper made the first
    second.wait()
    assert (tmp_path / "d.txt").read_text() == (tmp_path / "e.txt").read_text() == "drawn"


def test_the_helper_stops_with_its_parent(tmp_path, no_matplotlib_here):
    # Closed without a call (Ctrl-C, a refused input): stopped at once.
    fp = FigureProcess(modules=())
    proc = fp.proc
    fp.close()
    assert proc.poll() is not None and fp.proc is None
    # Its parent gone (the end of its input): it exits by itself, making no call.
    fp = FigureProcess(modules=())
    proc = fp.proc
    proc.stdin.close()
    assert proc.wait(timeout=60) == 0
    fp.close()
    # It ignores Ctrl-C (its own session; SIGINT sent to it directly changes nothing).
    fp = FigureProcess(modules=())
    time.sleep(0.5)
    fp.proc.send_signal(2)
    time.sleep(0.2)
    assert fp.proc.poll() is None
    fp.submit(shutil.copyfile, _source(tmp_path), tmp_path / "f.txt").wait()
    assert fp.fallback is None and (tmp_path / "f.txt").read_text() == "drawn"


def test_no_helper_where_it_cannot_gain(monkeypatch):
    monkeypatch.setenv("GEARSIM_FIGURE_PROCESS", "0")
    fp = FigureProcess()
    assert fp.proc is None and fp.fallback == "GEARSIM_FIGURE_PROCESS=0"
    monkeypatch.setenv("GEARSIM_FIGURE_PROCESS", "1")
    import matplotlib.figure  # noqa: F401 - imported here: nothing left to gain

    fp = FigureProcess()
    assert fp.proc is None and "imported here already" in fp.fallback


def test_a_helper_that_does_not_answer_in_time_is_stopped(no_matplotlib_here, monkeypatch):
    import gearsim.plot.process as process

    monkeypatch.setattr(process, "WAIT_S", 1.0)
    fp = FigureProcess(modules=())
    proc = fp.proc
    t0 = time.monotonic()
    fp.submit(time.sleep, 3).wait()  # 3 s in the helper; 1 s allowed; then 3 s here
    elapsed = time.monotonic() - t0
    assert fp.fallback == "no answer within 1 s"
    assert proc.poll() is not None  # stopped
    assert 3.5 < elapsed < 20, elapsed  # waited 1 s, then made the call here


def test_gear_plane_starts_its_helper_before_it_loads_the_harness():
    # The gear program (gearsim.cli.console) starts the helper first of all: importing the
    # command line and starting it load no subcommand, no validation, no numerical library.
    code = """
import json, sys
import gearsim.cli as cli
fp = cli.early_figures(["plane", "CombiningGear", "--x", "En:0.1:0.6:2", "--out", "o"])
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("gearsim", "numpy", "fmpy"))
alive = fp.proc is not None and fp.proc.poll() is None
others = [cli.early_figures(a) for a in (["sweep", "--out", "o"], ["plane", "--help"], [])]
fp.close()
print(json.dumps([loaded, alive, others]))
"""
    env = {**os.environ, "GEARSIM_FIGURE_PROCESS": "1"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    loaded, alive, others = json.loads(r.stdout)
    assert alive
    assert others == [None, None, None]
    assert set(loaded) <= {"gearsim", "gearsim.cli", "gearsim.plot", "gearsim.plot.process"}, \
        loaded


def test_a_refused_command_line_stops_the_early_helper(no_matplotlib_here, capsys):
    from gearsim.cli import early_figures, main

    argv = ["plane", "CombiningGear", "--no-such-option"]
    fp = early_figures(argv)
    proc = fp.proc
    assert proc is not None and proc.poll() is None
    with pytest.raises(SystemExit) as stop:
        main(argv, early=fp)
    assert stop.value.code == 2
    assert "gear plane: error" in capsys.readouterr().err
    assert fp.proc is None and proc.poll() is not None
