"""Game commands: ``play`` (scripted, headless), ``sessions`` and ``children`` (the records).

Every input (script, level, profile) is validated in full before the database is opened, so a
malformed one changes nothing there.
"""

from __future__ import annotations

import argparse
import json
import sys
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.cli.input import UsageError, add_database_option, print_json, print_table, read_json
from app.cli.output import check_out_file, staged, write_file
from game.progress import SESSION_STATES

if TYPE_CHECKING:  # imported where used: each command loads only what it needs
    from game.profiles import Profile
    from game.session import PlayResult
    from game.store import SessionRecorder, Store


MAX_RECORD_ID = 2**63 - 1  # the databases' 64-bit integer keys


def _whole_number(low: int, high: int, what: str) -> Callable[[str], int]:
    """An argparse type: a whole number low..high (larger record ids overflow the database's
    integer key)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must lie in {low}..{high}, got {value}")
        return value

    parse.__name__ = what  # argparse names the type in its messages
    return parse


_record_id = _whole_number(1, MAX_RECORD_ID, "record id")
_count = _whole_number(1, 100_000, "count")


def register(commands: argparse._SubParsersAction) -> None:
    parser_class = commands._parser_class
    play = commands.add_parser(
        "play",
        help="play a script headless; writes DIR/result.json and DIR/result.png",
        description="Play SCRIPT.json (level, profile, seed, timeline, until) headless and record the session.",
    )
    play.add_argument("script", type=Path, metavar="SCRIPT.json")
    play.add_argument("--out", type=Path, required=True, metavar="DIR")
    play.add_argument(
        "--compare",
        nargs=2,
        metavar=("PROFILE_A", "PROFILE_B"),
        help="play the script under two profiles (built-in names or profile JSON files), side by side",
    )
    play.add_argument(
        "--pace",
        type=float,
        metavar="FACTOR",
        help="run at FACTOR times real time (default: as fast as possible)",
    )
    play.add_argument(
        "--child", metavar="CODE", help="record the session for this child (overrides the script's)"
    )
    play.add_argument("--no-record", action="store_true", help="do not keep the session in the database")
    add_database_option(play)
    play.set_defaults(handler=_guarded(_play))

    sessions = commands.add_parser("sessions", help="the recorded play sessions")
    session_commands = sessions.add_subparsers(
        dest="sessions_command", required=True, parser_class=parser_class
    )
    listing = session_commands.add_parser("list", help="list sessions")
    listing.add_argument("--child", metavar="CODE")
    listing.add_argument("--state", choices=SESSION_STATES)
    listing.add_argument("--limit", type=_count, metavar="N", help="only the N newest")
    listing.add_argument("--json", action="store_true", help="print one JSON list")
    add_database_option(listing)
    listing.set_defaults(handler=_guarded(_sessions_list))
    show = session_commands.add_parser("show", help="print a session with its summary and events (JSON)")
    show.add_argument("id", type=_record_id, metavar="ID")
    add_database_option(show)
    show.set_defaults(handler=_guarded(_sessions_show))
    export = session_commands.add_parser("export", help="everything kept about a session, replayable (JSON)")
    export.add_argument("id", type=_record_id, metavar="ID")
    export.add_argument("--out", type=Path, metavar="FILE", help="write to FILE instead of printing")
    export.add_argument("--force", action="store_true", help="replace FILE if it exists")
    add_database_option(export)
    export.set_defaults(handler=_guarded(_sessions_export))
    replay = session_commands.add_parser(
        "replay", help="replay a session; writes DIR/result.json and DIR/result.png"
    )
    replay.add_argument("id", type=_record_id, metavar="ID")
    replay.add_argument("--out", type=Path, required=True, metavar="DIR")
    add_database_option(replay)
    replay.set_defaults(handler=_guarded(_sessions_replay))
    summary = session_commands.add_parser(
        "summary", help="a session's summary: DIR/summary.json and DIR/summary.png"
    )
    summary.add_argument("id", type=_record_id, metavar="ID")
    summary.add_argument("--out", type=Path, required=True, metavar="DIR")
    add_database_option(summary)
    summary.set_defaults(handler=_guarded(_sessions_summary))

    children = commands.add_parser(
        "children", help="children's records (pseudonymous: a code and a nickname)"
    )
    child_commands = children.add_subparsers(
        dest="children_command", required=True, parser_class=parser_class
    )
    child_list = child_commands.add_parser("list", help="list children (a table; --json for JSON)")
    child_list.add_argument("--json", action="store_true", help="print one JSON list")
    add_database_option(child_list)
    child_list.set_defaults(handler=_guarded(_children_list))
    add = child_commands.add_parser("add", help="add a child (or change their nickname)")
    add.add_argument("code", metavar="CODE")
    add.add_argument("--nickname", default=None)
    add_database_option(add)
    add.set_defaults(handler=_guarded(_children_add))
    child_export = child_commands.add_parser("export", help="all of a child's data (JSON)")
    child_export.add_argument("code", metavar="CODE")
    child_export.add_argument("--out", type=Path, metavar="FILE", help="write to FILE instead of printing")
    child_export.add_argument("--force", action="store_true", help="replace FILE if it exists")
    add_database_option(child_export)
    child_export.set_defaults(handler=_guarded(_children_export))
    progress = child_commands.add_parser(
        "progress", help="a child's progress over sessions (JSON; --out adds a PNG)"
    )
    progress.add_argument("code", metavar="CODE")
    progress.add_argument(
        "--out", type=Path, metavar="DIR", help="write DIR/progress.json and DIR/progress.png"
    )
    add_database_option(progress)
    progress.set_defaults(handler=_guarded(_children_progress))
    delete = child_commands.add_parser("delete", help="delete a child with all their sessions and events")
    delete.add_argument("code", metavar="CODE")
    delete.add_argument("--yes", action="store_true", help="really delete (there is no undo)")
    add_database_option(delete)
    delete.set_defaults(handler=_guarded(_children_delete))


def _guarded(handler: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Game errors (bad input, unknown ids, an unreachable database) as one-line errors."""

    def run(args: argparse.Namespace) -> int:
        from game.store import Conflict, StoreUnavailable
        from game.validation import GameError

        try:
            return handler(args)
        except (StoreUnavailable, Conflict) as error:
            print(f"bindbot: error: {error}", file=sys.stderr)
            return 1
        except GameError as error:
            raise UsageError(str(error)) from None

    return run


def _open_store(args: argparse.Namespace | None = None) -> Store:
    from game.store import Store

    return Store(getattr(args, "database", None))


# ---------------------------------------------------------------------------------- play
def _load_profile_arg(value: str, option: str) -> Profile:
    """A built-in profile's name or a profile JSON file."""
    from game.profiles import BUILTIN_PROFILES, parse_profile
    from game.validation import GameError

    if value in BUILTIN_PROFILES:
        return BUILTIN_PROFILES[value]
    path = Path(value)
    if not path.exists():
        raise UsageError(
            f"{option}: {value!r} is neither a built-in profile ({', '.join(BUILTIN_PROFILES)}) nor a profile file"
        )
    try:
        return parse_profile(read_json(path), root="profile")
    except GameError as error:
        raise UsageError(f"{path}: {error}") from None


def _play(args: argparse.Namespace) -> int:
    from game.compare import check_comparable, compare
    from engine.progress import progress_bar
    from game.script import ChildRef, expected_steps, parse_script, run_script
    from game.summary import write_comparison, write_result
    from game.validation import GameError, validate

    # 1. everything the run needs, validated before anything is written
    try:
        script = parse_script(read_json(args.script))
    except GameError as error:
        raise UsageError(f"{args.script}: {error}") from None
    child = script.child
    if args.child is not None:
        child = validate(ChildRef, {"code": args.child}, "--child")
        if script.child is not None and script.child.code == args.child:
            child = script.child
    profiles = None
    if args.compare:
        profiles = [_load_profile_arg(value, "--compare") for value in args.compare]
        try:
            check_comparable(script)
        except GameError as error:
            raise UsageError(f"{args.script}: {error}") from None
    if args.pace is not None and not args.pace > 0:
        raise UsageError(f"--pace: must be > 0, got {args.pace}")
    # 2. play, recording each event as it happens; the files appear in --out when all are made
    level = script.resolved_level

    def recorder_for(profile: Profile, source: str, comparison: str | None = None) -> SessionRecorder | None:
        if store is None:
            return None
        return store.start_session(
            level,
            profile,
            script.seed,
            child_code=child.code if child else None,
            nickname=child.nickname if child else None,
            source=source,
            comparison=comparison,
        )

    with staged(args.out) as work:
        store = None if args.no_record else _open_store(args)
        if profiles is None:
            recorder = recorder_for(script.resolved_profile, "script")
            bar = progress_bar(expected_steps(script), sys.stderr.isatty(), "playing", unit="step")
            try:
                result = run_script(script, recorder=recorder, pace=args.pace, progress=bar)
            finally:
                bar.close()
            session_id = recorder.session_id if recorder else None
            write_result(work, result, {"session_id": session_id})
            line = {
                "outcome": result.outcome,
                "stars": result.score.stars,
                "collisions": result.collisions,
                "session_id": session_id,
            }
        else:
            pair = str(uuid.uuid4())
            recorders: list[Any] = []

            def record_compare(profile: Profile) -> SessionRecorder | None:
                recorders.append(recorder_for(profile, "compare", pair))
                return recorders[-1]

            comparison = compare(script, *profiles, recorder_for=record_compare)
            ids = [r.session_id if r else None for r in recorders]
            write_comparison(work, comparison, {"session_ids": ids})
            line = {**comparison.summary(), "session_ids": ids}
    print(json.dumps({**line, "out": str(args.out)}))
    return 0


# ---------------------------------------------------------------------------------- sessions
def _sessions_list(args: argparse.Namespace) -> int:
    rows = _open_store(args).list_sessions(args.child, args.state, args.limit)
    if args.json:
        print_json(rows)
        return 0
    print_table(rows, ("id", "state", "outcome", "stars", "collisions", "level", "profile", "seed", "child", "started_at"))
    return 0


def _sessions_show(args: argparse.Namespace) -> int:
    print_json(_open_store(args).show_session(args.id))
    return 0


def _export(args: argparse.Namespace, read: Callable[[], Any]) -> int:
    """An export: ``--out FILE`` is checked before the records are read, then written whole."""
    if args.out is not None:
        check_out_file(args.out, args.force)
    data = read()
    if args.out is None:
        print_json(data)
    else:
        write_file(args.out, json.dumps(data, indent=1) + "\n", force=args.force)
        print(json.dumps({"out": str(args.out)}))
    return 0


def _sessions_export(args: argparse.Namespace) -> int:
    return _export(args, lambda: _open_store(args).export_session(args.id))


def _replayed(args: argparse.Namespace, session_id: int) -> tuple[dict[str, Any], PlayResult, bool | None]:
    """Replay a stored session; returns (export, result, identical to the recorded one)."""
    from game.replay import replay_record

    record = _open_store(args).export_session(session_id)
    result = replay_record(record)
    recorded = (record["summary"] or {}).get("trajectory_sha256")
    identical = None if recorded is None else recorded == result.trajectory_sha256
    return record, result, identical


def _sessions_replay(args: argparse.Namespace) -> int:
    from game.summary import write_result

    with staged(args.out) as work:
        _, result, identical = _replayed(args, args.id)
        write_result(work, result, {"session_id": args.id, "replay_identical": identical})
    print(json.dumps({"session_id": args.id, "identical": identical, "outcome": result.outcome, "out": str(args.out)}))
    return 0


def _sessions_summary(args: argparse.Namespace) -> int:
    from game.summary import session_figure

    with staged(args.out) as work:
        record, result, identical = _replayed(args, args.id)
        summary = {
            **record["session"],
            "summary": record["summary"] or result.summary(),
            "replay_identical": identical,
        }
        (work / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
        session_figure(work / "summary.png", result)
    print(json.dumps({"session_id": args.id, "identical": identical, "out": str(args.out)}))
    return 0


# ---------------------------------------------------------------------------------- children
def _child_code(code: str) -> str:
    from game.script import ChildRef
    from game.validation import validate

    return validate(ChildRef, {"code": code}, "CODE").code


def _children_list(args: argparse.Namespace) -> int:
    rows = _open_store(args).list_children()
    if args.json:
        print_json(rows)
        return 0
    print_table(rows, ("code", "nickname", "sessions", "created_at"))
    return 0


def _children_add(args: argparse.Namespace) -> int:
    from game.script import ChildRef
    from game.validation import validate

    child = validate(ChildRef, {"code": args.code, "nickname": args.nickname}, "child")
    print_json(_open_store(args).add_child(child.code, child.nickname))
    return 0


def _children_export(args: argparse.Namespace) -> int:
    code = _child_code(args.code)
    return _export(args, lambda: _open_store(args).export_child(code))


def _children_progress(args: argparse.Namespace) -> int:
    from game.progress import child_progress

    child, sessions = _open_store(args).child_sessions(_child_code(args.code))
    progress = child_progress(child, sessions)
    if args.out is None:
        print_json(progress)
        return 0
    from game.summary import progress_figure

    with staged(args.out) as work:
        (work / "progress.json").write_text(json.dumps(progress, indent=1) + "\n")
        progress_figure(work / "progress.png", progress)
    print(json.dumps({"out": str(args.out)}))
    return 0


def _children_delete(args: argparse.Namespace) -> int:
    code = _child_code(args.code)
    store = _open_store(args)
    if not args.yes:
        sessions = len(store.list_sessions(child_code=code))
        raise UsageError(
            f"children delete: this deletes child {code!r} and their {sessions} session(s) for good; add --yes"
        )
    deleted = store.delete_child(code)
    print(json.dumps({"deleted": code, **deleted}))
    return 0
