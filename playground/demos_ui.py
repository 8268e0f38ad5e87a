"""The "Demonstrations" folder of a tab: what is recorded, curation, takeover, and a clone.

A REC indicator and this player's recorded rounds and minutes per opponent in the current
arena, recording or not (the recorder's dataset summary, re-read off the loop when the tab
opens, the name or arena changes, recording is switched and a round is saved, by this tab or
another of the same player, never per tick); *Discard last 5 s* (or the X key) drops the end of the round being recorded (enabled
while that round holds decisions); *Round tag* tags it; *Bot drives me* is takeover training
(a bot drives my seat, hold T to take over; those decisions are recorded with
``takeover=True``); *Train a bot from my recordings* (enabled whenever the dataset has
rounds) runs ``playground train ARENA dagger`` in a background process
(``playground.clone_training``) with a progress bar and the run's stage, and the finished
checkpoint, with its evaluation games, joins the opponent dropdowns; the clone it replaces
is kept as ``….prev.safetensors``, as the button's hint says. A run belongs to the player and
arena, not the tab: a reloaded tab of the same name shows it and gets its "ready" notice.

The tab's *Record demos* checkbox (in the Match folder) turns recording on; the recorders,
one per (arena, player), live here, and the tab's ``Session`` gets them through
``recorder_for``.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

from playground.clone_training import (AlreadyTraining, clock_time, clone_path, latest_training, previous_clone_path,
                                       results_text, start_training)
from playground.hud import NB_HYPHEN
from playground.opponents import clipped
from playground.pilot import DISCARD_KEY, DISCARD_SECONDS
from playground.recorder import rounds_saved_here

TRAIN_HINT = "Behavioural cloning from your dataset, in the background; the bot joins the opponent list"

if TYPE_CHECKING:  # pragma: no cover
    from playground.app import TabUI


class DemosPanel:
    def __init__(self, tab: TabUI, bot_labels: list[str]):
        self.tab = tab
        self._recorders: dict[tuple[str, str], Any] = {}
        self._recorders_lock = threading.Lock()
        self._read_key: tuple | None = None  # (arena, player, episodes saved) the dataset was last asked for
        self._reads_wanted = self._reads_done = 0  # refreshes asked for / run: a burst of asks reads once
        self.dataset_reads = 0  # summaries read from disk (a test checks it is not every tick)
        self._shown_recording: bool | None = None
        self.summary: dict[str, Any] | None = None
        self._summary_of: tuple[str, str] | None = None  # the (arena, player) ``summary`` is about
        self.training = None  # the CloneTraining of this player and arena (``clone_training.latest_training``)
        self._subscribed: list = []  # runs whose end this panel is told of
        self._training_shown = None
        gui = tab.client.gui
        with gui.add_folder("Demonstrations"):
            self.md = gui.add_markdown("_recording off_")
            self.tag_box = gui.add_text("Round tag", initial_value="", hint="Tag the round being recorded (Enter); between rounds, the next one")
            self.discard_btn = gui.add_button(f"Discard last {DISCARD_SECONDS:g} s", disabled=True, hint=f"Key {DISCARD_KEY.removeprefix('Key')}: drop the last seconds of this round from the recording")
            self.assist_box = gui.add_dropdown("Bot drives me", ["off"] + bot_labels, initial_value="off",
                                               hint="Takeover training: the bot drives your seat; hold T to take over, release to hand back")
            self.train_btn = gui.add_button("Train a bot from my recordings", disabled=True, hint=TRAIN_HINT)
            self.train_bar = gui.add_progress_bar(0.0, visible=False)
            self.train_md = gui.add_markdown("")

        @self.tag_box.on_update
        def _(_e) -> None:
            tag = (self.tag_box.value or "").strip()
            if tag:
                self.tab.session.tag_round(tag)
                self.tag_box.value = ""

        @self.discard_btn.on_click
        def _(_e) -> None:
            self.tab.session.discard_last(DISCARD_SECONDS)

        @self.assist_box.on_update
        def _(e) -> None:
            if e.client is None:  # our own relisting, not a pick (see the Opponent dropdown)
                return
            label = self.assist_box.value
            spec = None if label == "off" else self.tab.offered_spec(label)
            if label == "off" or spec is not None:
                self.tab.session.set_assist(spec)

        @self.train_btn.on_click
        def _(_e) -> None:
            self.start_training()

    def recorder_for(self, arena: str, player: str):
        """The recorder of this player's dataset in ``arena`` (built once; Minari imports take a while)."""
        key = (arena, player)
        with self._recorders_lock:
            rec = self._recorders.get(key)
            if rec is None:
                from playground.recorder import Recorder

                rec = self._recorders[key] = Recorder(self.tab.app.demos_root, arena, player, input_device="keyboard")
            return rec

    def invalidate(self) -> None:
        """Recording went on or off: re-read the panel on the next HUD tick."""
        self._read_key = None

    def update(self) -> None:
        """10 Hz, from the tab's frame: ask for the dataset (off the loop) when the tab opens,
        the name or arena changes or a round was saved; the buttons follow the round."""
        tab, s = self.tab, self.tab.session
        # (a round saved by another tab of this player counts too: both show one dataset)
        key = (s.arena_name, tab.playing_as, s.episodes_saved, rounds_saved_here(s.arena_name, tab.playing_as))
        if key != self._read_key:
            self._read_key = key
            self._reads_wanted += 1
            tab.panels.submit(self.refresh)
        if s.recording != self._shown_recording:
            self._shown_recording = s.recording
            self.render()
        if self.training is not None:
            self.show_training()
        self.update_buttons()

    def refresh(self) -> None:
        """Re-read this player's dataset for the panel (episodes, minutes, per opponent), and
        find their clone's training (on the tab's panels worker)."""
        tab = self.tab
        if tab.closed or self._reads_done == self._reads_wanted:
            return  # (a burst of name keystrokes: the first refresh read the latest name)
        self._reads_done = self._reads_wanted
        arena, player = tab.session.arena_name, tab.playing_as
        self._follow_training(arena, player)
        self._show_clone_hint(arena, player)
        try:
            rec = self.recorder_for(arena, player)
            summ = rec.summary()  # it reads under the dataset's commit lock itself
        except Exception as exc:
            self.summary, self._summary_of = {"error": str(exc)}, (arena, player)
            self.md.content = f"_demonstrations unavailable: {exc}_"
            self.update_buttons()
            return
        self.dataset_reads += 1
        if summ is None:
            summary = {"dataset_id": rec.dataset_id, "episodes": 0, "minutes": 0.0, "opponents": {}}
        elif not summ.ok:
            summary = {"dataset_id": rec.dataset_id, "error": summ.error}
        else:
            summary = summ.as_dict()
        self.summary, self._summary_of = summary, (arena, player)
        self.render()

    def _current_summary(self) -> dict[str, Any]:
        """The summary if it is about the arena and player on screen (not the name before a rename)."""
        s = self.tab.session
        return (self.summary or {}) if self._summary_of == (s.arena_name, self.tab.playing_as) else {}

    def _show_clone_hint(self, arena: str, player: str) -> None:
        """The Train button says which clone a new run replaces (kept as .prev)."""
        out = clone_path(player, arena)
        try:
            trained = out.stat().st_mtime
        except OSError:
            hint = TRAIN_HINT
        else:
            hint = (f"{TRAIN_HINT}. Replaces your clone of {clock_time(trained)} ({out.name}), "
                    f"which is kept as {previous_clone_path(out).name}")
        if self.train_btn.hint != hint:
            self.train_btn.hint = hint

    def render(self) -> None:
        tab = self.tab
        if tab.closed:  # a dataset read outlived its tab (a quick reload): viser would warn of a closed socket
            return
        d = self._current_summary()
        head = "● **REC** — recording my rounds" if tab.session.recording else "○ recording off (tick *Record demos*)"
        lines = [head]
        if d.get("error"):
            lines.append(f"_dataset problem: {d['error']}_")
        elif d:
            eps, mins = d.get("episodes", 0), d.get("minutes", 0.0)
            length = f"{mins:.1f} min" if mins >= 0.1 or not eps else f"{60 * mins:.0f} s"  # not "0.0 min" for a short round
            driven = d.get("bot_drove", 0)
            lines.append(f"**{tab.playing_as}** in {tab.session.arena_name}: **{eps}** round{'s' if eps != 1 else ''}, "
                         f"{length} recorded" + (f"; a bot drove {driven} of them (*Bot drives me*: its own decisions "
                                                 f"are context, not what a clone learns)" if driven else ""))
            blind = tab.blind_panel.active or tab.blind_elsewhere()  # (this tab's or another of mine)
            opps = {} if blind else d.get("opponents") or {}  # blind: it would name them
            if opps:
                lines += ["", "| opponent | rounds | min | W-D-L |", "|---|---|---|---|"]  # the Tallies' order
                for opp, v in sorted(opps.items(), key=lambda kv: -kv[1].get("episodes", 0)):
                    wdl = NB_HYPHEN.join(str(v.get(k, 0)) for k in ("win", "draw", "loss"))
                    lines.append(f"| {clipped(tab.bot_label(opp))} | {int(v.get('episodes', 0))} | "
                                 f"{float(v.get('minutes', 0.0)):.1f} | {wdl} |")
            if d.get("dataset_id"):
                lines.append(f"\n_dataset `{d['dataset_id']}`_")
        text = "  \n".join(lines[:2]) + ("\n" + "\n".join(lines[2:]) if len(lines) > 2 else "")
        if self.md.content != text:
            self.md.content = text
        self.update_buttons()

    def update_buttons(self) -> None:
        """Buttons that could do nothing now look it: nothing to discard unless the round on
        screen is being recorded and holds decisions (not before the first key, between rounds
        or at match over), nothing to train on in an empty dataset (or while a training runs)."""
        s, d = self.tab.session, self._current_summary()
        busy = self.training is not None and self.training.running
        discardable = s.recording_this_round and s.rec.round_steps > 0
        for button, idle in ((self.discard_btn, not discardable),
                             (self.train_btn, busy or not d.get("episodes"))):
            if button.disabled != idle:
                button.disabled = idle

    def start_training(self) -> None:
        tab = self.tab
        if self.training is not None and self.training.running:
            tab.notify("Already training", "Wait for the current run to finish.", "yellow")
            return
        arena, player = tab.session.arena_name, tab.playing_as
        try:
            rec = self.recorder_for(arena, player)
            summ = rec.summary()
        except Exception as exc:
            tab.notify("Cannot train", str(exc), "red")
            return
        if summ is None or not summ.ok or summ.episodes == 0:
            why = summ.error if summ is not None and not summ.ok else "record a few rounds first (tick Record demos)"
            tab.notify("Nothing to learn from", why, "red")
            return
        try:
            run = start_training(arena, player, rec.dataset_id, rec.root)
        except AlreadyTraining as busy:  # started from another tab of this player
            self._follow(busy.run)
            tab.notify("Already training", "Wait for the current run to finish.", "yellow")
            return
        except Exception as exc:
            tab.notify("Cannot train", str(exc), "red")
            return
        self._follow(run)
        replaces = (f" It replaces your clone of {clock_time(run.replaced_at)}, which is kept as {run.replaced.name}."
                    if run.replaced is not None else "")
        tab.notify("Training started", f"A bot learns from {summ.episodes} of your rounds; keep playing.{replaces}", "blue")

    def _follow_training(self, arena: str, player: str) -> None:
        """Show the training of this player's clone in this arena, whichever tab started it."""
        run = latest_training(clone_path(player, arena))
        if run is None:
            if self.training is not None:
                self.training = self._training_shown = None
                self.train_bar.visible = False
                self.train_md.content = ""
            return
        if run is not self.training:
            self._follow(run)

    def _follow(self, run) -> None:
        self.training, self._training_shown = run, None
        self.train_bar.visible = run.running
        if not any(r is run for r in self._subscribed):
            self._subscribed.append(run)
            if not run.subscribe(self._training_done) and run.claim_announcement():
                self._announce(run)  # it ended while no tab of this player was open
        self.show_training()

    def _training_done(self, run) -> bool:
        """The run ended (on its reader thread): True if this tab told the person."""
        if self.tab.closed:
            return False
        self._announce(run)
        if run is self.training:
            self.show_training()
        return True

    def _announce(self, run) -> None:
        tab = self.tab
        if run.stage == "done":
            def relist_then_say() -> None:  # (on the tab's panel worker, in order)
                tab.refresh_opponents()  # first: the notice says the clone is in the list
                self._show_clone_hint(run.arena, run.player)  # training again now replaces this clone
                results = results_text(run.results)
                tab.notify("Your clone is ready", f"{run.out.name} is in the opponent list."
                           + (f" Against the evaluation bots: {results}." if results else ""), "green", seconds=10.0)

            tab.panels.submit(relist_then_say)
        else:
            tab.notify("Training failed", run.error or "see the server log", "red")

    def show_training(self) -> None:
        run = self.training
        if run is None:
            return
        st = run.status()
        key = (st["stage"], st["activity"], round(st["progress"], 2), int(st["elapsed"]))
        if key == self._training_shown:
            return
        self._training_shown = key
        self.train_bar.value = 100.0 * st["progress"]
        if st["stage"] == "done":
            lines = [f"✓ trained **{run.out.name}** at {clock_time(run.finished_at)} in {st['elapsed']:.0f} s — pick it as your opponent"]
            if st["results"]:
                lines += ["", "| vs | W-D-L | won |", "|---|---|---|"]
                lines += [f"| {opp} | {NB_HYPHEN.join(str(r.get(k, 0)) for k in ('wins', 'draws', 'losses'))} | "
                          f"{100 * float(r.get('win_rate', 0.0)):.0f}% |" for opp, r in st["results"].items()]
            if run.replaced is not None:
                lines.append(f"\n_your clone of {clock_time(run.replaced_at)} is kept as {run.replaced.name}_")
            text = "\n".join(lines)
            self.train_bar.visible = False
        elif st["stage"] == "failed":
            text = f"✗ training failed: {st['error']}"
            self.train_bar.visible = False
        else:
            text = f"training: {st['activity']} · {st['elapsed']:.0f} s"
        if self.train_md.content != text:
            self.train_md.content = text
