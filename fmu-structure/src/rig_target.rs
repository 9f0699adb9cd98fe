//! The marths_rig_target FMU: the targets of a tracking test for the rig file it ships
//! (`resources/rig.toml`, docs/rig-file.md), one output `x_target_i` per actuator.
//!
//! With it and the rig's controller (marths_rig_controller) and plant FMUs, a tracking system
//! target -> controller -> plant runs in any co-simulation tool. One binary serves every rig, as
//! for the controller: `fmi2Instantiate` reads the rig file from the FMU's resources and builds the
//! variable table for its n actuators ([`Model::table_for`]).
//!
//! # Signals (parameter `signal`)
//! - `kobe`, `el-centro`, `morgan-hill`: the benchmark's reference frame driven by that record at
//!   `ground_motion_scale`, exactly as marths_structure with `reference_model = true` runs it
//!   (the same [`Structure`], the same record samples `ground_motion_scale * record(t0 + j dt)` at
//!   dt = 1/1024 s, from rest at the start time t0): its actuator targets `x_target_1`,
//!   `x_target_2` (mm, converted to the rig's displacement unit when that is a length unit the FMI
//!   layer knows, else given in mm); actuator i takes channel ((i - 1) mod 2) + 1. The frame is
//!   always integrated at 1/1024 s: where a target sample falls on a frame step its value is that
//!   step's, bit for bit; in between (a rig whose target sample time is not a whole multiple of
//!   1/1024 s) the two neighbouring frame steps are interpolated linearly.
//! - `chirp`: x_i(t) = A w(t) sin(2 pi (f0 t + (f1 - f0) t^2 / (2 D)) + (i - 1) pi/2) for
//!   0 <= t <= D, else 0, with A = `chirp_amplitude` (in the rig's displacement unit), f0 =
//!   `chirp_f0`, f1 = `chirp_f1`, D = `chirp_duration`, and w the raised-cosine fade
//!   w = (1 - cos(pi t / F)) / 2 over the first F s and (1 - cos(pi (D - t) / F)) / 2 over the last,
//!   F = min(1 s, D / 2), else 1.
//! - any other text: a CSV file (absolute, or relative to the FMU's resources folder) of lines
//!   `time_s,x_1,...,x_n` (an optional header line first; blank lines ignored; time stamps >= 0 and
//!   strictly increasing; values in the rig's displacement unit), interpolated linearly, its first
//!   row held before its first time stamp and its last row after its end.
//!
//! Every signal is a function of the simulation time t = t0 + k T at target sample k (T = the
//! rig's `target_sample_time`), multiplied by `target_scale`. The FMU steps at the rig's
//! `sample_time`, as the controller and the virtual rig of its tracking system do, and holds each
//! target sample over the controller samples within it. A bad signal
//! makes `fmi2ExitInitializationMode` fail with a message naming the file, the line and the reason.

use crate::fmu::load_record;
use crate::{FrameKind, Structure};
use marths_benchmark::{DEFAULT_INTENSITY, DEFAULT_STOP_TIME_S, DT_S, InterfaceForce, Record};
use marths_fmi2::{
    Context, DefaultExperiment, Experiment, Model, SampleTime, StateReader, StateWriter, StepError,
    StepSizes, Table, TableCache, Type, Variable, model_info, static_str, store, units,
};
use marths_rig::{MAX_ACTUATORS, Rig};
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::path::{Path, PathBuf};
use std::sync::LazyLock;

/// The model identifier (and the name of the binary) of every rig's target FMU.
pub const IDENTIFIER: &str = "marths_rig_target";

/// The rig file's name in the FMU's resources.
pub const RIG_FILE: &str = marths_rig::RESOURCE_FILE;

/// The records the parameter `signal` names (shipped in `resources/ground_motions/`).
pub const RECORD_SIGNALS: [&str; 3] = ["kobe", "el-centro", "morgan-hill"];

/// The value of `signal` that selects the sine sweep.
pub const CHIRP_SIGNAL: &str = "chirp";

/// The start value of `signal`.
pub const DEFAULT_SIGNAL: &str = "kobe";

/// The start value of `chirp_amplitude`, in the rig's displacement unit.
pub const DEFAULT_CHIRP_AMPLITUDE: f64 = 2.0;

/// The start value of `chirp_f0`, Hz.
pub const DEFAULT_CHIRP_F0_HZ: f64 = 0.2;

/// The start value of `chirp_f1`, Hz.
pub const DEFAULT_CHIRP_F1_HZ: f64 = 10.0;

/// The start value of `chirp_duration`, s.
pub const DEFAULT_CHIRP_DURATION_S: f64 = 30.0;

/// The longest fade of the sweep at either end, s (a sweep shorter than twice this fades over
/// half its duration at each end).
pub const CHIRP_FADE_S: f64 = 1.0;

/// One evaluation: the target of each actuator (the first n are used).
pub type Targets = [f64; MAX_ACTUATORS];

/// The table of a rig's target FMU.
pub type RigTargetTable = Table<RigTargetFmu, Targets>;

/// The tables built so far in this process, by rig-file text.
static TABLES: TableCache<RigTargetFmu, Targets> = TableCache::new();

/// The type-level table ([`Model::table`]): the benchmark's rig ([`Rig::benchmark`]); an instance
/// always takes the rig in its resources.
static EMBEDDED: LazyLock<&'static RigTargetTable> =
    LazyLock::new(|| Box::leak(Box::new(table(&Rig::benchmark()))));

/// The target table for `text`, the contents of a rig file (`path` names it in errors): read and
/// validated, then built once per distinct text in this process.
pub fn table_of_rig_text(text: &str, path: &Path) -> Result<&'static RigTargetTable, String> {
    TABLES.get_or_build(text, || {
        Ok(table(
            &Rig::from_str(text, path).map_err(|e| e.to_string())?,
        ))
    })
}

/// The factor from mm to `unit` when `unit` is a length the FMI layer knows (1 for mm), else
/// `None` (the record signals are then given in mm).
fn mm_to(unit: &str) -> Option<f64> {
    marths_fmi2::units::UNITS
        .iter()
        .find(|u| u.name == unit)
        .filter(|u| {
            let b = u.base;
            (b.kg, b.m, b.s, b.a, b.k, b.mol, b.cd, b.rad, b.offset)
                == (0, 1, 0, 0, 0, 0, 0, 0, 0.0)
        })
        .map(|u| 1e-3 / u.base.factor)
}

/// The HTML fragment of the FMU's documentation page: the rig and the signals.
fn about(rig: &Rig) -> String {
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let n = rig.actuators;
    let du = esc(&rig.units.displacement);
    let record_unit = if mm_to(&rig.units.displacement).is_some() {
        format!("converted from mm to {du}")
    } else {
        format!("in mm: {du} is not a length unit this FMU knows, so no conversion is made")
    };
    format!(
        "<h2>What it models</h2>\n<p>The targets of a tracking test on the rig <b>{name}</b>: {desc}. \
         It has one output <code>x_target_i</code> per actuator, i = 1..{n}, in {du}, sampled every \
         {ts} s (the rig's target sample time, the only step it takes); the rig is the one in this \
         FMU's <code>resources/{RIG_FILE}</code>.</p>\n\
         <p>The parameter <code>signal</code> chooses what the targets are:</p>\n<ul>\n\
         <li><code>kobe</code> (the default), <code>el-centro</code>, <code>morgan-hill</code>: the maRTHS \
         benchmark's reference frame driven by that record (from <code>resources/ground_motions/</code>) \
         at <code>ground_motion_scale</code> (default {scale}), integrated at 1/1024 s from rest as \
         marths_structure with <code>reference_model = true</code> does; its actuator targets \
         (coupler kinematics), {record_unit}. Actuator i takes the frame's target ((i - 1) mod 2) + 1.</li>\n\
         <li><code>chirp</code>: a linear sine sweep of amplitude <code>chirp_amplitude</code> ({du}) from \
         <code>chirp_f0</code> to <code>chirp_f1</code> (Hz) over <code>chirp_duration</code> (s), then zero; \
         actuator i's sweep is shifted in phase by (i - 1) 90 degrees, and the sweep fades in and out \
         over its first and last second by a raised cosine.</li>\n\
         <li>any other text: a CSV file, absolute or relative to the resources folder, of lines \
         <code>time_s,x_1,...,x_{n}</code> (an optional header line first; time stamps from 0, strictly \
         increasing; values in {du}), interpolated linearly and held at its last row after its end.</li>\n\
         </ul>\n<p>Every target is multiplied by <code>target_scale</code>. A signal that cannot be used (an \
         unreadable file, a line with the wrong number of columns, a number that is not finite, a time \
         stamp that does not increase) makes <code>fmi2ExitInitializationMode</code> fail with a message \
         naming the file, the line and the reason.</p>\n<h2>How to connect it</h2>\n<p>Connect \
         <code>x_target_i</code> to the input <code>x_target_i</code> of the rig's controller \
         (marths_rig_controller); the FMU has no inputs.</p>\n",
        name = esc(&rig.name),
        desc = esc(&rig.description),
        ts = rig.target_sample_time,
        scale = DEFAULT_INTENSITY,
    )
}

/// The variable table of the target FMU for `rig`.
pub fn table(rig: &Rig) -> RigTargetTable {
    let n = rig.actuators;
    let du = rig.units.displacement.as_str();
    let unit_note = if units::known(du).is_some() {
        String::new()
    } else {
        format!(" ({du})")
    };
    let run = DefaultExperiment::fixed_step(DEFAULT_STOP_TIME_S, rig.sample_time);
    let info = model_info!(IDENTIFIER, StepSizes::Samples, static_str(about(rig)))
        .with_description(static_str(format!(
            "targets of a tracking test for the rig '{}' ({n} actuators): a benchmark record through \
             the reference frame, a sine sweep or a CSV file",
            rig.name
        )))
        .with_default_experiment(run);
    let mut t = RigTargetTable::new(info);
    let real_du = |start: f64| {
        let ty = Type::real(start);
        units::known(du).map_or(ty, |u| ty.unit(u))
    };
    t.string(
        Variable::parameter("signal", Type::string(DEFAULT_SIGNAL)).description(
            "\"kobe\", \"el-centro\", \"morgan-hill\" (the reference frame's targets for that record), \
             \"chirp\" (a sine sweep), or the path of a CSV file time_s,x_1,...,x_n \
             (absolute or relative to the resources folder)",
        ),
        |m| m.params.signal.clone(),
        |m, v| store(&mut m.params.signal, v.to_owned()),
    )
    .real(
        Variable::parameter(
            "ground_motion_scale",
            Type::real(DEFAULT_INTENSITY).min(0.0).max(100.0),
        )
        .description("intensity factor applied to the record (the benchmark's 40 %)"),
        |m| m.params.ground_motion_scale,
        |m, v| store(&mut m.params.ground_motion_scale, v),
    )
    .real(
        Variable::parameter("target_scale", Type::real(1.0))
            .description("factor applied to every target, whatever the signal"),
        |m| m.params.target_scale,
        |m, v| store(&mut m.params.target_scale, v),
    )
    .real(
        Variable::parameter("chirp_amplitude", real_du(DEFAULT_CHIRP_AMPLITUDE)).description(
            static_str(format!("amplitude of the sine sweep (signal = \"chirp\"){unit_note}")),
        ),
        |m| m.params.chirp_amplitude,
        |m, v| store(&mut m.params.chirp_amplitude, v),
    )
    .real(
        Variable::parameter("chirp_f0", Type::real(DEFAULT_CHIRP_F0_HZ).unit("Hz").min(0.0))
            .description("start frequency of the sine sweep"),
        |m| m.params.chirp_f0_hz,
        |m, v| store(&mut m.params.chirp_f0_hz, v),
    )
    .real(
        Variable::parameter("chirp_f1", Type::real(DEFAULT_CHIRP_F1_HZ).unit("Hz").min(0.0))
            .description("end frequency of the sine sweep (reached at chirp_duration)"),
        |m| m.params.chirp_f1_hz,
        |m, v| store(&mut m.params.chirp_f1_hz, v),
    )
    .real(
        Variable::parameter(
            "chirp_duration",
            Type::real(DEFAULT_CHIRP_DURATION_S).unit("s").min(0.0),
        )
        .description("duration of the sine sweep (> 0); the targets are zero after it"),
        |m| m.params.chirp_duration_s,
        |m, v| store(&mut m.params.chirp_duration_s, v),
    );
    for i in 0..n {
        let ty = units::known(du).map_or(Type::REAL, |u| Type::REAL.unit(u));
        t.output(
            Variable::output(static_str(format!("x_target_{}", i + 1)), ty).description(
                static_str(format!("actuator {} target displacement{unit_note}", i + 1)),
            ),
            move |o| o[i],
        );
    }
    t
}

/// The parameters of a target FMU (the table's), with their start values as [`Default`].
#[derive(Clone, Debug, PartialEq)]
pub struct TargetParams {
    /// `signal`: a record name, `chirp`, or a CSV path.
    pub signal: String,
    /// `ground_motion_scale`: the record's intensity factor.
    pub ground_motion_scale: f64,
    /// `target_scale`: the factor on every target.
    pub target_scale: f64,
    /// `chirp_amplitude`, in the rig's displacement unit.
    pub chirp_amplitude: f64,
    /// `chirp_f0`, Hz.
    pub chirp_f0_hz: f64,
    /// `chirp_f1`, Hz.
    pub chirp_f1_hz: f64,
    /// `chirp_duration`, s.
    pub chirp_duration_s: f64,
}

impl Default for TargetParams {
    fn default() -> Self {
        Self {
            signal: DEFAULT_SIGNAL.to_owned(),
            ground_motion_scale: DEFAULT_INTENSITY,
            target_scale: 1.0,
            chirp_amplitude: DEFAULT_CHIRP_AMPLITUDE,
            chirp_f0_hz: DEFAULT_CHIRP_F0_HZ,
            chirp_f1_hz: DEFAULT_CHIRP_F1_HZ,
            chirp_duration_s: DEFAULT_CHIRP_DURATION_S,
        }
    }
}

/// A sine sweep (see the module's documentation).
#[derive(Clone, Copy, Debug)]
struct Chirp {
    amplitude: f64,
    f0_hz: f64,
    f1_hz: f64,
    duration_s: f64,
}

impl Chirp {
    /// The sweep of actuator `i` (0-based) at time `t` s.
    fn value(&self, i: usize, t: f64) -> f64 {
        let d = self.duration_s;
        if !(0.0..=d).contains(&t) {
            return 0.0;
        }
        let fade = CHIRP_FADE_S.min(d / 2.0);
        let w = if t < fade {
            0.5 * (1.0 - (PI * t / fade).cos())
        } else if t > d - fade {
            0.5 * (1.0 - (PI * (d - t) / fade).cos())
        } else {
            1.0
        };
        let phase = TAU * (self.f0_hz * t + (self.f1_hz - self.f0_hz) * t * t / (2.0 * d))
            + i as f64 * FRAC_PI_2;
        self.amplitude * w * phase.sin()
    }
}

/// Targets from a CSV file: time stamps and n values per row.
#[derive(Clone, Debug)]
struct TargetFile {
    time_s: Vec<f64>,
    /// Row-major, n per time stamp.
    x: Vec<f64>,
    n: usize,
}

impl TargetFile {
    /// Parses `text` (the file `name`) for `n` actuators.
    fn parse(name: &str, text: &str, n: usize) -> Result<Self, String> {
        let mut time_s = Vec::new();
        let mut x = Vec::new();
        let mut first = true;
        for (index, raw) in text.lines().enumerate() {
            let line = index + 1;
            let content = raw.trim();
            if content.is_empty() {
                continue;
            }
            let fields: Vec<&str> = content.split(',').map(str::trim).collect();
            let header = first && fields.iter().all(|f| f.parse::<f64>().is_err());
            first = false;
            if header {
                continue;
            }
            if fields.len() != n + 1 {
                return Err(format!(
                    "{name}:{line}: expected {} comma-separated columns `time_s,x_1,...,x_{n}` (the rig has \
                     {n} actuator(s)), found {}",
                    n + 1,
                    fields.len()
                ));
            }
            let mut row = [0.0; MAX_ACTUATORS + 1];
            for (k, text) in fields.iter().enumerate() {
                let column = if k == 0 {
                    "time_s".to_owned()
                } else {
                    format!("x_{k}")
                };
                row[k] = match text.parse::<f64>() {
                    Ok(v) if v.is_finite() => v,
                    _ => {
                        return Err(format!(
                            "{name}:{line}: column {column}: `{text}` is not a finite number"
                        ));
                    }
                };
            }
            let t = row[0];
            if t < 0.0 {
                return Err(format!(
                    "{name}:{line}: time {t} s is negative; the targets start at t >= 0"
                ));
            }
            if let Some(&previous) = time_s.last()
                && t <= previous
            {
                return Err(format!(
                    "{name}:{line}: time {t} s does not increase (previous line: {previous} s); time \
                     stamps must be strictly increasing"
                ));
            }
            time_s.push(t);
            x.extend_from_slice(&row[1..=n]);
        }
        if time_s.is_empty() {
            return Err(format!(
                "{name}: no data; expected lines `time_s,x_1,...,x_{n}` (an optional header line first)"
            ));
        }
        Ok(Self { time_s, x, n })
    }

    /// The targets at `t` s: linear interpolation, the first row held before the first time
    /// stamp, the last after the end. `hint` (any value; updated) is the interval of the last call.
    fn at(&self, t: f64, hint: &mut usize) -> Targets {
        let n = self.n;
        let rows = self.time_s.len();
        let row = |r: usize| &self.x[r * n..(r + 1) * n];
        let mut out = [0.0; MAX_ACTUATORS];
        if t <= self.time_s[0] {
            out[..n].copy_from_slice(row(0));
            return out;
        }
        if t >= self.time_s[rows - 1] {
            out[..n].copy_from_slice(row(rows - 1));
            return out;
        }
        // hi: the first index with time > t (1 <= hi <= rows - 1).
        let inside =
            |hi: usize| hi >= 1 && hi < rows && self.time_s[hi - 1] <= t && t < self.time_s[hi];
        let hi = if inside(*hint) {
            *hint
        } else if inside(*hint + 1) {
            *hint + 1
        } else {
            self.time_s.partition_point(|&s| s <= t)
        };
        *hint = hi;
        let (t0, t1) = (self.time_s[hi - 1], self.time_s[hi]);
        let w = (t - t0) / (t1 - t0);
        for (o, (a, b)) in out.iter_mut().zip(row(hi - 1).iter().zip(row(hi))) {
            *o = a + (b - a) * w;
        }
        out
    }
}

/// The reference frame driven by a record, integrated at 1/1024 s.
#[derive(Clone)]
struct Frame {
    structure: Structure,
    record: Record,
    scale: f64,
    /// The record interval of the last lookup.
    hint: usize,
    /// The factor from the frame's mm to the rig's displacement unit.
    factor: f64,
}

impl Frame {
    /// The ground acceleration at frame step `j` (time t0 + j dt), m/s^2.
    fn ag(&mut self, t0: f64, j: u64) -> f64 {
        self.scale
            * self
                .record
                .accel_at_hinted(t0 + j as f64 * DT_S, &mut self.hint)
    }
}

/// What the targets are made of, for a run.
#[derive(Clone)]
enum Source {
    Record(Box<Frame>),
    Chirp(Chirp),
    File(TargetFile, usize),
}

/// A run: the signal and the sample index.
#[derive(Clone)]
struct Run {
    source: Source,
    /// Time of the first target sample, s.
    t0: f64,
    /// Target samples taken.
    k: u64,
    /// Controller samples taken within the current target sample (0..ticks_per_sample).
    tick: u64,
}

/// A rig's target FMU instance.
#[derive(Clone)]
pub struct RigTargetFmu {
    params: TargetParams,
    /// The number of actuators.
    n: usize,
    /// The rig's target sample time, s.
    sample_time_s: f64,
    /// The rig's controller samples per target sample: the FMU steps at the controller's sample
    /// time (as the rest of the rig's tracking system) and holds each target sample.
    ticks_per_sample: u64,
    /// The rig's displacement unit.
    displacement_unit: String,
    resource_dir: PathBuf,
    /// Start time from fmi2SetupExperiment.
    pending_t0: f64,
    /// Built at the end of initialisation (or when outputs are read before).
    run: Option<Run>,
}

/// The position of target sample `k` on the frame's time grid: (the frame steps to commit
/// before evaluating it, the interpolation weight toward the step after the last committed one;
/// `None` when the sample falls on a frame step).
fn frame_position(k: u64, sample_time_s: f64) -> (u64, Option<f64>) {
    let s = k as f64 * (sample_time_s / DT_S);
    let r = s.round();
    if (s - r).abs() <= 1e-9 * s.max(1.0) {
        (r as u64, None)
    } else {
        let j0 = s.floor();
        (j0 as u64 + 1, Some(s - j0))
    }
}

impl RigTargetFmu {
    /// The parameters.
    pub fn params(&self) -> &TargetParams {
        &self.params
    }

    /// The parameters, to change them outside an FMI host (call [`Model::parameters_changed`]
    /// after).
    pub fn params_mut(&mut self) -> &mut TargetParams {
        &mut self.params
    }

    /// The number of actuators of the rig.
    pub fn actuators(&self) -> usize {
        self.n
    }

    /// The signal, built from the current parameters.
    fn source(&self) -> Result<Source, String> {
        let p = &self.params;
        let spec = p.signal.trim();
        let err = |e: String| format!("signal = \"{spec}\": {e}");
        if !p.target_scale.is_finite() {
            return Err(format!(
                "target_scale = {}: must be finite",
                marths_fmi2::readable(p.target_scale)
            ));
        }
        if spec.is_empty() {
            return Err(format!(
                "signal = \"\": expected one of {}, {CHIRP_SIGNAL} or the path of a CSV file time_s,x_1,...,x_{}",
                RECORD_SIGNALS.join(", "),
                self.n
            ));
        }
        if RECORD_SIGNALS.contains(&spec) {
            if !(0.0..=100.0).contains(&p.ground_motion_scale) {
                return Err(format!(
                    "ground_motion_scale = {} must be within [0, 100]",
                    marths_fmi2::readable(p.ground_motion_scale)
                ));
            }
            let record = load_record(spec, Some(&self.resource_dir)).map_err(err)?;
            let factor = mm_to(&self.displacement_unit).unwrap_or(1.0);
            return Ok(Source::Record(Box::new(Frame {
                structure: Structure::new(FrameKind::Reference, DT_S),
                record,
                scale: p.ground_motion_scale,
                hint: 0,
                factor,
            })));
        }
        if spec == CHIRP_SIGNAL {
            let chirp = Chirp {
                amplitude: p.chirp_amplitude,
                f0_hz: p.chirp_f0_hz,
                f1_hz: p.chirp_f1_hz,
                duration_s: p.chirp_duration_s,
            };
            if !(chirp.duration_s > 0.0 && chirp.duration_s.is_finite()) {
                return Err(format!(
                    "chirp_duration = {} s: must be > 0",
                    marths_fmi2::readable(chirp.duration_s)
                ));
            }
            for (name, f) in [("chirp_f0", chirp.f0_hz), ("chirp_f1", chirp.f1_hz)] {
                if !(f >= 0.0 && f.is_finite()) {
                    return Err(format!(
                        "{name} = {} Hz: must be >= 0",
                        marths_fmi2::readable(f)
                    ));
                }
            }
            return Ok(Source::Chirp(chirp));
        }
        let path = Path::new(spec);
        let path = if path.is_absolute() {
            path.to_path_buf()
        } else {
            self.resource_dir.join(path)
        };
        let text = std::fs::read_to_string(&path).map_err(|e| {
            err(format!(
                "{}: cannot read ({e}); a signal is one of {}, {CHIRP_SIGNAL} or the path of a CSV file \
                 time_s,x_1,...,x_{} (absolute, or relative to the resources folder {})",
                path.display(),
                RECORD_SIGNALS.join(", "),
                self.n,
                self.resource_dir.display()
            ))
        })?;
        let file = TargetFile::parse(&path.display().to_string(), &text, self.n).map_err(err)?;
        Ok(Source::File(file, 0))
    }

    /// The run, built now from the current parameters if needed (so that outputs can be read in
    /// Initialization Mode too).
    fn ensure_run(&mut self) -> Result<&mut Run, String> {
        if self.run.is_none() {
            let source = self.source()?;
            self.run = Some(Run {
                source,
                t0: self.pending_t0,
                k: 0,
                tick: 0,
            });
        }
        Ok(self.run.as_mut().expect("ensured"))
    }

    /// Commits frame steps until target sample `k` can be evaluated.
    fn catch_up(frame: &mut Frame, t0: f64, k: u64, sample_time_s: f64) {
        let (needed, _) = frame_position(k, sample_time_s);
        while frame.structure.steps() < needed {
            let j = frame.structure.steps();
            let ag = frame.ag(t0, j);
            frame.structure.commit(ag, InterfaceForce::ZERO);
        }
    }
}

impl Model for RigTargetFmu {
    type Outputs = Targets;

    fn table() -> &'static RigTargetTable {
        &EMBEDDED
    }

    fn table_for(resources: Option<&Path>) -> Result<&'static RigTargetTable, String> {
        let (text, path) = marths_rig::read_from_resources(resources, IDENTIFIER)?;
        table_of_rig_text(&text, &path)
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        let (text, path) = marths_rig::read_from_resources(ctx.resource_dir(), IDENTIFIER)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let rig = Rig::from_str(&text, &path).map_err(|e| e.to_string())?;
        if !dir.join("ground_motions").is_dir() {
            ctx.log_warning(&format!(
                "the resources folder {} has no ground_motions/ folder (a wrong fmuResourceLocation?): \
                 the records will be read from the copies built into this binary",
                dir.display()
            ));
        }
        Ok(Self {
            params: TargetParams::default(),
            n: rig.actuators,
            sample_time_s: rig.target_sample_time,
            ticks_per_sample: (rig.target_sample_time / rig.sample_time).round().max(1.0) as u64,
            displacement_unit: rig.units.displacement.clone(),
            resource_dir: dir.to_path_buf(),
            pending_t0: 0.0,
            run: None,
        })
    }

    fn evaluate(&mut self) -> Result<Targets, String> {
        let (n, ts) = (self.n, self.sample_time_s);
        let scale = self.params.target_scale;
        let run = self.ensure_run()?;
        let (t0, k) = (run.t0, run.k);
        let t = t0 + k as f64 * ts;
        let mut out = [0.0; MAX_ACTUATORS];
        match &mut run.source {
            Source::Record(frame) => {
                // do_step committed the frame steps up to this sample.
                let j = frame.structure.steps();
                let ag = frame.ag(t0, j);
                let now = frame
                    .structure
                    .evaluate(ag, InterfaceForce::ZERO)
                    .x_target_mm;
                let targets = match frame_position(k, ts).1 {
                    None => now,
                    Some(w) => {
                        let before = frame.structure.outputs().x_target_mm;
                        [0, 1].map(|c| before[c] + (now[c] - before[c]) * w)
                    }
                };
                for (i, o) in out[..n].iter_mut().enumerate() {
                    *o = targets[i % 2] * frame.factor * scale;
                }
            }
            Source::Chirp(chirp) => {
                for (i, o) in out[..n].iter_mut().enumerate() {
                    *o = chirp.value(i, t) * scale;
                }
            }
            Source::File(file, hint) => {
                let x = file.at(t, hint);
                for (o, x) in out[..n].iter_mut().zip(x) {
                    *o = x * scale;
                }
            }
        }
        Ok(out)
    }

    fn parameters_changed(&mut self) {
        self.run = None;
    }

    fn sample_time(&self) -> SampleTime {
        SampleTime {
            seconds: self.sample_time_s / self.ticks_per_sample as f64,
            parameter: "sample_time (of the rig file)",
        }
    }

    fn enter_initialization_mode(
        &mut self,
        experiment: &Experiment,
        _ctx: &Context,
    ) -> Result<(), String> {
        self.run = None;
        self.pending_t0 = experiment.start_time;
        Ok(())
    }

    fn exit_initialization_mode(&mut self, ctx: &Context) -> Result<(), String> {
        let nyquist = 0.5 / self.sample_time_s;
        let p = &self.params;
        if p.signal.trim() == CHIRP_SIGNAL && p.chirp_f0_hz.max(p.chirp_f1_hz) > nyquist {
            ctx.log_warning(&format!(
                "the sweep reaches {} Hz, beyond the Nyquist frequency {nyquist} Hz of the target \
                 sample time {} s: the sampled targets alias",
                p.chirp_f0_hz.max(p.chirp_f1_hz),
                self.sample_time_s
            ));
        }
        self.ensure_run()?;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, _h: f64, _ctx: &Context) -> Result<(), StepError> {
        let ts = self.sample_time_s;
        let run = self
            .run
            .as_mut()
            .ok_or_else(|| StepError::Error("not initialised".into()))?;
        run.tick += 1;
        if run.tick < self.ticks_per_sample {
            return Ok(());
        }
        run.tick = 0;
        run.k += 1;
        if let Source::Record(frame) = &mut run.source {
            Self::catch_up(frame, run.t0, run.k, ts);
            if !frame.structure.state_is_finite() {
                return Err(StepError::Error(format!(
                    "the frame's state became non-finite at step {}",
                    frame.structure.steps()
                )));
            }
        }
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        // The parameters are the table's: the layer saves them.
        w.write_f64(self.pending_t0);
        w.write_bool(self.run.is_some());
        if let Some(run) = &self.run {
            w.write_f64(run.t0);
            w.write_u64(run.k);
            w.write_u64(run.tick);
            if let Source::Record(frame) = &run.source {
                let s = frame.structure.state();
                w.write_u64(s.steps);
                w.write_f64(s.ag_mps2);
                w.write_f64s(s.q.as_slice());
                w.write_f64s(s.qd.as_slice());
                w.write_f64s(s.qdd.as_slice());
            }
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        self.pending_t0 = r.read_f64()?;
        self.run = None;
        if r.read_bool()? {
            let t0 = r.read_f64()?;
            let k = r.read_u64()?;
            let tick = r.read_u64()?;
            // Rebuilt from the restored parameters, checked as the run that saved the state was.
            let run = self.ensure_run()?;
            run.t0 = t0;
            run.k = k;
            run.tick = tick;
            if let Source::Record(frame) = &mut run.source {
                let steps = r.read_u64()?;
                let ag = r.read_f64()?;
                let (q, qd, qdd) = (r.read_f64s()?, r.read_f64s()?, r.read_f64s()?);
                let state = crate::State {
                    q: q.into(),
                    qd: qd.into(),
                    qdd: qdd.into(),
                    steps,
                    ag_mps2: ag,
                };
                frame
                    .structure
                    .set_state(&state)
                    .map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }
}
