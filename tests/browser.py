"""Headless Chromium driven over the DevTools protocol on a pipe (no pip dependency).

``Browser()`` starts Debian's ``chromium`` with ``--remote-debugging-pipe`` (the protocol
on file descriptors 3 and 4, NUL-separated JSON) and a fresh profile, with no network
features (the machine has no network, and without these flags it keeps trying);
``page.open(url)`` loads a page and waits for its load event, ``page.eval(js)`` returns
a value, ``page.screenshot()`` the PNG bytes, ``page.console`` the console messages and
uncaught exceptions seen so far.  ``browser_problem()`` says why no browser can be run
here (the tests skip with it).
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import threading
import time

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--mute-audio", "--no-default-browser-check",
         "--disable-features=Translate,MediaRouter,OptimizationHints", "--hide-scrollbars"]


def chromium_path() -> str | None:
    for name in (os.environ.get("NPR_CHROMIUM") or "", "chromium", "chromium-browser", "google-chrome"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


_problem: list = []


def browser_problem() -> str | None:
    """None when a headless Chromium can be started here, else why not (asked once: the
    browser must answer ``--version``, which Ubuntu's snap shim without snapd does not)."""
    if _problem:
        return _problem[0]
    exe = chromium_path()
    if exe is None:
        problem = "no Chromium here (apt-get install chromium; .ci/run installs it)"
    else:
        try:
            r = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
            ok = r.returncode == 0 and "chrom" in r.stdout.lower()
            said = ((r.stderr or r.stdout).strip().splitlines() or [""])[-1]
            problem = None if ok else f"{exe} --version failed (exit {r.returncode}): {said}"
        except (OSError, subprocess.TimeoutExpired) as exc:
            problem = f"{exe} does not run: {exc}"
    _problem.append(problem)
    return problem


def _pipe_fds(read_fd: int, write_fd: int) -> None:
    """In the child: the command pipe on fd 3, the event pipe on fd 4 (through fds above
    both, so that neither overwrites the other)."""
    os.dup2(read_fd, 200)
    os.dup2(write_fd, 201)
    os.dup2(200, 3)
    os.dup2(201, 4)


class BrowserError(RuntimeError):
    pass


class Browser:
    """One Chromium process; ``new_page()`` opens a tab (a DevTools target)."""

    def __init__(self, width: int = 1280, height: int = 900, timeout: float = 30.0) -> None:
        exe = chromium_path()
        if exe is None:
            raise BrowserError(browser_problem())
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="npr-chromium-")
        r_cmd, w_cmd = os.pipe()      # we write commands -> chromium reads fd 3
        r_ev, w_ev = os.pipe()        # chromium writes fd 4 -> we read
        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self.profile}", f"--window-size={width},{height}",
             "--remote-debugging-pipe", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            pass_fds=(3, 4), preexec_fn=lambda: _pipe_fds(r_cmd, w_ev))
        os.close(r_cmd)
        os.close(w_ev)
        self._out = os.fdopen(w_cmd, "wb", buffering=0)
        self._in = os.fdopen(r_ev, "rb", buffering=0)
        self._next = 0
        self._lock = threading.Lock()
        self._cond = threading.Condition()
        self._replies: dict[int, dict] = {}
        self._events: list[dict] = []
        self._closed = False
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.width, self.height = width, height

    # -- the protocol ----------------------------------------------------------------
    def _read(self) -> None:
        buf = b""
        while True:
            try:
                chunk = self._in.read(65536)
            except OSError:
                chunk = b""
            if not chunk:
                with self._cond:
                    self._closed = True
                    self._cond.notify_all()
                return
            buf += chunk
            while b"\0" in buf:
                raw, buf = buf.split(b"\0", 1)
                msg = json.loads(raw)
                with self._cond:
                    if "id" in msg:
                        self._replies[msg["id"]] = msg
                    else:
                        self._events.append(msg)
                    self._cond.notify_all()

    def send(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float | None = None) -> dict:
        with self._lock:
            self._next += 1
            mid = self._next
            msg = {"id": mid, "method": method, "params": params or {}}
            if session:
                msg["sessionId"] = session
            self._out.write(json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + (timeout or self.timeout)
        with self._cond:
            while mid not in self._replies:
                if self._closed:
                    raise BrowserError(f"chromium exited during {method}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise BrowserError(f"no answer to {method} in {timeout or self.timeout} s")
                self._cond.wait(left)
            reply = self._replies.pop(mid)
        if "error" in reply:
            raise BrowserError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def wait_event(self, method: str, session: str | None, since: int, timeout: float | None = None) -> dict:
        deadline = time.monotonic() + (timeout or self.timeout)
        with self._cond:
            while True:
                for ev in self._events[since:]:
                    if ev.get("method") == method and (session is None or ev.get("sessionId") == session):
                        return ev
                if self._closed:
                    raise BrowserError(f"chromium exited waiting for {method}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise BrowserError(f"no {method} in {timeout or self.timeout} s")
                self._cond.wait(left)

    def events(self, session: str | None = None) -> list[dict]:
        with self._cond:
            return [e for e in self._events if session is None or e.get("sessionId") == session]

    def new_page(self, thread_time: bool = False) -> Page:
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        page = Page(self, session, target)
        for domain in ("Page", "Runtime", "Log"):
            self.send(f"{domain}.enable", session=session)
        self.send("Performance.enable", {"timeDomain": "threadTicks" if thread_time else "timeTicks"}, session=session)
        self.send("Emulation.setDeviceMetricsOverride",
                  {"width": self.width, "height": self.height, "deviceScaleFactor": 1, "mobile": False},
                  session=session)
        return page

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                try:
                    self.send("Browser.close", timeout=5)
                except BrowserError:
                    pass
                try:
                    self.proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
        finally:
            for f in (self._out, self._in):
                try:
                    f.close()
                except OSError:
                    pass
            shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Page:
    def __init__(self, browser: Browser, session: str, target: str) -> None:
        self.b, self.session, self.target = browser, session, target

    def close(self) -> None:
        self.b.send("Target.closeTarget", {"targetId": self.target})

    def send(self, method: str, params: dict | None = None, timeout: float | None = None) -> dict:
        return self.b.send(method, params, self.session, timeout)

    def open(self, url: str, timeout: float | None = None) -> float:
        """Navigate and wait for the load event; returns the seconds it took."""
        since = len(self.b.events())
        t = time.perf_counter()
        reply = self.send("Page.navigate", {"url": url})
        if reply.get("errorText"):
            raise BrowserError(f"cannot open {url}: {reply['errorText']}")
        self.b.wait_event("Page.loadEventFired", self.session, since, timeout)
        return time.perf_counter() - t

    def eval(self, expression: str, timeout: float | None = None):
        """The value of a JavaScript expression (awaited when it is a promise)."""
        r = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                           "awaitPromise": True}, timeout)
        if "exceptionDetails" in r:
            d = r["exceptionDetails"]
            raise BrowserError(f"{expression[:80]!r} threw: {d.get('exception', {}).get('description') or d}")
        return r.get("result", {}).get("value")

    def metrics(self) -> dict[str, float]:
        """Chromium's performance counters for this tab (``Performance.getMetrics``), in
        seconds where they are times. With ``thread_time=True`` given to ``Browser.new_page``,
        ``ThreadTime`` and the durations are CPU time of the page's main thread, which the
        machine's other work does not stretch."""
        return {m["name"]: m["value"] for m in self.send("Performance.getMetrics")["metrics"]}

    def screenshot(self, full_page: bool = False) -> bytes:
        params: dict = {"format": "png"}
        if full_page:
            m = self.send("Page.getLayoutMetrics")["cssContentSize"]
            params["clip"] = {"x": 0, "y": 0, "width": m["width"], "height": m["height"], "scale": 1}
            params["captureBeyondViewport"] = True
        return base64.b64decode(self.send("Page.captureScreenshot", params)["data"])

    @property
    def console(self) -> list[str]:
        """Console messages of level warning or error, uncaught exceptions, and failed loads."""
        out = []
        for ev in self.b.events(self.session):
            m, p = ev.get("method"), ev.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "warning", "assert"):
                out.append(f"console.{p['type']}: " + " ".join(str(a.get("value", a.get("description")))
                                                               for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                out.append("exception: " + str(d.get("exception", {}).get("description") or d.get("text")))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") in ("error", "warning"):
                e = p["entry"]
                out.append(f"log.{e['level']}: {e.get('text')} {e.get('url', '')}".strip())
        return out
