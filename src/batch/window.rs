//! The time window of a crossing.

use crate::config::WindowEnd;
use crate::model::vehicle::Car;

/// Time steps of a crossing's window: until the end event (plus the free-vibration tail).
pub fn window_steps(
    model_length: f64,
    car: &Car,
    speed: f64,
    end: WindowEnd,
    tail: f64,
    dt: f64,
) -> usize {
    let last = car.offset[..car.contacts]
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    let travel = match end {
        WindowEnd::RearLeaves => model_length + last,
        WindowEnd::FrontAtEnd => model_length,
    };
    let t_end = travel / speed + tail;
    // The window covers the end event: round up, forgiving the last ulp of the division.
    (t_end / dt * (1.0 - 1e-12)).ceil().max(1.0) as usize
}
