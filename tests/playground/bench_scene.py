"""Per-tick server CPU of drawing each arena: ``ArenaScene.update`` inside ``server.atomic()``.

Run: ``python tests/playground/bench_scene.py [--ticks 600] [--hz 60] [--no-browser]``

One viser server on 127.0.0.1, one headless Chromium tab connected to it (when
``/usr/bin/chromium`` and Playwright are there), and per arena an ``ArenaScene`` in
that tab's own scene fed with real render states recorded beforehand from seeded
random play (so physics is not in the numbers), paced at ``--hz`` like a match.
``tank+200`` adds 200 bullets to every tank state.

Two numbers per arena:

- ``update``: CPU time of the calling thread for one ``with server.atomic():
  scene.update(state)``, median and p95 over the ticks;
- ``process``: CPU time of the whole server process per tick over the paced run
  (adds viser's event-loop thread: serialising and sending the messages, reading
  the tab's camera reports), minus the same measured over an idle paced run.

The bar is 2 ms of server CPU per tick per tab for tank.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import viser  # noqa: E402

from envs.registry import make_arena  # noqa: E402
from playground.scene import ArenaScene  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VARIANTS = ("tank", "tank+200", "sumo", "soccer", "shooter")


def recorded_states(variant: str, ticks: int, seed: int = 0) -> list[dict]:
    """``ticks`` render states of seeded random play (a new match whenever one ends)."""
    name, _, extra = variant.partition("+")
    arena = make_arena(name)
    arena.reset(seed)
    rng = np.random.default_rng(seed)
    c = arena.controller
    states, pair = [], None
    for i in range(ticks):
        if arena.done:
            seed += 1
            arena.reset(seed)
        if i % 20 == 0:
            pair = [rng.uniform(c.low, c.high).astype(np.float32) for _ in range(2)]
        arena.step(*pair)
        state = arena.render_state()
        if extra:
            n = int(extra)
            b = np.column_stack([rng.uniform(-9, 9, (n, 2)), rng.integers(0, 2, n)]).astype(np.float32)
            state["bullets"] = np.concatenate([state["bullets"], b])
        states.append(state)
    return states


def paced(ticks: int, hz: float, body) -> float:
    """Run ``body(i)`` ``ticks`` times at ``hz``; return process CPU seconds per tick."""
    period = 1.0 / hz
    cpu0 = time.process_time()
    next_t = time.perf_counter()
    for i in range(ticks):
        body(i)
        next_t += period
        delay = next_t - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    return (time.process_time() - cpu0) / ticks


def connect_tab(server: viser.ViserServer):
    """A headless Chromium tab on the server: (playwright, browser, client) or None."""
    if not os.path.exists(CHROMIUM):
        print(f"# {CHROMIUM} missing: no tab connected (apt-get install -y chromium)")
        return None
    from playwright.sync_api import sync_playwright

    got = threading.Event()
    clients: list[viser.ClientHandle] = []

    @server.on_client_connect
    def _(client: viser.ClientHandle) -> None:
        clients.append(client)
        got.set()

    pw = sync_playwright().start()
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
    page = browser.new_page(viewport={"width": 800, "height": 600})
    page.goto(f"http://127.0.0.1:{server.get_port()}")
    if not got.wait(30):
        raise SystemExit("the Chromium tab never connected")
    return pw, browser, clients[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=600)
    ap.add_argument("--hz", type=float, default=60.0)
    ap.add_argument("--no-browser", action="store_true", help="draw into server.scene with no tab")
    ap.add_argument("--only", nargs="*", choices=VARIANTS, default=list(VARIANTS))
    args = ap.parse_args()

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    tab = None if args.no_browser else connect_tab(server)
    scene_api = server.scene if tab is None else tab[2].scene
    where = "server.scene, no tab" if tab is None else "client.scene of 1 headless Chromium tab"
    print(f"# {args.ticks} ticks at {args.hz:g} Hz per arena, drawing into {where}")
    time.sleep(1.0)
    idle = paced(args.ticks, args.hz, lambda i: None)
    print(f"# idle server process CPU: {idle * 1e3:.3f} ms per tick (subtracted below)")
    print(f"{'arena':10s} {'update median':>14s} {'update p95':>11s} {'process/tick':>13s}  peak instances")
    try:
        for variant in args.only:
            states = recorded_states(variant, args.ticks)
            scene = ArenaScene(scene_api, variant.partition("+")[0], prefix=f"/bench_{variant.replace('+', '_')}")
            if tab is not None:
                scene.set_view(tab[2], "top")
            samples: list[float] = []
            peak = [0]

            def tick(i: int) -> None:
                t0 = time.thread_time()
                with server.atomic():
                    scene.update(states[i])
                samples.append(time.thread_time() - t0)
                peak[0] = max(peak[0], sum(b.count for b in scene.batches.values()))

            per_tick = paced(args.ticks, args.hz, tick) - idle
            q = statistics.quantiles(samples, n=20)
            print(f"{variant:10s} {statistics.median(samples) * 1e3:11.3f} ms {q[18] * 1e3:8.3f} ms "
                  f"{per_tick * 1e3:10.3f} ms  {peak[0]}")
            scene.remove()
    finally:
        if tab is not None:
            tab[1].close()
            tab[0].stop()
        server.stop()


if __name__ == "__main__":
    main()
