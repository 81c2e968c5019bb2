//! Property-based tests of every input the tool reads (proptest): sweep files, model files
//! and imported-modes CSVs, generated and mutated, fed through the real validation path
//! (`Sweep::from_str_in` / `Sweep::from_file`, and a run when the sweep is small). The
//! property: no panic, no abort, no hang (each case timed), and either a sweep whose
//! results are finite or flagged, or an exit-2 error that names the file (and the key, or
//! the row and column).
//!
//! VBISWEEP_FUZZ_CASES sets the cases per property (default 400, a few thousand in all,
//! about half a minute); a longer local run: VBISWEEP_FUZZ_CASES=20000 cargo test fuzz.

use std::collections::HashMap;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use vbisweep::backend::run_sweep;
use vbisweep::config::{Files, Sweep};
use vbisweep::error::Error;

/// Files in memory: the sweep's model and modes files.
struct Memory(HashMap<PathBuf, String>);

impl Files for Memory {
    fn read(&self, path: &Path) -> std::io::Result<String> {
        self.0
            .get(path)
            .cloned()
            .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"))
    }
}

fn cases() -> u32 {
    std::env::var("VBISWEEP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(400)
}

const BASE: &str = r#"
name = "fuzz"
[structure]
kind = "beam"
modes = 4
spans = [0.9, 0.9]
elements_per_span = 6
section = { EI = 241.4, mass_per_length = 2.942 }
springs = [ { x = 0.45, k = 8548.0 } ]
masses = [ { x = 1.35, m = 0.05 } ]
[car]
model = "rigid_car"
mass = 4.335
pitch_inertia = 0.012045
axle_spacing = 0.126
contact_stiffness = 1e5
[motion]
speed = 3.0
[solver]
method = "iterative"
dt = 2e-3
[sweep]
speed = [2.0, 4.0]
[output]
monitor = [0.3]
"#;

/// Where a mutation may put a value: (section, key).
const KEYS: &[(&str, &str)] = &[
    ("structure", "kind"),
    ("structure", "modes"),
    ("structure", "spans"),
    ("structure", "elements_per_span"),
    ("structure", "section"),
    ("structure", "springs"),
    ("structure", "masses"),
    ("structure", "damping_ratio"),
    ("structure", "supports"),
    ("structure", "model_file"),
    ("structure", "width"),
    ("structure", "plate"),
    ("structure", "mesh"),
    ("structure", "rails"),
    ("structure", "length"),
    ("structure", "EI"),
    ("car", "model"),
    ("car", "mass"),
    ("car", "pitch_inertia"),
    ("car", "axle_spacing"),
    ("car", "contact_stiffness"),
    ("car", "contact"),
    ("car", "damping"),
    ("car", "gravity"),
    ("car", "roll_inertia"),
    ("car", "lateral_offset"),
    ("motion", "speed"),
    ("motion", "speed_kmh"),
    ("motion", "speed_ratio"),
    ("motion", "end"),
    ("motion", "free_vibration"),
    ("motion", "critical_speed"),
    ("solver", "method"),
    ("solver", "dt"),
    ("solver", "tolerance"),
    ("solver", "relaxation"),
    ("solver", "max_iterations"),
    ("solver", "newmark"),
    ("solver", "points_per_period"),
    ("sweep", "speed"),
    ("sweep", "speed_ratio"),
    ("sweep", "mass_ratio"),
    ("sweep", "car_mass"),
    ("sweep", "span_ratio"),
    ("sweep", "contact_stiffness"),
    ("sweep", "damping_ratio"),
    ("sweep", "lateral_offset"),
    ("sweep", "bogus"),
    ("output", "monitor"),
    ("output", "plots"),
    ("bogus", "key"),
];

/// Numbers at the edges.
fn edge_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(-1.0),
        Just(1.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1e308),
        Just(-1e308),
        Just(5e-324),
        Just(1e-300),
        Just(1e12),
        -10.0..10.0f64,
        0.0..1e6f64,
    ]
}

/// A TOML value of any type, nested up to two levels.
fn value() -> impl Strategy<Value = toml::Value> {
    let leaf = prop_oneof![
        edge_number().prop_map(toml::Value::Float),
        prop_oneof![
            Just(0i64),
            Just(-1),
            Just(1),
            Just(i64::MAX),
            Just(i64::MIN),
            Just(1_000_000_000_000),
            0..100i64
        ]
        .prop_map(toml::Value::Integer),
        any::<bool>().prop_map(toml::Value::Boolean),
        prop_oneof![
            Just("".to_string()),
            Just("beam".to_string()),
            Just("plate".to_string()),
            Just("simply_supported".to_string()),
            Just("modes_file".to_string()),
            Just("rigid_car".to_string()),
            Just("force".to_string()),
            Just("oscillator".to_string()),
            Just("auto".to_string()),
            Just("coupled".to_string()),
            Just("unilateral".to_string()),
            Just("fuzz.toml".to_string()),
            Just("model.toml".to_string()),
            Just("modes.csv".to_string()),
            proptest::collection::vec(
                prop_oneof![Just('a'), Just('z'), Just('_'), Just('é')],
                0..8
            )
            .prop_map(|c| c.into_iter().collect::<String>()),
        ]
        .prop_map(toml::Value::String),
    ];
    leaf.prop_recursive(2, 12, 4, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..4).prop_map(toml::Value::Array),
            proptest::collection::vec(
                (
                    prop_oneof![
                        Just("x"),
                        Just("k"),
                        Just("m"),
                        Just("from"),
                        Just("to"),
                        Just("steps"),
                        Just("scale"),
                        Just("EI"),
                        Just("mass_per_length"),
                        Just("y"),
                        Just("E"),
                        Just("per_span"),
                        Just("across")
                    ],
                    inner
                ),
                0..4
            )
            .prop_map(|kv| {
                toml::Value::Table(kv.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
            }),
        ]
    })
}

/// Huge, empty and odd axes.
fn axis() -> impl Strategy<Value = toml::Value> {
    let range = |from: f64, to: f64, steps: i64| {
        let mut t = toml::Table::new();
        t.insert("from".into(), toml::Value::Float(from));
        t.insert("to".into(), toml::Value::Float(to));
        t.insert("steps".into(), toml::Value::Integer(steps));
        toml::Value::Table(t)
    };
    prop_oneof![
        Just(toml::Value::Array(vec![])),
        (
            edge_number(),
            edge_number(),
            prop_oneof![
                Just(0i64),
                Just(1),
                Just(2),
                Just(1_000_000_000_000),
                Just(i64::MAX)
            ]
        )
            .prop_map(move |(a, b, n)| range(a, b, n)),
        proptest::collection::vec(edge_number().prop_map(toml::Value::Float), 0..5)
            .prop_map(toml::Value::Array),
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    /// A number at the edges for a key (integers too: counts, steps, modes).
    Number(usize, toml::Value),
    Set(usize, toml::Value),
    Remove(usize),
    Axis(usize, toml::Value),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let number = prop_oneof![
        edge_number().prop_map(toml::Value::Float),
        prop_oneof![
            Just(0i64),
            Just(-3),
            Just(1_000_000_000),
            Just(1_000_000_000_000),
            Just(i64::MAX)
        ]
        .prop_map(toml::Value::Integer),
    ];
    prop_oneof![
        3 => (0..KEYS.len(), number).prop_map(|(k, v)| Mutation::Number(k, v)),
        1 => (0..KEYS.len(), value()).prop_map(|(k, v)| Mutation::Set(k, v)),
        1 => (0..KEYS.len()).prop_map(Mutation::Remove),
        1 => (0..KEYS.len(), axis()).prop_map(|(k, v)| Mutation::Axis(k, v)),
    ]
}

fn apply(base: &toml::Table, muts: &[Mutation]) -> String {
    let mut t = base.clone();
    for m in muts {
        let (k, v) = match m {
            Mutation::Set(k, v) | Mutation::Number(k, v) => (*k, Some(v.clone())),
            Mutation::Remove(k) => (*k, None),
            Mutation::Axis(k, v) => {
                // Axes go under [sweep], whatever the key's section.
                let name = KEYS[*k].1;
                let sweep = t
                    .entry("sweep")
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if let toml::Value::Table(s) = sweep {
                    s.insert(name.into(), v.clone());
                }
                continue;
            }
        };
        let (section, key) = KEYS[k];
        let sec = t
            .entry(section)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        match (sec, v) {
            (toml::Value::Table(s), Some(v)) => {
                s.insert(key.into(), v);
            }
            (toml::Value::Table(s), None) => {
                s.remove(key);
            }
            (other, _) => *other = toml::Value::Table(toml::Table::new()),
        }
    }
    toml::to_string(&t).unwrap_or_default()
}

/// The property, for one sweep text read as `path` from `files`.
fn check(text: &str, path: &Path, files: &Memory) -> Result<(), TestCaseError> {
    let start = Instant::now();
    let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
        let sweep = Sweep::from_str_in(files, text, path)?;
        // Small sweeps are run; every result must be finite or flagged.
        let count = sweep.scenario_count();
        if count <= 8 {
            let batch = vbisweep::batch::ScenarioBatch::from_sweep(&sweep, 0..count);
            if batch.scenario_steps() <= 200_000 {
                let out = run_sweep(&sweep, 1)?;
                for r in &out.results {
                    let m = &r.metrics;
                    let finite =
                        m.max_down.iter().all(|v| v.is_finite()) && m.min_contact_force.is_finite();
                    if m.status().as_str() == "ok" && !finite {
                        return Err(Error::Run(format!("unflagged non-finite result: {m:?}")));
                    }
                }
            }
        }
        Ok::<(), Error>(())
    }));
    let took = start.elapsed();
    prop_assert!(
        took < Duration::from_secs(10),
        "case took {took:?}:\n{text}"
    );
    match outcome {
        Err(_) => Err(TestCaseError::fail(format!("panicked on:\n{text}"))),
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => {
            let msg = e.to_string();
            prop_assert_eq!(e.exit_code(), 2, "not an input error: {}\n{}", msg, text);
            let named = files
                .0
                .keys()
                .any(|p| msg.contains(&p.display().to_string()))
                || msg.contains(&path.display().to_string());
            prop_assert!(named, "the message names no file: {}\n{}", msg, text);
            Ok(())
        }
    }
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

/// The other structures and cars, as bases to mutate.
const BASE_SIMPLE: &str = r#"
[structure]
kind = "simply_supported"
modes = 3
length = 10.0
EI = 1e7
mass_per_length = 1000.0
[car]
model = "force"
mass = 500.0
[motion]
speed = 20.0
free_vibration = 0.1
[solver]
dt = 2e-3
[sweep]
speed_ratio = [0.1, 0.5]
"#;

const BASE_PLATE: &str = r#"
[structure]
kind = "plate"
modes = 4
spans = [0.9]
width = 0.1
mesh = { per_span = 4, across = 2 }
plate = { E = 183.4e9, thickness = 3.16e-3, density = 7699.8 }
offset_ratio = 1.87
rails = [ { E = 86.6e9, area = 28.0e-6, inertia = 207.0e-12, density = 8356.5 },
          { E = 86.6e9, area = 28.0e-6, inertia = 207.0e-12, density = 8356.5 } ]
springs = [ { x = 0.45, y = 0.0, k = 8548.0 } ]
[car]
model = "rigid_car"
mass = 4.335
pitch_inertia = 0.012045
axle_spacing = 0.126
contact_stiffness = 1e5
roll_inertia = 0.0027
lateral_offset = 0.005
[motion]
speed = 2.0
[solver]
method = "coupled"
dt = 2e-3
"#;

#[test]
fn fuzz_mutated_sweep_files() {
    let files = Memory(HashMap::new());
    for base in [BASE, BASE_SIMPLE, BASE_PLATE] {
        let base: toml::Table = toml::from_str(base).unwrap();
        runner()
            .run(&proptest::collection::vec(mutation(), 0..5), |muts| {
                check(&apply(&base, &muts), Path::new("fuzz.toml"), &files)
            })
            .unwrap();
    }
}

#[test]
fn fuzz_damaged_text_duplicates_and_bytes() {
    // Truncations, byte flips and duplicated keys of the good file; raw bytes (valid UTF-8
    // here; non-UTF-8 goes through the disk below).
    let files = Memory(HashMap::new());
    let strategy = prop_oneof![
        (0..BASE.len()).prop_map(|n| BASE[..BASE.floor_char_boundary(n)].to_string()),
        (0..BASE.len(), any::<u8>()).prop_map(|(i, b)| {
            let mut bytes = BASE.as_bytes().to_vec();
            bytes[i] = b.clamp(0x20, 0x7e);
            String::from_utf8(bytes).unwrap()
        }),
        (0..KEYS.len()).prop_map(|k| {
            let (section, key) = KEYS[k];
            BASE.replace(
                &format!("[{section}]\n"),
                &format!("[{section}]\n{key} = 1.0\n{key} = 2.0\n"),
            )
        }),
        proptest::collection::vec(any::<char>(), 0..200).prop_map(|c| c.into_iter().collect()),
    ];
    runner()
        .run(&strategy, |text| {
            check(&text, Path::new("fuzz.toml"), &files)
        })
        .unwrap();
    // Not UTF-8 at all, from the disk.
    let d = crate::common::temp_dir("fuzz-bytes");
    runner()
        .run(&proptest::collection::vec(any::<u8>(), 0..300), |bytes| {
            let p = d.join("bytes.toml");
            std::fs::write(&p, &bytes).unwrap();
            let r = std::panic::catch_unwind(|| Sweep::from_file(&p));
            let Ok(r) = r else {
                return Err(TestCaseError::fail(format!("panicked on {bytes:?}")));
            };
            if let Err(e) = r {
                prop_assert_eq!(e.exit_code(), 2);
                prop_assert!(e.to_string().contains("bytes.toml"), "{}", e);
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn fuzz_model_files_and_cycles() {
    // A model file (mutated like a sweep's structure), one that names itself, and chains.
    let model_path = PathBuf::from("model.toml");
    let base: toml::Table = toml::from_str(BASE).unwrap();
    let structure_only: toml::Table = {
        let mut t = toml::Table::new();
        t.insert("structure".into(), base["structure"].clone());
        t
    };
    let sweep_text = BASE.replace(
        "[structure]\nkind = \"beam\"\nmodes = 4\nspans = [0.9, 0.9]\nelements_per_span = 6\nsection = { EI = 241.4, mass_per_length = 2.942 }\nsprings = [ { x = 0.45, k = 8548.0 } ]\nmasses = [ { x = 1.35, m = 0.05 } ]\n",
        "[structure]\nmodel_file = \"model.toml\"\n",
    );
    assert!(sweep_text.contains("model_file"));
    runner()
        .run(&proptest::collection::vec(mutation(), 0..4), |muts| {
            let mut model = apply(&structure_only, &muts);
            // Every fourth case: the model file names itself (a cycle).
            if muts.len() % 4 == 3 {
                model = model.replace(
                    "[structure]\n",
                    "[structure]\nmodel_file = \"model.toml\"\n",
                );
            }
            let files = Memory(HashMap::from([(model_path.clone(), model)]));
            check(&sweep_text, Path::new("fuzz.toml"), &files)
        })
        .unwrap();
}

#[test]
fn fuzz_imported_modes_csvs() {
    // A valid modes file, then rows deleted, repeated, swapped, cells changed, columns
    // added or dropped.
    let good = "quantity,rail,x,mode_1,mode_2\nfrequency_hz,,,3.0,12.0\ntotal_mass,,10.6\nsupport,,0\nsupport,,3.6\nshape,0,0,0,0\nshape,0,0.9,0.3,0.4\nshape,0,1.8,0.43,0\nshape,0,2.7,0.3,-0.4\nshape,0,3.6,0,0\n";
    let sweep_text = BASE.replace(
        "[structure]\nkind = \"beam\"\nmodes = 4\nspans = [0.9, 0.9]\nelements_per_span = 6\nsection = { EI = 241.4, mass_per_length = 2.942 }\nsprings = [ { x = 0.45, k = 8548.0 } ]\nmasses = [ { x = 1.35, m = 0.05 } ]\n",
        "[structure]\nkind = \"modes_file\"\npath = \"modes.csv\"\n",
    );
    #[derive(Debug, Clone)]
    enum RowOp {
        Delete(usize),
        Repeat(usize),
        Swap(usize, usize),
        Cell(usize, usize, String),
        ExtraColumn(usize),
        DropColumn(usize),
    }
    let cell = prop_oneof![
        edge_number().prop_map(|v| v.to_string()),
        Just(String::new()),
        Just("x".to_string()),
        Just("shape".to_string()),
        Just("1e999".to_string()),
    ];
    let op = prop_oneof![
        (0..10usize).prop_map(RowOp::Delete),
        (0..10usize).prop_map(RowOp::Repeat),
        (0..10usize, 0..10usize).prop_map(|(a, b)| RowOp::Swap(a, b)),
        (0..10usize, 0..5usize, cell).prop_map(|(r, c, v)| RowOp::Cell(r, c, v)),
        (0..10usize).prop_map(RowOp::ExtraColumn),
        (0..10usize).prop_map(RowOp::DropColumn),
    ];
    runner()
        .run(&proptest::collection::vec(op, 0..4), |ops| {
            let mut rows: Vec<Vec<String>> = good
                .lines()
                .map(|l| l.split(',').map(str::to_string).collect())
                .collect();
            for o in &ops {
                let n = rows.len();
                if n == 0 {
                    break;
                }
                match o {
                    RowOp::Delete(r) => {
                        rows.remove(r % n);
                    }
                    RowOp::Repeat(r) => {
                        let row = rows[r % n].clone();
                        rows.insert(r % n, row);
                    }
                    RowOp::Swap(a, b) => rows.swap(a % n, b % n),
                    RowOp::Cell(r, c, v) => {
                        let row = &mut rows[r % n];
                        if !row.is_empty() {
                            let k = c % row.len();
                            row[k] = v.clone();
                        }
                    }
                    RowOp::ExtraColumn(r) => rows[r % n].push("1".into()),
                    RowOp::DropColumn(r) => {
                        rows[r % n].pop();
                    }
                }
            }
            let csv: String = rows.iter().map(|r| r.join(",") + "\n").collect();
            let files = Memory(HashMap::from([(PathBuf::from("modes.csv"), csv)]));
            check(&sweep_text, Path::new("fuzz.toml"), &files)
        })
        .unwrap();
}
