"""End to end: the Leaderboard panel shows the ladder of what the store holds.

A real ``playground tournament`` records bot-vs-bot games into the store first; the server
then reads the same file. The panel must rank the bots as ``playground.ratings`` does on
that store, give the chance to win against the chosen opponent, follow an opponent switch,
and take in the rounds played in the page.
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from pgb import REPO, ServerProc, choose, gui_input, open_tab, wait_for

pytestmark = pytest.mark.browser

_LADDER = """() => {
  for (const t of document.querySelectorAll('table')) {
    const head = [...t.querySelectorAll('th')].map(c => c.innerText.trim());
    if (head.includes('ordinal')) return [...t.querySelectorAll('tbody tr')].map(r => [...r.cells].map(c => c.innerText.trim()));
  }
  return null;
}"""
_CHANCE = re.compile(r"Your chance to win the next game vs (\S+): (\d+)%")
SHORT = "time_limit=5"  # the server's --round-seconds: its ladder is of games under them


def _panel(page):
    """(ladder rows, (opponent, chance %)) as the page shows them, or None before they show."""
    rows = page.evaluate(_LADDER)
    m = _CHANCE.search(page.evaluate("document.body.innerText"))
    return (rows, (m.group(1), int(m.group(2)))) if rows and m else None


def _expected(db, player: str, opponent: str):
    from playground.ratings import default_rating, find, leaderboard, win_probability
    from playground.store import Store

    with Store(db) as store:
        ratings = leaderboard(store, "tank", conditions=SHORT)
    me = find(ratings, player, "human") or default_rating(player, "human")
    them = find(ratings, opponent, "bot")
    return ratings, round(100 * win_probability(me, them))


def test_leaderboard_ranks_tournament_bots_and_gives_my_chance(browser, tmp_path):
    db = tmp_path / "ladder.sqlite3"
    specs = ["random", "heuristic:1", "heuristic:5"]
    subprocess.run([sys.executable, "-m", "playground", "tournament", "tank", *specs, "--games", "8", "--time-limit", "5",
                    "--db", str(db), "--out", str(tmp_path / "report"), "--bootstrap", "0"],
                   cwd=REPO, check=True, capture_output=True, timeout=120)
    server = ServerProc(db, "--opponent", "random", "--round-seconds", "5", "--best-of", "3",
                        "--countdown", "0.2", "--result-seconds", "0.3", env={"XDG_DATA_HOME": str(tmp_path / "data")})
    page = None
    try:
        page, cid = open_tab(browser, server)
        page.get_by_role("button", name="Pause").click(no_wait_after=True)  # nothing is recorded while we look
        wait_for(lambda: server.tab(cid)["session"]["paused"], 10, "the pause")
        player = f"laddertester{cid}"
        box = gui_input(page, "Player name")
        box.fill(player)
        box.press("Enter")
        wait_for(lambda: server.tab(cid)["session"]["player"] == player, 5, "the player name")
        # a new player has no games yet: the ladder is the tournament's (plus the guest's first
        # rounds against random), ranked as ratings.py ranks that store
        def ladder_matches():
            ratings, chance = _expected(db, player, "random")
            got = _panel(page)
            if got is None:
                return None
            rows, shown = got
            bots = [(r[1], int(r[4])) for r in rows if r[2] == "bot"]
            ok = bots == [(r.name, r.games) for r in ratings if r.kind == "bot"] and shown == ("random", chance)
            return (rows, chance) if ok else None

        rows, chance = wait_for(ladder_matches, 15, "the Leaderboard panel to show the store's ladder")
        bots = [r for r in rows if r[2] == "bot"]
        assert bots[0][1] == "heuristic:5" and int(bots[0][4]) == 16  # it won every one of its tournament games
        assert player not in " ".join(r[1] for r in rows)  # no games yet
        assert chance > 50  # random lost most of its games: a newcomer is favoured
        # switching the opponent moves the chance line to the new opponent
        gui_input(page, "Switch at once").check()
        wait_for(lambda: server.tab(cid)["switch_at_once"], 10, "the server to see Switch at once")  # before the next input
        choose(page, "Opponent", "heuristic:5")
        _, chance5 = _expected(db, player, "heuristic:5")
        wait_for(lambda: (_panel(page) or [None, None])[1] == ("heuristic:5", chance5), 15, "the chance vs heuristic:5")
        assert chance5 < 50
        # rounds played in the page rate me too: I join the ladder and my chance follows the store
        page.get_by_role("button", name="Resume").click(no_wait_after=True)  # the paused tab's Pause reads Resume
        wait_for(lambda: not server.tab(cid)["session"]["paused"], 10, "play to resume")

        def my_games():
            from playground.store import Store

            with Store(db) as store:
                return store.tally(player, "tank", "heuristic:5", conditions=SHORT).games

        wait_for(lambda: my_games() >= 2, 30, "two of my rounds to be recorded")

        def me_on_ladder():
            rows, shown = _panel(page) or (None, None)
            ratings, expect = _expected(db, player, "heuristic:5")
            mine = [r for r in rows or [] if r[1] == f"{player} (you)"]
            mine_games = next((r.games for r in ratings if r.name == player), None)
            return mine and int(mine[0][4]) == mine_games and shown == ("heuristic:5", expect)

        wait_for(me_on_ladder, 20, "my row on the ladder and the chance from the store")
    finally:
        if page is not None:
            page.close()
        server.stop()
