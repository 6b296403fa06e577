"""Paths of the data bundled in the wheel: the three objects, the RH8D and pentad hand pairs,
and the schedules of the repository's ``schedules/``."""

from pathlib import Path
from typing import List

ROOT = Path(__file__).resolve().parent
HANDS = ("rh8d", "pentad")


def objects() -> Path:
    """The folder of the bundled objects (bowl, box, cylinder)."""
    return ROOT / "objects"


def hands(name: str = "rh8d") -> Path:
    """The folder of the bundled hand pair ``name`` (its URDFs and ``profile.toml``)."""
    if name not in HANDS:
        raise ValueError(f"hand pair `{name}` is not bundled; the bundled pairs are {', '.join(HANDS)}")
    return ROOT / "hands" / name


def schedules() -> List[str]:
    """The names of the bundled schedules (``default``, ``fast``, ``paper``, ...)."""
    return sorted(p.stem for p in (ROOT / "schedules").glob("*.toml"))


def schedule(name: str = "default") -> Path:
    """The bundled schedule file ``name`` (``"fast"`` gives ``schedules/fast.toml``)."""
    path = ROOT / "schedules" / f"{name}.toml"
    if not path.is_file():
        raise ValueError(f"schedule `{name}` is not bundled; the bundled schedules are {', '.join(schedules())}")
    return path
