"""bimanus.run: the same bytes as the CLI, schedules as dicts and their errors, bundled
hands by name, the progress bar, the GIL, and Ctrl-C with resume."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

import bimanus
from conftest import JOBS, REPO, SEED, TINY, cli, markers, parquet_bytes


def test_python_run_and_cli_run_write_byte_identical_parquet(py_dataset, cli_dataset):
    ours, theirs = parquet_bytes(py_dataset.path), parquet_bytes(cli_dataset)
    assert len(ours) >= 15, f"only {len(ours)} Parquet files: {sorted(ours)}"
    assert sorted(ours) == sorted(theirs)
    differ = [p for p in ours if ours[p] != theirs[p]]
    assert not differ, f"files differ between bimanus.run and the CLI: {differ}"
    assert markers(py_dataset.path) == markers(cli_dataset) == ["bowl.json", "box.json", "cylinder.json"]


def test_run_returns_the_dataset_with_its_summary(py_dataset):
    s = py_dataset.summary
    assert s["objects_total"] == 3 and s["objects_done"] == 3 and not s["failures"], s
    assert s["normalised"] and not s["cancelled"], s
    assert s["pairs"] == py_dataset.pairs().collect().height > 0
    assert s["grasps"] == py_dataset.grasps().collect().height
    assert {r["stage"] for r in s["stages"]} >= {"sample_points", "pair_hands"}


def test_a_second_run_into_a_complete_dataset_does_nothing(py_dataset, copy_of):
    out = copy_of(py_dataset)
    before = parquet_bytes(out)
    again = bimanus.run(bimanus.data.objects(), "rh8d", out, schedule=TINY, seed=SEED, jobs=JOBS, progress=False)
    assert (again.summary["objects_skipped"], again.summary["objects_done"]) == (3, 0)
    assert parquet_bytes(out) == before


@pytest.mark.parametrize(
    "schedule, key",
    [
        ({"sample_points": {"points_per_side": 0}}, "sample_points.points_per_side"),
        ({"sample_points": {"pointz_per_side": 4}}, "pointz_per_side"),
        ({"shake_test": {"grip": "glue"}}, "glue"),
        ({"close_fingers": {"pso": {"particles": None}}}, "close_fingers.pso.particles"),
        ({"sample_points": 3}, "sample_points"),
    ],
)
def test_a_bad_schedule_dict_raises_schedule_error_naming_the_key(tmp_path, schedule, key):
    out = tmp_path / "out"
    with pytest.raises(bimanus.ScheduleError, match=key.replace(".", r"\.")):
        bimanus.run(bimanus.data.objects(), "rh8d", out, schedule=schedule, progress=False)
    assert not out.exists() or not any((out / "grasps").glob("**/*.parquet"))


def test_a_bad_schedule_file_raises_the_cli_message(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[approach]\nstep_m = -1.0\n")
    with pytest.raises(bimanus.ScheduleError) as raised:
        bimanus.run(bimanus.data.objects(), "rh8d", tmp_path / "out", schedule=path, progress=False)
    assert "approach.step_m" in str(raised.value) and str(path) in str(raised.value)
    assert issubclass(bimanus.ScheduleError, bimanus.BimanusError)
    p = cli("run", "--objects", bimanus.data.objects(), "--hands", bimanus.data.hands("rh8d"),
            "--schedule", path, "--out", tmp_path / "cli", "--quiet", check=False)
    assert p.returncode == 1, p.stderr
    assert str(raised.value) in p.stderr


def test_bad_input_raises_bimanus_error(tmp_path):
    with pytest.raises(bimanus.BimanusError, match="nowhere"):
        bimanus.run(tmp_path / "nowhere", "rh8d", tmp_path / "out", progress=False)
    with pytest.raises(ValueError, match="shard"):
        bimanus.run(bimanus.data.objects(), "rh8d", tmp_path / "out", shard="3", progress=False)


def test_a_bundled_hand_pair_by_name(tmp_path):
    objects = tmp_path / "objects"
    objects.mkdir()
    shutil.copy(bimanus.data.objects() / "box.obj", objects)
    schedule = {"sample_points": {"points_per_side": 6}, "shake_test": {"enabled": False}}
    ds = bimanus.run(objects, "pentad", tmp_path / "out", schedule=schedule, seed=SEED, jobs=JOBS, progress=False)
    hands = json.dumps(ds.manifest["hands"])
    assert "pentad" in hands, hands
    assert "rh8d" not in hands, hands
    grasps = ds.grasps().collect()
    assert grasps.height > 0
    profile = (bimanus.data.hands("pentad") / "profile.toml").read_text()
    assert ds.summary["objects_done"] == 1 and "pentad" in profile


def test_bundled_data_paths():
    d = bimanus.data
    assert sorted(p.name for p in d.objects().glob("*.obj")) == ["bowl.obj", "box.obj", "cylinder.obj"]
    for name in d.HANDS:
        assert (d.hands(name) / "profile.toml").is_file()
        assert len(list(d.hands(name).glob("*.urdf"))) == 2
    assert {"default", "fast", "paper"} <= set(d.schedules())
    assert d.schedule("fast").read_text() == (REPO / "schedules/fast.toml").read_text()
    with pytest.raises(ValueError, match="allegro"):
        d.hands("allegro")
    with pytest.raises(ValueError, match="nope"):
        d.schedule("nope")


def test_progress_bar_on_and_off(py_dataset, copy_of, capfd):
    out = copy_of(py_dataset)
    args = (bimanus.data.objects(), "rh8d", out)
    bimanus.run(*args, schedule=TINY, seed=SEED, jobs=JOBS, progress=False)
    assert "object" not in capfd.readouterr().err
    bimanus.run(*args, schedule=TINY, seed=SEED, jobs=JOBS, progress=True)
    err = capfd.readouterr().err
    assert "bimanus" in err and "object" in err, err


def test_run_releases_the_gil(tmp_path):
    """A Python thread keeps running while the job does."""
    done = threading.Event()
    result = {}

    def job():
        result["ds"] = bimanus.run(bimanus.data.objects(), "rh8d", tmp_path / "out", schedule=TINY,
                                   seed=SEED, jobs=1, progress=False)
        done.set()

    thread = threading.Thread(target=job)
    started = time.perf_counter()
    thread.start()
    spins = 0
    while not done.is_set():
        spins += 1
    thread.join()
    seconds = time.perf_counter() - started
    assert result["ds"].summary["objects_done"] == 3
    # A thread that held the GIL through the job would leave this loop a few hundred spins.
    assert spins > 10_000 * seconds, f"{spins} spins in {seconds:.1f} s"


INTERRUPTED = textwrap.dedent(
    """
    import signal, sys
    # A shell's background job starts with SIGINT ignored; a terminal's Ctrl-C does not.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    import bimanus
    bimanus.run(sys.argv[1], "rh8d", sys.argv[2], schedule=%r, seed=%d, jobs=1, progress=False)
    """
) % (TINY, SEED)


def test_sigint_stops_cleanly_and_a_second_run_resumes_to_the_same_bytes(tmp_path):
    objects = tmp_path / "objects"
    objects.mkdir()
    for i in range(3):
        for name in ("bowl", "box", "cylinder"):
            shutil.copy(bimanus.data.objects() / f"{name}.obj", objects / f"{name}_{i}.obj")
    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-c", INTERRUPTED, str(objects), str(out)],
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not any((out / "_complete").glob("*.json")):
        assert proc.poll() is None, f"the run ended before any object was complete: {proc.stderr.read()}"
        assert time.monotonic() < deadline, "no object complete after 120 s"
        time.sleep(0.05)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    took = time.monotonic() - sent
    assert took < 10, f"the run took {took:.1f} s to stop after SIGINT"
    assert proc.returncode != 0 and "KeyboardInterrupt" in err, (proc.returncode, err[-2000:])
    assert "writing the objects in progress whole" in err, err[-2000:]
    done = markers(out)
    assert 1 <= len(done) < 9, f"SIGINT came too late to interrupt anything: {done}"
    ds = bimanus.open(out)
    assert ds.verify() == {}
    assert not ds.manifest["finished"]
    leftovers = [p for p in out.rglob("*") if p.is_file() and ".staging" in p.parts]
    assert not leftovers, leftovers
    # No table file of an object without a marker.
    for p in out.glob("*/object=*/*.parquet"):
        assert f"{p.parent.name[len('object='):]}.json" in done, f"{p}: written, but its object is not complete"

    resumed = bimanus.run(objects, "rh8d", out, schedule=TINY, seed=SEED, jobs=1, progress=False)
    assert resumed.summary["objects_skipped"] == len(done)
    assert resumed.summary["objects_done"] == 9 - len(done)
    whole = bimanus.run(objects, "rh8d", tmp_path / "whole", schedule=TINY, seed=SEED, jobs=1, progress=False)
    assert markers(out) == markers(whole.path) and len(markers(out)) == 9
    a, b = parquet_bytes(out), parquet_bytes(whole.path)
    assert sorted(a) == sorted(b)
    assert [p for p in a if a[p] != b[p]] == []
    assert resumed.verify() == {}


def test_the_command_has_the_cli_flags_and_exit_codes(tmp_path):
    p = cli("--version")
    assert p.stdout.strip() == f"bimanus {bimanus.__version__}"
    script = Path(sys.executable).parent / "bimanus"
    env = {k: v for k, v in os.environ.items() if k != "BIMANUS_BIN"}
    runs = {
        "help": ([str(script), "run", "--help"], 0),
        "bad flag value": ([str(script), "run", "--objects", "x", "--hands", "y", "--out", "z", "--seed", "-1"], 1),
        "no such dataset": ([str(script), "stats", str(tmp_path / "none")], 1),
        "python -m": ([sys.executable, "-m", "bimanus", "--version"], 0),
    }
    for case, (argv, code) in runs.items():
        q = subprocess.run(argv, capture_output=True, text=True, env=env)
        assert q.returncode == code, (case, q.returncode, q.stderr)
    q = subprocess.run([str(script), "run", "--help"], capture_output=True, text=True)
    assert "--shard-count" in q.stdout and "--lease-timeout" in q.stdout
    rust = os.environ.get("BIMANUS_BIN")
    if rust:
        r = subprocess.run([rust, "run", "--help"], capture_output=True, text=True)
        assert r.stdout == q.stdout, "the Python command's `run --help` differs from the Rust binary's"
