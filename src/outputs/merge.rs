//! `vbisweep merge`: shard outputs (`run --shard I/N`) joined into the outputs of a single
//! run, after checking that they are the shards of one sweep, each once, all there.

use std::path::{Path, PathBuf};

use super::atomic::write_atomic;
use super::manifest::Format;
use super::manifest::{ChunkRecord, Manifest, read_manifest, refuse, write_manifest};
use super::summary::{Health, Summary};
use super::table::{corrupt, write_table};
use crate::backend::RunTiming;
use crate::error::{Error, InputError, Result};
use crate::metrics::Status;

/// `vbisweep merge`: joins complete shard outputs into `out`, the outputs a single run of
/// the sweep writes; refuses overlapping, missing or mismatched shards.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(Summary, Health)> {
    let _lock = super::folder::claim(out)?;
    let refuse_merge = |dir: &Path, key: &str, found: String, expected: String| {
        Err(refuse(dir, key, found, expected))
    };
    let mut shards: Vec<(PathBuf, Manifest)> = Vec::new();
    for d in dirs {
        let m = read_manifest(d)?;
        if !m.complete {
            return refuse_merge(
                d,
                "complete",
                "false".into(),
                "a finished shard (run it again with --resume)".into(),
            );
        }
        if m.shard.is_none() {
            return refuse_merge(
                d,
                "shard",
                "none".into(),
                "the output of a run with --shard I/N".into(),
            );
        }
        if m.format != Format::Csv {
            return refuse_merge(
                d,
                "format",
                format!("{:?}", m.format),
                "csv shards (merge joins scenarios.csv)".into(),
            );
        }
        shards.push((d.clone(), m));
    }
    let Some((d0, m0)) = shards.first().cloned() else {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "DIR",
            "(none)",
            "one or more shard directories",
        )));
    };
    let n = m0.shard.expect("checked").count;
    for (d, m) in &shards {
        for (key, a, b) in [
            ("sweep_hash", &m.sweep_hash, &m0.sweep_hash),
            (
                "vbisweep_version",
                &m.vbisweep_version,
                &m0.vbisweep_version,
            ),
            ("backend", &m.backend, &m0.backend),
            ("precision", &m.precision, &m0.precision),
        ] {
            if a != b {
                return refuse_merge(
                    d,
                    key,
                    a.clone(),
                    format!(
                        "{b}, as in {} (shards of one sweep, run alike)",
                        d0.display()
                    ),
                );
            }
        }
        let c = m.shard.expect("checked").count;
        if c != n {
            return refuse_merge(
                d,
                "shard.count",
                c.to_string(),
                format!("{n}, as in {}", d0.display()),
            );
        }
    }
    shards.sort_by_key(|(_, m)| m.shard.expect("checked").index);
    for w in shards.windows(2) {
        if w[0].1.shard == w[1].1.shard {
            let s = w[0].1.shard.expect("checked");
            return refuse_merge(
                &w[1].0,
                "shard",
                format!("{}/{}", s.index, s.count),
                format!("each shard once: {} is the same shard", w[0].0.display()),
            );
        }
    }
    let present: Vec<usize> = shards
        .iter()
        .map(|(_, m)| m.shard.expect("checked").index)
        .collect();
    let missing: Vec<String> = (0..n)
        .filter(|i| !present.contains(i))
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "DIR",
            format!("{} shard directories", shards.len()),
            format!("all {n} shards; missing {}", missing.join(", ")),
        )));
    }
    let mut expect = 0;
    for (d, m) in &shards {
        if m.ids.start != expect {
            return refuse_merge(
                d,
                "ids",
                format!("{:?}", m.ids),
                format!("ids from {expect} (shards of one sweep)"),
            );
        }
        expect = m.ids.end;
    }
    // The joined table, header once.
    let mut readers = Vec::new();
    for (d, _) in &shards {
        let path = d.join("scenarios.csv");
        let mut r = csv::Reader::from_path(&path).map_err(|e| Error::io(&path, e))?;
        let h = r.headers().map_err(|e| Error::io(&path, e))?.clone();
        if readers
            .first()
            .is_some_and(|(_, _, h0): &(PathBuf, _, csv::StringRecord)| *h0 != h)
        {
            return refuse_merge(
                d,
                "scenarios.csv header",
                "different columns".into(),
                format!("the columns of {}", d0.display()),
            );
        }
        readers.push((path, r, h));
    }
    let header = readers[0].2.clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|c| c == name)
            .expect("contract column")
    };
    let (id_k, status_k, loss_k) = (col("id"), col("status"), col("loss_of_contact"));
    let health = write_table(out, header.iter(), |w| {
        let mut health = Health::default();
        for (path, r, _) in &mut readers {
            for rec in r.records() {
                let rec = rec.map_err(|e| Error::io(path, e))?;
                let id = rec[id_k].parse().map_err(|e| corrupt(path, e))?;
                let status = Status::parse(&rec[status_k])
                    .ok_or_else(|| corrupt(path, format!("status `{}`", &rec[status_k])))?;
                health.add(id, status, &rec[loss_k] == "1");
                w.write_record(&rec).map_err(|e| Error::io(out, e))?;
            }
        }
        Ok(health)
    })?;
    // The summary a single run writes: the first shard's, with the whole sweep's counts.
    let mut summary = Summary::read(&d0)?;
    let completed: Vec<&ChunkRecord> = shards.iter().flat_map(|(_, m)| &m.completed).collect();
    let single = Manifest {
        shard: None,
        ids: 0..expect,
        chunks: 0,
        completed: completed.into_iter().cloned().collect(),
        complete: true,
        ..m0.clone()
    };
    let timing = RunTiming {
        wall_seconds: single.completed.iter().map(|c| c.seconds).sum(),
        scenario_steps: single.completed.iter().map(|c| c.scenario_steps).sum(),
        threads: summary.threads,
    };
    summary.shard = None;
    summary.scenarios = expect;
    summary.set_run(timing, &single.backend_info());
    summary.set_health(&health);
    super::statistics::write(out)?;
    for p in &summary.plots {
        super::plot::draw(out, p)?;
    }
    write_atomic(&out.join("summary.json"), summary.to_json()?.as_bytes())?;
    let merged = Manifest {
        chunks: 0,
        completed: vec![],
        ..single
    };
    write_manifest(out, &merged)?;
    Ok((summary, health))
}

/// One shard's state, as `merge --check` reports it.
#[derive(Debug, Clone, PartialEq)]
pub enum ShardState {
    Complete,
    /// Started: `done` of `chunks` chunks written.
    Unfinished {
        done: usize,
        chunks: usize,
    },
    Missing,
}

/// What `merge --check` found in a folder of shards.
#[derive(Debug, Clone)]
pub struct ShardReport {
    pub dir: PathBuf,
    pub sweep_file: String,
    /// Per shard index 0 … N−1.
    pub shards: Vec<ShardState>,
}

impl ShardReport {
    pub fn all_complete(&self) -> bool {
        self.shards.iter().all(|s| *s == ShardState::Complete)
    }

    pub fn incomplete(&self) -> usize {
        self.shards
            .iter()
            .filter(|s| **s != ShardState::Complete)
            .count()
    }

    /// The command that finishes shard `i` (None when it is complete).
    pub fn command(&self, i: usize) -> Option<String> {
        let n = self.shards.len();
        let out = self.dir.join(format!("shard-{i}"));
        match self.shards[i] {
            ShardState::Complete => None,
            ShardState::Unfinished { .. } => Some(format!(
                "vbisweep run {} --out {} --shard {i}/{n} --resume",
                self.sweep_file,
                out.display()
            )),
            ShardState::Missing => Some(format!(
                "vbisweep run {} --out {} --shard {i}/{n}",
                self.sweep_file,
                out.display()
            )),
        }
    }

    /// The report as printed: one line per shard, then the merge command when all are done.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} shards of {} in {}\nshard  state       chunks  to finish it\n",
            self.shards.len(),
            self.sweep_file,
            self.dir.display()
        );
        for (i, st) in self.shards.iter().enumerate() {
            let (state, chunks) = match st {
                ShardState::Complete => ("complete", String::new()),
                ShardState::Unfinished { done, chunks } => {
                    ("unfinished", format!("{done}/{chunks}"))
                }
                ShardState::Missing => ("missing", String::new()),
            };
            s += &format!(
                "{i:>5}  {state:<10}  {chunks:>6}  {}\n",
                self.command(i).unwrap_or_default()
            );
        }
        if self.all_complete() {
            s += &format!(
                "all complete: vbisweep merge {}/shard-*/ --out {}/merged\n",
                self.dir.display(),
                self.dir.display()
            );
        }
        s
    }
}

/// `vbisweep merge --check DIR`: the state of every shard `DIR/shard-I` of the sweep, the
/// shard count and sweep file read from the manifests present.
pub fn check(dir: &Path) -> Result<ShardReport> {
    let mut found: Vec<(usize, Manifest)> = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for e in entries {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(index) = name
            .strip_prefix("shard-")
            .and_then(|i| i.parse::<usize>().ok())
        else {
            continue;
        };
        if !e.path().join("manifest.json").exists() {
            continue;
        }
        found.push((index, read_manifest(&e.path())?));
    }
    let Some((_, first)) = found.first() else {
        return Err(Error::Input(InputError::new(
            dir.display().to_string(),
            "shard-I/manifest.json",
            "(none)",
            "a folder holding the shard-I folders of run --shard I/N",
        )));
    };
    let Some(shard) = first.shard else {
        return Err(refuse(
            dir,
            "shard",
            "none",
            "the outputs of runs with --shard I/N",
        ));
    };
    let sweep_file = first.sweep_file.clone();
    let mut shards = vec![ShardState::Missing; shard.count];
    for (index, m) in &found {
        match m.shard {
            Some(s)
                if s.count == shard.count
                    && s.index == *index
                    && m.sweep_hash == first.sweep_hash => {}
            _ => {
                return Err(refuse(
                    &dir.join(format!("shard-{index}")),
                    "shard",
                    format!("{:?}", m.shard),
                    format!(
                        "shard {index}/{} of the same sweep as the other folders",
                        shard.count
                    ),
                ));
            }
        }
        shards[*index] = if m.complete {
            ShardState::Complete
        } else {
            ShardState::Unfinished {
                done: m.completed.len(),
                chunks: m.chunks,
            }
        };
    }
    Ok(ShardReport {
        dir: dir.to_path_buf(),
        sweep_file,
        shards,
    })
}
