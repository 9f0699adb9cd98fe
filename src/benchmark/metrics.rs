//! The benchmark's evaluation criteria J1-J10 (Condori Uribe et al. 2023; definitions as in the
//! benchmark package's code: standard deviations with N - 1, whole record).
//!
//! | J | what | signals |
//! |---|---|---|
//! | J1_i | delay (ms): lag maximising the cross-correlation, positive when the measurement lags | x_target_i, x_meas_i |
//! | J2_i | 100 std(xm - xt) / std(xt) | same |
//! | J3_i | 100 max abs(xm - xt) / max abs(xt) | same |
//! | J4_i | as J1 for the estimated actuator displacement (the package copies J1 by mistake; here it is computed) | x_target_i, x_est_i |
//! | J5, J6 | as J2, J3 for the interface estimate vs the NS target | (x, theta) est vs ns |
//! | J7, J9 | as J2, J3 for the interface estimate vs the reference structure | (x, theta) est vs ref |
//! | J8, J10 | as J2, J3 for the NS vs the reference structure | x2, theta2, x3, theta3 |

use crate::engine::stats::{delay_ms, normalised_peak_error, normalised_rms_error, rms_above};
use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use std::collections::HashMap;

/// The actuator-tracking criteria J2 and J3, per actuator, as named in `metrics.json`.
pub const TRACKING_KEYS: [&str; 4] = ["J2_1", "J2_2", "J3_1", "J3_2"];

/// The global criteria J7-J10 (interface against the reference, substructure against the
/// reference), as named in `metrics.json`: the columns of the paper's Table 2.
pub const GLOBAL_KEYS: [&str; 12] = [
    "J7_x",
    "J7_theta",
    "J8_x2",
    "J8_theta2",
    "J8_x3",
    "J8_theta3",
    "J9_x",
    "J9_theta",
    "J10_x2",
    "J10_theta2",
    "J10_x3",
    "J10_theta3",
];

/// The recorded signals the criteria need (all of equal length, sampled at `fs_hz`).
#[derive(Debug, Clone, Default)]
pub struct Signals {
    /// Sampling frequency of every signal (Hz; the benchmark's 1024); converts J1 and J4 from
    /// samples to ms.
    pub fs_hz: f64,
    /// Actuator targets (mm), from the numerical substructure.
    pub x_target: [Vec<f64>; 2],
    /// Measured actuator displacements (mm).
    pub x_meas: [Vec<f64>; 2],
    /// Estimated actuator displacements (mm).
    pub x_act_est: [Vec<f64>; 2],
    /// Interface [x (mm), theta (rad)] rebuilt by the coupler kinematics from the estimated
    /// actuator displacements (the plant's `x_est`, `theta_est`).
    pub interface_est: [Vec<f64>; 2],
    /// Interface [x (mm), theta (rad)] of the numerical substructure (the NS's `x`, `theta`).
    pub interface_ns: [Vec<f64>; 2],
    /// Interface [x (mm), theta (rad)] of the reference structure (its `x`, `theta`).
    pub interface_ref: [Vec<f64>; 2],
    /// Storeys 2 and 3 [x2 (m), theta2 (rad), x3 (m), theta3 (rad)] of the numerical substructure.
    pub storeys_ns: [Vec<f64>; 4],
    /// Storeys 2 and 3 [x2 (m), theta2 (rad), x3 (m), theta3 (rad)] of the reference structure.
    pub storeys_ref: [Vec<f64>; 4],
}

/// J1-J10.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// J1 per actuator (ms): the lag of the largest cross-correlation of the measured displacement
    /// with the target, positive when the measurement lags, in steps of 1000/fs.
    pub j1_ms: [f64; 2],
    /// J2 per actuator (%): `100 std(x_meas - x_target) / std(x_target)`.
    pub j2: [f64; 2],
    /// J3 per actuator (%): `100 max|x_meas - x_target| / max|x_target|`.
    pub j3: [f64; 2],
    /// J4 per actuator (ms): J1 for the estimated actuator displacement.
    pub j4_ms: [f64; 2],
    /// J5 for [x, theta] (%): `100 std(est - ns) / std(ns)` of the interface.
    pub j5: [f64; 2],
    /// J6 for [x, theta] (%): `100 max|est - ns| / max|ns|` of the interface.
    pub j6: [f64; 2],
    /// J7 for [x, theta] (%): `100 std(est - ref) / std(ref)` of the interface.
    pub j7: [f64; 2],
    /// J9 for [x, theta] (%): `100 max|est - ref| / max|ref|` of the interface.
    pub j9: [f64; 2],
    /// J8 for [x2, theta2, x3, theta3] (%): `100 std(ns - ref) / std(ref)` of storeys 2 and 3.
    pub j8: [f64; 4],
    /// J10 for [x2, theta2, x3, theta3] (%): `100 max|ns - ref| / max|ref|` of storeys 2 and 3.
    pub j10: [f64; 4],
}

/// The values of `parts`, one after the other (12 in all).
fn flatten<const N: usize>(parts: [&[f64]; N]) -> [f64; 12] {
    debug_assert_eq!(parts.iter().map(|p| p.len()).sum::<usize>(), 12);
    let mut out = [0.0; 12];
    for (o, v) in out.iter_mut().zip(parts.into_iter().flatten()) {
        *o = *v;
    }
    out
}

impl Metrics {
    /// J1-J10 of `s` (docs/benchmark.md "Evaluation criteria"). `Err` when a signal has fewer
    /// than 3 samples, the lengths differ, or a value is NaN or infinite (a diverged run).
    pub fn compute(s: &Signals) -> Result<Self> {
        let n = s.x_target[0].len();
        let all: Vec<&Vec<f64>> = s
            .x_target
            .iter()
            .chain(&s.x_meas)
            .chain(&s.x_act_est)
            .chain(&s.interface_est)
            .chain(&s.interface_ns)
            .chain(&s.interface_ref)
            .chain(&s.storeys_ns)
            .chain(&s.storeys_ref)
            .collect();
        if n < 3 || all.iter().any(|v| v.len() != n) {
            bail!("J1-J10 need at least 3 samples of every signal, all of equal length");
        }
        if all.iter().any(|v| v.iter().any(|x| !x.is_finite())) {
            bail!("a recorded signal contains NaN or infinity: the run diverged");
        }
        let f2 = |f: &dyn Fn(usize) -> f64| [f(0), f(1)];
        let f4 = |f: &dyn Fn(usize) -> f64| [f(0), f(1), f(2), f(3)];
        let j1_ms = f2(&|i| delay_ms(&s.x_target[i], &s.x_meas[i], s.fs_hz));
        Ok(Self {
            j1_ms,
            j2: f2(&|i| normalised_rms_error(&s.x_meas[i], &s.x_target[i])),
            j3: f2(&|i| normalised_peak_error(&s.x_meas[i], &s.x_target[i])),
            // The estimate is often the measurement itself (no estimator): then J4 is J1.
            j4_ms: f2(&|i| {
                if s.x_act_est[i] == s.x_meas[i] {
                    j1_ms[i]
                } else {
                    delay_ms(&s.x_target[i], &s.x_act_est[i], s.fs_hz)
                }
            }),
            j5: f2(&|i| normalised_rms_error(&s.interface_est[i], &s.interface_ns[i])),
            j6: f2(&|i| normalised_peak_error(&s.interface_est[i], &s.interface_ns[i])),
            j7: f2(&|i| normalised_rms_error(&s.interface_est[i], &s.interface_ref[i])),
            j9: f2(&|i| normalised_peak_error(&s.interface_est[i], &s.interface_ref[i])),
            j8: f4(&|i| normalised_rms_error(&s.storeys_ns[i], &s.storeys_ref[i])),
            j10: f4(&|i| normalised_peak_error(&s.storeys_ns[i], &s.storeys_ref[i])),
        })
    }

    /// The local criteria J1-J6 in the benchmark's order (J1_1, J1_2, J2_1, ..., J6_theta).
    pub fn local(&self) -> [f64; 12] {
        flatten([
            &self.j1_ms[..],
            &self.j2,
            &self.j3,
            &self.j4_ms,
            &self.j5,
            &self.j6,
        ])
    }

    /// The global criteria J7-J10 in the order of [`GLOBAL_KEYS`] (the paper's Table 2).
    pub fn global(&self) -> [f64; 12] {
        flatten([&self.j7[..], &self.j8, &self.j9, &self.j10])
    }

    /// The names of [`named`](Self::named), in the same order (values zero).
    pub fn named_keys() -> Vec<(String, f64)> {
        Self {
            j1_ms: [0.0; 2],
            j2: [0.0; 2],
            j3: [0.0; 2],
            j4_ms: [0.0; 2],
            j5: [0.0; 2],
            j6: [0.0; 2],
            j7: [0.0; 2],
            j9: [0.0; 2],
            j8: [0.0; 4],
            j10: [0.0; 4],
        }
        .named()
    }

    /// Named values, in the benchmark's order (`J1_1`, `J1_2`, ..., `J10_theta3`).
    pub fn named(&self) -> Vec<(String, f64)> {
        const ACT: &[&str] = &["1", "2"];
        const ITF: &[&str] = &["x", "theta"];
        const ST: &[&str] = &["x2", "theta2", "x3", "theta3"];
        let groups: [(&str, &[&str], &[f64]); 10] = [
            ("J1", ACT, &self.j1_ms),
            ("J2", ACT, &self.j2),
            ("J3", ACT, &self.j3),
            ("J4", ACT, &self.j4_ms),
            ("J5", ITF, &self.j5),
            ("J6", ITF, &self.j6),
            ("J7", ITF, &self.j7),
            ("J8", ST, &self.j8),
            ("J9", ITF, &self.j9),
            ("J10", ST, &self.j10),
        ];
        let mut v = Vec::with_capacity(28);
        for (name, suffixes, values) in groups {
            for (s, x) in suffixes.iter().zip(values) {
                v.push((format!("{name}_{s}"), *x));
            }
        }
        v
    }

    /// A JSON object of [`named`](Self::named): `{"J1_1": ..., ..., "J10_theta3": ...}` (the
    /// content of a run's metrics.json).
    pub fn to_json(&self) -> Value {
        let mut m = serde_json::Map::new();
        for (k, v) in self.named() {
            m.insert(k, json!(v));
        }
        Value::Object(m)
    }

    /// A fixed-width table of J1-J10.
    pub fn table(&self) -> String {
        let mut s = String::new();
        s += &format!("  {:<42} {:>9}\n", "criterion", "value");
        let unit = |k: &str| {
            if k.starts_with("J1_") || k.starts_with("J4_") {
                "ms"
            } else {
                "%"
            }
        };
        let label = |k: &str| -> String {
            let (j, what) = k.split_once('_').unwrap();
            let desc = match j {
                "J1" => "delay",
                "J2" => "RMS tracking error",
                "J3" => "peak tracking error",
                "J4" => "delay of the estimate",
                "J5" => "RMS estimate vs NS",
                "J6" => "peak estimate vs NS",
                "J7" => "RMS estimate vs reference",
                "J8" => "RMS NS vs reference",
                "J9" => "peak estimate vs reference",
                "J10" => "peak NS vs reference",
                _ => "",
            };
            let who = if what.chars().all(|c| c.is_ascii_digit()) {
                format!("actuator {what}")
            } else {
                what.to_string()
            };
            format!("{j} {desc} ({who})")
        };
        for (k, v) in self.named() {
            s += &format!("  {:<42} {:>9.4} {}\n", label(&k), v, unit(&k));
        }
        s
    }
}

/// Builds the signals from result columns named `<plant>.x_meas_1`, `<ns>.x_target_1`, etc.
pub fn signals_from_columns(
    cols: &HashMap<String, Vec<f64>>,
    plant: &str,
    ns: &str,
    reference: &str,
    fs_hz: f64,
) -> Result<Signals> {
    let get = |inst: &str, var: &str| -> Result<Vec<f64>> {
        let key = format!("{inst}.{var}");
        cols.get(&key)
            .cloned()
            .with_context(|| format!("results have no column '{key}'"))
    };
    Ok(Signals {
        fs_hz,
        x_target: [get(ns, "x_target_1")?, get(ns, "x_target_2")?],
        x_meas: [get(plant, "x_meas_1")?, get(plant, "x_meas_2")?],
        x_act_est: [get(plant, "x_act_est_1")?, get(plant, "x_act_est_2")?],
        interface_est: [get(plant, "x_est")?, get(plant, "theta_est")?],
        interface_ns: [get(ns, "x")?, get(ns, "theta")?],
        interface_ref: [get(reference, "x")?, get(reference, "theta")?],
        storeys_ns: [
            get(ns, "x2")?,
            get(ns, "theta2")?,
            get(ns, "x3")?,
            get(ns, "theta3")?,
        ],
        storeys_ref: [
            get(reference, "x2")?,
            get(reference, "theta2")?,
            get(reference, "x3")?,
            get(reference, "theta3")?,
        ],
    })
}

/// J1-J3 of a tracking run (paper Table 1): target from the instance `target`, measurement from `plant`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingMetrics {
    /// J1 per actuator (ms), as [`Metrics::j1_ms`].
    pub j1_ms: Vec<f64>,
    /// J2 per actuator (%), as [`Metrics::j2`].
    pub j2: Vec<f64>,
    /// J3 per actuator (%), as [`Metrics::j3`].
    pub j3: Vec<f64>,
}

/// J1-J3 of the recorded columns `cols` (`instance.variable`): the targets `x_target_i` of
/// instance `target` against the measurements `x_meas_i` of instance `plant`, i = 1, 2, ... as far
/// as both are recorded (at least 1), sampled at `fs_hz` (Hz); NaN for an actuator whose target
/// does not move. `Err` names a missing column.
pub fn tracking_metrics(
    cols: &HashMap<String, Vec<f64>>,
    target: &str,
    plant: &str,
    fs_hz: f64,
) -> Result<TrackingMetrics> {
    let get = |inst: &str, var: &str| -> Result<&Vec<f64>> {
        let key = format!("{inst}.{var}");
        cols.get(&key)
            .with_context(|| format!("results have no column '{key}'"))
    };
    let mut m = TrackingMetrics {
        j1_ms: Vec::new(),
        j2: Vec::new(),
        j3: Vec::new(),
    };
    for i in 1.. {
        let xt = get(target, &format!("x_target_{i}"));
        let xm = get(plant, &format!("x_meas_{i}"));
        let (xt, xm) = match (xt, xm) {
            (Ok(xt), Ok(xm)) => (xt, xm),
            (Err(e), _) | (_, Err(e)) if i == 1 => return Err(e),
            (Ok(_), Err(e)) | (Err(e), Ok(_)) => return Err(e),
            _ => break,
        };
        // A target that does not move has no delay and no relative error: NaN (null in JSON).
        let moves = xt.iter().any(|x| *x != xt[0]);
        let or_nan = |v: f64| if moves { v } else { f64::NAN };
        m.j1_ms.push(or_nan(delay_ms(xt, xm, fs_hz)));
        m.j2.push(or_nan(normalised_rms_error(xm, xt)));
        m.j3.push(or_nan(normalised_peak_error(xm, xt)));
    }
    Ok(m)
}

impl TrackingMetrics {
    /// A JSON object `{"J1_1": ..., "J1_2": ..., ..., "J3_n": ...}`.
    pub fn to_json(&self) -> Value {
        let mut o = serde_json::Map::new();
        for (name, values) in [("J1", &self.j1_ms), ("J2", &self.j2), ("J3", &self.j3)] {
            for (i, v) in values.iter().enumerate() {
                let v = if v.is_nan() { Value::Null } else { json!(v) };
                o.insert(format!("{name}_{}", i + 1), v);
            }
        }
        Value::Object(o)
    }

    /// A fixed-width table of J1-J3, one column per actuator.
    pub fn table(&self) -> String {
        let row = |label: &str, cells: Vec<String>| format!("  {label:<24}{}\n", cells.join("   "));
        let n = self.j1_ms.len();
        let mut out = row(
            "criterion",
            (1..=n)
                .map(|i| format!("{:>10}", format!("actuator {i}")))
                .collect(),
        );
        for (label, values) in [
            ("J1 delay (ms)", &self.j1_ms),
            ("J2 RMS error (%)", &self.j2),
            ("J3 peak error (%)", &self.j3),
        ] {
            let cell = |v: &f64| {
                if v.is_nan() {
                    format!("{:>10}", "n/a")
                } else {
                    format!("{v:>10.4}")
                }
            };
            out += &row(label, values.iter().map(cell).collect());
        }
        out
    }
}

/// Whether the commands of a rig's run stayed within the rig's command limits (its rig file's
/// `command_limit`, which its virtual rig reports as `command_limit_i`): the rig's counterpart of
/// [`Realizability`], on the commands themselves.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandLimits {
    /// Largest |u_i|, in the command unit.
    pub peak: Vec<f64>,
    /// The limit per actuator.
    pub limit: Vec<f64>,
    /// Time with |u_i| beyond the limit (s).
    pub time_beyond_s: Vec<f64>,
    /// RMS of the command's content above [`HIGH_FREQUENCY_HZ`].
    pub hf_rms: Vec<f64>,
}

impl CommandLimits {
    /// The commands `<controller>.u_i` against the limits `<plant>.command_limit_i` (recorded
    /// parameters `params`), i = 1, 2, ... while both exist; `None` when the plant reports no
    /// limits (0 means none was given for any actuator).
    pub fn of_run(
        cols: &HashMap<String, Vec<f64>>,
        params: &[(String, f64)],
        controller: &str,
        plant: &str,
        fs_hz: f64,
    ) -> Option<Self> {
        let mut out = Self {
            peak: Vec::new(),
            limit: Vec::new(),
            time_beyond_s: Vec::new(),
            hf_rms: Vec::new(),
        };
        for i in 1.. {
            let key = format!("{plant}.command_limit_{i}");
            let Some(&(_, limit)) = params.iter().find(|(k, _)| *k == key) else {
                break;
            };
            let u = cols.get(&format!("{controller}.u_{i}"))?;
            out.peak
                .push(u.iter().fold(0.0, |m: f64, x| m.max(x.abs())));
            out.time_beyond_s
                .push(u.iter().filter(|x| limit > 0.0 && x.abs() > limit).count() as f64 / fs_hz);
            out.hf_rms.push(rms_above(u, fs_hz, HIGH_FREQUENCY_HZ));
            out.limit.push(limit);
        }
        (out.limit.iter().any(|l| *l > 0.0)).then_some(out)
    }

    /// Whether every command stayed within its limit (an actuator without a limit, 0, always does).
    pub fn realizable(&self) -> bool {
        self.peak
            .iter()
            .zip(&self.limit)
            .all(|(p, l)| *l <= 0.0 || p <= l)
    }

    /// A JSON object: `peak_i`, `limit_i`, `time_beyond_limit_s_i`, `hf_rms_i`, `realizable`.
    pub fn to_json(&self) -> Value {
        let mut o = serde_json::Map::new();
        for i in 0..self.peak.len() {
            o.insert(format!("peak_{}", i + 1), json!(self.peak[i]));
            o.insert(format!("limit_{}", i + 1), json!(self.limit[i]));
            o.insert(
                format!("time_beyond_limit_s_{}", i + 1),
                json!(self.time_beyond_s[i]),
            );
            o.insert(format!("hf_rms_{}", i + 1), json!(self.hf_rms[i]));
        }
        o.insert("realizable".into(), json!(self.realizable()));
        Value::Object(o)
    }

    /// A fixed-width table, one column per actuator, with the verdict last.
    pub fn table(&self) -> String {
        let row =
            |label: String, cells: Vec<String>| format!("  {label:<37}{}\n", cells.join("   "));
        let n = self.peak.len();
        let mut out = row(
            "command".into(),
            (1..=n)
                .map(|i| format!("{:>10}", format!("actuator {i}")))
                .collect(),
        );
        let cells = |v: &[f64], p: usize| v.iter().map(|x| format!("{x:>10.p$}")).collect();
        out += &row("limit (the rig file's)".into(), cells(&self.limit, 3));
        out += &row("peak |u|".into(), cells(&self.peak, 3));
        out += &row(
            "time beyond the limit (s)".into(),
            cells(&self.time_beyond_s, 3),
        );
        out += &row(
            format!("RMS above {HIGH_FREQUENCY_HZ:.0} Hz"),
            cells(&self.hf_rms, 4),
        );
        out += &if self.realizable() {
            "  realizable: every command within the rig's limit\n".to_string()
        } else {
            "  NOT REALIZABLE: a command goes beyond the rig's limit\n".to_string()
        };
        out
    }
}

/// The frequency above which a command counts as high-frequency content: what a servo-valve
/// cannot follow (the actuators' bandwidth is about 50-63 Hz, docs/benchmark.md "Control plant").
pub const HIGH_FREQUENCY_HZ: f64 = 100.0;

/// Whether the commands a run sent could be executed by the benchmark's valves: the command
/// voltages against their limit (docs/benchmark.md "Command voltage"), and how much of the command
/// lies above [`HIGH_FREQUENCY_HZ`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Realizability {
    /// Largest |V_i| (V).
    pub peak_v: [f64; 2],
    /// The valves' limit (V).
    pub limit_v: f64,
    /// Time with |V_i| beyond the limit (s).
    pub time_beyond_s: [f64; 2],
    /// RMS of the command u_i (mm).
    pub rms_mm: [f64; 2],
    /// RMS of the command's content above [`HIGH_FREQUENCY_HZ`] (mm).
    pub hf_rms_mm: [f64; 2],
}

impl Realizability {
    /// The realizability of the command voltages `v` (V, one sample per 1/`fs_hz` s) of the
    /// benchmark's valves ([`marths_benchmark::COMMAND_VOLTAGE`]).
    pub fn of_voltages(v: [&[f64]; 2], fs_hz: f64) -> Self {
        let cv = marths_benchmark::COMMAND_VOLTAGE;
        let f2 = |f: &dyn Fn(usize) -> f64| [f(0), f(1)];
        let u: [Vec<f64>; 2] = std::array::from_fn(|i| {
            v[i].iter()
                .map(|&vi| {
                    let mut w = [0.0; 2];
                    w[i] = vi;
                    cv.commands(w)[i]
                })
                .collect()
        });
        Self {
            peak_v: f2(&|i| v[i].iter().fold(0.0, |m: f64, x| m.max(x.abs()))),
            limit_v: cv.limit_v,
            time_beyond_s: f2(&|i| {
                v[i].iter().filter(|x| x.abs() > cv.limit_v).count() as f64 / fs_hz
            }),
            rms_mm: f2(&|i| {
                (u[i].iter().map(|x| x * x).sum::<f64>() / u[i].len().max(1) as f64).sqrt()
            }),
            hf_rms_mm: f2(&|i| rms_above(&u[i], fs_hz, HIGH_FREQUENCY_HZ)),
        }
    }

    /// The realizability of the recorded `<plant>.v_1`, `<plant>.v_2` columns; `None` when the
    /// recording has no such columns (a system without the benchmark's plant).
    pub fn of_columns(cols: &HashMap<String, Vec<f64>>, plant: &str, fs_hz: f64) -> Option<Self> {
        let v1 = cols.get(&format!("{plant}.v_1"))?;
        let v2 = cols.get(&format!("{plant}.v_2"))?;
        Some(Self::of_voltages([v1, v2], fs_hz))
    }

    /// Whether every command voltage stayed within the limit.
    pub fn realizable(&self) -> bool {
        self.peak_v.iter().all(|v| *v <= self.limit_v)
    }

    /// A JSON object: `peak_v_1`, ..., `hf_rms_mm_2`, `limit_v`, `realizable`.
    pub fn to_json(&self) -> Value {
        json!({
            "peak_v_1": self.peak_v[0], "peak_v_2": self.peak_v[1],
            "time_beyond_limit_s_1": self.time_beyond_s[0], "time_beyond_limit_s_2": self.time_beyond_s[1],
            "rms_mm_1": self.rms_mm[0], "rms_mm_2": self.rms_mm[1],
            "hf_rms_mm_1": self.hf_rms_mm[0], "hf_rms_mm_2": self.hf_rms_mm[1],
            "limit_v": self.limit_v,
            "realizable": self.realizable(),
        })
    }

    /// A fixed-width table, one column per actuator, with the verdict last.
    pub fn table(&self) -> String {
        format!(
            concat!(
                "  command                              actuator 1   actuator 2\n",
                "  peak |V| (V, limit {:.1})             {:>10.3}   {:>10.3}\n",
                "  time beyond the limit (s)            {:>10.3}   {:>10.3}\n",
                "  RMS (mm)                             {:>10.4}   {:>10.4}\n",
                "  RMS above {:.0} Hz (mm)               {:>10.4}   {:>10.4}\n",
                "  {}\n",
            ),
            self.limit_v,
            self.peak_v[0],
            self.peak_v[1],
            self.time_beyond_s[0],
            self.time_beyond_s[1],
            self.rms_mm[0],
            self.rms_mm[1],
            HIGH_FREQUENCY_HZ,
            self.hf_rms_mm[0],
            self.hf_rms_mm[1],
            if self.realizable() {
                "realizable: every command voltage within the limit".to_string()
            } else {
                format!(
                    "NOT REALIZABLE: a command voltage reaches {:.2} V, beyond the valves' +-{:.1} V",
                    self.peak_v[0].max(self.peak_v[1]),
                    self.limit_v
                )
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_and_global_follow_the_named_order() {
        let mut k = 0.0;
        let mut next = || {
            k += 1.0;
            [k, k + 0.5]
        };
        let (j1_ms, j2, j3, j4_ms, j5, j6, j7, j9) = (
            next(),
            next(),
            next(),
            next(),
            next(),
            next(),
            next(),
            next(),
        );
        let m = Metrics {
            j1_ms,
            j2,
            j3,
            j4_ms,
            j5,
            j6,
            j7,
            j9,
            j8: [20.0, 21.0, 22.0, 23.0],
            j10: [30.0, 31.0, 32.0, 33.0],
        };
        let named = m.named();
        let value = |key: &str| named.iter().find(|(k, _)| k == key).unwrap().1;
        let global: Vec<f64> = GLOBAL_KEYS.iter().map(|k| value(k)).collect();
        assert_eq!(m.global().to_vec(), global);
        let local: Vec<f64> = named[..12].iter().map(|(_, v)| *v).collect();
        assert_eq!(named[11].0, "J6_theta");
        assert_eq!(m.local().to_vec(), local);
    }
}

#[cfg(test)]
mod realizability_tests {
    use super::*;

    #[test]
    fn voltages_beyond_the_limit_are_flagged_and_timed() {
        let v1: Vec<f64> = (0..1024).map(|k| if k < 100 { 5.0 } else { 1.0 }).collect();
        let v2 = vec![-2.0; 1024];
        let r = Realizability::of_voltages([&v1, &v2], 1024.0);
        assert_eq!(r.peak_v, [5.0, 2.0]);
        assert!((r.time_beyond_s[0] - 100.0 / 1024.0).abs() < 1e-12);
        assert_eq!(r.time_beyond_s[1], 0.0);
        assert!(!r.realizable());
        assert!(r.table().contains("NOT REALIZABLE"));
        let ok = Realizability::of_voltages([&v2, &v2], 1024.0);
        assert!(ok.realizable());
    }
}
