//! Ending a training run before its budget: a completion criterion checked after every finished
//! episode (a curriculum stage's `until`, "move on to the next stage early").
//!
//! A [`StopRule`] holds once at least `min_episodes` episodes are done and the metric, averaged over
//! the last `smoothing` episodes, reaches `threshold`. The trainer ([`crate::rl::TrainJob::stop`]) checks it
//! on each episode record as it is made, in the order episodes finish; the run ends at the first
//! episode where it holds (episodes finishing later in the same env step are not counted, as with an
//! episode budget), writes its final checkpoint and reports an [`EarlyStop`]. On resume the rule is
//! checked again on the records the checkpoint covers, so a run that had already stopped stays stopped.

use crate::run::EpisodeRecord;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// What a completion criterion measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Metric {
    /// Episode return of the role (mean over its agents).
    Return,
    /// Fraction of episodes the role's team won.
    WinRate,
}

impl Metric {
    /// The name curriculum files use: `return` or `win_rate`.
    pub fn name(self) -> &'static str {
        match self {
            Metric::Return => "return",
            Metric::WinRate => "win_rate",
        }
    }
}

/// Holds once the metric, averaged over the last `smoothing` episodes, reaches `threshold` and at
/// least `min_episodes` episodes were played.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    pub metric: Metric,
    pub threshold: f64,
    pub min_episodes: u64,
    pub smoothing: usize,
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ≥ {} over {} episodes after {}",
            self.metric.name(),
            self.threshold,
            self.smoothing,
            self.min_episodes
        )
    }
}

impl Criterion {
    /// One episode's value of the metric for `role` (on `team`): its return, or 1 for a win and 0 else.
    /// A record without the role counts as return 0.
    pub fn value(&self, record: &EpisodeRecord, role: &str, team: &str) -> f64 {
        match self.metric {
            Metric::Return => record.returns.get(role).copied().unwrap_or(0.0),
            Metric::WinRate => f64::from(u8::from(record.winner.as_deref() == Some(team))),
        }
    }

    /// The smoothed value after an episode, when the criterion holds there: `episodes` episodes done
    /// and `window` the metric's values of the last episodes, most recent last.
    fn holds(&self, episodes: u64, window: &VecDeque<f64>) -> Option<f64> {
        if episodes < self.min_episodes.max(1) || window.len() < self.smoothing.max(1) {
            return None;
        }
        let last = window.iter().skip(window.len() - self.smoothing.max(1));
        let mean = last.sum::<f64>() / self.smoothing.max(1) as f64;
        (mean >= self.threshold).then_some(mean)
    }

    /// Whether the criterion holds after `records` (a run's episodes so far, in order).
    pub fn met(&self, records: &[EpisodeRecord], role: &str, team: &str) -> bool {
        let mut watch = StopWatch::new(StopRule { criterion: *self, role: role.into(), team: team.into() });
        records.iter().map(|r| watch.push(r)).last().flatten().is_some()
    }
}

/// A [`Criterion`] for one role: what a training job stops on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopRule {
    pub criterion: Criterion,
    /// The role whose return is measured.
    pub role: String,
    /// The team whose wins are counted.
    pub team: String,
}

/// Where a run stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EarlyStop {
    /// The episode (1-based count in the run) after which the rule held: the run's last episode.
    pub episode: u64,
    /// Env steps of the run at that point.
    pub env_steps: u64,
    /// The smoothed metric there.
    pub value: f64,
}

/// Checks a [`StopRule`] episode by episode, keeping the last `smoothing` values.
#[derive(Debug, Clone)]
pub struct StopWatch {
    rule: StopRule,
    window: VecDeque<f64>,
}

impl StopWatch {
    pub fn new(rule: StopRule) -> StopWatch {
        StopWatch { window: VecDeque::with_capacity(rule.criterion.smoothing + 1), rule }
    }

    /// Adds the next finished episode; `Some(smoothed value)` when the rule holds after it.
    pub fn push(&mut self, record: &EpisodeRecord) -> Option<f64> {
        let c = &self.rule.criterion;
        self.window.push_back(c.value(record, &self.rule.role, &self.rule.team));
        if self.window.len() > c.smoothing.max(1) {
            self.window.pop_front();
        }
        c.holds(record.episode, &self.window)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(episode: u64, ret: f64, won: bool) -> EpisodeRecord {
        EpisodeRecord {
            episode,
            env_steps: episode * 10,
            wall_s: 0.0,
            returns: [("predator".to_string(), ret)].into(),
            term_returns: Default::default(),
            outcome: if won { "capture".into() } else { "timeout".into() },
            winner: won.then(|| "predators".to_string()),
        }
    }

    fn rule(metric: Metric, threshold: f64, min_episodes: u64, smoothing: usize) -> StopRule {
        StopRule {
            criterion: Criterion { metric, threshold, min_episodes, smoothing },
            role: "predator".into(),
            team: "predators".into(),
        }
    }

    /// The first episode after which the rule holds, and the smoothed value there.
    fn first(rule: StopRule, records: &[EpisodeRecord]) -> Option<(u64, f64)> {
        let mut w = StopWatch::new(rule);
        records.iter().find_map(|r| w.push(r).map(|v| (r.episode, v)))
    }

    #[test]
    fn holds_after_min_episodes_on_the_smoothed_value() {
        let rs: Vec<_> = [0.0, 4.0, 2.0, 6.0, 1.0, 9.0]
            .iter()
            .enumerate()
            .map(|(i, &x)| rec(i as u64 + 1, x, false))
            .collect();
        // Means of 2: 2, 3, 4, 3.5, 5 (after episodes 2..6): ≥ 3 first after episode 3.
        assert_eq!(first(rule(Metric::Return, 3.0, 0, 2), &rs), Some((3, 3.0)));
        // ... but not before episode 5 when 5 episodes are required: mean(6, 1) = 3.5 there.
        assert_eq!(first(rule(Metric::Return, 3.0, 5, 2), &rs), Some((5, 3.5)));
        // A full window is needed: smoothing 4 cannot hold before episode 4.
        assert_eq!(first(rule(Metric::Return, -100.0, 1, 4), &rs), Some((4, 3.0)));
        assert_eq!(first(rule(Metric::Return, 100.0, 1, 2), &rs), None);
        // `met` looks at the last episode only: ≥ 3.6 holds after episode 4 (mean 4), not after 5 (3.5).
        let c = rule(Metric::Return, 3.6, 0, 2).criterion;
        assert!(c.met(&rs[..4], "predator", "predators"));
        assert!(!c.met(&rs[..5], "predator", "predators"));
    }

    #[test]
    fn win_rate_counts_the_team_wins() {
        let rs: Vec<_> = [false, true, true, false, true]
            .iter()
            .enumerate()
            .map(|(i, &w)| rec(i as u64 + 1, 0.0, w))
            .collect();
        assert_eq!(first(rule(Metric::WinRate, 2.0 / 3.0, 0, 3), &rs), Some((3, 2.0 / 3.0)));
        assert_eq!(first(rule(Metric::WinRate, 1.0, 0, 2), &rs), Some((3, 1.0)));
        assert_eq!(first(rule(Metric::WinRate, 1.0, 0, 3), &rs), None);
    }
}
