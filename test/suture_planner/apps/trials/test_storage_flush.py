"""storage_flush: the pinned adapter flushes both known storages and refuses anything else."""

import sqlite3

import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from suture_msgs.msg import TrialMarker

from suture_planner.apps.trials.bag_types import BagError
from suture_planner.apps.trials.bag_writer import BagWriter
from suture_planner.apps.trials.storage_flush import check_flushable, flush_storage
from suture_planner.apps.trials.types_qos import Storage


def test_a_writer_without_a_known_storage_is_refused(tmp_path):
    writer = Writer(tmp_path / "bag", version=Writer.VERSION_LATEST,
                    storage_plugin=StoragePlugin.MCAP)  # not opened: no storage yet
    with pytest.raises(BagError, match="cannot flush a rosbags storage of class NoneType"):
        check_flushable(writer)
    with pytest.raises(BagError, match="NoneType"):
        flush_storage(writer)


def test_sqlite3_flush_commits_the_rows(tmp_path):
    with BagWriter(tmp_path / "bag", storage=Storage.SQLITE3, flush_interval_s=3600) as writer:
        for index in range(5):
            writer.write("/marker", TrialMarker(trial_index=index), index)

        def rows() -> int:
            with sqlite3.connect(tmp_path / "bag" / "bag.db3") as other:
                return other.execute("SELECT COUNT(*) FROM messages").fetchone()[0]

        assert rows() == 0
        writer.flush()
        assert rows() == 5


def test_mcap_flush_writes_the_chunk(tmp_path):
    file = tmp_path / "bag" / "bag.mcap"
    with BagWriter(tmp_path / "bag", flush_interval_s=3600) as writer:
        writer.write("/marker", TrialMarker(note="x" * 1000), 1)
        before = file.stat().st_size
        writer.flush()
        assert file.stat().st_size > before + 1000
