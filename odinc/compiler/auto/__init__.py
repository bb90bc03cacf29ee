"""duration_s: auto (Remark 2): the shortest feasible durations and their closed-form lower bound."""
