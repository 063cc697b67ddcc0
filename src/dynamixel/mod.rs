//! Dynamixel Protocol 2.0 and the XH430-W350 control table: one codec for the bus client
//! (the real robot) and the virtual servo chain (the simulated robot on a pty).
//!
//! Written here rather than taken from the `dynamixel2` crate so that the same packet code
//! serves both ends (dynamixel2's device side is separate and its API changed between
//! releases), the parser can report garbage, CRC errors and echoes it skipped, and the
//! sync-read path returns per-servo results instead of failing the whole cycle.

pub mod client;
pub mod device;
#[cfg(test)]
pub mod loopback;
pub mod protocol;
pub mod table;
pub mod timing;
