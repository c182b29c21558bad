"""Property-based fuzzing of the router's per-peer frame parsing (hypothesis).

Whatever bytes a peer sends, in whatever chunks, nothing escapes the router; what it
delivers is only ever a frame some peer really sent; a frame garbled after its header
is dropped and counted, and costs no other frame. `CORRAL_FUZZ_EXAMPLES=N` runs N
examples per property (random, not the fixed CI slice).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import free_loopback_port, open_link
from autopilot_bridge.router import Router
from companion.clock import SimClock

LONG_RUN = int(os.environ.get("CORRAL_FUZZ_EXAMPLES", "0"))
FUZZ = settings(max_examples=LONG_RUN or 250, derandomize=not LONG_RUN, deadline=None,
                database=None, suppress_health_check=[HealthCheck.too_slow])
MAGIC_V1, MAGIC_V2 = 0xFE, 0xFD
HEADER_V1, HEADER_V2 = 6, 10


@pytest.fixture(scope="module")
def router() -> Iterator[Router]:
    # A real udpout link that is never polled: frames are fed to the router as it feeds them.
    r = Router([open_link(f"udpout:127.0.0.1:{free_loopback_port()}")], SimClock())
    yield r
    r.close()


class Sink:
    def __init__(self, router: Router) -> None:
        self.frames: list[bytes] = []
        self.router = router
        # Each example starts from fresh parsers: a frame left half-read by the previous
        # example would otherwise be finished by this one's bytes.
        router._links[0].parsers.clear()
        router._handlers[:] = [lambda msg, link: self.frames.append(bytes(msg.get_msgbuf()))]

    @property
    def stats(self):  # type: ignore[no-untyped-def]
        return self.router.totals()


floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
int32 = st.integers(-2**31, 2**31 - 1)
text = st.binary(max_size=50)
messages = st.one_of(
    st.builds(M.MAVLink_heartbeat_message, st.integers(0, 255), st.integers(0, 255),
              st.integers(0, 255), st.integers(0, 2**32 - 1), st.integers(0, 255),
              st.integers(0, 255)),
    st.builds(M.MAVLink_command_long_message, st.integers(0, 255), st.integers(0, 255),
              st.integers(0, 65535), st.integers(0, 255), floats, floats, floats, floats,
              floats, floats, floats),
    st.builds(M.MAVLink_param_set_message, st.integers(0, 255), st.integers(0, 255),
              st.binary(max_size=16), floats, st.integers(0, 255)),
    st.builds(M.MAVLink_statustext_message, st.integers(0, 255), text, st.integers(0, 65535),
              st.integers(0, 255)),
    st.builds(M.MAVLink_mission_item_int_message, st.integers(0, 255), st.integers(0, 255),
              st.integers(0, 65535), st.integers(0, 255), st.integers(0, 65535),
              st.integers(0, 255), st.integers(0, 255), floats, floats, floats, floats, int32,
              int32, floats, st.integers(0, 255)),
)


@st.composite
def frames(draw) -> tuple[bytes, int]:  # type: ignore[no-untyped-def]
    """One packed frame, MAVLink 1 or 2, from a random system; with its header length."""
    msg = draw(messages)
    v1 = draw(st.booleans())
    mav = M.MAVLink(None, srcSystem=draw(st.integers(0, 255)),
                    srcComponent=draw(st.integers(0, 255)))
    mav.seq = draw(st.integers(0, 255))
    frame = bytes(msg.pack(mav, force_mavlink1=v1))
    return frame, HEADER_V1 if v1 else HEADER_V2


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts} | {0, len(data)})
    return [data[a:b] for a, b in itertools.pairwise(points)]


@FUZZ
@given(data=st.binary(max_size=600), cuts=st.lists(st.integers(0, 10_000), max_size=8),
       peer=st.integers(0, 3))
@example(data=bytes([MAGIC_V2, 0xFF, 0x01, 0, 0, 1, 1]) + bytes(300), cuts=[], peer=0)
@example(data=bytes([MAGIC_V2, 9, 0, 0, 0, 1, 1, 0xFF, 0xFF, 0xFF]) + bytes(11), cuts=[3],
         peer=0)  # unknown message id 0xFFFFFF
@example(data=bytes([MAGIC_V1, 0]) * 200, cuts=[1, 2, 3], peer=1)
@example(data=bytes([MAGIC_V2, 1, 0x01, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0]) + bytes(13), cuts=[],
         peer=2)  # the signed flag set with a truncated signature
def test_arbitrary_bytes_never_escape_the_router(router: Router, data: bytes, cuts: list[int],
                                                 peer: int) -> None:
    sink = Sink(router)
    before = router.totals()
    for chunk in chunked(data, cuts):
        router.feed(0, ("fuzz", peer), chunk)
    after = router.totals()
    assert after.received - before.received == len(sink.frames)
    if MAGIC_V1 not in data and MAGIC_V2 not in data:
        assert not sink.frames  # nothing can be a frame without its start byte
    for frame in sink.frames:  # anything delivered is a whole, checksummed frame
        assert frame[0] in (MAGIC_V1, MAGIC_V2)


@FUZZ
@given(stream=st.lists(frames(), min_size=1, max_size=8), cuts=st.lists(st.integers(0, 4000),
                                                                          max_size=6),
       garble=st.lists(st.tuples(st.integers(0, 7), st.integers(0, 300), st.integers(1, 255)),
                       max_size=3))
def test_a_frame_garbled_after_its_header_is_dropped_and_costs_no_other(
        router: Router, stream: list[tuple[bytes, int]], cuts: list[int],
        garble: list[tuple[int, int, int]]) -> None:
    sink = Sink(router)
    frames_out = [bytearray(f) for f, _ in stream]
    hit: set[int] = set()
    for which, offset, xor in garble:
        k = which % len(frames_out)
        header = stream[k][1]
        pos = header + offset % (len(frames_out[k]) - header)  # payload or checksum
        frames_out[k][pos] ^= xor
        hit.add(k)
    hit = {k for k in hit if bytes(frames_out[k]) != stream[k][0]}  # two xors may cancel
    before = router.totals()
    for chunk in chunked(b"".join(frames_out), cuts):
        router.feed(0, "garbled", chunk)
    dropped = router.totals().dropped - before.dropped
    intact = [f for k, (f, _) in enumerate(stream) if k not in hit]
    assert sink.frames == intact  # checksums catch every garbled byte (a burst <= 16 bits)
    assert dropped >= len(hit)


@FUZZ
@given(stream=st.lists(frames(), min_size=2, max_size=6), k=st.integers(0, 5),
       keep=st.integers(0, 300), junk=st.binary(max_size=40))
def test_truncated_frames_and_junk_lose_data_but_never_invent_it(
        router: Router, stream: list[tuple[bytes, int]], k: int, keep: int,
        junk: bytes) -> None:
    sink = Sink(router)
    k %= len(stream)
    originals = [f for f, _ in stream]
    cut = originals[k][:keep % len(originals[k])]
    wire = b"".join(originals[:k]) + cut + junk + b"".join(originals[k + 1:])
    router.feed(0, ("truncated", k), wire)
    legit = set(originals)
    for frame in sink.frames:
        assert frame in legit or frame in wire  # a frame inside the junk is a real frame too
    assert sink.frames[:k] == originals[:k]  # what came before the damage is all there


@FUZZ
@given(frame=frames(), signed=st.booleans(),
       garble=st.lists(st.tuples(st.integers(0, 300), st.integers(1, 255)), max_size=2))
@example(frame=(bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(
    M.MAVLink(None, 255, 190))), HEADER_V2), signed=False, garble=[(2, 0x02)])  # unknown flag
def test_a_datagram_of_one_frame_is_read_as_pymavlinks_parser_reads_it(
        router: Router, frame: tuple[bytes, int], signed: bool,
        garble: list[tuple[int, int]]) -> None:
    """The router decodes a datagram that is exactly one MAVLink 2 frame without the byte
    stream parser: garbled anywhere or not, signed or not, it gives what that parser gives."""
    data, header = frame
    if signed and header == HEADER_V2:
        mav = M.MAVLink(None, srcSystem=data[5], srcComponent=data[6])
        mav.signing.secret_key, mav.signing.sign_outgoing = bytes(range(32)), True
        mav.signing.timestamp = 1
        (msg,) = M.MAVLink(None).parse_buffer(data) or [None]
        data = bytes(msg.pack(mav))
    wire = bytearray(data)
    for offset, xor in garble:
        wire[offset % len(wire)] ^= xor
    reference = M.MAVLink(None)
    reference.robust_parsing = True
    read = reference.parse_buffer(bytes(wire)) or []
    want = [(m.get_type(), bytes(m.get_msgbuf())) for m in read if m.get_type() != "BAD_DATA"]
    sink = Sink(router)
    got: list[tuple[str, bytes]] = []
    router._handlers[:] = [lambda m, link: got.append((m.get_type(), bytes(m.get_msgbuf())))]
    before = sink.stats
    router.feed(0, "one frame", bytes(wire))
    assert got == want
    assert sink.stats.received - before.received == len(want)
    assert sink.stats.dropped - before.dropped == len(read) - len(want)
