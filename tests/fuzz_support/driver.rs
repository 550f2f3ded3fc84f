//! The call driver: the [`Fuzzer`] (library, source of choices, reference, counters), its
//! pool of instances, the loop that picks a function and an instance for each fuzzed call
//! and dispatches it to the generator of its arguments in `calls/`, and the clean-up.

use super::api::Api;
use super::config::{env_or, Config};
use super::log::ERR_BIT;
use super::reference::*;
use super::source::{Rng, Source};
use super::stats::Stats;
use super::watchdog::{watchdog, Beat};
use crate::abi_support::{callbacks, Collector};
use crate::oracle::{Function as F, State};
use combining_gear::fmi2::types::*;
use combining_gear::gear::GEAR_INFO;
use combining_gear::spur::SPUR_INFO;
use combining_gear::variables::VarType;
use std::collections::VecDeque;
use std::ffi::CString;
use std::ptr::null;
use std::sync::{Arc, Mutex, OnceLock};

use fmi2Status::fmi2OK as OK;

/// The fuzzer: the library under test, a source of choices, the reference.
pub struct Fuzzer<'a> {
    pub(crate) api: &'a Api,
    pub(crate) src: Box<dyn Source + 'a>,
    /// What is fuzzed and how.
    pub config: Config,
    /// A label for reports (seed, input).
    pub label: String,
    pub(crate) models: [Model; 2],
    pub(crate) insts: Vec<Inst>,
    pub(crate) handles: Vec<Saved>,
    pub(crate) next_name: u64,
    /// Counters.
    pub stats: Stats,
    pub(crate) history: VecDeque<String>,
    pub(crate) beat: Arc<Beat>,
    /// The instance of the call being checked (for the violation report).
    pub(crate) cur: Option<usize>,
    /// `FUZZ_TRACE_FROM=N`: from fuzzed call N on, print each call and the variables of its
    /// instance to stderr before making it (to see what a hang or crash was given).
    pub(crate) trace_from: u64,
}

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
            trace_from: env_or("FUZZ_TRACE_FROM", u64::MAX),
        };
        if need_fresh {
            for m in 0..2 {
                let i = f.new_valid_instance(m, "fresh");
                let s = f.snapshot(i);
                f.models[m].fresh = s.bytes;
                f.drop_instance(i);
                let i = f.new_valid_instance_of(m, true, "fresh");
                let s = f.snapshot(i);
                f.models[m].fresh_me = s.bytes;
                f.drop_instance(i);
            }
            cache
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((api.label.clone(), f.models.clone()));
        }
        f
    }

    pub(crate) fn fresh_name(&mut self) -> String {
        self.next_name += 1;
        format!("fuzz{}", self.next_name)
    }

    /// Instantiates a valid Co-Simulation instance of model `m` (a checking call) and
    /// returns its index.
    pub(crate) fn new_valid_instance(&mut self, m: usize, why: &str) -> usize {
        self.new_valid_instance_of(m, false, why)
    }

    /// Instantiates a valid instance of model `m`, of Model Exchange if `me` (a checking
    /// call), and returns its index.
    pub(crate) fn new_valid_instance_of(&mut self, m: usize, me: bool, why: &str) -> usize {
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
                if me {
                    fmi2ModelExchange
                } else {
                    fmi2CoSimulation
                },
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
            me,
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
    pub(crate) fn drop_instance(&mut self, i: usize) {
        self.cur = None;
        let inst = self.insts.swap_remove(i);
        self.stats.check_calls += 1;
        // SAFETY: a live instance, freed once; its collector (held by `inst`) outlives it.
        unsafe { (self.api.free_instance)(inst.c) };
        drop(inst);
    }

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
                let me = self.chance(35);
                let i = self.new_valid_instance_of(m, me, "pool");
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
        let legal_only = self.chance(self.config.legal_bias);
        let total: u64 = F::ALL
            .iter()
            .filter(|&&f| !legal_only || legal(f, self.insts[i].me, st))
            .map(|&f| u64::from(weights[f.index()]))
            .sum();
        if total == 0 {
            return;
        }
        let mut r = self.below(total);
        let mut chosen = F::GetReal;
        for f in F::ALL {
            if legal_only && !legal(f, self.insts[i].me, st) {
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

    pub(crate) fn dispatch(&mut self, f: F, i: usize) {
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
            F::GetDirectionalDerivative if self.insts[i].me => self.fuzz_directional(i),
            F::GetDirectionalDerivative
            | F::SetRealInputDerivatives
            | F::GetRealOutputDerivatives => self.fuzz_unsupported(f, i),
            F::DoStep => self.fuzz_step(i),
            F::GetStatus
            | F::GetRealStatus
            | F::GetIntegerStatus
            | F::GetBooleanStatus
            | F::GetStringStatus => self.fuzz_status(f, i),
            F::EnterEventMode
            | F::NewDiscreteStates
            | F::EnterContinuousTimeMode
            | F::CompletedIntegratorStep
            | F::SetTime
            | F::SetContinuousStates
            | F::GetEventIndicators
            | F::GetContinuousStates
            | F::GetDerivatives
            | F::GetNominalsOfContinuousStates => self.fuzz_model_exchange(f, i),
        }
    }

    /// Leads instance `i` (fresh) through legal calls into state `target`: 0 Instantiated,
    /// 1 InitializationMode, 2 StepComplete after a step, 3 Terminated.
    pub(crate) fn reach(&mut self, i: usize, target: u8) {
        let api = self.api;
        let c = self.insts[i].c;
        self.stats.check_calls += 5;
        // SAFETY: live component; every call is legal in the state it is made in.
        unsafe {
            if target >= 1 {
                let _ = (api.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0);
                let _ = (api.enter_initialization_mode)(c);
                self.insts[i].f.st = State::InitializationMode;
            }
            if target >= 2 && self.insts[i].me {
                // Model Exchange: Event Mode, then Continuous-Time Mode a mesh period on.
                let _ = (api.exit_initialization_mode)(c);
                let _ = (api.enter_continuous_time_mode)(c);
                self.insts[i].f.st = State::ContinuousTimeMode;
                let period = self.read_real(i, "mesh_period");
                if (api.set_time)(c, period) == OK {
                    self.insts[i].f.time = period;
                }
            } else if target >= 2 {
                let _ = (api.exit_initialization_mode)(c);
                self.insts[i].f.st = State::StepComplete;
                let period = self.read_real(i, "mesh_period");
                if (api.do_step)(c, 0.0, period, 0) == OK {
                    self.insts[i].f.time = period;
                    self.insts[i].f.last = period;
                }
            }
            if target >= 3 {
                let _ = (api.terminate)(c);
                self.insts[i].f.st = State::Terminated;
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
