//! Identification: the paper's Eq. (8) and model updating.

use crate::common::*;
use vbisweep::analysis::identify::{
    Boundary, Parameter, Specimen, frequency_from_modulus, modulus_from_frequency, update,
    wave_number,
};
use vbisweep::model::modal_model::{FeBeam, Restraint, Support};

#[test]
fn wave_numbers_are_the_tabulated_roots() {
    // Blevins, "Formulas for natural frequency and mode shape", table 8-1.
    let cf = [1.87510, 4.69409, 7.85476, 10.99554];
    let cc = [4.73004, 7.85320, 10.99561, 14.13717];
    for k in 1..=4 {
        assert!((wave_number(Boundary::ClampedFree, k) - cf[k - 1]).abs() < 1e-5);
        assert!((wave_number(Boundary::ClampedClamped, k) - cc[k - 1]).abs() < 1e-5);
        assert!((wave_number(Boundary::FreeFree, k) - cc[k - 1]).abs() < 1e-5);
        assert!(
            (wave_number(Boundary::SimplySupported, k) - k as f64 * std::f64::consts::PI).abs()
                < 1e-15
        );
    }
}

#[test]
fn eq8_round_trip_and_agreement_with_the_fe_beam() {
    // The paper's rail specimen properties, a 0.5 m specimen.
    let (area, inertia, density, length) = (28.0e-6, 207.0e-12, 8356.5, 0.5);
    for boundary in [
        Boundary::SimplySupported,
        Boundary::ClampedFree,
        Boundary::ClampedClamped,
        Boundary::FreeFree,
    ] {
        let s = Specimen {
            boundary,
            length,
            density,
            area,
            inertia,
        };
        for mode in 1..=3 {
            let f = frequency_from_modulus(&s, mode, 86.6e9);
            assert!(rel(modulus_from_frequency(&s, mode, f), 86.6e9) < 1e-12);
        }
    }
    // A second method: the FE beam with the same end conditions.
    let ei = 86.6e9 * inertia;
    let m = density * area;
    let fe = |left: (Restraint, Restraint), right: Option<(Restraint, Restraint)>| {
        let mut supports = vec![Support {
            x: 0.0,
            vertical: left.0,
            rotational: left.1,
        }];
        if let Some(r) = right {
            supports.push(Support {
                x: length,
                vertical: r.0,
                rotational: r.1,
            });
        }
        FeBeam {
            stiffness_factor: vbisweep::model::modal_model::StiffnessFactor::NONE,
            spans: vec![length],
            elements_per_span: 40,
            ei,
            mass_per_length: m,
            supports,
            springs: vec![],
            masses: vec![],
        }
        .modal_model(3)
        .unwrap()
    };
    use Restraint::{Fixed, Free};
    for (boundary, model) in [
        (
            Boundary::SimplySupported,
            fe((Fixed, Free), Some((Fixed, Free))),
        ),
        (Boundary::ClampedFree, fe((Fixed, Fixed), None)),
        (
            Boundary::ClampedClamped,
            fe((Fixed, Fixed), Some((Fixed, Fixed))),
        ),
    ] {
        let s = Specimen {
            boundary,
            length,
            density,
            area,
            inertia,
        };
        for mode in 1..=3 {
            let f_fe = model.omega[mode - 1] / (2.0 * std::f64::consts::PI);
            let e = modulus_from_frequency(&s, mode, f_fe);
            assert!(rel(e, 86.6e9) < 1e-5, "{boundary:?} mode {mode}: E = {e}");
        }
    }
}

const MODEL: &str = r#"
[structure]
kind = "beam"
modes = 8
spans = [0.9, 0.9, 0.9, 0.9]
elements_per_span = 8
section = { plate = { E = 183.4e9, width = 0.10167, thickness = 3.16e-3, density = 7699.8 }, rail = { E = 86.6e9, area = 28.0e-6, inertia = 207.0e-12, density = 8356.5 }, offset_ratio = OFFSET }
springs = [ { x = 0.45, k = K }, { x = 1.35, k = K }, { x = 2.25, k = K }, { x = 3.15, k = K } ]
masses = [ { x = 0.45, m = 0.05 }, { x = 1.35, m = 0.05 }, { x = 2.25, m = 0.05 }, { x = 3.15, m = 0.05 } ]
"#;

fn model_file(tag: &str, offset: f64, k: f64) -> std::path::PathBuf {
    let d = temp_dir(&format!("identify-{tag}"));
    let p = d.join("model.toml");
    std::fs::write(
        &p,
        MODEL
            .replace("OFFSET", &offset.to_string())
            .replace("K", &format!("{k:.1}")),
    )
    .unwrap();
    p
}

fn frequencies(path: &std::path::Path) -> Vec<f64> {
    let s = vbisweep::config::structure::structure_from_file(path).unwrap();
    s.modal_model
        .omega
        .iter()
        .map(|w| w / (2.0 * std::f64::consts::PI))
        .collect()
}

#[test]
fn model_updating_recovers_known_parameters_with_and_without_noise() {
    let truth = frequencies(&model_file("truth", 1.6, 12000.0));
    let start = model_file("start", 1.87, 8548.0);
    let params = [
        Parameter::parse("section.offset_ratio=1.0:3.0").unwrap(),
        Parameter::parse("springs[*].k=4000:20000").unwrap(),
    ];
    let exact = update(&start, &params, &truth).unwrap();
    assert!(
        rel(exact.values[0], 1.6) < 1e-4,
        "offset ratio {}",
        exact.values[0]
    );
    assert!(
        rel(exact.values[1], 12000.0) < 1e-3,
        "spring {}",
        exact.values[1]
    );
    assert!(exact.cost < 1e-12, "cost {}", exact.cost);
    // ±0.5 % deterministic "measurement noise": the fit stays close and no worse than the truth.
    let noise = [0.004, -0.005, 0.003, -0.002, 0.005, -0.004, 0.001, -0.003];
    let noisy: Vec<f64> = truth
        .iter()
        .zip(noise)
        .map(|(f, n)| f * (1.0 + n))
        .collect();
    let fit = update(&start, &params, &noisy).unwrap();
    assert!(
        rel(fit.values[0], 1.6) < 0.05,
        "offset ratio {}",
        fit.values[0]
    );
    assert!(
        rel(fit.values[1], 12000.0) < 0.25,
        "spring {}",
        fit.values[1]
    );
    let truth_cost: f64 = noise
        .iter()
        .map(|n| (1.0 / (1.0 + n) - 1.0f64).powi(2))
        .sum();
    assert!(
        fit.cost <= truth_cost * (1.0 + 1e-9),
        "{} vs {truth_cost}",
        fit.cost
    );
    // Bounds are kept.
    let tight = update(
        &start,
        &[Parameter::parse("section.offset_ratio=1.8:2.0").unwrap()],
        &truth,
    )
    .unwrap();
    assert!((1.8..=2.0).contains(&tight.values[0]));
}

#[test]
fn identify_commands_run_and_refuse_bad_values() {
    let out = vbisweep()
        .args([
            "identify",
            "modulus",
            "--boundary",
            "clamped-free",
            "--length",
            "0.5",
            "--density",
            "8356.5",
            "--area",
            "28e-6",
            "--inertia",
            "207e-12",
            "--frequency",
            "20",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("E = "));
    let out = vbisweep()
        .args([
            "identify",
            "modulus",
            "--boundary",
            "clamped-free",
            "--length",
            "-0.5",
            "--density",
            "8356.5",
            "--area",
            "28e-6",
            "--inertia",
            "207e-12",
            "--frequency",
            "20",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--length"));
    let start = model_file("cli", 1.87, 8548.0);
    let out = vbisweep()
        .args([
            "identify",
            "update",
            start.to_str().unwrap(),
            "--measured",
            "21,23",
            "--param",
            "section.nothing=1:2",
            "--out",
            "/tmp/never.toml",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("section.nothing"));
}

const PLATE: &str = r#"
[structure]
kind = "plate"
modes = 8
spans = [0.9, 0.9, 0.9, 0.9]
width = 0.10167
mesh = { per_span = 8, across = 4 }
plate = { E = 183.4e9, nu = 0.3, thickness = 3.16e-3, density = 7699.8 }
offset_ratio = OFFSET
rails = [ { E = 86.6e9, area = 28.0e-6, inertia = 207.0e-12, density = 8356.5 },
          { E = 86.6e9, area = 28.0e-6, inertia = 207.0e-12, density = 8356.5 } ]
springs = [ { x = 0.45, y = 0.0, k = K }, { x = 1.35, y = 0.0, k = K }, { x = 2.25, y = 0.0, k = K }, { x = 3.15, y = 0.0, k = K } ]
masses = [ { x = 0.45, y = 0.0, m = 0.05 }, { x = 1.35, y = 0.0, m = 0.05 }, { x = 2.25, y = 0.0, m = 0.05 }, { x = 3.15, y = 0.0, m = 0.05 } ]
"#;

#[test]
fn plate_model_updating_recovers_known_offset_and_springs() {
    // As the beam: frequencies of a plate with known offset ratio and spring stiffness are
    // the "measurements"; the fit from the paper's nominal values must find them.
    let file = |tag: &str, offset: f64, k: f64| {
        let d = temp_dir(&format!("identify-plate-{tag}"));
        let p = d.join("plate.toml");
        std::fs::write(
            &p,
            PLATE
                .replace("OFFSET", &offset.to_string())
                .replace("K", &format!("{k:.1}")),
        )
        .unwrap();
        p
    };
    let truth = frequencies(&file("truth", 1.6, 12000.0));
    let start = file("start", 1.87, 8548.0);
    let params = [
        Parameter::parse("offset_ratio=1.0:3.0").unwrap(),
        Parameter::parse("springs[*].k=4000:20000").unwrap(),
    ];
    let fit = update(&start, &params, &truth).unwrap();
    assert!(
        rel(fit.values[0], 1.6) < 1e-4,
        "offset ratio {}",
        fit.values[0]
    );
    assert!(
        rel(fit.values[1], 12000.0) < 1e-3,
        "spring {}",
        fit.values[1]
    );
}
