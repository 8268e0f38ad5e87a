"""The HUD's words, read off real sessions' snapshots (``playground.hud``)."""

from __future__ import annotations

import pytest

from envs.registry import arena_class
from playground.hud import hud_markdown, status_text
from playground.pilot import KeyMap, PilotInput
from playground.session import Session


def session(arena="tank", **kw) -> Session:
    pilot = PilotInput(KeyMap(arena, arena_class(arena).controller))
    kw.setdefault("opponent", "random")
    kw.setdefault("wait_for_pilot", False)
    return Session(arena, pilot=pilot, seed=0, round_seconds=1.0, countdown=0.1, result_seconds=5.0, **kw)


def tick_until(s: Session, cond, limit=20000) -> None:
    for _ in range(limit):
        if cond():
            return
        s.tick()
    raise AssertionError("condition not reached")


@pytest.mark.parametrize("arena,expect", [("tank", "❤ 3/3"), ("soccer", "goals 0"), ("sumo", "edge "), ("shooter", "❤ ")])
def test_every_arenas_status_reads_at_the_start(arena, expect):
    a = arena_class(arena)()
    a.reset(0)
    assert expect in status_text(a.seat_status(0))


def test_sumo_edge_reads_in_tenths_and_a_ball_over_the_edge_is_out():
    assert status_text({"edge_distance": 1.73238}) == "edge 1.7 m"
    assert status_text({"edge_distance": -0.00427}) == "out"


def test_soccer_goals_show():
    assert status_text({"boost": 0.5, "goals": 2.0}) == "goals 2 · boost 50%"


def test_a_player_reads_you_and_them_and_their_own_round_result():
    s = session()
    tick_until(s, lambda: s.phase == "playing")
    text = hud_markdown(s.snapshot(), 0)
    assert "**GO!**" in text and "rounds won: you 0, them 0" in text and "**You** (guest, green)" in text
    assert "**You** (random, green)" in hud_markdown(s.snapshot(), 1)  # seat 1 (a joined friend) is green in its own tab
    tick_until(s, lambda: s.phase in ("round_over", "match_over"))
    snap = s.snapshot()
    text = hud_markdown(snap, 0)
    if snap["winner"] is None:
        assert "Round draw" in text
    else:
        assert ("**Round won**" if snap["winner"] == 0 else "Round lost") in text


def test_spectating_names_the_bots_instead_of_you():
    s = session(opponent="heuristic:1")
    assert s.spectate("heuristic:5") is None
    tick_until(s, lambda: s.spectating and s.phase == "playing")
    text = hud_markdown(s.snapshot(), 0)
    assert "you" not in text.lower() and "them" not in text
    assert "rounds won: heuristic:5 0, heuristic:1 0" in text
    assert "**heuristic:5** (seat 0)" in text
    lines = text.split("  \n")  # the speed on the round's line, not tacked onto seat 0's numbers
    assert lines[1].endswith("· 1×\u00a0speed") and "×" not in lines[2], lines
    tick_until(s, lambda: s.phase in ("round_over", "match_over"))
    snap = s.snapshot()
    text = hud_markdown(snap, 0)
    assert "won" not in text.split("  \n")[0] and "lost" not in text.lower()
    if snap["winner"] is not None:
        assert f"Round to **heuristic:{5 if snap['winner'] == 0 else 1}**" in text


def test_a_bot_watched_against_itself_gets_its_seat_numbers():
    s = session(opponent="heuristic:2")
    assert s.spectate("heuristic:2") is None
    tick_until(s, lambda: s.spectating and s.phase == "playing")
    text = hud_markdown(s.snapshot(), 0)
    assert "rounds won: heuristic:2 (seat 0) 0, heuristic:2 (seat 1) 0" in text and "**heuristic:2** (seat 0)" in text


@pytest.mark.parametrize("spectator", [False, True])
def test_every_round_result_reads_right_from_a_real_round_over_snapshot(spectator):
    # these seeded one-second rounds end in a draw, so the won / lost wording is read off
    # the same real snapshot with its winner set
    s = session(opponent="heuristic:1")
    if spectator:
        assert s.spectate("heuristic:5") is None
    tick_until(s, lambda: s.phase == "round_over" and (s.spectating or not spectator))
    snap = s.snapshot()
    if spectator:
        wanted = {0: "Round to **heuristic:5**", 1: "Round to **heuristic:1**", None: "Round draw"}
    else:
        wanted = {0: "**Round won**", 1: "Round lost", None: "Round draw"}
    for winner, words in wanted.items():
        text = hud_markdown({**snap, "winner": winner}, 0)
        banner = text.split("  \n")[0]
        assert words in banner, (winner, text)
        others = [w for k, w in wanted.items() if k != winner]
        assert not any(w in banner for w in others), (winner, text)


def test_the_hud_says_a_round_nobody_played_is_paused_and_the_recording_goes_on_between_rounds(tmp_path):
    from playground.recorder import Recorder

    s = session(wait_for_pilot=True, recorder_factory=lambda arena, player: Recorder(tmp_path, arena, player, durable=False))
    s.set_recording(True)
    s.tick()
    assert hud_markdown(s.snapshot(), 0).startswith("**Press a key to start**")
    s.pilot.key("KeyW", True)
    tick_until(s, lambda: s.phase == "round_over")
    # the round just recorded, between rounds: not "records from the next round", as if it were not
    text = hud_markdown(s.snapshot(), 0)
    assert "● REC" in text and "from the next round" not in text, text
    s.pilot.key("KeyW", False)
    tick_until(s, lambda: s.waiting)  # round 2, nobody at the keys
    text = hud_markdown(s.snapshot(), 0)
    assert text.startswith("**Paused: nobody played that round**") and "press a key to play it again" in text, text
    s.set_recording(False)
    s.pilot.key("KeyW", True)
    tick_until(s, lambda: s.phase == "playing" and s.arena.step_count > 5)
    s.set_recording(True)  # mid-round: this round is not recorded, and the HUD says from when it is
    s.tick()
    assert "● REC on: records from the next round" in hud_markdown(s.snapshot(), 0)
    assert s.spectate("heuristic:3") is None  # two bots play: none of their rounds is recorded
    tick_until(s, lambda: s.spectating and s.phase == "round_over")
    assert "● REC on: records from the next round" in hud_markdown(s.snapshot(), 0)


def test_a_round_played_on_from_a_replay_is_not_called_a_match():
    s = session()
    tick_until(s, lambda: s.phase == "round_over")
    snap = {**s.snapshot(), "phase": "match_over", "branched": "round #3 at 0:04.2", "round_wins": [1, 0],
            "match_winner": 0}
    for winner, words in ((0, "**Round won**"), (1, "Round lost"), (None, "Round draw")):
        text = hud_markdown({**snap, "winner": winner}, 0)
        assert text.startswith(words) and "press Rematch (or any key) for a new match" in text, text
        assert "Match" not in text and "of 5" not in text and "One round from a replay" in text, text


def test_short_names_read_a_person_as_a_person_and_a_checkpoint_by_its_file():
    from playground.opponents import short_name

    assert short_name("human:Bob") == "Bob (person)"
    assert short_name("/some/where/tank_dqn.safetensors") == "tank_dqn.safetensors"
    assert short_name("heuristic:5") == "heuristic:5"


def test_the_opponent_list_names_a_checkpoint_by_its_friendly_name_and_its_file(tmp_path, monkeypatch):
    import shutil

    from agents.specs import SHIPPED_BOTS
    from playground.opponents import menu_label

    monkeypatch.chdir(tmp_path)  # a server started elsewhere than the repository still names ours
    assert menu_label("static/bots/tank_dqn.safetensors") == "Tank DQN (tank_dqn.safetensors)"
    assert menu_label("static/bots/sumo_ppo.safetensors") == "Sumo self-play PPO (sumo_ppo.safetensors)"
    clone = tmp_path / "ada_tank_clone.safetensors"  # named after its file (the UI's clones): said once
    shutil.copy(SHIPPED_BOTS / "tank_dqn.safetensors", clone)
    from agents.checkpoint import load_checkpoint, save_checkpoint

    ck = load_checkpoint(clone)
    save_checkpoint(clone, ck.tensors, {**ck.metadata, "name": "ada_tank_clone"})
    assert menu_label(str(clone)) == "ada_tank_clone.safetensors"
    broken = tmp_path / "broken.safetensors"
    broken.write_bytes(b"not a checkpoint")
    assert menu_label(str(broken)) == "broken.safetensors" and menu_label("heuristic:5") == "heuristic:5"


def test_the_tallies_table_from_a_real_store(tmp_path):
    from playground.hud import NB_HYPHEN, tallies_markdown
    from playground.store import Store

    with Store(tmp_path / "t.sqlite3") as store:
        assert "no rounds yet for **ada** in tank" in tallies_markdown("ada", "tank", store.tallies("ada", "tank"))
        for outcome in ("win", "win", "draw", "loss") + ("loss",) * 4 + ("win",) * 4:
            store.record_round(player="ada", arena="tank", opponent="random", outcome=outcome)
        store.record_round(player="ada", arena="tank", opponent="heuristic:5", outcome="abandoned")
        store.record_round(player="ada", arena="tank", opponent="heuristic:2", outcome="win")
        md = tallies_markdown("ada", "tank", store.tallies("ada", "tank"))
    rows = {line.split("|")[1].strip().split(" ")[0]: [c.strip() for c in line.split("|")[1:-1]]
            for line in md.splitlines() if line.startswith("| ") and "opponent" not in line}
    assert rows["random"][1] == NB_HYPHEN.join("615") and rows["random"][2] == "54%"  # (6 + 0.5) / 12
    assert rows["random"][4] == "DLLLL LWWWW"  # the last ten, able to wrap in the narrow panel
    assert rows["heuristic:5"][1:4] == [NB_HYPHEN.join("000"), "–", "–"]  # abandoned only: no score to show
    assert rows["heuristic:5"][0] == "heuristic:5" and "⚠ few games" in rows["heuristic:2"][0]  # no games: no badge
    assert "⚠ few games" not in rows["random"][0] and rows["heuristic:2"][4] == "W"  # 12 games are not few
    assert "_last 10: oldest first, the newest on the right_" in md
    assert "_abandoned rounds (not counted): heuristic:5 1_" in md


def test_every_end_cause_an_arena_reports_has_words(arena_name):
    import inspect
    import re

    from envs.arena import Arena
    from playground.hud import CAUSE_TEXT

    source = inspect.getsource(arena_class(arena_name)) + inspect.getsource(Arena)
    causes = set(re.findall(r'finish\([^,]+, "(\w+)"\)', source))
    assert causes and causes <= set(CAUSE_TEXT), causes - set(CAUSE_TEXT)


def test_after_a_blind_session_the_hud_says_it_is_over_not_who_won_the_hidden_match():
    from playground.blind import BlindRun

    s = session(opponent="heuristic:4")
    run = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="guest", seed=0)
    s.start_blind(run)
    for _ in range(20000):
        if run.question is not None:
            break
        s.tick()
    run.answer(run.question, "bot")
    tick_until(s, lambda: s.phase == "match_over" and s.blind is None)
    text = hud_markdown(s.snapshot(), 0)
    assert text.startswith("**Blind session over**") and "play heuristic:4, your opponent from before" in text, text
    assert "Match drawn" not in text and "Match won" not in text
    # the score is the session's, and heuristic:4 (back in seat 1) played none of it
    lines = text.split("  \n")
    assert lines[1].startswith("Blind session: 2 of 2 rounds played · rounds won: you ") and "the hidden opponents" in lines[1]
    assert lines[3].startswith("**the last round's opponent**: ") and not any(l.startswith("**heuristic:4**") for l in lines)


def test_a_long_menu_label_is_clipped_with_its_brackets_paired_and_its_runs_apart():
    from playground.opponents import TABLE_NAME_CHARS, clipped

    one, two = "Sumo self-play PPO (sumo_ppo.safetensors)", "Sumo self-play PPO (sumo_ppo_run_2.safetensors)"
    assert clipped(one) == "Sumo self-play PPO (sumo_ppo)"  # the file type goes first
    assert clipped(two) == "Sumo self-play PPO (sumo_…run_2)" and clipped(one) != clipped(two)
    for label in (one, two, "A very long friendly name of a bot (x.safetensors)", "Tank DQN (tank_dqn.safetensors)"):
        c = clipped(label)
        assert len(c) <= TABLE_NAME_CHARS and c.count("(") == c.count(")") == 1 and c.endswith(")"), c
    assert clipped("alice_tank_clone.prev.safetensors") == "alice_tank_clone…rev.safetensors"  # no brackets: as before
    played = clipped("Sumo self-play PPO (sumo_ppo_run_2.safetensors) at ε 0.05")  # an eps: bot's label
    assert played.endswith(") at ε 0.05") and played.count("(") == played.count(")") == 1 and len(played) <= 32, played


def test_two_files_of_one_name_are_told_apart_in_the_tables_and_listed_ones_keep_their_list_label():
    from playground.opponents import display_labels

    shipped, mine = "static/bots/tank_dqn.safetensors", "/home/u/models/tank_dqn.safetensors"
    labels = display_labels([shipped, mine, "heuristic:3", "human:bob"])
    assert labels == {shipped: "bots/tank_dqn.safetensors", mine: "models/tank_dqn.safetensors",
                      "heuristic:3": "heuristic:3", "human:bob": "bob (person)"}
    # the Opponent list named the shipped one first: the tables say what the list says
    listed = {shipped: "tank_dqn.safetensors", mine: "models/tank_dqn.safetensors"}
    assert display_labels([mine, shipped], listed) == listed
    old = "/gone/checkout/models/tank_dqn.safetensors"  # not listed, but reads like a listed one
    assert display_labels([old], listed)[old] == "models/tank_dqn.safetensors'"


def test_the_ui_text_uses_no_colour_emoji_that_a_browser_without_an_emoji_font_shows_as_boxes():
    import re
    from pathlib import Path

    # pictographs, media keys, the emoji style selector, and the older symbols that draw as colour emoji
    emoji = re.compile("[\U0001F000-\U0001FAFF\u23E9-\u23FA\uFE0F\u231A\u231B\u26BD\u26BE\u26C4\u26C5\u26D4"
                       "\u26EA\u26F2\u26F3\u26F5\u26FA\u26FD\u2705\u270A\u270B\u2728\u274C\u274E\u2753-\u2755"
                       "\u2757\u2795-\u2797\u27B0\u27BF\u2B1B\u2B1C\u2B50\u2B55]")
    root = Path(__file__).resolve().parents[2]
    found = [f"{p.relative_to(root)}:{i}: {line.strip()[:60]}"
             for p in sorted((root / "playground").rglob("*.py")) + sorted((root / "static").rglob("*.js"))
             for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if emoji.search(line)]
    assert not found, found
    assert emoji.search("⚽ 0") and emoji.search("✋ TAKEOVER") and not emoji.search("❤ 3/3 ❚❚ ★ ⚠")


def test_sudden_death_overtime_shows_on_the_hud_instead_of_a_stopped_clock():
    s = session("soccer-sudden-death")  # 1 s rounds: nobody scores from the kickoff spots that fast
    tick_until(s, lambda: s.phase == "playing")
    assert s.snapshot()["overtime_left"] is None and "clock\u00a00:0" in hud_markdown(s.snapshot(), 0)
    tick_until(s, lambda: s.arena.overtime_left is not None)
    snap = s.snapshot()
    assert snap["time_left"] == 0.0 and 0.0 < snap["overtime_left"] <= 1.0
    text = hud_markdown(snap, 0)
    assert "**OVERTIME**, next goal wins · 0:0" in text and "clock" not in text
    tick_until(s, lambda: s.phase == "round_over")  # a goal or the cap ended it: nothing is left to win
    text = hud_markdown(s.snapshot(), 0)
    assert "after overtime" in text and "next goal wins" not in text
    last = {**s.snapshot(), "phase": "match_over"}  # the overtime round was the match's last
    assert "after overtime" in hud_markdown(last, 0) and "next goal wins" not in hud_markdown(last, 0)


def test_a_long_bot_name_is_cut_in_the_middle_in_the_hud_and_the_tallies(tmp_path):
    # one unbreakable 50-character file name squeezed the side panel's columns and wrapped the HUD
    from playground.hud import tallies_markdown
    from playground.opponents import TABLE_NAME_CHARS, clipped
    from playground.store import Store

    long = "tank_dqn_curriculum_seed_7_long_run_number_3.safetensors"
    cut = clipped(long)
    assert len(cut) == TABLE_NAME_CHARS and cut.startswith("tank_dqn_curric") and cut.endswith("3.safetensors")
    assert "…" in cut and clipped("heuristic:5") == "heuristic:5"
    s = session(opponent="heuristic:1")
    assert s.spectate("random") is None
    tick_until(s, lambda: s.spectating and s.phase == "playing")
    snap = s.snapshot()
    snap["seats"][1]["name"] = str(tmp_path / long)
    text = hud_markdown(snap, 0)
    assert f"**{cut}**:" in text and long not in text
    with Store(tmp_path / "t.sqlite3") as store:
        store.record_round(player="ada", arena="tank", opponent=str(tmp_path / long), outcome="win")
        md = tallies_markdown("ada", "tank", store.tallies("ada", "tank"))
    assert f"| {cut} ⚠ few games |" in md and long not in md


def test_a_goal_shows_on_the_hud_for_a_moment_since_play_is_back_at_kick_off_at_once():
    from playground.hud import GOAL_SECONDS

    s = Session("soccer", pilot=PilotInput(KeyMap("soccer", arena_class("soccer").controller)), seed=0,
                opponent="random", wait_for_pilot=False, round_seconds=120.0, countdown=0.1, result_seconds=5.0)
    assert s.spectate("heuristic:5") is None
    tick_until(s, lambda: s.spectating and s.phase == "playing")
    tick_until(s, lambda: s.last_goal is not None, limit=60 * 120)
    snap = s.snapshot()
    scorer = snap["goal"]["seat"]
    assert snap["goal"]["ago"] < 0.1 and snap["score"][scorer] >= 1
    name = "heuristic:5" if scorer == 0 else "random"
    assert hud_markdown(snap, 0).startswith(f"## GOAL for {name}")
    # as the player sees it: their own goal, or one against them
    snap["spectating"] = False
    assert hud_markdown(snap, scorer).startswith("## GOAL! You scored")
    assert hud_markdown(snap, 1 - scorer).startswith("## Goal against you")
    step = s.arena.step_count
    tick_until(s, lambda: s.arena.step_count - step > GOAL_SECONDS * 60 + 2 or s.phase != "playing")
    assert "GOAL" not in hud_markdown(s.snapshot(), 0)


def test_a_round_played_on_from_a_replay_shows_no_goal_of_the_match_before():
    s = Session("soccer", pilot=PilotInput(KeyMap("soccer", arena_class("soccer").controller)), seed=0,
                opponent="heuristic:5", wait_for_pilot=False, round_seconds=120.0, countdown=0.1, result_seconds=5.0)
    assert s.set_assist("heuristic:5") is None  # a bot drives my seat, so goals come
    tick_until(s, lambda: s.last_goal is not None, limit=60 * 120)
    replayed = arena_class("soccer")()
    replayed.reset(3)
    assert s.branch(replayed, "random", seat=0) is None
    tick_until(s, lambda: s.branched and s.phase == "playing")
    snap = s.snapshot()
    assert snap["goal"] is None and "oal" not in hud_markdown(snap, 0).splitlines()[0]


def test_an_empty_magazine_tells_the_person_how_to_reload():
    # the shooter does not reload by itself: a person new to it stood at "ammo 0 (+24)" for 20 s
    s = session("shooter")
    s.tick()
    fighter = s.arena.fighters[0]
    assert "to reload" not in hud_markdown(s.snapshot(), 0)
    fighter.ammo = 0
    me = hud_markdown(s.snapshot(), 0).split("  \n")[2]
    assert me.startswith("**You**") and me.endswith("ammo 0 (+24) · **empty: press R to reload**"), me
    fighter.reserve = 0  # nothing to reload from: no hint
    assert "to reload" not in hud_markdown(s.snapshot(), 0)
    s.arena.fighters[1].ammo = 0  # the rival's empty magazine is not the person's business
    fighter.reserve = 24
    assert hud_markdown(s.snapshot(), 0).count("to reload") == 1


def test_after_a_blind_session_with_a_person_neither_page_credits_them_with_its_score():
    from playground.blind import PERSON, BlindRun

    s = session(opponent="heuristic:4")
    run = BlindRun([PERSON, "heuristic:1"], 1, arena="tank", player="guest", seed=0)
    s.start_blind(run)
    s.tick()
    s.blind_guest(PilotInput(KeyMap("tank", arena_class("tank").controller)), "bob")  # bob joins and stays
    for _ in range(60000):
        if run.complete and run.question is None:
            break
        if run.question is not None:
            run.answer(run.question, "human")
        s.tick()
    tick_until(s, lambda: s.phase == "match_over" and s.blind is None)
    host, joiner = (hud_markdown(s.snapshot(), me, guest=me == 1).split("  \n") for me in (0, 1))
    assert host[1].startswith("Blind session: 2 of 2 rounds played · rounds won: you ") and "hidden opponents" in host[1]
    assert host[3].startswith("**the last round's opponent**: ") and not any(l.startswith("**bob**") for l in host)
    assert joiner[1] == "Blind session: 2 of 2 rounds played", joiner  # bob played one of them: no score is his


def test_a_cause_the_hud_has_no_words_for_reads_as_the_arena_says_it():
    from playground.hud import cause_text

    assert cause_text("ring_out", {"ring_out": "another meaning"}) == "off the ring"  # ours first
    assert cause_text("ring_out", detail="pushed") == "pushed off the ring"
    assert cause_text("ring_out", detail="fell") == "off the ring, nobody pushed"  # it drove off by itself
    assert cause_text("paddle_miss", {"paddle_miss": "the ball got past a paddle"}) == "the ball got past a paddle"
    assert cause_text("paddle_miss") == "paddle miss"


def test_the_countdown_names_the_persons_seat_when_seats_swap_and_not_over_a_hidden_bots_round():
    s = session(sides="swap")
    snap = s.snapshot()
    assert snap["phase"] == "countdown" and snap["mine"] == 0
    assert hud_markdown(snap, 0).split("  \n")[0] == "## 1… you are **green** (seat 0)"
    # a blind session's joined person, while a hidden bot plays their seat: nothing of the round is theirs
    hidden = {**snap, "hidden_bot_seat": True}
    assert "you are" not in hud_markdown(hidden, 1, guest=True)
    assert "you are" not in hud_markdown({**snap, "sides": "0"}, 0)  # a fixed seat needs no reminder


def test_the_clock_rounds_before_it_splits_minutes_so_it_never_reads_sixty_seconds():
    from playground.hud import mm_ss

    assert [mm_ss(t) for t in (59.96, 60.0, 75.34, 0.04, 119.97)] == ["1:00.0", "1:00.0", "1:15.3", "0:00.0", "2:00.0"]
    snap = {**session().snapshot(), "time_left": 59.96}  # a minute's round, just begun
    assert "clock\u00a01:00.0" in hud_markdown(snap, 0) and "0:60" not in hud_markdown(snap, 0)  # (never wrapped apart)


def test_every_arena_says_what_a_round_asks_of_a_player_and_the_hud_keeps_its_height(arena_name):
    # the Controls folder shows it; in the HUD, its extra line pushed the top view's arena aside
    from envs.registry import arena_class

    objective = arena_class(arena_name).objective
    assert objective and not objective.endswith(".") and len(objective) < 100, objective  # (one line or two in the panel)
    snap = session(arena_name).snapshot()
    assert snap["phase"] == "countdown" and objective not in hud_markdown(snap, 0)
