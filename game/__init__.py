"""bindbot game: levels, profiles, sessions, scoring, records."""
