//! The FMI 3.0 C ABI, exported by the same library as [`crate::fmi2`]: Co-Simulation and
//! Model Exchange (the Model Exchange functions in [`me`], the functions this FMU does not
//! provide in [`refused`]). The `fmi3*` names do not clash with the `fmi2*` ones, so one
//! binary serves both standards; an FMU's `modelDescription.xml` says which one it is.
//!
//! Like [`crate::fmi2`], every export is a thin shell declared through [`export!`]: the C
//! arguments become Rust values through the NULL-safe helpers of
//! [`crate::fmi2::boundary`], and one safe method of [`crate::instance::Instance`] runs
//! inside [`boundary::with_instance`], which catches panics, makes the FMI 3.0 state check
//! of [`crate::instance::Fmi3Function`] and logs and maps errors in one place. The variables
//! are those of [`layout::Layout`]: the FMI 2.0 rows, with each family of numbered rows one
//! array, whose values a get or set moves in row-major order (`nValues` counts them all).
#![allow(non_snake_case, clippy::missing_safety_doc)]

pub mod boundary;
pub mod layout;
pub mod names;
pub mod types;

use crate::fmi2::boundary::{slice, slice_mut, text, write_out, Category};
use crate::fmi2::{saved_state, store_state};
use crate::instance::{Fmi3Function, FmuError, FmuResult, FmuType, Instance};
use crate::variables::VarType;
use boundary::{with_instance, Component, Logger};
use layout::{type_name, Fmi3Variable, Layout, Role};
use std::ffi::{c_char, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};
use types::*;

use fmi3Status::{fmi3OK, fmi3Warning};

fn ok<T>(_: T) -> fmi3Status {
    fmi3OK
}

/// Declares an export on an instance:
///
/// ```text
/// export! {
///     /// docs
///     fn fmi3Name(c, arg: type, ...) |c, f| { body }
/// }
/// ```
///
/// `f` is the [`Fmi3Function`] named by `fmi3Name` (a name without a row does not compile);
/// the body runs inside [`with_instance`] after the state check of `f`.
macro_rules! export {
    (
        $(#[$meta:meta])*
        fn $name:ident($c:ident $(, $arg:ident: $ty:ty)* $(,)?)
        |$comp:ident, $f:ident| $body:block
    ) => {
        $(#[$meta])*
        #[no_mangle]
        pub unsafe extern "C" fn $name($c: fmi3Instance $(, $arg: $ty)*) -> fmi3Status {
            const FUNCTION: Fmi3Function = Fmi3Function::named(stringify!($name));
            with_instance($c, FUNCTION, |$comp| {
                let $f = FUNCTION;
                let _ = $f;
                $body
            })
        }
    };
}

pub mod me;
pub mod refused;

// ---------------------------------------------------------------------------------------
// Inquiry, creation, destruction
// ---------------------------------------------------------------------------------------

/// `fmi3GetVersion`.
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// Which instantiation function was called, and with which interface options.
struct Instantiation {
    /// Its C name.
    function: &'static str,
    /// The interface.
    fmu_type: FmuType,
    /// `eventModeUsed` (Co-Simulation).
    event_mode_used: bool,
}

/// Creates the instance of `fmi3InstantiateCoSimulation` or `fmi3InstantiateModelExchange`
/// (`function`), or logs why not and returns NULL.
///
/// # Safety
/// The strings are NULL or NUL-terminated; `logMessage` is NULL or callable with
/// `environment` while the instance lives.
unsafe fn instantiate(
    what: Instantiation,
    instance_name: fmi3String,
    token: fmi3String,
    logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let Instantiation {
        function,
        fmu_type,
        event_mode_used,
    } = what;
    let created = catch_unwind(AssertUnwindSafe(|| {
        let logger = Logger::new(log_message, environment, logging_on != fmi3False);
        let refuse = |message: String| {
            logger.log(fmi3Status::fmi3Error, Category::StatusError, &message);
            std::ptr::null_mut()
        };
        // SAFETY: NULL or NUL-terminated strings per the standard; checked by `text`.
        let name = match unsafe { text(instance_name, function, "instanceName") } {
            Ok(name) => name,
            Err(e) => return refuse(e.to_string()),
        };
        // SAFETY: as above.
        let token = match unsafe { text(token, function, "instantiationToken") } {
            Ok(token) => token,
            Err(e) => return refuse(e.to_string()),
        };
        let Some(model) = crate::models::by_guid(token) else {
            let known: Vec<String> = crate::models::MODELS
                .iter()
                .map(|m| format!("{} {}", m.info.identifier, m.info.guid()))
                .collect();
            return refuse(format!(
                "{function}: instantiationToken {token} does not match this binary (it provides {})",
                known.join(", ")
            ));
        };
        if fmu_type == FmuType::ModelExchange && !model.info.provides_model_exchange() {
            return refuse(format!(
                "{function}: {} provides Co-Simulation only (its modelDescription.xml has no <ModelExchange>)",
                model.info.identifier
            ));
        }
        if event_mode_used {
            return refuse(format!(
                "{function}: eventModeUsed = true, but {} has no Event Mode in Co-Simulation (hasEventMode = false); instantiate with eventModeUsed = false",
                model.info.identifier
            ));
        }
        match Instance::new(name, fmu_type, token) {
            Ok(instance) => {
                let layout = Layout::of(instance.info());
                let c = Box::new(Component {
                    instance,
                    logger,
                    layout,
                });
                c.trace(|| format!("{function}(instanceName={name:?}, loggingOn={logging_on})"));
                Box::into_raw(c).cast::<c_void>()
            }
            Err(e) => refuse(e.to_string().replace("fmi2Instantiate", function)),
        }
    }));
    created.unwrap_or(std::ptr::null_mut())
}

/// `fmi3InstantiateCoSimulation`. Returns NULL (after logging the reason, when a logger is
/// given) for a NULL or empty name, an instantiation token this binary does not provide, or
/// `eventModeUsed` (this FMU has no Event Mode in Co-Simulation). `earlyReturnAllowed` and
/// the required intermediate variables are accepted and unused: the FMU never returns
/// early and never calls `intermediateUpdate`.
///
/// # Safety
/// Pointer arguments are NULL or valid per the FMI 3.0 standard.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    eventModeUsed: fmi3Boolean,
    _earlyReturnAllowed: fmi3Boolean,
    _requiredIntermediateVariables: *const fmi3ValueReference,
    _nRequiredIntermediateVariables: usize,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _intermediateUpdate: fmi3UnusedCallback,
) -> fmi3Instance {
    // SAFETY: the arguments as the standard defines them; see `instantiate`.
    unsafe {
        instantiate(
            Instantiation {
                function: "fmi3InstantiateCoSimulation",
                fmu_type: FmuType::CoSimulation,
                event_mode_used: eventModeUsed != fmi3False,
            },
            instanceName,
            instantiationToken,
            loggingOn,
            instanceEnvironment,
            logMessage,
        )
    }
}

/// `fmi3InstantiateModelExchange`: as [`fmi3InstantiateCoSimulation`], for a model with
/// continuous states.
///
/// # Safety
/// Pointer arguments are NULL or valid per the FMI 3.0 standard.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
) -> fmi3Instance {
    // SAFETY: the arguments as the standard defines them; see `instantiate`.
    unsafe {
        instantiate(
            Instantiation {
                function: "fmi3InstantiateModelExchange",
                fmu_type: FmuType::ModelExchange,
                event_mode_used: false,
            },
            instanceName,
            instantiationToken,
            loggingOn,
            instanceEnvironment,
            logMessage,
        )
    }
}

/// `fmi3InstantiateScheduledExecution`: not provided; logs why and returns NULL.
///
/// # Safety
/// Pointer arguments are NULL or valid per the FMI 3.0 standard.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instanceName: fmi3String,
    _instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    _loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _clockUpdate: fmi3UnusedCallback,
    _lockPreemption: fmi3UnusedCallback,
    _unlockPreemption: fmi3UnusedCallback,
) -> fmi3Instance {
    let _ = catch_unwind(|| {
        Logger::new(logMessage, instanceEnvironment, false).log(
            fmi3Status::fmi3Error,
            Category::StatusError,
            "fmi3InstantiateScheduledExecution: this FMU provides Co-Simulation and Model Exchange, not Scheduled Execution (its modelDescription.xml has no <ScheduledExecution>)",
        );
    });
    std::ptr::null_mut()
}

/// `fmi3FreeInstance`: allowed in every state, so no state check.
///
/// # Safety
/// `c` is NULL or an instance from `fmi3Instantiate*` not yet freed; it is invalid after.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
    if c.is_null() {
        return;
    }
    // SAFETY: per the FMI contract `c` came from Box::into_raw in `instantiate` and is
    // freed exactly once, here.
    let component = unsafe { Box::from_raw(c.cast::<Component>()) };
    component.trace(|| Fmi3Function::FreeInstance.name().into());
    let _ = catch_unwind(AssertUnwindSafe(move || drop(component)));
}

export! {
    /// `fmi3SetDebugLogging`: `nCategories = 0` switches all categories.
    ///
    /// # Safety
    /// `categories` points to `nCategories` C strings, or `nCategories` is 0.
    fn fmi3SetDebugLogging(
        c,
        loggingOn: fmi3Boolean,
        nCategories: usize,
        categories: *const fmi3String,
    ) |c, f| {
        // SAFETY: nCategories valid pointers or a count of 0, per the standard.
        let names = unsafe { slice(categories, nCategories, f.name(), "categories") }?;
        let mut chosen = Vec::with_capacity(names.len());
        for &p in names {
            // SAFETY: each entry is a NUL-terminated string per the standard.
            let name = unsafe { text(p, f.name(), "categories[i]") }?;
            let cat = Category::ALL
                .into_iter()
                .find(|k| k.name() == name)
                .ok_or_else(|| {
                    let all: Vec<_> = Category::ALL.iter().map(|k| k.name()).collect();
                    FmuError::Argument(format!(
                        "{}: unknown log category {name:?}; allowed {}",
                        f.name(),
                        all.join(", ")
                    ))
                })?;
            chosen.push(cat);
        }
        c.logger.set(
            loggingOn != fmi3False,
            if nCategories == 0 { None } else { Some(&chosen) },
        );
        Ok(fmi3OK)
    }
}

// ---------------------------------------------------------------------------------------
// Initialisation, events, termination, reset
// ---------------------------------------------------------------------------------------

export! {
    /// `fmi3EnterInitializationMode`: the experiment's start and stop time (what FMI 2.0
    /// sets with `fmi2SetupExperiment`); the tolerance is the importer's (the FMU's own
    /// stepper has the parameter `tolerance`).
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi3EnterInitializationMode(
        c,
        _toleranceDefined: fmi3Boolean,
        _tolerance: fmi3Float64,
        startTime: fmi3Float64,
        stopTimeDefined: fmi3Boolean,
        stopTime: fmi3Float64,
    ) |c, f| {
        c.trace(|| format!("{}(startTime={startTime}, stopTimeDefined={stopTimeDefined}, stopTime={stopTime})", f.name()));
        let stop = (stopTimeDefined != fmi3False).then_some(stopTime);
        c.instance.enter_initialization_mode_fmi3(startTime, stop).map(ok)
    }
}

export! {
    /// `fmi3ExitInitializationMode`: to Step Mode (Co-Simulation) or Event Mode (Model
    /// Exchange).
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi3ExitInitializationMode(c) |c, f| {
        c.instance.exit_initialization_mode()?;
        c.logger.log(
            fmi3OK,
            Category::Events,
            &format!("initialized at t = {} s", c.instance.time()),
        );
        Ok(fmi3OK)
    }
}

export! {
    /// `fmi3EnterEventMode`: from Continuous-Time Mode (Model Exchange).
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi3EnterEventMode(c) |c, f| {
        c.instance.enter_event_mode().map(ok)
    }
}

export! {
    /// `fmi3Terminate`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi3Terminate(c) |c, f| {
        c.instance.terminate().map(ok)
    }
}

export! {
    /// `fmi3Reset`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi3Reset(c) |c, f| {
        c.instance.reset()?;
        c.logger.log(fmi3OK, Category::Events, "reset to the start values");
        Ok(fmi3OK)
    }
}

// ---------------------------------------------------------------------------------------
// Getting and setting variable values
// ---------------------------------------------------------------------------------------

/// The variables of `vrs`, each checked to exist and to be of `ty`, and the number of
/// values they move, which must be `n_values`.
fn resolve<'a>(
    layout: &'a Layout,
    f: Fmi3Function,
    vrs: &[u32],
    ty: VarType,
    n_values: usize,
) -> FmuResult<Vec<&'a Fmi3Variable>> {
    let mut out = Vec::with_capacity(vrs.len());
    for &vr in vrs {
        let v = layout.get(vr).ok_or(FmuError::UnknownReference {
            function: f.name(),
            vr,
        })?;
        if v.ty() != ty {
            return Err(FmuError::Argument(format!(
                "{}: variable {} (value reference {vr}) is {}, not {}",
                f.name(),
                v.name,
                v.type_name(),
                type_name(ty)
            )));
        }
        out.push(v);
    }
    let total: usize = out.iter().map(|v| v.len()).sum();
    if total != n_values {
        let arrays: Vec<String> = out
            .iter()
            .filter(|v| !v.dims.is_empty())
            .map(|v| format!("{} has {}", v.name, v.len()))
            .collect();
        return Err(FmuError::Argument(format!(
            "{}: nValues = {n_values}, but the {} value references have {total} values{}; allowed: {total}",
            f.name(),
            vrs.len(),
            if arrays.is_empty() {
                String::new()
            } else {
                format!(" ({})", arrays.join(", "))
            }
        )));
    }
    Ok(out)
}

/// The table value references of `variables`, flattened; refuses `time` and the event
/// indicators, which only the FMU computes.
fn table_references(f: Fmi3Function, variables: &[&Fmi3Variable]) -> FmuResult<Vec<u32>> {
    let mut vrs = Vec::new();
    for v in variables {
        match v.role {
            Role::Table { first, count } => vrs.extend(first..first + count as u32),
            Role::Time => {
                return Err(FmuError::Argument(format!(
                    "{}: time (value reference {}) cannot be set: it is the independent variable (fmi3EnterInitializationMode, fmi3DoStep and fmi3SetTime set it)",
                    f.name(),
                    v.vr
                )))
            }
            Role::EventIndicator(_) => {
                return Err(FmuError::Argument(format!(
                    "{}: {} (value reference {}) cannot be set: it is an event indicator, computed by the FMU",
                    f.name(),
                    v.name,
                    v.vr
                )))
            }
        }
    }
    Ok(vrs)
}

/// Reads `variables` into `out` (which has room for all their values): the table rows
/// through the instance, `time` and the event indicators directly.
fn read_values<T: Copy + Default>(
    c: &Component,
    variables: &[&Fmi3Variable],
    out: &mut [T],
    read_rows: impl Fn(&Instance, &[u32], &mut [T]) -> FmuResult<()>,
    real: impl Fn(f64) -> T,
) -> FmuResult<()> {
    let mut values = vec![T::default(); out.len()];
    let mut indicators: Option<Vec<f64>> = None;
    let mut at = 0;
    for v in variables {
        let n = v.len();
        match v.role {
            Role::Table { first, count } => {
                let vrs: Vec<u32> = (first..first + count as u32).collect();
                read_rows(&c.instance, &vrs, &mut values[at..at + n])?;
            }
            Role::Time => values[at] = real(c.instance.time()),
            Role::EventIndicator(i) => {
                if indicators.is_none() {
                    let mut z = vec![0.0; c.instance.event_indicator_count()];
                    c.instance.event_indicators(&mut z)?;
                    indicators = Some(z);
                }
                let z = indicators.as_deref().unwrap_or(&[]);
                values[at] = real(z.get(i).copied().unwrap_or(f64::NAN));
            }
        }
        at += n;
    }
    out.copy_from_slice(&values);
    Ok(())
}

export! {
    /// `fmi3GetFloat64`: an array moves all its elements, row-major.
    ///
    /// # Safety
    /// `valueReferences` points to `nValueReferences` elements and `values` to `nValues`,
    /// or the counts are 0.
    fn fmi3GetFloat64(
        c,
        valueReferences: *const fmi3ValueReference,
        nValueReferences: usize,
        values: *mut fmi3Float64,
        nValues: usize,
    ) |c, f| {
        // SAFETY: the counts of elements per the standard; NULL handled by the helpers.
        let (vrs, out) = unsafe {
            (
                slice(valueReferences, nValueReferences, f.name(), "valueReferences")?,
                slice_mut(values, nValues, f.name(), "values")?,
            )
        };
        let vars = resolve(&c.layout, f, vrs, VarType::Real, nValues)?;
        read_values(c, &vars, out, |i, v, o| i.get_real(v, o), |x| x).map(ok)
    }
}

export! {
    /// `fmi3GetInt32`.
    ///
    /// # Safety
    /// As for `fmi3GetFloat64`.
    fn fmi3GetInt32(
        c,
        valueReferences: *const fmi3ValueReference,
        nValueReferences: usize,
        values: *mut fmi3Int32,
        nValues: usize,
    ) |c, f| {
        // SAFETY: the counts of elements per the standard; NULL handled by the helpers.
        let (vrs, out) = unsafe {
            (
                slice(valueReferences, nValueReferences, f.name(), "valueReferences")?,
                slice_mut(values, nValues, f.name(), "values")?,
            )
        };
        let vars = resolve(&c.layout, f, vrs, VarType::Integer, nValues)?;
        read_values(c, &vars, out, |i, v, o| i.get_integer(v, o), |_| 0).map(ok)
    }
}

export! {
    /// `fmi3GetBoolean`: writes 0 or 1 into each `bool`.
    ///
    /// # Safety
    /// As for `fmi3GetFloat64`.
    fn fmi3GetBoolean(
        c,
        valueReferences: *const fmi3ValueReference,
        nValueReferences: usize,
        values: *mut fmi3Boolean,
        nValues: usize,
    ) |c, f| {
        // SAFETY: the counts of elements per the standard; NULL handled by the helpers.
        let (vrs, out) = unsafe {
            (
                slice(valueReferences, nValueReferences, f.name(), "valueReferences")?,
                slice_mut(values, nValues, f.name(), "values")?,
            )
        };
        let vars = resolve(&c.layout, f, vrs, VarType::Boolean, nValues)?;
        let mut read = vec![false; nValues];
        read_values(c, &vars, &mut read, |i, v, o| i.get_boolean(v, o), |_| false)?;
        for (o, b) in out.iter_mut().zip(read) {
            *o = boolean(b);
        }
        Ok(fmi3OK)
    }
}

export! {
    /// `fmi3SetFloat64`: all values are checked before any is set.
    ///
    /// # Safety
    /// `valueReferences` points to `nValueReferences` elements and `values` to `nValues`,
    /// or the counts are 0.
    fn fmi3SetFloat64(
        c,
        valueReferences: *const fmi3ValueReference,
        nValueReferences: usize,
        values: *const fmi3Float64,
        nValues: usize,
    ) |c, f| {
        // SAFETY: the counts of elements per the standard; NULL handled by the helpers.
        let (vrs, values) = unsafe {
            (
                slice(valueReferences, nValueReferences, f.name(), "valueReferences")?,
                slice(values, nValues, f.name(), "values")?,
            )
        };
        c.trace(|| format!("{}(valueReferences={vrs:?}, values={values:?})", f.name()));
        let vars = resolve(&c.layout, f, vrs, VarType::Real, nValues)?;
        let rows = table_references(f, &vars)?;
        c.instance.set_real(&rows, values).map(ok)
    }
}

export! {
    /// `fmi3SetInt32`.
    ///
    /// # Safety
    /// As for `fmi3SetFloat64`.
    fn fmi3SetInt32(
        c,
        valueReferences: *const fmi3ValueReference,
        nValueReferences: usize,
        values: *const fmi3Int32,
        nValues: usize,
    ) |c, f| {
        // SAFETY: the counts of elements per the standard; NULL handled by the helpers.
        let (vrs, values) = unsafe {
            (
                slice(valueReferences, nValueReferences, f.name(), "valueReferences")?,
                slice(values, nValues, f.name(), "values")?,
            )
        };
        c.trace(|| format!("{}(valueReferences={vrs:?}, values={values:?})", f.name()));
        let vars = resolve(&c.layout, f, vrs, VarType::Integer, nValues)?;
        let rows = table_references(f, &vars)?;
        c.instance.set_integer(&rows, values).map(ok)
    }
}

export! {
    /// `fmi3SetBoolean`: any non-zero byte is true.
    ///
    /// # Safety
    /// As for `fmi3SetFloat64`.
    fn fmi3SetBoolean(
        c,
        valueReferences: *const fmi3ValueReference,
        nValueReferences: usize,
        values: *const fmi3Boolean,
        nValues: usize,
    ) |c, f| {
        // SAFETY: the counts of elements per the standard; NULL handled by the helpers.
        let (vrs, values) = unsafe {
            (
                slice(valueReferences, nValueReferences, f.name(), "valueReferences")?,
                slice(values, nValues, f.name(), "values")?,
            )
        };
        let values: Vec<bool> = values.iter().map(|&b| b != fmi3False).collect();
        c.trace(|| format!("{}(valueReferences={vrs:?}, values={values:?})", f.name()));
        let vars = resolve(&c.layout, f, vrs, VarType::Boolean, nValues)?;
        let rows = table_references(f, &vars)?;
        c.instance.set_boolean(&rows, &values).map(ok)
    }
}

// ---------------------------------------------------------------------------------------
// FMU state: get, set, free, serialise
// ---------------------------------------------------------------------------------------

export! {
    /// `fmi3GetFMUState`: the same saved state as FMI 2.0's.
    ///
    /// # Safety
    /// `FMUState` is valid for reads and writes; `*FMUState` is NULL or a live handle.
    fn fmi3GetFMUState(c, FMUState: *mut fmi3FMUState) |c, f| {
        if FMUState.is_null() {
            return Err(FmuError::Null { function: f.name(), argument: "FMUState" });
        }
        let saved = c.instance.save()?;
        // SAFETY: checked non-NULL; contents per this function's contract.
        unsafe { store_state(FMUState, saved) };
        Ok(fmi3OK)
    }
}

export! {
    /// `fmi3SetFMUState`.
    ///
    /// # Safety
    /// `FMUState` is a live handle from this library.
    fn fmi3SetFMUState(c, FMUState: fmi3FMUState) |c, f| {
        // SAFETY: per this function's contract.
        let saved = unsafe { saved_state(FMUState, f.name())? };
        c.instance.restore(saved)?;
        c.logger.log(
            fmi3OK,
            Category::Events,
            &format!("FMU state restored at t = {} s", c.instance.time()),
        );
        Ok(fmi3OK)
    }
}

export! {
    /// `fmi3FreeFMUState`: frees `*FMUState` and sets it to NULL; NULL is a no-op.
    ///
    /// # Safety
    /// `FMUState` is valid for reads and writes; `*FMUState` is NULL or a live handle.
    fn fmi3FreeFMUState(c, FMUState: *mut fmi3FMUState) |_c, f| {
        if FMUState.is_null() {
            return Err(FmuError::Null { function: f.name(), argument: "FMUState" });
        }
        // SAFETY: checked non-NULL and valid per the contract.
        let handle = unsafe { *FMUState };
        if !handle.is_null() {
            // SAFETY: a live handle from Box::into_raw in `store_state`, freed once here.
            drop(unsafe { Box::from_raw(handle.cast::<crate::instance::SavedState>()) });
            // SAFETY: as above.
            unsafe { *FMUState = std::ptr::null_mut() };
        }
        Ok(fmi3OK)
    }
}

export! {
    /// `fmi3SerializedFMUStateSize`.
    ///
    /// # Safety
    /// `FMUState` is a live handle; `size` is valid for a write.
    fn fmi3SerializedFMUStateSize(c, FMUState: fmi3FMUState, size: *mut usize) |_c, f| {
        // SAFETY: per this function's contract.
        let saved = unsafe { saved_state(FMUState, f.name())? };
        // SAFETY: per this function's contract; NULL checked by the helper.
        unsafe { write_out(size, saved.bytes().len(), f.name(), "size") }.map(ok)
    }
}

export! {
    /// `fmi3SerializeFMUState`: `size` must be at least the serialized size.
    ///
    /// # Safety
    /// `FMUState` is a live handle; `serializedState` has room for `size` bytes.
    fn fmi3SerializeFMUState(
        c,
        FMUState: fmi3FMUState,
        serializedState: *mut fmi3Byte,
        size: usize,
    ) |_c, f| {
        // SAFETY: per this function's contract.
        let saved = unsafe { saved_state(FMUState, f.name())? };
        let bytes = saved.bytes();
        if size < bytes.len() {
            return Err(FmuError::Argument(format!(
                "{}: size = {size} bytes is smaller than the state ({} bytes, from fmi3SerializedFMUStateSize)",
                f.name(),
                bytes.len(),
            )));
        }
        // SAFETY: room for `size` >= len bytes per the contract; NULL checked by the helper.
        let out = unsafe { slice_mut(serializedState, bytes.len(), f.name(), "serializedState")? };
        out.copy_from_slice(bytes);
        Ok(fmi3OK)
    }
}

export! {
    /// `fmi3DeserializeFMUState`: checks magic, version, model, length and checksum.
    ///
    /// # Safety
    /// `serializedState` holds `size` bytes; `FMUState` is valid for reads and writes.
    fn fmi3DeserializeFMUState(
        c,
        serializedState: *const fmi3Byte,
        size: usize,
        FMUState: *mut fmi3FMUState,
    ) |c, f| {
        // SAFETY: `size` readable bytes per the contract; NULL checked by the helper.
        let bytes = unsafe { slice(serializedState, size, f.name(), "serializedState")? };
        if FMUState.is_null() {
            return Err(FmuError::Null { function: f.name(), argument: "FMUState" });
        }
        let saved = c.instance.deserialize(bytes)?;
        // SAFETY: checked non-NULL; contents per this function's contract.
        unsafe { store_state(FMUState, saved) };
        Ok(fmi3OK)
    }
}

// ---------------------------------------------------------------------------------------
// Co-Simulation
// ---------------------------------------------------------------------------------------

export! {
    /// `fmi3DoStep`: synchronous; lands exactly on `currentCommunicationPoint +
    /// communicationStepSize`, never asks for event handling, never ends the simulation,
    /// never returns early. The out-arguments are written on success only.
    ///
    /// # Safety
    /// The four out-pointers are NULL or valid for a write.
    fn fmi3DoStep(
        c,
        currentCommunicationPoint: fmi3Float64,
        communicationStepSize: fmi3Float64,
        _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
        eventHandlingNeeded: *mut fmi3Boolean,
        terminateSimulation: *mut fmi3Boolean,
        earlyReturn: *mut fmi3Boolean,
        lastSuccessfulTime: *mut fmi3Float64,
    ) |c, f| {
        c.trace(|| format!("{}(currentCommunicationPoint={currentCommunicationPoint}, communicationStepSize={communicationStepSize})", f.name()));
        for (p, argument) in [
            (eventHandlingNeeded, "eventHandlingNeeded"),
            (terminateSimulation, "terminateSimulation"),
            (earlyReturn, "earlyReturn"),
        ] {
            if p.is_null() {
                return Err(FmuError::Null { function: f.name(), argument });
            }
        }
        if lastSuccessfulTime.is_null() {
            return Err(FmuError::Null { function: f.name(), argument: "lastSuccessfulTime" });
        }
        let warnings = c
            .instance
            .do_step(currentCommunicationPoint, communicationStepSize)?;
        for w in &warnings {
            c.logger.log(fmi3Warning, Category::StatusWarning, w);
        }
        // SAFETY: all four checked non-NULL; valid for writes per the standard.
        unsafe {
            eventHandlingNeeded.write(fmi3False);
            terminateSimulation.write(fmi3False);
            earlyReturn.write(fmi3False);
            lastSuccessfulTime.write(c.instance.time());
        }
        Ok(if warnings.is_empty() { fmi3OK } else { fmi3Warning })
    }
}

export! {
    /// `fmi3EnterStepMode`: a Co-Simulation instance of this FMU is never in Event Mode
    /// (`hasEventMode = false`), so the state check always refuses it.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi3EnterStepMode(c) |_c, f| {
        Ok(fmi3OK)
    }
}
