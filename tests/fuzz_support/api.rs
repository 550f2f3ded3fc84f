//! The library under test as a table of function pointers: the 44 `fmi2*` exports (34 of Co-Simulation and the common ones, 10 of Model Exchange) either
//! linked into the test binary from the rlib, or looked up in a shared library loaded with
//! `libloading` (the packaged binary, as an importer loads it).

use combining_gear::fmi2::types::*;
use std::ffi::c_char;
use std::sync::OnceLock;

/// `fmi2EnterInitializationMode` and the other functions of a component alone.
pub(crate) type CompFn = unsafe extern "C" fn(fmi2Component) -> fmi2Status;
/// A getter: `fmi2GetReal`, `fmi2GetInteger`, `fmi2GetBoolean`, `fmi2GetString`.
pub(crate) type GetFn<T> =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut T) -> fmi2Status;
/// A setter: `fmi2SetReal` and its kin.
pub(crate) type SetFn<T> =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const T) -> fmi2Status;
/// A status inquiry: `fmi2GetStatus` and its kin.
pub(crate) type StatusFn<T> =
    unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut T) -> fmi2Status;

/// A getter of a Model Exchange vector: `fmi2GetDerivatives` and its kin.
pub(crate) type VectorFn = unsafe extern "C" fn(fmi2Component, *mut fmi2Real, usize) -> fmi2Status;

/// Declares `$table`, the exports of one copy of the library as a table of function
/// pointers, one field `$field` of type `$ty` a function `$sym`: `linked()` takes them from
/// the rlib linked into the test binary (where the items `$linked`, `use` declarations,
/// bring the names into scope), `load(path)` looks each up under its C name in a shared
/// library loaded with `libloading`. The FMI 2.0 [`Api`] and the FMI 3.0 `Api3` are two.
macro_rules! export_table {
    (
        $(#[$doc:meta])*
        $table:ident, linked from { $($linked:item)* }
        $($field:ident: $sym:ident: $ty:ty),* $(,)?
    ) => {
        $(#[$doc])*
        pub struct $table {
            $(#[allow(missing_docs)] pub $field: $ty,)*
            /// What the pointers point into (for messages).
            pub label: String,
            _lib: Option<libloading::Library>,
        }

        impl $table {
            /// The exports linked into this test binary from the rlib.
            pub fn linked() -> Self {
                $($linked)*
                Self {
                    $($field: $sym,)*
                    label: "the rlib linked into the test".into(),
                    _lib: None,
                }
            }

            /// The exports of the shared library at `path` (e.g. the packaged FMU binary).
            pub fn load(path: &std::path::Path) -> Result<Self, libloading::Error> {
                // SAFETY: loading runs the library's initialisers; ours has none beyond the
                // Rust runtime's. Each symbol is looked up under its C name and given the
                // signature of the standard's headers (`fmi2FunctionTypes.h`,
                // `fmi3FunctionTypes.h`), which the library's exports have (the same
                // declarations as the rlib's, which `linked` takes); the Library is kept in
                // the struct, so the pointers stay valid as long as the table lives.
                unsafe {
                    let lib = libloading::Library::new(path)?;
                    Ok(Self {
                        $($field: *lib.get::<$ty>(concat!(stringify!($sym), "\0").as_bytes())?,)*
                        label: path.display().to_string(),
                        _lib: Some(lib),
                    })
                }
            }
        }
    };
}
pub(crate) use export_table;

export_table! {
    /// The 44 exports of one copy of the library.
    Api, linked from { use combining_gear::fmi2::*; }
    get_types_platform: fmi2GetTypesPlatform: unsafe extern "C" fn() -> *const c_char,
    get_version: fmi2GetVersion: unsafe extern "C" fn() -> *const c_char,
    set_debug_logging: fmi2SetDebugLogging:
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> fmi2Status,
    instantiate: fmi2Instantiate: unsafe extern "C" fn(
        fmi2String, fmi2Type, fmi2String, fmi2String, *const fmi2CallbackFunctions,
        fmi2Boolean, fmi2Boolean) -> fmi2Component,
    free_instance: fmi2FreeInstance: unsafe extern "C" fn(fmi2Component),
    setup_experiment: fmi2SetupExperiment: unsafe extern "C" fn(
        fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real) -> fmi2Status,
    enter_initialization_mode: fmi2EnterInitializationMode: CompFn,
    exit_initialization_mode: fmi2ExitInitializationMode: CompFn,
    terminate: fmi2Terminate: CompFn,
    reset: fmi2Reset: CompFn,
    get_real: fmi2GetReal: GetFn<fmi2Real>,
    get_integer: fmi2GetInteger: GetFn<fmi2Integer>,
    get_boolean: fmi2GetBoolean: GetFn<fmi2Boolean>,
    get_string: fmi2GetString: GetFn<fmi2String>,
    set_real: fmi2SetReal: SetFn<fmi2Real>,
    set_integer: fmi2SetInteger: SetFn<fmi2Integer>,
    set_boolean: fmi2SetBoolean: SetFn<fmi2Boolean>,
    set_string: fmi2SetString: SetFn<fmi2String>,
    get_fmu_state: fmi2GetFMUstate:
        unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status,
    set_fmu_state: fmi2SetFMUstate: unsafe extern "C" fn(fmi2Component, fmi2FMUstate) -> fmi2Status,
    free_fmu_state: fmi2FreeFMUstate:
        unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status,
    serialized_fmu_state_size: fmi2SerializedFMUstateSize:
        unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut usize) -> fmi2Status,
    serialize_fmu_state: fmi2SerializeFMUstate:
        unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut fmi2Byte, usize) -> fmi2Status,
    de_serialize_fmu_state: fmi2DeSerializeFMUstate: unsafe extern "C" fn(
        fmi2Component, *const fmi2Byte, usize, *mut fmi2FMUstate) -> fmi2Status,
    get_directional_derivative: fmi2GetDirectionalDerivative: unsafe extern "C" fn(
        fmi2Component, *const fmi2ValueReference, usize, *const fmi2ValueReference, usize,
        *const fmi2Real, *mut fmi2Real) -> fmi2Status,
    set_real_input_derivatives: fmi2SetRealInputDerivatives: unsafe extern "C" fn(
        fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer, *const fmi2Real)
        -> fmi2Status,
    get_real_output_derivatives: fmi2GetRealOutputDerivatives: unsafe extern "C" fn(
        fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer, *mut fmi2Real)
        -> fmi2Status,
    do_step: fmi2DoStep:
        unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status,
    cancel_step: fmi2CancelStep: CompFn,
    get_status: fmi2GetStatus: StatusFn<fmi2Status>,
    get_real_status: fmi2GetRealStatus: StatusFn<fmi2Real>,
    get_integer_status: fmi2GetIntegerStatus: StatusFn<fmi2Integer>,
    get_boolean_status: fmi2GetBooleanStatus: StatusFn<fmi2Boolean>,
    get_string_status: fmi2GetStringStatus: StatusFn<fmi2String>,
    enter_event_mode: fmi2EnterEventMode: CompFn,
    new_discrete_states: fmi2NewDiscreteStates:
        unsafe extern "C" fn(fmi2Component, *mut combining_gear::fmi2::me::fmi2EventInfo) -> fmi2Status,
    enter_continuous_time_mode: fmi2EnterContinuousTimeMode: CompFn,
    completed_integrator_step: fmi2CompletedIntegratorStep: unsafe extern "C" fn(
        fmi2Component, fmi2Boolean, *mut fmi2Boolean, *mut fmi2Boolean) -> fmi2Status,
    set_time: fmi2SetTime: unsafe extern "C" fn(fmi2Component, fmi2Real) -> fmi2Status,
    set_continuous_states: fmi2SetContinuousStates:
        unsafe extern "C" fn(fmi2Component, *const fmi2Real, usize) -> fmi2Status,
    get_event_indicators: fmi2GetEventIndicators: VectorFn,
    get_continuous_states: fmi2GetContinuousStates: VectorFn,
    get_derivatives: fmi2GetDerivatives: VectorFn,
    get_nominals_of_continuous_states: fmi2GetNominalsOfContinuousStates: VectorFn,
}

impl Api {
    /// The exports of the linked rlib, made once per process (the cargo-fuzz targets call
    /// this for every input).
    pub fn linked_once() -> &'static Api {
        static API: OnceLock<Api> = OnceLock::new();
        API.get_or_init(Api::linked)
    }
}

/// The library to fuzz: `FUZZ_LIB=path` (e.g. `target/release/libcombining_gear.so`) or
/// the linked rlib.
pub fn api_from_env() -> Api {
    match std::env::var_os("FUZZ_LIB") {
        Some(p) if !p.is_empty() => Api::load(std::path::Path::new(&p))
            .unwrap_or_else(|e| panic!("FUZZ_LIB={}: {e}", p.to_string_lossy())),
        _ => Api::linked(),
    }
}
