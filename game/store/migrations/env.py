"""Alembic environment for bindbot's records.

Run by the application (``game.store.database.upgrade`` hands over a connection) or by hand
(``alembic -c game/store/alembic.ini upgrade head``, URL from $BINDBOT_DATABASE_URL).
"""

from __future__ import annotations

from alembic import context
from sqlalchemy import text

from game.store.database import make_engine
from game.store.models import Base

config = context.config
target_metadata = Base.metadata


def _run(connection) -> None:
    if connection.dialect.name == "postgresql":
        # two processes opening a fresh database at once: one migrates, the other waits
        connection.execute(text("SELECT pg_advisory_xact_lock(4242424242)"))
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        render_as_batch=connection.dialect.name == "sqlite",  # SQLite alters tables by copying
        compare_type=True,
    )
    with context.begin_transaction():
        context.run_migrations()


connection = config.attributes.get("connection")
if connection is not None:
    _run(connection)
else:
    engine = make_engine(None)
    with engine.begin() as own:
        _run(own)
    engine.dispose()
