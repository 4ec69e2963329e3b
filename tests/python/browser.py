"""Headless Chromium for the page tests and the posing benchmark: where the
browser is, the flags that turn its background services off, a sink proxy
that keeps whatever the browser still sends off the network, and a small
client of the DevTools protocol (CDP, over a WebSocket with aiohttp) that
loads pages, evaluates script, dispatches real mouse events and collects
console errors and every request a page (or any frame or worker in it) makes.

A page is judged by its own requests, as CDP reports them for its target,
never by what reaches the proxy: the browser itself may call home (Chromium
150 sends CONNECT www.google.com:443 whatever it shows), and that traffic
says nothing about the page."""

from __future__ import annotations

import asyncio
import base64
import itertools
import json
import re
import shutil
import socket
import subprocess
import tempfile
import threading
import urllib.parse
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

CHROMIUM = next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")) if p), None)
SKIP_REASON = "no chromium on PATH (make test installs Debian's chromium; apt-get install chromium)"

# Flags of every run: a fresh profile, stderr logs, and every background
# service off (network time, updates, sync, field trials, optimisation hints,
# safe browsing, translation, media router, crash and metrics uploads).
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--no-default-browser-check", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--disable-extensions", "--disable-default-apps", "--disable-field-trial-config",
         "--disable-domain-reliability", "--disable-client-side-phishing-detection", "--disable-breakpad",
         "--disable-crash-reporter", "--metrics-recording-only", "--no-pings", "--safebrowsing-disable-auto-update",
         "--disable-search-engine-choice-screen", "--disable-component-extensions-with-background-pages",
         "--disable-features=NetworkTimeServiceQuerying,OptimizationHints,OptimizationHintsFetching,"
         "OptimizationGuideModelDownloading,OptimizationTargetPrediction,Translate,AutofillServerCommunication,"
         "MediaRouter,DialMediaRouteProvider,CertificateTransparencyComponentUpdater,SafeBrowsing,"
         "InterestFeedContentSuggestions,PrivacySandboxSettings4,CalculateNativeWinOcclusion",
         "--enable-logging=stderr", "--v=0",
         # A page driven by the tests is never in the background: no timer throttling.
         "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
         "--disable-backgrounding-occluded-windows"]

LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "[::1]", "::1")
LOCAL_SCHEMES = ("file", "data", "blob", "about", "chrome", "chrome-extension", "devtools", "javascript")


class Sink:
    """A proxy that answers nothing and records each connection's first
    line: the browser is pointed at it so that nothing it sends leaves the
    machine. What lands here is the browser's and the page's together, so
    it is kept for the record only (``requests``), never to judge a page."""

    def __init__(self):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.requests: List[str] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            with conn:
                conn.settimeout(2)
                try:
                    self.requests.append(conn.recv(200).decode("latin-1").split("\r\n")[0])
                except OSError:
                    self.requests.append("(no request line)")

    def close(self):
        self.sock.close()


def host_of(url: str) -> str:
    """The host a URL (or a proxy's request line) names, lower case, without the port."""
    if " " in url:  # a request line: CONNECT host:443 HTTP/1.1, GET http://host/ HTTP/1.1
        url = url.split()[1] if len(url.split()) > 1 else ""
        if "://" not in url:
            url = "//" + url
    return (urllib.parse.urlsplit(url).hostname or "").lower()


def off_machine(urls: List[str]) -> List[str]:
    """The URLs that would leave this machine: any scheme but the local ones
    (file, data, blob, about, ...) to a host that is not a loopback name."""
    out = []
    for u in urls:
        scheme = urllib.parse.urlsplit(u).scheme.lower()
        if scheme in LOCAL_SCHEMES:
            continue
        host = host_of(u)
        if host in LOOPBACK_HOSTS or host.startswith("127."):
            continue
        out.append(u)
    return out


@dataclass
class Loaded:
    """A page as headless Chromium left it: ``dom`` (its outerHTML),
    ``requests`` (every URL the page or a frame or worker in it asked for),
    ``console_errors`` (uncaught exceptions, console.error, failed loads
    the console reports) and whether ``until`` came true in time."""
    dom: str
    requests: List[str]
    console_errors: List[str]
    ready: bool
    screenshot: Optional[str] = None
    off_machine: List[str] = field(default_factory=list)


def load(tmp_path, url: str, until: Optional[str] = None, screenshot=None, window=(1100, 900),
         timeout: float = 60, settle: float = 0.5) -> Loaded:
    """Open ``url`` in a fresh headless Chromium, wait for its load event and
    for the script expression ``until`` (when given) to be truthy, then
    ``settle`` seconds more for late requests; take a ``screenshot`` (a PNG
    path, the viewport of ``window``) if asked."""

    async def scenario() -> Loaded:
        profile = tempfile.mkdtemp(prefix="profile-", dir=tmp_path)
        async with Browser(profile, window=window) as b:
            page = await b.page()
            await page.send("Emulation.setDeviceMetricsOverride",
                            {"width": window[0], "height": window[1], "deviceScaleFactor": 1, "mobile": False})
            await page.goto(url, timeout)
            ready = True
            if until is not None:
                try:
                    await page.wait_for(until, timeout)
                except TimeoutError:
                    ready = False
            await asyncio.sleep(settle)
            if screenshot is not None:
                await page.screenshot(screenshot)
            dom = await page.evaluate("document.documentElement.outerHTML")
            return Loaded(dom, list(page.requests), list(page.console_errors), ready,
                          str(screenshot) if screenshot is not None else None, off_machine(page.requests))

    return asyncio.run(scenario())


class CdpError(RuntimeError):
    pass


class Page:
    """One tab, attached by a flat CDP session."""

    def __init__(self, browser: "Browser", session: str):
        self.browser, self.session = browser, session
        self.console_errors: List[str] = []
        self.requests: List[str] = []
        self.loaded = asyncio.Event()

    async def send(self, method: str, params: Optional[dict] = None) -> dict:
        return await self.browser.send(method, params, self.session)

    def _event(self, method: str, params: dict) -> None:
        if method == "Runtime.exceptionThrown":
            d = params["exceptionDetails"]
            self.console_errors.append(d.get("exception", {}).get("description") or d.get("text", "exception"))
        elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            self.console_errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params["args"]))
        elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
            self.console_errors.append(params["entry"].get("text", ""))
        elif method == "Network.requestWillBeSent":
            self.requests.append(params["request"]["url"])
        elif method == "Network.webSocketCreated":
            self.requests.append(params["url"])
        elif method == "Page.loadEventFired":
            self.loaded.set()

    async def goto(self, url: str, timeout: float = 30) -> None:
        self.loaded.clear()
        await self.send("Page.navigate", {"url": url})
        await asyncio.wait_for(self.loaded.wait(), timeout)

    async def evaluate(self, expression: str) -> Any:
        r = await self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                 "awaitPromise": True})
        if "exceptionDetails" in r:
            raise CdpError(f"{expression[:80]}: {r['exceptionDetails'].get('text')} "
                           f"{r['exceptionDetails'].get('exception', {}).get('description', '')}")
        return r["result"].get("value")

    async def wait_for(self, expression: str, timeout: float = 30, poll: float = 0.05) -> Any:
        """Poll until ``expression`` is truthy; returns its value."""
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while True:
            value = await self.evaluate(expression)
            if value:
                return value
            if loop.time() > end:
                raise TimeoutError(f"timed out waiting for {expression}")
            await asyncio.sleep(poll)

    async def mouse(self, kind: str, x: float, y: float, buttons: int = 1, clicks: int = 1) -> None:
        """A real mouse event: kind "mousePressed", "mouseMoved" or "mouseReleased"."""
        await self.send("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": "left",
                                                     "buttons": buttons if kind != "mouseReleased" else 0,
                                                     "clickCount": clicks})

    async def drag(self, path, pause: float = 0.0) -> None:
        """Press at path[0], move through the rest, release at the end."""
        (x0, y0), rest = path[0], path[1:]
        await self.mouse("mousePressed", x0, y0)
        for x, y in rest:
            await self.mouse("mouseMoved", x, y)
            if pause:
                await asyncio.sleep(pause)
        x, y = path[-1]
        await self.mouse("mouseReleased", x, y)

    async def click(self, selector: str) -> None:
        await self.evaluate(f"document.querySelector({json.dumps(selector)}).click()")

    async def screenshot(self, path, clip: Optional[Dict[str, float]] = None) -> None:
        params: Dict[str, Any] = {"format": "png"}
        if clip:
            params["clip"] = {**clip, "scale": 1}
        r = await self.send("Page.captureScreenshot", params)
        with open(path, "wb") as f:
            f.write(base64.b64decode(r["data"]))


class Browser:
    """``async with Browser(profile_dir) as b: page = await b.page(url)``.

    Every request for a host off the machine goes to a proxy (``sink_port``,
    or a Sink of its own): loopback stays direct (the pages' servers)."""

    def __init__(self, profile_dir, sink_port: Optional[int] = None, window=(1280, 900), extra=()):
        self._own_sink = Sink() if sink_port is None else None
        port = self._own_sink.port if self._own_sink is not None else sink_port
        self.args = [CHROMIUM, *FLAGS, f"--user-data-dir={profile_dir}", f"--window-size={window[0]},{window[1]}",
                     "--remote-debugging-port=0", f"--proxy-server=http://127.0.0.1:{port}", *extra, "about:blank"]
        self.stderr: List[str] = []
        self._ids = itertools.count(1)
        self._waiting: Dict[int, asyncio.Future] = {}
        self._pages: Dict[str, Page] = {}

    async def __aenter__(self) -> "Browser":
        import aiohttp
        self.proc = await asyncio.create_subprocess_exec(*self.args, stdin=asyncio.subprocess.DEVNULL,
                                                         stdout=asyncio.subprocess.DEVNULL,
                                                         stderr=asyncio.subprocess.PIPE)
        url = None
        assert self.proc.stderr is not None
        while url is None:
            line = (await asyncio.wait_for(self.proc.stderr.readline(), 60)).decode(errors="replace")
            if not line:
                raise CdpError("chromium exited before it listened: " + "".join(self.stderr[-20:]))
            self.stderr.append(line)
            m = re.search(r"DevTools listening on (ws://\S+)", line)
            url = m.group(1) if m else None
        self._drain = asyncio.ensure_future(self._read_stderr())
        self.http = aiohttp.ClientSession()
        self.ws = await self.http.ws_connect(url, max_msg_size=0)
        self._reader = asyncio.ensure_future(self._read())
        return self

    async def _read_stderr(self):
        assert self.proc.stderr is not None
        async for line in self.proc.stderr:
            self.stderr.append(line.decode(errors="replace"))

    async def _read(self):
        async for msg in self.ws:
            data = json.loads(msg.data)
            if "id" in data:
                fut = self._waiting.pop(data["id"], None)
                if fut is not None and not fut.done():
                    if "error" in data:
                        fut.set_exception(CdpError(str(data["error"])))
                    else:
                        fut.set_result(data.get("result", {}))
            elif data.get("sessionId") in self._pages:
                page = self._pages[data["sessionId"]]
                # A frame or worker of the page: its requests are the page's.
                if data["method"] == "Target.attachedToTarget":
                    child = data["params"]["sessionId"]
                    self._pages[child] = page
                    asyncio.ensure_future(self._follow(child))
                page._event(data["method"], data.get("params", {}))

    async def _follow(self, session: str) -> None:
        try:
            await self.send("Network.enable", None, session)
            await self.send("Target.setAutoAttach", {"autoAttach": True, "waitForDebuggerOnStart": False,
                                                     "flatten": True}, session)
        except CdpError:  # a target that ended first, or one without a network (a shared worker)
            pass

    async def send(self, method: str, params: Optional[dict] = None, session: Optional[str] = None) -> dict:
        i = next(self._ids)
        msg: Dict[str, Any] = {"id": i, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        fut = asyncio.get_running_loop().create_future()
        self._waiting[i] = fut
        await self.ws.send_str(json.dumps(msg))
        return await asyncio.wait_for(fut, 60)

    async def page(self, url: Optional[str] = None) -> Page:
        target = (await self.send("Target.createTarget", {"url": "about:blank"}))["targetId"]
        session = (await self.send("Target.attachToTarget", {"targetId": target, "flatten": True}))["sessionId"]
        page = Page(self, session)
        self._pages[session] = page
        for domain in ("Runtime", "Log", "Network", "Page"):
            await page.send(f"{domain}.enable")
        await page.send("Target.setAutoAttach", {"autoAttach": True, "waitForDebuggerOnStart": False, "flatten": True})
        if url:
            await page.goto(url)
        return page

    async def __aexit__(self, *exc) -> None:
        self._reader.cancel()
        await self.ws.close()
        await self.http.close()
        if self.proc.returncode is None:
            self.proc.terminate()
            try:
                await asyncio.wait_for(self.proc.wait(), 20)
            except asyncio.TimeoutError:
                self.proc.kill()
                await self.proc.wait()
        self._drain.cancel()
        if self._own_sink is not None:
            self._own_sink.close()


class PoseProcess:
    """``gplvm-ik pose ARGS --port 0`` in a subprocess: ``url`` is the
    address it printed, ``log()`` what it wrote to stderr so far."""

    def __init__(self, *args: str):
        import sys
        self.proc = subprocess.Popen([sys.executable, "-m", "gplvm_ik", "pose", *args, "--port", "0"],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._err: List[str] = []
        self._drainer = threading.Thread(target=self._drain, daemon=True)
        self._drainer.start()
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        m = re.search(r"open (http://\S+)", line)
        if not m:
            self.proc.kill()
            raise RuntimeError(f"gplvm-ik pose did not start: {line!r} {''.join(self._err)}")
        self.url = m.group(1)
        self.port = int(self.url.rstrip("/").rsplit(":", 1)[1])

    def _drain(self):
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self._err.append(line)

    def log(self) -> str:
        return "".join(self._err)

    def close(self):
        import signal
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(20)
            except Exception:
                self.proc.kill()
                self.proc.wait()
        self._drainer.join(10)
        for pipe in (self.proc.stdout, self.proc.stderr):
            if pipe is not None:
                pipe.close()

    def __enter__(self) -> "PoseProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
