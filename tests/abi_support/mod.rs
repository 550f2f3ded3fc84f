//! Helpers for the in-process ABI tests (`tests/abi.rs`): a log collector behind the
//! importer's logger, an owned FMU instance driven only through the `fmi2*` exports, and
//! snapshots of everything an instance holds, for "the rejected call changed nothing";
//! [`fmi3`], the log collector of the FMI 3.0 tests.
#![allow(dead_code)]

pub mod fmi3;

use crate::oracle;
use combining_gear::fmi2::boundary::Component;
use combining_gear::fmi2::types::*;
use combining_gear::fmi2::*;
use combining_gear::gear::{GearVar, GEAR_INFO, GEAR_VARIABLES};
use combining_gear::instance::{Function, State};
use combining_gear::variables::{Causality, Initial, ModelInfo, VarType, Variability, Variable};
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::{Arc, Mutex, MutexGuard};

#[allow(unused_imports)]
pub use fmi2Status::{fmi2Discard as DISCARD, fmi2Error as ERROR, fmi2OK as OK};

/// One mesh period at the default parameters `[s]` (the DefaultExperiment step).
pub const PERIOD: f64 = GEAR_INFO.default_experiment.2;

/// The five states an instance of this FMU can actually reach.
pub const REACHABLE: [State; 5] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::Terminated,
    State::Error,
];

/// Whether `f` may be called in `s` according to the crate's own mask.
pub fn allowed(f: Function, s: State) -> bool {
    f.allowed() & s.bit() != 0
}

/// Whether `f` may be called in `s` of a Model Exchange instance according to the crate.
pub fn allowed_in_model_exchange(f: Function, s: State) -> bool {
    f.allowed_in_model_exchange() & s.bit() != 0
}

/// The crate's state as a state of the standard's state machine ([`oracle::State`]).
pub fn standard_state(s: State) -> oracle::State {
    match s {
        State::Instantiated => oracle::State::Instantiated,
        State::InitializationMode => oracle::State::InitializationMode,
        State::StepComplete => oracle::State::StepComplete,
        State::StepFailed => oracle::State::StepFailed,
        State::StepCanceled => oracle::State::StepCanceled,
        State::Terminated => oracle::State::Terminated,
        State::Error => oracle::State::Error,
        State::EventMode => oracle::State::EventMode,
        State::ContinuousTimeMode => oracle::State::ContinuousTimeMode,
    }
}

/// The attributes of a variable of the crate's table, as the oracle knows them.
pub fn standard_attributes(v: &Variable) -> oracle::Attributes {
    oracle::Attributes {
        causality: match v.causality {
            Causality::Parameter => oracle::Causality::Parameter,
            Causality::CalculatedParameter => oracle::Causality::CalculatedParameter,
            Causality::Input => oracle::Causality::Input,
            Causality::Output => oracle::Causality::Output,
        },
        variability: match v.variability {
            Variability::Fixed => oracle::Variability::Fixed,
            Variability::Tunable => oracle::Variability::Tunable,
            Variability::Continuous => oracle::Variability::Continuous,
            Variability::Discrete => oracle::Variability::Discrete,
        },
        initial: v.initial.map(|i| match i {
            Initial::Exact => oracle::Initial::Exact,
            Initial::Calculated => oracle::Initial::Calculated,
        }),
    }
}

/// The crate's function as a function of the standard ([`oracle::Function`]), by its C name.
pub fn standard_function(f: Function) -> oracle::Function {
    oracle::Function::from_name(f.name())
        .unwrap_or_else(|| panic!("{} is not a function of the standard", f.name()))
}

// ---------------------------------------------------------------------------------------
// The logger
// ---------------------------------------------------------------------------------------

/// One call of the logger, as the importer received it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEntry {
    /// `instanceName` argument.
    pub instance: String,
    /// `status` argument.
    pub status: c_int,
    /// `category` argument.
    pub category: String,
    /// The format string (must be `"%s"`).
    pub format: String,
    /// The single argument after the format (read only when the format is `"%s"`).
    pub message: String,
}

/// Where the logger of one instance collects its messages; `componentEnvironment` points
/// here.
#[derive(Debug, Default)]
pub struct Collector(Mutex<Vec<LogEntry>>);

impl Collector {
    /// Everything collected so far.
    pub fn entries(&self) -> Vec<LogEntry> {
        self.lock().clone()
    }

    /// Removes and returns everything collected so far.
    pub fn take(&self) -> Vec<LogEntry> {
        std::mem::take(&mut *self.lock())
    }

    fn lock(&self) -> MutexGuard<'_, Vec<LogEntry>> {
        // A poisoned lock only means another test thread panicked; the data is still fine.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A C string argument as Rust text (`"<NULL>"` for NULL).
///
/// # Safety
/// `p` is NULL or a NUL-terminated string valid for the call.
unsafe fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        return "<NULL>".into();
    }
    // SAFETY: non-NULL and NUL-terminated per the caller's contract.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// The test logger: the variadic `fmi2CallbackLogger` with exactly one variadic argument,
/// the message (our FMU always calls `logger(env, name, status, category, "%s", msg)`).
///
/// # Safety
/// Called by the FMU with `env` pointing to a live [`Collector`] and valid C strings.
unsafe extern "C" fn collect(
    env: fmi2ComponentEnvironment,
    name: fmi2String,
    status: c_int,
    category: fmi2String,
    format: fmi2String,
    message: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: the FMU passes back the componentEnvironment we gave it: a pointer to the
    // Collector owned (through an Arc) by the `Fmu` that outlives the instance.
    let collector = unsafe { &*env.cast::<Collector>() };
    // SAFETY: the FMU passes NUL-terminated strings valid for the call.
    let format = unsafe { lossy(format) };
    let message = if format == "%s" {
        // SAFETY: with format "%s" the one variadic argument is a C string.
        unsafe { lossy(message) }
    } else {
        // Reading the argument would be undefined for any other format; the tests assert
        // that the format is always "%s".
        String::from("<not read: format is not \"%s\">")
    };
    let entry = LogEntry {
        // SAFETY: as above.
        instance: unsafe { lossy(name) },
        status,
        // SAFETY: as above.
        category: unsafe { lossy(category) },
        format,
        message,
    };
    collector.lock().push(entry);
}

/// The non-variadic signature of [`collect`].
type PlainLogger = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    c_int,
    fmi2String,
    fmi2String,
    *const c_char,
);

/// The variadic signature of `fmi2CallbackLogger`.
type VariadicLogger =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, c_int, fmi2String, fmi2String, ...);

/// [`collect`] as an `fmi2CallbackLogger`.
///
/// Stable Rust cannot define a C-variadic function, so the logger is declared with the
/// one variadic argument the FMU passes (the message for `"%s"`) as a sixth fixed
/// parameter and its pointer is transmuted to the variadic type. On the targets this
/// test binary is built for (see the `cfg` at the top of `tests/abi.rs`) a variadic call
/// passes its integer/pointer arguments exactly where a non-variadic callee expects them:
/// x86-64 System V (the first six INTEGER-class arguments in rdi, rsi, rdx, rcx, r8, r9;
/// the caller additionally sets %al to the number of vector registers used, which a
/// non-variadic callee ignores), Windows x64 (rcx, rdx, r8, r9, then the stack, the same
/// for both), and AArch64 Linux (AAPCS64 passes anonymous arguments like named ones,
/// x0–x7). Apple AArch64, which puts variadic arguments on the stack, is excluded.
pub fn logger() -> fmi2CallbackLogger {
    let plain: PlainLogger = collect;
    // SAFETY: both are `extern "C"` function pointers of the same size; per the
    // calling-convention argument above, calling `collect` through the variadic type with
    // six pointer/int arguments delivers each argument to the matching parameter, and
    // `collect` returns nothing, as the variadic type declares.
    Some(unsafe { std::mem::transmute::<PlainLogger, VariadicLogger>(plain) })
}

/// Callback functions with the test logger writing into `collector`.
pub fn callbacks(collector: &Arc<Collector>) -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: logger(),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: Arc::as_ptr(collector).cast_mut().cast::<c_void>(),
    }
}

/// The instantiation token this binary provides.
pub fn guid() -> CString {
    CString::new(GEAR_INFO.guid()).expect("GUID has no NUL")
}

// ---------------------------------------------------------------------------------------
// An instance
// ---------------------------------------------------------------------------------------

/// An `fmi2Component` that may be moved to another thread.
#[derive(Debug, Clone, Copy)]
pub struct Handle(pub fmi2Component);

// SAFETY: the FMU keeps no thread-local or global state, and `Slave: Send`; an instance
// may be driven from any thread as long as one thread at a time calls it (FMI 2.0
// §2.1.5). Every `Handle` is owned by one `Fmu`, which is used by one thread at a time
// (moving it needs `&mut`/ownership, and no `Fmu` method is called concurrently).
unsafe impl Send for Handle {}

/// The arguments of one `fmi2Instantiate` call.
#[derive(Debug, Clone)]
pub struct InstantiateArgs {
    /// `instanceName` (None: NULL).
    pub name: Option<CString>,
    /// `fmuType`.
    pub fmu_type: fmi2Type,
    /// `fmuGUID` (None: NULL).
    pub guid: Option<CString>,
    /// `loggingOn`.
    pub logging_on: bool,
}

impl InstantiateArgs {
    /// Valid arguments with instance name `name`.
    pub fn new(name: &str, logging_on: bool) -> Self {
        Self {
            name: Some(CString::new(name).expect("name has no NUL")),
            fmu_type: fmi2CoSimulation,
            guid: Some(guid()),
            logging_on,
        }
    }
}

/// Calls `fmi2Instantiate`; returns the component (maybe NULL) and the collected log.
pub fn instantiate_raw(args: &InstantiateArgs) -> (fmi2Component, Arc<Collector>) {
    let collector = Arc::new(Collector::default());
    let functions = callbacks(&collector);
    let location = c"file:///nonexistent/resources";
    // SAFETY: every pointer is NULL or a valid NUL-terminated string / callback struct
    // living for the call; the collector outlives the instance (the caller keeps the Arc).
    let c = unsafe {
        fmi2Instantiate(
            args.name.as_ref().map_or(null(), |s| s.as_ptr()),
            args.fmu_type,
            args.guid.as_ref().map_or(null(), |s| s.as_ptr()),
            location.as_ptr(),
            &functions,
            fmi2False,
            if args.logging_on { fmi2True } else { fmi2False },
        )
    };
    (c, collector)
}

/// An FMU instance, freed on drop, with its log.
#[derive(Debug)]
pub struct Fmu {
    handle: Handle,
    log: Arc<Collector>,
}

/// The signature of `fmi2GetReal`, `fmi2GetInteger` and `fmi2GetBoolean`.
type Getter<T> =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut T) -> fmi2Status;

/// Makes a Rust slice's pointer, but NULL for an empty slice, as many importers do.
fn ptr_or_null<T>(s: &[T]) -> *const T {
    if s.is_empty() {
        null()
    } else {
        s.as_ptr()
    }
}

impl Fmu {
    /// A new instance named `name`, `loggingOn = false`.
    pub fn new(name: &str) -> Self {
        Self::with_args(&InstantiateArgs::new(name, false))
    }

    /// A new instance from explicit arguments; panics if instantiation fails.
    pub fn with_args(args: &InstantiateArgs) -> Self {
        let (c, log) = instantiate_raw(args);
        assert!(
            !c.is_null(),
            "fmi2Instantiate failed: {:?}",
            log.lock().clone()
        );
        Self {
            handle: Handle(c),
            log,
        }
    }

    /// The raw component.
    pub fn c(&self) -> fmi2Component {
        self.handle.0
    }

    /// White-box peek at the instance behind the handle (state and time are not
    /// observable through FMI 2.0).
    fn component(&self) -> &Component {
        // SAFETY: `c` came from fmi2Instantiate (a Box<Component>) and is freed only on
        // drop; no FMI call is running on it while `&self` is borrowed here.
        unsafe { &*self.c().cast::<Component>() }
    }

    /// The state-machine state.
    pub fn state(&self) -> State {
        self.component().instance.state()
    }

    /// The current communication time `[s]`.
    pub fn time(&self) -> f64 {
        self.component().instance.time()
    }

    // --- log ---------------------------------------------------------------------------

    /// Everything logged so far.
    pub fn log(&self) -> Vec<LogEntry> {
        self.log.lock().clone()
    }

    /// Removes and returns everything logged so far.
    pub fn take_log(&self) -> Vec<LogEntry> {
        std::mem::take(&mut *self.log.lock())
    }

    /// Frees the instance (`fmi2FreeInstance`) and returns what it logged, including
    /// during the free.
    pub fn free(self) -> Vec<LogEntry> {
        let log = Arc::clone(&self.log);
        drop(self);
        log.entries()
    }

    /// Whether one message contains all of `parts`.
    pub fn logged(&self, parts: &[&str]) -> bool {
        self.log
            .lock()
            .iter()
            .any(|e| parts.iter().all(|p| e.message.contains(p)))
    }

    /// Panics unless one message contains all of `parts`.
    #[track_caller]
    pub fn assert_logged(&self, parts: &[&str]) {
        assert!(
            self.logged(parts),
            "no log message contains all of {parts:?}; log: {:#?}",
            self.log()
        );
    }

    // --- life cycle --------------------------------------------------------------------

    /// `fmi2SetupExperiment`.
    pub fn setup(&self, start: f64, stop: Option<f64>) -> fmi2Status {
        // SAFETY: live component.
        unsafe {
            fmi2SetupExperiment(
                self.c(),
                fmi2False,
                0.0,
                start,
                if stop.is_some() { fmi2True } else { fmi2False },
                stop.unwrap_or(0.0),
            )
        }
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_init(&self) -> fmi2Status {
        // SAFETY: live component.
        unsafe { fmi2EnterInitializationMode(self.c()) }
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_init(&self) -> fmi2Status {
        // SAFETY: live component.
        unsafe { fmi2ExitInitializationMode(self.c()) }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&self) -> fmi2Status {
        // SAFETY: live component.
        unsafe { fmi2Terminate(self.c()) }
    }

    /// `fmi2Reset`.
    pub fn reset(&self) -> fmi2Status {
        // SAFETY: live component.
        unsafe { fmi2Reset(self.c()) }
    }

    /// `fmi2DoStep`.
    pub fn do_step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: live component.
        unsafe { fmi2DoStep(self.c(), t, h, fmi2False) }
    }

    /// `fmi2DoStep` from the current time.
    pub fn step(&self, h: f64) -> fmi2Status {
        self.do_step(self.time(), h)
    }

    /// `fmi2SetDebugLogging` with category names.
    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> fmi2Status {
        let owned: Vec<CString> = categories
            .iter()
            .map(|s| CString::new(*s).expect("no NUL"))
            .collect();
        let ptrs: Vec<fmi2String> = owned.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: `ptrs` holds `len` valid C strings (or is empty and NULL).
        unsafe {
            fmi2SetDebugLogging(
                self.c(),
                if on { fmi2True } else { fmi2False },
                ptrs.len(),
                ptr_or_null(&ptrs),
            )
        }
    }

    /// Setup (start 0, stop as given), enter initialization mode.
    pub fn to_init(&self, stop: Option<f64>) {
        assert_eq!(self.setup(0.0, stop), OK);
        assert_eq!(self.enter_init(), OK);
    }

    /// Setup, enter and exit initialization: StepComplete at t = 0.
    pub fn initialize(&self) {
        self.to_init(None);
        assert_eq!(self.exit_init(), OK, "{:#?}", self.log());
    }

    /// `n` steps of `h`, each must succeed.
    #[track_caller]
    pub fn steps(&self, n: usize, h: f64) {
        for _ in 0..n {
            let status = self.step(h);
            assert_eq!(status, OK, "fmi2DoStep failed: {:#?}", self.log());
        }
    }

    /// Brings a fresh instance into `target` (Error by a diverging step).
    pub fn reach(&self, target: State) {
        assert_eq!(self.state(), State::Instantiated);
        match target {
            State::Instantiated => {}
            State::InitializationMode => self.to_init(None),
            State::StepComplete => {
                self.initialize();
                self.steps(2, PERIOD);
            }
            State::Terminated => {
                self.initialize();
                self.steps(2, PERIOD);
                assert_eq!(self.terminate(), OK);
            }
            State::Error => {
                self.initialize();
                self.steps(2, PERIOD);
                assert_eq!(self.diverge(), ERROR);
            }
            s => panic!("state {s} is not reachable"),
        }
        assert_eq!(self.state(), target);
    }

    /// A new instance in state `target`.
    pub fn in_state(name: &str, target: State) -> Self {
        let f = Self::new(name);
        f.reach(target);
        f
    }

    /// From StepComplete: a load torque no bearing can hold drives the dimensionless
    /// states past the FMU's divergence limit (1e8) within one step. Returns the status
    /// of that step.
    pub fn diverge(&self) -> fmi2Status {
        assert_eq!(self.set_real(&[GearVar::TL as u32], &[DIVERGING_TL]), OK);
        self.step(PERIOD)
    }

    // --- values ------------------------------------------------------------------------

    /// `fmi2SetReal`.
    pub fn set_real(&self, vr: &[u32], value: &[f64]) -> fmi2Status {
        assert_eq!(vr.len(), value.len());
        // SAFETY: both arrays hold `len` elements (NULL only when empty).
        unsafe { fmi2SetReal(self.c(), ptr_or_null(vr), vr.len(), ptr_or_null(value)) }
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&self, vr: &[u32], value: &[i32]) -> fmi2Status {
        assert_eq!(vr.len(), value.len());
        // SAFETY: both arrays hold `len` elements (NULL only when empty).
        unsafe { fmi2SetInteger(self.c(), ptr_or_null(vr), vr.len(), ptr_or_null(value)) }
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&self, vr: &[u32], value: &[fmi2Boolean]) -> fmi2Status {
        assert_eq!(vr.len(), value.len());
        // SAFETY: both arrays hold `len` elements (NULL only when empty).
        unsafe { fmi2SetBoolean(self.c(), ptr_or_null(vr), vr.len(), ptr_or_null(value)) }
    }

    /// A getter of `vr.len()` values into slots holding `fill`: the values, or the status
    /// of the failed call.
    fn get<T: Clone>(&self, vr: &[u32], fill: T, get: Getter<T>) -> Result<Vec<T>, fmi2Status> {
        let mut out = vec![fill; vr.len()];
        // SAFETY: both arrays hold `len` elements; `get` writes values of type T.
        let s = unsafe { get(self.c(), vr.as_ptr(), vr.len(), out.as_mut_ptr()) };
        if s == OK {
            Ok(out)
        } else {
            Err(s)
        }
    }

    /// `fmi2GetReal`: the values, or the status of the failed call.
    pub fn get_real(&self, vr: &[u32]) -> Result<Vec<f64>, fmi2Status> {
        self.get(vr, f64::from_bits(0x7ff8_dead_beef_0000), fmi2GetReal)
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&self, vr: &[u32]) -> Result<Vec<i32>, fmi2Status> {
        self.get(vr, i32::MIN, fmi2GetInteger)
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&self, vr: &[u32]) -> Result<Vec<fmi2Boolean>, fmi2Status> {
        self.get(vr, -7, fmi2GetBoolean)
    }

    /// One Real variable; panics if it cannot be read.
    #[track_caller]
    pub fn real(&self, v: GearVar) -> f64 {
        self.get_real(&[v as u32]).expect("fmi2GetReal")[0]
    }

    /// One Integer variable.
    #[track_caller]
    pub fn integer(&self, v: GearVar) -> i32 {
        self.get_integer(&[v as u32]).expect("fmi2GetInteger")[0]
    }

    /// `fmi2SetReal` of one variable.
    pub fn set(&self, v: GearVar, x: f64) -> fmi2Status {
        self.set_real(&[v as u32], &[x])
    }

    /// `fmi2SetInteger` of one variable.
    pub fn set_int(&self, v: GearVar, x: i32) -> fmi2Status {
        self.set_integer(&[v as u32], &[x])
    }

    /// A new SpurGearPair instance (the same binary, the other GUID), `loggingOn = false`.
    pub fn spur(name: &str) -> Self {
        let mut args = InstantiateArgs::new(name, false);
        args.guid = Some(CString::new(combining_gear::spur::SPUR_INFO.guid()).expect("GUID"));
        Self::with_args(&args)
    }

    /// The bits of every Real and Integer variable of the model `info` describes (recorder
    /// outputs included), for bit-identical comparisons of either model.
    pub fn values_of(&self, info: &ModelInfo) -> Vec<u64> {
        let reals = self
            .get_real(&vrs_in(info, VarType::Real))
            .expect("fmi2GetReal");
        let ints = self
            .get_integer(&vrs_in(info, VarType::Integer))
            .expect("fmi2GetInteger");
        reals
            .iter()
            .map(|x| x.to_bits())
            .chain(ints.iter().map(|&i| i as u32 as u64))
            .collect()
    }

    /// The bits of every Real and Integer variable of CombiningGear, for bit-identical
    /// comparisons.
    pub fn outputs(&self) -> Vec<u64> {
        self.values_of(&GEAR_INFO)
    }

    // --- FMU state ---------------------------------------------------------------------

    /// `fmi2GetFMUstate` into a new handle.
    #[track_caller]
    pub fn get_state(&self) -> fmi2FMUstate {
        let mut s: fmi2FMUstate = null_mut();
        // SAFETY: `s` is a valid out-pointer holding NULL.
        let status = unsafe { fmi2GetFMUstate(self.c(), &mut s) };
        assert_eq!(status, OK, "fmi2GetFMUstate: {:#?}", self.log());
        assert!(!s.is_null());
        s
    }

    /// `fmi2SetFMUstate`.
    pub fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        // SAFETY: `s` is a live handle from this library (or NULL, which is checked).
        unsafe { fmi2SetFMUstate(self.c(), s) }
    }

    /// `fmi2FreeFMUstate`; the handle must become NULL.
    #[track_caller]
    pub fn free_state(&self, mut s: fmi2FMUstate) {
        // SAFETY: `s` is a live handle from this library, freed once here.
        let status = unsafe { fmi2FreeFMUstate(self.c(), &mut s) };
        assert_eq!(status, OK);
        assert!(s.is_null(), "fmi2FreeFMUstate must set the handle to NULL");
    }

    /// `fmi2SerializedFMUstateSize` + `fmi2SerializeFMUstate`.
    #[track_caller]
    pub fn serialize(&self, s: fmi2FMUstate) -> Vec<u8> {
        let mut size = 0usize;
        // SAFETY: live handle, valid out-pointer.
        let status = unsafe { fmi2SerializedFMUstateSize(self.c(), s, &mut size) };
        assert_eq!(status, OK, "{:#?}", self.log());
        let mut bytes = vec![0u8; size];
        // SAFETY: `bytes` has room for `size` bytes.
        let status = unsafe {
            fmi2SerializeFMUstate(self.c(), s, bytes.as_mut_ptr().cast::<fmi2Byte>(), size)
        };
        assert_eq!(status, OK, "{:#?}", self.log());
        bytes
    }

    /// `fmi2DeSerializeFMUstate` into a new handle.
    pub fn deserialize(&self, bytes: &[u8]) -> Result<fmi2FMUstate, fmi2Status> {
        let mut s: fmi2FMUstate = null_mut();
        // SAFETY: `bytes` holds `len` bytes; `s` is a valid out-pointer holding NULL.
        let status = unsafe {
            fmi2DeSerializeFMUstate(
                self.c(),
                bytes.as_ptr().cast::<fmi2Byte>(),
                bytes.len(),
                &mut s,
            )
        };
        if status == OK {
            assert!(!s.is_null());
            Ok(s)
        } else {
            assert!(s.is_null(), "a rejected state must not produce a handle");
            Err(status)
        }
    }

    /// The serialized form of the current state (get, serialize, free).
    pub fn state_bytes(&self) -> Vec<u8> {
        let s = self.get_state();
        let bytes = self.serialize(s);
        self.free_state(s);
        bytes
    }

    /// Deserializes `bytes` and restores them into this instance.
    #[track_caller]
    pub fn restore_bytes(&self, bytes: &[u8]) {
        let s = self.deserialize(bytes).expect("fmi2DeSerializeFMUstate");
        assert_eq!(self.set_state(s), OK, "{:#?}", self.log());
        self.free_state(s);
    }

    /// Everything observable about the instance (see [`Snapshot`]), over the variables of
    /// its model. Logs nothing.
    pub fn snapshot(&self) -> Snapshot {
        let state = self.state();
        let readable = standard_state(state).readable();
        let info = self.component().instance.info();
        let names = |ty: VarType| -> Vec<&'static str> {
            info.variables
                .iter()
                .filter(|v| v.ty == ty)
                .map(|v| v.name)
                .collect()
        };
        let values = readable.then(|| {
            let reals = self
                .get_real(&vrs_in(info, VarType::Real))
                .expect("get reals");
            let ints = self
                .get_integer(&vrs_in(info, VarType::Integer))
                .expect("get ints");
            let bools = self
                .get_boolean(&vrs_in(info, VarType::Boolean))
                .expect("get bools");
            Values {
                reals: names(VarType::Real)
                    .into_iter()
                    .zip(reals.iter().map(|x| x.to_bits()))
                    .collect(),
                integers: names(VarType::Integer).into_iter().zip(ints).collect(),
                booleans: names(VarType::Boolean).into_iter().zip(bools).collect(),
            }
        });
        Snapshot {
            state,
            time: self.time().to_bits(),
            values,
            serialized: self.state_bytes(),
        }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: the component is live and freed exactly once, here; the collector (held
        // by `self.log`) is dropped after this, so a log call during free finds it.
        unsafe { fmi2FreeInstance(self.c()) };
    }
}

/// A load torque `[N·m]` that makes any trajectory diverge in one mesh period.
pub const DIVERGING_TL: f64 = 1e15;

/// All value references of one type of the model `info` describes, in table order.
pub fn vrs_in(info: &ModelInfo, ty: VarType) -> Vec<u32> {
    info.variables
        .iter()
        .filter(|v| v.ty == ty)
        .map(|v| v.vr)
        .collect()
}

/// All value references of one type of CombiningGear, in table order.
pub fn vrs_of(ty: VarType) -> Vec<u32> {
    vrs_in(&GEAR_INFO, ty)
}

/// All names of one type, in table order.
pub fn names_of(ty: VarType) -> Vec<&'static str> {
    GEAR_VARIABLES
        .iter()
        .filter(|v| v.ty == ty)
        .map(|v| v.name)
        .collect()
}

/// Every variable value, bit for bit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Values {
    /// Real variables as `f64::to_bits`.
    pub reals: Vec<(&'static str, u64)>,
    /// Integer variables.
    pub integers: Vec<(&'static str, i32)>,
    /// Boolean variables.
    pub booleans: Vec<(&'static str, fmi2Boolean)>,
}

/// Everything observable about an instance: state, time, every variable (where the state
/// allows reading them) and the serialized FMU state (which holds the complete instance,
/// solver counters included).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Snapshot {
    /// State-machine state.
    pub state: State,
    /// Communication time bits.
    pub time: u64,
    /// Variables, when readable.
    pub values: Option<Values>,
    /// `fmi2SerializeFMUstate` bytes.
    pub serialized: Vec<u8>,
}

// ---------------------------------------------------------------------------------------
// The serialized format, for forging corrupted states
// ---------------------------------------------------------------------------------------

/// Header: magic (4), version (4), GUID hash (8), payload length (8).
pub const HEADER_LEN: usize = 24;
/// Offset of the instance state code (i32) in a serialized state.
pub const STATE_CODE_AT: usize = HEADER_LEN;
/// Offset of the communication time (f64).
pub const TIME_AT: usize = HEADER_LEN + 4;
/// Offset of `m1` (f64): after state code, 4 times, z1, z3, mn, alpha_n, beta.
pub const M1_AT: usize = HEADER_LEN + 4 + 32 + 8 + 24;

/// FNV-1a 64 over `bytes` (the checksum and GUID hash of the format).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    combining_gear::variables::fnv1a64(bytes, 0xcbf2_9ce4_8422_2325)
}

/// Recomputes the trailing checksum after an edit, so a forged state passes it (bytes too
/// short to hold a checksum are left as they are).
pub fn reseal(bytes: &mut [u8]) {
    if bytes.len() < 8 {
        return;
    }
    let n = bytes.len() - 8;
    let sum = fnv1a(&bytes[..n]);
    bytes[n..].copy_from_slice(&sum.to_le_bytes());
}

/// The serialized bytes without the state code and checksum (which differ between the
/// state before a failed step and the Error state after it).
pub fn without_state_code(bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes[..bytes.len() - 8].to_vec();
    b[STATE_CODE_AT..STATE_CODE_AT + 4].fill(0);
    b
}

// ---------------------------------------------------------------------------------------
// Shared by the state-machine and refusal tests of both interfaces
// ---------------------------------------------------------------------------------------

/// One state-dependent export called with valid arguments, and the status it returns
/// when the call is allowed.
pub struct Call {
    /// The function called.
    pub function: Function,
    /// The call, on a live instance.
    pub call: fn(&Fmu) -> fmi2Status,
    /// What it returns where the standard allows it.
    pub when_allowed: fmi2Status,
}

impl Call {
    /// A row of a call table.
    pub fn new(function: Function, call: fn(&Fmu) -> fmi2Status, when_allowed: fmi2Status) -> Self {
        Call {
            function,
            call,
            when_allowed,
        }
    }
}

/// The call returns `status`, exactly one logStatusError message is logged and it contains
/// `parts`, and the instance is bit-identical before and after (the Model Exchange tests;
/// `tests/abi.rs` has a form that allows further messages).
pub fn assert_rejected_once(
    f: &Fmu,
    status: fmi2Status,
    parts: &[&str],
    call: impl FnOnce(&Fmu) -> fmi2Status,
) {
    let before = f.snapshot();
    f.take_log();
    let got = call(f);
    let log = f.take_log();
    assert_eq!(
        got, status,
        "expected {status:?} for {parts:?}; log: {log:#?}"
    );
    let errors: Vec<_> = log
        .iter()
        .filter(|e| e.category == "logStatusError")
        .collect();
    assert_eq!(errors.len(), 1, "one message per refused call: {log:#?}");
    assert!(
        parts.iter().all(|p| errors[0].message.contains(p)),
        "{parts:?} not in {:?}",
        errors[0].message
    );
    assert_eq!(errors[0].format, "%s");
    assert_eq!(
        before,
        f.snapshot(),
        "the rejected call ({parts:?}) changed the instance"
    );
}
