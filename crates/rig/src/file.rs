//! The rig file's TOML schema and its validation into a [`Rig`].

use std::path::Path;

use serde::Deserialize;

use marths_control::discretize::Method;
use marths_control::rchp::{MAX_PE_WINDOW, RchpSpec, Weights};
use marths_control::{C64, Mat, StateSpace, Zpk};

use crate::{
    DEFAULT_DELAY_BAND, DEFAULT_GAMMA_FACTOR, DEFAULT_PE_ORDER, DEFAULT_PE_WINDOW, MAX_ACTUATORS,
    Rig, RigError, Units, default_weights, rank, zpk_dc,
};

/// The file as written (every key; unknown keys are refused).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigFile {
    /// Short name of the rig.
    pub name: String,
    /// What the rig is.
    #[serde(default)]
    pub description: String,
    /// Number of actuators.
    pub actuators: usize,
    /// Units of commands and displacements.
    pub units: UnitsFile,
    /// The controller's sample time, s.
    pub sample_time: f64,
    /// The targets' sample time, s (default: `sample_time`).
    pub target_sample_time: Option<f64>,
    /// Largest |command| per actuator, in the command unit.
    pub command_limit: Option<Vec<f64>>,
    /// The nominal plant.
    pub plant: PlantFile,
    /// The design choices.
    #[serde(default)]
    pub design: DesignFile,
}

/// `[units]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitsFile {
    /// Unit of the commands.
    pub command: String,
    /// Unit of the displacements.
    pub displacement: String,
}

/// `[plant]`: `form = "transfer-matrix"` with `[[plant.entry]]` tables, or
/// `form = "state-space"` with `a`, `b`, `c`, `d`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantFile {
    /// "transfer-matrix" or "state-space".
    pub form: String,
    /// Unit of the zeros and poles: "rad/s" (default) or "Hz".
    pub frequency_unit: Option<String>,
    /// The entries of a transfer matrix.
    pub entry: Option<Vec<EntryFile>>,
    /// State matrix.
    pub a: Option<Vec<Vec<f64>>>,
    /// Input matrix.
    pub b: Option<Vec<Vec<f64>>>,
    /// Output matrix.
    pub c: Option<Vec<Vec<f64>>>,
    /// Feedthrough (default zero).
    pub d: Option<Vec<Vec<f64>>>,
}

/// A root: a real number, or `[re, im]` for a complex pair (its conjugate implied).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(untagged)]
pub enum RootFile {
    /// A real root.
    Real(f64),
    /// A complex pair `re +- j im`.
    Pair([f64; 2]),
}

/// `[[plant.entry]]`: H_{output,input}, as zeros/poles with `gain` (numerator's leading
/// coefficient) or `dc_gain` (H(0)), or as `num`/`den` coefficients (highest power first, s in
/// rad/s).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntryFile {
    /// Output (measured displacement) index, 1-based.
    pub output: usize,
    /// Input (command) index, 1-based.
    pub input: usize,
    /// Zeros.
    pub zeros: Option<Vec<RootFile>>,
    /// Poles.
    pub poles: Option<Vec<RootFile>>,
    /// Leading coefficient of the numerator.
    pub gain: Option<f64>,
    /// Static gain H(0).
    pub dc_gain: Option<f64>,
    /// Numerator coefficients.
    pub num: Option<Vec<f64>>,
    /// Denominator coefficients.
    pub den: Option<Vec<f64>>,
}

/// `[design]`: every key optional.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignFile {
    /// gamma = gamma_factor gamma_min.
    pub gamma_factor: Option<f64>,
    /// W1_i = (b1 s + b0)/(s + a0): `[b1, b0, a0]` per channel.
    pub w1: Option<Vec<[f64; 3]>>,
    /// W2_i = (c1 s + 1)/(d1 s + 1): `[c1, d1]` per channel.
    pub w2: Option<Vec<[f64; 2]>>,
    /// Extrapolation order (0: off).
    pub pe_order: Option<usize>,
    /// Extrapolation window, target samples.
    pub pe_window: Option<usize>,
    /// Extrapolation horizons per channel, s (0: the designed loop's delay).
    pub pe_delay: Option<Vec<f64>>,
    /// Band of the delay average, rad/s.
    pub delay_band: Option<f64>,
}

/// Parses and validates a rig file's text.
pub(crate) fn parse(text: &str, path: &Path) -> Result<Rig, RigError> {
    let fail = |key: &str, reason: String| RigError {
        file: path.to_path_buf(),
        key: key.to_string(),
        reason,
    };
    let f: RigFile = toml::from_str(text).map_err(|e| {
        let at = e
            .span()
            .map(|s| {
                let line = text[..s.start].matches('\n').count() + 1;
                let col = s.start - text[..s.start].rfind('\n').map_or(0, |i| i + 1) + 1;
                format!("line {line}, column {col}")
            })
            .unwrap_or_else(|| "(file)".into());
        fail(&at, e.message().to_string())
    })?;
    if f.name.is_empty()
        || !f
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(fail(
            "name",
            format!(
                "{:?}: must be letters, digits, '_' or '-' (it names the FMUs)",
                f.name
            ),
        ));
    }
    let n = f.actuators;
    if !(1..=MAX_ACTUATORS).contains(&n) {
        return Err(fail(
            "actuators",
            format!("{n}: must be 1 to {MAX_ACTUATORS}"),
        ));
    }
    if !(f.sample_time.is_finite() && f.sample_time > 0.0 && f.sample_time <= 1.0) {
        return Err(fail(
            "sample_time",
            format!("{} s: must be in (0, 1] s", f.sample_time),
        ));
    }
    let target_sample_time = f.target_sample_time.unwrap_or(f.sample_time);
    let ratio = target_sample_time / f.sample_time;
    if !(target_sample_time.is_finite()
        && ratio >= 1.0 - 1e-9
        && (ratio - ratio.round()).abs() <= 1e-9 * ratio
        && target_sample_time <= 1.0)
    {
        return Err(fail(
            "target_sample_time",
            format!(
                "{target_sample_time} s: must be a whole multiple of sample_time = {} s, at most 1 s",
                f.sample_time
            ),
        ));
    }
    if let Some(l) = &f.command_limit {
        if l.len() != n {
            return Err(fail(
                "command_limit",
                format!("{} values for {n} actuators", l.len()),
            ));
        }
        if let Some((i, v)) = l
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v > 0.0))
        {
            return Err(fail(
                &format!("command_limit[{}]", i + 1),
                format!("{v}: must be finite and > 0"),
            ));
        }
    }
    let (plant, entries, notes) = plant(&f.plant, n, &fail)?;
    let dc = plant
        .dc_gain()
        .map_err(|e| fail("plant", format!("static gain: {e}")))?;
    let r = rank(&dc);
    if r < n {
        return Err(fail(
            "plant",
            format!(
                "the static gain matrix G(0) has rank {r} < {n}: some combination of the actuators cannot be held at a displacement, so no controller with integral action tracks it"
            ),
        ));
    }
    let d = &f.design;
    let weights_given = d.w1.is_some() || d.w2.is_some();
    let (weights, crossover_multiple) = match (&d.w1, &d.w2) {
        (None, None) => {
            let (w, k) = default_weights(&plant).map_err(|e| fail("design.w1", e))?;
            (w, Some(k))
        }
        (Some(w1), w2) => (
            Weights {
                w1: w1.clone(),
                w2: w2.clone().unwrap_or_else(|| vec![[0.0, 0.0]; n]),
            },
            None,
        ),
        (None, Some(_)) => {
            return Err(fail(
                "design.w2",
                "given without design.w1: the default rule shapes with W1 alone (give both, or neither)".into(),
            ));
        }
    };
    if weights.w1.len() != n {
        return Err(fail(
            "design.w1",
            format!("{} channels for {n} actuators", weights.w1.len()),
        ));
    }
    if weights.w2.len() != n {
        return Err(fail(
            "design.w2",
            format!("{} channels for {n} actuators", weights.w2.len()),
        ));
    }
    weights
        .validate()
        .map_err(|e| fail("design.w1/w2", e.to_string()))?;
    let gamma_factor = d.gamma_factor.unwrap_or(DEFAULT_GAMMA_FACTOR);
    if !(gamma_factor > 1.0 && gamma_factor <= 100.0) {
        return Err(fail(
            "design.gamma_factor",
            format!("{gamma_factor}: must be in (1, 100]"),
        ));
    }
    let delay_band = d.delay_band.unwrap_or(DEFAULT_DELAY_BAND);
    if !(delay_band > 0.0 && delay_band.is_finite()) {
        return Err(fail(
            "design.delay_band",
            format!("{delay_band} rad/s: must be > 0"),
        ));
    }
    let pe_order = d.pe_order.unwrap_or(DEFAULT_PE_ORDER);
    if pe_order > 8 {
        return Err(fail(
            "design.pe_order",
            format!("{pe_order}: must be 0 to 8"),
        ));
    }
    let pe_window = d.pe_window.unwrap_or(DEFAULT_PE_WINDOW);
    if pe_window > MAX_PE_WINDOW {
        return Err(fail(
            "design.pe_window",
            format!("{pe_window}: must be at most {MAX_PE_WINDOW}"),
        ));
    }
    let pe_delay = match &d.pe_delay {
        None => vec![None; n],
        Some(v) if v.len() != n => {
            return Err(fail(
                "design.pe_delay",
                format!("{} values for {n} actuators", v.len()),
            ));
        }
        Some(v) => {
            if let Some((i, x)) = v
                .iter()
                .enumerate()
                .find(|(_, x)| !(x.is_finite() && (0.0..=1.0).contains(*x)))
            {
                return Err(fail(
                    &format!("design.pe_delay[{}]", i + 1),
                    format!("{x} s: must be in [0, 1] s (0: the designed loop's delay)"),
                ));
            }
            v.iter().map(|&x| (x > 0.0).then_some(x)).collect()
        }
    };
    Ok(Rig {
        file: path.to_path_buf(),
        name: f.name.clone(),
        description: f.description.clone(),
        actuators: n,
        units: Units {
            command: f.units.command.clone(),
            displacement: f.units.displacement.clone(),
        },
        sample_time: f.sample_time,
        target_sample_time,
        command_limit: f.command_limit.clone(),
        plant,
        entries,
        notes,
        spec: RchpSpec {
            weights,
            gamma_factor,
            delay_band,
            delay_points: 1000,
            dt: f.sample_time,
            method: Method::Tustin,
            pe_order,
            pe_window,
            target_dt: target_sample_time,
            pe_delay,
        },
        weights_given,
        crossover_multiple,
    })
}

/// A transfer matrix as given: rows of entries.
type Entries = Vec<Vec<Zpk>>;

/// Builds the plant from `[plant]`: realised, checked proper, finite, stable and minimal; with the
/// transfer matrix as given (`None` for a state space) and the notes on what was done to it.
fn plant(
    p: &PlantFile,
    n: usize,
    fail: &dyn Fn(&str, String) -> RigError,
) -> Result<(StateSpace, Option<Entries>, Vec<String>), RigError> {
    let scale = match p.frequency_unit.as_deref() {
        None | Some("rad/s") => 1.0,
        Some("Hz") => std::f64::consts::TAU,
        Some(other) => {
            return Err(fail(
                "plant.frequency_unit",
                format!("{other:?}: must be \"rad/s\" or \"Hz\""),
            ));
        }
    };
    let mut notes = Vec::new();
    let (sys, before, entries) = match p.form.as_str() {
        "transfer-matrix" => {
            for (key, given) in [
                ("a", p.a.is_some()),
                ("b", p.b.is_some()),
                ("c", p.c.is_some()),
                ("d", p.d.is_some()),
            ] {
                if given {
                    return Err(fail(
                        &format!("plant.{key}"),
                        "a transfer-matrix plant takes [[plant.entry]] tables, not matrices".into(),
                    ));
                }
            }
            let entries = p.entry.as_deref().unwrap_or_default();
            let mut grid: Vec<Vec<Option<Zpk>>> = vec![vec![None; n]; n];
            for (k, e) in entries.iter().enumerate() {
                let key = format!("plant.entry[{}]", k + 1);
                if !(1..=n).contains(&e.output) || !(1..=n).contains(&e.input) {
                    return Err(fail(
                        &key,
                        format!(
                            "output = {}, input = {}: both must be 1 to {n}",
                            e.output, e.input
                        ),
                    ));
                }
                let z = entry(e, scale, &key, fail)?;
                let slot = &mut grid[e.output - 1][e.input - 1];
                if slot.is_some() {
                    return Err(fail(
                        &key,
                        format!("H{}{} is given twice", e.output, e.input),
                    ));
                }
                *slot = Some(z);
            }
            let mut rows = Vec::with_capacity(n);
            for (i, row) in grid.into_iter().enumerate() {
                let mut r = Vec::with_capacity(n);
                for (j, z) in row.into_iter().enumerate() {
                    r.push(z.ok_or_else(|| {
                        fail(
                            "plant.entry",
                            format!(
                                "H{}{} (command {} -> displacement {}) is missing: give every entry of the {n} x {n} matrix (gain = 0 for none)",
                                i + 1,
                                j + 1,
                                j + 1,
                                i + 1
                            ),
                        )
                    })?);
                }
                rows.push(r);
            }
            // Realised entry by entry and reduced (for a stable plant) to a minimal balanced
            // realisation: a transfer matrix has no states of its own to report as reduced.
            let sys = marths_control::zpk::tf_matrix_to_ss(&rows)
                .map_err(|e| fail("plant.entry", format!("cannot realise: {e}")))?;
            let states = sys.nstates();
            (sys, states, Some(rows))
        }
        "state-space" => {
            if p.entry.is_some() {
                return Err(fail(
                    "plant.entry",
                    "a state-space plant takes a, b, c, d, not entries".into(),
                ));
            }
            fn need<'m>(
                m: &'m Option<Vec<Vec<f64>>>,
                key: &str,
                fail: &dyn Fn(&str, String) -> RigError,
            ) -> Result<&'m [Vec<f64>], RigError> {
                m.as_deref().ok_or_else(|| {
                    fail(
                        &format!("plant.{key}"),
                        "missing (a state-space plant needs a, b and c)".into(),
                    )
                })
            }
            let a = matrix(need(&p.a, "a", fail)?, "plant.a", fail)?;
            let nx = a.nrows();
            if a.ncols() != nx || nx == 0 {
                return Err(fail(
                    "plant.a",
                    format!(
                        "{} x {}: must be square and not empty",
                        a.nrows(),
                        a.ncols()
                    ),
                ));
            }
            let b = matrix(need(&p.b, "b", fail)?, "plant.b", fail)?;
            let c = matrix(need(&p.c, "c", fail)?, "plant.c", fail)?;
            let d = match &p.d {
                Some(d) => matrix(d, "plant.d", fail)?,
                None => Mat::zeros(n, n),
            };
            for (m, key, rows, cols) in [
                (&b, "plant.b", nx, n),
                (&c, "plant.c", n, nx),
                (&d, "plant.d", n, n),
            ] {
                if m.nrows() != rows || m.ncols() != cols {
                    return Err(fail(
                        key,
                        format!(
                            "{} x {}: must be {rows} x {cols} ({nx} states, {n} actuators)",
                            m.nrows(),
                            m.ncols()
                        ),
                    ));
                }
            }
            if scale != 1.0 {
                return Err(fail(
                    "plant.frequency_unit",
                    "a state-space plant is in rad/s (s is the Laplace variable)".into(),
                ));
            }
            let sys = StateSpace::new(a, b, c, d)
                .map_err(|e| fail("plant", format!("not a state space: {e}")))?;
            (sys, nx, None)
        }
        other => {
            return Err(fail(
                "plant.form",
                format!("{other:?}: must be \"transfer-matrix\" or \"state-space\""),
            ));
        }
    };
    if let Some(p) = sys.poles().iter().find(|p| p.re >= 0.0) {
        return Err(fail(
            "plant",
            format!(
                "a pole at s = {:.6} {:+.6}j rad/s is not stable: RCHP's weights and delay-based extrapolation horizon need a stable plant (close the rig's inner displacement loop first)",
                p.re, p.im
            ),
        ));
    }
    // A transfer matrix comes realised minimal and balanced already (tf_matrix_to_ss), the very
    // realisation the benchmark controller designs for; a state space is balanced here.
    let minimal = if p.form == "transfer-matrix" {
        sys
    } else {
        sys.balreal(1e-9)
            .map_err(|e| fail("plant", format!("balanced realisation: {e}")))?
            .0
    };
    if minimal.nstates() < before {
        notes.push(format!(
            "the plant as given has {before} states, of which {} are controllable and observable: reduced to a minimal balanced realisation",
            minimal.nstates()
        ));
    }
    Ok((minimal, entries, notes))
}

/// One transfer-matrix entry.
fn entry(
    e: &EntryFile,
    scale: f64,
    key: &str,
    fail: &dyn Fn(&str, String) -> RigError,
) -> Result<marths_control::Zpk, RigError> {
    let rooted = e.zeros.is_some() || e.poles.is_some() || e.gain.is_some() || e.dc_gain.is_some();
    let coefficients = e.num.is_some() || e.den.is_some();
    let z = match (rooted, coefficients) {
        (true, true) => {
            return Err(fail(
                key,
                "give zeros/poles/gain or num/den, not both".into(),
            ));
        }
        (false, false) => {
            return Err(fail(
                key,
                "empty: give zeros, poles and gain (or dc_gain), or num and den".into(),
            ));
        }
        (false, true) => {
            let (Some(num), Some(den)) = (&e.num, &e.den) else {
                return Err(fail(key, "num and den go together".into()));
            };
            if let Some(x) = num.iter().chain(den).find(|x| !x.is_finite()) {
                return Err(fail(key, format!("coefficient {x} is not finite")));
            }
            marths_control::Zpk::from_tf(num, den).map_err(|err| fail(key, err.to_string()))?
        }
        (true, false) => {
            let roots = |r: &Option<Vec<RootFile>>, what: &str| -> Result<Vec<C64>, RigError> {
                let mut out = Vec::new();
                for (i, root) in r.iter().flatten().enumerate() {
                    let at = format!("{key}.{what}[{}]", i + 1);
                    match *root {
                        RootFile::Real(x) if x.is_finite() => out.push(C64::new(x * scale, 0.0)),
                        RootFile::Pair([re, im]) if re.is_finite() && im.is_finite() => {
                            if im == 0.0 {
                                return Err(fail(
                                    &at,
                                    "[re, 0]: write a real root as a number".into(),
                                ));
                            }
                            out.push(C64::new(re * scale, im.abs() * scale));
                            out.push(C64::new(re * scale, -im.abs() * scale));
                        }
                        _ => return Err(fail(&at, "not finite".into())),
                    }
                }
                Ok(out)
            };
            let zeros = roots(&e.zeros, "zeros")?;
            let poles = roots(&e.poles, "poles")?;
            match (e.gain, e.dc_gain) {
                (Some(_), Some(_)) => {
                    return Err(fail(key, "give gain or dc_gain, not both".into()));
                }
                (None, None) => {
                    return Err(fail(
                        key,
                        "no gain: give gain (the numerator's leading coefficient) or dc_gain (H(0))".into(),
                    ));
                }
                (Some(g), None) if !g.is_finite() => {
                    return Err(fail(&format!("{key}.gain"), format!("{g} is not finite")));
                }
                (Some(g), None) => Zpk::new(zeros, poles, g),
                (None, Some(g)) if !g.is_finite() => {
                    return Err(fail(
                        &format!("{key}.dc_gain"),
                        format!("{g} is not finite"),
                    ));
                }
                (None, Some(g)) => {
                    let unit = Zpk::new(zeros, poles, 1.0);
                    let dc = zpk_dc(&unit);
                    if !(dc.is_finite() && dc != 0.0) {
                        return Err(fail(
                            &format!("{key}.dc_gain"),
                            "the entry has a zero or pole at s = 0: give gain instead".into(),
                        ));
                    }
                    Zpk::new(unit.zeros, unit.poles, g / dc)
                }
            }
        }
    };
    if z.zeros.len() > z.poles.len() {
        return Err(fail(
            key,
            format!(
                "not proper: {} zeros and {} poles (a physical actuator's response rolls off)",
                z.zeros.len(),
                z.poles.len()
            ),
        ));
    }
    Ok(z)
}

/// A matrix from rows, every row of one length and every number finite.
fn matrix(
    rows: &[Vec<f64>],
    key: &str,
    fail: &dyn Fn(&str, String) -> RigError,
) -> Result<Mat, RigError> {
    let r = rows.len();
    let c = rows.first().map_or(0, Vec::len);
    if let Some(i) = rows.iter().position(|row| row.len() != c) {
        return Err(fail(
            key,
            format!("row {} has {} numbers, row 1 has {c}", i + 1, rows[i].len()),
        ));
    }
    if let Some((i, j)) = (0..r)
        .flat_map(|i| (0..c).map(move |j| (i, j)))
        .find(|&(i, j)| !rows[i][j].is_finite())
    {
        return Err(fail(
            &format!("{key}[{}][{}]", i + 1, j + 1),
            format!("{} is not finite", rows[i][j]),
        ));
    }
    Ok(Mat::from_fn(r, c, |i, j| rows[i][j]))
}
