//! Progress bars (indicatif, with ETA) and per-stage timing for the track runner: one
//! [`TrackProgress`] implements the methods crate's [`Progress`] trait, draws a bar per stage
//! unless quiet, and records how long each stage took and how many cache entries it reused.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use nonrigid_methods::Progress;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// How long one stage of one family took.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageTime {
    /// The family (or `track` for the runner's own stages).
    pub family: String,
    /// The stage's name.
    pub stage: String,
    /// Steps (meshes, rows) in the stage.
    pub steps: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Per-mesh results found in the cache.
    pub cache_hits: u64,
    /// Per-mesh results computed (and stored).
    pub cache_misses: u64,
}

struct Active {
    stage: String,
    steps: usize,
    start: Instant,
    bar: ProgressBar,
    hits_at_start: u64,
    misses_at_start: u64,
}

/// Progress bars plus a record of stage times.
pub struct TrackProgress {
    quiet: bool,
    family: Mutex<String>,
    active: Mutex<Option<Active>>,
    done: Mutex<Vec<StageTime>>,
    hits: AtomicU64,
    misses: AtomicU64,
}

impl TrackProgress {
    /// Bars on stderr (hidden when `quiet` or when stderr is not a terminal).
    pub fn new(quiet: bool) -> Self {
        TrackProgress {
            quiet,
            family: Mutex::new("track".into()),
            active: Mutex::new(None),
            done: Mutex::new(Vec::new()),
            hits: AtomicU64::new(0),
            misses: AtomicU64::new(0),
        }
    }

    /// Names the family whose stages follow (shown in the bars and the timings).
    pub fn set_family(&self, family: &str) {
        *lock(&self.family) = family.to_string();
    }

    /// Prints a line above the bars, unless quiet.
    pub fn println(&self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }

    /// All finished stages so far, in order.
    pub fn stages(&self) -> Vec<StageTime> {
        lock(&self.done).clone()
    }

    /// Total cache hits and misses reported so far.
    pub fn cache_counts(&self) -> (u64, u64) {
        (
            self.hits.load(Ordering::Relaxed),
            self.misses.load(Ordering::Relaxed),
        )
    }

    fn bar(&self, label: &str, total: usize) -> ProgressBar {
        if self.quiet {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
        // The template is a constant; a parse failure would be a bug, so fall back to the default.
        let style = ProgressStyle::with_template(
            "{prefix:>28} [{bar:30}] {pos}/{len} {elapsed_precise} ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(label.to_string());
        bar
    }

    fn close(&self, a: Active) {
        a.bar.finish_and_clear();
        let seconds = a.start.elapsed().as_secs_f64();
        let t = StageTime {
            family: lock(&self.family).clone(),
            stage: a.stage,
            steps: a.steps,
            seconds,
            cache_hits: self.hits.load(Ordering::Relaxed) - a.hits_at_start,
            cache_misses: self.misses.load(Ordering::Relaxed) - a.misses_at_start,
        };
        if !self.quiet {
            eprintln!(
                "  {:<12} {:<28} {:>6} steps {:>8.2} s{}",
                t.family,
                t.stage,
                t.steps,
                t.seconds,
                if t.cache_hits + t.cache_misses > 0 {
                    format!(
                        "  (cache: {} reused, {} computed)",
                        t.cache_hits, t.cache_misses
                    )
                } else {
                    String::new()
                }
            );
        }
        lock(&self.done).push(t);
    }
}

/// Locks a mutex, recovering the data if a panicking thread poisoned it (timings only).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Progress for TrackProgress {
    fn start_stage(&self, name: &str, total: usize) {
        let label = format!("{}: {}", lock(&self.family), name);
        let new = Active {
            stage: name.to_string(),
            steps: total,
            start: Instant::now(),
            bar: self.bar(&label, total),
            hits_at_start: self.hits.load(Ordering::Relaxed),
            misses_at_start: self.misses.load(Ordering::Relaxed),
        };
        // A stage started before the previous one finished closes the previous one.
        let prev = lock(&self.active).replace(new);
        if let Some(p) = prev {
            self.close(p);
        }
    }

    fn tick(&self) {
        if let Some(a) = lock(&self.active).as_ref() {
            a.bar.inc(1);
        }
    }

    fn finish_stage(&self) {
        let a = lock(&self.active).take();
        if let Some(a) = a {
            self.close(a);
        }
    }

    fn cache_event(&self, hit: bool) {
        let c = if hit { &self.hits } else { &self.misses };
        c.fetch_add(1, Ordering::Relaxed);
    }
}

/// Times a closure as a runner stage with a bar of `total` steps driven by the closure.
pub fn timed<T>(
    p: &TrackProgress,
    family: &str,
    stage: &str,
    total: usize,
    f: impl FnOnce() -> T,
) -> T {
    p.set_family(family);
    p.start_stage(stage, total);
    let out = f();
    p.finish_stage();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_stages_and_cache_counts() {
        let p = TrackProgress::new(true);
        p.set_family("snu");
        p.start_stage("a", 3);
        p.cache_event(true);
        p.cache_event(false);
        p.cache_event(true);
        p.tick();
        p.finish_stage();
        p.start_stage("b", 1);
        p.start_stage("c", 1); // closes b
        p.finish_stage();
        let s = p.stages();
        assert_eq!(s.len(), 3);
        assert_eq!((s[0].family.as_str(), s[0].stage.as_str()), ("snu", "a"));
        assert_eq!((s[0].cache_hits, s[0].cache_misses), (2, 1));
        assert_eq!((s[1].cache_hits, s[1].cache_misses), (0, 0));
        assert_eq!(p.cache_counts(), (2, 1));
    }
}
