"""Setting up a hand pair, as ``bimanus hand init|check|preview`` do."""

from pathlib import Path
from typing import List, NamedTuple, Optional, Union

from . import _native

PathLike = Union[str, Path]


class Finding(NamedTuple):
    """One finding of :func:`check`: its severity (``"error"``, ``"warning"``, ``"info"``),
    the side it concerns (``"right"``, ``"left"``, or None for the pair) and what it says."""

    severity: str
    side: Optional[str]
    message: str

    def __str__(self) -> str:
        side = f" [{self.side}]" if self.side else ""
        return f"{self.severity}{side} {self.message}"


def _opt(path: Optional[PathLike]) -> Optional[str]:
    return None if path is None else str(path)


def init(
    hands: PathLike,
    output: PathLike = "profile.toml",
    *,
    right: Optional[PathLike] = None,
    left: Optional[PathLike] = None,
    name: Optional[str] = None,
    force: bool = False,
    allow_same_urdf: bool = False,
) -> Path:
    """``bimanus hand init``: derives a complete, commented profile of the hand pair in
    ``hands`` from its two URDFs by forward kinematics and writes it to ``output``; returns
    its path. ``right`` and ``left`` name the URDFs (default: the .urdf files whose names say
    right and left); ``name`` defaults to the directory's name. The output is never one of the
    URDFs, and an existing file is kept unless ``force``. ``allow_same_urdf`` accepts one URDF
    for both sides (a symmetric hand). Raises BimanusError on bad input."""
    return Path(_native.hand_init(str(hands), str(output), _opt(right), _opt(left), name, force, allow_same_urdf))


def check(hands: PathLike, profile: Optional[PathLike] = None) -> List[Finding]:
    """``bimanus hand check``: validates the profile (default ``<hands>/profile.toml``)
    against its URDFs and returns what forward kinematics finds, as findings of severity
    ``"error"``, ``"warning"`` or ``"info"`` (the CLI exits 2 when any is an error). A pair that
    cannot be loaded raises BimanusError."""
    return [Finding(*f) for f in _native.hand_check(str(hands), _opt(profile))]


def preview(hands: PathLike, output: PathLike = "preview.glb", profile: Optional[PathLike] = None) -> Path:
    """``bimanus hand preview``: writes a glTF binary scene of each C-shape configuration with
    the hands at its preshape, the palm frames and the contact links' surface points to
    ``output`` (never over one of the pair's files); returns its path."""
    _native.hand_preview(str(hands), str(output), _opt(profile))
    return Path(output)
