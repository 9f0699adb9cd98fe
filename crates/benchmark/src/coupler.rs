//! Coupler kinematics: two horizontal actuators drive joint 7 in x and theta (docs/benchmark.md "Coupler
//! kinematics"; the package's `fcn_coupler_geometry.m` and the Simulink blocks "Coordinate transformation").
//!
//! theta is the interface rotation in the specimen's (counter-clockwise) sense, theta = -U21.

use crate::data;

/// Coupler geometry: actuator i is attached at distance `dv` from joint 7, at angle `alpha_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coupler {
    /// Lever length dv = sqrt(xv^2 + yv^2), m (0.295394 m).
    pub dv_m: f64,
    /// Attachment angles alpha_1 = -25.4633 deg, alpha_2 = +25.4633 deg, in rad.
    pub alpha_rad: [f64; 2],
    /// cos(alpha_i) and 2 dv sin(alpha_2), computed once (the kinematics run at every point).
    cos_alpha: [f64; 2],
    two_dv_sin_alpha2: f64,
}

impl Coupler {
    /// The benchmark's coupler (`coupler` in `benchmark_constants.json`).
    pub fn benchmark() -> Self {
        Self::new(
            data::number("/coupler/dv"),
            [
                data::number("/coupler/alpha1_deg").to_radians(),
                data::number("/coupler/alpha2_deg").to_radians(),
            ],
        )
    }

    /// A coupler of lever `dv_m` (m) and attachment angles `alpha_rad`.
    pub fn new(dv_m: f64, alpha_rad: [f64; 2]) -> Self {
        Self {
            dv_m,
            alpha_rad,
            cos_alpha: alpha_rad.map(f64::cos),
            two_dv_sin_alpha2: 2.0 * dv_m * alpha_rad[1].sin(),
        }
    }

    /// Frame -> actuator targets: x_t,i = 1000 (x + dv (cos(theta + alpha_i) - cos alpha_i)), mm, for the
    /// interface displacement `x_m` (m) and rotation `theta_rad` (rad). Linearised: x_t,1,2 = x +- 0.127 theta.
    pub fn actuator_targets_mm(&self, x_m: f64, theta_rad: f64) -> [f64; 2] {
        std::array::from_fn(|i| {
            let alpha = self.alpha_rad[i];
            1000.0 * (x_m + self.dv_m * ((theta_rad + alpha).cos() - self.cos_alpha[i]))
        })
    }

    /// The largest difference of the two actuator displacements that the coupler can take, mm:
    /// |x1 - x2| = 2 dv sin(alpha_2) |sin theta| (254.0 mm at theta = 90 degrees). Beyond it
    /// [`Coupler::interface_from_actuators`] has no solution (NaN).
    pub fn stroke_difference_limit_mm(&self) -> f64 {
        1000.0 * self.two_dv_sin_alpha2
    }

    /// Actuators -> frame: from the actuator displacements (mm), the interface (x in m, theta in rad):
    /// s = (x1 - x2) / (2 dv sin alpha_2) = sin theta, theta = asin s, x = x1 - dv (cos(alpha_1 + theta) - cos alpha_1).
    ///
    /// This is the exact inverse of [`Coupler::actuator_targets_mm`]. The package writes
    /// cos(alpha_1 + s) in the last formula, i.e. sin theta in place of theta; the two differ by
    /// dv sin(alpha_1 + theta) (sin theta - theta), about 0.021 theta^3 m: 2e-5 mm at theta = 0.01 rad,
    /// far below the sensor noise (0.0124 mm).
    pub fn interface_from_actuators(&self, x_mm: [f64; 2]) -> (f64, f64) {
        let [x1, x2] = x_mm.map(|v| v / 1000.0);
        let s = (x1 - x2) / self.two_dv_sin_alpha2;
        let theta = s.asin();
        (
            x1 - self.dv_m * ((self.alpha_rad[0] + theta).cos() - self.cos_alpha[0]),
            theta,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_is_the_packages() {
        let c = Coupler::benchmark();
        assert!((c.dv_m - (0.2667_f64.powi(2) + 0.127_f64.powi(2)).sqrt()).abs() < 1e-15);
        assert!((c.dv_m - 0.295394).abs() < 1e-6);
        assert_eq!(c.alpha_rad[0], -c.alpha_rad[1]);
        // alpha = atan(yv / xv) to the 4 decimals of a degree the package writes.
        assert!(
            (c.alpha_rad[1].to_degrees() - (0.127_f64 / 0.2667).atan().to_degrees()).abs() < 1e-4
        );
    }

    #[test]
    fn round_trip_is_exact() {
        let c = Coupler::benchmark();
        for &(x_m, theta) in &[
            (0.0, 0.0),
            (0.012, 0.004),
            (-0.03, 0.02),
            (0.005, -0.05),
            (1e-6, -1e-7),
        ] {
            let targets = c.actuator_targets_mm(x_m, theta);
            let (x_back, theta_back) = c.interface_from_actuators(targets);
            assert!((x_back - x_m).abs() < 1e-12, "x {x_m}: {x_back}");
            assert!(
                (theta_back - theta).abs() < 1e-12,
                "theta {theta}: {theta_back}"
            );
        }
    }

    #[test]
    fn linearisation_has_the_0127_m_lever() {
        let c = Coupler::benchmark();
        let h = 1e-7;
        let [t1, t2] = c.actuator_targets_mm(0.0, h);
        // d x_t,i / d theta at 0 = -dv sin alpha_i = -+ yv: +-0.127 m (= 127 mm/rad).
        assert!((t1 / h - 127.0).abs() < 1e-3, "{}", t1 / h);
        assert!((t2 / h + 127.0).abs() < 1e-3, "{}", t2 / h);
        let [u1, u2] = c.actuator_targets_mm(0.01, 0.0);
        assert!((u1 - 10.0).abs() < 1e-12 && (u2 - 10.0).abs() < 1e-12);
    }

    #[test]
    fn the_packages_inverse_differs_by_a_cubic_term() {
        let c = Coupler::benchmark();
        let (x_m, theta) = (0.01, 0.01);
        let [x1, x2] = c.actuator_targets_mm(x_m, theta).map(|v| v / 1000.0);
        let s = (x1 - x2) / (2.0 * c.dv_m * c.alpha_rad[1].sin());
        let x_package = x1 - c.dv_m * ((c.alpha_rad[0] + s).cos() - c.alpha_rad[0].cos());
        let predicted = c.dv_m * (c.alpha_rad[0] + theta).sin() * (theta.sin() - theta);
        assert!(
            ((x_package - x_m) - predicted).abs() < 1e-3 * predicted.abs(),
            "{}",
            x_package - x_m
        );
        assert!(
            (x_package - x_m).abs() < 3e-8,
            "below 3e-5 mm at theta = 0.01 rad"
        );
    }
}
