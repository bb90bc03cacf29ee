"""Bulb surveys: geometric legs expanded into primitive legs, their size known first, the clearance and coverage of the planned path."""
