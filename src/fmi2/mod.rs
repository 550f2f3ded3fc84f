//! The FMI 2.0 C ABI: the 34 `fmi2*` functions of Co-Simulation and the common ones, and in
//! [`me`] the 10 of Model Exchange.
//!
//! This is the only module with `unsafe`. Every export is a thin shell declared through
//! [`export!`], which names the function once: its C name is the Rust name, the
//! [`Function`] (the row of the standard's state table) is looked up from that name at
//! compile time, and every string naming the function comes from it. The shell turns C
//! arguments into Rust values through the helpers of [`boundary`] (NULL checks, slices,
//! strings) and calls one safe method of [`crate::instance::Instance`] inside
//! [`boundary::with_component`], which catches panics, checks once that the function is
//! allowed in the instance's state, and logs and maps errors in one place.
#![allow(non_snake_case, clippy::missing_safety_doc)]

pub mod boundary;
pub mod types;

use crate::instance::{FmuError, FmuType, Function, Instance, SavedState, StatusKind};
use boundary::{slice, slice_mut, text, with_component, write_out, Category, Component, Logger};
use std::ffi::{c_char, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};
use types::*;

use fmi2Status::{fmi2Error, fmi2OK, fmi2Warning};

fn ok<T>(_: T) -> fmi2Status {
    fmi2OK
}

/// Logs a call under `logAll`.
fn trace(c: &Component, message: impl FnOnce() -> String) {
    if c.logger.enabled(Category::All) {
        c.logger.log(fmi2OK, Category::All, &message());
    }
}

/// Declares an export on an instance:
///
/// ```text
/// export! {
///     /// docs
///     fn fmi2Name(c, arg: type, ...) [trace |f| message] |c, f| { body }
/// }
/// ```
///
/// `f` is the [`Function`] named by `fmi2Name` (a name without a row does not compile).
/// The body runs inside [`with_component`] after the state check of `f`; the optional
/// `trace` message is logged under `logAll` before the check.
macro_rules! export {
    (
        $(#[$meta:meta])*
        fn $name:ident($c:ident $(, $arg:ident: $ty:ty)* $(,)?)
        $(trace |$tf:ident| $trace:block)?
        |$comp:ident, $f:ident| $body:block
    ) => {
        $(#[$meta])*
        #[no_mangle]
        pub unsafe extern "C" fn $name($c: fmi2Component $(, $arg: $ty)*) -> fmi2Status {
            const FUNCTION: Function = Function::named(stringify!($name));
            with_component(
                $c,
                FUNCTION,
                |component: &Component| {
                    let _ = component;
                    $(trace(component, || {
                        let $tf = FUNCTION;
                        $trace
                    });)?
                },
                |$comp| {
                    let $f = FUNCTION;
                    let _ = $f;
                    $body
                },
            )
        }
    };
}

pub mod me;
pub use me::*;

// ---------------------------------------------------------------------------------------
// Inquiry, creation, destruction
// ---------------------------------------------------------------------------------------

/// `fmi2GetTypesPlatform`.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// The name of `fmi2Instantiate`, the one export that is not a [`Function`] (there is no
/// instance state yet).
pub const INSTANTIATE: &str = "fmi2Instantiate";

/// `fmi2Instantiate`. Returns NULL (after logging the reason, when a logger is given) for
/// a NULL or empty name, an unknown interface type, or a GUID this binary does not provide.
///
/// # Safety
/// Pointer arguments are NULL or valid per the FMI 2.0 standard; `functions` must stay
/// valid while the instance lives (its fields are copied).
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    _fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-NULL and, per the standard, a valid fmi2CallbackFunctions; copied here.
    let callbacks = unsafe { *functions };
    let created = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: NULL or NUL-terminated strings per the standard; checked by `text`.
        let name = unsafe { text(instanceName, INSTANTIATE, "instanceName") };
        let logger = Logger::new(
            &callbacks,
            name.as_ref().map_or("?", |s| s),
            loggingOn != fmi2False,
        );
        // SAFETY: as above.
        let guid = unsafe { text(fmuGUID, INSTANTIATE, "fmuGUID") };
        let result = name.and_then(|name| Instance::new(name, FmuType::from(fmuType), guid?));
        match result {
            Ok(instance) => {
                let c = Box::new(Component { instance, logger });
                trace(&c, || {
                    format!("{INSTANTIATE}(fmuType={fmuType}, loggingOn={loggingOn})")
                });
                Box::into_raw(c).cast::<c_void>()
            }
            Err(e) => {
                logger.log(fmi2Error, Category::StatusError, &e.to_string());
                std::ptr::null_mut()
            }
        }
    }));
    created.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`: allowed in every state, so no state check.
///
/// # Safety
/// `c` is NULL or an instance from `fmi2Instantiate` not yet freed; it is invalid after.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    // SAFETY: per the FMI contract `c` came from Box::into_raw in fmi2Instantiate and is
    // freed exactly once, here.
    let component = unsafe { Box::from_raw(c.cast::<Component>()) };
    trace(&component, || Function::FreeInstance.name().into());
    let _ = catch_unwind(AssertUnwindSafe(move || drop(component)));
}

export! {
    /// `fmi2SetDebugLogging`: `nCategories = 0` switches all categories.
    ///
    /// # Safety
    /// `categories` points to `nCategories` C strings, or `nCategories` is 0.
    fn fmi2SetDebugLogging(
        c,
        loggingOn: fmi2Boolean,
        nCategories: usize,
        categories: *const fmi2String,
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
        let on = loggingOn != fmi2False;
        c.logger.set(
            on,
            if nCategories == 0 {
                None
            } else {
                Some(&chosen)
            },
        );
        trace(c, || {
            format!("{}(loggingOn={loggingOn}, nCategories={nCategories})", f.name())
        });
        Ok(fmi2OK)
    }
}

// ---------------------------------------------------------------------------------------
// Initialisation, termination, reset
// ---------------------------------------------------------------------------------------

export! {
    /// `fmi2SetupExperiment`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2SetupExperiment(
        c,
        toleranceDefined: fmi2Boolean,
        tolerance: fmi2Real,
        startTime: fmi2Real,
        stopTimeDefined: fmi2Boolean,
        stopTime: fmi2Real,
    ) trace |f| {
        format!("{}(toleranceDefined={toleranceDefined}, tolerance={tolerance}, startTime={startTime}, stopTimeDefined={stopTimeDefined}, stopTime={stopTime})", f.name())
    } |c, f| {
        let stop = (stopTimeDefined != fmi2False).then_some(stopTime);
        c.instance.setup_experiment(startTime, stop).map(ok)
    }
}

export! {
    /// `fmi2EnterInitializationMode`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2EnterInitializationMode(c) trace |f| {
        f.name().into()
    } |c, f| {
        c.instance.enter_initialization_mode().map(ok)
    }
}

export! {
    /// `fmi2ExitInitializationMode`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2ExitInitializationMode(c) trace |f| {
        f.name().into()
    } |c, f| {
        c.instance.exit_initialization_mode()?;
        c.logger.log(
            fmi2OK,
            Category::Events,
            &format!("initialized at t = {} s", c.instance.time()),
        );
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2Terminate`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2Terminate(c) trace |f| {
        f.name().into()
    } |c, f| {
        c.instance.terminate().map(ok)
    }
}

export! {
    /// `fmi2Reset`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2Reset(c) trace |f| {
        f.name().into()
    } |c, f| {
        c.instance.reset()?;
        c.logger
            .log(fmi2OK, Category::Events, "reset to the start values");
        Ok(fmi2OK)
    }
}

// ---------------------------------------------------------------------------------------
// Getting and setting variable values
// ---------------------------------------------------------------------------------------

export! {
    /// `fmi2GetReal`.
    ///
    /// # Safety
    /// `vr` and `value` point to `nvr` elements, or `nvr` is 0.
    fn fmi2GetReal(
        c,
        vr: *const fmi2ValueReference,
        nvr: usize,
        value: *mut fmi2Real,
    ) |c, f| {
        // SAFETY: nvr elements each, per the standard; NULL handled by the helpers.
        let (vrs, out) = unsafe {
            (
                slice(vr, nvr, f.name(), "vr")?,
                slice_mut(value, nvr, f.name(), "value")?,
            )
        };
        c.instance.get_real(vrs, out).map(ok)
    }
}

export! {
    /// `fmi2GetInteger`.
    ///
    /// # Safety
    /// `vr` and `value` point to `nvr` elements, or `nvr` is 0.
    fn fmi2GetInteger(
        c,
        vr: *const fmi2ValueReference,
        nvr: usize,
        value: *mut fmi2Integer,
    ) |c, f| {
        // SAFETY: nvr elements each, per the standard; NULL handled by the helpers.
        let (vrs, out) = unsafe {
            (
                slice(vr, nvr, f.name(), "vr")?,
                slice_mut(value, nvr, f.name(), "value")?,
            )
        };
        c.instance.get_integer(vrs, out).map(ok)
    }
}

export! {
    /// `fmi2GetBoolean`.
    ///
    /// # Safety
    /// `vr` and `value` point to `nvr` elements, or `nvr` is 0.
    fn fmi2GetBoolean(
        c,
        vr: *const fmi2ValueReference,
        nvr: usize,
        value: *mut fmi2Boolean,
    ) |c, f| {
        // SAFETY: nvr elements each, per the standard; NULL handled by the helpers.
        let (vrs, out) = unsafe {
            (
                slice(vr, nvr, f.name(), "vr")?,
                slice_mut(value, nvr, f.name(), "value")?,
            )
        };
        let mut values = vec![false; vrs.len()];
        c.instance.get_boolean(vrs, &mut values)?;
        for (o, v) in out.iter_mut().zip(values) {
            *o = if v { fmi2True } else { fmi2False };
        }
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2GetString`: the FMU has no String variables.
    ///
    /// # Safety
    /// `vr` and `value` point to `nvr` elements, or `nvr` is 0.
    fn fmi2GetString(
        c,
        vr: *const fmi2ValueReference,
        nvr: usize,
        value: *mut fmi2String,
    ) |c, f| {
        // SAFETY: nvr elements each, per the standard; NULL handled by the helpers.
        let vrs = unsafe { slice(vr, nvr, f.name(), "vr")? };
        // SAFETY: as above.
        unsafe { slice_mut(value, nvr, f.name(), "value")? };
        c.instance.get_string(vrs).map(ok)
    }
}

export! {
    /// `fmi2SetReal`: all values are checked before any is set.
    ///
    /// # Safety
    /// `vr` and `value` point to `nvr` elements, or `nvr` is 0.
    fn fmi2SetReal(
        c,
        vr: *const fmi2ValueReference,
        nvr: usize,
        value: *const fmi2Real,
    ) |c, f| {
        // SAFETY: nvr elements each, per the standard; NULL handled by the helpers.
        let (vrs, values) = unsafe {
            (
                slice(vr, nvr, f.name(), "vr")?,
                slice(value, nvr, f.name(), "value")?,
            )
        };
        trace(c, || format!("{}(vr={vrs:?}, value={values:?})", f.name()));
        c.instance.set_real(vrs, values).map(ok)
    }
}

export! {
    /// `fmi2SetInteger`.
    ///
    /// # Safety
    /// `vr` and `value` point to `nvr` elements, or `nvr` is 0.
    fn fmi2SetInteger(
        c,
        vr: *const fmi2ValueReference,
        nvr: usize,
        value: *const fmi2Integer,
    ) |c, f| {
        // SAFETY: nvr elements each, per the standard; NULL handled by the helpers.
        let (vrs, values) = unsafe {
            (
                slice(vr, nvr, f.name(), "vr")?,
                slice(value, nvr, f.name(), "value")?,
            )
        };
        trace(c, || {
            format!("{}(vr={vrs:?}, value={values:?})", f.name())
        });
        c.instance.set_integer(vrs, values).map(ok)
    }
}

export! {
    /// `fmi2SetBoolean`: any non-zero `fmi2Boolean` is true.
    ///
    /// # Safety
    /// `vr` and `value` point to `nvr` elements, or `nvr` is 0.
    fn fmi2SetBoolean(
        c,
        vr: *const fmi2ValueReference,
        nvr: usize,
        value: *const fmi2Boolean,
    ) |c, f| {
        // SAFETY: nvr elements each, per the standard; NULL handled by the helpers.
        let (vrs, values) = unsafe {
            (
                slice(vr, nvr, f.name(), "vr")?,
                slice(value, nvr, f.name(), "value")?,
            )
        };
        let values: Vec<bool> = values.iter().map(|&b| b != fmi2False).collect();
        trace(c, || {
            format!("{}(vr={vrs:?}, value={values:?})", f.name())
        });
        c.instance.set_boolean(vrs, &values).map(ok)
    }
}

export! {
    /// `fmi2SetString`: the FMU has no String variables.
    ///
    /// # Safety
    /// `vr` and `value` point to `nvr` elements, or `nvr` is 0.
    fn fmi2SetString(
        c,
        vr: *const fmi2ValueReference,
        nvr: usize,
        value: *const fmi2String,
    ) |c, f| {
        // SAFETY: nvr elements each, per the standard; NULL handled by the helpers.
        let vrs = unsafe { slice(vr, nvr, f.name(), "vr")? };
        // SAFETY: as above.
        unsafe { slice(value, nvr, f.name(), "value")? };
        c.instance.set_string(vrs).map(ok)
    }
}

// ---------------------------------------------------------------------------------------
// FMU state: get, set, free, serialise
// ---------------------------------------------------------------------------------------

/// Stores `saved` in the handle at `*slot`, reusing a handle the importer passes back.
///
/// # Safety
/// `slot` is valid for reads and writes; `*slot` is NULL or a handle from this library.
pub(crate) unsafe fn store_state(slot: *mut fmi2FMUstate, saved: SavedState) {
    // SAFETY: the caller checked `slot` is non-NULL and valid.
    let existing = unsafe { *slot };
    if existing.is_null() {
        // SAFETY: as above; the new handle is owned by the importer until fmi2FreeFMUstate.
        unsafe { *slot = Box::into_raw(Box::new(saved)).cast() };
    } else {
        // SAFETY: a non-NULL handle passed back is one this library created from a
        // Box<SavedState> and has not freed (FMI 2.0 §2.1.8).
        unsafe { *existing.cast::<SavedState>() = saved };
    }
}

/// The saved state behind a handle.
///
/// # Safety
/// `state` is NULL or a live handle from this library.
pub(crate) unsafe fn saved_state<'a>(
    state: fmi2FMUstate,
    function: &'static str,
) -> Result<&'a SavedState, FmuError> {
    if state.is_null() {
        return Err(FmuError::Null {
            function,
            argument: "FMUstate",
        });
    }
    // SAFETY: non-NULL handles are Box<SavedState> created by this library and not freed.
    Ok(unsafe { &*state.cast::<SavedState>() })
}

export! {
    /// `fmi2GetFMUstate`.
    ///
    /// # Safety
    /// `FMUstate` is valid for reads and writes; `*FMUstate` is NULL or a live handle.
    fn fmi2GetFMUstate(
        c,
        FMUstate: *mut fmi2FMUstate,
    ) |c, f| {
        if FMUstate.is_null() {
            return Err(FmuError::Null {
                function: f.name(),
                argument: "FMUstate",
            });
        }
        let saved = c.instance.save()?;
        // SAFETY: checked non-NULL; contents per this function's contract.
        unsafe { store_state(FMUstate, saved) };
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2SetFMUstate`.
    ///
    /// # Safety
    /// `FMUstate` is a live handle from this library.
    fn fmi2SetFMUstate(
        c,
        FMUstate: fmi2FMUstate,
    ) |c, f| {
        // SAFETY: per this function's contract.
        let saved = unsafe { saved_state(FMUstate, f.name())? };
        c.instance.restore(saved)?;
        c.logger.log(
            fmi2OK,
            Category::Events,
            &format!("FMU state restored at t = {} s", c.instance.time()),
        );
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2FreeFMUstate`: frees `*FMUstate` and sets it to NULL; NULL is a no-op.
    ///
    /// # Safety
    /// `FMUstate` is valid for reads and writes; `*FMUstate` is NULL or a live handle.
    fn fmi2FreeFMUstate(
        c,
        FMUstate: *mut fmi2FMUstate,
    ) |_c, f| {
        if FMUstate.is_null() {
            return Err(FmuError::Null {
                function: f.name(),
                argument: "FMUstate",
            });
        }
        // SAFETY: checked non-NULL and valid per the contract.
        let handle = unsafe { *FMUstate };
        if !handle.is_null() {
            // SAFETY: a live handle from Box::into_raw in this library, freed once here.
            drop(unsafe { Box::from_raw(handle.cast::<SavedState>()) });
            // SAFETY: as above.
            unsafe { *FMUstate = std::ptr::null_mut() };
        }
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2SerializedFMUstateSize`.
    ///
    /// # Safety
    /// `FMUstate` is a live handle; `size` is valid for a write.
    fn fmi2SerializedFMUstateSize(
        c,
        FMUstate: fmi2FMUstate,
        size: *mut usize,
    ) |_c, f| {
        // SAFETY: per this function's contract.
        let saved = unsafe { saved_state(FMUstate, f.name())? };
        // SAFETY: per this function's contract; NULL checked by the helper.
        unsafe {
            write_out(
                size,
                saved.bytes().len(),
                f.name(),
                "size",
            )
        }
        .map(ok)
    }
}

export! {
    /// `fmi2SerializeFMUstate`: `size` must be at least the serialized size.
    ///
    /// # Safety
    /// `FMUstate` is a live handle; `serializedState` has room for `size` bytes.
    fn fmi2SerializeFMUstate(
        c,
        FMUstate: fmi2FMUstate,
        serializedState: *mut fmi2Byte,
        size: usize,
    ) |_c, f| {
        // SAFETY: per this function's contract.
        let saved = unsafe { saved_state(FMUstate, f.name())? };
        let bytes = saved.bytes();
        if size < bytes.len() {
            return Err(FmuError::Argument(format!(
                "{}: size = {size} bytes is smaller than the state ({} bytes, from {})",
                f.name(),
                bytes.len(),
                Function::SerializedFMUstateSize.name()
            )));
        }
        // SAFETY: room for `size` >= len bytes per the contract; NULL checked by the helper.
        let out = unsafe {
            slice_mut(
                serializedState.cast::<u8>(),
                bytes.len(),
                f.name(),
                "serializedState",
            )?
        };
        out.copy_from_slice(bytes);
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2DeSerializeFMUstate`: checks magic, version, model, length and checksum.
    ///
    /// # Safety
    /// `serializedState` holds `size` bytes; `FMUstate` is valid for reads and writes.
    fn fmi2DeSerializeFMUstate(
        c,
        serializedState: *const fmi2Byte,
        size: usize,
        FMUstate: *mut fmi2FMUstate,
    ) |c, f| {
        // SAFETY: `size` readable bytes per the contract; NULL checked by the helper.
        let bytes = unsafe {
            slice(
                serializedState.cast::<u8>(),
                size,
                f.name(),
                "serializedState",
            )?
        };
        if FMUstate.is_null() {
            return Err(FmuError::Null {
                function: f.name(),
                argument: "FMUstate",
            });
        }
        let saved = c.instance.deserialize(bytes)?;
        // SAFETY: checked non-NULL; contents per this function's contract.
        unsafe { store_state(FMUstate, saved) };
        Ok(fmi2OK)
    }
}

// ---------------------------------------------------------------------------------------
// Functions the FMU does not provide (capability flags false)
// ---------------------------------------------------------------------------------------

export! {
    /// `fmi2GetDirectionalDerivative`: in Model Exchange the Jacobian of the state
    /// derivatives times `dvKnown` (knowns: states and Real inputs; unknowns: `der(...)`);
    /// writes `dvUnknown` on success only. Not provided in Co-Simulation.
    ///
    /// # Safety
    /// `vUnknown_ref` and `dvUnknown` point to `nUnknown` elements, `vKnown_ref` and
    /// `dvKnown` to `nKnown` (or the counts are 0).
    fn fmi2GetDirectionalDerivative(
        c,
        vUnknown_ref: *const fmi2ValueReference,
        nUnknown: usize,
        vKnown_ref: *const fmi2ValueReference,
        nKnown: usize,
        dvKnown: *const fmi2Real,
        dvUnknown: *mut fmi2Real,
    ) |c, f| {
        // SAFETY: the counts of elements per the standard; NULL handled by the helpers.
        let (unknowns, knowns, dv_known, out) = unsafe {
            (
                slice(vUnknown_ref, nUnknown, f.name(), "vUnknown_ref")?,
                slice(vKnown_ref, nKnown, f.name(), "vKnown_ref")?,
                slice(dvKnown, nKnown, f.name(), "dvKnown")?,
                slice_mut(dvUnknown, nUnknown, f.name(), "dvUnknown")?,
            )
        };
        trace(c, || {
            format!("{}(vUnknown_ref={unknowns:?}, vKnown_ref={knowns:?}, dvKnown={dv_known:?})", f.name())
        });
        let mut values = vec![0.0; out.len()];
        c.instance
            .directional_derivative(unknowns, knowns, dv_known, &mut values)?;
        out.copy_from_slice(&values);
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2SetRealInputDerivatives`: not provided (canInterpolateInputs = false).
    ///
    /// # Safety
    /// `c` as for every function; the arrays are not read.
    fn fmi2SetRealInputDerivatives(
        c,
        _vr: *const fmi2ValueReference,
        _nvr: usize,
        _order: *const fmi2Integer,
        _value: *const fmi2Real,
    ) |c, f| {
        c.instance
            .unsupported(
                f,
                "canInterpolateInputs is false; inputs are held constant over a step",
            )
            .map(ok)
    }
}

export! {
    /// `fmi2GetRealOutputDerivatives`: not provided (maxOutputDerivativeOrder = 0).
    ///
    /// # Safety
    /// `c` as for every function; the arrays are not written.
    fn fmi2GetRealOutputDerivatives(
        c,
        _vr: *const fmi2ValueReference,
        _nvr: usize,
        _order: *const fmi2Integer,
        _value: *mut fmi2Real,
    ) |c, f| {
        c.instance
            .unsupported(
                f,
                "maxOutputDerivativeOrder is 0",
            )
            .map(ok)
    }
}

// ---------------------------------------------------------------------------------------
// Stepping and status
// ---------------------------------------------------------------------------------------

export! {
    /// `fmi2DoStep`: synchronous; lands exactly on `currentCommunicationPoint + h`.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2DoStep(
        c,
        currentCommunicationPoint: fmi2Real,
        communicationStepSize: fmi2Real,
        _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    ) trace |f| {
        format!("{}(currentCommunicationPoint={currentCommunicationPoint}, communicationStepSize={communicationStepSize})", f.name())
    } |c, f| {
        let warnings = c
            .instance
            .do_step(currentCommunicationPoint, communicationStepSize)?;
        for w in &warnings {
            c.logger.log(fmi2Warning, Category::StatusWarning, w);
        }
        Ok(if warnings.is_empty() { fmi2OK } else { fmi2Warning })
    }
}

export! {
    /// `fmi2CancelStep`: there is never a step in progress to cancel.
    ///
    /// # Safety
    /// `c` as for every function.
    fn fmi2CancelStep(c) |_c, f| {
        Ok(fmi2OK)
    }
}

export! {
    /// `fmi2GetStatus`: no asynchronous step, so no status (fmi2Discard).
    ///
    /// # Safety
    /// `value` is valid for a write.
    fn fmi2GetStatus(
        c,
        s: fmi2StatusKind,
        value: *mut fmi2Status,
    ) |c, f| {
        let kind = StatusKind::try_from(s)?;
        if value.is_null() {
            return Err(FmuError::Null {
                function: f.name(),
                argument: "value",
            });
        }
        c.instance.other_status(f, kind).map(ok)
    }
}

export! {
    /// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime`.
    ///
    /// # Safety
    /// `value` is valid for a write.
    fn fmi2GetRealStatus(
        c,
        s: fmi2StatusKind,
        value: *mut fmi2Real,
    ) |c, f| {
        let kind = StatusKind::try_from(s)?;
        let v = c.instance.real_status(kind)?;
        // SAFETY: per this function's contract; NULL checked by the helper.
        unsafe { write_out(value, v, f.name(), "value") }.map(ok)
    }
}

export! {
    /// `fmi2GetIntegerStatus`: FMI 2.0 defines no Integer status (fmi2Discard).
    ///
    /// # Safety
    /// `value` is valid for a write.
    fn fmi2GetIntegerStatus(
        c,
        s: fmi2StatusKind,
        value: *mut fmi2Integer,
    ) |c, f| {
        let kind = StatusKind::try_from(s)?;
        if value.is_null() {
            return Err(FmuError::Null {
                function: f.name(),
                argument: "value",
            });
        }
        c.instance
            .other_status(f, kind)
            .map(ok)
    }
}

export! {
    /// `fmi2GetBooleanStatus`: `fmi2Terminated` (always false: the FMU never ends a run).
    ///
    /// # Safety
    /// `value` is valid for a write.
    fn fmi2GetBooleanStatus(
        c,
        s: fmi2StatusKind,
        value: *mut fmi2Boolean,
    ) |c, f| {
        let kind = StatusKind::try_from(s)?;
        let v = c.instance.boolean_status(kind)?;
        // SAFETY: per this function's contract; NULL checked by the helper.
        unsafe {
            write_out(
                value,
                if v { fmi2True } else { fmi2False },
                f.name(),
                "value",
            )
        }
        .map(ok)
    }
}

export! {
    /// `fmi2GetStringStatus`: no pending status exists (fmi2Discard).
    ///
    /// # Safety
    /// `value` is valid for a write.
    fn fmi2GetStringStatus(
        c,
        s: fmi2StatusKind,
        value: *mut fmi2String,
    ) |c, f| {
        let kind = StatusKind::try_from(s)?;
        if value.is_null() {
            return Err(FmuError::Null {
                function: f.name(),
                argument: "value",
            });
        }
        c.instance
            .other_status(f, kind)
            .map(ok)
    }
}
