//! Dense matrix functions: exponential, sign function, Lyapunov equations, eigenvalues.

use crate::{C64, ControlError, Mat, Result};

/// Inverse via LU, with an error naming the caller when the matrix is singular.
pub fn inv(a: &Mat, what: &'static str) -> Result<Mat> {
    a.clone()
        .lu()
        .try_inverse()
        .ok_or(ControlError::Singular(what))
}

/// Solves `a x = b` via LU.
pub fn solve(a: &Mat, b: &Mat, what: &'static str) -> Result<Mat> {
    a.clone().lu().solve(b).ok_or(ControlError::Singular(what))
}

/// Induced 1-norm (maximum absolute column sum).
pub fn norm1(a: &Mat) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Iteration limit of the Schur and SVD decompositions (nalgebra's default is unbounded, which
/// hangs on matrices with non-finite or astronomically large entries).
pub const MAX_QR_ITERATIONS: usize = 10_000;

/// Eigenvalues of a real square matrix (real Schur form). A matrix with non-finite entries, or one
/// whose Schur iteration does not converge, yields NaN eigenvalues (so that stability checks fail
/// instead of hanging).
pub fn eigenvalues(a: &Mat) -> Vec<C64> {
    let n = a.nrows();
    if n == 0 {
        return Vec::new();
    }
    let nan = || vec![C64::new(f64::NAN, f64::NAN); n];
    if !a.iter().all(|v| v.is_finite()) {
        return nan();
    }
    match nalgebra::Schur::try_new(a.clone(), f64::EPSILON, MAX_QR_ITERATIONS) {
        Some(s) => s.complex_eigenvalues().iter().copied().collect(),
        None => nan(),
    }
}

/// Checks that every entry of `m` is finite; `what` names the matrix in the error.
pub fn check_finite(m: &Mat, what: &str) -> Result<()> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter(format!(
            "{what} has non-finite entries (a parameter is out of any usable range)"
        )))
    }
}

/// Spectral radius max |lambda_i|.
pub fn spectral_radius(a: &Mat) -> f64 {
    eigenvalues(a).iter().map(|l| l.norm()).fold(0.0, f64::max)
}

/// Matrix exponential by scaling and squaring with the degree-13 Pade approximant
/// (Higham, SIAM J. Matrix Anal. Appl. 26 (2005) 1179-1193, Algorithm 2.3 with m = 13).
pub fn expm(a: &Mat) -> Mat {
    let n = a.nrows();
    const B: [f64; 14] = [
        64764752532480000.0,
        32382376266240000.0,
        7771770303897600.0,
        1187353796428800.0,
        129060195264000.0,
        10559470521600.0,
        670442572800.0,
        33522128640.0,
        1323241920.0,
        40840800.0,
        960960.0,
        16380.0,
        182.0,
        1.0,
    ];
    const THETA13: f64 = 5.371920351148152;
    let norm = norm1(a);
    let s = if norm > THETA13 {
        (norm / THETA13).log2().ceil() as i32
    } else {
        0
    };
    let a = a / 2f64.powi(s);
    let id = Mat::identity(n, n);
    let a2 = &a * &a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let u_inner = &a6 * (&a6 * B[13] + &a4 * B[11] + &a2 * B[9])
        + &a6 * B[7]
        + &a4 * B[5]
        + &a2 * B[3]
        + &id * B[1];
    let u = &a * u_inner;
    let v = &a6 * (&a6 * B[12] + &a4 * B[10] + &a2 * B[8])
        + &a6 * B[6]
        + &a4 * B[4]
        + &a2 * B[2]
        + &id * B[0];
    let p = &v + &u;
    let q = &v - &u;
    // q is well conditioned for ||a|| <= theta13 (Higham 2005).
    let mut r = q
        .lu()
        .solve(&p)
        .expect("Pade denominator of expm is nonsingular after scaling");
    for _ in 0..s {
        r = &r * &r;
    }
    r
}

/// The Newton iteration's determinant scaling c = |det Z|^(-1/n) while it is far from convergence
/// (relative change of the last step above 1e-2), 1 (plain Newton) near the end.
fn determinant_scaling(z: &Mat, change: f64) -> f64 {
    if change > 1e-2 {
        let log_det: f64 = z
            .clone()
            .lu()
            .u()
            .diagonal()
            .iter()
            .map(|d| d.abs().ln())
            .sum();
        (-log_det / z.nrows() as f64).exp()
    } else {
        1.0
    }
}

/// Matrix sign function by the Newton iteration with determinant scaling
/// (Byers 1987; Higham, Functions of Matrices, 2008, sec. 5.5):
/// `Z <- (c Z + (c Z)^-1) / 2`, `c = |det Z|^(-1/n)`.
/// Fails when `a` has eigenvalues on (or numerically near) the imaginary axis.
pub fn sign(a: &Mat, what: &'static str) -> Result<Mat> {
    let n = a.nrows();
    let mut z = a.clone();
    let mut change = f64::INFINITY;
    for k in 0..100 {
        let lu = z.clone().lu();
        let zi = lu.try_inverse().ok_or(ControlError::Singular(what))?;
        // Determinant scaling while far from convergence; plain Newton near the end.
        let c = determinant_scaling(&z, change);
        let next = (&z * c + &zi / c) * 0.5;
        change = norm1(&(&next - &z)) / norm1(&next).max(f64::MIN_POSITIVE);
        z = next;
        if !z.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NoConvergence {
                what,
                iterations: k + 1,
                change,
            });
        }
        if change < 1e-13
            || (k > 5 && change < 1e-10 && (&z * &z - Mat::identity(n, n)).norm() < 1e-8 * n as f64)
        {
            return Ok(z);
        }
    }
    Err(ControlError::NoConvergence {
        what,
        iterations: 100,
        change,
    })
}

/// Solves the continuous Lyapunov equation `A X + X A^T + Q = 0` for Hurwitz `A`
/// with the scaled sign-function iteration of Roberts (1980):
/// `A <- (c A + (c A)^-1)/2`, `Q <- (c Q + A^-1 Q A^-T / c)/2`, then `X = Q_inf / 2`.
pub fn lyap(a: &Mat, q: &Mat) -> Result<Mat> {
    let n = a.nrows();
    if a.ncols() != n || q.nrows() != n || q.ncols() != n {
        return Err(ControlError::Dimension(
            "lyap: A and Q must be square and of equal size".into(),
        ));
    }
    if n == 0 {
        return Ok(Mat::zeros(0, 0));
    }
    let mut ak = a.clone();
    let mut qk = q.clone();
    let mut change = f64::INFINITY;
    for k in 0..100 {
        let ai = inv(&ak, "lyap (A has an eigenvalue at 0)")?;
        let c = determinant_scaling(&ak, change);
        let a_next = (&ak * c + &ai / c) * 0.5;
        let q_next = (&qk * c + &ai * &qk * ai.transpose() / c) * 0.5;
        change = norm1(&(&a_next - &ak)) / norm1(&a_next);
        ak = a_next;
        qk = q_next;
        if !ak.iter().all(|v| v.is_finite()) {
            break;
        }
        if change < 1e-13 {
            // A_k -> -I for a Hurwitz A; anything else means A was not stable.
            if (&ak + Mat::identity(n, n)).norm() > 1e-6 * n as f64 {
                return Err(ControlError::Unstable("lyap: A".into()));
            }
            let x = qk * 0.5;
            return Ok((&x + x.transpose()) * 0.5);
        }
        let _ = k;
    }
    Err(ControlError::NoConvergence {
        what: "lyap sign iteration",
        iterations: 100,
        change,
    })
}

/// Solves the discrete Lyapunov (Stein) equation `A X A^T - X + Q = 0` for Schur-stable `A`
/// by Smith's doubling: `X <- X + A_k X A_k^T`, `A_k <- A_k^2`.
pub fn dlyap(a: &Mat, q: &Mat) -> Result<Mat> {
    if spectral_radius(a) >= 1.0 {
        return Err(ControlError::Unstable(
            "dlyap: A (spectral radius >= 1)".into(),
        ));
    }
    let mut ak = a.clone();
    let mut x = q.clone();
    for k in 0..64 {
        let dx = &ak * &x * ak.transpose();
        x += &dx;
        ak = &ak * &ak;
        if dx.norm() <= 1e-16 * x.norm() || ak.norm() < 1e-300 {
            return Ok((&x + x.transpose()) * 0.5);
        }
        let _ = k;
    }
    Err(ControlError::NoConvergence {
        what: "dlyap doubling",
        iterations: 64,
        change: f64::NAN,
    })
}

/// Symmetric eigen-decomposition based factor `L` with `P = L L^T` for a positive semidefinite `P`
/// (negative round-off eigenvalues are clamped to zero).
pub fn psd_factor(p: &Mat) -> Mat {
    let sym = (p + p.transpose()) * 0.5;
    let Some(eig) = nalgebra::SymmetricEigen::try_new(sym, f64::EPSILON, MAX_QR_ITERATIONS) else {
        return Mat::from_element(p.nrows(), p.ncols(), f64::NAN);
    };
    let mut l = eig.eigenvectors.clone();
    for (j, lam) in eig.eigenvalues.iter().enumerate() {
        let s = lam.max(0.0).sqrt();
        l.column_mut(j).scale_mut(s);
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_of_rotation_generator_is_rotation() {
        // exp([[0, w], [-w, 0]] t) = [[cos, sin], [-sin, cos]]; large w t exercises scaling and squaring.
        let w = 40.0;
        let a = Mat::from_row_slice(2, 2, &[0.0, w, -w, 0.0]);
        let e = expm(&a);
        let expected = Mat::from_row_slice(2, 2, &[w.cos(), w.sin(), -w.sin(), w.cos()]);
        assert!((e - expected).norm() < 1e-12);
    }

    #[test]
    fn expm_of_jordan_block() {
        // exp([[l, 1], [0, l]]) = e^l [[1, 1], [0, 1]].
        let l = -3.0;
        let e = expm(&Mat::from_row_slice(2, 2, &[l, 1.0, 0.0, l]));
        let expected = Mat::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]) * l.exp();
        assert!((e - expected).norm() < 1e-14);
    }

    #[test]
    fn sign_of_diagonalisable_matrix() {
        // sign(V diag(-2, 3) V^-1) = V diag(-1, 1) V^-1.
        let v = Mat::from_row_slice(2, 2, &[1.0, 2.0, 0.5, 3.0]);
        let vi = v.clone().try_inverse().unwrap();
        let a = &v * Mat::from_diagonal(&nalgebra::DVector::from_vec(vec![-2.0, 3.0])) * &vi;
        let s = sign(&a, "test").unwrap();
        let expected = &v * Mat::from_diagonal(&nalgebra::DVector::from_vec(vec![-1.0, 1.0])) * &vi;
        assert!((s - expected).norm() < 1e-12);
    }

    #[test]
    fn sign_fails_on_imaginary_axis() {
        let a = Mat::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
        assert!(sign(&a, "test").is_err());
    }

    #[test]
    fn lyap_scalar_and_residual() {
        // a x + x a + q = 0 -> x = -q / (2a).
        let x = lyap(
            &Mat::from_element(1, 1, -4.0),
            &Mat::from_element(1, 1, 2.0),
        )
        .unwrap();
        assert!((x[(0, 0)] - 0.25).abs() < 1e-15);
        let a = Mat::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, -3.0, -1.0, 1.0, 0.0, 0.0, -20.0]);
        let q = Mat::from_row_slice(3, 3, &[2.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 1.0]);
        let x = lyap(&a, &q).unwrap();
        let r = &a * &x + &x * a.transpose() + &q;
        assert!(r.norm() < 1e-12 * q.norm());
        assert!(lyap(&(-a), &q).is_err(), "unstable A must be reported");
    }

    #[test]
    fn dlyap_residual() {
        let a = Mat::from_row_slice(2, 2, &[0.9, 0.2, -0.1, 0.7]);
        let q = Mat::identity(2, 2);
        let x = dlyap(&a, &q).unwrap();
        assert!((&a * &x * a.transpose() - &x + &q).norm() < 1e-13);
    }
}
