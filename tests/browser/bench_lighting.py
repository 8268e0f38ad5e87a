"""Benchmark (not a test): full against simple lighting in software WebGL (``serve --lighting``).

Run: ``python tests/browser/bench_lighting.py [--rounds 3] [--seconds 8] [--presses 30]``

For each round and each mode, a fresh ``playground serve --lighting MODE`` and one tab of
Debian Chromium mid-round against heuristic:3, then:

- frames drawn per second (``requestAnimationFrame`` over 2 s; viser draws on demand, and
  during play the server changes the scene every tick, so this is what the renderer keeps up with);
- CPU cores used by Chromium's GPU process (where software WebGL rasterises) and by all of
  Chromium together;
- input latency while playing (key event to the tick that applied it), median and p95: a
  frame in software WebGL blocks the page's main thread, so long frames delay keys.

Prints each mode's medians over the rounds and simple's ratio to full.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_latency import CLK, descendants, measure_latency  # noqa: E402
from pgb import CHROMIUM, CHROMIUM_ARGS, ServerProc, open_tab, wait_for  # noqa: E402

FPS_JS = """new Promise(done => {
  let frames = 0; const t0 = performance.now();
  function frame() { frames++; if (performance.now() - t0 < 2000) requestAnimationFrame(frame);
                     else done(frames * 1000 / (performance.now() - t0)); }
  requestAnimationFrame(frame);
})"""


def chromium_cpu() -> dict[str, float]:
    """CPU seconds so far of this process's Chromium: its GPU process, and all of it."""
    gpu = total = 0.0
    for pid in descendants(os.getpid()):
        try:
            with open(f"/proc/{pid}/cmdline") as f:
                args = f.read()
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if "chrom" not in args:
            continue
        secs = (int(fields[11]) + int(fields[12])) / CLK
        total += secs
        if re.search(r"--type=gpu-process", args):
            gpu += secs
    return {"gpu": gpu, "total": total}


def one(browser, mode: str, seconds: float, presses: int) -> dict:
    db = Path(tempfile.mkdtemp()) / "bench.sqlite3"
    server = ServerProc(db, "--opponent", "heuristic:3", "--round-seconds", "600", "--countdown", "0",
                        "--lighting", mode)
    try:
        page, cid = open_tab(browser, server)
        got = wait_for(lambda: server.tab(cid)["lighting"], 10, "the tab's lighting")
        if got != mode:
            raise AssertionError(f"--lighting {mode} gave {got}")
        time.sleep(2.0)
        before, t0 = chromium_cpu(), time.monotonic()
        time.sleep(seconds)
        after, t1 = chromium_cpu(), time.monotonic()
        fps = page.evaluate(FPS_JS)
        latency = measure_latency(server, page, cid, presses)
        page.close()
    finally:
        server.stop()
    return {
        "fps": fps,
        "gpu_cores": (after["gpu"] - before["gpu"]) / (t1 - t0),
        "chromium_cores": (after["total"] - before["total"]) / (t1 - t0),
        "latency_median_ms": latency["median_ms"],
        "latency_p95_ms": latency["p95_ms"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3, help="measurements per mode, interleaved (default: 3)")
    ap.add_argument("--seconds", type=float, default=8.0, help="seconds of the CPU window (default: 8)")
    ap.add_argument("--presses", type=int, default=30, help="key presses for the latency sample (default: 30)")
    args = ap.parse_args()
    if not os.path.exists(CHROMIUM):
        print(f"{CHROMIUM} is missing: apt-get install -y chromium", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    pw = sync_playwright().start()
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
    runs: dict[str, list[dict]] = {"full": [], "simple": []}
    try:
        for r in range(args.rounds):
            for mode in runs:
                runs[mode].append(one(browser, mode, args.seconds, args.presses))
                print(f"round {r + 1} {mode}: " + ", ".join(f"{k}={v:.2f}" for k, v in runs[mode][-1].items()), flush=True)
    finally:
        browser.close()
        pw.stop()
    med = {mode: {k: statistics.median(run[k] for run in rs) for k in rs[0]} for mode, rs in runs.items()}
    print(f"\nmedians over {args.rounds} rounds (load average {os.getloadavg()[0]:.2f} at the end):")
    print(f"{'':22}{'full':>10}{'simple':>10}{'simple/full':>13}")
    for k in med["full"]:
        f, s = med["full"][k], med["simple"][k]
        print(f"{k:22}{f:10.2f}{s:10.2f}{(s / f if f else float('nan')):13.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
