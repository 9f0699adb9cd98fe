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

/// The textbook Newmark step on the frame's equations, with the effective stiffness
/// Kbar = K + a0 M + a1 C factorised once (Cholesky): the reference that the modal step the
/// structure takes ([`crate::ModalNewmark`]) is tested against.
#[derive(Debug, Clone)]
pub struct Newmark {
    constants: NewmarkConstants,
    m: DMatrix<f64>,
    c: DMatrix<f64>,
    kbar: Cholesky<f64, Dyn>,
}

impl Newmark {
    /// The integrator for M, C, K (n x n). `None` if Kbar is not symmetric positive definite (it
    /// is for any stable structure).
    pub fn new(
        m: DMatrix<f64>,
        c: DMatrix<f64>,
        k: &DMatrix<f64>,
        constants: NewmarkConstants,
    ) -> Option<Self> {
        let kbar = Cholesky::new(k + &m * constants.a0 + &c * constants.a1)?;
        Some(Self {
            constants,
            m,
            c,
            kbar,
        })
    }

    /// The constants.
    pub fn constants(&self) -> &NewmarkConstants {
        &self.constants
    }

    /// U_k from the state (U, V, A) at t_k-1 and the load P_k:
    /// Kbar U_k = P_k + M (a0 U + a2 V + a3 A) + C (a1 U + a4 V + a5 A) (allocates).
    pub fn solve(
        &self,
        u: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        load: &DVector<f64>,
    ) -> DVector<f64> {
        let k = &self.constants;
        let rhs = load
            + &self.m * (u * k.a0 + v * k.a2 + a * k.a3)
            + &self.c * (u * k.a1 + v * k.a4 + a * k.a5);
        self.kbar.solve(&rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::modal::ModalNewmark;

    /// The modal step of one equation m u'' + c u' + k u = p (one load shape, output u).
    fn sdof(m: f64, c: f64, k: f64, dt: f64) -> ModalNewmark {
        let one = |x| DMatrix::from_element(1, 1, x);
        // Rayleigh part a1 = c / k: all of the damping.
        ModalNewmark::new(
            &one(m),
            &one(c),
            &one(k),
            (0.0, c / k),
            NewmarkConstants::average_acceleration(dt),
            &[DVector::from_element(1, 1.0)],
            &[0],
        )
        .unwrap()
    }

    /// (u, v, a) of a one-equation system in modal coordinates, as displacements.
    fn run_sdof(
        nm: &ModalNewmark,
        state: [f64; 3],
        load: f64,
        steps: usize,
        mut each: impl FnMut(usize, [f64; 3]),
    ) {
        // One mode with Phi^T K Phi = 1: q = sqrt(k) u.
        let to_q = nm.to_modes(&DVector::from_element(1, 1.0))[0];
        let [mut q, mut qd, mut qdd] = state.map(|x| [x * to_q]);
        let mut q_new = [0.0];
        for n in 1..=steps {
            nm.solve_into(&q, &qd, &qdd, &[load], &mut q_new);
            nm.advance(&mut q, &mut qd, &mut qdd, &q_new);
            each(n, [q[0] / to_q, qd[0] / to_q, qdd[0] / to_q]);
        }
    }

    #[test]
    fn constants_are_the_packages() {
        let dt = marths_benchmark::DT_S;
        let k = NewmarkConstants::average_acceleration(dt);
        assert_eq!((k.a0, k.a1, k.a2), (4.0 / (dt * dt), 2.0 / dt, 4.0 / dt));
        assert_eq!((k.a3, k.a4, k.a5), (1.0, 1.0, 0.0));
        assert_eq!((k.a6, k.a7), (dt / 2.0, dt / 2.0));
    }

    #[test]
    fn undamped_sdof_conserves_energy_and_has_the_trapezoidal_phase() {
        // m u'' + k u = 0, u(0) = u0, v(0) = 0. Average acceleration conserves E = m v^2/2 + k u^2/2 exactly
        // and gives u_n = u0 cos(n Omega dt), tan(Omega dt / 2) = omega dt / 2 (period elongation). In floating
        // point the rounding makes the energy drift as a random walk, about 1e-15 per step: the bound over
        // 20 000 steps is 1e-10 (a wrong constant or a lost term drifts by > 1e-3).
        let (m, k, dt, u0): (f64, f64, f64, f64) = (2.0, 800.0, 0.01, 0.1);
        let omega = (k / m).sqrt();
        let omega_num = 2.0 / dt * (omega * dt / 2.0).atan();
        let nm = sdof(m, 0.0, k, dt);
        let energy0 = 0.5 * k * u0 * u0;
        run_sdof(&nm, [u0, 0.0, -k * u0 / m], 0.0, 20_000, |n, [u, v, _]| {
            let energy = 0.5 * m * v * v + 0.5 * k * u * u;
            assert!(
                (energy - energy0).abs() < 1e-10 * energy0,
                "step {n}: {energy} vs {energy0}"
            );
            let exact = u0 * (omega_num * n as f64 * dt).cos();
            assert!((u - exact).abs() < 1e-10, "step {n}: {u} vs {exact}");
        });
        assert!(omega_num < omega, "the rule lengthens the period");
    }

    #[test]
    fn damped_sdof_under_step_load_settles_on_the_static_solution() {
        let (m, c, k, dt, p) = (1.0, 4.0, 400.0, 1e-3, 8.0);
        let nm = sdof(m, c, k, dt);
        let mut last = [0.0; 3];
        run_sdof(&nm, [0.0; 3], p, 20_000, |_, s| last = s);
        let [u, v, a] = last;
        assert!((u - p / k).abs() < 1e-12, "{u}");
        // Equilibrium holds at every step: m a + c v + k u = p.
        assert!((m * a + c * v + k * u - p).abs() < 1e-9);
    }
}
