//! The call-sequence fuzzer of the FMI 3.0 C ABI, Co-Simulation and Model Exchange.
//!
//! Random call sequences over the `fmi3*` exports (instantiation of both interfaces with
//! valid and invalid arguments, Initialization Mode, getters and setters of Float64, Int32
//! and Boolean with scalars, arrays, unknown references and wrong counts, `fmi3DoStep`, the
//! Model Exchange modes and vectors, FMU states saved, restored, serialized and
//! deserialized, Terminate, Reset, and the functions the FMU does not provide), on several
//! instances of both models at once, through the table [`Api3`] (the linked rlib or the
//! packaged library). Beside the FMU runs the reference of [`oracle`]: the state of each
//! instance in the standard's state machine. After every call it is checked that
//! - a call the state does not allow is refused with `fmi3Error`, and a call it allows with
//!   arguments known to be valid succeeds;
//! - a refused call changed nothing: not the state, not a bit of the serialized FMU state,
//!   not a value of any Float64, Int32 or Boolean variable, and wrote no output;
//! - a getter or inquiry changed nothing even when it succeeded;
//! - the state code the FMU serializes is the reference's state;
//! - every refused call logged exactly one error message naming the function (while the
//!   error category is on), and a successful one none;
//! - calls on one instance leave every other instance as it was.
//!
//! A violation panics with the seed, the call number, the call and the calls before it.

#![allow(dead_code)]

pub mod api;
pub mod oracle;

pub use api::{api3_from_env, Api3};
use oracle::{after, allowed, of_code, Allowed, State3, F3};

use super::source::{Rng, Source};
use crate::abi_support::fmi3::{collect, Entry, Log};
use crate::abi_support::{reseal, STATE_CODE_AT, TIME_AT};
use combining_gear::fmi3::layout::{Layout, Role};
use combining_gear::fmi3::types::*;
use combining_gear::gear::GEAR_INFO;
use combining_gear::spur::SPUR_INFO;
use combining_gear::variables::{Causality, ModelInfo, VarType, Variability};
use std::collections::VecDeque;
use std::ffi::{c_void, CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::Arc;

use fmi3Status::{fmi3Error as ERROR, fmi3OK as OK, fmi3Warning as WARNING};

/// What the fuzzer knows of one model.
struct Model3 {
    info: &'static ModelInfo,
    token: CString,
    layout: Layout,
    /// Value references of each type, every element of every array.
    f64s: Vec<u32>,
    i32s: Vec<u32>,
    bools: Vec<u32>,
    /// Number of values `f64s` etc. move.
    n_f64: usize,
    n_i32: usize,
    n_bool: usize,
    /// Float64 parameters and inputs that may be set back to their value in Initialization
    /// Mode, and those that may also be in Event and Step Mode (tunable parameters and
    /// inputs), scalars only.
    init_settable: Vec<u32>,
    run_settable: Vec<u32>,
    nx: usize,
    nz: usize,
}

impl Model3 {
    fn new(info: &'static ModelInfo) -> Self {
        let layout = Layout::of(info);
        let of = |t: VarType| -> (Vec<u32>, usize) {
            let vs: Vec<_> = layout.variables.iter().filter(|v| v.ty() == t).collect();
            (
                vs.iter().map(|v| v.vr).collect(),
                vs.iter().map(|v| v.len()).sum(),
            )
        };
        let (f64s, n_f64) = of(VarType::Real);
        let (i32s, n_i32) = of(VarType::Integer);
        let (bools, n_bool) = of(VarType::Boolean);
        let scalar_reals = || {
            layout.variables.iter().filter(|v| {
                v.ty() == VarType::Real
                    && v.len() == 1
                    && matches!(v.role, Role::Table { .. })
                    && v.dims.is_empty()
            })
        };
        let init_settable = scalar_reals()
            .filter(|v| {
                v.row.causality == Causality::Parameter || v.row.causality == Causality::Input
            })
            .map(|v| v.vr)
            .collect();
        let run_settable = scalar_reals()
            .filter(|v| {
                v.row.causality == Causality::Parameter && v.row.variability == Variability::Tunable
                    || v.row.causality == Causality::Input
            })
            .map(|v| v.vr)
            .collect();
        let nx = info
            .variables
            .iter()
            .filter(|v| v.derivative_of.is_some())
            .count();
        let nz = layout
            .variables
            .iter()
            .filter(|v| matches!(v.role, Role::EventIndicator(_)))
            .count();
        Self {
            info,
            token: CString::new(info.guid()).expect("token"),
            layout,
            f64s,
            i32s,
            bools,
            n_f64,
            n_i32,
            n_bool,
            init_settable,
            run_settable,
            nx,
            nz,
        }
    }
}

/// What an instance looked like: its serialized state and, where readable, every value.
#[derive(Debug, Clone, PartialEq)]
struct Snapshot {
    bytes: Vec<u8>,
    f64s: Vec<u64>,
    i32s: Vec<i32>,
    bools: Vec<u8>,
}

/// One live instance and the reference's view of it.
struct Inst {
    c: fmi3Instance,
    model: usize,
    me: bool,
    st: State3,
    /// Whether refusals are logged (the error category is on).
    err_on: bool,
    log: Arc<Log>,
    last: Snapshot,
}

/// A saved FMU state and what it holds.
struct Handle {
    ptr: fmi3FMUState,
    model: usize,
    me: bool,
    st: State3,
    bytes: Vec<u8>,
}

/// Counters of a run.
#[derive(Debug, Clone)]
pub struct Stats3 {
    /// Fuzzed calls.
    pub calls: u64,
    /// Calls per function ([`F3::ALL`] order), and those that succeeded.
    pub per_function: Vec<u64>,
    pub ok_per_function: Vec<u64>,
    /// Calls made in each state ([`State3::ALL`] order).
    pub states_seen: Vec<u64>,
    /// Steps that failed into the Error state.
    pub steps_failed: u64,
    /// Instances made.
    pub instances: u64,
}

impl Default for Stats3 {
    fn default() -> Self {
        Self {
            calls: 0,
            per_function: vec![0; F3::ALL.len()],
            ok_per_function: vec![0; F3::ALL.len()],
            states_seen: vec![0; State3::ALL.len()],
            steps_failed: 0,
            instances: 0,
        }
    }
}

impl Stats3 {
    /// Adds another run's counters.
    pub fn add(&mut self, o: &Stats3) {
        self.calls += o.calls;
        for k in 0..35 {
            self.per_function[k] += o.per_function[k];
            self.ok_per_function[k] += o.ok_per_function[k];
        }
        for k in 0..6 {
            self.states_seen[k] += o.states_seen[k];
        }
        self.steps_failed += o.steps_failed;
        self.instances += o.instances;
    }

    /// A table of the counters.
    pub fn report(&self) -> String {
        let mut s = format!(
            "FMI 3.0: {} calls, {} instances, {} failed steps\n",
            self.calls, self.instances, self.steps_failed
        );
        for f in F3::ALL {
            s += &format!(
                "  {:<40} {:>7} calls {:>7} ok\n",
                f.name(),
                self.per_function[f.index()],
                self.ok_per_function[f.index()]
            );
        }
        for st in State3::ALL {
            s += &format!("  in {:<30?} {:>7}\n", st, self.states_seen[st.index()]);
        }
        s
    }
}

/// The FMI 3.0 fuzzer.
pub struct Fuzzer3<'a> {
    api: &'a Api3,
    src: Rng,
    label: String,
    models: [Model3; 2],
    insts: Vec<Inst>,
    handles: Vec<Handle>,
    /// Counters.
    pub stats: Stats3,
    history: VecDeque<String>,
    /// The state after the next successful checked call, when the call decides it
    /// (`fmi3SetFMUState`: the saved state's).
    pending_after: Option<State3>,
}

/// Most instances and handles alive at once.
const MAX_INSTANCES: usize = 3;
const MAX_HANDLES: usize = 6;

impl<'a> Fuzzer3<'a> {
    /// A fuzzer of `api` with the choices of seed `seed`.
    pub fn new(api: &'a Api3, seed: u64) -> Self {
        Self {
            api,
            src: Rng::new(seed),
            label: format!("FMI 3.0 seed {seed}"),
            models: [Model3::new(&GEAR_INFO), Model3::new(&SPUR_INFO)],
            insts: Vec::new(),
            handles: Vec::new(),
            stats: Stats3::default(),
            history: VecDeque::new(),
            pending_after: None,
        }
    }

    fn below(&mut self, n: u64) -> u64 {
        self.src.below(n)
    }
    fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }

    fn note(&mut self, what: String) {
        if self.history.len() == 40 {
            self.history.pop_front();
        }
        self.history.push_back(what);
    }

    #[track_caller]
    fn fail(&self, why: String) -> ! {
        let calls: Vec<&str> = self.history.iter().map(String::as_str).collect();
        panic!(
            "{}, call {}: {why}\n-- the calls before, last one last:\n  {}",
            self.label,
            self.stats.calls,
            calls.join("\n  ")
        );
    }

    // --- instances and snapshots -------------------------------------------------------

    /// Instantiates (unchecked arguments) and returns the handle and its log.
    fn raw_instantiate(
        &self,
        name: Option<&CStr>,
        token: &CStr,
        me: bool,
        event_mode: bool,
    ) -> (fmi3Instance, Arc<Log>) {
        let log = Arc::new(Log::default());
        let env = Arc::as_ptr(&log).cast_mut().cast::<c_void>();
        let name = name.map_or(null(), CStr::as_ptr);
        // SAFETY: NULL or valid strings; the log outlives the instance (kept in `Inst`).
        let c = unsafe {
            if me {
                (self.api.instantiate_me)(name, token.as_ptr(), null(), 0, 0, env, Some(collect))
            } else {
                (self.api.instantiate_cs)(
                    name,
                    token.as_ptr(),
                    null(),
                    0,
                    0,
                    boolean(event_mode),
                    0,
                    null(),
                    0,
                    env,
                    Some(collect),
                    None,
                )
            }
        };
        (c, log)
    }

    fn add_instance(&mut self, c: fmi3Instance, model: usize, me: bool, log: Arc<Log>) -> usize {
        self.stats.instances += 1;
        let mut inst = Inst {
            c,
            model,
            me,
            st: State3::Instantiated,
            err_on: true,
            log,
            last: Snapshot {
                bytes: Vec::new(),
                f64s: Vec::new(),
                i32s: Vec::new(),
                bools: Vec::new(),
            },
        };
        inst.last = self.snapshot_of(&inst);
        self.insts.push(inst);
        self.insts.len() - 1
    }

    fn new_instance(&mut self, model: usize, me: bool) -> usize {
        let name = CString::new(format!("fuzz3-{}", self.stats.instances)).expect("name");
        let token = self.models[model].token.clone();
        let (c, log) = self.raw_instantiate(Some(&name), &token, me, false);
        if c.is_null() {
            self.fail(format!("a valid instantiation returned NULL: {log:?}"));
        }
        self.add_instance(c, model, me, log)
    }

    /// The serialized state of instance `inst` (checking calls).
    fn bytes_of(&self, c: fmi3Instance) -> Vec<u8> {
        let api = self.api;
        let mut h: fmi3FMUState = null_mut();
        let mut size = 0usize;
        // SAFETY: live instance; valid out-pointers; a buffer of `size` bytes; the handle is
        // freed before returning.
        unsafe {
            if (api.get_fmu_state)(c, &mut h) != OK {
                self.fail("fmi3GetFMUState refused in a snapshot".into());
            }
            assert_eq!((api.serialized_fmu_state_size)(c, h, &mut size), OK);
            let mut b = vec![0u8; size];
            assert_eq!((api.serialize_fmu_state)(c, h, b.as_mut_ptr(), size), OK);
            assert_eq!((api.free_fmu_state)(c, &mut h), OK);
            b
        }
    }

    fn snapshot_of(&self, inst: &Inst) -> Snapshot {
        let m = &self.models[inst.model];
        let bytes = self.bytes_of(inst.c);
        let mut s = Snapshot {
            bytes,
            f64s: Vec::new(),
            i32s: Vec::new(),
            bools: Vec::new(),
        };
        if allowed(F3::GetFloat64, inst.me, inst.st) == Allowed::Yes {
            let mut x = vec![0.0f64; m.n_f64];
            let mut k = vec![0i32; m.n_i32];
            let mut b = vec![0u8; m.n_bool];
            // SAFETY: arrays of the lengths given.
            let ok = unsafe {
                [
                    (self.api.get_float64)(
                        inst.c,
                        m.f64s.as_ptr(),
                        m.f64s.len(),
                        x.as_mut_ptr(),
                        x.len(),
                    ),
                    (self.api.get_int32)(
                        inst.c,
                        m.i32s.as_ptr(),
                        m.i32s.len(),
                        k.as_mut_ptr(),
                        k.len(),
                    ),
                    (self.api.get_boolean)(
                        inst.c,
                        m.bools.as_ptr(),
                        m.bools.len(),
                        b.as_mut_ptr(),
                        b.len(),
                    ),
                ]
            };
            if ok.iter().any(|&s| s != OK) {
                self.fail(format!(
                    "reading every variable in {:?} failed: {ok:?}: {:?}",
                    inst.st,
                    inst.log.lock().map(|l| l.clone())
                ));
            }
            // NaN payloads compare by bits.
            s.f64s = x.iter().map(|v| v.to_bits()).collect();
            s.i32s = k;
            s.bools = b;
        }
        s
    }

    /// The state code and time in a serialized state.
    fn code_and_time(b: &[u8]) -> (i32, f64) {
        let code = i32::from_le_bytes(b[STATE_CODE_AT..STATE_CODE_AT + 4].try_into().expect("4"));
        let t = f64::from_le_bytes(b[TIME_AT..TIME_AT + 8].try_into().expect("8"));
        (code, t)
    }

    fn time_of(&self, i: usize) -> f64 {
        Self::code_and_time(&self.insts[i].last.bytes).1
    }

    // --- the loop ----------------------------------------------------------------------

    /// `n` fuzzed calls.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.one();
            if self.stats.calls % 16 == 0 {
                self.check_isolation();
            }
        }
    }

    fn check_isolation(&mut self) {
        for k in 0..self.insts.len() {
            let now = self.snapshot_of(&self.insts[k]);
            if now != self.insts[k].last {
                self.fail(format!(
                    "instance {k} changed while calls were made on others"
                ));
            }
        }
    }

    fn one(&mut self) {
        self.stats.calls += 1;
        if self.insts.is_empty() || (self.insts.len() < MAX_INSTANCES && self.chance(2)) {
            if self.chance(80) {
                let (m, me) = (self.below(2) as usize, self.chance(50));
                let i = self.new_instance(m, me);
                self.note(format!("instantiate model {m} me={me} -> instance {i}"));
            } else {
                self.fuzz_instantiate();
            }
            return;
        }
        let i = self.below(self.insts.len() as u64) as usize;
        let (me, st) = (self.insts[i].me, self.insts[i].st);
        let legal_only = self.chance(50);
        let candidates: Vec<F3> = F3::ALL
            .iter()
            .copied()
            .filter(|&f| f != F3::Instantiate)
            .filter(|&f| !legal_only || allowed(f, me, st) != Allowed::No)
            .collect();
        let mut f = candidates[self.below(candidates.len() as u64) as usize];
        // Towards the later states: the call that leads on, now and then, and Reset and
        // FreeInstance (which lead back) less often than the rest.
        let forward = match st {
            State3::Instantiated => Some(F3::EnterInitializationMode),
            State3::InitializationMode => Some(F3::ExitInitializationMode),
            State3::EventMode => Some(F3::EnterContinuousTimeMode),
            _ => None,
        };
        if let Some(next) = forward.filter(|_| self.chance(20)) {
            f = next;
        }
        if matches!(f, F3::FreeInstance | F3::Reset) && self.chance(75) {
            return;
        }
        self.stats.per_function[f.index()] += 1;
        self.stats.states_seen[st.index()] += 1;
        self.dispatch(f, i);
    }

    /// Predicts, makes and checks one call of `f` on instance `i`. `call` makes the call
    /// and says whether its arguments were valid (then an allowed call must succeed);
    /// `changes`: whether a successful call may change the instance.
    fn checked(
        &mut self,
        f: F3,
        i: usize,
        what: String,
        changes: bool,
        call: impl FnOnce(&mut Self, fmi3Instance) -> (fmi3Status, bool),
    ) -> fmi3Status {
        let (c, me, st) = (self.insts[i].c, self.insts[i].me, self.insts[i].st);
        self.note(format!(
            "[{i} {st:?}{}] {what}",
            if me { " ME" } else { " CS" }
        ));
        self.insts[i].log.lock().map(|mut l| l.clear()).ok();
        let before = self.insts[i].last.clone();
        let (status, valid) = call(self, c);
        let pending = self.pending_after.take();
        let errors: Vec<Entry> = self.insts[i]
            .log
            .lock()
            .map(|l| l.iter().filter(|e| e.0 >= 2).cloned().collect())
            .unwrap_or_default();
        let verdict = allowed(f, me, st);
        let ok = matches!(status, OK | WARNING);
        match (verdict, ok) {
            (Allowed::No, true) => self.fail(format!("{what}: not allowed in {st:?} but returned {status:?}")),
            (Allowed::Yes, false) if valid => self.fail(format!(
                "{what}: allowed in {st:?} with valid arguments, but returned {status:?}: {errors:?}"
            )),
            _ => {}
        }
        if !ok && status != ERROR {
            self.fail(format!("{what}: refused with {status:?}, not fmi3Error"));
        }
        if ok {
            self.stats.ok_per_function[f.index()] += 1;
            if !errors.is_empty() {
                self.fail(format!("{what}: succeeded but logged errors {errors:?}"));
            }
            self.insts[i].st = pending.unwrap_or(after(f, me, st));
        } else {
            let expected = usize::from(self.insts[i].err_on);
            // A call the state does not allow is refused naming the function and the state.
            let named = verdict != Allowed::No
                || f == F3::Unprovided
                || errors.iter().all(|e| e.2.contains(&f.name()));
            if errors.len() != expected || !named {
                self.fail(format!(
                    "{what}: refused; expected {expected} error message(s) naming {}, got {errors:?}",
                    f.name()
                ));
            }
        }
        let now = self.snapshot_of(&self.insts[i]);
        let (code, _) = Self::code_and_time(&now.bytes);
        if !ok && now != before {
            if f == F3::DoStep && of_code(code) == Some(State3::Terminated) {
                // A step that failed: the state before it restored, the instance in the
                // Error state (Terminated, in FMI 3.0 terms).
                self.stats.steps_failed += 1;
                self.insts[i].st = State3::Terminated;
            } else {
                self.fail(format!(
                    "{what}: refused with {status:?} but changed the instance (state code {code})"
                ));
            }
        }
        if ok && !changes && now.bytes != before.bytes {
            self.fail(format!("{what}: a getter changed the serialized state"));
        }
        if ok && !changes && now != before {
            self.fail(format!("{what}: a getter changed a variable"));
        }
        if of_code(code) != Some(self.insts[i].st) {
            self.fail(format!(
                "{what}: the FMU serializes state code {code}, the reference is in {:?}",
                self.insts[i].st
            ));
        }
        self.insts[i].last = now;
        status
    }

    fn dispatch(&mut self, f: F3, i: usize) {
        match f {
            F3::Instantiate => self.fuzz_instantiate(),
            F3::FreeInstance => {
                let inst = self.insts.swap_remove(i);
                self.note(format!("fmi3FreeInstance [{i}]"));
                // SAFETY: a live instance, freed once; its log is dropped after.
                unsafe { (self.api.free_instance)(inst.c) };
                self.stats.ok_per_function[f.index()] += 1;
            }
            F3::SetDebugLogging => self.fuzz_debug_logging(i),
            F3::EnterInitializationMode => self.fuzz_enter_initialization(i),
            F3::ExitInitializationMode
            | F3::EnterEventMode
            | F3::Terminate
            | F3::Reset
            | F3::EnterStepMode
            | F3::EnterContinuousTimeMode => self.fuzz_transition(f, i),
            F3::GetFloat64 | F3::GetInt32 | F3::GetBoolean => self.fuzz_get(f, i),
            F3::SetFloat64 | F3::SetInt32 | F3::SetBoolean => self.fuzz_set(f, i),
            F3::GetFMUState
            | F3::SetFMUState
            | F3::FreeFMUState
            | F3::SerializedFMUStateSize
            | F3::SerializeFMUState
            | F3::DeserializeFMUState => self.fuzz_fmu_state(f, i),
            F3::DoStep => self.fuzz_step(i),
            F3::UpdateDiscreteStates => self.fuzz_update_discrete_states(i),
            F3::CompletedIntegratorStep => self.fuzz_completed_integrator_step(i),
            F3::SetTime => self.fuzz_set_time(i),
            F3::SetContinuousStates => self.fuzz_set_continuous_states(i),
            F3::GetContinuousStateDerivatives
            | F3::GetEventIndicators
            | F3::GetContinuousStates
            | F3::GetNominalsOfContinuousStates => self.fuzz_vector(f, i),
            F3::GetNumberOfEventIndicators | F3::GetNumberOfContinuousStates => {
                self.fuzz_count(f, i)
            }
            F3::GetDirectionalDerivative => self.fuzz_directional(i),
            F3::Unprovided => self.fuzz_unprovided(i),
        }
    }

    // --- the calls ---------------------------------------------------------------------

    fn fuzz_instantiate(&mut self) {
        let m = self.below(2) as usize;
        let me = self.chance(50);
        let (name, token, event_mode, valid) = match self.below(5) {
            0 => (None, self.models[m].token.clone(), false, false),
            1 => (
                Some(CString::new("").expect("")),
                self.models[m].token.clone(),
                false,
                false,
            ),
            2 => (Some(c"x".into()), c"{not-a-token}".into(), false, false),
            3 => (Some(c"x".into()), self.models[m].token.clone(), !me, me),
            _ => (Some(c"x".into()), self.models[m].token.clone(), false, true),
        };
        let what = format!(
            "instantiate me={me} name={name:?} token ok={} eventModeUsed={event_mode}",
            token == self.models[m].token
        );
        self.note(what.clone());
        let (c, log) = self.raw_instantiate(name.as_deref(), &token, me, event_mode);
        self.stats.per_function[F3::Instantiate.index()] += 1;
        if c.is_null() == valid {
            self.fail(format!("{what}: returned {c:?}: {log:?}"));
        }
        if c.is_null() {
            let n = log
                .lock()
                .map(|l| l.iter().filter(|e| e.0 == 3).count())
                .unwrap_or(0);
            if n != 1 {
                self.fail(format!("{what}: refused with {n} error messages: {log:?}"));
            }
        } else if self.insts.len() < MAX_INSTANCES {
            self.stats.ok_per_function[F3::Instantiate.index()] += 1;
            self.add_instance(c, m, me, log);
        } else {
            // SAFETY: the instance just made, freed once.
            unsafe { (self.api.free_instance)(c) };
        }
    }

    fn fuzz_debug_logging(&mut self, i: usize) {
        let on = self.chance(50);
        let names: Vec<&CStr> = match self.below(4) {
            0 => vec![],
            1 => vec![c"logStatusError"],
            2 => vec![c"logEvents", c"logStatusWarning"],
            _ => vec![c"logEvents", c"noSuchCategory"],
        };
        let valid = !names.contains(&c"noSuchCategory");
        let ptrs: Vec<fmi3String> = names.iter().map(|s| s.as_ptr()).collect();
        let what = format!("fmi3SetDebugLogging(on={on}, {names:?})");
        let api = self.api;
        let s = self.checked(F3::SetDebugLogging, i, what, true, |_, c| {
            // SAFETY: `ptrs.len()` valid strings.
            let s = unsafe { (api.set_debug_logging)(c, boolean(on), ptrs.len(), ptrs.as_ptr()) };
            (s, valid)
        });
        if s == OK && (names.is_empty() || names.contains(&c"logStatusError")) {
            self.insts[i].err_on = on;
        }
    }

    fn fuzz_enter_initialization(&mut self, i: usize) {
        let (start, stop_defined, stop, valid) = match self.below(5) {
            0 => (f64::NAN, false, 0.0, false),
            1 => (0.0, true, -1.0, false),
            2 => (0.0, true, f64::INFINITY, false),
            3 => (0.0, true, 1.0, true),
            _ => (0.0, false, 0.0, true),
        };
        let tolerance = if self.chance(50) { 1e-6 } else { f64::NAN };
        let what = format!(
            "fmi3EnterInitializationMode(tolerance={tolerance}, start={start}, stop={}{stop})",
            if stop_defined { "" } else { "undefined " }
        );
        let api = self.api;
        let td = boolean(tolerance.is_finite());
        self.checked(F3::EnterInitializationMode, i, what, true, |_, c| {
            // SAFETY: live instance.
            let s = unsafe {
                (api.enter_initialization_mode)(
                    c,
                    td,
                    tolerance,
                    start,
                    boolean(stop_defined),
                    stop,
                )
            };
            (s, valid)
        });
    }

    fn fuzz_transition(&mut self, f: F3, i: usize) {
        let api = self.api;
        let fun = match f {
            F3::ExitInitializationMode => api.exit_initialization_mode,
            F3::EnterEventMode => api.enter_event_mode,
            F3::Terminate => api.terminate,
            F3::Reset => api.reset,
            F3::EnterStepMode => api.enter_step_mode,
            _ => api.enter_continuous_time_mode,
        };
        // Leaving Initialization Mode checks the parameters together (conflicting options
        // set in Initialization Mode are refused there).
        let valid = f != F3::ExitInitializationMode;
        // SAFETY: live instance.
        self.checked(f, i, f.name(), true, |_, c| (unsafe { fun(c) }, valid));
    }

    /// Value references for a get or set of type `ty`: valid ones (`valid`), or with an
    /// unknown reference, one of another type, or a wrong count; and the count of values.
    fn references(&mut self, m: usize, ty: VarType) -> (Vec<u32>, usize, bool) {
        let pool: Vec<u32> = match ty {
            VarType::Real => self.models[m].f64s.clone(),
            VarType::Integer => self.models[m].i32s.clone(),
            _ => self.models[m].bools.clone(),
        };
        let other: Vec<u32> = if ty == VarType::Real {
            self.models[m].i32s.clone()
        } else {
            self.models[m].f64s.clone()
        };
        let lens: std::collections::HashMap<u32, usize> = self.models[m]
            .layout
            .variables
            .iter()
            .map(|v| (v.vr, v.len()))
            .collect();
        let len = |vr: u32| lens.get(&vr).copied().unwrap_or(1);
        let k = 1 + self.below(4) as usize;
        let mut vrs: Vec<u32> = (0..k)
            .map(|_| pool[self.below(pool.len() as u64) as usize])
            .collect();
        let mut n: usize = vrs.iter().map(|&v| len(v)).sum();
        let mut valid = true;
        match self.below(8) {
            0 => {
                vrs.push(900_000 + self.below(1000) as u32);
                n += 1;
                valid = false;
            }
            1 => {
                n += 1;
                valid = false;
            }
            2 if n > 0 => {
                n -= 1;
                valid = false;
            }
            3 => {
                if let Some(&v) = other.first() {
                    vrs.push(v);
                    n += len(v);
                    valid = false;
                }
            }
            4 => {
                vrs.clear();
                n = 0;
            }
            _ => {}
        }
        (vrs, n, valid)
    }

    fn fuzz_get(&mut self, f: F3, i: usize) {
        let m = self.insts[i].model;
        let ty = match f {
            F3::GetFloat64 => VarType::Real,
            F3::GetInt32 => VarType::Integer,
            _ => VarType::Boolean,
        };
        let (vrs, n, valid) = self.references(m, ty);
        let what = format!("{}({vrs:?}, nValues={n})", f.name());
        let api = self.api;
        let mut wrote = false;
        let s = self.checked(f, i, what.clone(), false, |_, c| {
            // SAFETY: `vrs` and an output of `n` values.
            let s = unsafe {
                match ty {
                    VarType::Real => {
                        let mut out = vec![f64::from_bits(0x7ff8_dead_beef_0001); n];
                        let s = (api.get_float64)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n);
                        wrote = out.iter().any(|v| v.to_bits() != 0x7ff8_dead_beef_0001);
                        s
                    }
                    VarType::Integer => {
                        let mut out = vec![i32::MIN + 7; n];
                        let s = (api.get_int32)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n);
                        wrote = out.iter().any(|&v| v != i32::MIN + 7);
                        s
                    }
                    _ => {
                        let mut out = vec![0xa5u8; n];
                        let s = (api.get_boolean)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n);
                        if s == OK && out.iter().any(|&b| b > 1) {
                            wrote = false;
                        } else {
                            wrote = out.iter().any(|&b| b != 0xa5);
                        }
                        s
                    }
                }
            };
            (s, valid)
        });
        if s != OK && wrote {
            self.fail(format!("{what}: refused but wrote values"));
        }
    }

    fn fuzz_set(&mut self, f: F3, i: usize) {
        let (m, st) = (self.insts[i].model, self.insts[i].st);
        let api = self.api;
        if f == F3::SetFloat64 && self.chance(40) {
            // A parameter or input set back to its own value: valid wherever the standard
            // lets it be set (Initialization Mode: every parameter; Event, Step and
            // Continuous-Time Mode: tunable parameters and inputs).
            let pool = match st {
                State3::InitializationMode => self.models[m].init_settable.clone(),
                State3::EventMode | State3::StepMode => self.models[m].run_settable.clone(),
                _ => Vec::new(),
            };
            if !pool.is_empty() && allowed(F3::GetFloat64, self.insts[i].me, st) == Allowed::Yes {
                let vr = pool[self.below(pool.len() as u64) as usize];
                let mut x = [0.0];
                // SAFETY: one value reference, one value (a checking call).
                let s = unsafe { (api.get_float64)(self.insts[i].c, &vr, 1, x.as_mut_ptr(), 1) };
                if s == OK {
                    let what = format!("fmi3SetFloat64([{vr}], {x:?}) (its own value)");
                    self.checked(f, i, what, true, |_, c| {
                        // SAFETY: one value reference, one value.
                        (unsafe { (api.set_float64)(c, &vr, 1, x.as_ptr(), 1) }, true)
                    });
                    return;
                }
            }
        }
        let ty = match f {
            F3::SetFloat64 => VarType::Real,
            F3::SetInt32 => VarType::Integer,
            _ => VarType::Boolean,
        };
        let (vrs, n, _) = self.references(m, ty);
        let pick = self.below(6);
        let what = format!("{}({vrs:?}, nValues={n}, kind {pick})", f.name());
        let reals: Vec<f64> = (0..n)
            .map(|k| match (pick + k as u64) % 6 {
                0 => f64::NAN,
                1 => f64::INFINITY,
                2 => -1e300,
                3 => 0.0,
                _ => 1.0 + k as f64 * 1e-3,
            })
            .collect();
        let ints: Vec<i32> = (0..n)
            .map(|k| [0, 1, -1, i32::MAX, 3][(pick as usize + k) % 5])
            .collect();
        let bools: Vec<u8> = (0..n)
            .map(|k| [0u8, 1, 2, 255][(pick as usize + k) % 4])
            .collect();
        self.checked(f, i, what, true, |_, c| {
            // SAFETY: `vrs` and `n` values.
            let s = unsafe {
                match ty {
                    VarType::Real => {
                        (api.set_float64)(c, vrs.as_ptr(), vrs.len(), reals.as_ptr(), n)
                    }
                    VarType::Integer => {
                        (api.set_int32)(c, vrs.as_ptr(), vrs.len(), ints.as_ptr(), n)
                    }
                    _ => (api.set_boolean)(c, vrs.as_ptr(), vrs.len(), bools.as_ptr(), n),
                }
            };
            // Which variable may be set when is the FMU's table (not modelled): either.
            (s, false)
        });
    }

    fn fuzz_fmu_state(&mut self, f: F3, i: usize) {
        let api = self.api;
        let (m, me, st) = (self.insts[i].model, self.insts[i].me, self.insts[i].st);
        match f {
            F3::GetFMUState => {
                if self.handles.len() >= MAX_HANDLES {
                    return;
                }
                let mut h: fmi3FMUState = null_mut();
                let s = self.checked(f, i, "fmi3GetFMUState".into(), false, |_, c| {
                    // SAFETY: a valid out-pointer.
                    (unsafe { (api.get_fmu_state)(c, &mut h) }, true)
                });
                if s == OK {
                    let bytes = self.insts[i].last.bytes.clone();
                    self.handles.push(Handle {
                        ptr: h,
                        model: m,
                        me,
                        st,
                        bytes,
                    });
                }
            }
            F3::SetFMUState => {
                if self.handles.is_empty() {
                    return;
                }
                let k = self.below(self.handles.len() as u64) as usize;
                let (ptr, hm, hme, hst) = {
                    let h = &self.handles[k];
                    (h.ptr, h.model, h.me, h.st)
                };
                let valid = hm == m && hme == me;
                let what = format!("fmi3SetFMUState(handle {k} of model {hm} me={hme} in {hst:?})");
                // The reference moves to the handle's state first if the call succeeds.
                let s = self.checked_set_state(i, what, valid, hst, |c| {
                    // SAFETY: a live handle.
                    unsafe { (api.set_fmu_state)(c, ptr) }
                });
                if s == OK && self.insts[i].last.bytes != self.handles[k].bytes {
                    let (a, b) = (&self.insts[i].last.bytes, &self.handles[k].bytes);
                    if crate::fuzz_support::format::canonical(a)
                        != crate::fuzz_support::format::canonical(b)
                    {
                        self.fail(
                            "fmi3SetFMUState: the instance does not hold the saved state".into(),
                        );
                    }
                }
            }
            F3::FreeFMUState => {
                if self.handles.is_empty() || self.chance(20) {
                    let mut h: fmi3FMUState = null_mut();
                    self.checked(f, i, "fmi3FreeFMUState(&NULL)".into(), false, |_, c| {
                        // SAFETY: a pointer to NULL: a no-op.
                        (unsafe { (api.free_fmu_state)(c, &mut h) }, true)
                    });
                    return;
                }
                let k = self.below(self.handles.len() as u64) as usize;
                let mut h = self.handles.swap_remove(k);
                let s = self.checked(
                    f,
                    i,
                    format!("fmi3FreeFMUState(handle {k})"),
                    false,
                    |_, c| {
                        // SAFETY: a live handle, freed once.
                        (unsafe { (api.free_fmu_state)(c, &mut h.ptr) }, true)
                    },
                );
                if s != OK || !h.ptr.is_null() {
                    self.fail("fmi3FreeFMUState did not free and clear the handle".into());
                }
            }
            F3::SerializedFMUStateSize | F3::SerializeFMUState => {
                if self.handles.is_empty() {
                    return;
                }
                let k = self.below(self.handles.len() as u64) as usize;
                let (ptr, len) = (self.handles[k].ptr, self.handles[k].bytes.len());
                let short = self.chance(25);
                let size = if short {
                    len - 1
                } else {
                    len + self.below(3) as usize
                };
                let mut buf = vec![0x5au8; size];
                let mut n = 0usize;
                let what = format!("{}(handle {k}, size {size} of {len})", f.name());
                let s = self.checked(f, i, what.clone(), false, |_, c| {
                    // SAFETY: a live handle; a buffer of `size` bytes; a valid out-pointer.
                    let s = unsafe {
                        if f == F3::SerializeFMUState {
                            (api.serialize_fmu_state)(c, ptr, buf.as_mut_ptr(), size)
                        } else {
                            (api.serialized_fmu_state_size)(c, ptr, &mut n)
                        }
                    };
                    (s, f == F3::SerializedFMUStateSize || !short)
                });
                if f == F3::SerializeFMUState {
                    if s == OK && buf[..len] != self.handles[k].bytes[..] {
                        self.fail(format!("{what}: wrote other bytes than the state's"));
                    }
                    if s != OK && buf.iter().any(|&b| b != 0x5a) {
                        self.fail(format!("{what}: refused but wrote"));
                    }
                } else if n != len {
                    self.fail(format!("{what}: size {n}, the state has {len} bytes"));
                }
            }
            _ => {
                if self.handles.len() >= MAX_HANDLES {
                    return;
                }
                // Bytes of a saved state, possibly of another instance, truncated, flipped or
                // resealed after an edit of the state code.
                let src = self.below(self.insts.len() as u64) as usize;
                let mut bytes = self.insts[src].last.bytes.clone();
                let kind = self.below(5);
                match kind {
                    0 => bytes.truncate(self.below(bytes.len() as u64) as usize),
                    1 => {
                        let at = self.below(bytes.len() as u64) as usize;
                        bytes[at] ^= 1 << self.below(8);
                    }
                    2 => {
                        bytes[STATE_CODE_AT..STATE_CODE_AT + 4]
                            .copy_from_slice(&(3 + self.below(2) as i32).to_le_bytes());
                        reseal(&mut bytes);
                    }
                    _ => {}
                }
                let valid = kind >= 3 && self.insts[src].model == m && self.insts[src].me == me;
                let mut h: fmi3FMUState = null_mut();
                let what = format!(
                    "fmi3DeserializeFMUState(of instance {src}, kind {kind}, {} bytes)",
                    bytes.len()
                );
                let s = self.checked(f, i, what.clone(), false, |_, c| {
                    // SAFETY: `bytes.len()` readable bytes and a valid out-pointer.
                    (
                        unsafe {
                            (api.deserialize_fmu_state)(c, bytes.as_ptr(), bytes.len(), &mut h)
                        },
                        valid,
                    )
                });
                if s == OK {
                    if kind < 3 {
                        self.fail(format!("{what}: accepted a broken state"));
                    }
                    let (code, _) = Self::code_and_time(&bytes);
                    let Some(hst) = of_code(code) else {
                        self.fail(format!("{what}: accepted state code {code}"));
                    };
                    let (hm, hme) = (self.insts[src].model, self.insts[src].me);
                    self.handles.push(Handle {
                        ptr: h,
                        model: hm,
                        me: hme,
                        st: hst,
                        bytes,
                    });
                } else if !h.is_null() {
                    self.fail(format!("{what}: refused but wrote a handle"));
                }
            }
        }
    }

    /// `fmi3SetFMUState`: as [`Self::checked`], with the state after a success the saved
    /// one.
    fn checked_set_state(
        &mut self,
        i: usize,
        what: String,
        valid: bool,
        saved: State3,
        call: impl FnOnce(fmi3Instance) -> fmi3Status,
    ) -> fmi3Status {
        self.pending_after = Some(saved);
        self.checked(F3::SetFMUState, i, what, true, |_, c| (call(c), valid))
    }

    fn fuzz_step(&mut self, i: usize) {
        let t = self.time_of(i);
        let (tc, h, valid) = match self.below(8) {
            0 => (t, f64::NAN, false),
            1 => (t, -1e-4, false),
            2 => (t + 1.0, 1e-5, false),
            3 => (t, 1e12, false),
            4 => (t, 0.0, false),
            _ => (t, 1e-5 * (1 + self.below(8)) as f64, true),
        };
        let what = format!("fmi3DoStep({tc}, {h})");
        let api = self.api;
        let (mut e, mut term, mut early, mut last) = (7u8, 7u8, 7u8, f64::NAN);
        let s = self.checked(F3::DoStep, i, what.clone(), true, |_, c| {
            // SAFETY: valid out-pointers.
            (
                unsafe { (api.do_step)(c, tc, h, 0, &mut e, &mut term, &mut early, &mut last) },
                valid,
            )
        });
        let ok = matches!(s, OK | WARNING);
        if ok && ((e, term, early) != (0, 0, 0) || last != tc + h) {
            self.fail(format!(
                "{what}: flags {e} {term} {early}, lastSuccessfulTime {last}"
            ));
        }
        if !ok && ((e, term, early) != (7, 7, 7) || !last.is_nan()) {
            self.fail(format!("{what}: refused but wrote the out-arguments"));
        }
    }

    fn fuzz_update_discrete_states(&mut self, i: usize) {
        let null_one = if self.chance(15) {
            Some(self.below(6))
        } else {
            None
        };
        let mut flags = [7u8; 5];
        let mut next = f64::NAN;
        let api = self.api;
        let what = format!("fmi3UpdateDiscreteStates(NULL at {null_one:?})");
        let s = self.checked(F3::UpdateDiscreteStates, i, what.clone(), false, |_, c| {
            let p: Vec<*mut u8> = flags
                .iter_mut()
                .enumerate()
                .map(|(k, f)| {
                    if null_one == Some(k as u64) {
                        null_mut()
                    } else {
                        f as *mut u8
                    }
                })
                .collect();
            let pn = if null_one == Some(5) {
                null_mut()
            } else {
                &mut next as *mut f64
            };
            // SAFETY: NULL or valid out-pointers.
            (
                unsafe { (api.update_discrete_states)(c, p[0], p[1], p[2], p[3], p[4], pn) },
                null_one.is_none(),
            )
        });
        if s == OK && flags != [0; 5] {
            self.fail(format!("{what}: flags {flags:?}"));
        }
        if s != OK && flags.iter().any(|&f| f != 7) {
            self.fail(format!("{what}: refused but wrote"));
        }
    }

    fn fuzz_completed_integrator_step(&mut self, i: usize) {
        let null_one = self.chance(15);
        let (mut e, mut t) = (7u8, 7u8);
        let api = self.api;
        let s = self.checked(
            F3::CompletedIntegratorStep,
            i,
            format!("fmi3CompletedIntegratorStep(NULL: {null_one})"),
            true,
            |_, c| {
                let pe = if null_one {
                    null_mut()
                } else {
                    &mut e as *mut u8
                };
                // SAFETY: NULL or valid out-pointers.
                (
                    unsafe { (api.completed_integrator_step)(c, 0, pe, &mut t) },
                    !null_one,
                )
            },
        );
        if s == OK && (e, t) != (0, 0) || s != OK && (e, t) != (7, 7) {
            self.fail(format!(
                "fmi3CompletedIntegratorStep: {s:?} with flags {e} {t}"
            ));
        }
    }

    fn fuzz_set_time(&mut self, i: usize) {
        let t0 = self.time_of(i);
        let (t, valid) = match self.below(5) {
            0 => (f64::NAN, false),
            1 => (f64::INFINITY, false),
            _ => (t0 + 1e-5 * self.below(5) as f64, true),
        };
        let api = self.api;
        self.checked(F3::SetTime, i, format!("fmi3SetTime({t})"), true, |_, c| {
            // SAFETY: live instance.
            (unsafe { (api.set_time)(c, t) }, valid)
        });
    }

    fn fuzz_set_continuous_states(&mut self, i: usize) {
        let m = self.insts[i].model;
        let nx = self.models[m].nx;
        let api = self.api;
        // The current states (valid), or NaN in one, or the wrong count.
        let mut x = vec![0.0; nx];
        // SAFETY: a buffer of nx values (a checking call; refused outside the allowed states).
        let got = unsafe { (api.get_continuous_states)(self.insts[i].c, x.as_mut_ptr(), nx) } == OK;
        let kind = self.below(4);
        let mut n = nx;
        match kind {
            0 => x[self.below(nx as u64) as usize] = f64::NAN,
            1 => n = nx - 1,
            _ => {}
        }
        let valid = got && kind >= 2;
        let what = format!("fmi3SetContinuousStates(kind {kind}, n={n})");
        self.checked(F3::SetContinuousStates, i, what, true, |_, c| {
            // SAFETY: `n` <= nx values.
            (
                unsafe { (api.set_continuous_states)(c, x.as_ptr(), n) },
                valid,
            )
        });
    }

    fn fuzz_vector(&mut self, f: F3, i: usize) {
        let m = self.insts[i].model;
        let expected = if f == F3::GetEventIndicators {
            self.models[m].nz
        } else {
            self.models[m].nx
        };
        let api = self.api;
        let fun = match f {
            F3::GetContinuousStateDerivatives => api.get_continuous_state_derivatives,
            F3::GetEventIndicators => api.get_event_indicators,
            F3::GetContinuousStates => api.get_continuous_states,
            _ => api.get_nominals_of_continuous_states,
        };
        let (n, null_out) = match self.below(6) {
            0 => (expected + 1, false),
            1 => (expected.saturating_sub(1), false),
            2 => (expected, true),
            _ => (expected, false),
        };
        let valid = n == expected && !null_out;
        let mut out = vec![f64::from_bits(0x7ff8_dead_beef_0002); n + 1];
        let what = format!(
            "{}(n={n}{})",
            f.name(),
            if null_out { ", NULL" } else { "" }
        );
        let s = self.checked(f, i, what.clone(), false, |_, c| {
            let p = if null_out {
                null_mut()
            } else {
                out.as_mut_ptr()
            };
            // SAFETY: NULL or room for n values.
            (unsafe { fun(c, p, n) }, valid)
        });
        let written = out
            .iter()
            .filter(|v| v.to_bits() != 0x7ff8_dead_beef_0002)
            .count();
        if s != OK && written > 0 || s == OK && out[n].to_bits() != 0x7ff8_dead_beef_0002 {
            self.fail(format!("{what}: {s:?} and wrote {written} values"));
        }
        if s == OK
            && f == F3::GetNominalsOfContinuousStates
            && out[..n]
                .iter()
                .any(|v| v.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater))
        {
            self.fail(format!("{what}: a nominal not > 0"));
        }
    }

    fn fuzz_count(&mut self, f: F3, i: usize) {
        let m = self.insts[i].model;
        let expected = if f == F3::GetNumberOfEventIndicators {
            self.models[m].nz
        } else {
            self.models[m].nx
        };
        let api = self.api;
        let fun = if f == F3::GetNumberOfEventIndicators {
            api.get_number_of_event_indicators
        } else {
            api.get_number_of_continuous_states
        };
        let null_out = self.chance(10);
        let mut n = usize::MAX;
        let s = self.checked(
            f,
            i,
            format!("{}(NULL: {null_out})", f.name()),
            false,
            |_, c| {
                let p = if null_out {
                    null_mut()
                } else {
                    &mut n as *mut usize
                };
                // SAFETY: NULL or a valid out-pointer.
                (unsafe { fun(c, p) }, !null_out)
            },
        );
        if s == OK && n != expected || s != OK && n != usize::MAX {
            self.fail(format!("{}: {s:?} with {n}, expected {expected}", f.name()));
        }
    }

    fn fuzz_directional(&mut self, i: usize) {
        let m = self.insts[i].model;
        let derivs: Vec<u32> = self.models[m]
            .info
            .variables
            .iter()
            .filter(|v| v.derivative_of.is_some())
            .map(|v| v.vr)
            .collect();
        let states: Vec<u32> = self.models[m]
            .info
            .variables
            .iter()
            .filter_map(|v| v.derivative_of)
            .collect();
        let unknowns = vec![derivs[self.below(derivs.len() as u64) as usize]];
        let knowns = vec![states[self.below(states.len() as u64) as usize]];
        let seed = [1.0];
        let mut sens = [f64::NAN];
        let api = self.api;
        let what = format!("fmi3GetDirectionalDerivative({unknowns:?}, {knowns:?})");
        self.checked(F3::GetDirectionalDerivative, i, what, false, |_, c| {
            // SAFETY: arrays of the lengths given.
            (
                unsafe {
                    (api.get_directional_derivative)(
                        c,
                        unknowns.as_ptr(),
                        1,
                        knowns.as_ptr(),
                        1,
                        seed.as_ptr(),
                        1,
                        sens.as_mut_ptr(),
                        1,
                    )
                },
                false,
            )
        });
    }

    fn fuzz_unprovided(&mut self, i: usize) {
        let m = self.insts[i].model;
        let k = self.below(self.models[m].f64s.len() as u64) as usize;
        let vr = self.models[m].f64s[k];
        let which = self.below(10);
        let api = self.api;
        let what = format!("unprovided function {which} on value reference {vr}");
        self.checked(F3::Unprovided, i, what, false, |_, c| {
            let mut out = [0.0f64; 4];
            let mut o32 = [0.0f32; 4];
            let mut b = [0u8; 4];
            let mut n = 0usize;
            let mut s: [fmi3String; 4] = [null(); 4];
            let v64 = [0i64; 4];
            let orders = [1i32; 4];
            // SAFETY: one value reference; outputs with room for 4 values.
            let status = unsafe {
                match which {
                    0 => (api.get_float32)(c, &vr, 1, o32.as_mut_ptr(), 1),
                    1 => (api.set_int64)(c, &vr, 1, v64.as_ptr(), 1),
                    2 => (api.get_string)(c, &vr, 1, s.as_mut_ptr(), 1),
                    3 => (api.get_clock)(c, &vr, 1, b.as_mut_ptr()),
                    4 => (api.get_output_derivatives)(
                        c,
                        &vr,
                        1,
                        orders.as_ptr(),
                        out.as_mut_ptr(),
                        1,
                    ),
                    5 => (api.get_adjoint_derivative)(
                        c,
                        &vr,
                        1,
                        &vr,
                        1,
                        out.as_ptr(),
                        1,
                        out.as_mut_ptr().add(1),
                        1,
                    ),
                    6 => (api.get_number_of_variable_dependencies)(c, vr, &mut n),
                    7 => (api.evaluate_discrete_states)(c),
                    8 => (api.enter_configuration_mode)(c),
                    _ => (api.exit_configuration_mode)(c),
                }
            };
            (status, false)
        });
    }

    /// Frees every handle and instance.
    pub fn drop_all(&mut self) {
        let api = self.api;
        if !self.handles.is_empty() && self.insts.is_empty() {
            self.new_instance(0, false);
        }
        for mut h in std::mem::take(&mut self.handles) {
            // SAFETY: a live handle, freed once, through a live instance.
            unsafe { (api.free_fmu_state)(self.insts[0].c, &mut h.ptr) };
        }
        for inst in self.insts.drain(..) {
            // SAFETY: a live instance, freed once.
            unsafe { (api.free_instance)(inst.c) };
        }
    }
}

impl Drop for Fuzzer3<'_> {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            self.drop_all();
        }
    }
}

/// Runs the FMI 3.0 fuzzer with seed `seed` for `calls` calls.
pub fn run_seed3(api: &Api3, seed: u64, calls: u64) -> Stats3 {
    let mut f = Fuzzer3::new(api, seed);
    f.run(calls);
    f.drop_all();
    f.stats.clone()
}
