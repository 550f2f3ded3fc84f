//! The FMI 2.0 Model Exchange exports (FMI 2.0 §3.2.2): the ten functions of that interface,
//! each a thin shell over one method of [`crate::instance::Instance`] (its Model Exchange part
//! in `instance/me.rs`), declared through [`export!`] like every other export.

use super::boundary::{slice, slice_mut, with_component, Component};
use super::types::*;
use super::{ok, trace};
use crate::instance::{FmuError, Function};
use fmi2Status::fmi2OK;

/// `fmi2EventInfo`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct fmi2EventInfo {
    /// Another `fmi2NewDiscreteStates` is needed.
    pub newDiscreteStatesNeeded: fmi2Boolean,
    /// The FMU asks to end the simulation.
    pub terminateSimulation: fmi2Boolean,
    /// The nominals of the states changed.
    pub nominalsOfContinuousStatesChanged: fmi2Boolean,
    /// The values of the states changed.
    pub valuesOfContinuousStatesChanged: fmi2Boolean,
    /// `nextEventTime` is set.
    pub nextEventTimeDefined: fmi2Boolean,
    /// The next time event `[s]`.
    pub nextEventTime: fmi2Real,
}

fn boolean(b: bool) -> fmi2Boolean {
    if b {
        fmi2True
    } else {
        fmi2False
    }
}

export! {
    /// `fmi2EnterEventMode`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2EnterEventMode(c) trace |f| {
        f.name().into()
    } |c, f| {
        c.instance.enter_event_mode().map(ok)
    }
}

export! {
    /// `fmi2NewDiscreteStates`: writes `*eventInfo` on success only.
    ///
    /// # Safety
    /// `eventInfo` is NULL or valid for a write of an `fmi2EventInfo`.
    fn fmi2NewDiscreteStates(c, eventInfo: *mut fmi2EventInfo) trace |f| {
        f.name().into()
    } |c, f| {
        if eventInfo.is_null() {
            return Err(FmuError::Null {
                function: f.name(),
                argument: "eventInfo",
            });
        }
        let info = c.instance.new_discrete_states()?;
        let out = fmi2EventInfo {
            newDiscreteStatesNeeded: boolean(info.new_discrete_states_needed),
            terminateSimulation: boolean(info.terminate_simulation),
            nominalsOfContinuousStatesChanged: boolean(info.nominals_changed),
            valuesOfContinuousStatesChanged: boolean(info.values_changed),
            nextEventTimeDefined: boolean(info.next_event_time.is_some()),
            nextEventTime: info.next_event_time.unwrap_or(0.0),
        };
        // SAFETY: non-NULL and, per the standard, valid for a write of an fmi2EventInfo.
        unsafe { eventInfo.write(out) };
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2EnterContinuousTimeMode`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2EnterContinuousTimeMode(c) trace |f| {
        f.name().into()
    } |c, f| {
        c.instance.enter_continuous_time_mode().map(ok)
    }
}

export! {
    /// `fmi2CompletedIntegratorStep`: writes both out-arguments on success only.
    ///
    /// # Safety
    /// `enterEventMode` and `terminateSimulation` are NULL or valid for a write.
    fn fmi2CompletedIntegratorStep(
        c,
        _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
        enterEventMode: *mut fmi2Boolean,
        terminateSimulation: *mut fmi2Boolean,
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
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2SetTime`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2SetTime(c, time: fmi2Real) trace |f| {
        format!("{}(time={time})", f.name())
    } |c, f| {
        c.instance.set_time(time).map(ok)
    }
}

export! {
    /// `fmi2SetContinuousStates`: all or nothing.
    ///
    /// # Safety
    /// `x` points to `nx` values, or `nx` is 0.
    fn fmi2SetContinuousStates(c, x: *const fmi2Real, nx: usize) |c, f| {
        // SAFETY: nx values per the standard; NULL handled by the helper.
        let values = unsafe { slice(x, nx, f.name(), "x")? };
        trace(c, || format!("{}(x={values:?})", f.name()));
        c.instance.set_continuous_states(values).map(ok)
    }
}

/// Declares a getter of a Model Exchange vector: `fmi2Name(c, argument: *mut fmi2Real, count)`
/// filled by one [`crate::instance::Instance`] method on success only.
macro_rules! vector_getter {
    ($(#[$meta:meta])* fn $name:ident($arg:ident, $count:ident) => $method:ident) => {
        export! {
            $(#[$meta])*
            ///
            /// # Safety
            #[doc = concat!("`", stringify!($arg), "` points to `", stringify!($count), "` writable values, or `", stringify!($count), "` is 0.")]
            fn $name(c, $arg: *mut fmi2Real, $count: usize) |c, f| {
                // SAFETY: the count of writable values per the standard; NULL handled by
                // the helper.
                let out = unsafe { slice_mut($arg, $count, f.name(), stringify!($arg))? };
                let mut values = vec![0.0; out.len()];
                c.instance.$method(&mut values)?;
                out.copy_from_slice(&values);
                Ok(fmi2OK)
            }
        }
    };
}

vector_getter! {
    /// `fmi2GetDerivatives` (each state's unit per second).
    fn fmi2GetDerivatives(derivatives, nx) => derivatives
}

vector_getter! {
    /// `fmi2GetEventIndicators`.
    fn fmi2GetEventIndicators(eventIndicators, ni) => event_indicators
}

vector_getter! {
    /// `fmi2GetContinuousStates`.
    fn fmi2GetContinuousStates(x, nx) => continuous_states
}

vector_getter! {
    /// `fmi2GetNominalsOfContinuousStates`.
    fn fmi2GetNominalsOfContinuousStates(x_nominal, nx) => nominals
}
