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

/// The progress of `total` units (scenarios), thread-safe.
pub struct Progress {
    bar: ProgressBar,
    log: Option<Log>,
}

struct Log {
    name: String,
    total: u64,
    done: AtomicU64,
    start: Instant,
    last: Mutex<Instant>,
    every: Duration,
}

impl Progress {
    /// A bar on a terminal, log lines elsewhere; nothing at all when `show` is false.
    pub fn new(name: &str, total: usize, done: usize, show: bool) -> Progress {
        Progress::with_period(name, total, done, show, log_every())
    }

    /// As [`Progress::new`], logging every `every` (tests use a short period).
    pub fn with_period(
        name: &str,
        total: usize,
        done: usize,
        show: bool,
        every: Duration,
    ) -> Progress {
        let terminal = std::io::stderr().is_terminal();
        let bar = if show && terminal {
            let pb = ProgressBar::new(total as u64);
            pb.set_style(
                ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} scenarios  {per_sec}  ETA {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            pb.inc(done as u64);
            pb
        } else {
            ProgressBar::hidden()
        };
        let now = Instant::now();
        let log = (show && !terminal).then(|| Log {
            name: name.to_string(),
            total: total as u64,
            done: AtomicU64::new(done as u64),
            start: now,
            last: Mutex::new(now),
            every,
        });
        Progress { bar, log }
    }

    /// `n` more units done.
    pub fn inc(&self, n: usize) {
        self.bar.inc(n as u64);
        if let Some(l) = &self.log {
            let done = l.done.fetch_add(n as u64, Ordering::Relaxed) + n as u64;
            let Ok(mut last) = l.last.try_lock() else {
                return;
            };
            if last.elapsed() < l.every {
                return;
            }
            *last = Instant::now();
            let t = l.start.elapsed().as_secs_f64();
            let rate = done as f64 / t.max(1e-9);
            let left = (l.total.saturating_sub(done)) as f64 / rate.max(1e-9);
            eprintln!(
                "{}: {done}/{} scenarios ({:.0} %), {:.3e} scenarios/s, {} left",
                l.name,
                l.total,
                100.0 * done as f64 / l.total.max(1) as f64,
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
