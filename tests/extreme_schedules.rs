//! The CLI driven through a table of extreme schedule values and objects (issue 12, part 4):
//! every case must exit cleanly (0, 1 or 2) without a panic, within a bounded time.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;

/// Longest one case may run before it counts as a hang.
const PER_CASE: Duration = Duration::from_secs(40);

/// Settings every case starts from, so the cases that run stay small.
const BASE: &str = "[sample_points]\npoints_per_side = 2\n[close_fingers.pso]\nparticles = 4\niterations = 2\n[fit_c_shape]\nrotations_deg = [0.0]\n";

/// Merges a case's TOML into `BASE` (tables of the case replace BASE's keys).
fn schedule_text(case: &str) -> String {
    let mut base: toml::Table = toml::from_str(BASE).unwrap();
    let extra: toml::Table = toml::from_str(case).unwrap_or_else(|e| panic!("case TOML `{case}`: {e}"));
    fn merge(into: &mut toml::Table, from: toml::Table) {
        for (k, v) in from {
            match (into.get_mut(&k), v) {
                (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
                (_, v) => {
                    into.insert(k, v);
                }
            }
        }
    }
    merge(&mut base, extra);
    toml::to_string(&base).unwrap()
}

struct Finished {
    out: PathBuf,
    code: i32,
    stderr: String,
    took: Duration,
}

/// Runs `bimanus run` on `objects` with the case's schedule, killing it past `PER_CASE`.
fn run_case(name: &str, case: &str, objects: &[PathBuf]) -> Finished {
    run_case_with_jobs(name, case, objects, "1")
}

fn run_case_with_jobs(name: &str, case: &str, objects: &[PathBuf], jobs: &str) -> Finished {
    run_case_full(name, case, objects, jobs, &common::rh8d_dir())
}

fn run_case_full(name: &str, case: &str, objects: &[PathBuf], jobs: &str, hands: &Path) -> Finished {
    let dir = common::temp_dir("extreme", name);
    let schedule = dir.join("schedule.toml");
    // Values TOML cannot hold as given (nan, inf) are written verbatim.
    let text = if case.contains("nan") || case.contains("inf") {
        format!("{BASE}{case}")
    } else {
        schedule_text(case)
    };
    std::fs::write(&schedule, text).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bimanus"));
    cmd.arg("run").arg("--objects").args(objects);
    cmd.args(["--hands".as_ref(), hands.as_os_str()]);
    cmd.args(["--out".as_ref(), dir.join("out").as_os_str()]);
    cmd.args([
        "--schedule".as_ref(),
        schedule.as_os_str(),
        "--jobs".as_ref(),
        jobs.as_ref(),
        "--quiet".as_ref(),
    ]);
    for v in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "JOB_COMPLETION_INDEX"] {
        cmd.env_remove(v);
    }
    let started = Instant::now();
    let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap_or_default());
    let status = common::wait_or_kill(&mut child, started, PER_CASE)
        .unwrap_or_else(|| panic!("case {name} (`{case}`): still running after {PER_CASE:?}"));
    Finished {
        out: dir.join("out"),
        code: status
            .code()
            .unwrap_or_else(|| panic!("case {name}: killed by a signal ({status:?})")),
        stderr: reader.join().unwrap(),
        took: started.elapsed(),
    }
}

fn object(name: &str) -> PathBuf {
    common::root().join("assets/objects").join(name)
}

/// A cube of side `side` in the file's units, written as OBJ.
fn cube_obj(dir: &Path, name: &str, side: f32) -> PathBuf {
    let mut text = String::new();
    for i in 0..8 {
        let c = |b: i32| if i >> b & 1 == 1 { side } else { 0.0 };
        text += &format!("v {} {} {}\n", c(0), c(1), c(2));
    }
    for f in ["1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"] {
        text += &format!("f {f}\n");
    }
    let path = dir.join(format!("{name}.obj"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The table: case name, schedule TOML, allowed exit codes, and text stderr must hold.
const CASES: &[(&str, &str, &[i32], &str)] = &[
    ("scale_1e9", "[object]\nscale = 1e9\n", &[1], "object.scale"),
    ("voxel_1e-9", "[object]\nvoxel_m = 1e-9\n", &[1], "object.voxel_m"),
    (
        "samples_per_voxel_1e9",
        "[object]\nsamples_per_voxel = 1e9\n",
        &[1],
        "object.samples_per_voxel",
    ),
    ("step_1e-9", "[approach]\nstep_m = 1e-9\n", &[1], "approach.step_m"),
    (
        "points_per_side_max",
        "[sample_points]\npoints_per_side = 4294967295\n",
        &[1],
        "points_per_side",
    ),
    (
        "particles_max",
        "[close_fingers.pso]\nparticles = 4294967295\n",
        &[1],
        "particles",
    ),
    (
        "substeps_huge",
        "[shake_test.physics]\nsubsteps = 1000000\n",
        &[1],
        "substeps",
    ),
    (
        "solver_iterations_huge",
        "[shake_test.physics]\nsolver_iterations = 1000000\n",
        &[1],
        "solver_iterations",
    ),
    (
        "timestep_1e-9",
        "[shake_test.physics]\ntimestep_s = 1e-9\n",
        &[1],
        "timestep_s",
    ),
    ("settle_1e9", "[shake_test.physics]\nsettle_s = 1e9\n", &[1], "settle_s"),
    (
        "squeeze_1e9",
        "[shake_test.physics]\nsqueeze_s = 1e9\n",
        &[1],
        "squeeze_s",
    ),
    (
        "radius_inf",
        "[shape_complementarity]\nradius_m = inf\n",
        &[1],
        "radius_m",
    ),
    ("density_nan", "[object]\ndensity_kg_m3 = nan\n", &[1], "density_kg_m3"),
    (
        "approach_budget",
        "[approach]\nstep_m = 1e-5\nmax_travel_m = 2.0\n",
        &[1],
        "run.max_approach_steps",
    ),
    (
        "voxel_smallest",
        "[object]\nvoxel_m = 1e-4\n",
        &[2],
        "run.max_cloud_points",
    ),
    (
        "scale_largest",
        "[object]\nscale = 1000.0\n",
        &[2],
        "run.max_cloud_points",
    ),
    ("scale_smallest", "[object]\nscale = 1e-6\n", &[0, 2], ""),
    ("voxel_coarsest", "[object]\nvoxel_m = 0.1\n", &[0, 2], ""),
    ("units_mm_on_metres", "[object]\nunits = \"mm\"\n", &[0, 2], "mm"),
    (
        "min_enclosed_max",
        "[approach]\nmin_enclosed = 10000000\n",
        &[0],
        "0 pairs",
    ),
    ("points_per_side_1", "[sample_points]\npoints_per_side = 1\n", &[0], ""),
    (
        "pso_no_iterations",
        "[close_fingers.pso]\nparticles = 1\niterations = 0\n",
        &[0],
        "",
    ),
    (
        "close_tiny_step",
        "[close_fingers]\nmethod = \"close_until_contact\"\nclosing_step_rad = 0.0001\n",
        &[0],
        "",
    ),
    ("approach_fine", "[approach]\nstep_m = 0.0001\n", &[0], ""),
    (
        "pairs_capped_to_0",
        "[pair_hands]\nmax_pairs_per_object = 0\nd_min_m = 0.0\nd_max_m = 10.0\n",
        &[0],
        "",
    ),
    ("eps_largest", "[metrics]\neps = 1000.0\n", &[0], ""),
    (
        "shake_coarse",
        "[shake_test.physics]\ntimestep_s = 0.1\nsubsteps = 1\nsolver_iterations = 1\n",
        &[0],
        "",
    ),
    ("shake_no_phases", "[shake_test.physics]\nphases = []\n", &[0], ""),
];

#[test]
fn extreme_schedule_values_exit_cleanly_in_bounded_time() {
    let started = Instant::now();
    let mut report = Vec::new();
    for (name, case, codes, expect) in CASES {
        let f = run_case(name, case, &[object("cylinder.obj")]);
        assert!(!f.stderr.contains("panicked"), "case {name}: panicked:\n{}", f.stderr);
        assert!(
            codes.contains(&f.code),
            "case {name} (`{case}`): exit {} not in {codes:?}:\n{}",
            f.code,
            f.stderr
        );
        assert!(
            f.stderr.contains(expect),
            "case {name}: stderr lacks `{expect}`:\n{}",
            f.stderr
        );
        report.push(format!("{name}: exit {} in {:.2} s", f.code, f.took.as_secs_f64()));
    }
    let f = run_case_with_jobs("jobs_huge", "", &[object("cylinder.obj")], "100000000");
    assert_eq!(f.code, 0, "--jobs 100000000: {}", f.stderr);
    assert!(
        f.stderr.contains("exceeds"),
        "--jobs 100000000 not clamped with a warning: {}",
        f.stderr
    );
    report.push(format!("jobs_huge: exit {} in {:.2} s", f.code, f.took.as_secs_f64()));
    eprintln!(
        "{}\nall {} cases in {:.1} s",
        report.join("\n"),
        CASES.len(),
        started.elapsed().as_secs_f64()
    );
}

/// Issue 12: one bad object (a 10 m box, a millimetre file read as metres) must fail alone:
/// the others finish and the exit code is 2.
#[test]
fn one_oversized_object_fails_alone_and_the_batch_exits_2() {
    let dir = common::temp_dir("extreme", "batch-objects");
    let huge = cube_obj(&dir, "box_mm_as_m", 100.0);
    let tiny = cube_obj(&dir, "box_1mm", 0.001);
    let f = run_case("batch", "", &[huge, tiny, object("cylinder.obj")]);
    assert_eq!(f.code, 2, "{}", f.stderr);
    assert!(
        f.stderr.contains("box_mm_as_m") && f.stderr.contains("object.units"),
        "{}",
        f.stderr
    );
    assert!(f.stderr.contains("box_1mm: warning"), "{}", f.stderr);
    let markers = common::marker_names(&f.out);
    assert!(markers.iter().any(|m| m.starts_with("cylinder")), "{markers:?}");
    assert!(markers.iter().any(|m| m.starts_with("box_1mm")), "{markers:?}");
    assert!(!markers.iter().any(|m| m.starts_with("box_mm_as_m")), "{markers:?}");
}

/// Issue 12: a NaN closing sign or joint value looped forever in the finger closing; the run
/// must finish (the NaN grasps rejected, or the profile refused).
#[test]
fn nan_closing_sign_in_the_profile_finishes() {
    let dir = common::temp_dir("extreme", "nan-hands");
    let src = common::rh8d_dir();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
    }
    let profile = std::fs::read_to_string(src.join("profile.toml")).unwrap();
    let edited = profile.replacen("closing_sign = [1.0]", "closing_sign = [nan]", 2);
    assert_ne!(edited, profile);
    std::fs::write(dir.join("profile.toml"), edited).unwrap();
    for method in ["pso", "close_until_contact"] {
        let case = format!("[close_fingers]\nmethod = \"{method}\"\n[sample_points]\npoints_per_side = 6\n");
        let f = run_case_full(
            &format!("nan-sign-{method}"),
            &case,
            &[object("cylinder.obj")],
            "1",
            &dir,
        );
        assert!(!f.stderr.contains("panicked"), "{method}: {}", f.stderr);
        assert!([0, 1, 2].contains(&f.code), "{method}: exit {}: {}", f.code, f.stderr);
    }
}

/// Issue 12: `object.sample_geometry` picks what a URDF object's cloud is sampled on.
#[test]
fn urdf_object_with_world_root_runs_on_either_geometry() {
    let dir = common::temp_dir("extreme", "urdf-object");
    let urdf = dir.join("table.urdf");
    std::fs::write(
        &urdf,
        r#"<robot name="table"><link name="world"/>
        <joint name="fix" type="fixed"><parent link="world"/><child link="top"/></joint>
        <link name="top"><visual><geometry><box size="0.3 0.12 0.12"/></geometry></visual>
        <collision><geometry><cylinder radius="0.06" length="0.3"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    for geometry in ["visual", "collision"] {
        let case = format!("[object]\nsample_geometry = \"{geometry}\"\n");
        let f = run_case(&format!("urdf-{geometry}"), &case, &[urdf.clone()]);
        assert_eq!(f.code, 0, "{geometry}: {}", f.stderr);
        assert_eq!(common::marker_names(&f.out).len(), 1, "{geometry}");
    }
}
