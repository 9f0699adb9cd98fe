//! Glover-McFarlane normalised-coprime-factor H-infinity loop shaping (McFarlane & Glover 1990;
//! Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed. 2005, sec. 9.4; paper sec. 3.1
//! with the corrections of docs/benchmark.md "Corrections to the paper's formulas":
//! `F = -S^-1 (D'C + B'X)`, `D_K = -D'`, normalisation `M M* + N N* = I`, and the central controller
//! is for positive feedback).

use crate::discretize::{Method, c2d};
use crate::linalg::{eigenvalues, inv, spectral_radius};
use crate::riccati::care_g;
use crate::{ControlError, Mat, Result, StateSpace};

/// Result of the robust-stabilisation step on a shaped plant `Gs = (A, B, C, D)`.
#[derive(Debug, Clone)]
pub struct NcfSynthesis {
    /// `sqrt(1 + rho(X Z))`: the inverse of the maximum coprime-factor stability margin.
    pub gamma_min: f64,
    /// The gamma at which the controller was built (`factor * gamma_min`).
    pub gamma: f64,
    /// Stabilising solution X of the control Riccati equation
    /// `Ar'X + X Ar - X B S^-1 B' X + C' R^-1 C = 0` (paper eq. 10), n x n for the n states of `Gs`.
    pub x: Mat,
    /// Stabilising solution Z of the filter Riccati equation
    /// `Ar Z + Z Ar' - Z C' R^-1 C Z + B S^-1 B' = 0` (paper eq. 11), n x n.
    pub z: Mat,
    /// Relative residual of `x` in its equation (see [`crate::riccati::care_residual`]).
    pub residual_x: f64,
    /// Relative residual of `z` in its equation (see [`crate::riccati::care_residual`]).
    pub residual_z: f64,
    /// Central controller for POSITIVE feedback `u_s = Ks y_s` (S&P eq. 9.67).
    pub ks: StateSpace,
}

/// Computes gamma_min and the central controller at `gamma = gamma_factor * gamma_min`.
///
/// With `S = I + D'D`, `R = I + DD'`, `Ar = A - B S^-1 D'C`:
/// `Ar'X + X Ar - X B S^-1 B' X + C' R^-1 C = 0` and `Ar Z + Z Ar' - Z C' R^-1 C Z + B S^-1 B' = 0`
/// (paper eqs. 10-11); `gamma_min = sqrt(1 + rho(XZ))` (eq. 9); with `L = (1 - gamma^2) I + XZ`,
/// `F = -S^-1 (D'C + B'X)`: `Ks = [A + BF + gamma^2 L'^-1 Z C'(C + DF), gamma^2 L'^-1 Z C'; B'X, -D']`.
pub fn ncf_synthesis(gs: &StateSpace, gamma_factor: f64) -> Result<NcfSynthesis> {
    if gs.dt.is_some() {
        return Err(ControlError::InvalidParameter(
            "loop shaping needs a continuous shaped plant".into(),
        ));
    }
    if !(gamma_factor.is_finite() && gamma_factor > 1.0) {
        return Err(ControlError::InvalidParameter(format!(
            "gamma_factor = {gamma_factor}: must be > 1 (gamma = gamma_min has no central controller)"
        )));
    }
    let (a, b, c, d) = (&gs.a, &gs.b, &gs.c, &gs.d);
    for (m, name) in [(a, "A"), (b, "B"), (c, "C"), (d, "D")] {
        crate::linalg::check_finite(m, &format!("shaped plant {name}"))?;
    }
    let n = gs.nstates();
    let (p, m) = (gs.noutputs(), gs.ninputs());
    let s = Mat::identity(m, m) + d.transpose() * d;
    let r = Mat::identity(p, p) + d * d.transpose();
    let si = inv(&s, "loop shaping: I + D'D")?;
    let ri = inv(&r, "loop shaping: I + DD'")?;
    let ar = a - b * &si * d.transpose() * c;
    let g_x = b * &si * b.transpose();
    let q_x = c.transpose() * &ri * c;
    let (x, residual_x) = care_g(&ar, &sym(&g_x), &sym(&q_x))?;
    let (z, residual_z) = care_g(&ar.transpose(), &sym(&q_x), &sym(&g_x))?;
    let xz = &x * &z;
    let gamma_min = (1.0 + spectral_radius(&xz)).sqrt();
    let gamma = gamma_factor * gamma_min;
    let g2 = gamma * gamma;
    let l = Mat::identity(n, n) * (1.0 - g2) + &xz;
    let f = -(&si * (d.transpose() * c + b.transpose() * &x));
    let lt_inv_zc =
        inv(&l.transpose(), "loop shaping: L = (1 - gamma^2) I + XZ")? * &z * c.transpose();
    let ak = a + b * &f + &lt_inv_zc * (c + d * &f) * g2;
    let bk = &lt_inv_zc * g2;
    let ck = b.transpose() * &x;
    let dk = -d.transpose();
    let ks = StateSpace::new(ak, bk, ck, dk)?;
    for (m, name) in [(&ks.a, "A"), (&ks.b, "B"), (&ks.c, "C"), (&ks.d, "D")] {
        crate::linalg::check_finite(m, &format!("central controller {name}"))?;
    }
    // The positive-feedback loop of Gs and Ks must be internally stable.
    let cl = gs.feedback(&ks, 1.0)?;
    if eigenvalues(&cl.a).iter().any(|l| l.re >= 0.0) {
        return Err(ControlError::Unstable(
            "loop-shaping closed loop (Gs, Ks)".into(),
        ));
    }
    Ok(NcfSynthesis {
        gamma_min,
        gamma,
        x,
        z,
        residual_x,
        residual_z,
        ks,
    })
}

fn sym(m: &Mat) -> Mat {
    (m + m.transpose()) * 0.5
}

/// A complete loop-shaping design: plant, weights, shaped plant, synthesis and final controller.
#[derive(Debug, Clone)]
pub struct LoopShapingDesign {
    /// The design plant G (continuous; for the benchmark the nominal 2 x 2 actuator plant, from
    /// commands in mm to displacements in mm).
    pub plant: StateSpace,
    /// Pre-compensator W1, between the controller and the plant (paper eq. 18; for the benchmark
    /// `diag((22.5 s + 520)/(s + 0.01), (2.8 s + 400)/(s + 0.01))`).
    pub w1: StateSpace,
    /// Post-compensator W2, after the plant output (paper eq. 19; for the benchmark
    /// `diag((0.057 s + 1)/(0.04 s + 1), (0.0425 s + 1)/(0.028 s + 1))`).
    pub w2: StateSpace,
    /// `Gs = W2 G W1` (signal flow W1 -> G -> W2).
    pub shaped: StateSpace,
    /// The robust stabilisation of `shaped`: gamma_min, gamma, the Riccati solutions and the
    /// central controller `Ks`.
    pub synthesis: NcfSynthesis,
    /// Final negative-feedback controller `K = -(W1 Ks W2)` for `u = K (r - y)`.
    pub controller: StateSpace,
}

impl LoopShapingDesign {
    /// Shapes `plant` with `w1` (pre-compensator) and `w2` (post-compensator) and synthesises the
    /// central controller at `gamma_factor * gamma_min`.
    pub fn new(
        plant: &StateSpace,
        w1: &StateSpace,
        w2: &StateSpace,
        gamma_factor: f64,
    ) -> Result<Self> {
        let shaped = w1.series(plant)?.series(w2)?;
        let shaped = if shaped.is_stable() {
            shaped.balreal(1e-12)?.0
        } else {
            shaped
        };
        let synthesis = ncf_synthesis(&shaped, gamma_factor)?;
        let controller = w2.series(&synthesis.ks)?.series(w1)?.scale_output(-1.0);
        Ok(Self {
            plant: plant.clone(),
            w1: w1.clone(),
            w2: w2.clone(),
            shaped,
            synthesis,
            controller,
        })
    }

    /// Loop transfer `G K` (break at the plant output).
    pub fn loop_gain(&self) -> Result<StateSpace> {
        self.controller.series(&self.plant)
    }

    /// Complementary sensitivity `T = (I + GK)^-1 GK` (from r to y).
    pub fn complementary_sensitivity(&self) -> Result<StateSpace> {
        let p = self.plant.noutputs();
        self.loop_gain()?
            .feedback(&StateSpace::gain(Mat::identity(p, p)), -1.0)
    }

    /// Sensitivity `S = (I + GK)^-1` (from r to e = r - y).
    pub fn sensitivity(&self) -> Result<StateSpace> {
        let p = self.plant.noutputs();
        let t = self.complementary_sensitivity()?;
        StateSpace::gain(Mat::identity(p, p)).parallel(&t.scale_output(-1.0))
    }

    /// The controller discretised at `h` as the cascade `W2 -> Ks -> W1` (then negated), each block
    /// discretised on its own so W1's near-integrators keep their accuracy.
    pub fn discretise(&self, h: f64, method: Method) -> Result<DiscreteCascade> {
        Ok(DiscreteCascade {
            blocks: vec![
                c2d(&self.w2, h, method)?,
                c2d(&self.synthesis.ks, h, method)?,
                c2d(&self.w1, h, method)?,
            ],
            output_sign: -1.0,
        })
    }
}

/// A chain of discrete systems applied in order, with a final output sign.
#[derive(Debug, Clone)]
pub struct DiscreteCascade {
    /// The discrete blocks, the first one fed by the cascade's input and the last one producing
    /// its output (for [`LoopShapingDesign::discretise`]: W2, Ks, W1), all at one sample time.
    pub blocks: Vec<StateSpace>,
    /// Factor applied to the last block's output: -1 for the loop-shaping controller
    /// `K = -(W1 Ks W2)`, +1 for a plain chain.
    pub output_sign: f64,
}

impl DiscreteCascade {
    /// The cascade as one state-space system.
    pub fn to_state_space(&self) -> Result<StateSpace> {
        let mut it = self.blocks.iter();
        let mut sys = it
            .next()
            .ok_or_else(|| ControlError::Dimension("empty cascade".into()))?
            .clone();
        for b in it {
            sys = sys.series(b)?;
        }
        Ok(sys.scale_output(self.output_sign))
    }
}

/// Builds `diag(W_i)` from first-order weights `(num1 s + num0)/(den1 s + den0)` (one per channel).
pub fn diagonal_first_order(weights: &[[f64; 4]]) -> Result<StateSpace> {
    let mut sys: Option<StateSpace> = None;
    for &[n1, n0, d1, d0] in weights {
        let w = crate::Zpk::from_tf(&[n1, n0], &[d1, d0])?.to_ss()?;
        sys = Some(match sys {
            None => w,
            Some(s) => s.append(&w)?,
        });
    }
    sys.ok_or_else(|| ControlError::Dimension("no weights".into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Zpk;

    /// Skogestad & Postlethwaite, Example 9.3: G = 200/((10s+1)(0.05s+1)^2), W1 = (s+2)/s
    /// (integral action). They report gamma_min = 2.34 (published to 3 digits: tolerance 0.005).
    #[test]
    fn skogestad_postlethwaite_example_9_3() {
        let g = Zpk::real(&[], &[-0.1, -20.0, -20.0], 200.0 / (10.0 * 0.05 * 0.05))
            .to_ss()
            .unwrap();
        let w1 = Zpk::real(&[-2.0], &[0.0], 1.0).to_ss().unwrap();
        let gs = w1.series(&g).unwrap();
        let syn = ncf_synthesis(&gs, 1.1).unwrap();
        assert!(
            (syn.gamma_min - 2.34).abs() < 0.005,
            "gamma_min = {}",
            syn.gamma_min
        );
        assert!(syn.residual_x < 1e-10 && syn.residual_z < 1e-10);
    }

    #[test]
    fn gamma_factor_at_or_below_one_is_rejected() {
        let g = Zpk::real(&[], &[-1.0], 1.0).to_ss().unwrap();
        assert!(matches!(
            ncf_synthesis(&g, 1.0),
            Err(ControlError::InvalidParameter(_))
        ));
        assert!(ncf_synthesis(&g, f64::NAN).is_err());
    }

    #[test]
    fn first_order_plant_closed_form() {
        // G = 1/(s + a) (a > 0): X = Z = sqrt(a^2 + 1) - a, gamma_min = sqrt(1 + X^2).
        let a = 2.0;
        let g = Zpk::real(&[], &[-a], 1.0).to_ss().unwrap();
        let syn = ncf_synthesis(&g, 1.2).unwrap();
        // The realisation may scale the state, so compare the invariant X Z.
        let xz = (a * a + 1.0f64).sqrt() - a;
        assert!((syn.gamma_min - (1.0 + xz * xz).sqrt()).abs() < 1e-12);
    }
}
