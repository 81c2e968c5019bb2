//! The plate model (`kind = "plate"`) against closed forms: the Lévy solution of a plate
//! simply supported on two opposite edges and free on the other two (bending and torsion
//! frequencies, narrow strip and wide plate, with mesh refinement), St Venant torsion of a
//! strip, a membrane patch test, the composite-beam formula for a plate with an offset
//! rail, and stiff rails approaching the beam model.

use vbisweep::model::modal_model::fe_plate::NODE_DOFS;
use vbisweep::model::modal_model::{
    FeBeam, FePlate, Longitudinal, ModalModel, PlateSection, RailSection,
};

use std::f64::consts::PI;

/// Lévy frequencies (rad/s) of a plate a × b, simply supported at x = 0, a and free at
/// y = ±b/2: the roots of the free-edge determinant for w = sin(mπx/a) Y(y), Y symmetric
/// (bending) or antisymmetric (torsion) in y, found by scanning ω and bisecting.
fn levy(a: f64, b: f64, p: &PlateSection, m: usize, symmetric: bool, omega_max: f64) -> Vec<f64> {
    let d = p.e * p.thickness.powi(3) / (12.0 * (1.0 - p.nu * p.nu));
    let rho_h = p.density * p.thickness;
    let nu = p.nu;
    let alpha = m as f64 * PI / a;
    let c = 0.5 * b;
    let det = |omega: f64| -> f64 {
        let k2 = (rho_h * omega * omega / d).sqrt();
        let s = (alpha * alpha + k2).sqrt();
        // First function: cosh(s y) (symmetric) or sinh(s y), divided by cosh(s c).
        let (th, ch) = ((s * c).tanh(), 1.0);
        let (f, f1, f2, f3) = if symmetric {
            (ch, s * th, s * s * ch, s.powi(3) * th)
        } else {
            (th, s * ch, s * s * th, s.powi(3) * ch)
        };
        // Second: hyperbolic (k² < α²) or trigonometric; the antisymmetric one divided by
        // t so the branch switch at t = 0 is not a spurious root.
        let (g, g1, g2, g3) = if k2 < alpha * alpha {
            let t = (alpha * alpha - k2).sqrt();
            let (sh, chh) = ((t * c).sinh(), (t * c).cosh());
            if symmetric {
                (chh, t * sh, t * t * chh, t.powi(3) * sh)
            } else {
                let st = if t > 0.0 { sh / t } else { c };
                (st, chh, t * sh, t * t * chh)
            }
        } else {
            let t = (k2 - alpha * alpha).sqrt();
            let (sn, cs) = ((t * c).sin(), (t * c).cos());
            if symmetric {
                (cs, -t * sn, -t * t * cs, t.powi(3) * sn)
            } else {
                let st = if t > 0.0 { sn / t } else { c };
                (st, cs, -t * sn, -t * t * cs)
            }
        };
        let moment = |y: f64, y2: f64| y2 - nu * alpha * alpha * y;
        let shear = |y1: f64, y3: f64| y3 - (2.0 - nu) * alpha * alpha * y1;
        moment(f, f2) * shear(g1, g3) - moment(g, g2) * shear(f1, f3)
    };
    let steps = 200_000;
    let mut roots = Vec::new();
    let mut prev = (1e-3, det(1e-3));
    for k in 1..=steps {
        let w = omega_max * k as f64 / steps as f64;
        let v = det(w);
        if v.signum() != prev.1.signum() {
            let (mut lo, mut hi) = (prev.0, w);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if det(mid).signum() == det(lo).signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            roots.push(0.5 * (lo + hi));
        }
        prev = (w, v);
    }
    roots
}

fn steel() -> PlateSection {
    PlateSection {
        e: 183.4e9,
        nu: 0.3,
        thickness: 3.16e-3,
        density: 7699.8,
    }
}

/// A bare single-span plate, the wheel lines on its edges.
fn bare_plate(a: f64, b: f64, per_span: usize, across: usize) -> FePlate {
    FePlate {
        stiffness_factor: vbisweep::model::modal_model::StiffnessFactor::NONE,
        spans: vec![a],
        width: b,
        per_span,
        across,
        plate: steel(),
        offset: 0.0,
        rails: vec![],
        wheel_lines: vec![-0.5 * b, 0.5 * b],
        springs: vec![],
        masses: vec![],
        longitudinal: Longitudinal::FirstSupport,
    }
}

/// The Lévy frequencies below `omega_max`, labelled, ascending.
fn levy_spectrum(a: f64, b: f64, omega_max: f64) -> Vec<(f64, &'static str)> {
    let mut all = Vec::new();
    for m in 1..=8 {
        for (sym, kind) in [(true, "bending"), (false, "torsion")] {
            all.extend(
                levy(a, b, &steel(), m, sym, omega_max)
                    .into_iter()
                    .map(|w| (w, kind)),
            );
        }
    }
    all.sort_by(|x, y| x.0.total_cmp(&y.0));
    all
}

fn max_relative_error(model: &ModalModel, reference: &[(f64, &str)], count: usize) -> f64 {
    (0..count)
        .map(|i| {
            assert_eq!(model.kinds[i], reference[i].1, "mode {} kind", i + 1);
            (model.omega[i] - reference[i].0).abs() / reference[i].0
        })
        .fold(0.0, f64::max)
}

#[test]
fn levy_narrow_strip_bending_and_torsion_converge() {
    // One span of the paper's plate: 0.9 m × 101.67 mm.
    let (a, b) = (0.9, 0.10167);
    let reference = levy_spectrum(a, b, 2.0 * PI * 3000.0);
    // The strip's spectrum holds bending (sin(mπx/a)) and torsion modes.
    let kinds: Vec<&str> = reference.iter().take(6).map(|r| r.1).collect();
    assert!(
        kinds.contains(&"bending") && kinds.contains(&"torsion"),
        "{kinds:?}"
    );
    let mut errors = Vec::new();
    for per_span in [6, 12, 24] {
        let model = bare_plate(a, b, per_span, 4).modal_model(6).unwrap();
        errors.push(max_relative_error(&model, &reference, 6));
    }
    // Seen: 1.3e-2, 8.7e-4, 5.8e-5 (the h⁴ of a conforming cubic element).
    assert!(errors[2] < 1e-4, "{errors:?}");
    assert!(
        errors[2] < errors[1] && errors[1] < errors[0],
        "no convergence: {errors:?}"
    );
}

#[test]
fn levy_wide_plate_converges() {
    // A square plate 1 m × 1 m: transverse (y) bending shapes matter here.
    let (a, b) = (1.0, 1.0);
    let reference = levy_spectrum(a, b, 2.0 * PI * 400.0);
    let mut errors = Vec::new();
    for n in [4, 8, 16] {
        let model = bare_plate(a, b, n, n).modal_model(6).unwrap();
        errors.push(max_relative_error(&model, &reference, 6));
    }
    // Seen: 4.2e-3, 2.9e-4, 2.0e-5.
    assert!(errors[2] < 1e-3, "{errors:?}");
    assert!(
        errors[2] < errors[1] && errors[1] < errors[0],
        "no convergence: {errors:?}"
    );
}

#[test]
fn st_venant_torsion_of_a_strip() {
    // A long thin strip: the first torsion mode is St Venant's, ω = (π/a) √(GJ / (ρ I_p))
    // with J = b h³/3 (Kirchhoff's free edges) and I_p = h b³/12; warping (bending of the
    // edges along x) adds O((π b / a)²), small for b/a = 1/40.
    let (a, b) = (2.0, 0.05);
    let p = steel();
    let g = p.e / (2.0 * (1.0 + p.nu));
    let j = b * p.thickness.powi(3) / 3.0;
    let ip = p.thickness * b.powi(3) / 12.0;
    let exact = PI / a * (g * j / (p.density * ip)).sqrt();
    let model = bare_plate(a, b, 20, 4).modal_model(12).unwrap();
    let i = model
        .kinds
        .iter()
        .position(|k| *k == "torsion")
        .expect("a torsion mode");
    let err = (model.omega[i] - exact).abs() / exact;
    assert!(
        err < 5e-3,
        "torsion {} vs St Venant {exact}: {err:e}",
        model.omega[i]
    );
}

#[test]
fn membrane_patch_test() {
    // Linear in-plane displacements imposed on the boundary of a distorted (non-uniform)
    // mesh: the interior nodes must follow them exactly (Q4 passes the patch test), with no
    // bending (w = 0) since the plate has no offset.
    let mut plate = bare_plate(1.0, 0.6, 3, 3);
    plate.spans = vec![0.3, 0.7];
    plate.rails = vec![rail(0.07, 1.0)];
    let asm = plate.assemble_unsupported().unwrap();
    let mesh = &asm.mesh;
    // Dense K over the free DOFs; the boundary's u, v imposed, the rest solved for.
    let n = asm.stiffness.n;
    let mut k = nalgebra::DMatrix::zeros(n, n);
    let mut col = vec![0.0; n];
    let mut unit = vec![0.0; n];
    for c in 0..n {
        unit.fill(0.0);
        unit[c] = 1.0;
        asm.stiffness.mul(&unit, &mut col);
        for r in 0..n {
            k[(r, c)] = col[r];
        }
    }
    let exact = |x: f64, y: f64| (1e-3 + 2e-3 * x - 1e-3 * y, -5e-4 + 3e-4 * x + 4e-3 * y);
    let (nx, ny) = (mesh.xs.len(), mesh.ys.len());
    let mut known = vec![None; n];
    for i in 0..nx {
        for j in 0..ny {
            let edge = i == 0 || j == 0 || i == nx - 1 || j == ny - 1;
            let (u, v) = exact(mesh.xs[i], mesh.ys[j]);
            let base = mesh.node(i, j) * NODE_DOFS;
            for (d, val) in [(0, u), (1, v)] {
                if let Some(f) = asm.free[base + d]
                    && edge
                {
                    known[f] = Some(val);
                }
            }
        }
    }
    let unknown: Vec<usize> = (0..n).filter(|&f| known[f].is_none()).collect();
    let kuu = nalgebra::DMatrix::from_fn(unknown.len(), unknown.len(), |r, c| {
        k[(unknown[r], unknown[c])]
    });
    let rhs = nalgebra::DVector::from_fn(unknown.len(), |r, _| {
        -(0..n)
            .filter_map(|c| known[c].map(|v| k[(unknown[r], c)] * v))
            .sum::<f64>()
    });
    let sol = kuu.lu().solve(&rhs).expect("regular");
    let value =
        |f: usize| known[f].unwrap_or_else(|| sol[unknown.iter().position(|&u| u == f).unwrap()]);
    let mut checked = 0;
    for i in 1..nx - 1 {
        for j in 1..ny - 1 {
            let (u, v) = exact(mesh.xs[i], mesh.ys[j]);
            let base = mesh.node(i, j) * NODE_DOFS;
            for (d, e) in [(0, u), (1, v), (2, 0.0)] {
                if let Some(f) = asm.free[base + d] {
                    assert!(
                        (value(f) - e).abs() < 1e-12,
                        "node ({i},{j}) dof {d}: {} vs {e}",
                        value(f)
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 10);
}

fn rail(y: f64, stiffness_factor: f64) -> RailSection {
    RailSection {
        y,
        e: 86.6e9 * stiffness_factor,
        g: 86.6e9 * stiffness_factor / 2.6,
        area: 28.0e-6,
        inertia: 207.0e-12,
        lateral_inertia: 207.0e-12,
        torsion_constant: 1.687 * 207.0e-12,
        density: 8356.5,
    }
}

#[test]
fn offset_rail_matches_the_composite_beam_formula() {
    // A narrow plate (ν = 0, so no anticlastic ambiguity) with one rail on its centreline,
    // the reference surface (rail axis) e above the mid-plane, free to stretch (rollers):
    // f₁ = (π/L)² √(EI / m) with EI = E_p I_p + E_r I_r + E_p A_p E_r A_r/(E_p A_p + E_r A_r) e².
    let (l, b, e) = (0.9, 0.03, 6e-3);
    let mut plate = bare_plate(l, b, 30, 2);
    plate.plate.nu = 0.0;
    plate.offset = e;
    plate.rails = vec![rail(0.0, 1.0)];
    plate.wheel_lines = vec![0.0];
    let p = plate.plate;
    let r = plate.rails[0];
    let (ep_ap, er_ar) = (p.e * b * p.thickness, r.e * r.area);
    let ei = p.e * b * p.thickness.powi(3) / 12.0
        + r.e * r.inertia
        + ep_ap * er_ar / (ep_ap + er_ar) * e * e;
    let m = p.density * b * p.thickness + r.density * r.area;
    let exact = (PI / l).powi(2) * (ei / m).sqrt();
    let model = plate.modal_model(1).unwrap();
    let err = (model.omega[0] - exact).abs() / exact;
    // The offset adds a composite term 3× the members' own stiffness: without it the
    // frequency would be half as large, so this checks the offset coupling itself.
    assert!(
        ep_ap * er_ar / (ep_ap + er_ar) * e * e
            > 2.0 * (ei - ep_ap * er_ar / (ep_ap + er_ar) * e * e)
    );
    assert!(
        err < 2e-3,
        "{} vs composite beam {exact}: {err:e}",
        model.omega[0]
    );
}

#[test]
fn stiff_rails_approach_the_beam_model() {
    // Rails k× stiffer and k× heavier (their own frequencies unchanged) on the paper's
    // four-span plate with its offset: as k grows the plate's width, torsion and shear lag
    // matter less and the bending modes tend to those of the composite-section beam
    // (ν = 0, rollers, so the beam's formula is the exact limit).
    let spans = vec![0.9; 4];
    let b = 0.10167;
    let e = 1.87 * 3.16e-3;
    let errors: Vec<f64> = [1.0, 1000.0, 1e5]
        .iter()
        .map(|&k| {
            let mut plate = bare_plate(0.9, b, 16, 4);
            plate.spans = spans.clone();
            plate.plate.nu = 0.0;
            plate.offset = e;
            let mut r = rail(-0.025, k);
            r.density *= k;
            plate.rails = vec![r, RailSection { y: 0.025, ..r }];
            plate.wheel_lines = vec![-0.025, 0.025];
            let model = plate.modal_model(8).unwrap();
            let p = plate.plate;
            let section = vbisweep::model::modal_model::fe_beam::CompositeSection {
                plate_e: p.e,
                plate_width: b,
                plate_thickness: p.thickness,
                plate_density: p.density,
                rail_e: r.e,
                rail_area: r.area,
                rail_inertia: r.inertia,
                rail_density: r.density,
                rail_count: 2.0,
                offset: e,
            };
            let beam = FeBeam {
                stiffness_factor: vbisweep::model::modal_model::StiffnessFactor::NONE,
                spans: spans.clone(),
                elements_per_span: 16,
                ei: section.ei(),
                mass_per_length: section.mass_per_length(),
                supports: FeBeam::pinned_supports(&spans),
                springs: vec![],
                masses: vec![],
            }
            .modal_model(4)
            .unwrap();
            let bending = model
                .omega
                .iter()
                .zip(&model.kinds)
                .filter(|(_, k)| **k == "bending");
            bending
                .zip(&beam.omega)
                .map(|((wp, _), wb)| (wp - wb).abs() / wb)
                .fold(0.0, f64::max)
        })
        .collect();
    // Seen: 4.6e-3, 7.1e-4, 5.4e-6.
    assert!(errors[2] < 1e-4, "{errors:?}");
    assert!(
        errors[2] < errors[1] && errors[1] < errors[0],
        "no approach: {errors:?}"
    );
}

fn car_on_plate(extra_car: &str, method: &str, sweep_axes: &str) -> String {
    format!(
        r#"{}
{}{extra_car}
[motion]
speed = 3.0
[solver]
method = "{method}"
dt = 5e-4
{sweep_axes}
"#,
        crate::common::structure_from("plate-coarse.toml"),
        crate::common::PAPER_CAR
    )
}

/// max |q_i| over the crossing, per mode, from a time history's q columns.
fn modal_peaks(h: &vbisweep::analysis::history::History, modes: usize) -> Vec<f64> {
    (1..=modes)
        .map(|i| {
            h.series(&format!("q_{i}"))
                .iter()
                .fold(0.0f64, |m, q| m.max(q.abs()))
        })
        .collect()
}

#[test]
fn a_centred_car_excites_no_torsional_mode_and_an_offset_car_does() {
    for method in ["iterative", "coupled"] {
        let (s, _) = crate::common::run(&car_on_plate("roll_inertia = 0.004", method, ""));
        let kinds = s.modal_model.kinds.clone();
        assert!(
            kinds.contains(&"torsion") && kinds.contains(&"bending"),
            "{kinds:?}"
        );
        let peaks = |extra: &str| {
            let (h, _) = crate::common::history(&car_on_plate(extra, method, ""), 0);
            let p = modal_peaks(&h, kinds.len());
            let of = |k: &str| {
                p.iter()
                    .zip(&kinds)
                    .filter(|(_, kk)| **kk == k)
                    .map(|(v, _)| *v)
                    .fold(0.0, f64::max)
            };
            (of("bending"), of("torsion"))
        };
        let (bending, torsion) = peaks("roll_inertia = 0.004");
        assert!(
            bending > 1e-6,
            "{method}: the bending modes move ({bending})"
        );
        // Round-off of the symmetric mesh and eigenvectors only (seen: 1.4e-12; with a
        // 10 mm offset 1.9e-2).
        assert!(
            torsion < 1e-9 * bending,
            "{method}: centred car, torsion {torsion} vs bending {bending}"
        );
        let (bending, torsion) = peaks("roll_inertia = 0.004\nlateral_offset = 0.01");
        assert!(
            torsion > 1e-3 * bending,
            "{method}: offset car, torsion {torsion} vs bending {bending}"
        );
    }
}

#[test]
fn the_roll_dof_needs_two_rail_lines_and_an_offset_needs_the_roll_dof() {
    let beam = |extra: &str| {
        format!(
            "{}\n[car]\nmodel = \"rigid_car\"\nmass = 4.335\npitch_inertia = 0.012045\naxle_spacing = 0.126\ncontact_stiffness = 1e5\n{extra}\n[motion]\nspeed = 1.0\n[solver]\ndt = 5e-4\n",
            crate::common::structure_from("four-span-beam.toml")
        )
    };
    let err = |text: &str| {
        vbisweep::config::Sweep::from_str(text, std::path::Path::new("t.toml"))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let e = err(&beam("roll_inertia = 0.004"));
    assert!(
        e.contains("car.roll_inertia") && e.contains("rail line"),
        "{e}"
    );
    let e = err(&car_on_plate("lateral_offset = 0.01", "coupled", ""));
    assert!(
        e.contains("car.lateral_offset") && e.contains("roll"),
        "{e}"
    );
    let e = err(&car_on_plate(
        "",
        "coupled",
        "[sweep]\nlateral_offset = [0.0, 0.01]",
    ));
    assert!(e.contains("sweep.lateral_offset"), "{e}");
}

#[test]
fn bad_plate_keys_are_named() {
    let plate = |body: &str| {
        format!(
            "[structure]\nkind = \"plate\"\nmodes = 4\nspans = [0.9]\nwidth = 0.1\nplate = {{ E = 2e11, thickness = 3e-3, density = 7800.0 }}\n{body}\n[car]\nmodel = \"force\"\nmass = 1.0\n[motion]\nspeed = 1.0\n[solver]\ndt = 1e-3\n"
        )
    };
    let ok = vbisweep::config::Sweep::from_str(&plate(""), std::path::Path::new("t.toml"));
    assert!(ok.is_ok(), "{:?}", ok.err().map(|e| e.to_string()));
    for (body, key, value) in [
        ("gauge = 0.2", "structure.gauge", "0.1"),
        (
            "rails = [ { y = 0.07, E = 1e11, area = 1e-5, inertia = 1e-10, density = 8000.0 } ]",
            "structure.rails[0].y",
            "0.07",
        ),
        (
            "springs = [ { x = 0.45, y = 0.2, k = 1e4 } ]",
            "structure.springs[0].y",
            "0.2",
        ),
        ("mesh = { per_span = 0 }", "structure.mesh.per_span", "0"),
        (
            "longitudinal = \"sideways\"",
            "structure.longitudinal",
            "sideways",
        ),
        (
            "offset = 1.0\noffset_ratio = 2.0",
            "structure.offset_ratio",
            "both",
        ),
        (
            "section = { EI = 1.0, mass_per_length = 1.0 }",
            "structure.section",
            "given",
        ),
    ] {
        let e = vbisweep::config::Sweep::from_str(&plate(body), std::path::Path::new("t.toml"))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains(key) && e.contains(value), "{body}: {e}");
    }
}
