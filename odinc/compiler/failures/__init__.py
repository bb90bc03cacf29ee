"""Failed thrusters (issue #27): what the working thrusters can still do, and the legs they cannot fly replanned."""
