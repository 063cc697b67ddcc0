//! The encoding of our own channels: JSON with a JSON Schema, numbers to 10⁻⁶ (`FixedPoint`),
//! a channel and its encoder (`Topic`).

use foxglove::bytes::BufMut;
use foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use foxglove::{Context, Encode, Schema, SinkId};
use serde::Serialize;
use std::sync::Arc;

/// A message type of ours: a JSON object with a JSON Schema.
pub(super) trait JsonMessage: Serialize {
    const NAME: &'static str;
    const SCHEMA: &'static str;
}

/// A JSON message, for a Foxglove channel.
pub(super) struct Json<T>(pub(super) T);

impl<T: JsonMessage> Encode for Json<T> {
    type Error = serde_json::Error;
    fn get_schema() -> Option<Schema> {
        Some(Schema::new(T::NAME, "jsonschema", T::SCHEMA.as_bytes()))
    }
    fn get_message_encoding() -> String {
        "json".into()
    }
    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        serde_json::to_writer(buf.writer(), &self.0)
    }
}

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

/// How a message goes into the buffer: JSON straight into the `Vec` (serde_json's fast
/// path; through [`BufMut`]'s writer every comma is a call), protobuf by prost.
pub(super) trait Payload: Encode {
    fn write_to(&self, buf: &mut Vec<u8>) -> bool;
}

impl<T: JsonMessage> Payload for Json<T> {
    fn write_to(&self, buf: &mut Vec<u8>) -> bool {
        let mut ser = serde_json::Serializer::with_formatter(buf, FixedPoint);
        self.0.serialize(&mut ser).is_ok()
    }
}

/// JSON numbers in fixed point, at most six decimals, trailing zeros dropped: the values are
/// rounded to 10⁻⁶ (or coarser) before, so this is exact for them, and it is several times
/// faster than the shortest round-trip form of every double (which dominated the cost of a
/// recording, measured with perf: docs/recordings.md).
pub(super) struct FixedPoint;

impl serde_json::ser::Formatter for FixedPoint {
    fn write_f64<W: ?Sized + std::io::Write>(&mut self, w: &mut W, v: f64) -> std::io::Result<()> {
        write_fixed6(w, v)
    }
}

/// `v` with six decimals, trailing zeros and a bare point dropped (`-0.25`, `3`, `1e-6` as
/// `0.000001`). Beyond ±9·10¹² (never a joint or contact value) it falls back to the
/// shortest form.
pub(super) fn write_fixed6<W: ?Sized + std::io::Write>(w: &mut W, v: f64) -> std::io::Result<()> {
    let scaled = (v * 1e6).round();
    if !scaled.is_finite() || scaled.abs() > 9e18 {
        return write!(w, "{v}");
    }
    let n = scaled as i64;
    let mut out = [0u8; 32];
    let mut i = out.len();
    let neg = n < 0;
    let mut u = n.unsigned_abs();
    let frac = u % 1_000_000;
    u /= 1_000_000;
    if frac != 0 {
        let mut f = frac;
        let mut digits = 6;
        while f.is_multiple_of(10) {
            f /= 10;
            digits -= 1;
        }
        for _ in 0..digits {
            i -= 1;
            out[i] = b'0' + (f % 10) as u8;
            f /= 10;
        }
        i -= 1;
        out[i] = b'.';
    }
    loop {
        i -= 1;
        out[i] = b'0' + (u % 10) as u8;
        u /= 10;
        if u == 0 {
            break;
        }
    }
    if neg {
        i -= 1;
        out[i] = b'-';
    }
    w.write_all(&out[i..])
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
        Ok(Self {
            raw: ctx
                .channel_builder(topic)
                .schema(T::get_schema())
                .message_encoding(T::get_message_encoding())
                .build_raw()?,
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
/// current's 2.69 mA and the CSV's 10⁻⁵); short numbers compress far better. Not finite
/// (nothing to report, as a mirror's goals): `null`.
pub(super) fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}
