#!/usr/bin/env python3
"""Serve the Lichtblick web app built by scripts/build_lichtblick.sh on loopback, with the project's layout beside
it (same origin: the app loads it with `layoutUrl=`), and print the URL that opens it connected to a live view.

    python3 scripts/serve_lichtblick.py [--port 0] [--ws ws://127.0.0.1:8765] [--layout config/foxglove_layout.json]

test/test_lichtblick.py imports it (app_dir, Server, viewer_url).
"""

from __future__ import annotations

import argparse
import functools
import http.server
import os
import sys
import threading
from pathlib import Path
from urllib.parse import quote

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "config" / "foxglove_layout.json"
LAYOUT_PATH = "/adaptive_pendulum_layout.json"


def app_dir() -> Path:
    """Where build_lichtblick.sh puts the app: $AP_LICHTBLICK_DIR/www, by default under $AP_CACHE."""
    cache = Path(os.environ.get("AP_CACHE") or Path.home() / ".cache" / "adaptive_pendulum")
    return Path(os.environ.get("AP_LICHTBLICK_DIR") or cache / "lichtblick") / "www"


class _Handler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, ".js": "text/javascript",
                      ".mjs": "text/javascript", ".wasm": "application/wasm", ".json": "application/json"}

    def __init__(self, *args, layout: Path, **kwargs):
        self.layout = layout
        super().__init__(*args, **kwargs)

    def translate_path(self, path: str) -> str:
        if path.split("?", 1)[0] == LAYOUT_PATH:
            return str(self.layout)
        return super().translate_path(path)

    def end_headers(self) -> None:
        self.send_header("Cache-Control", "no-store")
        super().end_headers()

    def log_message(self, format, *args) -> None:  # noqa: A002 (the base class's name)
        pass


class Server:
    """The app and the layout over HTTP on 127.0.0.1 (port 0: a free one), in a thread of this process."""

    def __init__(self, app: Path, layout: Path = LAYOUT, port: int = 0):
        if not (app / "index.html").is_file():
            raise FileNotFoundError(f"no Lichtblick build at {app} (run scripts/build_lichtblick.sh)")
        handler = functools.partial(_Handler, directory=str(app), layout=layout)
        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
        self.base = f"http://127.0.0.1:{self.httpd.server_port}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def viewer_url(base: str, ws_url: str) -> str:
    """Lichtblick connected to a Foxglove WebSocket server, with the layout served beside the app."""
    return (f"{base}/?ds=foxglove-websocket&ds.url={quote(ws_url, safe='')}"
            f"&layoutUrl={quote(base + LAYOUT_PATH, safe='')}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--port", type=int, default=0, help="HTTP port on 127.0.0.1 (default 0: any free port)")
    p.add_argument("--ws", default="ws://127.0.0.1:8765", help="the live view's URL (default ws://127.0.0.1:8765)")
    p.add_argument("--layout", type=Path, default=LAYOUT, help=f"the layout (default {LAYOUT.relative_to(ROOT)})")
    args = p.parse_args(argv)
    try:
        server = Server(app_dir(), args.layout.resolve(), args.port)
    except (FileNotFoundError, OSError) as exc:
        print(f"serve_lichtblick: error: {exc}", file=sys.stderr)
        return 2
    print(f"serve_lichtblick: open {viewer_url(server.base, args.ws)}", flush=True)
    try:
        server.thread.join()
    except KeyboardInterrupt:
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
