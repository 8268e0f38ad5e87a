"""Car soccer (seed 002_…): a top-down 1v1 of rocket-boosted cars and a bouncy ball.

Description
    Two cars on a walled pitch, long axis Y, with a goal mouth in the middle of each
    end line. Seat 0 defends the goal at -Y and attacks +Y; seat 1 the reverse. A
    goal is scored when the ball fully crosses the goal line between the posts; the
    score goes up, then a kickoff puts the ball back on the centre spot and both cars
    on their kickoff spots (seeded jitter). The pitch corners are cut at 45 degrees
    so the ball cannot be pinned in a corner.

Physics
    Cars are pymunk dynamic boxes driven like cars: throttle accelerates along the
    heading (braking is stronger than accelerating), tyres kill most sideways
    velocity each step, the turn rate scales with speed (no turning on the spot, and
    steering reverses when reversing), and forward speed is capped, higher while
    boosting. Boost is a finite tank (0..1) that drains while the button is held and
    refills slowly while it is up. The ball is a light, elastic circle with mild rolling
    damping; it bounces off walls, posts and cars.

Controller (seed §2.1.2)
    axes ``throttle`` (-1 full reverse/brake .. 1 full throttle) and ``steer``
    (-1 hard left .. 1 hard right); button ``boost``. Controls are car-relative, so
    they mean the same thing for both seats.

Action table (seed §4.2)
    throttle in {-1, 0, 1} x steer in {-1, 0, 1} x boost in {0, 1}: 18 rows named
    ``<rev|coast|fwd>_<left|straight|right>[_boost]``.

Observation (seed §2.1.1, on a flat pitch)
    ``FEATURES`` below: ball position and velocity; own car position, velocity,
    heading (cos/sin), spin and boost; the same for the rival; then the derived
    features a policy needs: the ball in the own car's frame, the bearing and
    distance to it, the rival's distance to it, the ball's distance to both goals,
    the shot alignment (car, ball and rival goal in a line), the bearing of the
    rival goal, whether the car is goal-side of the ball, time left and the goal
    difference. Egocentric: seat 1 sees the pitch rotated by 180 degrees, so every
    seat attacks +Y. Observations describe the state at the end of the last step.

Rewards
    The faces pay the sparse outcome (+1 win, -1 loss). The seed's artificial
    rewards (§4.1: NearBall, NearGoal, HasBoost, BehindBall; Forwards, Straight,
    SaveBoost) read straight off the features (``ball_distance``, ``ball_y``,
    ``self_boost``, ``behind_ball``) and the controls: ``seed_reward_terms`` and
    ``seed_shaped_reward`` compute them for shaping wrappers.

Episode end
    At the time limit (default 60 s) the side with more goals wins (``goals``);
    equal goals are a draw (``timeout``). There is no sudden death here: that is the
    ``soccer-sudden-death`` variant below.

Variant ``soccer-sudden-death`` (seed §2.1.4)
    ``SoccerSuddenDeathArena``: goals level at the time limit send the match into
    overtime, where the next goal wins (``sudden_death``). Overtime lasts at most as long
    again as the regular time; still level then, it is a draw (``overtime_draw``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk

from envs.arena import PHYSICS_DT, Arena
from envs.controls import ActionTable, Controller
from envs.features import Feature, FeatureSpec, flag, signed, squash, unit

# ---------------------------------------------------------------------- pitch
PITCH_HALF_WIDTH = 11.0  # m, the pitch is 22 m wide (x)
PITCH_HALF_LENGTH = 17.0  # m, and 34 m long (y), goal line to goal line
CORNER_CUT = 3.0  # m, each corner is cut off by a 45-degree wall this far along both sides
GOAL_HALF_WIDTH = 3.5  # m, the goal mouth is 7 m between the posts
GOAL_DEPTH = 2.5  # m, the net behind the goal line
WALL_RADIUS = 0.1  # m, thickness of the wall segments
WALL_ELASTICITY = 0.9

# ---------------------------------------------------------------------- ball
BALL_RADIUS = 0.9  # m
BALL_MASS = 1.0  # kg (game units: only the car/ball mass ratio matters)
BALL_ELASTICITY = 0.9
BALL_DAMPING = 0.4  # 1/s, exponential rolling damping of the ball's velocity
BALL_MAX_SPEED = 25.0  # m/s

# ---------------------------------------------------------------------- cars
CAR_LENGTH = 2.0  # m, along the heading
CAR_WIDTH = 1.2  # m
CAR_MASS = 4.0  # kg
CAR_ELASTICITY = 0.5
MAX_SPEED = 10.0  # m/s forward at full throttle
REVERSE_SPEED = 5.0  # m/s backwards at full reverse
BOOST_SPEED = 15.0  # m/s forward while boosting
THROTTLE_ACCEL = 14.0  # m/s^2 at full throttle
BRAKE_ACCEL = 25.0  # m/s^2 when the throttle opposes the motion
COAST_DECEL = 4.0  # m/s^2 rolling resistance with no throttle
BOOST_ACCEL = 16.0  # m/s^2 extra forward while boosting
OVERSPEED_DECEL = 6.0  # m/s^2 bleed-off above the current cap (after a boost or a hit)
TYRE_GRIP = 12.0  # 1/s, exponential decay of sideways velocity
TURN_RATE = 3.0  # rad/s at full steer once at speed
TURN_FULL_SPEED = 4.0  # m/s; below this the turn rate scales down linearly with speed
BOOST_DRAIN = 0.5  # tank per second while boosting: a full tank lasts 2 s
BOOST_REGEN = 0.08  # tank per second while the button is up: empty to full in 12.5 s
BOOST_START = 0.5  # tank at the start of the match (goals do not refill it)
KICKOFF_Y = 10.0  # m from the centre spot to each car's kickoff spot
KICKOFF_JITTER_X = 2.0  # m, uniform jitter of the kickoff spots across the pitch
KICKOFF_JITTER_ANGLE = 0.2  # rad, uniform jitter of the kickoff heading

# ---------------------------------------------------------------------- observation scales
PITCH_DIAGONAL = 2.0 * math.hypot(PITCH_HALF_WIDTH, PITCH_HALF_LENGTH)
SPIN_SCALE = 2.0 * TURN_RATE  # rad/s mapped to 1 (collisions can spin a car past its turn rate)
_GRIP_KEEP = math.exp(-TYRE_GRIP * PHYSICS_DT)
_BALL_KEEP = math.exp(-BALL_DAMPING * PHYSICS_DT)
_TWO_PI = 2.0 * math.pi
_GOAL_LINE = PITCH_HALF_LENGTH + BALL_RADIUS  # ball centre beyond this (in y) = fully over the line
_GOAL_POSTS = GOAL_HALF_WIDTH + WALL_RADIUS  # and within this (in x) = inside the net
_SIDE_LINE = PITCH_HALF_WIDTH + WALL_RADIUS + BALL_RADIUS  # ball centre beyond this = out of the pitch

CONTROLLER = Controller(axes=("throttle", "steer"), buttons=("boost",))


def _action_rows() -> list[tuple[str, dict[str, float]]]:
    rows = []
    for throttle, t_name in ((-1.0, "rev"), (0.0, "coast"), (1.0, "fwd")):
        for steer, s_name in ((-1.0, "left"), (0.0, "straight"), (1.0, "right")):
            for boost in (0.0, 1.0):
                name = f"{t_name}_{s_name}" + ("_boost" if boost else "")
                rows.append((name, {"throttle": throttle, "steer": steer, "boost": boost}))
    return rows


ACTIONS = ActionTable(CONTROLLER, _action_rows())
FEATURES = FeatureSpec(
    [
        Feature("ball_x", "signed", "ball x / pitch half width"),
        Feature("ball_y", "signed", "ball y / pitch half length (+ = towards the rival goal)"),
        Feature("ball_vx", "signed", "ball velocity / ball top speed"),
        Feature("ball_vy", "signed", "ball velocity / ball top speed"),
        Feature("self_x", "signed", "own x / pitch half width"),
        Feature("self_y", "signed", "own y / pitch half length"),
        Feature("self_vx", "signed", "own velocity / boost top speed"),
        Feature("self_vy", "signed", "own velocity / boost top speed"),
        Feature("self_cos", "signed", "own heading direction"),
        Feature("self_sin", "signed", "own heading direction"),
        Feature("self_spin", "signed", "own angular velocity / twice the turn rate (+ = ccw)"),
        Feature("self_boost", "unit", "own boost tank"),
        Feature("rival_x", "signed", "rival x / pitch half width"),
        Feature("rival_y", "signed", "rival y / pitch half length"),
        Feature("rival_vx", "signed", "rival velocity / boost top speed"),
        Feature("rival_vy", "signed", "rival velocity / boost top speed"),
        Feature("rival_cos", "signed", "rival heading direction"),
        Feature("rival_sin", "signed", "rival heading direction"),
        Feature("rival_spin", "signed", "rival angular velocity / twice the turn rate"),
        Feature("rival_boost", "unit", "rival boost tank"),
        Feature("ball_forward", "signed", "ball minus own car along the heading / pitch diagonal"),
        Feature("ball_right", "signed", "ball minus own car to the right of the heading / pitch diagonal"),
        Feature("ball_bearing", "signed", "angle from own heading to the ball / pi (+ = ball is to the left)"),
        Feature("ball_distance", "unit", "own car to ball / pitch diagonal"),
        Feature("rival_ball_distance", "unit", "rival car to ball / pitch diagonal"),
        Feature("ball_own_goal_distance", "unit", "ball to the centre of the own goal / pitch diagonal"),
        Feature("ball_rival_goal_distance", "unit", "ball to the centre of the rival goal / pitch diagonal"),
        Feature("shot_alignment", "signed", "angle from car->ball to ball->rival goal / pi (0 = lined up)"),
        Feature("goal_bearing", "signed", "angle from own heading to the rival goal centre / pi (+ = left)"),
        Feature("behind_ball", "flag", "own car is nearer the own goal line than the ball (goal-side)"),
        Feature("time_left", "unit", "time left / time limit"),
        Feature("score_diff", "squash", "own goals minus rival goals, squashed (2 goals -> 0.5)"),
    ]
)


class Car:
    """One seat's car: its pymunk body, boost tank and goals."""

    __slots__ = ("body", "boost", "boosting", "goals")

    def __init__(self, body: pymunk.Body):
        self.body = body
        self.boost = BOOST_START
        self.boosting = False
        self.goals = 0


def _wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi] (car headings are unbounded: pymunk keeps adding turns)."""
    return math.remainder(a, _TWO_PI)


def pitch_outline() -> list[tuple[float, float]]:
    """The closed wall polyline of the pitch, goal nets included, counter-clockwise."""
    w, h, c, g, d = PITCH_HALF_WIDTH, PITCH_HALF_LENGTH, CORNER_CUT, GOAL_HALF_WIDTH, GOAL_DEPTH
    return [
        (g, -h), (w - c, -h), (w, -h + c), (w, h - c), (w - c, h), (g, h),  # right half
        (g, h + d), (-g, h + d), (-g, h),  # seat 1's goal (seat 0 attacks it)
        (-w + c, h), (-w, h - c), (-w, -h + c), (-w + c, -h), (-g, -h),  # left half
        (-g, -h - d), (g, -h - d),  # seat 0's goal
    ]


PITCH_OUTLINE = np.array(pitch_outline(), np.float32)
PITCH_OUTLINE.setflags(write=False)

# seed §4.1: artificial rewards, (term, weight); state terms sum with weight 0.1, action terms 0.2
SEED_STATE_REWARDS = (("near_ball", 3.0), ("near_goal", 0.3), ("has_boost", 0.1), ("behind_ball", 0.2))
SEED_ACTION_REWARDS = (("forwards", 0.6), ("straight", 0.6), ("save_boost", 0.1))
SEED_STATE_WEIGHT, SEED_ACTION_WEIGHT = 0.1, 0.2


def seed_reward_terms(obs: np.ndarray, controls: np.ndarray) -> dict[str, float]:
    """The seed's §4.1 shaping terms for one seat's observation and controls, each in [-1, 1].

    NearBall is 1 at the ball and 0 a pitch diagonal away; NearGoal is the ball's
    position up the pitch (+1 at the rival goal, -1 at the own goal); HasBoost the
    tank; BehindBall the goal-side flag; Forwards, Straight and SaveBoost read the
    throttle, steer and boost controls.
    """
    i = FEATURES.index
    throttle, steer, boost = float(controls[0]), float(controls[1]), float(controls[2])
    return {
        "near_ball": 1.0 - float(obs[i["ball_distance"]]),
        "near_goal": float(obs[i["ball_y"]]),
        "has_boost": float(obs[i["self_boost"]]),
        "behind_ball": float(obs[i["behind_ball"]]),
        "forwards": 0.5 * (throttle + 1.0),
        "straight": 1.0 - abs(steer),
        "save_boost": 0.0 if boost > 0.5 else 1.0,
    }


def seed_shaped_reward(obs: np.ndarray, controls: np.ndarray) -> float:
    """The seed's §4.1 global artificial reward: 0.1 x weighted state terms + 0.2 x action terms."""
    t = seed_reward_terms(obs, controls)
    state = sum(w * t[k] for k, w in SEED_STATE_REWARDS)
    action = sum(w * t[k] for k, w in SEED_ACTION_REWARDS)
    return SEED_STATE_WEIGHT * state + SEED_ACTION_WEIGHT * action


class SoccerArena(Arena):
    name = "soccer"
    score_name = "goals"
    objective = "score in the top goal, defend the bottom one"
    version = 1
    controller = CONTROLLER
    actions = ACTIONS
    features = FEATURES
    DEFAULT_TIME_LIMIT = 60.0
    end_causes = {"goals": "time ran out: more goals wins", "timeout": "time ran out, goals level: a draw"}
    control_docs = {
        "throttle": "+1 drives forward, -1 brakes, then reverses",
        "steer": "+1 turns right (clockwise), -1 left; turning needs speed",
        "boost": "burns the boost tank for extra speed",
    }

    def _build(self) -> None:
        space = pymunk.Space()
        space.iterations = 5
        outline = pitch_outline()
        for a, b in zip(outline, outline[1:] + outline[:1]):
            seg = pymunk.Segment(space.static_body, a, b, WALL_RADIUS)
            seg.elasticity = WALL_ELASTICITY
            seg.friction = 0.0
            space.add(seg)
        ball = pymunk.Body(BALL_MASS, pymunk.moment_for_circle(BALL_MASS, 0.0, BALL_RADIUS))
        shape = pymunk.Circle(ball, BALL_RADIUS)
        shape.elasticity = BALL_ELASTICITY
        shape.friction = 0.0
        space.add(ball, shape)
        self.ball = ball
        self.cars: list[Car] = []
        for _ in range(2):
            body = pymunk.Body(CAR_MASS, pymunk.moment_for_box(CAR_MASS, (CAR_LENGTH, CAR_WIDTH)))
            hull = pymunk.Poly.create_box(body, (CAR_LENGTH, CAR_WIDTH), 0.05)
            hull.elasticity = CAR_ELASTICITY
            hull.friction = 0.0
            space.add(body, hull)
            self.cars.append(Car(body))
        self.space = space
        self._snap_at = -1
        self._kickoff()

    def _kickoff(self) -> None:
        """Ball on the centre spot, at rest; each car on its kickoff spot facing up the pitch."""
        rng = self.np_random
        self.ball.position = (0.0, 0.0)
        self.ball.velocity = (0.0, 0.0)
        self.ball.angular_velocity = 0.0
        for seat, car in enumerate(self.cars):
            x = float(rng.uniform(-KICKOFF_JITTER_X, KICKOFF_JITTER_X))
            heading = math.pi / 2 + float(rng.uniform(-KICKOFF_JITTER_ANGLE, KICKOFF_JITTER_ANGLE))
            wx, wy = self.to_world(seat, x, -KICKOFF_Y)
            car.body.position = (wx, wy)
            car.body.angle = self.angle_to_seat(seat, heading)
            car.body.velocity = (0.0, 0.0)
            car.body.angular_velocity = 0.0
            car.boosting = False
        self._snap_at = -1

    # ------------------------------------------------------------------ physics
    def _step(self, c0: np.ndarray, c1: np.ndarray) -> None:
        self._drive(self.cars[0], float(c0[0]), float(c0[1]), float(c0[2]) > 0.5)
        self._drive(self.cars[1], float(c1[0]), float(c1[1]), float(c1[2]) > 0.5)
        self.space.step(PHYSICS_DT)
        ball = self.ball
        vx, vy = ball.velocity
        speed2 = vx * vx + vy * vy
        keep = _BALL_KEEP
        if speed2 > BALL_MAX_SPEED * BALL_MAX_SPEED:
            keep *= BALL_MAX_SPEED / math.sqrt(speed2)
        ball.velocity = (vx * keep, vy * keep)
        x, y = ball.position
        if y > _GOAL_LINE or y < -_GOAL_LINE:
            if -_GOAL_POSTS < x < _GOAL_POSTS:
                self._goal(0 if y > 0.0 else 1)
            else:  # squeezed through a wall: never seen, but never leave the ball lost
                self._kickoff()
                self.emit("kickoff", -1, "ball left the pitch")
        elif x > _SIDE_LINE or x < -_SIDE_LINE:
            self._kickoff()
            self.emit("kickoff", -1, "ball left the pitch")

    def _drive(self, car: Car, throttle: float, steer: float, boost: bool) -> None:
        """Car dynamics in the car's frame: accelerate, grip, steer; then hand back to pymunk."""
        body = car.body
        a = body.angle
        fx, fy = math.cos(a), math.sin(a)  # forward
        rx, ry = fy, -fx  # right
        vx, vy = body.velocity
        v0 = vf = vx * fx + vy * fy
        vr = (vx * rx + vy * ry) * _GRIP_KEEP
        dt = PHYSICS_DT
        car.boosting = boost and car.boost > 0.0
        cap = MAX_SPEED
        if car.boosting:
            car.boost = max(0.0, car.boost - BOOST_DRAIN * dt)
            vf += BOOST_ACCEL * dt
            cap = BOOST_SPEED
        elif not boost:  # the tank refills only while the button is up
            car.boost = min(1.0, car.boost + BOOST_REGEN * dt)
        if throttle * vf < 0.0:  # braking against the motion
            vf += throttle * BRAKE_ACCEL * dt
        elif throttle != 0.0:
            vf += throttle * THROTTLE_ACCEL * dt
        elif not car.boosting:  # coasting to a stop
            vf = max(0.0, vf - COAST_DECEL * dt) if vf > 0.0 else min(0.0, vf + COAST_DECEL * dt)
        # at the cap, speed holds; above it (after a boost or a hit) it bleeds off
        if vf > cap:
            vf = max(cap, min(vf, v0 - OVERSPEED_DECEL * dt))
        elif vf < -REVERSE_SPEED:
            vf = min(-REVERSE_SPEED, max(vf, v0 + OVERSPEED_DECEL * dt))
        grip = abs(vf) / TURN_FULL_SPEED
        yaw = -steer * TURN_RATE * (grip if grip < 1.0 else 1.0)
        body.velocity = (fx * vf + rx * vr, fy * vf + ry * vr)
        body.angular_velocity = yaw if vf >= 0.0 else -yaw

    def _goal(self, scorer: int) -> None:
        self.cars[scorer].goals += 1
        self.emit("goal", scorer)
        self._kickoff()
        self.emit("kickoff", -1)

    def _time_up(self) -> None:
        self.emit("timeout", -1)
        g0, g1 = self.cars[0].goals, self.cars[1].goals
        if g0 == g1:
            self.finish(None, "timeout")
        else:
            self.finish(0 if g0 > g1 else 1, "goals")

    # ------------------------------------------------------------------ scenario setup (tests, demos)
    def place_ball(self, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> None:
        """Put the ball at a world position with a world velocity."""
        self.ball.position = (x, y)
        self.ball.velocity = (vx, vy)
        self._snap_at = -1

    def place_car(self, seat: int, x: float, y: float, angle: float, vx: float = 0.0, vy: float = 0.0) -> None:
        """Put a car at a world position and heading (radians) with a world velocity."""
        body = self.cars[seat].body
        body.position = (x, y)
        body.angle = angle
        body.velocity = (vx, vy)
        body.angular_velocity = 0.0
        self._snap_at = -1

    # ------------------------------------------------------------------ observation
    def _snapshot(self) -> None:
        """Read the pymunk state once per step for both seats' observations."""
        b = self.ball
        c0, c1 = self.cars[0].body, self.cars[1].body
        (bx, by), (bvx, bvy) = b.position, b.velocity
        (x0, y0), (vx0, vy0) = c0.position, c0.velocity
        (x1, y1), (vx1, vy1) = c1.position, c1.velocity
        self._snap = (
            (bx, by, bvx, bvy),
            (x0, y0, vx0, vy0, c0.angle, c0.angular_velocity),
            (x1, y1, vx1, vy1, c1.angle, c1.angular_velocity),
        )
        self._snap_at = self.step_count

    def observe(self, seat: int) -> np.ndarray:
        if self._snap_at != self.step_count:
            self._snapshot()
        ball, s0, s1 = self._snap
        me, rival = (s0, s1) if seat == 0 else (s1, s0)
        bx, by, bvx, bvy = ball
        sx, sy, svx, svy, sa, sw = me
        rx, ry, rvx, rvy, ra, rw = rival
        if seat == 1:  # the pitch rotated by 180 degrees: negate vectors, turn headings
            bx, by, bvx, bvy = -bx, -by, -bvx, -bvy
            sx, sy, svx, svy, sa = -sx, -sy, -svx, -svy, sa + math.pi
            rx, ry, rvx, rvy, ra = -rx, -ry, -rvx, -rvy, ra + math.pi
        hw, hl, diag = PITCH_HALF_WIDTH, PITCH_HALF_LENGTH, PITCH_DIAGONAL
        scos, ssin = math.cos(sa), math.sin(sa)
        dx, dy = bx - sx, by - sy
        dist = math.hypot(dx, dy)
        to_ball = math.atan2(dy, dx)
        # shot direction: from the ball to the rival goal centre at (0, +hl)
        shot = math.atan2(hl - by, -bx)
        me_car, rival_car = self.cars[seat], self.cars[1 - seat]
        goal_diff = me_car.goals - rival_car.goals
        out = [
            signed(bx, hw), signed(by, hl), signed(bvx, BALL_MAX_SPEED), signed(bvy, BALL_MAX_SPEED),
            signed(sx, hw), signed(sy, hl), signed(svx, BOOST_SPEED), signed(svy, BOOST_SPEED),
            scos, ssin, signed(sw, SPIN_SCALE), me_car.boost,
            signed(rx, hw), signed(ry, hl), signed(rvx, BOOST_SPEED), signed(rvy, BOOST_SPEED),
            math.cos(ra), math.sin(ra), signed(rw, SPIN_SCALE), rival_car.boost,
            signed(dx * scos + dy * ssin, diag), signed(dx * ssin - dy * scos, diag),
            signed(_wrap(to_ball - sa), math.pi), unit(dist, 0.0, diag),
            unit(math.hypot(bx - rx, by - ry), 0.0, diag),
            unit(math.hypot(bx, by + hl), 0.0, diag), unit(math.hypot(bx, by - hl), 0.0, diag),
            signed(_wrap(shot - to_ball), math.pi),
            signed(_wrap(math.atan2(hl - sy, -sx) - sa), math.pi),
            flag(sy < by),
            unit(self.time_left, 0.0, self.time_limit),
            squash(goal_diff, 2.0),
        ]
        return np.array(out, dtype=np.float32)

    # ------------------------------------------------------------------ HUD and drawing
    def score(self) -> tuple[float, float]:
        return float(self.cars[0].goals), float(self.cars[1].goals)

    def seat_status(self, seat: int) -> dict[str, float]:
        car = self.cars[seat]
        return {"boost": float(car.boost), "goals": float(car.goals)}

    def render_state(self) -> dict[str, Any]:
        b = self.ball
        return {
            "pitch_half_width": PITCH_HALF_WIDTH,
            "pitch_half_length": PITCH_HALF_LENGTH,
            "corner_cut": CORNER_CUT,
            "goal_half_width": GOAL_HALF_WIDTH,
            "goal_depth": GOAL_DEPTH,
            "outline": PITCH_OUTLINE,  # (16, 2) wall polyline, closed, counter-clockwise
            "ball": {
                "x": float(b.position.x),
                "y": float(b.position.y),
                "vx": float(b.velocity.x),
                "vy": float(b.velocity.y),
                "radius": BALL_RADIUS,
            },
            "car_length": CAR_LENGTH,
            "car_width": CAR_WIDTH,
            "cars": [
                {
                    "x": float(c.body.position.x),
                    "y": float(c.body.position.y),
                    "angle": _wrap(c.body.angle),
                    "boost": float(c.boost),
                    "boosting": bool(c.boosting),
                    "goals": float(c.goals),
                }
                for c in self.cars
            ],
            "goals": [float(c.goals) for c in self.cars],
        }


class SoccerSuddenDeathArena(SoccerArena):
    """Car soccer with sudden death (seed 002_… §2.1.4): level at full time, the next goal wins.

    Goals level when the clock runs out: play goes on without a kickoff into overtime and the
    next goal wins the match (``sudden_death``). Overtime is capped at ``overtime_share`` of
    the time limit, so a match always ends: no goal by then is a draw (``overtime_draw``).
    A lead at full time wins as in soccer (``goals``).

    Clock: ``time_left`` (and the ``time_left`` feature) reads regular time, so it stays 0
    through overtime: the observation is soccer's, feature for feature, and a policy sees
    overtime as "no time left, goals level" (``score_diff`` 0). ``overtime_left`` gives the
    seconds left before the cap, for the HUD and the pictures.
    """

    name = "soccer-sudden-death"
    objective = SoccerArena.objective + "; level at full time, next goal wins"
    family = "soccer"
    version = 1
    end_causes = {
        "goals": "time ran out: more goals wins",
        "sudden_death": "goals level at full time, then the next goal won, in overtime",
        "overtime_draw": "goals level at full time and no goal in overtime: a draw",
    }
    overtime_share = 1.0  # sudden death lasts at most this share of the regular time (as long again)

    def __init__(self, time_limit: float | None = None):
        super().__init__(time_limit)
        self.overtime_steps = max(1, int(round(self.overtime_share * self.max_steps)))
        self._overtime = False

    def _build(self) -> None:
        super()._build()
        self._overtime = False

    @property
    def overtime_left(self) -> float | None:
        if not self._overtime:
            return None
        return max(0.0, (self.max_steps + self.overtime_steps - self.step_count) * PHYSICS_DT)

    def _goal(self, scorer: int) -> None:
        if not self._overtime:
            super()._goal(scorer)
            return
        self.cars[scorer].goals += 1
        self.emit("goal", scorer)
        self.finish(scorer, "sudden_death")  # no kickoff: the match is over, the ball stays in the net

    def _time_up(self) -> None:
        # the base calls this at every step from the end of regular time until the match is decided
        if not self._overtime:
            g0, g1 = self.cars[0].goals, self.cars[1].goals
            if g0 != g1:
                self.emit("timeout", -1)
                self.finish(0 if g0 > g1 else 1, "goals")
                return
            self._overtime = True
        if self.step_count >= self.max_steps + self.overtime_steps:
            self.emit("timeout", -1)
            self.finish(None, "overtime_draw")
