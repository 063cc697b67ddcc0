//! pipesnake: a snake robot climbing crowded pipes with the hybrid force–position
//! (impedance + admittance) joint controller of Wang & Kamegawa, Sensors 2022.
//!
//! The core — [`scene`], [`gait`], [`control`], [`servo`] — is plain Rust: no bevy, no
//! rapier. The controller sees only what a real servo reports, so the same code runs in
//! the simulator ([`sim`]), on the robot and against a virtual servo chain.

#![warn(missing_docs)]

pub mod cli;
pub mod clock;
pub mod control;
pub mod dynamixel;
pub mod experiment;
#[cfg(feature = "foxglove-live")]
pub mod foxglove_live;
pub mod gait;
pub mod plot;
pub mod robot;
pub mod scene;
pub mod serial;
pub mod servo;
pub mod sim;
pub mod soak;
pub mod state;
pub mod teleop;
pub mod view;
