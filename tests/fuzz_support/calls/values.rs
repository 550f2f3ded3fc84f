//! The getters and setters of every type, with the model's and unknown value references,
//! values of every kind, counts of 0 and NULL arrays.

use crate::fuzz_support::checks::{as_bits, sentinel};
use crate::fuzz_support::driver::Fuzzer;
use crate::fuzz_support::reference::*;
use crate::fuzz_support::trace::show;
use crate::oracle::{Function as F, State};
use combining_gear::fmi2::types::*;
use combining_gear::variables::VarType;
use std::ffi::CString;

use fmi2Status::{fmi2Error as ERROR, fmi2OK as OK};

impl Fuzzer<'_> {
    pub(crate) fn fuzz_get<T: Copy + PartialEq + std::fmt::Debug + Default>(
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
        let want = if legal(f, self.insts[i].me, st) && !vnull && !onull && known {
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

    pub(crate) fn fuzz_string(&mut self, f: F, i: usize) {
        let m = self.insts[i].model;
        let st = self.insts[i].f.st;
        let n = self.pick(&[0usize, 0, 1, 2]);
        let vrs: Vec<u32> = (0..n).map(|_| self.some_vr(m, None)).collect();
        let text = CString::new("a string").expect("ok");
        let mut strings: Vec<fmi2String> = vec![text.as_ptr(); n.max(1)];
        let (vp, vnull) = self.some_ptr(vrs.as_ptr(), n);
        let (sp, snull) = self.some_ptr(strings.as_mut_ptr().cast_const(), n);
        // This FMU has no String variables: only an empty call succeeds.
        let want = if legal(f, self.insts[i].me, st) && n == 0 {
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

    pub(crate) fn fuzz_set(&mut self, f: F, i: usize, ty: VarType) {
        let m = self.insts[i].model;
        let st = self.insts[i].f.st;
        let info = self.models[m].info;
        let n = self.some_count();
        let vrs: Vec<u32> = (0..n).map(|_| self.some_vr(m, Some(ty))).collect();
        // The variational settings: `monodromy_parameter` must name 0 or a tunable Real
        // parameter or Real input (in every state); after initialization, each value that
        // switches `monodromy` or `lyapunov` is judged with the instance's other current
        // settings (the FMU checks every value against the instance before it sets any):
        // e.g. `lyapunov` > 0 would take the state slots of `energy_balance`'s integrals.
        let running = !matches!(st, State::Instantiated | State::InitializationMode);
        let current = (running && legal(f, self.insts[i].me, st) && ty != VarType::Real)
            .then(|| self.variational_settings(i));
        let mut reals = Vec::with_capacity(n);
        let mut ints = Vec::with_capacity(n);
        let mut valid = legal(f, self.insts[i].me, st);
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
                    valid &= !v.is_some_and(|v| {
                        v.name == "monodromy_parameter" && !monodromy_parameter_allowed(info, x)
                    });
                    if let (Some(c), Some(v)) = (current, v) {
                        if v.name == "lyapunov" {
                            let n = Variational { lyapunov: x, ..c };
                            valid &= !(self.judged_anew(m, &n, &c) && n.refused(info));
                        }
                    }
                }
                VarType::Boolean => {
                    let x = self.pick(&[fmi2False, fmi2True, fmi2True, 2, -1, i32::MIN]);
                    ints.push(x);
                    valid &= v.is_some_and(|v| v.ty == ty && settable_in(v, st));
                    if let (Some(c), Some(v)) = (current, v) {
                        if v.name == "monodromy" {
                            let n = Variational {
                                monodromy: x != fmi2False,
                                ..c
                            };
                            valid &= !(self.judged_anew(m, &n, &c) && n.refused(info));
                        }
                    }
                }
            }
        }
        let (vp, vnull) = self.some_ptr(vrs.as_ptr(), n);
        let (rp, rnull) = self.some_ptr(reals.as_ptr(), n);
        let (ip, inull) = self.some_ptr(ints.as_ptr(), n);
        let value_null = if ty == VarType::Real { rnull } else { inull };
        valid &= !vnull && !value_null;
        // CombiningGear's ensemble slots: a slot may name only a Real parameter or input, once;
        // a member value must lie in the range of its slot's variable; a variable a slot
        // overrides is not set for all members during the run. The reference leaves these
        // judgements to the FMU (a refusal must still change nothing).
        let slots: Vec<i32> = if m == 0 && running && legal(f, self.insts[i].me, st) {
            (1..=4)
                .map(|j| self.read_int(i, &format!("member_vr[{j}]")))
                .collect()
        } else {
            Vec::new()
        };
        let ensemble_judged = m == 0
            && vrs.iter().any(|&vr| {
                info.variable(vr)
                    .is_some_and(|v| v.name.starts_with("member_"))
                    || slots.iter().any(|&s| s != 0 && s as u32 == vr)
            });
        // Model Exchange refuses the settings that need the FMU's own stepper (the Lyapunov
        // and energy companions, the fundamental matrix, the recorder, ensembles) unless they keep their defaults;
        // the reference leaves the judgement to the FMU (a refusal must still change nothing).
        let me_judged = self.insts[i].me
            && vrs.iter().any(|&vr| {
                info.variable(vr).is_some_and(|v| {
                    matches!(
                        v.name,
                        "lyapunov"
                            | "energy_balance"
                            | "record_poincare"
                            | "ensemble_size"
                            | "monodromy"
                    ) || v.name.starts_with("member_vr")
                })
            });
        let want = if !valid {
            Expect::Is(ERROR)
        } else if ensemble_judged || me_judged {
            Expect::OkOrError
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

    /// The variational settings of instance `i` (checking calls; not in
    /// [`State::Instantiated`]).
    pub(crate) fn variational_settings(&mut self, i: usize) -> Variational {
        let gear = self.insts[i].model == 0;
        Variational {
            monodromy: self.read_bool(i, "monodromy"),
            lyapunov: self.read_int(i, "lyapunov"),
            monodromy_parameter: self.read_int(i, "monodromy_parameter"),
            integrals: gear && self.read_bool(i, "energy_balance"),
            angle: gear && self.read_int(i, "excitation") == 2,
            ensemble: gear
                && (self.read_int(i, "ensemble_size") > 1
                    || (1..=4).any(|j| self.read_int(i, &format!("member_vr[{j}]")) != 0)),
        }
    }

    /// Whether a set after initialization that makes the settings `n` (from `c`) has the
    /// FMU judge them: CombiningGear when they change, SpurGearPair always.
    fn judged_anew(&self, m: usize, n: &Variational, c: &Variational) -> bool {
        m != 0 || n != c
    }
}
