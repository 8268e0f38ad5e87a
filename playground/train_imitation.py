"""``playground train ARENA bc | dagger | distill``: bots from recordings (seeds 002_ and 000_).

The command's flags and its end-of-run report are ``playground.commands.train``'s; this module
runs the three imitation trainers, each returning a ``TrainerResult``:

- ``bc``: behavioural cloning (002_ §3) from recorded datasets; "bot drives me" rounds count
  the person's takeover rows once as labels, the bot's own rows as context only;
- ``dagger``: the same with the takeover corrections weighted 3, and with ``--expert SPEC`` rounds
  where the clone plays and SPEC labels what it visits;
- ``distill``: 000_'s pipeline, a Markov ensemble over multi-resolution quantisation plus the
  arena's rules, a bootstrap of games it plays, and a DNN distilled from them.

Each ends with the same final evaluation against the reference opponents, written into the
checkpoint with the command that made it.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from agents.specs import make_policy
from envs.registry import arena_class
from playground.commands.train import (
    DEFAULT_BOOTSTRAP_OPPONENT,
    DEFAULT_FEATURES,
    TrainerResult,
    command_record,
    progress_on,
    ui_lists,
)
from playground.errors import CliError

FEW_DEMONSTRATED = 1000  # decisions (about 33 s of play) below which distill warns


def _recorded_demos(args: argparse.Namespace):
    from playground.demos import DatasetError, load_demonstrations

    if not args.demos:
        raise CliError(f"{args.algo} learns from recordings: give --demos DATASET... "
                       "(ids from `playground demos list`, dataset folders, or exported .npz files)"
                       + ("; or --expert SPEC to label the clone's own games" if args.algo == "dagger" else ""))
    try:
        demos = load_demonstrations(args.demos, args.arena, args.demos_root)
    except DatasetError as exc:
        raise CliError(str(exc)) from None
    if not demos:
        raise CliError(f"the datasets {args.demos} hold no episodes")
    _check_values(demos, args.arena)
    return demos


def _check_values(demos, arena: str) -> None:
    """A NaN or an action out of the controls' range is named where it is: dataset, episode,
    step and column (the trainers' own checks see only the concatenated arrays)."""
    import numpy as np

    cls = arena_class(arena)
    lo, hi = cls.controller.low - 1e-4, cls.controller.high + 1e-4
    for d in demos:
        obs, act = np.asarray(d.observations, np.float64), np.asarray(d.actions, np.float64)
        where = f"{d.dataset_id} episode {d.episode_id}"
        bad = ~np.isfinite(obs)
        if bad.any():
            step, col = (int(v[0]) for v in np.nonzero(bad))
            raise CliError(f"{where}: observation {step} has {cls.features.names[col]}={obs[step, col]:g}; "
                           "drop that episode (or fix the value) and train again")
        bad = ~np.isfinite(act) | (act < lo) | (act > hi)
        if bad.any():
            step, col = (int(v[0]) for v in np.nonzero(bad))
            raise CliError(f"{where}: action {step} has {cls.controller.names[col]}={act[step, col]:g}, outside "
                           f"[{cls.controller.low[col]:g}, {cls.controller.high[col]:g}]; drop that episode (or fix "
                           "the value) and train again")


def _evaluate_imitation(args: argparse.Namespace, out: Path, spec_kind: str, seconds: float, samples: int,
                        summary: list[str] | None = None, extra: dict | None = None):
    """The final evaluation (with a bar), and the lines that name its seeds and replay it.
    ``summary``: the trainer's lines for the end; ``extra``: more ``training`` metadata."""
    from agents.evaluation import EVAL_SEED_BASE, REFERENCE_OPPONENTS, evaluate_many

    spec = f"{spec_kind}:{out}"
    policy = make_policy(spec, args.arena)
    pairs = ((args.eval_games or 40) + 1) // 2  # evaluate_many rounds up to whole pairs
    seeds = f"{EVAL_SEED_BASE}..{EVAL_SEED_BASE + pairs - 1}"
    print(f"  evaluating: {2 * pairs} games against each of {', '.join(REFERENCE_OPPONENTS)} (pairs on seeds {seeds})")
    replay = [f"  the evaluation played {pairs} pair{'s' * (pairs != 1)} per opponent on seeds {seeds}, sides swapped; "
              "replay it (--no-db: without adding them to the store's tallies):"]
    replay += [f"    playground eval {args.arena} {shlex.quote(spec)} {opp} --games {2 * pairs} --seed {EVAL_SEED_BASE} --no-db"
               for opp in REFERENCE_OPPONENTS]
    done = dict(spec=spec, summary=summary or [], replay=replay)
    try:
        with _Stages(progress_on(args)) as bars:
            results = evaluate_many(args.arena, policy, REFERENCE_OPPONENTS, games=2 * pairs, seed=EVAL_SEED_BASE,
                                    progress=bars.counter("final evaluation", "game", 2 * pairs * len(REFERENCE_OPPONENTS)))
    except KeyboardInterrupt:  # the net is trained and saved: only its measurement is lost
        return TrainerResult(str(out), samples, seconds, samples, {}, interrupted=True, unevaluated=True, **done)
    evaluation = {k: v.as_dict() for k, v in results.items()}
    _record_provenance(out, args, evaluation, {**(extra or {}), "evaluation_seeds": [EVAL_SEED_BASE, EVAL_SEED_BASE + pairs - 1]})
    return TrainerResult(str(out), samples, seconds, samples, evaluation, **done)


def _record_provenance(out: Path, args: argparse.Namespace, evaluation: dict, extra: dict | None = None) -> None:
    """The imitation checkpoint's metadata gets what the DQN family's and PPO's hold: the
    command's arguments (the datasets, the bootstrap and its opponent...) and its evaluation
    (``extra``: more of ``training``, such as the evaluation's seeds)."""
    from agents.checkpoint import read_metadata, update_metadata

    training = {**read_metadata(out).get("training", {}), **(extra or {}), "command": command_record(args)}
    update_metadata(out, {"training": training, "evaluation": evaluation})


class _Stages:
    """One progress bar at a time (``playground.commands.eval.progress_bar``: stderr, gone when
    done) fed by the library's callbacks: ``stage(...)`` gives a ``(done, total, *info)``
    callback whose first call closes the bar before it and opens its own; ``counter(...)`` an
    ``update(n)`` one. Off: the callbacks are None, so the library skips them."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.bar = None
        self.desc = None

    def _open(self, desc: str, unit: str, total: int):
        from playground.commands.eval import progress_bar

        self.close()
        self.bar, self.desc = progress_bar(total, True, desc), desc
        self.bar.unit = unit  # (the helper counts games)
        self.bar.refresh()
        return self.bar

    def stage(self, desc: str, unit: str, postfix=None):
        """``postfix(*info)``: the text beside the bar (e.g. the epoch's loss)."""
        if not self.enabled:
            return None

        def update(done: int, total: int, *info) -> None:
            if self.desc != desc or done < self.bar.n:  # another stage, or this one again (a DAgger round's training)
                self._open(desc, unit, total)
            if postfix is not None and info:
                self.bar.set_postfix_str(postfix(*info), refresh=False)
            self.bar.update(done - self.bar.n)

        return update

    def counter(self, desc: str, unit: str, total: int):
        return self._open(desc, unit, total).update if self.enabled else None

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = self.desc = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _loss(loss: float) -> str:
    return f"loss {loss:.3f}"


def _net_line(stats: dict) -> str:
    """The trained net's fit, for the summary (the checkpoint's ``training`` holds the same numbers)."""
    heads = (f"; the control heads it plays: axes mean squared error {stats['axes_mse']:g}, buttons "
             f"{100 * stats['buttons_accuracy']:.1f}% right" if "axes_mse" in stats else "")
    return (f"  net: training accuracy {100 * stats['train_accuracy']:.1f}%"
            + (" (its table head)" if heads else "") + f", final loss {stats['final_loss']:g} "
            f"({stats['epochs']} epochs over {stats['samples']:,} samples, {stats['seconds']:g} s){heads}")


SNAP_HINT_SHARE = 0.1  # a tenth of the decisions losing an axis is a visible change of style


def _snap_line(args: argparse.Namespace, snap: dict) -> str:
    """How many demonstrated decisions moved a stick axis that their action row plays at 0, with
    what to try when that is a large share."""
    axes = ", ".join(f"{n} {100 * v:.1f}%" for n, v in snap["axes"].items() if v > 0)
    line = (f"  stick axes: {100 * snap['share']:.1f}% of the demonstrated decisions moved an axis (|value| >= "
            f"{snap['threshold']:g}) that their action row plays at 0" + (f" ({axes})" if axes else ""))
    if snap["share"] >= SNAP_HINT_SHARE:
        if args.action_table == "fixed":
            line += "; the fixed table has no half-way values: try --action-table extracted --axis-levels 5"
        else:
            n = args.axis_levels  # levels 2 / (n - 1) apart: 0 takes every |value| under half of that
            line += (f"; --axis-levels {n} snaps every |value| under {1 / (n - 1):.2g} to 0: try --axis-levels {n + 2} "
                     f"(under {1 / (n + 1):.2g})")
    return line


class _NothingWritten:
    """Around one pass of imitation training: a Ctrl-C in it says that no checkpoint was written
    (imitation trains to the end in one go; there is no best-so-far to keep), then stops as usual."""

    def __init__(self, what: str, kept: Path | None = None):
        self.what = what
        self.kept = kept  # a file written before this pass (distill's ensemble), which stays

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            saved = (f"only {self.kept} is saved (play it as markov:{self.kept})" if self.kept is not None
                     else "nothing is saved")
            print(f"playground train: stopped during {self.what}, before the checkpoint was written: "
                  f"{saved} (imitation trains in one pass; run it again to finish)", file=sys.stderr)
        return False


def _net_options(args: argparse.Namespace) -> dict:
    """The imitation net's flags that were given (``train_bc`` keywords); the rest keep their defaults."""
    given = {"hidden": args.hidden, "epochs": args.epochs, "batch_size": args.batch_size}
    return {k: v for k, v in given.items() if v is not None}


def _table_options(args: argparse.Namespace) -> dict:
    """The action-table flags, as ``agents.demo_actions.resolve_table`` keywords."""
    return {"axis_levels": args.axis_levels, "max_unexpressed": args.max_unexpressed}


def _clone(args: argparse.Namespace, algorithm: str, correction_weight: float):
    """bc / dagger from recordings: the person's rounds as demonstrations, their takeover
    corrections in "bot drives me" rounds weighted ``correction_weight``, the bot's own
    decisions there as history context only (``agents.demo_data.takeover_data``)."""
    from agents.bc import dagger, train_bc
    from agents.demo_data import BCDataError, axes_snapped_to_zero, takeover_data
    from agents.demo_actions import ActionTableError, resolve_table, table_of

    t0 = time.perf_counter()
    if algorithm == "dagger" and args.expert and not args.demos:  # the heuristic expert alone, from its own games
        print(f"DAgger on {args.arena}: {args.expert} labels {args.rounds} rounds, opponent {args.opponent or 'heuristic:3'}; "
              f"{args.action_table} action table from its first games, history {args.history}, {args.heads} heads"
              + ("\n  (--rounds 0: behavioural cloning on the expert's own first games; no round has the clone play)"
                 if args.rounds == 0 else ""))
        try:
            with _NothingWritten("the DAgger rounds"), _Stages(progress_on(args)) as bars:
                res = dagger(args.arena, args.expert, args.rounds, opponent=args.opponent or "heuristic:3", path=args.out,
                             seed=args.seed, name=args.name, history=args.history, heads=args.heads,
                             action_table=args.action_table, log=_round_logger(bars), **_table_options(args),
                             progress=bars.stage("training", "epoch", _loss), **_net_options(args))
        except (BCDataError, ActionTableError) as exc:
            raise CliError(str(exc)) from None
        return _evaluate_imitation(args, args.out, "bc", time.perf_counter() - t0, res.stats["samples"],
                                   [_net_line(res.stats)])
    try:
        data = takeover_data(_recorded_demos(args), correction_weight, keep_bot_rows=args.keep_bot_rows)
        labelled = data.weights > 0
        table, source = resolve_table(args.arena, data.actions[labelled], args.action_table, **_table_options(args))
    except (BCDataError, ActionTableError) as exc:
        raise CliError(str(exc)) from None
    s = data.summary
    if algorithm == "dagger" and not args.expert and not s["correction_rows"]:
        print(f"playground train: warning: {', '.join(map(str, args.demos))} holds no takeover corrections (rounds "
              "played with 'Bot drives me', holding T) and no --expert labels them, so this is plain behavioural "
              "cloning; record corrections or give --expert heuristic:5", file=sys.stderr)
    what = ("behavioural cloning" if algorithm == "bc" else
            f"DAgger from takeover labels and {args.expert}'s over {args.rounds} rounds" if args.expert and args.rounds else
            "DAgger from takeover labels")
    if algorithm == "dagger" and args.expert and not args.rounds:
        print(f"playground train: note: --rounds 0: {args.expert} labels no round, so this learns from the recordings "
              "alone" + ("" if s["correction_rows"] else ", which hold no takeover corrections: plain behavioural cloning"),
              file=sys.stderr)
    bot = "" if args.keep_bot_rows else f", {s['bot_rows']:,} bot decisions as context only"
    print(f"{what} on {args.arena}: {int(labelled.sum()):,} decisions from {', '.join(map(str, args.demos))} "
          f"({s['demonstration_rows']:,} demonstrated, {s['correction_rows']:,} takeover corrections "
          f"x{correction_weight:g}{bot}); {len(table)} actions ({source} table), history {args.history}, {args.heads} heads")
    common = dict(seed=args.seed, name=args.name, history=args.history, heads=args.heads, **_net_options(args))
    try:
        with _NothingWritten("training"), _Stages(progress_on(args)) as bars:
            common["progress"] = bars.stage("training", "epoch", _loss)
            if algorithm == "dagger" and args.expert:  # the table is resolved again as the expert's labels join
                res = dagger(args.arena, args.expert, args.rounds, observations=data.observations, actions=data.actions,
                             weights=data.weights, starts=data.starts, opponent=args.opponent or "heuristic:3", path=args.out,
                             action_table=args.action_table, **common, **_table_options(args), log=_round_logger(bars))
                samples = res.stats["samples"]  # the recordings and every round's expert labels
            else:
                res = train_bc(args.arena, data.observations, data.actions, sample_weight=data.weights, starts=data.starts,
                               path=args.out, training_info={"takeover": s, "correction_weight": correction_weight},
                               table=table, table_source=source, algorithm=algorithm,
                               **({"continuous": True} if getattr(args, "continuous", False) else {}), **common)
                samples = int(labelled.sum())
    except (BCDataError, ActionTableError) as exc:
        raise CliError(str(exc)) from None
    summary, extra = [_net_line(res.stats)], {}
    if not getattr(args, "continuous", False):  # (continuous heads play the controls as recorded, off the table)
        # the recordings against the table the clone plays (an expert's rounds may have grown it)
        extra["axes_snapped_to_zero"] = snap = axes_snapped_to_zero(table_of(args.arena, res.metadata),
                                                                    data.actions[labelled])
        summary.append(_snap_line(args, snap))
    return _evaluate_imitation(args, args.out, "bc", time.perf_counter() - t0, samples, summary, extra)


def _round_logger(bars: _Stages):
    """``dagger``'s ``log``: the round's line, the finished training's bar out of its way first."""
    def log(r: int, st: dict) -> None:
        bars.close()
        _print_dagger_round(r, st)
    return log


def _print_dagger_round(r: int, st: dict) -> None:
    kd = f", {st['kills']} kills / {st['deaths']} deaths" if st["kills"] or st["deaths"] else ""
    print(f"  round {r}: {st['samples']:,} samples, the clone's games W-D-L {st['wins']}-{st['draws']}-{st['losses']}"
          f"{kd}, {st['actions']} actions")


def bc(args: argparse.Namespace):
    """Behavioural cloning (seed 002_ §3) from recorded datasets; takeover corrections count once."""
    return _clone(args, "bc", args.correction_weight or 1.0)


def dagger(args: argparse.Namespace):
    """DAgger from the takeover labels recorded in the UI (and, with --expert, rounds labelled by that policy)."""
    return _clone(args, "dagger", args.correction_weight or 3.0)


def distill(args: argparse.Namespace):
    """The 000_ pipeline: Markov ensemble + rules, bootstrap, distilled DNN."""
    import numpy as np

    from agents.demo_data import BCDataError, axes_snapped_to_zero, demo_episodes
    from agents.demo_actions import ActionTableError
    from agents.markov import MarkovError, fit_markov  # (MarkovError: levels out of order, unknown features...)
    from agents.markov import distill as distill_net

    n_features = len(arena_class(args.arena).features)
    if isinstance(args.features, int) and args.features > n_features:  # (names are checked by the ensemble)
        raise CliError(f"--features {args.features}: {args.arena} has {n_features} features (`playground arenas "
                       f"{args.arena}` lists them); give a count up to {n_features}, or their names")
    episodes = demo_episodes(_recorded_demos(args))
    n = sum(len(o) for o, _ in episodes)
    opponent = args.opponent or DEFAULT_BOOTSTRAP_OPPONENT
    boot = f"bootstrap x{args.bootstrap:g} against {opponent}" if args.bootstrap > 0 else "no bootstrap"
    print(f"distilling on {args.arena}: {n:,} demonstrated decisions, {boot}, "
          f"{args.action_table} action table, history {args.history}, {args.heads} heads")
    if n < FEW_DEMONSTRATED:
        print(f"playground train: warning: {n:,} demonstrated decisions is little for a Markov ensemble (its contexts "
              f"come from them; the measured bot learnt from 9,101, 5 minutes of play): record more, e.g. "
              f"`playground demos generate --arena {args.arena} --minutes 5`", file=sys.stderr)
    from agents.markov import rules_arenas

    has_rules = args.arena in rules_arenas()
    if not has_rules:  # 000_'s agent is ensemble + rules: here an unseen context has one constant answer
        print(f"playground train: warning: {args.arena} has no hand-written rules (they read an aim error or the "
              f"rival's offset, which {', '.join(rules_arenas())} have): a context the ensemble never saw plays the "
              "most frequent recorded action"
              + ("; the net distils the recordings alone here (--bootstrap 0)" if not args.bootstrap else
                 ", so the bootstrap the net distils is that action wherever the recordings are thin; record more "
                 "rounds, or give --bootstrap 0 to distil the recordings alone"), file=sys.stderr)
    t0 = time.perf_counter()
    ensemble_file = Path(args.out).with_suffix(".markov.json")  # the ensemble + rules agent, for ablations
    markov_kwargs = {"action_table": args.action_table, **_table_options(args),
                     **({"levels": args.levels} if args.levels else {}),
                     **({"features": args.features} if args.features else {})}
    try:
        with _NothingWritten("the ensemble fit"):
            fitted = fit_markov(args.arena, episodes, **markov_kwargs)
        t_fit = time.perf_counter() - t0
        fitted.save(ensemble_file)  # saved at once: it is a bot of its own, and a Ctrl-C later keeps it
        with _NothingWritten("the bootstrap or training", kept=ensemble_file), _Stages(progress_on(args)) as bars:
            res, report = distill_net(args.arena, episodes, bootstrap_factor=args.bootstrap, seed=args.seed, opponent=opponent,
                                  path=args.out, name=args.name, history=args.history, heads=args.heads, **_net_options(args),
                                  ensemble=fitted, bootstrap_progress=bars.stage("bootstrap", "decision"),
                                  train_progress=bars.stage("training", "epoch", _loss))
    except (BCDataError, ActionTableError, MarkovError) as exc:
        raise CliError(str(exc)) from None
    report["markov_seconds"] = round(t_fit, 2)  # (fitted here, before distill's own clock started)
    ens = report["ensemble"]
    snap = axes_snapped_to_zero(ens.table, np.concatenate([a for _, a in episodes]))
    summary = [_net_line(res.stats),
               f"  ensemble: {report['contexts']} contexts at levels {_levels(ens.levels)} over {report['actions']} "
               f"actions, fit in {report['markov_seconds']:g} s; saved as {ensemble_file} (play it as markov:{ensemble_file}"
               + ("; the web UI's Opponent list has it too)" if ui_lists(ensemble_file) else ")"),
               f"  000_'s ablations: markov:{ensemble_file}:norules (the ensemble alone), "
               f"markov:{ensemble_file}:nooverrides (rules only for unseen contexts)"
               + (", rules (the rules alone)" if has_rules else f" ({args.arena} has no rules: see above)"),
               _features_line(args, ens.selected), _bootstrap_line(report, opponent), _snap_line(args, snap),
               f"  pipeline {report['total_seconds']:g} s (training {report['train_seconds']:g} s)"]
    return _evaluate_imitation(args, args.out, "distilled", time.perf_counter() - t0, report["samples"], summary,
                               {"axes_snapped_to_zero": snap})


def _levels(levels) -> str:
    return ",".join(f"{b}:{h}" for b, h in levels)


def _features_line(args: argparse.Namespace, selected: list[str]) -> str:
    """The ensemble's context features, and whether they were given or picked (this tool's choice, not 000_'s)."""
    if not isinstance(args.features, int) and args.features:
        return f"  features (given): {', '.join(selected)}"
    asked = args.features or DEFAULT_FEATURES
    short = f"; only {len(selected)} of the {asked} asked for tell anything" if len(selected) < asked else ""
    return (f"  features kept (--features {asked}: the most informative about the next action, beyond the previous "
            f"one{short}): {', '.join(selected)}")


def _bootstrap_line(report: dict, opponent: str) -> str:
    """What the ensemble + rules played in the bootstrap, and who answered its decisions."""
    boot = report["bootstrap"]
    if not boot.get("games"):
        return "  no bootstrap (--bootstrap 0): the net learnt from the demonstrations alone"
    hits = report["level_hits"]
    total = max(1, sum(hits))
    who = ", ".join(f"{'' if name in ('rules', 'overrides') else 'level '}{name} {100 * h / total:.0f}% ({h:,})"
                    for name, h in zip(report["level_names"], hits))
    kd = f", {boot['kills']} kills / {boot['deaths']} deaths" if boot["kills"] or boot["deaths"] else ""
    return (f"  bootstrap: {boot['games']} games against {opponent} in {report['bootstrap_seconds']:g} s{kd}; "
            f"its {sum(hits):,} decisions were answered by {who} "
            f"(rules: a context the ensemble never saw; overrides: the rules overruling it, to aim or reload)")
