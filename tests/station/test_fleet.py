"""The fleet picture from messages as boats send them."""

from __future__ import annotations

from pymavlink.dialects.v10 import all as mavlink1_module
from pymavlink.dialects.v20 import all as mavlink_module

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.vehicle import statustext_chunks
from mission.station.fleet import LINK_LOST_S, Fleet
from mission.station.statustext import CHUNK_TIMEOUT_S as STATUSTEXT_TIMEOUT_S
from tests.unit.vehicle_harness import VehicleHarness, of_type


def boat(sid: int, component: int = 1):  # type: ignore[no-untyped-def]
    """A boat's packer: each frame with the next sequence number, as `MAVLink.send` does."""
    mav = mavlink_module.MAVLink(None, srcSystem=sid, srcComponent=component)

    def send(msg):  # type: ignore[no-untyped-def]
        frame = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        return mav.parse_char(frame)
    return mav, send


def heartbeat(mode: int = M.ROVER_MODE_HOLD, armed: bool = False):  # type: ignore[no-untyped-def]
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_SURFACE_BOAT, M.MAV_AUTOPILOT_GENERIC, base,
                                       mode, M.MAV_STATE_ACTIVE, 3)


def test_a_boat_is_found_by_its_heartbeat_not_by_other_messages_or_a_gcs() -> None:
    fleet = Fleet()
    _, send = boat(3)
    assert fleet.handle(send(M.MAVLink_global_position_int_message(0, 1, 2, 0, 0, 0, 0, 0, 0)),
                        0.0) == []
    gcs = M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    _, send_other = boat(200)
    assert fleet.handle(send_other(gcs), 0.0) == [] and 200 not in fleet.boats
    kinds = [e.kind for e in fleet.handle(send(heartbeat(M.ROVER_MODE_AUTO, True)), 0.1)]
    assert kinds == ["discovered", "mode", "armed"]
    assert fleet.boats[3].mode == "AUTO" and fleet.boats[3].armed


def test_position_heading_and_the_boats_clock_as_reported() -> None:
    fleet = Fleet()
    _, send = boat(2)
    fleet.handle(send(heartbeat()), 0.0)
    fleet.handle(send(M.MAVLink_global_position_int_message(
        12_500, 306190000, -963390000, 0, 0, 30, -40, 0, 27000)), 0.1)
    b = fleet.boats[2]
    assert (b.lat_deg, b.lon_deg) == (30.619, -96.339)
    assert b.heading_deg == 270.0 and b.ground_speed_m_s == 0.5 and b.boot_s == 12.5


def test_link_quality_is_the_share_of_frames_that_arrived() -> None:
    fleet = Fleet()
    _, send = boat(4)
    fleet.handle(send(heartbeat()), 0.0)
    for i in range(2000):  # every other frame lost on the way
        msg = send(heartbeat())
        if i % 2 == 0:
            fleet.handle(msg, 0.001 * i)
    assert abs(fleet.boats[4].link_quality - 0.5) < 0.02


def test_a_silent_boat_is_lost_and_comes_back() -> None:
    fleet = Fleet()
    _, send = boat(5)
    fleet.handle(send(heartbeat()), 0.0)
    assert fleet.update(LINK_LOST_S - 0.1) == []
    (lost,) = fleet.update(LINK_LOST_S + 0.1)
    assert lost.kind == "lost" and fleet.boats[5].lost
    kinds = [e.kind for e in fleet.handle(send(heartbeat()), LINK_LOST_S + 1.0)]
    assert kinds == ["back"] and not fleet.boats[5].lost


def test_the_boats_camera_heartbeat_is_not_the_boats_own() -> None:
    """The camera component (100) beats with MAV_AUTOPILOT_INVALID and base_mode 0; the
    demo's log once showed a docking boat "disarmed" and "armed" every second from it."""
    fleet = Fleet()
    _, send = boat(3)
    _, send_camera = boat(3, component=100)
    camera = M.MAVLink_heartbeat_message(M.MAV_TYPE_CAMERA, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                         M.MAV_STATE_ACTIVE, 3)
    assert fleet.handle(send_camera(camera), 0.0) == [] and 3 not in fleet.boats
    fleet.handle(send(heartbeat(M.ROVER_MODE_AUTO, True)), 0.1)
    kinds = []
    for i in range(200):  # the two components interleaved, each with its own sequence
        kinds += [e.kind for e in fleet.handle(send_camera(camera), 0.2 + i)]
        kinds += [e.kind for e in fleet.handle(send(heartbeat(M.ROVER_MODE_AUTO, True)),
                                               0.7 + i)]
    b = fleet.boats[3]
    assert kinds == [] and b.armed and b.mode == "AUTO" and b.components == {100}
    assert b.link_quality == 1.0  # no frame lost: per-component sequences are not gaps


def vehicle_says(severity: int, text: str) -> list:
    """The STATUSTEXT frames a real vehicle (system 3) sends for `text`, off the wire."""
    with VehicleHarness(system_id=3) as h:
        h.received()
        h.vehicle.statustext(severity, text)
        return of_type(h.received(), "STATUSTEXT")


def texts(events: list) -> list[tuple[str, int]]:
    return [(e.text, e.severity) for e in events if e.kind == "text"]


def test_a_long_text_from_the_vehicle_is_one_event_whole() -> None:
    """120 characters, the two bytes of a "°" across the first chunk's end: the vehicle
    sends three chunks of one id; the log, the table and the web page get the one text
    the boat said."""
    text = ("Dock: target lost at 3.2 m from boat 2, bearing 4° off the bow; starting "
            "again from loop B (attempt 2 of 3)")
    text = text + "." * (120 - len(text))
    frames = vehicle_says(M.MAV_SEVERITY_WARNING, text)
    assert len(text) == 120 and text.encode().index("°".encode()) == 49
    assert len(frames) == 3 and len({f.id for f in frames}) == 1
    fleet = Fleet()
    _, send = boat(3)
    fleet.handle(send(heartbeat()), 0.0)
    events = [e for f in frames for e in fleet.handle(f, 0.5)]
    assert texts(events) == [(f"boat 3: {text}", M.MAV_SEVERITY_WARNING)]
    assert fleet.boats[3].to_dict()["last_text"] == text
    assert texts(fleet.update(10.0)) == []  # nothing left over to time out


def test_fifty_characters_go_alone_and_a_hundred_end_at_an_empty_chunk() -> None:
    fifty, hundred = "F" * 50, "H" * 100
    alone, chunked = vehicle_says(4, fifty), vehicle_says(4, hundred)
    assert [(f.id, f.text) for f in alone] == [(0, fifty)]
    assert [f.text for f in chunked] == ["H" * 50, "H" * 50, ""]
    fleet = Fleet()
    _, send = boat(3)
    fleet.handle(send(heartbeat()), 0.0)
    events = [e for f in alone + chunked for e in fleet.handle(f, 1.0)]
    assert texts(events) == [(f"boat 3: {fifty}", 4), (f"boat 3: {hundred}", 4)]


def test_a_text_cut_short_by_a_lost_chunk_is_said_as_far_as_it_got() -> None:
    frames = vehicle_says(M.MAV_SEVERITY_ERROR, "Param refused: " + "W" * 80)
    fleet = Fleet()
    _, send = boat(3)
    fleet.handle(send(heartbeat()), 0.0)
    assert fleet.handle(frames[0], 1.0) == []  # the rest lost on the way
    assert texts(fleet.update(1.0 + STATUSTEXT_TIMEOUT_S / 2)) == []
    (said,) = texts(fleet.update(1.0 + STATUSTEXT_TIMEOUT_S + 0.1))
    assert said == ("boat 3: Param refused: " + "W" * 35 + "…", M.MAV_SEVERITY_ERROR)


def test_texts_decoded_by_a_mavlink_1_dialect_are_each_whole() -> None:
    """pymavlink's MAVLink 1 classes have no id or chunk_seq (and their `id` is 253, the
    message's): every text is then on its own, as before chunks were joined."""
    fleet = Fleet()
    _, send = boat(3)
    fleet.handle(send(heartbeat()), 0.0)
    mav = mavlink_module.MAVLink(None, srcSystem=3, srcComponent=1)
    parser = mavlink1_module.MAVLink(None)
    events = []
    for i, chunk in enumerate(statustext_chunks("Q" * 60)):
        frame = mavlink_module.MAVLink_statustext_message(4, chunk, 5, i).pack(mav)
        events += fleet.handle(parser.parse_char(frame), 1.0)
    assert texts(events) == [("boat 3: " + "Q" * 50, 4), ("boat 3: " + "Q" * 10, 4)]
