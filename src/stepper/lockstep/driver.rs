//! The time loop every kind of lane group shares: step every live lane; when a lane's
//! scenario ends (its window, or a blow-up), record its metrics and refill the lane with the
//! slice's next scenario at once, so that crossings of different lengths never leave lanes
//! idle except at the slice's very end. An observed scenario (a time history) has its lane
//! shown to its observer after every step, in the same pass.

use super::lanes::{L, Mask, W};
use crate::metrics::{LaneMetrics, ScenarioMetrics};
use crate::stepper::Watch;

/// Which scenario each lane runs and how far it has got.
pub(crate) struct Clock {
    /// The scenario's index in the slice (`usize::MAX`: never filled).
    pub scenario: [usize; W],
    /// The lanes stepping.
    pub live: Mask,
    pub step: [usize; W],
    pub steps: [usize; W],
    pub time: L,
}

impl Clock {
    pub fn new() -> Clock {
        Clock {
            scenario: [usize::MAX; W],
            live: [false; W],
            step: [0; W],
            steps: [0; W],
            time: L::ZERO,
        }
    }

    /// Lane `l` starts the slice's `scenario`-th scenario, of `steps` steps, at t = 0.
    pub fn start(&mut self, l: usize, scenario: usize, steps: usize) {
        self.scenario[l] = scenario;
        self.live[l] = true;
        self.step[l] = 0;
        self.steps[l] = steps;
        self.time[l] = 0.0;
    }

    /// Every live lane on to its next step (time = step · dt, not a running sum).
    #[inline(always)]
    pub fn tick(&mut self, dt: f64) {
        for l in 0..W {
            self.step[l] += self.live[l] as usize;
            self.time[l] = self.step[l] as f64 * dt;
        }
    }
}

/// A lane group's state as the time loop drives it.
pub(crate) trait LaneSet {
    fn clock(&self) -> &Clock;
    /// Lane `l` takes the slice's `k`-th scenario: its state at t = 0, recorded into `acc`
    /// (after `acc.reset`). False if it has no step to take (its metrics are final).
    fn fill(&mut self, l: usize, k: usize, acc: &mut LaneMetrics<L>) -> bool;
    /// One step of every live lane; returns the lanes whose state is finite.
    fn step(&mut self, acc: &mut LaneMetrics<L>) -> Mask;
    /// Lane `l` has ended: it stops stepping (and lets go of its scenario's tables).
    fn release(&mut self, l: usize);
    /// Lane `l`'s modal state, q then q̇ (`ScenarioMetrics::final_state`).
    fn modal_state(&self, l: usize) -> Vec<f64>;
    /// Shows lane `l` as it stands (after its start, or after a step whose state is
    /// `finite` or not) to `watch`, as one scenario's `Snapshot`.
    fn observe(&mut self, l: usize, finite: bool, watch: &mut dyn Watch);
}

/// Lane `l` of the modal coordinates and velocities, q then q̇.
pub(crate) fn lane_state(q: &[L], qd: &[L], l: usize) -> Vec<f64> {
    q.iter().chain(qd).map(|v| v[l]).collect()
}

/// A slice's observers: one per scenario of the slice (None: not observed), or none at all.
pub(crate) type Watches<'a> = &'a mut [Option<Box<dyn Watch>>];

/// Runs the `scenarios` of a slice through `lanes`; returns their metrics in the slice's
/// order and the lane-steps executed (W per group step). `progress(1)` per scenario done;
/// `watches[k]` (if any) sees the slice's k-th scenario at its start and after every step.
#[inline(always)]
pub(crate) fn drive<T: LaneSet>(
    lanes: &mut T,
    acc: &mut LaneMetrics<L>,
    scenarios: usize,
    progress: &(dyn Fn(usize) + Sync),
    watches: Watches,
) -> (Vec<ScenarioMetrics>, u64) {
    let mut executed = 0u64;
    // Tested once per step: a slice without observers pays one predicted branch.
    let observed = watches.iter().any(Option::is_some);
    let mut run = Run {
        out: vec![None; scenarios],
        next: 0,
        progress,
        watches,
    };
    for l in 0..W {
        refill(lanes, acc, &mut run, l);
    }
    while lanes.clock().live.contains(&true) {
        executed += W as u64;
        let finite = lanes.step(acc);
        if observed {
            for l in 0..W {
                let k = lanes.clock().scenario[l];
                if let (true, Some(w)) = (lanes.clock().live[l], run.watch(k)) {
                    lanes.observe(l, finite[l], w);
                }
            }
        }
        for l in 0..W {
            let c = lanes.clock();
            if !c.live[l] || (finite[l] && c.step[l] < c.steps[l]) {
                continue;
            }
            if !finite[l] {
                // A blown-up scenario stops here; what it computed so far is kept and flagged.
                acc.mark_nonfinite(l, c.time[l]);
            }
            let k = c.scenario[l];
            run.finish(lanes, acc, l, k);
            refill(lanes, acc, &mut run, l);
        }
    }
    let metrics = run
        .out
        .into_iter()
        .map(|m| m.expect("every scenario of a slice runs to its end"))
        .collect();
    (metrics, executed)
}

/// Where a slice's run stands: its metrics so far, the next scenario to start, and its
/// observers.
struct Run<'a, 'w> {
    out: Vec<Option<ScenarioMetrics>>,
    next: usize,
    progress: &'a (dyn Fn(usize) + Sync),
    watches: Watches<'w>,
}

impl Run<'_, '_> {
    /// Lane `l`'s scenario, the slice's k-th, is done: its metrics and final state kept,
    /// the lane let go.
    fn finish<T: LaneSet>(&mut self, lanes: &mut T, acc: &mut LaneMetrics<L>, l: usize, k: usize) {
        let mut m = acc.finish(l);
        m.final_state = lanes.modal_state(l);
        self.out[k] = Some(m);
        (self.progress)(1);
        lanes.release(l);
    }

    /// The slice's k-th scenario's observer, if it has one.
    fn watch(&mut self, k: usize) -> Option<&mut dyn Watch> {
        match self.watches.get_mut(k) {
            Some(Some(w)) => Some(w.as_mut()),
            _ => None,
        }
    }
}

/// Puts the slice's next scenario (if any) into lane `l`; a scenario with no step to take
/// finishes at once and the next one is tried.
fn refill<T: LaneSet>(lanes: &mut T, acc: &mut LaneMetrics<L>, run: &mut Run, l: usize) {
    while run.next < run.out.len() {
        let k = run.next;
        run.next += 1;
        let steps = lanes.fill(l, k, acc);
        if let Some(w) = run.watch(k) {
            lanes.observe(l, true, w);
        }
        if steps {
            return;
        }
        run.finish(lanes, acc, l, k);
    }
}
