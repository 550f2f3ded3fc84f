//! The helpers every FMI 3.0 export goes through: the instance handle, the logger and the
//! panic boundary. NULL-safe slices and strings are those of [`crate::fmi2::boundary`].

use super::layout::Layout;
use super::names::fmi3_wording;
use super::types::*;
use crate::fmi2::boundary::{c_string, Category};
use crate::instance::{Fmi3Function, FmuError, FmuResult, Instance};
use std::ffi::CString;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The importer's `logMessage` callback and which categories are on.
#[derive(Debug)]
pub struct Logger {
    callback: fmi3LogMessageCallback,
    environment: fmi3InstanceEnvironment,
    categories: [CString; 4],
    enabled: u8,
}

fn bit(c: Category) -> u8 {
    1 << c as u8
}

impl Logger {
    /// A logger; errors are always on, the rest when `debug`.
    pub fn new(
        callback: fmi3LogMessageCallback,
        environment: fmi3InstanceEnvironment,
        debug: bool,
    ) -> Self {
        Self {
            callback,
            environment,
            categories: Category::ALL.map(|c| c_string(c.name())),
            enabled: if debug {
                0x0f
            } else {
                bit(Category::StatusError)
            },
        }
    }

    /// Whether messages of `category` are passed on.
    pub fn enabled(&self, category: Category) -> bool {
        self.enabled & bit(category) != 0
    }

    /// Switches categories on or off; `None` means all of them.
    pub fn set(&mut self, on: bool, categories: Option<&[Category]>) {
        let bits = match categories {
            None => 0x0f,
            Some(cs) => cs.iter().fold(0, |b, &c| b | bit(c)),
        };
        if on {
            self.enabled |= bits;
        } else {
            self.enabled &= !bits;
        }
    }

    /// Passes `message`, in FMI 3.0 wording, to the importer if its category is on.
    pub fn log(&self, status: fmi3Status, category: Category, message: &str) {
        if !self.enabled(category) {
            return;
        }
        let Some(callback) = self.callback else {
            return;
        };
        let text = c_string(&fmi3_wording(message));
        let name = &self.categories[category as usize];
        // SAFETY: the importer supplied `callback` at instantiation and guarantees it stays
        // callable while the instance lives; both strings are valid NUL-terminated C strings
        // that outlive the call (fmi3LogMessageCallback takes the message as text, with no
        // format string).
        unsafe {
            callback(
                self.environment,
                status as i32,
                name.as_ptr(),
                text.as_ptr(),
            )
        };
    }
}

/// What `fmi3Instance` points to.
#[derive(Debug)]
pub struct Component {
    /// The FMU instance.
    pub instance: Instance,
    /// Its logger.
    pub logger: Logger,
    /// The FMI 3.0 variables of its model.
    pub layout: Layout,
}

impl Component {
    /// Logs a refused or failed call once, under logStatusError, and maps it to a status.
    pub fn fail(&self, e: &FmuError) -> fmi3Status {
        let status = if e.is_discard() {
            fmi3Status::fmi3Discard
        } else {
            fmi3Status::fmi3Error
        };
        self.logger
            .log(status, Category::StatusError, &e.to_string());
        status
    }

    /// Logs a call under `logAll`.
    pub fn trace(&self, message: impl FnOnce() -> String) {
        if self.logger.enabled(Category::All) {
            self.logger
                .log(fmi3Status::fmi3OK, Category::All, &message());
        }
    }
}

/// Runs `body` on the instance behind `c`: NULL check, panic boundary, the `logAll` trace,
/// the one state check of `function` (FMI 3.0), then the body; errors are logged and
/// mapped to a status in one place.
pub fn with_instance(
    c: fmi3Instance,
    function: Fmi3Function,
    body: impl FnOnce(&mut Component) -> FmuResult<fmi3Status>,
) -> fmi3Status {
    if c.is_null() {
        return fmi3Status::fmi3Error;
    }
    // SAFETY: a non-NULL fmi3Instance is, by the FMI contract, a pointer this library
    // returned from one of the fmi3Instantiate* functions (Box::into_raw of a Component) and
    // has not freed; the importer calls one instance from one thread at a time, so the
    // borrow is unique.
    let component = unsafe { &mut *c.cast::<Component>() };
    let run = |component: &mut Component| {
        component.trace(|| function.name().to_owned());
        component.instance.check_fmi3(function)?;
        body(component)
    };
    match catch_unwind(AssertUnwindSafe(|| run(component))) {
        Ok(Ok(status)) => status,
        Ok(Err(e)) => component.fail(&e),
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            component.instance.mark_error();
            component.fail(&FmuError::Panic {
                function: function.name(),
                message,
            })
        }
    }
}
