//! A channel and its encoder (`Topic`): each message written into a buffer of ours
//! (`Payload`: CDR for the ROS 2 messages, protobuf for Foxglove's), values rounded to 10⁻⁶
//! (`r6`).

use foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use foxglove::{Context, Encode, SinkId};
use std::sync::Arc;

/// A channel of messages of type `T`, logged through a buffer of our own: the SDK's typed
/// [`foxglove::Channel::log`] builds a 256 KiB stack buffer per message, whose copy cost
/// more than all our encoding (measured: 5–8 µs a message).
pub(super) struct Topic<T> {
    pub(super) raw: Arc<foxglove::RawChannel>,
    pub(super) _type: std::marker::PhantomData<fn(T)>,
    /// Messages logged to every sink so far, and the first and last one's log time (ns).
    count: u64,
    first_ns: u64,
    last_ns: u64,
}

/// A channel's topic, message type and messages so far: a bag's `metadata.yaml`.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TopicStats {
    pub(super) topic: String,
    pub(super) type_name: String,
    pub(super) count: u64,
    pub(super) first_ns: u64,
    pub(super) last_ns: u64,
}

/// How a message goes into the buffer: CDR by our writer, protobuf by prost.
pub(super) trait Payload: Encode {
    fn write_to(&self, buf: &mut Vec<u8>) -> bool;
}

macro_rules! protobuf_payload {
    ($($t:ty),*) => {$(
        impl Payload for $t {
            fn write_to(&self, buf: &mut Vec<u8>) -> bool {
                self.encode(buf).is_ok()
            }
        }
    )*};
}
protobuf_payload!(FrameTransforms, SceneUpdate, Log);

impl<T: Payload> Topic<T> {
    /// The channel's topic, type and messages so far.
    pub(super) fn stats(&self) -> TopicStats {
        TopicStats {
            topic: self.raw.topic().to_string(),
            type_name: T::get_schema().map(|s| s.name).unwrap_or_default(),
            count: self.count,
            first_ns: self.first_ns,
            last_ns: self.last_ns,
        }
    }
}

impl<T: Payload> Topic<T> {
    pub(super) fn new(ctx: &Arc<Context>, topic: &str) -> Result<Self, foxglove::FoxgloveError> {
        Self::with_qos(ctx, topic, None)
    }

    /// The channel in a ROS 2 bag: `qos` its offered QoS (rosbag2's YAML, the channel's
    /// `offered_qos_profiles` metadata, as `ros2 bag record` writes it), or an MCAP file's
    /// channel (`None`: no metadata).
    pub(super) fn with_qos(
        ctx: &Arc<Context>,
        topic: &str,
        qos: Option<&str>,
    ) -> Result<Self, foxglove::FoxgloveError> {
        let mut b = ctx
            .channel_builder(topic)
            .schema(T::get_schema())
            .message_encoding(T::get_message_encoding());
        if let Some(q) = qos {
            b = b.add_metadata("offered_qos_profiles", q);
        }
        Ok(Self {
            raw: b.build_raw()?,
            _type: std::marker::PhantomData,
            count: 0,
            first_ns: 0,
            last_ns: 0,
        })
    }

    pub(super) fn log(&mut self, msg: &T, buf: &mut Vec<u8>, ns: u64) {
        self.log_to(msg, buf, ns, None);
    }

    /// To one sink only (`Some`: a live client), or to all.
    pub(super) fn log_to(&mut self, msg: &T, buf: &mut Vec<u8>, ns: u64, sink: Option<SinkId>) {
        buf.clear();
        // Our messages (numbers, strings, arrays) always encode into a growing Vec.
        if msg.write_to(buf) {
            self.raw
                .log_with_meta_to_sink(buf, foxglove::PartialMetadata::with_log_time(ns), sink);
            if sink.is_none() {
                if self.count == 0 {
                    self.first_ns = ns;
                }
                self.count += 1;
                self.last_ns = ns;
            }
        }
    }
}

/// A value as logged: rounded to 10⁻⁶ of its unit (finer than the encoder's 0.0015 rad, the
/// current's 2.69 mA and the CSV's 10⁻⁵), as the CSV files are; not finite (nothing to
/// report, as a mirror's goals) stays NaN.
pub(super) fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}
