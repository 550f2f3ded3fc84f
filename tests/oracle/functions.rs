//! The functions of the FMI 2.0 interfaces: the common ones (§2.1), those of Co-Simulation
//! (§4.2) and those of Model Exchange (§3.2), in the order of the standard's header
//! `fmi2Functions.h` (Co-Simulation's, then Model Exchange's).

/// Declares [`Function`] with its list of all variants and their C names from one list.
macro_rules! functions {
    ($($f:ident),* $(,)?) => {
        /// One function of the FMI 2.0 Co-Simulation interface (the C name without `fmi2`).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[allow(missing_docs)]
        pub enum Function {
            $($f,)*
        }

        impl Function {
            /// How many functions the interface has.
            pub const COUNT: usize = [$(stringify!($f)),*].len();

            /// All of them, in the order of the standard's header.
            pub const ALL: [Function; Self::COUNT] = [$(Function::$f),*];

            /// The C name, e.g. `"fmi2DoStep"`.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Function::$f => concat!("fmi2", stringify!($f)),)*
                }
            }
        }
    };
}

functions! {
    GetTypesPlatform,
    GetVersion,
    SetDebugLogging,
    Instantiate,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetEventIndicators,
    GetContinuousStates,
    GetDerivatives,
    GetNominalsOfContinuousStates,
}

impl Function {
    /// The position in [`Function::ALL`] (for per-function counters).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The function of a C name (`"fmi2DoStep"`), if it is one of the interface.
    pub fn from_name(name: &str) -> Option<Function> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The functions of Co-Simulation (and the common ones): those before the first of
    /// Model Exchange.
    pub fn co_simulation() -> impl Iterator<Item = Function> {
        Self::ALL.into_iter().filter(|f| !f.model_exchange_only())
    }

    /// Whether the function is one of Model Exchange only (§3.2.2).
    pub const fn model_exchange_only(self) -> bool {
        (self as usize) >= (Function::EnterEventMode as usize)
    }

    /// Whether the function is one of Co-Simulation only (§4.2).
    pub const fn co_simulation_only(self) -> bool {
        matches!(
            self,
            Function::SetRealInputDerivatives
                | Function::GetRealOutputDerivatives
                | Function::DoStep
                | Function::CancelStep
                | Function::GetStatus
                | Function::GetRealStatus
                | Function::GetIntegerStatus
                | Function::GetBooleanStatus
                | Function::GetStringStatus
        )
    }

    /// Whether the function acts on an instance (`fmi2Component` argument): all but the
    /// two inquiries and `fmi2Instantiate`.
    pub const fn takes_instance(self) -> bool {
        !matches!(
            self,
            Function::GetTypesPlatform | Function::GetVersion | Function::Instantiate
        )
    }
}
