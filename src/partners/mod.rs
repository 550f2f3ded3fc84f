//! The drivetrain partner models: [`motor`] (a speed-controlled drive), [`load`] (a
//! speed-dependent load torque) and [`shaft`] (a torsional spring-damper with the drive-end
//! inertia). Each is a co-simulation slave behind its own variable table, served by the same
//! binary and FMI layer as CombiningGear (the instantiation token selects the model), and
//! packaged as its own FMU (`Motor.fmu`, `Load.fmu`, `Shaft.fmu`) whose binary is this
//! library under the model's identifier.
//!
//! Within a communication step the inputs are held; the states are integrated with the
//! classical fourth-order Runge–Kutta method ([`rk4`]) in equal substeps.
#![forbid(unsafe_code)]

pub mod load;
pub mod motor;
pub mod shaft;

/// Most substeps one `fmi2DoStep` of a partner may take; a longer step is refused before any
/// work (the step would take minutes).
pub const MAX_SUBSTEPS: f64 = 1e7;

/// Substeps of at most `h_max` seconds for a step of `h` seconds: at least one, or a
/// refusal that says why when there would be more than [`MAX_SUBSTEPS`].
pub fn substeps(h: f64, h_max: f64, what: &str) -> Result<u64, String> {
    let n = (h / h_max).ceil().max(1.0);
    if n.is_finite() && n <= MAX_SUBSTEPS {
        // In [1, 1e7]: exact as an integer.
        Ok(n as u64)
    } else {
        Err(format!(
            "a step of {h} s needs {n:e} substeps of at most {h_max:e} s ({what}); at most \
             {MAX_SUBSTEPS:e} per call: take shorter communication steps"
        ))
    }
}

/// One classical fourth-order Runge–Kutta step of size `h` from `(t, y)` for `y′ = f(t, y)`.
pub fn rk4<const N: usize>(
    f: impl Fn(f64, &[f64; N]) -> [f64; N],
    t: f64,
    y: &[f64; N],
    h: f64,
) -> [f64; N] {
    let at = |y: &[f64; N], k: &[f64; N], c: f64| -> [f64; N] {
        std::array::from_fn(|i| y[i] + c * k[i])
    };
    let k1 = f(t, y);
    let k2 = f(t + h / 2.0, &at(y, &k1, h / 2.0));
    let k3 = f(t + h / 2.0, &at(y, &k2, h / 2.0));
    let k4 = f(t + h, &at(y, &k3, h));
    std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_is_fourth_order_on_the_exponential() {
        // y′ = −y from 1 over 1 s: the error falls 16-fold per halving of the step.
        let run = |n: usize| {
            let h = 1.0 / n as f64;
            let mut y = [1.0];
            for k in 0..n {
                y = rk4(|_, y| [-y[0]], k as f64 * h, &y, h);
            }
            (y[0] - (-1.0f64).exp()).abs()
        };
        let ratio = run(10) / run(20);
        assert!((14.0..18.0).contains(&ratio), "{ratio}");
    }

    #[test]
    fn substeps_are_counted_and_capped() {
        assert_eq!(substeps(1e-3, 2.5e-4, "x"), Ok(4));
        assert_eq!(substeps(1e-9, 2.5e-4, "x"), Ok(1));
        assert!(substeps(1.0, 1e-9, "the lag")
            .unwrap_err()
            .contains("the lag"));
    }
}
