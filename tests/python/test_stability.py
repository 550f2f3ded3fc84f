"""``gear plane --stability`` (:mod:`gearsim.compute.stability`), ``gear plane --overlay`` and
the lock of an output folder (:mod:`gearsim.outlock`).

- At the defaults (ω = 1, Eₙ = 0.3) the symmetric Period-1 cell is flagged ``unstable`` with the
  real multiplier below −1 that an independent ``gear orbit`` finds; on both the cell path and the
  ensemble path (whose members' end states are integrated again on a single instance).
- The stable Period-1 orbit at ω = 1.9, Eₙ = 1 is not flagged.
- Bad combinations are refused before anything is written; ``--resume`` keeps the fields.
- A second run into a folder another run holds refuses at once, naming the folder and the pid.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest

from gearsim.cli import main
from gearsim.outlock import holder
from gearsim.paths import REPO_ROOT

GEAR = REPO_ROOT / "target" / "fmu" / "CombiningGear.fmu"
#: Two cells at the defaults' ω = 1: Eₙ = 0.29 and 0.3 (the defaults), both on the unstable
#: symmetric P1; and two at ω = 1.9, Eₙ = 1 ± 0.005.
DEFAULTS = ["--x", "En:0.285:0.305:2", "--y", "omega:0.99:1.01:1"]
STABLE = ["--x", "En:0.99:1.01:2", "--y", "omega:1.89:1.91:1"]


@pytest.fixture(scope="module", autouse=True)
def _fmu():
    if not GEAR.is_file():
        pytest.fail(f"{GEAR} not found: run ./scripts/package first", pytrace=False)


def _plane(out, axes, *extra, transient=1000, record=64):
    argv = ["plane", "CombiningGear", *axes, "--transient", str(transient), "--record",
            str(record), "--workers", "0", "--no-progress", "--lyapunov", "0", "--stability",
            *extra, "--out", str(out)]
    return main(argv)


def _load(out):
    import xarray as xr

    with xr.open_dataset(pathlib.Path(out) / "plane.nc") as ds:
        return ds.load()


def _orbit_mu(tmp, settings):
    out = tmp / f"orbit_{settings['En']}_{settings['omega']}"
    sets = [f"{k}={v!r}" for k, v in settings.items()]
    assert main(["orbit", "CombiningGear", "--set", *sets, "--out", str(out)]) == 0
    rec = json.loads((out / "orbit.json").read_text())
    return rec["max_multiplier"], rec["multipliers"][0], rec["stable"]


@pytest.mark.parametrize("ensemble", ["1", "0"])
def test_defaults_flagged_unstable_as_gear_orbit(tmp_path, capsys, ensemble):
    out = tmp_path / "plane"
    assert _plane(out, DEFAULTS, "--ensemble", ensemble) == 0
    text = capsys.readouterr().out
    ds = _load(out)
    assert list(ds["class"].values.ravel()) == [0, 0]  # P
    assert list(ds["period"].values.ravel()) == [1, 1]
    assert list(ds["stability"].values.ravel()) == [2, 2]  # unstable
    assert "unstable 2" in text and "Newton failed 0" in text
    if ensemble == "0":
        assert int(json.loads(ds.attrs["stability_counts"])["unstable"]) == 2
    # The flag against an independent orbit at each cell's parameters.
    for ix, en in enumerate(ds["x"].values):
        w = float(ds["y"].values[0])
        top, mu1, stable = _orbit_mu(tmp_path, {"En": float(en), "omega": w})
        assert not stable
        assert ds["max_multiplier"].values[0, ix] == pytest.approx(top, rel=1e-7)
        assert ds["multiplier_re"].values[0, ix] == pytest.approx(mu1[0], rel=1e-7)
        assert mu1[0] < -1.1  # the flip across the symmetric subspace
        assert "differs" not in str(ds["stability_detail"].values[0, ix])
    # The defaults' cell (Eₙ = 0.3, ω = 1): the real multiplier below −1 of the symmetric P1.
    assert abs(ds["multiplier_im"].values[0, 1]) < 1e-12
    rows = (out / "plane.csv").read_text().splitlines()
    assert rows[0] == "x,y,class,period,lle,stability,max_multiplier"
    assert all(r.split(",")[5] == "unstable" for r in rows[1:])


def test_stable_orbit_not_flagged(tmp_path):
    out = tmp_path / "plane"
    assert _plane(out, STABLE, transient=2000, record=64) == 0
    ds = _load(out)
    periodic = ds["class"].values == 0
    assert periodic.all(), ds["detail"].values
    assert (ds["stability"].values == 1).all(), ds["stability_detail"].values  # stable
    top = ds["max_multiplier"].values
    assert np.all(top < 1.0) and np.all(top > 0.99)  # the slow bearing mode, just inside
    top0, _, stable = _orbit_mu(tmp_path, {"En": float(ds["x"].values[0]),
                                           "omega": float(ds["y"].values[0])})
    assert stable and top[0, 0] == pytest.approx(top0, rel=1e-6)


@pytest.mark.parametrize("extra, words", [
    (["--set", "excitation=2"], "needs time excitation"),
    (["--set", "ensemble_size=4"], "--set ensemble_size"),
    (["--set", "energy_balance=true"], "energy_balance"),
    (["--stability-tol", "-1"], "--stability-tol"),
    (["--stability-tol", "nan"], "--stability-tol"),
])
def test_bad_combinations_refused(tmp_path, capsys, extra, words):
    out = tmp_path / "plane"
    assert _plane(out, DEFAULTS, *extra, transient=10, record=16) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1, err
    assert not out.exists()  # nothing written, not even the folder


def test_resume_keeps_stability(tmp_path):
    out = tmp_path / "plane"
    assert _plane(out, DEFAULTS, "--block", "1x1") == 0
    first = _load(out)
    blocks = out / "blocks"
    kept = (blocks / "block_00000.npz").stat().st_mtime_ns
    (blocks / "block_00001.npz").unlink()
    assert _plane(out, DEFAULTS, "--block", "1x1", "--resume") == 0
    again = _load(out)
    assert (blocks / "block_00000.npz").stat().st_mtime_ns == kept  # not recomputed
    for name in ("stability", "max_multiplier", "multiplier_re", "multiplier_im",
                 "newton_iterations", "stability_detail"):
        assert name in again
        np.testing.assert_array_equal(first[name].values, again[name].values)
    assert (again["stability"].values != 0).all()


# ------------------------------------------------------------------------------------------------
# --overlay


def _curves(folder, x="En", y="omega", rows=None):
    folder.mkdir(parents=True, exist_ok=True)
    lines = rows if rows is not None else [
        "PD,0.285,0.995,0,1,-1.0,0.0", "PD,0.295,1.0,0,1,-1.0,0.0", "PD,0.305,1.005,0,1,-1.0,0.0"]
    (folder / "curves.csv").write_text(
        "type,x,y,curve,period,multiplier_re,multiplier_im\n" + "\n".join(lines) + "\n")
    (folder / "meta.json").write_text(json.dumps({"command": "curves", "x": x, "y": y}))
    return folder / "curves.csv"


def _overlay_plane(out, curves):
    return main(["plane", "CombiningGear", *DEFAULTS, "--transient", "10", "--record", "16",
                 "--workers", "0", "--no-progress", "--lyapunov", "0", "--overlay",
                 str(curves), "--out", str(out)])


def test_overlay_drawn(tmp_path):
    for x, y in (("En", "omega"), ("omega", "En")):  # either way round
        out = tmp_path / f"plane_{x}"
        assert _overlay_plane(out, _curves(tmp_path / f"c_{x}", x, y)) == 0
        assert (out / "plane.png").stat().st_size > 1000
    # The curves change the figure.
    plain = tmp_path / "plain"
    assert main(["plane", "CombiningGear", *DEFAULTS, "--transient", "10", "--record", "16",
                 "--workers", "0", "--no-progress", "--lyapunov", "0", "--out",
                 str(plain)]) == 0
    assert (plain / "plane.png").read_bytes() != (tmp_path / "plane_En" / "plane.png").read_bytes()


@pytest.mark.parametrize("case, words", [
    ("missing", "no such file"),
    ("columns", "no column"),
    ("empty", "holds no curve points"),
    ("number", "line 2"),
    ("params", "the plane is En × omega"),
])
def test_overlay_refused(tmp_path, capsys, case, words):
    if case == "missing":
        curves = tmp_path / "nothing" / "curves.csv"
    elif case == "columns":
        curves = tmp_path / "c" / "curves.csv"
        curves.parent.mkdir()
        curves.write_text("a,b\n1,2\n")
    elif case == "empty":
        curves = _curves(tmp_path / "c", rows=[])
    elif case == "number":
        curves = _curves(tmp_path / "c", rows=["PD,abc,1.0,0,1,-1,0"])
    else:
        curves = _curves(tmp_path / "c", "b", "xi")
    out = tmp_path / "plane"
    assert _overlay_plane(out, curves) == 2
    err = capsys.readouterr().err
    assert "--overlay" in err and words in err, err
    assert not out.exists()


# ------------------------------------------------------------------------------------------------
# The lock of an output folder


def _gear(*argv):
    return subprocess.run([sys.executable, "-m", "gearsim", *argv], capture_output=True,
                          text=True, cwd=REPO_ROOT, timeout=600)


def test_second_run_into_a_held_folder_refused(tmp_path):
    out = tmp_path / "orbit"
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from gearsim.outlock import out_lock\n"
         f"with out_lock({str(out)!r}):\n"
         "    print('held', flush=True); sys.stdin.readline()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        before = sorted(os.listdir(out))
        t0 = time.monotonic()
        r = _gear("orbit", "SpurGearPair", "--set", "Fa=0.2", "--out", str(out))
        assert time.monotonic() - t0 < 60  # at once, not after waiting for the lock
        assert r.returncode == 2, r.stderr
        assert str(out) in r.stderr and f"pid {holder.pid}" in r.stderr, r.stderr
        assert "another run" in r.stderr and r.stderr.count("\n") == 1
        assert sorted(os.listdir(out)) == before  # nothing written
    finally:
        holder.stdin.write("\n")
        holder.stdin.flush()
        holder.wait(30)
    assert not out.exists()  # the holder created the folder and wrote nothing: gone
    r = _gear("orbit", "SpurGearPair", "--set", "Fa=0.2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(out)) == ["orbit.json"]  # the lock leaves nothing in the folder


def test_two_planes_into_one_folder(tmp_path):
    """Two real runs: the second refuses while the first holds the folder; the first
    completes whole."""
    out = tmp_path / "plane"
    argv = ["plane", "CombiningGear", "--x", "En:0.3:1.6:2", "--y", "b:0:0.12:2",
            "--transient", "20000", "--record", "64", "--lyapunov", "0", "--workers", "0",
            "--no-progress", "--out", str(out)]
    first = subprocess.Popen([sys.executable, "-m", "gearsim", *argv], cwd=REPO_ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while holder(out)[0] != first.pid:
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        second = _gear(*argv)
        assert second.returncode == 2, second.stderr
        assert f"pid {first.pid}" in second.stderr and str(out) in second.stderr, second.stderr
        assert "gear plane" in second.stderr, second.stderr  # the holder's command line
    finally:
        stdout, stderr = first.communicate(timeout=900)
    assert first.returncode == 0, stderr
    assert {"plane.nc", "plane.csv", "plane.png", "blocks"} <= set(os.listdir(out))
    assert not [n for n in os.listdir(out) if n.startswith(".")]  # no lock file left


# ------------------------------------------------------------------------------------------------
# The index page lists a continuation's bifurcations


def test_report_lists_a_continuations_bifurcations(tmp_path):
    from gearsim.store.report import write_index

    out = tmp_path / "continue"
    spur = REPO_ROOT / "target" / "fmu" / "SpurGearPair.fmu"
    assert main(["continue", str(spur), "--param", "omega:0.85:0.95", "--transient", "300",
                 "--quiet", "--out", str(out)]) == 0
    page = write_index(tmp_path).read_text()
    assert "continuation (bifurcations)" in page and "fold: 2, grazing: 1" in page, page
    assert "continue/branch.png" in page
    values = [r.split(",")[:3] for r in (out / "bifurcations.csv").read_text().splitlines()[1:]]
    for kind, value, period in values:
        assert f"{kind} at {float(value):.6g} (Period-{period})" in page


def test_newton_failures_are_flagged_not_silent(tmp_path, capsys, monkeypatch):
    """A Newton that cannot converge (here: a tolerance no orbit meets, one iteration)
    flags the cell ``newton_failed`` with the reason, counted in the summary."""
    from gearsim.orbits import floquet

    monkeypatch.setattr(floquet, "NEWTON_TOL", 0.0)
    monkeypatch.setattr(floquet, "NEWTON_MAX_ITER", 1)
    out = tmp_path / "plane"
    assert _plane(out, DEFAULTS, "--ensemble", "1") == 0
    assert "unstable 0, Newton failed 2" in capsys.readouterr().out
    ds = _load(out)
    assert (ds["stability"].values == 3).all()
    assert np.isnan(ds["max_multiplier"].values).all()
    for d in ds["stability_detail"].values.ravel():
        assert "Newton did not converge (iteration limit 1 reached)" in str(d), d
    rows = (out / "plane.csv").read_text().splitlines()[1:]
    assert all(r.split(",")[5:] == ["newton_failed", "nan"] for r in rows), rows
