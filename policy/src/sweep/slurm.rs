//! A sweep as a Slurm array job: one array task per trial, each running
//! `policy sweep FILE --trial $SLURM_ARRAY_TASK_ID` with the task's CPUs as the trainer's
//! threads. Submit with `sbatch`; a task that is requeued or rerun resumes its partial run and a
//! finished trial is skipped, as on this machine. The paths are absolute, so the script works
//! from any directory of a cluster that shares the filesystem with this one.

use super::Sweep;
use std::path::Path;

/// CPUs per trial when the sweep file's `[slurm]` sets none.
pub const DEFAULT_CPUS: u32 = 2;

/// The sbatch script of `sweep`, run by the `policy` binary at `policy`.
pub fn script(sweep: &Sweep, policy: &Path) -> String {
    let s = &sweep.slurm;
    let n = sweep.trials.len();
    let q = |p: &Path| shell_quote(&p.to_string_lossy());
    let mut lines = vec![
        "#!/bin/bash".to_string(),
        format!(
            "# The sweep {} as a Slurm array: {n} trials, one task each (`sbatch` this file).",
            sweep.file.display()
        ),
        format!("# Written by `policy sweep --slurm`; trial K trains into {}/<trial>, as `policy sweep --list` names them.", sweep.out.display()),
        format!(
            "#SBATCH --job-name=marq-{}",
            sweep
                .file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        ),
    ];
    let throttle = s.max_parallel.map(|m| format!("%{m}")).unwrap_or_default();
    lines.push(format!(
        "#SBATCH --array=0-{}{throttle}",
        n.saturating_sub(1)
    ));
    lines.push(format!(
        "#SBATCH --cpus-per-task={}",
        s.cpus_per_task.unwrap_or(DEFAULT_CPUS)
    ));
    lines.push("#SBATCH --ntasks=1".into());
    for (opt, v) in [
        ("time", &s.time),
        ("mem", &s.mem),
        ("partition", &s.partition),
        ("account", &s.account),
    ] {
        if let Some(v) = v {
            lines.push(format!("#SBATCH --{opt}={v}"));
        }
    }
    lines.push(format!(
        "#SBATCH --output={}/logs/slurm-%A_%a.out",
        sweep.out.display()
    ));
    for e in &s.extra {
        lines.push(format!("#SBATCH {e}"));
    }
    lines.push("set -euo pipefail".into());
    lines.push("export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"".into());
    lines.push(format!(
        "exec \"${{MARQ_POLICY:-{}}}\" sweep {} --trial \"${{SLURM_ARRAY_TASK_ID:?run me with sbatch, or set SLURM_ARRAY_TASK_ID}}\" --quiet",
        policy.display(),
        q(&sweep.file)
    ));
    lines.join("\n") + "\n"
}

/// `s` in single quotes for bash.
fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_is_an_array_of_one_task_per_trial_with_the_resources_asked_for() {
        let sweep = Sweep::parse(
            "out = \"runs\"\n[base]\nagent = \"dist\"\n[grid]\nseed = [0, 1, 2]\n[slurm]\ntime = \"01:00:00\"\ncpus_per_task = 4\nmax_parallel = 2\nextra = [\"--qos=long\"]",
            true,
            Path::new("/work/it's/s.toml"),
        )
        .unwrap();
        let s = script(&sweep, Path::new("/opt/marq/policy"));
        for line in [
            "#SBATCH --array=0-2%2",
            "#SBATCH --cpus-per-task=4",
            "#SBATCH --time=01:00:00",
            "#SBATCH --qos=long",
            "#SBATCH --output=/work/it's/runs/logs/slurm-%A_%a.out",
            "export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"",
        ] {
            assert!(s.lines().any(|l| l == line), "{line} missing in\n{s}");
        }
        assert!(
            s.contains("${MARQ_POLICY:-/opt/marq/policy}\" sweep '/work/it'\\''s/s.toml' --trial")
        );
        assert!(
            !s.contains("--mem"),
            "unset resources are the cluster's defaults"
        );
    }
}
