"""Sensor models of the e-puck: infrared proximity sensors, a line camera and wheel odometry.

Pure models (numpy only): they read the world through its public query methods
(``robot_pose``, ``params``, ``ray_distances`` or ``ray_distance_list``, ``line_of_sight``,
``targets``) and take the random Generator explicitly, so a run is reproducible from its seed.

IR response (Enki's calibrated e-puck model, numbers only)::

    F(x) = m (c - x0^2) / (x^2 - 2 x0 x + c),   x in cm from the body surface,
    m = 3731, x0 = 0.3, c = 0.7, F = 0 from the range (12 cm) on, noise sd 10.

Against Webots' e-puck table (0 cm -> 4095, 1 -> 1466, 2 -> 384, 4 -> 158, 7 -> 67) the curve
agrees closely at 4 cm (159 vs 158) but not elsewhere: it gives 3251 at 0 cm, 2069 at 1 cm,
650 at 2 cm and 50 at 7 cm (25 % under Webots).  The two simulators calibrated different
physical robots; we follow Enki's formula, as the SPEC asks, and test the 4 cm point tightly and
the 7 cm point only to the same order of magnitude.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .robot import EPuckParams, Pose, wrap_angle

if TYPE_CHECKING:  # only for type hints: the models use the world by duck typing
    from .world import World

__all__ = [
    "IR_ANGLES_DEG",
    "IR_RANGE_M",
    "ir_response",
    "ir_distance",
    "IR_DETECTION_THRESHOLD",
    "IR_DETECTION_RANGE_M",
    "detection_threshold",
    "IRSensors",
    "Camera",
    "Odometry",
    "world_bearing",
]

# Sensor directions in degrees, 0 = forward, counter-clockwise positive; sensor 0 is front-right.
IR_ANGLES_DEG: tuple[float, ...] = (-18.0, -45.0, -90.0, -142.0, 142.0, 90.0, 45.0, 18.0)
IR_RANGE_M = 0.12

# Enki's calibration constants (x in cm).
_IR_M = 3731.0
_IR_X0 = 0.3
_IR_C = 0.7
_IR_A = _IR_M * (_IR_C - _IR_X0 * _IR_X0)  # numerator m(c - x0^2)


def ir_response(distance_m: np.ndarray | float, range_m: float = IR_RANGE_M) -> np.ndarray:
    """Noise-free raw IR reading for an obstacle at distance_m (metres from the body surface).

    Negative distances (slight overlap in contact) count as 0.  Zero from range_m on.  Note the
    curve is not monotonic below x0 = 3 mm: it peaks at F(x0) = m = 3731 and F(0) = 3251.
    """
    x = np.maximum(np.asarray(distance_m, dtype=float), 0.0) * 100.0  # cm
    f = _IR_A / (x * x - 2.0 * _IR_X0 * x + _IR_C)  # denominator >= c - x0^2 > 0
    return np.where(x < range_m * 100.0, f, 0.0)


def ir_distance(raw: np.ndarray | float, range_m: float = IR_RANGE_M) -> np.ndarray:
    """Inverse of :func:`ir_response`: distance (metres from the body surface) for a raw reading.

    The curve is symmetric about its peak at x0 = 3 mm, so the inverse takes the branch
    x >= x0, the monotonic one over which the sensor is useful: readings at or above the peak
    (m = 3731, possible with noise) give x0 = 0.003 m.  Readings at or below F(range) - including
    0, "nothing detected" - give range_m rather than inf, so that downstream arithmetic stays
    finite ("nothing within range" reads as "at least range").  Results lie in [x0, range_m].
    """
    f = np.asarray(raw, dtype=float)
    f_range = float(ir_response(range_m * (1.0 - 1e-12), range_m))  # the curve's value at range
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = _IR_X0 * _IR_X0 - _IR_C + _IR_A / np.maximum(f, 1e-300)
        x = _IR_X0 + np.sqrt(np.maximum(disc, 0.0))  # cm
    d = np.minimum(x / 100.0, range_m)
    return np.where(f <= f_range, range_m, d)


IR_DETECTION_THRESHOLD = 50.0  # raw; F(7 cm) = 50, and sensor noise (sd 10) stays under it


def _detected_distance(value: float, threshold: float) -> float:
    if value < threshold:
        return math.inf
    # far branch of F(x) = A / (x^2 - 2 x0 x + c), in cm; at or above the peak (m) x = x0
    return (_IR_X0 + math.sqrt(max(_IR_X0 * _IR_X0 - _IR_C + _IR_A / value, 0.0))) / 100.0


# The robot's useful IR range: the distance at which a reading falls to the detection threshold.
IR_DETECTION_RANGE_M = _detected_distance(IR_DETECTION_THRESHOLD, IR_DETECTION_THRESHOLD)


def detection_threshold(range_m: float) -> float:
    """The raw reading that marks "something within ``range_m``" (the default range gives the
    default threshold exactly)."""
    if range_m == IR_DETECTION_RANGE_M:
        return IR_DETECTION_THRESHOLD
    return float(ir_response(range_m))


def world_bearing(pose: Pose, x: float, y: float) -> float:
    """Bearing (rad, counter-clockwise positive, in (-pi, pi]) of point (x, y) relative to the
    heading of pose."""
    return wrap_angle(math.atan2(y - pose.y, x - pose.x) - pose.heading)


class IRSensors:
    """The e-puck's ring of infrared proximity sensors.

    Each sensor casts a ray from the robot's centre along its direction; the distance from the
    body surface to the first wall/obstacle goes through :func:`ir_response`; Gaussian noise
    (sd noise_sd raw units) is added after the curve and the result clipped at 0; finally each
    reading independently fails to 0 with probability failure_prob (the paper's robot "cannot
    detect anything when too close").
    """

    def __init__(
        self,
        angles_deg: Sequence[float] = IR_ANGLES_DEG,
        range_m: float = IR_RANGE_M,
        noise_sd: float = 10.0,
        failure_prob: float = 0.0,
    ) -> None:
        if range_m <= 0.0:
            raise ValueError("range_m must be positive")
        if noise_sd < 0.0:
            raise ValueError("noise_sd must be >= 0")
        if not 0.0 <= failure_prob <= 1.0:
            raise ValueError("failure_prob must be in [0, 1]")
        # The geometry is fixed at construction (read-only below); range, noise and failures are
        # plain attributes a running profile may change.
        self._angles_deg = tuple(float(a) for a in angles_deg)
        self._angles = [math.radians(a) for a in self._angles_deg]
        self.range_m = float(range_m)
        self.noise_sd = float(noise_sd)
        self.failure_prob = float(failure_prob)
        self._block_rng: np.random.Generator | None = None
        self._noise_block: list[list[float]] = []
        self._failure_block: list[list[float]] = []
        self._block_i = 0
        self._blocks_drawn = 0
        self._quiet_key: tuple | None = None
        self._quiet_max: list[float] = []

    @property
    def angles_deg(self) -> tuple[float, ...]:
        return self._angles_deg

    def _draws(self, rng: np.random.Generator) -> tuple[list[float], list[float]]:
        """This read's standard-normal noise and failure draws, taken from blocks of 256 reads:
        one Generator call per block instead of two per step. The block size is fixed, so the
        draws are a pure function of the Generator's state and the number of reads."""
        if self._block_i >= len(self._noise_block) or self._block_rng is not rng:
            self._block_rng = rng
            self._noise_block = rng.standard_normal((256, self.count)).tolist()
            self._failure_block = rng.random((256, self.count)).tolist()
            self._block_i = 0
            self._blocks_drawn += 1
        self._block_i += 1
        return self._drawn()

    def _drawn(self) -> tuple[list[float], list[float]]:
        """The draws :meth:`_draws` took last."""
        i = self._block_i - 1
        return self._noise_block[i], self._failure_block[i]

    @property
    def count(self) -> int:
        return len(self._angles)

    def distances(self, world: "World") -> np.ndarray:
        """True distances (m) from the body surface along each sensor's ray, in [0, range_m]
        (range_m where nothing is in range)."""
        pose = world.robot_pose
        r = world.params.body_radius
        max_range = r + self.range_m
        h = pose.heading
        d = world.ray_distances((pose.x, pose.y), [h + a for a in self._angles], max_range)
        # Misses come back as exactly max_range; (r + range) - r may round just below range.
        return np.where(d < max_range, np.maximum(d - r, 0.0), self.range_m)

    def read(self, world: "World", rng: np.random.Generator) -> np.ndarray:
        """Eight (len(angles)) raw readings >= 0 from the robot's true pose."""
        return np.array(self._raw(world, rng))

    def detect(self, world: "World", rng: np.random.Generator, threshold: float = IR_DETECTION_THRESHOLD) -> tuple[float, ...]:
        """One reading of every sensor, as the robot perceives it: the distance (m) for a reading
        at or above the detection threshold, inf ("nothing there") for the others. A controller
        on the real e-puck thresholds its readings the same way, because near the sensor's range
        the noise (sd 10) is as large as the signal (F(12 cm) = 17)."""
        dl, r, max_range = self._rays(world)
        drawn = False
        if min(dl) >= max_range:
            drawn = True  # (this read's draws are taken)
            if self._noise_only_max(rng) < threshold:
                return (math.inf,) * len(dl)  # the common case: nothing in range, no noise above it
        raw = self._raw(world, rng, (dl, r, max_range), drawn)
        if max(raw) < threshold:
            return (math.inf,) * len(raw)
        return tuple(_detected_distance(value, threshold) for value in raw)

    def _rays(self, world: "World") -> tuple[list[float], float, float]:
        """Each ray's distance from the robot's centre (exactly the max range, returned with
        the body radius, where it hits nothing)."""
        pose = world.robot_pose
        r = world.params.body_radius
        max_range = r + self.range_m
        h = pose.heading
        distances = world.ray_distance_list((pose.x, pose.y), [h + a for a in self._angles], max_range)
        return distances, r, max_range

    def _noise_only_max(self, rng: np.random.Generator) -> float:
        """Take this read's draws, as :meth:`_raw` would, and return the highest reading they
        give with nothing in range (0 without noise). Computed for a whole block at once: the
        same numbers as the loop in ``_raw``, without running it on the steps nothing is near."""
        if not (self.noise_sd > 0.0 or self.failure_prob > 0.0):
            return 0.0
        self._draws(rng)
        key = (self.noise_sd, self.failure_prob, self._blocks_drawn)
        if self._quiet_key != key:
            values = 0.0 + self.noise_sd * np.array(self._noise_block)
            values[(values < 0.0) | (np.array(self._failure_block) < self.failure_prob)] = 0.0
            self._quiet_max = values.max(axis=1).tolist()
            self._quiet_key = key
        return self._quiet_max[self._block_i - 1]

    def _raw(
        self,
        world: "World",
        rng: np.random.Generator,
        rays: tuple[list[float], float, float] | None = None,
        drawn: bool = False,
    ) -> list[float]:
        # Plain-Python loop: for 8 values it beats a chain of small numpy ops (this runs every
        # step).  Misses come back as exactly max_range and read 0.
        dl, r, max_range = self._rays(world) if rays is None else rays
        raw = [0.0] * len(dl)
        if min(dl) < max_range:
            a, k, x0 = _IR_A, _IR_C - _IR_X0 * _IR_X0, _IR_X0
            for i, di in enumerate(dl):
                if di < max_range:
                    # ir_response inlined: denominator (x - x0)^2 + (c - x0^2), x in cm >= 0.
                    x = (di - r) * 100.0
                    x = (x if x > 0.0 else 0.0) - x0
                    raw[i] = a / (x * x + k)
        if self.noise_sd > 0.0 or self.failure_prob > 0.0:
            noise, failure = self._drawn() if drawn else self._draws(rng)
            sd, fail = self.noise_sd, self.failure_prob
            for i, (n, f) in enumerate(zip(noise, failure)):
                value = raw[i] + sd * n
                raw[i] = 0.0 if (value < 0.0 or f < fail) else value
        return raw


class Camera:
    """A forward line camera that reports the bearing of the nearest visible target.

    A target is visible when its centre lies within +-fov/2 of the heading, within range_m, and
    the segment from the robot's centre to it crosses no wall or obstacle.  With probability
    failure_prob a reading is lost (None); bearing_noise_deg adds Gaussian noise to the bearing.
    """

    def __init__(
        self,
        fov_deg: float = 60.0,
        range_m: float = math.inf,
        failure_prob: float = 0.0,
        bearing_noise_deg: float = 0.0,
        distance_noise: float = 0.0,
    ) -> None:
        if not 0.0 < fov_deg <= 360.0:
            raise ValueError("fov_deg must be in (0, 360]")
        if not 0.0 <= failure_prob <= 1.0:
            raise ValueError("failure_prob must be in [0, 1]")
        self.fov_deg = float(fov_deg)
        self.range_m = float(range_m)
        self.failure_prob = float(failure_prob)
        self.bearing_noise_deg = float(bearing_noise_deg)
        self.distance_noise = float(distance_noise)

    def visible_target(self, world: "World") -> tuple[int, float, float] | None:
        """Noise-free (target id, bearing rad, distance m) of the nearest visible target."""
        targets = world.targets
        if not targets:
            return None
        pose = world.robot_pose
        half_fov = 0.5 * math.radians(self.fov_deg)
        best: tuple[int, float, float] | None = None
        for t in targets:
            dx, dy = t.x - pose.x, t.y - pose.y
            dist = math.hypot(dx, dy)
            if dist > self.range_m or (best is not None and dist >= best[2]):
                continue
            bearing = wrap_angle(math.atan2(dy, dx) - pose.heading)
            if abs(bearing) > half_fov:
                continue
            if not world.line_of_sight((pose.x, pose.y), (t.x, t.y)):
                continue
            best = (t.id, bearing, dist)
        return best

    def observe(self, world: "World", rng: np.random.Generator) -> tuple[float, float] | None:
        """(bearing rad, distance m) of the nearest visible target, or None when none is visible
        or the reading failed. The bearing is relative to the heading, counter-clockwise
        positive; the distance is the camera's estimate from the target's apparent size, with
        ``distance_noise`` relative sd."""
        # The failure draw comes first and unconditionally (when enabled), so the random stream
        # does not depend on what happens to be visible.
        failed = self.failure_prob > 0.0 and rng.random() < self.failure_prob
        seen = self.visible_target(world)
        if failed or seen is None:
            return None
        _, bearing, distance = seen
        if self.bearing_noise_deg > 0.0:
            bearing = wrap_angle(bearing + math.radians(self.bearing_noise_deg) * rng.standard_normal())
        if self.distance_noise > 0.0:
            distance *= max(0.0, 1.0 + self.distance_noise * float(rng.standard_normal()))
        return bearing, distance

    def read(self, world: "World", rng: np.random.Generator) -> float | None:
        """Bearing alone (see :meth:`observe`)."""
        seen = self.observe(world, rng)
        return None if seen is None else seen[0]


class Odometry:
    """Dead reckoning from wheel travel with differential-drive kinematics.

    Per update: ds = (l + r)/2, dtheta = (r - l)/wheel_base, and the position advances by ds
    along the mid-update heading (exact for arcs to second order).  With resolution_m set, the
    travel is quantised like an encoder: whole steps of the *cumulative* travel are counted, so
    quantisation error stays bounded instead of accumulating.  The heading is continuous.
    """

    def __init__(
        self,
        wheel_base: float = EPuckParams().wheel_base,
        pose: Pose = Pose(0.0, 0.0, 0.0),
        resolution_m: float | None = None,
    ) -> None:
        if wheel_base <= 0.0:
            raise ValueError("wheel_base must be positive")
        if resolution_m is not None and resolution_m <= 0.0:
            raise ValueError("resolution_m must be positive or None")
        self.wheel_base = float(wheel_base)
        self.resolution_m = resolution_m
        self.reset(pose)

    @classmethod
    def for_epuck(
        cls, params: EPuckParams = EPuckParams(), pose: Pose = Pose(0.0, 0.0, 0.0), quantise: bool = True
    ) -> "Odometry":
        """Odometry with the e-puck's wheel base and (optionally) its encoder resolution."""
        return cls(params.wheel_base, pose, params.encoder_resolution if quantise else None)

    def reset(self, pose: Pose = Pose(0.0, 0.0, 0.0)) -> None:
        self._x, self._y, self._th = float(pose.x), float(pose.y), float(pose.heading)
        self._cum_l = self._cum_r = 0.0  # true cumulative travel (for quantisation)
        self._cnt_l = self._cnt_r = 0  # encoder counts

    @property
    def pose(self) -> Pose:
        return Pose(self._x, self._y, self._th)

    def update(self, left_travel_m: float, right_travel_m: float) -> Pose:
        """Integrate one interval's wheel travel (m); returns the new estimated pose."""
        dl, dr = float(left_travel_m), float(right_travel_m)
        res = self.resolution_m
        if res is not None:
            self._cum_l += dl
            self._cum_r += dr
            cl, cr = round(self._cum_l / res), round(self._cum_r / res)
            dl, dr = (cl - self._cnt_l) * res, (cr - self._cnt_r) * res
            self._cnt_l, self._cnt_r = cl, cr
        ds = 0.5 * (dl + dr)
        dth = (dr - dl) / self.wheel_base
        mid = self._th + 0.5 * dth
        self._x += ds * math.cos(mid)
        self._y += ds * math.sin(mid)
        self._th += dth
        return Pose(self._x, self._y, self._th)
