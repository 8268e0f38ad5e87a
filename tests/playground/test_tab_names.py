"""One bot, one name on a tab: the HUD and the notices name a bot as its Opponent list does."""

from __future__ import annotations

from app_harness import open_tab, wait_for

SHIPPED = "static/bots/tank_dqn.safetensors"
LISTED = "Tank DQN (tank_dqn.safetensors)"  # the Opponent list's label: friendly name, then file


def test_the_hud_and_the_switch_notice_name_a_bot_as_the_opponent_list_does(make_app):
    app = make_app("tank", wait_for_input=False, round_seconds=5.0)
    page, tab = open_tab(app)
    try:
        assert tab.bot_label(SHIPPED) == LISTED and LISTED in tab._opp_by_label
        assert tab.session.set_opponent(SHIPPED, at_once=True) is None
        wait_for(lambda: page.saw(f"Now playing {LISTED}."), 10, "the switch notice with the listed name")
        wait_for(lambda: f"**{LISTED}**:" in tab.hud.content, 10, "the HUD's opponent line with the listed name")
        assert tab.bot_label("heuristic:3") == "heuristic:3"
    finally:
        page.close()
        wait_for(lambda: tab.closed, 10, "the tab to close with its page")
