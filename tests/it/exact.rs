//! The exact integrator of prescribed loads (trains of axle loads, moving forces): each mode
//! advanced by its exact step for a load linear between samples, the load read from a
//! position table (a train's own; the unit force's, at each axle of a moving force).
//! Checked against the analytic series of one moving force (Fryba), against Newmark at a
//! very small step, by superposition of single axles, a moving force against the train
//! of its axles, and for its dt = "auto" rule and its refusals.
use crate::common::*;
use crate::railway::{L, fryba_w_mid, omega, simply_supported};
use std::f64::consts::PI;
use vbisweep::analysis::history::scenario_history;
use vbisweep::backend::run_sweep;
use vbisweep::config::{Integrator, Sweep};

/// A sweep over the railway tests' simple span (`modes` modes) with a train file of
/// `axles` (offset, load).
fn train_sweep(tag: &str, axles: &[(f64, f64)], modes: usize, body: &str) -> Sweep {
    let text = format!(
        "{}[car]\nmodel = \"train\"\ntrain = \"train.csv\"\n{body}",
        simply_supported(modes)
    );
    crate::railway::train_sweep(tag, axles, &text)
}

#[test]
fn one_moving_force_follows_the_fryba_series_to_a_millionth() {
    // Half the critical speed, five modes, no damping: at every step of the crossing the
    // mid-span deflection is the series' at that instant within 1e-6 of its peak. The
    // error is the load's sampling, ~(Ω_i dt)²/8 of mode i's load: 8e-7 for the first.
    // The force as a one-axle train file, and as `model = "force"` (the unit force's table
    // read at its axle, scaled by its weight).
    let v_cr = L * omega(1) / PI;
    let (v, p, modes, dt) = (0.5 * v_cr, 1.0e5, 5, 5e-4);
    let body = format!("[motion]\nspeed = {v}\nfree_vibration = 0\n[solver]\ndt = {dt}\n");
    let as_train = train_sweep("exact-fryba", &[(0.0, p)], modes, &body);
    let as_force = sweep(&format!(
        "{}[car]\nmodel = \"force\"\nmass = {}\ngravity = 10.0\n{body}",
        simply_supported(modes),
        p / 10.0
    ));
    // The largest error of a run's mid-span deflection while the force is on the span (the
    // series is the crossing's).
    let worst_of = |s: &Sweep| {
        let (h, _) = scenario_history(s, 0).unwrap();
        h.series("time")
            .iter()
            .zip(h.series("w_mid_1"))
            .filter(|(t, _)| **t <= L / v)
            .map(|(&t, w)| (w - fryba_w_mid(t, v, p, modes)).abs())
            .fold(0.0, f64::max)
    };
    for s in [as_train, as_force] {
        assert_eq!(s.settings.integrator, Integrator::Exact);
        let (h, _) = scenario_history(&s, 0).unwrap();
        let times = h.series("time");
        let peak = times
            .iter()
            .map(|&t| fryba_w_mid(t, v, p, modes).abs())
            .fold(0.0, f64::max);
        let worst = worst_of(&s);
        assert!(times.len() > 1000, "{} steps", times.len());
        assert!(worst < 1e-6 * peak, "{:e} of the peak off", worst / peak);
        // Halving dt divides the error by four (second order): the sampling, not a bias.
        let worst_fine = worst_of(&s.with_dt(dt / 2.0));
        let ratio = worst / worst_fine;
        assert!((3.0..5.0).contains(&ratio), "error ratio at dt/2: {ratio}");
    }
}

/// Every tracked deflection, moment and deck acceleration of two scenarios, side by side.
fn tracked_pairs<'a>(
    x: &'a vbisweep::metrics::ScenarioMetrics,
    y: &'a vbisweep::metrics::ScenarioMetrics,
) -> impl Iterator<Item = (&'a f64, &'a f64)> {
    x.max_down
        .iter()
        .zip(&y.max_down)
        .chain(x.max_moment.iter().zip(&y.max_moment))
        .chain(x.max_deck_accel.iter().zip(&y.max_deck_accel))
}

#[test]
fn a_moving_force_is_the_train_of_its_axles() {
    // `model = "force"` over axes of its mass and axle spacing (one table for them all,
    // read at each axle and scaled) against each scenario written as a train file of its
    // axles (a table of its own), on the damped two-span beam with its moments' static
    // correction. Both tables have nodes every ds = v dt / 2 = 15.5 mm: where the spacing
    // is a whole number of nodes (0, 3.1 m) the two read the same samples and agree to
    // rounding; elsewhere (2.5 m) each interpolates the rear axle's shapes between its own
    // nodes, and they differ by the tables' interpolation error, ~(π ds / 12 m)² / 8 = 1e-6.
    let structure = "[structure]\nkind = \"beam\"\nspans = [12.0, 12.0]\nelements_per_span = 8\nsection = { EI = 2.0e9, mass_per_length = 8000.0 }\nmodes = 4\ndamping_ratio = 0.02\n";
    let motion = "[motion]\nspeed = 31.0\nend = \"rear_leaves\"\nfree_vibration = 0.3\n[solver]\ndt = 1e-3\n";
    let (g, mass) = (9.81, 2.0e4);
    let spacings = [(0.0, 1e-12), (3.1, 1e-12), (2.5, 1e-5)];
    let force = sweep(&format!(
        "{structure}[car]\nmodel = \"force\"\nmass = {mass}\naxle_spacing = 3.0\n{motion}[sweep]\ncar_mass = [1.0e4, 2.5e4]\naxle_spacing = [0.0, 3.1, 2.5]\n"
    ));
    assert_eq!(force.settings.integrator, Integrator::Exact);
    let rows = run_sweep(&force, 0).unwrap().results;
    assert_eq!(rows.len(), 6);
    let mut k = 0;
    let mut worst_between = 0.0f64;
    for m in [1.0e4, 2.5e4] {
        for (a, tol) in spacings {
            let p = m * g;
            let axles: Vec<(f64, f64)> = if a == 0.0 {
                vec![(0.0, p)]
            } else {
                vec![(0.0, p / 2.0), (a, p / 2.0)]
            };
            let text =
                format!("{structure}[car]\nmodel = \"train\"\ntrain = \"train.csv\"\n{motion}");
            let train = crate::railway::train_sweep(&format!("exact-force-{k}"), &axles, &text);
            let expected = &run_sweep(&train, 0).unwrap().results[0];
            let (x, y) = (&rows[k].metrics, &expected.metrics);
            assert_eq!(x.steps, y.steps, "mass {m}, spacing {a}");
            for (u, w) in tracked_pairs(x, y) {
                assert!(rel(*u, *w) < tol, "mass {m}, spacing {a}: {u} vs {w}");
                if tol > 1e-12 {
                    worst_between = worst_between.max(rel(*u, *w));
                }
            }
            assert_eq!(x.max_moment.len(), 2);
            // The contact columns are the force's own axles.
            assert!(rel(x.min_contact_force, p / axles.len() as f64) < 1e-12);
            k += 1;
        }
    }
    // Off the nodes the difference is the interpolation's, not zero by accident.
    assert!(worst_between > 1e-9, "{worst_between:e}");
}

#[test]
fn a_moving_force_runs_alike_under_both_integrators() {
    // The same crossings under the exact step and under Newmark at a very small step: the
    // tables agree, and so do the histories' contact columns (the force's positions and
    // loads, the rail under it).
    let text = |integrator: &str, dt: f64| {
        format!(
            "{}damping_ratio = 0.01\n[car]\nmodel = \"force\"\nmass = 3000\naxle_spacing = 2.0\n[motion]\nfree_vibration = 0.5\n[solver]\ndt = {dt}\nintegrator = \"{integrator}\"\n[sweep]\nspeed = [8.0, 23.0, 41.0]\n",
            simply_supported(4)
        )
    };
    let exact = sweep(&text("exact", 5e-4));
    let newmark = sweep(&text("newmark", 2e-5));
    assert_eq!(newmark.settings.integrator, Integrator::Newmark);
    let (a, b) = (
        run_sweep(&exact, 0).unwrap().results,
        run_sweep(&newmark, 0).unwrap().results,
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(
            rel(x.daf(0), y.daf(0)) < 1e-4,
            "{} vs {}",
            x.daf(0),
            y.daf(0)
        );
        assert!(rel(x.metrics.max_deck_accel[0], y.metrics.max_deck_accel[0]) < 1e-3);
        assert_eq!(x.metrics.min_contact_force, y.metrics.min_contact_force);
        assert_eq!(x.static_down, y.static_down);
    }
    let (he, _) = scenario_history(&exact, 1).unwrap();
    let (hn, _) = scenario_history(&newmark, 1).unwrap();
    assert_eq!(he.columns, hn.columns);
    // Newmark's steps are 25 to one exact step: compare at the exact step's times.
    let (te, tn) = (he.series("time"), hn.series("time"));
    let scale = hn
        .series("rail_w_1")
        .iter()
        .fold(0.0f64, |m, w| m.max(w.abs()));
    for col in ["x_1", "x_2", "contact_force_1", "rail_w_1", "rail_w_2"] {
        let (e, n) = (he.series(col), hn.series(col));
        for (j, t) in te.iter().enumerate().step_by(37) {
            let k = (t / 2e-5).round() as usize;
            assert!((tn[k] - t).abs() < 1e-9);
            let tol = if col.starts_with("rail_w") {
                1e-4 * scale
            } else {
                1e-9
            };
            assert!(
                (e[j] - n[k]).abs() <= tol,
                "{col} at t = {t}: {} vs {}",
                e[j],
                n[k]
            );
        }
    }
}

#[test]
fn a_train_is_its_axles_superposed() {
    // Two axles 40 steps' travel apart: the train's deflection is the first axle's alone
    // plus the second's alone, 40 steps later (the integrator and its tables are linear).
    let (v, dt, k) = (12.0, 1e-3, 40);
    let gap = v * dt * k as f64;
    // Each alone followed as long as in the train (the front axle k steps longer).
    let body = |free: f64| {
        format!(
            "[motion]\nspeed = {v}\nend = \"rear_leaves\"\nfree_vibration = {free}\n[solver]\ndt = {dt}\n"
        )
    };
    let both = train_sweep("exact-both", &[(0.0, 8e4), (gap, 5e4)], 4, &body(0.5));
    let front = train_sweep("exact-front", &[(0.0, 8e4)], 4, &body(0.5 + gap / v));
    let rear = train_sweep("exact-rear", &[(0.0, 5e4)], 4, &body(0.5));
    let series = |s: &Sweep| scenario_history(s, 0).unwrap().0.series("w_mid_1");
    let (w, a, b) = (series(&both), series(&front), series(&rear));
    let peak = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mut worst = 0.0f64;
    for (j, &wj) in w.iter().enumerate() {
        let aj = a.get(j).copied().unwrap_or(0.0);
        let bj = if j >= k {
            b.get(j - k).copied().unwrap_or(0.0)
        } else {
            0.0
        };
        worst = worst.max((wj - aj - bj).abs());
    }
    assert!(w.len() > 1000);
    assert!(worst < 1e-9 * peak, "{:e} of the peak off", worst / peak);
}

#[test]
fn the_exact_step_agrees_with_newmark_at_a_very_small_step() {
    // HSLM trains over the damped two-span beam: the exact integrator at dt = "auto" (20
    // points a period of the highest mode, 1.7 ms) and at 50 µs against Newmark at 20 µs
    // (its error ~(ω dt)²/12 ≈ 1e-6 on the stiffest mode): the fine exact run within 1e-4,
    // the default within 1 %, in every deflection, moment and deck acceleration.
    let base = "[structure]\nkind = \"beam\"\nspans = [20.0, 20.0]\nelements_per_span = 10\nsection = { EI = 5.0e10, mass_per_length = 15000.0 }\nmodes = { up_to_hz = 30 }\ndamping_ratio = 0.01\n[car]\nmodel = \"train\"\n[motion]\nend = \"rear_leaves\"\n[sweep]\ntrain = [\"HSLM-A1\", \"HSLM-A7\"]\nspeed_kmh = [160, 290, 405]\n";
    let with = |solver: &str| sweep(&format!("{base}[solver]\n{solver}\n"));
    let auto = with("dt = \"auto\"");
    assert_eq!(auto.settings.integrator, Integrator::Exact);
    let fine = with("dt = 5e-5");
    let newmark = with("dt = 2e-5\nintegrator = \"newmark\"");
    assert_eq!(newmark.settings.integrator, Integrator::Newmark);
    let results = |s: &Sweep| run_sweep(s, 0).unwrap().results;
    let (a, f, n) = (results(&auto), results(&fine), results(&newmark));
    let values = |r: &vbisweep::metrics::ScenarioResult| -> Vec<f64> {
        let m = &r.metrics;
        m.max_down
            .iter()
            .chain(&m.max_deck_accel)
            .chain(&m.max_moment)
            .copied()
            .collect()
    };
    let (mut worst_fine, mut worst_auto) = (0.0f64, 0.0f64);
    for ((a, f), n) in a.iter().zip(&f).zip(&n) {
        for ((x, y), z) in values(a).iter().zip(values(f)).zip(values(n)) {
            worst_fine = worst_fine.max(rel(y, z));
            worst_auto = worst_auto.max(rel(*x, z));
        }
    }
    assert!(worst_fine < 1e-4, "exact at 50 µs: {worst_fine:e}");
    assert!(worst_auto < 1e-2, "exact at dt = auto: {worst_auto:e}");
    eprintln!("exact vs Newmark at 20 µs: {worst_fine:e} at 50 µs, {worst_auto:e} at auto");
}

#[test]
fn auto_dt_samples_the_highest_mode_twenty_times_a_period() {
    // Five modes of the simple span: f_5 = 25 f_1; each mode i has i half-waves, so the
    // load passes at v · 5 / 2L, below f_5 at these speeds.
    let s = train_sweep(
        "exact-auto",
        &[(0.0, 1e5)],
        5,
        "[motion]\nspeed = 20\n[solver]\ndt = \"auto\"\n",
    );
    let a = s.auto_dt.expect("dt = auto");
    let f5 = omega(5) / (2.0 * PI);
    assert!(rel(a.highest_frequency_hz, f5) < 1e-9, "{a:?}");
    assert_eq!(a.points_per_period, 20.0);
    assert!(rel(a.dt, 1.0 / (20.0 * f5)) < 1e-12);
    assert_eq!(
        vbisweep::config::timestep::half_waves(&s.modal_model),
        vec![1, 2, 3, 4, 5]
    );
    // A load passing faster than the highest mode vibrates governs: one mode, v/2L above f_1.
    let fast = train_sweep(
        "exact-fast",
        &[(0.0, 1e5)],
        1,
        &format!(
            "[motion]\nspeed = {}\n[solver]\ndt = \"auto\"\n",
            3.0 * L * omega(1) / PI
        ),
    );
    let a = fast.auto_dt.unwrap();
    assert_eq!(
        a.governed_by,
        vbisweep::config::timestep::Governing::LoadPassage
    );
    assert!(
        rel(a.highest_frequency_hz, 1.5 * omega(1) / PI) < 1e-9,
        "{a:?}"
    );
}

#[test]
fn the_exact_integrator_is_for_prescribed_loads_only() {
    let train = "[structure]\nkind = \"simply_supported\"\nlength = 10\nEI = 1e7\nmass_per_length = 1000\nmodes = 3\n[car]\nmodel = \"train\"\ntrain = \"HSLM-A1\"\n[motion]\nspeed = 50\n[solver]\ndt = 1e-3\n";
    assert_refused(&[
        (
            paper_car("iterative", "", "integrator = \"exact\"\n", "speed = [1.0]"),
            "solver.integrator",
        ),
        // Nor for a force: γ, β are Newmark's.
        (
            "[structure]\nkind = \"simply_supported\"\nlength = 10\nEI = 1e7\nmass_per_length = 1000\nmodes = 3\n[car]\nmodel = \"force\"\nmass = 500\n[motion]\nspeed = 5\n[solver]\ndt = 1e-3\nnewmark = { gamma = 0.5, beta = 0.25 }\n".to_string(),
            "solver.newmark",
        ),
        // Newmark's γ, β mean nothing to it.
        (
            format!("{train}newmark = {{ gamma = 0.5, beta = 0.25 }}\n"),
            "solver.newmark",
        ),
    ]);
    // With integrator = "newmark" they are taken.
    let s = sweep(&format!(
        "{train}integrator = \"newmark\"\nnewmark = {{ gamma = 0.6, beta = 0.3025 }}\n"
    ));
    assert_eq!(s.settings.newmark.gamma, 0.6);
}

#[test]
fn the_gpu_runs_moving_forces_exactly_as_the_cpu_does() {
    // One and two axles (the spacing axis gives both kernels), two masses, the moments'
    // static correction, as the HSLM trains are checked (railway.rs).
    let Some(g) = crate::gpu::open() else { return };
    let s = sweep(
        "[structure]\nkind = \"beam\"\nspans = [15.0, 15.0]\nelements_per_span = 8\nsection = { EI = 4.0e9, mass_per_length = 9000.0 }\nmodes = 3\ndamping_ratio = 0.015\n[car]\nmodel = \"force\"\nmass = 2.0e4\naxle_spacing = 3.0\n[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 2e-3\n[sweep]\naxle_spacing = [0.0, 4.0]\ncar_mass = [1.0e4, 3.0e4]\nspeed = [12.0, 35.0, 60.0]\n[output]\nmonitor = [5.0]\n",
    );
    assert_eq!(s.settings.integrator, Integrator::Exact);
    assert_eq!(s.scenario_count(), 12);
    crate::railway::assert_gpu_agrees_with_the_cpu(&s, g);
}

#[test]
fn moving_forces_run_alike_on_vector_and_scalar_instructions() {
    // The lockstep lanes, each its own taps on the one table, bit for bit on the CPU's vector
    // instructions and on scalar ones (one thread, refilled lanes: three crossing lengths).
    use vbisweep::backend::{CpuEngine, Executor, run_sweep_on};
    let s = sweep(&format!(
        "{}damping_ratio = 0.02\n[car]\nmodel = \"force\"\nmass = 5000\naxle_spacing = 2.0\n[motion]\nfree_vibration = 0.2\n[solver]\ndt = 1e-3\n[sweep]\naxle_spacing = [0.0, 1.5, 3.0]\ncar_mass = [2000, 6000, 9000]\nspeed = [9.0, 21.0, 40.0]\n",
        simply_supported(5)
    ));
    let on = |engine| {
        let out = run_sweep_on(&s, &Executor::Cpu { threads: 1, engine }).unwrap();
        assert!(out.backend.lockstep_efficiency.is_some(), "{engine:?}");
        out.results
    };
    let (a, b) = (on(CpuEngine::Scalar), on(CpuEngine::Lockstep));
    assert_eq!(a.len(), 27);
    for (x, y) in a.iter().zip(&b) {
        let (x, y) = (&x.metrics, &y.metrics);
        for (u, w) in tracked_pairs(x, y) {
            assert_eq!(u.to_bits(), w.to_bits(), "{u} vs {w}");
        }
        assert_eq!(x.min_contact_force.to_bits(), y.min_contact_force.to_bits());
        assert_eq!(x.steps, y.steps);
    }
}
