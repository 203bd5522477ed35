//! `mrs render`: draw a state, a scenario layout or an evaluation episode (Fig. 9 style).
//!
//! - `mrs render SCENARIO -o layout.svg|png` — the layout alone;
//! - `mrs render SCENARIO --state STATE.ron|AUDIT.json -o out.svg|png` — one state as `mrs audit` sees it;
//! - `mrs render SCENARIO --episode [--policy scripted|random] [--seed S] -o out.svg|gif|html` — one episode;
//! - `mrs render RUN_DIR|CHECKPOINT [--scenario FILE] [--seed S] -o out.svg|gif|html` — one episode of a
//!   trained policy (on the run's own scenario file unless `--scenario` names another).

use crate::audit::AuditReport;
use crate::diagnostic::UserError;
use crate::render::{self, Format, Options, episode};
use crate::rl::policy::AgentPolicy;
use std::path::{Path, PathBuf};

/// Who acts in an episode rendered from a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PolicyKind {
    /// The simulator's scripted policies for every role.
    Scripted,
    /// Uniform random actions (seeded).
    Random,
}

/// Arguments of `mrs render`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A scenario file (.ron), or a run directory / checkpoint for an episode of a trained policy.
    pub input: PathBuf,
    /// The picture file to write: .svg or .png for a state or layout; .svg (animated), .gif or .html for
    /// an episode.
    #[arg(short = 'o', long, alias = "output")]
    pub out: PathBuf,
    /// Draw this state: a STATE.ron as `mrs audit` reads it, or the JSON `mrs audit --format json` prints.
    #[arg(long, conflicts_with = "episode")]
    pub state: Option<PathBuf>,
    /// Draw one episode of the scenario played by `--policy` (implied by a .gif or .html output).
    #[arg(long)]
    pub episode: bool,
    /// Actions for an episode rendered from a scenario file (default: scripted). A run plays its own
    /// trained policy, so `--policy` with a run is an error rather than ignored.
    #[arg(long, value_enum)]
    pub policy: Option<PolicyKind>,
    /// For a run's episode: the predators (the primary team, as `mrs eval` counts it) play scripted or
    /// random instead of as the run trained, e.g. the scripted guard against a trained prey.
    #[arg(long, value_enum)]
    pub predators: Option<PolicyKind>,
    /// For a run's episode: every other team plays scripted or random instead of as the run trained.
    #[arg(long, value_enum)]
    pub opponents: Option<PolicyKind>,
    /// For a run's episode: the scenario file to play instead of the run's own (the one its `job.json`
    /// names), as `mrs eval --scenario`.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Episode seed (for a layout: the placement of random obstacles shown); default 0, as `mrs train`
    /// and `mrs bench` (`mrs eval` plays its rounds from 12345).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Pixels along the world's longer side.
    #[arg(long, default_value_t = 600)]
    pub size: u32,
    /// Frames per second of animations.
    #[arg(long, default_value_t = 5.0)]
    pub fps: f32,
    /// Do not print the `wrote PATH` line.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(UserError::plain(format!("--fps {}: expected a positive number", self.fps)).into());
        }
        if !(50..=8000).contains(&self.size) {
            return Err(UserError::plain(format!("--size {}: expected 50 to 8000 pixels", self.size)).into());
        }
        let opts = Options { plot_px: self.size, fps: self.fps };
        let format = Format::from_path(&self.out)?;
        if self.input.is_dir() || is_checkpoint(&self.input) {
            if self.state.is_some() {
                return Err(UserError::plain("--state draws a state of a scenario file, not of a run").into());
            }
            if let Some(p) = self.policy {
                return Err(UserError::plain(format!(
                    "--policy {}: a run's episode is played by its trained policy (its opponents as it \
                     trained against them); --policy chooses the actions of a scenario file's episode",
                    policy_name(p)
                ))
                .with_help("render the scenario file instead: mrs render SCENARIO.ron --episode --policy …")
                .into());
            }
            let mut run = episode::open_run(&self.input, self.scenario.as_deref(), self.seed)?;
            let team = crate::rl::eval::primary_of(run.slots.roles.iter().map(|r| r.team.as_str()));
            let mut sides = Vec::new();
            for (own, kind) in [(true, self.predators), (false, self.opponents)] {
                let Some(kind) = kind else { continue };
                let how = match kind {
                    PolicyKind::Scripted => AgentPolicy::Scripted,
                    PolicyKind::Random => AgentPolicy::Random,
                };
                run.play_side(&team, own, how);
                sides.push(format!(
                    "{} {}",
                    if own { team.as_str() } else { "opponents" },
                    policy_name(kind)
                ));
            }
            let sides = if sides.is_empty() { String::new() } else { format!(" ({})", sides.join(", ")) };
            let title = format!("trained policy of {}{sides}, seed {}", run.name, self.seed);
            let ep = episode::record(&run.scenario, Some(&run.slots), &mut run.policy, self.seed, title)?;
            episode::write(&run.scenario, &ep, &self.out, &opts)?;
            return self.wrote();
        }
        if self.predators.is_some() || self.opponents.is_some() {
            let flag = if self.predators.is_some() { "--predators" } else { "--opponents" };
            return Err(UserError::plain(format!(
                "{flag}: chooses how one side of a run's episode plays; {} is a scenario file",
                self.input.display()
            ))
            .with_help("a scenario file's episode takes --policy scripted|random for every role")
            .into());
        }
        if let Some(file) = &self.scenario {
            return Err(UserError::plain(format!(
                "--scenario {}: chooses the scenario of a run's episode; {} is a scenario file already",
                file.display(),
                self.input.display()
            ))
            .with_help("render that scenario file itself: mrs render SCENARIO.ron …")
            .into());
        }
        let scenario = crate::scenario::load(&self.input)?;
        let wants_episode = self.episode || matches!(format, Format::Gif | Format::Html);
        if let Some(state_path) = &self.state {
            let state = read_state(&scenario, state_path)?;
            render::check_state(&scenario, &state, state_path)?;
            render::write_state(&scenario, &state, &self.out, &opts)?;
        } else if wants_episode {
            let policy = self.policy.unwrap_or(PolicyKind::Scripted);
            let title = format!("{} policy, seed {}", policy_name(policy), self.seed);
            let ep = match policy {
                PolicyKind::Scripted => {
                    episode::record(&scenario, None, &mut episode::Scripted, self.seed, title)?
                }
                PolicyKind::Random => {
                    episode::record(&scenario, None, &mut episode::Random::new(self.seed), self.seed, title)?
                }
            };
            episode::write(&scenario, &ep, &self.out, &opts)?;
        } else {
            let sample = render::sample_obstacles(&scenario, self.seed)?;
            render::write_layout(&scenario, sample.as_ref(), &self.out, &opts)?;
        }
        self.wrote()
    }

    /// Reports the file written (unless `--quiet`).
    fn wrote(&self) -> anyhow::Result<()> {
        if !self.quiet {
            eprintln!("wrote {}", self.out.display());
        }
        Ok(())
    }
}

fn policy_name(p: PolicyKind) -> &'static str {
    match p {
        PolicyKind::Scripted => "scripted",
        PolicyKind::Random => "random",
    }
}

fn is_checkpoint(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()) == Some("safetensors")
}

/// Reads a state to draw: the JSON of `mrs audit --format json`, or a STATE.ron evaluated by the simulator.
fn read_state(scenario: &crate::scenario::ir::Scenario, path: &Path) -> anyhow::Result<AuditReport> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("json") => {
            let text = crate::diagnostic::read_input(path, "state")?;
            serde_json::from_str(&text)
                .map_err(|e| crate::diagnostic::json_error(path, &text, &e, "audit JSON").into())
        }
        _ => Ok(crate::sim::state::load_env(scenario, path)?.audit(0)),
    }
}
