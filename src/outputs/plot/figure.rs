//! Drawing primitives: a line chart, a grid of chart panels, and a 2-D map, each written
//! as SVG (for reports) and PNG (for the README) from one drawing routine generic over the
//! plotters backend. Text is rendered with the embedded DejaVu Sans, so a PNG looks the
//! same on every machine.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use crate::error::{Error, Result};

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// One curve of a chart.
#[derive(Debug, Clone)]
pub struct Line {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Draws a marker at every point (sweep results) or not (time histories).
    pub markers: bool,
    /// Joins the points (false: markers only, e.g. flagged points).
    pub joined: bool,
}

impl Line {
    /// Points joined, with markers (sweep results).
    pub fn sampled(label: impl Into<String>, points: Vec<(f64, f64)>) -> Line {
        Line {
            label: label.into(),
            points,
            markers: true,
            joined: true,
        }
    }
    /// Points joined, no markers (time histories, spectra, traced curves).
    pub fn curve(label: impl Into<String>, points: Vec<(f64, f64)>) -> Line {
        Line {
            label: label.into(),
            points,
            markers: false,
            joined: true,
        }
    }

    /// A curve of at most about `max` points: every k-th sample of a long time history (a
    /// 1000-pixel-wide plot cannot show more; the last sample is kept).
    pub fn thinned(label: impl Into<String>, points: Vec<(f64, f64)>, max: usize) -> Line {
        let k = points.len().div_ceil(max.max(1)).max(1);
        let last = points.last().copied();
        let mut pts: Vec<(f64, f64)> = points.into_iter().step_by(k).collect();
        if let Some(l) = last
            && pts.last() != Some(&l)
        {
            pts.push(l);
        }
        Line::curve(label, pts)
    }
}

/// A line chart with axis titles (units included) and a legend when it has several lines.
#[derive(Debug, Clone, Default)]
pub struct Chart {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub log_x: bool,
    pub lines: Vec<Line>,
    /// A fixed y range (None: fitted to the data, padded).
    pub y_range: Option<(f64, f64)>,
    /// No legend even with several lines (the title or caption explains them).
    pub no_legend: bool,
}

/// Charts side by side, `columns` per row (the paper's panels (a)–(d)).
#[derive(Debug, Clone)]
pub struct Panels {
    pub title: String,
    pub columns: usize,
    pub charts: Vec<Chart>,
}

/// A metric over a grid of two axes, with cells flagged (loss of contact) hatched and an
/// optional curve drawn over it (the traced boundary).
#[derive(Debug, Clone)]
pub struct Map {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub z_desc: String,
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    /// Row-major over (y, x); NaN where there is no value.
    pub z: Vec<f64>,
    pub flagged: Vec<bool>,
    pub flagged_label: String,
    pub curve: Option<Line>,
}

/// Something that draws itself on any plotters backend.
pub trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// Matplotlib's "tab10": distinguishable, and none too pale on white.
const PALETTE: [RGBColor; 10] = [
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

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            let bytes = match style {
                FontStyle::Bold => dejavu::sans::bold(),
                _ => dejavu::sans::regular(),
            };
            // The embedded font is a valid TrueType file; failing here is a build defect.
            plotters::style::register_font("sans-serif", style, bytes)
                .unwrap_or_else(|_| panic!("embedded DejaVu Sans is not a valid font"));
        }
    });
}

/// Writes `stem.svg` and `stem.png`; returns both paths.
pub fn save(fig: &impl Figure, stem: &Path) -> Result<Vec<PathBuf>> {
    register_font();
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    let io = |p: &Path, e: &dyn std::fmt::Display| Error::Run(format!("{}: {e}", p.display()));
    {
        let root = SVGBackend::new(&svg, fig.size()).into_drawing_area();
        fig.draw_on(&root)
            .and_then(|_| root.present().map_err(Into::into))
            .map_err(|e| io(&svg, &e))?;
    }
    {
        let root = BitMapBackend::new(&png, fig.size()).into_drawing_area();
        fig.draw_on(&root)
            .and_then(|_| root.present().map_err(Into::into))
            .map_err(|e| io(&png, &e))?;
    }
    Ok(vec![svg, png])
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |b, v| {
            (b.0.min(v), b.1.max(v))
        })
}

/// A range with 5 % room, or a symmetric one around a single value.
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1e-12)
    };
    (lo - pad, hi + pad)
}

impl Chart {
    fn draw_in<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, scale: f64) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let pts = || self.lines.iter().flat_map(|l| l.points.iter());
        let (x0, x1) = range_of(pts().map(|p| p.0));
        let (y0, y1) = self.y_range.unwrap_or_else(|| {
            padded(
                range_of(pts().map(|p| p.1)).0,
                range_of(pts().map(|p| p.1)).1,
            )
        });
        let px = |v: f64| (v * scale).round() as u32;
        let mut b = ChartBuilder::on(area);
        b.caption(&self.title, ("sans-serif", px(22.0)))
            .margin(px(12.0))
            .x_label_area_size(px(50.0))
            .y_label_area_size(px(90.0));
        if self.log_x {
            let (x0, x1) = if x0.is_finite() && x0 > 0.0 && x1 > x0 {
                (x0 / 1.15, x1 * 1.15)
            } else {
                (1.0, 10.0)
            };
            let chart = b.build_cartesian_2d((x0..x1).log_scale(), y0..y1)?;
            self.finish(chart, scale)
        } else {
            let (x0, x1) = if x1 > x0 { (x0, x1) } else { padded(x0, x1) };
            let chart = b.build_cartesian_2d(x0..x1, y0..y1)?;
            self.finish(chart, scale)
        }
    }

    fn finish<'a, DB: DrawingBackend + 'a, X>(
        &self,
        mut chart: ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
        scale: f64,
    ) -> DrawResult
    where
        DB::ErrorType: 'static,
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let px = |v: f64| (v * scale).round() as u32;
        chart
            .configure_mesh()
            .x_desc(&self.x_desc)
            .y_desc(&self.y_desc)
            .label_style(("sans-serif", px(15.0)))
            .axis_desc_style(("sans-serif", px(16.0)))
            // Major grid lines only: the fine mesh adds nothing at report size but bytes.
            .max_light_lines(0)
            .draw()?;
        for (i, l) in self.lines.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let pts = if l.joined { &l.points[..] } else { &[] };
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
                .label(l.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            if l.markers || !l.joined {
                let r = if l.joined { 3 } else { 6 };
                chart.draw_series(l.points.iter().map(|&p| Circle::new(p, r, color.filled())))?;
            }
        }
        if self.lines.len() > 1 && !self.no_legend {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", px(14.0)))
                .draw()?;
        }
        Ok(())
    }
}

impl Figure for Chart {
    fn size(&self) -> (u32, u32) {
        (1000, 620)
    }
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        self.draw_in(root, 1.0)
    }
}

impl Figure for Panels {
    fn size(&self) -> (u32, u32) {
        let cols = self.columns.max(1) as u32;
        let rows = self.charts.len().div_ceil(self.columns.max(1)) as u32;
        (700 * cols, 60 + 430 * rows.max(1))
    }
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let body = root.titled(&self.title, ("sans-serif", 26))?;
        let cols = self.columns.max(1);
        let rows = self.charts.len().div_ceil(cols).max(1);
        for (area, chart) in body.split_evenly((rows, cols)).iter().zip(&self.charts) {
            chart.draw_in(area, 0.9)?;
        }
        Ok(())
    }
}

/// Cell edges: midpoints between grid values, half a step beyond the ends.
fn edges(v: &[f64]) -> Vec<f64> {
    let n = v.len();
    if n == 1 {
        return vec![v[0] - 0.5, v[0] + 0.5];
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(v[0] - 0.5 * (v[1] - v[0]));
    for k in 1..n {
        e.push(0.5 * (v[k - 1] + v[k]));
    }
    e.push(v[n - 1] + 0.5 * (v[n - 1] - v[n - 2]));
    e
}

impl Figure for Map {
    fn size(&self) -> (u32, u32) {
        (1100, 800)
    }
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (w, _) = root.dim_in_pixel();
        let (main, bar) = root.split_horizontally(w - 150);
        let (ex, ey) = (edges(&self.xs), edges(&self.ys));
        let (z0, z1) = range_of(self.z.iter().copied());
        let (z0, z1) = if z1 > z0 { (z0, z1) } else { padded(z0, z1) };
        let mut chart = ChartBuilder::on(&main)
            .caption(&self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(80)
            .build_cartesian_2d(ex[0]..ex[ex.len() - 1], ey[0]..ey[ey.len() - 1])?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&self.x_desc)
            .y_desc(&self.y_desc)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 16))
            .draw()?;
        let nx = self.xs.len();
        let cells = (0..self.ys.len()).flat_map(|i| (0..nx).map(move |j| (i, j)));
        chart.draw_series(cells.clone().map(|(i, j)| {
            let z = self.z[i * nx + j];
            let color = if z.is_finite() {
                ViridisRGB.get_color_normalized(z, z0, z1)
            } else {
                RGBColor(200, 200, 200)
            };
            Rectangle::new([(ex[j], ey[i]), (ex[j + 1], ey[i + 1])], color.filled())
        }))?;
        // Hatching: one diagonal per flagged cell, which reads as a hatched region.
        let hatch = BLACK.mix(0.55).stroke_width(1);
        chart
            .draw_series(
                cells
                    .filter(|&(i, j)| self.flagged[i * nx + j])
                    .map(|(i, j)| {
                        PathElement::new(vec![(ex[j], ey[i]), (ex[j + 1], ey[i + 1])], hatch)
                    }),
            )?
            .label(self.flagged_label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y + 6), (x + 12, y - 6)], hatch));
        if let Some(c) = &self.curve {
            let red = RED.stroke_width(3);
            chart
                .draw_series(LineSeries::new(c.points.iter().copied(), red))?
                .label(c.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()?;
        // Colour bar.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(60)
            .margin_bottom(70)
            .margin_right(10)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, z0..z1)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(&self.z_desc)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()?;
        let bands = 100;
        cb.draw_series((0..bands).map(|k| {
            let a = z0 + (z1 - z0) * k as f64 / bands as f64;
            let b = z0 + (z1 - z0) * (k + 1) as f64 / bands as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                ViridisRGB
                    .get_color_normalized(0.5 * (a + b), z0, z1)
                    .filled(),
            )
        }))?;
        Ok(())
    }
}
