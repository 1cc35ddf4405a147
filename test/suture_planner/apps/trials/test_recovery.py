"""Recovery of bags whose writer was killed: what was flushed reads back, with our reader and
independent ones (mcap's indexed reader on the repaired file, plain sqlite3)."""

from __future__ import annotations

import contextlib
import shutil
import sqlite3

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from sensor_msgs.msg import JointState
from suture_msgs.msg import TrialMarker

from suture_planner.apps.trials.bag import BagReader, BagWriter, Storage


def trial_marker(event: int, index: int) -> TrialMarker:
    return TrialMarker(event=event, trial_index=index)


def killed_bag(tmp_path, storage, cut_tail: bytes = b"") -> tuple:
    """A bag as a SIGKILLed writer leaves it (5 flushed markers, one not), and the copy that an
    independent reader gets first."""
    writer = BagWriter(tmp_path / "bag", storage=storage, flush_interval_s=3600)
    writer.open()
    for i in range(5):
        writer.write("/marker", trial_marker(0, i), 10 + i)
        writer.write("/other", JointState(name=[str(i)]), 10 + i)
    writer.flush()
    writer.write("/marker", trial_marker(0, 99), 20)  # not flushed: lost with the process
    killed = tmp_path / "killed"
    shutil.copytree(tmp_path / "bag", killed)
    writer.close()
    if cut_tail:  # a chunk the kill interrupted half-way
        with next(killed.glob("*.mcap")).open("ab") as stream:
            stream.write(cut_tail)
    return killed


CUT_CHUNK = b"\x06" + (500).to_bytes(8, "little") + b"\x00" * 40  # says 500 bytes, has 40


@pytest.mark.parametrize(("storage", "cut_tail"), [
    (Storage.MCAP, b""), (Storage.MCAP, CUT_CHUNK), (Storage.SQLITE3, b"")],
    ids=["mcap", "mcap_cut_mid_record", "sqlite3"])
def test_a_killed_bag_is_recovered_and_read_in_full(tmp_path, storage, cut_tail):
    killed = killed_bag(tmp_path, storage, cut_tail)
    with BagReader(killed) as reader:
        assert reader.recovery is not None and reader.recovery.message_count == 10
        assert [m.message.trial_index for m in reader.messages(["/marker"])] == list(range(5))
        assert reader.summary().counts == {"/marker": 5, "/other": 5}
        assert len(reader.batches(["/other"])["/other"]) == 5
    assert (killed / "metadata.yaml").exists()
    with BagReader(killed) as again:  # recovered once, then an ordinary bag
        assert again.recovery is None and again.summary().message_count == 10
    if storage is Storage.MCAP:  # an independent, indexed reader reads the repaired file
        with next(killed.glob("*.mcap")).open("rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            assert reader.get_summary().statistics.message_count == 10
            markers = [m.trial_index for _, channel, _, m in reader.iter_decoded_messages()
                       if channel.topic == "/marker"]
        assert markers == list(range(5))
    else:  # plain sqlite3 sees the rosbag2 schema
        (db3,) = killed.glob("*.db3")
        with contextlib.closing(sqlite3.connect(db3)) as db:
            assert db.execute("SELECT COUNT(*) FROM messages").fetchone() == (10,)
