"""ArenaScene on a real viser server: nodes, instance counts and positions read back from the
handles after real render states, zero and many bullets, layout changes, removal, and the
camera views (one test drives a headless Chromium tab to check the camera really moves)."""

from __future__ import annotations

import math
import os
import socket
import time

import numpy as np
import pytest
import viser

from envs.registry import make_arena
from playground.scene import DRAWERS, VIEWS, YOU_GAP, YOU_ROOM, ArenaScene
from playground.scene._kit import SEAT_COLORS, SRGB_TO_LINEAR, Batch, box, quat_z, shade
from playground.scene.shooter import TRACER_LINGER

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


def nodes_under(scene: viser.SceneApi, prefix: str) -> set[str]:
    return {n for n in scene._handle_from_node_name if n == prefix or n.startswith(prefix + "/")}


def play(name: str, steps: int, seed: int = 0, hold: dict[str, float] | None = None):
    """A reset arena after ``steps`` of seeded random play (buttons in ``hold`` forced)."""
    arena = make_arena(name)
    arena.reset(seed)
    rng = np.random.default_rng(seed)
    c = arena.controller
    names = list(c.axes) + list(c.buttons)
    for i in range(steps):
        if arena.done:
            break
        pair = []
        for _ in range(2):
            u = rng.uniform(c.low, c.high).astype(np.float32)
            for key, value in (hold or {}).items():
                u[names.index(key)] = value
            pair.append(u)
        arena.step(*pair)
    return arena


def positions(batch: Batch) -> np.ndarray:
    """The instances a batch shows (none when hidden), read back from the viser handle."""
    h = batch.handle
    if not h.visible:
        return np.zeros((0, 3), np.float32)
    assert h.batched_positions.shape[0] == h.batched_wxyzs.shape[0] == batch.count
    return np.asarray(h.batched_positions)


def linear(color, factor: float = 1.0) -> np.ndarray:
    return SRGB_TO_LINEAR[np.array(shade(color, factor), np.uint8)]


# ---------------------------------------------------------------------- every arena
def test_every_registered_arena_has_a_drawer():
    from envs.registry import ARENAS, arena_family

    assert {arena_family(name) for name in ARENAS} == set(DRAWERS)  # a variant is drawn as its family
    assert VIEWS == ("top", "chase")


def test_scene_builds_updates_and_removes(server, arena_name):
    prefix = f"/t_{arena_name}"
    scene = ArenaScene(server.scene, arena_name, prefix=prefix)
    built = nodes_under(server.scene, prefix)
    assert prefix in built and len(built) > 5
    for steps in (0, 1, 90):
        arena = play(arena_name, steps, seed=3)
        with server.atomic():
            scene.update(arena.render_state())
    for key, batch in scene.batches.items():
        assert batch.handle.name == f"{prefix}/{key}" and batch.handle.name in built
        h = batch.handle
        assert h.batched_positions.shape[0] == h.batched_wxyzs.shape[0]
        if batch.scaled:
            assert h.batched_scales.shape == (h.batched_positions.shape[0], 3)
        if batch.per_instance_colors:
            assert h.batched_colors.shape == (h.batched_positions.shape[0], 3)
    ex, ey = scene._drawer.extent()
    assert ex > 3 and ey > 3
    scene.remove()
    assert nodes_under(server.scene, prefix) == set()
    scene.update(arena.render_state())  # harmless after removal
    scene.remove()  # idempotent
    assert nodes_under(server.scene, prefix) == set()


def test_unknown_arena_is_refused(server):
    with pytest.raises(ValueError, match="tank"):
        ArenaScene(server.scene, "chess")


# ---------------------------------------------------------------------- tank
def test_tank_hulls_turrets_bullets_and_pips(server):
    scene = ArenaScene(server.scene, "tank", prefix="/t_tank_detail")
    b = scene.batches
    arena = play("tank", 0)
    state = arena.render_state()
    assert len(state["bullets"]) == 0
    scene.update(state)
    assert len(positions(b["bullets"])) == 0 and not b["bullets"].handle.visible  # zero bullets: hidden
    hulls = positions(b["hulls"])
    for seat, t in enumerate(state["tanks"]):
        assert hulls[seat][:2] == pytest.approx([t["x"], t["y"]], abs=1e-5)
    np.testing.assert_allclose(b["turrets"].handle.batched_wxyzs, quat_z([t["turret"] for t in state["tanks"]]),
                               atol=1e-6)
    np.testing.assert_array_equal(b["hulls"].handle.batched_colors, [linear(SEAT_COLORS[0]), linear(SEAT_COLORS[1])])
    assert len(positions(b["health_pips"])) == sum(t["health"] for t in state["tanks"])

    arena = play("tank", 120, seed=1, hold={"fire": 1.0})  # real bullets in flight
    state = arena.render_state()
    assert len(state["bullets"]) > 0
    scene.update(state)
    shown = positions(b["bullets"])
    np.testing.assert_allclose(shown[:, :2], state["bullets"][:, :2], atol=1e-5)

    many = dict(state)
    rng = np.random.default_rng(0)
    many["bullets"] = np.column_stack(
        [rng.uniform(-9, 9, (400, 2)), rng.integers(0, 2, 400)]
    ).astype(np.float32)
    scene.update(many)
    shown = positions(b["bullets"])
    assert shown.shape == (400, 3)
    np.testing.assert_allclose(shown[:, :2], many["bullets"][:, :2], atol=1e-5)
    owner1 = many["bullets"][:, 2] == 1
    np.testing.assert_array_equal(b["bullets"].handle.batched_colors[owner1][0], linear(SEAT_COLORS[1], 1.35))

    scene.update(play("tank", 0).render_state())  # back to none
    assert b["bullets"].count == 0 and not b["bullets"].handle.visible
    scene.remove()


def test_a_new_layout_rebuilds_the_static_geometry(server):
    scene = ArenaScene(server.scene, "tank", prefix="/t_tank_layout")
    state = play("tank", 0).render_state()
    scene.update(state)
    walls_before = positions(scene.batches["walls"]).copy()
    bigger = dict(state, arena_half=15.0)
    scene.update(bigger)
    walls = positions(scene.batches["walls"])
    assert np.abs(walls_before[:, :2]).max() == pytest.approx(10.0)
    assert np.abs(walls[:, :2]).max() == pytest.approx(15.0)
    assert scene._drawer.extent()[0] > 15.0
    assert len(positions(scene.batches["hulls"])) == 2  # the dynamic batches came back too
    scene.remove()
    assert nodes_under(server.scene, "/t_tank_layout") == set()


# ---------------------------------------------------------------------- sumo
def test_sumo_balls_and_ready_halos(server):
    scene = ArenaScene(server.scene, "sumo", prefix="/t_sumo_detail")
    b = scene.batches
    state = play("sumo", 30, seed=2).render_state()
    scene.update(state)
    balls = positions(b["balls"])
    for seat, ball in enumerate(state["balls"]):
        assert balls[seat] == pytest.approx([ball["x"], ball["y"], state["ball_radius"]], abs=1e-5)
    assert len(positions(b["ready_halos"])) == 2  # nobody has shoved yet
    cooling = dict(state, balls=[dict(state["balls"][0], shove_ready=0.0), state["balls"][1]])
    scene.update(cooling)
    halos = positions(b["ready_halos"])
    assert len(halos) == 1 and halos[0][:2] == pytest.approx(balls[1][:2], abs=1e-5)
    np.testing.assert_array_equal(b["ready_halos"].handle.batched_colors, [linear(SEAT_COLORS[1], 1.5)])
    scene.remove()


# ---------------------------------------------------------------------- soccer
def test_soccer_cars_ball_and_boost_flames(server):
    scene = ArenaScene(server.scene, "soccer", prefix="/t_soccer_detail")
    b = scene.batches
    assert len(positions(b["posts"])) == 4 and len(positions(b["nets"])) == 6
    state = play("soccer", 40, seed=4, hold={"boost": 0.0}).render_state()
    scene.update(state)
    assert len(positions(b["boost_flames"])) == 0
    cars = positions(b["car_bodies"])
    for seat, car in enumerate(state["cars"]):
        assert cars[seat][:2] == pytest.approx([car["x"], car["y"]], abs=1e-5)
    np.testing.assert_allclose(b["car_bodies"].handle.batched_wxyzs, quat_z([c["angle"] for c in state["cars"]]),
                               atol=1e-6)
    assert positions(b["ball"])[0][:2] == pytest.approx([state["ball"]["x"], state["ball"]["y"]], abs=1e-5)
    state = play("soccer", 10, seed=4, hold={"boost": 1.0, "throttle": 1.0}).render_state()
    boosting = [c for c in state["cars"] if c["boosting"]]
    assert boosting
    scene.update(state)
    flames = positions(b["boost_flames"])
    assert len(flames) == len(boosting)
    assert flames[0][:2] == pytest.approx([boosting[0]["x"], boosting[0]["y"]], abs=1e-5)
    scene.remove()


# ---------------------------------------------------------------------- shooter
def test_shooter_fighters_pickups_tracers_and_cover(server):
    scene = ArenaScene(server.scene, "shooter", prefix="/t_shooter_detail")
    b = scene.batches
    arena = play("shooter", 0, seed=0)
    state = arena.render_state()
    scene.update(state)
    assert len(positions(b["cover"])) == len(state["cover"])
    assert len(positions(b["tracers"])) == 0
    meds = sum(p["available"] > 0.5 and p["kind"] == "med" for p in state["pickups"])
    assert len(positions(b["med_packs"])) == len(positions(b["med_crosses"])) == meds
    fighters = positions(b["fighters"])
    for seat, f in enumerate(state["fighters"]):
        assert fighters[seat][:2] == pytest.approx([f["x"], f["y"]], abs=1e-5)

    # fire until a step has shots: tracers show, linger fading, then go
    rng = np.random.default_rng(0)
    c = arena.controller
    fire = c.buttons.index("fire") + len(c.axes)
    for _ in range(300):
        u = [rng.uniform(c.low, c.high).astype(np.float32) for _ in range(2)]
        u[0][fire] = u[1][fire] = 1.0
        u[0][len(c.axes) + c.buttons.index("sprint")] = u[1][len(c.axes) + c.buttons.index("sprint")] = 0.0
        arena.step(*u)
        state = arena.render_state()
        if state["shots"]:
            break
    assert state["shots"]
    scene.update(state)
    tracers = positions(b["tracers"])
    assert len(tracers) == len(state["shots"])
    x0, y0, x1, y1 = state["shots"][0][:4]
    assert tracers[0][:2] == pytest.approx([(x0 + x1) / 2, (y0 + y1) / 2], abs=1e-4)
    assert b["tracers"].handle.batched_scales[0][0] == pytest.approx(math.hypot(x1 - x0, y1 - y0), abs=1e-4)
    quiet = dict(state, shots=[])
    for _ in range(TRACER_LINGER - 1):
        scene.update(quiet)
        assert len(positions(b["tracers"])) == len(state["shots"])
    scene.update(quiet)
    assert len(positions(b["tracers"])) == 0

    # taken pickups are hidden
    gone = dict(quiet, pickups=[dict(p, available=0.0) for p in state["pickups"]])
    scene.update(gone)
    assert len(positions(b["med_packs"])) == len(positions(b["ammo_packs"])) == 0

    # a new match on another seeded layout moves the cover
    first = state["layout"]
    for seed in range(1, 40):
        other = play("shooter", 0, seed=seed).render_state()
        if other["layout"] != first:
            break
    assert other["layout"] != first
    scene.update(other)
    cover = positions(b["cover"])
    expected = np.array([((r[0] + r[2]) / 2, (r[1] + r[3]) / 2) for r in other["cover"]], np.float32)
    np.testing.assert_allclose(cover[:, :2], expected, atol=1e-5)
    scene.remove()


# ---------------------------------------------------------------------- batches and views
def test_batch_refuses_mismatched_arrays(server):
    batch = Batch(server.scene, "/t_batch", box(1, 1, 1), per_instance_colors=True, scaled=True)
    with pytest.raises(ValueError):
        batch.set(np.zeros((3, 3)), scales=np.ones((3, 3), np.float32))  # no colours
    with pytest.raises(ValueError):
        batch.set(np.zeros((3, 3)), np.zeros((2, 4), np.float32), np.ones((3, 3), np.float32),
                  np.zeros((3, 3), np.uint8))
    batch.set(np.zeros((3, 3)), scales=np.ones((3, 3), np.float32), colors=np.zeros((3, 3), np.uint8))
    assert batch.count == 3 and batch.handle.visible
    batch.handle.remove()


def test_view_poses(server):
    scene = ArenaScene(server.scene, "soccer", prefix="/t_views")
    fov, aspect = math.radians(75), 4 / 3
    p0, look0 = scene.top_pose(fov, aspect, seat=0)
    p1, _ = scene.top_pose(fov, aspect, seat=1)
    assert look0 == pytest.approx([0, 0, 0])
    assert p0[2] > 15 and p0[:2] == pytest.approx([0, 0], abs=0.1)
    assert p0[1] < 0 < p1[1]  # the tilt sets which way is up on screen: seat 1 sees it turned
    ex, ey = scene._drawer.extent()
    half = math.atan(max(ey, ex / aspect) / (p0[2] - scene._drawer.tallest))
    assert half < fov / 2  # the whole pitch fits
    pos, look = scene.chase_pose((2.0, 3.0), 0.0, seat=0)
    assert pos[0] < 2.0 < look[0] and pos[1] == pytest.approx(3.0) and pos[2] > 2
    # an entity without a heading (tank, sumo, shooter) is followed looking the seat's "up", the way
    # W pushes, wherever it is: on the far side, at the centre, on the left
    for where in ((0.0, 6.0), (0.0, 0.1), (-5.0, 0.0)):
        for seat, up in ((0, 1.0), (1, -1.0)):
            pos, look = scene.chase_pose(where, None, seat=seat)
            view = look[:2] - pos[:2]
            assert view[0] == pytest.approx(0.0) and np.sign(view[1]) == up, (where, seat)
    state = play("soccer", 5, seed=1).render_state()
    scene.update(state)
    car = state["cars"][1]
    pos, look = scene.chase_pose(None, None, seat=1)  # follows seat 1's car along its heading
    direction = np.array([math.cos(car["angle"]), math.sin(car["angle"])])
    assert np.dot(look[:2] - pos[:2], direction) > 0
    with pytest.raises(ValueError):
        scene.set_view(None, "side")  # type: ignore[arg-type]
    scene.remove()


def test_set_view_moves_a_real_tab_camera(server):
    if not os.path.exists(CHROMIUM):  # as every browser test: fail, never skip (tests/browser/conftest.py)
        pytest.fail(f"{CHROMIUM} is missing: install it with `apt-get install -y chromium` (as root)")
    from playwright.sync_api import sync_playwright

    connected: list[viser.ClientHandle] = []
    server.on_client_connect(lambda client: connected.append(client))
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 640, "height": 480})
            page.goto(f"http://127.0.0.1:{server.get_port()}")
            deadline = time.monotonic() + 20
            while not connected and time.monotonic() < deadline:
                time.sleep(0.05)
            assert connected, "the tab never connected"
            client = connected[0]
            scene = ArenaScene(client.scene, "tank")  # the tab's own scene
            assert "/arena" in client.scene._handle_from_node_name
            assert "/arena" not in server.scene._handle_from_node_name
            scene.update(play("tank", 10).render_state())

            def camera_settles_at(position, look) -> bool:
                # both: a loaded page can report the new position before the new look-at
                end = time.monotonic() + 10
                while time.monotonic() < end:
                    if (np.allclose(client.camera.position, position, atol=0.05)
                            and np.allclose(client.camera.look_at, look, atol=0.05)):
                        return True
                    time.sleep(0.05)
                return False

            scene.set_view(client, "top", seat=1)
            want, _ = scene.top_pose(client.camera.fov, client.camera.aspect, seat=1)
            assert camera_settles_at(want, 0.0), (client.camera.position, client.camera.look_at, want)
            scene.set_view(client, "chase", seat=0)
            want, look = scene.chase_pose(None, None, seat=0)
            assert camera_settles_at(want, look), (client.camera.position, client.camera.look_at, want, look)
            scene.remove()
        finally:
            browser.close()


def test_top_view_fits_the_arena_clear_of_the_page_overlays(server):
    """pilot.js reports where the arena may go: the top view keeps it off the HUD and pad."""
    scene = ArenaScene(server.scene, "soccer", prefix="/t_frame")
    fov, aspect = math.radians(75), 892 / 720  # a 1280x720 window beside the docked panel
    hud = [0.55, 0.01, 0.99, 0.13]
    frame = {"fit": [[0, 0.14, 1, 1], [0, 0, 0.54, 1]], "avoid": [hud]}
    p_free, _ = scene.top_pose(fov, aspect)
    for seat in (0, 1):
        pos, look = scene.top_pose(fov, aspect, seat, frame)
        h, t = pos[2], math.tan(fov / 2)
        ex, ey = scene._drawer.extent()
        # the pitch's right edge on screen (seat 1 sees the world turned) stays left of the HUD
        right = 0.5 + 0.5 * ((ex - look[0]) if seat == 0 else (ex + look[0])) / (h * t * aspect)
        assert right <= hud[0] + 1e-6
        assert pos[2] == pytest.approx(p_free[2])  # moved aside, not shrunk
        assert pos[:2] - look[:2] == pytest.approx(p_free[:2] * (1 if seat == 0 else -1), abs=1e-6)
    assert scene.top_pose(fov, aspect, 0, {"fit": [], "avoid": []})[0] == pytest.approx(p_free)
    scene.remove()


ENTITY_BATCH = {"tank": "hulls", "sumo": "balls", "soccer": "car_bodies", "shooter": "fighters"}


@pytest.mark.parametrize("arena_name", ["tank", "sumo", "soccer", "shooter"])
def test_paint_draws_the_persons_seat_green_whichever_seat_it_is(server, arena_name):
    prefix = f"/paint_{arena_name}"
    scene = ArenaScene(server.scene, arena_name, prefix=prefix)
    state = play(arena_name, 30, seed=5).render_state()
    scene.update(state)
    key = ENTITY_BATCH[arena_name]
    green, red = linear(SEAT_COLORS[0]), linear(SEAT_COLORS[1])
    np.testing.assert_array_equal(scene.batches[key].handle.batched_colors, [green, red])  # two bots: seat 0 green
    scene.paint(1)  # the person sits in seat 1 this round
    assert scene.own_seat == 1
    np.testing.assert_array_equal(scene.batches[key].handle.batched_colors, [red, green])
    assert scene.batches[key].handle.batched_positions.shape[0] == 2  # redrawn at once, not on the next tick
    if arena_name == "soccer":  # the goal seat 1 defends (+y) is the person's: green
        floors = scene.batches["goal_floors"].handle.batched_colors
        np.testing.assert_array_equal(floors, [linear(SEAT_COLORS[1], 0.6), linear(SEAT_COLORS[0], 0.6)])
    scene.update(state)
    np.testing.assert_array_equal(scene.batches[key].handle.batched_colors, [red, green])  # and it stays
    scene.paint(None)  # two bots again
    np.testing.assert_array_equal(scene.batches[key].handle.batched_colors, [green, red])
    with pytest.raises(ValueError, match="own_seat"):
        scene.paint(2)
    scene.remove()
    scene.paint(1)  # harmless after removal
    assert nodes_under(server.scene, prefix) == set()


@pytest.mark.parametrize("arena_name", ["tank", "sumo", "soccer", "shooter"])
def test_the_you_label_stands_over_the_persons_own_entity_and_hides_for_two_bots(server, arena_name):
    prefix = f"/you_{arena_name}"
    scene = ArenaScene(server.scene, arena_name, prefix=prefix)
    arena = play(arena_name, 30, seed=5)
    state = arena.render_state()
    scene.update(state)
    for seat in (0, 1):  # the seats swap between rounds: the label follows the seat it is given
        scene.mark(seat)
        x, y = scene._drawer.entity_xy(state, seat)
        right = 1.0 if seat == 0 else -1.0  # that seat's screen right: beside the entity, clear of it
        side = -right if right * x > scene._drawer.extent()[0] - YOU_ROOM else right
        gap = YOU_GAP if side == right else 2 * YOU_GAP
        assert scene.marked == pytest.approx((x + side * (scene._drawer.entity_radius(state) + gap), y), abs=0.031)
        assert f"{prefix}/you" in nodes_under(server.scene, prefix)
    assert math.dist(scene._drawer.entity_xy(state, 0), scene._drawer.entity_xy(state, 1)) > 0.5
    scene.mark(None)  # watching two bots: nobody here is "you"
    assert scene.marked is None
    scene.mark(1)
    assert scene.marked is not None
    scene.remove()
    assert nodes_under(server.scene, prefix) == set()
    scene.mark(0)  # harmless after removal


def test_the_you_label_goes_left_of_an_entity_near_the_right_edge_of_the_screen(server):
    # right of a ball at the ring's right edge, a narrow window's panel cut it to "yo"
    import copy

    scene = ArenaScene(server.scene, "sumo", prefix="/you_edge")
    state = play("sumo", 5, seed=5).render_state()
    r = scene._drawer.entity_radius(state) + YOU_GAP
    left = r + YOU_GAP  # (a second gap on the left, where the label's box lands nearer)
    edge = copy.deepcopy(state)
    edge["balls"][0]["x"], edge["balls"][0]["y"] = 4.0, 0.0  # (the ring's radius is 5 m)
    edge["balls"][1]["x"], edge["balls"][1]["y"] = -4.0, 0.0
    scene.update(edge)
    scene.mark(0)  # seat 0's screen right is +x: no room there
    assert scene.marked == pytest.approx((4.0 - left, 0.0)) and scene._you.anchor == "center-right"
    scene.mark(1)  # seat 1's screen right is -x, where its ball at -4 m has none either
    assert scene.marked == pytest.approx((-4.0 + left, 0.0)) and scene._you.anchor == "center-right"
    edge["balls"][0]["x"] = 0.0
    scene.update(edge)
    scene.mark(0)  # room again: to its right, reading away from it
    assert scene.marked == pytest.approx((r, 0.0)) and scene._you.anchor == "center-left"
    scene.remove()
