"""Screenshots of the built docs site in headless Chromium, to read pages as a browser shows them.

Serves ``site/`` (``make docs`` builds it) on a local port and writes one PNG per page
under ``--out``. Chromium is Debian's (``apt-get install chromium``); it is not a
dependency of qdframe and no test uses it.

    python scripts/docs_screenshots.py --out /tmp/shots
    python scripts/docs_screenshots.py --out /tmp/shots --width 1600 api/protocols/
"""

from __future__ import annotations

import argparse
import functools
import http.server
import shutil
import subprocess
import threading
from pathlib import Path


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    """The site's files, without a log line per request."""

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 (the base's name)
        pass


PAGES = ("", "getting-started/", "write-a-component/", "api/protocols/", "results/speed/")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pages", nargs="*", default=list(PAGES), help="paths below the site's root")
    parser.add_argument("--site", type=Path, default=Path("site"), help="the built site")
    parser.add_argument("--out", type=Path, required=True, help="folder for the PNGs")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=1600)
    arguments = parser.parse_args()
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        parser.error("no chromium on PATH (Debian: apt-get install chromium)")
    if not (arguments.site / "index.html").exists():
        parser.error(f"{arguments.site} has no index.html: build the site first (make docs)")
    handler = functools.partial(QuietHandler, directory=str(arguments.site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    arguments.out.mkdir(parents=True, exist_ok=True)
    try:
        for page in arguments.pages:
            png = arguments.out / ((page.strip("/").replace("/", "_") or "home") + ".png")
            url = f"http://127.0.0.1:{server.server_address[1]}/{page}"
            subprocess.run(
                [browser, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                 f"--window-size={arguments.width},{arguments.height}", f"--screenshot={png}", url],
                check=True, capture_output=True, timeout=120,
            )  # fmt: skip
            print(f"{url} -> {png}")
    finally:
        server.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
