"""Therapists' accounts and logins.

* Accounts are made on the command line (``bindbot therapist create NAME``); there is no default
  account and no sign-up page.
* Passwords are stored as argon2id hashes (argon2-cffi's defaults), never in the clear.
* A login gives an opaque random token in an HTTP-only, SameSite=Strict cookie; the server keeps
  the token -> username map in memory (a restart logs everyone out, which is fine for a clinic
  laptop and means no secret key has to be managed).
* Login attempts are rate-limited per (account, address), per address and per account, counted
  before the password is checked, with a bounded number of checks at once (``LoginLimiter``).
"""

from __future__ import annotations

import re
import secrets
import threading
import time
from collections import deque
from dataclasses import dataclass

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError
from fastapi import WebSocket

from game.store import Store

COOKIE = "bindbot_session"
SESSION_SECONDS = 8 * 3600  # a working day
USERNAME_PATTERN = r"^[a-z0-9][a-z0-9._-]{1,31}$"
MIN_PASSWORD = 8
PER_PAIR = 5  # tries of one account from one address within the window
PER_ADDRESS = 30  # tries from one address, all accounts
PER_ACCOUNT = 50  # tries of one account, all addresses
FAILURE_WINDOW_S = 60.0
CONCURRENT_CHECKS = 2  # argon2 checks at once (64 MiB each)
CHECK_WAIT_S = 2.0  # how long a try waits for a free check before it is told to retry

_hasher = PasswordHasher()
# verifying against this when the user does not exist keeps the timing of both answers alike
_DUMMY_HASH = _hasher.hash("not-a-real-password")


class AccountError(ValueError):
    """A therapist account that cannot be created as asked."""


def check_username(name: str) -> str:
    if not re.fullmatch(USERNAME_PATTERN, name):  # re.match's $ would let a trailing newline through
        raise AccountError(f"therapist name {name!r}: use 2-32 of a-z 0-9 . _ - (starting with a letter or digit)")
    return name


def check_password(password: str) -> str:
    if len(password) < MIN_PASSWORD:
        raise AccountError(f"password: at least {MIN_PASSWORD} characters")
    if len(password) > 1024:
        raise AccountError("password: at most 1024 characters")
    return password


def create_therapist(store: Store, username: str, password: str, *, replace: bool = False) -> None:
    """Create an account (or, with ``replace``, set a new password on an existing one)."""
    check_username(username)
    check_password(password)
    if not store.set_password_hash(username, _hasher.hash(password), replace=replace):
        if replace:
            raise AccountError(f"no therapist {username!r} (to create the account, leave out --reset-password)")
        raise AccountError(f"therapist {username!r} exists already (use --reset-password to set a new password)")


def verify_password(store: Store, username: str, password: str) -> bool:
    digest = store.password_hash(username)
    try:
        _hasher.verify(digest or _DUMMY_HASH, password)
    except (VerifyMismatchError, VerificationError, InvalidHashError):
        return False
    return digest is not None


@dataclass
class Login:
    username: str
    expires: float


class Sessions:
    """Logged-in therapists: token -> who."""

    def __init__(self) -> None:
        self._logins: dict[str, Login] = {}
        self._lock = threading.Lock()

    def create(self, username: str) -> str:
        token = secrets.token_urlsafe(32)
        with self._lock:
            self._logins[token] = Login(username, time.time() + SESSION_SECONDS)
        return token

    def lookup(self, token: str | None) -> str | None:
        if not token:
            return None
        with self._lock:
            login = self._logins.get(token)
            if login is None:
                return None
            if login.expires < time.time():
                del self._logins[token]
                return None
            return login.username

    def drop(self, token: str | None) -> None:
        with self._lock:
            self._logins.pop(token or "", None)


class LoginLimiter:
    """Who may try a password now. Every attempt is *reserved* (counted) before argon2 runs, so
    a burst of concurrent tries cannot slip past the count; at most ``concurrent`` checks run at
    once (argon2 takes 64 MiB each); and failures count per (account, address), per address and
    per account with separate allowances, so one child's wrong guesses on one account neither
    lock the other accounts of the clinic's address nor lock that account out for its owner
    elsewhere for long."""

    def __init__(self, *, per_pair: int = PER_PAIR, per_address: int = PER_ADDRESS, per_account: int = PER_ACCOUNT, window_s: float = FAILURE_WINDOW_S, concurrent: int = CONCURRENT_CHECKS) -> None:
        self.allowances = {"pair": per_pair, "addr": per_address, "user": per_account}
        self.window_s = window_s
        self._tries: dict[str, deque[float]] = {}
        self._lock = threading.Lock()
        self._checks = threading.BoundedSemaphore(concurrent)
        self.checks_run = 0  # how many argon2 checks ran (the tests and the docs count them)

    @staticmethod
    def keys(username: str, address: str) -> dict[str, str]:
        return {"pair": f"pair:{username}@{address}", "addr": f"addr:{address}", "user": f"user:{username}"}

    def reserve(self, username: str, address: str) -> float:
        """Count this attempt now; returns 0 when it may go ahead, else the seconds to wait (and
        then nothing was counted)."""
        now = time.monotonic()
        keys = self.keys(username, address)
        with self._lock:
            wait = 0.0
            for kind, key in keys.items():
                times = self._tries.setdefault(key, deque())
                while times and times[0] < now - self.window_s:
                    times.popleft()
                if len(times) >= self.allowances[kind]:
                    wait = max(wait, times[0] + self.window_s - now)
            if wait > 0:
                return wait
            for key in keys.values():
                self._tries[key].append(now)
            return 0.0

    def succeeded(self, username: str, address: str) -> None:
        """A right password: this pair's and account's failures are forgiven (the address's stay)."""
        keys = self.keys(username, address)
        with self._lock:
            for kind in ("pair", "user"):
                self._tries.pop(keys[kind], None)

    def check(self, verify) -> bool | None:
        """Run ``verify()`` if one of the bounded places is free (None: all busy, nothing ran)."""
        if not self._checks.acquire(timeout=CHECK_WAIT_S):
            return None
        try:
            with self._lock:
                self.checks_run += 1
            return verify()
        finally:
            self._checks.release()


def websocket_user(websocket: WebSocket) -> str | None:
    return websocket.app.state.logins.lookup(websocket.cookies.get(COOKIE))
