//! A ROS 2 bag (`--rosbag DIR`): the directory `ros2 bag record -s mcap` writes — one MCAP
//! file with the `ros2` profile, `DIR/NAME_0.mcap`, and `DIR/metadata.yaml` — so that
//! `ros2 bag info`, `ros2 bag play` and rosbag2 readers (the `rosbags` library) take it as
//! it is.
//!
//! `metadata.yaml` is rosbag2's version 5 (Humble's; Iron, Jazzy and Kilted read it too:
//! a reader takes every version up to its own): storage `mcap`, every topic `cdr`; no
//! offered QoS (the player's defaults: reliable, volatile) but for `/robot_description`,
//! offered as `robot_state_publisher` offers it — reliable, transient local, keep last 1 —
//! so that a subscriber that joins after the start of `ros2 bag play` still gets the model;
//! no compression of the bag's files (the MCAP's chunks are zstd, which the MCAP storage
//! reads itself). The directory is written as `DIR.part` and renamed to `DIR` when it is
//! finished, as a `--mcap` file is.

use super::RecordError;
use super::encoding::TopicStats;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A bag directory being written.
#[derive(Debug)]
pub(super) struct Bag {
    /// The directory the user named.
    pub(super) dir: PathBuf,
    /// Where it is written until finished (`DIR.part`).
    pub(super) part_dir: PathBuf,
    /// The MCAP file's name in it (`NAME_0.mcap`).
    pub(super) file_name: String,
}

impl Bag {
    /// Creates `DIR.part`; refuses a `DIR` that exists (as `ros2 bag record` does).
    pub(super) fn create(dir: &Path) -> Result<Self, RecordError> {
        let exists = |path: &Path, what: &str| RecordError::Exists {
            path: path.to_path_buf(),
            what: what.to_string(),
        };
        if dir.exists() {
            return Err(exists(
                dir,
                "exists; name a new directory (as ros2 bag record does)",
            ));
        }
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| !n.is_empty() && n != "..")
            .ok_or_else(|| exists(dir, "names no directory"))?;
        let part_dir = super::part_path(dir);
        if part_dir.exists() {
            return Err(exists(
                &part_dir,
                "exists (an interrupted recording?); remove it first",
            ));
        }
        std::fs::create_dir(&part_dir).map_err(|source| RecordError::Create {
            flag: "--rosbag",
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            part_dir,
            file_name: format!("{name}_0.mcap"),
        })
    }

    /// The MCAP file's path while it is written.
    pub(super) fn file(&self) -> PathBuf {
        self.part_dir.join(&self.file_name)
    }

    /// Removes `DIR.part` and everything in it.
    pub(super) fn remove(&self) {
        let _ = std::fs::remove_dir_all(&self.part_dir);
    }

    /// Writes `metadata.yaml` for these channels and renames `DIR.part` to `DIR`.
    pub(super) fn finish(&self, topics: &[TopicStats]) -> std::io::Result<()> {
        let yaml = metadata_yaml(&self.file_name, topics);
        let path = self.part_dir.join("metadata.yaml");
        std::fs::write(&path, yaml)?;
        std::fs::File::open(&path)?.sync_all()?;
        std::fs::rename(&self.part_dir, &self.dir)
    }
}

/// A YAML scalar, double-quoted: a JSON string is one.
fn quoted(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

/// The QoS a topic is offered with in the bag (rosbag2's YAML of a list of profiles, as a
/// string; empty: the player's defaults). `/robot_description` as `robot_state_publisher`
/// publishes it: history keep last (1), depth 1, reliable (1), transient local (1), the
/// durations infinite as rmw writes them (2147483647 s, 4294967295 ns), liveliness
/// automatic (1).
pub(super) fn offered_qos(topic: &str) -> &'static str {
    match topic {
        "/robot_description" => {
            "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
        }
        _ => "",
    }
}

/// rosbag2's `metadata.yaml` (version 5) of one MCAP file holding `topics`.
pub(super) fn metadata_yaml(file_name: &str, topics: &[TopicStats]) -> String {
    let logged: Vec<&TopicStats> = topics.iter().filter(|t| t.count > 0).collect();
    let start = logged.iter().map(|t| t.first_ns).min().unwrap_or(0);
    let end = logged.iter().map(|t| t.last_ns).max().unwrap_or(0);
    let count: u64 = topics.iter().map(|t| t.count).sum();
    let duration = end - start;
    let mut y = String::new();
    // Writing into a String cannot fail.
    let _ = write!(
        y,
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  \
         duration:\n    nanoseconds: {duration}\n  starting_time:\n    \
         nanoseconds_since_epoch: {start}\n  message_count: {count}\n  topics_with_message_count:\n"
    );
    for t in topics {
        let _ = write!(
            y,
            "    - topic_metadata:\n        name: {}\n        type: {}\n        \
             serialization_format: cdr\n        offered_qos_profiles: {}\n      \
             message_count: {}\n",
            quoted(&t.topic),
            quoted(&t.type_name),
            quoted(offered_qos(&t.topic)),
            t.count
        );
    }
    let f = quoted(file_name);
    let _ = write!(
        y,
        "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {f}\n  \
         files:\n    - path: {f}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      \
         duration:\n        nanoseconds: {duration}\n      message_count: {count}\n"
    );
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_is_rosbag2s_version_5_as_written_by_hand() {
        let t = |topic: &str, ty: &str, count, first_ns, last_ns| TopicStats {
            topic: topic.into(),
            type_name: ty.into(),
            count,
            first_ns,
            last_ns,
        };
        let y = metadata_yaml(
            "b_0.mcap",
            &[
                t("/a", "std_msgs/msg/String", 2, 10, 30),
                t("/b", "pipesnake_msgs/msg/Bus", 0, 0, 0),
                t("/c", "rcl_interfaces/msg/Log", 1, 5, 5),
            ],
        );
        let want = r#"rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 25
  starting_time:
    nanoseconds_since_epoch: 5
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: "/a"
        type: "std_msgs/msg/String"
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: 2
    - topic_metadata:
        name: "/b"
        type: "pipesnake_msgs/msg/Bus"
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: 0
    - topic_metadata:
        name: "/c"
        type: "rcl_interfaces/msg/Log"
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: 1
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - "b_0.mcap"
  files:
    - path: "b_0.mcap"
      starting_time:
        nanoseconds_since_epoch: 5
      duration:
        nanoseconds: 25
      message_count: 3
"#;
        assert_eq!(y, want);
        // The robot model is offered latched, in rosbag2's quoted YAML (JSON's escapes).
        let y = metadata_yaml(
            "b_0.mcap",
            &[t("/robot_description", "std_msgs/msg/String", 1, 0, 0)],
        );
        assert!(
            y.contains("offered_qos_profiles: \"- history: 1\\n  depth: 1\\n  reliability: 1\\n  durability: 1\\n"),
            "{y}"
        );
    }
}
