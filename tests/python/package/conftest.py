"""Fixtures of the Python package's tests: one small dataset written in-process by
``bimanus.run`` and the same job written by the ``bimanus`` command, shared by every test.

They test the installed package (``run_tests.sh`` builds the wheel and installs it into a
fresh venv), never the source tree: ``import bimanus`` must not find ``python/bimanus``.
The CLI runs use ``$BIMANUS_BIN`` (the Rust binary) when set, else the venv's ``bimanus``.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import bimanus

REPO = Path(__file__).resolve().parents[3]
SEED = 7
# Small enough for a few seconds per run, with the shake test on so pairs have verdicts.
TINY = {
    "sample_points": {"points_per_side": 12},
    "close_fingers": {"pso": {"particles": 8, "iterations": 6}},
}
TINY_TOML = "[sample_points]\npoints_per_side = 12\n\n[close_fingers.pso]\nparticles = 8\niterations = 6\n"
JOBS = 2


def bimanus_cli() -> list:
    """The command that runs the CLI."""
    exe = os.environ.get("BIMANUS_BIN")
    if exe:
        return [exe]
    script = Path(sys.executable).parent / "bimanus"
    assert script.exists(), f"{script}: the wheel installed no `bimanus` command"
    return [str(script)]


def cli(*args, check=True, **kwargs) -> subprocess.CompletedProcess:
    """Runs ``bimanus ARGS``, capturing its output as text."""
    p = subprocess.run(bimanus_cli() + [str(a) for a in args], capture_output=True, text=True, **kwargs)
    if check and p.returncode != 0:
        raise AssertionError(f"bimanus {' '.join(map(str, args))}: exit {p.returncode}\n{p.stderr}")
    return p


def parquet_bytes(root: Path) -> dict:
    """Every Parquet file under ``root``, by relative path, as bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.parquet"))}


def markers(root: Path) -> list:
    return sorted(p.name for p in (root / "_complete").glob("*.json"))


@pytest.fixture(scope="session")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("package")


@pytest.fixture(scope="session")
def tiny_schedule(work) -> Path:
    path = work / "tiny.toml"
    path.write_text(TINY_TOML)
    return path


@pytest.fixture(scope="session")
def py_dataset(work) -> bimanus.Dataset:
    """The bundled objects and hands, written in-process (the schedule as a dict)."""
    return bimanus.run(
        bimanus.data.objects(), "rh8d", work / "py", schedule=TINY, seed=SEED, jobs=JOBS, progress=False
    )


@pytest.fixture(scope="session")
def cli_dataset(work, tiny_schedule) -> Path:
    """The same job, written by the CLI (the objects table records the objects' paths, so it
    reads the same files; the hands are the repository's copy)."""
    out = work / "cli"
    cli(
        "run", "--objects", bimanus.data.objects(), "--hands", REPO / "assets/hands/rh8d",
        "--schedule", tiny_schedule, "--seed", SEED, "--jobs", JOBS, "--out", out, "--quiet",
    )
    return out


@pytest.fixture(scope="session")
def stable_pair(py_dataset) -> str:
    """The best pair by score that passed the shake test."""
    import polars as pl

    best = py_dataset.pairs().filter(pl.col("shake_passed")).sort("score", descending=True).head(1).collect()
    assert best.height == 1, "the tiny run kept no stable pair"
    return best["pair_id"][0]


@pytest.fixture()
def copy_of(tmp_path):
    """Copies a dataset directory into this test's temp dir."""

    def copy(dataset) -> Path:
        src = Path(getattr(dataset, "path", dataset))
        dst = tmp_path / src.name
        shutil.copytree(src, dst)
        return dst

    return copy


def pytest_sessionstart(session):
    source = REPO / "python" / "bimanus"
    installed = Path(bimanus.__file__).resolve().parent
    assert installed != source, f"testing {installed}, the source tree, not an installed wheel"
