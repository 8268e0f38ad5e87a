"""End to end: a blind session in Chromium against two hidden bots, answered by clicking.

While the session runs, the page's text (every visible string, notifications included) and
every input's value are scanned again and again for the hidden bots' names; at the end the
reveal names them and the store holds the answers with the truth.
"""

from __future__ import annotations

import time

import pytest

from agents.evaluation import wilson
from pgb import ServerProc, centred, gui_input, open_tab, wait_for

pytestmark = pytest.mark.browser

HIDDEN = ("random", "heuristic:1")
_PAGE_TEXT = """() => document.body.innerText + '\\n' +
  [...document.querySelectorAll('input, textarea')].map(e => e.value).join('\\n')"""


@pytest.fixture(scope="module")
def blind_server(tmp_path_factory):
    root = tmp_path_factory.mktemp("blind")
    s = ServerProc(root / "blind.sqlite3", "--opponent", "heuristic:4", "--round-seconds", "1.5", "--best-of", "3",
                   "--countdown", "0.2", "--result-seconds", "0.3", env={"XDG_DATA_HOME": str(root / "data")})
    yield s
    s.stop()


def _open_blind_folder(page, attempts: int = 3) -> None:
    """Open the Blind session folder, clicking again until its first box shows: on a loaded
    machine a click on a folder's title can be lost, and the boxes inside then never appear."""
    box = gui_input(page, "random")
    for _ in range(attempts):
        centred(page.get_by_text("Blind session")).click(no_wait_after=True)
        try:
            wait_for(lambda: box.is_visible(), 5, "the Blind session folder to open")
            return
        except AssertionError:
            continue
    raise AssertionError(f"the Blind session folder did not open after {attempts} clicks")


def _pick(page, server, cid, label: str) -> None:
    """Tick ``label`` and wait until the server has it: the viser client can drop an update
    that a quicker one to another input follows, so each waits for the last to land."""
    centred(gui_input(page, label)).check()
    wait_for(lambda: label in server.tab(cid)["blind_panel"]["picked"], 10, f"the server to see {label!r} ticked")


def _leaks(page) -> list[str]:
    """Each hidden name found in the page, with the text around it."""
    text = page.evaluate(_PAGE_TEXT)
    return [f"{name!r} in ...{text[max(0, i - 60):i + 40]!r}..." for name in HIDDEN if (i := text.find(name)) >= 0]


def test_blind_session_hides_both_bots_asks_each_round_and_reveals(browser, blind_server):
    from playground.store import Store

    server = blind_server
    page, cid = open_tab(browser, server)
    try:
        # the opponents' boxes live in the folder: hidden until it opens
        assert not gui_input(page, HIDDEN[0]).is_visible(), "a blind-session box shows outside its closed folder"
        _open_blind_folder(page)
        gui_input(page, HIDDEN[0]).wait_for(state="visible", timeout=10_000)
        for name in HIDDEN:
            _pick(page, server, cid, name)
        centred(page.get_by_role("button", name="Start blind session")).click(no_wait_after=True)
        wait_for(lambda: server.tab(cid)["session"]["blind"], 10, "the blind session to start")
        run_id = server.tab(cid)["session"]["blind"]["id"]
        # the page is in blind mode once its Stop button shows (GUI updates reach it shortly after the server)
        page.get_by_role("button", name="Stop blind session").wait_for(timeout=10_000)
        answers, scans, seen_labels = [], 0, set()
        deadline = time.monotonic() + 120
        while len(answers) < 4 and time.monotonic() < deadline:
            leaks = _leaks(page)
            scans += 1
            assert not leaks, f"the page names a hidden opponent during the blind session: {leaks}"
            text = page.evaluate("document.body.innerText")
            seen_labels |= {lb for lb in ("Opponent A", "Opponent B") if lb in text}
            q = page.get_by_text("was your opponent a human or a bot?")
            if q.count() and q.first.is_visible():
                if not answers:  # the dialog opens with a button focused: a stray Enter must not answer
                    page.keyboard.press("Enter")
                    time.sleep(0.5)
                    assert q.first.is_visible() and not [r for r in server.tab(cid)["session"]["blind"]["results"]
                                                         if r["guess"]], "Enter answered the question"
                guess = "Human" if not answers else "Bot"
                centred(page.get_by_role("button", name=guess, exact=True)).click(no_wait_after=True)
                answers.append(guess.lower())
                wait_for(lambda: not page.get_by_text("was your opponent a human or a bot?").count(), 10, "the question to close")
                continue
            time.sleep(0.25)
        assert len(answers) == 4, f"answered {len(answers)} of 4 questions in time"
        assert seen_labels == {"Opponent A", "Opponent B"}  # the HUD / tallies name them neutrally
        assert scans > 10
        # the reveal: a dialog and the panel name both bots and give the share with its Wilson interval
        page.get_by_text("Blind session over").first.wait_for(timeout=15_000)
        lo, hi = wilson(1, 4)
        share = f"1 of 4 (25%, 95% CI {100 * lo:.0f}–{100 * hi:.0f}%)"
        # the notice can show before the panel's reveal reaches the page: wait for the text itself
        reveal = wait_for(lambda: (t := page.evaluate("document.body.innerText")) and share in t and t, 15, "the reveal")
        for name in HIDDEN:
            assert name in reveal
        wait_for(lambda: gui_input(page, "Opponent").input_value() == "heuristic:4", 10, "the old opponent back")
    finally:
        page.close()
    with Store(server.db) as store:
        rows = store.blind_rounds(run_id)
        games = {g["id"]: g for g in store.games(arena="tank")}
    assert [r["guess"] for r in rows] == answers
    assert sorted(r["truth_name"] for r in rows) == sorted(HIDDEN * 2)
    assert all(games[r["game_id"]]["b_name"] == r["truth_name"] for r in rows)  # tallied under the true bot


def _name(page, server, cid, name):
    box = gui_input(page, "Player name")
    box.fill(name)
    box.press("Enter")
    wait_for(lambda: server.tab(cid)["session"]["player"] == name, 5, f"the player name {name}")


def _answer_when_asked(page, guess: str, timeout: float = 30):
    q = page.get_by_text("was your opponent a human or a bot?")
    q.first.wait_for(timeout=timeout * 1000)
    centred(page.get_by_role("button", name=guess, exact=True)).click(no_wait_after=True)
    wait_for(lambda: not page.get_by_text("was your opponent a human or a bot?").count(), 10, "the question to close")


def test_person_round_waits_for_the_join_code_then_the_joined_tab_plays_seat_1(browser, blind_server):
    from playground.store import Store

    server = blind_server
    (host, a), (guest, b) = open_tab(browser, server), open_tab(browser, server)
    try:
        _name(guest, server, b, "personbob")
        host.bring_to_front()
        _name(host, server, a, "hostann")
        _open_blind_folder(host)
        _pick(host, server, a, "random")
        _pick(host, server, a, "A person (join code)")
        rounds = gui_input(host, "Rounds per opponent")
        rounds.fill("1")
        rounds.press("Enter")
        wait_for(lambda: server.tab(a)["blind_panel"]["rounds_per_opponent"] == 1, 10, "the round count")
        centred(host.get_by_role("button", name="Start blind session")).click(no_wait_after=True)
        blind = wait_for(lambda: server.tab(a)["session"]["blind"], 10, "the blind session to start")
        assert blind["rounds"] == 2
        if (x := server.tab(a)["session"])["seats"][1 - x["mine"]]["kind"] == "bot" and blind["round"] == 1:
            # the bot round may come first: play and answer it; the person round is next
            wait_for(lambda: server.tab(a)["session"]["blind"]["round"] == 1 and server.tab(a)["session"]["phase"] == "playing"
                     or "join code" in (server.tab(a)["session"]["blind"]["waiting"] or ""), 20, "round 1 or the wait")
            if "join code" not in (server.tab(a)["session"]["blind"]["waiting"] or ""):
                _answer_when_asked(host, "Bot")
        # nobody joined: the person round waits and the HUD says what is needed
        wait_for(lambda: "join code" in (server.tab(a)["session"]["blind"]["waiting"] or ""), 20, "the wait for a person")
        host.get_by_text("waiting for the other person").first.wait_for(timeout=10_000)
        assert server.tab(a)["session"]["phase"] == "round_over"
        # the second tab joins with the code and plays seat 1 of that round
        guest.bring_to_front()
        centred(guest.get_by_text("Play a friend")).click(no_wait_after=True)
        gui_input(guest, "Join code").fill(server.tab(a)["code"])  # a whole code joins as it is entered
        wait_for(lambda: (x := server.tab(a)["session"])["seats"][1 - x["mine"]] == {"kind": "pilot", "name": "personbob"},
                 15, "the person in the other seat")  # (the seats swap each round)
        host.bring_to_front()
        assert "personbob" not in host.evaluate(_PAGE_TEXT)  # the host is not told who it is
        _answer_when_asked(host, "Human")
        if server.tab(a)["session"]["blind"] is not None:  # the bot round came second
            _answer_when_asked(host, "Bot")
        host.get_by_text("Blind session over").first.wait_for(timeout=15_000)
        # the notice can show before the panel's reveal reaches the page: wait for the text itself
        reveal = wait_for(lambda: (t := host.evaluate("document.body.innerText")) and "person (personbob)" in t
                          and "Person taken for a person: 1 of 1" in t and t, 15, "the reveal")
        assert "Bot taken for a person: 0 of 1" in reveal
        run_id = blind["id"]
    finally:
        guest.close()
        host.close()
    with Store(server.db) as store:
        rows = {r["truth_kind"]: r for r in store.blind_rounds(run_id)}
        games = {g["id"]: g for g in store.games(arena="tank")}
    assert rows["human"]["truth_name"] == "personbob" and rows["human"]["guess"] == "human"
    assert games[rows["human"]["game_id"]]["b_name"] == "human:personbob"
    assert rows["bot"]["truth_name"] == "random" and rows["bot"]["guess"] == "bot"


def _open_in(context, server):
    """A page of ``context`` (one browser: one localStorage) on the server, once pilot.js is up."""
    page = context.new_page()
    page.goto(server.url)
    probe = "window.__arenaPilot && window.__arenaPilot.connected ? window.__arenaPilot.cfg.client_id : null"
    cid = wait_for(lambda: (c := page.evaluate(probe)) is not None and [c], 45, "pilot.js")[0]
    wait_for(lambda: (server.tab(cid) or {}).get("pilot", {}).get("connected"), 10, "the server to see the pilot")
    return page, cid


def test_a_reload_mid_session_is_asked_first_and_the_next_page_says_the_session_ended(browser, blind_server):
    server = blind_server
    context = browser.new_context(viewport={"width": 640, "height": 400})  # one browser, as a reload keeps
    dialogs: list[str] = []

    def dismiss(dialog) -> None:
        dialogs.append(dialog.type)
        dialog.dismiss()

    try:
        page, cid = _open_in(context, server)
        _name(page, server, cid, "reloader")
        _open_blind_folder(page)
        for name in HIDDEN:
            _pick(page, server, cid, name)
        centred(page.get_by_role("button", name="Start blind session")).click(no_wait_after=True)
        page.get_by_role("button", name="Stop blind session").wait_for(timeout=10_000)
        wait_for(lambda: page.evaluate("typeof window.onbeforeunload === 'function'"), 10, "the leave guard")
        page.keyboard.press("KeyW")  # (a browser asks only on a page the person has used)
        page.on("dialog", dismiss)
        try:
            page.reload(timeout=3_000)
        except Exception:  # the dismissed dialog keeps the page: the reload never completes
            pass
        page.remove_listener("dialog", dismiss)
        assert dialogs == ["beforeunload"], dialogs
        assert server.tab(cid)["session"]["blind"], "dismissing the dialog kept the session"
        wait_for(lambda: server.tab(cid).get("browser_id"), 10, "the page's browser id")
        page.close(run_before_unload=False)  # leaves without asking: the server ends the session
        page, cid = _open_in(context, server)  # the next page of this browser
        wait_for(lambda: "Your blind session ended" in page.evaluate("document.body.innerText"), 15,
                 "the new page to say the session ended")
        assert "what was played is kept" in page.evaluate("document.body.innerText")
        other, _ = open_tab(browser, server)  # another browser's page is told nothing
        time.sleep(1.0)
        assert "Your blind session ended" not in other.evaluate("document.body.innerText")
        other.close()
    finally:
        context.close()
