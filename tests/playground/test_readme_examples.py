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
