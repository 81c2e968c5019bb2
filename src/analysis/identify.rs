//! Parameter identification (the paper's §3.3–3.4).
//!
//! * [`modulus_from_frequency`] / [`frequency_from_modulus`]: the paper's Eq. (8),
//!   f_k = β_k² / (2π l²) · sqrt(EI / ρA), for a uniform beam specimen with simply
//!   supported, clamped–free, clamped–clamped or free–free ends.
//! * [`update`]: model updating — named parameters of a model file, within bounds, fitted
//!   to measured frequencies (least squares on the relative error, modes paired by order)
//!   with argmin's Nelder–Mead simplex; bounds are kept by the map
//!   p = lo + (hi − lo)(1 + sin u)/2 of an unconstrained u.

use std::f64::consts::PI;
use std::path::Path;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;

use crate::config::structure::{self, RawStructure};
use crate::error::{Error, InputError, Result, parse_toml, read_input};

/// End conditions of a beam specimen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum Boundary {
    #[value(alias = "simply-supported")]
    SimplySupported,
    #[value(alias = "clamped-free")]
    ClampedFree,
    #[value(alias = "clamped-clamped")]
    ClampedClamped,
    #[value(alias = "free-free")]
    FreeFree,
}

/// β_k l, the k-th root (k ≥ 1) of the specimen's characteristic equation:
/// sin β = 0; cos β cosh β = −1 (clamped–free); cos β cosh β = 1 (clamped–clamped and
/// free–free, elastic modes).
pub fn wave_number(boundary: Boundary, k: usize) -> f64 {
    assert!(k >= 1, "mode numbers start at 1");
    let kf = k as f64;
    let (guess, sign) = match boundary {
        Boundary::SimplySupported => return kf * PI,
        Boundary::ClampedFree => ((2.0 * kf - 1.0) * PI / 2.0, 1.0),
        Boundary::ClampedClamped | Boundary::FreeFree => ((2.0 * kf + 1.0) * PI / 2.0, -1.0),
    };
    // cos β ± sech β = 0, bracketed within ±0.4 of the asymptotic root; bisection.
    let f = |b: f64| b.cos() + sign / b.cosh();
    let (mut lo, mut hi) = (guess - 0.4, guess + 0.4);
    let flo = f(lo);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if (f(mid) > 0.0) == (flo > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A uniform beam specimen.
#[derive(Debug, Clone, Copy)]
pub struct Specimen {
    pub boundary: Boundary,
    pub length: f64,
    pub density: f64,
    pub area: f64,
    pub inertia: f64,
}

/// Eq. (8): f_k (Hz) of the specimen for Young's modulus `e`.
pub fn frequency_from_modulus(s: &Specimen, mode: usize, e: f64) -> f64 {
    let b = wave_number(s.boundary, mode);
    b * b / (2.0 * PI * s.length * s.length) * (e * s.inertia / (s.density * s.area)).sqrt()
}

/// Eq. (8) inverted: E = ρA/I · (2π f_k l² / β_k²)².
pub fn modulus_from_frequency(s: &Specimen, mode: usize, f: f64) -> f64 {
    let b = wave_number(s.boundary, mode);
    s.density * s.area / s.inertia * (2.0 * PI * f * s.length * s.length / (b * b)).powi(2)
}

/// One parameter to fit: a path into the model's `[structure]` table and its bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// e.g. `section.offset_ratio`, `section.plate.E`, `springs[*].k`, `springs[0].x`.
    pub path: String,
    pub lower: f64,
    pub upper: f64,
}

impl Parameter {
    /// Parses `PATH=LO:HI`.
    pub fn parse(s: &str) -> std::result::Result<Parameter, InputError> {
        let bad = || {
            InputError::new(
                "(command line)",
                "--param",
                s,
                "PATH=LOWER:UPPER, e.g. section.offset_ratio=1.0:3.0",
            )
        };
        let (path, range) = s.split_once('=').ok_or_else(bad)?;
        let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
        let (lower, upper): (f64, f64) = (
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        );
        if !(lower.is_finite() && upper.is_finite() && lower < upper) {
            return Err(bad());
        }
        Ok(Parameter {
            path: path.trim().to_string(),
            lower,
            upper,
        })
    }
}

/// One path segment: a key, optionally indexed (`[i]` or `[*]`).
fn segments(path: &str) -> Vec<(String, Option<Option<usize>>)> {
    path.split('.')
        .map(|seg| match seg.split_once('[') {
            Some((key, rest)) => {
                let idx = rest.trim_end_matches(']');
                (
                    key.to_string(),
                    Some(if idx == "*" { None } else { idx.parse().ok() }),
                )
            }
            None => (seg.to_string(), None),
        })
        .collect()
}

/// Sets every value at `path` (under a table); returns how many were set.
fn set_path(v: &mut toml::Value, segs: &[(String, Option<Option<usize>>)], x: f64) -> usize {
    let Some(((key, index), rest)) = segs.split_first() else {
        return match v {
            toml::Value::Float(_) | toml::Value::Integer(_) => {
                *v = toml::Value::Float(x);
                1
            }
            _ => 0,
        };
    };
    let Some(child) = v.as_table_mut().and_then(|t| t.get_mut(key)) else {
        return 0;
    };
    match index {
        None => set_path(child, rest, x),
        Some(idx) => {
            let Some(items) = child.as_array_mut() else {
                return 0;
            };
            match idx {
                None => items.iter_mut().map(|it| set_path(it, rest, x)).sum(),
                Some(i) => items.get_mut(*i).map_or(0, |it| set_path(it, rest, x)),
            }
        }
    }
}

/// Reads the (first) value at `path`.
fn get_path(v: &toml::Value, segs: &[(String, Option<Option<usize>>)]) -> Option<f64> {
    let Some(((key, index), rest)) = segs.split_first() else {
        return v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    };
    let child = v.as_table()?.get(key)?;
    match index {
        None => get_path(child, rest),
        Some(idx) => get_path(child.as_array()?.get(idx.unwrap_or(0))?, rest),
    }
}

/// The outcome of a model update.
#[derive(Debug, Clone)]
pub struct UpdateOutcome {
    pub initial_values: Vec<f64>,
    pub values: Vec<f64>,
    pub initial_frequencies: Vec<f64>,
    pub frequencies: Vec<f64>,
    /// Σ ((f − f_measured) / f_measured)² at the optimum.
    pub cost: f64,
    pub iterations: u64,
    /// The model file with the fitted values.
    pub updated: toml::Table,
}

struct Fit<'a> {
    table: &'a toml::Table,
    params: &'a [Parameter],
    segs: Vec<Vec<(String, Option<Option<usize>>)>>,
    measured: &'a [f64],
    path: &'a Path,
}

impl Fit<'_> {
    fn value(&self, k: usize, u: f64) -> f64 {
        let p = &self.params[k];
        p.lower + (p.upper - p.lower) * 0.5 * (1.0 + u.sin())
    }

    fn table_at(&self, u: &[f64]) -> toml::Table {
        let mut t = self.table.clone();
        let s = t.get_mut("structure").expect("checked");
        for (k, segs) in self.segs.iter().enumerate() {
            set_path(s, segs, self.value(k, u[k]));
        }
        t
    }

    fn frequencies(&self, table: &toml::Table) -> Result<Vec<f64>> {
        let raw: RawStructure = table["structure"]
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| Error::Run(format!("{}: {e}", self.path.display())))?;
        let s = structure::build(raw, self.path, &crate::config::Disk)?;
        Ok(s.modal_model.omega.iter().map(|w| w / (2.0 * PI)).collect())
    }

    fn cost_of(&self, f: &[f64]) -> f64 {
        self.measured
            .iter()
            .zip(f)
            .map(|(m, f)| ((f - m) / m).powi(2))
            .sum()
    }
}

impl CostFunction for Fit<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        // A candidate the model refuses (a mechanism, …) is simply a bad candidate.
        Ok(self
            .frequencies(&self.table_at(u))
            .map(|f| self.cost_of(&f))
            .unwrap_or(f64::MAX))
    }
}

/// Fits `params` of the model file at `path` to `measured` frequencies (Hz, modes 1, 2, …).
pub fn update(path: &Path, params: &[Parameter], measured: &[f64]) -> Result<UpdateOutcome> {
    let file = path.display().to_string();
    let text = read_input(path, "model file")?;
    let table: toml::Table = parse_toml(&text, &file)?;
    let structure = table.get("structure").ok_or_else(|| {
        Error::Input(InputError::new(
            &file,
            "structure",
            "(missing)",
            "a [structure] section",
        ))
    })?;
    if params.is_empty() {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--param",
            "(none)",
            "at least one parameter to fit",
        )));
    }
    if measured.is_empty() || measured.iter().any(|f| !(f.is_finite() && *f > 0.0)) {
        return Err(Error::Input(InputError::new(
            "(command line)",
            "--measured",
            format!("{measured:?}"),
            "positive measured frequencies (Hz)",
        )));
    }
    let segs: Vec<_> = params.iter().map(|p| segments(&p.path)).collect();
    let mut initial_values = Vec::new();
    for (p, s) in params.iter().zip(&segs) {
        let v = get_path(structure, s).ok_or_else(|| {
            Error::Input(InputError::new(
                &file,
                format!("structure.{}", p.path),
                "(not found)",
                "a numeric key of the model file to fit",
            ))
        })?;
        initial_values.push(v);
    }
    let fit = Fit {
        table: &table,
        params,
        segs,
        measured,
        path,
    };
    let u0: Vec<f64> = params
        .iter()
        .zip(&initial_values)
        .map(|(p, v)| (2.0 * ((v - p.lower) / (p.upper - p.lower)).clamp(0.0, 1.0) - 1.0).asin())
        .collect();
    let initial_frequencies = fit.frequencies(&fit.table_at(&u0))?;
    if initial_frequencies.len() < measured.len() {
        return Err(Error::Input(InputError::new(
            &file,
            "structure.modes",
            initial_frequencies.len(),
            format!(
                "at least as many modes as measured frequencies ({})",
                measured.len()
            ),
        )));
    }
    // Start inside the bounds (sin u = ±1 would sit on a bound where the map is flat).
    let u0: Vec<f64> = u0.iter().map(|u| u.clamp(-1.4, 1.4)).collect();
    let mut simplex = vec![u0.clone()];
    for k in 0..u0.len() {
        let mut v = u0.clone();
        v[k] += 0.3;
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-14)
        .map_err(|e| Error::Run(e.to_string()))?;
    let res = Executor::new(fit, solver)
        .configure(|s| s.max_iters(2000))
        .run()
        .map_err(|e| Error::Run(format!("model updating: {e}")))?;
    let state = res.state();
    let best = state.get_best_param().cloned().unwrap_or(u0);
    let iterations = state.get_iter();
    let fit = &res.problem.problem.as_ref().expect("problem");
    let values: Vec<f64> = (0..best.len()).map(|k| fit.value(k, best[k])).collect();
    let updated = fit.table_at(&best);
    let frequencies = fit.frequencies(&updated)?;
    Ok(UpdateOutcome {
        initial_values,
        values,
        cost: fit.cost_of(&frequencies),
        initial_frequencies,
        frequencies,
        iterations,
        updated,
    })
}

/// Markdown comparison table: mode, measured, model, difference (%), and optional extra
/// columns (e.g. another model's frequencies) before ours.
pub fn comparison_table(
    measured: &[f64],
    extra: &[(&str, &[f64])],
    ours_label: &str,
    ours: &[f64],
) -> String {
    let mut s = String::from("| mode | measured (Hz) |");
    for (name, _) in extra {
        s += &format!(" {name} (Hz) | diff. |");
    }
    s += &format!(" {ours_label} (Hz) | diff. |\n|---|---|");
    for _ in 0..=extra.len() {
        s += "---|---|";
    }
    s += "\n";
    for (i, m) in measured.iter().enumerate() {
        s += &format!("| {} | {:.3} |", i + 1, m);
        for (_, f) in extra {
            s += &format!(" {:.3} | {:+.1} % |", f[i], 100.0 * (f[i] - m) / m);
        }
        s += &format!(" {:.3} | {:+.1} % |\n", ours[i], 100.0 * (ours[i] - m) / m);
    }
    s
}
