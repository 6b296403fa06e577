//! The `bimanus` command line: parse, call the library, map errors to exit codes. It lives
//! in the library so that the Rust binary and the Python package's `bimanus` command are one
//! CLI, with the same flags and exit codes.

use crate::job;
use anyhow::Result;
use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;

pub mod compact;
pub mod hand;
pub mod run;
pub mod scene;

use hand::HandCommand;
use run::{RunArgs, DEFAULT_LEASE_TIMEOUT_S};
use scene::{ExportFormat, GripArg};

/// A process exit code: [`SUCCESS`], [`BAD_INPUT`] or [`PARTIAL`].
pub type Code = u8;
/// Exit 0: success.
pub const SUCCESS: Code = 0;
/// Exit 1: bad input, a mistyped flag or value included.
pub const BAD_INPUT: Code = 1;
/// Exit 2: some objects failed or were left undone under another run's lease.
pub const PARTIAL: Code = 2;

/// The version `bimanus --version` prints.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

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
        compaction: compact::CompactArgs,
    },
    /// Rewrite each table of a finished dataset into a few large files, sorted by object, with
    /// row groups that never split an object; readers see the same rows.
    Compact {
        /// The dataset directory.
        out: PathBuf,
        #[command(flatten)]
        compaction: compact::CompactArgs,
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

fn merge(out: &std::path::Path, lease_timeout: u64) -> Result<Code> {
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
            Ok(if m.failed.is_empty() { SUCCESS } else { PARTIAL })
        }
        None if !m.leased.is_empty() => {
            println!(
                "not normalised: {} missing objects are under another run's lease; let that run finish, \
                 or release the leases as shown and rerun their shards, then merge again",
                m.leased.len()
            );
            Ok(PARTIAL)
        }
        None => {
            println!(
                "not normalised: objects are missing, damaged or changed; run the shards named above (or rerun \
                 the job), then merge again"
            );
            Ok(PARTIAL)
        }
    }
}

fn stats(out: PathBuf, json: bool, compare_published: bool) -> Result<Code> {
    let s = crate::stats::dataset_stats(&out)?;
    let comparison = compare_published.then(|| crate::stats::compare_published(&s));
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
            print!("{}", crate::stats::format_published_comparison(c));
        }
    }
    Ok(SUCCESS)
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
fn parse_cli(args: Vec<OsString>) -> Result<Cli, Code> {
    Cli::try_parse_from(args).map_err(|e| {
        let _ = e.print();
        if e.use_stderr() {
            BAD_INPUT
        } else {
            SUCCESS
        }
    })
}

/// Runs the command line `args` (the program name first, as `std::env::args_os` gives it)
/// and returns the process's exit code.
pub fn main_with_args<I, T>(args: I) -> Code
where
    I: IntoIterator<Item = T>,
    T: Into<OsString>,
{
    exit_quietly_on_closed_pipe();
    let cli = match parse_cli(args.into_iter().map(Into::into).collect()) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        Command::Run(args) => run::run(args),
        Command::Merge {
            out,
            lease_timeout,
            compact,
            compaction,
        } => merge(&out, lease_timeout).and_then(|code| compact::after_merge(compact, &out, &compaction, code)),
        Command::Compact { out, compaction } => compact::compact(&out, &compaction).map(|()| SUCCESS),
        Command::Stats {
            out,
            json,
            compare_published,
        } => stats(out, json, compare_published),
        Command::Hand { command } => hand::hand(command),
        Command::Export {
            pair,
            out,
            format,
            output,
            grip,
        } => scene::export(&pair, &out, format, output, grip),
        Command::Shake {
            pair,
            out,
            schedule,
            grip,
            trace,
        } => scene::shake(&pair, &out, schedule.as_deref(), grip, trace.as_deref()),
        Command::Report { out, output, gallery } => {
            let opts = crate::report::ReportOptions {
                per_end: gallery,
                ..Default::default()
            };
            crate::report::write_report(&out, &output, &opts)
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
                    SUCCESS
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
                c.downcast_ref::<crate::Error>()
                    .is_some_and(crate::Error::is_storage_full)
            });
            if full {
                PARTIAL
            } else {
                BAD_INPUT
            }
        }
    }
}
