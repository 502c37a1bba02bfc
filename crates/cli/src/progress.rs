//! A minimal progress bar on stderr for runs long enough to need one, over the whole run: the
//! simulation, `[#####.....] 42% t = 12.3 s`, then the output phase, one labelled bar per
//! phase (`writing trajectory.csv [###.......] 31%`, `plotting paths (1/4)`), so a long CSV
//! write is not a silent wait.
//!
//! It draws nothing when disabled, when stderr is not a terminal, or during the first second of
//! the run (a run that finishes sooner never shows a bar); after that it redraws at most ten
//! times a second, and [`Progress::finish`] (or dropping it) clears the line. The environment
//! variable [`PROGRESS_ENV`] (`TOWFLEET_PROGRESS`) overrides the terminal test: `always` draws
//! on any stderr (a CI log, a test that watches a run), `never` draws nothing.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// The environment variable that overrides whether the bar is drawn: `always`, `never`, or
/// (unset or anything else) only when stderr is a terminal.
pub const PROGRESS_ENV: &str = "TOWFLEET_PROGRESS";

/// Nothing is drawn before the run has taken this long.
const DELAY: Duration = Duration::from_secs(1);
/// Smallest time between two redraws.
const INTERVAL: Duration = Duration::from_millis(100);
/// Width of the bar in characters.
const BAR_WIDTH: usize = 30;

/// A progress bar on stderr, fed by the simulation's progress callback.
///
/// # Example
///
/// ```
/// use towfleet_cli::progress::Progress;
/// let mut progress = Progress::new(1000, true);
/// let mut callback = |step: u64, total: u64, t: f64| progress.update(step, total, t);
/// for step in 0..=1000 {
///     callback(step, 1000, step as f64 * 0.01);
/// }
/// progress.finish();
/// ```
#[derive(Debug)]
pub struct Progress {
    total: u64,
    enabled: bool,
    start: Instant,
    last_draw: Option<Instant>,
    /// Length of the last line drawn (characters), to clear it.
    drawn: usize,
}

impl Progress {
    /// A progress bar for a run of `total_steps` steps (a later [`Progress::update`] with a
    /// non-zero total replaces it). It draws only if `enabled` and stderr is a terminal (or
    /// [`PROGRESS_ENV`] says `always`; `never` turns it off).
    pub fn new(total_steps: u64, enabled: bool) -> Self {
        let draw = match std::env::var(PROGRESS_ENV).as_deref() {
            Ok("always") => true,
            Ok("never") => false,
            _ => std::io::stderr().is_terminal(),
        };
        Progress {
            total: total_steps,
            enabled: enabled && draw,
            start: Instant::now(),
            last_draw: None,
            drawn: 0,
        }
    }

    /// Report that `step` of `total` steps are done at simulated time `t` (s); redraws the bar
    /// when it is due. Cheap enough to call on every step.
    pub fn update(&mut self, step: u64, total: u64, t: f64) {
        if !self.enabled {
            return;
        }
        if total > 0 {
            self.total = total;
        }
        let total = self.total;
        self.draw_if_due(|| render(step, total, t));
    }

    /// Report that `done` of `total` units (rows, figures) of the output phase `label` are
    /// done; redraws the bar when it is due. Cheap enough to call often.
    pub fn phase(&mut self, label: &str, done: u64, total: u64) {
        if self.enabled {
            self.draw_if_due(|| render_phase(label, done, total));
        }
    }

    /// Report that `done` of `total` items (runs of a sweep) are done, at `rate` items per
    /// second: `label [#####.....]  42% 420/1000 runs, 35.2 runs/s, 16 s left`. Cheap enough
    /// to call often.
    pub fn counter(&mut self, label: &str, done: u64, total: u64, rate: f64) {
        if self.enabled {
            self.draw_if_due(|| render_counter(label, done, total, rate));
        }
    }

    /// Draws `line()` if the delay has passed and the last draw is old enough.
    fn draw_if_due(&mut self, line: impl FnOnce() -> String) {
        let now = Instant::now();
        if now.duration_since(self.start) < DELAY {
            return;
        }
        if self
            .last_draw
            .is_some_and(|last| now.duration_since(last) < INTERVAL)
        {
            return;
        }
        self.last_draw = Some(now);
        let line = line();
        let pad = self.drawn.saturating_sub(line.chars().count());
        let mut err = std::io::stderr().lock();
        // A progress bar that cannot be drawn is not worth failing a run for.
        let _ = write!(err, "\r{line}{:pad$}", "");
        let _ = err.flush();
        self.drawn = line.chars().count();
    }

    /// Clear the bar's line, if anything was drawn. Called by `Drop` too.
    pub fn finish(&mut self) {
        if self.drawn > 0 {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\r{:width$}\r", "", width = self.drawn);
            let _ = err.flush();
            self.drawn = 0;
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// `[#####.....]` for the fraction `done / total` (clamped), and the floored percentage.
fn bar(done: u64, total: u64) -> (String, u32) {
    let frac = if total == 0 {
        1.0
    } else {
        (done as f64 / total as f64).clamp(0.0, 1.0)
    };
    let filled = ((frac * BAR_WIDTH as f64).floor() as usize).min(BAR_WIDTH);
    let percent = (frac * 100.0).floor() as u32;
    (
        format!("[{}{}]", "#".repeat(filled), ".".repeat(BAR_WIDTH - filled)),
        percent,
    )
}

/// An output phase's text: `writing trajectory.csv [###.......]  31%` (an empty phase is done).
fn render_phase(label: &str, done: u64, total: u64) -> String {
    let (bar, percent) = bar(done, total);
    format!("{label} {bar} {percent:>3}%")
}

/// A counter's text: `label [#####.....]  42% 420/1000 runs, 35.2 runs/s, 16 s left` (no rate
/// and no estimate before the first item is done).
fn render_counter(label: &str, done: u64, total: u64, rate: f64) -> String {
    let (bar, percent) = bar(done, total);
    let mut line = format!("{label} {bar} {percent:>3}% {done}/{total} runs");
    if rate.is_finite() && rate > 0.0 {
        let left = total.saturating_sub(done) as f64 / rate;
        line.push_str(&format!(
            ", {} runs/s, {} left",
            rate_text(rate),
            duration_text(left)
        ));
    }
    line
}

/// A rate with three significant digits: `35.2`, `1234`, `0.512`.
fn rate_text(rate: f64) -> String {
    if rate >= 100.0 {
        format!("{rate:.0}")
    } else if rate >= 10.0 {
        format!("{rate:.1}")
    } else {
        format!("{rate:.2}")
    }
}

/// A duration for an estimate: `16 s`, `3 min 20 s`, `2 h 05 min`.
fn duration_text(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    if s < 60 {
        format!("{s} s")
    } else if s < 3600 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{} h {:02} min", s / 3600, (s % 3600) / 60)
    }
}

/// The bar's text: `[#####.....] 42% t = 12.3 s` (the percentage is of steps; an unknown total
/// shows only the time).
fn render(step: u64, total: u64, t: f64) -> String {
    if total == 0 {
        return format!("t = {t:.1} s");
    }
    let (bar, percent) = bar(step, total);
    format!("{bar} {percent:>3}% t = {t:.1} s")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_bar_percent_and_time() {
        let line = render(42, 100, 12.34);
        assert_eq!(
            line,
            format!("[{}{}]  42% t = 12.3 s", "#".repeat(12), ".".repeat(18))
        );
        assert_eq!(
            render(0, 10, 0.0),
            format!("[{}]   0% t = 0.0 s", ".".repeat(30))
        );
        assert_eq!(
            render(10, 10, 5.0),
            format!("[{}] 100% t = 5.0 s", "#".repeat(30))
        );
        assert_eq!(
            render(20, 10, 5.0),
            format!("[{}] 100% t = 5.0 s", "#".repeat(30))
        );
        assert_eq!(render(3, 0, 1.26), "t = 1.3 s");
    }

    #[test]
    fn renders_output_phases() {
        assert_eq!(
            render_phase("writing trajectory.csv", 31, 100),
            format!(
                "writing trajectory.csv [{}{}]  31%",
                "#".repeat(9),
                ".".repeat(21)
            )
        );
        assert_eq!(
            render_phase("plotting yaw (4/4)", 4, 4),
            format!("plotting yaw (4/4) [{}] 100%", "#".repeat(30))
        );
        assert_eq!(
            render_phase("writing trajectory.csv", 0, 0),
            format!("writing trajectory.csv [{}] 100%", "#".repeat(30))
        );
    }

    #[test]
    fn renders_counters_with_rate_and_time_left() {
        assert_eq!(
            render_counter("sweep x", 42, 100, 2.0),
            format!(
                "sweep x [{}{}]  42% 42/100 runs, 2.00 runs/s, 29 s left",
                "#".repeat(12),
                ".".repeat(18)
            )
        );
        assert_eq!(
            render_counter("s", 0, 10, 0.0),
            format!("s [{}]   0% 0/10 runs", ".".repeat(30))
        );
        assert_eq!(duration_text(200.0), "3 min 20 s");
        assert_eq!(duration_text(7500.0), "2 h 05 min");
        assert_eq!(rate_text(1234.4), "1234");
        assert_eq!(rate_text(35.24), "35.2");
    }

    #[test]
    fn disabled_progress_draws_nothing() {
        let mut p = Progress::new(10, false);
        p.update(5, 10, 1.0);
        p.phase("writing trajectory.csv", 5, 10);
        assert_eq!(p.drawn, 0);
        assert!(p.last_draw.is_none());
    }
}
