//! The FMI 2.0 Model Exchange ABI, in-process: every export called directly, as an importer
//! would, on instances of both models instantiated with `fmi2ModelExchange`.
//!
//! - the legal life cycle of the standard (§3.2.3): initialization, Event Mode, Continuous-
//!   Time Mode, integration by a simple importer (classical RK4 on `fmi2GetDerivatives`)
//!   with event location by bisection on `fmi2GetEventIndicators`, termination;
//! - every state-dependent function in every reachable state against the oracle's Model
//!   Exchange table (`tests/oracle`), the state that follows, and the crate's own mask;
//! - functions of Co-Simulation on a Model Exchange instance and the reverse: illegal;
//! - bad inputs (wrong counts, NULL, non-finite states and times, settings Model Exchange
//!   cannot honour, out-of-range values with the same message as in Co-Simulation): the call
//!   fails, the log names the problem, and the instance is bit-identical before and after.
#![cfg(any(
    target_arch = "x86_64",
    all(target_arch = "aarch64", not(target_vendor = "apple"))
))]

mod abi_support;
mod oracle;

use abi_support::*;
use combining_gear::fmi2::me::fmi2EventInfo;
use combining_gear::fmi2::types::*;
use combining_gear::fmi2::*;
use combining_gear::gear::{GearVar, GEAR_INFO};
use combining_gear::instance::{Function, State};
use combining_gear::spur::SPUR_INFO;
use std::ffi::CString;
use std::ptr::{null, null_mut};
use GearVar as V;

/// The states a Model Exchange instance of this FMU reaches through legal calls.
const REACHABLE: [State; 5] = [
    State::Instantiated,
    State::InitializationMode,
    State::EventMode,
    State::ContinuousTimeMode,
    State::Terminated,
];

/// Continuous states and event indicators of CombiningGear.
const NX: usize = 25;
const NI: usize = 4;

fn me_args(name: &str, guid: &str) -> InstantiateArgs {
    let mut a = InstantiateArgs::new(name, false);
    a.fmu_type = fmi2ModelExchange;
    a.guid = Some(CString::new(guid).expect("GUID"));
    a
}

/// A new CombiningGear instance of Model Exchange.
fn gear(name: &str) -> Fmu {
    Fmu::with_args(&me_args(name, &GEAR_INFO.guid()))
}

fn enter_event_mode(f: &Fmu) -> fmi2Status {
    // SAFETY: a live component.
    unsafe { fmi2EnterEventMode(f.c()) }
}

fn enter_continuous(f: &Fmu) -> fmi2Status {
    // SAFETY: a live component.
    unsafe { fmi2EnterContinuousTimeMode(f.c()) }
}

fn new_discrete_states(f: &Fmu) -> (fmi2Status, fmi2EventInfo) {
    let mut info = fmi2EventInfo {
        newDiscreteStatesNeeded: 7,
        terminateSimulation: 7,
        nominalsOfContinuousStatesChanged: 7,
        valuesOfContinuousStatesChanged: 7,
        nextEventTimeDefined: 7,
        nextEventTime: -1.0,
    };
    // SAFETY: a live component and a valid fmi2EventInfo.
    let s = unsafe { fmi2NewDiscreteStates(f.c(), &mut info) };
    (s, info)
}

fn set_time(f: &Fmu, t: f64) -> fmi2Status {
    // SAFETY: a live component.
    unsafe { fmi2SetTime(f.c(), t) }
}

fn set_states(f: &Fmu, x: &[f64]) -> fmi2Status {
    // SAFETY: `x.len()` values.
    unsafe { fmi2SetContinuousStates(f.c(), x.as_ptr(), x.len()) }
}

type VectorFn = unsafe extern "C" fn(fmi2Component, *mut fmi2Real, usize) -> fmi2Status;

fn vector(f: &Fmu, g: VectorFn, n: usize) -> Result<Vec<f64>, fmi2Status> {
    let mut out = vec![0.0; n];
    // SAFETY: `n` writable values.
    let s = unsafe { g(f.c(), out.as_mut_ptr(), n) };
    if s == OK {
        Ok(out)
    } else {
        Err(s)
    }
}

fn states(f: &Fmu) -> Vec<f64> {
    vector(f, fmi2GetContinuousStates, NX).expect("states")
}

fn derivatives(f: &Fmu) -> Vec<f64> {
    vector(f, fmi2GetDerivatives, NX).expect("derivatives")
}

fn indicators(f: &Fmu) -> Vec<f64> {
    vector(f, fmi2GetEventIndicators, NI).expect("event indicators")
}

fn completed(f: &Fmu) -> (fmi2Status, fmi2Boolean, fmi2Boolean) {
    let (mut e, mut t) = (7, 7);
    // SAFETY: valid out-pointers.
    let s = unsafe { fmi2CompletedIntegratorStep(f.c(), fmi2True, &mut e, &mut t) };
    (s, e, t)
}

/// Leads a fresh Model Exchange instance into `target` through legal calls.
fn reach(f: &Fmu, target: State) {
    assert_eq!(f.state(), State::Instantiated);
    if target == State::Instantiated {
        return;
    }
    f.to_init(None);
    if target == State::InitializationMode {
        return;
    }
    assert_eq!(f.exit_init(), OK);
    assert_eq!(f.state(), State::EventMode);
    assert_eq!(new_discrete_states(f).0, OK);
    if target == State::EventMode {
        return;
    }
    assert_eq!(enter_continuous(f), OK);
    assert_eq!(set_time(f, 1e-5), OK);
    if target == State::ContinuousTimeMode {
        return;
    }
    assert_eq!(f.terminate(), OK);
    assert_eq!(f.state(), target);
}

fn in_state(name: &str, target: State) -> Fmu {
    let f = gear(name);
    reach(&f, target);
    f
}

/// Like `abi.rs`: the call returns `status`, one logStatusError message contains `parts`,
/// and the instance is bit-identical before and after.
fn assert_rejected(
    f: &Fmu,
    status: fmi2Status,
    parts: &[&str],
    call: impl FnOnce(&Fmu) -> fmi2Status,
) {
    let before = f.snapshot();
    f.take_log();
    let got = call(f);
    let log = f.take_log();
    assert_eq!(
        got, status,
        "expected {status:?} for {parts:?}; log: {log:#?}"
    );
    let errors: Vec<_> = log
        .iter()
        .filter(|e| e.category == "logStatusError")
        .collect();
    assert_eq!(errors.len(), 1, "one message per refused call: {log:#?}");
    assert!(
        parts.iter().all(|p| errors[0].message.contains(p)),
        "{parts:?} not in {:?}",
        errors[0].message
    );
    assert_eq!(errors[0].format, "%s");
    assert_eq!(
        before,
        f.snapshot(),
        "the rejected call ({parts:?}) changed the instance"
    );
}

/// One state-dependent call with valid arguments, and what it returns where allowed.
struct Call {
    function: Function,
    call: fn(&Fmu) -> fmi2Status,
    when_allowed: fmi2Status,
}

fn calls() -> Vec<Call> {
    use Function::*;
    let c = |function, call: fn(&Fmu) -> fmi2Status, when_allowed| Call {
        function,
        call,
        when_allowed,
    };
    vec![
        c(EnterEventMode, enter_event_mode, OK),
        c(NewDiscreteStates, |f| new_discrete_states(f).0, OK),
        c(EnterContinuousTimeMode, enter_continuous, OK),
        c(CompletedIntegratorStep, |f| completed(f).0, OK),
        c(SetTime, |f| set_time(f, 2e-5), OK),
        c(
            SetContinuousStates,
            |f| {
                // The instance's own start state (readable in every state here).
                let mut x = vec![0.0; NX];
                x[23] = 1.0 / 67.0;
                set_states(f, &x)
            },
            OK,
        ),
        c(
            GetEventIndicators,
            |f| vector(f, fmi2GetEventIndicators, NI).err().unwrap_or(OK),
            OK,
        ),
        c(
            GetContinuousStates,
            |f| vector(f, fmi2GetContinuousStates, NX).err().unwrap_or(OK),
            OK,
        ),
        c(
            GetDerivatives,
            |f| vector(f, fmi2GetDerivatives, NX).err().unwrap_or(OK),
            OK,
        ),
        c(
            GetNominalsOfContinuousStates,
            |f| {
                vector(f, fmi2GetNominalsOfContinuousStates, NX)
                    .err()
                    .unwrap_or(OK)
            },
            OK,
        ),
        c(SetupExperiment, |f| f.setup(0.0, None), OK),
        c(EnterInitializationMode, |f| f.enter_init(), OK),
        c(ExitInitializationMode, |f| f.exit_init(), OK),
        c(Terminate, |f| f.terminate(), OK),
        c(Reset, |f| f.reset(), OK),
        c(
            GetReal,
            |f| f.get_real(&[V::Delta13 as u32]).err().unwrap_or(OK),
            OK,
        ),
        c(
            GetInteger,
            |f| f.get_integer(&[V::Z1 as u32]).err().unwrap_or(OK),
            OK,
        ),
        c(SetReal, |f| f.set_real(&[V::T1 as u32], &[400.0]), OK),
        c(
            SetInteger,
            |f| f.set_integer(&[V::Lyapunov as u32], &[0]),
            OK,
        ),
        c(SetBoolean, |f| f.set_boolean(&[], &[]), OK),
        c(
            GetDirectionalDerivative,
            |f| {
                // SAFETY: counts of 0.
                unsafe {
                    fmi2GetDirectionalDerivative(f.c(), null(), 0, null(), 0, null(), null_mut())
                }
            },
            ERROR,
        ),
        c(DoStep, |f| f.do_step(0.0, 1e-5), OK),
        c(
            GetRealStatus,
            |f| {
                let mut v = 0.0;
                // SAFETY: a valid out-pointer.
                unsafe { fmi2GetRealStatus(f.c(), 2, &mut v) }
            },
            OK,
        ),
        c(
            SetRealInputDerivatives,
            |f| {
                // SAFETY: a count of 0.
                unsafe { fmi2SetRealInputDerivatives(f.c(), null(), 0, null(), null()) }
            },
            ERROR,
        ),
    ]
}

#[test]
fn the_crates_model_exchange_mask_is_the_standards_table() {
    for &f in Function::ALL {
        let of = standard_function(f);
        for s in REACHABLE.iter().chain(&[State::Error]) {
            assert_eq!(
                allowed_in_model_exchange(f, *s),
                oracle::allowed_in(oracle::Interface::ModelExchange, of, standard_state(*s)),
                "{} in {s}",
                f.name()
            );
            assert_eq!(
                allowed(f, *s),
                oracle::allowed_in(oracle::Interface::CoSimulation, of, standard_state(*s)),
                "{} in {s} (Co-Simulation)",
                f.name()
            );
        }
    }
}

#[test]
fn every_call_in_every_reachable_state_follows_the_standard() {
    let mut transitions = 0;
    for state in REACHABLE {
        for call in calls() {
            let function = standard_function(call.function);
            let from = standard_state(state);
            let f = in_state("sm", state);
            let name = call.function.name();
            if oracle::allowed_in(oracle::Interface::ModelExchange, function, from) {
                f.take_log();
                let status = (call.call)(&f);
                assert_eq!(
                    status,
                    call.when_allowed,
                    "{name} in {state}: {:#?}",
                    f.log()
                );
                assert!(!f.logged(&["Illegal call sequence"]), "{name} in {state}");
                if status == OK {
                    let want = match oracle::after_in(
                        oracle::Interface::ModelExchange,
                        function,
                        from,
                        oracle::Status::Ok,
                    ) {
                        oracle::Next::To(next) => next,
                        oracle::Next::Restored => from,
                    };
                    assert_eq!(standard_state(f.state()), want, "{name} in {state}");
                    transitions += 1;
                }
            } else {
                let expected =
                    format!("Illegal call sequence: {name} is not allowed in state {state}");
                assert_rejected(&f, ERROR, &[&expected], |f| (call.call)(f));
            }
        }
    }
    assert!(transitions >= 40, "{transitions}");
}

#[test]
fn functions_of_the_other_interface_are_illegal_calls() {
    let f = in_state("me", State::EventMode);
    assert_rejected(
        &f,
        ERROR,
        &[
            "fmi2DoStep",
            "Co-Simulation",
            "instantiated for Model Exchange",
        ],
        |f| f.do_step(0.0, 1e-5),
    );
    let cs = Fmu::new("cs");
    cs.initialize();
    for (name, call) in [
        (
            "fmi2EnterEventMode",
            enter_event_mode as fn(&Fmu) -> fmi2Status,
        ),
        ("fmi2GetDerivatives", |f: &Fmu| {
            vector(f, fmi2GetDerivatives, NX).err().unwrap_or(OK)
        }),
        ("fmi2SetTime", |f: &Fmu| set_time(f, 0.0)),
    ] {
        assert_rejected(
            &cs,
            ERROR,
            &[name, "Model Exchange", "instantiated for Co-Simulation"],
            call,
        );
    }
}

#[test]
fn the_state_vector_is_the_tables_and_the_derivatives_are_its_rates() {
    let f = in_state("vec", State::EventMode);
    // The states named in the model description, in the order of its Derivatives.
    let names: Vec<&str> = GEAR_INFO.states().map(|(s, _)| s.name).collect();
    assert_eq!(names.len(), NX);
    assert_eq!(&names[9..11], ["delta13", "delta23"]);
    assert_eq!(
        &names[20..25],
        [
            "delta13_rate",
            "delta23_rate",
            "theta3",
            "theta3_rate",
            "phi"
        ]
    );
    let x = states(&f);
    let dx = derivatives(&f);
    for (k, (s, d)) in GEAR_INFO.states().enumerate() {
        assert_eq!(f.get_real(&[s.vr]).expect("state")[0], x[k], "{}", s.name);
        assert_eq!(
            f.get_real(&[d.vr]).expect("derivative")[0],
            dx[k],
            "{}",
            d.name
        );
    }
    // Positions have their rates (in 1/s) as derivatives: der(delta13) = omega_n delta13_rate.
    let wn = f.real(V::OmegaN);
    for (k, (d, rate)) in dx[..11].iter().zip(&x[11..22]).enumerate() {
        assert!(
            (d - wn * rate).abs() <= 1e-12 * wn * rate.abs().max(1e-300),
            "{k}"
        );
    }
    assert_eq!(dx[24], f.real(V::MeshFrequency));
    // The event indicators are the backlash boundaries.
    let b = f.real(V::B);
    assert_eq!(
        indicators(&f),
        vec![x[9] - b, x[9] + b, x[10] - b, x[10] + b]
    );
    let nominals = vector(&f, fmi2GetNominalsOfContinuousStates, NX).expect("nominals");
    assert!(nominals.iter().all(|&n| n == 1.0));
}

/// A small importer: classical RK4 in continuous-time mode, events located by bisection on
/// the indicators and handled in Event Mode; compared with the Co-Simulation FMU's located
/// Gill stepping over ten mesh periods.
#[test]
fn a_simple_importer_integrates_what_cosimulation_steps() {
    let period = PERIOD;
    let f = in_state("rk4", State::EventMode);
    assert_eq!(enter_continuous(&f), OK);
    let h = period / 2048.0;
    let mut t = 0.0;
    let mut x = states(&f);
    let mut z = indicators(&f);
    let mut events = 0;
    let rhs = |x: &[f64]| {
        assert_eq!(set_states(&f, x), OK);
        derivatives(&f)
    };
    let rk4 = |x: &[f64], h: f64| -> Vec<f64> {
        let k1 = rhs(x);
        let y: Vec<f64> = x.iter().zip(&k1).map(|(a, k)| a + 0.5 * h * k).collect();
        let k2 = rhs(&y);
        let y: Vec<f64> = x.iter().zip(&k2).map(|(a, k)| a + 0.5 * h * k).collect();
        let k3 = rhs(&y);
        let y: Vec<f64> = x.iter().zip(&k3).map(|(a, k)| a + h * k).collect();
        let k4 = rhs(&y);
        (0..x.len())
            .map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
            .collect()
    };
    while t < 10.0 * period - 0.5 * h {
        let mut y = rk4(&x, h);
        assert_eq!(set_states(&f, &y), OK);
        let z1 = indicators(&f);
        if z.iter().zip(&z1).any(|(a, b)| (*a > 0.0) != (*b > 0.0)) {
            // Bisect the step to the first sign change, take it, handle the event there.
            let (mut lo, mut hi) = (0.0, h);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                assert_eq!(set_states(&f, &rk4(&x, mid)), OK);
                let zm = indicators(&f);
                if z.iter().zip(&zm).any(|(a, b)| (*a > 0.0) != (*b > 0.0)) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            y = rk4(&x, hi);
            t += hi;
            assert_eq!(set_states(&f, &y), OK);
            assert_eq!(set_time(&f, t), OK);
            assert_eq!(enter_event_mode(&f), OK);
            let (s, info) = new_discrete_states(&f);
            assert_eq!(
                (
                    s,
                    info.newDiscreteStatesNeeded,
                    info.valuesOfContinuousStatesChanged
                ),
                (OK, 0, 0)
            );
            assert_eq!(enter_continuous(&f), OK);
            events += 1;
        } else {
            t += h;
            assert_eq!(set_time(&f, t), OK);
        }
        x = y;
        z = indicators(&f);
        assert_eq!(completed(&f), (OK, fmi2False, fmi2False));
    }
    // Finish exactly on ten periods.
    let y = rk4(&x, 10.0 * period - t);
    assert_eq!(set_states(&f, &y), OK);
    let cs = Fmu::new("cs");
    assert_eq!(cs.set_int(V::StepsPerPeriod, 1024), OK);
    cs.initialize();
    cs.steps(10, period);
    let want = [
        cs.real(V::Delta13),
        cs.real(V::Delta13Rate),
        cs.real(V::Delta23),
        cs.real(V::Delta23Rate),
    ];
    let got = [y[9], y[20], y[10], y[21]];
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-7, "{k}: {g} vs {w}");
    }
    // From rest the meshes come into contact at least once each period.
    assert!(events >= 10, "{events} events");
}

#[test]
fn bad_inputs_are_refused_and_change_nothing() {
    let f = in_state("bad", State::ContinuousTimeMode);
    let x = states(&f);
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetContinuousStates", "nx = 24", "25 continuous states"],
        |f| set_states(f, &x[..24]),
    );
    let mut nan = x.clone();
    nan[9] = f64::NAN;
    assert_rejected(&f, ERROR, &["x[9] (delta13) = NaN is not finite"], |f| {
        set_states(f, &nan)
    });
    let mut huge = x.clone();
    huge[0] = 1e300;
    assert_rejected(
        &f,
        ERROR,
        &["would not be a finite number", "nothing was changed"],
        |f| set_states(f, &huge),
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetContinuousStates", "argument x is NULL"],
        |f| {
            // SAFETY: NULL with a count, refused before any read.
            unsafe { fmi2SetContinuousStates(f.c(), null(), NX) }
        },
    );
    assert_rejected(&f, ERROR, &["fmi2GetDerivatives", "nx = 3"], |f| {
        vector(f, fmi2GetDerivatives, 3).err().unwrap_or(OK)
    });
    assert_rejected(
        &f,
        ERROR,
        &["fmi2GetEventIndicators", "ni = 25", "4 event indicators"],
        |f| vector(f, fmi2GetEventIndicators, NX).err().unwrap_or(OK),
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2SetTime", "time = NaN s must be finite"],
        |f| set_time(f, f64::NAN),
    );
    assert_rejected(
        &f,
        ERROR,
        &["fmi2CompletedIntegratorStep", "enterEventMode is NULL"],
        |f| {
            let mut t = 0;
            // SAFETY: NULL and a valid out-pointer.
            unsafe { fmi2CompletedIntegratorStep(f.c(), fmi2True, null_mut(), &mut t) }
        },
    );
    // A tunable parameter waits for Event Mode; the inputs may be set now.
    assert_rejected(
        &f,
        ERROR,
        &[
            "omega cannot be set in state ContinuousTimeMode",
            "Event Mode",
        ],
        |f| f.set(V::Omega, 1.1),
    );
    assert_eq!(f.set(V::T1, 410.0), OK);
    // The same out-of-range message as in Co-Simulation.
    let cs = Fmu::new("cs");
    cs.initialize();
    let message = |f: &Fmu| {
        f.take_log();
        assert_eq!(f.set(V::Xi, -1.0), ERROR);
        f.take_log().pop().expect("a message").message
    };
    assert_eq!(enter_event_mode(&f), OK);
    assert_eq!(message(&f), message(&cs));
    assert_eq!(message(&f), "xi = -1 is out of range: allowed [0, inf)");
}

#[test]
fn settings_that_need_the_fmus_own_stepper_are_refused_in_model_exchange() {
    let f = gear("settings");
    for (vr, v, parts) in [
        (
            V::Lyapunov,
            1,
            vec!["lyapunov = 1", "not run", "allowed in Model Exchange: 0"],
        ),
        (
            V::EnsembleSize,
            4,
            vec!["ensemble_size = 4", "allowed in Model Exchange: 1"],
        ),
        (
            V::MemberVr1,
            23,
            vec!["member_vr[1] = 23", "allowed in Model Exchange: 0"],
        ),
    ] {
        assert_rejected(&f, ERROR, &parts, |f| f.set_int(vr, v));
    }
    for (vr, name) in [
        (V::EnergyBalance, "energy_balance = true"),
        (V::RecordPoincare, "record_poincare = true"),
    ] {
        assert_rejected(
            &f,
            ERROR,
            &[name, "allowed in Model Exchange: false"],
            |f| f.set_boolean(&[vr as u32], &[fmi2True]),
        );
    }
    // The same values are fine in Co-Simulation.
    let cs = Fmu::new("cs");
    assert_eq!(cs.set_int(V::Lyapunov, 1), OK);
}

#[test]
fn fmu_states_restore_within_model_exchange_only() {
    let f = in_state("save", State::ContinuousTimeMode);
    let mut x = states(&f);
    x[24] = 40.0; // the importer's mesh phase, not wrapped
    assert_eq!(set_states(&f, &x), OK);
    let saved = f.get_state();
    let bytes = f.serialize(saved);
    let g = in_state("restore", State::EventMode);
    assert_eq!(g.set_state(saved), OK);
    assert_eq!(g.state(), State::ContinuousTimeMode);
    assert_eq!(states(&g), x);
    assert_eq!(g.real(V::Phase), combining_gear::model::wrap_tau(40.0));
    // Not into a Co-Simulation instance.
    let cs = Fmu::new("cs");
    assert_rejected(
        &cs,
        ERROR,
        &["saved by an instance of Model Exchange", "Co-Simulation"],
        |c| {
            let mut h: fmi2FMUstate = null_mut();
            // SAFETY: `bytes` holds its length; a valid out-slot.
            unsafe { fmi2DeSerializeFMUstate(c.c(), bytes.as_ptr().cast(), bytes.len(), &mut h) }
        },
    );
}

#[test]
fn spur_gear_pair_in_model_exchange() {
    let f = Fmu::with_args(&me_args("spur", &SPUR_INFO.guid()));
    f.to_init(None);
    assert_eq!(f.exit_init(), OK);
    let x = vector(&f, fmi2GetContinuousStates, 3).expect("states");
    let dx = vector(&f, fmi2GetDerivatives, 3).expect("derivatives");
    assert_eq!(dx[0], x[1]);
    assert_eq!(dx[2], 0.8);
    let z = vector(&f, fmi2GetEventIndicators, 2).expect("indicators");
    assert_eq!(z, vec![x[0] - 1.0, x[0] + 1.0]);
    // (The snapshot of `assert_rejected` reads CombiningGear's variables.)
    f.take_log();
    assert_eq!(vector(&f, fmi2GetEventIndicators, 4), Err(ERROR));
    assert!(
        f.logged(&["fmi2GetEventIndicators", "ni = 4", "SpurGearPair has 2"]),
        "{:#?}",
        f.log()
    );
    let names: Vec<&str> = SPUR_INFO.states().map(|(s, _)| s.name).collect();
    assert_eq!(names, ["x", "x_rate", "phi"]);
}
