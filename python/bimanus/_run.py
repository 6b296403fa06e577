"""``bimanus.run``: a job in-process, with a progress bar and clean Ctrl-C."""

import json
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Iterable, Optional, Tuple, Union

from . import _native, data
from .dataset import Dataset

PathLike = Union[str, Path]


def _objects(objects: Union[PathLike, Iterable[PathLike]]) -> list:
    if isinstance(objects, (str, Path)):
        return [str(objects)]
    return [str(o) for o in objects]


def _hands(hands: PathLike) -> str:
    if isinstance(hands, str) and hands in data.HANDS and not Path(hands).exists():
        return str(data.hands(hands))
    return str(hands)


def _shard(shard: Union[None, str, Tuple[int, int]]) -> Optional[Tuple[int, int]]:
    if shard is None or isinstance(shard, tuple):
        return shard
    index, sep, count = str(shard).partition("/")
    if not sep:
        raise ValueError(f'shard `{shard}`: expected (i, n) or "i/n", e.g. "0/4"')
    return int(index), int(count)


def _schedule(schedule: Union[None, PathLike, Mapping]) -> Tuple[Optional[str], Optional[str]]:
    """(schedule path, schedule TOML text) as the native run takes them."""
    if schedule is None:
        return None, None
    if isinstance(schedule, Mapping):
        _refuse_none(schedule, "")
        return None, _native.schedule_toml(json.dumps(schedule, default=str))
    return str(schedule), None


def _refuse_none(table: Mapping, prefix: str) -> None:
    """TOML has no null: a None value raises ScheduleError naming its key."""
    for key, value in table.items():
        name = f"{prefix}{key}"
        if value is None:
            raise _native.ScheduleError(f"<inline schedule>: `{name}` is None; leave the key out to keep its default")
        if isinstance(value, Mapping):
            _refuse_none(value, f"{name}.")
        elif isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                if item is None:
                    raise _native.ScheduleError(f"<inline schedule>: `{name}[{i}]` is None")
                if isinstance(item, Mapping):
                    _refuse_none(item, f"{name}[{i}].")


class _Bar:
    """A tqdm bar of objects finished, fed by the native run's progress calls (every 100 ms);
    it redraws only when a figure changed."""

    def __init__(self) -> None:
        from tqdm.auto import tqdm

        self._bar = tqdm(total=0, unit="object", desc="bimanus")
        self._last: Tuple[int, int, int, int] = (-1, -1, -1, -1)

    def __call__(self, finished: int, total: int, grasps: int, pairs: int) -> None:
        if (finished, total, grasps, pairs) == self._last:
            return
        self._last = (finished, total, grasps, pairs)
        if self._bar.total != total:
            self._bar.total = total
        self._bar.set_postfix(grasps=grasps, pairs=pairs, refresh=False)
        if finished != self._bar.n:
            self._bar.update(finished - self._bar.n)
        else:
            self._bar.refresh()

    def close(self) -> None:
        self._bar.close()


def run(
    objects: Union[PathLike, Iterable[PathLike]],
    hands: PathLike,
    out: PathLike,
    *,
    schedule: Union[None, PathLike, Mapping] = None,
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
    schedule_path, schedule_text = _schedule(schedule)
    bar = _Bar() if progress else None
    try:
        text = _native.run(
            _objects(objects),
            _hands(hands),
            str(out),
            schedule_path,
            schedule_text,
            None if profile is None else str(profile),
            seed,
            jobs,
            _shard(shard),
            bar,
        )
    finally:
        if bar is not None:
            bar.close()
    summary: Any = json.loads(text)
    problems = [f"object {i}: {e}" for i, e in summary["failures"]]
    problems += [f"object {i}: not done: its lease {h}" for i, h in summary["leased_elsewhere"]]
    if summary["not_normalised"]:
        problems.append(f"not normalised: {summary['not_normalised']}")
    if problems:
        warnings.warn("bimanus.run: " + "; ".join(problems), RuntimeWarning, stacklevel=2)
    dataset = Dataset(out)
    dataset.summary = summary
    return dataset
