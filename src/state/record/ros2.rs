//! ROS 2 messages in their own encoding: `sensor_msgs/msg/JointState` on `/joint_states` and
//! `std_msgs/msg/String` on `/robot_description` (every recording), and in a ROS 2 bag
//! (`--rosbag`) also `tf2_msgs/msg/TFMessage` on `/tf` and `rcl_interfaces/msg/Log` on
//! `/events`; as MCAP's `ros2msg` schemas with CDR payloads (what `ros2 bag record` writes
//! with the MCAP storage), so Foxglove, Rerun and ROS 2's own readers decode them as the
//! standard types.
//!
//! CDR here is OMG CDR as ROS 2's Fast DDS serializes it (XCDR1, little-endian: the
//! encapsulation header `00 01 00 00`), each primitive aligned to its own size from the
//! start of the payload after that header; a string is its byte length with the
//! terminating NUL as a `uint32`, the bytes, the NUL; a sequence its length as a `uint32`,
//! then its elements. The message definitions are those of ROS 2 Humble, Jazzy and Kilted
//! (`sensor_msgs/msg/JointState`, `std_msgs/msg/Header`, `builtin_interfaces/msg/Time`,
//! `std_msgs/msg/String`, `tf2_msgs/msg/TFMessage`, `geometry_msgs/msg/TransformStamped`,
//! `rcl_interfaces/msg/Log`: unchanged across them).

use super::encoding::Payload;
use foxglove::bytes::BufMut;
use foxglove::{Encode, Schema};

/// The separator between a `ros2msg` schema's definitions (MCAP's ros2msg profile).
pub(super) const SEPARATOR: &str =
    "================================================================================";

/// `std_msgs/Header` and `builtin_interfaces/Time`, as the dependencies of a `ros2msg` schema.
pub(super) fn header_definitions() -> String {
    format!(
        "{SEPARATOR}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
         {SEPARATOR}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    )
}

/// `sensor_msgs/msg/JointState` with its dependencies, as MCAP's `ros2msg` schema text.
pub(super) fn joint_state_schema() -> String {
    format!(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{}",
        header_definitions()
    )
}

/// A ROS 2 message: its type name, its `ros2msg` schema (the definition and its
/// dependencies), its CDR fields. [`Ros`] makes it a channel's message.
pub(super) trait RosMessage {
    /// The ROS 2 type, e.g. `sensor_msgs/msg/JointState`.
    const ROS_NAME: &'static str;
    /// The definition with its dependencies, as MCAP's `ros2msg` schema text.
    fn definition() -> String;
    /// The fields after the encapsulation header.
    fn write_cdr(&self, c: &mut Cdr<'_>);
}

/// A ROS 2 message, for a CDR channel.
pub(super) struct Ros<T>(pub(super) T);

impl<T: RosMessage> Encode for Ros<T> {
    type Error = std::convert::Infallible;
    fn get_schema() -> Option<Schema> {
        Some(Schema::new(
            T::ROS_NAME,
            "ros2msg",
            T::definition().into_bytes(),
        ))
    }
    fn get_message_encoding() -> String {
        "cdr".into()
    }
    /// The SDK's typed path: the payload as [`Payload`] writes it.
    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        let mut v = Vec::new();
        self.write_to(&mut v);
        buf.put_slice(&v);
        Ok(())
    }
}

impl<T: RosMessage> Payload for Ros<T> {
    fn write_to(&self, buf: &mut Vec<u8>) -> bool {
        self.0.write_cdr(&mut Cdr::new(buf));
        true
    }
}

/// A CDR payload being written (little-endian, after the encapsulation header).
pub(super) struct Cdr<'a> {
    buf: &'a mut Vec<u8>,
    /// Where the payload starts (alignment counts from here).
    origin: usize,
}

impl<'a> Cdr<'a> {
    pub(super) fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        let origin = buf.len();
        Self { buf, origin }
    }
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - self.origin).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    pub(super) fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub(super) fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(super) fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(super) fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(super) fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `std_msgs/Header`: the stamp and the frame.
    pub(super) fn header(&mut self, sec: i32, nanosec: u32, frame_id: &str) {
        self.i32(sec);
        self.u32(nanosec);
        self.string(frame_id);
    }
    pub(super) fn string(&mut self, s: &str) {
        // Lengths beyond u32 never occur (names, a URDF of kilobytes).
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// A sequence of `bool` (one byte each).
    pub(super) fn bools(&mut self, v: &[bool]) {
        self.u32(v.len() as u32);
        self.buf.extend(v.iter().map(|&b| u8::from(b)));
    }
    pub(super) fn f64s(&mut self, v: &[f64]) {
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

impl RosMessage for JointState {
    const ROS_NAME: &'static str = "sensor_msgs/msg/JointState";
    fn definition() -> String {
        joint_state_schema()
    }
    fn write_cdr(&self, c: &mut Cdr<'_>) {
        c.header(self.sec, self.nanosec, &self.frame_id);
        c.u32(self.name.len() as u32);
        for n in &self.name {
            c.string(n);
        }
        c.f64s(&self.position);
        c.f64s(&self.velocity);
        c.f64s(&self.effort);
    }
}

/// `std_msgs/msg/String` (the robot's URDF on `/robot_description`).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RosString(pub(super) String);

impl RosMessage for RosString {
    const ROS_NAME: &'static str = "std_msgs/msg/String";
    fn definition() -> String {
        "string data\n".into()
    }
    fn write_cdr(&self, c: &mut Cdr<'_>) {
        c.string(&self.0);
    }
}

/// One transform of `/tf`: `parent` → `child`, translation (m) and rotation (x, y, z, w).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Transform {
    pub(super) parent: String,
    pub(super) child: String,
    pub(super) translation: [f64; 3],
    pub(super) rotation: [f64; 4],
}

/// `tf2_msgs/msg/TFMessage`: the links' frames, each stamped alike.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TfMessage {
    pub(super) sec: i32,
    pub(super) nanosec: u32,
    pub(super) transforms: Vec<Transform>,
}

impl RosMessage for TfMessage {
    const ROS_NAME: &'static str = "tf2_msgs/msg/TFMessage";
    fn definition() -> String {
        format!(
            "geometry_msgs/TransformStamped[] transforms\n\
             {SEPARATOR}\nMSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n\
             {SEPARATOR}\nMSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n\
             {SEPARATOR}\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n\
             {SEPARATOR}\nMSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n{}",
            header_definitions()
        )
    }
    fn write_cdr(&self, c: &mut Cdr<'_>) {
        c.u32(self.transforms.len() as u32);
        for t in &self.transforms {
            c.header(self.sec, self.nanosec, &t.parent);
            c.string(&t.child);
            for x in t.translation.iter().chain(&t.rotation) {
                c.f64(*x);
            }
        }
    }
}

/// `rcl_interfaces/msg/Log` (what `/rosout` carries): an event of the run.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RosLog {
    pub(super) sec: i32,
    pub(super) nanosec: u32,
    /// `Log.INFO` (20) or `Log.WARN` (30).
    pub(super) level: u8,
    pub(super) name: String,
    pub(super) msg: String,
}

impl RosLog {
    /// `rcl_interfaces/msg/Log`'s `INFO`.
    pub(super) const INFO: u8 = 20;
    /// `rcl_interfaces/msg/Log`'s `WARN`.
    pub(super) const WARN: u8 = 30;
}

impl RosMessage for RosLog {
    const ROS_NAME: &'static str = "rcl_interfaces/msg/Log";
    fn definition() -> String {
        format!(
            "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n\
             builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\nstring function\nuint32 line\n\
             {SEPARATOR}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
        )
    }
    fn write_cdr(&self, c: &mut Cdr<'_>) {
        c.i32(self.sec);
        c.u32(self.nanosec);
        c.u8(self.level);
        c.string(&self.name);
        c.string(&self.msg);
        c.string("");
        c.string("");
        c.u32(0);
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
        assert!(Ros(m).write_to(&mut b));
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
        assert!(Ros(RosString("<robot/>".into())).write_to(&mut b));
        let mut want = vec![0, 1, 0, 0, 9, 0, 0, 0];
        want.extend_from_slice(b"<robot/>\0");
        assert_eq!(b, want);
    }
    #[test]
    fn a_tf_message_is_ros2s_cdr_byte_for_byte() {
        // By hand: header 00 01 00 00; 1 transform (0..4); header sec 2, nanosec 3 (4..12);
        // frame_id "w" = length 2, 'w', NUL (12..18), padded to 20; child "c" (20..26),
        // padded to 32 (8-aligned for the doubles); translation 1, 2, 3 and rotation
        // 0, 0, 0, 1 (32..88).
        let m = TfMessage {
            sec: 2,
            nanosec: 3,
            transforms: vec![Transform {
                parent: "w".into(),
                child: "c".into(),
                translation: [1.0, 2.0, 3.0],
                rotation: [0.0, 0.0, 0.0, 1.0],
            }],
        };
        let mut b = Vec::new();
        assert!(Ros(m).write_to(&mut b));
        let mut want = vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0];
        want.extend_from_slice(&[2, 0, 0, 0, b'w', 0, 0, 0]);
        want.extend_from_slice(&[2, 0, 0, 0, b'c', 0, 0, 0, 0, 0, 0, 0]);
        for x in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
            want.extend_from_slice(&x.to_le_bytes());
        }
        assert_eq!(b, want);
    }

    #[test]
    fn a_log_is_rcl_interfaces_cdr_byte_for_byte() {
        // By hand: stamp 1, 2 (0..8); level 30 (8); name "n" at 12 (aligned), 'n', NUL
        // (12..18); msg "hi" at 20 (20..27); file "" at 28 (28..33); function "" at 36
        // (36..41); line 0 at 44.
        let m = RosLog {
            sec: 1,
            nanosec: 2,
            level: RosLog::WARN,
            name: "n".into(),
            msg: "hi".into(),
        };
        let mut b = Vec::new();
        assert!(Ros(m).write_to(&mut b));
        let mut want = vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 30, 0, 0, 0];
        want.extend_from_slice(&[2, 0, 0, 0, b'n', 0, 0, 0]);
        want.extend_from_slice(&[3, 0, 0, 0, b'h', b'i', 0, 0]);
        want.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0, 0]);
        want.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0, 0]);
        want.extend_from_slice(&[0, 0, 0, 0]);
        assert_eq!(b, want);
    }
}
