//! Allocation-free execution of discrete state-space systems, for real-time loops.
//!
//! `output(u)` evaluates `y = C x + D u` from the committed state and remembers `u`; `commit()`
//! then advances `x <- A x + B u`. This split matches a co-simulation communication point: outputs
//! are a function of the committed state and the current inputs, and a step commits.

use crate::kernels::dot_in_order;
use crate::{ControlError, Mat, Result, StateSpace};
use nalgebra::DVector;

/// One discrete system with its state and work buffers.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteBlock {
    a: Mat,
    b: Mat,
    c: Mat,
    d: Mat,
    x: DVector<f64>,
    x_next: DVector<f64>,
    u: DVector<f64>,
    y: DVector<f64>,
}

impl DiscreteBlock {
    /// The runtime of the discrete system `sys` (at rest), with its matrices as they are.
    pub fn new(sys: &StateSpace) -> Result<Self> {
        if sys.dt.is_none() {
            return Err(ControlError::InvalidParameter(
                "DiscreteBlock needs a discrete system".into(),
            ));
        }
        let (n, m, p) = (sys.nstates(), sys.ninputs(), sys.noutputs());
        Ok(Self {
            a: sys.a.clone(),
            b: sys.b.clone(),
            c: sys.c.clone(),
            d: sys.d.clone(),
            x: DVector::zeros(n),
            x_next: DVector::zeros(n),
            u: DVector::zeros(m),
            y: DVector::zeros(p),
        })
    }

    /// Number of inputs.
    pub fn ninputs(&self) -> usize {
        self.u.len()
    }

    /// `y = C x + D u` (state unchanged; `u` is kept for [`commit`](Self::commit)).
    pub fn output(&mut self, u: &[f64]) -> &[f64] {
        self.u.copy_from_slice(u);
        self.y.gemv(1.0, &self.c, &self.x, 0.0);
        self.y.gemv(1.0, &self.d, &self.u, 1.0);
        self.y.as_slice()
    }

    /// The output computed by the last [`output`](Self::output) call.
    pub fn last_output(&self) -> &[f64] {
        self.y.as_slice()
    }

    /// `x <- A x + B u` with the input of the last `output` call.
    pub fn commit(&mut self) {
        self.x_next.gemv(1.0, &self.a, &self.x, 0.0);
        self.x_next.gemv(1.0, &self.b, &self.u, 1.0);
        std::mem::swap(&mut self.x, &mut self.x_next);
    }

    /// The committed state x.
    pub fn state(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// Restores a state (and the remembered input) saved with [`state`](Self::state) / `input`.
    pub fn set_state(&mut self, x: &[f64], u: &[f64]) -> Result<()> {
        if x.len() != self.x.len() || u.len() != self.u.len() {
            return Err(ControlError::Dimension(
                "DiscreteBlock::set_state: wrong length".into(),
            ));
        }
        self.x.copy_from_slice(x);
        self.u.copy_from_slice(u);
        Ok(())
    }

    /// The input remembered from the last [`output`](Self::output) call.
    pub fn input(&self) -> &[f64] {
        self.u.as_slice()
    }

    /// Back to rest: state, remembered input and output zero.
    pub fn reset(&mut self) {
        self.x.fill(0.0);
        self.u.fill(0.0);
        self.y.fill(0.0);
    }
}

/// A discrete system `y = C x + D u`, `x <- A x + B u` in real modal coordinates: A is
/// block-diagonal with a 1x1 block per real eigenvalue and a 2x2 block [[s, w], [-w, s]] per
/// complex pair s +- jw, so a step costs O(n (m + p)) instead of O(n^2). The same interface as
/// [`DiscreteBlock`] (`output`, then `commit`).
///
/// The modal basis comes from the real Schur form A = Q T Q^T (orthogonal Q) and the eigenvectors
/// of T by back substitution; [`ModalRuntime::new`] checks the decomposition (residual
/// ||A X - X L|| and the condition of X) and refuses a system whose modal form would not hold to
/// rounding (repeated or nearly repeated eigenvalues). The input-output map is the system's
/// exactly; only the rounding of a step differs from the original realisation's.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalRuntime {
    /// The modal A, row by row: x_next[i] = diagonal[i] x[i] + coupling[i] x[partner[i]] (the
    /// partner is the other state of a complex pair, or the state itself with coupling 0).
    diagonal: Vec<f64>,
    coupling: Vec<f64>,
    partner: Vec<usize>,
    /// B in modal coordinates, one row per state, padded with zeros to [`MODAL_PORTS`].
    b: Vec<[f64; MODAL_PORTS]>,
    /// C in modal coordinates, one column per state, padded to [`MODAL_PORTS`].
    c: Vec<[f64; MODAL_PORTS]>,
    /// D, one row per output, padded.
    d: Vec<[f64; MODAL_PORTS]>,
    x: Vec<f64>,
    x_next: Vec<f64>,
    /// The input of the last `output` call, padded.
    u: [f64; MODAL_PORTS],
    inputs: usize,
    y: Vec<f64>,
    /// The modal basis X (x_original = X x) and its inverse, for states in the original
    /// coordinates.
    basis: Mat,
    basis_inverse: Mat,
}

/// At most this many inputs and outputs: their products run in fixed-width rows.
pub const MODAL_PORTS: usize = 4;

/// Largest accepted condition number of the modal basis: beyond it, rounding in the modal
/// coordinates would be amplified past what a real-time loop can ignore.
const MAX_MODAL_CONDITION: f64 = 1e8;

impl ModalRuntime {
    /// The modal form of the discrete system `sys` (at most [`MODAL_PORTS`] inputs and
    /// outputs).
    pub fn new(sys: &StateSpace) -> Result<Self> {
        if sys.dt.is_none() {
            return Err(ControlError::InvalidParameter(
                "ModalRuntime needs a discrete system".into(),
            ));
        }
        let (n, m, p) = (sys.nstates(), sys.ninputs(), sys.noutputs());
        if m > MODAL_PORTS || p > MODAL_PORTS {
            return Err(ControlError::Dimension(format!(
                "ModalRuntime: {m} inputs and {p} outputs (at most {MODAL_PORTS} each)"
            )));
        }
        let (basis, diagonal, pair) = real_modal_basis(&sys.a)?;
        let basis_inverse = basis
            .clone()
            .try_inverse()
            .ok_or_else(|| ControlError::InvalidParameter("the modal basis is singular".into()))?;
        let bm = &basis_inverse * &sys.b;
        let cm = &sys.c * &basis;
        let mut coupling = vec![0.0; n];
        let mut partner: Vec<usize> = (0..n).collect();
        for i in 0..n {
            if let Some(w) = pair[i] {
                coupling[i] = w;
                coupling[i + 1] = -w;
                partner[i] = i + 1;
                partner[i + 1] = i;
            }
        }
        let row = |f: &dyn Fn(usize) -> f64, len: usize| -> [f64; MODAL_PORTS] {
            std::array::from_fn(|j| if j < len { f(j) } else { 0.0 })
        };
        Ok(Self {
            diagonal,
            coupling,
            partner,
            b: (0..n).map(|i| row(&|j| bm[(i, j)], m)).collect(),
            c: (0..n).map(|i| row(&|k| cm[(k, i)], p)).collect(),
            d: (0..p).map(|k| row(&|j| sys.d[(k, j)], m)).collect(),
            x: vec![0.0; n],
            x_next: vec![0.0; n],
            u: [0.0; MODAL_PORTS],
            inputs: m,
            y: vec![0.0; p],
            basis,
            basis_inverse,
        })
    }

    /// Number of inputs.
    pub fn ninputs(&self) -> usize {
        self.inputs
    }

    /// `y = C x + D u` (state unchanged; `u` is kept for [`commit`](Self::commit)).
    pub fn output(&mut self, u: &[f64]) -> &[f64] {
        self.u = std::array::from_fn(|j| if j < self.inputs { u[j] } else { 0.0 });
        let mut y = [0.0; MODAL_PORTS];
        for (yk, dk) in y.iter_mut().zip(&self.d) {
            *yk = dot_in_order(dk, &self.u);
        }
        for (&xi, ci) in self.x.iter().zip(&self.c) {
            for k in 0..MODAL_PORTS {
                y[k] += ci[k] * xi;
            }
        }
        let p = self.y.len();
        self.y.copy_from_slice(&y[..p]);
        &self.y
    }

    /// `x <- A x + B u` with the input of the last `output` call.
    pub fn commit(&mut self) {
        let x = &self.x;
        let rows = self
            .diagonal
            .iter()
            .zip(&self.coupling)
            .zip(&self.partner)
            .zip(&self.b);
        for ((next, &xi), (((d, c), &p), b)) in self.x_next.iter_mut().zip(x).zip(rows) {
            *next = d * xi + c * x[p] + dot_in_order(b, &self.u);
        }
        std::mem::swap(&mut self.x, &mut self.x_next);
    }

    /// The state in the original coordinates (allocates).
    pub fn state(&self) -> Vec<f64> {
        (&self.basis * nalgebra::DVector::from_column_slice(&self.x))
            .as_slice()
            .to_vec()
    }

    /// The modal state and the remembered input, to save and restore a run bit for bit.
    pub fn modal_state(&self) -> (&[f64], &[f64]) {
        (&self.x, &self.u[..self.inputs])
    }

    /// Restores a state saved with [`modal_state`](Self::modal_state).
    pub fn set_modal_state(&mut self, x: &[f64], u: &[f64]) -> Result<()> {
        if x.len() != self.x.len() || u.len() != self.inputs {
            return Err(ControlError::Dimension(
                "ModalRuntime::set_modal_state: wrong length".into(),
            ));
        }
        self.x.copy_from_slice(x);
        self.u = std::array::from_fn(|j| if j < self.inputs { u[j] } else { 0.0 });
        Ok(())
    }

    /// Sets the state from the original coordinates (allocates).
    pub fn set_state(&mut self, x: &[f64]) -> Result<()> {
        if x.len() != self.x.len() {
            return Err(ControlError::Dimension(
                "ModalRuntime::set_state: wrong length".into(),
            ));
        }
        let z = &self.basis_inverse * nalgebra::DVector::from_column_slice(x);
        self.x.copy_from_slice(z.as_slice());
        Ok(())
    }

    /// Whether every number of the state is finite.
    pub fn state_is_finite(&self) -> bool {
        self.x.iter().sum::<f64>().is_finite()
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.x.fill(0.0);
        self.u = [0.0; MODAL_PORTS];
        self.y.fill(0.0);
    }
}

/// The step of a discrete system with the fewest operations available: its modal form
/// ([`ModalRuntime`]) when the system has one, else the system as it is ([`DiscreteBlock`]).
#[derive(Debug, Clone, PartialEq)]
pub enum StepRuntime {
    /// Block-diagonal A.
    Modal(ModalRuntime),
    /// Dense A (a system without a well-conditioned modal basis).
    Dense(DiscreteBlock),
}

impl StepRuntime {
    /// The runtime of the discrete system `sys`.
    pub fn new(sys: &StateSpace) -> Result<Self> {
        match ModalRuntime::new(sys) {
            Ok(m) => Ok(StepRuntime::Modal(m)),
            Err(_) => DiscreteBlock::new(sys).map(StepRuntime::Dense),
        }
    }

    /// `y = C x + D u` (state unchanged; `u` is kept for [`commit`](Self::commit)).
    pub fn output(&mut self, u: &[f64]) -> &[f64] {
        match self {
            StepRuntime::Modal(m) => m.output(u),
            StepRuntime::Dense(d) => d.output(u),
        }
    }

    /// `x <- A x + B u` with the input of the last `output` call.
    pub fn commit(&mut self) {
        match self {
            StepRuntime::Modal(m) => m.commit(),
            StepRuntime::Dense(d) => d.commit(),
        }
    }

    /// The state and the remembered input, in the runtime's own coordinates (for saving a run).
    pub fn saved_state(&self) -> Vec<f64> {
        let (x, u) = match self {
            StepRuntime::Modal(m) => m.modal_state(),
            StepRuntime::Dense(d) => (d.state(), d.input()),
        };
        x.iter().chain(u).copied().collect()
    }

    /// Length of [`saved_state`](Self::saved_state).
    pub fn saved_len(&self) -> usize {
        match self {
            StepRuntime::Modal(m) => m.x.len() + m.inputs,
            StepRuntime::Dense(d) => d.state().len() + d.ninputs(),
        }
    }

    /// Restores a state saved with [`saved_state`](Self::saved_state) by a runtime of the same
    /// system.
    pub fn restore(&mut self, saved: &[f64]) -> Result<()> {
        if saved.len() != self.saved_len() {
            return Err(ControlError::Dimension(
                "StepRuntime::restore: wrong length".into(),
            ));
        }
        match self {
            StepRuntime::Modal(m) => {
                let n = m.x.len();
                m.set_modal_state(&saved[..n], &saved[n..])
            }
            StepRuntime::Dense(d) => {
                let n = d.state().len();
                d.set_state(&saved[..n], &saved[n..])
            }
        }
    }

    /// Whether the state is finite.
    pub fn state_is_finite(&self) -> bool {
        match self {
            StepRuntime::Modal(m) => m.state_is_finite(),
            StepRuntime::Dense(d) => d.state().iter().sum::<f64>().is_finite(),
        }
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        match self {
            StepRuntime::Modal(m) => m.reset(),
            StepRuntime::Dense(d) => d.reset(),
        }
    }
}

/// The real modal basis X of `a` (columns: real eigenvectors, and the real and imaginary parts of
/// one eigenvector of each complex pair, each scaled to unit length), the diagonal of the modal A
/// and, per state, `Some(w)` at the first state of a pair s +- jw.
pub fn real_modal_basis(a: &Mat) -> Result<(Mat, Vec<f64>, Vec<Option<f64>>)> {
    use crate::C64;
    let n = a.nrows();
    let refuse = |why: String| Err(ControlError::InvalidParameter(why));
    if n == 0 {
        return Ok((Mat::zeros(0, 0), Vec::new(), Vec::new()));
    }
    let schur = nalgebra::Schur::try_new(a.clone(), f64::EPSILON, 10_000)
        .ok_or_else(|| ControlError::InvalidParameter("the Schur form did not converge".into()))?;
    let (q, t) = schur.unpack();
    // Blocks of the quasi-triangular T.
    let mut starts = Vec::new();
    let mut i = 0;
    while i < n {
        let two = i + 1 < n && t[(i + 1, i)] != 0.0;
        starts.push((i, if two { 2 } else { 1 }));
        i += if two { 2 } else { 1 };
    }
    let block_of = |row: usize| {
        starts
            .iter()
            .find(|&&(s, k)| row >= s && row < s + k)
            .copied()
    };
    // A repeated eigenvalue of a diagonalisable A (two identical, uncoupled channels) leaves a
    // zero pivot with a right-hand side at rounding level: the component is then zero.
    let t_scale = t.amax().max(f64::MIN_POSITIVE);
    let negligible = |rhs: C64, v: &[C64]| {
        let v_max = v.iter().map(|z| z.norm()).fold(0.0, f64::max);
        rhs.norm() <= 1e-10 * t_scale * v_max
    };
    let mut basis = Mat::zeros(n, n);
    let mut diagonal = vec![0.0; n];
    let mut pair = vec![None; n];
    for &(s, size) in &starts {
        // The eigenvalue and its eigenvector on the block.
        let (lambda, mut v) = if size == 1 {
            let mut v = vec![C64::new(0.0, 0.0); n];
            v[s] = C64::new(1.0, 0.0);
            (C64::new(t[(s, s)], 0.0), v)
        } else {
            let (p, r, u, w) = (t[(s, s)], t[(s, s + 1)], t[(s + 1, s)], t[(s + 1, s + 1)]);
            let mean = 0.5 * (p + w);
            let disc = 0.25 * (p - w) * (p - w) + r * u;
            if disc >= 0.0 {
                return refuse("a 2x2 Schur block with real eigenvalues (not standardised)".into());
            }
            let lambda = C64::new(mean, (-disc).sqrt());
            let mut v = vec![C64::new(0.0, 0.0); n];
            // (T_block - lambda) [v_s; v_s+1] = 0 with v_s = r: v_s+1 = lambda - p.
            v[s] = C64::new(r, 0.0);
            v[s + 1] = lambda - p;
            (lambda, v)
        };
        // Back substitution for the rows above the block: (T - lambda I) v = 0.
        let mut row = s;
        while row > 0 {
            let (bs, bk) = block_of(row - 1).expect("every row is in a block");
            // -(sum over the rows already solved); v is zero below the block.
            let rhs = |r: usize, v: &[C64]| -> C64 {
                -(bs + bk..s + size)
                    .map(|j| v[j] * t[(r, j)])
                    .fold(C64::new(0.0, 0.0), |acc, x| acc + x)
            };
            if bk == 1 {
                let denom = C64::new(t[(bs, bs)], 0.0) - lambda;
                let r = rhs(bs, &v);
                v[bs] = if denom.norm() >= 1e-14 * (1.0 + lambda.norm()) {
                    r / denom
                } else if negligible(r, &v) {
                    C64::new(0.0, 0.0)
                } else {
                    return refuse("a defective repeated eigenvalue: no modal basis".into());
                };
            } else {
                // Solve the 2x2 system (T_bb - lambda I) [v_bs; v_bs+1] = rhs.
                let (a11, a12) = (
                    C64::new(t[(bs, bs)], 0.0) - lambda,
                    C64::new(t[(bs, bs + 1)], 0.0),
                );
                let (a21, a22) = (
                    C64::new(t[(bs + 1, bs)], 0.0),
                    C64::new(t[(bs + 1, bs + 1)], 0.0) - lambda,
                );
                let (r1, r2) = (rhs(bs, &v), rhs(bs + 1, &v));
                let det = a11 * a22 - a12 * a21;
                if det.norm() >= 1e-14 * (1.0 + lambda.norm()).powi(2) {
                    v[bs] = (r1 * a22 - a12 * r2) / det;
                    v[bs + 1] = (a11 * r2 - a21 * r1) / det;
                } else if negligible(r1, &v) && negligible(r2, &v) {
                    v[bs] = C64::new(0.0, 0.0);
                    v[bs + 1] = C64::new(0.0, 0.0);
                } else {
                    return refuse("a defective repeated eigenvalue: no modal basis".into());
                }
            }
            row = bs;
        }
        // x = Q v; columns [Re x, Im x] for a pair.
        let re = &q * nalgebra::DVector::from_iterator(n, v.iter().map(|z| z.re));
        if size == 1 {
            let norm = re.norm();
            basis.set_column(s, &(re / norm));
            diagonal[s] = lambda.re;
        } else {
            let im = &q * nalgebra::DVector::from_iterator(n, v.iter().map(|z| z.im));
            let norm = (re.norm_squared() + im.norm_squared()).sqrt();
            basis.set_column(s, &(re / norm));
            basis.set_column(s + 1, &(im / norm));
            diagonal[s] = lambda.re;
            diagonal[s + 1] = lambda.re;
            pair[s] = Some(lambda.im);
        }
    }
    // Check: A X = X L to rounding, and X well conditioned.
    let mut l = Mat::zeros(n, n);
    for i in 0..n {
        l[(i, i)] = diagonal[i];
        if let Some(w) = pair[i] {
            l[(i, i + 1)] = w;
            l[(i + 1, i)] = -w;
        }
    }
    let residual = (a * &basis - &basis * &l).amax();
    let scale = a.amax().max(f64::MIN_POSITIVE);
    let sv = basis.clone().singular_values();
    let condition = sv.max() / sv.min();
    let holds = residual <= 1e-10 * scale && condition <= MAX_MODAL_CONDITION;
    if !holds {
        return refuse(format!(
            "the modal form does not hold to rounding (residual {residual:e} of {scale:e}, \
             condition {condition:e})"
        ));
    }
    Ok((basis, diagonal, pair))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discretize::{Method, c2d};

    /// 4 (s + 3) / ((s + 1)(s + 8)), Tustin at 0.01 s.
    fn second_order() -> StateSpace {
        let g = crate::Zpk::real(&[-3.0], &[-1.0, -8.0], 4.0)
            .to_ss()
            .unwrap();
        c2d(&g, 0.01, Method::Tustin).unwrap()
    }

    #[test]
    fn discrete_block_equals_simulation() {
        // output-then-commit reproduces the system's own simulation of a two-block series.
        let g1 = second_order();
        let g2 = c2d(
            &crate::Zpk::real(&[-20.0], &[-5.0], 2.0).to_ss().unwrap(),
            0.01,
            Method::Tustin,
        )
        .unwrap();
        let series = g1.series(&g2).unwrap();
        let u: Vec<Vec<f64>> = (0..200).map(|k| vec![(k as f64 * 0.07).sin()]).collect();
        let expected = series.simulate(&u).unwrap();
        let mut rt = DiscreteBlock::new(&series).unwrap();
        for (uk, yk) in u.iter().zip(&expected) {
            let y = rt.output(uk)[0];
            assert!((y - yk[0]).abs() < 1e-12 * yk[0].abs().max(1.0));
            rt.commit();
        }
        assert!(rt.state().iter().any(|&x| x != 0.0));
        rt.reset();
        assert!(rt.state().iter().all(|&x| x == 0.0));
    }

    #[test]
    fn modal_runtime_equals_the_original_realisation() {
        // A 6-state discrete system with real and complex poles, in a companion-like (poorly
        // scaled) realisation: the modal runtime's outputs follow the direct simulation to
        // rounding over 2000 steps, and its state maps back to the original coordinates.
        let g = c2d(
            &crate::Zpk::new(
                vec![crate::C64::new(-3.0, 0.0)],
                vec![
                    crate::C64::new(-1.0, 0.0),
                    crate::C64::new(-8.0, 0.0),
                    crate::C64::new(-2.0, 30.0),
                    crate::C64::new(-2.0, -30.0),
                    crate::C64::new(-40.0, 5.0),
                    crate::C64::new(-40.0, -5.0),
                ],
                4000.0,
            )
            .to_ss()
            .unwrap(),
            0.01,
            Method::Tustin,
        )
        .unwrap();
        let u: Vec<Vec<f64>> = (0..2000).map(|k| vec![(k as f64 * 0.07).sin()]).collect();
        let expected = g.simulate(&u).unwrap();
        let mut rt = ModalRuntime::new(&g).unwrap();
        let peak = expected.iter().map(|y| y[0].abs()).fold(0.0, f64::max);
        for (uk, yk) in u.iter().zip(&expected) {
            let y = rt.output(uk)[0];
            assert!((y - yk[0]).abs() < 1e-11 * peak, "{y} vs {}", yk[0]);
            rt.commit();
        }
        // Round trip of the state through the original coordinates.
        let saved = rt.state();
        let (z, _) = rt.modal_state();
        let z = z.to_vec();
        rt.set_state(&saved).unwrap();
        let (z2, _) = rt.modal_state();
        for (a, b) in z.iter().zip(z2) {
            assert!((a - b).abs() < 1e-12 * (1.0 + a.abs()));
        }
    }

    #[test]
    fn two_identical_uncoupled_channels_have_a_modal_form() {
        // diag(g, g): every eigenvalue twice, with independent eigenvectors.
        let g = second_order();
        let sys = g.append(&g).unwrap();
        let u: Vec<Vec<f64>> = (0..300)
            .map(|k| vec![(k as f64 * 0.07).sin(), (k as f64 * 0.03).cos()])
            .collect();
        let expected = sys.simulate(&u).unwrap();
        let mut rt = ModalRuntime::new(&sys).unwrap();
        for (uk, yk) in u.iter().zip(&expected) {
            let y = rt.output(uk).to_vec();
            for (a, b) in y.iter().zip(yk) {
                assert!((a - b).abs() < 1e-11 * (1.0 + b.abs()), "{a} vs {b}");
            }
            rt.commit();
        }
    }

    #[test]
    fn repeated_eigenvalues_are_refused() {
        // A Jordan block: no modal basis.
        let a = Mat::from_row_slice(2, 2, &[0.5, 1.0, 0.0, 0.5]);
        let sys = StateSpace::with_dt(
            a,
            Mat::from_element(2, 1, 1.0),
            Mat::from_element(1, 2, 1.0),
            Mat::zeros(1, 1),
            Some(0.01),
        )
        .unwrap();
        assert!(ModalRuntime::new(&sys).is_err());
    }
}
