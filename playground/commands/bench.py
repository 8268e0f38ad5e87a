"""``playground bench``: headless physics steps per second per arena, beside reference loops."""

from __future__ import annotations

import argparse
import importlib.util
import json

from envs.registry import ARENAS
from playground import argtypes


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="measure headless physics steps/s per arena beside reference loops",
        description=(
            "Measure physics steps per second for each arena on one core (one 1/60 s step "
            "plus both seats' observations), beside a raw pymunk two-body loop and "
            "Gymnasium's LunarLander-v3 measured in the same run. Reports medians of "
            "interleaved repeats and each arena's ratio to the raw pymunk loop."
        ),
    )
    p.add_argument("--arena", action="append", help=f"arena to measure: {', '.join(ARENAS)} (repeatable; default: all)")
    p.add_argument("--seconds", type=argtypes.seconds, default=1.0, help="seconds per sample (default: 1)")
    p.add_argument("--repeats", type=argtypes.positive_int, default=3, help="interleaved repeats; the median is reported (default: 3)")
    p.add_argument("--json", action="store_true", help='print {"arenas": {...}, "reference": {...}} as JSON')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from playground.bench import run_bench

    names = args.arena or [n for n, t in ARENAS.items() if importlib.util.find_spec(t.split(":")[0])]
    result = run_bench(names, args.seconds, args.repeats)
    if args.json:
        print(json.dumps(result))
        return 0
    raw = result["reference"]["raw_pymunk_two_body"]
    print(f"physics steps/s, one core, median of {args.repeats} x {args.seconds:g} s (both observations every step)")
    for name, sps in result["arenas"].items():
        print(f"  {name:<22}{sps:>10,.0f}   {sps / raw:5.2f}x raw pymunk")
    print("reference")
    for name, sps in result["reference"].items():
        print(f"  {name:<22}{sps:>10,.0f}   {sps / raw:5.2f}x raw pymunk")
    if "LunarLander-v3" not in result["reference"]:
        print("  (LunarLander-v3 skipped: install box2d, e.g. the [dev] extra)")
    return 0
