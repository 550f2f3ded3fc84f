"""A plane whose settings follow its y axis (Fig. 7's ξ × T₁ panel: T₂ = T₁ and T_L from both)
equals the planes of its rows run one by one with each row's derived settings, bit for bit,
whether the rows run on threads in this process (the default) or on a LocalCluster.

:func:`gearsim.presets.run_derived_rows` runs :func:`gearsim.studies.plane.run_plane` once per
row with ``derived_values`` of the row's centre and assembles the rows. Checked on 4 × 2 cells
of the panel's ranges (100 + 60 periods, λ₁ off): every cell's class, period and samples equal
the direct run's, the rows really got different torques, and the metadata says where they ran.
"""

from __future__ import annotations

import numpy as np

from gearfmu import fmu_path

from gearsim.compute.grid import Axis
from gearsim.presets import PRESETS, derived_values, run_derived_rows
from gearsim.studies.plane import run_plane

PANEL = next(p for p in PRESETS["7"].panels if p.derived)
X = (PANEL.x[0], PANEL.x[1], PANEL.x[2], 4)
Y = (PANEL.y[0], PANEL.y[1], PANEL.y[2], 2)
RUN = dict(transient=100, record=60, lyapunov=0, progress=False)


def direct_rows(tmp_path):
    """Each row of the plane as its own run_plane with the row's derived settings."""
    ya = Axis.of(Y)
    rows = []
    for i in range(ya.n):
        row = Axis(ya.name, float(ya.edges[i]), float(ya.edges[i + 1]), 1)
        extra = derived_values(PANEL.derived, {**PANEL.settings, ya.name: row.centre(0)})
        rows.append((extra, run_plane(fmu_path(), X, row, settings={**PANEL.settings, **extra},
                                      out=tmp_path / f"direct_{i}", figure=False, **RUN)))
    return rows


def test_rows_on_threads_and_on_a_cluster_equal_the_rows_run_alone(tmp_path):
    direct = direct_rows(tmp_path)
    # The derived torques differ from row to row (else the test would show nothing).
    assert direct[0][0]["TL"] != direct[1][0]["TL"]
    assert direct[0][0]["T2"] == Y[1] + (Y[2] - Y[1]) / 4
    for workers, where in ((None, "threads in one process"), (1, "LocalCluster(1 workers)")):
        ds = run_derived_rows(fmu_path(), X, Y, settings=PANEL.settings, derived=PANEL.derived,
                              out=tmp_path / f"derived_{workers}", workers=workers, **RUN)
        assert where in ds.attrs["cluster"]
        for i, (_, row) in enumerate(direct):
            for name in ("class", "period", "samples"):
                a, b = ds[name].values[i], row[name].values[0]
                assert a.shape == b.shape, name
                assert np.array_equal(a, b, equal_nan=True), (workers, i, name)
