//! The metrics of W scenarios at once: `MetricsAccumulator`'s rules, lane by lane, with
//! the per-point maxima in structure-of-arrays form so that a step records all lanes in a
//! few vector operations. Each lane's result is what the scalar accumulator gives.

use super::{L, W};
use crate::metrics::{LossOfContact, ScenarioMetrics};
use crate::model::vehicle::ContactLaw;

pub(crate) struct LaneMetrics {
    law: ContactLaw,
    points: usize,
    /// Deflection points (the accelerations are tracked there only).
    accel_points: usize,
    max_down: Vec<L>,
    max_deck_accel: Vec<L>,
    min_contact_force: L,
    static_wheel_load: L,
    loss: [Option<LossOfContact>; W],
    airborne_time: L,
    max_car_accel: L,
    max_car_disp_change: L,
    steps: [usize; W],
    total_iterations: [u64; W],
    max_iterations: [u32; W],
    unconverged_steps: [u64; W],
    nonfinite_time: [Option<f64>; W],
}

impl LaneMetrics {
    pub(crate) fn new(points: usize, accel_points: usize, law: ContactLaw) -> LaneMetrics {
        LaneMetrics {
            law,
            points,
            accel_points,
            max_down: vec![[f64::NEG_INFINITY; W]; points],
            max_deck_accel: vec![[0.0; W]; accel_points],
            min_contact_force: [f64::INFINITY; W],
            static_wheel_load: [0.0; W],
            loss: [None; W],
            airborne_time: [0.0; W],
            max_car_accel: [0.0; W],
            max_car_disp_change: [0.0; W],
            steps: [0; W],
            total_iterations: [0; W],
            max_iterations: [0; W],
            unconverged_steps: [0; W],
            nonfinite_time: [None; W],
        }
    }

    /// Lane `l` starts a new scenario.
    pub(crate) fn reset(&mut self, l: usize, static_wheel_load: f64) {
        for m in &mut self.max_down {
            m[l] = f64::NEG_INFINITY;
        }
        for m in &mut self.max_deck_accel {
            m[l] = 0.0;
        }
        self.min_contact_force[l] = f64::INFINITY;
        self.static_wheel_load[l] = static_wheel_load;
        self.loss[l] = None;
        self.airborne_time[l] = 0.0;
        self.max_car_accel[l] = 0.0;
        self.max_car_disp_change[l] = 0.0;
        self.steps[l] = 0;
        self.total_iterations[l] = 0;
        self.max_iterations[l] = 0;
        self.unconverged_steps[l] = 0;
        self.nonfinite_time[l] = None;
    }

    /// Deflections (upward positive) at the tracked points, of the lanes in `mask`.
    #[inline(always)]
    pub(crate) fn record_points(&mut self, mask: &[bool; W], w: &[L]) {
        for (m, wp) in self.max_down.iter_mut().zip(w) {
            for l in 0..W {
                m[l] = if mask[l] { m[l].max(-wp[l]) } else { m[l] };
            }
        }
    }

    #[inline(always)]
    pub(crate) fn record_point_accels(&mut self, mask: &[bool; W], a: &[L]) {
        for (m, ap) in self.max_deck_accel.iter_mut().zip(a) {
            for l in 0..W {
                m[l] = if mask[l] { m[l].max(ap[l].abs()) } else { m[l] };
            }
        }
    }

    /// Contact forces on the structure (upward positive) at each lane's `time`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn record_contacts(
        &mut self,
        mask: &[bool; W],
        time: &L,
        dt: f64,
        force: &[L],
        wheels: &[L],
        active: &[[bool; W]],
        x: &[L],
    ) {
        let mut airborne = [false; W];
        for c in 0..force.len() {
            for l in 0..W {
                // + 0.0 turns the −0.0 of a lifted wheel into 0.
                let compression = -force[c][l] / wheels[c][l] + 0.0;
                if mask[l] {
                    self.min_contact_force[l] = self.min_contact_force[l].min(compression);
                }
                let lost = match self.law {
                    ContactLaw::Bilateral => compression < 0.0,
                    ContactLaw::Unilateral => !active[c][l],
                };
                airborne[l] |= lost && mask[l];
                if lost && mask[l] && self.loss[l].is_none() {
                    self.loss[l] = Some(LossOfContact {
                        time: time[l],
                        contact: c,
                        position: x[c][l],
                    });
                }
            }
        }
        if self.law == ContactLaw::Unilateral {
            for l in 0..W {
                if airborne[l] {
                    self.airborne_time[l] += dt;
                }
            }
        }
    }

    #[inline(always)]
    pub(crate) fn record_car(&mut self, mask: &[bool; W], accel: &L, disp_change: &L) {
        for l in 0..W {
            if mask[l] {
                self.max_car_accel[l] = self.max_car_accel[l].max(accel[l]);
                self.max_car_disp_change[l] = self.max_car_disp_change[l].max(disp_change[l]);
            }
        }
    }

    #[inline(always)]
    pub(crate) fn record_solver(
        &mut self,
        mask: &[bool; W],
        iterations: &[u32; W],
        converged: &[bool; W],
    ) {
        for l in 0..W {
            if mask[l] {
                self.steps[l] += 1;
                self.total_iterations[l] += iterations[l] as u64;
                self.max_iterations[l] = self.max_iterations[l].max(iterations[l]);
                self.unconverged_steps[l] += (!converged[l]) as u64;
            }
        }
    }

    pub(crate) fn mark_nonfinite(&mut self, l: usize, time: f64) {
        self.nonfinite_time[l] = Some(time);
    }

    /// Lane `l`'s scenario, as `MetricsAccumulator::finish` gives it.
    pub(crate) fn finish(&self, l: usize) -> ScenarioMetrics {
        let mut max_deck_accel = crate::alloc::padded_with(self.points, 0.0);
        for (m, a) in max_deck_accel.iter_mut().zip(&self.max_deck_accel) {
            *m = a[l];
        }
        debug_assert!(self.accel_points <= self.points);
        let mut max_down = crate::alloc::padded(self.points);
        for (m, d) in max_down.iter_mut().zip(&self.max_down) {
            *m = d[l];
        }
        ScenarioMetrics {
            max_down,
            max_deck_accel,
            min_contact_force: self.min_contact_force[l],
            static_wheel_load: self.static_wheel_load[l],
            loss: self.loss[l],
            airborne_time: self.airborne_time[l],
            max_car_accel: self.max_car_accel[l],
            max_car_disp_change: self.max_car_disp_change[l],
            steps: self.steps[l],
            total_iterations: self.total_iterations[l],
            max_iterations: self.max_iterations[l],
            unconverged_steps: self.unconverged_steps[l],
            nonfinite_time: self.nonfinite_time[l],
            max_moment: Vec::new(),
        }
    }
}
