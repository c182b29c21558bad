"""Links from pymavlink-style connection strings; the only module that touches sockets.

Supported: `udpin:HOST:PORT` (listen; replies go to every peer heard from),
`udpout:HOST:PORT` (send to a fixed peer, hear its replies), `tcp:HOST:PORT`
(connect, reconnecting when dropped), `tcpin:HOST:PORT` (listen, several clients),
and a serial device, `/dev/ttyUSB0:57600` or `serial:/dev/ttyUSB0:57600`.
Every link is non-blocking and exposes the file objects a selector waits on.
"""

from __future__ import annotations

import errno
import socket
from dataclasses import dataclass
from typing import Protocol

DEFAULT_BAUD = 57600
UDP_MAX = 65535


class LinkError(ValueError):
    """A connection string that cannot be used, with the reason."""


@dataclass(frozen=True)
class LinkSpec:
    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.device}:{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


def parse_url(url: str) -> LinkSpec:
    """A pymavlink-style string; MAVSDK's `kind://host:port` spelling is accepted too."""
    text = url.strip()
    for kind in ("udpin", "udpout", "tcpin", "tcpout", "tcp", "udp"):
        prefix = kind + ":"
        if text.startswith(prefix):
            rest = text[len(prefix):].removeprefix("//")
            host, sep, port_text = rest.rpartition(":")
            if not sep or not host:
                raise LinkError(f"{url!r}: expected {kind}:HOST:PORT")
            try:
                port = int(port_text)
            except ValueError:
                raise LinkError(f"{url!r}: port {port_text!r} is not a number") from None
            if not 0 < port < 65536:
                raise LinkError(f"{url!r}: port {port} outside 1..65535")
            if kind == "udp":  # pymavlink's plain "udp:" listens
                kind = "udpin"
            if kind == "tcpout":
                kind = "tcp"
            return LinkSpec(kind, host, port)
    device = text.removeprefix("serial:").removeprefix("//")
    if device.startswith("/dev/") or device.upper().startswith("COM"):
        dev, sep, baud_text = device.rpartition(":")
        if not sep:
            dev, baud_text = device, str(DEFAULT_BAUD)
        try:
            baud = int(baud_text)
        except ValueError:
            raise LinkError(f"{url!r}: baud {baud_text!r} is not a number") from None
        return LinkSpec("serial", device=dev, baud=baud)
    raise LinkError(
        f"{url!r}: not a connection string (udpin:HOST:PORT, udpout:HOST:PORT, "
        "tcp:HOST:PORT, tcpin:HOST:PORT or /dev/DEVICE:BAUD)")


class Link(Protocol):
    spec: LinkSpec

    def fileobjs(self) -> list[object]:
        """What a selector should wait on for this link to have data."""
        ...

    def receive(self, fileobj: object) -> list[tuple[bytes, object]]:
        """Data ready on `fileobj`, each with an opaque peer key for per-peer parsing."""
        ...

    def send(self, data: bytes) -> None: ...

    def close(self) -> None: ...

    @property
    def bytes_per_s(self) -> float | None:
        """Capacity to pace bulk transfers by; None where the link is not the bottleneck."""
        ...


def _bind_error(spec: LinkSpec, e: OSError) -> LinkError:
    if e.errno == errno.EADDRINUSE:
        return LinkError(f"{spec}: port {spec.port} is already in use")
    return LinkError(f"{spec}: {e.strerror or e}")


class UdpInLink:
    def __init__(self, spec: LinkSpec) -> None:
        self.spec = spec
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((spec.host, spec.port))
        except OSError as e:
            self.sock.close()
            raise _bind_error(spec, e) from None
        self.sock.setblocking(False)
        self.peers: list[tuple[str, int]] = []

    bytes_per_s = None

    def fileobjs(self) -> list[object]:
        return [self.sock]

    def receive(self, fileobj: object) -> list[tuple[bytes, object]]:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(UDP_MAX)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:
                continue
            if addr not in self.peers:
                self.peers.append(addr)
            out.append((data, addr))

    def send(self, data: bytes) -> None:
        for addr in self.peers:
            try:
                self.sock.sendto(data, addr)
            except (BlockingIOError, ConnectionRefusedError):
                pass

    def close(self) -> None:
        self.sock.close()


class UdpOutLink:
    def __init__(self, spec: LinkSpec) -> None:
        self.spec = spec
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.connect((spec.host, spec.port))
        except OSError as e:
            self.sock.close()
            raise LinkError(f"{spec}: {e.strerror or e}") from None
        self.sock.setblocking(False)

    bytes_per_s = None

    def fileobjs(self) -> list[object]:
        return [self.sock]

    def receive(self, fileobj: object) -> list[tuple[bytes, object]]:
        out: list[tuple[bytes, object]] = []
        while True:
            try:
                out.append((self.sock.recv(UDP_MAX), "peer"))
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:  # nobody listening yet: normal for udpout
                continue

    def send(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except (BlockingIOError, ConnectionRefusedError):
            pass

    def close(self) -> None:
        self.sock.close()


class _TcpStream:
    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.alive = True

    def read(self) -> bytes:
        chunks = []
        while True:
            try:
                data = self.sock.recv(UDP_MAX)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.alive = False
                break
            if not data:
                self.alive = False
                break
            chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        try:
            self.sock.sendall(data)
        except BlockingIOError:
            pass  # a stalled client loses frames rather than stalling the vehicle
        except OSError:
            self.alive = False


class TcpServerLink:
    def __init__(self, spec: LinkSpec) -> None:
        self.spec = spec
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind((spec.host, spec.port))
        except OSError as e:
            self.server.close()
            raise _bind_error(spec, e) from None
        self.server.listen(4)
        self.server.setblocking(False)
        self.clients: dict[socket.socket, _TcpStream] = {}
        self.changed = False

    bytes_per_s = None

    def fileobjs(self) -> list[object]:
        return [self.server, *self.clients]

    def receive(self, fileobj: object) -> list[tuple[bytes, object]]:
        if fileobj is self.server:
            try:
                sock, _ = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return []
            self.clients[sock] = _TcpStream(sock)
            self.changed = True
            return []
        stream = self.clients.get(fileobj)  # type: ignore[call-overload]
        if stream is None:
            return []
        data = stream.read()
        if not stream.alive:
            del self.clients[stream.sock]
            stream.sock.close()
            self.changed = True
        return [(data, stream.sock)] if data else []

    def send(self, data: bytes) -> None:
        for stream in list(self.clients.values()):
            stream.write(data)

    def close(self) -> None:
        for sock in self.clients:
            sock.close()
        self.server.close()


class TcpClientLink:
    def __init__(self, spec: LinkSpec) -> None:
        self.spec = spec
        self.stream: _TcpStream | None = None
        self.changed = False
        self._connect()
        if self.stream is None:
            raise LinkError(f"{spec}: nothing is listening on {spec.host}:{spec.port}")

    bytes_per_s = None

    def _connect(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.settimeout(2.0)
        try:
            sock.connect((self.spec.host, self.spec.port))
        except OSError:
            sock.close()
            return
        self.stream = _TcpStream(sock)
        self.changed = True

    def fileobjs(self) -> list[object]:
        return [self.stream.sock] if self.stream else []

    def receive(self, fileobj: object) -> list[tuple[bytes, object]]:
        if self.stream is None:
            return []
        data = self.stream.read()
        if not self.stream.alive:
            self.stream.sock.close()
            self.stream = None
            self.changed = True
        return [(data, "peer")] if data else []

    def send(self, data: bytes) -> None:
        if self.stream is not None:
            self.stream.write(data)

    def close(self) -> None:
        if self.stream:
            self.stream.sock.close()


class SerialLink:
    def __init__(self, spec: LinkSpec) -> None:
        import serial  # pyserial: imported here so UDP-only installs never load it

        self.spec = spec
        try:
            self.port = serial.Serial(spec.device, spec.baud, timeout=0, write_timeout=0)
        except serial.SerialException as e:
            raise LinkError(f"{spec}: {e}") from None

    @property
    def bytes_per_s(self) -> float:
        return self.spec.baud / 10.0  # 8N1: ten bits on the wire per byte

    def fileobjs(self) -> list[object]:
        return [self.port]

    def receive(self, fileobj: object) -> list[tuple[bytes, object]]:
        data = self.port.read(self.port.in_waiting or 1)
        return [(data, "peer")] if data else []

    def send(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except Exception:  # pyserial raises its own timeout type when the buffer is full
            pass

    def close(self) -> None:
        self.port.close()


def free_loopback_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that nothing holds right now (for tests, the demo and the bench)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


_KINDS = {
    "udpin": UdpInLink,
    "udpout": UdpOutLink,
    "tcpin": TcpServerLink,
    "tcp": TcpClientLink,
    "serial": SerialLink,
}


def open_link(url: str) -> Link:
    """Open the link a connection string names; `LinkError` says why it cannot."""
    spec = parse_url(url)
    return _KINDS[spec.kind](spec)  # type: ignore[no-any-return]
