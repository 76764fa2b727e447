//! The FlightGear multiplayer wire format (`mpmessages.hxx`), encode and decode.
//!
//! Pure byte work, no sockets: [`encode_position`] writes one datagram into a
//! reused buffer, [`decode`] reads any byte string into a [`Message`] or an
//! [`MpError`] and never panics. Offsets, magic numbers and the receiver's
//! rules are those of `docs/flightgear-mp.md`, which was checked
//! against a live fgfs 2020.3.16. All multi-byte fields are big-endian (XDR).
//!
//! Layout of a position datagram:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 32 | header: magic, version, msg id, msg len, range, reply port, callsign[8] |
//! | 32 | 96 | model path, NUL-terminated |
//! | 128 | 16 | time, lag (f64) |
//! | 144 | 24 | ECEF position (f64 ×3) |
//! | 168 | 60 | orientation angle-axis, linear/angular velocity and acceleration (f32 ×3 each) |
//! | 228 | 4 | pad: 0 (V1) or `0x1FACE002` (V2) |
//! | 232 | … | properties up to msg len |

use super::properties::{self, PropType, Wire};

/// "FGFS" in ASCII.
pub const MAGIC: u32 = 0x4647_4653;
/// Protocol 1.1; FlightGear requires an exact match.
pub const PROTOCOL_VERSION: u32 = 0x0001_0001;
/// Chat message id (header + 256-byte text).
pub const CHAT_MSG_ID: u32 = 1;
/// Position message id (`POS_DATA_ID`).
pub const POS_DATA_ID: u32 = 7;
/// Size of `T_MsgHdr`.
pub const HEADER_LEN: usize = 32;
/// Size of `T_PositionMsg`.
pub const POSITION_LEN: usize = 200;
/// Where the property stream starts.
pub const PROPERTIES_OFFSET: usize = HEADER_LEN + POSITION_LEN;
/// The receiver's buffer size; anything longer is rejected.
pub const MAX_PACKET_LEN: usize = 1200;
/// Pad word that marks a V2 (packed) property stream.
pub const V2_PAD_MAGIC: u32 = 0x1FAC_E002;
/// Callsign characters that reach the wire (the 8th byte is always NUL).
pub const CALLSIGN_MAX: usize = 7;
/// Model path characters that fit the 96-byte field with its NUL.
pub const MODEL_MAX: usize = 95;
/// Longest string the V2 sender transmits.
pub const STRING_MAX: usize = 767;
/// Longest string length a receiver accepts (it clamps above this).
pub const STRING_RECEIVE_MAX: usize = 768;
/// Visibility range FlightGear itself announces in the header, in NM.
pub const DEFAULT_RANGE_NM: u16 = 100;
/// Text size of a chat message.
pub const CHAT_TEXT_LEN: usize = 256;

const MODEL_LEN: usize = 96;
const CALLSIGN_LEN: usize = 8;

/// Which property encoding to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Classic id/value words, pad 0: every FlightGear version reads it.
    #[default]
    V1,
    /// Packed shorts and unpadded strings, pad `0x1FACE002` (FlightGear ≥ 2017.2).
    V2,
}

/// The 32-byte message header.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    pub msg_id: u32,
    pub msg_len: u32,
    /// Raw word: high half 0, low half the visibility range in NM.
    pub requested_range_nm: u32,
    pub reply_port: u32,
    pub callsign: String,
}

/// `T_PositionMsg`: the motion state of one aircraft.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Position {
    /// Model path relative to `$FG_ROOT`, e.g. `Models/Geometry/KC135/KC135.xml`.
    pub model: String,
    /// Sender clock in seconds; must advance at real-time rate and never go back.
    pub time_s: f64,
    /// How far the receiver should stay behind the sender; FlightGear sends 1/rate.
    pub lag_s: f64,
    /// WGS84 ECEF position, metres.
    pub position_ecef_m: [f64; 3],
    /// ECEF-to-body rotation as angle × unit axis, radians.
    pub orientation_aa_rad: [f32; 3],
    /// Body-frame velocity (u forward, v right, w down), m/s.
    pub linear_vel_body_mps: [f32; 3],
    /// Body rates p, q, r, rad/s.
    pub angular_vel_body_rps: [f32; 3],
    /// Body-frame acceleration, m/s².
    pub linear_accel_body_mps2: [f32; 3],
    /// Body angular acceleration, rad/s².
    pub angular_accel_body_rps2: [f32; 3],
}

/// A property value as it travels.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Int(i32),
    Bool(bool),
    Float(f32),
    Str(String),
    /// A bool-array block's mask: bit i is the bool at id base + i.
    BoolArray(u32),
}

/// One property of the stream.
#[derive(Debug, Clone, PartialEq)]
pub struct Property {
    pub id: u32,
    pub value: Value,
}

impl Property {
    #[must_use]
    pub fn new(id: u32, value: Value) -> Self {
        Self { id, value }
    }
}

/// What the encoder needs for one position datagram.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PositionPacket {
    pub callsign: String,
    pub position: Position,
    pub properties: Vec<Property>,
}

/// A decoded position datagram.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedPosition {
    pub header: Header,
    pub position: Position,
    pub pad: u32,
    pub properties: Vec<Property>,
    /// Set when the stream hit an id that FlightGear does not know: like the
    /// real receiver, decoding stops there because the value's length is unknown.
    pub stopped_at_unknown_id: Option<u32>,
}

/// A decoded datagram.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    Position(Box<DecodedPosition>),
    Chat {
        header: Header,
        text: String,
    },
    /// A valid header with a message id FlightGear ignores (2–6, 8, …).
    Other {
        header: Header,
    },
}

/// Why a datagram cannot be built or read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MpError {
    #[error("datagram of {len} bytes is too short (a header needs more than {HEADER_LEN})")]
    TooShort { len: usize },
    #[error("datagram of {len} bytes exceeds the {MAX_PACKET_LEN}-byte limit")]
    TooLong { len: usize },
    #[error("bad magic {0:#010x} (expected {MAGIC:#010x})")]
    BadMagic(u32),
    #[error("protocol version {0:#010x} (expected {PROTOCOL_VERSION:#010x})")]
    BadVersion(u32),
    #[error("MsgLen {header} does not equal the datagram size {actual}")]
    LengthMismatch { header: u32, actual: usize },
    #[error("position message needs {PROPERTIES_OFFSET} bytes, got {len}")]
    PositionTruncated { len: usize },
    #[error("{field} is not finite")]
    NonFinite { field: &'static str },
    #[error("property {id} at byte {offset}: {reason}")]
    BadProperty { id: u32, offset: usize, reason: &'static str },
    #[error("property {id} cannot be encoded: {reason}")]
    Unencodable { id: u32, reason: &'static str },
}

// ---------------------------------------------------------------------------
// Encoding

/// Writes one position datagram into `buf` (cleared first).
///
/// Refuses, rather than sends, what a receiver would drop or misread: a
/// non-finite number, a property whose value does not match the id table, or
/// a datagram above 1200 bytes. Callsign and model are truncated to what fits
/// (7 and 95 bytes). MsgLen is always the datagram's real size.
pub fn encode_position(
    packet: &PositionPacket,
    protocol: Protocol,
    buf: &mut Vec<u8>,
) -> Result<(), MpError> {
    let p = &packet.position;
    check_finite(p)?;
    buf.clear();
    write_header(buf, POS_DATA_ID, &packet.callsign);
    put_fixed_str(buf, &p.model, MODEL_LEN);
    buf.extend_from_slice(&p.time_s.to_be_bytes());
    buf.extend_from_slice(&p.lag_s.to_be_bytes());
    for x in p.position_ecef_m {
        buf.extend_from_slice(&x.to_be_bytes());
    }
    for v in [
        p.orientation_aa_rad,
        p.linear_vel_body_mps,
        p.angular_vel_body_rps,
        p.linear_accel_body_mps2,
        p.angular_accel_body_rps2,
    ] {
        for x in v {
            buf.extend_from_slice(&x.to_be_bytes());
        }
    }
    let pad = match protocol {
        Protocol::V1 => 0,
        Protocol::V2 => V2_PAD_MAGIC,
    };
    put_u32(buf, pad);
    debug_assert_eq!(buf.len(), PROPERTIES_OFFSET);

    if protocol == Protocol::V2 && !packet.properties.iter().any(|pr| pr.id == 10) {
        // V2 announces itself with id 10 = 2 first, so pre-2017.2 receivers stop
        // reading properties they would misinterpret (multiplaymgr.cxx).
        put_u32(buf, packed(10, 2));
    }
    for prop in &packet.properties {
        encode_property(buf, prop, protocol)?;
    }
    if buf.len() > MAX_PACKET_LEN {
        return Err(MpError::TooLong { len: buf.len() });
    }
    let len = buf.len() as u32;
    buf[12..16].copy_from_slice(&len.to_be_bytes());
    Ok(())
}

/// Writes a chat datagram (header + 256-byte NUL-terminated text).
pub fn encode_chat(callsign: &str, text: &str, buf: &mut Vec<u8>) {
    buf.clear();
    write_header(buf, CHAT_MSG_ID, callsign);
    put_fixed_str(buf, text, CHAT_TEXT_LEN);
    let len = buf.len() as u32;
    buf[12..16].copy_from_slice(&len.to_be_bytes());
}

fn check_finite(p: &Position) -> Result<(), MpError> {
    let f64s: [(&'static str, &[f64]); 3] =
        [("time", &[p.time_s]), ("lag", &[p.lag_s]), ("position", &p.position_ecef_m)];
    for (field, xs) in f64s {
        if xs.iter().any(|x| !x.is_finite()) {
            return Err(MpError::NonFinite { field });
        }
    }
    let f32s: [(&'static str, &[f32; 3]); 5] = [
        ("orientation", &p.orientation_aa_rad),
        ("linear velocity", &p.linear_vel_body_mps),
        ("angular velocity", &p.angular_vel_body_rps),
        ("linear acceleration", &p.linear_accel_body_mps2),
        ("angular acceleration", &p.angular_accel_body_rps2),
    ];
    for (field, xs) in f32s {
        if xs.iter().any(|x| !x.is_finite()) {
            return Err(MpError::NonFinite { field });
        }
    }
    Ok(())
}

fn write_header(buf: &mut Vec<u8>, msg_id: u32, callsign: &str) {
    put_u32(buf, MAGIC);
    put_u32(buf, PROTOCOL_VERSION);
    put_u32(buf, msg_id);
    put_u32(buf, 0); // MsgLen, patched once the size is known
    put_u32(buf, u32::from(DEFAULT_RANGE_NM));
    put_u32(buf, 0); // ReplyPort: FlightGear sends 0
    put_fixed_str(buf, truncate(callsign, CALLSIGN_MAX), CALLSIGN_LEN);
}

/// Writes `s` into a NUL-padded field of `width` bytes, keeping at least one NUL.
fn put_fixed_str(buf: &mut Vec<u8>, s: &str, width: usize) {
    let s = truncate(s, width - 1);
    buf.extend_from_slice(s.as_bytes());
    buf.resize(buf.len() + width - s.len(), 0);
}

/// The longest prefix of `s` of at most `max` bytes that ends on a char boundary.
#[must_use]
pub fn truncate(s: &str, max: usize) -> &str {
    if s.len() <= max {
        return s;
    }
    let mut end = max;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

fn put_u32(buf: &mut Vec<u8>, w: u32) {
    buf.extend_from_slice(&w.to_be_bytes());
}

/// A packed word: id in the high half, the int16 in the low half.
fn packed(id: u32, v: i16) -> u32 {
    (id << 16) | u32::from(v as u16)
}

/// v = trunc(x · scale), clamped to ±32767 (multiplaymgr.cxx, short encodings).
fn to_short(x: f32, scale: f32) -> i16 {
    (x * scale).trunc().clamp(-32767.0, 32767.0) as i16
}

fn encode_property(buf: &mut Vec<u8>, prop: &Property, protocol: Protocol) -> Result<(), MpError> {
    let id = prop.id;
    let def = properties::lookup(id).ok_or(MpError::Unencodable { id, reason: "unknown id" })?;
    if def.wire == Wire::NoSend {
        return Err(MpError::Unencodable { id, reason: "id is never transmitted" });
    }
    let mismatch = MpError::Unencodable { id, reason: "value type does not match the id table" };
    if def.wire == Wire::BoolArray {
        let Value::BoolArray(mask) = prop.value else { return Err(mismatch) };
        if mask & 0x8000_0000 != 0 {
            return Err(MpError::Unencodable { id, reason: "bool array masks have 31 bits" });
        }
        put_u32(buf, id);
        put_u32(buf, mask);
        return Ok(());
    }
    let packed_form = protocol == Protocol::V2 && def.wire.is_short();
    match (&prop.value, def.ty) {
        (Value::Int(v), PropType::Int) => {
            if packed_form {
                put_u32(buf, packed(id, (*v).clamp(-32767, 32767) as i16));
            } else {
                put_u32(buf, id);
                put_u32(buf, *v as u32);
            }
        }
        (Value::Bool(b), PropType::Bool) => {
            if packed_form {
                put_u32(buf, packed(id, i16::from(*b)));
            } else {
                put_u32(buf, id);
                put_u32(buf, u32::from(*b));
            }
        }
        (Value::Float(x), PropType::Float) => {
            if !x.is_finite() {
                return Err(MpError::NonFinite { field: "float property" });
            }
            if packed_form {
                put_u32(buf, packed(id, to_short(*x, def.wire.scale())));
            } else {
                put_u32(buf, id);
                buf.extend_from_slice(&x.to_be_bytes());
            }
        }
        (Value::Str(s), PropType::String) => {
            if s.len() > STRING_MAX {
                return Err(MpError::Unencodable { id, reason: "string longer than 767 bytes" });
            }
            if s.is_empty() {
                // Both versions send an empty string as [id][0].
                put_u32(buf, id);
                put_u32(buf, 0);
            } else if protocol == Protocol::V2 {
                // [(id << 16) | len] then the raw bytes, unpadded: the next
                // property starts right after, unaligned.
                put_u32(buf, (id << 16) | s.len() as u32);
                buf.extend_from_slice(s.as_bytes());
            } else {
                // [id][len] then one word per character, padded with zero
                // words to a multiple of four character words.
                put_u32(buf, id);
                put_u32(buf, s.len() as u32);
                for b in s.bytes() {
                    put_u32(buf, u32::from(b));
                }
                for _ in s.len()..s.len().next_multiple_of(4) {
                    put_u32(buf, 0);
                }
            }
        }
        _ => return Err(mismatch),
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Decoding

/// Bounds-checked big-endian reader over a datagram.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n)?;
        let s = self.bytes.get(self.at..end)?;
        self.at = end;
        Some(s)
    }

    fn u32(&mut self) -> Option<u32> {
        self.take(4).map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn f32(&mut self) -> Option<f32> {
        self.u32().map(f32::from_bits)
    }

    fn f64(&mut self) -> Option<f64> {
        self.take(8).map(|b| f64::from_be_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }

    fn vec3_f32(&mut self) -> Option<[f32; 3]> {
        Some([self.f32()?, self.f32()?, self.f32()?])
    }

    fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }
}

/// The C string at the start of `field` (up to the first NUL, or all of it).
fn c_str(field: &[u8]) -> String {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    String::from_utf8_lossy(&field[..end]).into_owned()
}

/// Decodes one datagram, applying the acceptance checks of a FlightGear
/// receiver (`docs/flightgear-mp.md`, "What a receiver checks"). Total: every input gives a
/// value or an error.
pub fn decode(bytes: &[u8]) -> Result<Message, MpError> {
    if bytes.len() <= HEADER_LEN {
        return Err(MpError::TooShort { len: bytes.len() });
    }
    if bytes.len() > MAX_PACKET_LEN {
        return Err(MpError::TooLong { len: bytes.len() });
    }
    let mut r = Reader { bytes, at: 0 };
    let short = MpError::TooShort { len: bytes.len() };
    let magic = r.u32().ok_or(short.clone())?;
    if magic != MAGIC {
        return Err(MpError::BadMagic(magic));
    }
    let version = r.u32().ok_or(short.clone())?;
    if version != PROTOCOL_VERSION {
        return Err(MpError::BadVersion(version));
    }
    let msg_id = r.u32().ok_or(short.clone())?;
    let msg_len = r.u32().ok_or(short.clone())?;
    if msg_len as usize != bytes.len() {
        return Err(MpError::LengthMismatch { header: msg_len, actual: bytes.len() });
    }
    let requested_range_nm = r.u32().ok_or(short.clone())?;
    let reply_port = r.u32().ok_or(short.clone())?;
    let callsign_field = r.take(CALLSIGN_LEN).ok_or(short)?;
    // The receiver forces byte 7 to NUL.
    let header = Header {
        msg_id,
        msg_len,
        requested_range_nm,
        reply_port,
        callsign: c_str(&callsign_field[..CALLSIGN_MAX]),
    };
    match msg_id {
        POS_DATA_ID => decode_position(header, &mut r).map(|p| Message::Position(Box::new(p))),
        CHAT_MSG_ID => {
            let n = r.remaining().min(CHAT_TEXT_LEN);
            let text = r.take(n).map(c_str).unwrap_or_default();
            Ok(Message::Chat { header, text })
        }
        _ => Ok(Message::Other { header }),
    }
}

fn decode_position(header: Header, r: &mut Reader<'_>) -> Result<DecodedPosition, MpError> {
    let truncated = MpError::PositionTruncated { len: r.bytes.len() };
    if r.bytes.len() < PROPERTIES_OFFSET {
        return Err(truncated);
    }
    let mut read = || -> Option<(Position, u32)> {
        let model = c_str(r.take(MODEL_LEN)?);
        let time_s = r.f64()?;
        let lag_s = r.f64()?;
        let position_ecef_m = [r.f64()?, r.f64()?, r.f64()?];
        let position = Position {
            model,
            time_s,
            lag_s,
            position_ecef_m,
            orientation_aa_rad: r.vec3_f32()?,
            linear_vel_body_mps: r.vec3_f32()?,
            angular_vel_body_rps: r.vec3_f32()?,
            linear_accel_body_mps2: r.vec3_f32()?,
            angular_accel_body_rps2: r.vec3_f32()?,
        };
        Some((position, r.u32()?))
    };
    let (position, pad) = read().ok_or(truncated)?;
    // The receiver drops the whole packet on a NaN (`isSane`).
    check_finite(&position)?;
    // Pad 0 or the V2 magic start the stream at 232. Any other pad sends
    // FlightGear into a legacy heuristic that tries 228 first and falls back
    // to 232; a modern sender never produces it, so we read from 232.
    let mut properties = Vec::new();
    let mut stopped_at_unknown_id = None;
    while r.remaining() >= 4 {
        let offset = r.at;
        let Some(word) = r.u32() else { break };
        match decode_property(word, offset, r)? {
            Some(prop) => properties.push(prop),
            None => {
                stopped_at_unknown_id = Some(if word & 0xFFFF_0000 != 0 { word >> 16 } else { word });
                break;
            }
        }
    }
    Ok(DecodedPosition { header, position, pad, properties, stopped_at_unknown_id })
}

/// Decodes the property that starts with `word`; `Ok(None)` for an unknown id.
fn decode_property(word: u32, offset: usize, r: &mut Reader<'_>) -> Result<Option<Property>, MpError> {
    let is_packed = word & 0xFFFF_0000 != 0;
    let id = if is_packed { word >> 16 } else { word };
    let Some(def) = properties::lookup(id) else { return Ok(None) };
    let bad = |reason| MpError::BadProperty { id, offset, reason };
    let in_bool_block = (11_000..=11_110).contains(&id);
    let value = if is_packed {
        let low = (word & 0xFFFF) as u16;
        match def.ty {
            PropType::String => {
                let raw = r.take(usize::from(low)).ok_or(bad("packed string runs past the end"))?;
                Value::Str(String::from_utf8_lossy(raw).into_owned())
            }
            _ if in_bool_block => return Err(bad("bool-array block in packed form")),
            PropType::Int => Value::Int(i32::from(low as i16)),
            PropType::Bool => Value::Bool(low != 0),
            PropType::Float if def.wire.is_short() => Value::Float(f32::from(low as i16) / def.wire.scale()),
            // A packed float whose TransmitAs is ASIS has no decode path in
            // FlightGear; it ends up as 0 (docs/flightgear-mp.md, "Properties").
            PropType::Float => Value::Float(0.0),
        }
    } else {
        let w = r.u32().ok_or(bad("value word missing"))?;
        match def.ty {
            _ if in_bool_block => Value::BoolArray(w),
            PropType::Int => Value::Int(w as i32),
            PropType::Bool => Value::Bool(w != 0),
            PropType::Float => Value::Float(f32::from_bits(w)),
            PropType::String => {
                let len = w as usize;
                if len > STRING_RECEIVE_MAX {
                    return Err(bad("classic string longer than 768 characters"));
                }
                let words = len.next_multiple_of(4);
                let raw = r.take(words * 4).ok_or(bad("classic string runs past the end"))?;
                let mut s = Vec::with_capacity(len);
                for chunk in raw.chunks_exact(4).take(len) {
                    let c = u32::from_be_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
                    s.push(u8::try_from(c).map_err(|_| bad("classic string character above 255"))?);
                }
                Value::Str(String::from_utf8_lossy(&s).into_owned())
            }
        }
    };
    Ok(Some(Property { id, value }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Parses a hex dump with whitespace and `|` separators into bytes.
    fn hex(s: &str) -> Vec<u8> {
        let digits: Vec<u8> = s.bytes().filter(u8::is_ascii_hexdigit).collect();
        digits.chunks(2).map(|p| u8::from_str_radix(std::str::from_utf8(p).unwrap(), 16).unwrap()).collect()
    }

    fn sample(properties: Vec<Property>) -> PositionPacket {
        PositionPacket {
            callsign: "AARTKR".into(),
            position: Position {
                model: "M/x.xml".into(),
                time_s: 2.0,
                lag_s: 0.5,
                position_ecef_m: [6_378_137.0, -1.0, 0.25],
                orientation_aa_rad: [0.0, -1.5, 0.0],
                linear_vel_body_mps: [240.0, 0.0, -0.5],
                angular_vel_body_rps: [0.0, 0.0, 0.0],
                linear_accel_body_mps2: [0.0, 0.0, 0.0],
                angular_accel_body_rps2: [0.0, 0.0, 0.0],
            },
            properties,
        }
    }

    fn golden_props() -> Vec<Property> {
        vec![
            Property::new(1300, Value::Int(1)),
            Property::new(100, Value::Float(0.5)),
            Property::new(10200, Value::Float(12.5)),
            Property::new(10002, Value::Str("HI".into())),
            Property::new(11000, Value::BoolArray(0b101)),
        ]
    }

    /// Everything from offset 0 to 232 of `sample`, written out field by field
    /// from the wire format. The f64/f32 bit patterns: 2.0 = 4000000000000000,
    /// 0.5 = 3FE0000000000000, 6378137.0 = 415854A640000000 (6378137 = 0x615299
    /// = 1.52063... · 2^22), -1.0 = BFF0000000000000, 0.25 = 3FD0000000000000;
    /// f32 -1.5 = BFC00000, 240.0 = 43700000, -0.5 = BF000000.
    const GOLDEN_FIXED: &str = "
        46474653 00010001 00000007 LLLLLLLL 00000064 00000000 | 41415254 4B520000
        4D2F782E 786D6C00 00000000 00000000 00000000 00000000 00000000 00000000
        00000000 00000000 00000000 00000000 00000000 00000000 00000000 00000000
        00000000 00000000 00000000 00000000 00000000 00000000 00000000 00000000
        40000000 00000000 | 3FE00000 00000000
        415854A6 40000000 | BFF00000 00000000 | 3FD00000 00000000
        00000000 BFC00000 00000000 | 43700000 00000000 BF000000
        00000000 00000000 00000000 | 00000000 00000000 00000000 | 00000000 00000000 00000000
        PPPPPPPP";

    #[test]
    fn golden_bytes_v1() {
        // V1: 1300 classic int 1; 100 classic f32 0.5 (3F000000); 10200 classic
        // f32 12.5 (41480000); 10002 "HI" as [id][len]['H']['I'][0][0]; bool
        // array 11000 (0x2AF8) mask 5. Total 232 + 8+8+8+24+8 = 288 = 0x120.
        let expected = hex(&(GOLDEN_FIXED.replace("LLLLLLLL", "00000120").replace("PPPPPPPP", "00000000")
            + "00000514 00000001  00000064 3F000000  000027D8 41480000
               00002712 00000002 00000048 00000049 00000000 00000000
               00002AF8 00000005"));
        let mut buf = Vec::new();
        encode_position(&sample(golden_props()), Protocol::V1, &mut buf).unwrap();
        assert_eq!(buf, expected);
    }

    #[test]
    fn golden_bytes_v2() {
        // V2: pad 1FACE002; 10 packed = 2 (000A0002) first; 1300 packed 1
        // (05140001); 100 packed trunc(0.5·32767) = 16383 (00643FFF); 10200
        // classic; "HI" as 27120002 'H' 'I' unpadded; then the bool array,
        // unaligned. Total 232 + 4+4+4+8+6+8 = 266 = 0x10A.
        let expected = hex(&(GOLDEN_FIXED.replace("LLLLLLLL", "0000010A").replace("PPPPPPPP", "1FACE002")
            + "000A0002 05140001 00643FFF 000027D8 41480000 27120002 4849 00002AF8 00000005"));
        let mut buf = Vec::new();
        encode_position(&sample(golden_props()), Protocol::V2, &mut buf).unwrap();
        assert_eq!(buf, expected);
    }

    fn decoded(buf: &[u8]) -> DecodedPosition {
        match decode(buf).unwrap() {
            Message::Position(p) => *p,
            other => panic!("not a position: {other:?}"),
        }
    }

    #[test]
    fn v1_and_v2_round_trip() {
        for protocol in [Protocol::V1, Protocol::V2] {
            let packet = sample(golden_props());
            let mut buf = Vec::new();
            encode_position(&packet, protocol, &mut buf).unwrap();
            let d = decoded(&buf);
            assert_eq!(d.header.callsign, "AARTKR");
            assert_eq!(d.header.msg_len as usize, buf.len());
            assert_eq!(d.position, packet.position);
            assert_eq!(d.stopped_at_unknown_id, None);
            let mut props = d.properties;
            if protocol == Protocol::V2 {
                assert_eq!(props.remove(0), Property::new(10, Value::Int(2)));
                // 0.5 through a NORM short is 16383/32767.
                assert_eq!(props[1].value, Value::Float(16383.0 / 32767.0));
                props[1].value = Value::Float(0.5);
            }
            assert_eq!(props, packet.properties, "{protocol:?}");
        }
    }

    #[test]
    fn long_callsign_and_model_are_truncated() {
        let mut packet = sample(vec![]);
        packet.callsign = "ABCDEFGHIJ".into();
        packet.position.model = "m".repeat(200);
        let mut buf = Vec::new();
        encode_position(&packet, Protocol::V1, &mut buf).unwrap();
        assert_eq!(&buf[24..32], b"ABCDEFG\0");
        assert_eq!(buf[32 + 95], 0, "model keeps its NUL");
        let d = decoded(&buf);
        assert_eq!(d.header.callsign, "ABCDEFG");
        assert_eq!(d.position.model.len(), MODEL_MAX);
    }

    #[test]
    fn truncation_respects_utf8() {
        assert_eq!(truncate("ab\u{e9}cdefgh", 3), "ab");
    }

    #[test]
    fn the_1200_byte_limit() {
        // 232 + 121·8 = 1200 exactly fits; one more float does not.
        let props = |n: u32| (0..n).map(|i| Property::new(10200 + i % 40, Value::Float(1.0))).collect();
        let mut buf = Vec::new();
        encode_position(&sample(props(121)), Protocol::V1, &mut buf).unwrap();
        assert_eq!(buf.len(), 1200);
        assert!(decode(&buf).is_ok());
        let err = encode_position(&sample(props(122)), Protocol::V1, &mut buf).unwrap_err();
        assert_eq!(err, MpError::TooLong { len: 1208 });
        let mut long = vec![0u8; 1204];
        long[..1200].copy_from_slice(&{
            let mut b = Vec::new();
            encode_position(&sample(props(121)), Protocol::V1, &mut b).unwrap();
            b
        });
        assert_eq!(decode(&long), Err(MpError::TooLong { len: 1204 }));
    }

    #[test]
    fn nan_is_never_encoded_and_is_rejected_on_decode() {
        let mut packet = sample(vec![]);
        packet.position.position_ecef_m[1] = f64::NAN;
        let mut buf = Vec::new();
        assert_eq!(
            encode_position(&packet, Protocol::V1, &mut buf),
            Err(MpError::NonFinite { field: "position" })
        );
        let mut packet = sample(vec![Property::new(10200, Value::Float(f32::INFINITY))]);
        assert!(encode_position(&packet, Protocol::V1, &mut buf).is_err());
        packet.properties.clear();
        encode_position(&packet, Protocol::V1, &mut buf).unwrap();
        buf[136..144].copy_from_slice(&f64::NAN.to_be_bytes()); // lag
        assert_eq!(decode(&buf), Err(MpError::NonFinite { field: "lag" }));
    }

    #[test]
    fn wrong_msg_len_is_rejected() {
        let mut buf = Vec::new();
        encode_position(&sample(vec![]), Protocol::V1, &mut buf).unwrap();
        buf[15] += 4;
        assert!(matches!(decode(&buf), Err(MpError::LengthMismatch { .. })));
    }

    #[test]
    fn unknown_id_stops_the_stream_like_the_receiver() {
        let mut buf = Vec::new();
        encode_position(&sample(vec![Property::new(10200, Value::Float(1.0))]), Protocol::V1, &mut buf)
            .unwrap();
        // Append an unknown id 9999 and another float, then fix MsgLen.
        buf.extend_from_slice(&hex("0000270F 00000000 000027D9 3F800000"));
        let n = buf.len() as u32;
        buf[12..16].copy_from_slice(&n.to_be_bytes());
        let d = decoded(&buf);
        assert_eq!(d.properties, vec![Property::new(10200, Value::Float(1.0))]);
        assert_eq!(d.stopped_at_unknown_id, Some(9999));
    }

    #[test]
    fn value_type_must_match_the_table() {
        let mut buf = Vec::new();
        let bad = sample(vec![Property::new(10200, Value::Int(3))]);
        assert!(matches!(
            encode_position(&bad, Protocol::V1, &mut buf),
            Err(MpError::Unencodable { id: 10200, .. })
        ));
        let unknown = sample(vec![Property::new(9999, Value::Int(3))]);
        assert!(encode_position(&unknown, Protocol::V1, &mut buf).is_err());
    }

    #[test]
    fn empty_strings_use_the_classic_form_in_both_versions() {
        for protocol in [Protocol::V1, Protocol::V2] {
            let mut buf = Vec::new();
            encode_position(
                &sample(vec![Property::new(10100, Value::Str(String::new()))]),
                protocol,
                &mut buf,
            )
            .unwrap();
            assert_eq!(&buf[buf.len() - 8..], &hex("00002774 00000000")[..]);
            assert_eq!(
                decoded(&buf).properties.last(),
                Some(&Property::new(10100, Value::Str(String::new())))
            );
        }
    }

    #[test]
    fn chat_round_trip() {
        let mut buf = Vec::new();
        encode_chat("AARTKR", "contact", &mut buf);
        assert_eq!(buf.len(), 288);
        match decode(&buf).unwrap() {
            Message::Chat { header, text } => {
                assert_eq!(header.callsign, "AARTKR");
                assert_eq!(text, "contact");
            }
            other => panic!("{other:?}"),
        }
    }

    fn arb_value_for(id: u32) -> BoxedStrategy<Property> {
        let def = properties::lookup(id).unwrap();
        match (def.ty, def.wire) {
            (_, Wire::BoolArray) => (0u32..0x8000_0000).prop_map(Value::BoolArray).boxed(),
            (PropType::Int, _) => any::<i32>().prop_map(Value::Int).boxed(),
            (PropType::Bool, _) => any::<bool>().prop_map(Value::Bool).boxed(),
            (PropType::Float, _) => (-1.0e6f32..1.0e6).prop_map(Value::Float).boxed(),
            (PropType::String, _) => "[ -~]{0,40}".prop_map(Value::Str).boxed(),
        }
        .prop_map(move |value| Property { id, value })
        .boxed()
    }

    fn arb_property() -> impl Strategy<Value = Property> {
        prop_oneof![
            Just(1300u32),
            Just(100),
            Just(1001),
            Just(1502),
            Just(10002),
            Just(10105),
            10200u32..10240,
            10300u32..10320,
            10500u32..10580,
            Just(11000),
            Just(11080),
        ]
        .prop_flat_map(arb_value_for)
    }

    proptest! {
        #[test]
        fn decode_is_total(bytes in proptest::collection::vec(any::<u8>(), 0..1400)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn decode_is_total_behind_a_valid_header(tail in proptest::collection::vec(any::<u8>(), 0..968)) {
            let mut buf = Vec::new();
            encode_position(&sample(vec![]), Protocol::V1, &mut buf).unwrap();
            buf.extend_from_slice(&tail);
            let n = buf.len() as u32;
            buf[12..16].copy_from_slice(&n.to_be_bytes());
            let _ = decode(&buf);
        }

        #[test]
        fn v1_round_trips_exactly(props in proptest::collection::vec(arb_property(), 0..12)) {
            let packet = sample(props);
            let mut buf = Vec::new();
            match encode_position(&packet, Protocol::V1, &mut buf) {
                Ok(()) => prop_assert_eq!(decoded(&buf).properties, packet.properties),
                Err(MpError::TooLong { .. }) => {}
                Err(e) => return Err(TestCaseError::fail(e.to_string())),
            }
        }

        #[test]
        fn v2_round_trips_within_the_short_resolution(props in proptest::collection::vec(arb_property(), 0..12)) {
            let packet = sample(props);
            let mut buf = Vec::new();
            if encode_position(&packet, Protocol::V2, &mut buf).is_err() {
                return Ok(());
            }
            let got = decoded(&buf).properties;
            prop_assert_eq!(got.len(), packet.properties.len() + 1);
            for (sent, back) in packet.properties.iter().zip(&got[1..]) {
                prop_assert_eq!(sent.id, back.id);
                let wire = properties::lookup(sent.id).unwrap().wire;
                match (&sent.value, &back.value) {
                    (Value::Float(a), Value::Float(b)) if wire.is_short() => {
                        let clamped = a.clamp(-32767.0 / wire.scale(), 32767.0 / wire.scale());
                        prop_assert!((clamped - b).abs() <= 1.0 / wire.scale() + 1e-6, "{} vs {}", a, b);
                    }
                    (Value::Int(a), Value::Int(b)) if wire.is_short() => prop_assert_eq!((*a).clamp(-32767, 32767), *b),
                    (a, b) => prop_assert_eq!(a, b),
                }
            }
        }
    }
}
