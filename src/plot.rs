//! Report plots (SVG, with plotters): a metric against one axis with one line per value of
//! another (or per span), drawn from a run's `scenarios.csv`; and single-sided amplitude
//! spectra of time histories (rustfft).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::error::{Error, InputError, Result};

/// One plot of `[output] plots`: `{ y = "daf", x = "speed_ratio", lines = "span" }`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// A column of scenarios.csv, or a per-span family (`daf`, `max_down`, `static_down`).
    pub y: String,
    /// The column on the horizontal axis (usually a sweep axis).
    pub x: String,
    /// `span` (one line per span of a family), another column (one line per value), or none.
    pub lines: Option<String>,
    /// Fixes other varying columns, e.g. `where = { mass_ratio = 0.4 }`.
    #[serde(rename = "where", default, skip_serializing_if = "Option::is_none")]
    pub filter: Option<std::collections::BTreeMap<String, f64>>,
}

const FAMILIES: [&str; 3] = ["daf", "max_down", "static_down"];

fn unit(col: &str) -> &'static str {
    match col {
        c if c.starts_with("max_down") || c.starts_with("static_down") => " (m, downward)",
        "speed" => " (m/s)",
        "car_mass" => " (kg)",
        "axle_spacing" => " (m)",
        "contact_stiffness" => " (N/m)",
        "min_contact_force" => " (N)",
        "loss_time" | "airborne_time" => " (s)",
        "max_car_accel" => " (m/s²)",
        _ => "",
    }
}

/// Checks a plot against the columns it will find.
pub fn validate(
    spec: &PlotSpec,
    columns: &[String],
    file: &str,
    key: &str,
) -> std::result::Result<(), InputError> {
    let has = |c: &str| columns.iter().any(|h| h == c);
    if !(has(&spec.y) || FAMILIES.contains(&spec.y.as_str()) && has(&format!("{}_1", spec.y))) {
        return Err(InputError::new(
            file,
            format!("{key}.y"),
            &spec.y,
            "a column of scenarios.csv or daf, max_down, static_down",
        ));
    }
    if !has(&spec.x) {
        return Err(InputError::new(
            file,
            format!("{key}.x"),
            &spec.x,
            "a column of scenarios.csv (e.g. speed_ratio)",
        ));
    }
    for (k, _) in spec.filter.iter().flatten() {
        if !has(k) {
            return Err(InputError::new(
                file,
                format!("{key}.where.{k}"),
                k,
                "a column of scenarios.csv",
            ));
        }
    }
    match spec.lines.as_deref() {
        None => Ok(()),
        Some("span") if FAMILIES.contains(&spec.y.as_str()) => Ok(()),
        Some(l) if has(l) && l != "span" => Ok(()),
        Some(l) => Err(InputError::new(
            file,
            format!("{key}.lines"),
            l,
            "\"span\" (with a per-span y) or a column of scenarios.csv",
        )),
    }
}

/// Draws `spec` from `dir/scenarios.csv` into `dir/plot-<y>-<x>.svg`; returns the path.
pub fn draw(dir: &Path, spec: &PlotSpec) -> Result<PathBuf> {
    let csv_path = dir.join("scenarios.csv");
    let err = |e: &dyn std::fmt::Display| Error::Run(format!("{}: {e}", csv_path.display()));
    let mut rdr = csv::Reader::from_path(&csv_path).map_err(|e| err(&e))?;
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| err(&e))?
        .iter()
        .map(String::from)
        .collect();
    validate(spec, &header, &csv_path.display().to_string(), "plot").map_err(Error::Input)?;
    let col = |name: &str| header.iter().position(|h| h == name);
    let rows: Vec<Vec<f64>> = rdr
        .records()
        .map(|r| r.map(|r| r.iter().map(|v| v.parse().unwrap_or(f64::NAN)).collect()))
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| err(&e))?;
    let xk = col(&spec.x).expect("validated");
    let fixed: Vec<(usize, f64)> = spec
        .filter
        .iter()
        .flatten()
        .map(|(k, v)| (col(k).expect("validated"), *v))
        .collect();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300);
    let rows: Vec<Vec<f64>> = rows
        .into_iter()
        .filter(|r| fixed.iter().all(|&(k, v)| close(r[k], v)))
        .collect();
    // Series: (label, column of y, optional (column, value) filter).
    let mut series: Vec<(String, usize, Option<(usize, f64)>)> = Vec::new();
    match spec.lines.as_deref() {
        Some("span") => {
            for j in 1.. {
                let Some(k) = col(&format!("{}_{j}", spec.y)) else {
                    break;
                };
                series.push((format!("span {j}"), k, None));
            }
        }
        Some(l) => {
            let lk = col(l).expect("validated");
            let yk =
                col(&spec.y).unwrap_or_else(|| col(&format!("{}_1", spec.y)).expect("validated"));
            let mut values: Vec<f64> = rows.iter().map(|r| r[lk]).collect();
            values.sort_by(f64::total_cmp);
            values.dedup();
            for v in values {
                series.push((format!("{l} = {v}"), yk, Some((lk, v))));
            }
        }
        None => {
            let yk =
                col(&spec.y).unwrap_or_else(|| col(&format!("{}_1", spec.y)).expect("validated"));
            series.push((header[yk].clone(), yk, None));
        }
    }
    let lines: Vec<(String, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(label, yk, filter)| {
            let mut pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| filter.is_none_or(|(k, v)| r[k] == v))
                .map(|r| (r[xk], r[*yk]))
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (label.clone(), pts)
        })
        .collect();
    // Two points at one x on one line: another axis varies and must be fixed.
    if lines
        .iter()
        .any(|(_, pts)| pts.windows(2).any(|w| w[0].0 == w[1].0))
    {
        return Err(Error::Input(InputError::new(
            csv_path.display().to_string(),
            "plot",
            format!("{} against {}", spec.y, spec.x),
            "one value of every other varying axis: fix it with where = { axis = value }",
        )));
    }
    let all = lines.iter().flat_map(|l| l.1.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in all {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if !x0.is_finite() {
        return Err(Error::Run(format!(
            "{}: no finite values for {} against {}",
            csv_path.display(),
            spec.y,
            spec.x
        )));
    }
    let pad = |a: f64, b: f64| {
        if b > a {
            0.05 * (b - a)
        } else {
            0.5 * a.abs().max(1e-12)
        }
    };
    let (py, px) = (pad(y0, y1), pad(x0, x1));
    let out = dir.join(format!("plot-{}-{}.svg", spec.y, spec.x));
    let root = SVGBackend::new(&out, (1000, 640)).into_drawing_area();
    let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{} against {}", spec.y, spec.x), ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))?;
        chart
            .configure_mesh()
            .x_desc(format!("{}{}", spec.x, unit(&spec.x)))
            .y_desc(format!("{}{}", spec.y, unit(&spec.y)))
            .label_style(("sans-serif", 15))
            .draw()?;
        for (i, (label, pts)) in lines.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| Error::Run(format!("{}: {e}", out.display())))?;
    drop(root);
    Ok(out)
}

/// Single-sided amplitude spectrum of a uniformly sampled signal: (frequencies in Hz,
/// amplitudes in the signal's unit). A sinusoid A sin(2πft) on a bin gives A at f.
pub fn amplitude_spectrum(signal: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    use rustfft::{FftPlanner, num_complex::Complex};
    let n = signal.len();
    if n == 0 {
        return (vec![], vec![]);
    }
    let mut buf: Vec<Complex<f64>> = signal.iter().map(|&v| Complex { re: v, im: 0.0 }).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let half = n / 2 + 1;
    let freqs = (0..half).map(|k| k as f64 / (n as f64 * dt)).collect();
    let amps = (0..half)
        .map(|k| {
            let a = buf[k].norm() / n as f64;
            // DC and (even n) Nyquist appear once; every other bin is folded from ±f.
            if k == 0 || (n % 2 == 0 && k == n / 2) {
                a
            } else {
                2.0 * a
            }
        })
        .collect();
    (freqs, amps)
}

/// Draws a time history (`column` against `time`) of a `history` CSV and its single-sided
/// amplitude spectrum: `<stem>-<column>.svg` and `<stem>-<column>-spectrum.svg`.
pub fn history_plots(
    history: &crate::history::History,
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
    let (f, a) = amplitude_spectrum(&y, dt);
    let name = stem
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = stem.parent().unwrap_or(Path::new("."));
    let unit = |c: &str| match c {
        c if c.starts_with("w_")
            || c.starts_with("rail_w")
            || c == "car_heave"
            || c.starts_with("x_") =>
        {
            " (m)"
        }
        c if c.starts_with("contact_force") => " (N, compression)",
        "car_pitch" => " (rad)",
        "car_heave_accel" => " (m/s²)",
        "car_pitch_accel" => " (rad/s²)",
        "structure_energy" => " (J)",
        _ => "",
    };
    let line =
        |path: &Path, pts: Vec<(f64, f64)>, title: String, xd: String, yd: String| -> Result<()> {
            let (x0, x1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |b, p| {
                (b.0.min(p.0), b.1.max(p.0))
            });
            let (y0, y1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |b, p| {
                (b.0.min(p.1), b.1.max(p.1))
            });
            let pad = if y1 > y0 {
                0.05 * (y1 - y0)
            } else {
                y0.abs().max(1e-12)
            };
            let root = SVGBackend::new(path, (1000, 500)).into_drawing_area();
            let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
                root.fill(&WHITE)?;
                let mut chart = ChartBuilder::on(&root)
                    .caption(title, ("sans-serif", 22))
                    .margin(15)
                    .x_label_area_size(45)
                    .y_label_area_size(80)
                    .build_cartesian_2d(x0..x1.max(x0 + 1e-12), (y0 - pad)..(y1 + pad))?;
                chart
                    .configure_mesh()
                    .x_desc(xd)
                    .y_desc(yd)
                    .label_style(("sans-serif", 15))
                    .draw()?;
                chart.draw_series(LineSeries::new(pts, BLUE.stroke_width(2)))?;
                root.present()?;
                Ok(())
            };
            draw().map_err(|e| Error::Run(format!("{}: {e}", path.display())))
        };
    let p1 = dir.join(format!("{name}-{column}.svg"));
    line(
        &p1,
        t.iter().copied().zip(y.iter().copied()).collect(),
        format!("{column} against time"),
        "time (s)".into(),
        format!("{column}{}", unit(column)),
    )?;
    let p2 = dir.join(format!("{name}-{column}-spectrum.svg"));
    // Up to 1.2 × the highest frequency whose amplitude exceeds 1e-3 of the peak (above DC).
    let peak = a.iter().skip(1).fold(0.0f64, |m, v| m.max(*v));
    let top = a
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, v)| **v > 1e-3 * peak)
        .map(|(k, _)| k)
        .max()
        .unwrap_or(1);
    let last = ((top as f64 * 1.2) as usize).clamp(1, f.len().saturating_sub(1).max(1));
    let pts: Vec<(f64, f64)> = f[1..=last.max(1)]
        .iter()
        .copied()
        .zip(a[1..=last.max(1)].iter().copied())
        .collect();
    line(
        &p2,
        pts,
        format!("single-sided amplitude spectrum of {column}"),
        "frequency (Hz)".into(),
        format!("amplitude{}", unit(column)),
    )?;
    Ok(vec![p1, p2])
}
