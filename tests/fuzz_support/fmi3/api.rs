//! The FMI 3.0 exports under test as a table of function pointers: linked into the test
//! binary from the rlib, or looked up in a shared library loaded with `libloading` (the
//! packaged binary, as an importer loads it).

use crate::fuzz_support::api::export_table;
use combining_gear::fmi3::types::*;

/// A function of the instance alone: `fmi3ExitInitializationMode` and its kin.
pub(crate) type CompFn = unsafe extern "C" fn(fmi3Instance) -> fmi3Status;
/// `fmi3Get{Float64,Int32,Boolean}`.
pub(crate) type GetFn<T> = unsafe extern "C" fn(
    fmi3Instance,
    *const fmi3ValueReference,
    usize,
    *mut T,
    usize,
) -> fmi3Status;
/// `fmi3Set{Float64,Int32,Boolean}`.
pub(crate) type SetFn<T> = unsafe extern "C" fn(
    fmi3Instance,
    *const fmi3ValueReference,
    usize,
    *const T,
    usize,
) -> fmi3Status;
/// A getter of a Model Exchange vector: `fmi3GetContinuousStates` and its kin.
pub(crate) type VectorFn = unsafe extern "C" fn(fmi3Instance, *mut f64, usize) -> fmi3Status;
/// `fmi3GetNumberOfContinuousStates`, `fmi3GetNumberOfEventIndicators`.
pub(crate) type CountFn = unsafe extern "C" fn(fmi3Instance, *mut usize) -> fmi3Status;

export_table! {
    /// The FMI 3.0 exports of one copy of the library.
    Api3, linked from { use combining_gear::fmi3::{me::*, refused::*, *}; }
    instantiate_cs: fmi3InstantiateCoSimulation: unsafe extern "C" fn(
        fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean,
        *const fmi3ValueReference, usize, fmi3InstanceEnvironment, fmi3LogMessageCallback,
        fmi3UnusedCallback) -> fmi3Instance,
    instantiate_me: fmi3InstantiateModelExchange: unsafe extern "C" fn(
        fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean, fmi3InstanceEnvironment,
        fmi3LogMessageCallback) -> fmi3Instance,
    free_instance: fmi3FreeInstance: unsafe extern "C" fn(fmi3Instance),
    set_debug_logging: fmi3SetDebugLogging:
        unsafe extern "C" fn(fmi3Instance, fmi3Boolean, usize, *const fmi3String) -> fmi3Status,
    enter_initialization_mode: fmi3EnterInitializationMode: unsafe extern "C" fn(
        fmi3Instance, fmi3Boolean, f64, f64, fmi3Boolean, f64) -> fmi3Status,
    exit_initialization_mode: fmi3ExitInitializationMode: CompFn,
    enter_event_mode: fmi3EnterEventMode: CompFn,
    terminate: fmi3Terminate: CompFn,
    reset: fmi3Reset: CompFn,
    get_float64: fmi3GetFloat64: GetFn<f64>,
    get_int32: fmi3GetInt32: GetFn<i32>,
    get_boolean: fmi3GetBoolean: GetFn<fmi3Boolean>,
    set_float64: fmi3SetFloat64: SetFn<f64>,
    set_int32: fmi3SetInt32: SetFn<i32>,
    set_boolean: fmi3SetBoolean: SetFn<fmi3Boolean>,
    get_fmu_state: fmi3GetFMUState: unsafe extern "C" fn(fmi3Instance, *mut fmi3FMUState) -> fmi3Status,
    set_fmu_state: fmi3SetFMUState: unsafe extern "C" fn(fmi3Instance, fmi3FMUState) -> fmi3Status,
    free_fmu_state: fmi3FreeFMUState: unsafe extern "C" fn(fmi3Instance, *mut fmi3FMUState) -> fmi3Status,
    serialized_fmu_state_size: fmi3SerializedFMUStateSize:
        unsafe extern "C" fn(fmi3Instance, fmi3FMUState, *mut usize) -> fmi3Status,
    serialize_fmu_state: fmi3SerializeFMUState:
        unsafe extern "C" fn(fmi3Instance, fmi3FMUState, *mut u8, usize) -> fmi3Status,
    deserialize_fmu_state: fmi3DeserializeFMUState:
        unsafe extern "C" fn(fmi3Instance, *const u8, usize, *mut fmi3FMUState) -> fmi3Status,
    do_step: fmi3DoStep: unsafe extern "C" fn(fmi3Instance, f64, f64, fmi3Boolean,
        *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean, *mut f64) -> fmi3Status,
    enter_step_mode: fmi3EnterStepMode: CompFn,
    enter_continuous_time_mode: fmi3EnterContinuousTimeMode: CompFn,
    update_discrete_states: fmi3UpdateDiscreteStates: unsafe extern "C" fn(fmi3Instance,
        *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean,
        *mut fmi3Boolean, *mut f64) -> fmi3Status,
    completed_integrator_step: fmi3CompletedIntegratorStep: unsafe extern "C" fn(
        fmi3Instance, fmi3Boolean, *mut fmi3Boolean, *mut fmi3Boolean) -> fmi3Status,
    set_time: fmi3SetTime: unsafe extern "C" fn(fmi3Instance, f64) -> fmi3Status,
    set_continuous_states: fmi3SetContinuousStates:
        unsafe extern "C" fn(fmi3Instance, *const f64, usize) -> fmi3Status,
    get_continuous_state_derivatives: fmi3GetContinuousStateDerivatives: VectorFn,
    get_event_indicators: fmi3GetEventIndicators: VectorFn,
    get_continuous_states: fmi3GetContinuousStates: VectorFn,
    get_nominals_of_continuous_states: fmi3GetNominalsOfContinuousStates: VectorFn,
    get_number_of_event_indicators: fmi3GetNumberOfEventIndicators: CountFn,
    get_number_of_continuous_states: fmi3GetNumberOfContinuousStates: CountFn,
    get_directional_derivative: fmi3GetDirectionalDerivative: unsafe extern "C" fn(
        fmi3Instance, *const fmi3ValueReference, usize, *const fmi3ValueReference, usize,
        *const f64, usize, *mut f64, usize) -> fmi3Status,
    // A sample of the functions the FMU does not provide.
    get_float32: fmi3GetFloat32: GetFn<f32>,
    set_int64: fmi3SetInt64: SetFn<i64>,
    get_string: fmi3GetString: GetFn<fmi3String>,
    get_clock: fmi3GetClock: unsafe extern "C" fn(
        fmi3Instance, *const fmi3ValueReference, usize, *mut fmi3Boolean) -> fmi3Status,
    get_output_derivatives: fmi3GetOutputDerivatives: unsafe extern "C" fn(
        fmi3Instance, *const fmi3ValueReference, usize, *const i32, *mut f64, usize) -> fmi3Status,
    get_adjoint_derivative: fmi3GetAdjointDerivative: unsafe extern "C" fn(
        fmi3Instance, *const fmi3ValueReference, usize, *const fmi3ValueReference, usize,
        *const f64, usize, *mut f64, usize) -> fmi3Status,
    get_number_of_variable_dependencies: fmi3GetNumberOfVariableDependencies:
        unsafe extern "C" fn(fmi3Instance, fmi3ValueReference, *mut usize) -> fmi3Status,
    evaluate_discrete_states: fmi3EvaluateDiscreteStates: CompFn,
    enter_configuration_mode: fmi3EnterConfigurationMode: CompFn,
    exit_configuration_mode: fmi3ExitConfigurationMode: CompFn,
}

/// The library to fuzz: `FUZZ_LIB=path` or the linked rlib.
pub fn api3_from_env() -> Api3 {
    match std::env::var_os("FUZZ_LIB") {
        Some(p) if !p.is_empty() => Api3::load(std::path::Path::new(&p))
            .unwrap_or_else(|e| panic!("FUZZ_LIB={}: {e}", p.to_string_lossy())),
        _ => Api3::linked(),
    }
}
