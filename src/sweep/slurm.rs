//! The Slurm job array of a sweep: one array index per task not yet done, each running
//! `poresph sweep task DIR $SLURM_ARRAY_TASK_ID`. Slurm schedules; a retry is a re-submission,
//! which covers only the tasks still not done.

use std::path::Path;

/// What the job array asks of Slurm.
#[derive(Debug, Clone)]
pub struct ArrayOptions {
    pub partition: Option<String>,
    /// Time limit per task, in Slurm's format (`30:00`, `1-00:00:00`).
    pub time: Option<String>,
    pub cpus_per_task: u32,
    /// Most tasks running at once (`%M` of `--array`).
    pub max_running: Option<u32>,
}

/// Task ids as Slurm's `--array` list: runs of consecutive ids as ranges (`0-3,5,7-9`).
pub fn id_ranges(ids: &[usize]) -> String {
    let mut out: Vec<String> = vec![];
    let mut i = 0;
    while i < ids.len() {
        let mut j = i;
        while j + 1 < ids.len() && ids[j + 1] == ids[j] + 1 {
            j += 1;
        }
        out.push(if j > i {
            format!("{}-{}", ids[i], ids[j])
        } else {
            ids[i].to_string()
        });
        i = j + 1;
    }
    out.join(",")
}

/// The batch script of the array over `ids` of the sweep in `dir` (absolute), run by `exe`.
pub fn script(dir: &Path, name: &str, ids: &[usize], exe: &Path, o: &ArrayOptions) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let mut s = String::from("#!/bin/bash\n");
    s += &format!(
        "# poresph sweep '{name}': {} tasks not done of the plan in {}\n",
        ids.len(),
        dir.display()
    );
    s += &format!("#SBATCH --job-name=poresph-{name}\n");
    let limit = o.max_running.map(|m| format!("%{m}")).unwrap_or_default();
    s += &format!("#SBATCH --array={}{limit}\n", id_ranges(ids));
    s += &format!("#SBATCH --cpus-per-task={}\n", o.cpus_per_task);
    s += "#SBATCH --ntasks=1\n";
    if let Some(t) = &o.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    s += &format!("#SBATCH --output={}/logs/slurm-%A_%a.out\n", dir.display());
    // Slurm sends SIGTERM at the time limit: the run stops at its next step with its recording
    // closed, and a re-submission resumes it
    s += &format!("exec {} sweep task {} \"$SLURM_ARRAY_TASK_ID\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n", q(exe), q(dir));
    s
}

fn shell_quote(s: &str) -> String {
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn ranges_join_consecutive_ids() {
        assert_eq!(super::id_ranges(&[0, 1, 2, 3, 5, 7, 8, 9]), "0-3,5,7-9");
        assert_eq!(super::id_ranges(&[4]), "4");
        assert_eq!(super::id_ranges(&[]), "");
    }
}
