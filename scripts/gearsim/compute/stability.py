"""The codes of a plane's Floquet stability flag (``gear plane --stability``): what the
cells, the store, the figure and the summary share. The shooting itself is
:mod:`gearsim.orbits.floquet` (the orbits layer, above this one).
"""

from __future__ import annotations

import numpy as np

__all__ = ["STABILITY_TOL", "STABILITY_NAMES", "STABILITY_CODE", "stability_counts"]

#: |μ| beyond 1 by more than this flags a periodic cell ``unstable``
#: (:mod:`gearsim.orbits.floquet` says why this much).
STABILITY_TOL = 1e-3
#: Codes of the ``stability`` variable (``none``: not a periodic cell, or not asked).
STABILITY_NAMES = ("none", "stable", "unstable", "newton_failed", "no_state")
STABILITY_CODE = {name: i for i, name in enumerate(STABILITY_NAMES)}


def stability_counts(stab: np.ndarray) -> dict[str, int]:
    """Cells per stability code (``none`` left out)."""
    counts = np.bincount(np.asarray(stab, dtype=int).ravel(), minlength=len(STABILITY_NAMES))
    return {STABILITY_NAMES[i]: int(counts[i]) for i in range(1, len(STABILITY_NAMES))}
