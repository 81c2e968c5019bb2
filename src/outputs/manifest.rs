//! `manifest.json`: what a streaming run is (sweep fingerprint, version, backend, shard,
//! format, chunking) and which chunks are done; the resume and merge checks read it.
//!
//! A chunk done mid-run is recorded by appending one line to `journal.jsonl` beside the
//! manifest (constant work per chunk: rewriting the manifest's growing list each time
//! would make a run of C chunks write O(C²) bytes). [`read_manifest`] gives the manifest
//! with the journal's records folded in; the manifest is rewritten whole only at the
//! run's start, when a resume drops damaged chunks, and at its end (then the journal goes).

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::atomic::write_atomic;
use crate::backend::BackendInfo;
use crate::config::Sweep;
use crate::error::{Error, InputError, Result};

/// Output format of the scenario table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    Csv,
    /// Apache Parquet (needs the `parquet` cargo feature).
    Parquet,
}

/// Shard `index` of `count` (`--shard I/N`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Shard, String> {
        let bad = || format!("`{s}`: expected I/N with 0 ≤ I < N, e.g. 0/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// One completed chunk, as the manifest records it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChunkRecord {
    pub chunk: usize,
    pub rows: usize,
    pub scenario_steps: u64,
    pub seconds: f64,
    /// GPU: scenario-steps executed in lockstep, and batches (useful steps: `scenario_steps`).
    pub gpu: crate::backend::BatchStats,
    /// SHA-256 of the chunk file as written: a resume recomputes a chunk whose file no
    /// longer matches (truncated, bit-flipped, missing).
    #[serde(default)]
    pub sha256: String,
}

/// The hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Whether chunk `c`'s file in `dir` still holds what was written.
pub fn chunk_intact(dir: &Path, c: &ChunkRecord) -> bool {
    std::fs::read(chunk_path(dir, c.chunk))
        .is_ok_and(|b| !c.sha256.is_empty() && sha256_hex(&b) == c.sha256)
}

/// `manifest.json`: what the run is, and which chunks are done.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    pub vbisweep_version: String,
    pub sweep_file: String,
    /// SHA-256 of every file the sweep read (the sweep file, model and modes files, as they
    /// were read) and of the modal model and axes it builds.
    pub sweep_hash: String,
    pub backend: String,
    pub adapter: Option<String>,
    pub precision: String,
    pub threads: usize,
    pub format: Format,
    pub shard: Option<Shard>,
    /// The ids this output covers (all of the sweep, or the shard's range).
    pub ids: Range<usize>,
    pub chunk_size: usize,
    pub chunks: usize,
    pub completed: Vec<ChunkRecord>,
    pub complete: bool,
    /// `run --histories`: what each chunk's part holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub histories: Option<crate::analysis::history::HistorySpec>,
}

/// The fingerprint of what a sweep computes: the hashes of the files it read, and the
/// modal model and axes it built from them.
pub fn sweep_hash(sweep: &Sweep) -> String {
    let mut h = Sha256::new();
    for f in &sweep.inputs {
        h.update(f.path.display().to_string().as_bytes());
        h.update(f.sha256);
    }
    let m = &sweep.modal_model;
    let scalars = [m.total_mass, m.length, sweep.critical_speed];
    let numbers = m
        .omega
        .iter()
        .chain(&m.supports)
        .chain(&m.rails)
        .chain(scalars.iter());
    for v in numbers {
        h.update(v.to_bits().to_le_bytes());
    }
    // The axes by their definition (a range of any length hashes in constant time).
    for a in &sweep.axes {
        h.update(a.name.as_str().as_bytes());
        h.update(format!("{:?}", a.values).as_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The file of chunk `k` in the run directory `dir`.
pub fn chunk_path(dir: &Path, k: usize) -> PathBuf {
    dir.join("chunks").join(format!("chunk-{k:08}.csv"))
}

/// The journal of chunks completed since the manifest was last written.
pub fn journal_path(dir: &Path) -> PathBuf {
    dir.join("journal.jsonl")
}

/// Writes `dir/manifest.json` atomically, with every record it holds; the journal's
/// records are then in the manifest, so the journal is removed.
pub fn write_manifest(dir: &Path, m: &Manifest) -> Result<()> {
    let text = serde_json::to_string_pretty(m).map_err(|e| Error::Run(e.to_string()))?;
    write_atomic(&dir.join("manifest.json"), (text + "\n").as_bytes())?;
    match std::fs::remove_file(journal_path(dir)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(&journal_path(dir), e)),
        _ => Ok(()),
    }
}

/// Records one completed chunk: a line appended to the journal and synced to disk before
/// the chunk counts as done.
pub fn append_journal(dir: &Path, record: &ChunkRecord) -> Result<()> {
    use std::io::Write;
    let path = journal_path(dir);
    let line = serde_json::to_string(record).map_err(|e| Error::Run(e.to_string()))? + "\n";
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|e| Error::io(&path, e))?;
    f.write_all(line.as_bytes())
        .and_then(|_| f.sync_data())
        .map_err(|e| Error::io(&path, e))
}

/// Reads a run's manifest, with the journal's records folded into `completed` (a later
/// record of a chunk replaces an earlier one; a torn last line, from a run killed while
/// appending it, is ignored: that chunk is redone).
pub fn read_manifest(dir: &Path) -> Result<Manifest> {
    let path = dir.join("manifest.json");
    let text = crate::error::read_input(&path, "run manifest (manifest.json)")?;
    let mut m: Manifest = serde_json::from_str(&text).map_err(|e| Error::Parse {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    let journal = journal_path(dir);
    let lines = match std::fs::read_to_string(&journal) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(m),
        Err(e) => return Err(Error::io(&journal, e)),
    };
    let mut by_chunk: std::collections::BTreeMap<usize, ChunkRecord> =
        m.completed.drain(..).map(|c| (c.chunk, c)).collect();
    let count = lines.lines().count();
    for (i, line) in lines.lines().enumerate() {
        match serde_json::from_str::<ChunkRecord>(line) {
            Ok(c) => {
                by_chunk.insert(c.chunk, c);
            }
            // Only the last line can be torn; anything else is a damaged journal.
            Err(_) if i + 1 == count && !lines.ends_with('\n') => {}
            Err(e) => {
                return Err(Error::Parse {
                    file: format!("{}, line {}", journal.display(), i + 1),
                    message: e.to_string(),
                });
            }
        }
    }
    m.completed = by_chunk.into_values().collect();
    Ok(m)
}

/// A refusal to resume or merge, naming the manifest key.
pub fn refuse(
    dir: &Path,
    key: &str,
    found: impl std::fmt::Display,
    expected: impl Into<String>,
) -> Error {
    Error::Input(InputError::new(
        dir.join("manifest.json").display().to_string(),
        key,
        found,
        expected,
    ))
}

impl Manifest {
    /// The backend the run used, with its lockstep efficiency over the completed chunks.
    pub fn backend_info(&self) -> BackendInfo {
        let manifest = self;
        let steps: u64 = manifest.completed.iter().map(|c| c.scenario_steps).sum();
        let stats: Vec<crate::backend::BatchStats> =
            manifest.completed.iter().map(|c| c.gpu).collect();
        BackendInfo {
            backend: if manifest.backend == "gpu" {
                "gpu"
            } else {
                "cpu"
            },
            adapter: manifest.adapter.clone(),
            precision: if manifest.precision == "f32" {
                "f32"
            } else {
                "f64"
            },
            lockstep_efficiency: None,
            batches: None,
        }
        .with(&stats, steps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(chunk: usize, rows: usize) -> ChunkRecord {
        ChunkRecord {
            chunk,
            rows,
            scenario_steps: 10,
            seconds: 0.5,
            gpu: Default::default(),
            sha256: "ab".into(),
        }
    }

    fn manifest(completed: Vec<ChunkRecord>) -> Manifest {
        Manifest {
            vbisweep_version: "0".into(),
            sweep_file: "s.toml".into(),
            sweep_hash: "h".into(),
            backend: "cpu".into(),
            adapter: None,
            precision: "f64".into(),
            threads: 1,
            format: Format::Csv,
            shard: None,
            ids: 0..40,
            chunk_size: 4,
            chunks: 10,
            completed,
            complete: false,
            histories: None,
        }
    }

    #[test]
    fn the_journal_folds_into_the_manifest_and_a_torn_last_line_is_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        write_manifest(d, &manifest(vec![record(0, 4)])).unwrap();
        let size = std::fs::metadata(d.join("manifest.json")).unwrap().len();
        for k in [2, 1, 2] {
            append_journal(d, &record(k, k)).unwrap();
        }
        // The manifest itself does not grow with the chunks done.
        assert_eq!(
            std::fs::metadata(d.join("manifest.json")).unwrap().len(),
            size
        );
        // A run killed while appending leaves a line without its end: that chunk is undone.
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(journal_path(d))
            .unwrap();
        f.write_all(b"{\"chunk\": 7, \"rows\"").unwrap();
        let m = read_manifest(d).unwrap();
        let got: Vec<(usize, usize)> = m.completed.iter().map(|c| (c.chunk, c.rows)).collect();
        assert_eq!(got, [(0, 4), (1, 1), (2, 2)]);
        // Writing the manifest whole takes the journal's records in and removes it.
        write_manifest(d, &m).unwrap();
        assert!(!journal_path(d).exists());
        assert_eq!(read_manifest(d).unwrap().completed.len(), 3);
        // A damaged line that is not the last is an error naming the journal's line.
        std::fs::write(journal_path(d), "{\"chunk\": 7\n{}\n").unwrap();
        let e = read_manifest(d).unwrap_err().to_string();
        assert!(e.contains("journal.jsonl, line 1"), "{e}");
    }
}
