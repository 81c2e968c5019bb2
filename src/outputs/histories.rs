//! `run --histories`: each chunk's sampled time series as one Parquet file,
//! `histories/part-CCCCC.parquet`, in long form — one row per sample: `id`, the scenario's
//! inputs, `time`, then the chosen columns. Written atomically before the chunk counts as
//! done, so a resumed run keeps the parts it finished; the folder is one dataset
//! (`pandas.read_parquet(DIR)`, `polars.scan_parquet(DIR/*.parquet)`).

use std::path::Path;
use std::sync::Arc;

use arrow_array::builder::{Float64Builder, Int64Builder};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;

use crate::analysis::history::SampledHistory;
use crate::error::{Error, Result};
use crate::metrics::row::ScenarioRow;

/// The input columns beside each sample: scenarios.csv's numeric ones (not `train`),
/// null where the table's cell is empty.
fn input_columns() -> impl Iterator<Item = &'static str> {
    crate::config::schema::INPUT_COLUMNS
        .into_iter()
        .filter(|c| *c != "train")
}

/// Row `r`'s value of input column `name`.
fn input(r: &ScenarioRow, name: &str) -> Option<f64> {
    match name {
        "speed" => Some(r.speed),
        "speed_ratio" => Some(r.speed_ratio),
        "car_mass" => Some(r.car_mass),
        "mass_ratio" => Some(r.mass_ratio),
        "axle_spacing" => r.axle_spacing,
        "span_ratio" => r.span_ratio,
        "contact_stiffness" => r.contact_stiffness,
        "damping_ratio" => Some(r.damping_ratio),
        "lateral_offset" => r.lateral_offset,
        "irregularity_seed" => r.irregularity_seed.map(|s| s as f64),
        "damage_factor" => r.damage_factor,
        "modulus_factor" => r.modulus_factor,
        _ => None,
    }
}

/// Writes one chunk's part: `rows[j]` is the table row of `series[j]`'s scenario.
pub fn write_part(
    path: &Path,
    columns: &[String],
    rows: &[&ScenarioRow],
    series: &[SampledHistory],
) -> Result<()> {
    let err = |e: &dyn std::fmt::Display| Error::Run(format!("{}: {e}", path.display()));
    let mut fields = vec![Field::new("id", DataType::Int64, false)];
    fields.extend(input_columns().map(|c| Field::new(c, DataType::Float64, true)));
    fields.push(Field::new("time", DataType::Float64, false));
    fields.extend(
        columns
            .iter()
            .map(|c| Field::new(c, DataType::Float64, false)),
    );
    let schema = Arc::new(Schema::new(fields));
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let tmp = path.with_extension("parquet.tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| err(&e))?;
    let mut writer = ArrowWriter::try_new(file, schema.clone(), None).map_err(|e| err(&e))?;
    // One record batch per scenario: memory holds one chunk's series, not the dataset.
    for (row, s) in rows.iter().zip(series) {
        let n = s.time.len();
        let mut id = Int64Builder::with_capacity(n);
        id.append_slice(&vec![s.id as i64; n]);
        let mut arrays: Vec<ArrayRef> = vec![Arc::new(id.finish())];
        for v in input_columns().map(|c| input(row, c)) {
            let mut b = Float64Builder::with_capacity(n);
            match v {
                Some(x) => b.append_slice(&vec![x; n]),
                None => b.append_nulls(n),
            }
            arrays.push(Arc::new(b.finish()));
        }
        let mut t = Float64Builder::with_capacity(n);
        t.append_slice(&s.time);
        arrays.push(Arc::new(t.finish()));
        for c in &s.series {
            let mut b = Float64Builder::with_capacity(n);
            b.append_slice(c);
            arrays.push(Arc::new(b.finish()));
        }
        let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|e| err(&e))?;
        writer.write(&batch).map_err(|e| err(&e))?;
    }
    let file = writer.into_inner().map_err(|e| err(&e))?;
    file.sync_all().map_err(|e| err(&e))?;
    std::fs::rename(&tmp, path).map_err(|e| err(&e))
}
