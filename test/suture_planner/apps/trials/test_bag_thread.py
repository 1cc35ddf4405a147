"""ThreadBoundBagWriter: a sqlite3 bag written from several threads reads back whole."""

from __future__ import annotations

import threading

import pytest
from suture_msgs.msg import TrialMarker

from suture_planner.apps.trials.bag import BagError, BagReader, BagWriter, Storage
from suture_planner.apps.trials.bag_thread import ThreadBoundBagWriter


@pytest.mark.parametrize("storage", list(Storage))
def test_writes_from_several_threads_all_arrive(tmp_path, storage):
    writer = ThreadBoundBagWriter(lambda: BagWriter(tmp_path / "bag", storage=storage))
    writer.open()

    def write(thread: int) -> None:
        for i in range(200):
            writer.write(f"/thread_{thread}", TrialMarker(trial_index=i), 1000 * thread + i)

    threads = [threading.Thread(target=write, args=(k,)) for k in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert writer.counts == {f"/thread_{k}": 200 for k in range(3)}
    writer.close()
    writer.close()  # twice is harmless
    with BagReader(tmp_path / "bag") as reader:
        for k in range(3):
            indices = [m.message.trial_index for m in reader.messages([f"/thread_{k}"])]
            assert indices == list(range(200))


def test_a_message_changed_after_writing_is_written_as_it_was(tmp_path):
    writer = ThreadBoundBagWriter(lambda: BagWriter(tmp_path / "bag", storage=Storage.SQLITE3))
    writer.open()
    marker = TrialMarker(event=TrialMarker.EVENT_START)
    writer.write("/marker", marker, 1)
    marker.event = TrialMarker.EVENT_END  # as the runner does with its one marker
    writer.write("/marker", marker, 2)
    writer.close()
    with BagReader(tmp_path / "bag") as reader:
        assert [m.message.event for m in reader.messages()] == [
            TrialMarker.EVENT_START, TrialMarker.EVENT_END]


def test_a_failed_write_is_raised_by_the_next_call_that_waits(tmp_path):
    writer = ThreadBoundBagWriter(lambda: BagWriter(tmp_path / "bag"))
    writer.open()
    writer.write_raw("/never_added", b"\0\1\0\0", 1)
    with pytest.raises(BagError, match="/never_added"):
        writer.flush()
    writer.close()
