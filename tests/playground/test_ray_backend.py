"""``--backend ray`` (a private local Ray instance) gives results identical to ``--backend local``.

Each real run is a ``playground`` subprocess, so Ray starts and shuts down outside the
test process exactly as it does for a user; those tests are skipped when Ray is not
installed (it is optional: ``pip install -c constraints.txt -e ".[ray]"``). The bookkeeping
around Ray (order, early stop, cancel, shutdown) is also checked against a fake ``ray``
module, and the missing-Ray error with ``ray`` hidden, so those run everywhere.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import pytest

from playground import evaluate as ev
from playground.cli import main
from playground.store import Store

needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed")

TIMING = ("wall_seconds", "games_per_second", "written")  # when and how fast, not what
GAME_FIELDS = ("seed", "a_seat", "outcome", "steps", "end_cause", "a_name", "b_name")
# the reference plays in-process; Ray runs two tasks at once on a private two-CPU instance
WORKERS = {"local": ("--workers", "1"), "ray": ("--workers", "2")}


def _playground(*argv: str, cwd) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}  # never join someone's cluster
    env.update(OMP_NUM_THREADS="1", RAY_USAGE_STATS_ENABLED="0")
    proc = subprocess.run(
        [sys.executable, "-m", "playground", *argv, "--json"],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=110,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def _games(db) -> list[tuple]:
    store = Store(db)
    try:
        return [tuple(g[k] for k in GAME_FIELDS) for g in store.games()]
    finally:
        store.close()


def _without(d: dict, keys) -> dict:
    return {k: v for k, v in d.items() if k not in keys}


@needs_ray
@pytest.mark.timeout(240)  # two runs, one starting a private Ray cluster on a loaded box
def test_ray_tournament_matches_local(tmp_path):
    specs = ["random", "heuristic:1", "heuristic:5"]
    out = {}
    for backend in ("local", "ray"):
        out[backend] = _playground(
            "tournament", "tank", *specs, "--games", "4", "--seed", "3", *WORKERS[backend], "--backend", backend,
            "--bootstrap", "50", "--out", str(tmp_path / backend), "--db", str(tmp_path / f"{backend}.sqlite3"),
            cwd=tmp_path,
        )
    local, ray = out["local"], out["ray"]
    assert local["games"] == 3 * 4
    ignore = (*TIMING, "workers", "out", "db")
    assert _without(ray, ignore) == _without(local, ignore)
    # every game, in order: same seeds, seats, outcomes, lengths and end causes
    assert _games(tmp_path / "ray.sqlite3") == _games(tmp_path / "local.sqlite3")
    assert (tmp_path / "ray" / "results.json").is_file()


@needs_ray
@pytest.mark.timeout(240)  # two runs, one starting a private Ray cluster on a loaded box
def test_ray_eval_matches_local_and_stops_at_the_same_pair(tmp_path):
    out = {}
    for backend in ("local", "ray"):
        # the SPRT is decided after two chunks (32 games) while later chunks are in flight
        out[backend] = _playground(
            "eval", "tank", "heuristic:3", "heuristic:2", "--games", "400", "--sprt", "0,100", "--seed", "11",
            *WORKERS[backend], "--backend", backend, "--db", str(tmp_path / f"{backend}.sqlite3"), cwd=tmp_path,
        )
    local, ray = out["local"], out["ray"]
    assert (local["backend"], ray["backend"]) == ("local", "ray")
    assert local["stopped_early"] and local["games"] < 400 and local["sprt"]["verdict"] == "H1"
    ignore = (*TIMING, "workers", "workers_asked", "backend", "db", "match_id")
    assert _without(ray, ignore) == _without(local, ignore)
    assert _games(tmp_path / "ray.sqlite3") == _games(tmp_path / "local.sqlite3")


class FakeRay:
    """Just enough of ``ray`` for ``_run_ray``: tasks run when their result is fetched."""

    def __init__(self, initialized: bool = False, cpus: int = 2):
        self.initialized, self.cpus = initialized, cpus
        self.init_kwargs: dict | None = None
        self.submitted: list[int] = []
        self.cancelled: list[int] = []
        self.shut_down = False

    def is_initialized(self):
        return self.initialized

    def init(self, **kwargs):
        self.init_kwargs, self.initialized = kwargs, True

    def cluster_resources(self):
        return {"CPU": float(self.cpus)}

    def remote(self, **options):
        assert options == {"num_cpus": 1}
        fake = self

        class Remote:
            def __init__(self, fn):
                self.fn = fn

            def remote(self, chunk):
                fake.submitted.append(chunk.index)
                return (self.fn, chunk)

        return Remote

    def get(self, ref):
        fn, chunk = ref
        return fn(chunk)

    def cancel(self, ref):
        self.cancelled.append(ref[1].index)

    def shutdown(self):
        self.shut_down, self.initialized = True, False


def test_ray_path_reduces_in_order_stops_early_and_shuts_down_what_it_started(monkeypatch):
    fake = FakeRay()
    monkeypatch.setattr(ev, "_import_ray", lambda: fake)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    sprt = ev.SprtSpec(0, 100)
    ray_run = ev.evaluate("tank", "heuristic:5", "random", pairs=200, seed=4, workers=2, backend="ray", sprt=sprt)
    local_run = ev.evaluate("tank", "heuristic:5", "random", pairs=200, seed=4, workers=1, sprt=sprt)
    assert ray_run.stopped_early and ray_run.results == local_run.results and ray_run.summary == local_run.summary
    stop = len(ray_run.results) // (2 * ev.CHUNK_PAIRS)  # chunks consumed
    assert fake.submitted == list(range(stop + ev._window(2) - 1))  # never more than the window ahead
    assert fake.cancelled == list(range(stop, stop + ev._window(2) - 1))
    kw = fake.init_kwargs
    assert kw["address"] == "local" and kw["num_cpus"] == 2 and kw["_node_ip_address"] == "127.0.0.1"
    assert kw["include_dashboard"] is False and kw["log_to_driver"] is False
    assert fake.shut_down


def test_ray_path_leaves_a_running_ray_running(monkeypatch):
    fake = FakeRay(initialized=True, cpus=8)
    monkeypatch.setattr(ev, "_import_ray", lambda: fake)
    t = ev.run_tournament("tank", ["random", "heuristic:5"], pairs=3, seed=1, workers=1, backend="ray")
    assert t.results == ev.run_tournament("tank", ["random", "heuristic:5"], pairs=3, seed=1).results
    assert fake.init_kwargs is None and not fake.shut_down and fake.cancelled == []


def test_missing_ray_is_a_one_line_error_with_the_install_command(monkeypatch, capsys):
    pytest.importorskip("tqdm")
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    assert main(["eval", "tank", "heuristic:5", "random", "--backend", "ray", "--no-db"]) == 2
    err = capsys.readouterr().err
    assert 'pip install -c constraints.txt -e ".[ray]"' in err and err.count("\n") == 1
    assert main(["tournament", "tank", "random", "heuristic:5", "--backend", "ray", "--no-db", "--json"]) == 2
    assert 'pip install -c constraints.txt -e ".[ray]"' in capsys.readouterr().err
