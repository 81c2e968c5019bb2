//! The `[solver]` section's parser: the coupling settings and the time step (chosen here
//! when "auto").

use super::*;

/// The `[solver]`: the coupling settings and the time step (chosen here when "auto").
#[allow(clippy::too_many_arguments)]
pub(super) fn build_solver(
    file: &str,
    r: &RawSolver,
    contact: ContactLaw,
    vehicle: &VehicleParams,
    axis_list: &[Axis],
    modal_model: &ModalModel,
    pitch_inertia_scaling: PitchInertiaScaling,
    v_max: f64,
) -> std::result::Result<(SolverSettings, Option<crate::config::timestep::AutoDt>), InputError> {
    // Prescribed loads (trains of axle loads, moving forces) take the exact step unless
    // told otherwise; interaction needs Newmark's implicit coupled step.
    let prescribed = matches!(vehicle.kind, VehicleKind::Train | VehicleKind::Force);
    let integrator = match r.integrator {
        None if prescribed => Integrator::Exact,
        None => Integrator::Newmark,
        Some(Integrator::Exact) if !prescribed => {
            return Err(InputError::new(
                file,
                "solver.integrator",
                "\"exact\"",
                "\"newmark\": the exact recurrence integrates prescribed loads only (car.model = \"train\" or \"force\"); a vehicle with DOFs is coupled to the structure inside Newmark's step",
            ));
        }
        Some(i) => i,
    };
    let auto_dt = match &r.dt {
        RawDt::Seconds(dt) => {
            check::positive(file, "solver.dt", *dt)?;
            not_used(
                file,
                "solver.points_per_period",
                &r.points_per_period,
                "it sets the rule of dt = \"auto\"",
            )?;
            None
        }
        RawDt::Word(w) if w == "auto" => {
            let ppp = match r.points_per_period {
                None if integrator == Integrator::Exact => {
                    crate::config::timestep::EXACT_POINTS_PER_PERIOD
                }
                None => crate::config::timestep::DEFAULT_POINTS_PER_PERIOD,
                Some(p) if p.is_finite() && p >= 2.0 => p,
                Some(p) => {
                    return Err(InputError::new(
                        file,
                        "solver.points_per_period",
                        p,
                        "a number of time steps per period ≥ 2",
                    ));
                }
            };
            let worst = worst_vehicles(vehicle, axis_list, modal_model, pitch_inertia_scaling);
            Some(if integrator == Integrator::Exact {
                crate::config::timestep::auto_dt_exact(modal_model, v_max, ppp)
            } else if vehicle.needs_sprung_stepper() {
                let trains: Vec<_> = worst
                    .iter()
                    .map(|p| crate::model::sprung::SprungTrain::new(p, &modal_model.rails))
                    .collect();
                crate::config::timestep::auto_dt_sprung(modal_model, &trains, ppp)
            } else {
                let cars: Vec<_> = worst
                    .iter()
                    .map(|p| crate::model::vehicle::Car::new(p, &modal_model.rails))
                    .collect();
                crate::config::timestep::auto_dt(modal_model, &cars, ppp)
            })
        }
        RawDt::Word(w) => {
            return Err(InputError::new(
                file,
                "solver.dt",
                format!("{w:?}"),
                "a time step in seconds, or \"auto\"",
            ));
        }
    };
    let dt = match (&r.dt, auto_dt) {
        (_, Some(a)) => a.dt,
        (RawDt::Seconds(dt), None) => *dt,
        (RawDt::Word(_), None) => unreachable!("checked above"),
    };
    if integrator == Integrator::Exact {
        not_used(
            file,
            "solver.newmark",
            &r.newmark,
            "the exact integrator has no γ, β (integrator = \"newmark\" takes them)",
        )?;
    }
    let newmark = match &r.newmark {
        None => Newmark::average_acceleration(dt),
        Some(nm) => Newmark::new(
            check::positive(file, "solver.newmark.gamma", nm.gamma)?,
            check::positive(file, "solver.newmark.beta", nm.beta)?,
            dt,
        ),
    };
    let relaxation = match r.relaxation {
        None => 1.0,
        Some(e) if e.is_finite() && e > 0.0 && e <= 1.0 => e,
        Some(e) => {
            return Err(InputError::new(
                file,
                "solver.relaxation",
                e,
                "a relaxation η in (0, 1]",
            ));
        }
    };
    let max_iterations = match r.max_iterations {
        None => 100,
        Some(0) => {
            return Err(InputError::new(
                file,
                "solver.max_iterations",
                0,
                "at least 1",
            ));
        }
        Some(k) => k,
    };
    let settings = SolverSettings {
        method: r.method.unwrap_or(Method::Iterative),
        contact,
        newmark,
        integrator,
        tolerance: match r.tolerance {
            None => 1e-8,
            Some(t) => check::positive(file, "solver.tolerance", t)?,
        },
        tolerance_floor: match r.tolerance_floor {
            None => 1e-6,
            Some(t) => check::non_negative(file, "solver.tolerance_floor", t)?,
        },
        relaxation,
        max_iterations,
    };

    Ok((settings, auto_dt))
}
