"""Simulation: robots, world and the on-line tracker stepped together at 200 Hz (:mod:`.fleet`), as fast
as possible or paced to the wall clock (:mod:`.realtime`)."""
