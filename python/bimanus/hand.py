"""Setting up a hand pair, as ``bimanus hand init|check|preview`` do."""

from pathlib import Path
from typing import List, NamedTuple, Optional, Union

from . import _native

PathLike = Union[str, Path]


class Finding(NamedTuple):
    """One finding of :func:`check`."""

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
    """``bimanus hand init``: derives the pair's profile; returns its path."""
    return Path(
        _native.hand_init(str(hands), str(output), _opt(right), _opt(left), name, force, allow_same_urdf)
    )


def check(hands: PathLike, profile: Optional[PathLike] = None) -> List[Finding]:
    """``bimanus hand check``: the findings (errors, warnings, information)."""
    return [Finding(*f) for f in _native.hand_check(str(hands), _opt(profile))]


def preview(hands: PathLike, output: PathLike = "preview.glb", profile: Optional[PathLike] = None) -> Path:
    """``bimanus hand preview``: writes the preview scene; returns its path."""
    _native.hand_preview(str(hands), str(output), _opt(profile))
    return Path(output)
