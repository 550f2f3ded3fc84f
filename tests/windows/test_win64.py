"""The win64 binaries of the packaged FMUs, run under Wine, against their linux64 binaries.

Every FMU the packager writes (``generationTool="CombiningGear packager"`` in target/fmu) must
hold ``binaries/win64/<id>.dll`` beside ``binaries/linux64/<id>.so``. One C driver,
tests/windows/driver.c, is built twice: natively with gcc (dlopen) and with MinGW-w64
(LoadLibrary/GetProcAddress, run under Wine). Both run the same life cycle, refusals and FMU
state round trips on their platform's binary (see driver.c), and their outputs must be equal
line by line: every sampled Real output after every one of the communication steps (1000
mesh periods at the defaults for CombiningGear: Δ13 the same to the last bit), as the hex of
the double's bits, plus a hash of every Real output, and the log messages of the refused calls.

Wine 8 has no ``bcryptprimitives.dll``, from which Rust's standard library imports
``ProcessPrng``; real Windows has it since Windows 10. So under Wine, and only in this test, a
shim (tests/windows/bcryptprimitives.c, built here, never packaged) stands beside the driver.

Run by ``./scripts/test`` as its own stage when the cross toolchain (``./scripts/setup-cross``)
is present; it sets CG_WINE to the Wine loader and CG_MINGW_CC to the MinGW compiler.
Without them every test here is skipped.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = ROOT / "target" / "fmu"
BUILD = ROOT / "target" / "windows"
HERE = Path(__file__).resolve().parent
GENERATION_TOOL = "CombiningGear packager"
STEPS = 1000
WINE_TIMEOUT = 600  # s; the first run creates the Wine prefix

WINE = os.environ.get("CG_WINE", "")
MINGW = os.environ.get("CG_MINGW_CC", "")
pytestmark = pytest.mark.skipif(
    not (WINE and MINGW),
    reason="no Windows cross toolchain (CG_WINE, CG_MINGW_CC unset; ./scripts/setup-cross)",
)


def _project_fmus() -> list[Path]:
    """The FMUs in target/fmu written by this project's packager (not pythonfmu's)."""
    found = []
    for fmu in sorted(FMU_DIR.glob("*.fmu")):
        with zipfile.ZipFile(fmu) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        if root.get("generationTool") == GENERATION_TOOL:
            found.append(fmu)
    return found


FMUS = _project_fmus()
FMI3_DIR = FMU_DIR / "fmi3"
FMI3_FMUS = sorted(FMI3_DIR.glob("*.fmu"))
FMI3_STEPS = 20  # mesh periods (Co-Simulation steps), each 1024 Euler steps in Model Exchange


def _build(cmd: list[str]) -> None:
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(cmd)}\n{result.stdout}{result.stderr}"


@pytest.fixture(scope="module")
def drivers() -> tuple[Path, Path]:
    """The native driver and the Windows one (with the shim beside it), built afresh."""
    BUILD.mkdir(parents=True, exist_ok=True)
    native, windows = BUILD / "driver", BUILD / "driver.exe"
    src, shim = HERE / "driver.c", HERE / "bcryptprimitives.c"
    flags = ["-O2", "-Wall", "-Wextra", "-Werror"]
    _build(["gcc", *flags, "-o", str(native), str(src), "-ldl"])
    # Static, so the driver itself needs no MinGW runtime DLL; C99 printf from MinGW.
    _build([MINGW, *flags, "-D__USE_MINGW_ANSI_STDIO=1", "-static", "-o", str(windows), str(src)])
    _build([MINGW, *flags, "-shared", "-o", str(BUILD / "bcryptprimitives.dll"), str(shim),
            "-ladvapi32"])
    src3 = HERE / "driver3.c"
    _build(["gcc", *flags, "-o", str(BUILD / "driver3"), str(src3), "-ldl"])
    _build([MINGW, *flags, "-D__USE_MINGW_ANSI_STDIO=1", "-static", "-o",
            str(BUILD / "driver3.exe"), str(src3)])
    return native, windows


def _windows_path(path: Path) -> str:
    """The path as Wine's Windows programs see it (drive Z: is the Unix root)."""
    return "Z:" + str(path.resolve()).replace("/", "\\")


def _spec(md: ET.Element) -> str:
    """The driver's specification of one model, from its modelDescription.xml."""
    variables = md.find("ModelVariables")
    assert variables is not None
    reals = [v for v in variables.findall("ScalarVariable") if v.find("Real") is not None]
    outputs = [v for v in reals if v.get("causality") == "output"]
    assert outputs, "the model has no Real output"
    # Sampled after every step: the scalar outputs (not the elements of arrays).
    sample = [v for v in outputs if "[" not in v.get("name", "")]
    lines = [f"guid {md.get('guid')}", f"steps {STEPS}"]
    period = [v for v in reals if v.get("name") == "mesh_period"]
    if period:
        lines.append(f"step_vr {period[0].get('valueReference')}")
    else:
        experiment = md.find("DefaultExperiment")
        step = experiment.get("stepSize") if experiment is not None else None
        assert step, "no mesh_period and no DefaultExperiment stepSize"
        lines.append(f"step {float(step)!r}")
    lines.append("sample " + " ".join(v.get("valueReference") for v in (sample or outputs)))
    lines.append("all " + " ".join(v.get("valueReference") for v in outputs))
    # The out-of-range value: below the minimum (or above the maximum) of a parameter set in
    # initialization mode.
    for v in reals:
        if v.get("causality") != "parameter" or v.get("initial") not in (None, "exact"):
            continue
        real = v.find("Real")
        low, high = real.get("min"), real.get("max")
        if low is not None and math.isfinite(float(low)):
            bad = float(low) - max(1.0, abs(float(low)))
        elif high is not None and math.isfinite(float(high)):
            bad = float(high) + max(1.0, abs(float(high)))
        else:
            continue
        lines.append(f"bad {v.get('valueReference')} {bad!r}")
        break
    else:
        pytest.fail("no Real parameter with a finite min or max for the out-of-range check")
    return "\n".join(lines) + "\n"


def _run(cmd: list[str], cwd: Path, timeout: float) -> tuple[str, float]:
    start = time.monotonic()
    result = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    elapsed = time.monotonic() - start
    assert result.returncode == 0, (
        f"{' '.join(cmd)} exited {result.returncode}\n"
        f"stderr:\n{result.stderr[-4000:]}\nstdout (end):\n{result.stdout[-2000:]}"
    )
    return result.stdout, elapsed


def test_every_project_fmu_holds_both_platforms() -> None:
    names = {fmu.stem for fmu in FMUS}
    assert {"CombiningGear", "SpurGearPair"} <= names, names
    for fmu in FMUS:
        with zipfile.ZipFile(fmu) as z:
            entries = set(z.namelist())
        for binary in (f"binaries/linux64/{fmu.stem}.so", f"binaries/win64/{fmu.stem}.dll"):
            assert binary in entries, f"{fmu.name} lacks {binary}"


@pytest.mark.parametrize("fmu", FMUS, ids=[fmu.stem for fmu in FMUS])
def test_win64_under_wine_equals_linux64(fmu: Path, drivers, tmp_path: Path) -> None:
    native, windows = drivers
    identifier = fmu.stem
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "fmu")
        md = ET.fromstring(z.read("modelDescription.xml"))
    cs = md.find("CoSimulation")
    assert cs is not None and cs.get("modelIdentifier") == identifier
    spec = tmp_path / "spec.txt"
    spec.write_text(_spec(md))
    so = tmp_path / "fmu" / "binaries" / "linux64" / f"{identifier}.so"
    dll = tmp_path / "fmu" / "binaries" / "win64" / f"{identifier}.dll"

    linux, t_linux = _run([str(native), str(so), str(spec)], tmp_path, 300)
    # The driver's folder holds the shim, which the DLL's import of bcryptprimitives.dll
    # finds there first (the application directory leads Windows' search order).
    win, t_win = _run([WINE, str(windows), _windows_path(dll), _windows_path(spec)], BUILD,
                      WINE_TIMEOUT)
    print(f"{identifier}: linux64 {t_linux:.1f} s, win64 under Wine {t_win:.1f} s")

    linux_lines = linux.splitlines()
    win_lines = [line.rstrip("\r") for line in win.splitlines()]
    samples = [line for line in linux_lines if line.startswith("s ")]
    assert len(samples) == STEPS, f"{len(samples)} samples from linux64"
    assert [line for line in linux_lines if line.startswith("log ")], "no refusal was logged"
    assert linux_lines[-1].startswith("done: 0 failure(s)"), linux_lines[-1]
    for k, (a, b) in enumerate(zip(linux_lines, win_lines)):
        assert a == b, f"line {k + 1} differs:\nlinux64: {a}\nwin64:   {b}"
    assert len(linux_lines) == len(win_lines), (len(linux_lines), len(win_lines))

    if identifier == "CombiningGear":
        # Δ13 after 1000 mesh periods at the defaults, the same to the last bit: the first
        # sampled output is delta13 (value reference order).
        names = {v.get("valueReference"): v.get("name")
                 for v in md.find("ModelVariables").findall("ScalarVariable")}
        sampled = spec.read_text().split("sample ")[1].split("\n")[0].split()
        assert names[sampled[0]] == "delta13", names[sampled[0]]
        last = samples[-1].split()
        assert last[1] == str(STEPS)
        assert last[2] == [line for line in win_lines if line.startswith("s ")][-1].split()[2]
        assert int(last[2], 16) != 0


def _spec3(md: ET.Element) -> str:
    """driver3's specification of one FMI 3.0 model, from its modelDescription.xml."""
    variables = md.find("ModelVariables")
    assert variables is not None
    outputs = [v for v in variables.findall("Float64")
               if v.get("causality") == "output" and v.find("Dimension") is None]
    assert outputs, "the model has no scalar Float64 output"
    experiment = md.find("DefaultExperiment")
    assert experiment is not None and experiment.get("stepSize")
    lines = [f"token {md.get('instantiationToken')}",
             f"step {float(experiment.get('stepSize'))!r}",
             f"steps {FMI3_STEPS}",
             "sample " + " ".join(v.get("valueReference") for v in outputs)]
    if md.find("ModelExchange") is not None:
        structure = md.find("ModelStructure")
        lines.append(f"me {len(structure.findall('ContinuousStateDerivative'))} "
                     f"{len(structure.findall('EventIndicator'))}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("fmu", FMI3_FMUS, ids=[fmu.stem for fmu in FMI3_FMUS])
def test_fmi3_win64_under_wine_equals_linux64(fmu: Path, drivers, tmp_path: Path) -> None:
    """The FMI 3.0 FMU: a Co-Simulation life cycle and, where declared, a Model Exchange one
    (tests/windows/driver3.c) give the same bits on x86_64-windows under Wine as on
    x86_64-linux."""
    identifier = fmu.stem
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "fmu")
        md = ET.fromstring(z.read("modelDescription.xml"))
    spec = tmp_path / "spec.txt"
    spec.write_text(_spec3(md))
    binaries = tmp_path / "fmu" / "binaries"
    so = binaries / "x86_64-linux" / f"{identifier}.so"
    dll = binaries / "x86_64-windows" / f"{identifier}.dll"
    assert so.is_file() and dll.is_file(), sorted(p.name for p in binaries.iterdir())
    linux, t_linux = _run([str(BUILD / "driver3"), str(so), str(spec)], tmp_path, 300)
    win, t_win = _run([WINE, str(BUILD / "driver3.exe"), _windows_path(dll),
                       _windows_path(spec)], BUILD, WINE_TIMEOUT)
    print(f"{identifier} FMI 3.0: linux64 {t_linux:.1f} s, win64 under Wine {t_win:.1f} s")
    linux_lines = linux.splitlines()
    win_lines = [line.rstrip("\r") for line in win.splitlines()]
    assert linux_lines[-1] == "done: 0 failure(s)", linux_lines[-1]
    assert len([line for line in linux_lines if line.startswith("cs ")]) == FMI3_STEPS
    me = md.find("ModelExchange") is not None
    assert len([line for line in linux_lines if line.startswith("me ")]) == (FMI3_STEPS if me else 0)
    # The refusals (fmi3DoStep before initialization, fmi3EnterEventMode in Co-Simulation,
    # fmi3SetTime in Instantiated) were logged.
    assert len([line for line in linux_lines if line.startswith("log 3 ")]) >= (3 if me else 2)
    for k, (a, b) in enumerate(zip(linux_lines, win_lines)):
        assert a == b, f"line {k + 1} differs:\nlinux64: {a}\nwin64:   {b}"
    assert len(linux_lines) == len(win_lines), (len(linux_lines), len(win_lines))


def test_the_shim_is_what_lets_the_dll_load_under_wine(drivers, tmp_path: Path) -> None:
    """Without the shim beside the driver, Wine cannot load the DLL: what the shim is for."""
    _native, windows = drivers
    fmu = FMU_DIR / "SpurGearPair.fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "fmu")
        md = ET.fromstring(z.read("modelDescription.xml"))
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(windows, alone / "driver.exe")
    spec = tmp_path / "spec.txt"
    spec.write_text(_spec(md))
    dll = tmp_path / "fmu" / "binaries" / "win64" / "SpurGearPair.dll"
    result = subprocess.run([WINE, str(alone / "driver.exe"), _windows_path(dll),
                             _windows_path(spec)], cwd=alone, capture_output=True, text=True,
                            timeout=WINE_TIMEOUT)
    if result.returncode == 0:
        pytest.skip("this Wine has its own bcryptprimitives.dll: the shim is no longer needed")
    assert "LoadLibrary" in result.stderr, result.stderr
