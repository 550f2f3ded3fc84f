"""The harness as a package: ``gearsim`` is installed (no path edits anywhere), its modules
import one way (each layer only the layers before it; nothing imports the command line), dask
workers load only the compute modules, a command loads only what it needs, and the notebook
API (``gearsim.sweep``, ``gearsim.plane``) returns xarray Datasets that agree with the
command-line machinery."""

from __future__ import annotations

import ast
import json
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import gearsim
from gearfmu import fmu_path
from gearsim.paths import REPO_ROOT

PACKAGE = REPO_ROOT / "scripts" / "gearsim"

#: The layers, lowest first: a module may import its own layer and the layers before it.
LAYERS = (
    ("gearsim.paths", "gearsim.columns", "gearsim.settings", "gearsim.atomic", "gearsim.outlock",
     "gearsim.fmilog", "gearsim.progress", "gearsim.fmu", "gearsim.validate"),
    ("gearsim.compute",),
    ("gearsim.orbits",),
    ("gearsim.store",),
    ("gearsim.distribute",),
    ("gearsim.coupling",),
    ("gearsim.plot",),
    ("gearsim.studies",),
    ("gearsim.presets",),
    ("gearsim",),  # the package itself: the notebook API (gearsim.sweep, gearsim.plane)
    ("gearsim.cli", "gearsim.__main__"),
)
HEAVY = ("dask", "distributed", "xarray", "matplotlib", "netCDF4", "pandas")


def _layer(module: str) -> int:
    for i, names in enumerate(LAYERS):
        for n in names:
            if module == n or (n != "gearsim" and module.startswith(n + ".")):
                return i
    raise AssertionError(f"{module} is in no layer")


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(module: str, path: pathlib.Path) -> set[str]:
    """Every gearsim module ``module`` imports, at the top or inside a function."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "gearsim"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "gearsim":
                continue
            modules = {f"{target}.{a.name}" for a in node.names} & set(_modules())
            if len(modules) == len(node.names):  # ``from .. import atomic``: modules only
                found |= modules
            else:
                found.add(target)
    return found


def test_imports_point_one_way():
    wrong = []
    for module, path in _modules().items():
        for target in _imports(module, path):
            if target.startswith("gearsim.cli") and not module.startswith("gearsim.cli") \
                    and module != "gearsim.__main__":
                wrong.append(f"{module} imports the command line ({target})")
            elif _layer(target) > _layer(module):
                wrong.append(f"{module} (layer {_layer(module)}) imports {target} "
                             f"(layer {_layer(target)})")
    assert not wrong, "\n".join(wrong)


def test_no_path_edits_or_self_probing():
    offenders = []
    for path in sorted((REPO_ROOT / "tests" / "python").glob("*.py")):
        if re.search(r"sys\.path\.(insert|append|extend)\(|sys\.path\s*(\[|\+?=)",
                     path.read_text(encoding="utf-8")):
            offenders.append(f"{path.name}: edits the import path")
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if "find_spec" in text or "import_module(\"gearsim" in text:
            offenders.append(f"{path.name}: probes the package with importlib")
    for path in [REPO_ROOT / "README.md", *sorted((REPO_ROOT / "scripts").rglob("*"))]:
        if path.is_file() and path.suffix in ("", ".md", ".py", ".sh") and \
                "PYTHONPATH=" in path.read_text(encoding="utf-8", errors="replace"):
            offenders.append(f"{path.relative_to(REPO_ROOT)}: sets PYTHONPATH")
    assert not offenders, "\n".join(offenders)


def _loaded_after(code: str) -> set[str]:
    """The top-level packages loaded by ``code`` in a fresh interpreter (plus gearsim's own
    modules, by full name)."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))\n"
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                       timeout=300, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    names = json.loads(r.stdout.strip().splitlines()[-1])
    return {n if n.startswith("gearsim") else n.split(".")[0] for n in names}


def test_the_parser_and_import_gearsim_load_nothing_heavy():
    loaded = _loaded_after("import gearsim\nfrom gearsim.cli import build_parser\n"
                           "build_parser()")
    assert not loaded & {*HEAVY, "numpy", "fmpy"}, loaded & {*HEAVY, "numpy", "fmpy"}


def test_a_dask_worker_loads_only_the_compute_modules(tmp_path):
    code = f"""
from gearsim.compute.cells import compute_block
from gearsim.compute.grid import Axis, PlaneSpec, make_blocks
from gearsim.fmu import file_sha256
fmu = {str(fmu_path())!r}
spec = PlaneSpec(fmu=fmu, fmu_sha256=file_sha256(fmu), model="CombiningGear",
                 x=Axis.parse("En:0.3:1.6:2"), y=Axis.parse("b:0:0.12:1"), transient=20,
                 record=16, settings=(("steps_per_period", 32),), init="fixed", block_rows=1,
                 block_cols=2, lyapunov=2, observe="delta13", eps1=1e-2, eps2=1e-4, kmax=64,
                 keep_samples=4)
res = compute_block(spec, make_blocks(1, 2, 1, 2)[0])
assert len(res["class"]) == 2
"""
    loaded = _loaded_after(code)
    ours = {n for n in loaded if n.startswith("gearsim.")}
    allowed = {"gearsim.paths", "gearsim.settings", "gearsim.atomic", "gearsim.fmilog",
               "gearsim.fmu", "gearsim.columns"}
    assert {n for n in ours if n not in allowed and not n.startswith("gearsim.compute")} \
        == set(), ours
    assert not loaded & set(HEAVY), loaded & set(HEAVY)


def test_a_serial_plane_does_not_load_a_cluster_or_matplotlib(tmp_path):
    """(xarray itself imports dask's configuration when it builds a Dataset, if dask is
    installed; dask.distributed, the cluster, is what a serial plane must not load.)"""
    code = f"""
from gearsim.studies.plane import run_plane
run_plane({str(fmu_path())!r}, "En:0.1:0.6:2", "omega:0.7:0.9:1", transient=10, record=40,
          workers=0, out={str(tmp_path)!r}, progress=False, figure=False)
"""
    loaded = _loaded_after(code)
    assert not loaded & {"distributed", "matplotlib"}, loaded & {"distributed", "matplotlib"}


# ------------------------------------------------------------------------------------------------
# The notebook API (the README's example, on a tiny case)
# ------------------------------------------------------------------------------------------------


def test_notebook_sweep_returns_a_dataset_matching_orbit_diagram():
    from gearsim.compute.sweep import orbit_diagram

    settings = {"En": 0.6, "steps_per_period": 32}
    ds = gearsim.sweep(str(fmu_path()), "omega", [0.90, 0.95, 1.00], transient=50, record=16,
                       settings=settings, direction="both")
    assert ds.sizes == {"point": 6, "sample": 16, "column": 4}
    assert ds["direction"].values.tolist() == ["up"] * 3 + ["down"] * 3
    assert ds["value"].values.tolist() == [0.90, 0.95, 1.00, 1.00, 0.95, 0.90]
    assert ds["column"].values.tolist() == ["delta13", "delta13_rate", "delta23",
                                            "delta23_rate"]
    points = orbit_diagram(str(fmu_path()), "omega", [0.90, 0.95, 1.00], n=16, Ttr=50,
                           settings=settings, direction="both", lyapunov=2)
    np.testing.assert_array_equal(ds["samples"].values,
                                  np.stack([p.samples for p in points]))
    assert ds["class"].values.tolist() == [p.classification.cls for p in points]
    np.testing.assert_array_equal(ds["lle"].values, [p.lle for p in points])
    with pytest.raises(ValueError, match="did you mean"):
        gearsim.sweep(str(fmu_path()), "omega", [0.9], settings={"Enn": 0.6})


def test_notebook_plane_returns_the_dataset_of_run_plane(tmp_path):
    from gearsim.studies.plane import run_plane

    opts = dict(transient=60, record=32, settings={"steps_per_period": 32}, workers=0)
    ds = gearsim.plane(str(fmu_path()), "En:0.3:1.6:3", ("b", 0.0, 0.12, 2), **opts)
    assert ds.sizes["x"] == 3 and ds.sizes["y"] == 2
    ref = run_plane(str(fmu_path()), "En:0.3:1.6:3", "b:0:0.12:2", out=tmp_path,
                    progress=False, **opts)
    for name in ("class", "category", "period", "lle", "samples"):
        np.testing.assert_array_equal(ds[name].values, ref[name].values, err_msg=name)


# ------------------------------------------------------------------------------------------------
# The drivetrain's output names come from one list, checked against the model description
# ------------------------------------------------------------------------------------------------


def test_gear_columns_are_outputs_and_the_ssd_takes_their_units():
    from fmpy import read_model_description

    from gearsim.coupling.drivetrain import (CONNECTIONS, GEAR_COLUMNS, HISTORY_COLUMNS,
                                             check_gear_outputs, recorded_outputs)
    from gearsim.paths import FMU_DIR

    md = read_model_description(str(fmu_path()))
    check_gear_outputs(md)
    assert set(GEAR_COLUMNS) < set(HISTORY_COLUMNS)
    fmus = {m: FMU_DIR / f"{m}.fmu" for m in ("CombiningGear", "Motor", "Shaft", "Load")}
    if not all(p.is_file() for p in fmus.values()):
        pytest.skip("partner FMUs not built (./scripts/package)")
    rec = recorded_outputs(fmus)
    units = {v.name: v.unit for v in md.modelVariables}
    connected = {sc for s, sc, _e, _ec in CONNECTIONS if s == "gear"}
    assert [n for n, _u in rec["gear"]] == [c for c in GEAR_COLUMNS if c not in connected]
    assert all(u == units[n] for n, u in rec["gear"])
    assert dict(rec["gear"])["F13"] == "N" and dict(rec["gear"])["delta13"] is None

    class Fake:  # a gear without one of the history's outputs is refused by name
        modelName = "Fake"
        modelVariables = [v for v in md.modelVariables if v.name != "excitation_work"]

    with pytest.raises(ValueError, match="excitation_work"):
        check_gear_outputs(Fake)


def test_a_serial_plane_from_the_command_line_loads_no_xarray_dask_or_pyplot(tmp_path):
    """``gear plane`` on a 2 × 1 plane (serial by itself) writes plane.nc, plane.csv and
    plane.png without xarray (nor pandas and the parts of dask xarray loads), without dask's
    cluster and without matplotlib in its own process: the start-up those took (about 0.9 s
    of CPU, and matplotlib's half second) cannot come back unnoticed."""
    out = tmp_path / "p"
    code = f"""
import json, sys
from gearsim.cli import main
status = main(["plane", {str(fmu_path())!r}, "--x", "En:0.1:0.2:2", "--y", "omega:0.79:0.81:1",
               "--transient", "10", "--record", "40", "--out", {str(out)!r}])
assert status == 0, status
print(json.dumps(sorted(sys.modules)))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    assert "serial (chosen" in r.stderr, r.stderr
    modules = set(json.loads(r.stdout.strip().splitlines()[-1]))
    for name in ("plane.nc", "plane.csv", "plane.png"):
        assert (out / name).is_file(), name
    tops = {m.split(".")[0] for m in modules}
    heavy = {"xarray", "pandas", "dask", "distributed", "scipy"}
    assert not tops & heavy, tops & heavy
    assert "matplotlib.pyplot" not in modules
    # The file, nothing more: the figure is drawn by the helper process
    # (gearsim.plot.process), so matplotlib is not even imported here.
    assert "netCDF4" in tops and "matplotlib" not in tops, sorted(tops)


def test_a_plane_on_threads_from_the_command_line_loads_no_cluster(tmp_path):
    """``gear plane`` on a plane of several blocks computes them on threads in its own process
    (no --workers): dask's cluster, xarray and pyplot are not loaded."""
    out = tmp_path / "p"
    code = f"""
import json, sys
from gearsim.cli import main
status = main(["plane", {str(fmu_path())!r}, "--x", "En:0.1:0.2:4", "--y", "omega:0.79:0.81:2",
               "--transient", "10", "--record", "40", "--block", "1x2", "--out", {str(out)!r}])
assert status == 0, status
print(json.dumps(sorted(sys.modules)))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    modules = set(json.loads(r.stdout.strip().splitlines()[-1]))
    for name in ("plane.nc", "plane.csv", "plane.png"):
        assert (out / name).is_file(), name
    tops = {m.split(".")[0] for m in modules}
    assert not tops & {"xarray", "pandas", "dask", "distributed", "scipy"}, tops
    assert "matplotlib.pyplot" not in modules
