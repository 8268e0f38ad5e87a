"""The "Replay" folder of a tab: watch a recorded round on a timeline, then play on from any frame.

Choose a dataset (this arena's; this player's first) and a round (episode id, date,
opponent, outcome, length), press *Open replay*: the round is re-simulated from its replay
log (``playground.replay.FrameCursor``) as it plays, one live arena stepped forward and a
seek back re-simulated from the seed, so memory stays small however long the round: *▶ Play* / *▮▮ Pause*, the *Time (s)* slider scrubs, the
speed buttons set 0.25x..4x, and the HUD shows ``REPLAY`` with current time / duration.
While a replay shows, the tab's own match is paused and its frames are not drawn
(``TabUI.on_frame`` asks ``showing``); *Back to my match* resumes it.

*Play from here*: the arena is re-simulated to the current frame and handed to the tab's
session (``Session.branch``) with me against the bot chosen in *Play from here
vs* (the same entries as the Opponent dropdown); after the countdown the match goes on live
from exactly that state. I sit in the seat the round was recorded in (``demos generate``
alternates seats; a seat-1 round puts me in seat 1 for that round, the view turned as for
a friend's seat). Branched rounds are neither tallied nor recorded (see ``Session.branch``).

Threads: GUI callbacks set fields under ``lock`` (and do the one-off re-simulation); one
playback thread per open replay advances the frame at 60 Hz, draws it, and while playing moves
the *Time (s)* slider. That write is made under ``lock``, only while still playing and only if
no seek came since its frame was taken: viser stores a typed time before the slider's callback
reads it, and a playback write landing between the two (a draw begun before a Pause, or a
scrub while playing) would turn the user's seek into a seek to the playback time.
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

from envs.arena import PHYSICS_DT
from playground.errors import log
from playground.hud import mm_ss, status_text
from playground.opponents import clipped

if TYPE_CHECKING:  # pragma: no cover
    from playground.app import TabUI

REPLAY_SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)
FPS = 60.0
SLIDER_STEP = 0.05  # seconds
NONE = "(none)"


def _speed_label(s: float) -> str:
    return f"{s:g}×"


def _same_dataset(data, dataset_id: str, root) -> bool:
    from playground.recorder import resolve_root

    try:
        return (resolve_root(root) / dataset_id / "data").resolve() == data.resolve()
    except OSError:
        return False


class ReplayPanel:
    def __init__(self, tab: TabUI):
        self.tab = tab
        self.lock = threading.Lock()
        self.rnd = None  # playground.replay.RecordedRound
        self.replayer = None
        self.frames = None  # playground.replay.FrameCursor of the open round
        self.pos = 0.0  # frame position (fractional while playing slower than 1x)
        self.playing = False
        self.speed = 1.0
        self.showing = False
        self.drawn: int | None = None  # frame index last sent to the scene
        self.branch_step: int | None = None  # the frame the last "play from here" started at
        self._redraw_until = 0.0
        self._episodes: dict[str, int] = {}
        self._listings = 0  # listings finished (a test hook tells a lost click from a slow one)
        self._thread: threading.Thread | None = None
        self._paused_before = False  # the tab's own match was paused when the replay opened
        self._stop = threading.Event()
        self._seeks = 0  # seeks so far: a draw writes the slider only if none came since its frame
        gui = tab.client.gui
        # open from the start when the server was started to show a replay (`playground demos replay`):
        # its Play control is then in view
        opened = getattr(tab.app, "initial_replay", None) is not None
        self.folder = gui.add_folder("Replay", expand_by_default=opened)
        with self.folder:
            self.dataset_box = gui.add_dropdown("Replay dataset", [NONE], hint="Recorded datasets of this arena")
            self.round_box = gui.add_dropdown("Replay round", [NONE], hint="episode · date · opponent · outcome · length")
            self.list_btn = gui.add_button("List recorded rounds")
            self.open_btn = gui.add_button("Open replay")
            self.info_md = gui.add_markdown("_list the recorded rounds, pick one and open it_")
            self.play_box = gui.add_button_group("Playback", ("▶ Play", "▮▮ Pause"))
            self.slider = gui.add_slider("Time (s)", min=0.0, max=1.0, step=SLIDER_STEP, initial_value=0.0, disabled=True)
            self.speed_box = gui.add_button_group("Replay speed", tuple(_speed_label(s) for s in REPLAY_SPEEDS))
            labels = list(tab.opp_box.options)
            self.branch_box = gui.add_dropdown("Play from here vs", labels, initial_value=tab.opp_box.value)
            self.branch_btn = gui.add_button("Play from here", hint="Continue the match live from this frame, me in my recorded seat")
            self.back_btn = gui.add_button("Back to my match")

        @self.list_btn.on_click
        def _(_e) -> None:
            self.list_datasets()

        @self.dataset_box.on_update
        def _(_e) -> None:
            self.list_rounds()

        @self.open_btn.on_click
        def _(_e) -> None:
            ep = self._episodes.get(self.round_box.value)
            if ep is None:
                self.tab.notify("No round chosen", "List the recorded rounds and pick one.", "yellow")
                return
            self.open(self.dataset_box.value, ep)

        @self.play_box.on_click
        def _(e) -> None:
            self.set_playing(e.target.value.startswith("▶"))

        @self.speed_box.on_click
        def _(e) -> None:
            self.set_speed(float(e.target.value.rstrip("×")))

        @self.slider.on_update
        def _(e) -> None:
            if e.client is None:  # our own playback moving the slider
                return
            self.seek(float(self.slider.value))

        @self.branch_btn.on_click
        def _(_e) -> None:
            spec = self.tab.offered_spec(self.branch_box.value)
            if spec is not None:
                self.play_from_here(spec)

        @self.back_btn.on_click
        def _(_e) -> None:
            self.back()

    # -------------------------------------------------------------- choosing
    def list_datasets(self) -> None:
        try:
            self._list_datasets()
        finally:
            self._listings += 1

    def _list_datasets(self) -> None:
        from playground.recorder import dataset_id_for
        from playground.replay import scan_datasets

        tab = self.tab
        arena = tab.session.arena_name
        try:
            found = [s for s in scan_datasets(tab.app.demos_root) if s.ok and s.arena == arena and s.episodes]
        except Exception as exc:
            self.info_md.content = f"_cannot list datasets: {exc}_"
            return
        ids = [s.dataset_id for s in found]
        mine = dataset_id_for(arena, tab.player)
        ids.sort(key=lambda d: (not d.startswith(mine.rsplit("-v", 1)[0] + "-v"), d))
        self.offer_opponents()
        if not ids:
            self.dataset_box.options = [NONE]
            self.round_box.options = [NONE]
            self.info_md.content = f"_no recorded rounds in {arena} yet: tick *Record demos* and play_"
            return
        self.dataset_box.options = ids
        self.dataset_box.value = ids[0]
        self.list_rounds()

    def list_rounds(self) -> None:
        from playground.replay import describe, list_rounds

        if self._blind():
            return
        ds = self.dataset_box.value
        if ds == NONE:
            return
        try:
            rows = list_rounds(ds, self.tab.app.demos_root)
        except Exception as exc:
            self.info_md.content = f"_cannot read {ds}: {exc}_"
            return
        self._episodes = {describe(r): r["episode"] for r in reversed(rows)}
        labels = list(self._episodes) or [NONE]
        self.round_box.options = labels
        self.round_box.value = labels[0]
        self.info_md.content = f"{len(rows)} round{'s' if len(rows) != 1 else ''} in `{ds}`; pick one and open it"

    # -------------------------------------------------------------- opening and playback
    def open(self, dataset: str, episode: int) -> bool:
        """Show the round paused at its start. False (and a notification) if it cannot."""
        from playground.replay import Replayer, open_round

        tab = self.tab
        if tab.host is not None:
            tab.notify("In a friend's match", "Leave the joined match to watch a replay.", "yellow")
            return False
        if self._blind():
            return False
        try:
            rnd = open_round(dataset, episode, tab.app.demos_root)
            replayer = Replayer(rnd.log, rnd.log_path)
            frames = replayer.cursor()  # frames on demand: memory does not grow with the round
        except Exception as exc:
            tab.notify("Cannot replay", str(exc), "red")
            self.info_md.content = f"_cannot replay: {exc}_"
            return False
        if rnd.log.arena != tab.session.arena_name:
            tab.change_arena(rnd.log.arena)  # the live match follows; the replay draws its own arena
        with self.lock:
            if not self.showing:  # "Back to my match" restores this (a match I had paused stays paused)
                self._paused_before = bool(tab.session.paused)
            tab.session.set_paused(True)
            self.rnd, self.replayer, self.frames = rnd, replayer, frames
            self.pos, self.playing, self.drawn = 0.0, False, None
            self.showing = True
            self._redraw_until = time.monotonic() + 0.5  # outlast a live frame drawn meanwhile
            if self._thread is None:  # one playback thread, or speed doubles (it clears this as it ends)
                self._stop.clear()
                self._thread = threading.Thread(target=self._run, name=f"replay-{tab.client.client_id}", daemon=True)
                self._thread.start()
        tab._ensure_scene(rnd.log.arena)
        tab.top_until = time.monotonic() + 2.0  # aim the top view at the replayed arena
        duration = (len(frames) - 1) / FPS
        self.slider.max = max(SLIDER_STEP, round(duration / SLIDER_STEP) * SLIDER_STEP)
        self.slider.value = 0.0
        self.slider.disabled = False
        m = rnd.meta
        # (in another arena the list is rebuilt on the arena event, which offers it again)
        self.offer_opponents(recorded_first=True)
        seat_note = "" if rnd.log.seat == 0 else " · recorded in seat 1 (play from here puts you there)"
        self.info_md.content = (f"**{rnd.dataset_id}** #{rnd.episode_id} · {self.tab.bot_label(str(m.get('opponent', '?')))} · "
                                f"{m.get('outcome', '?')} · {mm_ss(duration)}{seat_note}")
        return True

    def offer_opponents(self, recorded_first: bool = False) -> None:
        """"Play from here vs" lists the tab's opponents; with ``recorded_first``, the shown
        round's own recorded opponent is picked where this tab lists it, else the choice
        already made is kept while it is still listed."""
        tab = self.tab
        # under the tab's list lock, as its other lists: an arena switch re-lists from the loop
        # thread, and a list read before it must not be written after it
        with tab.opponents.lock:
            by_label = tab.opponents.snapshot()
            labels = list(by_label) or [NONE]
            recorded = None
            if self.showing and self.rnd is not None:
                spec = self.rnd.meta.get("opponent")
                recorded = next((lb for lb, sp in by_label.items() if sp == spec), None)
            keep = self.branch_box.value
            if recorded_first and recorded is not None:
                pick = recorded
            elif keep in labels:
                pick = keep
            else:
                pick = recorded or (tab.opp_box.value if tab.opp_box.value in labels else labels[0])
            self.branch_box.options = labels
            self.branch_box.value = pick

    def _blind(self) -> bool:
        """Recorded rounds name their opponents, so a running blind session keeps replays shut."""
        panel = getattr(self.tab, "blind_panel", None)
        if panel is None or not panel.active:
            return False
        self.tab.notify("Blind session running", "Replays name their opponents: stop the blind session to watch one.", "yellow")
        return True

    def set_playing(self, on: bool) -> None:
        with self.lock:
            if self.frames is None:
                return
            if on and self.pos >= len(self.frames) - 1:
                self.pos = 0.0  # play at the end starts over
            self.playing = bool(on)

    def set_speed(self, speed: float) -> None:
        if speed in REPLAY_SPEEDS:
            with self.lock:
                self.speed = speed

    def seek(self, seconds: float) -> None:
        with self.lock:
            if self.frames is None:
                return
            # round, not truncate: 2.05 s is frame 123, not 122.999... (drawn as 122)
            self.pos = float(min(max(0.0, round(seconds * FPS)), len(self.frames) - 1))
            self._seeks += 1  # a frame taken before this must not move the slider back

    def back(self) -> None:
        """Close the replay; the tab's own match goes on as it was when the replay opened
        (running, or paused if I had paused it). Refused while the tab sits in a friend's
        match: that is not "my match" (``hide`` closed the replay when I joined)."""
        if self.tab.host is not None:
            self.tab.notify("In a friend's match", "Leave the joined match to get back to yours.", "yellow")
            return
        if self._hide():
            self.tab.session.set_paused(self._paused_before)
        elif self.tab.session.branched:  # played on from a replay: back to ordinary, tallied rounds
            self.tab.session.rematch()
            self.tab.notify("Back to your match", "A new match starts, tallied as usual.", "green")
        else:
            self.tab.notify("Already in your match", "No replay is open and no round plays from one.", "gray")

    def arena_changed(self, arena: str) -> None:
        """The live match moved to ``arena``: a listing of another arena's rounds is stale (and
        opening one would move the match back). A replay being shown keeps its own arena."""
        if self.showing:
            return
        self._episodes = {}
        self.dataset_box.options = [NONE]
        self.round_box.options = [NONE]
        self.info_md.content = f"_list the recorded rounds of {arena}, pick one and open it_"

    def hide(self) -> None:
        """Close the replay and leave the tab's own match alone (``TabUI.join`` pauses it)."""
        self._hide()

    def _hide(self) -> bool:
        """Stop showing the replay; True if it was showing. Under the scene lock, so a replay
        frame being drawn lands before the live match's redraw, never after (see ``_run``)."""
        with self.tab._scene_lock, self.lock:
            was = self.showing
            self.showing, self.playing = False, False
            if was:
                self.tab._last_state = None  # redraw the live match
                self.tab._last_hud = ""
                self.tab._aimed = None  # and aim the top view at it again: the replay's seat may not be mine
                self.tab.top_until = time.monotonic() + 1.0
            if self.frames is not None:
                self.frames.release()  # the re-simulated arena; reopening starts it again
        self.slider.disabled = True
        return was

    def play_from_here(self, spec: str) -> None:
        tab = self.tab
        if tab.host is not None:  # the branch would replace my own (paused) match, not the joined one
            tab.notify("In a friend's match", "Leave the joined match to play from a replay.", "yellow")
            return
        with self.lock:
            rnd, replayer, k = self.rnd, self.replayer, int(self.pos)
            showing = self.showing
        if not showing or rnd is None:
            tab.notify("No replay open", "Open a replay first.", "yellow")
            return
        arena = replayer.arena_at(k)
        if arena.done:
            tab.notify("The round is over", "Scrub back to a frame before the end.", "yellow")
            return
        err = tab.session.branch(arena, spec, origin=f"{rnd.label} at {mm_ss(k / FPS)}", seat=rnd.log.seat)
        if err:
            tab.notify("Cannot play from here", err, "red")
            return
        self._hide()
        with self.lock:
            self.branch_step = k
        tab.notify("Playing from here", f"{tab.bot_label(spec)} takes the other seat at {mm_ss(k / FPS)}.", "green")

    def open_initial(self, dataset: str, episode: int) -> None:
        """``playground demos replay``: every tab opens at that round. ``dataset`` is its data
        folder (the CLI accepts folders and files anywhere, not only ids under the root), so
        it is opened by path; the chooser shows it when it is one of the root's datasets."""
        from playground.demos import resolve

        self.list_datasets()
        try:
            did, data = resolve(dataset, self.tab.app.demos_root)
        except Exception:
            did, data = dataset, None
        if did in self.dataset_box.options and data is not None and _same_dataset(data, did, self.tab.app.demos_root):
            self.dataset_box.value = did
            label = next((lb for lb, ep in self._episodes.items() if ep == episode), None)
            if label is not None:
                self.round_box.value = label
        self.open(dataset, episode)

    def close(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        period = 1.0 / FPS
        deadline = time.perf_counter()
        n = 0
        while not self._stop.is_set() and not self.tab.closed:
            with self.lock:
                frames, showing = self.frames, self.showing
                if not showing:  # hidden: end here rather than wake 60 times a second; ``open`` starts a new one
                    self._thread = None
                    return
                if frames is not None and self.playing:
                    self.pos = min(self.pos + self.speed, len(frames) - 1)
                    if self.pos >= len(frames) - 1:
                        self.playing = False
                k = int(self.pos)
                rnd, playing, speed, seeks = self.rnd, self.playing, self.speed, self._seeks
                redraw = time.monotonic() < self._redraw_until
            if frames is not None:
                try:
                    frames[k]  # re-simulate to it (a seek back: a few ms) before taking the scene lock
                except Exception as exc:
                    log(f"playground: replay error: {exc!r}")
                # under the scene lock, re-checked: "Back" (``_hide``) flips ``showing`` under it,
                # so this frame cannot land after the live match's redraw
                with self.tab._scene_lock:
                    with self.lock:
                        still = self.showing and self.frames is frames
                    if still:
                        try:
                            self._draw(rnd, frames, k, playing, speed, redraw, n, seeks)
                        except Exception as exc:  # keep the thread alive; say what broke
                            log(f"playground: replay draw error: {exc!r}")
                n += 1
            deadline += period
            delay = deadline - time.perf_counter()
            if delay < -5 * period:
                deadline = time.perf_counter()
            elif delay > 0:
                self._stop.wait(delay)

    def _draw(self, rnd, frames, k: int, playing: bool, speed: float, redraw: bool, n: int, seeks: int = 0) -> None:
        tab = self.tab
        scene = tab.scene
        if scene is not None and (k != self.drawn or redraw):
            scene.update(frames[k]["render"])
            self.drawn = k
        if scene is not None:
            scene.paint(rnd.log.seat)  # the round's player in green, as they saw it
            scene.mark(None)  # (the live match's "you": a replayed round's player may be anyone, a bot too)
            tab.aim_camera(scene, rnd.log.seat, n)
        if n % 6 == 0 or redraw:  # HUD and slider at 10 Hz
            f = frames[k]
            duration = (len(frames) - 1) / FPS
            me = rnd.log.seat
            text = (f"**REPLAY** {'▶' if playing else '▮▮'} {_speed_label(speed)} · {mm_ss(f['time'])} / {mm_ss(duration)}  \n"
                    f"**{rnd.meta.get('player', 'me')}** (seat {me}): {status_text(f['status'][me])} · "  # as the live HUD
                    f"**{clipped(tab.bot_label(str(rnd.meta.get('opponent', '?'))))}**: {status_text(f['status'][1 - me])}")
            if f["done"]:
                w = f["winner"]
                text += "  \n" + ("draw" if w is None else "won" if w == me else "lost")
            tab.hud.content = text  # (it skips an unchanged text, and shows the panel copy if the stream dropped)
            with self.lock:  # still playing, and no seek since this frame was taken (see the module doc)
                if self.playing and self._seeks == seeks:
                    self.slider.value = round(f["time"] / SLIDER_STEP) * SLIDER_STEP

    # -------------------------------------------------------------- test hooks
    def debug_state(self) -> dict[str, Any]:
        with self.lock:
            frames, k = self.frames, int(self.pos)
            out = {"showing": self.showing, "playing": self.playing, "speed": self.speed, "frame": k,
                   "drawn": self.drawn, "episode": None, "dataset": None, "frames": 0,
                   "listed": {"times": self._listings, "dataset": self.dataset_box.value,
                              "rounds": list(self._episodes), "info": self.info_md.content}}
            if frames is not None:
                out.update(episode=self.rnd.episode_id, dataset=self.rnd.dataset_id, frames=len(frames),
                           time=k * PHYSICS_DT, branch_step=self.branch_step, seat=self.rnd.log.seat)
                if self.showing:  # (a closed replay's arena is released: not re-simulated for a test hook)
                    out["render"] = frames[self.drawn if self.drawn is not None else k]["render"]
            return out
