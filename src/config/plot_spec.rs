//! Plot specs of `[output] plots`, and their validation against the columns a run will
//! write (so that a bad plot is refused before the sweep runs).

use super::axes::{Axis, AxisName};
use crate::error::InputError;

/// One plot of `[output] plots`: `{ y = "daf", x = "speed_ratio", lines = "span" }`, or a
/// map `{ map = "daf_max", x = "speed_ratio", y = "mass_ratio" }`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// A column of scenarios.csv, a per-span family (`daf`, `max_down`, `static_down`) or its
    /// worst span (`daf_max`, …); for a map, the axis on the vertical.
    pub y: String,
    /// The column on the horizontal axis (usually a sweep axis).
    pub x: String,
    /// `span` (one line per span of a family), another column (one line per value), or none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lines: Option<String>,
    /// `span`: one panel per span of the family `y` (the paper's Fig. 13 layout).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub panels: Option<String>,
    /// A 2-D map of this metric over `x` and `y`, loss-of-contact cells hatched, and the
    /// boundary of `boundary.csv` in the same directory drawn over it when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<String>,
    /// Over an `irregularity_seed` axis: the mean of `y` over the seeds (statistics.csv)
    /// with its 5–95 % band shaded (`p_loss`: the probability of loss of contact with its
    /// 95 % interval).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub band: bool,
    /// Logarithmic horizontal axis (e.g. contact stiffness).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub log_x: bool,
    /// File stem of the plot (default `plot-<y>-<x>` or `map-<map>-<x>-<y>`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Fixes other varying columns, e.g. `where = { mass_ratio = 0.4 }`.
    #[serde(rename = "where", default, skip_serializing_if = "Option::is_none")]
    pub filter: Option<std::collections::BTreeMap<String, f64>>,
}

impl PlotSpec {
    /// The file stem the plot is written to (without extension).
    pub fn stem(&self) -> String {
        match (&self.name, &self.map) {
            (Some(n), _) => n.clone(),
            (None, Some(m)) => format!("map-{m}-{}-{}", self.x, self.y),
            (None, None) if self.band => format!("band-{}-{}", self.y, self.x),
            (None, None) => format!("plot-{}-{}", self.y, self.x),
        }
    }
}

/// A name for a file inside an output folder (a plot's stem): one plain path component,
/// printable, not hidden. `Err` says what is wrong with it.
pub fn plain_name(name: &str) -> std::result::Result<(), &'static str> {
    if name.is_empty() {
        return Err("a non-empty file name");
    }
    if name.len() > 200 {
        return Err("a file name of at most 200 bytes");
    }
    if name.chars().any(|c| c.is_control()) {
        return Err("a file name without control characters");
    }
    if name.contains('/') || name.contains('\\') {
        return Err("a file name without a folder (no / or \\): files stay inside --out");
    }
    if name.starts_with('.') {
        return Err("a file name that does not start with '.' (no .., no hidden files)");
    }
    Ok(())
}

/// The per-span column families (`daf_1` … `daf_S`).
pub const FAMILIES: [&str; 4] = ["daf", "max_down", "static_down", "max_deck_accel"];

/// What a metric name selects among the columns.
pub enum Metric {
    Column(usize),
    /// The largest over the spans of a family (`daf_max`: the worst span's DAF).
    WorstSpan(Vec<usize>),
}

impl Metric {
    pub fn find(name: &str, columns: &[String]) -> Option<Metric> {
        let col = |c: &str| columns.iter().position(|h| h == c);
        if let Some(k) = col(name) {
            return Some(Metric::Column(k));
        }
        if FAMILIES.contains(&name) {
            return col(&format!("{name}_1")).map(Metric::Column);
        }
        let family = name.strip_suffix("_max").filter(|f| FAMILIES.contains(f))?;
        let ks: Vec<usize> = (1..).map_while(|j| col(&format!("{family}_{j}"))).collect();
        (!ks.is_empty()).then_some(Metric::WorstSpan(ks))
    }
    pub fn value(&self, row: &[f64]) -> f64 {
        match self {
            Metric::Column(k) => row[*k],
            Metric::WorstSpan(ks) => ks.iter().map(|&k| row[k]).fold(f64::NAN, f64::max),
        }
    }
}

/// Checks a plot against the columns it will find.
pub fn validate(
    spec: &PlotSpec,
    columns: &[String],
    file: &str,
    key: &str,
) -> std::result::Result<(), InputError> {
    if let Err(expected) = plain_name(&spec.stem()) {
        return Err(InputError::new(
            file,
            format!("{key}.name"),
            format!("{:?}", spec.stem()),
            expected,
        ));
    }
    let has = |c: &str| columns.iter().any(|h| h == c);
    let metric = |field: &str, name: &str| match Metric::find(name, columns) {
        Some(_) => Ok(()),
        None => Err(InputError::new(
            file,
            format!("{key}.{field}"),
            name,
            "a column of scenarios.csv, a per-span family (daf, max_down, static_down) or its worst span (daf_max, …)",
        )),
    };
    let column = |field: &str, name: &str| {
        if has(name) {
            Ok(())
        } else {
            Err(InputError::new(
                file,
                format!("{key}.{field}"),
                name,
                "a column of scenarios.csv (e.g. speed_ratio)",
            ))
        }
    };
    column("x", &spec.x)?;
    for (k, _) in spec.filter.iter().flatten() {
        column(&format!("where.{k}"), k)?;
    }
    if spec.band {
        if spec.y != "p_loss" {
            column("y", &spec.y)?;
        }
        for (field, v) in [
            ("lines", &spec.lines),
            ("panels", &spec.panels),
            ("map", &spec.map),
        ] {
            if let Some(v) = v {
                return Err(InputError::new(
                    file,
                    format!("{key}.{field}"),
                    v,
                    "nothing: a band plot draws one mean and its band",
                ));
            }
        }
        return Ok(());
    }
    if let Some(m) = &spec.map {
        metric("map", m)?;
        column("y", &spec.y)?;
        for (field, v) in [("lines", &spec.lines), ("panels", &spec.panels)] {
            if let Some(v) = v {
                return Err(InputError::new(
                    file,
                    format!("{key}.{field}"),
                    v,
                    "nothing: a map has neither lines nor panels",
                ));
            }
        }
        return Ok(());
    }
    metric("y", &spec.y)?;
    let family = FAMILIES.contains(&spec.y.as_str());
    let by_span = spec.panels.as_deref() == Some("span");
    if let Some(p) = &spec.panels
        && !((by_span && family) || (!by_span && has(p)))
    {
        return Err(InputError::new(
            file,
            format!("{key}.panels"),
            p,
            "\"span\" with a per-span y (daf, max_down, static_down), or a column of scenarios.csv",
        ));
    }
    match spec.lines.as_deref() {
        None => Ok(()),
        Some("span") if family && !by_span => Ok(()),
        Some(l) if has(l) && l != "span" => Ok(()),
        Some(l) => Err(InputError::new(
            file,
            format!("{key}.lines"),
            l,
            "\"span\" (with a per-span y, panels not by span) or a column of scenarios.csv",
        )),
    }
}

/// Checks a plot against the sweep's axes before anything runs: every axis with more than
/// one value must be the plot's x, its lines or panels (or a map's y), or be fixed by
/// `where` to a value it takes. A column and the ratio derived from it (speed and
/// speed_ratio, car_mass and mass_ratio, axle_spacing and span_ratio) are one quantity.
pub fn validate_axes(
    spec: &PlotSpec,
    axes: &[Axis],
    file: &str,
    key: &str,
) -> Result<(), InputError> {
    let quantity = |name: &str| AxisName::parse(name).map(|a| a.quantity());
    let mut used: Vec<&'static str> = Vec::new();
    for c in [Some(&spec.x), spec.lines.as_ref(), spec.panels.as_ref()]
        .into_iter()
        .flatten()
    {
        used.extend(quantity(c));
    }
    if spec.map.is_some() {
        used.extend(quantity(&spec.y));
    }
    for (name, &v) in spec.filter.iter().flatten() {
        used.extend(quantity(name));
        let Some(axis) = axes.iter().find(|a| a.name.as_str() == name) else {
            let names: Vec<&str> = axes.iter().map(|a| a.name.as_str()).collect();
            return Err(InputError::new(
                file,
                format!("{key}.where.{name}"),
                v,
                format!(
                    "an axis of the sweep to fix ({}): `where` selects the rows of one axis value",
                    names.join(", ")
                ),
            ));
        };
        {
            let takes = axis
                .values
                .iter()
                .any(|x| (x - v).abs() <= 1e-9 * x.abs().max(v.abs()).max(1e-300));
            if !takes {
                let shown: Vec<String> =
                    axis.values.iter().take(12).map(|x| x.to_string()).collect();
                return Err(InputError::new(
                    file,
                    format!("{key}.where.{name}"),
                    v,
                    format!(
                        "a value the axis takes ({}{})",
                        shown.join(", "),
                        if axis.values.len() > 12 { ", …" } else { "" }
                    ),
                ));
            }
        }
    }
    if spec.band {
        // The seeds are what a band plot reduces.
        if !axes.iter().any(|a| a.name == AxisName::IrregularitySeed) {
            return Err(InputError::new(
                file,
                format!("{key}.band"),
                "true",
                "a sweep.irregularity_seed axis (the band is over the seeds)",
            ));
        }
        used.push(AxisName::IrregularitySeed.quantity());
    }
    for a in axes.iter().filter(|a| a.values.len() > 1) {
        if !used.contains(&a.name.quantity()) {
            return Err(InputError::new(
                file,
                format!("{key}.where"),
                "(no value)",
                format!(
                    "a value of the varying axis {} ({} values), e.g. where = {{ {} = {} }}",
                    a.name.as_str(),
                    a.values.len(),
                    a.name.as_str(),
                    a.values.first()
                ),
            ));
        }
    }
    Ok(())
}
