"""bimanus: bimanual grasp datasets for multi-fingered robot hands.

The Rust library does the work; this package runs jobs in-process (:func:`run`), reads the
datasets they write (:func:`open`, :class:`Dataset`) and sets up hand pairs (:mod:`bimanus.hand`).
See docs/python.md.
"""

from . import data, hand
from ._native import VERSION as __version__
from ._native import BimanusError, ScheduleError
from ._run import run
from .dataset import Dataset, Pair, ShakeRun, open

__all__ = ["BimanusError", "Dataset", "Pair", "ScheduleError", "ShakeRun", "data", "hand", "open", "run", "__version__"]
