"""Long STATUSTEXTs go out as MAVLink 2 chunks instead of being cut at 50 bytes."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from autopilot_bridge.vehicle import STATUSTEXT_MAX, statustext_chunks


def test_a_short_text_is_one_message() -> None:
    assert statustext_chunks("Dock: contact with 2 after 6.3 s") == [
        b"Dock: contact with 2 after 6.3 s"]


def test_a_text_filling_its_last_chunk_gets_an_empty_one_for_the_nul() -> None:
    chunks = statustext_chunks("x" * 100)
    assert chunks == [b"x" * 50, b"x" * 50, b""]


@given(st.text(min_size=0, max_size=400))
def test_chunks_rejoin_to_the_text_and_only_the_last_ends_short(text: str) -> None:
    """A chunk shorter than the field is the last one to a receiver (its NUL): every
    other chunk is full, even when that splits a character."""
    chunks = statustext_chunks(text)
    assert all(len(c) == STATUSTEXT_MAX for c in chunks[:-1])
    assert len(chunks[-1]) < STATUSTEXT_MAX or len(chunks) == 1
    assert b"".join(chunks).decode() == text


def test_a_character_across_the_fiftieth_byte_is_split_not_moved() -> None:
    """Moved whole into the next chunk, it left a 49-byte chunk: the end of the text to
    MAVSDK and to the station, with the rest of it a text of its own."""
    chunks = statustext_chunks("x" * 49 + "° past the bow")
    assert chunks == [b"x" * 49 + b"\xc2", b"\xb0 past the bow"]


def test_the_chunks_pack_and_parse_as_statustext_with_one_id() -> None:
    """Through the wire format, as a GCS reassembles them (id, chunk_seq, NUL end)."""
    text = "Fence refused: fence item 0: polygon of 3 vertices encloses no water"
    chunks = statustext_chunks(text)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink.MAVLink(None)
    got = [parser.parse_char(mavlink.MAVLink_statustext_message(4, c, 7, i).pack(mav))
           for i, c in enumerate(chunks)]
    assert [m.chunk_seq for m in got] == list(range(len(chunks))) and {m.id for m in got} == {7}
    assert "".join(m.text for m in got) == text
