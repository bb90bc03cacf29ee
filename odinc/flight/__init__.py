"""The flight level: a CompiledMission flown (fly, Monte Carlo, compare, executors, the on-board thruster chain)."""
