"""Test helper: a page opened in headless Chromium (Debian's `chromium` package), driven over the
DevTools protocol on a pipe (--remote-debugging-pipe: no port, nothing on the network).

`open_page(path)` loads a local file, waits until its images have decoded and its videos can play,
and returns what the page logged (console calls, exceptions, log entries), what a few DOM queries
found, and a full-page PNG screenshot. The standard library only: the protocol is JSON messages,
each ended by a NUL byte, on fds 3 (to the browser) and 4 (from it).
"""

from __future__ import annotations

import base64
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--mute-audio", "--hide-scrollbars", "--autoplay-policy=no-user-gesture-required")


def chromium() -> str | None:
    """The chromium binary, or None where it is not installed."""
    return shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)


@dataclass
class Page:
    console: list[dict] = field(default_factory=list)  # Runtime.consoleAPICalled: {type, text}
    exceptions: list[str] = field(default_factory=list)  # Runtime.exceptionThrown
    log: list[dict] = field(default_factory=list)  # Log.entryAdded: {level, source, text, url}
    facts: dict = field(default_factory=dict)  # the DOM queries' answers
    screenshot: bytes = b""  # PNG, the whole page at device pixel ratio 1
    width: int = 0

    @property
    def errors(self) -> list[str]:
        """Everything the page reported as an error or a warning."""
        out = [f"console.{c['type']}: {c['text']}" for c in self.console if c["type"] in ("error", "warning",
                                                                                          "assert")]
        out += [f"exception: {e}" for e in self.exceptions]
        out += [f"log {e['level']} ({e.get('source')}): {e.get('text')} {e.get('url', '')}" for e in self.log
                if e.get("level") in ("error", "warning")]
        return out


class _Browser:
    def __init__(self, binary: str, profile: str):
        self.to_browser_r, self.to_browser_w = os.pipe()
        self.from_browser_r, self.from_browser_w = os.pipe()
        # bash puts the two pipe ends on fds 3 and 4, where Chromium looks for them (bash: dash
        # takes single-digit fds only, and under pytest the pipes' are higher)
        script = f'exec "$0" "$@" 3<&{self.to_browser_r} 4>&{self.from_browser_w}'
        self.proc = subprocess.Popen(
            ["bash", "-c", script, binary, *FLAGS, "--remote-debugging-pipe", f"--user-data-dir={profile}",
             "about:blank"],
            pass_fds=(self.to_browser_r, self.from_browser_w), stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(self.to_browser_r)
        os.close(self.from_browser_w)
        self.buffer = b""
        self.next_id = 0
        self.events: list[dict] = []

    def send(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float = 30.0) -> dict:
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self.to_browser_w, json.dumps(message).encode() + b"\0")
        while True:
            reply = self.receive(timeout)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def receive(self, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while b"\0" not in self.buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.from_browser_r], [], [], left)[0]:
                raise TimeoutError("chromium did not answer")
            chunk = os.read(self.from_browser_r, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed the pipe")
            self.buffer += chunk
        raw, _, self.buffer = self.buffer.partition(b"\0")
        return json.loads(raw)

    def pump(self, seconds: float) -> None:
        """Collect events for `seconds`."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self.events.append(self.receive(left))
            except TimeoutError:
                return

    def close(self) -> None:
        try:
            os.write(self.to_browser_w, json.dumps({"id": 10**6, "method": "Browser.close"}).encode() + b"\0")
        except OSError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self.to_browser_w)
        os.close(self.from_browser_r)


# Every image decoded, every video able to play (readyState 4: HAVE_ENOUGH_DATA) or failed
_READY = """(() => {
  const imgs = [...document.images], vids = [...document.querySelectorAll('video')];
  return imgs.every(i => i.complete) && vids.every(v => v.readyState >= 4 || v.error);
})()"""

_SEEN = """[...document.querySelectorAll('video')].every(v => (!v.seeking && v.readyState >= 2) || v.error)"""

_FACTS = """(() => {
  const box = e => { const r = e.getBoundingClientRect();
                     return [r.left + scrollX, r.top + scrollY, r.width, r.height]; };
  return {
    tables: [...document.querySelectorAll('table')].map(t => ({box: box(t),
      head: [...t.querySelectorAll('thead th')].map(c => c.textContent),
      rows: t.querySelectorAll('tbody tr').length})),
    images: [...document.images].map(i => ({box: box(i), alt: i.alt, width: i.naturalWidth,
      height: i.naturalHeight, src: i.currentSrc.slice(0, 30)})),
    videos: [...document.querySelectorAll('video')].map(v => ({box: box(v), width: v.videoWidth,
      height: v.videoHeight, duration: v.duration, error: v.error && v.error.code,
      ready: v.readyState, label: v.getAttribute('aria-label')})),
    scripts: document.scripts.length,
    height: document.documentElement.scrollHeight,
  };
})()"""


def open_page(path: str | Path, width: int = 1280, timeout: float = 60.0, before_shot: str = "") -> Page:
    """Load the file in headless Chromium with a new empty profile; the page's reports, DOM facts
    and full-page screenshot. Videos are paused on their last frame (the outcomes) before the shot,
    and `before_shot` (JavaScript) runs then."""
    binary = chromium()
    if binary is None:
        raise FileNotFoundError("chromium")
    if not Path(path).is_file():
        raise FileNotFoundError(path)
    page = Page(width=width)
    with tempfile.TemporaryDirectory(prefix="ovruf-chromium-") as profile:
        b = _Browser(binary, profile)
        try:
            target = b.send("Target.createTarget", {"url": "about:blank"})["targetId"]
            s = b.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            for domain in ("Page", "Runtime", "Log"):
                b.send(f"{domain}.enable", session=s)
            b.send("Emulation.setDeviceMetricsOverride",
                   {"width": width, "height": 900, "deviceScaleFactor": 1, "mobile": False}, session=s)
            b.send("Page.navigate", {"url": Path(path).resolve().as_uri()}, session=s)
            end = time.monotonic() + timeout
            while time.monotonic() < end:
                loaded = any(e.get("method") == "Page.loadEventFired" for e in b.events)
                ready = b.send("Runtime.evaluate", {"expression": _READY, "returnByValue": True},
                               session=s)["result"].get("value")
                if loaded and ready:
                    break
                b.pump(0.25)
            b.send("Runtime.evaluate", {"expression": "document.querySelectorAll('video').forEach(v => "
                                        "{v.pause(); v.currentTime = Math.max(v.duration - 0.05, 0);})"},
                   session=s)
            end = time.monotonic() + timeout  # each seek done and its frame decoded
            while time.monotonic() < end and not b.send("Runtime.evaluate", {
                    "expression": _SEEN, "returnByValue": True}, session=s)["result"].get("value"):
                b.pump(0.25)
            if before_shot:
                b.send("Runtime.evaluate", {"expression": before_shot}, session=s)
            page.facts = b.send("Runtime.evaluate", {"expression": _FACTS, "returnByValue": True},
                                session=s)["result"]["value"]
            shot = b.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True},
                          session=s, timeout=timeout)
            page.screenshot = base64.b64decode(shot["data"])
            b.pump(0.2)
        finally:
            b.close()
    for e in b.events:
        params = e.get("params", {})
        if e.get("method") == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", []))
            page.console.append({"type": params.get("type"), "text": text})
        elif e.get("method") == "Runtime.exceptionThrown":
            page.exceptions.append(str(params.get("exceptionDetails", {}).get("text")))
        elif e.get("method") == "Log.entryAdded":
            page.log.append(params.get("entry", {}))
    return page
