//! The FMI 2.0 Model Exchange functions of an instance (FMI 2.0 §3.2): the importer owns the
//! time and the continuous states and integrates them; the instance evaluates derivatives
//! and event indicators at what it is given. The state checks are those of
//! [`super::Function::allowed_in_model_exchange`], made by the caller like every other.
//!
//! The model side is [`crate::me::ModelExchange`], independent of the FMI version. Every
//! refusal changes nothing, as for Co-Simulation.
#![forbid(unsafe_code)]

use super::{FmuError, FmuResult, Function, Instance, State};
use crate::me::ModelExchange;

/// What `fmi2NewDiscreteStates` reports (`fmi2EventInfo`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EventInfo {
    /// Another `fmi2NewDiscreteStates` is needed at this instant.
    pub new_discrete_states_needed: bool,
    /// The FMU asks to end the simulation.
    pub terminate_simulation: bool,
    /// The nominals of the states changed.
    pub nominals_changed: bool,
    /// The values of the states changed (the importer must read them again).
    pub values_changed: bool,
    /// The next time event, if any `[s]`.
    pub next_event_time: Option<f64>,
}

impl Instance {
    fn me_model(&self) -> FmuResult<&dyn ModelExchange> {
        self.slave.model_exchange().ok_or_else(|| {
            FmuError::Argument(format!(
                "{} provides no Model Exchange",
                self.info().identifier
            ))
        })
    }

    /// Number of continuous states of the model.
    pub fn state_count(&self) -> usize {
        self.info().states().count()
    }

    /// Number of event indicators of the model.
    pub fn event_indicator_count(&self) -> usize {
        self.info().event_indicators.len()
    }

    /// Fails unless `n` (argument `argument` of `f`) is the model's `expected` count.
    fn check_count(
        &self,
        f: Function,
        argument: &str,
        n: usize,
        expected: usize,
        what: &str,
    ) -> FmuResult<()> {
        if n == expected {
            Ok(())
        } else {
            Err(FmuError::Argument(format!(
                "{}: {argument} = {n}, but {} has {expected} {what}; allowed: {expected}",
                f.name(),
                self.info().identifier
            )))
        }
    }

    /// `fmi2EnterEventMode`.
    pub fn enter_event_mode(&mut self) -> FmuResult<()> {
        self.state = State::EventMode;
        Ok(())
    }

    /// `fmi2NewDiscreteStates`: the models have no discrete states and no time events; the
    /// backlash boundaries are state events across which the vector field is continuous, so
    /// an event changes nothing and needs no second iteration.
    pub fn new_discrete_states(&mut self) -> FmuResult<EventInfo> {
        Ok(EventInfo::default())
    }

    /// `fmi2EnterContinuousTimeMode`.
    pub fn enter_continuous_time_mode(&mut self) -> FmuResult<()> {
        self.state = State::ContinuousTimeMode;
        Ok(())
    }

    /// `fmi2CompletedIntegratorStep`: `(enterEventMode, terminateSimulation)`, never asked
    /// for (there are no step events).
    pub fn completed_integrator_step(&mut self) -> FmuResult<(bool, bool)> {
        self.last_successful_time = self.time;
        Ok((false, false))
    }

    /// `fmi2SetTime` `[s]`: the models are autonomous (the mesh phase is a state), so the
    /// time only keeps the clock the importer reports.
    pub fn set_time(&mut self, time: f64) -> FmuResult<()> {
        if !time.is_finite() {
            return Err(FmuError::Argument(format!(
                "fmi2SetTime: time = {time} s must be finite"
            )));
        }
        self.time = time;
        Ok(())
    }

    /// `fmi2SetContinuousStates`: all or nothing; every state finite and every output
    /// computed from them finite.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> FmuResult<()> {
        let f = Function::SetContinuousStates;
        self.check_count(f, "nx", x.len(), self.state_count(), "continuous states")?;
        self.me_model()?.check_continuous_states(x).map_err(|e| {
            FmuError::Argument(format!("{}: refused: {e}; nothing was changed", f.name()))
        })?;
        if let Some(m) = self.slave.model_exchange_mut() {
            m.set_continuous_states(x);
        }
        Ok(())
    }

    /// `fmi2GetContinuousStates`.
    pub fn continuous_states(&self, x: &mut [f64]) -> FmuResult<()> {
        let f = Function::GetContinuousStates;
        self.check_count(f, "nx", x.len(), self.state_count(), "continuous states")?;
        self.me_model()?.continuous_states(x);
        Ok(())
    }

    /// `fmi2GetDerivatives` `[1/s]` (each state's unit per second).
    pub fn derivatives(&self, dx: &mut [f64]) -> FmuResult<()> {
        let f = Function::GetDerivatives;
        self.check_count(f, "nx", dx.len(), self.state_count(), "continuous states")?;
        self.me_model()?.derivatives(dx);
        Ok(())
    }

    /// `fmi2GetEventIndicators`.
    pub fn event_indicators(&self, z: &mut [f64]) -> FmuResult<()> {
        let f = Function::GetEventIndicators;
        self.check_count(
            f,
            "ni",
            z.len(),
            self.event_indicator_count(),
            "event indicators",
        )?;
        self.me_model()?.event_indicators(z);
        Ok(())
    }

    /// `fmi2GetNominalsOfContinuousStates`.
    pub fn nominals(&self, x: &mut [f64]) -> FmuResult<()> {
        let f = Function::GetNominalsOfContinuousStates;
        self.check_count(f, "nx", x.len(), self.state_count(), "continuous states")?;
        self.me_model()?.nominals(x);
        Ok(())
    }
}
