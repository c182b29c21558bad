"""Links from pymavlink-style connection strings; the only module that touches sockets.

Supported: `udpin:HOST:PORT` (listen; replies go to every peer heard from),
`udpout:HOST:PORT` (send to a fixed peer, hear its replies), `tcp:HOST:PORT`
(connect, reconnecting when dropped), `tcpin:HOST:PORT` (listen, several clients),
and a serial device, `/dev/ttyUSB0:57600` or `serial:/dev/ttyUSB0:57600`.

Every link is non-blocking and exposes the file objects a selector waits on, for
reading and (while output is pending or a connect is under way) for writing. Time
comes from the router's clock through `receive` and `service`: peers are forgotten
after `PEER_IDLE_S` of silence, and at most `MAX_PEERS` are served at once, so a
flood of forged source addresses costs a dropped datagram each, not a parser and a
copy of every frame. A device or connection that fails is marked down, reported in
`notices`, and reopened every `REOPEN_S` without blocking the loop.
"""

from __future__ import annotations

import errno
import select
import socket
from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol

DEFAULT_BAUD = 57600
UDP_MAX = 65535
MAX_PEERS = 16  # UDP peers or TCP clients served at once on one link
PEER_IDLE_S = 10.0  # ten missed GCS heartbeats: the peer is gone
REOPEN_S = 1.0  # between attempts to reopen a serial device or reconnect a TCP client
CONNECT_WAIT_S = 0.5  # at start only: long enough to say "nothing is listening" on a LAN
TX_BUFFER_BYTES = 64 * 1024  # unsent bytes held per connection before whole frames drop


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
    explicit = text.startswith("serial:")  # then any path will do (a udev symlink, a pty)
    device = text.removeprefix("serial:").removeprefix("//")
    if explicit or device.startswith("/dev/") or device.upper().startswith("COM"):
        dev, sep, baud_text = device.rpartition(":")
        if not sep:
            dev, baud_text = device, str(DEFAULT_BAUD)
        try:
            baud = int(baud_text)
        except ValueError:
            raise LinkError(f"{url!r}: baud {baud_text!r} is not a number") from None
        if baud <= 0:
            raise LinkError(f"{url!r}: baud {baud} must be a positive number")
        return LinkSpec("serial", device=dev, baud=baud)
    raise LinkError(
        f"{url!r}: not a connection string (udpin:HOST:PORT, udpout:HOST:PORT, "
        "tcp:HOST:PORT, tcpin:HOST:PORT or /dev/DEVICE:BAUD)")


class Link(Protocol):
    spec: LinkSpec
    up: bool
    notices: list[str]
    """What happened to the link (down, back up, peers refused), for the router to report."""
    forgotten: list[object]
    """Peer keys no longer served (idle, closed), for the router to drop their parsers."""

    def fileobjs(self) -> list[object]:
        """What a selector should wait on for this link to have data."""
        ...

    def writing(self) -> list[object]:
        """What a selector should wait on to be writable: pending output or a connect."""
        ...

    def receive(self, fileobj: object, now_s: float) -> list[tuple[bytes, object]]:
        """Data ready on `fileobj`, each with an opaque peer key for per-peer parsing."""
        ...

    def writable(self, fileobj: object, now_s: float) -> None:
        """`fileobj` can take more bytes: flush what is pending or finish a connect."""
        ...

    def send(self, data: bytes) -> None:
        """Queue one whole frame (or several) for every peer; never part of one."""
        ...

    def service(self, now_s: float) -> None:
        """Housekeeping on the link clock: expire peers, reopen, reconnect."""
        ...

    def close(self) -> None: ...

    @property
    def bytes_per_s(self) -> float | None:
        """Capacity to pace bulk transfers by; None where the link is not the bottleneck."""
        ...


def _bind_error(spec: LinkSpec, e: OSError) -> LinkError:
    if e.errno == errno.EADDRINUSE:
        return LinkError(f"{spec}: port {spec.port} is already in use")
    return LinkError(f"{spec}: {e.strerror or e}")


class _LinkBase:
    """What every link shares: status, notices and the defaults for the optional parts."""

    bytes_per_s: float | None = None

    def __init__(self, spec: LinkSpec) -> None:
        self.spec = spec
        self.up = True
        self.notices: list[str] = []
        self.forgotten: list[object] = []

    def writing(self) -> list[object]:
        return []

    def writable(self, fileobj: object, now_s: float) -> None:
        return None

    def service(self, now_s: float) -> None:
        return None


class UdpInLink(_LinkBase):
    def __init__(self, spec: LinkSpec) -> None:
        super().__init__(spec)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((spec.host, spec.port))
        except OSError as e:
            self.sock.close()
            raise _bind_error(spec, e) from None
        self.sock.setblocking(False)
        self.peers: OrderedDict[tuple[str, int], float] = OrderedDict()  # oldest heard first
        self.refused = 0  # datagrams from peers beyond MAX_PEERS
        self._full_reported = False

    def fileobjs(self) -> list[object]:
        return [self.sock]

    def receive(self, fileobj: object, now_s: float) -> list[tuple[bytes, object]]:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(UDP_MAX)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:
                continue
            if addr in self.peers:
                self.peers.move_to_end(addr)
            elif len(self.peers) < MAX_PEERS:
                self._full_reported = False
            else:
                # Full: the peers we already serve keep their places; a newcomer waits for
                # one to fall silent. (Evicting the oldest would let a flood evict the GCS.)
                self.refused += 1
                if not self._full_reported:
                    self._full_reported = True
                    self.notices.append(f"{self.spec}: {MAX_PEERS} peers, ignoring {addr[0]}")
                continue
            self.peers[addr] = now_s
            out.append((data, addr))

    def send(self, data: bytes) -> None:
        for addr in self.peers:
            try:
                self.sock.sendto(data, addr)
            except (BlockingIOError, ConnectionRefusedError):
                pass
            except OSError:  # e.g. a peer address the host cannot route to
                pass

    def service(self, now_s: float) -> None:
        while self.peers:
            addr, heard_s = next(iter(self.peers.items()))
            if now_s - heard_s < PEER_IDLE_S:
                break
            del self.peers[addr]
            self.forgotten.append(addr)

    def close(self) -> None:
        self.sock.close()


class UdpOutLink(_LinkBase):
    def __init__(self, spec: LinkSpec) -> None:
        super().__init__(spec)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.connect((spec.host, spec.port))
        except OSError as e:
            self.sock.close()
            raise LinkError(f"{spec}: {e.strerror or e}") from None
        self.sock.setblocking(False)

    def fileobjs(self) -> list[object]:
        return [self.sock]

    def receive(self, fileobj: object, now_s: float) -> list[tuple[bytes, object]]:
        out: list[tuple[bytes, object]] = []
        while True:
            try:
                out.append((self.sock.recv(UDP_MAX), "peer"))
                self._network_back()
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:  # nobody listening yet: normal for udpout
                continue
            except OSError as e:  # ICMP unreachable: the GCS's network went away
                self._network_lost(e)
                return out

    def send(self, data: bytes) -> None:
        try:
            self.sock.send(data)
            self._network_back()
        except (BlockingIOError, ConnectionRefusedError):
            pass
        except OSError as e:  # EHOSTUNREACH, ENETUNREACH...: keep trying, say so once
            self._network_lost(e)

    def _network_lost(self, e: OSError) -> None:
        if self.up:
            self.up = False
            self.notices.append(f"{self.spec}: {e.strerror or e}; still sending")

    def _network_back(self) -> None:
        if not self.up:
            self.up = True
            self.notices.append(f"{self.spec}: reachable again")

    def close(self) -> None:
        self.sock.close()


class TxBuffer:
    """Bytes a non-blocking stream has not taken yet, held whole-frame and bounded.

    A frame is either queued entire or (when `limit_bytes` would be passed) dropped
    entire and counted, so the byte stream the peer reads stays aligned on frames.
    """

    def __init__(self, limit_bytes: int = TX_BUFFER_BYTES) -> None:
        self.limit_bytes = limit_bytes
        self.pending = bytearray()
        self.dropped_frames = 0

    def __len__(self) -> int:
        return len(self.pending)

    def add(self, data: bytes) -> bool:
        if len(self.pending) + len(data) > self.limit_bytes:
            self.dropped_frames += 1
            return False
        self.pending += data
        return True

    def consumed(self, n_bytes: int) -> None:
        del self.pending[:n_bytes]


class _TcpStream:
    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.alive = True
        self.tx = TxBuffer()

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
        """Queue `data` whole (or drop it whole if the client has stalled), then flush."""
        if self.tx.add(data):
            self.flush()

    def flush(self) -> None:
        while self.tx.pending:
            try:
                n = self.sock.send(self.tx.pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.alive = False
                return
            self.tx.consumed(n)


class TcpServerLink(_LinkBase):
    def __init__(self, spec: LinkSpec) -> None:
        super().__init__(spec)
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

    def fileobjs(self) -> list[object]:
        return [self.server, *self.clients]

    def writing(self) -> list[object]:
        return [s.sock for s in self.clients.values() if s.tx.pending]

    def receive(self, fileobj: object, now_s: float) -> list[tuple[bytes, object]]:
        if fileobj is self.server:
            try:
                sock, addr = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return []
            except OSError:  # e.g. out of file descriptors: the client is refused
                return []
            if len(self.clients) >= MAX_PEERS:
                sock.close()
                self.notices.append(f"{self.spec}: {MAX_PEERS} clients, refused {addr[0]}")
                return []
            self.clients[sock] = _TcpStream(sock)
            return []
        stream = self.clients.get(fileobj)  # type: ignore[call-overload]
        if stream is None:
            return []
        data = stream.read()
        if not stream.alive:
            self._drop(stream)
        return [(data, stream.sock)] if data else []

    def writable(self, fileobj: object, now_s: float) -> None:
        stream = self.clients.get(fileobj)  # type: ignore[call-overload]
        if stream is not None:
            stream.flush()
            if not stream.alive:
                self._drop(stream)

    def send(self, data: bytes) -> None:
        for stream in list(self.clients.values()):
            stream.write(data)
            if not stream.alive:
                self._drop(stream)

    def _drop(self, stream: _TcpStream) -> None:
        self.clients.pop(stream.sock, None)
        stream.sock.close()
        self.forgotten.append(stream.sock)

    def close(self) -> None:
        for sock in self.clients:
            sock.close()
        self.server.close()


class TcpClientLink(_LinkBase):
    """Connects to a listening GCS; reconnects every `REOPEN_S` after it goes away.

    Connects are non-blocking: the socket is handed to the selector for writing and the
    connect is finished when it becomes writable, so a GCS that is slow to answer (or a
    host that drops the SYN) never holds up the loop.
    """

    def __init__(self, spec: LinkSpec) -> None:
        super().__init__(spec)
        self.stream: _TcpStream | None = None
        self._connecting: socket.socket | None = None
        self._retry_at_s: float | None = None  # set on the link clock once we are down
        self.connects = 0
        try:
            socket.getaddrinfo(spec.host, spec.port, socket.AF_INET, socket.SOCK_STREAM)
        except OSError as e:  # an unknown host is the user's error, said in one line
            raise LinkError(f"{spec}: {e.strerror or e}") from None
        self._start_connect()
        if self._connecting is None:
            raise LinkError(f"{spec}: cannot connect to {spec.host}:{spec.port}")
        # At start only, wait briefly so a wrong port is a clear error, not silence.
        _, ready, _ = select.select([], [self._connecting], [], CONNECT_WAIT_S)
        if ready and not self._finish_connect():
            raise LinkError(f"{spec}: nothing is listening on {spec.host}:{spec.port}")

    def _start_connect(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)
        try:
            code = sock.connect_ex((self.spec.host, self.spec.port))
        except OSError as e:  # the name stopped resolving (DNS down): retry later
            code = e.errno or errno.EHOSTUNREACH
        if code not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK):
            sock.close()
            self._connecting = None
            return
        self._connecting = sock

    def _finish_connect(self) -> bool:
        sock = self._connecting
        if sock is None:
            return False
        self._connecting = None
        code = sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
        if code != 0:
            sock.close()
            return False
        self.stream = _TcpStream(sock)
        self.connects += 1
        if not self.up:
            self.up = True
            self.notices.append(f"{self.spec}: reconnected")
        return True

    def _lost(self, now_s: float, why: str) -> None:
        if self.stream is not None:
            self.stream.sock.close()
            self.forgotten.append("peer")
            self.stream = None
        if self.up:
            self.up = False
            self.notices.append(f"{self.spec}: {why}; reconnecting")
        self._retry_at_s = now_s + REOPEN_S

    def fileobjs(self) -> list[object]:
        return [self.stream.sock] if self.stream else []

    def writing(self) -> list[object]:
        if self._connecting is not None:
            return [self._connecting]
        if self.stream is not None and self.stream.tx.pending:
            return [self.stream.sock]
        return []

    def receive(self, fileobj: object, now_s: float) -> list[tuple[bytes, object]]:
        if self.stream is None or fileobj is not self.stream.sock:
            return []
        data = self.stream.read()
        if not self.stream.alive:
            self._lost(now_s, "closed by the peer")
        return [(data, "peer")] if data else []

    def writable(self, fileobj: object, now_s: float) -> None:
        if fileobj is self._connecting:
            if not self._finish_connect():
                self._lost(now_s, "connect refused")
            return
        if self.stream is not None and fileobj is self.stream.sock:
            self.stream.flush()
            if not self.stream.alive:
                self._lost(now_s, "write failed")

    def send(self, data: bytes) -> None:
        if self.stream is not None:
            self.stream.write(data)  # a failure is noticed at the next read or flush

    def service(self, now_s: float) -> None:
        if self.stream is not None and not self.stream.alive:
            self._lost(now_s, "connection lost")
        if self.stream is not None or self._connecting is not None:
            return
        if self._retry_at_s is None:
            self._retry_at_s = now_s  # the connect at start failed late: try again now
        if now_s >= self._retry_at_s:
            self._start_connect()
            if self._connecting is None:
                self._lost(now_s, "connect failed")

    def close(self) -> None:
        if self.stream:
            self.stream.sock.close()
        if self._connecting is not None:
            self._connecting.close()


class SerialLink(_LinkBase):
    """A serial device; an unplug (a read or write error) marks it down until it returns."""

    def __init__(self, spec: LinkSpec) -> None:
        import serial  # pyserial: imported here so UDP-only installs never load it

        super().__init__(spec)
        self._serial = serial
        self.tx = TxBuffer(limit_bytes=max(256, spec.baud // 10))  # about a second's worth
        self._retry_at_s: float | None = None
        self.port = self._open()
        if self.port is None:
            raise LinkError(f"{spec}: {self._open_error}")

    def _open(self) -> object | None:
        try:
            return self._serial.Serial(self.spec.device, self.spec.baud, timeout=0,
                                       write_timeout=0)
        except (self._serial.SerialException, OSError, ValueError) as e:
            self._open_error = str(e)
            return None

    @property
    def bytes_per_s(self) -> float:
        return self.spec.baud / 10.0  # 8N1: ten bits on the wire per byte

    def fileobjs(self) -> list[object]:
        return [self.port] if self.port is not None else []

    def writing(self) -> list[object]:
        return [self.port] if self.port is not None and self.tx.pending else []

    def receive(self, fileobj: object, now_s: float) -> list[tuple[bytes, object]]:
        if self.port is None:
            return []
        try:
            data = self.port.read(self.port.in_waiting or 1)  # type: ignore[attr-defined]
        except (self._serial.SerialException, OSError) as e:
            self._down(now_s, e)
            return []
        return [(data, "peer")] if data else []

    def writable(self, fileobj: object, now_s: float) -> None:
        self._flush(now_s)

    def send(self, data: bytes) -> None:
        if self.port is not None and self.tx.add(data):
            self._flush(None)

    def _flush(self, now_s: float | None) -> None:
        while self.port is not None and self.tx.pending:
            try:
                n = self.port.write(bytes(self.tx.pending))  # type: ignore[attr-defined]
            except self._serial.SerialTimeoutException:
                return
            except (self._serial.SerialException, OSError) as e:
                self._down(now_s, e)
                return
            if not n:
                return
            self.tx.consumed(n)

    def _down(self, now_s: float | None, error: Exception) -> None:
        port, self.port = self.port, None
        try:
            port.close()  # type: ignore[union-attr]
        except Exception:  # closing a vanished device may fail too; it is gone either way
            pass
        self.tx.consumed(len(self.tx.pending))
        self.forgotten.append("peer")
        self.up = False
        self.notices.append(f"{self.spec}: {error}; reopening")
        self._retry_at_s = None if now_s is None else now_s + REOPEN_S

    def service(self, now_s: float) -> None:
        if self.port is not None:
            return
        if self._retry_at_s is None:
            self._retry_at_s = now_s + REOPEN_S
        if now_s < self._retry_at_s:
            return
        self.port = self._open()
        if self.port is None:
            self._retry_at_s = now_s + REOPEN_S
            return
        self.up = True
        self.notices.append(f"{self.spec}: reopened")

    def close(self) -> None:
        if self.port is not None:
            self.port.close()  # type: ignore[attr-defined]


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
