//! `bimanus hand init|check|preview`: set up a new hand pair.

use super::{Code, PARTIAL, SUCCESS};
use anyhow::{bail, Context, Result};
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum HandCommand {
    /// Derive a complete, commented profile from the two URDFs by forward kinematics.
    Init(InitArgs),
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

/// The flags of `bimanus hand init`, also what `bimanus.hand.init` in Python passes.
#[derive(clap::Args, Clone, Debug)]
pub struct InitArgs {
    /// Directory holding the hand pair's URDFs.
    #[arg(long)]
    pub hands: PathBuf,
    /// The right hand's URDF (default: the .urdf in --hands whose name says right).
    #[arg(long)]
    pub right: Option<PathBuf>,
    /// The left hand's URDF (default: the .urdf in --hands whose name says left).
    #[arg(long)]
    pub left: Option<PathBuf>,
    /// Profile name (default: the --hands directory's name).
    #[arg(long)]
    pub name: Option<String>,
    /// The profile to write. It must not be one of the URDFs.
    #[arg(short = 'o', long = "output", default_value = "profile.toml")]
    pub output: PathBuf,
    /// Overwrite the output file if it exists (never one of the input URDFs).
    #[arg(long)]
    pub force: bool,
    /// Accept one URDF for both sides (a symmetric hand); the profile then says
    /// `allow_same_urdf = true`, which `hand check` honours.
    #[arg(long)]
    pub allow_same_urdf: bool,
}

/// The flags that name a hand pair: its URDFs' directory and its profile.
#[derive(clap::Args, Clone, Debug)]
pub struct HandArgs {
    /// Directory holding the hand pair's URDFs (and, by default, profile.toml).
    #[arg(long)]
    pub hands: PathBuf,
    /// Hand profile; defaults to <hands>/profile.toml.
    #[arg(long)]
    pub profile: Option<PathBuf>,
}

impl HandArgs {
    /// Loads the pair as `hand check` and `hand preview` see it (missing meshes are errors).
    pub fn load(&self) -> Result<crate::hand::HandPair> {
        let profile = self.profile.clone().unwrap_or_else(|| self.hands.join("profile.toml"));
        crate::hand::HandPair::load(&self.hands, &profile, false)
            .with_context(|| format!("loading the hand pair from {}", profile.display()))
    }
}

/// Runs one `bimanus hand` subcommand, printing as the CLI does.
pub fn hand(command: HandCommand) -> Result<Code> {
    use crate::hand::check::Severity;
    match command {
        HandCommand::Init(args) => {
            let output = init(&args)?;
            eprintln!(
                "wrote {}; next: bimanus hand check --hands {} --profile {}",
                output.display(),
                args.hands.display(),
                output.display()
            );
            Ok(SUCCESS)
        }
        HandCommand::Check(args) => {
            let findings = check(&args)?;
            for f in &findings {
                println!("{f}");
            }
            let errors = findings.iter().filter(|f| f.severity == Severity::Error).count();
            let warnings = findings.iter().filter(|f| f.severity == Severity::Warning).count();
            println!("{errors} error(s), {warnings} warning(s)");
            Ok(if errors == 0 { SUCCESS } else { PARTIAL })
        }
        HandCommand::Preview { args, output } => {
            preview(&args, &output)?;
            eprintln!("wrote {}", output.display());
            Ok(SUCCESS)
        }
    }
}

/// `hand init`: derives the pair's profile from its URDFs and writes it; returns its path.
pub fn init(args: &InitArgs) -> Result<PathBuf> {
    use crate::hand::{derive, profile, HandModel};
    let hands = &args.hands;
    let (r, l) = match (&args.right, &args.left) {
        (Some(r), Some(l)) => (hands.join(r), hands.join(l)),
        (None, None) => profile::write::find_urdf_pair(hands)?,
        _ => bail!("give both --right and --left, or neither"),
    };
    let output = &args.output;
    profile::write::refuse_overwrite(output, &[&r, &l], args.force).context("not writing the profile")?;
    if !args.allow_same_urdf && profile::read::same_file(&r, &l) {
        bail!(
            "--right {} and --left {} are the same URDF, so the left hand would not be a mirror of the right; \
             give the left hand's URDF, or --allow-same-urdf for a symmetric hand",
            r.display(),
            l.display()
        );
    }
    let name = args.name.clone().unwrap_or_else(|| {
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
    derived.allow_same_urdf = args.allow_same_urdf;
    let file_name = |p: &PathBuf| p.strip_prefix(hands).unwrap_or(p).display().to_string();
    let text = profile::write::profile_toml(&derived, &file_name(&r), &file_name(&l));
    profile::write::write_profile(output, &text)?;
    Ok(output.clone())
}

/// `hand check`: the findings of checking the pair's profile against its URDFs.
pub fn check(args: &HandArgs) -> Result<Vec<crate::hand::check::Finding>> {
    Ok(crate::hand::check::check_pair(&args.load()?))
}

/// `hand preview`: writes the pair's C-shape preview scene (GLB) to `output`, never over one
/// of the pair's own files.
pub fn preview(args: &HandArgs, output: &std::path::Path) -> Result<()> {
    let pair = args.load()?;
    let inputs = [
        &pair.profile_path,
        &pair.right.model.urdf_path,
        &pair.left.model.urdf_path,
    ];
    crate::hand::profile::write::refuse_overwrite(output, &inputs.map(|p| p.as_path()), true)
        .context("not writing the preview")?;
    let bytes = crate::report::preview::preview_glb(&pair)?;
    std::fs::write(output, bytes).with_context(|| format!("writing {}", output.display()))
}
