//! Our own channels as ROS 2 messages of the `pipesnake_msgs` package
//! (`assets/ros/pipesnake_msgs/`, an ament package a ROS 2 user builds so that `ros2 bag play`
//! publishes them): `/controller`, `/contacts`, `/motors` and `/bus` of every recording, in
//! CDR with their `ros2msg` schemas, which Foxglove, Rerun (its ROS 2 reflection) and ROS 2's
//! readers decode from the schema the file carries. The schemas are the package's `.msg`
//! files themselves (`include_str!`), so the two cannot drift.

use super::messages::{BusMsg, ContactsMsg, ControllerMsg, MotorsMsg, Stamp};
use super::ros2::{Cdr, RosMessage, SEPARATOR, header_definitions};

/// The `.msg` files of `assets/ros/pipesnake_msgs/msg/`.
pub(super) mod msg {
    pub(in super::super) const CONTROLLER: &str =
        include_str!("../../../assets/ros/pipesnake_msgs/msg/Controller.msg");
    pub(in super::super) const CONTACT: &str =
        include_str!("../../../assets/ros/pipesnake_msgs/msg/Contact.msg");
    pub(in super::super) const CONTACTS: &str =
        include_str!("../../../assets/ros/pipesnake_msgs/msg/Contacts.msg");
    pub(in super::super) const MOTORS: &str =
        include_str!("../../../assets/ros/pipesnake_msgs/msg/Motors.msg");
    pub(in super::super) const BUS: &str =
        include_str!("../../../assets/ros/pipesnake_msgs/msg/Bus.msg");
}

fn header(c: &mut Cdr<'_>, s: &Stamp) {
    // A stamp beyond 2038 wraps as ROS 2's own int32 seconds do.
    c.header(s.sec as i32, s.nsec, "");
}

impl RosMessage for ControllerMsg {
    const ROS_NAME: &'static str = "pipesnake_msgs/msg/Controller";
    fn definition() -> String {
        format!("{}{}", msg::CONTROLLER, header_definitions())
    }
    fn write_cdr(&self, c: &mut Cdr<'_>) {
        header(c, &self.timestamp);
        c.string(&self.controller);
        c.f64(self.r);
        for v in [
            &self.nominal_angle,
            &self.goal_angle,
            &self.actual_angle,
            &self.nominal_torque,
            &self.goal_torque,
            &self.input_torque,
            &self.external_torque,
        ] {
            c.f64s(v);
        }
    }
}

impl RosMessage for ContactsMsg {
    const ROS_NAME: &'static str = "pipesnake_msgs/msg/Contacts";
    fn definition() -> String {
        format!(
            "{}{SEPARATOR}\nMSG: pipesnake_msgs/Contact\n{}\
             {SEPARATOR}\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\
             {SEPARATOR}\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n{}",
            msg::CONTACTS,
            msg::CONTACT,
            header_definitions()
        )
    }
    fn write_cdr(&self, c: &mut Cdr<'_>) {
        header(c, &self.timestamp);
        c.u32(self.count as u32);
        c.f64(self.total_force_n);
        c.u32(self.contacts.len() as u32);
        for k in &self.contacts {
            for x in k.point.iter().chain(&k.normal) {
                c.f64(*x);
            }
            c.f64(k.force_n);
        }
    }
}

impl RosMessage for MotorsMsg {
    const ROS_NAME: &'static str = "pipesnake_msgs/msg/Motors";
    fn definition() -> String {
        format!("{}{}", msg::MOTORS, header_definitions())
    }
    fn write_cdr(&self, c: &mut Cdr<'_>) {
        header(c, &self.timestamp);
        c.f64s(&self.torque_nm);
        c.bools(&self.hardware_error);
        c.u32(self.in_error as u32);
    }
}

impl RosMessage for BusMsg {
    const ROS_NAME: &'static str = "pipesnake_msgs/msg/Bus";
    fn definition() -> String {
        format!("{}{}", msg::BUS, header_definitions())
    }
    fn write_cdr(&self, c: &mut Cdr<'_>) {
        header(c, &self.timestamp);
        let b = &self.bus;
        for v in [b.cycles, b.failed_cycles, b.bytes_out, b.bytes_in] {
            c.u64(v);
        }
        c.f64(b.rate_hz);
    }
}

#[cfg(test)]
mod tests {
    use super::super::BusRecord;
    use super::super::encoding::Payload;
    use super::super::ros2::Ros;
    use super::*;

    #[test]
    fn a_bus_message_is_cdr_byte_for_byte() {
        // By hand: header 00 01 00 00; stamp 4, 5 (0..8); frame_id "" = length 1, NUL
        // (8..13); padded to 16 for the u64s: 7, 1, 100, 200 (16..48); rate 99.5 (48..56).
        let m = BusMsg {
            timestamp: Stamp { sec: 4, nsec: 5 },
            bus: BusRecord {
                cycles: 7,
                failed_cycles: 1,
                bytes_out: 100,
                bytes_in: 200,
                rate_hz: 99.5,
            },
        };
        let mut b = Vec::new();
        assert!(Ros(m).write_to(&mut b));
        let mut want = vec![0, 1, 0, 0, 4, 0, 0, 0, 5, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
        for v in [7u64, 1, 100, 200] {
            want.extend_from_slice(&v.to_le_bytes());
        }
        want.extend_from_slice(&99.5f64.to_le_bytes());
        assert_eq!(b, want);
    }

    #[test]
    fn each_schema_is_its_msg_file_then_its_dependencies() {
        let c = ContactsMsg::definition();
        assert!(c.starts_with(msg::CONTACTS));
        for dep in [
            "MSG: pipesnake_msgs/Contact\n",
            "MSG: geometry_msgs/Point\n",
            "MSG: geometry_msgs/Vector3\n",
            "MSG: std_msgs/Header\n",
            "MSG: builtin_interfaces/Time\n",
        ] {
            assert_eq!(c.matches(dep).count(), 1, "{dep}");
        }
        assert!(ControllerMsg::definition().starts_with(msg::CONTROLLER));
        assert!(MotorsMsg::definition().starts_with(msg::MOTORS));
        assert!(BusMsg::definition().starts_with(msg::BUS));
        // Every field our CDR writes is in the .msg (in order), and nothing else.
        let fields = |m: &str| -> Vec<String> {
            m.lines()
                .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
                .map(|l| l.split_whitespace().nth(1).unwrap_or("").to_string())
                .collect()
        };
        assert_eq!(
            fields(msg::BUS),
            [
                "header",
                "cycles",
                "failed_cycles",
                "bytes_out",
                "bytes_in",
                "rate_hz"
            ]
        );
        assert_eq!(
            fields(msg::MOTORS),
            ["header", "torque_nm", "hardware_error", "in_error"]
        );
        assert_eq!(
            fields(msg::CONTACTS),
            ["header", "count", "total_force_n", "contacts"]
        );
        assert_eq!(fields(msg::CONTACT), ["point", "normal", "force_n"]);
    }
}
