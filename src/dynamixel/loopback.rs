//! A test double for the bus: an in-memory port in front of a virtual servo chain.

use super::client::Port;
use super::protocol::Parser;
use std::io;
use std::time::Instant;

/// An in-memory bus: the client's bytes go to a [`super::device::VirtualChain`] and its
/// replies come back (a test double: test builds only), with optional echo and noise.
pub struct Loopback {
    /// The servos' control tables.
    pub chain: super::device::VirtualChain,
    /// The servo models behind them.
    pub units: Vec<crate::servo::Xh430>,
    parser: Parser,
    inbox: std::collections::VecDeque<u8>,
    /// Echo every sent byte back first (a half-duplex adapter without echo cancellation).
    pub echo: bool,
    /// Garbage bytes injected before every reply.
    pub garbage: Vec<u8>,
}

impl Loopback {
    /// The chain `chain` backed by `units` (one per ID).
    pub fn new(chain: super::device::VirtualChain, units: Vec<crate::servo::Xh430>) -> Self {
        Self {
            chain,
            units,
            parser: Parser::new(),
            inbox: Default::default(),
            echo: false,
            garbage: Vec::new(),
        }
    }
}

impl Port for Loopback {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        if self.echo {
            self.inbox.extend(bytes);
        }
        self.parser.feed(bytes);
        while let Some(p) = self.parser.next_packet() {
            let reply = self.chain.handle(&p, &mut self.units);
            if !reply.is_empty() {
                self.inbox.extend(self.garbage.iter().copied());
                self.inbox.extend(reply);
            }
        }
        Ok(())
    }
    fn receive(&mut self, buf: &mut [u8], _deadline: Instant) -> io::Result<usize> {
        let n = buf.len().min(self.inbox.len());
        for b in buf.iter_mut().take(n) {
            *b = self.inbox.pop_front().unwrap_or(0);
        }
        Ok(n)
    }
}
