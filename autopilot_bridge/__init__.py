"""The vehicle as MAVLink sees it: links, streams, commands, parameters and missions."""
