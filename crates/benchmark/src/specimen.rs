//! The specimen's restoring force: the package's 5-DOF "physical frame" (`physicalFrame_feedbackForce.m`,
//! Simulink block "Feedback Force Computation"; docs/benchmark.md "Partition").
//!
//! # Coordinates and sign convention
//! The 5-DOF model is a one-bay portal with pinned bases, in the usual x-right / y-up plane, rotations
//! counter-clockwise: u5 = [x (joint 7 = 6, horizontal), theta_1 (joint 7), theta_2 (joint 6), theta_3 (base
//! under joint 6), theta_4 (base under joint 7)]. The frame's rotation equations are clockwise-positive
//! (SAP2000, rotation about +Y of the X-Z plane), so theta_1 = -U21 and theta_2 = -U29, while x = U27.
//!
//! Only x and theta_1 are imposed (by the actuators); the other three follow by static condensation,
//! [theta_2, theta_3, theta_4] = G [x, theta_1], G = -Koo^-1 Kot. The input theta is therefore the interface
//! rotation theta = -U21 that the structure outputs and the coupler reconstructs, *not* U21.
//!
//! With du5, ddu5 from backward differences at dt, f = K5 u5 + C5 du5 + M5 ddu5 is the force the specimen
//! resists with, along u5. Expressed along the frame's equations (virtual work, theta_1 = -U21,
//! theta_2 = -U29) it is [F(27), F(21), F(29)] = [f1, -f2, -f3]: that is [`InterfaceForce`], which the
//! numerical substructure adds to its restoring forces at equations 27, 21, 29 (its load vector is
//! R = ... - F - M_N Gamma ag, i.e. M_N a + C_N v + K_N u + F = -M_N Gamma ag).

use nalgebra::{Matrix3x2, Matrix5, Vector2, Vector5};

use crate::data;

/// The specimen's restoring force on the numerical substructure, along the frame's equations
/// (NS sign convention, interfaces.md `f_x, m_j7, m_j6`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InterfaceForce {
    /// Horizontal force on equation 27 (storey 1), N: f1.
    pub f_x: f64,
    /// Moment on equation 21 (joint 7 rotation), N*m: -f2.
    pub m_j7: f64,
    /// Moment on equation 29 (joint 6 rotation), N*m: -f3.
    pub m_j6: f64,
}

impl InterfaceForce {
    /// No force.
    pub const ZERO: Self = Self {
        f_x: 0.0,
        m_j7: 0.0,
        m_j6: 0.0,
    };
}

/// The 5-DOF specimen's matrices (`physical_frame_5dof` in `benchmark_constants.json`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecimenMatrices {
    /// K5, N/m, N, N*m/rad.
    pub k: Matrix5<f64>,
    /// C5 (modal damping, 5 % in every mode).
    pub c: Matrix5<f64>,
    /// M5, diagonal, kg and kg*m^2.
    pub m: Matrix5<f64>,
    /// G = -Koo^-1 Kot: [theta_2, theta_3, theta_4] from [x, theta_1].
    pub g: Matrix3x2<f64>,
}

impl SpecimenMatrices {
    /// The benchmark's specimen.
    pub fn benchmark() -> Self {
        Self {
            k: data::matrix("/physical_frame_5dof/K5"),
            c: data::matrix("/physical_frame_5dof/C5"),
            m: Matrix5::from_diagonal(&Vector5::from_vec(data::numbers(
                "/physical_frame_5dof/M5_diag",
            ))),
            g: data::matrix("/physical_frame_5dof/condensation_G(-inv(Koo)Kot)"),
        }
    }

    /// u5 = [x, theta, G [x, theta]] for an imposed interface displacement `x_m` and rotation `theta_rad`
    /// (counter-clockwise, = -U21).
    pub fn displacement(&self, x_m: f64, theta_rad: f64) -> Vector5<f64> {
        let others = self.g * Vector2::new(x_m, theta_rad);
        Vector5::new(x_m, theta_rad, others[0], others[1], others[2])
    }
}

/// The specimen's state: u5 and its backward-difference velocity at the last committed step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpecimenState {
    /// u5 of the last step, m and rad.
    pub u5: [f64; 5],
    /// du5 of the last step, m/s and rad/s.
    pub du5: [f64; 5],
}

/// The specimen with its backward-difference memory. Starts at rest (u5 = du5 = 0, as Simulink's
/// Derivative blocks do).
#[derive(Debug, Clone, PartialEq)]
pub struct Specimen {
    matrices: SpecimenMatrices,
    state: SpecimenState,
}

impl Default for Specimen {
    fn default() -> Self {
        Self::new()
    }
}

impl Specimen {
    /// The benchmark's specimen at rest.
    pub fn new() -> Self {
        Self {
            matrices: SpecimenMatrices::benchmark(),
            state: SpecimenState::default(),
        }
    }

    /// The matrices.
    pub fn matrices(&self) -> &SpecimenMatrices {
        &self.matrices
    }

    /// The restoring force for the interface pose (`x_m`, `theta_rad` = -U21) reached `dt_s` after the last
    /// committed step, without committing it (for outputs evaluated more than once per step).
    pub fn force(&self, x_m: f64, theta_rad: f64, dt_s: f64) -> InterfaceForce {
        self.evaluate(x_m, theta_rad, dt_s).0
    }

    /// As [`Specimen::force`], and commits the step: the pose becomes the backward differences' memory.
    pub fn step(&mut self, x_m: f64, theta_rad: f64, dt_s: f64) -> InterfaceForce {
        let (force, u5, du5) = self.evaluate(x_m, theta_rad, dt_s);
        self.state = SpecimenState {
            u5: u5.into(),
            du5: du5.into(),
        };
        force
    }

    /// The committed state (for FMU state serialisation).
    pub fn state(&self) -> SpecimenState {
        self.state
    }

    /// Restores a state from [`Specimen::state`].
    pub fn set_state(&mut self, state: SpecimenState) {
        self.state = state;
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.state = SpecimenState::default();
    }

    fn evaluate(
        &self,
        x_m: f64,
        theta_rad: f64,
        dt_s: f64,
    ) -> (InterfaceForce, Vector5<f64>, Vector5<f64>) {
        let m = &self.matrices;
        let u5 = m.displacement(x_m, theta_rad);
        let du5 = (u5 - Vector5::from(self.state.u5)) / dt_s;
        let ddu5 = (du5 - Vector5::from(self.state.du5)) / dt_s;
        let f = m.k * u5 + m.c * du5 + m.m * ddu5;
        (
            InterfaceForce {
                f_x: f[0],
                m_j7: -f[1],
                m_j6: -f[2],
            },
            u5,
            du5,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::IdealPs;
    use nalgebra::{Matrix2, Matrix3};

    #[test]
    fn condensation_matrix_and_frequencies_are_consistent_with_k5_m5() {
        let m = SpecimenMatrices::benchmark();
        let koo = m.k.fixed_view::<3, 3>(2, 2).into_owned();
        let kot = m.k.fixed_view::<3, 2>(2, 0).into_owned();
        let g = -koo.try_inverse().unwrap() * kot;
        assert!((g - m.g).amax() < 1e-12, "{}", g - m.g);
        // Pinned base under joint 7: theta_4 = -(3/(2 Lc)) x - theta_1 / 2 with Lc = 0.64135 m.
        assert!((m.g[(2, 1)] + 0.5).abs() < 1e-12);
        assert!((m.g[(2, 0)] + 1.5 / 0.64135).abs() < 1e-9);
        // The package's natural frequencies (rounded to 0.01 rad/s).
        let minv_sqrt = Matrix5::from_diagonal(&m.m.diagonal().map(|v| 1.0 / v.sqrt()));
        let mut w: Vec<f64> = (minv_sqrt * m.k * minv_sqrt)
            .symmetric_eigenvalues()
            .iter()
            .map(|l| l.sqrt())
            .collect();
        w.sort_by(f64::total_cmp);
        for (ours, package) in w
            .iter()
            .zip(crate::data::numbers("/physical_frame_5dof/freqs_rad_s"))
        {
            assert!((ours - package).abs() < 0.006, "{ours} vs {package}");
        }
    }

    #[test]
    fn static_pose_gives_the_condensed_stiffness_and_no_force_on_condensed_dofs() {
        let mut s = Specimen::new();
        let dt = crate::DT_S;
        let (x, theta) = (0.004, 0.002);
        for _ in 0..3 {
            s.step(x, theta, dt); // constant pose: du5 = ddu5 = 0 from the third step on
        }
        let f_vec = {
            let m = s.matrices();
            m.k * m.displacement(x, theta)
        };
        assert!(
            f_vec[2].abs() < 1e-8 * f_vec[0].abs(),
            "condensed DOFs carry no force: {f_vec}"
        );
        let f = s.force(x, theta, dt);
        assert!(
            (f.f_x - f_vec[0]).abs() < 1e-6
                && (f.m_j7 + f_vec[1]).abs() < 1e-6
                && f.m_j6.abs() < 1e-6
        );
    }

    #[test]
    fn specimen_and_ideal_ps_agree_in_sign_and_order_of_magnitude() {
        // Both condensed to the imposed DOFs (U29 free, no moment on it) and written in the frame's equations
        // [U27, U21], with theta = -U21 entering the specimen. The ideal PS is KP on [U27, U29, U21]; the
        // specimen is K5 on u5 with F(27) = f1, F(21) = -f2. The two are different frames (Lc 0.641 vs 0.635 m,
        // Ic x 0.7, Ib 4.21e-7 vs 2.55e-7 m^4, the package's sign of KP(29,21)), so only signs and orders of
        // magnitude can agree; a wrong theta sign would flip the off-diagonal terms.
        let kp = IdealPs::benchmark().k;
        let p = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0); // [27,29,21] -> [27,21,29]
        let k = p * kp * p.transpose();
        let ktt = k.fixed_view::<2, 2>(0, 0).into_owned();
        let kto = k.fixed_view::<2, 1>(0, 2).into_owned();
        let ideal: Matrix2<f64> = ktt - kto * kto.transpose() / k[(2, 2)];

        let mut specimen_in_frame = Matrix2::zeros();
        for (j, (u27, u21)) in [(1e-3, 0.0), (0.0, 1e-3)].into_iter().enumerate() {
            let mut s = Specimen::new();
            let f = (0..3)
                .map(|_| s.step(u27, -u21, crate::DT_S))
                .last()
                .unwrap();
            specimen_in_frame[(0, j)] = f.f_x / 1e-3;
            specimen_in_frame[(1, j)] = f.m_j7 / 1e-3;
        }
        println!("condensed on [U27, U21]: specimen {specimen_in_frame} ideal PS {ideal}");
        for i in 0..2 {
            for j in 0..2 {
                let ratio = specimen_in_frame[(i, j)] / ideal[(i, j)];
                assert!(
                    (0.3..3.0).contains(&ratio),
                    "({i},{j}): specimen {specimen_in_frame} vs ideal {ideal}"
                );
            }
        }
        assert!(
            ideal[(0, 1)] < 0.0,
            "x-U21 coupling is negative in the clockwise frame convention"
        );
    }

    #[test]
    fn dynamic_force_uses_backward_differences() {
        let mut s = Specimen::new();
        let dt = crate::DT_S;
        let poses = [(1e-3, 2e-4), (3e-3, -1e-4), (2e-3, 5e-4)];
        let m = *s.matrices();
        let (mut u_prev, mut du_prev) = (Vector5::zeros(), Vector5::zeros());
        for (x, th) in poses {
            let peek = s.force(x, th, dt);
            let f = s.step(x, th, dt);
            assert_eq!(peek, f, "force() does not commit");
            let u = m.displacement(x, th);
            let du = (u - u_prev) / dt;
            let ddu = (du - du_prev) / dt;
            let expected = m.k * u + m.c * du + m.m * ddu;
            assert!((f.f_x - expected[0]).abs() <= 1e-9 * expected[0].abs());
            assert!((f.m_j7 + expected[1]).abs() <= 1e-9 * expected[1].abs());
            assert!((f.m_j6 + expected[2]).abs() <= 1e-9 * expected[2].abs().max(1.0));
            (u_prev, du_prev) = (u, du);
        }
        let saved = s.state();
        let next = s.step(0.0, 0.0, dt);
        s.set_state(saved);
        assert_eq!(s.step(0.0, 0.0, dt), next);
        s.reset();
        assert_eq!(s.state(), SpecimenState::default());
    }
}
