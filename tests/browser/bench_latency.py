"""Benchmark (not a test): input latency, tick jitter and server CPU of the playground.

Run: ``python tests/browser/bench_latency.py [--presses 120] [--seconds 10] [--json]``

Starts ``playground serve --test-hooks`` on a free loopback port, opens Debian Chromium
through Playwright, and reports:

- input latency: from the browser's key event (``performance.timeOrigin + event.timeStamp``,
  the same wall clock as the server's ``time.time()``) to the physics tick that applied it,
  median and p95, split into page queueing (event -> pilot.js listener), websocket hop and
  wait for the tick. On an idle page (one tab, match paused so the scene is still; the
  bar: p95 <= 20 ms) and while playing (the page redraws every tick in software WebGL,
  whose frames block the page's main thread here, so page queueing dominates);
- tick-interval jitter (std, p99) and the share of late ticks (> 1.5 x 16.7 ms) with 1
  and with 4 tabs connected (bar: <= 1 % late with 4 tabs);
- server CPU per tick per tab: the loop thread's own CPU, and the whole server process's
  CPU (viser's serialisation and websocket threads included) divided by ticks x tabs
  (bar: <= 2 ms for tank);
- for comparison, four bare 60 Hz session loops (no viser) in the benchmark's own process
  while the four tabs keep rendering: how late the machine's scheduler alone makes a tick.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pgb import CHROMIUM, CHROMIUM_ARGS, ServerProc, open_tab, wait_for  # noqa: E402

CLK = os.sysconf("SC_CLK_TCK")


def proc_cpu(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK


def collect(server: ServerProc, cids: list[int], seconds: float) -> dict:
    for c in cids:
        server.command(client=c, op="reset_stats")
    cpu0, t0 = proc_cpu(server.proc.pid), time.monotonic()
    ticks0 = {c: server.tab(c)["session"]["ticks"] for c in cids}
    time.sleep(seconds)
    cpu1, t1 = proc_cpu(server.proc.pid), time.monotonic()
    tabs = [server.tab(c) for c in cids]
    ticks = sum(t["session"]["ticks"] - ticks0[c] for t, c in zip(tabs, cids))
    runners = [t["runner"] for t in tabs]
    late = float(np.average([r["late_share"] for r in runners], weights=[r["ticks"] for r in runners]))
    return {
        "tabs": len(cids),
        "seconds": round(t1 - t0, 2),
        "ticks_per_s_per_tab": round(ticks / (t1 - t0) / len(cids), 1),
        "interval_mean_ms": round(float(np.mean([r["interval_mean_ms"] for r in runners])), 2),
        "interval_std_ms": round(float(np.mean([r["interval_std_ms"] for r in runners])), 2),
        "interval_p99_ms": round(float(np.max([r["interval_p99_ms"] for r in runners])), 2),
        "late_share": round(late, 4),
        "work_p99_ms": round(float(np.max([r["work_p99_ms"] for r in runners])), 2),
        "wake_late_p99_ms": round(float(np.max([r["wake_late_p99_ms"] for r in runners])), 2),
        "loop_cpu_ms_per_tick": round(float(np.mean([r["cpu_mean_ms"] for r in runners])), 3),
        "process_cpu_ms_per_tick_per_tab": round(1000 * (cpu1 - cpu0) / max(ticks, 1), 3),
    }


def descendants(root: int) -> list[int]:
    """PIDs of every process under ``root`` (here: Playwright's driver and its Chromium)."""
    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    parent[int(entry)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
    out, frontier = [], [root]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out.extend(kids)
        frontier.extend(kids)
    return out


def loop_only(tabs: int, seconds: float) -> dict:
    """The same 60 Hz session loops in this process with no viser and no browser: how much of
    the lateness is the machine's scheduling rather than the playground or the browsers."""
    from envs.tank import TankArena
    from playground.pilot import KeyMap, PilotInput
    from playground.session import Session
    from playground.session_runner import SessionRunner

    sys.setswitchinterval(0.001)
    runners = []
    for _ in range(tabs):
        s = Session("tank", opponent="heuristic:3", pilot=PilotInput(KeyMap("tank", TankArena.controller)),
                    round_seconds=600, countdown=0)
        runners.append(SessionRunner(s))
    for r in runners:
        r.start()
    time.sleep(seconds)
    for r in runners:
        r.stop()
    stats = [r.stats() for r in runners]
    return {
        "tabs": tabs,
        "late_share": round(float(np.mean([st["late_share"] for st in stats])), 4),
        "interval_std_ms": round(float(np.mean([st["interval_std_ms"] for st in stats])), 2),
        "interval_p99_ms": round(float(np.max([st["interval_p99_ms"] for st in stats])), 2),
    }


def measure_latency(server: ServerProc, page, cid: int, presses: int) -> dict:
    server.command(client=cid, op="reset_stats")
    page.bring_to_front()
    for _ in range(presses):
        page.keyboard.down("d")
        time.sleep(random.uniform(0.03, 0.07))
        page.keyboard.up("d")
        time.sleep(random.uniform(0.03, 0.07))
    wait_for(lambda: len(server.tab(cid)["pilot"]["latency_ms"]) >= 2 * presses - 2, 5, "latency samples")
    pilot = server.tab(cid)["pilot"]
    lat = np.array(pilot["latency_ms"], float)
    out = {
        "samples": int(lat.size),
        "median_ms": round(float(np.median(lat)), 2),
        "p95_ms": round(float(np.percentile(lat, 95)), 2),
        "max_ms": round(float(lat.max()), 2),
    }
    for part, values in pilot["latency_split_ms"].items():  # page queueing, websocket hop, tick wait
        v = np.array(values, float)
        out[f"{part}_median_ms"] = round(float(np.median(v)), 2)
        out[f"{part}_p95_ms"] = round(float(np.percentile(v, 95)), 2)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--presses", type=int, default=120, help="key presses for the latency sample")
    ap.add_argument("--seconds", type=float, default=10.0, help="seconds per tick-jitter window")
    ap.add_argument("--nice-browser", type=int, default=0,
                    help="renice the benchmark's own Chromium by N (e.g. 10) to emulate browsers on other machines")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if not os.path.exists(CHROMIUM):
        print(f"{CHROMIUM} is missing: apt-get install -y chromium", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    db = Path(tempfile.mkdtemp()) / "bench.sqlite3"
    server = ServerProc(db, "--opponent", "heuristic:3", "--round-seconds", "600", "--countdown", "0")
    pw = sync_playwright().start()
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
    out = {}

    def renice_browser() -> None:
        if args.nice_browser:
            for pid in descendants(os.getpid()):
                if pid != server.proc.pid:
                    try:
                        os.setpriority(os.PRIO_PROCESS, pid, min(19, os.getpriority(os.PRIO_PROCESS, pid) + args.nice_browser))
                    except OSError:
                        pass

    try:
        page, cid = open_tab(browser, server)
        time.sleep(2.0)
        # idle page: the match paused, so the scene is still and the page renders only its heartbeat
        server.command(client=cid, op="pause", on="1")
        time.sleep(1.0)
        out["latency_idle_page"] = measure_latency(server, page, cid, args.presses)
        server.command(client=cid, op="pause", on="0")
        time.sleep(1.0)
        # during play the page redraws every server tick with software WebGL (3-20 fps here)
        out["latency_playing"] = measure_latency(server, page, cid, max(20, args.presses // 3))
        out["ticks_1_tab"] = collect(server, [cid], args.seconds)
        # the extra tabs are small: they render with software WebGL on the 2 cores the server uses
        pages = [(page, cid)] + [open_tab(browser, server, timeout=90, size=(320, 240)) for _ in range(3)]
        renice_browser()
        time.sleep(2.0)
        out["ticks_4_tabs"] = collect(server, [c for _, c in pages], args.seconds)
        # the same loops without viser, in this process, while the 4 tabs keep rendering
        out["loop_only_4_beside_browsers"] = loop_only(4, args.seconds)
    finally:
        browser.close()
        pw.stop()
        server.stop()
    out["machine"] = {"cpus": os.cpu_count(), "load_avg_1m_at_end": round(os.getloadavg()[0], 2),
                      "browser_nice": args.nice_browser}
    out["bars"] = {
        "latency_p95_idle_le_20ms": out["latency_idle_page"]["p95_ms"] <= 20.0,
        "late_share_4_tabs_le_1pct": out["ticks_4_tabs"]["late_share"] <= 0.01,
        "process_cpu_per_tick_per_tab_le_2ms": out["ticks_4_tabs"]["process_cpu_ms_per_tick_per_tab"] <= 2.0,
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k}: " + ", ".join(f"{kk}={vv}" for kk, vv in v.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
