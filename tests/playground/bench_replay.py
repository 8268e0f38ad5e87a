"""Benchmark replays: re-simulation speed beside the arena's plain step rate, same run.

    /tmp/venvtest/bin/python tests/playground/bench_replay.py [--arenas tank sumo soccer shooter] [--repeat 3] [--teacher random] [--opponent random]

Per arena, one round is recorded headless through the real recorder (``demos generate``,
random vs random by default (long rounds), DART 0.1, 60 s time limit: the longest round of two minutes of
play is used). Then, best of ``--repeat``:

- ``plain``: the peer: a fresh arena stepped with the same logged controls in a bare loop
  (``Arena.step_trusted``), nothing else;
- ``seek end``: ``Replayer.arena_at(S)``, i.e. what "play from here" at the last frame costs;
- ``frames``: ``Replayer.frames()``, the re-simulation that opening a replay in the UI does
  (a render state and HUD values per frame);
- ``check``: ``playground.replay.check`` (observation rows compared, ``demos replay --check``).
"""

from __future__ import annotations

import argparse
import tempfile
import time

from playground.demos import generate
from playground.replay import Replayer, check, open_round


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arenas", nargs="+", default=["tank", "sumo", "soccer", "shooter"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--teacher", default="random")
    ap.add_argument("--opponent", default="random")
    args = ap.parse_args()
    print(f"{'arena':<8} {'steps':>6} {'game s':>6} | {'plain steps/s':>13} | {'seek end ms':>11} {'steps/s':>9} |"
          f" {'frames ms':>9} {'steps/s':>9} | {'check ms':>8} {'steps/s':>9}")
    with tempfile.TemporaryDirectory() as root:
        for arena in args.arenas:
            g = generate(arena, args.teacher, args.opponent, 2.0, root=root, dart=0.1, time_limit=60.0, progress=False)
            rounds = [open_round(g.dataset_id, i, root) for i in range(g.rounds)]
            rnd = max(rounds, key=lambda r: r.log.steps)
            rep = Replayer(rnd.log)
            n = rep.steps
            c = rnd.log.controls

            def plain() -> None:
                a = rep.start()
                for i in range(n):
                    a.step_trusted(c[i, 0], c[i, 1])

            t_plain = _best(plain, args.repeat)
            t_seek = _best(lambda: rep.arena_at(n), args.repeat)
            t_frames = _best(rep.frames, args.repeat)
            t_check = _best(lambda: check(rnd), args.repeat)
            assert check(rnd).ok
            print(f"{arena:<8} {n:6d} {n / 60:6.1f} | {n / t_plain:13,.0f} | {1e3 * t_seek:11.1f} {n / t_seek:9,.0f} |"
                  f" {1e3 * t_frames:9.1f} {n / t_frames:9,.0f} | {1e3 * t_check:8.1f} {n / t_check:9,.0f}")


if __name__ == "__main__":
    main()
