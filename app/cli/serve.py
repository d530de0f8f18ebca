"""Web commands: ``serve``, ``therapist create`` and the server load benchmark
(``bench --server``, hooked onto the engine's ``bench``)."""

from __future__ import annotations

import argparse
import getpass
import json
import signal
import sys
from pathlib import Path

from app.cli.input import UsageError, add_database_option, read_text


def register(commands: argparse._SubParsersAction) -> None:
    serve = commands.add_parser("serve", help="serve the child's page, the therapist's page, the API and the viser console")
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    serve.add_argument("--port", type=int, default=8000, help="web port (default 8000)")
    serve.add_argument("--viser-port", type=int, default=8080, help="viser 3-D console port (default 8080; 0: no console)")
    serve.add_argument("--viser-host", default="127.0.0.1", help="address the viser console listens on (default 127.0.0.1, whatever --host says)")
    add_database_option(serve)
    serve.add_argument("--engine-workers", type=int, default=None, metavar="N", help="processes that step the live sessions (default: one per core; 0: in the web process)")
    serve.add_argument("--secure-cookies", action="store_true", help="mark the login cookie Secure (when served over https, e.g. behind a TLS proxy)")
    serve.add_argument("--allowed-origin", action="append", default=[], metavar="ORIGIN", help="another origin whose pages may use this server (e.g. https://clinic.example behind a proxy); repeatable")
    serve.set_defaults(handler=_serve)

    therapist = commands.add_parser("therapist", help="therapists' accounts")
    therapist_commands = therapist.add_subparsers(dest="therapist_command", required=True, parser_class=commands._parser_class)
    create = therapist_commands.add_parser("create", help="create a therapist account (the password is asked, or read from a file)")
    create.add_argument("name")
    create.add_argument("--password-file", type=Path, metavar="F", help="read the password from the first line of F")
    create.add_argument("--reset-password", action="store_true", help="set a new password on an existing account")
    add_database_option(create)
    create.set_defaults(handler=_therapist_create)

    # `bench --server --sessions N`: the engine's `bench` parser gets two options and keeps its
    # own behaviour without them
    bench = commands.choices.get("bench")
    if bench is not None:
        original = bench.get_default("handler")
        bench.add_argument("--server", action="store_true", help="benchmark the web server: N live sessions, one WebSocket client each")
        bench.add_argument("--sessions", default=None, metavar="N[,N...]", help="live sessions for --server (default 10); several (100,200,300) run each in both modes")
        bench.add_argument("--seconds", type=float, default=None, metavar="S", help="how long --server measures (default 10)")
        bench.add_argument("--engine-workers", type=int, default=None, metavar="W", help="--server with one N: the server's engine workers (default one per core; 0: single process)")
        bench.add_argument("--flood", type=int, default=None, metavar="N", help="--server: also measure N sessions with one client flooding another session")

        def handler(args: argparse.Namespace) -> int:
            if args.server:
                return _bench_server(args)
            for option in ("sessions", "seconds", "engine_workers", "flood"):
                if getattr(args, option) is not None:
                    raise UsageError(f"--{option.replace('_', '-')}: only with --server")
            return original(args)

        bench.set_defaults(handler=handler)


def _port(value: int, option: str) -> int:
    if not 0 <= value <= 65535:
        raise UsageError(f"{option}: must be a port number 0..65535 (got {value})")
    return value


def _check_free(host: str, port: int, option: str) -> None:
    """One line naming the port when something else listens there (rather than a banner and
    then uvicorn's own error)."""
    import socket

    import errno

    host_option = "--viser-host" if option == "--viser-port" else "--host"
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except socket.gaierror:
            raise UsageError(f"{host_option}: {host!r} is not an address or a name this machine knows") from None
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise UsageError(f"{option}: cannot listen on {host}:{port} ({error.strerror}); is another server running there? choose another port") from None
            raise UsageError(f"{host_option}: cannot listen on {host} ({error.strerror or error}); give an address of this machine, such as 127.0.0.1") from None




def _hosts(host: str, origins: tuple[str, ...]) -> tuple[str, ...] | None:
    """The Host names a request may carry: on loopback only loopback's (a page on a DNS-rebound
    name is refused), plus the hosts of the allowed origins; listening on other addresses, any
    (the names a LAN uses for this machine are not known here)."""
    from urllib.parse import urlsplit

    from app.web.edge import LOOPBACK

    if host not in LOOPBACK:
        return None
    return LOOPBACK + tuple(urlsplit(origin).hostname or "" for origin in origins)


def _serve(args: argparse.Namespace) -> int:
    from app.web.main import Settings, create_app, server

    port = _port(args.port, "--port")
    viser_port = _port(args.viser_port, "--viser-port") or None
    if viser_port == port:
        raise UsageError("--viser-port: must differ from --port")
    if args.engine_workers is not None and not 0 <= args.engine_workers <= 64:
        raise UsageError(f"--engine-workers: must lie in 0..64, got {args.engine_workers}")
    for origin in args.allowed_origin:
        if not origin.startswith(("http://", "https://")) or origin.rstrip("/").count("/") > 2:
            raise UsageError(f"--allowed-origin: an origin such as https://clinic.example, got {origin!r}")
    _check_free(args.host, port, "--port")
    if viser_port:
        _check_free(args.viser_host, viser_port, "--viser-port")
    origins = tuple(origin.rstrip("/") for origin in args.allowed_origin)
    settings = Settings(
        database_url=args.database, viser_port=viser_port, viser_host=args.viser_host, engine_workers=args.engine_workers,
        secure_cookies=args.secure_cookies, allowed_origins=origins, allowed_hosts=_hosts(args.host, origins),
    )
    from game.store import Store, StoreUnavailable

    try:  # reachable (and its schema brought up to date) before any banner is printed
        Store(args.database).close()
    except StoreUnavailable as error:
        print(f"bindbot: error: {error}", file=sys.stderr)
        return 1
    app = create_app(settings)
    shown = "localhost" if args.host in ("127.0.0.1", "::1") else args.host
    viser_shown = "localhost" if args.viser_host in ("127.0.0.1", "::1") else args.viser_host
    print(f"bindbot: therapist page  http://{shown}:{port}/therapist", flush=True)
    print(f"bindbot: REST API docs   http://{shown}:{port}/docs", flush=True)
    if viser_port:
        print(f"bindbot: viser console   http://{viser_shown}:{viser_port}/  (access token: on the therapist page)", flush=True)
    for what, host in (("", args.host), ("the viser console ", args.viser_host if viser_port else "127.0.0.1")):
        if host not in ("127.0.0.1", "localhost", "::1"):
            print(f"bindbot: note: {what}listening on {host}, reachable from other machines", file=sys.stderr)
    code = 0

    def terminated(_signum: int, _frame: object) -> None:
        raise _Terminated

    # uvicorn raises the signal that stopped it again once it has stopped everything: Ctrl-C as
    # KeyboardInterrupt, and SIGTERM (a service manager's stop) through this handler, not its
    # default action, which ended the process before the line below said what was recorded
    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        server(app, args.host, port).run()
    except KeyboardInterrupt:
        code = 130
    except _Terminated:
        code = 143  # as a shell reports a command ended by SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)
    missed = app.state.live.not_recorded_at_end
    if missed:
        print(f"bindbot: stopped; {missed} live session(s) could not be recorded as ended (the records could not be written); the next start marks them interrupted", file=sys.stderr, flush=True)
    else:
        print("bindbot: stopped; live sessions were recorded as ended", flush=True)
    return code


class _Terminated(Exception):
    """SIGTERM, raised again by uvicorn once the server has stopped (see _serve)."""


def _therapist_create(args: argparse.Namespace) -> int:
    from app.web.auth import AccountError, check_username, create_therapist
    from game.store import Conflict, Store

    try:
        check_username(args.name)
    except AccountError as error:
        raise UsageError(str(error)) from None
    if args.password_file is not None:
        lines = read_text(args.password_file, "--password-file").splitlines()
        password = lines[0] if lines else ""
    elif not sys.stdin.isatty():  # piped in (or nothing at all): one line, no prompt
        line = sys.stdin.readline()
        if not line.strip():
            raise UsageError("no password given (type it when asked, pipe it in, or use --password-file F)")
        password = line.rstrip("\r\n")
    else:
        try:
            password = getpass.getpass(f"password for {args.name}: ")
            again = getpass.getpass("again: ")
        except EOFError:
            raise UsageError("no password given (type it when asked, pipe it in, or use --password-file F)") from None
        if again != password:
            raise UsageError("the two passwords differ")
    store = Store(args.database)
    try:
        create_therapist(store, args.name, password, replace=args.reset_password)
    except AccountError as error:
        raise UsageError(str(error)) from None
    except Conflict:  # another program made this account at the same moment
        raise UsageError(f"therapist {args.name!r} exists already (made just now by another program)") from None
    finally:
        store.close()
    print(f"bindbot: therapist {args.name!r} {'updated' if args.reset_password else 'created'}")
    return 0


def _bench_server(args: argparse.Namespace) -> int:
    from app.web.bench import compare_modes, run_server_bench, table

    try:
        counts = [int(part) for part in str(args.sessions or "10").split(",") if part.strip()]
    except ValueError:
        raise UsageError(f"--sessions: whole numbers separated by commas, got {args.sessions!r}") from None
    if not counts or not all(1 <= n <= 1000 for n in counts):
        raise UsageError(f"--sessions: each must lie in 1..1000 (got {args.sessions})")
    seconds = 10.0 if args.seconds is None else args.seconds
    if not 1.0 <= seconds <= 600.0:
        raise UsageError(f"--seconds: must lie in 1..600 (got {seconds:g})")
    if args.engine_workers is not None and not 0 <= args.engine_workers <= 64:
        raise UsageError(f"--engine-workers: must lie in 0..64, got {args.engine_workers}")
    if args.flood is not None and not 1 <= args.flood <= 1000:
        raise UsageError(f"--flood: must lie in 1..1000 (got {args.flood})")
    if len(counts) == 1 and args.flood is None:
        print(json.dumps(run_server_bench(counts[0], seconds=seconds, engine_workers=args.engine_workers), indent=1))
        return 0
    rows = compare_modes(counts, seconds=seconds, flood_at=args.flood)
    print(json.dumps(rows, indent=1))
    print(table(rows), file=sys.stderr)
    return 0
