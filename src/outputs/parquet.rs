//! `--format parquet`: the scenario table as Apache Parquet (arrow + parquet crates), the
//! columns of docs/outputs.md with their names; readable by pandas and polars. Integer columns are
//! Int64, `status` and `train` are strings, every other column Float64; empty CSV cells are nulls.

use std::path::Path;
use std::sync::Arc;

use arrow_array::builder::{Float64Builder, Int64Builder, StringBuilder};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;

use crate::error::{Error, Result};
use crate::outputs::summary::Health;

const INTEGER: [&str; 6] = [
    "id",
    "loss_of_contact",
    "max_iterations",
    "unconverged_steps",
    "loss_contact",
    "irregularity_seed",
];
const ROWS_PER_GROUP: usize = 65_536;

enum Column {
    Int(Int64Builder),
    Float(Float64Builder),
    Text(StringBuilder),
}

fn kind(name: &str) -> DataType {
    if name == "status" || name == "train" {
        DataType::Utf8
    } else if INTEGER.contains(&name) {
        DataType::Int64
    } else {
        DataType::Float64
    }
}

/// Writes `path` from the rows `feed` passes to its sink (CSV records in header order).
pub fn write(
    path: &Path,
    header: &[String],
    feed: impl FnOnce(&mut dyn FnMut(&csv::StringRecord) -> Result<()>) -> Result<Health>,
) -> Result<Health> {
    let err = |e: &dyn std::fmt::Display| Error::Run(format!("{}: {e}", path.display()));
    let schema = Arc::new(Schema::new(
        header
            .iter()
            .map(|h| Field::new(h, kind(h), h != "id" && h != "status"))
            .collect::<Vec<_>>(),
    ));
    let tmp = path.with_extension("parquet.tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| err(&e))?;
    let mut writer = ArrowWriter::try_new(file, schema.clone(), None).map_err(|e| err(&e))?;
    let fresh = || -> Vec<Column> {
        header
            .iter()
            .map(|h| match kind(h) {
                DataType::Utf8 => Column::Text(StringBuilder::new()),
                DataType::Int64 => Column::Int(Int64Builder::new()),
                _ => Column::Float(Float64Builder::new()),
            })
            .collect()
    };
    let mut columns = fresh();
    let mut rows = 0usize;
    let flush =
        |columns: &mut Vec<Column>, writer: &mut ArrowWriter<std::fs::File>| -> Result<()> {
            let arrays: Vec<ArrayRef> = columns
                .iter_mut()
                .map(|c| -> ArrayRef {
                    match c {
                        Column::Int(b) => Arc::new(b.finish()),
                        Column::Float(b) => Arc::new(b.finish()),
                        Column::Text(b) => Arc::new(b.finish()),
                    }
                })
                .collect();
            let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|e| err(&e))?;
            writer.write(&batch).map_err(|e| err(&e))
        };
    let health = feed(&mut |rec: &csv::StringRecord| {
        for (c, v) in columns.iter_mut().zip(rec.iter()) {
            match c {
                Column::Text(b) => b.append_value(v),
                Column::Int(b) if v.is_empty() => b.append_null(),
                Column::Int(b) => b.append_value(v.parse().map_err(|e| err(&e))?),
                Column::Float(b) if v.is_empty() => b.append_null(),
                Column::Float(b) => b.append_value(v.parse().map_err(|e| err(&e))?),
            }
        }
        rows += 1;
        if rows.is_multiple_of(ROWS_PER_GROUP) {
            flush(&mut columns, &mut writer)?;
        }
        Ok(())
    })?;
    if !rows.is_multiple_of(ROWS_PER_GROUP) || rows == 0 {
        flush(&mut columns, &mut writer)?;
    }
    let file = writer.into_inner().map_err(|e| err(&e))?;
    file.sync_all().map_err(|e| err(&e))?;
    std::fs::rename(&tmp, path).map_err(|e| err(&e))?;
    Ok(health)
}
