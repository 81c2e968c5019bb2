//! Plots and spectra: a known sinusoid's spectrum, plots drawn by `run` and re-drawn by
//! `plot`, and bad plot specifications refused.

use crate::common::*;
use vbisweep::outputs::plot::amplitude_spectrum;

#[test]
fn spectrum_recovers_amplitude_and_frequency_of_known_sinusoids() {
    // 1 s at 1 kHz: bins every 1 Hz. 3.2 sin(2π·40 t) + 0.7 cos(2π·125 t) + 0.5 offset.
    let dt = 1e-3;
    let n = 1000;
    let signal: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            0.5 + 3.2 * (2.0 * std::f64::consts::PI * 40.0 * t).sin()
                + 0.7 * (2.0 * std::f64::consts::PI * 125.0 * t).cos()
        })
        .collect();
    let (f, a) = amplitude_spectrum(&signal, dt);
    assert_eq!(f.len(), n / 2 + 1);
    assert!((f[40] - 40.0).abs() < 1e-12 && (f[125] - 125.0).abs() < 1e-12);
    assert!((a[40] - 3.2).abs() < 1e-9, "{}", a[40]);
    assert!((a[125] - 0.7).abs() < 1e-9, "{}", a[125]);
    assert!((a[0] - 0.5).abs() < 1e-9, "{}", a[0]);
    let peak = a
        .iter()
        .enumerate()
        .skip(1)
        .fold((0, 0.0), |b, (k, &v)| if v > b.1 { (k, v) } else { b });
    assert_eq!(peak.0, 40);
    let rest: f64 = a
        .iter()
        .enumerate()
        .filter(|(k, _)| ![0, 40, 125].contains(k))
        .map(|(_, v)| *v)
        .fold(0.0, f64::max);
    assert!(rest < 1e-9, "leakage {rest}");
}

/// The plots' own transform against the direct sum X_k = Σ_j x_j e^(−2πi jk/n), at powers
/// of two (radix 2), primes and composites (Bluestein), every bin; on a long prime record,
/// whose chirp phases would lose digits without their reduction, at 64 bins spread over
/// it; and the inverse: inverse(forward(x)) = n x.
#[test]
fn the_fft_is_the_discrete_fourier_transform_at_every_length() {
    use vbisweep::outputs::plot::fft::{Complex, forward, inverse};
    let signal = |n: usize| -> Vec<Complex> {
        (0..n)
            .map(|j| {
                let t = j as f64;
                Complex {
                    re: (0.37 * t).sin() + 0.2 * (t * t * 1e-3).cos(),
                    im: 0.5 * (1.3 * t).cos(),
                }
            })
            .collect()
    };
    // The direct sum at bin k, its twiddles reduced exactly (jk mod n) before the angle.
    let direct = |x: &[Complex], k: usize| -> Complex {
        let n = x.len();
        let (mut re, mut im) = (0.0, 0.0);
        for (j, c) in x.iter().enumerate() {
            let jk = (j as u128 * k as u128 % n as u128) as f64;
            let (s, co) = (-2.0 * std::f64::consts::PI * jk / n as f64).sin_cos();
            re += c.re * co - c.im * s;
            im += c.re * s + c.im * co;
        }
        Complex { re, im }
    };
    for n in [
        1, 2, 3, 4, 5, 7, 8, 12, 64, 97, 100, 128, 1000, 1021, 100_003,
    ] {
        let x = signal(n);
        let mut ours = x.clone();
        forward(&mut ours);
        let scale = x.iter().map(|c| c.norm()).sum::<f64>();
        let bins: Vec<usize> = if n <= 1021 {
            (0..n).collect()
        } else {
            (0..64).map(|i| i * (n / 64) + i % 7).collect()
        };
        for k in bins {
            let want = direct(&x, k);
            let e = (ours[k].re - want.re).hypot(ours[k].im - want.im) / scale;
            assert!(e < 1e-13, "n = {n}, k = {k}: {e:e}");
        }
        inverse(&mut ours);
        let worst = ours
            .iter()
            .zip(&x)
            .map(|(o, c)| (o.re / n as f64 - c.re).hypot(o.im / n as f64 - c.im))
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "n = {n}: inverse {worst:e}");
    }
}

#[test]
fn run_draws_the_plots_and_plot_redraws_them() {
    let d = temp_dir("plots-draw");
    let text = paper_car("coupled", "", "", "speed_ratio = [0.05, 0.1, 0.2]\nmass_ratio = [0.2, 0.6]").replace(
        "[sweep]",
        "[output]\nplots = [ { y = \"daf_1\", x = \"speed_ratio\", lines = \"mass_ratio\" }, { y = \"min_contact_ratio\", x = \"speed_ratio\", where = { mass_ratio = 0.2 } } ]\n[sweep]",
    );
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let out = d.join("out");
    run_cli(&f, &out, &[]);
    let svg = out.join("plot-daf_1-speed_ratio.svg");
    let body = std::fs::read_to_string(&svg).unwrap();
    assert!(
        body.starts_with("<svg")
            && body.contains("mass ratio 0.2")
            && body.contains("mass ratio 0.6")
    );
    // Labels say what the quantities are, with their units; the text is drawn as glyph
    // outlines (no <text> a viewer could set in another font), its words kept as labels.
    for label in [
        "DAF of span 1 against speed ratio",
        "dynamic amplification factor DAF",
        "speed ratio v / v_cr",
    ] {
        assert!(body.contains(&format!("aria-label=\"{label}\"")), "{label}");
    }
    assert!(!body.contains("<text"));
    // PNGs at print resolution: twice the 1000 × 620 of the SVG.
    let png = std::fs::read(out.join("plot-daf_1-speed_ratio.png")).unwrap();
    let dim = |k: usize| u32::from_be_bytes([png[k], png[k + 1], png[k + 2], png[k + 3]]);
    assert_eq!((dim(16), dim(20)), (2000, 1240));
    assert!(out.join("plot-min_contact_ratio-speed_ratio.svg").exists());
    std::fs::remove_file(&svg).unwrap();
    let st = vbisweep()
        .args(["plot", out.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(
        std::fs::read_to_string(&svg).unwrap(),
        body,
        "plot re-draws the same figure"
    );
}

#[test]
fn bad_or_ambiguous_plots_are_refused() {
    let d = temp_dir("plots-bad");
    for (name, spec, words) in [
        (
            "unknown_y",
            "{ y = \"dafx\", x = \"speed_ratio\" }",
            vec!["output.plots[0].y", "dafx"],
        ),
        (
            "unknown_x",
            "{ y = \"daf\", x = \"sped\" }",
            vec!["output.plots[0].x", "sped"],
        ),
        (
            "bad_lines",
            "{ y = \"min_contact_force\", x = \"speed_ratio\", lines = \"span\" }",
            vec!["output.plots[0].lines", "span"],
        ),
        (
            "ambiguous",
            "{ y = \"daf_1\", x = \"speed_ratio\" }",
            vec!["where"],
        ),
        (
            "where_value_absent",
            "{ y = \"daf_1\", x = \"speed_ratio\", where = { mass_ratio = 0.3 } }",
            vec!["output.plots[0].where.mass_ratio", "0.3", "0.2, 0.6"],
        ),
        (
            "map_with_lines",
            "{ map = \"daf_max\", x = \"speed_ratio\", y = \"mass_ratio\", lines = \"span\" }",
            vec!["output.plots[0].lines", "neither lines nor panels"],
        ),
        (
            "map_unknown_metric",
            "{ map = \"dif_max\", x = \"speed_ratio\", y = \"mass_ratio\" }",
            vec!["output.plots[0].map", "dif_max"],
        ),
        (
            "map_unknown_y",
            "{ map = \"daf_max\", x = \"speed_ratio\", y = \"mas_ratio\" }",
            vec!["output.plots[0].y", "mas_ratio"],
        ),
        (
            "panels_not_family",
            "{ y = \"min_contact_force\", x = \"speed_ratio\", panels = \"span\" }",
            vec!["output.plots[0].panels", "span"],
        ),
        (
            "panels_unknown",
            "{ y = \"daf\", x = \"speed_ratio\", panels = \"mas\" }",
            vec!["output.plots[0].panels", "mas"],
        ),
    ] {
        let text = paper_car(
            "coupled",
            "",
            "",
            "speed_ratio = [0.05, 0.1]\nmass_ratio = [0.2, 0.6]",
        )
        .replace("[sweep]", &format!("[output]\nplots = [ {spec} ]\n[sweep]"));
        let f = d.join(format!("{name}.toml"));
        std::fs::write(&f, text).unwrap();
        let out = try_run_cli(&f, &d.join(name), &[]);
        let msg = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {msg}");
        for w in words {
            assert!(msg.contains(w), "{name}: `{w}` missing: {msg}");
        }
    }
}

#[test]
fn history_plots_a_column_and_its_spectrum() {
    let d = temp_dir("plots-history");
    let f = d.join("s.toml");
    std::fs::write(&f, paper_car("coupled", "", "", "speed = [2.0]")).unwrap();
    let csv = d.join("h.csv");
    let st = vbisweep()
        .args([
            "history",
            f.to_str().unwrap(),
            "--scenario",
            "0",
            "--out",
            csv.to_str().unwrap(),
            "--plot",
            "w_mid_1,contact_force_1",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    for name in [
        "h-w_mid_1.svg",
        "h-w_mid_1-spectrum.svg",
        "h-contact_force_1.svg",
        "h-contact_force_1-spectrum.svg",
    ] {
        assert!(
            std::fs::read_to_string(d.join(name))
                .unwrap()
                .starts_with("<svg"),
            "{name}"
        );
    }
    let out = vbisweep()
        .args([
            "history",
            f.to_str().unwrap(),
            "--scenario",
            "0",
            "--out",
            csv.to_str().unwrap(),
            "--plot",
            "w_mid_9",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("w_mid_9"));
}

fn run_with_plots(tag: &str, plots: &str, axes: &str) -> std::path::PathBuf {
    let d = temp_dir(tag);
    let text = paper_car("coupled", "", "", axes).replace(
        "[sweep]",
        &format!("[output]\nplots = [ {plots} ]\n[sweep]"),
    );
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let out = d.join("out");
    run_cli(&f, &out, &[]);
    out
}

fn csv_rows(path: &std::path::Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            h.iter()
                .cloned()
                .zip(rec.unwrap().iter().map(String::from))
                .collect()
        })
        .collect()
}

#[test]
fn map_hatches_exactly_the_loss_of_contact_cells_and_writes_png() {
    let out = run_with_plots(
        "plots-map",
        "{ map = \"daf_max\", x = \"speed_ratio\", y = \"mass_ratio\" }",
        "mass_ratio = [0.2, 0.6, 1.0]\nspeed_ratio = [0.05, 0.15, 0.3, 0.5]",
    );
    let rows = csv_rows(&out.join("scenarios.csv"));
    let lost = rows.iter().filter(|r| r["loss_of_contact"] == "1").count();
    assert!(
        lost > 0 && lost < rows.len(),
        "the case must mix both: {lost}"
    );
    let svg = std::fs::read_to_string(out.join("map-daf_max-speed_ratio-mass_ratio.svg")).unwrap();
    // One light hatch stroke per flagged cell, plus the legend's sample (beside the map).
    let hatches = svg.matches(r##"opacity="0.7" stroke="#FFFFFF""##).count();
    assert_eq!(hatches, lost + 1);
    // One filled cell per scenario, coloured by the worst span's DAF.
    assert!(
        svg.contains("aria-label=\"largest DAF of the spans DAF_max\"")
            && svg.contains("aria-label=\"loss of contact\"")
    );
    let png = std::fs::read(out.join("map-daf_max-speed_ratio-mass_ratio.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn panels_split_a_family_by_span_or_by_an_axis() {
    let out = run_with_plots(
        "plots-panels",
        "{ y = \"daf\", x = \"speed_ratio\", lines = \"span\", panels = \"mass_ratio\" }, \
         { y = \"daf\", x = \"speed_ratio\", lines = \"mass_ratio\", panels = \"span\", name = \"by-span\" }",
        "mass_ratio = [0.2, 0.6]\nspeed_ratio = [0.05, 0.1]",
    );
    let a = std::fs::read_to_string(out.join("plot-daf-speed_ratio.svg")).unwrap();
    assert!(a.contains("(a) mass ratio 0.2") && a.contains("(b) mass ratio 0.6"));
    let b = std::fs::read_to_string(out.join("by-span.svg")).unwrap();
    assert!(b.contains("(a) span 1") && b.contains("mass ratio 0.6"));
    assert!(out.join("by-span.png").exists());
}

#[test]
fn a_spectrum_removes_the_trend_and_reads_the_amplitude_between_bins() {
    use vbisweep::outputs::plot::spectrum_points;
    // A crossing-like record: a large quasi-static ramp and a small vibration at 21.3 Hz,
    // not on a bin of the 2 s record.
    let dt = 1e-3;
    let y: Vec<f64> = (0..2000)
        .map(|k| {
            let t = k as f64 * dt;
            3.0 + 40.0 * t + 0.5 * (2.0 * std::f64::consts::PI * 21.3 * t).sin()
        })
        .collect();
    let pts = spectrum_points(&y, dt);
    let peak = pts
        .iter()
        .copied()
        .fold((0.0, 0.0), |b, p| if p.1 > b.1 { p } else { b });
    assert!((peak.0 - 21.3).abs() < 0.5, "peak at {} Hz", peak.0);
    // Hann's scalloping loss between bins is at most 15 %.
    assert!(
        peak.1 > 0.5 * 0.85 && peak.1 < 0.5 * 1.01,
        "amplitude {}",
        peak.1
    );
    // The ramp is gone: nothing at low frequency rivals the vibration.
    let low = pts
        .iter()
        .filter(|p| p.0 < 10.0)
        .map(|p| p.1)
        .fold(0.0, f64::max);
    assert!(low < 0.1 * peak.1, "low-frequency residue {low}");
}
