//! The FMI 3.0 Model Exchange exports (FMI 3.0 §3.2), each a thin shell over the Model
//! Exchange methods of [`crate::instance::Instance`] (`instance/me.rs`), which FMI 2.0 uses
//! too. The counts are checked here, under the FMI 3.0 argument names.

use super::boundary::Component;
use super::layout::Role;
use super::types::*;
use super::{ok, with_instance};
use crate::fmi2::boundary::{slice, slice_mut, write_out};
use crate::instance::{Fmi3Function, FmuError, FmuResult};
use fmi3Status::fmi3OK;

/// Fails unless `n` (argument `argument` of `f`) is `expected`, the model's number of
/// `what`.
fn check_count(
    c: &Component,
    f: Fmi3Function,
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
            c.instance.info().identifier
        )))
    }
}

export! {
    /// `fmi3EnterContinuousTimeMode`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi3EnterContinuousTimeMode(c) |c, f| {
        c.instance.enter_continuous_time_mode().map(ok)
    }
}

export! {
    /// `fmi3UpdateDiscreteStates`: the models have no discrete states and no time events,
    /// and the vector field is continuous across the backlash boundaries, so every answer
    /// is false. The out-arguments are written on success only.
    ///
    /// # Safety
    /// The six out-pointers are NULL or valid for a write.
    fn fmi3UpdateDiscreteStates(
        c,
        discreteStatesNeedUpdate: *mut fmi3Boolean,
        terminateSimulation: *mut fmi3Boolean,
        nominalsOfContinuousStatesChanged: *mut fmi3Boolean,
        valuesOfContinuousStatesChanged: *mut fmi3Boolean,
        nextEventTimeDefined: *mut fmi3Boolean,
        nextEventTime: *mut fmi3Float64,
    ) |c, f| {
        let flags = [
            (discreteStatesNeedUpdate, "discreteStatesNeedUpdate"),
            (terminateSimulation, "terminateSimulation"),
            (nominalsOfContinuousStatesChanged, "nominalsOfContinuousStatesChanged"),
            (valuesOfContinuousStatesChanged, "valuesOfContinuousStatesChanged"),
            (nextEventTimeDefined, "nextEventTimeDefined"),
        ];
        for (p, argument) in flags {
            if p.is_null() {
                return Err(FmuError::Null { function: f.name(), argument });
            }
        }
        if nextEventTime.is_null() {
            return Err(FmuError::Null { function: f.name(), argument: "nextEventTime" });
        }
        let info = c.instance.new_discrete_states()?;
        let values = [
            info.new_discrete_states_needed,
            info.terminate_simulation,
            info.nominals_changed,
            info.values_changed,
            info.next_event_time.is_some(),
        ];
        // SAFETY: all six checked non-NULL; valid for writes per the standard.
        unsafe {
            for ((p, _), v) in flags.into_iter().zip(values) {
                p.write(boolean(v));
            }
            nextEventTime.write(info.next_event_time.unwrap_or(0.0));
        }
        Ok(fmi3OK)
    }
}

export! {
    /// `fmi3CompletedIntegratorStep`: never asks for an event or the end; the
    /// out-arguments are written on success only.
    ///
    /// # Safety
    /// `enterEventMode` and `terminateSimulation` are NULL or valid for a write.
    fn fmi3CompletedIntegratorStep(
        c,
        _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
        enterEventMode: *mut fmi3Boolean,
        terminateSimulation: *mut fmi3Boolean,
    ) |c, f| {
        for (p, argument) in [(enterEventMode, "enterEventMode"), (terminateSimulation, "terminateSimulation")] {
            if p.is_null() {
                return Err(FmuError::Null { function: f.name(), argument });
            }
        }
        let (event, terminate) = c.instance.completed_integrator_step()?;
        // SAFETY: both checked non-NULL; valid for writes per the standard.
        unsafe {
            enterEventMode.write(boolean(event));
            terminateSimulation.write(boolean(terminate));
        }
        Ok(fmi3OK)
    }
}

export! {
    /// `fmi3SetTime` `[s]`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi3SetTime(c, time: fmi3Float64) |c, f| {
        c.trace(|| format!("{}(time={time})", f.name()));
        c.instance.set_time(time).map(ok)
    }
}

export! {
    /// `fmi3SetContinuousStates`: all or nothing.
    ///
    /// # Safety
    /// `continuousStates` points to `nContinuousStates` values, or the count is 0.
    fn fmi3SetContinuousStates(
        c,
        continuousStates: *const fmi3Float64,
        nContinuousStates: usize,
    ) |c, f| {
        // SAFETY: the count of values per the standard; NULL handled by the helper.
        let x = unsafe { slice(continuousStates, nContinuousStates, f.name(), "continuousStates")? };
        c.trace(|| format!("{}(continuousStates={x:?})", f.name()));
        check_count(c, f, "nContinuousStates", x.len(), c.instance.state_count(), "continuous states")?;
        c.instance.set_continuous_states(x).map(ok)
    }
}

/// Declares a getter of a Model Exchange vector: `fmi3Name(c, argument, count)`, the count
/// checked against the model's, filled by one instance method on success only.
macro_rules! vector_getter {
    ($(#[$meta:meta])* fn $name:ident($arg:ident, $count:ident) => $method:ident, $expected:ident, $what:literal) => {
        export! {
            $(#[$meta])*
            ///
            /// # Safety
            #[doc = concat!("`", stringify!($arg), "` points to `", stringify!($count), "` writable values, or `", stringify!($count), "` is 0.")]
            fn $name(c, $arg: *mut fmi3Float64, $count: usize) |c, f| {
                // SAFETY: the count of writable values per the standard; NULL handled by
                // the helper.
                let out = unsafe { slice_mut($arg, $count, f.name(), stringify!($arg))? };
                check_count(c, f, stringify!($count), $count, c.instance.$expected(), $what)?;
                let mut values = vec![0.0; out.len()];
                c.instance.$method(&mut values)?;
                out.copy_from_slice(&values);
                Ok(fmi3OK)
            }
        }
    };
}

vector_getter! {
    /// `fmi3GetContinuousStateDerivatives` (each state's unit per second).
    fn fmi3GetContinuousStateDerivatives(derivatives, nContinuousStates) => derivatives, state_count, "continuous states"
}

vector_getter! {
    /// `fmi3GetEventIndicators`.
    fn fmi3GetEventIndicators(eventIndicators, nEventIndicators) => event_indicators, event_indicator_count, "event indicators"
}

vector_getter! {
    /// `fmi3GetContinuousStates`.
    fn fmi3GetContinuousStates(continuousStates, nContinuousStates) => continuous_states, state_count, "continuous states"
}

vector_getter! {
    /// `fmi3GetNominalsOfContinuousStates`.
    fn fmi3GetNominalsOfContinuousStates(nominals, nContinuousStates) => nominals, state_count, "continuous states"
}

export! {
    /// `fmi3GetNumberOfEventIndicators`.
    ///
    /// # Safety
    /// `nEventIndicators` is NULL or valid for a write.
    fn fmi3GetNumberOfEventIndicators(c, nEventIndicators: *mut usize) |c, f| {
        let n = c.instance.event_indicator_count();
        // SAFETY: per this function's contract; NULL checked by the helper.
        unsafe { write_out(nEventIndicators, n, f.name(), "nEventIndicators") }.map(ok)
    }
}

export! {
    /// `fmi3GetNumberOfContinuousStates`.
    ///
    /// # Safety
    /// `nContinuousStates` is NULL or valid for a write.
    fn fmi3GetNumberOfContinuousStates(c, nContinuousStates: *mut usize) |c, f| {
        let n = c.instance.state_count();
        // SAFETY: per this function's contract; NULL checked by the helper.
        unsafe { write_out(nContinuousStates, n, f.name(), "nContinuousStates") }.map(ok)
    }
}

/// The table rows behind the FMI 3.0 variables `vrs` (argument `argument` of `f`), element by
/// element: an array of n elements gives its n rows. Fails for an unknown value reference
/// and for `time` and the event indicators, which are no rows (neither states, their
/// derivatives nor inputs).
fn elements(c: &Component, f: Fmi3Function, vrs: &[u32], argument: &str) -> FmuResult<Vec<u32>> {
    let mut rows = Vec::with_capacity(vrs.len());
    for (j, &vr) in vrs.iter().enumerate() {
        let v = c.layout.get(vr).ok_or(FmuError::UnknownReference {
            function: f.name(),
            vr,
        })?;
        match v.role {
            Role::Table { first, count } => rows.extend((0..count as u32).map(|k| first + k)),
            Role::Time | Role::EventIndicator(_) => {
                return Err(FmuError::Argument(format!(
                    "{}: {argument}[{j}] = {vr} ({}) is neither a continuous state, the derivative of one nor a Float64 input",
                    f.name(),
                    v.name
                )))
            }
        }
    }
    Ok(rows)
}

export! {
    /// `fmi3GetDirectionalDerivative`: in Model Exchange the Jacobian of the state
    /// derivatives times `seed` (knowns: continuous states and Float64 inputs; unknowns:
    /// the `der(...)` variables), as `fmi2GetDirectionalDerivative`, which it shares. The
    /// counts `nSeed` and `nSensitivity` are of elements (an array counts each); the
    /// states, their derivatives and the inputs are scalars. Writes `sensitivity` on
    /// success only; not provided in Co-Simulation.
    ///
    /// # Safety
    /// `unknowns` points to `nUnknowns` value references, `knowns` to `nKnowns`, `seed` to
    /// `nSeed` values and `sensitivity` to `nSensitivity` writable values (or the counts
    /// are 0).
    fn fmi3GetDirectionalDerivative(
        c,
        unknowns: *const fmi3ValueReference,
        nUnknowns: usize,
        knowns: *const fmi3ValueReference,
        nKnowns: usize,
        seed: *const fmi3Float64,
        nSeed: usize,
        sensitivity: *mut fmi3Float64,
        nSensitivity: usize,
    ) |c, f| {
        c.instance.check_directional_derivative()?;
        // SAFETY: the counts of elements per the standard; NULL handled by the helpers.
        let (unknowns, knowns, seed, out) = unsafe {
            (
                slice(unknowns, nUnknowns, f.name(), "unknowns")?,
                slice(knowns, nKnowns, f.name(), "knowns")?,
                slice(seed, nSeed, f.name(), "seed")?,
                slice_mut(sensitivity, nSensitivity, f.name(), "sensitivity")?,
            )
        };
        c.trace(|| format!("{}(unknowns={unknowns:?}, knowns={knowns:?}, seed={seed:?})", f.name()));
        let rows = elements(c, f, unknowns, "unknowns")?;
        let columns = elements(c, f, knowns, "knowns")?;
        for (argument, n, what, expected) in [
            ("nSeed", seed.len(), "knowns", columns.len()),
            ("nSensitivity", out.len(), "unknowns", rows.len()),
        ] {
            if n != expected {
                return Err(FmuError::Argument(format!(
                    "{}: {argument} = {n}, but the {what} have {expected} elements; allowed: {expected}",
                    f.name()
                )));
            }
        }
        let mut values = vec![0.0; out.len()];
        c.instance.directional_derivative(&rows, &columns, seed, &mut values)?;
        out.copy_from_slice(&values);
        Ok(fmi3OK)
    }
}
