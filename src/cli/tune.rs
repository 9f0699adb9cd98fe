//! `marths tune-lqg`: the LQG weights whose Table 1 numbers come closest to the paper's LQG.

use crate::ops::tune;
use anyhow::Result;

/// The arguments of `marths tune-lqg`.
#[derive(clap::Args)]
pub struct TuneArgs {
    /// Controller and plant steps per 1/1024 s (16: the paper's configuration).
    #[arg(long, default_value_t = 16)]
    substeps: u32,
    /// How many candidates to print.
    #[arg(long, default_value_t = 10)]
    top: usize,
}

/// `marths tune-lqg`.
pub fn main(args: TuneArgs) -> Result<()> {
    let dt = marths_benchmark::DT_S;
    let target = tune::tracking_target("kobe", marths_benchmark::DEFAULT_INTENSITY, dt)?;
    let started = std::time::Instant::now();
    let found = tune::search(&target, dt, args.substeps);
    println!(
        "{} candidates in {:.1} s; paper LQG: J1 {:?} ms, J2 {:?} %, J3 {:?} %",
        found.len(),
        started.elapsed().as_secs_f64(),
        tune::PAPER_LQG[0],
        tune::PAPER_LQG[1],
        tune::PAPER_LQG[2]
    );
    println!(
        "{:>10} {:>8} {:>5} | {:>8} {:>8} | {:>7} {:>7} | {:>7} {:>7} | {:>6}",
        "q_int", "r_u", "ff", "J1_1", "J1_2", "J2_1", "J2_2", "J3_1", "J3_2", "dist"
    );
    for c in found.iter().take(args.top) {
        let w = &c.weights;
        let m = &c.metrics;
        println!(
            "{:>10.0e} {:>8.0e} {:>5.2} | {:>8.4} {:>8.4} | {:>7.3} {:>7.3} | {:>7.3} {:>7.3} | {:>6.3}",
            w.q_integral,
            w.r_input,
            w.feedforward,
            m[0][0],
            m[0][1],
            m[1][0],
            m[1][1],
            m[2][0],
            m[2][1],
            c.distance
        );
    }
    Ok(())
}
