//! Fuzzes the virtual XH430 chain with well-formed instruction *sequences*: every instruction
//! of Protocol 2.0 (fast sync and bulk reads and the indirect registers included, and
//! unknown instructions), at any ID (the chain's, broadcast, absent), any address
//! and length, with time passing and the servo models stepping between packets, as
//! `virtual-bus` does. Whatever the sequence, the chain must not panic, every reply must parse
//! as a status packet from a servo of the chain (by its ID as it is now), and the servos must stay physical (a finite
//! torque within τ_max, Torque Enable 0 or 1, a known Operating Mode).
#![no_main]

use libfuzzer_sys::fuzz_target;
use pipesnake::clock::ManualClock;
use pipesnake::dynamixel::device::VirtualChain;
use pipesnake::dynamixel::protocol::{self, BROADCAST, Parser, inst};
use pipesnake::dynamixel::table;
use pipesnake::scene::Scene;
use pipesnake::servo::{Xh430, Xh430Params};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// The paper's servo, worked out once (not per input).
fn params() -> Xh430Params {
    static P: OnceLock<Xh430Params> = OnceLock::new();
    *P.get_or_init(|| Scene::paper().xh430_params())
}

const IDS: [u8; 4] = [1, 2, 3, 7];
const TAU_MAX: f64 = 4.8;

/// The most torque the paper's servo can give at `omega` rad/s: the ideal servo's τ_max;
/// the geared one's current command (at most τ_max) or, at full duty, k_t·V/R plus the
/// back-EMF's k_t·k_e/R·|ω| — a DC motor driven against its motion (back-driven) draws more
/// than its stall current.
fn torque_bound(omega: f64) -> f64 {
    let p = params();
    if p.ideal {
        return TAU_MAX;
    }
    let e = p.actuator.electrics;
    TAU_MAX.max(e.pwm_torque_nm(p.kt) + e.back_emf_damping(p.kt) * omega.abs())
}

/// Reads the fuzz input a byte at a time; zeros once it runs out.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    fn take(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.u8()).collect()
    }
    fn id(&mut self) -> u8 {
        match self.u8() % 8 {
            0..=3 => IDS[(self.u8() % 4) as usize],
            4 | 5 => BROADCAST,
            _ => self.u8(),
        }
    }
    /// Addresses near the control table's registers, sometimes past its end.
    fn addr(&mut self) -> u16 {
        match self.u8() % 4 {
            0 => self.u16(),
            _ => self.u16() % 700,
        }
    }
}

fn instruction(b: &mut Bytes) -> (u8, u8, Vec<u8>) {
    let id = b.id();
    let addr = b.addr().to_le_bytes();
    let len = (b.u8() % 12) as usize;
    let l = (len as u16).to_le_bytes();
    let n = 1 + (b.u8() % 5) as usize;
    match b.u8() % 15 {
        0 => (id, inst::PING, vec![]),
        1 => (id, inst::READ, vec![addr[0], addr[1], l[0], l[1]]),
        2 | 3 => (id, inst::WRITE, [&addr[..], &b.take(len)].concat()),
        4 => (id, inst::REG_WRITE, [&addr[..], &b.take(len)].concat()),
        5 => (id, inst::ACTION, vec![]),
        6 => (id, inst::REBOOT, vec![]),
        7 => (id, inst::FACTORY_RESET, vec![b.u8()]),
        8 => (id, inst::CLEAR, b.take(5)),
        9 | 10 => {
            let mut p = vec![addr[0], addr[1], l[0], l[1]];
            p.extend((0..n).map(|_| b.id()));
            let fast = b.u8() % 2 == 0;
            (
                BROADCAST,
                if fast {
                    inst::FAST_SYNC_READ
                } else {
                    inst::SYNC_READ
                },
                p,
            )
        }
        11 | 12 => {
            let mut p = vec![addr[0], addr[1], l[0], l[1]];
            for _ in 0..n {
                p.push(b.id());
                p.extend(b.take(len));
            }
            (BROADCAST, inst::SYNC_WRITE, p)
        }
        13 => {
            let mut p = Vec::new();
            let write = b.u8() % 2 == 0;
            for _ in 0..n {
                let (a, k) = (b.addr().to_le_bytes(), (b.u8() % 12) as usize);
                p.push(b.id());
                p.extend([a[0], a[1], k as u8, 0]);
                if write {
                    p.extend(b.take(k));
                }
            }
            let read = if b.u8() % 2 == 0 {
                inst::BULK_READ
            } else {
                inst::FAST_BULK_READ
            };
            (BROADCAST, if write { inst::BULK_WRITE } else { read }, p)
        }
        _ => {
            let k = (b.u8() % 24) as usize;
            (id, b.u8(), b.take(k))
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let params = params();
    let mut units: Vec<Xh430> = IDS.iter().map(|_| Xh430::new(params)).collect();
    let clock = ManualClock::new();
    let mut chain = VirtualChain::with_clock(&IDS, Arc::new(clock.clone()));
    let mut theta = [0.0f64; 4];
    let mut omega = [0.0f64; 4];
    let mut b = Bytes(data);
    while !b.0.is_empty() {
        let (id, ins, params) = instruction(&mut b);
        let bytes = protocol::instruction(id, ins, &params);
        let mut parser = Parser::new();
        parser.feed(&bytes);
        // 0x55 makes a status packet (its first parameter is the error byte): the chain
        // must ignore it.
        let pkt = match parser.next_packet() {
            None => {
                assert!(
                    ins == inst::STATUS && params.is_empty(),
                    "an instruction must parse"
                );
                continue;
            }
            Some(pkt) if ins == inst::STATUS => {
                assert_eq!(
                    (pkt.id, pkt.error, &pkt.params[..]),
                    (id, params[0], &params[1..])
                );
                pkt
            }
            Some(pkt) => {
                assert_eq!((pkt.id, pkt.instruction, &pkt.params), (id, ins, &params));
                pkt
            }
        };

        let reply = chain.handle(&pkt, &mut units);
        let mut replies = Parser::new();
        replies.feed(&reply);
        // The IDs as they are now (ID, register 7, is writable with torque off).
        let ids: Vec<u8> = (0..chain.len()).map(|i| chain.servo(i).id()).collect();
        let fast = matches!(pkt.instruction, inst::FAST_SYNC_READ | inst::FAST_BULK_READ);
        let mut n = 0;
        while let Some(status) = replies.next_packet() {
            n += 1;
            assert!(
                status.is_status(),
                "a reply that is not a status: {status:?}"
            );
            if fast {
                // One combined reply from the broadcast ID.
                assert!(status.is_fast_status() && n == 1, "{status:?}");
            } else {
                assert!(
                    ids.contains(&status.id),
                    "a reply from ID {} not in {ids:?}",
                    status.id
                );
            }
        }
        assert!(
            replies.take_noise().is_empty(),
            "a reply that does not parse"
        );
        if fast && n == 0 {
            // A chain broken at an ID that did not answer: the bytes stop short of the
            // packet its header announces.
            assert!(
                reply.is_empty() || reply.starts_with(&protocol::HEADER),
                "{reply:?}"
            );
        } else {
            assert_eq!(replies.pending(), 0, "a reply with trailing bytes");
        }

        // Time passes (0–255 ms: the Bus Watchdog's range is 20–2540 ms) and the servos
        // move, as in `virtual-bus` (a few 1 ms steps: the chain, not the ODE, is fuzzed).
        let ms = b.u8() as u64;
        clock.advance(Duration::from_millis(ms));
        let dt = 0.001;
        for _ in 0..ms.min(3) {
            for i in 0..IDS.len() {
                let tau = units[i].update(theta[i], omega[i], dt);
                assert!(
                    tau.is_finite() && tau.abs() <= torque_bound(omega[i]) * 1.0001,
                    "torque {tau} at {} rad/s",
                    omega[i]
                );
                // A light link on the servo: 0.01 kg·m².
                omega[i] = (omega[i] + tau / 0.01 * dt).clamp(-50.0, 50.0);
                theta[i] = (theta[i] + omega[i] * dt).clamp(-3.0, 3.0);
            }
        }
        let present: Vec<_> = (0..IDS.len())
            .map(|i| units[i].present(theta[i], omega[i], 0.0, 0.0))
            .collect();
        chain.refresh(&units, &present);
        for i in 0..IDS.len() {
            let s = chain.servo(i);
            assert!(matches!(s.get(table::TORQUE_ENABLE), 0 | 1));
            assert!(matches!(
                s.get(table::OPERATING_MODE),
                0 | 1 | 3 | 4 | 5 | 16
            ));
        }
    }
});
