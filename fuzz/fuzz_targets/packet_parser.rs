//! Fuzzes the Protocol 2.0 stream parser and the virtual servo chain behind it: any bytes,
//! in any chunking, must neither panic nor grow the parser's buffer without bound, and every
//! packet it returns must re-encode to bytes that parse back to the same packet.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pipesnake::dynamixel::device::VirtualChain;
use pipesnake::dynamixel::protocol::{MAX_LEN, Parser};
use pipesnake::scene::Scene;
use pipesnake::servo::{Xh430, Xh430Params};
use std::sync::OnceLock;

/// The paper's servo, worked out once (not per input).
fn params() -> Xh430Params {
    static P: OnceLock<Xh430Params> = OnceLock::new();
    *P.get_or_init(|| Scene::paper().xh430_params())
}

fuzz_target!(|data: &[u8]| {
    let params = params();
    let mut units: Vec<Xh430> = (0..4).map(|_| Xh430::new(params)).collect();
    let mut chain = VirtualChain::new(&[1, 2, 3, 4]);
    let mut parser = Parser::new();
    let chunk = 1 + data.first().copied().unwrap_or(0) as usize % 16;
    for piece in data.chunks(chunk) {
        parser.feed(piece);
        while let Some(pkt) = parser.next_packet() {
            let mut again = Parser::new();
            again.feed(&pkt.to_bytes());
            assert_eq!(again.next_packet().as_ref(), Some(&pkt));
            let _ = chain.handle(&pkt, &mut units);
        }
        assert!(parser.pending() <= 7 + MAX_LEN as usize + 16);
    }
});
