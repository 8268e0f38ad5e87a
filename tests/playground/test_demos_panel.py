"""The Demonstrations folder in a real ``PlaygroundApp`` (``app_harness``: a real viser server,
store and Minari datasets, a websocket page per tab, no browser)."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

from app_harness import name_player, open_tab, wait_for

REPO = Path(__file__).resolve().parents[2]


def _generate(demos: Path, arena: str, player: str, minutes: float = 0.5) -> int:
    subprocess.run([sys.executable, "-m", "playground", "demos", "generate", "--root", str(demos), "--arena", arena,
                    "--teacher", "heuristic:3", "--opponent", "random", "--minutes", str(minutes), "--player", player],
                   cwd=REPO, check=True, capture_output=True, timeout=120)
    from playground.demos import summary

    return summary(f"playground/{arena}/{player}-v0", demos).episodes


def test_a_new_tab_shows_my_recordings_and_trains_from_them_with_recording_off(make_app, tmp_path):
    n = _generate(tmp_path / "demos", "soccer", "gamedev", minutes=2.0)
    assert n >= 2
    app = make_app("soccer")
    page, tab = open_tab(app)
    try:
        name_player(tab, "gamedev")
        demos = tab.demos
        wait_for(lambda: f"**{n}** rounds" in demos.md.content, 20, f"the panel to show my {n} rounds")
        assert "recording off" in demos.md.content and not tab.session.recording
        assert "| random |" in demos.md.content, demos.md.content  # the per-opponent table, as when recording
        # its W-D-L holds together in the narrow panel (non-breaking hyphens, as the Tallies')
        assert re.search(r"\| random \| \d+ \| [\d.]+ \| \d+\u2011\d+\u2011\d+ \|", demos.md.content), demos.md.content
        wait_for(lambda: not demos.train_btn.disabled, 5, "Train to be enabled with recording off")
        # the dataset is read when asked for, not on every HUD tick
        reads, frames = demos.dataset_reads, tab.frames
        wait_for(lambda: tab.frames >= frames + 12 * 6, 20, "a dozen HUD ticks")
        assert demos.dataset_reads == reads
        name_player(tab, "nobody")  # another name: their (empty) dataset, and nothing to train on
        wait_for(lambda: "**nobody** in soccer: **0** rounds" in demos.md.content, 20, "the other name's dataset")
        wait_for(lambda: demos.train_btn.disabled, 5, "Train disabled for an empty dataset")
    finally:
        page.close()


def test_discard_is_enabled_only_while_a_recorded_round_holds_decisions(make_app):
    # before the first key: recording is on, the round waits, nothing to discard
    app = make_app("tank", round_seconds=1.0, best_of=1, wait_for_input=True)
    page, tab = open_tab(app)
    try:
        tab.rec_box.value = True
        wait_for(lambda: tab.session.recording, 10, "recording on")
        frames = tab.frames
        wait_for(lambda: tab.frames >= frames + 3 * 6, 10, "a few HUD ticks")
        assert tab.session.snapshot()["waiting"] and tab.demos.discard_btn.disabled
    finally:
        page.close()
    # a round that plays by itself: enabled while it is recorded, disabled at match over
    app = make_app("tank", round_seconds=1.0, best_of=1, wait_for_input=False)
    page, tab = open_tab(app)
    try:
        tab.rec_box.value = True
        wait_for(lambda: tab.session.recording_this_round and tab.session.rec.round_steps > 0, 10, "a recorded decision")
        wait_for(lambda: not tab.demos.discard_btn.disabled, 5, "Discard enabled in a recorded round")
        wait_for(lambda: tab.session.phase == "match_over", 15, "match over")
        wait_for(lambda: tab.demos.discard_btn.disabled, 5, "Discard disabled at match over")
    finally:
        page.close()


def test_a_reloaded_tab_follows_the_training_gets_the_ready_notice_and_the_results(make_app, tmp_path):
    from playground.clone_training import clone_path, previous_clone_path

    _generate(tmp_path / "demos", "tank", "gamedev")
    app = make_app("tank")
    page, tab = open_tab(app)
    try:
        name_player(tab, "gamedev")
        wait_for(lambda: not tab.demos.train_btn.disabled, 20, "Train enabled")
        tab.demos.start_training()  # what the button's click runs
        run = tab.demos.training
        assert run is not None and run.running
    finally:
        page.close()  # a reload mid-run
    wait_for(lambda: tab.closed, 10, "the old tab closed")
    page, tab = open_tab(app)
    try:
        name_player(tab, "gamedev")
        wait_for(lambda: tab.demos.training is run, 10, "the new tab to find the running training")
        assert tab.demos.train_btn.disabled or not run.running  # one run at a time
        shown = set()

        def ready():
            shown.add(tab.demos.train_md.content)
            return page.saw("Your clone is ready")

        wait_for(ready, 180, "the ready notice in the new tab")
        assert run.stage == "done", run.status()
        # the stage in the command's words while it ran, not "training (training)"
        assert any(t.startswith("training: fitting") for t in shown), shown
        assert any(t.startswith("training: evaluating: 10 games against each of random") for t in shown), shown
        # the clone's games against the evaluation bots, in the notice and the panel
        assert set(run.results) == {"random", "heuristic:1", "heuristic:5"}, run.results
        assert all(r["wins"] + r["draws"] + r["losses"] == r["games"] == 10 for r in run.results.values())
        assert page.saw("Against the evaluation bots: random "), page.notes  # (weakest first)
        wait_for(lambda: "| random |" in tab.demos.train_md.content and "W-D-L" in tab.demos.train_md.content, 5,
              "the results in the panel")
        out = clone_path("gamedev", "tank")
        assert out.exists() and tab.opponents.offers(str(out))
        # training again says which clone it replaces, and keeps that one
        wait_for(lambda: "Replaces your clone of" in tab.demos.train_btn.hint, 5, "the button's hint")
        first = out.read_bytes()
        tab.demos.start_training()
        again = tab.demos.training
        assert again is not run and again.replaced == previous_clone_path(out)
        assert previous_clone_path(out).read_bytes() == first
        wait_for(lambda: page.saw("It replaces your clone of"), 5, "the notice naming the replaced clone")
        again.cancel()
        assert again.wait(30)
    finally:
        page.close()


def test_a_name_typed_during_a_recorded_round_shows_where_that_round_goes_until_it_ends(make_app):
    """The round stays the old name's (its episode, its tally): the panels say so, then follow."""
    app = make_app("tank", round_seconds=3.0, best_of=3, wait_for_input=False)
    page, tab = open_tab(app)
    try:
        tab.rec_box.value = True
        wait_for(lambda: tab.session.recording_this_round and tab.session.arena.step_count > 30, 10, "a recorded round")
        first_round = tab.session.round_index
        tab.name_box.value = "bob"
        wait_for(lambda: tab.player == "bob" and tab.session.pending_player == "bob", 5, "the rename, queued")
        assert tab.playing_as == "guest"
        wait_for(lambda: "**guest** in tank" in tab.demos.md.content, 10, "the panel on the round's own dataset")
        assert "**bob**" not in tab.demos.md.content
        wait_for(lambda: tab.session.round_index > first_round, 15, "the next round")
        assert tab.session.player == "bob" and tab.playing_as == "bob"
        wait_for(lambda: "**bob** in tank" in tab.demos.md.content, 10, "the panel on the new name's dataset")
        wait_for(lambda: "**bob**" in tab.tally_md.content, 10, "the tallies on the new name")
    finally:
        page.close()


def test_a_round_recorded_in_one_tab_shows_in_the_counts_of_another_tab_of_that_player(make_app):
    app = make_app("tank", round_seconds=1.0, best_of=3, wait_for_input=False)
    page_a, tab_a = open_tab(app)
    page_b, tab_b = open_tab(app)
    try:
        assert tab_a.playing_as == tab_b.playing_as == "guest"
        wait_for(lambda: tab_b.demos.dataset_reads >= 1, 10, "the other tab's first read")
        assert "**0** rounds" in tab_b.demos.md.content or "**guest**" not in tab_b.demos.md.content
        tab_a.rec_box.value = True  # only tab A records
        wait_for(lambda: tab_a.session.episodes_saved >= 1, 20, "a round saved by tab A")
        assert tab_b.session.episodes_saved == 0 and not tab_b.session.recording
        wait_for(lambda: "**guest** in tank: **" in tab_b.demos.md.content
              and "**0** rounds" not in tab_b.demos.md.content, 10, "tab B to show tab A's round")
    finally:
        page_a.close()
        page_b.close()


def test_a_server_stopped_mid_training_stops_the_run_and_keeps_the_clone_it_was_replacing(make_app, tmp_path, capfd):
    from playground.clone_training import clone_path

    _generate(tmp_path / "demos", "tank", "gamedev")
    out = clone_path("gamedev", "tank")  # (the fixture's models folder)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(b"the earlier clone")  # any bytes: the run copies it aside and puts it back
    app = make_app("tank")
    page, tab = open_tab(app)
    try:
        name_player(tab, "gamedev")
        wait_for(lambda: not tab.demos.train_btn.disabled, 20, "Train enabled")
        tab.demos.start_training()
        run = tab.demos.training
        wait_for(lambda: run.stage in ("training", "evaluating"), 60, "the run to be under way")
    finally:
        page.close()
    app.close()  # what SIGTERM / Ctrl-C to `playground serve` runs
    assert not run.running and run.stage == "failed" and run._proc.poll() is not None
    assert out.read_bytes() == b"the earlier clone"
    assert "stopped the clone training of gamedev in tank" in capfd.readouterr().err
