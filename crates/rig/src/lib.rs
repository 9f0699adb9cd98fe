//! A laboratory's rig in one file, `rig.toml`: the number of actuators, the nominal plant from
//! commands to measured displacements (a transfer matrix entry by entry, or a continuous state
//! space), units, sample times, command limits and, optionally, the RCHP design choices.
//!
//! [`Rig::from_file`] reads and validates it; every error names the file, the key and the reason
//! (and the line and column where TOML itself is at fault). [`Rig::design`] designs RCHP for it
//! with [`marths_control::rchp::RchpDesign`] and returns the numbers a design report shows. The
//! format is documented in `docs/rig-file.md`; `data/rigs/` holds examples.

mod file;

use std::path::{Path, PathBuf};

use marths_control::analysis::linear_grid;
use marths_control::loopshaping::LoopShapingDesign;
use marths_control::rchp::{RchpDesign, RchpSpec, Weights, diagonal_settling_times};
use marths_control::{C64, Mat, StateSpace, Zpk};

pub use file::RigFile;

/// The text of `data/rigs/marths.toml`, the benchmark's laboratory as a rig file.
pub const BENCHMARK_RIG: &str = include_str!("../../../data/rigs/marths.toml");

/// The rig file's name in the resources folder of an FMU generated for it.
pub const RESOURCE_FILE: &str = "rig.toml";

/// The rig file in an FMU's resources folder `dir` ([`RESOURCE_FILE`]): its text and path. `Err`
/// says that the FMU `who` needs it, when there is no folder or no readable file.
pub fn read_from_resources(dir: Option<&Path>, who: &str) -> Result<(String, PathBuf), String> {
    let dir = dir.ok_or_else(|| {
        format!(
            "{who} needs its resources folder (resources/{RESOURCE_FILE}, the rig it was generated for); the host gave no local fmuResourceLocation"
        )
    })?;
    let path = dir.join(RESOURCE_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("{who}: cannot read the rig file {}: {e}", path.display()))?;
    Ok((text, path))
}

/// The most actuators a rig may have.
pub const MAX_ACTUATORS: usize = 8;
/// The extrapolation order when the file is silent (as the benchmark controller's default).
pub const DEFAULT_PE_ORDER: usize = 2;
/// The extrapolation window (target samples) when the file is silent.
pub const DEFAULT_PE_WINDOW: usize = 12;
/// gamma = 1.1 gamma_min when the file is silent (the paper's choice).
pub const DEFAULT_GAMMA_FACTOR: f64 = 1.1;
/// Band over which the closed-loop delay is averaged when the file is silent, rad/s.
pub const DEFAULT_DELAY_BAND: f64 = 100.0;

/// What is wrong with a rig file: the file, the key (dotted path) and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {key}: {reason}", file.display())]
pub struct RigError {
    /// The rig file.
    pub file: PathBuf,
    /// The key at fault, as a dotted path (`plant.entry[3].poles`), or where TOML failed.
    pub key: String,
    /// Why.
    pub reason: String,
}

/// The physical units of a rig's signals.
#[derive(Debug, Clone, PartialEq)]
pub struct Units {
    /// Unit of the commands (the controller's outputs), e.g. "mm" or "V".
    pub command: String,
    /// Unit of the targets and measured displacements, e.g. "mm".
    pub displacement: String,
}

/// A validated rig.
#[derive(Debug, Clone)]
pub struct Rig {
    /// The file it was read from.
    pub file: PathBuf,
    /// Short name (letters, digits, `_`, `-`): it names the generated FMUs.
    pub name: String,
    /// What the rig is.
    pub description: String,
    /// Number of actuators n (1 to [`MAX_ACTUATORS`]).
    pub actuators: usize,
    /// Units of commands and displacements.
    pub units: Units,
    /// The controller's sample time, s.
    pub sample_time: f64,
    /// The targets' sample time, s (a whole multiple of `sample_time`).
    pub target_sample_time: f64,
    /// Largest |command| each actuator may receive, in the command unit (`None`: no limit given).
    pub command_limit: Option<Vec<f64>>,
    /// The nominal plant: commands -> measured displacements, continuous, minimal.
    pub plant: StateSpace,
    /// The transfer matrix as the file gives it (rows: displacements, columns: commands; roots in
    /// rad/s), `None` for a state-space plant.
    pub entries: Option<Vec<Vec<Zpk>>>,
    /// Notes on what was done to the plant as given (a reduction to a minimal realisation).
    pub notes: Vec<String>,
    /// The RCHP design choices (the file's, else the documented defaults).
    pub spec: RchpSpec,
    /// Whether the weights came from the file (`false`: the default rule of [`default_weights`]).
    pub weights_given: bool,
    /// The default rule's crossover multiple k (`None` when the file gives the weights).
    pub crossover_multiple: Option<f64>,
}

/// The numbers of an RCHP design for a rig.
#[derive(Debug, Clone)]
pub struct RigDesign {
    /// The synthesised design.
    pub design: RchpDesign,
    /// gamma_min of the shaped plant.
    pub gamma_min: f64,
    /// gamma of the controller.
    pub gamma: f64,
    /// The closed loop's mean delay per channel over the delay band, s.
    pub delay: Vec<f64>,
    /// The extrapolation horizon per channel in target samples.
    pub eta: Vec<f64>,
    /// 2 % settling time of each diagonal step response of the closed loop, s (`None`: not
    /// settled within the window).
    pub settling: Vec<Option<f64>>,
    /// Largest off-diagonal gain of the closed loop T over the delay band, per output channel
    /// (max over w and j != i of |T_ij(jw)|).
    pub interaction: Vec<f64>,
    /// Largest real part of the continuous closed loop's poles, 1/s (< 0: stable).
    pub closed_loop_abscissa: f64,
}

/// Frequencies (rad/s) at which [`RigDesign::to_json`] gives the controller's response.
pub const RESPONSE_FREQUENCIES: [f64; 4] = [1.0, 10.0, 100.0, 1000.0];

impl RigDesign {
    /// The design as JSON: the rig's choices (weights, gamma_factor, extrapolation), gamma_min,
    /// gamma, delays, horizons, settling, interaction, and the continuous controller
    /// K = -(W1 Ks W2) at [`RESPONSE_FREQUENCIES`] (real and imaginary parts, n x n), so that an
    /// independent computation can check it.
    pub fn to_json(&self, rig: &Rig) -> serde_json::Value {
        let k = &self.design.loop_shaping.controller;
        let response: Vec<serde_json::Value> = RESPONSE_FREQUENCIES
            .iter()
            .map(|&w| {
                let h = k.freqresp(w);
                let part = |f: fn(&C64) -> f64| -> Vec<Vec<f64>> {
                    (0..h.nrows())
                        .map(|i| (0..h.ncols()).map(|j| f(&h[(i, j)])).collect())
                        .collect()
                };
                serde_json::json!({"w_rad_s": w, "re": part(|c| c.re), "im": part(|c| c.im)})
            })
            .collect();
        serde_json::json!({
            "rig": rig.name,
            "file": rig.file.display().to_string(),
            "actuators": rig.actuators,
            "units": {"command": rig.units.command, "displacement": rig.units.displacement},
            "sample_time_s": rig.sample_time,
            "target_sample_time_s": rig.target_sample_time,
            "command_limit": rig.command_limit,
            "plant_states": rig.plant.nstates(),
            "notes": rig.notes,
            "weights": {
                "w1": rig.spec.weights.w1,
                "w2": rig.spec.weights.w2,
                "from": if rig.crossover_multiple.is_some() { "default rule" } else { "file" },
                "crossover_multiple": rig.crossover_multiple,
            },
            "gamma_factor": rig.spec.gamma_factor,
            "gamma_min": self.gamma_min,
            "gamma": self.gamma,
            "pe_order": rig.spec.pe_order,
            "pe_window": rig.spec.pe_window,
            "delay_s": self.delay,
            "eta": self.eta,
            "pe_coefficients": self.design.pe_coefficients,
            "settling_s": self.settling,
            "interaction": self.interaction,
            "closed_loop_abscissa": self.closed_loop_abscissa,
            "controller_response": response,
        })
    }
}

impl Rig {
    /// The benchmark's laboratory, `data/rigs/marths.toml` (embedded): the rig that a generated
    /// FMU's type-level table describes, for tools that ask without resources.
    pub fn benchmark() -> Self {
        Self::from_str(BENCHMARK_RIG, Path::new("data/rigs/marths.toml"))
            .expect("the embedded benchmark rig file is valid")
    }

    /// Reads, parses and validates `path`.
    pub fn from_file(path: &Path) -> Result<Self, RigError> {
        let text = std::fs::read_to_string(path).map_err(|e| RigError {
            file: path.to_path_buf(),
            key: "(file)".into(),
            reason: format!("cannot read: {e}"),
        })?;
        Self::from_str(&text, path)
    }

    /// Parses and validates a rig file's text (`path` names it in errors).
    pub fn from_str(text: &str, path: &Path) -> Result<Self, RigError> {
        file::parse(text, path)
    }

    /// The rig file's `text` with the weights the default rule chose written out under
    /// `[design]` (unchanged when the file gives its weights), so that whoever reads the result
    /// gets these weights to the bit: the rule's computation goes through the platform's libm,
    /// whose last digits differ between systems, while a decimal that Rust prints is parsed back
    /// to the same number everywhere. The generated FMUs ship this text.
    pub fn resolved_text(&self, text: &str) -> String {
        if self.weights_given {
            return text.to_owned();
        }
        let row = |v: &[f64]| {
            let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", items.join(", "))
        };
        let list = |rows: Vec<String>| format!("[{}]", rows.join(", "));
        let w = &self.spec.weights;
        let lines = format!(
            "# The default rule's weights (docs/rig-file.md), written out by marths design:\n\
             w1 = {}\nw2 = {}\n",
            list(w.w1.iter().map(|r| row(r)).collect()),
            list(w.w2.iter().map(|r| row(r)).collect()),
        );
        // Keys of [design] go right after its header (or in a new [design] at the end).
        let mut out = String::with_capacity(text.len() + lines.len() + 16);
        let mut placed = false;
        for line in text.split_inclusive('\n') {
            out.push_str(line);
            if !placed && line.trim() == "[design]" {
                if !line.ends_with('\n') {
                    out.push('\n');
                }
                out.push_str(&lines);
                placed = true;
            }
        }
        if !placed {
            if !out.ends_with('\n') {
                out.push('\n');
            }
            out.push_str("\n[design]\n");
            out.push_str(&lines);
        }
        out
    }

    /// Designs RCHP for the rig's nominal plant with its design choices.
    pub fn design(&self) -> Result<RigDesign, RigError> {
        let err = |key: &str, reason: String| RigError {
            file: self.file.clone(),
            key: key.into(),
            reason,
        };
        let design = RchpDesign::new(&self.plant, &self.spec)
            .map_err(|e| err("design", format!("the design failed: {e}")))?;
        let syn = &design.loop_shaping.synthesis;
        let t = design
            .loop_shaping
            .complementary_sensitivity()
            .map_err(|e| err("design", format!("closed loop: {e}")))?;
        let closed_loop_abscissa = t
            .poles()
            .iter()
            .map(|p| p.re)
            .fold(f64::NEG_INFINITY, f64::max);
        if !closed_loop_abscissa.is_finite() || closed_loop_abscissa >= 0.0 {
            return Err(err(
                "design",
                format!(
                    "the designed closed loop is not stable (a pole with real part {closed_loop_abscissa:.4} 1/s)"
                ),
            ));
        }
        let n = self.actuators;
        let grid = linear_grid(self.spec.delay_band, 200);
        let mut interaction = vec![0.0_f64; n];
        for &w in &grid {
            let h = t.freqresp(w);
            for (i, peak) in interaction.iter_mut().enumerate() {
                for j in (0..n).filter(|&j| j != i) {
                    *peak = peak.max(h[(i, j)].norm());
                }
            }
        }
        // The step window: ten times the slowest closed-loop time constant, at least 1 s.
        let slowest = t
            .poles()
            .iter()
            .map(|p| -1.0 / p.re)
            .fold(0.0_f64, f64::max);
        let t_end = (10.0 * slowest).clamp(1.0, 60.0);
        let settling = diagonal_settling_times(&t, t_end, self.sample_time.min(1e-3))
            .map_err(|e| err("design", format!("step responses: {e}")))?;
        Ok(RigDesign {
            gamma_min: syn.gamma_min,
            gamma: syn.gamma,
            delay: design.closed_loop_delay.iter().map(|d| d.mean).collect(),
            eta: design.eta.clone(),
            settling,
            interaction,
            closed_loop_abscissa,
            design,
        })
    }
}

/// The largest gamma_min the default weights accept: a robust stability margin
/// epsilon = 1/gamma_min of at least 0.4 (the paper's design: 2.0445).
pub const DEFAULT_GAMMA_MIN_TARGET: f64 = 2.5;

/// The loop-shaping weights when a rig file gives none, per channel i: W2_i = 1, and
/// W1_i = b1 (s + w_c/4)/(s + 0.01), a near-integrator whose zero sits two octaves below the
/// crossover w_c, with b1 such that |W1_i(j w_c) G_ii(j w_c)| = 1. The crossover is a common
/// multiple k of each actuator's own bandwidth (where |G_ii| has fallen to 1/sqrt(2) of its static
/// value): the largest k of 2^(j/4), j = 0..20 (1 to 32), whose shaped plant has
/// gamma_min <= [`DEFAULT_GAMMA_MIN_TARGET`], so the loop is as fast as the rig allows with a
/// robust stability margin of at least 0.4. Returns the weights and k.
pub fn default_weights(plant: &StateSpace) -> Result<(Weights, f64), String> {
    let n = plant.ninputs();
    let dc = plant
        .dc_gain()
        .map_err(|e| format!("static gain of the plant: {e}"))?;
    let mut bandwidth = Vec::with_capacity(n);
    for i in 0..n {
        let g0 = dc[(i, i)].abs();
        if !(g0 > 0.0 && g0.is_finite()) {
            return Err(format!(
                "G_{0}{0}(0) = {1}: the default weights need a non-zero static gain on the diagonal (give design.w1)",
                i + 1,
                dc[(i, i)]
            ));
        }
        let mag = |w: f64| plant.freqresp(w)[(i, i)].norm();
        // Scan upward on a logarithmic grid for the -3 dB point, then bisect.
        let target = g0 / std::f64::consts::SQRT_2;
        let (mut lo, mut hi) = (1e-3, 1e-3);
        while mag(hi) > target {
            lo = hi;
            hi *= 1.25;
            if hi > 1e6 {
                return Err(format!(
                    "G_{0}{0} does not roll off below 1e6 rad/s: give design.w1",
                    i + 1
                ));
            }
        }
        for _ in 0..60 {
            let mid = (lo * hi).sqrt();
            if mag(mid) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        bandwidth.push((lo * hi).sqrt());
    }
    let weights_at = |k: f64| Weights {
        w1: (0..n)
            .map(|i| {
                let wc = k * bandwidth[i];
                let a0 = 0.01;
                let wz = wc / 4.0;
                let w1_mag = C64::new(wz, wc).norm() / C64::new(a0, wc).norm();
                let b1 = 1.0 / (plant.freqresp(wc)[(i, i)].norm() * w1_mag);
                [b1, b1 * wz, a0]
            })
            .collect(),
        w2: vec![[0.0, 0.0]; n],
    };
    let gamma_min = |w: &Weights| -> Option<f64> {
        let d = LoopShapingDesign::new(plant, &w.w1_ss().ok()?, &w.w2_ss().ok()?, 1.1).ok()?;
        Some(d.synthesis.gamma_min)
    };
    let mut chosen = None;
    for j in 0..=20 {
        let k = 2f64.powf(j as f64 / 4.0);
        let w = weights_at(k);
        match gamma_min(&w) {
            Some(g) if g <= DEFAULT_GAMMA_MIN_TARGET => chosen = Some((w, k)),
            _ => break,
        }
    }
    chosen.ok_or_else(|| {
        format!(
            "no crossover at or above the actuators' own bandwidths gives gamma_min <= {DEFAULT_GAMMA_MIN_TARGET}: give design.w1 and design.w2"
        )
    })
}

/// The static gain of a zero-pole entry: H(0) = gain prod(-z) / prod(-p).
fn zpk_dc(z: &Zpk) -> f64 {
    let num: C64 = z.zeros.iter().map(|&r| -r).product();
    let den: C64 = z.poles.iter().map(|&r| -r).product();
    (num / den).re * z.gain
}

/// Rank of a square matrix by its singular values (relative tolerance 1e-10).
fn rank(m: &Mat) -> usize {
    let sv = m.clone().svd(false, false).singular_values;
    let max = sv.iter().copied().fold(0.0, f64::max);
    sv.iter().filter(|&&s| s > 1e-10 * max).count()
}
