//! Which variables `fmi2Set*` may change in which state: FMI 2.0.4 §4.2.4 (the conditions
//! under the table of allowed calls) with the defaults of the `initial` attribute of
//! §2.2.7 (the table of causality, variability and initial).

use super::State;

/// The `causality` attribute (§2.2.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Independent parameter, set by the environment.
    Parameter,
    /// Computed from parameters.
    CalculatedParameter,
    /// Set from outside between steps.
    Input,
    /// Computed by the FMU, read from outside.
    Output,
    /// Internal.
    Local,
    /// The independent variable (time).
    Independent,
}

/// The `variability` attribute (§2.2.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Never changes.
    Constant,
    /// Fixed after initialization.
    Fixed,
    /// Changes only at events (Co-Simulation: between steps, when set).
    Tunable,
    /// Changes at discrete instants.
    Discrete,
    /// May change continuously.
    Continuous,
}

/// The `initial` attribute (§2.2.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    /// The start value is the initial value.
    Exact,
    /// The start value is a guess that initialization may change.
    Approx,
    /// Computed during initialization from other variables.
    Calculated,
}

/// The attributes of a variable that decide when it may be set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attributes {
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// `initial` as given in the model description (None: not given).
    pub initial: Option<Initial>,
}

impl Attributes {
    /// `initial`, or where it is not given its default (§2.2.7): `exact` for parameters
    /// and constants, `calculated` for calculated parameters, outputs and locals. An
    /// input has no `initial` but a start value it must have (§2.2.7), which is its value
    /// until it is set, as for `exact`; the independent variable has neither.
    pub fn initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        match (self.causality, self.variability) {
            (Causality::Independent, _) => None,
            (Causality::Parameter | Causality::Input, _) | (_, Variability::Constant) => {
                Some(Initial::Exact)
            }
            (Causality::CalculatedParameter | Causality::Output | Causality::Local, _) => {
                Some(Initial::Calculated)
            }
        }
    }
}

/// Whether `fmi2Set*` may change a variable with attributes `a` in state `s` (§4.2.4):
/// - Instantiated: variability other than constant with initial `exact` or `approx`;
/// - InitializationMode: variability other than constant with initial `exact`, and inputs;
/// - StepComplete: inputs and tunable parameters;
/// - Event Mode (Model Exchange, §3.2.3): inputs and tunable parameters;
/// - Continuous-Time Mode (§3.2.3): continuous inputs;
/// - no other state allows `fmi2Set*` at all.
pub fn settable(a: Attributes, s: State) -> bool {
    let not_constant = a.variability != Variability::Constant;
    let initial = a.initial();
    match s {
        State::Instantiated => {
            not_constant && matches!(initial, Some(Initial::Exact | Initial::Approx))
        }
        State::InitializationMode => {
            (not_constant && initial == Some(Initial::Exact)) || a.causality == Causality::Input
        }
        State::StepComplete | State::EventMode => {
            a.causality == Causality::Input
                || (a.causality == Causality::Parameter && a.variability == Variability::Tunable)
        }
        State::ContinuousTimeMode => {
            a.causality == Causality::Input && a.variability == Variability::Continuous
        }
        _ => false,
    }
}
