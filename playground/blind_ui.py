"""The web UI side of blind sessions: the "Blind session" folder, the question, the reveal.

``BlindPanel`` belongs to one ``TabUI`` (``playground.app``) and owns everything blind in
that tab: picking the opponents to hide (checkboxes of the opponent list plus "A person (join
code)"), rounds per opponent, start / stop, the "Human or bot?" dialog after each round and
the summary with the reveal at the end. The tab calls a few thin hooks so that, while a blind
session runs in its own match, nothing it shows names the opponent:

* ``mask(snap)`` gives the HUD a snapshot whose seat-1 name is the neutral label and whose
  round numbers are the blind ones; ``hud_lines`` adds the blind status line;
* ``tallies()`` / ``ladder()`` replace the Tallies panel (by label, for this session only)
  and the Leaderboard (hidden: its games column and chance line would tell who it is);
* ``scrub(text)`` rewrites every notification, replacing any hidden name with its label;
* ``locked`` makes the opponent dropdown show "?" and ignore changes; the arena, spectate and
  "Bot drives me" controls are disabled until the session ends;
* the Demonstrations panel drops its per-opponent table (``active``).

The question is asked only while the run is the session's own (a stopped run asks nothing
and takes no late answer). When the schedule is done but its last answer is not given, Stop
reveals at once and Rematch is refused (``refuses_rematch``), since the new match would still
be masked. Start is refused while a replay is open and ignores a second click.

The schedule, the storage and the statistics are ``playground.blind``'s; the session side
(who plays the other side, waiting for the answer) is ``Session.start_blind``.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

import numpy as np

from playground import next_page
from playground.blind import PERSON, BlindError, BlindRun, summary_markdown
from playground.opponents import short_name

if TYPE_CHECKING:  # pragma: no cover
    from playground.app import TabUI

HIDDEN = "?"  # what the opponent dropdown shows during a blind session
PERSON_LABEL = "A person (join code)"


HIDDEN_SEAT_BOT = "a hidden bot plays your seat"  # the person's HUD in a bot round of a blind session
# a page that leaves during a blind session (a reload, a closed tab) ends it; the browser asks first
LEAVE_GUARD_ON = "window.onbeforeunload = (e) => { e.preventDefault(); e.returnValue = ''; };"
LEAVE_GUARD_OFF = "window.onbeforeunload = null;"
BLIND_CUT_SHORT = "Your blind session ended"  # the next page's note about a session its last page ended


def note_cut_short(whose: str, run: BlindRun) -> None:
    """A page closed while ``run`` was on (it is stored as abandoned): the next page of
    ``whose`` (its browser) says so once, instead of opening on an ordinary match as if
    nothing happened."""
    b = run.public()
    answered = sum(r["guess"] is not None for r in b["results"])
    next_page.leave(whose, BLIND_CUT_SHORT, f"It ended when its page closed, after {len(b['results'])} of "
                    f"{b['rounds']} rounds ({answered} answered); what was played is kept: playground blind report "
                    f"--session {run.id}. Start a new session to go on.", seconds=None)


class BlindPanel:
    def __init__(self, tab: TabUI, labels: list[str]):
        self.tab = tab
        self.run: BlindRun | None = None  # the run in play, or the last one (its reveal stays up)
        self.locked = False
        self._revealed = False
        self._modal = None
        self._asked: int | None = None  # the round the open question is about
        self._starting = False  # a Start click is being handled: a second one is ignored
        self._opp_before: str | None = None  # the opponent dropdown's value when the session started
        self._lock = threading.Lock()
        self._checks: dict[str, Any] = {}
        gui = tab.client.gui
        self.folder = gui.add_folder("Blind session", expand_by_default=False)
        with self.folder:
            self.intro_md = gui.add_markdown(
                "Face the opponents you tick without being told which one plays each round "
                "(counterbalanced order), answer *human or bot?* after each round, see who was "
                "who at the end."
            )
            # a heading, not a nested folder: a folder inside a collapsed one could open with
            # zero height on a loaded page (its boxes hidden, yet there to click)
            self.pick_md = gui.add_markdown("**Opponents to hide**")
            self.rounds_box = gui.add_number("Rounds per opponent", 2, min=1, max=50, step=1)
            self.ask_box = gui.add_checkbox("Ask human or bot?", True, hint="After every round, before the next one starts")
            self.start_btn = gui.add_button("Start blind session")
            self.stop_btn = gui.add_button("Stop blind session", visible=False)
            self.status_md = gui.add_markdown("")
        self.set_options(labels)
        self.start_btn.on_click(lambda _e: self.start())
        self.stop_btn.on_click(lambda _e: self.stop())

    # ------------------------------------------------------------ state
    @property
    def active(self) -> bool:
        """A blind session of this tab's own match is on: running, or done with the last answer to give."""
        run = self.run
        return run is not None and not self._revealed and (self.tab.session.blind is run or run.complete)

    def _hiding(self, session) -> bool:
        return self.active and session is self.tab.session

    def set_options(self, labels: list[str]) -> None:
        """(Re)list the opponents that can be ticked (the arena's opponent list)."""
        for box in self._checks.values():
            box.remove()
        self._checks = {}
        names = [*labels, PERSON_LABEL]
        with self.folder:  # inside the folder, also when the arena's list changes later
            for i, label in enumerate(names):  # right under the heading: orders between it and the next row
                self._checks[label] = self.tab.client.gui.add_checkbox(
                    label, False, order=self.pick_md.order + (i + 1) / (len(names) + 1), visible=self.pick_md.visible)

    def relist(self, labels: list[str]) -> None:
        """The opponent list changed (a checkpoint came or went): the same boxes, ticks kept,
        unless the labels differ. Not while a session is on (its boxes are its picks)."""
        if self.locked or [*labels, PERSON_LABEL] == list(self._checks):
            return
        ticked = {label for label, box in self._checks.items() if box.value}
        self.set_options(labels)
        for label in ticked & set(self._checks):
            self._checks[label].value = True

    def _show_picks(self, on: bool) -> None:
        self.pick_md.visible = on
        for box in self._checks.values():
            box.visible = on

    def picked(self) -> list[str]:
        """The ticked labels, as the server has them."""
        return [lb for lb, box in self._checks.items() if box.value]

    # ------------------------------------------------------------ start
    def start(self) -> None:
        with self._lock:  # a double click: the second must not build (and store) a second run
            if self._starting:
                return
            self._starting = True
            self.start_btn.disabled = True
        try:
            self._start()
        finally:
            with self._lock:
                self._starting = False
                self.start_btn.disabled = self.locked

    def _start(self) -> None:
        tab = self.tab
        picked = self.picked()
        entries = [PERSON if lb == PERSON_LABEL else (tab.opponents.spec(lb) or lb) for lb in picked]
        if tab.host is not None:
            return tab.notify("Cannot start", "Leave the joined match first: a blind session is played in your own match.", "red")
        if tab.session.spectating:
            return tab.notify("Cannot start", "Take your seat back first (Spectate).", "red")
        if self.active or self.locked:  # locked: a run was started, the loop may not have taken it yet
            return tab.notify("Already blind", "Stop the blind session first.", "yellow")
        if tab.replay.showing or tab.session.branched:  # its rounds would be played unseen, or in a branch
            return tab.notify("Cannot start", "Go back to your match first (Replay: Back to my match).", "red")
        try:
            rounds = int(self.rounds_box.value)
            run = BlindRun(entries, rounds, arena=tab.session.arena_name, player=tab.player,
                           store=tab.app.store, ask=bool(self.ask_box.value), policy_factory=tab.session.policy_factory)
        except (BlindError, ValueError, TypeError) as exc:
            return tab.notify("Cannot start a blind session", str(exc), "red")
        except Exception as exc:  # e.g. the store is locked or unwritable: say so, play nothing blind
            return tab.notify("Cannot start a blind session", f"{exc!r}", "red")
        if tab.guest is not None:  # a friend already joined: they are the person
            run.guest = (tab.guest.pilot, tab.guest.player)
        self.run, self._revealed = run, False
        self._lock_controls()
        tab.session.start_blind(run)
        need = ""
        if PERSON in entries and run.guest is None:  # waiting for them mid-run would say which round is theirs
            need = (f" One opponent is a person: give them your join code {tab.code} (Play a friend) now; "
                    "if they are not in when their round comes, the wait tells you it is theirs.")
        tab.notify("Blind session", f"{run.rounds} rounds against {len(entries)} hidden opponents.{need}", "blue")

    def stop(self) -> None:
        """Stop: end the run in play, or (schedule done, last answer not given) reveal now."""
        run = self.run
        if run is None or self._revealed:
            return
        if self.tab.session.blind is run:
            self.tab.session.stop_blind()  # the loop ends it; its "stopped" event brings the reveal
            return
        run.close()
        self._close_question()
        self._reveal(stopped=True)

    def refuses_rematch(self) -> bool:
        """Rematch while the schedule is done but its last answer is not given: refused (the
        new match would still be masked and the reveal would come after ordinary rounds)."""
        if not self.active or self.tab.session.blind is self.run:  # a running one: the session refuses
            return False
        self.tab.notify("Blind session", "Answer the last question (or Stop the blind session) first.", "yellow")
        return True

    def _frozen(self) -> tuple:
        """Controls that would end the session or tell who plays (opponent, arena, seat 0, joining)."""
        t = self.tab
        boxes = (t.opp_box, t.arena_box, t.watch_btn, t.play_btn, t.demos.assist_box, t.join_btn, self.start_btn)
        name = getattr(t, "name_box", None)  # renaming mid-session would split its rounds between two players
        return boxes + ((name,) if name is not None else ())

    def _lock_controls(self) -> None:
        tab = self.tab
        self.locked = True
        self._opp_before = tab.opp_box.value  # shown again after the reveal when seat 1 is not a listed bot
        tab.opp_box.options = [HIDDEN]
        tab.opp_box.value = HIDDEN
        tab.opp_box.label = "Opponent (hidden: blind session)"  # the "?" and the locked boxes say why
        for box in self._frozen():
            box.disabled = True
        self._show_picks(False)
        self.stop_btn.visible = True
        tab.run_javascript(LEAVE_GUARD_ON)  # a reload would end the session: the browser asks first
        self.status_md.content = "_blind session on: the opponent's name is hidden everywhere until the end_"

    def _unlock_controls(self) -> None:
        tab = self.tab
        with tab.opponents.lock:  # a re-list from another thread lands before or after, not between
            labels = tab.opponent_labels(tab.session.arena_name)
            seat = tab.session.them
            current = tab.opponents.label(seat.name)
            if current is None and seat.kind == "bot":  # e.g. a checkpoint outside the listed folders
                current = tab.opponents.add_unlisted(seat.name)  # (a label of its own: one shared blanks the page)
                labels = [*labels, current]
            if current is None:  # a person plays me: the dropdown shows the bot from before
                current = self._opp_before if self._opp_before in labels else labels[0]
            tab.opp_box.options = labels
            tab.opp_box.value = current
        tab.opp_box.label = "Opponent"
        self.locked = False
        for box in self._frozen():
            box.disabled = False
        self._show_picks(True)
        self.stop_btn.visible = False
        tab.run_javascript(LEAVE_GUARD_OFF)

    # ------------------------------------------------------------ hooks the tab calls
    def mask(self, snap: dict, seat: int, guest: bool = False) -> dict:
        """The HUD snapshot with the opponent hidden: for the blind player's own view (in ``seat``),
        and for the person who joined (``guest``), whose seat a hidden bot plays in the other rounds."""
        if guest:
            return self._mask_for_the_person(snap, seat)
        if not self.active:
            return snap
        b = snap.get("blind") or self.run.public()  # the schedule is done, the last answer not given yet
        snap = dict(snap)
        seats = [dict(s) for s in snap["seats"]]
        seats[1 - seat]["name"] = b["label"]
        snap.update(seats=seats, opponent=b["label"], pending_opponent=None, round=b["round"], best_of=b["rounds"],
                    blind_question=b["question"])  # (the last one still open: no reveal yet)
        return snap

    @staticmethod
    def _mask_for_the_person(snap: dict, seat: int) -> dict:
        """The joined person's view of the host's blind session: the bot that plays their seat in
        a bot round is not named (nor its rounds won, credited to "you"), and the round count is
        the session's, as on the host's page."""
        b = snap.get("blind")
        if b is None:
            return snap
        snap = dict(snap)
        seats = [dict(s) for s in snap["seats"]]
        if seats[seat]["kind"] == "bot":  # its round is not the person's: no result or goal of its is theirs
            seats[seat]["name"] = HIDDEN_SEAT_BOT
            snap.update(hidden_bot_seat=True, goal=None)
        # (the session's rounds won mix the hidden bots' rounds into the person's)
        snap.update(seats=seats, opponent=None, pending_opponent=None, round=b["round"], best_of=b["rounds"],
                    round_wins=None)
        return snap

    def hud_lines(self, snap: dict, guest: bool = False) -> list[str]:
        b = snap.get("blind")
        if not guest and self.active:
            b = b or self.run.public()
        if b is None:
            return []
        if guest:
            return ["_blind session of your host: you play their person rounds; in the others a bot plays your seat_"]
        line = f"**Blind session** · round {b['round']} of {b['rounds']} · {b['label']}"
        if b["waiting"]:
            line += f" · _{b['waiting']}_"
        return [line]

    def scrub(self, text: str) -> str:
        run = self.run
        return run.scrub(text) if run is not None and self.active else text

    def tallies(self) -> bool:
        """While blind: this session's tallies by label, its running score, the ladder hidden."""
        if not self.active:
            return False
        tab, run = self.tab, self.run
        results = run.public()["results"]
        md = [f"**Blind session** ({tab.player}), opponents hidden until the end", "",
              "| opponent | W | D | L |", "|---|---|---|---|"]
        for label in run.labels.values():
            outs = [r["outcome"] for r in results if r["label"] == label]
            md.append(f"| {label} | {outs.count('win')} | {outs.count('draw')} | {outs.count('loss')} |")
        tab.tally_md.content = "\n".join(md)
        points = np.cumsum([{"win": 1.0, "draw": 0.5}.get(r["outcome"], 0.0) for r in results])
        n = np.arange(1, len(points) + 1, dtype=float)
        tab.plot.data = (n, 100.0 * points / n) if len(points) else (np.zeros(1), np.zeros(1))
        title = "Running score (%) in this blind session"  # (the title before it named the opponent from before)
        if tab.plot.title != title:
            tab.plot.title = title
        self.ladder()
        return True

    def ladder(self) -> bool:
        if not self.active:
            return False
        label = self.run.public()["label"]
        self.tab.ladder_md.content = (
            f"Your chance vs **{label}**: hidden during the blind session  \n"
            "_the ladder is hidden too (its game counts would tell who you are playing); it is back after the reveal_"
        )
        return True

    def on_event(self, session, kind: str, data: dict) -> None:
        """Loop thread: the question after a round, the reveal at the end."""
        run = self.run
        if run is None or session is not self.tab.session:
            return
        # ask only while this run is the session's (not after a stop: the late answer would land in a revealed run)
        if (kind == "round_end" and session.blind is run and not run.closed and not self._revealed
                and run.question is not None and data.get("outcome") != "abandoned"):
            self._ask(run.question)
        elif kind == "blind" and data.get("id") == run.id and data["state"] == "started":
            # the panels hide the opponent from here: redrawn once the loop has taken the run,
            # since a refresh before that (at the Start click) still sees no blind session
            self._refresh_panels()
        elif kind == "blind" and data.get("id") == run.id and data["state"] in ("over", "stopped"):
            # the reveal reads the store and redraws panels: not under the session lock the loop holds here
            if data["state"] == "stopped":
                self._close_question()
                threading.Thread(target=self._reveal, args=(True,), daemon=True).start()
            else:
                threading.Thread(target=self._maybe_reveal, daemon=True).start()

    def _refresh_panels(self) -> None:
        self.tab.panels.submit(self.tab.refresh_tallies)

    # ------------------------------------------------------------ the question
    def _ask(self, round_number: int) -> None:
        gui = self.tab.client.gui
        with self._lock:
            self._close_question_locked()
            self._asked = round_number
            with gui.add_modal("Human or bot?") as modal:
                label = next((r["label"] for r in self.run.public()["results"] if r["round"] == round_number), "")
                gui.add_markdown(f"Round {round_number} ({label}): was your opponent a **human** or a **bot**?")
                human = gui.add_button("Human")
                bot = gui.add_button("Bot")
            self._modal = modal
        human.on_click(lambda _e: self.answer(round_number, "human"))
        bot.on_click(lambda _e: self.answer(round_number, "bot"))

    def answer(self, round_number: int, guess: str) -> None:
        run = self.run
        if run is None or self._revealed or run.closed:
            self._close_question()
            return
        if run.question != round_number:  # a second click on the same dialog: already taken
            return
        try:
            run.answer(round_number, guess)
        except (BlindError, ValueError) as exc:
            self.tab.notify("Answer not taken", str(exc), "red")
        except Exception as exc:  # e.g. the store is locked: the question stays open, answer again
            self.tab.notify("Answer not stored", f"{exc!r}; answer again", "red")
            return
        self._close_question()
        self._maybe_reveal()

    def _close_question(self) -> None:
        with self._lock:
            self._close_question_locked()

    def _close_question_locked(self) -> None:
        if self._modal is not None and not self._modal.closed:
            try:
                self._modal.close()
            except Exception:
                pass
        self._modal, self._asked = None, None

    # ------------------------------------------------------------ the reveal
    def _maybe_reveal(self) -> None:
        run = self.run
        if run is not None and run.complete and run.question is None:
            self._reveal(stopped=False)

    def _reveal(self, stopped: bool) -> None:
        run = self.run
        with self._lock:  # the last answer (GUI thread) and the end event (loop thread) can race here
            if self._revealed:
                return
            self._revealed = True
        self._unlock_controls()
        try:
            text = summary_markdown(run.summary(), label=short_name)
        except Exception as exc:
            text = f"_blind summary unavailable: {exc}_"
        if stopped:
            text = text.replace("**Blind session over**", "**Blind session stopped**", 1)
        text += f"\n\n_session `{run.id[:8]}` · `playground blind report --session {run.id[:8]}`_"
        self.status_md.content = text
        gui = self.tab.client.gui
        with gui.add_modal("Blind session: the reveal") as modal:
            gui.add_markdown(text)
            close = gui.add_button("Close")
        close.on_click(lambda _e: modal.close())
        self._refresh_panels()
        self.tab.demos.render()  # its per-opponent table was dropped while blind
