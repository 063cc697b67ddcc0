//! Dynamixel Protocol 2.0 packets: CRC-16, byte stuffing, instruction and status packets,
//! and a stream parser that finds packets among garbage, partial packets and echoes. One
//! codec for both ends of the bus: the client ([`super::client`]) and the virtual servo
//! chain ([`super::device`]).

/// Packet header.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// Broadcast ID.
pub const BROADCAST: u8 = 0xFE;

/// Instruction bytes.
pub mod inst {
    /// PING: is a servo there, and which model.
    pub const PING: u8 = 0x01;
    /// READ a register range.
    pub const READ: u8 = 0x02;
    /// WRITE a register range.
    pub const WRITE: u8 = 0x03;
    /// REG WRITE: a write held until ACTION.
    pub const REG_WRITE: u8 = 0x04;
    /// ACTION: perform the held REG WRITE.
    pub const ACTION: u8 = 0x05;
    /// FACTORY RESET.
    pub const FACTORY_RESET: u8 = 0x06;
    /// REBOOT (clears a hardware error).
    pub const REBOOT: u8 = 0x08;
    /// CLEAR (multi-turn position or errors).
    pub const CLEAR: u8 = 0x10;
    /// The instruction byte of a status (reply) packet.
    pub const STATUS: u8 = 0x55;
    /// SYNC READ: one range from several servos.
    pub const SYNC_READ: u8 = 0x82;
    /// SYNC WRITE: one range on several servos.
    pub const SYNC_WRITE: u8 = 0x83;
    /// FAST SYNC READ: one range from several servos, one combined reply.
    pub const FAST_SYNC_READ: u8 = 0x8A;
    /// BULK READ: a range of its own from each servo.
    pub const BULK_READ: u8 = 0x92;
    /// BULK WRITE: a range of its own on each servo.
    pub const BULK_WRITE: u8 = 0x93;
    /// FAST BULK READ: a range of its own from each servo, one combined reply.
    pub const FAST_BULK_READ: u8 = 0x9A;
}

/// Status error byte: the Alert bit and the error numbers.
pub mod err {
    /// Bit 7 of a status's error byte: the servo has a hardware error (read register 70).
    pub const ALERT: u8 = 0x80;
    /// Result Fail: the instruction failed.
    pub const RESULT_FAIL: u8 = 1;
    /// Instruction Error: undefined instruction, or ACTION without REG WRITE.
    pub const INSTRUCTION: u8 = 2;
    /// CRC Error: the packet's CRC does not match.
    pub const CRC: u8 = 3;
    /// Data Range Error: the value is out of the register's range.
    pub const DATA_RANGE: u8 = 4;
    /// Data Length Error: fewer bytes than the register needs.
    pub const DATA_LENGTH: u8 = 5;
    /// Data Limit Error: the value exceeds a limit register.
    pub const DATA_LIMIT: u8 = 6;
    /// Access Error: a read-only register, an EEPROM register with torque on, or a locked one.
    pub const ACCESS: u8 = 7;
}

/// CRC-16/BUYPASS: polynomial 0x8005, initial 0, not reflected, no final xor.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0;
    for &b in bytes {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// Byte stuffing: every `FF FF FD` inside instruction + parameters becomes `FF FF FD FD`.
pub fn stuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + 4);
    for &b in body {
        out.push(b);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] {
            out.push(0xFD);
        }
    }
    out
}

/// Removes byte stuffing.
pub fn unstuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len());
    let mut i = 0;
    while i < body.len() {
        out.push(body[i]);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] && body.get(i + 1) == Some(&0xFD) {
            i += 1;
        }
        i += 1;
    }
    out
}

/// Builds a packet: header, ID, length, then `body` (instruction [+ error] + parameters),
/// stuffed, then the CRC.
fn build(id: u8, body: &[u8], stuffed: bool) -> Vec<u8> {
    let body = if stuffed { stuff(body) } else { body.to_vec() };
    let len = (body.len() + 2) as u16;
    let mut p = Vec::with_capacity(body.len() + 9);
    p.extend_from_slice(&HEADER);
    p.push(id);
    p.extend_from_slice(&len.to_le_bytes());
    p.extend_from_slice(&body);
    let crc = crc16(&p);
    p.extend_from_slice(&crc.to_le_bytes());
    p
}

/// An instruction packet's bytes.
pub fn instruction(id: u8, instruction: u8, params: &[u8]) -> Vec<u8> {
    let mut body = vec![instruction];
    body.extend_from_slice(params);
    build(id, &body, true)
}

/// A status packet's bytes.
pub fn status(id: u8, error: u8, params: &[u8]) -> Vec<u8> {
    let mut body = vec![inst::STATUS, error];
    body.extend_from_slice(params);
    build(id, &body, true)
}

/// One servo's part of a fast read's combined reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FastBlock {
    /// Its error byte (Alert bit and error number).
    pub error: u8,
    /// Its ID.
    pub id: u8,
    /// The data read.
    pub data: Vec<u8>,
}

/// The combined reply of a Fast Sync Read or Fast Bulk Read (e-manual, "Fast Sync Read"):
/// one status packet from the broadcast ID whose LEN counts every asked servo's block
/// (`lens`: the data length asked of each, in the instruction's order); each block is the
/// servo's error byte, ID and data, then the CRC of the packet from its header to there (the
/// last block's is the packet's CRC). Not byte-stuffed. Each servo sends its own block after
/// the one before it: with fewer `blocks` than `lens` the bytes stop after the last one given
/// (a servo that did not answer breaks the chain there), and no block at all sends nothing.
pub fn fast_status(lens: &[usize], blocks: &[FastBlock]) -> Vec<u8> {
    if blocks.is_empty() {
        return Vec::new();
    }
    let len = 1 + lens.iter().map(|l| l + 4).sum::<usize>();
    let mut p = HEADER.to_vec();
    p.push(BROADCAST);
    p.extend_from_slice(&(len as u16).to_le_bytes());
    p.push(inst::STATUS);
    for b in blocks {
        p.push(b.error);
        p.push(b.id);
        p.extend_from_slice(&b.data);
        let crc = crc16(&p);
        p.extend_from_slice(&crc.to_le_bytes());
    }
    p
}

/// Splits a fast read's combined reply (a [`Packet::is_fast_status`] packet) into the
/// servos' blocks, given the data length asked of each in order. Err: its length does not
/// match (what was asked, what came).
pub fn fast_blocks(pkt: &Packet, lens: &[usize]) -> Result<Vec<FastBlock>, (usize, usize)> {
    // The first error byte is the status's; the last block's CRC is the packet's.
    let want = (lens.iter().map(|l| l + 4).sum::<usize>()).saturating_sub(3);
    if !pkt.is_fast_status() || pkt.params.len() != want || lens.is_empty() {
        return Err((want, pkt.params.len()));
    }
    let mut out = Vec::with_capacity(lens.len());
    let (mut k, mut error) = (0, pkt.error);
    for (n, &len) in lens.iter().enumerate() {
        let id = pkt.params[k];
        let data = pkt.params[k + 1..k + 1 + len].to_vec();
        out.push(FastBlock { error, id, data });
        k += 1 + len;
        if n + 1 < lens.len() {
            // This block's CRC, then the next block's error byte.
            error = pkt.params[k + 2];
            k += 3;
        }
    }
    Ok(out)
}

/// A parsed packet (instruction or status), parameters unstuffed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// The servo's ID (254: broadcast).
    pub id: u8,
    /// The instruction (or 0x55 for a status packet).
    pub instruction: u8,
    /// The error byte of a status packet (0 for instructions).
    pub error: u8,
    /// The parameters, unstuffed (a status's error byte is in `error`).
    pub params: Vec<u8>,
}

impl Packet {
    /// Whether this is a status (reply) packet.
    pub fn is_status(&self) -> bool {
        self.instruction == inst::STATUS
    }
    /// Whether this is the combined reply of a Fast Sync Read or Fast Bulk Read: a status
    /// from the broadcast ID, sent without byte stuffing (e-manual, "Fast Sync Read").
    pub fn is_fast_status(&self) -> bool {
        self.is_status() && self.id == BROADCAST
    }
    /// Re-encodes this packet.
    pub fn to_bytes(&self) -> Vec<u8> {
        if self.is_fast_status() {
            let mut body = vec![inst::STATUS, self.error];
            body.extend_from_slice(&self.params);
            build(self.id, &body, false)
        } else if self.is_status() {
            status(self.id, self.error, &self.params)
        } else {
            instruction(self.id, self.instruction, &self.params)
        }
    }
}

/// What the stream parser noticed besides packets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Noise {
    /// Bytes that were not part of any packet.
    Garbage(usize),
    /// A packet whose CRC did not match (ID as read).
    BadCrc {
        /// The packet's ID.
        id: u8,
    },
    /// A header with an impossible length.
    BadLength {
        /// The packet's ID.
        id: u8,
        /// The LEN field.
        len: u16,
    },
}

/// Largest LEN accepted (a sync read of 253 IDs × 4 bytes fits easily).
pub const MAX_LEN: u16 = 4096;

/// A stream parser: feed it bytes as they arrive, take packets out.
#[derive(Debug, Default, Clone)]
pub struct Parser {
    buf: Vec<u8>,
    noise: Vec<Noise>,
}

impl Parser {
    /// A parser with nothing buffered.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds received bytes.
    pub fn feed(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes waiting (a partial packet, or garbage not yet discarded).
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Drops any partial packet (after an inter-byte timeout).
    pub fn reset(&mut self) {
        if !self.buf.is_empty() {
            self.noise.push(Noise::Garbage(self.buf.len()));
        }
        self.buf.clear();
    }

    /// What was skipped since the last call.
    pub fn take_noise(&mut self) -> Vec<Noise> {
        std::mem::take(&mut self.noise)
    }

    /// The next complete packet, if any. Garbage before a header is skipped; a packet with a
    /// bad CRC or length is reported as noise and skipped.
    pub fn next_packet(&mut self) -> Option<Packet> {
        loop {
            let start = self.buf.windows(4).position(|w| w == HEADER);
            let Some(start) = start else {
                // Keep a possible header prefix at the end.
                let keep = (1..=3)
                    .rev()
                    .find(|&k| self.buf.len() >= k && self.buf[self.buf.len() - k..] == HEADER[..k])
                    .unwrap_or(0);
                let drop = self.buf.len() - keep;
                if drop > 0 {
                    self.noise.push(Noise::Garbage(drop));
                    self.buf.drain(..drop);
                }
                return None;
            };
            if start > 0 {
                self.noise.push(Noise::Garbage(start));
                self.buf.drain(..start);
            }
            if self.buf.len() < 7 {
                return None;
            }
            let id = self.buf[4];
            let len = u16::from_le_bytes([self.buf[5], self.buf[6]]);
            if !(3..=MAX_LEN).contains(&len) {
                self.noise.push(Noise::BadLength { id, len });
                self.buf.drain(..1);
                continue;
            }
            let total = 7 + len as usize;
            if self.buf.len() < total {
                return None;
            }
            let crc = u16::from_le_bytes([self.buf[total - 2], self.buf[total - 1]]);
            if crc16(&self.buf[..total - 2]) != crc {
                self.noise.push(Noise::BadCrc { id });
                self.buf.drain(..1);
                continue;
            }
            // A status from the broadcast ID (a fast read's combined reply) is not stuffed.
            let raw = &self.buf[7..total - 2];
            let body = if id == BROADCAST && raw[0] == inst::STATUS {
                raw.to_vec()
            } else {
                unstuff(raw)
            };
            self.buf.drain(..total);
            let instruction = body[0];
            if instruction == inst::STATUS {
                if body.len() < 2 {
                    self.noise.push(Noise::BadLength { id, len });
                    continue;
                }
                return Some(Packet {
                    id,
                    instruction,
                    error: body[1],
                    params: body[2..].to_vec(),
                });
            }
            return Some(Packet {
                id,
                instruction,
                error: 0,
                params: body[1..].to_vec(),
            });
        }
    }
}

/// Little-endian helpers for register values.
pub fn le_bytes(value: i64, size: usize) -> Vec<u8> {
    value.to_le_bytes()[..size].to_vec()
}

/// Reads a little-endian signed value of 1, 2 or 4 bytes.
pub fn le_value(bytes: &[u8]) -> i64 {
    match bytes.len() {
        1 => bytes[0] as i8 as i64,
        2 => i16::from_le_bytes([bytes[0], bytes[1]]) as i64,
        4 => i32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as i64,
        _ => bytes
            .iter()
            .rev()
            .fold(0i64, |acc, &b| (acc << 8) | b as i64),
    }
}

/// Reads a little-endian unsigned value.
pub fn le_unsigned(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .rev()
        .fold(0u64, |acc, &b| (acc << 8) | b as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace()
            .map(|h| u8::from_str_radix(h, 16).unwrap())
            .collect()
    }

    #[test]
    fn crc_check_value() {
        assert_eq!(crc16(b"123456789"), 0xFEE8);
    }

    /// Every vector of `docs/design/xh430-w350.md`, both directions.
    #[test]
    fn shared_test_vectors() {
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (
                instruction(1, inst::PING, &[]),
                "FF FF FD 00 01 03 00 01 19 4E",
            ),
            (
                status(1, 0, &[0x06, 0x04, 0x26]),
                "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D",
            ),
            (
                instruction(1, inst::READ, &[0x84, 0x00, 0x04, 0x00]),
                "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15",
            ),
            (
                status(1, 0, &[0xA6, 0, 0, 0]),
                "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0",
            ),
            (
                instruction(1, inst::WRITE, &[0x74, 0x00, 0x00, 0x02, 0x00, 0x00]),
                "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89",
            ),
            (status(1, 0, &[]), "FF FF FD 00 01 04 00 55 00 A1 0C"),
            (
                instruction(1, inst::REBOOT, &[]),
                "FF FF FD 00 01 03 00 08 2F 4E",
            ),
            (
                instruction(
                    BROADCAST,
                    inst::SYNC_WRITE,
                    &[
                        0x74, 0x00, 0x04, 0x00, 0x01, 0x96, 0, 0, 0, 0x02, 0xAA, 0, 0, 0,
                    ],
                ),
                "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87",
            ),
            (
                instruction(
                    BROADCAST,
                    inst::SYNC_READ,
                    &[0x84, 0x00, 0x04, 0x00, 0x01, 0x02],
                ),
                "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA",
            ),
        ];
        for (built, expect) in cases {
            let expect = hex(expect);
            assert_eq!(built, expect, "build");
            let mut p = Parser::new();
            p.feed(&expect);
            let pkt = p.next_packet().expect("parse");
            assert_eq!(pkt.to_bytes(), expect, "round trip");
            assert_eq!(p.pending(), 0);
            assert!(p.take_noise().is_empty());
        }
        // Model 1030, firmware 38 from the ping status.
        let mut p = Parser::new();
        p.feed(&hex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"));
        let s = p.next_packet().unwrap();
        assert!(s.is_status());
        assert_eq!(le_unsigned(&s.params[..2]), 1030);
        assert_eq!(s.params[2], 38);
    }

    #[test]
    fn fast_sync_and_bulk_read_match_the_e_manual() {
        // e-manual (Protocol 2.0, "Fast Sync Read"): IDs 3, 7, 4; Present Position (132, 4
        // bytes) = 166, 2079, 1023.
        let ask = instruction(
            BROADCAST,
            inst::FAST_SYNC_READ,
            &[0x84, 0x00, 0x04, 0x00, 0x03, 0x07, 0x04],
        );
        assert_eq!(
            ask,
            hex("FF FF FD 00 FE 0A 00 8A 84 00 04 00 03 07 04 20 F2")
        );
        let block = |id: u8, v: u32| FastBlock {
            error: 0,
            id,
            data: v.to_le_bytes().to_vec(),
        };
        let blocks = [block(3, 166), block(7, 2079), block(4, 1023)];
        let reply = hex(
            "FF FF FD 00 FE 19 00 55 00 03 A6 00 00 00 84 08 00 07 1F 08 00 00 16 CA 00 04 FF 03 00 00 D1 9E",
        );
        assert_eq!(fast_status(&[4, 4, 4], &blocks), reply);
        let mut p = Parser::new();
        p.feed(&reply);
        let pkt = p.next_packet().expect("the combined reply parses");
        assert!(pkt.is_fast_status() && p.take_noise().is_empty());
        assert_eq!(fast_blocks(&pkt, &[4, 4, 4]).unwrap(), blocks);
        assert_eq!(pkt.to_bytes(), reply);
        assert_eq!(fast_blocks(&pkt, &[4, 4]), Err((13, 21)));
        // The JA40 example of the same section (address 580, IDs 1, 2 = 2000, 9).
        assert_eq!(
            instruction(
                BROADCAST,
                inst::FAST_SYNC_READ,
                &[0x44, 0x02, 0x04, 0x00, 1, 2]
            ),
            hex("FF FF FD 00 FE 09 00 8A 44 02 04 00 01 02 72 F2")
        );
        assert_eq!(
            fast_status(&[4, 4], &[block(1, 2000), block(2, 9)]),
            hex("FF FF FD 00 FE 11 00 55 00 01 D0 07 00 00 0C 83 00 02 09 00 00 00 11 40")
        );
        // "Fast Bulk Read": ID 3 Present Position (132, 4) = 166, ID 7 Present PWM (124, 2)
        // = 421, ID 4 Present Temperature (146, 1) = 31. The e-manual prints the instruction
        // with CRC 20 F2, the Fast Sync Read example's; its bytes give DA 2D (CRC-16/BUYPASS,
        // the algorithm every other vector here checks).
        let ask = instruction(
            BROADCAST,
            inst::FAST_BULK_READ,
            &[3, 0x84, 0, 4, 0, 7, 0x7C, 0, 2, 0, 4, 0x92, 0, 1, 0],
        );
        let printed =
            hex("FF FF FD 00 FE 12 00 9A 03 84 00 04 00 07 7C 00 02 00 04 92 00 01 00 20 F2");
        assert_eq!(ask[..ask.len() - 2], printed[..printed.len() - 2]);
        assert_eq!(ask[ask.len() - 2..], [0xDA, 0x2D]);
        let reply =
            hex("FF FF FD 00 FE 14 00 55 00 03 A6 00 00 00 67 A4 00 07 A5 01 24 74 00 04 1F D9 C1");
        let blocks = [
            block(3, 166),
            FastBlock {
                error: 0,
                id: 7,
                data: vec![0xA5, 0x01],
            },
            FastBlock {
                error: 0,
                id: 4,
                data: vec![0x1F],
            },
        ];
        assert_eq!(fast_status(&[4, 2, 1], &blocks), reply);
        let mut p = Parser::new();
        p.feed(&reply);
        assert_eq!(
            fast_blocks(&p.next_packet().unwrap(), &[4, 2, 1]).unwrap(),
            blocks
        );
        // The check value of CRC-16/BUYPASS.
        assert_eq!(crc16(b"123456789"), 0xFEE8);
    }

    #[test]
    fn a_fast_reply_is_not_stuffed_and_a_broken_chain_stops_short() {
        // Data with FF FF FD: sent as is (a stuffed status would add an FD).
        let b = FastBlock {
            error: 0,
            id: 1,
            data: vec![0xFF, 0xFF, 0xFD, 0x00],
        };
        let bytes = fast_status(&[4], std::slice::from_ref(&b));
        assert_eq!(bytes.len(), 7 + 1 + 4 + 4);
        let mut p = Parser::new();
        p.feed(&bytes);
        assert_eq!(
            fast_blocks(&p.next_packet().unwrap(), &[4]).unwrap(),
            vec![b.clone()]
        );
        // Two asked, one answered: the header promises both, the bytes stop after the first.
        let short = fast_status(&[4, 4], std::slice::from_ref(&b));
        assert_eq!(u16::from_le_bytes([short[5], short[6]]), 17);
        assert_eq!(short.len(), 8 + 8);
        let mut p = Parser::new();
        p.feed(&short);
        assert!(
            p.next_packet().is_none(),
            "an incomplete packet is no packet"
        );
        assert!(fast_status(&[4], &[]).is_empty());
    }

    #[test]
    fn stuffing_round_trips_and_counts_in_len() {
        // A goal position whose bytes contain FF FF FD.
        let params = [0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00];
        let pkt = instruction(3, inst::WRITE, &params);
        // LEN = 1 instruction + 6 params + 1 stuffed byte + 2 CRC.
        assert_eq!(u16::from_le_bytes([pkt[5], pkt[6]]), 10);
        assert!(pkt.windows(4).any(|w| w == [0xFF, 0xFF, 0xFD, 0xFD]));
        let mut p = Parser::new();
        p.feed(&pkt);
        let back = p.next_packet().unwrap();
        assert_eq!(back.params, params);
        for body in [
            vec![0xFF, 0xFF, 0xFD],
            vec![0xFF, 0xFF, 0xFD, 0xFF, 0xFF, 0xFD],
            vec![0xFD, 0xFF, 0xFF],
            vec![],
        ] {
            assert_eq!(unstuff(&stuff(&body)), body);
        }
    }

    #[test]
    fn parser_survives_garbage_partial_packets_and_bad_crc() {
        let good = instruction(7, inst::PING, &[]);
        let mut bad = instruction(8, inst::PING, &[]);
        let n = bad.len();
        bad[n - 1] ^= 0x55;
        let mut stream = vec![0x00, 0x13, 0xFF, 0xFF];
        stream.extend(&bad);
        stream.extend(&good);
        stream.extend(&good[..5]);
        let mut p = Parser::new();
        // Byte by byte, as a UART delivers it.
        let mut got = Vec::new();
        for b in &stream {
            p.feed(&[*b]);
            while let Some(pkt) = p.next_packet() {
                got.push(pkt);
            }
        }
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].id, 7);
        let noise = p.take_noise();
        assert!(noise.contains(&Noise::BadCrc { id: 8 }), "{noise:?}");
        assert!(noise.iter().any(|n| matches!(n, Noise::Garbage(_))));
        // The partial packet completes when the rest arrives.
        p.feed(&good[5..]);
        assert_eq!(p.next_packet().unwrap().id, 7);
        // An absurd length is skipped, not waited for.
        p.feed(&[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0xFF, 0xFF]);
        p.feed(&good);
        assert_eq!(p.next_packet().unwrap().id, 7);
    }

    #[test]
    fn parser_never_panics_on_random_bytes() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut p = Parser::new();
        for round in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let mut bytes = x.to_le_bytes().to_vec();
            if round % 5 == 0 {
                bytes[..4].copy_from_slice(&HEADER);
            }
            p.feed(&bytes);
            while p.next_packet().is_some() {}
            assert!(p.pending() < 8 + MAX_LEN as usize + 16);
        }
    }

    #[test]
    fn register_values() {
        assert_eq!(le_bytes(-1, 2), vec![0xFF, 0xFF]);
        assert_eq!(le_value(&[0xFF, 0xFF]), -1);
        assert_eq!(le_value(&[0x00, 0x02, 0x00, 0x00]), 512);
        assert_eq!(le_unsigned(&[0xE8, 0x03]), 1000);
    }
}
