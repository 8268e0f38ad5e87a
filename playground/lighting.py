"""How a tab's arena is lit: ``full`` (viser's default) or ``simple``.

viser lights a scene with an environment map (image-based lighting) and shadowed
directional lights. A GPU draws that for free; software WebGL (SwiftShader, llvmpipe: a
machine or VM without a usable GPU) spends most of each frame on the environment map.
Here, in headless Chromium on 2 cores, one tab mid-round drew a median 15 frames a second
with full lighting and 39 with simple lighting, and a key's median latency to the tick fell
from 44 to 15 ms (``tests/browser/bench_lighting.py``, 3 interleaved rounds).

``simple`` turns the environment map and the shadows off and adds an ambient light in
their place, so the arena keeps its colours. pilot.js reports the page's WebGL renderer;
with ``auto`` (``serve --lighting``'s default) a software renderer gets simple lighting.
"""

from __future__ import annotations

LIGHTING_MODES = ("auto", "full", "simple")

# the renderer names viser's own client warns about as software rendering
_SOFTWARE_RENDERERS = ("swiftshader", "llvmpipe", "softpipe", "software")

FILL_LIGHT = "/lighting/fill"
FILL_INTENSITY = 1.2  # close to the environment map's brightness on the arenas' flat colours


def is_software_renderer(renderer: str | None) -> bool:
    """``renderer`` (WebGL's UNMASKED_RENDERER string) is a CPU rasteriser."""
    name = (renderer or "").lower()
    return any(s in name for s in _SOFTWARE_RENDERERS)


def lighting_for(mode: str, renderer: str | None) -> str | None:
    """The lighting a tab gets under ``mode``: ``"full"``, ``"simple"``, or ``None`` while
    ``auto`` still waits for the page to report its renderer."""
    if mode not in LIGHTING_MODES:
        raise ValueError(f"lighting mode must be one of {', '.join(LIGHTING_MODES)}, got {mode!r}")
    if mode != "auto":
        return mode
    if renderer is None:
        return None
    return "simple" if is_software_renderer(renderer) else "full"


def apply_lighting(scene, lighting: str) -> None:
    """Light one client's scene (``client.scene``, viser's per-tab scene API). ``full`` is
    viser's default, so it sends nothing: a page's renderer never changes, so a tab never
    goes back from simple to full."""
    if lighting == "simple":
        scene.configure_environment_map(None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_ambient(FILL_LIGHT, intensity=FILL_INTENSITY)
    elif lighting != "full":
        raise ValueError(f"lighting must be 'full' or 'simple', got {lighting!r}")
