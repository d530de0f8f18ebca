"""Where the records live and how the schema gets there.

The URL comes from ``BINDBOT_DATABASE_URL`` (e.g. ``postgresql://user:pw@host/db``; a plain
``postgresql://`` uses the psycopg 3 driver) or defaults to SQLite in ``./data/bindbot.db``.
SQLite runs in WAL mode (readers never block the writer, and a commit survives the process
being killed), with foreign keys on. The schema is brought to the newest Alembic revision on
first use; the migrations ship inside the package (``game/store/migrations``), so this works
from an installed checkout too.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlalchemy import Engine, create_engine, event, inspect, text
from sqlalchemy.engine import make_url

if TYPE_CHECKING:
    from alembic.config import Config

ENV_URL = "BINDBOT_DATABASE_URL"
DEFAULT_PATH = Path("data") / "bindbot.db"
HERE = Path(__file__).resolve().parent
ALEMBIC_INI = HERE / "alembic.ini"
# The newest migration in migrations/versions (a test keeps the two equal). Knowing it here lets
# every start check the schema with one query instead of loading Alembic (~0.2 s).
HEAD_REVISION = "0003"


def database_url(url: str | None = None) -> str:
    """The URL to use: the argument, else $BINDBOT_DATABASE_URL, else ./data/bindbot.db."""
    url = url or os.environ.get(ENV_URL) or f"sqlite:///{DEFAULT_PATH}"
    for plain in ("postgresql://", "postgres://"):
        if url.startswith(plain):
            url = "postgresql+psycopg://" + url[len(plain) :]
    return url


def describe_url(url: str) -> str:
    """The URL with any password hidden, for messages."""
    return make_url(url).render_as_string(hide_password=True)


# A test hook for the faults a mount cannot make: when this names a JSON file, each SQLite
# transaction first applies it ({"read_only": true} -> SQLite's own query_only mode, which fails
# writes with SQLITE_READONLY; {"full": true} -> max_page_count at the current size, which fails
# growth with SQLITE_FULL). The errors are SQLite's, so the server's handling is the real one.
ENV_FAULTS = "BINDBOT_STORE_FAULTS"

# PostgreSQL's own limits (SQLite has its busy timeout): see _postgres_limits
STATEMENT_TIMEOUTS = 20  # a statement may run this many lock waits
MIN_STATEMENT_S = 5.0
CONNECT_TIMEOUT_S = 10  # libpq's connect_timeout, whole seconds
TCP_USER_TIMEOUT_MS = 10_000  # libpq's tcp_user_timeout: data unacknowledged this long ends the connection


def error_line(error: BaseException) -> str:
    """The database's own first line of an error, without SQLAlchemy's statement and parameters
    (which could hold a password's hash); the error type's name when it says nothing."""
    said = str(getattr(error, "orig", None) or error).strip()
    return said.splitlines()[0] if said else type(error).__name__


def make_engine(url: str | None = None, *, busy_timeout_s: float = 30.0, pool_size: int | None = None) -> Engine:
    """An engine for ``url``. ``busy_timeout_s``: how long an SQLite write waits for another
    process's lock before it fails with "database is locked"."""
    url = database_url(url)
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        options = {} if pool_size is None else {"pool_size": pool_size, "max_overflow": 0}
        engine = create_engine(url, connect_args={"timeout": busy_timeout_s}, **options)
        busy_ms = int(busy_timeout_s * 1000)
        event.listen(engine, "connect", lambda connection, _record: _sqlite_pragmas(connection, busy_ms))
        if os.environ.get(ENV_FAULTS):
            event.listen(engine, "begin", _inject_faults)
        return engine
    options = {} if pool_size is None else {"pool_size": pool_size, "max_overflow": 0}
    return create_engine(url, pool_pre_ping=True, connect_args=_postgres_limits(parsed, busy_timeout_s), **options)


def _postgres_limits(parsed: Any, busy_timeout_s: float) -> dict[str, Any]:
    """A lock held by another program fails a statement after ``busy_timeout_s`` ("locked",
    SQLSTATE 55P03), as SQLite's busy timeout does, and no statement runs past
    STATEMENT_TIMEOUTS times that (at least MIN_STATEMENT_S): without them a record write
    behind a table lock waited for ever while the game went on. Options the URL gives come first."""
    if parsed.get_backend_name() != "postgresql":
        return {}
    busy_ms = max(1, int(busy_timeout_s * 1000))
    statement_ms = max(int(MIN_STATEMENT_S * 1000), busy_ms * STATEMENT_TIMEOUTS)
    ours = f"-c lock_timeout={busy_ms} -c statement_timeout={statement_ms}"
    given = parsed.query.get("options")
    given = " ".join(given) if isinstance(given, tuple) else given
    limits = {"options": f"{given} {ours}" if given else ours, "connect_timeout": CONNECT_TIMEOUT_S}
    if "tcp_user_timeout" not in parsed.query:
        # a server whose host is gone answers nothing, and the kernel would retry for about 15
        # minutes before a statement failed: libpq drops the connection after this instead
        limits["tcp_user_timeout"] = TCP_USER_TIMEOUT_MS
    return limits


def _sqlite_pragmas(dbapi_connection, busy_ms: int) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    # NORMAL in WAL mode: a commit is safe against the process dying (not against power loss,
    # which would need FULL and an fsync per event)
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={busy_ms}")
    cursor.close()


def _inject_faults(connection) -> None:
    import json

    try:
        faults = json.loads(Path(os.environ[ENV_FAULTS]).read_text())
    except (OSError, ValueError):
        faults = {}
    raw = connection.connection.dbapi_connection
    raw.execute(f"PRAGMA query_only={1 if faults.get('read_only') else 0}")
    pages = raw.execute("PRAGMA page_count").fetchone()[0]
    raw.execute(f"PRAGMA max_page_count={pages if faults.get('full') else 1073741823}")


def alembic_config() -> "Config":
    """Alembic's configuration for the packaged migrations (wherever the package is installed)."""
    from alembic.config import Config

    config = Config(str(ALEMBIC_INI))
    config.set_main_option("script_location", str(HERE / "migrations"))
    return config


def head_revision() -> str:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(alembic_config()).get_current_head()


def current_revision(engine: Engine) -> str | None:
    """The revision the database is at (None: no schema yet)."""
    with engine.connect() as connection:
        if not inspect(connection).has_table("alembic_version"):
            return None
        return connection.execute(text("SELECT version_num FROM alembic_version")).scalar()


def upgrade(engine: Engine) -> None:
    """Bring the schema to the newest revision (nothing to do when it is there already)."""
    revision = current_revision(engine)
    if revision == HEAD_REVISION:
        return
    from alembic import command
    from alembic.util.exc import CommandError

    config = alembic_config()
    try:
        with engine.begin() as connection:
            config.attributes["connection"] = connection
            command.upgrade(config, "head")
    except CommandError as error:  # a revision this bindbot does not know: made by a newer one
        raise NewerSchema(f"it was made by a newer bindbot (schema {revision}; this one knows up to {HEAD_REVISION}): use that version ({error})") from None


class NewerSchema(Exception):
    """The database's schema is one this bindbot does not know."""
