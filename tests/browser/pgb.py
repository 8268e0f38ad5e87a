"""Helpers for the browser tests: the server subprocess, bounded waits, viser GUI lookups."""


from __future__ import annotations

import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from playwright.sync_api import TimeoutError as PlaywrightTimeout

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, timeout: float, what: str, interval: float = 0.05):
    """Poll ``predicate`` until it returns something truthy; fail naming ``what`` after ``timeout``."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        try:
            last = predicate()
        except (OSError, ValueError, http.client.HTTPException) as exc:  # a slow or cut-off /state: ask again
            last = exc
        else:
            if last:
                return last
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what} (last: {last!r})")


class ServerProc:
    """``playground serve`` in a subprocess, with test hooks."""

    def __init__(self, db: Path, *extra: str, port: int | None = None, env: dict | None = None,
                 wait_for_input: bool = False):
        self.port = port or free_port()
        self.db = db
        # most tests want rounds to run by themselves; the product's default waits for a first input
        start = [] if wait_for_input else ["--start-at-once"]
        cmd = [sys.executable, "-m", "playground", "serve", "--port", str(self.port), "--db", str(db),
               "--test-hooks", *start, *extra]
        self.log_path = db.with_suffix(f".{self.port}.log")
        self._log = open(self.log_path, "w")
        # stdout goes to a file, not a pipe: a pipe nobody reads after the hooks line would
        # freeze the server once its prints filled the pipe's buffer
        self.out_path = db.with_suffix(f".{self.port}.out")
        self._out = open(self.out_path, "w")
        self.proc = subprocess.Popen(cmd, cwd=REPO, stdout=self._out, stderr=self._log, text=True,
                                     env={**os.environ, **(env or {})})
        self.hooks = None
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and self.proc.poll() is None:
            line = next((ln for ln in self.out_path.read_text().splitlines() if ln.startswith("test hooks: ")), None)
            if line is not None:
                self.hooks = line.split(": ", 1)[1].strip().rsplit("/", 1)[0]
                break
            time.sleep(0.1)
        if self.hooks is None:
            self.stop()
            raise AssertionError(f"server did not start; output:\n{self.out_path.read_text()}\nlog:\n{self.log_path.read_text()}")
        self.url = f"http://127.0.0.1:{self.port}/"

    def state(self) -> dict:
        with urllib.request.urlopen(self.hooks + "/state", timeout=5) as r:
            return json.loads(r.read())

    def tab(self, client_id: int) -> dict | None:
        return self.state()["tabs"].get(str(client_id))

    def command(self, **q) -> dict:
        from urllib.parse import urlencode

        with urllib.request.urlopen(self.hooks + "/command?" + urlencode(q), timeout=5) as r:
            return json.loads(r.read())

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        self._out.close()


def open_tab(browser, server: ServerProc, timeout: float = 45.0, size: tuple[int, int] = (640, 400)):
    """A new page on the server; returns (page, client_id) once pilot.js is connected.

    Small pages: every one renders with software WebGL on the CPU the server also needs.
    """
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    page.goto(server.url, timeout=timeout * 1000)
    probe = "window.__arenaPilot ? [window.__arenaPilot.connected, window.__arenaPilot.cfg.client_id] : null"
    deadline = time.monotonic() + timeout
    got = None
    while time.monotonic() < deadline:
        got = page.evaluate(probe)
        if got and got[0]:
            break
        time.sleep(0.1)
    else:
        raise AssertionError(f"pilot.js did not connect within {timeout:.0f} s (state: {got!r})")
    cid = got[1]
    wait_for(lambda: (server.tab(cid) or {}).get("pilot", {}).get("connected"), 10, "the server to see the pilot")
    return page, cid


_TAG_INPUT = """(label) => {
  const inputs = [...document.querySelectorAll('input:not([type=hidden])')];
  for (const inp of inputs) {
    let el = inp.parentElement;
    for (let depth = 0; el && depth < 6; depth++, el = el.parentElement) {
      const n = el.querySelectorAll('input:not([type=hidden])').length;
      if (n > 1) break;
      const text = (el.innerText || '').trim();
      if (text === label || text.startsWith(label + '\\n')) {
        inp.setAttribute('data-pg-label', label);
        return true;
      }
    }
  }
  return false;
}"""


def gui_input(page, label: str, timeout: float = 10.0):
    """The viser GUI input whose row is labelled ``label`` (viser rows have no <label for>)."""
    wait_for(lambda: page.evaluate(_TAG_INPUT, label), timeout, f"GUI input {label!r}", 0.2)
    return page.locator(f'[data-pg-label="{label}"]')


def centred(locator):
    """``locator`` (its first match) scrolled to the middle of its scroll box: scrolled just
    into view, an item can sit under its folder's sticky header, which then takes the click."""
    locator.first.evaluate("e => e.scrollIntoView({block: 'center'})")
    return locator.first


def choose(page, label: str, option: str, attempts: int = 3, done=None) -> None:
    """Pick ``option`` in the viser dropdown labelled ``label``.

    Checks that the pick took (``done()``; by default, that the dropdown shows the option) and
    tries again if not: on a busy machine a click can land while the option list is still
    opening and be lost. A pick the server refuses puts the old value back, so a test of a
    refusal passes a ``done`` that looks for the refusal instead."""
    inp = gui_input(page, label)
    done = done or (lambda: inp.input_value() == option)
    for attempt in range(attempts):
        inp.click()
        try:
            page.get_by_role("option", name=option, exact=True).click(timeout=5_000, no_wait_after=True)
        except PlaywrightTimeout:  # the list never opened (the click on the box was lost): try again
            page.keyboard.press("Escape")
            continue
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            if done():
                return
            time.sleep(0.1)
        page.keyboard.press("Escape")  # close a list left open before trying again
    raise AssertionError(f"dropdown {label!r}: picking {option!r} did not take after {attempts} tries "
                         f"(shows {inp.input_value()!r})")

