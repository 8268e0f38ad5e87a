"""A tab of a real app (``app_harness``): one bot has one name on it (the HUD and the notices name a
bot as its Opponent list does), a server started for a replay opens the Replay folder, and a replay
from another arena offers that arena's bots to play from here."""

from __future__ import annotations

import math
import time

import numpy as np

from app_harness import open_tab, wait_for
from playground.scene import YOU_GAP

SHIPPED = "static/bots/tank_dqn.safetensors"
LISTED = "Tank DQN (tank_dqn.safetensors)"  # the Opponent list's label: friendly name, then file


def _looping_bot(tmp_path, after_calls: int, until: str = ""):
    """``looper.py``: a bot whose act loops for good from call ``after_calls`` on (or until the
    file ``until`` exists)."""
    bot = tmp_path / "looper.py"
    cond = f"calls > {after_calls}" + (f" and not os.path.exists({until!r})" if until else "")
    bot.write_text(f"import os\ncalls = 0\n\ndef act(observation):\n    global calls\n    calls += 1\n"
                   f"    while {cond}:\n        pass\n    return 7\n")
    return bot


def _wait_until_stuck(tab, seconds: float) -> None:
    wait_for(lambda: tab.session.bot_calls.current() is not None and tab.runner.busy_since is not None
             and time.monotonic() - tab.runner.busy_since > seconds, 20, "the bot to be stuck")


def test_the_hud_and_the_switch_notice_name_a_bot_as_the_opponent_list_does(make_app):
    app = make_app("tank", wait_for_input=False, round_seconds=5.0)
    page, tab = open_tab(app)
    try:
        assert tab.bot_label(SHIPPED) == LISTED and LISTED in tab.opponents.labels()
        assert tab.session.set_opponent(SHIPPED, at_once=True) is None
        wait_for(lambda: page.saw(f"Now playing {LISTED}."), 10, "the switch notice with the listed name")
        wait_for(lambda: f"**{LISTED}**:" in tab.hud.content, 10, "the HUD's opponent line with the listed name")
        assert tab.bot_label("heuristic:3") == "heuristic:3"
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_server_started_to_show_a_replay_opens_the_replay_folder(make_app, tmp_path):
    # `playground demos replay ID`: the round is on screen, and its Play control in view
    from playground.demos import generate

    g = generate("tank", "heuristic:5", "random", 0.05, root=tmp_path / "r", time_limit=3.0, progress=False)
    data = tmp_path / "r" / g.dataset_id / "data"
    plain = make_app("tank")
    page, tab = open_tab(plain)
    try:
        assert tab.replay.folder.expand_by_default is False  # an ordinary server keeps it folded
    finally:
        page.close()
    app = make_app("tank", initial_replay=(str(data.resolve()), 0))
    page, tab = open_tab(app)
    try:
        assert tab.replay.folder.expand_by_default is True
        wait_for(lambda: tab.replay.debug_state()["showing"], 20, "the replay to open")
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_replay_from_another_arena_offers_that_arenas_bots_and_its_recorded_one_first(make_app, tmp_path):
    # the match follows the replay to sumo, and "Play from here vs" with it: sumo's list, its recorded bot picked
    from playground.demos import generate

    sumo_bot = "static/bots/sumo_ppo.safetensors"  # listed in sumo only
    g = generate("sumo", "heuristic:5", sumo_bot, 0.05, root=tmp_path / "demos", time_limit=3.0, progress=False)
    app = make_app("tank", wait_for_input=False)
    page, tab = open_tab(app)
    try:
        assert tab.replay.open(g.dataset_id, 0)
        listed = wait_for(lambda: tab.opponents.label(sumo_bot), 10,
                          "the sumo opponents listed")
        wait_for(lambda: tab.replay.branch_box.value == listed, 10, "the recorded bot offered first")
        assert list(tab.replay.branch_box.options) == tab.opponents.labels()
        assert not tab.opponents.offers(SHIPPED)  # no tank bot left on offer
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_the_round_that_ends_a_match_gets_one_toast_not_two_and_the_ladder_values_keep_together(make_app):
    # toasts stack over the arena's top left: the match's own toast says how its last round ended
    app = make_app("tank", wait_for_input=False, round_seconds=1.0, best_of=3, play_all=True)
    page, tab = open_tab(app)
    try:
        match = wait_for(lambda: [n for n in list(page.notes) if "the match" in n or n.startswith("Match drawn")],
                         60, "the match's toast")[0]
        rounds = [n for n in list(page.notes) if n.startswith("Round ")]
        assert [n.split(":")[0] for n in rounds] == ["Round 1", "Round 2"], page.notes  # not round 3's as well
        assert "in rounds (the last: time up" in match or "in rounds (the last: knocked out" in match, match
        # the ladder's "μ ± σ" values do not break over two lines in the narrow panel
        ladder = wait_for(lambda: "| 1 |" in tab.ladder_md.content and tab.ladder_md.content, 20, "a rated row")
        assert ladder.count("\u00a0±\u00a0") >= 2 and " ± " not in ladder, ladder  # (the header and each row)
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_phone_sheets_pause_ends_when_the_match_becomes_a_bots_one(make_app):
    # the sheet opened, then Watch tapped in it: the pause the sheet made must not freeze the bots' match
    app = make_app("tank", wait_for_input=False, round_seconds=5.0)
    page, tab = open_tab(app)
    try:
        tab.pilot.set_view([], [], True, sheet=True)  # what pilot.js reports for an open sheet on a phone
        wait_for(lambda: tab.session.paused, 10, "the open sheet to pause my match")
        wait_for(lambda: "PAUSED** while the panel is open — fold it to play on" in tab.hud.content, 10,
                 "the HUD to say how to play on")
        assert tab.session.spectate("random") is None
        wait_for(lambda: tab.session.spectating and not tab.session.paused, 10, "the bots' match to play")
        steps = tab.session.arena.step_count
        wait_for(lambda: tab.session.arena.step_count > steps, 10, "the arena to move")
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_match_that_ends_with_a_switch_queued_says_the_next_match_starts_by_itself(make_app):
    # "press Rematch" was wrong there (the queued bot's match starts on its own), and "Opponent switched" stacked on it
    app = make_app("tank", wait_for_input=False, round_seconds=1.0, best_of=1)
    page, tab = open_tab(app)
    try:
        wait_for(lambda: tab.session.phase == "playing", 20, "the round to start")
        assert tab.session.set_opponent("heuristic:2", at_once=False) is None  # queued for the next round
        match = wait_for(lambda: [n for n in list(page.notes) if "the match" in n or n.startswith("Match drawn")], 30,
                         "the match's toast")[0]
        assert "heuristic:2 plays next, in a new match that starts by itself." in match and "Rematch" not in match, match
        wait_for(lambda: tab.session.them.name == "heuristic:2", 20, "the queued bot in the new match")
        time.sleep(0.5)
        assert not [n for n in list(page.notes) if n.startswith("Opponent switched")], page.notes
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_refused_pick_puts_the_playing_bot_back_in_the_list(make_app):
    from playground.opponents import models_dir

    folder = models_dir()
    folder.mkdir(parents=True, exist_ok=True)
    broken = folder / "trunc.safetensors"  # listed (a file of the models folder), refused when picked
    broken.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{")  # a safetensors header cut short
    app = make_app("tank", wait_for_input=False)
    page, tab = open_tab(app)
    try:
        label = wait_for(lambda: tab.opponents.label(str(broken.resolve())) or tab.opponents.label(str(broken)), 10,
                         "the broken file in the Opponent list")
        before = tab.opp_box.value
        page.pick(tab.opp_box, label)
        wait_for(lambda: page.saw("cannot use opponent"), 10, "the refusal notice")
        wait_for(lambda: tab.opp_box.value == before, 10, "the list to show the bot that plays")
        assert tab.session.opponent == "random"
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_server_with_rematch_by_button_says_so_when_the_match_ends(make_app):
    from playground.cli import build_parser

    args = build_parser().parse_args(["serve", "--rematch-by-button"])
    assert args.rematch_by_button  # (serve hands it to the app as rematch_on_key=False)
    app = make_app("tank", wait_for_input=False, rematch_on_key=False, best_of=1, round_seconds=0.5)
    page, tab = open_tab(app)
    try:
        assert tab.session.rematch_on_key is False
        wait_for(lambda: page.saw("Press Rematch to play again."), 20, "the match-end toast")
        assert not page.saw("any key or button")
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_new_tab_whose_server_bot_no_longer_loads_plays_the_default_bot_and_says_why(make_app, tmp_path):
    bot = tmp_path / "flanker.py"
    bot.write_text("def act(observation):\n    return 7\n")  # a row of the action table: idle
    app = make_app("tank", opponent=f"py:{bot}", wait_for_input=False)
    page, tab = open_tab(app)  # the file loads: it plays
    try:
        assert tab.session.opponent == f"py:{bot}"
    finally:
        page.close()
    bot.write_text("def act(observation:\n")  # edited into a syntax error while the server runs
    page, tab = open_tab(app)
    try:
        assert tab.session.opponent == "heuristic:3"
        wait_for(lambda: page.saw("flanker.py cannot play now") and page.saw("heuristic:3 plays instead"), 10,
                 "the notice that says why another bot plays")
        wait_for(lambda: tab.session.snapshot()["step"] > 0, 10, "the match to run")
        assert tab.opponents.label(f"py:{bot}") is not None  # still offered, to pick once fixed
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_bot_in_an_endless_loop_is_stopped_and_the_tab_plays_on_against_the_default_bot(make_app, tmp_path):
    bot = _looping_bot(tmp_path, 3)
    app = make_app("tank", opponent=f"py:{bot}", wait_for_input=False, stop_stuck_bots=2.0)
    page, tab = open_tab(app)
    try:
        wait_for(lambda: page.saw("Bot looper.py failed"), 20, "the bot to be stopped")  # (at 2 s: before the 3 s stall notice)
        assert page.saw("looper.py line 7 (act), and was stopped") or page.saw("looper.py line 8 (act), and was stopped"), \
            page.notes  # (the loop's two lines)
        assert page.saw("heuristic:3 plays from a new match"), page.notes
        assert tab.session.opponent == "heuristic:3"
        step = tab.session.snapshot()["step"]
        wait_for(lambda: tab.session.snapshot()["step"] > step + 30, 10, "the game to run on")
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_tab_closed_while_its_bot_is_stuck_stops_the_bot_and_stores_the_round_as_abandoned(make_app, tmp_path):
    # (the person reloads at the "stuck" notice, long before the stop: the loop must not spin on for good)
    bot = _looping_bot(tmp_path, 30)
    app = make_app("tank", opponent=f"py:{bot}", wait_for_input=False, stop_stuck_bots=600.0)
    page, tab = open_tab(app)
    _wait_until_stuck(tab, 1.0)
    page.close()
    wait_for(lambda: tab.closed, 10, "the tab to close with its page")
    wait_for(lambda: not tab.runner.alive, 10, "the tab's game loop to end")
    games = app.store.games()
    assert [g["outcome"] for g in games] == ["abandoned"], games


def test_a_server_that_never_stops_bots_closes_a_stuck_tabs_session_when_its_bot_returns(make_app, tmp_path):
    flag = tmp_path / "go"
    bot = _looping_bot(tmp_path, 30, until=str(flag))
    app = make_app("tank", opponent=f"py:{bot}", wait_for_input=False, stop_stuck_bots=0)
    page, tab = open_tab(app)
    _wait_until_stuck(tab, 0.5)
    page.close()
    wait_for(lambda: tab.closed, 10, "the tab to close with its page")
    assert tab.runner.alive and tab.session.bot_calls.current() is not None, "--stop-stuck-bots 0: not stopped"
    assert app.store.games() == []
    flag.write_text("")  # the bot returns at last
    wait_for(lambda: not tab.runner.alive, 10, "the loop to end")
    wait_for(lambda: tab.session.closed, 10, "the session to close")
    assert [g["outcome"] for g in app.store.games()] == ["abandoned"]


def test_a_server_stopped_just_after_a_stuck_tab_closed_stores_its_round_before_closing_the_store(make_app, tmp_path):
    # (the browser closes, SIGTERM follows at once: the round used to be written to a store already closed)
    bot = _looping_bot(tmp_path, 30)
    app = make_app("tank", opponent=f"py:{bot}", wait_for_input=False, stop_stuck_bots=600.0)
    page, tab = open_tab(app)
    _wait_until_stuck(tab, 0.5)
    page.close()  # the disconnect closes the tab in viser's thread...
    wait_for(lambda: tab.closed, 10, "the tab's close to begin")
    app.close()  # ...while the server stops
    assert [g["outcome"] for g in app.store.games()] == ["abandoned"]


def test_a_tab_follows_its_person_to_seat_1_in_round_2_and_keeps_them_green(make_app):
    # the swapped seats (the default): the tab's seat, camera and HUD follow the session's round by round
    app = make_app("tank", wait_for_input=False, round_seconds=1.0, countdown=1.0, result_seconds=0.2)
    page, tab = open_tab(app)
    try:
        assert tab.sides_box.value == "swap each round"
        wait_for(lambda: tab.session.round_index == 1 and tab.session.phase == "countdown", 20, "round 1's countdown")
        wait_for(lambda: "you are **green** (seat 0)" in tab.hud.content, 10, "round 1's countdown naming seat 0")
        assert tab.seat == 0
        wait_for(lambda: tab.scene.own_seat == 0, 10, "seat 0 painted green")
        green_hull = tab.scene.batches["hulls"].handle.batched_colors[0].copy()
        wait_for(lambda: tab.session.round_index == 2 and tab.session.phase == "countdown", 20, "round 2's countdown")
        wait_for(lambda: "you are **green** (seat 1)" in tab.hud.content, 10, "round 2's countdown naming seat 1")
        assert tab.seat == 1 and tab.session.mine == 1
        assert "**You** (guest, green)" in tab.hud.content
        # the person's tank is green in seat 1 too: the seats' colours swap with them
        wait_for(lambda: tab.scene.own_seat == 1, 10, "seat 1 painted green")
        hulls = tab.scene.batches["hulls"].handle.batched_colors
        np.testing.assert_array_equal(hulls[1], green_hull)
        assert not np.array_equal(hulls[0], green_hull)
        # the "you" label stands over seat 1's tank now
        wait_for(lambda: tab.scene.marked is not None and min(  # (beside seat 1's tank: one gap on its right, two on its left)
            abs(math.dist(tab.scene.marked, tab.scene._drawer.entity_xy(tab.scene._state, 1))
                - tab.scene._drawer.entity_radius(tab.scene._state) - k * YOU_GAP) for k in (1, 2)) < 0.05,
            10, "the you label on seat 1")
        tab.sides_box.value = "always seat 0"  # as picked in the list (viser calls its on_update)
        wait_for(lambda: tab.session.sides == "0", 5, "the pick to reach the session")
        wait_for(lambda: tab.session.round_index == 3 and tab.session.phase == "countdown", 20, "round 3's countdown")
        assert tab.seat == 0 and "you are" not in tab.hud.content  # a fixed seat needs no reminder
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_friend_who_joins_sits_in_the_other_seat_every_round_and_is_green_in_their_own_tab(make_app):
    # the host swaps seats each round; the joined tab's seat, HUD and opponent follow by side
    app = make_app("tank", wait_for_input=False, round_seconds=1.0, countdown=0.6, result_seconds=0.2)
    (page_a, a), (page_b, b) = open_tab(app), open_tab(app)
    try:
        b.join(a.code)
        wait_for(lambda: a.session.them.kind == "pilot", 10, "the friend in A's match")
        seen = set()
        deadline = time.monotonic() + 30
        while len(seen) < 2 and time.monotonic() < deadline:
            with a.session.lock:  # one look at the match: its seat cannot change under it
                mine, phase = a.session.mine, a.session.phase
                assert a.seat == mine and b.seat == 1 - mine
                assert b.opponent_of_mine(a.session) is a.session.me and a.opponent_of_mine(a.session) is a.session.them
            if phase == "playing":
                seen.add(mine)
            time.sleep(0.02)
        assert seen == {0, 1}, seen  # both seats came round
        # each tab paints its own person green: the host's seat in A's scene, the friend's in B's
        wait_for(lambda: a.scene.own_seat == a.seat and b.scene.own_seat == b.seat, 10, "each tab's own seat green")
        assert "**You** (guest, green)" in b.hud.content
    finally:
        page_a.close()
        page_b.close()
        wait_for(lambda: a.closed and b.closed, 10, "the tabs to close with their pages")


def test_closing_a_replay_of_the_other_seat_aims_the_top_view_at_my_seat_again(make_app, tmp_path):
    from playground.demos import generate

    from playground.recorder import load_dataset

    g = generate("tank", "heuristic:5", "random", 0.05, root=tmp_path / "demos", time_limit=1.0, progress=False)
    ds = load_dataset(g.dataset_id, tmp_path / "demos")
    metas = list(ds.storage.get_episode_metadata(list(range(ds.total_episodes))))
    episode = next(i for i, m in enumerate(metas) if m["seat"] == 1)  # (the teacher's seat alternates)
    app = make_app("tank", wait_for_input=False, sides="0")
    page, tab = open_tab(app)
    try:
        assert tab.replay.open(g.dataset_id, episode)
        wait_for(lambda: tab.replay.debug_state()["showing"], 20, "the seat-1 replay to open")
        time.sleep(2.5)  # past the replay's own aiming window: the view has settled on seat 1's side
        assert tab.scene.own_seat == 1  # the replayed round's player is green, as in their round
        aims = []
        set_view = type(tab.scene).set_view
        tab.scene.set_view = lambda client, view, seat=0, **kw: (aims.append(seat), set_view(tab.scene, client, view, seat=seat, **kw))[1]
        tab.replay.back()
        wait_for(lambda: not tab.replay.debug_state()["showing"], 10, "the replay to close")
        wait_for(lambda: aims and aims[-1] == 0, 10, "the top view aimed at seat 0 again")
        wait_for(lambda: tab.scene.own_seat == 0, 10, "my own seat 0 green again")
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")


def test_a_round_cut_short_says_so_and_a_closed_pages_round_is_told_to_its_next_page(make_app):
    # an arena switch mid-round threw the round away without a word; a reload's page cannot say it
    from playground import next_page
    from playground.session import ABANDONED_NOTE

    app = make_app("tank", wait_for_input=False, round_seconds=30.0)
    page, tab = open_tab(app)
    try:
        wait_for(lambda: tab.session.phase == "playing" and tab.session.arena.step_count > 60, 20, "round 1 under way")
        page.pick(tab.arena_box, "sumo")  # as picked in the Arena list, mid-round
        note = wait_for(lambda: [n for n in list(page.notes) if n.startswith("Round 1 abandoned")], 10,
                        "the round's toast")[0]
        assert f"The arena switch cut it short. {ABANDONED_NOTE}" in note, note
        wait_for(lambda: tab.session.arena_name == "sumo" and tab.session.phase == "playing"
                 and tab.session.arena.step_count > 120, 20, "a sumo round under way")
        # the Controls folder says what sumo asks, above its keys
        assert tab.controls_md.content.startswith("**Your aim:** push the rival off the ring and stay on.\n\n| keys |")
        tab.browser_id = "b0"  # (this harness's page keeps no localStorage: the id a browser's page reads from it)
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")
    key = tab._cut_short_key()
    assert key == "browser:b0"
    page2, tab2 = open_tab(app)
    try:
        tab2._tell_cut_short(key)  # what the next page does once it knows whose it is
        told = wait_for(lambda: [n for n in list(page2.notes) if n.startswith("Your last round was cut short")], 10,
                        "the next page's note")[0]
        assert "Round 1 in sumo against random ended when the page closed, after" in told and ABANDONED_NOTE in told, told
        assert next_page.take(key) == []  # said once
    finally:
        page2.close()
        wait_for(lambda: tab2.closed, 10, "the second tab to close")


def test_the_nobody_played_toast_closes_once_the_round_is_played(make_app):
    # it said "press a key to play it again" for seconds after a key had
    app = make_app("tank", round_seconds=1.0, countdown=0.2, result_seconds=0.2, best_of=5)
    page, tab = open_tab(app)
    try:
        tab.pilot.key("KeyW", True)  # round 1: played
        wait_for(lambda: tab.session.phase == "playing" and tab.session.arena.step_count > 10, 20, "round 1 played")
        tab.pilot.key("KeyW", False)
        wait_for(lambda: tab.session.idle_paused, 30, "round 2, which nobody played, voided")
        toast = wait_for(lambda: tab._until_started, 10, "the toast's handle")
        assert page.saw("Nobody played that round") and not toast._impl.removed
        tab.pilot.key("KeyD", True)  # back: the round is played again, and the toast goes
        wait_for(lambda: toast._impl.removed, 10, "the toast closed")
        assert tab._until_started is None
        tab.pilot.key("KeyD", False)
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")
