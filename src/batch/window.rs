//! The time window of a crossing.

use crate::config::WindowEnd;

/// Time steps of a crossing's window: until the end event (plus the free-vibration tail);
/// `last` is the rear contact's distance behind the front one.
pub fn window_steps(
    model_length: f64,
    last: f64,
    speed: f64,
    end: WindowEnd,
    tail: f64,
    dt: f64,
) -> usize {
    let travel = match end {
        WindowEnd::RearLeaves => model_length + last,
        WindowEnd::FrontAtEnd => model_length,
    };
    let t_end = travel / speed + tail;
    // The window covers the end event: round up, forgiving the last ulp of the division.
    (t_end / dt * (1.0 - 1e-12)).ceil().max(1.0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::vehicle::{Car, VehicleKind, VehicleParams};

    fn car(spacing: f64) -> Car {
        Car::new(
            &VehicleParams {
                kind: VehicleKind::RigidCar,
                mass: 4.0,
                pitch_inertia: 0.01,
                axle_spacing: spacing,
                contact_stiffness: 1e5,
                contact_damping: 0.0,
                roll_inertia: 0.0,
                lateral_offset: 0.0,
                gravity: 9.81,
                sprung: crate::model::vehicle::SprungParams::NONE,
            },
            &[0.0],
        )
    }

    #[test]
    fn the_window_covers_its_end_event() {
        // 3.6 m at 1.2 m/s until the rear axle (0.4 m behind) leaves: 3.333… s, 6667 steps.
        assert_eq!(
            window_steps(
                3.6,
                car(0.4).length(),
                1.2,
                WindowEnd::RearLeaves,
                0.0,
                5e-4
            ),
            6667
        );
        // The paper's window: the front axle reaches the end, exactly 3 s = 6000 steps.
        assert_eq!(
            window_steps(
                3.6,
                car(0.4).length(),
                1.2,
                WindowEnd::FrontAtEnd,
                0.0,
                5e-4
            ),
            6000
        );
        // A free-vibration tail of 0.5 s adds 1000 steps.
        assert_eq!(
            window_steps(
                3.6,
                car(0.4).length(),
                1.2,
                WindowEnd::FrontAtEnd,
                0.5,
                5e-4
            ),
            7000
        );
    }
}
