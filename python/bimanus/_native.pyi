"""The Rust extension behind the package. Its functions are internal: use :func:`bimanus.run`,
:func:`bimanus.open` and :mod:`bimanus.hand`."""

from typing import Any, Callable, List, Optional, Tuple

VERSION: str

class BimanusError(Exception):
    """An error from bimanus: bad input, a damaged dataset, a failed write; the message names
    the file and element."""

class ScheduleError(BimanusError):
    """A schedule that does not parse or has a value out of range; the message names the key."""

def cli_main(argv: List[str]) -> int:
    """The ``bimanus`` command line (program name first); returns the exit code."""

def schedule_toml(json: str) -> str:
    """A schedule given as JSON text turned into TOML text; raises ScheduleError."""

def run(
    objects: List[str],
    hands: str,
    out: str,
    schedule_path: Optional[str] = None,
    schedule_text: Optional[str] = None,
    profile: Optional[str] = None,
    seed: int = 0,
    jobs: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
    progress: Optional[Callable[[int, int, int, int], Any]] = None,
) -> str:
    """Runs a job; returns its summary as JSON text."""

def manifest_json(out: str) -> str:
    """The dataset's manifest as JSON text (manifest.json, else a shard's)."""

def stats_json(out: str) -> str:
    """``bimanus stats --json`` as JSON text."""

def damaged(out: str) -> List[Tuple[str, str]]:
    """The objects a resume would redo, with why."""

def pair_glb(out: str, pair_id: str) -> bytes:
    """A pair's scene as GLB bytes."""

def export(out: str, pair_id: str, path: str, format: str, grip: Optional[str] = None) -> List[str]:
    """``bimanus export``; returns the files written."""

def shake_json(out: str, pair_id: str, schedule: Optional[str] = None, grip: Optional[str] = None) -> str:
    """``bimanus shake`` as JSON text, with the trace as CSV text."""

def hand_init(
    hands: str,
    output: str,
    right: Optional[str] = None,
    left: Optional[str] = None,
    name: Optional[str] = None,
    force: bool = False,
    allow_same_urdf: bool = False,
) -> str:
    """``bimanus hand init``; returns the profile's path."""

def hand_check(hands: str, profile: Optional[str] = None) -> List[Tuple[str, Optional[str], str]]:
    """``bimanus hand check``: (severity, side, message) per finding."""

def hand_preview(hands: str, output: str, profile: Optional[str] = None) -> None:
    """``bimanus hand preview``."""
