//! Small PNG line charts (plotters, bitmap backend) for the design and simulation reports.

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Font files tried in order (Debian's fonts-dejavu-core provides the first).
const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

fn ensure_font() -> Result<()> {
    static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = std::env::var("MARTHS_FONT")
            .ok()
            .or_else(|| FONT_PATHS.iter().find(|p| Path::new(p).exists()).map(|p| p.to_string()))
            .ok_or_else(|| {
                format!("no TrueType font found (tried {FONT_PATHS:?}); install Debian's fonts-dejavu-core or set MARTHS_FONT")
            })?;
        let bytes = std::fs::read(&path).map_err(|e| format!("reading font {path}: {e}"))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| format!("{path} is not a usable TrueType font"))
    })
    .clone()
    .map_err(anyhow::Error::msg)
}

/// One curve.
pub struct Series {
    /// The legend entry.
    pub label: String,
    /// The (x, y) points in drawing order, in the panel's units; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// The line colour.
    pub color: RGBColor,
    /// Drawn dashed (6 px on, 4 px off) instead of solid.
    pub dashed: bool,
}

impl Series {
    /// A solid curve named `label` through `points` in `color`.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            dashed: false,
        }
    }
    /// The same curve, drawn dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// One panel of a figure.
pub struct Panel {
    /// The caption above the panel.
    pub title: String,
    /// The x-axis description, with its unit (e.g. `"time (s)"`).
    pub x_label: String,
    /// The y-axis description, with its unit.
    pub y_label: String,
    /// Logarithmic x axis (frequency plots); the axis range then ignores points with x <= 0.
    pub log_x: bool,
    /// The curves, drawn in order (later ones on top) and listed in the legend.
    pub series: Vec<Series>,
}

impl Panel {
    /// A panel with linear axes.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        series: Vec<Series>,
    ) -> Self {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_x: false,
            series,
        }
    }

    /// The same panel with a logarithmic x axis.
    pub fn log_x(self) -> Self {
        Panel {
            log_x: true,
            ..self
        }
    }
}

/// Blue (31, 119, 180), matplotlib's `tab:blue`: the first curve.
pub const BLUE: RGBColor = RGBColor(31, 119, 180);
/// Orange (255, 127, 14), matplotlib's `tab:orange`.
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
/// Green (44, 160, 44), matplotlib's `tab:green`.
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
/// Red (214, 39, 40), matplotlib's `tab:red`.
pub const RED: RGBColor = RGBColor(214, 39, 40);
/// Purple (148, 103, 189), matplotlib's `tab:purple`.
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
/// Grey (110, 110, 110): targets and other references (the plant without control).
pub const GREY: RGBColor = RGBColor(110, 110, 110);

fn bounds(panel: &Panel) -> Result<((f64, f64), (f64, f64))> {
    let pts = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!panel.log_x || *x > 0.0));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        bail!("panel '{}' has no finite points", panel.title);
    }
    let pad = ((y1 - y0) * 0.06).max(1e-12 * y1.abs().max(1.0));
    // A vertical reference line (a bound) on the edge of the data gets room beyond it.
    let vertical_at = |edge: f64| {
        panel
            .series
            .iter()
            .any(|s| s.points.len() >= 2 && s.points.iter().all(|p| p.0 == edge) && !panel.log_x)
    };
    let x_pad = (x1 - x0) * 0.08;
    let (x0, x1) = (
        if vertical_at(x0) { x0 - x_pad } else { x0 },
        if vertical_at(x1) { x1 + x_pad } else { x1 },
    );
    Ok((
        (x0, x1.max(x0 * (1.0 + 1e-12) + 1e-300)),
        (y0 - pad, y1 + pad),
    ))
}

/// The legend corners and edges tried, in order of preference.
fn legend_positions() -> [SeriesLabelPosition; 8] {
    [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
        SeriesLabelPosition::MiddleRight,
        SeriesLabelPosition::MiddleLeft,
        SeriesLabelPosition::UpperMiddle,
        SeriesLabelPosition::LowerMiddle,
    ]
}

/// The legend's box for `position` in axis fractions `(x0, x1, y0, y1)` (0..1, y upwards), for a
/// legend `w` x `h` of the plot area.
fn legend_box(position: &SeriesLabelPosition, w: f64, h: f64) -> (f64, f64, f64, f64) {
    use SeriesLabelPosition as P;
    let m = 0.02;
    let x = match position {
        P::UpperLeft | P::MiddleLeft | P::LowerLeft => (m, m + w),
        P::UpperRight | P::MiddleRight | P::LowerRight => (1.0 - m - w, 1.0 - m),
        _ => (0.5 - w / 2.0, 0.5 + w / 2.0),
    };
    let y = match position {
        P::UpperLeft | P::UpperMiddle | P::UpperRight => (1.0 - m - h, 1.0 - m),
        P::LowerLeft | P::LowerMiddle | P::LowerRight => (m, m + h),
        _ => (0.5 - h / 2.0, 0.5 + h / 2.0),
    };
    (x.0, x.1, y.0, y.1)
}

/// Where the legend of `panel` hides the least of its curves, for a plot area of
/// `width_px` x `height_px` and axis ranges `xr`, `yr`: each curve sampled along its segments,
/// the first of [`legend_positions`] whose box covers the fewest samples.
fn legend_position(
    panel: &Panel,
    (width_px, height_px): (f64, f64),
    xr: (f64, f64),
    yr: (f64, f64),
) -> SeriesLabelPosition {
    let chars = panel
        .series
        .iter()
        .map(|s| s.label.chars().count())
        .max()
        .unwrap_or(0);
    let w = ((chars as f64 * 7.5 + 40.0) / width_px).min(0.9);
    let h = ((panel.series.len() as f64 * 17.0 + 10.0) / height_px).min(0.9);
    let fx = |x: f64| {
        if panel.log_x {
            (x.ln() - xr.0.ln()) / (xr.1.ln() - xr.0.ln())
        } else {
            (x - xr.0) / (xr.1 - xr.0)
        }
    };
    let fy = |y: f64| (y - yr.0) / (yr.1 - yr.0);
    let mut samples = Vec::new();
    for s in &panel.series {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!panel.log_x || *x > 0.0))
            .map(|&(x, y)| (fx(x), fy(y)))
            .collect();
        samples.extend(pts.iter().copied());
        for p in pts.windows(2) {
            for k in 1..16 {
                let t = k as f64 / 16.0;
                samples.push((
                    p[0].0 + t * (p[1].0 - p[0].0),
                    p[0].1 + t * (p[1].1 - p[0].1),
                ));
            }
        }
    }
    let covered = |pos: &SeriesLabelPosition| {
        let (a, b, c, d) = legend_box(pos, w, h);
        samples
            .iter()
            .filter(|(x, y)| (a..=b).contains(x) && (c..=d).contains(y))
            .count()
    };
    let mut best: Option<(usize, SeriesLabelPosition)> = None;
    for pos in legend_positions() {
        let n = covered(&pos);
        if best.as_ref().is_none_or(|b| n < b.0) {
            best = Some((n, pos));
        }
    }
    best.map_or(SeriesLabelPosition::UpperRight, |b| b.1)
}

/// Writes a grid of `rows x cols` panels to a PNG of `width x height` pixels.
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    rows: usize,
    cols: usize,
    panels: &[Panel],
) -> Result<()> {
    write_png_titled(path, width, height, rows, cols, None, panels)
}

/// [`write_png`] with an optional title over the whole figure.
pub fn write_png_titled(
    path: &Path,
    width: u32,
    height: u32,
    rows: usize,
    cols: usize,
    title: Option<&str>,
    panels: &[Panel],
) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = match title {
        Some(t) => root.titled(t, ("sans-serif", 22))?,
        None => root,
    };
    let areas = root.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(panels) {
        let ((x0, x1), (y0, y1)) = bounds(panel)?;
        let (aw, ah) = area.dim_in_pixel();
        // The plot area: the panel without its label areas, caption and margins.
        let plot_px = (
            (aw as f64 - 56.0 - 16.0).max(50.0),
            (ah as f64 - 36.0 - 40.0).max(50.0),
        );
        let legend_at = legend_position(panel, plot_px, (x0, x1), (y0, y1));
        let mut builder = ChartBuilder::on(area);
        builder
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(56);
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(panel.x_label.as_str())
                    .y_desc(panel.y_label.as_str())
                    .label_style(("sans-serif", 13))
                    .light_line_style(RGBColor(235, 235, 235))
                    .draw()?;
                for s in &panel.series {
                    let pts = s
                        .points
                        .iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && y.is_finite());
                    // Plotters' bitmap backend draws steep segments of wide lines with spurious
                    // spikes: dense (noisy) series are drawn 1 px wide.
                    let width = if s.points.len() > 400 { 1 } else { 2 };
                    let style = ShapeStyle::from(&s.color).stroke_width(width);
                    let anno = if s.dashed {
                        chart.draw_series(DashedLineSeries::new(pts, 6, 4, style))?
                    } else {
                        chart.draw_series(LineSeries::new(pts, style))?
                    };
                    let c = s.color;
                    anno.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(
                            vec![(x, y), (x + 18, y)],
                            ShapeStyle::from(&c).stroke_width(2),
                        )
                    });
                }
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(200, 200, 200))
                    .label_font(("sans-serif", 13))
                    .position(legend_at)
                    .draw()?;
            }};
        }
        if panel.log_x {
            draw!(builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1)?);
        } else {
            draw!(builder.build_cartesian_2d(x0..x1, y0..y1)?);
        }
    }
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Samples either side of the largest magnitude of a signal: the view of a figure near its peak.
#[derive(Debug, Clone, Copy)]
pub struct PeakWindow {
    /// The index of the largest |x| (the first of equals; 0 for an empty signal).
    pub peak: usize,
    lo: usize,
    hi: usize,
}

impl PeakWindow {
    /// `half_width` samples either side of the peak of `x`, clipped to `x`.
    pub fn new(x: &[f64], half_width: usize) -> Self {
        let peak = x
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .map_or(0, |(i, _)| i);
        let lo = peak.saturating_sub(half_width);
        let hi = (peak + half_width).min(x.len());
        PeakWindow { peak, lo, hi }
    }

    /// The points `(t, v)` within the window.
    pub fn points(&self, t: &[f64], v: &[f64]) -> Vec<(f64, f64)> {
        let (lo, hi) = (self.lo, self.hi);
        t[lo..hi]
            .iter()
            .copied()
            .zip(v[lo..hi].iter().copied())
            .collect()
    }
}

/// Fig. 11-like actuator time histories (target vs measured) and Fig. 12-like synchronisation
/// subspace plots (measured vs target) of a benchmark or tracking recording.
pub fn write_run_figures(
    rec: &crate::engine::run::Recording,
    target_instance: &str,
    dir: &Path,
    title: &str,
) -> Result<Vec<std::path::PathBuf>> {
    let t = &rec.time;
    let mut panels = Vec::new();
    let mut errors = Vec::new();
    let mut sync = Vec::new();
    // Every actuator whose target is recorded: two for the benchmark, n for a rig.
    for a in 1.. {
        let xt = match rec.column(&format!("{target_instance}.x_target_{a}")) {
            Some(xt) => xt,
            None if a > 1 => break,
            None => anyhow::bail!("no column {target_instance}.x_target_{a}"),
        };
        let xm = rec
            .column(&format!("plant.x_meas_{a}"))
            .context("no column plant.x_meas")?;
        // A 1.5 s window around the peak shows the tracking error; the whole record would not.
        let window = PeakWindow::new(&xt, 768);
        let pk = window.peak;
        let zip = |v: &[f64]| window.points(t, v);
        panels.push(Panel::new(
            format!("{title}: actuator {a} near its peak"),
            "time (s)",
            "displacement (mm)",
            vec![
                Series::new("target", zip(&xt), GREY),
                Series::new("measured", zip(&xm), BLUE).dashed(),
            ],
        ));
        let err: Vec<f64> = xm.iter().zip(&xt).map(|(m, t)| m - t).collect();
        errors.push(Panel::new(
            format!("actuator {a}: tracking error (measured - target)"),
            "time (s)",
            "error (mm)",
            vec![Series::new("error", zip(&err), RED)],
        ));
        sync.push(Panel::new(
            format!("actuator {a}: synchronisation subspace"),
            "target (mm)",
            "measured (mm)",
            vec![
                Series::new(
                    "measured vs target",
                    xt.iter().copied().zip(xm.iter().copied()).collect(),
                    BLUE,
                ),
                Series::new(
                    "ideal (45 degrees)",
                    vec![(-xt[pk].abs(), -xt[pk].abs()), (xt[pk].abs(), xt[pk].abs())],
                    RED,
                )
                .dashed(),
            ],
        ));
    }
    std::fs::create_dir_all(dir)?;
    let n = panels.len();
    let p1 = dir.join("actuator_tracking.png");
    panels.extend(errors);
    write_png(&p1, 550 * n as u32, 800, 2, n, &panels)?;
    let p2 = dir.join("synchronisation_subspace.png");
    write_png(&p2, 500 * n as u32, 480, 1, n, &sync)?;
    Ok(vec![p1, p2])
}

/// The points of an empirical CDF: the finite values sorted, each at the fraction of values up to
/// and including it (`(x_i, i / n)`, i = 1..n).
pub fn cdf_points(values: &[f64]) -> Vec<(f64, f64)> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    v.iter()
        .enumerate()
        .map(|(i, x)| (*x, (i + 1) as f64 / n))
        .collect()
}

/// Colours for curves, in order.
pub const PALETTE: [RGBColor; 6] = [BLUE, ORANGE, GREEN, PURPLE, RED, GREY];

/// The step responses of a closed loop against the uncontrolled plant, one panel per input j and
/// output i (row-major: output by output), over `t_end` s in steps of `h`: each input's response
/// is simulated once for every output's panel. `title(i, j)` names a panel (0-based indices).
pub fn step_response_panels(
    closed: &marths_control::StateSpace,
    open: &marths_control::StateSpace,
    t_end: f64,
    h: f64,
    title: impl Fn(usize, usize) -> String,
    y_label: &str,
    closed_label: &str,
) -> Result<Vec<Panel>> {
    use marths_control::analysis::step_response;
    let n = open.ninputs();
    let responses = (0..n)
        .map(|j| {
            let (t, y_closed) = step_response(closed, j, t_end, h)?;
            let (_, y_open) = step_response(open, j, t_end, h)?;
            Ok((t, y_closed, y_open))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut panels = Vec::with_capacity(n * n);
    for i in 0..n {
        for (j, (t, y_closed, y_open)) in responses.iter().enumerate() {
            let series = |y: &[Vec<f64>]| t.iter().copied().zip(y[i].iter().copied()).collect();
            panels.push(Panel::new(
                title(i, j),
                "time (s)",
                y_label,
                vec![
                    Series::new(closed_label, series(y_closed), BLUE),
                    Series::new("uncontrolled", series(y_open), RED).dashed(),
                ],
            ));
        }
    }
    Ok(panels)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CDF panel as Fig. 14 draws it: curves rising to 1 on the right, the bound at the right.
    fn cdf_panel() -> Panel {
        let values: Vec<f64> = (0..200)
            .map(|k| 3.0 + 3.4 * (k as f64 / 199.0).powi(3))
            .collect();
        Panel::new(
            "cdf",
            "J2_1 (%)",
            "cumulative fraction",
            vec![
                Series::new("Morgan Hill CDF", cdf_points(&values), BLUE),
                Series::new("paper's bound 6.5 %", vec![(6.5, 0.0), (6.5, 1.0)], RED).dashed(),
            ],
        )
    }

    #[test]
    fn the_legend_goes_where_it_hides_no_curve_and_a_bound_gets_room() {
        let panel = cdf_panel();
        let ((x0, x1), y) = bounds(&panel).unwrap();
        assert!(
            x1 > 6.5 + 0.05 * (6.5 - 3.0),
            "no room past the bound: {x1}"
        );
        assert_eq!(x0, 3.0);
        let px = (450.0, 300.0);
        let pos = legend_position(&panel, px, (x0, x1), y);
        assert!(
            !matches!(pos, SeriesLabelPosition::UpperRight),
            "the upper right holds the CDFs' top and the bound"
        );
        // Its box holds none of the curves' samples (the check counts them).
        let chars = "paper's bound 6.5 %".len() as f64;
        let (a, b, c, d) = legend_box(&pos, (chars * 7.5 + 40.0) / px.0, 44.0 / px.1);
        let inside = panel.series.iter().flat_map(|s| &s.points).any(|&(x, yv)| {
            let (fx, fy) = ((x - x0) / (x1 - x0), (yv - y.0) / (y.1 - y.0));
            (a..=b).contains(&fx) && (c..=d).contains(&fy)
        });
        assert!(!inside, "{pos:?}");
        // A time series whose upper right is empty keeps the legend there.
        let decay = Panel::new(
            "decay",
            "t",
            "x",
            vec![Series::new(
                "x",
                (0..100)
                    .map(|k| (k as f64, (-(k as f64) / 10.0).exp()))
                    .collect(),
                BLUE,
            )],
        );
        let ((a0, a1), yr) = bounds(&decay).unwrap();
        assert!(matches!(
            legend_position(&decay, px, (a0, a1), yr),
            SeriesLabelPosition::UpperRight
        ));
    }

    #[test]
    fn cdf_points_are_sorted_fractions_of_the_finite_values() {
        let p = cdf_points(&[3.0, f64::NAN, 1.0, 2.0, 2.0]);
        assert_eq!(p, vec![(1.0, 0.25), (2.0, 0.5), (2.0, 0.75), (3.0, 1.0)]);
        assert!(cdf_points(&[f64::NAN]).is_empty());
    }
}
