"""Basins of attraction (``gear basins``, gearsim.studies.basins, gearsim.compute.attractors).

- SpurGearPair inside its hysteresis loop (ζ = 0.05, F_m = 0.1, F_a = 0.05, Ω = 0.76: between
  the jump-down frequency ≈ 0.71 and the contact-loss frequency 0.8206, test_spur.py) has two
  coexisting Period-1 orbits, the no-impact one (its Poincaré point on the circle of the
  analytic amplitude A = F_a Ω²/√((1 − Ω²)² + (2ζΩ)²) about the static deflection 1 + F_m) and
  the impacting one: a basin map finds both, each with a non-empty basin, and labels them
  apart although both are Period-1 with λ₁ ≈ −ζ;
- the matching on synthetic samples: distinct Period-1 (and Period-2) orbits are distinct
  attractors, one cycle seen in another phase is one, two samplings of one chaotic set are one,
  disjoint clouds are two, windows that sampled parts of one chaotic set are merged into it,
  unconverged and failed cells belong to none;
- a basin map whose client is killed mid-run and resumed with ``--resume`` equals the
  uninterrupted map, every block computed once;
- bad options are refused in one line with exit status 2 before anything is written.
"""

from __future__ import annotations

import csv
import os
import pathlib
import signal
import subprocess
import time

import numpy as np
import pytest

from gearsim.compute.attractors import (FAILED, UNCONVERGED, identify, same_cloud, same_cycle,
                                       within_cloud)
from gearsim.compute.grid import CLASS_CODE
from gearsim.paths import REPO_ROOT
from gearsim.store.basins_files import load_basins
from gearsim.studies.basins import run_basins

SPUR = REPO_ROOT / "target" / "fmu" / "SpurGearPair.fmu"
GEAR = REPO_ROOT / "target" / "fmu" / "CombiningGear.fmu"
ZETA, FM, FA, OMEGA = 0.05, 0.1, 0.05, 0.76
LOOP = {"zeta": ZETA, "Fm": FM, "Fa": FA, "alpha": 0.0, "omega": OMEGA, "steps_per_period": 64}
X, Y = "x:0:1.5:6", "x_rate:-1.2:0.3:6"
FAST = dict(transient=300, record=64, settings=LOOP, progress=False)
COMPARED = ("class", "period", "lle", "samples", "basin", "attractor_class", "attractor_period",
            "attractor_lle", "attractor_cells", "attractor_points")


@pytest.fixture(scope="module")
def spur() -> str:
    if not SPUR.is_file():
        pytest.fail(f"{SPUR} not found: run ./scripts/package first", pytrace=False)
    return str(SPUR)


def read_csv(path: pathlib.Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def assert_same_basins(a, b) -> None:
    for name in COMPARED:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def amplitude(W: float) -> float:
    return FA * W**2 / np.sqrt((1.0 - W**2) ** 2 + (2.0 * ZETA * W) ** 2)


# --------------------------------------------------------------------------------------------
# Two known attractors


def test_two_period_1_orbits_inside_the_hysteresis_loop(spur, tmp_path):
    out = tmp_path / "loop"
    ds = run_basins(spur, X, Y, out=out, workers=0, **FAST)
    assert ds.sizes["attractor"] == 2
    assert list(ds["attractor_class"].values) == ["P", "P"]
    assert list(ds["attractor_period"].values) == [1, 1]
    cells = ds["attractor_cells"].values
    basin = ds["basin"].values
    assert all(cells > 0) and cells.sum() == basin.size  # every start reached one of them
    for i in range(2):
        assert np.sum(basin == i) == cells[i]
    # λ₁ = −ζ on both (complex multipliers; each measured on its first cell).
    np.testing.assert_allclose(ds["attractor_lle"].values, -ZETA, atol=2e-3)
    # Which is which: the no-impact orbit's Poincaré point lies on the analytic circle.
    pts = ds["attractor_points"].values[:, 0, :]
    amp = np.hypot(pts[:, 0] - 1.0 - FM, pts[:, 1] / OMEGA)
    no_impact = np.abs(amp / amplitude(OMEGA) - 1.0) < 1e-4
    assert no_impact.sum() == 1, (amp, amplitude(OMEGA))
    impacting = pts[~no_impact][0]
    assert abs(impacting[0] - pts[no_impact][0][0]) > 0.2  # far apart: not one orbit
    # Every cell's last sample is its attractor's point.
    last = ds["samples"].values[:, :, -1, :]
    for i in range(2):
        np.testing.assert_allclose(last[basin == i], np.broadcast_to(pts[i], last[basin == i]
                                                                     .shape), atol=1e-9)
    # The files.
    rows = read_csv(out / "basins.csv")
    assert rows[0] == ["x", "y", "attractor", "class", "period", "lle"]
    assert len(rows) == 1 + 36 and {r[2] for r in rows[1:]} == {"A1", "A2"}
    atts = read_csv(out / "attractors.csv")
    assert atts[0][:8] == ["attractor", "class", "period", "lle", "cells", "fraction", "x", "y"]
    assert atts[0][8:] == ["x_low", "x_high", "x_rate_low", "x_rate_high"]
    assert [r[:3] for r in atts[1:]] == [["A1", "P", "1"], ["A2", "P", "1"]]
    assert [int(r[4]) for r in atts[1:]] == list(cells)
    assert (out / "basins.png").stat().st_size > 10_000
    assert_same_basins(ds, load_basins(out))
    # The index page lists the attractors with their basins.
    from gearsim.store.report import write_index

    page = write_index(tmp_path).read_text()
    assert "basins (attractors)" in page and "loop/basins.png" in page
    assert f"A1 P1 (λ₁ = {ds['attractor_lle'].values[0]:+.3g}): {cells[0]} cells" in page


def test_cells_equal_a_plane_over_the_start_values(spur, tmp_path):
    """The cells are the plane machinery's: a plane over the same two start values gives the
    same classes and samples (the basin map adds the attractors)."""
    from gearsim.studies.plane import run_plane

    basins = run_basins(spur, "x:0:1.5:3", "x_rate:-1.2:0.3:2", out=tmp_path / "b", workers=0,
                        lyapunov_cells="all", keep_samples=16, figure=False, **FAST)
    plane = run_plane(spur, "x:0:1.5:3", "x_rate:-1.2:0.3:2", out=tmp_path / "p", workers=0,
                      observe="x", figure=False, **FAST)
    for name in ("class", "period", "lle", "samples"):
        np.testing.assert_array_equal(basins[name].values, plane[name].values, err_msg=name)


# --------------------------------------------------------------------------------------------
# Matching


def _grid(cells):
    """ny = 1 row of cells [(class, period, lle, samples)] as identify's arrays."""
    n = max(len(c[3]) for c in cells)
    codes = np.array([[CLASS_CODE[c[0]] for c in cells]])
    periods = np.array([[c[1] for c in cells]])
    lle = np.array([[c[2] for c in cells]], dtype=float)
    samples = np.full((1, len(cells), n, 2), np.nan)
    for i, c in enumerate(cells):
        samples[0, i, n - len(c[3]):, :] = c[3]
    return codes, periods, lle, samples


def test_distinct_period_1_orbits_are_distinct_attractors():
    a = np.tile([1.166, 0.009], (16, 1))
    b = np.tile([0.828, 0.154], (16, 1))
    a2 = a + 1e-6  # the same orbit, another start's rounding
    near = a + [0.05, 0.0]  # 0.05 / 1.166 = 4 % of the largest amplitude: another orbit
    codes, periods, lle, samples = _grid([("P", 1, -0.05, a), ("P", 1, -0.05, b),
                                          ("P", 1, -0.05, a2), ("P", 1, -0.05, near)])
    res = identify(codes, periods, lle, samples)
    assert len(res.attractors) == 3
    assert res.labels[0, 0] == res.labels[0, 2] != res.labels[0, 1]
    assert res.labels[0, 3] not in (res.labels[0, 0], res.labels[0, 1])
    assert [att.label for att in res.attractors] == ["P1", "P1", "P1"]
    assert res.attractors[0].cells == 2 and res.attractors[0].first == (0, 0)


def test_a_cycle_in_another_phase_is_one_attractor_and_periods_are_kept_apart():
    cycle = np.array([[0.3, 0.1], [-0.2, 0.4]])
    p = np.tile(cycle, (8, 1))
    q = np.roll(p, 1, axis=0)  # ended one period later: the same two points, swapped
    other = np.tile(cycle + [0.0, 0.2], (8, 1))
    fixed = np.tile([0.3, 0.1], (16, 1))  # one of the cycle's points as a Period-1
    codes, periods, lle, samples = _grid([("P", 2, 0.0, p), ("P", 2, 0.0, q),
                                          ("P", 2, 0.0, other), ("P", 1, 0.0, fixed)])
    res = identify(codes, periods, lle, samples)
    assert res.labels[0, 0] == res.labels[0, 1]
    assert len({int(v) for v in res.labels[0]}) == 3
    assert same_cycle(p[-2:], q[-2:]) and not same_cycle(p[-2:], other[-2:])


def henon(n: int, start: tuple[float, float], skip: int = 200) -> np.ndarray:
    x, y = start
    out = []
    for i in range(n + skip):
        x, y = 1.0 - 1.4 * x * x + y, 0.3 * x
        if i >= skip:
            out.append((x, y))
    return np.array(out)


def test_chaotic_clouds_match_by_overlap_and_distinct_clouds_do_not():
    a = henon(128, (0.1, 0.1))
    b = henon(128, (-0.3, 0.05))  # the same attractor, other points of it
    far = a * 0.2 + [3.0, 0.0]  # a distinct (smaller, shifted) set
    shrunk = 0.6 * a  # boxes overlapping by 60 %, but not one set
    assert same_cloud(a, b) and not same_cloud(a, far) and not same_cloud(a, shrunk)
    assert within_cloud(a[a[:, 0] > 0.3], b)  # a part of the attractor lies on it
    codes, periods, lle, samples = _grid([("chaos", 0, 0.4, a), ("QP", 0, 0.0, b),
                                          ("chaos", 0, 0.4, far), ("chaos", 0, 0.4, shrunk),
                                          ("unconverged", 0, np.nan, a),
                                          ("failed", 0, np.nan, np.full((4, 2), np.nan))])
    res = identify(codes, periods, lle, samples)
    assert res.labels[0, 0] == res.labels[0, 1]  # QP and chaos cells of one set: one attractor
    assert len({int(v) for v in res.labels[0, :4]}) == 3
    assert res.labels[0, 4] == UNCONVERGED and res.labels[0, 5] == FAILED
    first = res.attractors[int(res.labels[0, 0])]
    assert first.cls == "chaos" and first.cells == 2 and first.lle == pytest.approx(0.2)


# --------------------------------------------------------------------------------------------
# Resume


def _gear(*args: str) -> list[str]:
    return [str(REPO_ROOT / ".venv" / "bin" / "gear"), *args]


def _basins_command(fmu: str, out: pathlib.Path, *extra: str) -> list[str]:
    sets = [f"{k}={v}" for k, v in LOOP.items()]
    return _gear("basins", fmu, "--x", X, f"--y={Y}", "--set", *sets, "--transient", "300",
                 "--record", "64", "--block", "1x1", "--workers", "0", "--no-progress",
                 "--out", str(out), *extra)


def _written(log: pathlib.Path) -> list[str]:
    return [line.split()[1] for line in log.read_text().splitlines()
            if line.startswith("written ")]


def test_a_killed_basin_map_resumes_to_the_same_result(spur, tmp_path):
    out = tmp_path / "killed"
    blocks_dir = out / "blocks"
    total = 36
    proc = subprocess.Popen(_basins_command(spur, out), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list(blocks_dir.glob("block_*.npz"))) >= 3:
                break
            time.sleep(0.005)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        stderr = proc.communicate()[1].decode(errors="replace")
    on_disk = sorted(p.name for p in blocks_dir.glob("block_*.npz"))
    assert 1 <= len(on_disk) < total, f"kill came too late or too early: {on_disk}\n{stderr}"
    assert not (out / "basins.nc").exists()
    # The kill may fall between a block's rename and its log line: a block can be on disk
    # without a line, never the other way round.
    written_before = _written(blocks_dir / "log.txt")
    assert set(written_before) <= set(on_disk)
    done = subprocess.run(_basins_command(spur, out, "--resume"), capture_output=True,
                          text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    assert "A1: P1" in done.stdout and "A2: P1" in done.stdout
    written = _written(blocks_dir / "log.txt")
    after_resume = written[len(written_before):]
    # None computed twice, none lost: the resumed run wrote exactly the missing blocks.
    assert len(set(written)) == len(written)
    assert sorted(after_resume) == sorted({f"block_{i:05d}.npz" for i in range(total)}
                                          - set(on_disk))
    assert len(list(blocks_dir.glob("block_*.npz"))) == total

    reference = run_basins(spur, X, Y, out=tmp_path / "reference", workers=0, block="1x1",
                           **FAST)
    assert_same_basins(reference, load_basins(out))
    for name in ("basins.csv", "attractors.csv"):
        assert read_csv(out / name) == read_csv(tmp_path / "reference" / name), name


# --------------------------------------------------------------------------------------------
# Refusals


BAD = [
    (["--x", "omega:0.5:1:4", "--y=x_rate:-1:1:4"],
     "gear basins: --x: omega:0.5:1:4: a start value of a state"),
    (["--x", "x:0:1:4", "--y=x_rate:-1:1:4", "--tie", "x_rate=x"],
     "gear basins: --tie: x_rate=x: a variable that is not an axis"),
    (["--x", "x:0:1:4", "--y=x_rate:-1:1:4", "--tie", "zeta=x"],
     "gear basins: --tie: zeta=x: a start value of a state"),
    (["--x", "x:0:1:4", "--y=x_rate:-1:1:4", "--tie", "x_rate"],
     "gear basins: --tie: x_rate: NAME=AXIS"),
    (["--x", "x:0:1:4", "--y=x_rate:-1:1:4", "--set", "x=0.5"],
     "gear basins: --set x: 0.5: a variable that is neither an axis nor tied"),
    (["--x", "x:0:1:4", "--y=x_rate:-1:1:4", "--match-tol", "0"],
     "gear basins: --match-tol: 0: a finite number in (0, 1]"),
    (["--x", "x:0:1:4", "--y=x_rate:-1:1:4", "--cloud-tol", "nan"],
     "gear basins: --cloud-tol: nan:"),
    (["--x", "0:1:4", "--y", "x:-1:1:4"],
     "gear basins: --y: x:-1:1:4: an axis over another variable than --x (x)"),
    (["--x", "x:0:1:0", "--y=x_rate:-1:1:4"], "gear basins: --x: x:0:1:0: NAME:START:STOP:N"),
    (["--x", "x:0:1:4", "--y=x_rate:-1:1:4", "--record", "100", "--keep-samples", "101"],
     "gear basins: --keep-samples: 101: a whole number in [1, 100]"),
    (["--x", "x:0:1:4", "--y=x_rate:-1:1:4", "--set", "zeta=-1"],
     "gear basins: --set zeta: -1"),
]


@pytest.mark.parametrize("extra,message", BAD, ids=[m.split(": ", 1)[1][:28] for _, m in BAD])
def test_bad_options_are_refused_before_anything_runs(spur, tmp_path, extra, message):
    out = tmp_path / "bad"
    done = subprocess.run(_gear("basins", spur, *extra, "--out", str(out)), capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2, (done.stdout, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), done.stderr
    assert not out.exists()


def test_a_plane_result_is_not_overwritten_by_a_basin_map(spur, tmp_path):
    from gearsim.studies.plane import run_plane

    out = tmp_path / "plane"
    run_plane(spur, "x:0:1.5:2", "x_rate:-1.2:0.3:1", out=out, workers=0, figure=False,
              observe="x", **FAST)
    before = sorted(p.name for p in out.iterdir())
    done = subprocess.run(_gear("basins", spur, "--x", "0:1.5:2", "--y=-1.2:0.3:1", "--out",
                                str(out)), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "a new or empty folder or a previous basins result" in done.stderr
    assert sorted(p.name for p in out.iterdir()) == before


def test_combining_gear_starts_tied_to_the_symmetric_subspace(tmp_path):
    """--tie delta23=delta13 --tie delta23_rate=delta13_rate: every start (hence every sample)
    on the invariant subspace Δ13 = Δ23, Δ13′ = Δ23′."""
    if not GEAR.is_file():
        pytest.fail(f"{GEAR} not found: run ./scripts/package first", pytrace=False)
    ds = run_basins(str(GEAR), "-0.4:0.4:2", "-0.4:0.4:1", out=tmp_path / "sym",
                    ties={"delta23": "delta13", "delta23_rate": "delta13_rate"},
                    transient=20, record=16, settings={"steps_per_period": 32}, workers=0,
                    lyapunov=0, progress=False, figure=False)
    s = ds["samples"].values
    assert ds.attrs["x_axis"].startswith("delta13:") and ds.attrs["y_axis"].startswith(
        "delta13_rate:")
    assert np.all(np.isfinite(s)) and np.ptp(s[..., 0]) > 0
    np.testing.assert_array_equal(s[..., 0], s[..., 2])
    np.testing.assert_array_equal(s[..., 1], s[..., 3])


def test_combining_gear_inside_the_sweeps_hysteresis_loop_has_both_attractors(tmp_path):
    """ω = 0.95, Eₙ = 0.6, inside the hysteresis loop of ./scripts/run's sweep (up: Period-2,
    down: chaos): the first starts of the two basins of that run's map (out/basins), on the
    symmetric subspace where the sweeps run, reach one attractor each."""
    if not GEAR.is_file():
        pytest.fail(f"{GEAR} not found: run ./scripts/package first", pytrace=False)
    ds = run_basins(str(GEAR), "delta13:-0.8:-0.7:1", "delta13_rate:-1:0:2", out=tmp_path / "h",
                    ties={"delta23": "delta13", "delta23_rate": "delta13_rate"},
                    settings={"omega": 0.95, "En": 0.6}, transient=1000, record=128,
                    workers=0, progress=False, figure=False)
    assert ds.sizes["attractor"] == 2 and list(ds["attractor_cells"].values) == [1, 1]
    labels = {str(c) + (str(int(p)) if c == "P" else ""): float(lam) for c, p, lam in zip(
        ds["attractor_class"].values, ds["attractor_period"].values,
        ds["attractor_lle"].values)}
    assert set(labels) == {"P2", "chaos"}, labels
    assert abs(labels["P2"]) < 1e-3 and labels["chaos"] > 0.01, labels
    # The Period-2 is the up sweep's: Δ13 between -0.3456 and 0.4641 (out/sweep/sweep.csv).
    p2 = int(np.nonzero(ds["attractor_class"].values == "P")[0][0])
    low, high = ds["attractor_low"].values[p2, 0], ds["attractor_high"].values[p2, 0]
    assert (low, high) == pytest.approx((-0.3456, 0.4641), abs=2e-4)


def test_notebook_basins_returns_the_dataset_without_files(spur):
    import gearsim

    ds = gearsim.basins(spur, X, Y, workers=0, **{k: v for k, v in FAST.items()
                                                  if k != "progress"})
    assert ds.sizes["attractor"] == 2 and int(ds["attractor_cells"].sum()) == 36


def test_parts_of_one_chaotic_set_are_merged_by_their_pooled_clouds():
    """Cells that each sampled a different part of one attractor (left and right halves of the
    Hénon attractor) found two attractors on their own; pooled with cells that sampled all of
    it, they are one."""
    a = henon(256, (0.1, 0.1))
    left, right = a[a[:, 0] < 0.2][:96], a[a[:, 0] >= 0.2][:96]
    assert not same_cloud(left, right)
    cells = [("chaos", 0, 0.4, left), ("chaos", 0, 0.4, right), ("chaos", 0, 0.4, a[:128]),
             ("chaos", 0, 0.4, henon(128, (0.2, 0.0)))]
    res = identify(*_grid(cells))
    assert len(res.attractors) == 1 and res.attractors[0].cells == 4
    assert res.attractors[0].first == (0, 0)


def test_a_plane_keeps_its_settings_hash_and_a_basin_map_has_its_own():
    import dataclasses

    from gearsim.compute.grid import Axis, PlaneSpec

    plane = PlaneSpec(fmu="f", fmu_sha256="0", model="m", x=Axis.parse("x:0:1:2"),
                      y=Axis.parse("x_rate:0:1:2"), transient=1, record=8, settings=(),
                      init="fixed", block_rows=1, block_cols=2, lyapunov=0, observe="x",
                      eps1=1e-2, eps2=1e-4, kmax=64, keep_samples=8)
    assert "ties" not in plane.key() and "kind" not in plane.key()
    basins = dataclasses.replace(plane, kind="basins")
    tied = dataclasses.replace(basins, ties=(("delta23", "x"),))
    assert basins.key()["kind"] == "basins" and "ties" not in basins.key()
    assert tied.key()["ties"] == [["delta23", "x"]]
    assert len({plane.digest(), basins.digest(), tied.digest()}) == 3
    assert tied.cell_values(1, 0) == {"x": 0.75, "x_rate": 0.25, "delta23": 0.75}
