//! Unilateral contact: the wheel can lift off and land again. The case is the paper's car
//! at 4.5 m/s on the flexible 3.6 m stand-in beam, which throws the car off near the far
//! support (the beam springs back faster than gravity pulls the car down); it bounces on
//! the beam end and the exit ramp before settling.

use crate::common::*;

fn case(method: &str, law: &str) -> String {
    paper_car(method, &format!("contact = \"{law}\""), "", "speed = [4.5]")
        .replace("dt = 5e-4", "dt = 2e-4")
        .replace("speed = 1.05", "speed = 1.05\nfree_vibration = 0.5")
}

#[test]
fn wheels_lift_off_carry_no_force_while_airborne_and_land_again() {
    let (h, m) = history(&case("coupled", "unilateral"), 0);
    assert_eq!(m.status().as_str(), "ok");
    let g = 9.81;
    let s = 0.126;
    let t = h.series("time");
    let z = h.series("car_heave");
    let theta = h.series("car_pitch");
    let za = h.series("car_heave_accel");
    let ta = h.series("car_pitch_accel");
    let force = [h.series("contact_force_1"), h.series("contact_force_2")];
    let rail = [h.series("rail_w_1"), h.series("rail_w_2")];
    let lever = [0.5 * s, -0.5 * s];
    let (mut airborne_steps, mut both_off, mut landings) = (0, 0, 0);
    for k in 0..t.len() {
        let mut off = 0;
        for c in 0..2 {
            // Spring elongation: car displacement at the axle minus the rail's.
            let elongation = z[k] + lever[c] * theta[k] - rail[c][k];
            if force[c][k] == 0.0 {
                off += 1;
                // Off the rail means the spring would be in tension: the wheel is above it.
                assert!(
                    elongation > -1e-12,
                    "t = {}: contact {c} lifted but compressed ({elongation})",
                    t[k]
                );
            } else {
                assert!(
                    force[c][k] > 0.0,
                    "t = {}: unilateral force {} < 0",
                    t[k],
                    force[c][k]
                );
                assert!(
                    elongation < 1e-12,
                    "t = {}: contact {c} pulls ({elongation})",
                    t[k]
                );
            }
            if k > 0 && force[c][k - 1] == 0.0 && force[c][k] > 0.0 {
                landings += 1;
            }
        }
        airborne_steps += (off > 0) as usize;
        if off == 2 {
            both_off += 1;
            // Both wheels off: free flight, the body falls at g and does not spin up.
            assert!(
                (za[k] + g).abs() < 1e-6,
                "t = {}: heave acceleration {} in flight",
                t[k],
                za[k]
            );
            assert!(
                ta[k].abs() < 1e-6,
                "t = {}: pitch acceleration {} in flight",
                t[k],
                ta[k]
            );
        }
    }
    assert!(
        both_off > 50,
        "the car should fly: {both_off} steps with both wheels off"
    );
    assert!(
        landings >= 2,
        "the wheels should land again: {landings} landings"
    );
    assert!(m.loss.is_some());
    let dt = 2e-4;
    assert!(
        (m.airborne_time - airborne_steps as f64 * dt).abs() < 1e-9,
        "airborne time {}",
        m.airborne_time
    );
    assert_eq!(m.min_contact_force, 0.0);
}

#[test]
fn bilateral_on_the_same_case_flags_loss_of_contact_with_its_time() {
    let (h, m) = history(&case("coupled", "bilateral"), 0);
    let t = h.series("time");
    let f1 = h.series("contact_force_1");
    let f2 = h.series("contact_force_2");
    let first = (0..t.len())
        .find(|&k| f1[k] < 0.0 || f2[k] < 0.0)
        .expect("tension somewhere");
    let loss = m.loss.expect("bilateral run must flag the loss of contact");
    assert_eq!(loss.time, t[first]);
    assert!(m.min_contact_force < 0.0);
    // Up to the first separation both laws give the same motion: the unilateral run lifts
    // off at the very step where the bilateral spring first pulls.
    let (_, mu) = history(&case("coupled", "unilateral"), 0);
    assert_eq!(mu.loss.unwrap().time, loss.time);
    assert_eq!(mu.loss.unwrap().contact, loss.contact);
}

#[test]
fn iterative_unilateral_agrees_with_coupled_unilateral() {
    let (_, c) = run(&case("coupled", "unilateral"));
    let (_, i) =
        run(&case("iterative", "unilateral").replace("dt = 2e-4", "dt = 2e-4\ntolerance = 1e-10"));
    assert_eq!(i[0].metrics.status().as_str(), "ok");
    assert_eq!(
        c[0].metrics.loss.unwrap().time,
        i[0].metrics.loss.unwrap().time
    );
    assert!(
        rel(c[0].daf(0), i[0].daf(0)) < 1e-6,
        "{} vs {}",
        c[0].daf(0),
        i[0].daf(0)
    );
    assert!(
        (c[0].metrics.airborne_time - i[0].metrics.airborne_time).abs()
            < 0.01 * c[0].metrics.airborne_time
    );
}
