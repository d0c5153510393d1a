//! The bus payloads as JSON messages with a JSON Schema: what Foxglove decodes without a plugin.
//!
//! Every field is written under its Rust name, in declaration order. Numbers are exact:
//! `u32`/`u64` as JSON integers, `f64` in shortest round-trip form (serde_json's `ryu` on the
//! way out, its `float_roundtrip` parser on the way in), so a sample comes back bit for bit.
//! JSON has no NaN or infinity: NaN (the bus's "no value") is written `null`, ±∞ as the strings
//! `"Infinity"` / `"-Infinity"`. Decoding is strict: every field present, no unknown field,
//! arrays of the exact length.
//!
//! ```
//! use bus_schema::EsgSample;
//! use ssgc_recorder::json::{self, Payload};
//!
//! let esg = EsgSample { seq: 3, t_ns: 1_774_000_000_000_000_000, h1_pickoff: [0.6, 0.0, 0.8], ..EsgSample::default() };
//! let text = json::encode(&esg).unwrap();
//! assert!(text.starts_with(r#"{"seq":3,"t_ns":1774000000000000000,"#));
//! assert_eq!(EsgSample::decode(&text).unwrap(), esg);
//! ```

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde::ser::{SerializeSeq, SerializeStruct};
use serde::{Serialize, Serializer};
use serde_json::{Map, Value};

use bus_schema::{
    AidingSample, AttitudeSolution, EsgSample, ImuSample, StatusSample, StreamSource, TruthSample,
};

/// Why a message (JSON or protobuf) does not decode into its payload.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// Not protobuf of the payload's message (a damaged key, a field cut short).
    #[error("not protobuf of this message: {0}")]
    Wire(String),
    /// Not JSON at all.
    #[error("not JSON: {0}")]
    Syntax(String),
    /// Valid JSON, but not an object.
    #[error("not a JSON object")]
    NotObject,
    /// A field of the payload is missing.
    #[error("field {0:?} missing")]
    Missing(&'static str),
    /// A field the payload does not have.
    #[error("unknown field {0:?}")]
    Unknown(String),
    /// A field holds a value of the wrong type or range.
    #[error("field {field:?}: {problem}")]
    Field {
        /// The field name.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
}

/// One field type of a payload: its JSON form both ways and its JSON Schema.
pub trait Field: Sized {
    /// Writes the value.
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error>;
    /// Reads the value; `Err` says what is wrong.
    fn read(v: &Value) -> Result<Self, String>;
    /// Reads the value straight from the parser, with the rules of [`Field::read`].
    fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
    /// Reads the value in the form [`Field::write`] gives it, or `None` (then the strict decoder
    /// decides); never accepts what [`Field::deserialize`] refuses.
    fn scan(c: &mut Scan<'_>) -> Option<Self>;
    /// The JSON Schema of the value.
    fn schema() -> Value;
}

/// A cursor over a JSON message in the exact form this module writes (no whitespace, fields in
/// declaration order): the fast path of [`Payload::decode`]. Anything else makes it give up
/// (`None`), and the strict decoder reads the message and names what is wrong.
pub struct Scan<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Scan<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Scan { bytes, at: 0 }
    }

    /// Steps over `lit`.
    fn lit(&mut self, lit: &[u8]) -> Option<()> {
        let end = self.at.checked_add(lit.len())?;
        (self.bytes.get(self.at..end)? == lit).then(|| self.at = end)
    }

    /// Steps over `"name":`.
    fn key(&mut self, name: &str) -> Option<()> {
        self.lit(b"\"")?;
        self.lit(name.as_bytes())?;
        self.lit(b"\":")
    }

    fn peek(&self) -> Option<u8> {
        self.bytes.get(self.at).copied()
    }

    /// Digits `[0-9]+` from here; their count.
    fn digits(&mut self) -> usize {
        let n = self.bytes[self.at..]
            .iter()
            .take_while(|b| b.is_ascii_digit())
            .count();
        self.at += n;
        n
    }

    /// A JSON integer without sign or leading zero, at most `max`.
    fn unsigned(&mut self, max: u64) -> Option<u64> {
        let start = self.at;
        let n = self.digits();
        if n == 0 || (n > 1 && self.bytes[start] == b'0') {
            return None;
        }
        let mut v: u64 = 0;
        for &b in &self.bytes[start..self.at] {
            v = v.checked_mul(10)?.checked_add(u64::from(b - b'0'))?;
        }
        (v <= max).then_some(v)
    }

    /// A JSON number with a fraction or an exponent (the form of a written `f64`), `null` (NaN)
    /// or `"Infinity"` / `"-Infinity"`. Integers, out-of-range and underflowing numbers are left
    /// to the strict decoder.
    fn float(&mut self) -> Option<f64> {
        match self.peek()? {
            b'n' => return self.lit(b"null").map(|()| f64::NAN),
            b'"' => {
                if self.lit(b"\"Infinity\"").is_some() {
                    return Some(f64::INFINITY);
                }
                return self.lit(b"\"-Infinity\"").map(|()| f64::NEG_INFINITY);
            }
            _ => {}
        }
        let start = self.at;
        if self.peek() == Some(b'-') {
            self.at += 1;
        }
        let int = self.at;
        let n = self.digits();
        if n == 0 || (n > 1 && self.bytes[int] == b'0') {
            return None;
        }
        let mut real = false;
        let mut mantissa_end = self.at;
        if self.peek() == Some(b'.') {
            self.at += 1;
            if self.digits() == 0 {
                return None;
            }
            mantissa_end = self.at;
            real = true;
        }
        if matches!(self.peek(), Some(b'e' | b'E')) {
            self.at += 1;
            if matches!(self.peek(), Some(b'+' | b'-')) {
                self.at += 1;
            }
            if self.digits() == 0 {
                return None;
            }
            real = true;
        }
        if !real {
            return None;
        }
        let token = &self.bytes[start..self.at];
        // SAFETY: the token is the ASCII bytes `-0-9.eE+` just matched, so valid UTF-8.
        let token = unsafe { std::str::from_utf8_unchecked(token) };
        // The standard parser rounds correctly, as serde_json's `float_roundtrip` does.
        let v: f64 = token.parse().ok()?;
        let underflow = || {
            self.bytes[int..mantissa_end]
                .iter()
                .any(|b| (b'1'..=b'9').contains(b))
        };
        (v.is_finite() && (v != 0.0 || !underflow())).then_some(v)
    }

    /// A JSON string without escapes or control characters.
    fn string(&mut self) -> Option<&'a str> {
        self.lit(b"\"")?;
        let start = self.at;
        while let Some(b) = self.peek() {
            match b {
                b'"' => {
                    let s = std::str::from_utf8(&self.bytes[start..self.at]).ok()?;
                    self.at += 1;
                    return Some(s);
                }
                b'\\' | 0..=0x1f => return None,
                _ => self.at += 1,
            }
        }
        None
    }

    fn at_end(&self) -> bool {
        self.at == self.bytes.len()
    }
}

/// [`Field::deserialize`] as a seed.
struct Typed<T>(PhantomData<T>);

impl<'de, T: Field> DeserializeSeed<'de> for Typed<T> {
    type Value = T;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<T, D::Error> {
        T::deserialize(d)
    }
}

/// An unsigned integer of at most `max`.
struct Unsigned(u64, &'static str);

impl Visitor<'_> for Unsigned {
    type Value = u64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(self.1)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
        if v <= self.0 {
            Ok(v)
        } else {
            Err(E::invalid_value(de::Unexpected::Unsigned(v), &self))
        }
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<u64, E> {
        u64::try_from(v)
            .map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))
            .and_then(|v| self.visit_u64(v))
    }
}

/// A number, `null` (NaN) or `"Infinity"` / `"-Infinity"`.
struct Float;

impl Visitor<'_> for Float {
    type Value = f64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number, null or ±Infinity")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_unit<E: de::Error>(self) -> Result<f64, E> {
        Ok(f64::NAN)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        match v {
            "Infinity" => Ok(f64::INFINITY),
            "-Infinity" => Ok(f64::NEG_INFINITY),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
}

/// An array of exactly `N` elements.
struct Array<T, const N: usize>(PhantomData<T>);

impl<'de, T: Field + Copy + Default, const N: usize> Visitor<'de> for Array<T, N> {
    type Value = [T; N];
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "an array of {N} elements")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let mut out = [T::default(); N];
        for (i, slot) in out.iter_mut().enumerate() {
            *slot = seq
                .next_element_seed(Typed::<T>(PhantomData))?
                .ok_or_else(|| de::Error::custom(format!("{i} elements instead of {N}")))?;
        }
        if seq.next_element::<IgnoredAny>()?.is_some() {
            return Err(de::Error::custom(format!("more than {N} elements")));
        }
        Ok(out)
    }
}

/// `{"pid": …, "name": "…"}`.
struct Source;

impl<'de> Visitor<'de> for Source {
    type Value = StreamSource;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object with pid and name")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<StreamSource, A::Error> {
        let (mut pid, mut name) = (None, None::<String>);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "pid" => pid = Some(map.next_value_seed(Typed::<u32>(PhantomData))?),
                "name" => name = Some(map.next_value()?),
                other => return Err(de::Error::unknown_field(other, &["pid", "name"])),
            }
        }
        let pid = pid.ok_or_else(|| de::Error::missing_field("pid"))?;
        let name = name.ok_or_else(|| de::Error::missing_field("name"))?;
        if pid == 0 && name.is_empty() {
            return Ok(StreamSource::default());
        }
        Ok(StreamSource::new(&name, pid))
    }
}

/// A payload's field name, looked up in its list without allocating.
struct Key(&'static [&'static str]);

impl<'de> DeserializeSeed<'de> for Key {
    type Value = Result<usize, String>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_str(self)
    }
}

impl Visitor<'_> for Key {
    type Value = Result<usize, String>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a field name")
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
        Ok(self
            .0
            .iter()
            .position(|n| *n == v)
            .ok_or_else(|| v.to_owned()))
    }
}

impl Field for u64 {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u64(*self)
    }
    fn read(v: &Value) -> Result<Self, String> {
        v.as_u64()
            .ok_or_else(|| format!("{v} is not an unsigned 64-bit integer"))
    }
    fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_u64(Unsigned(u64::MAX, "an unsigned 64-bit integer"))
    }
    fn scan(c: &mut Scan<'_>) -> Option<Self> {
        c.unsigned(u64::MAX)
    }
    fn schema() -> Value {
        serde_json::json!({"type": "integer", "minimum": 0})
    }
}

impl Field for u32 {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u32(*self)
    }
    fn read(v: &Value) -> Result<Self, String> {
        v.as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .ok_or_else(|| format!("{v} is not an unsigned 32-bit integer"))
    }
    fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_u64(Unsigned(u32::MAX.into(), "an unsigned 32-bit integer"))
            .map(|v| v as u32)
    }
    fn scan(c: &mut Scan<'_>) -> Option<Self> {
        c.unsigned(u32::MAX.into()).map(|v| v as u32)
    }
    fn schema() -> Value {
        serde_json::json!({"type": "integer", "minimum": 0, "maximum": u32::MAX})
    }
}

impl Field for f64 {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.is_finite() {
            s.serialize_f64(*self)
        } else if self.is_nan() {
            s.serialize_none()
        } else if *self > 0.0 {
            s.serialize_str("Infinity")
        } else {
            s.serialize_str("-Infinity")
        }
    }
    fn read(v: &Value) -> Result<Self, String> {
        match v {
            Value::Number(n) => n.as_f64().ok_or_else(|| format!("{n} is not a number")),
            Value::Null => Ok(f64::NAN),
            Value::String(s) if s == "Infinity" => Ok(f64::INFINITY),
            Value::String(s) if s == "-Infinity" => Ok(f64::NEG_INFINITY),
            other => Err(format!("{other} is not a number, null or ±Infinity")),
        }
    }
    fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(Float)
    }
    fn scan(c: &mut Scan<'_>) -> Option<Self> {
        c.float()
    }
    fn schema() -> Value {
        serde_json::json!({
            "type": ["number", "null", "string"],
            "description": "null: NaN (no value); \"Infinity\"/\"-Infinity\": ±∞"
        })
    }
}

/// A stream's producer as `{"pid": …, "name": "…"}`.
impl Field for StreamSource {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("StreamSource", 2)?;
        st.serialize_field("pid", &self.pid)?;
        st.serialize_field("name", self.name())?;
        st.end()
    }
    fn read(v: &Value) -> Result<Self, String> {
        let obj = v
            .as_object()
            .ok_or_else(|| format!("{v} is not an object"))?;
        let pid = obj
            .get("pid")
            .map(u32::read)
            .ok_or("no pid")?
            .map_err(|e| format!("pid: {e}"))?;
        let name = obj
            .get("name")
            .and_then(Value::as_str)
            .ok_or("no name string")?;
        if pid == 0 && name.is_empty() {
            return Ok(StreamSource::default());
        }
        Ok(StreamSource::new(name, pid))
    }
    fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(Source)
    }
    fn scan(c: &mut Scan<'_>) -> Option<Self> {
        c.lit(b"{")?;
        c.key("pid")?;
        let pid = u32::scan(c)?;
        c.lit(b",")?;
        c.key("name")?;
        let name = c.string()?;
        c.lit(b"}")?;
        if pid == 0 && name.is_empty() {
            return Some(StreamSource::default());
        }
        Some(StreamSource::new(name, pid))
    }
    fn schema() -> Value {
        serde_json::json!({
            "type": "object",
            "properties": {"pid": {"type": "integer"}, "name": {"type": "string"}},
            "required": ["pid", "name"],
            "additionalProperties": false
        })
    }
}

impl<T: Field + Copy + Default, const N: usize> Field for [T; N] {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(N))?;
        for x in self {
            seq.serialize_element(&Ser(x))?;
        }
        seq.end()
    }
    fn read(v: &Value) -> Result<Self, String> {
        let items = v.as_array().ok_or_else(|| format!("{v} is not an array"))?;
        if items.len() != N {
            return Err(format!("{} elements instead of {N}", items.len()));
        }
        let mut values = Vec::with_capacity(N);
        for (i, item) in items.iter().enumerate() {
            values.push(T::read(item).map_err(|e| format!("[{i}]: {e}"))?);
        }
        values
            .try_into()
            .map_err(|_| format!("{} elements instead of {N}", items.len()))
    }
    fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_tuple(N, Array::<T, N>(PhantomData))
    }
    fn scan(c: &mut Scan<'_>) -> Option<Self> {
        c.lit(b"[")?;
        let mut out = [T::default(); N];
        for (i, slot) in out.iter_mut().enumerate() {
            if i > 0 {
                c.lit(b",")?;
            }
            *slot = T::scan(c)?;
        }
        c.lit(b"]")?;
        Some(out)
    }
    fn schema() -> Value {
        serde_json::json!({"type": "array", "items": T::schema(), "minItems": N, "maxItems": N})
    }
}

/// Serializes a [`Field`].
struct Ser<'a, T>(&'a T);

impl<T: Field> Serialize for Ser<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.write(s)
    }
}

/// A bus payload that travels as JSON.
pub trait Payload: Sized {
    /// The schema name: the payload's versioned iceoryx2 type name.
    const SCHEMA_NAME: &'static str;
    /// Writes the payload as a JSON object.
    fn write_json<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error>;
    /// Reads the payload from a JSON object (strict).
    fn from_value(v: &Value) -> Result<Self, DecodeError>;
    /// Reads the payload straight from the parser, with the rules of [`Payload::from_value`];
    /// the first problem found is left in `problem`.
    fn deserialize_typed<'de, D: Deserializer<'de>>(
        d: D,
        problem: &mut Option<DecodeError>,
    ) -> Result<Self, D::Error>;
    /// Reads a message in the exact form [`Payload::write_json`] gives it (see [`Scan`]), or
    /// `None`.
    fn scan(text: &str) -> Option<Self> {
        Self::scan_bytes(text.as_bytes())
    }
    /// [`Payload::scan`] of the message's bytes (no UTF-8 check of the whole message first).
    fn scan_bytes(bytes: &[u8]) -> Option<Self>;
    /// The JSON Schema of the payload.
    fn json_schema() -> Value;

    /// Decodes a JSON message, without building a [`Value`] tree: the message as written by
    /// this module by [`Payload::scan`], any other by the strict decoder.
    fn decode(text: &str) -> Result<Self, DecodeError> {
        if let Some(v) = Self::scan(text) {
            return Ok(v);
        }
        Self::decode_strict(text)
    }

    /// [`Payload::decode`] without the fast path.
    fn decode_strict(text: &str) -> Result<Self, DecodeError> {
        let mut problem = None;
        let mut de = serde_json::Deserializer::from_str(text);
        let value = Self::deserialize_typed(&mut de, &mut problem).and_then(|v| {
            de.end()?;
            Ok(v)
        });
        value.map_err(|e| match problem {
            Some(p) => p,
            None if e.classify() == serde_json::error::Category::Data => DecodeError::NotObject,
            None => DecodeError::Syntax(e.to_string()),
        })
    }
}

/// Serializes a [`Payload`].
pub struct Json<'a, T>(pub &'a T);

impl<T: Payload> Serialize for Json<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.write_json(s)
    }
}

/// The JSON message of a payload.
pub fn encode<T: Payload>(value: &T) -> Result<String, serde_json::Error> {
    serde_json::to_string(&Json(value))
}

/// Appends the JSON message of a payload to `out` (reused between messages).
pub fn encode_into<T: Payload>(value: &T, out: &mut Vec<u8>) -> Result<(), serde_json::Error> {
    serde_json::to_writer(out, &Json(value))
}

/// The JSON Schema of a payload as bytes, as stored in the MCAP schema record.
pub fn schema_bytes<T: Payload>() -> Vec<u8> {
    serde_json::to_vec(&T::json_schema()).unwrap_or_default()
}

fn field<T: Field>(obj: &Map<String, Value>, name: &'static str) -> Result<T, DecodeError> {
    let v = obj.get(name).ok_or(DecodeError::Missing(name))?;
    T::read(v).map_err(|problem| DecodeError::Field {
        field: name,
        problem,
    })
}

/// Implements [`Payload`] and [`crate::proto::ProtoPayload`] for a struct from the list of all
/// its fields (a missing field is a compile error in the struct literal of `from_value`).
macro_rules! payload {
    ($ty:ident, $name:literal, { $($f:ident : $ft:ty),* $(,)? }) => {
        crate::proto::proto_payload!($ty, $name, { $($f : $ft),* });

        impl Payload for $ty {
            const SCHEMA_NAME: &'static str = $name;

            fn write_json<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                const N: usize = [$(stringify!($f)),*].len();
                let mut st = s.serialize_struct(stringify!($ty), N)?;
                $( st.serialize_field(stringify!($f), &Ser::<$ft>(&self.$f))?; )*
                st.end()
            }

            fn from_value(v: &Value) -> Result<Self, DecodeError> {
                const NAMES: &[&str] = &[$(stringify!($f)),*];
                let obj = v.as_object().ok_or(DecodeError::NotObject)?;
                if let Some(k) = obj.keys().find(|k| !NAMES.contains(&k.as_str())) {
                    return Err(DecodeError::Unknown(k.clone()));
                }
                Ok($ty { $($f: field::<$ft>(obj, stringify!($f))?,)* })
            }

            fn deserialize_typed<'de, D: Deserializer<'de>>(
                d: D,
                problem: &mut Option<DecodeError>,
            ) -> Result<Self, D::Error> {
                const NAMES: &[&str] = &[$(stringify!($f)),*];
                struct V<'p>(&'p mut Option<DecodeError>);
                impl<'de> Visitor<'de> for V<'_> {
                    type Value = $ty;
                    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                        f.write_str("a JSON object")
                    }
                    #[allow(unused_assignments)]
                    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<$ty, A::Error> {
                        $( let mut $f: Option<$ft> = None; )*
                        while let Some(key) = map.next_key_seed(Key(NAMES))? {
                            let index = match key {
                                Ok(i) => i,
                                Err(name) => {
                                    let e = de::Error::custom(format!("unknown field {name:?}"));
                                    *self.0 = Some(DecodeError::Unknown(name));
                                    return Err(e);
                                }
                            };
                            let mut i = 0usize;
                            $(
                                if index == i {
                                    let v = map
                                        .next_value_seed(Typed::<$ft>(PhantomData))
                                        .map_err(|e| {
                                            *self.0 = Some(DecodeError::Field {
                                                field: stringify!($f),
                                                problem: e.to_string(),
                                            });
                                            e
                                        })?;
                                    if $f.replace(v).is_some() {
                                        *self.0 = Some(DecodeError::Field {
                                            field: stringify!($f),
                                            problem: "given twice".to_owned(),
                                        });
                                        return Err(de::Error::duplicate_field(stringify!($f)));
                                    }
                                }
                                i += 1;
                            )*
                        }
                        Ok($ty {
                            $($f: match $f {
                                Some(v) => v,
                                None => {
                                    *self.0 = Some(DecodeError::Missing(stringify!($f)));
                                    return Err(de::Error::missing_field(stringify!($f)));
                                }
                            },)*
                        })
                    }
                    fn visit_seq<A: SeqAccess<'de>>(self, _: A) -> Result<$ty, A::Error> {
                        *self.0 = Some(DecodeError::NotObject);
                        Err(de::Error::custom("not a JSON object"))
                    }
                }
                d.deserialize_map(V(problem))
            }

            fn scan_bytes(bytes: &[u8]) -> Option<Self> {
                let mut c = Scan::new(bytes);
                c.lit(b"{")?;
                let mut first = true;
                $(
                    if !first {
                        c.lit(b",")?;
                    }
                    first = false;
                    c.key(stringify!($f))?;
                    let $f = <$ft as Field>::scan(&mut c)?;
                )*
                let _ = first;
                c.lit(b"}")?;
                c.at_end().then_some($ty { $($f,)* })
            }

            fn json_schema() -> Value {
                let mut properties = Map::new();
                $( properties.insert(stringify!($f).to_owned(), <$ft as Field>::schema()); )*
                serde_json::json!({
                    "$schema": "https://json-schema.org/draft/2020-12/schema",
                    "title": $name,
                    "type": "object",
                    "properties": properties,
                    "required": [$(stringify!($f)),*],
                    "additionalProperties": false,
                })
            }
        }
    };
}

payload!(EsgSample, "ssgc.EsgSample.v2", {
    seq: u64, t_ns: u64, publish_mono_ns: u64, h1_pickoff: [f64; 3], case_angle_rad: f64,
    mount_azimuth_rad: f64, mount_tilt_rad: f64, roll_rad: f64, pitch_rad: f64,
    specific_force_mps2: [f64; 3], flags: u32, reserved: u32,
});

payload!(ImuSample, "ssgc.ImuSample.v1", {
    seq: u64, t_ns: u64, publish_mono_ns: u64, interval_ns: u64, delta_theta_rad: [f64; 3],
    delta_v_mps: [f64; 3], flags: u32, reserved: u32,
});

payload!(AidingSample, "ssgc.AidingSample.v2", {
    seq: u64, t_ns: u64, publish_mono_ns: u64, lat_rad: f64, lon_rad: f64, height_m: f64,
    position_sigma_m: f64, ref_heading_rad: f64, ref_heading_sigma_rad: f64,
    velocity_north_mps: f64, velocity_east_mps: f64, flags: u32, reserved: u32,
});

payload!(TruthSample, "ssgc.TruthSample.v1", {
    seq: u64, t_ns: u64, publish_mono_ns: u64, heading_rad: f64, pitch_rad: f64, roll_rad: f64,
    lat_rad: f64, lon_rad: f64, h1_inertial: [f64; 3], coefficients_deg_h: [f64; 12],
    misalignment_rad: [f64; 3], c_enh_deg_h: [f64; 3],
});

payload!(AttitudeSolution, "ssgc.AttitudeSolution.v3", {
    seq: u64, t_ns: u64, publish_mono_ns: u64, heading_rad: f64, heading_sigma_rad: f64,
    pitch_rad: f64, roll_rad: f64, mode: u32, flags: u32, source_seq: u64,
    source_publish_mono_ns: u64, heading_rate_rad_s: f64, roll_sigma_rad: f64,
    pitch_sigma_rad: f64,
});

payload!(StatusSample, "ssgc.StatusSample.v3", {
    seq: u64, t_ns: u64, publish_mono_ns: u64, mode: u32, mode_reason: u32, uptime_s: f64,
    esg_processed: u64, aiding_processed: u64, esg_missed: u64, aiding_missed: u64,
    rejected: [u64; bus_schema::RejectReason::COUNT], esg_stale_events: u64,
    aiding_stale_events: u64, deadline_misses: u64, gated_innovations: u64, step_p50_ns: u64,
    step_p99_ns: u64, step_max_ns: u64, update_p50_ns: u64, update_p99_ns: u64,
    update_max_ns: u64, coefficients_deg_h: [f64; 12], coefficients_sigma_deg_h: [f64; 12],
    misalignment_rad: [f64; 3], misalignment_sigma_rad: [f64; 3], c_enh_deg_h: [f64; 3],
    c_enh_sigma_deg_h: [f64; 3], heading_rad: f64, heading_sigma_rad: f64,
    innovation_z: [f64; 2], nis: f64, esg_source: StreamSource, aiding_source: StreamSource,
    clock_jumps: u64, imu_processed: u64, imu_missed: u64, imu_stale_events: u64,
    imu_unpaired: u64, esg_without_imu: u64, imu_source: StreamSource, roll_rad: f64,
    pitch_rad: f64, roll_sigma_rad: f64, pitch_sigma_rad: f64, vertical_source: u32,
    reserved: u32,
});

#[cfg(test)]
mod tests {
    use super::*;

    /// f64 values that stress the shortest round-trip form and the parser.
    fn hard_values(seed: u64) -> impl Iterator<Item = f64> {
        let fixed = [
            0.0,
            -0.0,
            1.0 / 3.0,
            core::f64::consts::PI,
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 3.0, // subnormal
            f64::MAX,
            -f64::MAX,
            f64::EPSILON,
            1e-300,
            9.007_199_254_740_993e15,
            0.1 + 0.2,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut x = seed | 1;
        let random = (0..20_000).map(move |_| {
            // xorshift64: arbitrary bit patterns, NaN excluded (compared apart).
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if v.is_nan() {
                1.5
            } else {
                v
            }
        });
        fixed.into_iter().chain(random)
    }

    #[test]
    fn every_f64_comes_back_bit_for_bit() {
        for v in hard_values(0x9E37_79B9_7F4A_7C15) {
            let text = serde_json::to_string(&Ser(&v)).unwrap();
            let back = f64::read(&serde_json::from_str(&text).unwrap()).unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:e} written as {text}");
        }
        let nan = serde_json::to_string(&Ser(&f64::NAN)).unwrap();
        assert_eq!(nan, "null");
        assert!(f64::read(&Value::Null).unwrap().is_nan());
    }

    #[test]
    fn every_payload_round_trips_exactly() {
        let mut values = hard_values(42);
        let mut f = || values.next().unwrap();
        let esg = EsgSample {
            seq: u64::MAX,
            t_ns: 1_774_000_000_123_456_789,
            publish_mono_ns: 17,
            h1_pickoff: [f(), f(), f()],
            case_angle_rad: f(),
            mount_azimuth_rad: f(),
            mount_tilt_rad: f(),
            roll_rad: f(),
            pitch_rad: f(),
            specific_force_mps2: [f(), f(), f()],
            flags: u32::MAX,
            reserved: 7,
        };
        assert_eq!(EsgSample::decode(&encode(&esg).unwrap()).unwrap(), esg);
        let imu = ImuSample {
            seq: 3,
            t_ns: 1_774_000_000_010_000_000,
            publish_mono_ns: 11,
            interval_ns: 10_000_000,
            delta_theta_rad: [f(), f(), f()],
            delta_v_mps: [f(), f(), f()],
            flags: u32::MAX,
            reserved: 9,
        };
        assert_eq!(ImuSample::decode(&encode(&imu).unwrap()).unwrap(), imu);
        let truth = TruthSample {
            seq: 5,
            coefficients_deg_h: core::array::from_fn(|_| f()),
            h1_inertial: [f(), f(), f()],
            ..TruthSample::default()
        };
        assert_eq!(
            TruthSample::decode(&encode(&truth).unwrap()).unwrap(),
            truth
        );
        let status = StatusSample {
            rejected: core::array::from_fn(|i| i as u64 * 1000),
            coefficients_sigma_deg_h: core::array::from_fn(|_| f()),
            nis: f(),
            ..StatusSample::default()
        };
        assert_eq!(
            StatusSample::decode(&encode(&status).unwrap()).unwrap(),
            status
        );
        let attitude = AttitudeSolution {
            heading_rad: f64::NAN,
            heading_sigma_rad: f64::NAN,
            flags: AttitudeSolution::HEADING_UNAVAILABLE,
            ..AttitudeSolution::default()
        };
        let back = AttitudeSolution::decode(&encode(&attitude).unwrap()).unwrap();
        assert!(back.heading_rad.is_nan() && back.heading_sigma_rad.is_nan());
        assert_eq!(back.flags, attitude.flags);
        let aiding = AidingSample {
            lat_rad: f(),
            ref_heading_sigma_rad: f(),
            flags: 3,
            ..AidingSample::default()
        };
        assert_eq!(
            AidingSample::decode(&encode(&aiding).unwrap()).unwrap(),
            aiding
        );
    }

    #[test]
    fn decoding_is_strict_and_names_the_field() {
        let good = encode(&AidingSample::default()).unwrap();
        assert!(AidingSample::decode(&good).is_ok());
        let missing = good.replace(r#""lat_rad":0.0,"#, "");
        assert_eq!(
            AidingSample::decode(&missing),
            Err(DecodeError::Missing("lat_rad"))
        );
        let unknown = good.replace(r#""lat_rad""#, r#""latitude""#);
        assert!(
            matches!(AidingSample::decode(&unknown), Err(DecodeError::Unknown(k)) if k == "latitude")
        );
        let wrong = good.replace(r#""flags":0"#, r#""flags":-1"#);
        assert!(matches!(
            AidingSample::decode(&wrong),
            Err(DecodeError::Field { field: "flags", .. })
        ));
        let short = encode(&EsgSample::default())
            .unwrap()
            .replace("[0.0,0.0,0.0]", "[0.0,0.0]");
        assert!(matches!(
            EsgSample::decode(&short),
            Err(DecodeError::Field {
                field: "h1_pickoff",
                ..
            })
        ));
        assert!(matches!(
            EsgSample::decode("{"),
            Err(DecodeError::Syntax(_))
        ));
        assert_eq!(EsgSample::decode("[1]"), Err(DecodeError::NotObject));
    }

    /// The decoding of a [`Value`] tree, the reference for the typed decoder.
    fn via_value<T: Payload>(text: &str) -> Result<T, DecodeError> {
        let v: Value =
            serde_json::from_str(text).map_err(|e| DecodeError::Syntax(e.to_string()))?;
        T::from_value(&v)
    }

    /// The same verdict: the same value (bit for bit through its JSON), or the same kind of
    /// error naming the same field.
    fn agree<T: Payload + std::fmt::Debug>(text: &str) {
        let (typed, tree) = (T::decode(text), via_value::<T>(text));
        match (&typed, &tree) {
            (Ok(a), Ok(b)) => assert_eq!(encode(a).unwrap(), encode(b).unwrap(), "{text}"),
            (Err(DecodeError::Syntax(_)), Err(DecodeError::Syntax(_))) => {}
            (
                Err(DecodeError::Field { field: a, .. }),
                Err(DecodeError::Field { field: b, .. }),
            ) => {
                assert_eq!(a, b, "{text}")
            }
            (Err(a), Err(b)) => assert_eq!(a, b, "{text}"),
            _ => panic!("{text}: typed {typed:?}, tree {tree:?}"),
        }
    }

    /// Corrupted forms of a message: each field dropped, renamed, of the wrong type.
    fn mutations(text: &str) -> Vec<String> {
        let v: Value = serde_json::from_str(text).unwrap();
        let obj = v.as_object().unwrap();
        let mut out = vec![
            text.to_owned(),
            "[1]".to_owned(),
            "1".to_owned(),
            "\"x\"".to_owned(),
            "{".to_owned(),
            String::new(),
            format!("{text} 1"),
            text.replacen('{', "{\"extra\":1,", 1),
        ];
        for (k, value) in obj {
            let mut without = obj.clone();
            without.remove(k);
            out.push(Value::Object(without).to_string());
            for bad in [
                serde_json::json!(-1),
                serde_json::json!(1.5),
                serde_json::json!("Infinity"),
                serde_json::json!("inf"),
                serde_json::json!(null),
                serde_json::json!(true),
                serde_json::json!([1.0, 2.0]),
                serde_json::json!([1.0, 2.0, 3.0, 4.0]),
                serde_json::json!(4_294_967_296_u64),
                serde_json::json!({"pid": 1}),
            ] {
                let mut changed = obj.clone();
                changed.insert(k.clone(), bad);
                out.push(Value::Object(changed).to_string());
            }
            if let Value::Array(items) = value {
                let mut changed = obj.clone();
                changed.insert(k.clone(), Value::Array(items[1..].to_vec()));
                out.push(Value::Object(changed).to_string());
            }
        }
        out
    }

    #[test]
    fn the_typed_decoder_agrees_with_the_value_decoder() {
        let mut values = hard_values(7);
        let mut f = || values.next().unwrap();
        let esg = EsgSample {
            h1_pickoff: [f(), f(), f()],
            roll_rad: f64::NAN,
            pitch_rad: f64::NEG_INFINITY,
            ..EsgSample::default()
        };
        for text in mutations(&encode(&esg).unwrap()) {
            agree::<EsgSample>(&text);
        }
        let truth = TruthSample {
            coefficients_deg_h: core::array::from_fn(|_| f()),
            ..TruthSample::default()
        };
        for text in mutations(&encode(&truth).unwrap()) {
            agree::<TruthSample>(&text);
        }
        let status = StatusSample {
            esg_source: StreamSource::new("ssgc-sim", 42),
            ..StatusSample::default()
        };
        for text in mutations(&encode(&status).unwrap()) {
            agree::<StatusSample>(&text);
        }
        for text in mutations(&encode(&AidingSample::default()).unwrap()) {
            agree::<AidingSample>(&text);
        }
        for text in mutations(&encode(&ImuSample::default()).unwrap()) {
            agree::<ImuSample>(&text);
        }
        for text in mutations(&encode(&AttitudeSolution::default()).unwrap()) {
            agree::<AttitudeSolution>(&text);
        }
    }

    /// The fast path never accepts what the strict decoder refuses, and reads the same value.
    fn scan_agrees<T: Payload + std::fmt::Debug>(text: &str) {
        if let Some(fast) = T::scan(text) {
            match T::decode_strict(text) {
                Ok(strict) => {
                    assert_eq!(encode(&fast).unwrap(), encode(&strict).unwrap(), "{text}")
                }
                Err(e) => {
                    panic!("{text}: the fast path accepted what the strict decoder refuses: {e}")
                }
            }
        }
    }

    /// The message of `value` with one field's value at a time replaced by each of `tokens`,
    /// the fields in their written order (the form the fast path reads).
    fn in_place_mutations<T: Payload>(value: &T, tokens: &[&str]) -> Vec<String> {
        let text = encode(value).unwrap();
        let tree: Value = serde_json::from_str(&text).unwrap();
        let schema = T::json_schema();
        let names: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap())
            .collect();
        // The one nested object, a StreamSource, is written pid first (the tree sorts keys).
        let written = |v: &Value| match v {
            Value::Object(o) => format!("{{\"pid\":{},\"name\":{}}}", o["pid"], o["name"]),
            other => other.to_string(),
        };
        let fields: Vec<String> = names.iter().map(|n| written(&tree[*n])).collect();
        let join = |fields: &[String]| {
            let parts: Vec<String> = names
                .iter()
                .zip(fields)
                .map(|(n, v)| format!("\"{n}\":{v}"))
                .collect();
            format!("{{{}}}", parts.join(","))
        };
        assert_eq!(
            join(&fields),
            text,
            "the rebuilt message is the written one"
        );
        let mut out = vec![text.clone(), format!("{text} "), format!(" {text}")];
        for i in 0..fields.len() {
            for token in tokens {
                let mut changed = fields.clone();
                changed[i] = (*token).to_owned();
                out.push(join(&changed));
                if fields[i].starts_with('[') {
                    let mut changed = fields.clone();
                    changed[i] = fields[i].replacen('[', &format!("[{token},"), 1);
                    out.push(join(&changed));
                    changed[i] = fields[i].replacen(',', &format!(",{token},"), 1);
                    out.push(join(&changed));
                }
            }
        }
        out
    }

    #[test]
    fn the_fast_path_reads_what_is_written_and_refuses_nothing_the_strict_decoder_would_not() {
        const TOKENS: &[&str] = &[
            "0",
            "-0",
            "1",
            "-1",
            "01",
            "1.5",
            "-1.5",
            "01.5",
            "1.",
            ".5",
            "1e",
            "1e5",
            "1E+5",
            "1e-5",
            "-0.0",
            "0.0",
            "1e400",
            "-1e400",
            "1e-400",
            "0e-400",
            "5e-324",
            "2.5e-324",
            "1.7976931348623157e308",
            "1.7976931348623159e308",
            "4294967295",
            "4294967296",
            "18446744073709551615",
            "18446744073709551616",
            "null",
            "nul",
            "true",
            "\"Infinity\"",
            "\"-Infinity\"",
            "\"inf\"",
            "\"\"",
            "[]",
            "[1.0]",
            "{}",
            "{\"pid\":1}",
            "{\"pid\":1,\"name\":\"a\"}",
            "{\"pid\":0,\"name\":\"\"}",
            "{\"pid\":1,\"name\":\"a\\\"b\"}",
            "{\"name\":\"a\",\"pid\":1}",
            " 1.5",
            "1.5 ",
        ];
        let mut values = hard_values(11);
        let mut f = || values.next().unwrap();
        for _ in 0..200 {
            let esg = EsgSample {
                seq: f().to_bits(),
                h1_pickoff: [f(), f(), f()],
                case_angle_rad: f(),
                roll_rad: f64::NAN,
                specific_force_mps2: [f(), f(), f64::NEG_INFINITY],
                flags: f().to_bits() as u32,
                ..EsgSample::default()
            };
            let text = encode(&esg).unwrap();
            let fast = EsgSample::scan(&text).expect("a written message takes the fast path");
            assert_eq!(encode(&fast).unwrap(), text);
            scan_agrees::<EsgSample>(&text);
        }
        let status = StatusSample {
            esg_source: StreamSource::new("ssgc-sim", 42),
            imu_source: StreamSource::new("ünïcode ☃", 7),
            ..StatusSample::default()
        };
        assert!(StatusSample::scan(&encode(&status).unwrap()).is_some());
        for text in in_place_mutations(&status, TOKENS) {
            scan_agrees::<StatusSample>(&text);
        }
        let esg = EsgSample {
            h1_pickoff: [f(), f(), f()],
            ..EsgSample::default()
        };
        for text in in_place_mutations(&esg, TOKENS) {
            scan_agrees::<EsgSample>(&text);
        }
        for text in in_place_mutations(&AidingSample::default(), TOKENS) {
            scan_agrees::<AidingSample>(&text);
        }
        for text in in_place_mutations(&ImuSample::default(), TOKENS) {
            scan_agrees::<ImuSample>(&text);
        }
        for text in in_place_mutations(&TruthSample::default(), TOKENS) {
            scan_agrees::<TruthSample>(&text);
        }
        for text in in_place_mutations(&AttitudeSolution::default(), TOKENS) {
            scan_agrees::<AttitudeSolution>(&text);
        }
        for text in mutations(&encode(&status).unwrap()) {
            scan_agrees::<StatusSample>(&text);
        }
        // Numbers the fast path leaves to the strict decoder, and those it reads.
        let aiding = encode(&AidingSample::default()).unwrap();
        for (token, fast) in [
            ("1", false),
            ("-0", false),
            ("1e400", false),
            ("1e-400", false),
            ("1.5", true),
            ("-0.0", true),
            ("5e-324", true),
        ] {
            let text = aiding.replace("\"lat_rad\":0.0", &format!("\"lat_rad\":{token}"));
            assert_eq!(AidingSample::scan(&text).is_some(), fast, "{token}");
        }
    }

    #[test]
    fn the_schema_lists_every_field_as_required() {
        let schema = EsgSample::json_schema();
        let required = schema["required"].as_array().unwrap();
        let text = encode(&EsgSample::default()).unwrap();
        let v: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(required.len(), v.as_object().unwrap().len());
        assert_eq!(schema["title"], "ssgc.EsgSample.v2");
        assert_eq!(schema["properties"]["h1_pickoff"]["minItems"], 3);
    }
}
