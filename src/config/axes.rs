//! Sweep axes: lists or ranges, expanded as a Cartesian product in file order,
//! last axis fastest. A scenario's id is its index in that order.

use crate::error::InputError;

/// The largest irregularity seed: 2^53, the largest integer every seed's f64 column holds
/// exactly.
pub const MAX_SEED: f64 = 9007199254740992.0;

/// The quantities a sweep can vary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisName {
    Speed,
    SpeedRatio,
    CarMass,
    MassRatio,
    AxleSpacing,
    SpanRatio,
    ContactStiffness,
    DampingRatio,
    LateralOffset,
    /// Speed in km/h (railway practice).
    SpeedKmh,
    /// The train of a `model = "train"` car: an index into the sweep's trains (the file
    /// names them: `train = "HSLM-A"` or a list of names and files).
    Train,
    /// The seed of the random track profile (`[track] roughness`): one road per value.
    IrregularitySeed,
    /// The stiffness factor of `[structure] damage`'s region (1: intact).
    DamageFactor,
    /// The factor on every element's modulus (temperature).
    ModulusFactor,
    /// `sweep.bridge`: the bridge's index in its file (each a modal model).
    Bridge,
}

impl AxisName {
    pub const ALL: [AxisName; 15] = [
        AxisName::Speed,
        AxisName::SpeedRatio,
        AxisName::CarMass,
        AxisName::MassRatio,
        AxisName::AxleSpacing,
        AxisName::SpanRatio,
        AxisName::ContactStiffness,
        AxisName::DampingRatio,
        AxisName::LateralOffset,
        AxisName::SpeedKmh,
        AxisName::Train,
        AxisName::IrregularitySeed,
        AxisName::DamageFactor,
        AxisName::ModulusFactor,
        AxisName::Bridge,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            AxisName::Speed => "speed",
            AxisName::SpeedRatio => "speed_ratio",
            AxisName::CarMass => "car_mass",
            AxisName::MassRatio => "mass_ratio",
            AxisName::AxleSpacing => "axle_spacing",
            AxisName::SpanRatio => "span_ratio",
            AxisName::ContactStiffness => "contact_stiffness",
            AxisName::DampingRatio => "damping_ratio",
            AxisName::LateralOffset => "lateral_offset",
            AxisName::SpeedKmh => "speed_kmh",
            AxisName::Train => "train",
            AxisName::IrregularitySeed => "irregularity_seed",
            AxisName::DamageFactor => "damage_factor",
            AxisName::ModulusFactor => "modulus_factor",
            AxisName::Bridge => "bridge",
        }
    }

    /// An axis of the structure's state: each of its values is a modal model of its own.
    pub fn is_structure_state(self) -> bool {
        matches!(
            self,
            AxisName::DamageFactor | AxisName::ModulusFactor | AxisName::Bridge
        )
    }

    pub fn parse(s: &str) -> Option<AxisName> {
        AxisName::ALL.into_iter().find(|a| a.as_str() == s)
    }

    /// Which physical quantity the axis sets (two axes of one quantity cannot be combined).
    pub fn quantity(self) -> &'static str {
        match self {
            AxisName::Speed | AxisName::SpeedRatio | AxisName::SpeedKmh => "speed",
            AxisName::CarMass | AxisName::MassRatio => "car mass",
            AxisName::AxleSpacing | AxisName::SpanRatio => "axle spacing",
            AxisName::ContactStiffness => "contact stiffness",
            AxisName::DampingRatio => "damping ratio",
            AxisName::LateralOffset => "lateral offset",
            AxisName::Train => "train",
            AxisName::IrregularitySeed => "irregularity seed",
            AxisName::DamageFactor => "damage factor",
            AxisName::ModulusFactor => "modulus factor",
            AxisName::Bridge => "bridge",
        }
    }

    /// Checks one value; returns what was expected on failure.
    fn check(self, v: f64) -> Result<(), &'static str> {
        if !v.is_finite() {
            return Err("a finite number");
        }
        match self {
            AxisName::DampingRatio if !(0.0..1.0).contains(&v) => Err("a damping ratio in [0, 1)"),
            AxisName::DampingRatio => Ok(()),
            // Either side of the track centre.
            AxisName::LateralOffset => Ok(()),
            AxisName::Train if v < 0.0 || v.fract() != 0.0 => Err("a train index"),
            AxisName::Train => Ok(()),
            AxisName::Bridge if v < 0.0 || v.fract() != 0.0 => Err("a bridge index"),
            AxisName::Bridge => Ok(()),
            AxisName::IrregularitySeed if v < 0.0 || v.fract() != 0.0 || v > MAX_SEED => {
                Err("an integer seed from 0 to 2^53")
            }
            AxisName::IrregularitySeed => Ok(()),
            // Zero axle spacing: both axles at one point (the moving-mass limit, Fig. 11).
            AxisName::AxleSpacing | AxisName::SpanRatio if v < 0.0 => Err("a number ≥ 0"),
            AxisName::AxleSpacing | AxisName::SpanRatio => Ok(()),
            _ if v <= 0.0 => Err("a positive number"),
            _ => Ok(()),
        }
    }
}

/// One axis with its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub name: AxisName,
    pub values: Values,
}

/// The values of an axis: a list, or a range computed when asked for, so that an axis of
/// any length costs no memory.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    List(Vec<f64>),
    /// `steps` values from `from` to `to` inclusive, evenly spaced (or in ratio with `log`).
    Range {
        from: f64,
        to: f64,
        steps: usize,
        log: bool,
    },
}

impl From<Vec<f64>> for Values {
    fn from(v: Vec<f64>) -> Values {
        Values::List(v)
    }
}

/// `v` rounded to 12 significant digits: a range of decimal inputs stays decimal
/// (0.015 + 15·0.005 is 0.09, not 0.09000000000000001), far below any physical resolution.
pub fn decimal(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v + 0.0;
    }
    format!("{v:.11e}").parse().unwrap_or(v)
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::List(v) => v.len(),
            Values::Range { steps, .. } => *steps,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `i` (0-based, i < len).
    pub fn get(&self, i: usize) -> f64 {
        match *self {
            Values::List(ref v) => v[i],
            Values::Range {
                from,
                to,
                steps,
                log,
            } => {
                if steps == 1 || i == 0 {
                    return from;
                }
                if i + 1 == steps {
                    return to;
                }
                let s = i as f64 / (steps - 1) as f64;
                decimal(if log {
                    (from.ln() + s * (to.ln() - from.ln())).exp()
                } else {
                    from + s * (to - from)
                })
            }
        }
    }

    pub fn first(&self) -> f64 {
        self.get(0)
    }

    pub fn last(&self) -> f64 {
        self.get(self.len() - 1)
    }

    pub fn iter(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }

    /// The smallest and largest value, without visiting a range's values (a range is
    /// monotone between its ends).
    pub fn min_max(&self) -> (f64, f64) {
        match self {
            Values::List(v) => v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                }),
            Values::Range { from, to, .. } => (from.min(*to), from.max(*to)),
        }
    }

    /// Every value (for axes known to be short: a boundary's scan, a plot's lines).
    pub fn to_vec(&self) -> Vec<f64> {
        self.iter().collect()
    }
}

/// Parses one `[sweep]` entry: a list of numbers, or `{ from, to, steps, scale = "linear" | "log" }`.
pub fn parse_axis(file: &str, key: &str, value: &toml::Value) -> Result<Axis, InputError> {
    let full = format!("sweep.{key}");
    let name = AxisName::parse(key).ok_or_else(|| {
        let names: Vec<_> = AxisName::ALL.iter().map(|a| a.as_str()).collect();
        InputError::new(
            file,
            &full,
            value,
            format!("an axis name, one of {}", names.join(", ")),
        )
    })?;
    let number = |k: &str, v: &toml::Value| -> Result<f64, InputError> {
        match v {
            toml::Value::Float(f) => Ok(*f),
            toml::Value::Integer(i) => Ok(*i as f64),
            _ => Err(InputError::new(file, k, v, "a number")),
        }
    };
    let values = match value {
        toml::Value::Array(items) => {
            if items.is_empty() {
                return Err(InputError::new(
                    file,
                    &full,
                    value,
                    "a non-empty list of values",
                ));
            }
            Values::List(
                items
                    .iter()
                    .enumerate()
                    .map(|(i, v)| number(&format!("{full}[{i}]"), v))
                    .collect::<Result<Vec<_>, _>>()?,
            )
        }
        // `irregularity_seed = { seeds = N }`: the seeds 1 … N.
        toml::Value::Table(t) if name == AxisName::IrregularitySeed => {
            let n = match (t.len(), t.get("seeds")) {
                (1, Some(toml::Value::Integer(n))) if *n >= 1 => *n,
                _ => {
                    return Err(InputError::new(
                        file,
                        &full,
                        value,
                        "{ seeds = N } (the seeds 1 … N, N ≥ 1) or a list of seeds",
                    ));
                }
            };
            Values::Range {
                from: 1.0,
                to: n as f64,
                steps: n as usize,
                log: false,
            }
        }
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !["from", "to", "steps", "scale"].contains(&k.as_str()) {
                    return Err(InputError::new(
                        file,
                        format!("{full}.{k}"),
                        &t[k],
                        "one of the keys from, to, steps, scale",
                    ));
                }
            }
            let get = |k: &str| {
                t.get(k).ok_or_else(|| {
                    InputError::new(file, format!("{full}.{k}"), "(missing)", "a value")
                })
            };
            let from = number(&format!("{full}.from"), get("from")?)?;
            let to = number(&format!("{full}.to"), get("to")?)?;
            let steps_v = get("steps")?;
            let steps = match steps_v {
                toml::Value::Integer(i) if *i >= 1 => *i as usize,
                _ => {
                    return Err(InputError::new(
                        file,
                        format!("{full}.steps"),
                        steps_v,
                        "an integer ≥ 1",
                    ));
                }
            };
            let log = match t.get("scale") {
                None => false,
                Some(toml::Value::String(s)) if s == "linear" => false,
                Some(toml::Value::String(s)) if s == "log" => true,
                Some(v) => {
                    return Err(InputError::new(
                        file,
                        format!("{full}.scale"),
                        v,
                        "\"linear\" or \"log\"",
                    ));
                }
            };
            if log && (from <= 0.0 || to <= 0.0) {
                return Err(InputError::new(
                    file,
                    &full,
                    value,
                    "positive from and to with scale = \"log\"",
                ));
            }
            if steps == 1 && to != from {
                return Err(InputError::new(
                    file,
                    format!("{full}.steps"),
                    1,
                    format!(
                        "steps ≥ 2 for a range from {from} to {to}, or from = to (a single value)"
                    ),
                ));
            }
            Values::Range {
                from,
                to,
                steps,
                log,
            }
        }
        _ => {
            return Err(InputError::new(
                file,
                &full,
                value,
                "a list of numbers or { from, to, steps }",
            ));
        }
    };
    // A range is checked at its ends (its values lie between them).
    let checked: Vec<(usize, f64)> = match &values {
        Values::List(v) => v.iter().copied().enumerate().collect(),
        Values::Range { steps, .. } => vec![(0, values.first()), (steps - 1, values.last())],
    };
    for (i, v) in checked {
        name.check(v)
            .map_err(|e| InputError::new(file, format!("{full}[{i}]"), v, e))?;
    }
    Ok(Axis { name, values })
}

/// `steps` values from `from` to `to` inclusive (one value: `from`).
pub fn range(from: f64, to: f64, steps: usize, log: bool) -> Vec<f64> {
    Values::Range {
        from,
        to,
        steps,
        log,
    }
    .to_vec()
}

/// Number of scenarios of a product of axes (None when it does not fit a `usize`).
pub fn checked_scenario_count(axes: &[Axis]) -> Option<usize> {
    axes.iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
}

/// Number of scenarios of a product of axes (validated to fit when the sweep was read).
pub fn scenario_count(axes: &[Axis]) -> usize {
    checked_scenario_count(axes).unwrap_or(usize::MAX)
}

/// The value index on each axis of scenario `id` (last axis fastest).
pub fn decompose(axes: &[Axis], mut id: usize, out: &mut Vec<usize>) {
    out.clear();
    out.resize(axes.len(), 0);
    for (k, a) in axes.iter().enumerate().rev() {
        let len = a.values.len();
        out[k] = id % len;
        id /= len;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_include_both_ends() {
        assert_eq!(range(1.0, 2.0, 1, false), vec![1.0]);
        let r = range(0.015, 0.15, 28, false);
        assert_eq!((r.len(), r[0], r[27]), (28, 0.015, 0.15));
        // Decimal inputs stay decimal.
        assert_eq!(r[15], 0.09);
        assert_eq!(r[26], 0.145);
        assert_eq!(decimal(-0.0).to_bits(), 0.0f64.to_bits());
        let l = range(1e2, 1e5, 4, true);
        for (a, b) in l.iter().zip([1e2, 1e3, 1e4, 1e5]) {
            assert!((a - b).abs() <= 1e-12 * b, "{a} vs {b}");
        }
    }

    #[test]
    fn ids_decompose_with_the_last_axis_fastest() {
        let axes = vec![
            Axis {
                name: AxisName::Speed,
                values: vec![1.0, 2.0, 3.0].into(),
            },
            Axis {
                name: AxisName::MassRatio,
                values: vec![0.1, 0.2].into(),
            },
        ];
        assert_eq!(scenario_count(&axes), 6);
        let mut idx = Vec::new();
        let seen: Vec<Vec<usize>> = (0..6)
            .map(|id| {
                decompose(&axes, id, &mut idx);
                idx.clone()
            })
            .collect();
        assert_eq!(
            seen,
            vec![
                vec![0, 0],
                vec![0, 1],
                vec![1, 0],
                vec![1, 1],
                vec![2, 0],
                vec![2, 1]
            ]
        );
    }

    #[test]
    fn axis_values_are_checked() {
        let v: toml::Value = toml::from_str::<toml::Table>("a = [1.0, -2.0]").unwrap()["a"].clone();
        let e = parse_axis("f.toml", "speed", &v).unwrap_err();
        assert_eq!((e.key.as_str(), e.value.as_str()), ("sweep.speed[1]", "-2"));
        let v: toml::Value = toml::from_str::<toml::Table>("a = [0.0]").unwrap()["a"].clone();
        assert!(parse_axis("f.toml", "span_ratio", &v).is_ok());
        assert!(parse_axis("f.toml", "speeed", &v).is_err());
        // One step from ≠ to is ambiguous, a range of any length costs nothing.
        let t: toml::Table = toml::from_str("a = { from = 1.0, to = 2.0, steps = 1 }").unwrap();
        let e = parse_axis("f.toml", "speed", &t["a"]).unwrap_err();
        assert_eq!(e.key, "sweep.speed.steps");
        let t: toml::Table =
            toml::from_str("a = { from = 1.0, to = 2.0, steps = 100000000000 }").unwrap();
        let a = parse_axis("f.toml", "speed", &t["a"]).unwrap();
        assert_eq!((a.values.len(), a.values.last()), (100_000_000_000, 2.0));
    }
}
