//! Rough tracks (`[track]`): the generated profiles' PSD against each class's formula
//! (written out here, not taken from the code), a zero-roughness spectrum against the
//! smooth track bit for bit, a quarter car over a sinusoid on rigid ground against the
//! closed-form steady state, and one seed's profile the same on the CPU and the GPU, for
//! any thread count and chunking.

use std::f64::consts::PI;

use crate::common::*;
use vbisweep::backend::gpu::{Gpu, Precision};
use vbisweep::backend::{Executor, run_sweep_on};
use vbisweep::config::Sweep;
use vbisweep::metrics::ScenarioResult;
use vbisweep::model::profile::{Elevation, RailProfiles, Roughness, Spectrum, Track};

/// The classes' one-sided PSDs G(n), m²/(cycle/m), as their sources write them.
fn iso_c(n: f64) -> f64 {
    256e-6 * (n / 0.1).powi(-2)
}
fn fra_4(n: f64) -> f64 {
    // S(Ω) = 0.25 A Ωc² / (Ω² (Ω² + Ωc²)) cm²/(rad/m), A = 0.5376, Ωc = 0.8245.
    let w = 2.0 * PI * n;
    let s = 0.25 * 0.5376 * 0.8245f64.powi(2) / (w * w * (w * w + 0.8245f64.powi(2)));
    s * 1e-4 * 2.0 * PI
}
fn german_low(n: f64) -> f64 {
    let w = 2.0 * PI * n;
    let s =
        4.032e-7 * 0.8246f64.powi(2) / ((w * w + 0.0206f64.powi(2)) * (w * w + 0.8246f64.powi(2)));
    s * 2.0 * PI
}

/// Welch's estimate (Hann windows, half overlap) of the one-sided PSD of `x` sampled at
/// `dx`, segments of `len`, added to `acc` (bins k / (len dx)); returns the segments.
fn welch(x: &[f64], dx: f64, len: usize, acc: &mut [f64]) -> usize {
    use vbisweep::outputs::plot::fft::{Complex, forward};
    let w: Vec<f64> = (0..len)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / len as f64).cos())
        .collect();
    let u: f64 = w.iter().map(|v| v * v).sum::<f64>();
    let mut segments = 0;
    let mut start = 0;
    while start + len <= x.len() {
        let mut buf: Vec<Complex> = (0..len)
            .map(|i| Complex {
                re: x[start + i] * w[i],
                im: 0.0,
            })
            .collect();
        forward(&mut buf);
        for (k, a) in acc.iter_mut().enumerate() {
            // One-sided: 2 |X|² dx / U.
            *a += 2.0 * buf[k].norm().powi(2) * dx / u;
        }
        segments += 1;
        start += len / 2;
    }
    segments
}

/// ∫ G dn over [a, b]: Simpson's rule on 20 000 log-spaced panels.
fn integral(psd: fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let m = 20_000;
    let node = |j: usize| a * (b / a).powf(j as f64 / m as f64);
    (0..m)
        .map(|j| {
            let (x0, x1) = (node(j), node(j + 1));
            (x1 - x0) / 6.0 * (psd(x0) + 4.0 * psd(0.5 * (x0 + x1)) + psd(x1))
        })
        .sum()
}

type Class = (&'static str, fn(f64) -> f64, [f64; 2]);
const CLASSES: [Class; 3] = [
    ("ISO-C", iso_c, [0.011, 2.83]),
    ("FRA-4", fra_4, [1.0 / 304.8, 1.0 / 1.524]),
    ("German-low", german_low, [1.0 / 80.0, 1.0]),
];

/// A class's default profile (256 cosines), sampled from the table the steppers read at
/// `dx` over [`start`, `start` + `length`] for `seed`.
fn sampled(name: &str, seed: u64, start: f64, length: f64, dx: f64) -> Vec<f64> {
    let spectrum = Spectrum::named(name).unwrap();
    let r = Roughness::new(
        spectrum,
        spectrum.default_band(),
        256,
        0.0,
        RailProfiles::Identical,
        1.0,
    );
    let table = Track::Rough(r)
        .table(seed, start + length + 1.0, 1)
        .unwrap();
    (0..(length / dx) as usize)
        .map(|i| table.at(start + i as f64 * dx, 0).0)
        .collect()
}

#[test]
fn generated_profiles_carry_their_class_psd_in_every_decade_and_its_variance() {
    // 12 seeds, Welch over segments 40 / n_min long (the lowest decade's bins 1/40 of n_min
    // wide, so that the window's leakage below n_min costs about 1 %); each decade's power,
    // the estimate summed over its bins, within 5 % of ∫ G over the decade, and the
    // variance of the path within 3 % of ∫ G over the band.
    for (name, psd, band) in CLASSES {
        assert_eq!(
            Spectrum::named(name).unwrap().default_band(),
            band,
            "{name}"
        );
        let dx = 1.0 / (4.0 * band[1]);
        let len = (40.0 / band[0] / dx) as usize;
        let length = 2.0 * len as f64 * dx;
        let mut acc = vec![0.0; len / 2];
        let (mut segments, mut variance) = (0, 0.0);
        let seeds = 12;
        for seed in 0..seeds {
            let x = sampled(name, seed, 2.0, length, dx);
            variance += x.iter().map(|r| r * r).sum::<f64>() / x.len() as f64 / seeds as f64;
            segments += welch(&x, dx, len, &mut acc);
        }
        let dn = 1.0 / (len as f64 * dx);
        let mut decade = band[0];
        while decade < band[1] {
            let top = (10.0 * decade).min(band[1]);
            let got: f64 = acc
                .iter()
                .enumerate()
                .filter(|&(k, _)| (decade..top).contains(&(k as f64 * dn)))
                .map(|(_, a)| a * dn / segments as f64)
                .sum();
            let want = integral(psd, decade, top);
            eprintln!(
                "{name}: [{decade:.4}, {top:.4}]: {:+.2} %",
                100.0 * (got / want - 1.0)
            );
            assert!(
                (got / want - 1.0).abs() < 0.05,
                "{name}: the power over [{decade}, {top}] cycles/m is {got:e}, the class gives {want:e}"
            );
            decade = top;
        }
        let whole = integral(psd, band[0], band[1]);
        eprintln!(
            "{name}: variance {:+.2} %",
            100.0 * (variance / whole - 1.0)
        );
        assert!(
            (variance / whole - 1.0).abs() < 0.03,
            "{name}: variance {variance:e}, ∫ G = {whole:e}"
        );
    }
}

#[test]
fn generated_profiles_do_not_repeat_along_any_path() {
    // The sample autocorrelation ρ̂(Δ) of each seed's profile over 6 km, against the
    // process's own ρ(Δ) = ∫ G cos 2πnΔ dn / ∫ G, at every lag up to 3 km: the mean over
    // the seeds within 0.2, and no single seed farther than 0.6 from it (an estimator over
    // 3 km or more of a process correlated over ~100 m scatters by ~0.1, 0.33 at worst over
    // these lags and seeds). Equally spaced
    // frequencies made ρ̂(1/Δn) = 1 (ISO's default band: 182 m) and ρ̂(1/2Δn) = −1.
    use vbisweep::outputs::plot::fft::{Complex, forward, inverse};
    for (name, psd, band) in CLASSES {
        let dx = 0.25;
        let (length, max_lag) = (6000.0, 3000.0);
        let lags = (max_lag / dx) as usize;
        // ρ(Δ) by the rectangle rule on a grid fine enough for the largest lag.
        let dn = 1.0 / (20.0 * max_lag);
        let grid: Vec<(f64, f64)> = (0..((band[1] - band[0]) / dn) as usize)
            .map(|i| {
                let n = band[0] + (i as f64 + 0.5) * dn;
                (n, psd(n) * dn)
            })
            .collect();
        let total: f64 = grid.iter().map(|g| g.1).sum();
        let process = |lag: f64| {
            grid.iter()
                .map(|&(n, w)| w * (2.0 * PI * n * lag).cos())
                .sum::<f64>()
                / total
        };
        let seeds = 8;
        let mut per_seed = Vec::new();
        for seed in 0..seeds {
            let x = sampled(name, 100 + seed, 2.0, length, dx);
            let m = x.len();
            let size = (2 * m).next_power_of_two();
            let mut buf: Vec<Complex> = (0..size)
                .map(|i| Complex {
                    re: if i < m { x[i] } else { 0.0 },
                    im: 0.0,
                })
                .collect();
            forward(&mut buf);
            for b in buf.iter_mut() {
                *b = Complex {
                    re: b.norm().powi(2),
                    im: 0.0,
                };
            }
            inverse(&mut buf);
            // The unbiased estimate: the sum of products over the m − k overlapping pairs.
            let c0 = buf[0].re / m as f64;
            let rho: Vec<f64> = (0..=lags)
                .map(|k| buf[k].re / (m - k) as f64 / c0)
                .collect();
            per_seed.push(rho);
        }
        let (mut worst_mean, mut worst_one) = (0.0f64, 0.0f64);
        for k in (0..=lags).step_by(4) {
            let want = process(k as f64 * dx);
            let mean = per_seed.iter().map(|r| r[k]).sum::<f64>() / seeds as f64;
            worst_mean = worst_mean.max((mean - want).abs());
            for r in &per_seed {
                worst_one = worst_one.max((r[k] - want).abs());
            }
            assert!(
                (mean - want).abs() < 0.2,
                "{name}: at a lag of {} m the seeds' mean correlation is {mean:.3}, the process's {want:.3}",
                k as f64 * dx
            );
            for (s, r) in per_seed.iter().enumerate() {
                assert!(
                    (r[k] - want).abs() < 0.6,
                    "{name}, seed {}: at a lag of {} m the correlation is {:.3}, the process's {want:.3}",
                    100 + s,
                    k as f64 * dx,
                    r[k]
                );
            }
        }
        eprintln!("{name}: worst mean {worst_mean:.3}, worst seed {worst_one:.3}");
    }
}

fn on_gpu(g: Gpu, s: &Sweep) -> (Vec<ScenarioResult>, Gpu) {
    let exec = Executor::Gpu {
        gpu: Box::new(g),
        precision: Precision::F64,
    };
    let out = run_sweep_on(s, &exec).expect("GPU run");
    let Executor::Gpu { gpu, .. } = exec else {
        unreachable!()
    };
    (out.results, *gpu)
}

/// The paper's car over `track` on the 3.6 m beam at two speeds and three seeds.
fn rough_car(track: &str, seeds: &str, method: &str) -> String {
    format!(
        "{}[track]\n{track}\n",
        paper_car(
            method,
            "damping = 20.0",
            "",
            &format!("speed = [0.8, 2.5]\n{seeds}")
        )
    )
}

#[test]
fn a_zero_roughness_spectrum_is_the_smooth_track_bit_for_bit() {
    for method in ["iterative", "coupled"] {
        let smooth = paper_car(method, "damping = 20.0", "", "speed = [0.8, 2.5]");
        let zero = rough_car(
            "roughness = { gd_n0 = 0.0 }",
            "irregularity_seed = [1, 2]",
            method,
        );
        let (_, a) = run(&smooth);
        let (_, b) = run(&zero);
        for (i, x) in a.iter().enumerate() {
            for y in &b[2 * i..2 * i + 2] {
                assert_eq!(format!("{:?}", x.metrics), format!("{:?}", y.metrics));
                assert_eq!(x.static_down, y.static_down);
            }
        }
    }
}

#[test]
fn roughness_shifts_the_answer_and_a_seed_is_one_road_at_every_speed() {
    let text = rough_car(
        "roughness = \"ISO-C\"",
        "irregularity_seed = [1, 2, 3]",
        "coupled",
    );
    let (_, r) = run(&text);
    let (_, smooth) = run(&paper_car(
        "coupled",
        "damping = 20.0",
        "",
        "speed = [0.8, 2.5]",
    ));
    // Each seed changes the DAF, and the seeds differ from each other.
    for v in 0..2 {
        let dafs: Vec<f64> = (0..3).map(|s| r[3 * v + s].daf(0)).collect();
        for d in &dafs {
            assert!((d - smooth[v].daf(0)).abs() > 1e-4, "{dafs:?}");
        }
        let spread = dafs.iter().fold(0.0_f64, |m, &d| m.max(d))
            - dafs.iter().fold(9.0_f64, |m, &d| m.min(d));
        assert!(spread > 1e-3, "{dafs:?}");
    }
    // The profile a seed draws does not depend on the speed (common random numbers).
    let s = sweep(&text);
    let Track::Rough(rough) = s.track else {
        panic!("a random track")
    };
    let a = Track::Rough(rough).table(2, 3.0, 1).unwrap();
    let b = Track::Rough(rough).table(2, 9.0, 1).unwrap();
    for i in 0..300 {
        let x = 0.01 * i as f64;
        assert_eq!(a.at(x, 0), b.at(x, 0));
    }
}

/// CPU against GPU (f64): every column to 1e-9 except those made of accelerations (the
/// car's, the deck's, and the contact forces they load), to 1e-5. Newmark's acceleration
/// a0 (y1 − y0) − … carries the last bits of a displacement times a0 = 4/dt² through a
/// neutrally stable recurrence, and the two backends round differently: the rigid car's
/// stepper advances absolute coordinates (y ≈ 10⁻³ m), so its acceleration differs by
/// 2·10⁻⁸ relative on the smooth track and up to 2·10⁻⁶ over roughness (the sprung
/// stepper's, about the static equilibrium, by 10⁻¹¹; the deck's by 2·10⁻⁹). Deflections,
/// DAF and moments agree to 10⁻¹⁰.
fn assert_same_answers(label: &str, cpu: &[ScenarioResult], gpu: &[ScenarioResult]) {
    let ids: Vec<usize> = (0..cpu.len()).collect();
    let (diffs, flags) = vbisweep::analysis::check::compare(&ids, cpu, gpu, true);
    assert!(flags.is_empty(), "{label}: flags differ: {flags:?}");
    for d in &diffs {
        let q = &d.quantity;
        let tol =
            if q.contains("accel") || q.contains("contact_force") || q.contains("contact_ratio") {
                1e-5
            } else {
                1e-9
            };
        assert!(
            d.largest < tol,
            "{label}: {q} differs by {} at {}",
            d.largest,
            d.at_id
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_answer_on_cpu_and_gpu_and_any_chunking() {
    // A plate with independent rails (two profiles, four wheels), the beam with a contact
    // patch, and a quarter car (the sprung stepper's kernel), each over two seeds.
    let plate = format!(
        "{}\n{PAPER_CAR}roll_inertia = 0.004\ndamping = 20.0\n[motion]\nspeed = 1.05\n[solver]\nmethod = \"coupled\"\ndt = 5e-4\n[sweep]\nspeed = [1.5, 3.0]\nirregularity_seed = [5, 6]\n[track]\nroughness = \"ISO-B\"\nrails = \"independent\"\n",
        structure_from("plate-coarse.toml")
    );
    let beam = rough_car(
        "roughness = \"ISO-C\"\npatch = 0.01",
        "irregularity_seed = [7, 8]",
        "coupled",
    );
    let quarter = "[structure]\nkind = \"simply_supported\"\nlength = 20.0\nEI = 1.0e9\nmass_per_length = 1000.0\nmodes = 4\n[car]\nmodel = \"quarter_car\"\nmass = 400.0\ncontact_stiffness = 2e5\n[car.suspension]\nunsprung_mass = 40.0\nstiffness = 2e4\ndamping = 2e3\n[track]\nroughness = \"ISO-D\"\n[motion]\nspeed = 20.0\n[solver]\ndt = 1e-3\nmethod = \"coupled\"\n[sweep]\nirregularity_seed = [1, 2]\n".to_string();
    let mut g = crate::gpu::open();
    for (label, text) in [
        ("plate", &plate),
        ("beam", &beam),
        ("quarter car", &quarter),
    ] {
        let (s, cpu) = run(text);
        // A different seed moves the answer far beyond the tolerances.
        assert!(rel(cpu[0].daf(0), cpu[1].daf(0)) > 1e-4, "{label}");
        if let Some(gpu) = g.take() {
            let (out, back) = on_gpu(gpu, &s);
            assert_same_answers(label, &cpu, &out);
            g = Some(back);
        }
    }
    let d = temp_dir("rough-chunks");
    let f = d.join("s.toml");
    std::fs::write(&f, &beam).unwrap();
    let mut tables = Vec::new();
    for (threads, chunk) in [("1", "1"), ("2", "3"), ("2", "1000")] {
        let out = d.join(format!("t{threads}-c{chunk}"));
        run_cli(&f, &out, &["--threads", threads, "--chunk", chunk]);
        tables.push(std::fs::read_to_string(out.join("scenarios.csv")).unwrap());
    }
    assert!(tables.iter().all(|t| *t == tables[0]));
    assert!(
        tables[0]
            .lines()
            .next()
            .unwrap()
            .contains(",irregularity_seed,")
    );
}

#[test]
fn a_quarter_car_over_a_sinusoid_reaches_the_closed_form_steady_state() {
    // A damped quarter car at 10 m/s over r = a sin 2π x/λ on rigid ground (EI = 10¹⁴):
    // after the start-up transient has decayed (e^(−ζωt) < 10⁻⁸), body and wheel follow
    // Y = (K − ω²M + iωC)⁻¹ [0, k_t] a, ω = 2π v/λ.
    let (ms, mu, ks, cs, kt) = (400.0, 40.0, 2.0e4, 3.0e3, 2.0e5);
    let (v, a, lambda) = (10.0, 0.005, 2.0);
    let text = format!(
        "[structure]\nkind = \"simply_supported\"\nlength = 100.0\nEI = 1.0e14\nmass_per_length = 1000.0\nmodes = 1\n[car]\nmodel = \"quarter_car\"\nmass = {ms}\ncontact_stiffness = {kt}\n[car.suspension]\nunsprung_mass = {mu}\nstiffness = {ks}\ndamping = {cs}\n[track]\nsinusoid = {{ amplitude = {a}, wavelength = {lambda} }}\n[motion]\nspeed = {v}\n[solver]\ndt = 2e-4\nmethod = \"coupled\"\n"
    );
    let s = sweep(&text);
    let (hist, metrics) = vbisweep::analysis::history::scenario_history(&s, 0).unwrap();
    assert_eq!(metrics.status().as_str(), "ok");
    let w = 2.0 * PI * v / lambda;
    // (K − ω²M + iωC) Y = [0, k_t a], 2 × 2 complex, by Cramer's rule.
    type C = (f64, f64);
    let mul = |x: C, y: C| (x.0 * y.0 - x.1 * y.1, x.0 * y.1 + x.1 * y.0);
    let sub = |x: C, y: C| (x.0 - y.0, x.1 - y.1);
    let div = |x: C, y: C| {
        let d = y.0 * y.0 + y.1 * y.1;
        ((x.0 * y.0 + x.1 * y.1) / d, (x.1 * y.0 - x.0 * y.1) / d)
    };
    let a11 = (ks - w * w * ms, w * cs);
    let a12 = (-ks, -w * cs);
    let a22 = (ks + kt - w * w * mu, w * cs);
    let det = sub(mul(a11, a22), mul(a12, a12));
    let f = (kt * a, 0.0);
    let body = div(mul((-a12.0, -a12.1), f), det);
    let wheel = div(mul(a11, f), det);
    let time = hist.series("time");
    let zb = hist.series("body_heave");
    let zw = hist.series("wheel_heave");
    let (b0, w0) = (zb[0], zw[0]);
    let (mut worst, mut samples) = (0.0_f64, 0);
    let peak = (body.0.hypot(body.1)).max(wheel.0.hypot(wheel.1));
    for k in 0..time.len() {
        let t = time[k];
        if t < 7.0 {
            continue;
        }
        // r = a sin ωt = Im(a e^{iωt}): y = Im(Y e^{iωt}).
        let (c, sn) = ((w * t).cos(), (w * t).sin());
        let yb = body.0 * sn + body.1 * c;
        let yw = wheel.0 * sn + wheel.1 * c;
        worst = worst
            .max((zb[k] - b0 - yb).abs())
            .max((zw[k] - w0 - yw).abs());
        samples += 1;
    }
    assert!(samples > 10_000, "{samples}");
    // The discrete steady state differs from the continuous one by O((ω dt)²) ≈ 4·10⁻⁵.
    assert!(worst < 2e-4 * peak, "{worst} of {peak}");
}

#[test]
fn bad_tracks_name_the_key() {
    let cases: Vec<(String, &str)> = vec![
        (rough_car("roughness = \"ISO-Z\"", "", "coupled"), "track.roughness"),
        (rough_car("roughness = \"ISO-C\"\nband = [2.0, 1.0]", "", "coupled"), "track.band"),
        (rough_car("roughness = \"ISO-C\"\ncosines = 0", "", "coupled"), "track.cosines"),
        (rough_car("bump = { start = 1, length = 1, height = 0.01 }\ncosines = 10", "", "coupled"), "track.cosines"),
        (rough_car("roughness = \"FRA-4\"\nsinusoid = { amplitude = 0.01, wavelength = 1 }", "", "coupled"), "track.sinusoid"),
        (rough_car("roughness = \"ISO-C\"\nirregularity_seed = 3", "irregularity_seed = [1]", "coupled"), "track.irregularity_seed"),
        (rough_car("bump = { start = 1, length = 1, height = 0.01 }", "irregularity_seed = [1]", "coupled"), "sweep.irregularity_seed"),
        (rough_car("roughness = \"ISO-C\"", "irregularity_seed = [1.5]", "coupled"), "sweep.irregularity_seed[0]"),
        (rough_car("roughness = \"ISO-C\"", "irregularity_seed = { seeds = 0 }", "coupled"), "sweep.irregularity_seed"),
        (rough_car("sinusoid = { amplitude = 0.01, wavelength = -1 }", "", "coupled"), "track.sinusoid.wavelength"),
        // Tables beyond 64 MiB a scenario over the longest path (3.7 m at 2.5 m/s, then
        // 100 s of free vibration: 254 m; 32 nodes per 1 mm is 8 × 10⁶ nodes, 130 MB).
        (
            rough_car("roughness = \"ISO-C\"\nband = [0.011, 1000]", "", "coupled")
                .replace("[motion]\nspeed = 1.05", "[motion]\nspeed = 1.05\nfree_vibration = 100"),
            "track.band",
        ),
        // Bands no table or spectrum could hold: refused, not overflowed.
        (rough_car("roughness = \"ISO-C\"\nband = [0.011, 1e300]", "", "coupled"), "track.band"),
        (rough_car("roughness = \"ISO-C\"\nband = [1e-300, 2.83]", "", "coupled"), "track.band"),
        (
            rough_car("sinusoid = { amplitude = 0.01, wavelength = 1e-4 }", "", "coupled")
                .replace("[motion]\nspeed = 1.05", "[motion]\nspeed = 1.05\nfree_vibration = 100"),
            "track.sinusoid.wavelength",
        ),
        (
            "[structure]\nkind = \"simply_supported\"\nmodes = 4\nlength = 3.6\nEI = 241.4\nmass_per_length = 2.942\n[car]\nmodel = \"force\"\nmass = 4.335\n[motion]\nspeed = 1.05\n[solver]\ndt = 5e-4\n[track]\nroughness = \"ISO-C\"\n".to_string(),
            "track.roughness",
        ),
    ];
    assert_refused(&cases);
}

#[test]
fn the_profile_command_writes_the_road_the_wheels_meet() {
    use vbisweep::model::profile::CosineSum;
    let d = temp_dir("profile-command");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        rough_car(
            "roughness = \"ISO-C\"",
            "irregularity_seed = [3, 17]",
            "coupled",
        ),
    )
    .unwrap();
    let p = d.join("p.csv");
    let o = vbisweep()
        .arg("profile")
        .arg(&f)
        .args(["--seed", "17", "--out"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) = read_csv(&p);
    assert_eq!(header, ["x", "r"]);
    let nodes: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r[0].parse().unwrap(), r[1].parse().unwrap()))
        .collect();
    // From x = 0 to the first node at or past the farthest wheel: the fastest scenario
    // (2.5 m/s) over the 3.6 m beam plus the car (0.126 m), within a step; nodes
    // 1 / (32 n_max) apart.
    let h = 1.0 / (32.0 * 2.83);
    assert_eq!(nodes[0].0, 0.0);
    assert!((nodes[1].0 - h).abs() < 1e-12);
    let last = nodes.last().unwrap().0;
    assert!((3.726..3.726 + h + 2.5 * 5e-4).contains(&last), "{last}");
    // Each node is seed 17's cosine sum (ISO-C, 256 cosines, fade-in 5 % of 3.6 m).
    let spectrum = Spectrum::named("ISO-C").unwrap();
    let r = Roughness::new(
        spectrum,
        spectrum.default_band(),
        256,
        0.0,
        RailProfiles::Identical,
        0.18,
    );
    let direct = CosineSum::new(&r, 17, 1);
    let scale = direct.lines[0].amplitude.iter().sum::<f64>();
    for &(x, v) in &nodes {
        assert!((v - direct.at(x, 0).0).abs() < 1e-12 * scale, "x = {x}");
    }
    assert!(nodes.iter().any(|n| n.1.abs() > 1e-4));
    // The history of scenario 3 (speed 2.5, seed 17) reads the same road under each wheel.
    let (hh, steps) = history_csv(&f, 3, &d.join("h.csv"));
    let c = |n: &str| hh.iter().position(|x| x == n).unwrap();
    let wheels = hh.iter().filter(|n| n.starts_with("profile_")).count();
    assert!(wheels >= 2, "{hh:?}");
    for s in steps.iter().step_by(7) {
        for wheel in 1..=wheels {
            let x: f64 = s[c(&format!("x_{wheel}"))].parse().unwrap();
            let got: f64 = s[c(&format!("profile_{wheel}"))].parse().unwrap();
            // The table's Hermite error bound, 4 × 10⁻⁶ of the amplitude sum.
            assert!((got - direct.at(x, 0).0).abs() < 4e-6 * scale, "x = {x}");
        }
    }
    // Refusals: a smooth track, a seed for a profile that is not random, a bad seed.
    let smooth = d.join("smooth.toml");
    std::fs::write(&smooth, paper_car("coupled", "", "", "speed = [0.8]")).unwrap();
    let bump = d.join("bump.toml");
    std::fs::write(
        &bump,
        rough_car(
            "bump = { start = 1, length = 1, height = 0.01 }",
            "",
            "coupled",
        ),
    )
    .unwrap();
    for (sweep, seed, key) in [
        (&smooth, "1", "track"),
        (&bump, "1", "--seed"),
        (&f, "-1", "--seed"),
    ] {
        let out = d.join("never.csv");
        let o = vbisweep()
            .arg("profile")
            .arg(sweep)
            .args(["--seed", seed, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{key}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(key), "{key}");
        assert!(!out.exists());
    }
}

#[test]
fn a_profile_file_is_read_interpolated_and_its_errors_name_the_row() {
    let d = temp_dir("profile-file");
    // r = 1 cm · sin(2π x / 0.5) sampled every 5 mm.
    let mut csv = String::from("x,r\n");
    for i in 0..=800 {
        let x = i as f64 * 0.005;
        csv.push_str(&format!("{x},{}\n", 0.01 * (2.0 * PI * x / 0.5).sin()));
    }
    std::fs::write(d.join("p.csv"), &csv).unwrap();
    let text = rough_car("file = \"p.csv\"", "", "coupled");
    let s = Sweep::from_str(&text, &d.join("s.toml")).unwrap();
    let t = s.track.table(0, 4.0, 1).unwrap();
    for i in 0..400 {
        let x = 0.0013 + i as f64 * 0.0097;
        let want = 0.01 * (2.0 * PI * x / 0.5).sin();
        // Hermite with central-difference slopes at 100 nodes per wavelength.
        assert!((t.at(x, 0).0 - want).abs() < 1e-5, "{x}");
    }
    assert!(s.inputs.iter().any(|f| f.path.ends_with("p.csv")));
    std::fs::write(d.join("bad.csv"), "x,r\n0,0\n0.1,0\n0.25,0\n").unwrap();
    let text = rough_car("file = \"bad.csv\"", "", "coupled");
    let msg = Sweep::from_str(&text, &d.join("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("bad.csv") && msg.contains("row 4, x"), "{msg}");
}

/// NumPy's default quantile (linear between order statistics), written out.
fn numpy_quantile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let h = p * (v.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

/// `vbisweep history` of one scenario, read back: (header, rows).
fn history_csv(
    sweep: &std::path::Path,
    scenario: usize,
    out: &std::path::Path,
) -> (Vec<String>, Vec<Vec<String>>) {
    let o = vbisweep()
        .arg("history")
        .arg(sweep)
        .args(["--scenario", &scenario.to_string(), "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    read_csv(out)
}

fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

#[test]
fn statistics_over_the_seeds_equal_a_direct_computation_from_the_rows() {
    let d = temp_dir("rough-statistics");
    let text = format!(
        "{}\n[output]\nplots = [ {{ y = \"daf_1\", x = \"speed\", band = true }}, {{ y = \"p_loss\", x = \"speed\", band = true }} ]\n",
        rough_car(
            "roughness = \"ISO-C\"",
            "irregularity_seed = { seeds = 12 }",
            "coupled"
        )
        .replace("speed = [0.8, 2.5]", "speed = [0.8, 2.5, 3.0]")
    );
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let out = d.join("out");
    run_cli(&f, &out, &[]);
    let (h, rows) = read_csv(&out.join("scenarios.csv"));
    let (sh, stats) = read_csv(&out.join("statistics.csv"));
    let c = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    assert_eq!(rows.len(), 36);
    assert_eq!(stats.len(), 3);
    for s in &stats {
        let v: f64 = s[c(&sh, "speed")].parse().unwrap();
        let group: Vec<&Vec<String>> = rows
            .iter()
            .filter(|r| r[c(&h, "speed")].parse::<f64>().unwrap() == v)
            .collect();
        assert_eq!(group.len(), 12);
        assert_eq!(s[c(&sh, "seeds")], "12");
        let mut daf: Vec<f64> = group
            .iter()
            .map(|r| r[c(&h, "daf_1")].parse().unwrap())
            .collect();
        let n = daf.len() as f64;
        let mean = daf.iter().sum::<f64>() / n;
        let std = (daf.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let max = daf.iter().cloned().fold(f64::MIN, f64::max);
        let want = [
            ("daf_1_mean", mean),
            ("daf_1_std", std),
            ("daf_1_q05", numpy_quantile(&mut daf, 0.05)),
            ("daf_1_q50", numpy_quantile(&mut daf, 0.5)),
            ("daf_1_q95", numpy_quantile(&mut daf, 0.95)),
            ("daf_1_max", max),
        ];
        for (name, w) in want {
            let got: f64 = s[c(&sh, name)].parse().unwrap();
            assert!(rel(got, w) < 1e-12, "{name} at {v}: {got} vs {w}");
        }
        let lost = group
            .iter()
            .filter(|r| r[c(&h, "loss_of_contact")] == "1")
            .count();
        let p: f64 = s[c(&sh, "p_loss")].parse().unwrap();
        assert_eq!(p, lost as f64 / 12.0);
        let (lo, hi): (f64, f64) = (
            s[c(&sh, "p_loss_low")].parse().unwrap(),
            s[c(&sh, "p_loss_high")].parse().unwrap(),
        );
        assert!(lo <= p && p <= hi && hi - lo > 0.1, "{lo} {p} {hi}");
    }
    // The speeds span no loss to frequent loss, and the band plots are drawn.
    let p: Vec<f64> = stats
        .iter()
        .map(|s| s[c(&sh, "p_loss")].parse().unwrap())
        .collect();
    assert!(p[0] < p[2], "{p:?}");
    for stem in ["band-daf_1-speed", "band-p_loss-speed"] {
        assert!(out.join(format!("{stem}.svg")).exists(), "{stem}");
        assert!(out.join(format!("{stem}.png")).exists(), "{stem}");
    }
}

#[test]
fn the_probability_boundary_is_the_seeds_boundaries_order_statistic() {
    let d = temp_dir("rough-probability");
    let text = rough_car(
        "roughness = \"ISO-C\"",
        "irregularity_seed = { seeds = 6 }",
        "coupled",
    )
    .replace(
        "speed = [0.8, 2.5]",
        "speed_ratio = { from = 0.02, to = 0.12, steps = 11 }",
    );
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let out = d.join("out");
    let o = vbisweep()
        .args(["boundary"])
        .arg(&f)
        .args(["--out"])
        .arg(&out)
        .args([
            "--max-dt-halvings",
            "0",
            "--resolution",
            "0.005",
            "--p-loss",
            "0.2,0.5",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (bh, b) = read_csv(&out.join("boundary.csv"));
    let (ph, p) = read_csv(&out.join("probability.csv"));
    let c = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    assert_eq!(b.len(), 6);
    assert_eq!(p.len(), 2);
    let mut found: Vec<f64> = b
        .iter()
        .filter_map(|r| r[c(&bh, "boundary")].parse::<f64>().ok())
        .collect();
    found.sort_by(f64::total_cmp);
    for r in &p {
        let level: f64 = r[c(&ph, "level")].parse().unwrap();
        // P(v) > level first at the k-th lowest boundary, k = ⌊6 level⌋ + 1.
        let k = (6.0 * level).floor() as usize + 1;
        let got = &r[c(&ph, "speed_ratio")];
        match found.get(k - 1) {
            Some(w) => assert_eq!(got.parse::<f64>().unwrap(), *w, "level {level}"),
            None => assert!(got.is_empty(), "level {level}: {got}"),
        }
    }
}

/// Reads every part of a `histories` folder: per row (id, time, the named columns).
#[cfg(feature = "parquet")]
fn read_histories(dir: &std::path::Path, columns: &[&str]) -> Vec<(i64, f64, Vec<f64>)> {
    use arrow_array::{Array, Float64Array, Int64Array};
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let mut parts: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    parts.sort();
    let mut rows = Vec::new();
    for p in parts {
        let reader = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(&p).unwrap())
            .unwrap()
            .build()
            .unwrap();
        for batch in reader {
            let b = batch.unwrap();
            let col = |n: &str| b.column(b.schema().index_of(n).unwrap()).clone();
            let id = col("id");
            let id = id.as_any().downcast_ref::<Int64Array>().unwrap();
            let t = col("time");
            let t = t.as_any().downcast_ref::<Float64Array>().unwrap();
            let cs: Vec<_> = columns.iter().map(|c| col(c)).collect();
            for i in 0..b.num_rows() {
                let v = cs
                    .iter()
                    .map(|c| c.as_any().downcast_ref::<Float64Array>().unwrap().value(i))
                    .collect();
                rows.push((id.value(i), t.value(i), v));
            }
            assert!(!b.column(b.schema().index_of("speed").unwrap()).is_null(0));
        }
    }
    rows
}

#[cfg(feature = "parquet")]
#[test]
fn histories_at_a_fixed_rate_are_the_steps_interpolated_for_any_chunking() {
    let d = temp_dir("rough-histories");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        rough_car(
            "roughness = \"ISO-B\"",
            "irregularity_seed = [1, 2, 3]",
            "coupled",
        ),
    )
    .unwrap();
    let cols = ["car_heave_accel", "contact_force_1", "profile_2"];
    let args = |chunk: &'static str| {
        vec![
            "--histories",
            "car_heave_accel,contact_force_1,profile_2",
            "--sample-rate",
            "400",
            "--chunk",
            chunk,
        ]
    };
    let (a, b) = (d.join("c2"), d.join("c5"));
    run_cli(&f, &a, &args("2"));
    run_cli(&f, &b, &args("5"));
    let ra = read_histories(&a.join("histories"), &cols);
    let rb = read_histories(&b.join("histories"), &cols);
    assert_eq!(ra, rb, "the dataset does not depend on the chunking");
    // The rows of the observed pass are the table a run without histories writes.
    let plain = d.join("plain");
    run_cli(&f, &plain, &["--chunk", "2"]);
    assert_eq!(
        std::fs::read(a.join("scenarios.csv")).unwrap(),
        std::fs::read(plain.join("scenarios.csv")).unwrap()
    );
    assert_eq!(std::fs::read_dir(a.join("histories")).unwrap().count(), 3);
    // Scenario 4 against its full history (every step), interpolated here at k / 400 s.
    let (hh, rows) = history_csv(&f, 4, &d.join("h4.csv"));
    let c = |n: &str| hh.iter().position(|x| x == n).unwrap();
    let steps: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| r.iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    let mine: Vec<&(i64, f64, Vec<f64>)> = ra.iter().filter(|r| r.0 == 4).collect();
    let end = steps.last().unwrap()[c("time")];
    assert_eq!(mine.len(), (end * 400.0 + 1e-9).floor() as usize + 1);
    for (k, (_, t, v)) in mine.iter().enumerate() {
        assert!((t - k as f64 / 400.0).abs() < 1e-12);
        let i = steps
            .partition_point(|s| s[c("time")] <= *t)
            .clamp(1, steps.len() - 1);
        let (s0, s1) = (&steps[i - 1], &steps[i]);
        let w = (t - s0[c("time")]) / (s1[c("time")] - s0[c("time")]);
        for (j, name) in cols.iter().enumerate() {
            let want = s0[c(name)] + w * (s1[c(name)] - s0[c(name)]);
            assert!(
                (v[j] - want).abs() <= 1e-9 * want.abs().max(1.0),
                "{name} at {t}: {} vs {want}",
                v[j]
            );
        }
    }
    // A column the history does not have is refused, naming it.
    let o = try_run_cli(
        &f,
        &d.join("bad"),
        &["--histories", "nope", "--sample-rate", "400"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope"));
}

#[test]
fn the_rough_bench_reports_its_smooth_twin_and_the_profile_costs() {
    let o = vbisweep()
        .args(["bench", "--case", "rough", "--scenarios", "6", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["scenarios"], 6);
    for k in [
        "smooth_scenario_steps_per_s",
        "roughness_ns_per_step",
        "table_ns_per_eval",
        "cosine_sum_ns_per_eval",
        "table_build_ns_per_step",
    ] {
        assert!(v[k].as_f64().is_some(), "{k}: {v}");
    }
}

#[cfg(feature = "parquet")]
#[test]
fn an_interrupted_histories_run_resumes_and_recomputes_a_missing_part() {
    let d = temp_dir("rough-histories-resume");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        rough_car(
            "roughness = \"ISO-B\"",
            "irregularity_seed = { seeds = 20 }",
            "coupled",
        ),
    )
    .unwrap();
    let args = [
        "--histories",
        "contact_force_1",
        "--sample-rate",
        "200",
        "--chunk",
        "1",
    ];
    let reference = d.join("ref");
    run_cli(&f, &reference, &args);
    // Interrupted (Ctrl-C) once two parts are written: it stops after the chunk in flight.
    let out = d.join("cut");
    let mut child = vbisweep()
        .arg("run")
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .args(args)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let parts = out.join("histories");
    while std::fs::read_dir(&parts).map_or(0, |r| r.count()) < 2 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().unwrap();
    let done = std::fs::read_dir(&parts).unwrap().count();
    assert!(!status.success() && done < 40, "{status:?}, {done} parts");
    // A finished part lost: the resume recomputes it with the chunks not yet run.
    std::fs::remove_file(parts.join("part-00001.parquet")).unwrap();
    let mut resume = args.to_vec();
    resume.push("--resume");
    run_cli(&f, &out, &resume);
    let cols = ["contact_force_1"];
    assert_eq!(
        read_histories(&out.join("histories"), &cols),
        read_histories(&reference.join("histories"), &cols)
    );
}
