"""An engine worker: the process that owns one shard of the live sessions. It steps them in real
time, builds each one's frame once a tick (``PlaySession.snapshot``, encoded once by msgspec)
and sends the tick's frames to the web process in one message. The web process only routes:
commands in, frames and records out (``app.web.shards``).

Nothing here touches the database. A session's events leave with the tick (stepping) or with
the command's reply (commands); a command stays *pending* until the web process says its events
are durable: on "resolve ok" it stands, on "resolve failed" the session is rebuilt without it
(``game.replay.rebuild``: the engine is deterministic, so that is exact). A pending session is
not stepped. While the store cannot be written (``store`` message) no session is stepped, so
nothing happens that could not be recorded; frames keep coming so every watcher sees why.

Messages (tuples, over a multiprocessing Pipe), web -> worker:
  ("start", req, sid, level, profile, seed)        ("command", req, sid, data, child)
  ("resolve", sid, ok)     ("ghost", req, sid, profile | None)     ("get", req, sid, what)
  ("end", req, sid, why)   ("full", sid)     ("audience", sid, roles)     ("store", condition)
  ("stop",)
worker -> web:
  ("tick", [(sid, owner_frame, play_frame, state, closed)], [(sid, owner_full, play_full)],
   [(sid, [Event], summary | None)])      (a frame is None when nobody of that role watches)
  ("reply", req, ok, payload)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any, Mapping

import msgspec

from game.commands import parse_command
from game.levels import parse_level
from game.profiles import Profile, parse_profile
from game.replay import rebuild
from game.session import Event, PlaySession
from game.validation import GameError

FPS = 30
MAX_STEPS_PER_TICK = 10
CATCH_UP_TICKS = 5  # a tick that ran late is made up at once unless this far behind
LAYOUT_KEYS = ("place", "move", "remove", "go", "stop", "reset")  # what a child (and a ghost) gets
CHILD_HIDDEN_EVENTS = ("profile_changed",)  # the settings are the therapist's business


def child_description(described: dict[str, Any]) -> dict[str, Any]:
    """The hello a play code gets: the level without its description (a therapist's notes), the
    field's axis and dt (and, for the arm at a table, its segments and field axes); no profile."""
    level = {key: value for key, value in described["level"].items() if key != "description"}
    hello = {"level": level, "field_angles_deg": described["field_angles_deg"], "dt_s": described["dt_s"], "max_items": described["max_items"]}
    if "arm" in described:
        hello["arm"] = described["arm"]
    return hello
_ENCODE = msgspec.json.Encoder().encode


class Outbox:
    """The recorder of a session in a worker: it keeps what the session reports until the worker
    sends it on (the web process's writer makes it durable)."""

    def __init__(self) -> None:
        self.events: list[Event] = []
        self.summary: dict[str, Any] | None = None

    def record(self, event: Event) -> None:
        self.events.append(event)

    def finish(self, summary: dict[str, Any]) -> None:
        self.summary = summary

    def take(self) -> tuple[list[Event], dict[str, Any] | None]:
        events, summary = self.events, self.summary
        self.events, self.summary = [], None
        return events, summary


@dataclass
class Pending:
    """What a command in flight would be taken back to: how many commands the session (and its
    ghost) had been given (``PlaySession.applied``)."""

    applied: int
    ghost_applied: int | None
    ghost_ids: dict[int, int]
    ending: bool = False


@dataclass
class Game:
    """One live session in a worker: the child's session, its ghost, and the frame cursors."""

    id: int
    session: PlaySession
    outbox: Outbox
    ghost: PlaySession | None = None
    ghost_ids: dict[int, int] = field(default_factory=dict)
    pending: Pending | None = None
    # the frame's data as it stood before the pending command (``hold``), and whether it was sent
    held: dict[str, Any] | None = None
    held_sent: bool = False
    frame_no: int = 0
    carry: float = 0.0
    trail_cursor: int = 0
    events_cursor: int = 0
    ghost_cursor: int = 0
    audience: frozenset[str] = frozenset()  # the roles watching: a frame is built for each
    idle: dict[str, tuple[tuple, str]] = field(default_factory=dict)
    delta_at: int = -1
    delta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # each session starts at its own phase of the step grid, so the ticks that take two
        # steps are spread over the sessions
        self.carry = (self.id * 0.6180339887) % 1.0

    # ------------------------------------------------------------------ commands
    def command(self, data: Any, child: bool) -> list[dict[str, Any]]:
        """Apply one command (pending until resolved); its events as JSON. A malformed command
        raises GameError and changes nothing; a child may only touch the layout and go/stop/reset."""
        if isinstance(data, Mapping) and child and any(key not in LAYOUT_KEYS for key in data):
            extra = next(key for key in data if key not in LAYOUT_KEYS)
            raise GameError(f"command.{extra}: not allowed from the play page (allowed: {', '.join(LAYOUT_KEYS)})")
        command = parse_command(data)
        self.hold()
        try:
            events = self.session.apply(command)
        except GameError:
            self.pending = self.held = None
            raise
        if self.ghost is not None and command.key in LAYOUT_KEYS:
            self._mirror(command, events)
        return [event.to_json() for event in events]

    def _mirror(self, command: Any, events: list[Event]) -> None:
        """The ghost plays the same layout and commands; item ids are translated, since the ghost
        numbers its own items."""
        assert self.ghost is not None
        key = command.key
        try:
            if key == "place":
                placed = [e for e in events if e.type == "item_changed"]
                if placed:
                    done = [e for e in self.ghost.apply(command) if e.type == "item_changed"]
                    if done:
                        self.ghost_ids[placed[0].data["item"]["id"]] = done[0].data["item"]["id"]
            elif key in ("move", "remove"):
                part = getattr(command, key)
                ghost_id = self.ghost_ids.get(part.id)
                if ghost_id is not None:
                    self.ghost.apply({key: {**part.model_dump(exclude_none=True), "id": ghost_id}})
                    if key == "remove":
                        self.ghost_ids.pop(part.id, None)
            elif key == "go" and self.ghost.state in ("reached", "timeout"):
                pass  # the ghost has finished its run; it waits for a reset like the child's
            else:
                self.ghost.apply(command)
        except GameError:
            pass  # the ghost's robot stands elsewhere: what it cannot take stays out of its world

    def hold(self, ending: bool = False) -> None:
        """A command is about to change the session: it is pending from now until the web process
        says its records are durable, and until then the frames show the session as it stands now
        (with ``pending`` set). Shown at once, a command taken back made an item jump there and
        back, and its event's seq, shown, was the next real event's too: the pages, which drop a
        seq they have seen, kept the phantom and never showed the real one."""
        session, ghost = self.session, self.ghost
        self.pending = Pending(len(session.applied), None if ghost is None else len(ghost.applied), dict(self.ghost_ids), ending=ending)
        held = session.snapshot(trail_from=self.trail_cursor, events_from=self.events_cursor)
        held["ghost"] = None if ghost is None else ghost.ghost_view(self.ghost_cursor)
        self.held, self.held_sent = held, False

    def resolve(self, ok: bool) -> None:
        """The web process's word on the pending command: durable (it stands) or not (taken back)."""
        pending, self.pending, self.held = self.pending, None, None
        if pending is None or ok:
            return
        self.session = rebuild(self.session, pending.applied)
        if self.ghost is not None and pending.ghost_applied is not None:
            self.ghost = rebuild(self.ghost, pending.ghost_applied)
        self.ghost_ids = pending.ghost_ids
        self.outbox.take()  # what the rebuild recorded is not news
        self.idle.clear()

    def set_ghost(self, profile: Profile | None) -> None:
        """Run a second robot with ``profile`` on the same level, seed and current layout
        (None removes it). It starts at the start, driving if the live robot drives."""
        if profile is None:
            self.ghost = None
            return
        session = self.session
        items = list(session.layout.items.items())
        ghost = PlaySession(session.layout.as_level(session.level), profile, session.seed)
        self.ghost_ids = {live_id: index + 1 for index, (live_id, _) in enumerate(items)}
        if session.state == "running":
            ghost.go()
        self.ghost = ghost
        self.ghost_cursor = 0

    # ------------------------------------------------------------------ stepping and frames
    def tick(self, steps: int, store_ok: bool) -> None:
        """Advance ``steps``, only while the robot drives (a waiting session costs nothing and
        grows no trail), no command is pending and the store can be written."""
        if self.session.closed or self.pending is not None or not store_ok:
            return
        for _ in range(steps):
            driving = self.session.state == "running"
            ghost_driving = self.ghost is not None and self.ghost.state == "running"
            if not driving and not ghost_driving:
                break
            if driving:
                self.session.step()
            if ghost_driving:
                self.ghost.step()

    def frame(self, full: bool, store: dict[str, Any], role: str) -> str:
        """This tick's frame as JSON text for ``role`` ("owner": the therapist's sockets and
        console; "play": a play code's, which gets only what the child's page draws):
        ``PlaySession.snapshot`` (new trail and events only, unless ``full``) with the ghost's
        view, encoded once for all watchers of that role; a header with the values that change
        every frame is spliced in front. An idle session reuses its body."""
        session, ghost = self.session, self.ghost
        if full:
            body = _ENCODE(self._for(role, self._body(True, store))).decode()
        else:
            key = (session.steps, len(session.events), session.closed, session.state, id(ghost), ghost.steps if ghost else None, store["kind"], self.pending is None)
            cached = self.idle.get(role)
            if cached is not None and cached[0] == key:
                body = cached[1]
            else:
                data = self._delta(store)
                body = _ENCODE(self._for(role, data)).decode()
                quiet = not data["trail"] and not data["events"] and (data["ghost"] is None or not data["ghost"]["trail"])
                if quiet:
                    self.idle[role] = (key, body)
                else:
                    self.idle.pop(role, None)
        header = f'{{"type":"frame","session":{self.id},"frame":{self.frame_no},"sent_at":{time.time()!r},"full":{"true" if full else "false"},'
        return header + body[1:]

    def _delta(self, store: dict[str, Any]) -> dict[str, Any]:
        """This tick's delta, built once for every role (the cursors move once a tick)."""
        if self.delta_at != self.frame_no:
            self.delta_at = self.frame_no
            self.delta = self._body(False, store)
        return self.delta

    @staticmethod
    def _for(role: str, body: dict[str, Any]) -> dict[str, Any]:
        """What ``role`` may see: a play code gets no profile, no profile events and no store
        details (only what the child's page draws)."""
        if role == "owner":
            return body
        store_ok = bool(body["store"]["ok"])
        body = dict(body)
        del body["profile"], body["store"]
        body["events"] = [event for event in body["events"] if event["type"] not in CHILD_HIDDEN_EVENTS]
        if body.get("ghost") is not None:
            body["ghost"] = {key: value for key, value in body["ghost"].items() if key != "profile"}
        body["store_ok"] = store_ok  # the page can say "wait a moment", not why
        return body

    def _body(self, full: bool, store: dict[str, Any]) -> dict[str, Any]:
        session, ghost = self.session, self.ghost
        if full:
            body = session.snapshot()
            body["ghost"] = None if ghost is None else ghost.ghost_view()
        elif self.held is not None:  # a command is pending: the session as it stood before it
            body = self._held_delta()
        else:
            body = session.snapshot(trail_from=self.trail_cursor, events_from=self.events_cursor)
            body["ghost"] = None if ghost is None else ghost.ghost_view(self.ghost_cursor)
            self.trail_cursor = body["trail_total"]
            self.events_cursor = body["events_total"]
            if ghost is not None:
                self.ghost_cursor = body["ghost"]["trail_total"]
        body["pending"] = self.pending is not None
        body["store"] = store
        return body

    def _held_delta(self) -> dict[str, Any]:
        """The held frame's data: what it had not yet sent the first time, nothing new after."""
        held = self.held
        assert held is not None
        body = dict(held)
        if not self.held_sent:
            self.held_sent = True
            self.trail_cursor, self.events_cursor = held["trail_total"], held["events_total"]
            if held["ghost"] is not None:
                self.ghost_cursor = held["ghost"]["trail_total"]
            return body
        body.update(trail=[], trail_from=held["trail_total"], events=[])
        if held["ghost"] is not None:
            body["ghost"] = {**held["ghost"], "trail": [], "trail_from": held["ghost"]["trail_total"]}
        return body

    def describe(self) -> dict[str, Any]:
        return {**self.session.describe(), "ghost": None if self.ghost is None else self.ghost.profile.name}

    def frames(self, full: bool, store: dict[str, Any]) -> tuple[str | None, str | None]:
        """(owner frame, play frame), each only if someone of that role watches."""
        return (
            self.frame(full, store, "owner") if "owner" in self.audience else None,
            self.frame(full, store, "play") if "play" in self.audience else None,
        )

    def info(self) -> dict[str, Any]:
        session = self.session
        return {"state": session.state, "closed": session.closed, "profile": session.profile.name, "ghost": None if self.ghost is None else self.ghost.profile.name}


class Worker:
    """The worker's loop: ticks at ``fps`` by wall-clock time, and between ticks answers the web
    process's messages as they come."""

    def __init__(self, conn: Connection, fps: float = FPS) -> None:
        self.conn = conn
        self.fps = fps
        self.games: dict[int, Game] = {}
        self.full_wanted: set[int] = set()
        self.store: dict[str, Any] = {"ok": True, "kind": "ok", "message": "", "since": None}
        self.running = True

    def run(self) -> None:
        period = 1.0 / self.fps
        next_tick = last = time.monotonic()
        while self.running:
            now = time.monotonic()
            elapsed, last = now - last, now
            self._tick(elapsed)
            next_tick += period
            if next_tick - time.monotonic() < -CATCH_UP_TICKS * period:  # far behind: start afresh
                next_tick = time.monotonic()
            while self.running:  # answer messages until the next tick is due, and those
                # already waiting however late the tick is (a busy shard still answers)
                wait = next_tick - time.monotonic()
                if not self.conn.poll(max(wait, 0.0)):
                    if wait <= 0:
                        break
                    continue
                try:
                    message = self.conn.recv()
                except (EOFError, OSError):  # the web process is gone: so is this shard
                    return
                self._handle(message)

    def _tick(self, elapsed: float) -> None:
        frames, fulls, records = [], [], []
        store_ok = self.store["ok"]
        for game in list(self.games.values()):
            due = game.carry + elapsed / game.session.dt
            steps = min(int(due), MAX_STEPS_PER_TICK)
            game.carry = due - int(due)
            try:
                game.tick(steps, store_ok)
            except Exception as error:  # one broken session must not stop the others
                self._broken(game, error, records, frames)
                continue
            game.frame_no += 1
            if game.audience:
                owner, play = game.frames(False, self.store)
                frames.append((game.id, owner, play, game.session.state, game.session.closed))
            events, _ = game.outbox.take()
            if events:
                records.append((game.id, events, None))
            if game.id in self.full_wanted and game.audience and game.pending is None:
                fulls.append((game.id, *game.frames(True, self.store)))
                self.full_wanted.discard(game.id)
        # a full frame waits for a pending command's word (it would show the command's effect),
        # and a session gone needs none
        self.full_wanted.intersection_update(self.games)
        self._send(("tick", frames, fulls, records))

    def _broken(self, game: Game, error: Exception, records: list, frames: list) -> None:
        """A session whose step raised: its events so far go out, it is closed as far as it can be
        and its watchers are told; it leaves the shard."""
        self.games.pop(game.id, None)
        try:
            if not game.session.closed:
                game.session.close()
        except Exception:
            game.session.closed = True
        events, summary = game.outbox.take()
        records.append((game.id, events, summary))
        text = _ENCODE({"type": "error", "session": game.id, "error": f"session {game.id} failed: {error}"}).decode()
        frames.append((game.id, text, text, game.session.state, True))

    def _send(self, message: tuple) -> None:
        try:
            self.conn.send(message)
        except (BrokenPipeError, OSError):
            self.running = False

    def _reply(self, req: int, ok: bool, payload: Any) -> None:
        self._send(("reply", req, ok, payload))

    def _handle(self, message: tuple) -> None:
        kind = message[0]
        if kind == "stop":
            self.running = False
        elif kind == "full":
            self.full_wanted.add(message[1])
        elif kind == "audience":
            game = self.games.get(message[1])
            if game is not None:
                game.audience = frozenset(message[2])
        elif kind == "store":
            self.store = message[1]
        elif kind == "resolve":
            _, sid, ok = message
            game = self.games.get(sid)
            if game is None:
                return
            ending = game.pending is not None and game.pending.ending
            game.resolve(ok)
            if ending and ok:  # the end is recorded: a last full frame, then the session leaves
                self.games.pop(sid, None)
                game.frame_no += 1
                game.audience = frozenset(("owner", "play"))
                owner, play = game.frames(True, self.store)
                self._send(("tick", [(sid, owner, play, game.session.state, True)], [], []))
        else:
            req, sid = message[1], message[2]
            try:
                payload = getattr(self, f"_do_{kind}")(sid, *message[3:])
            except GameError as error:
                self._reply(req, False, str(error))
            except Exception as error:  # a bug, not bad input: said, and the shard goes on
                self._reply(req, False, f"internal error: {type(error).__name__}: {error}")
            else:
                self._reply(req, True, payload)

    def _game(self, sid: int) -> Game:
        game = self.games.get(sid)
        if game is None:
            raise GameError(f"no live session {sid}")
        return game

    def _do_start(self, sid: int, level: dict[str, Any], profile: dict[str, Any], seed: int) -> dict[str, Any]:
        outbox = Outbox()
        game = Game(sid, PlaySession(parse_level(level, "level"), parse_profile(profile, "profile"), seed, recorder=outbox), outbox)
        self.games[sid] = game
        return game.describe()

    def _do_command(self, sid: int, data: Any, child: bool) -> dict[str, Any]:
        game = self._game(sid)
        if game.pending is not None:
            raise GameError("command: the session's previous command is still being recorded; send it again")
        if game.session.closed:
            raise GameError("command: the session has ended")
        events = game.command(data, child)
        records, _ = game.outbox.take()
        if not records:  # nothing to record (go while running): nothing to wait for
            game.pending = game.held = None
        return {"events": events, "records": records, "info": game.info()}

    def _do_end(self, sid: int, why: str = "ended") -> dict[str, Any]:
        game = self._game(sid)
        if game.pending is not None:
            raise GameError("end: a command is still being recorded; try again")
        game.hold(ending=True)
        game.session.close(why)
        records, summary = game.outbox.take()
        return {"records": records, "summary": summary}

    def _do_ghost(self, sid: int, profile: dict[str, Any] | None) -> dict[str, Any]:
        game = self._game(sid)
        game.set_ghost(None if profile is None else parse_profile(profile, "profile"))
        return game.info()

    def _do_get(self, sid: int, what: str) -> Any:
        game = self._game(sid)
        if what == "describe":
            return game.describe()
        if what == "result":
            return game.session.result()
        if what == "snapshot":
            return game.session.snapshot()
        if what == "layout":
            return game.session.layout.as_level(game.session.level).to_json()
        raise GameError(f"get: unknown {what!r}")


def main(conn: Connection, fps: float = FPS) -> None:
    """The worker process's entry point."""
    import gc
    import signal

    # Ctrl-C, and a service manager's SIGTERM to the whole process group (systemd's default), are
    # the web process's to handle: it ends every session (recorded as finished), then sends
    # ("stop",); had the worker died first, its sessions would be lost as "interrupted". It ends
    # on its own when its pipe does (the web process gone), and Shard.stop kills a stuck one.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # a worker makes many small, long-lived objects (trails, rows, events): with the default
    # thresholds the collector's full passes over them took a large share of its time; what is
    # loaded now lives as long as the process, and later passes come far less often
    gc.collect()
    gc.freeze()
    gc.set_threshold(50_000, 20, 100)
    Worker(conn, fps).run()
