//! `mrs report`: regenerates a curriculum run's `report.md` and plots from its metrics alone, or, with
//! `--compare`, compares plain training runs (Fig. 8 curves, Fig. 7 win rates) in `compare.md`; with
//! `--sweep`, reports a sweep directory (`sweep.md`, `sweep.json`).

use std::path::PathBuf;

/// Arguments of `mrs report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A curriculum run directory (holding `curriculum.json`); several runs of one curriculum on
    /// different seeds make one report of all their seeds, written to `--out`.
    #[arg(required_unless_present_any = ["compare", "sweep"], conflicts_with_all = ["compare", "sweep"])]
    pub run_dir: Vec<PathBuf>,
    /// Compare training runs instead: run directories, or directories with run directories below them;
    /// grouped by algorithm, a group's runs being its seeds.
    #[arg(long, num_args = 1.., value_name = "RUN_DIR")]
    pub compare: Vec<PathBuf>,
    /// Report a sweep directory instead (`mrs sweep`): `sweep.md`, `sweep.json` and a plot in it.
    #[arg(long, value_name = "SWEEP_DIR", conflicts_with = "compare")]
    pub sweep: Option<PathBuf>,
    /// The directory `compare.md` and `plots/` go to (default: the deepest directory holding every run);
    /// with several curriculum run directories, where their one report goes (required there).
    #[arg(short = 'o', long, conflicts_with = "sweep")]
    pub out: Option<PathBuf>,
    /// Smoothing window of the compared return curves, in episodes.
    #[arg(long, default_value_t = 50, requires = "compare")]
    pub window: usize,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let path = match (self.run_dir.as_slice(), &self.sweep) {
            (dirs @ [first, ..], _) => {
                // One directory's report goes into it unless `--out` says otherwise; several need `--out`.
                let out = match (&self.out, dirs.len()) {
                    (Some(out), _) => out,
                    (None, 1) => first,
                    (None, _) => {
                        return Err(crate::diagnostic::UserError::plain(
                            "several curriculum run directories make one report: say where it goes with --out DIR",
                        )
                        .into());
                    }
                };
                crate::report::write_merged(dirs, out)?
            }
            ([], Some(dir)) => {
                let (report, path) = crate::report::sweep::write(dir)?;
                if !report.complete {
                    eprintln!(
                        "incomplete sweep: {} of {} tasks finished; missing: {}",
                        report.finished,
                        report.tasks,
                        report.missing.join(", ")
                    );
                }
                path
            }
            ([], None) => crate::report::compare::write(&self.compare, self.out.as_deref(), self.window)?,
        };
        println!("{}", path.display());
        Ok(())
    }
}
