"""Bad inputs of every command refused before anything runs, and nothing finished ever lost.

Table-driven, through the command line's entry point (:func:`gearsim.cli.main`, in this
process, for speed) or ``./scripts/gear`` (where signals or exit codes of a process matter).
Every refusal case asserts the exit status 2, the one line on stderr (``gear CMD: subject:
value: allowed``) and that the folder the run was pointed at, holding an earlier result of the
same command, is byte-identical afterwards (no file added, removed or changed).

Also: corrupted ``--resume`` folders of a plane (a truncated block, a block of another plane,
a block under another block's index, no manifest), runs stopped by SIGINT and SIGTERM (status,
no traceback, extracted FMUs removed, earlier results intact, resumable), a full disk (a small
tmpfs where this process may mount one, else a simulated ENOSPC), internal errors (a
one-line summary and a log with the traceback).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
import zipfile

import pytest

from gearfmu import fmu_path
from gearsim.paths import REPO_ROOT

GEAR = REPO_ROOT / "scripts" / "gear"
FAST = ["--set", "steps_per_period=32"]


# ------------------------------------------------------------------------------------------------
# Earlier results and snapshots
# ------------------------------------------------------------------------------------------------


def _earlier(folder: pathlib.Path, command: str) -> None:
    """A finished result of ``command`` in ``folder`` (what a user would not want to lose)."""
    folder.mkdir(parents=True, exist_ok=True)
    if command == "sweep":
        (folder / "meta.json").write_text(json.dumps({"command": "sweep", "status": "complete"}))
        (folder / "summary.csv").write_text("direction,value,class,period,lle\nup,0.9,P,1,-0.1\n")
        (folder / "sweep.png").write_bytes(b"\x89PNG earlier")
    elif command == "plane":
        (folder / "blocks").mkdir()
        (folder / "blocks" / "plane.json").write_text("{}\n")
        (folder / "plane.csv").write_text("x,y,class,period,lle\n0.3,0,P1,1,-0.1\n")
    elif command == "couple":
        (folder / "summary.json").write_text("{}\n")
        (folder / "history.csv").write_text("time\n0\n")
    elif command == "paper":
        (folder / "meta.json").write_text(json.dumps({"command": "paper"}))
        (folder / "index.html").write_text("<html></html>\n")


def snapshot(root: pathlib.Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() if p.is_file() else b"<dir>"
            for p in sorted(root.rglob("*"))}


def run_main(argv: list[str], capsys) -> tuple[int, str, str]:
    from gearsim.cli import main

    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own refusals
        code = e.code if isinstance(e.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------------------------------------
# The table: every option of every command with its bad values
# ------------------------------------------------------------------------------------------------

SWEEP = ["sweep", "{fmu}", "--param", "omega", "--start", "0.8", "--stop", "1.0", "--num", "3",
         "--transient", "10", "--record", "16", *FAST, "--out", "{out}"]
PLANE = ["plane", "{fmu}", "--x", "En:0.3:1.6:2", "--y", "b:0:0.12:2", "--transient", "10",
         "--record", "16", "--no-progress", *FAST, "--out", "{out}"]
COUPLE = ["couple", "--stop", "0.001", "--quiet", "--out", "{out}"]
SSP = ["ssp", "--out", "{out}/x.ssp"]
PAPER = ["paper", "--fig", "2", "--out", "{out}"]

# (command line, replacements {option: value or None to drop it}, extra arguments, the
#  expected start of the one line after "gear CMD: ")
CASES = [
    # --- sweep: settings against the model description and the FMU's own checks
    (SWEEP, {}, ["--set", "m1=-1"], "--set m1: -1: allowed (0, inf) (the FMU's own check)"),
    (SWEEP, {}, ["--set", "En=nan"], "--set En: nan: a finite Real ≥ 0"),
    (SWEEP, {}, ["--set", "En=inf"], "--set En: inf: a finite Real ≥ 0"),
    (SWEEP, {}, ["--set", "En=-1"], "--set En: -1: a finite Real ≥ 0"),
    (SWEEP, {}, ["--set", "En=abc"], "--set En: abc: a finite Real ≥ 0"),
    (SWEEP, {}, ["--set", "z1=4294967319"], "--set z1: 4294967319: an Integer in [1, 100000] "
                                            "(an FMI Integer has 32 bits)"),
    (SWEEP, {}, ["--set", "z1=16.5"], "--set z1: 16.5: an Integer in [1, 100000] (a whole"),
    (SWEEP, {}, ["--set", "adaptive=maybe"], "--set adaptive: maybe: a Boolean"),
    (SWEEP, {}, ["--set", "mesh_period=1"], "--set mesh_period: 1: mesh_period cannot be set"),
    (SWEEP, {}, ["--set", "Enn=1"], "--set: Enn: a variable of CombiningGear (did you mean"),
    (SWEEP, {}, ["--set", "energy_balance=true"], "--set energy_balance: true: refused by the "
                                                  "FMU: "),
    # --- sweep: the swept values
    (SWEEP, {"--start": "-1"}, [], "--start: -1: allowed (0, 1000] (the FMU's own check)"),
    (SWEEP, {"--stop": "nan"}, [], "--stop: nan: a finite number"),
    (SWEEP, {"--stop": "inf"}, [], "--stop: inf: a finite number"),
    (SWEEP, {"--stop": "2000"}, [], "--stop: 2000: omega must be a finite Real ≤ 1000"),
    (SWEEP, {"--num": "0"}, [], "--num: 0: a whole number ≥ 1"),
    (SWEEP, {"--num": "-3"}, [], "--num: -3: a whole number ≥ 1"),
    (SWEEP, {"--num": "10000000", "--record": "200"}, [],
     "--num, --record: 10000000 values × 200 recorded periods: needs about"),
    (SWEEP, {"--param": "z1", "--start": "16.5", "--stop": "20", "--num": "2"}, [],
     "--param z1: 16.5..20 in 2 values: an Integer sweep needs whole values"),
    (SWEEP, {"--param": "adaptive", "--start": "0", "--stop": "1", "--num": "3"}, [],
     "--param adaptive: 0..1 in 3 values: a Boolean sweep needs values 0 and 1"),
    (SWEEP, {"--param": "omgea"}, [], "--param: omgea: a variable of CombiningGear (did you "
                                      "mean omega?)"),
    (SWEEP, {"--param": "F13"}, [], "--param: F13: F13 cannot be swept: it is an output"),
    # --- sweep: options
    (SWEEP, {"--record": "1"}, [], "--record: 1: a whole number in [8, 2147483647] (the "
                                   "classification needs at least 8 samples)"),
    (SWEEP, {"--transient": "-1"}, [], "--transient: -1: a whole number in [0, 2147483647]"),
    (SWEEP, {}, ["--kmax", "0"], "--kmax: 0: a whole number in [1, 2147483647]"),
    (SWEEP, {}, ["--eps1", "nan"], "--eps1: nan: a finite number in (0, 1)"),
    (SWEEP, {}, ["--eps1", "0"], "--eps1: 0: a finite number in (0, 1)"),
    (SWEEP, {}, ["--eps1", "1"], "--eps1: 1: a finite number in (0, 1)"),
    (SWEEP, {}, ["--eps2", "-1"], "--eps2: -1: a finite number in (0, --eps1 = 0.01]"),
    (SWEEP, {}, ["--eps2", "0.5"], "--eps2: 0.5: a finite number in (0, --eps1 = 0.01]"),
    (SWEEP, {}, ["--observe", "nonsense"], "--observe: nonsense: a variable of CombiningGear"),
    # --- sweep: destinations
    (SWEEP, {"--out": ""}, [], '--out: "": a folder path for the results (not empty)'),
    (SWEEP, {"--out": "."}, [], "--out: .: a folder of its own, not the current directory"),
    (SWEEP, {"--out": "{root}/afile"}, [], "--out: {root}/afile: a folder; this is an existing "
                                           "file"),
    (SWEEP, {"--out": "{root}/foreign"}, [], "--out: {root}/foreign: a new or empty folder or a "
                                             "previous sweep result; this one holds other files"),
    # --- sweep: the FMU file
    (SWEEP, {"{fmu}": "{root}/missing.fmu"}, [], "FMU: {root}/missing.fmu: CombiningGear, "
                                                 "SpurGearPair or an existing .fmu"),
    (SWEEP, {"{fmu}": "{root}/corrupt.fmu"}, [], "FMU: {root}/corrupt.fmu: an FMI 2.0 FMU "
                                                 "(this file is not a zip archive)"),
    (SWEEP, {"{fmu}": "{root}/foreign.fmu"}, [], "FMU: {root}/foreign.fmu: an FMI 2.0 FMU "
                                                 "(this archive has no modelDescription.xml)"),
    (SWEEP, {"{fmu}": "{root}/badbinary.fmu"}, [], "FMU: {root}/badbinary.fmu: an FMU whose "
                                                   "binary loads here (Failed to load shared "
                                                   "library"),
    # --- plane
    (PLANE, {"--x": "z1:20:30:10"}, [], "--x z1: z1:20:30:10: an Integer axis needs whole cell "
                                        "centres"),
    (PLANE, {"--y": "adaptive:0:1:3"}, [], "--y adaptive: adaptive:0:1:3: a Boolean axis"),
    (PLANE, {"--y": "En:0:1:3"}, [], "--y: En:0:1:3: an axis over another variable than --x"),
    (PLANE, {"--x": "En:0.3:1.6:0"}, [], "--x: En:0.3:1.6:0:"),
    (PLANE, {"--x": "En:nan:1.6:2"}, [], "--x: En:nan:1.6:2:"),
    (PLANE, {"--x": "En:0.3"}, [], "--x: En:0.3:"),
    (PLANE, {"--x": "omega:-0.5:1:2"}, [], "--x omega: omega:-0.5:1:2: cell centre omega = "
                                           "-0.125: allowed (0, 1000]"),
    (PLANE, {}, ["--set", "m1=-1"], "--set m1: -1: allowed (0, inf) (the FMU's own check)"),
    (PLANE, {}, ["--set", "En=nan"], "--set En: nan: a finite Real ≥ 0"),
    (PLANE, {"--record": "1"}, [], "--record: 1: a whole number in [8, 2147483647]"),
    (PLANE, {"--transient": "-5"}, [], "--transient: -5: a whole number in [0, 2147483647]"),
    (PLANE, {}, ["--keep-samples", "0"], "--keep-samples: 0: a whole number in [1, 16]"),
    (PLANE, {}, ["--keep-samples", "100"], "--keep-samples: 100: a whole number in [1, 16]"),
    (PLANE, {}, ["--kmax", "0"], "--kmax: 0: a whole number in [1, 2147483647]"),
    (PLANE, {}, ["--eps1", "inf"], "--eps1: inf: a finite number in (0, 1)"),
    (PLANE, {}, ["--eps2", "0"], "--eps2: 0: a finite number in (0, --eps1 = 0.01]"),
    (PLANE, {}, ["--workers", "-1"], "--workers: -1: a whole number in [0, "),
    (PLANE, {}, ["--workers", "100000"], "--workers: 100000: a whole number in [0, "),
    (PLANE, {}, ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
     "--workers: 2: not with --scheduler tcp://127.0.0.1:1"),
    (PLANE, {}, ["--scheduler", "tcp://127.0.0.1:1"], "--scheduler: tcp://127.0.0.1:1: a "
                                                      "reachable dask scheduler (connecting "
                                                      "failed: Connection refused)"),
    (PLANE, {}, ["--scheduler", "nonsense"], "--scheduler: nonsense: a dask scheduler address"),
    (PLANE, {}, ["--block", "0x3"], "--block: 0x3: ROWSxCOLS with whole numbers ≥ 1"),
    (PLANE, {}, ["--block", "axb"], "--block: axb: ROWSxCOLS"),
    (PLANE, {}, ["--init", "continuation", "--x", "z1:19.5:29.5:10"],
     "--x z1: z1:19.5:29.5:10: with --init continuation, a tunable parameter or an input"),
    (PLANE, {"--x": "En:0.3:1.6:100000", "--y": "b:0:0.12:100000"}, [],
     "--x, --y, --record, --keep-samples: 100000 × 100000 cells"),
    (PLANE, {"--out": ""}, [], '--out: "": a folder path for the results (not empty)'),
    (PLANE, {"--out": "{root}/afile"}, [], "--out: {root}/afile: a folder; this is an existing "
                                           "file"),
    (PLANE, {"--out": "{root}/sweepdir"}, [], "--out: {root}/sweepdir: a new or empty folder or "
                                              "a previous plane result; this one holds other "
                                              "files"),
    (PLANE, {"{fmu}": "{root}/corrupt.fmu"}, [], "FMU: {root}/corrupt.fmu: an FMI 2.0 FMU"),
    # --- couple (the coupling's own words kept: steps_per_period, must be positive)
    (COUPLE, {}, ["--set", "gear.Enn=1"], "--set: gear.Enn: a variable of CombiningGear (did "
                                          "you mean En?); gear has no variable 'Enn'"),
    (COUPLE, {}, ["--set", "gearx.En=1"], "--set: gearx.En: COMPONENT.NAME with COMPONENT one "
                                          "of motor1, motor2, shaft1, shaft2, load, gear"),
    (COUPLE, {}, ["--set", "gear.En=nan"], "--set gear.En: nan: a finite Real ≥ 0"),
    (COUPLE, {}, ["--set", "gear.z1=16.5"], "--set gear.z1: 16.5: an Integer in [1, 100000] (a "
                                            "whole"),
    (COUPLE, {}, ["--set", "gear.m1=-1"], "--set gear.m1: -1: allowed (0, inf) (the FMU's own "
                                          "check)"),
    (COUPLE, {}, ["--set", "motor1.Kp=abc"], "--set motor1.Kp: abc: a finite Real"),
    (COUPLE, {}, ["--set", "motor1.Kpp=3"], "--set: motor1.Kpp: a variable of Motor (did you "
                                            "mean Kp?); motor1 has no variable 'Kpp'"),
    (COUPLE, {"--stop": "0"}, [], "--stop: 0: a finite number > 0"),
    (COUPLE, {"--stop": "nan"}, [], "--stop: nan: a finite number > 0"),
    (COUPLE, {"--stop": "-1"}, [], "--stop: -1: a finite number > 0"),
    (COUPLE, {}, ["--step", "-1"], "--step: -1: a finite number > 0 (it must be positive"),
    (COUPLE, {}, ["--step", "inf"], "--step: inf: a finite number > 0 (it must be positive"),
    (COUPLE, {}, ["--step", "0.01"], "--step: 0.01: a step > 0 and ≤ --stop = 0.001 s"),
    (COUPLE, {}, ["--steps-per-period", "0"], "--steps-per-period: 0: a whole number in [1, "),
    (COUPLE, {}, ["--check-repeat", "-1"], "--check-repeat: -1: a whole number in [0, "),
    (COUPLE, {}, ["--set", "En=0.5"], "--set: En=0.5: COMPONENT.NAME=VALUE"),
    (COUPLE, {}, ["--ssp", "{root}/nowhere.ssp"], "--ssp: {root}/nowhere.ssp: an existing SSP "
                                                  "file (no such SSP file)"),
    (COUPLE, {}, ["--ssp", "{root}/afile"], "--ssp: {root}/afile: an SSP file (this file is "
                                            "not a zip archive)"),
    (COUPLE, {}, ["--ssp", "{root}/foreign.fmu"], "--ssp: {root}/foreign.fmu: an SSP file (this "
                                                  "archive has no SystemStructure.ssd)"),
    (COUPLE, {"--stop": "1000000"}, [], "--steps-per-period, --stop: about"),
    (COUPLE, {"--out": ""}, [], '--out: "": a folder path for the results (not empty)'),
    (COUPLE, {"--out": "{root}/afile"}, [], "--out: {root}/afile: a folder; this is an existing"
                                            " file"),
    # --- ssp
    (SSP, {"{out}/x.ssp": ""}, [], '--out: "": a file path (not empty)'),
    (SSP, {"{out}/x.ssp": "{out}"}, [], "--out: {out}: a file path; this is an existing folder"),
    (SSP, {"{out}/x.ssp": "{out}/x.txt"}, [], "--out: {out}/x.txt: a file name ending in .ssp"),
    (SSP, {"{out}/x.ssp": "{root}/afile/x.ssp"}, [], "--out: {root}/afile/x.ssp: a path whose "
                                                     "folders are folders"),
    (SSP, {}, ["--omega-start", "-1"], "--omega-start: -1: a finite number > 0"),
    (SSP, {}, ["--omega-end", "nan"], "--omega-end: nan: a finite number > 0"),
    (SSP, {}, ["--t-ramp-start", "-1"], "--t-ramp-start: -1: a finite number ≥ 0"),
    (SSP, {}, ["--stop", "0"], "--stop: 0: a finite number > 0"),
    (SSP, {}, ["--gear", "En"], "--gear: En: NAME=VALUE"),
    (SSP, {}, ["--gear", "nonsense=1"], "--gear: nonsense: a variable of CombiningGear"),
    (SSP, {}, ["--gear", "En=nan"], "--gear En: nan: a finite Real ≥ 0"),
    # --- paper
    (PAPER, {}, ["--fmu", "{root}/corrupt.fmu"], "--fmu: {root}/corrupt.fmu: an FMI 2.0 FMU"),
    (PAPER, {}, ["--fmu", "{root}/missing.fmu"], "--fmu: {root}/missing.fmu: CombiningGear, "
                                                 "SpurGearPair or an existing .fmu"),
    (PAPER, {"--out": ""}, [], '--out: "": a folder path for the results (not empty)'),
    (PAPER, {"--out": "{root}/afile"}, [], "--out: {root}/afile: a folder; this is an existing "
                                           "file"),
    # --- report
    (["report", ""], {}, [], 'DIR: "": a results folder (not empty)'),
    (["report", "{root}/nowhere"], {}, [], "DIR: {root}/nowhere: an existing results folder"),
    (["report", "{root}/afile"], {}, [], "DIR: {root}/afile: a results folder; this is a file"),
]


def _ids():
    out = []
    for base, repl, extra, _ in CASES:
        change = " ".join(f"{k}={v}" for k, v in repl.items())
        out.append(f"{base[0]} {change} {' '.join(extra)}".strip())
    return out


@pytest.fixture
def root(tmp_path, monkeypatch):
    """A working folder with an earlier result of every command, a file, a foreign folder, a
    corrupt and a foreign FMU."""
    monkeypatch.chdir(tmp_path)
    for command in ("sweep", "plane", "couple", "paper"):
        _earlier(tmp_path / command, command)
    _earlier(tmp_path / "sweepdir", "sweep")
    (tmp_path / "afile").write_text("a file\n")
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "thesis.tex").write_text("\\documentclass{article}\n")
    (tmp_path / "corrupt.fmu").write_bytes(b"PK\x03\x04 not really a zip")
    with zipfile.ZipFile(tmp_path / "foreign.fmu", "w") as z:
        z.writestr("readme.txt", "not an FMU")
    # The real model description with a binary that does not load.
    with zipfile.ZipFile(fmu_path()) as src, \
            zipfile.ZipFile(tmp_path / "badbinary.fmu", "w") as z:
        for info in src.infolist():
            z.writestr(info, b"garbage" if info.filename.endswith(".so")
                       else src.read(info.filename))
    (tmp_path / "ssp").mkdir()
    return tmp_path


@pytest.mark.parametrize("base, repl, extra, line", CASES, ids=_ids())
def test_every_bad_input_is_one_line_exit_2_and_nothing_changes(root, capsys, base, repl,
                                                                 extra, line):
    command = base[0]
    out = {"ssp": root / "ssp", "report": root}.get(command, root / command)
    subs = {"{fmu}": str(fmu_path()), "{out}": str(out), "{root}": str(root)}

    def fill(text: str) -> str:
        for k, v in subs.items():
            text = text.replace(k, v)
        return text

    argv = []
    items = list(base)
    i = 0
    while i < len(items):
        item = items[i]
        if item in repl and item.startswith("--"):  # an option with a replaced value
            argv += [item, fill(repl[item])]
            i += 2
            continue
        argv.append(fill(repl[item]) if item in repl else fill(item))
        i += 1
    argv += [fill(e) for e in extra]
    before = snapshot(root)
    code, stdout, stderr = run_main(argv, capsys)
    lines = stderr.strip().splitlines()
    assert code == 2, stdout + stderr
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"gear {command}: {fill(line)}"), lines[0]
    assert "Traceback" not in stderr
    assert snapshot(root) == before


# (what the notebook API is called with, given the FMU and an output folder; the start of the
#  UsageError's message, a regular expression)
NOTEBOOK_CASES = [
    (lambda g, fmu, out: g.sweep(fmu, "omega", [0.9, 1.0], settings={"m1": -1}),
     r"^m1: -1: allowed \(0, inf\)"),
    (lambda g, fmu, out: g.sweep(fmu, "z1", [16.5, 17], record=16),
     r"^values z1: 16\.5: an Integer in \[1, 100000\]"),
    (lambda g, fmu, out: g.sweep(fmu, "omega", [-1, 1.0], record=16),
     r"^values omega: -1: allowed \(0, 1000\]"),
    (lambda g, fmu, out: g.sweep(fmu, "omega", [0.9], record=1),
     r"^record: 1: a whole number in \[8, "),
    (lambda g, fmu, out: g.plane(fmu, "En:0.3:1.6:2", "b:0:0.12:2", record=16, kmax=0),
     r"^--kmax: 0: "),
    (lambda g, fmu, out: g.plane(fmu, "z1:20:30:2", "b:0:0.12:2", record=16),
     r"^--x z1: z1:20:30:2: an Integer axis"),
    (lambda g, fmu, out: g.plane(fmu, "En:0.3:1.6:2", "b:0:0.12:2", record=16, out=out,
                                 settings={"En": "nan"}),
     r"^--set En: nan: "),
]


@pytest.mark.parametrize("call, message", NOTEBOOK_CASES,
                         ids=[m.split(":")[0].lstrip("^") for _, m in NOTEBOOK_CASES])
def test_the_notebook_api_refuses_with_the_same_lines(tmp_path, call, message):
    import gearsim
    from gearsim.settings import UsageError

    out = tmp_path / "plane"
    with pytest.raises(UsageError, match=message):
        call(gearsim, str(fmu_path()), out)
    assert not out.exists()


# ------------------------------------------------------------------------------------------------
# --resume verifies every block by content
# ------------------------------------------------------------------------------------------------

PLANE_RUN = ["--x", "En:0.3:1.6:2", "--y", "b:0:0.12:2", "--block", "1x1", "--workers", "0",
             "--transient", "20", "--record", "16", "--lyapunov", "0", "--no-progress", *FAST]


def _plane(capsys, out, *extra):
    return run_main(["plane", str(fmu_path()), *PLANE_RUN, "--out", str(out), *extra], capsys)


def test_resume_keeps_every_valid_block_and_recomputes_the_others(tmp_path, capsys):
    ref, out, other = tmp_path / "ref", tmp_path / "plane", tmp_path / "other"
    assert _plane(capsys, ref)[0] == 0
    assert _plane(capsys, out)[0] == 0
    code, _, err = run_main(["plane", str(fmu_path()), "--x", "En:0.4:1.6:2", *PLANE_RUN[2:],
                             "--out", str(other)], capsys)
    assert code == 0, err
    blocks = out / "blocks"
    names = sorted(p.name for p in blocks.glob("block_*.npz"))
    assert names == [f"block_{i:05d}.npz" for i in range(4)]
    keep = (blocks / names[3]).read_bytes()
    (blocks / names[0]).write_bytes((blocks / names[0]).read_bytes()[:100])  # truncated
    shutil.copy(other / "blocks" / names[1], blocks / names[1])  # another plane's block
    shutil.copy(blocks / names[3], blocks / names[2])  # block 3 under block 2's index
    (blocks / "plane.json").unlink()  # no manifest
    for name in ("plane.nc", "plane.csv", "plane.png"):
        (out / name).unlink()
    code, _, err = _plane(capsys, out, "--resume")
    assert code == 0, err
    log = (blocks / "log.txt").read_text().splitlines()
    assert log[-4:-1] and "finished=1 pending=3" in [x for x in log if x.startswith("run")][-1]
    assert (blocks / names[3]).read_bytes() == keep  # the valid block was kept as it was
    assert (out / "plane.csv").read_bytes() == (ref / "plane.csv").read_bytes()
    assert "failed" not in (out / "plane.csv").read_text()


def test_resume_refuses_another_planes_folder_and_leaves_it_alone(tmp_path, capsys):
    out = tmp_path / "plane"
    assert _plane(capsys, out)[0] == 0
    before = snapshot(out)
    code, _, err = run_main(["plane", str(fmu_path()), *PLANE_RUN, "--out", str(out),
                             "--resume", "--kmax", "32"], capsys)
    assert code == 2 and "holds a different plane" in err and len(err.strip().splitlines()) == 1
    assert snapshot(out) == before


def test_a_failed_new_sweep_keeps_the_earlier_complete_one(tmp_path, capsys):
    out = tmp_path / "sweep"
    base = ["sweep", str(fmu_path()), "--param", "omega", "--start", "0.9", "--stop", "1.0",
            "--num", "2", "--transient", "10", "--record", "16", "--lyapunov", "0", *FAST,
            "--out", str(out)]
    code, _, err = run_main(base, capsys)
    assert code == 0, err
    before = snapshot(out)
    # An internal failure half-way (the figure): earlier results stay, a log has the traceback.
    import gearsim.studies.sweep as study

    def broken(*_a, **_k):
        raise RuntimeError("figure broke")

    orig = study.plot_sweep
    study.plot_sweep = broken
    try:
        code, _, err = run_main(base[:-6] + ["--num", "3"] + base[-6:], capsys)
    finally:
        study.plot_sweep = orig
    assert code == 1
    line = err.strip().splitlines()[-1]
    assert line.startswith("gear sweep: internal error: RuntimeError: figure broke (traceback in ")
    log = pathlib.Path(line.rsplit("traceback in ", 1)[1].rstrip(")"))
    assert "Traceback" in log.read_text() and "figure broke" in log.read_text()
    log.unlink()
    now = snapshot(out)
    for name in ("meta.json", "summary.csv", "sweep.csv", "detail.csv", "sweep.png"):
        assert now[name] == before[name], name


# ------------------------------------------------------------------------------------------------
# A full disk
# ------------------------------------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """A 96 kB tmpfs where this process may mount one (yields (folder, True)); otherwise a
    plain folder (yields (folder, False)) for a simulated ENOSPC."""
    where = tmp_path / "disk"
    where.mkdir()
    mounted = False
    if hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("mount"):
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(where)],
                           capture_output=True)
        mounted = r.returncode == 0
    try:
        yield where, mounted
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_a_full_disk_is_one_line_and_keeps_the_earlier_result(small_disk, capsys, monkeypatch):
    where, mounted = small_disk
    out = where / "sweep"
    _earlier(out, "sweep")
    before = snapshot(out)
    if not mounted:
        import gearsim.store.sweep_files as files

        def full(self, p):
            raise OSError(errno.ENOSPC, "No space left on device", str(out / "sweep.csv.part"))

        monkeypatch.setattr(files.SweepWriter, "write", full)
    # 10 values × 300 samples: about 240 kB of rows estimated. On the 96 kB tmpfs the size
    # check refuses it up front (more than the free space); with the simulated ENOSPC the
    # first row fails to be written.
    code, _, err = run_main(["sweep", str(fmu_path()), "--param", "omega", "--start", "0.9",
                             "--stop", "1.0", "--num", "10", "--transient", "10",
                             "--record", "300", "--lyapunov", "0", *FAST, "--out", str(out)],
                            capsys)
    line = err.strip().splitlines()[-1]
    if mounted:
        assert code == 2, err
        assert "free space where the results go" in line, line
    else:
        assert code == 1, err
        assert line.startswith(f"gear sweep: no space left on {out}"), line
        assert "(needed about " in line, line
    assert "Traceback" not in err
    now = snapshot(out)
    for name, data in before.items():
        assert now[name] == data, name


def test_a_disk_that_fills_during_the_run_is_one_line(small_disk, capsys):
    where, mounted = small_disk
    if not mounted:
        pytest.skip("no tmpfs here; the simulated ENOSPC case is the test above")
    out = where / "sweep"
    _earlier(out, "sweep")
    before = snapshot(out)
    # The rows fit (about 20 kB estimated), the figure (≈ 60 kB) does not after a filler.
    (where / "filler").write_bytes(b"\0" * (60 * 1024))
    code, _, err = run_main(["sweep", str(fmu_path()), "--param", "omega", "--start", "0.9",
                             "--stop", "1.0", "--num", "4", "--transient", "10",
                             "--record", "40", "--lyapunov", "0", *FAST, "--out", str(out)],
                            capsys)
    line = err.strip().splitlines()[-1]
    assert code == 1, err
    assert line.startswith(f"gear sweep: no space left on {out}") and "(needed about " in line
    assert "Traceback" not in err
    now = snapshot(out)
    for name, data in before.items():
        assert now[name] == data, name
    assert not [n for n in now if n.endswith(".tmp")], now.keys()


# ------------------------------------------------------------------------------------------------
# SIGINT and SIGTERM
# ------------------------------------------------------------------------------------------------


def _interrupt(cmd, ready, sig, *, env=None, wait=90.0, poll=0.02, again=False, check=None):
    """Runs ``cmd`` in a session of its own and, once ``ready(proc)`` holds (within ``wait``
    seconds, polled every ``poll``), sends ``sig`` to its process group: the run must still be
    going then, and ``check()`` (if given) must pass. ``again``: a second signal 50 ms later
    if it is still running. Returns the exit status and stderr."""
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.monotonic() + wait
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if ready(proc):
                break
            time.sleep(poll)
        assert proc.poll() is None, "finished before the signal"
        if check is not None:
            check()
        os.killpg(proc.pid, sig)
        if again:
            time.sleep(0.05)
            if proc.poll() is None:
                os.killpg(proc.pid, sig)  # a second signal is ignored while it winds down
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode, err.decode(errors="replace")


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_plane_once_cleanly_and_it_resumes(tmp_path, sig, status):
    out, tmp = tmp_path / "plane", tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    cmd = [str(GEAR), "plane", str(fmu_path()), "--x", "En:0.3:1.6:8", "--y", "b:0:0.12:2",
           "--block", "1x1", "--workers", "0", "--transient", "400", "--record", "64",
           "--lyapunov", "0", "--no-progress", *FAST, "--out", str(out)]
    code, err = _interrupt(cmd, lambda _: len(list((out / "blocks").glob("block_*.npz"))) >= 2,
                           sig, env=env, again=True)
    assert code == status, err
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == f"gear plane: stopped by {sig.name}", err
    assert err.count("stopped by") == 1, err
    assert not [p for p in tmp.iterdir() if p.is_dir()], list(tmp.iterdir())  # no extracted FMU
    kept = {p.name: p.read_bytes() for p in (out / "blocks").glob("block_*.npz")}
    assert len(kept) >= 2 and not (out / "plane.nc").exists()
    done = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    for name, data in kept.items():
        assert (out / "blocks" / name).read_bytes() == data, name
    assert "failed" not in (out / "plane.csv").read_text()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_an_interrupted_new_plane_leaves_the_earlier_one_whole_and_resumes(tmp_path, capsys,
                                                                             sig):
    out = tmp_path / "plane"
    assert _plane(capsys, out)[0] == 0  # the earlier plane, finished
    before = snapshot(out)
    assert {"plane.nc", "plane.csv", "plane.png", "blocks/block_00003.npz"} <= set(before)
    cmd = [str(GEAR), "plane", str(fmu_path()), "--x", "En:0.3:1.6:8", "--y", "b:0:0.12:2",
           "--block", "1x1", "--workers", "0", "--transient", "400", "--record", "64",
           "--lyapunov", "0", "--no-progress", *FAST, "--out", str(out)]
    code, err = _interrupt(cmd, lambda _: len(list(out.glob(".blocks.*.tmp/block_*.npz"))) >= 2,
                           sig)
    assert code in ((130,) if sig == signal.SIGINT else (-9, 137)), err
    # Every file of the earlier plane as it was; the new one's blocks beside it.
    now = snapshot(out)
    assert {k: v for k, v in now.items() if not k.startswith(".blocks.")} == before
    work = [p for p in out.iterdir() if p.name.startswith(".blocks.")]
    assert len(work) == 1 and work[0].is_dir(), work
    kept = {p.name: p.read_bytes() for p in work[0].glob("block_*.npz")}
    assert 2 <= len(kept) < 16, sorted(kept)

    done = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    # The interrupted run's blocks were used (not recomputed) and replace the earlier plane.
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")], sorted(os.listdir(out))
    blocks = out / "blocks"
    assert sorted(p.name for p in blocks.glob("block_*.npz")) == \
        [f"block_{i:05d}.npz" for i in range(16)]
    for name, data in kept.items():
        assert (blocks / name).read_bytes() == data, name
    runs = [x for x in (blocks / "log.txt").read_text().splitlines() if x.startswith("run ")]
    assert len(runs) == 2 and f"finished={len(kept)} pending={16 - len(kept)}" in runs[1], runs
    rows = (out / "plane.csv").read_text().splitlines()
    assert len(rows) == 17 and "failed" not in "".join(rows)
    assert (out / "plane.nc").read_bytes() != before["plane.nc"]


def test_a_commit_cut_between_its_renames_is_finished_by_the_next_run(tmp_path):
    from gearsim.store.blocks import BlockStore

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "plane"
    (out / f".blocks.old.{dead.pid}.tmp").mkdir(parents=True)
    (out / f".blocks.old.{dead.pid}.tmp" / "block_00000.npz").write_bytes(b"earlier")
    (out / f".blocks.{dead.pid}.tmp").mkdir()
    (out / f".blocks.{dead.pid}.tmp" / "block_00000.npz").write_bytes(b"complete")
    store = BlockStore(out)
    store.commit()  # nothing of this process's; removes the killed run's leftovers only
    assert sorted(os.listdir(out)) == []

    (out / f".blocks.old.{dead.pid}.tmp").mkdir(parents=True)
    (out / f".blocks.{dead.pid}.tmp").mkdir()
    (out / f".blocks.{dead.pid}.tmp" / "block_00000.npz").write_bytes(b"complete")
    from gearsim.store import blocks as module

    module._finish_commit(out)
    assert sorted(os.listdir(out)) == ["blocks"]
    assert (out / "blocks" / "block_00000.npz").read_bytes() == b"complete"


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_sweep_and_the_earlier_result_stays(tmp_path, sig, status):
    out = tmp_path / "sweep"
    base = [str(GEAR), "sweep", str(fmu_path()), "--param", "omega", "--start", "0.8",
            "--stop", "1.0", "--transient", "300", "--record", "64", "--lyapunov", "0", *FAST,
            "--out", str(out)]
    first = subprocess.run(base + ["--num", "2"], capture_output=True, text=True, timeout=120)
    assert first.returncode == 0, first.stderr
    before = snapshot(out)
    part = out / "summary.csv.part"
    code, err = _interrupt(base + ["--num", "60"],
                           lambda _: part.is_file() and len(part.read_text().splitlines()) >= 3,
                           sig, wait=60, poll=0.01)
    assert code == status, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == \
        f"gear sweep: stopped by {sig.name}", err
    now = snapshot(out)
    for name, data in before.items():
        assert now[name] == data, name


@contextlib.contextmanager
def _dask_scheduler():
    """A dask scheduler on a free local port, accepting connections (within 30 s): yields its
    address; stopped afterwards."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                              "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        yield f"tcp://127.0.0.1:{port}"
    finally:
        sched.terminate()
        sched.wait(timeout=30)


def test_a_scheduler_without_workers_is_one_line(tmp_path):
    pytest.importorskip("distributed")
    with _dask_scheduler() as address:
        env = {**os.environ, "GEARSIM_WORKERS_WAIT_S": "2"}
        r = subprocess.run([str(GEAR), "plane", str(fmu_path()), "--x", "En:0.3:1.6:2",
                            "--y", "b:0:0.12:2", "--record", "16", "--no-progress",
                            "--scheduler", address, "--out", str(tmp_path / "plane")],
                           env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines()[-1] == (
        f"gear plane: --scheduler: {address}: a scheduler with workers (none "
        "joined within 2 s)"), r.stderr
    assert "Traceback" not in r.stderr


def test_workers_that_cannot_import_the_harness_are_one_line_and_nothing_written(tmp_path):
    pytest.importorskip("distributed")
    import sysconfig

    # A worker from the same interpreter without its site initialisation (-S): dask and numpy
    # come from PYTHONPATH, the harness (installed through a .pth file) is missing.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = sysconfig.get_paths()["purelib"]
    out = tmp_path / "plane"
    with _dask_scheduler() as address:
        worker = subprocess.Popen([sys.executable, "-S", "-m", "distributed.cli.dask_worker",
                                   address, "--nthreads", "1", "--no-nanny", "--no-dashboard"],
                                  cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        try:
            r = subprocess.run([str(GEAR), "plane", str(fmu_path()), "--x", "En:0.3:1.6:2",
                                "--y", "b:0:0.12:2", "--record", "16", "--no-progress",
                                "--scheduler", address, "--out", str(out)],
                               capture_output=True, text=True, timeout=120)
        finally:
            worker.terminate()
            worker.wait(timeout=30)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"gear plane: --scheduler: {address}: workers that import the "
                               "harness (start them with .venv/bin/dask worker; "), r.stderr
    assert "gearsim" in lines[0], r.stderr
    assert not out.exists(), sorted(os.listdir(out))


def test_a_read_only_disk_is_refused_up_front(tmp_path, capsys):
    where = tmp_path / "ro"
    where.mkdir()
    if not (hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("mount")):
        pytest.skip("mounting a read-only tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(where)],
                       capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"mount refused: {r.stderr.decode(errors='replace').strip()}")
    try:
        for argv in (SWEEP, PLANE, COUPLE):
            args = [a.replace("{fmu}", str(fmu_path())).replace("{out}", str(where / "x"))
                    for a in argv]
            code, _, err = run_main(args, capsys)
            assert code == 2, err
            assert err.strip() == (f"gear {argv[0]}: --out: {where / 'x'}: a writable location "
                                   f"({where} is not writable)"), err
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_ctrl_c_stops_a_plane_on_a_local_cluster_without_worker_tracebacks(tmp_path):
    pytest.importorskip("distributed")
    out, tmp = tmp_path / "plane", tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    cmd = [str(GEAR), "plane", str(fmu_path()), "--x", "En:0.3:1.6:6", "--y", "b:0:0.12:4",
           "--block", "1x1", "--workers", "2", "--transient", "6000", "--record", "64",
           "--lyapunov", "0", "--no-progress", *FAST, "--out", str(out)]
    # SIGINT to the whole group, as Ctrl-C in a terminal.
    code, err = _interrupt(cmd, lambda _: list((out / "blocks").glob("block_*.npz")),
                           signal.SIGINT, env=env, wait=120, poll=0.05)
    assert code == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1] == "gear plane: stopped by SIGINT", err
    # No extracted FMU is left behind, neither the client's nor the workers'.
    assert not list(tmp.glob("gearsim-fmu-*")), list(tmp.iterdir())


def test_only_distributeds_sync_cancel_race_is_kept_out_of_the_log():
    import logging
    import sys

    from gearsim.distribute import _SyncCancelRace

    def record_of(filename: str, name: str) -> logging.LogRecord:
        ns: dict = {}
        exec(compile(f"def {name}():\n    return future  # noqa: F821\n", filename, "exec"),
             ns)
        try:
            ns[name]()
        except NameError:
            info = sys.exc_info()
        return logging.LogRecord("tornado.application", logging.ERROR, __file__, 1,
                                 "Exception in callback %r", ("cb",), info)

    race = _SyncCancelRace()
    lib = "/venv/lib/python3.11/site-packages/distributed/utils.py"
    assert not race.filter(record_of(lib, "cancel"))
    assert race.filter(record_of(lib, "other"))  # another function's NameError is shown
    assert race.filter(record_of("/elsewhere/utils.py", "cancel"))
    assert race.filter(logging.LogRecord("tornado.application", logging.ERROR, __file__, 1,
                                         "no exception", (), None))


def test_a_failed_block_task_names_its_cause_on_one_line():
    pytest.importorskip("distributed")
    from types import SimpleNamespace

    from distributed import KilledWorker
    from distributed.client import FutureCancelledError

    from gearsim.distribute import task_failure

    lost = {"pid 4242": "killed by signal 9"}
    killed = KilledWorker("plane-x-00003", SimpleNamespace(address="tcp://127.0.0.1:4000"), 1)
    assert task_failure(killed, None, lost) == (
        "its worker died while running it, 2 times (last tcp://127.0.0.1:4000; worker pid 4242 "
        "killed by signal 9; see that worker's log)")
    forgotten = FutureCancelledError("plane-x-00003", "already forgotten")
    gone = SimpleNamespace(status="closed")
    assert task_failure(forgotten, gone, {}) == (
        "the scheduler cancelled it (already forgotten); the connection to the scheduler was "
        "lost (client closed)")
    empty = SimpleNamespace(status="running", scheduler_info=lambda: {"workers": {}})
    assert task_failure(forgotten, empty, lost) == (
        "the scheduler cancelled it (already forgotten); the scheduler has no worker left; "
        "worker pid 4242 killed by signal 9")
    assert task_failure(RuntimeError("Error during deserialization\n  of the task graph"),
                        empty) == "RuntimeError: Error during deserialization of the task graph"


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    found = []
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _figure_helper(pid: int) -> bool:
    """Whether process ``pid`` is gear plane's figure helper (gearsim.plot.process)."""
    try:
        return b"gearsim.plot.process" in pathlib.Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_command_starts_stops_it_cleanly(tmp_path, sig, status):
    # gear plane starts its figure's helper before it imports the harness or parses its
    # arguments: a signal then (or a moment later) is the one line and the status of any stop.
    if not pathlib.Path("/proc/self/stat").is_file():
        pytest.skip("needs /proc to see the helper start")
    out = tmp_path / "plane"
    cmd = [str(GEAR), "plane", str(fmu_path()), "--x", "En:0.3:1.6:6", "--y", "b:0:0.12:4",
           "--transient", "6000", "--record", "64", "--lyapunov", "0", "--no-progress", *FAST,
           "--out", str(out)]

    def helper_started(proc) -> bool:
        return any(_figure_helper(c) for c in _children(proc.pid))

    code, err = _interrupt(cmd, helper_started, sig, wait=120, poll=0.002)
    assert code == status, err
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == f"gear plane: stopped by {sig.name}", err
    assert not (out / "plane.nc").exists()


def test_ctrl_c_while_a_local_cluster_starts_stops_it_cleanly(tmp_path):
    pytest.importorskip("distributed")
    if not pathlib.Path("/proc/self/stat").is_file():
        pytest.skip("needs /proc to see the cluster's processes start")
    out, tmp = tmp_path / "plane", tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    cmd = [str(GEAR), "plane", str(fmu_path()), "--x", "En:0.3:1.6:6", "--y", "b:0:0.12:4",
           "--block", "1x1", "--workers", "2", "--transient", "6000", "--record", "64",
           "--lyapunov", "0", "--no-progress", *FAST, "--out", str(out)]
    workers: list[int] = []

    def starting(proc) -> bool:
        if "python" in os.path.basename(os.readlink(f"/proc/{proc.pid}/exe")):
            # The cluster's first processes are starting (the figure's helper, started first
            # of all, is not one of them).
            workers[:] = [c for c in _children(proc.pid) if not _figure_helper(c)]
        return bool(workers)

    def not_started() -> None:
        assert workers, "no cluster process seen"
        assert not list(out.glob("blocks/block_*.npz")), "the cluster had started already"

    # SIGINT to the whole group, as Ctrl-C in a terminal.
    code, err = _interrupt(cmd, starting, signal.SIGINT, env=env, wait=120, poll=0.005,
                           check=not_started)
    assert code == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1] == "gear plane: stopped by SIGINT", err
    assert err.count("stopped by") == 1, err
    assert len(list(out.glob("blocks/block_*.npz"))) < 24  # stopped, not run to the end
    time.sleep(2)
    alive = [p for p in workers if pathlib.Path(f"/proc/{p}").exists()
             and "zombie" not in pathlib.Path(f"/proc/{p}/status").read_text()]
    assert not alive, alive
    assert not list(tmp.glob("gearsim-fmu-*")), list(tmp.iterdir())
