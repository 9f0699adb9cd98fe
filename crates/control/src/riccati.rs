//! Algebraic Riccati equations.
//!
//! * Continuous: `A'X + XA - XGX + Q = 0` with `G = B R^-1 B'` (cross term folded in), solved by the
//!   matrix sign function of the Hamiltonian (Gardiner & Laub 1986; Byers 1987), then polished by
//!   Newton-Kleinman steps, with a relative-residual check.
//! * Discrete: `A'XA - X - (A'XB + S)(R + B'XB)^-1 (B'XA + S') + Q = 0`, solved by the structured
//!   doubling algorithm (Chu, Fan, Lin & Wang 2004), with a relative-residual check.
//!
//! Both return the stabilising solution or an error; they never return an unverified answer.

use crate::linalg::{inv, lyap, sign, solve};
use crate::{ControlError, Mat, Result};

/// Residual tolerance accepted by the solvers (relative, see [`care_residual`]).
pub const RESIDUAL_TOL: f64 = 1e-9;

/// Relative residual of `A'X + XA - XGX + Q = 0`:
/// `||res||_F / (||Q||_F + 2 ||A||_F ||X||_F + ||G||_F ||X||_F^2)`.
pub fn care_residual(a: &Mat, g: &Mat, q: &Mat, x: &Mat) -> f64 {
    let res = a.transpose() * x + x * a - x * g * x + q;
    let xn = x.norm();
    res.norm() / (q.norm() + 2.0 * a.norm() * xn + g.norm() * xn * xn).max(f64::MIN_POSITIVE)
}

/// Stabilising solution of `A'X + XA - XGX + Q = 0` (`G`, `Q` symmetric).
/// Returns `(X, relative residual)`.
pub fn care_g(a: &Mat, g: &Mat, q: &Mat) -> Result<(Mat, f64)> {
    let n = a.nrows();
    if a.ncols() != n || g.shape() != (n, n) || q.shape() != (n, n) {
        return Err(ControlError::Dimension(
            "care: A, G, Q must be n x n".into(),
        ));
    }
    if n == 0 {
        return Ok((Mat::zeros(0, 0), 0.0));
    }
    // Hamiltonian H = [[A, -G], [-Q, -A']]; its stable invariant subspace is span [I; X].
    let mut h = Mat::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let ill_posed = |residual| ControlError::NoStabilisingSolution {
        what: "continuous Riccati equation",
        residual,
    };
    let w = sign(&h, "care: Hamiltonian sign function").map_err(|_| ill_posed(f64::NAN))?;
    // (W + I) [I; X] = 0  =>  [W12; W22 + I] X = -[W11 + I; W21], solved in the least-squares sense.
    let mut lhs = Mat::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&w.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(w.view((n, n), (n, n)) + Mat::identity(n, n)));
    let mut rhs = Mat::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(w.view((0, 0), (n, n)) + Mat::identity(n, n))));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-w.view((n, 0), (n, n))));
    let qr = lhs.qr();
    let qt_rhs = qr.q().transpose() * rhs;
    let r = qr.r();
    let mut x = r
        .solve_upper_triangular(&qt_rhs)
        .ok_or_else(|| ill_posed(f64::NAN))?;
    x = (&x + x.transpose()) * 0.5;
    if !x.iter().all(|v| v.is_finite()) {
        return Err(ill_posed(f64::NAN));
    }
    // Newton-Kleinman refinement: (A - GX)' N + N (A - GX) + Res(X) = 0, X <- X + N.
    let mut residual = care_residual(a, g, q, &x);
    for _ in 0..4 {
        if residual < 1e-14 {
            break;
        }
        let ac = a - g * &x;
        let res = a.transpose() * &x + &x * a - &x * g * &x + q;
        let Ok(dx) = lyap(&ac.transpose(), &res) else {
            break;
        };
        let cand = &x + dx;
        let cand = (&cand + cand.transpose()) * 0.5;
        let r_new = care_residual(a, g, q, &cand);
        if r_new < residual {
            x = cand;
            residual = r_new;
        } else {
            break;
        }
    }
    if residual.is_nan() || residual >= RESIDUAL_TOL {
        return Err(ill_posed(residual));
    }
    // The solution must be stabilising: A - G X Hurwitz.
    let closed = a - g * &x;
    if crate::linalg::eigenvalues(&closed)
        .iter()
        .any(|l| l.re >= 0.0)
    {
        return Err(ill_posed(residual));
    }
    Ok((x, residual))
}

/// Stabilising solution of `A'X + XA - (XB + S) R^-1 (B'X + S') + Q = 0`. Returns `(X, residual)`.
pub fn care(a: &Mat, b: &Mat, q: &Mat, r: &Mat, s: Option<&Mat>) -> Result<(Mat, f64)> {
    let ri = inv(r, "care: R")?;
    let (a_t, q_t) = match s {
        Some(s) => (a - b * &ri * s.transpose(), q - s * &ri * s.transpose()),
        None => (a.clone(), q.clone()),
    };
    let g = b * &ri * b.transpose();
    care_g(
        &a_t,
        &((&g + g.transpose()) * 0.5),
        &((&q_t + q_t.transpose()) * 0.5),
    )
}

/// Relative residual of the discrete Riccati equation (no cross term).
pub fn dare_residual(a: &Mat, b: &Mat, q: &Mat, r: &Mat, x: &Mat) -> f64 {
    let k = solve(
        &(r + b.transpose() * x * b),
        &(b.transpose() * x * a),
        "dare residual",
    )
    .unwrap_or_else(|_| Mat::from_element(b.ncols(), a.ncols(), f64::NAN));
    let res = a.transpose() * x * a - x - a.transpose() * x * b * k + q;
    res.norm() / (q.norm() + x.norm() + a.norm().powi(2) * x.norm()).max(f64::MIN_POSITIVE)
}

/// Stabilising solution of `A'XA - X - (A'XB + S)(R + B'XB)^-1(B'XA + S') + Q = 0`.
/// Returns `(X, relative residual)`.
pub fn dare(a: &Mat, b: &Mat, q: &Mat, r: &Mat, s: Option<&Mat>) -> Result<(Mat, f64)> {
    let n = a.nrows();
    let ri = inv(r, "dare: R")?;
    let (a_t, q_t) = match s {
        Some(s) => (a - b * &ri * s.transpose(), q - s * &ri * s.transpose()),
        None => (a.clone(), q.clone()),
    };
    let ill_posed = |residual| ControlError::NoStabilisingSolution {
        what: "discrete Riccati equation",
        residual,
    };
    // SDA: A_{k+1} = A_k (I + G_k H_k)^-1 A_k, G_{k+1} = G_k + A_k (I + G_k H_k)^-1 G_k A_k',
    //      H_{k+1} = H_k + A_k' H_k (I + G_k H_k)^-1 A_k;  H_k -> X.
    let id = Mat::identity(n, n);
    let mut ak = a_t.clone();
    let mut gk = b * &ri * b.transpose();
    let mut hk = (&q_t + q_t.transpose()) * 0.5;
    let mut converged = false;
    for _ in 0..100 {
        let w = inv(&(&id + &gk * &hk), "dare: doubling step").map_err(|_| ill_posed(f64::NAN))?;
        let a_next = &ak * &w * &ak;
        let g_next = &gk + &ak * &w * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let change = (&h_next - &hk).norm() / h_next.norm().max(f64::MIN_POSITIVE);
        ak = a_next;
        gk = (&g_next + g_next.transpose()) * 0.5;
        hk = (&h_next + h_next.transpose()) * 0.5;
        if !hk.iter().all(|v| v.is_finite()) {
            return Err(ill_posed(f64::NAN));
        }
        if change < 1e-15 || ak.norm() < 1e-300 {
            converged = true;
            break;
        }
    }
    let x = hk;
    let residual = match s {
        Some(s) => {
            let k = solve(
                &(r + b.transpose() * &x * b),
                &(b.transpose() * &x * a + s.transpose()),
                "dare",
            )?;
            let res = a.transpose() * &x * a - &x - (a.transpose() * &x * b + s) * k + q;
            res.norm() / (q.norm() + x.norm() + a.norm().powi(2) * x.norm()).max(f64::MIN_POSITIVE)
        }
        None => dare_residual(a, b, q, r, &x),
    };
    if !converged || residual.is_nan() || residual >= RESIDUAL_TOL {
        return Err(ill_posed(residual));
    }
    // The solution must be stabilising: A - B K Schur-stable.
    let k = solve(
        &(r + b.transpose() * &x * b),
        &(b.transpose() * &x * a + s.map_or_else(|| Mat::zeros(b.ncols(), n), |s| s.transpose())),
        "dare",
    )?;
    if crate::linalg::spectral_radius(&(a - b * k)) >= 1.0 {
        return Err(ill_posed(residual));
    }
    Ok((x, residual))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn care_scalar_closed_form() {
        // 2 a x - g x^2 + q = 0 -> x = (a + sqrt(a^2 + g q)) / g
        let (a, g, q) = (1.5, 2.0, 3.0);
        let (x, res) = care_g(
            &Mat::from_element(1, 1, a),
            &Mat::from_element(1, 1, g),
            &Mat::from_element(1, 1, q),
        )
        .unwrap();
        assert!((x[(0, 0)] - (a + (a * a + g * q).sqrt()) / g).abs() < 1e-14);
        assert!(res < 1e-15);
    }

    #[test]
    fn care_double_integrator_lqr() {
        // A = [[0,1],[0,0]], B = [0;1], Q = I, R = 1: X = [[sqrt3, 1], [1, sqrt3]].
        let a = Mat::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = Mat::from_row_slice(2, 1, &[0.0, 1.0]);
        let (x, res) = care(&a, &b, &Mat::identity(2, 2), &Mat::identity(1, 1), None).unwrap();
        let s3 = 3f64.sqrt();
        assert!((x - Mat::from_row_slice(2, 2, &[s3, 1.0, 1.0, s3])).norm() < 1e-12);
        assert!(res < 1e-13);
    }

    #[test]
    fn care_ill_posed_is_an_error() {
        // Undamped oscillator with no input and no state weight: the Hamiltonian has eigenvalues on
        // the imaginary axis; no stabilising solution exists.
        let a = Mat::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
        let err = care_g(&a, &Mat::zeros(2, 2), &Mat::zeros(2, 2)).unwrap_err();
        assert!(
            matches!(err, ControlError::NoStabilisingSolution { .. }),
            "{err}"
        );
    }

    #[test]
    fn dare_scalar_closed_form() {
        // x = a^2 x - a^2 x^2 b^2/(r + b^2 x) + q with a = 2, b = 1, q = 1, r = 1:
        // x^2 - 4x - 1 = 0 -> x = 2 + sqrt 5
        let (x, res) = dare(
            &Mat::from_element(1, 1, 2.0),
            &Mat::from_element(1, 1, 1.0),
            &Mat::from_element(1, 1, 1.0),
            &Mat::from_element(1, 1, 1.0),
            None,
        )
        .unwrap();
        assert!((x[(0, 0)] - (2.0 + 5f64.sqrt())).abs() < 1e-13);
        assert!(res < 1e-14);
    }

    #[test]
    fn dare_ill_posed_is_an_error() {
        // Unstable mode that is neither controllable nor weighted: no stabilising solution.
        let a = Mat::from_row_slice(2, 2, &[1.2, 0.0, 0.0, 0.5]);
        let b = Mat::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = Mat::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
        assert!(dare(&a, &b, &q, &Mat::identity(1, 1), None).is_err());
    }
}
