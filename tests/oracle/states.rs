//! The states of an FMI 2.0 Co-Simulation slave and of a Model Exchange model, which function
//! may be called in which of them, and which state follows a call (FMI 2.0.4 §4.2.4 and
//! §3.2.3, the state diagrams and the tables of allowed calls below them; §2.1.3 for
//! fmi2Error and fmi2Fatal).

use super::Function;

/// Declares [`State`] and its list of all variants from one list.
macro_rules! states {
    ($($(#[$doc:meta])* $s:ident,)*) => {
        /// A state of the Co-Simulation slave (FMI 2.0.4 §4.2.4) or of the Model Exchange
        /// model (§3.2.3): the shared ones, then those of Co-Simulation, then the two of
        /// Model Exchange.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum State {
            $($(#[$doc])* $s,)*
        }

        impl State {
            /// Every state, in the column order of the standard's table.
            pub const ALL: [State; [$(stringify!($s)),*].len()] = [$(State::$s),*];
        }
    };
}

states! {
    /// No instance: before `fmi2Instantiate` and after `fmi2FreeInstance`.
    StartAndEnd,
    /// After `fmi2Instantiate` or `fmi2Reset`: start values and the experiment are set up.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Ready for the next `fmi2DoStep` (or after one that returned fmi2OK).
    StepComplete,
    /// An asynchronous `fmi2DoStep` (it returned fmi2Pending) is running.
    StepInProgress,
    /// `fmi2DoStep` returned fmi2Discard: the step could not be completed.
    StepFailed,
    /// A running asynchronous step was cancelled with `fmi2CancelStep`.
    StepCanceled,
    /// After `fmi2Terminate`.
    Terminated,
    /// A function returned fmi2Error (§2.1.3).
    Error,
    /// A function returned fmi2Fatal: only the inquiries remain.
    Fatal,
    /// Model Exchange: after `fmi2ExitInitializationMode` and `fmi2EnterEventMode`; the
    /// discrete-time equations are active.
    EventMode,
    /// Model Exchange: after `fmi2EnterContinuousTimeMode`; the importer integrates.
    ContinuousTimeMode,
}

/// The interface an instance was instantiated for (`fmuType` of `fmi2Instantiate`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Interface {
    /// `fmi2CoSimulation` (§4).
    CoSimulation,
    /// `fmi2ModelExchange` (§3).
    ModelExchange,
}

impl State {
    /// Whether the variables may be read (`fmi2GetReal` and its kin are allowed; the
    /// states both interfaces share allow it in both or in neither).
    pub fn readable(self) -> bool {
        allowed(Function::GetReal, self) || me_states_of(Function::GetReal).contains(&self)
    }
}

/// The states in which `f` may be called: the rows of the table of FMI 2.0.4 §4.2.4.
pub fn states_of(f: Function) -> &'static [State] {
    use Function::*;
    use State::*;
    // The columns that recur: every state in which an instance exists and is not busy
    // with an asynchronous step or fatally broken; the states in which the variables
    // have values; the states after a step.
    const LIVE: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ];
    const VALUED: &[State] = &[
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ];
    const SETTABLE: &[State] = &[Instantiated, InitializationMode, StepComplete];
    const STEP_STATUS: &[State] = &[StepComplete, StepInProgress, StepFailed, Terminated];
    match f {
        GetTypesPlatform | GetVersion => &State::ALL,
        Instantiate => &[StartAndEnd],
        SetDebugLogging => &[
            Instantiated,
            InitializationMode,
            StepComplete,
            StepInProgress,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
        ],
        FreeInstance | Reset => LIVE,
        GetFMUstate
        | SetFMUstate
        | FreeFMUstate
        | SerializedFMUstateSize
        | SerializeFMUstate
        | DeSerializeFMUstate => LIVE,
        SetupExperiment | EnterInitializationMode => &[Instantiated],
        ExitInitializationMode => &[InitializationMode],
        Terminate => &[StepComplete, StepFailed],
        GetReal | GetInteger | GetBoolean | GetString | GetDirectionalDerivative => VALUED,
        SetReal | SetInteger | SetBoolean | SetString | SetRealInputDerivatives => SETTABLE,
        GetRealOutputDerivatives => &[StepComplete, StepFailed, StepCanceled, Terminated, Error],
        DoStep => &[StepComplete],
        CancelStep => &[StepInProgress],
        GetStatus | GetRealStatus | GetIntegerStatus | GetBooleanStatus | GetStringStatus => {
            STEP_STATUS
        }
        // Functions of Model Exchange only: no state of a slave allows them.
        EnterEventMode
        | NewDiscreteStates
        | EnterContinuousTimeMode
        | CompletedIntegratorStep
        | SetTime
        | SetContinuousStates
        | GetEventIndicators
        | GetContinuousStates
        | GetDerivatives
        | GetNominalsOfContinuousStates => &[],
    }
}

/// The states in which `f` may be called on a Model Exchange model: the rows of the table
/// of FMI 2.0.4 §3.2.3 (columns Instantiated, Initialization Mode, Continuous-Time Mode,
/// Event Mode, Terminated, Error, Fatal).
pub fn me_states_of(f: Function) -> &'static [State] {
    use Function::*;
    use State::*;
    // An instance exists and is not fatally broken; the variables have values.
    const LIVE: &[State] = &[
        Instantiated,
        InitializationMode,
        ContinuousTimeMode,
        EventMode,
        Terminated,
        Error,
    ];
    const VALUED: &[State] = &[
        InitializationMode,
        ContinuousTimeMode,
        EventMode,
        Terminated,
        Error,
    ];
    const MODES: &[State] = &[ContinuousTimeMode, EventMode];
    match f {
        GetTypesPlatform | GetVersion => &State::ALL,
        Instantiate => &[StartAndEnd],
        SetDebugLogging | FreeInstance | Reset => LIVE,
        GetFMUstate
        | SetFMUstate
        | FreeFMUstate
        | SerializedFMUstateSize
        | SerializeFMUstate
        | DeSerializeFMUstate => LIVE,
        SetupExperiment | EnterInitializationMode => &[Instantiated],
        ExitInitializationMode => &[InitializationMode],
        Terminate => MODES,
        GetReal | GetInteger | GetBoolean | GetString | GetDirectionalDerivative => VALUED,
        // Real: continuous inputs also in Continuous-Time Mode; the others in Event Mode.
        SetReal => &[
            Instantiated,
            InitializationMode,
            ContinuousTimeMode,
            EventMode,
        ],
        SetInteger | SetBoolean | SetString => &[Instantiated, InitializationMode, EventMode],
        EnterEventMode | SetTime => MODES,
        NewDiscreteStates | EnterContinuousTimeMode => &[EventMode],
        CompletedIntegratorStep | SetContinuousStates => &[ContinuousTimeMode],
        GetEventIndicators | GetContinuousStates => VALUED,
        GetDerivatives => &[ContinuousTimeMode, EventMode, Terminated, Error],
        GetNominalsOfContinuousStates => &[
            Instantiated,
            ContinuousTimeMode,
            EventMode,
            Terminated,
            Error,
        ],
        // Functions of Co-Simulation only.
        SetRealInputDerivatives
        | GetRealOutputDerivatives
        | DoStep
        | CancelStep
        | GetStatus
        | GetRealStatus
        | GetIntegerStatus
        | GetBooleanStatus
        | GetStringStatus => &[],
    }
}

/// Whether `f` may be called in state `s` of a Co-Simulation slave (FMI 2.0.4 §4.2.4).
pub fn allowed(f: Function, s: State) -> bool {
    states_of(f).contains(&s)
}

/// Whether `f` may be called in state `s` of an instance of `interface`.
pub fn allowed_in(interface: Interface, f: Function, s: State) -> bool {
    match interface {
        Interface::CoSimulation => allowed(f, s),
        Interface::ModelExchange => me_states_of(f).contains(&s),
    }
}

/// The status a function returned (FMI 2.0.4 §2.1.3), as the state machine sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// fmi2OK.
    Ok,
    /// fmi2Warning.
    Warning,
    /// fmi2Discard.
    Discard,
    /// fmi2Error.
    Error,
    /// fmi2Fatal.
    Fatal,
    /// fmi2Pending (only from an asynchronous `fmi2DoStep`).
    Pending,
}

impl Status {
    /// The status of its C code (`fmi2Status` as an integer, 0..=5).
    pub fn from_code(code: i32) -> Option<Status> {
        Some(match code {
            0 => Status::Ok,
            1 => Status::Warning,
            2 => Status::Discard,
            3 => Status::Error,
            4 => Status::Fatal,
            5 => Status::Pending,
            _ => return None,
        })
    }
}

/// What follows a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// The slave is in this state.
    To(State),
    /// `fmi2SetFMUstate` succeeded: the slave is in the state the restored FMU state was
    /// saved in (§2.1.8: the FMU state is the complete state of the slave).
    Restored,
}

/// The state after `f`, called in `s` (where it is allowed), returned `status`: the edges
/// of the state diagram of FMI 2.0.4 §4.2.4; fmi2Error leads to Error and fmi2Fatal to
/// Fatal from any call (§2.1.3); a call that is not a transition leaves the state as it was.
///
/// An FMU may do better than the standard demands on fmi2Error: one that refuses a call
/// without having changed anything (this FMU does, see its README) stays usable, and the
/// tests then check that the state did not change instead.
pub fn after(f: Function, s: State, status: Status) -> Next {
    use Function::*;
    use State::*;
    match status {
        Status::Fatal => return Next::To(Fatal),
        Status::Error => return Next::To(Error),
        Status::Ok | Status::Warning | Status::Discard | Status::Pending => {}
    }
    Next::To(match f {
        Instantiate => Instantiated,
        FreeInstance => StartAndEnd,
        EnterInitializationMode => InitializationMode,
        ExitInitializationMode => StepComplete,
        Terminate => Terminated,
        Reset => Instantiated,
        SetFMUstate => return Next::Restored,
        DoStep => match status {
            Status::Discard => StepFailed,
            Status::Pending => StepInProgress,
            _ => StepComplete,
        },
        CancelStep => StepCanceled,
        _ => s,
    })
}

/// [`after`] for an instance of `interface`: in Model Exchange (§3.2.3)
/// `fmi2ExitInitializationMode` and `fmi2EnterEventMode` lead to Event Mode and
/// `fmi2EnterContinuousTimeMode` to Continuous-Time Mode; the other edges are shared.
pub fn after_in(interface: Interface, f: Function, s: State, status: Status) -> Next {
    use Function::*;
    if interface == Interface::CoSimulation || matches!(status, Status::Error | Status::Fatal) {
        return after(f, s, status);
    }
    match f {
        ExitInitializationMode | EnterEventMode => Next::To(State::EventMode),
        EnterContinuousTimeMode => Next::To(State::ContinuousTimeMode),
        _ => after(f, s, status),
    }
}
