//! The sweep file format (RON, serde types) and its validation into a [`Sweep`].
//!
//! ```ron
//! Sweep(
//!     run: Train(scenario: "../scenarios/scenario4.ron", budget: Steps(40000), policies: {"prey": "scripted"}),
//!     grid: (
//!         seeds: [1, 2],
//!         algos: [maddpg, ddpg],
//!         config: {"batch_size": [128, 256]},
//!         budget_scale: [1.0],
//!     ),
//!     trainer: (num_envs: 16),
//!     eval: (rounds: 300, cross_play: true),
//!     resources: (cpus: 2, mem: "4G", time: "02:00:00", gpu: false),
//! )
//! ```
//! or `run: Curriculum(file: "../curricula/a-scl.ron")`. Paths are relative to the sweep file. Every
//! value of `grid.config` (and `trainer`) is read by the trainer config's own RON deserializer, so a
//! wrong field name or type is a located [`UserError`] like in any config file; so is every other
//! problem.

use super::{EvalSettings, Resources, Run, Sweep};
use crate::diagnostic::{Marks, RonStyle, UserError, Wording};
use crate::rl::{Algo, Budget, Config, RolePolicy};
use crate::spans::{self, Node, Seg};
use ron::value::RawValue;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Sweep")]
struct SweepFile {
    /// Display name and default directory name; the file stem when absent.
    #[serde(default)]
    name: Option<String>,
    /// What every task runs.
    run: RunFile,
    grid: GridFile,
    /// Trainer settings of every task (a partial trainer config); the grid's values beat them.
    #[serde(default)]
    trainer: Option<Box<RawValue>>,
    #[serde(default)]
    eval: Option<EvalFile>,
    #[serde(default)]
    resources: Option<ResourcesFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
enum RunFile {
    /// `mrs train` of a scenario.
    Train {
        scenario: String,
        budget: Budget,
        /// Role → `trained`, `random`, `scripted` or a run directory (frozen).
        #[serde(default)]
        policies: BTreeMap<String, String>,
    },
    /// `mrs curriculum` of a curriculum file, one seed per task.
    Curriculum { file: String },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Grid")]
struct GridFile {
    seeds: Vec<u64>,
    #[serde(default = "default_algos")]
    algos: Vec<Algo>,
    /// Trainer config field → the values it takes.
    #[serde(default)]
    config: BTreeMap<String, Vec<Box<RawValue>>>,
    #[serde(default = "default_scale")]
    budget_scale: Vec<f64>,
}

fn default_algos() -> Vec<Algo> {
    vec![Algo::Maddpg]
}

fn default_scale() -> Vec<f64> {
    vec![1.0]
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Eval")]
struct EvalFile {
    #[serde(default)]
    rounds: Option<u64>,
    #[serde(default)]
    cross_play: Option<bool>,
    #[serde(default)]
    seed: Option<u64>,
    #[serde(default)]
    envs: Option<usize>,
    #[serde(default)]
    window: Option<usize>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Resources")]
struct ResourcesFile {
    #[serde(default)]
    cpus: Option<u32>,
    #[serde(default)]
    mem: Option<String>,
    #[serde(default)]
    time: Option<String>,
    #[serde(default)]
    gpu: Option<bool>,
}

/// Largest budget of one task (10^12 episodes or steps), as for a curriculum stage.
const MAX_BUDGET: u64 = crate::curriculum::file::MAX_BUDGET;
/// Most tasks one sweep expands to (a Slurm array is usually capped far lower).
pub const MAX_TASKS: usize = 100_000;
/// Most CPUs one task may ask for.
const MAX_CPUS: u32 = 1024;

/// Reads and validates a sweep file (syntax, grid values as trainer settings, the scenario or
/// curriculum it runs, resources).
pub fn parse(path: &Path) -> Result<Sweep, UserError> {
    let text = crate::diagnostic::read_input(path, "sweep file")?;
    parse_str(path, &text)
}

/// [`parse`] on text already read from `path`.
pub fn parse_str(path: &Path, text: &str) -> Result<Sweep, UserError> {
    let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let file: SweepFile = options.from_str(text).map_err(|e| {
        let style = RonStyle {
            prefix: "invalid sweep file: ",
            help: Some("see sweeps/fig8.ron for a complete sweep file"),
            wording: Wording::Ours,
            marks: Marks::Span,
        };
        crate::diagnostic::ron_error(path, text, 0, text, &e, &style)
    })?;
    let ctx = Ctx { path, text, index: spans::index(text) };
    let dir = path.parent().unwrap_or(Path::new("."));
    let eval = ctx.eval(file.eval.as_ref())?;
    let run = ctx.run(&file.run, dir, eval.cross_play)?;

    let grid = &file.grid;
    let at = |f: &'static str| [Seg::Field("grid"), Seg::Field(f)];
    ctx.distinct(&grid.seeds, &at("seeds"), "seed")?;
    ctx.distinct(&grid.algos, &at("algos"), "algorithm")?;
    ctx.distinct(&grid.budget_scale, &at("budget_scale"), "budget scale")?;
    for (i, s) in grid.budget_scale.iter().enumerate() {
        if !(s.is_finite() && *s > 0.0) {
            return Err(ctx.err(
                &[Seg::Field("grid"), Seg::Field("budget_scale"), Seg::Index(i)],
                "a budget scale must be a finite number > 0",
                "expected > 0",
            ));
        }
    }

    let trainer = match &file.trainer {
        None => Vec::new(),
        Some(raw) => ctx.trainer(raw)?,
    };
    let mut config: Vec<(String, Vec<String>)> = Vec::new();
    for (field, values) in &grid.config {
        config.push((field.clone(), ctx.grid_field(field, values, &trainer)?));
    }
    let tasks = config.iter().fold(
        grid.seeds.len().saturating_mul(grid.algos.len()).saturating_mul(grid.budget_scale.len()),
        |n, (_, v)| n.saturating_mul(v.len()),
    );
    if tasks > MAX_TASKS {
        return Err(ctx.err(
            &[Seg::Field("grid")],
            format!("the grid expands to {tasks} tasks; at most {MAX_TASKS} are allowed"),
            "too many tasks",
        ));
    }
    let resources = ctx.resources(file.resources.as_ref())?;
    let name = file.name.clone().unwrap_or_else(|| {
        path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into())
    });
    let sweep = Sweep {
        name,
        source: path.to_path_buf(),
        text: text.to_string(),
        run,
        seeds: grid.seeds.clone(),
        algos: grid.algos.clone(),
        config,
        budget_scale: grid.budget_scale.clone(),
        trainer,
        eval,
        resources,
    };
    // Every cell's settings together must make a valid config (e.g. `batch_size` ≤ `buffer_size`).
    for cell in super::expand::cells(&sweep) {
        super::build_config(&sweep.settings(&cell.config)).map_err(|m| {
            ctx.err(
                &[Seg::Field("grid"), Seg::Field("config")],
                format!("grid cell `{}`: {m}", cell.label),
                "in this grid",
            )
        })?;
    }
    Ok(sweep)
}

struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
    /// Where each value of the file sits (`None` only for text `ron` accepts but the index cannot read).
    index: Option<Node>,
}

impl Ctx<'_> {
    /// The span of the value at `at`, or of the nearest enclosing value the file has.
    fn span(&self, at: &[Seg]) -> Range<usize> {
        self.index.as_ref().map_or(0..0, |root| root.walk(at).0.span.clone())
    }

    fn err(&self, at: &[Seg], message: impl Into<String>, label: impl Into<String>) -> UserError {
        UserError::at(self.path, self.text, self.span(at), message, label)
    }

    /// An empty list or a value listed twice is an error at it.
    fn distinct<T: PartialEq + std::fmt::Debug>(
        &self,
        xs: &[T],
        at: &[Seg],
        what: &str,
    ) -> Result<(), UserError> {
        if xs.is_empty() {
            return Err(self.err(at, format!("give at least one {what}"), "empty"));
        }
        for (i, x) in xs.iter().enumerate() {
            if xs[..i].contains(x) {
                let mut at = at.to_vec();
                at.push(Seg::Index(i));
                return Err(self.err(&at, format!("{what} {x:?} is listed twice"), "duplicate"));
            }
        }
        Ok(())
    }

    fn run(&self, run: &RunFile, dir: &Path, cross_play: bool) -> Result<Run, UserError> {
        match run {
            RunFile::Train { scenario, budget, policies } => {
                let at = |f: &'static str| [Seg::Field("run"), Seg::Field(f)];
                let path = dir.join(scenario);
                if !path.is_file() {
                    return Err(self.err(
                        &at("scenario"),
                        format!("unknown scenario file `{scenario}`"),
                        "no such file (relative to this sweep file)",
                    ));
                }
                let loaded = crate::scenario::load(&path)?;
                if budget.amount() == 0 || budget.amount() > MAX_BUDGET {
                    return Err(self.err(
                        &at("budget"),
                        format!("a budget must be 1 to {MAX_BUDGET} {}s", budget.unit()),
                        "out of range",
                    ));
                }
                let mut out = BTreeMap::new();
                for (role, src) in policies {
                    let key = [Seg::Field("run"), Seg::Field("policies"), Seg::KeyOf(role.clone())];
                    if !loaded.roles.iter().any(|r| &r.name == role) {
                        let names: Vec<&str> = loaded.roles.iter().map(|r| r.name.as_str()).collect();
                        let err = self.err(
                            &key,
                            format!(
                                "unknown role `{role}`; the scenario's roles are {}",
                                crate::diagnostic::list(&names)
                            ),
                            "unknown role",
                        );
                        return Err(match crate::diagnostic::did_you_mean(role, names) {
                            Some(h) => err.with_help(h),
                            None => err,
                        });
                    }
                    let policy = match src.parse::<RolePolicy>() {
                        Ok(RolePolicy::Frozen(p)) => {
                            let p = dir.join(p);
                            if !p.exists() {
                                let value =
                                    [Seg::Field("run"), Seg::Field("policies"), Seg::Key(role.clone())];
                                return Err(self
                                    .err(&value, format!("no run directory `{src}`"), "no such run (relative to this sweep file)")
                                    .with_help("a role's policy is `trained`, `random`, `scripted` or a run directory"));
                            }
                            RolePolicy::Frozen(p)
                        }
                        Ok(p) => p,
                        Err(m) => return Err(self.err(&key, m, "here")),
                    };
                    out.insert(role.clone(), policy);
                }
                Ok(Run::Train { scenario: path, budget: *budget, policies: out })
            }
            RunFile::Curriculum { file } => {
                let at = [Seg::Field("run"), Seg::Field("file")];
                let path = dir.join(file);
                if !path.is_file() {
                    return Err(self.err(
                        &at,
                        format!("unknown curriculum file `{file}`"),
                        "no such file (relative to this sweep file)",
                    ));
                }
                crate::curriculum::check(&path)?;
                if cross_play {
                    return Err(self
                        .err(
                            &[Seg::Field("eval"), Seg::Field("cross_play")],
                            "cross-play is for `Train` sweeps",
                            "not for a curriculum",
                        )
                        .with_help("a curriculum task evaluates its own final policies (the curriculum's and straight training's)"));
                }
                Ok(Run::Curriculum { file: path })
            }
        }
    }

    fn eval(&self, eval: Option<&EvalFile>) -> Result<EvalSettings, UserError> {
        let mut out = EvalSettings::default();
        let Some(e) = eval else { return Ok(out) };
        let at = |f: &'static str| [Seg::Field("eval"), Seg::Field(f)];
        if let Some(r) = e.rounds {
            if r == 0 {
                return Err(self.err(&at("rounds"), "evaluation needs at least 1 round", "expected ≥ 1"));
            }
            out.rounds = r;
        }
        if let Some(n) = e.envs {
            if !(1..=crate::sim::MAX_ENVS).contains(&n) {
                let m = format!("evaluation environments must be 1 to {}", crate::sim::MAX_ENVS);
                return Err(self.err(&at("envs"), m, "out of range"));
            }
            out.envs = n;
        }
        if let Some(w) = e.window {
            if w == 0 {
                return Err(self.err(
                    &at("window"),
                    "the smoothing window must be at least 1 episode",
                    "expected ≥ 1",
                ));
            }
            out.window = w;
        }
        out.cross_play = e.cross_play.unwrap_or(out.cross_play);
        out.seed = e.seed.unwrap_or(out.seed);
        Ok(out)
    }

    fn resources(&self, r: Option<&ResourcesFile>) -> Result<Resources, UserError> {
        let mut out = Resources::default();
        let Some(r) = r else { return Ok(out) };
        let at = |f: &'static str| [Seg::Field("resources"), Seg::Field(f)];
        if let Some(c) = r.cpus {
            if !(1..=MAX_CPUS).contains(&c) {
                return Err(self.err(&at("cpus"), format!("cpus must be 1 to {MAX_CPUS}"), "out of range"));
            }
            out.cpus = c;
        }
        if let Some(m) = &r.mem {
            let digits = m.trim_end_matches(['K', 'M', 'G', 'T']);
            if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) || m.len() - digits.len() > 1
            {
                return Err(self
                    .err(&at("mem"), format!("memory `{m}` is not a Slurm size"), "expected e.g. \"4G\"")
                    .with_help("a number with an optional unit K, M, G or T (Slurm's --mem)"));
            }
            out.mem = m.clone();
        }
        if let Some(t) = &r.time {
            if !is_slurm_time(t) {
                return Err(self
                    .err(
                        &at("time"),
                        format!("time `{t}` is not a Slurm time limit"),
                        "expected e.g. \"02:00:00\"",
                    )
                    .with_help("MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS (Slurm's --time)"));
            }
            out.time = t.clone();
        }
        out.gpu = r.gpu.unwrap_or(out.gpu);
        Ok(out)
    }

    /// The file's `trainer` settings as `(field, RON value)` pairs, checked as a trainer config.
    fn trainer(&self, raw: &RawValue) -> Result<Vec<(String, String)>, UserError> {
        let at = [Seg::Field("trainer")];
        let span = self.span(&at);
        let ron = raw.get_ron().trim();
        let base = self.text.get(span.clone()).map_or(0, |s| if s == ron { span.start } else { 0 });
        ron::from_str::<Config>(ron).map_err(|e| {
            let style = RonStyle {
                prefix: "invalid trainer settings: ",
                help: Some("fields are those of `mrs::rl::Config` (see `mrs train --help`); missing ones keep defaults"),
                wording: Wording::Ours,
                marks: Marks::Span,
            };
            crate::diagnostic::ron_error(self.path, self.text, base, ron, &e, &style)
        })?;
        let fields = match spans::index(ron).map(|n| n.kind) {
            Some(spans::Kind::Struct { fields, .. }) => {
                fields.into_iter().map(|(name, _, v)| (name, ron[v.span].to_string())).collect()
            }
            _ => Vec::new(),
        };
        super::build_config(&fields)
            .map_err(|m| self.err(&at, format!("trainer settings: {m}"), "these settings"))?;
        Ok(fields)
    }

    /// The values of grid field `field`, each checked by the trainer config's deserializer together with
    /// the file's `trainer` settings.
    fn grid_field(
        &self,
        field: &str,
        values: &[Box<RawValue>],
        trainer: &[(String, String)],
    ) -> Result<Vec<String>, UserError> {
        let key = [Seg::Field("grid"), Seg::Field("config"), Seg::KeyOf(field.to_string())];
        let known = config_fields();
        if !known.iter().any(|k| k == field) {
            let err = self.err(
                &key,
                format!(
                    "unknown trainer config field `{field}`; expected one of: {}",
                    crate::diagnostic::list(&known)
                ),
                "unknown field",
            );
            return Err(match crate::diagnostic::did_you_mean(field, known.iter().map(String::as_str)) {
                Some(h) => err.with_help(h),
                None => err,
            });
        }
        let list = [Seg::Field("grid"), Seg::Field("config"), Seg::Key(field.to_string())];
        if values.is_empty() {
            return Err(self.err(&list, format!("give `{field}` at least one value"), "empty"));
        }
        let mut out: Vec<String> = Vec::new();
        for (i, raw) in values.iter().enumerate() {
            let mut at = list.to_vec();
            at.push(Seg::Index(i));
            let span = self.span(&at);
            let value = raw.get_ron().trim();
            // Parsed as `(field: value)` placed so that ron's positions inside the value are the file's.
            let prefix = format!("({field}:");
            let parsed = format!("{prefix}{value})");
            let base = match self.text.get(span.clone()) {
                Some(s) if s == value && span.start >= prefix.len() => span.start - prefix.len(),
                _ => 0,
            };
            ron::from_str::<Config>(&parsed).map_err(|e| {
                let style = RonStyle {
                    prefix: &format!("invalid value of `{field}`: "),
                    help: Some("each value is read as that field of a trainer config file"),
                    wording: Wording::Ours,
                    marks: Marks::Span,
                };
                crate::diagnostic::ron_error(self.path, self.text, base, &parsed, &e, &style)
            })?;
            if out.iter().any(|v| v == value) {
                return Err(self.err(
                    &at,
                    format!("value {value} of `{field}` is listed twice"),
                    "duplicate",
                ));
            }
            let mut settings: Vec<(String, String)> =
                trainer.iter().filter(|(f, _)| f != field).cloned().collect();
            settings.push((field.to_string(), value.to_string()));
            super::build_config(&settings)
                .map_err(|m| self.err(&at, format!("`{field}: {value}`: {m}"), "invalid setting"))?;
            out.push(value.to_string());
        }
        Ok(out)
    }
}

/// The field names of the trainer config in declaration order, as its deserializer lists them.
pub fn config_fields() -> Vec<String> {
    match ron::from_str::<Config>("(not_a_config_field: 0)").map_err(|e| e.code) {
        Err(ron::Error::NoSuchStructField { expected, .. }) => {
            expected.iter().map(|f| f.to_string()).collect()
        }
        _ => Vec::new(),
    }
}

/// Whether `t` is a Slurm time limit: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM` or `D-HH:MM:SS`.
pub fn is_slurm_time(t: &str) -> bool {
    let num = |s: &str| !s.is_empty() && s.len() <= 6 && s.bytes().all(|b| b.is_ascii_digit());
    match t.split_once('-') {
        Some((days, rest)) => {
            num(days) && (1..=3).contains(&rest.split(':').count()) && rest.split(':').all(num)
        }
        None => (1..=3).contains(&t.split(':').count()) && t.split(':').all(num),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slurm_times() {
        for ok in ["30", "30:00", "02:00:00", "1-00", "1-02:00", "2-00:00:00"] {
            assert!(is_slurm_time(ok), "{ok}");
        }
        for bad in ["", "2h", "1:2:3:4", "-1", "1-", "a:00"] {
            assert!(!is_slurm_time(bad), "{bad}");
        }
    }

    #[test]
    fn config_fields_are_the_configs() {
        let f = config_fields();
        let all = serde_json::to_value(Config::default()).unwrap();
        assert_eq!(f.len(), all.as_object().unwrap().len(), "{f:?}");
        assert_eq!(&f[..2], ["actor_lr", "critic_lr"], "declaration order");
    }
}
