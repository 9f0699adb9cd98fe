//! `marths identify`: `excite` writes a test signal for a rig, `fit` identifies the rig's plant
//! from the recording of its response and writes a rig file and a report
//! (docs/identification.md).

use crate::ops::identify::{FitOptions, Intersample, Lines, PoleSharing, parse_orders};
use crate::report;
use anyhow::{Context, Result, bail};
use std::path::PathBuf;

/// The arguments of `marths identify`.
#[derive(clap::Args)]
pub struct IdentifyArgs {
    #[command(subcommand)]
    command: IdentifyCommand,
}

#[derive(clap::Subcommand)]
enum IdentifyCommand {
    /// Write a test signal: random-phase multisines in an orthogonal (Hadamard) multi-input
    /// design, CSV columns time,u_1,...,u_n; prints the crest factor per input.
    Excite(ExciteArgs),
    /// Identify the plant from a recording: the H1 frequency-response matrix with coherence, a
    /// transfer function per entry, written as a rig file (for `marths design --plant`) with a
    /// report.
    Fit(Box<FitArgs>),
}

/// `marths identify excite`.
#[derive(clap::Args)]
struct ExciteArgs {
    /// Number of actuators (inputs), 1 to 8.
    #[arg(long)]
    actuators: usize,
    /// Excited band F1:F2 in Hz.
    #[arg(long, value_name = "F1:F2", value_parser = parse_band)]
    band: (f64, f64),
    /// Peak |u_i| of every input, in the command unit.
    #[arg(long)]
    amplitude: f64,
    /// Duration in s (rounded down to whole blocks of the orthogonal design).
    #[arg(long)]
    duration: f64,
    /// Sample time in s (the rig's).
    #[arg(long, default_value_t = marths_benchmark::DT_S)]
    sample_time: f64,
    /// Seed of the random phases.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The CSV file to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
}

/// `marths identify fit`.
#[derive(clap::Args)]
struct FitArgs {
    /// The recording: CSV with a header row (a `time` column in s, and the signals).
    csv: PathBuf,
    /// The command columns, comma-separated (u_1,...,u_n).
    #[arg(long, value_delimiter = ',', required = true)]
    inputs: Vec<String>,
    /// The measured-displacement columns, comma-separated, in the inputs' order.
    #[arg(long, value_delimiter = ',', required = true)]
    outputs: Vec<String>,
    /// Model orders: P (P poles, P-1 zeros) or Z/P, one for all entries or one per entry in
    /// row-major order (H11,H12,...), comma-separated.
    #[arg(long, default_value = "4")]
    order: String,
    /// Band F1:F2 in Hz to estimate and fit (default: found from the recording: with --lines even
    /// the excitation's grid and band, with --lines all where the inputs carry power).
    #[arg(long, value_name = "F1:F2", value_parser = parse_band)]
    band: Option<(f64, f64)>,
    /// The sample time in s the recording must have.
    #[arg(long)]
    sample_time: Option<f64>,
    /// Welch segment length in samples (default: the smallest power of two holding two periods
    /// of F1, as the excitation of `marths identify excite` for the same band).
    #[arg(long)]
    segment: Option<usize>,
    /// How the commands were held between samples: zoh (a DAC) or none.
    #[arg(long, value_enum, default_value_t = IntersampleArg::Zoh)]
    intersample: IntersampleArg,
    /// Bins the fit uses: even (the lines of `marths identify excite`) or all (broadband
    /// excitation).
    #[arg(long, value_enum, default_value_t = LinesArg::Even)]
    lines: LinesArg,
    /// Which entries share poles: column (one input's dynamics: every entry of a column has the
    /// same poles) or entry (each its own).
    #[arg(long, value_enum, default_value_t = PolesArg::Column)]
    poles: PolesArg,
    /// A rig file whose units, sample time, command limits and design choices the identified
    /// rig takes (its sample time must be the recording's).
    #[arg(long, value_name = "RIG.toml")]
    design_from: Option<PathBuf>,
    /// Units of the commands and the displacements, COMMAND,DISPLACEMENT (without --design-from;
    /// default mm,mm).
    #[arg(long, value_name = "COMMAND,DISPLACEMENT", conflicts_with = "design_from", value_parser = parse_units)]
    units: Option<(String, String)>,
    /// The identified rig's name.
    #[arg(long, default_value = "identified")]
    name: String,
    /// Largest median condition number of S_uu over the band.
    #[arg(long, default_value_t = 1e4)]
    max_condition: f64,
    /// The rig file to write.
    #[arg(long, value_name = "RIG.toml")]
    out: PathBuf,
    /// The report folder (report.md, figures, frf.json).
    #[arg(long, value_name = "DIR")]
    report: PathBuf,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum IntersampleArg {
    Zoh,
    None,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum PolesArg {
    Column,
    Entry,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum LinesArg {
    Even,
    All,
}

fn parse_units(text: &str) -> std::result::Result<(String, String), String> {
    match text.split_once(',') {
        Some((c, d)) if !c.trim().is_empty() && !d.trim().is_empty() => {
            Ok((c.trim().to_string(), d.trim().to_string()))
        }
        _ => Err(format!(
            "{text:?}: expected COMMAND,DISPLACEMENT (e.g. V,mm)"
        )),
    }
}

fn parse_band(text: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = text
        .split_once(':')
        .ok_or_else(|| format!("{text:?}: expected F1:F2 in Hz"))?;
    let f = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("{s:?} is not a number"))
    };
    let (lo, hi) = (f(a)?, f(b)?);
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Err(format!("{text:?}: need 0 < F1 < F2"));
    }
    Ok((lo, hi))
}

/// `marths identify`.
pub fn main(args: IdentifyArgs) -> Result<()> {
    match args.command {
        IdentifyCommand::Excite(a) => excite(a),
        IdentifyCommand::Fit(a) => fit(*a),
    }
}

fn excite(a: ExciteArgs) -> Result<()> {
    let spec = marths_ident::excite::ExcitationSpec {
        inputs: a.actuators,
        f_low: a.band.0,
        f_high: a.band.1,
        amplitude: a.amplitude,
        duration: a.duration,
        sample_time: a.sample_time,
        seed: a.seed,
    };
    let (ex, text) = crate::ops::identify::excite(&spec)?;
    std::fs::write(&a.out, text).with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "{} samples ({} s): {} block(s) of {} periods of {} samples ({} s), lines every {} Hz from {} to {} Hz",
        ex.len(),
        ex.len() as f64 * a.sample_time,
        ex.blocks,
        ex.periods_per_block,
        ex.period_samples,
        ex.period_samples as f64 * a.sample_time,
        2.0 / (ex.period_samples as f64 * a.sample_time),
        ex.line_frequencies()[0],
        ex.line_frequencies().last().copied().unwrap_or(0.0),
    );
    for (i, c) in ex.crest.iter().enumerate() {
        println!("u_{}: peak {}, crest factor {c:.3}", i + 1, a.amplitude);
    }
    println!("excitation written to {}", a.out.display());
    Ok(())
}

fn fit(a: FitArgs) -> Result<()> {
    let n = a.inputs.len();
    if a.outputs.len() != n {
        bail!(
            "--inputs gives {n} columns, --outputs {}: one output per input",
            a.outputs.len()
        );
    }
    let orders = parse_orders(&a.order, n)?;
    let options = FitOptions {
        csv: a.csv,
        inputs: a.inputs,
        outputs: a.outputs,
        orders,
        band: a.band,
        sample_time: a.sample_time,
        segment: a.segment,
        intersample: match a.intersample {
            IntersampleArg::Zoh => Intersample::Zoh,
            IntersampleArg::None => Intersample::None,
        },
        lines: match a.lines {
            LinesArg::Even => Lines::Even,
            LinesArg::All => Lines::All,
        },
        poles: match a.poles {
            PolesArg::Column => PoleSharing::Column,
            PolesArg::Entry => PoleSharing::Entry,
        },
        template: a.design_from,
        name: a.name,
        units: a.units,
        max_condition: a.max_condition,
    };
    let start = std::time::Instant::now();
    let id = crate::ops::identify::fit(options)?;
    let fit_ms = start.elapsed().as_secs_f64() * 1e3;
    let md = report::identify::markdown(&id, &a.out, fit_ms)?;
    let frf = serde_json::to_string(&report::identify::frf_json(&id))?;
    std::fs::create_dir_all(&a.report)
        .with_context(|| format!("creating {}", a.report.display()))?;
    report::identify::write_figures(&id, &a.report)?;
    std::fs::write(a.report.join("frf.json"), frf)
        .with_context(|| format!("writing {}", a.report.join("frf.json").display()))?;
    std::fs::write(a.report.join("report.md"), md)
        .with_context(|| format!("writing {}", a.report.join("report.md").display()))?;
    std::fs::write(&a.out, &id.rig_text).with_context(|| format!("writing {}", a.out.display()))?;
    for e in &id.entries {
        println!(
            "H{}{}: {}/{} zeros/poles, NRMSE {:.3e}, max {:.3} dB, {:.3} deg, H(0) = {:.6}",
            e.output + 1,
            e.input + 1,
            e.fit.model.zeros.len(),
            e.fit.model.poles.len(),
            e.fit.nrmse,
            e.max_db,
            e.max_deg,
            e.dc_gain
        );
    }
    for w in &id.warnings {
        println!("warning: {w}");
    }
    println!("fit time {fit_ms:.0} ms");
    println!("rig file written to {}", a.out.display());
    println!("report written to {}", a.report.join("report.md").display());
    Ok(())
}
