"""The physical world: a top-down pymunk space in metres holding one e-puck, walls, obstacles
and targets.

Conventions: SI units (metres, seconds, radians), world frame x right / y up, headings
counter-clockwise from +x.  There is no gravity: the world is seen from above and ground friction
is emulated tank-style (Chipmunk's "Tank" demo): a kinematic *control body* is tied to the robot
by a PivotJoint and a GearJoint whose max_bias is 0 (they correct velocity only, never position)
and whose max_force is the friction force/torque, plus a GrooveJoint along the robot's axis for
the wheels' sideways grip.  The wheel command sets the control body's velocity from
v = (vl + vr)/2 and omega = (vr - vl)/wheel_base in the robot's frame; the joints then drag the
robot along unless something (a wall) pushes harder.

Timing: Chipmunk integrates positions before it solves velocities, so a new wheel command shows
in the pose one pymunk step (dt/substeps) later; the distance covered is unaffected.

Determinism: pymunk is deterministic for an identical sequence of operations; the only random
source here is the motor noise, drawn from the numpy Generator given to the World.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Callable, Iterable, Literal, Mapping, Sequence

import numpy as np
import pymunk

from .robot import EPuckParams, Pose

# Fast path for ray casts.  pymunk's public segment_query_first allocates a query struct, two
# Vec2d and a SegmentQueryInfo per call (~2-4 us); the IR ring casts 8 rays every step, so the
# world calls the very same Chipmunk functions that pymunk's public methods wrap, through
# pymunk's own cffi module, with a preallocated result struct (~0.6 us per ray).  Should a future
# pymunk move these internals, the World falls back to the public API (same results, slower);
# tests/test_world.py checks that both paths agree.
try:
    from pymunk._chipmunk_cffi import ffi as _ffi, lib as _lib
except ImportError:  # pragma: no cover - depends on pymunk's internals
    _ffi = _lib = None

__all__ = ["World", "Item", "ItemKind", "BumpKey"]

ItemKind = Literal["box", "circle", "target"]
BumpKey = int | Literal["wall"]

# Collision types (for the bump callbacks).
_CT_ROBOT = 1
_CT_WALL = 2
_CT_OBSTACLE = 3
_CT_TARGET = 4

# Filter categories.  Solids (walls + obstacles) are the only things rays and line-of-sight see;
# the robot collides only with solids; targets collide with nothing (mask 0) and are sensors.
_CAT_ROBOT = 0b001
_CAT_TARGET = 0b010
_CAT_SOLID = 0b100
_ALL = pymunk.ShapeFilter.ALL_MASKS()

_G = 9.81  # m/s^2, only to turn the friction coefficient into a force

# --- Tolerances for metre-scale bodies ---------------------------------------------------------
# Chipmunk's defaults assume pixel units: collision_slop = 0.1 would let shapes overlap 10 cm,
# more than the robot's radius.  0.2 mm is invisible at the scale of the robot (37 mm) and of the
# IR sensors' useful range (40-120 mm) yet leaves the contact solver some slop, so a robot that
# pushes against a wall rests there in one steady contact instead of flickering in and out.
_COLLISION_SLOP = 2e-4  # m
# Chipmunk's default bias (fraction of overlap left after one second: 0.9^60 ~ 0.2 %) is unit-
# free and fine here.  Bodies move before contacts are solved, so on impact the robot overlaps
# an obstacle by at most one step of travel (v*dt = 2.6 mm at top speed and dt = 0.02); the bias
# pushes it back to the slop within ~0.4 s, without a bounce that would re-trigger a bump.
_SOLVER_ITERATIONS = 10
# Walls are thick (5 cm) static segments laid *outside* the bounds, so their inner surface is
# exactly on the bounds and nothing can tunnel through them (max travel per step is 2.6 mm).
_WALL_THICKNESS = 0.05  # m


@dataclass(frozen=True, slots=True)
class Item:
    """Read-only description of a world item.

    size is the unrotated extent (width, height) in metres; for circles and targets it is
    (2*radius, 2*radius) and :attr:`radius` gives the radius.  angle is in radians (boxes only;
    0 for the others).
    """

    id: int
    kind: ItemKind
    x: float
    y: float
    size: tuple[float, float]
    angle: float = 0.0

    @property
    def radius(self) -> float:
        """Radius of a circle/target; for a box, the radius of its circumscribed circle."""
        if self.kind == "box":
            return 0.5 * math.hypot(*self.size)
        return 0.5 * self.size[0]


class World:
    """A rectangular arena with walls, static obstacles, sensor targets and one e-puck.

    Parameters
    ----------
    bounds : (xmin, ymin, xmax, ymax) of the arena's inner wall surfaces, metres.
    dt : fixed time step of :meth:`step`, seconds.
    params : the robot's physical figures.
    substeps : pymunk steps per :meth:`step` (dt/substeps each).  1 is stable at e-puck speeds
        (2.6 mm of travel per 20 ms step); more substeps make curved paths a little more exact.
    rng : source of the motor noise (only drawn from when params.motor_noise > 0).  Default: a
        fixed-seed Generator, so a World is reproducible unless told otherwise.
    bump_debounce_s : a contact with the same wall/obstacle that restarts within this time of its
        end is treated as the same bump.  Steady pushing keeps one contact, but a controller
        that dithers against a surface makes it separate and re-begin every few steps.
    """

    def __init__(
        self,
        bounds: tuple[float, float, float, float] = (-1.0, -1.0, 1.0, 1.0),
        dt: float = 0.02,
        params: EPuckParams = EPuckParams(),
        substeps: int = 1,
        rng: np.random.Generator | None = None,
        bump_debounce_s: float = 0.1,
    ) -> None:
        xmin, ymin, xmax, ymax = (float(b) for b in bounds)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"bounds must be (xmin, ymin, xmax, ymax) with max > min, got {bounds}")
        if dt <= 0.0:
            raise ValueError("dt must be positive")
        if substeps < 1:
            raise ValueError("substeps must be >= 1")
        self._bounds = (xmin, ymin, xmax, ymax)
        self._dt = float(dt)
        self._substeps = int(substeps)
        self._h = self._dt / self._substeps
        self._params = params
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._debounce = float(bump_debounce_s)

        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0  # no global damping: the friction joints do the braking
        space.iterations = _SOLVER_ITERATIONS
        space.collision_slop = _COLLISION_SLOP
        self._space = space

        # Queries see only solids (walls and obstacles).  Built once: a ShapeFilter per call
        # would be an allocation in the hot path.
        self._solid_filter = pymunk.ShapeFilter(mask=_CAT_SOLID)
        self._solid_shape_filter = pymunk.ShapeFilter(categories=_CAT_SOLID, mask=_ALL)
        self._cp_space = getattr(space, "_space", None)
        self._fast = False
        if _lib is not None and self._cp_space is not None:
            try:
                # Keep the owning pointer alive next to the struct value passed by value.
                self._cp_filter_owner = _ffi.new("cpShapeFilter *", tuple(self._solid_filter))
                self._cp_filter = self._cp_filter_owner[0]
                self._sq_info = _ffi.new("cpSegmentQueryInfo *")
                self._pq_info = _ffi.new("cpPointQueryInfo *")
                self._fast = True
            except Exception:  # pragma: no cover - pymunk internals changed
                self._fast = False

        # shape -> bump key ('wall' or item id), and item bookkeeping.
        self._shape_key: dict[pymunk.Shape, BumpKey] = {}
        self._records: dict[int, tuple[pymunk.Body, pymunk.Shape]] = {}
        self._items: dict[int, Item] = {}
        self._items_view: Mapping[int, Item] = MappingProxyType(self._items)
        self._targets: tuple[Item, ...] = ()
        self._next_id = 1

        self._build_walls()
        self._build_robot()

        # Bump bookkeeping: number of shapes of each key touching the robot, and when each key
        # last stopped touching (for the debounce).
        self._touching: dict[BumpKey, int] = {}
        self._last_separate: dict[BumpKey, float] = {}
        self._bump_events: list[tuple[float, BumpKey]] = []
        for ct in (_CT_WALL, _CT_OBSTACLE):
            space.on_collision(_CT_ROBOT, ct, begin=self._on_begin, separate=self._on_separate)

        self._steps = 0
        self._t_now = 0.0  # time stamped on events raised during a substep
        self._cmd = (0.0, 0.0)
        self._actual = (0.0, 0.0)
        self._noise_buf: list[list[float]] = []
        self._noise_i = 0
        self._travel_l = 0.0
        self._travel_r = 0.0

        cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
        self.place_robot(cx, cy, 0.0)

    # ------------------------------------------------------------------ construction helpers
    def _build_walls(self) -> None:
        xmin, ymin, xmax, ymax = self._bounds
        r = 0.5 * _WALL_THICKNESS
        # Segment centre lines sit r outside the bounds and run past the corners, so the inner
        # surfaces are exactly the bounds and the corners are closed.
        lo_x, hi_x, lo_y, hi_y = xmin - r, xmax + r, ymin - r, ymax + r
        sb = self._space.static_body
        for a, b in (
            ((lo_x, lo_y), (hi_x, lo_y)),
            ((hi_x, lo_y), (hi_x, hi_y)),
            ((hi_x, hi_y), (lo_x, hi_y)),
            ((lo_x, hi_y), (lo_x, lo_y)),
        ):
            seg = pymunk.Segment(sb, a, b, r)
            self._solidify(seg, _CT_WALL)
            self._space.add(seg)
            self._shape_key[seg] = "wall"

    def _solidify(self, shape: pymunk.Shape, collision_type: int) -> None:
        shape.friction = self._params.contact_friction
        shape.elasticity = 0.0  # the e-puck does not bounce
        shape.collision_type = collision_type
        shape.filter = self._solid_shape_filter

    def _build_robot(self) -> None:
        p = self._params
        body = pymunk.Body(p.mass, pymunk.moment_for_circle(p.mass, 0.0, p.body_radius))
        shape = pymunk.Circle(body, p.body_radius)
        shape.friction = p.contact_friction
        shape.elasticity = 0.0
        shape.collision_type = _CT_ROBOT
        shape.filter = pymunk.ShapeFilter(categories=_CAT_ROBOT, mask=_CAT_SOLID)
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)

        # Ground friction, tank style.  Anchors at both centres, so the pivot constrains the
        # robot's centre velocity to the control body's velocity whatever the control body's
        # position (step() re-centres it anyway, for the groove below).  max_bias = 0:
        # velocity-only, no positional correction.
        friction_force = p.ground_friction * p.mass * _G
        pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = friction_force
        gear = pymunk.GearJoint(control, body, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = friction_force * 0.5 * p.wheel_base  # a torque, N*m
        # Lateral wheel grip.  A pivot alone is isotropic: pushing into an obstacle saturates
        # it, so any sideways contact force makes the robot slide around the obstacle like a
        # puck.  Wheels resist sideways slip on top of the drive force; a groove along the
        # robot's axis (the control body is re-aligned with the robot every substep) adds a
        # velocity-only constraint on the sideways velocity, up to the lateral grip force.
        groove = pymunk.GrooveJoint(control, body, (-1.0, 0.0), (1.0, 0.0), (0.0, 0.0))
        groove.max_bias = 0.0
        groove.max_force = p.lateral_friction * p.mass * _G
        self._space.add(body, shape, control, pivot, gear, groove)
        self._body = body
        self._robot_shape = shape
        self._control = control

    # ------------------------------------------------------------------ properties
    @property
    def space(self) -> pymunk.Space:
        """The underlying pymunk space (for drawing; do not modify)."""
        return self._space

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return self._bounds

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def substeps(self) -> int:
        return self._substeps

    @property
    def params(self) -> EPuckParams:
        return self._params

    @property
    def time(self) -> float:
        """Simulated time in seconds (steps * dt, so it does not accumulate rounding)."""
        return self._steps * self._dt

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def robot_pose(self) -> Pose:
        """True pose of the robot; heading is continuous (not wrapped)."""
        # Cached until the next step/placement: the IR ring, the camera and the controller all
        # ask for it every step, and building a frozen dataclass costs ~1.5 us.
        pose = self._pose
        if pose is None:
            pose = self._pose = Pose(self._last_x, self._last_y, self._last_a)
        return pose

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """The commanded (clipped) wheel speeds, m/s."""
        return self._cmd

    @property
    def actual_wheel_speeds(self) -> tuple[float, float]:
        """The wheel speeds used in the last step, after motor noise, m/s."""
        return self._actual

    @property
    def items(self) -> Mapping[int, Item]:
        """Read-only mapping id -> Item of all boxes, circles and targets."""
        return self._items_view

    @property
    def targets(self) -> tuple[Item, ...]:
        """The target items (a cached tuple, cheap to call every step)."""
        return self._targets

    @property
    def bumps(self) -> int:
        return len(self._bump_events)

    @property
    def bump_events(self) -> list[tuple[float, BumpKey]]:
        """(time, item id or 'wall') of each bump, oldest first (a copy)."""
        return list(self._bump_events)

    @property
    def in_contact(self) -> bool:
        """Whether the robot currently touches a wall or an obstacle."""
        return any(n > 0 for n in self._touching.values())

    # ------------------------------------------------------------------ items
    def _new_id(self) -> int:
        i = self._next_id
        self._next_id += 1
        return i

    def _add_static(
        self, shape_factory: Callable[[pymunk.Body], pymunk.Shape], x: float, y: float, angle: float
    ) -> tuple[pymunk.Body, pymunk.Shape]:
        body = pymunk.Body(body_type=pymunk.Body.STATIC)
        body.position = (x, y)
        body.angle = angle
        shape = shape_factory(body)
        return body, shape

    def add_box(self, x: float, y: float, width: float, height: float, angle: float = 0.0) -> int:
        """Add a static box obstacle centred at (x, y), rotated by angle (rad). Returns its id."""
        if not (width > 0.0 and height > 0.0):
            raise ValueError("box width and height must be positive")
        body, shape = self._add_static(
            lambda b: pymunk.Poly.create_box(b, (width, height), 0.0), x, y, angle
        )
        self._solidify(shape, _CT_OBSTACLE)
        item = Item(0, "box", float(x), float(y), (float(width), float(height)), float(angle))
        return self._register(body, shape, item)

    def add_circle(self, x: float, y: float, radius: float) -> int:
        """Add a static circular obstacle. Returns its id."""
        if not radius > 0.0:
            raise ValueError("circle radius must be positive")
        body, shape = self._add_static(lambda b: pymunk.Circle(b, radius), x, y, 0.0)
        self._solidify(shape, _CT_OBSTACLE)
        d = 2.0 * float(radius)
        return self._register(body, shape, Item(0, "circle", float(x), float(y), (d, d)))

    def add_target(self, x: float, y: float, radius: float = 0.03) -> int:
        """Add a target: a sensor disc (no collision response, invisible to rays). Returns id."""
        if not radius > 0.0:
            raise ValueError("target radius must be positive")
        body, shape = self._add_static(lambda b: pymunk.Circle(b, radius), x, y, 0.0)
        shape.sensor = True
        shape.collision_type = _CT_TARGET
        shape.filter = pymunk.ShapeFilter(categories=_CAT_TARGET, mask=0)
        d = 2.0 * float(radius)
        return self._register(body, shape, Item(0, "target", float(x), float(y), (d, d)))

    def _register(self, body: pymunk.Body, shape: pymunk.Shape, item: Item) -> int:
        i = self._new_id()
        self._space.add(body, shape)
        self._records[i] = (body, shape)
        self._items[i] = replace(item, id=i)
        if item.kind != "target":
            self._shape_key[shape] = i
        else:
            self._refresh_targets()
        return i

    def _refresh_targets(self) -> None:
        self._targets = tuple(it for it in self._items.values() if it.kind == "target")

    def move_item(self, item_id: int, x: float, y: float, angle: float | None = None) -> None:
        """Move an item to (x, y) (and, for a box, optionally set its angle)."""
        body, _ = self._record(item_id)
        body.position = (x, y)
        item = self._items[item_id]
        if angle is not None:
            body.angle = angle
            item = replace(item, angle=float(angle))
        # Static bodies are not re-indexed by the space on their own.
        self._space.reindex_shapes_for_body(body)
        self._items[item_id] = replace(item, x=float(x), y=float(y))
        if item.kind == "target":
            self._refresh_targets()

    def remove_item(self, item_id: int) -> None:
        body, shape = self._record(item_id)
        # Removing a shape in contact fires `separate`, which still needs the shape's key.
        self._space.remove(shape, body)
        self._shape_key.pop(shape, None)
        del self._records[item_id]
        kind = self._items.pop(item_id).kind
        self._touching.pop(item_id, None)
        if kind == "target":
            self._refresh_targets()

    def _record(self, item_id: int) -> tuple[pymunk.Body, pymunk.Shape]:
        try:
            return self._records[item_id]
        except KeyError:
            raise KeyError(f"no item with id {item_id}") from None

    # ------------------------------------------------------------------ robot
    def place_robot(self, x: float, y: float, heading: float = 0.0) -> None:
        """Teleport the robot (at rest) to (x, y, heading). Resets the wheel-travel counters."""
        b, c = self._body, self._control
        b.position = (x, y)
        b.angle = heading
        b.velocity = (0.0, 0.0)
        b.angular_velocity = 0.0
        c.position = (x, y)
        c.angle = heading
        c.velocity = (0.0, 0.0)
        c.angular_velocity = 0.0
        self._space.reindex_shapes_for_body(b)
        self._last_x, self._last_y, self._last_a = float(x), float(y), float(heading)
        self._pose: Pose | None = None
        self._travel_l = 0.0
        self._travel_r = 0.0

    def set_wheel_speeds(self, left: float, right: float) -> None:
        """Command the wheel speeds (m/s), clipped to +-max_wheel_speed. Held until changed."""
        m = self._params.max_wheel_speed
        self._cmd = (min(max(float(left), -m), m), min(max(float(right), -m), m))

    def stop(self) -> None:
        self._cmd = (0.0, 0.0)

    def _motor_noise(self) -> tuple[float, float]:
        # Drawn in blocks: one Generator call per 256 steps instead of one per step.  The block
        # size is fixed, so the draws are a pure function of the Generator's seed and step count.
        if self._noise_i >= len(self._noise_buf):
            self._noise_buf = self._rng.standard_normal((256, 2)).tolist()
            self._noise_i = 0
        n = self._noise_buf[self._noise_i]
        self._noise_i += 1
        return n[0], n[1]

    def step(self) -> None:
        """Advance the world by dt."""
        p = self._params
        vl, vr = self._cmd
        if p.motor_noise > 0.0:
            nl, nr = self._motor_noise()
            vl *= 1.0 + p.motor_noise * nl
            vr *= 1.0 + p.motor_noise * nr
        self._actual = (vl, vr)
        v = 0.5 * (vl + vr)
        w = (vr - vl) / p.wheel_base
        half_b = 0.5 * p.wheel_base
        body, control, space, h = self._body, self._control, self._space, self._h
        t0 = self._steps * self._dt
        x0, y0, a0 = self._last_x, self._last_y, self._last_a
        tl, tr = self._travel_l, self._travel_r
        fast = self._fast and not space.threaded
        if fast:
            # Chipmunk's own setters and getters: the same calls pymunk's properties make, without
            # their Python wrappers (a third of this method's time).
            cb, cc = body._body, control._body
            set_position, set_angle = _lib.cpBodySetPosition, _lib.cpBodySetAngle
            set_velocity, set_spin = _lib.cpBodySetVelocity, _lib.cpBodySetAngularVelocity
            get_position, get_angle = _lib.cpBodyGetPosition, _lib.cpBodyGetAngle
            cp_step, cp_space = _lib.cpSpaceStep, self._cp_space
        for k in range(self._substeps):
            # Wheel command -> control body velocity, in the robot's *current* frame.  The
            # control body is re-centred and re-aligned on the robot so the groove stays
            # along the robot's axis (its own integrated pose means nothing).
            c, s = math.cos(a0), math.sin(a0)
            self._t_now = t0 + (k + 1) * h
            if fast:
                set_position(cc, (x0, y0))
                set_angle(cc, a0)
                set_velocity(cc, (v * c, v * s))
                set_spin(cc, w)
                queued = space._bodies_to_check or space._add_later or space._remove_later
                if queued or space._post_step_callbacks:
                    space.step(h)  # pymunk has work queued around the step
                else:
                    # Space.step less its bookkeeping, nothing of which is pending; the collision
                    # handlers (_on_begin, _on_separate) only count, they never change the space.
                    space._locked = True
                    cp_step(cp_space, h)
                    space._locked = False
                    if space._removed_shapes:
                        space._removed_shapes.clear()
                xy = get_position(cb)
                x1, y1, a1 = xy.x, xy.y, get_angle(cb)
            else:
                control.position = (x0, y0)
                control.angle = a0
                control.velocity = (v * c, v * s)
                control.angular_velocity = w
                space.step(h)
                x1, y1 = body.position
                a1 = body.angle
            # Wheel travel from the body's ACTUAL motion (so odometry sees collisions): the
            # forward displacement along the mid-step heading, +-the turn times half the base.
            da = a1 - a0
            am = a0 + 0.5 * da
            ds = (x1 - x0) * math.cos(am) + (y1 - y0) * math.sin(am)
            tl += ds - da * half_b
            tr += ds + da * half_b
            x0, y0, a0 = x1, y1, a1
        self._last_x, self._last_y, self._last_a = x0, y0, a0
        self._pose = None
        self._travel_l, self._travel_r = tl, tr
        self._steps += 1

    def wheel_travel(self) -> tuple[float, float]:
        """(left, right) distance in metres each wheel rolled since the last call."""
        out = (self._travel_l, self._travel_r)
        self._travel_l = 0.0
        self._travel_r = 0.0
        return out

    # ------------------------------------------------------------------ bumps
    def _on_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        key = self._other_key(arbiter)
        if key is None:
            return
        n = self._touching.get(key, 0)
        self._touching[key] = n + 1
        if n == 0:
            last = self._last_separate.get(key)
            if last is None or self._t_now - last > self._debounce:
                self._bump_events.append((self._t_now, key))

    def _on_separate(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        key = self._other_key(arbiter)
        if key is None:
            return
        n = self._touching.get(key, 0) - 1
        if n <= 0:
            self._touching.pop(key, None)
            self._last_separate[key] = self._t_now
        else:
            self._touching[key] = n

    def _other_key(self, arbiter: pymunk.Arbiter) -> BumpKey | None:
        a, b = arbiter.shapes
        other = b if a is self._robot_shape else a
        return self._shape_key.get(other)

    def target_reached(self, tolerance: float = 0.0) -> int | None:
        """Id of the nearest target whose centre is within robot radius + target radius +
        tolerance of the robot's centre, else None."""
        if not self._targets:
            return None
        x, y = self._last_x, self._last_y  # the body's position, as robot_pose reads it
        r = self._params.body_radius + tolerance
        best, best_gap = None, math.inf
        for t in self._targets:
            gap = math.hypot(t.x - x, t.y - y) - (r + 0.5 * t.size[0])
            if gap <= 0.0 and gap < best_gap:
                best, best_gap = t.id, gap
        return best

    # ------------------------------------------------------------------ queries
    def ray_distances(
        self,
        origin_xy: Sequence[float],
        angles_rad: Iterable[float] | np.ndarray,
        max_range: float,
    ) -> np.ndarray:
        """Distances (m) along world-frame rays from origin_xy to the nearest wall/obstacle
        surface; exactly max_range where a ray hits nothing within max_range.  The robot and
        targets are transparent.  A ray that starts inside an obstacle does not see that
        obstacle (Chipmunk reports only entry points)."""
        return np.array(self.ray_distance_list(origin_xy, angles_rad, max_range))

    def ray_distance_list(
        self,
        origin_xy: Sequence[float],
        angles_rad: Iterable[float] | np.ndarray,
        max_range: float,
    ) -> list[float]:
        """:meth:`ray_distances` as a list (the IR ring's per-step call: no array round trip)."""
        ox, oy = float(origin_xy[0]), float(origin_xy[1])
        angles = angles_rad.tolist() if isinstance(angles_rad, np.ndarray) else list(angles_rad)
        max_range = float(max_range)
        if self._fast:
            return self._rays_fast(ox, oy, angles, max_range)
        return self._rays_public(ox, oy, angles, max_range)

    def _rays_fast(self, ox: float, oy: float, angles: list, max_range: float) -> list[float]:
        cp, filt, origin = self._cp_space, self._cp_filter, (ox, oy)
        # Cheap early-out, the common case in an open arena: one nearest-point query instead of
        # len(angles) ray casts when no solid is within max_range.
        if not _lib.cpSpacePointQueryNearest(cp, origin, max_range, filt, self._pq_info):
            return [max_range] * len(angles)
        query, info, cos, sin = _lib.cpSpaceSegmentQueryFirst, self._sq_info, math.cos, math.sin
        out = []
        for a in angles:
            if query(cp, origin, (ox + max_range * cos(a), oy + max_range * sin(a)), 0.0, filt, info):
                out.append(info.alpha * max_range)
            else:
                out.append(max_range)
        return out

    def _rays_public(self, ox: float, oy: float, angles: list, max_range: float) -> list[float]:
        space, filt, origin = self._space, self._solid_filter, (ox, oy)
        if space.point_query_nearest(origin, max_range, filt) is None:
            return [max_range] * len(angles)
        out = []
        for a in angles:
            end = (ox + max_range * math.cos(a), oy + max_range * math.sin(a))
            hit = space.segment_query_first(origin, end, 0.0, filt)
            out.append(max_range if hit is None else hit.alpha * max_range)
        return out

    def line_of_sight(self, a: Sequence[float], b: Sequence[float]) -> bool:
        """True when the straight segment a-b crosses no wall or obstacle."""
        pa, pb = (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))
        if self._fast:
            return not _lib.cpSpaceSegmentQueryFirst(
                self._cp_space, pa, pb, 0.0, self._cp_filter, self._sq_info
            )
        return self._space.segment_query_first(pa, pb, 0.0, self._solid_filter) is None
