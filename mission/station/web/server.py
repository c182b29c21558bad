"""Running the app on uvicorn: in the foreground (`corral station serve`) or on a thread
beside a program that pumps its own station (`corral demo --web`)."""

from __future__ import annotations

import socket
import threading
from dataclasses import dataclass

import uvicorn

from mission.station.web.access import Access
from mission.station.web.app import create_app
from mission.station.web.bridge import StationBridge


def bind(host: str, port: int) -> socket.socket:
    """The listening socket (port 0: any free one), bound before uvicorn starts so the
    address is known and a busy port is a clear error."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as e:
        sock.close()
        raise ValueError(f"cannot listen on {host}:{port}: {e.strerror or e}") from e
    sock.listen(64)
    sock.set_inheritable(True)
    return sock


@dataclass
class WebServer:
    bridge: StationBridge
    access: Access
    sock: socket.socket
    server: uvicorn.Server
    thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.sock.getsockname()[:2]
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{port}/"

    @property
    def url_with_token(self) -> str:
        return f"{self.url}#token={self.access.token}"

    def run(self) -> None:
        """In the foreground until Ctrl-C."""
        self.server.run(sockets=[self.sock])

    def start(self) -> WebServer:
        self.thread = threading.Thread(target=self.run, name="web", daemon=True)
        self.thread.start()
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        if self.thread is not None:
            self.thread.join(timeout=10)
        self.sock.close()


def make_server(bridge: StationBridge, host: str = "127.0.0.1", port: int = 8765,
                token: str | None = None) -> WebServer:
    access = Access.for_host(host, token)
    app = create_app(bridge, access)
    config = uvicorn.Config(app, log_level="warning", ws_ping_interval=20.0,
                            ws_ping_timeout=20.0, lifespan="on")
    return WebServer(bridge, access, bind(host, port), uvicorn.Server(config))


def serve_in_background(station, host: str = "127.0.0.1", port: int = 0,  # type: ignore[no-untyped-def]
                        token: str | None = None, **bridge_kw) -> WebServer:
    """The page for a station another program pumps (`corral demo --web`): it watches
    (no fleet commands) and opens camera views. `stop()` it when done."""
    bridge = StationBridge.attach(station, **bridge_kw)
    return make_server(bridge, host, port, token).start()
