//! A snapshot as messages: ROS 2's (joint states, the robot description), our own
//! (controller, contacts, motors, bus: `pipesnake_msgs`) and the frames and the 3D scene
//! (Foxglove's in an MCAP file; `tf2_msgs` in a bag, which has no scene).

use super::encoding::{Payload, Topic, TopicStats, r6};
use super::ros2::{JointState, Ros, RosLog, RosString, TfMessage, Transform};
use super::{BusRecord, FRAME_EVERY, Recorder, link_frame};
use crate::state::{Contact, LinkPose, Pipe, PoseSource, Snapshot};
use foxglove::messages::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, Log, Pose, Quaternion, SceneEntity,
    SceneUpdate, SpherePrimitive, Vector3,
};
use foxglove::{Context, FoxgloveError};
use std::sync::Arc;

/// A channel in the recording's encoding: Foxglove's message `F` in an MCAP file, the ROS 2
/// message `R` in a bag, where every channel must be CDR.
pub(super) enum Alt<F, R> {
    Foxglove(Topic<F>),
    Ros(Topic<R>),
}

impl<F: Payload, R: Payload> Alt<F, R> {
    /// `topic` as `R` (`ros`: in a bag, with its offered QoS) or as `F`.
    pub(super) fn new(ctx: &Arc<Context>, topic: &str, ros: bool) -> Result<Self, FoxgloveError> {
        Ok(if ros {
            Alt::Ros(Topic::with_qos(
                ctx,
                topic,
                Some(super::bag::offered_qos(topic)),
            )?)
        } else {
            Alt::Foxglove(Topic::new(ctx, topic)?)
        })
    }
    pub(super) fn stats(&self) -> TopicStats {
        match self {
            Alt::Foxglove(t) => t.stats(),
            Alt::Ros(t) => t.stats(),
        }
    }
}

/// `/tf`: Foxglove's `FrameTransforms` or `tf2_msgs/msg/TFMessage`.
pub(super) type Frames = Alt<FrameTransforms, Ros<TfMessage>>;
/// `/events`: Foxglove's `Log` or `rcl_interfaces/msg/Log`.
pub(super) type Events = Alt<Log, Ros<RosLog>>;

pub(super) struct Stamp {
    pub(super) sec: u32,
    pub(super) nsec: u32,
}

/// The controller, one array per quantity (index: the joint, as in `/joint_states`).
pub(super) struct ControllerMsg {
    pub(super) timestamp: Stamp,
    pub(super) controller: String,
    pub(super) r: f64,
    pub(super) nominal_angle: Vec<f64>,
    pub(super) goal_angle: Vec<f64>,
    pub(super) actual_angle: Vec<f64>,
    pub(super) nominal_torque: Vec<f64>,
    pub(super) goal_torque: Vec<f64>,
    pub(super) input_torque: Vec<f64>,
    pub(super) external_torque: Vec<f64>,
}

pub(super) struct ContactMsg {
    pub(super) point: [f64; 3],
    pub(super) normal: [f64; 3],
    pub(super) force_n: f64,
}

pub(super) struct ContactsMsg {
    pub(super) timestamp: Stamp,
    pub(super) count: usize,
    pub(super) total_force_n: f64,
    pub(super) contacts: Vec<ContactMsg>,
}

pub(super) struct MotorsMsg {
    pub(super) timestamp: Stamp,
    pub(super) torque_nm: Vec<f64>,
    pub(super) hardware_error: Vec<bool>,
    pub(super) in_error: usize,
}

pub(super) struct BusMsg {
    pub(super) timestamp: Stamp,
    pub(super) bus: BusRecord,
}

impl Recorder {
    /// One control cycle, from the snapshot every world makes of itself: joint states, the
    /// controller, the links' frames, contacts, the motors, and (once) the 3D scene.
    pub fn snapshot(&mut self, s: &Snapshot) {
        if !self.on() {
            return;
        }
        let t = s.t;
        let ns = self.ns(t);
        // Clients that subscribed to the scene since the last cycle: the first cycle's scene
        // reaches them with everyone else's.
        let wanted = self
            .live
            .as_ref()
            .map(|l| l.scene_wanted())
            .unwrap_or_default();
        if !self.pipes_sent {
            self.pipes_sent = true;
            // The robot model once, at the start, as `pipesnake urdf` prints it.
            let description = RosString(std::mem::take(&mut self.urdf));
            self.robot_description
                .log(&Ros(description), &mut self.buf, ns);
            self.messages += 1;
            if self.scene.is_some() {
                let update = self.scene_update(&s.pipes, &s.links, t);
                if let Some(scene) = self.scene.as_mut() {
                    scene.log(&update, &mut self.buf, ns);
                    self.messages += 1;
                }
            }
        } else if !wanted.is_empty() && self.scene.is_some() {
            let update = self.scene_update(&s.pipes, &s.links, t);
            if let Some(scene) = self.scene.as_mut() {
                for sink in wanted {
                    scene.log_to(&update, &mut self.buf, ns, Some(sink));
                }
            }
        }
        let stamp = self.stamp(t);
        let js = JointState {
            sec: stamp.sec as i32,
            nanosec: stamp.nsec,
            frame_id: String::new(),
            name: self.names.clone(),
            position: s.joints.iter().map(|j| r6(j.actual_angle)).collect(),
            velocity: s.joints.iter().map(|j| r6(j.velocity)).collect(),
            effort: s.joints.iter().map(|j| r6(j.input_torque)).collect(),
        };
        self.joint_states.log(&Ros(js), &mut self.buf, ns);
        let (controller, r) = match s.controller {
            Some((m, r)) => (m.name().to_string(), r),
            None => ("none".to_string(), f64::NAN),
        };
        let col = |f: fn(&crate::control::JointTrace) -> f64| -> Vec<f64> {
            s.joints.iter().map(|j| r6(f(j))).collect()
        };
        let ctl = ControllerMsg {
            timestamp: self.stamp(t),
            controller,
            r: r6(r),
            nominal_angle: col(|j| j.nominal_angle),
            goal_angle: col(|j| j.goal_angle),
            actual_angle: col(|j| j.actual_angle),
            nominal_torque: col(|j| j.nominal_torque),
            goal_torque: col(|j| j.goal_torque),
            input_torque: col(|j| j.input_torque),
            external_torque: col(|j| j.external_torque),
        };
        self.controller.log(&Ros(ctl), &mut self.buf, ns);
        // The 3D view's data every other control cycle (50 Hz at the paper's 100 Hz): a
        // third of the recording's cost, and the 3D panel interpolates between frames.
        if self.cycles.is_multiple_of(FRAME_EVERY) {
            let child = |i: usize| self.frames.get(i).cloned().unwrap_or_else(|| link_frame(i));
            let stamp = self.stamp(t);
            match &self.tf {
                Frames::Foxglove(_) => {
                    let tf = FrameTransforms {
                        transforms: s
                            .links
                            .iter()
                            .enumerate()
                            .map(|(i, l)| FrameTransform {
                                timestamp: Some(self.timestamp(t)),
                                parent_frame_id: "world".into(),
                                child_frame_id: child(i),
                                translation: Some(vec3(l.center)),
                                rotation: Some(Quaternion {
                                    x: l.rotation[0],
                                    y: l.rotation[1],
                                    z: l.rotation[2],
                                    w: l.rotation[3],
                                }),
                            })
                            .collect(),
                    };
                    if let Frames::Foxglove(topic) = &mut self.tf {
                        topic.log(&tf, &mut self.buf, ns);
                    }
                }
                Frames::Ros(_) => {
                    let tf = TfMessage {
                        sec: stamp.sec as i32,
                        nanosec: stamp.nsec,
                        transforms: s
                            .links
                            .iter()
                            .enumerate()
                            .map(|(i, l)| Transform {
                                parent: "world".into(),
                                child: child(i),
                                translation: l.center,
                                rotation: l.rotation,
                            })
                            .collect(),
                    };
                    if let Frames::Ros(topic) = &mut self.tf {
                        topic.log(&Ros(tf), &mut self.buf, ns);
                    }
                }
            }
            self.messages += 1;
            // Contacts are the physics' (a robot senses none).
            if s.pose == PoseSource::Simulated {
                let contacts = ContactsMsg {
                    timestamp: self.stamp(t),
                    count: s.contacts.len(),
                    total_force_n: r6(s.contacts.iter().map(|c| c.force_n).sum()),
                    contacts: s.contacts.iter().map(contact_msg).collect(),
                };
                self.contacts.log(&Ros(contacts), &mut self.buf, ns);
                self.messages += 1;
            }
        }
        self.cycles += 1;
        let motors = MotorsMsg {
            timestamp: self.stamp(t),
            torque_nm: s.torques.iter().map(|&t| r6(t)).collect(),
            hardware_error: s.alerts.clone(),
            in_error: s.alerts.iter().filter(|&&a| a).count(),
        };
        self.motors.log(&Ros(motors), &mut self.buf, ns);
        self.messages += 3;
        self.check(t);
        if let Some(l) = self.live.as_mut() {
            l.show(s.controller, s.drive.as_ref());
        }
    }

    fn scene_update(&self, pipes: &[Pipe], links: &[LinkPose], t: f64) -> SceneUpdate {
        let stamp = Some(self.timestamp(t));
        let grey = Color {
            r: 0.62,
            g: 0.64,
            b: 0.68,
            a: 1.0,
        };
        let orange = Color {
            r: 0.95,
            g: 0.55,
            b: 0.15,
            a: 1.0,
        };
        let q = std::f64::consts::FRAC_1_SQRT_2;
        // A cylinder's axis is its z: the pipes' is x (a quarter turn about y), a link's is
        // its own y (a quarter turn about x).
        let pipes = SceneEntity {
            timestamp: stamp,
            frame_id: "world".into(),
            id: "pipes".into(),
            cylinders: pipes
                .iter()
                .map(|p| CylinderPrimitive {
                    pose: Some(Pose {
                        position: Some(vec3([0.0, p.y, p.z])),
                        orientation: Some(Quaternion {
                            x: 0.0,
                            y: q,
                            z: 0.0,
                            w: q,
                        }),
                    }),
                    size: Some(vec3([2.0 * p.radius, 2.0 * p.radius, p.length])),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(grey),
                })
                .collect(),
            ..Default::default()
        };
        let rho = self.link_radius;
        let mut entities = vec![pipes];
        for (i, l) in links.iter().enumerate() {
            let sphere = |y: f64| SpherePrimitive {
                pose: Some(Pose {
                    position: Some(vec3([0.0, y, 0.0])),
                    orientation: Some(Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        w: 1.0,
                    }),
                }),
                size: Some(vec3([2.0 * rho; 3])),
                color: Some(orange),
            };
            entities.push(SceneEntity {
                timestamp: stamp,
                frame_id: link_frame(i),
                id: link_frame(i),
                frame_locked: true,
                cylinders: vec![CylinderPrimitive {
                    pose: Some(Pose {
                        position: Some(vec3([0.0; 3])),
                        orientation: Some(Quaternion {
                            x: q,
                            y: 0.0,
                            z: 0.0,
                            w: q,
                        }),
                    }),
                    size: Some(vec3([2.0 * rho, 2.0 * rho, 2.0 * l.half_len])),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(orange),
                }],
                spheres: vec![sphere(-l.half_len), sphere(l.half_len)],
                ..Default::default()
            });
        }
        SceneUpdate {
            deletions: Vec::new(),
            entities,
        }
    }
}

pub(super) fn vec3(v: [f64; 3]) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

pub(super) fn contact_msg(c: &Contact) -> ContactMsg {
    // 0.1 mm, 10⁻⁴ and 1 mN: finer than the solver resolves a contact.
    let r4 = |x: f64| (x * 1e4).round() / 1e4;
    ContactMsg {
        point: c.point.map(r4),
        normal: c.normal.map(r4),
        force_n: (c.force_n * 1e3).round() / 1e3,
    }
}
