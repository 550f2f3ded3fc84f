//! The one table of FMI variables: value references, names, types, causality,
//! variability, start values, units, ranges and descriptions.
//!
//! `modelDescription.xml` is rendered from these tables (see [`crate::description`]); the
//! slaves match exhaustively on their value-reference enums.
#![forbid(unsafe_code)]

use crate::engine::RECORDER_CAPACITY;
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
        name: "rad/s",
        kg: 0,
        m: 0,
        s: -1,
        rad: 1,
        display: Some(("rpm", 9.549_296_585_513_721)),
    },
];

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
}

impl ModelInfo {
    /// The variable with value reference `vr`, if any (the table is in ascending value
    /// references, which a test checks).
    pub fn variable(&self, vr: u32) -> Option<&'static Variable> {
        let i = self.variables.binary_search_by_key(&vr, |v| v.vr).ok()?;
        Some(&self.variables[i])
    }

    /// The variable named `name`, if any.
    pub fn by_name(&self, name: &str) -> Option<&'static Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The instantiation token: a UUID-formatted hash of everything in the variable table
    /// and the identifier, so it changes exactly when the table does.
    pub fn guid(&self) -> String {
        let mut text = String::from(self.identifier);
        for v in self.variables {
            text.push_str(&format!("|{v:?}"));
        }
        let h1 = fnv1a64(text.as_bytes(), 0xcbf2_9ce4_8422_2325);
        let h2 = fnv1a64(text.as_bytes(), 0x8422_2325_cbf2_9ce4);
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

/// FNV-1a, 64 bit, from a given offset basis.
pub fn fnv1a64(bytes: &[u8], basis: u64) -> u64 {
    let mut h = basis;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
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
    }
}

/// Sets the display unit of a variable.
pub const fn shown_in(mut v: Variable, display_unit: &'static str) -> Variable {
    v.display_unit = Some(display_unit);
    v
}

/// Declares a model's value-reference enum and its table of scalar variables from one
/// list, so the two cannot disagree: `Variant = vr => builder(...)`, in ascending value
/// references.
#[macro_export]
macro_rules! variable_table {
    ($(#[$meta:meta])* $enum:ident, $table:ident; $($var:ident = $vr:literal => $ctor:expr),* $(,)?) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(u32)]
        pub enum $enum {
            $(#[allow(missing_docs)] $var = $vr),*
        }
        impl $enum {
            /// Every variable, in table order.
            pub const ALL: &'static [$enum] = &[$($enum::$var),*];
            /// How many there are.
            pub const COUNT: usize = [$($vr),*].len();
            /// The variable with value reference `vr`.
            pub fn from_vr(vr: u32) -> Option<Self> {
                match vr {
                    $($vr => Some(Self::$var),)*
                    _ => None,
                }
            }
        }
        /// The scalar variables, in ModelVariables order.
        pub const $table: [$crate::variables::Variable; $enum::COUNT] = [
            $($crate::variables::Variable { vr: $vr, ..$ctor }),*
        ];
    };
}

/// Builds the recorder outputs: for each array `j` of `names`, [`RECORDER_CAPACITY`]
/// continuous outputs `names[j][k]` with value reference `base + j·capacity + k`.
pub const fn recorder_outputs<const W: usize, const C: usize>(
    base: u32,
    names: &[[&'static str; RECORDER_CAPACITY]; W],
    descriptions: &[&'static str; W],
) -> [Variable; C] {
    assert!(C == W * RECORDER_CAPACITY, "recorder table size");
    let mut out = [real_output("", None, None, ""); C];
    let mut j = 0;
    while j < W {
        let mut k = 0;
        while k < RECORDER_CAPACITY {
            let i = j * RECORDER_CAPACITY + k;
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
