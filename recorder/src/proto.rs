//! The bus payloads as protobuf (proto3) messages with their descriptors: the recordings'
//! default encoding, which Foxglove and every protobuf library decode from the schema alone.
//!
//! Each payload is one message whose fields are the payload's, in declaration order, numbered
//! from 1: `u64` → `uint64`, `u32` → `uint32`, `f64` → `double` (bit for bit: NaN, ±∞ and −0
//! come back as written), `[T; N]` → packed `repeated T` of exactly N values, the stream
//! source → a message `StreamSource { uint32 pid = 1; string name = 2; }`. The schema name is
//! the payload's versioned type name split at its last dot into package and message
//! (`ssgc.EsgSample.v2`: package `ssgc.EsgSample`, message `v2`), so that it is also the
//! message's full protobuf name, as MCAP's protobuf profile asks. The schema data is a
//! serialized `FileDescriptorSet` of one file.
//!
//! Fields at their default (0, +0.0, an unknown source) are not written, as proto3 does;
//! decoding takes them as default, skips unknown fields, takes the last of a repeated scalar,
//! accepts packed and unpacked arrays and refuses an array of another length.
//!
//! ```
//! use bus_schema::EsgSample;
//! use ssgc_recorder::proto::ProtoPayload;
//!
//! let esg = EsgSample { seq: 3, t_ns: 1_774_000_000_000_000_000, h1_pickoff: [0.6, 0.0, 0.8], ..EsgSample::default() };
//! let mut bytes = Vec::new();
//! esg.encode_proto(&mut bytes);
//! assert_eq!(bytes[0], 0x08); // field 1 (seq), varint
//! assert_eq!(EsgSample::decode_proto(&bytes).unwrap(), esg);
//! assert!(EsgSample::decode_proto(&bytes[..bytes.len() - 1]).is_err());
//! ```

use bus_schema::StreamSource;
use prost::encoding::{self, DecodeContext, WireType};
use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

use crate::json::DecodeError;

/// One field type of a payload in protobuf: its encoding, its decoding and its descriptor.
pub trait ProtoField: Sized {
    /// What decoding gathers before the message ends (an array counts its values).
    type Acc: Default;
    /// Writes the field `tag` (nothing at the default value of a scalar).
    fn encode(&self, tag: u32, buf: &mut Vec<u8>);
    /// Reads one occurrence of the field.
    fn merge(acc: &mut Self::Acc, wire: WireType, buf: &mut &[u8]) -> Result<(), String>;
    /// The value once the message has ended.
    fn finish(acc: Self::Acc) -> Result<Self, String>;
    /// The protobuf type, its label and, for a message, its type name.
    fn kind(package: &str) -> (Type, Label, Option<String>);
    /// Messages this field needs beside the payload's.
    fn nested() -> Option<DescriptorProto> {
        None
    }
}

/// A scalar that is also an element of a packed array.
pub trait Scalar: Copy + Default {
    /// Its protobuf type.
    const TYPE: Type;
    /// Its wire type when not packed.
    const WIRE: WireType;
    /// Writes the scalar field `tag`, always.
    fn put(&self, tag: u32, buf: &mut Vec<u8>);
    /// Writes `values` as a packed field `tag`.
    fn put_packed(values: &[Self], tag: u32, buf: &mut Vec<u8>);
    /// Reads one value of wire type `wire`.
    fn get(wire: WireType, value: &mut Self, buf: &mut &[u8]) -> Result<(), String>;
    /// The default value, bit for bit (`-0.0` is not the default of a `double`).
    fn is_default(&self) -> bool;
}

fn wire_error(e: prost::DecodeError) -> String {
    e.to_string()
}

macro_rules! scalar {
    ($ty:ty, $module:ident, $type:expr, $wire:expr, $default:expr) => {
        impl Scalar for $ty {
            const TYPE: Type = $type;
            const WIRE: WireType = $wire;
            fn put(&self, tag: u32, buf: &mut Vec<u8>) {
                encoding::$module::encode(tag, self, buf);
            }
            fn put_packed(values: &[Self], tag: u32, buf: &mut Vec<u8>) {
                encoding::$module::encode_packed(tag, values, buf);
            }
            fn get(wire: WireType, value: &mut Self, buf: &mut &[u8]) -> Result<(), String> {
                encoding::$module::merge(wire, value, buf, DecodeContext::default())
                    .map_err(wire_error)
            }
            fn is_default(&self) -> bool {
                let default: fn(&$ty) -> bool = $default;
                default(self)
            }
        }

        impl ProtoField for $ty {
            type Acc = $ty;
            fn encode(&self, tag: u32, buf: &mut Vec<u8>) {
                if !self.is_default() {
                    self.put(tag, buf);
                }
            }
            fn merge(acc: &mut $ty, wire: WireType, buf: &mut &[u8]) -> Result<(), String> {
                <$ty as Scalar>::get(wire, acc, buf)
            }
            fn finish(acc: $ty) -> Result<$ty, String> {
                Ok(acc)
            }
            fn kind(_: &str) -> (Type, Label, Option<String>) {
                ($type, Label::Optional, None)
            }
        }
    };
}

scalar!(u64, uint64, Type::Uint64, WireType::Varint, |v| *v == 0);
scalar!(u32, uint32, Type::Uint32, WireType::Varint, |v| *v == 0);
scalar!(f64, double, Type::Double, WireType::SixtyFourBit, |v| v
    .to_bits()
    == 0);

/// An array being decoded: its values so far.
pub struct Filled<T, const N: usize> {
    values: [T; N],
    n: usize,
}

impl<T: Default, const N: usize> Default for Filled<T, N> {
    fn default() -> Self {
        Self {
            values: core::array::from_fn(|_| T::default()),
            n: 0,
        }
    }
}

impl<T: Scalar, const N: usize> ProtoField for [T; N] {
    type Acc = Filled<T, N>;
    fn encode(&self, tag: u32, buf: &mut Vec<u8>) {
        T::put_packed(self, tag, buf);
    }
    fn merge(acc: &mut Self::Acc, wire: WireType, buf: &mut &[u8]) -> Result<(), String> {
        let Filled { values, n } = acc;
        let mut push = |wire: WireType, buf: &mut &[u8]| -> Result<(), String> {
            let mut v = T::default();
            T::get(wire, &mut v, buf)?;
            let slot = values
                .get_mut(*n)
                .ok_or_else(|| format!("more than {N} values"))?;
            *slot = v;
            *n += 1;
            Ok(())
        };
        if wire == WireType::LengthDelimited && T::WIRE != WireType::LengthDelimited {
            let len = encoding::decode_varint(buf).map_err(wire_error)?;
            let len = usize::try_from(len)
                .ok()
                .filter(|len| *len <= buf.len())
                .ok_or("packed values run past the message")?;
            let (mut packed, rest) = buf.split_at(len);
            while !packed.is_empty() {
                push(T::WIRE, &mut packed)?;
            }
            *buf = rest;
            Ok(())
        } else {
            push(wire, buf)
        }
    }
    fn finish(Filled { values, n }: Self::Acc) -> Result<Self, String> {
        if n == N {
            Ok(values)
        } else {
            Err(format!("{n} values, expected {N}"))
        }
    }
    fn kind(_: &str) -> (Type, Label, Option<String>) {
        (T::TYPE, Label::Repeated, None)
    }
}

/// Name of the stream source's message, beside the payload's in its package.
const STREAM_SOURCE: &str = "StreamSource";

impl ProtoField for StreamSource {
    type Acc = StreamSource;
    fn encode(&self, tag: u32, buf: &mut Vec<u8>) {
        if !self.is_known() {
            return;
        }
        let name = self.name();
        let mut len = 0;
        if self.pid != 0 {
            len += encoding::uint32::encoded_len(1, &self.pid);
        }
        if !name.is_empty() {
            len += encoding::key_len(2) + encoding::encoded_len_varint(name.len() as u64);
            len += name.len();
        }
        encoding::encode_key(tag, WireType::LengthDelimited, buf);
        encoding::encode_varint(len as u64, buf);
        if self.pid != 0 {
            encoding::uint32::encode(1, &self.pid, buf);
        }
        if !name.is_empty() {
            encoding::encode_key(2, WireType::LengthDelimited, buf);
            encoding::encode_varint(name.len() as u64, buf);
            buf.extend_from_slice(name.as_bytes());
        }
    }
    fn merge(acc: &mut StreamSource, wire: WireType, buf: &mut &[u8]) -> Result<(), String> {
        encoding::check_wire_type(WireType::LengthDelimited, wire).map_err(wire_error)?;
        let mut body = take_delimited(buf)?;
        while !body.is_empty() {
            let (tag, wire) = encoding::decode_key(&mut body).map_err(wire_error)?;
            match tag {
                1 => u32::get(wire, &mut acc.pid, &mut body).map_err(|e| format!("pid: {e}"))?,
                2 => {
                    encoding::check_wire_type(WireType::LengthDelimited, wire)
                        .map_err(wire_error)?;
                    let name = take_delimited(&mut body)?;
                    let name = std::str::from_utf8(name).map_err(|e| format!("name: {e}"))?;
                    *acc = StreamSource::new(name, acc.pid);
                }
                _ => encoding::skip_field(wire, tag, &mut body, DecodeContext::default())
                    .map_err(wire_error)?,
            }
        }
        Ok(())
    }
    fn finish(acc: StreamSource) -> Result<StreamSource, String> {
        Ok(acc)
    }
    fn kind(package: &str) -> (Type, Label, Option<String>) {
        (
            Type::Message,
            Label::Optional,
            Some(format!(".{package}.{STREAM_SOURCE}")),
        )
    }
    fn nested() -> Option<DescriptorProto> {
        Some(DescriptorProto {
            name: Some(STREAM_SOURCE.to_owned()),
            field: vec![
                field_descriptor("pid", 1, (Type::Uint32, Label::Optional, None)),
                field_descriptor("name", 2, (Type::String, Label::Optional, None)),
            ],
            ..DescriptorProto::default()
        })
    }
}

/// The bytes of a length-delimited field, `buf` moved past them.
fn take_delimited<'a>(buf: &mut &'a [u8]) -> Result<&'a [u8], String> {
    let len = encoding::decode_varint(buf).map_err(wire_error)?;
    let len = usize::try_from(len)
        .ok()
        .filter(|len| *len <= buf.len())
        .ok_or("a length-delimited field runs past the message")?;
    let (body, rest) = buf.split_at(len);
    *buf = rest;
    Ok(body)
}

/// A field's descriptor.
pub fn field_descriptor(
    name: &str,
    number: i32,
    (ty, label, type_name): (Type, Label, Option<String>),
) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.to_owned()),
        number: Some(number),
        label: Some(label as i32),
        r#type: Some(ty as i32),
        type_name,
        json_name: Some(name.to_owned()),
        ..FieldDescriptorProto::default()
    }
}

/// A bus payload that travels as a protobuf message.
pub trait ProtoPayload: Sized {
    /// The message's full protobuf name: the payload's schema name.
    const FULL_NAME: &'static str;
    /// Appends the message to `out`.
    fn encode_proto(&self, out: &mut Vec<u8>);
    /// Reads a message.
    fn decode_proto(bytes: &[u8]) -> Result<Self, DecodeError>;
    /// The descriptors of the payload's message and those it needs, in package `package`.
    fn descriptors(package: &str, message: &str) -> Vec<DescriptorProto>;

    /// The `FileDescriptorSet` of the payload, serialized: the MCAP schema data.
    fn file_descriptor_set() -> Vec<u8> {
        let (package, message) = Self::FULL_NAME
            .rsplit_once('.')
            .unwrap_or(("ssgc", Self::FULL_NAME));
        let file = FileDescriptorProto {
            name: Some(format!("{}.proto", Self::FULL_NAME)),
            package: Some(package.to_owned()),
            message_type: Self::descriptors(package, message),
            syntax: Some("proto3".to_owned()),
            ..FileDescriptorProto::default()
        };
        FileDescriptorSet { file: vec![file] }.encode_to_vec()
    }
}

/// The decoding of one field of a message: the field's name on an error.
#[doc(hidden)]
pub fn field_merge<T: ProtoField>(
    acc: &mut T::Acc,
    name: &'static str,
    wire: WireType,
    buf: &mut &[u8],
) -> Result<(), DecodeError> {
    T::merge(acc, wire, buf).map_err(|problem| DecodeError::Field {
        field: name,
        problem,
    })
}

/// A field's value at the end of its message: the field's name on an error.
#[doc(hidden)]
pub fn field_finish<T: ProtoField>(acc: T::Acc, name: &'static str) -> Result<T, DecodeError> {
    T::finish(acc).map_err(|problem| DecodeError::Field {
        field: name,
        problem,
    })
}

/// Implements [`ProtoPayload`] for a struct from the list of all its fields; called by
/// `json::payload!`, so both encodings come from the one list.
macro_rules! proto_payload {
    ($ty:ident, $name:literal, { $($f:ident : $ft:ty),* $(,)? }) => {
        impl $crate::proto::ProtoPayload for $ty {
            const FULL_NAME: &'static str = $name;

            fn encode_proto(&self, out: &mut Vec<u8>) {
                let mut tag = 0u32;
                $(
                    tag += 1;
                    <$ft as $crate::proto::ProtoField>::encode(&self.$f, tag, out);
                )*
                let _ = tag;
            }

            fn decode_proto(bytes: &[u8]) -> Result<Self, $crate::json::DecodeError> {
                use $crate::proto::ProtoField;
                let mut buf = bytes;
                $( let mut $f = <<$ft as ProtoField>::Acc as Default>::default(); )*
                while !buf.is_empty() {
                    let (tag, wire) = prost::encoding::decode_key(&mut buf)
                        .map_err(|e| $crate::json::DecodeError::Wire(e.to_string()))?;
                    let mut i = 0u32;
                    let mut known = false;
                    $(
                        i += 1;
                        if tag == i {
                            $crate::proto::field_merge::<$ft>(
                                &mut $f, stringify!($f), wire, &mut buf,
                            )?;
                            known = true;
                        }
                    )*
                    let _ = i;
                    if !known {
                        prost::encoding::skip_field(
                            wire, tag, &mut buf, prost::encoding::DecodeContext::default(),
                        )
                        .map_err(|e| $crate::json::DecodeError::Wire(e.to_string()))?;
                    }
                }
                Ok($ty {
                    $($f: $crate::proto::field_finish::<$ft>($f, stringify!($f))?,)*
                })
            }

            fn descriptors(
                package: &str,
                message: &str,
            ) -> Vec<prost_types::DescriptorProto> {
                use $crate::proto::ProtoField;
                let mut fields = Vec::new();
                let mut nested: Vec<prost_types::DescriptorProto> = Vec::new();
                $(
                    fields.push($crate::proto::field_descriptor(
                        stringify!($f),
                        fields.len() as i32 + 1,
                        <$ft as ProtoField>::kind(package),
                    ));
                    if let Some(n) = <$ft as ProtoField>::nested() {
                        if !nested.iter().any(|d| d.name == n.name) {
                            nested.push(n);
                        }
                    }
                )*
                let mut all = vec![prost_types::DescriptorProto {
                    name: Some(message.to_owned()),
                    field: fields,
                    ..prost_types::DescriptorProto::default()
                }];
                all.extend(nested);
                all
            }
        }

        #[cfg(test)]
        impl $crate::proto::testing::Random for $ty {
            fn random(next: &mut dyn FnMut() -> u64) -> Self {
                use $crate::proto::testing::Random;
                $ty { $($f: <$ft as Random>::random(next),)* }
            }
        }
    };
}
pub(crate) use proto_payload;

/// Checks that a schema's `FileDescriptorSet` describes the payload's message as this crate
/// writes it (every field with its number, name, type and label; fields it adds are skipped
/// on decoding and allowed).
pub fn check_schema<T: ProtoPayload>(data: &[u8]) -> Result<(), String> {
    let theirs =
        FileDescriptorSet::decode(data).map_err(|e| format!("not a FileDescriptorSet: {e}"))?;
    let ours = FileDescriptorSet::decode(T::file_descriptor_set().as_slice())
        .map_err(|e| format!("our own descriptor: {e}"))?;
    for file in &ours.file {
        let package = file.package();
        for message in &file.message_type {
            let found = theirs
                .file
                .iter()
                .filter(|f| f.package() == package)
                .flat_map(|f| &f.message_type)
                .find(|m| m.name == message.name)
                .ok_or_else(|| format!("no message {package}.{}", message.name()))?;
            for field in &message.field {
                let same = found.field.iter().find(|f| f.number == field.number);
                let same = same.is_some_and(|f| {
                    f.name == field.name
                        && f.r#type == field.r#type
                        && f.label == field.label
                        && f.type_name == field.type_name
                });
                if !same {
                    return Err(format!(
                        "{package}.{}: field {} ({}) differs or is missing",
                        message.name(),
                        field.number(),
                        field.name()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Random payloads for the tests: every field drawn, defaults, −0, NaN and ±∞ among them.
#[cfg(test)]
pub(crate) mod testing {
    use bus_schema::StreamSource;

    /// A value drawn from `next` (a stream of random `u64`).
    pub trait Random {
        fn random(next: &mut dyn FnMut() -> u64) -> Self;
    }

    impl Random for u64 {
        fn random(next: &mut dyn FnMut() -> u64) -> Self {
            match next() % 4 {
                0 => 0,
                1 => next() % 300,
                _ => next() >> (next() % 64),
            }
        }
    }

    impl Random for u32 {
        fn random(next: &mut dyn FnMut() -> u64) -> Self {
            u64::random(next) as u32
        }
    }

    impl Random for f64 {
        fn random(next: &mut dyn FnMut() -> u64) -> Self {
            match next() % 8 {
                0 => 0.0,
                1 => -0.0,
                2 => [
                    f64::NAN,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::MIN_POSITIVE / 3.0,
                ][(next() % 4) as usize],
                _ => f64::from_bits(next()),
            }
        }
    }

    impl Random for StreamSource {
        fn random(next: &mut dyn FnMut() -> u64) -> Self {
            const NAMES: [&str; 4] = [
                "",
                "ssgc-sim",
                "ssgc-replay",
                "ünïcödé-name-longer-than-32-bytes",
            ];
            StreamSource::new(NAMES[(next() % 4) as usize], u32::random(next))
        }
    }

    impl<T: Random, const N: usize> Random for [T; N] {
        fn random(next: &mut dyn FnMut() -> u64) -> Self {
            core::array::from_fn(|_| T::random(next))
        }
    }

    /// xorshift64 from `seed`.
    pub fn stream(seed: u64) -> impl FnMut() -> u64 {
        let mut x = seed | 1;
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::{stream, Random};
    use super::*;
    use crate::json::Payload;
    use bus_schema::{
        AidingSample, AttitudeSolution, EsgSample, ImuSample, StatusSample, TruthSample,
    };

    fn encode<T: ProtoPayload>(value: &T) -> Vec<u8> {
        let mut out = Vec::new();
        value.encode_proto(&mut out);
        out
    }

    /// Every field bit for bit: the decoded value encodes to the same bytes (an f64 is its raw
    /// bits on the wire, so NaN payloads and −0 count).
    fn round_trips<T: ProtoPayload + Random>(seed: u64) {
        let mut next = stream(seed);
        for _ in 0..3000 {
            let value = T::random(&mut next);
            let bytes = encode(&value);
            let back = T::decode_proto(&bytes).unwrap();
            assert_eq!(encode(&back), bytes, "{}", T::FULL_NAME);
        }
    }

    #[test]
    fn every_payload_round_trips_bit_for_bit() {
        round_trips::<EsgSample>(1);
        round_trips::<ImuSample>(2);
        round_trips::<AidingSample>(3);
        round_trips::<TruthSample>(4);
        round_trips::<AttitudeSolution>(5);
        round_trips::<StatusSample>(6);
        let esg = EsgSample {
            h1_pickoff: [f64::NAN, -0.0, 1.0],
            ..EsgSample::default()
        };
        let back = EsgSample::decode_proto(&encode(&esg)).unwrap();
        assert_eq!(
            back.h1_pickoff.map(f64::to_bits),
            esg.h1_pickoff.map(f64::to_bits)
        );
    }

    /// A message cut anywhere is refused, or (cut between two fields) is the message of the
    /// fields before the cut; damaged bytes never panic.
    fn cut_and_damaged<T: ProtoPayload + Random>(seed: u64) {
        let mut next = stream(seed);
        for _ in 0..100 {
            let bytes = encode(&T::random(&mut next));
            for end in 0..bytes.len() {
                if let Ok(v) = T::decode_proto(&bytes[..end]) {
                    assert_eq!(encode(&v), &bytes[..end], "{} cut at {end}", T::FULL_NAME);
                }
            }
            for _ in 0..50 {
                let mut damaged = bytes.clone();
                let i = (next() as usize) % damaged.len().max(1);
                match next() % 3 {
                    0 if !damaged.is_empty() => damaged[i] ^= 1 << (next() % 8),
                    1 => damaged.insert(i, next() as u8),
                    _ => damaged.truncate(i),
                }
                let _ = T::decode_proto(&damaged);
            }
        }
    }

    #[test]
    fn a_cut_or_damaged_message_is_refused_or_reads_what_it_holds() {
        cut_and_damaged::<EsgSample>(11);
        cut_and_damaged::<ImuSample>(12);
        cut_and_damaged::<AidingSample>(13);
        cut_and_damaged::<TruthSample>(14);
        cut_and_damaged::<AttitudeSolution>(15);
        cut_and_damaged::<StatusSample>(16);
        let esg = encode(&EsgSample {
            h1_pickoff: [0.1, 0.2, 0.3],
            ..EsgSample::default()
        });
        assert!(matches!(
            EsgSample::decode_proto(&esg[..esg.len() - 1]),
            Err(DecodeError::Field {
                field: "specific_force_mps2",
                ..
            })
        ));
    }

    /// What another protobuf writer may give: fields in any order, arrays unpacked, unknown
    /// fields of every wire type, a scalar twice (the last counts).
    #[test]
    fn other_writers_forms_of_a_message_read_the_same() {
        let want = EsgSample {
            seq: 7,
            t_ns: 1_774_000_000_000_000_000,
            h1_pickoff: [0.6, -0.0, 0.8],
            case_angle_rad: 1.5,
            flags: 3,
            ..EsgSample::default()
        };
        let mut b = Vec::new();
        encoding::uint32::encode(11, &3, &mut b); // flags
        encoding::uint64::encode(99, &12345, &mut b); // unknown varint
        encoding::encode_key(100, WireType::ThirtyTwoBit, &mut b);
        b.extend_from_slice(&[1, 2, 3, 4]);
        encoding::encode_key(101, WireType::LengthDelimited, &mut b);
        encoding::encode_varint(3, &mut b);
        b.extend_from_slice(b"abc");
        encoding::double::encode(102, &9.0, &mut b);
        for v in want.h1_pickoff {
            encoding::double::encode(4, &v, &mut b); // unpacked
        }
        encoding::double::encode(5, &0.5, &mut b);
        encoding::double::encode(5, &1.5, &mut b); // the last counts
        encoding::uint64::encode(2, &want.t_ns, &mut b);
        encoding::uint64::encode(1, &7, &mut b);
        encoding::double::encode_packed(10, &[0.0; 3], &mut b);
        assert_eq!(EsgSample::decode_proto(&b).unwrap(), want);

        let mut two = Vec::new();
        encoding::double::encode_packed(4, &[1.0, 2.0], &mut two);
        encoding::double::encode_packed(10, &[0.0; 3], &mut two);
        let e = EsgSample::decode_proto(&two).unwrap_err();
        assert_eq!(e.to_string(), "field \"h1_pickoff\": 2 values, expected 3");
        let mut four = Vec::new();
        encoding::double::encode_packed(4, &[1.0; 4], &mut four);
        assert!(matches!(
            EsgSample::decode_proto(&four),
            Err(DecodeError::Field {
                field: "h1_pickoff",
                ..
            })
        ));
        let mut wrong_wire = Vec::new();
        encoding::double::encode(1, &1.0, &mut wrong_wire);
        assert!(matches!(
            EsgSample::decode_proto(&wrong_wire),
            Err(DecodeError::Field { field: "seq", .. })
        ));
        assert!(matches!(
            EsgSample::decode_proto(&[0x00]),
            Err(DecodeError::Wire(_))
        ));
        let source = StatusSample {
            esg_source: StreamSource::new("ssgc-sim", 42),
            ..StatusSample::default()
        };
        let back = StatusSample::decode_proto(&encode(&source)).unwrap();
        assert_eq!(back.esg_source, source.esg_source);
    }

    fn descriptor_of<T: ProtoPayload + Payload>() {
        let set = FileDescriptorSet::decode(T::file_descriptor_set().as_slice()).unwrap();
        let file = &set.file[0];
        let message = &file.message_type[0];
        assert_eq!(
            format!("{}.{}", file.package(), message.name()),
            <T as Payload>::SCHEMA_NAME
        );
        let numbers: Vec<i32> = message.field.iter().map(|f| f.number()).collect();
        assert_eq!(numbers, (1..=numbers.len() as i32).collect::<Vec<_>>());
        let schema = T::json_schema();
        let json_names: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
        let mut proto_names: Vec<&str> = message.field.iter().map(|f| f.name()).collect();
        proto_names.sort_unstable();
        let mut json_names: Vec<&str> = json_names.iter().map(|s| s.as_str()).collect();
        json_names.sort_unstable();
        assert_eq!(proto_names, json_names);
        assert_eq!(check_schema::<T>(&T::file_descriptor_set()), Ok(()));
    }

    #[test]
    fn each_descriptor_names_the_schema_and_numbers_the_fields_in_order() {
        descriptor_of::<EsgSample>();
        descriptor_of::<ImuSample>();
        descriptor_of::<AidingSample>();
        descriptor_of::<TruthSample>();
        descriptor_of::<AttitudeSolution>();
        descriptor_of::<StatusSample>();
        let mut set =
            FileDescriptorSet::decode(EsgSample::file_descriptor_set().as_slice()).unwrap();
        set.file[0].message_type[0].field[3].r#type = Some(Type::Float as i32);
        let e = check_schema::<EsgSample>(&set.encode_to_vec()).unwrap_err();
        assert!(e.contains("field 4 (h1_pickoff)"), "{e}");
        assert!(check_schema::<EsgSample>(b"not a descriptor").is_err());
        assert!(check_schema::<EsgSample>(&ImuSample::file_descriptor_set()).is_err());
    }
}
