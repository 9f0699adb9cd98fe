//! What `marths run` prints: the record, what ran, the criteria, realizability and where the
//! results went, from the data of [`crate::ops::run`].

use crate::ops::run::{Evaluation, Ran, RecordInfo};
use marths_fmi2::readable;
use std::path::PathBuf;

/// The record's duration, peak and scale, and warnings when it looks like the wrong units (over
/// an hour: times in ms?; a peak above 5 g: accelerations in mm/s^2 or g-scaled twice?).
pub fn record(r: &RecordInfo) -> (String, Vec<String>) {
    let line = format!(
        "record {}: {} s, peak {:.4} m/s2, scaled by {} to {:.4} m/s2\n",
        r.name,
        readable(r.end_s),
        r.pga,
        readable(r.scale),
        r.pga * r.scale
    );
    let mut warnings = Vec::new();
    if r.end_s > 3600.0 {
        warnings.push(format!(
            "warning: the record lasts {} s (over an hour): are its times in seconds?",
            readable(r.end_s)
        ));
    }
    if r.pga * r.scale > 5.0 * 9.81 {
        warnings.push(format!(
            "warning: the scaled peak is {} m/s2 (over 5 g): are the accelerations in m/s2, and is --scale meant?",
            readable(r.pga * r.scale)
        ));
    }
    (line, warnings)
}

/// What ran (controller, record, plant, noise, estimator, rate, speed) and the `--set` values
/// read back, with a warning for each controller parameter its mode ignores.
pub fn what_ran(ran: &Ran) -> (String, Vec<String>) {
    let dt = marths_benchmark::DT_S;
    let plant = match (ran.uncertain, ran.plant_seed) {
        (Some(true), Some(seed)) => format!(", uncertain plant (seed {seed})"),
        (Some(false), _) => ", nominal plant".to_string(),
        _ => String::new(),
    };
    let noise = match (ran.noise, ran.noise_seed) {
        (Some(true), Some(seed)) => format!(", noise seed {seed}"),
        (Some(false), _) => ", no noise".to_string(),
        _ => String::new(),
    };
    let estimator = match ran.estimator {
        Some(1) => ", Kalman estimator",
        _ => "",
    };
    let rate = ran
        .controller_rate_hz
        .map_or_else(String::new, |hz| format!(", controller at {hz} Hz"));
    let points = ran.points;
    let sim_s = (points - 1) as f64 * dt;
    let mut s = format!(
        "{} on {} (x {}){plant}{noise}{estimator}{rate}, {points} point{} in {:.2} s ({:.0}x faster than real time)\n",
        ran.label,
        ran.record,
        ran.scale,
        if points == 1 { "" } else { "s" },
        ran.elapsed_s,
        sim_s / ran.elapsed_s
    );
    if !ran.set.is_empty() {
        let set: Vec<String> = ran.set.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        s += &format!("set: {}\n", set.join(", "));
    }
    let warnings = ran
        .ignored
        .iter()
        .map(|(n, mode)| {
            format!(
                "warning: --set controller.{n}: the controller's mode {mode} ({}) does not use it",
                ran.label
            )
        })
        .collect();
    (s, warnings)
}

/// The criteria's table (or why they were skipped) and realizability's.
pub fn evaluation(ev: &Evaluation, tracking: bool) -> String {
    let mut s = match &ev.metrics {
        Ok((table, _)) => format!("{table}\n"),
        Err(e) => format!(
            "{} skipped: {e} (they read instances named plant, ns and ref{})\n",
            if tracking { "J1-J3" } else { "J1-J10" },
            if tracking { ", target" } else { "" }
        ),
    };
    match (&ev.realizability, &ev.command_limits) {
        (Some(r), _) => s += &format!("{}\n", r.table()),
        (None, Some(c)) => s += &format!("{}\n", c.table()),
        (None, None) => {
            s += "realizability skipped: the results have no plant.v_1, plant.v_2 (and the plant reports no command limits)\n\n"
        }
    }
    s
}

/// Where the results went.
pub fn written(csv: &std::path::Path, json: &std::path::Path, figures: &[PathBuf]) -> String {
    format!(
        "results: {}  metrics: {}  figures: {}\n",
        csv.display(),
        json.display(),
        figures
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    )
}
