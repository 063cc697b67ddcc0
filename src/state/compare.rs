//! `pipesnake compare A B`: two recordings' joint states lined up, and per joint how far their
//! angles and torques are apart.
//!
//! A recording is an MCAP file, ours (`--mcap`) or any other with a `sensor_msgs/msg/JointState`
//! channel in ROS 2's CDR (what `ros2 bag record` writes with the MCAP storage), or a rosbag2
//! directory (its `metadata.yaml` beside the `.mcap` files, which are read in name order).
//! Each file's time runs from its first joint state (the messages' log times), so a
//! simulated trial and a robot run line up from their starts. B's joint states are
//! interpolated linearly onto A's times within B's span; A's samples outside it are not
//! compared (and counted). Joints are matched by name.

use std::path::{Path, PathBuf};

/// Why two recordings could not be compared.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// A file that cannot be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// Not a recording this reads.
    #[error("{path}: {why}")]
    Format {
        /// The file or directory.
        path: String,
        /// What is wrong, naming the record, channel or message.
        why: String,
    },
}

/// One `sensor_msgs/msg/JointState`, as read.
#[derive(Debug, Clone, PartialEq)]
pub struct JointStateMsg {
    /// `header.stamp`, s.
    pub stamp_s: f64,
    /// Joint names.
    pub name: Vec<String>,
    /// rad.
    pub position: Vec<f64>,
    /// rad/s.
    pub velocity: Vec<f64>,
    /// N·m.
    pub effort: Vec<f64>,
}

/// A CDR payload being read (ROS 2's XCDR1: the encapsulation header, then each primitive
/// aligned to its size from the header's end).
struct CdrReader<'a> {
    data: &'a [u8],
    at: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    fn new(data: &'a [u8]) -> Result<Self, String> {
        let little = match data.get(..2) {
            Some([0x00, 0x01]) => true,
            Some([0x00, 0x00]) => false,
            Some(h) => return Err(format!("encapsulation {h:02x?} is not plain CDR")),
            None => return Err("shorter than the CDR header".into()),
        };
        Ok(Self {
            data: data.get(4..).ok_or("shorter than the CDR header")?,
            at: 0,
            little,
        })
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        self.at = self.at.next_multiple_of(n.min(8));
        let end = self.at.checked_add(n).ok_or("overflow")?;
        let s = self
            .data
            .get(self.at..end)
            .ok_or_else(|| format!("ends inside {what} (byte {})", self.at + 4))?;
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, String> {
        let b: [u8; 4] = self.take(4, what)?.try_into().map_err(|_| "4 bytes")?;
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }
    fn f64(&mut self, what: &str) -> Result<f64, String> {
        let b: [u8; 8] = self.take(8, what)?.try_into().map_err(|_| "8 bytes")?;
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }
    /// A count no larger than the bytes left could hold (a corrupt count is an error, not
    /// an allocation).
    fn count(&mut self, what: &str, item_bytes: usize) -> Result<usize, String> {
        let n = self.u32(what)? as usize;
        if n.saturating_mul(item_bytes) > self.data.len() - self.at {
            return Err(format!("{what}: a count of {n} is longer than the message"));
        }
        Ok(n)
    }
    fn string(&mut self, what: &str) -> Result<String, String> {
        let n = self.count(what, 1)?;
        let b = self.take_bytes(n, what)?;
        let b = b.strip_suffix(&[0]).unwrap_or(b);
        String::from_utf8(b.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }
    fn take_bytes(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at + n;
        let s = self
            .data
            .get(self.at..end)
            .ok_or_else(|| format!("ends inside {what}"))?;
        self.at = end;
        Ok(s)
    }
    fn f64s(&mut self, what: &str) -> Result<Vec<f64>, String> {
        let n = self.count(what, 8)?;
        (0..n).map(|_| self.f64(what)).collect()
    }
}

/// Why a CDR payload is no `sensor_msgs/msg/JointState`: the field it ends in or miscounts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct CdrError(pub String);

/// Decodes a `sensor_msgs/msg/JointState` CDR payload (ROS 2 Humble … Kilted: header with
/// stamp and frame id, then names, positions, velocities, efforts).
pub fn decode_joint_state(data: &[u8]) -> Result<JointStateMsg, CdrError> {
    decode(data).map_err(CdrError)
}

fn decode(data: &[u8]) -> Result<JointStateMsg, String> {
    let mut c = CdrReader::new(data)?;
    let sec = c.u32("header.stamp.sec")? as i32;
    let nanosec = c.u32("header.stamp.nanosec")?;
    let _frame = c.string("header.frame_id")?;
    let n = c.count("name", 4)?;
    let name = (0..n)
        .map(|_| c.string("name"))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(JointStateMsg {
        stamp_s: sec as f64 + nanosec as f64 * 1e-9,
        name,
        position: c.f64s("position")?,
        velocity: c.f64s("velocity")?,
        effort: c.f64s("effort")?,
    })
}

/// A recording's joint states: (time since the first, s; the message).
pub type JointStates = Vec<(f64, JointStateMsg)>;

/// The MCAP files of a recording: the file itself, or a rosbag2 directory's, in name order.
fn mcap_files(path: &Path) -> Result<Vec<PathBuf>, CompareError> {
    let bad = |why: String| CompareError::Format {
        path: path.display().to_string(),
        why,
    };
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    if !path.join("metadata.yaml").is_file() {
        return Err(bad(
            "a directory without metadata.yaml is not a rosbag2 bag".into(),
        ));
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| CompareError::Read {
            path: path.display().to_string(),
            source: e,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(bad(
            "the bag has no .mcap file (only the MCAP storage is read)".into(),
        ));
    }
    Ok(files)
}

/// Reads every `sensor_msgs/msg/JointState` (CDR) of a recording, in log-time order.
pub fn read_joint_states(path: &Path) -> Result<JointStates, CompareError> {
    let mut out: Vec<(u64, JointStateMsg)> = Vec::new();
    for file in mcap_files(path)? {
        let shown = file.display().to_string();
        let bytes = std::fs::read(&file).map_err(|e| CompareError::Read {
            path: shown.clone(),
            source: e,
        })?;
        let bad = |why: String| CompareError::Format {
            path: shown.clone(),
            why,
        };
        if !bytes.starts_with(b"\x89MCAP") {
            return Err(bad(
                "not an MCAP file (it does not begin with MCAP's magic bytes)".into(),
            ));
        }
        let stream =
            mcap::MessageStream::new(&bytes).map_err(|e| bad(format!("not an MCAP file: {e}")))?;
        for m in stream {
            let m = m.map_err(|e| bad(format!("a bad record: {e}")))?;
            let is_joint_state = m.channel.message_encoding == "cdr"
                && m.channel
                    .schema
                    .as_ref()
                    .is_some_and(|s| s.name == "sensor_msgs/msg/JointState");
            if !is_joint_state {
                continue;
            }
            let js = decode_joint_state(&m.data).map_err(|why| {
                bad(format!(
                    "{} at log time {} ns: {why}",
                    m.channel.topic, m.log_time
                ))
            })?;
            out.push((m.log_time, js));
        }
    }
    if out.is_empty() {
        return Err(CompareError::Format {
            path: path.display().to_string(),
            why: "no sensor_msgs/msg/JointState (CDR) messages".into(),
        });
    }
    out.sort_by_key(|(t, _)| *t);
    let t0 = out[0].0;
    Ok(out
        .into_iter()
        .map(|(t, m)| ((t - t0) as f64 * 1e-9, m))
        .collect())
}

/// How far one joint's angle and torque are apart in two recordings.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JointDifference {
    /// The joint's name.
    pub joint: String,
    /// The samples compared.
    pub samples: usize,
    /// RMS of |Δ angle|, rad.
    pub angle_rms_rad: f64,
    /// Largest |Δ angle|, rad.
    pub angle_max_rad: f64,
    /// RMS of |Δ torque| (effort), N·m; NaN where neither has efforts.
    pub torque_rms_nm: f64,
    /// Largest |Δ torque|, N·m.
    pub torque_max_nm: f64,
}

/// What [`compare`] found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// Per joint in both, in A's order.
    pub joints: Vec<JointDifference>,
    /// A's samples inside B's span (compared).
    pub compared_samples: usize,
    /// A's samples outside B's time span.
    pub outside_samples: usize,
    /// Joints only in A, only in B.
    pub only_in_a: Vec<String>,
    /// Joints only in B.
    pub only_in_b: Vec<String>,
    /// Each recording's length, s.
    pub duration_s: (f64, f64),
}

/// B's value of joint `j` (its index in B's messages) at time `t`, linearly between B's
/// samples; `None` outside B's span.
fn at(b: &JointStates, t: f64, field: fn(&JointStateMsg) -> &Vec<f64>, j: usize) -> Option<f64> {
    let k = b.partition_point(|(tb, _)| *tb < t);
    let value = |i: usize| field(&b[i].1).get(j).copied();
    if k < b.len() && b[k].0 == t {
        return value(k);
    }
    if k == 0 || k == b.len() {
        return None;
    }
    let (t0, t1) = (b[k - 1].0, b[k].0);
    let (v0, v1) = (value(k - 1)?, value(k)?);
    Some(v0 + (v1 - v0) * (t - t0) / (t1 - t0))
}

/// Lines up B on A and works out each joint's differences (see the module's doc).
pub fn compare(a: &JointStates, b: &JointStates) -> Comparison {
    let names_a = &a[0].1.name;
    let names_b = &b[0].1.name;
    let only_in_a = names_a
        .iter()
        .filter(|n| !names_b.contains(n))
        .cloned()
        .collect();
    let only_in_b = names_b
        .iter()
        .filter(|n| !names_a.contains(n))
        .cloned()
        .collect();
    let (b0, b1) = (b[0].0, b[b.len() - 1].0);
    let inside = |t: f64| t >= b0 && t <= b1;
    let compared = a.iter().filter(|(t, _)| inside(*t)).count();
    let mut joints = Vec::new();
    for (ja, name) in names_a.iter().enumerate() {
        let Some(jb) = names_b.iter().position(|n| n == name) else {
            continue;
        };
        let mut acc = [(0.0f64, 0.0f64, 0usize); 2];
        for (t, m) in a.iter().filter(|(t, _)| inside(*t)) {
            let fields: [fn(&JointStateMsg) -> &Vec<f64>; 2] = [|m| &m.position, |m| &m.effort];
            for (f, acc) in fields.iter().zip(acc.iter_mut()) {
                let (Some(va), Some(vb)) = (f(m).get(ja).copied(), at(b, *t, *f, jb)) else {
                    continue;
                };
                let d = (va - vb).abs();
                if d.is_finite() {
                    acc.0 += d * d;
                    acc.1 = acc.1.max(d);
                    acc.2 += 1;
                }
            }
        }
        let rms = |(s, _, n): (f64, f64, usize)| {
            if n == 0 {
                f64::NAN
            } else {
                (s / n as f64).sqrt()
            }
        };
        let max = |(_, m, n): (f64, f64, usize)| if n == 0 { f64::NAN } else { m };
        joints.push(JointDifference {
            joint: name.clone(),
            samples: acc[0].2,
            angle_rms_rad: rms(acc[0]),
            angle_max_rad: max(acc[0]),
            torque_rms_nm: rms(acc[1]),
            torque_max_nm: max(acc[1]),
        });
    }
    Comparison {
        joints,
        compared_samples: compared,
        outside_samples: a.len() - compared,
        only_in_a,
        only_in_b,
        duration_s: (a[a.len() - 1].0, b1),
    }
}

/// `compare.csv`: a row per joint.
pub fn csv(c: &Comparison) -> String {
    let mut s =
        String::from("joint,samples,angle_rms_rad,angle_max_rad,torque_rms_nm,torque_max_nm\n");
    for j in &c.joints {
        s += &format!(
            "{},{},{:.9},{:.9},{:.9},{:.9}\n",
            j.joint, j.samples, j.angle_rms_rad, j.angle_max_rad, j.torque_rms_nm, j.torque_max_nm
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bytes of `a_joint_state_is_ros2s_cdr_byte_for_byte` (record::ros2), worked out
    /// by hand from the CDR rules: stamp 7 s 5 ns, frame "", one joint "j" at 1.5 rad,
    /// −2 rad/s, no effort.
    fn hand_bytes(little: bool) -> Vec<u8> {
        let u = |v: u32| {
            if little {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            }
        };
        let f = |v: f64| {
            if little {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            }
        };
        let mut b = vec![0, if little { 1 } else { 0 }, 0, 0];
        b.extend_from_slice(&u(7));
        b.extend_from_slice(&u(5));
        b.extend_from_slice(&u(1));
        b.extend_from_slice(&[0, 0, 0, 0]);
        b.extend_from_slice(&u(1));
        b.extend_from_slice(&u(2));
        b.extend_from_slice(&[b'j', 0, 0, 0]);
        b.extend_from_slice(&u(1));
        b.extend_from_slice(&f(1.5));
        b.extend_from_slice(&u(1));
        b.extend_from_slice(&[0, 0, 0, 0]);
        b.extend_from_slice(&f(-2.0));
        b.extend_from_slice(&u(0));
        b
    }

    #[test]
    fn a_joint_state_decodes_from_hand_worked_cdr_in_either_byte_order() {
        for little in [true, false] {
            let m = decode_joint_state(&hand_bytes(little)).unwrap();
            assert_eq!(m.name, ["j"]);
            assert_eq!(m.position, [1.5]);
            assert_eq!(m.velocity, [-2.0]);
            assert!(m.effort.is_empty());
            assert!((m.stamp_s - (7.0 + 5e-9)).abs() < 1e-12);
        }
        // Cut short, or a count longer than the message: an error naming the field.
        let b = hand_bytes(true);
        let e = decode_joint_state(&b[..30]).unwrap_err().to_string();
        assert!(e.contains("name") || e.contains("position"), "{e}");
        let mut huge = b.clone();
        huge[20..24].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(
            decode_joint_state(&huge)
                .unwrap_err()
                .to_string()
                .contains("count")
        );
        assert!(decode_joint_state(&[0x00, 0x07, 0, 0]).is_err());
    }

    fn states(samples: &[(f64, f64, f64)]) -> JointStates {
        samples
            .iter()
            .map(|&(t, q, tau)| {
                (
                    t,
                    JointStateMsg {
                        stamp_s: t,
                        name: vec!["j00".into(), "j01".into()],
                        position: vec![q, 0.0],
                        velocity: vec![0.0, 0.0],
                        effort: vec![tau, 0.0],
                    },
                )
            })
            .collect()
    }

    #[test]
    fn b_is_interpolated_onto_as_times_and_the_differences_worked_by_hand() {
        // A at 0, 0.5, 1, 1.5 s; B at 0 and 1 s only, q 0 → 1 rad: B at 0.5 s is 0.5 rad;
        // A's 1.5 s lies beyond B and is not compared. A's q: 0, 0.7, 1, 9 → differences
        // 0, 0.2, 0 → RMS √(0.04/3), max 0.2. Torques: A 1, 1, 1; B 1 → 3: B at 0.5 is 2 →
        // differences 0, 1, 2 → RMS √(5/3), max 2.
        let a = states(&[
            (0.0, 0.0, 1.0),
            (0.5, 0.7, 1.0),
            (1.0, 1.0, 1.0),
            (1.5, 9.0, 1.0),
        ]);
        let b = states(&[(0.0, 0.0, 1.0), (1.0, 1.0, 3.0)]);
        let c = compare(&a, &b);
        assert_eq!((c.compared_samples, c.outside_samples), (3, 1));
        let j = &c.joints[0];
        assert_eq!(j.samples, 3);
        assert!((j.angle_rms_rad - (0.04f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((j.angle_max_rad - 0.2).abs() < 1e-12);
        assert!((j.torque_rms_nm - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(j.torque_max_nm, 2.0);
        assert_eq!(c.joints[1].angle_max_rad, 0.0);
        // A recording against itself: every difference 0.
        let same = compare(&a, &a);
        assert!(
            same.joints
                .iter()
                .all(|j| j.angle_max_rad == 0.0 && j.torque_max_nm == 0.0)
        );
        assert_eq!(same.outside_samples, 0);
        assert_eq!(csv(&same).lines().count(), 3);
    }
}
