"""A blind session in one tab, another tab of the same player open: the other tab's tables
(Tallies, Leaderboard, the Demonstrations per-opponent rows) do not name the hidden bots."""

from __future__ import annotations

from app_harness import open_tab, wait_for


def test_another_tab_of_the_player_hides_its_tables_while_the_blind_session_runs(make_app):
    app = make_app("tank", wait_for_input=False, round_seconds=1.0)
    page_a, tab_a = open_tab(app)
    page_b, tab_b = open_tab(app)
    try:
        for name in ("heuristic:1", "heuristic:2"):
            tab_a.blind_panel._checks[name].value = True
        tab_a.blind_panel.start()
        wait_for(lambda: tab_a.blind_panel.active and tab_a.session.blind is not None, 10, "the blind session")
        assert tab_b.blind_elsewhere() and not tab_a.blind_elsewhere()
        wait_for(lambda: tab_a.session.round_results, 20, "a blind round played")
        tab_b.refresh_tallies()
        assert tab_b.tally_md.content == "_hidden while your blind session runs in another tab_"
        tab_a.refresh_tallies()  # the session's own tab: its running score names no opponent (it named random before)
        assert tab_a.plot.title == "Running score (%) in this blind session", tab_a.plot.title
        assert "heuristic:1" not in tab_b.ladder_md.content and "heuristic:2" not in tab_b.ladder_md.content
        tab_a.blind_panel.stop()
        wait_for(lambda: not tab_a.blind_panel.active, 20, "the session to end")
        tab_b.refresh_tallies()
        assert "hidden while" not in tab_b.tally_md.content
    finally:
        page_a.close()
        page_b.close()
        wait_for(lambda: tab_a.closed and tab_b.closed, 10, "the tabs to close")
