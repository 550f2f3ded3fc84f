//! The fuzzed calls, one method per export or group of exports: each chooses the
//! arguments, predicts the status from the reference, makes the call through
//! `Fuzzer::on_instance` (or by hand where the call changes what the checks compare), checks
//! what the call wrote, and updates the reference with the state that follows.

mod fmu_state;
mod lifecycle;
mod model_exchange;
mod step;
mod values;
