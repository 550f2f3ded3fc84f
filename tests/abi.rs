//! The FMI 2.0 Co-Simulation ABI, in-process: every export called directly, as an importer
//! would, with a logger that collects what the FMU reports.
//!
//! - legal call sequences of the state machine, FMU-state get/set/serialize round trips
//!   that continue bit-identically;
//! - every state-dependent function in every reachable state, against the standard's state
//!   machine (`tests/oracle`, FMI 2.0 §4.2.4: allowed calls, the state that follows, which
//!   variables may be set), and the crate's own mask `Function::allowed()` against it;
//! - every bad input (NULL pointers, unknown value references, wrong types, values out of
//!   range or not finite, bad steps, corrupted states): the call fails, the log names the
//!   problem, and a snapshot of the instance (state, time, every variable, the complete
//!   serialized state) is bit-identical before and after;
//! - instances in parallel threads give the numbers of the same runs one after another;
//! - status functions, unsupported functions, instantiation failures, logging.
//!
//! The test logger relies on the calling convention of variadic calls; see
//! `abi_support::logger` for the targets where that is sound.
#![cfg(any(
    target_arch = "x86_64",
    all(target_arch = "aarch64", not(target_vendor = "apple"))
))]

mod abi_support;
mod oracle;

use abi_support::*;
use combining_gear::fmi2::types::*;
use combining_gear::fmi2::*;
use combining_gear::gear::{GearVar, GEAR_INFO, GEAR_VARIABLES};
use combining_gear::instance::{Function, State};
use combining_gear::variables::VarType;
use std::ffi::{c_void, CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::{Barrier, Mutex};
use GearVar as V;

// ---------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------

/// Runs `call` on `f` and checks that it was rejected: the status, a log message containing
/// every part of `parts` (logged under logStatusError with that status, through "%s"), and
/// an instance bit-identical to the one before the call.
#[track_caller]
fn assert_rejected(
    f: &Fmu,
    status: fmi2Status,
    parts: &[&str],
    call: impl FnOnce(&Fmu) -> fmi2Status,
) -> Vec<LogEntry> {
    let before = f.snapshot();
    f.take_log();
    let got = call(f);
    let log = f.take_log();
    assert_eq!(
        got, status,
        "expected {status:?} for {parts:?}; log: {log:#?}"
    );
    let entry = log
        .iter()
        .find(|e| parts.iter().all(|p| e.message.contains(p)))
        .unwrap_or_else(|| panic!("no log message contains all of {parts:?}; log: {log:#?}"));
    assert_eq!(entry.status, status as i32, "{entry:?}");
    assert_eq!(entry.category, "logStatusError", "{entry:?}");
    assert_eq!(entry.format, "%s", "{entry:?}");
    let after = f.snapshot();
    assert_eq!(
        before, after,
        "the rejected call ({parts:?}) changed the instance"
    );
    log
}

/// The value reference list of one variable.
fn vr1(v: GearVar) -> [u32; 1] {
    [v as u32]
}

/// Output bits after each of `n` steps of `h`.
fn trace(f: &Fmu, n: usize, h: f64) -> Vec<Vec<u64>> {
    (0..n)
        .map(|_| {
            assert_eq!(f.step(h), OK, "{:#?}", f.log());
            f.outputs()
        })
        .collect()
}

/// Leads an instance from whatever state it is in to a run of `n` steps and returns the
/// outputs (Terminated: the outputs only).
/// A new instance initialized with [`set_study_parameters`], in StepComplete at t = 0.
fn study(name: &str, omega: f64) -> Fmu {
    let f = Fmu::new(name);
    f.to_init(None);
    set_study_parameters(&f, omega);
    assert_eq!(f.exit_init(), OK);
    f
}

fn continue_run(f: &Fmu, n: usize) -> Vec<Vec<u64>> {
    match f.state() {
        State::Instantiated => {
            f.initialize();
            trace(f, n, PERIOD)
        }
        State::InitializationMode => {
            assert_eq!(f.exit_init(), OK);
            trace(f, n, PERIOD)
        }
        State::StepComplete => trace(f, n, PERIOD),
        State::Terminated => vec![f.outputs()],
        State::Error => {
            assert_eq!(f.reset(), OK);
            f.initialize();
            trace(f, n, PERIOD)
        }
        s => panic!("unexpected state {s}"),
    }
}

/// A non-default parameter set with the Lyapunov estimate on, so that every part of the
/// state (reference and perturbation) matters for continuation. In initialization mode.
fn set_study_parameters(f: &Fmu, omega: f64) {
    assert_eq!(f.set(V::Omega, omega), OK);
    assert_eq!(f.set(V::Xi, 0.02), OK);
    assert_eq!(f.set(V::Psi2, 0.7), OK);
    assert_eq!(f.set_int(V::Lyapunov, 1), OK);
}

// ---------------------------------------------------------------------------------------
// Inquiry and instantiation
// ---------------------------------------------------------------------------------------

#[test]
fn types_platform_is_default_and_version_is_2_0() {
    // SAFETY: both return pointers to static NUL-terminated strings.
    let (platform, version) = unsafe {
        (
            CStr::from_ptr(fmi2GetTypesPlatform()),
            CStr::from_ptr(fmi2GetVersion()),
        )
    };
    assert_eq!(platform.to_str().unwrap(), "default");
    assert_eq!(version.to_str().unwrap(), "2.0");
}

/// Instantiation that must fail: NULL is returned and the reason is logged.
#[track_caller]
fn assert_instantiation_fails(args: &InstantiateArgs, parts: &[&str]) {
    let (c, log) = instantiate_raw(args);
    assert!(c.is_null(), "fmi2Instantiate should have returned NULL");
    let entries = log.entries();
    let entry = entries
        .iter()
        .find(|e| parts.iter().all(|p| e.message.contains(p)))
        .unwrap_or_else(|| panic!("no message contains all of {parts:?}: {entries:#?}"));
    assert_eq!(entry.category, "logStatusError");
    assert_eq!(entry.status, ERROR as i32);
    assert_eq!(entry.format, "%s");
}

#[test]
fn instantiate_rejects_wrong_guid_model_exchange_and_bad_names() {
    let good = InstantiateArgs::new("gear", false);

    let mut wrong_guid = good.clone();
    wrong_guid.guid = Some(CString::new("{00000000-0000-0000-0000-000000000000}").unwrap());
    assert_instantiation_fails(
        &wrong_guid,
        &[
            "fmuGUID",
            "{00000000-0000-0000-0000-000000000000}",
            "does not match",
            &GEAR_INFO.guid(),
        ],
    );

    let mut null_guid = good.clone();
    null_guid.guid = None;
    assert_instantiation_fails(&null_guid, &["fmuGUID", "NULL"]);

    // fmi2ModelExchange is an interface of this FMU (tests/me_abi.rs).
    let mut me = good.clone();
    me.fmu_type = fmi2ModelExchange;
    let (c, _log) = instantiate_raw(&me);
    assert!(!c.is_null());
    // SAFETY: a live instance, freed once.
    unsafe { fmi2FreeInstance(c) };

    let mut unknown_type = good.clone();
    unknown_type.fmu_type = 7;
    assert!(instantiate_raw(&unknown_type).0.is_null());

    let mut null_name = good.clone();
    null_name.name = None;
    assert_instantiation_fails(&null_name, &["instanceName", "NULL"]);

    let mut empty_name = good.clone();
    empty_name.name = Some(CString::new("").unwrap());
    assert_instantiation_fails(&empty_name, &["instanceName", "empty"]);

    // Without callback functions nothing can be logged, but the result is still NULL.
    // SAFETY: valid strings; NULL functions is checked by the FMU.
    let c = unsafe {
        fmi2Instantiate(
            c"gear".as_ptr(),
            fmi2CoSimulation,
            guid().as_ptr(),
            null(),
            null(),
            fmi2False,
            fmi2False,
        )
    };
    assert!(c.is_null());

    // The good arguments do work, and the resource location may be NULL.
    let f = Fmu::with_args(&good);
    assert_eq!(f.state(), State::Instantiated);
    assert!(f.log().is_empty(), "{:?}", f.log());
}

#[test]
fn instances_are_independent() {
    let a = Fmu::new("a");
    let b = Fmu::new("b");
    a.to_init(None);
    assert_eq!(a.set(V::Omega, 1.2), OK);
    b.to_init(None);
    assert_eq!(b.real(V::Omega), 1.0);
    assert_eq!(a.real(V::Omega), 1.2);
}

// ---------------------------------------------------------------------------------------
// Legal sequences
// ---------------------------------------------------------------------------------------

#[test]
fn full_life_cycle_with_reset_and_second_run() {
    let f = Fmu::new("life");
    // Parameters may be set in Instantiated already.
    assert_eq!(f.set(V::Omega, 1.1), OK);
    assert_eq!(f.setup(0.0, Some(100.0 * PERIOD)), OK);
    assert_eq!(f.enter_init(), OK);
    assert_eq!(f.state(), State::InitializationMode);
    // Set parameters in initialization mode and read them (and what depends on them) back.
    assert_eq!(f.set_int(V::StepsPerPeriod, 64), OK);
    assert_eq!(f.set_real(&[V::Mk as u32, V::B as u32], &[0.1, 0.05]), OK);
    assert_eq!(f.set(V::Delta13, 0.25), OK);
    assert_eq!(f.set_boolean(&[V::LocateContacts as u32], &[fmi2False]), OK);
    assert_eq!(f.real(V::Omega), 1.1);
    assert_eq!(f.real(V::Mk), 0.1);
    assert_eq!(f.integer(V::StepsPerPeriod), 64);
    assert_eq!(
        f.get_boolean(&[V::LocateContacts as u32]).unwrap(),
        [fmi2False]
    );
    assert_eq!(
        f.real(V::Delta13),
        0.25,
        "a start value set is read back in init mode"
    );
    let omega_n = f.real(V::OmegaN);
    let mesh_period = f.real(V::MeshPeriod);
    assert!(omega_n > 0.0);
    assert_eq!(mesh_period, std::f64::consts::TAU / (1.1 * omega_n));
    assert_eq!(f.exit_init(), OK);
    assert_eq!(f.state(), State::StepComplete);
    assert_eq!(
        f.real(V::Delta13),
        0.25,
        "the start value is the initial state"
    );

    // A doStep loop: time advances exactly by the steps, outputs are finite.
    let h = mesh_period;
    let mut t = 0.0;
    for _ in 0..20 {
        assert_eq!(f.do_step(t, h), OK);
        t += h;
        assert_eq!(f.time(), t);
        assert!(f
            .get_real(&vrs_of(VarType::Real))
            .unwrap()
            .iter()
            .all(|x| x.is_finite()));
    }
    // Variable communication step sizes, including ones smaller than a substep.
    for h in [0.3 * PERIOD, 1e-3 * PERIOD, 2.5 * PERIOD] {
        assert_eq!(f.step(h), OK);
    }
    assert_eq!(f.terminate(), OK);
    assert_eq!(f.state(), State::Terminated);
    // Outputs stay readable after termination.
    assert!(f.real(V::W3).is_finite());

    // Reset: back to Instantiated with the start values.
    assert_eq!(f.reset(), OK);
    assert_eq!(f.state(), State::Instantiated);
    assert_eq!(f.time(), 0.0);
    f.to_init(None);
    for v in GEAR_VARIABLES.iter().filter(|v| v.ty == VarType::Real) {
        if let combining_gear::variables::Start::Real(start) = v.start {
            assert_eq!(
                f.get_real(&[v.vr]).unwrap()[0],
                start,
                "{} after reset",
                v.name
            );
        }
    }
    assert_eq!(f.integer(V::StepsPerPeriod), 128);
    assert_eq!(f.exit_init(), OK);

    // The second run of the reset instance equals the run of a fresh one, bit for bit.
    let fresh = Fmu::new("fresh");
    fresh.initialize();
    assert_eq!(trace(&f, 10, PERIOD), trace(&fresh, 10, PERIOD));
}

#[test]
fn start_time_other_than_zero_and_last_successful_time() {
    let f = Fmu::new("t0");
    assert_eq!(f.setup(1.5, Some(2.0)), OK);
    assert_eq!(f.enter_init(), OK);
    assert_eq!(f.exit_init(), OK);
    assert_eq!(f.time(), 1.5);
    let mut t = 1.5;
    for _ in 0..5 {
        assert_eq!(f.do_step(t, PERIOD), OK);
        t += PERIOD;
        let mut last = f64::NAN;
        // SAFETY: valid out-pointer.
        let s = unsafe { fmi2GetRealStatus(f.c(), 2, &mut last) };
        assert_eq!(s, OK);
        assert_eq!(
            last, t,
            "fmi2LastSuccessfulTime is the end of the last step"
        );
    }
}

#[test]
fn tunable_parameters_change_between_steps_without_touching_the_state() {
    let f = Fmu::new("tune");
    f.initialize();
    f.steps(5, PERIOD);
    let tunable = [
        (V::Omega, 1.15),
        (V::En, 0.2),
        (V::B, 0.05),
        (V::Xi, 0.03),
        (V::Mk, 0.1),
        (V::XiB, 0.02),
        (V::Psi1, 0.1),
        (V::Psi2, 0.2),
        (V::T1, 420.0),
        (V::TL, 2400.0),
    ];
    // The integrated states (and so the mesh phase) do not jump when a tunable changes.
    let states = [
        V::Delta13,
        V::Delta13Rate,
        V::Delta23,
        V::Delta23Rate,
        V::Theta3,
        V::Phase,
        V::W3,
    ];
    let states: Vec<u32> = states.iter().map(|&v| v as u32).collect();
    for (v, x) in tunable {
        let before = f.get_real(&states).unwrap();
        assert_eq!(f.set(v, x), OK, "{v:?}: {:#?}", f.log());
        assert_eq!(f.real(v), x);
        let after = f.get_real(&states).unwrap();
        assert_eq!(
            before.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            after.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            "setting {v:?} moved the state"
        );
        assert_eq!(f.step(PERIOD), OK);
    }
    // mesh_period follows omega.
    assert_eq!(
        f.real(V::MeshPeriod),
        std::f64::consts::TAU / (1.15 * f.real(V::OmegaN))
    );
}

#[test]
fn fmu_state_from_every_state_restores_into_a_fresh_instance_and_continues_identically() {
    for state in REACHABLE {
        let a = Fmu::in_state("a", state);
        let s = a.get_state();
        let b = Fmu::new("b");
        assert_eq!(b.set_state(s), OK, "{state}: {:#?}", b.log());
        a.free_state(s);
        assert_eq!(b.state(), state);
        assert_eq!(a.snapshot(), b.snapshot(), "restored {state} differs");
        assert_eq!(
            continue_run(&a, 15),
            continue_run(&b, 15),
            "continuation from {state}"
        );
    }
}

#[test]
fn fmu_state_restores_into_a_terminated_instance_and_continues_identically() {
    let a = study("a", 1.05);
    a.steps(12, PERIOD);
    let s = a.get_state();

    let c = Fmu::in_state("c", State::Terminated);
    assert_eq!(c.set_state(s), OK, "{:#?}", c.log());
    assert_eq!(c.state(), State::StepComplete);
    assert_eq!(a.snapshot(), c.snapshot());
    assert_eq!(trace(&a, 30, PERIOD), trace(&c, 30, PERIOD));

    // Also into an instance in the Error state (FMI 2.0 §2.1.3: SetFMUstate leads on).
    let e = Fmu::in_state("e", State::Error);
    assert_eq!(e.set_state(s), OK);
    assert_eq!(e.state(), State::StepComplete);
    let a2 = Fmu::new("a2");
    assert_eq!(a2.set_state(s), OK);
    assert_eq!(trace(&a2, 10, PERIOD), trace(&e, 10, PERIOD));
    a.free_state(s);
}

#[test]
fn fmu_state_rolls_back_the_same_instance() {
    let f = study("roll", 0.95);
    f.steps(8, PERIOD);
    let s = f.get_state();
    let first = trace(&f, 25, PERIOD);
    assert_eq!(f.set_state(s), OK);
    let second = trace(&f, 25, PERIOD);
    assert_eq!(first, second);
    f.free_state(s);
}

// ---------------------------------------------------------------------------------------
// The state machine: every state-dependent function in every reachable state
// ---------------------------------------------------------------------------------------

/// Every state-dependent export except fmi2FreeInstance (which every test calls, in every
/// state, when an `Fmu` is dropped).
fn calls() -> Vec<Call> {
    use Function::*;
    let c = Call::new;
    // SAFETY (all closures): the component is live; every pointer passed is NULL with a
    // count of 0, or valid for the count given; state handles come from this library.
    vec![
        c(
            SetDebugLogging,
            |f| f.set_debug_logging(true, &["logEvents"]),
            OK,
        ),
        c(SetupExperiment, |f| f.setup(0.0, Some(1.0)), OK),
        c(EnterInitializationMode, |f| f.enter_init(), OK),
        c(ExitInitializationMode, |f| f.exit_init(), OK),
        c(Terminate, |f| f.terminate(), OK),
        c(Reset, |f| f.reset(), OK),
        c(
            GetReal,
            |f| f.get_real(&vrs_of(VarType::Real)).err().unwrap_or(OK),
            OK,
        ),
        c(
            GetInteger,
            |f| f.get_integer(&vrs_of(VarType::Integer)).err().unwrap_or(OK),
            OK,
        ),
        c(
            GetBoolean,
            |f| f.get_boolean(&vrs_of(VarType::Boolean)).err().unwrap_or(OK),
            OK,
        ),
        c(
            GetString,
            |f| unsafe { fmi2GetString(f.c(), null(), 0, null_mut()) },
            OK,
        ),
        c(SetReal, |f| f.set(V::T1, 400.0), OK),
        c(SetInteger, |f| f.set_integer(&[], &[]), OK),
        c(SetBoolean, |f| f.set_boolean(&[], &[]), OK),
        c(
            SetString,
            |f| unsafe { fmi2SetString(f.c(), null(), 0, null()) },
            OK,
        ),
        c(
            GetFMUstate,
            |f| {
                let mut s = null_mut();
                let status = unsafe { fmi2GetFMUstate(f.c(), &mut s) };
                if !s.is_null() {
                    f.free_state(s);
                }
                status
            },
            OK,
        ),
        c(
            SetFMUstate,
            |f| {
                let s = f.get_state();
                let status = f.set_state(s);
                f.free_state(s);
                status
            },
            OK,
        ),
        c(
            FreeFMUstate,
            |f| {
                let mut s = f.get_state();
                unsafe { fmi2FreeFMUstate(f.c(), &mut s) }
            },
            OK,
        ),
        c(
            SerializedFMUstateSize,
            |f| {
                let s = f.get_state();
                let mut n = 0;
                let status = unsafe { fmi2SerializedFMUstateSize(f.c(), s, &mut n) };
                f.free_state(s);
                status
            },
            OK,
        ),
        c(
            SerializeFMUstate,
            |f| {
                let s = f.get_state();
                let mut buf = vec![0u8; 1 << 16];
                let status =
                    unsafe { fmi2SerializeFMUstate(f.c(), s, buf.as_mut_ptr().cast(), buf.len()) };
                f.free_state(s);
                status
            },
            OK,
        ),
        c(
            DeSerializeFMUstate,
            |f| {
                let bytes = f.state_bytes();
                match f.deserialize(&bytes) {
                    Ok(s) => {
                        f.free_state(s);
                        OK
                    }
                    Err(status) => status,
                }
            },
            OK,
        ),
        c(
            GetDirectionalDerivative,
            |f| unsafe {
                fmi2GetDirectionalDerivative(f.c(), null(), 0, null(), 0, null(), null_mut())
            },
            ERROR,
        ),
        c(
            SetRealInputDerivatives,
            |f| unsafe { fmi2SetRealInputDerivatives(f.c(), null(), 0, null(), null()) },
            ERROR,
        ),
        c(
            GetRealOutputDerivatives,
            |f| unsafe { fmi2GetRealOutputDerivatives(f.c(), null(), 0, null(), null_mut()) },
            ERROR,
        ),
        c(DoStep, |f| f.step(PERIOD), OK),
        c(CancelStep, |f| unsafe { fmi2CancelStep(f.c()) }, OK),
        c(
            GetStatus,
            |f| {
                let mut v = fmi2Status::fmi2Fatal;
                unsafe { fmi2GetStatus(f.c(), 0, &mut v) }
            },
            DISCARD,
        ),
        c(
            GetRealStatus,
            |f| {
                let mut v = 0.0;
                unsafe { fmi2GetRealStatus(f.c(), 2, &mut v) }
            },
            OK,
        ),
        c(
            GetIntegerStatus,
            |f| {
                let mut v = 0;
                unsafe { fmi2GetIntegerStatus(f.c(), 0, &mut v) }
            },
            DISCARD,
        ),
        c(
            GetBooleanStatus,
            |f| {
                let mut v = 0;
                unsafe { fmi2GetBooleanStatus(f.c(), 3, &mut v) }
            },
            OK,
        ),
        c(
            GetStringStatus,
            |f| {
                let mut v: fmi2String = null();
                unsafe { fmi2GetStringStatus(f.c(), 1, &mut v) }
            },
            DISCARD,
        ),
    ]
}

#[test]
fn allowed_states_follow_the_standard() {
    let mut checked = 0;
    for call in calls() {
        for s in REACHABLE {
            assert_eq!(
                allowed(call.function, s),
                oracle::allowed(standard_function(call.function), standard_state(s)),
                "{} in {s}",
                call.function.name()
            );
            checked += 1;
        }
    }
    for s in REACHABLE {
        assert!(allowed(Function::FreeInstance, s));
    }
    assert_eq!(checked, 30 * 5);
}

#[test]
fn every_call_in_every_reachable_state() {
    let calls = calls();
    assert_eq!(
        calls.len(),
        30,
        "all state-dependent exports but fmi2FreeInstance"
    );
    for state in REACHABLE {
        for call in &calls {
            let name = call.function.name();
            let f = Fmu::in_state("sm", state);
            if oracle::allowed(standard_function(call.function), standard_state(state)) {
                f.take_log();
                let status = (call.call)(&f);
                assert_eq!(
                    status,
                    call.when_allowed,
                    "{name} in {state}: {:#?}",
                    f.log()
                );
                assert!(
                    !f.logged(&["Illegal call sequence"]),
                    "{name} in {state}: {:#?}",
                    f.log()
                );
            } else {
                let expected =
                    format!("Illegal call sequence: {name} is not allowed in state {state}");
                assert_rejected(&f, ERROR, &[&expected], |f| (call.call)(f));
                assert_eq!(f.state(), state);
            }
        }
    }
}

/// Every legal call that succeeds moves the instance to the state the standard's state
/// machine names (the oracle's edges); an allowed call this FMU refuses (the functions it
/// does not provide) leaves the state as it was.
#[test]
fn legal_calls_lead_to_the_state_the_standard_names() {
    let mut checked = 0;
    for state in REACHABLE {
        let from = standard_state(state);
        for call in calls() {
            let function = standard_function(call.function);
            if !oracle::allowed(function, from) {
                continue;
            }
            let f = Fmu::in_state("next", state);
            let status = (call.call)(&f);
            let name = function.name();
            match oracle::Status::from_code(status as i32) {
                Some(s @ (oracle::Status::Ok | oracle::Status::Discard)) => {
                    let want = match oracle::after(function, from, s) {
                        oracle::Next::To(next) => next,
                        // The state restored was saved from this instance in this state.
                        oracle::Next::Restored => from,
                    };
                    assert_eq!(standard_state(f.state()), want, "{name} in {state}");
                    checked += 1;
                }
                _ => assert_eq!(f.state(), state, "{name} in {state}: {status:?}"),
            }
        }
    }
    assert!(checked >= 60, "{checked} transitions checked");
}

/// `fmi2Set*` of every variable of both models in every state that allows setting: accepted
/// exactly when the standard's rule for its causality, variability and `initial` says so
/// (the value is the start value, or for variables without one a plain number).
#[test]
fn settable_variables_follow_the_standard() {
    use combining_gear::variables::{Start, Variable};
    type Model = (&'static str, fn(&str) -> Fmu, &'static [Variable]);
    let models: [Model; 2] = [
        ("CombiningGear", Fmu::new, GEAR_VARIABLES),
        (
            "SpurGearPair",
            Fmu::spur,
            combining_gear::spur::SPUR_INFO.variables,
        ),
    ];
    let mut accepted = 0;
    let mut refused = 0;
    for (model, make, variables) in models {
        for state in [
            State::Instantiated,
            State::InitializationMode,
            State::StepComplete,
        ] {
            let f = make("settable");
            f.reach(state);
            for v in variables {
                let want = oracle::settable(standard_attributes(v), standard_state(state));
                let status = match (v.ty, v.start) {
                    (VarType::Real, Start::Real(x)) => f.set_real(&[v.vr], &[x]),
                    (VarType::Real, _) => f.set_real(&[v.vr], &[1.0]),
                    (VarType::Integer, Start::Integer(x)) => f.set_integer(&[v.vr], &[x]),
                    (VarType::Integer, _) => f.set_integer(&[v.vr], &[1]),
                    (VarType::Boolean, Start::Boolean(b)) => {
                        f.set_boolean(&[v.vr], &[if b { fmi2True } else { fmi2False }])
                    }
                    (VarType::Boolean, _) => f.set_boolean(&[v.vr], &[fmi2False]),
                };
                assert_eq!(
                    status == OK,
                    want,
                    "{model}: {} in {state} ({:?}): {status:?} {:#?}",
                    v.name,
                    standard_attributes(v),
                    f.take_log()
                );
                if want {
                    accepted += 1;
                } else {
                    refused += 1;
                }
            }
        }
    }
    assert!(
        accepted > 0 && refused > 0,
        "{accepted} accepted, {refused} refused"
    );
}

#[test]
fn free_instance_in_every_state() {
    for state in REACHABLE {
        let args = InstantiateArgs::new("free", true);
        let f = Fmu::with_args(&args);
        f.reach(state);
        f.take_log();
        let log = f.free();
        assert!(
            log.iter()
                .any(|e| e.category == "logAll" && e.message == "fmi2FreeInstance"),
            "{state}: {log:#?}"
        );
    }
    // SAFETY: NULL is a no-op.
    unsafe { fmi2FreeInstance(null_mut()) };
}

// ---------------------------------------------------------------------------------------
// Bad input: each fails, says why, and changes nothing
// ---------------------------------------------------------------------------------------

#[test]
fn unknown_value_references_in_get_and_set() {
    for state in [State::InitializationMode, State::StepComplete] {
        let f = Fmu::in_state("vr", state);
        for bad in [0u32, 39, 999, u32::MAX] {
            let text = format!("unknown value reference {bad}");
            assert_rejected(&f, ERROR, &[&text, "fmi2GetReal"], |f| {
                f.get_real(&[V::Omega as u32, bad]).err().unwrap_or(OK)
            });
            assert_rejected(&f, ERROR, &[&text, "fmi2GetInteger"], |f| {
                f.get_integer(&[bad]).err().unwrap_or(OK)
            });
            assert_rejected(&f, ERROR, &[&text, "fmi2GetBoolean"], |f| {
                f.get_boolean(&[bad]).err().unwrap_or(OK)
            });
            assert_rejected(&f, ERROR, &[&text, "fmi2SetReal"], |f| {
                f.set_real(&[bad], &[1.0])
            });
            assert_rejected(&f, ERROR, &[&text, "fmi2SetInteger"], |f| {
                f.set_integer(&[bad], &[1])
            });
            assert_rejected(&f, ERROR, &[&text, "fmi2SetBoolean"], |f| {
                f.set_boolean(&[bad], &[fmi2True])
            });
            assert_rejected(&f, ERROR, &[&text, "fmi2GetString"], |f| {
                let mut out: [fmi2String; 1] = [null()];
                // SAFETY: one reference, one writable slot.
                unsafe { fmi2GetString(f.c(), [bad].as_ptr(), 1, out.as_mut_ptr()) }
            });
        }
    }
}

#[test]
fn a_failed_get_writes_no_output() {
    let f = Fmu::in_state("get", State::StepComplete);
    let vrs = [V::Omega as u32, V::W3 as u32, 999];
    let mut out = [-1.25f64; 3];
    // SAFETY: three references, three writable slots.
    let s = unsafe { fmi2GetReal(f.c(), vrs.as_ptr(), 3, out.as_mut_ptr()) };
    assert_eq!(s, ERROR);
    assert_eq!(out, [-1.25; 3], "outputs are written only on success");
}

#[test]
fn wrong_variable_types() {
    let f = Fmu::in_state("ty", State::InitializationMode);
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetInteger", "m1", "Real", "Integer"],
        |f| f.get_integer(&vr1(V::M1)).err().unwrap_or(OK),
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetBoolean", "omega", "Real", "Boolean"],
        |f| f.get_boolean(&vr1(V::Omega)).err().unwrap_or(OK),
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetReal", "contact13", "Integer", "Real"],
        |f| f.get_real(&vr1(V::Contact13)).err().unwrap_or(OK),
    );
    assert_rejected(&f, ERROR, &["fmi2SetReal", "z1", "Integer", "Real"], |f| {
        f.set_real(&vr1(V::Z1), &[23.0])
    });
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetInteger", "adaptive", "Boolean", "Integer"],
        |f| f.set_integer(&vr1(V::Adaptive), &[1]),
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetBoolean", "steps_per_period", "Integer", "Boolean"],
        |f| f.set_boolean(&vr1(V::StepsPerPeriod), &[fmi2True]),
    );
}

#[test]
fn string_access_to_a_real_names_the_string_type() {
    // The FMU has no String variables: fmi2GetString/fmi2SetString on a Real variable is
    // a wrong-type error, and the message must say which type was asked for.
    let f = Fmu::in_state("str", State::InitializationMode);
    let mut log = assert_rejected(&f, ERROR, &["fmi2GetString", "m1", "Real"], |f| {
        let mut out: [fmi2String; 1] = [null()];
        // SAFETY: one reference, one writable slot.
        unsafe { fmi2GetString(f.c(), vr1(V::M1).as_ptr(), 1, out.as_mut_ptr()) }
    });
    log.extend(assert_rejected(
        &f,
        ERROR,
        &["fmi2SetString", "omega", "Real"],
        |f| {
            let values = [c"1".as_ptr()];
            // SAFETY: one reference, one string.
            unsafe { fmi2SetString(f.c(), vr1(V::Omega).as_ptr(), 1, values.as_ptr()) }
        },
    ));
    for e in &log {
        assert!(
            !e.message.contains("is Real, not Real") && e.message.contains("String"),
            "the message must name the String type asked for: {:?}",
            e.message
        );
    }
}

#[test]
fn non_finite_values_are_rejected() {
    let vars = [
        V::Omega,
        V::TL,
        V::T1,
        V::Delta13,
        V::B,
        V::Mn,
        V::Psi1,
        V::Tolerance,
    ];
    for state in [State::Instantiated, State::InitializationMode] {
        let f = Fmu::in_state("nan", state);
        for v in vars {
            for (x, shown) in [
                (f64::NAN, "NaN"),
                (f64::INFINITY, "inf"),
                (f64::NEG_INFINITY, "-inf"),
            ] {
                let name = GEAR_VARIABLES
                    .iter()
                    .find(|d| d.vr == v as u32)
                    .unwrap()
                    .name;
                let text = format!("{name} = {shown} is out of range");
                assert_rejected(&f, ERROR, &[&text, "allowed"], |f| f.set(v, x));
            }
        }
    }
    // Inputs and tunables between steps, too.
    let f = Fmu::in_state("nan", State::StepComplete);
    for v in [V::TL, V::T2, V::Omega, V::En] {
        assert_rejected(&f, ERROR, &["NaN", "out of range"], |f| f.set(v, f64::NAN));
        assert_rejected(&f, ERROR, &["inf", "out of range"], |f| {
            f.set(v, f64::INFINITY)
        });
    }
}

/// Out-of-range Real values: variable, value, the allowed range as logged.
const BAD_REALS: &[(GearVar, f64, &str)] = &[
    (V::M1, 0.0, "(0, inf)"),
    (V::M1, -2.6, "(0, inf)"),
    (V::M3, -1e-9, "(0, inf)"),
    (V::J3, 0.0, "(0, inf)"),
    (V::J1, -0.018, "(0, inf)"),
    (V::Kb1, 0.0, "(0, inf)"),
    (V::Km1, 0.0, "(0, inf)"),
    (V::Km2, -1.0, "(0, inf)"),
    (V::Mn, 0.0, "(0, inf)"),
    (V::Bc, 0.0, "(0, inf)"),
    (V::B, -0.001, "[0, inf)"),
    (V::Mk, 1.0, "[0, 1)"),
    (V::Mk, -0.01, "[0, 1)"),
    (V::Xi, -0.01, "[0, inf)"),
    (V::XiB, -1.0, "[0, inf)"),
    (V::En, -0.3, "[0, inf)"),
    (V::Omega, 0.0, "(0, 1000]"),
    (V::Omega, -1.0, "(0, 1000]"),
    (V::Omega, 1000.5, "(0, 1000]"),
    (V::LyapunovD0, 0.0, "(0, 0.1]"),
];

/// Out-of-range Integer values.
const BAD_INTEGERS: &[(GearVar, i32, &str)] = &[
    (V::StepsPerPeriod, 3, "[4, 1000000]"),
    (V::StepsPerPeriod, -128, "[4, 1000000]"),
    (V::Z1, 0, "[1, 100000]"),
    (V::Z3, -67, "[1, 100000]"),
    (V::Lyapunov, 4, "[0, 3]"),
    (V::Lyapunov, -1, "[0, 3]"),
    (V::Excitation, 0, "[1, 2]"),
    (V::Excitation, 3, "[1, 2]"),
];

fn name_of(v: GearVar) -> &'static str {
    GEAR_VARIABLES
        .iter()
        .find(|d| d.vr == v as u32)
        .unwrap()
        .name
}

#[test]
fn out_of_range_values_are_rejected_with_the_allowed_range() {
    for state in [State::Instantiated, State::InitializationMode] {
        let f = Fmu::in_state("range", state);
        for &(v, x, range) in BAD_REALS {
            let text = format!("{} = {x} is out of range: allowed {range}", name_of(v));
            assert_rejected(&f, ERROR, &[&text], |f| f.set(v, x));
        }
        for &(v, x, range) in BAD_INTEGERS {
            let text = format!("{} = {x} is out of range: allowed {range}", name_of(v));
            assert_rejected(&f, ERROR, &[&text], |f| f.set_int(v, x));
        }
    }
    // Tunable parameters keep their ranges between steps.
    let f = Fmu::in_state("range", State::StepComplete);
    for &(v, x, range) in BAD_REALS {
        let tunable = GEAR_VARIABLES.iter().any(|d| {
            d.vr == v as u32 && d.variability == combining_gear::variables::Variability::Tunable
        });
        if tunable {
            let text = format!("{} = {x} is out of range: allowed {range}", name_of(v));
            assert_rejected(&f, ERROR, &[&text], |f| f.set(v, x));
        }
    }
}

#[test]
fn the_edges_of_the_ranges_are_accepted() {
    let f = Fmu::in_state("edge", State::InitializationMode);
    for (v, x) in [
        (V::B, 0.0),
        (V::Mk, 0.0),
        (V::Mk, 0.999),
        (V::Xi, 0.0),
        (V::XiB, 0.0),
        (V::Omega, 1000.0),
    ] {
        assert_eq!(f.set(v, x), OK, "{v:?} = {x}");
    }
    for (v, x) in [
        (V::StepsPerPeriod, 4),
        (V::Lyapunov, 0),
        (V::Lyapunov, 2),
        (V::Excitation, 2),
        (V::Z1, 1),
    ] {
        assert_eq!(f.set_int(v, x), OK, "{v:?} = {x}");
    }
}

#[test]
fn multi_value_set_is_all_or_nothing() {
    let f = Fmu::in_state("atomic", State::InitializationMode);
    let text = "m1 = -1 is out of range";
    assert_rejected(&f, ERROR, &[text], |f| {
        f.set_real(&[V::Xi as u32, V::M1 as u32], &[0.02, -1.0])
    });
    assert_eq!(f.real(V::Xi), 0.01, "the valid first value was not set");
    assert_rejected(&f, ERROR, &["unknown value reference 999"], |f| {
        f.set_real(&[V::Omega as u32, V::En as u32, 999], &[1.1, 0.2, 0.0])
    });
    assert_rejected(&f, ERROR, &["z1", "Integer"], |f| {
        f.set_real(&[V::Omega as u32, V::Z1 as u32], &[1.1, 23.0])
    });
    assert_rejected(&f, ERROR, &["lyapunov = 4"], |f| {
        f.set_integer(&[V::StepsPerPeriod as u32, V::Lyapunov as u32], &[64, 4])
    });
    assert_eq!(f.integer(V::StepsPerPeriod), 128);

    let g = Fmu::in_state("atomic", State::StepComplete);
    assert_rejected(&g, ERROR, &["m1 cannot be set"], |f| {
        f.set_real(&[V::Omega as u32, V::M1 as u32], &[1.1, 2.6])
    });
    assert_eq!(g.real(V::Omega), 1.0);
}

#[test]
fn fixed_parameters_cannot_be_set_after_initialization() {
    let f = Fmu::in_state("fixed", State::StepComplete);
    assert_rejected(
        &f,
        ERROR,
        &["m1 cannot be set in state StepComplete", "fixed parameter"],
        |f| f.set(V::M1, 3.0),
    );
    assert_rejected(
        &f,
        ERROR,
        &["z1 cannot be set in state StepComplete", "fixed parameter"],
        |f| f.set_int(V::Z1, 25),
    );
    assert_rejected(
        &f,
        ERROR,
        &[
            "steps_per_period cannot be set in state StepComplete",
            "fixed parameter",
        ],
        |f| f.set_int(V::StepsPerPeriod, 64),
    );
    assert_rejected(
        &f,
        ERROR,
        &["adaptive cannot be set", "fixed parameter"],
        |f| f.set_boolean(&vr1(V::Adaptive), &[fmi2True]),
    );
    // Even to the value it already has.
    assert_rejected(&f, ERROR, &["kb1 cannot be set", "fixed parameter"], |f| {
        f.set(V::Kb1, 2.08e8)
    });
}

#[test]
fn calculated_variables_cannot_be_set() {
    for state in [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
    ] {
        let f = Fmu::in_state("calc", state);
        for v in [V::OmegaN, V::MeshPeriod, V::R1, V::A3] {
            let text = format!("{} cannot be set at all", name_of(v));
            assert_rejected(&f, ERROR, &[&text, "calculated parameter"], |f| {
                f.set(v, 1.0)
            });
        }
        for v in [V::F13, V::W1, V::Phase, V::LyapunovSum] {
            let text = format!("{} cannot be set at all", name_of(v));
            assert_rejected(&f, ERROR, &[&text, "output computed by the FMU"], |f| {
                f.set(v, 0.0)
            });
        }
        assert_rejected(
            &f,
            ERROR,
            &["contact13 cannot be set at all", "output"],
            |f| f.set_int(V::Contact13, 1),
        );
    }
}

#[test]
fn exact_start_outputs_only_before_initialization_ends() {
    let f = Fmu::in_state("start", State::InitializationMode);
    assert_eq!(f.set(V::Delta13, 0.1), OK);
    assert_eq!(f.exit_init(), OK);
    assert_rejected(
        &f,
        ERROR,
        &[
            "delta13 cannot be set in state StepComplete",
            "start values",
        ],
        |f| f.set(V::Delta13, 0.2),
    );
    assert_rejected(
        &f,
        ERROR,
        &["delta23_rate cannot be set in state StepComplete"],
        |f| f.set(V::Delta23Rate, 0.2),
    );
}

#[test]
fn bad_step_sizes_are_rejected() {
    let f = Fmu::in_state("h", State::StepComplete);
    for h in [
        0.0,
        -0.0,
        -PERIOD,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ] {
        let text = format!("communicationStepSize = {h} s must be positive and finite");
        assert_rejected(&f, ERROR, &["fmi2DoStep", &text], |f| f.step(h));
    }
    // The instance is still usable.
    assert_eq!(f.step(PERIOD), OK);
}

#[test]
fn a_step_whose_span_overflows_is_refused_not_failed() {
    // h is finite and positive, but h·omega_n overflows (1e305) or needs more substeps
    // than a u64 counts (1e300). The step cannot be integrated at the FMU's resolution:
    // that is a bad argument, refused like h = inf (state and instance unchanged), not a
    // failed integration that moves the instance to Error.
    for h in [1e305, 1e300] {
        let f = Fmu::in_state("huge", State::StepComplete);
        assert_rejected(&f, ERROR, &["fmi2DoStep", "communicationStepSize"], |f| {
            f.step(h)
        });
        assert_eq!(f.state(), State::StepComplete, "h = {h:e}");
    }
}

#[test]
fn an_inconsistent_parameter_set_is_rejected_when_set() {
    // Each value is in range, but with km1 = 5e-324 the stiffness ratio km2/km1 overflows
    // (F23 = NaN), omega_n = sqrt(km1 (1/M1 + 1/M3)) underflows to 0 and the mesh period
    // 2 pi/(omega omega_n) overflows: refused when set (no variable may become NaN or
    // infinite), before initialization could fail on it.
    let f = Fmu::in_state("incons", State::InitializationMode);
    assert_rejected(
        &f,
        ERROR,
        &[
            "fmi2SetReal: refused: with these values",
            "would not be a finite number; nothing was changed",
        ],
        |f| f.set(V::Km1, 5e-324),
    );
    assert_eq!(f.real(V::Km1), 1.21e9);
    // Two values that are only fine together are fine in one call.
    assert_eq!(f.set_real(&[V::Km1 as u32, V::Km2 as u32], &[2e9, 2e9]), OK);
    assert_eq!(f.exit_init(), OK);
    f.steps(2, PERIOD);
}

#[test]
fn a_communication_point_elsewhere_is_rejected() {
    let f = Fmu::in_state("t", State::StepComplete);
    let t = f.time();
    for tc in [t + 0.5 * PERIOD, t - PERIOD, 0.0, f64::NAN, f64::INFINITY] {
        let text = format!("currentCommunicationPoint = {tc} s is not where the last step ended");
        assert_rejected(&f, ERROR, &[&text], |f| f.do_step(tc, PERIOD));
    }
    // A rounding difference of an importer that accumulates time is not "elsewhere".
    assert_eq!(f.do_step(t * (1.0 + 1e-13), PERIOD), OK);
}

#[test]
fn a_step_past_the_stop_time_is_rejected() {
    let f = Fmu::new("stop");
    let stop = 3.0 * PERIOD;
    f.to_init(Some(stop));
    assert_eq!(f.exit_init(), OK);
    assert_eq!(f.step(2.0 * PERIOD), OK);
    assert_rejected(
        &f,
        ERROR,
        &["goes past stopTime", "fmi2SetupExperiment"],
        |f| f.step(2.0 * PERIOD),
    );
    // Landing on the stop time (up to rounding) is fine; nothing after it is.
    assert_eq!(f.step(PERIOD), OK);
    assert_rejected(&f, ERROR, &["goes past stopTime"], |f| {
        f.step(1e-3 * PERIOD)
    });
}

#[test]
fn bad_experiment_setup_is_rejected() {
    let f = Fmu::new("setup");
    assert_rejected(
        &f,
        ERROR,
        &["stopTime = 1 must be finite and >= startTime = 2"],
        |f| f.setup(2.0, Some(1.0)),
    );
    assert_rejected(&f, ERROR, &["startTime = NaN must be finite"], |f| {
        f.setup(f64::NAN, None)
    });
    assert_rejected(&f, ERROR, &["stopTime = inf"], |f| {
        f.setup(0.0, Some(f64::INFINITY))
    });
    assert_eq!(f.setup(0.0, None), OK);
}

/// The get and set functions with raw pointers, for NULL tests: `(name, call(c, vr, n,
/// value))`, where `value` points to 8 writable bytes per element (or is NULL).
type RawAccess = (
    &'static str,
    unsafe fn(fmi2Component, *const u32, usize, *mut c_void) -> fmi2Status,
);

fn raw_accessors() -> [RawAccess; 8] {
    // SAFETY (all): forwarded to the export; the caller guarantees the pointers.
    [
        ("fmi2GetReal", |c, v, n, x| unsafe {
            fmi2GetReal(c, v, n, x.cast())
        }),
        ("fmi2GetInteger", |c, v, n, x| unsafe {
            fmi2GetInteger(c, v, n, x.cast())
        }),
        ("fmi2GetBoolean", |c, v, n, x| unsafe {
            fmi2GetBoolean(c, v, n, x.cast())
        }),
        ("fmi2GetString", |c, v, n, x| unsafe {
            fmi2GetString(c, v, n, x.cast())
        }),
        ("fmi2SetReal", |c, v, n, x| unsafe {
            fmi2SetReal(c, v, n, x.cast_const().cast())
        }),
        ("fmi2SetInteger", |c, v, n, x| unsafe {
            fmi2SetInteger(c, v, n, x.cast_const().cast())
        }),
        ("fmi2SetBoolean", |c, v, n, x| unsafe {
            fmi2SetBoolean(c, v, n, x.cast_const().cast())
        }),
        ("fmi2SetString", |c, v, n, x| unsafe {
            fmi2SetString(c, v, n, x.cast_const().cast())
        }),
    ]
}

#[test]
fn null_arrays_with_a_count_are_rejected() {
    let f = Fmu::in_state("null", State::InitializationMode);
    // Value references valid for the type of each function (T1, z3 and adaptive are
    // settable in initialization mode); String functions take any reference.
    let vrs_for = |name: &str| -> [u32; 2] {
        if name.contains("Real") {
            [V::T1 as u32, V::T2 as u32]
        } else if name.contains("Integer") {
            [V::Z3 as u32, V::StepsPerPeriod as u32]
        } else if name.contains("Boolean") {
            [V::Adaptive as u32, V::LocateContacts as u32]
        } else {
            [V::M1 as u32, V::M2 as u32]
        }
    };
    for (name, call) in raw_accessors() {
        let vrs = vrs_for(name);
        let mut values = [0u64; 2];
        let text_vr = format!("{name}: argument vr is NULL");
        let text_value = format!("{name}: argument value is NULL");
        // SAFETY: NULL is what is tested; the non-NULL array has 2 elements of 8 bytes.
        assert_rejected(&f, ERROR, &[&text_vr], |f| unsafe {
            call(f.c(), null(), 2, values.as_mut_ptr().cast())
        });
        // SAFETY: as above.
        assert_rejected(&f, ERROR, &[&text_value], |f| unsafe {
            call(f.c(), vrs.as_ptr(), 2, null_mut())
        });
        // SAFETY: as above.
        assert_rejected(&f, ERROR, &["is NULL"], |f| unsafe {
            call(f.c(), null(), 1, null_mut())
        });
    }
}

#[test]
fn a_count_of_zero_is_fine_with_null_or_dangling_pointers() {
    for state in [State::InitializationMode, State::StepComplete] {
        let f = Fmu::in_state("zero", state);
        let before = f.snapshot();
        for (name, call) in raw_accessors() {
            // SAFETY: with a count of 0 no pointer is dereferenced (FMI 2.0 allows any).
            let s = unsafe { call(f.c(), null(), 0, null_mut()) };
            assert_eq!(s, OK, "{name} with NULL and 0 in {state}: {:#?}", f.log());
            let dangling = std::ptr::NonNull::<u64>::dangling().as_ptr();
            // SAFETY: as above.
            let s = unsafe { call(f.c(), dangling.cast(), 0, dangling.cast()) };
            assert_eq!(s, OK, "{name} with dangling pointers and 0 in {state}");
        }
        assert_eq!(f.snapshot(), before);
        assert!(f.log().is_empty(), "{:#?}", f.log());
    }
}

#[test]
fn a_null_component_is_an_error_everywhere() {
    let c: fmi2Component = null_mut();
    let mut s: fmi2FMUstate = null_mut();
    let mut r = 0.0;
    let mut i = 0;
    let mut st = OK;
    let mut n = 0usize;
    let mut buf = [0u8; 8];
    let vr = [V::Omega as u32];
    let one = [1.0];
    // SAFETY: every function checks the component first; the other pointers are valid.
    let statuses = unsafe {
        [
            fmi2SetDebugLogging(c, fmi2True, 0, null()),
            fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
            fmi2EnterInitializationMode(c),
            fmi2ExitInitializationMode(c),
            fmi2Terminate(c),
            fmi2Reset(c),
            fmi2GetReal(c, vr.as_ptr(), 1, &mut r),
            fmi2GetInteger(c, vr.as_ptr(), 1, &mut i),
            fmi2GetBoolean(c, vr.as_ptr(), 1, &mut i),
            fmi2GetString(c, null(), 0, null_mut()),
            fmi2SetReal(c, vr.as_ptr(), 1, one.as_ptr()),
            fmi2SetInteger(c, vr.as_ptr(), 1, &i),
            fmi2SetBoolean(c, vr.as_ptr(), 1, &i),
            fmi2SetString(c, null(), 0, null()),
            fmi2GetFMUstate(c, &mut s),
            fmi2SetFMUstate(c, s),
            fmi2FreeFMUstate(c, &mut s),
            fmi2SerializedFMUstateSize(c, s, &mut n),
            fmi2SerializeFMUstate(c, s, buf.as_mut_ptr().cast(), buf.len()),
            fmi2DeSerializeFMUstate(c, buf.as_ptr().cast(), buf.len(), &mut s),
            fmi2GetDirectionalDerivative(c, null(), 0, null(), 0, null(), null_mut()),
            fmi2SetRealInputDerivatives(c, null(), 0, null(), null()),
            fmi2GetRealOutputDerivatives(c, null(), 0, null(), null_mut()),
            fmi2DoStep(c, 0.0, PERIOD, fmi2False),
            fmi2CancelStep(c),
            fmi2GetStatus(c, 0, &mut st),
            fmi2GetRealStatus(c, 2, &mut r),
            fmi2GetIntegerStatus(c, 0, &mut i),
            fmi2GetBooleanStatus(c, 3, &mut i),
            fmi2GetStringStatus(c, 1, &mut null()),
        ]
    };
    for (k, status) in statuses.iter().enumerate() {
        assert_eq!(*status, ERROR, "call #{k} with a NULL component");
    }
    assert!(s.is_null());
    // SAFETY: NULL is a no-op.
    unsafe { fmi2FreeInstance(null_mut()) };
}

#[test]
fn null_pointers_of_the_state_and_status_functions() {
    let f = Fmu::in_state("nullstate", State::StepComplete);
    let h = f.get_state();
    let bytes = f.serialize(h);
    // SAFETY (all): NULL where tested, valid otherwise.
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetFMUstate: argument FMUstate is NULL"],
        |f| unsafe { fmi2GetFMUstate(f.c(), null_mut()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetFMUstate: argument FMUstate is NULL"],
        |f| f.set_state(null_mut()),
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2FreeFMUstate: argument FMUstate is NULL"],
        |f| unsafe { fmi2FreeFMUstate(f.c(), null_mut()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SerializedFMUstateSize: argument FMUstate is NULL"],
        |f| unsafe { fmi2SerializedFMUstateSize(f.c(), null_mut(), &mut 0) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SerializedFMUstateSize: argument size is NULL"],
        |f| unsafe { fmi2SerializedFMUstateSize(f.c(), h, null_mut()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SerializeFMUstate: argument serializedState is NULL"],
        |f| unsafe { fmi2SerializeFMUstate(f.c(), h, null_mut(), bytes.len()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SerializeFMUstate: argument FMUstate is NULL"],
        |f| unsafe { fmi2SerializeFMUstate(f.c(), null_mut(), [0u8; 8].as_mut_ptr().cast(), 8) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2DeSerializeFMUstate: argument serializedState is NULL"],
        |f| unsafe { fmi2DeSerializeFMUstate(f.c(), null(), bytes.len(), &mut null_mut()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2DeSerializeFMUstate: argument FMUstate is NULL"],
        |f| unsafe {
            fmi2DeSerializeFMUstate(f.c(), bytes.as_ptr().cast(), bytes.len(), null_mut())
        },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetRealStatus: argument value is NULL"],
        |f| unsafe { fmi2GetRealStatus(f.c(), 2, null_mut()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetBooleanStatus: argument value is NULL"],
        |f| unsafe { fmi2GetBooleanStatus(f.c(), 3, null_mut()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetStatus: argument value is NULL"],
        |f| unsafe { fmi2GetStatus(f.c(), 0, null_mut()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetDebugLogging: argument categories is NULL"],
        |f| unsafe { fmi2SetDebugLogging(f.c(), fmi2True, 1, null()) },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetDebugLogging: argument categories[i] is NULL"],
        |f| unsafe { fmi2SetDebugLogging(f.c(), fmi2True, 1, [null()].as_ptr()) },
    );
    f.free_state(h);
}

#[test]
fn a_serialize_buffer_that_is_too_small_is_rejected() {
    let f = Fmu::in_state("small", State::StepComplete);
    let h = f.get_state();
    let n = f.serialize(h).len();
    let mut buf = vec![0xa5u8; n];
    let text = format!(
        "size = {} bytes is smaller than the state ({n} bytes",
        n - 1
    );
    // SAFETY: `buf` has room for n - 1 (indeed n) bytes.
    assert_rejected(&f, ERROR, &[&text], |f| unsafe {
        fmi2SerializeFMUstate(f.c(), h, buf.as_mut_ptr().cast(), n - 1)
    });
    assert!(buf.iter().all(|&b| b == 0xa5), "nothing written on failure");
    // A larger buffer is fine; only the state's bytes are written.
    let mut big = vec![0xa5u8; n + 16];
    // SAFETY: room for n + 16 bytes.
    assert_eq!(
        unsafe { fmi2SerializeFMUstate(f.c(), h, big.as_mut_ptr().cast(), n + 16) },
        OK
    );
    assert_eq!(&big[..n], &f.serialize(h)[..]);
    assert!(big[n..].iter().all(|&b| b == 0xa5));
    f.free_state(h);
}

/// Deserialization of `bytes` into `f` must fail with a message containing `parts`,
/// produce no handle and leave both the instance and an existing handle alone.
#[track_caller]
fn assert_state_rejected(f: &Fmu, bytes: &[u8], parts: &[&str]) {
    let mut all = vec!["serialized FMU state rejected"];
    all.extend_from_slice(parts);
    assert_rejected(f, ERROR, &all, |f| f.deserialize(bytes).err().unwrap_or(OK));
    // An existing handle passed in is neither freed nor changed.
    let h = f.get_state();
    let mut slot = h;
    let before = f.serialize(h);
    // SAFETY: `bytes` holds len bytes; `slot` holds a live handle.
    let s =
        unsafe { fmi2DeSerializeFMUstate(f.c(), bytes.as_ptr().cast(), bytes.len(), &mut slot) };
    assert_eq!(s, ERROR);
    assert_eq!(slot, h);
    assert_eq!(f.serialize(h), before);
    f.free_state(h);
}

#[test]
fn corrupted_serialized_states_are_rejected() {
    let donor = Fmu::in_state("donor", State::StepComplete);
    donor.steps(3, PERIOD);
    let good = donor.state_bytes();
    let n = good.len();
    assert_eq!(&good[..4], b"CGfs");
    let f = Fmu::in_state("target", State::StepComplete);

    for at in [HEADER_LEN, TIME_AT + 3, M1_AT, n / 2, n - 9] {
        let mut b = good.clone();
        b[at] ^= 0x10;
        assert_state_rejected(&f, &b, &["checksum mismatch"]);
    }
    let mut b = good.clone();
    b[n - 1] ^= 1;
    assert_state_rejected(&f, &b, &["checksum mismatch"]);

    assert_state_rejected(&f, &good[..n - 1], &["length field"]);
    assert_state_rejected(&f, &good[..n - 8], &["length field"]);
    assert_state_rejected(&f, &[good.as_slice(), &[0]].concat(), &["length field"]);
    assert_state_rejected(&f, &good[..10], &["10 bytes is shorter than any state"]);
    assert_state_rejected(&f, &[], &["0 bytes is shorter than any state"]);

    let mut b = good.clone();
    b[..4].copy_from_slice(b"FMU!");
    assert_state_rejected(&f, &b, &["bad magic"]);

    let mut b = good.clone();
    b[4..8].copy_from_slice(&2u32.to_le_bytes());
    assert_state_rejected(&f, &b, &["format version 2, this FMU reads 1"]);

    // A state of another model (a different GUID hash), properly sealed.
    let mut b = good.clone();
    b[8..16].copy_from_slice(&fnv1a(b"{some-other-guid}").to_le_bytes());
    reseal(&mut b);
    assert_state_rejected(&f, &b, &["another model", &GEAR_INFO.guid()]);

    // A length field that lies, sealed.
    let mut b = good.clone();
    b[16..24].copy_from_slice(&((n - 32) as u64 + 1).to_le_bytes());
    reseal(&mut b);
    assert_state_rejected(&f, &b, &["length field"]);

    // Sealed, but with a value the setters would refuse.
    let mut b = good.clone();
    b[M1_AT..M1_AT + 8].copy_from_slice(&(-2.6f64).to_le_bytes());
    reseal(&mut b);
    assert_state_rejected(&f, &b, &["m1", "(0, inf)"]);

    // Sealed, with a payload one byte short (the length field adjusted).
    let mut b = good[..n - 9].to_vec();
    b.extend_from_slice(&[0; 8]);
    let len = (b.len() - HEADER_LEN - 8) as u64;
    b[16..24].copy_from_slice(&len.to_le_bytes());
    reseal(&mut b);
    assert_state_rejected(&f, &b, &["payload ends"]);

    // The untouched bytes are accepted.
    f.restore_bytes(&good);
    assert_eq!(f.snapshot(), donor.snapshot());
}

#[test]
fn forged_instance_fields_are_rejected_when_deserialized() {
    // A state whose checksum is right but whose instance part (state code, times) is
    // invalid. fmi2SetFMUstate refuses it; fmi2DeSerializeFMUstate must refuse it already
    // (its own comment: "so a state that would be refused later is refused now").
    let donor = Fmu::in_state("donor", State::StepComplete);
    let good = donor.state_bytes();
    let f = Fmu::in_state("target", State::StepComplete);

    let mut bad_code = good.clone();
    bad_code[STATE_CODE_AT..STATE_CODE_AT + 4].copy_from_slice(&99i32.to_le_bytes());
    reseal(&mut bad_code);
    let mut bad_time = good.clone();
    bad_time[TIME_AT..TIME_AT + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    reseal(&mut bad_time);

    for (bytes, what) in [
        (&bad_code, "instance state code 99"),
        (&bad_time, "non-finite time"),
    ] {
        // Whatever fmi2DeSerializeFMUstate says, fmi2SetFMUstate must not take it.
        if let Ok(h) = f.deserialize(bytes) {
            assert_rejected(&f, ERROR, &[what], |f| f.set_state(h));
            f.free_state(h);
        }
        assert_state_rejected(&f, bytes, &[what]);
    }
}

#[test]
fn a_diverging_trajectory_keeps_the_state_before_the_step() {
    // Two ways to diverge: past the 1e8 limit, and to non-finite numbers.
    for (tl, detail) in [(DIVERGING_TL, "beyond 1e8"), (1e300, "diverged")] {
        let f = Fmu::in_state("div", State::StepComplete);
        assert_eq!(f.set(V::TL, tl), OK);
        let before = f.snapshot();
        let t = f.time();
        f.take_log();
        assert_eq!(f.step(PERIOD), ERROR);
        f.assert_logged(&[
            "fmi2DoStep from t = ",
            "failed",
            "diverged",
            detail,
            "state before the step is kept",
        ]);
        assert_eq!(f.state(), State::Error);
        assert_eq!(f.time(), t);
        let after = f.snapshot();
        assert_eq!(before.values, after.values, "variables after a failed step");
        assert_eq!(
            without_state_code(&before.serialized),
            without_state_code(&after.serialized),
            "the complete state after a failed step"
        );
        // In Error only reset, restore and free lead on; a further step is illegal.
        assert_rejected(
            &f,
            ERROR,
            &["Illegal call sequence: fmi2DoStep is not allowed in state Error"],
            |f| f.step(PERIOD),
        );
        assert_eq!(f.reset(), OK);
        assert_eq!(f.state(), State::Instantiated);
        f.initialize();
        let fresh = Fmu::new("fresh");
        fresh.initialize();
        assert_eq!(trace(&f, 5, PERIOD), trace(&fresh, 5, PERIOD));
    }
}

// ---------------------------------------------------------------------------------------
// FMU state serialization
// ---------------------------------------------------------------------------------------

#[test]
fn serialized_state_continues_bit_identically_in_a_fresh_instance() {
    for adaptive in [false, true] {
        for lyapunov in [0, 1, 2] {
            let a = Fmu::new("a");
            a.to_init(None);
            set_study_parameters(&a, 1.07);
            assert_eq!(a.set_int(V::Lyapunov, lyapunov), OK);
            assert_eq!(a.set_boolean(&vr1(V::Adaptive), &[i32::from(adaptive)]), OK);
            assert_eq!(a.exit_init(), OK);
            a.steps(23, PERIOD);
            let h = a.get_state();
            let bytes = a.serialize(h);
            a.free_state(h);

            let b = Fmu::new("b");
            b.restore_bytes(&bytes);
            assert_eq!(a.snapshot(), b.snapshot());
            let ta = trace(&a, 40, PERIOD);
            let tb = trace(&b, 40, PERIOD);
            assert_eq!(ta, tb, "adaptive = {adaptive}, lyapunov = {lyapunov}");
            // The state is pointer-free: equal histories serialize to equal bytes.
            assert_eq!(a.state_bytes(), b.state_bytes());
        }
    }
}

#[test]
fn serialized_format_header() {
    let f = Fmu::in_state("hdr", State::StepComplete);
    let b = f.state_bytes();
    assert_eq!(&b[..4], b"CGfs", "magic");
    assert_eq!(
        u32::from_le_bytes(b[4..8].try_into().unwrap()),
        1,
        "version"
    );
    assert_eq!(
        u64::from_le_bytes(b[8..16].try_into().unwrap()),
        fnv1a(GEAR_INFO.guid().as_bytes()),
        "GUID hash"
    );
    let len = u64::from_le_bytes(b[16..24].try_into().unwrap());
    assert_eq!(len as usize, b.len() - HEADER_LEN - 8, "payload length");
    assert_eq!(
        u64::from_le_bytes(b[b.len() - 8..].try_into().unwrap()),
        fnv1a(&b[..b.len() - 8]),
        "checksum"
    );
    assert_eq!(
        f64::from_le_bytes(b[TIME_AT..TIME_AT + 8].try_into().unwrap()),
        f.time()
    );
    assert_eq!(
        f64::from_le_bytes(b[M1_AT..M1_AT + 8].try_into().unwrap()),
        f.real(V::M1)
    );
}

#[test]
fn state_handles_are_reused_and_freed() {
    let f = Fmu::in_state("handles", State::StepComplete);
    let mut h = f.get_state();
    let at_first = f.serialize(h);
    f.steps(3, PERIOD);
    // fmi2GetFMUstate with a handle passed back overwrites it in place.
    let kept = h;
    // SAFETY: `h` is a live handle from this library.
    assert_eq!(unsafe { fmi2GetFMUstate(f.c(), &mut h) }, OK);
    assert_eq!(h, kept, "the handle is reused");
    assert_ne!(f.serialize(h), at_first);
    assert_eq!(f.serialize(h), f.state_bytes());

    // fmi2DeSerializeFMUstate into an existing handle reuses it too.
    let mut slot = h;
    // SAFETY: `at_first` holds len bytes; `slot` holds a live handle.
    let s = unsafe {
        fmi2DeSerializeFMUstate(f.c(), at_first.as_ptr().cast(), at_first.len(), &mut slot)
    };
    assert_eq!(s, OK);
    assert_eq!(slot, h);
    assert_eq!(f.serialize(h), at_first);
    assert_eq!(f.set_state(h), OK);
    assert_eq!(f.state_bytes(), at_first);

    // Free sets the handle to NULL; freeing a NULL handle is fine.
    // SAFETY: live handle, freed once.
    assert_eq!(unsafe { fmi2FreeFMUstate(f.c(), &mut h) }, OK);
    assert!(h.is_null());
    // SAFETY: `h` is NULL now.
    assert_eq!(unsafe { fmi2FreeFMUstate(f.c(), &mut h) }, OK);
    assert!(h.is_null());
}

#[test]
fn a_state_handle_can_be_used_by_another_instance() {
    let a = Fmu::in_state("a", State::StepComplete);
    let h = a.get_state();
    let b = Fmu::new("b");
    assert_eq!(b.set_state(h), OK);
    // Serialize through the other instance, free through it too.
    assert_eq!(b.serialize(h), a.serialize(h));
    b.free_state(h);
    assert_eq!(trace(&a, 5, PERIOD), trace(&b, 5, PERIOD));
}

// ---------------------------------------------------------------------------------------
// Threads
// ---------------------------------------------------------------------------------------

/// One run of the concurrency test: instance `k` of `jobs`, CombiningGear for even `k`,
/// SpurGearPair for odd, each with its own parameters and the Lyapunov estimate on.
#[derive(Debug, Clone, Copy)]
struct Job {
    k: usize,
    spur: bool,
}

impl Job {
    fn info(self) -> &'static combining_gear::variables::ModelInfo {
        if self.spur {
            &combining_gear::spur::SPUR_INFO
        } else {
            &GEAR_INFO
        }
    }

    fn instance(self) -> Fmu {
        if self.spur {
            Fmu::spur("par")
        } else {
            Fmu::new("par")
        }
    }

    /// Setup, parameters, initialization: StepComplete at t = 0.
    fn initialize(self, f: &Fmu) {
        use combining_gear::spur::SpurVar;
        f.to_init(None);
        let x = self.k as f64 / 64.0;
        if self.spur {
            let set = |v: SpurVar, x: f64| assert_eq!(f.set_real(&[v as u32], &[x]), OK);
            set(SpurVar::Omega, 0.5 + x);
            set(SpurVar::Fm, 0.1 + 0.2 * x);
            set(SpurVar::X, 1.1);
            assert_eq!(f.set_integer(&[SpurVar::Lyapunov as u32], &[2]), OK);
            assert_eq!(
                f.set_boolean(&[SpurVar::RecordPoincare as u32], &[fmi2True]),
                OK
            );
        } else {
            set_study_parameters(f, 0.9 + 0.3 * x);
            assert_eq!(f.set_int(V::Lyapunov, 2), OK);
        }
        assert_eq!(f.exit_init(), OK, "{:#?}", f.log());
    }

    /// The communication step `[s]`: a mesh period of CombiningGear at the defaults, two
    /// mesh periods of SpurGearPair at omega = 0.8 (each with its own recorder or not).
    fn h(self) -> f64 {
        if self.spur {
            2.0 * std::f64::consts::TAU / 0.8
        } else {
            PERIOD
        }
    }

    /// Step `n` of the run: the step, the values after it; at half time also a round trip
    /// of the complete state through its serialization (get, serialize, deserialize, set),
    /// which must not change the run.
    fn step(self, f: &Fmu, n: usize, steps: usize) -> Vec<u64> {
        if n == steps / 2 {
            let bytes = f.state_bytes();
            f.restore_bytes(&bytes);
        }
        assert_eq!(f.step(self.h()), OK, "{:#?}", f.log());
        f.values_of(self.info())
    }
}

/// An instance of the `threads` test with its thread-safe slot.
struct Slot {
    job: Job,
    fmu: Mutex<Fmu>,
    trace: Mutex<Vec<Vec<u64>>>,
}

/// `count` instances stepped `steps` times by `threads` threads as a container FMU's
/// parallel step does: every communication step, all instances are stepped in parallel
/// and the threads meet at a barrier before the next one; instance i is stepped by thread
/// (i + step) mod threads, so each instance moves between threads from step to step.
/// Returns each instance's values after every step.
fn parallel_runs(jobs: &[Job], threads: usize, steps: usize) -> Vec<Vec<Vec<u64>>> {
    let slots: Vec<Slot> = jobs
        .iter()
        .map(|&job| {
            let f = job.instance();
            job.initialize(&f);
            Slot {
                job,
                fmu: Mutex::new(f),
                trace: Mutex::new(Vec::with_capacity(steps)),
            }
        })
        .collect();
    let barrier = Barrier::new(threads);
    std::thread::scope(|scope| {
        for t in 0..threads {
            let (slots, barrier) = (&slots, &barrier);
            scope.spawn(move || {
                for n in 0..steps {
                    for (i, slot) in slots.iter().enumerate() {
                        if (i + n) % threads == t {
                            let f = slot.fmu.lock().expect("instance lock");
                            let values = slot.job.step(&f, n, steps);
                            slot.trace.lock().expect("trace lock").push(values);
                        }
                    }
                    barrier.wait();
                }
            });
        }
    });
    slots
        .into_iter()
        .map(|s| s.trace.into_inner().expect("trace"))
        .collect()
}

/// The concurrency sizes (`CONCURRENCY_INSTANCES`, `_THREADS`, `_STEPS` override the
/// defaults of the cargo test; `scripts/concurrency` runs larger ones).
fn concurrency_size(name: &str, default: usize) -> usize {
    std::env::var(format!("CONCURRENCY_{name}"))
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

#[test]
fn instances_in_parallel_threads_give_the_sequential_numbers() {
    let count = concurrency_size("INSTANCES", 32);
    let threads = concurrency_size("THREADS", 8);
    let steps = concurrency_size("STEPS", 500);
    let jobs: Vec<Job> = (0..count)
        .map(|k| Job {
            k,
            spur: k % 2 == 1,
        })
        .collect();
    let sequential: Vec<Vec<Vec<u64>>> = jobs
        .iter()
        .map(|&job| {
            let f = job.instance();
            job.initialize(&f);
            (0..steps).map(|n| job.step(&f, n, steps)).collect()
        })
        .collect();
    let t0 = std::time::Instant::now();
    let parallel = parallel_runs(&jobs, threads, steps);
    println!(
        "{count} instances ({} CombiningGear, {} SpurGearPair) x {steps} steps on {threads} threads: {:.2} s, bit-identical to one after another",
        count.div_ceil(2),
        count / 2,
        t0.elapsed().as_secs_f64()
    );
    for (k, (p, s)) in parallel.iter().zip(&sequential).enumerate() {
        assert_eq!(p.len(), steps);
        assert!(
            p == s,
            "instance {k} ({:?}) differs from its sequential run",
            jobs[k]
        );
    }
    // And the runs do differ between parameters (the comparison is not vacuous).
    assert_ne!(sequential[0], sequential[2]);
    assert_ne!(sequential[1], sequential[3]);
}

// ---------------------------------------------------------------------------------------
// Status and unsupported functions
// ---------------------------------------------------------------------------------------

#[test]
fn status_functions() {
    let f = Fmu::new("status");
    f.initialize();
    f.steps(3, PERIOD);
    let end = f.time();
    let mut r = f64::NAN;
    // SAFETY (all): valid out-pointers.
    assert_eq!(unsafe { fmi2GetRealStatus(f.c(), 2, &mut r) }, OK);
    assert_eq!(r, end);
    // A rejected step does not move the last successful time.
    assert_eq!(f.step(-1.0), ERROR);
    assert_eq!(unsafe { fmi2GetRealStatus(f.c(), 2, &mut r) }, OK);
    assert_eq!(r, end);

    let mut b = -1;
    assert_eq!(unsafe { fmi2GetBooleanStatus(f.c(), 3, &mut b) }, OK);
    assert_eq!(b, fmi2False);

    let mut st = fmi2Status::fmi2Fatal;
    f.take_log();
    assert_eq!(unsafe { fmi2GetStatus(f.c(), 0, &mut st) }, DISCARD);
    f.assert_logged(&["fmi2GetStatus", "not available"]);
    assert_eq!(f.log()[0].status, DISCARD as i32);

    // Kinds that are not of the function's type: fmi2Discard; unknown kinds: fmi2Error.
    assert_eq!(unsafe { fmi2GetRealStatus(f.c(), 0, &mut r) }, DISCARD);
    assert_eq!(unsafe { fmi2GetBooleanStatus(f.c(), 2, &mut b) }, DISCARD);
    let mut i = 0;
    assert_eq!(unsafe { fmi2GetIntegerStatus(f.c(), 0, &mut i) }, DISCARD);
    let mut s: fmi2String = null();
    assert_eq!(unsafe { fmi2GetStringStatus(f.c(), 1, &mut s) }, DISCARD);
    assert_rejected(
        &f,
        ERROR,
        &["unknown fmi2StatusKind 9", "allowed 0..3"],
        |f| unsafe { fmi2GetRealStatus(f.c(), 9, &mut 0.0) },
    );

    // Terminated: still answers.
    assert_eq!(f.terminate(), OK);
    assert_eq!(unsafe { fmi2GetRealStatus(f.c(), 2, &mut r) }, OK);
    assert_eq!(r, end);
    assert_eq!(unsafe { fmi2GetBooleanStatus(f.c(), 3, &mut b) }, OK);
    assert_eq!(b, fmi2False);
}

#[test]
fn unsupported_functions_name_their_capability_flag() {
    let f = Fmu::in_state("unsupported", State::StepComplete);
    let vrs = [V::Delta13 as u32];
    let known = [V::T1 as u32];
    let dv = [1.0];
    let mut out = [0.0];
    let order = [1];
    // SAFETY (all): the arrays have the counts given.
    assert_rejected(
        &f,
        ERROR,
        &[
            "fmi2GetDirectionalDerivative",
            "providesDirectionalDerivative",
        ],
        |f| unsafe {
            fmi2GetDirectionalDerivative(
                f.c(),
                vrs.as_ptr(),
                1,
                known.as_ptr(),
                1,
                dv.as_ptr(),
                out.as_mut_ptr(),
            )
        },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetRealInputDerivatives", "canInterpolateInputs"],
        |f| unsafe {
            fmi2SetRealInputDerivatives(f.c(), known.as_ptr(), 1, order.as_ptr(), dv.as_ptr())
        },
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder"],
        |f| unsafe {
            fmi2GetRealOutputDerivatives(f.c(), vrs.as_ptr(), 1, order.as_ptr(), out.as_mut_ptr())
        },
    );
    assert_eq!(out, [0.0]);
    // fmi2CancelStep: there is never a step in progress.
    assert_rejected(
        &f,
        ERROR,
        &["Illegal call sequence: fmi2CancelStep is not allowed in state StepComplete"],
        |f| unsafe { fmi2CancelStep(f.c()) },
    );
}

// ---------------------------------------------------------------------------------------
// Logging
// ---------------------------------------------------------------------------------------

/// A short session with an error in it.
fn session(f: &Fmu) {
    f.initialize();
    f.steps(2, PERIOD);
    assert_eq!(f.set(V::M1, -1.0), ERROR);
    assert_eq!(f.reset(), OK);
}

#[test]
fn logging_off_passes_only_errors() {
    let f = Fmu::new("quiet");
    session(&f);
    let log = f.log();
    assert!(!log.is_empty());
    for e in &log {
        assert_eq!(e.category, "logStatusError", "{e:?}");
        assert_eq!(e.instance, "quiet");
        assert_eq!(e.format, "%s");
    }
}

#[test]
fn logging_on_at_instantiation_passes_every_category() {
    let f = Fmu::with_args(&InstantiateArgs::new("loud", true));
    session(&f);
    let cats: Vec<String> = f.log().iter().map(|e| e.category.clone()).collect();
    for c in ["logStatusError", "logEvents", "logAll"] {
        assert!(cats.iter().any(|k| k == c), "{c} missing: {cats:?}");
    }
    f.assert_logged(&["fmi2Instantiate"]);
    f.assert_logged(&["initialized at t = 0 s"]);
    f.assert_logged(&["reset to the start values"]);
    f.assert_logged(&["fmi2DoStep(currentCommunicationPoint=0"]);
    assert!(f
        .log()
        .iter()
        .all(|e| e.format == "%s" && e.instance == "loud"));
}

#[test]
fn set_debug_logging_switches_categories() {
    let f = Fmu::new("switch");
    f.initialize();
    f.steps(1, PERIOD);
    assert!(f.log().is_empty());

    // All on: a step is traced under logAll.
    assert_eq!(f.set_debug_logging(true, &[]), OK);
    f.take_log();
    f.steps(1, PERIOD);
    let log = f.take_log();
    assert!(
        log.iter()
            .any(|e| e.category == "logAll" && e.message.starts_with("fmi2DoStep(")),
        "{log:#?}"
    );

    // logAll off again: the step is silent, events still arrive.
    assert_eq!(f.set_debug_logging(false, &["logAll"]), OK);
    f.steps(1, PERIOD);
    assert!(f.take_log().is_empty());
    assert_eq!(f.terminate(), OK);
    assert_eq!(f.reset(), OK);
    let log = f.take_log();
    assert!(log.iter().all(|e| e.category == "logEvents"), "{log:#?}");
    assert!(log.iter().any(|e| e.message.contains("reset")), "{log:#?}");

    // All off (nCategories = 0): not even errors.
    assert_eq!(f.set_debug_logging(false, &[]), OK);
    assert_eq!(f.step(PERIOD), ERROR);
    assert!(f.take_log().is_empty());

    // Only logStatusError on again.
    assert_eq!(f.set_debug_logging(true, &["logStatusError"]), OK);
    assert_eq!(f.step(PERIOD), ERROR);
    let log = f.take_log();
    assert_eq!(log.len(), 1, "{log:#?}");
    assert_eq!(log[0].category, "logStatusError");
}

#[test]
fn an_unknown_log_category_is_rejected_naming_the_allowed_ones() {
    let f = Fmu::in_state("cats", State::StepComplete);
    assert_rejected(
        &f,
        ERROR,
        &[
            "unknown log category \"logEverything\"",
            "logStatusError, logStatusWarning, logEvents, logAll",
        ],
        |f| f.set_debug_logging(true, &["logEvents", "logEverything"]),
    );
    // Nothing was switched: the valid category before the bad one stays off.
    f.take_log();
    assert_eq!(f.reset(), OK);
    assert!(f.log().is_empty(), "{:#?}", f.log());
}

#[test]
fn format_specifiers_in_messages_arrive_verbatim() {
    // User text inside a message (a category name, a GUID, an instance name) must never be
    // interpreted as a format: the FMU passes it as the argument of "%s".
    let nasty = "%s%n%d%x%%";
    let f = Fmu::in_state("fmt", State::StepComplete);
    assert_eq!(f.set_debug_logging(true, &[nasty]), ERROR);
    let log = f.take_log();
    assert_eq!(log.len(), 1);
    assert_eq!(log[0].format, "%s");
    assert!(log[0].message.contains(&format!("{nasty:?}")), "{log:#?}");

    let mut args = InstantiateArgs::new(nasty, false);
    args.guid = Some(CString::new(nasty).unwrap());
    let (c, log) = instantiate_raw(&args);
    assert!(c.is_null());
    let entries = log.entries();
    assert_eq!(entries.len(), 1, "{entries:#?}");
    assert_eq!(entries[0].format, "%s");
    assert_eq!(entries[0].instance, nasty);
    assert!(
        entries[0]
            .message
            .contains(&format!("fmuGUID {nasty} does not match")),
        "{entries:#?}"
    );

    let g = Fmu::with_args(&InstantiateArgs::new(nasty, true));
    assert!(!g.log().is_empty());
    for e in g.log() {
        assert_eq!(e.instance, nasty, "instance name passed as given");
        assert_eq!(e.format, "%s");
    }
}

#[test]
fn one_binary_serves_both_models_and_keeps_their_states_apart() {
    use combining_gear::spur::{SpurVar, SPUR_INFO};
    // The same exports instantiate SpurGearPair when given its GUID.
    let mut args = InstantiateArgs::new("spur", false);
    args.guid = Some(std::ffi::CString::new(SPUR_INFO.guid()).expect("GUID has no NUL"));
    let spur = Fmu::with_args(&args);
    assert_eq!(spur.setup(0.0, None), OK);
    assert_eq!(spur.enter_init(), OK);
    assert_eq!(spur.set_real(&[SpurVar::X as u32], &[1.1]), OK);
    assert_eq!(spur.exit_init(), OK);
    let period = spur
        .get_real(&[SpurVar::MeshPeriod as u32])
        .expect("mesh period")[0];
    assert!((period - std::f64::consts::TAU / 0.8).abs() < 1e-12);
    for k in 0..5 {
        assert_eq!(spur.do_step(k as f64 * period, period), OK);
    }
    let x = spur.get_real(&[SpurVar::X as u32]).expect("x")[0];
    assert!(x.is_finite() && x != 1.1);
    // A CombiningGear value reference that SpurGearPair lacks is unknown there.
    assert!(spur.get_real(&[GearVar::Delta13 as u32]).is_err());
    spur.assert_logged(&["unknown value reference 50"]);

    // Each model refuses the other's serialized state.
    let gear = Fmu::in_state("gear", State::StepComplete);
    let gear_bytes = gear.state_bytes();
    assert!(spur.deserialize(&gear_bytes).is_err());
    spur.assert_logged(&["saved by another model"]);
    let spur_bytes = spur.state_bytes();
    assert!(gear.deserialize(&spur_bytes).is_err());
    gear.assert_logged(&["saved by another model"]);
}

/// `lyapunov` is tunable, but switched on during a run it would take the state slots the
/// energy integrals of `energy_balance` use: the set is refused with a message naming both,
/// and nothing changes. Switched on without `energy_balance`, it is accepted.
#[test]
fn lyapunov_switched_on_mid_run_is_refused_with_energy_balance() {
    let f = Fmu::new("lyap-energy");
    f.to_init(None);
    assert_eq!(f.set_boolean(&[V::EnergyBalance as u32], &[1]), OK);
    assert_eq!(f.exit_init(), OK);
    f.steps(3, 1e-4);
    assert_rejected(&f, ERROR, &["energy_balance = true", "lyapunov = 2"], |f| {
        f.set_int(V::Lyapunov, 2)
    });
    assert_eq!(f.set_int(V::Lyapunov, 0), OK, "off stays off");
    let g = Fmu::in_state("lyap-plain", State::StepComplete);
    assert_eq!(g.set_int(V::Lyapunov, 2), OK);
    assert_eq!(g.integer(V::Lyapunov), 2);
    g.steps(3, 1e-4);
    assert!(g.real(V::LyapunovTime) > 0.0);
}
