"""Replay in the browser: record a short round, open its replay, scrub and play the timeline,
then "Play from here" against a bot and check the live match starts from that frame."""

from __future__ import annotations

import re

import pytest
from pgb import ServerProc, choose, gui_input, open_tab, wait_for

pytestmark = pytest.mark.browser


def _replay(server, cid) -> dict:
    return (server.tab(cid) or {}).get("replay") or {}


def _my_tank(render, seat: int = 1) -> tuple[float, float]:
    """The person's tank: seat 1 here (the server runs with --sides 1)."""
    t = render["tanks"][seat]
    return (round(float(t["x"]), 5), round(float(t["y"]), 5))


def _scrub(page, server, cid, seconds: float, attempts: int = 3) -> dict:
    """Type a time into the slider's box and wait for its frame to be drawn.

    Typed again if the frame never comes: just after a Pause, a slider position the server
    sent while still playing can reach the browser after the fill and overwrite the typed
    time before Enter (on a loaded machine; twice in CI). The server drew the frame it was
    given, which each miss prints."""
    frame = int(round(seconds * 60))
    box = gui_input(page, "Time (s)")
    for _ in range(attempts):
        box.fill(f"{seconds:g}")
        box.press("Enter")
        try:
            return wait_for(lambda: (r := _replay(server, cid)).get("drawn") == frame and r, 8, f"frame {frame} drawn")
        except AssertionError:
            r = _replay(server, cid)
            print(f"scrub to {seconds:g} s: frame {r.get('drawn')} drawn, not {frame} (box {box.input_value()!r},"
                  f" playing {r.get('playing')}): typing it again")
    raise AssertionError(f"frame {frame} never drawn after {attempts} tries: {_replay(server, cid).get('drawn')} is")


def _list_rounds(page, server, cid, target: int, attempts: int = 3) -> None:
    """Press *List recorded rounds* until the server has listed round #target: on a loaded
    machine a click can land while the folder is still opening and be lost."""
    button = page.get_by_role("button", name="List recorded rounds")
    for _ in range(attempts):
        before = _replay(server, cid)["listed"]["times"]
        button.click(no_wait_after=True)
        try:
            listed = wait_for(lambda: (l := _replay(server, cid)["listed"])["times"] > before and l, 10, "the listing")
        except AssertionError:
            print("List recorded rounds: click lost, pressing again")  # shown with -s or on failure
            continue  # the click never reached the server: press again
        assert any(r.startswith(f"#{target} ") for r in listed["rounds"]), f"round #{target} not listed: {listed}"
        return
    raise AssertionError(f"the server never listed the rounds after {attempts} clicks: {_replay(server, cid)['listed']}")


def test_record_replay_scrub_play_and_play_from_here(browser, tmp_path):
    data = tmp_path / "data"
    # --sides 1: the person plays seat 1 every round, so a seat-1 round is recorded, replayed and played on from
    s = ServerProc(tmp_path / "t.sqlite3", "--opponent", "random", "--sides", "1", "--round-seconds", "3", "--best-of", "9",
                   "--countdown", "1.5", "--result-seconds", "0.5", env={"XDG_DATA_HOME": str(data)})
    try:
        page, cid = open_tab(browser, s)
        # record one round while driving (W held, a turn in the middle)
        gui_input(page, "Record demos").check()
        wait_for(lambda: s.tab(cid)["session"]["recording"], 15, "recording on")
        page.evaluate("document.activeElement && document.activeElement.blur()")  # keys to the pilot, not the checkbox
        start = s.tab(cid)["session"]["round"]
        # on a busy machine a round may have begun (and been recorded, keys up) between the
        # check and reading ``start``: the round to replay is the one saved after this point,
        # counted once every earlier round is on disk
        ready = wait_for(lambda: (x := s.tab(cid)["session"])["round"] > start and x["phase"] == "countdown"
                         and x["commits_pending"] == 0 and x, 20, "the next (recorded) round's countdown")
        target = ready["episodes_saved"]
        page.keyboard.down("w")
        wait_for(lambda: s.tab(cid)["session"]["step"] > 60, 20, "a second of play")
        page.keyboard.down("a")
        wait_for(lambda: s.tab(cid)["session"]["step"] > 100, 20, "more play")
        page.keyboard.up("a")
        wait_for(lambda: s.tab(cid)["session"]["episodes_saved"] > target, 30, "the round to be saved")
        page.keyboard.up("w")
        gui_input(page, "Record demos").uncheck()

        # open its replay
        page.get_by_text("Replay", exact=True).first.click(no_wait_after=True)  # open the folder
        _list_rounds(page, s, cid, target)
        rounds = gui_input(page, "Replay round")
        # the newest round is preselected: that is #target unless a later round got saved too
        wait_for(lambda: re.match(r"#\d+ ", rounds.input_value()) or (rounds.input_value(), _replay(s, cid)["listed"]),
                 15, "the browser to show the listed rounds")
        if not rounds.input_value().startswith(f"#{target} "):
            rounds.click()
            page.get_by_role("option", name=re.compile(rf"^#{target} ")).click(timeout=10_000, no_wait_after=True)
            wait_for(lambda: rounds.input_value().startswith(f"#{target} "), 10, f"round #{target} chosen")
        page.get_by_role("button", name="Open replay").click(no_wait_after=True)
        r = wait_for(lambda: (r := _replay(s, cid)).get("showing") and r.get("drawn") == 0 and r, 20, "the replay open")
        assert r["episode"] == target and r["frames"] > 60 and r["seat"] == 1
        dur = (r["frames"] - 1) / 60  # the rival may end the round early: scrub within it
        # whole tenths: a time such as 1.85 s is drawn at frame 111, which the HUD may print as 1.8
        at = [round(f * dur, 1) for f in (0.9, 0.5, 0.25)]
        wait_for(lambda: s.tab(cid)["session"]["paused"], 5, "the live match to pause under the replay")
        page.get_by_text("REPLAY").first.wait_for(timeout=10_000)
        start_pos = _my_tank(r["render"])

        # scrub: the drawn frame, the tank and the HUD clock follow
        late = _scrub(page, s, cid, at[0])
        assert _my_tank(late["render"]) != start_pos
        page.get_by_text(f"0:{at[0]:04.1f} /").first.wait_for(timeout=10_000)
        mid = _scrub(page, s, cid, at[1])
        assert _my_tank(mid["render"]) not in (start_pos, _my_tank(late["render"]))
        page.get_by_text(f"0:{at[1]:04.1f} /").first.wait_for(timeout=10_000)

        # play at 2x from the middle, then pause: the frame moved on
        page.get_by_role("button", name="2×").click(no_wait_after=True)
        page.get_by_role("button", name="▶ Play", exact=True).click(no_wait_after=True)
        wait_for(lambda: _replay(s, cid).get("drawn", 0) > int(round(at[1] * 60)) + 10, 15, "playback to advance")
        page.get_by_role("button", name="▮▮ Pause", exact=True).click(no_wait_after=True)
        wait_for(lambda: not _replay(s, cid).get("playing"), 10, "playback paused")
        r = _scrub(page, s, cid, at[2])
        want, k = _my_tank(r["render"]), int(round(at[2] * 60))

        # play from here against heuristic:2: the live match starts at that exact state
        gui_input(page, "Record demos").check()  # on, but a branched round is not recorded: no REC on the HUD
        wait_for(lambda: s.tab(cid)["session"]["recording"], 15, "recording on")
        choose(page, "Play from here vs", "heuristic:2")
        page.get_by_role("button", name="Play from here", exact=True).click(no_wait_after=True)
        # the loop applies the branch within a tick; the panel hides the replay just after
        t = wait_for(lambda: (t := s.tab(cid))["session"]["branched"] and t["replay"]["branch_step"] is not None
                     and not t["replay"]["showing"] and t, 15, "the branch")
        assert t["replay"]["branch_step"] == k and not t["replay"]["showing"]
        sess = t["session"]
        assert sess["seats"][0]["name"] == "heuristic:2" and sess["mine"] == 1 and not sess["paused"]
        assert sess["phase"] == "countdown"  # 1.5 s of it, with the world frozen
        assert sess["step"] == k and _my_tank(t["render"]) == want, "the live match starts at the replayed frame"
        page.evaluate("document.activeElement && document.activeElement.blur()")
        page.keyboard.down("w")
        wait_for(lambda: s.tab(cid)["session"]["step"] > k + 30, 20, "the live match to go on from the branch")
        page.keyboard.up("w")
        after = s.tab(cid)
        assert after["session"]["branched"] and after["session"]["time_left"] < 3.0 - (k + 30) / 60
        assert _my_tank(after["render"]) != want
        hud = page.get_by_text("from replay").first
        hud.wait_for(timeout=10_000)
        assert "REC" not in hud.text_content(), hud.text_content()
        assert s.tab(cid)["session"]["episodes_saved"] == target + 1  # the branch was not recorded
        # "Back to my match" leaves the branch for ordinary, tallied rounds against my own opponent
        page.get_by_role("button", name="Back to my match").click(no_wait_after=True)
        wait_for(lambda: not (x := s.tab(cid)["session"])["branched"] and x["opponent"] == "random", 15, "my match back")
        page.get_by_text("Back to your match").first.wait_for(timeout=10_000)
        # another arena: the tank listing is stale, so it goes (opening it would move the match back)
        choose(page, "Arena", "sumo")
        wait_for(lambda: s.tab(cid)["session"]["arena"] == "sumo", 15, "the sumo arena")
        wait_for(lambda: gui_input(page, "Replay round").input_value() == "(none)", 10, "the listing cleared")
        page.close()
    finally:
        s.stop()
