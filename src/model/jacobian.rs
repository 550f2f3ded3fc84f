//! The Jacobian of the vector fields with respect to all their states (and, for
//! CombiningGear, the torques), as a product with a direction: what an importer's implicit
//! solver asks for through directional derivatives.
//!
//! Within one contact mode the reduced gear's field (model.md §6–7) is affine in the 22
//! oscillatory states, so their columns are constant there (those of
//! [`ReducedGear::tangent`]); it depends on the mesh phase φ through the varying mesh
//! stiffness kₖ(φ) = k_mₖ(1 + m_k sin φₖ) and the transmission-error forcing, and, in angle
//! excitation, on θ₃′ through the error's (z₃θ₃′)² sin φₖ term and dφ/dτ = z₃θ₃′. Those
//! columns are derived here analytically:
//!
//! - ∂Pₖ/∂φ = (k_mₖ/k_m1) m_k cos φₖ g(Δₖ);
//! - time excitation: ∂(Eₙω² sin φₖ)/∂φ = Eₙω² cos φₖ;
//! - angle excitation, eₖ = −Eₙ(z₃θ₃″ cos φₖ − (z₃θ₃′)² sin φₖ):
//!   deₖ = −Eₙ(z₃ dθ₃″ cos φₖ − z₃θ₃″ sin φₖ dφ − 2 z₃² θ₃′ dθ₃′ sin φₖ − (z₃θ₃′)² cos φₖ dφ),
//!   with dθ₃″ = (a₃ r₃ k_m1 b_c/(J₃ωₙ²)) (dP13 + dP23) − dT_L/(J₃ωₙ²).
//!
//! The dead zone g is continuous but not differentiable at Δ = ±b: there the slope of the
//! gap (0) is used, the one-sided derivative from inside the backlash, as for
//! [`super::dead_zone_slope`] and the contact state (0 on the boundary).

use super::dynamics::{dead_zone, dead_zone_slope, state::*, ReducedGear, NQ, NX, NY};
use super::parameters::Excitation;
use super::spur::SpurGearPair;

/// A direction in the torques `[N·m]`: T₁, T₂, T_L.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadDirection {
    /// Drive torque on pinion 1 `[N·m]`.
    pub t1: f64,
    /// Drive torque on pinion 2 `[N·m]`.
    pub t2: f64,
    /// Load torque on the gear `[N·m]`.
    pub tl: f64,
}

impl ReducedGear {
    /// `out = J v + (∂f/∂T) dt`: the derivative of the field dy/dτ at state `y` in the
    /// direction `v` of the 25 states and `dt` of the torques (per unit τ; multiply by ωₙ
    /// for the derivative of the time derivative in seconds). Exact (to rounding) wherever
    /// no Δₖ lies on a boundary ±b; on one, the gap's slope (see the module).
    pub fn jacobian_times(
        &self,
        y: &[f64; NY],
        v: &[f64; NY],
        dt: LoadDirection,
        out: &mut [f64; NY],
    ) {
        let pr = &self.params;
        let (sin, cos) = self.phases(y[PHI]);
        let (rate, d_rate, d_phi) = (y[THETA3_RATE], v[THETA3_RATE], v[PHI]);
        let mut p = [0.0; 2];
        let mut dp = [0.0; 2];
        for k in 0..2 {
            let delta = y[D13 + k];
            let g = dead_zone(delta, pr.b);
            let stiffness = self.stiffness_ratio[k] * (1.0 + pr.mk * sin[k]);
            p[k] = stiffness * g + self.damping[k] * y[D13_RATE + k];
            dp[k] = stiffness * dead_zone_slope(delta, pr.b) * v[D13 + k]
                + self.damping[k] * v[D13_RATE + k]
                + self.stiffness_ratio[k] * pr.mk * cos[k] * g * d_phi;
        }
        let d = &self.derived;
        let wn2 = d.omega_n * d.omega_n;
        let scale = wn2 * pr.bc;
        let a3 = d.a[2];
        let gear_term = a3 * d.r[2] * dt.tl / pr.j[2];
        let d_s_hat = [
            (a3 * d.r[0] * dt.t1 / pr.j[0] + gear_term) / scale,
            (a3 * d.r[1] * dt.t2 / pr.j[1] + gear_term) / scale,
        ];
        let d_acc = -dt.tl / (pr.j[2] * wn2) + self.torque_gain * (dp[0] + dp[1]);
        let d_error = match pr.excitation {
            Excitation::Time => {
                let w2 = pr.omega * pr.omega;
                [pr.en * w2 * cos[0] * d_phi, pr.en * w2 * cos[1] * d_phi]
            }
            Excitation::Angle => {
                let z3 = f64::from(pr.z3);
                let (w, a) = (z3 * rate, z3 * self.gear_acceleration(p));
                let (dw, da) = (z3 * d_rate, z3 * d_acc);
                let de = |k: usize| {
                    -pr.en
                        * (da * cos[k]
                            - a * sin[k] * d_phi
                            - 2.0 * w * dw * sin[k]
                            - w * w * cos[k] * d_phi)
                };
                [de(0), de(1)]
            }
        };
        let vq: [f64; NX] = std::array::from_fn(|i| v[i]);
        let acc = self.accelerations(&vq, dp, [d_s_hat[0] + d_error[0], d_s_hat[1] + d_error[1]]);
        out[..NQ].copy_from_slice(&v[X_RATE..NX]);
        out[NQ..NX].copy_from_slice(&acc);
        out[THETA3] = d_rate;
        out[THETA3_RATE] = d_acc;
        out[PHI] = match pr.excitation {
            Excitation::Time => 0.0,
            Excitation::Angle => f64::from(pr.z3) * d_rate,
        };
    }
}

impl SpurGearPair {
    /// `out = J v`: the derivative of the field (x′, x″, φ′) at state `y = [x, x′, φ]` in
    /// the direction `v`; exact off the boundaries x = ±1, where the gap's slope (0) is used.
    pub fn jacobian_times(&self, y: &[f64; 3], v: &[f64; 3], out: &mut [f64; 3]) {
        let (slope, phi) = (dead_zone_slope(y[0], 1.0), y[2]);
        let (d0, d1) = self.tangent(slope, phi, [v[0], v[1]]);
        out[0] = d0;
        out[1] = d1 + self.phase_derivative(y[0], phi) * v[2];
        out[2] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{GearParameters, Loads};
    use crate::solver::OdeSystem;

    /// Richardson-extrapolated central difference of the field in direction `v`.
    fn difference(g: &ReducedGear, y: &[f64; NY], v: &[f64; NY]) -> [f64; NY] {
        let quotient = |h: f64| {
            let (mut yp, mut ym) = (*y, *y);
            for i in 0..NY {
                yp[i] += h * v[i];
                ym[i] -= h * v[i];
            }
            let (mut fp, mut fm) = ([0.0; NY], [0.0; NY]);
            g.rhs(&yp, &mut fp);
            g.rhs(&ym, &mut fm);
            std::array::from_fn(|i| (fp[i] - fm[i]) / (2.0 * h))
        };
        let (a, b): ([f64; NY], [f64; NY]) = (quotient(1e-4), quotient(2e-4));
        std::array::from_fn(|i| (4.0 * a[i] - b[i]) / 3.0)
    }

    #[test]
    fn every_column_is_the_fields_derivative_in_both_excitations() {
        for excitation in [Excitation::Time, Excitation::Angle] {
            let params = GearParameters {
                excitation,
                ..GearParameters::default()
            };
            let g = ReducedGear::new(params, Loads::default());
            let mut y = [0.0; NY];
            for (i, v) in y.iter_mut().enumerate() {
                *v = 0.01 * (i as f64 * 0.7).sin();
            }
            y[D13] = 0.25;
            y[D23] = 0.3;
            y[D13_RATE] = 0.05;
            y[D23_RATE] = -0.03;
            y[THETA3] = 0.0;
            y[THETA3_RATE] = 1.0 / 67.0;
            y[PHI] = 0.3;
            for j in 0..NY {
                let mut v = [0.0; NY];
                v[j] = 1.0;
                let mut jv = [0.0; NY];
                g.jacobian_times(&y, &v, LoadDirection::default(), &mut jv);
                let d = difference(&g, &y, &v);
                for i in 0..NY {
                    assert!(
                        (jv[i] - d[i]).abs() <= 1e-7 * d[i].abs().max(1.0),
                        "{excitation:?}: column {j}, row {i}: {} vs {}",
                        jv[i],
                        d[i]
                    );
                }
            }
        }
    }
}
