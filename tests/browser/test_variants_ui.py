"""End to end: the arena variants in the browser (tank-stationary, soccer-sudden-death).

One server, one tab, picked through the Arena dropdown: the tank that stays put while its
turret turns, then soccer's overtime on the HUD. Assertions read the simulation and the
page's text, never pixels; every wait is bounded.
"""

from __future__ import annotations

import math
import re
import time

import pytest

from pgb import ServerProc, choose, open_tab, wait_for

pytestmark = pytest.mark.browser

OVERTIME_LINE = re.compile(r"OVERTIME, next goal wins · \d+:\d\d\.\d left")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("pgv")
    # short rounds, so soccer's full time (and its overtime, as long again) comes quickly;
    # best of 9, so a round's end is a round result, not the match's
    s = ServerProc(root / "tallies.sqlite3", "--opponent", "random", "--round-seconds", "2.5", "--best-of", "9",
                   "--countdown", "0.3", "--result-seconds", "1.0", env={"XDG_DATA_HOME": str(root / "data")})
    yield s
    s.stop()


def _blur(page) -> None:
    """Keyboard focus off the Arena dropdown: a key no binding takes (W in tank-stationary)
    would otherwise type into it, open it, and keep the game keys from driving."""
    page.evaluate("() => { if (document.activeElement) document.activeElement.blur(); }")


def _playing(server: ServerProc, cid: int, min_time_left: float):
    def ok():
        t = server.tab(cid)
        s = t["session"]
        return t if s["phase"] == "playing" and not s["paused"] and s["time_left"] >= min_time_left else None

    return wait_for(ok, 20, "a round in play with time left")


def _turned(a: float, b: float) -> float:
    return abs((b - a + math.pi) % (2 * math.pi) - math.pi)


def test_stationary_tank_turns_its_turret_only_and_sudden_death_shows_overtime(browser, server):
    from playground.store import Store

    page, cid = open_tab(browser, server)
    try:
        # --- tank-stationary: Q/E and Space only; the hull never moves
        page.get_by_text("move up").first.wait_for(timeout=30_000)  # the plain tank's help, before the switch
        choose(page, "Arena", "tank-stationary")
        wait_for(lambda: server.tab(cid)["session"]["arena"] == "tank-stationary", 10, "the tank-stationary arena")
        # the Controls help follows: the plain tank's W / A / S / D rows go (the turret's rows are in both)
        wait_for(lambda: page.get_by_text("move up").count() == 0, 10, "the Controls help to drop the move keys")
        page.get_by_text("turret left (ccw)").first.wait_for(timeout=10_000)
        assert "heuristic:3" in server.tab(cid)["opponent_options"]
        _blur(page)

        wait_for(lambda: len(server.tab(cid)["pilot"]["controls"]) == 2, 10,
                 "the pilot's controls to be turret and fire only (no move axes)")
        t = _playing(server, cid, 1.6)
        me = t["seat"]  # my tank (the seats swap each round)
        rnd, tick0, (x0, y0) = t["session"]["round"], t["session"]["ticks"], (t["render"]["tanks"][me]["x"], t["render"]["tanks"][me]["y"])
        turret0 = t["render"]["tanks"][me]["turret"]
        page.keyboard.down("w")  # drives the plain tank 4 m/s: 2 m in the half second below
        try:
            time.sleep(0.5)
            t = server.tab(cid)
        finally:
            page.keyboard.up("w")
        if t["session"]["round"] == rnd:  # (a round that ended meanwhile put the tanks back on their spots)
            assert t["session"]["ticks"] - tick0 >= 10, "the loop must have run while W was held"
            tk = t["render"]["tanks"][me]
            assert math.dist((tk["x"], tk["y"]), (x0, y0)) < 1e-6, f"W moved the stationary tank: {(x0, y0)} -> {tk}"
            assert _turned(turret0, tk["turret"]) < 1e-6, "W turned the turret"

        t = _playing(server, cid, 1.2)
        me = t["seat"]
        rnd, tk0 = t["session"]["round"], t["render"]["tanks"][me]
        page.keyboard.down("q")
        try:
            t = wait_for(lambda: (lambda t: t if t["session"]["round"] != rnd or
                                  _turned(tk0["turret"], t["render"]["tanks"][me]["turret"]) > 0.3 else None)(server.tab(cid)),
                         3, "Q to turn my turret")
            assert t["session"]["round"] == rnd, "the round ended before Q turned the turret"
            assert t["pilot"]["held"] == ["KeyQ"] and t["pilot"]["controls"][0] == 1.0, t["pilot"]
            tk = t["render"]["tanks"][me]
            assert (tk["x"], tk["y"]) == (tk0["x"], tk0["y"]), "turning the turret moved the hull"
        finally:
            page.keyboard.up("q")

        t = _playing(server, cid, 1.0)
        start_tick, me = t["session"]["ticks"], t["seat"]
        page.keyboard.down("Space")
        try:
            wait_for(lambda: any(k == "shot" and seat == me and tick > start_tick
                                 for tick, k, seat in server.tab(cid)["recent_events"]), 3, "a shot from my tank")
        finally:
            page.keyboard.up("Space")

        # --- soccer-sudden-death: level at full time, the HUD says overtime; decided, it no longer does
        choose(page, "Arena", "soccer-sudden-death")
        wait_for(lambda: server.tab(cid)["session"]["arena"] == "soccer-sudden-death", 10, "the soccer-sudden-death arena")
        _blur(page)
        hud = page.locator("#arena-hud")
        text = wait_for(lambda: (h := hud.text_content() or "") and OVERTIME_LINE.search(h) and h, 20,
                        "the overtime line on the HUD")
        snap = server.tab(cid)["session"]
        if snap["phase"] == "playing":  # (else the overtime already ended; the page showed it a moment ago)
            assert snap["time_left"] == 0.0 and snap["overtime_left"] is not None, snap
            assert snap["score"][0] == snap["score"][1], f"overtime with the goals not level: {snap['score']} / {text!r}"
        recorded = snap["rounds_recorded"]
        # the overtime round ends (a goal, or the cap): its result is on screen without "next goal wins"
        text = wait_for(lambda: (h := hud.text_content() or "") and "after overtime" in h and h, 15,
                        "the HUD after the overtime")
        assert "next goal wins" not in text, text
        snap = wait_for(lambda: (s := server.tab(cid)["session"])["rounds_recorded"] > recorded and s, 15,
                        "the overtime round to be recorded")
        assert snap["round_results"] and snap["match_winner"] is None, snap
        with Store(server.db) as store:
            tally = store.tally("guest", "soccer-sudden-death", "random", conditions=snap["conditions"])
        assert tally.games >= 1 and tally.wins + tally.draws + tally.losses == tally.games, tally
    finally:
        page.close()
