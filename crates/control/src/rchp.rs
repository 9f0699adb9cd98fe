//! RCHP (Xie et al., 2025): H-infinity loop shaping for a square plant plus one polynomial
//! extrapolator per channel whose horizon is the designed closed loop's own delay.

use crate::analysis::{
    diagonal_phase_delays, linear_grid, mean_min_max, settling_time, step_response,
};
use crate::discretize::Method;
use crate::extrapolation::least_squares_coefficients;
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
        Self {
            w1: vec![[22.5, 520.0, 0.01], [2.8, 400.0, 0.01]],
            w2: vec![[0.057, 0.04], [0.0425, 0.028]],
        }
    }

    /// Checks the weights: W1 must be stable (a0 > 0) and minimum phase with positive gain, W2 stable
    /// and minimum phase (c1, d1 >= 0).
    pub fn validate(&self) -> Result<()> {
        for (i, &[b1, b0, a0]) in self.w1.iter().enumerate() {
            let ch = i + 1;
            if ![b1, b0, a0].iter().all(|v| v.is_finite()) {
                return Err(ControlError::InvalidParameter(format!(
                    "W1_{ch}: coefficients must be finite"
                )));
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

    /// W1 as one continuous diagonal state-space system, one state per channel.
    pub fn w1_ss(&self) -> Result<StateSpace> {
        diagonal_first_order(
            &self
                .w1
                .iter()
                .map(|&[b1, b0, a0]| [b1, b0, 1.0, a0])
                .collect::<Vec<_>>(),
        )
    }

    /// W2 as one continuous diagonal state-space system.
    pub fn w2_ss(&self) -> Result<StateSpace> {
        diagonal_first_order(
            &self
                .w2
                .iter()
                .map(|&[c1, d1]| [c1, 1.0, d1, 1.0])
                .collect::<Vec<_>>(),
        )
    }
}

/// The longest extrapolation window (samples).
pub const MAX_PE_WINDOW: usize = 256;

/// What to design.
#[derive(Debug, Clone, PartialEq)]
pub struct RchpSpec {
    /// The loop-shaping weights W1, W2, one channel per plant input.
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
    /// Samples the extrapolating polynomial is fitted to (least squares); at most `pe_order + 1`:
    /// the Lagrange polynomial through the last `pe_order + 1` samples (the paper's eq. 17).
    pub pe_window: usize,
    /// Sample period of the target that the extrapolation works on (s).
    pub target_dt: f64,
    /// Extrapolation horizons (s) per channel; `None`: the designed closed loop's mean delay.
    pub pe_delay: Vec<Option<f64>>,
}

impl RchpSpec {
    /// The paper's design (Lagrange extrapolation, eq. 17) for a controller and target sampled every `dt` seconds (the paper and
    /// the benchmark: 1/1024 s, `marths_benchmark::DT_S`).
    pub fn paper(dt: f64) -> Self {
        Self {
            weights: Weights::paper(),
            gamma_factor: 1.1,
            delay_band: 100.0,
            delay_points: 1000,
            dt,
            method: Method::Tustin,
            pe_order: 3,
            pe_window: 0,
            target_dt: dt,
            pe_delay: vec![None, None],
        }
    }
}

/// Delay statistics of one channel over the band (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayStats {
    /// Mean of -phase(H_ii(j w)) / w over the grid points of the band (s); for the closed loop,
    /// the extrapolation horizon unless `pe_delay` sets one.
    pub mean: f64,
    /// Smallest delay on the grid (s).
    pub min: f64,
    /// Largest delay on the grid (s).
    pub max: f64,
}

/// The complete RCHP design.
#[derive(Debug, Clone)]
pub struct RchpDesign {
    /// The specification it was designed from.
    pub spec: RchpSpec,
    /// The continuous loop-shaping design: plant, weights, shaped plant, gamma and `K`.
    pub loop_shaping: LoopShapingDesign,
    /// The controller discretised at `spec.dt` with `spec.method`, as the cascade W2 -> Ks -> W1
    /// with output sign -1 (see [`LoopShapingDesign::discretise`]).
    pub discrete: DiscreteCascade,
    /// Closed-loop delay -phase(T_ii)/w over the band, per channel.
    pub closed_loop_delay: Vec<DelayStats>,
    /// Extrapolation horizon tau per channel (s): `spec.pe_delay` where set, else the mean
    /// closed-loop delay.
    pub tau: Vec<f64>,
    /// Extrapolation horizon per channel in target samples, eta = tau / target_dt (dimensionless;
    /// paper eq. 17).
    pub eta: Vec<f64>,
    /// Extrapolation coefficients on d_i, d_{i-1}, ..., per channel.
    pub pe_coefficients: Vec<Vec<f64>>,
}

impl RchpDesign {
    /// Synthesises the controller for `plant` (continuous, square) and derives the extrapolation.
    pub fn new(plant: &StateSpace, spec: &RchpSpec) -> Result<Self> {
        spec.weights.validate()?;
        let ch = plant.ninputs();
        if plant.noutputs() != ch
            || spec.weights.w1.len() != ch
            || spec.weights.w2.len() != ch
            || spec.pe_delay.len() != ch
        {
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
        for (name, v) in [
            ("dt", spec.dt),
            ("target_dt", spec.target_dt),
            ("delay_band", spec.delay_band),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter(format!(
                    "{name} = {v} must be finite and > 0"
                )));
            }
        }
        if spec.delay_points == 0 {
            return Err(ControlError::InvalidParameter(
                "delay_points must be > 0".into(),
            ));
        }
        if spec.pe_window > MAX_PE_WINDOW {
            return Err(ControlError::InvalidParameter(format!(
                "pe_window = {}: at most {MAX_PE_WINDOW} samples",
                spec.pe_window
            )));
        }
        if spec.pe_order > 8 {
            return Err(ControlError::InvalidParameter(format!(
                "pe_order = {}: orders above 8 amplify noise without bound (use 0 to 8)",
                spec.pe_order
            )));
        }
        let loop_shaping = LoopShapingDesign::new(
            plant,
            &spec.weights.w1_ss()?,
            &spec.weights.w2_ss()?,
            spec.gamma_factor,
        )?;
        let discrete = loop_shaping.discretise(spec.dt, spec.method)?;
        let t = loop_shaping.complementary_sensitivity()?;
        let grid = linear_grid(spec.delay_band, spec.delay_points);
        let closed_loop_delay: Vec<DelayStats> = diagonal_phase_delays(&t, &grid)
            .iter()
            .map(|d| {
                let (mean, min, max) = mean_min_max(d);
                DelayStats { mean, min, max }
            })
            .collect();
        let mut tau = Vec::with_capacity(ch);
        for (i, pe) in spec.pe_delay.iter().enumerate() {
            let v = pe.unwrap_or(closed_loop_delay[i].mean);
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::InvalidParameter(format!(
                    "extrapolation horizon of channel {} = {v} s",
                    i + 1
                )));
            }
            tau.push(v);
        }
        let eta: Vec<f64> = tau.iter().map(|t| t / spec.target_dt).collect();
        let pe_coefficients = eta
            .iter()
            .map(|&e| least_squares_coefficients(spec.pe_order, spec.pe_window, e))
            .collect();
        Ok(Self {
            spec: spec.clone(),
            loop_shaping,
            discrete,
            closed_loop_delay,
            tau,
            eta,
            pe_coefficients,
        })
    }

    /// Open-loop delay statistics of the plant's diagonal over the same band.
    pub fn open_loop_delay(&self) -> Vec<DelayStats> {
        let grid = linear_grid(self.spec.delay_band, self.spec.delay_points);
        diagonal_phase_delays(&self.loop_shaping.plant, &grid)
            .iter()
            .map(|d| {
                let (mean, min, max) = mean_min_max(d);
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

    /// The benchmark's step (this crate cannot depend on `marths-benchmark`, which depends on it).
    const DT: f64 = 1.0 / 1024.0;
    use crate::{C64, ControlError, Mat, Zpk};

    /// The benchmark's nominal plant (Condori Uribe et al. 2023; docs/benchmark.md "Control plant").
    pub(crate) fn benchmark_plant() -> StateSpace {
        let fp = [
            C64::new(-314.1592653589793, 395.84067435231395),
            C64::new(-314.1592653589793, -395.84067435231395),
        ];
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
        let d = RchpDesign::new(&plant, &RchpSpec::paper(DT)).unwrap();
        let syn = &d.loop_shaping.synthesis;
        // Paper sec. 4.1.1: gamma = 2.2489; gamma_min = gamma / 1.1 = 2.0445 (tolerance 5e-4).
        assert!(
            (syn.gamma_min - 2.0445).abs() < 5e-4,
            "gamma_min = {}",
            syn.gamma_min
        );
        assert!((syn.gamma - 2.2489).abs() < 5e-4, "gamma = {}", syn.gamma);
        assert!(
            syn.residual_x < 1e-10 && syn.residual_z < 1e-10,
            "{} {}",
            syn.residual_x,
            syn.residual_z
        );
        assert_eq!(d.loop_shaping.shaped.nstates(), 12);
        // Paper sec. 4.2: closed-loop delays about 4.4 ms and 5.45 ms within 100 rad/s (3 %).
        for (got, paper) in d.closed_loop_delay.iter().zip([4.4e-3, 5.45e-3]) {
            assert!(
                (got.mean - paper).abs() < 0.03 * paper,
                "delay {got:?} vs {paper}"
            );
        }
    }

    #[test]
    fn paper_time_domain_numbers() {
        // Paper sec. 4.1.1 (Fig. 7): 2 % settling 0.00878 s / 0.0121 s controlled, 0.238 s / 0.135 s
        // uncontrolled; open-loop steady states 0.864 / 0.926 (each within 3 %).
        let plant = benchmark_plant();
        let d = RchpDesign::new(&plant, &RchpSpec::paper(DT)).unwrap();
        let t = d.loop_shaping.complementary_sensitivity().unwrap();
        let ts_cl = diagonal_settling_times(&t, 0.5, 1e-5).unwrap();
        let ts_ol = diagonal_settling_times(&plant, 1.5, 1e-5).unwrap();
        for (got, paper) in ts_cl
            .iter()
            .chain(&ts_ol)
            .zip([0.00878, 0.0121, 0.238, 0.135])
        {
            let got = got.expect("settles");
            assert!(
                (got - paper).abs() < 0.03 * paper,
                "settling {got} vs {paper}"
            );
        }
        let dc = plant.dc_gain().unwrap();
        assert!(
            (dc[(0, 0)] - 0.864).abs() < 0.03 * 0.864 && (dc[(1, 1)] - 0.926).abs() < 0.03 * 0.926
        );
        // Open-loop delays span 17.6-63.4 ms and 10.5-24.7 ms within 100 rad/s (3 %).
        let ol = d.open_loop_delay();
        for (s, (lo, hi)) in ol.iter().zip([(17.6e-3, 63.4e-3), (10.5e-3, 24.7e-3)]) {
            assert!(
                (s.min - lo).abs() < 0.03 * lo && (s.max - hi).abs() < 0.03 * hi,
                "{s:?}"
            );
        }
        // Closed-loop delays nearly constant: spread below 2 % of the mean.
        for s in &d.closed_loop_delay {
            assert!((s.max - s.min) < 0.02 * s.mean, "{s:?}");
        }
    }

    #[test]
    fn paper_eta_from_rounded_delays() {
        // Paper sec. 4.2: tau = 4.4 ms and 5.45 ms give eta = 4.506 and 5.581 at dt = 1/1024 s.
        let mut spec = RchpSpec::paper(DT);
        spec.pe_delay = vec![Some(4.4e-3), Some(5.45e-3)];
        let d = RchpDesign::new(&benchmark_plant(), &spec).unwrap();
        assert!(
            (d.eta[0] - 4.506).abs() < 5e-4 && (d.eta[1] - 5.581).abs() < 5e-4,
            "{:?}",
            d.eta
        );
        // docs/benchmark.md "Delay and extrapolation": coefficients of about 45, -110, 93, -27 for
        // actuator 1.
        for (c, e) in d.pe_coefficients[0].iter().zip([45.0, -110.0, 93.0, -27.0]) {
            assert!((c - e).abs() < 0.03 * e.abs(), "{c} vs {e}");
        }
    }

    #[test]
    fn discrete_controller_matches_continuous_below_100_rad_s() {
        let d = RchpDesign::new(&benchmark_plant(), &RchpSpec::paper(DT)).unwrap();
        let kd = d.discrete.to_state_space().unwrap();
        let kc = &d.loop_shaping.controller;
        for k in 1..=50 {
            let w = 100.0 * k as f64 / 50.0;
            let err = (kd.freqresp(w) - kc.freqresp(w)).norm() / kc.freqresp(w).norm();
            assert!(err < 0.01, "w = {w}: relative error {err}");
        }
    }

    #[test]
    fn ill_posed_shaped_plant_is_reported() {
        // An undamped mode (s^2 + 100) that the input cannot reach and the output does not see:
        // no stabilising Riccati solution exists, and the design must say so instead of
        // returning a gamma.
        let g = Zpk::real(&[], &[-10.0], 10.0).to_ss().unwrap();
        let osc = StateSpace::new(
            Mat::from_row_slice(2, 2, &[0.0, 10.0, -10.0, 0.0]),
            Mat::zeros(2, 1),
            Mat::zeros(1, 2),
            Mat::zeros(1, 1),
        )
        .unwrap();
        let gs = g.parallel(&osc).unwrap();
        let err = crate::loopshaping::ncf_synthesis(&gs, 1.1).unwrap_err();
        assert!(
            matches!(err, ControlError::NoStabilisingSolution { .. }),
            "{err}"
        );
    }

    #[test]
    fn unstable_weight_is_rejected_with_its_name() {
        let mut spec = RchpSpec::paper(DT);
        spec.weights.w1[1][2] = -0.01;
        let err = RchpDesign::new(&benchmark_plant(), &spec)
            .unwrap_err()
            .to_string();
        assert!(err.contains("W1_2") && err.contains("not stable"), "{err}");
    }

    #[test]
    fn lqg_tracker_on_the_benchmark_plant_is_stable() {
        use crate::discretize::{Method, c2d};
        use crate::lqg::{LqgWeights, lqg_tracker};
        let gd = c2d(&benchmark_plant(), DT, Method::Zoh).unwrap();
        let k = lqg_tracker(&gd, &LqgWeights::default()).unwrap();
        // Closed loop: plant input u = K_u [r; y], measured y = C x.
        let (n, nk) = (gd.nstates(), k.nstates());
        let mut a = Mat::zeros(n + nk, n + nk);
        let ku_y = k.d.view((0, 2), (2, 2)).into_owned();
        let cu = k.c.rows(0, 2).into_owned();
        a.view_mut((0, 0), (n, n))
            .copy_from(&(&gd.a + &gd.b * &ku_y * &gd.c));
        a.view_mut((0, n), (n, nk)).copy_from(&(&gd.b * &cu));
        a.view_mut((n, 0), (nk, n))
            .copy_from(&(k.b.columns(2, 2) * &gd.c));
        a.view_mut((n, n), (nk, nk)).copy_from(&k.a);
        assert!(crate::linalg::spectral_radius(&a) < 1.0);
    }
}
