//! What an observer of one lane sees: that lane's numbers copied out of the lanes into one
//! scenario's vectors, as a `Snapshot` holds them (each kind of lanes fills them in its
//! `LaneSet::observe`). The vectors keep their room from step to step (what allocates is
//! an observed lane's own: the start's shapes, and a moving force's under the exact
//! integrator, evaluated through the model); unobserved lanes pay one test a step.

use super::lanes::L;
use crate::stepper::{Snapshot, Watch};

/// One lane's snapshot, owned.
#[derive(Default)]
pub(crate) struct LaneView {
    pub contact_x: Vec<f64>,
    pub elevation: Vec<f64>,
    pub contact_phi: Vec<f64>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub y: Vec<f64>,
    pub ydd: Vec<f64>,
    pub force: Vec<f64>,
    pub wheels: Vec<f64>,
    pub point_deflection: Vec<f64>,
}

/// `out` becomes lane `l` of `lanes`.
pub(crate) fn lane_of(out: &mut Vec<f64>, lanes: &[L], l: usize) {
    out.clear();
    out.extend(lanes.iter().map(|v| v[l]));
}

impl LaneView {
    /// The modes and the tracked points of lane `l` (what every kind of lanes shows).
    pub fn structure(&mut self, l: usize, q: &[L], qd: &[L], wpoint: &[L]) {
        lane_of(&mut self.q, q, l);
        lane_of(&mut self.qd, qd, l);
        lane_of(&mut self.point_deflection, wpoint, l);
    }

    /// Shows the view to `watch`.
    pub fn show(&self, watch: &mut dyn Watch, time: f64, step: usize, omega: &[f64], it: u32) {
        watch.record(&Snapshot {
            time,
            step,
            contact_x: &self.contact_x,
            elevation: &self.elevation,
            contact_phi: &self.contact_phi,
            q: &self.q,
            qd: &self.qd,
            omega,
            y: &self.y,
            ydd: &self.ydd,
            force: &self.force,
            wheels: &self.wheels,
            point_deflection: &self.point_deflection,
            iterations: it,
        });
    }
}
