//! The frame's matrices: the reference structure or the numerical substructure (docs/benchmark.md "Reference
//! structure" and "Partition"; the package's `build_reference.m` and `build_numerical.m`).

use marths_benchmark::{IdealPs, Rayleigh, dof, frame};
use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// Which frame a [`crate::Structure`] integrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameKind {
    /// The whole reference frame (the ground truth); specimen forces are ignored.
    Reference,
    /// The numerical substructure: reference minus the ideal physical substructure; the specimen's restoring
    /// force is fed back at equations 27, 21, 29.
    Substructure,
}

/// M, C, K of a frame, 29 x 29, N, m, kg, s.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Which frame.
    pub kind: FrameKind,
    /// Mass, kg (diagonal, zero on the rotational equations).
    pub m: DMatrix<f64>,
    /// Damping, N*s/m etc.
    pub c: DMatrix<f64>,
    /// Stiffness, N/m etc.
    pub k: DMatrix<f64>,
}

/// Undamped modes of a frame with its massless equations condensed out.
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// Natural frequencies, rad/s, ascending (one per equation with mass: 15).
    pub omega_rad_s: Vec<f64>,
    /// Mode shapes as columns, 29 entries each (massless equations by static condensation), mass-normalised
    /// (phi^T M phi = 1).
    pub shapes: DMatrix<f64>,
}

impl Frame {
    /// The frame of the given kind.
    pub fn new(kind: FrameKind) -> Self {
        match kind {
            FrameKind::Reference => Self::reference(),
            FrameKind::Substructure => Self::substructure(),
        }
    }

    /// The reference frame: K, M of the SAP2000 model, C = a0 M + a1 K (Rayleigh, 5 % at 13.493 and
    /// 165.125 rad/s).
    pub fn reference() -> Self {
        let (k, m) = (frame::stiffness(), frame::mass());
        let r = Rayleigh::benchmark();
        let c = &m * r.a0_per_s + &k * r.a1_s;
        Self {
            kind: FrameKind::Reference,
            m,
            c,
            k,
        }
    }

    /// The numerical substructure: K_N = K - KP and C_N = C - CP on the 9 entries (27,29,21) x (27,29,21),
    /// M_N(27,27) = M(27,27) - 902.527 kg, with the ideal PS as the package has it ([`IdealPs`]).
    pub fn substructure() -> Self {
        let Self {
            mut m,
            mut c,
            mut k,
            ..
        } = Self::reference();
        let ps = IdealPs::benchmark();
        for (i, &p) in dof::IDEAL_PS.iter().enumerate() {
            for (j, &q) in dof::IDEAL_PS.iter().enumerate() {
                k[(p, q)] -= ps.k[(i, j)];
                c[(p, q)] -= ps.c[(i, j)];
            }
        }
        m[(dof::STOREY_1_X, dof::STOREY_1_X)] -= ps.mass_x_kg;
        Self {
            kind: FrameKind::Substructure,
            m,
            c,
            k,
        }
    }

    /// The ground-load distribution M Gamma (the load is -M Gamma ag; for the NS its own M_N, as the package).
    pub fn ground_load_vector(&self) -> DVector<f64> {
        &self.m * frame::influence_vector()
    }

    /// Undamped modal analysis: the massless equations s are condensed statically,
    /// K_red = K_mm - K_ms K_ss^-1 K_sm (exact, they carry no inertia), then K_red phi = omega^2 M_mm phi.
    pub fn modes(&self) -> Modes {
        let n = self.m.nrows();
        let massive: Vec<usize> = (0..n).filter(|&i| self.m[(i, i)] > 0.0).collect();
        let massless: Vec<usize> = (0..n).filter(|&i| self.m[(i, i)] == 0.0).collect();
        let sub = |rows: &[usize], cols: &[usize]| {
            DMatrix::from_fn(rows.len(), cols.len(), |i, j| self.k[(rows[i], cols[j])])
        };
        let (kmm, kms, kss) = (
            sub(&massive, &massive),
            sub(&massive, &massless),
            sub(&massless, &massless),
        );
        // T = -K_ss^-1 K_sm maps the massive to the massless equations.
        let t = -kss
            .cholesky()
            .expect("K_ss is positive definite")
            .solve(&kms.transpose());
        let kred = &kmm + &kms * &t;
        let inv_sqrt_m = DVector::from_iterator(
            massive.len(),
            massive.iter().map(|&i| 1.0 / self.m[(i, i)].sqrt()),
        );
        let scaled = DMatrix::from_fn(massive.len(), massive.len(), |i, j| {
            inv_sqrt_m[i] * kred[(i, j)] * inv_sqrt_m[j]
        });
        let eigen = SymmetricEigen::new(scaled);
        let mut order: Vec<usize> = (0..massive.len()).collect();
        order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
        let omega_rad_s = order.iter().map(|&i| eigen.eigenvalues[i].sqrt()).collect();
        let mut shapes = DMatrix::zeros(n, massive.len());
        for (col, &mode) in order.iter().enumerate() {
            let phi_m = eigen.eigenvectors.column(mode).component_mul(&inv_sqrt_m);
            let phi_s = &t * &phi_m;
            for (r, &i) in massive.iter().enumerate() {
                shapes[(i, col)] = phi_m[r];
            }
            for (r, &i) in massless.iter().enumerate() {
                shapes[(i, col)] = phi_s[r];
            }
        }
        Modes {
            omega_rad_s,
            shapes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substructure_plus_ideal_ps_is_the_reference() {
        let (r, n) = (Frame::reference(), Frame::substructure());
        let ps = IdealPs::benchmark();
        let (dk, dc, dm) = (&r.k - &n.k, &r.c - &n.c, &r.m - &n.m);
        for i in 0..29 {
            for j in 0..29 {
                let (pi, pj) = (
                    dof::IDEAL_PS.iter().position(|&d| d == i),
                    dof::IDEAL_PS.iter().position(|&d| d == j),
                );
                let (ek, ec) = match (pi, pj) {
                    (Some(a), Some(b)) => (ps.k[(a, b)], ps.c[(a, b)]),
                    _ => (0.0, 0.0),
                };
                assert!(
                    (dk[(i, j)] - ek).abs() <= 1e-6 * ek.abs().max(1.0),
                    "K ({i},{j})"
                );
                assert!(
                    (dc[(i, j)] - ec).abs() <= 1e-9 * ec.abs().max(1.0),
                    "C ({i},{j})"
                );
                let em = if (i, j) == (dof::STOREY_1_X, dof::STOREY_1_X) {
                    ps.mass_x_kg
                } else {
                    0.0
                };
                assert!((dm[(i, j)] - em).abs() < 1e-9, "M ({i},{j})");
            }
        }
        let removed = r.ground_load_vector().sum() - n.ground_load_vector().sum();
        assert!(
            (removed - ps.mass_x_kg).abs() < 1e-9,
            "M_N Gamma lacks exactly MP(1,1)"
        );
    }

    #[test]
    fn modes_are_m_orthonormal_eigenvectors() {
        for frame in [Frame::reference(), Frame::substructure()] {
            let modes = frame.modes();
            assert_eq!(modes.omega_rad_s.len(), 15);
            let phi = &modes.shapes;
            let gram = phi.transpose() * &frame.m * phi;
            assert!(
                (gram - DMatrix::identity(15, 15)).amax() < 1e-9,
                "{:?}",
                frame.kind
            );
            for (j, w) in modes.omega_rad_s.iter().enumerate() {
                // K phi = omega^2 M phi on every equation (massless rows included: K phi = 0 there).
                let residual = &frame.k * phi.column(j) - &frame.m * phi.column(j) * (w * w);
                let scale = (&frame.k * phi.column(j)).amax();
                assert!(residual.amax() < 1e-8 * scale, "{:?} mode {j}", frame.kind);
            }
        }
    }
}
