//! A model-based fuzzer of the FMI 2.0 Co-Simulation C ABI.
//!
//! Random call sequences over all 34 `fmi2*` exports with random arguments — valid and
//! unknown value references, wrong types, NaN, ±∞, huge and tiny step sizes, zero counts
//! and NULL arrays, wrong communication points, random, truncated, bit-flipped and forged
//! (re-checksummed) serialized states, several instances of both models interleaved —
//! driven through a table of function pointers ([`Api`]): either the exports linked from
//! the rlib, or those of a shared library loaded with `libloading` (the packaged binary).
//!
//! Beside the FMU runs a *reference*: per instance the FMI 2.0 Co-Simulation state (kept
//! by the oracle of `tests/oracle`, written from the standard, not from `src/`), the times
//! the standard defines (start, stop, current, last successful), the enabled log
//! categories; per FMU-state handle what it holds. From the reference and the variable
//! table (type, causality, variability, `initial`, range) each call's status is
//! predicted. After every call it is checked that
//! - the status is the predicted one (for a valid `fmi2DoStep`: ok, refused for too many
//!   substeps where the documented limit may apply, or failed into the Error state);
//! - a refused call changed nothing: not the state-machine state, not the times, not a
//!   single bit of any variable (every Real, Integer and Boolean is read) or of the
//!   serialized FMU state; a failed step restored the state before it;
//! - the state and times in the serialized state are the reference's;
//! - every readable Real is finite and `phase` lies in [0, 2π);
//! - every state the FMU saves deserializes again, restoring a saved state reproduces it
//!   bit for bit, and a state handle that was refused is left as it was;
//! - getters fill every value or none, `fmi2SerializeFMUstate` writes exactly the state's
//!   bytes, status functions write only on success;
//! - the log: every message through `"%s"`, in an enabled category, from the right
//!   instance, exactly one `logStatusError` message per refused call while that category is
//!   on and none for a successful one, never a caught panic ("internal error");
//! - calls on one instance leave every other instance as it was;
//! - no call takes longer than the hang limit (a watchdog thread aborts the process and
//!   prints the call).
//!
//! A violation panics with the seed, the call number, the call and the calls before it.
//! The choices come from a [`Source`]: a seeded PRNG ([`Rng`]) for the cargo tests and
//! `scripts/fuzz`, or the bytes of a libFuzzer input ([`Bytes`]) for the cargo-fuzz targets
//! in `tests/fuzz/`.
//!
//! The parts, by concern:
//! - [`api`]: the library under test as a table of function pointers;
//! - [`source`]: where the choices come from (PRNG or libFuzzer bytes);
//! - [`config`] and [`stats`]: what is fuzzed how often, and the counters of a run;
//! - [`reference`]: the reference model (instances, handles, expected statuses), with the
//!   state machine from [`crate::oracle`] and the serialized layout of [`format`];
//! - [`driver`]: the [`Fuzzer`], its instance pool and the loop that picks each call;
//! - [`generators`]: the arguments of the calls;
//! - [`calls`]: one method per export or group of exports;
//! - [`checks`] and [`log`]: what is checked after every call, the log included;
//! - [`trace`] and [`watchdog`]: the history printed with a violation, the hang watchdog.
//!
//! The regressions of what it found are tests of their own (`tests/fuzz_abi/regressions.rs`).

#![allow(dead_code, clippy::too_many_lines)]

pub mod api;
mod calls;
pub mod checks;
pub mod config;
pub mod driver;
pub mod fmi3;
pub mod format;
pub mod generators;
pub mod log;
pub mod reference;
pub mod source;
pub mod stats;
pub mod trace;
pub mod watchdog;

// The re-exports the test crate and the cargo-fuzz targets use (each a different part).
#[allow(unused_imports)]
pub use crate::oracle::Function as F;
#[allow(unused_imports)]
pub use api::{api_from_env, Api};
#[allow(unused_imports)]
pub use config::{env_or, Config};
#[allow(unused_imports)]
pub use driver::{run_seed, Fuzzer};
#[allow(unused_imports)]
pub use source::{Bytes, Rng, Source};
#[allow(unused_imports)]
pub use stats::Stats;
