//! The fuzzer's reference model of the instances it drives: per model what it knows of
//! the variable table, per instance the state of the standard's state machine (from
//! [`crate::oracle`]) and the times the standard defines, per FMU-state handle what it
//! holds; and from these the status each call must return.

use super::format::{FIELDS_END, STATE_CODE_AT, TIME_AT};
use crate::abi_support::{fnv1a, standard_attributes, vrs_in, Collector};
use crate::oracle::{self, Function as F, State};
use combining_gear::fmi2::types::*;
use combining_gear::variables::{Bound, ModelInfo, VarType, Variable};
use std::ffi::CString;
use std::sync::Arc;

/// What the fuzzer knows of one model.
#[derive(Debug, Clone)]
pub struct Model {
    /// The model description.
    pub info: &'static ModelInfo,
    pub(crate) guid: CString,
    pub(crate) guid_hash: u64,
    pub(crate) reals: Vec<u32>,
    pub(crate) ints: Vec<u32>,
    pub(crate) bools: Vec<u32>,
    /// Index of `phase` in `reals`.
    pub(crate) phase: usize,
    /// Serialized state of a fresh instance.
    pub(crate) fresh: Vec<u8>,
    /// Serialized state of a fresh instance of Model Exchange.
    pub(crate) fresh_me: Vec<u8>,
}

impl Model {
    pub(crate) fn new(info: &'static ModelInfo) -> Self {
        let of = |t: VarType| vrs_in(info, t);
        let reals = of(VarType::Real);
        let phase_vr = info.by_name("phase").expect("a phase output").vr;
        let guid = info.guid();
        Self {
            info,
            guid_hash: fnv1a(guid.as_bytes()),
            guid: CString::new(guid).expect("GUID without NUL"),
            phase: reals.iter().position(|&v| v == phase_vr).expect("phase"),
            reals,
            ints: of(VarType::Integer),
            bools: of(VarType::Boolean),
            fresh: Vec::new(),
            fresh_me: Vec::new(),
        }
    }

    /// The serialized state of a fresh instance of the interface (`me`: Model Exchange).
    pub(crate) fn fresh_of(&self, me: bool) -> &[u8] {
        if me {
            &self.fresh_me
        } else {
            &self.fresh
        }
    }
    pub(crate) fn var(&self, name: &str) -> &'static Variable {
        self.info.by_name(name).expect("variable of the model")
    }
}

/// The instance fields the standard defines, as the reference keeps them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fields {
    pub(crate) st: State,
    pub(crate) time: f64,
    pub(crate) start: f64,
    pub(crate) stop: Option<f64>,
    pub(crate) last: f64,
}

impl Fields {
    pub(crate) const FRESH: Fields = Fields {
        st: State::Instantiated,
        time: 0.0,
        start: 0.0,
        stop: None,
        last: 0.0,
    };

    /// The fields as serialized (the stop time NaN when not defined).
    pub(crate) fn words(&self) -> [u64; 4] {
        [
            self.time.to_bits(),
            self.start.to_bits(),
            self.stop.unwrap_or(f64::NAN).to_bits(),
            self.last.to_bits(),
        ]
    }

    /// The fields of a serialized state (None if the bytes are too short or the code is not
    /// a state of this FMU).
    pub(crate) fn of_bytes(b: &[u8]) -> Option<Fields> {
        if b.len() < FIELDS_END + 8 {
            return None;
        }
        let code = i32::from_le_bytes(b[STATE_CODE_AT..STATE_CODE_AT + 4].try_into().ok()?);
        let word = |k: usize| -> f64 {
            let at = TIME_AT + 8 * k;
            f64::from_le_bytes(b[at..at + 8].try_into().unwrap_or([0; 8]))
        };
        let stop = word(2);
        Some(Fields {
            st: state_of_code(code)?,
            time: word(0),
            start: word(1),
            stop: (!stop.is_nan()).then_some(stop),
            last: word(3),
        })
    }

    pub(crate) fn same(&self, other: &Fields) -> bool {
        self.st == other.st && self.words() == other.words()
    }
}

/// Every variable value, bit for bit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Values {
    pub(crate) reals: Vec<u64>,
    pub(crate) ints: Vec<i32>,
    pub(crate) bools: Vec<i32>,
}

/// Everything observable about an instance: its serialized state (which holds the
/// complete instance) and, where the state allows reading, every variable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Snap {
    pub(crate) bytes: Vec<u8>,
    pub(crate) values: Option<Values>,
}

/// A live instance and the reference's view of it.
pub(crate) struct Inst {
    pub(crate) c: fmi2Component,
    pub(crate) model: usize,
    /// Instantiated for Model Exchange.
    pub(crate) me: bool,
    /// The name the logger reports.
    pub(crate) name: String,
    pub(crate) log: Arc<Collector>,
    pub(crate) logger: bool,
    /// Enabled log categories (bit k: `CATEGORIES[k]`).
    pub(crate) enabled: u8,
    pub(crate) f: Fields,
    /// The snapshot after the last call on this instance (for the isolation check).
    pub(crate) last: Option<Snap>,
}

/// A live FMU-state handle and what it holds.
pub(crate) struct Saved {
    pub(crate) ptr: fmi2FMUstate,
    pub(crate) model: usize,
    /// Saved by an instance of Model Exchange.
    pub(crate) me: bool,
    pub(crate) f: Fields,
    pub(crate) bytes: Vec<u8>,
    /// The variable values of the state saved, when known (not for forged states).
    pub(crate) values: Option<Option<Values>>,
}

/// The expected status of a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Expect {
    /// Exactly this status.
    Is(fmi2Status),
    /// fmi2OK or fmi2Error: the reference cannot tell (a forged state's payload).
    OkOrError,
    /// fmi2OK, or fmi2Error because values each in range would together make a variable
    /// non-finite (the FMU says so: "would not be a finite number").
    OkOrNotFinite,
}

/// The code of a state in the serialized format (the five states this FMU reaches).
pub(crate) fn code_of(s: State) -> i32 {
    match s {
        State::Instantiated => 0,
        State::InitializationMode => 1,
        State::StepComplete => 2,
        State::Terminated => 5,
        State::Error => 6,
        State::EventMode => 7,
        State::ContinuousTimeMode => 8,
        // `fmi2StepFailed` and `fmi2StepCanceled` need fmi2Discard from fmi2DoStep or
        // asynchronous steps, neither of which this FMU has; without an instance or after
        // fmi2Fatal there is nothing to serialize.
        other => panic!("the reference never holds the state {other:?}"),
    }
}

/// The state of a code in the serialized format (None: not a state this FMU reaches).
pub(crate) fn state_of_code(c: i32) -> Option<State> {
    Some(match c {
        0 => State::Instantiated,
        1 => State::InitializationMode,
        2 => State::StepComplete,
        5 => State::Terminated,
        6 => State::Error,
        7 => State::EventMode,
        8 => State::ContinuousTimeMode,
        _ => return None,
    })
}

/// Whether `f` passes the state check in `s`: the standard's table for the functions that
/// act on an instance; the others (the inquiries, `fmi2Instantiate`) have no instance state
/// to check and are legal whichever instance the fuzzer picked.
pub(crate) fn legal(f: F, me: bool, s: State) -> bool {
    !f.takes_instance() || oracle::allowed_in(interface(me), f, s)
}

/// The oracle's interface of an instance (`me`: Model Exchange).
pub(crate) fn interface(me: bool) -> oracle::Interface {
    if me {
        oracle::Interface::ModelExchange
    } else {
        oracle::Interface::CoSimulation
    }
}

/// The state after `f`, called in `s`, returned `status`: the oracle's edge of the state
/// machine (not for `fmi2SetFMUstate`, after which the state is the one saved).
pub(crate) fn state_after(f: F, me: bool, s: State, status: oracle::Status) -> State {
    match oracle::after_in(interface(me), f, s, status) {
        oracle::Next::To(next) => next,
        oracle::Next::Restored => unreachable!("after {}, the state is the one saved", f.name()),
    }
}

/// Whether `fmi2Set*` may change `v` in state `s` (the oracle's rule for its attributes).
pub(crate) fn settable_in(v: &Variable, s: State) -> bool {
    oracle::settable(standard_attributes(v), s)
}

/// Whether `x` is in the documented range of `v` (model.md, the variable table: closed or
/// open ends; NaN and ±∞ never).
pub fn in_range(v: &Variable, x: f64) -> bool {
    if !x.is_finite() {
        return false;
    }
    let lo = match v.range.min {
        Bound::None => true,
        Bound::Inclusive(m) => x >= m,
        Bound::Exclusive(m) => x > m,
    };
    let hi = match v.range.max {
        Bound::None => true,
        Bound::Inclusive(m) => x <= m,
        Bound::Exclusive(m) => x < m,
    };
    lo && hi
}

/// The settings the FMU judges the variational companion by (model.md §16, README
/// "Monodromy matrix and Lyapunov spectrum"), as read from an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Variational {
    pub(crate) monodromy: bool,
    pub(crate) lyapunov: i32,
    pub(crate) monodromy_parameter: i32,
    /// `energy_balance` (CombiningGear; SpurGearPair has no integrals).
    pub(crate) integrals: bool,
    /// Angle excitation (`excitation` = 2; CombiningGear only).
    pub(crate) angle: bool,
    /// An ensemble: `ensemble_size` > 1 or an override slot in use (CombiningGear only).
    pub(crate) ensemble: bool,
}

/// The `lyapunov` code of the Lyapunov spectrum.
pub(crate) const SPECTRUM: i32 = 3;

/// Whether `vr` may be `monodromy_parameter` in `info`: 0 (none), or the value reference of
/// a tunable Real parameter or a Real input.
pub(crate) fn monodromy_parameter_allowed(info: &ModelInfo, vr: i32) -> bool {
    use combining_gear::variables::{Causality, Variability};
    vr == 0
        || u32::try_from(vr)
            .ok()
            .and_then(|vr| info.variable(vr))
            .is_some_and(|v| {
                v.ty == VarType::Real
                    && (v.causality == Causality::Input
                        || (v.causality == Causality::Parameter
                            && v.variability == Variability::Tunable))
            })
}

impl Variational {
    /// Whether the FMU refuses these settings (at `fmi2ExitInitializationMode`, and for a
    /// set after it that switches `monodromy` or `lyapunov`): the companion in an ensemble;
    /// the monodromy matrix with a Lyapunov method, with the energy integrals or in angle
    /// excitation; the integrals with a Lyapunov method; a `monodromy_parameter` naming no
    /// tunable Real parameter or Real input.
    pub(crate) fn refused(&self, info: &ModelInfo) -> bool {
        let companion = self.monodromy || self.lyapunov == SPECTRUM;
        (self.ensemble && companion)
            || (self.monodromy && (self.lyapunov != 0 || self.integrals || self.angle))
            || (self.integrals && self.lyapunov != 0)
            || !monodromy_parameter_allowed(info, self.monodromy_parameter)
    }
}
