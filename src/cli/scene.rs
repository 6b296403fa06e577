//! `bimanus export` and `bimanus shake`: one recorded pair as a scene, or its shake test
//! run again.

use super::{Code, SUCCESS};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// The scene formats of `bimanus export`.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    Glb,
    Mjcf,
}

/// The grip kinds `bimanus export --grip` takes.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum GripArg {
    Motor,
    Kinematic,
}

/// `bimanus export`: writes pair `pair` of the dataset at `out` as GLB or MJCF.
pub fn export(
    pair: &str,
    out: &std::path::Path,
    format: ExportFormat,
    output: Option<PathBuf>,
    grip: Option<GripArg>,
) -> Result<Code> {
    match format {
        ExportFormat::Glb => {
            let output = output.unwrap_or_else(|| PathBuf::from("scene.glb"));
            crate::report::export_pair(out, pair, &output)?;
            eprintln!("wrote {}", output.display());
        }
        ExportFormat::Mjcf => {
            let output = output.unwrap_or_else(|| PathBuf::from("scene.xml"));
            let grip = grip.map(grip_kind);
            let s = crate::export::export_pair_mjcf(out, pair, &output, grip)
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
    Ok(SUCCESS)
}

/// The physics grip a `--grip` flag names.
pub fn grip_kind(grip: GripArg) -> crate::physics::params::Grip {
    use crate::physics::params::Grip as GripKind;
    match grip {
        GripArg::Motor => GripKind::Motor,
        GripArg::Kinematic => GripKind::Kinematic,
    }
}

/// One pair's shake test run again by [`rerun_shake`]: the verdict the run recorded, the new
/// result and its per-step trace.
pub struct ShakeRerun {
    pub inputs: crate::export::source::PairShakeInputs,
    pub result: crate::physics::ShakeResult,
    pub steps: Vec<crate::physics::shake::StepTrace>,
    pub elapsed: std::time::Duration,
}

/// Rebuilds pair `pair` of the dataset at `out` as its run did and runs its shake test again,
/// traced, with the recorded `[shake_test]` (or `schedule`'s) and the grip `grip` overrides.
pub fn rerun_shake(
    pair: &str,
    out: &std::path::Path,
    schedule: Option<&std::path::Path>,
    grip: Option<GripArg>,
) -> Result<ShakeRerun> {
    let source = crate::export::PairSource::open(out).with_context(|| format!("opening {}", out.display()))?;
    let mut params = match schedule {
        Some(path) => crate::config::RunConfig::load(path)?.shake_test,
        None => source.shake_params().clone(),
    };
    if let Some(g) = grip {
        params.grip = grip_kind(g);
    }
    let inputs = source
        .shake_inputs(pair, &params)
        .with_context(|| format!("rebuilding pair `{pair}` of {}", out.display()))?;
    let started = std::time::Instant::now();
    let (result, steps) = crate::physics::shake::shake_test_traced(&inputs.object, &inputs.bodies, &params.physics)
        .with_context(|| format!("shake-testing pair `{pair}`"))?;
    Ok(ShakeRerun {
        inputs,
        result,
        steps,
        elapsed: started.elapsed(),
    })
}

/// `bimanus shake`: reruns the pair and prints its phases beside the recorded verdict.
pub fn shake(
    pair: &str,
    out: &std::path::Path,
    schedule: Option<&std::path::Path>,
    grip: Option<GripArg>,
    trace: Option<&std::path::Path>,
) -> Result<Code> {
    let ShakeRerun {
        inputs,
        result,
        steps,
        elapsed,
    } = rerun_shake(pair, out, schedule, grip)?;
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
    Ok(SUCCESS)
}

/// Writes the per-step trace of [`trace_csv`] to `path`.
fn write_trace(
    path: &std::path::Path,
    result: &crate::physics::ShakeResult,
    steps: &[crate::physics::shake::StepTrace],
) -> Result<()> {
    crate::dataset::write_file(path, trace_csv(result, steps).as_bytes(), "the shake trace")?;
    Ok(())
}

/// The per-step trace as CSV: one row per step, the servo errors as `servo_<k>` columns.
pub fn trace_csv(result: &crate::physics::ShakeResult, steps: &[crate::physics::shake::StepTrace]) -> String {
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
    csv
}
