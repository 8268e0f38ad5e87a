"""The viser web UI: per browser tab a match, its 3D scene, HUD, controls and tallies.

``PlaygroundApp`` wires one viser server, one pilot ``InputServer`` and one ``Store``.
Every tab that connects gets a ``TabUI``: a ``Session`` with its own 60 Hz
``SessionRunner`` thread, an ``ArenaScene`` in the tab's own scene, a pilot token and the
injected ``static/pilot.js``. GUI callbacks queue session commands (the few that do more,
such as opening a dataset to record into or starting a training process, do it off the
loop thread, on viser's); the session's loop thread draws each tick (``ArenaScene.update`` enters the tab's ``atomic()`` block)
and refreshes the HUD at 10 Hz.

Demonstrations folder (``playground.demos_ui.DemosPanel``): what is recorded, discard and
tag, takeover training ("Bot drives me") and "Train a bot from my recordings".

Leaderboard panel: the arena's openskill ladder of people and bots (``playground.ratings``,
bots anchored by their bot-vs-bot games), top 10, and my chance to win the next game against
the current opponent; recomputed off the loop after each recorded round and on an arena or
opponent change.

Replay folder (``playground.replay_ui``): a recorded round of this arena re-simulated from
its replay log on a timeline (play, pause, scrub, 0.25x..4x); "Play from here" continues
the match live from the shown frame against a chosen bot (``Session.branch``). While a
replay shows, the tab's own match is paused and not drawn.

Blind session panel (``playground.blind_ui.BlindPanel``): hide which opponent plays, in a
counterbalanced order, ask "human or bot?" after each round, reveal at the end; while it
runs, the HUD, dropdown, notifications, Tallies and Leaderboard go through its hooks.

Human vs human: each tab shows a short join code. A second tab that enters it takes the other
side of the first tab's match (the seats swap between rounds as the host's *Your seat* says);
its keys drive its seat and it watches from that seat's side. A third tab gets "that match is full".
"""

from __future__ import annotations

import json
import math
import secrets
import sys
import threading
import time
from typing import Any

import numpy as np
import viser
import viser.uplot
from viser import _messages

from agents.specs import canonical_spec, locate_file
from envs.registry import ARENAS, arena_class
from playground import next_page
from playground.blind_ui import BlindPanel, note_cut_short
from playground.demos_ui import DemosPanel
from playground.errors import first_line, log
from playground.hud import NBSP, cause_text, hud_markdown, tallies_markdown
from playground.hud_view import HudView
from playground.lighting import apply_lighting, lighting_for
from playground.checkpoint_watch import CheckpointWatch
from playground.clone_training import stop_trainings
from playground.opponent_menu import OpponentMenu
from playground.opponents import listed_file, opponent_specs, short_name
from playground.pilot import DISCARD_KEY, DISCARD_SECONDS, InputServer, KeyMap, PilotInput, pilot_script
from playground.ratings import ladder_markdown, leaderboard
from playground.replay_ui import ReplayPanel
from playground.serial_worker import SerialWorker
from playground.session import ABANDONED_NOTE, DEFAULT_OPPONENT, SIDES, SPECTATE_SPEEDS, SPECTATOR_BOT, Session
from playground.session_runner import SessionRunner
from playground.stall_watch import STOP_SECONDS, StallWatch

HUD_EVERY = 6  # frames between HUD refreshes: 10 Hz at 60 Hz
CLOSE_WAIT_SECONDS = 15.0  # the server waits this long, at most, for closing tabs to store their rounds
SCORE_AXIS = (0.0, 100.0)  # the running-score plot's y axis: Store.running_score is in percent
ROUND_TICKS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0)  # tick steps of its x axis, in rounds
JOIN_ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"
JOIN_CODE_LENGTH = 4  # typing the last character of a code joins (viser sends no Enter of its own)
# a held on-screen button repeats at TOUCH_REPEAT_HZ and each repeat holds its control this
# long: 0.12 s (about two repeats) drove in fits on a phone whose page stalls now and then
TOUCH_REPEAT_HZ = 20.0
TOUCH_HOLD_SECONDS = 0.25
# localStorage keys: what a reload (or the next visit from this browser) keeps
STORE_PLAYER = "arena-playground-player"
STORE_ARENA = "arena-playground-arena"
STORE_OPPONENT = "arena-playground-opponent"
STORE_RECORD = "arena-playground-record"  # "1": the player ticked Record demos (a reload keeps it)
STORE_AT_ONCE = "arena-playground-switch-at-once"  # "1": Switch at once was ticked (kept too)
STORE_SIDES = "arena-playground-sides"  # the Your seat pick (playground.session.SIDES), kept unless serve set --sides
STORE_TURN = "arena-playground-turn"  # "SEAT:SEED" of this browser's last round: a reload takes the other seat next
STORE_BROWSER = "arena-playground-browser"  # a random id of this browser: what its closed page cut short is told to its next
# the Your seat list: its labels by playground.session.SIDES value (no colours: a person is green in either seat)
SIDE_LABELS = {"swap": "swap each round", "0": "always seat 0", "1": "always seat 1"}


_SAID_BROKEN: set[tuple[str, str]] = set()  # (arena, error) already said: a tab connecting says it no more


def available_arenas() -> list[str]:
    out = []
    for name in ARENAS:
        try:
            arena_class(name)
        except Exception as exc:  # a broken arena must not take the others down, but is named (once per error)
            if (name, first_line(exc)) not in _SAID_BROKEN:
                _SAID_BROKEN.add((name, first_line(exc)))
                print(f"playground: arena {name} is left out of the list: it does not load ({first_line(exc)})",
                      file=sys.stderr, flush=True)
            continue
        out.append(name)
    return out


class PlaygroundApp:
    def __init__(
        self,
        server: viser.ViserServer,
        inputs: InputServer,
        store,
        *,
        arena: str = "tank",
        opponent: str = DEFAULT_OPPONENT,
        extra_opponents: dict[str, tuple[str, ...]] | None = None,
        best_of: int = 5,
        play_all: bool = False,
        rematch_on_key: bool = True,
        round_seconds: float | None = None,
        countdown: float = 3.0,
        result_seconds: float = 2.5,
        demos_root=None,
        initial_replay: tuple[str, int] | None = None,
        wait_for_input: bool = True,
        restore_choices: bool = False,
        lighting: str = "auto",
        stop_stuck_bots: float = STOP_SECONDS,
        sides: str = "swap",
        restore_sides: bool = False,
    ):
        if sides not in SIDES:
            raise ValueError(f"sides must be one of {', '.join(SIDES)}, got {sides!r}")
        self.server = server
        lighting_for(lighting, None)  # an unknown mode fails here, not in the first tab
        self.lighting = lighting  # playground.lighting: "auto" picks by each page's WebGL renderer
        self.restore_choices = restore_choices  # a tab reopens the arena and bot its browser last picked
        self.wait_for_input = wait_for_input  # a tab's first round, and one after an idle round, waits for input
        self.initial_replay = initial_replay  # (data folder or dataset id, episode): `playground demos replay` opens tabs at it
        self.demos_root = demos_root  # None: the recorder's default datasets folder
        self.inputs = inputs
        self.store = store
        self.arena = arena
        self.opponent = canonical_spec(opponent)  # a relative path must match its Opponent-list entry
        # the bots `serve --opponent` named -> the arenas they play: listed there beside the found ones
        self.extra_opponents = {canonical_spec(s): tuple(arenas) for s, arenas in (extra_opponents or {}).items()}
        self.extra_opponents.setdefault(self.opponent, (arena,))
        self.best_of = best_of
        self.sides = sides  # a new tab's pick of the seat its person plays (playground.session.SIDES)
        self.restore_sides = restore_sides  # a reload keeps the browser's last pick (the server named none)
        self.play_all = play_all
        self.rematch_on_key = rematch_on_key  # after a match, a key starts the next (else only the Rematch button)
        self.round_seconds = round_seconds
        self.countdown = countdown
        self.result_seconds = result_seconds
        self.tabs: dict[int, TabUI] = {}
        self.codes: dict[str, TabUI] = {}
        self.lock = threading.Lock()
        self._closing: set[TabUI] = set()  # tabs whose session is still closing (see ``close``)
        self._closing_cv = threading.Condition()
        # the panel docked right (what the deprecated control_layout="fixed" did); below
        # viser's mobile breakpoint (576 px) it is a bottom sheet instead, whatever this says
        server.gui.configure_theme(control_width="large", dark_mode=True, show_logo=False)
        server.gui.main_panel.dock_right()
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)
        # a tick that never ends (a bot's endless loop) is named, and the bot stopped (0: never)
        self.stall_watch = StallWatch(self._live_tabs, stop_seconds=stop_stuck_bots or math.inf)
        self.stall_watch.start()
        self.checkpoint_watch = CheckpointWatch(self._checkpoints_changed)  # a bot trained meanwhile is listed
        self.checkpoint_watch.start()

    def _live_tabs(self) -> list:
        with self.lock:
            return [t for t in self.tabs.values() if not t.closed]

    def _connect(self, client: viser.ClientHandle) -> None:
        with self.lock:
            code = "".join(secrets.choice(JOIN_ALPHABET) for _ in range(JOIN_CODE_LENGTH))
            while code in self.codes:
                code = "".join(secrets.choice(JOIN_ALPHABET) for _ in range(JOIN_CODE_LENGTH))
        try:
            tab = TabUI(self, client, code)
        except Exception as exc:
            log(f"playground: could not set up tab {client.client_id}: {exc!r}")
            client.add_notification("Could not start a match", str(exc), color="red")
            return
        with self.lock:
            self.tabs[client.client_id] = tab
            self.codes[code] = tab
        tab.start()

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self.lock:
            tab = self.tabs.pop(client.client_id, None)
            if tab is not None:
                self.codes.pop(tab.code, None)
        if tab is not None:
            tab.close()

    def tallies_changed(self, player: str, arena: str, origin: "TabUI") -> None:
        """A round of ``player`` in ``arena`` was recorded: their other tabs (one browser shares
        the name across tabs) show the new tallies too, not the ones from when they last looked."""
        with self.lock:
            others = [t for t in self.tabs.values() if t is not origin and t.player == player]
        for tab in others:
            if not tab.closed and tab.watching.arena_name == arena:
                tab.panels.submit(tab.refresh_tallies)

    def closing_started(self, tab: "TabUI") -> None:
        with self._closing_cv:
            self._closing.add(tab)

    def closing_done(self, tab: "TabUI") -> None:
        with self._closing_cv:
            self._closing.discard(tab)
            self._closing_cv.notify_all()

    def _checkpoints_changed(self, added: list) -> None:
        for tab in self._live_tabs():
            tab.panels.submit(lambda tab=tab: tab.checkpoints_changed(added))

    def close(self) -> None:
        self.stall_watch.stop()
        self.checkpoint_watch.stop()
        with self.lock:
            tabs = list(self.tabs.values())
            self.tabs.clear()
            self.codes.clear()
        for tab in tabs:
            tab.close()
        # tabs closed by their pages just before (a disconnect's thread), or whose stuck bot returns
        # only now: their rounds are stored before the caller closes the store
        with self._closing_cv:
            self._closing_cv.wait_for(lambda: not self._closing, timeout=CLOSE_WAIT_SECONDS)
            left = list(self._closing)
        for tab in left:
            log(f"playground: tab {tab.client.client_id}'s game loop is still stuck; its round is not stored")
        for run in stop_trainings():  # a clone run would outlive the server and write unseen
            if run.running:  # (it did not end within the wait: say so, not that all is well)
                print(f"playground: the clone training of {run.player} in {run.arena} did not stop in time; "
                      f"{run.out} may hold a half-measured clone", file=sys.stderr)
            elif run.stage == "done":  # it finished as the server stopped: its new clone stands
                print(f"playground: the clone training of {run.player} in {run.arena} finished as the server "
                      f"stopped: {run.out.name}", file=sys.stderr)
            else:
                kept = f"; the clone it was replacing is kept as {run.out.name}" if run.replaced else ""
                print(f"playground: stopped the clone training of {run.player} in {run.arena}{kept}", file=sys.stderr)

    # -------------------------------------------------------------- test hooks
    def test_state(self) -> dict[str, Any]:
        with self.lock:
            tabs = list(self.tabs.items())
        out = {}
        for cid, tab in tabs:
            out[str(cid)] = tab.debug_state()
        return {"tabs": out, "time": time.time(), "rejected_input_connections": self.inputs.rejected,
                "initial_replay": list(self.initial_replay) if self.initial_replay else None}

    def test_command(self, q: dict[str, str]) -> dict[str, Any]:
        with self.lock:
            tab = self.tabs.get(int(q.get("client", -1)))
        if tab is None:
            return {"ok": False, "error": "no such client"}
        op = q.get("op")
        if op in ("opponent", "assist") and q.get("spec") and not tab.opponents.offers(q["spec"]):
            # any web page can send this GET to loopback: it builds only what the tab offers
            return {"ok": False, "error": f"{q['spec']!r} is not one of the bots this tab offers"}
        if op == "opponent":
            err = tab.session.set_opponent(q["spec"], at_once=q.get("now") == "1")
            return {"ok": err is None, "error": err}
        if op == "pause":
            tab.session.set_paused(q.get("on", "1") == "1")
            return {"ok": True}
        if op == "reset_stats":
            tab.runner.reset_stats()
            tab.pilot.samples.clear()
            return {"ok": True}
        if op == "arena":
            tab.change_arena(q["name"])
            return {"ok": True}
        if op == "assist":  # "bot drives me" without opening the panel (folded on a phone)
            err = tab.session.set_assist(q.get("spec") or None)
            return {"ok": err is None, "error": err}
        return {"ok": False, "error": f"unknown op {op!r}"}


class TabUI:
    """One browser tab: its session, scene, pilot and GUI."""

    def __init__(self, app: PlaygroundApp, client: viser.ClientHandle, code: str):
        self.app = app
        self.client = client
        self.code = code
        self.closed = False
        self._last_round_cause = ""  # how the last round ended, for the match-end toast
        self._until_started = None  # the "nobody played that round" toast, closed once the round is played
        self._told_next: str | None = None  # the queued bot a match-end toast already named
        self._sheet_paused: Session | None = None  # the match a phone's open panel sheet paused
        self.view = "top"
        self.frames = 0
        self.top_until = time.monotonic() + 3.0  # keep re-aiming the top view until the camera reports
        self.player = "guest"
        arena = app.arena
        self.pilot = PilotInput(KeyMap(arena, arena_class(arena).controller))
        self.pilot.on_press = self._ui_key
        self.pilot.on_renderer = self._renderer_reported
        self.lighting: str | None = None  # "full" or "simple" once known (playground.lighting)
        self.token = app.inputs.register(self.pilot)
        options = dict(
            pilot=self.pilot, player=self.player, best_of=app.best_of, play_all=app.play_all,
            rematch_on_key=app.rematch_on_key, round_seconds=app.round_seconds, countdown=app.countdown,
            result_seconds=app.result_seconds, store=app.store, sides=app.sides,
            recorder_factory=lambda arena, player: self.demos.recorder_for(arena, player), wait_for_pilot=app.wait_for_input,
        )
        self._start_problem: str | None = None  # the server's opponent could not play in this tab: said once built
        try:
            self.session = Session(arena, opponent=app.opponent, **options)
        except Exception as exc:  # noqa: BLE001 - its py: file edited into a syntax error since the server started
            if app.opponent == DEFAULT_OPPONENT:
                raise
            self.session = Session(arena, opponent=DEFAULT_OPPONENT, **options)  # (the tab works; its list offers the rest)
            self._start_problem = (f"{short_name(app.opponent)} cannot play now ({first_line(exc)}), so "
                                   f"{DEFAULT_OPPONENT} plays instead. Fix its file and pick it in the Opponent list.")
            print(f"playground: tab {client.client_id}: {self._start_problem}", file=sys.stderr, flush=True)
        self.runner = SessionRunner(self.session, name=f"tab-{client.client_id}")
        # which match this tab shows: its own, or a host's when joined by code
        self.watching: Session = self.session
        self._view_seat = 0  # the seat the camera was last aimed for (the top view turns for seat 1)
        self._sides_clicked = False  # the last Your seat pick was a click (toasted), not a reload's restore
        self.host: TabUI | None = None  # when this tab sits in another tab's match
        self.guest: TabUI | None = None  # when another tab sits in this tab's match
        self.scene = None
        self.scene_arena = None
        self._scene_lock = threading.Lock()
        self._last_hud = ""
        self.watch_speed = 1  # the Spectate folder's speed pick
        self._injected_at = 0.0
        self._last_state: dict[str, Any] | None = None
        self.opponents = OpponentMenu()  # every dropdown's label <-> spec, under its lock
        self._touch_buttons: list = []
        self._aimed: tuple | None = None  # (aspect, page layout) the top view was last fitted to
        self._panel_folded = False  # a phone's docked panel was minimized once
        self._ladder_opp: str | None = None  # the opponent the Leaderboard's chance line is about
        self._tallied_player: str | None = None  # the name the Tallies panel shows
        self.browser_id: str | None = None  # this browser's id (localStorage), once the page has said it
        self.panels = SerialWorker(f"tab-{client.client_id}-panels")  # tallies/leaderboard/demos refreshes, in order
        self._build_gui()
        self._ensure_scene(arena)
        self._set_lighting(lighting_for(app.lighting, None))
        self.session.viewers.append(self)
        self._inject()

    def _cut_short_key(self) -> str:
        """Whose page this is, for the notes its close leaves (``playground.next_page``): this
        browser's (its localStorage id), or failing that the player's name."""
        return f"browser:{self.browser_id}" if self.browser_id else f"player:{self.player}"

    def _tell_cut_short(self, key: str) -> None:
        """What this browser's last page cut short by closing (a reload): a blind session, a round. Said once here."""
        for title, text, seconds in next_page.take(key):
            self.notify(title, text, "yellow", seconds=seconds)

    @property
    def playing_as(self) -> str:
        """The name this tab's rounds are stored under now: the session's while a new name waits
        for the next round (a recorded round stays whole under the old one), else the box's."""
        return self.session.player if self.session.pending_player is not None else self.player

    # -------------------------------------------------------------- setup
    def _inject(self) -> None:
        self._injected_at = time.monotonic()
        if self.client.client_id not in self.app.server.get_clients():
            # the tab closed while it was set up (a quick reload): viser would warn that the
            # script was queued on a closed connection, which is no fault of anyone's
            return
        src = pilot_script(self.app.inputs.port, self.token, self.pilot.keymap.codes, client_id=self.client.client_id,
                           pad=self.pilot.pad_buttons())
        self.client._websock_connection.queue_message(_messages.RunJavascriptMessage(source=src))

    def run_javascript(self, source: str) -> None:
        """Run ``source`` in this tab's page (nothing if the page has gone)."""
        if self.closed or self.client.client_id not in self.app.server.get_clients():
            return
        self.client._websock_connection.queue_message(_messages.RunJavascriptMessage(source=source))

    def _renderer_reported(self, renderer: str) -> None:
        # on the input server's event loop: the scene messages go from the panels' worker
        self.panels.submit(lambda: self._set_lighting(lighting_for(self.app.lighting, renderer)))

    def _set_lighting(self, lighting: str | None) -> None:
        if lighting is None or lighting == self.lighting or self.closed:
            return
        self.lighting = lighting
        apply_lighting(self.client.scene, lighting)

    def start(self) -> None:
        if self._start_problem is not None:
            self.notify("Opponent replaced", self._start_problem, "yellow", seconds=None)
        self.runner.start()
        self.panels.submit(self.refresh_tallies)
        threading.Thread(target=self._restore_choices, daemon=True).start()
        if self.app.initial_replay is not None:  # replay hook (playground.replay_ui)
            threading.Thread(target=self.replay.open_initial, args=self.app.initial_replay, daemon=True).start()

    def _restore_choices(self) -> None:
        """The player name, and (unless the server named them) the arena and bot last picked,
        live in the browser's localStorage, so a reload keeps them. The arena and bot are
        restored only while nothing of the tab's first match has been played."""
        storage = self.client.local_storage
        try:
            name = storage.get_item(STORE_PLAYER, timeout=20.0)
            arena = storage.get_item(STORE_ARENA, timeout=5.0) if self.app.restore_choices else None
            opponent = storage.get_item(STORE_OPPONENT, timeout=5.0) if self.app.restore_choices else None
            record = storage.get_item(STORE_RECORD, timeout=5.0)
            at_once = storage.get_item(STORE_AT_ONCE, timeout=5.0)
            sides = storage.get_item(STORE_SIDES, timeout=5.0) if self.app.restore_sides else None
            turn = storage.get_item(STORE_TURN, timeout=5.0)
            browser = storage.get_item(STORE_BROWSER, timeout=5.0)
        except Exception:
            return
        if not browser:  # this browser's first visit: an id its later pages share (not its person's name)
            browser = secrets.token_hex(8)
            self._remember(STORE_BROWSER, browser)
        self.browser_id = browser
        self._tell_cut_short(f"browser:{browser}")
        name = (name or "").strip()[:40]
        if name and not self.closed and self.player == "guest":
            self.player = name
            self.name_box.value = name
            self.session.set_player(name, at_once=True)
            self.panels.submit(self.refresh_tallies)
        if record == "1" and not self.closed and not self.rec_box.value:
            self.rec_box.value = True  # its callback builds the recorder, and the toast says it records
        if at_once == "1" and not self.closed:
            self.at_once_box.value = True  # (a switch queued for the next round would surprise a player who ticked it)
        if sides in SIDE_LABELS and not self.closed:
            self.sides_box.value = SIDE_LABELS[sides]  # (its callback tells the session: round 1 takes the seat if unplayed)
        seat, _, seed = (turn or "").partition(":")
        if seat in ("0", "1") and seed.isdigit() and not self.closed:
            self.session.resume_turn(int(seat), int(seed))  # the seat swap goes on across the reload, its pair too
        if self.closed or self.host is not None or self.replay.showing:
            return
        arena = arena if arena in ARENAS else self.session.arena_name
        if arena != self.session.arena_name or (opponent and opponent != self.session.opponent):
            # the loop applies them only if nothing has been played by then (a key meanwhile wins)
            self.session.restore(arena, opponent if opponent in opponent_specs(arena) else None)

    def _show_opponent(self, spec: str) -> None:
        """The Opponent dropdown shows the bot I play (set here: a pick made elsewhere, a
        restore or an arena change moved it; viser calls back with no client, which is ignored)."""
        if self.host is not None or self.blind_panel.locked:
            return
        label = self.opponents.label(spec)
        if label is not None and self.opp_box.value != label:
            self.opp_box.value = label

    def _remember(self, key: str, value: str) -> None:
        try:
            self.client.local_storage.set_item(key, value)
        except Exception:  # a closed tab or an old browser: the choice is just not kept
            pass

    def _ensure_scene(self, arena: str) -> None:
        with self._scene_lock:
            if self.scene is not None and self.scene_arena == arena:
                return
            from playground.scene import ArenaScene

            if self.scene is not None:
                self.scene.remove()
            self.scene = ArenaScene(self.client.scene, arena)
            self.scene_arena = arena
            self._last_state = None
            self.top_until = time.monotonic() + 3.0

    def _build_gui(self) -> None:
        gui = self.client.gui
        app = self.app
        self.hud = HudView(gui.add_markdown("**Arena Playground** — connecting…"), app.inputs, self.token, self.pilot)
        with gui.add_folder("Match"):
            self.name_box = gui.add_text("Player name", initial_value=self.player, hint="Tallies are kept per name")
            arenas = available_arenas()
            self.arena_box = gui.add_dropdown("Arena", arenas, initial_value=app.arena)
            labels = self.opponent_labels(app.arena)
            opp_label = self.opponents.add_unlisted(self.session.opponent)  # --opponent may name any file
            if opp_label not in labels:
                labels.append(opp_label)
            self._initial_labels = list(labels)
            self.opp_box = gui.add_dropdown("Opponent", labels, initial_value=opp_label)
            self.at_once_box = gui.add_checkbox("Switch at once", False, hint="Otherwise the new opponent starts a new match at the next round")
            self.sides_box = gui.add_dropdown("Your seat", tuple(SIDE_LABELS.values()), initial_value=SIDE_LABELS[app.sides],
                                              hint="Seats differ in some arenas: swapping keeps tallies fair")
            self.view_box = gui.add_dropdown("View", ("top", "chase"), initial_value="top")
            self.rec_box = gui.add_checkbox("Record demos", False, hint="Save my rounds as a Minari dataset (playground demos): from this round if it has not started, else the next")
            row = self.round_row = gui.add_button_group("Round", ("Pause", "Rematch"))
        self.demos = DemosPanel(self, self._initial_labels)  # the "Demonstrations" folder
        self.replay = ReplayPanel(self)  # the "Replay" folder: timeline and play from here
        with gui.add_folder("Controls"):
            self.controls_md = gui.add_markdown(self._controls_text(self.session.arena_name))
            self.touch_folder = gui.add_folder("Touch buttons", expand_by_default=False)
        with gui.add_folder("Tallies"):
            self.tally_md = gui.add_markdown("_no rounds yet_")
            self.plot = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1)),
                series=(viser.uplot.Series(label="round"), viser.uplot.Series(label="score %", stroke="#4dabf7", width=2)),
                # x is the round number: without time=False uPlot reads it as a Unix time
                scales={"x": viser.uplot.Scale(time=False), "y": viser.uplot.Scale(range=SCORE_AXIS)},
                # whole rounds on x (never "1.5"), 0/50/100 on y; the legend would only say "--" until hovered
                axes=(viser.uplot.Axis(incrs=ROUND_TICKS), viser.uplot.Axis(incrs=(10.0, 25.0, 50.0, 100.0))),
                legend=viser.uplot.Legend(show=False),
                padding=(12, 12, 0, 0),  # (top: the "100" label is not cut off)
                title="Running score (%)",
                aspect=2.0,
            )
        with gui.add_folder("Leaderboard"):
            self.ladder_md = gui.add_markdown("_no rated games yet_")
        self.blind_panel = BlindPanel(self, self._initial_labels)
        with gui.add_folder("Spectate", expand_by_default=False):
            self.spec_box = gui.add_dropdown("Seat 0 bot", self._initial_labels, initial_value=SPECTATOR_BOT)
            # (a button group shows no pick of its own: its label says the one in force)
            self.speed_box = gui.add_button_group("Speed: 1×", tuple(f"{s}×" for s in SPECTATE_SPEEDS))
            self.watch_btn = gui.add_button("Watch bot vs bot")
            self.play_btn = gui.add_button("Take my seat back")
        with gui.add_folder("Play a friend", expand_by_default=False):
            self.code_md = gui.add_markdown(self._own_code_text())
            self.join_box = gui.add_text("Join code", initial_value="")
            self.join_btn = gui.add_button("Join match")
            self.leave_btn = gui.add_button("Leave match", visible=False)
        self._build_touch()

        @self.name_box.on_update
        def _(_e) -> None:
            self.player = (self.name_box.value or "").strip()[:40] or "guest"
            self.session.set_player(self.player)
            host = self.host
            if host is not None:  # I sit in a friend's match: my seat there goes by the new name too
                host.session.rename_guest(self.pilot, self.player)
                if host.guest is self:  # (not if I left meanwhile: its text is the host's own again)
                    host.code_md.content = f"{host._own_code_text()}  \nA friend ({self.player}) is in your match."
            try:
                self.client.local_storage.set_item(STORE_PLAYER, self.player)
            except Exception:
                pass
            self.panels.submit(self.refresh_tallies)

        @self.arena_box.on_update
        def _(e) -> None:
            if e.client is None:
                return  # our own update, following the match (a replay or a restore moved it)
            if self.host is not None:  # in a friend's match: their arena (and not remembered for a reload)
                self.notify("Arena is the host's choice", "Leave the joined match to change arenas.", "yellow")
                self.arena_box.value = self.watching.arena_name
                return
            self.change_arena(self.arena_box.value)
            self._remember(STORE_ARENA, self.arena_box.value)

        @self.opp_box.on_update
        def _(e) -> None:
            # e.client None: our own relisting (viser resets a value that left the options and
            # calls back at once), never a pick; "?" shows while a blind session hides the bot
            if e.client is None or self.blind_panel.locked:
                return
            spec = self.offered_spec(self.opp_box.value)
            if spec is None:
                return
            guest = self.guest
            if guest is not None:  # a friend plays me: a bot would silently unseat them
                self.notify("A friend is in your match", f"{guest.player} plays you; when they leave, your bot comes back.", "yellow")
                self._show_opponent(self.session._bot_before_friend)
                return
            # the loop thread decides (a switch may be queued that this pick calls off)
            if self.session.set_opponent(spec, at_once=self.at_once_box.value) is not None:
                # refused (the notice says why): the list shows who plays, and the pick is not kept
                pending = self.session.pending_opponent
                self._show_opponent(pending[0] if pending is not None else self.session.opponent)
                return
            self._remember(STORE_OPPONENT, spec)

        @self.rec_box.on_update
        def _(_e) -> None:
            on = bool(self.rec_box.value)
            if on:  # build the recorder here, not in the 60 Hz loop (Minari imports take a while)
                try:
                    self.demos.recorder_for(self.session.arena_name, self.player)
                except Exception as exc:
                    self.notify("Cannot record", str(exc), "red")
                    self.rec_box.value = False  # the box says what happens: nothing is recorded
                    return
            self.session.set_recording(on)
            self._remember(STORE_RECORD, "1" if on else "0")

        @self.at_once_box.on_update
        def _(e) -> None:
            if e.client is not None:  # a click, not the restore
                self._remember(STORE_AT_ONCE, "1" if self.at_once_box.value else "0")

        @self.sides_box.on_update
        def _(e) -> None:
            sides = next((k for k, v in SIDE_LABELS.items() if v == self.sides_box.value), None)
            if sides is None or sides == self.session.sides:  # (a value no option has; the same pick again)
                return
            self._sides_clicked = e.client is not None  # (the session's "sides" event toasts a click, not the restore)
            self.session.set_sides(sides)
            if e.client is not None:
                self._remember(STORE_SIDES, sides)
            if e.client is not None and self.host is not None:  # (my own match is paused meanwhile: no event reaches me)
                self.notify("Your seat", f"{self.sides_box.value.capitalize()} in your own match; a friend's match "
                            "goes by theirs.", "blue")

        @self.view_box.on_update
        def _(_e) -> None:
            self.view = self.view_box.value
            self.top_until = time.monotonic() + 1.0

        @row.on_click
        def _(e) -> None:
            if e.target.value in ("Pause", "Resume"):
                self.watching.toggle_paused()
            elif self.watching is not self.session or not self.blind_panel.refuses_rematch():
                self.watching.rematch()

        @self.speed_box.on_click
        def _(e) -> None:
            self.watch_speed = int(e.target.value.rstrip("×"))  # also picked before watching: Watch uses it
            self.session.set_speed(self.watch_speed)
            self.speed_box.label = f"Speed: {self.watch_speed}×"

        @self.watch_btn.on_click
        def _(_e) -> None:
            spec = self.offered_spec(self.spec_box.value)
            if spec is not None:
                self.session.spectate(spec, speed=self.watch_speed)

        @self.play_btn.on_click
        def _(_e) -> None:
            self.session.spectate(None)

        @self.join_btn.on_click
        def _(_e) -> None:
            self.join((self.join_box.value or "").strip().upper())

        @self.join_box.on_update
        def _(e) -> None:
            # viser sends the box on every keystroke, Enter included, so Enter cannot be told
            # apart: a complete code joins as it is typed (a phone keyboard needs no Enter then)
            code = (self.join_box.value or "").strip().upper()
            if e.client is not None and len(code) == JOIN_CODE_LENGTH and self.host is None:
                self.app.inputs.send(self.token, {"t": "done_typing"})  # the keys drive again, not type the code
                self.join(code)

        @self.leave_btn.on_click
        def _(_e) -> None:
            self.leave()

    # -------------------------------------------------------------- the discard key, opponent lists, touch buttons
    def _ui_key(self, code: str) -> None:
        """A UI key went down (input thread)."""
        if code == DISCARD_KEY and self.host is None:
            self.session.discard_last(DISCARD_SECONDS)

    def refresh_opponents(self) -> None:
        """Re-list the opponents (a new checkpoint in the models folder), keeping the choices.
        Under the tab's list lock: the checkpoint watch, a clone training's end and an arena
        switch each re-list from their own thread."""
        with self.opponents.lock:
            arena = self.session.arena_name
            old = self.opponents.snapshot()
            current = [(box, old.get(box.value, box.value)) for box in (self.opp_box, self.spec_box, self.demos.assist_box)]
            labels = self.opponent_labels(arena)
            for box, spec in current:
                if box is self.opp_box and self.blind_panel.locked:  # it shows "?" until the reveal re-lists it
                    continue
                opts = (["off"] if box is self.demos.assist_box else []) + labels
                label = self.opponents.label(spec)
                if label is None and spec not in opts:  # e.g. a checkpoint outside the listed folders
                    label = self.opponents.add_unlisted(spec)
                    opts.append(label)
                box.options = opts
                box.value = label if label is not None else spec
            self.blind_panel.relist(labels)
            self.replay.offer_opponents()

    def checkpoints_changed(self, added: list) -> None:
        """Checkpoint files came or went: re-list them, and name the new ones this arena can play."""
        if self.closed:
            return
        with self.opponents.lock:
            before = set(self.opponents.specs())
            self.refresh_opponents()
            files = {p.resolve() for p in added}
            new = [label for label, spec in self.opponents.snapshot().items() if spec not in before
                   and (path := listed_file(spec)) is not None and (locate_file(str(path)) or path.resolve()) in files]
        if new:
            self.notify("New in the Opponent list", ", ".join(new), "blue")

    def offered_spec(self, label: str) -> str | None:
        """The bot behind a dropdown label this tab was offered, or None (said in a notice).
        A browser can send any value, and a spec may name code to run (``py:``), so only
        what the server listed is ever built."""
        spec = self.opponents.spec(label)
        if spec is None:
            self.notify("Not on the list", f"{label!r} is not one of the bots this server offers.", "red")
        return spec

    def opponent_labels(self, arena: str) -> list[str]:
        """List ``arena``'s bots afresh (the shipped, the models folder's, ``serve --opponent``'s);
        their labels."""
        extra = tuple(s for s, arenas in self.app.extra_opponents.items() if arena in arenas)
        return self.opponents.relist(opponent_specs(arena, extra=extra))

    def _build_touch(self) -> None:
        for b in self._touch_buttons:
            b.remove()
        self._touch_buttons = []
        with self.touch_folder:
            for label, control, value in self.pilot.keymap.touch:
                btn = self.client.gui.add_button(label)

                def hold(_e, control=control, value=value) -> None:
                    self.pilot.touch(control, value, hold_seconds=TOUCH_HOLD_SECONDS)

                btn.on_hold(hold, callback_hz=TOUCH_REPEAT_HZ)
                self._touch_buttons.append(btn)

    # -------------------------------------------------------------- actions
    def change_arena(self, name: str) -> None:
        if self.host is not None:
            self.notify("Arena is the host's choice", "Leave the joined match to change arenas.", "yellow")
            return
        try:
            self.session.set_arena(name)
        except Exception as exc:
            self.notify("Unknown arena", str(exc), "red")
            return
        # Keymap, controls panel, opponents follow on the "arena" event (loop thread).

    def _send_keys(self) -> None:
        """Tell pilot.js which keys to capture and which buttons its touch pad draws."""
        self.app.inputs.send(self.token, {"t": "keys", "codes": self.pilot.keymap.codes, "pad": self.pilot.pad_buttons()})

    def _apply_keymap(self, arena: str) -> None:
        self.pilot.set_keymap(KeyMap(arena, arena_class(arena).controller))
        self._send_keys()
        self.controls_md.content = self._controls_text(arena)
        self._build_touch()

    def _own_code_text(self) -> str:
        return f"Your join code: **{self.code}** — a friend enters it in their tab to play you."

    def join(self, code: str) -> None:
        app = self.app
        with app.lock:
            host = app.codes.get(code)
        if host is None:
            self.notify("No such match", f"No open tab has join code {code!r}.", "red")
            return
        if host is self:
            self.notify("That is your own code", "Give it to a friend: they enter it in their tab.", "yellow")
            return
        if self.host is not None:
            self.notify("Already joined", "Leave the current match first.", "yellow")
            return
        with app.lock:  # check and claim the seat at once: two tabs joining together get one seat
            full = host.guest is not None or host.host is not None or host.session.spectating
            if not full:
                host.guest = self
                self.host = host
        if full:
            self.notify("That match is full", f"Match {code} already has two players.", "red")
            return
        self.replay.hide()  # its Back / Play from here act on my own match, not the joined one
        self.session.set_paused(True)
        if self in self.session.viewers:
            self.session.viewers.remove(self)
        self.watching = host.session
        if self.arena_box.value != host.session.arena_name:  # the match I am in is the host's arena
            self.arena_box.value = host.session.arena_name
        self._apply_keymap(host.session.arena_name)
        def joined(blind: bool) -> None:  # loop thread: whether a blind session is on is decided there
            if not blind:
                host.notify("A friend joined", f"{self.player} plays you now.", "green")
            else:
                host.notify("The person joined", "They play your blind session's person rounds." if host.session.blind.has_person
                            else "Your blind session has no person rounds: they watch.", "green")

        # in a blind session they play its person rounds; otherwise plain human vs human
        host.session.blind_guest(self.pilot, self.player, then=joined)
        host.session.viewers.append(self)
        self.leave_btn.visible = True
        self.join_btn.visible = False
        # my own code leads nowhere while I sit in another match (it counts as full)
        self.code_md.content = f"You are playing in match **{code}**. *Leave match* to go back to your own."
        host.code_md.content = f"{host._own_code_text()}  \nA friend ({self.player}) is in your match."
        self.notify("Joined", f"You are playing in match {code}.", "green")
        self.panels.submit(self.refresh_tallies)

    def leave(self, host_gone: bool = False) -> None:
        host = self.host
        if host is None:
            return
        if self in host.session.viewers:
            host.session.viewers.remove(self)
        host.guest = None
        host.code_md.content = host._own_code_text()
        if not host_gone:
            def left(blind: bool) -> None:
                if blind:
                    host.notify("The person left", "Person rounds wait until someone joins with your code.", "yellow")
                else:
                    host.notify("Your friend left", "A bot plays you again.", "yellow")

            host.session.blind_guest(None, then=left)
        self.host = None
        self.watching = self.session
        if self.arena_box.value != self.session.arena_name:
            self.arena_box.value = self.session.arena_name
        self._apply_keymap(self.session.arena_name)
        if self not in self.session.viewers:
            self.session.viewers.append(self)
        self.session.set_paused(False)
        self.leave_btn.visible = False
        self.join_btn.visible = True
        self.code_md.content = self._own_code_text()
        self.panels.submit(self.refresh_tallies)  # my own match's tallies and ladder, not the friend's
        host.panels.submit(host.refresh_tallies)

    def _controls_text(self, arena: str) -> str:
        """The Controls folder: what the arena asks of a player (soccer: which goal is theirs), then the keys.
        (In the panel, not the HUD: a taller HUD pushed the top view's arena aside.)"""
        objective = arena_class(arena).objective if arena in ARENAS else ""
        return (f"**Your aim:** {objective}.\n\n" if objective else "") + self.pilot.keymap.markdown()

    def notify(self, title: str, body: str, color: str | None = None, seconds: float = 4.0):
        """Show a toast; its handle (None if the page has gone), for one that should close early."""
        if self.closed:
            return None
        try:
            # a joined person's page hides the host's blind opponents as the host's page does
            panel = self.host.blind_panel if self.host is not None else self.blind_panel
            title, body = panel.scrub(title), panel.scrub(body)
            return self.client.add_notification(title, body, auto_close_seconds=seconds, color=color)
        except Exception:
            return None

    def _close_session(self) -> None:
        try:
            self.session.close()  # records a round in progress as abandoned
        finally:
            self.app.closing_done(self)

    def _stop_stuck_bot(self, seconds: float = 2.0) -> None:
        """The tab closes while a bot's call holds its loop: stop that call (asked again until it
        lands in the bot's own code), so the loop ends and the round is stored as abandoned."""
        calls, deadline = self.session.bot_calls, time.monotonic() + seconds
        while self.runner.alive and time.monotonic() < deadline:
            call = calls.current()
            if call is not None:
                calls.stop(call, f"its tab closed while its {call.label} was running")
            self.runner.join(0.1)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.app.closing_started(self)  # (the server waits for its round to be stored before it closes the store)
        if self.guest is not None:
            guest = self.guest
            guest.notify("The host left", "Back to your own match.", "yellow")
            guest.leave(host_gone=True)
        if self.host is not None:
            self.leave()
        run = self.session.blind or (self.blind_panel.run if self.blind_panel.active else None)
        if run is not None and (not run.complete or run.question is not None):  # closing ends it: the next tab says so
            note_cut_short(self._cut_short_key(), run)  # (the schedule may be done with its last answer still open)
        elif self.host is None and self.browser_id and (note := self.session.cut_short_note()) is not None:
            # a round of mine under way, told to this browser's next page (not by name: "guest" is many people)
            next_page.leave(self._cut_short_key(), "Your last round was cut short", note)
        self.session.viewers.clear()
        self.replay.close()
        self.runner.stop()
        if self.runner.alive and math.isfinite(self.app.stall_watch.stop_seconds):  # stuck in a bot's call: stop it
            self._stop_stuck_bot()
        if self.runner.alive:  # (--stop-stuck-bots 0, or a call blocked outside Python): closed when it returns
            log(f"playground: tab {self.client.client_id} closed while its game loop is stuck; its round is stored "
                "as abandoned if the bot ever returns")
        self.runner.when_done(self._close_session)
        self.panels.close()
        self.app.inputs.unregister(self.token)
        with self._scene_lock:
            if self.scene is not None:
                try:
                    self.scene.remove()
                except Exception:
                    pass

    # -------------------------------------------------------------- viewer protocol (loop thread)
    def on_frame(self, session: Session, state: dict[str, Any]) -> None:
        if self.closed or session is not self.watching or self.replay.showing:  # a replay draws itself
            return
        if session.arena_name != self.scene_arena:
            self._ensure_scene(session.arena_name)
        scene = self.scene
        if scene is None:
            return
        self.frames += 1
        if not self.pilot.connected and time.monotonic() - self._injected_at > 1.5:
            # the script can be lost when a page's viser socket reconnects while loading: resend
            # (pilot.js is idempotent); stops once its input stream is up
            self._inject()
        if not _same(state, self._last_state):  # a still scene sends nothing: the page idles
            scene.update(state)
            self._last_state = state
        seat = self.seat
        scene.paint(None if session.spectating else seat)  # my own seat green, whichever it is this round
        scene.mark(None if session.spectating else seat)  # and "you" beside my own entity
        if seat != self._view_seat:  # a new round in the other seat, a join, a branch: my own side at the bottom
            self._view_seat = seat
            self.top_until = time.monotonic() + 1.0
        self.aim_camera(scene, seat, self.frames)
        if self.frames % HUD_EVERY == 0:
            self._pause_for_sheet(session)
            self._update_hud(session)
            self.demos.update()

    def _pause_for_sheet(self, session: Session) -> None:
        """A phone's panel sheet, open, hides the touch pad and most of the arena: my own match
        waits meanwhile, and plays on when it is folded (a pause of my own is left alone)."""
        mine = session is self.session and self.host is None and self.guest is None and not session.spectating
        if self.pilot.sheet_open and mine and not session.paused and self._sheet_paused is None:
            self._sheet_paused = session
            session.set_paused(True)
            self.notify("Paused while the panel is open", "Fold it (tap its bar) to play on.", "blue", seconds=2.5)
        elif self._sheet_paused is not None and (not self.pilot.sheet_open or not mine):
            # the sheet folded, or the match became a friend's or a bots' one: the pause it made ends either way
            paused, self._sheet_paused = self._sheet_paused, None
            if paused.paused and self.host is None:  # (away in a friend's match: my own waits, as joining left it)
                paused.set_paused(False)

    def aim_camera(self, scene, seat: int, frame: int) -> None:
        """Chase: follow ``seat`` every frame; top: re-aim every 15 frames until the camera
        settles, and again whenever the window's shape or the page's layout changes (a
        resized window, a panel opened, the HUD grown: pilot.js reports where the arena fits)."""
        if self.pilot.small_screen and not self._panel_folded:
            # a phone: the docked panel (landscape; in portrait viser shows a bottom sheet,
            # which pilot.js folds) would take half the screen; its rail opens it again
            self._panel_folded = True
            self.client.gui.main_panel.minimize()
        if self.view == "chase":
            scene.set_view(self.client, "chase", seat=seat)
            return
        cam = self.client.camera._state
        layout = (round(cam.image_width / max(cam.image_height, 1), 3), json.dumps(self.pilot.view))
        if layout != self._aimed or (time.monotonic() < self.top_until and frame % 15 == 0):
            self._aimed = layout
            scene.set_view(self.client, "top", seat=seat, frame=self.pilot.view)

    def on_event(self, session: Session, kind: str, data: dict[str, Any]) -> None:
        if self.closed:
            return
        self.blind_panel.on_event(session, kind, data)
        me = self.seat
        if kind == "round_end" and self.host is not None and session.blind is not None and session.them.kind == "bot":
            return  # a blind session's person: a hidden bot played their seat, its result is not theirs
        if kind == "round_end":
            outcome = data["outcome"]  # (the host's: a joined friend's is the other)
            if self.host is not None and outcome in ("win", "loss"):
                outcome = "loss" if outcome == "win" else "win"
            if outcome == "abandoned" and not data.get("said") and not session.spectating:
                why = data.get("why") or "a change of match"
                self.notify(f"Round {data['round']} abandoned", f"{why[0].upper()}{why[1:]} cut it short. {ABANDONED_NOTE}",
                            "yellow", seconds=4.0)
            elif outcome != "abandoned":
                cause = cause_text(data.get("cause") or "", session.arena.end_causes, data.get("detail") or "")
                self._last_round_cause = cause
                if data.get("ends_match"):
                    pass  # the match's toast, next, says how it ended: one toast, not two stacked over the arena
                elif session.spectating:  # two bots: name the winner (the seat-0 "WIN" would be nobody's)
                    w = data.get("winner")
                    title = "draw" if w is None else f"{self.bot_label(session.seats[w].name)} wins"
                    self.notify(f"Round {data['round']}: {title}", cause, "gray", seconds=2.5)
                else:  # short-lived: the HUD keeps the result, and toasts stack over the arena
                    self.notify(f"Round {data['round']}: {outcome.upper()}", cause,
                                {"win": "green", "loss": "red"}.get(outcome, "gray"), seconds=2.5)
            self.panels.submit(self.refresh_tallies)
            if session is self.session:
                self.app.tallies_changed(self.playing_as, session.arena_name, self)
                if session.last_turn is not None:  # (a reload goes on from it: the other seat next)
                    self._remember(STORE_TURN, "{}:{}".format(*session.last_turn))
        elif kind == "round_start":
            if self.opponent_of_mine(session).name != self._ladder_opp:  # a queued opponent switch applied
                self.panels.submit(self.refresh_leaderboard)
            if self.playing_as != self._tallied_player:  # a name given during the last round took over
                self.panels.submit(self.refresh_tallies)
        elif kind == "match_end" and session.branched:  # the one round played on from a replay
            w = data["winner"]
            result = "a draw" if w is None else ("won" if w == me else "lost")
            self.notify(f"Round from the replay: {result}", f"{self._last_round_cause}. Not tallied. Press Rematch or "
                        "Back to my match for a new match.", "blue")
        elif kind == "match_end":
            w = data["winner"]
            wins = data["wins"]
            if w is None:
                text = "Match drawn"
            elif session.spectating:
                text = f"{self.bot_label(session.seats[w].name)} won the match"
            else:
                text = "You won the match" if w == me else "You lost the match"
            queued = session.pending_opponent[0] if session.pending_opponent is not None else None
            if queued is not None:  # the switch starts the next match by itself: no Rematch to press
                again = f"{self.bot_label(queued)} plays next, in a new match that starts by itself."
                self._told_next = queued  # (its "Opponent switched" would stack a second toast on this one)
            elif session.spectating:
                again = "Press Rematch to watch again."
            elif session.rematch_on_key:
                again = "Press Rematch, or any key or button, to play again."
            else:
                again = "Press Rematch to play again."
            self.notify(text, f"{wins[me]}–{wins[1 - me]} in rounds (the last: {self._last_round_cause}). {again}", "blue")
        elif kind == "opponent" and self.host is not None:
            pass  # I sit in a friend's match: its other side is me ("Joined" said so), not news to toast
        elif kind == "opponent":
            spec = self.bot_label(data["spec"])
            if data["when"] == "next_round":
                self.notify("Opponent switch queued", f"{spec} plays from the next round, which starts a new match "
                            "(a match is against one opponent; every round still counts in the tallies).", "blue")
            elif data["when"] == "kept":
                self.notify("Opponent switch called off", f"{spec} plays on.", "blue")
            else:
                told, self._told_next = self._told_next, None
                if not data.get("said") and not data.get("restored") and not (data["when"] == "applied" and data["spec"] == told):
                    # (an arena switch's fallback has its own notice; a match's end toast named the queued bot;
                    # a reload's restore puts back the person's own last pick, which the list shows)
                    self.notify("Opponent switched", f"Now playing {spec}.", "green")
                self._show_opponent(session.them.name)
                self.panels.submit(self.refresh_tallies)
        elif kind == "error":
            first, _, rest = data["message"].partition("\n")
            if rest:  # a traceback (a py: bot's file that does not load): the terminal gets it whole
                if self.host is None:
                    log(f"playground: {data['message']}", flush=True)
                first += " (the terminal running playground shows the traceback)"
            self.notify("Problem", first, "red")
        elif kind == "notice":
            shown = self.notify(data["title"], data["message"], data.get("color"), seconds=6.0)
            if data.get("until") == "started":  # ("press a key to play it again": wrong once a key did)
                self._until_started = shown
        elif kind == "started" and self._until_started is not None:
            shown, self._until_started = self._until_started, None
            try:
                shown.remove()
            except Exception:  # closed already, or the page has gone
                pass
        elif kind == "bot_failed":
            if self.host is None:  # the whole message, with the bot's traceback, where its author looks
                print(f"playground: bot {data['spec']} failed: {data['message']}", file=sys.stderr, flush=True)
            first = (data["message"].splitlines() or ["its error says nothing"])[0]
            after = (f"The round was abandoned; {self.bot_label(data['replaced_by'])} plays from a new match."
                     if data["replaced_by"] else "It no longer drives your seat; your keys do.")
            self.notify(f"Bot {self.bot_label(data['spec'])} failed", f"{first}. {after} Fix it and pick it "
                        "again (the terminal running playground shows the traceback).", "red", seconds=12.0)
        elif kind == "arena" and session is self.session and self.host is None:
            name = data["name"]
            if self.arena_box.value != name:
                self.arena_box.value = name
            self._apply_keymap(name)
            self.replay.arena_changed(name)
            with self.opponents.lock:
                labels = self.opponent_labels(name)
                self.opp_box.options = labels
                self.spec_box.options = labels
                self.demos.assist_box.options = ["off"] + labels
                self.blind_panel.set_options(labels)
                assist = session.me.policy.spec if session.me.assisted else None
                alabel = self.opponents.label(assist) if assist else None
                self.demos.assist_box.value = alabel or "off"
                self.replay.offer_opponents(recorded_first=True)  # a replay that moved the match to its arena
                self._show_opponent(session.them.name)
            self.panels.submit(self.refresh_tallies)
        elif kind == "arena" and self.host is not None:
            self._apply_keymap(data["name"])
        elif kind == "discarded":
            if data["decisions"]:
                self.notify("Discarded", f"The last {data['seconds']:g} s of this round ({data['decisions']} decisions) will not be saved.", "yellow")
            else:
                self.notify("Nothing to discard", data.get("reason") or "no recorded decisions", "gray")
        elif kind == "tagged":
            when = "this round" if data["when"] == "now" else "the next round"
            self.notify("Tagged", f"{data['tag']!r} on {when}.", "blue")
        elif kind == "assist":
            if self.host is None and self.pilot.takeover_pad != bool(data["spec"]):  # a phone needs a button to hold instead of T
                self.pilot.takeover_pad = bool(data["spec"])
                self._send_keys()
            if data["spec"]:
                self.notify("Bot drives you", f"{self.bot_label(data['spec'])} drives your seat; hold T to take over (on a touch screen: the pad's take over button).", "blue")
            else:
                self.notify("You drive", "Your keys drive your seat again.", "blue")
        elif kind == "recording":
            self.demos.invalidate()  # the panel refreshes on the next HUD tick
            when = "from this round" if data.get("this_round") else "from the next round"
            self.notify("Recording" if data["on"] else "Recording off",
                        f"Your rounds are saved as demonstrations {when}." if data["on"] else "Rounds are no longer saved.", "blue")
        elif kind == "sides" and self._sides_clicked:
            when = "from this round (nothing of it was played)" if data["when"] == "now" else "from the next round"
            self.notify("Your seat", f"{SIDE_LABELS[data['sides']].capitalize()} {when}.", "blue")
        elif kind == "spectate":
            self.notify("Spectating" if data["spec"] else "Your seat", f"{data['spec']} in seat 0 at {data['speed']}×" if data["spec"] else "You pilot your seat again.", "blue")

    def _update_hud(self, session: Session) -> None:
        guest = self.host is not None
        snap = session.snapshot()
        seat = snap["mine"] if not guest else 1 - snap["mine"]  # (as the snapshot sits: a round may start meanwhile)
        snap = self.blind_panel.mask(snap, seat, guest)
        if self._sheet_paused is session:
            snap = {**snap, "paused_by": "sheet"}
        text = hud_markdown(snap, seat, self.pilot.takeover, self.blind_panel.hud_lines(snap, guest),
                            label=self.bot_label, guest=guest)
        pause_label = "Resume" if snap["paused"] else "Pause"
        if self.round_row.options[0] != pause_label:
            self.round_row.options = (pause_label, "Rematch")
        if text != self._last_hud:
            self._last_hud = text
            self.hud.content = text
        else:
            self.hud.sync()

    def blind_elsewhere(self) -> bool:
        """Another tab of this player runs a blind session: this one's tables would name its
        hidden opponents as their rounds are stored, so they wait until it is over."""
        with self.app.lock:
            tabs = list(self.app.tabs.values())
        return any(t is not self and not t.closed and t.blind_panel.active and t.playing_as == self.playing_as
                   for t in tabs)

    def refresh_tallies(self) -> None:
        store = self.app.store
        if store is None or self.closed or self.blind_panel.tallies():
            return
        if self.blind_elsewhere():
            self.tally_md.content = "_hidden while your blind session runs in another tab_"
            self.ladder_md.content = "_hidden while your blind session runs in another tab_"
            return
        session = self.watching
        arena = session.arena_name
        opponent = self.opponent_of_mine(session).opponent_name
        player = self._tallied_player = self.playing_as
        try:
            rows = store.tallies(player, arena, conditions=session.conditions)
            curve = store.running_score(player, arena, opponent, conditions=session.conditions)
        except Exception as exc:
            self.tally_md.content = f"_tallies unavailable: {exc}_"
            return
        labels = self.opponents.table_labels([t.opponent for t in rows] + [opponent])
        self.tally_md.content = tallies_markdown(player, arena, rows, label=labels.get, conditions=session.conditions)
        title = f"Running score (%) vs {labels[opponent]}"
        if self.plot.title != title:
            self.plot.title = title
        if curve:
            y = np.asarray(curve, float)
            self.plot.data = (np.arange(1, len(y) + 1, dtype=float), y)
        else:
            self.plot.data = (np.zeros(1), np.zeros(1))
        if self.plot.visible != bool(curve):  # no games yet: no plot, rather than a made-up point at 0%
            self.plot.visible = bool(curve)
        self.refresh_leaderboard()

    def refresh_leaderboard(self) -> None:
        """The arena's people-and-bots ladder (``playground.ratings``) and my chance vs the current opponent.

        Runs where ``refresh_tallies`` runs (on the tab's ``panels`` worker after tab start, a
        round, an arena or opponent change), never on the 60 Hz loop.
        """
        store = self.app.store
        if store is None or self.closed or self.blind_panel.ladder():
            return
        session = self.watching
        opp = self.opponent_of_mine(session)
        self._ladder_opp = opp.name
        try:
            ratings = leaderboard(store, session.arena_name, conditions=session.conditions)
            labels = self.opponents.table_labels([r.name for r in ratings if r.kind == "bot"] + [opp.name])
            md = ladder_markdown(
                ratings, session.arena_name, self.player, opp.name, "bot" if opp.kind == "bot" else "human", label=labels.get,
                conditions=session.conditions,
            )
            # (the narrow panel broke "25.0 ± 8.3" over two lines: one unbreakable value)
            self.ladder_md.content = md.replace(" ± ", f"{NBSP}±{NBSP}")
        except Exception as exc:
            self.ladder_md.content = f"_leaderboard unavailable: {exc}_"

    @property
    def seat(self) -> int:
        """The arena seat this tab's person sits in now: my own match's ``mine`` (a branch's seat,
        seat 0 while watching bots), or the other seat of a friend's match I joined."""
        mine = self.watching.mine
        return mine if self.host is None else 1 - mine

    def opponent_of_mine(self, session: Session):
        """Who this tab's person plays in ``session``, by side (seats swap between rounds): their
        side for the host, the host's own for a tab that joined."""
        return session.them if self.host is None else session.me

    def bot_label(self, spec: str) -> str:
        """A bot as this tab's Opponent list names it ("Tank DQN (tank_dqn.safetensors)"), else
        by its short name: the HUD and the notices use the list's name, so one bot has one name."""
        if self.blind_panel.active:  # (its notices scrub names they know: short ones)
            return short_name(spec)
        return self.opponents.label(spec) or short_name(spec)

    # -------------------------------------------------------------- test hooks
    def debug_state(self) -> dict[str, Any]:
        snap = self.session.snapshot()
        state = self.session.render_state()
        return {
            "client_id": self.client.client_id,
            "code": self.code,
            "session": snap,
            "watching_own": self.watching is self.session,
            "seat": self.seat,
            "render": _jsonable(state),
            "recent_events": list(self.session.recent_events),
            "pilot": {
                "connected": self.pilot.connected,
                "held": sorted(self.pilot.held),
                "events_received": self.pilot.events_received,
                "controls": self.pilot.peek().tolist(),
                "small_screen": self.pilot.small_screen,
                "sheet_open": self.pilot.sheet_open,
                "view": self.pilot.view,  # the layout pilot.js reported (where the top view fits the arena)
                "renderer": self.pilot.renderer,
                "latency_ms": self.pilot.latency_ms()[-500:],
                "latency_split_ms": {k: v[-500:] for k, v in self.pilot.latency_split_ms().items()},
            },
            "runner": self.runner.stats(),
            "demos": {"summary": self.demos.summary, "panel": self.demos.md.content},
            "training": self.demos.training.status() if self.demos.training is not None else None,
            "opponent_options": list(self.opp_box.options),
            "score_plot": {"title": self.plot.title, "x": [float(v) for v in self.plot.data[0]],
                           "y": [float(v) for v in self.plot.data[1]],
                           "y_range": list(self.plot.scales["y"]["range"])},
            "switch_at_once": self.at_once_box.value,
            "browser_id": self.browser_id,
            "blind_panel": {"active": self.blind_panel.active, "locked": self.blind_panel.locked,
                            "picked": self.blind_panel.picked(),
                            "rounds_per_opponent": self.blind_panel.rounds_box.value, "status": self.blind_panel.status_md.content},
            "camera": _camera(self.client),
            "lighting": self.lighting,
            "replay": _jsonable(self.replay.debug_state()),
        }


def _same(a, b) -> bool:
    """Deep equality of two render states (dicts, lists, floats, numpy arrays)."""
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and bool(np.array_equal(a, b))
    return a == b


def _camera(client: viser.ClientHandle) -> list[float] | None:
    try:
        return [float(v) for v in client.camera.position] + [float(v) for v in client.camera.look_at]
    except Exception:
        return None


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x
