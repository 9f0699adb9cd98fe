//! The benchmark's outer loop, linearised and opened: the stability margin of the loop that
//! closes through the numerical substructure (measured displacements -> specimen force ->
//! structure -> target -> controller -> plant -> measured displacements) under the two ways a
//! master couples the FMUs.
//!
//! The loop is cut at the controller's target input: a unit impulse on `x_target_j` (the loop
//! otherwise at rest, no ground motion, no sensor noise) gives the returned targets `r_i`, the
//! 2 x 2 impulse response of the open loop `L(z)`; closing it (`x_target = r`) is the run.
//! Dependency order evaluates plant, structure, controller in that order at every point (the
//! structure sees the current specimen force, the controller the current target and
//! measurement); Jacobi sets every input from the outputs read after the previous step, so every
//! direct-feedthrough path (force -> target, target and measurement -> command) is one step late.
//! The same model code as the FMUs runs here (`marths_*_model`), stepped as
//! [`crate::engine::cosim`] steps the FMUs at one step per point (the "lab" configuration).
//!
//! With `L(e^{iw})` on the FFT grid, the characteristic loci are the eigenvalues `lambda_{1,2}(w)`;
//! the closed loop `(I - L)^-1` is stable when the loci do not encircle 1 (the open loop is
//! stable). Reported: the gain margin (the factor on `L` that first brings a locus through 1:
//! `1 / lambda` where a locus crosses the positive real axis) and the modulus margin
//! `min |1 - lambda_i(w)|` (the inverse of the largest amplification of a disturbance entering the
//! loop), each with its frequency.

use anyhow::{Result, bail};
use marths_benchmark::InterfaceForce;
use marths_controller_model::controller::{
    Controller, ControllerInputs, ControllerParams, MAX_ACTUATORS,
};
use marths_plant_model::laboratory::{LabInputs, LabParams, Laboratory};
use marths_structure_model::{FrameKind, Structure};

/// How the master couples the instances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupling {
    /// Dependency order (zero coupling steps in the loop).
    Ordered,
    /// Jacobi (one step of delay on every direct-feedthrough connection).
    Jacobi,
}

impl Coupling {
    /// A short name for tables.
    pub fn label(self) -> &'static str {
        match self {
            Coupling::Ordered => "dependency order",
            Coupling::Jacobi => "Jacobi (one step)",
        }
    }
}

/// The margins of the outer loop under one coupling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OuterLoopMargins {
    /// The coupling analysed.
    pub coupling: Coupling,
    /// Gain margin (factor > 1 on the loop gain that makes the loop marginally stable; infinite
    /// when no locus crosses the positive real axis), and the frequency of that crossing (Hz).
    pub gain_margin: f64,
    /// Frequency of the gain-margin crossing (Hz; NaN when there is none).
    pub gain_margin_hz: f64,
    /// `min_w min_i |1 - lambda_i(w)|`.
    pub modulus_margin: f64,
    /// Frequency of the modulus margin (Hz).
    pub modulus_margin_hz: f64,
    /// Whether the closed loop's impulse response decays (a direct check of stability).
    pub closed_loop_decays: bool,
}

impl OuterLoopMargins {
    /// The gain margin in dB (`+inf` without a crossing).
    pub fn gain_margin_db(&self) -> f64 {
        20.0 * self.gain_margin.log10()
    }
}

/// Samples of the impulse responses (64 s at 1024 Hz: the frame's slowest mode, 2 % damped at
/// about 1.5 Hz, decays to e^-12 in that time).
const POINTS: usize = 1 << 16;

/// The three models of the benchmark loop, at rest.
struct Loop {
    controller: Controller,
    lab: Laboratory,
    ns: Structure,
    dt: f64,
}

impl Loop {
    fn new(controller: &ControllerParams, lab: &LabParams) -> Result<Self> {
        let dt = marths_benchmark::DT_S;
        if (controller.sample_time_s - dt).abs() > 1e-15 || controller.target_sample_time_s > dt {
            bail!("the outer-loop analysis runs the controller at the benchmark's 1/1024 s");
        }
        let lab = LabParams {
            noise: false,
            ..lab.clone()
        };
        // The loop as it runs once started: without the start-up fade of the reference, which
        // would hide the impulse of the first samples.
        let controller = ControllerParams {
            startup_s: 0.0,
            ..controller.clone()
        };
        Ok(Self {
            controller: Controller::design(&controller).map_err(anyhow::Error::msg)?,
            lab: Laboratory::new(&lab).map_err(anyhow::Error::msg)?,
            ns: Structure::new(FrameKind::Substructure, dt),
            dt,
        })
    }

    /// Runs `n` points; `target(k, r_k)` gives the controller's target at point k from the
    /// structure's target `r_k` of the same point (as read under the coupling). Returns every r_k.
    fn run(
        &mut self,
        coupling: Coupling,
        n: usize,
        mut target: impl FnMut(usize, [f64; 2]) -> [f64; 2],
    ) -> Result<Vec<[f64; 2]>> {
        let mut out = Vec::with_capacity(n);
        match coupling {
            Coupling::Ordered => {
                for k in 0..n {
                    let lab = self.lab.evaluate(&LabInputs::default());
                    let ns = self.ns.evaluate(0.0, lab.force);
                    let inputs = ControllerInputs::new(&target(k, ns.x_target_mm), &lab.x_meas);
                    let u = self.controller.evaluate(&inputs).u;
                    self.controller.step(&inputs);
                    self.lab
                        .step(&LabInputs { u: [u[0], u[1]] }, self.dt)
                        .map_err(anyhow::Error::msg)?;
                    self.ns.commit(0.0, lab.force);
                    out.push(ns.x_target_mm);
                }
            }
            Coupling::Jacobi => {
                // Outputs read after the previous step with the previous inputs.
                let mut c_in = ControllerInputs::default();
                let mut l_in = LabInputs::default();
                let mut force = InterfaceForce::default();
                let mut lab = self.lab.evaluate(&l_in);
                let mut ns = self.ns.evaluate(0.0, force);
                let mut u = self.controller.evaluate(&c_in).u;
                for k in 0..n {
                    c_in = ControllerInputs::new(&target(k, ns.x_target_mm), &lab.x_meas);
                    l_in = LabInputs { u: [u[0], u[1]] };
                    force = lab.force;
                    out.push(ns.x_target_mm);
                    self.controller.step(&c_in);
                    self.lab.step(&l_in, self.dt).map_err(anyhow::Error::msg)?;
                    self.ns.commit(0.0, force);
                    lab = self.lab.evaluate(&l_in);
                    ns = self.ns.evaluate(0.0, force);
                    // The target is not set again before this read: the controller holds it.
                    u = self
                        .controller
                        .evaluate_held(&c_in, [true; MAX_ACTUATORS])
                        .u;
                }
            }
        }
        Ok(out)
    }
}

/// The outer loop's margins for a controller and a plant (the laboratory's sensor noise is
/// switched off; everything else as given), under `coupling`.
pub fn outer_loop_margins(
    controller: &ControllerParams,
    lab: &LabParams,
    coupling: Coupling,
) -> Result<OuterLoopMargins> {
    // Impulses small enough for the coupler's kinematics to stay linear, large against rounding.
    const AMPLITUDE_MM: f64 = 1e-3;
    let mut h = [
        [vec![0.0; POINTS], vec![0.0; POINTS]],
        [vec![0.0; POINTS], vec![0.0; POINTS]],
    ];
    for j in 0..2 {
        let mut lp = Loop::new(controller, lab)?;
        // One point at rest first: the extrapolator fills its history with the first target it
        // sees (no start-up transient from zeros), which must be the rest state, not the impulse.
        let r = lp.run(coupling, POINTS + 1, |k, _| {
            let mut w = [0.0; 2];
            if k == 1 {
                w[j] = AMPLITUDE_MM;
            }
            w
        })?;
        for (k, rk) in r[1..].iter().enumerate() {
            for i in 0..2 {
                h[i][j][k] = rk[i] / AMPLITUDE_MM;
            }
        }
        if h.iter().flatten().flatten().any(|v| !v.is_finite()) {
            bail!(
                "the opened outer loop diverged: the inner loop (controller and plant) is unstable"
            );
        }
    }
    // L(e^{iw}) on the FFT grid, w_k = 2 pi k / POINTS, k = 1 ..= POINTS / 2.
    let spectra: Vec<Vec<(f64, f64)>> = h
        .iter()
        .flatten()
        .map(|x| crate::engine::stats::spectrum(x))
        .collect();
    let fs = marths_benchmark::FS_HZ;
    let hz = |k: usize| k as f64 * fs / POINTS as f64;
    let mut loci_prev: Option<[(f64, f64); 2]> = None;
    let mut gain_margin = f64::INFINITY;
    let mut gain_margin_hz = f64::NAN;
    let mut modulus_margin = f64::INFINITY;
    let mut modulus_margin_hz = 0.0;
    let bins = spectra[0]
        .iter()
        .zip(&spectra[1])
        .zip(&spectra[2])
        .zip(&spectra[3])
        .enumerate()
        .take(POINTS / 2 + 1)
        .skip(1);
    for (k, (((&l11, &l12), &l21), &l22)) in bins {
        let m = [l11, l12, l21, l22];
        let mut loci = eigenvalues_2x2(m);
        if let Some(prev) = loci_prev {
            // Follow each locus: keep the pairing that moves the eigenvalues least.
            let d = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
            if d(prev[0], loci[1]) + d(prev[1], loci[0]) < d(prev[0], loci[0]) + d(prev[1], loci[1])
            {
                loci.swap(0, 1);
            }
            for i in 0..2 {
                let (a, b) = (prev[i], loci[i]);
                if a.1.signum() != b.1.signum() && (a.1 != 0.0 || b.1 != 0.0) {
                    let s = a.1 / (a.1 - b.1);
                    let re = a.0 + s * (b.0 - a.0);
                    if re > 0.0 && 1.0 / re < gain_margin {
                        gain_margin = 1.0 / re;
                        gain_margin_hz = hz(k - 1) + s * (hz(k) - hz(k - 1));
                    }
                }
            }
        }
        for l in loci {
            let dist = (1.0 - l.0).hypot(l.1);
            if dist < modulus_margin {
                modulus_margin = dist;
                modulus_margin_hz = hz(k);
            }
        }
        loci_prev = Some(loci);
    }
    // Close the loop and kick it once: its response must die out.
    let mut lp = Loop::new(controller, lab)?;
    // A closed loop that grows until the plant refuses a non-finite or out-of-range state is
    // unstable: that is the finding, not an error.
    let closed = lp.run(coupling, POINTS, |k, r| {
        if k == 1 {
            [r[0] + AMPLITUDE_MM, r[1]]
        } else {
            r
        }
    });
    let energy = |s: &[[f64; 2]]| s.iter().map(|v| v[0] * v[0] + v[1] * v[1]).sum::<f64>();
    let closed_loop_decays = closed.is_ok_and(|r| {
        let q = r.len() / 4;
        let (first, last) = (energy(&r[..q]), energy(&r[3 * q..]));
        last.is_finite() && last < 1e-3 * first.max(f64::MIN_POSITIVE)
    });
    Ok(OuterLoopMargins {
        coupling,
        gain_margin,
        gain_margin_hz,
        modulus_margin,
        modulus_margin_hz,
        closed_loop_decays,
    })
}

/// The eigenvalues of the complex 2 x 2 matrix `[[a, b], [c, d]]` (row-major, (re, im) pairs).
fn eigenvalues_2x2(m: [(f64, f64); 4]) -> [(f64, f64); 2] {
    type C = nalgebra::Complex<f64>;
    let [a, b, c, d] = m.map(|(re, im)| C::new(re, im));
    let half_tr = (a + d) / 2.0;
    let det = a * d - b * c;
    let root = (half_tr * half_tr - det).sqrt();
    let (l1, l2) = (half_tr + root, half_tr - root);
    [(l1.re, l1.im), (l2.re, l2.im)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_a_triangular_matrix_are_its_diagonal() {
        let l = eigenvalues_2x2([(2.0, 1.0), (5.0, 0.0), (0.0, 0.0), (-1.0, 0.5)]);
        let mut got = [l[0], l[1]];
        got.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!((got[0].0 + 1.0).abs() < 1e-12 && (got[0].1 - 0.5).abs() < 1e-12);
        assert!((got[1].0 - 2.0).abs() < 1e-12 && (got[1].1 - 1.0).abs() < 1e-12);
    }
}

#[cfg(test)]
mod analysis_tests {
    use super::*;

    #[test]
    fn the_papers_extrapolation_under_jacobi_crosses_where_the_runs_chatter() {
        // `marths run --jacobi --controller rchp-lagrange` chatters at 413 Hz (its command's
        // spectrum peak); the analysis must put the critical crossing there, and find every
        // variant stable.
        let lab = LabParams::default();
        let lagrange = ControllerParams {
            pe_order: 3,
            pe_window: 0,
            ..Default::default()
        };
        let m = outer_loop_margins(&lagrange, &lab, Coupling::Jacobi).unwrap();
        assert!(m.closed_loop_decays, "{m:?}");
        assert!(
            (380.0..=450.0).contains(&m.gain_margin_hz) && m.gain_margin > 1.0,
            "{m:?}"
        );
        let ordered = outer_loop_margins(&lagrange, &lab, Coupling::Ordered).unwrap();
        assert!(ordered.gain_margin > m.gain_margin, "{ordered:?} vs {m:?}");
        let hinf = ControllerParams {
            mode: marths_controller_model::controller::Mode::HInfinity,
            ..Default::default()
        };
        for c in [Coupling::Ordered, Coupling::Jacobi] {
            let h = outer_loop_margins(&hinf, &lab, c).unwrap();
            let r = outer_loop_margins(&ControllerParams::default(), &lab, c).unwrap();
            assert!(h.closed_loop_decays && r.closed_loop_decays, "{h:?} {r:?}");
            assert!(
                h.gain_margin > r.gain_margin && r.gain_margin > 1.0,
                "{h:?} {r:?}"
            );
        }
        // The default extrapolation was chosen to keep at least the paper's margin under Jacobi.
        let r = outer_loop_margins(&ControllerParams::default(), &lab, Coupling::Jacobi).unwrap();
        assert!(r.gain_margin >= m.gain_margin, "{r:?} vs {m:?}");
    }
}
