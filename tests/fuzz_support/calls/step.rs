//! `fmi2DoStep` (with the documented substep count that decides whether a step may be
//! refused), the status inquiries and the functions this FMU does not provide.

use crate::fuzz_support::driver::Fuzzer;
use crate::fuzz_support::format::*;
use crate::fuzz_support::log::ERR_BIT;
use crate::fuzz_support::reference::*;
use crate::fuzz_support::trace::show;
use crate::oracle::{self, Function as F, State};
use combining_gear::fmi2::types::*;
use std::ptr::null_mut;

use fmi2Status::{fmi2Discard as DISCARD, fmi2Error as ERROR, fmi2OK as OK};

impl Fuzzer<'_> {
    pub(crate) fn fuzz_unsupported(&mut self, f: F, i: usize) {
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

    /// The documented substep count of a step of `h` seconds (model.md §10: equal substeps
    /// of at most mesh period / steps_per_period, refined below omega = 1/2 so that a
    /// natural period still gets steps_per_period / 2; the varying-step method counted by
    /// its largest step, a quarter of a mesh period or of 2 pi), computed at the nominal
    /// mesh frequency omega. Exact for time excitation; a lower bound for angle excitation
    /// (the mesh may turn faster than omega). Also returns the mesh period.
    pub(crate) fn substeps(&mut self, i: usize, h: f64) -> (f64, bool, f64) {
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

    pub(crate) fn fuzz_step(&mut self, i: usize) {
        let st = self.insts[i].f.st;
        let f = self.insts[i].f;
        let (estimate, exact, period) = if st == State::StepComplete {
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
        let allowed = legal(F::DoStep, self.insts[i].me, st);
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
        // An ensemble step in which members stopped succeeds with fmi2Warning, one message
        // per stopped member under logStatusWarning (when that category is on), beside the
        // call's own entry under logAll (when that is on; `check_log` judges it).
        let s = if s == fmi2Status::fmi2Warning {
            if log.iter().any(|e| {
                e.category != "logAll"
                    && (e.category != "logStatusWarning" || !e.message.contains("stopped"))
            }) {
                self.fail(format!("fmi2Warning from fmi2DoStep with the log {log:?}"));
            }
            OK
        } else {
            s
        };
        self.check_status(F::DoStep, s, want, &log);
        self.check_log(i, &log, s, enabled, enabled);
        let after = self.snapshot(i);
        if s == OK {
            self.stats.steps_ok += 1;
            self.stats.periods += h / period;
            let inst = &mut self.insts[i];
            inst.f.st = state_after(F::DoStep, inst.me, st, oracle::Status::Ok);
            inst.f.time = end;
            inst.f.last = end;
        } else {
            let failed = Fields::of_bytes(&after.bytes).is_some_and(|g| g.st == State::Error)
                && st != State::Error;
            if failed {
                // The integration failed: only a valid step may, the state before the step
                // is kept, the instance is in Error.
                self.stats.steps_failed += 1;
                if want != Expect::OkOrError {
                    self.fail("a refused step moved the instance to Error");
                }
                if without_state_code(&before.bytes) != without_state_code(&after.bytes)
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
                self.insts[i].f.st =
                    state_after(F::DoStep, self.insts[i].me, st, oracle::Status::Error);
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

    pub(crate) fn fuzz_status(&mut self, f: F, i: usize) {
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
        let want = if !legal(f, self.insts[i].me, st) || !valid_kind {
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
}
