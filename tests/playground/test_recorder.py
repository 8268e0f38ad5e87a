"""The recorder end to end: real Minari datasets in tmp_path, real processes killed with SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import minari
import numpy as np
import pytest

from agents.specs import make_policy
from envs.arena import DECISION_INTERVAL, EVENT_KINDS
from envs.registry import arena_class
from playground.recorder import (
    Recorder,
    RecorderError,
    dart_perturb,
    dataset_id_for,
    default_root,
    load_dataset,
    outcome_reward,
    sanitize_player,
)

REPO = Path(__file__).resolve().parents[2]


def play_round(rec: Recorder, arena: str, seed: int, seat: int, *, time_limit=3.0, dart=0.0, teacher="heuristic:5", max_decisions=None):
    """One headless round recorded like the live loop does; returns what was sent."""
    a = arena_class(arena)(time_limit=time_limit)
    a.reset(seed)
    me, rival = make_policy(teacher, arena), make_policy("random", arena)
    me.reset(seed)
    rival.reset(seed + 1)
    rng = np.random.default_rng(seed)
    rec.begin_round(seed=seed, seat=seat, opponent=rival.spec)
    sent_obs, sent_controls, executed_all = [], [], []
    while not a.done and (max_decisions is None or len(sent_controls) < max_decisions):
        obs = a.observe(seat)
        clean = np.asarray(me.act(obs), np.float32)
        executed = dart_perturb(clean, dart, rng, a.controller)
        theirs = np.asarray(rival.act(a.observe(1 - seat)), np.float32)
        c0, c1 = (executed, theirs) if seat == 0 else (theirs, executed)
        events = []
        for _ in range(DECISION_INTERVAL):
            events += a.step(c0, c1)
            if a.done:
                break
        reward = outcome_reward(a, seat)
        rec.record(obs, clean, reward=reward, terminated=a.done, truncated=False,  # every end terminates
                   info={"events": events, "step": a.step_count, "executed": executed, "input_latency_ms": 12.5})
        sent_obs.append(obs)
        sent_controls.append(clean)
        executed_all.append(executed)
    return a, np.array(sent_obs), np.array(sent_controls), np.array(executed_all)


def test_two_rounds_load_with_minari_and_match_what_was_sent(tmp_path, monkeypatch, arena_name):
    rec = Recorder(tmp_path, arena_name, "Ada Lovelace", input_device="gamepad")
    sent = []
    for i in range(2):
        a, obs, controls, _ = play_round(rec, arena_name, seed=10 + i, seat=i % 2)
        saved = rec.end_round(a.observe(i % 2), winner=a.winner, end_cause=a.end_cause, score=a.score())
        assert saved.episode_id == i and saved.steps == len(controls)
        sent.append((obs, controls, a))
    assert rec.dataset_id == f"playground/{arena_name}/ada-lovelace-v0"

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    ds = minari.load_dataset(rec.dataset_id)
    assert ds.total_episodes == 2
    assert ds.total_steps == sum(len(c) for _, c, _ in sent)
    cls = arena_class(arena_name)
    meta = ds.storage.metadata["playground"]
    assert meta["feature_names"] == list(cls.features.names)
    assert meta["controls"] == list(cls.controller.names)
    for ep, (obs, controls, a), ep_meta in zip(ds.iterate_episodes(), sent, ds.storage.get_episode_metadata([0, 1])):
        n = len(controls)
        assert len(ep) == n
        np.testing.assert_array_equal(ep.actions, controls)
        np.testing.assert_array_equal(ep.observations[:-1], obs)
        assert ep.observations.shape == (n + 1, len(cls.features))
        assert ep.terminations[-1] or ep.truncations[-1]
        assert not (ep.terminations[:-1].any() or ep.truncations[:-1].any())
        for key, shape in {"events": (3, len(EVENT_KINDS)), "dart_noise": (cls.controller.size,), "takeover": (),
                           "assisted": (), "action_index": (), "frame_time": (), "input_latency_ms": (), "step": (), "cut": ()}.items():
            assert ep.infos[key].shape == (n + 1, *shape), key
        assert ep.infos["step"][-1] == a.step_count
        np.testing.assert_allclose(ep.infos["input_latency_ms"][1:], 12.5)
        # table rows are recognised; the index points at the recorded controls
        idx = ep.infos["action_index"][1:]
        on_table = idx >= 0
        np.testing.assert_allclose(cls.actions.table[idx[on_table]], controls[on_table], atol=0.05)
        assert ep_meta["arena"] == arena_name and ep_meta["player"] == "Ada Lovelace"
        assert ep_meta["input_device"] == "gamepad" and ep_meta["opponent"] == "random"
        assert ep_meta["outcome"] in ("win", "loss", "draw")
        assert ep_meta["arena_version"] == cls.version and "app_version" in ep_meta

    env = ds.recover_environment(opponent="random")
    obs, _ = env.reset(seed=0)
    assert obs.shape == ds.observation_space.shape
    env.step(env.action_space.sample())
    assert env.action_space == ds.action_space


def test_events_are_counted_by_who_caused_them(tmp_path):
    rec = Recorder(tmp_path, "tank", "ev")
    cls = arena_class("tank")
    obs = np.zeros(len(cls.features), np.float32)
    rec.begin_round(seed=0, seat=1, opponent="random")
    rec.record(obs, cls.actions.table[0], info={"events": [("shot", 1), ("shot", 1), ("hit", 0), ("timeout", -1)]})
    rec.end_round(obs, winner=None, end_cause="timeout")
    ep = load_dataset(rec.dataset_id, tmp_path)[0]
    ev = ep.infos["events"][1]
    k = EVENT_KINDS.index
    assert ev[0, k("shot")] == 2 and ev[1, k("hit")] == 1 and ev[2, k("timeout")] == 1
    assert ev.sum() == 4 and ep.infos["events"][0].sum() == 0


def test_dart_noise_is_executed_but_the_clean_action_is_recorded(tmp_path):
    rec = Recorder(tmp_path, "tank", "dart", dart_level=0.3)
    a, _, controls, executed = play_round(rec, "tank", seed=3, seat=0, dart=0.3)
    rec.end_round(a.observe(0), winner=a.winner, end_cause=a.end_cause)
    ds = load_dataset(rec.dataset_id, tmp_path)
    ep = ds[0]
    np.testing.assert_array_equal(ep.actions, controls)
    assert not np.allclose(executed, controls)
    np.testing.assert_allclose(ep.infos["dart_noise"][1:], executed - controls, atol=1e-6)
    assert next(iter(ds.storage.get_episode_metadata([0])))["dart_level"] == pytest.approx(0.3)


def test_dart_perturb_stays_in_range_and_is_seeded():
    c = arena_class("tank").controller
    clean = np.array([1.0, -1.0, 0.0, 1.0], np.float32)
    a = [dart_perturb(clean, 0.5, np.random.default_rng(1), c) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    many = np.array([dart_perturb(clean, 0.5, np.random.default_rng(i), c) for i in range(300)])
    assert (many >= c.low).all() and (many <= c.high).all()
    assert set(np.unique(many[:, 3])) <= {0.0, 1.0} and (many[:, 3] == 0).any()
    assert many[:, 2].std() == pytest.approx(0.5, rel=0.2)
    np.testing.assert_array_equal(dart_perturb(clean, 0.0, np.random.default_rng(0), c), clean)


def test_discard_last_tags_abort_and_empty_rounds(tmp_path):
    cls = arena_class("tank")
    rec = Recorder(tmp_path, "tank", "curator")
    obs = np.zeros(len(cls.features), np.float32)
    rec.begin_round(seed=1, seat=0, opponent="heuristic:2", tags=["warmup"])
    for i in range(90):  # 3 s of decisions
        rec.record(obs, cls.actions.table[i % 8], info={"step": 2 * (i + 1)})
    assert rec.discard_last(1.0) == 30
    assert rec.round_steps == 60
    rec.record(obs, cls.actions.table[0], info={"step": 2 * 91})
    rec.tag("comeback", "warmup")
    saved = rec.end_round(obs, winner=None, end_cause=None, tags=["late"])
    assert saved.steps == 61
    rec.begin_round(seed=2, seat=0, opponent="x")
    rec.record(obs, cls.actions.table[0])
    rec.abort_round()
    assert not rec.recording
    rec.begin_round(seed=3, seat=0, opponent="x")
    assert rec.end_round(obs, winner=None, end_cause=None) is None  # nothing recorded: nothing saved
    ds = load_dataset(rec.dataset_id, tmp_path)
    assert ds.total_episodes == 1
    ep = ds[0]
    assert ep.infos["cut"].sum() == 1 and ep.infos["cut"][61]
    assert ep.truncations[-1]  # cut short: the episode still ends
    np.testing.assert_array_equal(ep.infos["action_index"][1:61], np.arange(60) % 8)
    m = next(iter(ds.storage.get_episode_metadata([0])))
    assert json.loads(m["tags"]) == ["warmup", "comeback", "late"]
    assert m["outcome"] == "unfinished" and m["discarded_s"] == pytest.approx(1.0)
    with pytest.raises(RecorderError, match="begin_round"):
        rec.record(obs, cls.actions.table[0])


def test_off_table_controls_have_no_action_index(tmp_path):
    cls = arena_class("tank")
    rec = Recorder(tmp_path, "tank", "analog")
    obs = np.zeros(len(cls.features), np.float32)
    rec.begin_round(seed=0, seat=0, opponent="x")
    rec.record(obs, [0.5, 0.5, 0.0, 0.0])
    rec.record(obs, [0.0, 0.98, 0.0, 0.0])  # within tolerance of "up"
    rec.end_round(obs, winner=None, end_cause="timeout")
    idx = load_dataset(rec.dataset_id, tmp_path)[0].infos["action_index"]
    assert list(idx) == [-1, -1, cls.actions.names.index("up")]


def test_who_drove_each_decision_is_recorded_and_defaults_to_the_rounds_assist_mark(tmp_path):
    cls = arena_class("tank")
    rec = Recorder(tmp_path, "tank", "pat", durable=False)
    obs = np.zeros(len(cls.features), np.float32)
    rec.begin_round(seed=0, seat=0, opponent="x")
    for flag in (False, True, True):  # "bot drives me" switched on after one decision
        rec.record(obs, np.zeros(4), info={"assisted": flag})
    rec.end_round(obs, winner=None, end_cause="timeout")
    rec.begin_round(seed=1, seat=0, opponent="x", assist="heuristic:5")
    rec.record(obs, np.zeros(4))
    rec.record(obs, np.zeros(4), info={"assisted": False})
    rec.end_round(obs, winner=None, end_cause="timeout")
    eps = load_dataset(rec.dataset_id, tmp_path)
    assert [list(eps[i].infos["assisted"][1:]) for i in (0, 1)] == [[False, True, True], [True, False]]


def test_bad_input_is_rejected_with_the_reason(tmp_path):
    rec = Recorder(tmp_path, "tank", "x")
    rec.begin_round(seed=0, seat=0, opponent="x")
    with pytest.raises(ValueError, match="controls"):
        rec.record(np.zeros(25), [0.0, 0.0])
    with pytest.raises(ValueError, match="unknown info keys"):
        rec.record(np.zeros(25), np.zeros(4), info={"latency": 3})
    with pytest.raises(ValueError, match="seat"):
        rec.begin_round(seed=0, seat=2, opponent="x")


def test_names_and_default_root(monkeypatch, tmp_path):
    assert sanitize_player("  Ada Lovelace! ") == "ada-lovelace"
    assert sanitize_player("bot-v2") == "bot" and sanitize_player("???") == "anonymous"
    assert dataset_id_for("sumo", "Zoë") == "playground/sumo/zo-v0"
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert default_root() == tmp_path / "arena-playground" / "datasets"
    monkeypatch.delenv("XDG_DATA_HOME")
    assert default_root() == Path.home() / ".local" / "share" / "arena-playground" / "datasets"


def test_two_recorders_share_a_dataset_and_an_incompatible_one_gets_a_new_version(tmp_path):
    cls = arena_class("tank")
    obs = np.zeros(len(cls.features), np.float32)
    recs = [Recorder(tmp_path, "tank", "twin"), Recorder(tmp_path, "tank", "twin")]
    for i in range(4):
        r = recs[i % 2]
        r.begin_round(seed=i, seat=0, opponent="x")
        for _ in range(i + 1):
            r.record(obs, cls.actions.table[0])
        assert r.end_round(obs, winner=None, end_cause="timeout").episode_id == i
    ds = load_dataset("playground/tank/twin-v0", tmp_path)
    assert [len(e) for e in ds] == [1, 2, 3, 4]
    # an arena whose features changed must not append to the old dataset
    meta_file = tmp_path / "playground/tank/twin-v0/data/metadata.json"
    meta = json.loads(meta_file.read_text())
    meta["playground"]["feature_names"][0] = "renamed"
    meta_file.write_text(json.dumps(meta))
    assert Recorder(tmp_path, "tank", "twin").dataset_id == "playground/tank/twin-v1"


# --------------------------------------------------------------------------- crashes
CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from playground.recorder import Recorder
    from envs.registry import arena_class
    root, mode = sys.argv[1], sys.argv[2]
    cls = arena_class("tank")
    rec = Recorder(root, "tank", "crash", durable=False)
    obs = np.zeros(len(cls.features), np.float32)
    def round_(i, n):
        rec.begin_round(seed=i, seat=i % 2, opponent="random")
        for k in range(n):
            rec.record(obs + k / 1000, cls.actions.table[k % 8], info={"step": 2 * (k + 1)})
    if mode == "mid_round":
        for i in range(2):
            round_(i, 100 + i)
            rec.end_round(obs, winner=0, end_cause="kill")
            print("committed", i, flush=True)
        round_(2, 50)
        print("in round 3", flush=True)
        time.sleep(60)
    else:  # commit as fast as possible until killed
        i = 0
        while True:
            round_(i, 300 + i)
            rec.end_round(obs, winner=None, end_cause="timeout")
            print("committed", i, flush=True)
            i += 1
    """
)


def _spawn(tmp_path: Path, mode: str) -> subprocess.Popen:
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    return subprocess.Popen(
        [sys.executable, str(script), str(tmp_path / "root"), mode],
        stdout=subprocess.PIPE, text=True, cwd=REPO,
    )


def _assert_intact(root: Path, first_steps: int, at_least: int) -> int:
    ds = load_dataset("playground/tank/crash-v0", root)
    assert ds.total_episodes >= at_least
    for i, ep in enumerate(ds.iterate_episodes()):
        assert len(ep) == first_steps + i
        np.testing.assert_allclose(ep.observations[:-1, 0], np.arange(first_steps + i) / 1000, atol=1e-6)
    with h5py.File(root / "playground/tank/crash-v0/data/main_data.hdf5", "r") as f:
        assert len(f.keys()) in (ds.total_episodes, ds.total_episodes + 1)
    return ds.total_episodes


def test_sigkill_mid_round_loses_only_that_round(tmp_path):
    proc = _spawn(tmp_path, "mid_round")
    try:
        lines = [proc.stdout.readline().strip() for _ in range(3)]
        assert lines == ["committed 0", "committed 1", "in round 3"]
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    root = tmp_path / "root"
    assert _assert_intact(root, 100, 2) == 2
    # recording resumes into the same dataset afterwards
    rec = Recorder(root, "tank", "crash")
    assert rec.dataset_id == "playground/tank/crash-v0"
    obs = np.zeros(25, np.float32)
    rec.begin_round(seed=9, seat=0, opponent="random")
    rec.record(obs, np.zeros(4, np.float32))
    assert rec.end_round(obs, winner=None, end_cause="timeout").episode_id == 2


@pytest.mark.parametrize("delay", [0.0, 0.013, 0.029])
def test_sigkill_during_commits_never_corrupts(tmp_path, delay):
    """Killed at an arbitrary moment while committing back to back: every episode that
    loads is complete, and the next recorder appends cleanly."""
    proc = _spawn(tmp_path, "commit_loop")
    try:
        for _ in range(3):
            assert proc.stdout.readline().startswith("committed")
        time.sleep(delay)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    root = tmp_path / "root"
    n = _assert_intact(root, 300, 3)
    rec = Recorder(root, "tank", "crash")
    obs = np.zeros(25, np.float32)
    rec.begin_round(seed=0, seat=0, opponent="random")
    for k in range(5):
        rec.record(obs, np.zeros(4, np.float32))
    saved = rec.end_round(obs, winner=None, end_cause="timeout")
    assert saved.episode_id >= n
    assert load_dataset("playground/tank/crash-v0", root).total_episodes == saved.episode_id + 1
    leftovers = [p.name for p in (root / "playground/tank").rglob(".*") if not p.name.endswith(".lock")]
    assert leftovers == []  # whatever the killed commit left behind was cleaned up


DISK_CHILD = textwrap.dedent(
    """
    import resource, signal, sys
    import numpy as np
    from playground.recorder import Recorder, RecorderError
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # over the limit: write() fails with EFBIG
    rec = Recorder(sys.argv[1], "tank", "full")
    obs, c = np.zeros(25, np.float32), np.zeros(4, np.float32)
    def round_(n):
        rec.begin_round(seed=1, seat=0, opponent="random")
        for k in range(n):
            rec.record(obs, c, info={"step": 2 * k + 2})
    round_(200)
    rec.end_round(obs, winner=None, end_cause="timeout")
    round_(1800)
    limit = rec.h5_path.stat().st_size + 4096
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))
    try:
        rec.end_round(obs, winner=None, end_cause="timeout")
        print("saved?!")
    except RecorderError as exc:
        print("ERROR", exc)
    resource.setrlimit(resource.RLIMIT_FSIZE, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
    print("retry", rec.end_round(obs, winner=None, end_cause="timeout").episode_id)
    """
)


def test_full_disk_is_a_clear_error_naming_the_file_and_keeps_earlier_rounds(tmp_path):
    """A real failing write (file-size limit, EFBIG) in a child process: the error names
    the file, the dataset still loads with the earlier round, and the kept round can be
    saved once there is room again."""
    script = tmp_path / "disk.py"
    script.write_text(DISK_CHILD)
    root = tmp_path / "root"
    proc = subprocess.run([sys.executable, str(script), str(root)], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("ERROR could not save the round to ")
    assert str(root / "playground/tank/full-v0/data/main_data.hdf5") in lines[0]
    assert "disk full" in lines[0] and "earlier rounds are untouched" in lines[0]
    assert lines[1] == "retry 1"
    assert [len(e) for e in load_dataset("playground/tank/full-v0", root)] == [200, 1800]
    assert not list((root / "playground/tank/full-v0").glob(".staging*"))


def test_unwritable_root_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    rec = Recorder(blocker, "tank", "x")
    rec.begin_round(seed=0, seat=0, opponent="x")
    rec.record(np.zeros(25), np.zeros(4))
    with pytest.raises((RecorderError, OSError)) as exc:
        rec.end_round(np.zeros(25), winner=None, end_cause=None)
    assert str(blocker) in str(exc.value)
    assert rec.recording  # the round is kept for a retry


def test_an_uncounted_episode_left_by_a_kill_between_renames_is_adopted(tmp_path):
    """The state a kill between replacing main_data.hdf5 and metadata.json leaves behind:
    readers see the old count; the next commit adopts the complete extra episode."""
    cls = arena_class("tank")
    obs = np.zeros(len(cls.features), np.float32)
    rec = Recorder(tmp_path, "tank", "adopt")
    for n in (3, 4):
        rec.begin_round(seed=n, seat=0, opponent="x")
        for _ in range(n):
            rec.record(obs, cls.actions.table[1])
        rec.end_round(obs, winner=None, end_cause="timeout")
    meta_file = rec.h5_path.parent / "metadata.json"
    meta = json.loads(meta_file.read_text())
    meta["total_episodes"], meta["total_steps"] = 1, 3
    meta_file.write_text(json.dumps(meta))
    assert [len(e) for e in load_dataset(rec.dataset_id, tmp_path)] == [3]
    rec.begin_round(seed=5, seat=0, opponent="x")
    for _ in range(5):
        rec.record(obs, cls.actions.table[1])
    assert rec.end_round(obs, winner=None, end_cause="timeout").episode_id == 2
    ds = load_dataset(rec.dataset_id, tmp_path)
    assert [len(e) for e in ds] == [3, 4, 5] and ds.total_steps == 12


def test_layout_is_one_linked_file_per_episode(tmp_path):
    cls = arena_class("tank")
    obs = np.zeros(len(cls.features), np.float32)
    rec = Recorder(tmp_path, "tank", "layout")
    for n in (2, 3):
        rec.begin_round(seed=n, seat=0, opponent="x")
        for _ in range(n):
            rec.record(obs, cls.actions.table[1])
        rec.end_round(obs, winner=None, end_cause="timeout")
    data = rec.h5_path.parent
    first = (data / "episodes/episode_000000.hdf5").read_bytes()
    with h5py.File(rec.h5_path, "r") as f:
        assert {k: f.get(k, getlink=True).filename for k in f} == {
            "episode_0": "episodes/episode_000000.hdf5", "episode_1": "episodes/episode_000001.hdf5"}
    # what a commit killed midway leaves behind is removed by the next one
    (rec.path / ".staging-999").mkdir()
    (data / "episodes/.episode_000002.hdf5.tmp-999").write_bytes(b"half")
    rec.begin_round(seed=9, seat=0, opponent="x")
    rec.record(obs, cls.actions.table[1])
    rec.end_round(obs, winner=None, end_cause="timeout")
    assert not (rec.path / ".staging-999").exists()
    assert sorted(p.name for p in (data / "episodes").iterdir()) == [f"episode_00000{i}.hdf5" for i in range(3)]
    assert (data / "episodes/episode_000000.hdf5").read_bytes() == first  # finished rounds are never rewritten
    moved = tmp_path / "elsewhere"
    rec.path.rename(moved)  # links are relative: the folder can move
    from minari import MinariDataset

    assert [len(e) for e in MinariDataset(moved / "data")] == [2, 3, 1]


def test_retag_a_committed_round_and_summary(tmp_path):
    cls = arena_class("tank")
    obs = np.zeros(len(cls.features), np.float32)
    rec = Recorder(tmp_path, "tank", "tagger")
    assert rec.summary() is None
    for n in (2, 3):
        rec.begin_round(seed=n, seat=0, opponent="heuristic:1", tags=["raw"])
        for _ in range(n):
            rec.record(obs, cls.actions.table[1])
        rec.end_round(obs, winner=0, end_cause="kill")
    load_dataset(rec.dataset_id, tmp_path)[0]  # episodes read in this process before the rewrite
    rec.retag(1, ["keeper", "clean"])
    metas = list(load_dataset(rec.dataset_id, tmp_path).storage.get_episode_metadata([0, 1]))
    assert [json.loads(m["tags"]) for m in metas] == [["raw"], ["keeper", "clean"]]
    s = rec.summary()
    assert s.episodes == 2 and s.opponents["heuristic:1"]["win"] == 2
    with pytest.raises(RecorderError, match="no episode 7"):
        rec.retag(7, ["x"])


def test_a_fresh_process_recovers_the_environment_with_minari_alone(tmp_path):
    rec = Recorder(tmp_path, "tank", "fresh")
    a, _, _, _ = play_round(rec, "tank", seed=1, seat=0, max_decisions=20)
    rec.end_round(a.observe(0), winner=a.winner, end_cause=a.end_cause)
    code = (
        "import sys, minari\n"
        "ds = minari.load_dataset('playground/tank/fresh-v0')\n"
        "assert 'envs' not in sys.modules\n"
        "env = ds.recover_environment(opponent='heuristic:2')\n"
        "obs, _ = env.reset(seed=0)\n"
        "assert env.observation_space == ds.observation_space and env.action_space == ds.action_space\n"
        "print(env.spec.id, len(ds[0]))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=60,
                          env={**os.environ, "MINARI_DATASETS_PATH": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["playground/Tank-v0", "20"]


def test_a_broken_dataset_is_not_appended_to(tmp_path):
    cls = arena_class("tank")
    obs = np.zeros(len(cls.features), np.float32)
    rec = Recorder(tmp_path, "tank", "broken")
    rec.begin_round(seed=0, seat=0, opponent="x")
    rec.record(obs, cls.actions.table[0])
    rec.end_round(obs, winner=None, end_cause="timeout")
    meta_file = rec.h5_path.parent / "metadata.json"
    meta_file.write_text('{"total_episodes": 1, ')  # cut short
    with pytest.raises(RecorderError) as exc:
        Recorder(tmp_path, "tank", "broken")
    assert str(meta_file) in str(exc.value) and "playground demos repair" in str(exc.value)
    rec.begin_round(seed=1, seat=0, opponent="x")  # a recorder opened before the damage
    rec.record(obs, cls.actions.table[0])
    with pytest.raises(RecorderError, match="metadata.json: unreadable"):
        rec.end_round(obs, winner=None, end_cause="timeout")
    assert rec.recording


def test_no_space_left_is_named_and_the_round_can_be_saved_later(tmp_path, monkeypatch):
    """ENOSPC from the operating system's write (raised where our recorder writes bytes;
    minari and h5py themselves run for real)."""
    cls = arena_class("tank")
    obs = np.zeros(len(cls.features), np.float32)
    rec = Recorder(tmp_path, "tank", "nospace")
    for seed in (0, 1):
        rec.begin_round(seed=seed, seat=0, opponent="x")
        for _ in range(10 + seed):
            rec.record(obs, cls.actions.table[0])
        if seed == 1:
            real_write = Recorder._write

            def full(self, path, image):
                raise OSError(28, os.strerror(28))

            monkeypatch.setattr(Recorder, "_write", full)
            with pytest.raises(RecorderError) as exc:
                rec.end_round(obs, winner=None, end_cause="timeout")
            assert str(rec.h5_path) in str(exc.value) and "No space left on device (disk full?)" in str(exc.value)
            assert [len(e) for e in load_dataset(rec.dataset_id, tmp_path)] == [10]
            monkeypatch.setattr(Recorder, "_write", real_write)
        rec.end_round(obs, winner=None, end_cause="timeout")
    assert [len(e) for e in load_dataset(rec.dataset_id, tmp_path)] == [10, 11]


def test_commit_in_a_worker_thread_while_the_next_round_records(tmp_path):
    import threading

    cls = arena_class("tank")
    rec = Recorder(tmp_path, "tank", "threads")
    saved = []
    for i in range(4):
        rec.begin_round(seed=i, seat=0, opponent="x")
        for k in range(200 + i):
            rec.record(np.full(len(cls.features), i, np.float32), cls.actions.table[k % 8])
        worker = threading.Thread(target=lambda: saved.append(rec.end_round(np.zeros(25), winner=None, end_cause="timeout")))
        worker.start()
        if i < 3:
            rec.begin_round(seed=i + 1, seat=0, opponent="x")  # does not wait for the commit
            rec.abort_round()
        worker.join()
    assert sorted(s.episode_id for s in saved) == [0, 1, 2, 3]
    ds = load_dataset(rec.dataset_id, tmp_path)
    assert [len(e) for e in ds] == [200, 201, 202, 203]
    assert [e.observations[0, 0] for e in ds] == [0, 1, 2, 3]


def test_summary_while_this_process_commits_loses_nothing(tmp_path):
    """A UI thread reading the panel while the loop commits once left main_data.hdf5 with one link."""
    import threading

    from envs.tank import TankArena
    from playground.recorder import Recorder

    rec = Recorder(tmp_path, "tank", "race", durable=False)
    arena, stop, errors = TankArena(), threading.Event(), []

    def reader():
        while not stop.is_set():
            try:
                rec.summary()
            except Exception as exc:  # noqa: BLE001 - any failure is the finding
                errors.append(exc)

    t = threading.Thread(target=reader)
    t.start()
    try:
        for i in range(10):
            arena.reset(i)
            rec.begin_round(i, 0, "random")
            for _ in range(20):
                rec.record(arena.observe(0), np.zeros(4, np.float32))
                arena.step(np.zeros(4), np.zeros(4))
            rec.end_round(arena.observe(0), winner=None, end_cause="timeout", score=arena.score())
    finally:
        stop.set()
        t.join(timeout=30)
    assert errors == []
    assert rec.summary().episodes == 10


def test_a_dataset_whose_index_is_unreadable_is_not_appended_to_and_the_message_keeps_its_rounds(tmp_path):
    arena = arena_class("tank")()
    arena.reset(1)
    rec = Recorder(tmp_path, "tank", "ada", durable=False)
    rec.begin_round(seed=1, seat=0, opponent="random")
    rec.record(arena.observe(0), np.zeros(4, np.float32), terminated=True)
    rec.end_round(arena.observe(0), winner=None, end_cause="timeout", score=(3.0, 3.0))
    meta = tmp_path / rec.dataset_id / "data" / "metadata.json"
    meta.write_text(meta.read_text()[:40])  # cut short: a crash while it was rewritten
    with pytest.raises(RecorderError) as err:
        fresh = Recorder(tmp_path, "tank", "ada", durable=False)
        fresh.begin_round(seed=2, seat=0, opponent="random")
    text = str(err.value)
    assert "Its rounds are still on disk" in text and "move that dataset's folder away" in text
    assert "demos repair" in text and "demos delete" not in text  # keeping them is what is offered
    assert (tmp_path / rec.dataset_id / "data").is_dir()  # nothing was removed

    # the repair it names writes the index anew from the round, and recording goes on into the same dataset
    from playground.dataset_repair import repair

    r = repair(tmp_path / rec.dataset_id)
    assert r.rebuilt_metadata and r.kept == 1 and any(name == "metadata.json" for name, _ in r.moved)
    fresh = Recorder(tmp_path, "tank", "ada", durable=False)
    assert fresh.dataset_id == rec.dataset_id
    fresh.begin_round(seed=2, seat=0, opponent="random")
    fresh.record(arena.observe(0), np.zeros(4, np.float32), terminated=True)
    fresh.end_round(arena.observe(0), winner=None, end_cause="timeout", score=(3.0, 3.0))
    assert fresh.summary().episodes == 2
