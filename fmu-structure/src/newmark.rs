//! Newmark's method for M a + C v + K u = P (docs/benchmark.md "Integration"; the package's
//! `fcn_newmark_beta_const.m`, `build_reference.m`, `fcn.m`).
//!
//! One step from (U, V, A) at t_k-1 to t_k with the load P_k:
//! ```text
//! Kbar U_k = P_k + M (a0 U + a2 V + a3 A) + C (a1 U + a4 V + a5 A),   Kbar = K + a0 M + a1 C
//! A_k = a0 (U_k - U) - a2 V - a3 A,   V_k = V + a6 A + a7 A_k
//! ```
//! with a0 = 1/(beta dt^2), a1 = gamma/(beta dt), a2 = 1/(beta dt), a3 = 1/(2 beta) - 1, a4 = gamma/beta - 1,
//! a5 = dt/2 (gamma/beta - 2), a6 = dt (1 - gamma), a7 = gamma dt. The benchmark uses the average
//! acceleration rule, gamma = 1/2 and beta = 1/4 (unconditionally stable, no numerical damping).
//!
//! Singular M (massless rotational equations): for average acceleration a5 = 0, so A enters the load only
//! through M A, and the accelerations of massless equations never influence U, V. Their equations reduce to
//! C v + K u = P, integrated by the trapezoidal rule; a start from rest (U = V = A = 0 under zero load)
//! satisfies every equation, so A = 0 is the consistent initial acceleration.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

/// The Newmark integration constants a0 ... a7 (named as in the package).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewmarkConstants {
    /// 1/(beta dt^2)
    pub a0: f64,
    /// gamma/(beta dt)
    pub a1: f64,
    /// 1/(beta dt)
    pub a2: f64,
    /// 1/(2 beta) - 1
    pub a3: f64,
    /// gamma/beta - 1
    pub a4: f64,
    /// dt/2 (gamma/beta - 2)
    pub a5: f64,
    /// dt (1 - gamma)
    pub a6: f64,
    /// gamma dt
    pub a7: f64,
}

impl NewmarkConstants {
    /// The constants for parameters `gamma`, `beta` and step `dt_s`.
    pub fn new(gamma: f64, beta: f64, dt_s: f64) -> Self {
        Self {
            a0: 1.0 / (beta * dt_s * dt_s),
            a1: gamma / (beta * dt_s),
            a2: 1.0 / (beta * dt_s),
            a3: 1.0 / (2.0 * beta) - 1.0,
            a4: gamma / beta - 1.0,
            a5: dt_s / 2.0 * (gamma / beta - 2.0),
            a6: dt_s * (1.0 - gamma),
            a7: gamma * dt_s,
        }
    }

    /// Average acceleration (gamma = 1/2, beta = 1/4), the benchmark's rule.
    pub fn average_acceleration(dt_s: f64) -> Self {
        Self::new(0.5, 0.25, dt_s)
    }

    /// Commits a step in place: A <- a0 (U_k - U) - a2 V - a3 A, V <- V + a6 A + a7 A_k, U <- U_k.
    pub fn advance(
        &self,
        u: &mut DVector<f64>,
        v: &mut DVector<f64>,
        a: &mut DVector<f64>,
        u_new: &DVector<f64>,
    ) {
        for i in 0..u.len() {
            let a_new = self.a0 * (u_new[i] - u[i]) - self.a2 * v[i] - self.a3 * a[i];
            v[i] += self.a6 * a[i] + self.a7 * a_new;
            a[i] = a_new;
            u[i] = u_new[i];
        }
    }
}

/// Rows per register block of the step kernel (two AVX or four SSE2 registers of accumulators per 8).
const BLOCK: usize = 16;

/// Eight numbers on one 64-byte cache line.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Line([f64; 8]);

/// Newmark integrator for fixed M, C, K and dt, stepped allocation-free.
///
/// The step is linear in the committed state and the load, so the solve with the effective stiffness
/// Kbar = K + a0 M + a1 C is done once, at construction, for every right-hand side the step can have:
/// ```text
/// U_k = Hu U + Hv V + Ha A + sum_j Kbar^-1 b_j p_j,
/// Hu = Kbar^-1 (a0 M + a1 C),  Hv = Kbar^-1 (a2 M + a4 C),  Ha = Kbar^-1 (a3 M + a5 C)
/// ```
/// for loads P_k = sum_j b_j p_j of fixed shapes b_j given at construction (Kbar factorised by Cholesky,
/// each column solved for). A step is then one dense product of the n x (2n + n_a + n_b) operator with
/// [U; V; A; p] (n_a: the columns of Ha that are not zero; massless equations have none when a5 = 0)
/// instead of two products and two triangular solves. The product runs over register blocks of rows,
/// each row summed over the columns in one fixed order and without fused multiply-adds, so the
/// result is the same bit for bit whichever vector width the CPU offers (AVX is used when present).
#[derive(Debug, Clone)]
pub struct Newmark {
    constants: NewmarkConstants,
    kbar: Cholesky<f64, Dyn>,
    n: usize,
    /// Rows padded to a multiple of [`BLOCK`].
    rows: usize,
    /// The operator [Hu | Hv | Ha(:, a_cols) | Kbar^-1 B], column-major with `rows` rows per column,
    /// in cache lines (see [`Newmark::operator`]).
    op: Vec<Line>,
    /// Columns of Ha that are not identically zero.
    a_cols: Vec<usize>,
    /// Number of load shapes.
    n_loads: usize,
    /// [U; V; A(a_cols); p] of the current step.
    rhs: Vec<f64>,
    /// Whether the CPU has AVX (checked once).
    avx: bool,
}

impl Newmark {
    /// The integrator for M, C, K (n x n) with the given constants and load shapes b_j (each n entries):
    /// [`Newmark::step_into`] takes their amplitudes. Panics if Kbar = K + a0 M + a1 C is not symmetric
    /// positive definite (it is for any stable structure).
    pub fn with_loads(
        m: DMatrix<f64>,
        c: DMatrix<f64>,
        k: &DMatrix<f64>,
        constants: NewmarkConstants,
        loads: &[DVector<f64>],
    ) -> Self {
        let n = k.nrows();
        assert!(
            k.is_square() && m.shape() == (n, n) && c.shape() == (n, n),
            "M, C, K must be n x n"
        );
        assert!(
            loads.iter().all(|b| b.len() == n),
            "load shapes must have n entries"
        );
        let kc = &constants;
        let kbar = Cholesky::new(k + &m * kc.a0 + &c * kc.a1)
            .expect("the effective stiffness K + a0 M + a1 C must be positive definite");
        let hu = kbar.solve(&(&m * kc.a0 + &c * kc.a1));
        let hv = kbar.solve(&(&m * kc.a2 + &c * kc.a4));
        let ha = kbar.solve(&(&m * kc.a3 + &c * kc.a5));
        let a_cols: Vec<usize> = (0..n)
            .filter(|&j| ha.column(j).iter().any(|x| *x != 0.0))
            .collect();
        let rows = n.div_ceil(BLOCK) * BLOCK;
        let mut op = Vec::new();
        let mut push = |col: &[f64]| {
            op.extend_from_slice(col);
            op.resize(op.len() + rows - n, 0.0);
        };
        for j in 0..n {
            push(hu.column(j).as_slice());
        }
        for j in 0..n {
            push(hv.column(j).as_slice());
        }
        for &j in &a_cols {
            push(ha.column(j).as_slice());
        }
        for b in loads {
            push(kbar.solve(b).as_slice());
        }
        let cols = 2 * n + a_cols.len() + loads.len();
        let op = op
            .chunks(8)
            .map(|c| Line(std::array::from_fn(|i| c[i])))
            .collect();
        Self {
            constants,
            kbar,
            n,
            rows,
            op,
            a_cols,
            n_loads: loads.len(),
            rhs: vec![0.0; cols],
            avx: avx_available(),
        }
    }

    /// The constants.
    pub fn constants(&self) -> &NewmarkConstants {
        &self.constants
    }

    /// U_k (into `u_new`) from the state (U, V, A) at t_k-1 and the amplitudes `p` of the load shapes
    /// given at construction. No allocation.
    pub fn step_into(
        &mut self,
        u: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        p: &[f64],
        u_new: &mut DVector<f64>,
    ) {
        let n = self.n;
        assert!(
            p.len() == self.n_loads && u_new.len() == n,
            "one amplitude per load shape"
        );
        self.rhs[..n].copy_from_slice(u.as_slice());
        self.rhs[n..2 * n].copy_from_slice(v.as_slice());
        let na = self.a_cols.len();
        for (r, &j) in self.rhs[2 * n..2 * n + na].iter_mut().zip(&self.a_cols) {
            *r = a[j];
        }
        self.rhs[2 * n + na..].copy_from_slice(p);
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: AVX is present (checked by `avx_available`).
            unsafe { product_avx(self.operator(), self.rows, &self.rhs, u_new.as_mut_slice()) };
            return;
        }
        product(self.operator(), self.rows, &self.rhs, u_new.as_mut_slice());
    }

    /// The operator as numbers. It starts on a 64-byte boundary, so the register blocks of a column
    /// (128 bytes) never straddle cache lines, wherever the allocation lands.
    fn operator(&self) -> &[f64] {
        // SAFETY: `Line` is `repr(C)` around `[f64; 8]`: the lines are contiguous f64s.
        unsafe { std::slice::from_raw_parts(self.op.as_ptr().cast::<f64>(), 8 * self.op.len()) }
    }

    /// Solves U_k from the state (U, V, A) at t_k-1 and a general load P_k, by the
    /// factorised solve Kbar U_k = P_k + M (a0 U + a2 V + a3 A) + C (a1 U + a4 V + a5 A) (allocates: the
    /// textbook step, the reference [`Newmark::step_into`] is tested against).
    pub fn solve(
        &self,
        m: &DMatrix<f64>,
        c: &DMatrix<f64>,
        u: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        load: &DVector<f64>,
    ) -> DVector<f64> {
        let k = &self.constants;
        let rhs =
            load + m * (u * k.a0 + v * k.a2 + a * k.a3) + c * (u * k.a1 + v * k.a4 + a * k.a5);
        self.kbar.solve(&rhs)
    }
}

fn avx_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// out = op x for a column-major `op` with `rows` rows (a multiple of [`BLOCK`]); `out` may be shorter
/// than `rows` (the padding rows are dropped). Each row is summed over the columns in order.
#[inline(always)]
fn product(op: &[f64], rows: usize, x: &[f64], out: &mut [f64]) {
    for (b, chunk) in out.chunks_mut(BLOCK).enumerate() {
        let mut acc = [0.0f64; BLOCK];
        for (j, &xj) in x.iter().enumerate() {
            let col = &op[j * rows + b * BLOCK..j * rows + (b + 1) * BLOCK];
            for i in 0..BLOCK {
                acc[i] += col[i] * xj;
            }
        }
        chunk.copy_from_slice(&acc[..chunk.len()]);
    }
}

/// [`product`] compiled for AVX (same operations in the same order: the same result).
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn product_avx(op: &[f64], rows: usize, x: &[f64], out: &mut [f64]) {
    product(op, rows, x, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sdof(m: f64, c: f64, k: f64, dt: f64) -> Newmark {
        // One load shape: the unit load on the single equation.
        let one = |x| DMatrix::from_element(1, 1, x);
        Newmark::with_loads(
            one(m),
            one(c),
            &one(k),
            NewmarkConstants::average_acceleration(dt),
            &[DVector::from_element(1, 1.0)],
        )
    }

    #[test]
    fn constants_are_the_packages() {
        let dt = 1.0 / 1024.0;
        let k = NewmarkConstants::average_acceleration(dt);
        assert_eq!((k.a0, k.a1, k.a2), (4.0 / (dt * dt), 2.0 / dt, 4.0 / dt));
        assert_eq!((k.a3, k.a4, k.a5), (1.0, 1.0, 0.0));
        assert_eq!((k.a6, k.a7), (dt / 2.0, dt / 2.0));
    }

    #[test]
    fn undamped_sdof_conserves_energy_and_has_the_trapezoidal_phase() {
        // m u'' + k u = 0, u(0) = u0, v(0) = 0. Average acceleration conserves E = m v^2/2 + k u^2/2 exactly
        // and gives u_n = u0 cos(n Omega dt), tan(Omega dt / 2) = omega dt / 2 (period elongation). In floating
        // point the precomputed step's rounding makes the energy drift as a random walk, about 1e-15 per
        // step: the bound over 20 000 steps is 1e-10 (a wrong constant or a lost term drifts by > 1e-3).
        let (m, k, dt, u0): (f64, f64, f64, f64) = (2.0, 800.0, 0.01, 0.1);
        let omega = (k / m).sqrt();
        let omega_num = 2.0 / dt * (omega * dt / 2.0).atan();
        let mut nm = sdof(m, 0.0, k, dt);
        let (mut u, mut v, mut a) = (
            DVector::from_element(1, u0),
            DVector::zeros(1),
            DVector::from_element(1, -k * u0 / m),
        );
        let mut u_new = DVector::zeros(1);
        let energy0 = 0.5 * k * u0 * u0;
        for n in 1..=20_000 {
            nm.step_into(&u, &v, &a, &[0.0], &mut u_new);
            nm.constants().advance(&mut u, &mut v, &mut a, &u_new);
            let energy = 0.5 * m * v[0] * v[0] + 0.5 * k * u[0] * u[0];
            assert!(
                (energy - energy0).abs() < 1e-10 * energy0,
                "step {n}: {energy} vs {energy0}"
            );
            let exact = u0 * (omega_num * n as f64 * dt).cos();
            assert!(
                (u[0] - exact).abs() < 1e-10,
                "step {n}: {} vs {exact}",
                u[0]
            );
        }
        assert!(omega_num < omega, "the rule lengthens the period");
    }

    #[test]
    fn damped_sdof_under_step_load_settles_on_the_static_solution() {
        let (m, c, k, dt, p) = (1.0, 4.0, 400.0, 1e-3, 8.0);
        let mut nm = sdof(m, c, k, dt);
        let (mut u, mut v, mut a) = (DVector::zeros(1), DVector::zeros(1), DVector::zeros(1));
        let mut u_new = DVector::zeros(1);
        for _ in 0..20_000 {
            nm.step_into(&u, &v, &a, &[p], &mut u_new);
            nm.constants().advance(&mut u, &mut v, &mut a, &u_new);
        }
        assert!((u[0] - p / k).abs() < 1e-12, "{}", u[0]);
        // Equilibrium holds at every step: m a + c v + k u = p.
        assert!((m * a[0] + c * v[0] + k * u[0] - p).abs() < 1e-9);
    }

    #[test]
    fn precomputed_operators_equal_the_factorised_solve_on_both_frames() {
        // 2000 steps of each benchmark frame under a deterministic broadband load on every equation: the
        // precomputed step and the textbook factorised solve agree to rounding at every step.
        use crate::frame::{Frame, FrameKind};
        for kind in [FrameKind::Reference, FrameKind::Substructure] {
            let f = Frame::new(kind);
            let n = f.k.nrows();
            let unit: Vec<DVector<f64>> = (0..n)
                .map(|j| DVector::from_fn(n, |i, _| f64::from(u8::from(i == j))))
                .collect();
            let mut nm = Newmark::with_loads(
                f.m.clone(),
                f.c.clone(),
                &f.k,
                NewmarkConstants::average_acceleration(1.0 / 1024.0),
                &unit,
            );
            let (mut u, mut v, mut a) = (DVector::zeros(n), DVector::zeros(n), DVector::zeros(n));
            let mut u_new = DVector::zeros(n);
            let mut worst: f64 = 0.0;
            for step in 0..2000 {
                let t = step as f64 / 1024.0;
                let load = DVector::from_fn(n, |i, _| {
                    1e4 * ((i as f64 + 1.0) * 7.3 * t).sin()
                        * if f.m[(i, i)] > 0.0 { 1.0 } else { 0.1 }
                });
                nm.step_into(&u, &v, &a, load.as_slice(), &mut u_new);
                let reference = nm.solve(&f.m, &f.c, &u, &v, &a, &load);
                let scale = reference.amax().max(1e-300);
                worst = worst.max((&u_new - &reference).amax() / scale);
                nm.constants().advance(&mut u, &mut v, &mut a, &reference);
            }
            assert!(
                worst < 1e-11,
                "{kind:?}: largest relative difference {worst:e}"
            );
            assert!(u.amax() > 1e-6, "{kind:?}: the load must move the frame");
            // The portable and the AVX kernels give the same bits.
            let avx = nm.avx;
            nm.avx = false;
            let mut portable = DVector::zeros(n);
            nm.step_into(&u, &v, &a, &vec![1e3; n], &mut portable);
            nm.avx = avx;
            nm.step_into(&u, &v, &a, &vec![1e3; n], &mut u_new);
            assert_eq!(
                portable
                    .as_slice()
                    .iter()
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>(),
                u_new
                    .as_slice()
                    .iter()
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>(),
                "{kind:?}: kernels differ (AVX available: {avx})"
            );
        }
    }
}
