//! The commands, one file each (or a family of them: `servo` holds the servo bench's); the
//! dispatch is [`crate::cli::run`]. Each works on the parsed arguments of `cli::args` and
//! reports through `cli::error`.

mod bench;
mod compare;
mod ensemble;
mod experiment;
mod robot;
mod run;
mod servo;
mod soak;
mod tune;
mod view;
mod virtual_bus;

pub(in crate::cli) use bench::*;
pub(in crate::cli) use compare::*;
pub(in crate::cli) use ensemble::*;
pub(in crate::cli) use experiment::*;
pub(in crate::cli) use robot::*;
pub(in crate::cli) use run::*;
pub(in crate::cli) use servo::*;
pub(in crate::cli) use soak::*;
pub(in crate::cli) use tune::*;
pub(in crate::cli) use view::*;
pub(in crate::cli) use virtual_bus::*;
