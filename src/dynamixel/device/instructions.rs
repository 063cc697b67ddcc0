//! The chain's Protocol 2.0 instructions, one function each (the XH430-W350 e-manual's
//! instruction set: Ping, Read, Write, Reboot, Sync Read/Write, Bulk Read/Write, Fast Sync
//! and Fast Bulk Read). Each returns the bytes the chain sends back.

use super::VirtualChain;
use crate::dynamixel::protocol::err;
use crate::dynamixel::table;
use crate::servo::Xh430;

/// An instruction packet as the chain's servos see it.
pub(super) struct Addressed<'a> {
    /// The instruction byte.
    pub(super) instruction: u8,
    /// Its parameters.
    pub(super) params: &'a [u8],
    /// Sent to the broadcast ID.
    pub(super) broadcast: bool,
    /// The servos it is addressed to (every servo on a broadcast), by index.
    pub(super) targets: Vec<usize>,
}

impl Addressed<'_> {
    /// The little-endian u16 at parameter `k`.
    fn u16_at(&self, k: usize) -> Option<u16> {
        self.params
            .get(k..k + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
    }
}

/// Parameters of `(ID, address, length)` blocks, 5 bytes each (Bulk Read, Fast Bulk Read).
fn id_address_length(p: &[u8]) -> Vec<(u8, u16, u16)> {
    p.chunks(5)
        .map(|c| {
            (
                c[0],
                u16::from_le_bytes([c[1], c[2]]),
                u16::from_le_bytes([c[3], c[4]]),
            )
        })
        .collect()
}

impl VirtualChain {
    /// Ping: each addressed servo replies its model number and firmware version.
    pub(super) fn ping(&mut self, to: &Addressed<'_>, units_: &[Xh430]) -> Vec<u8> {
        let mut out = Vec::new();
        for &i in &to.targets {
            let m = table::MODEL_XH430_W350.to_le_bytes();
            out.extend(self.status(i, 0, &[m[0], m[1], table::FIRMWARE], units_));
        }
        out
    }

    /// Read (address, length): the bytes, or the error, where the servo answers reads.
    pub(super) fn read_instruction(&mut self, to: &Addressed<'_>, units_: &[Xh430]) -> Vec<u8> {
        let mut out = Vec::new();
        for &i in &to.targets {
            let reply = match (to.u16_at(0), to.u16_at(2)) {
                (Some(a), Some(l)) if to.params.len() == 4 => self.read(i, a, l),
                _ => Err(err::DATA_LENGTH),
            };
            if self.answers(i, to.instruction, to.broadcast) {
                out.extend(match reply {
                    Ok(d) => self.status(i, 0, &d, units_),
                    Err(e) => self.status(i, e, &[], units_),
                });
            }
        }
        out
    }

    /// Write (address, data): all or nothing ([`VirtualChain::write`]).
    pub(super) fn write_instruction(
        &mut self,
        to: &Addressed<'_>,
        units_: &mut [Xh430],
    ) -> Vec<u8> {
        let mut out = Vec::new();
        let p = to.params;
        for &i in &to.targets {
            let res = match to.u16_at(0) {
                Some(a) if p.len() > 2 => self.write(i, a, &p[2..], units_),
                _ => Err(err::DATA_LENGTH),
            };
            if self.answers(i, to.instruction, to.broadcast) {
                out.extend(self.status(i, res.err().unwrap_or(0), &[], units_));
            }
        }
        out
    }

    /// Reboot: the model restarts, RAM goes back to its defaults, EEPROM (ID, mode, limits)
    /// and the Status Return Level are kept.
    pub(super) fn reboot(&mut self, to: &Addressed<'_>, units_: &mut [Xh430]) -> Vec<u8> {
        let mut out = Vec::new();
        for &i in &to.targets {
            units_[i].reboot();
            let id = self.servos[i].id();
            let level = self.servos[i].get(table::STATUS_RETURN_LEVEL);
            for r in table::registers().filter(|r| !r.eeprom()) {
                self.servos[i].set(r, r.default);
            }
            self.servos[i].set(table::STATUS_RETURN_LEVEL, level);
            self.servos[i].set(table::ID, id as i64);
            self.servos[i].set(table::GOAL_CURRENT, units_[i].goal().current as i64);
            if self.answers(i, to.instruction, to.broadcast) {
                out.extend(self.status(i, 0, &[], units_));
            }
        }
        out
    }

    /// Sync Read (address, length, IDs; broadcast only): one status packet per servo.
    pub(super) fn sync_read(&mut self, to: &Addressed<'_>, units_: &[Xh430]) -> Vec<u8> {
        let mut out = Vec::new();
        let p = to.params;
        match (to.u16_at(0), to.u16_at(2)) {
            (Some(a), Some(l)) if to.broadcast && p.len() >= 4 => {
                for &id in &p[4..] {
                    if let Some(i) = self.index(id) {
                        out.extend(match self.read(i, a, l) {
                            Ok(d) => self.status(i, 0, &d, units_),
                            Err(e) => self.status(i, e, &[], units_),
                        });
                    }
                }
            }
            _ => self.stats.errors += 1,
        }
        out
    }

    /// Fast Sync Read (address, length, IDs; broadcast only): one combined reply
    /// ([`VirtualChain::fast_read`]).
    pub(super) fn fast_sync_read(&mut self, to: &Addressed<'_>, units_: &[Xh430]) -> Vec<u8> {
        let p = to.params;
        match (to.u16_at(0), to.u16_at(2)) {
            (Some(a), Some(l)) if to.broadcast && p.len() > 4 => {
                let reads: Vec<(u8, u16, u16)> = p[4..].iter().map(|&id| (id, a, l)).collect();
                self.fast_read(&reads, to.instruction, units_)
            }
            _ => {
                self.stats.errors += 1;
                Vec::new()
            }
        }
    }

    /// Fast Bulk Read ((ID, address, length) blocks; broadcast only): one combined reply.
    pub(super) fn fast_bulk_read(&mut self, to: &Addressed<'_>, units_: &[Xh430]) -> Vec<u8> {
        let p = to.params;
        if to.broadcast && !p.is_empty() && p.len().is_multiple_of(5) {
            let reads = id_address_length(p);
            self.fast_read(&reads, to.instruction, units_)
        } else {
            self.stats.errors += 1;
            Vec::new()
        }
    }

    /// Sync Write (address, length, then ID and data per servo; broadcast only): no reply.
    pub(super) fn sync_write(&mut self, to: &Addressed<'_>, units_: &mut [Xh430]) -> Vec<u8> {
        let p = to.params;
        match (to.u16_at(0), to.u16_at(2)) {
            (Some(a), Some(l))
                if to.broadcast && l > 0 && (p.len() - 4).is_multiple_of(l as usize + 1) =>
            {
                for chunk in p[4..].chunks(l as usize + 1) {
                    if let Some(i) = self.index(chunk[0])
                        && self.write(i, a, &chunk[1..], units_).is_err()
                    {
                        self.stats.errors += 1;
                    }
                }
            }
            _ => self.stats.errors += 1,
        }
        Vec::new()
    }

    /// Bulk Read ((ID, address, length) blocks; broadcast only): one status packet per servo.
    pub(super) fn bulk_read(&mut self, to: &Addressed<'_>, units_: &[Xh430]) -> Vec<u8> {
        let mut out = Vec::new();
        let p = to.params;
        if to.broadcast && p.len().is_multiple_of(5) {
            for (id, a, l) in id_address_length(p) {
                if let Some(i) = self.index(id) {
                    out.extend(match self.read(i, a, l) {
                        Ok(d) => self.status(i, 0, &d, units_),
                        Err(e) => self.status(i, e, &[], units_),
                    });
                }
            }
        } else {
            self.stats.errors += 1;
        }
        out
    }

    /// Bulk Write ((ID, address, length, data) blocks; broadcast only): no reply; a block
    /// cut short ends it.
    pub(super) fn bulk_write(&mut self, to: &Addressed<'_>, units_: &mut [Xh430]) -> Vec<u8> {
        let p = to.params;
        let mut k = 0;
        while to.broadcast && k + 5 <= p.len() {
            let (id, a, l) = (
                p[k],
                u16::from_le_bytes([p[k + 1], p[k + 2]]),
                u16::from_le_bytes([p[k + 3], p[k + 4]]) as usize,
            );
            let Some(data) = p.get(k + 5..k + 5 + l) else {
                break;
            };
            if let Some(i) = self.index(id)
                && self.write(i, a, data, units_).is_err()
            {
                self.stats.errors += 1;
            }
            k += 5 + l;
        }
        Vec::new()
    }

    /// Any other instruction: an Instruction Error from each servo that answers.
    pub(super) fn unknown(&mut self, to: &Addressed<'_>, units_: &[Xh430]) -> Vec<u8> {
        let mut out = Vec::new();
        for &i in &to.targets {
            if self.answers(i, to.instruction, to.broadcast) {
                out.extend(self.status(i, err::INSTRUCTION, &[], units_));
            }
        }
        out
    }
}
