"""The one place that reaches past rosbags' public API: flushing a bag's storage while it is open.

rosbags' ``Writer`` (0.11.9) has no public flush: its storage keeps an MCAP chunk in memory, or an
sqlite3 transaction uncommitted, until the bag is closed, so a killed writer would lose them. This
adapter knows the two storage classes of the pinned version (``ROSBAGS_VERSION``, as
requirements.txt pins it) and refuses anything else: another rosbags version, or a storage class
or attribute it does not know, raises `BagError` when the writer is made, not a silent no-op.
"""

from __future__ import annotations

from importlib.metadata import version
from typing import Any

from rosbags.rosbag2 import Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from suture_planner.apps.trials.bag_types import BagError

ROSBAGS_VERSION = "0.11.9"
# The storage attributes each known class must have (what `flush_storage` uses).
_NEEDED = {McapWriter: ("chunk", "close_chunk", "bio"), Sqlite3Writer: ("conn",)}


def check_flushable(writer: Writer) -> None:
    """Raise `BagError` unless `flush_storage` knows this rosbags version and writer's storage."""
    installed = version("rosbags")
    if installed != ROSBAGS_VERSION:
        raise BagError(f"rosbags {installed} is installed, the bag flush knows only "
                       f"{ROSBAGS_VERSION} (requirements.txt): update storage_flush.py")
    storage = _storage(writer)
    missing = [name for name in _NEEDED[type(storage)] if not hasattr(storage, name)]
    if missing:
        raise BagError(f"rosbags storage {type(storage).__name__} lacks {missing}")


def flush_storage(writer: Writer) -> None:
    """Hand what an open writer holds to the OS: MCAP closes the pending chunk, sqlite3 commits."""
    storage = _storage(writer)
    if isinstance(storage, McapWriter):
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
    else:
        storage.conn.commit()


def _storage(writer: Writer) -> Any:
    storage = getattr(writer, "storage", None)
    if type(storage) not in _NEEDED:
        raise BagError(f"cannot flush a rosbags storage of class {type(storage).__name__}: "
                       f"storage_flush.py knows {sorted(cls.__name__ for cls in _NEEDED)}")
    return storage
