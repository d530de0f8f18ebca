"""bindbot game: levels, integration profiles, play sessions, scoring, comparison, replay and
the records (see docs/game.md).

    game.levels      Level, parse_level, builtin_level, builtin_levels, Layout
    game.profiles    Profile, Tune, parse_profile, builtin_profile, BUILTIN_PROFILES
    game.commands    Command, parse_command
    game.session     PlaySession, Event, PlayResult, Recorder
    game.scoring     Score, score_attempt
    game.script      Script, parse_script, run_script
    game.compare     compare, Comparison
    game.replay      replay, replay_record, timeline_from_events
    game.summary     write_result, write_comparison, session_figure, progress_figure
    game.progress    child_progress
    game.store       Store, SessionRecorder (SQLAlchemy lives only there)
"""
