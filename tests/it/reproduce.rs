//! `vbisweep reproduce --quick`: every figure and table of the paper from the sweeps built
//! into the binary, at reduced resolution, run from a folder that is not the checkout.
//! Checks that every figure and table is there, that every link of the README resolves
//! inside the output folder, and the Table 3 bounce column against the paper's numbers.

use crate::common::*;

#[test]
fn reduced_reproduce_writes_every_figure_and_table() {
    let d = temp_dir("reproduce");
    let out = d.join("results");
    let run = vbisweep()
        .args([
            "reproduce",
            "--quick",
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ])
        .current_dir(&d)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    // The car's parameters, every one with its symbol and unit.
    assert!(
        readme.contains("m = 4.335 kg, I = 0.012045 kg·m², s = 0.126 m, k = 1e5 N/m"),
        "the car's parameters"
    );
    for t in [
        "## Table 1",
        "## Table 2",
        "## Table 3",
        "## Beyond the paper",
        "### Table 1 with the plate model",
        "### Table 2 on the plate model",
        "### Does torsion matter?",
        "### Fig. 8 on the plate",
        "### Fig. 10 on the plate",
    ] {
        assert!(readme.contains(t), "{t} missing");
    }
    // The plate model's first torsional mode is its 9th, as the paper's.
    assert!(
        readme.contains("The first torsional mode: mode 9 at"),
        "torsion mode"
    );
    for f in [2, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20] {
        assert!(
            readme.contains(&format!("### Fig. {f}:")),
            "Fig. {f} missing"
        );
    }
    // Every link resolves inside the output folder.
    let mut links = 0;
    for part in readme.split("](").skip(1) {
        let target = &part[..part.find(')').unwrap()];
        assert!(
            !target.starts_with('/') && !target.starts_with(".."),
            "link {target} leaves the output folder"
        );
        assert!(out.join(target).exists(), "broken link {target}");
        if target.ends_with(".png") {
            let png = std::fs::read(out.join(target)).unwrap();
            assert_eq!(&png[..4], b"\x89PNG", "{target}");
        }
        links += 1;
    }
    assert!(links >= 30, "only {links} links");
    // Table 3's bounce column is the paper's (it follows from m and 4k).
    for (k, bounce) in [
        ("1e2", 1.529),
        ("1e3", 4.835),
        ("1e4", 15.288),
        ("1e5", 48.345),
    ] {
        let row = readme
            .lines()
            .find(|l| l.starts_with(&format!("| {k} |")))
            .unwrap_or_else(|| panic!("Table 3 row {k}"));
        let ours: f64 = row.split('|').nth(3).unwrap().trim().parse().unwrap();
        assert!(rel(ours, bounce) < 1e-3, "k = {k}: {ours} vs {bounce}");
    }
    // Table 2 has the paper's four mass ratios, each with a bracket.
    for m in ["0.1", "0.4", "0.7", "1.1"] {
        let row = readme
            .lines()
            .find(|l| l.starts_with(&format!("| {m} |")))
            .unwrap_or_else(|| panic!("Table 2 row {m}"));
        assert!(row.contains('…') || row.contains("none in range") || row.contains("below"));
    }
    // The map and its boundary, at the reduced resolution.
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("beyond-map/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["scenarios"], 9);
    assert!(out.join("beyond-map/boundary.csv").exists());
}
