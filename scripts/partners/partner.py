"""Shared base of the drivetrain partner models (``motor.py``, ``load.py``), exported as FMI 2.0
co-simulation FMUs with pythonfmu (``scripts/partners/build``).

:class:`PartnerSlave` adds to pythonfmu's ``Fmi2Slave`` what its model descriptions lack and
the project's checks ask for (``fmpy validate``):

- ``unit`` attributes on Real variables and the matching ``UnitDefinitions``;
- ``ModelStructure/InitialUnknowns`` for outputs computed at initialization;
- a GUID derived from the model name and its variables, so it changes exactly when they do
  (pythonfmu draws a new one per build);
- parameter checks at ``fmi2ExitInitializationMode`` that name the variable and the allowed
  range: a refused value is logged with status fmi2Error there, and every ``fmi2DoStep``
  then fails with it (no Python exception ever reaches pythonfmu's wrapper, which cannot
  recover from one). pythonfmu forwards log messages only after ``fmi2SetDebugLogging``
  turned logging on (the harness's master does so).

The module is bundled into each FMU beside the model script (pythonfmu project file).
"""

from __future__ import annotations

import math
import uuid
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

#: SI base-unit exponents (kg, m, s, rad) of the units the partners use.
UNITS = {
    "rad/s": {"rad": 1, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
    "s": {"s": 1},
}

_GUID_NAMESPACE = uuid.UUID("6f1c2d3e-8a4b-5c6d-9e0f-1a2b3c4d5e6f")


class PartnerSlave(Fmi2Slave):
    """pythonfmu slave with units, initial unknowns, a stable GUID and checked parameters."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._units: dict[str, str] = {}
        #: name -> (lower bound, upper bound, lower inclusive) for :meth:`check_parameters`.
        self._ranges: dict[str, tuple[float, float, bool]] = {}

    def real(self, name: str, start: float, causality: Fmi2Causality, unit: str | None,
             description: str, *, variability: Fmi2Variability | None = None,
             initial: Fmi2Initial | None = None, low: float = -math.inf, high: float = math.inf,
             low_inclusive: bool = True) -> None:
        """Set attribute ``name`` to ``start`` and register it as a Real FMU variable."""
        setattr(self, name, float(start))
        if causality == Fmi2Causality.parameter and variability is None:
            variability = Fmi2Variability.fixed
        self.register_variable(Real(name, causality=causality, variability=variability,
                                    initial=initial, description=description))
        if unit is not None:
            if unit not in UNITS:
                raise ValueError(f"{name}: unit {unit!r} is not in partner.UNITS")
            self._units[name] = unit
        if causality == Fmi2Causality.parameter:
            self._ranges[name] = (low, high, low_inclusive)

    # -- parameter checks ----------------------------------------------------------------------

    def check_parameters(self) -> None:
        """Raise ValueError naming the first parameter that is not finite or out of range."""
        for name, (low, high, inclusive) in self._ranges.items():
            value = getattr(self, name)
            ok = math.isfinite(value) and value <= high and (value >= low if inclusive else value > low)
            if not ok:
                left = "[" if inclusive and math.isfinite(low) else "("
                right = "]" if math.isfinite(high) else ")"
                raise ValueError(f"{name} = {value!r} is out of range: allowed "
                                 f"{left}{low:g}, {high:g}{right}")

    # pythonfmu's C++ wrapper cannot take a Python exception: it reports fmi2Fatal and leaves
    # the interpreter in a state that crashes at a later garbage collection. So no exception
    # leaves these methods: a refusal is logged (fmi2Error status) and remembered, and every
    # later doStep fails with it.

    def exit_initialization_mode(self):
        self._refusal = None
        try:
            self.check_parameters()
            self.initialize()
        except Exception as e:  # noqa: BLE001
            self._refusal = f"{self.modelName}: {e}"
            self.log(self._refusal, Fmi2Status.error)

    def do_step(self, current_time: float, step_size: float) -> bool:
        refusal = getattr(self, "_refusal", None)
        if refusal is not None:
            self.log(f"{refusal} (refused at initialization; no step is taken)",
                     Fmi2Status.error)
            return False
        try:
            return bool(self.step(current_time, step_size))
        except Exception as e:  # noqa: BLE001
            self.log(f"{self.modelName}: step at t = {current_time!r} s failed: "
                     f"{type(e).__name__}: {e}", Fmi2Status.error)
            return False

    def initialize(self) -> None:
        """Compute the outputs at the start (after the parameters are checked); raise
        ValueError to refuse the parameters."""

    def step(self, current_time: float, step_size: float) -> bool:
        """Advance from ``current_time`` by ``step_size`` [s]; False (after logging why) to
        fail the step."""
        raise NotImplementedError

    # -- model description --------------------------------------------------------------------

    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:
        names = sorted(self.vars[vr].name for vr in self.vars)
        self.guid = uuid.uuid5(_GUID_NAMESPACE, self.modelName + "|" + "|".join(names))
        root = super().to_xml(model_options)
        if self._units:
            defs = Element("UnitDefinitions")
            for unit in sorted(set(self._units.values())):
                u = SubElement(defs, "Unit", name=unit)
                SubElement(u, "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})
            root.insert(list(root).index(root.find("CoSimulation")) + 1, defs)
        for sv in root.iter("ScalarVariable"):
            unit = self._units.get(sv.get("name"))
            if unit is not None:
                sv.find("Real").set("unit", unit)
        outputs = [i for i, v in enumerate(self.vars.values(), start=1)
                   if v.causality == Fmi2Causality.output and v.initial != Fmi2Initial.exact]
        if outputs:
            structure = root.find("ModelStructure")
            unknowns = SubElement(structure, "InitialUnknowns")
            for index in outputs:
                SubElement(unknowns, "Unknown", index=str(index))
        return root
