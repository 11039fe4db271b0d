//! Simulated robots (filled in by the simulator work).
