//! The desktop builds' tests, in one binary: the viewer rendered under Xvfb (feature
//! `render`) and the live Foxglove view over WebSocket (feature `foxglove-live`). Built with
//! `cargo test --features render,foxglove-live --test desktop`.

mod common;

mod foxglove_live;
mod render;
