"""Corral's MAVLink dialect: the chain-formation mission items (issue 11), defined once in
`corral.xml`, built into `corral.py` by pymavlink's generator and into QGC metadata."""
