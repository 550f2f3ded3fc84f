//! The FMI 3.0 log collector of the in-process tests of the `fmi3*` exports
//! (`tests/fmi3_abi.rs` and the FMI 3.0 fuzzer of `tests/fuzz_support/fmi3`): the
//! `fmi3LogMessageCallback` an instance is given, and where it keeps the messages.

use combining_gear::fmi3::types::{fmi3InstanceEnvironment, fmi3String};
use std::ffi::{c_int, CStr};
use std::sync::Mutex;

/// One logged message: status, category, text.
pub type Entry = (c_int, String, String);
/// What the logger collects for one instance; its `instanceEnvironment` points here.
pub type Log = Mutex<Vec<Entry>>;

/// The test logger, an `fmi3LogMessageCallback`: appends the message to the [`Log`] that
/// `env` points to (nothing for a NULL `env`).
///
/// # Safety
/// Called by the FMU with `env` NULL or the [`Log`] of the instance, alive while the
/// instance is, and with C strings valid for the call.
pub unsafe extern "C" fn collect(
    env: fmi3InstanceEnvironment,
    status: c_int,
    category: fmi3String,
    message: fmi3String,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: `env` is the `Log` of the instance, alive while the instance is; the strings
    // are valid for the call.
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
