"""Recorded rounds as DQN transitions: each round replayed in a real arena, scored as online.

Seed 002_ section 4 trains a Q-network on the collected human replays, with expert-defined
artificial rewards computed at every (state, action) timepoint. A recorded episode holds the
pilot's observations and clean controls, not the rewards of a reward set chosen at training
time, and some terms read privileged arena state (tank's ``danger``: the bullets' velocities).
So every round is re-simulated from its replay log (``playground.replay``: the seed and both
seats' executed controls per physics step), and at each recorded decision:

- the state is the arena's observation for the recorded seat, checked bit for bit against the
  recording's row (a round that does not replay is skipped);
- the action is the action-table row nearest the recorded clean controls;
- the reward is the run's reward set scored (``agents.rewards.score``) on the context
  ``agents.rewards.step_context`` builds from the live arena after the decision's physics
  steps: their events, done and winner, the share of the time limit used, the action's row
  for the action terms. That is what ``ShapedReward`` gives online for the same game, with
  the dense terms at full weight (annealing, ``--reward-anneal``, is the online steps');
- n-step returns (``agents.dqn.NStepWindow``) and the network's input (``agents.dqn.net_input``,
  with its deltas) are the online transitions'.

A decision starts a transition (is *demonstrated*) when:

- its clean controls are within ``ACTION_TOLERANCE`` of a row in every control (the recorder's
  own tolerance for ``infos/action_index``): a keyboard's values, or a bot's table rows.
  One farther from every row (an analog stick half turned, a heuristic's proportional
  steering) is skipped, not snapped: the next state followed controls that no row holds, and
  the large-margin loss would rank first a row the pilot did not choose;
- it was executed as recorded: the log's executed controls, at every physics step of the
  decision, are within the tolerance of that row too (DART noise or a random spell of
  ``demos generate --dart-switch`` drove the arena with other controls, or the pilot's keys
  changed mid-decision);
- the pilot drove: in "bot drives me" rounds the bot's own decisions are context, as for
  bc (``agents.demo_data.takeover_data``).

A decision that is no demonstration because it was executed otherwise, or was the bot's, but
whose executed controls held one table row all decision long (a random spell of ``--dart-switch``,
DART noise clipped onto a row, a bot's table row) is off-policy *experience*: a transition with
the executed row, learnt by the TD loss alone (``DemoTransitions.experience``), never a label for
the large-margin loss, as nobody chose it as the best action.

A skipped decision still happened: its reward counts in the n-step returns of the decisions
before it. A cut (``discard_last``) or a round left unfinished ends the chain without an end
of game: the decisions before it bootstrap from the state after the last one kept.

Rounds without a replay log, or whose log does not replay (another arena version, an
observation that differs, another decision interval), are skipped with a note naming them;
when none is usable, ``RecordedDemosError``.
"""

from __future__ import annotations

import collections
import dataclasses
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from agents.demo_data import BCDataError, is_assisted_round, step_flags
from agents.dqn import DemoTransitions, NStepWindow, net_input
from agents.rewards import score, step_context, weighted_terms
from envs.arena import DECISION_INTERVAL
from envs.registry import arena_class
from playground.demos import DatasetError, Demonstration, load_demonstrations
from playground.recorder import DEFAULT_ACTION_TOLERANCE as ACTION_TOLERANCE  # the recorder's table-row marks
from playground.replay import RecordedRound, ReplayError, Replayer, open_round


class RecordedDemosError(ValueError):
    """Recordings that give no transitions (no round replays, or none has a demonstrated decision)."""


# why one recorded round cannot be replayed: its log or file (ReplayError, DatasetError), or its
# info columns against its decisions (BCDataError); ``replay_failure`` words it
REPLAY_FAILURES = (ReplayError, DatasetError, BCDataError)


def replay_failure(exc: Exception) -> str:
    return exc.reason if isinstance(exc, (ReplayError, DatasetError)) else str(exc)


@dataclasses.dataclass
class Skipped:
    """Decisions that start no transition, by reason (see the module doc)."""

    off_table: int = 0
    not_as_recorded: int = 0
    bot: int = 0
    # of the not_as_recorded and bot decisions, those whose executed controls held one table row all
    # decision long: learnt as experience with that row (the TD loss only: no one chose it as the best)
    executed_rows: int = 0


@dataclasses.dataclass
class ReplayedDecision:
    """One recorded decision as its round's re-simulation played it."""

    index: int
    raw: np.ndarray  # the seat's observation before it (checked against the recording)
    prev: np.ndarray | None  # the one before that; None at the start of a chain
    next_raw: np.ndarray  # after the decision's physics steps
    ctx: object  # agents.rewards.StepContext of the decision, what a reward set scores
    action: int | None  # the action-table row it demonstrates, None when it starts no demonstration
    executed_row: int | None  # with action None: the table row its executed controls held all decision long
    done: bool  # the game ended in it
    chain_breaks: bool  # a discard_last cut follows: the next decision starts a new chain


def replay_decisions(rnd: RecordedRound, demo: Demonstration, skipped: Skipped):
    """Re-simulate one recorded round and yield its decisions (``ReplayedDecision``), counting in
    ``skipped`` those that start no transition; ``ReplayError`` when it does not replay (raised
    as the walk reaches the fault, so consume it whole)."""
    log = rnd.log
    if log.decision_interval != DECISION_INTERVAL:
        raise ReplayError(rnd.log_path, f"recorded at {log.decision_interval} physics steps per decision; "
                                        f"the env decides every {DECISION_INTERVAL}")
    cls = arena_class(log.arena)
    table, names = cls.actions.table, cls.actions.names
    actions = np.asarray(demo.actions, np.float32)
    n = len(actions)
    if len(rnd.observations) != n + 1:
        raise ReplayError(rnd.log_path, f"{len(rnd.observations)} observation rows for {n} decisions")
    takeover = step_flags(demo, "takeover", n)
    takeover = np.zeros(n, bool) if takeover is None else takeover
    assisted = step_flags(demo, "assisted", n)
    assisted = np.full(n, is_assisted_round(demo, takeover)) if assisted is None else assisted
    pilot = ~assisted | takeover
    arena = Replayer(log, rnd.log_path).start()
    seat, controls, steps = log.seat, log.controls, rnd.obs_steps

    def advance_to(k: int, what: str) -> None:
        while arena.step_count < k:
            if arena.done:
                raise ReplayError(rnd.log_path, f"the re-simulated round ended at step {arena.step_count}, before {what}")
            arena.step_trusted(controls[arena.step_count, 0], controls[arena.step_count, 1])

    def replayed(i: int, o: np.ndarray) -> np.ndarray:
        if not np.array_equal(o, rnd.observations[i]):
            raise ReplayError(rnd.log_path, f"observation row {i} (step {int(steps[i])}) differs from the recording: "
                                            "the round does not replay")
        return o

    raw = prev = None  # this decision's observation and the previous one's; None at the start of a chain
    for i in range(n):
        if raw is None:
            advance_to(int(steps[i]), f"observation row {i}")
            raw = replayed(i, arena.observe(seat))
        row = cls.actions.nearest(actions[i])
        executed = controls[int(steps[i]), seat]
        # every physics step of the decision (a pilot's keys are read each step, so they can change mid-decision)
        ran = controls[int(steps[i]):min(int(steps[i]) + DECISION_INTERVAL, log.steps), seat]
        erow = cls.actions.nearest(ran[0])
        held = float(np.abs(table[erow] - ran).max()) <= ACTION_TOLERANCE  # one row, every physics step of it
        executed_row = None
        if float(np.abs(table[row] - actions[i]).max()) > ACTION_TOLERANCE:
            skipped.off_table += 1
            action = None
        elif float(np.abs(table[row] - ran).max()) > ACTION_TOLERANCE:
            skipped.not_as_recorded += 1
            action, executed_row = None, erow if held else None
        elif not pilot[i]:
            skipped.bot += 1
            action, executed_row = None, row
        else:
            action = row
        skipped.executed_rows += executed_row is not None
        played = action if action is not None else executed_row  # what the action terms score
        events = []
        end = min(int(steps[i]) + DECISION_INTERVAL, log.steps)
        while arena.step_count < end and not arena.done:
            events.extend(arena.step_trusted(controls[arena.step_count, 0], controls[arena.step_count, 1]))
        next_raw = arena.observe(seat)
        ctx = step_context(arena, seat, raw, next_raw, [(e.kind, e.seat) for e in events],
                           action=names[played] if played is not None else "",
                           controls=table[played] if played is not None else executed)
        done = bool(arena.done)
        if done and i != n - 1:
            raise ReplayError(rnd.log_path, f"the re-simulated round ended at decision {i} of {n}")
        breaks = not done and i + 1 < n and int(steps[i + 1]) != arena.step_count
        yield ReplayedDecision(i, raw, prev, next_raw, ctx, action, executed_row, done, breaks)
        if done:
            break
        if breaks:
            raw = prev = None
        elif i + 1 < n:
            raw, prev = replayed(i + 1, next_raw), raw
    advance_to(int(steps[n]), "the final observation")
    replayed(n, arena.observe(seat))


def round_transitions(rnd: RecordedRound, demo: Demonstration, terms, n_step: int, gamma: float, deltas: bool,
                      skipped: Skipped, experience: list | None = None) -> list[tuple]:
    """One recorded round's demonstrated transitions (``NStepWindow`` tuples); with ``experience``
    a list, the transitions of its executed rows (``Skipped.executed_rows``) are appended to it.
    ``ReplayError`` when the round does not replay."""
    window = NStepWindow(n_step, gamma)
    demonstrated: collections.deque[bool] = collections.deque()  # per transition pushed, in the order they come out
    out: list[tuple] = []
    mine: list[tuple] = []  # this round's experience: handed over only once the whole round has replayed

    def take(ts: list[tuple]) -> None:
        for t in ts:
            if demonstrated.popleft():
                out.append(t)
            else:
                mine.append(t)

    done, next_x = False, None
    for d in replay_decisions(rnd, demo, skipped):
        x = net_input(d.raw, d.raw if d.prev is None else d.prev, deltas)
        reward = sum(score(terms, d.ctx).values(), 0.0)
        next_x = net_input(d.next_raw, d.raw, deltas)
        done = d.done
        action = d.action if d.action is not None else d.executed_row if experience is not None else None
        if action is not None:
            demonstrated.append(d.action is not None)
        take(window.push(x, action, float(reward), next_x, done))
        if d.chain_breaks:
            take(window.cut(next_x))
    if not done and next_x is not None:  # left unfinished, or cut at its end
        take(window.cut(next_x))
    if experience is not None:
        experience.extend(mine)
    return out


def recorded_transitions(
    items: Iterable[str | Path], arena: str, root: Path | str | None, weights: dict[str, float], *,
    n_step: int, gamma: float, deltas: bool, log: Callable[[str], None] = print,
) -> DemoTransitions:
    """The transitions of every usable round of the datasets ``items`` (ids, folders) for the
    run's reward ``weights``; notes for skipped rounds go to ``log``. Raises
    ``playground.demos.DatasetError`` for a dataset that cannot be read or is another arena's,
    ``RecordedDemosError`` for an npz export (it holds no replay logs) or when nothing is usable."""
    terms = weighted_terms(arena, weights)
    items = list(dict.fromkeys(str(i) for i in items))  # one dataset named twice counts once, not double
    for item in items:
        if item.lower().endswith(".npz"):
            raise RecordedDemosError(f"{item}: an npz export holds no replay logs, so its rounds cannot be replayed "
                                     "to score each decision's reward; give the dataset it was exported from (its id "
                                     "or folder)")
    rows: list[tuple] = []
    experience: list[tuple] = []  # executed rows that no one decided: TD targets, never margin labels
    datasets = []
    skipped = Skipped()
    for item in items:
        demos = load_demonstrations([item], arena, root, purpose="to train a Q-network for")
        used, failed = 0, {}  # failed: reason -> episodes
        before = len(rows)
        for d in demos:
            try:
                rnd = open_round(item, d.episode_id, root)
                rows.extend(round_transitions(rnd, d, terms, n_step, gamma, deltas, skipped, experience))
                used += 1
            except REPLAY_FAILURES as exc:
                failed.setdefault(replay_failure(exc), []).append(d.episode_id)
        dataset_id = demos[0].dataset_id if demos else item
        for reason, episodes in failed.items():
            which = f"episode {episodes[0]}" if len(episodes) == 1 else f"episodes {_ranges(episodes)}"
            log(f"skipped {dataset_id} {which}: {reason}")
        datasets.append({"id": dataset_id, "episodes": used, "skipped_episodes": sum(len(e) for e in failed.values()),
                         "transitions": len(rows) - before})
    n_rounds = sum(d["episodes"] for d in datasets)
    if not n_rounds:
        held = sum(d["skipped_episodes"] for d in datasets)
        raise RecordedDemosError(f"no round of {', '.join(items)} can be replayed ({held} skipped"
                                 + (", see above" if held else ": the datasets hold no episodes") + "); the DQN family "
                                 "scores each decision's reward in the round's replay, from its replay log")
    if not rows:
        raise RecordedDemosError(f"the {n_rounds} replayed rounds of {', '.join(items)} hold no demonstrated decision: "
                                 f"{skipped.off_table:,} are farther than {ACTION_TOLERANCE:g} from every action-table row, "
                                 f"{skipped.not_as_recorded:,} were executed otherwise (DART noise, random spells), "
                                 f"{skipped.bot:,} were the bot's ('bot drives me')")
    sources = {"datasets": datasets, "transitions": len(rows), "experience_transitions": len(experience),
               "skipped_decisions": dataclasses.asdict(skipped), "action_tolerance": ACTION_TOLERANCE,
               "n_step": n_step, "gamma": gamma}
    return DemoTransitions(*_arrays(rows), sources, experience=_arrays(experience) if experience else None)


def _arrays(rows: list[tuple]) -> tuple[np.ndarray, ...]:
    """``NStepWindow`` tuples as (obs, actions, returns, next_obs, dones, discounts) arrays."""
    obs, act, ret, nxt, done, disc = zip(*rows)
    return (np.asarray(obs, np.float32), np.asarray(act, np.int64), np.asarray(ret, np.float32),
            np.asarray(nxt, np.float32), np.asarray(done, np.float32), np.asarray(disc, np.float32))


def _ranges(episodes: list[int]) -> str:
    """[0, 1, 2, 5] -> '0-2, 5'."""
    out, start = [], None
    for k, e in enumerate(episodes):
        if start is None:
            start = e
        if k + 1 == len(episodes) or episodes[k + 1] != e + 1:
            out.append(f"{start}" if start == e else f"{start}-{e}")
            start = None
    return ", ".join(out)
