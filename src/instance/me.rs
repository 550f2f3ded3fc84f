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

    /// `fmi2SetTime` `[s]`: the gear models are autonomous (the mesh phase is a state) and
    /// only the clock is kept; a model whose field depends on time takes it too
    /// ([`ModelExchange::set_time`]).
    pub fn set_time(&mut self, time: f64) -> FmuResult<()> {
        if !time.is_finite() {
            return Err(FmuError::Argument(format!(
                "fmi2SetTime: time = {time} s must be finite"
            )));
        }
        self.time = time;
        if let Some(m) = self.slave.model_exchange_mut() {
            m.set_time(time);
        }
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

    /// Fails unless this instance provides `fmi2GetDirectionalDerivative`: one of Model
    /// Exchange of a model with continuous states
    /// ([`crate::variables::ModelInfo::provides_directional_derivative`]).
    pub fn check_directional_derivative(&self) -> FmuResult<()> {
        let f = Function::GetDirectionalDerivative;
        if !self.model_exchange {
            return self.unsupported(
                f,
                "providesDirectionalDerivative is false in Co-Simulation (the Jacobian of the state derivatives is provided in Model Exchange)",
            );
        }
        if !self.info().provides_directional_derivative() {
            return self.unsupported(
                f,
                "providesDirectionalDerivative is false for a model without continuous states (it has no state derivatives to differentiate)",
            );
        }
        Ok(())
    }

    /// `fmi2GetDirectionalDerivative` in Model Exchange: `dv_unknown[i] = Σⱼ ∂uᵢ/∂kⱼ ·
    /// dv_known[j]` with the unknowns `unknowns` derivatives `der(...)` and the knowns
    /// `knowns` states or Real inputs of [`ModelExchange::jacobian_inputs`], at the current
    /// state and inputs. All arguments are checked before anything is computed; an instance
    /// without it refuses ([`Instance::check_directional_derivative`]).
    pub fn directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> FmuResult<()> {
        let f = Function::GetDirectionalDerivative;
        self.check_directional_derivative()?;
        let model = self.me_model()?;
        let info = self.info();
        let inputs = model.jacobian_inputs();
        let name = |vr: u32| info.variable(vr).map_or("no variable", |v| v.name);
        let allowed_knowns = {
            let mut names: Vec<&str> = info.states().map(|(s, _)| s.name).collect();
            names.extend(inputs.iter().map(|&vr| name(vr)));
            names.join(", ")
        };
        let mut rows = Vec::with_capacity(unknowns.len());
        for (j, &vr) in unknowns.iter().enumerate() {
            match info.states().position(|(_, d)| d.vr == vr) {
                Some(i) => rows.push(i),
                None => {
                    return Err(FmuError::Argument(format!(
                        "{}: vUnknown_ref[{j}] = {vr} ({}) is not the derivative of a continuous state; allowed: the value references of der(...) in <ModelStructure><Derivatives>",
                        f.name(),
                        name(vr)
                    )))
                }
            }
        }
        let n = self.state_count();
        let mut dx = vec![0.0; n];
        let mut du = Vec::new();
        for (j, (&vr, &d)) in knowns.iter().zip(dv_known).enumerate() {
            if !d.is_finite() {
                return Err(FmuError::Argument(format!(
                    "{}: dvKnown[{j}] = {d} (for {}) is not finite",
                    f.name(),
                    name(vr)
                )));
            }
            if let Some(i) = info.states().position(|(s, _)| s.vr == vr) {
                dx[i] += d;
            } else if inputs.contains(&vr) {
                du.push((vr, d));
            } else {
                return Err(FmuError::Argument(format!(
                    "{}: vKnown_ref[{j}] = {vr} ({}) is neither a continuous state nor a Real input; allowed: {allowed_knowns}",
                    f.name(),
                    name(vr)
                )));
            }
        }
        let mut all = vec![0.0; n];
        model.directional_derivative(&dx, &du, &mut all);
        if let Some(i) = all.iter().position(|v| !v.is_finite()) {
            return Err(FmuError::Argument(format!(
                "{}: refused: the derivative of der({}) in this direction would not be finite",
                f.name(),
                info.states().nth(i).map_or("?", |(s, _)| s.name)
            )));
        }
        for (out, &i) in dv_unknown.iter_mut().zip(&rows) {
            *out = all[i];
        }
        Ok(())
    }
}
