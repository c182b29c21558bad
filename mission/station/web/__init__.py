"""The monitoring station as a web page (`corral station serve`, issue 14).

`bridge` is the only module here that knows the station core's API (`mission.station.*`):
it runs a `Station` on a thread of its own, turns its picture into the page's JSON in
metres round a reference point, and runs the operator's commands in turn. `access` holds
the rules of who may command (token, rate limit, log); `app` is the Starlette app that
serves `static/` and the WebSocket; `cli` is `corral station serve`.
"""
