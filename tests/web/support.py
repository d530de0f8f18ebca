"""Helpers for the web tests: a real uvicorn server on a port of its own, in a thread, and accounts."""

from __future__ import annotations

import socket
import threading
import time
from contextlib import contextmanager
from typing import Iterator

import httpx

from app.web.auth import create_therapist
from app.web.main import Settings, create_app, server
from game.store import Store

PASSWORD = "correct horse battery"


def add_therapist(database_url: str, name: str, password: str = PASSWORD) -> None:
    store = Store(database_url)
    try:
        create_therapist(store, name, password)
    finally:
        store.close()


def login(app, name: str, enter: bool = True):
    """A TestClient logged in as ``name``; only the first one enters (runs the app's lifespan),
    later ones share the running app."""
    from fastapi.testclient import TestClient

    client = TestClient(app)
    if enter:
        client.__enter__()
    response = client.post("/api/login", json={"username": name, "password": PASSWORD})
    assert response.status_code == 200, response.text
    return client


def ask(client, session_id: int, what: str = "snapshot"):
    """What the session's engine worker says (``snapshot``, ``describe``, ``layout``, ``result``),
    through an entered TestClient's portal (the session itself lives in the worker)."""
    live_sessions = client.app.state.live
    return client.portal.call(live_sessions.ask, live_sessions.get(session_id), what)


class LiveServer:
    def __init__(self, settings: Settings, port: int = 0) -> None:
        # the listening socket is bound here, on a port the kernel picks, and handed to uvicorn:
        # no gap between choosing a free port and binding it in which a test running beside this
        # one (make test runs two at a time) could take it. IPPROTO_TCP, as getaddrinfo gives:
        # asyncio sets TCP_NODELAY only on connections whose socket says so (proto 0 left
        # Nagle on: ~40 ms stalls on small WebSocket messages). ``port``: a given one instead (a
        # server started again where a stopped one was, for the pages' reconnects)
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_STREAM, socket.IPPROTO_TCP)
        self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.socket.bind(("127.0.0.1", port))
        self.port = self.socket.getsockname()[1]
        self.app = create_app(settings)
        self.server = server(self.app, "127.0.0.1", self.port)  # bindbot serve's own
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.socket]}, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://127.0.0.1:{self.port}"

    def start(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("the test server did not start")
            time.sleep(0.02)
        return self

    def ask(self, session_id: int, what: str = "snapshot"):
        """What the session's engine worker says (see ``ask``), from the test's thread."""
        import asyncio

        live_sessions = self.app.state.live
        coroutine = live_sessions.ask(live_sessions.get(session_id), what)
        return asyncio.run_coroutine_threadsafe(coroutine, live_sessions._loop).result(10)

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=20)
        self.socket.close()

    def login(self, name: str, password: str = PASSWORD) -> httpx.Client:
        client = httpx.Client(base_url=self.url, timeout=20)
        response = client.post("/api/login", json={"username": name, "password": password})
        response.raise_for_status()
        return client


@contextmanager
def live_server(database_url: str, **settings) -> Iterator[LiveServer]:
    server = LiveServer(Settings(database_url=database_url, **settings)).start()
    try:
        yield server
    finally:
        server.stop()


def wait_until(predicate, timeout: float = 10.0, what: str = "condition", every: float = 0.05):
    """Poll ``predicate`` until it gives something true, and return that; fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        found = predicate()
        if found:
            return found
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what} ({timeout} s)")
        time.sleep(every)


class CutProxy:
    """A TCP forwarder to a server that can be cut (every connection closed, new ones refused:
    the network or the server gone, as the page sees it) and mended on the same port."""

    def __init__(self, target_port: int) -> None:
        self.target, self.port, self.listener = target_port, 0, None
        self.connections: list[socket.socket] = []
        self.lock = threading.Lock()
        self.mend()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def mend(self) -> None:
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind(("127.0.0.1", self.port))
        listener.listen(64)
        self.port, self.listener = listener.getsockname()[1], listener
        threading.Thread(target=self._accept, args=(listener,), daemon=True).start()

    def _accept(self, listener: socket.socket) -> None:
        while True:
            try:
                near, _ = listener.accept()
            except OSError:
                return
            try:
                far = socket.create_connection(("127.0.0.1", self.target))
            except OSError:
                near.close()
                continue
            with self.lock:
                self.connections += [near, far]
            for a, b in ((near, far), (far, near)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    @staticmethod
    def _pump(a: socket.socket, b: socket.socket) -> None:
        try:
            while data := a.recv(65536):
                b.sendall(data)
        except OSError:
            pass
        finally:
            for end in (a, b):
                try:
                    end.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def cut(self) -> None:
        try:
            self.listener.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.listener.close()
        with self.lock:
            for connection in self.connections:
                try:
                    connection.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
                connection.close()
            self.connections.clear()
