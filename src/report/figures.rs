//! Figures, drawn with plotters to both SVG and PNG with the bundled DejaVu Sans font (no system
//! libraries needed).

use crate::fit::FitResult;
use crate::fit::profile::{Profile, threshold_label};
use crate::fit::verdict::{Class, Verdict};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The bundled font is valid; if registration failed, text would be missing, not wrong.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One line of a panel.
///
/// ```
/// use neolung::report::figures::{Series, scenario_color};
/// let s = Series { label: "V̇".into(), color: scenario_color(0), points: vec![(0.0, 0.0), (1.0, 2.0)] };
/// assert_eq!(s.points.len(), 2);
/// ```
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
}

/// One panel of a figure.
///
/// ```
/// use neolung::report::figures::{Panel, Series, save_panels, scenario_color};
/// let panel = Panel {
///     title: "A line".into(),
///     x_label: "t (s)".into(),
///     y_label: "y (ml)".into(),
///     series: vec![Series { label: "y = t²".into(), color: scenario_color(1), points: (0..=10).map(|i| (i as f64, (i * i) as f64)).collect() }],
/// };
/// let dir = tempfile::tempdir().unwrap();
/// save_panels(&dir.path().join("line"), "One panel", &[panel], 1, (400, 300)).unwrap();
/// assert!(dir.path().join("line.png").exists());
/// ```
#[derive(Clone, Debug)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// The six scenario colours: none black, grunting blue, CPAP orange; low C_w lighter.
///
/// ```
/// use neolung::report::figures::scenario_color;
/// use plotters::style::RGBColor;
/// assert_eq!(scenario_color(0), RGBColor(0, 0, 0)); // high-none: black
/// assert_eq!(scenario_color(6), scenario_color(0)); // wraps around
/// ```
pub fn scenario_color(index: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(0, 0, 0),
        RGBColor(31, 90, 200),
        RGBColor(230, 120, 0),
        RGBColor(130, 130, 130),
        RGBColor(120, 190, 255),
        RGBColor(200, 60, 60),
    ];
    C.get(index % C.len()).copied().unwrap_or(BLACK)
}

/// Ten colours that tell ten series apart (Tableau 10), for figures with more series than the
/// six scenarios; wraps around after ten.
///
/// ```
/// use neolung::report::figures::series_color;
/// let ten: Vec<_> = (0..10).map(series_color).collect();
/// assert!((0..10).all(|i| (0..i).all(|j| ten[i] != ten[j])));
/// assert_eq!(series_color(10), series_color(0));
/// ```
pub fn series_color(index: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C.get(index % C.len()).copied().unwrap_or(BLACK)
}

/// A figure that can be drawn on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// The two files a `save_*` function writes for `stem`.
///
/// ```
/// use neolung::report::figures::written;
/// use std::path::{Path, PathBuf};
/// assert_eq!(written(Path::new("figs/states")), [PathBuf::from("figs/states.svg"), PathBuf::from("figs/states.png")]);
/// ```
pub fn written(stem: &Path) -> [std::path::PathBuf; 2] {
    [stem.with_extension("svg"), stem.with_extension("png")]
}

/// Draws `fig` to `<stem>.svg` and `<stem>.png`.
fn save_both(stem: &Path, size: (u32, u32), fig: &impl Figure) -> Result<(), String> {
    register_font();
    let [svg, png] = written(stem);
    fig.draw(SVGBackend::new(&svg, size).into_drawing_area())
        .map_err(|e| format!("{}: {e}", svg.display()))?;
    fig.draw(BitMapBackend::new(&png, size).into_drawing_area())
        .map_err(|e| format!("{}: {e}", png.display()))?;
    Ok(())
}

/// A white figure with `title` split into a grid of `n` panel areas, `columns` wide.
fn panel_grid<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    n: usize,
    columns: usize,
) -> Result<Vec<DrawingArea<DB, Shift>>, String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 24)).map_err(err)?;
    let rows = n.div_ceil(columns.max(1));
    Ok(root.split_evenly((rows, columns.max(1))))
}

/// The label of category tick `x` (integer positions 0, 1, …), empty between them.
fn tick_label(ticks: &[String], x: f64) -> String {
    let i = x.round();
    if (x - i).abs() < 1e-6 && i >= 0.0 {
        ticks.get(i as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

/// The series legend, upper right, of a panel.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 11))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
    columns: usize,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 26)).map_err(err)?;
    let rows = panels.len().div_ceil(columns.max(1));
    let areas = root.split_evenly((rows, columns.max(1)));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let (x0, x1) = range(
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0)),
        );
        let (y0, y1) = range(
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1)),
        );
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        for s in &panel.series {
            let color = s.color;
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(err)?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        if panel.series.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draws `panels` in a grid of `columns` to `<stem>.svg` and `<stem>.png`.
///
/// ```
/// use neolung::report::figures::{Panel, Series, save_panels, scenario_color, written};
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, simulate};
/// // V̇ of two scenarios in two panels side by side.
/// let panels: Vec<Panel> = [Scenario::HighNone, Scenario::HighGrunt].iter().enumerate().map(|(i, &s)| {
///     let sim = simulate(s, &s.params(), &SimConfig::default()).unwrap();
///     let points = sim.t.iter().zip(&sim.states).map(|(&t, y)| (t, y[0])).collect();
///     Panel {
///         title: s.label().into(),
///         x_label: "t (s)".into(),
///         y_label: "V̇ (ml/s)".into(),
///         series: vec![Series { label: s.name().into(), color: scenario_color(i), points }],
///     }
/// }).collect();
/// let dir = tempfile::tempdir().unwrap();
/// let stem = dir.path().join("flow");
/// save_panels(&stem, "Airflow", &panels, 2, (900, 350)).unwrap();
/// assert!(written(&stem).iter().all(|f| f.exists()));
/// ```
pub fn save_panels(
    stem: &Path,
    title: &str,
    panels: &[Panel],
    columns: usize,
    size: (u32, u32),
) -> Result<(), String> {
    struct F<'a>(&'a str, &'a [Panel], usize);
    impl Figure for F<'_> {
        fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
            draw_panels(root, self.0, self.1, self.2)
        }
    }
    save_both(stem, size, &F(title, panels, columns))
}

fn draw_composite<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    labels: &[String],
    values: &[f64],
    gaps: &[usize],
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let logs: Vec<f64> = values.iter().map(|v| v.max(1e-12).log10()).collect();
    let (y0, y1) = range(logs.iter().copied());
    let n = values.len();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Fig. composite: average composite sensitivity (6 scenarios)",
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(60)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), y0..y1)
        .map_err(err)?;
    let labels_owned = labels.to_vec();
    chart
        .configure_mesh()
        .x_labels(n)
        .x_label_formatter(&move |x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                labels_owned.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|y| format!("{:.2e}", 10f64.powf(*y)))
        .x_desc("parameter (decreasing average sensitivity)")
        .y_desc("average composite sensitivity S_j (log scale)")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(
            logs.iter()
                .enumerate()
                .map(|(i, &v)| Circle::new((i as f64, v), 5, BLUE.filled())),
        )
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            logs.iter().enumerate().map(|(i, &v)| (i as f64, v)),
            BLUE.stroke_width(1),
        ))
        .map_err(err)?;
    for &g in gaps {
        let x = g as f64 - 0.5;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x, y0), (x, y1)],
                6,
                4,
                RED.stroke_width(2),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Fig. *composite*: values (in the given order) on a log axis with gaps marked.
///
/// ```
/// use neolung::report::figures::{save_composite, written};
/// let labels: Vec<String> = ["γ", "k", "R_u,m", "β"].map(String::from).to_vec();
/// let dir = tempfile::tempdir().unwrap();
/// let stem = dir.path().join("composite");
/// // The gap after the third parameter is marked.
/// save_composite(&stem, &labels, &[10.0, 5.0, 4.0, 0.01], &[3]).unwrap();
/// assert!(written(&stem).iter().all(|f| f.exists()));
/// ```
pub fn save_composite(
    stem: &Path,
    labels: &[String],
    values: &[f64],
    gaps: &[usize],
) -> Result<(), String> {
    struct F<'a>(&'a [String], &'a [f64], &'a [usize]);
    impl Figure for F<'_> {
        fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
            draw_composite(root, self.0, self.1, self.2)
        }
    }
    save_both(stem, (1200, 600), &F(labels, values, gaps))
}

/// One group of points with error bars: (x, mean, sd).
///
/// ```
/// use neolung::report::figures::{Group, scenario_color};
/// let g = Group { label: "2 %".into(), color: scenario_color(2), points: vec![(0.0, 1.0, 0.1)] };
/// assert_eq!(g.points[0].2, 0.1); // the SD
/// ```
#[derive(Clone, Debug)]
pub struct Group {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// (x, mean, sd).
    pub points: Vec<(f64, f64, f64)>,
}

/// A panel of means ± SD with the true values marked.
///
/// ```
/// use neolung::report::figures::{Group, MeansPanel, save_means, scenario_color};
/// let panel = MeansPanel {
///     title: "A_mus".into(),
///     x_ticks: vec!["high-none".into(), "low-none".into()],
///     y_label: "A_mus (cmH2O)".into(),
///     truth: vec![1.85, 2.78],
///     groups: vec![Group { label: "2 %".into(), color: scenario_color(0), points: vec![(0.0, 1.86, 0.05), (1.0, 2.75, 0.08)] }],
/// };
/// let dir = tempfile::tempdir().unwrap();
/// save_means(&dir.path().join("means"), "Means ± SD", &[panel], 1, (500, 400)).unwrap();
/// assert!(dir.path().join("means.svg").exists());
/// ```
#[derive(Clone, Debug)]
pub struct MeansPanel {
    /// Title.
    pub title: String,
    /// x tick labels (x = 0, 1, …).
    pub x_ticks: Vec<String>,
    /// y-axis label.
    pub y_label: String,
    /// True value at each x (black bars).
    pub truth: Vec<f64>,
    /// The groups.
    pub groups: Vec<Group>,
}

fn draw_means<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[MeansPanel],
    columns: usize,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let areas = panel_grid(&root, title, panels.len(), columns)?;
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let n = panel.x_ticks.len();
        let ys = panel
            .groups
            .iter()
            .flat_map(|g| g.points.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]))
            .chain(panel.truth.iter().copied());
        let (y0, y1) = range(ys);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), y0..y1)
            .map_err(err)?;
        let ticks = panel.x_ticks.clone();
        chart
            .configure_mesh()
            .x_labels(n)
            .x_label_formatter(&move |x| tick_label(&ticks, *x))
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(panel.truth.iter().enumerate().map(|(i, &t)| {
                PathElement::new(
                    vec![(i as f64 - 0.4, t), (i as f64 + 0.4, t)],
                    BLACK.stroke_width(2),
                )
            }))
            .map_err(err)?
            .label("true value")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
        for g in &panel.groups {
            let color = g.color;
            chart
                .draw_series(g.points.iter().map(|&(x, m, s)| {
                    PathElement::new(vec![(x, m - s), (x, m + s)], color.stroke_width(2))
                }))
                .map_err(err)?;
            chart
                .draw_series(
                    g.points
                        .iter()
                        .map(|&(x, m, _)| Circle::new((x, m), 4, color.filled())),
                )
                .map_err(err)?
                .label(g.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 9, y), 4, color.filled()));
        }
        legend(&mut chart).map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Means ± SD panels to `<stem>.svg` and `<stem>.png`.
///
/// ```
/// use neolung::report::figures::{Group, MeansPanel, save_means, scenario_color};
/// let panel = |title: &str| MeansPanel {
///     title: title.into(),
///     x_ticks: vec!["2 %".into(), "5 %".into()],
///     y_label: "estimate".into(),
///     truth: vec![1.0, 1.0],
///     groups: vec![Group { label: "AD".into(), color: scenario_color(1), points: vec![(0.0, 1.01, 0.02), (1.0, 0.98, 0.06)] }],
/// };
/// let dir = tempfile::tempdir().unwrap();
/// let stem = dir.path().join("two");
/// save_means(&stem, "Two panels", &[panel("γ"), panel("k")], 2, (800, 350)).unwrap();
/// assert!(stem.with_extension("png").exists());
/// ```
pub fn save_means(
    stem: &Path,
    title: &str,
    panels: &[MeansPanel],
    columns: usize,
    size: (u32, u32),
) -> Result<(), String> {
    struct F<'a>(&'a str, &'a [MeansPanel], usize);
    impl Figure for F<'_> {
        fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
            draw_means(root, self.0, self.1, self.2)
        }
    }
    save_both(stem, size, &F(title, panels, columns))
}

/// One histogram panel: the values and the true value (a black line).
///
/// ```
/// use neolung::report::figures::HistPanel;
/// let h = HistPanel { title: "k, 2 %".into(), values: vec![0.069, 0.07, 0.071], truth: 0.07 };
/// assert_eq!(h.values.len(), 3);
/// ```
#[derive(Clone, Debug)]
pub struct HistPanel {
    /// Title.
    pub title: String,
    /// The values.
    pub values: Vec<f64>,
    /// The true value.
    pub truth: f64,
}

fn draw_hists<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[HistPanel],
    columns: usize,
    bins: usize,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let areas = panel_grid(&root, title, panels.len(), columns)?;
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let (x0, x1) = range(panel.values.iter().copied().chain([panel.truth]));
        let w = (x1 - x0) / bins.max(1) as f64;
        let mut counts = vec![0usize; bins.max(1)];
        for &v in panel.values.iter().filter(|v| v.is_finite()) {
            let b = (((v - x0) / w) as usize).min(counts.len() - 1);
            if let Some(c) = counts.get_mut(b) {
                *c += 1;
            }
        }
        let cmax = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 13))
            .margin(4)
            .x_label_area_size(22)
            .y_label_area_size(30)
            .build_cartesian_2d(x0..x1, 0.0..cmax * 1.1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_labels(4)
            .y_labels(3)
            .label_style(("sans-serif", 10))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(counts.iter().enumerate().map(|(i, &c)| {
                let a = x0 + i as f64 * w;
                Rectangle::new(
                    [(a, 0.0), (a + w, c as f64)],
                    RGBColor(31, 90, 200).mix(0.7).filled(),
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(panel.truth, 0.0), (panel.truth, cmax * 1.1)],
                BLACK.stroke_width(2),
            )))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Histogram panels to `<stem>.svg` and `<stem>.png`.
///
/// ```
/// use neolung::report::figures::{HistPanel, save_hists};
/// let values: Vec<f64> = (0..100).map(|i| 1.0 + 0.01 * ((i * 37) % 21) as f64 - 0.1).collect();
/// let panel = HistPanel { title: "γ, 2 %".into(), values, truth: 1.0 };
/// let dir = tempfile::tempdir().unwrap();
/// save_hists(&dir.path().join("hist"), "Estimates", &[panel], 1, (500, 400)).unwrap();
/// assert!(dir.path().join("hist.png").exists());
/// ```
pub fn save_hists(
    stem: &Path,
    title: &str,
    panels: &[HistPanel],
    columns: usize,
    size: (u32, u32),
) -> Result<(), String> {
    struct F<'a>(&'a str, &'a [HistPanel], usize);
    impl Figure for F<'_> {
        fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
            draw_hists(root, self.0, self.1, self.2, 15)
        }
    }
    save_both(stem, size, &F(title, panels, columns))
}

/// One series of a bar panel: a value and its interval per label.
///
/// ```
/// use neolung::report::figures::{BarSeries, scenario_color};
/// let s = BarSeries { label: "S_T".into(), color: scenario_color(1), values: vec![(0.5, 0.45, 0.55)] };
/// assert_eq!(s.values[0].0, 0.5);
/// ```
#[derive(Clone, Debug)]
pub struct BarSeries {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// (value, interval low, interval high) per label of the panel.
    pub values: Vec<(f64, f64, f64)>,
}

/// One panel of grouped bars with interval whiskers.
///
/// ```
/// use neolung::report::figures::BarPanel;
/// let p = BarPanel { title: "misfit".into(), labels: vec!["γ".into()], y_label: "index".into(), series: vec![] };
/// assert_eq!(p.labels.len(), 1);
/// ```
#[derive(Clone, Debug)]
pub struct BarPanel {
    /// Title.
    pub title: String,
    /// One group of bars per label.
    pub labels: Vec<String>,
    /// The y axis.
    pub y_label: String,
    /// The bars of each group, side by side.
    pub series: Vec<BarSeries>,
}

fn draw_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[BarPanel],
    columns: usize,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let areas = panel_grid(&root, title, panels.len(), columns)?;
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let n = panel.labels.len();
        let ys = (panel.series.iter())
            .flat_map(|s| s.values.iter().flat_map(|v| [v.0, v.1, v.2]))
            .chain([0.0]);
        let (y0, y1) = range(ys);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), y0..y1)
            .map_err(err)?;
        let ticks = panel.labels.clone();
        chart
            .configure_mesh()
            .x_labels(n)
            .x_label_formatter(&move |x| tick_label(&ticks, *x))
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(err)?;
        let k = panel.series.len().max(1) as f64;
        let width = 0.8 / k;
        for (si, s) in panel.series.iter().enumerate() {
            let color = s.color;
            let x0 = |i: usize| i as f64 - 0.4 + si as f64 * width;
            chart
                .draw_series(s.values.iter().enumerate().map(|(i, v)| {
                    Rectangle::new([(x0(i), 0.0), (x0(i) + width * 0.9, v.0)], color.filled())
                }))
                .map_err(err)?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 4), (x + 12, y + 4)], color.filled())
                });
            chart
                .draw_series(s.values.iter().enumerate().map(|(i, v)| {
                    let xm = x0(i) + width * 0.45;
                    PathElement::new(vec![(xm, v.1), (xm, v.2)], BLACK.stroke_width(1))
                }))
                .map_err(err)?;
        }
        legend(&mut chart).map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Grouped bars with interval whiskers to `<stem>.svg` and `<stem>.png`.
///
/// ```
/// use neolung::report::figures::{BarPanel, BarSeries, save_bars, scenario_color};
/// let p = BarPanel {
///     title: "misfit".into(),
///     labels: vec!["γ".into(), "k".into()],
///     y_label: "index".into(),
///     series: vec![BarSeries { label: "S_T".into(), color: scenario_color(1), values: vec![(0.5, 0.4, 0.6), (0.2, 0.15, 0.25)] }],
/// };
/// let dir = tempfile::tempdir().unwrap();
/// let stem = dir.path().join("bars");
/// save_bars(&stem, "Bars", &[p], 1, (600, 300)).unwrap();
/// assert!(stem.with_extension("svg").exists());
/// ```
pub fn save_bars(
    stem: &Path,
    title: &str,
    panels: &[BarPanel],
    columns: usize,
    size: (u32, u32),
) -> Result<(), String> {
    struct F<'a>(&'a str, &'a [BarPanel], usize);
    impl Figure for F<'_> {
        fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
            draw_bars(root, self.0, self.1, self.2)
        }
    }
    save_both(stem, size, &F(title, panels, columns))
}

/// One scatter panel of labelled points (x, y, label).
///
/// ```
/// use neolung::report::figures::ScatterPanel;
/// let p = ScatterPanel { title: "misfit".into(), x_label: "μ*".into(), y_label: "σ".into(), points: vec![(1.0, 0.5, "γ".into())] };
/// assert_eq!(p.points.len(), 1);
/// ```
#[derive(Clone, Debug)]
pub struct ScatterPanel {
    /// Title.
    pub title: String,
    /// The x axis.
    pub x_label: String,
    /// The y axis.
    pub y_label: String,
    /// The points, each with its label.
    pub points: Vec<(f64, f64, String)>,
}

fn draw_scatter<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[ScatterPanel],
    columns: usize,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let areas = panel_grid(&root, title, panels.len(), columns)?;
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let (x0, x1) = range(panel.points.iter().map(|p| p.0).chain([0.0]));
        let (y0, y1) = range(panel.points.iter().map(|p| p.1).chain([0.0]));
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1 * 1.1, y0..y1 * 1.1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(err)?;
        let color = scenario_color(1);
        chart
            .draw_series((panel.points.iter()).map(|p| Circle::new((p.0, p.1), 4, color.filled())))
            .map_err(err)?;
        // Label the points that stand out (the upper half of the range in x or y), beside them.
        let (xm, ym) = (0.5 * x1, 0.5 * y1);
        chart
            .draw_series(
                (panel.points.iter())
                    .filter(|p| p.0 > xm || p.1 > ym)
                    .map(|p| {
                        EmptyElement::at((p.0, p.1))
                            + Text::new(p.2.clone(), (7, -14), ("sans-serif", 13).into_font())
                    }),
            )
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Labelled scatter panels to `<stem>.svg` and `<stem>.png`.
///
/// ```
/// use neolung::report::figures::{ScatterPanel, save_scatter};
/// let p = ScatterPanel { title: "misfit".into(), x_label: "μ*".into(), y_label: "σ".into(),
///     points: vec![(1.0, 0.5, "γ".into()), (0.1, 0.05, "k".into())] };
/// let dir = tempfile::tempdir().unwrap();
/// let stem = dir.path().join("plane");
/// save_scatter(&stem, "μ*–σ", &[p], 1, (500, 400)).unwrap();
/// assert!(stem.with_extension("png").exists());
/// ```
pub fn save_scatter(
    stem: &Path,
    title: &str,
    panels: &[ScatterPanel],
    columns: usize,
    size: (u32, u32),
) -> Result<(), String> {
    struct F<'a>(&'a str, &'a [ScatterPanel], usize);
    impl Figure for F<'_> {
        fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
            draw_scatter(root, self.0, self.1, self.2)
        }
    }
    save_both(stem, size, &F(title, panels, columns))
}

/// One series of a [`save_log_categories`] figure: a value per category, `None` where it has none.
///
/// ```
/// use neolung::report::figures::{LogSeries, scenario_color};
/// let s = LogSeries { label: "pair".into(), color: scenario_color(0), dashed: true, values: vec![Some(0.02), None] };
/// assert_eq!(s.values.len(), 2);
/// ```
#[derive(Clone, Debug)]
pub struct LogSeries {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// A dashed line (to tell series of one colour apart).
    pub dashed: bool,
    /// One value (> 0) per category.
    pub values: Vec<Option<f64>>,
}

fn draw_log_categories<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    categories: &[String],
    y_label: &str,
    series: &[LogSeries],
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let finite = (series.iter())
        .flat_map(|s| s.values.iter().flatten().copied())
        .filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo.is_finite() {
        (lo / 2.0, hi * 2.0)
    } else {
        (0.1, 1.0)
    };
    let n = categories.len();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), (lo..hi).log_scale())
        .map_err(err)?;
    let ticks = categories.to_vec();
    chart
        .configure_mesh()
        .x_labels(n)
        .x_label_formatter(&move |x| tick_label(&ticks, *x))
        .y_desc(y_label)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(err)?;
    for s in series {
        let color = s.color;
        let points: Vec<(f64, f64)> = (s.values.iter().enumerate())
            .filter_map(|(i, v)| {
                v.filter(|x| x.is_finite() && *x > 0.0)
                    .map(|v| (i as f64, v))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                color.stroke_width(1),
            ))
            .map_err(err)?
            .label(s.label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 4, color.filled())))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 11))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Values per category on a log scale, one line of points per series, to `<stem>.svg` and
/// `<stem>.png` (how `design` draws each design's relative SE per parameter).
///
/// ```
/// use neolung::report::figures::{LogSeries, save_log_categories, scenario_color, written};
/// let s = vec![LogSeries { label: "alone".into(), color: scenario_color(0), dashed: false, values: vec![Some(0.26), Some(0.2)] }];
/// let dir = tempfile::tempdir().unwrap();
/// let stem = dir.path().join("se");
/// save_log_categories(&stem, "Relative SE", &["γ".into(), "k".into()], "relative SE", &s, (600, 400)).unwrap();
/// assert!(written(&stem).iter().all(|f| f.exists()));
/// ```
pub fn save_log_categories(
    stem: &Path,
    title: &str,
    categories: &[String],
    y_label: &str,
    series: &[LogSeries],
    size: (u32, u32),
) -> Result<(), String> {
    struct F<'a>(&'a str, &'a [String], &'a str, &'a [LogSeries]);
    impl Figure for F<'_> {
        fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
            draw_log_categories(root, self.0, self.1, self.2, self.3)
        }
    }
    save_both(stem, size, &F(title, categories, y_label, series))
}

/// One panel per profile: Δ(rᵀr)/σ̂² against the parameter, with the threshold; with a
/// verdict, each panel titled and coloured by its class (identifiable blue, one-sided orange,
/// non-identifiable red) and the profile interval's closed ends marked.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, profile};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let p = profile(&Decay, &spec, &data, &r, &[0, 1], &ProfileOptions::default()).unwrap();
/// let stem = std::env::temp_dir().join("neolung-doc-profiles");
/// neolung::report::figures::save_profiles(&stem, &p, &r, None).unwrap();
/// assert!(stem.with_extension("svg").exists());
/// ```
pub fn save_profiles(
    stem: &Path,
    profiles: &[Profile],
    r: &FitResult,
    verdict: Option<&Verdict>,
) -> Result<(), String> {
    let s2 = r.sigma * r.sigma;
    let class_of = |name: &str| {
        let q = verdict?.params.iter().find(|q| q.name == name)?;
        Some(q.class)
    };
    let panels: Vec<Panel> = (profiles.iter())
        .map(|p| {
            let class = class_of(&p.name);
            let (title, color) = match class {
                None => (format!("profile of {}", p.name), scenario_color(0)),
                Some(c) => {
                    let color = match c {
                        Class::Identifiable => RGBColor(31, 90, 200),
                        Class::OneSided => RGBColor(230, 120, 0),
                        _ => RGBColor(200, 30, 30),
                    };
                    (format!("{}: {}", p.name, c.name()), color)
                }
            };
            let pts: Vec<(f64, f64)> = (p.points.iter())
                .map(|q| (q.value, (q.cost - r.cost) / s2))
                .collect();
            let (lo, hi) = (
                pts.first().map_or(0.0, |q| q.0),
                pts.last().map_or(1.0, |q| q.0),
            );
            let mut series = vec![
                Series {
                    label: "profile".into(),
                    color,
                    points: pts,
                },
                Series {
                    label: threshold_label(p.threshold),
                    color: scenario_color(3),
                    points: vec![(lo, p.threshold), (hi, p.threshold)],
                },
            ];
            if class.is_some() {
                for (side, end) in ["interval low", "interval high"]
                    .iter()
                    .zip([p.profile_low, p.profile_high])
                {
                    if let Some(x) = end {
                        series.push(Series {
                            label: side.to_string(),
                            color,
                            points: vec![(x, 0.0), (x, p.threshold)],
                        });
                    }
                }
            }
            Panel {
                title,
                x_label: p.name.clone(),
                y_label: "Δ(rᵀr)/σ̂²".into(),
                series,
            }
        })
        .collect();
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols) as u32;
    save_panels(
        stem,
        "Profile likelihoods",
        &panels,
        cols,
        (450 * cols as u32, 350 * rows),
    )
}
