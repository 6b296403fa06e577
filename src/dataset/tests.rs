//! Tests of the dataset layout: markers, hashes, settings, leases, staging and normalisation.

use super::normalise::{read_record, write_record};
use super::*;
use crate::metrics::{DexterityNormaliser, Weights};
use crate::output::table::TableBuilder;

fn temp_root(case: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("bimanus-ds-{}-{case}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    root
}

/// A run of this boot and pid namespace on host `name` with process id `pid`.
fn host(name: &str, pid: u32) -> Owner {
    Owner {
        host: name.into(),
        pid,
        token: format!("{name}-{pid}"),
        ..Owner::current()
    }
}

/// Sets `path`'s modification time `secs` seconds back.
fn backdate(path: &Path, secs: u64) {
    let then = std::time::SystemTime::now() - std::time::Duration::from_secs(secs);
    std::fs::File::options()
        .write(true)
        .open(path)
        .and_then(|f| f.set_modified(then))
        .unwrap();
}

fn settings(seed: u64) -> Settings {
    Settings {
        format: SETTINGS_FORMAT.into(),
        version: "test".into(),
        schema_version: 1,
        seed,
        schedule: serde_json::json!({"metrics": {"alpha": 0.4, "beta": 0.3, "gamma": 0.3}}),
        hands: HandsFingerprint {
            name: "h".into(),
            profile_sha256: "p".into(),
            right_urdf_sha256: "r".into(),
            left_urdf_sha256: "l".into(),
            meshes_sha256: "m".into(),
        },
    }
}

/// Pairs with the raw metrics given and NaN normalised columns, as the pipeline writes them;
/// each pair's `sigma_max` is twice its `sigma_min` (`inv_sigma_max` its reciprocal).
fn pairs_batch(fc: &[f64], sigma: &[f64]) -> RecordBatch {
    let n = fc.len();
    TableBuilder::new()
        .f64("fc_residual", fc.to_vec())
        .f64("sigma_min", sigma.to_vec())
        .f64("inv_sigma_max", sigma.iter().map(|s| 0.5 / s).collect())
        .f64("torque_t", vec![0.5; n])
        .f64("q_force_closure", vec![f64::NAN; n])
        .f64("q_dexterity", vec![f64::NAN; n])
        .f64("q_torque", vec![f64::NAN; n])
        .f64("score", vec![f64::NAN; n])
        .finish()
}

/// Writes object `id` with every table (pairs from `fc`/`sigma`) under `s`'s settings.
fn write(ds: &Dataset, s: &Settings, id: &str, fc: &[f64], sigma: &[f64]) -> Marker {
    let small = TableBuilder::new().u32("x", vec![1, 2]).finish();
    let mut tables: Vec<(&str, RecordBatch)> = TABLES[..4].iter().map(|t| (*t, small.clone())).collect();
    tables.push(("pairs", pairs_batch(fc, sigma)));
    let marker = Marker {
        format: MARKER_FORMAT.into(),
        object_id: id.into(),
        source: format!("{id}.obj"),
        source_sha256: sha256_hex(id.as_bytes()),
        settings_sha256: s.sha256(),
        written_by: ds.owner().clone(),
        grasps: 2,
        pairs: fc.len(),
        shake_passed: 0,
        enclosed_points: 0,
        stages: vec![],
        rejected: BTreeMap::new(),
        rejections: Vec::new(),
        files: BTreeMap::new(),
        inputs: BTreeMap::new(),
    };
    ds.write_object(&tables, marker).unwrap()
}

fn new_dataset(case: &str) -> (Dataset, Settings) {
    let ds = Dataset::create_as(&temp_root(case), host("node-a", std::process::id())).unwrap();
    let s = settings(7);
    ds.claim_settings(&s).unwrap();
    (ds, s)
}

/// Every file below `dir`, relative to it.
fn files_below(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(
                files_below(&p)
                    .into_iter()
                    .map(|f| format!("{}/{f}", e.file_name().to_string_lossy())),
            );
        } else {
            out.push(e.file_name().to_string_lossy().into_owned());
        }
    }
    out.sort();
    out
}

#[test]
fn object_files_land_with_a_marker_recording_their_hashes_and_no_staging_left() {
    let (ds, s) = new_dataset("land");
    let marker = write(&ds, &s, "a", &[1.0], &[0.5]);
    let pairs = ds.table_file("pairs", "a");
    assert_eq!(
        marker.files["pairs"],
        FileRecord::of(&std::fs::read(&pairs).unwrap()),
        "pairs record"
    );
    assert_eq!(
        marker.files.len(),
        TABLES.len(),
        "one record per table: {:?}",
        marker.files.keys()
    );
    let scan = ds.scan().unwrap();
    assert_eq!(
        scan.complete.keys().collect::<Vec<_>>(),
        vec!["a"],
        "damaged: {:?}",
        scan.damaged
    );
    let root = ds.root.clone();
    drop(ds);
    assert!(
        !root.join(STAGING).exists(),
        "staging left: {:?}",
        files_below(&root.join(STAGING))
    );
}

/// Bug: an empty, truncated or foreign `_complete/<id>.json` counted as complete everywhere.
#[test]
fn markers_that_are_empty_truncated_or_foreign_count_as_damaged() {
    let (ds, s) = new_dataset("bad-markers");
    let good = std::fs::read(ds.marker_file(&write(&ds, &s, "a", &[1.0], &[0.5]).object_id)).unwrap();
    for (id, text) in [
        ("empty", Vec::new()),
        ("truncated", good[..good.len() / 2].to_vec()),
        ("hello", br#"{"hello":1}"#.to_vec()),
    ] {
        std::fs::write(ds.marker_file(id), &text).unwrap();
    }
    let scan = ds.scan().unwrap();
    assert_eq!(
        scan.complete.keys().collect::<Vec<_>>(),
        vec!["a"],
        "case: bad markers complete"
    );
    for id in ["empty", "truncated", "hello"] {
        assert!(
            scan.damaged[id].contains("not a valid marker"),
            "{id}: {}",
            scan.damaged[id]
        );
    }
}

/// Bug: with the pairs file deleted or a byte of it flipped, the marker still said complete.
#[test]
fn a_deleted_or_bit_flipped_table_file_makes_its_object_damaged() {
    let (ds, s) = new_dataset("bitrot");
    write(&ds, &s, "deleted", &[1.0], &[0.5]);
    write(&ds, &s, "flipped", &[1.0, 2.0], &[0.5, 0.25]);
    std::fs::remove_file(ds.table_file("pairs", "deleted")).unwrap();
    let file = ds.table_file("grasps", "flipped");
    let mut bytes = std::fs::read(&file).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x10;
    std::fs::write(&file, &bytes).unwrap();
    let scan = ds.scan().unwrap();
    assert!(
        scan.complete.is_empty(),
        "complete despite damage: {:?}",
        scan.complete.keys()
    );
    assert!(
        scan.damaged["deleted"].contains("no such file"),
        "{}",
        scan.damaged["deleted"]
    );
    assert!(
        scan.damaged["flipped"].contains("SHA-256 differs"),
        "{}",
        scan.damaged["flipped"]
    );
}

/// Bug: resuming with another seed mixed two runs' data in one directory.
#[test]
fn other_settings_are_refused_naming_the_difference() {
    let (ds, _) = new_dataset("settings");
    let e = ds.claim_settings(&settings(8)).unwrap_err().to_string();
    assert!(e.contains("seed: 7 in the dataset, 8 in this run"), "{e}");
    ds.claim_settings(&settings(7)).expect("the same settings are accepted");
}

/// Bug: dead staging was recognised by the local /proc/<pid> alone, so on a shared file system
/// one node deleted another node's live files.
#[test]
fn cleanup_removes_only_this_hosts_dead_staging() {
    let root = temp_root("two-hosts");
    let dead = host("node-a", u32::MAX - 1);
    let other_namespace = Owner {
        pid_namespace: "pid:[elsewhere]".into(),
        ..dead.clone()
    };
    let dirs = [
        ("node-a", dead.staging_name()),
        ("node-a", other_namespace.staging_name()),
        ("node-b", host("node-b", u32::MAX - 1).staging_name()),
    ];
    for (h, name) in &dirs {
        std::fs::create_dir_all(root.join(STAGING).join(h).join(name)).unwrap();
    }
    std::fs::create_dir_all(root.join("pairs/object=x")).unwrap();
    std::fs::write(root.join(format!("pairs/object=x/part-0.tmp.{}", dead.pid)), b"old").unwrap();
    Dataset::create_as(&root, host("node-a", std::process::id())).unwrap();
    let kept: Vec<bool> = dirs
        .iter()
        .map(|(h, n)| root.join(STAGING).join(h).join(n).exists())
        .collect();
    assert_eq!(
        kept,
        [false, true, true],
        "node-a's dead staging removed, another pid namespace's and node-b's kept"
    );
    assert!(
        files_below(&root.join("pairs")).is_empty(),
        "old temp file kept: {:?}",
        files_below(&root.join("pairs"))
    );
}

#[test]
fn leases_are_exclusive_and_a_dead_local_holder_is_taken_over() {
    let (ds, _) = new_dataset("leases");
    let lease = ds.lease_object("a").unwrap().expect("free lease");
    let other_host = Dataset::create_as(&ds.root, host("node-b", 1)).unwrap();
    let held = other_host.lease_object("a").unwrap().expect_err("a lease taken twice");
    assert!(held.to_string().contains("node-a"), "{held}");
    drop(lease);
    let path = ds.lease_file("b");
    std::fs::write(&path, serde_json::to_vec(&host("node-a", u32::MAX - 1)).unwrap()).unwrap();
    assert!(
        other_host.lease_object("b").unwrap().is_err(),
        "node-b took node-a's lease"
    );
    assert!(
        ds.lease_object("b").unwrap().is_ok(),
        "node-a did not take over its dead process's lease"
    );
}

/// Bug: containers sharing a host name but not a pid namespace saw each other's pids as dead
/// and took each other's leases. Only the lease timeout frees such a lease, as an old-format
/// lease (host and pid only) and another host's.
#[test]
fn a_lease_of_another_pid_namespace_is_freed_only_by_the_timeout() {
    let (ds, _) = new_dataset("namespaces");
    let ds = ds.with_lease_timeout(std::time::Duration::from_secs(60));
    let container = Owner {
        pid_namespace: "pid:[other-container]".into(),
        ..host("node-a", u32::MAX - 1)
    };
    let old_format = serde_json::json!({"host": "node-a", "pid": u32::MAX - 1});
    for (id, text) in [
        ("c", serde_json::to_vec(&container).unwrap()),
        ("o", serde_json::to_vec(&old_format).unwrap()),
        ("h", serde_json::to_vec(&host("node-z", 5)).unwrap()),
    ] {
        let path = ds.lease_file(id);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        let held = ds.lease_object(id).unwrap().expect_err("taken before the timeout");
        assert!(held.is_live(), "{id}: a fresh lease counts as live: {held}");
        backdate(&path, 61);
        let held = ds.lease_holder(id).unwrap();
        assert!(!held.is_live(), "{id}: a lease not refreshed for 61 s counts as live");
        assert!(held.to_string().contains(&format!("rm '{}'", path.display())), "{held}");
        ds.lease_object(id).unwrap().expect("a stale lease is taken over");
    }
}

/// The heartbeat keeps a held lease fresh, and a lease taken over by another run is not
/// removed when its first holder lets go.
#[test]
fn the_heartbeat_refreshes_a_held_lease_and_drop_spares_a_successor() {
    let (ds, _) = new_dataset("heartbeat");
    let ds = ds.with_lease_timeout(std::time::Duration::from_millis(400));
    let lease = ds.lease_object("a").unwrap().expect("free lease");
    let path = ds.lease_file("a");
    backdate(&path, 3600);
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(
        owner::age(&path).unwrap() < std::time::Duration::from_secs(1),
        "not refreshed"
    );
    let successor = serde_json::to_vec(&host("node-b", 9)).unwrap();
    std::fs::write(&path, &successor).unwrap();
    assert!(!lease.is_held(), "still held after a takeover");
    drop(lease);
    assert_eq!(
        std::fs::read(&path).unwrap(),
        successor,
        "the successor's lease was removed"
    );
}

/// The normaliser the tests written before `metrics.dexterity_normaliser` assume.
const BY_SIGMA_MIN: DexterityNormaliser = DexterityNormaliser::MaxSigmaMin;

/// Issue 28: `q_dexterity` divides by the largest sigma_max (the paper's eq. 12) or by the
/// largest sigma_min; the record names the one used, and another one normalises again.
#[test]
fn the_record_names_the_dexterity_normaliser_and_another_one_renormalises() {
    let (ds, s) = new_dataset("dexterity-normaliser");
    let w = Weights::new(0.0, 1.0, 0.0).unwrap();
    // sigma_min 0.5 and 1: sigma_max 1 and 2 (pairs_batch doubles them).
    write(&ds, &s, "a", &[1.0], &[0.5]);
    write(&ds, &s, "b", &[1.0], &[1.0]);
    let q = |id: &str| {
        f64_column(&read_parquet(&ds.table_file("pairs", id)).unwrap(), "q_dexterity")
            .unwrap()
            .value(0)
    };
    let by_max = normalise(&ds, &w, DexterityNormaliser::MaxSigmaMax).unwrap();
    assert_eq!(
        by_max.dexterity_normaliser,
        DexterityNormaliser::MaxSigmaMax,
        "recorded"
    );
    assert_eq!((by_max.max_sigma_min, by_max.max_sigma_max), (1.0, 2.0), "maxima");
    assert_eq!((q("a"), q("b")), (0.25, 0.5), "divided by the largest sigma_max, 2");
    let by_min = normalise(&ds, &w, BY_SIGMA_MIN).unwrap();
    assert_eq!(by_min.dexterity_normaliser, BY_SIGMA_MIN, "recorded after the change");
    assert_eq!((q("a"), q("b")), (0.5, 1.0), "divided by the largest sigma_min, 1");
    assert_eq!(
        read_record(&ds).unwrap().unwrap(),
        by_min,
        "dataset.json holds the last"
    );
}

/// Bug: one failed object left every score NaN; now the normalisation covers the complete
/// objects, records them, and renormalises when another one completes.
#[test]
fn normalisation_covers_the_complete_objects_and_renormalises_when_one_is_added() {
    let (ds, s) = new_dataset("normalise");
    let w = Weights::new(0.4, 0.3, 0.3).unwrap();
    write(&ds, &s, "a", &[1.0, 2.0], &[0.5, 1.0]);
    let first = normalise(&ds, &w, BY_SIGMA_MIN).unwrap();
    assert_eq!(first.objects.keys().collect::<Vec<_>>(), vec!["a"], "covered");
    assert_eq!(
        (first.max_fc_residual, first.max_sigma_min),
        (2.0, 1.0),
        "maxima over a"
    );
    let q = |id: &str| {
        f64_column(&read_parquet(&ds.table_file("pairs", id)).unwrap(), "q_force_closure")
            .unwrap()
            .values()
            .to_vec()
    };
    assert_eq!(q("a"), vec![0.5, 0.0], "q_for of a over max 2");
    write(&ds, &s, "b", &[4.0], &[0.5]);
    let second = normalise(&ds, &w, BY_SIGMA_MIN).unwrap();
    assert_eq!(
        second.objects.keys().collect::<Vec<_>>(),
        vec!["a", "b"],
        "covered after b"
    );
    assert_eq!(q("a"), vec![0.75, 0.5], "a renormalised over max 4");
    let scan = ds.scan().unwrap();
    assert_eq!(scan.complete.len(), 2, "normalised files rejected: {:?}", scan.damaged);
    assert!(
        scan.normalisation.unwrap().covers(scan.complete.keys()),
        "record does not cover"
    );
    let again = normalise(&ds, &w, BY_SIGMA_MIN).unwrap();
    assert_eq!(again, second, "a covered dataset was normalised again differently");
}

/// Bug: a kill during normalisation left `part-0.tmp.<pid>` in the table folders, which
/// `pd.read_parquet("out/pairs")` read as duplicate rows.
#[test]
fn a_normalisation_killed_midway_leaves_nothing_in_table_folders_and_valid_objects() {
    let (ds, s) = new_dataset("killed-normalise");
    let w = Weights::new(0.4, 0.3, 0.3).unwrap();
    write(&ds, &s, "a", &[1.0], &[0.5]);
    write(&ds, &s, "b", &[2.0], &[0.25]);
    normalise(&ds, &w, BY_SIGMA_MIN).unwrap();
    write(&ds, &s, "c", &[4.0], &[1.0]);
    // The state after a kill between moving a's new file into place and b's: what normalise
    // does, stopped by hand.
    let before = read_record(&ds).unwrap().unwrap();
    let staged = ds.staged_path(&ds.table_file("pairs", "a")).unwrap();
    let renormalised = pairs_batch(&[1.0], &[0.5]);
    let record = write_file(&staged, &encode_parquet(&renormalised).unwrap(), "test").unwrap();
    let mut unfinished = before.clone();
    unfinished.finished = false;
    unfinished.superseded = before
        .objects
        .iter()
        .map(|(k, v)| (k.clone(), vec![v.clone()]))
        .collect();
    unfinished.objects.insert("a".into(), record);
    write_record(&ds, &unfinished).unwrap();
    ds.commit_staged(&ds.table_file("pairs", "a"), "test").unwrap();
    let leftover = ds.staged_path(&ds.table_file("pairs", "b")).unwrap();
    std::fs::write(&leftover, b"half a parquet file").unwrap();
    let pairs = files_below(&ds.root.join("pairs"));
    assert_eq!(
        pairs,
        vec![
            "object=a/part-0.parquet",
            "object=b/part-0.parquet",
            "object=c/part-0.parquet"
        ],
        "table folder"
    );
    let scan = ds.scan().unwrap();
    assert_eq!(scan.complete.len(), 3, "damaged after the kill: {:?}", scan.damaged);
    assert!(
        !scan.normalisation.unwrap().covers(scan.complete.keys()),
        "an unfinished record counts as covering"
    );
    let done = normalise(&ds, &w, BY_SIGMA_MIN).unwrap();
    assert!(done.finished && done.objects.len() == 3, "{done:?}");
}

/// Bug: f32 schedule values read back from `_settings.json` differed in the last digit
/// (serde_json's fast float parsing), so a resume with the same settings was refused.
#[test]
fn settings_with_the_default_schedule_read_back_equal() {
    let (ds, _) = new_dataset("float-roundtrip");
    let schedule = crate::config::RunConfig::from_toml("", Path::new("<defaults>")).unwrap();
    let mut s = settings(7);
    s.schedule = serde_json::to_value(&schedule).unwrap();
    let fresh = Dataset::create_as(&temp_root("float-roundtrip-2"), host("node-a", 1)).unwrap();
    fresh.claim_settings(&s).unwrap();
    let back = fresh.settings().unwrap().unwrap();
    assert_eq!(back.sha256(), s.sha256(), "differences: {:?}", back.differences(&s));
    fresh
        .claim_settings(&s)
        .expect("the same settings refused after a round trip");
    drop(ds);
}

/// Issue 26: a corrupt `dataset.json` made every normalised object count as damaged and be
/// recomputed; the scan now says the record is corrupt, naming it.
#[test]
fn a_corrupt_normalisation_record_is_an_error_naming_it_not_damage() {
    let (ds, s) = new_dataset("corrupt-record");
    let w = Weights::new(0.4, 0.3, 0.3).unwrap();
    write(&ds, &s, "a", &[1.0], &[0.5]);
    normalise(&ds, &w, BY_SIGMA_MIN).unwrap();
    assert_eq!(ds.scan().unwrap().complete.len(), 1, "normalised and complete");
    std::fs::write(
        ds.root.join("dataset.json"),
        b"{\"format\": \"bimanus-normalisation/1\", \"fini",
    )
    .unwrap();
    let e = ds.scan().unwrap_err().to_string();
    assert!(
        e.contains("dataset.json") && e.contains("not a valid normalisation record"),
        "{e}"
    );
    assert!(ds.verify("a").is_err(), "verify refuses too");
}

/// Bug: a run that finished its objects while another run still held a complete object's lease
/// (it marks an object complete just before giving the lease back) failed its normalisation
/// with "cannot normalise object". It now waits for the lease and normalises.
#[test]
fn normalisation_waits_for_a_complete_objects_lease_held_by_another_run() {
    let (ds, s) = new_dataset("normalise-wait");
    let w = Weights::new(0.4, 0.3, 0.3).unwrap();
    write(&ds, &s, "a", &[1.0, 2.0], &[0.5, 1.0]);
    let other_host = Dataset::create_as(&ds.root, host("node-b", 1)).unwrap();
    let lease = other_host.lease_object("a").unwrap().expect("free lease");
    let released = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(300));
        drop(lease);
    });
    let record = normalise(&ds, &w, BY_SIGMA_MIN).expect("normalised once the lease is given back");
    released.join().unwrap();
    assert!(record.finished, "{record:?}");
    assert_eq!(record.objects.keys().collect::<Vec<_>>(), vec!["a"], "covered");
    let batch = read_parquet(&ds.table_file("pairs", "a")).unwrap();
    let q = f64_column(&batch, "q_force_closure").unwrap();
    assert!(
        q.values().iter().all(|v| v.is_finite()),
        "a's normalised rows are in place: {q:?}"
    );
}
