"""Parameter and mission files on a bad day: unwritable, cut short, damaged, edited by hand.

Each test writes the bad file itself (the bytes a crash, a full disk or an editor
would leave) and checks what a GCS and the operator would see: the value in
effect, the echo, the ACK, the STATUSTEXT, and the files left on disk.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import pytest

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.mission_service import MissionService
from autopilot_bridge.param_service import ParamService
from mission.items import MissionType
from mission.store import MissionStore, MissionStoreError
from params import ParamDef, ParamError, ParamStore, ParamType, StateWriteError
from params.registry import param_file_bytes
from tests.sitl.missions import lawnmower

GCS = (255, 190)
DEFS = [
    ParamDef("WP_RADIUS", ParamType.REAL32, 2.0, 0.5, 50.0, "m", "A radius."),
    ParamDef("SYSID_THISMAV", ParamType.INT32, 1, 1, 255, "", "System id."),
    ParamDef("WP_SPEED", ParamType.REAL32, 1.0, 0.1, 5.0, "m/s", "A speed."),
]


def wire(msg: object) -> object:
    """Through the wire format, as a GCS's frame would arrive."""
    gcs = M.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    return M.MAVLink(None).parse_char(msg.pack(gcs))  # type: ignore[attr-defined]


def break_dir(folder: Path) -> Path:
    """Make `folder` unwritable the way a root process feels it: a file in its place.

    (The tests run as root, for whom permission bits do not stop a write.) Returns
    where the folder's files now are, untouched.
    """
    aside = folder.with_name(folder.name + "-aside")
    folder.rename(aside)
    folder.write_text("not a folder\n")
    return aside


def texts_of(levels_texts: list) -> str:  # type: ignore[type-arg]
    return "\n".join(n.text for n in levels_texts)


# --------------------------------------------------------------- unwritable
def test_param_set_on_an_unwritable_disk_echoes_the_old_value_and_says_why(
        tmp_path: Path) -> None:
    boat = tmp_path / "boat-1"
    store = ParamStore(DEFS, boat / "params.parm")
    store.set("WP_RADIUS", 3.0)
    aside = break_dir(boat)
    sent: list = []
    texts: list[tuple[int, str]] = []
    service = ParamService(store, 1, 1, False, sent.append, lambda s, t: texts.append((s, t)))
    service.handle(wire(M.MAVLink_param_set_message(
        1, 1, b"WP_RADIUS", 7.5, M.MAV_PARAM_TYPE_REAL32)), 0.0)
    assert [m.get_type() for m in sent] == ["PARAM_VALUE"]
    assert sent[0].param_value == pytest.approx(3.0)  # the old value, not 7.5
    assert store.get("WP_RADIUS") == 3.0
    assert texts and texts[-1][0] == M.MAV_SEVERITY_ERROR
    assert texts[-1][1].startswith("WP_RADIUS unchanged: ")  # then the OS's reason
    assert len(texts[-1][1]) <= 50
    # What was on disk is what a restart would load: the old value, complete.
    assert ParamStore(DEFS, aside / "params.parm").get("WP_RADIUS") == 3.0


def test_param_store_set_changes_memory_only_after_the_write(tmp_path: Path) -> None:
    boat = tmp_path / "boat"
    store = ParamStore(DEFS, boat / "params.parm")
    heard: list = []
    store.on_change(lambda n, v: heard.append((n, v)))
    break_dir(boat)
    with pytest.raises(StateWriteError, match="cannot write"):
        store.set("WP_SPEED", 2.0)
    assert store.get("WP_SPEED") == 1.0 and heard == []


def test_mission_upload_on_an_unwritable_disk_is_an_error_and_keeps_the_old_mission(
        tmp_path: Path) -> None:
    boat = tmp_path / "boat-1"
    store = MissionStore(boat / "missions.json")
    old = lawnmower(3)
    store.replace(MissionType.MISSION, old)
    aside = break_dir(boat)
    sent: list = []
    texts: list[str] = []
    replaced: list = []
    service = MissionService(store, 1, 1, sent.append, lambda s, t: texts.append(t),
                             replaced.append, lambda seq: True, lambda: None)
    new = lawnmower(5, east0_m=20.0)
    service.handle(wire(M.MAVLink_mission_count_message(1, 1, len(new), 0)), 0.0)
    for it in new:
        service.handle(wire(M.MAVLink_mission_item_int_message(
            1, 1, it.seq, it.frame, it.command, it.current, it.autocontinue, it.param1,
            it.param2, it.param3, it.param4, it.x, it.y, it.z, 0)), 0.0)
    acks = [m for m in sent if m.get_type() == "MISSION_ACK"]
    assert [a.type for a in acks] == [M.MAV_MISSION_ERROR]
    assert replaced == []  # so the executor keeps the old mission
    assert [i.comparable() for i in store.get(MissionType.MISSION)] == \
        [i.comparable() for i in old]
    assert any(t.startswith("Mission not saved: ") for t in texts)
    assert len(MissionStore(aside / "missions.json").get(MissionType.MISSION)) == 3


def test_clear_all_on_an_unwritable_disk_is_an_error_and_keeps_the_mission(
        tmp_path: Path) -> None:
    boat = tmp_path / "b"
    store = MissionStore(boat / "missions.json")
    store.replace(MissionType.MISSION, lawnmower(3))
    break_dir(boat)
    sent: list = []
    replaced: list = []
    service = MissionService(store, 1, 1, sent.append, lambda s, t: None, replaced.append,
                             lambda seq: True, lambda: None)
    service.handle(wire(M.MAVLink_mission_clear_all_message(1, 1, 0)), 0.0)
    assert [m.type for m in sent if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_ERROR]
    assert len(store.get(MissionType.MISSION)) == 3 and replaced == []


def test_starting_on_an_unwritable_state_dir_flies_on_defaults_and_says_so(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    (tmp_path / "state").write_text("a file where the state folder should be\n")
    with caplog.at_level(logging.ERROR, logger="corral.state"):
        params = ParamStore(DEFS, tmp_path / "state" / "boat-1" / "params.parm")
        missions = MissionStore(tmp_path / "state" / "boat-1" / "missions.json")
    assert params.get("WP_RADIUS") == 2.0  # not fatal: the boat still runs
    assert any("not writable" in n.text for n in params.notices)
    assert any("not writable" in n.text for n in missions.notices)
    assert "not writable" in caplog.text  # the log line
    texts: list[tuple[int, str]] = []
    service = ParamService(params, 1, 1, False, lambda m: None,
                           lambda s, t: texts.append((s, t)))
    assert (M.MAV_SEVERITY_ERROR, "params.parm: state dir not writable") in texts  # at boot
    texts.clear()
    service.handle(wire(M.MAVLink_param_request_list_message(1, 1)), 0.0)
    assert any("not writable" in t for _, t in texts)  # and again to a GCS connecting later
    mtexts: list[str] = []
    msvc = MissionService(missions, 1, 1, lambda m: None, lambda s, t: mtexts.append(t),
                          lambda t: None, lambda seq: True, lambda: None)
    msvc.handle(wire(M.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    assert mtexts.count("missions.json: state dir not writable") == 2


# ------------------------------------------------------- backup, quarantine
def test_each_write_keeps_the_previous_file_as_the_backup(tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    store = ParamStore(DEFS, path)
    store.set("WP_RADIUS", 3.0)
    store.set("WP_RADIUS", 4.0)
    assert ParamStore(DEFS, path).get("WP_RADIUS") == 4.0
    path.rename(tmp_path / "elsewhere")
    path.with_name("params.parm.bak").rename(path)
    assert ParamStore(DEFS, path).get("WP_RADIUS") == 3.0


def test_a_damaged_file_falls_back_to_the_backup_and_is_kept_aside(tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    store = ParamStore(DEFS, path)
    store.set("WP_RADIUS", 3.0)
    store.set("WP_RADIUS", 4.0)  # params.parm says 4, the backup 3
    damaged = path.read_bytes().replace(b"WP_RADIUS 4.0", b"WP_RADIUS 4.\xe90")
    path.write_bytes(damaged)
    again = ParamStore(DEFS, path)
    assert again.get("WP_RADIUS") == 3.0
    text = texts_of(again.notices)
    assert f"{path}:" in text and "byte 0xe9" in text and "kept aside as params.parm.bad-1" in text
    assert path.with_name("params.parm.bad-1").read_bytes() == damaged
    assert path.exists()  # restored from the backup, so the next start is clean
    assert ParamStore(DEFS, path).notices == []
    # A second bad file never overwrites the first one kept aside.
    path.write_bytes(b"WP_RADIUS 3.0\nWP_RADIUS banana\n")
    assert ParamStore(DEFS, path).get("WP_RADIUS") == 3.0
    assert path.with_name("params.parm.bad-1").read_bytes() == damaged
    assert b"banana" in path.with_name("params.parm.bad-2").read_bytes()


def test_when_both_copies_are_bad_the_defaults_are_used_and_both_kept(tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    path.write_bytes(b"")
    path.with_name("params.parm.bak").write_bytes(b"WP_RADIUS 999\n")
    store = ParamStore(DEFS, path)
    assert store.get("WP_RADIUS") == 2.0
    text = texts_of(store.notices)
    assert "empty parameter file" in text and "999 outside" in text and "using defaults" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == \
        ["params.parm.bad-1", "params.parm.bak.bad-1"]


def test_an_empty_parameter_file_is_refused_loudly(tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    path.write_bytes(b"")
    store = ParamStore(DEFS, path)
    assert any(n.level == logging.ERROR and f"{path}:1: empty parameter file" in n.text
               for n in store.notices)
    assert (tmp_path / "params.parm.bad-1").exists()


def test_a_file_cut_at_any_line_end_is_detected(tmp_path: Path) -> None:
    full = param_file_bytes({"WP_RADIUS": 3.0, "SYSID_THISMAV": 7, "WP_SPEED": 2.0},
                            sorted(DEFS, key=lambda d: d.name))
    lines = full.splitlines(keepends=True)
    for n in range(len(lines)):  # every proper prefix that ends at a line end
        folder = tmp_path / f"cut-{n}"
        folder.mkdir()
        (folder / "params.parm").write_bytes(b"".join(lines[:n]))
        store = ParamStore(DEFS, folder / "params.parm")
        assert (store.get("WP_RADIUS"), store.get("SYSID_THISMAV")) == (2.0, 1), n
        assert any(n.level == logging.ERROR for n in store.notices), n
    folder = tmp_path / "whole"
    folder.mkdir()
    (folder / "params.parm").write_bytes(full)
    store = ParamStore(DEFS, folder / "params.parm")
    assert (store.get("WP_RADIUS"), store.get("SYSID_THISMAV"), store.notices) == (3.0, 7, [])


def test_a_latin1_byte_names_the_line_without_a_traceback(tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    path.write_bytes(b"WP_RADIUS 3.0\n# caf\xe9\nWP_SPEED 2.0\n")
    store = ParamStore(DEFS, path)
    assert any(f"{path}:2: byte 0xe9 at column 6 is not UTF-8" in n.text
               for n in store.notices)


def test_an_unknown_name_is_reported_and_kept_when_the_file_is_written_back(
        tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    path.write_bytes(param_file_bytes({"WP_RADIUS": 3.0, "SYSID_THISMAV": 4, "WP_SPEED": 2.0},
                                      sorted(DEFS, key=lambda d: d.name),
                                      {"OLD_GAIN": 0.25}))
    store = ParamStore(DEFS, path)
    assert store.get("WP_RADIUS") == 3.0 and "OLD_GAIN" not in store
    line = path.read_text().splitlines().index("OLD_GAIN 0.25") + 1
    assert any(f"{path}:{line}: unknown parameter OLD_GAIN" in n.text for n in store.notices)
    store.set("WP_SPEED", 2.5)
    assert "OLD_GAIN 0.25" in path.read_text()
    assert ParamStore(DEFS, path).unknown == {"OLD_GAIN": 0.25}


def test_an_older_file_without_format_line_loads_and_is_rewritten(tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    old = b"# Corral parameters: NAME VALUE\nSYSID_THISMAV 3\nWP_RADIUS 3.5\nWP_SPEED 1.0\n"
    path.write_bytes(old)
    store = ParamStore(DEFS, path)
    assert (store.get("SYSID_THISMAV"), store.get("WP_RADIUS")) == (3, 3.5)
    assert path.with_name("params.parm.bak").read_bytes() == old
    assert path.read_text().splitlines()[-1] == "END 3"
    assert ParamStore(DEFS, path).notices == []


def test_temp_files_left_by_a_crash_are_removed_at_start(tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    ParamStore(DEFS, path).set("WP_RADIUS", 3.0)  # the first write: no backup yet
    (tmp_path / ".params.parm.x1y2.tmp").write_bytes(b"WP_RADIUS 4")
    (tmp_path / ".missions.json.abc.tmp").write_bytes(b"{")
    (tmp_path / "notes.tmp").write_text("the operator's own file\n")
    store = ParamStore(DEFS, path)
    MissionStore(tmp_path / "missions.json")
    assert store.get("WP_RADIUS") == 3.0
    assert sorted(p.name for p in tmp_path.iterdir()) == \
        ["notes.tmp", "params.parm"]
    assert any("removed 1 temporary" in n.text for n in store.notices)


# -------------------------------------------------------------- SYSID
def test_a_session_default_never_beats_a_value_the_gcs_stored(tmp_path: Path) -> None:
    path = tmp_path / "params.parm"
    fresh = ParamStore(DEFS, path)
    assert fresh.set_default("SYSID_THISMAV", 2) == 2 and fresh.get("SYSID_THISMAV") == 2
    assert not path.exists()  # nothing written for a default
    fresh.set("SYSID_THISMAV", 9)  # the GCS renumbers the boat
    restarted = ParamStore(DEFS, path)
    assert restarted.set_default("SYSID_THISMAV", 2) == 9
    with pytest.raises(ParamError):
        restarted.set_default("SYSID_THISMAV", 0)


# -------------------------------------------------------------- missions
def mission_doc(tmp_path: Path) -> tuple[Path, dict]:  # type: ignore[type-arg]
    path = tmp_path / "missions.json"
    MissionStore(path).replace(MissionType.MISSION, lawnmower(4))
    return path, json.loads(path.read_text())


def test_a_mission_round_trips_and_the_previous_one_is_the_backup(tmp_path: Path) -> None:
    path, _ = mission_doc(tmp_path)
    store = MissionStore(path)
    store.replace(MissionType.MISSION, lawnmower(6))
    assert len(MissionStore(path).get(MissionType.MISSION)) == 6
    assert len(json.loads(path.with_name("missions.json.bak").read_text())["mission"]) == 4


BAD_MISSIONS: dict[str, object] = {
    "empty list": [],
    "null": None,
    "mistyped key": {"misions": []},
    "x is a string": "x=abc",
    "x is NaN": "x=nan",
    "latitude 91 deg": "x=910000000",
    "x beyond int32": "x=99999999999",
    "loiter time NaN": "loiter_nan",
    "jump to NaN": "jump_nan",
    "param beyond float32": "param1=1e39",
    "seq out of order": "seq=7",
    "missing field": "no_z",
    "true for an integer": "current=true",
}


@pytest.mark.parametrize("case", sorted(BAD_MISSIONS))
def test_a_bad_mission_file_falls_back_to_the_backup_and_is_kept_aside(
        tmp_path: Path, case: str) -> None:
    path, doc = mission_doc(tmp_path)
    MissionStore(path).replace(MissionType.MISSION, lawnmower(5))  # backup: 4 items
    doc = json.loads(path.read_text())
    bad = BAD_MISSIONS[case]
    item = doc["mission"][1]
    if not isinstance(bad, str):
        doc = bad
    elif bad.startswith("x="):
        item["x"] = "abc" if bad == "x=abc" else (math.nan if bad == "x=nan" else int(bad[2:]))
    elif bad == "loiter_nan":
        item.update(command=M.MAV_CMD_NAV_LOITER_TIME, param1=math.nan)
    elif bad == "jump_nan":
        item.update(command=M.MAV_CMD_DO_JUMP, frame=2, param1=math.nan, x=0, y=0)
    elif bad == "param1=1e39":
        item["param1"] = 1e39
    elif bad == "seq=7":
        item["seq"] = 7
    elif bad == "no_z":
        del item["z"]
    elif bad == "current=true":
        item["current"] = True
    written = json.dumps(doc).encode()
    path.write_bytes(written)
    store = MissionStore(path)
    assert len(store.get(MissionType.MISSION)) == 4, store.notices
    assert any(n.level == logging.ERROR and str(path) in n.text for n in store.notices)
    assert path.with_name("missions.json.bad-1").read_bytes() == written


def test_a_binary_mission_file_is_refused_naming_the_line(tmp_path: Path) -> None:
    path = tmp_path / "missions.json"
    path.write_bytes(b'{\n "mission": [\x89PNG\r\n\x1a\n\x00\x00')
    store = MissionStore(path)
    assert store.get(MissionType.MISSION) == []
    assert any(f"{path}:2: byte 0x89 is not UTF-8" in n.text for n in store.notices)
    assert (tmp_path / "missions.json.bad-1").exists()


def test_replace_refuses_a_list_that_would_not_load_back() -> None:
    store = MissionStore()
    plan = lawnmower(3)
    with pytest.raises(MissionStoreError, match="seq is 2, expected 1"):
        store.replace(MissionType.MISSION, [plan[0], plan[2]])
    assert store.get(MissionType.MISSION) == []
