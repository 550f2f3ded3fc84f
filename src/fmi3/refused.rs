//! The functions of `fmi3Functions.h` this FMU exports but does not provide: variables of
//! the types it has none of (every type but Float64, Int32 and Boolean, clocks included),
//! adjoint and output derivatives, dependencies, Configuration Mode, discrete-state evaluation and Scheduled
//! Execution. Each makes the state check of its row, then refuses with `fmi3Error` and a
//! message that says why (the capability flag, or the variable's actual type); a count of
//! 0 value references is fine, as for the types the FMU has.

use super::boundary::Component;
use super::types::*;
use super::with_instance;
use crate::fmi2::boundary::slice;
use crate::instance::{Fmi3Function, FmuError, FmuResult};
use fmi3Status::fmi3OK;

/// Refuses a get or set of type `ty` (which no variable of this FMU has) for the first of
/// `vrs`: an unknown reference, or a variable of another type.
fn no_variables_of(c: &Component, f: Fmi3Function, vrs: &[u32], ty: &str) -> FmuResult<fmi3Status> {
    let Some(&vr) = vrs.first() else {
        return Ok(fmi3OK);
    };
    match c.layout.get(vr) {
        Some(v) => Err(FmuError::Argument(format!(
            "{}: variable {} (value reference {vr}) is {}, not {ty} (this FMU has no {ty} variables)",
            f.name(),
            v.name,
            v.type_name()
        ))),
        None => Err(FmuError::UnknownReference {
            function: f.name(),
            vr,
        }),
    }
}

/// Declares getters and setters of types the FMU has no variables of: `fmi3Name(c,
/// valueReferences, nValueReferences, <the rest of the signature>) => "Type"`.
macro_rules! typed_refusal {
    ($($name:ident($($arg:ident: $ty:ty),*) => $type_name:literal;)*) => {
        $(
            export! {
                #[doc = concat!("`", stringify!($name), "`: the FMU has no ", $type_name, " variables.")]
                ///
                /// # Safety
                /// `valueReferences` points to `nValueReferences` elements, or the count is 0;
                /// the other arrays are not touched.
                fn $name(
                    c,
                    valueReferences: *const fmi3ValueReference,
                    nValueReferences: usize,
                    $($arg: $ty),*
                ) |c, f| {
                    $(let _ = $arg;)*
                    // SAFETY: nValueReferences elements per the standard; NULL handled by
                    // the helper.
                    let vrs = unsafe { slice(valueReferences, nValueReferences, f.name(), "valueReferences")? };
                    no_variables_of(c, f, vrs, $type_name)
                }
            }
        )*
    };
}

typed_refusal! {
    fmi3GetFloat32(_values: *mut f32, _nValues: usize) => "Float32";
    fmi3GetInt8(_values: *mut i8, _nValues: usize) => "Int8";
    fmi3GetUInt8(_values: *mut u8, _nValues: usize) => "UInt8";
    fmi3GetInt16(_values: *mut i16, _nValues: usize) => "Int16";
    fmi3GetUInt16(_values: *mut u16, _nValues: usize) => "UInt16";
    fmi3GetUInt32(_values: *mut u32, _nValues: usize) => "UInt32";
    fmi3GetInt64(_values: *mut i64, _nValues: usize) => "Int64";
    fmi3GetUInt64(_values: *mut u64, _nValues: usize) => "UInt64";
    fmi3GetString(_values: *mut fmi3String, _nValues: usize) => "String";
    fmi3GetBinary(_valueSizes: *mut usize, _values: *mut *const u8, _nValues: usize) => "Binary";
    fmi3GetClock(_values: *mut fmi3Boolean) => "Clock";
    fmi3SetFloat32(_values: *const f32, _nValues: usize) => "Float32";
    fmi3SetInt8(_values: *const i8, _nValues: usize) => "Int8";
    fmi3SetUInt8(_values: *const u8, _nValues: usize) => "UInt8";
    fmi3SetInt16(_values: *const i16, _nValues: usize) => "Int16";
    fmi3SetUInt16(_values: *const u16, _nValues: usize) => "UInt16";
    fmi3SetUInt32(_values: *const u32, _nValues: usize) => "UInt32";
    fmi3SetInt64(_values: *const i64, _nValues: usize) => "Int64";
    fmi3SetUInt64(_values: *const u64, _nValues: usize) => "UInt64";
    fmi3SetString(_values: *const fmi3String, _nValues: usize) => "String";
    fmi3SetBinary(_valueSizes: *const usize, _values: *const *const u8, _nValues: usize) => "Binary";
    fmi3SetClock(_values: *const fmi3Boolean) => "Clock";
    fmi3GetIntervalDecimal(_intervals: *mut f64, _qualifiers: *mut i32) => "Clock";
    fmi3GetIntervalFraction(_counters: *mut u64, _resolutions: *mut u64, _qualifiers: *mut i32) => "Clock";
    fmi3GetShiftDecimal(_shifts: *mut f64) => "Clock";
    fmi3GetShiftFraction(_counters: *mut u64, _resolutions: *mut u64) => "Clock";
    fmi3SetIntervalDecimal(_intervals: *const f64) => "Clock";
    fmi3SetIntervalFraction(_counters: *const u64, _resolutions: *const u64) => "Clock";
    fmi3SetShiftDecimal(_shifts: *const f64) => "Clock";
    fmi3SetShiftFraction(_counters: *const u64, _resolutions: *const u64) => "Clock";
}

/// Declares functions not provided at all: `fmi3Name(c, <signature>) => "why"`, refused
/// after the state check with the capability that says so.
macro_rules! unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*) => $why:literal;)*) => {
        $(
            export! {
                #[doc = concat!("`", stringify!($name), "`: not provided (", $why, ").")]
                ///
                /// # Safety
                /// `c` as for every function; the other arguments are not touched.
                fn $name(c $(, $arg: $ty)*) |_c, f| {
                    $(let _ = $arg;)*
                    Err(FmuError::Unsupported { function: f.name(), why: $why })
                }
            }
        )*
    };
}

unsupported! {
    fmi3GetAdjointDerivative(
        _unknowns: *const fmi3ValueReference, _nUnknowns: usize,
        _knowns: *const fmi3ValueReference, _nKnowns: usize,
        _seed: *const f64, _nSeed: usize, _sensitivity: *mut f64, _nSensitivity: usize
    ) => "providesAdjointDerivatives is false";
    fmi3GetNumberOfVariableDependencies(
        _valueReference: fmi3ValueReference, _nDependencies: *mut usize
    ) => "providesPerElementDependencies is false; <ModelStructure> declares every unknown dependent on every known";
    fmi3GetVariableDependencies(
        _dependent: fmi3ValueReference, _elementIndicesOfDependent: *mut usize,
        _independents: *mut fmi3ValueReference, _elementIndicesOfIndependents: *mut usize,
        _dependencyKinds: *mut i32, _nDependencies: usize
    ) => "providesPerElementDependencies is false; <ModelStructure> declares every unknown dependent on every known";
    fmi3GetOutputDerivatives(
        _valueReferences: *const fmi3ValueReference, _nValueReferences: usize,
        _orders: *const i32, _values: *mut f64, _nValues: usize
    ) => "maxOutputDerivativeOrder is 0";
    fmi3EvaluateDiscreteStates() => "providesEvaluateDiscreteStates is false: the model has no discrete states";
    fmi3EnterConfigurationMode() => "the FMU has no structural parameters";
    fmi3ExitConfigurationMode() => "the FMU has no structural parameters";
    fmi3ActivateModelPartition(
        _clockReference: fmi3ValueReference, _activationTime: f64
    ) => "Scheduled Execution is not provided";
}
