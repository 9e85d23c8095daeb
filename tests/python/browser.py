"""A minimal headless-Chromium driver for the page tests: the DevTools protocol over a pipe
(`--remote-debugging-pipe`: JSON messages separated by NUL bytes on file descriptors 3 and 4), so no
Python package beyond the standard library and no network port are needed.

`load_page(url)` opens a page, waits for its load event and for the page's own readiness flag
(`window.sqgraspReady`, set once every plot has drawn) and returns what it saw: console messages and
uncaught exceptions, failed or non-file requests, the load time, and the result of a check script.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str | None:
    """The path of a Chromium-family browser on PATH (or $SQGRASP_CHROMIUM), else None."""
    env = os.environ.get("SQGRASP_CHROMIUM")
    if env:
        return env if os.path.exists(env) else shutil.which(env)
    for name in CANDIDATES:
        p = shutil.which(name)
        if p:
            return p
    return None


@dataclass
class PageReport:
    url: str
    console: list[dict[str, Any]] = field(default_factory=list)  # {"source", "level", "text"}
    exceptions: list[str] = field(default_factory=list)
    failed_requests: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    load_s: float = float("nan")  # navigation start to the load event, in the page (performance timing)
    ready_s: float = float("nan")  # navigation start to window.sqgraspReady
    check: Any = None
    screenshot: bytes | None = None
    regions: dict[str, bytes] = field(default_factory=dict)  # element id -> PNG of its box

    @property
    def errors(self) -> list[str]:
        """What makes a page fail, as lines: the page's console errors, warnings and failed assertions
        (console.error/warn/assert), the browser's error log entries (a refused script, a blocked or
        missing file, a lost WebGL context, ...), uncaught exceptions and failed requests. The browser's
        own warning-level notes (such as its software GL's "GPU stall due to ReadPixels") are kept in
        `console` but are not errors of the page."""
        out = [f"console {m['level']}: {m['text']}" for m in self.console
               if (m["source"] == "console" and m["level"] in ("error", "warning", "assert"))
               or (m["source"] != "console" and m["level"] == "error")]
        out += [f"exception: {e}" for e in self.exceptions]
        out += [f"failed request: {r}" for r in self.failed_requests]
        return out


def _stderr() -> Any:
    """Where Chromium's own log goes: $SQGRASP_CHROMIUM_LOG when set (debugging), else nowhere."""
    path = os.environ.get("SQGRASP_CHROMIUM_LOG")
    return open(path, "ab") if path else subprocess.DEVNULL  # noqa: SIM115 - handed to the child


class _Pipe:
    def __init__(self, chromium: str, width: int, height: int) -> None:
        self.profile = tempfile.mkdtemp(prefix="sqgrasp-chromium-")
        to_r, self._to_w = os.pipe()
        self._from_r, from_w = os.pipe()
        # fd 3: commands into the browser; fd 4: its answers.
        args = [chromium, "--headless=new", "--remote-debugging-pipe", "--no-first-run", "--no-default-browser-check",
                "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
                "--disable-background-networking", "--disable-extensions", "--disable-sync", "--mute-audio",
                f"--user-data-dir={self.profile}", f"--window-size={width},{height}", "--allow-file-access-from-files",
                "about:blank"]

        def remap() -> None:  # in the child: the pipe ends onto fds 3 and 4, inheritable across exec
            a, b = os.dup(to_r), os.dup(from_w)  # first out of the way of 3 and 4
            os.dup2(a, 3)
            os.dup2(b, 4)
            os.set_inheritable(3, True)
            os.set_inheritable(4, True)

        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=_stderr(), close_fds=False, preexec_fn=remap)
        os.close(to_r)
        os.close(from_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict[str, Any]] = []

    def send(self, method: str, params: dict[str, Any] | None = None, session: str | None = None,
             timeout: float = 60.0) -> dict[str, Any]:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._to_w, json.dumps(msg).encode() + b"\0")
        want = self._id
        deadline = time.monotonic() + timeout
        while True:
            m = self._read(deadline)
            if m.get("id") == want:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def _read(self, deadline: float) -> dict[str, Any]:
        import select

        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no answer from chromium")
            r, _, _ = select.select([self._from_r], [], [], left)
            if r:
                chunk = os.read(self._from_r, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium closed the DevTools pipe")
                self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def pump(self, seconds: float) -> None:
        """Collect events for `seconds`."""
        deadline = time.monotonic() + seconds
        try:
            while True:
                self.events.append(self._read(deadline))
        except TimeoutError:
            pass

    def close(self) -> None:
        try:
            os.write(self._to_w, json.dumps({"id": 0, "method": "Browser.close", "params": {}}).encode() + b"\0")
        except OSError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._to_w, self._from_r):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self.profile, ignore_errors=True)


READY = "window.sqgraspReady === true"
"""The readiness test of sqgrasp's pages (write_page and the report set the flag once every plot drew)."""
PLOTLY_READY = ("Array.from(document.querySelectorAll('.js-plotly-plot')).length > 0 && "
                "Array.from(document.querySelectorAll('.js-plotly-plot')).every(g => g._fullLayout && g._fullData)")
"""The readiness test of a page plotly wrote by itself (fig.write_html)."""


def load_page(url: str, *, chromium: str | None = None, check: str = "null", ready: str = READY,
              regions: str | None = None, timeout: float = 90.0, width: int = 1280, height: int = 900,
              screenshot: bool = False, settle: float = 0.5) -> PageReport:
    """Open `url` in headless Chromium, wait for the load event and for the JavaScript expression `ready`
    to be true (up to `timeout` s), let it run `settle` s more, evaluate the expression `check` (its JSON
    value comes back as `check`; a promise is awaited first), and, when `regions` is given (an expression whose value is a list of
    element ids), take a picture of each element's box (`regions`). Returns the PageReport."""
    exe = chromium or find_chromium()
    if exe is None:
        raise FileNotFoundError("no Chromium found")
    pipe = _Pipe(exe, width, height)
    rep = PageReport(url)
    try:
        target = pipe.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        sid = pipe.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Network", "Page"):
            pipe.send(f"{domain}.enable", session=sid)
        pipe.send("Page.navigate", {"url": url}, session=sid)
        deadline = time.monotonic() + timeout
        is_ready = False
        while time.monotonic() < deadline:
            pipe.pump(0.2)
            r = pipe.send("Runtime.evaluate", {"expression": f"document.readyState === 'complete' && ({ready})",
                                               "returnByValue": True}, session=sid)
            if r.get("result", {}).get("value") is True:
                is_ready = True
                break
        pipe.pump(settle)
        timing = pipe.send("Runtime.evaluate", {"expression": "JSON.stringify({load: performance.timing.loadEventEnd - "
                                                              "performance.timing.navigationStart, ready: "
                                                              "window.sqgraspReadyAt || null})", "returnByValue": True},
                           session=sid)["result"]["value"]
        t = json.loads(timing)
        rep.load_s = t["load"] / 1000.0 if t["load"] and t["load"] > 0 else float("nan")
        rep.ready_s = t["ready"] / 1000.0 if t["ready"] else float("nan")
        if not is_ready:
            rep.exceptions.append(f"the page was not ready ({ready}) within {timeout:g} s")
        res = pipe.send("Runtime.evaluate", {"expression": f"Promise.resolve({check}).then(function (v) {{ return "
                                                           "JSON.stringify(v); })", "returnByValue": True,
                                             "awaitPromise": True}, session=sid)
        if "exceptionDetails" in res:
            rep.exceptions.append(f"check script: {res['exceptionDetails'].get('text')}")
        else:
            value = res.get("result", {}).get("value")
            rep.check = None if value is None else json.loads(value)
        if regions is not None:
            ids = pipe.send("Runtime.evaluate", {"expression": f"JSON.stringify({regions})", "returnByValue": True},
                            session=sid)["result"]["value"]
            for eid in json.loads(ids):
                box = pipe.send("Runtime.evaluate", {"expression": (
                    f"(function(){{var e=document.getElementById({json.dumps(eid)}); e.scrollIntoView();"
                    "var r=e.getBoundingClientRect();"
                    "return JSON.stringify({x:r.left+window.scrollX,y:r.top+window.scrollY,w:r.width,h:r.height});})()"),
                    "returnByValue": True}, session=sid)["result"]["value"]
                b = json.loads(box)
                if b["w"] < 1 or b["h"] < 1:
                    rep.regions[eid] = b""
                    continue
                # In view and without captureBeyondViewport, which resizes the page (and moves what it shows).
                shot = pipe.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": False, "clip": {
                    "x": b["x"], "y": b["y"], "width": b["w"], "height": b["h"], "scale": 1}}, session=sid)
                rep.regions[eid] = base64.b64decode(shot["data"])
        if screenshot:
            shot = pipe.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": False}, session=sid)
            rep.screenshot = base64.b64decode(shot["data"])
        pipe.pump(0.1)
    finally:
        pipe.close()
    for ev in pipe.events:
        m, p = ev.get("method"), ev.get("params", {})
        if m == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
            rep.console.append({"source": "console", "level": p.get("type"), "text": text})
        elif m == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            rep.exceptions.append(str(d.get("exception", {}).get("description") or d.get("text")))
        elif m == "Log.entryAdded":
            e = p.get("entry", {})
            rep.console.append({"source": str(e.get("source")), "level": e.get("level"),
                                "text": f"[{e.get('source')}] {e.get('text')} {e.get('url', '')}"})
        elif m == "Network.requestWillBeSent":
            rep.requests.append(p.get("request", {}).get("url", ""))
        elif m == "Network.loadingFailed":
            rep.failed_requests.append(f"{p.get('errorText')} ({p.get('requestId')})")
        elif m == "Network.responseReceived":
            status = p.get("response", {}).get("status", 200)
            if status >= 400:
                rep.failed_requests.append(f"HTTP {status} {p.get('response', {}).get('url')}")
    return rep


def drawn_fraction(png: bytes) -> float:
    """The share of a picture's pixels that are not (near) white: 0 for a blank region."""
    import io

    import matplotlib.image as mpimg
    import numpy as np

    if not png:
        return 0.0
    a = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    return float(np.mean(np.any(a < 0.94, axis=-1)))


def coloured_fraction(png: bytes) -> float:
    """The share of a picture's pixels with a clear colour (channel spread above 0.15): the object, the
    cones and the approach arrow of a scene; plotly's grey grid, axis text and toolbar have none."""
    import io

    import matplotlib.image as mpimg
    import numpy as np

    if not png:
        return 0.0
    a = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    return float(np.mean(a.max(axis=-1) - a.min(axis=-1) > 0.15))
