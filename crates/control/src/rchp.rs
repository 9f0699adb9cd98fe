//! RCHP (Xie et al., 2025): H-infinity loop shaping for a square plant plus one polynomial
//! extrapolator per channel whose horizon is the designed closed loop's own delay.

use crate::analysis::{linear_grid, mean_min_max, phase_delay, settling_time, step_response};
use crate::discretize::Method;
use crate::extrapolation::lagrange_coefficients;
use crate::loopshaping::{DiscreteCascade, LoopShapingDesign, diagonal_first_order};
use crate::{ControlError, Result, StateSpace};

/// Loop-shaping weights, one first-order pair per channel:
/// `W1_i = (b1 s + b0)/(s + a0)` and `W2_i = (c1 s + 1)/(d1 s + 1)` (paper eqs. 18-19).
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    /// `[b1, b0, a0]` per channel.
    pub w1: Vec<[f64; 3]>,
    /// `[c1, d1]` per channel.
    pub w2: Vec<[f64; 2]>,
}

impl Weights {
    /// The paper's weights (section 4.1.1).
    pub fn paper() -> Self {
        Self { w1: vec![[22.5, 520.0, 0.01], [2.8, 400.0, 0.01]], w2: vec![[0.057, 0.04], [0.0425, 0.028]] }
    }

    /// Checks the weights: W1 must be stable (a0 > 0) and minimum phase with positive gain, W2 stable
    /// and minimum phase (c1, d1 >= 0).
    pub fn validate(&self) -> Result<()> {
        for (i, &[b1, b0, a0]) in self.w1.iter().enumerate() {
            let ch = i + 1;
            if ![b1, b0, a0].iter().all(|v| v.is_finite()) {
                return Err(ControlError::InvalidParameter(format!("W1_{ch}: coefficients must be finite")));
            }
            if a0 <= 0.0 {
                return Err(ControlError::InvalidParameter(format!(
                    "W1_{ch} = ({b1} s + {b0})/(s + {a0}): pole at s = {} is not stable (need a0 > 0)",
                    -a0
                )));
            }
            if b0 <= 0.0 || b1 < 0.0 {
                return Err(ControlError::InvalidParameter(format!(
                    "W1_{ch} = ({b1} s + {b0})/(s + {a0}): need b0 > 0 and b1 >= 0 (positive gain, minimum phase)"
                )));
            }
        }
        for (i, &[c1, d1]) in self.w2.iter().enumerate() {
            let ch = i + 1;
            if !(c1.is_finite() && d1.is_finite()) || c1 < 0.0 || d1 < 0.0 {
                return Err(ControlError::InvalidParameter(format!(
                    "W2_{ch} = ({c1} s + 1)/({d1} s + 1): need finite c1 >= 0, d1 >= 0 (stable, minimum phase)"
                )));
            }
        }
        Ok(())
    }

    pub fn w1_ss(&self) -> Result<StateSpace> {
        diagonal_first_order(&self.w1.iter().map(|&[b1, b0, a0]| [b1, b0, 1.0, a0]).collect::<Vec<_>>())
    }

    pub fn w2_ss(&self) -> Result<StateSpace> {
        diagonal_first_order(&self.w2.iter().map(|&[c1, d1]| [c1, 1.0, d1, 1.0]).collect::<Vec<_>>())
    }
}

/// What to design.
#[derive(Debug, Clone, PartialEq)]
pub struct RchpSpec {
    pub weights: Weights,
    /// gamma = gamma_factor * gamma_min (the paper's 2.2489 is 1.1 * 2.0445).
    pub gamma_factor: f64,
    /// Band (rad/s) over which the closed-loop delay is averaged (paper: 100 rad/s).
    pub delay_band: f64,
    /// Number of points of the uniform grid w_k = band k / n, k = 1..n.
    pub delay_points: usize,
    /// Controller sample time (s).
    pub dt: f64,
    /// Discretisation of the controller.
    pub method: Method,
    /// Extrapolation order (0: off).
    pub pe_order: usize,
    /// Sample period of the target that the extrapolation works on (s).
    pub target_dt: f64,
    /// Extrapolation horizons (s) per channel; `None`: the designed closed loop's mean delay.
    pub pe_delay: Vec<Option<f64>>,
}

impl RchpSpec {
    /// The paper's design at 1024 Hz.
    pub fn paper() -> Self {
        Self {
            weights: Weights::paper(),
            gamma_factor: 1.1,
            delay_band: 100.0,
            delay_points: 1000,
            dt: 1.0 / 1024.0,
            method: Method::Tustin,
            pe_order: 3,
            target_dt: 1.0 / 1024.0,
            pe_delay: vec![None, None],
        }
    }
}

/// Delay statistics of one channel over the band (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayStats {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
}

/// The complete RCHP design.
#[derive(Debug, Clone)]
pub struct RchpDesign {
    pub spec: RchpSpec,
    pub loop_shaping: LoopShapingDesign,
    pub discrete: DiscreteCascade,
    /// Closed-loop delay -phase(T_ii)/w over the band, per channel.
    pub closed_loop_delay: Vec<DelayStats>,
    /// Extrapolation horizon per channel (s) and eta = tau / target_dt.
    pub tau: Vec<f64>,
    pub eta: Vec<f64>,
    /// Extrapolation coefficients on d_i, d_{i-1}, ..., per channel.
    pub pe_coefficients: Vec<Vec<f64>>,
}

impl RchpDesign {
    /// Synthesises the controller for `plant` (continuous, square) and derives the extrapolation.
    pub fn new(plant: &StateSpace, spec: &RchpSpec) -> Result<Self> {
        spec.weights.validate()?;
        let ch = plant.ninputs();
        if plant.noutputs() != ch || spec.weights.w1.len() != ch || spec.weights.w2.len() != ch || spec.pe_delay.len() != ch {
            return Err(ControlError::Dimension(format!(
                "plant {}x{}, {} W1, {} W2 and {} extrapolation horizons must agree",
                plant.noutputs(),
                ch,
                spec.weights.w1.len(),
                spec.weights.w2.len(),
                spec.pe_delay.len()
            )));
        }
        if !plant.is_stable() {
            return Err(ControlError::Unstable("design plant".into()));
        }
        for (name, v) in [("dt", spec.dt), ("target_dt", spec.target_dt), ("delay_band", spec.delay_band)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter(format!("{name} = {v} must be finite and > 0")));
            }
        }
        if spec.delay_points == 0 {
            return Err(ControlError::InvalidParameter("delay_points must be > 0".into()));
        }
        if spec.pe_order > 8 {
            return Err(ControlError::InvalidParameter(format!(
                "pe_order = {}: orders above 8 amplify noise without bound (use 0 to 8)",
                spec.pe_order
            )));
        }
        let loop_shaping = LoopShapingDesign::new(plant, &spec.weights.w1_ss()?, &spec.weights.w2_ss()?, spec.gamma_factor)?;
        let discrete = loop_shaping.discretise(spec.dt, spec.method)?;
        let t = loop_shaping.complementary_sensitivity()?;
        let grid = linear_grid(spec.delay_band, spec.delay_points);
        let closed_loop_delay: Vec<DelayStats> = (0..ch)
            .map(|i| {
                let (mean, min, max) = mean_min_max(&phase_delay(&t, i, i, &grid));
                DelayStats { mean, min, max }
            })
            .collect();
        let mut tau = Vec::with_capacity(ch);
        for (i, pe) in spec.pe_delay.iter().enumerate() {
            let v = pe.unwrap_or(closed_loop_delay[i].mean);
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::InvalidParameter(format!("extrapolation horizon of channel {} = {v} s", i + 1)));
            }
            tau.push(v);
        }
        let eta: Vec<f64> = tau.iter().map(|t| t / spec.target_dt).collect();
        let pe_coefficients = eta.iter().map(|&e| lagrange_coefficients(spec.pe_order, e)).collect();
        Ok(Self { spec: spec.clone(), loop_shaping, discrete, closed_loop_delay, tau, eta, pe_coefficients })
    }

    /// Open-loop delay statistics of the plant's diagonal over the same band.
    pub fn open_loop_delay(&self) -> Vec<DelayStats> {
        let grid = linear_grid(self.spec.delay_band, self.spec.delay_points);
        (0..self.loop_shaping.plant.ninputs())
            .map(|i| {
                let (mean, min, max) = mean_min_max(&phase_delay(&self.loop_shaping.plant, i, i, &grid));
                DelayStats { mean, min, max }
            })
            .collect()
    }
}

/// 2 % settling times of the diagonal step responses of `sys` (continuous, stable), computed
/// on an exact zero-order-hold grid of `h` seconds up to `t_end`.
pub fn diagonal_settling_times(sys: &StateSpace, t_end: f64, h: f64) -> Result<Vec<Option<f64>>> {
    let dc = sys.dc_gain()?;
    (0..sys.ninputs())
        .map(|i| {
            let (t, y) = step_response(sys, i, t_end, h)?;
            Ok(settling_time(&t, &y[i], dc[(i, i)], 0.02))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::zpk::tf_matrix_to_ss;
    use crate::{C64, Zpk};

    /// The benchmark's nominal plant (Condori Uribe et al. 2023; see the benchmark notes).
    pub(crate) fn benchmark_plant() -> StateSpace {
        let fp = [C64::new(-314.1592653589793, 395.84067435231395), C64::new(-314.1592653589793, -395.84067435231395)];
        let re = |v: &[f64]| v.iter().map(|&x| C64::new(x, 0.0)).collect::<Vec<_>>();
        let mut p1 = re(&[-16.6504410640259, -251.32741228718345]);
        p1.extend_from_slice(&fp);
        let mut p2 = re(&[-21.991148575128552, -116.23892818282235]);
        p2.extend_from_slice(&fp);
        let z1 = re(&[-753.9822368615503, -565.4866776461628]);
        let h11 = Zpk::new(z1.clone(), p1.clone(), 2165.2);
        let h21 = Zpk::new(z1, p1, 349.95);
        let h12 = Zpk::new(re(&[-18.84955592153876]), p2.clone(), 4539400.0);
        let h22 = Zpk::new(re(&[-31.41592653589793]), p2, 19238000.0);
        tf_matrix_to_ss(&[vec![h11, h12], vec![h21, h22]]).unwrap()
    }

    #[test]
    fn paper_design_numbers() {
        let plant = benchmark_plant();
        assert_eq!(plant.nstates(), 8);
        let d = RchpDesign::new(&plant, &RchpSpec::paper()).unwrap();
        let syn = &d.loop_shaping.synthesis;
        // Paper sec. 4.1.1: gamma = 2.2489; gamma_min = gamma / 1.1 = 2.0445 (tolerance 5e-4).
        assert!((syn.gamma_min - 2.0445).abs() < 5e-4, "gamma_min = {}", syn.gamma_min);
        assert!((syn.gamma - 2.2489).abs() < 5e-4, "gamma = {}", syn.gamma);
        assert!(syn.residual_x < 1e-10 && syn.residual_z < 1e-10, "{} {}", syn.residual_x, syn.residual_z);
        assert_eq!(d.loop_shaping.shaped.nstates(), 12);
        // Paper sec. 4.2: closed-loop delays about 4.4 ms and 5.45 ms within 100 rad/s (3 %).
        for (got, paper) in d.closed_loop_delay.iter().zip([4.4e-3, 5.45e-3]) {
            assert!((got.mean - paper).abs() < 0.03 * paper, "delay {got:?} vs {paper}");
        }
    }
}
