//! A reference model of the FMI 2.0 Co-Simulation and Model Exchange state machines, written
//! from the standard (FMI 2.0.4 §4.2.4, "State Machine of Calling Sequence from Master to
//! Slave"; §3.2.3, "State Machine of Calling Sequence" of Model Exchange; §2.1.3 for
//! what a status means for the state; §2.2.7 for the attributes that decide whether a
//! variable may be set), not from `src/`. The ABI tests (`tests/abi.rs`) and the fuzzer
//! (`tests/fuzz_support`) judge the FMU against it, so it borrows nothing from the crate:
//! its functions, states and attributes are its own types, and the tests translate the
//! crate's into them.
//!
//! - [`Function`]: the 34 functions of the Co-Simulation interface and the 10 of Model
//!   Exchange; [`Interface`], which of the two an instance is;
//! - [`State`]: the states of a slave, and [`allowed`], the table of which function may be
//!   called in which state;
//! - [`after`]: the state that follows a call, from the function, the state it was called
//!   in and the status it returned; [`me_states_of`], [`allowed_in`] and [`after_in`] the
//!   same for Model Exchange;
//! - [`settable`]: whether `fmi2Set{Real,Integer,Boolean,String}` may change a variable of
//!   given causality, variability and `initial` in a state.

#![allow(dead_code)]

mod functions;
mod states;
mod variables;

pub use functions::Function;
#[allow(unused_imports)]
pub use states::{
    after, after_in, allowed, allowed_in, me_states_of, Interface, Next, State, Status,
};
#[allow(unused_imports)]
pub use variables::{settable, Attributes, Causality, Initial, Variability};
