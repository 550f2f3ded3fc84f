//! Model Exchange: what a model offers an importer that integrates it with its own solver.
//!
//! The importer owns the continuous state vector and the time; the model evaluates its
//! derivatives and event indicators at any state it is given. For the gear models the state
//! vector is the engine's (dimensionless, τ = ωₙ t), with the mesh phase not wrapped (the
//! importer integrates it), and the derivatives are with respect to the FMU's own time.
//!
//! Interface-neutral: [`crate::instance`] drives it through the FMI 2.0 Model Exchange state
//! machine, and an FMI 3.0 layer can drive the same trait. The variables that are states
//! and derivatives are rows of each model's table ([`crate::variables::Variable::derivative_of`]);
//! the counts here follow from the table and from [`crate::variables::ModelInfo::event_indicators`].
#![forbid(unsafe_code)]

/// The Model Exchange side of a slave. Slices passed in have the length of the model's state
/// vector or of its event indicators (the instance checks the counts first).
pub trait ModelExchange {
    /// Switches the slave to Model Exchange (after instantiation and after every reset):
    /// from then on the importer integrates, nothing steps, and the settings that need the
    /// FMU's own integrator are refused (see [`ModelExchange::check_model_exchange`]).
    fn enter_model_exchange(&mut self);
    /// Whether [`ModelExchange::enter_model_exchange`] was called (saved with the state).
    fn is_model_exchange(&self) -> bool;
    /// Takes the time the importer reports (`fmi2SetTime`) `[s]`. By default nothing: an
    /// autonomous model (the gear models carry their mesh phase as a state) ignores it; a
    /// model whose field depends on time (the Motor's set-point ramp) keeps it.
    fn set_time(&mut self, _time: f64) {}
    /// The continuous states, in the order of the state vector.
    fn continuous_states(&self, x: &mut [f64]);
    /// Checks, without changing anything, that the model can take the state `x`: every
    /// entry finite and every output computed from it finite; says which one is not.
    fn check_continuous_states(&self, x: &[f64]) -> Result<(), String>;
    /// Takes the state `x` (already checked).
    fn set_continuous_states(&mut self, x: &[f64]);
    /// The time derivatives of the states `[1/s]` (of each state's unit per second).
    fn derivatives(&self, dx: &mut [f64]);
    /// The event indicators: each changes sign exactly where the vector field changes
    /// its expression (a backlash boundary).
    fn event_indicators(&self, z: &mut [f64]);
    /// The nominal magnitude of each state (for the importer's error control).
    fn nominals(&self, x: &mut [f64]);
    /// The directional derivative of the state derivatives (the Jacobian times a
    /// direction, as `fmi2GetDirectionalDerivative` with the `der(...)` rows as unknowns):
    /// `out = (∂ẋ/∂x) dx + Σⱼ (∂ẋ/∂uⱼ) duⱼ` at the current state and inputs, one entry per
    /// state in the order of the state vector `[1/s per unit of the known]`. `dx` is a
    /// direction in the state vector; `du` pairs the value reference of a Real input (one
    /// of [`ModelExchange::jacobian_inputs`], checked by the caller) with its direction.
    /// Where the field is not differentiable (a backlash boundary) the model returns a
    /// documented one-sided value.
    fn directional_derivative(&self, dx: &[f64], du: &[(u32, f64)], out: &mut [f64]);
    /// The value references of the Real inputs that are knowns of
    /// [`ModelExchange::directional_derivative`] besides the states (empty when none).
    fn jacobian_inputs(&self) -> &'static [u32];
    /// Fails, naming the setting, when the current settings need the FMU's own integrator
    /// (companions integrated with the state, the Poincaré recorder, ensembles).
    fn check_model_exchange(&self) -> Result<(), String>;
}

/// Fails, naming the setting, unless the shared numerics leave the integration to the
/// importer: no Lyapunov companion, no fundamental matrix (`monodromy`), no integrals companion (named `integrals_name` in the
/// model, if it has one), no Poincaré recorder. The step settings (`steps_per_period`,
/// `adaptive`, `tolerance`, `locate_contacts`) concern the FMU's own stepper and are
/// ignored in Model Exchange.
pub fn check_numerics(
    numerics: &crate::engine::Numerics,
    integrals_name: Option<&str>,
) -> Result<(), String> {
    if numerics.lyapunov != 0 {
        return Err(format!(
            "lyapunov = {}: the Lyapunov estimate integrates a perturbation with the FMU's own stepper, which Model Exchange does not run; allowed in Model Exchange: 0 (use Co-Simulation for lambda1)",
            numerics.lyapunov
        ));
    }
    if numerics.integrals {
        return Err(format!(
            "{} = true: the energy integrals are integrated with the state by the FMU's own stepper, which Model Exchange does not run; allowed in Model Exchange: false (use Co-Simulation)",
            integrals_name.unwrap_or("energy_balance")
        ));
    }
    if numerics.monodromy {
        return Err("monodromy = true: the fundamental matrix is integrated with the state by the FMU's own stepper, which Model Exchange does not run; allowed in Model Exchange: false (use Co-Simulation; the importer can use fmi2GetDirectionalDerivative)".into());
    }
    if numerics.record {
        return Err("record_poincare = true: the recorder samples inside fmi2DoStep, which Model Exchange does not have; allowed in Model Exchange: false (sample the outputs at t = k mesh_period instead)".into());
    }
    Ok(())
}

/// Whether a set of `vr` to `value` would switch on something [`check_numerics`] refuses:
/// the message for it, naming the variable and what Model Exchange allows.
pub fn check_numerics_set(
    numerics: &crate::engine::Numerics,
    integrals_name: Option<&str>,
    name: &str,
    value: f64,
) -> Result<(), String> {
    let mut n = *numerics;
    match name {
        "lyapunov" => n.lyapunov = value as i32,
        "record_poincare" => n.record = value != 0.0,
        "monodromy" => n.monodromy = value != 0.0,
        _ if Some(name) == integrals_name => n.integrals = value != 0.0,
        _ => return Ok(()),
    }
    check_numerics(&n, integrals_name)
}
