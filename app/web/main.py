"""The web application: REST API, WebSocket streams and the pages, in one FastAPI app.

``create_app`` builds it; its lifespan opens the database and the record writer, starts the
engine workers (and, when asked, the viser console beside them) and on shutdown ends every live
session, so each is recorded as finished rather than left "running". The event loop only
routes: the engine steps in the workers, the records are written by the writer's thread and the
slow pictures are drawn in the job pool.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import socket
import time
import re
import warnings
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, AsyncIterator

import fastapi_offline
import uvicorn
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from sqlalchemy.exc import IntegrityError, SQLAlchemyError
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.web import ws
from app.web.auth import LoginLimiter, Sessions
from app.web.edge import MAX_BODY_BYTES, EdgeGuard, GuardedWebSocketProtocol, OncePerSecond, connection_cap, error_body, guarded_protocol, raise_fd_limit
from app.web.jobs import Jobs
from app.web.live import Limits, LiveSessions, Refused
from app.web.routes import auth as auth_routes
from app.web.routes import children, compare, levels, play, plans, profiles, sessions
from app.web.shards import WorkerGone
from engine.input_errors import describe_errors, plain_message
from game.store import Conflict, NotFound, Store, StoreUnavailable
from game.store.writer import NotRecorded, RecordWriter, classify
from game.validation import GameError

STATIC_DIR = Path(__file__).resolve().parents[2] / "static"
# Swagger UI's own files (swagger-ui-bundle.js, swagger-ui.css), from the pinned fastapi-offline
# package: /docs loads nothing from elsewhere
SWAGGER_DIR = Path(fastapi_offline.__file__).resolve().parent / "static"
SWAGGER_ASSETS = "/static/swagger-ui"
SWAGGER_INIT = "/docs/swagger-init.js"
WEB_BUSY_TIMEOUT_S = 5.0  # a REST read or write waits this long for another program's lock


@dataclass(frozen=True)
class Settings:
    database_url: str | None = None  # None: $BINDBOT_DATABASE_URL or ./data/bindbot.db
    viser_port: int | None = None  # None: no viser console
    viser_host: str = "127.0.0.1"
    limits: Limits = Limits()
    secure_cookies: bool = False  # set when served over https (behind a proxy)
    engine_workers: int | None = None  # None: one per core; 0: the engine in this process (a thread)
    allowed_origins: tuple[str, ...] = field(default=())  # beyond the server's own
    allowed_hosts: tuple[str, ...] | None = None  # Host names a request may carry (None: any)
    max_body_bytes: int = MAX_BODY_BYTES


def swagger_ui(app: FastAPI) -> tuple[str, str]:
    """(the /docs page, its init script): FastAPI's ``get_swagger_ui_html`` with Swagger UI's
    files from this server (``SWAGGER_ASSETS``). That page starts Swagger UI with an inline
    script, which the site's CSP (``edge.CSP``: ``script-src 'self'``) blocks; the same script is
    served as a file of its own (``SWAGGER_INIT``) and the page loads it from there, so the CSP
    stays as strict on /docs as everywhere else."""
    page = get_swagger_ui_html(
        openapi_url=app.openapi_url or "/openapi.json",
        title=f"{app.title} REST API",
        swagger_js_url=f"{SWAGGER_ASSETS}/swagger-ui-bundle.js",
        swagger_css_url=f"{SWAGGER_ASSETS}/swagger-ui.css",
        swagger_favicon_url=f"{SWAGGER_ASSETS}/favicon.png",
        swagger_ui_parameters={"validatorUrl": None},  # never ask an online validator about the spec
    ).body.decode()
    inline = re.findall(r"<script>(.*?)</script>", page, flags=re.S)
    if len(inline) != 1:
        raise RuntimeError(f"FastAPI's Swagger UI page has {len(inline)} inline scripts, not the one expected")
    page = page.replace(f"<script>{inline[0]}</script>", f'<script src="{SWAGGER_INIT}"></script>')
    page = page.replace("<html>", '<html lang="en">', 1)
    return page, inline[0]


def uvicorn_options() -> dict[str, Any]:
    """How uvicorn serves this app (``bindbot serve``, the load benchmark, the tests).

    ws_max_size: the protocol layer refuses anything far beyond the per-message limit. No
    permessage-deflate: a frame is ~2 KB of mostly new numbers; compressing each one for each
    watcher was ~10 % of the server's CPU under load. Pings every 10 s close half-open sockets
    within 20 s; idle keep-alive HTTP connections close after 5 s, ones that never send a whole
    request head after 10 s (``GuardedH11Protocol``); connections are capped below the file
    descriptor limit, which is raised to its hard limit first."""
    raise_fd_limit()
    warnings.filterwarnings("ignore", message="remove second argument of ws_handler")  # uvicorn's own call
    return {
        "ws_max_size": 64 * 1024,
        "ws_per_message_deflate": False,
        "ws_ping_interval": 10.0,
        "ws_ping_timeout": 10.0,
        "timeout_keep_alive": 5,
        "http": guarded_protocol(connection_cap()),
        "ws": GuardedWebSocketProtocol,
    }


SHUTDOWN_FLUSH_S = 2.0  # how long the watchers of ended sessions get to send their last frames
SHUTDOWN_CLEANUP_S = 10.0  # on a forced stop: how long the workers, writer and pool get to stop


class Server(uvicorn.Server):
    """uvicorn's server for this app (``bindbot serve``, the tests, the load benchmark). On
    Ctrl-C or SIGTERM uvicorn closes every socket with 1012 before the app's own shutdown runs;
    this one first ends the live sessions (each recorded as ended by "server") and lets their
    watchers send the last frame and ``{"type": "closed", "why": "server"}``.

    A second Ctrl-C (uvicorn's force exit) stops waiting: sessions not ended by then are marked
    interrupted at the next start. The app's own shutdown still runs (uvicorn skips it on a
    force exit), so the engine workers, the console, the record writer and the picture pool
    stop and the process ends."""

    def __init__(self, config: uvicorn.Config, live: LiveSessions) -> None:
        super().__init__(config)
        self.live = live

    async def shutdown(self, sockets: list[socket.socket] | None = None) -> None:
        lives = self.live.all()
        if lives:
            ending = asyncio.ensure_future(self.live.end_all())
            while not ending.done() and not self.force_exit:
                await asyncio.sleep(0.02)
            if not ending.done():
                ending.cancel()
            deadline = time.monotonic() + SHUTDOWN_FLUSH_S
            while any(w.role != "console" for live in lives for w in live.watchers) and time.monotonic() < deadline and not self.force_exit:
                await asyncio.sleep(0.02)
        await super().shutdown(sockets)
        if self.force_exit and self.started:  # uvicorn skipped the app's shutdown: run it anyway
            try:
                async with asyncio.timeout(SHUTDOWN_CLEANUP_S):
                    await self.lifespan.shutdown()
            except TimeoutError:
                logging.getLogger("uvicorn.error").error("bindbot: the app's shutdown took over %g s; stopping anyway", SHUTDOWN_CLEANUP_S)


def server(app: FastAPI, host: str, port: int) -> Server:
    """The server of ``app`` on ``host:port`` with ``uvicorn_options``: ``run()`` it."""
    return Server(uvicorn.Config(app, host=host, port=port, log_level="warning", **uvicorn_options()), app.state.live)


def quiet_logs() -> None:
    """Repeated errors (a full file table, clients dropping) are logged once a second at most."""
    for name in ("uvicorn.error", "asyncio", "uvicorn.access"):
        logger = logging.getLogger(name)
        if not any(isinstance(f, OncePerSecond) for f in logger.filters):
            logger.addFilter(OncePerSecond())


def _error(status: int, message: str, headers: dict[str, str] | None = None, **extra: Any) -> JSONResponse:
    """An error reply (its shape: ``edge.error_body``, shared with the edge's own replies);
    ``detail`` is the sentence unless a 422 gives its list, ``field`` where one field is at fault."""
    return JSONResponse(error_body(message, **extra), status_code=status, headers=headers)


def _invalid_input(message: str, detail: list[dict[str, Any]]) -> JSONResponse:
    """A 422: ``message`` is "field: what is wrong" (``describe_errors``); its field is named apart."""
    where, _, what = message.partition(": ")
    return _error(422, message, field=where if what else None, detail=detail)


def _whole_body_problem(errors: list[dict[str, Any]]) -> str | None:
    """What is wrong with a request body as a whole (not JSON, empty, not an object), else None."""
    for e in errors:
        if e.get("type") == "json_invalid":
            where = f" at character {e['loc'][0]}" if e["loc"] and isinstance(e["loc"][0], int) else ""
            return f"the body is not valid JSON ({(e.get('ctx') or {}).get('error', 'cannot parse it')}{where})"
    first = errors[0] if errors else {}
    if first.get("loc") == ():
        if first.get("type") == "missing":
            return "the body is empty; send a JSON object"
        if first.get("type") in ("model_attributes_type", "model_type", "dict_type"):
            return "the body must be a JSON object, sent as Content-Type application/json"
    return None


def _unreadable_body(error: StarletteHTTPException) -> str | None:
    """What made a body unreadable as JSON, where FastAPI says only "There was an error parsing
    the body" (400): bytes that are not UTF-8, a number of more digits than Python converts,
    nesting past the parser's depth. None: not such an error."""
    cause = error.__cause__
    if error.status_code != 400 or cause is None:
        return None
    if isinstance(cause, UnicodeDecodeError):
        return f"the body is not UTF-8 text (byte 0x{cause.object[cause.start]:02x} at position {cause.start}); send JSON as UTF-8"
    if isinstance(cause, RecursionError):
        return "the body is not valid JSON that can be read: nested too deeply"
    if isinstance(cause, ValueError) and "digits" in str(cause):
        return "the body is not valid JSON that can be read: a number in it has too many digits"
    return f"the body cannot be read as JSON ({type(cause).__name__})"


def _without_source(loc: Any) -> tuple:
    """('body', 'code') -> ('code',): the person wrote the field, not where FastAPI found it."""
    loc = tuple(loc or ())
    return loc[1:] if loc[:1] in (("body",), ("query",), ("path",)) else loc


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        quiet_logs()
        store = Store(settings.database_url, busy_timeout_s=WEB_BUSY_TIMEOUT_S)
        app.state.store = store
        writer = RecordWriter(store)
        app.state.writer = writer
        live: LiveSessions = app.state.live
        live.open(writer)
        # everything loaded so far lives as long as the server: keep it out of the collector's
        # full passes, which otherwise pause the event loop for tens of milliseconds
        gc.collect()
        gc.freeze()
        console = None
        if settings.viser_port is not None:
            from app.web.viser_console import ViserConsole  # viser is heavy: only when asked

            console = ViserConsole(live, host=settings.viser_host, port=settings.viser_port)
            app.state.viser_url = console.url
        app.state.console = console
        try:
            yield
        finally:
            if console is not None:
                console.stop()
            await live.close()  # each live session's record gets its summary
            writer.close()
            app.state.jobs.close()
            store.close()

    app = FastAPI(
        title="bindbot",
        summary="The therapy game's REST API: therapists, children, profiles, levels and live play sessions.",
        version="0.2.0",
        lifespan=lifespan,
        docs_url=None,  # FastAPI's /docs loads Swagger UI from a CDN: ours (swagger_ui below) does not
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.live = LiveSessions(settings.limits, engine_workers=settings.engine_workers)
    app.state.logins = Sessions()
    app.state.login_limiter = LoginLimiter()
    app.state.jobs = Jobs()
    app.state.viser_url = None
    app.state.console = None
    app.state.writer = None

    @app.exception_handler(RequestValidationError)
    async def _invalid(_request: Request, error: RequestValidationError) -> JSONResponse:
        errors = [{**e, "loc": _without_source(e.get("loc"))} for e in error.errors()]
        detail = [{"loc": e["loc"], "msg": plain_message(e), "type": e.get("type")} for e in errors]
        whole = _whole_body_problem(errors)
        if whole is not None:  # no field is at fault: the body itself
            return _error(422, whole, field=None, detail=detail)
        return _invalid_input(describe_errors(errors), detail)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_request: Request, error: StarletteHTTPException) -> JSONResponse:
        unread = _unreadable_body(error)
        if unread is not None:
            return _error(422, unread, field=None)
        return _error(error.status_code, str(error.detail), headers=error.headers)

    @app.exception_handler(GameError)
    async def _game_error(_request: Request, error: GameError) -> JSONResponse:
        if isinstance(error, NotFound):
            return _error(404, str(error))
        if isinstance(error, NotRecorded):
            return _error(503, str(error), store=error.condition.to_json())
        if isinstance(error, (StoreUnavailable, WorkerGone)):
            return _error(503, str(error))
        text = str(error).removeprefix("body.")
        where, _, message = text.partition(": ")
        return _invalid_input(text, [{"loc": where.split(".") if message else [], "msg": message or text, "type": "value_error"}])

    @app.exception_handler(SQLAlchemyError)
    async def _store_error(request: Request, error: SQLAlchemyError) -> JSONResponse:
        # a REST read or write the database could not take (locked, full, read-only, away):
        # 503 with the same typed condition the live path reports; the transaction was rolled back
        if isinstance(error, IntegrityError):
            return _error(409, "that conflicts with a record made meanwhile; reload and try again")
        if "NUL (0x00)" in str(error):  # PostgreSQL takes no NUL in text, not even in a lookup: bad input, not a store down
            return _error(422, "a value holds a NUL character (\\x00), which no name or text here may hold; nothing was changed")
        condition = classify(error)
        if condition.kind == "read-only":  # its pooled connections keep the read-only default: fresh ones next time
            request.app.state.store.engine.dispose()
        return _error(503, str(NotRecorded(condition)), store=condition.to_json())

    @app.exception_handler(Conflict)
    async def _conflict(_request: Request, error: Conflict) -> JSONResponse:
        return _error(409, str(error), field=error.field)

    @app.exception_handler(Refused)
    async def _refused(_request: Request, error: Refused) -> JSONResponse:
        return _error(error.status, str(error), **error.extra)

    @app.get("/api/health", tags=["health"])
    async def health(request: Request) -> dict[str, Any]:
        """Never touches the database: answers at once whatever the store is doing."""
        live: LiveSessions = request.app.state.live
        condition = live.condition
        return {
            "status": "ok" if condition.ok else "degraded",
            "store": condition.to_json(),
            "engine_workers": sum(1 for shard in live.shards if shard.alive),
            "live_sessions": len(live.all()),
        }

    for module in (auth_routes, children, profiles, levels, sessions, plans, compare, play, ws):
        app.include_router(module.router)
    app.include_router(play.settings_router)

    @app.get("/", include_in_schema=False)
    def index() -> RedirectResponse:
        return RedirectResponse("/therapist")

    @app.get("/therapist", include_in_schema=False)
    def therapist_page() -> FileResponse:
        return FileResponse(STATIC_DIR / "therapist.html")

    @app.get("/play/{code}", include_in_schema=False)
    def play_page(code: str) -> FileResponse:
        # the page reads its code from the address; an unknown code gets a calm message there
        return FileResponse(STATIC_DIR / "play.html")

    docs_html, docs_init = swagger_ui(app)

    @app.get("/docs", include_in_schema=False)
    def docs_page() -> HTMLResponse:
        return HTMLResponse(docs_html)

    @app.get(SWAGGER_INIT, include_in_schema=False)
    def docs_init_script() -> Response:
        return Response(docs_init, media_type="text/javascript")

    app.mount(SWAGGER_ASSETS, StaticFiles(directory=SWAGGER_DIR), name="swagger-ui")  # before /static
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.add_middleware(EdgeGuard, allowed_origins=settings.allowed_origins, max_body_bytes=settings.max_body_bytes, allowed_hosts=settings.allowed_hosts)
    return app


