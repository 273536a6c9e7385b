//! Figures as data, drawn to SVG with plotters: a [`Figure`] is one or more stacked
//! [`Panel`]s of lines, markers, shaded spans and reference lines. The report builds
//! these descriptions from the library's results and this file alone knows plotters, so
//! a figure's content can be tested without drawing and its look changed in one place.
//!
//! SVG only: plotters' bitmap backend needs a font rasteriser and a font file for text,
//! which a fresh machine need not have; the SVG names a generic font family and the
//! viewer lays the text out.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Width of every figure (px): readable at a glance at 800 px.
pub const WIDTH: u32 = 800;

/// Colours by role. Cases keep their colour across figures: case A (healthy) is black,
/// B blue, C orange, D green, E red, F purple, G brown (`case_colour`).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(127, 127, 127),
];

/// The colour of a case by its letter (A = 0, B = 1, ...); other labels get grey.
pub fn case_colour(case: &str) -> RGBColor {
    case.bytes()
        .next()
        .filter(u8::is_ascii_uppercase)
        .map_or(PALETTE[7], |b| PALETTE[((b - b'A') as usize).min(7)])
}

/// A polyline.
#[derive(Debug, Clone)]
pub struct Line {
    pub label: Option<String>,
    pub colour: RGBColor,
    pub xy: Vec<(f64, f64)>,
    pub dashed: bool,
    pub width: u32,
}

impl Line {
    pub fn new(label: impl Into<String>, colour: RGBColor, xy: Vec<(f64, f64)>) -> Self {
        Line {
            label: Some(label.into()),
            colour,
            xy,
            dashed: false,
            width: 2,
        }
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    pub fn thin(mut self) -> Self {
        self.width = 1;
        self
    }
    pub fn unlabelled(mut self) -> Self {
        self.label = None;
        self
    }
}

/// Marker shapes of a point set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Triangle,
    Cross,
}

/// A set of markers (for example the paper's values beside our curve).
#[derive(Debug, Clone)]
pub struct Points {
    pub label: String,
    pub colour: RGBColor,
    pub marker: Marker,
    pub xy: Vec<(f64, f64)>,
}

/// A shaded span of x over the panel's full height.
#[derive(Debug, Clone)]
pub struct Span {
    pub x0: f64,
    pub x1: f64,
    pub colour: RGBColor,
    pub opacity: f64,
    /// Legend entry; spans with the same label share one entry.
    pub label: Option<String>,
    /// Write the label inside the span (where it is wide enough) instead of in the
    /// legend: a band of states reads better with its names on it.
    pub inline: bool,
}

/// A vertical reference line (mesh harmonic, event time).
#[derive(Debug, Clone)]
pub struct VLine {
    pub x: f64,
    pub colour: RGBColor,
    pub dashed: bool,
}

/// One chart with axes.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub title: Option<String>,
    pub x_label: String,
    pub y_label: String,
    /// Axis ranges; `None`: the data's extent (y with 5 % margins).
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    pub lines: Vec<Line>,
    pub points: Vec<Points>,
    pub spans: Vec<Span>,
    pub vlines: Vec<VLine>,
    /// Legend corner: upper right unless set.
    pub legend_lower: bool,
    pub legend_left: bool,
    /// Relative height among the figure's panels (1 when 0).
    pub weight: u32,
    /// y drawn as sign(y)·log10(1 + |y|) with ticks in y: statistics that span decades
    /// (a z-score of 2 beside one of 2000) stay readable at both ends.
    pub y_symlog: bool,
    /// No y tick labels (a band of states).
    pub no_y_ticks: bool,
}

/// The symmetric log map of [`Panel::y_symlog`] and its inverse.
fn symlog(y: f64) -> f64 {
    y.signum() * y.abs().ln_1p() / std::f64::consts::LN_10
}
fn symexp(v: f64) -> f64 {
    v.signum() * (v.abs() * std::f64::consts::LN_10).exp_m1()
}

impl Panel {
    /// Entries in the legend.
    fn legend_rows(&self) -> usize {
        let spans: std::collections::BTreeSet<&String> = self
            .spans
            .iter()
            .filter(|s| !s.inline)
            .filter_map(|s| s.label.as_ref())
            .collect();
        self.lines.iter().filter(|l| l.label.is_some()).count() + self.points.len() + spans.len()
    }
}

/// A figure: a title and panels stacked top to bottom.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File name without extension.
    pub name: String,
    pub title: String,
    /// What the figure shows, one sentence (the caption in report.md).
    pub caption: String,
    pub height: u32,
    pub panels: Vec<Panel>,
}

/// Drawing or writing a figure failed.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("figure {name}: {msg}")]
    Draw { name: String, msg: String },
    #[error("figure {name}: panel {panel} has no data")]
    Empty { name: String, panel: usize },
    #[error("writing {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
}

impl Figure {
    /// Draws the figure to `dir/<name>.svg` and returns the file name.
    pub fn write_svg(&self, dir: &Path) -> Result<String, PlotError> {
        let svg = self.to_svg()?;
        let file = format!("{}.svg", self.name);
        let path = dir.join(&file);
        std::fs::write(&path, svg).map_err(|source| PlotError::Write {
            path: path.display().to_string(),
            source,
        })?;
        Ok(file)
    }

    /// The SVG text of the figure.
    pub fn to_svg(&self) -> Result<String, PlotError> {
        let err = |e: String| PlotError::Draw {
            name: self.name.clone(),
            msg: e,
        };
        let mut buf = String::new();
        {
            let root = SVGBackend::with_string(&mut buf, (WIDTH, self.height)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
            let root = root
                .titled(&self.title, ("sans-serif", 20))
                .map_err(|e| err(e.to_string()))?;
            let weights: Vec<u32> = self.panels.iter().map(|p| p.weight.max(1)).collect();
            let total: u32 = weights.iter().sum();
            let h = root.dim_in_pixel().1 as f64;
            let mut areas = Vec::new();
            let mut rest = root.clone();
            for (i, w) in weights.iter().enumerate() {
                if i + 1 == weights.len() {
                    areas.push(rest.clone());
                } else {
                    let px = (h * *w as f64 / total as f64).round() as u32;
                    let (top, bottom) = rest.split_vertically(px);
                    areas.push(top);
                    rest = bottom;
                }
            }
            for (i, (p, area)) in self.panels.iter().zip(&areas).enumerate() {
                draw_panel(p, area).map_err(|e| match e {
                    DrawFail::Empty => PlotError::Empty {
                        name: self.name.clone(),
                        panel: i,
                    },
                    DrawFail::Plot(m) => err(m),
                })?;
            }
            root.present().map_err(|e| err(e.to_string()))?;
        }
        Ok(buf)
    }
}

enum DrawFail {
    Empty,
    Plot(String),
}

fn fail<E: std::fmt::Display>(e: E) -> DrawFail {
    DrawFail::Plot(e.to_string())
}

/// The extent of the finite values, widened when flat.
fn extent(v: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if lo > hi {
        return None;
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        let d = hi.abs().max(1.0) * 0.05;
        return Some((lo - d, hi + d));
    }
    Some((lo, hi))
}

fn draw_panel(p: &Panel, area: &DrawingArea<SVGBackend, Shift>) -> Result<(), DrawFail> {
    if p.y_symlog {
        let mut q = p.clone();
        q.y_symlog = false;
        for l in &mut q.lines {
            l.xy.iter_mut().for_each(|v| v.1 = symlog(v.1));
        }
        for s in &mut q.points {
            s.xy.iter_mut().for_each(|v| v.1 = symlog(v.1));
        }
        q.y_range = p.y_range.map(|(a, b)| (symlog(a), symlog(b)));
        return draw(&q, area, &|v| tick_log(symexp(v)));
    }
    draw(p, area, &|v| tick(v))
}

fn draw(
    p: &Panel,
    area: &DrawingArea<SVGBackend, Shift>,
    y_tick: &dyn Fn(f64) -> String,
) -> Result<(), DrawFail> {
    let xs = p
        .lines
        .iter()
        .flat_map(|l| l.xy.iter().map(|q| q.0))
        .chain(p.points.iter().flat_map(|s| s.xy.iter().map(|q| q.0)))
        .chain(p.spans.iter().flat_map(|s| [s.x0, s.x1]));
    let ys = p
        .lines
        .iter()
        .flat_map(|l| l.xy.iter().map(|q| q.1))
        .chain(p.points.iter().flat_map(|s| s.xy.iter().map(|q| q.1)));
    let (x0, x1) = match p.x_range {
        Some(r) => r,
        // Markers at the ends stay whole.
        None => {
            let (a, b) = extent(xs).ok_or(DrawFail::Empty)?;
            let m = if p.points.is_empty() {
                0.0
            } else {
                0.025 * (b - a)
            };
            (a - m, b + m)
        }
    };
    let any_label = p.lines.iter().any(|l| l.label.is_some())
        || !p.points.is_empty()
        || p.spans.iter().any(|s| s.label.is_some() && !s.inline);
    let (y0, y1) = match p.y_range {
        Some(r) => r,
        None => {
            // Room for the legend on its side, so that it covers no data.
            let (a, b) = extent(ys).ok_or(DrawFail::Empty)?;
            let m = 0.05 * (b - a);
            let room = if any_label {
                0.1 + 0.09 * p.legend_rows() as f64
            } else {
                0.0
            } * (b - a);
            if p.legend_lower {
                (a - m - room, b + m)
            } else {
                (a - m, b + m + room)
            }
        }
    };
    let mut b = ChartBuilder::on(area);
    b.margin(8)
        .margin_right(20)
        .x_label_area_size(42)
        .y_label_area_size(78);
    if let Some(t) = &p.title {
        b.caption(t, ("sans-serif", 15));
    }
    let mut chart = b.build_cartesian_2d(x0..x1, y0..y1).map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .x_labels(8)
        .y_labels(if p.no_y_ticks { 0 } else { 6 })
        .y_label_formatter(&|v| y_tick(*v))
        .x_label_formatter(&|v| tick(*v))
        .draw()
        .map_err(fail)?;
    let mut labelled = std::collections::BTreeSet::new();
    for s in &p.spans {
        let (c, o) = (s.colour, s.opacity);
        let a = s.x0.max(x0);
        let z = s.x1.min(x1);
        if z <= a {
            continue;
        }
        let r = chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, y0), (z, y1)],
                c.mix(o).filled(),
            )))
            .map_err(fail)?;
        if s.inline {
            if let Some(l) = &s.label
                && (z - a) > 0.03 * (x1 - x0)
            {
                let style = TextStyle::from(("sans-serif", 13))
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                chart
                    .draw_series(std::iter::once(Text::new(
                        l.clone(),
                        (0.5 * (a + z), 0.5 * (y0 + y1)),
                        style,
                    )))
                    .map_err(fail)?;
            }
        } else if let Some(l) = &s.label
            && labelled.insert(l.clone())
        {
            r.label(l.as_str()).legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 18, y + 5)], c.mix(o.max(0.3)).filled())
            });
        }
    }
    for v in &p.vlines {
        let style = ShapeStyle::from(v.colour.mix(0.6)).stroke_width(1);
        let pts = [(v.x, y0), (v.x, y1)];
        if v.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 4, 4, style))
                .map_err(fail)?;
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(fail)?;
        }
    }
    for l in &p.lines {
        let style = ShapeStyle::from(l.colour).stroke_width(l.width);
        let pts: Vec<(f64, f64)> =
            l.xy.iter()
                .copied()
                .filter(|q| q.0.is_finite() && q.1.is_finite())
                .collect();
        let c = l.colour;
        let w = l.width;
        let r = if l.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                .map_err(fail)?
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(fail)?
        };
        if let Some(label) = &l.label {
            r.label(label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(w))
            });
        }
    }
    for s in &p.points {
        let c = s.colour;
        let pts = s.xy.iter().copied().filter(|q| q.1.is_finite());
        let r = match s.marker {
            Marker::Circle => chart
                .draw_series(pts.map(|q| Circle::new(q, 5, c.stroke_width(2))))
                .map_err(fail)?,
            Marker::Triangle => chart
                .draw_series(pts.map(|q| TriangleMarker::new(q, 6, c.filled())))
                .map_err(fail)?,
            Marker::Cross => chart
                .draw_series(pts.map(|q| Cross::new(q, 5, c.stroke_width(2))))
                .map_err(fail)?,
        };
        let m = s.marker;
        r.label(s.label.as_str()).legend(
            move |(x, y)| -> DynElement<'static, SVGBackend, (i32, i32)> {
                match m {
                    Marker::Circle => Circle::new((x + 9, y), 5, c.stroke_width(2)).into_dyn(),
                    Marker::Triangle => TriangleMarker::new((x + 9, y), 6, c.filled()).into_dyn(),
                    Marker::Cross => Cross::new((x + 9, y), 5, c.stroke_width(2)).into_dyn(),
                }
            },
        );
    }
    if any_label {
        let pos = match (p.legend_lower, p.legend_left) {
            (false, false) => SeriesLabelPosition::UpperRight,
            (false, true) => SeriesLabelPosition::UpperLeft,
            (true, false) => SeriesLabelPosition::LowerRight,
            (true, true) => SeriesLabelPosition::LowerLeft,
        };
        chart
            .configure_series_labels()
            .position(pos)
            .label_font(("sans-serif", 13))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()
            .map_err(fail)?;
    }
    Ok(())
}

/// Tick labels: plain numbers with as few digits as they need, exponents for the
/// very large and very small.
pub fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

/// Symlog ticks rounded for reading: two significant digits below 10, one above (a
/// mark at 99 reads "100"; on a log axis the shift is below a pixel's worth).
fn tick_log(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return tick(v);
    }
    let e = v.abs().log10().floor() as i32;
    let scale = 10f64.powi(if v.abs() >= 10.0 { e } else { e - 1 });
    tick((v / scale).round() * scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_draws_to_svg_with_its_labels() {
        let f = Figure {
            name: "t".into(),
            title: "Test figure".into(),
            caption: String::new(),
            height: 400,
            panels: vec![Panel {
                x_label: "angle (deg)".into(),
                y_label: "k (1e8 N/m)".into(),
                lines: vec![Line::new("IM", PALETTE[1], vec![(0.0, 1.0), (1.0, 2.0)])],
                points: vec![Points {
                    label: "paper".into(),
                    colour: PALETTE[4],
                    marker: Marker::Triangle,
                    xy: vec![(0.5, 1.5)],
                }],
                ..Default::default()
            }],
        };
        let svg = f.to_svg().unwrap();
        assert!(svg.contains("Test figure") && svg.contains("angle (deg)") && svg.contains("IM"));
    }

    #[test]
    fn an_empty_panel_is_an_error_naming_the_figure() {
        let f = Figure {
            name: "empty".into(),
            title: "x".into(),
            caption: String::new(),
            height: 300,
            panels: vec![Panel::default()],
        };
        assert!(matches!(f.to_svg(), Err(PlotError::Empty { .. })));
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(2.5), "2.5");
        assert_eq!(tick(1000.0), "1000");
        assert_eq!(tick(3.0e8), "3.0e8");
        assert_eq!(tick(0.125), "0.125");
    }
}
