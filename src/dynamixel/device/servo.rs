//! One virtual servo's control table (its bytes, registers by name).

use crate::dynamixel::protocol;
use crate::dynamixel::table::{self, Reg, TABLE_SIZE};

/// One virtual servo's control table.
#[derive(Debug, Clone)]
pub struct VirtualServo {
    pub(super) mem: [u8; TABLE_SIZE],
}

impl VirtualServo {
    pub(super) fn new(id: u8) -> Self {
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

    pub(super) fn set(&mut self, r: Reg, v: i64) {
        let b = protocol::le_bytes(v, r.size as usize);
        self.mem[r.addr as usize..(r.addr + r.size) as usize].copy_from_slice(&b);
    }

    /// The servo's ID.
    pub fn id(&self) -> u8 {
        self.mem[table::ID.addr as usize]
    }
}
