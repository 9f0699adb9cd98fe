//! LQR, the steady-state Kalman estimator, and an LQG tracker with integral action.

use crate::linalg::solve;
use crate::riccati::{care, dare};
use crate::ss::block_diag;
use crate::{ControlError, Mat, Result, StateSpace};

/// Continuous LQR: `u = -K x` minimising `int x'Qx + u'Ru`; `K = R^-1 B'X`.
pub fn lqr(a: &Mat, b: &Mat, q: &Mat, r: &Mat) -> Result<Mat> {
    let (x, _) = care(a, b, q, r, None)?;
    solve(r, &(b.transpose() * x), "lqr: R")
}

/// Discrete LQR: `u[k] = -K x[k]` minimising `sum x'Qx + u'Ru`; `K = (R + B'XB)^-1 B'XA`.
pub fn dlqr(a: &Mat, b: &Mat, q: &Mat, r: &Mat) -> Result<Mat> {
    let (x, _) = dare(a, b, q, r, None)?;
    solve(
        &(r + b.transpose() * &x * b),
        &(b.transpose() * &x * a),
        "dlqr",
    )
}

/// Steady-state discrete Kalman filter for `x[k+1] = A x + B u + G w`, `y = C x + v`,
/// `E ww' = W`, `E vv' = V`. Returns the measurement-update gain `M` of the current estimator
/// `x[k|k] = x[k|k-1] + M (y[k] - C x[k|k-1])` and the prediction covariance `P`.
pub fn kalman(a: &Mat, g: &Mat, c: &Mat, w: &Mat, v: &Mat) -> Result<(Mat, Mat)> {
    // Dual DARE: A P A' - P - A P C'(C P C' + V)^-1 C P A' + G W G' = 0.
    let (p, _) = dare(
        &a.transpose(),
        &c.transpose(),
        &(g * w * g.transpose()),
        v,
        None,
    )?;
    let s = c * &p * c.transpose() + v;
    let m = solve(&s.transpose(), &(c * &p), "kalman: C P C' + V")?.transpose();
    Ok((m, p))
}

/// Weights of the LQG tracker (all per channel, identical on both channels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqgWeights {
    /// Weight on the integrated tracking error (1/s^2 per mm^2).
    pub q_integral: f64,
    /// Weight on the output (per mm^2).
    pub q_output: f64,
    /// Weight on the command (per mm^2).
    pub r_input: f64,
    /// Process-noise intensity on the command (mm^2 per sample).
    pub w_process: f64,
    /// Measurement-noise variance (mm^2).
    pub v_measurement: f64,
    /// Fraction (0..=1) of the static reference feedforward `u = N_u r + K_x N_x r` (the steady
    /// state that holds y = r); 0 leaves tracking to the integral action alone.
    pub feedforward: f64,
}

impl Default for LqgWeights {
    fn default() -> Self {
        // The reconstruction of the benchmark's LQG baseline: the candidate of `marths tune-lqg`
        // (grid over q_integral, r_input, feedforward; paper configuration) closest to the paper's
        // Table 1 LQG row on actuator 1 (J1 1.95 ms, J2 4.1 %, J3 4.3 %); with the same weights on
        // both channels actuator 2 tracks better than the paper's LQG (J2 2.7 % against 8.8 %).
        Self {
            q_integral: 1.0e6,
            q_output: 1.0,
            r_input: 0.1,
            w_process: 1.0e-2,
            v_measurement: 1.5e-4,
            feedforward: 0.8,
        }
    }
}

/// LQG tracker on a discrete plant `(A, B, C, 0)`: a current Kalman estimator, LQR state feedback,
/// integral action on `r - y` and a static reference feedforward:
/// `u = f (N_u + K_x N_x) r - K_x x[k|k] - K_q q` with `N_u = G(1)^-1`, `N_x = (I - A)^-1 B N_u`
/// (the steady state that holds `y = r`) and `f` = `weights.feedforward`.
/// As one discrete system with inputs `[r; y]` and outputs `[u; y_hat]` (`y_hat = C x[k|k]`),
/// states `[x[k|k-1]; q]`, `q[k+1] = q[k] + h (r - y)`.
pub fn lqg_tracker(plant: &StateSpace, weights: &LqgWeights) -> Result<StateSpace> {
    let h = plant.dt.ok_or_else(|| {
        ControlError::InvalidParameter("lqg_tracker needs a discrete plant".into())
    })?;
    let (a, b, c) = (&plant.a, &plant.b, &plant.c);
    if plant.d.iter().any(|v| *v != 0.0) {
        return Err(ControlError::InvalidParameter(
            "lqg_tracker needs a strictly proper plant".into(),
        ));
    }
    let w = weights;
    for (name, v) in [
        ("q_integral", w.q_integral),
        ("q_output", w.q_output),
        ("r_input", w.r_input),
        ("w_process", w.w_process),
        ("v_measurement", w.v_measurement),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ControlError::InvalidParameter(format!(
                "LQG weight {name} = {v} must be finite and > 0"
            )));
        }
    }
    if !(w.feedforward.is_finite() && (0.0..=1.0).contains(&w.feedforward)) {
        return Err(ControlError::InvalidParameter(format!(
            "LQG feedforward = {} must be in [0, 1]",
            w.feedforward
        )));
    }
    let (n, m, p) = (plant.nstates(), plant.ninputs(), plant.noutputs());
    // Augmented plant for the regulator: [x; q], q+ = q - h C x (r = 0 for the design).
    let mut aa = Mat::zeros(n + p, n + p);
    aa.view_mut((0, 0), (n, n)).copy_from(a);
    aa.view_mut((n, 0), (p, n)).copy_from(&(-c * h));
    aa.view_mut((n, n), (p, p)).copy_from(&Mat::identity(p, p));
    let mut ba = Mat::zeros(n + p, m);
    ba.view_mut((0, 0), (n, m)).copy_from(b);
    let qa = block_diag(
        &(c.transpose() * c * w.q_output + Mat::identity(n, n) * 1e-9),
        &(Mat::identity(p, p) * w.q_integral),
    );
    let k = dlqr(&aa, &ba, &qa, &(Mat::identity(m, m) * w.r_input))?;
    let kx = k.columns(0, n).into_owned();
    let kq = k.columns(n, p).into_owned();
    let (mk, _) = kalman(
        a,
        b,
        c,
        &(Mat::identity(m, m) * w.w_process),
        &(Mat::identity(p, p) * w.v_measurement),
    )?;
    let i_mc = Mat::identity(n, n) - &mk * c;
    // Static feedforward from the plant's steady state.
    let i_a = Mat::identity(n, n) - a;
    let g1 = c * solve(&i_a, b, "lqg feedforward: plant pole at z = 1")?;
    let nu = crate::linalg::inv(&g1, "lqg feedforward: singular static gain")?;
    let nx = solve(&i_a, &(b * &nu), "lqg feedforward")?;
    let ff = (&nu + &kx * &nx) * w.feedforward;
    let a_bk = a - b * &kx;
    let mut ac = Mat::zeros(n + p, n + p);
    ac.view_mut((0, 0), (n, n)).copy_from(&(&a_bk * &i_mc));
    ac.view_mut((0, n), (n, p)).copy_from(&(-(b * &kq)));
    ac.view_mut((n, n), (p, p)).copy_from(&Mat::identity(p, p));
    let mut bc = Mat::zeros(n + p, 2 * p);
    bc.view_mut((0, 0), (n, p)).copy_from(&(b * &ff));
    bc.view_mut((0, p), (n, p)).copy_from(&(&a_bk * &mk));
    bc.view_mut((n, 0), (p, p))
        .copy_from(&(Mat::identity(p, p) * h));
    bc.view_mut((n, p), (p, p))
        .copy_from(&(Mat::identity(p, p) * -h));
    let mut cc = Mat::zeros(m + p, n + p);
    cc.view_mut((0, 0), (m, n)).copy_from(&(-(&kx * &i_mc)));
    cc.view_mut((0, n), (m, p)).copy_from(&(-kq));
    cc.view_mut((m, 0), (p, n)).copy_from(&(c * &i_mc));
    let mut dc = Mat::zeros(m + p, 2 * p);
    dc.view_mut((0, 0), (m, p)).copy_from(&ff);
    dc.view_mut((0, p), (m, p)).copy_from(&(-(&kx * &mk)));
    dc.view_mut((m, p), (p, p)).copy_from(&(c * &mk));
    StateSpace::with_dt(ac, bc, cc, dc, Some(h))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discretize::{Method, c2d};

    #[test]
    fn scalar_lqr_closed_form() {
        // a = 1, b = 1, q = 3, r = 1: x = 1 + 2 = 3 (x^2 - 2x - 3 = 0), K = 3.
        let k = lqr(
            &Mat::from_element(1, 1, 1.0),
            &Mat::from_element(1, 1, 1.0),
            &Mat::from_element(1, 1, 3.0),
            &Mat::from_element(1, 1, 1.0),
        )
        .unwrap();
        assert!((k[(0, 0)] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn scalar_kalman_closed_form() {
        // Random walk x+ = x + w, y = x + v, W = 1, V = 1: P = (1 + sqrt 5)/2, M = P/(P + 1).
        let one = Mat::from_element(1, 1, 1.0);
        let (m, p) = kalman(&one, &one, &one, &one, &one).unwrap();
        let pe = (1.0 + 5f64.sqrt()) / 2.0;
        assert!((p[(0, 0)] - pe).abs() < 1e-12);
        assert!((m[(0, 0)] - pe / (pe + 1.0)).abs() < 1e-12);
    }

    #[test]
    fn tracker_has_integral_action() {
        // Any stable loop with integral action tracks a constant reference with zero error.
        let g = crate::Zpk::real(&[], &[-20.0, -60.0], 1000.0)
            .to_ss()
            .unwrap();
        let gd = c2d(&g, 1.0 / 1024.0, Method::Zoh).unwrap();
        let k = lqg_tracker(&gd, &LqgWeights::default()).unwrap();
        // Close the loop: controller input [r; y], plant input u.
        let mut xg = nalgebra::DVector::zeros(gd.nstates());
        let mut xk = nalgebra::DVector::zeros(k.nstates());
        let mut y = 0.0;
        for _ in 0..20000 {
            let e = nalgebra::DVector::from_vec(vec![1.0, y]);
            let out = &k.c * &xk + &k.d * &e;
            let u = out[0];
            xk = &k.a * &xk + &k.b * &e;
            xg = &gd.a * &xg + &gd.b * u;
            y = (&gd.c * &xg)[0];
        }
        assert!((y - 1.0).abs() < 1e-6, "y = {y}");
    }
}
