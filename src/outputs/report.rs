//! Reports on a modal model: the `modes` table and JSON, mode-shape CSV and plot.

use std::path::Path;

use super::plot::figure::{self, Chart, Line, Panels};

use crate::error::{Error, Result};
use crate::model::modal_model::ModalModel;

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

/// `{"total_mass": …, "modes": [{"mode": 1, "frequency_hz": …, "kind": "bending"}, …]}`
pub fn modes_json(m: &ModalModel) -> serde_json::Value {
    let modes: Vec<_> = m
        .omega
        .iter()
        .zip(&m.kinds)
        .enumerate()
        .map(
            |(i, (w, k))| serde_json::json!({"mode": i + 1, "frequency_hz": w / TWO_PI, "kind": k}),
        )
        .collect();
    serde_json::json!({"total_mass": m.total_mass, "modes": modes})
}

/// The plain-text table of `vbisweep modes`.
pub fn modes_table(m: &ModalModel) -> String {
    let mut s = format!(
        "total mass: {} kg\n{:>4}  {:>14}  kind\n",
        m.total_mass, "mode", "frequency (Hz)"
    );
    for (i, (w, k)) in m.omega.iter().zip(&m.kinds).enumerate() {
        s += &format!("{:>4}  {:>14.6}  {k}\n", i + 1, w / TWO_PI);
    }
    s
}

/// Writes `modes.csv` (x and every mode's shape along every rail line, 400 intervals)
/// and `modes.svg` and `modes.png` (the same, plotted) into `dir`. With one rail line the
/// columns are `mode_i`; with several, `mode_i_rail_r` (r from 1, the lines in the
/// modal model's order).
pub fn write_mode_shapes(m: &ModalModel, dir: &Path) -> Result<()> {
    let io =
        |p: &Path, e: &dyn std::fmt::Display| Error::io(p, std::io::Error::other(e.to_string()));
    std::fs::create_dir_all(dir).map_err(|e| io(dir, &e))?;
    let samples = 401;
    let xs: Vec<f64> = (0..samples)
        .map(|k| m.length * k as f64 / (samples - 1) as f64)
        .collect();
    let lines = m.rails.len();
    // shapes[r][k] = all modes at xs[k] on rail line r.
    let shapes: Vec<Vec<Vec<f64>>> = (0..lines)
        .map(|r| xs.iter().map(|&x| m.shapes_at(x, r)).collect())
        .collect();
    let csv_path = dir.join("modes.csv");
    let mut w = csv::Writer::from_path(&csv_path).map_err(|e| io(&csv_path, &e))?;
    let mut header = vec!["x".to_string()];
    for i in 1..=m.modes() {
        if lines == 1 {
            header.push(format!("mode_{i}"));
        } else {
            header.extend((1..=lines).map(|r| format!("mode_{i}_rail_{r}")));
        }
    }
    w.write_record(&header).map_err(|e| io(&csv_path, &e))?;
    for (k, x) in xs.iter().enumerate() {
        let mut row = vec![format!("{x}")];
        for i in 0..m.modes() {
            row.extend(shapes.iter().map(|s| format!("{}", s[k][i])));
        }
        w.write_record(&row).map_err(|e| io(&csv_path, &e))?;
    }
    w.flush().map_err(|e| io(&csv_path, &e))?;

    // One panel per mode (small multiples read better in a report than one crowded chart).
    let charts = (0..m.modes())
        .map(|i| Chart {
            title: format!(
                "mode {} — {:.3} Hz ({})",
                i + 1,
                m.omega[i] / TWO_PI,
                m.kinds[i]
            ),
            x_desc: "x (m)".into(),
            y_desc: format!("φ{} (kg^-1/2)", i + 1),
            lines: (0..lines)
                .map(|r| {
                    let label = if lines == 1 {
                        format!("mode {}", i + 1)
                    } else {
                        format!("rail line {} (y = {} mm)", r + 1, 1e3 * m.rails[r])
                    };
                    Line::curve(
                        label,
                        xs.iter().zip(&shapes[r]).map(|(x, p)| (*x, p[i])).collect(),
                    )
                })
                .chain([Line {
                    label: "supports".into(),
                    points: m.supports.iter().map(|&x| (x, 0.0)).collect(),
                    markers: true,
                    joined: false,
                    ..Default::default()
                }])
                .collect(),
            no_legend: lines == 1 || i > 0,
            ..Default::default()
        })
        .collect();
    let panels = Panels {
        title: if lines == 1 {
            "Mass-normalised mode shapes φ_i(x) (supports marked)".into()
        } else {
            "Mass-normalised mode shapes φ_i(x) along each rail line (supports marked)".into()
        },
        columns: 2,
        charts,
    };
    figure::save(&panels, &dir.join("modes"))?;
    Ok(())
}
