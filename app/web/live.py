"""Live play sessions, as the web process sees them: a registry of handles (``LiveSession``) to
sessions that step in the engine workers (``app.web.shards``), the watchers each one streams
to, and the path every command takes.

The event loop only routes. A command goes to its session's worker, which applies it and sends
back its events; they go to the record writer (``game.store.writer``), and only once they are
durable is the command acknowledged and the session let go on. If they cannot be written the
worker takes the command back and the client gets an error ("store unavailable"); the session is
flagged, not dropped, and recovers when the store does.

Watchers: each has a small bounded queue. Frames arrive encoded (one string per session per
tick, for all its watchers); the loop only ever ``put_nowait``s. When a queue is full its oldest
frame is dropped and the watcher *resyncs*: it skips deltas until the worker's next full frame.
Frames carry ``trail_from`` and events carry ``seq``, so a client that applies frames
idempotently never double-draws or misses a point.
"""

from __future__ import annotations

import asyncio
import json
import os
import secrets
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.web.shards import Shard, WorkerGone
from game.levels import Level
from game.play_settings import PlaySettings, SettingsChange
from game.profiles import Profile, profile_label
from game.store.writer import COMMAND_DEADLINE_S, EventWrite, FinishWrite, InterruptWrite, NotRecorded, RecordWriter, StoreCondition
from game.validation import GameError

FPS = 30
QUEUE_FRAMES = 3  # per watcher: enough to ride out jitter, small enough that a frame is never stale
FLOOD_COOLDOWN_S = 30.0  # a flooder's address may not reopen a socket to that session meanwhile
MAX_REPLIES = 64  # replies a client may leave unread before it is taken for one that does not read
CODE_ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"  # no 0/O, 1/I: codes get read aloud and typed
CONDITION_OK = StoreCondition()
IDLE_CHECK_S = 1.0  # how often sessions are checked for an idle end


@dataclass
class LivePlan:
    """A session plan as the web process follows it: its steps resolved at the start (so a
    level or profile edited meanwhile does not change a plan under way) and the step playing."""

    id: str
    levels: list[Level]  # each with its attempt length applied
    profiles: list[Profile]
    step: int = 1  # 1-based

    @property
    def steps(self) -> list[dict[str, Any]]:
        """What each step plays: {"level", "profile", "attempt_s"} (kept in every step's record)."""
        return [
            {"level": level.name, "profile": profile.label, "attempt_s": level.time_limit_s}
            for level, profile in zip(self.levels, self.profiles, strict=True)
        ]

    @property
    def has_next(self) -> bool:
        return self.step < len(self.levels)

    def following(self) -> LivePlan:
        return LivePlan(self.id, self.levels, self.profiles, self.step + 1)

    @property
    def level(self) -> Level:
        return self.levels[self.step - 1]

    @property
    def profile(self) -> Profile:
        return self.profiles[self.step - 1]

    def to_json(self) -> dict[str, Any]:
        return {**self.brief(), "id": self.id, "steps": self.steps}

    def brief(self) -> dict[str, int]:
        return {"step": self.step, "of": len(self.levels)}


class Refused(Exception):
    """A request the server will not carry out now (a limit, a wrong state); the message says why."""

    def __init__(self, message: str, status: int = 409, **extra: object) -> None:
        super().__init__(message)
        self.status = status
        self.extra = extra  # more for the reply (the live sessions in the way, ...)


@dataclass(frozen=True)
class Limits:
    """What one server allows. Each is answered with a clear refusal when reached."""

    max_live_sessions: int = 300
    max_live_per_therapist: int = 20
    max_play_sockets_per_session: int = 8  # play-code sockets; the owner's are counted apart
    max_owner_sockets_per_session: int = 4
    max_message_bytes: int = 4096
    commands_per_second: float = 20.0  # per session, shared by its sockets and REST
    command_burst: int = 20
    strikes_before_disconnect: int = 40  # commands over the budget within 10 s before a socket is closed

    def to_json(self) -> dict[str, Any]:
        return {
            "max_live_sessions": self.max_live_sessions,
            "max_live_per_therapist": self.max_live_per_therapist,
            "max_play_sockets_per_session": self.max_play_sockets_per_session,
            "max_owner_sockets_per_session": self.max_owner_sockets_per_session,
            "max_message_bytes": self.max_message_bytes,
            "commands_per_second": self.commands_per_second,
            "command_burst": self.command_burst,
        }


class RateLimiter:
    """A token bucket: ``rate`` commands a second on average, ``burst`` at once."""

    def __init__(self, rate: float, burst: int) -> None:
        self.rate, self.burst = rate, float(burst)
        self.tokens = float(burst)
        self.last = time.monotonic()

    def allow(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


CLOSED_REASONS = {
    "ended": "the session has ended",
    "abandoned": "nobody played for a while, so the session ended itself",
    "next": "the plan moved on to its next level",
    "server": "the server is shutting down",
}


def closed_message(why: str) -> str:
    """The one builder of a socket's last message: why its session closed."""
    return json.dumps({"type": "closed", "reason": CLOSED_REASONS.get(why, "the session has ended"), "why": why})


class Watcher:
    """One client's view of a live session: its bounded queue of encoded frames, and its replies
    (to its own commands), which go out before frames. The loop and the socket's reader only
    ever put; the socket's sender takes."""

    def __init__(self, live: LiveSession, role: str) -> None:
        self.live = live
        self.role = role  # "owner" or "play"
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize=QUEUE_FRAMES)
        self.replies: deque[str] = deque()
        # a command of this client's is being handled: the sender waits for its reply before it
        # closes (a plan's "next" ends the session before its ack is made)
        self.answering = False
        self._wake = asyncio.Event()
        self.resync = True  # the first frame is always a full one
        self.dropped = 0

    def offer(self, frame: str) -> None:
        """Called by the loop: never blocks; a full queue loses its oldest frame and the watcher
        waits for a full one."""
        if self.resync:
            return
        if self.queue.full():
            try:
                self.queue.get_nowait()
            except asyncio.QueueEmpty:
                pass
            self.dropped += 1
            self.resync = True
            self.live.want_full()
            return
        self.queue.put_nowait(frame)
        self._wake.set()

    def offer_full(self, frame: str) -> None:
        if self.resync:
            self.resync = False
            while not self.queue.empty():
                self.queue.get_nowait()
            self.queue.put_nowait(frame)
            self._wake.set()

    def offer_last(self, frame: str) -> None:
        """The session's last frame (it has ended): always delivered."""
        self.resync = False
        if self.queue.full():
            self.queue.get_nowait()
        self.queue.put_nowait(frame)
        self._wake.set()

    def reply(self, text: str) -> bool:
        """Queue a reply; False when the client has left MAX_REPLIES unread (it does not read)."""
        if len(self.replies) >= MAX_REPLIES:
            return False
        self.replies.append(text)
        self._wake.set()
        return True

    async def next_message(self) -> str:
        """The next thing to send: a reply if one waits, else a frame."""
        while True:
            if self.replies:
                return self.replies.popleft()
            if not self.queue.empty():
                return self.queue.get_nowait()
            self._wake.clear()
            await self._wake.wait()

    async def next_frame(self) -> str:
        while True:
            message = await self.next_message()
            if message.startswith('{"type":"frame"') or message.startswith('{"type":"error"'):
                return message


class FrameSink:
    """A consumer of one session's frames on another thread (the viser console): it keeps the
    newest frames in a bounded deque; a gap asks for a full frame."""

    def __init__(self, live: LiveSession, keep: int = 64) -> None:
        self.live = live
        self.frames: deque[str] = deque(maxlen=keep)
        self.resync = True
        self.role = "console"

    def offer(self, frame: str) -> None:
        if self.resync:
            return
        if len(self.frames) == self.frames.maxlen:
            self.frames.clear()
            self.resync = True
            self.live.want_full()
            return
        self.frames.append(frame)

    def offer_full(self, frame: str) -> None:
        if self.resync:
            self.resync = False
            self.frames.clear()
            self.frames.append(frame)

    def offer_last(self, frame: str) -> None:
        self.resync = False
        self.frames.append(frame)

    def take(self) -> list[str]:
        frames = []
        while self.frames:
            frames.append(self.frames.popleft())
        return frames


@dataclass
class LiveSession:
    """The web process's handle to one live session (the session itself is in a worker)."""

    id: int
    code: str
    owner: str | None  # the therapist's username
    child: str | None  # the child's code
    shard: Shard
    described: dict[str, Any]  # the level, the field's axis, the profile, dt: the hello, kept
    # up to date from the commands' events (every profile change is one), so no socket has to
    # ask the worker for it
    recorded: bool
    limits: Limits
    started: float = field(default_factory=time.time)
    state: str = "ready"
    closed: bool = False
    closed_told: bool = False  # its watchers were sent "closed" already (end_all, records away)
    ghost: str | None = None
    settings: PlaySettings = field(default_factory=PlaySettings)
    plan: LivePlan | None = None
    ended_because: str | None = None
    moving_on: bool = False  # a plan's next step is being started: a second "next" is refused
    owner_watched_at: float = 0.0  # monotonic time the latest owner socket opened (the console follows it)
    last_activity: float = field(default_factory=time.monotonic)  # a command, a child's socket, driving
    watchers: set[Watcher | FrameSink] = field(default_factory=set)
    budget: RateLimiter | None = None
    command_lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    _full_wanted: bool = False

    def __post_init__(self) -> None:
        self.budget = RateLimiter(self.limits.commands_per_second, self.limits.command_burst)

    @property
    def profile(self) -> str:
        """The profile's label ("custom (from typical)" after a live change)."""
        profile = self.described["profile"]
        return profile_label(profile["name"], profile.get("based_on"))

    @property
    def attempt_s(self) -> float:
        return float(self.described["level"]["time_limit_s"])

    def for_child(self) -> dict[str, Any]:
        """What the child's page gets beside the level, in the play info and the socket's hello."""
        return {
            "settings": self.settings.model_dump(),
            "attempt_s": self.attempt_s,
            "plan": None if self.plan is None else self.plan.brief(),
        }

    def tell(self, message: dict[str, Any], to_child: dict[str, Any] | None = None) -> None:
        """A message to every socket watching (settings changed, a plan moving on); a child's
        socket gets ``to_child`` instead where given."""
        text = json.dumps(message, separators=(",", ":"))
        child_text = text if to_child is None else json.dumps(to_child, separators=(",", ":"))
        for watcher in list(self.watchers):
            if isinstance(watcher, Watcher):
                watcher.reply(child_text if watcher.role == "play" else text)

    @property
    def level_name(self) -> str:
        return self.described["level"]["name"]

    def want_full(self) -> None:
        if not self._full_wanted and not self.closed:
            self._full_wanted = True
            try:
                self.shard.send(("full", self.id))
            except WorkerGone:
                pass

    def deliver(self, owner: str | None, play: str | None) -> None:
        for watcher in list(self.watchers):
            frame = play if watcher.role == "play" else owner
            if frame is not None:
                watcher.offer(frame)

    def deliver_full(self, owner: str | None, play: str | None) -> None:
        self._full_wanted = False
        for watcher in list(self.watchers):
            frame = play if watcher.role == "play" else owner
            if frame is not None:
                watcher.offer_full(frame)
        if any(watcher.resync for watcher in self.watchers):  # one of a role not built this time
            self.want_full()

    def deliver_last(self, owner: str | None, play: str | None) -> None:
        for watcher in list(self.watchers):
            frame = play if watcher.role == "play" else owner
            if frame is not None:
                watcher.offer_last(frame)

    def audience_changed(self) -> None:
        """Tell the worker which roles watch, so it builds a frame for each and no other."""
        roles = sorted({"owner" if w.role == "console" else w.role for w in self.watchers})
        try:
            self.shard.send(("audience", self.id, roles))
        except WorkerGone:
            pass

    def update(self, info: dict[str, Any]) -> None:
        self.state, self.closed, self.ghost = info["state"], info["closed"], info["ghost"]

    def info(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "code": self.code,
            "child": self.child,
            "level": self.level_name,
            "profile": self.profile,
            "state": self.state,
            "closed": self.closed,
            "watchers": sum(1 for w in self.watchers if w.role != "console"),
            "ghost": self.ghost,
            "started": self.started,
            "settings": self.settings.model_dump(),
            "attempt_s": self.attempt_s,
            "plan": None if self.plan is None else self.plan.to_json(),
        }


class LiveSessions:
    """Every live session of this server, the engine workers that step them, and the writer that
    records them (see the module's docstring)."""

    def __init__(self, limits: Limits | None = None, *, engine_workers: int | None = None, fps: float = FPS) -> None:
        self.limits = limits or Limits()
        self.fps = fps
        self.engine_workers = (os.cpu_count() or 1) if engine_workers is None else engine_workers
        self.shards: list[Shard] = []
        self.writer: RecordWriter | None = None
        self.condition: StoreCondition = CONDITION_OK
        self.not_recorded_at_end = 0  # sessions end_all could not record as ended (the store away)
        self.restarts = 0
        self.on_condition: list[Callable[[StoreCondition], None]] = []
        self._by_id: dict[int, LiveSession] = {}
        self._by_code: dict[str, LiveSession] = {}
        self._ended: dict[int, LiveSession] = {}  # ended, their last frame still to come
        self._flooders: dict[tuple[str, int], float] = {}  # (address, session) -> refused until
        self._next_local_id = -1  # sessions without a database record get negative ids
        self._loop: asyncio.AbstractEventLoop | None = None
        self._idle_task: asyncio.Task | None = None

    # ------------------------------------------------------------------ lifecycle
    def open(self, writer: RecordWriter | None) -> None:
        """Start the engine workers (on the running loop) and attach the record writer."""
        self._loop = asyncio.get_running_loop()
        self.writer = writer
        if writer is not None:
            writer.on_change = lambda condition: self._call(self._condition_changed, condition)
        count = max(self.engine_workers, 1)
        self.shards = [self._new_shard(index) for index in range(count)]
        self._idle_task = self._loop.create_task(self._end_idle_sessions())

    async def _end_idle_sessions(self) -> None:
        """Nothing stays running forever: a session nobody has played for its idle time (no
        command, no driving, no child's page opening) ends itself as abandoned."""
        while True:
            await asyncio.sleep(IDLE_CHECK_S)
            now = time.monotonic()
            for live in self.all():
                if live.state == "running":
                    live.last_activity = now
                elif now - live.last_activity > live.settings.idle_s and not live.closed:
                    try:
                        await self.end(live.id, why="abandoned")
                    except Exception:  # the store away: tried again on the next round
                        live.last_activity = now - live.settings.idle_s + 5.0

    def _new_shard(self, index: int) -> Shard:
        assert self._loop is not None
        shard = Shard(
            index, self._loop, process=self.engine_workers > 0, fps=self.fps,
            on_tick=self._on_tick, on_records=self._on_records, on_lost=self._on_lost,
        )
        if not self.condition.ok:
            shard.send(("store", self.condition.to_json()))
        return shard

    async def close(self) -> None:
        """End every live session (each is recorded as ended), then stop the workers."""
        if self._idle_task is not None:
            self._idle_task.cancel()
        await self.end_all()
        for shard in self.shards:
            await asyncio.to_thread(shard.stop)
        self.shards = []

    def _call(self, function: Callable, *args: Any) -> None:
        if self._loop is not None:
            try:
                self._loop.call_soon_threadsafe(function, *args)
            except RuntimeError:
                pass

    # ------------------------------------------------------------------ the registry
    def check_room(self, owner: str | None = None, replacing: int | None = None) -> None:
        """Refuse (503) when the server, or this therapist, already runs the limit of live sessions;
        ``replacing``: a session that ends once the new one runs (a plan moving on), not counted."""
        running = [live for live in self._by_id.values() if live.id != replacing]
        if len(running) >= self.limits.max_live_sessions:
            raise Refused(f"this server already runs {self.limits.max_live_sessions} live sessions (its limit); end one first", status=503)
        if owner is not None:
            mine = sum(1 for live in running if live.owner == owner)
            if mine >= self.limits.max_live_per_therapist:
                raise Refused(f"you already run {self.limits.max_live_per_therapist} live sessions (the limit per therapist); end one first", status=429)

    async def start(
        self,
        level: Level,
        profile: Profile,
        seed: int = 0,
        *,
        session_id: int | None = None,
        owner: str | None = None,
        child: str | None = None,
        settings: PlaySettings | None = None,
        plan: LivePlan | None = None,
        code: str | None = None,
        replacing: int | None = None,
    ) -> LiveSession:
        """Start a session on the least loaded worker. With ``session_id`` (its record's id) its
        events are recorded; without, it gets a negative id and nothing is written.
        ``replacing``: see ``check_room``."""
        self.check_room(owner, replacing)
        recorded = session_id is not None
        if session_id is None:
            session_id, self._next_local_id = self._next_local_id, self._next_local_id - 1
        shard = min((s for s in self.shards if s.alive), key=lambda s: len(s.sessions), default=None)
        if shard is None:
            raise Refused("no engine worker is running; try again in a moment", status=503)
        shard.sessions.add(session_id)
        try:
            described = await shard.request("start", session_id, level.to_json(), profile.model_dump(mode="json"), seed)
        except Exception:
            shard.sessions.discard(session_id)
            raise
        live = LiveSession(session_id, code or self._new_code(), owner, child, shard, described, recorded, self.limits)
        live.settings = settings or PlaySettings()
        live.plan = plan
        self._by_id[session_id] = live
        self._by_code[live.code] = live
        return live

    def _new_code(self) -> str:
        while True:
            code = "".join(secrets.choice(CODE_ALPHABET) for _ in range(8))
            if code not in self._by_code:
                return code

    def get(self, session_id: int) -> LiveSession | None:
        return self._by_id.get(session_id)

    def by_code(self, code: str) -> LiveSession | None:
        return self._by_code.get(code.upper()) if code else None

    def all(self) -> list[LiveSession]:
        return list(self._by_id.values())

    def _drop(self, live: LiveSession) -> None:
        if self._by_id.get(live.id) is live:
            del self._by_id[live.id]
        if self._by_code.get(live.code) is live:
            del self._by_code[live.code]
        live.shard.sessions.discard(live.id)

    # ------------------------------------------------------------------ commands
    def check_store(self) -> None:
        """NotRecorded (-> 503 / an error frame) while records cannot be written: no command is
        sent to a worker then, so none can be applied without its record."""
        if not self.condition.ok:
            raise NotRecorded(self.condition)

    async def command(self, live: LiveSession, data: Any, *, child: bool = False) -> list[dict[str, Any]]:
        """Apply one command; returns its events as JSON once they are durable. GameError: a
        malformed command (nothing changed); NotRecorded: the store could not take its events
        (nothing changed); WorkerGone: the session's worker has stopped."""
        if live.recorded:
            self.check_store()
        live.last_activity = time.monotonic()
        async with live.command_lock:  # one command of a session in flight at a time
            payload = await live.shard.request("command", live.id, data, child)
            await self._make_durable(live, [EventWrite(live.id, event) for event in payload["records"]])
            live.update(payload["info"])
            for event in payload["events"]:  # the hello's profile follows every change
                if event["type"] == "profile_changed":
                    live.described = {**live.described, "profile": event["settings"]}
            return payload["events"]

    async def budgeted_command(self, live: LiveSession, data: Any) -> list[dict[str, Any]]:
        """``command`` for a client without a socket of its own (the viser console): it spends
        the session's budget like the sockets and REST (Refused past it), checked here on the
        loop (the budget is not thread-safe)."""
        if not live.budget.allow():
            raise Refused(f"too many commands (at most {self.limits.commands_per_second:g} a second for this session)", status=429)
        return await self.command(live, data)

    async def _make_durable(self, live: LiveSession, writes: list) -> None:
        """Write a pending command's records, then tell the worker whether it stands."""
        if not writes:
            return
        if not live.recorded or self.writer is None:
            live.shard.send(("resolve", live.id, True))
            return
        try:
            future = self.writer.submit(writes, deadline_s=COMMAND_DEADLINE_S)
            await asyncio.wrap_future(future)
        except NotRecorded:
            live.shard.send(("resolve", live.id, False))  # the writer has said why (on_change)
            raise
        live.shard.send(("resolve", live.id, True))

    async def set_ghost(self, live: LiveSession, profile: Profile | None) -> None:
        info = await live.shard.request("ghost", live.id, None if profile is None else profile.model_dump(mode="json"))
        live.update(info)

    async def ask(self, live: LiveSession, what: str) -> Any:
        """``describe`` (the hello), ``snapshot`` (a full frame's body), ``result`` (a
        PlayResult so far) or ``layout`` (the level with the current items) from the session's
        worker."""
        return await live.shard.request("get", live.id, what)

    def change_settings(self, live: LiveSession, change: SettingsChange) -> PlaySettings:
        """The child's page settings, changed live; every socket watching is told."""
        live.settings = live.settings.updated(change)
        live.tell({"type": "settings", "settings": live.settings.model_dump()})
        return live.settings

    async def end(self, session_id: int, why: str = "ended") -> dict[str, Any] | None:
        """Close a live session (``why``: ended, abandoned, next, server): its "ended" event
        and summary are made durable, then it leaves the registry. Returns the summary (None: no
        such session)."""
        live = self._by_id.get(session_id)
        if live is None:
            return None
        if live.recorded:
            self.check_store()
        async with live.command_lock:
            payload = await live.shard.request("end", live.id, why)
            writes = [EventWrite(live.id, event) for event in payload["records"]]
            writes.append(FinishWrite(live.id, payload["summary"]))
            await self._make_durable(live, writes)
            live.closed = True
            live.ended_because = why
            self._ended[live.id] = live
            self._drop(live)
            return payload["summary"]

    async def end_all(self) -> int:
        """End every live session; one that cannot end (the store away, its worker gone) is
        dropped, and the next start marks its record interrupted. Returns how many there were."""
        lives = self.all()
        for live in lives:
            try:
                await self.end(live.id, why="server")
            except Exception:
                # its watchers are still told the server is stopping; its record is not ended
                live.closed, live.ended_because, live.closed_told = True, "server", True
                for watcher in list(live.watchers):
                    if isinstance(watcher, Watcher):
                        watcher.reply(closed_message("server"))
                self.not_recorded_at_end += 1
                self._drop(live)
        return len(lives)

    # ------------------------------------------------------------------ floods
    def flooded(self, address: str | None, session_id: int) -> None:
        """A socket from ``address`` was closed for flooding ``session_id``: its new sockets to
        that session are refused for FLOOD_COOLDOWN_S (others from the address are not)."""
        now = time.monotonic()
        self._flooders = {key: until for key, until in self._flooders.items() if until > now}
        self._flooders[(address or "?", session_id)] = now + FLOOD_COOLDOWN_S

    def cooling(self, address: str | None, session_id: int) -> float:
        """Seconds until ``address`` may open a socket to ``session_id`` again (0: now)."""
        until = self._flooders.get((address or "?", session_id))
        return 0.0 if until is None else max(until - time.monotonic(), 0.0)

    # ------------------------------------------------------------------ watchers
    def watch(self, live: LiveSession, role: str) -> Watcher:
        """A watcher for ``role`` "owner" (the therapist's own sockets: their places are kept
        apart, so play codes can never take them) or "play"."""
        if role == "owner":
            limit, what = self.limits.max_owner_sockets_per_session, "of your own sockets"
        else:
            limit, what = self.limits.max_play_sockets_per_session, "play-code sockets"
        if sum(1 for w in live.watchers if w.role == role) >= limit:
            raise Refused(f"this session already has {limit} {what} (the limit)", status=503)
        watcher = Watcher(live, role)
        if role == "owner":
            live.owner_watched_at = time.monotonic()
        else:
            live.last_activity = time.monotonic()
        live.watchers.add(watcher)
        live.audience_changed()
        live.want_full()
        return watcher

    def sink(self, live: LiveSession) -> FrameSink:
        sink = FrameSink(live)
        self._call(self._add_sink, live, sink)
        return sink

    def _add_sink(self, live: LiveSession, sink: FrameSink) -> None:
        live.watchers.add(sink)
        live.audience_changed()
        live.want_full()

    def unwatch(self, watcher: Watcher | FrameSink) -> None:
        live = watcher.live
        live.watchers.discard(watcher)
        if not live.closed:
            live.audience_changed()

    def remove_sink(self, sink: FrameSink) -> None:
        self._call(self.unwatch, sink)

    # ------------------------------------------------------------------ from the workers
    def _on_tick(self, shard: Shard, frames: list, fulls: list) -> None:
        by_id = self._by_id
        for sid, owner, play, state, closed in frames:
            live = by_id.get(sid) or self._ended.get(sid)
            if live is None:
                continue
            live.state = state
            if closed and live.closed:  # the last frame of an ended session
                self._ended.pop(sid, None)
                live.deliver_last(owner, play)
            elif (owner or play or "").startswith('{"type":"error"'):  # its step failed: the worker closed it
                live.closed = True
                live.deliver_last(owner, play)
                self._drop(live)
            else:
                live.deliver(owner, play)
        for sid, owner, play in fulls:
            live = by_id.get(sid)
            if live is not None:
                live.deliver_full(owner, play)

    def _on_records(self, records: list) -> None:
        """From a shard's reader thread: stepping's records, to the writer in order."""
        writer = self.writer
        if writer is None:
            return
        writes: list = []
        for sid, events, summary in records:
            if sid < 0:
                continue
            writes.extend(EventWrite(sid, event) for event in events)
            if summary is not None:
                writes.append(FinishWrite(sid, summary))
        if writes:
            writer.submit(writes)

    def _on_lost(self, shard: Shard) -> None:
        """A worker died: its sessions' records are durable up to their last event; they are
        marked interrupted, their watchers told, and a new worker takes the place."""
        lost = [live for live in self._by_id.values() if live.shard is shard]
        reason = f"engine worker {shard.index} (pid {shard.pid}) stopped"
        if self.writer is not None:
            writes = [InterruptWrite(live.id, reason) for live in lost if live.recorded]
            if writes:
                self.writer.submit(writes)
        message = '{"type":"error","error":"the engine running this session stopped; all it recorded is kept, and the session is marked interrupted (at the next start if the records cannot be written now)","closed":true}'
        for live in lost:
            live.closed = True
            live.state = "interrupted"
            live.deliver_last(message, message)
            self._drop(live)
        if shard in self.shards and not shard.stopping:
            self.restarts += 1
            self.shards[self.shards.index(shard)] = self._new_shard(shard.index)

    def _condition_changed(self, condition: StoreCondition) -> None:
        if condition.kind == self.condition.kind:
            return
        self.condition = condition
        for shard in self.shards:
            try:
                shard.send(("store", condition.to_json()))
            except WorkerGone:
                pass
        for listener in list(self.on_condition):
            listener(condition)
