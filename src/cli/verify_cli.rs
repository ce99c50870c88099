//! `poresph verify`: the cases of `poresph::verify` planned as a sweep, run here (or written
//! for a cluster with `--plan`), judged from the recordings, printed as a table.

use anyhow::Result;
use poresph::verify::{self, Tier, Verdict};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct VerifyArgs {
    /// Every published figure (hours on 2 cores; `--plan` runs it as a sweep instead).
    #[arg(long)]
    full: bool,
    /// List the cases (of the tier, or those named by --case) without running them.
    #[arg(long)]
    list: bool,
    /// Only this case, or every case under this prefix (repeatable), e.g. --case table-4.2.
    #[arg(long = "case", value_name = "NAME")]
    cases: Vec<String>,
    /// Print the table as JSON.
    #[arg(long, conflicts_with = "markdown")]
    json: bool,
    /// Print the table as Markdown, headed by the commit and date (what docs/verify/ holds).
    #[arg(long)]
    markdown: bool,
    /// Plan the cases as a sweep in DIR and stop: run it with `poresph sweep run DIR` or
    /// `poresph sweep slurm DIR --submit`, then judge it with `poresph verify --collect DIR`.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["collect", "list"])]
    plan: Option<PathBuf>,
    /// Judge a sweep planned by --plan (and run) from its recordings.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["list", "dir"])]
    collect: Option<PathBuf>,
    /// Folder for the runs' recordings (default: recordings/verify-TIER-TIME). Planned into a
    /// folder that holds the same cases, only the runs not done yet run.
    #[arg(long, value_name = "DIR")]
    dir: Option<PathBuf>,
    /// Runs at a time (each gets the cores divided among them).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
}

pub fn verify(a: VerifyArgs) -> Result<()> {
    let tier = if a.full { Tier::Full } else { Tier::Quick };
    if let Some(dir) = &a.collect {
        return report(&a, &verify::judge(dir)?);
    }
    let cases = verify::select(tier, &a.cases)?;
    let name = if a.cases.is_empty() {
        format!("verify-{}", tier.name())
    } else {
        "verify-cases".to_string()
    };
    if a.list {
        for c in &cases {
            let (_, tol) = c.check.show(0.0);
            println!(
                "{:44} {:6} {:12} {:28} tol {:>8}  {} [{}: {}]",
                c.name,
                c.tier.name(),
                c.physics,
                c.quantity,
                tol,
                c.claim,
                c.source.name(),
                c.reference_note
            );
        }
        eprintln!("{} cases", cases.len());
        return Ok(());
    }
    if let Some(dir) = &a.plan {
        let m = verify::plan(dir, &name, &cases)?;
        eprintln!(
            "{}: {} cases in {} runs planned in {}",
            m.name,
            cases.len(),
            m.tasks.len(),
            dir.display()
        );
        eprintln!("next: poresph sweep run {0} --jobs 2   or   poresph sweep slurm {0} --submit; then poresph verify --collect {0}", dir.display());
        return Ok(());
    }
    let dir = a.dir.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "recordings/{name}-{}",
            chrono::Local::now().format("%Y%m%d-%H%M%S")
        ))
    });
    let m = verify::plan(&dir, &name, &cases)?;
    eprintln!(
        "{}: {} cases in {} runs, recorded in {}",
        m.name,
        cases.len(),
        m.tasks.len(),
        dir.display()
    );
    let started = std::time::Instant::now();
    crate::sweep_cli::run(&dir, a.jobs)?;
    let verdicts = verify::judge(&dir)?;
    eprintln!(
        "{}: {:.0} s wall for {} runs",
        m.name,
        started.elapsed().as_secs_f64(),
        m.tasks.len()
    );
    report(&a, &verdicts)
}

/// Prints the table; exit status 1 when a case failed.
fn report(a: &VerifyArgs, verdicts: &[Verdict]) -> Result<()> {
    if a.json {
        println!("{}", serde_json::to_string_pretty(verdicts)?);
    } else if a.markdown {
        print!("{}", verify::markdown(verdicts, &stamp()));
    } else {
        print!("{}", verify::text(verdicts));
    }
    let failed: Vec<&str> = verdicts
        .iter()
        .filter(|v| !v.passed)
        .map(|v| v.case.as_str())
        .collect();
    if !failed.is_empty() {
        eprintln!(
            "{} of {} cases failed: {}",
            failed.len(),
            verdicts.len(),
            failed.join(", ")
        );
        std::process::exit(1);
    }
    Ok(())
}

/// What a generated table is headed by: the commit it ran at and the date; "-dirty" when the
/// code, scenes or manifest differ from that commit (the docs do not count).
fn stamp() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "--short", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = git(&[
        "status",
        "--porcelain",
        "--",
        "src",
        "scenes",
        "media",
        "Cargo.toml",
        "Cargo.lock",
        "build.rs",
    ])
    .is_some_and(|s| !s.is_empty());
    format!(
        "Generated by `poresph verify --markdown` at commit `{commit}{}` on {} ({} {}).",
        if dirty { "-dirty" } else { "" },
        chrono::Local::now().format("%Y-%m-%d"),
        std::env::consts::OS,
        std::env::consts::ARCH
    )
}
