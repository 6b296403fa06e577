//! Leases and staging on a dataset shared by many processes and hosts, through the `bimanus`
//! command line: names that stay short, staging that never outlives its run, leases of dead
//! or foreign runs that are reported and taken over, and file systems without hard links.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SCHEDULE: &str = "[sample_points]\npoints_per_side = 4\n\n[shake_test]\nenabled = false\n";

/// `bimanus run --quiet` on `objects` into `out` (seed 3, the small schedule), extra args last.
fn run_cmd(objects: &Path, out: &Path, extra: &[&str]) -> Command {
    let schedule = out.with_extension("schedule.toml");
    if !schedule.exists() {
        std::fs::write(&schedule, SCHEDULE).unwrap();
    }
    let mut c = common::run_command(objects, &schedule, out, 3);
    c.arg("--quiet").args(extra);
    c
}

fn run(case: &str, objects: &Path, out: &Path, extra: &[&str]) -> Output {
    let o = run_cmd(objects, out, extra).output().expect("start bimanus");
    eprintln!("{case}: exit {:?}\n{}", o.status.code(), stderr(&o));
    o
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `work/objects` holding copies of bundled objects under new stems: `(bundled, stem)`.
fn objects(work: &Path, copies: &[(&str, &str)]) -> PathBuf {
    let dir = work.join("objects");
    std::fs::create_dir_all(&dir).unwrap();
    for (from, to) in copies {
        std::fs::copy(
            common::root().join(format!("assets/objects/{from}.obj")),
            dir.join(format!("{to}.obj")),
        )
        .unwrap();
    }
    dir
}

/// Bug: a 200-byte object stem failed with "cannot write a lease: File name too long" once the
/// `--out` folder's name passed about 40 bytes, because staging names held three path parts;
/// a host name over 255 bytes (`BIMANUS_HOSTNAME`) failed the same way.
#[test]
fn a_long_object_stem_in_a_long_out_folder_is_written() {
    let work = common::temp_dir("leases", "long-names");
    let stem = "s".repeat(200);
    let objects = objects(&work, &[("box", &stem)]);
    let out = work.join("d".repeat(100));
    let o = run_cmd(&objects, &out, &[])
        .env("BIMANUS_HOSTNAME", "h".repeat(300))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s = bimanus::stats::dataset_stats(&out).unwrap();
    assert!(s.complete, "{:?}", s.incomplete);
    assert!(out.join("_complete").join(format!("{stem}.json")).is_file());
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: a run refused after the dataset was opened left `.staging/<host>/<pid>/` behind.
#[test]
fn a_refused_run_leaves_no_staging() {
    let work = common::temp_dir("leases", "refused-staging");
    let objects = objects(&work, &[("box", "box")]);
    let out = work.join("out");
    std::fs::create_dir_all(out.join("manifest.json")).unwrap();
    let o = run("manifest.json is a folder", &objects, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(out.join("_settings.json").is_file(), "refused before staging anything");
    assert!(!out.join(".staging").exists(), "staging left by a refused run");
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: on a file system without hard links (link(2) gives EPERM) every run failed with
/// "permission denied: the directory is read-only". Leases and settings now fall back to
/// `create_new`; two runs at once still share the objects and a rerun still matches settings.
#[test]
fn leases_and_settings_work_without_hard_links() {
    let work = common::temp_dir("leases", "no-hardlinks");
    let objects = objects(&work, &[("box", "box"), ("cylinder", "cylinder")]);
    let out = work.join("out");
    let spawn = |host: &str| {
        run_cmd(&objects, &out, &[])
            .env(bimanus::dataset::io::NO_HARDLINKS_ENV, "1")
            .env("BIMANUS_HOSTNAME", host)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn("node-a"), spawn("node-b"));
    for o in [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()] {
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let rerun = run_cmd(&objects, &out, &[])
        .env(bimanus::dataset::io::NO_HARDLINKS_ENV, "1")
        .output()
        .unwrap();
    assert!(rerun.status.success(), "rerun: {}", stderr(&rerun));
    let s = bimanus::stats::dataset_stats(&out).unwrap();
    assert!(s.complete, "{:?}", s.incomplete);
    let _ = std::fs::remove_dir_all(&work);
}

/// Writes a lease at `path` naming `owner` (JSON), last refreshed `secs` seconds ago.
fn plant_lease(path: &Path, owner: serde_json::Value, secs: u64) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, owner.to_string()).unwrap();
    let touched = Command::new("touch")
        .arg("-d")
        .arg(format!("{secs} seconds ago"))
        .arg(path)
        .status()
        .unwrap();
    assert!(touched.success(), "touch -d failed");
}

/// Bug: a lease left by a dead run on another host made `run --quiet` exit 0, print nothing
/// and never do the object, and `merge` said "rerun their shards". Now the run exits 2 naming
/// the lease, its holder, its age and the command that releases it, the object is not counted
/// as done, and a run with a shorter `--lease-timeout` takes the lease over.
#[test]
fn a_dead_runs_lease_on_another_host_is_reported_and_taken_over_after_the_timeout() {
    let work = common::temp_dir("leases", "foreign-lease");
    let objects = objects(&work, &[("box", "box"), ("cylinder", "cylinder")]);
    let out = work.join("out");
    let lease = out.join("_leases/box.lease");
    let gone =
        serde_json::json!({"host": "node-gone", "pid": 4242, "boot_id": "b", "pid_namespace": "p", "token": "t"});
    plant_lease(&lease, gone, 120);
    let o = run("foreign lease", &objects, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    for needle in [
        "object box: not done",
        &lease.display().to_string(),
        "process 4242 on host node-gone",
        "last refreshed 12",
        &format!("rm '{}'", lease.display()),
        "--lease-timeout",
    ] {
        assert!(e.contains(needle), "no `{needle}` in: {e}");
    }
    assert!(lease.exists(), "the foreign lease was removed");
    let s = bimanus::stats::dataset_stats(&out).unwrap();
    assert!(!s.complete, "complete without box");
    let merge = Command::new(env!("CARGO_BIN_EXE_bimanus"))
        .arg("merge")
        .arg(&out)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&merge.stdout);
    assert_eq!(merge.status.code(), Some(2), "{said}");
    assert!(
        said.contains("missing: box: its lease") && said.contains("node-gone"),
        "{said}"
    );
    assert!(said.contains("under another run's lease"), "{said}");
    let o = run("shorter timeout", &objects, &out, &["--lease-timeout", "60"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = bimanus::stats::dataset_stats(&out).unwrap();
    assert!(s.complete, "{:?}", s.incomplete);
    assert!(!lease.exists(), "lease left after the takeover");
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: containers sharing a host name but not a pid namespace (k8s hostNetwork) saw each
/// other's pids as dead and took each other's leases. A lease naming another pid namespace
/// is left to its holder (exit 2, the lease kept) until the timeout.
#[test]
fn a_lease_of_a_container_sharing_the_host_name_is_not_taken() {
    let work = common::temp_dir("leases", "containers");
    let objects = objects(&work, &[("box", "box")]);
    let out = work.join("out");
    let lease = out.join("_leases/box.lease");
    let boot_id = std::fs::read_to_string("/proc/sys/kernel/random/boot_id").unwrap_or_default();
    let other = serde_json::json!({
        "host": "shared-host", "pid": u32::MAX - 1, "boot_id": boot_id.trim(),
        "pid_namespace": "pid:[container-a]", "token": "a"
    });
    plant_lease(&lease, other, 40);
    let o = run_cmd(&objects, &out, &[])
        .env("BIMANUS_HOSTNAME", "shared-host")
        .env(bimanus::dataset::PID_NAMESPACE_ENV, "pid:[container-b]")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("on host shared-host"), "{}", stderr(&o));
    assert!(lease.exists(), "container b took container a's lease");
    assert!(
        !out.join("_complete/box.json").exists(),
        "box done under another's lease"
    );
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: another host's `normalise.lease` made `run` and `merge` wait 600 s without a word.
/// They say at once what they wait for, and take the lease over once it is not refreshed for
/// the lease timeout.
#[test]
fn a_held_normalisation_lease_is_reported_at_once_and_taken_over_when_stale() {
    let work = common::temp_dir("leases", "normalise-lease");
    let objects = objects(&work, &[("box", "box")]);
    let out = work.join("out");
    assert!(run("first", &objects, &out, &[]).status.success());
    let lease = out.join("_leases/normalise.lease");
    let holder = serde_json::json!({"host": "node-x", "pid": 77});
    for merge in [false, true] {
        plant_lease(&lease, holder.clone(), 0);
        let started = std::time::Instant::now();
        let o = if merge {
            Command::new(env!("CARGO_BIN_EXE_bimanus"))
                .args(["merge", "--lease-timeout", "3"])
                .arg(&out)
                .output()
                .unwrap()
        } else {
            run("held normalisation", &objects, &out, &["--lease-timeout", "3"])
        };
        let waited = started.elapsed().as_secs_f64();
        assert!(o.status.success(), "merge {merge}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains("waiting for the normalisation lease") && e.contains("process 77 on host node-x"),
            "merge {merge}: {e}"
        );
        assert!((2.5..60.0).contains(&waited), "merge {merge}: waited {waited} s");
        assert!(!lease.exists(), "merge {merge}: lease left");
    }
    let _ = std::fs::remove_dir_all(&work);
}
