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
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} shapes {msg} (eta {eta})"
            } else {
                "{spinner} [{elapsed_precise}] {pos} shapes {msg}"
            };
            b.set_style(ProgressStyle::with_template(template).expect("valid template"));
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
            log_line!(
                "[{:>7.1}s] {}/{} shapes, {} points, {} failed",
                self.start.elapsed().as_secs_f64(),
                self.done,
                self.total.map_or("?".to_string(), |t| t.to_string()),
                human_count(self.points),
                self.failed
            );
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
