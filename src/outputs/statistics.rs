//! `statistics.csv`: the Monte Carlo reducer over a sweep's `irregularity_seed` axis, read
//! from the finished `scenarios.csv` (so that a resumed, chunked or merged run gives the
//! same file); and `probability.csv` of `vbisweep boundary`.
//!
//! One row per combination of the other axes (in scenario order): the inputs, `seeds`,
//! `flagged` (seeds left out: not `ok`), `p_loss` with its 95 % Wilson interval
//! (`p_loss_low`, `p_loss_high`), then for each metric `<m>_mean`, `_std`, `_q05`, `_q50`,
//! `_q95`, `_max` over the ok seeds where the cell has a value. The reducer holds the
//! metric cells of the whole table in memory (8 bytes per cell).

use std::path::Path;

use crate::analysis::statistics::{ProbabilityRow, Stats, wilson};
use crate::config::schema::INPUT_COLUMNS;
use crate::error::{Error, Result};

/// The input columns repeated in each row (their values are the group's): all but the seed.
fn inputs() -> impl Iterator<Item = &'static str> {
    INPUT_COLUMNS
        .into_iter()
        .filter(|c| *c != "irregularity_seed")
}

/// Columns that are not metrics of the response (inputs, flags, identifiers, and the
/// static references, equal for every seed).
fn is_metric(name: &str) -> bool {
    !(INPUT_COLUMNS.contains(&name)
        || ["id", "status", "loss_of_contact", "loss_contact"].contains(&name)
        || name.starts_with("static_")
        || name.starts_with("moment_truncation"))
}

/// Writes `out/statistics.csv` when its `scenarios.csv` holds two or more irregularity
/// seeds; false otherwise. The groups are the rows with equal inputs (every sweep axis
/// sets an input column), in the order they first appear.
pub fn write(out: &Path) -> Result<bool> {
    let path = out.join("scenarios.csv");
    let bad = |e: &dyn std::fmt::Display| Error::Run(format!("{}: {e}", path.display()));
    let mut reader = csv::Reader::from_path(&path).map_err(|e| bad(&e))?;
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| bad(&e))?
        .iter()
        .map(String::from)
        .collect();
    let col = |n: &str| header.iter().position(|h| h == n);
    let (Some(seed_col), Some(status_col), Some(loss_col)) = (
        col("irregularity_seed"),
        col("status"),
        col("loss_of_contact"),
    ) else {
        return Ok(false);
    };
    let metrics: Vec<usize> = (0..header.len())
        .filter(|&k| is_metric(&header[k]))
        .collect();
    let inputs: Vec<usize> = inputs().filter_map(col).collect();
    // Per group: the inputs' cells, (ok, lost, flagged) counts, each metric's values.
    struct Group {
        inputs: Vec<String>,
        ok: usize,
        lost: usize,
        flagged: usize,
        values: Vec<Vec<f64>>,
    }
    let mut g: Vec<Group> = Vec::new();
    let mut index: std::collections::HashMap<Vec<String>, usize> = Default::default();
    let mut seeds = std::collections::HashSet::new();
    for (i, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| bad(&e))?;
        // A table without seeds is left at its first row (it may hold 10⁷ rows).
        if i == 0 && rec[seed_col].is_empty() {
            return Ok(false);
        }
        seeds.insert(rec[seed_col].to_string());
        let key: Vec<String> = inputs.iter().map(|&k| rec[k].to_string()).collect();
        let gi = *index.entry(key.clone()).or_insert_with(|| {
            g.push(Group {
                inputs: key,
                ok: 0,
                lost: 0,
                flagged: 0,
                values: vec![Vec::new(); metrics.len()],
            });
            g.len() - 1
        });
        let grp = &mut g[gi];
        if &rec[status_col] != "ok" {
            grp.flagged += 1;
            continue;
        }
        grp.ok += 1;
        grp.lost += usize::from(&rec[loss_col] == "1");
        for (m, &k) in metrics.iter().enumerate() {
            if let Ok(v) = rec[k].parse::<f64>() {
                grp.values[m].push(v);
            }
        }
    }
    let mut head: Vec<String> = inputs.iter().map(|&k| header[k].clone()).collect();
    for s in ["seeds", "flagged", "p_loss", "p_loss_low", "p_loss_high"] {
        head.push(s.into());
    }
    for &k in &metrics {
        for s in ["mean", "std", "q05", "q50", "q95", "max"] {
            head.push(format!("{}_{s}", header[k]));
        }
    }
    if seeds.len() < 2 || seeds.contains("") {
        return Ok(false);
    }
    let mut rows = Vec::with_capacity(g.len());
    for grp in &g {
        let mut r: Vec<String> = grp.inputs.clone();
        let (lo, hi) = wilson(grp.lost, grp.ok);
        let p = if grp.ok > 0 {
            grp.lost as f64 / grp.ok as f64
        } else {
            f64::NAN
        };
        r.push((grp.ok + grp.flagged).to_string());
        r.push(grp.flagged.to_string());
        for v in [p, lo, hi] {
            r.push(num(v));
        }
        for vals in &grp.values {
            match Stats::of(vals) {
                Some(s) => {
                    for v in [s.mean, s.std, s.q05, s.q50, s.q95, s.max] {
                        r.push(num(v));
                    }
                }
                None => r.extend(std::iter::repeat_n(String::new(), 6)),
            }
        }
        rows.push(r);
    }
    write_csv(&out.join("statistics.csv"), &head, &rows)?;
    Ok(true)
}

/// `probability.csv`: per combination of the other axes and level, the speed ratio at which
/// the probability of having lost contact first exceeds the level.
pub fn write_probability(path: &Path, rows: &[ProbabilityRow]) -> Result<()> {
    let mut head: Vec<String> = rows
        .first()
        .map(|r| {
            r.others
                .iter()
                .map(|(a, _)| a.as_str().to_string())
                .collect()
        })
        .unwrap_or_default();
    for s in [
        "seeds",
        "level",
        "speed_ratio",
        "below_range",
        "none_in_range",
        "p_low",
        "p_high",
    ] {
        head.push(s.into());
    }
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut c: Vec<String> = r.others.iter().map(|(_, v)| num(*v)).collect();
            c.push(r.seeds.to_string());
            c.push(num(r.level));
            c.push(num(r.speed_ratio));
            c.push(r.below_range.to_string());
            c.push(r.none_in_range.to_string());
            c.push(num(r.p_low));
            c.push(num(r.p_high));
            c
        })
        .collect();
    write_csv(path, &head, &body)
}

/// A number as the tables write it (empty for NaN: no value).
fn num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

fn write_csv(path: &Path, head: &[String], rows: &[Vec<String>]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let err = |e: csv::Error| Error::io(path, std::io::Error::other(e));
    w.write_record(head).map_err(err)?;
    for r in rows {
        w.write_record(r).map_err(err)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))?;
    super::atomic::write_atomic(path, &bytes)
}
