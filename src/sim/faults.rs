//! Faults the virtual bus injects on demand (`pipesnake virtual-bus --faults SPEC`): lost,
//! corrupted and late replies, a servo that stops answering, an overload, a port that
//! vanishes. Times count from the first instruction packet a client sends, so a fault lands
//! the same number of seconds into a drive however long the client took to start.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

/// A bad `--faults` item, named.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--faults {item}: {why}")]
pub struct FaultsError {
    /// The item at fault, as given.
    pub item: String,
    /// What is wrong with it.
    pub why: String,
}

/// The faults to inject.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Probability that a status packet is lost (`drop=P`).
    pub drop: f64,
    /// Probability that a status packet arrives with one byte changed, so its CRC fails
    /// (`corrupt=P`).
    pub corrupt: f64,
    /// Every status packet is sent this much late (`delay-ms=D`; the bus serves each physics
    /// step, so to the step: 1 ms at 1 kHz).
    pub delay: Duration,
    /// Servos whose replies stop at a time (`silent-id=ID@T`): its wire is cut; it still
    /// obeys what it hears, but never answers again.
    pub silent: Vec<(u8, Duration)>,
    /// Servos that latch an overload at a time (`overload=ID@T`): Hardware Error Status bit 5,
    /// torque off, the Alert bit in every status from then on, as the firmware does.
    pub overload: Vec<(u8, Duration)>,
    /// The port vanishes at this time (`unplug@T`): the pseudo-terminal closes, as a USB
    /// adapter pulled out.
    pub unplug: Option<Duration>,
}

/// The syntax, for `--help` and errors.
pub const SYNTAX: &str = "drop=P,corrupt=P,delay-ms=D,silent-id=ID@T,overload=ID@T,unplug@T \
     (P a probability 0-1, D 0-1000 ms, T seconds after the first instruction, e.g. 10 or 10s)";

fn seconds(item: &str, text: &str) -> Result<Duration, FaultsError> {
    let bad = |why: &str| FaultsError {
        item: item.into(),
        why: why.into(),
    };
    let t = text.trim();
    let t = t.strip_suffix('s').unwrap_or(t);
    let v: f64 = t
        .parse()
        .map_err(|_| bad("the time must be seconds, e.g. 10 or 10s"))?;
    if !v.is_finite() || !(0.0..=86_400.0).contains(&v) {
        return Err(bad("the time must be 0 to 86400 s"));
    }
    Ok(Duration::from_secs_f64(v))
}

fn at(item: &str, text: &str) -> Result<(u8, Duration), FaultsError> {
    let bad = |why: &str| FaultsError {
        item: item.into(),
        why: why.into(),
    };
    let (id, t) = text
        .split_once('@')
        .ok_or_else(|| bad("expected ID@T, e.g. 7@10s"))?;
    let id: u8 = id
        .trim()
        .parse()
        .map_err(|_| bad("the servo ID must be 0-252"))?;
    if id > 252 {
        return Err(bad("the servo ID must be 0-252"));
    }
    Ok((id, seconds(item, t)?))
}

impl Faults {
    /// Parses `SPEC` ([`SYNTAX`]); an empty spec injects nothing.
    pub fn parse(spec: &str) -> Result<Self, FaultsError> {
        let mut f = Faults::default();
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let bad = |why: &str| FaultsError {
                item: item.into(),
                why: why.into(),
            };
            if let Some(t) = item.strip_prefix("unplug@") {
                if f.unplug.is_some() {
                    return Err(bad("given twice"));
                }
                f.unplug = Some(seconds(item, t)?);
                continue;
            }
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| bad(&format!("expected one of {SYNTAX}")))?;
            let prob = || -> Result<f64, FaultsError> {
                let p: f64 = value
                    .trim()
                    .parse()
                    .map_err(|_| bad("expected a probability 0-1"))?;
                if !(0.0..=1.0).contains(&p) {
                    return Err(bad("expected a probability 0-1"));
                }
                Ok(p)
            };
            match key.trim() {
                "drop" => f.drop = prob()?,
                "corrupt" => f.corrupt = prob()?,
                "delay-ms" => {
                    let d: u64 = value
                        .trim()
                        .parse()
                        .map_err(|_| bad("expected whole milliseconds 0-1000"))?;
                    if d > 1000 {
                        return Err(bad("expected whole milliseconds 0-1000"));
                    }
                    f.delay = Duration::from_millis(d);
                }
                "silent-id" => f.silent.push(at(item, value)?),
                "overload" => f.overload.push(at(item, value)?),
                other => {
                    return Err(bad(&format!(
                        "unknown fault '{other}'; expected one of {SYNTAX}"
                    )));
                }
            }
        }
        Ok(f)
    }

    /// Whether nothing is injected.
    pub fn is_empty(&self) -> bool {
        *self == Faults::default()
    }
}

/// The faults in force on a bus, with their random stream and what they did.
#[derive(Debug, Clone)]
pub struct Injector {
    /// What to inject.
    pub faults: Faults,
    rng: ChaCha8Rng,
    /// Status packets lost (`drop` and silent servos).
    pub dropped: u64,
    /// Status packets corrupted.
    pub corrupted: u64,
    /// Overloads latched so far (by index into `faults.overload`).
    pub overloaded: Vec<bool>,
}

impl Injector {
    /// `faults` with the random stream of `seed`.
    pub fn new(faults: Faults, seed: u64) -> Self {
        let n = faults.overload.len();
        Self {
            faults,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xFA17_5EED),
            dropped: 0,
            corrupted: 0,
            overloaded: vec![false; n],
        }
    }

    /// One status packet from servo `id` at time `t` (since the first instruction): `None`
    /// when it is lost, else its bytes (one changed when it is corrupted).
    pub fn reply(&mut self, id: u8, bytes: Vec<u8>, t: Duration) -> Option<Vec<u8>> {
        if self.faults.silent.iter().any(|&(s, at)| s == id && t >= at) {
            self.dropped += 1;
            return None;
        }
        if self.faults.drop > 0.0 && self.rng.random_bool(self.faults.drop) {
            self.dropped += 1;
            return None;
        }
        let mut bytes = bytes;
        if self.faults.corrupt > 0.0 && self.rng.random_bool(self.faults.corrupt) && bytes.len() > 7
        {
            // A byte after the header (ID, length, instruction, error, parameters or CRC):
            // the CRC no longer matches.
            let k = self.rng.random_range(4..bytes.len());
            bytes[k] ^= 1 << self.rng.random_range(0..8);
            self.corrupted += 1;
        }
        Some(bytes)
    }

    /// The servo IDs whose overload falls due at `t` (each once).
    pub fn overloads_due(&mut self, t: Duration) -> Vec<u8> {
        let mut out = Vec::new();
        for (k, &(id, at)) in self.faults.overload.iter().enumerate() {
            if !self.overloaded[k] && t >= at {
                self.overloaded[k] = true;
                out.push(id);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_parses_and_bad_items_are_named() {
        let f = Faults::parse(
            "drop=0.01, corrupt=0.001,delay-ms=3,silent-id=7@10s,overload=3@2.5,unplug@30s",
        )
        .unwrap();
        assert_eq!(f.drop, 0.01);
        assert_eq!(f.corrupt, 0.001);
        assert_eq!(f.delay, Duration::from_millis(3));
        assert_eq!(f.silent, vec![(7, Duration::from_secs(10))]);
        assert_eq!(f.overload, vec![(3, Duration::from_millis(2500))]);
        assert_eq!(f.unplug, Some(Duration::from_secs(30)));
        assert!(Faults::parse("").unwrap().is_empty());
        for (bad, names) in [
            ("drop=2", "drop=2"),
            ("drop=x", "drop=x"),
            ("delay-ms=5000", "delay-ms=5000"),
            ("silent-id=7", "silent-id=7"),
            ("silent-id=300@1", "silent-id=300@1"),
            ("overload=3@-1", "overload=3@-1"),
            ("unplug@soon", "unplug@soon"),
            ("unplug@1,unplug@2", "unplug@2"),
            ("flood=1", "flood=1"),
            ("drop", "drop"),
        ] {
            let e = Faults::parse(bad).unwrap_err();
            assert_eq!(e.item, names, "{bad}");
            assert!(
                e.to_string().starts_with(&format!("--faults {names}: ")),
                "{e}"
            );
        }
    }

    #[test]
    fn drops_and_corruption_come_at_their_rates() {
        let mut inj = Injector::new(Faults::parse("drop=0.1,corrupt=0.05").unwrap(), 1);
        let pkt = crate::dynamixel::protocol::status(1, 0, &[1, 2, 3, 4]);
        let n = 20_000;
        let mut bad_crc = 0;
        for _ in 0..n {
            if let Some(b) = inj.reply(1, pkt.clone(), Duration::ZERO)
                && b != pkt
            {
                let mut p = crate::dynamixel::protocol::Parser::new();
                p.feed(&b);
                // A corrupted packet does not parse as the original.
                if p.next_packet().is_none_or(|q| q.to_bytes() != pkt) {
                    bad_crc += 1;
                }
            }
        }
        // Binomial: 2000 ± 42 dropped (3σ ≈ 127); corrupt 5 % of the 18 000 kept: 900 ± 29.
        assert!((inj.dropped as i64 - 2000).abs() < 130, "{}", inj.dropped);
        assert!((inj.corrupted as i64 - 900).abs() < 90, "{}", inj.corrupted);
        assert_eq!(bad_crc, inj.corrupted, "every corruption breaks the packet");
    }

    #[test]
    fn a_silent_servo_goes_quiet_at_its_time_and_overloads_fire_once() {
        let mut inj = Injector::new(Faults::parse("silent-id=7@10s,overload=3@2s").unwrap(), 0);
        let pkt = vec![0xFF, 0xFF, 0xFD, 0, 7, 4, 0, 0x55, 0, 0, 0];
        assert!(inj.reply(7, pkt.clone(), Duration::from_secs(9)).is_some());
        assert!(inj.reply(7, pkt.clone(), Duration::from_secs(10)).is_none());
        assert!(inj.reply(8, pkt, Duration::from_secs(10)).is_some());
        assert!(inj.overloads_due(Duration::from_secs(1)).is_empty());
        assert_eq!(inj.overloads_due(Duration::from_secs(2)), vec![3]);
        assert!(inj.overloads_due(Duration::from_secs(3)).is_empty());
    }
}
