//! `model = "consist"`: a train of different vehicles from a TOML file (`car.consist`,
//! relative to the sweep file), read and hashed here. Each `[[vehicle]]` table takes the
//! keys of `[car]` for its own model (and `[vehicle.suspension]`), plus `front` (its front
//! axle's distance behind the first vehicle's, m) and optionally `repeat` and `spacing`
//! (that many identical vehicles, `spacing` apart).

use std::path::Path;

use super::{Files, RawCar, build_car, build_sprung, structure::InputFile};
use crate::error::InputError;
use crate::model::vehicle::{ContactLaw, VehicleKind, VehicleParams};

/// The consist's members in order (empty unless `car.model = "consist"`).
pub(super) fn resolve(
    car: &RawCar,
    file: &str,
    path: &Path,
    files: &dyn Files,
    inputs: &mut Vec<InputFile>,
) -> Result<&'static [(f64, VehicleParams)], InputError> {
    if car.model != VehicleKind::Consist {
        if let Some(c) = &car.consist {
            return Err(InputError::new(
                file,
                "car.consist",
                format!("{c:?}"),
                "no value: a consist file needs model = \"consist\"",
            ));
        }
        return Ok(&[]);
    }
    let name = car.consist.as_ref().ok_or_else(|| {
        InputError::new(
            file,
            "car.consist",
            "(missing)",
            "a consist file of [[vehicle]] tables",
        )
    })?;
    let cpath = path.parent().unwrap_or(Path::new(".")).join(name);
    let cfile = cpath.display().to_string();
    let text = files.read(&cpath).map_err(|e| {
        InputError::new(
            file,
            "car.consist",
            format!("{name:?}"),
            format!("a readable consist file ({e})"),
        )
    })?;
    inputs.push(InputFile::new(&cpath, text.as_bytes()));
    let table: toml::Table = toml::from_str(&text).map_err(|e| {
        InputError::new(
            &cfile,
            "(file)",
            "(toml)",
            e.to_string().trim_end().to_string(),
        )
    })?;
    if let Some(k) = table.keys().find(|k| *k != "vehicle") {
        return Err(InputError::new(
            &cfile,
            k,
            "(key)",
            "only [[vehicle]] tables",
        ));
    }
    let list = match table.get("vehicle") {
        Some(toml::Value::Array(a)) if !a.is_empty() => a,
        _ => {
            return Err(InputError::new(
                &cfile,
                "vehicle",
                "(missing)",
                "at least one [[vehicle]] table",
            ));
        }
    };
    let mut members = Vec::new();
    let mut axles = 0;
    let mut rear = f64::NEG_INFINITY;
    for (k, v) in list.iter().enumerate() {
        let key = |s: &str| format!("vehicle[{k}].{s}");
        let Some(t) = v.as_table() else {
            return Err(InputError::new(
                &cfile,
                format!("vehicle[{k}]"),
                v,
                "a table",
            ));
        };
        let mut t = t.clone();
        for taken in ["vehicles", "vehicle_spacing", "consist", "train"] {
            if t.contains_key(taken) {
                return Err(InputError::new(
                    &cfile,
                    key(taken),
                    "(key)",
                    "no value: a consist's vehicle repeats with `repeat` and `spacing`",
                ));
            }
        }
        let number = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
        let front = match t.remove("front") {
            Some(f) => match number(&f) {
                Some(x) if x.is_finite() && x >= 0.0 => x,
                _ => {
                    return Err(InputError::new(
                        &cfile,
                        key("front"),
                        f,
                        "a distance ≥ 0 (m)",
                    ));
                }
            },
            None => {
                return Err(InputError::new(
                    &cfile,
                    key("front"),
                    "(missing)",
                    "its front axle's distance behind the first vehicle's (m)",
                ));
            }
        };
        if k == 0 && front != 0.0 {
            return Err(InputError::new(
                &cfile,
                key("front"),
                front,
                "0 for the first vehicle",
            ));
        }
        if front <= rear {
            return Err(InputError::new(
                &cfile,
                key("front"),
                front,
                format!("a position behind the previous vehicle's last axle ({rear} m)"),
            ));
        }
        match t.remove("repeat") {
            None => {}
            Some(r) => match r.as_integer() {
                Some(n) if n >= 1 => {
                    t.insert("vehicles".into(), toml::Value::Integer(n));
                }
                _ => {
                    return Err(InputError::new(
                        &cfile,
                        key("repeat"),
                        r,
                        "a whole number ≥ 1",
                    ));
                }
            },
        }
        if let Some(s) = t.remove("spacing") {
            t.insert("vehicle_spacing".into(), s);
        }
        let raw: RawCar = toml::Value::Table(t)
            .try_into()
            .map_err(|e: toml::de::Error| {
                InputError::new(
                    &cfile,
                    format!("vehicle[{k}]"),
                    "(table)",
                    e.to_string().trim_end().to_string(),
                )
            })?;
        let rename = |mut e: InputError| {
            e.key = e
                .key
                .replace("car.vehicle_spacing", &key("spacing"))
                .replace("car.vehicles", &key("repeat"))
                .replacen("car.", &format!("vehicle[{k}]."), 1);
            e
        };
        if !(raw.model.is_sprung()
            || matches!(raw.model, VehicleKind::RigidCar | VehicleKind::Oscillator))
        {
            return Err(InputError::new(
                &cfile,
                key("model"),
                raw.model.as_str(),
                "quarter_car, half_car, rail_vehicle, rigid_car or oscillator",
            ));
        }
        let (mut member, contact, _) = build_car(&cfile, &raw, &[], &[]).map_err(rename)?;
        member.sprung = build_sprung(&cfile, &raw, &member, &[]).map_err(rename)?;
        if contact == ContactLaw::Unilateral {
            return Err(InputError::new(
                &cfile,
                key("contact"),
                "unilateral",
                "bilateral (the sprung stepper)",
            ));
        }
        let train = crate::model::sprung::SprungTrain::new(&member, &[0.0]);
        axles += train.contacts();
        if axles > crate::model::train::MAX_AXLES {
            return Err(InputError::new(
                &cfile,
                format!("vehicle[{k}]"),
                "(table)",
                format!(
                    "at most {} axles in the consist",
                    crate::model::train::MAX_AXLES
                ),
            ));
        }
        rear = front + train.length();
        members.push((front, member));
    }
    Ok(Box::leak(members.into_boxed_slice()))
}
