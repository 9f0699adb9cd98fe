//! The RCHP design analysis for the benchmark's nominal plant (paper section 4): the design, its
//! delays, settling times and steady state, the outer loop's margins, as data
//! ([`DesignReport`]); `crate::report::design` writes its text and figures.

use crate::benchmark::outer_loop::{Coupling, OuterLoopMargins, outer_loop_margins};
use anyhow::{Context, Result};
use marths_control::analysis::linear_grid;
use marths_control::discretize::{Method, c2d};
use marths_control::rchp::{DelayStats, RchpDesign, RchpSpec, diagonal_settling_times};
use marths_control::{Mat, StateSpace};
use serde_json::{Value, json};

/// Step for the settling-time analysis (s): the paper's 0.00878 s needs a grid much finer than
/// 1/1024 s (on the 1/1024 s grid the same definition gives 0.0078 s).
pub const SETTLING_STEP_S: f64 = 1e-5;
/// Window of the settling-time analysis (s).
pub const SETTLING_WINDOW_S: f64 = 1.5;

/// The design and everything the report shows.
pub struct DesignReport {
    /// The RCHP design: loop shaping, discrete controller, closed-loop delays and extrapolation.
    pub design: RchpDesign,
    /// Delay statistics of the plant's diagonal without control, over the same band (s; for the
    /// benchmark 17.3-63.4 ms and 10.5-24.7 ms, docs/benchmark.md "Delay and extrapolation").
    pub open_loop_delay: Vec<DelayStats>,
    /// 2 % settling time of each diagonal step response of the continuous closed loop `T` (s;
    /// `None` if it does not settle within [`SETTLING_WINDOW_S`]).
    pub settling_controlled: Vec<Option<f64>>,
    /// 2 % settling time of each diagonal step response of the plant alone (s; `None` as above).
    pub settling_open_loop: Vec<Option<f64>>,
    /// Static gain H_ii(0) of each diagonal entry of the plant (mm/mm; 0.864 and 0.926 for the
    /// benchmark).
    pub open_loop_steady_state: Vec<f64>,
    /// `T = (I + GK)^-1 GK` with the controller discretised (Tustin) and the plant by zero-order
    /// hold, at the controller's sample time.
    pub sampled_closed_loop: StateSpace,
    /// The outer loop's margins on the nominal plant (see [`outer_loop_table`]); empty until
    /// computed.
    pub outer_loop: Vec<(String, OuterLoopMargins)>,
}

/// The outer loop's margins ([`crate::benchmark::outer_loop`]) on the benchmark's nominal plant for
/// `controller` (RCHP) and for the paper's Lagrange extrapolation (`pe_window` = 0) with the same
/// loop shaping, each under dependency order and Jacobi coupling.
pub fn outer_loop_table(
    controller: &marths_controller_model::controller::ControllerParams,
) -> Result<Vec<(String, OuterLoopMargins)>> {
    let lab = marths_plant_model::laboratory::LabParams::default();
    let mut variants = vec![(
        format!(
            "RCHP, pe_order = {}, pe_window = {}",
            controller.pe_order, controller.pe_window
        ),
        controller.clone(),
    )];
    if controller.pe_order != 3 || controller.pe_window > 4 {
        variants.push((
            "RCHP, paper's Lagrange cubic".to_string(),
            marths_controller_model::controller::ControllerParams {
                pe_order: 3,
                pe_window: 0,
                ..controller.clone()
            },
        ));
    }
    variants.push((
        "H-infinity alone".to_string(),
        marths_controller_model::controller::ControllerParams {
            mode: marths_controller_model::controller::Mode::HInfinity,
            ..controller.clone()
        },
    ));
    let mut out = Vec::new();
    for (name, params) in variants {
        for coupling in [Coupling::Ordered, Coupling::Jacobi] {
            out.push((name.clone(), outer_loop_margins(&params, &lab, coupling)?));
        }
    }
    Ok(out)
}

impl DesignReport {
    /// Designs the controller for `plant` with `spec` and computes what the report shows; `Err`
    /// when the design fails or the sampled closed loop is unstable.
    pub fn new(plant: &StateSpace, spec: &RchpSpec) -> Result<Self> {
        let design = RchpDesign::new(plant, spec).context("RCHP design failed")?;
        let t = design.loop_shaping.complementary_sensitivity()?;
        let settling_controlled = diagonal_settling_times(&t, SETTLING_WINDOW_S, SETTLING_STEP_S)?;
        let settling_open_loop =
            diagonal_settling_times(plant, SETTLING_WINDOW_S, SETTLING_STEP_S)?;
        let dc = plant.dc_gain()?;
        let open_loop_steady_state = (0..plant.ninputs()).map(|i| dc[(i, i)]).collect();
        let gd = c2d(plant, spec.dt, Method::Zoh)?;
        let kd = design.discrete.to_state_space()?;
        let p = plant.noutputs();
        let sampled_closed_loop = kd.series(&gd)?.feedback(
            &StateSpace::gain(Mat::identity(p, p)).with_sample_time(spec.dt),
            -1.0,
        )?;
        if !sampled_closed_loop.is_stable() {
            anyhow::bail!(
                "the sampled closed loop (digital controller at {} s, ZOH plant) is unstable",
                spec.dt
            );
        }
        let open_loop_delay = design.open_loop_delay();
        Ok(Self {
            design,
            open_loop_delay,
            settling_controlled,
            settling_open_loop,
            open_loop_steady_state,
            sampled_closed_loop,
            outer_loop: Vec::new(),
        })
    }

    /// The machine-readable report (schema documented in README, checked by tests/python/test_design.py).
    pub fn to_json(&self) -> Value {
        let d = &self.design;
        let spec = &d.spec;
        let syn = &d.loop_shaping.synthesis;
        let stats = |v: &[DelayStats]| {
            json!({
                "mean": v.iter().map(|s| s.mean).collect::<Vec<_>>(),
                "min": v.iter().map(|s| s.min).collect::<Vec<_>>(),
                "max": v.iter().map(|s| s.max).collect::<Vec<_>>(),
            })
        };
        let kd = d
            .discrete
            .to_state_space()
            .expect("cascade of compatible blocks");
        let mut kd_json = ss_json(&kd);
        kd_json["dt"] = json!(spec.dt);
        kd_json["method"] = json!(match spec.method {
            Method::Tustin => "tustin",
            Method::Zoh => "zoh",
        });
        json!({
            "dt": spec.dt,
            "w1": spec.weights.w1,
            "w2": spec.weights.w2,
            "gamma_factor": spec.gamma_factor,
            "gamma_min": syn.gamma_min,
            "gamma": syn.gamma,
            "riccati_relative_residual": {"x": syn.residual_x, "z": syn.residual_z},
            "plant": ss_json(&d.loop_shaping.plant),
            "shaped_plant": ss_json(&d.loop_shaping.shaped),
            "controller": ss_json(&d.loop_shaping.controller),
            "controller_discrete": kd_json,
            "delay_band_rad_s": spec.delay_band,
            "delay_grid_rad_s": linear_grid(spec.delay_band, spec.delay_points),
            "closed_loop_delay_s": stats(&d.closed_loop_delay),
            "open_loop_delay_s": stats(&self.open_loop_delay),
            "settling_time_2pct_s": {"controlled": self.settling_controlled, "open_loop": self.settling_open_loop},
            "open_loop_steady_state": self.open_loop_steady_state,
            "tau_s": d.tau,
            "eta": d.eta,
            "pe_order": spec.pe_order,
            "pe_window": spec.pe_window,
            "pe_coefficients": d.pe_coefficients,
            "outer_loop_margins": self.outer_loop.iter().map(|(name, m)| json!({
                "controller": name,
                "coupling": m.coupling.label(),
                "gain_margin": if m.gain_margin.is_finite() { json!(m.gain_margin) } else { Value::Null },
                "gain_margin_hz": if m.gain_margin_hz.is_finite() { json!(m.gain_margin_hz) } else { Value::Null },
                "modulus_margin": m.modulus_margin,
                "modulus_margin_hz": m.modulus_margin_hz,
                "closed_loop_decays": m.closed_loop_decays,
            })).collect::<Vec<_>>(),
        })
    }
}

/// A state-space system as `{"a", "b", "c", "d"}` (rows of numbers).
pub fn ss_json(sys: &StateSpace) -> Value {
    let m = |m: &Mat| {
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    json!({"a": m(&sys.a), "b": m(&sys.b), "c": m(&sys.c), "d": m(&sys.d)})
}
