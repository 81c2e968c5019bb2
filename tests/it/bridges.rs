//! A sweep over bridges (`[sweep] bridge = "bridges.csv"`): each bridge of the file is a
//! structure of its own (its spans, EI, mass and damping; its modes, step and window), and
//! its scenarios are those of the same sweep written for that bridge alone.
use crate::common::*;
use vbisweep::backend::run_sweep;
use vbisweep::config::Sweep;

const BRIDGES: &str = "name,spans,EI,mass_per_length,damping_ratio\n# a comment line\nshort,12 12,8e9,12000,0.02\nmiddle,20 25,5e10,15000,0.01\nlong,30 30,2e11,22000,0.005\n";
const STRUCTURE: &str =
    "[structure]\nkind = \"beam\"\nelements_per_span = 10\nmodes = { up_to_hz = 30 }\n";
const REST: &str =
    "[car]\nmodel = \"train\"\n[motion]\nend = \"rear_leaves\"\n[solver]\ndt = \"auto\"\n";
const AXES: &str = "train = [\"HSLM-A1\", \"HSLM-A5\"]\nspeed_kmh = [160, 280, 390]\n";

fn bridge_sweep(tag: &str, bridges: &str) -> (std::path::PathBuf, Sweep) {
    let dir = temp_dir(tag);
    std::fs::write(dir.join("bridges.csv"), bridges).unwrap();
    let path = write(
        &dir,
        "sweep.toml",
        &format!("{STRUCTURE}{REST}[sweep]\nbridge = \"bridges.csv\"\n{AXES}"),
    );
    let s = Sweep::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    (dir, s)
}

#[test]
fn each_bridge_runs_as_its_own_sweep() {
    let (dir, s) = bridge_sweep("bridges", BRIDGES);
    assert_eq!(s.bridges.len(), 3);
    assert_eq!(s.scenario_count(), 3 * 2 * 3);
    let all = run_sweep(&s, 0).unwrap();
    // The same trains and speeds over each bridge alone.
    let alone = [
        ("12.0, 12.0", 8e9, 12000.0, 0.02),
        ("20.0, 25.0", 5e10, 15000.0, 0.01),
        ("30.0, 30.0", 2e11, 22000.0, 0.005),
    ];
    let per = 2 * 3;
    let mut dts = Vec::new();
    for (b, (spans, ei, m, zeta)) in alone.iter().enumerate() {
        let one = sweep(&format!(
            "[structure]\nkind = \"beam\"\nelements_per_span = 10\nmodes = {{ up_to_hz = 30 }}\nspans = [{spans}]\nsection = {{ EI = {ei}, mass_per_length = {m} }}\ndamping_ratio = {zeta}\n{REST}[sweep]\n{AXES}"
        ));
        dts.push(one.settings.newmark.dt);
        assert_eq!(s.state(b).settings.newmark.dt, one.settings.newmark.dt);
        let own = run_sweep(&one, 0).unwrap();
        for (k, r) in own.results.iter().enumerate() {
            let j = b * per + k;
            assert_eq!(all.batch.state[j], b);
            assert_eq!(all.batch.damping_ratio[j], *zeta);
            assert_eq!(
                all.batch.steps[j], own.batch.steps[k],
                "bridge {b}, scenario {k}"
            );
            let got = &all.results[j];
            assert_eq!(got.metrics.max_down, r.metrics.max_down, "bridge {b}, {k}");
            assert_eq!(got.metrics.max_deck_accel, r.metrics.max_deck_accel);
            assert_eq!(got.metrics.max_moment, r.metrics.max_moment);
            assert_eq!(got.static_down, r.static_down);
            assert_eq!(got.metrics.free_vibration, r.metrics.free_vibration);
        }
    }
    // Each its own step (dt = "auto" from each bridge's own modes).
    assert!(dts[0] != dts[1] && dts[1] != dts[2], "{dts:?}");
    // The table names each row's bridge; its speed ratio is the bridge's own.
    run_cli(&dir.join("sweep.toml"), &dir.join("out"), &[]);
    let text = std::fs::read_to_string(dir.join("out/scenarios.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (bridge, speed, ratio) = (col("bridge"), col("speed"), col("speed_ratio"));
    for (j, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        let b = j / per;
        assert_eq!(cells[bridge], ["short", "middle", "long"][b]);
        let v: f64 = cells[speed].parse().unwrap();
        let r: f64 = cells[ratio].parse().unwrap();
        assert!(
            rel(r, v / s.state(b).critical_speed) < 1e-10,
            "{r} at {v} m/s"
        );
    }
}

#[test]
fn a_bad_bridges_file_is_refused_naming_its_line_and_column() {
    for (bad, key) in [
        (
            "name,spans,EI,mass_per_length,damping_ratio\na,20 20,-1,15000,0.01\n",
            "line 2, EI",
        ),
        (
            "name,spans,EI,mass_per_length,damping_ratio\na,20 20,5e10,15000,0.01\nb,20,5e10,15000,0.01\n",
            "line 3, spans",
        ),
        (
            "name,spans,EI,mass_per_length,damping_ratio\na,20 x,5e10,15000,0.01\n",
            "line 2, spans",
        ),
        (
            "name,spans,EI,mass_per_length,damping_ratio\na,20,5e10,15000,1.5\n",
            "line 2, damping_ratio",
        ),
        (
            "name,spans,EI,mass_per_length,damping_ratio\na,20,5e10,15000,0.01\na,25,5e10,15000,0.01\n",
            "line 3, name",
        ),
        ("name,spans,EI,mass\na,20,5e10,15000\n", "(header)"),
        ("name,spans,EI,mass_per_length,damping_ratio\n", "(rows)"),
    ] {
        let dir = temp_dir("bridges-bad");
        std::fs::write(dir.join("bridges.csv"), bad).unwrap();
        let path = write(
            &dir,
            "sweep.toml",
            &format!("{STRUCTURE}{REST}[sweep]\nbridge = \"bridges.csv\"\n{AXES}"),
        );
        let msg = Sweep::from_file(&path).expect_err(key).to_string();
        assert!(
            msg.contains("bridges.csv") && msg.contains(key),
            "{key}: {msg}"
        );
    }
    // What the file gives is not also given in [structure]; a bridge sweep runs trains on
    // beams, and no axis is relative to one structure.
    let dir = temp_dir("bridges-keys");
    std::fs::write(dir.join("bridges.csv"), BRIDGES).unwrap();
    for (text, key) in [
        (
            format!("{STRUCTURE}spans = [20.0]\n{REST}[sweep]\nbridge = \"bridges.csv\"\n{AXES}"),
            "structure.spans",
        ),
        (
            format!(
                "{STRUCTURE}{REST}[sweep]\nbridge = \"bridges.csv\"\ntrain = \"HSLM-A1\"\nspeed_ratio = [0.1, 0.2]\n"
            ),
            "sweep.speed_ratio",
        ),
        (
            format!(
                "{STRUCTURE}{PAPER_CAR}[solver]\ndt = 1e-3\n[sweep]\nbridge = \"bridges.csv\"\nspeed = [1.0]\n"
            ),
            "sweep.bridge",
        ),
        (
            format!("{STRUCTURE}{REST}[sweep]\nbridge = 3\n{AXES}"),
            "sweep.bridge",
        ),
    ] {
        let path = write(&dir, "sweep.toml", &text);
        let msg = Sweep::from_file(&path).expect_err(key).to_string();
        assert!(msg.contains(key), "{key}: {msg}");
    }
}
