//! `marths serve`: the virtual laboratory behind OpenSees's `genericClient` element (the logic
//! is in `marths::serve`; docs/opensees.md).

use crate::benchmark::mode::ControllerMode;
use crate::benchmark::run::{RunSpec, apply_spec};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// The arguments of `marths serve`.
#[derive(clap::Args)]
pub struct ServeArgs {
    /// Address to listen on (loopback unless told otherwise).
    #[arg(long, default_value = "127.0.0.1")]
    bind: String,
    /// TCP port the genericClient element connects to (0: any free port, given in the log).
    #[arg(long)]
    port: u16,
    /// Controller mode.
    #[arg(long, value_enum, default_value = "rchp")]
    controller: ControllerMode,
    /// Simulate a sampled uncertain plant instead of the nominal one.
    #[arg(long)]
    uncertain: bool,
    /// Seed of the uncertain plant.
    #[arg(long, default_value_t = 1)]
    plant_seed: i32,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 123)]
    noise_seed: i32,
    /// Switch the sensor noise off.
    #[arg(long)]
    no_noise: bool,
    /// Controller and plant steps per 1/1024 s.
    #[arg(long, default_value_t = 1)]
    substeps: u32,
    /// Where the plant and controller FMUs come from: an .ssp archive or an .ssd file with
    /// components "plant" and "controller" (default: the shipped benchmark system, found as
    /// `marths run` finds it).
    #[arg(long, value_name = "FILE")]
    system: Option<PathBuf>,
    /// Output folder: results.csv, results.units.json and metrics.json of the last client.
    #[arg(long, default_value = "results/serve")]
    out: PathBuf,
    /// Exit after the first client.
    #[arg(long)]
    once: bool,
}

/// Runs `marths serve`.
pub fn main(args: ServeArgs) -> Result<()> {
    let path = match &args.system {
        Some(p) => p.clone(),
        None => crate::ops::run::shipped_system("benchmark.ssp")?,
    };
    let (mut desc, source) = crate::engine::ssp::SystemDescription::load(&path)
        .with_context(|| format!("loading {}", path.display()))?;
    let spec = RunSpec {
        controller: args.controller,
        uncertain: args.uncertain,
        plant_seed: args.plant_seed,
        noise: !args.no_noise,
        noise_seed: args.noise_seed,
        substeps: args.substeps,
        ..RunSpec::default()
    };
    apply_spec(&mut desc, &spec);
    let fmus = crate::ops::serve::lab::LabFmus::load(&desc, &source, args.substeps)?;
    let listener = std::net::TcpListener::bind((args.bind.as_str(), args.port))
        .with_context(|| format!("cannot listen on {}:{}", args.bind, args.port))?;
    let settings = serde_json::json!({
        "system": path.display().to_string(),
        "controller": spec.controller.label(),
        "uncertain": spec.uncertain,
        "plant_seed": spec.plant_seed,
        "noise": spec.noise,
        "noise_seed": spec.noise_seed,
        "substeps": spec.substeps,
    });
    eprintln!(
        "marths serve: listening on {} ({}, {} plant{}); results in {}",
        listener.local_addr()?,
        spec.controller.label(),
        if spec.uncertain {
            "uncertain"
        } else {
            "nominal"
        },
        if spec.noise { ", sensor noise" } else { "" },
        args.out.display()
    );
    let opts = crate::ops::serve::ServeOptions {
        out: args.out,
        once: args.once,
        settings,
    };
    crate::ops::serve::serve(listener, &fmus, &opts)
}
