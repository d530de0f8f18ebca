"""bindbot delivery: command line, HTTP, WebSocket, viser."""
