"""``serve --lighting``: which tabs get simple lighting (playground.lighting)."""

from __future__ import annotations

import pytest

from playground.lighting import is_software_renderer, lighting_for

SWIFTSHADER = "ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero) (0x0000C0DE)), SwiftShader driver)"
LLVMPIPE = "llvmpipe (LLVM 15.0.6, 256 bits)"
NVIDIA = "ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 (0x00002503) Direct3D11 vs_5_0 ps_5_0, D3D11)"
APPLE = "Apple M2"


def test_software_renderers_are_told_from_gpus():
    assert is_software_renderer(SWIFTSHADER) and is_software_renderer(LLVMPIPE)
    assert not is_software_renderer(NVIDIA) and not is_software_renderer(APPLE)
    assert not is_software_renderer("") and not is_software_renderer(None)  # unknown: the GPU's lighting


def test_auto_waits_for_the_renderer_then_picks_by_it():
    assert lighting_for("auto", None) is None
    assert lighting_for("auto", SWIFTSHADER) == "simple"
    assert lighting_for("auto", NVIDIA) == "full"
    assert lighting_for("auto", "none") == "full"  # no WebGL at all: viser says so; nothing to save


def test_a_named_mode_ignores_the_renderer():
    assert lighting_for("full", SWIFTSHADER) == "full"
    assert lighting_for("simple", NVIDIA) == "simple"
    assert lighting_for("simple", None) == "simple"  # known before the page reports


def test_an_unknown_mode_names_the_valid_ones():
    with pytest.raises(ValueError, match="auto, full, simple"):
        lighting_for("fancy", None)


def test_serve_refuses_an_unknown_lighting_mode(capsys):
    from playground.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["serve", "--lighting", "fancy"])
    assert exc.value.code == 2
    assert "invalid choice: 'fancy'" in capsys.readouterr().err
