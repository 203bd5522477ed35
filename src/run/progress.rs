//! One progress style for `mrs train`, `mrs curriculum`, `mrs eval` and `mrs sweep`: an indicatif bar with
//! elapsed time and ETA on a terminal, and a plain line every few seconds when stderr is not a terminal
//! (piped to a file or a cluster log), so a long run never goes silent until its end.

use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Seconds between plain lines when stderr is not a terminal.
pub const PLAIN_EVERY: Duration = Duration::from_secs(10);

/// A progress display over `len` units (episodes, env steps, rounds, tasks); clones share it.
#[derive(Clone)]
pub struct Progress {
    bar: indicatif::ProgressBar,
    /// Plain-line mode: when the last line was printed.
    plain: Option<Arc<Mutex<Instant>>>,
    unit: String,
    started: Instant,
}

impl Progress {
    /// A bar of `len` `unit`s; `show` false shows nothing at all.
    pub fn new(show: bool, len: u64, unit: &str) -> Progress {
        let terminal = std::io::stderr().is_terminal();
        let bar = if show && terminal {
            indicatif::ProgressBar::new(len)
        } else {
            indicatif::ProgressBar::hidden()
        };
        // A hidden bar still counts: plain lines read its position and length.
        bar.set_length(len);
        bar.set_style(
            indicatif::ProgressStyle::with_template(&format!(
                "{{bar:30}} {{pos}}/{{len}} {unit} · {{elapsed}} elapsed, ETA {{eta}} · {{msg}}"
            ))
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        let plain = (show && !terminal).then(|| Arc::new(Mutex::new(Instant::now())));
        Progress { bar, plain, unit: unit.to_string(), started: Instant::now() }
    }

    /// Whether anything is shown.
    pub fn shown(&self) -> bool {
        !self.bar.is_hidden() || self.plain.is_some()
    }

    /// Moves to `pos` with `msg`; in plain mode prints a line at most every [`PLAIN_EVERY`].
    pub fn set(&self, pos: u64, msg: String) {
        self.bar.set_position(pos);
        let Some(last) = &self.plain else {
            self.bar.set_message(msg);
            return;
        };
        let Ok(mut last) = last.lock() else { return };
        if last.elapsed() >= PLAIN_EVERY {
            *last = Instant::now();
            eprintln!("{}", self.line(pos, &msg));
        }
    }

    /// The plain line: position, share, elapsed time, ETA and the message.
    fn line(&self, pos: u64, msg: &str) -> String {
        let len = self.bar.length().unwrap_or(0).max(1);
        let elapsed = self.started.elapsed().as_secs_f64();
        let share = pos.min(len) as f64 / len as f64;
        let eta = if share > 0.0 { elapsed * (1.0 - share) / share } else { f64::NAN };
        format!(
            "{pos}/{len} {} ({:.0}%) · {} elapsed, ETA {} · {msg}",
            self.unit,
            share * 100.0,
            clock(elapsed),
            if eta.is_finite() { clock(eta) } else { "?".into() }
        )
    }

    /// Done: the bar stays with `msg`; a plain line says so.
    pub fn finish(&self, msg: &str) {
        if self.plain.is_some() {
            eprintln!("{}", self.line(self.bar.position(), msg));
        }
        self.bar.finish_with_message(msg.to_string());
    }

    /// Stopped before the end.
    pub fn abandon(&self, msg: &str) {
        if self.plain.is_some() {
            eprintln!("{}", self.line(self.bar.position(), msg));
        }
        self.bar.abandon_with_message(msg.to_string());
    }
}

/// `1h02m03s`, `4m05s` or `6s`.
pub fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, sec) => format!("{h}h{m:02}m{sec:02}s"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_reads_like_a_stopwatch() {
        assert_eq!(clock(6.4), "6s");
        assert_eq!(clock(245.0), "4m05s");
        assert_eq!(clock(3723.0), "1h02m03s");
    }

    /// Half way after t seconds leaves t seconds.
    #[test]
    fn plain_line_gives_share_and_eta() {
        let mut p = Progress::new(false, 200, "episodes");
        p.started = Instant::now() - Duration::from_secs(60);
        let line = p.line(100, "ep 100");
        assert!(line.starts_with("100/200 episodes (50%) · 1m00s elapsed, ETA 1m00s · ep 100"), "{line}");
    }
}
