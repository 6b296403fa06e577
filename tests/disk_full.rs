//! A disk that fills during a run (issue 26, item 20): the run exits 2 (objects failed), not 1
//! (bad input), and still writes its finished manifest listing the failures. The test mounts a
//! small tmpfs, which needs root; elsewhere it skips, saying so.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// A mounted tmpfs, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Option<Self> {
        std::fs::create_dir_all(dir).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .output()
            .is_ok_and(|o| o.status.success());
        ok.then(|| Tmpfs(dir.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// Bug: a full disk made the run exit 1 and left only the unfinished manifest, as if the input
/// were bad; the objects written before it were fine and the others had simply failed.
#[test]
fn a_full_disk_fails_objects_with_exit_2_and_a_finished_manifest() {
    let work = common::temp_dir("disk-full", "run");
    let Some(disk) = Tmpfs::mount(&work.join("disk"), "300k") else {
        eprintln!("a_full_disk_fails_objects_with_exit_2_and_a_finished_manifest: skipped, cannot mount a tmpfs here (needs root); nothing was checked");
        return;
    };
    let schedule = work.join("schedule.toml");
    std::fs::write(
        &schedule,
        "[sample_points]\npoints_per_side = 8\n\n[shake_test]\nenabled = false\n",
    )
    .unwrap();
    let out = disk.0.join("out");
    let o = common::run_command(&common::root().join("assets/objects"), &schedule, &out, 7)
        .arg("--quiet")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("the disk is full"), "300 kB fills during the run: {e}");
    assert_eq!(o.status.code(), Some(2), "objects failed, not bad input: {e}");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(
        manifest["finished"],
        serde_json::json!(true),
        "the final manifest is written"
    );
    let failures = manifest["failures"].as_array().expect("failures listed");
    assert!(
        !failures.is_empty()
            && failures
                .iter()
                .all(|f| f["error"].as_str().is_some_and(|m| m.contains("disk is full"))),
        "each failure says the disk is full: {failures:?}"
    );
    assert!(!out.join(".staging").exists(), "no staging left behind");
}
