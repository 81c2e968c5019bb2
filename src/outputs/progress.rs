//! Progress of long runs: a bar on a terminal; elsewhere (a batch job's log) one line every
//! 30 s with what is done, the rate and the time left.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How often a log line is written when stderr is not a terminal (the environment variable
/// `VBISWEEP_LOG_EVERY`, in seconds, changes it).
pub const LOG_EVERY: Duration = Duration::from_secs(30);

fn log_every() -> Duration {
    std::env::var("VBISWEEP_LOG_EVERY")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .map(Duration::from_secs_f64)
        .unwrap_or(LOG_EVERY)
}

/// The progress of a run, thread-safe. The bar, the rate and the time left are in
/// scenario-steps (the work: a slow crossing takes more steps than a fast one, so counting
/// scenarios misjudges the time left); the scenario count is shown beside them.
pub struct Progress {
    bar: ProgressBar,
    log: Option<Log>,
    scenarios_total: u64,
    scenarios_done: AtomicU64,
    steps_total: u64,
    steps_done: AtomicU64,
    /// Done before this process started (a resumed run): not part of the rate.
    steps_before: u64,
    start: Instant,
}

struct Log {
    name: String,
    last: Mutex<Instant>,
    every: Duration,
}

/// What a run is and has done, in scenarios and scenario-steps.
#[derive(Debug, Clone, Copy)]
pub struct Work {
    pub scenarios: u64,
    pub steps: u64,
}

impl Progress {
    /// A bar on a terminal, log lines elsewhere; nothing at all when `show` is false.
    pub fn new(name: &str, total: Work, done: Work, show: bool) -> Progress {
        Progress::with_period(name, total, done, show, log_every())
    }

    /// As [`Progress::new`], logging every `every` (tests use a short period).
    pub fn with_period(
        name: &str,
        total: Work,
        done: Work,
        show: bool,
        every: Duration,
    ) -> Progress {
        let terminal = std::io::stderr().is_terminal();
        let bar = if show && terminal {
            let pb = ProgressBar::new(total.steps);
            pb.set_style(
                ProgressStyle::with_template("{bar:40} {percent:>3} %  {msg}  ETA {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            pb.set_message(format!("{}/{} scenarios", done.scenarios, total.scenarios));
            pb.inc(done.steps);
            // The steps done before a resume are not this process's rate: the ETA starts here.
            pb.reset_eta();
            pb
        } else {
            ProgressBar::hidden()
        };
        let now = Instant::now();
        let log = (show && !terminal).then(|| Log {
            name: name.to_string(),
            last: Mutex::new(now),
            every,
        });
        Progress {
            bar,
            log,
            scenarios_total: total.scenarios,
            scenarios_done: AtomicU64::new(done.scenarios),
            steps_total: total.steps.max(1),
            steps_done: AtomicU64::new(done.steps),
            steps_before: done.steps,
            start: now,
        }
    }

    /// `scenarios` more done, `steps` scenario-steps between them.
    pub fn inc(&self, scenarios: usize, steps: u64) {
        let done = self
            .scenarios_done
            .fetch_add(scenarios as u64, Ordering::Relaxed)
            + scenarios as u64;
        let steps_done = self.steps_done.fetch_add(steps, Ordering::Relaxed) + steps;
        if !self.bar.is_hidden() {
            self.bar
                .set_message(format!("{done}/{} scenarios", self.scenarios_total));
            self.bar.inc(steps);
        }
        if let Some(l) = &self.log {
            let Ok(mut last) = l.last.try_lock() else {
                return;
            };
            if last.elapsed() < l.every {
                return;
            }
            *last = Instant::now();
            let t = self.start.elapsed().as_secs_f64();
            let rate = (steps_done - self.steps_before) as f64 / t.max(1e-9);
            let left = self.steps_total.saturating_sub(steps_done) as f64 / rate.max(1e-9);
            eprintln!(
                "{}: {done}/{} scenarios ({:.0} % of the work), {:.3e} scenario-steps/s, {} left",
                l.name,
                self.scenarios_total,
                100.0 * steps_done as f64 / self.steps_total as f64,
                rate,
                human_seconds(left)
            );
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// "42 s", "3.5 min", "2.1 h".
pub fn human_seconds(s: f64) -> String {
    if !s.is_finite() {
        "?".into()
    } else if s < 1.0 {
        "under a second".into()
    } else if s < 90.0 {
        format!("{s:.0} s")
    } else if s < 5400.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}
