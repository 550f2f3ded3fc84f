//! A reference model of the FMI 3.0 state machines of Co-Simulation and Model Exchange,
//! written from the standard (FMI 3.0 §2.3 "State Machine and Semantics", the states'
//! lists of allowed function calls; §3.2 "State Machine for Model Exchange" for
//! Continuous-Time Mode), not from `src/`: which function may be called in which state, and
//! which state follows a successful call.
//!
//! The FMU's own capabilities narrow it: no structural parameters (no Configuration Mode),
//! no clocks, `hasEventMode = false` (a Co-Simulation instance is never in Event Mode).
//! Where the standard is loose, [`Allowed::Either`] says so: the call may succeed or be
//! refused, but a refusal must change nothing.

/// A state of an instance (Configuration, Reconfiguration, Clock Activation and
/// Intermediate Update Mode never occur in this FMU).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State3 {
    /// After instantiation or `fmi3Reset`.
    Instantiated,
    /// Between `fmi3EnterInitializationMode` and `fmi3ExitInitializationMode`.
    InitializationMode,
    /// Model Exchange: after `fmi3ExitInitializationMode` and `fmi3EnterEventMode`.
    EventMode,
    /// Model Exchange: after `fmi3EnterContinuousTimeMode`.
    ContinuousTimeMode,
    /// Co-Simulation: after `fmi3ExitInitializationMode` and each successful `fmi3DoStep`.
    StepMode,
    /// After `fmi3Terminate`, and (§2.3, super state FMU State Setable) after a function
    /// returned `fmi3Error` having failed rather than refused the call.
    Terminated,
}

impl State3 {
    /// Every state.
    pub const ALL: [State3; 6] = [
        State3::Instantiated,
        State3::InitializationMode,
        State3::EventMode,
        State3::ContinuousTimeMode,
        State3::StepMode,
        State3::Terminated,
    ];

    /// Index into [`State3::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Declares [`F3`] and its list of all variants, [`F3::ALL`], from one list.
macro_rules! functions {
    ($($(#[$doc:meta])* $f:ident,)*) => {
        /// The functions the fuzzer calls.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[allow(missing_docs)]
        pub enum F3 {
            $($(#[$doc])* $f,)*
        }

        impl F3 {
            /// How many functions the fuzzer calls.
            pub const COUNT: usize = [$(stringify!($f)),*].len();

            /// Every function, in table order.
            pub const ALL: [F3; Self::COUNT] = [$(F3::$f),*];
        }
    };
}

functions! {
    Instantiate,
    FreeInstance,
    SetDebugLogging,
    EnterInitializationMode,
    ExitInitializationMode,
    EnterEventMode,
    Terminate,
    Reset,
    GetFloat64,
    GetInt32,
    GetBoolean,
    SetFloat64,
    SetInt32,
    SetBoolean,
    GetFMUState,
    SetFMUState,
    FreeFMUState,
    SerializedFMUStateSize,
    SerializeFMUState,
    DeserializeFMUState,
    DoStep,
    EnterStepMode,
    EnterContinuousTimeMode,
    UpdateDiscreteStates,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetContinuousStateDerivatives,
    GetEventIndicators,
    GetContinuousStates,
    GetNominalsOfContinuousStates,
    GetNumberOfEventIndicators,
    GetNumberOfContinuousStates,
    GetDirectionalDerivative,
    /// The functions the FMU does not provide (one sample of each kind).
    Unprovided,
}

impl F3 {
    /// Index into [`F3::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The C name (for `Unprovided`, a description).
    pub fn name(self) -> String {
        match self {
            F3::Unprovided => "an unprovided fmi3 function".into(),
            f => format!("fmi3{f:?}"),
        }
    }
}

/// Whether a call is allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Allowed {
    /// Allowed: with valid arguments it must succeed.
    Yes,
    /// Not allowed: it must be refused with `fmi3Error` and change nothing.
    No,
    /// The standard leaves it open (or the arguments decide): success, or a refusal that
    /// changes nothing.
    Either,
}

/// Whether `f` may be called in state `s` of an instance of Model Exchange (`me`) or
/// Co-Simulation. Value-level rules (which variable may be set when) are not modelled
/// here: a set the state allows is [`Allowed::Yes`] only for the arguments the caller
/// knows to be valid.
pub fn allowed(f: F3, me: bool, s: State3) -> Allowed {
    use Allowed::*;
    use State3::*;
    let yes = |ok: bool| if ok { Yes } else { No };
    match f {
        // Super state FMU State Setable: every state of a live instance.
        F3::FreeInstance
        | F3::SetDebugLogging
        | F3::Reset
        | F3::GetFMUState
        | F3::SetFMUState
        | F3::FreeFMUState
        | F3::SerializedFMUStateSize
        | F3::SerializeFMUState
        | F3::DeserializeFMUState => Yes,
        F3::Instantiate => Yes,
        F3::EnterInitializationMode => yes(s == Instantiated),
        F3::ExitInitializationMode => yes(s == InitializationMode),
        // Model Exchange: from Continuous-Time Mode (§3.2); Co-Simulation: only with
        // eventModeUsed, which this FMU refuses.
        F3::EnterEventMode => yes(me && s == ContinuousTimeMode),
        // Super state Initialized.
        F3::Terminate => yes(if me {
            matches!(s, EventMode | ContinuousTimeMode)
        } else {
            s == StepMode
        }),
        // The Instantiated table names fmi3Get{VariableType} for start values, its list of
        // allowed calls does not: either.
        F3::GetFloat64 | F3::GetInt32 | F3::GetBoolean => match s {
            Instantiated => Either,
            _ => Yes,
        },
        F3::SetFloat64 => yes(s != Terminated),
        // In Continuous-Time Mode only continuous inputs and states may be set, and no
        // Int32 or Boolean is continuous.
        F3::SetInt32 | F3::SetBoolean => yes(!matches!(s, Terminated | ContinuousTimeMode)),
        F3::DoStep => yes(!me && s == StepMode),
        F3::EnterStepMode => No,
        F3::EnterContinuousTimeMode | F3::UpdateDiscreteStates => yes(me && s == EventMode),
        F3::CompletedIntegratorStep | F3::SetTime | F3::SetContinuousStates => {
            yes(me && s == ContinuousTimeMode)
        }
        // Initialization Mode, Event Mode, Continuous-Time Mode and Terminated list them.
        F3::GetContinuousStateDerivatives
        | F3::GetEventIndicators
        | F3::GetContinuousStates
        | F3::GetNominalsOfContinuousStates => yes(me
            && matches!(
                s,
                InitializationMode | EventMode | ContinuousTimeMode | Terminated
            )),
        // Listed in Instantiated and Event Mode; elsewhere an inquiry of a constant the
        // standard does not list: either.
        F3::GetNumberOfEventIndicators | F3::GetNumberOfContinuousStates => match (me, s) {
            (false, _) => No,
            (true, Instantiated | EventMode) => Yes,
            (true, _) => Either,
        },
        // Provided by Model Exchange where the model description says so: the status is
        // not modelled, only that it changes nothing.
        F3::GetDirectionalDerivative => Either,
        F3::Unprovided => No,
    }
}

/// The state after a successful call of `f` in state `s` (`fmi3SetFMUState` takes the
/// saved state's, which the caller knows).
pub fn after(f: F3, me: bool, s: State3) -> State3 {
    use State3::*;
    match f {
        F3::EnterInitializationMode => InitializationMode,
        F3::ExitInitializationMode if me => EventMode,
        F3::ExitInitializationMode => StepMode,
        F3::EnterEventMode => EventMode,
        F3::EnterContinuousTimeMode => ContinuousTimeMode,
        F3::Terminate => Terminated,
        F3::Reset => Instantiated,
        _ => s,
    }
}

/// The oracle's state of the crate's state code in a serialized state (`None`: a code
/// the FMI 3.0 FMU must never be in). Codes: 0 Instantiated, 1 Initialization Mode, 2 Step
/// Mode, 3 Step Discarded, 4 Step Canceled (neither occurs), 5 Terminated, 6 Error (after a
/// failure: FMI 3.0 calls it Terminated), 7 Event Mode, 8 Continuous-Time Mode.
pub fn of_code(code: i32) -> Option<State3> {
    use State3::*;
    Some(match code {
        0 => Instantiated,
        1 => InitializationMode,
        2 => StepMode,
        5 | 6 => Terminated,
        7 => EventMode,
        8 => ContinuousTimeMode,
        _ => return None,
    })
}
