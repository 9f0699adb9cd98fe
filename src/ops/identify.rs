//! `marths identify`: the test signal for a rig ([`excite`]) and, from the recording of its
//! response, the frequency-response matrix and the fitted rig file ([`fit`]); the numerics are
//! `marths_ident`'s, the workflow is docs/identification.md. Every check on the input is made
//! before anything is written: an `Err` leaves no file behind.

use anyhow::{Result, bail};
use marths_control::{C64, Zpk};
use marths_ident::excite::{Excitation, ExcitationSpec, segment_length};
use marths_ident::fit::{EntryFit, Order};
use marths_ident::recording::Recording;
use marths_ident::spectral::{CMat, FrfEstimate, estimate, zoh_factor};
use marths_rig::Rig;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The excitation as CSV text: `time,u_1,...,u_n`, time in s.
pub fn excite(spec: &ExcitationSpec) -> Result<(Excitation, String)> {
    let ex = marths_ident::excite::design(spec)?;
    let mut text = String::from("time");
    for i in 0..spec.inputs {
        write!(text, ",u_{}", i + 1)?;
    }
    text.push('\n');
    for t in 0..ex.len() {
        write!(text, "{:?}", t as f64 * spec.sample_time)?;
        for u in &ex.u {
            write!(text, ",{:?}", u[t])?;
        }
        text.push('\n');
    }
    Ok((ex, text))
}

/// How the recorded commands reached the rig between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Intersample {
    /// Held (zero-order hold, a DAC): the fitted continuous model is the measured response
    /// divided by the hold's factor [`zoh_factor`].
    Zoh,
    /// Taken as the continuous response itself.
    None,
}

/// Which bins of the estimate the fit uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lines {
    /// The even bins only: the lines of `marths identify excite` for the same band (its
    /// multisines repeat twice per segment; the odd bins hold only Hann leakage).
    Even,
    /// Every bin in the band (broadband excitation such as noise).
    All,
}

/// Which entries share poles in the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoleSharing {
    /// The entries of a column (one input's dynamics) share their poles.
    Column,
    /// Every entry has its own poles.
    Entry,
}

/// The options of `marths identify fit`.
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// The recording (CSV).
    pub csv: PathBuf,
    /// Input (command) columns.
    pub inputs: Vec<String>,
    /// Output (displacement) columns, as many as inputs.
    pub outputs: Vec<String>,
    /// The entries' orders: one for all, or one per entry in row-major order (H11, H12, ...).
    pub orders: Vec<Order>,
    /// The band to fit, Hz (`None`: from the excitation; see [`detect_band`]).
    pub band: Option<(f64, f64)>,
    /// The sample time the recording must have, s.
    pub sample_time: Option<f64>,
    /// Welch segment length (default [`segment_length`] of the band's lower edge).
    pub segment: Option<usize>,
    /// The inputs' intersample behaviour.
    pub intersample: Intersample,
    /// Bins used by the fit.
    pub lines: Lines,
    /// Which entries share poles.
    pub poles: PoleSharing,
    /// A rig file whose units, sample time, command limits and design choices the result takes.
    pub template: Option<PathBuf>,
    /// The identified rig's name.
    pub name: String,
    /// Units (command, displacement) when there is no template (default mm, mm).
    pub units: Option<(String, String)>,
    /// Largest median condition number of S_uu over the band.
    pub max_condition: f64,
}

/// The multiple coherence at and above which a bin counts as coherent (fewer than 90 % of the
/// fitted bins is a warning).
pub const COHERENT: f64 = 0.9;

/// The largest relative standard deviation of an entry's estimate,
/// `sqrt((1 - g2_i) S_yy[i] (S_uu^-1)[j][j] / segments) / |H_ij|`, at which a bin counts in the
/// report's largest errors of that entry.
pub const WELL_ESTIMATED: f64 = 0.05;

/// The quality of one fitted entry over the fitted bins.
#[derive(Debug, Clone)]
pub struct EntryReport {
    /// Output index (0-based).
    pub output: usize,
    /// Input index (0-based).
    pub input: usize,
    /// The fit.
    pub fit: EntryFit,
    /// Largest |20 log10 |H_m / H|| over the fitted bins where the entry's estimate has a relative
    /// standard deviation of at most [`WELL_ESTIMATED`], dB.
    pub max_db: f64,
    /// Largest |arg(H_m / H)| over the same bins, degrees.
    pub max_deg: f64,
    /// The model's static gain H_m(0).
    pub dc_gain: f64,
}

/// The identification's result.
pub struct Identification {
    /// The options.
    pub options: FitOptions,
    /// The recording's sample time, s.
    pub sample_time: f64,
    /// Samples in the recording.
    pub samples: usize,
    /// The band fitted, Hz.
    pub band: (f64, f64),
    /// The H1 estimate and coherence.
    pub estimate: FrfEstimate,
    /// Whether each bin of the estimate is used by the fit.
    pub used: Vec<bool>,
    /// The continuous-time response the fit sees per bin (the estimate corrected for the hold).
    pub continuous: Vec<CMat>,
    /// The fitted entries, row-major.
    pub entries: Vec<EntryReport>,
    /// Warnings for the report.
    pub warnings: Vec<String>,
    /// The rig file's text (validated).
    pub rig_text: String,
    /// The parsed rig.
    pub rig: Rig,
}

/// Parses `--order`: one order for every entry, or n^2 comma-separated ones (row-major).
pub fn parse_orders(text: &str, n: usize) -> Result<Vec<Order>> {
    let orders: Vec<Order> = text
        .split(',')
        .map(Order::parse)
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("--order {text}: {e}"))?;
    match orders.len() {
        1 => Ok(vec![orders[0]; n * n]),
        k if k == n * n => Ok(orders),
        k => bail!(
            "--order {text}: {k} orders for {n} x {n} entries (give one, or {} in row-major order H11, H12, ...)",
            n * n
        ),
    }
}

/// The odd bins' mean input power (trace of S_uu) over the even bins', over the bins of `est`.
/// A multisine whose lines are the even bins gives at most about 0.7 (Hann leakage and the
/// orthogonal design's sign changes; 0.5 for one input); lines on every bin, or broadband
/// excitation, give about 1.
pub fn odd_even_ratio(est: &FrfEstimate) -> f64 {
    let (mut even, mut odd, mut ne, mut no) = (0.0, 0.0, 0usize, 0usize);
    for (s, k) in est.suu.iter().zip(&est.bins) {
        let p: f64 = (0..s.nrows()).map(|j| s[(j, j)].re).sum();
        if k % 2 == 0 {
            even += p;
            ne += 1;
        } else {
            odd += p;
            no += 1;
        }
    }
    if ne == 0 || no == 0 || even <= 0.0 {
        return f64::INFINITY;
    }
    (odd / no as f64) / (even / ne as f64)
}

/// Largest [`odd_even_ratio`] that `--lines even` accepts.
pub const MAX_ODD_EVEN_RATIO: f64 = 0.85;

/// The band (and, with `--lines even`, the segment length) when `--band` is not given. With
/// `Lines::Even`: the smallest power-of-two segment (16 samples to 1/8 of the recording) whose
/// odd bins carry at most [`MAX_ODD_EVEN_RATIO`] of the even bins' power, the excitation's
/// grid, and on it the lowest and highest even bins with at least 0.1 of the largest power. With
/// `Lines::All`: segments of 1/8 of the recording (at most 2^16 samples) and the bins with at least
/// 1e-3 of the largest power.
pub fn detect_band(u: &[Vec<f64>], dt: f64, lines: Lines) -> Result<((f64, f64), Option<usize>)> {
    let len = u[0].len();
    let nyquist = 0.5 / dt;
    let trace = |est: &FrfEstimate| -> Vec<f64> {
        est.suu
            .iter()
            .map(|s| (0..s.nrows()).map(|j| s[(j, j)].re).sum())
            .collect()
    };
    match lines {
        Lines::Even => {
            let mut nseg = 16;
            while nseg <= len / 8 {
                let est = estimate(u, u, dt, nseg, 0.0, nyquist)?;
                let power = trace(&est);
                let max = power.iter().copied().fold(0.0, f64::max);
                let strong = power.iter().filter(|&&p| p >= 0.1 * max).count();
                if max > 0.0 && strong >= 8 && odd_even_ratio(&est) <= MAX_ODD_EVEN_RATIO {
                    let even: Vec<usize> = (0..power.len())
                        .filter(|&b| est.bins[b] % 2 == 0 && power[b] >= 0.1 * max)
                        .collect();
                    if let (Some(&lo), Some(&hi)) = (even.first(), even.last()) {
                        return Ok(((est.freq_hz[lo], est.freq_hz[hi]), Some(nseg)));
                    }
                }
                nseg *= 2;
            }
            bail!(
                "no segment length puts the inputs' lines on the even bins (an excitation of marths identify excite has them there): give --band, or --lines all for a broadband excitation"
            )
        }
        Lines::All => {
            let nseg = (len / 8).next_power_of_two().min(1 << 16) / 2;
            if nseg < 16 {
                bail!("{len} samples: too short to find the excited band (give --band)");
            }
            let est = estimate(u, u, dt, nseg, 0.0, nyquist)?;
            let power = trace(&est);
            let max = power.iter().copied().fold(0.0, f64::max);
            if max <= 0.0 {
                bail!("the inputs carry no power at any frequency: no excitation");
            }
            let first = power.iter().position(|&p| p >= 1e-3 * max).unwrap_or(0);
            let last = power.iter().rposition(|&p| p >= 1e-3 * max).unwrap_or(0);
            Ok(((est.freq_hz[first], est.freq_hz[last]), None))
        }
    }
}

/// Runs the identification; `Err` names the file, column, row or option at fault.
pub fn fit(options: FitOptions) -> Result<Identification> {
    let file = options.csv.display().to_string();
    let text = std::fs::read_to_string(&options.csv)
        .map_err(|e| anyhow::anyhow!("{file}: cannot read: {e}"))?;
    let rec = Recording::parse(&text, &options.csv)?;
    let n = options.inputs.len();
    if n == 0 || options.outputs.len() != n {
        bail!(
            "{} inputs and {} outputs: a rig file's plant is square (one displacement per actuator)",
            n,
            options.outputs.len()
        );
    }
    if n > marths_rig::MAX_ACTUATORS {
        bail!(
            "{n} inputs: a rig has at most {}",
            marths_rig::MAX_ACTUATORS
        );
    }
    let u: Vec<Vec<f64>> = options
        .inputs
        .iter()
        .map(|c| rec.column(c).map(<[f64]>::to_vec))
        .collect::<std::result::Result<_, _>>()?;
    let y: Vec<Vec<f64>> = options
        .outputs
        .iter()
        .map(|c| rec.column(c).map(<[f64]>::to_vec))
        .collect::<std::result::Result<_, _>>()?;
    let template = match &options.template {
        Some(p) => Some(Rig::from_file(p)?),
        None => None,
    };
    if let Some(rig) = &template
        && rig.actuators != n
    {
        bail!(
            "--design-from {}: a rig of {} actuators, the recording gives {n} inputs",
            rig.file.display(),
            rig.actuators
        );
    }
    let recorded_dt = rec.sample_time()?;
    let dt = match (recorded_dt, options.sample_time) {
        (Some(r), Some(g)) if (r - g).abs() > 1e-6 * g => {
            bail!("{file}: column \"time\" has a sample time of {r} s, --sample-time says {g} s")
        }
        (Some(r), _) => r,
        (None, Some(g)) => g,
        (None, None) => {
            bail!("{file}: no \"time\" column and no --sample-time: the sample time is unknown")
        }
    };
    if let Some(rig) = &template
        && (rig.sample_time - dt).abs() > 1e-6 * rig.sample_time
    {
        bail!(
            "{file}: sampled at {dt} s, the rig file {} has sample_time = {} s",
            rig.file.display(),
            rig.sample_time
        );
    }
    let orders = options.orders.clone();
    if orders.len() != n * n {
        bail!("{} orders for {n} x {n} entries", orders.len());
    }
    for (j, col) in u.iter().enumerate() {
        let mean = col.iter().sum::<f64>() / col.len() as f64;
        let var = col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / col.len() as f64;
        if var <= 0.0 {
            bail!(
                "{file}: column {:?} is constant: no excitation",
                options.inputs[j]
            );
        }
    }
    let (band, detected_segment) = match options.band {
        Some(b) => (b, None),
        None => detect_band(&u, dt, options.lines)
            .map_err(|e| anyhow::anyhow!("{file}: finding the excited band: {e}"))?,
    };
    let (f_low, f_high) = band;
    if !(f_low > 0.0 && f_low < f_high && f_high < 0.5 / dt) {
        bail!(
            "--band {f_low}:{f_high}: need 0 < F1 < F2 < the Nyquist frequency {} Hz",
            0.5 / dt
        );
    }
    let nperseg = options
        .segment
        .or(detected_segment)
        .unwrap_or_else(|| segment_length(f_low, dt));
    let seg_s = nperseg as f64 * dt;
    if seg_s * f_low < 2.0 - 1e-9 {
        bail!(
            "--segment {nperseg}: {seg_s} s holds {:.2} periods of the band's lowest frequency {f_low} Hz, at least 2 are needed",
            seg_s * f_low
        );
    }
    let min_segments = 4 * n.max(2) - 1;
    let have = marths_ident::spectral::segment_count(rec.len(), nperseg);
    if have < min_segments {
        bail!(
            "{file}: too short for the band: {} s gives {have} Welch segment(s) of {seg_s} s (two periods of {f_low} Hz each, 50 % overlap), at least {min_segments} needed ({} s): record longer or raise the band's lower edge",
            rec.len() as f64 * dt,
            (min_segments + 1) as f64 * seg_s / 2.0
        );
    }
    let est = estimate(&u, &y, dt, nperseg, f_low, f_high)?;
    // Which bins the fit uses.
    let mut used: Vec<bool> = est
        .bins
        .iter()
        .map(|k| options.lines == Lines::All || k % 2 == 0)
        .collect();
    // Excitation in band: each input's power there against its total variance.
    let df = 1.0 / seg_s;
    for j in 0..n {
        let col = &u[j];
        let mean = col.iter().sum::<f64>() / col.len() as f64;
        let var = col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / col.len() as f64;
        let in_band: f64 = est
            .suu
            .iter()
            .zip(&used)
            .filter(|(_, u)| **u)
            .map(|(s, _)| s[(j, j)].re * df)
            .sum();
        if in_band < 1e-4 * var {
            bail!(
                "{file}: column {:?} has no excitation in the band {f_low}..{f_high} Hz ({:.2e} of its power lies there)",
                options.inputs[j],
                in_band / var
            );
        }
    }
    // With --lines even the excitation's lines must be the even bins ([`odd_even_ratio`]).
    if options.lines == Lines::Even {
        let ratio = odd_even_ratio(&est);
        if ratio.is_finite() && ratio > MAX_ODD_EVEN_RATIO {
            bail!(
                "{file}: the inputs' lines are not on the even bins of {nperseg}-sample segments (the odd bins carry {ratio:.2} of the even bins' power): give --band with the lower edge the excitation was designed for, --segment with its period (printed by marths identify excite), or --lines all for a broadband excitation"
            );
        }
    }
    // Drop bins without input power (below 1e-6 of the band's largest).
    let power: Vec<f64> = est
        .suu
        .iter()
        .map(|s| (0..n).map(|j| s[(j, j)].re).sum())
        .collect();
    let pmax = power
        .iter()
        .zip(&used)
        .filter(|(_, u)| **u)
        .map(|(p, _)| *p)
        .fold(0.0, f64::max);
    for (u, p) in used.iter_mut().zip(&power) {
        *u = *u && *p >= 1e-6 * pmax;
    }
    let nused = used.iter().filter(|u| **u).count();
    let needed = orders
        .iter()
        .map(|o| o.zeros + o.poles + 1)
        .max()
        .unwrap_or(1);
    if nused < needed {
        bail!(
            "{file}: only {nused} excited frequency bins in {f_low}..{f_high} Hz for {needed} coefficients per entry: no excitation in band"
        );
    }
    if n > 1 {
        let mut conds: Vec<f64> = est
            .condition
            .iter()
            .zip(&used)
            .filter(|(_, u)| **u)
            .map(|(c, _)| *c)
            .collect();
        conds.sort_by(f64::total_cmp);
        let median = conds[conds.len() / 2];
        if median.is_nan() || median > options.max_condition {
            // The most alike pair: the largest input-input coherence, averaged over the band.
            let mut worst = (0, 1, 0.0);
            for a in 0..n {
                for b in a + 1..n {
                    let c: f64 = est
                        .suu
                        .iter()
                        .zip(&used)
                        .filter(|(_, u)| **u)
                        .map(|(s, _)| s[(a, b)].norm_sqr() / (s[(a, a)].re * s[(b, b)].re))
                        .sum::<f64>()
                        / nused as f64;
                    if c > worst.2 {
                        worst = (a, b, c);
                    }
                }
            }
            bail!(
                "{file}: the inputs are too alike to separate the entries: the median condition number of S_uu over {f_low}..{f_high} Hz is {median:.3e} (> {:.0e}); columns {:?} and {:?} have a mean coherence of {:.6} (use an orthogonal design: marths identify excite)",
                options.max_condition,
                options.inputs[worst.0],
                options.inputs[worst.1],
                worst.2
            );
        }
    }
    // The continuous-time response.
    let continuous: Vec<CMat> = est
        .h
        .iter()
        .zip(&est.freq_hz)
        .map(|(h, f)| match options.intersample {
            Intersample::Zoh => h / zoh_factor(std::f64::consts::TAU * f, dt),
            Intersample::None => h.clone(),
        })
        .collect();
    let mut warnings = Vec::new();
    let w_all: Vec<f64> = est
        .freq_hz
        .iter()
        .map(|f| std::f64::consts::TAU * f)
        .collect();
    let idx: Vec<usize> = (0..used.len()).filter(|&b| used[b]).collect();
    let w: Vec<f64> = idx.iter().map(|&b| w_all[b]).collect();
    // h[i][j][k] and its weights: the inverse of the H1 estimate's standard deviation,
    // sqrt((1 - g2_i) S_yy[i] (S_uu^-1)[j][j]) up to a constant (Bendat and Piersol 2010,
    // section 9.3.3), g2_i the output's multiple coherence, floored at 1e-8 so that noise-free
    // data keep finite weights.
    let suu_inv: Vec<Option<CMat>> = est.suu.iter().map(|m| m.clone().try_inverse()).collect();
    let data = |i: usize, j: usize| -> (Vec<C64>, Vec<f64>) {
        let h: Vec<C64> = idx.iter().map(|&b| continuous[b][(i, j)]).collect();
        let weight = idx
            .iter()
            .map(|&b| {
                let g = est.multiple_coherence[b][i].clamp(0.0, 1.0);
                let inv = suu_inv[b].as_ref().map_or(0.0, |m| m[(j, j)].re);
                let var = (1.0 - g).max(1e-8) * est.syy[b][i] * inv;
                if var > 0.0 && var.is_finite() {
                    1.0 / var.sqrt()
                } else {
                    0.0
                }
            })
            .collect();
        (h, weight)
    };
    let mut fits: Vec<Option<EntryFit>> = vec![None; n * n];
    for j in 0..n {
        let column: Vec<(Vec<C64>, Vec<f64>)> = (0..n).map(|i| data(i, j)).collect();
        match options.poles {
            PoleSharing::Column => {
                let np = orders[j].poles;
                if let Some(i) = (0..n).find(|&i| orders[i * n + j].poles != np) {
                    bail!(
                        "--order: H{}{} has {} poles, H1{} {}: with --poles column every entry of a column has the same poles (or give --poles entry)",
                        i + 1,
                        j + 1,
                        orders[i * n + j].poles,
                        j + 1,
                        np
                    );
                }
                let hs: Vec<Vec<C64>> = column.iter().map(|c| c.0.clone()).collect();
                let ws: Vec<Vec<f64>> = column.iter().map(|c| c.1.clone()).collect();
                let zs: Vec<usize> = (0..n).map(|i| orders[i * n + j].zeros).collect();
                let f = marths_ident::fit::fit_common(&w, &hs, &ws, &zs, np)
                    .map_err(|e| anyhow::anyhow!("column {}: {e}", j + 1))?;
                for (i, fi) in f.into_iter().enumerate() {
                    fits[i * n + j] = Some(fi);
                }
            }
            PoleSharing::Entry => {
                for (i, (h, weight)) in column.iter().enumerate() {
                    let f = marths_ident::fit::fit(&w, h, weight, orders[i * n + j])
                        .map_err(|e| anyhow::anyhow!("H{}{}: {e}", i + 1, j + 1))?;
                    fits[i * n + j] = Some(f);
                }
            }
        }
    }
    let mut entries = Vec::with_capacity(n * n);
    for (e, f) in fits.into_iter().enumerate() {
        let f = f.expect("every entry fitted");
        let (i, j) = (e / n, e % n);
        let (h, weight) = data(i, j);
        let (mut max_db, mut max_deg) = (0.0_f64, 0.0_f64);
        let nd = (est.segments as f64).sqrt();
        for ((wk, hk), wt) in w.iter().zip(&h).zip(&weight) {
            // The estimate's relative standard deviation: 1 / (weight |H| sqrt(segments)).
            if *wt * hk.norm() * nd * WELL_ESTIMATED < 1.0 {
                continue;
            }
            let r = f.model.eval(C64::new(0.0, *wk)) / hk;
            max_db = max_db.max((20.0 * r.norm().log10()).abs());
            max_deg = max_deg.max(r.arg().to_degrees().abs());
        }
        if f.flipped > 0 && (options.poles == PoleSharing::Entry || i == 0) {
            warnings.push(format!(
                "{}: {} unstable pole(s) of the fit reflected into the left half plane",
                if options.poles == PoleSharing::Entry {
                    format!("H{}{}", i + 1, j + 1)
                } else {
                    format!("column {}", j + 1)
                },
                f.flipped
            ));
        }
        for z in f.model.zeros.iter().filter(|z| z.re > 0.0 && z.im >= 0.0) {
            warnings.push(format!(
                "H{}{}: non-minimum-phase zero at {:.4} {:+.4}j rad/s",
                i + 1,
                j + 1,
                z.re,
                z.im
            ));
        }
        let dc = dc_gain(&f.model);
        entries.push(EntryReport {
            output: i,
            input: j,
            fit: f,
            max_db,
            max_deg,
            dc_gain: dc,
        });
    }
    for i in 0..n {
        let (low, total) = est
            .multiple_coherence
            .iter()
            .zip(&used)
            .filter(|(_, u)| **u)
            .fold((0, 0), |(l, t), (c, _)| {
                (l + usize::from(c[i] < COHERENT), t + 1)
            });
        if low * 10 > total {
            warnings.push(format!(
                "output {:?}: multiple coherence below 0.9 at {low} of {total} bins in band (noise, nonlinearity or unmeasured inputs)",
                options.outputs[i]
            ));
        }
    }
    let rig_text = rig_toml(&options, dt, band, &entries, template.as_ref(), n)?;
    let out_name = PathBuf::from(format!("{}.toml", options.name));
    let rig = Rig::from_str(&rig_text, &out_name)
        .map_err(|e| anyhow::anyhow!("the identified rig file does not validate: {e}"))?;
    Ok(Identification {
        sample_time: dt,
        samples: rec.len(),
        band,
        estimate: est,
        used,
        continuous,
        entries,
        warnings,
        rig_text,
        rig,
        options,
    })
}

/// H(0) of a zero-pole entry.
pub fn dc_gain(z: &Zpk) -> f64 {
    z.eval(C64::new(0.0, 0.0)).re
}

/// Roots as TOML: real ones as numbers, each complex pair once as `[re, im]` (im > 0).
fn roots_toml(r: &[C64], what: &str) -> Result<String> {
    let mut parts = Vec::new();
    let (mut real, mut pairs) = (0, 0);
    for z in r {
        if z.im.abs() <= 1e-12 * z.norm().max(1e-300) {
            parts.push(format!("{:?}", z.re));
            real += 1;
        } else if z.im > 0.0 {
            parts.push(format!("[{:?}, {:?}]", z.re, z.im));
            pairs += 1;
        }
    }
    if real + 2 * pairs != r.len() {
        bail!("the fitted {what} are not real or in conjugate pairs");
    }
    Ok(format!("[{}]", parts.join(", ")))
}

/// The rig file of the identified plant.
fn rig_toml(
    o: &FitOptions,
    dt: f64,
    band: (f64, f64),
    entries: &[EntryReport],
    template: Option<&Rig>,
    n: usize,
) -> Result<String> {
    let mut t = String::new();
    let file = o.csv.file_name().map_or_else(
        || o.csv.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    );
    writeln!(
        t,
        "# Identified by `marths identify fit` from {file}: the H1 estimate over {}..{} Hz and a\n# Sanathanan-Koerner fit ({}; docs/identification.md). Zeros and poles in rad/s.",
        band.0,
        band.1,
        match o.poles {
            PoleSharing::Column => "the entries of a column share their poles",
            PoleSharing::Entry => "each entry with its own poles",
        }
    )?;
    writeln!(t, "name = {:?}", o.name)?;
    writeln!(
        t,
        "description = {:?}",
        format!(
            "identified from {file} ({} inputs, {}..{} Hz)",
            n, band.0, band.1
        )
    )?;
    writeln!(t, "actuators = {n}")?;
    writeln!(t, "sample_time = {dt:?}")?;
    let (command, displacement) = match template {
        Some(r) => (r.units.command.clone(), r.units.displacement.clone()),
        None => o
            .units
            .clone()
            .unwrap_or_else(|| ("mm".to_string(), "mm".to_string())),
    };
    if let Some(r) = template {
        if (r.target_sample_time - r.sample_time).abs() > 0.0 {
            writeln!(t, "target_sample_time = {:?}", r.target_sample_time)?;
        }
        if let Some(l) = &r.command_limit {
            writeln!(t, "command_limit = {l:?}")?;
        }
    }
    writeln!(
        t,
        "\n[units]\ncommand = {command:?}\ndisplacement = {displacement:?}\n"
    )?;
    writeln!(
        t,
        "[plant]\nform = \"transfer-matrix\"\nfrequency_unit = \"rad/s\""
    )?;
    for e in entries {
        let m = &e.fit.model;
        writeln!(
            t,
            "\n[[plant.entry]]\noutput = {}\ninput = {}\nzeros = {}\npoles = {}\ngain = {:?}",
            e.output + 1,
            e.input + 1,
            roots_toml(&m.zeros, "zeros")?,
            roots_toml(&m.poles, "poles")?,
            m.gain
        )?;
    }
    if let Some(r) = template {
        let s = &r.spec;
        writeln!(t, "\n# The design choices of {}.", r.file.display())?;
        writeln!(t, "[design]")?;
        writeln!(t, "gamma_factor = {:?}", s.gamma_factor)?;
        if r.weights_given {
            writeln!(t, "w1 = {:?}", s.weights.w1)?;
            writeln!(t, "w2 = {:?}", s.weights.w2)?;
        }
        writeln!(t, "delay_band = {:?}", s.delay_band)?;
        writeln!(t, "pe_order = {}", s.pe_order)?;
        writeln!(t, "pe_window = {}", s.pe_window)?;
        if s.pe_delay.iter().any(Option::is_some) {
            let d: Vec<f64> = s.pe_delay.iter().map(|d| d.unwrap_or(0.0)).collect();
            writeln!(t, "pe_delay = {d:?}")?;
        }
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_one_for_all_or_one_per_entry() {
        assert_eq!(parse_orders("4", 2).unwrap().len(), 4);
        let o = parse_orders("2/4,1/4,2/4,1/4", 2).unwrap();
        assert_eq!(o[1], Order { zeros: 1, poles: 4 });
        assert!(parse_orders("4,4,4", 2).is_err());
    }

    #[test]
    fn roots_are_written_as_reals_and_pairs() {
        let r = [
            C64::new(-1.0, 0.0),
            C64::new(-2.0, 3.0),
            C64::new(-2.0, -3.0),
        ];
        assert_eq!(roots_toml(&r, "poles").unwrap(), "[-1.0, [-2.0, 3.0]]");
        assert!(roots_toml(&[C64::new(-2.0, 3.0)], "poles").is_err());
    }
}
