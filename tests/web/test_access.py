"""Who may command the fleet: the token, the Origin check, confirmation of the dangerous
commands, the rate limit, and the log of who sent what — through the real app and a real
station (on a UDP port no boat speaks to), over HTTP and the WebSocket."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

pytest.importorskip("mission.station.station",
                    reason="the station core (mission/station/station.py, branch h/station) "
                           "is not in this build")

from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from companion.clock import SimClock
from mission.station.web.access import Access, AccessError, RateLimiter
from mission.station.web.app import create_app
from mission.station.web.bridge import StationBridge
from tests.sitl.sim_process import free_udp_port

TOKEN = "access-test-token"


@pytest.fixture
def bridge() -> Iterator[StationBridge]:
    b = StationBridge.open(f"udpin:127.0.0.1:{free_udp_port()}").start()
    yield b
    b.stop()


def client_for(bridge: StationBridge, read_open: bool = True,
               limiter: RateLimiter | None = None) -> tuple[TestClient, object]:
    app = create_app(bridge, Access(TOKEN, read_open), limiter)
    return TestClient(app), app


def refusals(app) -> list[tuple[str, str]]:  # type: ignore[no-untyped-def]
    return [(r.who, r.outcome) for r in app.state.command_log.records
            if r.outcome.startswith("refused")]


def test_a_command_without_the_token_is_refused_and_logged(bridge: StationBridge) -> None:
    tc, _ = client_for(bridge)
    with tc:
        r = tc.post("/api/command", json={"command": "recall", "confirmed": True})
        assert r.status_code == 401
        assert "not authenticated" in r.json()["text"]
        r = tc.post("/api/command", json={"command": "recall", "confirmed": True},
                    headers={"Authorization": "Bearer wrong-token-xx"})
        assert r.status_code == 401
        assert tc.get("/api/log").status_code == 401
        head = {"Authorization": f"Bearer {TOKEN}"}
        r = tc.post("/api/command", json={"command": "camera", "args": {"system_id": 1}},
                    headers=head)
        assert r.status_code == 400 and "WebSocket" in r.json()["text"]
        r = tc.post("/api/command", json={"command": "plan", "args": "circle"}, headers=head)
        assert r.status_code == 400 and "a JSON object is needed" in r.json()["text"]
        log = tc.get("/api/log", headers={"Authorization": f"Bearer {TOKEN}"}).json()
    assert [e["outcome"].split(":")[0] for e in log] == ["refused"] * 4
    assert all(e["who"].startswith("unauthenticated@") and e["command"] == "recall"
               for e in log[:2])
    assert log[3]["who"].startswith("operator@") and log[3]["command"] == "plan"
    assert not bridge.station.commands  # nothing went out to a boat


def test_a_websocket_command_before_auth_is_refused_then_taken_after(
        bridge: StationBridge) -> None:
    tc, app = client_for(bridge)
    with tc, tc.websocket_connect("/ws") as ws:
        hello = ws.receive_json()
        assert hello["type"] == "hello" and hello["read_open"] is True
        assert "recall" in hello["dangerous"] and "plan" not in hello["dangerous"]
        assert ws.receive_json()["type"] == "history"  # read-only view on loopback
        ws.send_json({"type": "command", "id": 1, "command": "pause"})
        msg = _next(ws, "refused")
        assert msg["id"] == 1 and "not authenticated" in msg["reason"]
        ws.send_json({"type": "auth", "token": "not-the-token", "operator": "mallory"})
        assert _next(ws, "auth") == {"type": "auth", "ok": False, "who": None}
        ws.send_json({"type": "auth", "token": TOKEN, "operator": "ana"})
        auth = _next(ws, "auth")
        assert auth["ok"] and auth["who"].startswith("ana@")
        ws.send_json({"type": "command", "id": 2, "command": "recall"})
        assert "must be confirmed" in _next(ws, "refused")["reason"]
        ws.send_json({"type": "command", "id": 4, "command": "camera", "args": [1]})
        assert "a JSON object is needed" in _next(ws, "refused")["reason"]
        # Past the gate: the station itself answers (no boat on this link).
        ws.send_json({"type": "command", "id": 3, "command": "pause"})
        result = _next(ws, "result")
        assert result["id"] == 3 and result["ok"] is False and "no boat heard" in result["text"]
    who = [w for w, _ in refusals(app)]
    assert who[0].startswith("unauthenticated@") and who[-1].startswith("ana@")
    done = [r for r in app.state.command_log.records if r.outcome.startswith("failed")]
    assert done and done[-1].who.startswith("ana@") and done[-1].command == "pause"


def _next(ws, kind: str) -> dict:  # type: ignore[no-untyped-def]
    for _ in range(200):
        msg = ws.receive_json()
        if msg["type"] == kind:
            return msg
    raise AssertionError(f"no {kind} message")


def test_another_sites_page_cannot_open_the_websocket(bridge: StationBridge) -> None:
    tc, _ = client_for(bridge)
    with tc:
        with pytest.raises(WebSocketDisconnect) as e, tc.websocket_connect(
                "/ws", headers={"origin": "http://evil.example"}) as ws:
            ws.receive_json()
        assert e.value.code == 4403
        with tc.websocket_connect("/ws", headers={"origin": "http://testserver"}) as ws:
            assert ws.receive_json()["type"] == "hello"


def test_off_loopback_the_token_is_needed_even_to_look(bridge: StationBridge) -> None:
    with pytest.raises(AccessError, match="give a token"):
        Access.for_host("0.0.0.0", None)
    with pytest.raises(AccessError, match="8 characters"):
        Access.for_host("0.0.0.0", "short")
    assert Access.for_host("127.0.0.1", None).read_open
    access = Access.for_host("192.168.1.10", TOKEN)
    assert not access.read_open
    tc = TestClient(create_app(bridge, access))
    with tc:
        assert tc.get("/api/state").status_code == 401
        ok = tc.get("/api/state", headers={"Authorization": f"Bearer {TOKEN}"})
        assert ok.status_code == 200 and ok.json()["type"] == "state"
        with tc.websocket_connect("/ws") as ws:
            assert ws.receive_json()["read_open"] is False
            ws.send_json({"type": "auth", "token": TOKEN})
            # history comes only once authenticated
            assert ws.receive_json()["type"] == "history"
        assert tc.get("/").status_code == 200  # the page itself holds no data


def test_commands_are_rate_limited_per_sender(bridge: StationBridge) -> None:
    clock = SimClock(100.0)
    limiter = RateLimiter(clock, burst=3, per_s=0.5)
    tc, app = client_for(bridge, limiter=limiter)
    head = {"Authorization": f"Bearer {TOKEN}"}

    def pause(operator: str) -> int:
        return tc.post("/api/command", json={"command": "pause", "operator": operator},
                       headers=head).status_code

    with tc:
        # past the gate a pause reaches the station, which finds no boat: 200, ok false
        codes = [pause("ana") for _ in range(5)]
        assert codes == [200, 200, 200, 429, 429]
        assert pause("ben") == 200  # another sender has a bucket of its own
        clock.advance(1.9)  # 0.95 of a command refilled: still none
        assert pause("ana") == 429
        clock.advance(0.2)  # 0.5 /s × 2.1 s = 1.05: one more
        assert pause("ana") == 200
        assert pause("ana") == 429
    limited = [o for w, o in refusals(app) if "rate limit" in o]
    assert len(limited) == 4
