//! The text, `report.md` and figures of an RCHP design for a rig file (`marths design --plant`);
//! the words are in `templates/rig_design.txt` and `templates/rig_report.md`.

use crate::report::plot::{
    BLUE, GREEN, GREY, ORANGE, Panel, Series, step_response_panels, write_png,
};
use crate::report::template::{Context, render};
use anyhow::{Context as _, Result};
use marths_control::StateSpace;
use marths_control::analysis::{linear_grid, phase_delay};
use marths_rig::{Rig, RigDesign};
use std::path::{Path, PathBuf};

const RIG_DESIGN: &str = include_str!("templates/rig_design.txt");

/// The human-readable design report of `rig`.
pub fn text(rig: &Rig, d: &RigDesign) -> Result<String> {
    let w = &rig.spec.weights;
    let channels = (0..rig.actuators)
        .map(|i| {
            let [b1, b0, a0] = w.w1[i];
            let [c1, d1] = w.w2[i];
            Context::new()
                .text("actuator", i + 1)
                .text("actuator_col", format!("{:>8}", i + 1))
                .text("b1", format!("{b1:.5}"))
                .text("b0", format!("{b0:.5}"))
                .text("a0", a0)
                .text("c1", c1)
                .text("d1", d1)
                .text("delay", format!("{:>10.3}", d.delay[i] * 1e3))
                .text("eta", format!("{:>13.3}", d.eta[i]))
                .text(
                    "settling",
                    format!(
                        "{:>16}",
                        d.settling[i]
                            .map_or_else(|| "not settled".to_string(), |t| format!("{t:.4}"))
                    ),
                )
                .text("interaction", format!("{:>21.4}", d.interaction[i]))
        })
        .collect();
    let weights_from = match rig.crossover_multiple {
        None => "from the rig file".to_string(),
        Some(k) => format!(
            "the default rule (docs/rig-file.md): crossover {k:.3} x each actuator's bandwidth, the fastest with gamma_min <= {}",
            marths_rig::DEFAULT_GAMMA_MIN_TARGET
        ),
    };
    let context = Context::new()
        .text("name", &rig.name)
        .text("file", rig.file.display())
        .text("description", &rig.description)
        .text("actuators", rig.actuators)
        .text("command_unit", &rig.units.command)
        .text("displacement_unit", &rig.units.displacement)
        .text("plant_states", rig.plant.nstates())
        .text("sample_time", rig.sample_time)
        .text("target_sample_time", rig.target_sample_time)
        .list(
            "notes",
            rig.notes
                .iter()
                .map(|n| Context::new().text("note", n))
                .collect(),
        )
        .text("weights_from", weights_from)
        .list("channels", channels)
        .text("gamma_min", format!("{:.4}", d.gamma_min))
        .text("epsilon", format!("{:.3}", 1.0 / d.gamma_min))
        .text("gamma_factor", rig.spec.gamma_factor)
        .text("gamma", format!("{:.4}", d.gamma))
        .text("abscissa", format!("{:.3}", d.closed_loop_abscissa))
        .text("pe_order", rig.spec.pe_order)
        .text("pe_window", rig.spec.pe_window);
    render("rig_design.txt", RIG_DESIGN, &context)
}

/// `report.md` of a rig's design: the design text, the stability margins, the files written and
/// the figures.
pub fn markdown(
    rig: &Rig,
    d: &RigDesign,
    files: &[PathBuf],
    figures: &[PathBuf],
) -> Result<String> {
    let name = |p: &PathBuf| {
        p.file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
    };
    let context = Context::new()
        .text("name", &rig.name)
        .text("text", text(rig, d)?.trim_end())
        .text("gamma_min", format!("{:.5}", d.gamma_min))
        .text("epsilon_max", format!("{:.4}", 1.0 / d.gamma_min))
        .text("epsilon", format!("{:.4}", 1.0 / d.gamma))
        .text("abscissa", format!("{:.3}", d.closed_loop_abscissa))
        .list(
            "files",
            files
                .iter()
                .map(|p| Context::new().text("file", name(p)))
                .collect(),
        )
        .list(
            "figures",
            figures
                .iter()
                .map(|p| Context::new().text("figure", name(p)))
                .collect(),
        );
    render("rig_report.md", RIG_REPORT, &context)
}

const RIG_REPORT: &str = include_str!("templates/rig_report.md");

/// The design figures of a rig into `dir`: the singular values of the shaped loop with S and T,
/// each channel's closed loop T_ii (magnitude and delay), and the step responses of the closed
/// loop against the uncontrolled plant. Returns the files written.
pub fn write_figures(d: &RigDesign, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let ls = &d.design.loop_shaping;
    let n = ls.plant.ninputs();
    let mut written = Vec::new();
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
    let mut series = Vec::new();
    for (label, sys, colour) in [
        ("GK", &gk, BLUE),
        ("S", &s_sys, ORANGE),
        ("T", &t_sys, GREEN),
    ] {
        series.push(Series::new(format!("{label} max"), sv(sys, 0), colour));
        if n > 1 {
            series.push(Series::new(format!("{label} min"), sv(sys, n - 1), colour).dashed());
        }
    }
    let panel = Panel::new(
        "Singular values of the loop GK, S and T",
        "frequency (rad/s)",
        "singular value (dB)",
        series,
    )
    .log_x();
    let path = dir.join("singular_values.png");
    write_png(&path, 900, 600, 1, 1, &[panel])?;
    written.push(path);
    // Each channel's closed loop: |T_ii| and its delay -phase(T_ii)/w.
    let mut panels = Vec::new();
    for i in 0..n {
        let mag = w
            .iter()
            .map(|&wk| (wk, 20.0 * t_sys.freqresp(wk)[(i, i)].norm().log10()))
            .collect();
        panels.push(
            Panel::new(
                format!("actuator {}: |T_{}{}|", i + 1, i + 1, i + 1),
                "frequency (rad/s)",
                "magnitude (dB)",
                vec![Series::new("closed loop", mag, BLUE)],
            )
            .log_x(),
        );
    }
    let grid = linear_grid(d.design.spec.delay_band, d.design.spec.delay_points);
    for i in 0..n {
        let ms = phase_delay(&t_sys, i, i, &grid)
            .into_iter()
            .zip(&grid)
            .map(|(x, &wk)| (wk, x * 1e3))
            .collect();
        let open = phase_delay(&ls.plant, i, i, &grid)
            .into_iter()
            .zip(&grid)
            .map(|(x, &wk)| (wk, x * 1e3))
            .collect();
        panels.push(Panel::new(
            format!("actuator {}: delay -phase(T_ii)/w", i + 1),
            "frequency (rad/s)",
            "delay (ms)",
            vec![
                Series::new("controlled", ms, BLUE),
                Series::new("uncontrolled", open, GREY),
            ],
        ));
    }
    let path = dir.join("closed_loop.png");
    write_png(&path, 450 * n as u32 + 200, 800, 2, n, &panels)?;
    written.push(path);
    // Step responses: input j -> output i.
    let t_end = d.settling.iter().flatten().fold(0.1_f64, |a, &b| a.max(b)) * 2.0;
    let h = (t_end / 3000.0).max(1e-5);
    let panels = step_response_panels(
        &t_sys,
        &ls.plant,
        t_end,
        h,
        |i, j| format!("command {} -> displacement {}", j + 1, i + 1),
        "response to a unit step",
        "RCHP feedback",
    )?;
    let path = dir.join("step_responses.png");
    let side = (350 * n as u32 + 150).min(2400);
    write_png(&path, side, side * 3 / 4 + 100, n, n, &panels)?;
    written.push(path);
    Ok(written)
}
