//! CombiningGear: an FMI 2.0 Co-Simulation unit of the nonlinear dynamics of a combining
//! spiral gear transmission (two pinions driving one gear; backlash, time-varying mesh
//! stiffness, transmission error), integrated with Gill's Runge–Kutta method.
//!
//! Layers, dependencies pointing one way (`fmi2 → instance → {slave, models → {gear, spur →
//! {engine → solver, model}}, variables}`):
//! - [`model`]: the physics of `modelDescription/documentation/model.md`, free of FMI;
//! - [`solver`]: Gill steppers, generic over [`solver::OdeSystem`], free of physics;
//! - [`variables`]: the types of the variable tables and the macro that declares a model's
//!   variables, one row each (value references, names, units, starts, accessors);
//! - [`engine`]: the trajectory engine the slaves share (companion, Lyapunov sums, recorder);
//! - [`variational`]: the engine's fundamental-matrix companion (monodromy matrix, parameter
//!   derivative, Lyapunov spectrum);
//! - [`gear`], [`spur`]: the models' slaves, each behind its variable table;
//! - [`partners`]: the drivetrain partners Motor, Load and Shaft, each behind its table;
//! - [`models`]: the registry of the models (description and constructor);
//! - [`slave`]: the co-simulation slave interface and the state payload codec;
//! - [`me`]: the Model Exchange side of a slave (states, derivatives, event indicators),
//!   independent of the FMI version;
//! - [`instance`]: the FMI state machine, validation and state serialisation, in safe Rust;
//! - [`description`]: `modelDescription.xml` rendered from a table;
//! - [`ensemble`]: many members integrated in lockstep in SIMD lanes, each bit-identical to
//!   one engine;
//! - [`fmi2`]: the thin C boundary, the only place with `unsafe` besides [`simd`] (calls
//!   into code compiled for the vector unit the CPU was found to have).
#![deny(unsafe_op_in_unsafe_fn)]
#![recursion_limit = "256"]

pub mod description;
pub mod engine;
pub mod ensemble;
pub mod fmi2;
pub mod fmi3;
pub mod gear;
pub mod instance;
pub mod me;
pub mod model;
pub mod models;
pub mod partners;
pub mod simd;
pub mod slave;
pub mod solver;
pub mod spur;
pub mod variables;
pub mod variational;
