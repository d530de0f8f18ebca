"""A play session: one level, one profile, one seed, stepped by an outside loop.

The loop (a test, a script, the web server at 30 frames a second) calls :meth:`PlaySession.step`
or :meth:`PlaySession.advance` and, between steps, :meth:`PlaySession.apply` with commands
(see ``game.commands``). :meth:`PlaySession.snapshot` hands out the state as compact JSON.

States: ``ready`` (the robot waits at the start), ``running``, ``stopped`` (halted by "stop";
"go" resumes), and the end of an attempt: ``reached`` or ``timeout``. "reset" puts the robot
back at the start as a new attempt; the items stay where the player left them (toys collected
in a "collect all" level come back).

Time: the session's clock ``t`` advances by ``dt`` on every step whatever the state; the
engine is stepped only while ``running``, so an attempt's driving time (``run_t``, what the time
limit and the "quick" star count) stops while the robot waits or is stopped. Every command
takes effect at the step boundary where it is applied, and every state change is an event
``{seq, t, type, ...}``; the events caused by a command carry it, so the list of events is also
the session's exact input (replay runs it again). Events go to the recorder, if any, as they
happen.

Determinism: attempt 1 uses the session's seed; attempt n a seed derived from (seed, n). The same
level, profile, seed and commands at the same steps give the same trajectory, float for float.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np

from engine.arm.simulation import ArmSimulation
from engine.scene import Scene, Start
from engine.simulation import Simulation
from game.commands import Command, parse_command
from game.levels import MAX_OBSTACLES, MAX_TARGETS, BoxItem, CircleItem, Layout, LayoutError, Level, TargetItem, item_json
from game.profiles import Profile
from game.scoring import Score, best, score_attempt
from game.validation import GameError

State = Literal["ready", "running", "stopped", "reached", "timeout"]
# why a session ended: the therapist (or a script) ended it, nobody played for the idle time, a
# session plan moved on to its next level, the server shut down
EndReason = Literal["ended", "abandoned", "next", "server"]
Outcome = Literal["reached", "timeout", "stopped"]

TRAIL_SPACING_M = 0.005  # a trail point every 5 mm of travel: ~200 points per metre
RECENT_EVENTS = 20


class SessionClosed(GameError):
    """The session has ended; it takes no more steps or commands."""


class Refused(GameError):
    """A valid command that cannot be carried out now (a "refused" event; nothing changes)."""


class Recorder(Protocol):
    """Where a session's events go as they happen (``game.store`` keeps them in a database)."""

    def record(self, event: Event) -> None: ...

    def finish(self, summary: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class Event:
    seq: int
    step: int
    t: float
    type: str
    data: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {"seq": self.seq, "t": self.t, "type": self.type, **self.data}


@dataclass
class Attempt:
    """One go from the start: until the goal, the time limit, or a reset."""

    number: int
    seed: int
    started_step: int | None = None
    ended_step: int | None = None
    run_steps: int = 0
    outcome: Outcome | None = None
    bumps: int = 0
    reached: list[dict[str, Any]] = field(default_factory=list)
    goal_time_s: float | None = None
    response_time_s: float | None = None

    @property
    def started(self) -> bool:
        return self.started_step is not None

    def score(self, level: Level) -> Score:
        return score_attempt(
            self.started, self.outcome == "reached", self.bumps, self.goal_time_s, level.quick_time_s, level.body
        )

    def to_json(self, level: Level, dt: float) -> dict[str, Any]:
        return {
            "attempt": self.number,
            "seed": self.seed,
            "started_t": None if self.started_step is None else round(self.started_step * dt, 6),
            "ended_t": None if self.ended_step is None else round(self.ended_step * dt, 6),
            "run_time_s": round(self.run_steps * dt, 6),
            "outcome": self.outcome,
            "bumps": self.bumps,
            "reached": self.reached,
            "goal_time_s": self.goal_time_s,
            "response_time_s": self.response_time_s,
            "stars": self.score(level).stars,
        }


def attempt_seed(seed: int, number: int) -> int:
    """Attempt 1 runs on the session's seed (so it matches ``bindbot run`` with that seed);
    later attempts get their own noise, fixed by (seed, number)."""
    if number == 1:
        return seed
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


class PlaySession:
    """See the module's docstring. ``recorder`` receives every event as it happens and the
    summary when the session closes."""

    def __init__(
        self, level: Level, profile: Profile, seed: int = 0, recorder: Recorder | None = None
    ) -> None:
        self.level = level
        self.profile = profile
        self.initial_profile = profile
        self.seed = seed
        self.recorder = recorder
        self.layout = Layout(level)
        self.dt = profile.sim_config(level.time_limit_s).dt
        self.events: list[Event] = []
        self.timeline: list[dict[str, Any]] = []  # the commands that changed something (a replay's)
        # every command carried out or refused, at its time: a refused one changes nothing but
        # records its event, so a rebuild (game.replay.rebuild) gives it again to keep the events
        self.applied: list[dict[str, Any]] = []
        self.attempts: list[Attempt] = []
        self.closed = False
        self.ended_because: EndReason | None = None
        self._final: PlayResult | None = None
        self._parts_at = -1  # the event count the cached snapshot parts were built at
        self._parts: dict[str, Any] = {}
        self.state: State = "ready"
        self._steps = 0
        # per step of the session: (t, x, y, heading rad), u, decision, attempt number
        self._rows: list[tuple[float, float, float, float]] = []
        self._u: list[np.ndarray] = []
        self._decision: list[float] = []
        self._attempt_of_row: list[int] = []
        self._joints: list[tuple[float, float]] = []  # the arm's (shoulder, elbow) rad per row; none for the e-puck
        self._new_attempt()
        self._record_row()

    # ------------------------------------------------------------------ readouts
    @property
    def steps(self) -> int:
        return self._steps

    @property
    def t(self) -> float:
        return self._steps * self.dt

    @property
    def attempt(self) -> Attempt:
        return self.attempts[-1]

    @property
    def run_t(self) -> float:
        return self.attempt.run_steps * self.dt

    @property
    def robot_pose(self) -> tuple[float, float, float]:
        pose = self.sim.robot_pose
        return (pose.x, pose.y, pose.heading)

    def score(self) -> Score:
        return best([a.score(self.level) for a in self.attempts if a.started])

    def outcome(self) -> Outcome:
        """How the last attempt that was driven ended (``stopped`` if none was)."""
        driven = [a for a in self.attempts if a.started]
        if not driven:
            return "stopped"
        return driven[-1].outcome or "stopped"

    # ------------------------------------------------------------------ stepping
    def step(self) -> list[Event]:
        """Advance one ``dt``; returns the events of that step."""
        if self.closed:
            raise SessionClosed("the session has ended")
        self._steps += 1
        first = len(self.events)
        if self.state == "running":
            self._drive()
        self._record_row()
        return self.events[first:]

    def advance(self, n_steps: int) -> list[Event]:
        """Advance ``n_steps`` steps (a frame's worth, for a live loop); returns their events."""
        first = len(self.events)
        for _ in range(n_steps):
            self.step()
        return self.events[first:]

    def _drive(self) -> None:
        sim, attempt = self.sim, self.attempt
        _, _, truncated = sim.advance()
        attempt.run_steps += 1
        run_t = round(self.run_t, 6)
        for event in sim.events[self._engine_events_seen :]:
            # reaching and the time limit are the game's to decide (collecting, several goals)
            if event["type"] == "bump":
                attempt.bumps += 1
                # where it happened, for the pages' marks: the arm says where it touched
                x, y = (event["x"], event["y"]) if "x" in event else self.robot_pose[:2]
                self._emit("bump", attempt=attempt.number, item=self._item_of(event["item"]), run_t=run_t,
                           x=round(x, 4), y=round(y, 4))
            elif event["type"] == "output" and attempt.response_time_s is None:
                attempt.response_time_s = round(event["response_time_s"], 6)
                self._emit(
                    "response", attempt=attempt.number, response_time_s=attempt.response_time_s, run_t=run_t
                )
        self._engine_events_seen = len(sim.events)
        reached = sim.target_reached()
        if reached is not None:
            item_id = self._item_of(reached)
            left = [
                i
                for i, item in self.layout.items.items()
                if item.kind == "target" and i not in self._collected and i != item_id
            ]
            done = self.level.goal == "any" or not left
            attempt.reached.append({"item": item_id, "run_t": run_t})
            self._emit(
                "reached",
                attempt=attempt.number,
                item=item_id,
                run_t=run_t,
                targets_left=0 if done else len(left),
            )
            if done:
                attempt.goal_time_s = run_t
                self._end_attempt("reached")
                return
            self._collected.add(item_id)
            sim.remove_item(self._world_ids.pop(item_id))  # collected: off the floor until reset
        if truncated:
            self._emit("timeout", attempt=attempt.number, run_t=run_t)
            self._end_attempt("timeout")

    # ------------------------------------------------------------------ commands
    def apply(self, command: Mapping[str, Any] | Command) -> list[Event]:
        """Carry out one command now; returns the events it caused: its effect, a "refused" event
        if it cannot be done now (it changes nothing), or none if there is nothing to do (go while
        running, stop while not). A malformed command raises GameError and changes nothing."""
        if self.closed:
            raise SessionClosed("the session has ended")
        cmd = parse_command(command).resolved()
        first = len(self.events)
        try:
            getattr(self, f"_do_{cmd.key}")(cmd)
        except (LayoutError, Refused) as error:
            self._emit("refused", refused=cmd.to_json(), reason=str(error))
        produced = self.events[first:]
        entry = {"t": round(self.t, 6), **cmd.to_json()}
        self.applied.append(entry)
        if any("command" in event.data for event in produced):
            self.timeline.append(entry)
        return produced

    def place(self, kind: str, x: float, y: float, **size: float) -> list[Event]:
        return self.apply({"place": {"kind": kind, "x": x, "y": y, **size}})

    def move(self, item_id: int, x: float, y: float, angle_deg: float | None = None) -> list[Event]:
        move = {"id": item_id, "x": x, "y": y} | ({} if angle_deg is None else {"angle_deg": angle_deg})
        return self.apply({"move": move})

    def remove(self, item_id: int) -> list[Event]:
        return self.apply({"remove": {"id": item_id}})

    def go(self) -> list[Event]:
        return self.apply({"go": True})

    def stop(self) -> list[Event]:
        return self.apply({"stop": True})

    def reset(self) -> list[Event]:
        return self.apply({"reset": True})

    def set_profile(self, profile: str | Profile | Mapping[str, Any]) -> list[Event]:
        return self.apply({"profile": profile})

    def tune(self, **settings: Any) -> list[Event]:
        return self.apply({"tune": settings})

    def _robot_xy(self) -> tuple[float, float] | None:
        # ready: the robot stands on the start, which the layout always keeps clear
        if self.state == "ready":
            return None
        x, y, _ = self.robot_pose
        return (x, y)

    def _do_place(self, cmd: Command) -> None:
        item = cmd.place
        item_id = self.layout.place(item, self._robot_xy())
        self._add_to_world(item_id, item)
        self._emit("item_changed", change="placed", item=item_json(item_id, item), command=cmd.to_json())

    def _do_move(self, cmd: Command) -> None:
        move = cmd.move
        if move.id in self._collected:
            raise Refused(f"item {move.id} was collected; it comes back on reset")
        item = self.layout.move(move.id, move.x, move.y, move.angle_deg, self._robot_xy())
        angle = item.angle_deg if isinstance(item, BoxItem) else None
        self.sim.move_item(self._world_ids[move.id], item.x, item.y, angle)
        self._emit("item_changed", change="moved", item=item_json(move.id, item), command=cmd.to_json())

    def _do_remove(self, cmd: Command) -> None:
        item_id = cmd.remove.id
        item = self.layout.remove(item_id)
        if item_id in self._world_ids:
            self.sim.remove_item(self._world_ids.pop(item_id))
        self._collected.discard(item_id)
        self._emit("item_changed", change="removed", item=item_json(item_id, item), command=cmd.to_json())

    def _do_go(self, cmd: Command) -> None:
        if self.state == "running":
            return
        if self.state in ("reached", "timeout"):
            raise Refused("this run is over; reset to play again")
        resumed = self.attempt.started
        if not resumed:
            self.attempt.started_step = self._steps
        self.state = "running"
        self._emit("started", attempt=self.attempt.number, resumed=resumed, command=cmd.to_json())

    def _do_stop(self, cmd: Command) -> None:
        if self.state != "running":
            return
        self.state = "stopped"
        self._emit("stopped", attempt=self.attempt.number, run_t=round(self.run_t, 6), command=cmd.to_json())

    def _do_reset(self, cmd: Command) -> None:
        if self.state == "ready" and not self.attempt.started:
            return  # already waiting at the start
        if self.attempt.outcome is None:
            self._end_attempt("stopped")
        self._new_attempt()
        self._emit("reset", attempt=self.attempt.number, command=cmd.to_json())

    def _do_profile(self, cmd: Command) -> None:
        self._change_profile(cmd.profile, cmd)

    def _do_tune(self, cmd: Command) -> None:
        self._change_profile(cmd.tune.apply_to(self.profile), cmd)

    def _change_profile(self, profile: Profile, cmd: Command) -> None:
        self.profile = profile
        if self.state == "ready" and not self.attempt.started:
            self._build_engine()  # nothing has happened yet: start this attempt afresh with it
            deferred: list[str] = []
        else:
            # timing and cue shapes change live; sensor noise is drawn by objects made at reset
            self.sim.set_delays(visual_s=profile.visual_delay_s, proprio_s=profile.proprio_delay_s)
            self.sim.set_window(profile.window_s)
            deferred = []
            if isinstance(self.sim, Simulation):  # the arm's senses are van Beers', not the profile's cues
                self.sim.set_cues(profile.cues())
                deferred = ["noise"] if profile.noise.engine() != self.sim.config.noise else []
        self._emit(
            "profile_changed",
            profile=profile.label,
            settings=profile.model_dump(mode="json"),
            from_next_reset=deferred,
            command=cmd.to_json(),
        )

    # ------------------------------------------------------------------ attempts and the engine
    def _new_attempt(self) -> None:
        number = len(self.attempts) + 1
        self.attempts.append(Attempt(number=number, seed=attempt_seed(self.seed, number)))
        self.state = "ready"
        self._build_engine()

    def _build_engine(self) -> None:
        start = self.level.start
        if self.level.body == "arm":
            self.sim: Simulation | ArmSimulation = ArmSimulation(self.profile.arm_config(), self.level.time_limit_s)
        else:
            self.sim = Simulation(
                self.profile.sim_config(self.level.time_limit_s),
                Scene(bounds=self.level.arena.bounds, start=Start(start.x, start.y, start.heading_deg)),
                record=False,  # the session keeps its own trace, over all attempts
            )
        self.sim.reset(seed=self.attempt.seed)
        self._world_ids: dict[int, int] = {}  # item id -> the world's id, for items on the floor
        self._item_by_world: dict[int, int] = {}  # and back (kept for removed ones: late bumps)
        for item_id, item in self.layout.items.items():
            self._add_to_world(item_id, item)
        self._collected: set[int] = set()
        self._engine_events_seen = 0
        x, y, _ = self.robot_pose  # the arm's palm starts where its posture puts it
        self._trail = [(round(x, 4), round(y, 4))]

    def _add_to_world(self, item_id: int, item: TargetItem | BoxItem | CircleItem) -> None:
        sim = self.sim
        if isinstance(item, BoxItem):
            world_id = sim.add_box(item.x, item.y, item.width, item.height, item.angle_deg)
        elif isinstance(item, CircleItem):
            world_id = sim.add_circle(item.x, item.y, item.radius)
        else:
            world_id = sim.add_target(item.x, item.y, item.radius)
        self._world_ids[item_id] = world_id
        self._item_by_world[world_id] = item_id

    def _item_of(self, world_key: int | str) -> int | str:
        return world_key if world_key == "wall" else self._item_by_world[world_key]

    def _end_attempt(self, outcome: Outcome) -> None:
        self.attempt.outcome = outcome
        self.attempt.ended_step = self._steps
        if outcome != "stopped":
            self.state = outcome

    # ------------------------------------------------------------------ events and the trace
    def _emit(self, kind: str, **data: Any) -> Event:
        event = Event(seq=len(self.events), step=self._steps, t=round(self.t, 6), type=kind, data=data)
        self.events.append(event)
        if self.recorder is not None:
            self.recorder.record(event)
        return event

    def _record_row(self) -> None:
        x, y, heading = self.robot_pose
        self._rows.append((self.t, x, y, heading))
        self._u.append(self.sim.field_activation().astype(np.float32))
        decision = self.sim.decision_deg if self.attempt.started else None
        self._decision.append(math.nan if decision is None else decision)
        self._attempt_of_row.append(self.attempt.number)
        if isinstance(self.sim, ArmSimulation):
            self._joints.append(self.sim.joints)
        last = self._trail[-1]
        if math.hypot(x - last[0], y - last[1]) >= TRAIL_SPACING_M:
            self._trail.append((round(x, 4), round(y, 4)))

    # ------------------------------------------------------------------ live view
    def describe(self) -> dict[str, Any]:
        """What does not change from frame to frame: the level, the field's axis, dt."""
        return {
            "level": self.level.to_json(),
            "profile": self.profile.model_dump(mode="json"),
            "seed": self.seed,
            "dt_s": self.dt,
            "field_angles_deg": [float(a) for a in self.sim.space.angles_deg],
            "body": self.level.body,
            "max_items": {"targets": MAX_TARGETS, "obstacles": MAX_OBSTACLES},  # the pages need not try past them
            **({"arm": self.sim.describe_arm()} if isinstance(self.sim, ArmSimulation) else {}),
        }

    @property
    def trail(self) -> list[tuple[float, float]]:
        """The robot's path so far as rounded (x, y) points, one per 2 cm or so (read-only)."""
        return self._trail

    def snapshot(self, trail_from: int = 0, events_from: int | None = None) -> dict[str, Any]:
        """The state as compact JSON for one frame: the one builder of the live frame (the web
        server and the viser console send what this returns). A streaming client passes the
        trail length and event count it already has, and gets only what is new; by default the
        whole trail and the last few events.

        Built for 30 frames a second over many sessions: the field's arrays are rounded by
        numpy, and the parts that change only with an event (items, score, bumps, profile) are
        rebuilt only when the event count has moved."""
        x, y, heading = self.robot_pose
        view = self.sim.view()
        if len(self._trail) < trail_from:  # a reset started a new trail
            trail_from = 0
        events = self.events[events_from:] if events_from is not None else self.events[-RECENT_EVENTS:]
        decision = view.decision_deg
        # rounded in one pass, not three
        u, visual, proprio = np.round(np.stack((view.u, view.visual, view.proprio)), 3).tolist()
        return {
            "t": round(self.t, 4),
            "state": self.state,
            "closed": self.closed,
            "attempt": self.attempt.number,
            "run_t": round(self.run_t, 4),
            "robot": {"x": round(x, 4), "y": round(y, 4), "heading_deg": round(math.degrees(heading), 2)},
            "trail_from": trail_from,
            "trail": self._trail[trail_from:],
            "trail_total": len(self._trail),
            "field": {
                "u": u,
                "visual": visual,
                "proprio": proprio,
                "decision_deg": None if decision is None else round(float(decision), 2),
            },
            **({"arm": self.sim.arm_view()} if isinstance(self.sim, ArmSimulation) else {}),
            **self._event_parts(),
            "events": [event.to_json() for event in events],
            "events_total": len(self.events),
        }

    def _event_parts(self) -> dict[str, Any]:
        """The parts of a snapshot that only an event changes (every change of the items, the
        score or the profile is one), cached by the event count."""
        if self._parts_at != len(self.events):
            self._parts_at = len(self.events)
            self._parts = {
                "items": [{**item_json(i, item), "collected": i in self._collected} for i, item in self.layout.items.items()],
                "bumps": self.attempt.bumps,
                "score": self.score().to_json(),
                "profile": self.profile.label,
                "level": self.level.name,
            }
        return self._parts

    def ghost_view(self, trail_from: int = 0) -> dict[str, Any]:
        """What a live frame shows of this session run as a ghost beside another: its robot and
        its trail from ``trail_from``."""
        if len(self._trail) < trail_from:
            trail_from = 0
        x, y, heading = self.robot_pose
        return {
            "profile": self.profile.name,
            "state": self.state,
            "robot": {"x": round(x, 4), "y": round(y, 4), "heading_deg": round(math.degrees(heading), 2)},
            "trail_from": trail_from,
            "trail": self._trail[trail_from:],
            "trail_total": len(self._trail),
        }

    # ------------------------------------------------------------------ the end
    def close(self, why: EndReason = "ended") -> list[Event]:
        """End the session (idempotent): an "ended" event saying why, and the summary to the
        recorder."""
        if self.closed:
            return []
        if self.attempt.started and self.attempt.outcome is None:
            self._end_attempt("stopped")
        self.ended_because = why
        event = self._emit("ended", outcome=self.outcome(), stars=self.score().stars, why=why)
        self.closed = True
        self._final = self.result()  # a closed session changes no more: built once
        if self.recorder is not None:
            self.recorder.finish(self._final.summary())
        return [event]

    def result(self) -> PlayResult:
        if self._final is not None:
            return self._final
        events = [event.to_json() for event in self.events]
        return PlayResult(
            level=self.level,
            profile=self.initial_profile,
            seed=self.seed,
            dt=self.dt,
            steps=self._steps,
            outcome=self.outcome(),
            score=self.score(),
            attempts=[a.to_json(self.level, self.dt) for a in self.attempts],
            events=events,
            timeline=list(self.timeline),
            trajectory=np.array(self._rows),
            u=np.array(self._u),
            decision=np.array(self._decision),
            attempt_of_row=np.array(self._attempt_of_row),
            scene=self.layout.scene(without=frozenset(collected_on_the_way(events))),
            angles_deg=self.sim.space.angles_deg,
            ended_because=self.ended_because,
            profile_at_end=self.profile.label,
            joints=np.array(self._joints) if isinstance(self.sim, ArmSimulation) else None,
            arm=self.sim.describe_arm() if isinstance(self.sim, ArmSimulation) else None,
        )


def collected_on_the_way(events: list[dict[str, Any]]) -> list[int]:
    """The toys the last driven attempt collected before its goal (a "collect all" level): the
    pictures leave them out; the one that met the goal stays, where the path ends."""
    started = [e["attempt"] for e in events if e["type"] == "started"]
    if not started:
        return []
    return [e["item"] for e in events if e["type"] == "reached" and e["attempt"] == started[-1] and e["targets_left"] > 0]


@dataclass
class PlayResult:
    """Everything a finished (or running) session produced."""

    level: Level
    profile: Profile
    seed: int
    dt: float
    steps: int
    outcome: Outcome
    score: Score
    attempts: list[dict[str, Any]]
    events: list[dict[str, Any]]
    timeline: list[dict[str, Any]]
    trajectory: np.ndarray  # (steps + 1, 4): t, x, y, heading (rad)
    u: np.ndarray  # (steps + 1, 36)
    decision: np.ndarray
    attempt_of_row: np.ndarray
    scene: Scene  # the layout at the end
    angles_deg: np.ndarray
    ended_because: EndReason | None = None  # None: still running
    profile_at_end: str | None = None  # the profile's label at the end (a live change shows)
    # the arm's (a level whose body is the arm; None for the e-puck): its joint angles per row of
    # the trajectory, (steps + 1, 2): shoulder, elbow (rad), and its geometry (describe_arm)
    joints: np.ndarray | None = None
    arm: dict[str, Any] | None = None

    @property
    def collisions(self) -> int:
        return sum(1 for event in self.events if event["type"] == "bump")

    @property
    def time_to_target_s(self) -> float | None:
        """Driving time to the goal in the first attempt that met it."""
        return next((a["goal_time_s"] for a in self.attempts if a["goal_time_s"] is not None), None)

    @property
    def trajectory_sha256(self) -> str:
        return hashlib.sha256(np.ascontiguousarray(self.trajectory, dtype=np.float64).tobytes()).hexdigest()

    def path_length_m(self) -> float:
        xy = self.trajectory[:, 1:3]
        jumps = np.diff(self.attempt_of_row) != 0  # a reset teleports the robot: not travel
        steps = np.hypot(*np.diff(xy, axis=0).T)
        return float(steps[~jumps].sum())

    def summary(self) -> dict[str, Any]:
        """The session in a few numbers (what the records keep; no trajectory)."""
        response = next(
            (a["response_time_s"] for a in self.attempts if a["response_time_s"] is not None), None
        )
        return {
            "level": self.level.name,
            "profile": self.profile.name,
            "profile_at_end": self.profile_at_end or self.profile.label,
            "ended_because": self.ended_because,
            "seed": self.seed,
            "outcome": self.outcome,
            "stars": self.score.stars,
            "score": self.score.to_json(),
            "collisions": self.collisions,
            "time_to_target_s": self.time_to_target_s,
            "response_time_s": response,
            "attempts": self.attempts,
            "steps": self.steps,
            "duration_s": round(self.steps * self.dt, 6),
            "dt_s": self.dt,
            "path_length_m": round(self.path_length_m(), 5),
            "trajectory_sha256": self.trajectory_sha256,
        }

    def to_json(self) -> dict[str, Any]:
        """result.json: the summary, the events, the timeline and the trajectory."""
        return {
            **self.summary(),
            "events": self.events,
            "timeline": self.timeline,
            "trajectory_columns": ["t", "x", "y", "heading_deg"],
            "trajectory": [
                [round(float(t), 4), round(float(x), 6), round(float(y), 6), round(math.degrees(h), 4)]
                for t, x, y, h in self.trajectory
            ],
        }
