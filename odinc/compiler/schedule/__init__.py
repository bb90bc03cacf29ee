"""The upload schedule: the continuous control (Eq. 15), its drive roots, the impulse-keeping plateaus and ramps (Eq. 18)."""
