"""The coupled drivetrain: CombiningGear with a motor and a shaft on each pinion and a load on the
gear, as a System Structure and Parameterization (SSP 1.0) file.

Components, in this order (the order of the SSD, which the harness master's Gauss–Seidel
sweep follows: the partners step first, the gear then integrates its step under the torques
they computed for the step's end), all native FMUs of this project's library:

- ``motor1``, ``motor2``: ``Motor.fmu``, speed-controlled drives (PI on a set-point ramp,
  torque lag and limit);
- ``shaft1``, ``shaft2``: ``Shaft.fmu``, torsional spring-dampers from each motor's rotor
  (the shaft's inertia ``J_a``) to its pinion;
- ``load``: ``Load.fmu``, TL = T0 + c1 w + c2 w|w|;
- ``gear``: ``CombiningGear.fmu`` in angle excitation (``excitation = 2``: the mesh phase follows
  the gear's rotation) with its energy accounting on (``energy_balance = true``).

Connections (SI units): ``motor1.T → shaft1.T_a``, ``shaft1.T_b → gear.T1`` (and the same for
2), ``load.TL → gear.TL`` [N·m]; ``shaft1.w_a → motor1.w``, ``gear.w1 → shaft1.w_b``,
``gear.w3 → load.w`` [rad/s]. The gear's and the shafts' other outputs that the harness
records are declared as unconnected output connectors, so that any SSP tool (fmpy's
``simulate_ssp`` too) records them.

The file (``write_ssp``): ``SystemStructure.ssd`` with the connections, the units, a default
experiment and one system-level parameter binding whose values use hierarchical names
(``motor1.w_start``, ``gear.omega``), and the FMUs under ``resources/``. :func:`read_ssp`
reads any SSP of this shape back (fmpy's SSD reader, which also validates against the SSP
schema). :class:`RunUp` derives the parameter set of a run-up from a few physical settings.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import zipfile
from dataclasses import dataclass, field
from typing import Any, Mapping
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from .. import atomic

__all__ = [
    "COMPONENTS",
    "CONNECTIONS",
    "HISTORY_COLUMNS",
    "GEAR_COLUMNS",
    "check_gear_outputs",
    "recorded_outputs",
    "RunUp",
    "System",
    "gear_constants",
    "write_ssp",
    "read_ssp",
    "fmpy_parameter_set",
]

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}

#: Component name -> FMU model identifier (the file resources/<identifier>.fmu).
COMPONENTS: dict[str, str] = {
    "motor1": "Motor",
    "motor2": "Motor",
    "shaft1": "Shaft",
    "shaft2": "Shaft",
    "load": "Load",
    "gear": "CombiningGear",
}

#: (start component, start connector, end component, end connector).
CONNECTIONS: tuple[tuple[str, str, str, str], ...] = (
    ("motor1", "T", "shaft1", "T_a"),
    ("motor2", "T", "shaft2", "T_a"),
    ("shaft1", "T_b", "gear", "T1"),
    ("shaft2", "T_b", "gear", "T2"),
    ("load", "TL", "gear", "TL"),
    ("shaft1", "w_a", "motor1", "w"),
    ("shaft2", "w_a", "motor2", "w"),
    ("gear", "w1", "shaft1", "w_b"),
    ("gear", "w2", "shaft2", "w_b"),
    ("gear", "w3", "load", "w"),
)

#: The columns of a run-up's history (``history.csv`` of ``gear couple``), in order: the
#: communication point ``time`` and the step ``h`` that ended there, the torques the gear was
#: held at (``T1``, ``T2``, ``TL``), the motors' set-points (``w_ref1``, ``w_ref2``), outputs
#: of the gear (:data:`GEAR_COLUMNS`), the motor torques the shafts were held at (``T_a1``,
#: ``T_a2``) and outputs of the shafts (:data:`SHAFT_COLUMNS`).
HISTORY_COLUMNS = ("time", "h", "w1", "w2", "w3", "mesh_frequency", "delta13", "delta23",
                   "delta13_rate", "delta23_rate", "F13", "F23",
                   "T1", "T2", "TL", "theta1", "theta2", "theta3", "phase", "energy",
                   "dissipated_energy", "excitation_work", "w_ref1", "w_ref2",
                   "T_a1", "T_a2", "w_a1", "w_a2", "theta_a1", "theta_a2", "phi1", "phi2",
                   "shaft_energy1", "shaft_energy2", "shaft_dissipated1", "shaft_dissipated2",
                   "shaft_work_b1", "shaft_work_b2")

#: The shafts' columns of the history: column → (component, output).
SHAFT_COLUMNS = {f"{col}{k}": (f"shaft{k}", out) for k in (1, 2) for col, out in (
    ("w_a", "w_a"), ("theta_a", "theta_a"), ("phi", "phi"), ("shaft_energy", "energy"),
    ("shaft_dissipated", "dissipated_energy"), ("shaft_work_b", "work_b"))}

#: The columns the master supplies itself (the held inputs, the motors' set-points).
MASTER_COLUMNS = ("time", "h", "T1", "T2", "TL", "w_ref1", "w_ref2", "T_a1", "T_a2")

#: The gear outputs of the history: every other column (in history order).
GEAR_COLUMNS = tuple(c for c in HISTORY_COLUMNS
                     if c not in MASTER_COLUMNS and c not in SHAFT_COLUMNS)

#: Unconnected outputs of the partners declared as connectors (recorded by SSP tools).
PARTNER_RECORDED = {"motor1": ("w_ref",), "motor2": ("w_ref",),
                    **{f"shaft{k}": ("theta_a", "phi", "energy", "dissipated_energy", "work_b")
                       for k in (1, 2)}}


def check_gear_outputs(md) -> None:
    """Every gear column of the history is a Real output of the gear FMU whose model
    description is ``md`` (fmpy's ``read_model_description``); ValueError naming the missing
    ones otherwise."""
    variables = {v.name: v for v in md.modelVariables}
    bad = [c for c in GEAR_COLUMNS if c not in variables
           or variables[c].causality != "output" or variables[c].type != "Real"]
    if bad:
        raise ValueError(f"{md.modelName} lacks the Real outputs {', '.join(bad)} that a "
                         "run-up history records")


def recorded_outputs(fmus: Mapping[str, str | pathlib.Path]) -> dict[str, tuple]:
    """The unconnected outputs declared as connectors of each component, with their units from
    the model descriptions of ``fmus`` (model identifier → ``.fmu``): the gear columns of the
    history that no connection carries, and :data:`PARTNER_RECORDED`.
    ``{component: ((name, unit or None), ...)}``."""
    from fmpy import read_model_description

    def units(model: str) -> dict[str, str | None]:
        md = read_model_description(str(fmus[model]))
        return {v.name: v.unit or (v.declaredType.unit if v.declaredType else None)
                for v in md.modelVariables}

    gear_md = read_model_description(str(fmus["CombiningGear"]))
    check_gear_outputs(gear_md)
    connected = {sc for s, sc, _e, _ec in CONNECTIONS if s == "gear"}
    gear_units = units("CombiningGear")
    out: dict[str, tuple] = {"gear": tuple((c, gear_units[c]) for c in GEAR_COLUMNS
                                           if c not in connected)}
    for comp, names in PARTNER_RECORDED.items():
        u = units(COMPONENTS[comp])
        out[comp] = tuple((n, u.get(n)) for n in names)
    for comp, ports in out.items():
        for n, unit in ports:
            if unit is not None and unit not in UNITS:
                raise ValueError(f"{comp}.{n}: unit {unit!r} is not among the SSD's units "
                                 f"({', '.join(UNITS)})")
    return out

#: Units of the connected ports.
PORT_UNITS = {"T": "N.m", "T1": "N.m", "T2": "N.m", "TL": "N.m", "T_a": "N.m", "T_b": "N.m",
              "w": "rad/s", "w1": "rad/s", "w2": "rad/s", "w3": "rad/s", "w_a": "rad/s",
              "w_b": "rad/s"}

#: SI base-unit exponents of the units the SSD names.
UNITS = {
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
}


# ------------------------------------------------------------------------------------------------
# The run-up parameter set
# ------------------------------------------------------------------------------------------------


def gear_constants(gear_fmu: str | pathlib.Path, settings: Mapping[str, Any] | None = None) -> dict:
    """The gear's calculated parameters (``omega_n`` [rad/s], ``r1``, ``r3`` [m], ``a3``) and
    ``z1``, ``z3``, ``km1`` [N/m], ``bc`` [m], ``b``, ``En`` [-], ``psi1``, ``psi2`` [rad] with
    ``settings`` applied, read from an instance of the FMU (so that the run-up follows the
    FMU's own geometry)."""
    from ..fmu import GearFMU

    with GearFMU(gear_fmu, instance_name="constants") as g:
        g.reset(dict(settings or {}))
        return {name: g.get(name) for name in
                ("omega_n", "r1", "r3", "a3", "z1", "z3", "km1", "bc", "b", "En", "psi1",
                 "psi2")}


@dataclass(frozen=True)
class RunUp:
    """A drivetrain run-up: the motors' speed set-point ramps the mesh frequency from
    ``omega_start`` to ``omega_end`` (dimensionless, ω = Ω/ωₙ of modelDescription/documentation/model.md) between
    ``t_ramp_start`` and ``t_ramp_end`` [s]; the simulation stops at ``stop`` [s].

    - ``pinion_torque`` [N·m]: the drive torque per pinion at the start speed (the paper's
      T₀ = 400 N·m); the load then starts balanced, TL = 2 T₀ r₃/r₁, of which the share
      ``quadratic_share`` is quadratic drag c₂ w₃² (the rest the constant T0), so the torques
      rise along the run-up;
    - ``Kp`` [N·m·s/rad], ``Ki`` [N·m/rad], ``T_lag`` [s], ``T_max`` [N·m]: the motors' speed
      controller (``Motor.fmu``);
    - ``J_shaft`` [kg·m²], ``k_shaft`` [N·m/rad], ``d_shaft`` [N·m·s/rad]: each shaft's drive-end
      inertia (the motor's rotor), stiffness and damping (``Shaft.fmu``; with the pinion's
      J1 its mode is at √(k (1/J_shaft + 1/J1)), 1760 rad/s at the defaults);
    - ``gear``: further CombiningGear parameters by FMI name (e.g. ``{"En": 0.5}``).

    The gear starts at the set-point speed with both deflections at their static value under
    ``pinion_torque`` (Δ = b + T₀/(a₃ r₁ k_m1 b_c)) and deflection rates Δₖ′ = −Eₙ ω cos ψₖ,
    which cancel the transmission error's rate, so that the pinions start at exactly
    (z₃/z₁) w₃, the motors' set-point; the motors start at ``pinion_torque``, the shafts at
    the twist T₀/k that transmits it, their rotors at the pinions' speed.
    """

    omega_start: float = 1.3
    omega_end: float = 1.8
    t_ramp_start: float = 0.05
    t_ramp_end: float = 2.05
    stop: float = 2.1
    pinion_torque: float = 400.0
    quadratic_share: float = 0.3
    Kp: float = 2.0
    Ki: float = 40.0
    T_lag: float = 2e-3
    T_max: float = 1000.0
    J_shaft: float = 0.01
    k_shaft: float = 2e4
    d_shaft: float = 1.5
    gear: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("omega_start", "omega_end", "stop", "T_lag", "T_max", "J_shaft", "k_shaft"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"RunUp.{name} = {v!r} must be a positive number")
        if not (0 <= self.t_ramp_start <= self.t_ramp_end):
            raise ValueError(f"RunUp: need 0 <= t_ramp_start <= t_ramp_end, got "
                             f"{self.t_ramp_start!r}, {self.t_ramp_end!r}")
        if not (0.0 <= self.quadratic_share <= 1.0):
            raise ValueError(f"RunUp.quadratic_share = {self.quadratic_share!r} must be in [0, 1]")

    def replace(self, **changes: Any) -> "RunUp":
        return dataclasses.replace(self, **changes)

    def parameters(self, constants: Mapping[str, float]) -> dict[str, Any]:
        """The system parameter set (hierarchical names → values) for gear constants
        ``constants`` (:func:`gear_constants`)."""
        c = constants
        wn, z1, z3 = c["omega_n"], c["z1"], c["z3"]
        w1_start, w1_end = self.omega_start * wn / z1, self.omega_end * wn / z1
        w3_start = self.omega_start * wn / z3
        tl_start = 2.0 * self.pinion_torque * c["r3"] / c["r1"]
        static = c["b"] + self.pinion_torque / (c["a3"] * c["r1"] * c["km1"] * c["bc"])
        p: dict[str, Any] = {}
        rates = [-c["En"] * self.omega_start * math.cos(c[f"psi{k}"]) for k in (1, 2)]
        for name, value in {"excitation": 2, "omega": self.omega_start, "energy_balance": True,
                            "delta13": static, "delta23": static, "delta13_rate": rates[0],
                            "delta23_rate": rates[1], **dict(self.gear)}.items():
            p[f"gear.{name}"] = value
        for m in ("motor1", "motor2"):
            p.update({
                f"{m}.w_start": w1_start, f"{m}.w_end": w1_end,
                f"{m}.t_ramp_start": self.t_ramp_start, f"{m}.t_ramp_end": self.t_ramp_end,
                f"{m}.Kp": self.Kp, f"{m}.Ki": self.Ki, f"{m}.T_lag": self.T_lag,
                f"{m}.T_max": self.T_max, f"{m}.T": self.pinion_torque, f"{m}.w": w1_start,
            })
        for sh in ("shaft1", "shaft2"):
            p.update({
                f"{sh}.J_a": self.J_shaft, f"{sh}.k": self.k_shaft, f"{sh}.d": self.d_shaft,
                f"{sh}.w_a": w1_start, f"{sh}.phi": self.pinion_torque / self.k_shaft,
                f"{sh}.T_a": self.pinion_torque, f"{sh}.w_b": w1_start,
            })
        q = self.quadratic_share
        p.update({"load.T0": (1.0 - q) * tl_start, "load.c1": 0.0,
                  "load.c2": q * tl_start / (w3_start * w3_start), "load.w": w3_start})
        return p


# ------------------------------------------------------------------------------------------------
# Writing and reading the SSP
# ------------------------------------------------------------------------------------------------


def _ssd(name: str, parameters: Mapping[str, Any], stop: float, description: str,
         recorded: Mapping[str, tuple]) -> bytes:
    q = lambda prefix, tag: f"{{{NS[prefix]}}}{tag}"  # noqa: E731
    from xml.etree.ElementTree import register_namespace

    for prefix, uri in NS.items():
        register_namespace(prefix, uri)
    root = Element(q("ssd", "SystemStructureDescription"),
                   {"version": "1.0", "name": name, "generationTool": "CombiningGear gearsim"})
    system = SubElement(root, q("ssd", "System"), {"name": name, "description": description})
    bindings = SubElement(system, q("ssd", "ParameterBindings"))
    binding = SubElement(bindings, q("ssd", "ParameterBinding"))
    values = SubElement(binding, q("ssd", "ParameterValues"))
    pset = SubElement(values, q("ssv", "ParameterSet"), {"version": "1.0", "name": "parameters"})
    params = SubElement(pset, q("ssv", "Parameters"))
    for pname, value in parameters.items():
        el = SubElement(params, q("ssv", "Parameter"), {"name": pname})
        if isinstance(value, bool):
            SubElement(el, q("ssv", "Boolean"), {"value": "true" if value else "false"})
        elif isinstance(value, int):
            SubElement(el, q("ssv", "Integer"), {"value": str(value)})
        else:
            SubElement(el, q("ssv", "Real"), {"value": repr(float(value))})
    elements = SubElement(system, q("ssd", "Elements"))
    for comp, model in COMPONENTS.items():
        c = SubElement(elements, q("ssd", "Component"),
                       {"name": comp, "type": "application/x-fmu-sharedlibrary",
                        "source": f"resources/{model}.fmu"})
        conns = SubElement(c, q("ssd", "Connectors"))
        ports = [(e_conn, "input") for (_s, _sc, e, e_conn) in CONNECTIONS if e == comp]
        ports += [(s_conn, "output") for (s, s_conn, _e, _ec) in CONNECTIONS if s == comp]
        for port, kind in ports:
            cn = SubElement(conns, q("ssd", "Connector"), {"name": port, "kind": kind})
            SubElement(cn, q("ssc", "Real"), {"unit": PORT_UNITS[port]})
        for port, unit in recorded.get(comp, ()):
            cn = SubElement(conns, q("ssd", "Connector"), {"name": port, "kind": "output"})
            SubElement(cn, q("ssc", "Real"), {"unit": unit} if unit else {})
    connections = SubElement(system, q("ssd", "Connections"))
    for s, sc, e, ec in CONNECTIONS:
        SubElement(connections, q("ssd", "Connection"),
                   {"startElement": s, "startConnector": sc, "endElement": e, "endConnector": ec})
    units = SubElement(root, q("ssd", "Units"))
    for uname, exps in UNITS.items():
        u = SubElement(units, q("ssc", "Unit"), {"name": uname})
        SubElement(u, q("ssc", "BaseUnit"), {k: str(v) for k, v in exps.items()})
    SubElement(root, q("ssd", "DefaultExperiment"), {"startTime": "0.0", "stopTime": repr(stop)})
    indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8")


def write_ssp(path: str | pathlib.Path, parameters: Mapping[str, Any],
              fmus: Mapping[str, str | pathlib.Path], stop: float, *,
              name: str = "Drivetrain",
              description: str = "CombiningGear driven by two speed-controlled motors through "
                                 "torsional shafts, with a load on the gear") -> pathlib.Path:
    """Write the drivetrain SSP to ``path``: ``fmus`` maps each model identifier of
    :data:`COMPONENTS` to its ``.fmu`` file, ``parameters`` hierarchical names to values
    (bool → ssv:Boolean, int → ssv:Integer, float → ssv:Real), ``stop`` [s] is the default
    experiment's stop time. The file is written to a temporary name and renamed."""
    path = pathlib.Path(path)
    missing = sorted(set(COMPONENTS.values()) - set(fmus))
    if missing:
        raise ValueError(f"write_ssp: no FMU given for {', '.join(missing)}")
    for model, fmu in fmus.items():
        if not pathlib.Path(fmu).is_file():
            raise FileNotFoundError(f"write_ssp: {model}: {fmu} not found")
    for pname in parameters:
        comp = pname.partition(".")[0]
        if comp not in COMPONENTS:
            raise ValueError(f"write_ssp: parameter {pname!r} names no component "
                             f"({', '.join(COMPONENTS)})")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.remove_stale(path.parent)  # temporaries of killed writers
    # A temporary of this process, removed on any failure (a full disk included).
    with atomic.atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd",
                       _ssd(name, parameters, stop, description, recorded_outputs(fmus)))
            for model in sorted(set(COMPONENTS.values())):
                z.write(fmus[model], f"resources/{model}.fmu")
    return path


@dataclass
class System:
    """An SSP of the drivetrain's shape, read back: ``components`` (name → FMU archive path
    inside the SSP, in SSD order), ``connections`` (start component, start connector, end
    component, end connector), ``connectors`` (component → [(name, kind)]), ``parameters``
    (hierarchical name → (FMI type, value text)), ``stop`` [s] (default experiment, or None)."""

    path: pathlib.Path
    components: dict[str, str]
    connections: list[tuple[str, str, str, str]]
    connectors: dict[str, list[tuple[str, str]]]
    parameters: dict[str, tuple[str, str]]
    stop: float | None


def read_ssp(path: str | pathlib.Path) -> System:
    """Read ``path`` (an SSP whose top-level system holds FMU components; the SSD is validated
    against the SSP 1.0 schema by fmpy's reader). Raises ValueError naming what is wrong."""
    from lxml import etree
    from fmpy.ssp.ssd import Component, read_ssd

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such SSP file")
    try:
        ssd = read_ssd(str(path))
    except Exception as e:  # noqa: BLE001  (fmpy raises plain Exception on schema errors)
        raise ValueError(f"{path}: not a valid SSP: {e}") from None
    comps: dict[str, str] = {}
    connectors: dict[str, list[tuple[str, str]]] = {}
    for el in ssd.system.elements:
        if not isinstance(el, Component):
            raise ValueError(f"{path}: element {el.name!r} is not an FMU component (nested "
                             "systems are not supported)")
        comps[el.name] = el.source
        connectors[el.name] = [(c.name, c.kind) for c in el.connectors]
    connections = []
    for c in ssd.system.connections:
        if c.startElement is None or c.endElement is None:
            raise ValueError(f"{path}: connection {c.startConnector} -> {c.endConnector} "
                             "involves the system's own connectors (not supported)")
        connections.append((c.startElement, c.startConnector, c.endElement, c.endConnector))
    params: dict[str, tuple[str, str]] = {}
    for b in ssd.system.parameterBindings:
        for pset in b.parameterValues:
            for prm in pset.parameters:
                params[(b.prefix or "") + prm.name] = (prm.type, prm.value)
    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    de = root.find("ssd:DefaultExperiment", namespaces=NS)
    stop = float(de.get("stopTime")) if de is not None and de.get("stopTime") else None
    return System(path, comps, connections, connectors, params, stop)


def fmpy_parameter_set(path: str | pathlib.Path):
    """The SSP's system-level parameter set as the ``parameter_set`` argument of
    ``fmpy.ssp.simulation.simulate_ssp`` (which does not apply an SSD's parameter bindings by
    itself)."""
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(path))
    sets = [s for b in ssd.system.parameterBindings for s in b.parameterValues]
    if len(sets) != 1:
        raise ValueError(f"{path}: expected one system-level parameter set, found {len(sets)}")
    return sets[0]
