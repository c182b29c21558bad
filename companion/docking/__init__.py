"""Docking with another boat: the visual-servo laws of the paper's outer loop A (§4.4)."""
