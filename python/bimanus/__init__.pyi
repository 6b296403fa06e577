"""bimanus: bimanual grasp datasets for multi-fingered robot hands.

The Rust library does the work; this package runs jobs in-process (:func:`run`), reads the
datasets they write (:func:`open`, :class:`Dataset`) and sets up hand pairs (:mod:`bimanus.hand`).
"""

from pathlib import Path
from typing import Iterable, Mapping, Optional, Tuple, Union

from . import data as data
from . import hand as hand
from ._native import BimanusError as BimanusError
from ._native import ScheduleError as ScheduleError
from .dataset import Dataset as Dataset
from .dataset import Pair as Pair
from .dataset import ShakeRun as ShakeRun

__version__: str

PathLike = Union[str, Path]

def run(
    objects: Union[PathLike, Iterable[PathLike]],
    hands: PathLike,
    out: PathLike,
    *,
    schedule: Union[None, PathLike, Mapping[str, object]] = None,
    profile: Optional[PathLike] = None,
    seed: int = 0,
    jobs: Optional[int] = None,
    shard: Union[None, str, Tuple[int, int]] = None,
    progress: bool = True,
) -> Dataset:
    """Runs a job in this process, as ``bimanus run`` does, and returns the dataset at ``out``.

    ``objects``: a directory (its .obj/.stl/.ply/.urdf files), a .txt/.list file of paths, a
    file, or a list of them. ``hands``: the hand pair's directory, or the name of a bundled
    pair (``"rh8d"``, ``"pentad"``). ``schedule``: a schedule file, or a dict with the TOML's
    structure (``{"sample_points": {"points_per_side": 12}}``); keys not given keep their
    defaults, and a bad key or value raises :class:`ScheduleError` naming it. ``profile``
    defaults to ``<hands>/profile.toml``; ``jobs`` to all cores; ``shard`` is ``(i, n)`` or
    ``"i/n"``. ``progress`` shows a tqdm bar (terminal or Jupyter).

    The GIL is released while the job runs. Ctrl-C (KeyboardInterrupt) stops it: no further
    object is started, the objects in progress are written whole (a line on stderr says so; a
    second Ctrl-C stops the wait and leaves them to finish in the background, where the next
    ``run`` waits for them), and the
    interrupt is raised; a second ``run`` with the same arguments resumes. Objects that failed, and a
    dataset left unnormalised, give a RuntimeWarning (the CLI's exit 2); the figures are in
    the returned dataset's ``summary``. Bad input raises :class:`BimanusError`.
    """

def open(path: PathLike) -> Dataset:
    """Opens the dataset at ``path``, written by :func:`bimanus.run` or the ``bimanus`` CLI
    (also a sharded or compacted one)."""
