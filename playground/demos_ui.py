"""The "Demonstrations" folder of a tab: what is recorded, curation, takeover, and a clone.

A REC indicator and this player's recorded rounds and minutes per opponent (the recorder's
dataset summary, re-read off the loop after each saved round); *Discard last 5 s* (or the
X key) drops the end of the round being recorded; *Round tag* tags it; *Bot drives me* is
takeover training (a bot drives my seat, hold T to take over; those decisions are recorded
with ``takeover=True``); *Train a bot from my recordings* runs ``playground train ARENA bc``
in a background process (``playground.clone_training``) with a progress bar, and the
finished checkpoint joins the opponent dropdowns.

The tab's *Record demos* checkbox (in the Match folder) turns recording on; the recorders,
one per (arena, player), live here, and the tab's ``Session`` gets them through
``recorder_for``.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

from playground.opponents import short_name
from playground.pilot import DISCARD_KEY, DISCARD_SECONDS

if TYPE_CHECKING:  # pragma: no cover
    from playground.app import TabUI


class DemosPanel:
    def __init__(self, tab: TabUI, bot_labels: list[str]):
        self.tab = tab
        self._recorders: dict[tuple[str, str], Any] = {}
        self._recorders_lock = threading.Lock()
        self._shown_key: tuple | None = None  # (arena, player, episodes saved, recording) the panel shows
        self.summary: dict[str, Any] | None = None
        self.training = None  # the CloneTraining of "Train a bot from my recordings"
        self._training_shown = None
        gui = tab.client.gui
        with gui.add_folder("Demonstrations"):
            self.md = gui.add_markdown("_recording off_")
            self.tag_box = gui.add_text("Round tag", initial_value="", hint="Tag the round being recorded (Enter); between rounds, the next one")
            self.discard_btn = gui.add_button(f"Discard last {DISCARD_SECONDS:g} s", disabled=True, hint=f"Key {DISCARD_KEY.removeprefix('Key')}: drop the last seconds of this round from the recording")
            self.assist_box = gui.add_dropdown("Bot drives me", ["off"] + bot_labels, initial_value="off",
                                               hint="Takeover training: the bot drives your seat; hold T to take over, release to hand back")
            self.train_btn = gui.add_button("Train a bot from my recordings", disabled=True, hint="Behavioural cloning from your dataset, in the background; the bot joins the opponent list")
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
        self._shown_key = None

    def update(self) -> None:
        """10 Hz, from the tab's frame: re-read the dataset when a round was saved (off the loop)."""
        tab, s = self.tab, self.tab.session
        key = (s.arena_name, tab.player, s.episodes_saved, s.recording)
        if key != self._shown_key:
            self._shown_key = key
            if s.recording or s.episodes_saved or self.summary is not None:
                tab.panels.submit(self.refresh)
            else:
                self.render()
        if self.training is not None:
            self.show_training()
        self.update_buttons()

    def refresh(self) -> None:
        """Re-read this player's dataset for the panel (episodes, minutes, per opponent)."""
        tab = self.tab
        if tab.closed:
            return
        try:
            rec = self.recorder_for(tab.session.arena_name, tab.player)
            summ = rec.summary()  # it reads under the dataset's commit lock itself
        except Exception as exc:
            self.summary = {"error": str(exc)}
            self.md.content = f"_demonstrations unavailable: {exc}_"
            return
        if summ is None:
            self.summary = {"dataset_id": rec.dataset_id, "episodes": 0, "minutes": 0.0, "opponents": {}}
        elif not summ.ok:
            self.summary = {"dataset_id": rec.dataset_id, "error": summ.error}
        else:
            self.summary = summ.as_dict()
        self.render()

    def render(self) -> None:
        tab = self.tab
        d = self.summary or {}
        head = "● **REC** — recording my rounds" if tab.session.recording else "○ recording off (tick *Record demos*)"
        lines = [head]
        if d.get("error"):
            lines.append(f"_dataset problem: {d['error']}_")
        elif d:
            eps, mins = d.get("episodes", 0), d.get("minutes", 0.0)
            length = f"{mins:.1f} min" if mins >= 0.1 or not eps else f"{60 * mins:.0f} s"  # not "0.0 min" for a short round
            driven = d.get("bot_drove", 0)
            lines.append(f"**{tab.player}** in {tab.session.arena_name}: **{eps}** round{'s' if eps != 1 else ''}, "
                         f"{length} recorded" + (f"; a bot drove {driven} of them (*Bot drives me*: its own decisions "
                                                 f"are context, not what a clone learns)" if driven else ""))
            opps = {} if tab.blind_panel.active else d.get("opponents") or {}  # blind: it would name them
            if opps:
                lines += ["", "| opponent | rounds | min | W-D-L |", "|---|---|---|---|"]  # the Tallies' order
                for opp, v in sorted(opps.items(), key=lambda kv: -kv[1].get("episodes", 0)):
                    lines.append(f"| {short_name(opp)} | {int(v.get('episodes', 0))} | {float(v.get('minutes', 0.0)):.1f} | "
                                 f"{v.get('win', 0)}-{v.get('draw', 0)}-{v.get('loss', 0)} |")
            if d.get("dataset_id"):
                lines.append(f"\n_dataset `{d['dataset_id']}`_")
        text = "  \n".join(lines[:2]) + ("\n" + "\n".join(lines[2:]) if len(lines) > 2 else "")
        if self.md.content != text:
            self.md.content = text
        self.update_buttons()

    def update_buttons(self) -> None:
        """Buttons that could do nothing now look it: nothing to discard unless recording, nothing
        to train on before a round is saved (or while a training runs)."""
        tab, d = self.tab, self.summary or {}
        busy = self.training is not None and self.training.running
        for button, idle in ((self.discard_btn, not tab.session.recording),
                             (self.train_btn, busy or not (d.get("episodes") or tab.session.episodes_saved))):
            if button.disabled != idle:
                button.disabled = idle

    def start_training(self) -> None:
        from playground.clone_training import CloneTraining

        tab = self.tab
        if self.training is not None and self.training.running:
            tab.notify("Already training", "Wait for the current run to finish.", "yellow")
            return
        arena, player = tab.session.arena_name, tab.player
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
        self.training = CloneTraining(arena, player, rec.dataset_id, rec.root, on_done=self._training_done)
        try:
            self.training.start()
        except Exception as exc:
            self.training = None
            tab.notify("Cannot train", str(exc), "red")
            return
        self.train_bar.visible = True
        self.train_bar.value = 0.0
        tab.notify("Training started", f"A bot learns from {summ.episodes} of your rounds; keep playing.", "blue")

    def _training_done(self, run) -> None:
        tab = self.tab
        if tab.closed:
            return
        if run.stage == "done":
            tab.refresh_opponents()
            tab.notify("Your clone is ready", f"{run.out.name} is in the opponent list.", "green")
        else:
            tab.notify("Training failed", run.error or "see the server log", "red")
        self.show_training()

    def show_training(self) -> None:
        run = self.training
        if run is None:
            return
        st = run.status()
        key = (st["stage"], round(st["progress"], 2), int(st["elapsed"]))
        if key == self._training_shown:
            return
        self._training_shown = key
        self.train_bar.value = 100.0 * st["progress"]
        if st["stage"] == "done":
            text = f"✓ trained **{run.out.name}** in {st['elapsed']:.0f} s — pick it as your opponent"
            self.train_bar.visible = False
        elif st["stage"] == "failed":
            text = f"✗ training failed: {st['error']}"
            self.train_bar.visible = False
        else:
            text = f"training ({st['stage']}) · {st['elapsed']:.0f} s"
        self.train_md.content = text
