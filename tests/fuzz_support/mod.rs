//! A model-based fuzzer of the FMI 2.0 Co-Simulation C ABI (issue 5, point 1).
//!
//! Random call sequences over all 34 `fmi2*` exports with random arguments — valid and
//! unknown value references, wrong types, NaN, ±∞, huge and tiny step sizes, zero counts
//! and NULL arrays, wrong communication points, random, truncated, bit-flipped and forged
//! (re-checksummed) serialized states, several instances of both models interleaved —
//! driven through a table of function pointers ([`Api`]): either the exports linked from
//! the rlib, or those of a shared library loaded with `libloading` (the packaged binary).
//!
//! Beside the FMU runs a *reference*: per instance the FMI 2.0 Co-Simulation state
//! (written from the standard's state table, FMI 2.0 §4.2.4, not from `src/`), the times
//! the standard defines (start, stop, current, last successful), the enabled log
//! categories; per FMU-state handle what it holds. From the reference and the variable
//! table (type, causality, variability, `initial`, range) each call's status is
//! predicted. After every call it is checked that
//! - the status is the predicted one (for a valid `fmi2DoStep`: ok, refused for too many
//!   substeps where the documented limit may apply, or failed into the Error state);
//! - a refused call changed nothing: not the state-machine state, not the times, not a
//!   single bit of any variable (every Real, Integer and Boolean is read) or of the
//!   serialized FMU state; a failed step restored the state before it;
//! - the state and times in the serialized state are the reference's;
//! - every readable Real is finite and `phase` lies in [0, 2π);
//! - every state the FMU saves deserializes again, restoring a saved state reproduces it
//!   bit for bit, and a state handle that was refused is left as it was;
//! - getters fill every value or none, `fmi2SerializeFMUstate` writes exactly the state's
//!   bytes, status functions write only on success;
//! - the log: every message through `"%s"`, in an enabled category, from the right
//!   instance, exactly one `logStatusError` message per refused call while that category is
//!   on and none for a successful one, never a caught panic ("internal error");
//! - calls on one instance leave every other instance as it was;
//! - no call takes longer than the hang limit (a watchdog thread aborts the process and
//!   prints the call).
//!
//! A violation panics with the seed, the call number, the call and the calls before it.
//! The choices come from a [`Source`]: a seeded PRNG ([`Rng`]) for the cargo tests and
//! `scripts/fuzz`, or the bytes of a libFuzzer input ([`Bytes`]) for the cargo-fuzz targets
//! in `tests/fuzz/`.
#![allow(dead_code, clippy::too_many_lines)]

use crate::abi_support::{callbacks, Collector, LogEntry};
use combining_gear::fmi2::types::*;
use combining_gear::gear::GEAR_INFO;
use combining_gear::spur::SPUR_INFO;
use combining_gear::variables::{
    Bound, Causality, Initial, ModelInfo, Start, VarType, Variability, Variable,
};
use std::collections::VecDeque;
use std::ffi::{c_char, CStr, CString};
use std::fmt::Write as _;
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use fmi2Status::{fmi2Discard as DISCARD, fmi2Error as ERROR, fmi2OK as OK};

// ---------------------------------------------------------------------------------------
// The exports, as function pointers
// ---------------------------------------------------------------------------------------

type CompFn = unsafe extern "C" fn(fmi2Component) -> fmi2Status;
type GetFn<T> =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut T) -> fmi2Status;
type SetFn<T> =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const T) -> fmi2Status;
type StatusFn<T> = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut T) -> fmi2Status;

macro_rules! api {
    ($($field:ident: $sym:ident: $ty:ty),* $(,)?) => {
        /// The 34 exports of one copy of the library.
        pub struct Api {
            $(#[allow(missing_docs)] pub $field: $ty,)*
            /// What the pointers point into (for messages).
            pub label: String,
            _lib: Option<libloading::Library>,
        }

        impl Api {
            /// The exports linked into this test binary from the rlib.
            pub fn linked() -> Self {
                Self {
                    $($field: combining_gear::fmi2::$sym,)*
                    label: "the rlib linked into the test".into(),
                    _lib: None,
                }
            }

            /// The exports of the shared library at `path` (e.g. the packaged FMU binary).
            pub fn load(path: &std::path::Path) -> Result<Self, libloading::Error> {
                // SAFETY: loading runs the library's initialisers; ours has none beyond the
                // Rust runtime's. Each symbol is looked up under its C name and given the
                // signature of the FMI 2.0 headers, which the library's exports have (the
                // same declarations as `combining_gear::fmi2`); the Library is kept in the
                // struct, so the pointers stay valid as long as the Api lives.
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

api! {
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
}

// ---------------------------------------------------------------------------------------
// The functions and the standard's state table
// ---------------------------------------------------------------------------------------

/// The 34 functions of the FMI 2.0 Co-Simulation API.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum F {
    GetTypesPlatform,
    GetVersion,
    SetDebugLogging,
    Instantiate,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

impl F {
    /// All of them, in the order of the standard's header.
    pub const ALL: [F; 34] = {
        use F::*;
        [
            GetTypesPlatform,
            GetVersion,
            SetDebugLogging,
            Instantiate,
            FreeInstance,
            SetupExperiment,
            EnterInitializationMode,
            ExitInitializationMode,
            Terminate,
            Reset,
            GetReal,
            GetInteger,
            GetBoolean,
            GetString,
            SetReal,
            SetInteger,
            SetBoolean,
            SetString,
            GetFMUstate,
            SetFMUstate,
            FreeFMUstate,
            SerializedFMUstateSize,
            SerializeFMUstate,
            DeSerializeFMUstate,
            GetDirectionalDerivative,
            SetRealInputDerivatives,
            GetRealOutputDerivatives,
            DoStep,
            CancelStep,
            GetStatus,
            GetRealStatus,
            GetIntegerStatus,
            GetBooleanStatus,
            GetStringStatus,
        ]
    };

    /// The C name.
    pub fn name(self) -> String {
        format!("fmi2{self:?}")
    }

    fn index(self) -> usize {
        self as usize
    }

    /// The position in [`F::ALL`] (and in the per-function counters).
    pub fn index_pub(self) -> usize {
        self as usize
    }
}

/// The states of the Co-Simulation state machine this FMU can be in (`fmi2StepFailed` and
/// `fmi2StepCanceled` need `fmi2Discard` from `fmi2DoStep` or asynchronous steps, neither
/// of which this FMU has). The codes are those of the serialized format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum St {
    /// After instantiation or reset.
    Instantiated = 0,
    /// Between enter and exit of initialization mode.
    InitializationMode = 1,
    /// Ready for a step.
    StepComplete = 2,
    /// After fmi2Terminate.
    Terminated = 5,
    /// After a failed step.
    Error = 6,
}

impl St {
    fn from_code(c: i32) -> Option<St> {
        Some(match c {
            0 => St::Instantiated,
            1 => St::InitializationMode,
            2 => St::StepComplete,
            5 => St::Terminated,
            6 => St::Error,
            _ => return None,
        })
    }
    /// Whether variables may be read (FMI 2.0 §4.2.4: every state after initialization
    /// mode was entered).
    fn readable(self) -> bool {
        !matches!(self, St::Instantiated)
    }
}

/// Whether `f` may be called in `s`: FMI 2.0 §4.2.4 (the Co-Simulation state table; the
/// same sets as the Modelica Reference FMUs' masks), for the states this FMU reaches.
pub fn standard_allows(f: F, s: St) -> bool {
    use St::*;
    use F::*;
    let states: &[St] = match f {
        GetTypesPlatform | GetVersion | Instantiate => return true,
        SetDebugLogging
        | FreeInstance
        | Reset
        | GetFMUstate
        | SetFMUstate
        | FreeFMUstate
        | SerializedFMUstateSize
        | SerializeFMUstate
        | DeSerializeFMUstate => &[
            Instantiated,
            InitializationMode,
            StepComplete,
            Terminated,
            Error,
        ],
        SetupExperiment | EnterInitializationMode => &[Instantiated],
        ExitInitializationMode => &[InitializationMode],
        Terminate | DoStep => &[StepComplete],
        GetReal | GetInteger | GetBoolean | GetString | GetDirectionalDerivative => {
            &[InitializationMode, StepComplete, Terminated, Error]
        }
        SetReal | SetInteger | SetBoolean | SetString | SetRealInputDerivatives => {
            &[Instantiated, InitializationMode, StepComplete]
        }
        GetRealOutputDerivatives => &[StepComplete, Terminated, Error],
        CancelStep => &[],
        GetStatus | GetRealStatus | GetIntegerStatus | GetBooleanStatus | GetStringStatus => {
            &[StepComplete, Terminated]
        }
    };
    states.contains(&s)
}

/// Whether `fmi2Set*` may change `v` in state `s` (FMI 2.0 §4.2.4 and the table of
/// causality/variability/initial: before initialization ends, every variable with an exact
/// start value and every input; in StepComplete, inputs and tunable parameters).
pub fn settable_in(v: &Variable, s: St) -> bool {
    let before_init = matches!(s, St::Instantiated | St::InitializationMode);
    match v.causality {
        Causality::CalculatedParameter => false,
        Causality::Input => true,
        Causality::Output => before_init && v.initial == Some(Initial::Exact),
        Causality::Parameter => before_init || v.variability == Variability::Tunable,
    }
}

/// Whether `x` is in the documented range of `v` (MODEL.md, the variable table: closed or
/// open ends; NaN and ±∞ never).
pub fn in_range(v: &Variable, x: f64) -> bool {
    if !x.is_finite() {
        return false;
    }
    let lo = match v.range.min {
        Bound::None => true,
        Bound::Inclusive(m) => x >= m,
        Bound::Exclusive(m) => x > m,
    };
    let hi = match v.range.max {
        Bound::None => true,
        Bound::Inclusive(m) => x <= m,
        Bound::Exclusive(m) => x < m,
    };
    lo && hi
}

// ---------------------------------------------------------------------------------------
// Sources of choices
// ---------------------------------------------------------------------------------------

/// Where the fuzzer's choices come from.
pub trait Source {
    /// 64 random bits.
    fn next_u64(&mut self) -> u64;
    /// A number in `0..n` (n > 0).
    fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
    /// Whether the source has run dry (a libFuzzer input is used up).
    fn exhausted(&self) -> bool {
        false
    }
    /// Up to `n` raw bytes.
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next_u64() as u8).collect()
    }
}

/// SplitMix64 (Steele, Lea, Flood, "Fast splittable pseudorandom number generators",
/// OOPSLA 2014): small, seedable, good enough to choose calls.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
}

impl Source for Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// The bytes of a libFuzzer input as choices: each choice takes as few bytes as it needs,
/// so that the fuzzer's mutations stay local; past the end everything is 0.
#[derive(Debug, Clone)]
pub struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
    dry: bool,
}

impl<'a> Bytes<'a> {
    /// Choices from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self {
            data,
            pos: 0,
            dry: false,
        }
    }
    fn take(&mut self, n: usize) -> u64 {
        let mut v = 0u64;
        for k in 0..n {
            let b = match self.data.get(self.pos) {
                Some(&b) => b,
                None => {
                    self.dry = true;
                    0
                }
            };
            self.pos += 1;
            v |= u64::from(b) << (8 * k);
        }
        v
    }
}

impl Source for Bytes<'_> {
    fn next_u64(&mut self) -> u64 {
        self.take(8)
    }
    fn below(&mut self, n: u64) -> u64 {
        let k = if n <= 1 << 8 {
            1
        } else if n <= 1 << 16 {
            2
        } else {
            8
        };
        self.take(k) % n
    }
    fn exhausted(&self) -> bool {
        self.dry
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        let end = (self.pos + n).min(self.data.len());
        let out = self.data.get(self.pos..end).unwrap_or(&[]).to_vec();
        self.pos = end;
        if out.len() < n {
            self.dry = true;
        }
        out
    }
}

// ---------------------------------------------------------------------------------------
// The hang watchdog
// ---------------------------------------------------------------------------------------

/// One fuzzer's current call, as the watchdog sees it.
#[derive(Debug, Default)]
struct Beat {
    /// Milliseconds since the watchdog's epoch when the running call started; 0: idle.
    started: AtomicU64,
    /// The running call.
    what: Mutex<String>,
}

struct Watchdog {
    epoch: Instant,
    beats: Mutex<Vec<Arc<Beat>>>,
}

/// Seconds one call may take before the watchdog aborts the process
/// (`FUZZ_HANG_SECONDS`, default 180: the FMU allows one call about a minute of work — 2.5e8
/// fixed substeps, or as many vector-field evaluations with varying steps — which takes
/// 55–65 s on the 2-core machine the tests were written on).
pub fn hang_limit() -> Duration {
    let s = std::env::var("FUZZ_HANG_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(180.0);
    Duration::from_secs_f64(s)
}

fn watchdog() -> &'static Watchdog {
    static W: OnceLock<Watchdog> = OnceLock::new();
    W.get_or_init(|| {
        let limit = hang_limit();
        std::thread::Builder::new()
            .name("fuzz-watchdog".into())
            .spawn(move || loop {
                std::thread::sleep(Duration::from_millis(250));
                let w = watchdog();
                let now = w.epoch.elapsed().as_millis() as u64;
                let beats = w.beats.lock().unwrap_or_else(|e| e.into_inner());
                for b in beats.iter() {
                    let t = b.started.load(Ordering::Relaxed);
                    if t != 0 && now.saturating_sub(t) > limit.as_millis() as u64 {
                        let what = b.what.lock().unwrap_or_else(|e| e.into_inner());
                        // Straight to the file descriptor: the test harness captures
                        // eprintln!, and what it captured is lost when the process aborts.
                        use std::io::Write as _;
                        let _ = writeln!(
                            std::io::stderr(),
                            "fuzz watchdog: HANG: one call has run for more than {limit:?}:\n{what}"
                        );
                        std::process::abort();
                    }
                }
            })
            .expect("spawn the watchdog");
        Watchdog {
            epoch: Instant::now(),
            beats: Mutex::new(Vec::new()),
        }
    })
}

// ---------------------------------------------------------------------------------------
// Models, instances, handles, snapshots
// ---------------------------------------------------------------------------------------

/// What the fuzzer knows of one model.
#[derive(Debug, Clone)]
pub struct Model {
    /// The model description.
    pub info: &'static ModelInfo,
    guid: CString,
    guid_hash: u64,
    reals: Vec<u32>,
    ints: Vec<u32>,
    bools: Vec<u32>,
    /// Index of `phase` in `reals`.
    phase: usize,
    /// Serialized state of a fresh instance.
    fresh: Vec<u8>,
}

impl Model {
    fn new(info: &'static ModelInfo) -> Self {
        let of = |t: VarType| -> Vec<u32> {
            info.variables
                .iter()
                .filter(|v| v.ty == t)
                .map(|v| v.vr)
                .collect()
        };
        let reals = of(VarType::Real);
        let phase_vr = info.by_name("phase").expect("a phase output").vr;
        let guid = info.guid();
        Self {
            info,
            guid_hash: combining_gear::variables::fnv1a64(guid.as_bytes(), FNV_BASIS),
            guid: CString::new(guid).expect("GUID without NUL"),
            phase: reals.iter().position(|&v| v == phase_vr).expect("phase"),
            reals,
            ints: of(VarType::Integer),
            bools: of(VarType::Boolean),
            fresh: Vec::new(),
        }
    }
    fn var(&self, name: &str) -> &'static Variable {
        self.info.by_name(name).expect("variable of the model")
    }
}

const FNV_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
/// Serialized-state layout (the documented envelope): magic, version, GUID hash, payload
/// length, then the instance fields: state code (i32) and four times (f64).
const HEADER: usize = 24;
const CODE_AT: usize = HEADER;
const TIME_AT: usize = HEADER + 4;
const FIELDS_END: usize = HEADER + 4 + 32;

/// The instance fields the standard defines, as the reference keeps them.
#[derive(Debug, Clone, Copy)]
struct Fields {
    st: St,
    time: f64,
    start: f64,
    stop: Option<f64>,
    last: f64,
}

impl Fields {
    const FRESH: Fields = Fields {
        st: St::Instantiated,
        time: 0.0,
        start: 0.0,
        stop: None,
        last: 0.0,
    };

    /// The fields as serialized (the stop time NaN when not defined).
    fn words(&self) -> [u64; 4] {
        [
            self.time.to_bits(),
            self.start.to_bits(),
            self.stop.unwrap_or(f64::NAN).to_bits(),
            self.last.to_bits(),
        ]
    }

    /// The fields of a serialized state (None if the bytes are too short or the code is not
    /// a state of this FMU).
    fn of_bytes(b: &[u8]) -> Option<Fields> {
        if b.len() < FIELDS_END + 8 {
            return None;
        }
        let code = i32::from_le_bytes(b[CODE_AT..CODE_AT + 4].try_into().ok()?);
        let word = |k: usize| -> f64 {
            let at = TIME_AT + 8 * k;
            f64::from_le_bytes(b[at..at + 8].try_into().unwrap_or([0; 8]))
        };
        let stop = word(2);
        Some(Fields {
            st: St::from_code(code)?,
            time: word(0),
            start: word(1),
            stop: (!stop.is_nan()).then_some(stop),
            last: word(3),
        })
    }

    fn same(&self, other: &Fields) -> bool {
        self.st == other.st && self.words() == other.words()
    }
}

/// Every variable value, bit for bit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Values {
    reals: Vec<u64>,
    ints: Vec<i32>,
    bools: Vec<i32>,
}

/// Everything observable about an instance: its serialized state (which holds the
/// complete instance) and, where the state allows reading, every variable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Snap {
    bytes: Vec<u8>,
    values: Option<Values>,
}

/// A live instance and the reference's view of it.
struct Inst {
    c: fmi2Component,
    model: usize,
    /// The name the logger reports.
    name: String,
    log: Arc<Collector>,
    logger: bool,
    /// Enabled log categories (bit k: `CATEGORIES[k]`).
    enabled: u8,
    f: Fields,
    /// The snapshot after the last call on this instance (for the isolation check).
    last: Option<Snap>,
}

/// A live FMU-state handle and what it holds.
struct Saved {
    ptr: fmi2FMUstate,
    model: usize,
    f: Fields,
    bytes: Vec<u8>,
    /// The variable values of the state saved, when known (not for forged states).
    values: Option<Option<Values>>,
}

const CATEGORIES: [&str; 4] = ["logStatusError", "logStatusWarning", "logEvents", "logAll"];
const ERR_BIT: u8 = 1;

/// Counters of one run.
#[derive(Debug, Clone)]
pub struct Stats {
    /// Fuzzed calls (the random ones).
    pub calls: u64,
    /// Fuzzed calls per function ([`F::ALL`] order).
    pub per_function: [u64; 34],
    /// Fuzzed calls that returned fmi2OK per function.
    pub ok_per_function: [u64; 34],
    /// Statuses returned: OK, Warning, Discard, Error, Fatal, Pending.
    pub by_status: [u64; 6],
    /// Calls made by the checks (snapshots, reads for the step-size model).
    pub check_calls: u64,
    /// Instances created.
    pub instances: u64,
    /// Valid steps that succeeded.
    pub steps_ok: u64,
    /// Steps refused (bad arguments, too many substeps).
    pub steps_refused: u64,
    /// Steps whose integration failed (Error state).
    pub steps_failed: u64,
    /// Mesh periods simulated by successful steps (estimate from `mesh_period`).
    pub periods: f64,
    /// Serialized states tried in fmi2DeSerializeFMUstate.
    pub states_tried: u64,
    /// Forged (re-checksummed, edited) states that were accepted.
    pub forged_accepted: u64,
    /// Forged states tried.
    pub forged_tried: u64,
    /// States visited (by code).
    pub states_seen: [u64; 7],
    /// Inputs (runs or libFuzzer inputs).
    pub inputs: u64,
    /// The slowest fuzzed call and its duration.
    pub slowest: (Duration, String),
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            calls: 0,
            per_function: [0; 34],
            ok_per_function: [0; 34],
            by_status: [0; 6],
            check_calls: 0,
            instances: 0,
            steps_ok: 0,
            steps_refused: 0,
            steps_failed: 0,
            periods: 0.0,
            states_tried: 0,
            forged_accepted: 0,
            forged_tried: 0,
            states_seen: [0; 7],
            inputs: 0,
            slowest: (Duration::ZERO, String::new()),
        }
    }
}

impl Stats {
    /// Adds another run's counters.
    pub fn add(&mut self, o: &Stats) {
        self.calls += o.calls;
        for k in 0..34 {
            self.per_function[k] += o.per_function[k];
            self.ok_per_function[k] += o.ok_per_function[k];
        }
        for k in 0..6 {
            self.by_status[k] += o.by_status[k];
        }
        for k in 0..7 {
            self.states_seen[k] += o.states_seen[k];
        }
        self.check_calls += o.check_calls;
        self.instances += o.instances;
        self.steps_ok += o.steps_ok;
        self.steps_refused += o.steps_refused;
        self.steps_failed += o.steps_failed;
        self.periods += o.periods;
        self.states_tried += o.states_tried;
        self.forged_accepted += o.forged_accepted;
        self.forged_tried += o.forged_tried;
        self.inputs += o.inputs;
        if o.slowest.0 > self.slowest.0 {
            self.slowest = o.slowest.clone();
        }
    }

    /// A few lines for a report.
    pub fn report(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} fuzzed calls ({} more by the checks), {} inputs, {} instances",
            self.calls, self.check_calls, self.inputs, self.instances
        );
        let _ = writeln!(
            s,
            "statuses: ok {}, discard {}, error {} (warning {}, fatal {}, pending {})",
            self.by_status[0],
            self.by_status[2],
            self.by_status[3],
            self.by_status[1],
            self.by_status[4],
            self.by_status[5]
        );
        let _ = writeln!(
            s,
            "steps: {} ok ({:.0} mesh periods), {} refused, {} failed into Error",
            self.steps_ok, self.periods, self.steps_refused, self.steps_failed
        );
        let _ = writeln!(
            s,
            "serialized states tried: {}, forged {} (accepted {})",
            self.states_tried, self.forged_tried, self.forged_accepted
        );
        let _ = writeln!(
            s,
            "states visited: Instantiated {}, InitializationMode {}, StepComplete {}, Terminated {}, Error {}",
            self.states_seen[0],
            self.states_seen[1],
            self.states_seen[2],
            self.states_seen[5],
            self.states_seen[6]
        );
        let _ = write!(s, "per function (calls/ok):");
        for f in F::ALL {
            let k = f.index();
            let _ = write!(
                s,
                " {}={}/{}",
                &f.name()[4..],
                self.per_function[k],
                self.ok_per_function[k]
            );
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "slowest call: {:.3} s: {}",
            self.slowest.0.as_secs_f64(),
            self.slowest.1
        );
        s
    }
}

/// Which calls to make, and how often.
#[derive(Debug, Clone)]
pub struct Config {
    /// Relative weight of each function ([`F::ALL`] order).
    pub weights: [u32; 34],
    /// Percent of calls chosen among those the target's state allows.
    pub legal_bias: u64,
    /// Most instances alive at once.
    pub max_instances: usize,
    /// Most FMU-state handles alive at once.
    pub max_handles: usize,
    /// Most substeps a step the fuzzer chooses should need (larger valid steps are scaled
    /// down; huge steps that must be refused are still tried).
    pub max_substeps: f64,
    /// Every how many calls all instances are checked for isolation.
    pub isolation_every: u64,
}

impl Config {
    /// Every function, weighted towards the ones with the most arguments and effects.
    pub fn all() -> Self {
        let mut w = [0u32; 34];
        for (f, x) in [
            (F::GetTypesPlatform, 1),
            (F::GetVersion, 1),
            (F::SetDebugLogging, 3),
            (F::Instantiate, 3),
            (F::FreeInstance, 1),
            (F::SetupExperiment, 5),
            (F::EnterInitializationMode, 6),
            (F::ExitInitializationMode, 6),
            (F::Terminate, 2),
            (F::Reset, 3),
            (F::GetReal, 6),
            (F::GetInteger, 3),
            (F::GetBoolean, 3),
            (F::GetString, 2),
            (F::SetReal, 14),
            (F::SetInteger, 6),
            (F::SetBoolean, 4),
            (F::SetString, 2),
            (F::GetFMUstate, 5),
            (F::SetFMUstate, 5),
            (F::FreeFMUstate, 3),
            (F::SerializedFMUstateSize, 2),
            (F::SerializeFMUstate, 3),
            (F::DeSerializeFMUstate, 7),
            (F::GetDirectionalDerivative, 1),
            (F::SetRealInputDerivatives, 1),
            (F::GetRealOutputDerivatives, 1),
            (F::DoStep, 14),
            (F::CancelStep, 1),
            (F::GetStatus, 1),
            (F::GetRealStatus, 2),
            (F::GetIntegerStatus, 1),
            (F::GetBooleanStatus, 1),
            (F::GetStringStatus, 1),
        ] {
            w[f.index()] = x;
        }
        Self {
            weights: w,
            legal_bias: 45,
            max_instances: 4,
            max_handles: 8,
            max_substeps: 2e6,
            isolation_every: 16,
        }
    }

    /// The setter paths: sets of every type between the calls that move through the state
    /// machine, reads and short steps.
    pub fn setters() -> Self {
        let mut c = Self::all();
        c.weights = [0; 34];
        for (f, x) in [
            (F::Instantiate, 1),
            (F::SetupExperiment, 2),
            (F::EnterInitializationMode, 4),
            (F::ExitInitializationMode, 4),
            (F::Reset, 1),
            (F::Terminate, 1),
            (F::GetReal, 3),
            (F::GetInteger, 2),
            (F::GetBoolean, 2),
            (F::SetReal, 20),
            (F::SetInteger, 10),
            (F::SetBoolean, 6),
            (F::SetString, 2),
            (F::DoStep, 6),
            (F::GetFMUstate, 1),
            (F::SetFMUstate, 1),
        ] {
            c.weights[f.index()] = x;
        }
        c.legal_bias = 60;
        c.max_instances = 2;
        c.max_substeps = 2e4;
        c
    }
}

/// The fuzzer: the library under test, a source of choices, the reference.
pub struct Fuzzer<'a> {
    api: &'a Api,
    src: Box<dyn Source + 'a>,
    /// What is fuzzed and how.
    pub config: Config,
    /// A label for reports (seed, input).
    pub label: String,
    models: [Model; 2],
    insts: Vec<Inst>,
    handles: Vec<Saved>,
    next_name: u64,
    /// Counters.
    pub stats: Stats,
    history: VecDeque<String>,
    beat: Arc<Beat>,
    /// The instance of the call being checked (for the violation report).
    cur: Option<usize>,
    /// `FUZZ_TRACE_FROM=N`: from fuzzed call N on, print each call and the variables of its
    /// instance to stderr before making it (to see what a hang or crash was given).
    trace_from: u64,
}

/// The expected status of a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Expect {
    /// Exactly this status.
    Is(fmi2Status),
    /// fmi2OK or fmi2Error: the reference cannot tell (a forged state's payload).
    OkOrError,
    /// fmi2OK, or fmi2Error because values each in range would together make a variable
    /// non-finite (the FMU says so: "would not be a finite number").
    OkOrNotFinite,
}

fn status_index(s: fmi2Status) -> usize {
    s as usize
}

/// A value that is not finite-looking in messages.
fn show(x: f64) -> String {
    if x.is_nan() {
        format!("NaN(0x{:016x})", x.to_bits())
    } else {
        format!("{x:e}")
    }
}

fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let b = x.to_bits();
    f64::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

/// Reals that break things: NaNs, infinities, signed zeros, the extremes.
const SPECIAL_REALS: [f64; 16] = [
    f64::NAN,
    -f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    0.0,
    -0.0,
    f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    f64::MAX,
    f64::MIN,
    1e300,
    -1e300,
    1e-300,
    1e18,
    -1.0,
];

const SPECIAL_INTS: [i32; 10] = [0, 1, -1, 2, 3, i32::MIN, i32::MAX, 1_000_001, -128, 100_001];

impl<'a> Fuzzer<'a> {
    /// A fuzzer of `api` with choices from `src`.
    pub fn new(api: &'a Api, src: Box<dyn Source + 'a>, config: Config, label: &str) -> Self {
        let beat = Arc::new(Beat::default());
        watchdog()
            .beats
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(Arc::clone(&beat));
        // The models with the state of a fresh instance of each, once per library and
        // process (computing a GUID hashes the whole variable table: ~0.5 ms each, which
        // made short libFuzzer inputs slow).
        type Cache = Mutex<Vec<(String, [Model; 2])>>;
        static MODELS: OnceLock<Cache> = OnceLock::new();
        let cache = MODELS.get_or_init(|| Mutex::new(Vec::new()));
        let cached = cache
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .find(|(l, _)| *l == api.label)
            .map(|(_, m)| m.clone());
        let models = cached.unwrap_or_else(|| [Model::new(&GEAR_INFO), Model::new(&SPUR_INFO)]);
        let need_fresh = models[0].fresh.is_empty();
        let mut f = Self {
            api,
            src,
            config,
            label: label.to_owned(),
            models,
            insts: Vec::new(),
            handles: Vec::new(),
            next_name: 0,
            stats: Stats::default(),
            history: VecDeque::new(),
            beat,
            cur: None,
            trace_from: std::env::var("FUZZ_TRACE_FROM")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(u64::MAX),
        };
        if need_fresh {
            for m in 0..2 {
                let i = f.new_valid_instance(m, "fresh");
                let s = f.snapshot(i);
                f.models[m].fresh = s.bytes;
                f.drop_instance(i);
            }
            cache
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((api.label.clone(), f.models.clone()));
        }
        f
    }

    // --- choices ---------------------------------------------------------------------

    fn below(&mut self, n: u64) -> u64 {
        if n <= 1 {
            return 0;
        }
        self.src.below(n)
    }
    fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len() as u64) as usize]
    }
    fn unit(&mut self) -> f64 {
        (self.src.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Whether the source has run dry.
    pub fn exhausted(&self) -> bool {
        self.src.exhausted()
    }

    // --- reporting -------------------------------------------------------------------

    fn fail(&self, what: impl std::fmt::Display) -> ! {
        let mut s = format!(
            "FUZZ VIOLATION ({}, library {}), after {} fuzzed calls:\n  {what}\nlast calls, newest last:\n",
            self.label, self.api.label, self.stats.calls
        );
        for h in &self.history {
            let _ = writeln!(s, "  {h}");
        }
        if let Some(i) = self.cur {
            let _ = writeln!(s, "variables before the call: {}", self.dump(i));
        }
        panic!("{s}");
    }

    fn note(&mut self, desc: String) {
        if self.history.len() == 40 {
            self.history.pop_front();
        }
        self.history.push_back(desc);
    }

    /// The variables of instance `i` as of its last snapshot, as text.
    fn dump(&self, i: usize) -> String {
        let mut s = String::new();
        let Some(inst) = self.insts.get(i) else {
            return s;
        };
        let md = &self.models[inst.model];
        let _ = write!(
            s,
            "instance {} ({}), reference {:?}:",
            inst.name, md.info.identifier, inst.f
        );
        if let Some(v) = inst.last.as_ref().and_then(|l| l.values.as_ref()) {
            for (k, &vr) in md.reals.iter().enumerate().filter(|(_, &vr)| vr < 1000) {
                let name = md.info.variable(vr).map_or("?", |v| v.name);
                let _ = write!(s, " {name}={}", show(f64::from_bits(v.reals[k])));
            }
            for (k, &vr) in md.ints.iter().enumerate() {
                let name = md.info.variable(vr).map_or("?", |v| v.name);
                let _ = write!(s, " {name}={}", v.ints[k]);
            }
            for (k, &vr) in md.bools.iter().enumerate() {
                let name = md.info.variable(vr).map_or("?", |v| v.name);
                let _ = write!(s, " {name}={}", v.bools[k]);
            }
        }
        s
    }

    /// Marks the start of a fuzzed call (for the watchdog and the history).
    fn begin(&mut self, f: F, desc: String) -> Instant {
        if self.stats.calls + 1 >= self.trace_from {
            use std::io::Write as _;
            let dump = self.cur.map(|i| self.dump(i)).unwrap_or_default();
            let _ = writeln!(
                std::io::stderr(),
                "call {}: {desc}\n  {dump}",
                self.stats.calls + 1
            );
        }
        self.stats.calls += 1;
        self.stats.per_function[f.index()] += 1;
        *self.beat.what.lock().unwrap_or_else(|e| e.into_inner()) = format!(
            "{} ({}), call {}: {desc}",
            self.label, self.api.label, self.stats.calls
        );
        let w = watchdog();
        self.beat.started.store(
            (w.epoch.elapsed().as_millis() as u64).max(1),
            Ordering::Relaxed,
        );
        self.note(desc);
        Instant::now()
    }

    fn end(&mut self, f: F, t0: Instant, status: Option<fmi2Status>) {
        self.beat.started.store(0, Ordering::Relaxed);
        let dt = t0.elapsed();
        if dt > self.stats.slowest.0 {
            let last = self.history.back().cloned().unwrap_or_default();
            self.stats.slowest = (dt, last);
        }
        if let Some(s) = status {
            self.stats.by_status[status_index(s)] += 1;
            if s == OK {
                self.stats.ok_per_function[f.index()] += 1;
            }
            if let Some(h) = self.history.back_mut() {
                let _ = write!(h, " -> {s:?}");
            }
        }
    }

    fn check_status(&self, f: F, got: fmi2Status, want: Expect, log: &[LogEntry]) {
        let fine = match want {
            Expect::Is(s) => got == s,
            Expect::OkOrError => got == OK || got == ERROR,
            Expect::OkOrNotFinite => {
                got == OK
                    || (got == ERROR
                        && log
                            .iter()
                            .filter(|e| e.category == "logStatusError")
                            .all(|e| e.message.contains("would not be a finite number")))
            }
        };
        if !fine {
            self.fail(format!(
                "{} returned {got:?}, the reference expects {want:?}",
                f.name()
            ));
        }
    }

    // --- instances -------------------------------------------------------------------

    fn fresh_name(&mut self) -> String {
        self.next_name += 1;
        format!("fuzz{}", self.next_name)
    }

    /// Instantiates a valid instance of model `m` (a checking call) and returns its index.
    fn new_valid_instance(&mut self, m: usize, why: &str) -> usize {
        let name = self.fresh_name();
        let log = Arc::new(Collector::default());
        let cb = callbacks(&log);
        let cname = CString::new(name.clone()).expect("name");
        self.stats.check_calls += 1;
        // SAFETY: valid NUL-terminated strings and callbacks living for the call; the
        // collector outlives the instance (kept in `Inst`).
        let c = unsafe {
            (self.api.instantiate)(
                cname.as_ptr(),
                fmi2CoSimulation,
                self.models[m].guid.as_ptr(),
                null(),
                &cb,
                fmi2False,
                fmi2False,
            )
        };
        if c.is_null() {
            self.fail(format!(
                "a valid fmi2Instantiate ({why}) returned NULL: {:?}",
                log.take()
            ));
        }
        self.stats.instances += 1;
        self.insts.push(Inst {
            c,
            model: m,
            name,
            log,
            logger: true,
            enabled: ERR_BIT,
            f: Fields::FRESH,
            last: None,
        });
        self.insts.len() - 1
    }

    /// Frees instance `i` (a checking call).
    fn drop_instance(&mut self, i: usize) {
        self.cur = None;
        let inst = self.insts.swap_remove(i);
        self.stats.check_calls += 1;
        // SAFETY: a live instance, freed once; its collector (held by `inst`) outlives it.
        unsafe { (self.api.free_instance)(inst.c) };
        drop(inst);
    }

    /// Reads every variable and the serialized state of instance `i` (checking calls, all
    /// of which must succeed and log nothing), and checks that the state deserializes.
    fn snapshot(&mut self, i: usize) -> Snap {
        let api = self.api;
        let (c, m, st) = (self.insts[i].c, self.insts[i].model, self.insts[i].f.st);
        self.stats.check_calls += 6;
        let mut h: fmi2FMUstate = null_mut();
        // SAFETY: live component; `h` is a valid out-pointer holding NULL.
        let s = unsafe { (api.get_fmu_state)(c, &mut h) };
        if s != OK || h.is_null() {
            self.fail(format!(
                "snapshot: fmi2GetFMUstate returned {s:?} in {st:?}"
            ));
        }
        let mut size = 0usize;
        // SAFETY: live handle, valid out-pointer.
        let s = unsafe { (api.serialized_fmu_state_size)(c, h, &mut size) };
        if s != OK {
            self.fail(format!(
                "snapshot: fmi2SerializedFMUstateSize returned {s:?}"
            ));
        }
        let mut bytes = vec![0u8; size];
        // SAFETY: `bytes` has room for `size` bytes.
        let s = unsafe { (api.serialize_fmu_state)(c, h, bytes.as_mut_ptr().cast(), size) };
        if s != OK {
            self.fail(format!("snapshot: fmi2SerializeFMUstate returned {s:?}"));
        }
        let mut h2: fmi2FMUstate = null_mut();
        // SAFETY: `bytes` holds `len` bytes; `h2` is a valid out-pointer holding NULL.
        let s =
            unsafe { (api.de_serialize_fmu_state)(c, bytes.as_ptr().cast(), bytes.len(), &mut h2) };
        if s != OK || h2.is_null() {
            let log = self.insts[i].log.take();
            let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            self.fail(format!(
                "a state the FMU saved itself (in {st:?}) does not deserialize: {s:?} {log:?}\n  state: {hex}"
            ));
        }
        for p in [&mut h, &mut h2] {
            // SAFETY: live handles from this library, each freed once.
            let s = unsafe { (api.free_fmu_state)(c, p) };
            if s != OK || !p.is_null() {
                self.fail("snapshot: fmi2FreeFMUstate failed or left the handle");
            }
        }
        // Read the variables where the instance's actual state (in the bytes) allows it;
        // that this is the reference's state is checked by `check_invariants`.
        let actual = Fields::of_bytes(&bytes).map_or(st, |f| f.st);
        let values = actual.readable().then(|| {
            let md = &self.models[m];
            let (nr, ni, nb) = (md.reals.len(), md.ints.len(), md.bools.len());
            let mut reals = vec![0.0f64; nr];
            let mut ints = vec![0i32; ni];
            let mut bools = vec![0i32; nb];
            // SAFETY: each array holds as many elements as its value-reference list.
            let s = unsafe {
                [
                    (api.get_real)(c, md.reals.as_ptr(), nr, reals.as_mut_ptr()),
                    (api.get_integer)(c, md.ints.as_ptr(), ni, ints.as_mut_ptr()),
                    (api.get_boolean)(c, md.bools.as_ptr(), nb, bools.as_mut_ptr()),
                ]
            };
            (s, reals, ints, bools)
        });
        self.stats.check_calls += 3;
        let values = values.map(|(s, reals, ints, bools)| {
            if s != [OK; 3] {
                self.fail(format!(
                    "snapshot: reading every variable in {st:?} returned {s:?}"
                ));
            }
            Values {
                reals: reals.iter().map(|x| x.to_bits()).collect(),
                ints,
                bools,
            }
        });
        let log = self.insts[i].log.take();
        if !log.is_empty() {
            self.fail(format!("the snapshot's successful calls logged: {log:?}"));
        }
        Snap { bytes, values }
    }

    /// The invariants of every instance after every call.
    fn check_invariants(&mut self, i: usize, snap: &Snap) {
        let inst = &self.insts[i];
        let md = &self.models[inst.model];
        self.stats.states_seen[inst.f.st as usize] += 1;
        match Fields::of_bytes(&snap.bytes) {
            Some(f) if f.same(&inst.f) => {}
            got => self.fail(format!(
                "the serialized state holds {got:?}, the reference {:?}",
                inst.f
            )),
        }
        if snap.bytes[8..16] != md.guid_hash.to_le_bytes() {
            self.fail("the serialized state names another model");
        }
        if let Some(v) = &snap.values {
            for (k, &bits) in v.reals.iter().enumerate() {
                let x = f64::from_bits(bits);
                if !x.is_finite() {
                    let var = md.info.variable(md.reals[k]).map_or("?", |v| v.name);
                    self.fail(format!("output not finite: {var} = {}", show(x)));
                }
            }
            let phase = f64::from_bits(v.reals[md.phase]);
            if !(0.0..std::f64::consts::TAU).contains(&phase) {
                self.fail(format!("phase = {} is outside [0, 2 pi)", show(phase)));
            }
            if let Some(b) = v.bools.iter().find(|&&b| b != fmi2False && b != fmi2True) {
                self.fail(format!(
                    "a Boolean read as {b}, neither fmi2True nor fmi2False"
                ));
            }
        } else if inst.f.st.readable() {
            self.fail("values not read in a readable state");
        }
    }

    /// Checks the log of one call on instance `i` that returned `status`, with the
    /// categories enabled before and after the call.
    fn check_log(&self, i: usize, log: &[LogEntry], status: fmi2Status, before: u8, after: u8) {
        let inst = &self.insts[i];
        if !inst.logger && !log.is_empty() {
            self.fail(format!("an instance without logger logged {log:?}"));
        }
        let on = before | after;
        let mut errors = 0;
        for e in log {
            if e.format != "%s" {
                self.fail(format!("log format {:?} is not \"%s\": {e:?}", e.format));
            }
            if e.instance != inst.name {
                self.fail(format!(
                    "logged under instance name {:?}, not {:?}",
                    e.instance, inst.name
                ));
            }
            let Some(k) = CATEGORIES.iter().position(|c| *c == e.category) else {
                self.fail(format!("unknown log category {:?}", e.category));
            };
            if on & (1 << k) == 0 {
                self.fail(format!(
                    "logged in the disabled category {}: {e:?}",
                    e.category
                ));
            }
            if e.message.contains("internal error") {
                self.fail(format!("a panic was caught at the boundary: {e:?}"));
            }
            if k == 0 {
                errors += 1;
                if e.status != status as i32 {
                    self.fail(format!(
                        "logStatusError entry with status {} for a call that returned {status:?}",
                        e.status
                    ));
                }
            }
        }
        let want = usize::from(status != OK && before & ERR_BIT != 0 && inst.logger);
        if errors != want {
            self.fail(format!(
                "{errors} logStatusError messages for a call that returned {status:?} (expected {want}): {log:?}"
            ));
        }
    }

    /// Before-snapshot, call, log, status check, after-snapshot, unchanged-if-refused; then
    /// `effects` (only when the status is fmi2OK) and the invariants. Returns the status.
    fn on_instance(
        &mut self,
        i: usize,
        f: F,
        desc: String,
        want: Expect,
        call: impl FnOnce(&Api, fmi2Component) -> fmi2Status,
    ) -> (fmi2Status, Snap, Snap) {
        self.cur = Some(i);
        let before = self.snapshot(i);
        let enabled = self.insts[i].enabled;
        let desc = format!(
            "{}#{}[{:?}] {desc}",
            f.name(),
            self.insts[i].name,
            self.insts[i].f.st
        );
        let t0 = self.begin(f, desc);
        let status = call(self.api, self.insts[i].c);
        self.end(f, t0, Some(status));
        let log = self.insts[i].log.take();
        self.check_status(f, status, want, &log);
        self.check_log(i, &log, status, enabled, enabled);
        let after = self.snapshot(i);
        if status != OK && before != after {
            self.fail(format!("the refused {} changed the instance", f.name()));
        }
        (status, before, after)
    }

    fn finish(&mut self, i: usize, after: Snap) {
        self.check_invariants(i, &after);
        self.insts[i].last = Some(after);
    }

    /// Calls on one instance must leave the others alone.
    fn check_isolation(&mut self) {
        for i in 0..self.insts.len() {
            if let Some(last) = self.insts[i].last.take() {
                let now = self.snapshot(i);
                if now != last {
                    self.fail(format!(
                        "instance {} changed while other instances were called",
                        self.insts[i].name
                    ));
                }
                self.insts[i].last = Some(now);
            }
        }
    }

    // --- the run ---------------------------------------------------------------------

    /// `n` fuzzed calls (or until the source runs dry).
    pub fn run(&mut self, n: u64) {
        self.stats.inputs += 1;
        let end = self.stats.calls + n;
        while self.stats.calls < end && !self.src.exhausted() {
            self.one();
            if self.stats.calls % self.config.isolation_every == 0 {
                self.check_isolation();
            }
        }
    }

    /// One fuzzed call.
    pub fn one(&mut self) {
        if self.insts.is_empty() {
            if self.chance(85) {
                let m = self.below(2) as usize;
                let i = self.new_valid_instance(m, "pool");
                let s = self.snapshot(i);
                self.finish(i, s);
            } else {
                self.fuzz_instantiate();
            }
            return;
        }
        let i = self.below(self.insts.len() as u64) as usize;
        let st = self.insts[i].f.st;
        let weights = self.config.weights;
        let legal = self.chance(self.config.legal_bias);
        let total: u64 = F::ALL
            .iter()
            .filter(|&&f| !legal || standard_allows(f, st))
            .map(|&f| u64::from(weights[f.index()]))
            .sum();
        if total == 0 {
            return;
        }
        let mut r = self.below(total);
        let mut chosen = F::GetReal;
        for f in F::ALL {
            if legal && !standard_allows(f, st) {
                continue;
            }
            let w = u64::from(weights[f.index()]);
            if r < w {
                chosen = f;
                break;
            }
            r -= w;
        }
        // A NULL component now and then, for every function that takes one.
        if !matches!(chosen, F::GetTypesPlatform | F::GetVersion | F::Instantiate) && self.chance(3)
        {
            self.fuzz_null_component(chosen);
            return;
        }
        self.dispatch(chosen, i);
    }

    fn dispatch(&mut self, f: F, i: usize) {
        match f {
            F::GetTypesPlatform | F::GetVersion => self.fuzz_inquiry(f),
            F::Instantiate => self.fuzz_instantiate(),
            F::FreeInstance => self.fuzz_free_instance(i),
            F::SetDebugLogging => self.fuzz_debug_logging(i),
            F::SetupExperiment => self.fuzz_setup(i),
            F::EnterInitializationMode
            | F::ExitInitializationMode
            | F::Terminate
            | F::Reset
            | F::CancelStep => self.fuzz_transition(f, i),
            F::GetReal => self.fuzz_get::<f64>(f, i, VarType::Real),
            F::GetInteger => self.fuzz_get::<i32>(f, i, VarType::Integer),
            F::GetBoolean => self.fuzz_get::<i32>(f, i, VarType::Boolean),
            F::GetString => self.fuzz_string(f, i),
            F::SetString => self.fuzz_string(f, i),
            F::SetReal => self.fuzz_set(f, i, VarType::Real),
            F::SetInteger => self.fuzz_set(f, i, VarType::Integer),
            F::SetBoolean => self.fuzz_set(f, i, VarType::Boolean),
            F::GetFMUstate => self.fuzz_get_state(i),
            F::SetFMUstate => self.fuzz_set_state(i),
            F::FreeFMUstate => self.fuzz_free_state(i),
            F::SerializedFMUstateSize => self.fuzz_state_size(i),
            F::SerializeFMUstate => self.fuzz_serialize(i),
            F::DeSerializeFMUstate => self.fuzz_deserialize(i),
            F::GetDirectionalDerivative
            | F::SetRealInputDerivatives
            | F::GetRealOutputDerivatives => self.fuzz_unsupported(f, i),
            F::DoStep => self.fuzz_step(i),
            F::GetStatus
            | F::GetRealStatus
            | F::GetIntegerStatus
            | F::GetBooleanStatus
            | F::GetStringStatus => self.fuzz_status(f, i),
        }
    }

    // --- inquiry, instantiation, freeing -----------------------------------------------

    fn fuzz_inquiry(&mut self, f: F) {
        let t0 = self.begin(f, f.name());
        // SAFETY: no arguments; the results are static C strings.
        let p = unsafe {
            if f == F::GetVersion {
                (self.api.get_version)()
            } else {
                (self.api.get_types_platform)()
            }
        };
        self.end(f, t0, None);
        let want = if f == F::GetVersion { "2.0" } else { "default" };
        // SAFETY: non-NULL results are static NUL-terminated strings.
        let got =
            (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned());
        if got.as_deref() != Some(want) {
            self.fail(format!("{} returned {got:?}, not {want:?}", f.name()));
        }
        self.stats.ok_per_function[f.index()] += 1;
    }

    fn fuzz_instantiate(&mut self) {
        if self.insts.len() >= self.config.max_instances {
            let i = self.below(self.insts.len() as u64) as usize;
            self.fuzz_free_instance(i);
            return;
        }
        let m = self.below(2) as usize;
        let fresh = self.fresh_name();
        // instanceName: valid, empty, NULL, not UTF-8, long, with format specifiers.
        let name_kind = self.below(100);
        let name: Option<Vec<u8>> = match name_kind {
            0..=79 => Some(fresh.clone().into_bytes()),
            80..=83 => Some(Vec::new()),
            84..=87 => None,
            88..=91 => Some(b"bad\xff\xfeutf8".to_vec()),
            92..=95 => Some(format!("{fresh}%s%n%d%p{}", "x".repeat(600)).into_bytes()),
            _ => Some(format!("{fresh} \u{e9}\u{1f527}").into_bytes()),
        };
        let valid_name = name
            .as_ref()
            .is_some_and(|n| !n.is_empty() && std::str::from_utf8(n).is_ok());
        let fmu_type = if self.chance(88) {
            fmi2CoSimulation
        } else {
            self.pick(&[fmi2ModelExchange, 2, -1, i32::MAX])
        };
        let other = self.models[1 - m].guid.clone();
        let own = self.models[m].guid.clone();
        let guid_kind = self.below(100);
        let guid: Option<CString> = match guid_kind {
            0..=84 => Some(own.clone()),
            85..=88 => None,
            89..=91 => Some(CString::new("").expect("empty")),
            92..=95 => {
                let mut b = own.as_bytes().to_vec();
                let k = self.below(b.len() as u64) as usize;
                b[k] = if b[k] == b'0' { b'1' } else { b'0' };
                Some(CString::new(b).expect("no NUL"))
            }
            _ => Some(CString::new(&own.as_bytes()[1..own.as_bytes().len() - 1]).expect("no NUL")),
        };
        let guid_model = match &guid {
            Some(g) if *g == own => Some(m),
            Some(g) if *g == other => Some(1 - m),
            _ => None,
        };
        let callbacks_kind = self.below(100);
        let logging_on = self.pick(&[fmi2False, fmi2False, fmi2True, 7, -1]);
        let location = self
            .chance(50)
            .then(|| CString::new("file:///nonexistent/resources").expect("ok"));
        let log = Arc::new(Collector::default());
        let mut cb = callbacks(&log);
        let has_logger = callbacks_kind >= 6;
        if !has_logger {
            cb.logger = None;
        }
        let cb_ptr: *const fmi2CallbackFunctions = if callbacks_kind < 3 { null() } else { &cb };
        let cname = name
            .as_ref()
            .map(|n| CString::new(n.clone()).expect("no NUL"));
        let desc = format!(
            "fmi2Instantiate(name={:?}, type={fmu_type}, guid={guid:?}, callbacks={}, loggingOn={logging_on})",
            name.as_ref().map(|n| String::from_utf8_lossy(&n[..n.len().min(40)]).into_owned()),
            if cb_ptr.is_null() { "NULL" } else if has_logger { "logger" } else { "no logger" }
        );
        let t0 = self.begin(F::Instantiate, desc);
        // SAFETY: every string is NULL or NUL-terminated and valid for the call; the
        // callbacks are NULL or a valid struct; the collector outlives the instance.
        let c = unsafe {
            (self.api.instantiate)(
                cname.as_ref().map_or(null(), |s| s.as_ptr()),
                fmu_type,
                guid.as_ref().map_or(null(), |s| s.as_ptr()),
                location.as_ref().map_or(null(), |s| s.as_ptr()),
                cb_ptr,
                self.pick(&[fmi2False, fmi2True, 5]),
                logging_on,
            )
        };
        let ok =
            !cb_ptr.is_null() && valid_name && fmu_type == fmi2CoSimulation && guid_model.is_some();
        self.end(
            F::Instantiate,
            t0,
            Some(if c.is_null() { ERROR } else { OK }),
        );
        let entries = log.take();
        if c.is_null() == ok {
            self.fail(format!(
                "fmi2Instantiate returned {}, the reference expects {}: {entries:?}",
                if c.is_null() { "NULL" } else { "an instance" },
                if ok { "an instance" } else { "NULL" }
            ));
        }
        let logger_name = match &name {
            Some(n) if valid_name => String::from_utf8_lossy(n).into_owned(),
            Some(n) if std::str::from_utf8(n).is_ok() => String::new(),
            _ => "?".into(),
        };
        if c.is_null() {
            // One logStatusError message through the logger, if there is one.
            let want = usize::from(!cb_ptr.is_null() && has_logger);
            let errors = entries
                .iter()
                .filter(|e| e.category == "logStatusError" && e.format == "%s")
                .count();
            if errors != want || entries.len() != want {
                self.fail(format!(
                    "a failed fmi2Instantiate logged {entries:?}, expected {want} message(s)"
                ));
            }
            return;
        }
        let model = guid_model.expect("checked");
        let enabled = if logging_on != fmi2False {
            0x0f
        } else {
            ERR_BIT
        };
        if !has_logger && !entries.is_empty() {
            self.fail("an instance without logger logged");
        }
        for e in &entries {
            if e.category != "logAll" || enabled & 8 == 0 || e.instance != logger_name {
                self.fail(format!("fmi2Instantiate logged {e:?}"));
            }
        }
        self.stats.instances += 1;
        self.insts.push(Inst {
            c,
            model,
            name: logger_name,
            log,
            logger: has_logger,
            enabled,
            f: Fields::FRESH,
            last: None,
        });
        let i = self.insts.len() - 1;
        let s = self.snapshot(i);
        if s.bytes != self.models[model].fresh {
            self.fail("a new instance is not in the state of every new instance");
        }
        self.finish(i, s);
    }

    fn fuzz_free_instance(&mut self, i: usize) {
        self.cur = None;
        let inst = self.insts.swap_remove(i);
        let desc = format!("fmi2FreeInstance#{}[{:?}]", inst.name, inst.f.st);
        let t0 = self.begin(F::FreeInstance, desc);
        // SAFETY: a live instance, freed once; its collector is dropped after.
        unsafe { (self.api.free_instance)(inst.c) };
        self.end(F::FreeInstance, t0, None);
        self.stats.ok_per_function[F::FreeInstance.index()] += 1;
        let log = inst.log.take();
        for e in &log {
            if e.category != "logAll" || inst.enabled & 8 == 0 || e.message != "fmi2FreeInstance" {
                self.fail(format!("fmi2FreeInstance logged {e:?}"));
            }
        }
        self.check_isolation();
    }

    /// Any function with a NULL component: fmi2Error (fmi2FreeInstance: nothing).
    fn fuzz_null_component(&mut self, f: F) {
        let api = self.api;
        let c: fmi2Component = null_mut();
        let mut buf = [0u8; 64];
        let mut h: fmi2FMUstate = null_mut();
        let vr = [1u32];
        let t0 = self.begin(f, format!("{}(NULL component, ...)", f.name()));
        // SAFETY: a NULL component is checked first by every export; the other pointers
        // are valid for one element (or NULL) and are not touched.
        let status = unsafe {
            match f {
                F::FreeInstance => {
                    (api.free_instance)(c);
                    None
                }
                F::SetDebugLogging => Some((api.set_debug_logging)(c, fmi2True, 0, null())),
                F::SetupExperiment => Some((api.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0)),
                F::EnterInitializationMode => Some((api.enter_initialization_mode)(c)),
                F::ExitInitializationMode => Some((api.exit_initialization_mode)(c)),
                F::Terminate => Some((api.terminate)(c)),
                F::Reset => Some((api.reset)(c)),
                F::CancelStep => Some((api.cancel_step)(c)),
                F::GetReal => Some((api.get_real)(c, vr.as_ptr(), 1, buf.as_mut_ptr().cast())),
                F::GetInteger => Some((api.get_integer)(
                    c,
                    vr.as_ptr(),
                    1,
                    buf.as_mut_ptr().cast(),
                )),
                F::GetBoolean => Some((api.get_boolean)(
                    c,
                    vr.as_ptr(),
                    1,
                    buf.as_mut_ptr().cast(),
                )),
                F::GetString => Some((api.get_string)(c, vr.as_ptr(), 1, buf.as_mut_ptr().cast())),
                F::SetReal => Some((api.set_real)(c, vr.as_ptr(), 1, buf.as_ptr().cast())),
                F::SetInteger => Some((api.set_integer)(c, vr.as_ptr(), 1, buf.as_ptr().cast())),
                F::SetBoolean => Some((api.set_boolean)(c, vr.as_ptr(), 1, buf.as_ptr().cast())),
                F::SetString => Some((api.set_string)(c, vr.as_ptr(), 0, null())),
                F::GetFMUstate => Some((api.get_fmu_state)(c, &mut h)),
                F::SetFMUstate => Some((api.set_fmu_state)(c, null_mut())),
                F::FreeFMUstate => Some((api.free_fmu_state)(c, &mut h)),
                F::SerializedFMUstateSize => {
                    let mut n = 0usize;
                    Some((api.serialized_fmu_state_size)(c, null_mut(), &mut n))
                }
                F::SerializeFMUstate => Some((api.serialize_fmu_state)(
                    c,
                    null_mut(),
                    buf.as_mut_ptr().cast(),
                    64,
                )),
                F::DeSerializeFMUstate => Some((api.de_serialize_fmu_state)(
                    c,
                    buf.as_ptr().cast(),
                    64,
                    &mut h,
                )),
                F::GetDirectionalDerivative => Some((api.get_directional_derivative)(
                    c,
                    null(),
                    0,
                    null(),
                    0,
                    null(),
                    null_mut(),
                )),
                F::SetRealInputDerivatives => Some((api.set_real_input_derivatives)(
                    c,
                    null(),
                    0,
                    null(),
                    null(),
                )),
                F::GetRealOutputDerivatives => Some((api.get_real_output_derivatives)(
                    c,
                    null(),
                    0,
                    null(),
                    null_mut(),
                )),
                F::DoStep => Some((api.do_step)(c, 0.0, 1e-4, fmi2False)),
                F::GetStatus => Some((api.get_status)(c, 0, buf.as_mut_ptr().cast())),
                F::GetRealStatus => Some((api.get_real_status)(c, 2, buf.as_mut_ptr().cast())),
                F::GetIntegerStatus => {
                    Some((api.get_integer_status)(c, 0, buf.as_mut_ptr().cast()))
                }
                F::GetBooleanStatus => {
                    Some((api.get_boolean_status)(c, 3, buf.as_mut_ptr().cast()))
                }
                F::GetStringStatus => Some((api.get_string_status)(c, 0, buf.as_mut_ptr().cast())),
                F::GetTypesPlatform | F::GetVersion | F::Instantiate => None,
            }
        };
        self.end(f, t0, status);
        if let Some(s) = status {
            self.check_status(f, s, Expect::Is(ERROR), &[]);
        } else {
            self.stats.ok_per_function[f.index()] += 1;
        }
        if buf != [0u8; 64] || !h.is_null() {
            self.fail(format!(
                "{} with a NULL component wrote through a pointer",
                f.name()
            ));
        }
    }

    // --- logging, setup, transitions ---------------------------------------------------

    fn fuzz_debug_logging(&mut self, i: usize) {
        let on = self.pick(&[fmi2False, fmi2True, fmi2True, 2, -1]);
        let n = self.pick(&[0usize, 0, 1, 1, 2, 3, 4, 5]);
        let names: Vec<Option<CString>> = (0..n)
            .map(|_| match self.below(100) {
                0..=79 => Some(CString::new(self.pick(&CATEGORIES)).expect("ok")),
                80..=86 => Some(
                    CString::new(self.pick(&["bogus", "", "logall", "logStatusError "]))
                        .expect("ok"),
                ),
                _ => None,
            })
            .collect();
        let ptrs: Vec<fmi2String> = names
            .iter()
            .map(|s| s.as_ref().map_or(null(), |s| s.as_ptr()))
            .collect();
        let array_null = n > 0 && self.chance(6);
        let before = self.insts[i].enabled;
        let mut want = OK;
        let mut bits = 0u8;
        if n == 0 {
            bits = 0x0f;
        } else if array_null {
            want = ERROR;
        } else {
            for s in &names {
                match s
                    .as_ref()
                    .and_then(|s| CATEGORIES.iter().position(|c| c.as_bytes() == s.as_bytes()))
                {
                    Some(k) => bits |= 1 << k,
                    None => want = ERROR,
                }
            }
        }
        let after = if want != OK {
            before
        } else if on != fmi2False {
            before | bits
        } else {
            before & !bits
        };
        let desc = format!(
            "(loggingOn={on}, n={n}, categories={names:?}{})",
            if array_null { " NULL" } else { "" }
        );
        // Checked by hand: the call changes the enabled set, so the log check needs both.
        let snap0 = self.snapshot(i);
        let t0 = self.begin(
            F::SetDebugLogging,
            format!("fmi2SetDebugLogging#{}{desc}", self.insts[i].name),
        );
        // SAFETY: `ptrs` holds `n` pointers to C strings or NULL (or the array is NULL).
        let s = unsafe {
            (self.api.set_debug_logging)(
                self.insts[i].c,
                on,
                n,
                if array_null || n == 0 {
                    null()
                } else {
                    ptrs.as_ptr()
                },
            )
        };
        self.end(F::SetDebugLogging, t0, Some(s));
        let log = self.insts[i].log.take();
        self.check_status(F::SetDebugLogging, s, Expect::Is(want), &log);
        self.check_log(i, &log, s, before, after);
        self.insts[i].enabled = after;
        let snap1 = self.snapshot(i);
        if snap0 != snap1 {
            self.fail("fmi2SetDebugLogging changed the instance");
        }
        // The logAll trace of the call itself appears exactly when logAll is on after it.
        if s == OK && self.insts[i].logger {
            let traced = log.iter().any(|e| e.category == "logAll");
            if traced != (after & 8 != 0) {
                self.fail(format!(
                    "logAll on = {}, but the call traced = {traced}",
                    after & 8 != 0
                ));
            }
        }
        self.finish(i, snap1);
    }

    /// A time: mostly ordinary, sometimes one that breaks things.
    fn some_time(&mut self, around: f64) -> f64 {
        match self.below(100) {
            0..=49 => around,
            50..=74 => around + self.pick(&[1.0, 0.5, 1e-3, 3.0, -1.0, 100.0]),
            75..=84 => self.pick(&[-2.5, 1e6, 1e300, -1e300, f64::MAX, 5e-324]),
            _ => self.pick(&SPECIAL_REALS),
        }
    }

    fn fuzz_setup(&mut self, i: usize) {
        let st = self.insts[i].f.st;
        let tol_defined = self.pick(&[fmi2False, fmi2True, 3]);
        let tol = self.pick(&[1e-6, 0.0, -1.0, f64::NAN, f64::INFINITY, 1e300]);
        let start = self.some_time(0.0);
        let stop_defined = self.pick(&[fmi2False, fmi2True, fmi2True, -2]);
        let stop = match self.below(100) {
            0..=59 => start + self.pick(&[0.1, 1.0, 1e-3, 0.0, 0.0164]),
            60..=79 => start - self.pick(&[1.0, 1e-9, 1e-300]),
            _ => self.pick(&SPECIAL_REALS),
        };
        let valid =
            start.is_finite() && (stop_defined == fmi2False || (stop.is_finite() && stop >= start));
        let want = if standard_allows(F::SetupExperiment, st) && valid {
            OK
        } else {
            ERROR
        };
        let desc = format!(
            "(tol={tol_defined}/{}, start={}, stop={stop_defined}/{})",
            show(tol),
            show(start),
            show(stop)
        );
        let (s, _, after) =
            self.on_instance(i, F::SetupExperiment, desc, Expect::Is(want), |api, c| {
                // SAFETY: live component, plain values.
                unsafe { (api.setup_experiment)(c, tol_defined, tol, start, stop_defined, stop) }
            });
        if s == OK {
            let f = &mut self.insts[i].f;
            f.start = start;
            f.time = start;
            f.last = start;
            f.stop = (stop_defined != fmi2False).then_some(stop);
        }
        self.finish(i, after);
    }

    fn read_real(&mut self, i: usize, name: &str) -> f64 {
        let vr = self.models[self.insts[i].model].var(name).vr;
        let mut x = f64::NAN;
        self.stats.check_calls += 1;
        // SAFETY: one value reference, one value.
        let s = unsafe { (self.api.get_real)(self.insts[i].c, &vr, 1, &mut x) };
        if s != OK {
            self.fail(format!("reading {name} returned {s:?}"));
        }
        x
    }

    fn read_int(&mut self, i: usize, name: &str) -> i32 {
        let vr = self.models[self.insts[i].model].var(name).vr;
        let mut x = 0;
        self.stats.check_calls += 1;
        // SAFETY: one value reference, one value.
        let s = unsafe { (self.api.get_integer)(self.insts[i].c, &vr, 1, &mut x) };
        if s != OK {
            self.fail(format!("reading {name} returned {s:?}"));
        }
        x
    }

    fn read_bool(&mut self, i: usize, name: &str) -> bool {
        let vr = self.models[self.insts[i].model].var(name).vr;
        let mut x = 0;
        self.stats.check_calls += 1;
        // SAFETY: one value reference, one value.
        let s = unsafe { (self.api.get_boolean)(self.insts[i].c, &vr, 1, &mut x) };
        if s != OK {
            self.fail(format!("reading {name} returned {s:?}"));
        }
        x != fmi2False
    }

    fn fuzz_transition(&mut self, f: F, i: usize) {
        let st = self.insts[i].f.st;
        let allowed = standard_allows(f, st);
        let mut want = if allowed { OK } else { ERROR };
        if f == F::CancelStep {
            want = ERROR;
        }
        // Exit initialization builds the initial state: CombiningGear refuses parameters
        // whose natural frequency omega_n is not a positive number (an overflow or
        // underflow of extreme but in-range values).
        let mut expect = Expect::Is(want);
        if f == F::ExitInitializationMode && allowed {
            expect = Expect::OkOrNotFinite;
            if self.insts[i].model == 0 {
                let wn = self.read_real(i, "omega_n");
                // ... and the energy integrals together with a Lyapunov method (both would
                // use the state's companion slots).
                let excluded =
                    self.read_bool(i, "energy_balance") && self.read_int(i, "lyapunov") != 0;
                if !(wn.is_finite() && wn > 0.0) || excluded {
                    expect = Expect::Is(ERROR);
                }
            }
        }
        let (s, _, after) = self.on_instance(i, f, String::new(), expect, |api, c| {
            // SAFETY: live component.
            unsafe {
                match f {
                    F::EnterInitializationMode => (api.enter_initialization_mode)(c),
                    F::ExitInitializationMode => (api.exit_initialization_mode)(c),
                    F::Terminate => (api.terminate)(c),
                    F::Reset => (api.reset)(c),
                    _ => (api.cancel_step)(c),
                }
            }
        });
        if s == OK {
            let inst = &mut self.insts[i];
            match f {
                F::EnterInitializationMode => inst.f.st = St::InitializationMode,
                F::ExitInitializationMode => {
                    inst.f.st = St::StepComplete;
                    inst.f.time = inst.f.start;
                    inst.f.last = inst.f.start;
                }
                F::Terminate => inst.f.st = St::Terminated,
                F::Reset => {
                    inst.f = Fields::FRESH;
                    if after.bytes != self.models[inst.model].fresh {
                        self.fail("fmi2Reset does not give the state of a new instance");
                    }
                }
                _ => {}
            }
        }
        self.finish(i, after);
    }

    // --- values ------------------------------------------------------------------------

    /// A value reference: mostly one of the model's (scalars more than recorder slots),
    /// sometimes another model's or none at all.
    fn some_vr(&mut self, m: usize, ty: Option<VarType>) -> u32 {
        let vars = self.models[m].info.variables;
        match self.below(100) {
            0..=79 => {
                let scalars: Vec<&Variable> = vars
                    .iter()
                    .filter(|v| {
                        v.vr < 1000 && ty.map_or(true, |t| v.ty == t || self.src.below(4) == 0)
                    })
                    .collect();
                if scalars.is_empty() {
                    return 1;
                }
                scalars[self.below(scalars.len() as u64) as usize].vr
            }
            80..=86 => vars[self.below(vars.len() as u64) as usize].vr,
            87..=90 => {
                let o = self.models[1 - m].info.variables;
                o[self.below(o.len() as u64) as usize].vr
            }
            _ => self.pick(&[
                0,
                34,
                39,
                43,
                49,
                75,
                89,
                1000,
                1513,
                1257,
                4096,
                u32::MAX,
                0x8000_0000,
            ]),
        }
    }

    fn some_real(&mut self, v: Option<&Variable>) -> f64 {
        let start = match v.map(|v| v.start) {
            Some(Start::Real(x)) => x,
            _ => 1.0,
        };
        match self.below(100) {
            0..=59 => {
                if start == 0.0 {
                    2.0 * self.unit() - 1.0
                } else {
                    start * (0.6 + 1.2 * self.unit())
                }
            }
            60..=71 => {
                let ends: Vec<f64> = v
                    .into_iter()
                    .flat_map(|v| [v.range.min, v.range.max])
                    .filter_map(|b| match b {
                        Bound::None => None,
                        Bound::Inclusive(x) | Bound::Exclusive(x) => Some(x),
                    })
                    .collect();
                if ends.is_empty() {
                    return self.pick(&SPECIAL_REALS);
                }
                let e = self.pick(&ends);
                match self.below(3) {
                    0 => e,
                    1 => next_up(e),
                    _ => next_down(e),
                }
            }
            72..=89 => self.pick(&SPECIAL_REALS),
            _ => f64::from_bits(self.src.next_u64()),
        }
    }

    fn some_int(&mut self, v: Option<&Variable>) -> i32 {
        let start = match v.map(|v| v.start) {
            Some(Start::Integer(x)) => x,
            _ => 1,
        };
        match self.below(100) {
            0..=54 => start.saturating_add(self.below(9) as i32 - 4).max(0),
            55..=59 => start.saturating_mul(2),
            60..=74 => {
                let (lo, hi) = v.map_or((0.0, 1.0), |v| {
                    let e = |b: Bound| match b {
                        Bound::Inclusive(x) | Bound::Exclusive(x) => x,
                        Bound::None => 0.0,
                    };
                    (e(v.range.min), e(v.range.max))
                });
                let e = self.pick(&[lo, hi]) as i32;
                e.saturating_add(self.below(3) as i32 - 1)
            }
            75..=89 => self.pick(&SPECIAL_INTS),
            _ => self.src.next_u64() as i32,
        }
    }

    /// How many values: mostly one, sometimes none or many.
    fn some_count(&mut self) -> usize {
        match self.below(100) {
            0..=54 => 1,
            55..=84 => 2 + self.below(4) as usize,
            85..=91 => 0,
            _ => 6 + self.below(20) as usize,
        }
    }

    /// A pointer argument for `n` elements at `p`: usually `p`; NULL now and then; for a
    /// count of 0 also a dangling pointer (never dereferenced: the count is 0).
    fn some_ptr<T>(&mut self, p: *const T, n: usize) -> (*const T, bool) {
        if n == 0 {
            return match self.below(3) {
                0 => (null(), false),
                1 => (std::ptr::NonNull::<T>::dangling().as_ptr(), false),
                _ => (p, false),
            };
        }
        if self.chance(6) {
            (null(), true)
        } else {
            (p, false)
        }
    }

    fn fuzz_get<T: Copy + PartialEq + std::fmt::Debug + Default>(
        &mut self,
        f: F,
        i: usize,
        ty: VarType,
    ) {
        let m = self.insts[i].model;
        let st = self.insts[i].f.st;
        let n = self.some_count();
        let vrs: Vec<u32> = (0..n).map(|_| self.some_vr(m, Some(ty))).collect();
        let sentinel: T = sentinel::<T>();
        let mut out = vec![sentinel; n.max(1)];
        let (vp, vnull) = self.some_ptr(vrs.as_ptr(), n);
        let (op, onull) = self.some_ptr(out.as_mut_ptr().cast_const(), n);
        let info = self.models[m].info;
        let known = vrs
            .iter()
            .all(|&vr| info.variable(vr).is_some_and(|v| v.ty == ty));
        let want = if standard_allows(f, st) && !vnull && !onull && known {
            OK
        } else {
            ERROR
        };
        let desc = format!(
            "(vr={vrs:?}{}{})",
            if vnull { " vr=NULL" } else { "" },
            if onull { " value=NULL" } else { "" }
        );
        let (s, _, after) = self.on_instance(i, f, desc, Expect::Is(want), |api, c| {
            // SAFETY: `vp` and `op` are NULL, dangling with a count of 0, or point to `n`
            // elements (`out` has at least `n`); T is the value type of `f`.
            unsafe {
                match f {
                    F::GetReal => (api.get_real)(c, vp, n, op.cast_mut().cast()),
                    F::GetInteger => (api.get_integer)(c, vp, n, op.cast_mut().cast()),
                    _ => (api.get_boolean)(c, vp, n, op.cast_mut().cast()),
                }
            }
        });
        if s != OK {
            if out.iter().any(|x| *x != sentinel) {
                self.fail(format!("the refused {} wrote values: {out:?}", f.name()));
            }
        } else if let Some(values) = &after.values {
            // What the call returned is what the snapshot reads.
            let md = &self.models[m];
            for (k, &vr) in vrs.iter().enumerate() {
                let bits = match ty {
                    VarType::Real => {
                        let at = md.reals.iter().position(|&x| x == vr).expect("known");
                        values.reals[at]
                    }
                    VarType::Integer => {
                        let at = md.ints.iter().position(|&x| x == vr).expect("known");
                        values.ints[at] as u32 as u64
                    }
                    VarType::Boolean => {
                        let at = md.bools.iter().position(|&x| x == vr).expect("known");
                        values.bools[at] as u32 as u64
                    }
                };
                let got = as_bits(&out[k]);
                if got != bits {
                    self.fail(format!(
                        "{} returned {:?} for vr {vr}, a second read gives bits {bits:#x}",
                        f.name(),
                        out[k]
                    ));
                }
            }
        }
        self.finish(i, after);
    }

    fn fuzz_string(&mut self, f: F, i: usize) {
        let m = self.insts[i].model;
        let st = self.insts[i].f.st;
        let n = self.pick(&[0usize, 0, 1, 2]);
        let vrs: Vec<u32> = (0..n).map(|_| self.some_vr(m, None)).collect();
        let text = CString::new("a string").expect("ok");
        let mut strings: Vec<fmi2String> = vec![text.as_ptr(); n.max(1)];
        let (vp, vnull) = self.some_ptr(vrs.as_ptr(), n);
        let (sp, snull) = self.some_ptr(strings.as_mut_ptr().cast_const(), n);
        // This FMU has no String variables: only an empty call succeeds.
        let want = if standard_allows(f, st) && n == 0 {
            OK
        } else {
            ERROR
        };
        let desc = format!(
            "(vr={vrs:?}{}{})",
            if vnull { " vr=NULL" } else { "" },
            if snull { " value=NULL" } else { "" }
        );
        let (_, _, after) = self.on_instance(i, f, desc, Expect::Is(want), |api, c| {
            // SAFETY: as for the other getters/setters; the strings are valid C strings.
            unsafe {
                if f == F::GetString {
                    (api.get_string)(c, vp, n, sp.cast_mut())
                } else {
                    (api.set_string)(c, vp, n, sp)
                }
            }
        });
        if strings.iter().any(|&p| p != text.as_ptr()) {
            self.fail(format!("{} wrote a string pointer", f.name()));
        }
        self.finish(i, after);
    }

    fn fuzz_set(&mut self, f: F, i: usize, ty: VarType) {
        let m = self.insts[i].model;
        let st = self.insts[i].f.st;
        let info = self.models[m].info;
        let n = self.some_count();
        let vrs: Vec<u32> = (0..n).map(|_| self.some_vr(m, Some(ty))).collect();
        // CombiningGear: the tunable `lyapunov`, switched on after initialization, would take
        // the state slots of `energy_balance`'s integrals, so it is refused while that is on.
        let lyapunov_excluded = m == 0
            && ty == VarType::Integer
            && !matches!(st, St::Instantiated | St::InitializationMode)
            && standard_allows(f, st)
            && self.read_bool(i, "energy_balance");
        let mut reals = Vec::with_capacity(n);
        let mut ints = Vec::with_capacity(n);
        let mut valid = standard_allows(f, st);
        for &vr in &vrs {
            let v = info.variable(vr);
            match ty {
                VarType::Real => {
                    let x = self.some_real(v);
                    reals.push(x);
                    valid &= v.is_some_and(|v| v.ty == ty && settable_in(v, st) && in_range(v, x));
                }
                VarType::Integer => {
                    let x = self.some_int(v);
                    ints.push(x);
                    valid &= v.is_some_and(|v| {
                        v.ty == ty && settable_in(v, st) && in_range(v, f64::from(x))
                    });
                    valid &=
                        !(lyapunov_excluded && x != 0 && v.is_some_and(|v| v.name == "lyapunov"));
                }
                VarType::Boolean => {
                    let x = self.pick(&[fmi2False, fmi2True, fmi2True, 2, -1, i32::MIN]);
                    ints.push(x);
                    valid &= v.is_some_and(|v| v.ty == ty && settable_in(v, st));
                }
            }
        }
        let (vp, vnull) = self.some_ptr(vrs.as_ptr(), n);
        let (rp, rnull) = self.some_ptr(reals.as_ptr(), n);
        let (ip, inull) = self.some_ptr(ints.as_ptr(), n);
        let value_null = if ty == VarType::Real { rnull } else { inull };
        valid &= !vnull && !value_null;
        let want = if !valid {
            Expect::Is(ERROR)
        } else if n == 0 {
            Expect::Is(OK)
        } else {
            Expect::OkOrNotFinite
        };
        let shown: Vec<String> = if ty == VarType::Real {
            reals.iter().map(|&x| show(x)).collect()
        } else {
            ints.iter().map(|x| x.to_string()).collect()
        };
        let desc = format!(
            "(vr={vrs:?}, value=[{}]{}{})",
            shown.join(", "),
            if vnull { " vr=NULL" } else { "" },
            if value_null { " value=NULL" } else { "" }
        );
        let (s, before, after) = self.on_instance(i, f, desc, want, |api, c| {
            // SAFETY: NULL, dangling with a count of 0, or `n` elements each.
            unsafe {
                match f {
                    F::SetReal => (api.set_real)(c, vp, n, rp),
                    F::SetInteger => (api.set_integer)(c, vp, n, ip),
                    _ => (api.set_boolean)(c, vp, n, ip),
                }
            }
        });
        if s == OK {
            if let (Some(b), Some(a)) = (&before.values, &after.values) {
                self.check_set_effect(m, ty, &vrs, &reals, &ints, b, a);
            }
        }
        self.finish(i, after);
    }

    /// After a successful set: each variable set reads back as the last value given for it
    /// (Booleans as fmi2True/fmi2False), and no other parameter or input changed.
    #[allow(clippy::too_many_arguments)]
    fn check_set_effect(
        &self,
        m: usize,
        ty: VarType,
        vrs: &[u32],
        reals: &[f64],
        ints: &[i32],
        b: &Values,
        a: &Values,
    ) {
        let md = &self.models[m];
        for (k, &vr) in vrs.iter().enumerate().rev() {
            if vrs[k + 1..].contains(&vr) {
                continue;
            }
            let ok = match ty {
                VarType::Real => {
                    let at = md.reals.iter().position(|&x| x == vr).expect("known");
                    a.reals[at] == reals[k].to_bits()
                }
                VarType::Integer => {
                    let at = md.ints.iter().position(|&x| x == vr).expect("known");
                    a.ints[at] == ints[k]
                }
                VarType::Boolean => {
                    let at = md.bools.iter().position(|&x| x == vr).expect("known");
                    a.bools[at] == i32::from(ints[k] != fmi2False)
                }
            };
            if !ok {
                let name = md.info.variable(vr).map_or("?", |v| v.name);
                self.fail(format!(
                    "after a successful set, {name} does not read back as the value set"
                ));
            }
        }
        // Parameters and inputs not set keep their values.
        for (list, before, after, t) in [
            (
                &md.reals,
                b.reals.iter().map(|&x| x as i128).collect::<Vec<_>>(),
                a.reals.iter().map(|&x| x as i128).collect::<Vec<_>>(),
                VarType::Real,
            ),
            (
                &md.ints,
                b.ints.iter().map(|&x| x as i128).collect(),
                a.ints.iter().map(|&x| x as i128).collect(),
                VarType::Integer,
            ),
            (
                &md.bools,
                b.bools.iter().map(|&x| x as i128).collect(),
                a.bools.iter().map(|&x| x as i128).collect(),
                VarType::Boolean,
            ),
        ] {
            for (k, &vr) in list.iter().enumerate() {
                let v = md.info.variable(vr).expect("known");
                let independent = matches!(v.causality, Causality::Parameter | Causality::Input);
                if independent && !(t == ty && vrs.contains(&vr)) && before[k] != after[k] {
                    self.fail(format!("setting {vrs:?} changed {}", v.name));
                }
            }
        }
    }

    // --- FMU states --------------------------------------------------------------------

    fn handle_of(&self, p: fmi2FMUstate) -> Option<usize> {
        self.handles.iter().position(|h| h.ptr == p)
    }

    /// Frees handle `k` through instance `i` (a checking call).
    fn release_handle(&mut self, k: usize, i: usize) {
        let mut h = self.handles.swap_remove(k);
        self.stats.check_calls += 1;
        // SAFETY: a live handle from this library, freed once.
        let s = unsafe { (self.api.free_fmu_state)(self.insts[i].c, &mut h.ptr) };
        if s != OK || !h.ptr.is_null() {
            self.fail("freeing a live FMU state failed");
        }
        self.insts[i].log.take();
    }

    /// The out-slot of a get/deserialize: a fresh NULL (a new handle), or a live handle
    /// to be reused, or (`null_slot`) no slot at all.
    fn some_slot(&mut self) -> (fmi2FMUstate, bool) {
        if self.chance(5) {
            return (null_mut(), true);
        }
        if !self.handles.is_empty() && self.chance(25) {
            let k = self.below(self.handles.len() as u64) as usize;
            return (self.handles[k].ptr, false);
        }
        (null_mut(), false)
    }

    fn fuzz_get_state(&mut self, i: usize) {
        let (mut slot, null_slot) = self.some_slot();
        if slot.is_null() && !null_slot && self.handles.len() >= self.config.max_handles {
            let k = self.below(self.handles.len() as u64) as usize;
            self.release_handle(k, i);
        }
        let old = slot;
        let want = if null_slot { ERROR } else { OK };
        let desc = format!(
            "({})",
            if null_slot {
                "NULL".into()
            } else if old.is_null() {
                "new".into()
            } else {
                format!("reuse {old:p}")
            }
        );
        let (s, before, after) =
            self.on_instance(i, F::GetFMUstate, desc, Expect::Is(want), |api, c| {
                // SAFETY: NULL, or a valid slot holding NULL or a live handle.
                unsafe { (api.get_fmu_state)(c, if null_slot { null_mut() } else { &mut slot }) }
            });
        if s == OK {
            if slot.is_null() || (!old.is_null() && slot != old) {
                self.fail("fmi2GetFMUstate did not return (or reuse) a handle");
            }
            let bytes = self.serialized(i, slot);
            if bytes != after.bytes {
                self.fail("the saved state is not the instance's state");
            }
            let saved = Saved {
                ptr: slot,
                model: self.insts[i].model,
                f: self.insts[i].f,
                bytes,
                values: Some(before.values.clone()),
            };
            match self.handle_of(slot) {
                Some(k) => self.handles[k] = saved,
                None => self.handles.push(saved),
            }
        }
        self.finish(i, after);
    }

    /// The bytes of handle `p` (checking calls).
    fn serialized(&mut self, i: usize, p: fmi2FMUstate) -> Vec<u8> {
        let c = self.insts[i].c;
        let mut n = 0usize;
        self.stats.check_calls += 2;
        // SAFETY: live handle, valid out-pointer.
        let s1 = unsafe { (self.api.serialized_fmu_state_size)(c, p, &mut n) };
        let mut b = vec![0u8; n];
        // SAFETY: room for `n` bytes.
        let s2 = unsafe { (self.api.serialize_fmu_state)(c, p, b.as_mut_ptr().cast(), n) };
        if s1 != OK || s2 != OK {
            self.fail("serializing a live handle failed");
        }
        b
    }

    fn fuzz_set_state(&mut self, i: usize) {
        let m = self.insts[i].model;
        let k = (!self.handles.is_empty() && self.chance(94))
            .then(|| self.below(self.handles.len() as u64) as usize);
        let p = k.map_or(null_mut(), |k| self.handles[k].ptr);
        let same_model = k.is_some_and(|k| self.handles[k].model == m);
        let want = if same_model { OK } else { ERROR };
        let desc = format!(
            "({})",
            k.map_or("NULL".into(), |k| format!(
                "{p:p} of model {}",
                self.handles[k].model
            ))
        );
        let (s, _, after) =
            self.on_instance(i, F::SetFMUstate, desc, Expect::Is(want), |api, c| {
                // SAFETY: NULL or a live handle.
                unsafe { (api.set_fmu_state)(c, p) }
            });
        if s == OK {
            let h = &self.handles[k.expect("a handle")];
            self.insts[i].f = h.f;
            // Restoring reproduces the saved state bit for bit (a forged one up to the
            // undefined stop time, which is written back as the canonical NaN).
            if after.bytes != canonical(&h.bytes) {
                self.fail("after fmi2SetFMUstate the instance's state is not the one saved");
            }
            if let Some(values) = &h.values {
                if *values != after.values {
                    self.fail(
                        "after fmi2SetFMUstate the variables are not those of the saved state",
                    );
                }
            }
        }
        self.finish(i, after);
    }

    fn fuzz_free_state(&mut self, i: usize) {
        let kind = self.below(100);
        let k = (kind >= 15 && !self.handles.is_empty())
            .then(|| self.below(self.handles.len() as u64) as usize);
        let null_slot = kind < 5;
        let mut slot = k.map_or(null_mut(), |k| self.handles[k].ptr);
        let want = if null_slot { ERROR } else { OK };
        let desc = format!(
            "({})",
            if null_slot {
                "NULL slot".into()
            } else {
                format!("{slot:p}")
            }
        );
        let (s, _, after) =
            self.on_instance(i, F::FreeFMUstate, desc, Expect::Is(want), |api, c| {
                // SAFETY: NULL, or a slot holding NULL or a live handle (freed once).
                unsafe { (api.free_fmu_state)(c, if null_slot { null_mut() } else { &mut slot }) }
            });
        if s == OK {
            if !slot.is_null() {
                self.fail("fmi2FreeFMUstate did not set the handle to NULL");
            }
            if let Some(k) = k {
                self.handles.swap_remove(k);
            }
        }
        self.finish(i, after);
    }

    fn fuzz_state_size(&mut self, i: usize) {
        let k = (!self.handles.is_empty() && self.chance(92))
            .then(|| self.below(self.handles.len() as u64) as usize);
        let p = k.map_or(null_mut(), |k| self.handles[k].ptr);
        let null_size = self.chance(6);
        let mut n = usize::MAX;
        let want = if k.is_some() && !null_size { OK } else { ERROR };
        let (s, _, after) = self.on_instance(
            i,
            F::SerializedFMUstateSize,
            format!("({p:p}, size={})", if null_size { "NULL" } else { "&n" }),
            Expect::Is(want),
            |api, c| {
                // SAFETY: NULL or a live handle; NULL or a valid out-pointer.
                unsafe {
                    (api.serialized_fmu_state_size)(
                        c,
                        p,
                        if null_size { null_mut() } else { &mut n },
                    )
                }
            },
        );
        if s == OK && n != self.handles[k.expect("handle")].bytes.len() {
            self.fail(format!("fmi2SerializedFMUstateSize says {n}"));
        } else if s != OK && n != usize::MAX {
            self.fail("the refused fmi2SerializedFMUstateSize wrote the size");
        }
        self.finish(i, after);
    }

    fn fuzz_serialize(&mut self, i: usize) {
        let k = (!self.handles.is_empty() && self.chance(92))
            .then(|| self.below(self.handles.len() as u64) as usize);
        let p = k.map_or(null_mut(), |k| self.handles[k].ptr);
        let len = k.map_or(0, |k| self.handles[k].bytes.len());
        let size = match self.below(100) {
            0..=59 => len,
            60..=74 => len + 1 + self.below(64) as usize,
            75..=89 => len.saturating_sub(1 + self.below(len.max(1) as u64) as usize),
            _ => 0,
        };
        let mut buf = vec![0xa5u8; size.max(len) + 16];
        let null_buf = self.chance(8);
        let want = if k.is_some() && size >= len && !null_buf {
            OK
        } else {
            ERROR
        };
        let bp = if null_buf {
            null_mut()
        } else {
            buf.as_mut_ptr()
        };
        let (s, _, after) = self.on_instance(
            i,
            F::SerializeFMUstate,
            format!(
                "({p:p}, size={size} of {len}{})",
                if null_buf { ", NULL buffer" } else { "" }
            ),
            Expect::Is(want),
            |api, c| {
                // SAFETY: NULL or a live handle; the buffer is NULL or has room for `size`.
                unsafe { (api.serialize_fmu_state)(c, p, bp.cast(), size) }
            },
        );
        if s == OK {
            let h = &self.handles[k.expect("handle")];
            if buf[..len] != h.bytes[..] || buf[len..].iter().any(|&b| b != 0xa5) {
                self.fail("fmi2SerializeFMUstate did not write exactly the state's bytes");
            }
        } else if buf.iter().any(|&b| b != 0xa5) {
            self.fail("the refused fmi2SerializeFMUstate wrote into the buffer");
        }
        self.finish(i, after);
    }

    /// A serialized state for `fmi2DeSerializeFMUstate` and what the reference expects of
    /// it: (bytes, expectation, forged, description).
    fn some_state_bytes(&mut self, m: usize) -> (Vec<u8>, Expect, bool, String) {
        let live: Vec<usize> = (0..self.handles.len()).collect();
        let base = if !live.is_empty() && self.chance(80) {
            let k = self.pick(&live);
            (self.handles[k].bytes.clone(), self.handles[k].model)
        } else {
            let mm = if self.chance(80) { m } else { 1 - m };
            (self.models[mm].fresh.clone(), mm)
        };
        let (mut b, bm) = base;
        let own = if bm == m {
            Expect::Is(OK)
        } else {
            Expect::Is(ERROR)
        };
        match self.below(100) {
            0..=39 => (b, own, false, format!("a state of model {bm}")),
            40..=47 => {
                let n = self.below(b.len() as u64) as usize;
                b.truncate(n);
                (b, Expect::Is(ERROR), false, format!("truncated to {n}"))
            }
            48..=51 => {
                let n = 1 + self.below(16) as usize;
                let extra = self.src.bytes(n);
                b.extend_from_slice(&extra);
                (b, Expect::Is(ERROR), false, "extended".into())
            }
            52..=59 => {
                let at = self.below(b.len() as u64) as usize;
                let bit = 1u8 << self.below(8);
                b[at] ^= bit;
                (b, Expect::Is(ERROR), false, format!("bit flip at {at}"))
            }
            60..=65 => {
                let n = self.below(b.len() as u64 * 2) as usize;
                let r = self.src.bytes(n);
                (r, Expect::Is(ERROR), false, format!("{n} random bytes"))
            }
            66..=71 => {
                // A header field edited and the checksum recomputed: still refused.
                let (at, what) = self.pick(&[
                    (4usize, "version"),
                    (8, "GUID hash"),
                    (16, "length"),
                    (0, "magic"),
                ]);
                b[at] ^= 1 << self.below(8);
                reseal(&mut b);
                (
                    b,
                    Expect::Is(ERROR),
                    false,
                    format!("{what} edited, resealed"),
                )
            }
            72..=75 => {
                // Payload shortened or lengthened with a consistent length field.
                let n = b.len() - HEADER - 8;
                let keep = self.below(n as u64) as usize;
                let grow = self.chance(50);
                let mut body = b[..HEADER + if grow { n } else { keep }].to_vec();
                if grow {
                    let n = 1 + self.below(8) as usize;
                    body.extend(self.src.bytes(n));
                }
                let len = (body.len() - HEADER) as u64;
                body[16..24].copy_from_slice(&len.to_le_bytes());
                body.extend_from_slice(&[0; 8]);
                reseal(&mut body);
                (
                    body,
                    Expect::Is(ERROR),
                    false,
                    format!(
                        "payload {} to {len}, resealed",
                        if grow { "grown" } else { "cut" }
                    ),
                )
            }
            _ => {
                // Forged: a field of the payload overwritten, the checksum recomputed. The
                // decoder may accept it (a value in range) or not.
                let desc = self.forge(&mut b);
                reseal(&mut b);
                let want = if bm == m {
                    Expect::OkOrError
                } else {
                    Expect::Is(ERROR)
                };
                (b, want, true, format!("forged: {desc}"))
            }
        }
    }

    /// Overwrites one field of the payload of `b` with a value that breaks things.
    fn forge(&mut self, b: &mut [u8]) -> String {
        let payload = HEADER..b.len() - 8;
        let kinds = self.below(100);
        if kinds < 15 {
            // The instance fields: state code and times.
            let k = self.below(5) as usize;
            if k == 0 {
                let code = self.pick(&[0, 1, 2, 3, 4, 5, 6, 7, -1, i32::MAX]);
                b[CODE_AT..CODE_AT + 4].copy_from_slice(&code.to_le_bytes());
                return format!("state code {code}");
            }
            let x = self.pick(&SPECIAL_REALS);
            let at = TIME_AT + 8 * (k - 1);
            b[at..at + 8].copy_from_slice(&x.to_le_bytes());
            return format!("time field {} = {}", k - 1, show(x));
        }
        let n = payload.len();
        if kinds < 80 {
            // An f64 somewhere in the slave's part: every offset, since the fields are not
            // all 8-aligned.
            let at = FIELDS_END + self.below((n - (FIELDS_END - HEADER) - 8) as u64) as usize;
            let old = f64::from_le_bytes(b[at..at + 8].try_into().expect("8"));
            let x = match self.below(4) {
                0 => self.pick(&SPECIAL_REALS),
                1 => old * self.pick(&[1e8, 1e12, 1e100, -1.0, 1e-8, 2.0]),
                2 => next_up(old),
                _ => f64::from_bits(self.src.next_u64()),
            };
            b[at..at + 8].copy_from_slice(&x.to_le_bytes());
            return format!("f64 at {at}: {} -> {}", show(old), show(x));
        }
        if kinds < 92 {
            let at = FIELDS_END + self.below((n - (FIELDS_END - HEADER) - 4) as u64) as usize;
            let x = self.pick(&SPECIAL_INTS);
            b[at..at + 4].copy_from_slice(&x.to_le_bytes());
            return format!("i32 at {at} = {x}");
        }
        let at = HEADER + self.below(n as u64) as usize;
        let x = self.pick(&[0u8, 1, 2, 0x7f, 0x80, 0xff]);
        b[at] = x;
        format!("byte at {at} = {x}")
    }

    /// `fmi2DeSerializeFMUstate` of a state chosen by [`Fuzzer::some_state_bytes`].
    fn fuzz_deserialize(&mut self, i: usize) {
        let m = self.insts[i].model;
        let (bytes, mut want, forged, what) = self.some_state_bytes(m);
        self.stats.states_tried += 1;
        if forged {
            self.stats.forged_tried += 1;
        }
        let null_bytes = !bytes.is_empty() && self.chance(3);
        let zero = self.chance(2);
        let (mut slot, null_slot) = self.some_slot();
        if slot.is_null() && !null_slot && self.handles.len() >= self.config.max_handles {
            let k = self.below(self.handles.len() as u64) as usize;
            self.release_handle(k, i);
        }
        let old = slot;
        let old_bytes = self.handle_of(old).map(|k| self.handles[k].bytes.clone());
        let size = if zero { 0 } else { bytes.len() };
        if null_bytes || null_slot || zero {
            want = Expect::Is(ERROR);
        }
        let desc = format!(
            "({what}, {} bytes{}{}{})",
            bytes.len(),
            if null_bytes { ", NULL data" } else { "" },
            if zero { ", size 0" } else { "" },
            if null_slot {
                ", NULL slot"
            } else if old.is_null() {
                ""
            } else {
                ", reuse handle"
            }
        );
        let data = if null_bytes { null() } else { bytes.as_ptr() };
        let (s, _, after) = self.on_instance(i, F::DeSerializeFMUstate, desc, want, |api, c| {
            // SAFETY: `data` is NULL or holds `size` bytes; the slot is NULL or valid and
            // holds NULL or a live handle.
            unsafe {
                (api.de_serialize_fmu_state)(
                    c,
                    data.cast(),
                    size,
                    if null_slot { null_mut() } else { &mut slot },
                )
            }
        });
        if s == OK {
            if slot.is_null() || (!old.is_null() && slot != old) {
                self.fail("fmi2DeSerializeFMUstate did not return (or reuse) a handle");
            }
            if forged {
                self.stats.forged_accepted += 1;
            }
            if self.serialized(i, slot) != bytes {
                self.fail("the deserialized handle does not hold the bytes given");
            }
            let Some(f) = Fields::of_bytes(&bytes) else {
                self.fail("accepted a state whose instance fields are not valid");
            };
            // A state some live handle holds has that handle's values.
            let values = self
                .handles
                .iter()
                .find(|h| h.bytes == bytes)
                .and_then(|h| h.values.clone());
            let saved = Saved {
                ptr: slot,
                model: m,
                f,
                bytes,
                values,
            };
            match self.handle_of(slot) {
                Some(k) => self.handles[k] = saved,
                None => self.handles.push(saved),
            }
        } else if !null_slot {
            if slot != old {
                self.fail("the refused fmi2DeSerializeFMUstate changed the handle pointer");
            }
            if let Some(ob) = old_bytes {
                if self.serialized(i, old) != ob {
                    self.fail("the refused fmi2DeSerializeFMUstate changed the handle's state");
                }
            }
        }
        self.finish(i, after);
    }

    // --- unsupported, step, status -----------------------------------------------------

    fn fuzz_unsupported(&mut self, f: F, i: usize) {
        let n = self.pick(&[0usize, 1, 3]);
        let vrs = vec![1u32; n.max(1)];
        let order = vec![1i32; n.max(1)];
        let mut vals = vec![0.5f64; n.max(1)];
        let (vp, _) = self.some_ptr(vrs.as_ptr(), n);
        let (op, _) = self.some_ptr(order.as_ptr(), n);
        let (xp, _) = self.some_ptr(vals.as_mut_ptr().cast_const(), n);
        let (_, _, after) =
            self.on_instance(i, f, format!("(n={n})"), Expect::Is(ERROR), |api, c| {
                // SAFETY: NULL or arrays of `n` elements (not read: the functions are not provided).
                unsafe {
                    match f {
                        F::GetDirectionalDerivative => {
                            (api.get_directional_derivative)(c, vp, n, vp, n, xp, xp.cast_mut())
                        }
                        F::SetRealInputDerivatives => {
                            (api.set_real_input_derivatives)(c, vp, n, op, xp)
                        }
                        _ => (api.get_real_output_derivatives)(c, vp, n, op, xp.cast_mut()),
                    }
                }
            });
        if vals.iter().any(|&x| x != 0.5) {
            self.fail(format!("{} wrote values", f.name()));
        }
        self.finish(i, after);
    }

    /// The documented substep count of a step of `h` seconds (MODEL.md §10: equal substeps
    /// of at most mesh period / steps_per_period, refined below omega = 1/2 so that a
    /// natural period still gets steps_per_period / 2; the varying-step method counted by
    /// its largest step, a quarter of a mesh period or of 2 pi), computed at the nominal
    /// mesh frequency omega. Exact for time excitation; a lower bound for angle excitation
    /// (the mesh may turn faster than omega). Also returns the mesh period.
    fn substeps(&mut self, i: usize, h: f64) -> (f64, bool, f64) {
        let gear = self.insts[i].model == 0;
        let omega = self.read_real(i, "omega");
        let spp = f64::from(self.read_int(i, "steps_per_period"));
        let adaptive = self.read_bool(i, "adaptive");
        let period = self.read_real(i, "mesh_period");
        let (span, exact) = if gear {
            let wn = self.read_real(i, "omega_n");
            (h * wn, self.read_int(i, "excitation") == 1)
        } else {
            (h, true)
        };
        let per_period = (spp / (2.0 * omega).min(1.0)).ceil();
        let h_max = std::f64::consts::TAU / (omega * per_period);
        let h_adaptive = std::f64::consts::TAU / (4.0 * omega.max(1.0));
        (
            span / if adaptive { h_adaptive } else { h_max },
            exact,
            period,
        )
    }

    fn fuzz_step(&mut self, i: usize) {
        let st = self.insts[i].f.st;
        let f = self.insts[i].f;
        let (estimate, exact, period) = if st == St::StepComplete {
            self.substeps(i, 1.0)
        } else {
            (1e4, true, 1e-3)
        };
        let per_second = estimate; // substeps per second of step
        let budget = self.config.max_substeps;
        let mut h = match self.below(100) {
            0..=54 => {
                period
                    * self.pick(&[
                        1.0,
                        1.0,
                        0.5,
                        0.25,
                        1.0 / 3.0,
                        2.0,
                        3.0,
                        1.0 / 128.0,
                        0.999_999_9,
                        1.000_000_1,
                        7.0,
                    ])
            }
            55..=64 => self.pick(&[5e-324, 1e-300, 1e-20, f64::MIN_POSITIVE, 1e-12 * period]),
            65..=72 => self.pick(&[1e300, f64::MAX, 1e20, 1e10, 1e7]),
            73..=82 => self.pick(&[
                0.0,
                -0.0,
                -period,
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                -1e-300,
            ]),
            _ => 10.0 * period * self.unit(),
        };
        if let Some(stop) = f.stop {
            if self.chance(10) {
                h = stop - f.time + self.pick(&[0.0, 0.0, 1e-12, 1e-3, -1e-6]);
            }
        }
        // Keep valid steps affordable: scale one that would need more than the budget down
        // (a step so large that it must be refused stays, it costs nothing).
        let cost = h * per_second;
        let limit = combining_gear::engine::MAX_SUBSTEPS_PER_CALL;
        if cost.is_finite() && cost > budget && cost <= 1.01 * limit {
            h *= budget / cost * self.unit();
        }
        let cp = match self.below(100) {
            0..=79 => f.time,
            80..=84 => {
                f.time + 1e-12 * f.time.abs().max(h.abs()).max(f64::MIN_POSITIVE) * self.unit()
            }
            85..=89 => f.time + self.pick(&[1e-3, -1e-3, 1.0]) * h.abs().max(1e-6),
            90..=94 => self.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -f.time - 1.0]),
            _ => f.last - period,
        };
        let no_set = self.pick(&[fmi2False, fmi2True, 9]);
        // The reference's checks (FMI 2.0 §4.2.1 and the README's contract): state,
        // h > 0 and finite, the communication point where the last step ended (to 1e-9 of
        // the larger of |t| and h), the end not past the stop time (to 1e-9 likewise),
        // then the substep limit of 2.5e8 per call.
        let allowed = standard_allows(F::DoStep, st);
        let tol = 1e-9 * f.time.abs().max(h).max(f64::MIN_POSITIVE);
        let end = cp + h;
        let args_ok = h.is_finite()
            && h > 0.0
            && cp.is_finite()
            && (cp - f.time).abs() <= tol
            && f.stop
                .map_or(true, |stop| end <= stop + 1e-9 * stop.abs().max(h));
        let substeps = estimate * h;
        let must_refuse = !(substeps.is_finite()) || substeps > limit * (1.0 + 1e-6);
        let may_refuse = !exact || substeps > limit * (1.0 - 1e-6);
        let desc = format!(
            "(t={}, h={}, noSetPrior={no_set}) [t_ref={}, ~{substeps:.3e} substeps]",
            show(cp),
            show(h),
            show(f.time)
        );
        let want = if allowed && args_ok && !must_refuse {
            Expect::OkOrError
        } else {
            Expect::Is(ERROR)
        };
        self.cur = Some(i);
        let before = self.snapshot(i);
        let enabled = self.insts[i].enabled;
        let t0 = self.begin(
            F::DoStep,
            format!("fmi2DoStep#{}[{st:?}] {desc}", self.insts[i].name),
        );
        // SAFETY: live component, plain values.
        let s = unsafe { (self.api.do_step)(self.insts[i].c, cp, h, no_set) };
        self.end(F::DoStep, t0, Some(s));
        let log = self.insts[i].log.take();
        self.check_status(F::DoStep, s, want, &log);
        self.check_log(i, &log, s, enabled, enabled);
        let after = self.snapshot(i);
        if s == OK {
            self.stats.steps_ok += 1;
            self.stats.periods += h / period;
            let inst = &mut self.insts[i];
            inst.f.time = end;
            inst.f.last = end;
        } else {
            let failed = Fields::of_bytes(&after.bytes).is_some_and(|g| g.st == St::Error)
                && st != St::Error;
            if failed {
                // The integration failed: only a valid step may, the state before the step
                // is kept, the instance is in Error.
                self.stats.steps_failed += 1;
                if want != Expect::OkOrError {
                    self.fail("a refused step moved the instance to Error");
                }
                if without_code(&before.bytes) != without_code(&after.bytes)
                    || before.values != after.values
                {
                    self.fail("a failed step did not restore the state before it");
                }
                let why = log.iter().any(|e| {
                    e.message.contains("diverged") || e.message.contains("integrator failed")
                });
                if !why && self.insts[i].logger && enabled & ERR_BIT != 0 {
                    self.fail(format!("a failed step logged no reason: {log:?}"));
                }
                self.insts[i].f.st = St::Error;
            } else {
                self.stats.steps_refused += 1;
                if before != after {
                    self.fail("the refused fmi2DoStep changed the instance");
                }
                if want == Expect::OkOrError && !may_refuse {
                    self.fail(format!(
                        "a valid step of ~{substeps:.3e} substeps was refused: {log:?}"
                    ));
                }
            }
        }
        self.finish(i, after);
    }

    fn fuzz_status(&mut self, f: F, i: usize) {
        let st = self.insts[i].f.st;
        let kind = if self.chance(85) {
            self.below(4) as i32
        } else {
            self.pick(&[-1, 4, 100, i32::MIN])
        };
        let null_value = self.chance(10);
        let mut buf = [0x5au8; 16];
        let vp = if null_value {
            null_mut()
        } else {
            buf.as_mut_ptr()
        };
        let valid_kind = (0..4).contains(&kind);
        let want = if !standard_allows(f, st) || !valid_kind {
            ERROR
        } else {
            match f {
                F::GetRealStatus if kind == 2 => {
                    if null_value {
                        ERROR
                    } else {
                        OK
                    }
                }
                F::GetBooleanStatus if kind == 3 => {
                    if null_value {
                        ERROR
                    } else {
                        OK
                    }
                }
                F::GetRealStatus | F::GetBooleanStatus => DISCARD,
                _ => {
                    if null_value {
                        ERROR
                    } else {
                        DISCARD
                    }
                }
            }
        };
        let (s, _, after) = self.on_instance(
            i,
            f,
            format!("(kind={kind}{})", if null_value { ", NULL" } else { "" }),
            Expect::Is(want),
            |api, c| {
                // SAFETY: NULL or 16 writable bytes, enough for any of the value types.
                unsafe {
                    match f {
                        F::GetStatus => (api.get_status)(c, kind, vp.cast()),
                        F::GetRealStatus => (api.get_real_status)(c, kind, vp.cast()),
                        F::GetIntegerStatus => (api.get_integer_status)(c, kind, vp.cast()),
                        F::GetBooleanStatus => (api.get_boolean_status)(c, kind, vp.cast()),
                        _ => (api.get_string_status)(c, kind, vp.cast()),
                    }
                }
            },
        );
        if s == OK {
            let word = u64::from_le_bytes(buf[..8].try_into().expect("8"));
            let good = match f {
                F::GetRealStatus => word == self.insts[i].f.last.to_bits(),
                _ => buf[..4] == fmi2False.to_le_bytes() && buf[4..] == [0x5a; 12],
            };
            if !good {
                self.fail(format!("{} wrote {buf:?}", f.name()));
            }
        } else if buf != [0x5a; 16] {
            self.fail(format!(
                "the {} that returned {s:?} wrote its value",
                f.name()
            ));
        }
        self.finish(i, after);
    }

    // --- the deserialize target ----------------------------------------------------------

    /// One input of the coverage-guided deserialize target: an instance of a model in a
    /// state, then `fmi2DeSerializeFMUstate` of the input's bytes — raw, or laid over a
    /// valid state (XOR) with the checksum recomputed so the payload decoder is reached —
    /// and, when accepted, `fmi2SetFMUstate`, reads and a short step.
    pub fn deserialize_case(&mut self, data: &[u8]) {
        self.stats.inputs += 1;
        let (head, rest) = data.split_at(data.len().min(2));
        let h0 = head.first().copied().unwrap_or(0);
        let h1 = head.get(1).copied().unwrap_or(0);
        let m = usize::from(h0 & 1);
        let i = self.new_valid_instance(m, "deserialize target");
        // The state to restore into: as chosen, through legal calls.
        self.reach(i, (h0 >> 1) % 4);
        let mut base = {
            let s = self.snapshot(i);
            s.bytes
        };
        let (bytes, forged, what) = match (h0 >> 3) % 4 {
            0 => (rest.to_vec(), false, "raw input".to_owned()),
            1 | 2 => {
                // Overlay at an offset: XOR the input into the valid state.
                let at = usize::from(h1) * base.len() / 256;
                for (k, &b) in rest.iter().enumerate() {
                    if let Some(x) = base.get_mut(HEADER.max(at) + k) {
                        *x ^= b;
                    }
                }
                if base.len() > HEADER + 8 {
                    reseal(&mut base);
                }
                (base, true, format!("xor at {at}, resealed"))
            }
            _ => {
                // The input as the payload of a valid envelope.
                let mut b = base[..HEADER].to_vec();
                b.extend_from_slice(rest);
                let len = rest.len() as u64;
                b[16..24].copy_from_slice(&len.to_le_bytes());
                b.extend_from_slice(&[0; 8]);
                reseal(&mut b);
                (b, true, "payload from the input".to_owned())
            }
        };
        self.fuzz_deserialize_exact(i, bytes, forged, what);
        self.drop_all();
    }

    fn fuzz_deserialize_exact(&mut self, i: usize, bytes: Vec<u8>, forged: bool, what: String) {
        self.stats.states_tried += 1;
        if forged {
            self.stats.forged_tried += 1;
        }
        let mut slot: fmi2FMUstate = null_mut();
        let (s, _, after) = self.on_instance(
            i,
            F::DeSerializeFMUstate,
            format!("({what}, {} bytes)", bytes.len()),
            Expect::OkOrError,
            |api, c| {
                // SAFETY: `bytes` holds `len` bytes; the slot holds NULL.
                unsafe {
                    (api.de_serialize_fmu_state)(c, bytes.as_ptr().cast(), bytes.len(), &mut slot)
                }
            },
        );
        self.finish(i, after);
        if s != OK {
            if !slot.is_null() {
                self.fail("a refused fmi2DeSerializeFMUstate returned a handle");
            }
            return;
        }
        if forged {
            self.stats.forged_accepted += 1;
        }
        let Some(f) = Fields::of_bytes(&bytes) else {
            self.fail("accepted a state whose instance fields are not valid");
        };
        let m = self.insts[i].model;
        self.handles.push(Saved {
            ptr: slot,
            model: m,
            f,
            bytes,
            values: None,
        });
        let k = self.handles.len() - 1;
        // Restore it (must succeed: it was decoded completely), check, and take a step.
        let p = self.handles[k].ptr;
        let (_, _, after) = self.on_instance(
            i,
            F::SetFMUstate,
            "(accepted state)".into(),
            Expect::Is(OK),
            |api, c| {
                // SAFETY: a live handle.
                unsafe { (api.set_fmu_state)(c, p) }
            },
        );
        self.insts[i].f = self.handles[k].f;
        if after.bytes != canonical(&self.handles[k].bytes) {
            self.fail("after fmi2SetFMUstate the instance's state is not the one deserialized");
        }
        self.finish(i, after);
        if self.insts[i].f.st == St::StepComplete {
            self.fuzz_step(i);
        }
    }

    /// Leads instance `i` (fresh) through legal calls into state `target`: 0 Instantiated,
    /// 1 InitializationMode, 2 StepComplete after a step, 3 Terminated.
    fn reach(&mut self, i: usize, target: u8) {
        let api = self.api;
        let c = self.insts[i].c;
        self.stats.check_calls += 5;
        // SAFETY: live component; every call is legal in the state it is made in.
        unsafe {
            if target >= 1 {
                let _ = (api.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0);
                let _ = (api.enter_initialization_mode)(c);
                self.insts[i].f.st = St::InitializationMode;
            }
            if target >= 2 {
                let _ = (api.exit_initialization_mode)(c);
                self.insts[i].f.st = St::StepComplete;
                let period = self.read_real(i, "mesh_period");
                if (api.do_step)(c, 0.0, period, 0) == OK {
                    self.insts[i].f.time = period;
                    self.insts[i].f.last = period;
                }
            }
            if target >= 3 {
                let _ = (api.terminate)(c);
                self.insts[i].f.st = St::Terminated;
            }
        }
        self.insts[i].log.take();
        let s = self.snapshot(i);
        self.finish(i, s);
    }

    /// Frees every handle and instance (checking calls).
    pub fn drop_all(&mut self) {
        if !self.handles.is_empty() {
            let i = match self.insts.is_empty() {
                true => self.new_valid_instance(0, "free handles"),
                false => 0,
            };
            while !self.handles.is_empty() {
                self.release_handle(self.handles.len() - 1, i);
            }
        }
        while !self.insts.is_empty() {
            self.drop_instance(self.insts.len() - 1);
        }
    }
}

impl Drop for Fuzzer<'_> {
    fn drop(&mut self) {
        // Free everything even after a violation (the FMU keeps no global state, so what a
        // failed run leaves cannot disturb the next one, but it would be a leak).
        let api = self.api;
        for h in &mut self.handles {
            if let Some(inst) = self.insts.first() {
                // SAFETY: live handle, freed once.
                unsafe { (api.free_fmu_state)(inst.c, &mut h.ptr) };
            }
        }
        if self.insts.is_empty() && !self.handles.is_empty() {
            let log = Arc::new(Collector::default());
            let cb = callbacks(&log);
            let name = CString::new("cleanup").expect("ok");
            // SAFETY: valid arguments; the instance is freed below, before `log` is dropped.
            unsafe {
                let c = (api.instantiate)(
                    name.as_ptr(),
                    fmi2CoSimulation,
                    self.models[0].guid.as_ptr(),
                    null(),
                    &cb,
                    0,
                    0,
                );
                if !c.is_null() {
                    for h in &mut self.handles {
                        (api.free_fmu_state)(c, &mut h.ptr);
                    }
                    (api.free_instance)(c);
                }
            }
        }
        self.handles.clear();
        for inst in self.insts.drain(..) {
            // SAFETY: live instance, freed once; its collector is dropped after.
            unsafe { (api.free_instance)(inst.c) };
        }
        let mut beats = watchdog().beats.lock().unwrap_or_else(|e| e.into_inner());
        beats.retain(|b| !Arc::ptr_eq(b, &self.beat));
    }
}

/// Recomputes the trailing FNV-1a checksum of a serialized state.
pub fn reseal(b: &mut [u8]) {
    if b.len() < 8 {
        return;
    }
    let n = b.len() - 8;
    let sum = combining_gear::variables::fnv1a64(&b[..n], FNV_BASIS);
    b[n..].copy_from_slice(&sum.to_le_bytes());
}

/// A serialized state as the FMU writes it back after restoring it: the undefined stop
/// time as the canonical NaN.
fn canonical(b: &[u8]) -> Vec<u8> {
    let mut c = b.to_vec();
    let at = TIME_AT + 16;
    if c.len() >= at + 8 + 8 && f64::from_le_bytes(c[at..at + 8].try_into().expect("8")).is_nan() {
        c[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        reseal(&mut c);
    }
    c
}

/// The serialized bytes without the state code and checksum.
fn without_code(b: &[u8]) -> Vec<u8> {
    let mut c = b[..b.len() - 8].to_vec();
    c[CODE_AT..CODE_AT + 4].fill(0);
    c
}

/// A value no getter writes on its own (a NaN payload, i32::MIN): to see that a refused
/// getter wrote nothing.
fn sentinel<T: Copy + Default>() -> T {
    let size = std::mem::size_of::<T>();
    let mut t = T::default();
    // Fill every byte with 0x7f... patterns: for f64 a NaN, for i32 0x7f7f7f7f.
    let p = (&mut t as *mut T).cast::<u8>();
    for k in 0..size {
        // SAFETY: `p` points to `size` bytes of `t`, a plain Copy value (f64 or i32 here)
        // for which every bit pattern is valid.
        unsafe { p.add(k).write(0x7f) };
    }
    t
}

fn as_bits<T: Copy>(x: &T) -> u64 {
    let size = std::mem::size_of::<T>();
    let mut out = [0u8; 8];
    // SAFETY: reading the `size` (4 or 8) bytes of a plain Copy value.
    let b = unsafe { std::slice::from_raw_parts((x as *const T).cast::<u8>(), size) };
    out[..size].copy_from_slice(b);
    if size == 4 {
        u64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    } else {
        u64::from_le_bytes(out)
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

/// Runs the call-sequence fuzzer with seed `seed` for `calls` calls.
pub fn run_seed(api: &Api, seed: u64, calls: u64, config: Config) -> Stats {
    let mut f = Fuzzer::new(
        api,
        Box::new(Rng::new(seed)),
        config,
        &format!("seed {seed}"),
    );
    f.run(calls);
    f.drop_all();
    f.stats.clone()
}
