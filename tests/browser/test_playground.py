"""End to end: Debian Chromium drives the real playground server; assertions read the simulation.

Everything waits with a bound (``wait_for``); nothing compares pixels.
"""

from __future__ import annotations

import math
import time

import pytest

from pgb import REPO, ServerProc, choose, gui_input, open_tab, wait_for

pytestmark = pytest.mark.browser


def _playing(server: ServerProc, cid: int, min_time_left: float = 2.5):
    def ok():
        t = server.tab(cid)
        s = t["session"]
        return t if s["phase"] == "playing" and not s["paused"] and s["time_left"] >= min_time_left else None

    return wait_for(ok, 20, "a round in play with time left")


def _tank(t: dict, seat: int = 0) -> tuple[float, float]:
    tk = t["render"]["tanks"][seat]
    return tk["x"], tk["y"]


def _up(t: dict, seat: int) -> float:
    """How far ``seat``'s tank is up the screen of that seat (egocentric: seat 1 sees the arena turned)."""
    return _tank(t, seat)[1] if seat == 0 else -_tank(t, seat)[1]


def _theirs(session: dict) -> dict:
    """The other side's seat in a tab's session snapshot (the person's seat swaps each round)."""
    return session["seats"][1 - session["mine"]]


def test_page_loads_and_pilot_connects(tab, server):
    page, cid = tab
    t = server.tab(cid)
    assert t["pilot"]["connected"]
    assert t["session"]["arena"] == "tank"
    assert t["session"]["seats"][0]["kind"] == "pilot"
    # this Chromium renders WebGL with SwiftShader: --lighting auto gives the tab simple lighting
    t = wait_for(lambda: (lambda t: t["lighting"] and t)(server.tab(cid)), 10, "the tab's lighting")
    assert "SwiftShader" in t["pilot"]["renderer"] and t["lighting"] == "simple", (t["pilot"]["renderer"], t["lighting"])
    # the server re-sends the script when the stream is slow to come up: the same config
    # again keeps the open socket (a reconnect would drop the held keys for nothing)
    page.evaluate("window.__pgWs = window.__arenaPilot.ws; window.__arenaPilot.configure(window.__arenaPilot.cfg)")
    assert page.evaluate("window.__arenaPilot.ws === window.__pgWs && window.__pgWs.readyState === 1")
    page.evaluate("window.__pgCfg = window.__arenaPilot.cfg;"
                  "window.__arenaPilot.configure(Object.assign({}, window.__pgCfg, {token: 'stale'}))")
    assert page.evaluate("window.__arenaPilot.ws !== window.__pgWs"), "another token opens another socket"
    page.evaluate("window.__arenaPilot.configure(window.__pgCfg)")  # back to the real token
    wait_for(lambda: page.evaluate("window.__arenaPilot.connected") and server.tab(cid)["pilot"]["connected"], 15,
             "the pilot to reconnect with its own token")
    page.get_by_text("Controls").first.wait_for(timeout=30_000)  # the first page of a run waits on a cold server
    # the HUD floats over the arena (it never scrolls away with the panel), the panel copy
    # hidden while the overlay is live; the clock in it runs
    hud = page.locator("#arena-hud")
    wait_for(lambda: "rounds won: you" in (hud.text_content() or ""), 10, "the HUD over the arena")
    box = hud.bounding_box()
    canvas = page.evaluate("(() => { const r = [...document.querySelectorAll('canvas')]"
                           ".map(c => c.getBoundingClientRect()).sort((a, b) => b.width * b.height - a.width * a.height)[0];"
                           " return [r.left, r.top, r.right, r.bottom]; })()")
    assert canvas[0] <= box["x"] and box["x"] + box["width"] <= canvas[2] and box["y"] < canvas[1] + 40, (box, canvas)
    # (the panel copy shown while the stream was down hides once the reconnect has reached the page)
    wait_for(lambda: page.get_by_text("rounds won: you").count() == 1, 10, "one HUD on screen, not two")
    first = hud.text_content()
    wait_for(lambda: hud.text_content() != first, 5, "the HUD to update")
    # its box does not narrow when a line gets shorter (a notice gone, the clock's digits): its edge would jump.
    # (three HUD messages as the stream delivers them, in one script: no server update comes between)
    widths = page.evaluate("""(() => {
        const P = window.__arenaPilot, el = document.getElementById('arena-hud');
        P.hudMax = null;  // as in a window of a new size, where the box is measured afresh
        const show = md => { P.ws.onmessage({data: JSON.stringify({t: 'hud', md: md})}); return el.getBoundingClientRect().width; };
        return [show('short'), show('a much longer line than any the HUD has shown, as a notice can be'), show('short')];
    })()""")
    assert widths[1] > widths[0] and widths[2] == widths[1], widths
    # _italic_ lines whose names hold underscores (every shipped bot's file) are italic, with no stray marks
    html = page.evaluate("""(() => {
        const P = window.__arenaPilot, el = document.getElementById('arena-hud');
        const show = md => { P.ws.onmessage({data: JSON.stringify({t: 'hud', md: md})}); return el.innerHTML; };
        return [show('_next round: Tank DQN (tank_dqn.safetensors), in a new match_'), show('vs my_bot_v2.py: 3 HP'),
                show('_a_ and _b_')];
    })()""")
    assert html[2] == "<div><i>a</i> and <i>b</i></div>", html  # two spans stay two
    assert html[0] == "<div><i>next round: Tank DQN (tank_dqn.safetensors), in a new match</i></div>", html
    assert html[1] == "<div>vs my_bot_v2.py: 3 HP</div>", html
    # the loop runs at 60 Hz on the server
    # (2 s, with wide bounds: a loaded machine's loop drops late ticks, yet 60 Hz paced is
    # far from both a stalled loop and a free-running one's thousands)
    t0, ticks0 = time.monotonic(), server.tab(cid)["session"]["ticks"]
    time.sleep(2.0)
    ticks1, t1 = server.tab(cid)["session"]["ticks"], time.monotonic()
    rate = (ticks1 - ticks0) / (t1 - t0)
    assert 30 <= rate <= 90, f"{rate:.1f} ticks/s"
    # the chase view puts the camera behind my tank, looking past it
    choose(page, "View", "chase")

    def chasing():
        t = server.tab(cid)
        cam, (x, y) = t["camera"], _tank(t, t["seat"])
        return cam is not None and math.dist(cam[3:5], (x, y)) < 6.0 and cam[2] > 1.0

    wait_for(chasing, 10, "the chase camera on my tank")


def test_holding_w_moves_my_tank_and_release_stops_it(tab, server):
    page, cid = tab
    time.sleep(3.2)  # past the initial top-view aiming window, so the camera is settled
    t = _playing(server, cid, 3.0)
    me = t["seat"]  # (the person's rounds alternate seats)
    assert me == t["session"]["mine"]
    x0, y0 = _tank(t, me)[0], _up(t, me)
    cam0 = t["camera"]
    rnd = t["session"]["round"]
    page.keyboard.down("w")
    try:
        t = wait_for(lambda: (lambda t: t if _up(t, me) - y0 > 1.0 else None)(server.tab(cid)), 3, "my tank to move up")
        assert t["pilot"]["held"] == ["KeyW"]
        assert t["session"]["round"] == rnd
        assert abs(_tank(t, me)[0] - x0) < 0.2  # straight up, no sideways drift
        assert t["camera"] == pytest.approx(cam0, abs=1e-3), "pilot keys must not move viser's camera"
    finally:
        page.keyboard.up("w")
    wait_for(lambda: server.tab(cid)["pilot"]["held"] == [], 3, "the release to arrive")
    time.sleep(0.1)
    a = server.tab(cid)
    time.sleep(0.4)
    b = server.tab(cid)
    if a["session"]["round"] == b["session"]["round"] and b["session"]["phase"] == "playing":
        assert math.dist(_tank(a, me), _tank(b, me)) < 1e-6, "the tank must stop when the key is released"
    assert b["pilot"]["controls"] == [0.0, 0.0, 0.0, 0.0]


def test_visers_software_webgl_notice_closes_by_itself(tab, server):
    # this Chromium renders WebGL in software: viser's notice says so, and never closed, over the arena's corner
    page, cid = tab
    wait_for(lambda: page.evaluate("window.__arenaPilot.webglNoticeClosed === true")
             and page.get_by_text("Software WebGL rendering detected").count() == 0, 40, "the notice to close by itself")


def test_space_fires(tab, server):
    page, cid = tab
    t = _playing(server, cid, 2.0)
    start_tick, me = t["session"]["ticks"], t["seat"]
    page.keyboard.down("Space")
    try:
        wait_for(
            lambda: any(k == "shot" and seat == me and tick > start_tick for tick, k, seat in server.tab(cid)["recent_events"]),
            3, "a shot from my tank",
        )
    finally:
        page.keyboard.up("Space")


def test_short_round_plays_to_the_end_and_tally_increments(tab, server):
    from playground.store import Store

    page, cid = tab
    name = f"wasd q e {cid}"  # pilot keys typed into a GUI field type, they do not drive
    box = gui_input(page, "Player name")
    box.fill("")
    box.type(name)
    box.press("Enter")
    wait_for(lambda: server.tab(cid)["session"]["player"] == name, 5, "the player name")
    assert server.tab(cid)["pilot"]["events_received"] == 0
    # a round starting now is played under the new name; wait for one to end
    # the name applies to the round in progress too: wait for the next one to be recorded
    before = server.tab(cid)["session"]["rounds_recorded"]
    wait_for(lambda: server.tab(cid)["session"]["rounds_recorded"] >= before + 1, 15, "a round to be recorded")
    store = Store(server.db)
    try:  # (this server's short rounds are tallied apart: under its conditions)
        tally = store.tally(name, "tank", "random", conditions=server.tab(cid)["session"]["conditions"])
    finally:
        store.close()
    assert tally.games + tally.abandoned >= 1
    assert tally.games >= 1
    page.get_by_text(f"{name} in tank").first.wait_for(timeout=10_000)  # the tallies panel shows it
    # and the running-score plot draws inside its axis, for the opponent it names
    plot = wait_for(lambda: (p := server.tab(cid)["score_plot"])["x"][0] >= 1 and p, 10, "the score plot")  # x: game 1, 2, ...
    lo, hi = plot["y_range"]
    assert all(lo <= v <= hi for v in plot["y"]) and plot["title"].endswith("vs random"), plot


def test_by_default_the_first_round_waits_for_my_first_key(browser, tmp_path):
    s = ServerProc(tmp_path / "wait.sqlite3", "--opponent", "heuristic:5", "--countdown", "0.3", wait_for_input=True)
    try:
        page, cid = open_tab(browser, s)
        page.get_by_text("Press a key to start").first.wait_for(timeout=10_000)
        ticks = s.tab(cid)["session"]["ticks"]
        time.sleep(2.0)  # heuristic:5 would have had time to hit an idle tank
        snap = s.tab(cid)["session"]
        assert snap["waiting"] and snap["step"] == 0 and snap["ticks"] == ticks and snap["rounds_recorded"] == 0
        page.keyboard.down("w")
        try:
            wait_for(lambda: s.tab(cid)["session"]["phase"] == "playing" and s.tab(cid)["session"]["step"] > 30, 15,
                     "the round to start on my key")
        finally:
            page.keyboard.up("w")
        assert not s.tab(cid)["session"]["waiting"]
        page.close()
    finally:
        s.stop()


def test_tally_survives_a_server_restart(browser, tmp_path):
    from playground.store import Store

    db = tmp_path / "restart.sqlite3"
    args = ("--opponent", "random", "--round-seconds", "1.5", "--best-of", "1", "--countdown", "0", "--result-seconds", "0.3")
    s1 = ServerProc(db, *args)
    try:
        old_page, cid = open_tab(browser, s1)
        wait_for(lambda: s1.tab(cid)["session"]["rounds_recorded"] >= 1, 15, "a round to be recorded")
    finally:
        s1.stop()
    offline = "(() => { const e = document.getElementById('arena-offline'); return !!e && e.style.display !== 'none'; })()"
    wait_for(lambda: old_page.evaluate(offline), 15, "the open page to say the server is gone")  # not a blank page
    with Store(db) as store:
        first = store.tally("guest", "tank", "random", conditions="time_limit=1.5")  # (its --round-seconds)
    assert first.games >= 1
    s2 = ServerProc(db, *args, port=s1.port)  # the same address: the open page finds it again
    try:
        wait_for(lambda: not old_page.evaluate(offline) and old_page.evaluate("window.__arenaPilot.connected"), 45,
                 "the open page to reconnect and drop the notice")
        old_page.close()
        page, cid = open_tab(browser, s2)
        page.get_by_text("guest in tank").first.wait_for(timeout=10_000)
        cell = page.locator("td", has_text="random").first
        cell.wait_for(timeout=10_000)
        row = cell.locator("xpath=..").inner_text().split("\t")  # opponent, W-D-L, score, 95% CI, last 10
        wins, draws, losses = (int(v) for v in row[1].strip().split("\u2011"))  # non-breaking hyphens
        assert wins + draws + losses >= first.games, row
        page.close()
    finally:
        s2.stop()


def test_two_tabs_play_independent_matches(browser, server):
    (pa, a), (pb, b) = open_tab(browser, server), open_tab(browser, server)
    try:
        assert a != b
        ta = _playing(server, a, 2.5)
        _playing(server, b, 0.5)
        sa_, sb_ = ta["seat"], server.tab(b)["seat"]
        ya = _up(ta, sa_)
        rb = server.tab(b)["session"]["round"]
        yb = _up(server.tab(b), sb_)
        pa.bring_to_front()
        pa.keyboard.down("w")
        try:
            wait_for(lambda: _up(server.tab(a), sa_) - ya > 1.0, 3, "tab A's tank to move")
            tb = server.tab(b)
            assert tb["pilot"]["held"] == []
            if tb["session"]["round"] == rb:
                assert abs(_up(tb, sb_) - yb) < 1e-6, "tab B's tank must not move with tab A's keys"
        finally:
            pa.keyboard.up("w")
        sa, sb = server.tab(a)["session"], server.tab(b)["session"]
        assert sa["ticks"] > 0 and sb["ticks"] > 0
        assert server.tab(a)["render"]["tanks"][1] != server.tab(b)["render"]["tanks"][1]  # different rounds/seeds
    finally:
        pa.close()
        pb.close()


def test_switching_opponent_takes_effect(tab, server):
    page, cid = tab
    assert server.tab(cid)["session"]["opponent"] == "random"
    _playing(server, cid, 2.0)  # in round 1's countdown nothing is played yet, and a pick takes the seat at once
    choose(page, "Opponent", "heuristic:5")
    # queued, or already applied when the round ended meanwhile (a busy machine is slow to look)
    wait_for(lambda: "heuristic:5" in (lambda x: (x["pending_opponent"], x["opponent"]))(server.tab(cid)["session"]), 15, "the switch to be queued")
    page.get_by_text("Opponent switch queued").first.wait_for(timeout=15_000)
    wait_for(lambda: server.tab(cid)["session"]["opponent"] == "heuristic:5", 15, "the next round to bring heuristic:5")
    assert _theirs(server.tab(cid)["session"]) == {"kind": "bot", "name": "heuristic:5"}
    # and at once, when asked
    gui_input(page, "Switch at once").check()
    wait_for(lambda: server.tab(cid)["switch_at_once"], 10, "the server to see Switch at once")
    choose(page, "Opponent", "heuristic:1")
    wait_for(lambda: server.tab(cid)["session"]["opponent"] == "heuristic:1", 15, "the immediate switch")
    assert server.tab(cid)["session"]["round"] == 1  # a new match against the new opponent


def test_corrupt_checkpoint_shows_an_error_and_the_match_carries_on(tab, server):
    page, cid = tab
    gui_input(page, "Switch at once").check()
    wait_for(lambda: server.tab(cid)["switch_at_once"], 10, "the server to see Switch at once")
    choose(page, "Opponent", "broken_tank.safetensors")
    page.get_by_text("Problem").first.wait_for(timeout=10_000)
    t0 = server.tab(cid)["session"]
    assert t0["opponent"] == "random"
    time.sleep(0.3)
    assert server.tab(cid)["session"]["ticks"] > t0["ticks"]


def test_shipped_checkpoint_is_an_opponent(tab, server):
    page, cid = tab
    gui_input(page, "Switch at once").check()
    wait_for(lambda: server.tab(cid)["switch_at_once"], 10, "the server to see Switch at once")
    choose(page, "Opponent", "Tank DQN (tank_dqn.safetensors)")  # (its friendly name, then its file)
    wait_for(lambda: server.tab(cid)["session"]["opponent"].endswith("tank_dqn.safetensors"), 15, "the DQN bot in seat 1")
    _playing(server, cid, 1.0)  # and the match goes on with it


def test_a_relative_opponent_path_opens_the_page_with_one_entry_for_that_bot(browser, tmp_path):
    # the Opponent list names a shipped bot static/bots/NAME, however it was spelled (here by its
    # absolute path): the same bot under a second label broke the page
    s = ServerProc(tmp_path / "rel.sqlite3", "--opponent", str(REPO / "static/bots/../bots/tank_dqn.safetensors"),
                   env={"XDG_DATA_HOME": str(tmp_path / "data")})
    try:
        page, cid = open_tab(browser, s)
        t = s.tab(cid)
        assert t["session"]["opponent"] == "static/bots/tank_dqn.safetensors"
        options = t["opponent_options"]
        assert options.count("Tank DQN (tank_dqn.safetensors)") == 1 and len(options) == len(set(options)), options
        page.close()
    finally:
        s.stop()


def test_a_checkpoint_written_while_a_tab_is_open_joins_its_opponent_list(browser, tmp_path):
    """`playground train ... ` finishing in a terminal beside the page: the bot is listed there,
    named in a notice, without a reload; a sumo bot is not offered in a tank tab."""
    import shutil

    models = tmp_path / "data" / "arena-playground" / "models"
    models.mkdir(parents=True)
    s = ServerProc(tmp_path / "watch.sqlite3", env={"XDG_DATA_HOME": str(tmp_path / "data")})
    try:
        page, cid = open_tab(browser, s)
        label = "Tank DQN (fresh_tank.safetensors)"  # (the copy keeps the shipped bot's friendly name)
        assert label not in s.tab(cid)["opponent_options"]
        shutil.copy(REPO / "static/bots/sumo_ppo.safetensors", models / "fresh_sumo.safetensors")
        shutil.copy(REPO / "static/bots/tank_dqn.safetensors", models / "fresh_tank.safetensors")
        wait_for(lambda: label in s.tab(cid)["opponent_options"], 20, "the new bot in the list")
        page.get_by_text("New in the Opponent list").first.wait_for(timeout=10_000)
        assert not any("fresh_sumo" in o for o in s.tab(cid)["opponent_options"])
        gui_input(page, "Switch at once").check()
        wait_for(lambda: s.tab(cid)["switch_at_once"], 10, "the server to see Switch at once")
        choose(page, "Opponent", label)
        wait_for(lambda: s.tab(cid)["session"]["opponent"].endswith("fresh_tank.safetensors"), 15, "the new bot in seat 1")
        page.close()
    finally:
        s.stop()


def test_python_bots_named_at_serve_are_listed_and_a_failing_one_is_replaced_with_a_notice(browser, tmp_path):
    # a bot written in Python: the example plays from the start; a broken one, picked from the
    # list, fails in its third decision, and the page says so while a built-in bot takes over
    broken = tmp_path / "broken_bot.py"
    broken.write_text("class Bot:\n    def __init__(self, arena):\n        self.n = 0\n"
                      "    def act(self, obs):\n        self.n += 1\n        return 0 if self.n < 3 else 1 / 0\n"
                      "make_bot = Bot\n")
    s = ServerProc(tmp_path / "py.sqlite3", "--arena", "sumo", "--opponent", "py:docs/examples/sumo_bot.py",
                   "--opponent", f"py:{broken}", env={"XDG_DATA_HOME": str(tmp_path / "data")})
    try:
        page, cid = open_tab(browser, s)
        t = s.tab(cid)
        assert t["session"]["opponent"] == f"py:{REPO / 'docs/examples/sumo_bot.py'}"
        assert {"sumo_bot.py", "broken_bot.py"} <= set(t["opponent_options"]), t["opponent_options"]
        gui_input(page, "Switch at once").check()
        wait_for(lambda: s.tab(cid)["switch_at_once"], 10, "the server to see Switch at once")
        choose(page, "Opponent", "broken_bot.py")
        page.get_by_text("Bot broken_bot.py failed").first.wait_for(timeout=15_000)
        assert page.get_by_text("act raised ZeroDivisionError").count() >= 1
        wait_for(lambda: s.tab(cid)["session"]["opponent"] == "heuristic:3", 10, "heuristic:3 in seat 1")
        wait_for(lambda: "broken_bot.py\", line 6, in act" in s.log_path.read_text(), 10, "the traceback in the terminal")
        choose(page, "Arena", "tank")  # the sumo bot plays only sumo, so tank does not list it
        wait_for(lambda: s.tab(cid)["session"]["arena"] == "tank", 10, "the tank arena")
        options = wait_for(lambda: (o := s.tab(cid)["opponent_options"]) and "sumo_bot.py" not in o and o, 10,
                           "the Opponent list for tank")
        assert "broken_bot.py" in options, options
        page.close()
    finally:
        s.stop()


def test_a_phone_gets_a_touch_pad_that_drives_and_the_arena_clear_of_hud_and_pad(browser, server):
    ctx = browser.new_context(viewport={"width": 390, "height": 844}, is_mobile=True, has_touch=True)
    page = ctx.new_page()
    try:
        page.goto(server.url, timeout=45_000)
        cid, = wait_for(lambda: page.evaluate("window.__arenaPilot && window.__arenaPilot.connected"
                                              " ? [window.__arenaPilot.cfg.client_id] : null"), 45, "pilot.js to connect")
        wait_for(lambda: (server.tab(cid) or {}).get("pilot", {}).get("small_screen"), 15, "the page to report a phone")
        # the HUD and the pad at least (the first report can come before the pad is laid out)
        wait_for(lambda: len((server.tab(cid)["pilot"]["view"] or {}).get("avoid") or []) >= 2, 15,
                 "the HUD and the pad as areas to avoid")
        up = page.locator('#arena-pad-move button[aria-label="move up"]')
        up.wait_for(timeout=10_000)
        assert page.locator("#arena-pad-act button").count() >= 1  # turret and fire buttons beside the cross
        up.dispatch_event("pointerdown")
        wait_for(lambda: "KeyW" in server.tab(cid)["pilot"]["held"], 5, "the pad's up button held as W")
        assert server.tab(cid)["pilot"]["controls"][1] == 1.0  # tank move_y
        # rolling the thumb from up onto right: up lets go, right takes over
        right = page.locator('#arena-pad-move button[aria-label="move right"]')
        up.dispatch_event("pointerleave", {"pointerType": "touch"})
        right.dispatch_event("pointerenter", {"pointerType": "touch"})
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == ["KeyD"], 5, "the roll to right")
        right.dispatch_event("pointerup", {"pointerType": "touch"})
        # a corner holds two directions: up and left at once
        corner = page.locator('#arena-pad-move button[aria-label="move up + move left"]')
        corner.dispatch_event("pointerdown", {"pointerType": "touch"})
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == ["KeyA", "KeyW"], 5, "the diagonal")
        up.dispatch_event("pointerdown", {"pointerType": "touch"})  # a second finger on up, then the corner lifts
        corner.dispatch_event("pointerup", {"pointerType": "touch"})
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == ["KeyW"], 5, "up still held by the other finger")
        up.dispatch_event("pointerup", {"pointerType": "touch"})
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == [], 5, "every pad button released")
        # the page loses focus (another app) while up is held: everything lets go, and up works after
        up.dispatch_event("pointerdown", {"pointerType": "touch"})
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == ["KeyW"], 5, "up held")
        page.evaluate("window.dispatchEvent(new Event('blur'))")
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == [], 5, "all released on blur")
        up.dispatch_event("pointerdown", {"pointerType": "touch"})
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == ["KeyW"], 5, "up pressed again after the blur")
        up.dispatch_event("pointerup", {"pointerType": "touch"})
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == [], 5, "and released")
        # a bot driving my seat adds a button to hold for the takeover (T on a keyboard)
        assert server.command(client=cid, op="assist", spec="heuristic:1")["ok"]  # (the panel is folded on a phone)
        take = page.locator('#arena-pad-act button[aria-label="take over (hold)"]')
        take.wait_for(timeout=15_000)
        take.dispatch_event("pointerdown", {"pointerType": "touch"})
        wait_for(lambda: "KeyT" in server.tab(cid)["pilot"]["held"], 5, "the takeover key held")
        take.dispatch_event("pointerup", {"pointerType": "touch"})
        # viser's bottom sheet starts expanded over the arena: pilot.js folds it once
        sheet_height = wait_for(lambda: page.evaluate("""() => {
            const p = [...document.querySelectorAll('.mantine-Paper-root')].find(e =>
                getComputedStyle(e).position === 'fixed' && Math.abs(e.getBoundingClientRect().bottom - innerHeight) < 2);
            return p && p.getBoundingClientRect().height < 80 ? p.getBoundingClientRect().height : null; }"""),
            15, "the bottom sheet folded")
        assert sheet_height > 0
        # opening the sheet (its bar) hides the pad and most of the arena: the match waits until it is folded again
        assert not server.tab(cid)["session"]["paused"]
        bar = """() => { const p = [...document.querySelectorAll('.mantine-Paper-root')].find(e =>
            getComputedStyle(e).position === 'fixed' && Math.abs(e.getBoundingClientRect().bottom - innerHeight) < 2);
            const d = [...p.querySelectorAll('div')].find(e => getComputedStyle(e).cursor === 'pointer'); d.click(); }"""
        page.evaluate(bar)
        wait_for(lambda: server.tab(cid)["pilot"]["sheet_open"] and server.tab(cid)["session"]["paused"], 10,
                 "the open sheet to pause the match")
        page.evaluate(bar)
        wait_for(lambda: not server.tab(cid)["pilot"]["sheet_open"] and not server.tab(cid)["session"]["paused"], 10,
                 "the folded sheet to let the match play on")
    finally:
        ctx.close()


def test_arena_switch_brings_its_key_map(tab, server):
    page, cid = tab
    choose(page, "Arena", "sumo")
    wait_for(lambda: server.tab(cid)["session"]["arena"] == "sumo", 10, "the sumo arena")
    page.get_by_text("push right").first.wait_for(timeout=10_000)  # the controls panel follows
    t = _playing(server, cid, 1.5)
    x0 = t["render"]["balls"][0]["x"]
    page.keyboard.down("d")
    try:
        wait_for(lambda: server.tab(cid)["render"]["balls"][0]["x"] - x0 > 0.3, 4, "my sumo ball to roll right")
    finally:
        page.keyboard.up("d")


def test_arena_switch_away_from_a_checkpoint_bot_keeps_the_fallback_it_shows(tab, server):
    """A tank checkpoint cannot play sumo: the server falls back to heuristic:3, and relisting
    the Opponent dropdown for sumo must not be taken as a pick of its first entry."""
    page, cid = tab
    gui_input(page, "Switch at once").check()
    wait_for(lambda: server.tab(cid)["switch_at_once"], 10, "the server to see Switch at once")
    choose(page, "Opponent", "Tank DQN (tank_dqn.safetensors)")  # (its friendly name, then its file)
    wait_for(lambda: server.tab(cid)["session"]["opponent"].endswith("tank_dqn.safetensors"), 15, "the DQN bot in seat 1")
    gui_input(page, "Switch at once").uncheck()  # a spurious pick would now be queued for the next round
    wait_for(lambda: not server.tab(cid)["switch_at_once"], 10, "the server to see Switch at once off")
    choose(page, "Arena", "sumo")
    wait_for(lambda: server.tab(cid)["session"]["arena"] == "sumo", 10, "the sumo arena")
    opp = gui_input(page, "Opponent")
    wait_for(lambda: opp.input_value() == "heuristic:3", 10, "the dropdown to show the fallback")
    time.sleep(0.5)  # any spurious pick would have reached the loop by now
    sess = server.tab(cid)["session"]
    assert sess["opponent"] == "heuristic:3" and sess["pending_opponent"] is None, sess


def test_join_code_puts_a_second_tab_in_the_other_seat(browser, server):
    (pa, a), (pb, b) = open_tab(browser, server), open_tab(browser, server)
    pc = None
    try:
        code = server.tab(a)["code"]
        pb.get_by_text("Play a friend").first.click(no_wait_after=True)  # open the folder
        # typing the code's last character joins (no Enter, no button: viser sends no Enter)
        gui_input(pb, "Join code").press_sequentially(code.lower(), delay=50)
        wait_for(lambda: _theirs(server.tab(a)["session"])["kind"] == "pilot", 10, "tab B in A's match")
        wait_for(lambda: server.tab(b)["seat"] == 1 - server.tab(a)["session"]["mine"], 5, "tab B in the other seat")
        assert not server.tab(b)["watching_own"]
        # the joined tab no longer offers its own code (it leads nowhere while away); the host sees who joined
        pb.get_by_text(f"You are playing in match {code}").first.wait_for(timeout=10_000)
        assert pb.get_by_text(f"Your join code: {server.tab(b)['code']}").count() == 0
        pa.get_by_text("Play a friend").first.click(no_wait_after=True)
        pa.get_by_text("A friend (guest) is in your match").first.wait_for(timeout=10_000)
        t = _playing(server, a, 2.0)
        seat_b = 1 - t["session"]["mine"]
        y0 = _up(t, seat_b)
        pb.bring_to_front()
        pb.keyboard.down("w")  # egocentric: "up" for seat 1 is world -y
        try:
            wait_for(lambda: _up(server.tab(a), seat_b) - y0 > 0.8, 4, "B's tank to move toward A's")
        finally:
            pb.keyboard.up("w")
        # a third tab is told the match is full, and nothing changes
        pc, c = open_tab(browser, server)
        pc.get_by_text("Play a friend").first.click(no_wait_after=True)
        gui_input(pc, "Join code").fill(code)
        pc.get_by_text("That match is full").first.wait_for(timeout=10_000)
        # the notice closes after 4 s: wait for that, so the button's own notice is a new one (not two at once)
        wait_for(lambda: pc.get_by_text("That match is full").count() == 0, 15, "the first notice to close")
        pc.get_by_role("button", name="Join match").click(no_wait_after=True)  # the button tries again
        pc.get_by_text("That match is full").first.wait_for(timeout=10_000)
        assert server.tab(c)["seat"] == server.tab(c)["session"]["mine"]  # in its own match
        assert _theirs(server.tab(a)["session"])["kind"] == "pilot"
        # while B sits there, A picking a bot is refused (it would unseat B without a word)
        choose(pa, "Opponent", "heuristic:2", done=lambda: pa.get_by_text("A friend is in your match").count() > 0)
        time.sleep(0.5)
        assert _theirs(server.tab(a)["session"])["kind"] == "pilot" and server.tab(a)["session"]["pending_opponent"] is None
                # B leaves: A's own bot takes seat 1 back, and B is back in its own match
        pb.get_by_role("button", name="Leave match").click(no_wait_after=True)
        wait_for(lambda: _theirs(server.tab(a)["session"])["kind"] == "bot", 10, "a bot back in A's match")
        assert _theirs(server.tab(a)["session"])["name"] == "random"  # the bot A played before
        assert server.tab(b)["seat"] == server.tab(b)["session"]["mine"] and server.tab(b)["watching_own"]
    finally:
        for p in (pa, pb, pc):
            if p is not None:
                p.close()


def test_spectate_bot_vs_bot_at_4x(tab, server):
    page, cid = tab
    page.get_by_text("Spectate").first.click(no_wait_after=True)  # open the folder
    page.get_by_role("button", name="Watch bot vs bot").click(no_wait_after=True)
    wait_for(lambda: server.tab(cid)["session"]["spectating"], 10, "spectating")
    page.get_by_role("button", name="4×").click(no_wait_after=True)
    wait_for(lambda: server.tab(cid)["session"]["speed"] == 4, 10, "4x speed")
    # the buttons show no pick of their own: the group's label says the one in force
    wait_for(lambda: "Speed: 4×" in page.evaluate("document.body.innerText"), 10, "the speed label")
    s0, t0 = server.tab(cid)["session"]["ticks"], time.monotonic()
    time.sleep(2.0)
    rate = (server.tab(cid)["session"]["ticks"] - s0) / (time.monotonic() - t0)
    assert rate > 120, f"{rate:.0f} physics ticks/s at 4x (twice 1x at least, on a loaded machine)"
    page.get_by_role("button", name="Take my seat back").click(no_wait_after=True)
    wait_for(lambda: not server.tab(cid)["session"]["spectating"], 10, "my seat back")
    page.get_by_role("button", name="2×").click(no_wait_after=True)  # picked before watching: Watch uses it
    time.sleep(0.5)
    page.get_by_role("button", name="Watch bot vs bot").click(no_wait_after=True)
    wait_for(lambda: server.tab(cid)["session"]["spectating"] and server.tab(cid)["session"]["speed"] == 2, 10,
             "watching at the 2x picked before")


def test_closing_a_tab_mid_round_records_abandoned(browser, server):
    from playground.store import Store

    page, cid = open_tab(browser, server)
    name = f"leaver{cid}"
    box = gui_input(page, "Player name")
    box.fill(name)
    box.press("Enter")
    wait_for(lambda: server.tab(cid)["session"]["player"] == name, 5, "the player name")
    wait_for(lambda: (lambda s: s["phase"] == "playing" and s["step"] > 20)(server.tab(cid)["session"]), 15, "a round under way")
    conditions = server.tab(cid)["session"]["conditions"]  # (this server's 5 s rounds are tallied apart)
    # paused, the round is still under way however long the close takes (5 s rounds here)
    server.command(client=cid, op="pause", on="1")
    wait_for(lambda: (lambda s: s["phase"] == "playing" and s["paused"])(server.tab(cid)["session"]), 5, "the pause")
    page.close()
    wait_for(lambda: server.tab(cid) is None, 10, "the server to see the tab go")

    def tally():  # the tab leaves the list before its session writes the abandoned round
        with Store(server.db) as store:
            return store.tally(name, "tank", "random", conditions=conditions)

    t = wait_for(lambda: (lambda t: t.abandoned and t)(tally()), 15, "the abandoned round in the store")
    assert t.abandoned == 1


def test_pause_and_rematch_buttons(tab, server):
    page, cid = tab
    _playing(server, cid, 1.0)
    page.get_by_role("button", name="Pause").click(no_wait_after=True)
    wait_for(lambda: server.tab(cid)["session"]["paused"], 5, "the pause")
    step = server.tab(cid)["session"]["step"]
    time.sleep(0.3)
    assert server.tab(cid)["session"]["step"] == step
    page.get_by_text("PAUSED — press Resume").first.wait_for(timeout=10_000)
    page.get_by_role("button", name="Resume").click(no_wait_after=True)  # the same button, relabelled
    wait_for(lambda: not server.tab(cid)["session"]["paused"], 5, "play to resume")
    page.get_by_role("button", name="Pause").wait_for(timeout=10_000)
    page.get_by_role("button", name="Pause").click(no_wait_after=True)
    wait_for(lambda: server.tab(cid)["session"]["paused"], 5, "the pause again")
    page.get_by_role("button", name="Rematch").click(no_wait_after=True)
    wait_for(lambda: not server.tab(cid)["session"]["paused"] and server.tab(cid)["session"]["round"] == 1, 5, "a rematch")


def test_keys_drive_after_a_click_on_a_button_or_an_enter_in_a_text_field(tab, server):
    page, cid = tab
    _playing(server, cid, 1.0)
    page.get_by_role("button", name="Pause").click(no_wait_after=True)
    wait_for(lambda: server.tab(cid)["session"]["paused"], 5, "the pause")
    page.get_by_role("button", name="Resume").click(no_wait_after=True)  # focus stays on the button
    wait_for(lambda: not server.tab(cid)["session"]["paused"], 5, "play to resume")
    assert page.evaluate("document.activeElement.tagName") == "BUTTON"
    t = _playing(server, cid, 2.0)
    ticks, me = t["session"]["ticks"], t["seat"]
    page.keyboard.down("Space")  # fires; it must not press the focused Pause button again
    try:
        wait_for(lambda: any(k == "shot" and seat == me and tick > ticks for tick, k, seat in server.tab(cid)["recent_events"]),
                 3, "a shot from my tank")
    finally:
        page.keyboard.up("Space")
    time.sleep(0.3)
    assert not server.tab(cid)["session"]["paused"], "Space pressed the Pause button"
    # a name typed and entered: the field lets go, so W drives and the name stays as entered
    name = f"enter {cid}"
    box = gui_input(page, "Player name")
    box.fill(name)
    box.press("Enter")
    wait_for(lambda: server.tab(cid)["session"]["player"] == name, 5, "the player name")
    wait_for(lambda: page.evaluate("document.activeElement.tagName") != "INPUT", 5, "the field to let go")
    page.keyboard.down("w")
    try:
        wait_for(lambda: server.tab(cid)["pilot"]["held"] == ["KeyW"], 3, "W to reach the game")
    finally:
        page.keyboard.up("w")
    assert server.tab(cid)["session"]["player"] == name and box.input_value() == name  # not "...w"


def test_gamepad_left_stick_drives(tab, server):
    page, cid = tab
    page.bring_to_front()  # the pad is polled on a timer, which Chromium slows in a background tab
    # a fake standard-mapping pad: left stick pushed up
    page.evaluate(
        """() => {
          const pad = {connected: true, index: 0, id: 'fake', mapping: 'standard',
                       axes: [0, -1, 0, 0], buttons: Array.from({length: 17}, () => ({pressed: false, value: 0}))};
          navigator.getGamepads = () => [pad];
          window.__fakePad = pad;
          window.dispatchEvent(new Event('gamepadconnected'));
        }"""
    )
    try:
        # the stick reaches the server first (a loaded page polls late), then a round with time
        # left shows it driving: a round ending mid-wait would put the tank back at its start
        wait_for(lambda: server.tab(cid)["pilot"]["controls"][1] == 1.0, 10, "the stick at the server")
        t = _playing(server, cid, 2.5)
        me = t["seat"]
        y0 = _up(t, me)
        wait_for(lambda: _up(server.tab(cid), me) - y0 > 0.8, 4, "the stick to drive my tank up")
    finally:
        page.evaluate("() => { window.__fakePad.axes = [0, 0, 0, 0]; }")
    wait_for(lambda: server.tab(cid)["pilot"]["controls"] == [0.0, 0.0, 0.0, 0.0], 10, "the stick released")


def test_on_screen_button_held_drives(tab, server):
    page, cid = tab
    page.get_by_text("Touch buttons").first.click(no_wait_after=True)  # open the folder
    btn = page.get_by_role("button", name="move up", exact=True)
    btn.wait_for(timeout=10_000)
    t = _playing(server, cid, 2.5)
    me = t["seat"]
    y0 = _up(t, me)
    btn.hover()
    page.mouse.down()
    try:
        wait_for(lambda: _up(server.tab(cid), me) - y0 > 0.5, 5, "holding the on-screen button to drive")
    finally:
        page.mouse.up()
    wait_for(lambda: server.tab(cid)["pilot"]["controls"] == [0.0, 0.0, 0.0, 0.0], 3, "the button released")


def test_player_name_survives_a_reload(browser, server):
    context = browser.new_context(viewport={"width": 640, "height": 400})
    try:
        page = context.new_page()
        page.goto(server.url)
        wait_for(lambda: page.evaluate("window.__arenaPilot && window.__arenaPilot.connected ? window.__arenaPilot.cfg.client_id : null") is not None, 45, "pilot.js")
        box = gui_input(page, "Player name")
        box.fill("carol")
        box.press("Enter")
        cid = page.evaluate("window.__arenaPilot.cfg.client_id")
        wait_for(lambda: server.tab(cid)["session"]["player"] == "carol", 5, "the name")
        gui_input(page, "Record demos").check()  # ticked Record demos stays ticked after a reload too
        wait_for(lambda: server.tab(cid)["session"]["recording"], 15, "recording on")
        wait_for(lambda: 'arena-playground-record":"1"' in page.evaluate("JSON.stringify(window.localStorage)"), 10,
                 "the choice in localStorage")
        gui_input(page, "Switch at once").check()  # and Switch at once
        wait_for(lambda: server.tab(cid)["switch_at_once"], 10, "Switch at once ticked")
        wait_for(lambda: 'switch-at-once":"1"' in page.evaluate("JSON.stringify(window.localStorage)"), 10,
                 "Switch at once in localStorage")
        # a round's end stores where the seat swap stood, for the next page
        wait_for(lambda: (lt := server.tab(cid)["session"]["last_turn"]) is not None
                 and f'arena-playground-turn":"{lt[0]}:{lt[1]}"' in page.evaluate("JSON.stringify(window.localStorage)"),
                 20, "the last turn in localStorage")
        choose(page, "Your seat", "always seat 1")  # and the seat picked (the server gave no --sides)
        wait_for(lambda: server.tab(cid)["session"]["sides"] == "1", 10, "always seat 1 picked")
        wait_for(lambda: 'arena-playground-sides":"1"' in page.evaluate("JSON.stringify(window.localStorage)"), 10,
                 "the seat pick in localStorage")
        page.reload()
        wait_for(lambda: page.evaluate("window.__arenaPilot && window.__arenaPilot.connected && window.__arenaPilot.cfg.client_id !== %d ? window.__arenaPilot.cfg.client_id : null" % cid) is not None, 45, "pilot.js after reload")
        cid2 = page.evaluate("window.__arenaPilot.cfg.client_id")
        wait_for(lambda: server.tab(cid2)["session"]["player"] == "carol", 25, "the name restored from localStorage")
        wait_for(lambda: server.tab(cid2)["session"]["recording"], 25, "recording restored")
        wait_for(lambda: gui_input(page, "Record demos").is_checked(), 10, "Record demos ticked again on the page")
        wait_for(lambda: server.tab(cid2)["switch_at_once"], 25, "Switch at once restored")
        # (this server starts rounds at once: the round under way may keep seat 0, the next one is in seat 1)
        wait_for(lambda: server.tab(cid2)["session"]["sides"] == "1", 25, "the seat pick restored")
        wait_for(lambda: (x := server.tab(cid2))["session"]["mine"] == 1 and x["seat"] == 1, 25, "a round in seat 1")
        wait_for(lambda: gui_input(page, "Your seat").input_value() == "always seat 1", 10, "the Your seat list to follow")
    finally:
        context.close()


def test_a_second_tab_of_the_same_player_sees_the_first_tabs_rounds_in_its_tallies(browser, server):
    context = browser.new_context(viewport={"width": 640, "height": 400})  # one browser: one stored name
    connected = "window.__arenaPilot && window.__arenaPilot.connected ? window.__arenaPilot.cfg.client_id : null"
    try:
        pa = context.new_page()
        pa.goto(server.url)
        a = wait_for(lambda: (c := pa.evaluate(connected)) is not None and [c], 45, "tab A")[0]
        pa.get_by_role("button", name="Pause").click(no_wait_after=True)
        wait_for(lambda: server.tab(a)["session"]["paused"], 10, "tab A paused")  # (a click can be lost as the panel settles)
        name = f"dora{a}"
        box = gui_input(pa, "Player name")
        box.fill(name)
        box.press("Enter")
        wait_for(lambda: server.tab(a)["session"]["player"] == name, 5, "the name")
        pb = context.new_page()
        pb.goto(server.url)
        b = wait_for(lambda: (c := pb.evaluate(connected)) is not None and [c], 45, "tab B")[0]
        wait_for(lambda: server.tab(b)["session"]["player"] == name, 25, "tab B to take the stored name")
        pb.get_by_role("button", name="Pause").click(no_wait_after=True)  # B plays nothing itself
        wait_for(lambda: server.tab(b)["session"]["paused"], 10, "tab B paused")
        done = server.tab(a)["session"]["rounds_recorded"]  # A was paused before it took the name: none are dora's
        pa.get_by_role("button", name="Resume").click(no_wait_after=True)  # A plays its rounds
        wait_for(lambda: server.tab(a)["session"]["rounds_recorded"] > done, 30, "a round of tab A recorded")
        pb.get_by_role("cell", name="random").first.wait_for(timeout=30_000)  # B's Tallies table lists it
    finally:
        context.close()


def test_a_reload_reopens_the_arena_and_bot_last_picked(browser, tmp_path):
    """Without --arena / --opponent the browser's last picks come back (a reload mid-study
    must not drop a researcher back into tank); the server's own choice wins when it names one."""
    s = ServerProc(tmp_path / "r.sqlite3", "--countdown", "0.3", wait_for_input=True)
    context = browser.new_context(viewport={"width": 640, "height": 400})
    connected = "window.__arenaPilot && window.__arenaPilot.connected ? window.__arenaPilot.cfg.client_id : null"
    try:
        page = context.new_page()
        page.goto(s.url)
        cid = wait_for(lambda: (c := page.evaluate(connected)) is not None and [c], 45, "pilot.js")[0]  # ids start at 0
        assert s.tab(cid)["session"]["arena"] == "tank"
        choose(page, "Arena", "sumo")
        wait_for(lambda: s.tab(cid)["session"]["arena"] == "sumo", 15, "the sumo arena")
        choose(page, "Opponent", "heuristic:2")  # nothing played yet: it takes the seat at once
        wait_for(lambda: s.tab(cid)["session"]["opponent"] == "heuristic:2", 15, "heuristic:2 seated")
        stored = "JSON.stringify(window.localStorage)"
        wait_for(lambda: '"heuristic:2"' in page.evaluate(stored) and '"sumo"' in page.evaluate(stored), 10,
                 "the picks to reach the browser's localStorage")
        # and where the seat swap stood: this browser's last round was in seat 0 on seed 4242 (as a round's end stores it)
        page.evaluate("window.localStorage.setItem('viser-user:arena-playground-turn', '0:4242')")  # (viser's key prefix)
        page.reload()
        cid2 = wait_for(lambda: (c := page.evaluate(connected)) not in (None, cid) and [c], 45, "pilot.js after reload")[0]
        wait_for(lambda: (x := s.tab(cid2)["session"])["arena"] == "sumo" and x["opponent"] == "heuristic:2", 25,
                 "the arena and bot restored from localStorage")
        wait_for(lambda: gui_input(page, "Arena").input_value() == "sumo", 10, "the Arena dropdown to follow")
        wait_for(lambda: gui_input(page, "Opponent").input_value() == "heuristic:2", 10, "the Opponent dropdown to follow")
        assert s.tab(cid2)["session"]["waiting"] and s.tab(cid2)["session"]["rounds_recorded"] == 0
        # the swap goes on across the reload: the unplayed round 1 is the pair's seat-1 round, on its seed
        wait_for(lambda: (x := s.tab(cid2)["session"])["mine"] == 1 and x["round_seed"] == 4242 and x["round"] == 1, 15,
                 "round 1 in seat 1 on the stored turn's seed")
    finally:
        context.close()
        s.stop()


def _blur(page) -> None:
    """Move keyboard focus off a GUI field, so pilot keys drive again."""
    page.evaluate("() => { if (document.activeElement) document.activeElement.blur(); }")


def test_recorded_rounds_match_what_was_sent_then_train_a_clone_and_face_it(browser, tmp_path):
    """Record with W held: the episodes' decisions and actions match; curate (tag, discard);
    the demonstrations panel counts them; "Train a bot from my recordings" makes an opponent."""
    import minari  # noqa: F401  (the dataset is a real Minari dataset)

    from envs.arena import DECISION_INTERVAL
    from playground.demos import DatasetError, load_demonstrations, summary
    from playground.recorder import load_dataset
    from playground.store import Store

    db = tmp_path / "rec.sqlite3"
    demos = tmp_path / "demos"
    s = ServerProc(db, "--opponent", "random", "--round-seconds", "1.5", "--countdown", "0", "--result-seconds", "0.3",
                   "--best-of", "99", "--demos-dir", str(demos), env={"XDG_DATA_HOME": str(tmp_path / "data")})
    did = "playground/tank/guest-v0"
    try:
        page, cid = open_tab(browser, s)
        page.keyboard.down("w")  # held for every recorded round (recording starts with the next round)
        try:
            wait_for(lambda: s.tab(cid)["pilot"]["held"] == ["KeyW"], 5, "W held")
            gui_input(page, "Record demos").check()
            wait_for(lambda: s.tab(cid)["session"]["recording"], 15, "recording on")
            page.get_by_text("REC — recording my rounds").first.wait_for(timeout=10_000)
            wait_for(lambda: s.tab(cid)["session"]["episodes_saved"] >= 2, 30, "two rounds saved as episodes")
            # curation: early in a round X discards the last 5 s (all of it so far; the rest of
            # the round is still saved), then a tag goes on this round or the next
            _blur(page)
            wait_for(lambda: (lambda x: x["phase"] == "playing" and 4 <= x["step"] <= 45)(s.tab(cid)["session"]), 15, "a fresh round")
            page.keyboard.press("x")
            page.get_by_text("Discarded").first.wait_for(timeout=10_000)
            box = gui_input(page, "Round tag")
            box.fill("keeper")
            box.press("Enter")
            page.get_by_text("Tagged").first.wait_for(timeout=10_000)

            def curated():
                try:
                    metas = summary(did, demos).episode_meta
                except DatasetError:  # read while a commit swaps files in: look again
                    return False
                return any("keeper" in m.get("tags", []) for m in metas) and any(float(m.get("discarded_s", 0)) > 0 for m in metas)

            wait_for(curated, 20, "a saved round with the tag and one with discarded seconds")
            gui_input(page, "Record demos").uncheck()
            wait_for(lambda: not s.tab(cid)["session"]["recording"], 10, "recording off")
        finally:
            page.keyboard.up("w")
        # a round that ended just before recording went off may still be being written
        wait_for(lambda: s.tab(cid)["session"]["commits_pending"] == 0, 20, "the last commit")
        n = s.tab(cid)["session"]["episodes_saved"]
        eps = load_demonstrations([did], "tank", demos)
        assert len(eps) == n >= 3
        assert load_dataset(did, demos).total_episodes == n  # minari.load_dataset reads it too
        with Store(db) as store:
            steps_by_seed = {g["seed"]: g["steps"] for g in store.games(arena="tank", source="ui")}
        for ep in eps[:2]:  # the two rounds played before any curation
            steps = steps_by_seed[int(ep.metadata["seed"])]
            assert len(ep) == math.ceil(steps / DECISION_INTERVAL), (len(ep), steps)
            assert int(ep.step_infos["step"][-1]) == steps
            assert (ep.actions[:, 1] == 1.0).all() and (ep.actions[:, [0, 2, 3]] == 0.0).all(), "W held: move_y = 1, nothing else"
            assert ep.metadata["opponent"] == "random" and ep.metadata["player"] == "guest"
        # the demonstrations panel counts them, per opponent
        page.get_by_text(f"{n} rounds").first.wait_for(timeout=10_000)
        assert s.tab(cid)["demos"]["summary"]["episodes"] == n
        assert s.tab(cid)["demos"]["summary"]["opponents"]["random"]["episodes"] == n

        # train a clone from them in the background; the game keeps running meanwhile
        ticks0 = s.tab(cid)["session"]["ticks"]
        page.get_by_role("button", name="Train a bot from my recordings").click(no_wait_after=True)
        wait_for(lambda: s.tab(cid)["training"], 10, "training to start")
        seen_running = s.tab(cid)["training"]["stage"] not in ("done", "failed")
        t = wait_for(lambda: (lambda x: x if x["training"]["stage"] in ("done", "failed") else None)(s.tab(cid)), 120, "training to finish")
        assert t["training"]["stage"] == "done", t["training"]
        assert seen_running or t["training"]["elapsed"] < 3
        # a stalled loop would be near 0; the training process, Chromium and the server share 2 cores
        assert t["session"]["ticks"] - ticks0 >= 0.4 * 60 * t["training"]["elapsed"], "the match loop kept running"
        clone = "guest_tank_clone.safetensors"
        assert (tmp_path / "data" / "arena-playground" / "models" / clone).exists()
        wait_for(lambda: clone in s.tab(cid)["opponent_options"], 10, "the clone in the opponent list")
        page.get_by_text("Your clone is ready").first.wait_for(timeout=10_000)
        gui_input(page, "Switch at once").check()
        wait_for(lambda: s.tab(cid)["switch_at_once"], 10, "the server to see Switch at once")
        choose(page, "Opponent", clone)
        wait_for(lambda: s.tab(cid)["session"]["opponent"].endswith(clone), 15, "my clone in seat 1")
        wait_for(lambda: (lambda x: x["phase"] == "playing" and x["step"] > 20 and x["opponent"].endswith(clone))(s.tab(cid)["session"]),
                 15, "a round against my clone")
        page.close()
    finally:
        s.stop()


def test_bot_drives_me_and_holding_t_takes_over(tab, server):
    page, cid = tab
    choose(page, "Bot drives me", "heuristic:5")
    wait_for(lambda: server.tab(cid)["session"]["assist"] == "heuristic:5", 15, "heuristic:5 driving my seat")
    assert (x := server.tab(cid)["session"])["seats"][x["mine"]]["kind"] == "pilot"
    page.get_by_text("hold T to take over").first.wait_for(timeout=10_000)
    _blur(page)
    t = _playing(server, cid, 2.5)
    me = t["seat"]
    y0 = _up(t, me)
    page.keyboard.down("t")
    page.keyboard.down("w")
    try:
        wait_for(lambda: (lambda x: x["session"]["taking_over"] and _up(x, me) - y0 > 0.8)(server.tab(cid)), 5,
                 "T held: my W drives my tank up")
        assert sorted(server.tab(cid)["pilot"]["held"]) == ["KeyT", "KeyW"]
    finally:
        page.keyboard.up("w")
        page.keyboard.up("t")
    wait_for(lambda: not server.tab(cid)["session"]["taking_over"], 5, "the bot to drive again")
    choose(page, "Bot drives me", "off")
    wait_for(lambda: server.tab(cid)["session"]["assist"] is None, 15, "my seat back")
