//! Report plots (SVG and PNG, with plotters): a metric against one axis with one line per
//! value of another (or per span, or one panel per span), 2-D maps with the loss-of-contact
//! region, drawn from a run's `scenarios.csv`; time histories and their single-sided
//! amplitude spectra (`fft`).

use std::path::{Path, PathBuf};

use crate::config::plot_spec::{Metric, PlotSpec, validate};
use crate::error::{Error, InputError, Result};

pub mod display;
pub mod fft;
pub mod figure;
mod svg_text;

use display::quantity;
use figure::{Chart, Line, Map, Panels};

/// A run's `scenarios.csv`, all values as numbers (NaN where empty or text).
pub struct Table {
    pub path: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    pub fn read(path: &Path) -> Result<Table> {
        let err = |e: &dyn std::fmt::Display| Error::Run(format!("{}: {e}", path.display()));
        let mut rdr = csv::Reader::from_path(path).map_err(|e| err(&e))?;
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| err(&e))?
            .iter()
            .map(String::from)
            .collect();
        let rows = rdr
            .records()
            .map(|r| r.map(|r| r.iter().map(|v| v.parse().unwrap_or(f64::NAN)).collect()))
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| err(&e))?;
        Ok(Table {
            path: path.display().to_string(),
            header,
            rows,
        })
    }
    /// Index of a column that is known to exist (validated, or of the contract).
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .expect("validated column")
    }
    fn ambiguous(&self, spec: &PlotSpec) -> Error {
        Error::Input(InputError::new(
            &self.path,
            "plot",
            format!(
                "{} against {}",
                spec.map.as_deref().unwrap_or(&spec.y),
                spec.x
            ),
            "one value of every other varying axis: fix it with where = { axis = value }",
        ))
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300)
}

fn sorted_unique(mut v: Vec<f64>) -> Vec<f64> {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| close(*a, *b));
    v
}

/// One chart of `y` against `x` from `rows`, a line per value of `lines` (or per span).
fn line_chart(t: &Table, rows: &[&Vec<f64>], spec: &PlotSpec, y: &str) -> Result<Chart> {
    let xk = t.col(&spec.x);
    // (label, metric, the (column, value) a line keeps, if any)
    type Series = (String, Metric, Option<(usize, f64)>);
    let mut series: Vec<Series> = Vec::new();
    match spec.lines.as_deref() {
        Some("span") => {
            for j in 1.. {
                let Some(m) = Metric::find(&format!("{y}_{j}"), &t.header) else {
                    break;
                };
                series.push((format!("span {j}"), m, None));
            }
        }
        Some(l) => {
            let lk = t.col(l);
            for v in sorted_unique(rows.iter().map(|r| r[lk]).collect()) {
                let m = Metric::find(y, &t.header).expect("validated metric");
                series.push((quantity(l).value(l, v), m, Some((lk, v))));
            }
        }
        None => series.push((
            quantity(y).short(y),
            Metric::find(y, &t.header).expect("validated"),
            None,
        )),
    }
    let (qx, qy) = (quantity(&spec.x), quantity(y));
    let loss = t.header.iter().position(|h| h == "loss_of_contact");
    let mut lost = Vec::new();
    let mut lines = Vec::new();
    for (label, metric, filter) in series {
        let mut pts: Vec<(f64, f64, bool)> = rows
            .iter()
            .filter(|r| filter.is_none_or(|(k, v)| close(r[k], v)))
            .map(|r| {
                (
                    r[xk] * qx.scale,
                    metric.value(r) * qy.scale,
                    loss.is_some_and(|k| r[k] == 1.0),
                )
            })
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Two points at one x on one line: another axis varies and must be fixed.
        if pts.windows(2).any(|w| w[0].0 == w[1].0) {
            return Err(t.ambiguous(spec));
        }
        lost.extend(pts.iter().filter(|p| p.2).map(|p| (p.0, p.1)));
        lines.push(Line::sampled(
            label,
            pts.iter().map(|p| (p.0, p.1)).collect(),
        ));
    }
    if !lost.is_empty() {
        lines.push(Line::loss_markers(lost));
    }
    if lines.iter().all(|l| l.points.is_empty()) {
        return Err(Error::Run(format!(
            "{}: no finite values for {y} against {}",
            t.path, spec.x
        )));
    }
    Ok(Chart {
        title: format!("{} against {}", qy.short(y), qx.short(&spec.x)),
        x_desc: qx.axis(&spec.x),
        y_desc: qy.axis(y),
        log_x: spec.log_x,
        lines,
        ..Default::default()
    })
}

fn map_figure(dir: &Path, t: &Table, rows: &[&Vec<f64>], spec: &PlotSpec, z: &str) -> Result<Map> {
    let (xk, yk) = (t.col(&spec.x), t.col(&spec.y));
    let metric = Metric::find(z, &t.header).expect("validated metric");
    let loss = t.header.iter().position(|h| h == "loss_of_contact");
    let xs = sorted_unique(rows.iter().map(|r| r[xk]).collect());
    let ys = sorted_unique(rows.iter().map(|r| r[yk]).collect());
    let (nx, ny) = (xs.len(), ys.len());
    if nx == 0 || ny == 0 {
        return Err(Error::Run(format!("{}: nothing to map", t.path)));
    }
    let mut zv = vec![f64::NAN; nx * ny];
    let mut flagged = vec![false; nx * ny];
    let mut seen = vec![false; nx * ny];
    let index = |v: &[f64], x: f64| v.iter().position(|&a| close(a, x));
    for r in rows {
        let (Some(j), Some(i)) = (index(&xs, r[xk]), index(&ys, r[yk])) else {
            continue;
        };
        let c = i * nx + j;
        if std::mem::replace(&mut seen[c], true) {
            return Err(t.ambiguous(spec));
        }
        zv[c] = metric.value(r) * quantity(z).scale;
        flagged[c] = loss.is_some_and(|k| r[k] == 1.0);
    }
    let (qx, qy, qz) = (quantity(&spec.x), quantity(&spec.y), quantity(z));
    Ok(Map {
        title: format!(
            "{} over {} and {}",
            qz.short(z),
            qx.short(&spec.x),
            qy.short(&spec.y)
        ),
        x_desc: qx.axis(&spec.x),
        y_desc: qy.axis(&spec.y),
        z_desc: qz.axis(z),
        xs,
        ys,
        z: zv,
        flagged,
        flagged_label: "loss of contact".into(),
        boundary: boundary_points(dir, spec)?,
    })
}

/// The boundary of `dir/boundary.csv`, one point per combination: (the map's y, the first
/// loss, the bracket's low and high end), when the map is over speed_ratio and that file's
/// other axis is the map's vertical axis.
fn boundary_points(dir: &Path, spec: &PlotSpec) -> Result<Vec<(f64, f64, f64, f64)>> {
    let path = dir.join("boundary.csv");
    if spec.x != "speed_ratio" || !path.exists() {
        return Ok(vec![]);
    }
    let t = Table::read(&path)?;
    let col = |c: &str| t.header.iter().position(|h| h == c);
    let (Some(yk), Some(bk), Some(lk), Some(hk)) = (
        col(&spec.y),
        col("boundary"),
        col("speed_ratio_lower"),
        col("speed_ratio_upper"),
    ) else {
        return Ok(vec![]);
    };
    Ok(t.rows
        .iter()
        .map(|r| (r[yk], r[bk], r[lk], r[hk]))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .map(|(y, b, lo, hi)| (y, b, if lo.is_finite() { lo } else { b }, hi))
        .collect())
}

/// Draws `spec` from `dir/scenarios.csv` into `dir/<stem>.svg` and `.png`; returns the paths.
pub fn draw(dir: &Path, spec: &PlotSpec) -> Result<Vec<PathBuf>> {
    if spec.band {
        return band_plot(dir, spec);
    }
    let t = Table::read(&dir.join("scenarios.csv"))?;
    validate(spec, &t.header, &t.path, "plot").map_err(Error::Input)?;
    let fixed: Vec<(usize, f64)> = spec
        .filter
        .iter()
        .flatten()
        .map(|(k, v)| (t.col(k), *v))
        .collect();
    let rows: Vec<&Vec<f64>> = t
        .rows
        .iter()
        .filter(|r| fixed.iter().all(|&(k, v)| close(r[k], v)))
        .collect();
    if rows.is_empty()
        && let Some((k, v)) = spec.filter.iter().flatten().next()
    {
        return Err(Error::Input(InputError::new(
            &t.path,
            format!("plot.where.{k}"),
            v,
            format!(
                "a value the column takes (one of {})",
                sorted_unique(t.rows.iter().map(|r| r[t.col(k)]).collect())
                    .iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )));
    }
    let stem = dir.join(spec.stem());
    if let Some(z) = &spec.map {
        return figure::save(&map_figure(dir, &t, &rows, spec, z)?, &stem);
    }
    if let Some(by) = &spec.panels {
        let mut charts = Vec::new();
        if by == "span" {
            for j in 1.. {
                let y = format!("{}_{j}", spec.y);
                if !t.header.contains(&y) {
                    break;
                }
                let mut c = line_chart(&t, &rows, spec, &y)?;
                c.title = format!("({}) span {j}", panel_letter(j - 1));
                charts.push(c);
            }
        } else {
            let pk = t.col(by);
            for (i, v) in sorted_unique(rows.iter().map(|r| r[pk]).collect())
                .into_iter()
                .enumerate()
            {
                let sub: Vec<&Vec<f64>> =
                    rows.iter().copied().filter(|r| close(r[pk], v)).collect();
                let mut c = line_chart(&t, &sub, spec, &spec.y)?;
                c.title = format!("({}) {}", panel_letter(i), quantity(by).value(by, v));
                charts.push(c);
            }
        }
        let panels = Panels {
            title: format!(
                "{} against {}{}",
                quantity(&spec.y).short(&spec.y),
                quantity(&spec.x).short(&spec.x),
                filter_note(spec)
            ),
            columns: 2,
            charts,
        };
        return figure::save(&panels, &stem);
    }
    let mut chart = line_chart(&t, &rows, spec, &spec.y)?;
    chart.title += &filter_note(spec);
    figure::save(&chart, &stem)
}

/// A band plot: the mean of `y` over the seeds against `x` from statistics.csv, its 5–95 %
/// quantiles shaded (`p_loss`: the probability and its 95 % interval).
fn band_plot(dir: &Path, spec: &PlotSpec) -> Result<Vec<PathBuf>> {
    let t = Table::read(&dir.join("statistics.csv"))?;
    let (mean, lo, hi) = if spec.y == "p_loss" {
        (
            "p_loss".to_string(),
            "p_loss_low".to_string(),
            "p_loss_high".to_string(),
        )
    } else {
        let y = &spec.y;
        (format!("{y}_mean"), format!("{y}_q05"), format!("{y}_q95"))
    };
    let find = |c: &str| {
        t.header.iter().position(|h| h == c).ok_or_else(|| {
            Error::Input(InputError::new(
                &t.path,
                "plot.y",
                &spec.y,
                format!("a metric of statistics.csv (no column {c})"),
            ))
        })
    };
    let (xk, mk, lk, hk) = (find(&spec.x)?, find(&mean)?, find(&lo)?, find(&hi)?);
    let fixed: Vec<(usize, f64)> = spec
        .filter
        .iter()
        .flatten()
        .map(|(k, v)| Ok((find(k)?, *v)))
        .collect::<Result<_>>()?;
    let (qx, qy) = (quantity(&spec.x), quantity(&spec.y));
    let mut rows: Vec<(f64, f64, f64, f64)> = t
        .rows
        .iter()
        .filter(|r| fixed.iter().all(|&(k, v)| close(r[k], v)))
        .map(|r| {
            (
                r[xk] * qx.scale,
                r[mk] * qy.scale,
                r[lk] * qy.scale,
                r[hk] * qy.scale,
            )
        })
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let band_label = if spec.y == "p_loss" {
        "95 % interval"
    } else {
        "5–95 % of the seeds"
    };
    let chart = Chart {
        title: format!(
            "{} over the seeds against {}{}",
            qy.short(&spec.y),
            qx.short(&spec.x),
            filter_note(spec)
        ),
        x_desc: qx.axis(&spec.x),
        y_desc: format!("{} (mean; shaded: {band_label})", qy.axis(&spec.y)),
        log_x: spec.log_x,
        lines: vec![Line::sampled(
            "mean",
            rows.iter().map(|p| (p.0, p.1)).collect(),
        )],
        bands: vec![
            rows.iter()
                .filter(|p| p.2.is_finite() && p.3.is_finite())
                .map(|p| (p.0, p.2, p.3))
                .collect(),
        ],
        ..Default::default()
    };
    figure::save(&chart, &dir.join(spec.stem()))
}

/// (a), (b), … as the paper labels its panels.
pub fn panel_letter(i: usize) -> char {
    (b'a' + (i % 26) as u8) as char
}

/// " (mass_ratio = 0.4)" for a plot with a `where` filter.
fn filter_note(spec: &PlotSpec) -> String {
    match &spec.filter {
        Some(f) if !f.is_empty() => {
            let parts: Vec<String> = f.iter().map(|(k, v)| quantity(k).value(k, *v)).collect();
            format!(" ({})", parts.join(", "))
        }
        _ => String::new(),
    }
}

/// Single-sided amplitude spectrum of a uniformly sampled signal: (frequencies in Hz,
/// amplitudes in the signal's unit). A sinusoid A sin(2πft) on a bin gives A at f.
pub fn amplitude_spectrum(signal: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    use fft::Complex;
    let n = signal.len();
    if n == 0 {
        return (vec![], vec![]);
    }
    let mut buf: Vec<Complex> = signal.iter().map(|&v| Complex { re: v, im: 0.0 }).collect();
    fft::forward(&mut buf);
    let half = n / 2 + 1;
    let freqs = (0..half).map(|k| k as f64 / (n as f64 * dt)).collect();
    let amps = (0..half)
        .map(|k| {
            let a = buf[k].norm() / n as f64;
            // DC and (even n) Nyquist appear once; every other bin is folded from ±f.
            if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
                a
            } else {
                2.0 * a
            }
        })
        .collect();
    (freqs, amps)
}

/// The amplitude axis of a spectrum of `column`: "amplitude of F (N)".
pub fn spectrum_axis(column: &str) -> String {
    let q = quantity(column);
    let what = if q.symbol.is_empty() {
        column
    } else {
        q.symbol
    };
    if q.unit.is_empty() {
        format!("amplitude of {what}")
    } else {
        format!("amplitude of {what} ({})", q.unit)
    }
}

/// Unit of a `history` column, for tables (SI).
pub fn history_unit(c: &str) -> &'static str {
    match c {
        c if c.starts_with("w_")
            || c.starts_with("rail_w")
            || c == "car_heave"
            || c.starts_with("x_") =>
        {
            " (m, upward)"
        }
        c if c.starts_with("contact_force") => " (N, compression)",
        "car_pitch" => " (rad)",
        "car_heave_accel" => " (m/s²)",
        "car_pitch_accel" => " (rad/s²)",
        "structure_energy" => " (J)",
        "time" => " (s)",
        _ => "",
    }
}

/// The spectrum a figure shows: the signal less its least-squares line (a crossing's
/// quasi-static part would swamp the vibration), times a Hann window (the record does not
/// hold whole periods), amplitudes divided by the window's mean so that a sinusoid reads its
/// amplitude; up to 1.2 × the highest frequency above 1e-3 of the peak (DC left out).
pub fn spectrum_points(signal: &[f64], dt: f64) -> Vec<(f64, f64)> {
    let n = signal.len();
    if n < 4 {
        return vec![];
    }
    let tm = (n - 1) as f64 / 2.0;
    let mean = signal.iter().sum::<f64>() / n as f64;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, &v) in signal.iter().enumerate() {
        let d = i as f64 - tm;
        sxy += d * (v - mean);
        sxx += d * d;
    }
    let slope = sxy / sxx;
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 * (1.0 - (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos()))
        .collect();
    let gain = window.iter().sum::<f64>() / n as f64;
    let prepared: Vec<f64> = signal
        .iter()
        .zip(&window)
        .enumerate()
        .map(|(i, (&v, w))| (v - mean - slope * (i as f64 - tm)) * w / gain)
        .collect();
    let (f, a) = amplitude_spectrum(&prepared, dt);
    if f.len() < 2 {
        return vec![];
    }
    let peak = a.iter().skip(1).fold(0.0f64, |m, v| m.max(*v));
    let top = (1..a.len())
        .filter(|&k| a[k] > 1e-3 * peak)
        .max()
        .unwrap_or(1);
    let last = ((top as f64 * 1.2) as usize).clamp(1, f.len() - 1);
    (1..=last).map(|k| (f[k], a[k])).collect()
}

/// Draws a time history (`column` against `time`) of a `history` run and its single-sided
/// amplitude spectrum: `<stem>-<column>.svg/.png` and `<stem>-<column>-spectrum.svg/.png`.
pub fn history_plots(
    history: &crate::analysis::history::History,
    column: &str,
    stem: &Path,
) -> Result<Vec<PathBuf>> {
    let Some(k) = history.column(column) else {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--plot",
            column,
            format!("a history column: {}", history.columns.join(", ")),
        )));
    };
    let t: Vec<f64> = history.rows.iter().map(|r| r[0]).collect();
    let y: Vec<f64> = history.rows.iter().map(|r| r[k]).collect();
    let dt = if t.len() > 1 { t[1] - t[0] } else { 1.0 };
    let name = stem
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = stem.parent().unwrap_or(Path::new("."));
    let q = quantity(column);
    let shown: Vec<f64> = y.iter().map(|v| v * q.scale).collect();
    let time = Chart {
        title: format!("{} against time", q.short(column)),
        x_desc: "time t (s)".into(),
        y_desc: q.axis(column),
        log_x: false,
        lines: vec![Line::thinned(
            column,
            t.iter().copied().zip(shown.iter().copied()).collect(),
            3000,
        )],
        ..Default::default()
    };
    let spectrum = Chart {
        title: format!(
            "amplitude spectrum of {} (trend removed, Hann window)",
            q.short(column)
        ),
        x_desc: "frequency f (Hz)".into(),
        y_desc: spectrum_axis(column),
        log_x: false,
        lines: vec![Line::thinned(column, spectrum_points(&shown, dt), 3000)],
        ..Default::default()
    };
    let mut out = figure::save(&time, &dir.join(format!("{name}-{column}")))?;
    out.extend(figure::save(
        &spectrum,
        &dir.join(format!("{name}-{column}-spectrum")),
    )?);
    Ok(out)
}
