//! Reports on a modal model: the `modes` table and JSON, mode-shape CSV and plot.

use std::path::Path;

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::modal_model::ModalModel;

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

    let svg_path = dir.join("modes.svg");
    let peak = shapes.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs())) * 1.1;
    let root = SVGBackend::new(&svg_path, (1000, 620)).into_drawing_area();
    let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Mass-normalised mode shapes", ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..m.length, -peak..peak)?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("φ (kg^-1/2)")
            .draw()?;
        for i in 0..m.modes() {
            let color = Palette99::pick(i).to_rgba();
            let label = format!("mode {} — {:.3} Hz", i + 1, m.omega[i] / TWO_PI);
            chart
                .draw_series(LineSeries::new(
                    xs.iter().zip(&shapes).map(|(x, p)| (*x, p[i])),
                    color.stroke_width(2),
                ))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        for &s in &m.supports {
            chart.draw_series(std::iter::once(Circle::new((s, 0.0), 4, BLACK.filled())))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| io(&svg_path, &e))
}
