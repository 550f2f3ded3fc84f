"""Tests of the parameter plane (``gearsim.studies.plane.run_plane``, ``./scripts/gear plane``) on the packaged CombiningGear FMU.

Small planes (a few cells, 150 transient + 64 recorded periods at 32 substeps per period), so
the whole module takes seconds of simulation; most of its time is dask start-up. Checked:

- cell centres START + (i + ½)(STOP − START)/N and serpentine order in blocks;
- a plane on a two-worker cluster equals the same plane computed serially, for fixed and
  continuation initial states (results must not depend on the number of workers);
- a plane whose client is killed mid-run (SIGKILL on the CLI's process group) and resumed with
  ``--resume`` equals the uninterrupted plane, with every block computed once (block log);
- a plane one of whose dask workers is killed mid-run (SIGKILL of the worker process; its nanny
  starts a new one and the scheduler gives the lost task to a live worker) completes by itself
  and equals the uninterrupted plane, every block written exactly once, no cell failed;
- diverging cells (a huge load torque TL) are ``failed`` with the FMU's message and the plane
  completes, also when continuation has to restart after them;
- ``plane.csv`` has exactly the columns ``x,y,class,period,lle``.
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

from gearfmu import fmu_path

from gearsim.compute.cells import LLE_WARMUP
from gearsim.compute.grid import CLASS_CODE, CLASSES, Axis, make_blocks
from gearsim.paths import REPO_ROOT
from gearsim.store.plane_files import load_plane
from gearsim.studies.plane import run_plane

SCRIPTS = REPO_ROOT / "scripts"

FAST = dict(transient=150, record=64, settings={"steps_per_period": 32}, lyapunov=2,
            progress=False)
X, Y = "En:0.3:1.6:4", "b:0:0.12:3"
COMPARED = ("class", "category", "period", "lle", "samples", "message")


@pytest.fixture(scope="module")
def fmu() -> str:
    path = fmu_path()
    if not path.is_file():
        pytest.fail(f"{path} not found: run ./scripts/package first", pytrace=False)
    return str(path)


@pytest.fixture(scope="module")
def cluster():
    """A two-worker LocalCluster (one process, one thread each), shared by the module's tests
    and reached through its address, as ``--scheduler`` would."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as c:
        yield c.scheduler_address


def assert_same_plane(a, b) -> None:
    np.testing.assert_array_equal(a["x"].values, b["x"].values)
    np.testing.assert_array_equal(a["y"].values, b["y"].values)
    for name in COMPARED:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def read_csv(path: pathlib.Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


# --------------------------------------------------------------------------------------------


def test_axis_centres_and_serpentine_blocks():
    axis = Axis.parse("En:0.3:1.6:4")
    np.testing.assert_allclose(axis.centres, 0.3 + (np.arange(4) + 0.5) * 1.3 / 4, rtol=0,
                               atol=1e-15)
    assert Axis.parse("TL:3:-1:2").centres.tolist() == [2.0, 0.0]
    with pytest.raises(ValueError):
        Axis.parse("En:0.3:1.6")
    blocks = make_blocks(3, 5, 2, 3)
    assert [(b.iy0, b.iy1, b.ix0, b.ix1) for b in blocks] == [
        (0, 2, 0, 3), (0, 2, 3, 5), (2, 3, 0, 3), (2, 3, 3, 5)]
    assert blocks[0].cells() == [(0, 0), (0, 1), (0, 2), (1, 2), (1, 1), (1, 0)]
    assert sum(b.size for b in blocks) == 15


@pytest.mark.parametrize("init, block", [("fixed", None), ("continuation", "2x2")])
def test_cluster_equals_serial(fmu, cluster, tmp_path, init, block):
    serial = run_plane(fmu, X, Y, init=init, block=block, workers=0,
                             out=tmp_path / "serial", **FAST)
    spread = run_plane(fmu, X, Y, init=init, block=block, scheduler=cluster,
                             out=tmp_path / "cluster", **FAST)
    assert_same_plane(serial, spread)
    assert read_csv(tmp_path / "serial" / "plane.csv") == \
        read_csv(tmp_path / "cluster" / "plane.csv")
    assert spread.attrs["init"] == init
    assert spread.attrs["block_shape"] == (block or "1x4")
    assert spread.sizes == {"y": 3, "x": 4, "sample": 16, "column": 4}
    classes = set(spread["class"].values.ravel().tolist())
    assert classes <= set(range(len(CLASSES)))
    assert CLASS_CODE["failed"] not in classes  # ordinary cells run
    # The store reloads to the same content, with every setting as an attribute.
    back = load_plane(tmp_path / "cluster")
    assert_same_plane(spread, back)
    assert back.attrs["set_steps_per_period"] == 32
    assert back.attrs["transient_periods"] == 150 and back.attrs["record_periods"] == 64
    assert (tmp_path / "cluster" / "plane.png").stat().st_size > 10_000


def _gear_command(fmu: str, out: pathlib.Path, *extra: str) -> list[str]:
    return [str(SCRIPTS / "gear"), "plane", fmu, "--x", "En:0.3:1.6:6", "--y", "b:0:0.12:4",
            "--transient", "1000", "--record", "64", "--set", "steps_per_period=64",
            "--lyapunov", "2", "--block", "1x1", "--workers", "2", "--no-progress",
            "--out", str(out), *extra]


def _written(log: pathlib.Path) -> list[str]:
    return [line.split()[1] for line in log.read_text().splitlines()
            if line.startswith("written ")]


def test_killed_plane_resumes_without_loss_or_recomputation(fmu, tmp_path):
    out = tmp_path / "killed"
    blocks_dir = out / "blocks"
    total = 6 * 4
    proc = subprocess.Popen(_gear_command(fmu, out), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list(blocks_dir.glob("block_*.npz"))) >= 2:
                break
            time.sleep(0.005)
    finally:
        # Kill the client and everything it started (its LocalCluster) without warning.
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        stderr = proc.communicate()[1].decode(errors="replace")
    on_disk = sorted(p.name for p in blocks_dir.glob("block_*.npz"))
    assert 1 <= len(on_disk) < total, f"kill came too late or too early: {on_disk}\n{stderr}"
    written_before = _written(blocks_dir / "log.txt")
    assert set(written_before) <= set(on_disk)

    done = subprocess.run(_gear_command(fmu, out, "--resume"), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    log = (blocks_dir / "log.txt").read_text().splitlines()
    runs = [line for line in log if line.startswith("run ")]
    assert len(runs) == 2
    assert f"finished={len(on_disk)} pending={total - len(on_disk)}" in runs[1]
    written = _written(blocks_dir / "log.txt")
    after_resume = written[len(written_before):]
    # No block computed twice, none lost: the resumed run wrote exactly the missing ones.
    assert len(set(written)) == len(written)
    assert sorted(after_resume) == sorted(set(f"block_{i:05d}.npz" for i in range(total))
                                          - set(on_disk))
    assert len(list(blocks_dir.glob("block_*.npz"))) == total

    reference = run_plane(fmu, "En:0.3:1.6:6", "b:0:0.12:4", transient=1000, record=64,
                                settings={"steps_per_period": 64}, lyapunov=2, block="1x1",
                                workers=0, out=tmp_path / "reference", progress=False)
    resumed = load_plane(out)
    assert_same_plane(reference, resumed)
    rows = read_csv(out / "plane.csv")
    assert rows[0] == ["x", "y", "class", "period", "lle"]
    assert len(rows) == 1 + total
    assert rows == read_csv(tmp_path / "reference" / "plane.csv")


# The replacement worker a nanny starts asks for the default dashboard port, busy on a shared
# machine; harmless.
@pytest.mark.filterwarnings("ignore:Port 8787 is already in use")
def test_a_killed_worker_is_replaced_and_the_plane_completes(fmu, tmp_path):
    import threading

    from distributed import Client, LocalCluster

    x, y, total = "En:0.3:1.6:6", "b:0:0.12:4", 24
    opts = dict(transient=1500, record=64, settings={"steps_per_period": 64}, lyapunov=2,
                block="1x1", progress=False)
    out = tmp_path / "workerkill"
    blocks_dir = out / "blocks"
    result: dict = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        pids = client.run(os.getpid)  # worker address -> pid of the worker process
        victim = sorted(pids.values())[0]

        def run():
            try:
                result["ds"] = run_plane(fmu, x, y, scheduler=cluster.scheduler_address,
                                               out=out, **opts)
            except BaseException as exc:  # noqa: BLE001 - reported below
                result["error"] = exc

        thread = threading.Thread(target=run)
        thread.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and thread.is_alive():
            if len(list(blocks_dir.glob("block_*.npz"))) >= 3:
                break
            time.sleep(0.005)
        at_kill = len(list(blocks_dir.glob("block_*.npz")))
        os.kill(victim, signal.SIGKILL)
        thread.join(timeout=180)
        assert not thread.is_alive(), "the plane did not finish after the worker was killed"
        after = client.run(os.getpid)
        # The kill hit work in progress: some block's task went to 'processing' twice (on the
        # victim, then on a live worker) — yet it is written once below.
        starts: dict[str, int] = {}
        for t in cluster.scheduler.transition_log:
            if t.finish == "processing" and str(t.key).startswith("plane-"):
                starts[t.key] = starts.get(t.key, 0) + 1
        rerun = sorted(k for k, n in starts.items() if n > 1)
    assert "error" not in result, result.get("error")
    assert 3 <= at_kill < total, f"kill came too late or too early: {at_kill} blocks"
    assert victim not in after.values() and len(after) == 2, "the nanny did not replace it"
    assert rerun, "no task was running on the killed worker"

    written = _written(blocks_dir / "log.txt")
    assert len(written) == len(set(written)) == total, "a block written twice or not at all"
    ds = result["ds"]
    assert (ds["class"].values != CLASS_CODE["failed"]).all(), ds["message"].values

    reference = run_plane(fmu, x, y, workers=0, out=tmp_path / "reference", **opts)
    assert_same_plane(reference, ds)
    assert read_csv(out / "plane.csv") == read_csv(tmp_path / "reference" / "plane.csv")


def test_resume_refuses_a_different_plane(fmu, tmp_path):
    run_plane(fmu, "En:0.3:1.6:2", "b:0:0.12:1", workers=0, out=tmp_path, **FAST)
    with pytest.raises(ValueError, match="different plane"):
        run_plane(fmu, "En:0.3:1.6:2", "b:0:0.12:1", workers=0, out=tmp_path,
                        resume=True, **{**FAST, "record": 65})


@pytest.mark.parametrize("init", ["fixed", "continuation"])
def test_diverging_cells_fail_and_the_plane_completes(fmu, tmp_path, init):
    # Row 0 at TL = 2e15 N·m diverges; row 1 at TL = 0 runs (in continuation after a restart).
    ds = run_plane(fmu, "En:0.3:1.6:3", "TL:3e15:-1e15:2", init=init, block="2x3",
                         workers=0, out=tmp_path, **FAST)
    failed = CLASS_CODE["failed"]
    codes = ds["class"].values
    assert (codes[0] == failed).all()
    assert (codes[1] != failed).all()
    for message in ds["message"].values[0]:
        assert "diverged" in message  # the FMU's own log message travels with the error
    assert all(m == "" for m in ds["message"].values[1])
    assert np.isnan(ds["lle"].values[0]).all() and np.isfinite(ds["lle"].values[1]).all()
    rows = read_csv(tmp_path / "plane.csv")
    assert rows[0] == ["x", "y", "class", "period", "lle"]
    assert [r[2] for r in rows[1:4]] == ["failed"] * 3
    assert (tmp_path / "plane.png").is_file()


def test_lyapunov_for_aperiodic_cells_only_keeps_every_class_and_sample(fmu, tmp_path):
    # A corner of the En × b plane with periodic and chaotic cells (model.md §8 defaults).
    # The perturbation is switched on only where used, so every sample is the same bit for bit
    # (the reference trajectory does not see it); λ₁ is then measured over the second half of
    # the window, so it differs slightly from the whole window's, not in sign.
    x, y = "En:0.3:0.6:4", "b:0.03:0.09:2"
    opts = dict(FAST, transient=600, record=256, workers=0)
    everything = run_plane(fmu, x, y, out=tmp_path / "all", **opts)
    lazy = run_plane(fmu, x, y, out=tmp_path / "lazy", lyapunov_cells="aperiodic", **opts)
    for name in ("class", "category", "period", "samples", "message"):
        np.testing.assert_array_equal(everything[name].values, lazy[name].values, err_msg=name)
    periodic = everything["class"].values == CLASS_CODE["P"]
    assert periodic.any() and (~periodic).any(), "the corner should hold both kinds of cell"
    assert np.isnan(lazy["lle"].values[periodic]).all()
    assert (lazy["lle_window"].values[periodic] == 0).all()
    assert (everything["lle_window"].values == 256).all()
    codes = lazy["class"].values
    told = (codes == CLASS_CODE["QP"]) | (codes == CLASS_CODE["chaos"])
    assert told.any()
    assert (lazy["lle_window"].values[told] == 128 - LLE_WARMUP).all()
    with_lle = np.isfinite(lazy["lle"].values)
    assert (with_lle == (lazy["lle_window"].values > 0)).all()
    a, b = everything["lle"].values[with_lle], lazy["lle"].values[with_lle]
    assert (np.sign(a) == np.sign(b)).all() and np.allclose(a, b, rtol=0.5), (a, b)
    # Continuation works too (no second run from the start is needed any more).
    cont = run_plane(fmu, x, y, out=tmp_path / "cont", init="continuation",
                           lyapunov_cells="aperiodic", **opts)
    assert (cont["class"].values != CLASS_CODE["failed"]).all()


def test_a_plane_one_process_does_faster_runs_serially_by_itself(fmu, tmp_path):
    from gearsim.distribute import serial_is_faster

    # A 2-cell plane: no cluster unless --workers asks for one; the progress line says so.
    cmd = [str(SCRIPTS / "gear"), "plane", fmu, "--x", "En:0.1:0.6:2", "--y", "omega:0.7:0.9:1",
           "--transient", "10", "--record", "40", "--out", str(tmp_path / "auto")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "serial (chosen" in r.stderr and "--workers N forces one" in r.stderr, r.stderr
    assert load_plane(tmp_path / "auto").attrs["cluster"].startswith("serial (chosen")
    forced = subprocess.run(cmd[:-1] + [str(tmp_path / "forced"), "--workers", "2"],
                            capture_output=True, text=True, timeout=300)
    assert forced.returncode == 0, forced.stderr
    assert "serial (chosen" not in forced.stderr
    assert load_plane(tmp_path / "forced").attrs["cluster"] == "LocalCluster(2 workers)"
    assert read_csv(tmp_path / "auto" / "plane.csv") == read_csv(tmp_path / "forced" / "plane.csv")
    # ./scripts/run's plane (24 x 18 cells, 1756 periods, λ₁) is worth a cluster of two.
    assert not serial_is_faster(24 * 18, 1756, lyapunov=True, workers=2)[0]
    assert serial_is_faster(24 * 18, 1756, lyapunov=True, workers=1)[0]


def test_a_plane_of_several_blocks_runs_on_threads_in_one_process(fmu, tmp_path):
    """Without --workers a plane of several blocks runs in this process on a thread per core
    (one FMU instance per thread), says so, and gives what one thread gives, bit for bit."""
    from gearsim.distribute import default_workers

    if default_workers() < 2:
        pytest.skip("one core: a plane runs on one thread")
    cmd = [str(SCRIPTS / "gear"), "plane", fmu, "--x", "En:0.1:0.6:4", "--y", "omega:0.7:0.9:2",
           "--transient", "20", "--record", "40", "--block", "1x2", "--set",
           "steps_per_period=32"]
    r = subprocess.run(cmd + ["--out", str(tmp_path / "threads")], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "2 threads (chosen" in r.stderr and "--workers N forces one" in r.stderr, r.stderr
    threads = load_plane(tmp_path / "threads")
    assert threads.attrs["cluster"].startswith("one process, 2 threads (chosen")
    serial = subprocess.run(cmd + ["--out", str(tmp_path / "serial"), "--workers", "0"],
                            capture_output=True, text=True, timeout=300)
    assert serial.returncode == 0, serial.stderr
    assert "threads" not in serial.stderr
    one = load_plane(tmp_path / "serial")
    assert one.attrs["cluster"] == "serial"
    for name in COMPARED:
        np.testing.assert_array_equal(threads[name].values, one[name].values, err_msg=name)


def _nc_description(path: pathlib.Path) -> list[tuple]:
    """Everything of a NetCDF file netCDF4 shows (format, dimensions, global and variable
    attributes with their types, each variable's type, dimensions, storage and values), but
    the attributes and the variable that hold timings."""
    import netCDF4

    timing = {"created", "wall_seconds_last_run"}
    out: list[tuple] = []
    with netCDF4.Dataset(path) as nc:
        out.append(("format", nc.data_model, nc.disk_format))
        out.append(("dims", [(k, len(d), d.isunlimited()) for k, d in nc.dimensions.items()]))
        out += [("attr", a, type(nc.getncattr(a)).__name__, repr(nc.getncattr(a)))
                for a in nc.ncattrs() if a not in timing]
        for name, v in nc.variables.items():
            out.append(("var", name, str(v.dtype), v.dimensions, repr(v.filters()),
                        repr(v.chunking()), v.endian()))
            out += [("var attr", name, a, type(v.getncattr(a)).__name__, repr(v.getncattr(a)))
                    for a in v.ncattrs()]
            if name != "seconds":
                v.set_auto_maskandscale(False)
                out.append(("values", name, repr(np.asarray(v[...]).tolist())))
    return out


def test_the_plane_file_without_xarray_is_the_file_xarray_writes(fmu, tmp_path):
    """The command line writes plane.nc from its PlaneData through netCDF4 alone; the file is
    the one xarray writes for the same plane's Dataset, variable by variable and attribute by
    attribute, and loads as the identical Dataset."""
    import xarray as xr

    from gearsim.store.plane_files import write_netcdf

    plane = run_plane(fmu, "En:0.3:1.6:3", "TL:3e15:-1e15:2", block="1x2", workers=0,
                      out=tmp_path / "run", xarray=False, figure=False, **FAST)
    assert not isinstance(plane, xr.Dataset)
    ds = plane.to_xarray()
    assert set(plane["message"].values.ravel()) != {""}  # failed cells carry text
    write_netcdf(ds, tmp_path / "xarray.nc")
    assert _nc_description(tmp_path / "run" / "plane.nc") == \
        _nc_description(tmp_path / "xarray.nc")
    a, b = load_plane(tmp_path / "run"), xr.open_dataset(tmp_path / "xarray.nc").load()
    assert a.identical(b)
    assert a.identical(ds.assign_attrs(created=a.attrs["created"]))
