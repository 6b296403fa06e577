"""Paths of the data bundled in the wheel: the three objects, the RH8D and pentad hand pairs,
and the schedules of the repository's ``schedules/``."""

from pathlib import Path
from typing import List, Tuple

#: The folder of the bundled data.
ROOT: Path
#: The bundled hand pairs' names.
HANDS: Tuple[str, ...]

def objects() -> Path:
    """The folder of the bundled objects (bowl, box, cylinder)."""

def hands(name: str = "rh8d") -> Path:
    """The folder of the bundled hand pair ``name`` (its URDFs and ``profile.toml``)."""

def schedules() -> List[str]:
    """The names of the bundled schedules (``default``, ``fast``, ``paper``, ...)."""

def schedule(name: str = "default") -> Path:
    """The bundled schedule file ``name`` (``"fast"`` gives ``schedules/fast.toml``)."""
