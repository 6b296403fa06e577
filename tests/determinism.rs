//! A run's tables depend on the seed and the inputs only: not on the thread count, not on
//! sharding, and a rerun into a finished dataset does nothing.

mod common;

use bimanus::job::{self, Progress, RunOptions, RunSummary};
use common::{assert_same_tables, root, tables};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const SEED: u64 = 9;

/// The bundled objects plus one more copy of the box, named so that it falls in shard 0 of 2
/// (the three bundled ids all hash to shard 1), in `work/objects`.
fn objects_dir(work: &Path) -> PathBuf {
    let dir = work.join("objects");
    if !dir.exists() {
        std::fs::create_dir_all(&dir).unwrap();
        for name in ["bowl", "box", "cylinder"] {
            let from = root().join(format!("assets/objects/{name}.obj"));
            std::fs::copy(from, dir.join(format!("{name}.obj"))).unwrap();
        }
        let extra = (0..64)
            .map(|i| format!("box_{i}"))
            .find(|id| job::shard_of(id, 2) == 0)
            .expect("64 ids, none in shard 0 of 2: shard_of is not spreading ids");
        std::fs::copy(root().join("assets/objects/box.obj"), dir.join(format!("{extra}.obj"))).unwrap();
    }
    dir
}

const OBJECTS: usize = 4;

fn options(work: &Path, out: &str, jobs: usize, shard: Option<(usize, usize)>) -> RunOptions {
    let schedule = work.join("schedule.toml");
    if !schedule.exists() {
        std::fs::write(&schedule, "[sample_points]\npoints_per_side = 8\n").unwrap();
    }
    RunOptions {
        objects: vec![objects_dir(work)],
        hands_dir: common::rh8d_dir(),
        profile: None,
        schedule_path: Some(schedule),
        schedule_text: None,
        out: work.join(out),
        seed: SEED,
        jobs: Some(jobs),
        shard,
        progress: Progress::Quiet,
        lease_timeout: bimanus::dataset::DEFAULT_LEASE_TIMEOUT,
    }
}

fn run(case: &str, opts: &RunOptions) -> RunSummary {
    let s = job::run(opts).unwrap_or_else(|e| panic!("{case}: {e}"));
    assert!(s.failures.is_empty(), "{case}: failures {:?}", s.failures);
    s
}

fn grasp_rows(dir: &Path) -> usize {
    tables(dir)
        .iter()
        .filter(|(p, _)| p.starts_with("grasps"))
        .flat_map(|(_, b)| b.iter().map(|b| b.num_rows()))
        .sum()
}

#[test]
fn thread_count_sharding_and_resume_do_not_change_the_tables() {
    let work = common::temp_dir("determinism", "all");

    // One thread against two.
    let one = options(&work, "jobs1", 1, None);
    let s1 = run("--jobs 1", &one);
    assert_eq!(s1.objects_total, OBJECTS, "objects: {s1:?}");
    assert_eq!(s1.objects_done, OBJECTS, "--jobs 1: {s1:?}");
    assert!(
        s1.grasps > 0,
        "--jobs 1 found no grasps: the comparison would be vacuous"
    );
    assert_eq!(
        grasp_rows(&one.out),
        s1.grasps,
        "grasps table rows differ from the summary"
    );
    let two = options(&work, "jobs2", 2, None);
    let s2 = run("--jobs 2", &two);
    assert_eq!(s2.grasps, s1.grasps, "--jobs 2 found a different number of grasps");
    assert_same_tables("--jobs 1 vs --jobs 2", &one.out, &two.out);

    // Two shards into one directory against the unsharded run.
    let a = run("--shard 0/2", &options(&work, "sharded", 2, Some((0, 2))));
    let b = run("--shard 1/2", &options(&work, "sharded", 1, Some((1, 2))));
    eprintln!(
        "{} grasps; shard 0/2 has {} objects, shard 1/2 has {}",
        s1.grasps, a.objects_total, b.objects_total
    );
    assert_eq!(
        a.objects_total + b.objects_total,
        OBJECTS,
        "shards 0/2 and 1/2 do not partition the objects: {a:?} {b:?}"
    );
    assert!(
        a.objects_total > 0 && b.objects_total > 0,
        "a shard is empty: the sharded comparison is vacuous"
    );
    assert_eq!(a.objects_skipped + b.objects_skipped, 0, "a shard skipped objects");
    let merged =
        job::merge(&work.join("sharded"), bimanus::dataset::DEFAULT_LEASE_TIMEOUT).expect("merge of the two shards");
    assert!(
        merged.missing.is_empty() && merged.normalisation.is_some(),
        "merge: {merged:?}"
    );
    assert_same_tables("--shard 0/2 + 1/2 vs unsharded", &one.out, &work.join("sharded"));
    for name in ["manifest-shard-0-of-2.json", "manifest-shard-1-of-2.json"] {
        assert!(work.join("sharded").join(name).exists(), "sharded run wrote no {name}");
    }

    // A rerun into the finished dataset skips every object and leaves the files alone.
    let before: BTreeMap<PathBuf, Vec<u8>> = tables(&one.out)
        .keys()
        .map(|p| (p.clone(), std::fs::read(one.out.join(p)).unwrap()))
        .collect();
    let again = run("rerun into a complete dir", &one);
    assert_eq!(
        (again.objects_skipped, again.objects_done, again.grasps),
        (OBJECTS, 0, 0),
        "rerun into a complete dir: {again:?}"
    );
    for (p, bytes) in &before {
        assert_eq!(
            &std::fs::read(one.out.join(p)).unwrap(),
            bytes,
            "rerun rewrote {}",
            p.display()
        );
    }

    // Drop one object's marker: only that object is redone, to the same tables.
    std::fs::remove_file(one.out.join("_complete/cylinder.json")).unwrap();
    let partial = run("rerun after removing one marker", &one);
    assert_eq!(
        (partial.objects_skipped, partial.objects_done),
        (OBJECTS - 1, 1),
        "rerun after removing cylinder's marker: {partial:?}"
    );
    assert_same_tables("resumed vs --jobs 2", &one.out, &two.out);
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn shards_spread_object_ids_evenly() {
    for n in [2, 3, 8] {
        let mut counts = vec![0usize; n];
        for i in 0..4000 {
            let s = job::shard_of(&format!("object_{i:05}"), n);
            assert!(s < n, "shard_of(object_{i:05}, {n}) = {s}");
            counts[s] += 1;
        }
        let expected = 4000 / n;
        for (s, &c) in counts.iter().enumerate() {
            assert!(
                c.abs_diff(expected) * 5 < expected,
                "shard {s} of {n} holds {c} of 4000 ids (expected about {expected}): {counts:?}"
            );
        }
    }
}

#[test]
fn the_seed_changes_the_grasps() {
    // Guards the comparisons above against a pipeline that ignores its seed.
    let work = common::temp_dir("determinism", "seed");
    let mut a = options(&work, "a", 2, None);
    a.objects = vec![root().join("assets/objects/cylinder.obj")];
    let mut b = a.clone();
    b.out = work.join("b");
    b.seed = SEED + 1;
    run("seed 9", &a);
    run("seed 10", &b);
    let (ta, tb) = (tables(&a.out), tables(&b.out));
    let key = Path::new("grasps/object=cylinder/part-0.parquet");
    assert!(ta.contains_key(key), "no {}", key.display());
    assert_ne!(ta[key], tb[key], "seeds 9 and 10 gave identical grasps");
    let _ = std::fs::remove_dir_all(&work);
}
