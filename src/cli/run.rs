//! `bimanus run`: the run's flags, its shard (from `--shard` or the job scheduler's
//! environment), and the summary it prints.

use super::{Code, PARTIAL, SUCCESS};
use crate::job::{self, Progress, RunOptions};
use anyhow::{bail, Context, Result};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct RunArgs {
    /// Objects: a directory (its .obj/.stl/.ply/.urdf files), a .txt/.list file of paths, or files.
    #[arg(long, required = true, num_args = 1..)]
    objects: Vec<PathBuf>,
    /// Directory holding the hand pair's URDFs (and, by default, profile.toml).
    #[arg(long)]
    hands: PathBuf,
    /// Hand profile; defaults to <hands>/profile.toml.
    #[arg(long)]
    profile: Option<PathBuf>,
    /// Schedule file (TOML); every parameter not given keeps its default (schedules/default.toml).
    #[arg(long)]
    schedule: Option<PathBuf>,
    /// Output dataset directory (created if needed; finished objects are skipped on rerun).
    #[arg(long)]
    out: PathBuf,
    /// Run seed; every random draw derives from it, the object id, the stage and the entity.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    seed: u64,
    /// Threads to use (default: all cores).
    #[arg(long, allow_negative_numbers = true)]
    jobs: Option<usize>,
    /// Process the i-th of n slices of the objects, "i/n" with i from 0. Without it, taken from
    /// SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX with --shard-count.
    #[arg(long)]
    shard: Option<String>,
    /// Number of shards when the index comes from JOB_COMPLETION_INDEX (Kubernetes indexed jobs).
    #[arg(long, allow_negative_numbers = true)]
    shard_count: Option<usize>,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// Take over a lease (an object's, the normalisation's) that its holder has not refreshed
    /// for this many seconds, also another host's; holders refresh theirs every few seconds.
    #[arg(long, default_value_t = DEFAULT_LEASE_TIMEOUT_S, value_parser = clap::value_parser!(u64).range(1..))]
    lease_timeout: u64,
}

pub const DEFAULT_LEASE_TIMEOUT_S: u64 = crate::dataset::DEFAULT_LEASE_TIMEOUT.as_secs();

pub fn parse_shard(text: &str) -> Result<(usize, usize)> {
    let (i, n) = text
        .split_once('/')
        .with_context(|| format!("--shard `{text}`: expected i/n, e.g. 0/4"))?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .with_context(|| format!("--shard `{text}`: index is not a number"))?,
        n.trim()
            .parse()
            .with_context(|| format!("--shard `{text}`: count is not a number"))?,
    );
    if n == 0 || i >= n {
        bail!("--shard `{text}`: need 0 <= i < n");
    }
    Ok((i, n))
}

/// A whole-number environment variable; `None` when unset, an error naming it when set but
/// empty or not a number.
pub fn env_number(get: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<Option<usize>> {
    let Some(text) = get(name) else { return Ok(None) };
    let trimmed = text.trim();
    if trimmed.is_empty() {
        bail!("{name} is set but empty; set it to the task's index, or unset it to process every object");
    }
    trimmed
        .parse()
        .map(Some)
        .map_err(|_| anyhow::anyhow!("{name}=`{text}` is not a whole number"))
}

/// The shard from the job scheduler's environment (`get` reads a variable): Slurm's
/// `SLURM_ARRAY_TASK_ID` with `SLURM_ARRAY_TASK_COUNT` (and `SLURM_ARRAY_TASK_MIN` and `_STEP`), or
/// Kubernetes' `JOB_COMPLETION_INDEX` with `--shard-count`. Half a specification is an
/// error, never "every object".
pub fn shard_from_env(
    get: &dyn Fn(&str) -> Option<String>,
    shard_count: Option<usize>,
) -> Result<Option<(usize, usize)>> {
    if let Some(id) = env_number(get, "SLURM_ARRAY_TASK_ID")? {
        let count = env_number(get, "SLURM_ARRAY_TASK_COUNT")?.context(
            "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: submit with --array, or give --shard i/n",
        )?;
        let min = env_number(get, "SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        // A stepped array (`--array=0-6:2`) numbers its tasks 0, 2, 4, 6: shard = (id - min) / step.
        let step = env_number(get, "SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        let offset = id
            .checked_sub(min)
            .with_context(|| format!("SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}"))?;
        if offset % step != 0 {
            bail!(
                "SLURM_ARRAY_TASK_ID={id} is not on the array's step (SLURM_ARRAY_TASK_MIN={min}, \
                 SLURM_ARRAY_TASK_STEP={step}); submit with --array=0-<n-1>, or give --shard i/n"
            );
        }
        let index = offset / step;
        return parse_shard(&format!("{index}/{count}"))
            .with_context(|| {
                format!(
                    "from SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_MIN={min}, SLURM_ARRAY_TASK_STEP={step}, \
                     SLURM_ARRAY_TASK_COUNT={count}"
                )
            })
            .map(Some);
    }
    if let Some(index) = env_number(get, "JOB_COMPLETION_INDEX")? {
        let n = shard_count.context("JOB_COMPLETION_INDEX is set: give the number of shards with --shard-count")?;
        return parse_shard(&format!("{index}/{n}")).map(Some);
    }
    if shard_count.is_some() {
        bail!("--shard-count is given but JOB_COMPLETION_INDEX is not set: give --shard i/n, or run as an indexed Job");
    }
    Ok(None)
}

pub fn run(args: RunArgs) -> Result<Code> {
    let shard = match &args.shard {
        Some(s) => Some(parse_shard(s)?),
        None => shard_from_env(&|k| std::env::var(k).ok(), args.shard_count)?,
    };
    let progress = if args.quiet {
        Progress::Quiet
    } else if std::io::stderr().is_terminal() {
        Progress::Bar
    } else {
        Progress::Lines
    };
    let opts = RunOptions {
        objects: args.objects,
        hands_dir: args.hands,
        profile: args.profile,
        schedule_path: args.schedule,
        schedule_text: None,
        out: args.out.clone(),
        seed: args.seed,
        jobs: args.jobs,
        shard,
        progress,
        lease_timeout: std::time::Duration::from_secs(args.lease_timeout),
    };
    let summary = job::run(&opts)?;
    if !args.quiet {
        eprintln!(
            "{} objects: {} done, {} already complete, {} failed, {} left undone under another run's lease; \
             {} grasps, {} pairs in {:.1} s -> {}",
            summary.objects_total,
            summary.objects_done,
            summary.objects_skipped,
            summary.failures.len(),
            summary.leased_elsewhere.len(),
            summary.grasps,
            summary.pairs,
            summary.seconds,
            args.out.display()
        );
        eprintln!(
            "{:<16} {:>10} {:>10} {:>10} {:>10} {:>12}",
            "stage", "in", "out", "wall s", "cpu s", "in/cpu-s"
        );
        for row in job::stage_rows(&summary.stages) {
            let cpu = row.cpu_seconds.unwrap_or(f64::NAN);
            let rate = if cpu > 0.0 {
                row.entities_in as f64 / cpu
            } else {
                f64::NAN
            };
            eprintln!(
                "{:<16} {:>10} {:>10} {:>10.3} {:>10.3} {:>12.1}",
                row.stage, row.entities_in, row.entities_out, row.seconds, cpu, rate
            );
        }
        eprintln!("wall s: time on the objects' threads, summed over objects (they run in parallel); cpu s: CPU time of every thread on the stage");
        for (reason, n) in &summary.stages.rejected {
            eprintln!("rejected {reason}: {n}");
        }
    }
    for (id, held) in &summary.leased_elsewhere {
        eprintln!("object {id}: not done: its lease {held}");
    }
    let whole = summary.failures.is_empty() && summary.leased_elsewhere.is_empty();
    Ok(if whole && summary.not_normalised.is_none() {
        SUCCESS
    } else {
        PARTIAL
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_of<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    }

    fn shard_error(vars: &[(&str, &str)], count: Option<usize>) -> String {
        match shard_from_env(&env_of(vars), count) {
            Ok(s) => panic!("{vars:?} gave {s:?}, not an error"),
            Err(e) => format!("{e:#}"),
        }
    }

    /// Bug: SLURM_ARRAY_TASK_ID without a count, or empty, silently processed every object.
    #[test]
    fn slurm_task_id_without_a_count_or_empty_is_an_error() {
        let e = shard_error(&[("SLURM_ARRAY_TASK_ID", "3")], None);
        assert!(e.contains("SLURM_ARRAY_TASK_COUNT is not"), "{e}");
        let e = shard_error(&[("SLURM_ARRAY_TASK_ID", ""), ("SLURM_ARRAY_TASK_COUNT", "4")], None);
        assert!(e.contains("SLURM_ARRAY_TASK_ID is set but empty"), "{e}");
    }

    /// Bug: --shard-count without JOB_COMPLETION_INDEX silently processed every object.
    #[test]
    fn shard_count_without_job_completion_index_is_an_error() {
        let e = shard_error(&[], Some(4));
        assert!(e.contains("JOB_COMPLETION_INDEX is not set"), "{e}");
    }

    /// Bug: a garbage id gave "invalid digit" without naming the variable.
    #[test]
    fn a_garbage_shard_id_names_the_variable() {
        let e = shard_error(&[("SLURM_ARRAY_TASK_ID", "x7"), ("SLURM_ARRAY_TASK_COUNT", "4")], None);
        assert!(e.contains("SLURM_ARRAY_TASK_ID=`x7` is not a whole number"), "{e}");
        let e = shard_error(&[("JOB_COMPLETION_INDEX", "-1")], Some(4));
        assert!(e.contains("JOB_COMPLETION_INDEX=`-1`"), "{e}");
    }

    /// Bug: an id below SLURM_ARRAY_TASK_MIN underflowed (`main.rs:120`).
    #[test]
    fn a_slurm_id_below_the_minimum_is_an_error() {
        let vars = [
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        let e = shard_error(&vars, None);
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID=2 is below SLURM_ARRAY_TASK_MIN=5"),
            "{e}"
        );
    }

    #[test]
    fn well_formed_scheduler_variables_give_the_shard() {
        let vars = [
            ("SLURM_ARRAY_TASK_ID", "6"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(
            shard_from_env(&env_of(&vars), None).unwrap(),
            Some((1, 4)),
            "slurm 6 from 5 of 4"
        );
        let k8s = [("JOB_COMPLETION_INDEX", "3")];
        assert_eq!(
            shard_from_env(&env_of(&k8s), Some(4)).unwrap(),
            Some((3, 4)),
            "k8s 3 of 4"
        );
        assert_eq!(shard_from_env(&env_of(&[]), None).unwrap(), None, "no variables");
    }

    /// Issue 26: a stepped array (`--array=0-6:2`) numbers its four tasks 0, 2, 4, 6; tasks 4
    /// and 6 were refused and shards 1 and 3 never ran. Each task now maps to its own shard.
    #[test]
    fn a_stepped_slurm_array_gives_every_shard_once() {
        let shards: Vec<_> = ["0", "2", "4", "6"]
            .iter()
            .map(|id| {
                let vars = [
                    ("SLURM_ARRAY_TASK_ID", *id),
                    ("SLURM_ARRAY_TASK_MIN", "0"),
                    ("SLURM_ARRAY_TASK_MAX", "6"),
                    ("SLURM_ARRAY_TASK_STEP", "2"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ];
                let shard = shard_from_env(&env_of(&vars), None);
                shard.unwrap_or_else(|e| panic!("task {id}: {e:#}"))
            })
            .collect();
        assert_eq!(shards, [Some((0, 4)), Some((1, 4)), Some((2, 4)), Some((3, 4))]);
        let off_step = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        let e = format!("{:#}", shard_from_env(&env_of(&off_step), None).unwrap_err());
        assert!(e.contains("not on the array's step"), "{e}");
    }
}
