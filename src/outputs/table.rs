//! The scenario table: rows written as typed records, chunk files joined in id order into
//! `scenarios.csv`, written atomically.

use std::io::BufWriter;
use std::path::Path;

use super::manifest::{Manifest, chunk_path};
use super::summary::Health;
use crate::error::{Error, Result};
use crate::metrics::{ScenarioRow, Status};

/// Data in a file that is not what this run wrote there.
pub fn corrupt(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::io(
        path,
        std::io::Error::new(std::io::ErrorKind::InvalidData, what.to_string()),
    )
}

/// The rows as CSV text without a header (a chunk file's contents).
pub fn rows_csv(rows: &[ScenarioRow]) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(vec![]);
    for r in rows {
        w.serialize(r).map_err(|e| Error::Run(e.to_string()))?;
    }
    w.into_inner().map_err(|e| Error::Run(e.to_string()))
}

/// Streams every chunk of a run (in order) to `sink`, one record at a time, checking the
/// ids, and counts the health.
pub fn for_each_row(
    out: &Path,
    manifest: &Manifest,
    header: &[String],
    mut sink: impl FnMut(&csv::StringRecord) -> Result<()>,
) -> Result<Health> {
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .expect("contract column")
    };
    let (id_k, status_k, loss_k) = (col("id"), col("status"), col("loss_of_contact"));
    let mut health = Health::default();
    let mut expect = manifest.ids.start;
    for k in 0..manifest.chunks {
        let path = chunk_path(out, k);
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_path(&path)
            .map_err(|e| Error::io(&path, e))?;
        for rec in r.records() {
            let rec = rec.map_err(|e| Error::io(&path, e))?;
            let id: usize = rec[id_k].parse().map_err(|e| corrupt(&path, e))?;
            if id != expect {
                return Err(corrupt(
                    &path,
                    format!("id {id} where {expect} was expected"),
                ));
            }
            expect += 1;
            let status = Status::parse(&rec[status_k])
                .ok_or_else(|| corrupt(&path, format!("status `{}`", &rec[status_k])))?;
            health.add(id, status, &rec[loss_k] == "1");
            sink(&rec)?;
        }
    }
    if expect != manifest.ids.end {
        return Err(corrupt(
            out,
            format!("chunks end at id {expect}, not {}", manifest.ids.end),
        ));
    }
    Ok(health)
}

/// A CSV writer into a temporary file beside the table.
pub type TableWriter = csv::Writer<BufWriter<tempfile::NamedTempFile>>;

/// Writes `out/scenarios.csv` atomically: the header, then the rows `rows` writes (it
/// returns their health), fsync, rename.
pub fn write_table<'h>(
    out: &Path,
    header: impl IntoIterator<Item = &'h str>,
    rows: impl FnOnce(&mut TableWriter) -> Result<Health>,
) -> Result<Health> {
    let path = out.join("scenarios.csv");
    let tmp = super::atomic::temp_builder(".scenarios-", ".csv.tmp")
        .tempfile_in(out)
        .map_err(|e| Error::io(out, e))?;
    let tmp_path = tmp.path().to_path_buf();
    let mut w = csv::Writer::from_writer(BufWriter::new(tmp));
    w.write_record(header)
        .map_err(|e| Error::io(&tmp_path, e))?;
    let health = rows(&mut w)?;
    let tmp = w
        .into_inner()
        .map_err(|e| Error::io(&tmp_path, e.into_error()))?
        .into_inner()
        .map_err(|e| Error::io(&tmp_path, e.into_error()))?;
    tmp.as_file()
        .sync_all()
        .map_err(|e| Error::io(&tmp_path, e))?;
    tmp.persist(&path).map_err(|e| Error::io(&path, e.error))?;
    super::atomic::sync_dir(out);
    Ok(health)
}
