//! The command line: one file per subcommand, each with `fn run(self) -> anyhow::Result<()>`.
//!
//! Exit codes: 0 success; 2 bad input (an [`crate::diagnostic::UserError`] anywhere in the error chain,
//! or a clap usage error); 1 anything else.

use clap::{Parser, Subcommand};

mod audit;
pub mod bench;
mod check;
mod compile;
mod curriculum;
mod eval;
mod render;
mod report;
mod sweep;
mod train;

/// Output format of the commands that print either a table for people or JSON (`mrs audit`, `mrs compile`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// For people.
    Text,
    /// Stable JSON for other tools.
    Json,
}

/// Declarative cooperative–competitive multi-robot scenarios: compile, simulate, train, curricula.
#[derive(Debug, Parser)]
#[command(name = "mrs", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate scenario or curriculum files; exit 0 when valid, 2 when not.
    Check(check::Args),
    /// Show the resolved scenario and the plan it compiles to (or a curriculum's shared layout).
    Compile(compile::Args),
    /// Evaluate one state as the simulator sees it after a move, without stepping.
    Audit(audit::Args),
    /// Benchmark the simulator (env-steps/s) or, with --train, MADDPG updates.
    Bench(bench::Args),
    /// Train MADDPG or DDPG on a scenario.
    Train(train::Args),
    /// Play evaluation rounds and report win rates with 95% Wilson intervals.
    Eval(eval::Args),
    /// Run a scenario curriculum and write its report.
    Curriculum(curriculum::Args),
    /// Regenerate a curriculum report from its metrics, or compare training runs (--compare).
    Report(report::Args),
    /// Draw a state, a scenario layout or an evaluation episode.
    Render(render::Args),
    /// Run a sweep file's grid (seeds, algorithms, settings) locally or as a Slurm job array.
    Sweep(sweep::Args),
}

/// Parses arguments, runs the subcommand, prints any error, and returns the process exit code.
pub fn main() -> i32 {
    keep_freed_memory();
    die_quietly_on_closed_pipe();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) => crate::diagnostic::report(&e),
    }
}

/// Tells glibc's allocator to keep freed memory in the process. libtorch allocates and frees multi-MB
/// tensors many times per update round; by default glibc serves them with fresh `mmap`s and trims the heap
/// on free, so every round page-faults its working set back in (`perf`: ~20% of training time in the
/// kernel, clearing pages). With both thresholds at 1 GiB the memory is reused instead.
fn keep_freed_memory() {
    // SAFETY: mallopt only changes allocator tuning parameters; called once, before any other thread runs.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

/// `mrs eval … | head`: when the reader closes the pipe, end the process the way Unix tools do (SIGPIPE's
/// default action) instead of panicking in `println!` (Rust ignores SIGPIPE by default).
fn die_quietly_on_closed_pipe() {
    // SAFETY: restores the default disposition of one signal; called once, before any other thread runs.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Check(a) => a.run(),
        Command::Compile(a) => a.run(),
        Command::Audit(a) => a.run(),
        Command::Bench(a) => a.run(),
        Command::Train(a) => a.run(),
        Command::Eval(a) => a.run(),
        Command::Curriculum(a) => a.run(),
        Command::Report(a) => a.run(),
        Command::Render(a) => a.run(),
        Command::Sweep(a) => a.run(),
    }
}
