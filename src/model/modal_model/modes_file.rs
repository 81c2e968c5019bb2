//! Structure model 4: imported modes, as a plain CSV file.
//!
//! The format (one header row, then rows keyed by their first column):
//!
//! ```text
//! quantity,rail,x,mode_1,mode_2,…,mode_n
//! frequency_hz,,,f_1,…,f_n              natural frequencies (Hz), ascending: required, once
//! generalized_mass,,,m_1,…,m_n          φᵀMφ of the given shapes (kg): optional, once; absent
//!                                        means the shapes are already mass-normalised
//! total_mass,,M                          structure mass (kg) in the x column: required, once
//! support,,x_s                           a support / span boundary (m) in the x column: at
//!                                        least two, ascending; the first and last bound the structure
//! rail_line,r,y_r                        lateral position of rail line r (m) in the x column:
//!                                        optional (default: one line, y = 0)
//! shape,r,x,φ_1(x),…,φ_n(x)              mode-shape values along rail line r at station x
//! slope,r,x,φ′_1(x),…,φ′_n(x)            optional dφ/dx at the same stations (all of a line's)
//! ```
//!
//! Stations of each rail line must increase strictly and cover the supports. Between
//! stations the shapes are cubic Hermite with the given slopes, or, without slopes, the
//! natural cubic spline through the values. `vbisweep modes --export` writes this format
//! with slopes, so exported FE modes are read back exactly.

use std::path::Path;

use super::hermite::spline_slopes;
use super::{HermiteShapes, ModalModel, ModeShapes};
use crate::error::InputError;

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

fn err(
    file: &str,
    row: usize,
    col: &str,
    value: impl std::fmt::Display,
    expected: &str,
) -> InputError {
    InputError::new(file, format!("row {row}, column {col}"), value, expected)
}

/// Parses modes-file text.
/// `modes` keeps the first that many (None: all the file holds).
pub fn parse(text: &str, file: &str, modes: Option<usize>) -> Result<ModalModel, InputError> {
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| {
            err(
                file,
                1,
                "(header)",
                e,
                "a CSV header quantity,rail,x,mode_1,…",
            )
        })?
        .iter()
        .map(String::from)
        .collect();
    if header.len() < 4 || header[0] != "quantity" || header[1] != "rail" || header[2] != "x" {
        return Err(err(
            file,
            1,
            "(header)",
            header.join(","),
            "the header quantity,rail,x,mode_1,…,mode_n",
        ));
    }
    let n_file = header.len() - 3;
    for (k, h) in header[3..].iter().enumerate() {
        if *h != format!("mode_{}", k + 1) {
            return Err(err(
                file,
                1,
                &format!("{}", k + 4),
                h,
                &format!("mode_{}", k + 1),
            ));
        }
    }
    let modes = modes.unwrap_or(n_file);
    if modes == 0 || modes > n_file {
        return Err(InputError::new(
            file,
            "structure.modes",
            modes,
            format!("1 to {n_file} (the modes in the file)"),
        ));
    }
    let mut freq: Option<Vec<f64>> = None;
    let mut gen_mass: Option<Vec<f64>> = None;
    let mut total_mass: Option<f64> = None;
    let mut supports: Vec<f64> = Vec::new();
    let mut rail_y: Vec<(usize, f64)> = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    // Per rail: (x, values) and (x, slopes).
    let mut shape: Vec<Vec<(f64, Vec<f64>)>> = Vec::new();
    let mut slope: Vec<Vec<(f64, Vec<f64>)>> = Vec::new();

    for (k, rec) in rdr.records().enumerate() {
        let row = k + 2;
        let rec = rec.map_err(|e| err(file, row, "(row)", e, "a CSV row"))?;
        let field = |c: usize| rec.get(c).unwrap_or("");
        let number = |c: usize| -> Result<f64, InputError> {
            let s = field(c);
            let v: f64 = s.parse().map_err(|_| {
                err(
                    file,
                    row,
                    &header[c.min(header.len() - 1)],
                    format!("\"{s}\""),
                    "a number",
                )
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(
                    file,
                    row,
                    &header[c.min(header.len() - 1)],
                    s,
                    "a finite number",
                ))
            }
        };
        let mode_values = || -> Result<Vec<f64>, InputError> {
            if rec.len() != header.len() {
                return Err(err(
                    file,
                    row,
                    "(row)",
                    format!("{} fields", rec.len()),
                    &format!("{} fields, one per column", header.len()),
                ));
            }
            (3..header.len()).map(number).collect()
        };
        // Rail lines by label (any text: 0, 1 or left, right); numbered at the end.
        let mut rail = || -> Result<usize, InputError> {
            let label = field(1).trim();
            if label.is_empty() {
                return Err(err(
                    file,
                    row,
                    "rail",
                    "\"\"",
                    "a rail-line label (e.g. 0, 1)",
                ));
            }
            Ok(match labels.iter().position(|l| l == label) {
                Some(k) => k,
                None => {
                    labels.push(label.to_string());
                    labels.len() - 1
                }
            })
        };
        match field(0) {
            "frequency_hz" => {
                if freq.is_some() {
                    return Err(err(
                        file,
                        row,
                        "quantity",
                        "frequency_hz",
                        "one frequency_hz row",
                    ));
                }
                let f = mode_values()?;
                for (i, w) in f.windows(2).enumerate() {
                    if w[1] < w[0] {
                        return Err(err(
                            file,
                            row,
                            &header[i + 4],
                            w[1],
                            "frequencies in ascending order",
                        ));
                    }
                }
                if let Some(i) = f.iter().position(|&v| v <= 0.0) {
                    return Err(err(file, row, &header[i + 3], f[i], "a positive frequency"));
                }
                freq = Some(f);
            }
            "generalized_mass" => {
                let m = mode_values()?;
                if let Some(i) = m.iter().position(|&v| v <= 0.0) {
                    return Err(err(
                        file,
                        row,
                        &header[i + 3],
                        m[i],
                        "a positive generalized mass",
                    ));
                }
                gen_mass = Some(m);
            }
            "total_mass" => {
                let m = number(2)?;
                if m <= 0.0 {
                    return Err(err(file, row, "x", m, "a positive total mass (kg)"));
                }
                total_mass = Some(m);
            }
            "support" => {
                let x = number(2)?;
                if let Some(&last) = supports.last()
                    && x <= last
                {
                    return Err(err(
                        file,
                        row,
                        "x",
                        x,
                        "support positions in increasing order",
                    ));
                }
                supports.push(x);
            }
            "rail_line" => rail_y.push((rail()?, number(2)?)),
            q @ ("shape" | "slope") => {
                let r = rail()?;
                let x = number(2)?;
                let v = mode_values()?;
                let lines = if q == "shape" { &mut shape } else { &mut slope };
                if lines.len() <= r {
                    lines.resize(r + 1, Vec::new());
                }
                if let Some((last, _)) = lines[r].last()
                    && x <= *last
                {
                    return Err(err(
                        file,
                        row,
                        "x",
                        x,
                        &format!("stations of rail line {} in increasing order", labels[r]),
                    ));
                }
                lines[r].push((x, v));
            }
            other => {
                return Err(err(
                    file,
                    row,
                    "quantity",
                    format!("\"{other}\""),
                    "one of frequency_hz, generalized_mass, total_mass, support, rail_line, shape, slope",
                ));
            }
        }
    }
    let freq = freq
        .ok_or_else(|| InputError::new(file, "frequency_hz", "(missing)", "a frequency_hz row"))?;
    let total_mass = total_mass
        .ok_or_else(|| InputError::new(file, "total_mass", "(missing)", "a total_mass row"))?;
    if supports.len() < 2 {
        return Err(InputError::new(
            file,
            "support",
            format!("{} rows", supports.len()),
            "at least two support rows",
        ));
    }
    // Rail lines in ascending order of their labels when all are numbers (0, 1 or 1, 2),
    // else in order of first appearance: line 0 is the first.
    let numeric: Option<Vec<f64>> = labels.iter().map(|l| l.parse().ok()).collect();
    let mut order: Vec<usize> = (0..labels.len()).collect();
    if let Some(n) = &numeric {
        order.sort_by(|&a, &b| n[a].total_cmp(&n[b]));
    }
    let line_of = |label: usize| order.iter().position(|&o| o == label).unwrap_or(label);
    let reorder = |v: Vec<Vec<(f64, Vec<f64>)>>| -> Vec<Vec<(f64, Vec<f64>)>> {
        let mut out = vec![Vec::new(); labels.len()];
        for (label, rows) in v.into_iter().enumerate() {
            out[line_of(label)] = rows;
        }
        out
    };
    let (shape, slope) = (reorder(shape), reorder(slope));
    let rail_y: Vec<(usize, f64)> = rail_y.into_iter().map(|(l, y)| (line_of(l), y)).collect();
    if shape.iter().all(|s| s.is_empty()) {
        return Err(InputError::new(
            file,
            "shape",
            "(missing)",
            "shape rows along at least one rail line",
        ));
    }
    let lines = shape.len();
    let (x0, x1) = (supports[0], supports[supports.len() - 1]);
    let mut hx = Vec::new();
    let mut hv = Vec::new();
    let mut hs = Vec::new();
    for r in 0..lines {
        let st = &shape[r];
        if st.len() < 2 {
            return Err(InputError::new(
                file,
                format!("shape (rail {})", labels[order[r]]),
                format!("{} stations", st.len()),
                "at least two stations per rail line",
            ));
        }
        let eps = 1e-9 * (x1 - x0);
        if st[0].0 > x0 + eps || st[st.len() - 1].0 < x1 - eps {
            return Err(InputError::new(
                file,
                format!("shape (rail {r})"),
                format!("stations {} … {}", st[0].0, st[st.len() - 1].0),
                format!("stations covering the supports {x0} … {x1}"),
            ));
        }
        let xs: Vec<f64> = st.iter().map(|s| s.0).collect();
        let scale: Vec<f64> = (0..modes)
            .map(|i| gen_mass.as_ref().map_or(1.0, |m| 1.0 / m[i].sqrt()))
            .collect();
        let mut value = vec![0.0; xs.len() * modes];
        let mut slopes = vec![0.0; xs.len() * modes];
        let given = slope.get(r).filter(|s| !s.is_empty());
        if let Some(sl) = given {
            let sx: Vec<f64> = sl.iter().map(|s| s.0).collect();
            if sx != xs {
                return Err(InputError::new(
                    file,
                    format!("slope (rail {r})"),
                    format!("{} stations", sx.len()),
                    "slope rows at exactly the stations of the shape rows",
                ));
            }
        }
        for i in 0..modes {
            let ys: Vec<f64> = st.iter().map(|s| s.1[i] * scale[i]).collect();
            let ds: Vec<f64> = match given {
                Some(sl) => sl.iter().map(|s| s.1[i] * scale[i]).collect(),
                None => spline_slopes(&xs, &ys),
            };
            for n in 0..xs.len() {
                value[n * modes + i] = ys[n];
                slopes[n * modes + i] = ds[n];
            }
        }
        hx.push(xs);
        hv.push(value);
        hs.push(slopes);
    }
    let mut rails = vec![0.0; lines];
    for (r, y) in rail_y {
        if r >= lines {
            return Err(InputError::new(
                file,
                "rail_line",
                r,
                format!("a rail line with shape rows (0 to {})", lines - 1),
            ));
        }
        rails[r] = y;
    }
    // Two or more lines at the same stations tell bending from torsion; one cannot.
    let kinds = if hx.len() >= 2 && hx.iter().all(|xs| *xs == hx[0]) {
        (0..modes)
            .map(|i| super::line_kind(&hv, i, modes))
            .collect()
    } else {
        vec!["imported"; modes]
    };
    Ok(ModalModel {
        omega: freq[..modes].iter().map(|f| TWO_PI * f).collect(),
        length: x1 - x0,
        supports: supports.iter().map(|s| s - x0).collect(),
        rails,
        total_mass,
        kinds,
        shapes: ModeShapes::Hermite(HermiteShapes::new(
            modes,
            hx.into_iter()
                .map(|xs| xs.iter().map(|x| x - x0).collect())
                .collect(),
            hv,
            hs,
        )),
        bending: None,
    })
}

/// Writes a modal model in the modes-file format, with slopes. Hermite shapes are written
/// at their nodes (exact); analytic shapes at `stations` equally spaced stations per line.
pub fn write(model: &ModalModel, path: &Path, stations: usize) -> std::io::Result<()> {
    let n = model.modes();
    let mut w = csv::WriterBuilder::new().flexible(true).from_path(path)?;
    let mut header = vec!["quantity".to_string(), "rail".into(), "x".into()];
    header.extend((1..=n).map(|i| format!("mode_{i}")));
    w.write_record(&header)?;
    let num = |v: f64| format!("{v}");
    let mut row = vec!["frequency_hz".to_string(), String::new(), String::new()];
    row.extend(model.omega.iter().map(|o| num(o / TWO_PI)));
    w.write_record(&row)?;
    w.write_record(["total_mass", "", &num(model.total_mass)])?;
    for s in &model.supports {
        w.write_record(["support", "", &num(*s)])?;
    }
    for (r, y) in model.rails.iter().enumerate() {
        w.write_record(["rail_line", &r.to_string(), &num(*y)])?;
    }
    for r in 0..model.rails.len() {
        let xs: Vec<f64> = match &model.shapes {
            ModeShapes::Hermite(h) => h.x[r].clone(),
            ModeShapes::Sine(_) => (0..stations)
                .map(|k| model.length * k as f64 / (stations - 1) as f64)
                .collect(),
        };
        let table: Vec<(Vec<f64>, Vec<f64>)> = xs
            .iter()
            .map(|&x| model.shapes_and_slopes_at(x, r))
            .collect();
        for (q, pick) in [("shape", 0), ("slope", 1)] {
            for (x, (v, d)) in xs.iter().zip(&table) {
                let mut row = vec![q.to_string(), r.to_string(), num(*x)];
                row.extend((if pick == 0 { v } else { d }).iter().map(|v| num(*v)));
                w.write_record(&row)?;
            }
        }
    }
    w.flush()
}
