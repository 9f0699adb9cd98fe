//! The text and the figures of the RCHP design ([`DesignReport`]): `marths design` prints the
//! text, the reproduction report quotes it. The words are in `templates/design.txt` and
//! `templates/outer_loop.txt`.

use crate::ops::design::DesignReport;
use crate::report::plot::{
    BLUE, GREEN, GREY, ORANGE, Panel, Series, step_response_panels, write_png,
};
use crate::report::template::{Context, render};
use anyhow::{Context as _, Result};
use marths_control::StateSpace;
use marths_control::analysis::{linear_grid, phase_delay};
use std::path::{Path, PathBuf};

const DESIGN: &str = include_str!("templates/design.txt");
const OUTER_LOOP: &str = include_str!("templates/outer_loop.txt");

/// One row of the design table: quantity, this design's value, the paper's.
fn row(quantity: &str, this: String, paper: &str) -> Context {
    Context::new()
        .text("quantity", format!("{quantity:<42}"))
        .text("this", format!("{this:>12}"))
        .text("paper", format!("{paper:>12}"))
}

/// The human-readable report, with the paper's numbers beside this design's.
pub fn text(report: &DesignReport) -> Result<String> {
    let d = &report.design;
    let syn = &d.loop_shaping.synthesis;
    let spec = &d.spec;
    let ms = |v: f64| v * 1e3;
    let opt = |v: Option<f64>| v.map_or_else(|| "not settled".to_string(), |t| format!("{t:.5}"));
    let papers = spec.gamma_factor == 1.1
        && spec.pe_delay.iter().all(Option::is_none)
        && (spec.dt - 1.0 / 1024.0).abs() < 1e-15
        && spec.weights == marths_control::rchp::Weights::paper();
    let mut rows = vec![
        row("quantity", "this design".into(), "paper"),
        row("gamma_min", format!("{:.4}", syn.gamma_min), "2.0445"),
        row(
            &format!("gamma = {} gamma_min", spec.gamma_factor),
            format!("{:.4}", syn.gamma),
            "2.2489",
        ),
    ];
    let paper_delay = ["4.4", "5.45"];
    let paper_ol = [("17.6", "63.4"), ("10.5", "24.7")];
    let paper_ts = [("0.00878", "0.238"), ("0.0121", "0.135")];
    let paper_ss = ["0.864", "0.926"];
    for i in 0..d.closed_loop_delay.len().min(2) {
        let a = i + 1;
        let cl = d.closed_loop_delay[i];
        let ol = report.open_loop_delay[i];
        rows.extend([
            row(
                &format!("actuator {a}: closed-loop delay mean (ms)"),
                format!("{:.3}", ms(cl.mean)),
                paper_delay[i],
            ),
            row(
                &format!("actuator {a}: closed-loop delay range (ms)"),
                format!("{:.2}-{:.2}", ms(cl.min), ms(cl.max)),
                "constant",
            ),
            row(
                &format!("actuator {a}: open-loop delay range (ms)"),
                format!("{:.1}-{:.1}", ms(ol.min), ms(ol.max)),
                &format!("{}-{}", paper_ol[i].0, paper_ol[i].1),
            ),
            row(
                &format!("actuator {a}: 2 % settling, controlled (s)"),
                opt(report.settling_controlled[i]),
                paper_ts[i].0,
            ),
            row(
                &format!("actuator {a}: 2 % settling, open loop (s)"),
                opt(report.settling_open_loop[i]),
                paper_ts[i].1,
            ),
            row(
                &format!("actuator {a}: open-loop steady state"),
                format!("{:.4}", report.open_loop_steady_state[i]),
                paper_ss[i],
            ),
            row(
                &format!("actuator {a}: extrapolation tau (ms)"),
                format!("{:.3}", ms(d.tau[i])),
                paper_delay[i],
            ),
            row(
                &format!("actuator {a}: eta = tau / dt"),
                format!("{:.3}", d.eta[i]),
                ["4.506", "5.581"][i],
            ),
        ]);
    }
    let fit = if spec.pe_window <= spec.pe_order + 1 {
        format!(
            "the Lagrange polynomial through the last {} targets",
            spec.pe_order + 1
        )
    } else {
        format!("least squares over the last {} targets", spec.pe_window)
    };
    let coefficients = d
        .pe_coefficients
        .iter()
        .enumerate()
        .map(|(i, c)| {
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
            Context::new()
                .text("actuator", i + 1)
                .text("terms", terms.join(" + ").replace("+ -", "- "))
        })
        .collect();
    let norm = |c: &[f64]| c.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nyquist =
        |c: &[f64]| marths_control::extrapolation::predictor_gain(c, std::f64::consts::PI);
    let gains = d
        .pe_coefficients
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let lagrange = marths_control::extrapolation::lagrange_coefficients(3, d.eta[i]);
            let paper = if c == &lagrange {
                " (the paper's cubic)".to_string()
            } else {
                format!(
                    " (the paper's cubic: {:.1}, {:.1})",
                    norm(&lagrange),
                    nyquist(&lagrange)
                )
            };
            Context::new()
                .text("actuator", i + 1)
                .text("norm", format!("{:.2}", norm(c)))
                .text("nyquist", format!("{:.2}", nyquist(c)))
                .text("paper", paper)
        })
        .collect();
    let context = Context::new()
        .text("plant_states", d.loop_shaping.plant.nstates())
        .text("shaped_states", d.loop_shaping.shaped.nstates())
        .text("w1", format!("{:?}", spec.weights.w1))
        .text("w2", format!("{:?}", spec.weights.w2))
        .text("residual_x", format!("{:.1e}", syn.residual_x))
        .text("residual_z", format!("{:.1e}", syn.residual_z))
        .flag("papers", papers)
        .list("rows", rows)
        .text("pe_order", spec.pe_order)
        .text("fit", fit)
        .list("coefficients", coefficients)
        .list("gains", gains);
    render("design.txt", DESIGN, &context)
}

/// The outer-loop margins as a table, or a note that they were not analysed (they are for the
/// benchmark's 1/1024 s controller only).
pub fn outer_loop_text(report: &DesignReport) -> Result<String> {
    let line = |c: &str, coupling: &str, gm: String, mm: String, stable: &str| {
        Context::new()
            .text("controller", format!("{c:<40}"))
            .text("coupling", format!("{coupling:<18}"))
            .text("gain_margin", format!("{gm:>20}"))
            .text("modulus_margin", format!("{mm:>22}"))
            .text("stable", format!("{stable:>7}"))
    };
    let mut rows = vec![line(
        "controller",
        "coupling",
        "gain margin".into(),
        "modulus margin".into(),
        "stable",
    )];
    for (name, m) in &report.outer_loop {
        let gm = if m.gain_margin.is_finite() {
            format!("{:.1} dB at {:.0} Hz", m.gain_margin_db(), m.gain_margin_hz)
        } else {
            "no crossing".to_string()
        };
        rows.push(line(
            name,
            m.coupling.label(),
            gm,
            format!("{:.3} at {:.0} Hz", m.modulus_margin, m.modulus_margin_hz),
            if m.closed_loop_decays { "yes" } else { "NO" },
        ));
    }
    let context = Context::new()
        .flag("analysed", !report.outer_loop.is_empty())
        .list("rows", rows);
    render("outer_loop.txt", OUTER_LOOP, &context)
}

/// Writes the design figures (PNG) into `dir`.
pub fn write_figures(report: &DesignReport, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let d = &report.design;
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
    let panels = step_response_panels(
        &t_sys,
        &ls.plant,
        0.3,
        h,
        |i, j| format!("input {} -> output {}", j + 1, i + 1),
        "displacement (mm per mm)",
        "H-inf loop shaping",
    )?;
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
                    ms(phase_delay(&report.sampled_closed_loop, i, i, &grid)),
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

#[cfg(test)]
mod tests {
    #[test]
    fn templates_parse() {
        for (name, text) in [
            ("design.txt", super::DESIGN),
            ("outer_loop.txt", super::OUTER_LOOP),
        ] {
            crate::report::template::Template::parse(name, text).unwrap();
        }
    }
}
