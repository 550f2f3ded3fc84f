//! The one table of FMI variables: value references, names, types, causality,
//! variability, start values, units, ranges and descriptions.
//!
//! `modelDescription.xml` is rendered from these tables (see [`crate::description`]); the
//! slaves match exhaustively on their value-reference enums.
#![forbid(unsafe_code)]

use std::fmt;

/// FMI base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// `fmi2Real`.
    Real,
    /// `fmi2Integer`.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
}

/// FMI causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set by the user, independent.
    Parameter,
    /// Computed from parameters.
    CalculatedParameter,
    /// Set by the importer between steps.
    Input,
    /// Computed by the FMU.
    Output,
}

/// FMI variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Fixed after initialisation.
    Fixed,
    /// May change between steps.
    Tunable,
    /// Changes continuously in time.
    Continuous,
    /// Changes at discrete instants.
    Discrete,
}

/// FMI `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    /// The start value is the initial value.
    Exact,
    /// Computed during initialisation.
    Calculated,
}

/// One end of an allowed range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// Unbounded.
    None,
    /// The value itself is allowed.
    Inclusive(f64),
    /// The value itself is not allowed.
    Exclusive(f64),
}

/// The allowed range of a value (non-finite reals are never allowed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub min: Bound,
    /// Upper end.
    pub max: Bound,
}

impl Range {
    /// Any finite value.
    pub const ANY: Range = Range {
        min: Bound::None,
        max: Bound::None,
    };
    /// (0, ∞).
    pub const POSITIVE: Range = Range {
        min: Bound::Exclusive(0.0),
        max: Bound::None,
    };
    /// [0, ∞).
    pub const NON_NEGATIVE: Range = Range {
        min: Bound::Inclusive(0.0),
        max: Bound::None,
    };
    /// [0, 1).
    pub const UNIT: Range = Range {
        min: Bound::Inclusive(0.0),
        max: Bound::Exclusive(1.0),
    };

    /// Closed interval [min, max].
    pub const fn closed(min: f64, max: f64) -> Range {
        Range {
            min: Bound::Inclusive(min),
            max: Bound::Inclusive(max),
        }
    }

    /// Whether `v` lies in the range (NaN and ±∞ never do).
    pub fn contains(&self, v: f64) -> bool {
        if !v.is_finite() {
            return false;
        }
        let lo = match self.min {
            Bound::None => true,
            Bound::Inclusive(m) => v >= m,
            Bound::Exclusive(m) => v > m,
        };
        let hi = match self.max {
            Bound::None => true,
            Bound::Inclusive(m) => v <= m,
            Bound::Exclusive(m) => v < m,
        };
        lo && hi
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.min {
            Bound::None => write!(f, "(-inf")?,
            Bound::Inclusive(m) => write!(f, "[{m}")?,
            Bound::Exclusive(m) => write!(f, "({m}")?,
        }
        match self.max {
            Bound::None => write!(f, ", inf)"),
            Bound::Inclusive(m) => write!(f, ", {m}]"),
            Bound::Exclusive(m) => write!(f, ", {m})"),
        }
    }
}

/// A start value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// No start value (calculated variables).
    None,
    /// Real start.
    Real(f64),
    /// Integer start.
    Integer(i32),
    /// Boolean start.
    Boolean(bool),
}

/// One FMI variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// Value reference.
    pub vr: u32,
    /// FMI name.
    pub name: &'static str,
    /// Base type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// `initial` attribute (None for inputs, where FMI forbids it).
    pub initial: Option<Initial>,
    /// Start value.
    pub start: Start,
    /// Unit name from the unit table, if dimensional.
    pub unit: Option<&'static str>,
    /// Display unit, if different from the unit.
    pub display_unit: Option<&'static str>,
    /// Allowed range of values that may be set.
    pub range: Range,
    /// Description.
    pub description: &'static str,
    /// For the time derivative of a continuous state (Model Exchange): the value reference
    /// of that state. The states of the model, in the order of its state vector, are those
    /// the derivative rows name, in ascending value references of the derivatives.
    pub derivative_of: Option<u32>,
}

impl Variable {
    /// Whether `fmi2Set*` may change this variable at all (parameters, inputs and outputs
    /// with an exact start value).
    pub fn settable(&self) -> bool {
        match self.causality {
            Causality::Parameter | Causality::Input => true,
            Causality::Output => self.initial == Some(Initial::Exact),
            Causality::CalculatedParameter => false,
        }
    }
}

/// A unit of the unit table, with SI base-unit exponents and an optional display unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// Unit name.
    pub name: &'static str,
    /// Exponents of kg, m, s, rad.
    pub kg: i32,
    /// Exponent of m.
    pub m: i32,
    /// Exponent of s.
    pub s: i32,
    /// Exponent of rad.
    pub rad: i32,
    /// Display unit name and factor (display = factor · value).
    pub display: Option<(&'static str, f64)>,
}

/// All units the models use.
pub const UNITS: &[Unit] = &[
    Unit {
        name: "m",
        kg: 0,
        m: 1,
        s: 0,
        rad: 0,
        display: Some(("mm", 1000.0)),
    },
    Unit {
        name: "kg",
        kg: 1,
        m: 0,
        s: 0,
        rad: 0,
        display: None,
    },
    Unit {
        name: "kg.m2",
        kg: 1,
        m: 2,
        s: 0,
        rad: 0,
        display: None,
    },
    Unit {
        name: "N/m",
        kg: 1,
        m: 0,
        s: -2,
        rad: 0,
        display: None,
    },
    Unit {
        name: "N",
        kg: 1,
        m: 1,
        s: -2,
        rad: 0,
        display: None,
    },
    Unit {
        name: "N.m",
        kg: 1,
        m: 2,
        s: -2,
        rad: 0,
        display: None,
    },
    Unit {
        name: "J",
        kg: 1,
        m: 2,
        s: -2,
        rad: 0,
        display: None,
    },
    Unit {
        name: "s",
        kg: 0,
        m: 0,
        s: 1,
        rad: 0,
        display: None,
    },
    Unit {
        name: "rad",
        kg: 0,
        m: 0,
        s: 0,
        rad: 1,
        display: Some(("deg", 57.295_779_513_082_32)),
    },
    Unit {
        name: "1/s",
        kg: 0,
        m: 0,
        s: -1,
        rad: 0,
        display: None,
    },
    Unit {
        name: "rad/s",
        kg: 0,
        m: 0,
        s: -1,
        rad: 1,
        display: Some(("rpm", 9.549_296_585_513_721)),
    },
    Unit {
        name: "N.m/rad",
        kg: 1,
        m: 2,
        s: -2,
        rad: -1,
        display: None,
    },
    Unit {
        name: "N.m.s/rad",
        kg: 1,
        m: 2,
        s: -1,
        rad: -1,
        display: None,
    },
    Unit {
        name: "N.m.s2/rad2",
        kg: 1,
        m: 2,
        s: 0,
        rad: -2,
        display: None,
    },
    // The rates of Model Exchange: torque, angular acceleration, power.
    Unit {
        name: "N.m/s",
        kg: 1,
        m: 2,
        s: -3,
        rad: 0,
        display: None,
    },
    Unit {
        name: "rad/s2",
        kg: 0,
        m: 0,
        s: -2,
        rad: 1,
        display: None,
    },
    Unit {
        name: "W",
        kg: 1,
        m: 2,
        s: -3,
        rad: 0,
        display: None,
    },
];

/// The recorder of a model that records nothing: `recorder |_s| NoRecorder, @ 1001, names
/// NO_RECORDER_NAMES, descriptions [""];` closes a [`model_table!`] without recorder
/// outputs.
#[derive(Debug, Clone, Copy)]
pub struct NoRecorder;

impl NoRecorder {
    /// No recorded value for any reference.
    pub fn recorded(&self, _vr: u32, _base: u32, _columns: usize) -> Option<f64> {
        None
    }
}

/// The recorder names of [`NoRecorder`]: one column of no samples.
pub const NO_RECORDER_NAMES: [[&str; 0]; 1] = [[]];

/// Everything the model description says of one model besides its variables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelInfo {
    /// Model name and identifier (the binary's name).
    pub identifier: &'static str,
    /// One-line description.
    pub description: &'static str,
    /// The variables, in ModelVariables order.
    pub variables: &'static [Variable],
    /// DefaultExperiment: start, stop, step `[s]`.
    pub default_experiment: (f64, f64, f64),
    /// The event indicators of Model Exchange, in the order of `fmi2GetEventIndicators`:
    /// what each one is (empty for a model without them).
    pub event_indicators: &'static [&'static str],
    /// Whether the model provides Model Exchange besides Co-Simulation: the description
    /// declares `<ModelExchange>` and the slave implements [`crate::me::ModelExchange`]
    /// (a test of the registry checks the two agree). A model may provide it without
    /// continuous states (its outputs functions of its inputs, parameters and time).
    pub model_exchange: bool,
}

impl ModelInfo {
    /// The variable with value reference `vr`, if any (the table is in ascending value
    /// references, which a test checks).
    pub fn variable(&self, vr: u32) -> Option<&'static Variable> {
        let i = self.variables.binary_search_by_key(&vr, |v| v.vr).ok()?;
        Some(&self.variables[i])
    }

    /// The continuous states and their derivatives (Model Exchange), in the order of the
    /// state vector: `(state, derivative)` for each derivative row, in ascending value
    /// references of the derivatives.
    pub fn states(&self) -> impl Iterator<Item = (&'static Variable, &'static Variable)> + '_ {
        self.variables.iter().filter_map(|d| {
            let s = self.variable(d.derivative_of?)?;
            Some((s, d))
        })
    }

    /// Whether the model provides Model Exchange ([`ModelInfo::model_exchange`]).
    pub fn provides_model_exchange(&self) -> bool {
        self.model_exchange
    }

    /// Whether Model Exchange provides directional derivatives: those of the state
    /// derivatives ([`crate::me::ModelExchange::directional_derivative`]), so a model of
    /// Model Exchange with continuous states.
    pub fn provides_directional_derivative(&self) -> bool {
        self.model_exchange && self.states().next().is_some()
    }

    /// The variable named `name`, if any.
    pub fn by_name(&self, name: &str) -> Option<&'static Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The instantiation token: a UUID-formatted hash of everything in the variable table
    /// and the identifier, so it changes exactly when the table does.
    pub fn guid(&self) -> String {
        // Two FNV-1a hashes at once of every field's bytes (`Variable::feed_guid`), not of a
        // formatted text: formatting CombiningGear's 5 781 variables (their reals above all)
        // took 8.7–9.3 ms per instantiation, which checks the GUID it is given against this.
        let mut h = Fnv1a2 {
            h1: 0xcbf2_9ce4_8422_2325,
            h2: 0x8422_2325_cbf2_9ce4,
        };
        h.text(self.identifier);
        h.word(self.variables.len() as u64);
        for v in self.variables {
            v.feed_guid(&mut h);
        }
        h.word(self.event_indicators.len() as u64);
        for e in self.event_indicators {
            h.text(e);
        }
        let Fnv1a2 { h1, h2 } = h;
        format!(
            "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
            h1 >> 32,
            (h1 >> 16) & 0xffff,
            h1 & 0xffff,
            h2 >> 48,
            h2 & 0xffff_ffff_ffff
        )
    }
}

impl Variable {
    /// Every field into the GUID's hash, each text after its length and each choice of an
    /// enum as its position, so no two tables feed the same bytes. The fields are taken
    /// apart by name: a field added to [`Variable`] does not compile until it is fed here.
    fn feed_guid(&self, h: &mut Fnv1a2) {
        let Variable {
            vr,
            name,
            ty,
            causality,
            variability,
            initial,
            start,
            unit,
            display_unit,
            range,
            description,
            derivative_of,
        } = *self;
        h.word(u64::from(vr));
        h.text(name);
        h.word(ty as u64);
        h.word(causality as u64);
        h.word(variability as u64);
        h.word(initial.map_or(0, |i| 1 + i as u64));
        h.choice(match start {
            Start::None => (0, None),
            Start::Real(x) => (1, Some(x.to_bits())),
            Start::Integer(i) => (2, Some(u64::from(i as u32))),
            Start::Boolean(b) => (3, Some(u64::from(b))),
        });
        for text in [unit, display_unit] {
            match text {
                None => h.word(0),
                Some(t) => {
                    h.word(1);
                    h.text(t);
                }
            }
        }
        let Range { min, max } = range;
        for bound in [min, max] {
            h.choice(match bound {
                Bound::None => (0, None),
                Bound::Inclusive(x) => (1, Some(x.to_bits())),
                Bound::Exclusive(x) => (2, Some(x.to_bits())),
            });
        }
        h.text(description);
        h.word(derivative_of.map_or(0, |s| 1 + u64::from(s)));
    }
}

/// Two FNV-1a hashes (from two offset bases) of the bytes fed into it.
struct Fnv1a2 {
    h1: u64,
    h2: u64,
}

impl Fnv1a2 {
    /// FNV-1a's state is its hash so far: each feed continues from it.
    fn feed(&mut self, bytes: &[u8]) {
        self.h1 = fnv1a64(bytes, self.h1);
        self.h2 = fnv1a64(bytes, self.h2);
    }

    /// A number, as its eight little-endian bytes.
    fn word(&mut self, x: u64) {
        self.feed(&x.to_le_bytes());
    }

    /// An enum's choice: its position, then the value it carries, if any.
    fn choice(&mut self, (position, value): (u64, Option<u64>)) {
        self.word(position);
        if let Some(v) = value {
            self.word(v);
        }
    }

    /// A text, after its length.
    fn text(&mut self, s: &str) {
        self.word(s.len() as u64);
        self.feed(s.as_bytes());
    }
}

/// The 64-bit FNV prime.
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// FNV-1a, 64 bit, from a given offset basis.
pub fn fnv1a64(bytes: &[u8], basis: u64) -> u64 {
    let mut h = basis;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(FNV_PRIME);
    }
    h
}

/// Builds a real parameter (`initial="exact"`).
pub const fn real_param(
    name: &'static str,
    start: f64,
    unit: Option<&'static str>,
    variability: Variability,
    range: Range,
    description: &'static str,
) -> Variable {
    Variable {
        vr: 0,
        name,
        ty: VarType::Real,
        causality: Causality::Parameter,
        variability,
        initial: Some(Initial::Exact),
        start: Start::Real(start),
        unit,
        display_unit: None,
        range,
        description,
        derivative_of: None,
    }
}

/// Builds a fixed integer parameter with an inclusive range.
pub const fn int_param(
    name: &'static str,
    start: i32,
    min: i32,
    max: i32,
    description: &'static str,
) -> Variable {
    Variable {
        vr: 0,
        name,
        ty: VarType::Integer,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Some(Initial::Exact),
        start: Start::Integer(start),
        unit: None,
        display_unit: None,
        range: Range::closed(min as f64, max as f64),
        description,
        derivative_of: None,
    }
}

/// The parameter `v`, tunable (settable between communication steps).
pub const fn tunable(v: Variable) -> Variable {
    Variable {
        variability: Variability::Tunable,
        ..v
    }
}

/// Builds a fixed Boolean parameter.
pub const fn bool_param(name: &'static str, start: bool, description: &'static str) -> Variable {
    Variable {
        vr: 0,
        name,
        ty: VarType::Boolean,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Some(Initial::Exact),
        start: Start::Boolean(start),
        unit: None,
        display_unit: None,
        range: Range::closed(0.0, 1.0),
        description,
        derivative_of: None,
    }
}

/// Builds a continuous real input.
pub const fn real_input(
    name: &'static str,
    start: f64,
    unit: Option<&'static str>,
    description: &'static str,
) -> Variable {
    Variable {
        vr: 0,
        name,
        ty: VarType::Real,
        causality: Causality::Input,
        variability: Variability::Continuous,
        initial: None,
        start: Start::Real(start),
        unit,
        display_unit: None,
        range: Range::ANY,
        description,
        derivative_of: None,
    }
}

/// Builds a continuous real output; with `start` it is `initial="exact"` and its start
/// value may be set before initialisation.
pub const fn real_output(
    name: &'static str,
    start: Option<f64>,
    unit: Option<&'static str>,
    description: &'static str,
) -> Variable {
    let (initial, start) = match start {
        Some(s) => (Initial::Exact, Start::Real(s)),
        None => (Initial::Calculated, Start::None),
    };
    Variable {
        vr: 0,
        name,
        ty: VarType::Real,
        causality: Causality::Output,
        variability: Variability::Continuous,
        initial: Some(initial),
        start,
        unit,
        display_unit: None,
        range: Range::ANY,
        description,
        derivative_of: None,
    }
}

/// Builds a discrete integer output.
pub const fn int_output(name: &'static str, description: &'static str) -> Variable {
    Variable {
        vr: 0,
        name,
        ty: VarType::Integer,
        causality: Causality::Output,
        variability: Variability::Discrete,
        initial: Some(Initial::Calculated),
        start: Start::None,
        unit: None,
        display_unit: None,
        range: Range::ANY,
        description,
        derivative_of: None,
    }
}

/// Builds a calculated real parameter.
pub const fn calc_param(
    name: &'static str,
    unit: Option<&'static str>,
    variability: Variability,
    description: &'static str,
) -> Variable {
    Variable {
        vr: 0,
        name,
        ty: VarType::Real,
        causality: Causality::CalculatedParameter,
        variability,
        initial: Some(Initial::Calculated),
        start: Start::None,
        unit,
        display_unit: None,
        range: Range::ANY,
        description,
        derivative_of: None,
    }
}

/// Builds the time derivative of the continuous state with value reference `state`: a
/// continuous output computed from the state (Model Exchange reads it through
/// `fmi2GetDerivatives` too).
pub const fn derivative(
    name: &'static str,
    state: u32,
    unit: Option<&'static str>,
    description: &'static str,
) -> Variable {
    Variable {
        derivative_of: Some(state),
        ..real_output(name, None, unit, description)
    }
}

/// Sets the display unit of a variable.
pub const fn shown_in(mut v: Variable, display_unit: &'static str) -> Variable {
    v.display_unit = Some(display_unit);
    v
}

/// Builds the recorder outputs: for each array `j` of `names`, `CAP` continuous outputs
/// `names[j][k]` with value reference `base + j·CAP + k`.
pub const fn recorder_outputs<const W: usize, const CAP: usize, const C: usize>(
    base: u32,
    names: &[[&'static str; CAP]; W],
    descriptions: &[&'static str; W],
) -> [Variable; C] {
    assert!(C == W * CAP, "recorder table size");
    let mut out = [real_output("", None, None, ""); C];
    let mut j = 0;
    while j < W {
        let mut k = 0;
        while k < CAP {
            let i = j * CAP + k;
            out[i] = real_output(names[j][k], None, None, descriptions[j]);
            out[i].vr = base + i as u32;
            k += 1;
        }
        j += 1;
    }
    out
}

/// Concatenates two variable tables (`C = A + B`, checked at compile time).
pub const fn concat_tables<const A: usize, const B: usize, const C: usize>(
    a: &[Variable; A],
    b: &[Variable; B],
) -> [Variable; C] {
    assert!(C == A + B, "concatenated table size");
    let mut out = [real_output("", None, None, ""); C];
    let mut i = 0;
    while i < A {
        out[i] = a[i];
        i += 1;
    }
    while i < C {
        out[i] = b[i - A];
        i += 1;
    }
    out
}

/// The table in ascending value references (ModelVariables order); fails to compile when
/// two rows share a value reference.
pub const fn sorted_by_vr<const N: usize>(mut table: [Variable; N]) -> [Variable; N] {
    let mut i = 1;
    while i < N {
        let mut j = i;
        while j > 0 && table[j - 1].vr > table[j].vr {
            let t = table[j];
            table[j] = table[j - 1];
            table[j - 1] = t;
            j -= 1;
        }
        i += 1;
    }
    let mut k = 1;
    while k < N {
        assert!(
            table[k - 1].vr != table[k].vr,
            "two rows share a value reference"
        );
        k += 1;
    }
    table
}

/// The largest value reference of `vrs` (0 for none).
pub const fn max_vr(vrs: &[u32]) -> u32 {
    let mut m = 0;
    let mut i = 0;
    while i < vrs.len() {
        if vrs[i] > m {
            m = vrs[i];
        }
        i += 1;
    }
    m
}

/// A Rust type that holds the value of an FMI variable: what the accessors of a table row
/// read and write. The conversions from the other FMI types give `None` (a setter of the
/// wrong type then does nothing; the instance never calls one), the readings as another
/// type a neutral value.
pub trait Value: Copy {
    /// The FMI base type.
    const TYPE: VarType;
    /// As `fmi2Real` (NaN unless Real).
    fn real(self) -> f64;
    /// As `fmi2Integer` (0 unless Integer).
    fn integer(self) -> i32;
    /// As `fmi2Boolean` (false unless Boolean).
    fn boolean(self) -> bool;
    /// As a real, for range checks.
    fn as_f64(self) -> f64;
    /// From an `fmi2Real`.
    fn from_real(v: f64) -> Option<Self>;
    /// From an `fmi2Integer`.
    fn from_integer(v: i32) -> Option<Self>;
    /// From an `fmi2Boolean`.
    fn from_boolean(v: bool) -> Option<Self>;
    /// From a table start value.
    fn from_start(s: Start) -> Option<Self> {
        match s {
            Start::Real(x) => Self::from_real(x),
            Start::Integer(i) => Self::from_integer(i),
            Start::Boolean(b) => Self::from_boolean(b),
            Start::None => None,
        }
    }
}

impl Value for f64 {
    const TYPE: VarType = VarType::Real;
    fn real(self) -> f64 {
        self
    }
    fn integer(self) -> i32 {
        0
    }
    fn boolean(self) -> bool {
        false
    }
    fn as_f64(self) -> f64 {
        self
    }
    fn from_real(v: f64) -> Option<Self> {
        Some(v)
    }
    fn from_integer(_: i32) -> Option<Self> {
        None
    }
    fn from_boolean(_: bool) -> Option<Self> {
        None
    }
}

impl Value for i32 {
    const TYPE: VarType = VarType::Integer;
    fn real(self) -> f64 {
        f64::NAN
    }
    fn integer(self) -> i32 {
        self
    }
    fn boolean(self) -> bool {
        false
    }
    fn as_f64(self) -> f64 {
        f64::from(self)
    }
    fn from_real(_: f64) -> Option<Self> {
        None
    }
    fn from_integer(v: i32) -> Option<Self> {
        Some(v)
    }
    fn from_boolean(_: bool) -> Option<Self> {
        None
    }
}

impl Value for bool {
    const TYPE: VarType = VarType::Boolean;
    fn real(self) -> f64 {
        f64::NAN
    }
    fn integer(self) -> i32 {
        0
    }
    fn boolean(self) -> bool {
        self
    }
    fn as_f64(self) -> f64 {
        f64::from(u8::from(self))
    }
    fn from_real(_: f64) -> Option<Self> {
        None
    }
    fn from_integer(_: i32) -> Option<Self> {
        None
    }
    fn from_boolean(v: bool) -> Option<Self> {
        Some(v)
    }
}

/// The FMI type of the value an accessor returns (for the test that the rows' accessors
/// have the type their variables declare).
pub fn type_of<T: Value>(_: T) -> VarType {
    T::TYPE
}

/// A row of a variable table: the value-reference enum [`model_table!`] declares, for code
/// (the table checks) written once for every model.
pub trait Row: Copy + PartialEq + std::fmt::Debug + 'static {
    /// The slave whose variables the rows are.
    type Slave: crate::slave::Slave + Default;
    /// Every row, in declaration order.
    const ALL: &'static [Self];
    /// The row's variable.
    fn variable(self) -> Variable;
    /// Whether the row has a field that sets take and the state saves.
    fn has_field(self) -> bool;
    /// The FMI type of the value the row's accessor reads.
    fn accessor_type(self, s: &Self::Slave) -> VarType;
    /// The row with value reference `vr`.
    fn from_vr(vr: u32) -> Option<Self>;
}

/// Asserts what every model's table must hold: each row's accessor reads the type its
/// variable declares, has a field exactly when the variable is settable and is found by its
/// value reference; the model's variables come in ascending value references with unique
/// names, each found by [`ModelInfo::variable`]; a fresh slave reads every start value.
#[cfg(test)]
pub(crate) fn check_table<R: Row>() {
    use crate::slave::Slave;
    let s = R::Slave::default();
    for &v in R::ALL {
        let var = v.variable();
        assert_eq!(v.accessor_type(&s), var.ty, "{}", var.name);
        assert_eq!(v.has_field(), var.settable(), "{}", var.name);
        assert_eq!(R::from_vr(var.vr), Some(v), "{}", var.name);
    }
    let info = s.info();
    let variables = info.variables;
    assert!(variables.windows(2).all(|w| w[0].vr < w[1].vr));
    let mut names: Vec<_> = variables.iter().map(|v| v.name).collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), variables.len());
    for v in variables {
        assert_eq!(info.variable(v.vr).map(|w| w.name), Some(v.name));
        match v.start {
            Start::Real(x) => assert_eq!(s.get_real(v.vr), x, "{}", v.name),
            Start::Integer(i) => assert_eq!(s.get_integer(v.vr), i, "{}", v.name),
            Start::Boolean(b) => assert_eq!(s.get_boolean(v.vr), b, "{}", v.name),
            Start::None => {}
        }
    }
}

/// A fresh slave of the table's model with the Real values `settings` set, initialized.
#[cfg(test)]
pub(crate) fn initialized_with<R: Row>(settings: &[(R, f64)]) -> R::Slave {
    use crate::slave::Slave;
    let mut s = R::Slave::default();
    for &(v, x) in settings {
        s.set_real(v.variable().vr, x);
    }
    s.initialize().expect("initialize");
    s
}

/// Declares a model's variables, one row each, and generates from the rows everything
/// else about them: the value-reference enum, the table of [`Variable`]s, the getters and
/// setters of every type, the refusal of variables that cannot be set, the finiteness
/// check at the end of a step and the settable part of the serialized FMU state, and the
/// slave's [`crate::slave::Table`] (which [`crate::slave::Slave`]'s getters, setters and
/// state payload default to; the slave must be `Clone` and `Default`).
///
/// ```text
/// model_table! {
///     /// docs
///     enum GearVar for GearSlave, snapshot Snapshot;
///     @ 1 {                                   // a block: value references 1, 2, ...
///         Mn = real_param(...), field |s| s.params.mn;
///         Lyapunov = int_param(...), field |s| s.numerics.lyapunov,
///             set |s, v| s.engine.set_lyapunov(&mut s.numerics, v, s.initialized);
///     }
///     numerics @ 27 { lyapunov_d0: "...", record_poincare: "..." };  // the shared rows
///     @ 50 {
///         Delta13 = real_output(...), get |s| s.y()[D13], field |s| s.start_delta[0];
///         #[checked] F13 = real_output(...), snap |p| p.force[0];
///         Theta3 = real_output(...), get |s| s.y()[THETA3];
///     }
///     state |s| s.numerics.integrals;          // saved, but not a variable
///     recorder |s| s.engine, @ 1001, names NAMES, descriptions [...];
/// }
/// ```
///
/// A row is `Name = builder(...)` (the [`Variable`] without its value reference) and how
/// the value is read and written:
/// - `get |s| expr`: read from the slave `s`; not settable;
/// - `snap |p| expr`: read from the model's snapshot `p` of the current state (the slave's
///   `snapshot()`); `#[checked]` rows must be finite at the end of every step;
/// - `field |s| place`: read from and set into `place`, which the serialized state saves;
///   after `get` or `snap`, the place that takes the start value (an output with an exact
///   start);
/// - `, set |s, v| expr` after a field: how a set writes it (the state still restores the
///   place itself).
///
/// Value references count up within a block from its `@ base`; blocks and rows may come in
/// any order (ModelVariables are sorted by value reference; a duplicate does not compile).
/// The serialized state saves the fields and `state` places in declaration order.
#[macro_export]
macro_rules! model_table {
    (
        $(#[$meta:meta])*
        enum $Enum:ident for $Slave:ty, snapshot $Snap:ty;
        $($body:tt)*
    ) => {
        $crate::model_table!(@munch [$(#[$meta])* $Enum $Slave; $Snap] [] [] $($body)*);
    };

    // A block of rows: the first takes the block's value reference, the others follow.
    (@munch $h:tt [$($rows:tt)*] [$($saved:tt)*]
        @ $base:literal {
            $(#[$flag0:ident])? $var0:ident = $ctor0:expr, $kind0:ident |$p0:ident| $acc0:expr
                $(, field |$f0:ident| $field0:expr)? $(, set |$ss0:ident, $sv0:ident| $set0:expr)?;
            $(
                $(#[$flag:ident])? $var:ident = $ctor:expr, $kind:ident |$p:ident| $acc:expr
                    $(, field |$f:ident| $field:expr)? $(, set |$ss:ident, $sv:ident| $set:expr)?;
            )*
        }
        $($rest:tt)*
    ) => {
        $crate::model_table!(@munch $h
            [$($rows)*
                [$var0 [= $base] [$($flag0)?] [$ctor0] [$kind0 |$p0| $acc0] [$(|$f0| $field0)?] [$(|$ss0, $sv0| $set0)?]]
                $([$var [] [$($flag)?] [$ctor] [$kind |$p| $acc] [$(|$f| $field)?] [$(|$ss, $sv| $set)?]])*
            ]
            [$($saved)*
                [row $var0 [$kind0 |$p0| $acc0] [$(|$f0| $field0)?]]
                $([row $var [$kind |$p| $acc] [$(|$f| $field)?]])*
            ]
            $($rest)*
        );
    };

    // The numerics rows every model shares (see `crate::engine::Numerics`); the two
    // descriptions that differ between the models are arguments.
    (@munch $h:tt $rows:tt $saved:tt
        numerics @ $base:literal { lyapunov_d0: $d0:literal, record_poincare: $rec:literal $(,)? };
        $($rest:tt)*
    ) => {
        $crate::model_table!(@munch $h $rows $saved
            @ $base {
                StepsPerPeriod = $crate::variables::int_param("steps_per_period", 128, 4, 1_000_000, "Gill substeps per mesh period (fixed stepping)"),
                    field |s| s.numerics.steps_per_period;
                Adaptive = $crate::variables::bool_param("adaptive", false, "Varying-step Gill (step doubling) instead of fixed substeps"),
                    field |s| s.numerics.adaptive;
                Tolerance = $crate::variables::real_param("tolerance", 1e-8, None, $crate::variables::Variability::Fixed, $crate::variables::Range::closed(1e-14, 1e-2), "Local error tolerance of the varying-step Gill method"),
                    field |s| s.numerics.tolerance;
                LocateContacts = $crate::variables::bool_param("locate_contacts", true, "Locate backlash-boundary crossings inside a substep and restart there"),
                    field |s| s.numerics.locate;
                Lyapunov = $crate::variables::tunable($crate::variables::int_param("lyapunov", 0, 0, 3, "Lyapunov exponents: 0 off; the largest by 1 two-trajectory renormalisation, 2 variational; 3 the whole spectrum of the oscillatory states (lyapunov_spectrum_sum[i], QR re-orthonormalisation; lyapunov_sum is its largest); tunable: a change during the run restarts the estimate (sums at 0, fresh perturbation) from the current state")),
                    field |s| s.numerics.lyapunov,
                    set |s, v| s.engine.set_lyapunov(&mut s.numerics, v, s.initialized);
                LyapunovD0 = $crate::variables::real_param("lyapunov_d0", 1e-4, None, $crate::variables::Variability::Fixed, $crate::variables::Range { min: $crate::variables::Bound::Exclusive(0.0), max: $crate::variables::Bound::Inclusive(1e-1) }, $d0),
                    field |s| s.numerics.d0;
                RecordPoincare = $crate::variables::bool_param("record_poincare", false, $rec),
                    field |s| s.numerics.record;
            }
            $($rest)*
        );
    };

    // A saved place that is not a variable.
    (@munch $h:tt $rows:tt [$($saved:tt)*] state |$p:ident| $place:expr; $($rest:tt)*) => {
        $crate::model_table!(@munch $h $rows [$($saved)* [state |$p| $place]] $($rest)*);
    };

    // The recorder, last.
    (@munch [$(#[$meta:meta])* $Enum:ident $Slave:ty; $Snap:ty]
        [$([$var:ident [$($disc:tt)*] [$($flag:ident)?] [$ctor:expr] [$kind:ident |$p:ident| $acc:expr] $field:tt $set:tt])*]
        [$($saved:tt)*]
        recorder |$rs:ident| $rec:expr, @ $rbase:literal, names $names:expr, descriptions $rdesc:expr;
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(u32)]
        pub enum $Enum {
            $(#[allow(missing_docs)] $var $($disc)*),*
        }

        impl $Enum {
            /// Every variable, in declaration order.
            pub const ALL: &'static [$Enum] = &[$($Enum::$var),*];
            /// How many there are.
            pub const COUNT: usize = Self::ALL.len();
            /// One past the largest value reference.
            const LOOKUP_LEN: usize = $crate::variables::max_vr(&[$($Enum::$var as u32),*]) as usize + 1;
            /// The variable of each value reference.
            const LOOKUP: [Option<$Enum>; Self::LOOKUP_LEN] = {
                let mut t = [None; Self::LOOKUP_LEN];
                let mut i = 0;
                while i < Self::COUNT {
                    t[Self::ALL[i] as usize] = Some(Self::ALL[i]);
                    i += 1;
                }
                t
            };
            /// First value reference of the recorder outputs.
            pub const RECORDER_BASE: u32 = $rbase;

            /// The variable with value reference `vr` (recorder outputs aside).
            #[inline]
            pub fn from_vr(vr: u32) -> Option<Self> {
                Self::LOOKUP.get(vr as usize).copied().flatten()
            }

            /// The row's variable.
            pub const fn variable(self) -> $crate::variables::Variable {
                match self {
                    $($Enum::$var => $crate::variables::Variable { vr: $Enum::$var as u32, ..$ctor }),*
                }
            }

            /// Whether the row has a field that sets take and the state saves.
            pub const fn has_field(self) -> bool {
                match self {
                    $($Enum::$var => $crate::model_table!(@has_field $field [$kind])),*
                }
            }

            /// The FMI type of the value the row's accessor reads.
            pub fn accessor_type(self, s: &$Slave) -> $crate::variables::VarType {
                match self {
                    $($Enum::$var => $crate::variables::type_of($crate::model_table!(@get s, $kind |$p| $acc))),*
                }
            }

            /// Current value of a Real variable of the model (recorder outputs included;
            /// NaN for other references).
            #[inline]
            pub fn read_real(s: &$Slave, vr: u32) -> f64 {
                {
                    let $rs = s;
                    if let Some(x) = $rec.recorded(vr, $rbase, $names.len()) {
                        return x;
                    }
                }
                match Self::from_vr(vr) {
                    $(Some($Enum::$var) => $crate::variables::Value::real($crate::model_table!(@get s, $kind |$p| $acc)),)*
                    None => f64::NAN,
                }
            }

            /// Current value of an Integer variable (0 for other references).
            pub fn read_integer(s: &$Slave, vr: u32) -> i32 {
                match Self::from_vr(vr) {
                    $(Some($Enum::$var) => $crate::variables::Value::integer($crate::model_table!(@get s, $kind |$p| $acc)),)*
                    None => 0,
                }
            }

            /// Current value of a Boolean variable (false for other references).
            pub fn read_boolean(s: &$Slave, vr: u32) -> bool {
                match Self::from_vr(vr) {
                    $(Some($Enum::$var) => $crate::variables::Value::boolean($crate::model_table!(@get s, $kind |$p| $acc)),)*
                    None => false,
                }
            }

            /// Sets a Real variable; false (and nothing changes) unless it is a settable
            /// Real.
            pub fn write_real(s: &mut $Slave, vr: u32, value: f64) -> bool {
                match Self::from_vr(vr) {
                    $(Some($Enum::$var) => $crate::model_table!(@set s, value, from_real, [$kind |$p| $acc] $field $set),)*
                    None => false,
                }
            }

            /// Sets an Integer variable; false unless it is a settable Integer.
            pub fn write_integer(s: &mut $Slave, vr: u32, value: i32) -> bool {
                match Self::from_vr(vr) {
                    $(Some($Enum::$var) => $crate::model_table!(@set s, value, from_integer, [$kind |$p| $acc] $field $set),)*
                    None => false,
                }
            }

            /// Sets a Boolean variable; false unless it is a settable Boolean.
            pub fn write_boolean(s: &mut $Slave, vr: u32, value: bool) -> bool {
                match Self::from_vr(vr) {
                    $(Some($Enum::$var) => $crate::model_table!(@set s, value, from_boolean, [$kind |$p| $acc] $field $set),)*
                    None => false,
                }
            }

            /// Puts the start value of every settable row into its field.
            pub fn apply_starts(s: &mut $Slave) {
                $($crate::model_table!(@start s, $Enum::$var, [$kind |$p| $acc] $field);)*
            }

            /// Fails, naming the first, unless every `#[checked]` output of the snapshot
            /// `snapshot` is a finite number.
            #[allow(unused_variables)]
            pub fn check_step(snapshot: &$Snap) -> Result<(), String> {
                $($crate::model_table!(@check snapshot, $Enum::$var, [$($flag)?] [$kind |$p| $acc]);)*
                Ok(())
            }

            /// Appends the fields and `state` places, in declaration order.
            pub fn encode_fields(s: &$Slave, w: &mut $crate::slave::Writer<'_>) {
                $($crate::model_table!(@encode s, w, $saved);)*
            }

            /// Reads what [`Self::encode_fields`] wrote into `s`, checking each field against
            /// its variable's range as it is read (a payload that passed the checksum but was
            /// written by something else cannot smuggle in values the setters refuse, not
            /// even in the first of two rows that store one field), and then that the
            /// fields read are exactly what [`Self::encode_fields`] writes of them (two rows
            /// that store one field hold the same value).
            pub fn decode_fields(
                s: &mut $Slave,
                r: &mut $crate::slave::Reader<'_>,
            ) -> Result<(), $crate::slave::SlaveError> {
                let before = r.rest();
                $(
                    $crate::model_table!(@decode s, r, $saved);
                    {
                        let _read_back: &$Slave = &*s;
                        $crate::model_table!(@range _read_back, $Enum, $saved);
                    }
                )*
                let read = &before[..before.len() - r.rest().len()];
                let mut again = Vec::with_capacity(read.len());
                Self::encode_fields(&*s, &mut $crate::slave::Writer::new(&mut again));
                if again != read {
                    return Err($crate::slave::SlaveError::Decode(
                        "two names of one value hold different values".into(),
                    ));
                }
                Ok(())
            }

            /// Checks every field against its variable's range.
            pub fn check_fields(s: &$Slave) -> Result<(), $crate::slave::SlaveError> {
                $($crate::model_table!(@range s, $Enum, $saved);)*
                Ok(())
            }
        }

        impl $crate::variables::Row for $Enum {
            type Slave = $Slave;
            const ALL: &'static [$Enum] = $Enum::ALL;
            fn variable(self) -> $crate::variables::Variable {
                $Enum::variable(self)
            }
            fn has_field(self) -> bool {
                $Enum::has_field(self)
            }
            fn accessor_type(self, s: &$Slave) -> $crate::variables::VarType {
                $Enum::accessor_type(self, s)
            }
            fn from_vr(vr: u32) -> Option<$Enum> {
                $Enum::from_vr(vr)
            }
        }

        impl $crate::slave::Table for $Slave {
            fn read_real(&self, vr: u32) -> f64 {
                $Enum::read_real(self, vr)
            }
            fn read_integer(&self, vr: u32) -> i32 {
                $Enum::read_integer(self, vr)
            }
            fn read_boolean(&self, vr: u32) -> bool {
                $Enum::read_boolean(self, vr)
            }
            fn write_real(&mut self, vr: u32, value: f64) -> bool {
                $Enum::write_real(self, vr, value)
            }
            fn write_integer(&mut self, vr: u32, value: i32) -> bool {
                $Enum::write_integer(self, vr, value)
            }
            fn write_boolean(&mut self, vr: u32, value: bool) -> bool {
                $Enum::write_boolean(self, vr, value)
            }
            fn encode_table(&self, out: &mut Vec<u8>) {
                $Enum::encode_fields(self, &mut $crate::slave::Writer::new(out));
            }
            fn decode_table(&mut self, bytes: &[u8]) -> Result<(), $crate::slave::SlaveError> {
                let mut r = $crate::slave::Reader::new(bytes);
                let mut s = ::std::clone::Clone::clone(&*self);
                $Enum::decode_fields(&mut s, &mut r)?;
                r.finish()?;
                $Enum::check_fields(&s)?;
                $crate::slave::Slave::check_decoded(&s)?;
                *self = s;
                Ok(())
            }
            fn fresh(&self) -> Box<dyn $crate::slave::Slave> {
                Box::new(<$Slave as ::std::default::Default>::default())
            }
            fn boxed_clone(&self) -> Box<dyn $crate::slave::Slave> {
                Box::new(::std::clone::Clone::clone(self))
            }
        }

        /// The scalar variables, in ModelVariables order.
        const SCALARS: [$crate::variables::Variable; $Enum::COUNT] =
            $crate::variables::sorted_by_vr([$($Enum::$var.variable()),*]);
        const RECORDER_LEN: usize = $names.len() * $names[0].len();
        /// Every variable of the table: the scalars, then the recorder outputs.
        const TABLE: [$crate::variables::Variable; $Enum::COUNT + RECORDER_LEN] =
            $crate::variables::concat_tables(
                &SCALARS,
                &$crate::variables::recorder_outputs::<{ $names.len() }, { $names[0].len() }, RECORDER_LEN>(
                    $rbase, &$names, &$rdesc,
                ),
            );
        /// Every variable of the table, in ModelVariables order.
        #[allow(dead_code)]
        static ALL_VARIABLES: [$crate::variables::Variable; $Enum::COUNT + RECORDER_LEN] = TABLE;
    };

    (@get $s:ident, get |$p:ident| $e:expr) => {{ let $p = $s; $e }};
    (@get $s:ident, field |$p:ident| $e:expr) => {{ let $p = $s; $e }};
    (@get $s:ident, snap |$p:ident| $e:expr) => {{ let $p = &$s.snapshot(); $e }};

    (@has_field [] [field]) => { true };
    (@has_field [] [$k:ident]) => { false };
    (@has_field [$($f:tt)+] [$k:ident]) => { true };

    (@set $s:ident, $v:ident, $conv:ident, [field |$p:ident| $e:expr] [] []) => {
        match $crate::variables::Value::$conv($v) {
            Some(x) => { let $p = &mut *$s; $e = x; true }
            None => false,
        }
    };
    (@set $s:ident, $v:ident, $conv:ident, [$k:ident |$p:ident| $e:expr] [|$f:ident| $fe:expr] []) => {
        match $crate::variables::Value::$conv($v) {
            Some(x) => { let $f = &mut *$s; $fe = x; true }
            None => false,
        }
    };
    (@set $s:ident, $v:ident, $conv:ident, $acc:tt $field:tt [|$ss:ident, $sv:ident| $set:expr]) => {
        match $crate::variables::Value::$conv($v) {
            Some($sv) => { let $ss = &mut *$s; $set; true }
            None => false,
        }
    };
    (@set $s:ident, $v:ident, $conv:ident, [$k:ident |$p:ident| $e:expr] [] []) => { false };

    (@start $s:ident, $var:expr, [field |$p:ident| $e:expr] []) => {
        if let Some(x) = $crate::variables::Value::from_start($var.variable().start) {
            let $p = &mut *$s;
            $e = x;
        }
    };
    (@start $s:ident, $var:expr, [$k:ident |$p:ident| $e:expr] [|$f:ident| $fe:expr]) => {
        if let Some(x) = $crate::variables::Value::from_start($var.variable().start) {
            let $f = &mut *$s;
            $fe = x;
        }
    };
    (@start $s:ident, $var:expr, [$k:ident |$p:ident| $e:expr] []) => {};

    (@check $snap:ident, $var:expr, [checked] [snap |$p:ident| $e:expr]) => {
        let x: f64 = { let $p = $snap; $e };
        if !x.is_finite() {
            return Err(format!("{} = {x}", $var.variable().name));
        }
    };
    (@check $snap:ident, $var:expr, [checked] [$k:ident |$p:ident| $e:expr]) => {
        compile_error!("only `snap` rows can be #[checked]");
    };
    (@check $snap:ident, $var:expr, [] $acc:tt) => {};

    (@encode $s:ident, $w:ident, [row $var:ident [field |$p:ident| $e:expr] []]) => {
        { let $p = $s; $crate::slave::Codec::encode(&$e, $w); }
    };
    (@encode $s:ident, $w:ident, [row $var:ident $acc:tt [|$f:ident| $e:expr]]) => {
        { let $f = $s; $crate::slave::Codec::encode(&$e, $w); }
    };
    (@encode $s:ident, $w:ident, [state |$p:ident| $e:expr]) => {
        { let $p = $s; $crate::slave::Codec::encode(&$e, $w); }
    };
    (@encode $s:ident, $w:ident, [row $var:ident $acc:tt []]) => {};

    (@decode $s:ident, $r:ident, [row $var:ident [field |$p:ident| $e:expr] []]) => {
        { let $p = &mut *$s; $e = $crate::slave::Codec::decode($r)?; }
    };
    (@decode $s:ident, $r:ident, [row $var:ident $acc:tt [|$f:ident| $e:expr]]) => {
        { let $f = &mut *$s; $e = $crate::slave::Codec::decode($r)?; }
    };
    (@decode $s:ident, $r:ident, [state |$p:ident| $e:expr]) => {
        { let $p = &mut *$s; $e = $crate::slave::Codec::decode($r)?; }
    };
    (@decode $s:ident, $r:ident, [row $var:ident $acc:tt []]) => {};

    (@range $s:ident, $Enum:ident, [row $var:ident [field |$p:ident| $e:expr] []]) => {
        { let $p = $s; $crate::slave::check_range(&$Enum::$var.variable(), $crate::variables::Value::as_f64($e))?; }
    };
    (@range $s:ident, $Enum:ident, [row $var:ident $acc:tt [|$f:ident| $e:expr]]) => {
        { let $f = $s; $crate::slave::check_range(&$Enum::$var.variable(), $crate::variables::Value::as_f64($e))?; }
    };
    (@range $s:ident, $Enum:ident, $other:tt) => {};
}
