//! Reports on a modal model: the `modes` table and JSON, mode-shape CSV and plot.

use std::path::Path;

use plotters::prelude::*;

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

/// Writes `modes.csv` (x and every mode's shape along rail line 0, 400 intervals) and
/// `modes.svg` (the same, plotted) into `dir`.
pub fn write_mode_shapes(m: &ModalModel, dir: &Path) -> Result<()> {
    let io = |p: &Path, e: &dyn std::fmt::Display| Error::Run(format!("{}: {e}", p.display()));
    std::fs::create_dir_all(dir).map_err(|e| io(dir, &e))?;
    let samples = 401;
    let xs: Vec<f64> = (0..samples)
        .map(|k| m.length * k as f64 / (samples - 1) as f64)
        .collect();
    let shapes: Vec<Vec<f64>> = xs.iter().map(|&x| m.shapes_at(x, 0)).collect();
    let csv_path = dir.join("modes.csv");
    let mut w = csv::Writer::from_path(&csv_path).map_err(|e| io(&csv_path, &e))?;
    let mut header = vec!["x".to_string()];
    header.extend((1..=m.modes()).map(|i| format!("mode_{i}")));
    w.write_record(&header).map_err(|e| io(&csv_path, &e))?;
    for (x, phi) in xs.iter().zip(&shapes) {
        let mut row = vec![format!("{x}")];
        row.extend(phi.iter().map(|v| format!("{v}")));
        w.write_record(&row).map_err(|e| io(&csv_path, &e))?;
    }
    w.flush().map_err(|e| io(&csv_path, &e))?;

    // One panel per mode (small multiples read better in a report than one crowded chart).
    let svg_path = dir.join("modes.svg");
    let cols = 2usize;
    let rows = m.modes().div_ceil(cols);
    let root = SVGBackend::new(&svg_path, (1100, 60 + 230 * rows as u32)).into_drawing_area();
    let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let root = root.titled("Mass-normalised mode shapes φ_i(x)", ("sans-serif", 26))?;
        let panels = root.split_evenly((rows, cols));
        for (i, panel) in panels.iter().enumerate().take(m.modes()) {
            let peak = shapes
                .iter()
                .map(|p| p[i].abs())
                .fold(0.0, f64::max)
                .max(1e-300)
                * 1.15;
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "mode {} — {:.3} Hz ({})",
                        i + 1,
                        m.omega[i] / TWO_PI,
                        m.kinds[i]
                    ),
                    ("sans-serif", 18),
                )
                .margin(8)
                .x_label_area_size(32)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..m.length, -peak..peak)?;
            chart
                .configure_mesh()
                .x_desc("x (m)")
                .y_desc("φ (kg^-1/2)")
                .x_labels(8)
                .y_labels(5)
                .y_label_formatter(&|v| {
                    format!("{:.2}", if v.abs() < 1e-9 * peak { 0.0 } else { *v })
                })
                .draw()?;
            let color = Palette99::pick(i).to_rgba();
            chart.draw_series(LineSeries::new(
                xs.iter().zip(&shapes).map(|(x, p)| (*x, p[i])),
                color.stroke_width(2),
            ))?;
            chart.draw_series(
                m.supports
                    .iter()
                    .map(|&s| TriangleMarker::new((s, -0.0), 7, BLACK.filled())),
            )?;
        }
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| io(&svg_path, &e))
}
