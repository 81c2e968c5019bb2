//! The metrics of a scenario accumulated in the time loop, generic over the lane type
//! (`crate::lanes::Lanes`; the lockstep engine's `LaneMetrics<L>` holds eight scenarios),
//! every lane the same rules in the same order. Per-point maxima are kept in
//! structure-of-arrays form, so that a step records all lanes in a few vector operations;
//! nothing is allocated after `new`.

use super::{LossOfContact, ScenarioMetrics};
use crate::lanes::Lanes;
use crate::model::vehicle::ContactLaw;

/// `value` in the lanes of `mask`, `neutral` (±∞, which max or min leaves alone) in the
/// others: a running maximum then takes every lane as it is, where "the new maximum in
/// the lanes of `mask`, else the old one" was compiled as a masked store into the
/// accumulator, slow on the cores measured (docs/speed.md). The same values: max(m, −∞)
/// is m.
#[inline(always)]
fn off_as<T: Lanes>(mask: &T::PerLane<bool>, value: T, neutral: f64) -> T {
    T::select(mask, value, T::splat(neutral))
}

/// The running metrics of `T::W` scenarios, one per lane.
pub struct LaneMetrics<T: Lanes> {
    law: ContactLaw,
    points: usize,
    max_down: Vec<T>,
    /// At the deflection points only (`accel_points` of them).
    max_deck_accel: Vec<T>,
    min_contact_force: T,
    static_wheel_load: T,
    loss: T::PerLane<Option<LossOfContact>>,
    airborne_time: T,
    max_car_accel: T,
    max_car_disp_change: T,
    steps: T::PerLane<usize>,
    total_iterations: T::PerLane<u64>,
    max_iterations: T::PerLane<u32>,
    unconverged_steps: T::PerLane<u64>,
    nonfinite_time: T::PerLane<Option<f64>>,
}

impl<T: Lanes> LaneMetrics<T> {
    /// `points` tracked rows, accelerations at the first `accel_points`; every lane to be
    /// started with `reset`.
    pub fn new(points: usize, accel_points: usize, law: ContactLaw) -> LaneMetrics<T> {
        debug_assert!(accel_points <= points);
        LaneMetrics {
            law,
            points,
            // Written every step: kept off other threads' cache lines (`alloc::padded`).
            max_down: crate::alloc::padded_with(points, T::splat(f64::NEG_INFINITY)),
            max_deck_accel: crate::alloc::padded_with(accel_points, T::ZERO),
            min_contact_force: T::splat(f64::INFINITY),
            static_wheel_load: T::ZERO,
            loss: T::per_lane(None),
            airborne_time: T::ZERO,
            max_car_accel: T::ZERO,
            max_car_disp_change: T::ZERO,
            steps: T::per_lane(0),
            total_iterations: T::per_lane(0),
            max_iterations: T::per_lane(0),
            unconverged_steps: T::per_lane(0),
            nonfinite_time: T::per_lane(None),
        }
    }

    /// Lane `l` starts a new scenario.
    pub fn reset(&mut self, l: usize, static_wheel_load: f64) {
        for m in &mut self.max_down {
            m.set_lane(l, f64::NEG_INFINITY);
        }
        for m in &mut self.max_deck_accel {
            m.set_lane(l, 0.0);
        }
        self.min_contact_force.set_lane(l, f64::INFINITY);
        self.static_wheel_load.set_lane(l, static_wheel_load);
        self.loss[l] = None;
        self.airborne_time.set_lane(l, 0.0);
        self.max_car_accel.set_lane(l, 0.0);
        self.max_car_disp_change.set_lane(l, 0.0);
        self.steps[l] = 0;
        self.total_iterations[l] = 0;
        self.max_iterations[l] = 0;
        self.unconverged_steps[l] = 0;
        self.nonfinite_time[l] = None;
    }

    /// Deflections (upward positive) at the tracked points, of the lanes in `mask`. (The
    /// sign flip on the instruction set's registers keeps the loop one point at a time,
    /// all lanes in registers: `Lanes::neg_on`; the maxima stay `f64::max`.)
    #[inline(always)]
    pub fn record_points<V: pulp::Simd>(&mut self, simd: V, mask: &T::PerLane<bool>, w: &[T]) {
        for (m, wp) in self.max_down.iter_mut().zip(w) {
            *m = m.max(off_as(mask, wp.neg_on(simd), f64::NEG_INFINITY));
        }
    }

    /// |accelerations| at the deflection points (the same way: `record_points`).
    #[inline(always)]
    pub fn record_point_accels<V: pulp::Simd>(
        &mut self,
        simd: V,
        mask: &T::PerLane<bool>,
        a: &[T],
    ) {
        for (m, ap) in self.max_deck_accel.iter_mut().zip(a) {
            *m = m.max(off_as(mask, ap.abs_on(simd), f64::NEG_INFINITY));
        }
    }

    /// Contact forces on the structure (upward positive) at each lane's `time`; `dt` is
    /// the step just taken; `active(c)`: the lanes where contact c is closed (the
    /// unilateral law's loss).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn record_contacts(
        &mut self,
        mask: &T::PerLane<bool>,
        time: &T,
        dt: f64,
        force: &[T],
        wheels: &[T],
        active: impl Fn(usize) -> T::PerLane<bool>,
        x: &[T],
    ) {
        let mut airborne = T::per_lane(false);
        for c in 0..force.len() {
            // + 0 turns the −0 of a lifted wheel into 0.
            let compression = -force[c] / wheels[c] + T::ZERO;
            self.min_contact_force =
                self.min_contact_force
                    .min(off_as(mask, compression, f64::INFINITY));
            let lost = match self.law {
                ContactLaw::Bilateral => compression.lt(T::ZERO),
                ContactLaw::Unilateral => {
                    let closed = active(c);
                    let mut open = T::per_lane(false);
                    for l in 0..T::W {
                        open[l] = !closed[l];
                    }
                    open
                }
            };
            for l in 0..T::W {
                if lost[l] && mask[l] {
                    airborne[l] = true;
                    if self.loss[l].is_none() {
                        self.loss[l] = Some(LossOfContact {
                            time: time.lane(l),
                            contact: c,
                            position: x[c].lane(l),
                        });
                    }
                }
            }
        }
        if self.law == ContactLaw::Unilateral {
            for l in 0..T::W {
                if airborne[l] {
                    let t = self.airborne_time.lane(l) + dt;
                    self.airborne_time.set_lane(l, t);
                }
            }
        }
    }

    /// The car's |acceleration| and displacement change, of the lanes in `mask`.
    #[inline(always)]
    pub fn record_car(&mut self, mask: &T::PerLane<bool>, accel: &T, disp_change: &T) {
        let off = f64::NEG_INFINITY;
        self.max_car_accel = self.max_car_accel.max(off_as(mask, *accel, off));
        self.max_car_disp_change = self
            .max_car_disp_change
            .max(off_as(mask, *disp_change, off));
    }

    /// One step's iterations and convergence, of the lanes in `mask`.
    #[inline(always)]
    pub fn record_solver(
        &mut self,
        mask: &T::PerLane<bool>,
        iterations: &T::PerLane<u32>,
        converged: &T::PerLane<bool>,
    ) {
        for l in 0..T::W {
            if mask[l] {
                self.steps[l] += 1;
                self.total_iterations[l] += iterations[l] as u64;
                self.max_iterations[l] = self.max_iterations[l].max(iterations[l]);
                self.unconverged_steps[l] += (!converged[l]) as u64;
            }
        }
    }

    pub fn mark_nonfinite(&mut self, l: usize, time: f64) {
        self.nonfinite_time[l] = Some(time);
    }

    /// Lane `l`'s scenario (accelerations 0 at the rows past the deflection points).
    pub fn finish(&self, l: usize) -> ScenarioMetrics {
        let mut max_deck_accel = crate::alloc::padded_with(self.points, 0.0);
        for (m, a) in max_deck_accel.iter_mut().zip(&self.max_deck_accel) {
            *m = a.lane(l);
        }
        let mut max_down = crate::alloc::padded(self.points);
        for (m, d) in max_down.iter_mut().zip(&self.max_down) {
            *m = d.lane(l);
        }
        ScenarioMetrics {
            max_down,
            max_deck_accel,
            min_contact_force: self.min_contact_force.lane(l),
            static_wheel_load: self.static_wheel_load.lane(l),
            loss: self.loss[l],
            airborne_time: self.airborne_time.lane(l),
            max_car_accel: self.max_car_accel.lane(l),
            max_car_disp_change: self.max_car_disp_change.lane(l),
            steps: self.steps[l],
            total_iterations: self.total_iterations[l],
            max_iterations: self.max_iterations[l],
            unconverged_steps: self.unconverged_steps[l],
            nonfinite_time: self.nonfinite_time[l],
            max_moment: Vec::new(),
            final_state: Vec::new(),
            free_vibration: None,
        }
    }
}
