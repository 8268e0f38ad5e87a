"""The models folder watch that lists a newly trained bot in the open tabs (real files, no thread)."""

from __future__ import annotations

from playground.checkpoint_watch import CheckpointWatch


def test_a_new_file_is_reported_once_it_holds_still_and_a_removal_relists(tmp_path):
    calls = []
    watch = CheckpointWatch(calls.append, folders=[tmp_path])
    assert watch.check() is None and calls == []  # nothing changed
    net = tmp_path / "run.safetensors"
    net.write_bytes(b"half")
    assert watch.check() is None  # seen changing: it may still be being written
    net.write_bytes(b"half and the rest")
    assert watch.check() is None  # changed again since
    assert watch.check() == [net] and calls == [[net]]  # held still for a look: reported
    assert watch.check() is None
    (tmp_path / "notes.txt").write_text("not a checkpoint")
    assert watch.check() is None and watch.check() is None  # other files are not watched
    net.unlink()
    watch.check()
    assert watch.check() == [] and calls[-1] == []  # gone: the lists are redrawn without it
