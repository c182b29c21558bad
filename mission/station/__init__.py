"""The monitoring station (paper section 3, Fig. 2): a MAVLink ground station for a fleet.

It reaches boats only through MAVLink (`mission.station.link`), keeps what they report in
a pure fleet picture (`mission.station.fleet`), moves missions with the mission protocol's
retries (`mission.station.transfer`), and runs the formation's steps
(`mission.station.station`). The command line (`mission.station.cli`) and, later, a web
page sit on `Station`: its `snapshot()` and `events` are all either needs.
"""
