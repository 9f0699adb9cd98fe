//! Newmark's average-acceleration step of a frame in its modal coordinates: the same step as
//! [`crate::newmark`], in about a fifth of the arithmetic.
//!
//! # The transformation
//! With K = L L^T (Cholesky) and the symmetric eigendecomposition L^-1 M L^-T = Q diag(mu) Q^T, the
//! modes Phi = L^-T Q satisfy Phi^T K Phi = I and Phi^T M Phi = diag(mu), mu_i = 1/omega_i^2 (0 for
//! the 14 massless modes). Rayleigh damping C_r = a0 M + a1 K is diagonal too: Phi^T C_r Phi =
//! diag(c), c_i = a0 mu_i + a1. Newmark's update formulas are the same linear combination for every
//! equation, so they commute with U = Phi q, V = Phi q', A = Phi q'': stepping q, q', q'' is stepping
//! U, V, A, exactly (only the rounding differs).
//!
//! The numerical substructure's damping is not exactly Rayleigh: C_N = C - CP with the ideal PS's CP,
//! which the package does not build from MP and KP. The rest, dC = C_N - (a0 M_N + a1 K_N), lives on
//! the three PS equations (27, 29, 21), so in modal coordinates it is of rank r <= 3:
//! Phi^T dC Phi = B diag(s) B^T with B = Phi_PS^T W (n x r) from dC_PS = W diag(s) W^T. The step's
//! effective stiffness D + a1 B diag(s) B^T (D diagonal) is solved by the Sherman-Morrison-Woodbury
//! identity, (D + B G B^T)^-1 = D^-1 - D^-1 B (I + G B^T D^-1 B)^-1 G B^T D^-1, again exactly.
//!
//! # One step (n = 29 modes, l load shapes, r <= 3)
//! ```text
//! rhs_i = f_i + mu_i (a0 q_i + a2 q'_i + a3 q''_i) + c_i (a1 q_i + a4 q'_i)  [+ B s B^T (a1 q + a4 q')]
//! q_new = rhs / diag(kbar)  [- Y H B^T (rhs / kbar)],   kbar_i = 1 + a0 mu_i + a1 c_i
//! ```
//! with f = Phi^T L p the modal loads of the l load shapes: n (l + 8) + 4 n r operations, and the
//! outputs (six displacements) 6 n more, against n (2 n + m + l) for the direct operator.

use nalgebra::{Cholesky, DMatrix, DVector, SymmetricEigen};

use crate::newmark::NewmarkConstants;
use marths_control::kernels::dot_lanes4 as dot;

/// Outputs computed together (two AVX registers); at most this many output equations.
pub const OUTPUT_LANES: usize = 8;

/// The rank-r correction for damping that is not Rayleigh (see the module docs).
#[derive(Debug, Clone, PartialEq)]
struct Correction {
    /// r.
    rank: usize,
    /// B, n x r, column-major.
    b: Vec<f64>,
    /// s, the eigenvalues of dC on its support.
    s: Vec<f64>,
    /// Y = D^-1 B, n x r, column-major.
    y: Vec<f64>,
    /// H = (I + G B^T Y)^-1 G with G = a1 diag(s), r x r, column-major.
    h: Vec<f64>,
}

/// Newmark's average-acceleration step of one frame in modal coordinates (allocation-free).
#[derive(Debug, Clone, PartialEq)]
pub struct ModalNewmark {
    constants: NewmarkConstants,
    /// Modal masses mu_i (0 for the massless modes).
    mu: Vec<f64>,
    /// Modal damping c_i of the Rayleigh part.
    c: Vec<f64>,
    /// 1 / kbar_i.
    kbar_inv: Vec<f64>,
    /// Modal load shapes Phi^T L: shape j is `loads[j * n .. (j + 1) * n]`.
    loads: Vec<f64>,
    load_count: usize,
    /// The rows of Phi for the output equations, by mode and padded to [`OUTPUT_LANES`]: mode i
    /// contributes `outputs[i * OUTPUT_LANES ..][..OUTPUT_LANES] * q_i` to the outputs.
    outputs: Vec<f64>,
    output_count: usize,
    correction: Option<Correction>,
    /// Phi (U = Phi q) and Phi^-1 = Phi^T K, for the views in equation coordinates.
    phi: DMatrix<f64>,
    phi_inverse: DMatrix<f64>,
    /// Run the kernels with AVX (detected at construction; the same bits either way: no FMA, and
    /// every sum in a fixed order).
    avx: bool,
}

impl ModalNewmark {
    /// The step for M (diagonal, zeros on massless equations), C, K (symmetric positive definite),
    /// Rayleigh coefficients `rayleigh = (a0, a1)` of C's proportional part, the load shapes (the
    /// load of a step is `sum_j shape_j p_j`) and the equations whose displacements are the outputs.
    /// `Err` when K is not positive definite or C differs from its Rayleigh part beyond a rank of
    /// three equations.
    pub fn new(
        m: &DMatrix<f64>,
        c: &DMatrix<f64>,
        k: &DMatrix<f64>,
        rayleigh: (f64, f64),
        constants: NewmarkConstants,
        load_shapes: &[DVector<f64>],
        output_equations: &[usize],
    ) -> Result<Self, String> {
        let n = k.nrows();
        let l = Cholesky::new(k.clone())
            .ok_or("the stiffness matrix is not positive definite")?
            .l();
        let l_inv = l
            .solve_lower_triangular(&DMatrix::identity(n, n))
            .ok_or("the stiffness matrix's Cholesky factor is singular")?;
        let s = &l_inv * m * l_inv.transpose();
        let s = (&s + s.transpose()) * 0.5;
        let eigen = SymmetricEigen::new(s);
        let phi = l_inv.transpose() * &eigen.eigenvectors;
        // Massless equations give exactly zero modal masses: the rounding that makes them tiny is
        // dropped (as many as M has zero diagonal entries).
        let massless = (0..n).filter(|&i| m[(i, i)] == 0.0).count();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
        let mut mu = eigen.eigenvalues.as_slice().to_vec();
        for &i in &order[..massless] {
            mu[i] = 0.0;
        }
        let (ra0, ra1) = rayleigh;
        let cs = &constants;
        let modal_c: Vec<f64> = mu.iter().map(|&mu| ra0 * mu + ra1).collect();
        let kbar: Vec<f64> = mu
            .iter()
            .zip(&modal_c)
            .map(|(&mu, &c)| 1.0 + cs.a0 * mu + cs.a1 * c)
            .collect();
        let load_count = load_shapes.len();
        let mut loads = vec![0.0; n * load_count];
        for (j, shape) in load_shapes.iter().enumerate() {
            for i in 0..n {
                loads[j * n + i] = phi.column(i).dot(shape);
            }
        }
        let output_count = output_equations.len();
        if output_count > OUTPUT_LANES {
            return Err(format!(
                "{output_count} output equations: at most {OUTPUT_LANES}"
            ));
        }
        let mut outputs = vec![0.0; n * OUTPUT_LANES];
        for i in 0..n {
            for (j, &e) in output_equations.iter().enumerate() {
                outputs[i * OUTPUT_LANES + j] = phi[(e, i)];
            }
        }
        let rayleigh_c = m * ra0 + k * ra1;
        let correction = Self::correction(&(c - rayleigh_c), &phi, &kbar, cs.a1)?;
        Ok(Self {
            constants,
            kbar_inv: kbar.iter().map(|k| 1.0 / k).collect(),
            mu,
            c: modal_c,
            loads,
            load_count,
            outputs,
            output_count,
            correction,
            phi_inverse: phi.transpose() * k,
            phi,
            avx: avx_available(),
        })
    }

    /// The Woodbury terms for the non-Rayleigh damping `dc` (None when it is zero).
    fn correction(
        dc: &DMatrix<f64>,
        phi: &DMatrix<f64>,
        kbar: &[f64],
        a1: f64,
    ) -> Result<Option<Correction>, String> {
        let n = dc.nrows();
        let support: Vec<usize> = (0..n)
            .filter(|&i| dc.row(i).iter().any(|&x| x != 0.0))
            .collect();
        if support.is_empty() {
            return Ok(None);
        }
        if support.len() > 3 {
            return Err(format!(
                "the damping differs from its Rayleigh part on {} equations (at most 3, the physical \
                 substructure's)",
                support.len()
            ));
        }
        let p = support.len();
        let block = DMatrix::from_fn(p, p, |i, j| {
            0.5 * (dc[(support[i], support[j])] + dc[(support[j], support[i])])
        });
        let eigen = SymmetricEigen::new(block);
        let largest = eigen.eigenvalues.amax();
        let kept: Vec<usize> = (0..p)
            .filter(|&i| eigen.eigenvalues[i].abs() > 1e-15 * largest)
            .collect();
        let rank = kept.len();
        // B = Phi_S^T W: column k of B, entry i = sum_a phi[(support[a], i)] W[(a, k)].
        let mut b = vec![0.0; n * rank];
        for (col, &k) in kept.iter().enumerate() {
            for i in 0..n {
                b[col * n + i] = (0..p)
                    .map(|a| phi[(support[a], i)] * eigen.eigenvectors[(a, k)])
                    .sum();
            }
        }
        let s: Vec<f64> = kept.iter().map(|&k| eigen.eigenvalues[k]).collect();
        let y: Vec<f64> = (0..n * rank).map(|idx| b[idx] / kbar[idx % n]).collect();
        // I + G B^T Y, then H = (I + G B^T Y)^-1 G.
        let m = DMatrix::from_fn(rank, rank, |i, j| {
            let bty: f64 = (0..n).map(|t| b[i * n + t] * y[j * n + t]).sum();
            f64::from(u8::from(i == j)) + a1 * s[i] * bty
        });
        let g = DMatrix::from_diagonal(&DVector::from_iterator(rank, s.iter().map(|&s| a1 * s)));
        let h = m
            .lu()
            .solve(&g)
            .ok_or("the damping correction's Woodbury matrix is singular")?;
        Ok(Some(Correction {
            rank,
            b,
            s,
            y,
            h: h.as_slice().to_vec(),
        }))
    }

    /// The constants a0 ... a7.
    pub fn constants(&self) -> &NewmarkConstants {
        &self.constants
    }

    /// Number of modes (= equations).
    pub fn modes(&self) -> usize {
        self.mu.len()
    }

    /// q_k (into `q_new`) from the modal state (q, q', q'') at t_k-1 and the load amplitudes `p`
    /// of the load shapes. Elementwise loops over the modes and fixed-order sums: the same bits with
    /// or without vector instructions.
    pub fn solve_into(&self, q: &[f64], qd: &[f64], qdd: &[f64], p: &[f64], q_new: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `avx` is true only where the CPU has AVX (checked at construction).
            unsafe { self.solve_avx(q, qd, qdd, p, q_new) };
            return;
        }
        self.solve_kernel(q, qd, qdd, p, q_new);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn solve_avx(&self, q: &[f64], qd: &[f64], qdd: &[f64], p: &[f64], q_new: &mut [f64]) {
        self.solve_kernel(q, qd, qdd, p, q_new);
    }

    #[inline(always)]
    fn solve_kernel(&self, q: &[f64], qd: &[f64], qdd: &[f64], p: &[f64], q_new: &mut [f64]) {
        let k = &self.constants;
        let n = self.mu.len();
        let (q, qd, qdd, q_new) = (&q[..n], &qd[..n], &qdd[..n], &mut q_new[..n]);
        for i in 0..n {
            q_new[i] = self.mu[i] * (k.a0 * q[i] + k.a2 * qd[i] + k.a3 * qdd[i])
                + self.c[i] * (k.a1 * q[i] + k.a4 * qd[i]);
        }
        for (shape, &pj) in self.loads.chunks_exact(n).zip(p) {
            for (x, s) in q_new.iter_mut().zip(shape) {
                *x += s * pj;
            }
        }
        if let Some(cr) = &self.correction {
            // rhs += B diag(s) B^T (a1 q + a4 q')
            for col in 0..cr.rank {
                let b = &cr.b[col * n..(col + 1) * n];
                let w = cr.s[col] * (k.a1 * dot(b, q) + k.a4 * dot(b, qd));
                for (x, b) in q_new.iter_mut().zip(b) {
                    *x += b * w;
                }
            }
        }
        for (x, kinv) in q_new.iter_mut().zip(&self.kbar_inv) {
            *x *= kinv;
        }
        if let Some(cr) = &self.correction {
            // q_new -= Y H B^T q_new
            let r = cr.rank;
            let mut bt = [0.0; 3];
            for (col, v) in bt.iter_mut().enumerate().take(r) {
                *v = dot(&cr.b[col * n..(col + 1) * n], q_new);
            }
            for row in 0..r {
                let w: f64 = (0..r).map(|col| cr.h[col * r + row] * bt[col]).sum();
                for (x, y) in q_new.iter_mut().zip(&cr.y[row * n..(row + 1) * n]) {
                    *x -= y * w;
                }
            }
        }
    }

    /// The displacements of the output equations (in the order given to [`ModalNewmark::new`],
    /// padded with zeros to [`OUTPUT_LANES`]) for the modal displacements `q`.
    pub fn outputs(&self, q: &[f64]) -> [f64; OUTPUT_LANES] {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: as in `solve_into`.
            return unsafe { self.outputs_avx(q) };
        }
        self.outputs_kernel(q)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn outputs_avx(&self, q: &[f64]) -> [f64; OUTPUT_LANES] {
        self.outputs_kernel(q)
    }

    #[inline(always)]
    fn outputs_kernel(&self, q: &[f64]) -> [f64; OUTPUT_LANES] {
        let mut y = [0.0; OUTPUT_LANES];
        for (row, &qi) in self.outputs.chunks_exact(OUTPUT_LANES).zip(q) {
            for (y, phi) in y.iter_mut().zip(row) {
                *y += phi * qi;
            }
        }
        y
    }

    /// Commits a step in place, as [`NewmarkConstants::advance`] on the modal state: q'' <- a0 (q_k - q)
    /// - a2 q' - a3 q'', q' <- q' + a6 q''_old + a7 q''_new, q <- q_k.
    pub fn advance(&self, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64], q_new: &[f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: as in `solve_into`.
            unsafe { self.advance_avx(q, qd, qdd, q_new) };
            return;
        }
        self.advance_kernel(q, qd, qdd, q_new);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn advance_avx(&self, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64], q_new: &[f64]) {
        self.advance_kernel(q, qd, qdd, q_new);
    }

    #[inline(always)]
    fn advance_kernel(&self, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64], q_new: &[f64]) {
        let k = &self.constants;
        let n = self.mu.len();
        let (q, qd, qdd, q_new) = (&mut q[..n], &mut qd[..n], &mut qdd[..n], &q_new[..n]);
        for i in 0..n {
            let a_new = k.a0 * (q_new[i] - q[i]) - k.a2 * qd[i] - k.a3 * qdd[i];
            qd[i] += k.a6 * qdd[i] + k.a7 * a_new;
            qdd[i] = a_new;
            q[i] = q_new[i];
        }
    }

    /// U = Phi q (equation coordinates).
    pub fn to_equations(&self, q: &DVector<f64>) -> DVector<f64> {
        &self.phi * q
    }

    /// q = Phi^-1 U (modal coordinates).
    pub fn to_modes(&self, u: &DVector<f64>) -> DVector<f64> {
        &self.phi_inverse * u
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{Frame, FrameKind};
    use crate::newmark::Newmark;
    use marths_benchmark::{DEFAULT_INTENSITY, DT_S, Record};

    use crate::structure::{OUTPUT_EQUATIONS as OUTPUTS, benchmark_step};

    /// The frame's modal step with its load shapes (as [`crate::Structure`] builds it).
    fn modal(frame: &Frame, kind: FrameKind) -> (ModalNewmark, Vec<DVector<f64>>) {
        benchmark_step(frame, kind, DT_S)
    }

    #[test]
    fn the_modal_step_is_the_textbook_step_over_a_whole_record() {
        // El Centro x 0.4 on both frames, with broadband interface forces of the specimen's size on
        // the substructure: the six output displacements of the modal step and of the factorised
        // textbook step (on the equations) agree to 1e-9 of their peaks over all 42,169 steps. The
        // substructure's damping is not Rayleigh, so its step also exercises the rank-3 correction.
        let record = Record::resolve("el-centro").unwrap();
        let ag: Vec<f64> = (0..42_169)
            .map(|k| DEFAULT_INTENSITY * record.accel_at(k as f64 * DT_S))
            .collect();
        for kind in [FrameKind::Reference, FrameKind::Substructure] {
            let frame = Frame::new(kind);
            let n = frame.k.nrows();
            let (m, shapes) = modal(&frame, kind);
            assert_eq!(
                m.correction.is_some(),
                kind == FrameKind::Substructure,
                "{kind:?}: the reference's damping is Rayleigh"
            );
            let textbook = Newmark::new(
                frame.m.clone(),
                frame.c.clone(),
                &frame.k,
                NewmarkConstants::average_acceleration(DT_S),
            )
            .unwrap();
            let (mut u, mut v, mut a) = (DVector::zeros(n), DVector::zeros(n), DVector::zeros(n));
            let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let mut q_new = vec![0.0; n];
            let (mut diff, mut peak) = ([0.0_f64; 6], [0.0_f64; 6]);
            for (k, &ag) in ag.iter().enumerate() {
                let t = k as f64 * DT_S;
                let force = match kind {
                    FrameKind::Reference => [0.0; 3],
                    FrameKind::Substructure => [
                        3e4 * (7.1 * t).sin(),
                        3e3 * (11.3 * t).sin(),
                        -3e3 * (5.9 * t).cos(),
                    ],
                };
                let p = [-ag, -force[0], -force[1], -force[2]];
                let load = shapes
                    .iter()
                    .zip(p)
                    .fold(DVector::zeros(n), |sum, (s, p)| sum + s * p);
                let u_new = textbook.solve(&u, &v, &a, &load);
                m.solve_into(&q, &qd, &qdd, &p[..shapes.len()], &mut q_new);
                let y = m.outputs(&q_new);
                for j in 0..6 {
                    diff[j] = diff[j].max((y[j] - u_new[OUTPUTS[j]]).abs());
                    peak[j] = peak[j].max(u_new[OUTPUTS[j]].abs());
                }
                textbook.constants().advance(&mut u, &mut v, &mut a, &u_new);
                m.advance(&mut q, &mut qd, &mut qdd, &q_new);
            }
            for j in 0..6 {
                let relative = diff[j] / peak[j];
                println!("{kind:?} output {j}: relative difference {relative:.2e}");
                assert!(
                    peak[j] > 0.0 && relative < 1e-9,
                    "{kind:?} output {j}: {relative:e}"
                );
            }
        }
    }

    #[test]
    fn the_vector_and_the_portable_kernels_give_the_same_bits() {
        for kind in [FrameKind::Reference, FrameKind::Substructure] {
            let (mut m, shapes) = modal(&Frame::new(kind), kind);
            let n = m.modes();
            let state = |s: f64| {
                (0..n)
                    .map(|i| s * (i as f64 + 1.0).sin())
                    .collect::<Vec<_>>()
            };
            let (q, qd, qdd) = (state(1e-3), state(1e-2), state(0.3));
            let p = [0.7, 1e4, -2e3, 3e3];
            let run = |m: &ModalNewmark| {
                let mut q_new = vec![0.0; n];
                m.solve_into(&q, &qd, &qdd, &p[..shapes.len()], &mut q_new);
                let (mut q2, mut qd2, mut qdd2) = (q.clone(), qd.clone(), qdd.clone());
                m.advance(&mut q2, &mut qd2, &mut qdd2, &q_new);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                (
                    bits(&q_new),
                    bits(&m.outputs(&q_new)),
                    bits(&qd2),
                    bits(&qdd2),
                )
            };
            let avx = m.avx;
            let with = run(&m);
            m.avx = false;
            assert_eq!(with, run(&m), "{kind:?} (AVX available: {avx})");
        }
    }
}
