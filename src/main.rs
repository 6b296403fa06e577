//! The `bimanus` command line: parse, call the library, map errors to exit codes.

use anyhow::{bail, Context, Result};
use bimanus::job::{self, Progress, RunOptions};
use clap::{Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

mod compact_cli;

/// Bimanual grasp datasets for multi-fingered robot hands.
#[derive(Parser)]
#[command(name = "bimanus", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Sample, refine and write grasps for every object.
    Run(RunArgs),
    /// Join a dataset written by several shards: report missing objects and, when none is
    /// missing, normalise the metrics over the whole dataset.
    Merge {
        /// The dataset directory.
        out: PathBuf,
        /// Take over a lease (an object's, the normalisation's) that its holder has not
        /// refreshed for this many seconds; holders refresh theirs every few seconds.
        #[arg(long, default_value_t = DEFAULT_LEASE_TIMEOUT_S, value_parser = clap::value_parser!(u64).range(1..))]
        lease_timeout: u64,
        /// Once normalised, compact the dataset (see `bimanus compact`).
        #[arg(long)]
        compact: bool,
        #[command(flatten)]
        compaction: compact_cli::CompactArgs,
    },
    /// Rewrite each table of a finished dataset into a few large files, sorted by object, with
    /// row groups that never split an object; readers see the same rows.
    Compact {
        /// The dataset directory.
        out: PathBuf,
        #[command(flatten)]
        compaction: compact_cli::CompactArgs,
    },
    /// Summarise a dataset as the reference dataset's summary does: objects, pairs, rejections,
    /// metrics, shake-test pass rate, enclosed and contact points.
    Stats {
        /// The dataset directory.
        out: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Also print the published dataset's figures beside the dataset's (meaningful for a
        /// dataset made with schedules/published_code.toml).
        #[arg(long)]
        compare_published: bool,
    },
    /// Write one pair's scene: a glTF binary (.glb) of the object, both hands' collision
    /// geometry at the final pose, the contacts and the torque arrow; or (`--format mjcf`) a
    /// self-contained MuJoCo scene of the shake test's grip with its replay protocol
    /// (`<output stem>.protocol.json`) beside it.
    Export {
        /// The pair to export (`pair_id` of the pairs table, e.g. `box/R0003-L0010`).
        #[arg(long)]
        pair: String,
        /// The dataset directory.
        out: PathBuf,
        /// What to write.
        #[arg(long, value_enum, default_value_t = ExportFormat::Glb)]
        format: ExportFormat,
        /// The file to write (default scene.glb, or scene.xml for mjcf).
        #[arg(short = 'o', long = "output")]
        output: Option<PathBuf>,
        /// mjcf: replay with this grip instead of the one the dataset's schedule records.
        #[arg(long, value_enum)]
        grip: Option<GripArg>,
    },
    /// Run one recorded pair's shake test again in rapier, with the recorded `[shake_test]` or
    /// another schedule's, and print its phases beside the recorded verdict; `--trace` writes
    /// every simulated step (slip, contacts, grip force, deepest penetration into the object,
    /// servo lag) as CSV.
    Shake {
        /// The pair to test (`pair_id` of the pairs table, e.g. `box/R0003-L0010`).
        #[arg(long)]
        pair: String,
        /// The dataset directory.
        out: PathBuf,
        /// Take `[shake_test]` from this schedule file instead of the recorded one.
        #[arg(long)]
        schedule: Option<PathBuf>,
        /// Use this grip instead of the schedule's.
        #[arg(long, value_enum)]
        grip: Option<GripArg>,
        /// Write the per-step trace to this CSV file.
        #[arg(long)]
        trace: Option<PathBuf>,
    },
    /// Write a self-contained HTML report of a dataset (summary, histograms, 3D gallery).
    Report {
        /// The dataset directory.
        out: PathBuf,
        /// The report directory (index.html and glb/ are written there).
        #[arg(short = 'o', long = "output", default_value = "report")]
        output: PathBuf,
        /// Best and worst pairs by score shown in the gallery (each).
        #[arg(long, default_value_t = 4, allow_negative_numbers = true)]
        gallery: usize,
    },
    /// Set up a new hand pair: derive a profile from its URDFs, check it, preview it.
    Hand {
        #[command(subcommand)]
        command: HandCommand,
    },
}

/// The scene formats of `bimanus export`.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ExportFormat {
    Glb,
    Mjcf,
}

/// The grip kinds `bimanus export --grip` takes.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum GripArg {
    Motor,
    Kinematic,
}

fn export(
    pair: &str,
    out: &std::path::Path,
    format: ExportFormat,
    output: Option<PathBuf>,
    grip: Option<GripArg>,
) -> Result<ExitCode> {
    match format {
        ExportFormat::Glb => {
            let output = output.unwrap_or_else(|| PathBuf::from("scene.glb"));
            bimanus::report::export_pair(out, pair, &output)?;
            eprintln!("wrote {}", output.display());
        }
        ExportFormat::Mjcf => {
            let output = output.unwrap_or_else(|| PathBuf::from("scene.xml"));
            let grip = grip.map(grip_kind);
            let s = bimanus::export::export_pair_mjcf(out, pair, &output, grip)
                .with_context(|| format!("exporting pair `{pair}` of {} as MJCF", out.display()))?;
            eprintln!(
                "wrote {} ({} joints, {} servos) and {}",
                s.scene.display(),
                s.bodies_with_joints,
                s.actuators,
                s.protocol.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn grip_kind(grip: GripArg) -> bimanus::physics::params::Grip {
    use bimanus::physics::params::Grip as GripKind;
    match grip {
        GripArg::Motor => GripKind::Motor,
        GripArg::Kinematic => GripKind::Kinematic,
    }
}

fn shake(
    pair: &str,
    out: &std::path::Path,
    schedule: Option<&std::path::Path>,
    grip: Option<GripArg>,
    trace: Option<&std::path::Path>,
) -> Result<ExitCode> {
    let source = bimanus::export::PairSource::open(out).with_context(|| format!("opening {}", out.display()))?;
    let mut params = match schedule {
        Some(path) => bimanus::config::RunConfig::load(path)?.shake_test,
        None => source.shake_params().clone(),
    };
    if let Some(g) = grip {
        params.grip = grip_kind(g);
    }
    let inputs = source
        .shake_inputs(pair, &params)
        .with_context(|| format!("rebuilding pair `{pair}` of {}", out.display()))?;
    let started = std::time::Instant::now();
    let (result, steps) = bimanus::physics::shake::shake_test_traced(&inputs.object, &inputs.bodies, &params.physics)
        .with_context(|| format!("shake-testing pair `{pair}`"))?;
    let elapsed = started.elapsed();
    println!(
        "pair {pair}: {} bodies, {} steps in {:.1} ms",
        inputs.bodies.len(),
        steps.len(),
        elapsed.as_secs_f64() * 1e3
    );
    println!(
        "{:<14} {:>12} {:>12} {:>14} {:>14}",
        "phase", "slip mm", "rot rad", "recorded mm", "recorded rad"
    );
    for (i, phase) in result.phases.iter().enumerate() {
        let recorded = inputs
            .recorded
            .phases
            .get(i)
            .filter(|p| p.max_translation_m.is_finite());
        let (rt, rr) = recorded.map_or((f32::NAN, f32::NAN), |p| {
            (p.max_translation_m * 1e3, p.max_rotation_rad)
        });
        println!(
            "{:<14} {:>12.3} {:>12.4} {:>14.3} {:>14.4}",
            phase.name,
            phase.max_translation_m * 1e3,
            phase.max_rotation_rad,
            rt,
            rr
        );
    }
    let verdict = |passed: bool| if passed { "pass" } else { "fail" };
    println!(
        "verdict: {} (recorded: {})",
        verdict(result.passed),
        if inputs.recorded.tested {
            verdict(inputs.recorded.passed)
        } else {
            "not tested"
        }
    );
    if let Some(path) = trace {
        write_trace(path, &result, &steps)?;
        eprintln!("wrote {} ({} steps)", path.display(), steps.len());
    }
    Ok(ExitCode::SUCCESS)
}

/// The per-step trace as CSV: one row per step, the servo errors as `servo_<k>` columns.
fn write_trace(
    path: &std::path::Path,
    result: &bimanus::physics::ShakeResult,
    steps: &[bimanus::physics::shake::StepTrace],
) -> Result<()> {
    use std::fmt::Write as _;
    let servos = steps.first().map_or(0, |s| s.servo_errors.len());
    let mut csv = String::from(
        "phase,time_s,slip_m,slip_rad,contacts,normal_force_n,deepest_penetration_m,object_x_m,object_y_m,object_z_m,driven_lag_m,driven_lag_rad",
    );
    for k in 0..servos {
        let _ = write!(csv, ",servo_{k}_error");
    }
    csv.push('\n');
    for s in steps {
        let name = result.phases.get(s.phase).map_or("?", |p| p.name.as_str());
        let [x, y, z] = s.object_position_m;
        let _ = write!(
            csv,
            "{name},{},{},{},{},{},{},{x},{y},{z},{},{}",
            s.time_s,
            s.slip_m,
            s.slip_rad,
            s.contacts,
            s.normal_force_n,
            s.deepest_penetration_m,
            s.driven_lag_m,
            s.driven_lag_rad
        );
        for e in &s.servo_errors {
            let _ = write!(csv, ",{e}");
        }
        csv.push('\n');
    }
    bimanus::dataset::write_file(path, csv.as_bytes(), "the shake trace")?;
    Ok(())
}

#[derive(Subcommand)]
enum HandCommand {
    /// Derive a complete, commented profile from the two URDFs by forward kinematics.
    Init {
        /// Directory holding the hand pair's URDFs.
        #[arg(long)]
        hands: PathBuf,
        /// The right hand's URDF (default: the .urdf in --hands whose name says right).
        #[arg(long)]
        right: Option<PathBuf>,
        /// The left hand's URDF (default: the .urdf in --hands whose name says left).
        #[arg(long)]
        left: Option<PathBuf>,
        /// Profile name (default: the --hands directory's name).
        #[arg(long)]
        name: Option<String>,
        /// The profile to write. It must not be one of the URDFs.
        #[arg(short = 'o', long = "output", default_value = "profile.toml")]
        output: PathBuf,
        /// Overwrite the output file if it exists (never one of the input URDFs).
        #[arg(long)]
        force: bool,
        /// Accept one URDF for both sides (a symmetric hand); the profile then says
        /// `allow_same_urdf = true`, which `hand check` honours.
        #[arg(long)]
        allow_same_urdf: bool,
    },
    /// Validate a profile against its URDFs and print what forward kinematics finds;
    /// exits non-zero on errors.
    Check(HandArgs),
    /// Write a glTF scene of each C-shape configuration with the hands at its preshape,
    /// the palm frames and the contact links' surface points.
    Preview {
        #[command(flatten)]
        args: HandArgs,
        /// The .glb file to write.
        #[arg(short = 'o', long = "output", default_value = "preview.glb")]
        output: PathBuf,
    },
}

#[derive(clap::Args)]
struct HandArgs {
    /// Directory holding the hand pair's URDFs (and, by default, profile.toml).
    #[arg(long)]
    hands: PathBuf,
    /// Hand profile; defaults to <hands>/profile.toml.
    #[arg(long)]
    profile: Option<PathBuf>,
}

impl HandArgs {
    fn load(&self) -> Result<bimanus::hand::HandPair> {
        let profile = self.profile.clone().unwrap_or_else(|| self.hands.join("profile.toml"));
        bimanus::hand::HandPair::load(&self.hands, &profile, false)
            .with_context(|| format!("loading the hand pair from {}", profile.display()))
    }
}

fn hand(command: HandCommand) -> Result<ExitCode> {
    use bimanus::hand::check::{check_pair, Severity};
    use bimanus::hand::{derive, profile, HandModel};
    match command {
        HandCommand::Init {
            hands,
            right,
            left,
            name,
            output,
            force,
            allow_same_urdf,
        } => {
            let (r, l) = match (right, left) {
                (Some(r), Some(l)) => (hands.join(r), hands.join(l)),
                (None, None) => profile::write::find_urdf_pair(&hands)?,
                _ => bail!("give both --right and --left, or neither"),
            };
            profile::write::refuse_overwrite(&output, &[&r, &l], force).context("not writing the profile")?;
            if !allow_same_urdf && profile::read::same_file(&r, &l) {
                bail!(
                    "--right {} and --left {} are the same URDF, so the left hand would not be a mirror of the right; \
                     give the left hand's URDF, or --allow-same-urdf for a symmetric hand",
                    r.display(),
                    l.display()
                );
            }
            let name = name.unwrap_or_else(|| {
                hands
                    .canonicalize()
                    .ok()
                    .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                    .unwrap_or_else(|| "hand".into())
            });
            let mut derived = derive::derive_profile(
                &name,
                HandModel::from_urdf_file(&r, false)?,
                HandModel::from_urdf_file(&l, false)?,
            )?;
            derived.allow_same_urdf = allow_same_urdf;
            let file_name = |p: &PathBuf| p.strip_prefix(&hands).unwrap_or(p).display().to_string();
            let text = profile::write::profile_toml(&derived, &file_name(&r), &file_name(&l));
            profile::write::write_profile(&output, &text)?;
            eprintln!(
                "wrote {}; next: bimanus hand check --hands {} --profile {}",
                output.display(),
                hands.display(),
                output.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        HandCommand::Check(args) => {
            let findings = check_pair(&args.load()?);
            for f in &findings {
                println!("{f}");
            }
            let errors = findings.iter().filter(|f| f.severity == Severity::Error).count();
            let warnings = findings.iter().filter(|f| f.severity == Severity::Warning).count();
            println!("{errors} error(s), {warnings} warning(s)");
            Ok(if errors == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            })
        }
        HandCommand::Preview { args, output } => {
            let pair = args.load()?;
            let inputs = [
                &pair.profile_path,
                &pair.right.model.urdf_path,
                &pair.left.model.urdf_path,
            ];
            profile::write::refuse_overwrite(&output, &inputs.map(|p| p.as_path()), true)
                .context("not writing the preview")?;
            let bytes = bimanus::report::preview::preview_glb(&pair)?;
            std::fs::write(&output, bytes).with_context(|| format!("writing {}", output.display()))?;
            eprintln!("wrote {}", output.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

#[derive(clap::Args)]
struct RunArgs {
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

const DEFAULT_LEASE_TIMEOUT_S: u64 = bimanus::dataset::DEFAULT_LEASE_TIMEOUT.as_secs();

fn parse_shard(text: &str) -> Result<(usize, usize)> {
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
fn env_number(get: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<Option<usize>> {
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
fn shard_from_env(get: &dyn Fn(&str) -> Option<String>, shard_count: Option<usize>) -> Result<Option<(usize, usize)>> {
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

fn run(args: RunArgs) -> Result<ExitCode> {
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
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

fn merge(out: &std::path::Path, lease_timeout: u64) -> Result<ExitCode> {
    let m = job::merge(out, std::time::Duration::from_secs(lease_timeout))?;
    println!(
        "{} objects listed, {} complete, {} failed, {} missing, {} damaged",
        m.objects_listed,
        m.objects_complete,
        m.failed.len(),
        m.missing.len(),
        m.damaged.len()
    );
    for (id, why) in &m.damaged {
        println!("damaged: {id}: {why}");
    }
    for (id, why) in &m.changed {
        println!("changed: {id}: {why}; rerun the job to redo it");
    }
    for id in &m.missing {
        match m.leased.iter().find(|(l, _)| l == id) {
            Some((_, held)) => println!("missing: {id}: its lease {held}"),
            None => println!("missing: {id}"),
        }
    }
    for (shard, ids) in &m.shards_never_run {
        println!(
            "shard {}/{} never ran: {} object(s) not done ({}); run it with --shard {}/{}",
            shard.index,
            shard.count,
            ids.len(),
            ids.join(", "),
            shard.index,
            shard.count
        );
    }
    for id in &m.failed {
        println!("failed: {id}");
    }
    match &m.normalisation {
        Some(n) => {
            println!(
                "normalised {} pairs over {} objects (max fc_residual {:.6}, max sigma_min {:.6}, max sigma_max {:.6}; q_dexterity by {})",
                n.pairs,
                n.objects.len(),
                n.max_fc_residual,
                n.max_sigma_min,
                n.max_sigma_max,
                n.dexterity_normaliser.as_str()
            );
            // Failed objects are final but not data: the README's exit 2.
            Ok(if m.failed.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            })
        }
        None if !m.leased.is_empty() => {
            println!(
                "not normalised: {} missing objects are under another run's lease; let that run finish, \
                 or release the leases as shown and rerun their shards, then merge again",
                m.leased.len()
            );
            Ok(ExitCode::from(2))
        }
        None => {
            println!(
                "not normalised: objects are missing, damaged or changed; run the shards named above (or rerun \
                 the job), then merge again"
            );
            Ok(ExitCode::from(2))
        }
    }
}

fn stats(out: PathBuf, json: bool, compare_published: bool) -> Result<ExitCode> {
    let s = bimanus::stats::dataset_stats(&out)?;
    let comparison = compare_published.then(|| bimanus::stats::compare_published(&s));
    if json {
        let value = match &comparison {
            Some(c) => serde_json::json!({"stats": s, "published_comparison": c}),
            None => serde_json::to_value(&s)?,
        };
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        print!("{s}");
        if let Some(c) = &comparison {
            println!("\ncompared with the published dataset");
            print!("{}", bimanus::stats::format_published_comparison(c));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// A closed pipe (`bimanus stats OUT | head`) ends the process quietly, as it does any Unix
/// filter, instead of panicking in `println!`.
fn exit_quietly_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: restoring the default action of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Parses the command line. `--help` and `--version` print and exit 0; a usage error (an
/// unknown flag, a value out of range such as `--seed -1`) prints clap's message and exits 1,
/// "bad input", because 2 means "some objects failed".
fn parse_cli() -> Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        let _ = e.print();
        if e.use_stderr() {
            ExitCode::FAILURE
        } else {
            ExitCode::SUCCESS
        }
    })
}

fn main() -> ExitCode {
    exit_quietly_on_closed_pipe();
    let cli = match parse_cli() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        Command::Run(args) => run(args),
        Command::Merge {
            out,
            lease_timeout,
            compact,
            compaction,
        } => merge(&out, lease_timeout).and_then(|code| compact_cli::after_merge(compact, &out, &compaction, code)),
        Command::Compact { out, compaction } => compact_cli::compact(&out, &compaction).map(|()| ExitCode::SUCCESS),
        Command::Stats {
            out,
            json,
            compare_published,
        } => stats(out, json, compare_published),
        Command::Hand { command } => hand(command),
        Command::Export {
            pair,
            out,
            format,
            output,
            grip,
        } => export(&pair, &out, format, output, grip),
        Command::Shake {
            pair,
            out,
            schedule,
            grip,
            trace,
        } => shake(&pair, &out, schedule.as_deref(), grip, trace.as_deref()),
        Command::Report { out, output, gallery } => {
            let opts = bimanus::report::ReportOptions {
                per_end: gallery,
                ..Default::default()
            };
            bimanus::report::write_report(&out, &output, &opts)
                .map(|s| {
                    eprintln!(
                        "wrote {} ({} objects, {} pairs, {} histograms, {} gallery pairs, {:.1} MB)",
                        output.join("index.html").display(),
                        s.objects,
                        s.pairs,
                        s.histograms,
                        s.gallery.len(),
                        s.html_bytes as f64 / 1e6
                    );
                    ExitCode::SUCCESS
                })
                .map_err(Into::into)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            // A full disk is not bad input: what was written stays valid, the rest failed (2).
            let full = e.chain().any(|c| {
                c.downcast_ref::<bimanus::Error>()
                    .is_some_and(bimanus::Error::is_storage_full)
            });
            if full {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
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
