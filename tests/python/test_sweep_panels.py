"""The sweep panels of a paper figure on threads (:func:`gearsim.presets.run_sweep_panels`, as
``gear paper`` runs them): the same files as one panel after another, and a failed panel or
Ctrl-C stops the others after the value they are computing.

Checked on Fig. 3's two ω sweeps and Fig. 2's six, cut to a few values each (the ``num``
hook) at the reduced resolution (300 + 100 periods per value, both directions).
"""

from __future__ import annotations

import _thread
import csv
import json
import signal
import threading
import time

import pytest

from gearfmu import fmu_path

from gearsim.presets import PRESETS, run_sweep_panels
from gearsim.studies import sweep as sweep_mod

FILES = ("sweep.csv", "summary.csv")


def _detail(folder):
    """detail.csv without its last column (the seconds each value took)."""
    rows = list(csv.reader((folder / "detail.csv").read_text().splitlines()))
    assert rows[0][-1] == "seconds"
    return [r[:-1] for r in rows]


def test_panels_on_threads_write_the_files_of_panels_one_after_another(tmp_path):
    runs = {}
    for threads in (1, 2):
        root = tmp_path / f"threads_{threads}"
        runs[threads] = run_sweep_panels(fmu_path(), "3", root, full=False, quiet=True,
                                         num=lambda panel: 3, threads=threads)
    names = [p.name for p in PRESETS["3"].panels]
    for threads, done in runs.items():
        # In the order of the panels, whichever finished first.
        assert [meta["name"] for _, meta in done] == names
        assert all(meta["num"] == 3 for _, meta in done)
    for (one, _), (two, _) in zip(runs[1], runs[2]):
        for name in FILES:
            assert (one / name).read_bytes() == (two / name).read_bytes(), (one.name, name)
        assert _detail(one) == _detail(two)
        m1 = json.loads((one / "meta.json").read_text())
        m2 = json.loads((two / "meta.json").read_text())
        assert m1["status"] == m2["status"] == "complete"
        assert m1["counts"] == m2["counts"]
    # Different panels really are different sweeps.
    a, b = (p for p, _ in runs[2])
    assert (a / "sweep.csv").read_bytes() != (b / "sweep.csv").read_bytes()


def _running_panels(root):
    """The panels of ``root`` that started and did not complete, and those that completed."""
    started, complete = [], []
    for meta in root.glob("*/meta.json*"):
        status = json.loads(meta.read_text()).get("status")
        (complete if status == "complete" else started).append(meta.parent.name)
    return started, complete


def test_ctrl_c_stops_the_running_panels_after_their_current_value(tmp_path):
    """Ctrl-C a second into Fig. 2's six panels of 40 values (each panel about 20 s here):
    the call raises KeyboardInterrupt within a few values, the two running panels are left
    as interrupted sweeps (rows in .part files, never marked complete), the others never
    start. (``interrupt_main`` reaches the main thread only when it runs Python code, as a
    Ctrl-C delivered to another thread would: the call must look in between its waits.)"""
    root = tmp_path / "fig2"
    # Python's own SIGINT handler (an earlier test in this process may have left another,
    # e.g. the command line's).
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.0, _thread.interrupt_main)
    timer.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep_panels(fmu_path(), "2", root, full=False, quiet=True,
                             num=lambda panel: 40, threads=2)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, before)
    elapsed = time.perf_counter() - t0
    assert elapsed < 8.0, elapsed
    started, complete = _running_panels(root)
    assert complete == []
    assert len(started) == 2, started
    for name in started:
        rows = (root / name / "summary.csv.part").read_text().splitlines()
        assert 1 <= len(rows) - 1 < 80  # a header and one row per value: some of 2 × 40
        assert not (root / name / "summary.csv").exists()


def test_a_failed_panel_stops_the_others_and_is_raised(tmp_path, monkeypatch):
    """One panel's sweep raises at once: its error is what the call raises (not the
    cancellation of the others), the other running panel stops after its current value, and
    no later panel starts."""
    real = sweep_mod.sweep_to_dir
    bad = PRESETS["2"].panels[0].name

    def sweep(fmu_spec, out, **kw):
        if out.name == bad:
            time.sleep(0.5)
            raise ValueError(f"panel {bad} broke")
        return real(fmu_spec, out, **kw)

    monkeypatch.setattr(sweep_mod, "sweep_to_dir", sweep)
    root = tmp_path / "fig2"
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=f"panel {bad} broke"):
        run_sweep_panels(fmu_path(), "2", root, full=False, quiet=True,
                         num=lambda panel: 40, threads=2)
    assert time.perf_counter() - t0 < 8.0
    started, complete = _running_panels(root)
    assert complete == []
    assert started == [PRESETS["2"].panels[1].name]
