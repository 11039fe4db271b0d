//! MCAP reading and writing (filled in by the MCAP work).
