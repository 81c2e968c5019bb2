//! Which stepper runs a scenario: the car's, the sprung vehicles', the trains' or the
//! forces', monomorphised once per scenario for its shapes and coupling; and the
//! scenario's profile table.

use super::*;

/// Runs one scenario of any vehicle, choosing the monomorphised stepper for its
/// configuration: a train (`input.train`, its forces from `trains`, one per train of the
/// sweep) or the car.
pub fn run_vehicle<O: Observer>(
    model: &ModalModel,
    points: &TrackedPoints,
    trains: &[crate::model::train::TrainLoads],
    input: &ScenarioInput,
    settings: &SolverSettings,
    observer: &mut O,
) -> ScenarioMetrics {
    struct Visit<'a, O: Observer> {
        model: &'a ModalModel,
        points: &'a TrackedPoints,
        trains: &'a [crate::model::train::TrainLoads],
        input: &'a ScenarioInput,
        settings: &'a SolverSettings,
        observer: &'a mut O,
    }
    impl<O: Observer> ShapeVisitor for Visit<'_, O> {
        type Output = ScenarioMetrics;
        fn visit<S: ShapeEval>(self, shapes: &S) -> ScenarioMetrics {
            fn simulate<S: ShapeEval, C: Coupling, O: Observer>(
                model: &ModalModel,
                shapes: &S,
                points: &TrackedPoints,
                input: &ScenarioInput,
                settings: &SolverSettings,
                coupling: &C,
                observer: &mut O,
            ) -> ScenarioMetrics {
                // Dampers and profile: run-time flags of the time loop (`car::simulate`).
                let damped = input.car.damping.iter().any(|&c| c != 0.0);
                let table = profile_table(model, input, settings);
                crate::stepper::simulate(
                    model,
                    shapes,
                    table.as_ref(),
                    damped,
                    points,
                    input,
                    settings,
                    coupling,
                    observer,
                )
            }
            let Visit {
                model,
                points,
                trains,
                input,
                settings,
                observer,
            } = self;
            if let Some(k) = input.train {
                if let Some(table) = &trains[k].position_load {
                    return train::simulate_train_exact(
                        model, points, &trains[k], table, input, settings, observer,
                    );
                }
                return train::simulate_train(
                    model, shapes, points, &trains[k], input, settings, observer,
                );
            }
            if let Some(train) = &input.sprung {
                return simulate_sprung_vehicle(
                    model, shapes, points, input, train, settings, observer,
                );
            }
            let s = settings;
            let iterative = || iterative::Settings {
                tolerance: s.tolerance,
                floor: s.tolerance_floor,
                relaxation: s.relaxation,
                max_iterations: s.max_iterations,
            };
            let unilateral = s.contact == ContactLaw::Unilateral;
            if input.car.dofs == 0 {
                let p = Prescribed {
                    force: input.car.prescribed_force,
                };
                return simulate(model, shapes, points, input, s, &p, observer);
            }
            match (s.method, unilateral) {
                (Method::Iterative, false) => {
                    let c = iterative::Iterative::<false>(iterative());
                    simulate(model, shapes, points, input, s, &c, observer)
                }
                (Method::Iterative, true) => {
                    let c = iterative::Iterative::<true>(iterative());
                    simulate(model, shapes, points, input, s, &c, observer)
                }
                (Method::Coupled, false) => simulate(
                    model,
                    shapes,
                    points,
                    input,
                    s,
                    &coupled::Coupled::<false>,
                    observer,
                ),
                (Method::Coupled, true) => simulate(
                    model,
                    shapes,
                    points,
                    input,
                    s,
                    &coupled::Coupled::<true>,
                    observer,
                ),
            }
        }
    }
    with_shapes(
        model,
        Visit {
            model,
            points,
            trains,
            input,
            settings,
            observer,
        },
    )
}

/// Runs one scenario on the sprung stepper, whatever the vehicle: the library's general
/// path (`run_vehicle` sends the sprung members and trains of vehicles here; the single
/// rigid car and oscillator take their own ≤ 4-contact stepper, and this one reproduces it).
pub fn run_sprung<O: Observer>(
    model: &ModalModel,
    points: &TrackedPoints,
    input: &ScenarioInput,
    settings: &SolverSettings,
    observer: &mut O,
) -> ScenarioMetrics {
    struct Visit<'a, O: Observer> {
        model: &'a ModalModel,
        points: &'a TrackedPoints,
        input: &'a ScenarioInput,
        settings: &'a SolverSettings,
        observer: &'a mut O,
    }
    impl<O: Observer> ShapeVisitor for Visit<'_, O> {
        type Output = ScenarioMetrics;
        fn visit<S: ShapeEval>(self, shapes: &S) -> ScenarioMetrics {
            let v = self;
            // A single car or oscillator carries no sprung model (it has its own stepper):
            // built here for this path.
            let train = match &v.input.sprung {
                Some(t) => std::borrow::Cow::Borrowed(t),
                None => std::borrow::Cow::Owned(crate::model::sprung::SprungTrain::new(
                    &v.input.vehicle,
                    &v.model.rails,
                )),
            };
            let (p, i, s, o) = (v.points, v.input, v.settings, v.observer);
            simulate_sprung_vehicle(v.model, shapes, p, i, &train, s, o)
        }
    }
    let visit = Visit {
        model,
        points,
        input,
        settings,
        observer,
    };
    with_shapes(model, visit)
}

/// The sprung stepper, monomorphised for the method (dampers and the profile are run-time
/// flags of its time loop, as in `car::simulate`).
pub(super) fn simulate_sprung_vehicle<S: ShapeEval, O: Observer>(
    model: &ModalModel,
    shapes: &S,
    points: &TrackedPoints,
    input: &ScenarioInput,
    train: &crate::model::sprung::SprungTrain,
    settings: &SolverSettings,
    observer: &mut O,
) -> ScenarioMetrics {
    use sprung::simulate_sprung as run;
    let damped = train.contact_damping.iter().any(|&c| c != 0.0);
    let table = profile_table(model, input, settings);
    let (p, s, o, t, r) = (points, settings, observer, train, table.as_ref());
    match settings.method {
        Method::Coupled => run::<S, O, true>(model, shapes, r, damped, p, t, input, s, o),
        Method::Iterative => run::<S, O, false>(model, shapes, r, damped, p, t, input, s, o),
    }
}

/// The scenario's profile table over the wheels' whole path (front axle at v·t_end), once
/// per scenario; None on a smooth track.
pub fn profile_table(
    model: &ModalModel,
    input: &ScenarioInput,
    settings: &SolverSettings,
) -> Option<ProfileTable> {
    input.track.table(
        input.irregularity_seed,
        path_end(input, settings),
        model.rails.len(),
    )
}

/// The reals of [`profile_table`]'s data, without building it (the GPU sizes its buffer).
pub fn profile_table_reals(
    model: &ModalModel,
    input: &ScenarioInput,
    settings: &SolverSettings,
) -> usize {
    input
        .track
        .table_reals(path_end(input, settings), model.rails.len())
}

/// The front axle's position at the window's last step: the farthest any wheel gets.
pub fn path_end(input: &ScenarioInput, settings: &SolverSettings) -> f64 {
    input.speed * input.steps as f64 * settings.newmark.dt
}
