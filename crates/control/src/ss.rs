//! State-space systems `x' = A x + B u, y = C x + D u` (continuous) or
//! `x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k]` (discrete, sample time `dt`).

use crate::linalg::{eigenvalues, inv, lyap, psd_factor};
use crate::{C64, ControlError, Mat, Result};
use nalgebra::DMatrix;

/// A linear time-invariant system in state-space form.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// State matrix A (n x n).
    pub a: Mat,
    /// Input matrix B (n x m).
    pub b: Mat,
    /// Output matrix C (p x n).
    pub c: Mat,
    /// Feedthrough matrix D (p x m).
    pub d: Mat,
    /// `None`: continuous time; `Some(dt)`: discrete time with sample time `dt` seconds.
    pub dt: Option<f64>,
}

impl StateSpace {
    /// Continuous-time system; checks the dimensions.
    pub fn new(a: Mat, b: Mat, c: Mat, d: Mat) -> Result<Self> {
        Self::with_dt(a, b, c, d, None)
    }

    /// System with an optional sample time; checks the dimensions.
    pub fn with_dt(a: Mat, b: Mat, c: Mat, d: Mat, dt: Option<f64>) -> Result<Self> {
        let n = a.nrows();
        if a.ncols() != n
            || b.nrows() != n
            || c.ncols() != n
            || d.nrows() != c.nrows()
            || d.ncols() != b.ncols()
        {
            return Err(ControlError::Dimension(format!(
                "A {}x{}, B {}x{}, C {}x{}, D {}x{}",
                a.nrows(),
                a.ncols(),
                b.nrows(),
                b.ncols(),
                c.nrows(),
                c.ncols(),
                d.nrows(),
                d.ncols()
            )));
        }
        if let Some(h) = dt
            && !(h.is_finite() && h > 0.0)
        {
            return Err(ControlError::InvalidParameter(format!(
                "sample time {h} must be finite and > 0"
            )));
        }
        Ok(Self { a, b, c, d, dt })
    }

    /// A static gain `y = D u`.
    pub fn gain(d: Mat) -> Self {
        let (p, m) = d.shape();
        Self {
            a: Mat::zeros(0, 0),
            b: Mat::zeros(0, m),
            c: Mat::zeros(p, 0),
            d,
            dt: None,
        }
    }

    /// The same matrices tagged with the sample time `dt` (e.g. a static gain in a discrete loop).
    pub fn with_sample_time(mut self, dt: f64) -> Self {
        self.dt = Some(dt);
        self
    }

    /// Number of states n.
    pub fn nstates(&self) -> usize {
        self.a.nrows()
    }
    /// Number of inputs m.
    pub fn ninputs(&self) -> usize {
        self.b.ncols()
    }
    /// Number of outputs p.
    pub fn noutputs(&self) -> usize {
        self.c.nrows()
    }

    /// Poles (eigenvalues of A).
    pub fn poles(&self) -> Vec<C64> {
        eigenvalues(&self.a)
    }

    /// Asymptotic stability: Re(p) < 0 (continuous) or |p| < 1 (discrete).
    pub fn is_stable(&self) -> bool {
        self.poles().iter().all(|p| match self.dt {
            None => p.re < 0.0,
            Some(_) => p.norm() < 1.0,
        })
    }

    fn check_same_domain(&self, other: &Self, what: &str) -> Result<()> {
        match (self.dt, other.dt) {
            (None, None) => Ok(()),
            (Some(a), Some(b)) if (a - b).abs() <= 1e-12 * a.abs() => Ok(()),
            _ => Err(ControlError::Dimension(format!(
                "{what}: systems with different sample times"
            ))),
        }
    }

    /// `other * self`: the output of `self` drives `other` (signal flows self -> other).
    pub fn series(&self, other: &Self) -> Result<Self> {
        self.check_same_domain(other, "series")?;
        if self.noutputs() != other.ninputs() {
            return Err(ControlError::Dimension(format!(
                "series: {} outputs into {} inputs",
                self.noutputs(),
                other.ninputs()
            )));
        }
        let (n1, n2) = (self.nstates(), other.nstates());
        let mut a = Mat::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, 0), (n2, n1))
            .copy_from(&(&other.b * &self.c));
        a.view_mut((n1, n1), (n2, n2)).copy_from(&other.a);
        let mut b = Mat::zeros(n1 + n2, self.ninputs());
        b.view_mut((0, 0), (n1, self.ninputs())).copy_from(&self.b);
        b.view_mut((n1, 0), (n2, self.ninputs()))
            .copy_from(&(&other.b * &self.d));
        let mut c = Mat::zeros(other.noutputs(), n1 + n2);
        c.view_mut((0, 0), (other.noutputs(), n1))
            .copy_from(&(&other.d * &self.c));
        c.view_mut((0, n1), (other.noutputs(), n2))
            .copy_from(&other.c);
        let d = &other.d * &self.d;
        Ok(Self {
            a,
            b,
            c,
            d,
            dt: self.dt,
        })
    }

    /// `self + other` (same inputs, outputs added).
    pub fn parallel(&self, other: &Self) -> Result<Self> {
        self.check_same_domain(other, "parallel")?;
        if self.ninputs() != other.ninputs() || self.noutputs() != other.noutputs() {
            return Err(ControlError::Dimension(
                "parallel: input/output counts differ".into(),
            ));
        }
        let (n1, n2) = (self.nstates(), other.nstates());
        let a = block_diag(&self.a, &other.a);
        let mut b = Mat::zeros(n1 + n2, self.ninputs());
        b.view_mut((0, 0), (n1, self.ninputs())).copy_from(&self.b);
        b.view_mut((n1, 0), (n2, self.ninputs()))
            .copy_from(&other.b);
        let mut c = Mat::zeros(self.noutputs(), n1 + n2);
        c.view_mut((0, 0), (self.noutputs(), n1)).copy_from(&self.c);
        c.view_mut((0, n1), (self.noutputs(), n2))
            .copy_from(&other.c);
        Ok(Self {
            a,
            b,
            c,
            d: &self.d + &other.d,
            dt: self.dt,
        })
    }

    /// Block-diagonal append: inputs and outputs stacked.
    pub fn append(&self, other: &Self) -> Result<Self> {
        self.check_same_domain(other, "append")?;
        Ok(Self {
            a: block_diag(&self.a, &other.a),
            b: block_diag(&self.b, &other.b),
            c: block_diag(&self.c, &other.c),
            d: block_diag(&self.d, &other.d),
            dt: self.dt,
        })
    }

    /// Scales the output: `k * self`.
    pub fn scale_output(&self, k: f64) -> Self {
        Self {
            c: &self.c * k,
            d: &self.d * k,
            ..self.clone()
        }
    }

    /// Closed loop of `self` (forward path) with `feedback` in the return path, with sign `sign`
    /// (-1 for negative feedback): `y = G (r + sign * H y)`. Inputs are r, outputs y.
    pub fn feedback(&self, feedback: &Self, sign: f64) -> Result<Self> {
        self.check_same_domain(feedback, "feedback")?;
        let (p, m) = (self.noutputs(), self.ninputs());
        if feedback.ninputs() != p || feedback.noutputs() != m {
            return Err(ControlError::Dimension(
                "feedback: return path must map outputs to inputs".into(),
            ));
        }
        let (n1, n2) = (self.nstates(), feedback.nstates());
        // u = r + s (C2 x2 + D2 y), y = C1 x1 + D1 u  =>  (I - s D1 D2) y = C1 x1 + D1 r + s D1 C2 x2
        let e = inv(
            &(Mat::identity(p, p) - &self.d * &feedback.d * sign),
            "feedback (algebraic loop)",
        )?;
        let y_x1 = &e * &self.c;
        let y_x2 = &e * &self.d * &feedback.c * sign;
        let y_r = &e * &self.d;
        // u = r + s C2 x2 + s D2 y
        let u_x1 = &feedback.d * &y_x1 * sign;
        let u_x2 = &feedback.c * sign + &feedback.d * &y_x2 * sign;
        let u_r = Mat::identity(m, m) + &feedback.d * &y_r * sign;
        let mut a = Mat::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1))
            .copy_from(&(&self.a + &self.b * &u_x1));
        a.view_mut((0, n1), (n1, n2)).copy_from(&(&self.b * &u_x2));
        a.view_mut((n1, 0), (n2, n1))
            .copy_from(&(&feedback.b * &y_x1));
        a.view_mut((n1, n1), (n2, n2))
            .copy_from(&(&feedback.a + &feedback.b * &y_x2));
        let mut b = Mat::zeros(n1 + n2, m);
        b.view_mut((0, 0), (n1, m)).copy_from(&(&self.b * &u_r));
        b.view_mut((n1, 0), (n2, m))
            .copy_from(&(&feedback.b * &y_r));
        let mut c = Mat::zeros(p, n1 + n2);
        c.view_mut((0, 0), (p, n1)).copy_from(&y_x1);
        c.view_mut((0, n1), (p, n2)).copy_from(&y_x2);
        Ok(Self {
            a,
            b,
            c,
            d: y_r,
            dt: self.dt,
        })
    }

    /// Selects output `i` and input `j` as a SISO system.
    pub fn siso(&self, i: usize, j: usize) -> Self {
        Self {
            a: self.a.clone(),
            b: self.b.columns(j, 1).into_owned(),
            c: self.c.rows(i, 1).into_owned(),
            d: self.d.view((i, j), (1, 1)).into_owned(),
            dt: self.dt,
        }
    }

    /// Transfer matrix at the complex point `s` (continuous) or `z` (discrete): `C (sI - A)^-1 B + D`.
    pub fn eval(&self, s: C64) -> DMatrix<C64> {
        let n = self.nstates();
        let d = self.d.map(|v| C64::new(v, 0.0));
        if n == 0 {
            return d;
        }
        let mut m = self.a.map(|v| C64::new(-v, 0.0));
        for i in 0..n {
            m[(i, i)] += s;
        }
        let b = self.b.map(|v| C64::new(v, 0.0));
        let x = m.lu().solve(&b).unwrap_or_else(|| {
            DMatrix::from_element(n, self.ninputs(), C64::new(f64::NAN, f64::NAN))
        });
        self.c.map(|v| C64::new(v, 0.0)) * x + d
    }

    /// Frequency response at angular frequency `w` rad/s (s = jw, or z = e^{jw dt}).
    pub fn freqresp(&self, w: f64) -> DMatrix<C64> {
        let s = match self.dt {
            None => C64::new(0.0, w),
            Some(h) => C64::new(0.0, w * h).exp(),
        };
        self.eval(s)
    }

    /// Singular values of the frequency response at `w`, largest first.
    pub fn sigma(&self, w: f64) -> Vec<f64> {
        let h = self.freqresp(w);
        if !h.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
            return vec![f64::NAN; h.nrows().min(h.ncols())];
        }
        let Some(svd) = nalgebra::SVD::try_new(
            h.clone(),
            false,
            false,
            f64::EPSILON,
            crate::linalg::MAX_QR_ITERATIONS,
        ) else {
            return vec![f64::NAN; h.nrows().min(h.ncols())];
        };
        let mut s: Vec<f64> = svd.singular_values.iter().copied().collect();
        s.sort_by(|a, b| b.total_cmp(a));
        s
    }

    /// Steady-state (DC) gain: `D - C A^-1 B` (continuous) or `D + C (I - A)^-1 B` (discrete).
    pub fn dc_gain(&self) -> Result<Mat> {
        let n = self.nstates();
        if n == 0 {
            return Ok(self.d.clone());
        }
        match self.dt {
            None => Ok(&self.d
                - &self.c * crate::linalg::solve(&self.a, &self.b, "dc_gain (pole at s = 0)")?),
            Some(_) => {
                let m = Mat::identity(n, n) - &self.a;
                Ok(&self.d
                    + &self.c * crate::linalg::solve(&m, &self.b, "dc_gain (pole at z = 1)")?)
            }
        }
    }

    /// State transformation `x = T xn`: returns `(T^-1 A T, T^-1 B, C T, D)`.
    pub fn transform(&self, t: &Mat, t_inv: &Mat) -> Self {
        Self {
            a: t_inv * &self.a * t,
            b: t_inv * &self.b,
            c: &self.c * t,
            d: self.d.clone(),
            dt: self.dt,
        }
    }

    /// Balanced realisation by the square-root method (Laub et al. 1987) of a stable continuous system,
    /// truncating states whose Hankel singular values are below `tol * max`: this is also a minimal
    /// realisation. Returns the system and its Hankel singular values (all, largest first).
    pub fn balreal(&self, tol: f64) -> Result<(Self, Vec<f64>)> {
        if self.dt.is_some() {
            return Err(ControlError::InvalidParameter(
                "balreal is implemented for continuous systems".into(),
            ));
        }
        if !self.is_stable() {
            return Err(ControlError::Unstable("balreal: system".into()));
        }
        let n = self.nstates();
        if n == 0 {
            return Ok((self.clone(), Vec::new()));
        }
        for (m, name) in [
            (&self.a, "A"),
            (&self.b, "B"),
            (&self.c, "C"),
            (&self.d, "D"),
        ] {
            crate::linalg::check_finite(m, &format!("balreal: {name}"))?;
        }
        let p = lyap(&self.a, &(&self.b * self.b.transpose()))?;
        let q = lyap(&self.a.transpose(), &(self.c.transpose() * &self.c))?;
        let lp = psd_factor(&p);
        let lq = psd_factor(&q);
        let prod = lq.transpose() * &lp;
        crate::linalg::check_finite(&prod, "balreal: Gramian factors")?;
        let svd = nalgebra::SVD::try_new(
            prod,
            true,
            true,
            f64::EPSILON,
            crate::linalg::MAX_QR_ITERATIONS,
        )
        .ok_or(ControlError::NoConvergence {
            what: "balreal SVD",
            iterations: crate::linalg::MAX_QR_ITERATIONS,
            change: f64::NAN,
        })?;
        let u = svd.u.unwrap();
        let v_t = svd.v_t.unwrap();
        let mut idx: Vec<usize> = (0..svd.singular_values.len()).collect();
        idx.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
        let hsv: Vec<f64> = idx.iter().map(|&i| svd.singular_values[i]).collect();
        let keep: Vec<usize> = idx
            .iter()
            .copied()
            .filter(|&i| svd.singular_values[i] > tol * hsv[0])
            .collect();
        let r = keep.len();
        let mut t = Mat::zeros(n, r);
        let mut t_inv = Mat::zeros(r, n);
        for (k, &i) in keep.iter().enumerate() {
            let s = svd.singular_values[i].sqrt();
            // T = Lp V S^-1/2, T^-1 = S^-1/2 U^T Lq^T
            t.set_column(k, &(&lp * v_t.row(i).transpose() / s));
            t_inv.set_row(k, &((lq.clone() * u.column(i)).transpose() / s));
        }
        Ok((self.transform(&t, &t_inv), hsv))
    }

    /// Simulates a discrete system from zero state with the input sequence `u[k]` (one row each).
    pub fn simulate(&self, u: &[Vec<f64>]) -> Result<Vec<Vec<f64>>> {
        if self.dt.is_none() {
            return Err(ControlError::InvalidParameter(
                "simulate needs a discrete system".into(),
            ));
        }
        let mut x = nalgebra::DVector::zeros(self.nstates());
        let mut out = Vec::with_capacity(u.len());
        for uk in u {
            let uk = nalgebra::DVector::from_column_slice(uk);
            out.push((&self.c * &x + &self.d * &uk).iter().copied().collect());
            x = &self.a * &x + &self.b * &uk;
        }
        Ok(out)
    }
}

/// Frequency responses at many points from one Hessenberg reduction `A = Q H Q'`:
/// `G(s) = (C Q) (sI - H)^-1 (Q' B) + D`, each point an O(n^2) elimination instead of an O(n^3)
/// LU (Laub 1981).
#[derive(Debug, Clone)]
pub struct FrequencyEvaluator {
    h: DMatrix<C64>,
    qb: DMatrix<C64>,
    cq: DMatrix<C64>,
    d: DMatrix<C64>,
    dt: Option<f64>,
}

impl FrequencyEvaluator {
    /// Reduces `sys` once; its responses are then evaluated point by point.
    pub fn new(sys: &StateSpace) -> Self {
        let c = |m: &Mat| m.map(|v| C64::new(v, 0.0));
        if sys.nstates() == 0 {
            return Self {
                h: DMatrix::zeros(0, 0),
                qb: DMatrix::zeros(0, sys.ninputs()),
                cq: DMatrix::zeros(sys.noutputs(), 0),
                d: c(&sys.d),
                dt: sys.dt,
            };
        }
        let (q, h) = sys.a.clone().hessenberg().unpack();
        Self {
            h: c(&h),
            qb: c(&(q.transpose() * &sys.b)),
            cq: c(&(&sys.c * &q)),
            d: c(&sys.d),
            dt: sys.dt,
        }
    }

    /// `G(s)` at the complex point `s` (continuous) or `z` (discrete).
    pub fn eval(&self, s: C64) -> DMatrix<C64> {
        let n = self.h.nrows();
        if n == 0 {
            return self.d.clone();
        }
        // Solve (sI - H) X = Q'B: Gaussian elimination on the Hessenberg structure with adjacent-row
        // partial pivoting, then back substitution.
        let mut m = -self.h.clone();
        for i in 0..n {
            m[(i, i)] += s;
        }
        let mut x = self.qb.clone();
        let cols = x.ncols();
        for k in 0..n - 1 {
            if m[(k + 1, k)].norm() > m[(k, k)].norm() {
                m.swap_rows(k, k + 1);
                x.swap_rows(k, k + 1);
            }
            let piv = m[(k, k)];
            if piv.norm() == 0.0 {
                continue;
            }
            let f = m[(k + 1, k)] / piv;
            if f.norm() == 0.0 {
                continue;
            }
            for j in k..n {
                let v = m[(k, j)];
                m[(k + 1, j)] -= f * v;
            }
            for j in 0..cols {
                let v = x[(k, j)];
                x[(k + 1, j)] -= f * v;
            }
        }
        for k in (0..n).rev() {
            let piv = m[(k, k)];
            for j in 0..cols {
                let mut acc = x[(k, j)];
                for l in k + 1..n {
                    acc -= m[(k, l)] * x[(l, j)];
                }
                x[(k, j)] = acc / piv;
            }
        }
        &self.cq * x + &self.d
    }

    /// Frequency response at `w` rad/s.
    pub fn freqresp(&self, w: f64) -> DMatrix<C64> {
        self.eval(match self.dt {
            None => C64::new(0.0, w),
            Some(h) => C64::new(0.0, w * h).exp(),
        })
    }
}

/// Block-diagonal matrix `[[a, 0], [0, b]]`.
pub fn block_diag(a: &Mat, b: &Mat) -> Mat {
    let (r1, c1) = a.shape();
    let (r2, c2) = b.shape();
    let mut m = Mat::zeros(r1 + r2, c1 + c2);
    m.view_mut((0, 0), (r1, c1)).copy_from(a);
    m.view_mut((r1, c1), (r2, c2)).copy_from(b);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn first_order(k: f64, p: f64) -> StateSpace {
        // k / (s + p)
        StateSpace::new(
            Mat::from_element(1, 1, -p),
            Mat::from_element(1, 1, 1.0),
            Mat::from_element(1, 1, k),
            Mat::zeros(1, 1),
        )
        .unwrap()
    }

    #[test]
    fn series_parallel_feedback_against_algebra() {
        let g1 = first_order(2.0, 1.0);
        let g2 = first_order(3.0, 5.0);
        let s = C64::new(0.3, 1.7);
        let h1 = 2.0 / (s + 1.0);
        let h2 = 3.0 / (s + 5.0);
        assert!((g1.series(&g2).unwrap().eval(s)[(0, 0)] - h1 * h2).norm() < 1e-14);
        assert!((g1.parallel(&g2).unwrap().eval(s)[(0, 0)] - (h1 + h2)).norm() < 1e-14);
        let cl = g1.feedback(&g2, -1.0).unwrap().eval(s)[(0, 0)];
        assert!((cl - h1 / (1.0 + h1 * h2)).norm() < 1e-14);
        // Feedback with feedthrough on both sides (algebraic loop resolved exactly).
        let k1 = StateSpace::gain(Mat::from_element(1, 1, 0.5));
        let cl = g1
            .parallel(&k1)
            .unwrap()
            .feedback(&k1, -1.0)
            .unwrap()
            .eval(s)[(0, 0)];
        let f = h1 + 0.5;
        assert!((cl - f / (1.0 + 0.5 * f)).norm() < 1e-14);
    }

    #[test]
    fn balreal_removes_cancelling_mode() {
        // (s+1)/((s+1)(s+3)) realised with 2 states; the minimal realisation has 1 state: 1/(s+3).
        let a = Mat::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -3.0]);
        let b = Mat::from_row_slice(2, 1, &[0.0, 1.0]);
        let c = Mat::from_row_slice(1, 2, &[1.0, 1.0]);
        let sys = StateSpace::new(a, b, c, Mat::zeros(1, 1)).unwrap();
        let (bal, hsv) = sys.balreal(1e-10).unwrap();
        assert_eq!(bal.nstates(), 1, "hsv = {hsv:?}");
        let s = C64::new(0.0, 2.0);
        assert!((bal.eval(s)[(0, 0)] - 1.0 / (s + 3.0)).norm() < 1e-12);
        // Hankel singular value of 1/(s+3): 1/(2*3)
        assert!((hsv[0] - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn hessenberg_evaluator_equals_direct_solve() {
        let g = crate::Zpk::real(&[-3.0, -40.0], &[-1.0, -8.0, -20.0, -200.0], 50.0)
            .to_ss()
            .unwrap();
        let k = crate::Zpk::new(
            vec![C64::new(-5.0, 30.0), C64::new(-5.0, -30.0)],
            vec![
                C64::new(-2.0, 0.0),
                C64::new(-7.0, 0.0),
                C64::new(-60.0, 0.0),
            ],
            3.0,
        )
        .to_ss()
        .unwrap();
        let sys = g.append(&k).unwrap();
        let fe = FrequencyEvaluator::new(&sys);
        for w in [0.0, 0.3, 7.0, 99.0, 2500.0] {
            let a = fe.freqresp(w);
            let b = sys.freqresp(w);
            assert!((a - &b).norm() < 1e-12 * b.norm(), "w = {w}");
        }
    }

    #[test]
    fn dc_gain_continuous_and_discrete() {
        let g = first_order(2.0, 4.0);
        assert!((g.dc_gain().unwrap()[(0, 0)] - 0.5).abs() < 1e-15);
        let gd = StateSpace::with_dt(
            Mat::from_element(1, 1, 0.5),
            Mat::from_element(1, 1, 1.0),
            Mat::from_element(1, 1, 1.0),
            Mat::zeros(1, 1),
            Some(0.1),
        )
        .unwrap();
        assert!((gd.dc_gain().unwrap()[(0, 0)] - 2.0).abs() < 1e-15);
    }
}
