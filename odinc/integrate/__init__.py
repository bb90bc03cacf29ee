"""The integrator level: DOP853, the right-hand side, the flown controls and on-board loops, the kernel, defaults. Knows odinc.model only."""
