"""Shared fixtures. ``database_url``: a fresh, empty database for each test, on SQLite always and
on PostgreSQL too when BINDBOT_TEST_DATABASE_URL names a server (each test then gets a schema
of its own, dropped afterwards)."""

from __future__ import annotations

import os
import uuid

import pytest

POSTGRES_URL = os.environ.get("BINDBOT_TEST_DATABASE_URL")
BACKENDS = ["sqlite"] + (["postgresql"] if POSTGRES_URL else [])


@pytest.fixture(params=BACKENDS)
def database_url(request, tmp_path):
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'records.db'}"
        return
    from sqlalchemy import create_engine, text

    from game.store.database import database_url as normalised

    base = normalised(POSTGRES_URL)
    schema = f"test_{uuid.uuid4().hex[:12]}"
    admin = create_engine(base)
    with admin.begin() as connection:
        connection.execute(text(f'CREATE SCHEMA "{schema}"'))
    # psycopg passes "options" to the server: this test's tables go to its own schema
    yield f"{base}{'&' if '?' in base else '?'}options=-csearch_path%3D{schema}"
    with admin.begin() as connection:
        connection.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
    admin.dispose()
