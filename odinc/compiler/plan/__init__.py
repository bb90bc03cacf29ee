"""The plan: a mission's legs as reparameterised flows (Eq. 14), planned in order from its start."""
