//! Which calls the fuzzer makes and how often: the weight of each function, the share of
//! calls legal in the target's state, the most instances and handles alive at once, the
//! cost of the steps it takes.

use crate::oracle::Function as F;
use std::str::FromStr;

/// The value of the environment variable `name` (`FUZZ_SEED`, `FUZZ_CALLS`, ...), or
/// `default` when it is not set or does not parse.
pub fn env_or<T: FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Which calls to make, and how often.
#[derive(Debug, Clone)]
pub struct Config {
    /// Relative weight of each function ([`F::ALL`] order).
    pub weights: [u32; F::COUNT],
    /// Percent of calls chosen among those the target's state allows.
    pub legal_bias: u64,
    /// Most instances alive at once.
    pub max_instances: usize,
    /// Most FMU-state handles alive at once.
    pub max_handles: usize,
    /// Most substeps a step the fuzzer chooses should need (larger valid steps are scaled
    /// down; huge steps that must be refused are still tried).
    pub max_substeps: f64,
    /// Every how many calls all instances are checked for isolation.
    pub isolation_every: u64,
}

impl Config {
    /// Every function, weighted towards the ones with the most arguments and effects.
    pub fn all() -> Self {
        let mut w = [0u32; F::COUNT];
        for (f, x) in [
            (F::GetTypesPlatform, 1),
            (F::GetVersion, 1),
            (F::SetDebugLogging, 3),
            (F::Instantiate, 3),
            (F::FreeInstance, 1),
            (F::SetupExperiment, 5),
            (F::EnterInitializationMode, 6),
            (F::ExitInitializationMode, 6),
            (F::Terminate, 2),
            (F::Reset, 3),
            (F::GetReal, 6),
            (F::GetInteger, 3),
            (F::GetBoolean, 3),
            (F::GetString, 2),
            (F::SetReal, 14),
            (F::SetInteger, 6),
            (F::SetBoolean, 4),
            (F::SetString, 2),
            (F::GetFMUstate, 5),
            (F::SetFMUstate, 5),
            (F::FreeFMUstate, 3),
            (F::SerializedFMUstateSize, 2),
            (F::SerializeFMUstate, 3),
            (F::DeSerializeFMUstate, 7),
            (F::GetDirectionalDerivative, 3),
            (F::SetRealInputDerivatives, 1),
            (F::GetRealOutputDerivatives, 1),
            (F::DoStep, 14),
            (F::CancelStep, 1),
            (F::GetStatus, 1),
            (F::GetRealStatus, 2),
            (F::GetIntegerStatus, 1),
            (F::GetBooleanStatus, 1),
            (F::GetStringStatus, 1),
            (F::EnterEventMode, 3),
            (F::NewDiscreteStates, 3),
            (F::EnterContinuousTimeMode, 3),
            (F::CompletedIntegratorStep, 3),
            (F::SetTime, 3),
            (F::SetContinuousStates, 5),
            (F::GetEventIndicators, 2),
            (F::GetContinuousStates, 2),
            (F::GetDerivatives, 3),
            (F::GetNominalsOfContinuousStates, 1),
        ] {
            w[f.index()] = x;
        }
        Self {
            weights: w,
            legal_bias: 45,
            max_instances: 4,
            max_handles: 8,
            max_substeps: 2e6,
            isolation_every: 16,
        }
    }

    /// The setter paths: sets of every type between the calls that move through the state
    /// machine, reads and short steps.
    pub fn setters() -> Self {
        let mut c = Self::all();
        c.weights = [0; F::COUNT];
        for (f, x) in [
            (F::Instantiate, 1),
            (F::SetupExperiment, 2),
            (F::EnterInitializationMode, 4),
            (F::ExitInitializationMode, 4),
            (F::Reset, 1),
            (F::Terminate, 1),
            (F::GetReal, 3),
            (F::GetInteger, 2),
            (F::GetBoolean, 2),
            (F::SetReal, 20),
            (F::SetInteger, 10),
            (F::SetBoolean, 6),
            (F::SetString, 2),
            (F::DoStep, 6),
            (F::GetFMUstate, 1),
            (F::SetFMUstate, 1),
        ] {
            c.weights[f.index()] = x;
        }
        c.legal_bias = 60;
        c.max_instances = 2;
        c.max_substeps = 2e4;
        c
    }

    /// The configuration of seed `seed` in the long runs: the setter paths for every
    /// fourth seed, every function otherwise.
    pub fn for_seed(seed: u64) -> Self {
        if seed % 4 == 3 {
            Self::setters()
        } else {
            Self::all()
        }
    }
}
