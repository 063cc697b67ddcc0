//! A virtual XH430 servo chain: answers Protocol 2.0 instruction packets from a control
//! table per servo, and makes the servo models ([`Xh430`]) obey the goal registers.

use super::protocol::{self, BROADCAST, Packet, err, inst};
use super::table::{self, Reg, TABLE_SIZE};
use crate::clock::{RobotClock, WallClock};
use crate::servo::{Goal, OperatingMode, Present, Xh430, units};
use std::sync::Arc;
use std::time::Duration;

/// One virtual servo's control table.
#[derive(Debug, Clone)]
pub struct VirtualServo {
    mem: [u8; TABLE_SIZE],
}

impl VirtualServo {
    fn new(id: u8) -> Self {
        let mut s = Self {
            mem: [0; TABLE_SIZE],
        };
        for r in table::registers() {
            s.set(r, r.default);
        }
        s.set(table::ID, id as i64);
        s
    }

    /// The value of register `r`.
    pub fn get(&self, r: Reg) -> i64 {
        protocol::le_value(&self.mem[r.addr as usize..(r.addr + r.size) as usize])
    }

    fn set(&mut self, r: Reg, v: i64) {
        let b = protocol::le_bytes(v, r.size as usize);
        self.mem[r.addr as usize..(r.addr + r.size) as usize].copy_from_slice(&b);
    }

    /// The servo's ID.
    pub fn id(&self) -> u8 {
        self.mem[table::ID.addr as usize]
    }
}

/// What a bus client did to the chain, for logs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ChainStats {
    /// Instruction packets handled.
    pub packets: u64,
    /// Status packets sent.
    pub replies: u64,
    /// Replies that carried an error.
    pub errors: u64,
    /// Servos stopped by their Bus Watchdog.
    pub watchdog_trips: u64,
}

/// The chain: servo i of `units` has ID `ids[i]`.
#[derive(Debug, Clone)]
pub struct VirtualChain {
    servos: Vec<VirtualServo>,
    /// Traffic and error counters.
    pub stats: ChainStats,
    /// The chain's time (the wall clock, or a test's manual one): Realtime Tick and the Bus
    /// Watchdog.
    clock: Arc<dyn RobotClock>,
    /// When the last instruction packet arrived, on `clock`.
    last_instruction: Duration,
}

/// Bus Watchdog (98) after it has expired.
pub const WATCHDOG_ERROR: i64 = -1;

impl VirtualChain {
    /// Servos with IDs `ids`, on the wall clock; the servo models they drive bring their
    /// own limits and torque basis.
    pub fn new(ids: &[u8]) -> Self {
        Self::with_clock(ids, Arc::new(WallClock::new()))
    }

    /// The same on `clock` (a test's [`crate::clock::ManualClock`]).
    pub fn with_clock(ids: &[u8], clock: Arc<dyn RobotClock>) -> Self {
        Self {
            servos: ids.iter().map(|&id| VirtualServo::new(id)).collect(),
            stats: ChainStats::default(),
            last_instruction: clock.now(),
            clock,
        }
    }

    /// The number of servos.
    pub fn len(&self) -> usize {
        self.servos.len()
    }

    /// Whether the chain has no servo.
    pub fn is_empty(&self) -> bool {
        self.servos.is_empty()
    }

    /// Servo `i` (in ID order as given).
    pub fn servo(&self, i: usize) -> &VirtualServo {
        &self.servos[i]
    }

    /// Copies what the servos report into their present registers.
    pub fn refresh(&mut self, units_: &[Xh430], present: &[Present]) {
        let tick = (self.clock.now().as_millis() % 32768) as i64;
        for (i, s) in self.servos.iter_mut().enumerate() {
            let (u, p) = (&units_[i], &present[i]);
            s.set(table::PRESENT_POSITION, p.position as i64);
            s.set(table::PRESENT_VELOCITY, p.velocity as i64);
            s.set(table::PRESENT_CURRENT, p.current as i64);
            s.set(
                table::PRESENT_PWM,
                (u.duty() * units::PWM_FULL).round() as i64,
            );
            s.set(
                table::PRESENT_INPUT_VOLTAGE,
                (u.params.actuator.electrics.supply_voltage_v * 10.0).round() as i64,
            );
            s.set(table::HARDWARE_ERROR_STATUS, u.hardware_error() as i64);
            s.set(table::TORQUE_ENABLE, u.torque_enabled() as i64);
            s.set(table::MOVING, (p.velocity != 0) as i64);
            s.set(table::REALTIME_TICK, tick);
        }
    }

    /// Bus Watchdog (98): a servo with torque on and the watchdog set (1–127, 20 ms units)
    /// stops when no instruction packet has arrived for longer than that: it holds its
    /// present position (goal position := present position), the goal registers become
    /// read-only (Access Error) and the register reads −1, until 0 is written. Torque stays
    /// on, as on the XH430 (e-manual, "Bus Watchdog"). Checked at every refresh and before
    /// every packet.
    pub fn watchdog(&mut self, units_: &mut [Xh430]) {
        let gap_ms = (self.clock.now().saturating_sub(self.last_instruction)).as_secs_f64() * 1e3;
        for (i, s) in self.servos.iter_mut().enumerate() {
            let wd = s.get(table::BUS_WATCHDOG);
            if wd > 0 && units_[i].torque_enabled() && gap_ms > 20.0 * wd as f64 {
                let hold = s.get(table::PRESENT_POSITION);
                let current = units_[i].goal().current;
                units_[i].set_goal(Goal {
                    position: hold as i32,
                    current,
                });
                s.set(table::GOAL_POSITION, hold);
                s.set(table::BUS_WATCHDOG, WATCHDOG_ERROR);
                self.stats.watchdog_trips += 1;
            }
        }
    }

    /// How many servos are stopped by their Bus Watchdog now.
    pub fn watchdog_errors(&self) -> usize {
        self.servos
            .iter()
            .filter(|s| s.get(table::BUS_WATCHDOG) == WATCHDOG_ERROR)
            .count()
    }

    fn index(&self, id: u8) -> Option<usize> {
        self.servos.iter().position(|s| s.id() == id)
    }

    fn status(&self, i: usize, error: u8, params: &[u8], units_: &[Xh430]) -> Vec<u8> {
        let alert = if units_[i].alert() { err::ALERT } else { 0 };
        protocol::status(self.servos[i].id(), error | alert, params)
    }

    /// Whether servo i answers this instruction (Status Return Level; broadcasts).
    fn answers(&self, i: usize, instruction: u8, broadcast: bool) -> bool {
        let level = self.servos[i].get(table::STATUS_RETURN_LEVEL);
        match instruction {
            inst::PING => true,
            inst::READ
            | inst::SYNC_READ
            | inst::BULK_READ
            | inst::FAST_SYNC_READ
            | inst::FAST_BULK_READ => level >= 1 && (!broadcast || instruction != inst::READ),
            _ => !broadcast && level >= 2,
        }
    }

    /// Where the byte at `addr` of servo i lives: an Indirect Data byte stands for the byte
    /// at its Indirect Address (one level: an Indirect Address that points at Indirect Data
    /// reaches that byte itself); every other byte is itself.
    fn resolve(&self, i: usize, addr: u16) -> usize {
        match table::indirect_data_index(addr) {
            Some(k) => self.servos[i].get(table::indirect_address(k)) as u16 as usize,
            None => addr as usize,
        }
    }

    /// Reads `len` bytes at `addr` of servo i (through the indirect registers).
    fn read(&self, i: usize, addr: u16, len: u16) -> Result<Vec<u8>, u8> {
        let end = addr as usize + len as usize;
        if len == 0 || end > TABLE_SIZE {
            return Err(err::DATA_RANGE);
        }
        let mem = &self.servos[i].mem;
        Ok((addr..addr + len)
            .map(|a| mem[self.resolve(i, a).min(TABLE_SIZE - 1)])
            .collect())
    }

    /// Writes `data` at `addr` of servo i (through the indirect registers) and applies it
    /// to its model. All or nothing: the bytes land only when every register they reach may
    /// take them (writable, EEPROM only with torque off, goals not while the Bus Watchdog has
    /// stopped the servo, a supported Operating Mode, Indirect Addresses within 64–661).
    fn write(&mut self, i: usize, addr: u16, data: &[u8], units_: &mut [Xh430]) -> Result<(), u8> {
        let end = addr as usize + data.len();
        if data.is_empty() || end > TABLE_SIZE {
            return Err(err::DATA_RANGE);
        }
        let torque_on = units_[i].torque_enabled();
        let targets: Vec<usize> = (addr..end as u16).map(|a| self.resolve(i, a)).collect();
        if targets.iter().any(|&t| t >= TABLE_SIZE) {
            return Err(err::DATA_RANGE);
        }
        let mut regs: Vec<Reg> = Vec::new();
        for &t in &targets {
            for r in table::overlapping(t as u16, 1) {
                if !regs.contains(&r) {
                    regs.push(r);
                }
            }
        }
        let watchdog_error = self.servos[i].get(table::BUS_WATCHDOG) == WATCHDOG_ERROR;
        for r in &regs {
            if !r.writable || (r.eeprom() && torque_on) {
                return Err(err::ACCESS);
            }
            let goal = [
                table::GOAL_PWM,
                table::GOAL_CURRENT,
                table::GOAL_VELOCITY,
                table::GOAL_POSITION,
            ];
            if watchdog_error && goal.contains(r) {
                return Err(err::ACCESS);
            }
        }
        // The table as it would be, checked before it is taken.
        let mut staged = self.servos[i].clone();
        for (&t, &b) in targets.iter().zip(data) {
            staged.mem[t] = b;
        }
        if regs.contains(&table::OPERATING_MODE)
            && !matches!(staged.get(table::OPERATING_MODE), 3 | 5)
        {
            return Err(err::DATA_RANGE);
        }
        for k in 1..=table::INDIRECT_COUNT {
            let r = table::indirect_address(k);
            if regs.contains(&r) && !table::INDIRECT_TARGETS.contains(&(staged.get(r) as u16)) {
                return Err(err::DATA_RANGE);
            }
        }
        self.servos[i] = staged;
        for r in regs {
            self.apply(i, r, units_);
        }
        Ok(())
    }

    /// The side effects of a written register on the servo model.
    fn apply(&mut self, i: usize, r: Reg, units_: &mut [Xh430]) {
        let s = &mut self.servos[i];
        let u = &mut units_[i];
        match r.addr {
            a if a == table::TORQUE_ENABLE.addr => {
                u.set_torque_enabled(s.get(r) != 0);
                let on = u.torque_enabled() as i64;
                s.set(r, on);
            }
            a if a == table::OPERATING_MODE.addr => {
                let mode = if s.get(r) == 3 {
                    OperatingMode::Position
                } else {
                    OperatingMode::CurrentBasedPosition
                };
                let _ = u.set_mode(mode);
                // As on the real servo: Goal Current goes to the Current Limit.
                s.set(table::GOAL_CURRENT, u.goal().current as i64);
            }
            a if a == table::GOAL_POSITION.addr || a == table::GOAL_CURRENT.addr => {
                u.set_goal(Goal {
                    position: s.get(table::GOAL_POSITION) as i32,
                    current: s.get(table::GOAL_CURRENT) as i32,
                });
                s.set(table::GOAL_CURRENT, u.goal().current as i64);
            }
            a if a == table::POSITION_P_GAIN.addr || a == table::POSITION_D_GAIN.addr => {
                u.set_gain_registers(
                    s.get(table::POSITION_P_GAIN) as u16,
                    s.get(table::POSITION_D_GAIN) as u16,
                );
            }
            _ => {}
        }
    }

    /// The combined reply of a Fast Sync Read or Fast Bulk Read of `reads` (ID, address,
    /// length, in the instruction's order; [`protocol::fast_status`]). Each servo adds its
    /// block after the one before it; at the first ID that is not in the chain, or whose
    /// Status Return Level forbids a reply, the chain breaks and the bytes stop there. A
    /// servo whose read fails (an address past the table) sends its error with zeros for the
    /// data, so the others' blocks stay where the client looks for them. A reply longer than
    /// a packet can be (LEN over 4096) is not sent.
    fn fast_read(
        &mut self,
        reads: &[(u8, u16, u16)],
        instruction: u8,
        units_: &[Xh430],
    ) -> Vec<u8> {
        let lens: Vec<usize> = reads.iter().map(|r| r.2 as usize).collect();
        if 1 + lens.iter().map(|l| l + 4).sum::<usize>() > protocol::MAX_LEN as usize {
            self.stats.errors += 1;
            return Vec::new();
        }
        let mut blocks = Vec::with_capacity(reads.len());
        for &(id, a, l) in reads {
            let Some(i) = self.index(id) else {
                break;
            };
            if !self.answers(i, instruction, true) {
                break;
            }
            let alert = if units_[i].alert() { err::ALERT } else { 0 };
            let (error, data) = match self.read(i, a, l) {
                Ok(d) => (alert, d),
                Err(e) => (e | alert, vec![0; l as usize]),
            };
            blocks.push(protocol::FastBlock { error, id, data });
        }
        protocol::fast_status(&lens, &blocks)
    }

    /// Handles one instruction packet; returns the bytes to send back (none, one or several
    /// status packets).
    pub fn handle(&mut self, pkt: &Packet, units_: &mut [Xh430]) -> Vec<u8> {
        self.stats.packets += 1;
        if pkt.is_status() {
            return Vec::new();
        }
        self.watchdog(units_);
        self.last_instruction = self.clock.now();
        let broadcast = pkt.id == BROADCAST;
        let targets: Vec<usize> = if broadcast {
            (0..self.servos.len()).collect()
        } else {
            self.index(pkt.id).into_iter().collect()
        };
        let mut out = Vec::new();
        let p = &pkt.params;
        let u16_at = |k: usize| p.get(k..k + 2).map(|b| u16::from_le_bytes([b[0], b[1]]));
        match pkt.instruction {
            inst::PING => {
                for i in targets {
                    let m = table::MODEL_XH430_W350.to_le_bytes();
                    out.extend(self.status(i, 0, &[m[0], m[1], table::FIRMWARE], units_));
                }
            }
            inst::READ => {
                for i in targets {
                    let reply = match (u16_at(0), u16_at(2)) {
                        (Some(a), Some(l)) if p.len() == 4 => self.read(i, a, l),
                        _ => Err(err::DATA_LENGTH),
                    };
                    if self.answers(i, pkt.instruction, broadcast) {
                        out.extend(match reply {
                            Ok(d) => self.status(i, 0, &d, units_),
                            Err(e) => self.status(i, e, &[], units_),
                        });
                    }
                }
            }
            inst::WRITE => {
                for i in targets {
                    let res = match u16_at(0) {
                        Some(a) if p.len() > 2 => self.write(i, a, &p[2..], units_),
                        _ => Err(err::DATA_LENGTH),
                    };
                    if self.answers(i, pkt.instruction, broadcast) {
                        out.extend(self.status(i, res.err().unwrap_or(0), &[], units_));
                    }
                }
            }
            inst::REBOOT => {
                for i in targets {
                    units_[i].reboot();
                    let id = self.servos[i].id();
                    let level = self.servos[i].get(table::STATUS_RETURN_LEVEL);
                    // RAM is reset; EEPROM (ID, mode, limits) is kept.
                    for r in table::registers().filter(|r| !r.eeprom()) {
                        self.servos[i].set(r, r.default);
                    }
                    self.servos[i].set(table::STATUS_RETURN_LEVEL, level);
                    self.servos[i].set(table::ID, id as i64);
                    self.servos[i].set(table::GOAL_CURRENT, units_[i].goal().current as i64);
                    if self.answers(i, pkt.instruction, broadcast) {
                        out.extend(self.status(i, 0, &[], units_));
                    }
                }
            }
            inst::SYNC_READ => match (u16_at(0), u16_at(2)) {
                (Some(a), Some(l)) if broadcast && p.len() >= 4 => {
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
            },
            inst::FAST_SYNC_READ => match (u16_at(0), u16_at(2)) {
                (Some(a), Some(l)) if broadcast && p.len() > 4 => {
                    let reads: Vec<(u8, u16, u16)> = p[4..].iter().map(|&id| (id, a, l)).collect();
                    out.extend(self.fast_read(&reads, pkt.instruction, units_));
                }
                _ => self.stats.errors += 1,
            },
            inst::FAST_BULK_READ => {
                if broadcast && !p.is_empty() && p.len().is_multiple_of(5) {
                    let reads: Vec<(u8, u16, u16)> = p
                        .chunks(5)
                        .map(|c| {
                            (
                                c[0],
                                u16::from_le_bytes([c[1], c[2]]),
                                u16::from_le_bytes([c[3], c[4]]),
                            )
                        })
                        .collect();
                    out.extend(self.fast_read(&reads, pkt.instruction, units_));
                } else {
                    self.stats.errors += 1;
                }
            }
            inst::SYNC_WRITE => match (u16_at(0), u16_at(2)) {
                (Some(a), Some(l))
                    if broadcast && l > 0 && (p.len() - 4).is_multiple_of(l as usize + 1) =>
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
            },
            inst::BULK_READ => {
                if broadcast && p.len().is_multiple_of(5) {
                    for c in p.chunks(5) {
                        let (a, l) = (
                            u16::from_le_bytes([c[1], c[2]]),
                            u16::from_le_bytes([c[3], c[4]]),
                        );
                        if let Some(i) = self.index(c[0]) {
                            out.extend(match self.read(i, a, l) {
                                Ok(d) => self.status(i, 0, &d, units_),
                                Err(e) => self.status(i, e, &[], units_),
                            });
                        }
                    }
                } else {
                    self.stats.errors += 1;
                }
            }
            inst::BULK_WRITE => {
                let mut k = 0;
                while broadcast && k + 5 <= p.len() {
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
            }
            _ => {
                for i in targets {
                    if self.answers(i, pkt.instruction, broadcast) {
                        out.extend(self.status(i, err::INSTRUCTION, &[], units_));
                    }
                }
            }
        }
        if !out.is_empty() {
            self.stats.replies += 1;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use std::time::Duration;

    fn chain(n: usize) -> (VirtualChain, Vec<Xh430>) {
        let scene = Scene::paper();
        let ids: Vec<u8> = (1..=n as u8).collect();
        (
            VirtualChain::new(&ids),
            (0..n).map(|_| Xh430::new(scene.xh430_params())).collect(),
        )
    }

    fn ask(c: &mut VirtualChain, u: &mut [Xh430], bytes: Vec<u8>) -> Vec<Packet> {
        let mut p = protocol::Parser::new();
        p.feed(&bytes);
        let pkt = p.next_packet().unwrap();
        let reply = c.handle(&pkt, u);
        let mut r = protocol::Parser::new();
        r.feed(&reply);
        std::iter::from_fn(|| r.next_packet()).collect()
    }

    #[test]
    fn ping_read_write_and_access_rules() {
        let (mut c, mut u) = chain(3);
        let r = ask(&mut c, &mut u, protocol::instruction(2, inst::PING, &[]));
        assert_eq!(r.len(), 1);
        assert_eq!(
            (r[0].id, protocol::le_unsigned(&r[0].params[..2])),
            (2, 1000)
        );
        // Broadcast ping: everyone answers.
        assert_eq!(
            ask(
                &mut c,
                &mut u,
                protocol::instruction(BROADCAST, inst::PING, &[])
            )
            .len(),
            3
        );
        // Unknown ID: silence.
        assert!(ask(&mut c, &mut u, protocol::instruction(9, inst::PING, &[])).is_empty());
        // Mode 5, then torque on; then EEPROM is locked.
        let r = ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[11, 0, 5]),
        );
        assert_eq!(r[0].error, 0);
        assert_eq!(u[0].mode(), OperatingMode::CurrentBasedPosition);
        ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[64, 0, 1]),
        );
        assert!(u[0].torque_enabled());
        let r = ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[11, 0, 3]),
        );
        assert_eq!(r[0].error, err::ACCESS);
        // Read-only registers refuse writes; out-of-table reads are a range error.
        assert_eq!(
            ask(
                &mut c,
                &mut u,
                protocol::instruction(1, inst::WRITE, &[132, 0, 1, 0, 0, 0])
            )[0]
            .error,
            err::ACCESS
        );
        assert_eq!(
            ask(
                &mut c,
                &mut u,
                protocol::instruction(1, inst::READ, &[0x8A, 0x02, 20, 0])
            )[0]
            .error,
            err::DATA_RANGE
        );
        // Unsupported modes are a range error.
        assert_eq!(
            ask(
                &mut c,
                &mut u,
                protocol::instruction(2, inst::WRITE, &[11, 0, 16])
            )[0]
            .error,
            err::DATA_RANGE
        );
        // Goal registers reach the model.
        ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[102, 0, 100, 0]),
        );
        ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[116, 0, 0x00, 0x0A, 0, 0]),
        );
        assert_eq!(
            u[0].goal(),
            Goal {
                position: 2560,
                current: 100
            }
        );
        let r = ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::READ, &[116, 0, 4, 0]),
        );
        assert_eq!(protocol::le_value(&r[0].params), 2560);
    }

    #[test]
    fn the_bus_watchdog_stops_a_servo_whose_controller_went_quiet() {
        let (_, mut u) = chain(1);
        let clock = crate::clock::ManualClock::new();
        let mut c = VirtualChain::with_clock(&[1], Arc::new(clock.clone()));
        let present = vec![Present {
            position: 3000,
            ..Present::default()
        }];
        c.refresh(&u, &present);
        let write = |c: &mut VirtualChain, u: &mut [Xh430], p: &[u8]| {
            ask(c, u, protocol::instruction(1, inst::WRITE, p))[0].error
        };
        assert_eq!(write(&mut c, &mut u, &[116, 0, 0x00, 0x08, 0, 0]), 0); // goal 2048
        assert_eq!(write(&mut c, &mut u, &[98, 0, 5]), 0); // 100 ms
        // Torque off: the watchdog does not watch.
        clock.advance(Duration::from_millis(150));
        c.watchdog(&mut u);
        assert_eq!(c.watchdog_errors(), 0);
        assert_eq!(write(&mut c, &mut u, &[64, 0, 1]), 0);
        // Packets every 10 ms keep it quiet, and so does a gap of exactly 100 ms...
        for _ in 0..6 {
            clock.advance(Duration::from_millis(10));
            c.watchdog(&mut u);
            ask(&mut c, &mut u, protocol::instruction(1, inst::PING, &[]));
        }
        clock.advance(Duration::from_millis(100));
        c.watchdog(&mut u);
        assert_eq!(c.watchdog_errors(), 0);
        // ...a millisecond more of silence stops it: it holds where it is, torque on, goals
        // read-only, 98 reads −1.
        clock.advance(Duration::from_millis(1));
        c.watchdog(&mut u);
        assert_eq!(c.watchdog_errors(), 1);
        assert_eq!(c.stats.watchdog_trips, 1);
        assert!(u[0].torque_enabled());
        assert_eq!(u[0].goal().position, 3000);
        let r = ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::READ, &[98, 0, 1, 0]),
        );
        assert_eq!(r[0].params, vec![0xFF]);
        assert_eq!(
            write(&mut c, &mut u, &[116, 0, 0x00, 0x08, 0, 0]),
            err::ACCESS
        );
        assert_eq!(u[0].goal().position, 3000);
        // Writing 0 clears it; goals are accepted again; torque off still works throughout.
        assert_eq!(write(&mut c, &mut u, &[98, 0, 0]), 0);
        assert_eq!(write(&mut c, &mut u, &[116, 0, 0x00, 0x08, 0, 0]), 0);
        assert_eq!(u[0].goal().position, 2048);
        assert_eq!(write(&mut c, &mut u, &[64, 0, 0]), 0);
        assert!(!u[0].torque_enabled());
    }

    #[test]
    fn sync_read_write_and_the_alert_bit() {
        let (mut c, mut u) = chain(2);
        let present = vec![
            Present {
                position: 1000,
                velocity: -5,
                current: 77,
                hardware_error: 0,
            },
            Present {
                position: 3000,
                velocity: 5,
                current: -77,
                hardware_error: 0,
            },
        ];
        c.refresh(&u, &present);
        let r = ask(
            &mut c,
            &mut u,
            protocol::instruction(BROADCAST, inst::SYNC_READ, &[126, 0, 10, 0, 2, 1]),
        );
        assert_eq!(
            r.iter().map(|p| p.id).collect::<Vec<_>>(),
            vec![2, 1],
            "in the order asked"
        );
        assert_eq!(protocol::le_value(&r[0].params[0..2]), -77);
        assert_eq!(protocol::le_value(&r[0].params[6..10]), 3000);
        // Sync write goal positions: no reply.
        let r = ask(
            &mut c,
            &mut u,
            protocol::instruction(
                BROADCAST,
                inst::SYNC_WRITE,
                &[116, 0, 4, 0, 1, 0x96, 0, 0, 0, 2, 0xAA, 0, 0, 0],
            ),
        );
        assert!(r.is_empty());
        assert_eq!((u[0].goal().position, u[1].goal().position), (150, 170));
        // Overload: the Alert bit on every status until a reboot.
        ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[64, 0, 1]),
        );
        ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[116, 0, 0x00, 0x0C, 0, 0]),
        );
        for _ in 0..1200 {
            u[0].update(0.0, 0.0, 0.001);
        }
        assert!(u[0].alert());
        let r = ask(&mut c, &mut u, protocol::instruction(1, inst::PING, &[]));
        assert_eq!(r[0].error & err::ALERT, err::ALERT);
        c.refresh(&u, &present);
        let r = ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::READ, &[70, 0, 1, 0]),
        );
        assert_eq!(r[0].params, vec![0x20]);
        ask(&mut c, &mut u, protocol::instruction(1, inst::REBOOT, &[]));
        assert!(!u[0].alert() && !u[0].torque_enabled());
        assert_eq!(
            ask(&mut c, &mut u, protocol::instruction(1, inst::PING, &[]))[0].error,
            0
        );
    }

    /// WRITE `data` at `addr` of servo `id`: the status's error byte.
    fn write_at(c: &mut VirtualChain, u: &mut [Xh430], id: u8, addr: u16, data: &[u8]) -> u8 {
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(data);
        ask(c, u, protocol::instruction(id, inst::WRITE, &p))[0].error
    }

    /// READ `len` bytes at `addr` of servo `id`.
    fn read_at(c: &mut VirtualChain, u: &mut [Xh430], id: u8, addr: u16, len: u16) -> Packet {
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(&len.to_le_bytes());
        ask(c, u, protocol::instruction(id, inst::READ, &p)).remove(0)
    }

    #[test]
    fn indirect_registers_read_and_write_what_they_point_at() {
        let (mut c, mut u) = chain(1);
        c.refresh(
            &u,
            &[Present {
                position: 0x0102_0304,
                velocity: 0,
                current: -3,
                hardware_error: 0,
            }],
        );
        // Indirect Address 1-4 → Present Position (132-135), 5-6 → Present Current (126-127),
        // as dynamixel_hardware_interface sets them up (2 bytes per address, little-endian).
        let mut addrs = Vec::new();
        for a in [132u16, 133, 134, 135, 126, 127] {
            addrs.extend_from_slice(&a.to_le_bytes());
        }
        assert_eq!(write_at(&mut c, &mut u, 1, 168, &addrs), 0);
        let r = read_at(&mut c, &mut u, 1, 224, 6);
        assert_eq!(r.params, vec![0x04, 0x03, 0x02, 0x01, 0xFD, 0xFF]);
        // The second bank: Indirect Address 29-32 → Goal Position, 33 → Torque Enable.
        let mut addrs = Vec::new();
        for a in [116u16, 117, 118, 119, 64] {
            addrs.extend_from_slice(&a.to_le_bytes());
        }
        assert_eq!(write_at(&mut c, &mut u, 1, 578, &addrs), 0);
        // One write through Indirect Data 29-33: goal 2560 and torque on, as one packet.
        assert_eq!(write_at(&mut c, &mut u, 1, 634, &[0x00, 0x0A, 0, 0, 1]), 0);
        assert_eq!(u[0].goal().position, 2560);
        assert!(u[0].torque_enabled());
        assert_eq!(c.servo(0).get(table::GOAL_POSITION), 2560);
        assert_eq!(
            read_at(&mut c, &mut u, 1, 634, 5).params,
            vec![0x00, 0x0A, 0, 0, 1]
        );
        // What the target refuses, its indirect data refuses: Present Position is read-only.
        assert_eq!(write_at(&mut c, &mut u, 1, 224, &[9]), err::ACCESS);
        // An Indirect Address outside 64-661 is a range error, and nothing is written.
        assert_eq!(write_at(&mut c, &mut u, 1, 170, &[10, 0]), err::DATA_RANGE);
        assert_eq!(
            write_at(&mut c, &mut u, 1, 170, &[0x96, 0x02]),
            err::DATA_RANGE
        );
        assert_eq!(c.servo(0).get(table::indirect_address(2)), 133);
        // Out of the table (661 is the last address).
        assert_eq!(read_at(&mut c, &mut u, 1, 660, 2).error, 0);
        assert_eq!(read_at(&mut c, &mut u, 1, 661, 2).error, err::DATA_RANGE);
        // A reboot resets the indirect addresses (RAM) to their initial values.
        ask(&mut c, &mut u, protocol::instruction(1, inst::REBOOT, &[]));
        assert_eq!(c.servo(0).get(table::indirect_address(1)), 224);
        assert_eq!(c.servo(0).get(table::indirect_address(29)), 634);
    }

    #[test]
    fn fast_sync_and_bulk_reads_answer_in_one_packet() {
        let (mut c, mut u) = chain(3);
        let present: Vec<Present> = [166, 2079, 1023]
            .iter()
            .map(|&position| Present {
                position,
                ..Default::default()
            })
            .collect();
        c.refresh(&u, &present);
        // The e-manual's example on IDs 1-3 (it uses 3, 7, 4): asked 3, 1, 2.
        let ask_bytes = |c: &mut VirtualChain, u: &mut [Xh430], ins: u8, p: &[u8]| -> Vec<u8> {
            let mut parser = protocol::Parser::new();
            parser.feed(&protocol::instruction(BROADCAST, ins, p));
            let pkt = parser.next_packet().unwrap();
            c.handle(&pkt, u)
        };
        let bytes = ask_bytes(
            &mut c,
            &mut u,
            inst::FAST_SYNC_READ,
            &[132, 0, 4, 0, 3, 1, 2],
        );
        let block = |id: u8, v: u32| protocol::FastBlock {
            error: 0,
            id,
            data: v.to_le_bytes().to_vec(),
        };
        assert_eq!(
            bytes,
            protocol::fast_status(&[4, 4, 4], &[block(3, 1023), block(1, 166), block(2, 2079)])
        );
        // 24 servos × 10 bytes, the drive's reading: one packet of 7 + 1 + 24 × 14 + ... bytes
        // = 8 + 337 - 1 = 344, against 24 × 21 = 504 for the Sync Read.
        let (mut c24, mut u24) = chain(24);
        let mut p = vec![126, 0, 10, 0];
        p.extend(1..=24u8);
        assert_eq!(
            ask_bytes(&mut c24, &mut u24, inst::FAST_SYNC_READ, &p).len(),
            344
        );
        assert_eq!(
            ask_bytes(&mut c24, &mut u24, inst::SYNC_READ, &p).len(),
            24 * 21
        );
        // An ID not in the chain breaks it: the bytes stop after the servos before it.
        let bytes = ask_bytes(
            &mut c,
            &mut u,
            inst::FAST_SYNC_READ,
            &[132, 0, 4, 0, 1, 9, 2],
        );
        assert_eq!(bytes.len(), 8 + 8);
        let mut parser = protocol::Parser::new();
        parser.feed(&bytes);
        assert!(parser.next_packet().is_none());
        // Fast Bulk Read: a range of its own from each.
        let bytes = ask_bytes(
            &mut c,
            &mut u,
            inst::FAST_BULK_READ,
            &[2, 132, 0, 4, 0, 1, 64, 0, 1, 0, 3, 7, 0, 1, 0],
        );
        assert_eq!(
            bytes,
            protocol::fast_status(
                &[4, 1, 1],
                &[
                    block(2, 2079),
                    protocol::FastBlock {
                        error: 0,
                        id: 1,
                        data: vec![0]
                    },
                    protocol::FastBlock {
                        error: 0,
                        id: 3,
                        data: vec![3]
                    },
                ]
            )
        );
        // A read past the table: that servo's error, zeros for its data, the rest intact.
        let bytes = ask_bytes(
            &mut c,
            &mut u,
            inst::FAST_BULK_READ,
            &[1, 0x94, 0x02, 4, 0, 2, 7, 0, 1, 0],
        );
        let mut parser = protocol::Parser::new();
        parser.feed(&bytes);
        let blocks = protocol::fast_blocks(&parser.next_packet().unwrap(), &[4, 1]).unwrap();
        assert_eq!(blocks[0].error, err::DATA_RANGE);
        assert_eq!(
            blocks[1],
            protocol::FastBlock {
                error: 0,
                id: 2,
                data: vec![2]
            }
        );
        // Status Return Level 0 (ping only): no reply.
        for id in 1..=3 {
            ask(
                &mut c,
                &mut u,
                protocol::instruction(id, inst::WRITE, &[68, 0, 0]),
            );
        }
        assert!(ask_bytes(&mut c, &mut u, inst::FAST_SYNC_READ, &[132, 0, 4, 0, 1]).is_empty());
    }

    #[test]
    fn gains_written_as_registers_reach_the_model() {
        let (mut c, mut u) = chain(1);
        ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[84, 0, 0x84, 0x03]),
        );
        // On the model's own basis: its k_t, 15 V and R give 21.68 N·m/rad for 900.
        let e = u[0].params.actuator.electrics;
        let basis = units::TorqueBasis::new(u[0].params.kt, e.supply_voltage_v, e.resistance_ohm);
        assert!((u[0].params.kp - basis.kp_to_si(900)).abs() < 1e-12);
        assert!(
            (u[0].params.kp_position_mode - 21.6824).abs() < 1e-3,
            "{:?}",
            u[0].params
        );
    }

    #[test]
    fn an_xl330_reads_its_p_gain_on_its_own_divisor() {
        // BAM's XL330: KPP = register / 256 (the XH430's e-manual: / 128). 400 at 7.4 V with
        // BAM's m1 k_t 0.6 and R 2.4 Ω: 400/256 · (0.6·7.4/2.4)/885 · 4096/2π = 2.1293 N·m/rad.
        let mut scene = Scene::paper();
        scene.servo.family = crate::scene::Family::Xl330M288;
        scene.servo.torque_constant_nm_per_a = 0.6;
        scene.servo.resistance_ohm = 2.4;
        scene.servo.supply_voltage_v = 7.4;
        let mut c = VirtualChain::new(&[1]);
        let mut u = vec![Xh430::new(scene.xh430_params())];
        ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[84, 0, 0x90, 0x01]),
        );
        let want =
            400.0 / 256.0 * (0.6 * 7.4 / 2.4) / 885.0 * 4096.0 / (2.0 * std::f64::consts::PI);
        assert!((u[0].params.kp_position_mode - want).abs() < 1e-9);
        assert!((want - 2.1293).abs() < 1e-4, "{want}");
    }
}
