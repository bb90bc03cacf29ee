"""The flight level: a CompiledMission flown (fly, Monte Carlo, compare, the on-board thruster chain)."""
