//! A dataset that never calls itself complete when it is not (issue 26, items 1-3): shards
//! that never ran, mixed shard counts, an object redone after normalisation, and an input
//! file changed since its object was done, each through the `bimanus` command line.

mod common;

use bimanus::job::shard_of;
use bimanus::stats::dataset_stats;
use common::copy_bundled_objects;
use std::path::{Path, PathBuf};
use std::process::Output;

const SCHEDULE: &str = "[sample_points]\npoints_per_side = 4\n\n[shake_test]\nenabled = false\n";
const OBJECTS: [&str; 3] = ["bowl", "box", "cylinder"];

/// A work folder with the bundled objects and the small schedule.
fn setup(case: &str) -> (PathBuf, PathBuf, PathBuf) {
    let work = common::temp_dir("completeness", case);
    let objects = work.join("objects");
    copy_bundled_objects(&objects, &OBJECTS);
    let schedule = work.join("schedule.toml");
    std::fs::write(&schedule, SCHEDULE).unwrap();
    (work.join("out"), objects, schedule)
}

/// Runs `bimanus run` (quiet, seed 7) with `extra` arguments, printing what it said.
fn run(case: &str, objects: &Path, schedule: &Path, out: &Path, extra: &[&str]) -> Output {
    let o = common::run_command(objects, schedule, out, 7)
        .arg("--quiet")
        .args(extra)
        .output()
        .expect("start bimanus");
    eprintln!("{case}: exit {:?}\n{}", o.status.code(), text(&o.stderr));
    o
}

/// Runs another `bimanus` subcommand.
fn bimanus(args: &[&str]) -> Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_bimanus"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("start bimanus")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The first pair id of `object` in the dataset at `out`.
fn a_pair_of(out: &Path, object: &str) -> String {
    let file = out
        .join("pairs")
        .join(format!("object={object}"))
        .join("part-0.parquet");
    let batches = common::read_parquet(&file).unwrap();
    let ids = batches[0]
        .column_by_name("pair_id")
        .unwrap()
        .as_any()
        .downcast_ref::<arrow::array::StringArray>()
        .expect("pair_id is a string column")
        .value(0)
        .to_string();
    ids
}

/// Bug: `run --shard 0/3` then `merge` said "0 missing", normalised and exited 0, and `stats`
/// called the dataset complete without the objects of shards 1 and 2.
#[test]
fn shards_that_never_ran_are_named_and_the_dataset_is_not_complete() {
    let (out, objects, schedule) = setup("never-ran");
    let o = run("shard 0/3", &objects, &schedule, &out, &["--shard", "0/3"]);
    assert!(o.status.success(), "shard 0/3 runs");
    let unrun: Vec<&str> = OBJECTS.iter().copied().filter(|id| shard_of(id, 3) != 0).collect();
    assert!(!unrun.is_empty(), "some bundled object lies outside shard 0 of 3");
    let merge = bimanus(&["merge", out.to_str().unwrap()]);
    let said = text(&merge.stdout);
    assert_eq!(merge.status.code(), Some(2), "merge with shards never run: {said}");
    for id in &unrun {
        let shard = format!("shard {}/3 never ran", shard_of(id, 3));
        assert!(
            said.contains(&shard) && said.contains(id),
            "merge names {shard} and {id}: {said}"
        );
    }
    assert!(!said.contains("normalised "), "nothing normalised: {said}");
    let stats = dataset_stats(&out).unwrap();
    assert!(!stats.complete, "stats: not complete");
    assert!(
        stats.incomplete.iter().any(|w| w.contains("never ran")),
        "stats says a shard never ran: {:?}",
        stats.incomplete
    );
    assert_eq!(
        stats.objects.missing,
        unrun.len(),
        "missing: {:?}",
        stats.objects.missing_ids
    );
}

/// Bug: 0/2 then 1/3 and 2/3 split the objects two ways, so some were never run while every
/// shard exited 0. A second shard count is refused, naming both counts.
#[test]
fn a_second_shard_count_is_refused() {
    let (out, objects, schedule) = setup("mixed");
    assert!(run("shard 0/2", &objects, &schedule, &out, &["--shard", "0/2"])
        .status
        .success());
    let o = run("shard 1/3", &objects, &schedule, &out, &["--shard", "1/3"]);
    assert_eq!(o.status.code(), Some(1), "a second shard count is bad input");
    let e = text(&o.stderr);
    assert!(
        e.contains("2 shards") && e.contains("3 shards"),
        "names both counts: {e}"
    );
    assert!(
        !out.join("manifest-shard-1-of-3.json").exists(),
        "the refused shard wrote no manifest"
    );
}

/// Bug: an object redone after normalisation kept NaN scores while `stats` said complete,
/// because the normalisation record still listed it. The record now covers an object only
/// while its pairs file is the one normalised, and a `--shard 0/1` run normalises.
#[test]
fn a_redone_object_is_normalised_again_before_the_dataset_is_complete() {
    let (out, objects, schedule) = setup("redone");
    assert!(run("full run", &objects, &schedule, &out, &[]).status.success());
    assert!(dataset_stats(&out).unwrap().complete, "the full run is complete");
    let grasps = out.join("grasps/object=box/part-0.parquet");
    std::fs::remove_file(&grasps).unwrap();
    let i = shard_of("box", 2);
    let shard = format!("{i}/2");
    let o = run("box's shard of 2", &objects, &schedule, &out, &["--shard", &shard]);
    assert!(
        o.status.success() && text(&o.stderr).contains("redoing it"),
        "box is redone"
    );
    let stats = dataset_stats(&out).unwrap();
    assert!(!stats.complete, "box's new pairs are not normalised yet");
    assert!(
        stats.incomplete.iter().any(|w| w.contains("not normalised")),
        "{:?}",
        stats.incomplete
    );
    assert!(
        bimanus(&["merge", out.to_str().unwrap()]).status.success(),
        "merge normalises"
    );
    assert!(dataset_stats(&out).unwrap().complete, "complete after merge");
    std::fs::remove_file(&grasps).unwrap();
    let o = run("--shard 0/1", &objects, &schedule, &out, &["--shard", "0/1"]);
    assert!(o.status.success(), "0/1 redoes box");
    let stats = dataset_stats(&out).unwrap();
    assert!(
        stats.complete,
        "a --shard 0/1 run covers every object and normalises: {:?}",
        stats.incomplete
    );
}

/// Bug: a mesh edited after its object was done kept the old grasps ("3 already complete"),
/// and `export` drew the new mesh under them. Every reader now refuses the changed input with
/// one message, and a rerun redoes the object.
#[test]
fn a_changed_mesh_is_refused_by_the_readers_and_redone_by_a_rerun() {
    let (out, objects, schedule) = setup("changed");
    assert!(run("first run", &objects, &schedule, &out, &[]).status.success());
    let pair = a_pair_of(&out, "box");
    let mesh = objects.join("box.obj");
    let mut bytes = std::fs::read(&mesh).unwrap();
    bytes.extend_from_slice(b"# edited\n");
    std::fs::write(&mesh, bytes).unwrap();
    let out_arg = out.to_str().unwrap();
    let glb = out.with_extension("glb");
    for (reader, args) in [
        (
            "export glb",
            vec!["export", "--pair", &pair, out_arg, "-o", glb.to_str().unwrap()],
        ),
        ("shake", vec!["shake", "--pair", &pair, out_arg]),
    ] {
        let o = bimanus(&args);
        let e = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{reader} refuses: {e}");
        assert!(e.contains("changed since the object was done"), "{reader}: {e}");
    }
    let o = run("rerun", &objects, &schedule, &out, &[]);
    let e = text(&o.stderr);
    assert!(o.status.success(), "rerun: {e}");
    assert!(
        e.contains("object box: its file")
            && e.contains("changed since the object was done")
            && e.contains("redoing it"),
        "the rerun says why box is redone: {e}"
    );
    assert!(!e.contains("object cylinder"), "unchanged objects are not redone: {e}");
    let pair = a_pair_of(&out, "box");
    let o = bimanus(&["export", "--pair", &pair, out_arg, "-o", glb.to_str().unwrap()]);
    assert!(o.status.success(), "export after the redo: {}", text(&o.stderr));
    assert!(dataset_stats(&out).unwrap().complete, "complete again");
}

/// A URDF object's mesh is an input too: editing the mesh it names makes the object pending.
#[test]
fn a_changed_mesh_named_by_a_urdf_makes_its_object_pending() {
    let (out, objects, schedule) = setup("urdf-mesh");
    let only = objects.join("urdf");
    std::fs::create_dir_all(&only).unwrap();
    std::fs::rename(objects.join("box.obj"), only.join("box_mesh.obj")).unwrap();
    let urdf = "<robot name=\"crate\"><link name=\"base\"><visual><geometry>\
                <mesh filename=\"box_mesh.obj\"/></geometry></visual></link></robot>\n";
    std::fs::write(only.join("crate.urdf"), urdf).unwrap();
    let list = only.join("crate.urdf");
    assert!(run("urdf run", &list, &schedule, &out, &[]).status.success());
    let marker = std::fs::read_to_string(out.join("_complete/crate.json")).unwrap();
    assert!(
        marker.contains("box_mesh.obj"),
        "the marker records the mesh the URDF names: {marker}"
    );
    let again = run("unchanged", &list, &schedule, &out, &[]);
    assert!(
        !text(&again.stderr).contains("redoing"),
        "nothing changed, nothing redone"
    );
    let mesh = only.join("box_mesh.obj");
    let mut bytes = std::fs::read(&mesh).unwrap();
    bytes.extend_from_slice(b"# edited\n");
    std::fs::write(&mesh, bytes).unwrap();
    let o = run("mesh edited", &list, &schedule, &out, &[]);
    let e = text(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("box_mesh.obj") && e.contains("redoing it"),
        "the edited mesh is named: {e}"
    );
}

/// Review of issue 26: a hand's mesh files were never fingerprinted, so scaled hand meshes
/// kept the old grasps as "already complete" and `export` drew the new hand under them.
#[test]
fn a_changed_hand_mesh_is_another_hand() {
    let (out, objects, schedule) = setup("hand-mesh");
    let hands = out.with_extension("hands");
    std::fs::create_dir_all(&hands).unwrap();
    common::copy_tree(&common::root().join("assets/hands/pentad"), &hands, &[]);
    let hand_run = |case: &str| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_bimanus"))
            .args(["run", "--quiet", "--seed", "7", "--jobs", "1", "--objects"])
            .arg(objects.join("box.obj"))
            .arg("--hands")
            .arg(&hands)
            .arg("--schedule")
            .arg(&schedule)
            .arg("--out")
            .arg(&out)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .output()
            .unwrap();
        eprintln!("{case}: {:?} {}", o.status.code(), text(&o.stderr));
        o
    };
    assert!(hand_run("pentad").status.success());
    let pair = a_pair_of(&out, "box");
    let mesh = hands.join("meshes/palm.obj");
    let mut bytes = std::fs::read(&mesh).unwrap();
    bytes.extend_from_slice(b"# edited\n");
    std::fs::write(&mesh, bytes).unwrap();
    let o = hand_run("palm mesh edited");
    assert_eq!(o.status.code(), Some(1), "another hand is other settings");
    assert!(
        text(&o.stderr).contains("meshes_sha256"),
        "names the hand meshes: {}",
        text(&o.stderr)
    );
    let glb = out.with_extension("glb");
    let o = bimanus(&[
        "export",
        "--pair",
        &pair,
        out.to_str().unwrap(),
        "-o",
        glb.to_str().unwrap(),
    ]);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "export refuses: {e}");
    assert!(e.contains("a mesh file a hand URDF names"), "{e}");
}

/// Review of issue 26: only `run` noticed a changed input; `stats` said complete and `merge`
/// normalised and exited 0.
#[test]
fn stats_and_merge_name_a_changed_input() {
    let (out, objects, schedule) = setup("stats-changed");
    assert!(run("first run", &objects, &schedule, &out, &[]).status.success());
    let mesh = objects.join("bowl.obj");
    let mut bytes = std::fs::read(&mesh).unwrap();
    bytes.extend_from_slice(b"# edited\n");
    std::fs::write(&mesh, bytes).unwrap();
    let stats = dataset_stats(&out).unwrap();
    assert!(!stats.complete, "a changed object is stale");
    assert_eq!(stats.objects.changed, 1, "{:?}", stats.objects.changed_ids);
    let merge = bimanus(&["merge", out.to_str().unwrap()]);
    let said = text(&merge.stdout);
    assert_eq!(merge.status.code(), Some(2), "{said}");
    assert!(said.contains("changed: bowl"), "{said}");
}

/// Review of issue 26: with `_plans/` deleted, `merge` said "0 missing" after one shard of
/// three; the shard manifests still give the count.
#[test]
fn shards_never_run_are_named_from_the_manifests_when_the_plans_are_gone() {
    let (out, objects, schedule) = setup("plans-gone");
    assert!(run("shard 0/3", &objects, &schedule, &out, &["--shard", "0/3"])
        .status
        .success());
    std::fs::remove_dir_all(out.join("_plans")).unwrap();
    let merge = bimanus(&["merge", out.to_str().unwrap()]);
    let said = text(&merge.stdout);
    assert_eq!(merge.status.code(), Some(2), "{said}");
    assert!(
        said.contains("shard 1/3 never ran") && said.contains("shard 2/3 never ran"),
        "{said}"
    );
    assert!(!dataset_stats(&out).unwrap().complete, "not complete");
}

/// Review of issue 26: an object that failed on redo kept its old tables, which Parquet
/// readers took for data, and `merge` exited 0 with a failed object.
#[test]
fn a_failed_redo_leaves_no_old_rows_and_merge_exits_2() {
    let (out, objects, schedule) = setup("failed-redo");
    assert!(run("first run", &objects, &schedule, &out, &[]).status.success());
    std::fs::write(objects.join("box.obj"), "not a mesh\n").unwrap();
    let o = run("box broken", &objects, &schedule, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "box fails");
    for table in ["objects", "grasps", "contacts", "enclosed_points", "pairs"] {
        let dir = out.join(table).join("object=box");
        assert!(
            !dir.join("part-0.parquet").exists(),
            "{table}: the old box rows are gone"
        );
    }
    let merge = bimanus(&["merge", out.to_str().unwrap()]);
    assert_eq!(merge.status.code(), Some(2), "a failed object: {}", text(&merge.stdout));
}

/// Review of issue 26: readers rebuilt pairs from the manifest's seed and schedule, which
/// nothing checked against `_settings.json`.
#[test]
fn readers_refuse_a_manifest_whose_settings_were_edited() {
    let (out, objects, schedule) = setup("manifest-edit");
    assert!(run("first run", &objects, &schedule, &out, &[]).status.success());
    let pair = a_pair_of(&out, "box");
    let path = out.join("manifest.json");
    let mut manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    manifest["seed"] = serde_json::json!(8);
    std::fs::write(&path, serde_json::to_vec_pretty(&manifest).unwrap()).unwrap();
    let o = bimanus(&["shake", "--pair", &pair, out.to_str().unwrap()]);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("differ from the dataset's _settings.json") && e.contains("seed"),
        "{e}"
    );
}
