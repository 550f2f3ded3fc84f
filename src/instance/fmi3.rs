//! The FMI 3.0 state machine of an instance (FMI 3.0 §3.2, §3.3, §4.2): which functions of
//! `fmi3Functions.h` may be called in which state, for Co-Simulation and Model Exchange.
//!
//! The states are those of [`State`]: FMI 3.0 calls `StepComplete` *Step Mode*, and the rest
//! keep their names (there are no structural parameters, so no Configuration Mode, and no
//! clocks, so no Clock Activation Mode). A Co-Simulation instance is never in Event Mode: the
//! FMU declares `hasEventMode = false`, and an importer asking for it at instantiation is
//! refused. The methods of [`Instance`] named after FMI 2.0 functions do the work; this table
//! is only the check made before them, as [`Instance::check`] is for FMI 2.0.
#![forbid(unsafe_code)]

use super::{mask, me_mask, str_eq, FmuError, FmuResult, Instance, State};

/// Which interfaces a function of the table belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interfaces {
    /// Both Co-Simulation and Model Exchange.
    Both,
    /// Co-Simulation only.
    CoSimulation,
    /// Model Exchange only.
    ModelExchange,
    /// Scheduled Execution only (which this FMU does not provide).
    ScheduledExecution,
}

/// Declares [`Fmi3Function`]: one row per function of `fmi3Functions.h` that takes an
/// instance, its name without the `fmi3` prefix, the interfaces it belongs to and the states
/// it may be called in, in Co-Simulation and in Model Exchange.
macro_rules! fmi3_functions {
    ($($f:ident: $interfaces:ident, $cs:expr, $me:expr;)*) => {
        /// The FMI 3.0 functions that take an instance, with the states each may be called
        /// in (0: never, in this FMU).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[allow(missing_docs)]
        pub enum Fmi3Function {
            $($f),*
        }

        impl Fmi3Function {
            /// Every function, in table order.
            pub const ALL: &'static [Fmi3Function] = &[$(Fmi3Function::$f),*];

            /// The C name, for messages.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Fmi3Function::$f => concat!("fmi3", stringify!($f))),*
                }
            }

            /// The interfaces the function belongs to.
            pub const fn interfaces(self) -> Interfaces {
                match self {
                    $(Fmi3Function::$f => Interfaces::$interfaces),*
                }
            }

            /// The Co-Simulation states the function may be called in.
            pub const fn allowed(self) -> u16 {
                match self {
                    $(Fmi3Function::$f => $cs),*
                }
            }

            /// The Model Exchange states the function may be called in.
            pub const fn allowed_in_model_exchange(self) -> u16 {
                match self {
                    $(Fmi3Function::$f => $me),*
                }
            }
        }
    };
}

const ANY_CS: u16 = mask::ANY;
const ANY_ME: u16 = me_mask::ANY;
/// The Model Exchange states the vectors of the model may be read in (FMI 3.0 §2.3: the
/// lists of Initialization Mode, Event Mode and Terminated; §3.2: Continuous-Time Mode),
/// Error being Terminated in FMI 3.0. Unlike FMI 2.0, the nominals are not read in
/// Instantiated, and the derivatives also in Initialization Mode.
const ME_VECTORS: u16 = State::InitializationMode.bit()
    | State::EventMode.bit()
    | State::ContinuousTimeMode.bit()
    | State::Terminated.bit()
    | State::Error.bit();

fmi3_functions! {
    SetDebugLogging: Both, ANY_CS, ANY_ME;
    FreeInstance: Both, ANY_CS, ANY_ME;
    EnterInitializationMode: Both, State::Instantiated.bit(), State::Instantiated.bit();
    ExitInitializationMode: Both, State::InitializationMode.bit(), State::InitializationMode.bit();
    EnterEventMode: Both, 0, State::ContinuousTimeMode.bit();
    Terminate: Both, mask::TERMINATE, me_mask::MODES;
    Reset: Both, ANY_CS, ANY_ME;
    GetFloat64: Both, mask::GET, me_mask::GET;
    GetInt32: Both, mask::GET, me_mask::GET;
    GetBoolean: Both, mask::GET, me_mask::GET;
    GetString: Both, mask::GET, me_mask::GET;
    SetFloat64: Both, mask::SET, me_mask::SET_REAL;
    SetInt32: Both, mask::SET, me_mask::SET;
    SetBoolean: Both, mask::SET, me_mask::SET;
    SetString: Both, mask::SET, me_mask::SET;
    GetFloat32: Both, mask::GET, me_mask::GET;
    GetInt8: Both, mask::GET, me_mask::GET;
    GetUInt8: Both, mask::GET, me_mask::GET;
    GetInt16: Both, mask::GET, me_mask::GET;
    GetUInt16: Both, mask::GET, me_mask::GET;
    GetUInt32: Both, mask::GET, me_mask::GET;
    GetInt64: Both, mask::GET, me_mask::GET;
    GetUInt64: Both, mask::GET, me_mask::GET;
    GetBinary: Both, mask::GET, me_mask::GET;
    GetClock: Both, mask::GET, me_mask::GET;
    SetFloat32: Both, mask::SET, me_mask::SET;
    SetInt8: Both, mask::SET, me_mask::SET;
    SetUInt8: Both, mask::SET, me_mask::SET;
    SetInt16: Both, mask::SET, me_mask::SET;
    SetUInt16: Both, mask::SET, me_mask::SET;
    SetUInt32: Both, mask::SET, me_mask::SET;
    SetInt64: Both, mask::SET, me_mask::SET;
    SetUInt64: Both, mask::SET, me_mask::SET;
    SetBinary: Both, mask::SET, me_mask::SET;
    SetClock: Both, mask::SET, me_mask::SET;
    GetNumberOfVariableDependencies: Both, mask::GET, me_mask::GET;
    GetVariableDependencies: Both, mask::GET, me_mask::GET;
    GetFMUState: Both, ANY_CS, ANY_ME;
    SetFMUState: Both, ANY_CS, ANY_ME;
    FreeFMUState: Both, ANY_CS, ANY_ME;
    SerializedFMUStateSize: Both, ANY_CS, ANY_ME;
    SerializeFMUState: Both, ANY_CS, ANY_ME;
    DeserializeFMUState: Both, ANY_CS, ANY_ME;
    GetDirectionalDerivative: Both, mask::GET, me_mask::GET;
    GetAdjointDerivative: Both, mask::GET, me_mask::GET;
    EnterConfigurationMode: Both, 0, 0;
    ExitConfigurationMode: Both, 0, 0;
    GetIntervalDecimal: Both, mask::GET, me_mask::GET;
    GetIntervalFraction: Both, mask::GET, me_mask::GET;
    GetShiftDecimal: Both, mask::GET, me_mask::GET;
    GetShiftFraction: Both, mask::GET, me_mask::GET;
    SetIntervalDecimal: Both, mask::SET, me_mask::SET;
    SetIntervalFraction: Both, mask::SET, me_mask::SET;
    SetShiftDecimal: Both, mask::SET, me_mask::SET;
    SetShiftFraction: Both, mask::SET, me_mask::SET;
    EvaluateDiscreteStates: Both, 0, State::ContinuousTimeMode.bit() | State::EventMode.bit();
    UpdateDiscreteStates: Both, 0, State::EventMode.bit();
    EnterContinuousTimeMode: ModelExchange, 0, State::EventMode.bit();
    CompletedIntegratorStep: ModelExchange, 0, State::ContinuousTimeMode.bit();
    SetTime: ModelExchange, 0, State::ContinuousTimeMode.bit();
    SetContinuousStates: ModelExchange, 0, State::ContinuousTimeMode.bit();
    GetContinuousStateDerivatives: ModelExchange, 0, ME_VECTORS;
    GetEventIndicators: ModelExchange, 0, me_mask::GET;
    GetContinuousStates: ModelExchange, 0, me_mask::GET;
    GetNominalsOfContinuousStates: ModelExchange, 0, ME_VECTORS;
    GetNumberOfEventIndicators: ModelExchange, 0, ANY_ME;
    GetNumberOfContinuousStates: ModelExchange, 0, ANY_ME;
    EnterStepMode: CoSimulation, 0, 0;
    GetOutputDerivatives: CoSimulation, mask::OUTPUT_DERIVATIVES, 0;
    DoStep: CoSimulation, State::StepComplete.bit(), 0;
    ActivateModelPartition: ScheduledExecution, 0, 0;
}

impl Fmi3Function {
    /// The function whose C name is `name`; fails to compile in a constant when there is
    /// none.
    pub const fn named(name: &str) -> Fmi3Function {
        let mut i = 0;
        while i < Self::ALL.len() {
            if str_eq(Self::ALL[i].name(), name) {
                return Self::ALL[i];
            }
            i += 1;
        }
        panic!("no FMI 3.0 function of this name");
    }

    /// Why the function is never allowed in this FMU, when that follows from its
    /// capabilities rather than from the state.
    fn never_because(self) -> Option<&'static str> {
        match self {
            Fmi3Function::EnterConfigurationMode | Fmi3Function::ExitConfigurationMode => {
                Some("the FMU has no structural parameters, so there is no Configuration Mode")
            }
            _ => None,
        }
    }
}

/// The FMI 3.0 name of a state.
pub fn fmi3_state_name(state: State) -> &'static str {
    match state {
        State::Instantiated => "Instantiated",
        State::InitializationMode => "InitializationMode",
        State::StepComplete => "StepMode",
        State::StepFailed => "StepDiscarded",
        State::StepCanceled => "StepCanceled",
        State::Terminated => "Terminated",
        State::Error => "Error",
        State::EventMode => "EventMode",
        State::ContinuousTimeMode => "ContinuousTimeMode",
    }
}

impl Instance {
    /// Fails with "Illegal call sequence" unless the FMI 3.0 function `f` may be called now;
    /// the message names the function, the state, and, for a function of another interface
    /// or one this FMU never allows, why.
    pub fn check_fmi3(&self, f: Fmi3Function) -> FmuResult<()> {
        let mine = if self.model_exchange {
            f.allowed_in_model_exchange()
        } else {
            f.allowed()
        };
        if mine & self.state.bit() != 0 {
            return Ok(());
        }
        let interface = Self::interface_name(self.model_exchange);
        let other = match (f.interfaces(), self.model_exchange) {
            (Interfaces::CoSimulation, true) => Some("Co-Simulation"),
            (Interfaces::ModelExchange, false) => Some("Model Exchange"),
            (Interfaces::ScheduledExecution, _) => Some("Scheduled Execution"),
            _ => None,
        };
        let state = fmi3_state_name(self.state);
        let why = if let Some(other) = other {
            format!(
                ": it is a function of {other}, and this instance was instantiated for {interface}"
            )
        } else if let Some(because) = f.never_because() {
            format!(": {because}")
        } else if mine == 0 && !self.model_exchange {
            ": this Co-Simulation instance has no Event Mode (hasEventMode = false)".to_owned()
        } else {
            String::new()
        };
        Err(FmuError::Argument(format!(
            "Illegal call sequence: {} is not allowed in state {state}{why}",
            f.name()
        )))
    }

    /// `fmi3EnterInitializationMode`: the experiment's start and stop time, then
    /// Initialization Mode; nothing changes unless both are accepted.
    pub fn enter_initialization_mode_fmi3(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> FmuResult<()> {
        self.setup_experiment(start_time, stop_time)?;
        self.enter_initialization_mode()
    }

    /// Whether the instance has ended in the Error state.
    pub fn is_in_error(&self) -> bool {
        self.state == State::Error
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_look_up() {
        for (i, f) in Fmi3Function::ALL.iter().enumerate() {
            assert_eq!(Fmi3Function::named(f.name()), *f);
            for g in &Fmi3Function::ALL[i + 1..] {
                assert_ne!(f.name(), g.name());
            }
        }
    }

    #[test]
    fn model_exchange_vectors_and_time_follow_the_fmi3_lists() {
        use Fmi3Function::*;
        let allows = |f: Fmi3Function, s: State| f.allowed_in_model_exchange() & s.bit() != 0;
        for f in [GetContinuousStateDerivatives, GetNominalsOfContinuousStates] {
            assert!(!allows(f, State::Instantiated), "{f:?}");
            assert!(allows(f, State::InitializationMode), "{f:?}");
            assert!(allows(f, State::Terminated), "{f:?}");
        }
        assert!(allows(SetTime, State::ContinuousTimeMode));
        assert!(!allows(SetTime, State::EventMode));
    }

    #[test]
    fn interface_functions_are_refused_in_the_other_interface() {
        for f in Fmi3Function::ALL {
            match f.interfaces() {
                Interfaces::CoSimulation => assert_eq!(f.allowed_in_model_exchange(), 0, "{f:?}"),
                Interfaces::ModelExchange => assert_eq!(f.allowed(), 0, "{f:?}"),
                Interfaces::ScheduledExecution => {
                    assert_eq!(f.allowed() | f.allowed_in_model_exchange(), 0)
                }
                Interfaces::Both => {}
            }
        }
    }
}
