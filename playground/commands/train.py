"""``playground train ARENA ALGO``: train a bot, evaluate it as it learns, keep the best checkpoint.

ALGO dispatches through ``TRAINERS`` (name -> function); each trainer takes the parsed
arguments and returns an object with ``out``, ``steps``, ``seconds``, ``best_step``,
``best_results`` and ``history`` (``agents.dqn.TrainResult`` for the DQN family, a
``TrainerResult`` for the others), which ``run`` reports. The imitation trainers (bc, dagger,
distill) live in ``playground.train_imitation``; a trainer's module is imported only when it
runs, so ``--help`` stays quick (no torch).

Imitation (bc, dagger, distill) shares the flags ``--action-table`` (``extracted``: the
recordings' own control combinations, the default; ``fixed``: the arena's table, refused
when more than ``--max-unexpressed`` of the recordings need other rows), ``--history N`` and
``--heads single|split``. ``bc`` and ``dagger`` read "bot drives me" rounds the same way
(``agents.demo_data.takeover_data``): the person's takeover rows are labels (weight
``--correction-weight``: 1 for bc, 3 for dagger), the bot's own rows are context only.
``dagger --expert SPEC --rounds R`` then runs R rounds where the clone plays and SPEC labels;
the action table is resolved again from all labels before each training (extracted: the
expert's combinations join it; fixed: refused past ``--max-unexpressed``), with or
without ``--demos``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from agents.checkpoint import CLOCK_ONLY_STEPS, MAX_HISTORY
from agents.rewards import RewardError, parse_reward, reward_names
from agents.specs import SHIPPED_BOTS, PolicySpecError, make_policy
from envs.arena import DECISION_INTERVAL, PHYSICS_DT
from envs.registry import ARENAS, arena_class
from playground import argtypes
from playground.errors import CliError, did_you_mean
from playground.opponents import models_dir
from playground.output_paths import claim_holder, claimed, try_claim, writable_folder

SUFFIX = ".safetensors"
TABLE_SOURCES = ("extracted", "fixed")
DEFAULT_ACTION_TABLE = "extracted"
DEFAULT_HISTORY = 0
DEFAULT_HEADS = "single"
DEFAULT_ROUNDS = 3  # dagger --expert


def _names_a_dataset(item: str) -> bool:
    """Whether ``--demos ITEM`` for the DQN family is a recorded dataset rather than a demonstrator
    that plays, by its spelling alone: a demonstrator is 'strafe' or a policy spec (a known
    ``KIND:`` prefix, ``random``, ``rules``, a ``.safetensors`` path); anything else (an id such as
    ``playground/soccer/alice-v0``, a dataset folder, its HDF5 file, an npz) names a dataset."""
    from agents.specs import CHECKPOINT_SUFFIX, SPEC_KINDS

    item = item.strip()
    return not (item == "strafe" or item.partition(":")[0] in SPEC_KINDS or item.endswith(CHECKPOINT_SUFFIX))


def _split_demos(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    """``--demos`` items as (recorded datasets, demonstrators that play), decided by spelling alone."""
    items = args.demos or ()
    return [d for d in items if _names_a_dataset(d)], [d for d in items if not _names_a_dataset(d)]


def _check_dqn_demos(args: argparse.Namespace) -> None:
    """``--demos`` for the DQN family: one demonstrator that plays, or recorded datasets (several)."""
    datasets, players = _split_demos(args)
    if players and datasets:
        raise CliError(f"--demos for a DQN is one demonstrator that plays ({', '.join(players)}) or recorded datasets "
                       f"({', '.join(datasets)}), not both")
    if len(players) > 1:
        raise CliError("--demos for a DQN takes one demonstrator: 'strafe' or a policy spec (or recorded datasets, "
                       "several allowed)")
    if players and players[0] != "strafe":
        try:
            make_policy(players[0], args.arena)
        except PolicySpecError as exc:
            raise CliError(f"--demos for the DQN family is a demonstrator that plays ('strafe' on tank, or a policy "
                           f"spec such as heuristic:5) or recorded datasets: {exc}") from None
    elif players and args.arena != "tank":
        raise CliError("--demos strafe is the tank demonstrator; for other arenas give a policy spec or recorded datasets")
    if args.offline and not datasets:
        raise CliError("--offline trains on recorded rounds alone: give --demos DATASET... (ids from `playground demos "
                       "list` or dataset folders)" + (f"; {players[0]} is a demonstrator that plays online" if players else ""))
    if args.demos_root is not None and not datasets:
        raise CliError("--demos-root is the folder of recorded datasets; --demos names none")
    if args.margin_weight is not None and not args.demos:
        raise CliError("--margin-weight weighs the loss on demonstrated actions: give --demos (a demonstrator or "
                       "recorded datasets) too, or leave it out")
    if args.offline:
        given = [f for f, on in (("--opponent", args.opponent is not None), ("--curriculum", args.curriculum),
                                 ("--reward-anneal", args.reward_anneal is not None)) if on]
        if given:
            raise CliError(f"{', '.join(given)}: about the training games, and --offline plays none (it is evaluated "
                           "against the usual opponents)")


def _recorded_transitions(args: argparse.Namespace, targs, datasets: list[str]):
    """The datasets' rounds replayed into transitions with the run's reward, n-step and inputs."""
    from agents.rewards import parse_reward
    from agents.specs import valid_spec_help
    from playground.demos import DatasetError
    from playground.recorded_transitions import RecordedDemosError, recorded_transitions

    print(f"replaying the rounds of {', '.join(datasets)} to score reward {targs.reward} at every decision")
    try:
        return recorded_transitions(datasets, args.arena, args.demos_root, parse_reward(args.arena, targs.reward),
                                    n_step=targs.n_step, gamma=targs.gamma, deltas=targs.deltas,
                                    log=lambda line: print(f"  {line}"))
    except DatasetError as exc:
        hint = ""
        if exc.reason.startswith("no such dataset"):
            hint = (f"; read as a recorded dataset, as --demos ITEM is unless it is 'strafe' or a policy spec "
                    f"({', '.join(valid_spec_help())})")
        raise CliError(f"--demos: {exc}{hint}") from None
    except RecordedDemosError as exc:
        raise CliError(f"--demos: {exc}") from None


def _share(value: float | None, flag: str) -> float | None:
    if value is not None and not 0.0 <= value <= 1.0:
        raise CliError(f"{flag} is a share from 0 to 1, got {value:g}")
    return value


def _dqn(args: argparse.Namespace):
    from agents.dqn import make_args, preset_arena_note, train, variant_overrides

    if args.curriculum and args.no_curriculum:
        raise CliError("--curriculum and --no-curriculum contradict each other: give one")
    shaping = [flag for flag, given in (("--curriculum-threshold", args.curriculum_threshold),
                                        ("--curriculum-window", args.curriculum_window),
                                        ("--curriculum-mix", args.curriculum_mix)) if given is not None]
    off = "--no-curriculum" if args.no_curriculum else "--opponent without --curriculum" if args.opponent and not args.curriculum else ""
    if shaping and off:  # they would shape a ladder that is not climbed
        raise CliError(f"{' and '.join(shaping)} {'shape' if len(shaping) > 1 else 'shapes'} the curriculum, which {off} turns off: drop "
                       f"{'them' if len(shaping) > 1 else 'it'}, or train with --curriculum")

    datasets = _split_demos(args)[0]
    try:
        targs = make_args(
            args.algo,
            args.preset,
            arena=args.arena,
            seed=args.seed,
            total_steps=args.steps if args.steps is not None else (CLOCK_ONLY_STEPS if args.minutes else None),
            minutes=args.minutes,
            opponent=args.opponent,
            curriculum=True if args.curriculum else (False if args.no_curriculum else None),
            reward=args.reward,
            out=str(args.out),
            log_dir=_run_log_dir(args),
            eval_every=args.eval_every,
            eval_games=args.eval_games,
            name=args.name,
            demos=args.demos[0] if args.demos and not datasets else None,
            demo_datasets=tuple(datasets) or None,
            offline=args.offline or None,
            reward_anneal_steps=args.reward_anneal,
            gamma=args.gamma,
            demo_weight=args.margin_weight,
            hidden=args.hidden,
            curriculum_threshold=_share(args.curriculum_threshold, "--curriculum-threshold"),
            curriculum_window=args.curriculum_window,
            curriculum_mix=_share(args.curriculum_mix, "--curriculum-mix"),
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if args.opponent is not None and not args.curriculum:
        targs.curriculum = False  # an explicit opponent means: train against that one
    elif args.opponent is not None:  # --curriculum --opponent X: climb the ladder up to X (X last if not on it)
        ladder = tuple(targs.curriculum_levels)
        targs.curriculum_levels = ladder[: ladder.index(args.opponent) + 1] if args.opponent in ladder else ladder + (args.opponent,)
    recorded = _recorded_transitions(args, targs, datasets) if datasets else None
    paper = targs.paper_steps
    print(
        f"training {targs.algorithm} on {targs.arena} ({args.preset} preset)"
        + (" offline, on the recordings alone: " if targs.offline else ": ")
        + (f"{args.minutes:g} min" if args.minutes else f"{targs.total_steps:,} {'gradient steps' if targs.offline else 'steps'}")
        + (f" (the paper's budget: {paper:,}{'' if args.steps else f'; --steps {paper} to run it'})"
           if paper and not targs.offline else "")  # (the paper's are env steps, offline's gradient steps)
        + ("" if targs.offline else f", curriculum {' > '.join(targs.curriculum_levels)}" if targs.curriculum
           else f", opponent {targs.opponent}")
        + f", reward {targs.reward}, seed {targs.seed}"
        + (f", demonstrations from {targs.demos}" if targs.demos else "")
    )
    if recorded is not None:
        src, skip = recorded.sources, recorded.sources["skipped_decisions"]
        rounds = sum(d["episodes"] for d in src["datasets"])
        print(f"  demonstrations: {recorded.size:,} transitions from {rounds} recorded rounds of "
              f"{', '.join(d['id'] for d in src['datasets'])}"
              + (f" (not demonstrations: {skip['off_table']:,} decisions off the action table, {skip['not_as_recorded']:,} "
                 f"executed otherwise than decided (DART noise, --dart-switch's random spells), {skip['bot']:,} the bot's; "
                 f"of the last two, {src.get('experience_transitions', 0):,} whose executed controls held one table row "
                 f"are learnt as experience with that row, by the TD loss alone: nobody chose them as the best)"
                 if sum(skip.values()) else "")
              + ("" if targs.offline else f"; {targs.demo_pretrain:,} pretraining steps, then {targs.demo_fraction:g} "
                 "of every minibatch"))
    note = preset_arena_note(args.preset, targs.arena, args.algo)
    if note:
        print(f"  note: {note}")
    games = targs.eval_games + targs.eval_games % 2  # whole pairs, sides swapped
    print(f"  evaluated on {games} games against each of {', '.join(targs.eval_opponents)}"
          + (f" ({targs.eval_games} rounded up to pairs)" if games != targs.eval_games else ""))
    overrides = variant_overrides(args.algo, args.preset)
    if overrides:
        print(f"  {args.algo} overrides the {args.preset} preset: {', '.join(overrides)}")
    flags = _flags_over_preset(args, targs)
    if flags:
        print(f"  flags that override the {args.preset} preset: {', '.join(flags)}")
    print(f"  checkpoint {targs.out}; TensorBoard: tensorboard --logdir {_tensorboard_dir(args, targs.log_dir)}")
    return train(targs, progress=progress_on(args), command=command_record(args), recorded=recorded)


# flags whose value a preset also sets: (flag, field of agents.dqn.Args); the flag's own value is
# the argparse attribute of its name (--no-curriculum: args.no_curriculum), None or False when not given
_PRESET_FIELDS = (("--reward", "reward"), ("--gamma", "gamma"), ("--hidden", "hidden"), ("--eval-every", "eval_every"),
                  ("--eval-games", "eval_games"), ("--curriculum", "curriculum"), ("--no-curriculum", "curriculum"),
                  ("--margin-weight", "demo_weight"))


def _flags_over_preset(args: argparse.Namespace, targs) -> list[str]:
    """The flags given that change a value the preset chose, as "--gamma 0.9 (the preset's: 0.99)";
    nothing for the default preset, whose values are the plain defaults."""
    from agents.dqn import make_args

    if args.preset == "default":
        return []
    try:
        preset = make_args(args.algo, args.preset, arena=args.arena)
    except ValueError:  # the preset's reward is another arena's (which --reward fixed): compare the rest
        preset = make_args(args.algo, args.preset, arena=args.arena, reward=args.reward)
    out = []
    for flag, name in _PRESET_FIELDS:
        mine, theirs = getattr(targs, name), getattr(preset, name)
        if getattr(args, flag[2:].replace("-", "_")) not in (None, False) and mine != theirs:
            out.append(f"{flag if isinstance(mine, bool) else f'{flag} {_shown(mine)}'} (the preset's: {_shown(theirs)})")
    return out


def _shown(value) -> str:
    """A setting as the banner prints it: 24,24 / on / 0.99 / table10."""
    if isinstance(value, tuple):
        return ",".join(map(str, value))
    if isinstance(value, bool):
        return "on" if value else "off"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _duration(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def took_line(seconds: float, check_seconds: float) -> str:
    """How long a run took: every trainer times its training alone (what a --minutes clock
    bounds), and the checks of the kept checkpoint after it are said apart."""
    took = _duration(seconds)
    return took + (f" (then {_duration(check_seconds)} checking the kept checkpoint)" if check_seconds >= 1 else "")


@dataclass
class TrainerResult:
    """What ``run`` prints for trainers other than the DQN family (ppo, bc, dagger, distill)."""

    out: str
    steps: int  # training samples
    seconds: float
    best_step: int
    best_results: dict
    history: list = field(default_factory=list)
    interrupted: bool = False
    spec: str = ""  # how to name the bot elsewhere
    unevaluated: bool = False  # interrupted in the final evaluation: the checkpoint is written, not measured
    summary: list = field(default_factory=list)  # lines about the training, printed after "finished:"
    replay: list = field(default_factory=list)  # lines naming the final evaluation's seeds and how to replay them
    measured_on: str = ""  # which games the printed results are, when not the evaluations' own
    check_seconds: float = 0.0  # after ``seconds`` of training: choosing and checking the exported net
    elo_plot: str = ""  # ppo: the snapshots' Elo plot, when this run rated them
    curriculum_raises: list = field(default_factory=list)  # ppo: (step, rung) where its ladder climbed


def command_record(args: argparse.Namespace) -> dict:
    """The command line's arguments as the checkpoint's ``training.command`` records them."""
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k != "func"}


def progress_on(args: argparse.Namespace) -> bool:
    """Progress bars on a terminal unless --no-progress (a log or a pipe gets the lines alone)."""
    return not args.no_progress and sys.stderr.isatty()


def ui_lists(path: Path) -> bool:
    """Whether every web UI tab lists ``path`` (it is in the models folder or ``static/bots/``)."""
    return any(path.resolve().is_relative_to(d.resolve()) for d in (models_dir(), SHIPPED_BOTS))


def where_the_ui_finds_it(out: Path, spec: str = "") -> str:
    """How to play the new bot in the web UI (``spec``: the spec it plays as, when not its path)."""
    if ui_lists(out):
        return (f"play it in the web UI: pick {out.name} in the Opponent list (an open tab lists it within seconds; "
                f"`playground` starts one)")
    return (f"play it in the web UI: `playground serve --opponent {spec or out}`, or copy it into {models_dir()} "
            "so every tab lists it")


def _bc(args: argparse.Namespace):
    from playground.train_imitation import bc

    return bc(args)


def _dagger(args: argparse.Namespace):
    from playground.train_imitation import dagger

    return dagger(args)


def _distill(args: argparse.Namespace):
    from playground.train_imitation import distill

    return distill(args)


def ppo_args(args: argparse.Namespace):
    """The ``SelfPlayArgs`` for ``train ARENA ppo``: the preset's (for sumo, "default" is the
    shipped bot's recipe) with the command-line flags on top."""
    from agents.selfplay import PPO_PRESETS, recipe_args
    from agents.selfplay_rewards import DENSE_ARENA

    if args.preset not in PPO_PRESETS:
        raise CliError(f"unknown --preset {args.preset!r} for ppo; choose one of: {', '.join(PPO_PRESETS)}")
    if args.demos and len(args.demos) != 1:
        raise CliError("--demos for ppo takes one demonstrator policy spec (a warm start), e.g. heuristic:5")
    if args.demos:
        try:  # now, not after the banner and the environment set-up
            make_policy(args.demos[0], args.arena)
        except (PolicySpecError, ValueError) as exc:
            raise CliError(f"--demos for ppo is the warm start's demonstrator, a policy spec such as heuristic:5 "
                           f"(recorded datasets are for bc / dagger / distill): {exc}") from None
    if args.lstm and args.demos:
        raise CliError("--demos (a warm start of the MLP actor) is not available with --lstm")
    if args.workers is not None and args.workers < 0:
        raise CliError(f"--workers must be 0 (in process) or more, got {args.workers}")
    if args.finalists is not None and args.finalists < 1:
        raise CliError(f"--finalists must be at least 1, got {args.finalists}")
    targs = recipe_args(
        args.arena, args.preset, seed=args.seed, out=str(args.out),
        total_steps=args.steps if args.steps is not None else (CLOCK_ONLY_STEPS if args.minutes is not None else None),
        minutes=args.minutes,
        anchors=(args.opponent,) if args.opponent is not None else None,  # the scripted anchor mixed into the pool
        curriculum=() if args.opponent is not None else None,  # ... and no recipe ladder beside it
        warm_start=args.demos[0] if args.demos else None,
        eval_every=args.eval_every, eval_games=args.eval_games, lstm=args.lstm or None,
        workers=args.workers, finalists=args.finalists, lr_decay=args.lr_decay or None, name=args.name,
        anchor_share=_share(args.anchor_share, "--anchor-share"),
        # the dense terms are sumo's: elsewhere the sparse win/loss outcome alone
        dense=None if args.arena in DENSE_ARENA.values() else "none",
    )
    targs.log_dir = _run_log_dir(args)
    if args.lstm:
        # the recipe's warm start trains an MLP actor, and its finalists replay MLP snapshots
        # (an explicit --finalists K stays, for train_selfplay to refuse)
        targs.warm_start = ""
        if args.finalists is None:
            targs.finalists = 1
    return targs


def _ppo(args: argparse.Namespace):
    """Self-play PPO with an opponent pool of past snapshots (seed 001_), sumo's dense-to-sparse reward
    (the sparse outcome alone in the other arenas)."""
    from agents.selfplay import train_selfplay

    targs = ppo_args(args)
    print(f"self-play {'recurrent (LSTM) ' if args.lstm else ''}PPO on {args.arena} ({args.preset} preset): "
          + (f"{args.minutes:g} min" if args.minutes else f"{targs.total_steps:,} steps")
          + f", pool window {targs.window}, anchors {', '.join(targs.anchors) or 'none'} (share {targs.anchor_share:g}), "
          + (f"ladder {' > '.join(targs.curriculum)} (climbed at {targs.promote_at:.0%} wins), " if targs.curriculum else "")
          + f"warm start {targs.warm_start or ('none (it trains an MLP actor; an LSTM starts from scratch)' if args.lstm else 'none')}, "
          + ("sparse reward only (win/loss; the dense terms are sumo's)" if targs.dense == "none" else f"dense reward {targs.dense}")
          + f", seed {targs.seed}")
    written = Path(targs.out).with_suffix(".zip") if args.lstm else targs.out  # (a recurrent policy is an SB3 file)
    print(f"  checkpoint {written}{' (with its metadata beside it, .json)' if args.lstm else ''}; "
          f"TensorBoard: tensorboard --logdir {_tensorboard_dir(args, targs.log_dir)}")
    try:
        summary = train_selfplay(targs, progress=progress_on(args), log=print)  # lines even without the bar
    except ValueError as exc:
        raise CliError(str(exc)) from None
    results = summary.get("best_results") or summary.get("evaluation") or {}
    return TrainerResult(
        str(summary.get("checkpoint", args.out)), int(summary["steps"]), float(summary["seconds"]),
        int(summary.get("best_step", summary["steps"])),
        {k: (v.as_dict() if hasattr(v, "as_dict") else v) for k, v in results.items()},
        history=summary.get("history") or [],
        interrupted=bool(summary.get("interrupted")),
        spec=f"sb3:{summary['checkpoint']}" if args.lstm else "",
        # (the export's own check, not the periodic evaluations that picked it)
        measured_on=f"its own check, {2 * targs.eval_games} fresh games per opponent (seeds 20,000+)",
        check_seconds=float(summary.get("check_seconds", 0.0)),
        elo_plot=summary.get("elo_plot", ""),
        curriculum_raises=list(summary.get("promotions") or []),
    )


# ALGO -> trainer
TRAINERS = {
    "ppo": _ppo,
    "dqn": _dqn,
    "double-dqn": _dqn,
    "dueling-dqn": _dqn,
    "bc": _bc,
    "dagger": _dagger,
    "distill": _distill,
}
PRESETS = ("default", "seed-table3", "seed-table8", "seed-002")
# agents.dqn.Args.total_steps and agents.selfplay.SelfPlayArgs.total_steps, which --help cannot import (torch);
# a test checks they agree
DQN_DEFAULT_STEPS = 1_000_000
PPO_DEFAULT_STEPS = 4_000_000
DQN = ("dqn", "double-dqn", "dueling-dqn")
IMITATION = ("bc", "dagger", "distill")
DEFAULT_BOOTSTRAP = 10.0
# agents.markov.DEFAULT_LEVELS, which --help cannot import (it loads torch); a test checks they agree
DEFAULT_MARKOV_LEVELS = ((5, 3), (4, 2), (3, 2), (2, 1), (1, 1))
DEFAULT_FEATURES = 8  # agents.markov.fit_markov's features, likewise
DECISIONS_PER_SECOND = round(1 / (DECISION_INTERVAL * PHYSICS_DT))
DEFAULT_BOOTSTRAP_OPPONENT = "heuristic:3"  # the seed's bootstrap plays real games; distill's measured recipe
DEFAULT_AXIS_LEVELS = 3
DEFAULT_MAX_UNEXPRESSED = 0.05


def _run_log_dir(args: argparse.Namespace) -> str:
    """This run's TensorBoard folder: the --log-dir given, else runs/ (under the working folder, as
    TensorBoard users expect) named as the checkpoint is, so a curve and its bot are found together
    (the checkpoint's metadata keeps it too)."""
    if args.log_dir is not None:
        return str(args.log_dir)
    run = Path("runs") / (Path(args.out).stem if args.out else f"{args.arena}_{args.algo.replace('-', '_')}_seed{args.seed}")
    if run.exists():  # an earlier run to the same --out: its events kept apart from this one's
        run = run.with_name(f"{run.name}_{time.strftime('%Y%m%d-%H%M%S')}")
    return str(run)


def _tensorboard_dir(args: argparse.Namespace, log_dir: str | None) -> str:
    """The TensorBoard command's folder: the --log-dir given, else the runs folder that holds this
    run beside the earlier ones (so they can be compared), and which of them this run is."""
    if args.log_dir is not None or not log_dir:
        return str(args.log_dir or "runs")
    return f"{Path(log_dir).parent} (this run: {log_dir})"


def _print_results(results: dict[str, dict], indent: str) -> None:
    """Win rate with its Wilson interval (what the bars count), and the score (draws half) that
    ``eval`` and the tallies print, so the same games read the same in every command."""
    for opp, r in results.items():
        score = (r["wins"] + 0.5 * r["draws"]) / r["games"] if r["games"] else 0.0
        print(f"{indent}vs {opp:<12} won {100 * r['win_rate']:5.1f}%  [{100 * r['wilson_low']:.0f}-{100 * r['wilson_high']:.0f}]  "
              f"score {100 * score:5.1f}%  ({r['wins']}W {r['draws']}D {r['losses']}L of {r['games']})")


def _ignored_flags(args: argparse.Namespace) -> None:
    """Refuse flags the chosen algorithm would silently ignore. "Given" = not the parser's default."""
    groups = [  # (who uses them, what to call them, [(flag, given)])
        (("ppo",), "self-play PPO options",
         [("--workers", args.workers is not None), ("--finalists", args.finalists is not None), ("--lr-decay", args.lr_decay),
          ("--anchor-share", args.anchor_share is not None)]),
        (DQN, "DQN-family options",
         [("--curriculum", args.curriculum), ("--reward", args.reward is not None),
          ("--no-curriculum", args.no_curriculum),
          ("--curriculum-threshold", args.curriculum_threshold is not None),
          ("--curriculum-window", args.curriculum_window is not None),
          ("--curriculum-mix", args.curriculum_mix is not None),
          ("--reward-anneal", args.reward_anneal is not None)]),
        (DQN, "DQN-family options", [("--offline", args.offline)]),
        (IMITATION, "imitation options (bc, dagger, distill)",  # --demos-root: the DQN family's recorded datasets too
         [("--demos-root", args.demos_root is not None and args.algo not in DQN),
          ("--action-table", args.action_table != DEFAULT_ACTION_TABLE),
          ("--axis-levels", args.axis_levels != DEFAULT_AXIS_LEVELS),
          ("--max-unexpressed", args.max_unexpressed != DEFAULT_MAX_UNEXPRESSED),
          ("--history", args.history != DEFAULT_HISTORY), ("--heads", args.heads != DEFAULT_HEADS)]),
        (("bc", "dagger"), "options of bc and dagger (takeover rounds)",
         [("--correction-weight", args.correction_weight is not None), ("--keep-bot-rows", args.keep_bot_rows)]),
        (("bc", "dagger"), "options of bc and dagger", [("--batch-size", args.batch_size is not None)]),
        (("bc",), "options of bc", [("--continuous", args.continuous)]),
        (IMITATION, "imitation options (bc, dagger, distill)", [("--epochs", args.epochs is not None)]),
        (DQN, "DQN-family options", [("--gamma", args.gamma is not None), ("--margin-weight", args.margin_weight is not None)]),
        (DQN + IMITATION, "options of the DQN family and imitation (bc, dagger, distill)",
         [("--hidden", args.hidden is not None)]),
        (("distill",), "options of distill", [("--bootstrap", args.bootstrap != DEFAULT_BOOTSTRAP),
                                          ("--levels", args.levels is not None), ("--features", args.features is not None)]),
        # imitation trains on its data to the end and evaluates once: no budget, schedule or TensorBoard
        (DQN + ("ppo",), "options of the DQN family and ppo",
         [("--steps", args.steps is not None), ("--minutes", args.minutes is not None),
          ("--eval-every", args.eval_every is not None), ("--log-dir", args.log_dir is not None),
          ("--preset", args.preset != "default")]),
        (DQN + ("ppo", "dagger", "distill"), "options of the DQN family, ppo, dagger --expert and distill",
         [("--opponent", args.opponent is not None)]),
    ]
    for users, what, flags in groups:
        given = [f for f, on in flags if on]
        if given and args.algo not in users:
            raise CliError(f"{', '.join(given)}: {what}, not for {args.algo}")
    if args.continuous and args.heads == "split":  # (bc's control heads ride on the single MLP's trunk)
        raise CliError("--continuous fits its control heads on the single MLP: leave out --heads split, or "
                       "--continuous for 000_'s split heads over the table rows")
    if args.algo == "dagger" and args.opponent is not None and args.expert is None:  # only --expert rounds play one
        raise CliError("--opponent is who the clone plays in --expert rounds: give dagger --expert SPEC, or leave --opponent out")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train a bot (DQN family, self-play PPO, BC, distilled Markov ensemble) and evaluate it",
        description=(
            "Train a learning bot on one seat of ARENA. The DQN family and ppo train for a budget "
            "(--steps or --minutes): every --eval-every steps they play seeded, side-swapped games "
            "against random, heuristic:1 and heuristic:5 (the seed-table presets: random and heuristic:1, "
            "10 games each, as the paper), keep the best checkpoint (by win rate) at "
            "--out, log to TensorBoard under runs/ and draw a PNG learning curve beside the "
            "checkpoint. bc, dagger and distill learn from recorded demonstrations (--demos) to the "
            "end of their data and are evaluated once, against the same three. Ctrl-C (or SIGTERM) "
            "stops cleanly: the DQN family and ppo keep their best checkpoint so far; bc, dagger and distill "
            "train in one pass and keep nothing of it (distill keeps its Markov ensemble, saved once fit)."
        ),
    )
    p.add_argument("arena", metavar="ARENA", help=f"arena to train on: {', '.join(ARENAS)}")
    p.add_argument("algo", metavar="ALGO", help=f"algorithm: {', '.join(TRAINERS)}")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=None,
                        help="wall-clock budget in minutes for the training itself; the final evaluation of the kept "
                             "checkpoint plays after it (a few seconds to a minute, by --eval-games). The schedules "
                             "(epsilon, the dense-to-sparse annealing) then follow the clock, so a rerun with the same "
                             "--seed differs; --steps repeats a run exactly on one machine")
    budget.add_argument("--steps", type=int, default=None,
                        help=f"budget in decisions (env steps); default: {DQN_DEFAULT_STEPS:,} for the DQN family "
                             "whatever the preset (seed-table3 / seed-table8 print the paper's budget beside it: give "
                             f"that here to run it), {PPO_DEFAULT_STEPS:,} for ppo")
    p.add_argument("--opponent", default=None, help="DQN family: train against this policy spec only (default, with "
                   "--no-curriculum: heuristic:5); with --curriculum, the ladder's last level; "
                   "ppo: the scripted anchor mixed into the pool of past snapshots (--anchor-share of the swaps); "
                   "dagger --expert: the labelled games' opponent (default: heuristic:3); distill: the bootstrap's "
                   f"(default: {DEFAULT_BOOTSTRAP_OPPONENT})")
    p.add_argument("--curriculum", action="store_true", help="raise the opponent random > heuristic:1..5 as win rates pass the threshold (DQN family; on in its default preset)")
    p.add_argument("--no-curriculum", action="store_true",
                   help="DQN family: no ladder, every game against --opponent (default: heuristic:5; the default "
                        "preset climbs the ladder)")
    p.add_argument("--curriculum-threshold", type=float, default=None, metavar="RATE",
                   help="DQN curriculum: the win rate (0..1, over the window's games at the current level) that moves "
                        "the opponent up a level (default: 0.7)")
    p.add_argument("--curriculum-window", type=argtypes.positive_int, default=None, metavar="GAMES",
                   help="DQN curriculum: games the threshold is judged over (default: 100)")
    p.add_argument("--curriculum-mix", type=float, default=None, metavar="SHARE",
                   help="DQN curriculum: share of games replayed against easier levels already passed (0..1, default: 0.2)")
    p.add_argument("--reward", default=None, help="DQN family: reward set, NAME or NAME:term=w,... ("
                   + "; ".join(f"{a}: {', '.join(reward_names(a))}" for a in ARENAS)
                   + "; left out: 'default', which for soccer is the result and the goals alone, sec4.1 is seed 002's shaping; "
                   "`playground arenas ARENA` lists each set's terms); ppo on sumo uses its recipe's dense term, "
                   "annealed to the sparse outcome")
    p.add_argument("--gamma", type=argtypes.discount, default=None,
                   help="DQN family: discount factor (default: the preset's, 0.99; seed 002 used 0.7)")
    p.add_argument("--hidden", type=argtypes.layer_widths, default=None, metavar="W,W,...",
                   help="hidden layer widths of the net, e.g. 32,8 (seed 002's BC net; default: the preset's or 128,128; "
                        "distill: one wide layer, 256)")
    p.add_argument("--reward-anneal", type=int, default=None, metavar="STEPS", help="DQN family: fade the dense reward terms to zero over STEPS (seed 001 Eq. 1); outcome terms stay")
    p.add_argument("--preset", default="default", help=f"hyperparameter preset: {', '.join(PRESETS)} (DQN family); ppo: default (for sumo the shipped "
                        "bot's recipe: warm start from heuristic:5, 16 envs, anchor share 0.8, dense term sumo_pin) or "
                        "seed-001 (the seed's plain self-play: every swap picks a past snapshot, no warm start, "
                        "the snapshots' Elo plotted)")
    p.add_argument("--seed", type=argtypes.seed, default=1, help="seed (default: 1)")
    p.add_argument("--out", type=Path, default=None, help=f"checkpoint path ending in {SUFFIX} (default: "
                   f"ARENA_ALGO_DATE-TIME_seedS{SUFFIX} in the models folder, {models_dir()}, whose bots the web UI lists as "
                   "opponents; a run started in the same second takes -2, -3, ...)")
    p.add_argument("--force", action="store_true", help="overwrite an existing checkpoint at --out")
    p.add_argument("--demos", nargs="+", default=None, metavar="DEMOS",
                   help="DQN family: start from demonstrations (DQfD-style) of one demonstrator that plays, 'strafe' "
                        "(tank's scripted table pilot) or a policy spec, or of recorded datasets (anything else: ids, "
                        "folders; several allowed), each round replayed from its replay log to score --reward at every "
                        "decision (decisions farther than 0.05 from every action-table row start no transition); "
                        "ppo: the warm start's demonstrator, one policy spec (default: the recipe's, sumo heuristic:5); "
                        "bc / dagger / distill: the recorded datasets to learn from (ids from `playground demos list`, "
                        "dataset folders, or FILE.npz as `playground demos export` writes it)")
    p.add_argument("--margin-weight", type=argtypes.weight, default=None, metavar="W",
                   help="DQN family with --demos: weight of the large-margin loss that ranks each demonstrated action "
                        "first (DQfD; default: the preset's, 1; seed-002: 0, a plain Q fit to the recordings as 002_ had)")
    p.add_argument("--demos-root", default=None, help="folder of the datasets (default: the user data folder)")
    p.add_argument("--offline", action="store_true",
                   help="DQN family with recorded --demos: train on their transitions alone, --steps gradient steps "
                        "and no game played but the evaluations (seed 002_ section 4); without it the recordings "
                        "pretrain the net, which then plays online with them kept in every minibatch")
    p.add_argument("--bootstrap", type=float, default=DEFAULT_BOOTSTRAP, help=f"distill: decisions the Markov ensemble + rules play against the opponent, per demonstrated decision; "
                        f"0 for none (seed 000's bootstrap; default: {DEFAULT_BOOTSTRAP:g})")
    p.add_argument("--levels", type=argtypes.markov_levels, default=None, metavar="B:H,...",
                   help="distill: the Markov ensemble's levels, fine to coarse (neither number growing from one level "
                        "to the next), each BITS:HISTORY: bits per feature, and the last HISTORY decisions of action "
                        f"history ({DECISIONS_PER_SECOND} decisions a second; up to 60, 2 s). Seed 000_ keeps its "
                        "history under a second of play (N < 60 of its per-frame records), which is under "
                        f"{DECISIONS_PER_SECOND} decisions here, as is the net's --history (at most {MAX_HISTORY}). "
                        f"Default: {','.join(f'{b}:{h}' for b, h in DEFAULT_MARKOV_LEVELS)}")
    p.add_argument("--features", type=argtypes.feature_choice, default=None, metavar="N|NAME,...",
                   help="distill: the ensemble's context features: names from `playground arenas ARENA`, or a count "
                        "up to the arena's number of features, the N that tell most about the next action beyond "
                        f"the previous one (default: {DEFAULT_FEATURES}). That automatic choice is this tool's addition, "
                        "not 000_'s, which quantises the engineered state it designed")
    imit = p.add_argument_group("imitation (bc, dagger, distill)")
    imit.add_argument("--action-table", choices=TABLE_SOURCES, default=DEFAULT_ACTION_TABLE,
                      help="the discrete actions: 'extracted' = the control combinations that occur in the recordings "
                           f"(seed 000_), 'fixed' = the arena's table (default: {DEFAULT_ACTION_TABLE})")
    imit.add_argument("--axis-levels", type=int, default=DEFAULT_AXIS_LEVELS, help="levels each axis is quantised to for the action table, odd (default: 3: -1, 0, 1; 5 adds -0.5, 0.5)")
    imit.add_argument("--max-unexpressed", type=float, default=DEFAULT_MAX_UNEXPRESSED, metavar="SHARE",
                      help="with --action-table fixed: refuse recordings whose share of combinations the table cannot "
                           "express exceeds SHARE; dagger --expert: the same for each round's expert labels against "
                           "the clone's table (default: 0.05; up to SHARE snap to the nearest row, 1 snaps them all)")
    imit.add_argument("--history", type=int, default=DEFAULT_HISTORY, metavar="N",
                      help=f"the net also reads the last N actions (0..{MAX_HISTORY} decisions, under a second at "
                           f"{DECISIONS_PER_SECOND} a second, as seed 000_'s history; default: {DEFAULT_HISTORY})")
    imit.add_argument("--heads", choices=("single", "split"), default=DEFAULT_HEADS,
                      help="'split': axes from a wide single hidden layer, buttons from a small MLP (seed 000_); "
                           f"'single': one MLP over the table rows (default: {DEFAULT_HEADS}, which departs from 000_: "
                           "here split heads and a history gained no style; for 000_'s net give --heads split --history 29)")
    imit.add_argument("--epochs", type=argtypes.positive_int, default=None, metavar="N",
                      help="passes over the data (default: bc 30, dagger 30, or 20 per round with --expert, distill 15)")
    imit.add_argument("--batch-size", type=argtypes.positive_int, default=None, metavar="N",
                      help="bc / dagger: samples per gradient step (default: 256; seed 002 used 100)")
    imit.add_argument("--correction-weight", type=float, default=None, metavar="W",
                      help="weight of takeover corrections (rows where you took over from 'bot drives me'); default: bc 1, dagger 3")
    imit.add_argument("--continuous", action="store_true",
                      help="bc: also fit heads over the raw controls, tanh axes by mean squared error and sigmoid "
                           "buttons by binary cross-entropy (seed 002_ section 3.2's loss); the bot then plays "
                           "those, so a proportional turn is imitated as recorded, not snapped to a table row")
    imit.add_argument("--keep-bot-rows", action="store_true",
                      help="count the bot's own decisions in 'bot drives me' rounds as labels (default: history context only)")
    imit.add_argument("--expert", default=None, help="dagger: also run --rounds rounds where the clone plays and this policy spec labels")
    imit.add_argument("--rounds", type=int, default=None, help=f"dagger --expert: rounds (default: {DEFAULT_ROUNDS})")
    p.add_argument("--name", default=None, help="friendly name stored in the checkpoint (shown in menus)")
    p.add_argument("--eval-every", type=int, default=None, help="steps between evaluations (default: the preset's)")
    p.add_argument("--eval-games", type=int, default=None, help="games per reference opponent per periodic evaluation, rounded up to pairs (sides swapped; "
                        "default: the preset's; 40, 60 for the sumo ppo recipe); ppo's final evaluation of the exported "
                        "snapshot plays twice as many, and a DQN run that evaluated more than once replays its kept "
                        "checkpoint on fresh seeds")
    ppo = p.add_argument_group("self-play PPO (ppo)")
    ppo.add_argument("--lstm", action="store_true",
                     help="RecurrentPPO (sb3-contrib) with an LSTM policy; writes OUT.zip (play it as sb3:OUT.zip) and OUT.json")
    ppo.add_argument("--workers", type=int, default=None, metavar="N",
                     help="step the envs in N worker processes (default: 0, in the trainer's process; same results "
                          "either way, see tests/agents/bench_vec_env.py for the speed on your machine)")
    ppo.add_argument("--finalists", type=int, default=None, metavar="K",
                     help="replay the top K evaluations on 200 fresh games each at the end and export the best "
                          "(default: the preset's; 4 for the sumo recipe, else 1: off)")
    ppo.add_argument("--lr-decay", action="store_true", help="decay the PPO step size linearly to 5%% over the budget")
    ppo.add_argument("--anchor-share", type=float, default=None, metavar="P",
                     help="share of the opponent swaps that pick a scripted anchor (--opponent, or the preset's) "
                          "instead of a past snapshot (default: the preset's; 0.8 for the sumo recipe, 0.5 for the other arenas' "
                          "default, 0 for seed-001)")
    p.add_argument("--log-dir", default=None, help="TensorBoard directory (default: runs/<arena>_<algo>_<seed>_<time>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (there is one only on a terminal: a log or a pipe gets the lines alone)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.algo not in TRAINERS:
        if args.algo.lower() in ("markov", "ensemble", "markov-ensemble"):  # seed 000's ensemble is distill's first half
            raise CliError(f"unknown ALGO {args.algo!r}: the Markov ensemble (seed 000) is built by "
                           f"`playground train {args.arena} distill`, which saves it beside the distilled net as "
                           f"NAME.markov.json (play it as markov:NAME.markov.json)")
        raise CliError(f"unknown ALGO {args.algo!r}; choose one of: {', '.join(TRAINERS)}{did_you_mean(args.algo, TRAINERS)}")
    if args.preset not in PRESETS and args.algo in DQN:  # ppo has its own (ppo_args); imitation none (_ignored_flags)
        raise CliError(f"unknown --preset {args.preset!r}; choose one of: {', '.join(PRESETS)}"
                       f"{did_you_mean(args.preset, PRESETS)}")
    if args.minutes is not None and not (args.minutes > 0 and math.isfinite(args.minutes)):
        raise CliError(f"--minutes must be a positive number, got {args.minutes}")
    if args.steps is not None and args.steps < 1:
        raise CliError(f"--steps must be at least 1, got {args.steps}")
    if args.reward_anneal is not None and args.reward_anneal < 1:
        raise CliError(f"--reward-anneal must be at least 1 step, got {args.reward_anneal}")
    if args.eval_every is not None and args.eval_every < 1:
        raise CliError(f"--eval-every must be at least 1, got {args.eval_every}")
    if args.eval_games is not None and args.eval_games < 2:
        raise CliError(f"--eval-games must be at least 2, got {args.eval_games}")
    cls = arena_class(args.arena)
    if args.opponent is not None:
        make_policy(args.opponent, args.arena)  # bad spec -> one-line error listing the valid ones
    if args.lstm and args.algo != "ppo":
        raise CliError(f"--lstm is a ppo option (RecurrentPPO), not one of {args.algo}")
    _ignored_flags(args)
    if args.algo in DQN:
        _check_dqn_demos(args)
    if not 0 <= args.history <= MAX_HISTORY:
        raise CliError(f"--history must be 0..{MAX_HISTORY} decisions (under a second of play), got {args.history}")
    if args.axis_levels < 3 or args.axis_levels % 2 == 0:
        raise CliError(f"--axis-levels must be odd and at least 3 (0 must be a level: an axis at rest), got {args.axis_levels}")
    if not 0 <= args.max_unexpressed <= 1:
        raise CliError(f"--max-unexpressed must be a share in 0..1, got {args.max_unexpressed}")
    if args.correction_weight is not None and not (args.correction_weight > 0 and math.isfinite(args.correction_weight)):
        raise CliError(f"--correction-weight must be a positive number, got {args.correction_weight}")
    if args.expert is not None:
        if args.algo != "dagger":
            raise CliError("--expert is for dagger (rounds where the clone plays and the expert labels)")
        make_policy(args.expert, args.arena)
    if args.rounds is not None and args.expert is None:
        raise CliError("--rounds counts the rounds an --expert labels: give dagger --expert SPEC, or leave --rounds out")
    args.rounds = DEFAULT_ROUNDS if args.rounds is None else args.rounds
    if args.rounds < 0:
        raise CliError(f"--rounds must be >= 0, got {args.rounds}")
    if not args.bootstrap >= 0 or not math.isfinite(args.bootstrap):
        raise CliError(f"--bootstrap must be a finite number >= 0, got {args.bootstrap}")
    if args.reward is not None:
        try:
            parse_reward(args.arena, args.reward)
        except RewardError as exc:
            raise CliError(str(exc)) from None
    elif args.algo in DQN and "default" not in reward_names(args.arena):
        raise CliError(f"no reward sets for {args.arena} yet")
    if args.log_dir is not None:
        writable_folder(Path(args.log_dir), "--log-dir")
        if any(Path(args.log_dir).glob("events.out.tfevents.*")):
            print(f"note: --log-dir {args.log_dir} already holds a TensorBoard run; this one's events go beside it "
                  f"and TensorBoard draws both as one run (give a new folder to keep them apart)", file=sys.stderr)
    # by default where the web UI lists opponents from, so the bot is there to play at once
    # named for the run's time: never the shipped bots' names (tank_dqn.safetensors is one), and a
    # second run does not collide with the first (runs started in one second, a loop over seeds, are
    # told apart by their seed, or failing that a number)
    default_out = args.out is None
    if default_out:  # (claimed as it is named: nothing below refuses a free name in a writable folder)
        args.out = _free_default_out(cls.name, args.algo, args.seed)
    if args.out.suffix != SUFFIX:
        raise CliError(f"--out must end in {SUFFIX} (safe checkpoint format), got {str(args.out)!r}")
    if not default_out and _shadowed_by_shipped(args.out):  # a bare NAME in a spec would never reach it
        raise CliError(f"--out {args.out}: {args.out.name} is a shipped bot's name too, and a spec of the bare name "
                       f"plays the shipped one ({SHIPPED_BOTS.name}/{args.out.name}), not this file: give it another name")
    if args.out.exists() and args.out.is_dir():
        raise CliError(f"--out {str(args.out)!r} is a directory; give a file name ending in {SUFFIX}")
    written = args.out.with_suffix(".zip") if args.lstm else args.out  # --lstm writes OUT.zip
    # distill writes its Markov ensemble beside the net: a bot of its own, as hard to make again
    for kept in (written, *([args.out.with_suffix(".markov.json")] if args.algo == "distill" else [])):
        if kept.exists() and not args.force:  # a trained bot is hours of work: never replace one silently
            raise CliError(f"{kept} exists; give --out NEWPATH, or --force to overwrite it")
    writable_folder(args.out.parent, "--out")
    # two runs given one --out would overwrite each other's checkpoint as they go: the second is refused
    if not default_out and not try_claim(args.out):
        raise CliError(f"--out {args.out} is being written by another training run ({claim_holder(args.out)}); "
                       f"give another --out, or wait for that run to finish")
    with claimed(args.out):
        return _train_and_report(args)


def _shadowed_by_shipped(out: Path) -> bool:
    """A checkpoint for the models folder named as a shipped bot is: ``tank_dqn.safetensors`` in a spec
    finds the shipped file first (``agents.specs.locate_file``), so this one would play only by its path."""
    try:
        return out.parent.resolve() == models_dir().resolve() and (SHIPPED_BOTS / out.name).is_file()
    except OSError:
        return False


def _free_default_out(arena: str, algo: str, seed: int) -> Path:
    """The default --out, in the models folder, claimed for this run: ARENA_ALGO_STAMP_seedS, with
    -2, -3, ... after it while another run holds that name or a file has it."""
    folder = models_dir()
    writable_folder(folder, "--out")
    base = f"{arena}_{algo.replace('-', '_')}_{time.strftime('%Y%m%d-%H%M%S')}_seed{seed}"
    for n in range(1, 1000):
        out = folder / f"{base}{'' if n == 1 else f'-{n}'}{SUFFIX}"
        if not out.exists() and not out.with_suffix(".zip").exists() and try_claim(out):
            return out
    raise CliError(f"no free checkpoint name {base}-N{SUFFIX} in {folder}; give --out PATH")


def _train_and_report(args: argparse.Namespace) -> int:
    result = TRAINERS[args.algo](args)

    png = Path(result.out).with_suffix(".png")
    if result.history:
        from agents.evaluation import plot_learning_curve

        plot_learning_curve(result.history, png, title=f"{args.arena} {args.algo} (seed {args.seed})",
                            marks=getattr(result, "curriculum_raises", ()),
                            x_label="gradient steps (offline: no play)" if args.offline else "training steps (decisions)")
    print()
    took = took_line(result.seconds, getattr(result, "check_seconds", 0.0))
    imitation = args.algo in IMITATION  # trained once on its data: samples, and one checkpoint, not a best of many
    unit = "training samples" if imitation else "gradient steps" if args.offline else "steps"
    level, climbed = getattr(result, "curriculum_level", ""), getattr(result, "curriculum_climbed", True)
    print(f"{'interrupted' if result.interrupted else 'finished'}: {result.steps:,} {unit} "
          f"in {took}" + ((f", curriculum reached {level}" if climbed else f", curriculum stayed at {level}") if level else ""))
    for line in getattr(result, "summary", ()):  # imitation: the net's fit, the ensemble, the bootstrap...
        print(line)
    if args.minutes is not None and args.steps is None and not imitation and not result.interrupted and result.steps:
        # a clock budget buys fewer steps on a slower or busier machine: name the budget that travels
        print(f"the {args.minutes:g}-minute clock stopped it at {result.steps:,} {unit} "
              f"({result.steps / max(result.seconds, 1e-9):,.0f} per second in all); --steps {result.steps} "
              f"instead of --minutes trains as many steps on any machine, its schedules over steps rather than the clock")
    if result.best_results:
        fresh = getattr(result, "fresh_results", {})
        print(f"checkpoint: {result.out}" if imitation else f"best checkpoint (step {result.best_step:,}): {result.out}"
              + (f", picked as the best of {len(result.history)} evaluations on their own games, which flatters it:"
                 if fresh else f"; {result.measured_on}:" if getattr(result, "measured_on", "")
                 else f", the best of {len(result.history)} evaluations on their own games, which flatters it "
                      f"(a stopped run gets no fresh check):" if result.interrupted and len(result.history) > 1 else ""))
        _print_results(result.best_results, "  ")
        if fresh:
            from agents.dqn import FRESH_SEED_BASE

            print(f"  the same checkpoint on fresh seeds ({FRESH_SEED_BASE:,}+, which picked nothing; "
                  f"in its metadata as fresh_check):")
            _print_results(fresh, "    ")
        for line in getattr(result, "replay", ()):  # the seeds, and the eval commands that play those games again
            print(line)
        if result.history:  # imitation evaluates once at the end: no curve is plotted
            print(f"learning curve: {png}")
        if getattr(result, "elo_plot", ""):
            print(f"snapshot Elo: {result.elo_plot}")
        # against the hardest opponent the run was measured on (a seed preset's are random and heuristic:1)
        hardest = list(result.best_results)[-1] if result.best_results else "heuristic:5"
        print(f"measure it: playground eval {args.arena} {getattr(result, 'spec', '') or result.out} {hardest} --games 200")
        print(where_the_ui_finds_it(Path(result.out), getattr(result, "spec", "")))
    elif getattr(result, "unevaluated", False):
        print(f"stopped before an evaluation finished: the checkpoint {result.out} holds the net as it was, not measured; "
              f"measure it: playground eval {args.arena} {getattr(result, 'spec', '') or result.out} heuristic:5 --games 200")
    else:
        print("no evaluation finished; no checkpoint written")
    return 130 if result.interrupted else 0  # a script can tell a Ctrl-C'd run (its best checkpoint is kept)
