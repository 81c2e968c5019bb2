//! Imported modes (kind = "modes_file"): round trip through `vbisweep modes --export`,
//! values-only files, generalized masses, and every malformed file refused with its row
//! and column named.

use crate::common::*;
use vbisweep::model::modal_model::modes_file;

const BEAM: &str = r#"
[structure]
kind = "beam"
modes = 8
spans = [0.9, 0.9, 0.9, 0.9]
elements_per_span = 12
section = { EI = 241.4, mass_per_length = 2.942 }
springs = [ { x = 0.45, k = 8548.0 }, { x = 2.25, k = 8548.0 } ]
masses = [ { x = 1.35, m = 0.05 } ]
"#;

const CAR: &str = r#"
[car]
model = "rigid_car"
mass = 4.335
pitch_inertia = 0.012045
axle_spacing = 0.126
contact_stiffness = 1e5
[motion]
speed = 1.05
[solver]
dt = 5e-4
[sweep]
speed_ratio = [0.02, 0.1]
"#;

#[test]
fn exported_then_imported_modes_give_the_same_sweep() {
    let d = temp_dir("modes-roundtrip");
    let model = d.join("beam.toml");
    std::fs::write(&model, BEAM).unwrap();
    let csv = d.join("beam-modes.csv");
    let st = vbisweep()
        .args([
            "modes",
            model.to_str().unwrap(),
            "--export",
            csv.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let fe = sweep(&(BEAM.to_string() + CAR));
    let imported_text = format!(
        "[structure]\nkind = \"modes_file\"\nmodes = 8\npath = \"{}\"\n{CAR}",
        csv.display()
    );
    let imported = sweep(&imported_text);
    // Frequencies pass through Hz in the file: equal to the last bit or two.
    for (a, b) in fe.modal_model.omega.iter().zip(&imported.modal_model.omega) {
        assert!(rel(*a, *b) < 1e-15, "{a} vs {b}");
    }
    assert_eq!(fe.modal_model.supports, imported.modal_model.supports);
    assert_eq!(fe.modal_model.total_mass, imported.modal_model.total_mass);
    let (a, b) = (run(&(BEAM.to_string() + CAR)).1, run(&imported_text).1);
    // Shapes are written with round-trip precision, so the sweeps agree to rounding.
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.metrics.status(), y.metrics.status());
        for j in 0..4 {
            assert!(
                rel(x.daf(j), y.daf(j)) < 1e-12,
                "span {}: {} vs {}",
                j + 1,
                x.daf(j),
                y.daf(j)
            );
            assert!(rel(x.static_down[j], y.static_down[j]) < 1e-12);
        }
        assert!(rel(x.metrics.min_contact_force, y.metrics.min_contact_force) < 1e-10);
        assert!(rel(x.metrics.max_car_accel, y.metrics.max_car_accel) < 1e-8);
    }
}

#[test]
fn values_only_files_are_splined_and_generalized_masses_normalise() {
    // A 3.6 m simply supported beam given by values at 61 stations, scaled by 3 with its
    // generalized mass 9: the engine must recover the mass-normalised sine between stations.
    let (l, m, n): (f64, f64, usize) = (3.6, 2.942, 3);
    let a = (2.0 / (m * l)).sqrt();
    let mut text = String::from(
        "quantity,rail,x,mode_1,mode_2,mode_3\nfrequency_hz,,,1,4,9\ngeneralized_mass,,,9,9,9\n",
    );
    text += &format!("total_mass,,{}\nsupport,,0\nsupport,,{l}\n", m * l);
    for k in 0..=60 {
        let x = l * k as f64 / 60.0;
        let vals: Vec<String> = (1..=n)
            .map(|i| (3.0 * a * (i as f64 * std::f64::consts::PI * x / l).sin()).to_string())
            .collect();
        text += &format!("shape,0,{x},{}\n", vals.join(","));
    }
    let model = modes_file::parse(&text, "t.csv", Some(3)).unwrap();
    for k in 0..=37 {
        let x = l * k as f64 / 37.0;
        let phi = model.shapes_at(x, 0);
        for i in 0..n {
            let exact = a * ((i + 1) as f64 * std::f64::consts::PI * x / l).sin();
            assert!(
                (phi[i] - exact).abs() < 1e-4 * a,
                "mode {} at {x}: {} vs {exact}",
                i + 1,
                phi[i]
            );
        }
    }
    assert!(rel(model.omega[2], 2.0 * std::f64::consts::PI * 9.0) < 1e-15);
    assert_eq!(model.shapes_at(-0.1, 0), vec![0.0; 3]);
}

#[test]
fn malformed_files_name_row_and_column() {
    let good = "quantity,rail,x,mode_1,mode_2\nfrequency_hz,,,1,2\ntotal_mass,,10\nsupport,,0\nsupport,,1\nshape,0,0,0,0\nshape,0,0.5,1,0\nshape,0,1,0,0\n";
    assert!(modes_file::parse(good, "m.csv", Some(2)).is_ok());
    let cases: &[(&str, &str, &str, &[&str])] = &[
        (
            "not a number",
            "shape,0,0.5,1,0",
            "shape,0,0.5,one,0",
            &["row 7", "mode_1", "one"],
        ),
        (
            "non-finite",
            "shape,0,0.5,1,0",
            "shape,0,0.5,inf,0",
            &["row 7", "mode_1", "finite"],
        ),
        (
            "decreasing stations",
            "shape,0,0.5,1,0",
            "shape,0,1.5,1,0",
            &["row 8", "column x", "increasing"],
        ),
        (
            "short row",
            "shape,0,0.5,1,0",
            "shape,0,0.5,1",
            &["row 7", "fields"],
        ),
        (
            "descending frequencies",
            "frequency_hz,,,1,2",
            "frequency_hz,,,2,1",
            &["row 2", "mode_2", "ascending"],
        ),
        (
            "negative frequency",
            "frequency_hz,,,1,2",
            "frequency_hz,,,-1,2",
            &["row 2", "mode_1", "positive"],
        ),
        (
            "unknown quantity",
            "total_mass,,10",
            "totalmass,,10",
            &["row 3", "quantity", "totalmass"],
        ),
        (
            "no rail label",
            "shape,0,0.5,1,0",
            "shape,,0.5,1,0",
            &["row 7", "rail"],
        ),
        (
            "bad header",
            "quantity,rail,x,mode_1,mode_2",
            "quantity,rail,x,mode_1,mode_3",
            &["row 1", "mode_2"],
        ),
        (
            "missing frequencies",
            "frequency_hz,,,1,2\n",
            "",
            &["frequency_hz", "missing"],
        ),
        (
            "stations short of the supports",
            "shape,0,1,0,0\n",
            "",
            &["shape", "covering"],
        ),
        (
            "negative total mass",
            "total_mass,,10",
            "total_mass,,-10",
            &["row 3", "column x", "positive"],
        ),
    ];
    let d = temp_dir("modes-malformed");
    let model = d.join("model.toml");
    std::fs::write(
        &model,
        "[structure]\nkind = \"modes_file\"\nmodes = 2\npath = \"m.csv\"\n",
    )
    .unwrap();
    for (name, from, to, words) in cases {
        assert!(good.contains(from), "{name}");
        let text = good.replacen(from, to, 1);
        let e = modes_file::parse(&text, "m.csv", Some(2))
            .expect_err(name)
            .to_string();
        assert!(e.contains("m.csv"), "{name}: {e}");
        for w in *words {
            assert!(e.contains(w), "{name}: `{w}` missing from: {e}");
        }
        // The same through the command line: exit 2, the same message.
        std::fs::write(d.join("m.csv"), &text).unwrap();
        let out = vbisweep()
            .args(["modes", model.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{name}");
        let msg = String::from_utf8_lossy(&out.stderr);
        for w in *words {
            assert!(msg.contains(w), "{name}: `{w}` missing from: {msg}");
        }
    }
    // More modes asked for than the file has.
    let e = modes_file::parse(good, "m.csv", Some(3))
        .unwrap_err()
        .to_string();
    assert!(e.contains("structure.modes") && e.contains('3'), "{e}");
}

#[test]
fn a_bad_modes_file_in_a_sweep_exits_2() {
    let d = temp_dir("modes-bad");
    std::fs::write(
        d.join("m.csv"),
        "quantity,rail,x,mode_1\nfrequency_hz,,,x\n",
    )
    .unwrap();
    let sweep_file = d.join("s.toml");
    std::fs::write(
        &sweep_file,
        format!("[structure]\nkind = \"modes_file\"\nmodes = 1\npath = \"m.csv\"\n{CAR}"),
    )
    .unwrap();
    let out = vbisweep()
        .args([
            "run",
            sweep_file.to_str().unwrap(),
            "--out",
            d.join("o").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(
        msg.contains("m.csv") && msg.contains("row 2") && msg.contains("mode_1"),
        "{msg}"
    );
}

#[test]
fn rail_labels_are_free_and_the_file_says_how_many_modes() {
    // The only rail line labelled 1 (a 1-based file), the mode count left to the file.
    let one = "quantity,rail,x,mode_1,mode_2\nfrequency_hz,,,1,2\ntotal_mass,,10\nsupport,,0\nsupport,,1\nshape,1,0,0,0\nshape,1,0.5,1,0.5\nshape,1,1,0,0\n";
    let m = modes_file::parse(one, "m.csv", None).unwrap();
    assert_eq!((m.modes(), m.rails.len()), (2, 1));
    assert!(rel(m.shapes_at(0.5, 0)[0], 1.0) < 1e-12);
    // Numeric labels are numbered in ascending order, whatever the order of the rows.
    let two = "quantity,rail,x,mode_1\nfrequency_hz,,,1\ntotal_mass,,10\nsupport,,0\nsupport,,1\nrail_line,2,0.025\nrail_line,1,-0.025\nshape,2,0,0\nshape,2,0.5,2\nshape,2,1,0\nshape,1,0,0\nshape,1,0.5,1\nshape,1,1,0\n";
    let m = modes_file::parse(two, "m.csv", None).unwrap();
    assert_eq!(m.rails, vec![-0.025, 0.025]);
    assert!(rel(m.shapes_at(0.5, 0)[0], 1.0) < 1e-12 && rel(m.shapes_at(0.5, 1)[0], 2.0) < 1e-12);
    // Text labels keep the order they first appear in.
    let named = "quantity,rail,x,mode_1\nfrequency_hz,,,1\ntotal_mass,,10\nsupport,,0\nsupport,,1\nrail_line,right,0.025\nrail_line,left,-0.025\nshape,right,0,0\nshape,right,0.5,2\nshape,right,1,0\nshape,left,0,0\nshape,left,0.5,1\nshape,left,1,0\n";
    let m = modes_file::parse(named, "m.csv", None).unwrap();
    assert_eq!(m.rails, vec![0.025, -0.025]);
    assert!(rel(m.shapes_at(0.5, 0)[0], 2.0) < 1e-12);
}

#[test]
fn a_plate_exported_and_imported_keeps_its_two_rail_lines_and_its_sweep() {
    // The plate's two wheel lines, their labels and the rolling, off-centre car survive
    // the export → import round trip.
    let d = temp_dir("modes-plate-roundtrip");
    let csv = d.join("plate-modes.csv");
    let st = vbisweep()
        .args([
            "modes",
            &fixture("plate-coarse.toml"),
            "--export",
            csv.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let car = CAR.replace(
        "contact_stiffness = 1e5",
        "contact_stiffness = 1e5\nroll_inertia = 0.0027\nlateral_offset = 0.01",
    );
    let fe_text = structure_from("plate-coarse.toml") + &car;
    let imported_text = format!(
        "[structure]\nkind = \"modes_file\"\npath = \"{}\"\n{car}",
        csv.display()
    );
    let (fe, a) = run(&fe_text);
    let (imported, b) = run(&imported_text);
    assert_eq!(fe.modal_model.rails, imported.modal_model.rails);
    assert_eq!(fe.modal_model.kinds, imported.modal_model.kinds);
    assert!(fe.modal_model.kinds.contains(&"torsion"));
    for (x, y) in a.iter().zip(&b) {
        for j in 0..4 {
            assert!(rel(x.daf(j), y.daf(j)) < 1e-12, "span {}", j + 1);
        }
        assert!(rel(x.metrics.min_contact_force, y.metrics.min_contact_force) < 1e-10);
    }
}
