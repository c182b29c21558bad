"""A boat's long STATUSTEXT, sent in MAVLink 2 chunks, read back as the one text it was,
or, when a chunk never comes, as far as it got and marked so."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.vehicle import statustext_chunks
from mission.station.statustext import (
    CHUNK_TIMEOUT_S,
    MAX_PENDING,
    MISSING,
    StatusTextJoiner,
)

WARN = M.MAV_SEVERITY_WARNING
REASON = ("Chain: NAV_SEPARATE from 2 stalled 4.0 m short of its point with the boom "
          "out; holding station clear of the partner")


def feed(j: StatusTextJoiner, sid: int, text_id: int, chunks: list[bytes], now_s: float,
         comp: int = 1, seqs: list[int] | None = None) -> list:
    out: list = []
    for seq, c in zip(seqs if seqs is not None else range(len(chunks)), chunks, strict=True):
        out += j.add(sid, comp, WARN, text_id, seq, c, now_s)
    return out


def test_a_120_character_reason_in_three_chunks_is_one_text() -> None:
    text = (REASON + " (until the operator says)")[:120]
    chunks = statustext_chunks(text)
    assert len(text) == 120 and len(chunks) == 3
    j = StatusTextJoiner()
    assert feed(j, 3, 7, chunks[:2], 10.0) == []  # not whole yet: nothing half-said
    (got,) = feed(j, 3, 7, chunks[2:], 10.01, seqs=[2])
    assert got.text == text and got.complete and got.severity == WARN
    assert (got.system_id, got.component_id, got.t_s) == (3, 1, 10.01)


def test_a_text_of_exactly_fifty_bytes_is_sent_alone_and_read_at_once() -> None:
    text = "Fence: item 3 is 12.5 m outside the launch circle!"
    assert len(text.encode()) == 50 and statustext_chunks(text) == [text.encode()]
    (got,) = StatusTextJoiner().add(3, 1, WARN, 0, 0, text.encode(), 1.0)
    assert got.text == text and got.complete


def test_a_text_filling_its_last_chunk_ends_at_the_empty_chunk_after_it() -> None:
    """100 bytes: two full chunks say nothing of the end; the empty third (a NUL) does."""
    chunks = statustext_chunks("y" * 100)
    j = StatusTextJoiner()
    assert feed(j, 3, 9, chunks[:2], 1.0) == []
    (got,) = feed(j, 3, 9, chunks[2:], 1.0, seqs=[2])
    assert got.text == "y" * 100 and got.complete


def test_a_character_split_between_chunks_by_another_sender_joins_whole() -> None:
    data = ("a" * 49 + "°C over the limit").encode()  # "°" is two bytes: 49 | 50
    j = StatusTextJoiner()
    (got,) = feed(j, 4, 1, [data[:50], data[50:]], 0.0)
    assert got.text == "a" * 49 + "°C over the limit"


def test_a_missing_middle_chunk_is_marked_where_it_is_missing() -> None:
    chunks = statustext_chunks(REASON + " and more words to need four chunks of fifty")
    assert len(chunks) == 4
    j = StatusTextJoiner()
    (got,) = feed(j, 3, 5, [chunks[0], chunks[2], chunks[3]], 2.0, seqs=[0, 2, 3])
    assert not got.complete
    assert got.text == chunks[0].decode() + MISSING + (chunks[2] + chunks[3]).decode()


def test_a_lost_first_chunk_and_two_lost_in_a_row_are_one_mark_each() -> None:
    pieces = [bytes([65 + i]) * 50 for i in range(6)] + [b"end"]
    j = StatusTextJoiner()
    (got,) = feed(j, 3, 5, [pieces[i] for i in (1, 4, 6)], 0.0, seqs=[1, 4, 6])
    assert got.text == MISSING + "B" * 50 + MISSING + "E" * 50 + MISSING + "end"


def test_two_boats_interleaving_texts_with_the_same_id_each_get_theirs() -> None:
    a = statustext_chunks("boat A: " + REASON)
    b = statustext_chunks("boat B: " + REASON.upper())
    j = StatusTextJoiner()
    out = []
    for seq in range(max(len(a), len(b))):
        for sid, chunks in ((1, a), (2, b)):
            if seq < len(chunks):
                out += j.add(sid, 1, WARN, 1, seq, chunks[seq], 0.1 * seq)
    assert sorted((t.system_id, t.text, t.complete) for t in out) == [
        (1, "boat A: " + REASON, True), (2, "boat B: " + REASON.upper(), True)]


def test_a_boats_two_components_are_two_senders() -> None:
    chunks = statustext_chunks(REASON)
    j = StatusTextJoiner()
    assert j.add(3, 1, WARN, 2, 0, chunks[0], 0.0) == []
    (camera,) = j.add(3, 100, WARN, 2, 0, b"Camera: no frames", 0.0)  # same id, ends
    assert camera.text == "Camera: no frames" and camera.component_id == 100
    (got,) = feed(j, 3, 2, chunks[1:], 0.0, seqs=list(range(1, len(chunks))))
    assert got.text == REASON and got.component_id == 1 and got.complete


def test_a_new_id_from_the_same_sender_puts_out_the_broken_text_first() -> None:
    first, second = statustext_chunks(REASON), statustext_chunks("Dock: " + REASON)
    j = StatusTextJoiner()
    assert j.add(3, 1, WARN, 1, 0, first[0], 0.0) == []
    broken, *rest = feed(j, 3, 2, second, 0.1)
    assert broken.text == first[0].decode() + MISSING and not broken.complete
    assert [t.text for t in rest] == ["Dock: " + REASON]


def test_a_text_whose_next_chunk_never_comes_is_put_out_after_the_timeout() -> None:
    chunks = statustext_chunks(REASON)
    j = StatusTextJoiner()
    assert feed(j, 3, 4, chunks[:1], 5.0) == []
    assert j.expire(5.0 + CHUNK_TIMEOUT_S - 0.01) == []  # a chunk may yet come
    (got,) = j.expire(5.0 + CHUNK_TIMEOUT_S + 0.01)
    assert got.text == chunks[0].decode() + MISSING and not got.complete
    assert got.t_s == 5.0  # when it was heard, not when the station gave up on it
    assert j.expire(100.0) == []


def test_a_copy_of_a_chunk_neither_repeats_the_text_nor_keeps_it_waiting() -> None:
    chunks = statustext_chunks(REASON)
    j = StatusTextJoiner()
    assert j.add(3, 1, WARN, 4, 0, chunks[0], 0.0) == []
    assert j.add(3, 1, WARN, 4, 0, chunks[0], 1.5) == []  # a duplicated frame
    (got,) = j.expire(CHUNK_TIMEOUT_S + 0.1)  # from the first copy, not the second
    assert got.text == chunks[0].decode() + MISSING
    (whole,) = feed(StatusTextJoiner(), 3, 4, chunks, 0.0)
    j = StatusTextJoiner()
    assert [t.text for t in feed(j, 3, 4, chunks, 0.0)] == [whole.text]
    assert feed(j, 3, 4, chunks[1:2], 0.2, seqs=[1]) == []  # overtaken, came late
    assert j.expire(10.0) == []


def test_a_chunk_after_its_texts_end_is_said_too_not_taken_for_a_copy() -> None:
    """A sender that ends a chunk short before the text is done (a NUL too early): what
    comes after it is a second, broken text, never lost."""
    j = StatusTextJoiner()
    (early,) = j.add(3, 1, WARN, 4, 0, b"x" * 49, 0.0)
    assert early.text == "x" * 49
    assert j.add(3, 1, WARN, 4, 0, b"x" * 49, 0.1) == []  # but a copy is a copy
    (rest,) = j.add(3, 1, WARN, 4, 1, b"the rest", 0.1)
    assert rest.text == MISSING + "the rest" and not rest.complete


def test_id_zero_is_a_whole_text_even_beside_a_chunked_one() -> None:
    chunks = statustext_chunks(REASON)
    j = StatusTextJoiner()
    assert j.add(3, 1, WARN, 6, 0, chunks[0], 0.0) == []
    (alone,) = j.add(3, 1, M.MAV_SEVERITY_INFO, 0, 0, b"Mode LOITER", 0.0)
    assert alone.text == "Mode LOITER" and alone.severity == M.MAV_SEVERITY_INFO
    (got,) = feed(j, 3, 6, chunks[1:], 0.0, seqs=list(range(1, len(chunks))))
    assert got.text == REASON  # the text in flight was not broken by it


def test_a_nul_inside_a_full_field_ends_the_text_there() -> None:
    j = StatusTextJoiner()
    assert j.add(3, 1, WARN, 8, 0, b"z" * 50, 0.0) == []
    (got,) = j.add(3, 1, WARN, 8, 1, b"tail\x00garbage after the NUL" + b"q" * 26, 0.0)
    assert got.text == "z" * 50 + "tail" and got.complete


def test_binary_control_characters_and_a_nan_are_texts_not_crashes() -> None:
    j = StatusTextJoiner()
    (binary,) = j.add(3, 1, WARN, 0, 0, bytes(range(128, 178)), 0.0)
    assert set(binary.text) == {"\ufffd"}
    (escape,) = j.add(3, 1, WARN, 0, 0, b"\x1b[2Jboom\r\nout", 0.0)
    assert "\x1b" not in escape.text and "\n" not in escape.text and "boom" in escape.text
    (nan,) = j.add(3, 1, WARN, 0, 0, math.nan, 0.0)
    assert nan.text == "nan"
    (text,) = j.add(3, 1, WARN, 0, 0, "plain str", 0.0)
    assert text.text == "plain str"
    assert j.add(3, 1, WARN, 9, 255, b"x" * 50, 0.0)[0].text.endswith("x" * 50 + MISSING)


def test_a_boat_sending_endless_ids_cannot_grow_the_stations_memory() -> None:
    j = StatusTextJoiner()
    out = []
    for i in range(5000):  # each a first chunk that never ends, from "another component"
        out += j.add(3, i % 256, WARN, 1 + i % 65535, 0, b"x" * 50, 0.001 * i)
    assert len(j._partial) <= MAX_PENDING and len(j._done) <= MAX_PENDING
    assert len(out) + len(j._partial) == 5000  # each pushed out, not dropped
    assert all(t.text == "x" * 50 + MISSING for t in out)
    j = StatusTextJoiner()
    said = []
    for rounds in range(10):  # every seq but the last, again and again, never an end
        for seq in range(255):
            now = rounds + seq / 255
            said += [(now, t) for t in j.add(3, 1, WARN, 1, seq, b"y" * 50, now)]
    first_s, first = said[0]  # copies do not keep it waiting: out a timeout after round 1
    assert first_s < 1.0 + CHUNK_TIMEOUT_S + 0.01 and first.text == "y" * 50 * 255 + MISSING


@given(st.lists(st.tuples(st.integers(1, 3), st.integers(0, 2), st.integers(0, 3),
                          st.integers(0, 6), st.binary(max_size=60),
                          st.floats(0.0, 3.0, allow_nan=False)), max_size=60))
def test_any_chunks_in_any_order_come_out_once_the_senders_are_quiet(chunks: list) -> None:
    j = StatusTextJoiner(max_pending=4)
    now, out = 0.0, []
    for sid, comp, text_id, seq, data, dt in chunks:
        now += dt
        out += j.add(sid, comp, WARN, text_id, seq, data, now)
        assert len(j._partial) <= 4
    out += j.expire(now + CHUNK_TIMEOUT_S + 1.0)
    assert not j._partial
    assert all(isinstance(t.text, str) and "\x00" not in t.text for t in out)
