//! The FMI 2.0 Model Exchange ABI, in-process: every export called directly, as an importer
//! would, on instances instantiated with `fmi2ModelExchange` of the gear models, the partners
//! Motor and Shaft, and Load (no continuous states: every vector of length 0).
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

/// The rows of a Model Exchange call table that name no variable of the model: the vector
/// functions with `NX` continuous states and `NI` event indicators, the life cycle, an
/// empty `fmi2SetBoolean`, `fmi2GetDirectionalDerivative` with counts of 0 (returning
/// `directional` where it is legal), `fmi2DoStep` and `fmi2GetRealStatus`; then the
/// model's own `rows`.
fn model_exchange_calls<const NX: usize, const NI: usize>(
    directional: fmi2Status,
    rows: Vec<Call>,
) -> Vec<Call> {
    use Function::*;
    let c = Call::new;
    let mut calls = vec![
        c(EnterEventMode, enter_event_mode, OK),
        c(NewDiscreteStates, |f| new_discrete_states(f).0, OK),
        c(EnterContinuousTimeMode, enter_continuous, OK),
        c(CompletedIntegratorStep, |f| completed(f).0, OK),
        c(SetTime, |f| set_time(f, 2e-5), OK),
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
        c(SetBoolean, |f| f.set_boolean(&[], &[]), OK),
        c(
            GetDirectionalDerivative,
            |f| {
                // SAFETY: counts of 0.
                unsafe {
                    fmi2GetDirectionalDerivative(f.c(), null(), 0, null(), 0, null(), null_mut())
                }
            },
            directional,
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
    ];
    calls.extend(rows);
    calls
}

/// The call table of CombiningGear.
fn calls() -> Vec<Call> {
    use Function::*;
    let c = Call::new;
    model_exchange_calls::<NX, NI>(
        OK,
        vec![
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
            c(
                SetRealInputDerivatives,
                |f| {
                    // SAFETY: a count of 0.
                    unsafe { fmi2SetRealInputDerivatives(f.c(), null(), 0, null(), null()) }
                },
                ERROR,
            ),
        ],
    )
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

/// Every call of `calls` in every reachable state of a fresh instance from `make`: where
/// the standard allows it, what the row says it returns and the state the oracle says
/// follows; elsewhere an illegal call, refused once and changing nothing. Returns the number
/// of successful transitions checked.
fn check_every_call_in_every_state(make: fn(&str) -> Fmu, calls: fn() -> Vec<Call>) -> usize {
    let mut transitions = 0;
    for state in REACHABLE {
        for call in calls() {
            let function = standard_function(call.function);
            let from = standard_state(state);
            let f = make("sm");
            reach(&f, state);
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
                assert_rejected_once(&f, ERROR, &[&expected], |f| (call.call)(f));
            }
        }
    }
    transitions
}

#[test]
fn every_call_in_every_reachable_state_follows_the_standard() {
    let transitions = check_every_call_in_every_state(gear, calls);
    assert!(transitions >= 40, "{transitions}");
}

#[test]
fn functions_of_the_other_interface_are_illegal_calls() {
    let f = in_state("me", State::EventMode);
    assert_rejected_once(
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
        assert_rejected_once(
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
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2SetContinuousStates", "nx = 24", "25 continuous states"],
        |f| set_states(f, &x[..24]),
    );
    let mut nan = x.clone();
    nan[9] = f64::NAN;
    assert_rejected_once(&f, ERROR, &["x[9] (delta13) = NaN is not finite"], |f| {
        set_states(f, &nan)
    });
    let mut huge = x.clone();
    huge[0] = 1e300;
    assert_rejected_once(
        &f,
        ERROR,
        &["would not be a finite number", "nothing was changed"],
        |f| set_states(f, &huge),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2SetContinuousStates", "argument x is NULL"],
        |f| {
            // SAFETY: NULL with a count, refused before any read.
            unsafe { fmi2SetContinuousStates(f.c(), null(), NX) }
        },
    );
    assert_rejected_once(&f, ERROR, &["fmi2GetDerivatives", "nx = 3"], |f| {
        vector(f, fmi2GetDerivatives, 3).err().unwrap_or(OK)
    });
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2GetEventIndicators", "ni = 25", "4 event indicators"],
        |f| vector(f, fmi2GetEventIndicators, NX).err().unwrap_or(OK),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2SetTime", "time = NaN s must be finite"],
        |f| set_time(f, f64::NAN),
    );
    assert_rejected_once(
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
    assert_rejected_once(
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
        assert_rejected_once(&f, ERROR, &parts, |f| f.set_int(vr, v));
    }
    for (vr, name) in [
        (V::EnergyBalance, "energy_balance = true"),
        (V::RecordPoincare, "record_poincare = true"),
    ] {
        assert_rejected_once(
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
    assert_rejected_once(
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

// ---------------------------------------------------------------------------------------
// Directional derivatives (the Jacobian of the derivatives)
// ---------------------------------------------------------------------------------------

/// `fmi2GetDirectionalDerivative` with the given unknowns, knowns and seed.
fn directional(
    f: &Fmu,
    unknowns: &[u32],
    knowns: &[u32],
    dv: &[f64],
) -> Result<Vec<f64>, fmi2Status> {
    let mut out = vec![f64::NAN; unknowns.len()];
    // SAFETY: the arrays have the counts given.
    let s = unsafe {
        fmi2GetDirectionalDerivative(
            f.c(),
            unknowns.as_ptr(),
            unknowns.len(),
            knowns.as_ptr(),
            knowns.len(),
            dv.as_ptr(),
            out.as_mut_ptr(),
        )
    };
    if s == OK {
        Ok(out)
    } else {
        Err(s)
    }
}

/// The Jacobian through `fmi2GetDirectionalDerivative`, one column per state, and the
/// central difference quotients of `fmi2GetDerivatives` through
/// `fmi2SetContinuousStates` at the instance's state (left unchanged). Rows are the
/// derivatives, in state order.
fn jacobians(
    f: &Fmu,
    info: &combining_gear::variables::ModelInfo,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let ders: Vec<u32> = info.states().map(|(_, d)| d.vr).collect();
    let xs: Vec<u32> = info.states().map(|(s, _)| s.vr).collect();
    let n = xs.len();
    let x0 = vector(f, fmi2GetContinuousStates, n).expect("states");
    let (mut analytic, mut difference) = (vec![], vec![]);
    for j in 0..n {
        analytic.push(directional(f, &ders, &xs[j..=j], &[1.0]).expect("column"));
        let h = 1e-6;
        let mut plus = x0.clone();
        plus[j] += h;
        let mut minus = x0.clone();
        minus[j] -= h;
        assert_eq!(set_states(f, &plus), OK);
        let fp = vector(f, fmi2GetDerivatives, n).expect("derivatives");
        assert_eq!(set_states(f, &minus), OK);
        let fm = vector(f, fmi2GetDerivatives, n).expect("derivatives");
        difference.push((0..n).map(|i| (fp[i] - fm[i]) / (2.0 * h)).collect());
        assert_eq!(set_states(f, &x0), OK);
    }
    (analytic, difference)
}

/// A refusable `fmi2GetDirectionalDerivative` call, for [`assert_rejected_once`].
fn dd_call<'a>(u: &'a [u32], k: &'a [u32], dv: &'a [f64]) -> impl FnOnce(&Fmu) -> fmi2Status + 'a {
    move |f: &Fmu| directional(f, u, k, dv).err().unwrap_or(OK)
}

/// Largest difference between the analytic and difference Jacobians, relative to
/// `scale` (the size of the entries, for the rounding of the quotients).
fn largest_difference(analytic: &[Vec<f64>], difference: &[Vec<f64>], scale: f64) -> f64 {
    let mut worst: f64 = 0.0;
    for (a, d) in analytic.iter().zip(difference) {
        for (x, y) in a.iter().zip(d) {
            assert!(x.is_finite(), "{a:?}");
            worst = worst.max((x - y).abs() / scale);
        }
    }
    worst
}

/// A CombiningGear state with deflections `delta` and mesh phase `phi`, the rest a fixed
/// spread of small values (every column of the Jacobian matters).
fn gear_point(x0: &[f64], delta: [f64; 2], phi: f64) -> Vec<f64> {
    let mut x = x0.to_vec();
    for (i, v) in x.iter_mut().enumerate().take(22) {
        *v = 0.01 * ((i as f64) * 0.7).sin();
    }
    x[9] = delta[0];
    x[10] = delta[1];
    x[20] = 0.05;
    x[21] = -0.03;
    x[24] = phi;
    x
}

#[test]
fn gear_directional_derivatives_match_difference_quotients_in_every_contact_mode() {
    // b = 0.093: both meshes in contact (drive and back side), one in the gap, both out.
    let modes = [
        ([0.25, 0.3], "both in contact"),
        ([-0.2, 0.18], "back side and drive side"),
        ([0.25, 0.01], "mesh 2-3 in the gap"),
        ([0.05, -0.04], "both in the gap"),
    ];
    let mut worst: f64 = 0.0;
    for excitation in [1, 2] {
        let f = gear("jacobian");
        f.to_init(None);
        assert_eq!(f.set_integer(&[V::Excitation as u32], &[excitation]), OK);
        assert_eq!(f.exit_init(), OK);
        assert_eq!(new_discrete_states(&f).0, OK);
        assert_eq!(enter_continuous(&f), OK);
        let x0 = states(&f);
        for (delta, what) in modes {
            for phi in [0.3, 2.0, 4.5, 13.0] {
                assert_eq!(set_states(&f, &gear_point(&x0, delta, phi)), OK);
                let (a, d) = jacobians(&f, &GEAR_INFO);
                // Entries are up to ~1e9 1/s (ωₙ² times the mesh stiffness terms).
                let scale = a.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
                let e = largest_difference(&a, &d, scale);
                assert!(
                    e < 1e-8,
                    "excitation {excitation}, {what}, phi = {phi}: relative difference {e:e}"
                );
                worst = worst.max(e);
                // The mesh phase column is not zero: the stiffness and error terms.
                assert!(
                    a[24][20].abs() > 1e-6 * scale,
                    "{what}: d der(delta13_rate)/d phi"
                );
            }
        }
    }
    println!("CombiningGear: largest |J - central difference| / max|J| = {worst:.1e}");
}

#[test]
fn gear_directional_derivatives_by_the_torques_are_exact_and_combine_linearly() {
    let f = in_state("torques", State::ContinuousTimeMode);
    let x0 = states(&f);
    assert_eq!(set_states(&f, &gear_point(&x0, [0.25, 0.01], 1.0)), OK);
    let ders: Vec<u32> = GEAR_INFO.states().map(|(_, d)| d.vr).collect();
    for (input, t0) in [(V::T1, 400.0), (V::T2, 400.0), (V::TL, 2330.4348)] {
        let a = directional(&f, &ders, &[input as u32], &[1.0]).expect("input column");
        let h = 1.0;
        assert_eq!(f.set_real(&[input as u32], &[t0 + h]), OK);
        let fp = derivatives(&f);
        assert_eq!(f.set_real(&[input as u32], &[t0 - h]), OK);
        let fm = derivatives(&f);
        assert_eq!(f.set_real(&[input as u32], &[t0]), OK);
        let scale = a.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
        for i in 0..NX {
            let d = (fp[i] - fm[i]) / (2.0 * h);
            assert!(
                (a[i] - d).abs() <= 1e-7 * scale,
                "{input:?}: row {i}: {} vs {d}",
                a[i]
            );
        }
        assert!(scale > 1e-3, "{input:?} moves the derivatives");
    }
    // One call with several knowns is the sum of the columns.
    let xs: Vec<u32> = GEAR_INFO.states().map(|(s, _)| s.vr).collect();
    let knowns = [xs[9], xs[24], V::T1 as u32, xs[20]];
    let seed = [0.5, -2.0, 3.0, 0.25];
    let combined = directional(&f, &ders, &knowns, &seed).expect("combined");
    let mut sum = [0.0; NX];
    for (k, s) in knowns.iter().zip(seed) {
        let col = directional(&f, &ders, &[*k], &[1.0]).expect("column");
        for i in 0..NX {
            sum[i] += s * col[i];
        }
    }
    for i in 0..NX {
        assert!(
            (combined[i] - sum[i]).abs() <= 1e-12 * sum[i].abs().max(1.0),
            "row {i}"
        );
    }
    // A subset of unknowns, in any order, is those rows.
    let rows = [ders[20], ders[0], ders[24]];
    let some = directional(&f, &rows, &knowns, &seed).expect("rows");
    assert_eq!(some, vec![combined[20], combined[0], combined[24]]);
}

#[test]
fn gear_directional_derivative_on_a_boundary_is_the_gaps_one_sided_value() {
    let f = in_state("boundary", State::ContinuousTimeMode);
    let x0 = states(&f);
    let b = 0.093;
    let ders: Vec<u32> = GEAR_INFO.states().map(|(_, d)| d.vr).collect();
    let d13 = GEAR_INFO
        .states()
        .nth(9)
        .map(|(s, _)| s.vr)
        .expect("delta13");
    let column = |f: &Fmu, delta: f64| {
        assert_eq!(set_states(f, &gear_point(&x0, [delta, 0.25], 0.7)), OK);
        directional(f, &ders, &[d13], &[1.0]).expect("column")
    };
    let on = column(&f, b);
    let gap = column(&f, b - 1e-3);
    let contact = column(&f, b + 1e-3);
    assert_eq!(on, gap, "on Δ13 = b: the slope of the gap");
    assert_ne!(on, contact);
    let on = column(&f, -b);
    assert_eq!(
        on,
        column(&f, -b + 1e-3),
        "on Δ13 = −b: the slope of the gap"
    );
}

#[test]
fn spur_directional_derivatives_match_difference_quotients() {
    let f = Fmu::with_args(&me_args("spur-jacobian", &SPUR_INFO.guid()));
    f.to_init(None);
    assert_eq!(f.exit_init(), OK);
    assert_eq!(new_discrete_states(&f).0, OK);
    assert_eq!(enter_continuous(&f), OK);
    let mut worst: f64 = 0.0;
    for x in [1.6, -1.4, 0.3] {
        for phi in [0.2, 1.9, 5.0, 20.0] {
            assert_eq!(set_states(&f, &[x, 0.4, phi]), OK);
            let (a, d) = jacobians(&f, &SPUR_INFO);
            let e = largest_difference(&a, &d, 1.0);
            assert!(e < 1e-8, "x = {x}, phi = {phi}: {e:e}");
            worst = worst.max(e);
            // d x'' / d x: −(1 + α cos φ) in contact, 0 in the gap.
            assert_eq!(a[0][1] == 0.0, x.abs() < 1.0, "x = {x}");
        }
    }
    println!("SpurGearPair: largest |J - central difference| = {worst:.1e}");
}

#[test]
fn directional_derivative_refusals_name_the_argument_and_change_nothing() {
    let f = in_state("dd-refusals", State::ContinuousTimeMode);
    let ders: Vec<u32> = GEAR_INFO.states().map(|(_, d)| d.vr).collect();
    let xs: Vec<u32> = GEAR_INFO.states().map(|(s, _)| s.vr).collect();
    let mut out = [0.0; 2];

    assert_rejected_once(
        &f,
        ERROR,
        &[
            "vUnknown_ref[1]",
            "(omega)",
            "not the derivative of a continuous state",
        ],
        dd_call(&[ders[0], V::Omega as u32], &[xs[0]], &[1.0]),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &["vUnknown_ref[0]", "4294967", "no variable"],
        dd_call(&[u32::MAX - 1], &[xs[0]], &[1.0]),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &[
            "vKnown_ref[0]",
            "(omega)",
            "neither a continuous state nor a Real input",
            "TL",
        ],
        dd_call(&[ders[0]], &[V::Omega as u32], &[1.0]),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &["vKnown_ref[0]", "(der(delta13))"],
        dd_call(&[ders[0]], &[ders[9]], &[1.0]),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &["dvKnown[1] = NaN", "(for phi)", "not finite"],
        dd_call(&[ders[0]], &[xs[0], xs[24]], &[1.0, f64::NAN]),
    );
    // SAFETY: NULL with a count: refused before any read.
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2GetDirectionalDerivative", "vUnknown_ref"],
        |f| unsafe {
            fmi2GetDirectionalDerivative(
                f.c(),
                null(),
                1,
                xs.as_ptr(),
                1,
                [1.0].as_ptr(),
                out.as_mut_ptr(),
            )
        },
    );
    // SAFETY: as above.
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2GetDirectionalDerivative", "dvUnknown"],
        |f| unsafe {
            fmi2GetDirectionalDerivative(
                f.c(),
                ders.as_ptr(),
                1,
                xs.as_ptr(),
                1,
                [1.0].as_ptr(),
                null_mut(),
            )
        },
    );
    // A refused call writes nothing.
    let mut written = [7.0; 2];
    // SAFETY: valid arrays of the counts given.
    let s = unsafe {
        fmi2GetDirectionalDerivative(
            f.c(),
            [ders[0], 0].as_ptr(),
            2,
            xs.as_ptr(),
            1,
            [1.0].as_ptr(),
            written.as_mut_ptr(),
        )
    };
    assert_eq!((s, written), (ERROR, [7.0; 2]));
    // Empty lists are a legal call that computes nothing.
    assert_eq!(directional(&f, &[], &[], &[]), Ok(vec![]));
    // Before initialization: an illegal call, named as such.
    let g = gear("dd-instantiated");
    assert_rejected_once(
        &g,
        ERROR,
        &["fmi2GetDirectionalDerivative", "Illegal call sequence"],
        dd_call(&[ders[0]], &[xs[0]], &[1.0]),
    );
    // Co-Simulation does not provide it.
    let cs = Fmu::new("dd-cs");
    cs.to_init(None);
    assert_eq!(cs.exit_init(), OK);
    assert_rejected_once(
        &cs,
        ERROR,
        &[
            "fmi2GetDirectionalDerivative",
            "providesDirectionalDerivative is false in Co-Simulation",
        ],
        dd_call(&[ders[0]], &[xs[0]], &[1.0]),
    );
}

// ---------------------------------------------------------------------------------------
// The drivetrain partners Motor and Shaft
// ---------------------------------------------------------------------------------------

use combining_gear::partners::motor::{MotorVar, MOTOR_INFO};
use combining_gear::partners::shaft::{ShaftVar, SHAFT_INFO};
use combining_gear::variables::ModelInfo;

/// A partner instance of Model Exchange (`me`) or Co-Simulation with the Real `settings`
/// set before initialization, initialized (and in Continuous-Time Mode for `me`).
fn partner(info: &ModelInfo, me: bool, settings: &[(u32, f64)]) -> Fmu {
    let mut a = me_args(info.identifier, &info.guid());
    if !me {
        a.fmu_type = fmi2CoSimulation;
    }
    let f = Fmu::with_args(&a);
    f.to_init(None);
    for &(vr, x) in settings {
        assert_eq!(f.set_real(&[vr], &[x]), OK, "vr {vr}");
    }
    assert_eq!(f.exit_init(), OK);
    if me {
        assert_eq!(new_discrete_states(&f).0, OK);
        assert_eq!(enter_continuous(&f), OK);
    }
    f
}

/// The importer's classical RK4 on `fmi2GetDerivatives` (with `fmi2SetTime`) over `n`
/// steps of `h` from time `t0`.
fn importer_rk4(f: &Fmu, nx: usize, t0: f64, h: f64, n: usize) {
    let rate = |t: f64, x: &[f64]| -> Vec<f64> {
        assert_eq!(set_time(f, t), OK);
        assert_eq!(set_states(f, x), OK);
        vector(f, fmi2GetDerivatives, nx).expect("derivatives")
    };
    let mut x = vector(f, fmi2GetContinuousStates, nx).expect("states");
    for k in 0..n {
        let t = t0 + k as f64 * h;
        let at =
            |k: &[f64], c: f64| -> Vec<f64> { x.iter().zip(k).map(|(x, k)| x + c * k).collect() };
        let k1 = rate(t, &x);
        let k2 = rate(t + h / 2.0, &at(&k1, h / 2.0));
        let k3 = rate(t + h / 2.0, &at(&k2, h / 2.0));
        let k4 = rate(t + h, &at(&k3, h));
        x = (0..nx)
            .map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
            .collect();
    }
    assert_eq!(set_time(f, t0 + n as f64 * h), OK);
    assert_eq!(set_states(f, &x), OK);
    assert_eq!(completed(f).0, OK);
}

/// The motor away from equilibrium: w below the set-point on the ramp, the torque unsettled.
fn motor_settings() -> Vec<(u32, f64)> {
    vec![
        (MotorVar::W as u32, 1000.0),
        (MotorVar::T as u32, 300.0),
        (MotorVar::TRampStart as u32, 0.0),
    ]
}

fn shaft_settings() -> Vec<(u32, f64)> {
    vec![(ShaftVar::TA as u32, 500.0), (ShaftVar::WB as u32, 1000.0)]
}

#[test]
fn partners_in_model_exchange_integrate_what_cosimulation_steps() {
    // The importer's RK4 at the substep of the FMU's own RK4 repeats its arithmetic: the
    // same numbers up to the rounding of the different call path.
    // (Motor: 4 substeps of T_lag/8 per 1 ms; Shaft: 2 per 0.1 ms at ωn + d/J_a = 1564 1/s.)
    for (info, settings, nx, (h, per), outputs) in [
        (
            &MOTOR_INFO,
            motor_settings(),
            2,
            (1e-3, 4),
            vec![
                MotorVar::I as u32,
                MotorVar::T as u32,
                MotorVar::WRef as u32,
            ],
        ),
        (
            &SHAFT_INFO,
            shaft_settings(),
            6,
            (1e-4, 2),
            (20..=28).collect::<Vec<u32>>(),
        ),
    ] {
        let names: Vec<&str> = info.states().map(|(s, _)| s.name).collect();
        assert_eq!(names.len(), nx, "{names:?}");
        let me = partner(info, true, &settings);
        let cs = partner(info, false, &settings);
        let mut worst: f64 = 0.0;
        for k in 0..50 {
            assert_eq!(cs.step(h), OK);
            importer_rk4(&me, nx, k as f64 * h, h / per as f64, per);
            let (a, b) = (
                me.get_real(&outputs).expect("me"),
                cs.get_real(&outputs).expect("cs"),
            );
            for (x, y) in a.iter().zip(&b) {
                worst = worst.max((x - y).abs() / y.abs().max(1.0));
            }
        }
        println!(
            "{}: largest relative |ME - CS| over 50 steps = {worst:.1e}",
            info.identifier
        );
        assert!(worst < 1e-12, "{}: {worst:e}", info.identifier);
    }
}

#[test]
fn partner_derivatives_are_their_equations() {
    let f = partner(&MOTOR_INFO, true, &motor_settings());
    assert_eq!(set_time(&f, 1.0), OK);
    assert_eq!(set_states(&f, &[350.0, 320.0]), OK);
    let w_ref = 1088.68 + (1507.40 - 1088.68) * 1.0 / 2.05;
    let e = w_ref - 1000.0;
    let dx = vector(&f, fmi2GetDerivatives, 2).expect("derivatives");
    assert!((dx[0] - 40.0 * e).abs() < 1e-9, "{dx:?}");
    assert!(
        (dx[1] - (2.0 * e + 350.0 - 320.0) / 2e-3).abs() < 1e-6,
        "{dx:?}"
    );
    assert_eq!(
        f.get_real(&[MotorVar::WRef as u32]).expect("w_ref")[0],
        w_ref
    );
    assert_eq!(
        f.get_real(&[MotorVar::DerI as u32, MotorVar::DerT as u32])
            .expect("der"),
        dx
    );
    // Beyond the limit and driving further: the hold (I' = 0) and the clip.
    assert_eq!(set_states(&f, &[2000.0, 320.0]), OK);
    let dx = vector(&f, fmi2GetDerivatives, 2).expect("derivatives");
    assert_eq!(dx, vec![0.0, (1000.0 - 320.0) / 2e-3]);
    assert_eq!(vector(&f, fmi2GetEventIndicators, 0), Ok(vec![]));

    let f = partner(&SHAFT_INFO, true, &shaft_settings());
    let x = [1010.0, 0.03, 2.0, 5.0, 7.0, 9.0];
    assert_eq!(set_states(&f, &x), OK);
    let dx = vector(&f, fmi2GetDerivatives, 6).expect("derivatives");
    let (k, d, j) = (2e4, 1.5, 0.01);
    let slip = x[0] - 1000.0;
    let tb = k * x[1] + d * slip;
    let want = [
        (500.0 - tb) / j,
        slip,
        x[0],
        d * slip * slip,
        500.0 * x[0],
        tb * 1000.0,
    ];
    for i in 0..6 {
        assert!(
            (dx[i] - want[i]).abs() <= 1e-12 * want[i].abs(),
            "{i}: {dx:?} vs {want:?}"
        );
    }
    let names: Vec<&str> = SHAFT_INFO.states().map(|(s, _)| s.name).collect();
    assert_eq!(
        names,
        [
            "w_a",
            "phi",
            "theta_a",
            "dissipated_energy",
            "work_a",
            "work_b"
        ]
    );
}

/// Central difference quotients of the derivatives by the Real input `vr` at `u0`.
fn input_column(f: &Fmu, vr: u32, u0: f64, nx: usize, h: f64) -> Vec<f64> {
    assert_eq!(f.set_real(&[vr], &[u0 + h]), OK);
    let fp = vector(f, fmi2GetDerivatives, nx).expect("derivatives");
    assert_eq!(f.set_real(&[vr], &[u0 - h]), OK);
    let fm = vector(f, fmi2GetDerivatives, nx).expect("derivatives");
    assert_eq!(f.set_real(&[vr], &[u0]), OK);
    (0..nx).map(|i| (fp[i] - fm[i]) / (2.0 * h)).collect()
}

#[test]
fn partner_directional_derivatives_match_difference_quotients() {
    // Motor: inside the limit, on the hold, and clipped without the hold.
    let f = partner(&MOTOR_INFO, true, &motor_settings());
    let ders = [MotorVar::DerI as u32, MotorVar::DerT as u32];
    let mut worst: f64 = 0.0;
    for x in [[350.0, 320.0], [2000.0, 320.0], [-3000.0, 320.0]] {
        assert_eq!(set_states(&f, &x), OK);
        let (a, d) = jacobians(&f, &MOTOR_INFO);
        worst = worst.max(largest_difference(&a, &d, 1.0 / 2e-3));
        let dw = directional(&f, &ders, &[MotorVar::W as u32], &[1.0]).expect("by w");
        let q = input_column(&f, MotorVar::W as u32, 1000.0, 2, 1e-3);
        worst = worst.max(largest_difference(&[dw], &[q], 2.0 / 2e-3));
    }
    println!("Motor: largest |J - central difference| / (Kp/T_lag) = {worst:.1e}");
    // The field is piecewise linear: the quotients are exact but for their rounding,
    // about 1e-16 |x'| / 1e-6 (measured 6.9e-8); a wrong branch would be off by O(1).
    assert!(worst < 1e-6, "{worst:e}");

    // Shaft: the polynomial field, states and both inputs.
    let f = partner(&SHAFT_INFO, true, &shaft_settings());
    assert_eq!(set_states(&f, &[1010.0, 0.03, 2.0, 5.0, 7.0, 9.0]), OK);
    let ders: Vec<u32> = SHAFT_INFO.states().map(|(_, d)| d.vr).collect();
    let (a, d) = jacobians(&f, &SHAFT_INFO);
    let mut worst = largest_difference(&a, &d, 2e6);
    for (vr, u0) in [(ShaftVar::TA as u32, 500.0), (ShaftVar::WB as u32, 1000.0)] {
        let dd = directional(&f, &ders, &[vr], &[1.0]).expect("by an input");
        let q = input_column(&f, vr, u0, 6, 1e-3);
        worst = worst.max(largest_difference(&[dd], &[q], 2e6));
    }
    println!("Shaft: largest |J - central difference| / 2e6 = {worst:.1e}");
    assert!(worst < 1e-9, "{worst:e}");
}

#[test]
fn partner_call_sequences_and_refusals() {
    for (info, settings, nx) in [
        (&MOTOR_INFO, motor_settings(), 2),
        (&SHAFT_INFO, shaft_settings(), 6),
    ] {
        let id = info.identifier;
        let f = partner(info, true, &settings);
        let x0 = vector(&f, fmi2GetContinuousStates, nx).expect("states");
        // Co-Simulation's step on a Model Exchange instance: illegal.
        assert_eq!(f.do_step(0.0, 1e-3), ERROR, "{id}");
        // Wrong count, non-finite state, non-finite time: refused, nothing changed.
        let f = partner(info, true, &settings);
        assert_eq!(
            vector(&f, fmi2GetContinuousStates, nx + 1),
            Err(ERROR),
            "{id}"
        );
        assert!(
            f.logged(&[&format!("{id} has {nx}")]),
            "{id}: {:#?}",
            f.log()
        );
        let mut bad = x0.clone();
        bad[nx - 1] = f64::NAN;
        assert_eq!(set_states(&f, &bad), ERROR, "{id}");
        assert!(
            f.logged(&["is not finite", "nothing was changed"]),
            "{:#?}",
            f.log()
        );
        assert_eq!(vector(&f, fmi2GetContinuousStates, nx).expect("states"), x0);
        let mut huge = x0.clone();
        // Motor: T' = (clip(u) − T)/T_lag overflows; Shaft: the energy ½ J_a w_a² does.
        huge[if nx == 2 { 1 } else { 0 }] = 1e308;
        assert_eq!(set_states(&f, &huge), ERROR, "{id}: an output overflows");
        assert_eq!(vector(&f, fmi2GetContinuousStates, nx).expect("states"), x0);
        assert_ne!(set_time(&f, f64::INFINITY), OK, "{id}");
        // A fixed parameter after initialization: refused as in Co-Simulation.
        assert_ne!(f.set_real(&[1], &[0.5]), OK, "{id}");
        // Set states only in Continuous-Time Mode.
        assert_eq!(enter_event_mode(&f), OK);
        assert_eq!(set_states(&f, &x0), ERROR, "{id}: in Event Mode");
        assert_eq!(enter_continuous(&f), OK);
        // A saved state restores the continuous states (and the time of the motor).
        let mut x1 = x0.clone();
        x1[0] += 1.0;
        assert_eq!(set_time(&f, 0.5), OK);
        assert_eq!(set_states(&f, &x1), OK);
        let dx1 = vector(&f, fmi2GetDerivatives, nx).expect("derivatives");
        let saved = f.get_state();
        assert_eq!(set_time(&f, 0.7), OK);
        assert_eq!(set_states(&f, &x0), OK);
        assert_eq!(f.set_state(saved), OK);
        assert_eq!(vector(&f, fmi2GetContinuousStates, nx).expect("states"), x1);
        assert_eq!(
            vector(&f, fmi2GetDerivatives, nx).expect("derivatives"),
            dx1,
            "{id}"
        );
        assert_eq!(f.terminate(), OK);
        assert_eq!(set_states(&f, &x0), ERROR, "{id}: after termination");
    }
}

// ---------------------------------------------------------------------------------------
// Load: Model Exchange without continuous states
// ---------------------------------------------------------------------------------------

use combining_gear::partners::load::{LoadVar, LOAD_INFO};

/// A new Load instance of Model Exchange.
fn load(name: &str) -> Fmu {
    Fmu::with_args(&me_args(name, &LOAD_INFO.guid()))
}

/// The call table of [`calls`] for Load: every vector of length 0, the Real variables of
/// its table, and `fmi2GetDirectionalDerivative` refused wherever it is legal (Load
/// declares `providesDirectionalDerivative="false"`: it has no state derivatives).
fn load_calls() -> Vec<Call> {
    use Function::*;
    let c = Call::new;
    model_exchange_calls::<0, 0>(
        ERROR,
        vec![
            c(SetContinuousStates, |f| set_states(f, &[]), OK),
            c(
                GetReal,
                |f| f.get_real(&[LoadVar::TL as u32]).err().unwrap_or(OK),
                OK,
            ),
            c(GetInteger, |f| f.get_integer(&[]).err().unwrap_or(OK), OK),
            c(SetReal, |f| f.set_real(&[LoadVar::W as u32], &[50.0]), OK),
            c(SetInteger, |f| f.set_integer(&[], &[]), OK),
        ],
    )
}

#[test]
fn load_every_call_in_every_reachable_state_follows_the_standard() {
    let transitions = check_every_call_in_every_state(load, load_calls);
    assert!(transitions >= 40, "{transitions}");
}

/// Load's settings of the known answer: TL = 100 + 0.5 w + 0.01 w |w|.
fn load_settings() -> Vec<(u32, f64)> {
    vec![
        (LoadVar::T0 as u32, 100.0),
        (LoadVar::C1 as u32, 0.5),
        (LoadVar::C2 as u32, 0.01),
        (LoadVar::W as u32, 20.0),
    ]
}

#[test]
fn load_in_model_exchange_is_its_cosimulation_torque_at_every_call() {
    let me = partner(&LOAD_INFO, true, &load_settings());
    let cs = partner(&LOAD_INFO, false, &load_settings());
    assert_eq!(me.state(), State::ContinuousTimeMode);
    let tl = [LoadVar::TL as u32];
    let h = 1e-3;
    // An importer's integration loop over an empty state vector: set the time and the
    // input, read the output, complete the step.
    for (k, w) in [20.0, 50.0, 0.0, -30.0, 1e3, -7.25].into_iter().enumerate() {
        let t = (k + 1) as f64 * h;
        assert_eq!(set_time(&me, t), OK);
        assert_eq!(set_states(&me, &[]), OK);
        assert_eq!(me.set_real(&[LoadVar::W as u32], &[w]), OK);
        assert_eq!(vector(&me, fmi2GetDerivatives, 0), Ok(vec![]));
        assert_eq!(vector(&me, fmi2GetContinuousStates, 0), Ok(vec![]));
        assert_eq!(vector(&me, fmi2GetEventIndicators, 0), Ok(vec![]));
        assert_eq!(
            vector(&me, fmi2GetNominalsOfContinuousStates, 0),
            Ok(vec![])
        );
        assert_eq!(completed(&me), (OK, fmi2False, fmi2False));
        assert_eq!(cs.set_real(&[LoadVar::W as u32], &[w]), OK);
        assert_eq!(cs.step(h), OK);
        let (a, b) = (me.get_real(&tl).expect("ME"), cs.get_real(&tl).expect("CS"));
        let want = 100.0 + 0.5 * w + 0.01 * w * f64::abs(w);
        assert_eq!(
            a[0].to_bits(),
            b[0].to_bits(),
            "w = {w}: ME {a:?}, CS {b:?}"
        );
        assert_eq!(a[0], want, "w = {w}");
    }
    // NULL vectors of length 0 are what some importers pass for an empty state vector.
    // SAFETY: NULL with a count of 0: nothing is read or written.
    unsafe {
        assert_eq!(fmi2GetContinuousStates(me.c(), null_mut(), 0), OK);
        assert_eq!(fmi2GetDerivatives(me.c(), null_mut(), 0), OK);
        assert_eq!(fmi2SetContinuousStates(me.c(), null(), 0), OK);
        assert_eq!(fmi2GetEventIndicators(me.c(), null_mut(), 0), OK);
    }
    // An event: nothing to iterate, nothing changed.
    assert_eq!(enter_event_mode(&me), OK);
    let (s, info) = new_discrete_states(&me);
    assert_eq!(s, OK);
    assert_eq!(
        (
            info.newDiscreteStatesNeeded,
            info.terminateSimulation,
            info.nominalsOfContinuousStatesChanged,
            info.valuesOfContinuousStatesChanged,
            info.nextEventTimeDefined
        ),
        (fmi2False, fmi2False, fmi2False, fmi2False, fmi2False)
    );
    assert_eq!(enter_continuous(&me), OK);
    // A saved state restores the input (and so the torque) within Model Exchange only.
    let saved = me.get_state();
    let before = me.get_real(&tl).expect("TL");
    assert_eq!(me.set_real(&[LoadVar::W as u32], &[123.0]), OK);
    assert_ne!(me.get_real(&tl).expect("TL"), before);
    assert_eq!(me.set_state(saved), OK);
    assert_eq!(me.get_real(&tl).expect("TL"), before);
    let bytes = me.serialize(saved);
    me.free_state(saved);
    let refused = match cs.deserialize(&bytes) {
        Err(s) => s,
        Ok(state) => {
            let s = cs.set_state(state);
            cs.free_state(state);
            s
        }
    };
    assert_eq!(refused, ERROR);
    assert!(
        cs.logged(&["Model Exchange"]),
        "a Co-Simulation instance refuses a Model Exchange state: {:#?}",
        cs.log()
    );
    assert_eq!(me.terminate(), OK);
    assert_eq!(set_states(&me, &[]), ERROR, "after termination");
}

#[test]
fn load_refusals_in_model_exchange_are_those_of_cosimulation_and_change_nothing() {
    let f = partner(&LOAD_INFO, true, &load_settings());
    let cs = partner(&LOAD_INFO, false, &load_settings());
    assert_rejected_once(
        &f,
        ERROR,
        &[
            "fmi2SetContinuousStates",
            "nx = 1",
            "Load has 0 continuous states",
        ],
        |f| set_states(f, &[0.0]),
    );
    for (g, name) in [
        (
            fmi2GetContinuousStates as VectorFn,
            "fmi2GetContinuousStates",
        ),
        (fmi2GetDerivatives, "fmi2GetDerivatives"),
        (
            fmi2GetNominalsOfContinuousStates,
            "fmi2GetNominalsOfContinuousStates",
        ),
    ] {
        assert_rejected_once(
            &f,
            ERROR,
            &[name, "nx = 2", "Load has 0 continuous states; allowed: 0"],
            |f| vector(f, g, 2).err().unwrap_or(OK),
        );
    }
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2GetEventIndicators", "ni = 1", "0 event indicators"],
        |f| vector(f, fmi2GetEventIndicators, 1).err().unwrap_or(OK),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2SetTime", "time = inf s must be finite"],
        |f| set_time(f, f64::INFINITY),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &[
            "fmi2GetDirectionalDerivative is not provided",
            "providesDirectionalDerivative is false for a model without continuous states",
        ],
        dd_call(&[LoadVar::TL as u32], &[LoadVar::W as u32], &[1.0]),
    );
    assert_rejected_once(
        &f,
        ERROR,
        &["fmi2DoStep is not allowed in state ContinuousTimeMode"],
        |f| f.do_step(0.0, 1e-3),
    );
    // Bad inputs and parameters: the messages of Co-Simulation, word for word.
    let message = |f: &Fmu, vr: LoadVar, x: f64| {
        f.take_log();
        assert_eq!(f.set_real(&[vr as u32], &[x]), ERROR, "{vr:?} = {x}");
        f.take_log().pop().expect("a message").message
    };
    for (vr, x) in [(LoadVar::W, 1e200), (LoadVar::W, f64::NAN)] {
        let m = message(&f, vr, x);
        assert_eq!(m, message(&cs, vr, x), "{vr:?} = {x}");
        assert_rejected_once(&f, ERROR, &[&m], |f| f.set_real(&[vr as u32], &[x]));
    }
    // A fixed parameter after initialization: refused as in Co-Simulation (which names its
    // own state).
    assert_rejected_once(
        &f,
        ERROR,
        &["T0 cannot be set in state ContinuousTimeMode: it is a fixed parameter"],
        |f| f.set_real(&[LoadVar::T0 as u32], &[5.0]),
    );
    assert!(message(&cs, LoadVar::T0, 5.0)
        .contains("T0 cannot be set in state StepComplete: it is a fixed parameter"));
    assert_eq!(
        f.get_real(&[LoadVar::TL as u32]),
        Ok(vec![100.0 + 10.0 + 4.0])
    );
    // Before initialization the range checks are those of Co-Simulation too.
    let (g, h) = (
        load("load-init"),
        Fmu::with_args(&InstantiateArgs {
            guid: Some(CString::new(LOAD_INFO.guid()).expect("GUID")),
            ..InstantiateArgs::new("load-cs-init", false)
        }),
    );
    g.to_init(None);
    h.to_init(None);
    let m = message(&g, LoadVar::C2, 1e8);
    assert_eq!(m, message(&h, LoadVar::C2, 1e8));
    assert!(
        m.contains("c2 = 100000000") && m.contains("out of range"),
        "{m}"
    );
}
