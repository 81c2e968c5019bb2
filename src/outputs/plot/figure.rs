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
#[derive(Debug, Clone, Default)]
pub struct Line {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Draws a marker at every point (sweep results) or not (time histories).
    pub markers: bool,
    /// Joins the points (false: markers only, e.g. flagged points).
    pub joined: bool,
    /// A colour of its own (None: the next of the palette).
    pub color: Option<RGBColor>,
    /// Crosses instead of dots (flagged points: loss of contact).
    pub cross: bool,
}

impl Line {
    /// Points joined, with markers (sweep results).
    pub fn sampled(label: impl Into<String>, points: Vec<(f64, f64)>) -> Line {
        Line {
            label: label.into(),
            points,
            markers: true,
            joined: true,
            ..Default::default()
        }
    }
    /// Points joined, no markers (time histories, spectra, traced curves).
    pub fn curve(label: impl Into<String>, points: Vec<(f64, f64)>) -> Line {
        Line {
            label: label.into(),
            points,
            markers: false,
            joined: true,
            ..Default::default()
        }
    }

    /// Red crosses at `points`: the scenarios that lost contact.
    pub fn loss_markers(points: Vec<(f64, f64)>) -> Line {
        Line {
            label: "loss of contact".into(),
            points,
            markers: true,
            joined: false,
            color: Some(RGBColor(214, 39, 40)),
            cross: true,
        }
    }

    /// A curve of at most about `max` points: every k-th sample of a long time history (a
    /// 2000-pixel-wide plot cannot show more; the last sample is kept).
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
    /// Shaded bands (x, low, high), drawn under the lines.
    pub bands: Vec<Vec<(f64, f64, f64)>>,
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
    /// The traced boundary, one point per combination: (y, first loss, bracket low, high).
    pub boundary: Vec<(f64, f64, f64, f64)>,
}

/// Something that draws itself on any plotters backend, at `scale` × its nominal size.
pub trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, scale: f64) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// PNGs are drawn at this multiple of the nominal size (print resolution: a 1000 × 620
/// chart becomes 2000 × 1240 pixels).
pub const PNG_SCALE: f64 = 2.0;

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

/// Writes `stem.svg` (text as glyph outlines) and `stem.png` (at [`PNG_SCALE`]); returns
/// both paths.
pub fn save(fig: &impl Figure, stem: &Path) -> Result<Vec<PathBuf>> {
    register_font();
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    let io =
        |p: &Path, e: &dyn std::fmt::Display| Error::io(p, std::io::Error::other(e.to_string()));
    {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, fig.size()).into_drawing_area();
            fig.draw_on(&root, 1.0)
                .and_then(|_| root.present().map_err(Into::into))
                .map_err(|e| io(&svg, &e))?;
        }
        std::fs::write(&svg, super::svg_text::text_to_paths(&text))
            .map_err(|e| Error::io(&svg, e))?;
    }
    {
        let (w, h) = fig.size();
        let size = (
            (w as f64 * PNG_SCALE).round() as u32,
            (h as f64 * PNG_SCALE).round() as u32,
        );
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        fig.draw_on(&root, PNG_SCALE)
            .and_then(|_| root.present().map_err(Into::into))
            .map_err(|e| io(&png, &e))?;
    }
    Ok(vec![svg, png])
}

/// The tick labels of a linear axis over `lo..hi`: every label with the decimals its step
/// needs (0.05 → two), never "-0".
pub fn tick_label(v: f64, lo: f64, hi: f64) -> String {
    let span = (hi - lo).abs();
    if !(span.is_finite() && span > 0.0) {
        return format!("{}", v + 0.0);
    }
    // A step finer than any plotters chooses (it takes 1, 2 or 5 × 10^k for at most about
    // ten labels): every label of an axis gets the same, sufficient decimals.
    let raw = span / 20.0;
    let k = raw.log10().floor();
    let m = raw / 10f64.powf(k);
    let step = 10f64.powf(k)
        * if m <= 1.0 {
            1.0
        } else if m <= 2.0 {
            2.0
        } else if m <= 5.0 {
            5.0
        } else {
            10.0
        };
    let big = lo.abs().max(hi.abs());
    if !(1e-3..1e5).contains(&big) {
        // Far from 1: powers of ten.
        if v == 0.0 {
            return "0".into();
        }
        let e = v.abs().log10().floor() as i32;
        let mant = v / 10f64.powi(e);
        let digits = (-(step / 10f64.powi(e)).log10().floor()).clamp(0.0, 4.0) as usize;
        return format!("{mant:.digits$}·{}", super::display::power_of_ten(e));
    }
    let decimals = (-step.log10().floor()).clamp(0.0, 8.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// The tick labels of a logarithmic axis: powers of ten only.
pub fn log_tick_label(v: f64) -> String {
    let e = v.log10();
    if (e - e.round()).abs() < 1e-6 {
        super::display::power_of_ten(e.round() as i32)
    } else {
        String::new()
    }
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |b, v| {
            (b.0.min(v), b.1.max(v))
        })
}

/// `lo..hi` widened to whole steps of a 1, 2 or 5 × 10^k tick spacing (about 5–10 of
/// them), so that the frame starts and ends at a labelled tick; and the tick count.
fn to_ticks(lo: f64, hi: f64) -> (f64, f64, usize) {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return (lo, hi, 10);
    }
    let raw = span / 8.0;
    let k = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * k)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * k);
    let (a, b) = ((lo / step).floor(), (hi / step).ceil());
    (a * step, b * step, (b - a) as usize + 1)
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
        let band_pts: Vec<(f64, f64)> = self
            .bands
            .iter()
            .flatten()
            .flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)])
            .collect();
        let pts = || {
            self.lines
                .iter()
                .flat_map(|l| l.points.iter())
                .chain(&band_pts)
        };
        let (x0, x1) = range_of(pts().map(|p| p.0));
        // Markers at the ends of the range would sit on the frame, half hidden.
        let (x0, x1) = if self.lines.iter().any(|l| l.markers) && x1 > x0 && !self.log_x {
            let pad = 0.03 * (x1 - x0);
            (x0 - pad, x1 + pad)
        } else {
            (x0, x1)
        };
        // A fitted range ends at labelled ticks, so the lowest and highest are shown.
        let (y0, y1, y_ticks) = match self.y_range {
            Some((a, b)) => (a, b, 10),
            None => {
                let (a, b) = padded(
                    range_of(pts().map(|p| p.1)).0,
                    range_of(pts().map(|p| p.1)).1,
                );
                to_ticks(a, b)
            }
        };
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
            self.finish(chart, scale, &|v| log_tick_label(*v), (y0, y1, y_ticks))
        } else {
            let (x0, x1) = if x1 > x0 { (x0, x1) } else { padded(x0, x1) };
            let chart = b.build_cartesian_2d(x0..x1, y0..y1)?;
            self.finish(chart, scale, &|v| tick_label(*v, x0, x1), (y0, y1, y_ticks))
        }
    }

    fn finish<'a, DB: DrawingBackend + 'a, X>(
        &self,
        mut chart: ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
        scale: f64,
        x_label: &dyn Fn(&f64) -> String,
        (y0, y1, y_ticks): (f64, f64, usize),
    ) -> DrawResult
    where
        DB::ErrorType: 'static,
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let px = |v: f64| (v * scale).round() as u32;
        let width = |w: f64| ((w * scale).round() as u32).max(1);
        chart
            .configure_mesh()
            .x_desc(&self.x_desc)
            .y_desc(&self.y_desc)
            .x_label_formatter(x_label)
            .y_label_formatter(&|v| tick_label(*v, y0, y1))
            .y_labels(y_ticks.max(2))
            .label_style(("sans-serif", px(15.0)))
            .axis_desc_style(("sans-serif", px(16.0)))
            // Major grid lines only: the fine mesh adds nothing at report size but bytes.
            .max_light_lines(0)
            .draw()?;
        for b in &self.bands {
            let outline: Vec<(f64, f64)> = b
                .iter()
                .map(|p| (p.0, p.2))
                .chain(b.iter().rev().map(|p| (p.0, p.1)))
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(
                outline,
                PALETTE[0].mix(0.2).filled(),
            )))?;
        }
        let mut palette = PALETTE.iter().cycle();
        for l in &self.lines {
            let color = match l.color {
                Some(c) => c,
                None => *palette.next().unwrap_or(&PALETTE[0]),
            };
            let stroke = color.stroke_width(width(2.0));
            let pts = if l.joined { &l.points[..] } else { &[] };
            // The bitmap backend fills a wide polyline as one outline polygon, which a dense,
            // rough curve (m(v) of a boundary search, a long history) folds over itself and
            // leaves hollow. In a PNG (the only render at a scale above 1) a wide line is
            // drawn with a square brush instead: 1-px polylines, one per pixel of the brush.
            let brush = scale > 1.0 && width(2.0) > 1;
            if brush {
                brushed_polyline(&chart, pts, width(2.0), color)?;
            }
            let stroked: &[(f64, f64)] = if brush { &[] } else { pts };
            let series = chart
                .draw_series(LineSeries::new(stroked.iter().copied(), stroke))?
                .label(l.label.as_str());
            let (arm, gap, len) = (px(6.0) as i32, px(10.0) as i32, px(20.0) as i32);
            let legend = color.stroke_width(width(2.0));
            // The legend draws each line as the plot does: a cross, a dot, a line, or a
            // line through a dot.
            let dot = if l.joined { px(3.0) } else { px(6.0) } as i32;
            match (l.cross, l.joined, l.markers) {
                (true, _, _) => {
                    series.legend(move |(x, y)| Cross::new((x + gap, y), arm, legend));
                }
                (false, false, _) => {
                    series.legend(move |(x, y)| Circle::new((x + gap, y), dot, color.filled()));
                }
                (false, true, true) => {
                    series.legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (len, 0)], legend)
                            + Circle::new((gap, 0), dot, color.filled())
                    });
                }
                (false, true, false) => {
                    series
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + len, y)], legend));
                }
            }
            if l.cross {
                chart.draw_series(
                    l.points
                        .iter()
                        .map(|&p| Cross::new(p, px(6.0) as i32, color.stroke_width(width(2.0)))),
                )?;
            } else if l.markers || !l.joined {
                let r = if l.joined { px(3.0) } else { px(6.0) };
                chart.draw_series(l.points.iter().map(|&p| Circle::new(p, r, color.filled())))?;
            }
        }
        if self.lines.len() > 1 && !self.no_legend {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .legend_area_size(px(30.0))
                .margin(px(8.0))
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
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, scale: f64) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        self.draw_in(root, scale)
    }
}

impl Figure for Panels {
    fn size(&self) -> (u32, u32) {
        let cols = self.columns.max(1) as u32;
        let rows = self.charts.len().div_ceil(self.columns.max(1)) as u32;
        (700 * cols, 60 + 430 * rows.max(1))
    }
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, scale: f64) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        // Room above the title, whose ascenders would otherwise touch the top edge.
        let root = root.margin((12.0 * scale).round() as u32, 0, 0, 0);
        let body = root.titled(&self.title, ("sans-serif", (26.0 * scale).round() as u32))?;
        let cols = self.columns.max(1);
        let rows = self.charts.len().div_ceil(cols).max(1);
        for (area, chart) in body.split_evenly((rows, cols)).iter().zip(&self.charts) {
            chart.draw_in(area, 0.9 * scale)?;
        }
        Ok(())
    }
}

/// `points` joined by a line `width` pixels wide, drawn as `width`² one-pixel polylines
/// offset by each pixel of a square brush (a one-pixel line is never hollow).
fn brushed_polyline<DB: DrawingBackend, X: Ranged<ValueType = f64>>(
    chart: &ChartContext<'_, DB, Cartesian2d<X, RangedCoordf64>>,
    points: &[(f64, f64)],
    width: u32,
    color: RGBColor,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let area = chart.plotting_area();
    let base = area.get_base_pixel();
    let flat = area.strip_coord_spec();
    let pix: Vec<(i32, i32)> = points
        .iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .map(|p| {
            let (x, y) = area.map_coordinate(p);
            (x - base.0, y - base.1)
        })
        .collect();
    let w = width as i32;
    for dx in -(w / 2)..w - w / 2 {
        for dy in -(w / 2)..w - w / 2 {
            let shifted: Vec<(i32, i32)> = pix.iter().map(|&(x, y)| (x + dx, y + dy)).collect();
            flat.draw(&PathElement::new(shifted, color.stroke_width(1)))?;
        }
    }
    Ok(())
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
        (1200, 800)
    }
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, scale: f64) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let px = |v: f64| (v * scale).round() as u32;
        let width = |w: f64| ((w * scale).round() as u32).max(1);
        root.fill(&WHITE)?;
        let (w, _) = root.dim_in_pixel();
        // The legend and the colour bar stand right of the map, off the data.
        let (main, side) = root.split_horizontally(w - px(250.0));
        let (ex, ey) = (edges(&self.xs), edges(&self.ys));
        let (z0, z1) = range_of(self.z.iter().copied());
        let (z0, z1) = if z1 > z0 { (z0, z1) } else { padded(z0, z1) };
        let (x0, x1, y0, y1) = (ex[0], ex[ex.len() - 1], ey[0], ey[ey.len() - 1]);
        let mut chart = ChartBuilder::on(&main)
            .caption(&self.title, ("sans-serif", px(22.0)))
            .margin(px(15.0))
            .x_label_area_size(px(55.0))
            .y_label_area_size(px(80.0))
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&self.x_desc)
            .y_desc(&self.y_desc)
            .x_label_formatter(&|v| tick_label(*v, x0, x1))
            .y_label_formatter(&|v| tick_label(*v, y0, y1))
            .label_style(("sans-serif", px(15.0)))
            .axis_desc_style(("sans-serif", px(16.0)))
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
        // Light hatching: one thin diagonal per flagged cell, the colour still readable.
        let hatch = WHITE.mix(0.7).stroke_width(width(1.0));
        chart.draw_series(
            cells
                .filter(|&(i, j)| self.flagged[i * nx + j])
                .map(|(i, j)| {
                    PathElement::new(vec![(ex[j], ey[i]), (ex[j + 1], ey[i + 1])], hatch)
                }),
        )?;
        // The boundary as what it is: one point per combination, with its bracket.
        let red = RGBColor(214, 39, 40);
        chart.draw_series(self.boundary.iter().map(|&(y, _, lo, hi)| {
            PathElement::new(vec![(lo, y), (hi, y)], red.stroke_width(width(2.0)))
        }))?;
        chart.draw_series(
            self.boundary
                .iter()
                .map(|&(y, b, _, _)| Circle::new((b, y), px(2.5), red.filled())),
        )?;
        let (side_legend, bar) = side.split_vertically(px(150.0));
        let font = ("sans-serif", px(15.0)).into_font();
        let mut row = px(60.0) as i32;
        let entry = |y: i32| (px(12.0) as i32, y);
        side_legend.draw(
            &(EmptyElement::at(entry(row))
                + Rectangle::new(
                    [(0, -(px(7.0) as i32)), (px(16.0) as i32, px(7.0) as i32)],
                    RGBColor(68, 1, 84).filled(),
                )
                + PathElement::new(
                    vec![(0, px(7.0) as i32), (px(16.0) as i32, -(px(7.0) as i32))],
                    WHITE.mix(0.7).stroke_width(width(1.0)),
                )
                + Text::new(
                    self.flagged_label.clone(),
                    (px(24.0) as i32, -(px(8.0) as i32)),
                    font.clone(),
                )),
        )?;
        if !self.boundary.is_empty() {
            row += px(30.0) as i32;
            side_legend.draw(
                &(EmptyElement::at(entry(row))
                    + PathElement::new(
                        vec![(0, 0), (px(16.0) as i32, 0)],
                        red.stroke_width(width(2.0)),
                    )
                    + Circle::new((px(8.0) as i32, 0), px(2.5), red.filled())
                    + Text::new(
                        "first loss of contact",
                        (px(24.0) as i32, -(px(8.0) as i32)),
                        font.clone(),
                    )),
            )?;
            side_legend.draw(
                &(EmptyElement::at(entry(row + px(20.0) as i32))
                    + Text::new(
                        "(with its bracket)",
                        (px(24.0) as i32, -(px(8.0) as i32)),
                        font.clone(),
                    )),
            )?;
        }
        // Colour bar.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(px(10.0))
            .margin_bottom(px(70.0))
            .margin_right(px(110.0))
            .y_label_area_size(px(70.0))
            .build_cartesian_2d(0.0..1.0, z0..z1)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(&self.z_desc)
            .y_label_formatter(&|v| tick_label(*v, z0, z1))
            .label_style(("sans-serif", px(14.0)))
            .axis_desc_style(("sans-serif", px(15.0)))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn svg(chart: &Chart) -> String {
        register_font();
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, chart.size()).into_drawing_area();
            chart.draw_on(&root, 1.0).unwrap();
            root.present().unwrap();
        }
        text
    }

    /// The x pixel of every circle's centre.
    fn circles(svg: &str) -> Vec<f64> {
        svg.match_indices("<circle")
            .filter_map(|(k, _)| {
                let rest = &svg[k..];
                let cx = rest.find("cx=\"")? + 4;
                rest[cx..].split('"').next()?.parse().ok()
            })
            .collect()
    }

    #[test]
    fn a_dot_only_line_has_a_dot_in_the_legend_and_no_marker_sits_on_the_frame() {
        let chart = Chart {
            title: "t".into(),
            lines: vec![
                Line::sampled("joined", vec![(0.0, 0.0), (1.0, 1.0)]),
                Line {
                    label: "dots".into(),
                    points: vec![(0.0, 1.0), (1.0, 0.0)],
                    markers: true,
                    joined: false,
                    ..Default::default()
                },
            ],
            ..Default::default()
        };
        let text = svg(&chart);
        let xs = circles(&text);
        // Four markers, and a dot in each legend entry (the line through its dot, the dot).
        assert_eq!(xs.len(), 6, "{xs:?}");
        // The plotting area starts after the y label area (90 px) and the margin (12 px):
        // no marker may sit on its left edge or on the right one.
        let (left, right) = (12.0 + 90.0, 1000.0 - 12.0);
        let markers: Vec<f64> = xs.iter().copied().filter(|&x| x > left - 1.0).collect();
        let lo = markers.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = markers.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(lo > left + 10.0 && hi < right - 10.0, "{lo} … {hi}");
    }

    #[test]
    fn a_fitted_range_ends_at_labelled_ticks() {
        let (a, b, n) = to_ticks(0.0656, 0.3402);
        assert!(
            (a - 0.05).abs() < 1e-12 && (b - 0.35).abs() < 1e-12 && n == 7,
            "{a} {b} {n}"
        );
        let (a, b, n) = to_ticks(0.99, 1.24);
        assert!(
            (a - 0.95).abs() < 1e-12 && (b - 1.25).abs() < 1e-12 && n == 7,
            "{a} {b} {n}"
        );
        // A range of one value is left to the caller's padding.
        assert_eq!(to_ticks(1.0, 1.0), (1.0, 1.0, 10));
    }

    /// Columns where a dense, rough wide line (thousands of samples, as m(v) of a boundary
    /// search draws) leaves a gap inside its own colour.
    fn hollow_columns() -> usize {
        let n = 4000;
        let chart = Chart {
            title: "t".into(),
            lines: vec![Line::curve(
                "m(v)",
                (0..n)
                    .map(|k| {
                        let t = k as f64 / n as f64;
                        let noise = ((k as f64 * 12.9898).sin() * 43758.5453).rem_euclid(1.0);
                        (t, (6.0 * t).sin() + 0.15 * noise)
                    })
                    .collect(),
            )],
            y_range: Some((-1.5, 1.5)),
            ..Default::default()
        };
        let (w, h) = chart.size();
        let (w, h) = ((w as f64 * PNG_SCALE) as u32, (h as f64 * PNG_SCALE) as u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            chart.draw_on(&root, PNG_SCALE).unwrap();
            root.present().unwrap();
        }
        let line = PALETTE[0];
        let near = |p: &[u8]| {
            (p[0] as i32 - line.0 as i32).abs() < 60
                && (p[1] as i32 - line.1 as i32).abs() < 60
                && (p[2] as i32 - line.2 as i32).abs() < 60
        };
        (w / 5..4 * w / 5)
            .filter(|&x| {
                let hits: Vec<u32> = (0..h)
                    .filter(|&y| near(&buf[((y * w + x) * 3) as usize..][..3]))
                    .collect();
                !hits.is_empty() && hits.last().unwrap() - hits[0] + 1 != hits.len() as u32
            })
            .count()
    }

    #[test]
    fn a_dense_rough_wide_line_is_solid_in_the_bitmap() {
        register_font();
        assert_eq!(hollow_columns(), 0);
    }

    #[test]
    fn a_panel_figure_s_title_stands_inside_the_canvas() {
        let dir = tempfile::tempdir().unwrap();
        let chart = Chart {
            title: "panel".into(),
            lines: vec![Line::curve("l", vec![(0.0, 0.0), (1.0, 1.0)])],
            ..Default::default()
        };
        let fig = Panels {
            title: "The figure's title".into(),
            columns: 2,
            charts: vec![chart.clone(), chart],
        };
        save(&fig, &dir.path().join("p")).unwrap();
        let svg = std::fs::read_to_string(dir.path().join("p.svg")).unwrap();
        let at = svg
            .find("aria-label=\"The figure's title\"")
            .expect("the title");
        let rest = &svg[at..];
        let t = rest.find("translate(").unwrap() + "translate(".len();
        let baseline: f64 = rest[t..].split([' ', ')']).nth(1).unwrap().parse().unwrap();
        // The glyphs rise at most the font size (26 px) above their baseline.
        assert!(baseline - 26.0 >= 0.0, "title baseline at {baseline} px");
    }
}
