"""A dataset written by ``bimanus run`` (or :func:`bimanus.run`), read with polars; its
stats, verification, scenes and shake tests come from the Rust code behind the CLI."""

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np
import polars as pl

from . import _native

PathLike = Union[str, Path]
TABLES = ("objects", "grasps", "contacts", "pairs", "enclosed_points")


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
    """One pair with everything about it: its pairs row, both grasps and both hands' contacts."""

    pair_id: str
    object_id: str
    row: Dict[str, Any]
    right: Dict[str, Any]
    left: Dict[str, Any]
    right_contacts: Dict[str, np.ndarray]
    left_contacts: Dict[str, np.ndarray]

    @property
    def shake_passed(self) -> bool:
        """The shake test's verdict, as the pairs table records it."""
        return bool(self.row["shake_passed"])

    @property
    def score(self) -> float:
        """The combined score."""
        return float(self.row["score"])


@dataclass
class ShakeRun:
    """A pair's shake test run again (:meth:`Dataset.shake`)."""

    pair_id: str
    passed: bool
    aborted: bool
    headroom: float
    max_translation_m: float
    max_rotation_rad: float
    phases: List[Dict[str, Any]]
    recorded: Dict[str, Any]
    seconds: float
    trace: Optional[pl.DataFrame] = field(default=None, repr=False)

    @property
    def recorded_passed(self) -> Optional[bool]:
        """The verdict the run recorded, or None when the run did not shake the pair."""
        return bool(self.recorded["passed"]) if self.recorded["tested"] else None


class Dataset:
    """A bimanus dataset directory."""

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise _native.BimanusError(f"{self.path}: not a directory; expected a bimanus dataset directory")
        self.summary: Optional[Dict[str, Any]] = None

    def __repr__(self) -> str:
        return f"bimanus.Dataset({str(self.path)!r})"

    def _table(self, table: str) -> pl.LazyFrame:
        folder = self.path / table
        if not any(folder.glob("**/*.parquet")):
            raise _native.BimanusError(f"{folder}: no Parquet files; has a run completed an object here?")
        frame = pl.scan_parquet(str(folder / "**" / "*.parquet"), hive_partitioning=True)
        return frame.with_columns(pl.col("object").cast(pl.String))

    def objects(self) -> pl.LazyFrame:
        """The objects table."""
        return self._table("objects")

    def grasps(self) -> pl.LazyFrame:
        """The grasps table."""
        return self._table("grasps")

    def contacts(self) -> pl.LazyFrame:
        """The contacts table."""
        return self._table("contacts")

    def pairs(self) -> pl.LazyFrame:
        """The pairs table."""
        return self._table("pairs")

    def enclosed_points(self) -> pl.LazyFrame:
        """The enclosed_points table."""
        return self._table("enclosed_points")

    @property
    def manifest(self) -> Dict[str, Any]:
        """The run manifest: ``manifest.json``, else a shard's."""
        whole = self.path / "manifest.json"
        files = [whole] if whole.is_file() else sorted(self.path.glob("manifest*.json"))
        if not files:
            raise _native.BimanusError(f"{self.path}: no manifest*.json here: is this a bimanus dataset directory?")
        return json.loads(files[0].read_text())

    def stats(self) -> Dict[str, Any]:
        """The figures of ``bimanus stats --json``."""
        return json.loads(_native.stats_json(str(self.path)))

    def verify(self) -> Dict[str, str]:
        """The objects a resume would redo, by id, with what is wrong; empty when none is."""
        return dict(_native.damaged(str(self.path)))

    def pair(self, pair_id: str) -> Pair:
        """Pair ``pair_id`` with both grasps and both hands' contacts."""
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
        """Pair ``pair_id``'s scene as a ``trimesh.Scene``."""
        import trimesh

        return trimesh.load_scene(io.BytesIO(self.scene_glb(pair_id)), file_type="glb")

    def export(self, pair_id: str, path: PathLike, format: str = "glb", grip: Optional[str] = None) -> List[Path]:
        """``bimanus export``: writes the pair's scene; returns the files written."""
        return [Path(p) for p in _native.export(str(self.path), pair_id, str(path), format, grip)]

    def shake(
        self,
        pair_id: str,
        trace: bool = True,
        schedule: Optional[PathLike] = None,
        grip: Optional[str] = None,
    ) -> ShakeRun:
        """``bimanus shake``: the pair's shake test run again."""
        result = json.loads(
            _native.shake_json(str(self.path), pair_id, None if schedule is None else str(schedule), grip)
        )
        csv = result.pop("trace_csv")
        result.pop("bodies")
        frame = pl.read_csv(io.StringIO(csv)) if trace else None
        return ShakeRun(trace=frame, **result)


def open(path: PathLike) -> Dataset:
    """Opens the dataset at ``path``."""
    return Dataset(path)
