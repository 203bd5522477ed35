//! `mrs audit`: evaluates one hand-written state as the simulator sees it after a move (sensing, comms,
//! groups, rewards, outcome), without stepping.

use super::Format;
use crate::audit::AuditReport;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Arguments of `mrs audit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file.
    pub scenario: PathBuf,
    /// State file: `State(robots: {"predator": [(x, y), ...], ...}, obstacles: Some([...]))`.
    #[arg(long)]
    pub state: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let scenario = crate::scenario::load(&self.scenario)?;
        let env = crate::sim::state::load_env(&scenario, &self.state)?;
        let report = env.audit(0);
        match self.format {
            Format::Json => println!("{}", serde_json::to_string_pretty(&report)?),
            Format::Text => print!("{}", render_text(&report, &scenario)),
        }
        Ok(())
    }
}

/// The table a person reads: one row per robot, a column per reward term headed with its equation label.
pub fn render_text(report: &AuditReport, scenario: &crate::scenario::ir::Scenario) -> String {
    // Reward columns: one per (term name, equation label), in first-appearance order over roles, headed
    // `name (Eq. N)`; a robot fills the columns of its role's terms.
    let head = |t: &crate::scenario::ir::RewardTerm| match &t.eq {
        Some(eq) => format!("{} (Eq. {eq})", t.name),
        None => t.name.clone(),
    };
    let mut columns: Vec<String> = Vec::new();
    for role in &scenario.roles {
        for t in &role.rewards {
            if !columns.contains(&head(t)) {
                columns.push(head(t));
            }
        }
    }
    let list = |v: &[String]| if v.is_empty() { "-".to_string() } else { v.join(",") };
    let mut header: Vec<String> =
        ["robot", "position", "mode", "r_c", "group", "linked", "sensed", "joint_sensed", "jamming"]
            .iter()
            .map(|s| s.to_string())
            .collect();
    header.extend(columns.iter().cloned());
    header.push("total".into());
    let mut rows = vec![header];
    for r in &report.robots {
        let mut row = vec![
            if r.destroyed { format!("{} (destroyed)", r.id) } else { r.id.clone() },
            format!("({}, {})", r.position[0], r.position[1]),
            r.comm_mode.clone(),
            format!("{}", r.comm_radius),
            format!("{}", r.group),
            list(&r.linked),
            list(&r.sensed),
            list(&r.joint_sensed),
            list(&r.jamming),
        ];
        let role = scenario.role_id(&r.role).map(|k| &scenario.roles[k]);
        for column in &columns {
            let term = role.and_then(|role| role.rewards.iter().position(|t| head(t) == *column));
            row.push(term.and_then(|k| r.rewards.get(k)).map_or(String::new(), |(_, v)| format!("{v:.4}")));
        }
        row.push(format!("{:.4}", r.reward_total));
        rows.push(row);
    }
    let widths: Vec<usize> =
        (0..rows[0].len()).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
    let mut out = String::new();
    for row in &rows {
        let line: Vec<String> = row.iter().zip(&widths).map(|(cell, w)| format!("{cell:<w$}")).collect();
        let _ = writeln!(out, "{}", line.join("  ").trim_end());
    }
    let _ = writeln!(out);
    for (g, members) in report.groups.iter().enumerate() {
        let _ = writeln!(out, "group {g}: {}", members.join(", "));
    }
    if !report.obstacles.is_empty() {
        let _ = writeln!(out, "obstacles: {}", report.obstacles.len());
    }
    let _ = writeln!(out, "outcome: {}", report.outcome);
    out
}
