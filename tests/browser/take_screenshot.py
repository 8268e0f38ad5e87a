"""Take ``docs/screenshot.png``: the playground in Debian Chromium, mid-round against a bot.

Run: ``python tests/browser/take_screenshot.py [--arena tank] [--out docs/screenshot.png]``

Uses the browser-test tooling (``pgb``): a real ``playground serve`` on a free loopback
port with a throwaway database, Playwright driving ``/usr/bin/chromium``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pgb import CHROMIUM, CHROMIUM_ARGS, REPO, ServerProc, open_tab, wait_for  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arena", default="tank")
    ap.add_argument("--opponent", default="heuristic:1")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "screenshot.png")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=760)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    db = Path(tempfile.mkdtemp()) / "shot.sqlite3"
    # full lighting, as a browser with a GPU shows it (this Chromium renders in software, where auto is simple)
    server = ServerProc(db, "--arena", args.arena, "--opponent", args.opponent, "--round-seconds", "60", "--countdown", "0.5",
                        "--lighting", "full", wait_for_input=True)  # the first round waits for the keys below, not the page load
    pw = sync_playwright().start()
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
    try:
        page, cid = open_tab(browser, server, timeout=60, size=(args.width, args.height))
        page.keyboard.press("a")  # the first key starts the first round
        wait_for(lambda: server.tab(cid)["session"]["phase"] == "playing", 20, "the round to start")
        # drive a little so the shot shows a match in motion: move, turn the turret, fire
        for key, hold in (("a", 0.5), ("w", 0.5), ("q", 0.3)):
            page.keyboard.down(key)
            time.sleep(hold)
            page.keyboard.up(key)
        page.keyboard.down("Space")  # bullets in flight while the frame is taken
        time.sleep(1.2)
        # close notifications (viser's software-WebGL warning, round results)
        page.evaluate("document.querySelectorAll('.mantine-Notification-closeButton').forEach(b => b.click())")
        time.sleep(0.4)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(args.out))
        page.keyboard.up("Space")
        print(f"wrote {args.out}")
    finally:
        browser.close()
        pw.stop()
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
