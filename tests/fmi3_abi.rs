//! The FMI 3.0 exports in-process: instantiation and its refusals, the Co-Simulation and
//! Model Exchange state machines (illegal calls refused with the function and the state
//! named, nothing changed), arrays (`nValues` counts elements), the functions the FMU does
//! not provide, FMU states, and the same trajectory bit for bit as through FMI 2.0.

mod abi_support;
mod oracle;

use combining_gear::fmi3::me::*;
use combining_gear::fmi3::refused::*;
use combining_gear::fmi3::types::*;
use combining_gear::fmi3::*;
use combining_gear::gear::{GearVar, GEAR_INFO};
use combining_gear::spur::SPUR_INFO;
use std::ffi::{c_int, c_void, CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::{Arc, Mutex};

use fmi3Status::{fmi3Error as ERROR, fmi3OK as OK};

/// One mesh period at the defaults `[s]`.
const PERIOD: f64 = GEAR_INFO.default_experiment.2;

type Log = Mutex<Vec<(c_int, String, String)>>;

unsafe extern "C" fn collect(
    env: fmi3InstanceEnvironment,
    status: c_int,
    category: fmi3String,
    message: fmi3String,
) {
    // SAFETY: `env` is the `Log` of the `Fmu3` that owns the instance, alive while it is;
    // the strings are valid for the call.
    let (log, category, message) = unsafe {
        (
            &*env.cast::<Log>(),
            CStr::from_ptr(category).to_string_lossy().into_owned(),
            CStr::from_ptr(message).to_string_lossy().into_owned(),
        )
    };
    if let Ok(mut l) = log.lock() {
        l.push((status, category, message));
    }
}

/// An FMI 3.0 instance, freed on drop, with its log.
struct Fmu3 {
    c: fmi3Instance,
    log: Arc<Log>,
}

fn token(info: &combining_gear::variables::ModelInfo) -> CString {
    CString::new(info.guid()).expect("token")
}

impl Fmu3 {
    fn instantiate(me: bool, token: &CStr, event_mode: bool) -> (fmi3Instance, Arc<Log>) {
        let log = Arc::new(Log::default());
        let env = Arc::as_ptr(&log).cast_mut().cast::<c_void>();
        let name = c"gear3";
        // SAFETY: valid strings and callback; the log outlives the instance.
        let c = unsafe {
            if me {
                fmi3InstantiateModelExchange(
                    name.as_ptr(),
                    token.as_ptr(),
                    null(),
                    fmi3False,
                    fmi3False,
                    env,
                    Some(collect),
                )
            } else {
                fmi3InstantiateCoSimulation(
                    name.as_ptr(),
                    token.as_ptr(),
                    null(),
                    fmi3False,
                    fmi3False,
                    boolean(event_mode),
                    fmi3False,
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

    fn new(me: bool) -> Self {
        Self::of(&GEAR_INFO, me)
    }

    fn of(info: &combining_gear::variables::ModelInfo, me: bool) -> Self {
        let (c, log) = Self::instantiate(me, &token(info), false);
        assert!(!c.is_null(), "{:?}", log.lock().map(|l| l.clone()));
        Self { c, log }
    }

    fn messages(&self) -> Vec<String> {
        self.log
            .lock()
            .map(|l| l.iter().map(|e| e.2.clone()).collect())
            .unwrap_or_default()
    }

    fn take_log(&self) -> Vec<String> {
        let m = self.messages();
        if let Ok(mut l) = self.log.lock() {
            l.clear();
        }
        m
    }

    #[track_caller]
    fn assert_logged(&self, parts: &[&str]) {
        let m = self.messages();
        assert!(
            m.iter().any(|e| parts.iter().all(|p| e.contains(p))),
            "no message has all of {parts:?}: {m:#?}"
        );
    }

    fn init(&self, stop: Option<f64>) -> fmi3Status {
        // SAFETY: live instance.
        unsafe {
            fmi3EnterInitializationMode(
                self.c,
                fmi3False,
                0.0,
                0.0,
                boolean(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        }
    }

    fn initialize(&self) {
        assert_eq!(self.init(None), OK);
        // SAFETY: live instance.
        assert_eq!(unsafe { fmi3ExitInitializationMode(self.c) }, OK);
    }

    fn do_step(&self, t: f64, h: f64) -> (fmi3Status, f64) {
        let (mut e, mut term, mut early, mut last) = (9u8, 9u8, 9u8, f64::NAN);
        // SAFETY: live instance, valid out-pointers.
        let s = unsafe {
            fmi3DoStep(
                self.c, t, h, fmi3False, &mut e, &mut term, &mut early, &mut last,
            )
        };
        if s == OK {
            assert_eq!((e, term, early), (0, 0, 0));
        }
        (s, last)
    }

    fn get(&self, vrs: &[u32], n: usize) -> Result<Vec<f64>, fmi3Status> {
        let mut out = vec![f64::NAN; n];
        // SAFETY: arrays of the given lengths.
        let s = unsafe { fmi3GetFloat64(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n) };
        if s == OK {
            Ok(out)
        } else {
            assert!(out.iter().all(|x| x.is_nan()), "written on failure");
            Err(s)
        }
    }

    fn set(&self, vrs: &[u32], values: &[f64]) -> fmi3Status {
        // SAFETY: arrays of the given lengths.
        unsafe {
            fmi3SetFloat64(
                self.c,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    fn set_bool(&self, vr: u32, value: bool) -> fmi3Status {
        let v = [boolean(value)];
        // SAFETY: arrays of length 1.
        unsafe { fmi3SetBoolean(self.c, &vr, 1, v.as_ptr(), 1) }
    }

    fn state_bytes(&self) -> Vec<u8> {
        let mut s: fmi3FMUState = null_mut();
        let mut size = 0usize;
        // SAFETY: live instance and handle, valid out-pointers, a buffer of `size` bytes.
        unsafe {
            assert_eq!(fmi3GetFMUState(self.c, &mut s), OK);
            assert_eq!(fmi3SerializedFMUStateSize(self.c, s, &mut size), OK);
            let mut bytes = vec![0u8; size];
            assert_eq!(
                fmi3SerializeFMUState(self.c, s, bytes.as_mut_ptr(), size),
                OK
            );
            assert_eq!(fmi3FreeFMUState(self.c, &mut s), OK);
            assert!(s.is_null());
            bytes
        }
    }

    fn restore(&self, bytes: &[u8]) -> fmi3Status {
        let mut s: fmi3FMUState = null_mut();
        // SAFETY: `bytes` holds `len` bytes; the handle is freed once.
        unsafe {
            let status = fmi3DeserializeFMUState(self.c, bytes.as_ptr(), bytes.len(), &mut s);
            if status != OK {
                assert!(s.is_null());
                return status;
            }
            let status = fmi3SetFMUState(self.c, s);
            assert_eq!(fmi3FreeFMUState(self.c, &mut s), OK);
            status
        }
    }
}

impl Drop for Fmu3 {
    fn drop(&mut self) {
        // SAFETY: live instance, freed once.
        unsafe { fmi3FreeInstance(self.c) };
    }
}

const D13: u32 = GearVar::Delta13 as u32;

#[test]
fn instantiation_refusals_are_logged_and_return_null() {
    let (c, log) = Fmu3::instantiate(false, c"{not-a-token}", false);
    assert!(c.is_null());
    let m = log.lock().map(|l| l.clone()).unwrap_or_default();
    assert!(
        m.iter().any(|e| e.2.contains(
            "fmi3InstantiateCoSimulation: instantiationToken {not-a-token} does not match"
        )),
        "{m:?}"
    );
    let (c, log) = Fmu3::instantiate(false, &token(&GEAR_INFO), true);
    assert!(c.is_null());
    let m = log.lock().map(|l| l.clone()).unwrap_or_default();
    assert!(
        m.iter()
            .any(|e| e.2.contains("eventModeUsed = true") && e.2.contains("hasEventMode = false")),
        "{m:?}"
    );
    assert!(m
        .iter()
        .all(|e| e.1 == "logStatusError" && e.0 == ERROR as c_int));

    let log = Arc::new(Log::default());
    let t = token(&GEAR_INFO);
    // SAFETY: valid strings and callback; the log outlives the call.
    let c = unsafe {
        fmi3InstantiateScheduledExecution(
            c"se".as_ptr(),
            t.as_ptr(),
            null(),
            fmi3False,
            fmi3False,
            Arc::as_ptr(&log).cast_mut().cast(),
            Some(collect),
            None,
            None,
            None,
        )
    };
    assert!(c.is_null());
    assert!(log
        .lock()
        .map(|l| l.iter().any(|e| e.2.contains("not Scheduled Execution")))
        .unwrap_or(false));
    // SAFETY: a static NUL-terminated string.
    assert_eq!(unsafe { CStr::from_ptr(fmi3GetVersion()) }, c"3.0");
}

#[test]
fn co_simulation_state_machine_refuses_illegal_calls_and_changes_nothing() {
    let f = Fmu3::new(false);
    assert_eq!(f.do_step(0.0, PERIOD).0, ERROR);
    f.assert_logged(&["Illegal call sequence: fmi3DoStep is not allowed in state Instantiated"]);
    assert_eq!(f.get(&[D13], 1), Err(ERROR));
    f.assert_logged(&["fmi3GetFloat64 is not allowed in state Instantiated"]);
    assert_eq!(f.init(Some(100.0 * PERIOD)), OK);
    assert_eq!(f.get(&[D13], 1), Ok(vec![0.0]));
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3ExitInitializationMode(f.c) }, OK);
    let before = f.state_bytes();
    f.take_log();
    // SAFETY: live instance; each call is refused.
    unsafe {
        assert_eq!(fmi3EnterEventMode(f.c), ERROR);
        assert_eq!(fmi3EnterStepMode(f.c), ERROR);
        assert_eq!(fmi3SetTime(f.c, 1.0), ERROR);
        assert_eq!(fmi3EnterInitializationMode(f.c, 0, 0.0, 0.0, 0, 0.0), ERROR);
        assert_eq!(fmi3EnterConfigurationMode(f.c), ERROR);
    }
    f.assert_logged(&[
        "fmi3EnterEventMode is not allowed in state StepMode",
        "hasEventMode = false",
    ]);
    f.assert_logged(&[
        "fmi3SetTime is not allowed in state StepMode",
        "function of Model Exchange",
    ]);
    f.assert_logged(&["fmi3EnterInitializationMode is not allowed in state StepMode"]);
    f.assert_logged(&["fmi3EnterConfigurationMode", "no structural parameters"]);
    // Bad arguments, refused with the FMI 2.0 messages in FMI 3.0 words.
    assert_eq!(f.do_step(1.0, PERIOD).0, ERROR);
    f.assert_logged(&[
        "fmi3DoStep: currentCommunicationPoint = 1 s is not where the last step ended",
    ]);
    assert_eq!(f.do_step(0.0, -1.0).0, ERROR);
    assert_eq!(f.do_step(0.0, 1000.0 * PERIOD).0, ERROR);
    f.assert_logged(&["goes past stopTime"]);
    assert_eq!(f.set(&[GearVar::M1 as u32], &[2.0]), ERROR);
    f.assert_logged(&[
        "m1 cannot be set in state StepMode",
        "fixed parameter",
        "fmi3ExitInitializationMode",
    ]);
    assert_eq!(f.set(&[GearVar::Omega as u32], &[-1.0]), ERROR);
    f.assert_logged(&["omega = -1 is out of range: allowed (0, 1000]"]);
    assert_eq!(before, f.state_bytes(), "a refused call changed the state");
    let (s, last) = f.do_step(0.0, PERIOD);
    assert_eq!((s, last), (OK, PERIOD));
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3Terminate(f.c) }, OK);
    assert_eq!(f.do_step(PERIOD, PERIOD).0, ERROR);
    f.assert_logged(&["fmi3DoStep is not allowed in state Terminated"]);
    assert!(
        f.get(&[D13], 1).is_ok(),
        "outputs are readable after termination"
    );
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3Reset(f.c) }, OK);
    f.initialize();
}

#[test]
fn co_simulation_gives_the_fmi2_trajectory_bit_for_bit_and_the_recorder_as_an_array() {
    use abi_support::Fmu;
    let rec = GearVar::RecordPoincare as u32;
    let f2 = Fmu::new("gear2");
    let on = [combining_gear::fmi2::types::fmi2True];
    assert_eq!(f2.set_boolean(&[rec], &on), abi_support::OK);
    f2.initialize();
    let f3 = Fmu3::new(false);
    assert_eq!(f3.set_bool(rec, true), OK);
    f3.initialize();
    let outputs: Vec<u32> = (0..GEAR_INFO.variables.len())
        .map(|i| GEAR_INFO.variables[i])
        .filter(|v| v.ty == combining_gear::variables::VarType::Real)
        .filter(|v| !v.name.contains('[') || v.name.starts_with("state["))
        .map(|v| v.vr)
        .collect();
    let base = 1001u32;
    let mut t = 0.0;
    for k in 0..4 {
        let h = 10.0 * PERIOD;
        assert_eq!(f2.do_step(t, h), abi_support::OK);
        assert_eq!(f3.do_step(t, h).0, OK);
        t += h;
        let a = f2.get_real(&outputs).expect("fmi2GetReal");
        let b = f3.get(&outputs, outputs.len()).expect("fmi3GetFloat64");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b), "step {k}");
        // The recorder: four arrays of 128 in one call against 512 FMI 2.0 scalars.
        let arrays = [base, base + 128, base + 256, base + 384];
        let r3 = f3.get(&arrays, 512).expect("the recorder arrays");
        let scalars: Vec<u32> = (base..base + 512).collect();
        let r2 = f2.get_real(&scalars).expect("the recorder scalars");
        assert_eq!(bits(&r2), bits(&r3));
        assert!(r3[9] != 0.0 && r3[10] == 0.0, "10 samples a step");
    }
    // nValues counts the elements.
    assert_eq!(f3.get(&[base], 1), Err(ERROR));
    f3.assert_logged(&["fmi3GetFloat64: nValues = 1, but the 1 value references have 128 values (poincare_delta13 has 128); allowed: 128"]);
    // An element's own value reference is not an FMI 3.0 variable.
    assert_eq!(f3.get(&[base + 1], 1), Err(ERROR));
    f3.assert_logged(&["unknown value reference 1002 in fmi3GetFloat64"]);
}

#[test]
fn arrays_set_as_a_whole_and_are_all_or_nothing() {
    let f = Fmu3::new(false);
    let member_value = 2001u32;
    let size = GearVar::EnsembleSize as u32;
    // SAFETY: arrays of length 1.
    assert_eq!(unsafe { fmi3SetInt32(f.c, &size, 1, [2].as_ptr(), 1) }, OK);
    let slots = 44u32;
    // SAFETY: as above.
    assert_eq!(
        unsafe { fmi3SetInt32(f.c, &slots, 1, [GearVar::Omega as i32].as_ptr(), 1) },
        OK
    );
    let mut values = vec![0.0; 256];
    values[0] = 1.0; // member 1, slot 1
    values[4] = 1.5; // member 2, slot 1
    assert_eq!(f.set(&[member_value], &values), OK);
    let mut bad = values.clone();
    bad[4] = -1.0;
    let before = f.state_bytes();
    assert_eq!(f.set(&[member_value], &bad), ERROR);
    assert_eq!(
        before,
        f.state_bytes(),
        "a refused array set changed something"
    );
    assert_eq!(f.set(&[member_value], &values[..255]), ERROR);
    f.assert_logged(&["nValues = 255", "member_value has 256"]);
    assert_eq!(f.set_bool(GearVar::RecordPoincare as u32, true), OK);
    assert_eq!(f.set(&[10101], &[0.0; 484]), ERROR);
    f.assert_logged(&["monodromy[1,1] cannot be set at all", "output"]);
    f.initialize();
    assert_eq!(f.get(&[member_value], 256).map(|v| v[4]), Ok(1.5));
    let (s, _) = f.do_step(0.0, 4.0 * PERIOD);
    assert_eq!(s, OK);
    let sums = f.get(&[2501], 64).expect("ensemble_lyapunov_sum");
    assert_eq!(sums.len(), 64);
    let rec = f.get(&[3001], 1024).expect("ensemble_poincare_delta13");
    assert!(
        rec[0] != rec[16],
        "the two members differ: {} {}",
        rec[0],
        rec[16]
    );
}

#[test]
fn types_and_functions_the_fmu_does_not_have_are_refused_with_a_reason() {
    let f = Fmu3::new(false);
    f.initialize();
    let omega = GearVar::Omega as u32;
    let mut i8s = [0i8; 1];
    let mut i32s = [0i32; 1];
    // SAFETY: arrays of length 1 (or 0 references).
    unsafe {
        assert_eq!(fmi3GetInt8(f.c, &omega, 1, i8s.as_mut_ptr(), 1), ERROR);
        assert_eq!(fmi3GetInt8(f.c, null(), 0, null_mut(), 0), OK);
        assert_eq!(fmi3GetInt32(f.c, &omega, 1, i32s.as_mut_ptr(), 1), ERROR);
        assert_eq!(fmi3GetString(f.c, &omega, 1, null_mut(), 1), ERROR);
        assert_eq!(
            fmi3GetDirectionalDerivative(f.c, null(), 0, null(), 0, null(), 0, null_mut(), 0),
            ERROR
        );
        assert_eq!(fmi3EvaluateDiscreteStates(f.c), ERROR);
    }
    f.assert_logged(&[
        "fmi3GetInt8: variable omega (value reference",
        "is Float64, not Int8",
    ]);
    f.assert_logged(&["fmi3GetInt32: variable omega", "is Float64, not Int32"]);
    f.assert_logged(&["not String (this FMU has no String variables)"]);
    f.assert_logged(&[
        "fmi3GetDirectionalDerivative is not provided",
        "providesDirectionalDerivatives is false",
    ]);
    assert_eq!(f.set(&[0], &[1.0]), ERROR);
    f.assert_logged(&["time (value reference 0) cannot be set"]);
    assert_eq!(f.get(&[0], 1), Ok(vec![0.0]));
    assert_eq!(f.do_step(0.0, PERIOD).0, OK);
    assert_eq!(f.get(&[0], 1), Ok(vec![PERIOD]));
}

#[test]
fn model_exchange_state_machine_and_vectors() {
    let f = Fmu3::new(true);
    let mut n = 0usize;
    // SAFETY: valid out-pointer.
    assert_eq!(unsafe { fmi3GetNumberOfContinuousStates(f.c, &mut n) }, OK);
    assert_eq!(n, 25);
    // SAFETY: as above.
    assert_eq!(unsafe { fmi3GetNumberOfEventIndicators(f.c, &mut n) }, OK);
    assert_eq!(n, 4);
    f.initialize();
    let mut flags = [9u8; 5];
    let mut next = f64::NAN;
    // SAFETY: valid out-pointers.
    let s = unsafe {
        let [a, b, c, d, e] = &mut flags;
        fmi3UpdateDiscreteStates(f.c, a, b, c, d, e, &mut next)
    };
    assert_eq!((s, flags), (OK, [0; 5]));
    assert_eq!(f.do_step(0.0, PERIOD).0, ERROR);
    f.assert_logged(&[
        "fmi3DoStep is not allowed in state EventMode",
        "function of Co-Simulation",
    ]);
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3EnterContinuousTimeMode(f.c) }, OK);
    let mut x = vec![0.0; 25];
    let mut dx = vec![0.0; 25];
    let mut z = vec![0.0; 4];
    // SAFETY: arrays of the given lengths.
    unsafe {
        assert_eq!(fmi3GetContinuousStates(f.c, x.as_mut_ptr(), 25), OK);
        x[9] = 0.5; // delta13
        assert_eq!(fmi3SetContinuousStates(f.c, x.as_ptr(), 24), ERROR);
        assert_eq!(fmi3SetContinuousStates(f.c, x.as_ptr(), 25), OK);
        assert_eq!(fmi3SetTime(f.c, 1e-4), OK);
        assert_eq!(
            fmi3GetContinuousStateDerivatives(f.c, dx.as_mut_ptr(), 25),
            OK
        );
        assert_eq!(fmi3GetEventIndicators(f.c, z.as_mut_ptr(), 4), OK);
    }
    f.assert_logged(&["fmi3SetContinuousStates: nContinuousStates = 24, but CombiningGear has 25 continuous states; allowed: 25"]);
    assert_eq!(f.get(&[D13], 1), Ok(vec![0.5]));
    // The event indicators are variables too.
    let ei: Vec<u32> = (11001..11005).collect();
    assert_eq!(f.get(&ei, 4), Ok(z.clone()));
    let b = f.get(&[GearVar::B as u32], 1).expect("b")[0];
    assert_eq!(z[0], 0.5 - b);
    // The same derivatives as FMI 2.0 Model Exchange at the same state.
    let der: Vec<u32> = GEAR_INFO
        .variables
        .iter()
        .filter(|v| v.derivative_of.is_some())
        .map(|v| v.vr)
        .collect();
    assert_eq!(f.get(&der, 25), Ok(dx.clone()));
    let mut e = [9u8; 2];
    // SAFETY: valid out-pointers.
    assert_eq!(
        unsafe { fmi3CompletedIntegratorStep(f.c, fmi3False, &mut e[0], &mut e[1]) },
        OK
    );
    assert_eq!(e, [0, 0]);
    // A state saved in Continuous-Time Mode restores into a fresh Model Exchange
    // instance, and a Co-Simulation instance refuses it.
    let bytes = f.state_bytes();
    let g = Fmu3::new(true);
    assert_eq!(g.restore(&bytes), OK);
    assert_eq!(g.get(&der, 25), Ok(dx));
    let cs = Fmu3::new(false);
    assert_eq!(cs.restore(&bytes), ERROR);
    cs.assert_logged(&["serialized FMU state rejected", "Model Exchange"]);
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi3EnterEventMode(f.c), OK);
        assert_eq!(fmi3EnterEventMode(f.c), ERROR);
        assert_eq!(fmi3Terminate(f.c), OK);
    }
    f.assert_logged(&["fmi3EnterEventMode is not allowed in state EventMode"]);
    // Model Exchange refuses what needs the FMU's own stepper, as in FMI 2.0.
    let h = Fmu3::new(true);
    assert_eq!(h.set_bool(GearVar::RecordPoincare as u32, true), ERROR);
    h.assert_logged(&["record_poincare = true: the recorder samples inside fmi3DoStep"]);
}

#[test]
fn fmu_state_round_trips_between_instances_and_from_fmi2() {
    let a = Fmu3::of(&SPUR_INFO, false);
    a.initialize();
    let h = SPUR_INFO.default_experiment.2;
    assert_eq!(a.do_step(0.0, 5.0 * h).0, OK);
    let saved = a.state_bytes();
    assert_eq!(a.do_step(5.0 * h, 7.0 * h).0, OK);
    let x: Vec<u32> = ["x", "x_rate", "phase"]
        .iter()
        .map(|n| SPUR_INFO.by_name(n).expect("a SpurGearPair output").vr)
        .collect();
    let after = a.get(&x, 3);
    let b = Fmu3::of(&SPUR_INFO, false);
    assert_eq!(b.restore(&saved), OK);
    assert_eq!(b.do_step(5.0 * h, 7.0 * h).0, OK);
    assert_eq!(b.get(&x, 3), after);
    let mut corrupt = saved.clone();
    let last = corrupt.len() - 1;
    corrupt[last] ^= 1;
    let before = b.state_bytes();
    assert_eq!(b.restore(&corrupt), ERROR);
    b.assert_logged(&["serialized FMU state rejected: checksum mismatch"]);
    assert_eq!(before, b.state_bytes());
    // The envelope is the one of FMI 2.0: a state an FMI 2.0 instance wrote restores.
    let f2 = abi_support::Fmu::spur("spur2");
    f2.initialize();
    f2.steps(5, h);
    let c = Fmu3::of(&SPUR_INFO, false);
    assert_eq!(c.restore(&f2.state_bytes()), OK);
    assert_eq!(c.get(&[0], 1), Ok(vec![5.0 * h]));
}

#[test]
fn a_null_instance_and_null_pointers_are_errors() {
    // SAFETY: NULL instances are checked before any use.
    unsafe {
        assert_eq!(fmi3Terminate(null_mut()), ERROR);
        fmi3FreeInstance(null_mut());
    }
    let f = Fmu3::new(false);
    f.initialize();
    let vr = D13;
    // SAFETY: NULL values with a count are refused before any write.
    assert_eq!(unsafe { fmi3GetFloat64(f.c, &vr, 1, null_mut(), 1) }, ERROR);
    f.assert_logged(&["fmi3GetFloat64: argument values is NULL"]);
    // SAFETY: NULL out-pointers are refused before the step.
    let s = unsafe {
        fmi3DoStep(
            f.c,
            0.0,
            PERIOD,
            0,
            null_mut(),
            null_mut(),
            null_mut(),
            null_mut(),
        )
    };
    assert_eq!(s, ERROR);
}
