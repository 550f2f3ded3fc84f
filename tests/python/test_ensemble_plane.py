"""Plane cells and fresh-start sweep values computed as ensemble members equal the same
cells computed one by one, bit for bit.

:func:`gearsim.compute.cells.compute_block` runs the cells of a block that share the mesh
period as the members of FMU ensembles (:mod:`gearsim.compute.ensemble`); ``ensemble = 1``
forces the single-instance path. Checked on a 5 × 3 block of Eₙ × T_L at ω = 0.86 (300 + 200
periods; the T_L = 0 row holds two chaotic cells, two Period-2 and an unconverged one, the
T_L = ±2e15 N·m rows diverge at the first step in the same ensemble), for every λ₁ mode: the
same classes, periods, samples, λ₁ (and its window) and details bit for bit, the diverging
members failed alone with the FMU's reason, and the ensemble path really used (every cell a
member). Also: ensembles of a few members give the same bits, cells whose mesh periods differ
(an ω axis along the block) run one by one, ``--init continuation`` never uses ensembles, and
fresh-start sweeps (Eₙ; T_L with a diverging value) give the same points either way.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearfmu import fmu_path

from gearsim.compute.cells import compute_block
from gearsim.compute.grid import CLASS_CODE, Axis, PlaneSpec, make_blocks
from gearsim.fmu import file_sha256

COMPARED = ("class", "period", "lle", "lle_window", "samples", "detail")


def spec_for(x: str, y: str, *, lyapunov: int, cells: str = "all", ensemble: int = 0,
             init: str = "fixed", rows: int = 3, cols: int = 5, settings=(("omega", 0.86),),
             transient: int = 300, record: int = 200) -> PlaneSpec:
    fmu = str(fmu_path())
    return PlaneSpec(fmu=fmu, fmu_sha256=file_sha256(fmu), model="CombiningGear",
                     x=Axis.parse(x), y=Axis.parse(y), transient=transient, record=record,
                     settings=tuple(settings), init=init, block_rows=rows, block_cols=cols,
                     lyapunov=lyapunov, observe="delta13", eps1=1e-2, eps2=1e-4, kmax=64,
                     keep_samples=record, lyapunov_cells=cells, ensemble=ensemble)


def both(spec: PlaneSpec, ensemble: int = 0):
    import dataclasses

    block = make_blocks(spec.y.n, spec.x.n, spec.block_rows, spec.block_cols)[0]
    alone = compute_block(dataclasses.replace(spec, ensemble=1), block)
    members = compute_block(dataclasses.replace(spec, ensemble=ensemble), block)
    return alone, members


def assert_same(alone, members) -> None:
    for name in COMPARED:
        np.testing.assert_array_equal(alone[name], members[name], err_msg=name, strict=True)
    a, b = alone["samples"], members["samples"]
    assert np.array_equal(a.view(np.uint64), b.view(np.uint64))  # NaN payloads too
    assert np.array_equal(np.asarray(alone["lle"]).view(np.uint64),
                          np.asarray(members["lle"]).view(np.uint64))
    for ma, mb in zip(alone["message"], members["message"]):
        assert bool(ma) == bool(mb)
        # The same reason of the FMU after "failed: " (the first words say which call).
        assert ma.split("failed: ")[-1] == mb.split("failed: ")[-1]


X, Y = "En:0.1:0.6:5", "TL:-3e15:3e15:3"


@pytest.mark.parametrize("lyapunov,cells", [(0, "all"), (2, "all"), (2, "aperiodic"),
                                            (1, "aperiodic")])
def test_members_give_the_bits_of_single_cells(lyapunov, cells):
    alone, members = both(spec_for(X, Y, lyapunov=lyapunov, cells=cells))
    assert alone["members"] == 0 and members["members"] == 15
    assert_same(alone, members)
    codes = members["class"].reshape(3, 5)
    failed = CLASS_CODE["failed"]
    assert (codes[0] == failed).all() and (codes[2] == failed).all()
    assert (codes[1] != failed).all()  # the members beside the diverging ones went on
    for m in members["message"].reshape(3, 5)[[0, 2]].ravel():
        assert "diverged" in m
    # The mix the comparison covers: periodic and non-periodic cells in one ensemble.
    kinds = {int(c) for c in codes[1]}
    assert CLASS_CODE["P"] in kinds and kinds - {CLASS_CODE["P"]}, codes[1]
    if lyapunov:
        lle = members["lle"].reshape(3, 5)[1]
        if cells == "all":
            assert np.isfinite(lle).all()
        else:  # periodic cells have no λ₁, the others do
            assert (np.isfinite(lle) == (codes[1] != CLASS_CODE["P"])).all()


def test_small_ensembles_and_a_period_axis():
    # Ensembles of at most 2 members (chunks of 2, 2 and 1 members).
    alone, members = both(spec_for(X, "TL:-1:1:1", lyapunov=2, cells="aperiodic", rows=1,
                                   transient=200, record=100), ensemble=2)
    assert members["members"] == 5  # chunks of 2, 2 and 1
    assert_same(alone, members)
    # ω along the block: every cell has its own mesh period, so none is a member.
    alone, members = both(spec_for("omega:0.8:0.9:3", "En:0.5:0.6:1", lyapunov=0, rows=1,
                                   cols=3, settings=(), transient=50, record=40))
    assert members["members"] == 0
    assert_same(alone, members)


@pytest.mark.parametrize("excitation,members", [(1, 5), (2, 0)])
def test_time_excitation_set_explicitly_still_uses_ensembles(excitation, members):
    # excitation = 1 is time excitation (the default): the cells are members; 2 is angle
    # excitation, whose mesh period follows each member's state: cell by cell.
    alone, got = both(spec_for(X, "TL:-1:1:1", lyapunov=0, rows=1, transient=40, record=40,
                               settings=(("omega", 0.86), ("excitation", excitation))))
    assert got["members"] == members
    assert_same(alone, got)


def test_continuation_runs_cell_by_cell():
    alone, members = both(spec_for(X, "TL:-1:1:1", lyapunov=0, init="continuation", rows=1,
                                   transient=40, record=40))
    assert members["members"] == 0
    assert_same(alone, members)


@pytest.mark.parametrize("lyapunov,estimate", [(0, "fit"), (2, "fit"), (1, "ends")])
def test_fresh_sweep_members_give_the_bits_of_single_values(lyapunov, estimate, monkeypatch):
    from gearsim.compute import sweep

    used = []
    plan = sweep._ensemble_sweep

    def counted(*args, **kwargs):
        got = plan(*args, **kwargs)
        used.append(got is not None)
        return got

    monkeypatch.setattr(sweep, "_ensemble_sweep", counted)
    kw = dict(n=40, Ttr=60, u0=None, lyapunov=lyapunov, lle_estimate=estimate,
              direction="both")
    # En at ω = 0.86 (periodic and chaotic values); T_L with one diverging value.
    for param, values, settings in (
            ("En", [0.15, 0.35, 0.45, 0.55], {"omega": 0.86, "steps_per_period": 64}),
            ("TL", [-50.0, 0.0, 2e15, 50.0], {"omega": 0.86, "En": 0.55,
                                              "steps_per_period": 64})):
        alone = sweep.orbit_diagram(str(fmu_path()), param, values, ensemble=1,
                                    settings=settings, **kw)
        members = sweep.orbit_diagram(str(fmu_path()), param, values, ensemble=0,
                                      settings=settings, **kw)
        assert len(alone) == len(members) == 8
        for a, b in zip(alone, members):
            assert (a.direction, a.index, a.value) == (b.direction, b.index, b.value)
            assert a.classification.cls == b.classification.cls
            assert a.classification.period == b.classification.period
            np.testing.assert_array_equal(a.samples, b.samples, strict=True)
            for x, y in ((a.lle, b.lle), (a.lle_time, b.lle_time), (a.lle_ends, b.lle_ends)):
                assert np.float64(x).tobytes() == np.float64(y).tobytes()
            assert a.failed == b.failed
            assert a.message.split("failed: ")[-1] == b.message.split("failed: ")[-1]
        if param == "TL":
            # (values sorted up, then down)
            assert [p.failed for p in members] == [False] * 3 + [True] * 2 + [False] * 3
            assert all("diverged" in p.message for p in members if p.failed)
    assert used == [False, True, False, True]  # ensemble=1 never plans members
