//! The call-sequence fuzzer of the C ABI, in process: see `fuzz_support` for what is
//! called and what is checked after every call.
//!
//! - `short_run_*`: the short deterministic run of `cargo test` (fixed seeds, a fixed number
//!   of calls each, so the same calls on every machine); it also checks that the run is not
//!   vacuous (every function called, every state reached, steps that succeed and fail,
//!   forged states accepted);
//! - `fuzz_long` (ignored): the long run of `scripts/fuzz`, for `FUZZ_SECONDS` seconds from
//!   seed `FUZZ_SEED` on, against the linked rlib or the library at `FUZZ_LIB`;
//! - `regressions`: tests of what the fuzzer found, each through the ABI.
#![cfg(any(
    target_arch = "x86_64",
    all(target_arch = "aarch64", not(target_vendor = "apple"))
))]

mod abi_support;
mod fuzz_support;
mod oracle;
#[path = "fuzz_abi/regressions.rs"]
mod regressions;

use fuzz_support::*;
use std::time::{Duration, Instant};

/// Calls per seed of the short run (`FUZZ_CALLS` overrides).
fn short_calls() -> u64 {
    env_or("FUZZ_CALLS", 50_000)
}

fn short_run(seeds: std::ops::Range<u64>, config: Config) -> Stats {
    let api = api_from_env();
    let mut total = Stats::default();
    for seed in seeds {
        total.add(&run_seed(&api, seed, short_calls(), config.clone()));
    }
    total
}

/// The run reached everything the reference models.
fn assert_not_vacuous(s: &Stats) {
    for f in F::ALL {
        assert!(
            s.per_function[f.index()] > 0,
            "{} never called\n{}",
            f.name(),
            s.report()
        );
    }
    for (f, ok) in [
        (F::DoStep, true),
        (F::SetReal, true),
        (F::SetInteger, true),
        (F::SetBoolean, true),
        (F::ExitInitializationMode, true),
        (F::SetFMUstate, true),
        (F::DeSerializeFMUstate, true),
        (F::GetRealStatus, true),
    ] {
        assert_eq!(
            s.ok_per_function[f.index()] > 0,
            ok,
            "{}\n{}",
            f.name(),
            s.report()
        );
    }
    for code in [0, 1, 2, 5, 6] {
        assert!(
            s.states_seen[code] > 0,
            "state {code} never reached\n{}",
            s.report()
        );
    }
    assert!(
        s.steps_ok > 0 && s.steps_refused > 0 && s.steps_failed > 0,
        "{}",
        s.report()
    );
    assert!(s.forged_tried > 0, "{}", s.report());
}

#[test]
fn short_run_every_function_seeds_1_2() {
    let s = short_run(1..3, Config::all());
    println!("{}", s.report());
    assert_not_vacuous(&s);
}

#[test]
fn short_run_every_function_seeds_3_4() {
    let s = short_run(3..5, Config::all());
    println!("{}", s.report());
    assert_not_vacuous(&s);
}

#[test]
fn short_run_setters() {
    let s = short_run(101..103, Config::setters());
    println!("{}", s.report());
    assert!(s.ok_per_function[F::SetReal.index()] > 0);
}

/// Calls per seed of the short FMI 3.0 run (`FUZZ3_CALLS` overrides).
fn short_calls3() -> u64 {
    env_or("FUZZ3_CALLS", 5_000)
}

/// The short FMI 3.0 run: every function called, in every state it can be called in, and
/// succeeding where it can.
#[test]
fn short_run_fmi3_seeds_1_4() {
    use fuzz_support::fmi3::{api3_from_env, oracle::State3, oracle::F3, run_seed3, Stats3};
    let api = api3_from_env();
    let mut s = Stats3::default();
    for seed in 1..5 {
        s.add(&run_seed3(&api, seed, short_calls3()));
    }
    println!("{}", s.report());
    for f in F3::ALL {
        assert!(
            s.per_function[f.index()] > 0,
            "{} never called\n{}",
            f.name(),
            s.report()
        );
        let never_ok = matches!(
            f,
            F3::EnterStepMode | F3::Unprovided | F3::GetDirectionalDerivative
        );
        if !never_ok {
            assert!(
                s.ok_per_function[f.index()] > 0,
                "{} never succeeded\n{}",
                f.name(),
                s.report()
            );
        }
    }
    for st in State3::ALL {
        assert!(
            s.states_seen[st.index()] > 0,
            "{st:?} never reached\n{}",
            s.report()
        );
    }
}

/// The long run of `scripts/fuzz`: seeds from `FUZZ_SEED` (default 1000) for
/// `FUZZ_SECONDS` (default 60) seconds, `FUZZ_CALLS` calls per seed; prints the totals.
#[test]
#[ignore = "long; run by scripts/fuzz"]
fn fuzz_long() {
    let seconds: f64 = env_or("FUZZ_SECONDS", 60.0);
    let first: u64 = env_or("FUZZ_SEED", 1000);
    let calls = short_calls();
    let api = api_from_env();
    let api3 = fuzz_support::fmi3::api3_from_env();
    let t0 = Instant::now();
    let mut total = Stats::default();
    let mut total3 = fuzz_support::fmi3::Stats3::default();
    let mut seed = first;
    while t0.elapsed() < Duration::from_secs_f64(seconds) {
        let config = Config::for_seed(seed);
        total.add(&run_seed(&api, seed, calls, config));
        total3.add(&fuzz_support::fmi3::run_seed3(&api3, seed, calls / 4));
        seed += 1;
    }
    println!(
        "fuzz_long: library {}, seeds {first}..{seed} ({} seeds), {:.0} s\n{}",
        api.label,
        seed - first,
        t0.elapsed().as_secs_f64(),
        total.report()
    );
    println!("{}", total3.report());
}

/// Exploration: runs seeds `FUZZ_SEED..FUZZ_SEED+FUZZ_SEEDS`, each until its first
/// violation, and prints the distinct violations (their first lines) with a seed each.
#[test]
#[ignore = "exploration; run by scripts/fuzz --survey"]
fn fuzz_survey() {
    let first: u64 = env_or("FUZZ_SEED", 1);
    let n: u64 = env_or("FUZZ_SEEDS", 50);
    let api = api_from_env();
    let mut found: std::collections::BTreeMap<String, (u64, String)> = Default::default();
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut total = Stats::default();
    for seed in first..first + n {
        let config = Config::for_seed(seed);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run_seed(&api, seed, short_calls(), config)
        }));
        match r {
            Ok(s) => total.add(&s),
            Err(p) => {
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                let head: String = msg.lines().nth(1).unwrap_or("").trim().to_string();
                let key: String = head
                    .chars()
                    .filter(|c| !c.is_ascii_digit())
                    .take(70)
                    .collect();
                found.entry(key).or_insert((seed, msg));
            }
        }
    }
    std::panic::set_hook(hook);
    println!("{}", total.report());
    for (k, (seed, msg)) in &found {
        println!("=== {k}\n--- first at seed {seed}:\n{msg}\n");
    }
    println!("{} distinct violations in {n} seeds", found.len());
}
