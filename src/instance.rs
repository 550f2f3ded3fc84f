//! One FMU instance in safe Rust: the FMI 2.0 Co-Simulation and Model Exchange state
//! machines, argument and range validation, time keeping, and FMU-state snapshots and their
//! serialisation. The Model Exchange functions are in [`me`].
//!
//! Conventions (also in the README):
//! - a call that is refused (illegal in the current state, unknown value reference, wrong
//!   type, value out of range, bad step) returns [`FmuError`] and changes nothing: not the
//!   variables, not the time, not the state-machine state;
//! - a failure of the integration itself restores the state before the step and moves
//!   the instance to [`State::Error`], from which `fmi2Reset`, `fmi2SetFMUstate` and
//!   `fmi2FreeInstance` lead on (FMI 2.0 §2.1.3);
//! - outputs are written only on success: a getter fails as a whole or fills every value.
//!
//! Whether a function may be called in the current state is checked once per call, by the
//! caller, with [`Instance::check`] (the C boundary does it for every export); the methods
//! named after FMI functions assume it was.
#![forbid(unsafe_code)]

mod fmi3;
mod me;

pub use fmi3::{fmi3_state_name, Fmi3Function, Interfaces};
pub use me::EventInfo;

use crate::slave::{Slave, SlaveError};
use crate::variables::{fnv1a64, Causality, ModelInfo, VarType, Variability, Variable};
use std::fmt;

/// The FMI 2.0 states an instance can be in: those of Co-Simulation (FMI 2.0 §4.2.4) and
/// the two of Model Exchange (§3.2.3); the others are shared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Ready for the next `fmi2DoStep`.
    StepComplete,
    /// `fmi2DoStep` returned `fmi2Discard` (never, in this FMU).
    StepFailed,
    /// An asynchronous step was cancelled (never, in this FMU).
    StepCanceled,
    /// After `fmi2Terminate`.
    Terminated,
    /// After an error of the integration.
    Error,
    /// Model Exchange: after `fmi2ExitInitializationMode` and `fmi2EnterEventMode`.
    EventMode,
    /// Model Exchange: after `fmi2EnterContinuousTimeMode`; the importer integrates.
    ContinuousTimeMode,
}

impl State {
    /// The state's bit in the masks of [`Function::allowed`].
    pub const fn bit(self) -> u16 {
        1 << (self as u16)
    }
    fn code(self) -> i32 {
        self as i32
    }
    fn from_code(c: i32) -> Option<Self> {
        use State::*;
        [
            Instantiated,
            InitializationMode,
            StepComplete,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
            EventMode,
            ContinuousTimeMode,
        ]
        .get(usize::try_from(c).ok()?)
        .copied()
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

/// Sets of Co-Simulation states, as bit masks.
mod mask {
    use super::State::*;
    pub const ANY: u16 = Instantiated.bit()
        | InitializationMode.bit()
        | StepComplete.bit()
        | StepFailed.bit()
        | StepCanceled.bit()
        | Terminated.bit()
        | Error.bit();
    pub const SET: u16 = Instantiated.bit() | InitializationMode.bit() | StepComplete.bit();
    pub const GET: u16 = InitializationMode.bit()
        | StepComplete.bit()
        | StepFailed.bit()
        | StepCanceled.bit()
        | Terminated.bit()
        | Error.bit();
    pub const STATUS: u16 =
        StepComplete.bit() | StepFailed.bit() | StepCanceled.bit() | Terminated.bit();
    pub const TERMINATE: u16 = StepComplete.bit() | StepFailed.bit() | StepCanceled.bit();
    pub const OUTPUT_DERIVATIVES: u16 =
        StepComplete.bit() | StepFailed.bit() | StepCanceled.bit() | Terminated.bit() | Error.bit();
}

/// Sets of Model Exchange states (FMI 2.0 §3.2.3), as bit masks.
mod me_mask {
    use super::State::*;
    pub const ANY: u16 = Instantiated.bit()
        | InitializationMode.bit()
        | EventMode.bit()
        | ContinuousTimeMode.bit()
        | Terminated.bit()
        | Error.bit();
    pub const SET_REAL: u16 =
        Instantiated.bit() | InitializationMode.bit() | EventMode.bit() | ContinuousTimeMode.bit();
    pub const SET: u16 = Instantiated.bit() | InitializationMode.bit() | EventMode.bit();
    pub const GET: u16 = InitializationMode.bit()
        | EventMode.bit()
        | ContinuousTimeMode.bit()
        | Terminated.bit()
        | Error.bit();
    pub const MODES: u16 = EventMode.bit() | ContinuousTimeMode.bit();
    pub const DERIVATIVES: u16 =
        EventMode.bit() | ContinuousTimeMode.bit() | Terminated.bit() | Error.bit();
    pub const NOMINALS: u16 = Instantiated.bit()
        | EventMode.bit()
        | ContinuousTimeMode.bit()
        | Terminated.bit()
        | Error.bit();
}

/// Declares [`Function`] from the standard's state table: one row per function, its name
/// (the C name without the `fmi2` prefix) and the states it may be called in.
macro_rules! functions {
    ($($f:ident: $allowed:expr, $me:expr;)*) => {
        /// The FMI functions that depend on the instance state, with the states each may be
        /// called in: in Co-Simulation (FMI 2.0 §4.2.4) and in Model Exchange (§3.2.3); 0
        /// for a function of the other interface.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[allow(missing_docs)]
        pub enum Function {
            $($f),*
        }

        impl Function {
            /// Every function, in table order.
            pub const ALL: &'static [Function] = &[$(Function::$f),*];

            /// The C name, for messages.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Function::$f => concat!("fmi2", stringify!($f))),*
                }
            }

            /// The Co-Simulation states this function may be called in.
            pub const fn allowed(self) -> u16 {
                match self {
                    $(Function::$f => $allowed),*
                }
            }

            /// The Model Exchange states this function may be called in.
            pub const fn allowed_in_model_exchange(self) -> u16 {
                match self {
                    $(Function::$f => $me),*
                }
            }
        }
    };
}

functions! {
    SetDebugLogging: mask::ANY, me_mask::ANY;
    FreeInstance: mask::ANY, me_mask::ANY;
    SetupExperiment: State::Instantiated.bit(), State::Instantiated.bit();
    EnterInitializationMode: State::Instantiated.bit(), State::Instantiated.bit();
    ExitInitializationMode: State::InitializationMode.bit(), State::InitializationMode.bit();
    Terminate: mask::TERMINATE, me_mask::MODES;
    Reset: mask::ANY, me_mask::ANY;
    GetReal: mask::GET, me_mask::GET;
    GetInteger: mask::GET, me_mask::GET;
    GetBoolean: mask::GET, me_mask::GET;
    GetString: mask::GET, me_mask::GET;
    SetReal: mask::SET, me_mask::SET_REAL;
    SetInteger: mask::SET, me_mask::SET;
    SetBoolean: mask::SET, me_mask::SET;
    SetString: mask::SET, me_mask::SET;
    GetFMUstate: mask::ANY, me_mask::ANY;
    SetFMUstate: mask::ANY, me_mask::ANY;
    FreeFMUstate: mask::ANY, me_mask::ANY;
    SerializedFMUstateSize: mask::ANY, me_mask::ANY;
    SerializeFMUstate: mask::ANY, me_mask::ANY;
    DeSerializeFMUstate: mask::ANY, me_mask::ANY;
    GetDirectionalDerivative: mask::GET, me_mask::GET;
    SetRealInputDerivatives: mask::SET, 0;
    GetRealOutputDerivatives: mask::OUTPUT_DERIVATIVES, 0;
    DoStep: State::StepComplete.bit(), 0;
    CancelStep: 0, 0;
    GetStatus: mask::STATUS, 0;
    GetRealStatus: mask::STATUS, 0;
    GetIntegerStatus: mask::STATUS, 0;
    GetBooleanStatus: mask::STATUS, 0;
    GetStringStatus: mask::STATUS, 0;
    EnterEventMode: 0, me_mask::MODES;
    NewDiscreteStates: 0, State::EventMode.bit();
    EnterContinuousTimeMode: 0, State::EventMode.bit();
    CompletedIntegratorStep: 0, State::ContinuousTimeMode.bit();
    SetTime: 0, me_mask::MODES;
    SetContinuousStates: 0, State::ContinuousTimeMode.bit();
    GetEventIndicators: 0, me_mask::GET;
    GetContinuousStates: 0, me_mask::GET;
    GetDerivatives: 0, me_mask::DERIVATIVES;
    GetNominalsOfContinuousStates: 0, me_mask::NOMINALS;
}

impl Function {
    /// The function whose C name is `name`; fails to compile in a constant when there is
    /// none (so an export can only be declared for a row of the table).
    pub const fn named(name: &str) -> Function {
        let mut i = 0;
        while i < Self::ALL.len() {
            if str_eq(Self::ALL[i].name(), name) {
                return Self::ALL[i];
            }
            i += 1;
        }
        panic!("no FMI function of this name");
    }
}

/// `a == b`, in a constant.
const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// The interface type asked for in `fmi2Instantiate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmuType {
    /// `fmi2ModelExchange`.
    ModelExchange,
    /// `fmi2CoSimulation`.
    CoSimulation,
    /// Any other value of the C enum.
    Other(i32),
}

impl From<i32> for FmuType {
    fn from(v: i32) -> Self {
        match v {
            0 => FmuType::ModelExchange,
            1 => FmuType::CoSimulation,
            t => FmuType::Other(t),
        }
    }
}

/// Status kinds of `fmi2GetXXXStatus` (`fmi2StatusKind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusKind {
    /// `fmi2DoStepStatus`.
    DoStepStatus,
    /// `fmi2PendingStatus`.
    PendingStatus,
    /// `fmi2LastSuccessfulTime`.
    LastSuccessfulTime,
    /// `fmi2Terminated`.
    Terminated,
}

impl TryFrom<i32> for StatusKind {
    type Error = FmuError;
    fn try_from(v: i32) -> Result<Self, FmuError> {
        match v {
            0 => Ok(Self::DoStepStatus),
            1 => Ok(Self::PendingStatus),
            2 => Ok(Self::LastSuccessfulTime),
            3 => Ok(Self::Terminated),
            _ => Err(FmuError::Argument(format!(
                "unknown fmi2StatusKind {v}, allowed 0..3"
            ))),
        }
    }
}

/// Why a call was refused or failed. Each maps to an FMI status in one place
/// ([`FmuError::is_discard`]) and carries the message logged for it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmuError {
    /// The function is not allowed in the current state.
    #[error("Illegal call sequence: {function} is not allowed in state {state}")]
    IllegalCall {
        /// Function name.
        function: &'static str,
        /// Current state.
        state: State,
    },
    /// The function belongs to the other interface than the instance's.
    #[error("Illegal call sequence: {function} is not allowed in state {state}: it is a function of {other}, and this instance was instantiated for {interface}")]
    OtherInterface {
        /// Function name.
        function: &'static str,
        /// Current state.
        state: State,
        /// The interface the function belongs to.
        other: &'static str,
        /// The instance's interface.
        interface: &'static str,
    },
    /// No variable has this value reference.
    #[error("unknown value reference {vr} in {function}")]
    UnknownReference {
        /// Function name.
        function: &'static str,
        /// The reference.
        vr: u32,
    },
    /// The variable exists but has another type.
    #[error("{function}: variable {name} (value reference {vr}) is {actual:?}, not {wanted:?}")]
    WrongType {
        /// Function name.
        function: &'static str,
        /// Variable name.
        name: &'static str,
        /// Value reference.
        vr: u32,
        /// Its type.
        actual: VarType,
        /// The type of the function.
        wanted: VarType,
    },
    /// A value outside the variable's allowed range (or not finite).
    #[error("{name} = {value} is out of range: allowed {range}")]
    OutOfRange {
        /// Variable name.
        name: &'static str,
        /// The rejected value.
        value: String,
        /// Allowed range.
        range: String,
    },
    /// The variable cannot be set now (or ever).
    #[error("{name} cannot be set {when}: {why}")]
    NotSettable {
        /// Variable name.
        name: &'static str,
        /// "now" or "in state X".
        when: String,
        /// Reason.
        why: &'static str,
    },
    /// Values each in range that together would make a variable NaN or ±∞ (derived
    /// quantities overflow or underflow).
    #[error("{function}: refused: with these values {detail} would not be a finite number; nothing was changed")]
    NotFinite {
        /// Function name.
        function: &'static str,
        /// The first variable that would not be finite, with its value.
        detail: String,
    },
    /// A bad argument of a call.
    #[error("{0}")]
    Argument(String),
    /// A pointer argument was NULL where a value is needed.
    #[error("{function}: argument {argument} is NULL")]
    Null {
        /// Function name.
        function: &'static str,
        /// Argument name.
        argument: &'static str,
    },
    /// Instantiation failed.
    #[error("fmi2Instantiate: {0}")]
    Instantiate(String),
    /// A serialized state could not be used.
    #[error("serialized FMU state rejected: {0}")]
    BadState(String),
    /// The FMU does not provide this function.
    #[error("{function} is not provided by this FMU: {why}")]
    Unsupported {
        /// Function name.
        function: &'static str,
        /// Why, with the capability flag.
        why: &'static str,
    },
    /// The step could not be computed.
    #[error("fmi2DoStep from t = {time} s with h = {h} s failed: {source}")]
    Step {
        /// Communication point.
        time: f64,
        /// Step size.
        h: f64,
        /// What failed.
        source: SlaveError,
    },
    /// A status that is not available (returned as `fmi2Discard`).
    #[error("{0}")]
    StatusUnavailable(String),
    /// A panic was caught at the boundary.
    #[error("internal error in {function}: {message}")]
    Panic {
        /// Function name.
        function: &'static str,
        /// Panic payload.
        message: String,
    },
}

impl FmuError {
    /// Whether this maps to `fmi2Discard` rather than `fmi2Error`.
    pub fn is_discard(&self) -> bool {
        matches!(self, FmuError::StatusUnavailable(_))
    }
}

/// The Rust value types of the FMI base types, for the generic get/set paths.
trait Scalar: Copy + fmt::Display {
    /// The FMI type.
    const TYPE: VarType;
    /// The value as a real, for the range check.
    fn as_f64(self) -> f64;
    /// Writes the value into the slave.
    fn write(self, slave: &mut dyn Slave, vr: u32);
}

impl Scalar for f64 {
    const TYPE: VarType = VarType::Real;
    fn as_f64(self) -> f64 {
        self
    }
    fn write(self, slave: &mut dyn Slave, vr: u32) {
        slave.set_real(vr, self);
    }
}

impl Scalar for i32 {
    const TYPE: VarType = VarType::Integer;
    fn as_f64(self) -> f64 {
        f64::from(self)
    }
    fn write(self, slave: &mut dyn Slave, vr: u32) {
        slave.set_integer(vr, self);
    }
}

impl Scalar for bool {
    const TYPE: VarType = VarType::Boolean;
    fn as_f64(self) -> f64 {
        f64::from(u8::from(self))
    }
    fn write(self, slave: &mut dyn Slave, vr: u32) {
        slave.set_boolean(vr, self);
    }
}

/// Result of an instance operation.
pub type FmuResult<T> = Result<T, FmuError>;

/// Model descriptions this library provides (those of [`crate::models::MODELS`]).
pub fn models() -> impl Iterator<Item = &'static ModelInfo> {
    crate::models::MODELS.iter().map(|m| m.info)
}

/// Magic of a serialized FMU state.
pub const STATE_MAGIC: [u8; 4] = *b"CGfs";
/// Version of the serialized format.
pub const STATE_VERSION: u32 = 1;
const HEADER_LEN: usize = 4 + 4 + 8 + 8;

/// A saved FMU state: exactly the bytes of its serialisation, so saving, serialising and
/// restoring share one code path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SavedState(Vec<u8>);

impl SavedState {
    /// The serialized bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.0
    }
}

/// One FMU instance.
pub struct Instance {
    name: String,
    /// Hash of the model's GUID, for the serialized-state header (computed once: the GUID
    /// is a hash of the whole variable table).
    guid_hash: u64,
    slave: Box<dyn Slave>,
    state: State,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    last_successful_time: f64,
    /// Instantiated for Model Exchange ([`me`]) rather than Co-Simulation.
    model_exchange: bool,
}

impl fmt::Debug for Instance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .field("model", &self.slave.info().identifier)
            .field("state", &self.state)
            .field("time", &self.time)
            .finish()
    }
}

impl Instance {
    /// `fmi2Instantiate`: checks the name, the interface type and the instantiation token.
    pub fn new(name: &str, fmu_type: FmuType, guid: &str) -> FmuResult<Self> {
        if name.is_empty() {
            return Err(FmuError::Instantiate(
                "instanceName must not be empty".into(),
            ));
        }
        let model_exchange = match fmu_type {
            FmuType::CoSimulation => false,
            FmuType::ModelExchange => true,
            FmuType::Other(t) => {
                return Err(FmuError::Instantiate(format!(
                    "fmuType {t} is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)"
                )))
            }
        };
        let Some(mut slave) = crate::models::by_guid(guid).map(|m| (m.new)()) else {
            let known: Vec<String> = models()
                .map(|m| format!("{} {}", m.identifier, m.guid()))
                .collect();
            return Err(FmuError::Instantiate(format!(
                "fmuGUID {guid} does not match this binary (it provides {})",
                known.join(", ")
            )));
        };
        if model_exchange {
            let info = slave.info();
            match slave.model_exchange_mut() {
                Some(m) if info.provides_model_exchange() => m.enter_model_exchange(),
                _ => {
                    return Err(FmuError::Instantiate(format!(
                        "fmuType fmi2ModelExchange: {} provides fmi2CoSimulation only",
                        info.identifier
                    )))
                }
            }
        }
        Ok(Self {
            guid_hash: fnv1a64(guid.as_bytes(), FNV_BASIS),
            name: name.to_owned(),
            slave,
            state: State::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            last_successful_time: 0.0,
            model_exchange,
        })
    }

    /// Whether the instance was instantiated for Model Exchange.
    pub fn is_model_exchange(&self) -> bool {
        self.model_exchange
    }

    fn interface_name(model_exchange: bool) -> &'static str {
        if model_exchange {
            "Model Exchange"
        } else {
            "Co-Simulation"
        }
    }

    /// Instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Current state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Current communication time `[s]`.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The model's description.
    pub fn info(&self) -> &'static ModelInfo {
        self.slave.info()
    }

    /// Moves to the Error state (after a caught panic, whose effects are unknown).
    pub fn mark_error(&mut self) {
        self.state = State::Error;
    }

    /// Fails with "Illegal call sequence" unless `f` may be called now.
    pub fn check(&self, f: Function) -> FmuResult<()> {
        let (mine, other) = if self.model_exchange {
            (f.allowed_in_model_exchange(), f.allowed())
        } else {
            (f.allowed(), f.allowed_in_model_exchange())
        };
        if mine & self.state.bit() != 0 {
            Ok(())
        } else if mine == 0 && other != 0 {
            Err(FmuError::OtherInterface {
                function: f.name(),
                state: self.state,
                other: Self::interface_name(!self.model_exchange),
                interface: Self::interface_name(self.model_exchange),
            })
        } else {
            Err(FmuError::IllegalCall {
                function: f.name(),
                state: self.state,
            })
        }
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> FmuResult<()> {
        if !start_time.is_finite() {
            return Err(FmuError::Argument(format!(
                "fmi2SetupExperiment: startTime = {start_time} must be finite"
            )));
        }
        if let Some(stop) = stop_time {
            if !(stop.is_finite() && stop >= start_time) {
                return Err(FmuError::Argument(format!(
                    "fmi2SetupExperiment: stopTime = {stop} must be finite and >= startTime = {start_time}"
                )));
            }
        }
        self.start_time = start_time;
        self.stop_time = stop_time;
        self.time = start_time;
        self.last_successful_time = start_time;
        Ok(())
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> FmuResult<()> {
        self.state = State::InitializationMode;
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: builds the initial state from the start values.
    pub fn exit_initialization_mode(&mut self) -> FmuResult<()> {
        let mut trial = self.slave.boxed_clone();
        trial.set_start_time(self.start_time);
        trial
            .initialize()
            .map_err(|e| FmuError::Argument(format!("fmi2ExitInitializationMode: {e}")))?;
        if self.model_exchange {
            if let Some(m) = trial.model_exchange() {
                m.check_model_exchange()
                    .map_err(|e| FmuError::Argument(format!("fmi2ExitInitializationMode: {e}")))?;
            }
        }
        trial
            .check_outputs()
            .map_err(|detail| FmuError::NotFinite {
                function: Function::ExitInitializationMode.name(),
                detail,
            })?;
        self.slave = trial;
        self.time = self.start_time;
        self.last_successful_time = self.start_time;
        self.state = if self.model_exchange {
            State::EventMode
        } else {
            State::StepComplete
        };
        Ok(())
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> FmuResult<()> {
        self.state = State::Terminated;
        Ok(())
    }

    /// `fmi2Reset`: back to Instantiated with the start values.
    pub fn reset(&mut self) -> FmuResult<()> {
        self.slave = self.slave.fresh();
        if self.model_exchange {
            if let Some(m) = self.slave.model_exchange_mut() {
                m.enter_model_exchange();
            }
        }
        self.state = State::Instantiated;
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.last_successful_time = 0.0;
        Ok(())
    }

    fn lookup(&self, function: Function, vr: u32, wanted: VarType) -> FmuResult<&'static Variable> {
        let v = self.info().variable(vr).ok_or(FmuError::UnknownReference {
            function: function.name(),
            vr,
        })?;
        if v.ty != wanted {
            return Err(FmuError::WrongType {
                function: function.name(),
                name: v.name,
                vr,
                actual: v.ty,
                wanted,
            });
        }
        Ok(v)
    }

    fn get_values<T: Copy>(
        &self,
        function: Function,
        ty: VarType,
        vrs: &[u32],
        out: &mut [T],
        read: impl Fn(&dyn Slave, u32) -> T,
    ) -> FmuResult<()> {
        if vrs.len() != out.len() {
            return Err(FmuError::Argument(format!(
                "{}: {} references but {} values",
                function.name(),
                vrs.len(),
                out.len()
            )));
        }
        for &vr in vrs {
            self.lookup(function, vr, ty)?;
        }
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = read(self.slave.as_ref(), vr);
        }
        Ok(())
    }

    /// `fmi2GetReal`.
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> FmuResult<()> {
        self.get_values(Function::GetReal, VarType::Real, vrs, out, |s, vr| {
            s.get_real(vr)
        })
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> FmuResult<()> {
        self.get_values(Function::GetInteger, VarType::Integer, vrs, out, |s, vr| {
            s.get_integer(vr)
        })
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&self, vrs: &[u32], out: &mut [bool]) -> FmuResult<()> {
        self.get_values(Function::GetBoolean, VarType::Boolean, vrs, out, |s, vr| {
            s.get_boolean(vr)
        })
    }

    /// `fmi2GetString`: this FMU has no String variables, so any reference is unknown.
    pub fn get_string(&self, vrs: &[u32]) -> FmuResult<()> {
        match vrs.first() {
            None => Ok(()),
            Some(&vr) => Err(self.string_error(Function::GetString, vr)),
        }
    }

    /// `fmi2SetString`: no String variables.
    pub fn set_string(&mut self, vrs: &[u32]) -> FmuResult<()> {
        match vrs.first() {
            None => Ok(()),
            Some(&vr) => Err(self.string_error(Function::SetString, vr)),
        }
    }

    fn string_error(&self, f: Function, vr: u32) -> FmuError {
        match self.info().variable(vr) {
            Some(v) => FmuError::Argument(format!(
                "{}: variable {} (value reference {vr}) is {:?}, not String (this FMU has no String variables)",
                f.name(),
                v.name,
                v.ty
            )),
            None => FmuError::UnknownReference {
                function: f.name(),
                vr,
            },
        }
    }

    /// Whether `v` may be set in the current state (FMI 2.0 §4.2.4 and the table of
    /// causality/variability/initial combinations).
    fn check_settable(&self, v: &Variable) -> FmuResult<()> {
        let before_init = matches!(self.state, State::Instantiated | State::InitializationMode);
        let not = |why| {
            Err(FmuError::NotSettable {
                name: v.name,
                when: format!("in state {}", self.state),
                why,
            })
        };
        match v.causality {
            Causality::CalculatedParameter => Err(FmuError::NotSettable {
                name: v.name,
                when: "at all".into(),
                why: "it is a calculated parameter, computed from the parameters",
            }),
            Causality::Output if !v.settable() => Err(FmuError::NotSettable {
                name: v.name,
                when: "at all".into(),
                why: "it is an output computed by the FMU",
            }),
            Causality::Output if !before_init => not("outputs take start values only before initialization ends"),
            Causality::Parameter if v.variability == Variability::Fixed && !before_init => {
                not("it is a fixed parameter; set it before fmi2ExitInitializationMode or after fmi2Reset")
            }
            Causality::Parameter if self.state == State::ContinuousTimeMode => {
                not("in Model Exchange a tunable parameter is set in Event Mode (fmi2EnterEventMode first)")
            }
            Causality::Input
                if self.state == State::ContinuousTimeMode
                    && v.variability != Variability::Continuous =>
            {
                not("in Continuous-Time Mode only continuous inputs may be set")
            }
            _ => Ok(()),
        }
    }

    /// Validates every reference and value, then sets them all (all or nothing).
    fn set_values<T: Scalar>(
        &mut self,
        function: Function,
        vrs: &[u32],
        values: &[T],
    ) -> FmuResult<()> {
        if vrs.len() != values.len() {
            return Err(FmuError::Argument(format!(
                "{}: {} references but {} values",
                function.name(),
                vrs.len(),
                values.len()
            )));
        }
        for (&vr, &value) in vrs.iter().zip(values) {
            let v = self.lookup(function, vr, T::TYPE)?;
            self.check_settable(v)?;
            if !v.range.contains(value.as_f64()) {
                return Err(FmuError::OutOfRange {
                    name: v.name,
                    value: value.to_string(),
                    range: v.range.to_string(),
                });
            }
            self.slave
                .check_set(vr, value.as_f64())
                .map_err(FmuError::Argument)?;
        }
        if vrs.is_empty() {
            return Ok(());
        }
        // Every value is in range; applied together they must still leave every variable
        // finite (checked on a copy, so a refused call changes nothing).
        let mut trial = self.slave.boxed_clone();
        for (&vr, &value) in vrs.iter().zip(values) {
            value.write(trial.as_mut(), vr);
        }
        trial
            .check_outputs()
            .map_err(|detail| FmuError::NotFinite {
                function: function.name(),
                detail,
            })?;
        self.slave = trial;
        Ok(())
    }

    /// `fmi2SetReal`.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> FmuResult<()> {
        self.set_values(Function::SetReal, vrs, values)
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> FmuResult<()> {
        self.set_values(Function::SetInteger, vrs, values)
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> FmuResult<()> {
        self.set_values(Function::SetBoolean, vrs, values)
    }

    /// `fmi2DoStep`: advances from `communication_point` by `h` seconds; on success, the
    /// warnings of the step (each to be logged once; the step then returns `fmi2Warning`).
    pub fn do_step(&mut self, communication_point: f64, h: f64) -> FmuResult<Vec<String>> {
        if !(h.is_finite() && h > 0.0) {
            return Err(FmuError::Argument(format!(
                "fmi2DoStep: communicationStepSize = {h} s must be positive and finite"
            )));
        }
        let tol = 1e-9 * self.time.abs().max(h).max(f64::MIN_POSITIVE);
        if !communication_point.is_finite() || (communication_point - self.time).abs() > tol {
            return Err(FmuError::Argument(format!(
                "fmi2DoStep: currentCommunicationPoint = {communication_point} s is not where the last step ended (t = {} s)",
                self.time
            )));
        }
        let end = communication_point + h;
        if let Some(stop) = self.stop_time {
            if end > stop + 1e-9 * stop.abs().max(h) {
                return Err(FmuError::Argument(format!(
                    "fmi2DoStep: the step to t = {end} s goes past stopTime = {stop} s set in fmi2SetupExperiment"
                )));
            }
        }
        self.slave
            .check_step(h)
            .map_err(|why| FmuError::Argument(format!("fmi2DoStep: {why}")))?;
        match self.slave.do_step(h) {
            Ok(()) => {
                self.time = end;
                self.last_successful_time = end;
                Ok(self.slave.take_warnings())
            }
            Err(source) => {
                self.state = State::Error;
                Err(FmuError::Step {
                    time: communication_point,
                    h,
                    source,
                })
            }
        }
    }

    /// `fmi2GetRealStatus`.
    pub fn real_status(&self, kind: StatusKind) -> FmuResult<f64> {
        match kind {
            StatusKind::LastSuccessfulTime => Ok(self.last_successful_time),
            k => Err(FmuError::StatusUnavailable(format!(
                "fmi2GetRealStatus: {k:?} is not a Real status"
            ))),
        }
    }

    /// `fmi2GetBooleanStatus`.
    pub fn boolean_status(&self, kind: StatusKind) -> FmuResult<bool> {
        match kind {
            // The FMU never asks the master to end the simulation.
            StatusKind::Terminated => Ok(false),
            k => Err(FmuError::StatusUnavailable(format!(
                "fmi2GetBooleanStatus: {k:?} is not a Boolean status"
            ))),
        }
    }

    /// `fmi2GetStatus`, `fmi2GetIntegerStatus`, `fmi2GetStringStatus`: this FMU steps
    /// synchronously, so no such status exists.
    pub fn other_status(&self, f: Function, kind: StatusKind) -> FmuResult<()> {
        Err(FmuError::StatusUnavailable(format!(
            "{}: {kind:?} is not available (fmi2DoStep never returns fmi2Pending)",
            f.name()
        )))
    }

    /// A function the FMU does not provide, after the state check.
    pub fn unsupported(&self, f: Function, why: &'static str) -> FmuResult<()> {
        Err(FmuError::Unsupported {
            function: f.name(),
            why,
        })
    }

    /// `fmi2GetFMUstate`, in its serialized form.
    pub fn save(&self) -> FmuResult<SavedState> {
        let mut payload = Vec::with_capacity(1024);
        payload.extend_from_slice(&self.state.code().to_le_bytes());
        for t in [
            self.time,
            self.start_time,
            self.stop_time.unwrap_or(f64::NAN),
            self.last_successful_time,
        ] {
            payload.extend_from_slice(&t.to_le_bytes());
        }
        self.slave.encode(&mut payload);
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len() + 8);
        out.extend_from_slice(&STATE_MAGIC);
        out.extend_from_slice(&STATE_VERSION.to_le_bytes());
        out.extend_from_slice(&self.guid_hash.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&payload);
        let sum = fnv1a64(&out, FNV_BASIS);
        out.extend_from_slice(&sum.to_le_bytes());
        Ok(SavedState(out))
    }

    /// `fmi2SetFMUstate`: restores a saved state (also into a fresh or terminated
    /// instance). Nothing changes unless the whole state is valid.
    pub fn restore(&mut self, saved: &SavedState) -> FmuResult<()> {
        let d = self.decode(saved.bytes())?;
        self.slave = d.slave;
        self.state = d.state;
        self.time = d.time;
        self.start_time = d.start_time;
        self.stop_time = d.stop_time;
        self.last_successful_time = d.last_successful_time;
        Ok(())
    }

    /// `fmi2DeSerializeFMUstate`: decodes the bytes completely (as `fmi2SetFMUstate`
    /// would), so a state that would be refused later is refused now.
    pub fn deserialize(&self, bytes: &[u8]) -> FmuResult<SavedState> {
        self.decode(bytes)?;
        Ok(SavedState(bytes.to_vec()))
    }

    /// Checks and decodes a serialized state without touching this instance.
    fn decode(&self, bytes: &[u8]) -> FmuResult<Decoded> {
        let payload = check_envelope(bytes, self.info(), self.guid_hash)?;
        let (head, rest) = payload.split_at(INSTANCE_FIELDS_LEN);
        let word = |i: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&head[4 + 8 * i..12 + 8 * i]);
            f64::from_le_bytes(b)
        };
        let code = i32::from_le_bytes([head[0], head[1], head[2], head[3]]);
        let state = State::from_code(code)
            .filter(|s| !matches!(s, State::StepFailed | State::StepCanceled))
            .ok_or_else(|| {
                FmuError::BadState(format!(
                    "instance state code {code} is not one this FMU saves"
                ))
            })?;
        let (time, start_time, stop, last_successful_time) = (word(0), word(1), word(2), word(3));
        if !(time.is_finite() && start_time.is_finite() && last_successful_time.is_finite()) {
            return Err(FmuError::BadState("non-finite time".into()));
        }
        if !(stop.is_nan() || (stop.is_finite() && stop >= start_time)) {
            return Err(FmuError::BadState(format!(
                "stop time {stop} before start time {start_time}"
            )));
        }
        let mut slave = self.slave.fresh();
        slave
            .decode(rest)
            .map_err(|e| FmuError::BadState(e.to_string()))?;
        slave
            .check_outputs()
            .map_err(|what| FmuError::BadState(format!("{what} is not a finite number")))?;
        // Before fmi2ExitInitializationMode the model is not initialized, after it it is
        // (Error, reached also by a caught panic, may be either): a state whose two parts
        // disagree was not written by this FMU, and would make set start values ineffective.
        let saved_me = slave
            .model_exchange()
            .is_some_and(|m| m.is_model_exchange());
        if saved_me != self.model_exchange {
            return Err(FmuError::BadState(format!(
                "saved by an instance of {}, this one is of {}",
                Self::interface_name(saved_me),
                Self::interface_name(self.model_exchange)
            )));
        }
        let state_of_other = if self.model_exchange {
            matches!(state, State::StepComplete)
        } else {
            matches!(state, State::EventMode | State::ContinuousTimeMode)
        };
        if state_of_other {
            return Err(FmuError::BadState(format!(
                "instance state {state} is not one of {}",
                Self::interface_name(self.model_exchange)
            )));
        }
        let consistent = match state {
            State::Instantiated | State::InitializationMode => !slave.initialized(),
            State::StepComplete
            | State::Terminated
            | State::EventMode
            | State::ContinuousTimeMode => slave.initialized(),
            _ => true,
        };
        if !consistent {
            return Err(FmuError::BadState(format!(
                "instance state {state} but the model is {}initialized",
                if slave.initialized() { "" } else { "not " }
            )));
        }
        let stop_time = if stop.is_nan() { None } else { Some(stop) };
        Ok(Decoded {
            state,
            time,
            start_time,
            stop_time,
            last_successful_time,
            slave,
        })
    }
}

/// A decoded serialized state.
struct Decoded {
    state: State,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    last_successful_time: f64,
    slave: Box<dyn Slave>,
}

/// Bytes of the instance's own fields at the start of the payload: state code and four times.
const INSTANCE_FIELDS_LEN: usize = 4 + 4 * 8;

const FNV_BASIS: u64 = 0xcbf2_9ce4_8422_2325;

/// Checks magic, version, model, length and checksum; returns the payload.
fn check_envelope<'a>(
    bytes: &'a [u8],
    info: &ModelInfo,
    expected_guid_hash: u64,
) -> FmuResult<&'a [u8]> {
    if bytes.len() < HEADER_LEN + 8 + INSTANCE_FIELDS_LEN {
        return Err(FmuError::BadState(format!(
            "{} bytes is shorter than any state",
            bytes.len()
        )));
    }
    if bytes[..4] != STATE_MAGIC {
        return Err(FmuError::BadState(
            "not an FMU state written by this library (bad magic)".into(),
        ));
    }
    let u32_at =
        |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let version = u32_at(4);
    if version != STATE_VERSION {
        return Err(FmuError::BadState(format!(
            "format version {version}, this FMU reads {STATE_VERSION}"
        )));
    }
    if u64_at(8) != expected_guid_hash {
        return Err(FmuError::BadState(format!(
            "saved by another model or model version, not {} {}",
            info.identifier,
            info.guid()
        )));
    }
    let len = u64_at(16);
    if len != (bytes.len() - HEADER_LEN - 8) as u64 {
        return Err(FmuError::BadState(format!(
            "length field {len} does not match {} payload bytes",
            bytes.len() - HEADER_LEN - 8
        )));
    }
    let body = &bytes[..bytes.len() - 8];
    if fnv1a64(body, FNV_BASIS) != u64_at(bytes.len() - 8) {
        return Err(FmuError::BadState("checksum mismatch (corrupted)".into()));
    }
    Ok(&bytes[HEADER_LEN..bytes.len() - 8])
}
