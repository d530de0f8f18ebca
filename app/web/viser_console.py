"""The viser 3-D therapist console (viser 1.1.1, its own port), attached to the same live
sessions as the web pages.

viser cannot be mounted inside FastAPI, so it runs its own server; a small thread redraws the
chosen live session ~20 times a second (floor, walls, obstacles, target, the e-puck with a
heading arrow, its trail, the field's activations as bars fanned round the robot, a ghost
robot) and updates a u(x) plot with both cue inputs. A session whose level's body is the arm
(``"body": "arm"``, e.g. grasp-the-toy) is drawn as an arm at a table instead: the table top,
the shoulder, upper arm and forearm, the palm, its goal and trail, the 2-D reach field per
joint and the palm's steering direction as an arrow at the palm (``ConsoleView._draw_arm``); its
panel plots the reach field (u and its visual input: the reach field has no proprioceptive input)
and the palm's steering field over the palm's direction of travel (u and its input, the target
direction plus the free space from the delayed proprioceptive sample). It
draws from the same frames the sockets send (``PlaySession.snapshot``, received through a
``FrameSink``), never from the session itself, which lives in an engine worker. The GUI acts
through the same ``LiveSessions.command`` as the sockets (the durable-before-applied path),
called onto the event loop.

Access: viser has no login, and viser 1.1.1's clients do not tell the server their page's
address (no query string reaches it), so a client that connects sees only an "Access token"
box. Each therapist has a random token (``token_for``, handed out by ``/api/me`` and with each
live session as ``viser_token``); the right one unlocks a console of that client's own (its
GUI and 3-D scene are per-client, ``client.gui`` / ``client.scene``) that lists and commands only
that therapist's live sessions. Play codes are never shown.

Enter in the token box unlocks, like the Unlock button. viser 1.1.1's one Enter event is a form's
``on_submit`` (``gui.add_form``); that would put a ``GuiFormMessage`` on the locked screen (which
``tests/web/test_viser_security.py`` holds to a fixed list of message types), and the browser
sends a form's submit through the same 50 ms throttle as the box's value, so a key typed just
before Enter can be dropped and the right token counted as a wrong one. The box is a multi-line
text input instead: Enter puts a line break into its value, which reaches the server as the
value's newest update (never dropped by the throttle); a value with a line break is taken as the
token submitted (the break removed from the box), counted exactly like a click.

The console opens on the session the therapist watches on the therapist's page (the live session
whose owner socket opened last, ``LiveSession.owner_watched_at``), else the newest; it goes back
to that choice when the session shown ends. The list shows each session's state and profile.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import secrets
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Coroutine

import numpy as np
import viser
from viser import uplot

from app.web.live import CLOSED_REASONS, FrameSink, LiveSession, LiveSessions
from app.web.edge import LOOPBACK
from app.web.viser_guard import TokenAttempts, lock_down, same_origin
from engine.params import PROPRIO_DELAY, VISUAL_DELAY, WINDOW, Param
from game.levels import parse_level
from game.profiles import BUILTIN_NAMES, GAME_FIELD, builtin_profile

log = logging.getLogger(__name__)

REDRAW_HZ = 20
# The console's sockets are few (a therapist's one or two): capped, so that they can never use up
# the file descriptors the web game shares with them; a connection not unlocked in time is closed
MAX_CONNECTIONS = 64
MAX_PER_ADDRESS = 16
UNLOCK_WITHIN_S = 120.0
MAX_CONSOLES_PER_THERAPIST = 4  # unlocked, as a session's owner sockets
MAX_WAITING_COMMANDS = 8  # a console's commands queued behind the one in flight
# A slider sends one tune this long after its last move (as the therapist's page does): a drag
# is one recorded change, not one per step of the thumb
TUNE_SETTLE_S = 0.25
# a slider moved this recently is in use: a change made elsewhere does not move it under the hand
IN_USE_S = 1.0
SLIDER_OF = {"visual_delay_s": "visual", "proprio_delay_s": "proprio", "window_s": "window"}  # a tune's key -> its slider
MAX_MESSAGE_BYTES = 1_000_000
BAR_RADIUS_M = 0.07  # the field's bars stand on a ring this far from the robot's centre
NONE = "(no live session)"
CUSTOM = "(custom)"  # the profile list's entry for a session's own profile
ARENA_NODES = ("/floor", "/walls/s", "/walls/n", "/walls/w", "/walls/e")  # the e-puck's arena (_draw_static)

# The camera: from the south (the arena's -y side), 60 degrees above the floor, a 40 degree
# vertical field of view, far enough back that the arena fills most of the part of a 16:10
# window the GUI panel leaves free (its left three quarters), the arena shifted left to match.
# FILL is the fraction of the (flat, perspective-free) estimate; 0.65 was checked on the
# browser test's 1280 x 800 screenshot (docs/screenshot-viser.png): walls in view, ~75 % filled.
CAMERA_ELEVATION_DEG = 60.0
CAMERA_FOV_DEG = 40.0
VIEW_ASPECT = 1.6
FREE_WIDTH = 0.75  # of the canvas, left of the GUI panel
FILL = 0.65
DEFAULT_ARENA = (-0.5, -0.3, 1.0, 1.0)  # (xmin, ymin, xmax, ymax): the largest built-in level's


def camera_for(bounds: tuple[float, float, float, float]) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
    """(position, look_at, vertical fov in radians) that frame an arena with these bounds."""
    xmin, ymin, xmax, ymax = bounds
    w, h = xmax - xmin, ymax - ymin
    elevation, fov = math.radians(CAMERA_ELEVATION_DEG), math.radians(CAMERA_FOV_DEG)
    tan_v = math.tan(fov / 2)
    tan_h = tan_v * VIEW_ASPECT
    # across: the width in the free part of the view; up the screen: the depth, foreshortened
    distance = max(w / (2 * FREE_WIDTH * FILL * tan_h), h * math.sin(elevation) / (2 * FILL * tan_v))
    shift = (1 - FREE_WIDTH) * distance * tan_h  # move the view's centre right: the arena sits left
    look_at = ((xmin + xmax) / 2 + shift, (ymin + ymax) / 2, 0.0)
    position = (look_at[0], look_at[1] - distance * math.cos(elevation), distance * math.sin(elevation))
    return position, look_at, fov


def _yaw(deg: float) -> tuple[float, float, float, float]:
    half = math.radians(deg) / 2
    return (math.cos(half), 0.0, 0.0, math.sin(half))


def _lying(angle_rad: float) -> tuple[float, float, float, float]:
    """A cylinder (its axis viser's local z) laid flat, pointing at ``angle_rad`` in the table's
    plane: turned 90 degrees about y (z onto x), then yawed."""
    a, c, s = math.sqrt(0.5), math.cos(angle_rad / 2), math.sin(angle_rad / 2)
    return (a * c, -a * s, a * c, a * s)


# The arm at a table (a level with "body": "arm"): the shoulder at the table's (0, 0), +y forward.
# Its field is 2-D (azimuth x distance from the shoulder); each frame carries one profile per joint
# (game.session.PlaySession.snapshot's "arm"): the maximum over distance per azimuth, the shoulder's
# sense, fanned round the shoulder; the maximum over azimuth per distance, the elbow's, as bars on a
# ruler along the table's near edge, in front of it (a bar at x = d stands for the distance d from the
# shoulder), where the camera, from the near side, sees them side by side.
ARM_Z_M = 0.05  # the height the arm moves at, above the table top (z = 0)
ARM_FAN_RADIUS_M = 0.15  # the shoulder's bars stand on a ring this far from the shoulder
ARM_RULER_GAP_M = 0.08  # the elbow's ruler: this far in front of the table's near edge
ARM_U_FLOOR = -5.0  # a bar's height is the activation above this (about the field's resting level)
ARM_BAR_M_PER_UNIT = 0.025  # bar height per unit of activation above the floor (1.0 above 0: 0.15 m)
ARM_ABOVE = (217, 72, 15)  # a bar whose activation is above 0 (the field is active there)
ARM_BELOW = (32, 120, 160)  # one at or below 0
ARM_STEER = (14, 92, 78)  # the palm's steering arrow (the pages' fan edge): not the palm's orange
ARM_STEER_M = 0.09  # its length from the palm's centre (the palm's sphere is 2.5 cm round)
ARM_LEGEND = (
    "**Arm at a table** (the shoulder at the bottom, +y forward). **shoulder: field over azimuth**: "
    "the bars fanned round the shoulder (the reach field's maximum over distance at each azimuth). "
    "**elbow: field over distance**: the bars on the ruler in front of the table (its maximum over "
    "azimuth at each distance from the shoulder, the nearest on the left). A bar's height is its "
    f"activation above {ARM_U_FLOOR:g}: orange above 0, blue at or below. Red disc: the goal (the "
    "field's readout); dark dot on the ruler: the palm's distance; green arrow at the palm: the way the "
    "palm's steering field moves it (its readout). The plots: the reach field over azimuth (u and its "
    "visual input; its only input is vision) and over distance, and the palm's steering field over the "
    "direction the palm moves in (u and its input: the target direction plus the free space the rays "
    "see, from the delayed proprioceptive sample)."
)




class ConsoleView:
    """One unlocked client's console: its own GUI, scene nodes and chosen session, over the
    live sessions of one therapist (``owner``)."""

    def __init__(self, console: "ViserConsole", client, owner: str) -> None:
        self.console, self.client, self.owner = console, client, owner
        self.current: LiveSession | None = None
        self.sink: FrameSink | None = None
        self.frame: dict | None = None  # the newest frame, with the whole trail so far
        self.level = None
        self.angles = np.asarray(GAME_FIELD.space.angles_deg, dtype=float)
        self.arm: dict | None = None  # an arm session's geometry and field axes (its describe()'s "arm")
        self._drawn_body = "epuck"  # the body the scene, the plot and the panel show now
        self._arm_nodes: dict | None = None
        self._arm_static: list[str] = []  # an arm session's table-top nodes, by name
        self._arm_static_key: tuple | None = None  # the table they show
        self._camera_bounds: tuple[float, float, float, float] | None = None
        self._drawn_layout: tuple | None = None
        self._nodes: dict | None = None
        self._item_nodes: list[str] = []
        self._quiet_thread: int | None = None  # the thread moving the GUI itself (see _quiet)
        self._ids: dict[str, int] = {}  # the list's labels (as last sent) -> session ids
        # the sliders' moves not sent yet (coalesced: flush_tunes), for the session they were made on
        self._tunes: dict[str, float] = {}
        self._tunes_for: LiveSession | None = None
        self._tunes_due = 0.0
        self._moved_at = -math.inf
        self._tune_in_flight = False  # a tune sent and not yet answered: nothing is followed meanwhile
        # the sliders' values as last put in here (_show_profile) or taken as a move (_moved): one
        # that differs is a move from the browser whose callback has not run yet (viser sets the
        # value first, then runs the callback on its thread pool, late on a loaded machine)
        self._shown: dict[str, float] = {}
        self._lock = threading.Lock()  # the tunes, the waiting count and the flush flag
        # the console's commands run here, one at a time and in order, never on viser's shared
        # thread pool (a console's flood must not stall the other consoles' callbacks); at most a
        # few wait. Every command is sent from this thread.
        self._commands = ThreadPoolExecutor(max_workers=1, thread_name_prefix="bindbot-console")
        self._waiting = 0
        self._flush_queued = False  # a flush of the sliders waits already (never more than one)
        self._build_gui()
        client.scene.on_click()(self._on_click)

    # -------------------------------------------------------------- GUI
    @property
    def body(self) -> str:
        """The shown session's level body: "arm" or "epuck" (derived from its arm geometry)."""
        return "epuck" if self.arm is None else "arm"

    def _quiet(self) -> bool:
        """Whether this call comes from the console moving its own GUI on this thread (viser
        calls ``on_update`` synchronously for values the server assigns): nothing is sent then.
        A change from the browser arrives on viser's thread pool, never quiet."""
        return self._quiet_thread == threading.get_ident()

    def _build_gui(self) -> None:
        gui = self.client.gui
        self.title = gui.add_markdown(f"**bindbot console** ({self.owner}) — click the floor to place the target")
        self.choose = gui.add_dropdown("Live session", [NONE], initial_value=NONE)
        self.profile = gui.add_dropdown("Profile", [*BUILTIN_NAMES, CUSTOM], initial_value="typical")
        self.visual = _timing_slider(gui, "Visual delay (s)", VISUAL_DELAY)
        self.proprio = _timing_slider(gui, "Proprio delay (s)", PROPRIO_DELAY)
        self.window = _timing_slider(gui, "Window (s)", WINDOW)
        self.ghost = gui.add_dropdown("Ghost robot", ["(none)", *BUILTIN_NAMES], initial_value="(none)")
        go, stop, reset = gui.add_button("Go"), gui.add_button("Stop"), gui.add_button("Reset")
        self.status = gui.add_markdown("")  # the session's state, rewritten with each frame
        self.notice = gui.add_markdown("")  # what became of the last command: kept until the next
        space = GAME_FIELD.space  # the field every play session runs on
        self.plot = _field_plot(
            gui,
            space.angles_deg,
            (uplot.Series(label="heading (deg)"), _u_series(), uplot.Series(label="visual", stroke="orange"), uplot.Series(label="proprio", stroke="teal")),
            title="u(x) and the two cue inputs",
            x_label="heading (deg)",
            incrs=_DEGREE_INCRS,
            x_range=(float(space.start_deg), float(space.end_deg)),
        )
        self._title_epuck = self.title.content
        self._arm_gui: dict | None = None  # an arm session's plots and legend (_arm_panel), made on first use

        # a session chosen in the browser is taken up by the next round (refresh_choices): every
        # switch happens there, on the console's thread
        self.profile.on_update(lambda _: self.profile.value != CUSTOM and self._command({"profile": self.profile.value}))
        self.visual.on_update(lambda _: self._moved("visual_delay_s", self.visual))
        self.proprio.on_update(lambda _: self._moved("proprio_delay_s", self.proprio))
        self.window.on_update(lambda _: self._moved("window_s", self.window))
        self.ghost.on_update(lambda _: self._quiet() or self.submit(self._set_ghost))
        go.on_click(lambda _: self._command({"go": True}))
        stop.on_click(lambda _: self._command({"stop": True}))
        reset.on_click(lambda _: self._command({"reset": True}))

    def sessions(self) -> list[LiveSession]:
        """The live sessions this view may see and command: its therapist's own."""
        return [live for live in self.console.live.all() if live.owner == self.owner]

    def _moved(self, key: str, slider: Any) -> None:
        """A slider moved in the browser: kept, and sent by ``flush_tunes`` once it rests."""
        if self._quiet() or self.current is None:
            return
        with self._lock:
            if self._tunes_for is not self.current:
                self._tunes = {}
            self._tunes_for = self.current
            self._tunes[key] = self._shown[key] = float(slider.value)
            self._moved_at = time.monotonic()
            self._tunes_due = self._moved_at + TUNE_SETTLE_S

    def tunes_due(self) -> bool:
        """Whether the sliders' moves have rested long enough to be sent."""
        with self._lock:
            return bool(self._tunes) and time.monotonic() >= self._tunes_due

    def flush_tunes(self, *, now: bool = False) -> None:
        """Send the sliders' moves as one tune (the values they rest at) once none has moved for
        TUNE_SETTLE_S, or at once (``now``: a button pressed after them); moves made on a session
        no longer shown are dropped. Runs on the command thread (``submit_flush``, ``_ordered``)."""
        with self._lock:
            if not self._tunes or (not now and time.monotonic() < self._tunes_due):
                return
            tunes, live = self._tunes, self._tunes_for
            self._tunes, self._tunes_for = {}, None
            self._tune_in_flight = True
        try:
            if live is self.current:
                self._send(live, {"tune": tunes})
        finally:
            with self._lock:
                self._tune_in_flight = False

    def _drop_tunes(self) -> None:
        with self._lock:
            self._tunes, self._tunes_for = {}, None

    def submit_flush(self) -> None:
        """Queue one flush of the sliders' moves (the redraw loop asks every round while they
        are due; one waiting is enough, and it takes no command's place)."""
        with self._lock:
            if self._flush_queued:
                return
            self._flush_queued = True

        def run() -> None:
            with self._lock:
                self._flush_queued = False
            self.flush_tunes()

        self._enqueue(run)

    def submit(self, work: Callable[[], None]) -> None:
        """Run ``work`` on this console's command thread, after those waiting; past
        MAX_WAITING_COMMANDS it is dropped, and the console says so."""
        with self._lock:
            if self._waiting >= MAX_WAITING_COMMANDS:
                self.notice.content = "*too many changes at once: wait a moment*"
                return
            self._waiting += 1

        def run() -> None:
            with self._lock:
                self._waiting -= 1
            work()

        self._enqueue(run)

    def _enqueue(self, run: Callable[[], None]) -> None:
        try:
            self._commands.submit(run)
        except RuntimeError:  # the console is closing
            pass

    def _command(self, command: dict) -> None:
        if self._quiet():  # the console moving its own GUI (a session chosen): not a request
            return
        self.submit(lambda: self._ordered(command))

    def _ordered(self, command: dict) -> None:
        if "profile" in command:
            self._drop_tunes()  # the profile sets every delay: moves made before it are overtaken
        else:
            self.flush_tunes(now=True)  # a delay set just before Go applies before it
        self._send(self.current, command)

    def _send(self, live: LiveSession | None, command: dict) -> None:
        """One command through the session's budget (shared with its sockets and REST) and the
        durable-before-applied path; what became of it stays in the notice line."""
        if live is None or live.closed or live.owner != self.owner:
            self.notice.content = "*no live session: nothing was sent*"
            return
        try:
            events = self.console.call(self.console.live.budgeted_command(live, command))
        except TimeoutError:
            self.notice.content = "*not confirmed yet: the change may still be applied*"
            return
        except Exception as error:  # a refused value, the budget, the records: said, the console carries on
            self.notice.content = f"*{error}*"
            return
        refused = [event for event in events if event.get("type") == "refused"]
        self.notice.content = f"*not done: {refused[0].get('reason', 'refused')}*" if refused else ""

    def _set_ghost(self) -> None:
        if self.current is None:
            return
        name = self.ghost.value
        try:
            self.console.call(self.console.live.set_ghost(self.current, None if name == "(none)" else builtin_profile(name)))
            self.notice.content = ""
        except Exception as error:
            self.notice.content = f"*{error}*"

    def _select(self, chosen: LiveSession | None) -> None:
        if chosen is None and self.current is not None:
            self._ended(self.current)
        if chosen is not self.current:
            self._drop_tunes()  # moves made on the session shown before
            if self.sink is not None:
                self.console.live.remove_sink(self.sink)
            self.sink = self.console.live.sink(chosen) if chosen is not None else None
            self.frame = None
        self.current = chosen
        self._drawn_layout = None
        if chosen is None:
            return
        try:
            described = self.console.call(self.console.live.ask(chosen, "describe"))
        except Exception:  # ended meanwhile: the next round picks another
            return
        self.level = parse_level(described["level"], "level")
        self.angles = np.asarray(described["field_angles_deg"], dtype=float)
        self.arm = described.get("arm") if described.get("body") == "arm" else None  # None: the e-puck
        self._show_profile(described["profile"], described.get("ghost") or "(none)")

    def _show_profile(self, profile: dict, ghost_name: str | None = None) -> None:
        """Put the session's profile (and ghost) into the GUI without sending anything back;
        only the controls that differ are set (each set is a message to the browser)."""
        self._quiet_thread = threading.get_ident()  # viser calls on_update for assigned values too
        try:
            for key, name in SLIDER_OF.items():
                slider = getattr(self, name)
                if abs(float(slider.value) - float(profile[key])) > 1e-9:
                    log.debug("console of %s: %s moved from %s to %s, the session's", self.owner, key, slider.value, profile[key])
                    slider.value = profile[key]
                self._shown[key] = float(profile[key])
            shown = profile["name"] if profile["name"] in BUILTIN_NAMES else CUSTOM
            if self.profile.value != shown:
                self.profile.value = shown
            if ghost_name is not None and ghost_name in self.ghost.options and self.ghost.value != ghost_name:
                self.ghost.value = ghost_name
        finally:
            self._quiet_thread = None

    def _follow_profile(self) -> None:
        """The sliders follow the shown session's profile as it changes elsewhere (the
        therapist's page, another console), unless they are in use here: a tune waiting, or a
        move in the last IN_USE_S."""
        live = self.current
        profile = (live.described or {}).get("profile") if live is not None else None
        if not profile:
            return
        with self._lock:
            if self._tunes or self._tune_in_flight or time.monotonic() - self._moved_at < IN_USE_S:
                return
            # moved in the browser, its callback still waiting on a loaded machine: in use too.
            # (This console's own tune coming back then sets nothing: its values are the sliders'.)
            if any(abs(float(getattr(self, SLIDER_OF[key]).value) - value) > 1e-9 for key, value in self._shown.items()):
                return
        self._show_profile(profile, live.ghost or "(none)")

    def _ended(self, live: LiveSession) -> None:
        """The session shown has ended and no other is live: said, and the scene and the panel's
        plots emptied, the title its body's no more (the next session shown draws them again)."""
        why = live.ended_because or "ended"
        reason = "" if why == "ended" else f" ({CLOSED_REASONS.get(why, why)})"
        self.status.content = f"*session #{live.id} has ended{reason}; no live session now*"
        for node in (*_all_nodes(self._nodes), *_all_nodes(self._arm_nodes)):
            node.visible = False
        scene = self.client.scene
        for name in (*ARENA_NODES, *self._item_nodes):
            scene.remove_by_name(name)
        self._item_nodes = []
        self._remove_arm_static()
        self.plot.visible = False  # its last data, beside "no live session", looked live
        for handle in _arm_handles(self._arm_gui):
            handle.visible = False
        self.title.content = f"**bindbot console** ({self.owner}) — no live session"
        self._drawn_layout = None
        self._drawn_body = ""  # the next frame switches the scene, the plots and the title to its body again

    def close(self) -> None:
        self._commands.shutdown(wait=False, cancel_futures=True)

    def wait_idle(self, timeout: float = 10.0) -> None:
        """Until the commands submitted so far have run (for tests and a clean stop)."""
        self._commands.submit(lambda: None).result(timeout)

    def _on_click(self, event) -> None:
        # where the click's ray meets the floor (z = 0) is where the target goes
        frame = self.frame
        if self.current is None or frame is None or event.ray_origin is None or event.ray_direction is None:
            return
        (ox, oy, oz), (dx, dy, dz) = event.ray_origin, event.ray_direction
        if abs(dz) < 1e-9 or -oz / dz < 0:
            return
        t = -oz / dz
        x, y = ox + t * dx, oy + t * dy
        targets = [item["id"] for item in frame["items"] if item["kind"] == "target"]
        command = {"move": {"id": targets[0], "x": round(x, 3), "y": round(y, 3)}} if targets else {"place": {"kind": "target", "x": round(x, 3), "y": round(y, 3)}}
        self._command(command)

    def preferred(self, sessions: list[LiveSession]) -> LiveSession | None:
        """The session to open on: the one watched on the therapist's page (its owner socket
        opened last), else the newest."""
        watched = [live for live in sessions if getattr(live, "owner_watched_at", 0.0) > 0.0]
        if watched:
            return max(watched, key=lambda live: (live.owner_watched_at, live.id))
        return max(sessions, key=lambda live: live.id, default=None)

    def refresh_choices(self) -> None:
        """The list (newest first, each with its state and profile) and the session shown: the
        one chosen in the browser, else the one shown so far while it lives, else ``preferred``."""
        sessions = sorted(self.sessions(), key=lambda live: live.id, reverse=True)
        by_id = {live.id: live for live in sessions}
        # the list shows the session shown unless the browser chose another one since
        picked = by_id.get(self._ids.get(self.choose.value, -1))
        picked = None if picked is None or picked.closed else picked
        current = self.current if self.current is not None and not self.current.closed and self.current.id in by_id else None
        chosen = picked or current or self.preferred(sessions)
        labels = {live.id: self._label(live) for live in sessions}
        options = [labels[live.id] for live in sessions] or [NONE]
        value = labels[chosen.id] if chosen is not None else NONE
        self._ids = {label: sid for sid, label in labels.items()}
        if tuple(options) != tuple(self.choose.options) or self.choose.value != value:
            self.choose.options = options  # (the list has no on_update: nothing is sent for this)
            self.choose.value = value
        if chosen is not self.current or chosen is None:
            self._select(chosen)
        else:
            self._follow_profile()

    def _label(self, live: LiveSession) -> str:
        """The list's line for a session: its id, child, level, state and profile (the shown
        one's state and profile from its newest frame)."""
        state, profile = live.state, live.profile
        frame = self.frame if live is self.current else None
        if frame is not None:
            state, profile = frame.get("state", state), frame.get("profile", profile)
        return f"{ViserConsole._label(live)} · {state} · {profile}"

    # -------------------------------------------------------------- drawing
    def _take_frames(self) -> bool:
        """Apply the frames received since the last round (deltas onto the newest full one);
        True when there was something new."""
        if self.sink is None:
            return False
        texts = self.sink.take()
        for text in texts:
            frame = json.loads(text)
            if frame.get("type") != "frame":
                continue
            if frame["full"] or self.frame is None:
                if not frame["full"]:
                    continue  # a delta before the first full frame: wait for the full one
                self.frame = frame
                continue
            trail = self.frame["trail"][: frame["trail_from"]] + frame["trail"]
            ghost = frame.get("ghost")
            if ghost is not None:
                old = (self.frame.get("ghost") or {}).get("trail", [])
                ghost["trail"] = old[: ghost["trail_from"]] + ghost["trail"]
            self.frame = {**frame, "trail": trail}
        return bool(texts)

    def draw(self) -> None:
        if self.current is None or not self._take_frames() or self.frame is None or self.level is None:
            return
        body = "arm" if self.body == "arm" and self.frame.get("arm") is not None else "epuck"
        if body != self._drawn_body:
            self._switch_body(body)
        if body == "arm":
            self._draw_arm()
        else:
            self._draw_epuck()

    def _draw_epuck(self) -> None:
        snap, level, angles = self.frame, self.level, self.angles
        ghost = snap.get("ghost")
        layout = (level.name, tuple((i["id"], i["kind"], i["x"], i["y"], i.get("collected")) for i in snap["items"]))
        if layout != self._drawn_layout:
            self._draw_static(level, snap["items"])
            self._drawn_layout = layout
        robot = snap["robot"]
        nodes = self._moving_nodes(angles)
        nodes["robot"].position = (robot["x"], robot["y"], 0.025)
        heading = math.radians(robot["heading_deg"])
        tip = (robot["x"] + 0.08 * math.cos(heading), robot["y"] + 0.08 * math.sin(heading), 0.06)
        nodes["heading"].points = np.array([[[robot["x"], robot["y"], 0.06], tip]])
        _draw_trail(nodes["trail"], snap["trail"])
        u = np.array(snap["field"]["u"])
        act = 1.0 / (1.0 + np.exp(-u))
        for bar, angle, level_j in zip(nodes["bars"], angles, act):
            a = math.radians(float(angle))
            height = 0.005 + 0.15 * float(level_j)
            bar.dimensions = (0.012, 0.006, height)
            bar.position = (robot["x"] + BAR_RADIUS_M * math.cos(a), robot["y"] + BAR_RADIUS_M * math.sin(a), height / 2)
            bar.opacity = 0.35 + 0.6 * float(level_j)
        if ghost is not None:
            g = ghost["robot"]
            nodes["ghost"].position = (g["x"], g["y"], 0.025)
        nodes["ghost"].visible = ghost is not None
        x = np.asarray(angles, dtype=float)
        self.plot.data = (x, u, np.array(snap["field"]["visual"]), np.array(snap["field"]["proprio"]))
        store = snap.get("store") or {"ok": True}
        warning = "" if store.get("ok", True) else f" · **records cannot be written ({store['kind']}): the robot waits**"
        self.status.content = f"state **{snap['state']}** · profile **{snap['profile']}** · stars {snap['score']['stars']} · bumps {snap['bumps']}{warning}"

    def _fit_camera(self, bounds: tuple[float, float, float, float]) -> None:
        """Frame this view's arena, on this view's client only (when the arena's size changes):
        no other client, locked or another therapist's, learns anything of it."""
        if bounds != self._camera_bounds:
            self._camera_bounds = bounds
            ViserConsole._aim(self.client, bounds)

    def _moving_nodes(self, angles: np.ndarray) -> dict:
        """The robot, its heading arrow, trail, field bars and the ghost: made once and then moved
        (re-adding a node of the same name each frame does not move it in the browser)."""
        if self._nodes is None:
            scene = self.client.scene
            self._nodes = {
                "robot": scene.add_cylinder("/robot", radius=0.037, height=0.05, color=(240, 240, 240)),
                "heading": scene.add_line_segments("/robot_heading", np.zeros((1, 2, 3)), colors=(217, 72, 15), thickness=0.012),
                "trail": scene.add_line_segments("/trail", np.zeros((1, 2, 3)), colors=(108, 142, 191), thickness=0.006, visible=False),
                "bars": [
                    scene.add_box(f"/field/bar{j:02d}", color=(32, 140, 120), dimensions=(0.012, 0.006, 0.005), wxyz=_yaw(float(angle)))
                    for j, angle in enumerate(angles)
                ],
                "ghost": scene.add_cylinder("/ghost", radius=0.037, height=0.05, color=(150, 150, 150), opacity=0.4, visible=False),
            }
        return self._nodes

    def _draw_static(self, level, items: list[dict]) -> None:
        scene = self.client.scene
        a = level.arena
        self._fit_camera((a.xmin, a.ymin, a.xmax, a.ymax))
        w, h = a.xmax - a.xmin, a.ymax - a.ymin
        cx, cy = (a.xmin + a.xmax) / 2, (a.ymin + a.ymax) / 2
        scene.add_box("/floor", color=(250, 246, 232), dimensions=(w, h, 0.002), position=(cx, cy, -0.001))
        for name, (px, py, dx, dy) in {
            "s": (cx, a.ymin, w, 0.01), "n": (cx, a.ymax, w, 0.01), "w": (a.xmin, cy, 0.01, h), "e": (a.xmax, cy, 0.01, h)
        }.items():
            scene.add_box(f"/walls/{name}", color=(31, 42, 68), dimensions=(dx, dy, 0.05), position=(px, py, 0.025))
        self._draw_items(items)

    def _draw_items(self, items: list[dict]) -> None:
        """The level's items as they lie now (the old ones removed): the target (the e-puck's
        star, the arm's toy) a sphere, a circle (the arm's cup) a cylinder, a box a box."""
        scene = self.client.scene
        for old in list(self._item_nodes):
            try:
                scene.remove_by_name(old)
            except Exception:
                pass
        self._item_nodes = []
        for item in items:
            if item.get("collected"):
                continue
            name = f"/items/{item['id']}"
            if item["kind"] == "box":
                scene.add_box(name, color=(47, 93, 138), dimensions=(item["width"], item["height"], 0.05), position=(item["x"], item["y"], 0.025), wxyz=_yaw(item.get("angle_deg", 0.0)))
            elif item["kind"] == "circle":
                scene.add_cylinder(name, radius=item["radius"], height=0.05, color=(47, 93, 138), position=(item["x"], item["y"], 0.025))
            else:
                scene.add_icosphere(name, radius=max(item["radius"], 0.02), color=(242, 183, 5), position=(item["x"], item["y"], 0.03))
            self._item_nodes.append(name)

    # -------------------------------------------------------------- the arm at a table
    def _switch_body(self, body: str) -> None:
        """The scene, the plot and the panel from one body to the other: the other body's nodes
        hidden (its moving ones, kept for a later switch back) or removed (its table or floor and
        walls), the static scene redrawn on this frame."""
        scene = self.client.scene
        self._drawn_layout = None
        if body == "arm":
            for name in ARENA_NODES:
                scene.remove_by_name(name)
            for node in _all_nodes(self._nodes):
                node.visible = False
            self.plot.visible = False  # the arm's own plots instead (_arm_panel)
            self.title.content = f"**bindbot console** ({self.owner}) — an arm at a table: click the table to place the toy"
        else:
            self._remove_arm_static()
            for node in _all_nodes(self._arm_nodes):
                node.visible = False
            if self._nodes is not None:  # the e-puck's nodes as they were (trail and ghost: per frame)
                for node in (self._nodes["robot"], self._nodes["heading"], *self._nodes["bars"]):
                    node.visible = True
            self.plot.visible = True
            self.title.content = self._title_epuck
        for handle in _arm_handles(self._arm_gui):
            handle.visible = body == "arm"
        self._drawn_body = body

    def _arm_panel(self) -> dict:
        """An arm session's part of the panel, below the e-puck's (hidden) plot: the reach field's
        shoulder profile over azimuth with its visual input (it has no other), the elbow's over
        distance, the palm's steering field over the palm's direction of travel with its input
        (the target direction and the free space, from the delayed proprioceptive sample), and
        what the scene's bars mean. Made once per field axes (an arm level's)."""
        arm = self.arm
        key = (tuple(arm["azimuths_deg"]), tuple(arm["distances_m"]), tuple(arm["steering_angles_deg"]))
        if self._arm_gui is not None and self._arm_gui["key"] != key:
            for handle in _arm_handles(self._arm_gui):
                handle.remove()
            self._arm_gui = None
        if self._arm_gui is None:
            gui = self.client.gui
            self._arm_gui = {
                "key": key,
                # the reach field has no proprioceptive input (its input is vision only): u and the visual cue
                "azimuth": _field_plot(
                    gui,
                    arm["azimuths_deg"],
                    (uplot.Series(label="azimuth (deg)"), _u_series(), uplot.Series(label="visual input", stroke="orange")),
                    title="shoulder: reach field over azimuth (u, max over distance; its visual input)",
                    x_label="azimuth from the shoulder (deg)",
                    incrs=_DEGREE_INCRS,
                ),
                "distance": _field_plot(
                    gui,
                    arm["distances_m"],
                    (uplot.Series(label="distance (m)"), _u_series()),
                    title="elbow: reach field over distance (u, max over azimuth)",
                    x_label="distance from the shoulder (m)",
                    incrs=(0.05, 0.1, 0.2),
                ),
                "steering": _field_plot(
                    gui,
                    arm["steering_angles_deg"],
                    (uplot.Series(label="direction (deg)"), _u_series(), uplot.Series(label="proprio: target direction + free space", stroke="teal")),
                    title="palm: steering field over the palm's direction of travel (u; its input)",
                    x_label="palm's direction of travel (deg)",
                    incrs=_DEGREE_INCRS,
                ),
                "legend": gui.add_markdown(ARM_LEGEND),
            }
        return self._arm_gui

    def _draw_static_arm(self, level, items: list[dict]) -> None:
        """The table top (over the level's arena), a faint line at the arm's full reach, the
        elbow's ruler and the two profiles' labels, then the items."""
        scene, a, arm = self.client.scene, level.arena, self.arm
        (x0, y0), ruler_y = arm["shoulder"], a.ymin - ARM_RULER_GAP_M
        self._fit_camera((a.xmin, ruler_y - 0.06, max(a.xmax, x0 + arm["distances_m"][-1]) + 0.04, a.ymax))  # the ruler and its labels in view
        w, h = a.xmax - a.xmin, a.ymax - a.ymin
        distances = arm["distances_m"]
        reach = arm["upper_m"] + arm["forearm_m"]
        arc = [(x0 + reach * math.cos(t), y0 + reach * math.sin(t), 0.002) for t in np.radians(np.linspace(0.0, 180.0, 61))]
        static_key = ((a.xmin, a.ymin, a.xmax, a.ymax), tuple(distances), reach)
        if static_key != self._arm_static_key:  # another arm level's table: made anew
            self._remove_arm_static()
            self._arm_static_key = static_key
        static = {
            "/table": lambda name: scene.add_box(name, color=(214, 200, 176), dimensions=(w, h, 0.02), position=((a.xmin + a.xmax) / 2, (a.ymin + a.ymax) / 2, -0.01)),
            "/arm_table/reach": lambda name: scene.add_line_segments(name, np.array([[p, q] for p, q in zip(arc[:-1], arc[1:])]), colors=(150, 130, 100), thickness=0.003),
            "/arm_table/ruler": lambda name: scene.add_box(name, color=(120, 120, 120), dimensions=(distances[-1] - distances[0] + 0.01, 0.004, 0.002), position=(x0 + (distances[0] + distances[-1]) / 2, ruler_y - 0.02, 0.001)),
            "/arm_table/label_azimuth": lambda name: scene.add_label(name, "shoulder: field over azimuth", position=(x0 - ARM_FAN_RADIUS_M, y0 - 0.06, 0.02), anchor="center-right"),
            "/arm_table/label_distance": lambda name: scene.add_label(name, "elbow: field over distance", position=(x0 + (distances[0] + distances[-1]) / 2, ruler_y - 0.04, 0.0), anchor="top-center"),
            "/arm_table/label_near": lambda name: scene.add_label(name, f"{distances[0]:.2f} m", position=(x0 + distances[0] - 0.01, ruler_y, 0.0), anchor="center-right"),
            "/arm_table/label_far": lambda name: scene.add_label(name, f"{distances[-1]:.2f} m", position=(x0 + distances[-1] + 0.01, ruler_y, 0.0), anchor="center-left"),
        }
        for name, add in static.items():
            if name not in self._arm_static:  # the table does not move: made once per arm session
                add(name)
                self._arm_static.append(name)
        self._draw_items(items)

    def _remove_arm_static(self) -> None:
        for name in self._arm_static:
            self.client.scene.remove_by_name(name)
        self._arm_static, self._arm_static_key = [], None

    def _arm_moving(self) -> dict:
        """The shoulder, upper arm, elbow, forearm, palm, goal, trail, the ghost's palm and the
        two profiles' bars: made once (per arm geometry) and then moved."""
        arm = self.arm
        key = (arm["upper_m"], arm["forearm_m"], tuple(arm["azimuths_deg"]), tuple(arm["distances_m"]))
        if self._arm_nodes is not None and self._arm_nodes["key"] != key:
            for node in _all_nodes(self._arm_nodes):
                node.remove()
            self._arm_nodes = None
        if self._arm_nodes is None:
            scene = self.client.scene
            (x0, y0), ruler_y = arm["shoulder"], self.level.arena.ymin - ARM_RULER_GAP_M
            fan = [(x0 + ARM_FAN_RADIUS_M * math.cos(math.radians(a)), y0 + ARM_FAN_RADIUS_M * math.sin(math.radians(a))) for a in arm["azimuths_deg"]]
            self._arm_nodes = {
                "key": key,
                "fan": fan,  # where each azimuth bar stands (not a scene node)
                "shoulder": scene.add_icosphere("/arm/shoulder", radius=0.035, color=(90, 90, 110), position=(x0, y0, ARM_Z_M)),
                "upper": scene.add_cylinder("/arm/upper", radius=0.018, height=arm["upper_m"], color=(235, 235, 235)),
                "elbow": scene.add_icosphere("/arm/elbow", radius=0.022, color=(90, 90, 110)),
                "forearm": scene.add_cylinder("/arm/forearm", radius=0.015, height=arm["forearm_m"], color=(235, 235, 235)),
                "palm": scene.add_icosphere("/arm/palm", radius=0.025, color=(217, 72, 15)),
                "goal": scene.add_cylinder("/arm/goal", radius=0.045, height=0.004, color=(200, 20, 60), opacity=0.7, visible=False),
                "trail": scene.add_line_segments("/arm/trail", np.zeros((1, 2, 3)), colors=(108, 142, 191), thickness=0.006, visible=False),
                "ghost": scene.add_icosphere("/arm/ghost", radius=0.025, color=(150, 150, 150), opacity=0.4, visible=False),
                "steer": scene.add_line_segments("/arm/steer", _arrow((0.0, 0.0), 0.0), colors=ARM_STEER, thickness=0.008, visible=False),
                "ruler_palm": scene.add_icosphere("/arm/ruler_palm", radius=0.011, color=(40, 40, 40), position=(x0, ruler_y - 0.025, 0.011)),
                "azimuth_bars": [
                    scene.add_box(f"/arm/azimuth/bar{j:02d}", color=ARM_BELOW, dimensions=(0.012, 0.004, 0.004), wxyz=_yaw(float(angle)), position=(*fan[j], 0.002))
                    for j, angle in enumerate(arm["azimuths_deg"])
                ],
                "distance_bars": [
                    scene.add_box(f"/arm/distance/bar{j:02d}", color=ARM_BELOW, dimensions=(0.007, 0.02, 0.004), position=(x0 + float(d), ruler_y, 0.002))
                    for j, d in enumerate(arm["distances_m"])
                ],
            }
        return self._arm_nodes

    def _draw_arm(self) -> None:
        snap, level, arm = self.frame, self.level, self.arm
        ghost = snap.get("ghost")
        layout = (level.name, "arm", tuple((i["id"], i["kind"], i["x"], i["y"], i.get("collected")) for i in snap["items"]))
        if layout != self._drawn_layout:
            self._draw_static_arm(level, snap["items"])
            self._drawn_layout = layout
        view, nodes = snap["arm"], self._arm_moving()
        shoulder = (float(arm["shoulder"][0]), float(arm["shoulder"][1]))
        elbow, hand = (float(view["elbow"][0]), float(view["elbow"][1])), (float(view["hand"][0]), float(view["hand"][1]))
        nodes["shoulder"].visible = True
        for name, (p, q) in (("upper", (shoulder, elbow)), ("forearm", (elbow, hand))):
            segment = nodes[name]
            segment.position = ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2, ARM_Z_M)
            segment.wxyz = _lying(math.atan2(q[1] - p[1], q[0] - p[0]))
            segment.visible = True
        nodes["elbow"].position = (*elbow, ARM_Z_M)
        nodes["palm"].position = (*hand, ARM_Z_M)
        nodes["elbow"].visible = nodes["palm"].visible = True
        goal = view.get("goal")
        if goal is not None:
            nodes["goal"].position = (float(goal[0]), float(goal[1]), 0.002)
        nodes["goal"].visible = goal is not None
        direction = (view.get("steering") or {}).get("decision_deg")
        if direction is not None:
            nodes["steer"].points = _arrow(hand, float(direction))
        nodes["steer"].visible = direction is not None
        _draw_trail(nodes["trail"], snap["trail"])
        if ghost is not None:
            g = ghost["robot"]
            nodes["ghost"].position = (g["x"], g["y"], ARM_Z_M)
        nodes["ghost"].visible = ghost is not None
        ruler_y = level.arena.ymin - ARM_RULER_GAP_M
        nodes["ruler_palm"].position = (shoulder[0] + math.hypot(hand[0] - shoulder[0], hand[1] - shoulder[1]), ruler_y - 0.025, 0.011)
        nodes["ruler_palm"].visible = True
        by_azimuth = np.asarray(view["field_by_azimuth"], dtype=float)
        by_distance = np.asarray(view["field_by_distance"], dtype=float)
        for bar, (fx, fy), u in zip(nodes["azimuth_bars"], nodes["fan"], by_azimuth):
            height = _arm_bar_height(u)
            bar.dimensions = (0.012, 0.004, height)
            bar.position = (fx, fy, height / 2)
            bar.color = ARM_ABOVE if u > 0.0 else ARM_BELOW  # viser sends a prop only when it changes
            bar.visible = True
        for bar, d, u in zip(nodes["distance_bars"], arm["distances_m"], by_distance):
            height = _arm_bar_height(u)
            bar.dimensions = (0.007, 0.02, height)
            bar.position = (shoulder[0] + float(d), ruler_y, height / 2)
            bar.color = ARM_ABOVE if u > 0.0 else ARM_BELOW
            bar.visible = True
        field, panel = snap["field"], self._arm_panel()  # the reach field's azimuth profiles of u and its visual input
        panel["azimuth"].data = (np.asarray(arm["azimuths_deg"], dtype=float), np.array(field["u"]), np.array(field["visual"]))
        panel["distance"].data = (np.asarray(arm["distances_m"], dtype=float), by_distance)
        steering = view.get("steering")
        if steering is not None:  # the palm's steering field: u and its input, over the palm's directions
            panel["steering"].data = (np.asarray(arm["steering_angles_deg"], dtype=float), np.array(steering["u"], dtype=float), np.array(steering["input"], dtype=float))
        store = snap.get("store") or {"ok": True}
        warning = "" if store.get("ok", True) else f" · **records cannot be written ({store['kind']}): the arm waits**"
        self.status.content = (
            f"state **{snap['state']}** · profile **{snap['profile']}** · stars {snap['score']['stars']} · bumps {snap['bumps']}"
            f" · shoulder {view['shoulder_deg']:.0f}° · elbow {view['elbow_deg']:.0f}°{warning}"
        )


def _u_series() -> Any:
    """The line of a field's activation u, the same in every plot (a fresh one per plot)."""
    return uplot.Series(label="u", stroke="black", width=2)


_DEGREE_INCRS = (15.0, 30.0, 45.0, 90.0)  # the tick steps of an axis in degrees


def _field_plot(gui: Any, x: Any, series: tuple, *, title: str, x_label: str, incrs: tuple[float, ...], x_range: tuple[float, float] | None = None) -> Any:
    """A panel plot of a field's profiles over one of its axes (the console's every uPlot): ``x``
    the cells, ``series`` the x series then one per line (all zeros until the first frame), the
    x scale fixed to ``x_range`` (the cells' first and last by default) and not uPlot's default
    time axis, y the activation, auto-ranged."""
    x = np.asarray(x, dtype=float)
    zeros = np.zeros(len(x))
    low, high = x_range if x_range is not None else (float(x[0]), float(x[-1]))
    return gui.add_uplot(
        (x, *(zeros for _ in series[1:])),
        series,
        title=title,
        scales={"x": uplot.Scale(time=False, auto=False, range=(low, high)), "y": uplot.Scale(auto=True)},
        axes=(uplot.Axis(label=x_label, incrs=incrs), uplot.Axis(label="activation")),
        aspect=1.6,
    )


def _arrow(origin: tuple[float, float], direction_deg: float) -> np.ndarray:
    """An arrow (line segments, at the arm's height) from the palm's edge ``direction_deg`` on:
    the shaft and two barbs."""
    a = math.radians(direction_deg)
    start = (origin[0] + 0.03 * math.cos(a), origin[1] + 0.03 * math.sin(a), ARM_Z_M)
    tip = (origin[0] + ARM_STEER_M * math.cos(a), origin[1] + ARM_STEER_M * math.sin(a), ARM_Z_M)
    barbs = [(tip[0] - 0.025 * math.cos(a + b), tip[1] - 0.025 * math.sin(a + b), ARM_Z_M) for b in (0.5, -0.5)]
    return np.array([[start, tip], [tip, barbs[0]], [tip, barbs[1]]], dtype=np.float32)


def _arm_bar_height(u: float) -> float:
    """An arm profile's bar: its activation above ARM_U_FLOOR, at least 4 mm (it stays visible)."""
    return 0.004 + ARM_BAR_M_PER_UNIT * max(float(u) - ARM_U_FLOOR, 0.0)


def _arm_handles(panel: dict | None) -> list:
    return [handle for key, handle in (panel or {}).items() if key != "key"]


def _all_nodes(nodes: dict | None) -> list:
    """Every scene handle in a moving-nodes dict (lists of bars included)."""
    found: list = []
    for key, value in (nodes or {}).items():
        if key in ("key", "fan"):
            continue
        found.extend(value if isinstance(value, list) else [value])
    return found


class ViserConsole:
    def __init__(self, live: LiveSessions, host: str = "127.0.0.1", port: int = 8080) -> None:
        self.live = live
        self.loop = asyncio.get_running_loop()  # made in the app's lifespan, on its loop
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        # no share URL whatever a client sends, 1 MB messages, its own origin only
        self.guard = lock_down(
            self.server,
            max_message_bytes=MAX_MESSAGE_BYTES,
            allowed_origins=same_origin(),
            allowed_hosts=LOOPBACK if host in LOOPBACK else None,  # on loopback: no rebound name
            max_connections=MAX_CONNECTIONS,
            max_per_address=MAX_PER_ADDRESS,
            admit_within_s=UNLOCK_WITHIN_S,
        )
        self.attempts = TokenAttempts()  # counted here, on the server: a page cannot reset them
        self.url = f"http://{'localhost' if host in ('127.0.0.1', '::1') else host}:{self.server.get_port()}/"
        self._tokens: dict[str, str] = {}  # token -> therapist
        self._token_of: dict[str, str] = {}  # therapist -> token
        self._tokens_lock = threading.Lock()
        self.views: dict[int, ConsoleView] = {}  # client id -> its unlocked console
        self._views_lock = threading.Lock()
        self._unlocking: dict[str, int] = {}  # therapist -> unlocks under way (their places reserved)
        self._stop = threading.Event()
        # what every client starts with (also a locked one): the default arena, nothing of a session
        position, look_at, fov = camera_for(DEFAULT_ARENA)
        camera = self.server.initial_camera
        camera.up, camera.fov, camera.look_at, camera.position = (0.0, 0.0, 1.0), fov, look_at, position
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self.thread = threading.Thread(target=self._run, name="bindbot-viser", daemon=True)
        self.thread.start()

    # -------------------------------------------------------------- access
    def token_for(self, username: str) -> str:
        """This therapist's console token (made on first use, kept while the server runs)."""
        with self._tokens_lock:
            token = self._token_of.get(username)
            if token is None:
                token = secrets.token_urlsafe(16)
                self._token_of[username] = token
                self._tokens[token] = username
            return token

    def owner_for(self, token: str) -> str | None:
        """The therapist whose token this is, or None (compared in constant time)."""
        token = (token or "").strip()
        with self._tokens_lock:
            known = list(self._tokens.items())
        owner = None
        for candidate, username in known:
            if secrets.compare_digest(candidate.encode(), token.encode()):
                owner = username
        return owner

    def _on_connect(self, client) -> None:
        # no aiming here: a client that has not unlocked keeps the default camera
        gui = client.gui
        note = gui.add_markdown("**bindbot console** — paste your access token (the therapist page shows it beside the console link) and press Enter or Unlock")
        # multi-line: Enter reaches the server as a line break in the value (the module's docstring)
        box = gui.add_text("Access token", initial_value="", multiline=True)
        unlock = gui.add_button("Unlock")
        # viser's page reconnects at once when a connection is closed after too many wrong tokens,
        # so the closing connection's message is never read: the new one says it
        address = self.guard.address_of(client.client_id)
        tried = self.attempts.address_tries(address) if address is not None else 0
        message = gui.add_markdown(
            f"*{tried} wrong token{'s' if tried != 1 else ''} tried from this address lately (a connection is closed after "
            f"{self.attempts.per_connection}): copy the token from the therapist page*" if tried else ""
        )
        one_at_a_time = threading.Lock()  # Enter and a click, both at once, are two tries in turn

        def try_unlock(_event=None) -> None:
            with one_at_a_time:
                check(box.value.replace("\r", "").replace("\n", ""))

        def typed(_event=None) -> None:
            value = box.value
            if "\n" not in value and "\r" not in value:
                return
            with one_at_a_time:
                token = value.replace("\r", "").replace("\n", "")
                if client.client_id not in self.views:
                    box.value = token  # the line break out of the box (its update has none: no try)
                check(token)

        def check(token: str) -> None:
            if client.client_id in self.views or self.guard.is_closing(client.client_id):
                return
            owner = self.owner_for(token)
            if owner is None:
                verdict = self.attempts.wrong(client.client_id, self.guard.address_of(client.client_id))
                if verdict.should_close:  # the 6th wrong try on a connection; slowed after 20 from an address
                    message.content = "*too many wrong tokens: this connection is closed*"
                    self.guard.disconnect(client.client_id, code=1008, reason="too many wrong tokens", delay_s=verdict.delay_s)
                else:
                    message.content = f"*wrong token* ({verdict.connection_tries} of {self.attempts.per_connection})"
                return
            with self._views_lock:  # counted and reserved at once: unlocks at the same moment cannot all pass
                open_here = sum(view.owner == owner for view in self.views.values()) + self._unlocking.get(owner, 0)
                if open_here >= MAX_CONSOLES_PER_THERAPIST:  # one therapist cannot slow the others' consoles
                    message.content = f"*{owner} has {open_here} consoles open already: close one first*"
                    return
                self._unlocking[owner] = self._unlocking.get(owner, 0) + 1
            try:
                self.attempts.right(client.client_id)
                self.guard.admit(client.client_id)
                for handle in (note, box, unlock, message):
                    handle.remove()
                self.unlock(client, owner)
            finally:
                with self._views_lock:
                    self._unlocking[owner] -= 1

        unlock.on_click(try_unlock)
        box.on_update(typed)

    def unlock(self, client, owner: str) -> ConsoleView:
        view = ConsoleView(self, client, owner)
        with self._views_lock:
            self.views[client.client_id] = view
        if not self.guard.is_connected(client.client_id):  # it left while unlocking: its
            self._drop(client.client_id)  # disconnect callback has run already
        return view

    def _on_disconnect(self, client) -> None:
        self.attempts.forget(client.client_id)  # the address's count stays
        self._drop(client.client_id)

    def _drop(self, client_id: int) -> None:
        with self._views_lock:
            view = self.views.pop(client_id, None)
        if view is not None:
            view.close()
            if view.sink is not None:
                self.live.remove_sink(view.sink)

    # -------------------------------------------------------------- camera
    @staticmethod
    def _aim(client, bounds: tuple[float, float, float, float]) -> None:
        position, look_at, fov = camera_for(bounds)
        try:
            with client.atomic():
                client.camera.up_direction = (0.0, 0.0, 1.0)
                client.camera.fov = fov
                client.camera.position = position  # (this setter drags look_at along: set it after)
                client.camera.look_at = look_at
        except Exception:  # a client leaving meanwhile
            pass

    def call(self, coroutine: Coroutine, timeout: float = 5.0) -> Any:
        """Run ``coroutine`` on the server's event loop from the console's threads; its result."""
        return asyncio.run_coroutine_threadsafe(coroutine, self.loop).result(timeout)

    @staticmethod
    def _label(live: LiveSession) -> str:
        # no play code: the console is for steering, and a code would let its reader join as the child
        return " ".join(part for part in (f"#{live.id}", live.child, live.level_name) if part)

    # -------------------------------------------------------------- drawing
    def _run(self) -> None:
        while not self._stop.wait(1.0 / REDRAW_HZ):
            with self._views_lock:
                views = list(self.views.values())
            connected = self.server.get_clients()
            for view in views:
                client_id = getattr(view.client, "client_id", None)
                if client_id is not None and client_id not in connected:
                    self._drop(client_id)  # gone (its disconnect callback drops it too)
                    continue
                try:
                    if view.tunes_due():  # sent beside the drawing: a slow store must not stall it
                        view.submit_flush()
                    view.refresh_choices()
                    view.draw()
                except Exception:  # a session ending mid-draw, a client leaving: next round
                    time.sleep(0.05)

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(timeout=5)
        with self._views_lock:
            views = list(self.views.values())
        for view in views:
            view.close()
        self.server.stop()


def _draw_trail(node: Any, trail: list) -> None:
    """The path so far as line segments just above the floor (hidden until it has two points)."""
    points = np.array(trail, dtype=float)
    if len(points) >= 2:
        points = np.column_stack([points, np.full(len(points), 0.003)])
        node.points = np.stack([points[:-1], points[1:]], axis=1)
    node.visible = len(points) >= 2


def _timing_slider(gui: Any, label: str, param: Param) -> Any:
    """A slider over a declared timing parameter's range (engine/params.py)."""
    return gui.add_slider(label, min=param.low, max=param.high, step=0.05, initial_value=param.default)
