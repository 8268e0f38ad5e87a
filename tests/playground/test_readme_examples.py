"""The README's Python examples run as written (from another folder than the checkout)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readmes_python_blocks_run(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    assert blocks, "the README has no python example left to check"
    monkeypatch.chdir(tmp_path)  # a shipped bot's static/bots/NAME finds it from anywhere
    for block in blocks:
        scope: dict = {}
        exec(compile(block, str(README), "exec"), scope)  # noqa: S102 - our own documentation
        if "controls" in scope:
            assert len(scope["controls"]) == 4 and scope["a_game"].steps > 0


def test_the_sb3_training_example_saves_a_file_the_playground_plays(tmp_path, monkeypatch, capsys):
    import importlib.util

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    path = README.parent / "docs" / "examples" / "train_sb3.py"
    spec = importlib.util.spec_from_file_location("train_sb3", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    result = example.main(["--steps", "64", "--pairs", "1"])  # (its defaults: sumo against random)
    assert result["out"] == tmp_path / "data" / "arena-playground" / "models" / "sumo_sb3_ppo.zip"
    assert result["out"].is_file() and result["games"] == 2
    said = capsys.readouterr().out
    assert f"against random: {result['wins']} wins" in said and "playground serve --arena sumo" in said
    from agents.specs import make_policy

    assert make_policy("sb3:sumo_sb3_ppo.zip", "sumo").spec.endswith("sumo_sb3_ppo.zip")  # by name, as the doc says
