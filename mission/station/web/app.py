"""The Starlette app: the page and its assets, the fleet's picture over a WebSocket, and
the operator's commands (WebSocket or POST), behind `access`.

Each page has a sender of its own that sends only the newest state when it falls behind
(states are whole pictures: a late one is worth nothing), while events, answers and
camera frames go in order (frames: the newest per boat). A slow tablet then skips
pictures instead of stuttering the others.

The WebSocket protocol, JSON text both ways (camera frames are binary: b"J", the boat's
system id as one byte, then the JPEG):
  page -> server  {"type": "auth", "token": T, "operator": NAME}
                  {"type": "command", "id": N, "command": C, "args": {...}, "confirmed": B}
  server -> page  hello, auth, history (the timeline so far), state (STATE_HZ), truth,
                  event, result {id, ok, text}, refused {id, reason}
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import re
from collections import deque
from dataclasses import dataclass, field
from importlib import resources
from itertools import count
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from mission.station.web.access import Access, CommandLog, RateLimiter
from mission.station.web.bridge import DANGEROUS, FLEET_COMMANDS, CommandRefused, StationBridge

STATIC = resources.files("mission.station.web") / "static"
COMMAND_WAIT_S = 600.0
"""How long a POST waits for its command's answer (an upload of 50 missions is the longest)."""
OUTBOX_KEPT = 500
COMMANDS = frozenset(FLEET_COMMANDS) | {"camera"}
PAGE_HEADERS = {
    "Cache-Control": "no-store",
    # Only our own scripts and our own WebSocket; no framing (the confirm buttons must not
    # be clicked through another site's page).
    "Content-Security-Policy": "default-src 'self'; img-src 'self' blob: data:; "
                               "connect-src 'self'; frame-ancestors 'none'",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
}


def _operator(name: object) -> str:
    text = re.sub(r"[^A-Za-z0-9_.-]", "", str(name or ""))[:32]
    return text or "operator"


@dataclass
class Client:
    id: str
    peer: str
    can_read: bool
    ws: WebSocket | None = None
    operator: str | None = None
    latest_state: str | None = None
    outbox: deque = field(default_factory=lambda: deque(maxlen=OUTBOX_KEPT))
    frames: dict[int, bytes] = field(default_factory=dict)
    cameras: set[int] = field(default_factory=set)
    wake: asyncio.Event = field(default_factory=asyncio.Event)

    @property
    def who(self) -> str:
        return f"{self.operator or 'unauthenticated'}@{self.peer}"


class Hub:
    """Everything the bridge publishes, handed to every page (on the server's loop)."""

    def __init__(self) -> None:
        self.clients: dict[str, Client] = {}
        self.waiting: dict[str, asyncio.Future] = {}

    def publish(self, kind: str, payload: object) -> None:
        if kind == "result":
            fut = self.waiting.pop(str(payload.get("client")), None)  # type: ignore[attr-defined]
            if fut is not None and not fut.done():
                fut.set_result(payload)
        for c in self.clients.values():
            if not c.can_read:
                continue
            if kind == "state":
                c.latest_state = payload  # type: ignore[assignment]
            elif kind == "frame":
                sid, data = payload  # type: ignore[misc]
                if sid in c.cameras:
                    c.frames[sid] = data
            elif kind == "event":
                c.outbox.append(json.dumps({"type": "event", "event": payload}))
            elif kind == "truth":
                c.outbox.append(payload)
            elif kind == "result" and str(payload.get("client", "")).split("#")[0] == c.id:  # type: ignore[attr-defined]
                c.outbox.append(json.dumps(payload))
            else:
                continue
            c.wake.set()


def create_app(bridge: StationBridge, access: Access, limiter: RateLimiter | None = None,
               command_log: CommandLog | None = None) -> Starlette:
    hub = Hub()
    limiter = limiter or RateLimiter(bridge.clock)
    command_log = command_log or CommandLog(bridge.clock)
    ids = count(1)
    loop_holder: list[asyncio.AbstractEventLoop] = []

    def from_bridge(kind: str, payload: object) -> None:
        loop = loop_holder[0] if loop_holder else None
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(hub.publish, kind, payload)

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette):  # type: ignore[no-untyped-def]
        loop_holder.append(asyncio.get_running_loop())
        bridge.subscribe(from_bridge)
        try:
            yield
        finally:
            bridge.unsubscribe(from_bridge)

    def answered(who: str, result: dict) -> None:
        """A command's outcome: into the log beside its sending, and back to its page."""
        command_log.add(who, str(result.get("command")), {},
                        f"{'done' if result.get('ok') else 'failed'}: {result.get('text')}")
        from_bridge("result", result)

    def bearer(request: Request) -> str | None:
        h = request.headers.get("authorization", "")
        return h[7:].strip() if h.lower().startswith("bearer ") else None

    def gate(who: str, client_key: str, command: str, args: object, confirmed: bool,
             authed: bool, http: bool = False) -> str | None:
        """Why this command is refused, or None; every command is logged either way."""
        shape_ok = isinstance(args, dict)
        if not shape_ok:
            args = {"args": args}
        if not authed:
            why = "not authenticated: send the station's token first"
        elif not shape_ok:
            why = "args: a JSON object is needed"
        elif command not in COMMANDS:
            why = f"unknown command {command!r}"
        elif http and command == "camera":
            why = "camera views are for the page: they stream over its WebSocket"
        elif not limiter.allow(who):
            why = (f"rate limit: at most {limiter.burst:g} commands at once and "
                   f"{limiter.per_s:g} a second")
        elif command in DANGEROUS and confirmed is not True:
            why = f"{command} must be confirmed"
        else:
            why = None
        command_log.add(who, str(command), args, "accepted" if why is None else f"refused: {why}")
        return why

    # -------------------------------------------------------------- HTTP
    async def index(request: Request) -> Response:
        return FileResponse(str(STATIC / "index.html"), media_type="text/html",
                            headers=PAGE_HEADERS)

    async def favicon(request: Request) -> Response:
        return Response(status_code=204)

    async def api_state(request: Request) -> Response:
        if not access.read_open and not access.check(bearer(request)):
            return JSONResponse({"error": "token required"}, status_code=401)
        return Response(bridge.state_json, media_type="application/json")

    async def api_log(request: Request) -> Response:
        if not access.check(bearer(request)):
            return JSONResponse({"error": "token required"}, status_code=401)
        return JSONResponse([r.to_dict() for r in command_log.records])

    async def api_command(request: Request) -> Response:
        host = request.client.host if request.client else "?"
        try:
            body = await request.json()
            if not isinstance(body, dict):
                raise ValueError("not an object")
        except ValueError:
            return JSONResponse({"ok": False, "text": "body: a JSON object is needed"}, 400)
        authed = access.check(bearer(request))
        who = f"{_operator(body.get('operator')) if authed else 'unauthenticated'}@{host}"
        command, args = str(body.get("command")), body.get("args") or {}
        why = gate(who, who, command, args, body.get("confirmed") is True, authed, http=True)
        if why is not None:
            return JSONResponse({"ok": False, "text": why}, status_code=401 if not authed
                                else 429 if why.startswith("rate") else 400)
        key = f"http{next(ids)}"
        fut = asyncio.get_running_loop().create_future()
        hub.waiting[key] = fut
        try:
            bridge.submit(command, args, who, key, lambda r: answered(who, r))
        except CommandRefused as e:
            hub.waiting.pop(key, None)
            return JSONResponse({"ok": False, "text": str(e)}, status_code=409)
        try:
            result = await asyncio.wait_for(fut, COMMAND_WAIT_S)
        except TimeoutError:
            return JSONResponse({"ok": False, "text": "no answer yet (still running)"}, 504)
        return JSONResponse({"ok": result["ok"], "text": result["text"]})

    # -------------------------------------------------------------- WebSocket
    async def ws_endpoint(ws: WebSocket) -> None:
        origin = ws.headers.get("origin")
        if origin is not None and urlsplit(origin).netloc != ws.headers.get("host"):
            await ws.close(code=4403)  # another site's page in the operator's browser
            return
        await ws.accept()
        peer = ws.client.host if ws.client else "?"
        client = Client(f"ws{next(ids)}", peer, access.read_open, ws)
        hub.clients[client.id] = client
        await ws.send_text(json.dumps({
            "type": "hello", "read_open": access.read_open, "client": client.id,
            "dangerous": sorted(DANGEROUS), "commands_open": bridge.owned,
            "rate": {"burst": limiter.burst, "per_s": limiter.per_s}}))
        if client.can_read:
            await _greet(client)
        sender = asyncio.create_task(_sender(client))
        try:
            while True:
                text = await ws.receive_text()
                await _on_message(client, text)
        except WebSocketDisconnect:
            pass
        finally:
            sender.cancel()
            hub.clients.pop(client.id, None)
            bridge.drop_client(client.id)

    async def _greet(client: Client) -> None:
        assert client.ws is not None
        await client.ws.send_text(json.dumps({"type": "history",
                                              "events": bridge.events_so_far()}))
        if bridge.truth_json():
            client.outbox.append(bridge.truth_json())
        client.latest_state = bridge.state_json
        client.wake.set()

    async def _on_message(client: Client, text: str) -> None:
        assert client.ws is not None
        try:
            msg = json.loads(text)
            if not isinstance(msg, dict):
                raise ValueError
        except ValueError:
            await client.ws.send_text(json.dumps({"type": "refused", "id": None,
                                                  "reason": "not a JSON object"}))
            return
        if msg.get("type") == "auth":
            ok = access.check(msg.get("token") if isinstance(msg.get("token"), str) else None)
            if ok:
                client.operator = _operator(msg.get("operator"))
                was_reading = client.can_read
                client.can_read = True
                if not was_reading:
                    await _greet(client)
            command_log.add(client.who if ok else f"unauthenticated@{client.peer}", "auth",
                            {}, "accepted" if ok else "refused: wrong token")
            await client.ws.send_text(json.dumps({"type": "auth", "ok": ok,
                                                  "who": client.who if ok else None}))
            return
        if msg.get("type") != "command":
            await client.ws.send_text(json.dumps({"type": "refused", "id": msg.get("id"),
                                                  "reason": f"unknown type {msg.get('type')!r}"}))
            return
        command, args = str(msg.get("command")), msg.get("args") or {}
        why = gate(client.who, client.id, command, args, msg.get("confirmed") is True,
                   client.operator is not None)
        if why is None:
            mid = msg.get("id")
            key = f"{client.id}#{mid}"

            def reply(r: dict, who: str = client.who) -> None:
                answered(who, dict(r, id=mid))

            try:
                if command == "camera":
                    sid = int(args.get("system_id", -1)) if isinstance(args, dict) else -1
                    if args.get("on", True):
                        client.cameras.add(sid)
                    else:
                        client.cameras.discard(sid)
                bridge.submit(command, args, client.who, key, reply)
                return
            except (CommandRefused, TypeError, ValueError) as e:
                why = str(e)
        await client.ws.send_text(json.dumps({"type": "refused", "id": msg.get("id"),
                                              "command": command, "reason": why}))

    async def _sender(client: Client) -> None:
        ws = client.ws
        assert ws is not None
        try:
            while True:
                await client.wake.wait()
                client.wake.clear()
                while client.outbox:
                    await ws.send_text(client.outbox.popleft())
                if client.latest_state is not None:
                    state, client.latest_state = client.latest_state, None
                    await ws.send_text(state)
                frames, client.frames = client.frames, {}
                for sid, data in frames.items():
                    await ws.send_bytes(b"J" + bytes([sid & 0xFF]) + data)
        except (WebSocketDisconnect, RuntimeError):
            return

    routes = [
        Route("/", index),
        Route("/favicon.ico", favicon),
        Route("/api/state", api_state),
        Route("/api/log", api_log),
        Route("/api/command", api_command, methods=["POST"]),
        WebSocketRoute("/ws", ws_endpoint),
        Mount("/static", StaticFiles(directory=str(STATIC)), name="static"),
    ]
    app = Starlette(routes=routes, lifespan=lifespan)
    app.state.hub = hub
    app.state.command_log = command_log
    app.state.limiter = limiter
    return app
