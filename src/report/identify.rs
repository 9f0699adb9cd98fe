//! The report of `marths identify fit`: `report.md` (words in `templates/identify.md`), one
//! figure per entry (measured and model magnitude and phase), the coherence figure, and
//! `frf.json`, the estimate's numbers for an independent check.

use crate::ops::identify::{Identification, Intersample, Lines, PoleSharing};
use crate::report::plot::{Panel, Series, write_png_titled};
use crate::report::template::{Context, render};
use anyhow::{Context as _, Result};
use marths_control::C64;
use plotters::style::RGBColor;
use serde_json::json;
use std::path::{Path, PathBuf};

const REPORT: &str = include_str!("templates/identify.md");
const MEASURED: RGBColor = RGBColor(31, 119, 180);
const MODEL: RGBColor = RGBColor(214, 39, 40);

fn roots_text(r: &[C64]) -> String {
    if r.is_empty() {
        return "none".into();
    }
    r.iter()
        .map(|z| {
            if z.im == 0.0 {
                format!("{:.4}", z.re)
            } else {
                format!("{:.4} {:+.4}j", z.re, z.im)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The Markdown report.
pub fn markdown(id: &Identification, rig_file: &Path, fit_ms: f64) -> Result<String> {
    let o = &id.options;
    let est = &id.estimate;
    let mut conds: Vec<f64> = est
        .condition
        .iter()
        .zip(&id.used)
        .filter(|(_, u)| **u)
        .map(|(c, _)| *c)
        .collect();
    conds.sort_by(f64::total_cmp);
    let entries = id
        .entries
        .iter()
        .map(|e| {
            let m = &e.fit.model;
            Context::new()
                .text("entry", format!("{}{}", e.output + 1, e.input + 1))
                .text("order", format!("{}/{}", m.zeros.len(), m.poles.len()))
                .text("iterations", e.fit.iterations)
                .text("nrmse", format!("{:.3e}", e.fit.nrmse))
                .text("max_db", format!("{:.3}", e.max_db))
                .text("max_deg", format!("{:.3}", e.max_deg))
                .text("dc", format!("{:.6}", e.dc_gain))
                .text("zeros", roots_text(&m.zeros))
                .text("poles", roots_text(&m.poles))
                .text("gain", format!("{:.6e}", m.gain))
        })
        .collect();
    let ctx = Context::new()
        .text("name", &o.name)
        .text("file", o.csv.display())
        .text("samples", id.samples)
        .text("sample_time", id.sample_time)
        .text("duration", id.samples as f64 * id.sample_time)
        .text("inputs", o.inputs.join(", "))
        .text("outputs", o.outputs.join(", "))
        .text("nperseg", est.nperseg)
        .text("segment_s", est.nperseg as f64 * id.sample_time)
        .text("segments", est.segments)
        .text("bins_used", id.used.iter().filter(|u| **u).count())
        .text("bins", est.bins.len())
        .text("f_low", id.band.0)
        .text("f_high", id.band.1)
        .text(
            "lines",
            match o.lines {
                Lines::Even => "the even bins: the lines of marths identify excite",
                Lines::All => "every bin",
            },
        )
        .text(
            "intersample",
            match o.intersample {
                Intersample::Zoh => "zero-order hold (the fit sees H divided by the hold's factor)",
                Intersample::None => "not corrected",
            },
        )
        .text(
            "condition",
            format!("{:.3}", conds.get(conds.len() / 2).copied().unwrap_or(1.0)),
        )
        .text(
            "poles",
            match o.poles {
                PoleSharing::Column => "the entries of a column share their poles",
                PoleSharing::Entry => "each entry with its own poles",
            },
        )
        .text("rig_file", rig_file.display())
        .text("fit_ms", format!("{fit_ms:.0}"))
        .list("entries", entries)
        .list(
            "warnings",
            id.warnings
                .iter()
                .map(|w| Context::new().text("warning", w))
                .collect(),
        );
    render("identify.md", REPORT, &ctx)
}

/// The estimate as JSON: per bin the frequency, S_uu, S_yu, S_yy, H (the H1 estimate, before the
/// hold's correction), the ordinary and multiple coherence, cond(S_uu) and whether the fit used
/// it; complex matrices as `re`/`im` arrays `[bin][row][column]`.
pub fn frf_json(id: &Identification) -> serde_json::Value {
    let est = &id.estimate;
    let split = |ms: &[marths_ident::spectral::CMat]| {
        let part = |f: fn(&C64) -> f64| -> Vec<Vec<Vec<f64>>> {
            ms.iter()
                .map(|m| {
                    (0..m.nrows())
                        .map(|i| (0..m.ncols()).map(|j| f(&m[(i, j)])).collect())
                        .collect()
                })
                .collect()
        };
        json!({"re": part(|c| c.re), "im": part(|c| c.im)})
    };
    json!({
        "sample_time_s": id.sample_time,
        "nperseg": est.nperseg,
        "noverlap": est.nperseg / 2,
        "window": "hann",
        "detrend": "constant",
        "scaling": "density, one-sided",
        "segments": est.segments,
        "inputs": id.options.inputs,
        "outputs": id.options.outputs,
        "bins": est.bins,
        "freq_hz": est.freq_hz,
        "used": id.used,
        "suu": split(&est.suu),
        "syu": split(&est.syu),
        "syy": est.syy,
        "h": split(&est.h),
        "h_continuous": split(&id.continuous),
        "coherence": est.coherence,
        "multiple_coherence": est.multiple_coherence,
        "condition": est.condition,
    })
}

/// Writes the figures into `dir`: `frf_H{ij}.png` per entry, `coherence.png`.
pub fn write_figures(id: &Identification, dir: &Path) -> Result<Vec<PathBuf>> {
    let est = &id.estimate;
    let mut out = Vec::new();
    let used: Vec<usize> = (0..id.used.len()).filter(|&b| id.used[b]).collect();
    let f_lo = est.freq_hz[used[0]];
    let f_hi = est.freq_hz[*used.last().expect("bins used")];
    let grid: Vec<f64> = (0..400)
        .map(|k| f_lo * (f_hi / f_lo).powf(k as f64 / 399.0))
        .collect();
    for e in &id.entries {
        let (i, j) = (e.output, e.input);
        let meas: Vec<(f64, C64)> = used
            .iter()
            .map(|&b| (est.freq_hz[b], id.continuous[b][(i, j)]))
            .collect();
        let model: Vec<(f64, C64)> = grid
            .iter()
            .map(|&f| {
                (
                    f,
                    e.fit.model.eval(C64::new(0.0, std::f64::consts::TAU * f)),
                )
            })
            .collect();
        let db = |v: &[(f64, C64)]| {
            v.iter()
                .map(|(f, h)| (*f, 20.0 * h.norm().log10()))
                .collect::<Vec<_>>()
        };
        // The phase unwrapped along the frequency axis.
        let deg = |v: &[(f64, C64)]| {
            let mut last: Option<f64> = None;
            v.iter()
                .map(|(f, h)| {
                    let mut p = h.arg().to_degrees();
                    if let Some(q) = last {
                        p -= 360.0 * ((p - q) / 360.0).round();
                    }
                    last = Some(p);
                    (*f, p)
                })
                .collect::<Vec<_>>()
        };
        let name = format!("H{}{}", i + 1, j + 1);
        let panels = vec![
            Panel::new(
                format!("{name}: magnitude"),
                "frequency (Hz)",
                "|H| (dB)",
                vec![
                    Series::new("measured (H1)", db(&meas), MEASURED),
                    Series::new("model", db(&model), MODEL).dashed(),
                ],
            )
            .log_x(),
            Panel::new(
                format!("{name}: phase"),
                "frequency (Hz)",
                "arg H (degrees)",
                vec![
                    Series::new("measured (H1)", deg(&meas), MEASURED),
                    Series::new("model", deg(&model), MODEL).dashed(),
                ],
            )
            .log_x(),
        ];
        let path = dir.join(format!("frf_{name}.png"));
        write_png_titled(&path, 900, 700, 2, 1, Some(&name), &panels)
            .with_context(|| format!("writing {}", path.display()))?;
        out.push(path);
    }
    let n = id.options.outputs.len();
    let panels: Vec<Panel> = (0..n)
        .map(|i| {
            let mut series = vec![Series::new(
                "multiple",
                used.iter()
                    .map(|&b| (est.freq_hz[b], est.multiple_coherence[b][i]))
                    .collect(),
                RGBColor(0, 0, 0),
            )];
            for j in 0..id.options.inputs.len() {
                series.push(Series::new(
                    format!("with {}", id.options.inputs[j]),
                    used.iter()
                        .map(|&b| (est.freq_hz[b], est.coherence[b][i][j]))
                        .collect(),
                    [
                        MEASURED,
                        MODEL,
                        RGBColor(44, 160, 44),
                        RGBColor(148, 103, 189),
                    ][j % 4],
                ));
            }
            Panel::new(
                format!("coherence of {}", id.options.outputs[i]),
                "frequency (Hz)",
                "coherence",
                series,
            )
            .log_x()
        })
        .collect();
    let path = dir.join("coherence.png");
    write_png_titled(&path, 900, 350 * n as u32, n, 1, None, &panels)
        .with_context(|| format!("writing {}", path.display()))?;
    out.push(path);
    Ok(out)
}
