//! One evaluation episode as pictures: recorded from the simulator step by step (the audit of each
//! state plus running returns), then written as an animated SVG (SMIL), a GIF, or a self-contained
//! HTML page with a step slider. Every frame shows trails, the step's outcome and the returns so far.

use super::draw::{self, Drawn, Geometry, Trail, View};
use super::font::{self, Glyphs};
use super::{Format, Options, check_output_dir, write_text};
use crate::audit::AuditReport;
use crate::compile::{RoleSlots, SlotLayout};
use crate::diagnostic::UserError;
use crate::env::VecEnv;
use crate::rl::policy::{AgentPolicy, fill_actions};
use crate::scenario::ir::Scenario;
use crate::sim::SimEnv;
use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use std::path::Path;

/// One recorded step.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Steps taken when this state was audited (0: the initial state).
    pub step: u32,
    /// The simulator's audit of the state after the step's move.
    pub state: AuditReport,
    /// Undiscounted return so far per role (mean over the role's agents), in role order.
    pub returns: Vec<(String, f64)>,
}

/// A recorded episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// What played it, e.g. `"scripted, seed 3"`; shown in the header.
    pub title: String,
    /// The scenario's horizon, for `step t/T`.
    pub horizon: u32,
    pub frames: Vec<Frame>,
}

/// Where an episode's actions come from.
pub trait ActionSource {
    /// Writes actions `[1][N][act_dim]` in −1..1 for the current observations `[1][N][obs_dim]`.
    fn act(&mut self, env: &SimEnv, obs: &[f32], mask: &[f32], actions: &mut [f32]) -> anyhow::Result<()>;
}

/// The simulator's scripted policies for every agent ([`SimEnv::scripted_actions`]).
#[derive(Debug, Default)]
pub struct Scripted;

impl ActionSource for Scripted {
    fn act(&mut self, env: &SimEnv, _obs: &[f32], _mask: &[f32], actions: &mut [f32]) -> anyhow::Result<()> {
        env.scripted_actions(actions);
        Ok(())
    }
}

/// Uniform random actions in −1..1, seeded.
#[derive(Debug)]
pub struct Random(rand_chacha::ChaCha8Rng);

impl Random {
    pub fn new(seed: u64) -> Self {
        Random(rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }
}

impl ActionSource for Random {
    fn act(&mut self, _env: &SimEnv, _obs: &[f32], _mask: &[f32], actions: &mut [f32]) -> anyhow::Result<()> {
        for a in actions.iter_mut() {
            *a = self.0.random_range(-1.0..=1.0);
        }
        Ok(())
    }
}

/// A trained policy from a run directory or checkpoint: its actors act for the agents they were trained
/// (or frozen) for; roles the run gave random or scripted opponents keep them, as in training.
pub struct Trained {
    policy: crate::rl::Policy,
    /// Per agent slot: how it acts, as its role acted in training ([`crate::rl::JobRecordFile::acting`]).
    policies: Vec<AgentPolicy>,
    rng: rand_chacha::ChaCha8Rng,
}

/// A training run, ready to replay: the scenario it trained on, its agent slots and its policy.
pub struct Run {
    /// The run directory's name.
    pub name: String,
    pub scenario: Scenario,
    pub slots: SlotLayout,
    pub policy: Trained,
}

/// Opens a run directory (or a checkpoint inside one): its `job.json` names the scenario file (or
/// `scenario`, `mrs render --scenario FILE`, replaces it; see [`crate::run::record::load_run_scenario`]),
/// the checkpoint holds the actors and the agent slots they were trained with.
pub fn open_run(path: &Path, scenario: Option<&Path>, seed: u64) -> anyhow::Result<Run> {
    let dir = crate::run::run_dir_of(path);
    let job = crate::rl::read_job_record(&dir)?;
    let scenario = crate::run::record::load_run_scenario(&dir, scenario)?;
    let policy = crate::rl::Policy::load(path, tch::Device::Cpu)?;
    let meta = &policy.meta;
    // The checkpoint's agent slots, role by role (curriculum runs may have more slots than robots).
    let mut roles: Vec<RoleSlots> = Vec::new();
    for role in &meta.roles {
        match roles.iter_mut().find(|r| &r.role == role) {
            Some(r) => r.slots += 1,
            None => {
                let team =
                    scenario.role_id(role).map_or_else(|| role.clone(), |i| scenario.roles[i].team.clone());
                roles.push(RoleSlots { role: role.clone(), team, slots: 1 });
            }
        }
    }
    let slots = SlotLayout { roles };
    if slots.agent_ids() != meta.agents {
        anyhow::bail!(UserError::plain(format!(
            "{}: checkpoint agents [{}] are not numbered role by role",
            path.display(),
            meta.agents.join(", ")
        )));
    }
    let policies = meta.roles.iter().map(|r| AgentPolicy::replaying(job.acting(r), 0)).collect();
    let rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let name = dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().to_string());
    Ok(Run { name, scenario, slots, policy: Trained { policy, policies, rng } })
}

impl Trained {
    /// Agent ids of the checkpoint, in slot order.
    pub fn agents(&self) -> &[String] {
        &self.policy.meta.agents
    }
}

impl Run {
    /// Lets every agent of `team` (`own`) or of every other team (`!own`) act as `how` instead of as the
    /// run trained, e.g. the scripted guard against a trained prey.
    pub fn play_side(&mut self, team: &str, own: bool, how: AgentPolicy) {
        let teams =
            self.slots.roles.iter().flat_map(|r| std::iter::repeat_n(r.team.as_str(), r.slots as usize));
        for (policy, t) in self.policy.policies.iter_mut().zip(teams) {
            if (t == team) == own {
                *policy = how;
            }
        }
    }
}

impl ActionSource for Trained {
    fn act(&mut self, env: &SimEnv, obs: &[f32], mask: &[f32], actions: &mut [f32]) -> anyhow::Result<()> {
        let spec = env.spec();
        let ids: Vec<&str> = spec.agents.iter().map(|a| a.id.as_str()).collect();
        anyhow::ensure!(
            ids == self.agents().iter().map(String::as_str).collect::<Vec<_>>()
                && spec.obs_dim == self.policy.meta.obs_dim,
            "the environment's agents or observation width do not match the checkpoint"
        );
        let net = self.policy.act(obs)?;
        let scripted = if self.policies.contains(&AgentPolicy::Scripted) {
            let mut v = vec![0.0f32; actions.len()];
            env.scripted_actions(&mut v);
            v
        } else {
            Vec::new()
        };
        fill_actions(&self.policies, &[&net], &scripted, mask, spec.act_dim, None, &mut self.rng, actions);
        Ok(())
    }
}

/// Plays one episode of `scenario` (agent slots `slots`, default the scenario's own) in a single
/// environment seeded with `seed`, auditing every state. Stops when the episode terminates or is
/// truncated (at the latest after the horizon).
pub fn record(
    scenario: &Scenario,
    slots: Option<&SlotLayout>,
    source: &mut dyn ActionSource,
    seed: u64,
    title: String,
) -> anyhow::Result<Episode> {
    let mut env = SimEnv::new(scenario, slots, 1)?;
    let spec = env.spec().clone();
    let n = spec.agents.len();
    let mut obs = env.reset(seed).to_vec();
    let mut mask = env.mask().to_vec();
    let mut actions = vec![0.0f32; n * spec.act_dim];
    let mut totals = vec![0.0f64; n];
    let first = env.audit(0);
    // Returns are averaged over the agents that are robots of this scenario (not empty slots).
    let present: Vec<bool> = spec.agents.iter().map(|a| first.robots.iter().any(|r| r.id == a.id)).collect();
    let returns = |totals: &[f64]| -> Vec<(String, f64)> {
        scenario
            .roles
            .iter()
            .map(|role| {
                let (sum, count) = spec
                    .agents
                    .iter()
                    .zip(totals)
                    .zip(&present)
                    .filter(|((a, _), p)| **p && a.role == role.name)
                    .fold((0.0, 0usize), |(s, c), ((_, v), _)| (s + v, c + 1));
                (role.name.clone(), if count == 0 { 0.0 } else { sum / count as f64 })
            })
            .collect()
    };
    let mut frames = vec![Frame { step: 0, state: first, returns: returns(&totals) }];
    for t in 1..=spec.horizon.max(1) {
        source.act(&env, &obs, &mask, &mut actions)?;
        let step = env.step(&actions);
        for (total, r) in totals.iter_mut().zip(step.rewards) {
            *total += f64::from(*r);
        }
        let done = step.terminated[0] || step.truncated[0];
        obs.copy_from_slice(step.obs);
        frames.push(Frame { step: t, state: env.audit(0), returns: returns(&totals) });
        mask.copy_from_slice(env.mask());
        if done {
            break;
        }
    }
    Ok(Episode { title, horizon: spec.horizon, frames })
}

fn header(scenario: &Scenario, episode: &Episode, frame: &Frame) -> Vec<String> {
    let returns: Vec<String> = frame.returns.iter().map(|(role, v)| format!("{role} {v:+.2}")).collect();
    vec![
        format!(
            "{} — {} — step {}/{} — {}",
            scenario.name, episode.title, frame.step, episode.horizon, frame.state.outcome
        ),
        format!("returns: {}", returns.join(" · ")),
    ]
}

/// Positions of every robot over frames `0..=upto`, skipping steps where it was destroyed.
fn trails(episode: &Episode, upto: usize) -> Vec<Trail<'_>> {
    let Some(last) = episode.frames.get(upto) else { return Vec::new() };
    last.state
        .robots
        .iter()
        .map(|robot| {
            let points = episode.frames[..=upto]
                .iter()
                .filter_map(|f| f.state.robots.iter().find(|r| r.id == robot.id && !r.destroyed))
                .map(|r| r.position)
                .collect();
            (robot.id.as_str(), points)
        })
        .collect()
}

fn geometry(scenario: &Scenario, episode: &Episode, opts: &Options) -> Geometry {
    let robots = episode.frames.iter().map(|f| f.state.robots.len()).max().unwrap_or(0);
    Geometry::new(scenario, View::State, opts.plot_px, robots)
}

fn check(scenario: &Scenario, episode: &Episode) -> anyhow::Result<()> {
    if episode.frames.is_empty() {
        anyhow::bail!("episode has no frames to draw");
    }
    for f in &episode.frames {
        super::check_state(scenario, &f.state, Path::new(&episode.title))?;
    }
    Ok(())
}

/// The background (areas, obstacles of the first frame, legend) and one transparent overlay per frame,
/// each a standalone SVG document of the same size.
fn svg_layers(
    scenario: &Scenario,
    episode: &Episode,
    opts: &Options,
) -> anyhow::Result<(Geometry, String, Vec<String>)> {
    check(scenario, episode)?;
    let geo = geometry(scenario, episode, opts);
    let mut background = String::new();
    {
        let area = SVGBackend::with_string(&mut background, (geo.width, geo.height)).into_drawing_area();
        draw::draw_background(&area, scenario, &geo, View::State, &episode.frames[0].state.obstacles)?;
        area.present().drawn()?;
    }
    let mut overlays = Vec::with_capacity(episode.frames.len());
    for (i, frame) in episode.frames.iter().enumerate() {
        let mut svg = String::new();
        {
            let area = SVGBackend::with_string(&mut svg, (geo.width, geo.height)).into_drawing_area();
            let trails = trails(episode, i);
            draw::draw_state(
                &area,
                scenario,
                &geo,
                &frame.state,
                &trails,
                &header(scenario, episode, frame),
            )?;
            area.present().drawn()?;
        }
        overlays.push(svg);
    }
    Ok((geo, background, overlays))
}

/// Escapes text for XML/HTML content and attributes.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// An animated SVG: the background once, then each frame's overlay shown in turn by a discrete SMIL
/// `<animate>` of its visibility, looping. Viewers without SMIL show the last frame.
pub fn episode_svg(scenario: &Scenario, episode: &Episode, opts: &Options) -> anyhow::Result<String> {
    let (geo, background, overlays) = svg_layers(scenario, episode, opts)?;
    let n = overlays.len();
    let per_frame = 1.0 / f64::from(opts.fps.max(0.1));
    let dur = per_frame * n as f64;
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n\
         <title>{}</title>\n",
        escape(&format!("{} — {}", scenario.name, episode.title)),
        w = geo.width,
        h = geo.height
    );
    out.push_str(&background);
    out.push('\n');
    for (i, overlay) in overlays.iter().enumerate() {
        let start = i as f64 / n as f64;
        let end = (i + 1) as f64 / n as f64;
        let base = if i + 1 == n { "visible" } else { "hidden" };
        out.push_str(&format!(
            "<g class=\"frame\" data-step=\"{}\" visibility=\"{base}\">\
             <animate attributeName=\"visibility\" values=\"hidden;visible;hidden\" keyTimes=\"0;{start:.6};{end:.6}\" \
             dur=\"{dur:.3}s\" calcMode=\"discrete\" repeatCount=\"indefinite\"/>\n",
            episode.frames[i].step
        ));
        out.push_str(overlay);
        out.push_str("\n</g>\n");
    }
    out.push_str("</svg>\n");
    Ok(out)
}

/// A self-contained HTML page: the background and every frame inline, a step slider and a play button;
/// `#step=N` in the address opens frame N.
pub fn episode_html(scenario: &Scenario, episode: &Episode, opts: &Options) -> anyhow::Result<String> {
    let (geo, background, overlays) = svg_layers(scenario, episode, opts)?;
    let n = overlays.len();
    let title = escape(&format!("{} — {}", scenario.name, episode.title));
    let interval_ms = (1000.0 / f64::from(opts.fps.max(0.1))).round();
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{title}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 16px; }}\n\
         #stage {{ position: relative; width: {w}px; height: {h}px; }}\n\
         #stage > div {{ position: absolute; left: 0; top: 0; }}\n\
         .frame {{ display: none; }}\n\
         #controls {{ margin: 8px 0; }} #step {{ width: {w}px; max-width: 100%; }}\n\
         </style>\n</head>\n<body>\n<h1>{title}</h1>\n\
         <div id=\"controls\"><button id=\"play\" type=\"button\">play</button> \
         <label for=\"step\">step</label> <span id=\"label\"></span><br>\
         <input id=\"step\" type=\"range\" min=\"0\" max=\"{max}\" value=\"0\"></div>\n\
         <div id=\"stage\">\n<div class=\"background\">{background}</div>\n",
        w = geo.width,
        h = geo.height,
        max = n - 1
    );
    for (i, overlay) in overlays.iter().enumerate() {
        out.push_str(&format!(
            "<div class=\"frame\" data-step=\"{}\" data-outcome=\"{}\">{overlay}</div>\n",
            episode.frames[i].step,
            escape(&episode.frames[i].state.outcome)
        ));
    }
    out.push_str(&format!(
        "</div>\n<script>\n\
         const frames = document.querySelectorAll('.frame');\n\
         const slider = document.getElementById('step');\n\
         const label = document.getElementById('label');\n\
         function show(i) {{\n\
           frames.forEach((f, k) => {{ f.style.display = k === i ? 'block' : 'none'; }});\n\
           slider.value = i;\n\
           label.textContent = frames[i].dataset.step + ' / {horizon} — ' + frames[i].dataset.outcome;\n\
         }}\n\
         slider.addEventListener('input', () => show(Number(slider.value)));\n\
         let timer = null;\n\
         document.getElementById('play').addEventListener('click', (e) => {{\n\
           if (timer) {{ clearInterval(timer); timer = null; e.target.textContent = 'play'; return; }}\n\
           e.target.textContent = 'pause';\n\
           timer = setInterval(() => show((Number(slider.value) + 1) % frames.length), {interval_ms});\n\
         }});\n\
         // `#step=N` in the address shows frame N (clamped), e.g. to link to a moment of the episode.\n\
         function fromAddress() {{\n\
           const m = /step=(\\d+)/.exec(location.hash);\n\
           show(m ? Math.min(Number(m[1]), frames.length - 1) : 0);\n\
         }}\n\
         window.addEventListener('hashchange', fromAddress);\n\
         fromAddress();\n\
         </script>\n</body>\n</html>\n",
        horizon = episode.horizon
    ));
    Ok(out)
}

/// Writes an episode as a GIF: one frame per step, background and overlay drawn together.
pub fn write_gif(scenario: &Scenario, episode: &Episode, path: &Path, opts: &Options) -> anyhow::Result<()> {
    font::check_fonts()?;
    check(scenario, episode)?;
    let geo = geometry(scenario, episode, opts);
    let delay_ms = (1000.0 / opts.fps.max(0.1)).round() as u32;
    let gif = BitMapBackend::gif(path, (geo.width, geo.height), delay_ms)
        .map_err(|e| UserError::plain(format!("{}: cannot write: {e}", path.display())))?;
    let area = Glyphs::painting(gif).into_drawing_area();
    let obstacles = &episode.frames[0].state.obstacles;
    for (i, frame) in episode.frames.iter().enumerate() {
        draw::draw_background(&area, scenario, &geo, View::State, obstacles)?;
        let trails = trails(episode, i);
        draw::draw_state(&area, scenario, &geo, &frame.state, &trails, &header(scenario, episode, frame))?;
        area.present().drawn()?;
    }
    Ok(())
}

/// Writes an episode as `.svg` (animated), `.gif` or `.html` by `path`'s extension.
pub fn write(scenario: &Scenario, episode: &Episode, path: &Path, opts: &Options) -> anyhow::Result<()> {
    check_output_dir(path)?;
    match Format::from_path(path)? {
        Format::Svg => write_text(path, &episode_svg(scenario, episode, opts)?),
        Format::Html => write_text(path, &episode_html(scenario, episode, opts)?),
        Format::Gif => write_gif(scenario, episode, path, opts),
        Format::Png => Err(UserError::plain(format!(
            "{}: an episode is drawn as .svg (animated), .gif or .html, not .png",
            path.display()
        ))
        .into()),
    }
}
