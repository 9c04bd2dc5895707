//! Progress reporting: an indicatif bar on a terminal, periodic log lines otherwise.

/// `eprintln!` that ignores write errors: a worker whose log reader went away (a closed
/// pipe) goes on with its work.
macro_rules! log_line {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stderr().lock(), $($t)*);
    }};
}

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// How progress is shown.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgressMode {
    /// A bar when stderr is a terminal, else log lines.
    #[default]
    Auto,
    /// Always the bar.
    Bar,
    /// Always log lines.
    Log,
    /// Nothing.
    Quiet,
}

/// Reports shapes done against a total.
pub struct Progress {
    bar: Option<ProgressBar>,
    log_every: Option<Duration>,
    last_log: Instant,
    start: Instant,
    total: Option<u64>,
    done: u64,
    failed: u64,
    points: u64,
}

impl Progress {
    /// A reporter for `total` shapes (`None`: not known in advance).
    pub fn new(mode: ProgressMode, total: Option<u64>) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = match mode {
            ProgressMode::Bar => true,
            ProgressMode::Auto => tty,
            _ => false,
        };
        let bar = bar.then(|| {
            let b = ProgressBar::with_draw_target(total, ProgressDrawTarget::stderr());
            let template = if total.is_some() {
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} shapes, {msg}, {eta} left"
            } else {
                "{spinner} [{elapsed_precise}] {pos} shapes {msg}"
            };
            b.set_style(ProgressStyle::with_template(template).expect("valid template"));
            b.set_message("0 points, 0 failed");
            b.enable_steady_tick(Duration::from_millis(200));
            b
        });
        let log_every = (mode == ProgressMode::Log || (mode == ProgressMode::Auto && !tty))
            .then(|| Duration::from_secs(10));
        Self {
            bar,
            log_every,
            last_log: Instant::now(),
            start: Instant::now(),
            total,
            done: 0,
            failed: 0,
            points: 0,
        }
    }

    /// One more shape finished (failed or not) with `points` rows.
    pub fn shape_done(&mut self, failed: bool, points: u64) {
        self.done += 1;
        self.failed += failed as u64;
        self.points += points;
        if let Some(b) = &self.bar {
            b.set_position(self.done);
            b.set_message(format!(
                "{} points, {} failed",
                human_count(self.points),
                self.failed
            ));
        }
        if let Some(every) = self.log_every
            && (self.last_log.elapsed() >= every || Some(self.done) == self.total)
        {
            self.last_log = Instant::now();
            let line = log_text(
                self.start.elapsed().as_secs_f64(),
                self.done,
                self.total,
                self.points,
                self.failed,
            );
            log_line!("{line}");
        }
    }

    /// Prints a line above the bar (or to stderr).
    pub fn println(&self, line: &str) {
        match &self.bar {
            Some(b) => b.println(line),
            None => log_line!("{line}"),
        }
    }

    /// Removes the bar; in log mode prints the final count unless the last line did.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        if self.log_every.is_some() && self.done > 0 && Some(self.done) != self.total {
            log_line!(
                "[{:>7.1}s] {} shapes, {} points, {} failed",
                self.start.elapsed().as_secs_f64(),
                self.done,
                human_count(self.points),
                self.failed
            );
        }
    }
}

/// A log line of progress after `secs`: shapes done of the total (`?` when not known), points,
/// failures and, while shapes are left of a known total, the time left at the rate so far.
pub fn log_text(secs: f64, done: u64, total: Option<u64>, points: u64, failed: u64) -> String {
    let mut s = format!(
        "[{secs:>7.1}s] {done}/{} shapes, {} points, {failed} failed",
        total.map_or("?".to_string(), |t| t.to_string()),
        human_count(points),
    );
    if let Some(t) = total
        && done > 0
        && done < t
    {
        let left = secs / done as f64 * (t - done) as f64;
        s += &format!(", about {left:.0} s left");
    }
    s
}

/// `1234567` as `1.23M`.
pub fn human_count(n: u64) -> String {
    let f = n as f64;
    if f >= 1e9 {
        format!("{:.2}G", f / 1e9)
    } else if f >= 1e6 {
        format!("{:.2}M", f / 1e6)
    } else if f >= 1e3 {
        format!("{:.1}k", f / 1e3)
    } else {
        n.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_line_gives_the_total_and_the_time_left() {
        assert_eq!(
            log_text(10.0, 2, Some(7), 1_500_000, 1),
            "[   10.0s] 2/7 shapes, 1.50M points, 1 failed, about 25 s left"
        );
        // Done, or no total known: no time left.
        assert_eq!(
            log_text(35.0, 7, Some(7), 3_330_000, 0),
            "[   35.0s] 7/7 shapes, 3.33M points, 0 failed"
        );
        assert_eq!(
            log_text(3.0, 2, None, 999, 0),
            "[    3.0s] 2/? shapes, 999 points, 0 failed"
        );
    }
}
