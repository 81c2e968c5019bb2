//! The structure states of a sweep: one modal model per combination of the
//! `damage_factor` and `modulus_factor` axes.

use super::*;

/// The most structure states (distinct modal models) one sweep may build.
pub const MAX_STRUCTURE_STATES: usize = super::bridges::MAX_BRIDGES;

/// Per combination of the `damage_factor` and `modulus_factor` axes, the sweep with the
/// modal model of that state (see `Sweep::states`).
pub(super) fn structure_states(
    sweep: &Sweep,
    raw: &RawStructure,
    file: &str,
    path: &Path,
    files: &dyn Files,
) -> Result<Vec<Sweep>> {
    let axes: Vec<&Axis> = sweep
        .axes
        .iter()
        .filter(|a| a.name.is_structure_state())
        .collect();
    if axes.is_empty() {
        return Ok(Vec::new());
    }
    let key = |a: &Axis| format!("sweep.{}", a.name.as_str());
    let bridges = axes.iter().any(|a| a.name == AxisName::Bridge);
    if bridges {
        // A bridge is a whole structure: nothing else varies it, and no axis is relative
        // to one structure.
        let relative = [
            AxisName::SpeedRatio,
            AxisName::MassRatio,
            AxisName::SpanRatio,
        ];
        if let Some(a) = sweep.axes.iter().find(|a| {
            relative.contains(&a.name)
                || (a.name.is_structure_state() && a.name != AxisName::Bridge)
        }) {
            return Err(Error::Input(InputError::new(
                file,
                key(a),
                "(axis)",
                "no such axis beside sweep.bridge (each bridge is its own structure: vary speed or speed_kmh, the trains, and the bridges)",
            )));
        }
    }
    for a in axes.iter().filter(|a| a.name != AxisName::Bridge) {
        if raw.kind == Some(structure::StructureKind::ModesFile)
            || (a.name == AxisName::DamageFactor
                && raw.kind == Some(structure::StructureKind::SimplySupported))
        {
            return Err(Error::Input(InputError::new(
                file,
                key(a),
                "(axis)",
                "a structure the engine builds: kind = \"beam\" or \"plate\" (a modulus factor also kind = \"simply_supported\")",
            )));
        }
        if a.name == AxisName::DamageFactor && raw.damage.is_none() {
            return Err(Error::Input(InputError::new(
                file,
                key(a),
                "(axis)",
                "a damaged region to scale: [structure] damage = { x0, x1, factor }",
            )));
        }
    }
    let count = axes.iter().map(|a| a.values.len()).product::<usize>();
    if count > MAX_STRUCTURE_STATES {
        return Err(Error::Input(InputError::new(
            file,
            "sweep",
            format!("{count} structure states"),
            format!(
                "at most {MAX_STRUCTURE_STATES} combinations of damage_factor, modulus_factor and bridges (each is a modal model)"
            ),
        )));
    }
    let mut states = Vec::with_capacity(count);
    let mut idx = vec![0; axes.len()];
    for k in 0..count {
        let mut rest = k;
        for (i, a) in axes.iter().enumerate().rev() {
            idx[i] = rest % a.values.len();
            rest /= a.values.len();
        }
        let mut r = raw.clone();
        for (a, &i) in axes.iter().zip(&idx) {
            let v = a.values.get(i);
            match a.name {
                AxisName::DamageFactor => {
                    if let Some(d) = r.damage.as_mut() {
                        d.factor = v;
                    }
                }
                AxisName::Bridge => {
                    r = super::bridges::structure_of(raw, &sweep.bridges[v as usize])
                }
                _ => r.modulus_factor = Some(v),
            }
        }
        let st = structure::build(r, path, files)?;
        let mut s = sweep.clone();
        s.states = Vec::new();
        s.moment_truncation = st.modal_model.moment_truncation();
        s.stiffness = st.stiffness;
        if bridges {
            bridge_state(&mut s, &st);
        }
        s.modal_model = st.modal_model;
        states.push(s);
    }
    Ok(states)
}

/// What else a bridge of its own changes in its state's sweep: its damping, its critical
/// speed (where the structure gave it) and, with dt = "auto", its own step by the sweep's
/// rule (so a short, stiff bridge does not set the step of the long ones).
fn bridge_state(s: &mut Sweep, st: &structure::Structure) {
    let model = &st.modal_model;
    s.damping_ratio = st.damping_ratio;
    if s.critical_speed_source == "2·l1·f1" {
        s.critical_speed = model.critical_speed();
    }
    if let Some(a) = s.auto_dt {
        let auto = match s.settings.integrator {
            Integrator::Exact => {
                crate::config::timestep::auto_dt_exact(model, s.fastest_speed, a.points_per_period)
            }
            // Trains of axle loads have no vehicle frequency: the structure's modes set it.
            Integrator::Newmark => {
                crate::config::timestep::auto_dt(model, &[], a.points_per_period)
            }
        };
        let nm = s.settings.newmark;
        s.settings.newmark = Newmark::new(nm.gamma, nm.beta, auto.dt);
        s.auto_dt = Some(auto);
    }
}
