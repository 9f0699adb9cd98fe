//! The text of an RCHP design for a rig file (`marths design --plant`); the words are in
//! `templates/rig_design.txt`.

use crate::report::template::{Context, render};
use anyhow::Result;
use marths_rig::{Rig, RigDesign};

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
