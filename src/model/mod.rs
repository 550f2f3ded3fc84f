//! The combining spiral gear model of `modelDescription/documentation/model.md`: geometry
//! (§2), mesh deflections and forces (§3–4), the reduced dimensionless equations of motion
//! (§6–7) and their energy balance (§12); and the single-degree-of-freedom spur gear pair used
//! to validate the harness (§14).
//!
//! Physics only: no FMI, no solver, no `unsafe`. The vector fields implement
//! [`crate::solver::OdeSystem`] so any stepper can integrate them.
#![forbid(unsafe_code)]

mod dynamics;
mod energy;
mod jacobian;
pub mod kernel;
mod parameters;
mod spur;
mod tangent;
mod trig;
mod variational;

pub use dynamics::{dead_zone, dead_zone_slope, state, ReducedGear, Snapshot, NX, NY};
pub use energy::{integral, IntegralSystem};
pub use jacobian::LoadDirection;
pub use parameters::{Derived, Excitation, GearParameters, Loads};
pub use spur::{SpurGearPair, SpurPair, SpurTangent, SPUR_N, SPUR_NA};
pub use tangent::{PairSystem, TangentSystem, NA, NQ};
pub use trig::{sin_cos, sin_cos_lanes, wrap_tau};
pub use variational::{GearVariational, SpurVariational, GEAR_NV, SPUR_NV, SPUR_P};
