//! The CLI on bad input: every case must exit non-zero without a panic, with a message that
//! names the file and the element at fault.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::root;

/// A fresh, empty directory for one case.
fn temp_dir(case: &str) -> PathBuf {
    common::temp_dir("bad-input", case)
}

/// A copy of the bundled RH8D hand directory under `dir/hands`.
fn copy_hands(dir: &Path) -> PathBuf {
    let hands = dir.join("hands");
    std::fs::create_dir_all(&hands).unwrap();
    for e in std::fs::read_dir(root().join("assets/hands/rh8d")).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, hands.join(p.file_name().unwrap())).unwrap();
        }
    }
    hands
}

/// A small schedule so that the cases that do run stay fast.
const FAST: &str = "[sample_points]\npoints_per_side = 4\n";

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

/// Longest any one case may run; a hang (a FIFO read, `/dev/zero`) fails the case instead of
/// the whole suite.
const DEADLINE: Duration = Duration::from_secs(120);

fn bimanus(case: &str, args: &[&std::ffi::OsStr]) -> Outcome {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bimanus"))
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .env_remove("JOB_COMPLETION_INDEX")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{case}: cannot start bimanus: {e}"));
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = Vec::new();
            if let Some(mut pipe) = pipe {
                let _ = pipe.read_to_end(&mut text);
            }
            String::from_utf8_lossy(&text).into_owned()
        })
    };
    let stdout = drain(child.stdout.take().map(|p| Box::new(p) as _));
    let stderr = drain(child.stderr.take().map(|p| Box::new(p) as _));
    let started = Instant::now();
    let status = common::wait_or_kill(&mut child, started, DEADLINE)
        .unwrap_or_else(|| panic!("{case}: bimanus did not finish in {DEADLINE:?} (hangs on its input?)"));
    let o = Outcome {
        code: status.code(),
        stdout: stdout.join().unwrap(),
        stderr: stderr.join().unwrap(),
    };
    assert!(
        !o.stderr.contains("panicked") && !o.stdout.contains("panicked"),
        "{case}: bimanus panicked:\n{}",
        o.stderr
    );
    o
}

/// `bimanus run` with the given hands dir, schedule (written to the temp dir when given) and
/// objects.
fn run_case(case: &str, dir: &Path, hands: &Path, schedule: Option<&str>, objects: &[PathBuf]) -> Outcome {
    let sched = dir.join("schedule.toml");
    std::fs::write(&sched, schedule.unwrap_or(FAST)).unwrap();
    run_into(case, hands, &sched, objects, &dir.join("out"))
}

/// `bimanus run` of `objects` into `out` with the given hands dir and schedule file.
fn run_into(case: &str, hands: &Path, schedule: &Path, objects: &[PathBuf], out: &Path) -> Outcome {
    let mut args: Vec<std::ffi::OsString> = vec!["run".into(), "--objects".into()];
    args.extend(objects.iter().map(|p| p.clone().into_os_string()));
    for (flag, value) in [("--hands", hands), ("--out", out), ("--schedule", schedule)] {
        args.push(flag.into());
        args.push(value.into());
    }
    args.extend(["--seed", "3", "--jobs", "1"].map(Into::into));
    let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    bimanus(case, &refs)
}

fn assert_fails(case: &str, o: &Outcome, needles: &[&str]) {
    assert!(
        matches!(o.code, Some(c) if c != 0),
        "{case}: expected a non-zero exit, got {:?}\nstderr:\n{}",
        o.code,
        o.stderr
    );
    for n in needles {
        assert!(
            o.stderr.contains(n),
            "{case}: stderr does not mention `{n}`:\n{}",
            o.stderr
        );
    }
}

fn bundled_box() -> PathBuf {
    root().join("assets/objects/box.obj")
}

#[test]
fn malformed_hand_urdf_is_named() {
    let dir = temp_dir("malformed-urdf");
    let hands = copy_hands(&dir);
    let urdf = hands.join("rh8d_right.urdf");
    let text = std::fs::read_to_string(&urdf).unwrap();
    std::fs::write(&urdf, &text[..text.len() / 2]).unwrap();
    let o = run_case("truncated URDF", &dir, &hands, None, &[bundled_box()]);
    assert_fails("truncated URDF", &o, &["rh8d_right.urdf", "URDF"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_hand_mesh_is_named_and_can_be_allowed() {
    let dir = temp_dir("missing-mesh");
    let hands = copy_hands(&dir);
    let urdf = hands.join("rh8d_right.urdf");
    let text = std::fs::read_to_string(&urdf).unwrap();
    let anchor = "<link name=\"r_palm\">";
    assert!(text.contains(anchor), "bundled URDF lost its r_palm link");
    let text = text.replacen(
        anchor,
        &format!(
            "{anchor}\n    <collision>\n      <geometry>\n        <mesh filename=\"meshes/no_such_palm.stl\" scale=\"0.001 0.001 0.001\" />\n      </geometry>\n    </collision>"
        ),
        1,
    );
    std::fs::write(&urdf, text).unwrap();

    let case = "missing mesh, not allowed";
    let o = run_case(case, &dir, &hands, None, &[bundled_box()]);
    assert_fails(
        case,
        &o,
        &["rh8d_right.urdf", "r_palm", "no_such_palm.stl", "allow_missing_meshes"],
    );

    let case = "missing mesh, allowed";
    let schedule = format!("[hands]\nallow_missing_meshes = true\n{FAST}");
    let o = run_case(case, &dir, &hands, Some(&schedule), &[bundled_box()]);
    assert_eq!(o.code, Some(0), "{case}: expected success\nstderr:\n{}", o.stderr);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("out/manifest.json")).unwrap()).unwrap();
    let skipped = &manifest["hands"]["right"]["skipped_meshes"];
    let listed = skipped.as_array().is_some_and(|a| {
        a.iter()
            .any(|m| m["link"] == "r_palm" && m["path"].as_str().is_some_and(|p| p.ends_with("no_such_palm.stl")))
    });
    assert!(listed, "{case}: manifest does not list the skipped mesh: {skipped}");
    assert!(
        dir.join("out/_complete/box.json").exists(),
        "{case}: the object was not completed"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nan_vertex_is_named() {
    let dir = temp_dir("nan-vertex");
    let obj = dir.join("nan_tri.obj");
    std::fs::write(&obj, "v 0 0 0\nv NaN 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n").unwrap();
    let o = run_case("NaN vertex", &dir, &root().join("assets/hands/rh8d"), None, &[obj]);
    assert_fails("NaN vertex", &o, &["nan_tri.obj", "vertex 2", "not finite"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn empty_meshes_are_named() {
    let dir = temp_dir("empty-mesh");
    let empty = dir.join("empty.obj");
    std::fs::write(&empty, "").unwrap();
    let points = dir.join("points_only.obj");
    std::fs::write(&points, "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    for (case, obj) in [("empty OBJ", empty), ("OBJ without faces", points)] {
        let name = obj.file_name().unwrap().to_str().unwrap().to_owned();
        let o = run_case(case, &dir, &root().join("assets/hands/rh8d"), None, &[obj]);
        assert_fails(case, &o, &[&name, "no triangles"]);
        assert_eq!(o.code, Some(2), "{case}: a failed object exits with 2");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_object_file_is_named() {
    let dir = temp_dir("missing-object");
    let hands = root().join("assets/hands/rh8d");
    let case = "missing object on the command line";
    let o = run_case(case, &dir, &hands, None, &[dir.join("not_here.obj")]);
    assert_fails(case, &o, &["not_here.obj", "does not exist"]);

    // Listed in a list file next to a good object: the good one is done, the run exits 2.
    let case = "missing object in a list file";
    let list = dir.join("objects.txt");
    std::fs::write(&list, format!("gone.obj\n{}\n", bundled_box().display())).unwrap();
    let o = run_case(case, &dir, &hands, None, &[list]);
    assert_fails(case, &o, &["gone.obj", "does not exist"]);
    assert_eq!(o.code, Some(2), "{case}: a failed object exits with 2");
    assert!(
        dir.join("out/_complete/box.json").exists(),
        "{case}: the good object was not processed"
    );
    assert!(
        !dir.join("out/_complete/gone.json").exists(),
        "{case}: the missing object is marked complete"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unknown_schedule_key_is_named() {
    let dir = temp_dir("unknown-key");
    let hands = root().join("assets/hands/rh8d");
    for (case, text, needle) in [
        ("unknown key", "[approach]\nstepp_m = 0.1\n", "stepp_m"),
        ("unknown section", "[aproach]\nstep_m = 0.1\n", "aproach"),
        ("unknown nested key", "[close_fingers.pso]\nparticle = 3\n", "particle"),
    ] {
        let o = run_case(case, &dir, &hands, Some(text), &[bundled_box()]);
        assert_fails(case, &o, &["schedule.toml", needle]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_schedule_value_is_named() {
    let dir = temp_dir("bad-value");
    let hands = root().join("assets/hands/rh8d");
    for (case, text, needle) in [
        ("negative integer voxel", "[object]\nvoxel_m = -1\n", "voxel_m"),
        ("negative float voxel", "[object]\nvoxel_m = -1.0\n", "object.voxel_m"),
        ("string voxel", "[object]\nvoxel_m = \"big\"\n", "voxel_m"),
        (
            "zero particles",
            "[close_fingers.pso]\nparticles = 0\n",
            "close_fingers.pso.particles",
        ),
        (
            "nan radius",
            "[shape_complementarity]\nradius_m = nan\n",
            "shape_complementarity.radius_m",
        ),
        ("bad method", "[close_fingers]\nmethod = \"squeeze\"\n", "squeeze"),
    ] {
        let o = run_case(case, &dir, &hands, Some(text), &[bundled_box()]);
        assert_fails(case, &o, &["schedule.toml", needle]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A schedule file holding [`FAST`] in `dir`.
fn fast_schedule(dir: &Path) -> PathBuf {
    let sched = dir.join("schedule.toml");
    std::fs::write(&sched, FAST).unwrap();
    sched
}

/// Asserts `o` is refused as bad input: exit 1, each needle in the message.
fn assert_bad_input(case: &str, o: &Outcome, needles: &[&str]) {
    assert_fails(case, o, needles);
    assert_eq!(o.code, Some(1), "{case}: bad input exits with 1\nstderr:\n{}", o.stderr);
}

/// Issue 26, 6: `--objects D/objects --out D` wrote the objects table among the meshes.
#[test]
fn out_around_or_inside_an_input_folder_is_refused() {
    let dir = temp_dir("out-around-input");
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    std::fs::copy(bundled_box(), objects.join("box.obj")).unwrap();
    std::os::unix::fs::symlink(&dir, dir.join("alias")).unwrap();
    let sched = fast_schedule(&dir);
    let folder = "contains the input folder";
    for (case, input, out, needle) in [
        ("out holds the objects folder", &objects, dir.clone(), folder),
        ("out holds it through a symlink", &objects, dir.join("alias"), folder),
        ("out holds it through `..`", &objects, objects.join("../new/.."), folder),
        (
            "out is the objects folder",
            &objects,
            objects.clone(),
            "inside the input folder",
        ),
        (
            "out is inside the objects folder",
            &objects,
            objects.join("ds"),
            "inside the input folder",
        ),
        (
            "out holds an object file",
            &objects.join("box.obj"),
            dir.clone(),
            "contains the input file",
        ),
    ] {
        let o = run_into(case, &common::rh8d_dir(), &sched, std::slice::from_ref(input), &out);
        assert_bad_input(case, &o, &[needle, "--out"]);
    }
    assert!(
        !objects.join("object=box").exists(),
        "a table was written among the meshes"
    );
    assert!(
        !dir.join("_complete").exists() && !objects.join("ds").exists(),
        "a dataset was started"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 26, 20: `--out /` was accepted; an existing file as `--out` is refused too.
#[test]
fn out_at_the_root_or_on_a_file_is_refused() {
    let dir = temp_dir("out-root");
    let sched = fast_schedule(&dir);
    let o = run_into("--out /", &common::rh8d_dir(), &sched, &[bundled_box()], Path::new("/"));
    assert_bad_input("--out /", &o, &["file-system root"]);
    let file = dir.join("a_file");
    std::fs::write(&file, "x").unwrap();
    let o = run_into("--out a file", &common::rh8d_dir(), &sched, &[bundled_box()], &file);
    assert_bad_input("--out a file", &o, &["a_file", "not a folder"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 26, 10: usage errors exited 2, the code the README keeps for failed objects.
#[test]
fn usage_errors_exit_1_and_help_exits_0() {
    let dir = temp_dir("usage");
    let out = dir.join("out");
    let base: [std::ffi::OsString; 7] = [
        "run".into(),
        "--objects".into(),
        bundled_box().into(),
        "--hands".into(),
        common::rh8d_dir().into(),
        "--out".into(),
        out.clone().into(),
    ];
    for (case, extra) in [
        ("negative seed", ["--seed", "-1"]),
        ("seed above u64", ["--seed", "18446744073709551616"]),
        ("negative jobs", ["--jobs", "-1"]),
        ("mistyped flag", ["--sed", "7"]),
    ] {
        let mut args: Vec<&std::ffi::OsStr> = base.iter().map(|a| a.as_os_str()).collect();
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        assert_bad_input(case, &bimanus(case, &args), &[extra[0]]);
    }
    let o = bimanus("no subcommand", &[]);
    assert_eq!(o.code, Some(1), "no subcommand: {}", o.stderr);
    for (case, args) in [
        ("--help", &["--help"][..]),
        ("--version", &["--version"]),
        ("run --help", &["run", "--help"]),
    ] {
        let args: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
        let o = bimanus(case, &args);
        assert_eq!(o.code, Some(0), "{case}: {}", o.stderr);
        assert!(
            o.stdout.contains("bimanus") || o.stdout.contains("Usage"),
            "{case}: {}",
            o.stdout
        );
    }
    assert!(!out.exists(), "a usage error started a dataset");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 26, 11: a non-UTF-8 file name ran, then every reader of the dataset failed.
#[test]
fn a_non_utf8_object_name_is_refused() {
    use std::os::unix::ffi::OsStrExt;
    let dir = temp_dir("non-utf8");
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    let bad = objects.join(std::ffi::OsStr::from_bytes(b"caf\xe9.obj"));
    std::fs::copy(bundled_box(), &bad).unwrap();
    for (case, input) in [("in a folder", &objects), ("given as a file", &bad)] {
        let o = run_case(case, &dir, &common::rh8d_dir(), None, std::slice::from_ref(input));
        assert_bad_input(case, &o, &["caf\u{FFFD}.obj", "not valid UTF-8", "rename"]);
    }
    let hands = dir.join(std::ffi::OsStr::from_bytes(b"h\xe4nde"));
    std::fs::rename(copy_hands(&dir), &hands).unwrap();
    let o = run_case("hands folder", &dir, &hands, None, &[bundled_box()]);
    assert_bad_input("hands folder", &o, &["h\u{FFFD}nde", "not valid UTF-8"]);
    assert!(!dir.join("out").exists(), "a refused run started a dataset");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 26, 13: one file listed 10,000 times gave "two inputs share this id: X and X".
#[test]
fn a_file_listed_twice_is_taken_once() {
    let dir = temp_dir("listed-twice");
    let list = dir.join("objects.txt");
    let line = format!("{}\n", bundled_box().display());
    std::fs::write(&list, line.repeat(10_000)).unwrap();
    let case = "one path 10,000 times";
    let o = run_case(case, &dir, &common::rh8d_dir(), None, std::slice::from_ref(&list));
    assert_eq!(o.code, Some(0), "{case}: {}", o.stderr);
    let warnings: Vec<&str> = o.stderr.lines().filter(|l| l.contains("duplicate")).collect();
    assert_eq!(warnings.len(), 1, "{case}: one warning line:\n{}", o.stderr);
    assert!(warnings[0].contains("9999"), "{case}: {}", warnings[0]);
    assert!(dir.join("out/_complete/box.json").exists(), "{case}: box not done");

    let case = "two files with one stem";
    for sub in ["a", "b"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        std::fs::copy(bundled_box(), dir.join(sub).join("twin.obj")).unwrap();
    }
    let o = run_case(
        case,
        &dir,
        &common::rh8d_dir(),
        None,
        &[dir.join("a/twin.obj"), dir.join("b/twin.obj")],
    );
    assert_bad_input(case, &o, &["two inputs share this id", "twin"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 26, 14: an empty list file wrote a "complete" dataset of 0 objects.
#[test]
fn an_empty_list_file_is_refused() {
    let dir = temp_dir("empty-list");
    let list = dir.join("objects.txt");
    for (case, text) in [("empty", ""), ("comments only", "# none yet\n\n   \n")] {
        std::fs::write(&list, text).unwrap();
        let o = run_case(case, &dir, &common::rh8d_dir(), None, std::slice::from_ref(&list));
        assert_bad_input(case, &o, &["objects.txt", "names no objects"]);
    }
    assert!(!dir.join("out").exists(), "a refused run started a dataset");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 26, 20: a schedule of `/dev/zero` read until memory ran out; every text input is
/// bounded, and a device or an oversized file is refused by name.
#[test]
fn endless_or_oversized_text_inputs_are_refused() {
    let dir = temp_dir("endless");
    let sched = fast_schedule(&dir);
    let zero = Path::new("/dev/zero");
    let o = run_into(
        "schedule /dev/zero",
        &common::rh8d_dir(),
        zero,
        &[bundled_box()],
        &dir.join("out"),
    );
    assert_bad_input(
        "schedule /dev/zero",
        &o,
        &["/dev/zero", "a device", "not a regular file"],
    );
    let huge = |name: &str| {
        let path = dir.join(name);
        std::fs::File::create(&path).unwrap().set_len(65 << 20).unwrap();
        path
    };
    let o = run_into(
        "huge schedule",
        &common::rh8d_dir(),
        &huge("huge.toml"),
        &[bundled_box()],
        &dir.join("out"),
    );
    assert_bad_input("huge schedule", &o, &["huge.toml", "larger than 64 MiB"]);
    let o = run_into(
        "huge list",
        &common::rh8d_dir(),
        &sched,
        &[huge("huge.txt")],
        &dir.join("out"),
    );
    assert_bad_input("huge list", &o, &["huge.txt", "larger than 64 MiB"]);
    let args = [
        "hand",
        "check",
        "--hands",
        "assets/hands/rh8d",
        "--profile",
        "/dev/zero",
    ];
    let args: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
    let o = bimanus("profile /dev/zero", &args);
    assert_bad_input("profile /dev/zero", &o, &["/dev/zero", "not a regular file"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 26, 20: a FIFO given as an input hung the run; each is refused before it is opened.
#[test]
fn fifo_inputs_are_refused() {
    let dir = temp_dir("fifo");
    let sched = fast_schedule(&dir);
    let fifo = |name: &str| {
        let path = dir.join(name);
        let made = Command::new("mkfifo").arg(&path).status().unwrap();
        assert!(made.success(), "mkfifo {}", path.display());
        path
    };
    let list = dir.join("objects.txt");
    std::fs::write(&list, "pipe_listed.obj\n").unwrap();
    fifo("pipe_listed.obj");
    let out = dir.join("out");
    for (case, objects, schedule) in [
        ("object", fifo("pipe.obj"), sched.clone()),
        ("list file", fifo("pipe.txt"), sched.clone()),
        ("listed object", list, sched.clone()),
        ("schedule", bundled_box(), fifo("pipe.toml")),
    ] {
        let o = run_into(case, &common::rh8d_dir(), &schedule, &[objects], &out);
        assert_bad_input(case, &o, &["pipe", "FIFO"]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
