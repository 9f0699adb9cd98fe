//! The reference frame (29 equations) and the ideal physical substructure that the partition removes from it.
//!
//! All numbers come from the benchmark package (docs/benchmark.md "Reference structure" and
//! "Partition"): `data/frame/REF_K_matrix_29dof.csv`, `data/frame/REF_M_matrix_29dof.csv` and
//! `benchmark_constants.json` (`reference_rayleigh`, `ideal_PS`, `influence_vector_ones_at_1based`).
//!
//! Sign convention of the frame's equations: the SAP2000 model lies in the X-Z plane; a rotation equation
//! (R2, about +Y) is positive *clockwise* when the frame is drawn with X to the right and Z up. The interface
//! rotation that the coupler and the specimen use is counter-clockwise, hence theta = -U21
//! (docs/benchmark.md "Outputs").

use nalgebra::{DMatrix, DVector, Matrix3};

use crate::data;

/// Equation numbers of the reference frame, **0-based** (docs/benchmark.md gives them 1-based; see
/// `data/frame/REF_Joint_DOF.csv`).
pub mod dof {
    /// Number of equations of the reference frame (16 joints, 38 DOFs, 29 equations).
    pub const N_EQUATIONS: usize = 29;
    /// Storey 1 horizontal displacement (rigid diaphragm), equation 27: the interface x.
    pub const STOREY_1_X: usize = 27 - 1;
    /// Storey 2 horizontal displacement, equation 26: output x2.
    pub const STOREY_2_X: usize = 26 - 1;
    /// Storey 3 horizontal displacement, equation 13: output x3.
    pub const STOREY_3_X: usize = 13 - 1;
    /// Joint 7 (interface joint, driven by the actuators) vertical displacement, equation 20.
    pub const JOINT_7_VERTICAL: usize = 20 - 1;
    /// Joint 7 rotation, equation 21: the interface theta = -U21.
    pub const JOINT_7_ROTATION: usize = 21 - 1;
    /// Joint 6 rotation (the specimen's second top joint, not controlled), equation 29.
    pub const JOINT_6_ROTATION: usize = 29 - 1;
    /// Joint 12 rotation, equation 22: output theta2.
    pub const JOINT_12_ROTATION: usize = 22 - 1;
    /// Joint 16 rotation, equation 3: output theta3.
    pub const JOINT_16_ROTATION: usize = 3 - 1;
    /// The ideal PS's equations in the package's order [27, 29, 21] (`ideal_PS.dofs_1based`).
    pub const IDEAL_PS: [usize; 3] = [STOREY_1_X, JOINT_6_ROTATION, JOINT_7_ROTATION];
    /// The equations with a 1 in the ground-motion influence vector Gamma: 27, 26, 13.
    pub const GROUND_INFLUENCE: [usize; 3] = [STOREY_1_X, STOREY_2_X, STOREY_3_X];
}

/// Reference stiffness matrix K, 29 x 29 (N/m, N, N*m/rad), from `REF_K_matrix_29dof.csv`.
pub fn stiffness() -> DMatrix<f64> {
    data::csv_matrix("REF_K_matrix_29dof.csv", data::REF_K_CSV, dof::N_EQUATIONS)
}

/// Reference lumped mass matrix M, 29 x 29, diagonal, kg; zero on the 14 rotational equations.
pub fn mass() -> DMatrix<f64> {
    data::csv_matrix("REF_M_matrix_29dof.csv", data::REF_M_CSV, dof::N_EQUATIONS)
}

/// Ground-motion influence vector Gamma: ones at equations 27, 26, 13 (docs/benchmark.md "Reference
/// structure"; the package's `l`).
pub fn influence_vector() -> DVector<f64> {
    let mut gamma = DVector::zeros(dof::N_EQUATIONS);
    for i in dof::GROUND_INFLUENCE {
        gamma[i] = 1.0;
    }
    gamma
}

/// Rayleigh damping of the reference, C = a0 M + a1 K (docs/benchmark.md "Reference structure": 5 % at
/// 13.493 and 165.125 rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rayleigh {
    /// Mass-proportional coefficient a0, 1/s (1.2473724).
    pub a0_per_s: f64,
    /// Stiffness-proportional coefficient a1, s (5.5985399e-4).
    pub a1_s: f64,
    /// The two anchor frequencies, rad/s (13.493, 165.125).
    pub anchors_rad_s: [f64; 2],
    /// The damping ratio at the anchors (0.05).
    pub zeta: f64,
}

impl Rayleigh {
    /// The benchmark's coefficients (`reference_rayleigh` in `benchmark_constants.json`).
    pub fn benchmark() -> Self {
        Self {
            a0_per_s: data::number("/reference_rayleigh/a0"),
            a1_s: data::number("/reference_rayleigh/a1"),
            anchors_rad_s: [
                data::number("/reference_rayleigh/wi"),
                data::number("/reference_rayleigh/wj"),
            ],
            zeta: data::number("/reference_rayleigh/zeta"),
        }
    }

    /// Damping ratio of a mode at `omega_rad_s`: a0 / (2 omega) + a1 omega / 2.
    pub fn damping_ratio(&self, omega_rad_s: f64) -> f64 {
        self.a0_per_s / (2.0 * omega_rad_s) + self.a1_s * omega_rad_s / 2.0
    }
}

/// The ideal physical substructure (middle bay of storey 1) on equations [27, 29, 21] in that order
/// (`ideal_PS`; the package's `build_physical_ideal.m`). The partition is K_N = K - KP and C_N = C - CP on
/// the 9 entries (27,29,21) x (27,29,21), M_N(27,27) = M(27,27) - `mass_x_kg`.
///
/// Kept as the package has it: KP(29,21) = KP(21,29) = -2 E Ib / Lb, where the SAP2000 matrix has a positive
/// beam term (docs/benchmark.md "Partition": otherwise the published metrics are not reproduced);
/// `mass_x_kg` = 902.527 kg results from the package's steel density 785e3 kg/m^3 (100 x steel), and only
/// this mass is removed, the rotational masses being zeroed (`build_numerical.m`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealPs {
    /// KP, N/m, N, N*m/rad, on [U27, U29, U21].
    pub k: Matrix3<f64>,
    /// CP, N*s/m etc., on [U27, U29, U21].
    pub c: Matrix3<f64>,
    /// MP(1,1), kg: the mass removed from M(27,27) (902.527 kg).
    pub mass_x_kg: f64,
}

impl IdealPs {
    /// The benchmark's ideal PS.
    pub fn benchmark() -> Self {
        let dofs = data::numbers("/ideal_PS/dofs_1based");
        assert_eq!(
            dofs,
            [27.0, 29.0, 21.0],
            "ideal_PS.dofs_1based must be [27, 29, 21]"
        );
        Self {
            k: data::matrix("/ideal_PS/KP"),
            c: data::matrix("/ideal_PS/CP"),
            mass_x_kg: data::numbers("/ideal_PS/MP_diag_before_zeroing")[0],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `REF_Joint_DOF.csv`: joint, Ux, Uy, Uz, Rx, Ry, Rz equation numbers (1-based, 0 = restrained).
    const JOINT_DOF_CSV: &str = include_str!("../../../data/frame/REF_Joint_DOF.csv");

    fn joint_equations(joint: usize) -> (usize, usize, usize) {
        let row: Vec<usize> = JOINT_DOF_CSV
            .lines()
            .skip(1)
            .map(|l| {
                l.split(',')
                    .map(|f| f.trim().parse().unwrap())
                    .collect::<Vec<usize>>()
            })
            .find(|r| r[0] == joint)
            .unwrap();
        (row[1], row[3], row[5]) // Ux, Uz, Ry
    }

    #[test]
    fn dof_constants_agree_with_the_joint_table() {
        assert_eq!(
            joint_equations(7),
            (
                dof::STOREY_1_X + 1,
                dof::JOINT_7_VERTICAL + 1,
                dof::JOINT_7_ROTATION + 1
            )
        );
        assert_eq!(joint_equations(6).2, dof::JOINT_6_ROTATION + 1);
        assert_eq!(joint_equations(6).0, dof::STOREY_1_X + 1);
        assert_eq!(
            joint_equations(12),
            (dof::STOREY_2_X + 1, 23, dof::JOINT_12_ROTATION + 1)
        );
        assert_eq!(
            joint_equations(16),
            (dof::STOREY_3_X + 1, 4, dof::JOINT_16_ROTATION + 1)
        );
        let json: Vec<usize> = data::numbers("/influence_vector_ones_at_1based")
            .iter()
            .map(|&v| v as usize - 1)
            .collect();
        let mut ours = dof::GROUND_INFLUENCE.to_vec();
        ours.sort();
        assert_eq!(json, ours);
        assert_eq!(influence_vector().sum(), 3.0);
    }

    #[test]
    fn matrices_are_symmetric_positive_and_lumped() {
        let k = stiffness();
        let m = mass();
        assert!((&k - k.transpose()).amax() <= 1e-9 * k.amax());
        assert!(
            nalgebra::Cholesky::new(k.clone()).is_some(),
            "K must be positive definite"
        );
        assert_eq!(
            (&m - DMatrix::from_diagonal(&m.diagonal())).amax(),
            0.0,
            "M is diagonal"
        );
        let massless = m.diagonal().iter().filter(|&&v| v == 0.0).count();
        assert_eq!(massless, 14, "the 14 rotational equations carry no mass");
        for i in [dof::STOREY_1_X, dof::STOREY_2_X, dof::STOREY_3_X] {
            assert!(m[(i, i)] > 7000.0, "storey mass at {i}: {}", m[(i, i)]);
        }
        for i in [
            dof::JOINT_7_ROTATION,
            dof::JOINT_6_ROTATION,
            dof::JOINT_12_ROTATION,
            dof::JOINT_16_ROTATION,
        ] {
            assert_eq!(m[(i, i)], 0.0);
        }
    }

    #[test]
    fn rayleigh_gives_five_percent_at_the_anchors() {
        let r = Rayleigh::benchmark();
        assert!((r.a0_per_s - 1.2473724).abs() < 1e-7);
        assert!((r.a1_s - 5.5985399e-4).abs() < 1e-11);
        for w in r.anchors_rad_s {
            assert!((r.damping_ratio(w) - 0.05).abs() < 1e-12, "{w}");
        }
    }

    #[test]
    fn ideal_ps_is_the_packages_matrix() {
        // build_physical_ideal.m: KP = [6EIc/Lc^3, -3EIc/Lc^2, -3EIc/Lc^2; ., 3EIc/Lc + 4EIb/Lb, -2EIb/Lb; ...].
        let e = 200e9;
        let (lb, lc): (f64, f64) = (0.762, 0.635);
        let inch4 = 0.0254_f64.powi(4);
        let (ic, ib) = (2.520 * inch4, 0.6132 * inch4);
        let (kxx, kxr) = (6.0 * e * ic / lc.powi(3), -3.0 * e * ic / lc.powi(2));
        let (krr, kbeam) = (3.0 * e * ic / lc + 4.0 * e * ib / lb, -2.0 * e * ib / lb);
        let expected = Matrix3::new(kxx, kxr, kxr, kxr, krr, kbeam, kxr, kbeam, krr);
        let ps = IdealPs::benchmark();
        assert!(
            (ps.k - expected).amax() < 1e-6 * expected.amax(),
            "{}",
            ps.k - expected
        );
        assert!(ps.k[(1, 2)] < 0.0, "the package's sign at (29,21) is kept");
        assert!((ps.mass_x_kg - 902.527).abs() < 1e-3);
        assert!((ps.c - ps.c.transpose()).amax() < 1e-9);
    }
}
