//! Bridge states (`[structure] damage`, `modulus_factor` and their sweep axes): a damage
//! factor of 1 is the intact model bit for bit; a modulus factor scales every frequency by
//! its square root; the static deflection of a partly damaged simple span equals the
//! unit-load integral ∫ M m / EI(x) dx (evaluated here by Simpson's rule); the GPU runs
//! each state's model as the CPU does.

use crate::common::*;

/// A 40-element simple span of 4 m under one moving force at mid-span (`force` model) or
/// the paper's car; `extra` adds `[structure]` keys, `axes` the `[sweep]`.
fn span(extra: &str, car: &str, axes: &str) -> String {
    format!(
        "[structure]\nkind = \"beam\"\nmodes = 40\nspans = [4.0]\nelements_per_span = 40\nsection = {{ EI = 2000.0, mass_per_length = 10.0 }}\n{extra}\n{car}[motion]\nspeed = 2.0\n[solver]\nmethod = \"coupled\"\ndt = 5e-4\n[sweep]\n{axes}\n"
    )
}

const FORCE: &str = "[car]\nmodel = \"force\"\nmass = 10.0\n";

#[test]
fn a_damage_factor_of_one_is_the_intact_model_bit_for_bit() {
    // The region's ends on mesh nodes (every 0.1 m): the mesh is the intact one.
    let intact = span("", PAPER_CAR, "speed = [1.0, 2.0]");
    let damaged = span(
        "damage = { x0 = 1.0, x1 = 1.6, factor = 0.5 }",
        PAPER_CAR,
        "speed = [1.0, 2.0]\ndamage_factor = [1.0, 0.6]",
    );
    let (_, a) = run(&intact);
    let (s, b) = run(&damaged);
    assert_eq!(s.states.len(), 2);
    for v in 0..2 {
        let (x, y) = (&a[v], &b[2 * v]);
        assert_eq!(format!("{:?}", x.metrics), format!("{:?}", y.metrics));
        assert_eq!(x.static_down, y.static_down);
        // The damaged state deflects more.
        assert!(b[2 * v + 1].static_down[0] > 1.05 * y.static_down[0]);
    }
    // The same on the plate.
    let plate = |extra: &str, axes: &str| {
        format!(
            "{}{extra}\n{PAPER_CAR}roll_inertia = 0.004\n[motion]\nspeed = 1.05\n[solver]\nmethod = \"coupled\"\ndt = 5e-4\n[sweep]\nspeed = [1.5]\n{axes}\n",
            structure_from("plate-coarse.toml")
        )
    };
    let (_, a) = run(&plate("", ""));
    let (_, b) = run(&plate(
        "damage = { x0 = 0.9, x1 = 1.8, factor = 0.7 }",
        "damage_factor = [1.0, 0.7]",
    ));
    assert_eq!(format!("{:?}", a[0].metrics), format!("{:?}", b[0].metrics));
    assert!(
        b[1].static_down[1] > 1.02 * b[0].static_down[1],
        "{:?}",
        b[1].static_down
    );
}

#[test]
fn a_modulus_factor_scales_every_frequency_by_its_square_root() {
    for text in [
        span("", FORCE, "modulus_factor = [0.9, 1.0, 1.1]"),
        // The paper's plate without its springs (which a modulus does not scale).
        format!(
            "[structure]\nkind = \"plate\"\nmodes = 12\nspans = [0.9, 0.9, 0.9, 0.9]\nwidth = 0.10167\nmesh = {{ per_span = 10, across = 4 }}\nplate = {{ E = 183.4e9, nu = 0.3, thickness = 3.16e-3, density = 7699.8 }}\noffset_ratio = 1.87\ngauge = 0.05\nrails = [ {{ E = 86.6e9, area = 28.0e-6, inertia = 207.0e-12, density = 8356.5 }}, {{ E = 86.6e9, area = 28.0e-6, inertia = 207.0e-12, density = 8356.5 }} ]\n{PAPER_CAR}[motion]\nspeed = 1.05\n[solver]\ndt = 5e-4\n[sweep]\nmodulus_factor = [0.8, 1.0]\n"
        ),
    ] {
        let s = sweep(&text);
        let f: Vec<f64> = s.axes[0].values.iter().collect();
        let base = s
            .states
            .iter()
            .position(|st| st.stiffness.modulus == 1.0)
            .unwrap();
        for (k, st) in s.states.iter().enumerate() {
            for (w, w0) in st
                .modal_model
                .omega
                .iter()
                .zip(&s.states[base].modal_model.omega)
            {
                assert!(rel(*w, w0 * f[k].sqrt()) < 1e-9, "{w} vs {w0} × √{}", f[k]);
            }
        }
    }
}

#[test]
fn a_partly_damaged_span_deflects_as_the_unit_load_integral_says() {
    // One force P at mid-span of a simple span L with EI·f over [x0, x1]:
    // δ = ∫ M m / EI dx, M = P m, m(x) = x/2 left of L/2, (L − x)/2 right of it.
    let (l, ei, p) = (4.0, 2000.0, 10.0 * 9.81);
    let (x0, x1) = (1.3, 2.45);
    for f in [0.5, 0.8] {
        let text = span(
            &format!("damage = {{ x0 = {x0}, x1 = {x1}, factor = {f} }}"),
            FORCE,
            "speed = [1.0]",
        );
        let (_, r) = run(&text);
        let m = |x: f64| if x < 0.5 * l { 0.5 * x } else { 0.5 * (l - x) };
        let stiff = |x: f64| if (x0..=x1).contains(&x) { ei * f } else { ei };
        // Simpson on each smooth piece.
        let mut delta = 0.0;
        let cuts = [0.0, x0, 0.5 * l, x1, l];
        for w in cuts.windows(2) {
            let n = 2000;
            let h = (w[1] - w[0]) / n as f64;
            let g = |x: f64| p * m(x) * m(x) / stiff(x.clamp(w[0] + 1e-12, w[1] - 1e-12));
            let mut s = g(w[0] + 1e-12) + g(w[1] - 1e-12);
            for i in 1..n {
                s += g(w[0] + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
            }
            delta += s * h / 3.0;
        }
        // 40 modes: the truncation of a central point load's deflection is ~10⁻⁷.
        assert!(
            rel(r[0].static_down[0], delta) < 1e-5,
            "f = {f}: {} vs {delta}",
            r[0].static_down[0]
        );
    }
}

#[test]
fn bad_bridge_states_name_the_key() {
    let cases = [
        (span("damage = { x0 = 2.0, x1 = 1.0, factor = 0.5 }", FORCE, "speed = [1.0]"), "structure.damage.x1"),
        (span("damage = { x0 = 1.0, x1 = 2.0, factor = 0.0 }", FORCE, "speed = [1.0]"), "structure.damage.factor"),
        (span("modulus_factor = -1.0", FORCE, "speed = [1.0]"), "structure.modulus_factor"),
        (span("", FORCE, "damage_factor = [0.5]"), "sweep.damage_factor"),
        (span("", FORCE, "modulus_factor = [0.0]"), "sweep.modulus_factor[0]"),
        (
            "[structure]\nkind = \"simply_supported\"\nlength = 3.6\nEI = 241.4\nmass_per_length = 2.942\nmodes = 4\ndamage = { x0 = 1.0, x1 = 2.0, factor = 0.5 }\n[car]\nmodel = \"force\"\nmass = 4.0\n[motion]\nspeed = 1.0\n[solver]\ndt = 1e-3\n".to_string(),
            "structure.damage",
        ),
    ];
    assert_refused(&cases);
}

#[test]
fn the_gpu_runs_each_structure_state_as_the_cpu_does() {
    let Some(g) = crate::gpu::open() else { return };
    let text = span(
        "damage = { x0 = 1.0, x1 = 1.6, factor = 0.5 }",
        &format!("{PAPER_CAR}damping = 20.0\n"),
        "speed = [1.0, 2.5]\ndamage_factor = [1.0, 0.6]\nmodulus_factor = [0.9, 1.1]",
    );
    let (s, cpu) = run(&text);
    assert_eq!(s.states.len(), 4);
    let exec = vbisweep::backend::Executor::Gpu {
        gpu: Box::new(g),
        precision: vbisweep::backend::gpu::Precision::F64,
    };
    let gpu = vbisweep::backend::run_sweep_on(&s, &exec).unwrap().results;
    let ids: Vec<usize> = (0..cpu.len()).collect();
    let (diffs, flags) = vbisweep::analysis::check::compare(&ids, &cpu, &gpu, true);
    assert!(flags.is_empty(), "{flags:?}");
    for d in &diffs {
        // Accelerations: the car stepper's absolute coordinates (see roughness.rs).
        let tol = if d.quantity.contains("accel") {
            1e-5
        } else {
            1e-9
        };
        assert!(d.largest < tol, "{} differs by {}", d.quantity, d.largest);
    }
    // The states differ: every scenario's static reference is its own structure's.
    assert!(rel(cpu[0].static_down[0], cpu[2].static_down[0]) > 0.05);
}
