//! PNG figures for the reproduction and comparison runs: stacked line panels (bands of spread,
//! a right-hand axis, event marks), grouped bars with error bars and reference marks, and
//! box-and-strip plots of distributions (proportions with their Wilson intervals for 0/1
//! outcomes). Drawn with plotters' bitmap backend; text uses an embedded DejaVu Sans, so no
//! system font library is needed. Legends stand beside the plot, never over the data, and give
//! each label once, in the colour and line style it is drawn with.

use plotters::coord::Shift;
use plotters::prelude::*;
use softpneu::error::OutputError;
use softpneu::error::{Error, Result};
use std::path::Path;
use std::sync::Once;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A solid line.
    Line,
    /// A dashed line (references, commands).
    Dashed,
    /// Unconnected dots (samples).
    Points,
    /// A thin vertical line across the panel at each x (events; the y values are ignored).
    Events,
}

/// Which y axis a series is drawn against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Axis {
    /// The left axis ([`Panel::y_label`]).
    #[default]
    Left,
    /// The right axis ([`Panel::y2_label`]), scaled to its own series.
    Right,
}

/// One named series of (x, y) points; a non-finite value leaves a gap in a line. Series with
/// the same label share one colour across a figure and one legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
    /// How it is drawn.
    pub mark: Mark,
    /// The spread at each x, (low, high): a shaded band around a line, error bars on points.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
    /// The axis it is drawn against.
    pub axis: Axis,
}

impl Series {
    /// A series from label, data and mark, on the left axis, without spread.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, mark: Mark) -> Self {
        Self { label: label.into(), x, y, mark, band: None, axis: Axis::Left }
    }

    /// The series with the spread (`low`, `high`) at each x.
    pub fn with_band(mut self, low: Vec<f64>, high: Vec<f64>) -> Self {
        self.band = Some((low, high));
        self
    }

    /// The series drawn against the right axis.
    pub fn on_right(mut self) -> Self {
        self.axis = Axis::Right;
        self
    }
}

/// One panel of a line figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// X axis label, with unit.
    pub x_label: String,
    /// Y axis label, with unit.
    pub y_label: String,
    /// Right y axis label, with unit (drawn when a series is on [`Axis::Right`]).
    pub y2_label: String,
    /// Series.
    pub series: Vec<Series>,
}

/// One group of a bar figure: a value per category (NaN leaves a gap).
#[derive(Debug, Clone, PartialEq)]
pub struct BarGroup {
    /// Legend label.
    pub label: String,
    /// One value per category.
    pub values: Vec<f64>,
    /// An error bar per category, ± this much (NaN: none), e.g. a standard deviation.
    pub errors: Option<Vec<f64>>,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

const FONT: &str = "sans-serif";
const WIDTH: u32 = 960;
const PANEL_HEIGHT: u32 = 340;
/// Width of the legend column right of each plot.
const LEGEND_WIDTH: u32 = 230;

fn color(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded fonts are valid TrueType files; a failure would only lose the text.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok();
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok();
    });
}

fn failed<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> Error + '_ {
    move |e| Error::Output(OutputError::write(path.display(), format!("cannot draw figure: {e:?}")))
}

/// The range of finite values, padded by 5 % (a flat range gets ±1 or ±5 %).
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * (1.0 + hi.abs()) {
        let d = if hi.abs() > 0.0 { 0.05 * hi.abs() } else { 1.0 };
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// The colour index of every label of a figure, in order of first appearance: the same label
/// gets the same colour in every panel.
fn label_colours(panels: &[Panel]) -> Vec<String> {
    let mut labels: Vec<String> = Vec::new();
    for s in panels.iter().flat_map(|p| &p.series) {
        if !labels.contains(&s.label) {
            labels.push(s.label.clone());
        }
    }
    labels
}

/// One legend entry: a label, its colour index and the marks it is drawn with.
#[derive(Debug, Clone, PartialEq)]
struct LegendEntry {
    label: String,
    colour: usize,
    marks: Vec<Mark>,
}

/// A panel's legend: each non-empty label once, with the marks of all its series.
fn legend(panel: &Panel, labels: &[String]) -> Vec<LegendEntry> {
    let mut out: Vec<LegendEntry> = Vec::new();
    for s in panel.series.iter().filter(|s| !s.label.is_empty()) {
        match out.iter_mut().find(|e| e.label == s.label) {
            Some(e) if !e.marks.contains(&s.mark) => e.marks.push(s.mark),
            Some(_) => {}
            None => out.push(LegendEntry {
                label: s.label.clone(),
                colour: labels.iter().position(|l| *l == s.label).unwrap_or(0),
                marks: vec![s.mark],
            }),
        }
    }
    out
}

/// Writes a figure of `panels` stacked vertically, sharing nothing but the width.
pub fn lines(path: &Path, panels: &[Panel]) -> Result<()> {
    figure(path, (WIDTH, PANEL_HEIGHT * panels.len().max(1) as u32), |root| draw_lines(root, panels).map_err(failed(path)))
}

/// Draws a `w` × `h` figure with `draw` into an RGB buffer and writes it to `path` as a PNG,
/// through a staging file (a failure leaves no partial figure). The PNG is encoded by the `png`
/// crate rather than plotters' encoder, which would bring in the `image` crate and its JPEG and
/// BMP codecs, about 8 % of a clean build's compiling, which a figure writer does not need.
fn figure(path: &Path, (w, h): (u32, u32), draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>) -> Result<()> {
    register_fonts();
    let staged = crate::files::Staged::new(path)?;
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(failed(path))?;
    }
    let file = std::fs::File::create(staged.temp_path()).map_err(|e| Error::Output(OutputError::write(path.display(), e.to_string())))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // Per-row filter choice: figures are flat colour with thin lines, which it compresses to
    // about half the size of a fixed filter.
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut writer = encoder.write_header().map_err(failed(path))?;
    writer.write_image_data(&buf).map_err(failed(path))?;
    writer.finish().map_err(failed(path))?;
    staged.commit()
}

type DrawResult<T> = std::result::Result<T, DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

fn draw_lines(root: &DrawingArea<BitMapBackend<'_>, Shift>, panels: &[Panel]) -> DrawResult<()> {
    root.fill(&WHITE)?;
    let labels = label_colours(panels);
    for (panel, area) in panels.iter().zip(root.split_evenly((panels.len().max(1), 1)).iter()) {
        let (plot, side) = area.split_horizontally(WIDTH - LEGEND_WIDTH);
        draw_panel(panel, &labels, &plot)?;
        draw_legend(&side, &legend(panel, &labels), 46)?;
    }
    Ok(())
}

/// The finite runs of (x, y) points, each drawn as its own polyline.
fn finite_runs(x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for (a, b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() {
            runs.last_mut().expect("non-empty").push((*a, *b));
        } else if !runs.last().expect("non-empty").is_empty() {
            runs.push(Vec::new());
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

fn draw_panel(panel: &Panel, labels: &[String], area: &DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult<()> {
    let on = |axis: Axis| panel.series.iter().filter(move |s| s.axis == axis && s.mark != Mark::Events);
    let values = |axis: Axis| {
        on(axis).flat_map(|s| {
            let band = s.band.iter().flat_map(|(lo, hi)| lo.iter().chain(hi)).copied();
            s.y.iter().copied().chain(band).collect::<Vec<f64>>()
        })
    };
    let has_right = on(Axis::Right).next().is_some();
    let (x0, x1) = padded_range(panel.series.iter().flat_map(|s| s.x.iter().copied()));
    let (y0, y1) = padded_range(values(Axis::Left));
    let (r0, r1) = padded_range(values(Axis::Right).chain(std::iter::once(0.0)));
    // Right-axis values are mapped onto the left axis's range; the right axis only labels them.
    let to_left = move |axis: Axis, y: f64| match axis {
        Axis::Left => y,
        Axis::Right => y0 + (y - r0) / (r1 - r0) * (y1 - y0),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .right_y_label_area_size(if has_right { 60 } else { 0 })
        .build_cartesian_2d(x0..x1, y0..y1)?
        .set_secondary_coord(x0..x1, r0..r1);
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    if has_right {
        chart.configure_secondary_axes().y_desc(panel.y2_label.as_str()).label_style((FONT, 14)).axis_desc_style((FONT, 15)).draw()?;
    }
    let px = (y1 - y0) / chart.plotting_area().dim_in_pixel().1.max(1) as f64;
    for s in &panel.series {
        let c = color(labels.iter().position(|l| *l == s.label).unwrap_or(0));
        let y: Vec<f64> = s.y.iter().map(|v| to_left(s.axis, *v)).collect();
        if let Some((lo, hi)) = &s.band {
            let (lo, hi): (Vec<f64>, Vec<f64>) =
                (lo.iter().map(|v| to_left(s.axis, *v)).collect(), hi.iter().map(|v| to_left(s.axis, *v)).collect());
            if s.mark == Mark::Points {
                let bars = s.x.iter().zip(lo.iter().zip(&hi)).filter(|(x, (a, b))| x.is_finite() && a.is_finite() && b.is_finite());
                let dx = (x1 - x0) * 0.006;
                chart.draw_series(bars.flat_map(|(x, (a, b))| {
                    [
                        PathElement::new(vec![(*x, *a), (*x, *b)], c.stroke_width(1)),
                        PathElement::new(vec![(x - dx, *a), (x + dx, *a)], c.stroke_width(1)),
                        PathElement::new(vec![(x - dx, *b), (x + dx, *b)], c.stroke_width(1)),
                    ]
                }))?;
            } else {
                // A band per run of finite indices: the low edge forward, the high edge back.
                let finite = |k: usize| s.x[k].is_finite() && lo[k].is_finite() && hi[k].is_finite();
                let mut k = 0;
                let n = s.x.len().min(lo.len()).min(hi.len());
                while k < n {
                    let start = k;
                    while k < n && finite(k) {
                        k += 1;
                    }
                    if k > start {
                        let mut poly: Vec<(f64, f64)> = (start..k).map(|i| (s.x[i], lo[i])).collect();
                        poly.extend((start..k).rev().map(|i| (s.x[i], hi[i])));
                        chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))?;
                    }
                    k += 1;
                }
            }
        }
        let runs = finite_runs(&s.x, &y);
        // plotters rasterises thick steep segments wrongly (they overshoot), so a 2 px line is
        // drawn as two 1 px lines one pixel apart.
        let style = c.stroke_width(1);
        let doubled = runs.iter().flat_map(|r| [r.clone(), r.iter().map(|(a, b)| (*a, b + px)).collect()]);
        match s.mark {
            Mark::Line => {
                chart.draw_series(doubled.map(|r| PathElement::new(r, style)))?;
            }
            Mark::Dashed => {
                chart.draw_series(doubled.flat_map(|r| DashedLineSeries::new(r, 8, 5, style)))?;
            }
            Mark::Points => {
                chart.draw_series(runs.into_iter().flatten().map(|p| Circle::new(p, 3, c.filled())))?;
            }
            Mark::Events => {
                let xs = s.x.iter().filter(|x| x.is_finite());
                chart.draw_series(xs.map(|x| PathElement::new(vec![(*x, y0), (*x, y1)], c.mix(0.7).stroke_width(1))))?;
            }
        }
    }
    Ok(())
}

/// Draws `entries` in the legend column `area`, from `top` px down: a sample of each mark in
/// the entry's colour (a dashed series as a dashed sample), then the label.
fn draw_legend(area: &DrawingArea<BitMapBackend<'_>, Shift>, entries: &[LegendEntry], top: i32) -> DrawResult<()> {
    let font = (FONT, 14).into_font();
    for (k, e) in entries.iter().enumerate() {
        let y = top + 22 * k as i32;
        let c = color(e.colour);
        let (x0, x1) = (6, 34);
        for mark in &e.marks {
            match mark {
                Mark::Line => area.draw(&Rectangle::new([(x0, y - 1), (x1, y + 1)], c.filled()))?,
                Mark::Dashed => {
                    for a in (x0..x1).step_by(10) {
                        area.draw(&Rectangle::new([(a, y - 1), ((a + 6).min(x1), y + 1)], c.filled()))?;
                    }
                }
                Mark::Points => area.draw(&Circle::new(((x0 + x1) / 2, y), 4, c.filled()))?,
                Mark::Events => area.draw(&Rectangle::new([((x0 + x1) / 2 - 1, y - 8), ((x0 + x1) / 2, y + 8)], c.mix(0.7).filled()))?,
            }
        }
        area.draw(&Text::new(e.label.clone(), (x1 + 8, y - 8), font.clone()))?;
    }
    Ok(())
}

type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// A chart with one slot per category along x (labelled with its name) and the y range `y`,
/// its mesh drawn: the axes of [`bars`] and [`distributions`].
fn categorical_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    title: &str,
    y_label: &str,
    names: &[String],
    y: (f64, f64),
) -> DrawResult<Chart<'a, 'b>> {
    let n = names.len().max(1);
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, y.0..y.1)?;
    let names = names.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n + 1)
        .x_label_formatter(&move |x: &f64| {
            let k = x.round();
            if (x - k).abs() < 1e-6 && k >= 0.0 {
                names.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(y_label)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    Ok(chart)
}

/// Writes a grouped bar chart: one cluster per category, one bar per group with its error bars;
/// `reference` (one value per category, NaN for none) is drawn as a black tick across each
/// cluster, e.g. the true value or the paper's figure. The legend stands right of the bars.
pub fn bars(
    path: &Path,
    title: &str,
    y_label: &str,
    categories: &[String],
    groups: &[BarGroup],
    reference: Option<(&str, &[f64])>,
) -> Result<()> {
    figure(path, (WIDTH, PANEL_HEIGHT + 80), |root| {
        let err = failed(path);
        root.fill(&WHITE).map_err(&err)?;
        let mut all: Vec<f64> = Vec::new();
        for g in groups {
            for (k, v) in g.values.iter().enumerate() {
                let e = g.errors.as_ref().and_then(|e| e.get(k)).copied().filter(|e| e.is_finite()).unwrap_or(0.0);
                all.extend([v - e, v + e]);
            }
        }
        if let Some((_, r)) = reference {
            all.extend_from_slice(r);
        }
        all.push(0.0);
        let (y0, y1) = padded_range(all.into_iter());
        let (plot, side) = root.split_horizontally(WIDTH - LEGEND_WIDTH);
        let draw = || -> DrawResult<()> {
            let mut chart = categorical_chart(&plot, title, y_label, categories, (y0, y1))?;
            let width = 0.8 / groups.len().max(1) as f64;
            let mut entries = Vec::new();
            for (g, group) in groups.iter().enumerate() {
                let c = color(g);
                let left = move |k: usize| k as f64 - 0.4 + g as f64 * width;
                let rects = group
                    .values
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.is_finite())
                    .map(move |(k, v)| Rectangle::new([(left(k) + 0.05 * width, 0.0), (left(k) + 0.95 * width, *v)], c.filled()));
                chart.draw_series(rects)?;
                if let Some(errors) = &group.errors {
                    let whiskers = group.values.iter().zip(errors).enumerate().filter(|(_, (v, e))| v.is_finite() && e.is_finite());
                    chart.draw_series(whiskers.flat_map(|(k, (v, e))| {
                        let mid = left(k) + 0.5 * width;
                        [
                            PathElement::new(vec![(mid, v - e), (mid, v + e)], BLACK.stroke_width(1)),
                            PathElement::new(vec![(mid - 0.15 * width, v - e), (mid + 0.15 * width, v - e)], BLACK.stroke_width(1)),
                            PathElement::new(vec![(mid - 0.15 * width, v + e), (mid + 0.15 * width, v + e)], BLACK.stroke_width(1)),
                        ]
                    }))?;
                }
                entries.push(LegendEntry { label: group.label.clone(), colour: g, marks: vec![Mark::Line] });
            }
            if let Some((_, r)) = reference {
                let ticks = r
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.is_finite())
                    .map(|(k, v)| PathElement::new(vec![(k as f64 - 0.45, *v), (k as f64 + 0.45, *v)], BLACK.stroke_width(3)));
                chart.draw_series(ticks)?;
            }
            draw_legend(&side, &entries, 46)?;
            if let Some((label, _)) = reference {
                let y = 46 + 22 * entries.len() as i32;
                side.draw(&Rectangle::new([(6, y - 1), (34, y + 1)], BLACK.filled()))?;
                side.draw(&Text::new(label.to_string(), (42, y - 8), (FONT, 14).into_font()))?;
            }
            if groups.iter().any(|g| g.errors.is_some()) {
                let y = 46 + 22 * (entries.len() + usize::from(reference.is_some())) as i32;
                side.draw(&PathElement::new(vec![(20, y - 7), (20, y + 7)], BLACK.stroke_width(1)))?;
                side.draw(&Text::new("± 1 std".to_string(), (42, y - 8), (FONT, 14).into_font()))?;
            }
            Ok(())
        };
        draw().map_err(&err)
    })
}

/// Quartiles by linear interpolation (NumPy's default), of finite values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

/// The 95 % Wilson score interval of `k` successes in `n` trials.
fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let (z, n, p) = (1.959_963_984_540_054, n as f64, k as f64 / n as f64);
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Whether every finite value of every group is 0 or 1 (and there is one): a yes/no outcome.
fn is_binary(groups: &[(String, Vec<f64>)]) -> bool {
    let mut any = false;
    for v in groups.iter().flat_map(|(_, v)| v).filter(|v| v.is_finite()) {
        if *v != 0.0 && *v != 1.0 {
            return false;
        }
        any = true;
    }
    any
}

/// Writes box-and-strip plots, one per group: the box spans the quartiles with the median
/// marked, whiskers reach the extremes, and every value is a dot (spread sideways in a fixed
/// pattern, so the figure is deterministic). A 0/1 outcome is drawn as its proportion with the
/// 95 % Wilson interval instead (a box of 0s and 1s says nothing). `censored[g][i]` (empty: none)
/// marks group g's value i as right-censored (a time counted at the episode's end because the
/// event never happened): such values are drawn as red crosses instead of dots, and the group
/// is labelled with how many of its values are censored, so a box of censored times does not
/// read as measured ones.
pub fn distributions(path: &Path, title: &str, y_label: &str, groups: &[(String, Vec<f64>)], censored: &[Vec<bool>]) -> Result<()> {
    figure(path, (WIDTH, PANEL_HEIGHT + 80), |root| {
        let err = failed(path);
        root.fill(&WHITE).map_err(&err)?;
        let binary = is_binary(groups);
        let (y0, y1) = if binary { (-0.05, 1.05) } else { padded_range(groups.iter().flat_map(|(_, v)| v.iter().copied())) };
        let y_label = if binary { format!("{y_label}: proportion, 95 % Wilson interval") } else { y_label.to_string() };
        let draw = || -> DrawResult<()> {
            let names: Vec<String> = groups.iter().map(|(g, _)| g.clone()).collect();
            let mut chart = categorical_chart(root, title, &y_label, &names, (y0, y1))?;
            for (k, (_, values)) in groups.iter().enumerate() {
                let c = color(k);
                let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
                if v.is_empty() {
                    continue;
                }
                let x = k as f64;
                if binary {
                    let ones = v.iter().filter(|x| **x == 1.0).count();
                    let p = ones as f64 / v.len() as f64;
                    let (lo, hi) = wilson(ones, v.len());
                    chart.draw_series([
                        PathElement::new(vec![(x, lo), (x, hi)], c.stroke_width(2)),
                        PathElement::new(vec![(x - 0.1, lo), (x + 0.1, lo)], c.stroke_width(2)),
                        PathElement::new(vec![(x - 0.1, hi), (x + 0.1, hi)], c.stroke_width(2)),
                    ])?;
                    chart.draw_series(std::iter::once(Circle::new((x, p), 6, c.filled())))?;
                    chart.draw_series(std::iter::once(Text::new(format!("{ones}/{}", v.len()), (x + 0.12, p), (FONT, 14).into_font())))?;
                    continue;
                }
                v.sort_by(f64::total_cmp);
                let (q1, med, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
                let (lo, hi) = (v[0], v[v.len() - 1]);
                chart.draw_series(std::iter::once(Rectangle::new([(x - 0.25, q1), (x + 0.25, q3)], c.mix(0.25).filled())))?;
                chart.draw_series(std::iter::once(Rectangle::new([(x - 0.25, q1), (x + 0.25, q3)], c.stroke_width(2))))?;
                chart.draw_series([
                    PathElement::new(vec![(x - 0.25, med), (x + 0.25, med)], c.stroke_width(3)),
                    PathElement::new(vec![(x, q3), (x, hi)], c.stroke_width(1)),
                    PathElement::new(vec![(x, q1), (x, lo)], c.stroke_width(1)),
                    PathElement::new(vec![(x - 0.1, hi), (x + 0.1, hi)], c.stroke_width(1)),
                    PathElement::new(vec![(x - 0.1, lo), (x + 0.1, lo)], c.stroke_width(1)),
                ])?;
                // Values in their original order, spread over ±0.2 by a fixed low-discrepancy offset.
                let cens = |i: usize| censored.get(k).and_then(|c| c.get(i)).copied().unwrap_or(false);
                let at = |i: usize| x + ((i as f64 * 0.618_033_988_75).fract() - 0.5) * 0.4;
                let dots = values
                    .iter()
                    .enumerate()
                    .filter(|(i, y)| y.is_finite() && !cens(*i))
                    .map(|(i, y)| Circle::new((at(i), *y), 3, BLACK.mix(0.6).filled()));
                chart.draw_series(dots)?;
                let crosses = values
                    .iter()
                    .enumerate()
                    .filter(|(i, y)| y.is_finite() && cens(*i))
                    .map(|(i, y)| Cross::new((at(i), *y), 5, RED.stroke_width(2)));
                chart.draw_series(crosses)?;
                let n_cens = (0..values.len()).filter(|i| values[*i].is_finite() && cens(*i)).count();
                if n_cens > 0 {
                    let label = format!("{n_cens}/{} censored", v.len());
                    chart.draw_series(std::iter::once(Text::new(label, (x + 0.27, med), (FONT, 14).into_font().color(&RED))))?;
                }
            }
            Ok(())
        };
        draw().map_err(&err)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Decodes the PNG enough to check its size and that something other than white was drawn.
    fn check_png(path: &Path, w: u32, h: u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), w);
        assert_eq!(u32::from_be_bytes(bytes[20..24].try_into().unwrap()), h);
        assert!(bytes.len() > 4000, "a figure with axes and text compresses to more than 4 kB ({} B)", bytes.len());
    }

    #[test]
    fn figures_are_written_as_png() {
        let dir = std::env::temp_dir().join(format!("softpneu-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let x: Vec<f64> = (0..100).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = x.iter().map(|t| t.sin()).collect();
        let panel = Panel {
            title: "sine".into(),
            x_label: "t (s)".into(),
            y_label: "y".into(),
            series: vec![
                Series::new("sin", x.clone(), y.clone(), Mark::Line)
                    .with_band(y.iter().map(|v| v - 0.1).collect(), y.iter().map(|v| v + 0.1).collect()),
                Series::new("ref", x.clone(), vec![f64::NAN; 100], Mark::Dashed),
                Series::new("events", vec![2.0, 5.0], vec![], Mark::Events),
                Series::new("right", x, y.clone(), Mark::Points).on_right(),
            ],
            y2_label: "r".into(),
        };
        lines(&dir.join("l.png"), &[panel.clone(), panel]).unwrap();
        check_png(&dir.join("l.png"), WIDTH, 2 * PANEL_HEIGHT);
        let cats = vec!["a".to_string(), "b".to_string()];
        let groups = vec![
            BarGroup { label: "g1".into(), values: vec![1.0, 2.0], errors: Some(vec![0.5, f64::NAN]) },
            BarGroup { label: "g2".into(), values: vec![f64::NAN, 3.0], errors: None },
        ];
        bars(&dir.join("b.png"), "bars", "v", &cats, &groups, Some(("truth", &[1.5, 2.5]))).unwrap();
        check_png(&dir.join("b.png"), WIDTH, PANEL_HEIGHT + 80);
        distributions(&dir.join("d.png"), "dist", "v", &[("a".into(), vec![1.0, 2.0, 3.0, 4.0]), ("b".into(), vec![])], &[]).unwrap();
        distributions(&dir.join("c.png"), "censored", "s", &[("a".into(), vec![1.0, 2.0, 20.0])], &[vec![false, false, true]]).unwrap();
        check_png(&dir.join("d.png"), WIDTH, PANEL_HEIGHT + 80);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Draws `panels` into an RGB buffer, as [`lines`] would into a file.
    fn render(panels: &[Panel]) -> (Vec<u8>, u32, u32) {
        register_fonts();
        let (w, h) = (WIDTH, PANEL_HEIGHT * panels.len() as u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            draw_lines(&root, panels).unwrap();
            root.present().unwrap();
        }
        (buf, w, h)
    }

    fn is(buf: &[u8], w: u32, x: u32, y: u32, c: RGBColor) -> bool {
        let k = ((y * w + x) * 3) as usize;
        buf[k..k + 3] == [c.0, c.1, c.2]
    }

    fn panel(series: Vec<Series>) -> Panel {
        Panel { title: "t".into(), x_label: "x (s)".into(), y_label: "y (m)".into(), series, ..Default::default() }
    }

    /// Regression: the sweeps listed ΔA twice (line and points, two colours), and ΔA was blue
    /// in one panel and orange in the next.
    #[test]
    fn legend_gives_each_label_once_in_one_colour_per_figure() {
        let x = vec![0.0, 1.0];
        let a = panel(vec![
            Series::new("ΔA", x.clone(), x.clone(), Mark::Line),
            Series::new("ΔA", x.clone(), x.clone(), Mark::Points),
            Series::new("ΔE", x.clone(), x.clone(), Mark::Line),
        ]);
        let b = panel(vec![
            Series::new("true", x.clone(), x.clone(), Mark::Dashed),
            Series::new("ΔA", x.clone(), x.clone(), Mark::Line),
            Series::new("ΔE", x.clone(), x, Mark::Line),
        ]);
        let labels = label_colours(&[a.clone(), b.clone()]);
        let la = legend(&a, &labels);
        let lb = legend(&b, &labels);
        assert_eq!(la.iter().map(|e| e.label.as_str()).collect::<Vec<_>>(), ["ΔA", "ΔE"]);
        assert_eq!(la[0].marks, [Mark::Line, Mark::Points]);
        let colour = |l: &[LegendEntry], name: &str| l.iter().find(|e| e.label == name).unwrap().colour;
        assert_eq!(colour(&la, "ΔA"), colour(&lb, "ΔA"));
        assert_eq!(colour(&la, "ΔE"), colour(&lb, "ΔE"));
        assert_ne!(colour(&lb, "true"), colour(&lb, "ΔA"));
    }

    /// Regression: the legend box sat over the upper right of the plot and hid the data there.
    #[test]
    fn legend_hides_no_data() {
        // A line along the top of the plot, where a legend used to be drawn.
        let x: Vec<f64> = (0..=100).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|v| if *v < 5.0 { 0.0 } else { 1.0 }).collect();
        let (buf, w, h) = render(&[panel(vec![Series::new("a long label for the top line", x, y, Mark::Line)])]);
        let c = color(0);
        // Columns of the plot (the legend column right of it has its own sample of the colour).
        let columns: Vec<u32> = (0..WIDTH - LEGEND_WIDTH).filter(|&px| (0..h / 2).any(|py| is(&buf, w, px, py, c))).collect();
        let (first, last) = (columns[0], *columns.last().unwrap());
        assert!(last > first + 300, "{first}..{last}");
        let seen = columns.len() as f64 / f64::from(last - first + 1);
        assert!(seen > 0.97, "the line is visible over its whole width ({:.0} % of columns)", 100.0 * seen);
    }

    /// Regression: a dashed series had a solid sample in the legend.
    #[test]
    fn legend_draws_dashed_series_dashed() {
        let x: Vec<f64> = (0..=10).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|v| if *v < 10.0 { 0.0 } else { 1.0 }).collect();
        let (buf, w, _) = render(&[panel(vec![Series::new("reference", x, y, Mark::Dashed)])]);
        let c = color(0);
        // The legend sample: a row of the legend column with runs of the series colour.
        let runs = (30..70)
            .map(|py| {
                let row: Vec<bool> = (WIDTH - LEGEND_WIDTH..WIDTH - LEGEND_WIDTH + 40).map(|px| is(&buf, w, px, py, c)).collect();
                row.windows(2).filter(|p| p[1] && !p[0]).count() + usize::from(row[0])
            })
            .max()
            .unwrap();
        assert!(runs >= 2, "a dashed sample has gaps ({runs} dash)");
    }

    #[test]
    fn right_axis_series_use_the_full_height() {
        // 8 N against 40 cm: on the left axis the force would stay in the bottom fifth.
        let x: Vec<f64> = (0..=10).map(f64::from).collect();
        let cm: Vec<f64> = x.iter().map(|v| 4.0 * v).collect();
        let force: Vec<f64> = x.iter().map(|v| if *v > 8.0 { 8.0 } else { 0.0 }).collect();
        let mut p =
            panel(vec![Series::new("displacement", x.clone(), cm, Mark::Line), Series::new("force", x, force, Mark::Line).on_right()]);
        p.y2_label = "force (N)".into();
        let (buf, w, h) = render(&[p]);
        let top = (0..h / 4).any(|py| (0..w).any(|px| is(&buf, w, px, py, color(1))));
        assert!(top, "the 8 N plateau reaches the top quarter on its own axis");
    }

    #[test]
    fn wilson_interval_matches_the_formula() {
        let (lo, hi) = wilson(5, 10);
        assert!((lo - 0.2366).abs() < 1e-4 && (hi - 0.7634).abs() < 1e-4, "{lo} {hi}");
        assert_eq!(wilson(0, 4).0, 0.0);
        assert!(is_binary(&[("a".into(), vec![0.0, 1.0, f64::NAN])]) && !is_binary(&[("a".into(), vec![0.0, 0.5])]));
    }

    #[test]
    fn unwritable_paths_are_errors_naming_the_file() {
        let e = lines(Path::new("/nonexistent-dir/x.png"), &[Panel::default()]).unwrap_err();
        assert!(e.to_string().contains("/nonexistent-dir/x.png"), "{e}");
    }

    #[test]
    fn quantiles_match_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.25), 1.75);
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(quantile(&v, 1.0), 4.0);
    }
}
