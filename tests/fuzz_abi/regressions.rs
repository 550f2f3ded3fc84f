//! Regressions: what the fuzzer found, each reproduced through the ABI (forged states the
//! decoder accepted, values in range that made a variable non-finite, a state code that
//! contradicts the model, a step that ran for minutes), and the seeds that found them.

use crate::abi_support::{self, reseal, Fmu, InstantiateArgs, ERROR, OK, PERIOD};
use crate::fuzz_support::{run_seed, Api, Config};

use combining_gear::gear::GearVar as V;
use combining_gear::instance::State;
use std::ffi::CString;
use std::time::Instant;

/// The position of the first occurrence of `x`'s bytes in `b` (to find a field of a
/// serialized state by a distinctive value).
fn find_f64(b: &[u8], x: f64) -> usize {
    let pat = x.to_le_bytes();
    b.windows(8)
        .position(|w| w == pat)
        .unwrap_or_else(|| panic!("{x} not in the state"))
}

/// `bytes` must be refused by fmi2DeSerializeFMUstate with a message containing `part`,
/// leaving the instance as it was.
#[track_caller]
fn assert_state_refused(f: &Fmu, bytes: &[u8], part: &str) {
    let before = f.snapshot();
    f.take_log();
    assert_eq!(
        f.deserialize(bytes).err(),
        Some(ERROR),
        "accepted; wanted {part:?}"
    );
    assert!(f.logged(&[part]), "{part:?} not in {:#?}", f.log());
    assert_eq!(f.snapshot(), before);
}

#[test]
fn regression_a_forged_nan_start_value_is_refused() {
    // Found: a forged state whose start value delta23_rate was NaN deserialized (the range
    // check reads the state, not the start value); after fmi2ExitInitializationMode the
    // state was NaN and the FMU's own saved state no longer deserialized.
    let f = Fmu::in_state("start", State::InitializationMode);
    assert_eq!(f.set(V::Delta23Rate, 0.123_456_789), OK);
    let mut b = f.state_bytes();
    // The start values precede the engine state (which holds the same number before
    // initialization), so the first occurrence is the start value.
    let at = find_f64(&b, 0.123_456_789);
    b[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    reseal(&mut b);
    assert_state_refused(&f, &b, "start values not finite");
}

#[test]
fn regression_forged_non_finite_lyapunov_sums_are_refused() {
    // Found: forged states with lyapunov_time = NaN deserialized, and the output was NaN.
    let f = Fmu::new("lyap");
    f.to_init(None);
    assert_eq!(f.set_int(V::Lyapunov, 2), OK);
    assert_eq!(f.exit_init(), OK);
    f.steps(3, PERIOD);
    let good = f.state_bytes();
    // The state holds the sum of the renormalisations, the output adds ln |v| of the
    // tangent to it; the sum is the field just before the time.
    let time_at = find_f64(&good, f.real(V::LyapunovTime));
    for v in [V::LyapunovSum, V::LyapunovTime] {
        let at = if v == V::LyapunovSum {
            time_at - 8
        } else {
            time_at
        };
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            if v == V::LyapunovSum && bad == -1.0 {
                continue; // a negative sum is a stable orbit, not a forgery
            }
            let mut b = good.clone();
            b[at..at + 8].copy_from_slice(&bad.to_le_bytes());
            reseal(&mut b);
            assert_state_refused(&f, &b, "Lyapunov sums, step size or samples out of range");
        }
    }
}

#[test]
fn regression_a_forged_phase_outside_its_range_is_refused() {
    // Found: forged states with the mesh phase at 5.3e41 or -3.1e231 deserialized; the
    // output `phase` is documented in [0, 2 pi).
    let f = Fmu::in_state("phase", State::StepComplete);
    f.steps(1, 0.3 * PERIOD);
    let phase = f.real(V::Phase);
    assert!(phase > 0.0);
    let good = f.state_bytes();
    let at = find_f64(&good, phase);
    for bad in [std::f64::consts::TAU, 7.0, -0.5, 5.3e41] {
        let mut b = good.clone();
        b[at..at + 8].copy_from_slice(&bad.to_le_bytes());
        reseal(&mut b);
        assert_state_refused(&f, &b, "outside its range [0, 2 pi)");
    }
}

/// A set that must be refused because, in range, it would make a variable non-finite.
#[track_caller]
fn assert_set_not_finite(f: &Fmu, vr: u32, x: f64) {
    // The serialized state holds the complete instance (every parameter and state).
    let before = f.state_bytes();
    f.take_log();
    assert_eq!(f.set_real(&[vr], &[x]), ERROR, "vr {vr} = {x} accepted");
    assert!(
        f.logged(&["would not be a finite number", "nothing was changed"]),
        "{:#?}",
        f.log()
    );
    assert_eq!(f.state_bytes(), before);
}

#[test]
fn regression_values_in_range_that_make_a_variable_non_finite_are_refused() {
    // Found: values inside the documented ranges made outputs NaN or infinite.
    // Start value -1e300 (range: any finite number): F13 = -inf.
    let f = Fmu::new("start");
    assert_set_not_finite(&f, V::Delta13 as u32, -1e300);
    // A module of 5e-324 m: radii underflow, F13 = NaN.
    let f = Fmu::in_state("mn", State::InitializationMode);
    assert_set_not_finite(&f, V::Mn as u32, 5e-324);
    // En = 1.8e308 between steps: w1 = inf.
    let f = Fmu::in_state("en", State::StepComplete);
    assert_set_not_finite(&f, V::En as u32, f64::MAX);
    // The run goes on with ordinary values.
    assert_eq!(f.set(V::En, 0.5), OK);
    f.steps(2, PERIOD);

    // SpurGearPair: omega = 2.2e-308 makes mesh_period = 2 pi/omega infinite.
    let mut args = InstantiateArgs::new("spur", false);
    args.guid = Some(CString::new(combining_gear::spur::SPUR_INFO.guid()).expect("GUID"));
    let s = Fmu::with_args(&args);
    s.to_init(None);
    let omega = combining_gear::spur::SpurVar::Omega as u32;
    assert_set_not_finite(&s, omega, 2.2e-308);
    assert_eq!(s.set_real(&[omega], &[1e-3]), OK);
}

#[test]
fn regression_the_fuzzer_finds_nothing_in_the_cases_that_found_the_bugs() {
    // The seeds whose first violation was one of the bugs above (seed 3: F13 = -inf,
    // 5: mesh_period = inf, 17: lyapunov_time = NaN, 22 and 32: phase, 27: w1 = inf,
    // 40: NaN start value), 3000 calls each as when they were found.
    let api = Api::linked();
    for seed in [3, 5, 9, 15, 17, 22, 27, 32, 40] {
        let config = Config::for_seed(seed);
        run_seed(&api, seed, 3000, config);
    }
}

#[test]
fn regression_a_state_code_that_contradicts_the_model_is_refused() {
    // Found (seed 101014 of scripts/fuzz, against the packaged library): a state saved in
    // StepComplete with its state code forged to Instantiated deserialized; set start
    // values then did not take effect (delta23 did not read back as set), since the model
    // had been initialized already.
    let donor = Fmu::in_state("donor", State::StepComplete);
    let good = donor.state_bytes();
    let f = Fmu::new("target");
    for code in [0i32, 1] {
        let mut b = good.clone();
        b[abi_support::STATE_CODE_AT..abi_support::STATE_CODE_AT + 4]
            .copy_from_slice(&code.to_le_bytes());
        reseal(&mut b);
        assert_state_refused(&f, &b, "but the model is initialized");
    }
    // And the other way: a state saved before initialization, forged to StepComplete.
    let early = Fmu::in_state("early", State::InitializationMode).state_bytes();
    let mut b = early.clone();
    b[abi_support::STATE_CODE_AT..abi_support::STATE_CODE_AT + 4]
        .copy_from_slice(&2i32.to_le_bytes());
    reseal(&mut b);
    assert_state_refused(&f, &b, "but the model is not initialized");
}

/// The case the watchdog caught (seed 101006 of scripts/fuzz): a gear bearing stiffness of
/// 1e18 N/m with adaptive stepping; one fmi2DoStep of 1 s ran for many minutes. Now it
/// fails, with the instance in Error and the state before the step kept, after the work of
/// the most fixed substeps one call may take (about a minute: ignored, run by hand).
#[test]
#[ignore = "takes about a minute by design"]
fn regression_a_stiff_adaptive_step_stops_at_the_work_limit() {
    let f = Fmu::new("stiff");
    f.to_init(Some(1.0));
    assert_eq!(f.set(V::Kb3, 1e18), OK);
    assert_eq!(
        f.set_boolean(
            &[V::Adaptive as u32],
            &[combining_gear::fmi2::types::fmi2True]
        ),
        OK
    );
    assert_eq!(f.exit_init(), OK);
    let before = f.state_bytes();
    let t0 = Instant::now();
    f.take_log();
    assert_eq!(f.step(0.999), ERROR);
    println!(
        "refused after {:.1} s: {:?}",
        t0.elapsed().as_secs_f64(),
        f.log()
    );
    assert!(
        f.logged(&["vector-field evaluations needed"]),
        "{:#?}",
        f.log()
    );
    assert_eq!(f.state(), State::Error);
    assert_eq!(
        abi_support::without_state_code(&f.state_bytes()),
        abi_support::without_state_code(&before)
    );
}
