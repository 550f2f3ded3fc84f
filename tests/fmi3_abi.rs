//! The FMI 3.0 exports in-process: instantiation and its refusals, the Co-Simulation and
//! Model Exchange state machines (illegal calls refused with the function and the state
//! named, nothing changed), arrays (`nValues` counts elements), the functions the FMU does
//! not provide, FMU states, and the same trajectory bit for bit as through FMI 2.0;
//! `fmi3GetDirectionalDerivative` of Model Exchange (FMI 2.0's numbers bit for bit, the
//! difference quotients of the derivatives, its refusals) and Load's Model Exchange without
//! continuous states.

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
use std::sync::Arc;

use abi_support::fmi3::{collect, Log};
use fmi3Status::{fmi3Error as ERROR, fmi3OK as OK};

/// One mesh period at the defaults `[s]`.
const PERIOD: f64 = GEAR_INFO.default_experiment.2;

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

// ---------------------------------------------------------------------------------------
// fmi3GetDirectionalDerivative (Model Exchange): the Jacobian of the state derivatives
// ---------------------------------------------------------------------------------------

use combining_gear::fmi2::types::{fmi2ModelExchange, fmi2Status};
use combining_gear::partners::load::{LoadVar, LOAD_INFO};
use combining_gear::partners::motor::{MotorVar, MOTOR_INFO};
use combining_gear::partners::shaft::{ShaftVar, SHAFT_INFO};
use combining_gear::variables::ModelInfo;

impl Fmu3 {
    /// `fmi3GetDirectionalDerivative` with `n_sensitivity` values out; on failure nothing
    /// may be written.
    fn directional(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        n_sensitivity: usize,
    ) -> Result<Vec<f64>, fmi3Status> {
        let mut out = vec![f64::NAN; n_sensitivity];
        // SAFETY: arrays of the counts given.
        let s = unsafe {
            fmi3GetDirectionalDerivative(
                self.c,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                seed.as_ptr(),
                seed.len(),
                out.as_mut_ptr(),
                out.len(),
            )
        };
        if s == OK {
            Ok(out)
        } else {
            assert!(out.iter().all(|x| x.is_nan()), "written on failure");
            Err(s)
        }
    }

    fn set_states(&self, x: &[f64]) -> fmi3Status {
        // SAFETY: `x.len()` values.
        unsafe { fmi3SetContinuousStates(self.c, x.as_ptr(), x.len()) }
    }

    fn derivatives(&self, n: usize) -> Vec<f64> {
        let mut dx = vec![0.0; n];
        // SAFETY: `n` writable values.
        let s = unsafe { fmi3GetContinuousStateDerivatives(self.c, dx.as_mut_ptr(), n) };
        assert_eq!(s, OK, "{:#?}", self.messages());
        dx
    }
}

/// A Model Exchange instance of `info` through FMI 3.0, initialized, in Continuous-Time
/// Mode, with the continuous states `x`.
fn me3(info: &ModelInfo, x: &[f64]) -> Fmu3 {
    let f = Fmu3::of(info, true);
    f.initialize();
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3EnterContinuousTimeMode(f.c) }, OK);
    assert_eq!(f.set_states(x), OK, "{:#?}", f.messages());
    f
}

/// The same through FMI 2.0.
fn me2(info: &ModelInfo, x: &[f64]) -> abi_support::Fmu {
    use combining_gear::fmi2::{
        fmi2EnterContinuousTimeMode, fmi2NewDiscreteStates, fmi2SetContinuousStates,
    };
    let mut a = abi_support::InstantiateArgs::new(info.identifier, false);
    a.fmu_type = fmi2ModelExchange;
    a.guid = Some(token(info));
    let f = abi_support::Fmu::with_args(&a);
    f.to_init(None);
    assert_eq!(f.exit_init(), fmi2Status::fmi2OK);
    let mut event = combining_gear::fmi2::me::fmi2EventInfo {
        newDiscreteStatesNeeded: 0,
        terminateSimulation: 0,
        nominalsOfContinuousStatesChanged: 0,
        valuesOfContinuousStatesChanged: 0,
        nextEventTimeDefined: 0,
        nextEventTime: 0.0,
    };
    // SAFETY: a live component, a valid fmi2EventInfo and `x.len()` values.
    unsafe {
        assert_eq!(fmi2NewDiscreteStates(f.c(), &mut event), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterContinuousTimeMode(f.c()), fmi2Status::fmi2OK);
        assert_eq!(
            fmi2SetContinuousStates(f.c(), x.as_ptr(), x.len()),
            fmi2Status::fmi2OK
        );
    }
    f
}

/// `fmi2GetDirectionalDerivative`.
fn directional2(f: &abi_support::Fmu, unknowns: &[u32], knowns: &[u32], seed: &[f64]) -> Vec<f64> {
    let mut out = vec![f64::NAN; unknowns.len()];
    // SAFETY: arrays of the counts given.
    let s = unsafe {
        combining_gear::fmi2::fmi2GetDirectionalDerivative(
            f.c(),
            unknowns.as_ptr(),
            unknowns.len(),
            knowns.as_ptr(),
            knowns.len(),
            seed.as_ptr(),
            out.as_mut_ptr(),
        )
    };
    assert_eq!(s, fmi2Status::fmi2OK, "{:#?}", f.log());
    out
}

/// The models with continuous states, each at a state away from equilibrium (for the gear:
/// mesh 1-3 in contact, mesh 2-3 in the gap) and with the Real inputs its Jacobian takes.
fn jacobian_cases() -> Vec<(&'static ModelInfo, Vec<f64>, Vec<u32>)> {
    let mut gear: Vec<f64> = (0..25).map(|i| 0.01 * (i as f64 * 0.7).sin()).collect();
    gear[9] = 0.25;
    gear[10] = 0.01;
    gear[23] = 1.0 / 67.0;
    gear[24] = 1.0;
    vec![
        (
            &GEAR_INFO,
            gear,
            vec![GearVar::T1 as u32, GearVar::T2 as u32, GearVar::TL as u32],
        ),
        (&SPUR_INFO, vec![1.6, 0.4, 1.9], vec![]),
        (&MOTOR_INFO, vec![350.0, 320.0], vec![MotorVar::W as u32]),
        (
            &SHAFT_INFO,
            vec![1010.0, 0.03, 2.0, 5.0, 7.0, 9.0],
            vec![ShaftVar::TA as u32, ShaftVar::WB as u32],
        ),
    ]
}

#[test]
fn fmi3_directional_derivatives_are_the_fmi2_ones_and_the_jacobian_of_the_derivatives() {
    for (info, x, inputs) in jacobian_cases() {
        let id = info.identifier;
        let n = x.len();
        let ders: Vec<u32> = info.states().map(|(_, d)| d.vr).collect();
        let xs: Vec<u32> = info.states().map(|(s, _)| s.vr).collect();
        assert_eq!(ders.len(), n, "{id}");
        let f3 = me3(info, &x);
        let f2 = me2(info, &x);
        // Column by column, states and inputs: FMI 2.0's numbers bit for bit.
        let knowns: Vec<u32> = xs.iter().chain(&inputs).copied().collect();
        let mut columns = Vec::new();
        for &k in &knowns {
            let a = f3
                .directional(&ders, &[k], &[1.0], n)
                .expect("FMI 3.0 column");
            let b = directional2(&f2, &ders, &[k], &[1.0]);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "{id}: column of vr {k}");
            columns.push(a);
        }
        // Several knowns and a subset of unknowns in another order, one call each.
        let seed: Vec<f64> = (0..knowns.len()).map(|j| 0.5 - 0.3 * j as f64).collect();
        let rows: Vec<u32> = ders.iter().rev().step_by(2).copied().collect();
        let a = f3
            .directional(&rows, &knowns, &seed, rows.len())
            .expect("combined");
        let b = directional2(&f2, &rows, &knowns, &seed);
        assert_eq!(
            a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            b.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            "{id}: combined"
        );
        // The state columns against central differences of fmi3GetContinuousStateDerivatives.
        let scale = columns.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
        let mut worst: f64 = 0.0;
        for j in 0..n {
            let h = 1e-6 * x[j].abs().max(1.0);
            let mut plus = x.clone();
            plus[j] += h;
            let mut minus = x.clone();
            minus[j] -= h;
            assert_eq!(f3.set_states(&plus), OK);
            let fp = f3.derivatives(n);
            assert_eq!(f3.set_states(&minus), OK);
            let fm = f3.derivatives(n);
            assert_eq!(f3.set_states(&x), OK);
            for i in 0..n {
                let q = (fp[i] - fm[i]) / (2.0 * h);
                worst = worst.max((columns[j][i] - q).abs() / scale);
            }
        }
        println!("{id}: largest |fmi3 J - central difference| / max|J| = {worst:.1e}");
        // Measured 1.9e-11 (CombiningGear), 2.9e-11 (SpurGearPair), 3.7e-11 (Motor),
        // 6.9e-13 (Shaft): the rounding of the quotients; a wrong entry is off by O(1).
        assert!(worst < 1e-7, "{id}: {worst:e}");
    }
}

#[test]
fn fmi3_directional_derivative_refusals_name_the_argument_and_change_nothing() {
    let (_, x, _) = jacobian_cases().swap_remove(0);
    let f = me3(&GEAR_INFO, &x);
    let ders: Vec<u32> = GEAR_INFO.states().map(|(_, d)| d.vr).collect();
    let xs: Vec<u32> = GEAR_INFO.states().map(|(s, _)| s.vr).collect();
    let omega = GearVar::Omega as u32;
    let refused = |unknowns: &[u32], knowns: &[u32], seed: &[f64], n: usize, parts: &[&str]| {
        let before = f.state_bytes();
        f.take_log();
        assert_eq!(
            f.directional(unknowns, knowns, seed, n),
            Err(ERROR),
            "{parts:?}"
        );
        f.assert_logged(parts);
        assert_eq!(before, f.state_bytes(), "{parts:?} changed the instance");
    };
    refused(
        &[ders[0], omega],
        &[xs[0]],
        &[1.0],
        2,
        &[
            "fmi3GetDirectionalDerivative: unknowns[1]",
            "(omega) is not the derivative of a continuous state",
            "<ModelStructure><ContinuousStateDerivative>",
        ],
    );
    refused(
        &[ders[0]],
        &[omega],
        &[1.0],
        1,
        &[
            "knowns[0]",
            "(omega) is neither a continuous state nor a Real input",
        ],
    );
    refused(
        &[ders[0]],
        &[0],
        &[1.0],
        1,
        &["knowns[0] = 0 (time) is neither a continuous state"],
    );
    refused(
        &[11001],
        &[xs[0]],
        &[1.0],
        1,
        &["unknowns[0] = 11001 (", "is neither a continuous state"],
    );
    refused(
        &[ders[0]],
        &[u32::MAX - 1],
        &[1.0],
        1,
        &["unknown value reference 4294967294 in fmi3GetDirectionalDerivative"],
    );
    refused(
        &[ders[0]],
        &[xs[0], xs[24]],
        &[1.0, f64::NAN],
        1,
        &["seed[1] = NaN", "(for phi)", "not finite"],
    );
    refused(
        &[ders[0]],
        &[xs[0]],
        &[1.0, 2.0],
        1,
        &["nSeed = 2, but the knowns have 1 elements; allowed: 1"],
    );
    refused(
        &[ders[0], ders[1]],
        &[xs[0]],
        &[1.0],
        1,
        &["nSensitivity = 1, but the unknowns have 2 elements; allowed: 2"],
    );
    // An array counts its elements: the recorder's 1024 values are 1024 knowns, none a state.
    refused(
        &[ders[0]],
        &[3001],
        &[1.0],
        1,
        &["nSeed = 1, but the knowns have 1024 elements"],
    );
    refused(
        &[ders[0]],
        &[3001],
        &[1.0; 1024],
        1,
        &["is neither a continuous state nor a Real input"],
    );
    // NULL with a count: refused before any read.
    let before = f.state_bytes();
    // SAFETY: NULL pointers with counts are checked before any access.
    let s = unsafe {
        fmi3GetDirectionalDerivative(
            f.c,
            null(),
            1,
            xs.as_ptr(),
            1,
            [1.0].as_ptr(),
            1,
            null_mut(),
            1,
        )
    };
    assert_eq!(s, ERROR);
    f.assert_logged(&["fmi3GetDirectionalDerivative: argument unknowns is NULL"]);
    assert_eq!(before, f.state_bytes());
    // Empty lists: a legal call that computes nothing.
    assert_eq!(f.directional(&[], &[], &[], 0), Ok(vec![]));

    // In the wrong state: illegal, named as such.
    let g = Fmu3::of(&GEAR_INFO, true);
    let before = g.state_bytes();
    assert_eq!(g.directional(&[ders[0]], &[xs[0]], &[1.0], 1), Err(ERROR));
    g.assert_logged(&["fmi3GetDirectionalDerivative is not allowed in state Instantiated"]);
    assert_eq!(before, g.state_bytes());
    // SAFETY: live instance.
    assert_eq!(unsafe { fmi3Terminate(f.c) }, OK);
    assert!(
        f.directional(&[ders[0]], &[xs[0]], &[1.0], 1).is_ok(),
        "Terminated reads"
    );
    // Co-Simulation does not provide it, nor Load (no continuous states).
    let cs = Fmu3::of(&GEAR_INFO, false);
    cs.initialize();
    assert_eq!(cs.directional(&[ders[0]], &[xs[0]], &[1.0], 1), Err(ERROR));
    cs.assert_logged(&[
        "fmi3GetDirectionalDerivative is not provided",
        "providesDirectionalDerivatives is false in Co-Simulation",
    ]);
    let load = me3(&LOAD_INFO, &[]);
    assert_eq!(
        load.directional(&[LoadVar::TL as u32], &[LoadVar::W as u32], &[1.0], 1),
        Err(ERROR)
    );
    load.assert_logged(&[
        "fmi3GetDirectionalDerivative is not provided",
        "providesDirectionalDerivatives is false for a model without continuous states",
    ]);
}

#[test]
fn load_in_fmi3_model_exchange_has_an_empty_state_vector_and_its_cosimulation_torque() {
    let me = me3(&LOAD_INFO, &[]);
    let cs = Fmu3::of(&LOAD_INFO, false);
    cs.initialize();
    let mut n = 7usize;
    // SAFETY: valid out-pointers; NULL arrays with counts of 0.
    unsafe {
        assert_eq!(fmi3GetNumberOfContinuousStates(me.c, &mut n), OK);
        assert_eq!(n, 0);
        assert_eq!(fmi3GetNumberOfEventIndicators(me.c, &mut n), OK);
        assert_eq!(n, 0);
        assert_eq!(fmi3GetContinuousStates(me.c, null_mut(), 0), OK);
        assert_eq!(fmi3GetContinuousStateDerivatives(me.c, null_mut(), 0), OK);
        assert_eq!(fmi3GetNominalsOfContinuousStates(me.c, null_mut(), 0), OK);
        assert_eq!(fmi3GetEventIndicators(me.c, null_mut(), 0), OK);
        assert_eq!(fmi3SetContinuousStates(me.c, null(), 0), OK);
        assert_eq!(
            fmi3GetContinuousStateDerivatives(me.c, [0.0].as_mut_ptr(), 1),
            ERROR
        );
    }
    me.assert_logged(&[
        "fmi3GetContinuousStateDerivatives: nContinuousStates = 1, but Load has 0 continuous states",
    ]);
    let tl = [LoadVar::TL as u32];
    let h = 1e-3;
    for (k, w) in [373.73, -12.5, 0.0, 2000.0].into_iter().enumerate() {
        let t = (k + 1) as f64 * h;
        // SAFETY: live instance.
        assert_eq!(unsafe { fmi3SetTime(me.c, t) }, OK);
        assert_eq!(me.set(&[LoadVar::W as u32], &[w]), OK);
        let mut e = [9u8; 2];
        // SAFETY: valid out-pointers.
        assert_eq!(
            unsafe { fmi3CompletedIntegratorStep(me.c, fmi3False, &mut e[0], &mut e[1]) },
            OK
        );
        assert_eq!(e, [0, 0]);
        assert_eq!(cs.set(&[LoadVar::W as u32], &[w]), OK);
        assert_eq!(cs.do_step(k as f64 * h, h).0, OK);
        assert_eq!(me.get(&tl, 1), cs.get(&tl, 1), "w = {w}");
        assert_eq!(me.get(&[0], 1), Ok(vec![t]), "time");
    }
    // A bad input: the message of Co-Simulation, nothing changed.
    let before = me.state_bytes();
    me.take_log();
    cs.take_log();
    assert_eq!(me.set(&[LoadVar::W as u32], &[1e200]), ERROR);
    assert_eq!(cs.set(&[LoadVar::W as u32], &[1e200]), ERROR);
    assert_eq!(me.take_log(), cs.take_log());
    assert_eq!(before, me.state_bytes());
}
