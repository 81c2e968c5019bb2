//! A sweep over bridges: `[sweep] bridge = "bridges.csv"`, a file of beam bridges, each
//! with its own spans, bending stiffness, mass and damping. Each bridge is a structure
//! state of the sweep (`states.rs`): its modes are computed once, and it runs every train
//! and speed of the sweep.

use std::path::Path;

use super::{Files, RawStructure, structure::InputFile, structure::StructureKind};
use crate::error::InputError;
use crate::model::vehicle::VehicleKind;

/// One bridge of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Bridge {
    /// Its name (the `bridge` column of scenarios.csv).
    pub name: &'static str,
    /// Span lengths (m), all the file's bridges with as many.
    pub spans: Vec<f64>,
    /// Bending stiffness EI (N·m²) and mass per length (kg/m), uniform over the spans.
    pub ei: f64,
    pub mass_per_length: f64,
    pub damping_ratio: f64,
}

/// The most bridges one file may hold (each is a modal model; as many as a sweep's
/// structure states).
pub const MAX_BRIDGES: usize = 10_000;

/// The header of a bridges file.
pub const HEADER: [&str; 5] = ["name", "spans", "EI", "mass_per_length", "damping_ratio"];

/// The bridges of `sweep.bridge` (none without it), read and hashed here. A bridge sweep
/// is a sweep of trains over beams: the file gives what `[structure]`'s spans, section and
/// damping would (they are refused beside it), `[structure]` the rest (elements per span,
/// the modes to keep).
pub(super) fn resolve(
    sweep: &toml::Table,
    structure: &RawStructure,
    car: VehicleKind,
    file: &str,
    path: &Path,
    files: &dyn Files,
    inputs: &mut Vec<InputFile>,
) -> Result<Vec<Bridge>, InputError> {
    let Some(value) = sweep.get("bridge") else {
        return Ok(Vec::new());
    };
    let Some(name) = value.as_str() else {
        return Err(InputError::new(
            file,
            "sweep.bridge",
            value,
            "a bridges file (CSV: name,spans,EI,mass_per_length,damping_ratio)",
        ));
    };
    if car != VehicleKind::Train {
        return Err(InputError::new(
            file,
            "sweep.bridge",
            name,
            "car.model = \"train\" (a sweep over bridges runs trains of axle loads)",
        ));
    }
    if structure.kind != Some(StructureKind::Beam) {
        return Err(InputError::new(
            file,
            "structure.kind",
            format!("{:?}", structure.kind),
            "kind = \"beam\" with sweep.bridge (the file's bridges are beams)",
        ));
    }
    for (key, given) in [
        ("structure.spans", structure.spans.is_some()),
        ("structure.section", structure.section.is_some()),
        ("structure.damping_ratio", structure.damping_ratio.is_some()),
        ("structure.damage", structure.damage.is_some()),
        (
            "structure.modulus_factor",
            structure.modulus_factor.is_some(),
        ),
    ] {
        if given {
            return Err(InputError::new(
                file,
                key,
                "(given)",
                "no value: sweep.bridge's file gives each bridge's spans, EI, mass and damping",
            ));
        }
    }
    let bpath = path.parent().unwrap_or(Path::new(".")).join(name);
    let bfile = bpath.display().to_string();
    let text = files.read(&bpath).map_err(|e| {
        InputError::new(
            file,
            "sweep.bridge",
            name,
            format!("a readable bridges file ({e})"),
        )
    })?;
    inputs.push(InputFile::new(&bpath, text.as_bytes()));
    parse(&bfile, &text)
}

/// A bridges file: the header `name,spans,EI,mass_per_length,damping_ratio`, then a bridge a
/// line, its spans as lengths separated by spaces ("20 20"); lines starting with `#` are
/// comments. Every cell is checked (the error names the file, the line and the column).
pub fn parse(bfile: &str, text: &str) -> Result<Vec<Bridge>, InputError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| InputError::new(bfile, "(header)", "(csv)", format!("a CSV header ({e})")))?
        .clone();
    if header.iter().ne(HEADER) {
        return Err(InputError::new(
            bfile,
            "(header)",
            header.iter().collect::<Vec<_>>().join(","),
            format!("the header {}", HEADER.join(",")),
        ));
    }
    let mut bridges: Vec<Bridge> = Vec::new();
    for rec in reader.records() {
        let rec = rec.map_err(|e| InputError::new(bfile, "(row)", "(csv)", e.to_string()))?;
        let line = rec.position().map_or(0, |p| p.line());
        let at = |column: &str| format!("line {line}, {column}");
        let cell = |k: usize| rec.get(k).unwrap_or("");
        let name = cell(0);
        if name.is_empty() || bridges.iter().any(|b| b.name == name) {
            return Err(InputError::new(
                bfile,
                at("name"),
                name,
                "a name of its own (not empty, not a name of an earlier line)",
            ));
        }
        let spans: Vec<f64> = cell(1)
            .split_whitespace()
            .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite() && *v > 0.0))
            .collect::<Option<Vec<f64>>>()
            .filter(|s| !s.is_empty())
            .ok_or_else(|| {
                InputError::new(
                    bfile,
                    at("spans"),
                    cell(1),
                    "span lengths (m) > 0, separated by spaces (\"20 20\")",
                )
            })?;
        if let Some(first) = bridges.first()
            && first.spans.len() != spans.len()
        {
            return Err(InputError::new(
                bfile,
                at("spans"),
                cell(1),
                format!(
                    "{} spans, as every bridge of the file has (its table's columns are per span: one file per span count)",
                    first.spans.len()
                ),
            ));
        }
        let positive = |k: usize, column: &str, what: &str| -> Result<f64, InputError> {
            cell(k)
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| InputError::new(bfile, at(column), cell(k), what))
        };
        let ei = positive(2, "EI", "a bending stiffness EI > 0 (N·m²)")?;
        let mass_per_length = positive(3, "mass_per_length", "a mass per length > 0 (kg/m)")?;
        let damping_ratio = cell(4)
            .parse::<f64>()
            .ok()
            .filter(|z| z.is_finite() && (0.0..1.0).contains(z))
            .ok_or_else(|| {
                InputError::new(
                    bfile,
                    at("damping_ratio"),
                    cell(4),
                    "a damping ratio in [0, 1)",
                )
            })?;
        if bridges.len() == MAX_BRIDGES {
            return Err(InputError::new(
                bfile,
                at("name"),
                name,
                format!("at most {MAX_BRIDGES} bridges (each is a modal model)"),
            ));
        }
        bridges.push(Bridge {
            name: Box::leak(name.to_string().into_boxed_str()),
            spans,
            ei,
            mass_per_length,
            damping_ratio,
        });
    }
    if bridges.is_empty() {
        return Err(InputError::new(bfile, "(rows)", 0, "at least one bridge"));
    }
    Ok(bridges)
}

/// `raw` with bridge `b`'s spans, section and damping.
pub(super) fn structure_of(raw: &RawStructure, b: &Bridge) -> RawStructure {
    let mut r = raw.clone();
    r.spans = Some(b.spans.clone());
    r.section = Some(super::structure::RawSection {
        ei: Some(b.ei),
        mass_per_length: Some(b.mass_per_length),
        plate: None,
        rail: None,
        offset: None,
        offset_ratio: None,
    });
    r.damping_ratio = Some(super::structure::RawDamping::Ratio(b.damping_ratio));
    r
}
