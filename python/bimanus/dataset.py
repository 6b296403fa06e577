"""A dataset written by ``bimanus run`` (or :func:`bimanus.run`), read with polars; its
stats, verification, scenes and shake tests come from the Rust code behind the CLI."""

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
import polars as pl

from . import _native

PathLike = Union[str, Path]
TABLES = ("objects", "grasps", "contacts", "pairs", "enclosed_points")

#: The pairs table's metric columns, as :attr:`Pair.metrics` gives them.
METRICS = (
    "shape_complementarity",
    "shape_complementarity_right",
    "shape_complementarity_left",
    "shape_complementarity_mean",
    "fc_residual",
    "fc_residual_sq",
    "ggt_min_eigenvalue",
    "force_closure_ok",
    "sigma_min",
    "inv_sigma_max",
    "torque_t",
    "torque_t_sign_free",
    "torque_minor_t",
    "torque_minor_t_sign_free",
    "q_force_closure",
    "q_dexterity",
    "q_torque",
    "score",
)


def _arrays(row: Dict[str, Any]) -> Dict[str, Any]:
    """A table row with its list values as numpy arrays."""
    return {k: np.asarray(v) if isinstance(v, list) else v for k, v in row.items()}


def _object_of(pair_id: str) -> str:
    object_id, sep, _ = pair_id.rpartition("/")
    if not sep:
        raise KeyError(f"pair `{pair_id}`: a pair id is `<object>/R<right>-L<left>`, e.g. `box/R0003-L0010`")
    return object_id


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
        return float(self.row["score"])

    @property
    def shake_passed(self) -> bool:
        """The shake test's verdict, as the pairs table records it."""
        return bool(self.row["shake_passed"])

    @property
    def metrics(self) -> Dict[str, Any]:
        """The pair's metrics (shape complementarity, force closure, dexterity, torque, the
        normalised qualities and the score), by column name."""
        return {k: self.row[k] for k in METRICS if k in self.row}

    @property
    def shake(self) -> Dict[str, Any]:
        """The recorded shake test: ``tested``, ``passed``, the largest slip and rotation, the
        headroom and the per-phase figures (the pairs table's ``shake_*`` columns)."""
        return {k[len("shake_") :]: v for k, v in self.row.items() if k.startswith("shake_")}

    def grasp(self, side: str) -> Dict[str, Any]:
        """The grasp of ``side`` (``"right"`` or ``"left"``)."""
        if side not in ("right", "left"):
            raise ValueError(f'side `{side}`: expected "right" or "left"')
        return self.right if side == "right" else self.left

    def joint_values(self, side: str) -> np.ndarray:
        """The hand's final joint values (rad), in the profile's joint order."""
        return self.grasp(side)["joint_values_rad"]

    def palm_pose(self, side: str) -> Tuple[np.ndarray, np.ndarray]:
        """The hand's final palm pose in the object frame: position (m) and quaternion
        ``x, y, z, w``."""
        g = self.grasp(side)
        return g["palm_position_m"], g["palm_orientation_xyzw"]

    def contacts(self, side: str) -> Dict[str, np.ndarray]:
        """The hand's contacts, column by column."""
        self.grasp(side)
        return self.right_contacts if side == "right" else self.left_contacts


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
    trace: Optional[pl.DataFrame] = field(default=None, repr=False)

    @property
    def recorded_passed(self) -> Optional[bool]:
        """The verdict the run recorded, or None when the run did not shake the pair."""
        return bool(self.recorded["passed"]) if self.recorded["tested"] else None


class Dataset:
    """A bimanus dataset directory: its tables as polars LazyFrames, its manifest and
    stats, and one pair's record, scene and shake test."""

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise _native.BimanusError(f"{self.path}: not a directory; expected a bimanus dataset directory")
        #: What :func:`bimanus.run` reported (None for a dataset opened with :func:`open`).
        self.summary: Optional[Dict[str, Any]] = None

    def __repr__(self) -> str:
        return f"bimanus.Dataset({str(self.path)!r})"

    def _table(self, table: str) -> pl.LazyFrame:
        folder = self.path / table
        if not any(folder.glob("**/*.parquet")):
            raise _native.BimanusError(f"{folder}: no Parquet files; has a run completed an object here?")
        # `object=0001/` would read as the integer 1 without the hive schema; a compacted
        # file's stored `object` column reads as Categorical.
        frame = pl.scan_parquet(
            str(folder / "**" / "*.parquet"), hive_partitioning=True, hive_schema={"object": pl.String}
        )
        # Only objects with a completion marker: the marker is written after an object's tables
        # and removed before they are redone, so a killed writer's files never read as data.
        complete = [m.stem for m in (self.path / "_complete").glob("*.json")]
        return frame.with_columns(pl.col("object").cast(pl.String)).filter(pl.col("object").is_in(complete))

    def objects(self) -> pl.LazyFrame:
        """The objects table: one row per object (docs/output.md)."""
        return self._table("objects")

    def grasps(self) -> pl.LazyFrame:
        """The grasps table: one row per refined single-hand grasp."""
        return self._table("grasps")

    def contacts(self) -> pl.LazyFrame:
        """The contacts table: one row per contact point of a grasp."""
        return self._table("contacts")

    def pairs(self) -> pl.LazyFrame:
        """The pairs table: one row per kept bimanual pair, with its metrics and shake test."""
        return self._table("pairs")

    def enclosed_points(self) -> pl.LazyFrame:
        """The enclosed_points table: the object points each grasp encloses."""
        return self._table("enclosed_points")

    @property
    def manifest(self) -> Dict[str, Any]:
        """The run manifest (``manifest.json``, else a shard's), as a dict: read and checked
        by the code the CLI's tools use, so a damaged manifest raises :class:`BimanusError`
        naming the file, and fields an older bimanus did not write get their defaults."""
        return json.loads(_native.manifest_json(str(self.path)))

    def stats(self) -> Dict[str, Any]:
        """The dataset's summary: the figures of ``bimanus stats --json``."""
        return json.loads(_native.stats_json(str(self.path)))

    def verify(self) -> Dict[str, str]:
        """Checks every completed object as a resume does (its marker, and each table file's
        size and SHA-256) and whether its input files changed; returns the objects a resume
        would redo, by id, with what is wrong. Empty when nothing is."""
        return dict(_native.damaged(str(self.path)))

    def pair(self, pair_id: str) -> Pair:
        """Pair ``pair_id`` (e.g. ``"box/R0003-L0010"``) with both grasps (joint values, palm
        poses), its metrics and shake test, and both hands' contacts as numpy arrays. Raises
        KeyError when the dataset has no such pair."""
        object_id = _object_of(pair_id)
        of_object = pl.col("object") == object_id
        rows = self.pairs().filter(of_object & (pl.col("pair_id") == pair_id)).collect()
        if rows.height == 0:
            raise KeyError(f"pair `{pair_id}` is not in {self.path}")
        row = rows.row(0, named=True)
        ids = [row["right_grasp_id"], row["left_grasp_id"]]
        grasps = self.grasps().filter(of_object & pl.col("grasp_id").is_in(ids)).collect()
        contacts = self.contacts().filter(of_object & pl.col("grasp_id").is_in(ids)).collect()
        by_id = {g["grasp_id"]: _arrays(g) for g in grasps.iter_rows(named=True)}

        def hand_contacts(grasp_id: str) -> Dict[str, np.ndarray]:
            rows = contacts.filter(pl.col("grasp_id") == grasp_id)
            return {c: np.asarray(rows[c].to_list()) for c in rows.columns}

        return Pair(
            pair_id=pair_id,
            object_id=object_id,
            row=_arrays(row),
            right=by_id[ids[0]],
            left=by_id[ids[1]],
            right_contacts=hand_contacts(ids[0]),
            left_contacts=hand_contacts(ids[1]),
        )

    def scene_glb(self, pair_id: str) -> bytes:
        """Pair ``pair_id``'s scene as the GLB bytes ``bimanus export`` writes."""
        return _native.pair_glb(str(self.path), pair_id)

    def scene(self, pair_id: str) -> Any:
        """Pair ``pair_id``'s scene as a ``trimesh.Scene``: the object, both hands' collision
        geometry at the final pose, the contacts, their normals and the torque arrow (the
        scene ``bimanus export`` writes)."""
        import trimesh

        return trimesh.load_scene(io.BytesIO(self.scene_glb(pair_id)), file_type="glb")

    def export(self, pair_id: str, path: PathLike, format: str = "glb", grip: Optional[str] = None) -> List[Path]:
        """``bimanus export``: writes pair ``pair_id``'s scene to ``path`` as ``"glb"``, or as
        ``"mjcf"`` (a MuJoCo scene of the shake test's grip, with its replay protocol
        ``<stem>.protocol.json`` beside it; ``grip`` ``"motor"`` or ``"kinematic"`` overrides the
        recorded one). Returns the files written."""
        return [Path(p) for p in _native.export(str(self.path), pair_id, str(path), format, grip)]

    def shake(
        self,
        pair_id: str,
        trace: bool = True,
        schedule: Optional[PathLike] = None,
        grip: Optional[str] = None,
    ) -> ShakeRun:
        """``bimanus shake``: pair ``pair_id``'s shake test run again in rapier, with the
        recorded ``[shake_test]`` (or ``schedule``'s, and ``grip`` ``"motor"`` or
        ``"kinematic"``). With ``trace``, the result's ``trace`` is a polars DataFrame of every
        simulated step (the columns of ``bimanus shake --trace``)."""
        result = json.loads(
            _native.shake_json(str(self.path), pair_id, None if schedule is None else str(schedule), grip)
        )
        csv = result.pop("trace_csv")
        frame = pl.read_csv(io.StringIO(csv)) if trace else None
        return ShakeRun(trace=frame, **result)


def open(path: PathLike) -> Dataset:
    """Opens the dataset at ``path``, written by :func:`bimanus.run` or the ``bimanus`` CLI
    (also a sharded or compacted one)."""
    return Dataset(path)
