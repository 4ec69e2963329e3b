"""The posing server: one page and one WebSocket per connection, on aiohttp
(the optional extra ``gplvm_ik[pose]``).

Like Jupyter and TensorBoard it binds 127.0.0.1 unless told otherwise,
answers only requests whose ``Host`` is its own (127.0.0.1:PORT,
localhost:PORT, [::1]:PORT and the --host value: the DNS-rebinding
defence) and whose ``Origin``, when a browser sends one (always, on a
WebSocket), is such an address too: another web site open in the same
browser cannot drive it. A refused request gets a 403 with a JSON error.
The page and its scripts come from the package; its Content-Security-Policy
lets it load nothing from anywhere else.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import pathlib
import secrets
import signal
import sys
from typing import Iterable, List, Set

from aiohttp import WSCloseCode, WSMsgType, web

from gplvm_ik import report
from gplvm_ik.pose.session import MessageError, PoseModel, PoseSession, encode

_HERE = pathlib.Path(__file__).resolve().parent
LOOPBACK = ("127.0.0.1", "localhost", "[::1]")
# How long a stop waits for open pages to answer the close, then for the
# request handlers to finish, before it drops them.
CLOSE_SECONDS = 2.0


def allowed_hosts(host: str, port: int) -> Set[str]:
    """The ``Host`` values this server answers: host:port for the loopback
    names and for the address it was bound to."""
    names = set(LOOPBACK)
    if host not in ("", "0.0.0.0", "::"):
        names.add(f"[{host}]" if ":" in host and not host.startswith("[") else host)
    return {f"{n}:{port}".lower() for n in names}


class PoseServer:
    """The application and its state: ``app`` for aiohttp, ``refused`` the
    requests turned away (for logs and tests), ``sessions`` the live ones."""

    def __init__(self, shared: PoseModel, *, log=sys.stderr, workers: int = 2):
        self.shared = shared
        self.allowed: Set[str] = set()
        self.refused: List[str] = []
        self.sessions: dict = {}
        self.sockets: Set[web.WebSocketResponse] = set()
        self.stopping = False
        self.log = log
        self.executor = concurrent.futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="pose-ik")
        self.app = web.Application(middlewares=[self._guard], client_max_size=64 * 1024)
        self.app.add_routes([web.get("/", self._page), web.get("/scene.js", self._script),
                             web.get("/pose.js", self._script), web.get("/ws", self._socket),
                             web.get("/export/{token}.bvh", self._export)])
        self.app.on_shutdown.append(self._close_sockets)
        self.app.on_cleanup.append(self._stop_workers)

    def allow(self, hosts: Iterable[str]) -> None:
        """Answer requests whose ``Host`` is one of ``hosts`` (and WebSockets from those origins) only."""
        self.allowed = {h.lower() for h in hosts}

    def _origins(self) -> Set[str]:
        return {f"http://{h}" for h in self.allowed}

    def _refuse(self, request: web.Request, why: str) -> web.Response:
        line = f"{request.method} {request.path_qs} from {request.remote}: {why}"
        self.refused.append(line)
        print(f"gplvm-ik pose: refused {line}", file=self.log, flush=True)
        return web.json_response({"type": "error", "message": f"refused: {why}"}, status=403)

    @web.middleware
    async def _guard(self, request: web.Request, handler):
        host = request.headers.get("Host", "")
        if host.lower() not in self.allowed:
            return self._refuse(request, f"Host {host[:80]!r} is not this server's")
        origin = request.headers.get("Origin")
        if origin is not None and origin.lower() not in self._origins():
            return self._refuse(request, f"Origin {origin[:80]!r} is not this server's")
        response = await handler(request)
        if isinstance(response, web.Response):
            response.headers.setdefault("Cache-Control", "no-store")
            response.headers.setdefault("X-Content-Type-Options", "nosniff")
        return response

    async def _page(self, request: web.Request) -> web.Response:
        ws_url = f"ws://{request.host}/ws"
        policy = ("default-src 'none'; script-src 'self'; style-src 'unsafe-inline'; img-src 'self' data:; "
                  f"connect-src 'self' {ws_url}; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")
        html = (_HERE / "page.html").read_text(encoding="utf-8")
        return web.Response(text=html, content_type="text/html", charset="utf-8",
                            headers={"Content-Security-Policy": policy, "X-Frame-Options": "DENY"})

    async def _script(self, request: web.Request) -> web.Response:
        name = request.path.lstrip("/")
        text = report.script(name) if name == "scene.js" else (_HERE / name).read_text(encoding="utf-8")
        return web.Response(text=text, content_type="text/javascript", charset="utf-8")

    async def _export(self, request: web.Request) -> web.Response:
        session = self.sessions.get(request.match_info["token"])
        if session is None or session.bvh is None:
            return web.json_response({"type": "error", "message": "no solved path for this page"}, status=404)
        return web.Response(body=session.bvh, content_type="application/octet-stream",
                            headers={"Content-Disposition": 'attachment; filename="pose_path.bvh"'})

    async def _socket(self, request: web.Request) -> web.StreamResponse:
        ws = web.WebSocketResponse(max_msg_size=1 << 20, autoping=True)
        await ws.prepare(request)
        token = secrets.token_urlsafe(16)
        session = PoseSession(self.shared, token)
        self.sessions[token] = session
        self.sockets.add(ws)
        lock = asyncio.Lock()
        wake = asyncio.Event()

        async def send(reply: dict) -> None:
            async with lock:
                if ws.closed or ws.close_code is not None:
                    return
                try:
                    await ws.send_str(encode(reply))
                except ConnectionError:  # the page went away mid-answer: its close ends the loop below
                    pass

        async def solver() -> None:
            loop = asyncio.get_running_loop()
            while True:
                await wake.wait()
                wake.clear()
                plan = session.take()
                while plan is not None:
                    try:
                        # A pose (within its budget) is solved right here: a worker
                        # thread's two wake-ups cost more than the solve on a busy
                        # machine. A path (up to seconds) goes to a worker.
                        if plan.kind == "pose":
                            reply = session.run(plan)
                        else:
                            reply = await loop.run_in_executor(self.executor, session.run, plan)
                    except (ValueError, ArithmeticError) as exc:  # the library's own refusals
                        reply = {"type": "error", "seq": plan.seq, "message": str(exc).splitlines()[0][:300]}
                    await send(reply)
                    plan = session.take()

        task = asyncio.ensure_future(solver())
        peer = request.remote
        try:
            await send({**self.shared.init_message(), "token": token})
            wake.set()  # the home pose
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    try:
                        replies = session.handle(msg.data)
                    except MessageError as exc:
                        await send({"type": "error", "message": str(exc)})
                        continue
                    for reply in replies:
                        await send(reply)
                    if session.dirty or session.path_wanted:
                        wake.set()
                elif msg.type == WSMsgType.BINARY:
                    await send({"type": "error", "message": "messages must be JSON text, not binary"})
                elif msg.type == WSMsgType.ERROR:
                    break
        except ConnectionError:  # the connection dropped while the handler wrote to it
            pass
        finally:
            task.cancel()
            self.sessions.pop(token, None)
            self.sockets.discard(ws)
            if not self.stopping:
                print(f"gplvm-ik pose: a page from {peer} disconnected", file=self.log, flush=True)
        return ws

    async def _close_sockets(self, app) -> None:
        # Open pages would otherwise hold the shutdown for aiohttp's grace
        # period; a page that does not answer the close is dropped.
        self.stopping = True

        async def close(ws: web.WebSocketResponse) -> None:
            try:
                await asyncio.wait_for(ws.close(code=WSCloseCode.GOING_AWAY, message=b"the server stopped"),
                                       CLOSE_SECONDS)
            except (asyncio.TimeoutError, ConnectionError):
                pass
        await asyncio.gather(*(close(ws) for ws in list(self.sockets)))

    async def _stop_workers(self, app) -> None:
        self.executor.shutdown(wait=False)


async def start(shared: PoseModel, host: str = "127.0.0.1", port: int = 0, log=sys.stderr):
    """Start serving (in the running event loop); returns (server, runner,
    the address to open). Port 0 picks a free one."""
    server = PoseServer(shared, log=log)
    runner = web.AppRunner(server.app, access_log=None, handle_signals=False, shutdown_timeout=CLOSE_SECONDS)
    await runner.setup()
    site = web.TCPSite(runner, host, port)
    await site.start()
    bound = runner.addresses[0][1]
    server.allow(allowed_hosts(host, bound))
    shown = "127.0.0.1" if host in ("", "0.0.0.0", "::") else host
    shown = f"[{shown}]" if ":" in shown else shown
    return server, runner, f"http://{shown}:{bound}/"


def serve(shared: PoseModel, host: str = "127.0.0.1", port: int = 8765, log=sys.stderr) -> None:
    """Serve until SIGINT (Ctrl-C) or SIGTERM, printing the one address to
    open. A stop closes every open page with 1001 (going away), waits at
    most CLOSE_SECONDS for each, then ends; a second Ctrl-C ends at once."""

    async def main():
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        _, runner, url = await start(shared, host, port, log)
        print(f"gplvm-ik pose: open {url}", flush=True)
        try:
            await stop.wait()
        finally:
            # From here on a second Ctrl-C interrupts the clean-up itself.
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(sig)
            await runner.cleanup()

    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
    print("gplvm-ik pose: stopped", file=log, flush=True)


__all__ = ["PoseServer", "allowed_hosts", "start", "serve"]
