"""Speed limits shared by every command, mission item and parameter that asks for a speed."""

SPEED_MAX_M_S = 3.0
