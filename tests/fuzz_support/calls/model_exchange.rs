//! The ten Model Exchange functions, on instances of either interface: counts right and
//! wrong, NULL arrays and out-pointers, states perturbed, huge, NaN and infinite, times
//! finite and not. On a Co-Simulation instance every one is an illegal call.

use crate::fuzz_support::driver::Fuzzer;
use crate::fuzz_support::reference::*;
use crate::fuzz_support::trace::show;
use crate::oracle::{self, Function as F};
use combining_gear::fmi2::me::fmi2EventInfo;
use combining_gear::fmi2::types::*;
use std::ptr::null_mut;

use fmi2Status::{fmi2Error as ERROR, fmi2OK as OK};

/// What a refused getter must leave in its output.
const SENTINEL: f64 = -7.25;

impl Fuzzer<'_> {
    pub(crate) fn fuzz_model_exchange(&mut self, f: F, i: usize) {
        let m = self.insts[i].model;
        let me = self.insts[i].me;
        let st = self.insts[i].f.st;
        let allowed = legal(f, me, st);
        let info = self.models[m].info;
        let nx = info.states().count();
        let ni = info.event_indicators.len();
        match f {
            F::EnterEventMode | F::EnterContinuousTimeMode => {
                let want = if allowed { OK } else { ERROR };
                let (s, _, after) =
                    self.on_instance(i, f, String::new(), Expect::Is(want), |api, c| {
                        // SAFETY: a live component.
                        unsafe {
                            if f == F::EnterEventMode {
                                (api.enter_event_mode)(c)
                            } else {
                                (api.enter_continuous_time_mode)(c)
                            }
                        }
                    });
                if s == OK {
                    let inst = &mut self.insts[i];
                    inst.f.st = state_after(f, inst.me, st, oracle::Status::Ok);
                }
                self.finish(i, after);
            }
            F::NewDiscreteStates => {
                let null_info = self.chance(6);
                let want = if allowed && !null_info { OK } else { ERROR };
                let mut out = fmi2EventInfo {
                    newDiscreteStatesNeeded: 7,
                    terminateSimulation: 7,
                    nominalsOfContinuousStatesChanged: 7,
                    valuesOfContinuousStatesChanged: 7,
                    nextEventTimeDefined: 7,
                    nextEventTime: SENTINEL,
                };
                let p: *mut fmi2EventInfo = if null_info { null_mut() } else { &mut out };
                let desc = format!("(eventInfo={})", if null_info { "NULL" } else { "valid" });
                let (s, _, after) = self.on_instance(i, f, desc, Expect::Is(want), |api, c| {
                    // SAFETY: NULL or a valid fmi2EventInfo.
                    unsafe { (api.new_discrete_states)(c, p) }
                });
                let flags = [
                    out.newDiscreteStatesNeeded,
                    out.terminateSimulation,
                    out.nominalsOfContinuousStatesChanged,
                    out.valuesOfContinuousStatesChanged,
                    out.nextEventTimeDefined,
                ];
                if s == OK && flags != [fmi2False; 5] {
                    // No discrete states, no time events, continuous across the boundaries.
                    self.fail(format!("fmi2NewDiscreteStates reported {out:?}"));
                }
                if s != OK && (flags != [7; 5] || out.nextEventTime != SENTINEL) {
                    self.fail("a refused fmi2NewDiscreteStates wrote eventInfo");
                }
                self.finish(i, after);
            }
            F::CompletedIntegratorStep => {
                let (n1, n2) = (self.chance(5), self.chance(5));
                let want = if allowed && !n1 && !n2 { OK } else { ERROR };
                let (mut enter, mut terminate) = (7, 7);
                let p1: *mut fmi2Boolean = if n1 { null_mut() } else { &mut enter };
                let p2: *mut fmi2Boolean = if n2 { null_mut() } else { &mut terminate };
                let desc = format!("(enterEventMode={}, terminateSimulation={})", !n1, !n2);
                let (s, _, after) = self.on_instance(i, f, desc, Expect::Is(want), |api, c| {
                    // SAFETY: NULL or valid out-pointers.
                    unsafe { (api.completed_integrator_step)(c, fmi2True, p1, p2) }
                });
                if s == OK {
                    if (enter, terminate) != (fmi2False, fmi2False) {
                        self.fail(format!(
                            "fmi2CompletedIntegratorStep asked for enterEventMode={enter}, terminateSimulation={terminate}"
                        ));
                    }
                    let inst = &mut self.insts[i];
                    inst.f.last = inst.f.time;
                } else if (enter, terminate) != (7, 7) {
                    self.fail("a refused fmi2CompletedIntegratorStep wrote its outputs");
                }
                self.finish(i, after);
            }
            F::SetTime => {
                let now = self.insts[i].f.time;
                let t = match self.below(10) {
                    0..=5 => now + 1e-6 * (1.0 + self.below(100) as f64),
                    6 => now,
                    7 => -1.0,
                    _ => self.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
                };
                let want = if allowed && t.is_finite() { OK } else { ERROR };
                let (s, _, after) = self.on_instance(
                    i,
                    f,
                    format!("(time={})", show(t)),
                    Expect::Is(want),
                    |api, c| {
                        // SAFETY: a live component.
                        unsafe { (api.set_time)(c, t) }
                    },
                );
                if s == OK {
                    self.insts[i].f.time = t;
                }
                self.finish(i, after);
            }
            F::SetContinuousStates => self.fuzz_set_states(i, allowed, nx),
            F::GetEventIndicators
            | F::GetContinuousStates
            | F::GetDerivatives
            | F::GetNominalsOfContinuousStates => {
                let right = if f == F::GetEventIndicators { ni } else { nx };
                let n = if self.chance(85) {
                    right
                } else {
                    self.pick(&[0, 1, right + 1, right.saturating_sub(1)])
                };
                let out = vec![SENTINEL; n.max(1)];
                let (p, null) = self.some_ptr(out.as_ptr(), n);
                let want = if allowed && n == right && !null {
                    OK
                } else {
                    ERROR
                };
                let desc = format!("(n={n}{})", if null { ", NULL" } else { "" });
                let p = p.cast_mut();
                let (s, _, after) = self.on_instance(i, f, desc, Expect::Is(want), |api, c| {
                    // SAFETY: NULL, dangling with a count of 0, or `n` writable values.
                    unsafe {
                        match f {
                            F::GetEventIndicators => (api.get_event_indicators)(c, p, n),
                            F::GetContinuousStates => (api.get_continuous_states)(c, p, n),
                            F::GetDerivatives => (api.get_derivatives)(c, p, n),
                            _ => (api.get_nominals_of_continuous_states)(c, p, n),
                        }
                    }
                });
                if s == OK {
                    if let Some(x) = out[..n].iter().find(|x| !x.is_finite()) {
                        self.fail(format!("{} gave {}", f.name(), show(*x)));
                    }
                    if f == F::GetNominalsOfContinuousStates && out.iter().any(|&x| x <= 0.0) {
                        self.fail("a nominal is not positive");
                    }
                } else if out.iter().any(|&x| x != SENTINEL) {
                    self.fail(format!("the refused {} wrote values", f.name()));
                }
                self.finish(i, after);
            }
            _ => unreachable!("{} is not a Model Exchange function", f.name()),
        }
    }

    /// `fmi2GetDirectionalDerivative` on a Model Exchange instance: unknowns the `der(...)`
    /// rows, knowns the states and Real inputs, with now and then a value reference that is
    /// neither, a seed that is not finite, or NULL with a count. Legal with good arguments:
    /// fmi2OK with finite values (or the refusal of a result that would not be finite, at a
    /// huge state); otherwise fmi2Error and nothing written.
    pub(crate) fn fuzz_directional(&mut self, i: usize) {
        let f = F::GetDirectionalDerivative;
        let st = self.insts[i].f.st;
        let allowed = legal(f, true, st);
        let info = self.models[self.insts[i].model].info;
        let ders: Vec<u32> = info.states().map(|(_, d)| d.vr).collect();
        let mut knowns: Vec<u32> = info.states().map(|(s, _)| s.vr).collect();
        knowns.extend(
            info.variables
                .iter()
                .filter(|v| {
                    v.causality == combining_gear::variables::Causality::Input
                        && v.ty == combining_gear::variables::VarType::Real
                })
                .map(|v| v.vr),
        );
        let nu = self.pick(&[0, 1, 2, ders.len()]);
        let nk = self.pick(&[0, 1, 2, 3]);
        let mut unknown = Vec::with_capacity(nu.max(1));
        for _ in 0..nu.max(1) {
            if self.chance(5) {
                unknown.push(self.pick(&[0, 1, u32::MAX, knowns[0]]));
            } else {
                unknown.push(self.pick(&ders));
            }
        }
        let mut known = Vec::with_capacity(nk.max(1));
        let mut seed = Vec::with_capacity(nk.max(1));
        for _ in 0..nk.max(1) {
            if self.chance(5) {
                known.push(self.pick(&[0, 2, u32::MAX, ders[0]]));
            } else {
                known.push(self.pick(&knowns));
            }
            if self.chance(4) {
                seed.push(self.pick(&[f64::NAN, f64::INFINITY]));
            } else {
                seed.push(self.unit() * 2.0 - 1.0);
            }
        }
        // Only the first `nu`/`nk` entries are passed.
        let good = unknown[..nu].iter().all(|v| ders.contains(v))
            && known[..nk].iter().all(|v| knowns.contains(v))
            && seed[..nk].iter().all(|v| v.is_finite());
        let out = vec![SENTINEL; nu.max(1)];
        let (up, un) = self.some_ptr(unknown.as_ptr(), nu);
        let (kp, kn) = self.some_ptr(known.as_ptr(), nk);
        let (sp, sn) = self.some_ptr(seed.as_ptr(), nk);
        let (op, on) = self.some_ptr(out.as_ptr(), nu);
        let null = un || kn || sn || on;
        let want = if !allowed || !good || null {
            Expect::Is(ERROR)
        } else {
            Expect::OkOrNotFinite
        };
        let desc = format!(
            "(unknowns={:?}, knowns={:?}, dv={:?}{})",
            &unknown[..nu],
            &known[..nk],
            &seed[..nk],
            if null { ", NULL" } else { "" }
        );
        let (s, _, after) = self.on_instance(i, f, desc, want, |api, c| {
            // SAFETY: NULL, dangling with a count of 0, or arrays of the counts given.
            unsafe { (api.get_directional_derivative)(c, up, nu, kp, nk, sp, op.cast_mut()) }
        });
        if s == OK {
            if let Some(x) = out[..nu].iter().find(|x| !x.is_finite()) {
                self.fail(format!("{} gave {}", f.name(), show(*x)));
            }
        } else if out.iter().any(|&x| x != SENTINEL) {
            self.fail(format!("the refused {} wrote values", f.name()));
        }
        self.finish(i, after);
    }

    /// `fmi2SetContinuousStates` of the instance's own state, perturbed, or with a value
    /// huge, NaN or infinite, with right and wrong counts and NULL.
    fn fuzz_set_states(&mut self, i: usize, allowed: bool, nx: usize) {
        let f = F::SetContinuousStates;
        let mut x = vec![0.0; nx];
        if allowed {
            let c = self.insts[i].c;
            self.stats.check_calls += 1;
            // SAFETY: a live component and `nx` writable values.
            let s = unsafe { (self.api.get_continuous_states)(c, x.as_mut_ptr(), nx) };
            if s != OK {
                self.fail("fmi2GetContinuousStates failed in Continuous-Time Mode");
            }
        }
        let kind = self.below(100);
        let k = self.below(nx as u64) as usize;
        let mut finite = true;
        let mut huge = false;
        match kind {
            0..=59 => {
                for v in &mut x {
                    *v += 1e-3 * (self.below(2001) as f64 - 1000.0) / 1000.0;
                }
            }
            60..=69 => {}
            70..=79 => {
                x[k] = self.pick(&[1e300, -1e300, 1e154, f64::MAX]);
                huge = true;
            }
            _ => {
                x[k] = self.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
                finite = false;
            }
        }
        let n = if self.chance(90) {
            nx
        } else {
            self.pick(&[0, 1, nx + 1, nx - 1])
        };
        let mut buf = x.clone();
        buf.resize(n.max(1), 0.5);
        let (p, null) = self.some_ptr(buf.as_ptr(), n);
        let valid = allowed && n == nx && !null && finite;
        let want = if !valid {
            Expect::Is(ERROR)
        } else if huge {
            Expect::OkOrNotFinite
        } else {
            Expect::Is(OK)
        };
        let desc = format!(
            "(n={n}, x[{k}]={}{})",
            show(buf[k.min(buf.len() - 1)]),
            if null { ", NULL" } else { "" }
        );
        let (s, _, after) = self.on_instance(i, f, desc, want, |api, c| {
            // SAFETY: NULL, dangling with a count of 0, or `n` values.
            unsafe { (api.set_continuous_states)(c, p, n) }
        });
        if s == OK {
            // The state reads back bit for bit.
            let mut back = vec![0.0; nx];
            self.stats.check_calls += 1;
            // SAFETY: a live component and `nx` writable values.
            let g =
                unsafe { (self.api.get_continuous_states)(self.insts[i].c, back.as_mut_ptr(), nx) };
            if g != OK || back.iter().zip(&x).any(|(a, b)| a.to_bits() != b.to_bits()) {
                self.fail("the continuous states set do not read back");
            }
        }
        self.finish(i, after);
    }
}
