//! Trains of moving axle loads, the EN 1991-2 keys and the railway check, each against
//! something independent of the code under test: the single-force analytic series of
//! Fryba summed over the axles, the resonance speeds v = f₁ D / i of a regular train, the
//! closed-form frequencies of a two-span continuous beam, the CPU against the GPU.

use crate::common::*;
use std::f64::consts::PI;
use vbisweep::analysis::history::scenario_history;
use vbisweep::backend::gpu::Precision;
use vbisweep::backend::{Executor, run_sweep, run_sweep_on};
use vbisweep::config::Sweep;

pub(crate) const L: f64 = 10.0;
pub(crate) const EI: f64 = 1.0e7;
pub(crate) const M: f64 = 1000.0;

pub(crate) fn omega(i: usize) -> f64 {
    (i as f64 * PI / L).powi(2) * (EI / M).sqrt()
}

/// Writes a train file and a sweep using it into a fresh folder; returns the sweep.
pub(crate) fn train_sweep(tag: &str, axles: &[(f64, f64)], body: &str) -> Sweep {
    let dir = temp_dir(tag);
    let mut csv = String::from("offset,load\n");
    for (o, p) in axles {
        csv.push_str(&format!("{o},{p}\n"));
    }
    std::fs::write(dir.join("train.csv"), csv).unwrap();
    let path = dir.join("sweep.toml");
    std::fs::write(&path, body).unwrap();
    Sweep::from_file(&path).unwrap_or_else(|e| panic!("bad test sweep: {e}"))
}

pub(crate) fn simply_supported(modes: usize) -> String {
    format!(
        "[structure]\nkind = \"simply_supported\"\nlength = {L}\nEI = {EI}\nmass_per_length = {M}\nmodes = {modes}\n"
    )
}

/// Mid-span deflection of the undamped beam under one force P entering at t = 0 (Fryba).
pub(crate) fn fryba_w_mid(t: f64, v: f64, p: f64, modes: usize) -> f64 {
    if !(0.0..=L / v).contains(&t) {
        return 0.0;
    }
    let a = (2.0 / (M * L)).sqrt();
    (1..=modes)
        .map(|i| {
            let w = omega(i);
            let big = i as f64 * PI * v / L;
            let q = -p * a / (w * w - big * big) * ((big * t).sin() - big / w * (w * t).sin());
            a * (i as f64 * PI / 2.0).sin() * q
        })
        .sum()
}

#[test]
fn a_moving_force_train_is_the_superposition_of_single_force_series() {
    // Three unequal axles, all on the span before the first one leaves: until then the
    // response is the sum of three single-force series, each starting when its axle enters.
    let axles = [(0.0, 1.0e5), (2.5, 2.0e5), (6.0, 1.5e5)];
    let v = 23.0;
    let modes = 5;
    let text = format!(
        "{}[car]\nmodel = \"train\"\ntrain = \"train.csv\"\n[motion]\nspeed = {v}\n[solver]\ndt = 2e-5\n",
        simply_supported(modes)
    );
    let s = train_sweep("superposition", &axles, &text);
    let (h, metrics) = scenario_history(&s, 0).unwrap();
    let t_col = h.columns.iter().position(|c| c == "time").unwrap();
    let w_col = h.columns.iter().position(|c| c == "w_mid_1").unwrap();
    let (mut worst, mut peak) = (0.0_f64, 0.0_f64);
    for row in &h.rows {
        let t = row[t_col];
        if t > L / v {
            break;
        }
        let analytic: f64 = axles
            .iter()
            .map(|&(o, p)| fryba_w_mid(t - o / v, v, p, modes))
            .sum();
        worst = worst.max((row[w_col] - analytic).abs());
        peak = peak.max(analytic.abs());
    }
    assert!(peak > 0.0);
    assert!(
        worst / peak < 2e-4,
        "largest difference {:.3e} of the peak",
        worst / peak
    );
    // The axle loads are the contact forces the row reports.
    assert_eq!(metrics.min_contact_force, 1.0e5);
}

#[test]
fn a_regular_train_resonates_at_f1_d_over_i() {
    // 20 equal axles D = 15 m apart over a 10 m span (L/D away from the cancellation
    // ratios 1/2, 3/2): the DAF peaks where the axles arrive once (i = 1) or twice (i = 2)
    // per period of the first mode, v = f₁ D / i.
    let d = 15.0;
    let axles: Vec<(f64, f64)> = (0..20).map(|k| (k as f64 * d, 1.0e5)).collect();
    let f1 = omega(1) / (2.0 * PI);
    let v1 = f1 * d;
    let text = format!(
        "{}damping_ratio = 0.005\n[car]\nmodel = \"train\"\ntrain = \"train.csv\"\n[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 1e-3\n[sweep]\nspeed = {{ from = {}, to = {}, steps = 141 }}\n",
        simply_supported(3),
        0.35 * v1,
        1.2 * v1
    );
    let s = train_sweep("resonance", &axles, &text);
    let out = run_sweep(&s, 0).unwrap();
    let speeds = &out.batch.speed;
    let daf: Vec<f64> = out.results.iter().map(|r| r.daf(0)).collect();
    let peak_near = |v: f64| -> f64 {
        let (k, _) = speeds
            .iter()
            .zip(&daf)
            .enumerate()
            .filter(|(_, (s, _))| (**s - v).abs() < 0.15 * v)
            .max_by(|a, b| (a.1).1.total_cmp((b.1).1))
            .unwrap();
        speeds[k]
    };
    for i in [1.0, 2.0] {
        let v = v1 / i;
        let found = peak_near(v);
        assert!(
            rel(found, v) < 0.02,
            "i = {i}: peak at {found} m/s, expected {v}"
        );
    }
    // The first resonance is the strongest, and far above the static response.
    let best = daf.iter().cloned().fold(0.0, f64::max);
    assert!(rel(speeds[daf.iter().position(|&x| x == best).unwrap()], v1) < 0.02);
    assert!(best > 2.0, "resonant DAF {best}");
}

#[test]
fn two_span_beam_modes_and_the_en1991_cutoff() {
    // Two equal spans: antisymmetric modes are simply supported spans, λ = kπ; symmetric
    // ones are pinned–clamped spans, tan λ = tanh λ. f = λ² / (2π l²) · sqrt(EI/m).
    let (l, ei, m): (f64, f64, f64) = (20.0, 1.5e10, 15000.0);
    let text = |modes: &str| {
        format!(
            "[structure]\nkind = \"beam\"\nspans = [{l}, {l}]\nelements_per_span = 20\nsection = {{ EI = {ei}, mass_per_length = {m} }}\nmodes = {modes}\ndamping_ratio = {{ en1991 = \"steel_composite\", span = 10, additional = true }}\n[car]\nmodel = \"train\"\ntrain = \"HSLM-A1\"\n[motion]\nspeed_kmh = 300\n[solver]\ndt = 1e-3\n"
        )
    };
    let root = |lambda: f64| {
        let mut x: f64 = lambda;
        for _ in 0..50 {
            x -= (x.tan() - x.tanh()) / (1.0 / x.cos().powi(2) - 1.0 / x.cosh().powi(2));
        }
        x
    };
    let c = (ei / m).sqrt() / (2.0 * PI * l * l);
    let mut analytic = [
        PI.powi(2) * c,
        root(3.93).powi(2) * c,
        (2.0 * PI).powi(2) * c,
        root(7.07).powi(2) * c,
        (3.0 * PI).powi(2) * c,
        root(10.21).powi(2) * c,
    ];
    analytic.sort_by(f64::total_cmp);
    let s = sweep(&text("6"));
    for (k, w) in s.modal_model.omega.iter().enumerate() {
        let f = w / (2.0 * PI);
        assert!(
            rel(f, analytic[k]) < 1e-3,
            "mode {}: {f} vs {}",
            k + 1,
            analytic[k]
        );
    }
    // The EN cut-off: max(30 Hz, 1.5 f₁, f₃) keeps exactly the analytic modes below it.
    let cutoff = 30.0_f64.max(1.5 * analytic[0]).max(analytic[2]);
    let expected = analytic.iter().filter(|&&f| f <= cutoff).count();
    let s = sweep(&text("{ up_to_hz = \"en1991\" }"));
    assert_eq!(s.modal_model.modes(), expected);
    let s = sweep(&text("{ up_to_hz = 16 }"));
    assert_eq!(
        s.modal_model.modes(),
        analytic.iter().filter(|&&f| f <= 16.0).count()
    );
    // Table 6.6 steel, L = 10 m: 0.5 + 0.125 · 10 = 1.75 %, plus eq. (6.13)'s Δζ.
    let l10: f64 = 10.0;
    let dz = (0.0187 * l10 - 0.00064 * l10 * l10)
        / (1.0 - 0.0441 * l10 - 0.0044 * l10 * l10 + 0.000255 * l10.powi(3));
    assert!(rel(s.damping_ratio, (1.75 + dz) / 100.0) < 1e-12);
}

#[test]
fn the_gpu_runs_hslm_trains_as_the_cpu_does() {
    // Both integrators: the exact one (the default of trains) and Newmark.
    for integrator in ["exact", "newmark"] {
        gpu_runs_hslm_trains_as_the_cpu_does(integrator);
    }
}

fn gpu_runs_hslm_trains_as_the_cpu_does(integrator: &str) {
    let Some(g) = crate::gpu::open() else { return };
    let text = format!(
        "[structure]\nkind = \"beam\"\nspans = [20.0, 20.0]\nelements_per_span = 10\nsection = {{ EI = 1.5e10, mass_per_length = 15000.0 }}\nmodes = {{ up_to_hz = 30 }}\ndamping_ratio = 0.01\n[car]\nmodel = \"train\"\n[motion]\nend = \"rear_leaves\"\n[solver]\ndt = 2e-3\nintegrator = \"{integrator}\"\n[sweep]\ntrain = [\"HSLM-A1\", \"HSLM-A6\", \"HSLM-A10\"]\nspeed_kmh = [150, 250, 330, 400]\n[output]\nmonitor = [7.5]\n"
    );
    assert_gpu_agrees_with_the_cpu(&sweep(&text), g);
}

/// A two-span sweep of prescribed loads on the GPU against the CPU: f64 within 1e-9 in
/// every deflection, deck acceleration and mid-span moment (the DAF and the contact force
/// alike), f32 within 1e-3 in DAF and 1e-2 in deck acceleration.
pub(crate) fn assert_gpu_agrees_with_the_cpu(s: &Sweep, g: vbisweep::backend::gpu::Gpu) {
    let cpu = run_sweep(s, 0).unwrap().results;
    let mut exec = Executor::Gpu {
        gpu: Box::new(g),
        precision: Precision::F64,
    };
    let gpu64 = run_sweep_on(s, &exec).unwrap().results;
    assert_eq!(cpu.len(), gpu64.len());
    for (a, b) in cpu.iter().zip(&gpu64) {
        for (p, q) in a.metrics.max_down.iter().zip(&b.metrics.max_down) {
            assert!(rel(*p, *q) < 1e-9, "max_down {p} vs {q}");
        }
        for (p, q) in a
            .metrics
            .max_deck_accel
            .iter()
            .zip(&b.metrics.max_deck_accel)
        {
            assert!(rel(*p, *q) < 1e-9, "deck accel {p} vs {q}");
        }
        assert_eq!(a.metrics.min_contact_force, b.metrics.min_contact_force);
        assert_eq!(a.metrics.steps, b.metrics.steps);
        assert_eq!(a.daf(0), b.daf(0));
        assert_eq!(a.metrics.max_moment.len(), 2);
        for (p, q) in a.metrics.max_moment.iter().zip(&b.metrics.max_moment) {
            assert!(rel(*p, *q) < 1e-9, "max_moment {p} vs {q}");
        }
    }
    if let Executor::Gpu { precision, .. } = &mut exec {
        *precision = Precision::F32;
    }
    let gpu32 = run_sweep_on(s, &exec).unwrap().results;
    for (a, b) in cpu.iter().zip(&gpu32) {
        assert!(
            rel(a.daf(0), b.daf(0)) < 1e-3,
            "f32 DAF {} vs {}",
            b.daf(0),
            a.daf(0)
        );
        let (p, q) = (a.metrics.max_deck_accel[0], b.metrics.max_deck_accel[0]);
        assert!(rel(q, p) < 1e-2, "f32 deck accel {q} vs {p}");
    }
}

/// Mid-span moment EI w″ of the undamped simple span under one force P entering at t = 0:
/// the Fryba series of `fryba_w_mid` with φ″_i = −(iπ/L)² φ_i.
fn fryba_moment_mid(t: f64, v: f64, p: f64, modes: usize) -> f64 {
    if !(0.0..=L / v).contains(&t) {
        return 0.0;
    }
    let a = (2.0 / (M * L)).sqrt();
    (1..=modes)
        .map(|i| {
            let k = i as f64 * PI / L;
            let w = omega(i);
            let big = k * v;
            let q = -p * a / (w * w - big * big) * ((big * t).sin() - big / w * (w * t).sin());
            -EI * k * k * a * (i as f64 * PI / 2.0).sin() * q
        })
        .sum()
}

/// The static correction of the first `modes` sine modes' mid-span moment for a downward
/// force P at x: P (IL(x) − Σ_i (2L/(iπ)²) sin(iπ/2) sin(iπx/L)), IL(x) = min(x, L − x)/2 —
/// the moment of the modes left out, quasi-statically (the truncated Fourier series of the
/// triangle).
fn static_correction_mid(x: f64, p: f64, modes: usize) -> f64 {
    if !(0.0..=L).contains(&x) {
        return 0.0;
    }
    let modal: f64 = (1..=modes)
        .map(|i| {
            let k = i as f64 * PI;
            2.0 * L / (k * k) * (k / 2.0).sin() * (k * x / L).sin()
        })
        .sum();
    p * (0.5 * x.min(L - x) - modal)
}

#[test]
fn the_mid_span_moment_of_a_moving_force_is_the_corrected_fryba_series_and_converges() {
    // One force over a simple span. The engine's moment is the retained modes' plus their
    // static correction: it equals, at every step, the analytic modal series with the same
    // modes plus the closed-form correction, and its maximum is within 5e-4 of the series
    // with 400 modes (converged: 1.4e-4 measured), which 5 modes alone miss by 1.2 %.
    let (v, p, modes) = (17.0, 1.0e5, 5);
    // The series is the crossing's: no free vibration after it.
    let text = format!(
        "{}[car]\nmodel = \"train\"\ntrain = \"train.csv\"\n[motion]\nspeed = {v}\nfree_vibration = 0\n[solver]\ndt = 2e-5\n",
        simply_supported(modes)
    );
    let s = train_sweep("moment", &[(0.0, p)], &text);
    let out = run_sweep(&s, 0).unwrap();
    let r = &out.results[0];
    let dt = 2e-5;
    let times: Vec<f64> = (0..=((L / v) / dt) as usize)
        .map(|k| k as f64 * dt)
        .collect();
    let corrected =
        |t: f64| fryba_moment_mid(t, v, p, modes) + static_correction_mid(v * t, p, modes);
    let analytic = times.iter().map(|&t| corrected(t)).fold(0.0, f64::max);
    let got = r.metrics.max_moment[0];
    assert!(rel(got, analytic) < 1e-4, "{got} vs {analytic} N·m");
    // And step by step in the history, while the force is on the span.
    let (h, _) = scenario_history(&s, 0).unwrap();
    let worst = h
        .series("time")
        .iter()
        .zip(h.series("moment_mid_1"))
        .filter(|(t, _)| **t <= L / v)
        .map(|(&t, m)| (m - corrected(t)).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-4 * analytic, "history: {worst} N·m off");
    // Converged: the series with 400 modes (each mode's dynamic response, no correction).
    let converged = times
        .iter()
        .map(|&t| fryba_moment_mid(t, v, p, 400))
        .fold(0.0, f64::max);
    let modes_only = times
        .iter()
        .map(|&t| fryba_moment_mid(t, v, p, modes))
        .fold(0.0, f64::max);
    assert!(
        rel(got, converged) < 5e-4,
        "{got} vs converged {converged} N·m"
    );
    assert!(rel(modes_only, converged) > 5.0 * rel(got, converged));
    // The static reference is the exact P L/4; the truncation the correction restores is
    // still reported: the closed form 1 − (8/π²) Σ_{odd i ≤ n} 1/i².
    assert!(
        rel(r.static_moment[0], p * L / 4.0) < 1e-6,
        "{}",
        r.static_moment[0]
    );
    let odd: f64 = (1..=modes).step_by(2).map(|i| 1.0 / (i * i) as f64).sum();
    let truncation = 1.0 - 8.0 / (PI * PI) * odd;
    assert!((s.moment_truncation[0] - truncation).abs() < 1e-12);
    // More modes, less truncation: 61 modes leave under 1 %.
    let many = train_sweep(
        "moment-61",
        &[(0.0, p)],
        &text.replace("modes = 5", "modes = 61"),
    );
    assert!(many.moment_truncation[0] > 0.0 && many.moment_truncation[0] < 0.01);
}

#[test]
fn a_two_span_beam_s_exact_mid_span_moment_is_13_pl_over_64() {
    // A point load at the centre of one of two equal continuous spans: M = 13 P L / 64
    // under the load (the classic three-moment result), whether the mid-span is a node of
    // the mesh or not.
    for elements in [10, 7] {
        let text = format!(
            "[structure]\nkind = \"beam\"\nspans = [8.0, 8.0]\nelements_per_span = {elements}\nsection = {{ EI = 1e8, mass_per_length = 1000.0 }}\nmodes = 4\n[car]\nmodel = \"force\"\nmass = 1000.0\n[motion]\nspeed = 10\n[solver]\ndt = 1e-3\n"
        );
        let s = sweep(&text);
        let b = s.modal_model.bending.as_ref().unwrap();
        for m in &b.unit_moment {
            assert!(
                rel(*m, 13.0 * 8.0 / 64.0) < 1e-9,
                "{elements} elements: {m}"
            );
        }
        // Four modes leave a truncation that the row reports.
        assert!(s.moment_truncation.iter().all(|t| *t > 0.01 && *t < 0.5));
    }
    // The plate has no beam moment: the columns stay empty.
    let plate = sweep(&format!(
        "{}{PAPER_CAR}[motion]\nspeed = 1.0\n[solver]\ndt = 5e-4\n",
        structure_from("plate-coarse.toml")
    ));
    assert!(plate.modal_model.bending.is_none() && plate.moment_truncation.is_empty());
}

/// The mid-span moment of span 1 of two equal continuous spans L under a unit downward force
/// at x (the three-moment equation): the simple span's moment plus half the support moment
/// M_B = −a (L² − a²) / (4 L²), a the force's distance from its span's outer support.
fn two_span_influence(l: f64, x: f64) -> f64 {
    let a = if x <= l { x } else { 2.0 * l - x };
    let support = -a * (l * l - a * a) / (4.0 * l * l);
    let simple = if x <= l { 0.5 * x.min(l - x) } else { 0.0 };
    simple + 0.5 * support
}

#[test]
fn the_mid_span_moment_influence_lines_are_exact() {
    use vbisweep::model::modal_model::{ModalModel, ModeShapes, ShapeEval};
    // The moments' residuals R_j = IL_j − Σ_i row_ji φ_i / ω_i² (what the static correction
    // adds): with the retained modes' share added back, the FE beam's influence lines (nodal
    // values and slopes from one static solve per side of each mid-span) against the
    // three-moment closed form, at points inside every kind of element (next to the
    // section, next to the middle support, the far span), odd and even meshes; and the
    // simple span's x/2.
    fn influence(model: &ModalModel, r: &[f64], phi: &[f64]) -> Vec<f64> {
        let n = model.modes();
        let rows = model.mid_span_moment_rows();
        (0..r.len())
            .map(|j| {
                r[j] + (0..n)
                    .map(|i| rows[j * n + i] * phi[i] / (model.omega[i] * model.omega[i]))
                    .sum::<f64>()
            })
            .collect()
    }
    let l = 8.0;
    for elements in [10, 7] {
        let text = format!(
            "[structure]\nkind = \"beam\"\nspans = [{l}, {l}]\nelements_per_span = {elements}\nsection = {{ EI = 1e8, mass_per_length = 1000.0 }}\nmodes = 4\n[car]\nmodel = \"force\"\nmass = 1000.0\n[motion]\nspeed = 10\n[solver]\ndt = 1e-3\n"
        );
        let s = sweep(&text);
        let model = &s.modal_model;
        let ModeShapes::Hermite(h) = &model.shapes else {
            panic!("FE shapes")
        };
        let (mut phi, mut slope, mut r) = (vec![0.0; 4], vec![0.0; 4], vec![0.0; 2]);
        for k in 0..=160 {
            let x = 2.0 * l * k as f64 / 160.0 + if k % 2 == 1 { 1e-3 } else { 0.0 };
            let x = x.min(2.0 * l);
            h.eval_residual::<false>(x, 0, &mut phi, &mut slope, &mut r);
            let il = influence(model, &r, &phi);
            let exact = two_span_influence(l, x);
            assert!(
                (il[0] - exact).abs() < 1e-10 * l,
                "{elements}: IL_1({x}) = {} vs {exact}",
                il[0]
            );
            // Span 2's line is span 1's mirrored.
            let mirror = two_span_influence(l, 2.0 * l - x);
            assert!(
                (il[1] - mirror).abs() < 1e-10 * l,
                "{elements}: IL_2({x}) = {} vs {mirror}",
                il[1]
            );
        }
        h.eval_residual::<false>(-0.5, 0, &mut phi, &mut slope, &mut r);
        assert_eq!(r, [0.0, 0.0]);
        // Fewer modes, a larger residual: it is recomputed for the modes kept.
        let two = model.truncated(2);
        let ModeShapes::Hermite(h2) = &two.shapes else {
            panic!("FE shapes")
        };
        let (mut phi2, mut slope2, mut r2) = (vec![0.0; 2], vec![0.0; 2], vec![0.0; 2]);
        h2.eval_residual::<false>(0.5 * l, 0, &mut phi2, &mut slope2, &mut r2);
        let il = influence(&two, &r2, &phi2);
        assert!((il[0] - two_span_influence(l, 0.5 * l)).abs() < 1e-10 * l);
    }
    let s = sweep(&format!(
        "{}[car]\nmodel = \"force\"\nmass = 1000.0\n[motion]\nspeed = 10\n[solver]\ndt = 1e-3\n",
        simply_supported(3)
    ));
    let ModeShapes::Sine(sine) = &s.modal_model.shapes else {
        panic!("sine shapes")
    };
    let (mut phi, mut slope, mut r) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 1]);
    for x in [0.0, 1.0, 4.9, 5.0, 7.5, 10.0] {
        sine.eval_residual::<false>(x, 0, &mut phi, &mut slope, &mut r);
        let il = influence(&s.modal_model, &r, &phi);
        assert!((il[0] - 0.5 * x.min(L - x)).abs() < 1e-12);
    }
}
