"""The WebSocket endpoints: ``/ws/play/{code}`` (the child's page, by play code) and
``/ws/sessions/{id}`` (a logged-in therapist's own session).

Server -> client, JSON text: one ``hello`` (the level, the field's axis, the limits), then a
``frame`` 30 times a second, ``ack`` / ``refused`` / ``error`` for each command, ``closed``
when the session ends. Client -> server: a command (``{"go": true}``) or an envelope with a
reference echoed back (``{"ref": 7, "command": {"go": true}}``). See docs/web.md.

The handshake's Origin was checked before this runs (``app.web.edge``). Commands share their
session's budget with REST; a socket that keeps sending past it is closed (4429).
"""

from __future__ import annotations

import asyncio
import json
import time
from collections import deque
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from starlette.websockets import WebSocketDisconnected

from app.web.auth import websocket_user
from app.web.engine_worker import child_description
from app.web import plans
from app.web.live import LiveSession, LiveSessions, Refused, Watcher, closed_message
from app.web.shards import WorkerGone
from engine.params import timing_json
from game.store.writer import NotRecorded
from game.validation import GameError

router = APIRouter()

# close codes (4000-4999 are the application's): the page shows a calm message for each
CLOSE_NOT_FOUND = 4404
CLOSE_UNAUTHORIZED = 4401
CLOSE_FULL = 4503
CLOSE_TOO_MANY = 4429
STRIKE_WINDOW_S = 10.0  # a socket refused Limits.strikes_before_disconnect times within this is closed


def _cooling(websocket: WebSocket, live: LiveSession | None) -> bool:
    """A flooder's address reconnecting to the session it flooded: refused at the handshake
    (HTTP 403, before any work), for a while."""
    address = websocket.client.host if websocket.client else None
    return live is not None and websocket.app.state.live.cooling(address, live.id) > 0


@router.websocket("/ws/play/{code}")
async def play_socket(websocket: WebSocket, code: str) -> None:
    live = websocket.app.state.live.by_code(code)
    if _cooling(websocket, live):
        await websocket.close(code=CLOSE_TOO_MANY)
        return
    await websocket.accept()
    if live is None or live.closed:
        await _refuse(websocket, "no game with this code", CLOSE_NOT_FOUND)
        return
    await _serve(websocket, live, role="play")


@router.websocket("/ws/sessions/{session_id}")
async def session_socket(websocket: WebSocket, session_id: int) -> None:
    user = websocket_user(websocket)
    await websocket.accept()  # the owner is never cooled down: a flooding tablet at the same address must not lock them out
    if user is None:
        await _refuse(websocket, "log in first", CLOSE_UNAUTHORIZED)
        return
    live = websocket.app.state.live.get(session_id)
    if live is None or live.owner != user:
        await _refuse(websocket, f"no live session {session_id}", CLOSE_NOT_FOUND)
        return
    await _serve(websocket, live, role="owner")


async def _refuse(websocket: WebSocket, message: str, code: int) -> None:
    await websocket.send_text(json.dumps({"type": "error", "error": message}))
    await websocket.close(code=code, reason=message[:120])


async def _serve(websocket: WebSocket, live: LiveSession, *, role: str) -> None:
    live_sessions: LiveSessions = websocket.app.state.live
    limits = live_sessions.limits
    try:
        watcher = live_sessions.watch(live, role)
    except Refused as refusal:
        await _refuse(websocket, str(refusal), CLOSE_FULL)
        return
    def send(data: dict[str, Any]) -> bool:
        """Queue a reply for the sender (never waits on the socket)."""
        return watcher.reply(json.dumps(data, separators=(",", ":")))

    child = role == "play"
    described = {**live.described, "ghost": live.ghost}
    hello = child_description(described) if child else described
    extra = {} if child else {"params": timing_json()}  # the timing declarations are the therapist's
    send({"type": "hello", "session": None if child else live.id, "code": live.code, **hello, **live.for_child(), "fps": live_sessions.fps, "limits": limits.to_json(), **extra, "role": "child" if child else "therapist"})

    sender = asyncio.create_task(_send(websocket, watcher))
    try:
        await _receive_commands(websocket, live_sessions, watcher, child, send, sender)
    except (WebSocketDisconnect, WebSocketDisconnected):  # the client left (maybe mid-reply)
        pass
    finally:
        sender.cancel()
        live_sessions.unwatch(watcher)
        try:
            await sender
        except (asyncio.CancelledError, Exception):
            pass


async def _send(websocket: WebSocket, watcher: Watcher) -> None:
    """The one task that writes to the socket: replies first, then frames; after the session's
    last frame, "closed"."""
    while True:
        message = await watcher.next_message()
        await websocket.send_text(message)
        if watcher.live.closed and watcher.queue.empty() and not watcher.replies and not watcher.answering:
            why = watcher.live.ended_because or "ended"
            if not watcher.live.closed_told:
                await websocket.send_text(closed_message(why))
            return


def _utf8_size(text: str, limit: int) -> int:
    """A message's size in UTF-8 bytes, encoding only a text that could fit: one of more than
    ``limit`` characters is more than ``limit`` bytes. (A lone surrogate counts its 3 bytes; the
    JSON parser refuses it after.)"""
    return len(text) if len(text) > limit else len(text.encode("utf-8", "surrogatepass"))


async def _receive_commands(websocket: WebSocket, live_sessions: LiveSessions, watcher: Watcher, child: bool, send, sender: asyncio.Task) -> None:
    live, limits = watcher.live, live_sessions.limits
    refusals: deque[float] = deque()  # when this socket's recent commands were over the budget
    while True:
        receive = asyncio.ensure_future(websocket.receive())
        done, _ = await asyncio.wait({receive, sender}, return_when=asyncio.FIRST_COMPLETED)
        if receive not in done:  # the session ended and its last frame went out
            receive.cancel()
            await websocket.close(code=1000, reason="the session has ended")
            return
        message = receive.result()
        if message["type"] == "websocket.disconnect":
            raise WebSocketDisconnect(message.get("code", 1000))
        text = message.get("text")
        if text is None:
            reply: dict[str, Any] | None = {"type": "error", "error": "send commands as JSON text"}
        elif (size := _utf8_size(text, limits.max_message_bytes)) > limits.max_message_bytes:
            reply = {"type": "error", "error": f"message too large ({size} bytes or more; the limit is {limits.max_message_bytes} bytes)"}
        elif not live.budget.allow():  # checked before parsing: a flood costs as little as it can
            now = time.monotonic()
            refusals.append(now)
            while refusals[0] < now - STRIKE_WINDOW_S:
                refusals.popleft()
            if len(refusals) >= limits.strikes_before_disconnect:  # keeps breaking it: gone
                if child:  # an anonymous play-code socket; the owner's are only closed
                    live_sessions.flooded(websocket.client.host if websocket.client else None, live.id)
                await websocket.close(code=CLOSE_TOO_MANY, reason="too many commands")
                return
            # one error reply per run of refusals, not one per message
            reply = None if len(refusals) > 1 else {"type": "error", "error": f"too many commands (at most {limits.commands_per_second:g} a second for this session); ignored until you slow down"}
        else:
            watcher.answering = True
            try:
                reply = await _handle(websocket, live_sessions, live, text, child)
            finally:
                watcher.answering = False
        if reply is not None and not send(reply):  # it sends and never reads: gone
            await websocket.close(code=CLOSE_TOO_MANY, reason="replies are not being read")
            return


async def _handle(websocket: WebSocket, live_sessions: LiveSessions, live: LiveSession, text: str, child: bool) -> dict[str, Any]:
    ref: Any = None
    try:
        data = json.loads(text)
    except ValueError as error:
        return {"type": "error", "ref": None, "field": None, "error": f"not JSON: {error}"}
    except RecursionError:  # "[[[[...]]]]" nested past the parser's depth
        return {"type": "error", "ref": None, "field": None, "error": "not a command: nested too deeply"}
    if isinstance(data, dict) and "command" in data:
        ref = data.get("ref")
        if not isinstance(ref, (int, str, type(None))) or set(data) - {"ref", "command"}:
            return {"type": "error", "ref": None, "field": None, "error": "an envelope has only \"ref\" (a number or string) and \"command\""}
        data = data["command"]
    if isinstance(data, dict) and set(data) == {"next"}:  # a plan's next level: the web's to do, not the game's
        return await _next(websocket, live_sessions, live, data["next"], ref)
    try:
        events = await live_sessions.command(live, data, child=child)
    except NotRecorded as error:
        return {"type": "error", "ref": ref, "field": None, "error": str(error), "store": error.condition.kind}
    except WorkerGone as error:
        return {"type": "error", "ref": ref, "field": None, "error": str(error)}
    except GameError as error:
        where, _, what = str(error).partition(": ")
        return {"type": "error", "ref": ref, "field": where if what else None, "error": str(error)}
    if child:
        events = [event for event in events if event["type"] != "profile_changed"]
    refused = [event for event in events if event["type"] == "refused"]
    if refused:
        return {"type": "refused", "ref": ref, "reason": refused[0]["reason"], "events": events}
    return {"type": "ack", "ref": ref, "events": events}


async def _next(websocket: WebSocket, live_sessions: LiveSessions, live: LiveSession, value: Any, ref: Any) -> dict[str, Any]:
    if value is not True:
        return {"type": "error", "ref": ref, "field": "next", "error": "next: must be true"}
    if live.owner is None:
        return {"type": "refused", "ref": ref, "reason": "next: this session is not part of a plan", "events": []}
    records = websocket.app.state.store.for_therapist(live.owner)
    try:
        following = await plans.advance(live_sessions, records, live)
    except Refused as refusal:
        return {"type": "refused", "ref": ref, "reason": str(refusal), "events": []}
    except (NotRecorded, WorkerGone, GameError) as error:
        return {"type": "error", "ref": ref, "field": None, "error": str(error)}
    return {"type": "ack", "ref": ref, "events": [], "next": following.plan.brief() if following.plan else None}
