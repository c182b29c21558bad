"""Speed limits, defined once."""

SPEED_MAX_M_S = 3.0  # the largest speed any command, mission item or parameter may ask for
