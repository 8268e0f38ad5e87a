"""Replays: recorded rounds re-simulate row for row from their replay logs; bad logs fail
clearly; "play from here" continues a live session from the replayed state."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np
import pytest

from envs.arena import DECISION_INTERVAL, PHYSICS_DT
from envs.registry import arena_class
from playground.demos import DatasetError, generate
from playground.opponent_menu import OpponentMenu
from playground.pilot import TAKEOVER_KEY, KeyMap, PilotInput
from playground.recorder import Recorder, load_dataset
from playground.replay import (
    LOG_SUFFIX,
    Replayer,
    ReplayError,
    check,
    encode_log,
    list_rounds,
    log_path_for,
    open_round,
    read_log,
)
from playground.session import Session
from test_session import _wait_saved, run_until as _run  # the same headless-session helpers


def _all_checks(dataset_id, root, n):
    reports = [check(open_round(dataset_id, i, root)) for i in range(n)]
    for r in reports:
        assert r.ok, r.problems
        assert r.rows >= 2 and r.first_mismatch is None
    return reports


@pytest.mark.parametrize("arena,dart", [("tank", 0.3), ("sumo", 0.0), ("soccer", 0.1), ("shooter", 0.0),
                                        ("tank-stationary", 0.3), ("soccer-sudden-death", 0.0)])
def test_generated_rounds_resimulate_row_for_row_both_seats(tmp_path, arena, dart):
    g = generate(arena, "heuristic:5", "heuristic:3", 0.12, root=tmp_path, dart=dart, time_limit=4.0, progress=False)
    assert g.rounds >= 2  # the teacher's seat alternates: seat 0 and seat 1 are both checked
    reports = _all_checks(g.dataset_id, tmp_path, g.rounds)
    seats = {open_round(g.dataset_id, i, tmp_path).log.seat for i in range(g.rounds)}
    assert seats == {0, 1}
    assert all(r.winner == r.recorded_winner for r in reports)


def _session(arena, root, **kw):
    pilot = PilotInput(KeyMap(arena, arena_class(arena).controller))
    kw.setdefault("opponent", "heuristic:3")
    s = Session(arena, pilot=pilot, seed=3, best_of=1, countdown=0.05, result_seconds=0.05,
                recorder_factory=lambda a, p: Recorder(root, a, p, durable=False), **kw)
    return s, pilot


def test_live_round_with_keys_between_decisions_and_a_discard_cut_replays(tmp_path):
    """Pilot keys are read every physics tick, so a key pressed on an odd tick changes the
    executed controls mid-decision: the log must hold them, or the re-simulation diverges."""
    s, pilot = _session("tank", tmp_path, round_seconds=4.0)
    s.set_recording(True)
    s.rematch()
    _run(s, lambda: s.phase == "playing" and s.arena.step_count == 31)
    assert s.arena.step_count % DECISION_INTERVAL == 1
    pilot.key("KeyW", True)
    _run(s, lambda: s.arena.step_count == 77)
    pilot.key("KeyA", True)
    pilot.key("Space", True)
    _run(s, lambda: s.arena.step_count == 140)
    s.discard_last(1.0)  # cut: those decisions leave the training data, not the replay
    _run(s, lambda: s.arena.step_count == 161)
    pilot.key("KeyW", False)
    _run(s, lambda: s.phase == "match_over")
    _wait_saved(s, 1)
    did = s.rec.recorder.dataset_id
    rnd = open_round(did, 0, tmp_path)
    assert rnd.meta["discarded_s"] >= 0.9
    ep = next(iter(load_dataset(did, tmp_path).iterate_episodes()))
    assert np.asarray(ep.infos["cut"]).any()
    assert rnd.log.steps == s.arena.step_count  # every physics step, the cut ones too
    assert len(rnd.observations) < rnd.log.steps // DECISION_INTERVAL  # the cut rows are gone
    r = check(rnd)
    assert r.ok, r.problems
    # the log really holds the mid-decision change: step 31 (0-based 31) has W, step 30 not
    move_y = arena_class("tank").controller.names.index("move_y")
    assert rnd.log.controls[30, 0, move_y] == 0.0 and rnd.log.controls[31, 0, move_y] == 1.0


def test_takeover_round_replays(tmp_path):
    s, pilot = _session("sumo", tmp_path, round_seconds=3.0)
    assert s.set_assist("heuristic:2") is None
    s.set_recording(True)
    s.rematch()
    _run(s, lambda: s.phase == "playing" and s.arena.step_count == 45)
    pilot.key(TAKEOVER_KEY, True)
    pilot.key("KeyD", True)
    _run(s, lambda: s.arena.step_count == 97)
    pilot.key(TAKEOVER_KEY, False)
    _run(s, lambda: s.phase == "match_over")
    _wait_saved(s, 1)
    rnd = open_round(s.rec.recorder.dataset_id, 0, tmp_path)
    assert int(rnd.meta["takeover_steps"]) > 0
    r = check(rnd)
    assert r.ok, r.problems


def _generated(tmp_path, arena="tank", minutes=0.1):
    g = generate(arena, "heuristic:5", "random", minutes, root=tmp_path, time_limit=3.0, progress=False)
    return g, tmp_path / g.dataset_id / "data"


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_round_without_a_log_says_it_predates_replays_and_nothing_else_changes(tmp_path):
    g, data = _generated(tmp_path)
    log = log_path_for(data, 1)
    assert log.name == "episode_000001" + LOG_SUFFIX and log.exists()
    log.unlink()
    before = _digest(data)
    with pytest.raises(ReplayError) as e:
        open_round(g.dataset_id, 1, tmp_path)
    assert str(log) in str(e.value) and "before replays existed" in str(e.value)
    assert _digest(data) == before
    assert check(open_round(g.dataset_id, 0, tmp_path)).ok  # the others still replay
    assert [r["replayable"] for r in list_rounds(g.dataset_id, tmp_path)][:2] == [True, False]
    assert load_dataset(g.dataset_id, tmp_path).total_episodes == g.rounds  # Minari is unaffected


@pytest.mark.parametrize("damage", ["truncate", "garbage", "wrong_shape", "nan"])
def test_a_corrupt_log_fails_naming_the_file_and_touches_nothing(tmp_path, damage):
    g, data = _generated(tmp_path)
    log = log_path_for(data, 0)
    raw = log.read_bytes()
    if damage == "truncate":
        log.write_bytes(raw[: len(raw) // 2])
    elif damage == "garbage":
        log.write_bytes(b"not a zip at all" * 10)
    else:
        good = read_log(log)
        bad = good.controls[:, :, :2] if damage == "wrong_shape" else np.where(good.controls == 0, np.nan, good.controls).astype(np.float32)
        log.write_bytes(encode_log(type(good)(**{**good.__dict__, "controls": bad})))
    before = _digest(data)
    with pytest.raises(ReplayError) as e:
        open_round(g.dataset_id, 0, tmp_path)
    assert str(e.value).startswith(str(log))
    assert _digest(data) == before
    assert check(open_round(g.dataset_id, 1, tmp_path)).ok


def test_a_round_from_an_older_arena_version_replays_only_when_the_physics_is_the_same(tmp_path):
    g, data = _generated(tmp_path, "sumo")
    log = log_path_for(data, 0)
    good = read_log(log)
    cls = arena_class("sumo")
    assert 2 in cls.replays_from and 2 != cls.version  # sumo v3 changed the action table only
    log.write_bytes(encode_log(type(good)(**{**good.__dict__, "arena_version": 2})))
    assert check(open_round(g.dataset_id, 0, tmp_path)).ok
    log.write_bytes(encode_log(type(good)(**{**good.__dict__, "arena_version": cls.version + 1})))
    with pytest.raises(ReplayError, match="the physics may differ"):
        open_round(g.dataset_id, 0, tmp_path)


def test_unknown_episode_and_dataset_are_clear_errors(tmp_path):
    g, _ = _generated(tmp_path)
    with pytest.raises(DatasetError, match=f"no episode 99; it holds episodes 0..{g.rounds - 1}"):
        open_round(g.dataset_id, 99, tmp_path)
    with pytest.raises(DatasetError, match="no such dataset"):
        open_round("playground/tank/nobody-v0", 0, tmp_path)


def test_a_log_left_by_a_killed_commit_is_replaced_or_removed(tmp_path):
    """A kill between the log's rename and the episode's leaves a log of an unlinked episode;
    the next commit of that number must not leave it beside a different round."""
    g, data = _generated(tmp_path, minutes=0.05)
    n = g.rounds
    stale = data / "episodes" / f"episode_{n:06d}{LOG_SUFFIX}"
    stale.write_bytes(b"left by a killed commit")
    rec = Recorder(tmp_path, "tank", g.dataset_id.split("/")[-1].rsplit("-v", 1)[0], durable=False)
    assert rec.dataset_id == g.dataset_id
    a = arena_class("tank")(time_limit=1.0)
    a.reset(5)
    rec.begin_round(seed=5, seat=0, opponent="random")  # a caller that logs nothing
    while not a.done:
        rec.record(a.observe(0), a.controller.neutral(), info={"step": a.step_count + 2})
        a.step(a.controller.neutral(), a.controller.neutral())
        a.step(a.controller.neutral(), a.controller.neutral())
    rec.end_round(a.observe(0), winner=a.winner, end_cause=a.end_cause, score=a.score())
    assert not stale.exists()
    with pytest.raises(ReplayError, match="before replays existed"):
        open_round(g.dataset_id, n, tmp_path)


def test_frames_and_arena_at_agree_and_seeking_is_a_resimulation(tmp_path):
    g, _ = _generated(tmp_path, arena="shooter")
    rnd = open_round(g.dataset_id, 0, tmp_path)
    rep = Replayer(rnd.log)
    frames = rep.frames()
    assert len(frames) == rnd.log.steps + 1
    assert frames[-1]["done"] and frames[0]["time"] == 0.0
    assert frames[-1]["time"] == pytest.approx(rnd.log.steps * PHYSICS_DT)
    for k in (0, 1, rnd.log.steps // 2, rnd.log.steps):
        a = rep.arena_at(k)
        assert a.step_count == k
        assert _same(a.render_state(), frames[k]["render"])
    with pytest.raises(ValueError):
        rep.arena_at(rnd.log.steps + 1)


def _same(a, b) -> bool:
    from playground.app import _same as same

    return same(a, b)


def test_play_from_here_continues_live_from_the_replayed_state_and_is_not_tallied(tmp_path):
    from playground.store import Store

    g, _ = _generated(tmp_path)
    rnd = open_round(g.dataset_id, 0, tmp_path)  # seat 0
    assert rnd.log.seat == 0
    k = rnd.log.steps // 2
    arena = Replayer(rnd.log).arena_at(k)
    want = arena.render_state()
    store = Store(tmp_path / "t.sqlite3")
    try:
        s, pilot = _session("tank", tmp_path / "rec", round_seconds=5.0, opponent="random")
        s.store = store
        s.set_recording(True)
        assert s.branch(arena, "heuristic:4", origin=rnd.label) is None
        s.tick()
        snap = s.snapshot()
        assert snap["branched"] == rnd.label and snap["phase"] == "countdown" and snap["step"] == k
        assert snap["seats"][1]["name"] == "heuristic:4"
        assert _same(s.render_state(), want), "the branch starts at the replayed frame"
        pilot.key("KeyW", True)
        _run(s, lambda: s.phase == "playing" and s.arena.step_count > k + 10)
        assert not _same(s.render_state(), want)
        _run(s, lambda: s.phase == "match_over")
        assert s.arena.done and len(s.round_results) == 1
        assert store.games() == [] and s.rounds_recorded == 0  # not tallied
        assert s.rec.wait(10) and s.episodes_saved == 0  # not recorded either
        s.rematch()
        s.tick()
        assert s.snapshot()["branched"] is None and s.arena.step_count == 0  # ordinary rounds again
        assert s.arena.time_limit == 5.0
        assert s.branch(arena_class("sumo")(), "random") is not None  # another arena: refused
        assert s.branch(arena, "heuristic:9") is not None  # a bad bot: refused, said why
    finally:
        store.close()


# --------------------------------------------------------------------------- playground demos replay
def _cli(capsys, *argv):
    from playground.cli import main

    code = main(["demos", "replay", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_check_reports_match_mismatch_and_bad_input(tmp_path, capsys):
    import json

    g, data = _generated(tmp_path)
    root = str(tmp_path)
    code, out, _ = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "all")
    assert code == 0 and out.count("matches the recording") == g.rounds and f"{g.rounds} of {g.rounds} rounds match" in out
    code, out, _ = _cli(capsys, g.dataset_id, "--root", root, "--check", "--json")  # default: the newest
    d = json.loads(out)
    assert code == 0 and d["ok"] and [r["label"] for r in d["rounds"]] == [f"{g.dataset_id} episode {g.rounds - 1}"]
    # a well-formed log whose controls were changed: the re-simulation differs, exit 1
    log = log_path_for(data, 0)
    good = read_log(log)
    bent = good.controls.copy()
    bent[10:, 0, 1] = -bent[10:, 0, 1]
    log.write_bytes(encode_log(type(good)(**{**good.__dict__, "controls": bent})))
    code, out, _ = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "0")
    assert code == 1 and "DIFFERS" in out and "observation row" in out
    log.unlink()
    code, _, err = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "0")
    assert code == 2 and str(log) in err and "before replays existed" in err
    code, _, err = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "99")
    assert code == 2 and f"0..{g.rounds - 1}" in err
    code, _, err = _cli(capsys, "playground/tank/nobody-v0", "--root", root, "--check")
    assert code == 2 and "no such dataset" in err
    code, _, err = _cli(capsys, g.dataset_id, "--root", root, "--episode", "all")
    assert code == 2 and "--check only" in err
    code, _, err = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "x")
    assert code == 2 and "episode number" in err


def test_cli_check_all_reports_rounds_without_a_log_and_checks_the_rest(tmp_path, capsys):
    import json

    g, data = _generated(tmp_path)
    assert g.rounds >= 3
    log_path_for(data, 0).unlink()  # as if recorded before replays existed
    root = str(tmp_path)
    code, out, _ = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "all")
    assert code == 0, out
    assert "episode 0: no replay log" in out and out.count("matches the recording") == g.rounds - 1
    assert "the player (seat 1) " in out and "the player (seat 0) " in out  # seats alternate; results from their side
    assert f"{g.rounds - 1} of {g.rounds - 1} rounds match; 1 without a replay log not checked" in out
    code, out, _ = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "all", "--json")
    d = json.loads(out)
    assert code == 0 and d["ok"] and [r["status"] for r in d["rounds"]] == ["no replay log"] + ["match"] * (g.rounds - 1)
    # a broken log among them is a failure (exit 1), still with the others checked
    log_path_for(data, 1).write_bytes(b"garbage")
    code, out, _ = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "all")
    assert code == 1 and "episode 1: broken log" in out and out.count("matches the recording") == g.rounds - 2
    code, out, _ = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "1")  # alone: the same exit 1
    assert code == 1 and "episode 1: broken log" in out
    code, _, err = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "0")  # no log: nothing checked
    assert code == 2 and err.count("moved or deleted") == 1 and "no replay log: " not in err
    # nothing checkable at all: exit 2
    for i in range(2, g.rounds):
        log_path_for(data, i).unlink()
    log_path_for(data, 1).unlink()
    code, _, err = _cli(capsys, g.dataset_id, "--root", root, "--check", "--episode", "all")
    assert code == 2 and "has a replay log" in err


def test_cli_json_needs_check_and_errors_are_json_too(tmp_path, capsys):
    import json

    g, _ = _generated(tmp_path, minutes=0.05)
    code, _, err = _cli(capsys, g.dataset_id, "--root", str(tmp_path), "--json")
    assert code == 2 and "--json works with --check only" in err
    code, out, err = _cli(capsys, "playground/tank/nobody-v0", "--root", str(tmp_path), "--check", "--json")
    d = json.loads(out)
    assert code == 2 and d["ok"] is False and "no such dataset" in d["error"] and "no such dataset" in err
    code, out, _ = _cli(capsys, g.dataset_id, "--root", str(tmp_path), "--check", "--json", "--episode", "99")
    assert code == 2 and "0.." in json.loads(out)["error"]


def test_cli_help_documents_the_exit_codes(capsys):
    from playground.cli import main

    with pytest.raises(SystemExit):
        main(["demos", "replay", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "Exit codes with --check: 0" in text and "1 a round differs" in text and "2 nothing could be checked" in text


@pytest.mark.parametrize("with_root", [False, True])
def test_cli_replay_serves_the_ui_at_that_round(tmp_path, with_root):
    import json
    import os
    import signal
    import socket
    import subprocess
    import sys
    import urllib.request

    g, data = _generated(tmp_path)
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    repo = Path(__file__).resolve().parents[2]
    p = subprocess.Popen(
        # a relative dataset folder and no --root (the default root does not hold it): the
        # tabs must open it by its path, not by id under the root
        # (or by its id under --root, which the serve it starts checks as its demos root)
        [sys.executable, "-m", "playground", "demos", "replay", g.dataset_id, "--episode", "1",
         "--port", str(port), "--db", str(tmp_path / "t.sqlite3"), "--test-hooks"]
        + (["--root", str(tmp_path)] if with_root else []),
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(repo), "XDG_DATA_HOME": str(tmp_path / "xdg")},
    )
    try:
        lines, hooks = [], None
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and hooks is None:
            line = p.stdout.readline()
            if not line:
                break
            lines.append(line)
            if line.startswith("test hooks: "):
                hooks = line.split(": ", 1)[1].strip().rsplit("/", 1)[0]
        assert hooks, f"no test hooks line; stdout {lines}, stderr {p.stderr.read() if p.poll() is not None else ''}"
        text = "".join(lines)
        assert f"replay of {g.dataset_id} episode 1" in text and f"http://127.0.0.1:{port}/" in text
        with urllib.request.urlopen(hooks + "/state", timeout=5) as r:
            assert json.loads(r.read())["initial_replay"] == [str(data.resolve()), 1]
    finally:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


def test_play_from_here_in_seat_1_seats_me_there_and_rematch_gives_seat_0_back(tmp_path):
    g, _ = _generated(tmp_path)
    rnd = open_round(g.dataset_id, 1, tmp_path)  # generate alternates: episode 1 is seat 1
    assert rnd.log.seat == 1
    k = rnd.log.steps // 3
    s, pilot = _session("tank", tmp_path / "rec", round_seconds=5.0, opponent="random")
    assert s.branch(Replayer(rnd.log).arena_at(k), "heuristic:1", seat=1) is None
    s.tick()
    snap = s.snapshot()
    assert snap["branch_seat"] == 1 and [x["kind"] for x in snap["seats"]] == ["bot", "pilot"]
    assert not snap["spectating"] and snap["step"] == k
    pilot.key("KeyW", True)  # my keys drive seat 1 (egocentric: forward for seat 1 is -y in the world)
    _run(s, lambda: s.phase == "playing")
    y0 = s.arena.render_state()["tanks"][1]["y"]
    _run(s, lambda: s.arena.step_count >= k + 20 or s.arena.done)
    assert s.arena.render_state()["tanks"][1]["y"] != y0
    s.rematch()
    s.tick()
    snap = s.snapshot()
    assert snap["branch_seat"] is None and [x["kind"] for x in snap["seats"]] == ["pilot", "bot"]
    assert snap["seats"][1]["name"] == "random" and s.arena.step_count <= 1  # the match's own opponent again


# --------------------------------------------------------------------------- reads racing commits
def _record_round(rec: Recorder, seed: int, seconds: float = 0.3) -> None:
    a = arena_class("tank")(time_limit=seconds)
    a.reset(seed)
    rec.begin_round(seed=seed, seat=0, opponent="random", time_limit=seconds)
    while not a.done:
        c = a.controller.neutral()
        obs = a.observe(0)
        for _ in range(DECISION_INTERVAL):
            rec.log_step(c, c)
            a.step(c, c)
            if a.done:
                break
        rec.record(obs, c, info={"step": a.step_count})
    rec.end_round(a.observe(0), winner=a.winner, end_cause=a.end_cause, score=a.score())


def test_replay_reads_racing_commits_in_one_process_lose_no_episode(tmp_path):
    """The server's Replay folder lists and opens rounds while a tab's commit thread rebuilds
    main_data.hdf5: HDF5 shares one open file per path in a process, so unlocked reads once
    left the dataset with only the newest link ("holds 1 episodes but metadata.json counts 5")."""
    import threading

    from playground.demos import summary
    from playground.replay import scan_datasets

    rec = Recorder(tmp_path, "tank", "race", durable=False)
    _record_round(rec, 0)
    did = rec.dataset_id
    stop, reads, errors = threading.Event(), [0], []

    def reader():
        while not stop.is_set():
            try:
                assert list_rounds(did, tmp_path)
                open_round(did, 0, tmp_path)
                assert [s.dataset_id for s in scan_datasets(tmp_path) if s.ok] == [did]
                reads[0] += 1
            except Exception as exc:  # noqa: BLE001 (reported below)
                errors.append(repr(exc))

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    try:
        for seed in range(1, 13):
            _record_round(rec, seed)
            time.sleep(0.005)
    finally:
        stop.set()
        t.join(30)
    assert reads[0] > 0 and errors == []
    assert summary(did, tmp_path).episodes == 13
    assert [r["episode"] for r in list_rounds(did, tmp_path)] == list(range(13))
    assert all(r["replayable"] for r in list_rounds(did, tmp_path))
    assert load_dataset(did, tmp_path).total_episodes == 13
    for i in (0, 6, 12):
        assert check(open_round(did, i, tmp_path)).ok


def test_a_commit_while_a_reader_holds_main_data_open_keeps_every_link(tmp_path):
    """The commit builds the new main_data.hdf5 as a fresh in-memory file (never a core-driver
    open of the live one, which HDF5 would share with this reader and write through)."""
    import h5py

    from playground.demos import summary

    rec = Recorder(tmp_path, "tank", "held", durable=False)
    for seed in range(3):
        _record_round(rec, seed)
    h5 = rec.h5_path
    with h5py.File(h5, "r") as f:
        assert len(f.keys()) == 3
        _record_round(rec, 3)
        rec.retag(1, ["kept"])
    assert summary(rec.dataset_id, tmp_path).episodes == 4
    with h5py.File(h5, "r") as f:
        assert list(f.keys()) == [f"episode_{i}" for i in range(4)]
        assert f["episode_1"].attrs["tags"] == '["kept"]'
    assert load_dataset(rec.dataset_id, tmp_path).total_episodes == 4


# --------------------------------------------------------------------------- edge-of-round cuts, bad fields
def test_a_discard_cut_in_the_last_decision_still_replays(tmp_path):
    s, _pilot = _session("tank", tmp_path, round_seconds=2.0, opponent="random")
    s.set_recording(True)
    s.rematch()
    _run(s, lambda: s.phase == "playing" and s.arena.step_count == s.arena.max_steps - 1)
    s.discard_last(0.5)  # the discard key in the round's last physics step (an odd one)
    _run(s, lambda: s.phase == "match_over")
    _wait_saved(s, 1)
    rnd = open_round(s.rec.recorder.dataset_id, 0, tmp_path)
    assert rnd.obs_steps[-1] == rnd.log.steps == s.arena.max_steps
    r = check(rnd)
    assert r.ok, r.problems


@pytest.mark.parametrize("field,bad", [("seed", np.array([1, 2])), ("time_limit", np.array("sixty")),
                                       ("format", np.array([], np.int64)), ("arena", np.array(3)),
                                       ("seat", np.array(0.5))])
def test_a_log_field_of_the_wrong_shape_or_kind_is_a_clear_error(tmp_path, field, bad):
    g, data = _generated(tmp_path, minutes=0.05)
    log = log_path_for(data, 0)
    with np.load(log) as z:
        fields = {k: z[k] for k in z.files}
    fields[field] = bad
    np.savez(log, **fields)
    with pytest.raises(ReplayError) as e:
        open_round(g.dataset_id, 0, tmp_path)
    assert str(e.value).startswith(str(log)) and repr(field) in str(e.value)


def test_a_log_holding_pickled_objects_is_refused_without_numpys_advice_to_load_it_unsafely(tmp_path):
    g, data = _generated(tmp_path, minutes=0.05)
    log = log_path_for(data, 0)
    with np.load(log) as z:
        fields = {k: z[k] for k in z.files}
    fields["controls"] = np.array([{"x": 1}], dtype=object)
    np.savez(log, **fields)
    with pytest.raises(ReplayError, match="holds pickled objects, which are never loaded") as e:
        open_round(g.dataset_id, 0, tmp_path)
    assert "unsafely" not in str(e.value)


def test_an_episode_without_infos_step_is_a_clear_error(tmp_path):
    import h5py

    g, data = _generated(tmp_path, minutes=0.05)
    with h5py.File(data / "episodes" / "episode_000000.hdf5", "a") as f:
        del f["infos"]["step"]
    with pytest.raises(ReplayError, match="no infos/step") as e:
        open_round(g.dataset_id, 0, tmp_path)
    assert "episode_000000.hdf5" in str(e.value)


# --------------------------------------------------------------------------- the Replay folder (headless tab)
class _Hud:
    content = ""


class _SlowScene:
    """Records when each replay frame finished landing; slow, to widen any race with Back."""

    def __init__(self):
        self.landed: list[float] = []

    def update(self, _state) -> None:
        time.sleep(0.02)
        self.landed.append(time.monotonic())

    def set_view(self, *_a, **_k) -> None:
        pass


class _Tab:
    """The parts of ``TabUI`` the Replay folder uses, around a real viser GUI and a real Session."""

    def __init__(self, gui, session, root):
        import threading
        import types

        from playground.replay_ui import ReplayPanel

        self.client = types.SimpleNamespace(gui=gui, client_id=id(self))
        self.app = types.SimpleNamespace(demos_root=root)
        self.session, self.player, self.host, self.closed = session, "guest", None, False
        self.scene, self.hud, self.top_until, self.view = None, _Hud(), 0.0, "top"
        self._scene_lock = threading.Lock()
        self._last_state, self._last_hud = None, ""
        self.opp_box = types.SimpleNamespace(options=["random", "heuristic:3"], value="random")
        self.opponents = OpponentMenu()
        self.opponents.relist(("random", "heuristic:3"))
        self.notes: list[tuple] = []
        self.replay = ReplayPanel(self)

    def notify(self, *a) -> None:
        self.notes.append(a)

    def bot_label(self, spec: str) -> str:  # as TabUI's: the Opponent list's name, else the short one
        from playground.opponents import short_name

        return self.opponents.label(spec) or short_name(spec)

    def change_arena(self, name: str) -> None:
        self.session.set_arena(name)

    def _ensure_scene(self, _arena) -> None:
        pass

    def aim_camera(self, *_a) -> None:
        pass


@pytest.fixture
def tab(gui, tmp_path):
    s, _pilot = _session("tank", tmp_path / "own", opponent="random")
    t = _Tab(gui, s, tmp_path / "empty-root")
    s.tick()
    yield t
    t.closed = True
    t.replay.close()


def test_demos_replay_of_a_folder_outside_the_root_opens_in_the_tab(tab, tmp_path):
    g, data = _generated(tmp_path / "elsewhere", minutes=0.05)
    tab.replay.open_initial(str(data.resolve()), 1)  # what `demos replay <folder>` hands the tabs
    st = tab.replay.debug_state()
    assert st["showing"] and st["episode"] == 1 and st["dataset"] == g.dataset_id, tab.notes


def test_play_from_here_offers_the_recorded_opponent_first(tab, tmp_path):
    _g, data = _generated(tmp_path / "r", minutes=0.05)  # heuristic:5 vs random
    tab.replay.branch_box.value = "heuristic:3"  # the live match's opponent, the box's start
    assert tab.replay.open(str(data), 0)
    assert tab.replay.branch_box.value == "random"


def test_back_and_play_from_here_are_refused_in_a_friends_match(tab, tmp_path):
    g, data = _generated(tmp_path / "r", minutes=0.05)
    s = tab.session
    assert tab.replay.open(str(data), 0)
    s.tick()
    assert s.paused
    tab.replay.hide()  # TabUI.join does this, then pauses my match and seats me in the friend's
    tab.host = object()
    assert not tab.replay.debug_state()["showing"]
    tab.replay.back()
    tab.replay.play_from_here("heuristic:3")
    s.tick()
    assert s.paused and not s.branched, "my own match stays paused and unbranched while I am away"
    assert [n[0] for n in tab.notes[-2:]] == ["In a friend's match"] * 2
    tab.host = None  # TabUI.leave: back in my own match, which resumes
    s.set_paused(False)
    s.tick()
    assert tab.replay.open(str(data), 0)
    tab.replay.back()  # refused nothing now: my match resumes
    s.tick()
    assert not s.paused


def test_back_restores_the_pause_state_the_replay_found(tab, tmp_path):
    _g, data = _generated(tmp_path / "r", minutes=0.05)
    s = tab.session
    s.set_paused(True)
    s.tick()
    assert tab.replay.open(str(data), 0) and tab.replay.open(str(data), 1)  # a second round: still "paused before"
    tab.replay.back()
    s.tick()
    assert s.paused, "a match I had paused stays paused after Back"


def test_no_replay_frame_lands_after_back_returns(tab, tmp_path):
    _g, data = _generated(tmp_path / "r", minutes=0.05)
    scene = _SlowScene()
    tab.scene = scene
    for _ in range(6):
        assert tab.replay.open(str(data), 0)
        tab.replay.set_playing(True)
        deadline = time.monotonic() + 5
        while len(scene.landed) < 2 and time.monotonic() < deadline:
            time.sleep(0.005)
        scene.landed.clear()
        time.sleep(0.03)
        tab.replay.back()
        done = time.monotonic()
        time.sleep(0.08)
        assert all(t <= done for t in scene.landed), "a replay frame landed after Back (after the live redraw)"


class _GateScene:
    """Holds the playback thread inside its next draw until told to go on."""

    def __init__(self):
        import threading

        self.hold, self.entered, self.go = False, threading.Event(), threading.Event()

    def update(self, _state) -> None:
        if self.hold:
            self.hold = False
            self.entered.set()
            self.go.wait(5)

    def set_view(self, *_a, **_k) -> None:
        pass


def test_a_time_typed_after_pause_is_not_overwritten_by_a_draw_begun_before_it(tab, tmp_path):
    _g, data = _generated(tmp_path / "r", minutes=0.05)
    scene = _GateScene()
    tab.scene = scene
    assert tab.replay.open(str(data), 0)
    tab.replay.seek(0.5)
    tab.replay.set_playing(True)
    time.sleep(0.1)
    scene.hold = True
    assert scene.entered.wait(5)  # a frame is being drawn while playing: the slider not yet moved
    tab.replay.set_playing(False)  # Pause
    tab.replay.slider._impl.value = 0.75  # viser stores the typed time first...
    scene.go.set()  # ...the draw begun before the pause finishes...
    time.sleep(0.1)
    tab.replay.seek(float(tab.replay.slider.value))  # ...then the slider's callback reads it
    deadline = time.monotonic() + 5
    while tab.replay.debug_state()["drawn"] != 45 and time.monotonic() < deadline:
        time.sleep(0.01)
    st = tab.replay.debug_state()
    assert (st["frame"], st["drawn"], st["playing"]) == (45, 45, False), st


def test_a_typed_time_is_the_nearest_frame(tab, tmp_path):
    _g, data = _generated(tmp_path / "r", minutes=0.05)
    assert tab.replay.open(str(data), 0)
    tab.replay.seek(2.05)  # 2.05 * 60 is 122.99999999999999 in floating point
    assert tab.replay.debug_state()["frame"] == 123


def test_concurrent_opens_start_one_playback_thread(tab, tmp_path):
    import threading

    _g, data = _generated(tmp_path / "r", minutes=0.05)
    opens = [threading.Thread(target=tab.replay.open, args=(str(data), i % 2)) for i in range(4)]
    for t in opens:
        t.start()
    for t in opens:
        t.join(30)
    name = f"replay-{tab.client.client_id}"
    assert sum(t.name == name and t.is_alive() for t in threading.enumerate()) == 1


# --------------------------------------------------------------------------- Session.branch: checked when applied; restored after
class _Events:
    def __init__(self):
        self.seen: list[tuple[str, dict]] = []

    def on_event(self, _s, kind, data) -> None:
        self.seen.append((kind, data))

    def on_frame(self, *_a) -> None:
        pass

    def kinds(self) -> list[str]:
        return [k for k, _ in self.seen]


def test_a_branch_queued_behind_an_arena_change_or_a_friends_join_is_dropped_with_an_error(tmp_path):
    g, _ = _generated(tmp_path)
    arena = Replayer(open_round(g.dataset_id, 0, tmp_path).log).arena_at(50)
    s, _pilot = _session("tank", tmp_path / "rec", opponent="random")
    ev = _Events()
    s.viewers.append(ev)
    s.tick()
    s.set_arena("sumo")  # the Arena dropdown, in the same tick as Play from here
    assert s.branch(arena, "heuristic:1") is None  # still a tank match when asked
    s.tick()
    assert s.arena_name == "sumo" and type(s.arena).__name__ == "SumoArena" and not s.branched
    assert any(k == "error" and "cannot play from here" in d["message"] for k, d in ev.seen)
    s2, _ = _session("tank", tmp_path / "rec2", opponent="random")
    s2.tick()
    s2.seat_remote_pilot(PilotInput(KeyMap("tank", arena_class("tank").controller)), "bob")
    assert s2.branch(Replayer(open_round(g.dataset_id, 0, tmp_path).log).arena_at(50), "heuristic:1") is None
    s2.tick()
    assert [(x.kind, x.name) for x in s2.seats][1] == ("pilot", "bob") and not s2.branched


def test_a_refused_branch_is_said_once(tmp_path):
    s, _ = _session("tank", tmp_path, opponent="random")
    ev = _Events()
    s.viewers.append(ev)
    assert s.branch(arena_class("sumo")(), "random") is not None  # the caller shows this message
    s.tick()
    assert "error" not in ev.kinds()


def test_rematch_after_a_branch_restores_opponent_takeover_driver_and_queued_switch(tmp_path):
    g, _ = _generated(tmp_path)
    s, _pilot = _session("tank", tmp_path / "rec", opponent="random")
    ev = _Events()
    s.viewers.append(ev)
    assert s.set_assist("heuristic:2") is None
    for _ in range(2000):  # into round 1: a pick before anything is played would take the seat at once
        if s.phase == "playing":
            break
        s.tick()
    assert s.set_opponent("heuristic:3") is None  # queued for the next round
    s.tick()
    assert s.pending_opponent is not None
    assert s.branch(Replayer(open_round(g.dataset_id, 0, tmp_path).log).arena_at(100), "heuristic:1") is None
    s.tick()
    assert s.branched and s.opponent == "heuristic:1" and not s.seats[0].assisted and s.pending_opponent is None
    ev.seen.clear()
    s.rematch()
    s.tick()
    assert not s.branched
    assert s.opponent == "heuristic:3", "the switch queued before the branch applies at this new match"
    assert s.seats[0].assisted and s.seats[0].policy.spec == "heuristic:2", "my takeover driver is back"
    assert ("opponent", {"spec": "heuristic:3", "when": "applied"}) in ev.seen
    assert ("assist", {"spec": "heuristic:2"}) in ev.seen
    # without a queued switch: the opponent before the branch comes back, and the tab hears it
    assert s.branch(Replayer(open_round(g.dataset_id, 0, tmp_path).log).arena_at(100), "heuristic:1") is None
    s.tick()
    ev.seen.clear()
    s.rematch()
    s.tick()
    assert s.opponent == "heuristic:3" and ("opponent", {"spec": "heuristic:3", "when": "now"}) in ev.seen


# --------------------------------------------------------------------------- frames on demand
def test_the_frame_cursor_gives_the_same_frames_in_any_order_in_constant_memory(tmp_path):
    import tracemalloc

    g, _ = _generated(tmp_path, arena="soccer", minutes=0.05)
    rnd = open_round(g.dataset_id, 0, tmp_path)
    rep = Replayer(rnd.log)
    want = rep.frames()
    cur = rep.cursor()
    assert len(cur) == len(want)
    rng = np.random.default_rng(1)
    order = [0, 1, 2, len(want) - 1, len(want) // 2, 3, *rng.integers(0, len(want), 25).tolist(), len(want) - 1]
    for k in order:
        f = cur[k]
        assert _same(f["render"], want[k]["render"]) and f["step"] == want[k]["step"] == k
        assert (f["score"], f["done"], f["winner"], f["events"]) == (want[k]["score"], want[k]["done"], want[k]["winner"], want[k]["events"])
    with pytest.raises(IndexError):
        cur[len(want)]
    # a long round (200 s of neutral controls): playing it all holds one arena, not 12,000 frames
    cls = arena_class("tank")
    long = type(rnd.log)("tank", cls.version, 1, 0, 200.0, DECISION_INTERVAL,
                         np.zeros((12000, 2, cls.controller.size), np.float32))
    tracemalloc.start()
    try:
        cur = Replayer(long).cursor()
        for k in range(0, len(cur), 3):
            cur[k]
        held = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    assert held < 1 << 20, f"{held / 2**20:.1f} MiB held"  # frames() holds ~25 MiB for this round
    cur.release()
    assert cur[5]["step"] == 5


def _bot_file(folder: Path, fail_reset: bool = False) -> str:
    path = folder / ("bad_reset.py" if fail_reset else "bad_act.py")
    path.write_text("class Bot:\n    def __init__(self, arena):\n        self.n = 0\n"
                    f"    def reset(self, seed=None):\n        if {fail_reset}:\n            raise RuntimeError('no')\n"
                    "    def act(self, obs):\n        self.n += 1\n        return 0 if self.n < 3 else 1 / 0\n"
                    "make_bot = Bot\n")
    return f"py:{path}"


def _branch_session(tmp_path, episode: int):
    """A tank match against random, its event recorder, and a recorded round to branch from."""
    g, _ = _generated(tmp_path)
    rnd = open_round(g.dataset_id, episode, tmp_path)
    s, _ = _session("tank", tmp_path / "rec", round_seconds=5.0, opponent="random")
    seen = _Events()
    s.viewers.append(seen)
    return s, seen, rnd


def test_a_bot_failing_in_a_branch_where_i_sit_in_seat_1_gives_me_my_seat_and_opponent_back(tmp_path):
    s, seen, rnd = _branch_session(tmp_path, 1)
    assert s.branch(Replayer(rnd.log).arena_at(rnd.log.steps // 3), _bot_file(tmp_path), seat=1) is None
    _run(s, lambda: "bot_failed" in seen.kinds())
    snap = s.snapshot()
    assert [x["kind"] for x in snap["seats"]] == ["pilot", "bot"] and snap["seats"][1]["name"] == "random"
    assert not snap["spectating"] and snap["branch_seat"] is None


def test_a_branch_bot_whose_reset_fails_leaves_the_match_as_it_was(tmp_path):
    s, seen, rnd = _branch_session(tmp_path, 0)
    s.tick()
    before = [(x.kind, x.name) for x in s.seats]
    assert s.branch(Replayer(rnd.log).arena_at(10), _bot_file(tmp_path, fail_reset=True)) is None
    s.tick()
    assert "bot_failed" in seen.kinds() and "branch" not in seen.kinds()
    assert s.branched is None and [(x.kind, x.name) for x in s.seats] == before
