"""SITL: a pymunk world of boats on simulated water, and the boards they present."""
