//! Inquiry, instantiation and freeing, a NULL component for every function, logging
//! categories, the experiment set-up and the transitions of the state machine.

use crate::abi_support::{callbacks, Collector};
use crate::fuzz_support::driver::Fuzzer;
use crate::fuzz_support::generators::*;
use crate::fuzz_support::log::{CATEGORIES, ERR_BIT};
use crate::fuzz_support::reference::*;
use crate::fuzz_support::trace::show;
use crate::oracle::{self, Function as F};
use combining_gear::fmi2::types::*;
use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::Arc;

use fmi2Status::{fmi2Error as ERROR, fmi2OK as OK};

impl Fuzzer<'_> {
    pub(crate) fn fuzz_inquiry(&mut self, f: F) {
        let t0 = self.begin(f, f.name().to_string());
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

    pub(crate) fn fuzz_instantiate(&mut self) {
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
        let me = fmu_type == fmi2ModelExchange;
        let ok = !cb_ptr.is_null()
            && valid_name
            && (fmu_type == fmi2CoSimulation || me)
            && guid_model.is_some();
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
            me,
            name: logger_name,
            log,
            logger: has_logger,
            enabled,
            f: Fields::FRESH,
            last: None,
        });
        let i = self.insts.len() - 1;
        let s = self.snapshot(i);
        if s.bytes != self.models[model].fresh_of(me) {
            self.fail("a new instance is not in the state of every new instance");
        }
        self.finish(i, s);
    }

    pub(crate) fn fuzz_free_instance(&mut self, i: usize) {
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
    pub(crate) fn fuzz_null_component(&mut self, f: F) {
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
                F::EnterEventMode => Some((api.enter_event_mode)(c)),
                F::NewDiscreteStates => Some((api.new_discrete_states)(c, buf.as_mut_ptr().cast())),
                F::EnterContinuousTimeMode => Some((api.enter_continuous_time_mode)(c)),
                F::CompletedIntegratorStep => Some((api.completed_integrator_step)(
                    c,
                    fmi2False,
                    buf.as_mut_ptr().cast(),
                    buf.as_mut_ptr().add(8).cast(),
                )),
                F::SetTime => Some((api.set_time)(c, 0.0)),
                F::SetContinuousStates => {
                    Some((api.set_continuous_states)(c, buf.as_ptr().cast(), 1))
                }
                F::GetEventIndicators => {
                    Some((api.get_event_indicators)(c, buf.as_mut_ptr().cast(), 1))
                }
                F::GetContinuousStates => {
                    Some((api.get_continuous_states)(c, buf.as_mut_ptr().cast(), 1))
                }
                F::GetDerivatives => Some((api.get_derivatives)(c, buf.as_mut_ptr().cast(), 1)),
                F::GetNominalsOfContinuousStates => Some((api.get_nominals_of_continuous_states)(
                    c,
                    buf.as_mut_ptr().cast(),
                    1,
                )),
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

    pub(crate) fn fuzz_debug_logging(&mut self, i: usize) {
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

    pub(crate) fn fuzz_setup(&mut self, i: usize) {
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
        let want = if legal(F::SetupExperiment, self.insts[i].me, st) && valid {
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

    pub(crate) fn fuzz_transition(&mut self, f: F, i: usize) {
        let st = self.insts[i].f.st;
        let allowed = legal(f, self.insts[i].me, st);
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
            // Both models refuse variational settings they cannot integrate (e.g. the
            // energy integrals together with a Lyapunov method: both would use the state's
            // companion slots; the monodromy matrix in angle excitation).
            let info = self.models[self.insts[i].model].info;
            let excluded = self.variational_settings(i).refused(info);
            if excluded {
                expect = Expect::Is(ERROR);
            } else if self.insts[i].model == 0 {
                let wn = self.read_real(i, "omega_n");
                if !(wn.is_finite() && wn > 0.0) {
                    expect = Expect::Is(ERROR);
                } else if self.read_int(i, "ensemble_size") > 1
                    || (1..=4).any(|j| self.read_int(i, &format!("member_vr[{j}]")) != 0)
                {
                    // An ensemble: its member values, numerics and members' natural
                    // frequencies are judged by the FMU.
                    expect = Expect::OkOrError;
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
            inst.f.st = state_after(f, inst.me, st, oracle::Status::Ok);
            match f {
                F::ExitInitializationMode => {
                    inst.f.time = inst.f.start;
                    inst.f.last = inst.f.start;
                }
                F::Reset => {
                    inst.f = Fields {
                        st: inst.f.st,
                        ..Fields::FRESH
                    };
                    if after.bytes != self.models[inst.model].fresh_of(inst.me) {
                        self.fail("fmi2Reset does not give the state of a new instance");
                    }
                }
                _ => {}
            }
        }
        self.finish(i, after);
    }
}
