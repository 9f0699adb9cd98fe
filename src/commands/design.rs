//! `marths design`: the RCHP design report for the benchmark's nominal plant (paper section 4).

use crate::engine::outer_loop::{Coupling, OuterLoopMargins, outer_loop_margins};
use crate::report::plot::{BLUE, GREEN, GREY, ORANGE, Panel, RED, Series, write_png};
use anyhow::{Context, Result};
use marths_control::analysis::{linear_grid, phase_delay, step_response};
use marths_control::discretize::{Method, c2d};
use marths_control::rchp::{DelayStats, RchpDesign, RchpSpec, diagonal_settling_times};
use marths_control::{Mat, StateSpace};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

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

/// The outer loop's margins ([`crate::engine::outer_loop`]) on the benchmark's nominal plant for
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

    /// The human-readable report, with the paper's numbers beside this design's.
    pub fn text(&self) -> String {
        let d = &self.design;
        let syn = &d.loop_shaping.synthesis;
        let ms = |v: f64| v * 1e3;
        let opt =
            |v: Option<f64>| v.map_or_else(|| "not settled".to_string(), |t| format!("{t:.5}"));
        let mut s = String::new();
        s +=
            "RCHP design for the maRTHS benchmark nominal plant (paper: Xie et al. 2025, sec. 4)\n";
        s += &format!(
            "  plant: {} states (minimal, balanced); shaped plant W2 G W1: {} states\n",
            d.loop_shaping.plant.nstates(),
            d.loop_shaping.shaped.nstates()
        );
        s += &format!(
            "  W1 = diag{:?}  W2 = diag{:?}\n",
            d.spec.weights.w1, d.spec.weights.w2
        );
        s += &format!(
            "  Riccati relative residuals: X {:.1e}, Z {:.1e}\n\n",
            syn.residual_x, syn.residual_z
        );
        let spec = &d.spec;
        let papers = spec.gamma_factor == 1.1
            && spec.pe_delay.iter().all(Option::is_none)
            && (spec.dt - 1.0 / 1024.0).abs() < 1e-15
            && spec.weights == marths_control::rchp::Weights::paper();
        if !papers {
            s += "  (the paper column is the paper's own design, gamma_factor 1.1 at 1/1024 s with its weights: it is not this design's target)\n";
        }
        s += &format!(
            "  {:<42} {:>12} {:>12}\n",
            "quantity", "this design", "paper"
        );
        let row = |s: &mut String, name: &str, v: String, p: &str| {
            *s += &format!("  {name:<42} {v:>12} {p:>12}\n")
        };
        row(
            &mut s,
            "gamma_min",
            format!("{:.4}", syn.gamma_min),
            "2.0445",
        );
        row(
            &mut s,
            &format!("gamma = {} gamma_min", d.spec.gamma_factor),
            format!("{:.4}", syn.gamma),
            "2.2489",
        );
        let paper_delay = ["4.4", "5.45"];
        let paper_ol = [("17.6", "63.4"), ("10.5", "24.7")];
        let paper_ts = [("0.00878", "0.238"), ("0.0121", "0.135")];
        let paper_ss = ["0.864", "0.926"];
        for i in 0..d.closed_loop_delay.len().min(2) {
            let a = i + 1;
            let cl = d.closed_loop_delay[i];
            let ol = self.open_loop_delay[i];
            row(
                &mut s,
                &format!("actuator {a}: closed-loop delay mean (ms)"),
                format!("{:.3}", ms(cl.mean)),
                paper_delay[i],
            );
            row(
                &mut s,
                &format!("actuator {a}: closed-loop delay range (ms)"),
                format!("{:.2}-{:.2}", ms(cl.min), ms(cl.max)),
                "constant",
            );
            row(
                &mut s,
                &format!("actuator {a}: open-loop delay range (ms)"),
                format!("{:.1}-{:.1}", ms(ol.min), ms(ol.max)),
                &format!("{}-{}", paper_ol[i].0, paper_ol[i].1),
            );
            row(
                &mut s,
                &format!("actuator {a}: 2 % settling, controlled (s)"),
                opt(self.settling_controlled[i]),
                paper_ts[i].0,
            );
            row(
                &mut s,
                &format!("actuator {a}: 2 % settling, open loop (s)"),
                opt(self.settling_open_loop[i]),
                paper_ts[i].1,
            );
            row(
                &mut s,
                &format!("actuator {a}: open-loop steady state"),
                format!("{:.4}", self.open_loop_steady_state[i]),
                paper_ss[i],
            );
            row(
                &mut s,
                &format!("actuator {a}: extrapolation tau (ms)"),
                format!("{:.3}", ms(d.tau[i])),
                paper_delay[i],
            );
            row(
                &mut s,
                &format!("actuator {a}: eta = tau / dt"),
                format!("{:.3}", d.eta[i]),
                ["4.506", "5.581"][i],
            );
        }
        s += "\n  The paper's eta are its rounded delays (4.4 ms, 5.45 ms) divided by dt: use them with\n  --pe-delay-ms 4.4 5.45 here, or the controller FMU's pe_delay_1 = 0.0044, pe_delay_2 = 0.00545 (seconds).\n";
        s += &format!(
            "  extrapolation: order {}, {} (reference = sum of c_k x d_(i-k), d_i the newest target)\n",
            spec.pe_order,
            if spec.pe_window <= spec.pe_order + 1 {
                format!(
                    "the Lagrange polynomial through the last {} targets",
                    spec.pe_order + 1
                )
            } else {
                format!("least squares over the last {} targets", spec.pe_window)
            }
        );
        for (i, c) in d.pe_coefficients.iter().enumerate() {
            let terms: Vec<String> = c
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    let sample = if k == 0 {
                        "d_i".to_string()
                    } else {
                        format!("d_(i-{k})")
                    };
                    format!("{:.4} {sample}", v)
                })
                .collect();
            s += &format!(
                "  actuator {}: {}\n",
                i + 1,
                terms.join(" + ").replace("+ -", "- ")
            );
        }
        for (i, c) in d.pe_coefficients.iter().enumerate() {
            let lagrange = marths_control::extrapolation::lagrange_coefficients(3, d.eta[i]);
            let norm = |c: &[f64]| c.iter().map(|x| x * x).sum::<f64>().sqrt();
            let nyquist =
                |c: &[f64]| marths_control::extrapolation::predictor_gain(c, std::f64::consts::PI);
            let paper = if c == &lagrange {
                " (the paper's cubic)".to_string()
            } else {
                format!(
                    " (the paper's cubic: {:.1}, {:.1})",
                    norm(&lagrange),
                    nyquist(&lagrange)
                )
            };
            s += &format!(
                "  actuator {}: noise gain sqrt(sum c_k^2) {:.2}, gain at Nyquist {:.2}{paper}\n",
                i + 1,
                norm(c),
                nyquist(c),
            );
        }
        s
    }

    /// The outer-loop margins as a table (empty when they were not computed).
    pub fn outer_loop_text(&self) -> String {
        if self.outer_loop.is_empty() {
            return String::new();
        }
        let mut s = String::from(
            "\nOuter loop through the numerical substructure (nominal plant, linearised, cut at the controller's target):\n",
        );
        s += &format!(
            "  {:<40} {:<18} {:>20} {:>22} {:>7}\n",
            "controller", "coupling", "gain margin", "modulus margin", "stable"
        );
        for (name, m) in &self.outer_loop {
            let gm = if m.gain_margin.is_finite() {
                format!("{:.1} dB at {:.0} Hz", m.gain_margin_db(), m.gain_margin_hz)
            } else {
                "no crossing".to_string()
            };
            s += &format!(
                "  {:<40} {:<18} {:>20} {:>22} {:>7}\n",
                name,
                m.coupling.label(),
                gm,
                format!("{:.3} at {:.0} Hz", m.modulus_margin, m.modulus_margin_hz),
                if m.closed_loop_decays { "yes" } else { "NO" }
            );
        }
        s += "  (gain margin: the factor on the loop gain that makes it marginally stable; modulus margin:\n   min |1 - lambda(L)|, the inverse of the largest amplification of a disturbance in the loop)\n";
        s
    }

    /// Writes the design figures (PNG) into `dir`.
    pub fn write_figures(&self, dir: &Path) -> Result<Vec<std::path::PathBuf>> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let d = &self.design;
        let ls = &d.loop_shaping;
        let mut written = Vec::new();
        // Singular values of S, T and GK (paper Fig. 6).
        let w: Vec<f64> = (0..=400)
            .map(|k| 10f64.powf(-1.0 + 5.0 * k as f64 / 400.0))
            .collect();
        let sv = |sys: &StateSpace, idx: usize| -> Vec<(f64, f64)> {
            w.iter()
                .map(|&wk| (wk, 20.0 * sys.sigma(wk)[idx].log10()))
                .collect()
        };
        let (s_sys, t_sys, gk) = (
            ls.sensitivity()?,
            ls.complementary_sensitivity()?,
            ls.loop_gain()?,
        );
        let panel = Panel::new(
            "Singular values of S, T and GK",
            "frequency (rad/s)",
            "singular value (dB)",
            vec![
                Series::new("GK max", sv(&gk, 0), BLUE),
                Series::new("GK min", sv(&gk, 1), BLUE).dashed(),
                Series::new("S max", sv(&s_sys, 0), ORANGE),
                Series::new("S min", sv(&s_sys, 1), ORANGE).dashed(),
                Series::new("T max", sv(&t_sys, 0), GREEN),
                Series::new("T min", sv(&t_sys, 1), GREEN).dashed(),
            ],
        )
        .log_x();
        let path = dir.join("singular_values.png");
        write_png(&path, 900, 600, 1, 1, &[panel])?;
        written.push(path);
        // Step responses with and without the controller (paper Fig. 7).
        let h = 1e-4;
        let mut panels = Vec::new();
        for i in 0..2 {
            for j in 0..2 {
                let (t, y_cl) = step_response(&t_sys, j, 0.3, h)?;
                let (_, y_ol) = step_response(&ls.plant, j, 0.3, h)?;
                panels.push(Panel::new(
                    format!("input {} -> output {}", j + 1, i + 1),
                    "time (s)",
                    "displacement (mm per mm)",
                    vec![
                        Series::new(
                            "H-inf loop shaping",
                            t.iter().copied().zip(y_cl[i].iter().copied()).collect(),
                            BLUE,
                        ),
                        Series::new(
                            "uncontrolled",
                            t.iter().copied().zip(y_ol[i].iter().copied()).collect(),
                            RED,
                        )
                        .dashed(),
                    ],
                ));
            }
        }
        let path = dir.join("step_responses.png");
        write_png(&path, 1100, 800, 2, 2, &panels)?;
        written.push(path);
        // Delay versus frequency (paper Fig. 9), continuous and sampled.
        let grid = linear_grid(d.spec.delay_band, d.spec.delay_points);
        let mut panels = Vec::new();
        for i in 0..2 {
            let ms = |v: Vec<f64>| {
                grid.iter()
                    .copied()
                    .zip(v.into_iter().map(|x| x * 1e3))
                    .collect::<Vec<_>>()
            };
            panels.push(Panel::new(
                format!("actuator {}: delay -phase(T_ii)/w", i + 1),
                "frequency (rad/s)",
                "delay (ms)",
                vec![
                    Series::new(
                        "controlled, continuous",
                        ms(phase_delay(&t_sys, i, i, &grid)),
                        BLUE,
                    ),
                    Series::new(
                        "controlled, digital at 1024 Hz",
                        ms(phase_delay(&self.sampled_closed_loop, i, i, &grid)),
                        GREEN,
                    )
                    .dashed(),
                    Series::new(
                        "uncontrolled",
                        ms(phase_delay(&ls.plant, i, i, &grid)),
                        GREY,
                    ),
                ],
            ));
        }
        let path = dir.join("delay_vs_frequency.png");
        write_png(&path, 1100, 450, 1, 2, &panels)?;
        written.push(path);
        Ok(written)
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

// ---- the command ----

/// The arguments of `marths design`.
#[derive(clap::Args)]
pub struct DesignArgs {
    /// Write the full design (matrices included) as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the design figures (PNG) into this folder.
    #[arg(long, value_name = "DIR")]
    figures: Option<PathBuf>,
    /// gamma = gamma_factor * gamma_min (must be > 1).
    #[arg(long, default_value_t = 1.1)]
    gamma_factor: f64,
    /// Controller sample time in seconds.
    #[arg(long, default_value_t = marths_benchmark::DT_S)]
    dt: f64,
    /// Controller discretisation.
    #[arg(long, value_enum, default_value_t = Discretisation::Tustin)]
    method: Discretisation,
    /// Extrapolation horizons in ms for actuators 1 and 2 (default: the designed loop's own delays).
    #[arg(long, value_name = "MS", num_args = 2)]
    pe_delay_ms: Option<Vec<f64>>,
    /// Order of the extrapolating polynomial (the controller FMU's pe_order; 0: no extrapolation).
    #[arg(long, value_name = "P", default_value_t = marths_controller_model::controller::DEFAULT_PE_ORDER)]
    pe_order: usize,
    /// Target samples the extrapolating polynomial is least-squares fitted to (the controller FMU's
    /// pe_window); up to pe_order + 1 (0 included): the paper's Lagrange polynomial (eq. 17 for the cubic).
    #[arg(long, value_name = "N", default_value_t = marths_controller_model::controller::DEFAULT_PE_WINDOW)]
    pe_window: usize,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Discretisation {
    Tustin,
    Zoh,
}

/// `marths design`.
pub fn main(args: DesignArgs) -> Result<()> {
    let mut spec = RchpSpec::paper(args.dt);
    spec.gamma_factor = args.gamma_factor;
    spec.method = match args.method {
        Discretisation::Tustin => Method::Tustin,
        Discretisation::Zoh => Method::Zoh,
    };
    if let Some(ms) = &args.pe_delay_ms {
        spec.pe_delay = ms.iter().map(|v| Some(v * 1e-3)).collect();
    }
    spec.pe_window = args.pe_window;
    spec.pe_order = args.pe_order;
    let plant = marths_controller_model::design::benchmark_plant_ss();
    let mut report = DesignReport::new(&plant, &spec)?;
    print!("{}", report.text());
    if (args.dt - marths_benchmark::DT_S).abs() < 1e-15 {
        let controller = marths_controller_model::controller::ControllerParams {
            gamma_factor: args.gamma_factor,
            pe_window: args.pe_window,
            pe_order: args.pe_order,
            pe_delay_s: args
                .pe_delay_ms
                .as_ref()
                .map_or([0.0; 2], |ms| [ms[0] * 1e-3, ms[1] * 1e-3]),
            ..Default::default()
        };
        report.outer_loop = outer_loop_table(&controller)?;
        print!("{}", report.outer_loop_text());
    } else {
        println!(
            "\n  (the outer-loop margins are analysed for the benchmark's 1/1024 s controller only)"
        );
    }
    if let Some(path) = args.json {
        let text = serde_json::to_string_pretty(&report.to_json())?;
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        println!("design written to {}", path.display());
    }
    if let Some(dir) = args.figures {
        for p in report.write_figures(&dir)? {
            println!("figure written to {}", p.display());
        }
    }
    Ok(())
}
