//! The scene's `bus` section: the Dynamixel bus between the controller and the servos, as
//! the simulated loop runs on it (`dynamixel::timing`, docs/bus.md "The loop's timing").

use serde::{Deserialize, Serialize};

/// Whether the simulated loop runs on the bus's times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum BusModel {
    /// Each servo's reading is as old as the bus makes it, the goals land when the write
    /// would have landed, and a period the bus cannot keep stretches to the cycle's length,
    /// as `pipesnake robot`'s loop does.
    #[default]
    Timed,
    /// No bus: the loop senses the exact state and its goals act at once, every control
    /// period.
    Ideal,
}

/// How the host reads the servos each cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ReadKind {
    /// One Sync Read instruction, one status packet per servo, each after its Return Delay
    /// Time (`pipesnake robot`'s default).
    #[default]
    SyncRead,
    /// One Fast Sync Read instruction, one combined status packet (firmware ≥ 45;
    /// `robot --fast-read`).
    FastSyncRead,
    /// One READ transaction per servo, each waiting for its reply through the adapter (the
    /// paper's authors' public driver: `read4ByteTxRx` per joint).
    PerServo,
}

/// How the host writes the goals each cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum WriteKind {
    /// Two Sync Writes (Goal Current, Goal Position), no reply (`pipesnake robot`).
    #[default]
    SyncWrite,
    /// One WRITE transaction per servo and register, each waiting for its acknowledgement
    /// through the adapter (`write4ByteTxRx` per joint).
    PerServo,
}

/// The XH430's baud rates (register 8, values 0–7: e-manual; docs/design/bus-timing.md).
pub const BAUD_RATES: [u32; 8] = [
    9_600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000,
];

/// A baud rate the XH430 does not offer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{0} is not a baud rate the XH430 offers ({rates})", rates = BAUD_RATES.map(|b| b.to_string()).join(", "))]
pub struct BaudError(pub u32);

/// Whether `baud` is one of [`BAUD_RATES`].
pub fn check_baud(baud: u32) -> Result<(), BaudError> {
    if BAUD_RATES.contains(&baud) {
        return Ok(());
    }
    Err(BaudError(baud))
}

/// The bus (defaults: how `pipesnake robot` sets up a real robot — 1 Mbit/s, Return Delay
/// Time 0, Sync Read and Sync Write — through an adapter at a 1 ms latency timer, the value
/// `robot` asks for; the control period is `controller.rate_hz`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Bus {
    /// Timed (the default) or Ideal.
    pub model: BusModel,
    /// Baud rate, bit/s: one the XH430 offers (9600, 57600, 115200, 1 M, 2 M, 3 M, 4 M,
    /// 4.5 M). `robot --baud`'s default 1 000 000.
    pub baud: u32,
    /// Return Delay Time, register units of 2 µs (0–254; factory 250 = 500 µs; `robot` writes
    /// 0).
    pub return_delay_time: u32,
    /// The USB adapter's latency timer, ms (FTDI: 1–255, factory 16; 0 = a native UART
    /// with no adapter).
    pub latency_timer_ms: f64,
    /// The read instruction.
    pub read: ReadKind,
    /// The write instruction.
    pub write: WriteKind,
    /// Refuse a scene whose bus cannot keep `controller.rate_hz` (instead of stretching the
    /// period as a robot's loop would).
    pub strict_period: bool,
}

impl Default for Bus {
    fn default() -> Self {
        Self {
            model: BusModel::Timed,
            baud: 1_000_000,
            return_delay_time: 0,
            latency_timer_ms: 1.0,
            read: ReadKind::SyncRead,
            write: WriteKind::SyncWrite,
            strict_period: false,
        }
    }
}

impl Bus {
    /// Return Delay Time, s.
    pub fn return_delay_s(&self) -> f64 {
        self.return_delay_time as f64 * 2e-6
    }

    /// The paper's setup as far as it is sourced: the authors' public driver opens the bus at
    /// 1 Mbit/s and talks to each servo in a transaction of its own, through a USB2Dynamixel
    /// (an FTDI adapter) at its factory latency timer, 16 ms. Not published: the Return Delay
    /// Time (taken at the factory 250) and the loop rate (`controller.rate_hz` stays 100 Hz,
    /// which this bus cannot keep: the period stretches).
    pub fn paper() -> Self {
        Self {
            return_delay_time: 250,
            latency_timer_ms: 16.0,
            read: ReadKind::PerServo,
            write: WriteKind::PerServo,
            ..Self::default()
        }
    }
}
