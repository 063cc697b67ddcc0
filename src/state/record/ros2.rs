//! ROS 2 messages in their own encoding: `sensor_msgs/msg/JointState` on `/joint_states` and
//! `std_msgs/msg/String` on `/robot_description`, as MCAP's `ros2msg` schemas with CDR
//! payloads (what `ros2 bag record` writes with the MCAP storage), so Foxglove, Rerun and
//! ROS 2's own readers decode them as the standard types.
//!
//! CDR here is OMG CDR as ROS 2's Fast DDS serializes it (XCDR1, little-endian: the
//! encapsulation header `00 01 00 00`), each primitive aligned to its own size from the
//! start of the payload after that header; a string is its byte length with the
//! terminating NUL as a `uint32`, the bytes, the NUL; a sequence its length as a `uint32`,
//! then its elements. The message definitions are those of ROS 2 Humble, Jazzy and Kilted
//! (`sensor_msgs/msg/JointState`, `std_msgs/msg/Header`, `builtin_interfaces/msg/Time`,
//! `std_msgs/msg/String`: unchanged across them).

use super::encoding::Payload;
use foxglove::bytes::BufMut;
use foxglove::{Encode, Schema};

/// The separator between a `ros2msg` schema's definitions (MCAP's ros2msg profile).
const SEPARATOR: &str =
    "================================================================================";

/// `sensor_msgs/msg/JointState` with its dependencies, as MCAP's `ros2msg` schema text.
pub(super) fn joint_state_schema() -> String {
    format!(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\
         {SEPARATOR}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
         {SEPARATOR}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    )
}

/// The SDK's typed path ([`Encode::encode`]): the payload as [`Payload`] writes it.
fn put(msg: &impl Payload, buf: &mut impl BufMut) -> Result<(), std::convert::Infallible> {
    let mut v = Vec::new();
    msg.write_to(&mut v);
    buf.put_slice(&v);
    Ok(())
}

/// A CDR payload being written (little-endian, after the encapsulation header).
struct Cdr<'a> {
    buf: &'a mut Vec<u8>,
    /// Where the payload starts (alignment counts from here).
    origin: usize,
}

impl<'a> Cdr<'a> {
    fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        let origin = buf.len();
        Self { buf, origin }
    }
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - self.origin).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        // Lengths beyond u32 never occur (names, a URDF of kilobytes).
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        if !v.is_empty() {
            self.align(8);
        }
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// `sensor_msgs/msg/JointState`: what the servos report, SI (rad, rad/s, N·m).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct JointState {
    /// `header.stamp`: seconds and nanoseconds.
    pub(super) sec: i32,
    pub(super) nanosec: u32,
    /// `header.frame_id` (empty: joint states have no frame).
    pub(super) frame_id: String,
    pub(super) name: Vec<String>,
    pub(super) position: Vec<f64>,
    pub(super) velocity: Vec<f64>,
    pub(super) effort: Vec<f64>,
}

impl JointState {
    fn write(&self, buf: &mut Vec<u8>) {
        let mut c = Cdr::new(buf);
        c.i32(self.sec);
        c.u32(self.nanosec);
        c.string(&self.frame_id);
        c.u32(self.name.len() as u32);
        for n in &self.name {
            c.string(n);
        }
        c.f64s(&self.position);
        c.f64s(&self.velocity);
        c.f64s(&self.effort);
    }
}

impl Encode for JointState {
    type Error = std::convert::Infallible;
    fn get_schema() -> Option<Schema> {
        Some(Schema::new(
            "sensor_msgs/msg/JointState",
            "ros2msg",
            joint_state_schema().into_bytes(),
        ))
    }
    fn get_message_encoding() -> String {
        "cdr".into()
    }
    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        put(self, buf)
    }
}

impl Payload for JointState {
    fn write_to(&self, buf: &mut Vec<u8>) -> bool {
        self.write(buf);
        true
    }
}

/// `std_msgs/msg/String` (the robot's URDF on `/robot_description`).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RosString(pub(super) String);

impl Encode for RosString {
    type Error = std::convert::Infallible;
    fn get_schema() -> Option<Schema> {
        Some(Schema::new(
            "std_msgs/msg/String",
            "ros2msg",
            b"string data\n".to_vec(),
        ))
    }
    fn get_message_encoding() -> String {
        "cdr".into()
    }
    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        put(self, buf)
    }
}

impl Payload for RosString {
    fn write_to(&self, buf: &mut Vec<u8>) -> bool {
        Cdr::new(buf).string(&self.0);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_joint_state_is_ros2s_cdr_byte_for_byte() {
        // Worked out by hand from the CDR rules: header 00 01 00 00; sec 7, nanosec 5;
        // frame_id "" = length 1 and a NUL (offset 8..13), padded to 16; one name "j" =
        // count 1, length 2, 'j', NUL (16..26), padded to 28; position: count 1 (28..32),
        // 1.5 at 32 (8-aligned); velocity: count 1 (40..44), pad to 48, −2.0; effort:
        // count 0 (56..60), nothing after.
        let m = JointState {
            sec: 7,
            nanosec: 5,
            frame_id: String::new(),
            name: vec!["j".into()],
            position: vec![1.5],
            velocity: vec![-2.0],
            effort: vec![],
        };
        let mut b = Vec::new();
        m.write(&mut b);
        let mut want = vec![0, 1, 0, 0];
        want.extend_from_slice(&7i32.to_le_bytes());
        want.extend_from_slice(&5u32.to_le_bytes());
        want.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0, 0]); // "" and padding to 16
        want.extend_from_slice(&[1, 0, 0, 0, 2, 0, 0, 0, b'j', 0, 0, 0]); // to 28
        want.extend_from_slice(&[1, 0, 0, 0]);
        want.extend_from_slice(&1.5f64.to_le_bytes());
        want.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0, 0]);
        want.extend_from_slice(&(-2.0f64).to_le_bytes());
        want.extend_from_slice(&[0, 0, 0, 0]);
        assert_eq!(b, want);
    }

    #[test]
    fn a_string_is_its_length_with_the_nul_then_the_bytes() {
        let mut b = Vec::new();
        RosString("<robot/>".into()).write_to(&mut b);
        let mut want = vec![0, 1, 0, 0, 9, 0, 0, 0];
        want.extend_from_slice(b"<robot/>\0");
        assert_eq!(b, want);
    }
}
