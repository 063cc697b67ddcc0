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
    tau_max: f64,
}

impl VirtualServo {
    fn new(id: u8, tau_max: f64) -> Self {
        let mut s = Self {
            mem: [0; TABLE_SIZE],
            tau_max,
        };
        for r in table::ALL {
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
    /// Servos with IDs `ids` and a torque limit `tau_max` (N·m), on the wall clock.
    pub fn new(ids: &[u8], tau_max: f64) -> Self {
        Self::with_clock(ids, tau_max, Arc::new(WallClock::new()))
    }

    /// The same on `clock` (a test's [`crate::clock::ManualClock`]).
    pub fn with_clock(ids: &[u8], tau_max: f64, clock: Arc<dyn RobotClock>) -> Self {
        Self {
            servos: ids
                .iter()
                .map(|&id| VirtualServo::new(id, tau_max))
                .collect(),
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
            inst::READ | inst::SYNC_READ | inst::BULK_READ => {
                level >= 1 && (!broadcast || instruction != inst::READ)
            }
            _ => !broadcast && level >= 2,
        }
    }

    /// Reads `len` bytes at `addr` of servo i.
    fn read(&self, i: usize, addr: u16, len: u16) -> Result<Vec<u8>, u8> {
        let end = addr as usize + len as usize;
        if len == 0 || end > TABLE_SIZE {
            return Err(err::DATA_RANGE);
        }
        Ok(self.servos[i].mem[addr as usize..end].to_vec())
    }

    /// Writes `data` at `addr` of servo i and applies it to its model.
    fn write(&mut self, i: usize, addr: u16, data: &[u8], units_: &mut [Xh430]) -> Result<(), u8> {
        let end = addr as usize + data.len();
        if data.is_empty() || end > TABLE_SIZE {
            return Err(err::DATA_RANGE);
        }
        let torque_on = units_[i].torque_enabled();
        let regs: Vec<Reg> = table::overlapping(addr, data.len() as u16).collect();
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
        if regs.contains(&table::OPERATING_MODE) {
            let off = (table::OPERATING_MODE.addr - addr) as usize;
            if !matches!(data.get(off), Some(3) | Some(5)) {
                return Err(err::DATA_RANGE);
            }
        }
        self.servos[i].mem[addr as usize..end].copy_from_slice(data);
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
                let kp = units::kp_register_to_si(s.get(table::POSITION_P_GAIN) as u16, s.tau_max);
                let kd = units::kd_register_to_si(s.get(table::POSITION_D_GAIN) as u16, s.tau_max);
                u.params.kp = kp;
                u.params.kp_position_mode = kp;
                u.params.kd = kd;
                u.params.kd_position_mode = kd;
            }
            _ => {}
        }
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
                    for r in table::ALL.iter().filter(|r| !r.eeprom()) {
                        self.servos[i].set(*r, r.default);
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
            VirtualChain::new(&ids, 4.8),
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
                protocol::instruction(1, inst::READ, &[140, 0, 20, 0])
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
        let mut c = VirtualChain::with_clock(&[1], 4.8, Arc::new(clock.clone()));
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

    #[test]
    fn gains_written_as_registers_reach_the_model() {
        let (mut c, mut u) = chain(1);
        ask(
            &mut c,
            &mut u,
            protocol::instruction(1, inst::WRITE, &[84, 0, 0x84, 0x03]),
        );
        assert!((u[0].params.kp - units::kp_register_to_si(900, 4.8)).abs() < 1e-12);
    }
}
