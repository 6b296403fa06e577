"""A dataset written by ``bimanus run`` (or :func:`bimanus.run`), read with polars; its
stats, verification, scenes and shake tests come from the Rust code behind the CLI."""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union
import numpy as np
import polars as pl

PathLike = Union[str, Path]
TABLES: Tuple[str, ...]
#: The pairs table's metric columns, as :attr:`Pair.metrics` gives them.
METRICS: Tuple[str, ...]

@dataclass
class Pair:
    """One bimanual pair with everything about it (:meth:`Dataset.pair`).

    ``row`` is the pair's row of the pairs table; ``right`` and ``left`` are the two grasps'
    rows of the grasps table; ``right_contacts`` and ``left_contacts`` hold each hand's rows of
    the contacts table, column by column. List columns are numpy arrays (a contact's
    ``position_m`` column is an ``(n, 3)`` array).
    """

    pair_id: str
    object_id: str
    row: Dict[str, Any]
    right: Dict[str, Any]
    left: Dict[str, Any]
    right_contacts: Dict[str, np.ndarray]
    left_contacts: Dict[str, np.ndarray]

    @property
    def score(self) -> float:
        """The combined score (the pairs table's ``score``)."""

    @property
    def shake_passed(self) -> bool:
        """The shake test's verdict, as the pairs table records it."""

    @property
    def metrics(self) -> Dict[str, Any]:
        """The pair's metrics (shape complementarity, force closure, dexterity, torque, the
        normalised qualities and the score), by column name."""

    @property
    def shake(self) -> Dict[str, Any]:
        """The recorded shake test: ``tested``, ``passed``, the largest slip and rotation, the
        headroom and the per-phase figures (the pairs table's ``shake_*`` columns)."""

    def grasp(self, side: str) -> Dict[str, Any]:
        """The grasp of ``side`` (``"right"`` or ``"left"``)."""

    def joint_values(self, side: str) -> np.ndarray:
        """The hand's final joint values (rad), in the profile's joint order."""

    def palm_pose(self, side: str) -> Tuple[np.ndarray, np.ndarray]:
        """The hand's final palm pose in the object frame: position (m) and quaternion
        ``x, y, z, w``."""

    def contacts(self, side: str) -> Dict[str, np.ndarray]:
        """The hand's contacts, column by column."""

@dataclass
class ShakeRun:
    """A pair's shake test run again (:meth:`Dataset.shake`): the new verdict and figures
    beside the recorded ones, and the per-step trace."""

    pair_id: str
    passed: bool
    aborted: bool
    headroom: float
    max_translation_m: float
    max_rotation_rad: float
    phases: List[Dict[str, Any]]
    recorded: Dict[str, Any]
    bodies: int
    seconds: float
    trace: Optional[pl.DataFrame] = ...

    @property
    def recorded_passed(self) -> Optional[bool]:
        """The verdict the run recorded, or None when the run did not shake the pair."""

class Dataset:
    """A bimanus dataset directory: its tables as polars LazyFrames, its manifest and
    stats, and one pair's record, scene and shake test."""

    path: Path
    #: What :func:`bimanus.run` reported (None for a dataset opened with :func:`open`).
    summary: Optional[Dict[str, Any]]

    def __init__(self, path: PathLike) -> None:
        """The dataset directory at ``path``; raises BimanusError when it is not a directory."""

    def __repr__(self) -> str: ...
    def objects(self) -> pl.LazyFrame:
        """The objects table: one row per object (docs/output.md)."""

    def grasps(self) -> pl.LazyFrame:
        """The grasps table: one row per refined single-hand grasp."""

    def contacts(self) -> pl.LazyFrame:
        """The contacts table: one row per contact point of a grasp."""

    def pairs(self) -> pl.LazyFrame:
        """The pairs table: one row per kept bimanual pair, with its metrics and shake test."""

    def enclosed_points(self) -> pl.LazyFrame:
        """The enclosed_points table: the object points each grasp encloses."""

    @property
    def manifest(self) -> Dict[str, Any]:
        """The run manifest (``manifest.json``, else a shard's), as a dict; a damaged one raises
        :class:`BimanusError` naming the file."""

    def stats(self) -> Dict[str, Any]:
        """The dataset's summary: the figures of ``bimanus stats --json``."""

    def verify(self) -> Dict[str, str]:
        """Checks every completed object as a resume does (its marker, and each table file's
        size and SHA-256) and whether its input files changed; returns the objects a resume
        would redo, by id, with what is wrong. Empty when nothing is."""

    def pair(self, pair_id: str) -> Pair:
        """Pair ``pair_id`` (e.g. ``"box/R0003-L0010"``) with both grasps (joint values, palm
        poses), its metrics and shake test, and both hands' contacts as numpy arrays. Raises
        KeyError when the dataset has no such pair."""

    def scene_glb(self, pair_id: str) -> bytes:
        """Pair ``pair_id``'s scene as the GLB bytes ``bimanus export`` writes."""

    def scene(self, pair_id: str) -> Any:
        """Pair ``pair_id``'s scene as a ``trimesh.Scene``: the object, both hands' collision
        geometry at the final pose, the contacts, their normals and the torque arrow (the
        scene ``bimanus export`` writes)."""

    def export(self, pair_id: str, path: PathLike, format: str = "glb", grip: Optional[str] = None) -> List[Path]:
        """``bimanus export``: writes pair ``pair_id``'s scene to ``path`` as ``"glb"``, or as
        ``"mjcf"`` (a MuJoCo scene of the shake test's grip, with its replay protocol
        ``<stem>.protocol.json`` beside it; ``grip`` ``"motor"`` or ``"kinematic"`` overrides the
        recorded one). Returns the files written."""

    def shake(
        self, pair_id: str, trace: bool = True, schedule: Optional[PathLike] = None, grip: Optional[str] = None
    ) -> ShakeRun:
        """``bimanus shake``: pair ``pair_id``'s shake test run again in rapier, with the
        recorded ``[shake_test]`` (or ``schedule``'s, and ``grip`` ``"motor"`` or
        ``"kinematic"``). With ``trace``, the result's ``trace`` is a polars DataFrame of every
        simulated step (the columns of ``bimanus shake --trace``)."""

def open(path: PathLike) -> Dataset:
    """Opens the dataset at ``path``, written by :func:`bimanus.run` or the ``bimanus`` CLI
    (also a sharded or compacted one)."""
