//! The vehicle library (quarter car, half car, rail vehicle, trains of them), each checked
//! against something independent of the code under test: the eigenvalues of mass and
//! stiffness matrices written out here by hand, the closed-form response of an undamped
//! quarter car to a cosine bump, the paper's car on its own stepper, the iterative against
//! the coupled method, and the crawl static reference at walking pace.

use crate::common::*;
use std::f64::consts::PI;
use vbisweep::analysis::history::scenario_history;
use vbisweep::batch::ScenarioBatch;
use vbisweep::batch::ScenarioInput;
use vbisweep::config::Sweep;
use vbisweep::metrics::ScenarioMetrics;
use vbisweep::model::sprung::SprungTrain;
use vbisweep::stepper::{TrackedPoints, lockstep};

/// Symmetric generalised eigenvalues of (K, diag M), as frequencies (Hz), ascending.
fn frequencies(k: &[Vec<f64>], m: &[f64]) -> Vec<f64> {
    let n = m.len();
    let a = nalgebra::DMatrix::from_fn(n, n, |i, j| k[i][j] / (m[i] * m[j]).sqrt());
    let mut l: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
    l.sort_by(f64::total_cmp);
    l.into_iter().map(|l| l.sqrt() / (2.0 * PI)).collect()
}

const BEAM: &str = "[structure]\nkind = \"simply_supported\"\nlength = 10.0\nEI = 1.0e9\nmass_per_length = 1000.0\nmodes = 4\n";

fn quarter_car(ms: f64, mu: f64, ks: f64, cs: f64, kt: f64) -> String {
    format!(
        "[car]\nmodel = \"quarter_car\"\nmass = {ms}\ncontact_stiffness = {kt}\n[car.suspension]\nunsprung_mass = {mu}\nstiffness = {ks}\ndamping = {cs}\n"
    )
}

/// A rail vehicle (`[car]` and `[car.suspension]`); `extra` adds `[car]` keys.
fn rail_vehicle(extra: &str) -> String {
    format!(
        "[car]\nmodel = \"rail_vehicle\"\nmass = 40000.0\npitch_inertia = 2.0e6\naxle_spacing = 2.5\ncontact_stiffness = 1.4e9\n{extra}\n[car.suspension]\nunsprung_mass = 1800.0\nstiffness = 2.4e6\ndamping = 2.0e4\nbogie_mass = 3000.0\nbogie_pitch_inertia = 3900.0\nbogie_spacing = 17.5\nsecondary_stiffness = 1.0e6\nsecondary_damping = 1.5e5\n"
    )
}

#[test]
fn a_quarter_car_on_rigid_ground_has_the_eigenvalues_of_its_two_by_two_system() {
    let (ms, mu, ks, kt) = (400.0, 40.0, 2.0e4, 2.0e5);
    let s = sweep(&format!(
        "{BEAM}{}[motion]\nspeed = 10\n[solver]\ndt = 1e-4\n",
        quarter_car(ms, mu, ks, 0.0, kt)
    ));
    let train = SprungTrain::new(&s.vehicle, &s.modal_model.rails);
    let got = train.rigid_ground_frequencies(0);
    // det(K − λM) = 0: ms mu λ² − (ms (ks + kt) + mu ks) λ + ks kt = 0.
    let (a, b, c) = (ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt);
    let disc = (b * b - 4.0 * a * c).sqrt();
    let want =
        [(-b - disc) / (2.0 * a), (-b + disc) / (2.0 * a)].map(|l: f64| l.sqrt() / (2.0 * PI));
    for (g, w) in got.iter().zip(want) {
        assert!(rel(*g, w) < 1e-12, "{g} vs {w}");
    }
    // The static wheel load is the whole weight.
    let loads = train.static_loads();
    assert!(rel(-loads.force[0], (ms + mu) * 9.81) < 1e-12);
}

#[test]
fn a_rail_vehicle_on_rigid_ground_has_the_eigenvalues_of_the_textbook_matrices() {
    let s = sweep(&format!(
        "{BEAM}{}[motion]\nspeed = 10\n[solver]\ndt = 1e-3\n",
        rail_vehicle("")
    ));
    let (mc, ic, mb, ib, mw) = (40000.0, 2.0e6, 3000.0, 3900.0, 1800.0);
    let (k1, k2, kw) = (2.4e6, 1.0e6, 1.4e9);
    let (lc, lb) = (17.5 / 2.0, 2.5 / 2.0);
    // [zc, θc, zb1, θb1, zb2, θb2, zw1, zw2, zw3, zw4], entries as the textbooks write them.
    let mut k = vec![vec![0.0; 10]; 10];
    k[0][0] = 2.0 * k2;
    k[1][1] = 2.0 * k2 * lc * lc;
    for (i, sign) in [(0, 1.0), (1, -1.0)] {
        let (zb, tb) = (2 + 2 * i, 3 + 2 * i);
        k[0][zb] = -k2;
        k[1][zb] = -sign * k2 * lc;
        k[zb][zb] = k2 + 2.0 * k1;
        k[tb][tb] = 2.0 * k1 * lb * lb;
        for (j, s2) in [(0, 1.0), (1, -1.0)] {
            let w = 6 + 2 * i + j;
            k[zb][w] = -k1;
            k[tb][w] = -s2 * k1 * lb;
            k[w][w] = k1 + 2.0 * kw;
        }
    }
    for i in 0..10 {
        for j in 0..i {
            if k[j][i] == 0.0 {
                k[j][i] = k[i][j];
            } else {
                k[i][j] = k[j][i];
            }
        }
    }
    let m = [mc, ic, mb, ib, mb, ib, mw, mw, mw, mw];
    let want = frequencies(&k, &m);
    let train = SprungTrain::new(&s.vehicle, &s.modal_model.rails);
    let got = train.rigid_ground_frequencies(0);
    assert_eq!(got.len(), 10);
    for (g, w) in got.iter().zip(&want) {
        assert!(rel(*g, *w) < 1e-9, "{g} vs {w} Hz");
    }
    // Body bounce near √(k_eq / m) of the springs in series, and a wheelset on its rails.
    assert!(want[0] > 0.5 && want[0] < 1.5, "{want:?}");
    // The four static wheelset loads are equal (a symmetric vehicle) and carry the weight.
    let loads = train.static_loads();
    let weight = (mc + 2.0 * mb + 4.0 * mw) * 9.81;
    let total: f64 = loads.force.iter().map(|f| -f).sum();
    assert!(rel(total, weight) < 1e-12);
    assert!(loads.force.iter().all(|f| rel(-f, weight / 4.0) < 1e-9));
}

/// Undamped SDOF η″ + ω²η = a (1 − cos Ωt) from rest: η and η̇.
fn one_minus_cos_response(a: f64, w: f64, big: f64, t: f64) -> (f64, f64) {
    let eta = a / (w * w) * (1.0 - (w * t).cos())
        - a / (w * w - big * big) * ((big * t).cos() - (w * t).cos());
    let rate = a / w * (w * t).sin()
        + a / (w * w - big * big) * (big * (big * t).sin() - w * (w * t).sin());
    (eta, rate)
}

#[test]
fn a_quarter_car_over_a_bump_follows_the_closed_form_and_then_vibrates_freely() {
    // An undamped quarter car at 10 m/s over a 1 m cosine bump of 1 cm on a beam so stiff
    // that it is rigid ground (its static sag is 10⁻¹² m): the response is the sum of the
    // two normal modes, each an undamped oscillator driven by k_t r(t) through the wheel.
    let (ms, mu, ks, kt) = (400.0, 40.0, 2.0e4, 2.0e5);
    let (v, x0, len, h) = (10.0, 2.0, 1.0, 0.01);
    let text = format!(
        "[structure]\nkind = \"simply_supported\"\nlength = 10.0\nEI = 1.0e14\nmass_per_length = 1000.0\nmodes = 1\n{}[track]\nbump = {{ start = {x0}, length = {len}, height = {h} }}\n[motion]\nspeed = {v}\n[solver]\ndt = 5e-5\nmethod = \"coupled\"\n",
        quarter_car(ms, mu, ks, 0.0, kt)
    );
    let s = sweep(&text);
    let (hist, metrics) = scenario_history(&s, 0).unwrap();
    assert_eq!(metrics.status().as_str(), "ok");
    // Normal modes of M = diag(ms, mu), K = [[ks, −ks], [−ks, ks + kt]], mass-normalised.
    let k = [[ks, -ks], [-ks, ks + kt]];
    let mut modes = Vec::new();
    let (a, b, c) = (ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt);
    let disc = (b * b - 4.0 * a * c).sqrt();
    for l in [(-b - disc) / (2.0 * a), (-b + disc) / (2.0 * a)] {
        // (K − λM) φ = 0, first row: (ks − λ ms) φ0 = ks φ1.
        let phi = [ks, ks - l * ms];
        let norm = (ms * phi[0] * phi[0] + mu * phi[1] * phi[1]).sqrt();
        modes.push((l.sqrt(), [phi[0] / norm, phi[1] / norm]));
    }
    let _ = k;
    let period = len / v;
    let big = 2.0 * PI / period;
    let t0 = x0 / v;
    let closed_form = |t: f64| -> [f64; 2] {
        let mut z = [0.0; 2];
        if t <= t0 {
            return z;
        }
        for &(w, phi) in &modes {
            let a = phi[1] * kt * 0.5 * h;
            let tau = t - t0;
            let eta = if tau <= period {
                one_minus_cos_response(a, w, big, tau).0
            } else {
                // Free vibration from the state at the end of the bump.
                let (e, r) = one_minus_cos_response(a, w, big, period);
                let s = tau - period;
                e * (w * s).cos() + r / w * (w * s).sin()
            };
            z[0] += phi[0] * eta;
            z[1] += phi[1] * eta;
        }
        z
    };
    let time = hist.series("time");
    let body = hist.series("body_heave");
    let wheel = hist.series("wheel_heave");
    let (body0, wheel0) = (body[0], wheel[0]);
    let (mut worst, mut peak) = ([0.0_f64; 2], [0.0_f64; 2]);
    let mut free_samples = 0;
    for k in 0..time.len() {
        let z = closed_form(time[k]);
        let got = [body[k] - body0, wheel[k] - wheel0];
        for d in 0..2 {
            worst[d] = worst[d].max((got[d] - z[d]).abs());
            peak[d] = peak[d].max(z[d].abs());
        }
        free_samples += usize::from(time[k] > t0 + period);
    }
    // Most of the record is the free response after the bump.
    assert!(
        free_samples > time.len() / 2,
        "{free_samples} of {}",
        time.len()
    );
    assert!(peak[0] > 0.3 * h && peak[1] > 0.3 * h, "{peak:?}");
    for d in 0..2 {
        // Newmark's period error at ω dt ≤ 0.004 over ~60 rad of the wheel hop: ~5·10⁻⁵.
        assert!(
            worst[d] < 2e-4 * peak[d],
            "DOF {d}: {} of {}",
            worst[d],
            peak[d]
        );
    }
}

/// One scenario in its lanes, unobserved.
fn alone(s: &Sweep, points: &TrackedPoints, input: &ScenarioInput) -> ScenarioMetrics {
    let run = lockstep::RunWith {
        vector: true,
        progress: &|_| {},
        watches: &mut [],
    };
    let inputs = std::slice::from_ref(input);
    let (m, _) =
        lockstep::run_lockstep(&s.modal_model, points, &s.settings, &[], inputs, &[0], run);
    m.into_iter().next().unwrap()
}

#[test]
fn the_paper_s_car_in_the_library_gives_its_old_numbers() {
    // The single rigid car has its own ≤ 4-contact lanes; the library's general ones, given
    // the same car as bodies and wheels, must reproduce it. The two factor the same step
    // differently (a Schur complement in the forces there, the vehicle's inverse here), so
    // the coupled method agrees to rounding — amplified in the accelerations, which Newmark
    // takes as a0 (y1 − y0) with a0 = 1.6·10⁷ here; 1.5·10⁻⁹ seen) — and the iterative one
    // within 10× its tolerance of 10⁻⁸ (the same predictor and convergence test).
    for (method, tol) in [("coupled", 1e-8), ("iterative", 1e-7)] {
        for extra in ["", "damping = 30.0\n"] {
            let text = paper_car(
                method,
                extra,
                "",
                "speed = { from = 0.5, to = 3.0, steps = 3 }",
            );
            let s = sweep(&text);
            let points = TrackedPoints::new(&s.modal_model, &s.monitor);
            let batch = ScenarioBatch::from_sweep(&s, 0..s.scenario_count());
            for j in 0..batch.len() {
                let input = batch.input(&s, j);
                let own = alone(&s, &points, &input);
                // The same car as the sprung vehicles' bodies and wheels.
                let mut as_bodies = input.clone();
                let train = SprungTrain::new(&input.vehicle, &s.modal_model.rails);
                as_bodies.sprung = Some(train);
                let lib = alone(&s, &points, &as_bodies);
                let pairs = [
                    (own.max_down[0], lib.max_down[0]),
                    (own.min_contact_force, lib.min_contact_force),
                    (own.max_car_accel, lib.max_car_accel),
                    (own.max_deck_accel[0], lib.max_deck_accel[0]),
                    (own.max_car_disp_change, lib.max_car_disp_change),
                ];
                for (k, (a, b)) in pairs.iter().enumerate() {
                    assert!(
                        rel(*b, *a) < tol,
                        "{method} {extra:?} scenario {j} metric {k}: {b} vs {a}"
                    );
                }
                assert_eq!(own.steps, lib.steps);
                assert_eq!(own.unconverged_steps, lib.unconverged_steps);
                if method == "coupled" {
                    assert_eq!(own.total_iterations, lib.total_iterations);
                }
            }
        }
    }
}

#[test]
fn a_train_of_rail_vehicles_gives_the_same_answer_coupled_and_iterative() {
    let body = |method: &str| {
        format!(
            "[structure]\nkind = \"beam\"\nmodes = {{ up_to_hz = 30 }}\nspans = [20.0, 20.0]\nelements_per_span = 20\nsection = {{ EI = 5.0e10, mass_per_length = 15000.0 }}\ndamping_ratio = 0.01\n{}[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 1e-3\nmethod = \"{method}\"\ntolerance = 1e-10\n[sweep]\nspeed_kmh = [160, 300, 380]\n",
            rail_vehicle("vehicles = 4\nvehicle_spacing = 25.0\n")
        )
    };
    let (s, coupled) = run(&body("coupled"));
    let (_, iterative) = run(&body("iterative"));
    for (c, i) in coupled.iter().zip(&iterative) {
        assert_eq!(c.metrics.status().as_str(), "ok");
        assert_eq!(i.metrics.status().as_str(), "ok");
        assert_eq!(c.static_down, i.static_down);
        for span in 0..2 {
            assert!(rel(i.metrics.max_down[span], c.metrics.max_down[span]) < 1e-8);
            assert!(
                rel(
                    i.metrics.max_deck_accel[span],
                    c.metrics.max_deck_accel[span]
                ) < 1e-6
            );
        }
        assert!(rel(i.metrics.min_contact_force, c.metrics.min_contact_force) < 1e-8);
        assert!(rel(i.metrics.max_car_accel, c.metrics.max_car_accel) < 1e-6);
        assert!(i.metrics.mean_iterations() > 1.5);
    }
    // 16 axles in all, four per vehicle, 130.5 kN each.
    let train = SprungTrain::new(&s.vehicle, &s.modal_model.rails);
    assert_eq!(train.contacts(), 16);
    assert!((train.length() - (3.0 * 25.0 + 17.5 + 2.5)).abs() < 1e-12);
}

#[test]
fn at_walking_pace_a_sprung_train_deflects_the_bridge_as_its_static_loads_crawling() {
    // At 0.5 m/s every dynamic effect has died out: the maximum deflection is the crawl
    // envelope of the static wheel loads (the DAF's reference), computed without stepping.
    let text = format!(
        "[structure]\nkind = \"simply_supported\"\nlength = 20.0\nEI = 5.0e10\nmass_per_length = 15000.0\nmodes = 3\ndamping_ratio = 0.02\n{}[motion]\nspeed = 0.5\n[solver]\ndt = 2e-3\nmethod = \"coupled\"\n",
        rail_vehicle("vehicles = 2\nvehicle_spacing = 24.0\n")
    );
    let (_, r) = run(&text);
    let daf = r[0].daf(0);
    assert!((daf - 1.0).abs() < 2e-3, "DAF {daf}");
}

#[test]
fn a_half_car_s_static_axle_loads_follow_its_geometry_and_it_crosses_cleanly() {
    // The CG mid-wheelbase: each axle carries half the body and its own unsprung mass.
    let text = format!(
        "{BEAM}[car]\nmodel = \"half_car\"\nmass = 1200.0\npitch_inertia = 1500.0\naxle_spacing = 2.6\ncontact_stiffness = 2.0e5\n[car.suspension]\nunsprung_mass = 40.0\nstiffness = 3.0e4\ndamping = 1500.0\n[motion]\nspeed = 15\n[solver]\ndt = 2e-4\n"
    );
    let s = sweep(&text);
    let train = SprungTrain::new(&s.vehicle, &s.modal_model.rails);
    let loads = train.static_loads();
    for f in &loads.force {
        assert!(rel(-f, (600.0 + 40.0) * 9.81) < 1e-12, "{f}");
    }
    assert_eq!(loads.offset, vec![0.0, 2.6]);
    let (_, r) = run(&text);
    assert_eq!(r[0].metrics.status().as_str(), "ok");
    assert!(r[0].daf(0) > 1.0 && r[0].daf(0) < 1.5, "{}", r[0].daf(0));
    // summary.json reports the vehicle's own frequencies and wheel load.
    let dir = temp_dir("half-car-cli");
    let path = dir.join("sweep.toml");
    std::fs::write(&path, &text).unwrap();
    run_cli(&path, &dir.join("out"), &[]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
            .unwrap();
    let derived = &summary["derived"];
    let f = derived["car_rigid_ground_frequencies_hz"]
        .as_array()
        .unwrap();
    assert_eq!(f.len(), 4);
    let want = train.rigid_ground_frequencies(0);
    for (a, b) in f.iter().zip(&want) {
        assert!(rel(a.as_f64().unwrap(), *b) < 1e-12);
    }
    let w = derived["static_wheel_load"].as_f64().unwrap();
    assert!(rel(w, 640.0 * 9.81) < 1e-12, "{w}");
}

#[test]
fn bad_vehicle_keys_name_the_key_and_what_was_expected() {
    let cases = [
        (
            format!(
                "{BEAM}[car]\nmodel = \"quarter_car\"\nmass = 400.0\ncontact_stiffness = 2e5\n"
            ),
            "car.suspension",
        ),
        (
            format!("{BEAM}{}", quarter_car(400.0, 40.0, -1.0, 0.0, 2e5)),
            "car.suspension.stiffness",
        ),
        (
            format!(
                "{BEAM}{}bogie_mass = 10.0\n",
                quarter_car(400.0, 40.0, 2e4, 0.0, 2e5)
            ),
            "car.suspension.bogie_mass",
        ),
        (
            format!("{BEAM}{}", rail_vehicle("vehicles = 3\n")),
            "car.vehicle_spacing",
        ),
        (
            format!(
                "{BEAM}{}",
                rail_vehicle("vehicles = 3\nvehicle_spacing = 10.0\n")
            ),
            "car.vehicle_spacing",
        ),
        (
            format!(
                "{BEAM}{}",
                rail_vehicle("vehicles = 26\nvehicle_spacing = 25.0\n")
            ),
            "car.vehicles",
        ),
        (
            format!("{BEAM}{}", rail_vehicle("contact = \"unilateral\"\n")),
            "car.contact",
        ),
        (
            format!("{BEAM}{PAPER_CAR}[car.suspension]\nstiffness = 1.0\n"),
            "car.suspension",
        ),
    ];
    for (body, key) in cases {
        let text = format!("{body}[motion]\nspeed = 10\n[solver]\ndt = 1e-3\n");
        let err = vbisweep::config::Sweep::from_str(&text, std::path::Path::new("bad.toml"))
            .expect_err(key);
        let msg = err.to_string();
        assert!(
            msg.contains(key) && msg.contains("bad.toml"),
            "{key}: {msg}"
        );
    }
}

#[test]
fn check_compares_a_sprung_vehicle_on_both_backends_from_the_command_line() {
    // `vbisweep check` runs the sweep on the CPU and the GPU kernel (f64 here) and exits 0
    // when they agree (tests/it/gpu_sprung.rs holds them to every column).
    if crate::gpu::open().is_none() {
        return;
    }
    let dir = temp_dir("sprung-gpu");
    let path = dir.join("sweep.toml");
    std::fs::write(
        &path,
        format!(
            "[structure]\nkind = \"beam\"\nspans = [10.0]\nelements_per_span = 10\nsection = {{ EI = 1.0e9, mass_per_length = 1000.0 }}\nmodes = 4\n{}[motion]\nspeed = 10\n[solver]\ndt = 1e-3\n[sweep]\nspeed = [8.0, 16.0]\n",
            quarter_car(400.0, 40.0, 2e4, 500.0, 2e5)
        ),
    )
    .unwrap();
    let out = vbisweep()
        .args(["check", path.to_str().unwrap(), "--precision", "f64"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{text}\n{err}");
    assert!(text.contains("max_car_accel"), "{text}");
    // It says what it is doing before the work.
    assert!(err.contains("check: running up to"), "{err}");
}

/// A rail vehicle as a consist's `[[vehicle]]` table (its front and extra keys first).
fn consist_member(head: &str, mass: f64, bogie_spacing: f64) -> String {
    format!(
        "[[vehicle]]\n{head}\nmodel = \"rail_vehicle\"\nmass = {mass}\npitch_inertia = 2.0e6\naxle_spacing = 2.5\ncontact_stiffness = 1.4e9\n[vehicle.suspension]\nunsprung_mass = 1800.0\nstiffness = 2.4e6\ndamping = 2.0e4\nbogie_mass = 3000.0\nbogie_pitch_inertia = 3900.0\nbogie_spacing = {bogie_spacing}\nsecondary_stiffness = 1.0e6\nsecondary_damping = 1.5e5\n"
    )
}

/// Writes a consist file and a sweep of it; returns the sweep's path.
fn consist_sweep(tag: &str, consist: &str, extra: &str) -> std::path::PathBuf {
    let dir = temp_dir(tag);
    std::fs::write(dir.join("consist.toml"), consist).unwrap();
    let path = dir.join("sweep.toml");
    std::fs::write(
        &path,
        format!("[structure]\nkind = \"beam\"\nmodes = {{ up_to_hz = 30 }}\nspans = [20.0, 20.0]\nelements_per_span = 20\nsection = {{ EI = 5.0e10, mass_per_length = 15000.0 }}\ndamping_ratio = 0.01\n[car]\nmodel = \"consist\"\nconsist = \"consist.toml\"\n[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 1e-3\nmethod = \"coupled\"\n[sweep]\nspeed_kmh = [200, 320]\n{extra}"),
    )
    .unwrap();
    path
}

#[test]
fn a_consist_of_repeated_vehicles_is_the_train_of_identical_ones() {
    // The same four coaches as a consist file (one table, repeat = 4) and as
    // car.vehicles = 4: the same train, the same numbers to the last bit.
    let path = consist_sweep(
        "consist-repeat",
        &consist_member("front = 0\nrepeat = 4\nspacing = 25.0", 40000.0, 17.5),
        "",
    );
    let a = vbisweep::config::Sweep::from_file(&path).unwrap();
    let b = sweep(&format!(
        "[structure]\nkind = \"beam\"\nmodes = {{ up_to_hz = 30 }}\nspans = [20.0, 20.0]\nelements_per_span = 20\nsection = {{ EI = 5.0e10, mass_per_length = 15000.0 }}\ndamping_ratio = 0.01\n{}[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 1e-3\nmethod = \"coupled\"\n[sweep]\nspeed_kmh = [200, 320]\n",
        rail_vehicle("vehicles = 4\nvehicle_spacing = 25.0\n")
    ));
    let ra = vbisweep::backend::run_sweep(&a, 0).unwrap().results;
    let rb = vbisweep::backend::run_sweep(&b, 0).unwrap().results;
    assert_eq!(ra, rb);
    // The consist file is part of the sweep's fingerprint.
    assert!(a.inputs.iter().any(|f| f.path.ends_with("consist.toml")));
}

#[test]
fn a_consist_of_different_vehicles_carries_each_one_s_weight_and_couples_alike() {
    // A heavy power car, two coaches (repeat) and a shorter coach: each vehicle's static
    // wheelset loads are its own weight / 4, and the coupled and iterative methods agree.
    let text = [
        consist_member("front = 0", 60000.0, 11.0),
        consist_member("front = 18.0\nrepeat = 2\nspacing = 24.0", 40000.0, 17.5),
        consist_member("front = 70.0", 30000.0, 14.0),
    ]
    .concat();
    let path = consist_sweep("consist-mixed", &text, "");
    let s = vbisweep::config::Sweep::from_file(&path).unwrap();
    let train = SprungTrain::new(&s.vehicle, &s.modal_model.rails);
    assert_eq!(train.vehicles.len(), 4);
    assert_eq!(train.contacts(), 16);
    let loads = train.static_loads();
    let unsprung = 2.0 * 3000.0 + 4.0 * 1800.0;
    for (v, body) in [60000.0, 40000.0, 40000.0, 30000.0].iter().enumerate() {
        for f in &loads.force[4 * v..4 * v + 4] {
            assert!(
                rel(-f, (body + unsprung) * 9.81 / 4.0) < 1e-9,
                "vehicle {v}: {f}"
            );
        }
    }
    assert_eq!(loads.offset[4], 18.0);
    assert!((loads.offset[8] - 42.0).abs() < 1e-12 && (loads.offset[12] - 70.0).abs() < 1e-12);
    let coupled = vbisweep::backend::run_sweep(&s, 0).unwrap().results;
    let it =
        vbisweep::config::Sweep::from_file(&consist_sweep("consist-mixed-it", &text, "")).unwrap();
    let mut it = it;
    it.settings.method = vbisweep::config::Method::Iterative;
    let iterative = vbisweep::backend::run_sweep(&it, 0).unwrap().results;
    for (c, i) in coupled.iter().zip(&iterative) {
        assert_eq!(c.metrics.status().as_str(), "ok");
        assert!(rel(i.metrics.max_down[0], c.metrics.max_down[0]) < 1e-6);
        assert!(rel(i.metrics.min_contact_force, c.metrics.min_contact_force) < 1e-6);
        assert!(c.daf(0) > 1.0);
    }
}

#[test]
fn a_bad_consist_names_its_file_the_vehicle_and_the_key() {
    let coach = |head: &str| consist_member(head, 40000.0, 17.5);
    let cases = [
        (coach("front = 1.0"), "vehicle[0].front"),
        (
            [coach("front = 0"), coach("front = 10.0")].concat(),
            "vehicle[1].front",
        ),
        (coach("front = 0\nvehicles = 2"), "vehicle[0].vehicles"),
        (coach("front = 0\nrepeat = 2"), "vehicle[0].spacing"),
        (
            coach("front = 0").replace("mass = 40000", "mass = -1"),
            "vehicle[0].mass",
        ),
        (
            coach("front = 0").replace("bogie_spacing", "bogie_spaceing"),
            "vehicle[0]",
        ),
        (
            "[[vehicle]]\nfront = 0\nmodel = \"force\"\nmass = 1.0\n".to_string(),
            "vehicle[0].model",
        ),
        ("nothing = 1\n".to_string(), "nothing"),
    ];
    for (text, key) in cases {
        let path = consist_sweep("consist-bad", &text, "");
        let err = vbisweep::config::Sweep::from_file(&path)
            .expect_err(key)
            .to_string();
        assert!(
            err.contains(key) && err.contains("consist.toml"),
            "{key}: {err}"
        );
    }
    // The sweep's own vehicle keys and axes are refused beside a consist.
    let path = consist_sweep("consist-axis", &coach("front = 0"), "mass = [1.0, 2.0]\n");
    let err = vbisweep::config::Sweep::from_file(&path)
        .expect_err("axis")
        .to_string();
    assert!(err.contains("sweep.mass"), "{err}");
}
