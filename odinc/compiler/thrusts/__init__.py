"""Thrusts: the allocation of the schedule's wrenches, thrusts and voltages at knots and samples, their summary, what cannot be produced."""
