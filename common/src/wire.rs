//! The serial wire protocol between the motion stage and the leg controller.
//!
//! The full specification, with byte tables, an example frame and the
//! timing rules, is `docs/leg-protocol.md`; this is the implementation both
//! ends (motion, the fake leg controller, the simulator) share.
//!
//! # Frame
//! A *body* is `version (1) | type (1) | seq (u32) | payload | crc (u16)`,
//! every multi-byte field little-endian. The CRC is CRC-16/CCITT-FALSE
//! ([`crc16`]: poly 0x1021, init 0xFFFF, no reflection, no final xor) over
//! version … payload. The body is COBS-encoded (so it contains no 0x00) and
//! followed by one 0x00 delimiter. Each message type has one fixed payload
//! length ([`MessageType::payload_len`]).
//!
//! # Fixed-point fields
//! - Angles: `i16`, units of 10⁻⁴ rad (0.1 mrad; range ±3.2767 rad).
//! - Thrust: `u16`, millinewtons (range 0 … 65.535 N).
//! - Battery voltage: `u16`, millivolts.
//!
//! Encoding rounds to the nearest unit (halves away from zero), saturates at
//! the range ends, and sends NaN as 0 (jet off, joint centred). Decoding
//! divides by the scale, so decode → encode gives back the same integer.
//!
//! # Encoding and decoding
//! [`encode`] writes one complete frame into a caller buffer (no allocation;
//! [`MAX_FRAME_LEN`] bytes always suffice); its two halves, [`encode_body`]
//! and [`frame_body`], let a test build deliberately bad frames. [`Decoder`] takes arbitrary
//! chunks of a byte stream and yields one result per delimited frame; it
//! never panics, holds at most [`MAX_ENCODED_LEN`] bytes, resynchronises at
//! every 0x00, and counts each kind of bad frame in [`DecoderStats`].
//!
//! ```
//! use pipetrack_common::wire::{encode, Decoder, Heartbeat, Message, MAX_FRAME_LEN};
//!
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let msg = Message::Heartbeat(Heartbeat { uptime_ms: 1234, failsafe: false });
//! let n = encode(7, &msg, &mut buf).unwrap();
//! assert_eq!(buf[n - 1], 0); // the delimiter
//!
//! let mut dec = Decoder::new();
//! let mut got = Vec::new();
//! dec.feed(&buf[..n], |r| got.push(r));
//! let frame = got[0].unwrap();
//! assert_eq!((frame.seq, frame.message), (7, msg));
//! ```

use std::fmt;

use crate::track::{LegSetpoint, MotionMode, LEG_COUNT};

/// The protocol version this module speaks (first body byte).
pub const PROTOCOL_VERSION: u8 = 1;

/// Bytes before the payload: version, type, sequence.
pub const HEADER_LEN: usize = 6;

/// Bytes of the CRC after the payload.
pub const CRC_LEN: usize = 2;

/// Payload length of [`MessageType::Setpoints`].
pub const SETPOINTS_PAYLOAD_LEN: usize = 2 + LEG_COUNT * 6;

/// Payload length of [`MessageType::Heartbeat`].
pub const HEARTBEAT_PAYLOAD_LEN: usize = 5;

/// Payload length of [`MessageType::Status`].
pub const STATUS_PAYLOAD_LEN: usize = LEG_COUNT * 4 + 2 + 1 + 1 + 2 + 4;

/// Longest payload of any message type.
pub const MAX_PAYLOAD_LEN: usize = max(SETPOINTS_PAYLOAD_LEN, max(HEARTBEAT_PAYLOAD_LEN, STATUS_PAYLOAD_LEN));

/// Longest body (header + payload + CRC), before COBS.
pub const MAX_BODY_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;

/// Longest COBS encoding of a body, without the delimiter: one overhead byte
/// per started run of 254 bytes.
pub const MAX_ENCODED_LEN: usize = MAX_BODY_LEN + MAX_BODY_LEN.div_ceil(254);

/// Longest frame on the wire, delimiter included: a buffer of this size
/// always holds what [`encode`] writes.
pub const MAX_FRAME_LEN: usize = MAX_ENCODED_LEN + 1;

/// Angle fixed-point scale: wire units per radian.
pub const ANGLE_UNITS_PER_RAD: f32 = 10_000.0;

/// Thrust fixed-point scale: wire units (mN) per newton.
pub const THRUST_UNITS_PER_N: f32 = 1_000.0;

/// Voltage fixed-point scale: wire units (mV) per volt.
pub const VOLT_UNITS_PER_V: f32 = 1_000.0;

const fn max(a: usize, b: usize) -> usize {
    if a > b {
        a
    } else {
        b
    }
}

/// Bits of [`Status::faults`], as the controller reports them. Bits not
/// listed are reserved; a controller may set them and they still count as a
/// fault for the motion stage's fault mask.
pub mod fault {
    /// A jet or joint motor draws more current than allowed.
    pub const OVERCURRENT: u16 = 1 << 0;
    /// A joint does not reach its setpoint (blocked or stalled).
    pub const JOINT_STALL: u16 = 1 << 1;
    /// A driver or the controller board is too hot.
    pub const OVERTEMP: u16 = 1 << 2;
    /// The battery is below its safe voltage.
    pub const UNDERVOLTAGE: u16 = 1 << 3;
    /// A joint encoder reads implausible values.
    pub const ENCODER: u16 = 1 << 4;
    /// The controller's own watchdog reset it, or another internal error.
    pub const INTERNAL: u16 = 1 << 5;
}

/// The message type byte (second body byte).
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MessageType {
    /// Motion → controller: four leg setpoints and the mode.
    Setpoints = 0x01,
    /// Both ways: "I am alive".
    Heartbeat = 0x02,
    /// Controller → motion: joint positions, battery, leak, faults.
    Status = 0x03,
}

impl MessageType {
    /// The type for a type byte, `None` for an unknown one.
    pub const fn from_byte(b: u8) -> Option<Self> {
        match b {
            0x01 => Some(MessageType::Setpoints),
            0x02 => Some(MessageType::Heartbeat),
            0x03 => Some(MessageType::Status),
            _ => None,
        }
    }

    /// The exact payload length of this type, bytes.
    pub const fn payload_len(self) -> usize {
        match self {
            MessageType::Setpoints => SETPOINTS_PAYLOAD_LEN,
            MessageType::Heartbeat => HEARTBEAT_PAYLOAD_LEN,
            MessageType::Status => STATUS_PAYLOAD_LEN,
        }
    }
}

/// Motion → controller: what every leg should do now.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Setpoints {
    /// The motion stage's mode (wire byte = the enum's discriminant, 0–3).
    pub mode: MotionMode,
    /// Flag bit 0: the motion stage is in fail-safe and these are its
    /// neutral setpoints.
    pub failsafe: bool,
    /// Per-leg joint angles and thrust, in leg order. Sent in fixed point
    /// (module docs), so decoded values are multiples of 10⁻⁴ rad and 1 mN.
    pub legs: [LegSetpoint; LEG_COUNT],
}

/// Both ways: a liveness message.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Heartbeat {
    /// Milliseconds since the sender started (wraps at 2³²).
    pub uptime_ms: u32,
    /// Flag bit 0: the sender is in its fail-safe state.
    pub failsafe: bool,
}

/// One leg's measured joint positions.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegJoints {
    /// Joint 1, hip yaw, radians.
    pub hip_yaw_rad: f32,
    /// Joint 2, nozzle pitch, radians.
    pub nozzle_pitch_rad: f32,
}

/// Controller → motion: the controller's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Status {
    /// Measured joint positions, in leg order (fixed point, 10⁻⁴ rad).
    pub joints: [LegJoints; LEG_COUNT],
    /// Battery voltage, volts (fixed point, mV).
    pub battery_v: f32,
    /// Leak sensors, one bit per sensor (bit i set: sensor i is wet); 0 = dry.
    pub leak: u8,
    /// State bit 0: the controller is in its own fail-safe (it heard no
    /// valid setpoints for 250 ms; jets off, legs neutral).
    pub failsafe: bool,
    /// Fault flags, see [`fault`]; 0 = no fault.
    pub faults: u16,
    /// Sequence number of the last valid setpoints frame the controller
    /// received (0 before the first).
    pub last_setpoint_seq: u32,
}

/// One message of any type.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// Leg setpoints.
    Setpoints(Setpoints),
    /// Heartbeat.
    Heartbeat(Heartbeat),
    /// Controller status.
    Status(Status),
}

impl Message {
    /// This message's type.
    pub const fn message_type(&self) -> MessageType {
        match self {
            Message::Setpoints(_) => MessageType::Setpoints,
            Message::Heartbeat(_) => MessageType::Heartbeat,
            Message::Status(_) => MessageType::Status,
        }
    }
}

/// A frame that decoded cleanly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Received {
    /// The sender's sequence number (one counter per sender, all types,
    /// +1 per frame, wrapping).
    pub seq: u32,
    /// The message.
    pub message: Message,
}

/// Why one delimited frame was dropped. Checks run in this order: overlong,
/// COBS, too short for header and CRC, CRC, version, type, payload length,
/// field values; the first failing one is reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DecodeError {
    /// More than [`MAX_ENCODED_LEN`] bytes before the delimiter: not kept.
    Overlong,
    /// The COBS structure is broken (a code byte points past the frame end).
    Cobs,
    /// The body is shorter than header + CRC, or the payload is shorter
    /// than its type needs (a truncated frame).
    Truncated,
    /// The CRC does not match.
    Crc,
    /// A version byte other than [`PROTOCOL_VERSION`] (the byte is given).
    Version(u8),
    /// An unknown type byte (given).
    UnknownType(u8),
    /// The payload is longer than its type allows.
    TooLong,
    /// A field holds a value with no meaning (a mode byte above 3).
    InvalidField,
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Overlong => write!(f, "frame longer than {MAX_ENCODED_LEN} bytes"),
            DecodeError::Cobs => write!(f, "broken COBS encoding"),
            DecodeError::Truncated => write!(f, "truncated frame"),
            DecodeError::Crc => write!(f, "CRC mismatch"),
            DecodeError::Version(v) => write!(f, "protocol version {v}, expected {PROTOCOL_VERSION}"),
            DecodeError::UnknownType(t) => write!(f, "unknown message type 0x{t:02x}"),
            DecodeError::TooLong => write!(f, "payload longer than its type allows"),
            DecodeError::InvalidField => write!(f, "invalid field value"),
        }
    }
}

impl std::error::Error for DecodeError {}

/// The output buffer given to [`encode`] is too small.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BufferTooSmall {
    /// Bytes the frame needs.
    pub needed: usize,
}

impl fmt::Display for BufferTooSmall {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "output buffer too small: the frame needs {} bytes", self.needed)
    }
}

impl std::error::Error for BufferTooSmall {}

// ---------------------------------------------------------------------------
// CRC-16/CCITT-FALSE

const CRC_TABLE: [u16; 256] = {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 0x8000 != 0 { (c << 1) ^ 0x1021 } else { c << 1 };
            bit += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// CRC-16/CCITT-FALSE of `data`: polynomial 0x1021, initial value 0xFFFF,
/// input and output not reflected, no final xor (check value: `"123456789"`
/// → 0x29B1). Table-driven, one byte per step. The empty input gives 0xFFFF.
pub fn crc16(data: &[u8]) -> u16 {
    data.iter().fold(0xFFFF_u16, |crc, &b| {
        (crc << 8) ^ CRC_TABLE[usize::from((crc >> 8) as u8 ^ b)]
    })
}

// ---------------------------------------------------------------------------
// COBS

/// COBS-encodes `data` into `out`, without a delimiter; returns the encoded
/// length, or `None` if `out` is too small. Blocks are cut at every zero and
/// after 254 non-zero bytes; data that ends with a full 254-byte run ends
/// with its 0xFF block (no empty block after it). The encoding is at most
/// `len + ceil(len / 254)` bytes (1 for empty data).
fn cobs_encode(data: &[u8], out: &mut [u8]) -> Option<usize> {
    let mut code_at = 0usize; // where the current block's code byte goes
    let mut w = 1usize;
    let mut code = 1u8;
    for (i, &b) in data.iter().enumerate() {
        if b == 0 {
            *out.get_mut(code_at)? = code;
            code_at = w;
            w += 1;
            code = 1;
        } else {
            *out.get_mut(w)? = b;
            w += 1;
            code += 1;
            // A full block; open the next one only if more data follows.
            if code == 0xFF && i + 1 < data.len() {
                *out.get_mut(code_at)? = code;
                code_at = w;
                w += 1;
                code = 1;
            }
        }
    }
    *out.get_mut(code_at)? = code;
    Some(w)
}

/// COBS-decodes `enc` (a frame without its delimiter, containing no 0x00)
/// into `out`; returns the decoded length, or `None` if a code byte points
/// past the end of `enc` or `out` is too small. A zero is appended after
/// every block whose code is not 0xFF, except after the last block.
fn cobs_decode(enc: &[u8], out: &mut [u8]) -> Option<usize> {
    let mut r = 0usize;
    let mut w = 0usize;
    while r < enc.len() {
        let code = usize::from(enc[r]);
        r += 1;
        let end = r + code - 1;
        let block = enc.get(r..end)?;
        out.get_mut(w..w + block.len())?.copy_from_slice(block);
        w += block.len();
        r = end;
        if code != 0xFF && r < enc.len() {
            *out.get_mut(w)? = 0;
            w += 1;
        }
    }
    Some(w)
}

// ---------------------------------------------------------------------------
// Fixed point

/// An angle in radians → wire units of 10⁻⁴ rad: round half away from zero,
/// saturate to `i16`, NaN → 0.
pub fn angle_to_wire(rad: f32) -> i16 {
    (rad * ANGLE_UNITS_PER_RAD).round() as i16
}

/// Wire units of 10⁻⁴ rad → radians (`units / 10000`, correctly rounded f32).
pub fn angle_from_wire(units: i16) -> f32 {
    f32::from(units) / ANGLE_UNITS_PER_RAD
}

/// A thrust in newtons → millinewtons: round half away from zero, saturate
/// to 0 … 65535 (negative thrust is sent as 0), NaN → 0.
pub fn thrust_to_wire(n: f32) -> u16 {
    (n * THRUST_UNITS_PER_N).round() as u16
}

/// Millinewtons → newtons (`units / 1000`, correctly rounded f32).
pub fn thrust_from_wire(units: u16) -> f32 {
    f32::from(units) / THRUST_UNITS_PER_N
}

/// A voltage in volts → millivolts, with the rules of [`thrust_to_wire`].
pub fn volts_to_wire(v: f32) -> u16 {
    (v * VOLT_UNITS_PER_V).round() as u16
}

/// Millivolts → volts (`units / 1000`, correctly rounded f32).
pub fn volts_from_wire(units: u16) -> f32 {
    f32::from(units) / VOLT_UNITS_PER_V
}

/// `msg` with every field passed through its fixed-point encoding, i.e.
/// exactly what a receiver decodes from it.
pub fn quantized(msg: &Message) -> Message {
    let mut body = [0u8; MAX_BODY_LEN];
    let n = encode_body(0, msg, &mut body);
    match parse_body(&body[..n]) {
        Ok(r) => r.message,
        // Unreachable: a body we wrote always parses.
        Err(_) => *msg,
    }
}

// ---------------------------------------------------------------------------
// Encoding

/// Writes the body of `msg` — header with sequence `seq`, payload in fixed
/// point, CRC — into the front of `body`; returns its length
/// ([`HEADER_LEN`] + the type's payload length + [`CRC_LEN`]). This is the
/// data [`frame_body`] frames; [`encode`] does both.
pub fn encode_body(seq: u32, msg: &Message, body: &mut [u8; MAX_BODY_LEN]) -> usize {
    let ty = msg.message_type();
    body[0] = PROTOCOL_VERSION;
    body[1] = ty as u8;
    body[2..6].copy_from_slice(&seq.to_le_bytes());
    let payload_end = HEADER_LEN + ty.payload_len();
    let p = &mut body[HEADER_LEN..payload_end];
    match msg {
        Message::Setpoints(s) => {
            p[0] = s.mode as u8;
            p[1] = u8::from(s.failsafe);
            for (chunk, leg) in p[2..].chunks_exact_mut(6).zip(&s.legs) {
                chunk[0..2].copy_from_slice(&angle_to_wire(leg.hip_yaw_rad).to_le_bytes());
                chunk[2..4].copy_from_slice(&angle_to_wire(leg.nozzle_pitch_rad).to_le_bytes());
                chunk[4..6].copy_from_slice(&thrust_to_wire(leg.thrust_n).to_le_bytes());
            }
        }
        Message::Heartbeat(h) => {
            p[0..4].copy_from_slice(&h.uptime_ms.to_le_bytes());
            p[4] = u8::from(h.failsafe);
        }
        Message::Status(s) => {
            for (chunk, j) in p[..LEG_COUNT * 4].chunks_exact_mut(4).zip(&s.joints) {
                chunk[0..2].copy_from_slice(&angle_to_wire(j.hip_yaw_rad).to_le_bytes());
                chunk[2..4].copy_from_slice(&angle_to_wire(j.nozzle_pitch_rad).to_le_bytes());
            }
            let q = &mut p[LEG_COUNT * 4..];
            q[0..2].copy_from_slice(&volts_to_wire(s.battery_v).to_le_bytes());
            q[2] = s.leak;
            q[3] = u8::from(s.failsafe);
            q[4..6].copy_from_slice(&s.faults.to_le_bytes());
            q[6..10].copy_from_slice(&s.last_setpoint_seq.to_le_bytes());
        }
    }
    let crc = crc16(&body[..payload_end]);
    body[payload_end..payload_end + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    payload_end + CRC_LEN
}

/// Encodes `msg` with sequence number `seq` as one complete frame — COBS of
/// the body, then the 0x00 delimiter — into the front of `out`; returns the
/// number of bytes written. Does not allocate. Fields are converted to
/// fixed point as the module docs say.
///
/// Errors: [`BufferTooSmall`] if `out` cannot hold the frame
/// ([`MAX_FRAME_LEN`] bytes always suffice); `out` may then be partly written.
pub fn encode(seq: u32, msg: &Message, out: &mut [u8]) -> Result<usize, BufferTooSmall> {
    let mut body = [0u8; MAX_BODY_LEN];
    let n = encode_body(seq, msg, &mut body);
    frame_body(&body[..n], out)
}

/// Frames an arbitrary `body` — COBS, then the 0x00 delimiter — into the
/// front of `out`; returns the number of bytes written. No check of the
/// body is made, so this also builds deliberately bad frames (wrong CRC,
/// version or length) for fault injection.
///
/// Errors: [`BufferTooSmall`] if `out` is shorter than the frame
/// (`body.len() + ceil(body.len() / 254) + 1` bytes always suffice; 2 for an
/// empty body); `out` may then be partly written.
pub fn frame_body(body: &[u8], out: &mut [u8]) -> Result<usize, BufferTooSmall> {
    let needed_max = body.len() + body.len().div_ceil(254).max(1) + 1;
    let enc_len = cobs_encode(body, out).ok_or(BufferTooSmall { needed: needed_max })?;
    match out.get_mut(enc_len) {
        Some(b) => *b = 0,
        None => return Err(BufferTooSmall { needed: enc_len + 1 }),
    }
    Ok(enc_len + 1)
}

// ---------------------------------------------------------------------------
// Decoding

fn le_u16(b: &[u8]) -> u16 {
    u16::from_le_bytes([b[0], b[1]])
}

fn le_i16(b: &[u8]) -> i16 {
    i16::from_le_bytes([b[0], b[1]])
}

fn le_u32(b: &[u8]) -> u32 {
    u32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// Parses a decoded body (checks in the order of [`DecodeError`]).
fn parse_body(body: &[u8]) -> Result<Received, DecodeError> {
    if body.len() < HEADER_LEN + CRC_LEN {
        return Err(DecodeError::Truncated);
    }
    let (data, crc) = body.split_at(body.len() - CRC_LEN);
    if crc16(data) != le_u16(crc) {
        return Err(DecodeError::Crc);
    }
    if data[0] != PROTOCOL_VERSION {
        return Err(DecodeError::Version(data[0]));
    }
    let ty = MessageType::from_byte(data[1]).ok_or(DecodeError::UnknownType(data[1]))?;
    let seq = le_u32(&data[2..6]);
    let p = &data[HEADER_LEN..];
    let need = ty.payload_len();
    if p.len() < need {
        return Err(DecodeError::Truncated);
    }
    if p.len() > need {
        return Err(DecodeError::TooLong);
    }
    let message = match ty {
        MessageType::Setpoints => {
            let mode = match p[0] {
                0 => MotionMode::Stop,
                1 => MotionMode::Follow,
                2 => MotionMode::Hold,
                3 => MotionMode::Search,
                _ => return Err(DecodeError::InvalidField),
            };
            let mut legs = [LegSetpoint::default(); LEG_COUNT];
            for (leg, c) in legs.iter_mut().zip(p[2..].chunks_exact(6)) {
                *leg = LegSetpoint {
                    hip_yaw_rad: angle_from_wire(le_i16(&c[0..2])),
                    nozzle_pitch_rad: angle_from_wire(le_i16(&c[2..4])),
                    thrust_n: thrust_from_wire(le_u16(&c[4..6])),
                };
            }
            Message::Setpoints(Setpoints {
                mode,
                failsafe: p[1] & 1 != 0,
                legs,
            })
        }
        MessageType::Heartbeat => Message::Heartbeat(Heartbeat {
            uptime_ms: le_u32(&p[0..4]),
            failsafe: p[4] & 1 != 0,
        }),
        MessageType::Status => {
            let mut joints = [LegJoints::default(); LEG_COUNT];
            for (j, c) in joints.iter_mut().zip(p[..LEG_COUNT * 4].chunks_exact(4)) {
                *j = LegJoints {
                    hip_yaw_rad: angle_from_wire(le_i16(&c[0..2])),
                    nozzle_pitch_rad: angle_from_wire(le_i16(&c[2..4])),
                };
            }
            let q = &p[LEG_COUNT * 4..];
            Message::Status(Status {
                joints,
                battery_v: volts_from_wire(le_u16(&q[0..2])),
                leak: q[2],
                failsafe: q[3] & 1 != 0,
                faults: le_u16(&q[4..6]),
                last_setpoint_seq: le_u32(&q[6..10]),
            })
        }
    };
    Ok(Received { seq, message })
}

/// What a [`Decoder`] has seen since it was created. Every delimited,
/// non-empty frame counts in exactly one of `frames` and the error counters
/// (an overlong frame is counted when it first exceeds the buffer, before its
/// delimiter arrives).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Bytes fed.
    pub bytes: u64,
    /// Frames decoded cleanly.
    pub frames: u64,
    /// Empty frames (a 0x00 right after another or at the start); not an error.
    pub empty: u64,
    /// [`DecodeError::Overlong`] frames.
    pub overlong: u64,
    /// [`DecodeError::Cobs`] frames.
    pub cobs: u64,
    /// [`DecodeError::Truncated`] frames.
    pub truncated: u64,
    /// [`DecodeError::Crc`] frames.
    pub crc: u64,
    /// [`DecodeError::Version`] frames.
    pub version: u64,
    /// [`DecodeError::UnknownType`] frames.
    pub unknown_type: u64,
    /// [`DecodeError::TooLong`] frames.
    pub too_long: u64,
    /// [`DecodeError::InvalidField`] frames.
    pub invalid_field: u64,
}

impl DecoderStats {
    /// Frames dropped for any reason (the sum of the error counters).
    pub fn errors(&self) -> u64 {
        self.overlong
            + self.cobs
            + self.truncated
            + self.crc
            + self.version
            + self.unknown_type
            + self.too_long
            + self.invalid_field
    }
}

/// A streaming frame decoder.
///
/// Feed it any chunks of the byte stream ([`Decoder::feed`] or
/// [`Decoder::next_frame`]); frames may be split across chunks anywhere. It
/// keeps at most [`MAX_ENCODED_LEN`] bytes of the frame in progress; a frame
/// that grows past that is discarded up to its delimiter and counted as
/// overlong. Every 0x00 ends the frame in progress, so after any garbage the
/// first frame that follows a 0x00 decodes normally. It never panics and
/// never allocates.
#[derive(Clone, Debug)]
pub struct Decoder {
    buf: [u8; MAX_ENCODED_LEN],
    len: usize,
    overflow: bool,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder::new()
    }
}

impl Decoder {
    /// An empty decoder with zeroed counters.
    pub const fn new() -> Self {
        Decoder {
            buf: [0; MAX_ENCODED_LEN],
            len: 0,
            overflow: false,
            stats: DecoderStats {
                bytes: 0,
                frames: 0,
                empty: 0,
                overlong: 0,
                cobs: 0,
                truncated: 0,
                crc: 0,
                version: 0,
                unknown_type: 0,
                too_long: 0,
                invalid_field: 0,
            },
        }
    }

    /// The counters.
    pub fn stats(&self) -> &DecoderStats {
        &self.stats
    }

    /// Bytes of the frame in progress held in the buffer (0 while an
    /// overlong frame is being discarded).
    pub fn pending(&self) -> usize {
        if self.overflow {
            0
        } else {
            self.len
        }
    }

    /// Forgets the frame in progress (e.g. after reopening the port); the
    /// counters are kept.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// Consumes bytes from the front of `input` up to and including the next
    /// 0x00 and returns that frame's result; returns `None` once `input` is
    /// used up without completing a non-empty frame (the partial frame stays
    /// buffered for the next call). Empty frames are skipped (counted in
    /// [`DecoderStats::empty`]). On return `input` holds the unconsumed rest.
    pub fn next_frame(&mut self, input: &mut &[u8]) -> Option<Result<Received, DecodeError>> {
        loop {
            let data = *input;
            if data.is_empty() {
                return None;
            }
            match data.iter().position(|&b| b == 0) {
                None => {
                    self.absorb(data);
                    self.stats.bytes += data.len() as u64;
                    *input = &[];
                    return None;
                }
                Some(i) => {
                    self.absorb(&data[..i]);
                    self.stats.bytes += i as u64 + 1;
                    *input = &data[i + 1..];
                    if let Some(r) = self.finish() {
                        return Some(r);
                    }
                }
            }
        }
    }

    /// Feeds a whole chunk and calls `on_frame` with each frame's result, in
    /// stream order (empty frames are skipped). A partial frame at the end
    /// stays buffered.
    pub fn feed(&mut self, mut bytes: &[u8], mut on_frame: impl FnMut(Result<Received, DecodeError>)) {
        while let Some(r) = self.next_frame(&mut bytes) {
            on_frame(r);
        }
    }

    /// Appends non-zero bytes to the frame in progress, or starts discarding it.
    fn absorb(&mut self, part: &[u8]) {
        if self.overflow || part.is_empty() {
            return;
        }
        let end = self.len + part.len();
        if end > MAX_ENCODED_LEN {
            self.overflow = true;
            self.stats.overlong += 1;
        } else {
            self.buf[self.len..end].copy_from_slice(part);
            self.len = end;
        }
    }

    /// Ends the frame in progress at a delimiter.
    fn finish(&mut self) -> Option<Result<Received, DecodeError>> {
        let overflow = std::mem::replace(&mut self.overflow, false);
        let len = std::mem::replace(&mut self.len, 0);
        if overflow {
            return Some(Err(DecodeError::Overlong));
        }
        if len == 0 {
            self.stats.empty += 1;
            return None;
        }
        let mut body = [0u8; MAX_ENCODED_LEN];
        let result = match cobs_decode(&self.buf[..len], &mut body) {
            None => Err(DecodeError::Cobs),
            Some(n) => parse_body(&body[..n]),
        };
        let s = &mut self.stats;
        match result {
            Ok(_) => s.frames += 1,
            Err(DecodeError::Overlong) => s.overlong += 1,
            Err(DecodeError::Cobs) => s.cobs += 1,
            Err(DecodeError::Truncated) => s.truncated += 1,
            Err(DecodeError::Crc) => s.crc += 1,
            Err(DecodeError::Version(_)) => s.version += 1,
            Err(DecodeError::UnknownType(_)) => s.unknown_type += 1,
            Err(DecodeError::TooLong) => s.too_long += 1,
            Err(DecodeError::InvalidField) => s.invalid_field += 1,
        }
        Some(result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_setpoints() -> Setpoints {
        Setpoints {
            mode: MotionMode::Follow,
            failsafe: false,
            legs: [
                LegSetpoint {
                    hip_yaw_rad: 0.3,
                    nozzle_pitch_rad: 0.0,
                    thrust_n: 1.25,
                },
                LegSetpoint {
                    hip_yaw_rad: -0.5,
                    nozzle_pitch_rad: std::f32::consts::PI,
                    thrust_n: 0.0,
                },
                LegSetpoint {
                    hip_yaw_rad: 1.2,
                    nozzle_pitch_rad: 0.0,
                    thrust_n: 2.0,
                },
                LegSetpoint {
                    hip_yaw_rad: -1.4,
                    nozzle_pitch_rad: 3.1,
                    thrust_n: 0.001,
                },
            ],
        }
    }

    fn sample_status() -> Status {
        let mut s = Status {
            battery_v: 14.812,
            leak: 0b10,
            failsafe: true,
            faults: fault::OVERTEMP | fault::JOINT_STALL,
            last_setpoint_seq: 0xDEAD_BEEF,
            ..Status::default()
        };
        for (i, j) in s.joints.iter_mut().enumerate() {
            j.hip_yaw_rad = 0.1 * i as f32 - 0.2;
            j.nozzle_pitch_rad = 0.7 * i as f32;
        }
        s
    }

    fn roundtrip(seq: u32, msg: &Message) -> Received {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(seq, msg, &mut buf).unwrap();
        assert!(n <= MAX_FRAME_LEN);
        assert_eq!(buf[n - 1], 0, "frame ends with the delimiter");
        assert!(!buf[..n - 1].contains(&0), "no zero inside a frame");
        let mut dec = Decoder::new();
        let mut out = Vec::new();
        dec.feed(&buf[..n], |r| out.push(r));
        assert_eq!(out.len(), 1);
        assert_eq!(dec.stats().frames, 1);
        assert_eq!(dec.stats().errors(), 0);
        out[0].unwrap()
    }

    #[test]
    fn crc_check_value() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
        assert_eq!(crc16(b""), 0xFFFF);
        // Bitwise reference for the table: shift one bit at a time.
        let bitwise = |data: &[u8]| {
            let mut crc = 0xFFFFu16;
            for &b in data {
                crc ^= u16::from(b) << 8;
                for _ in 0..8 {
                    crc = if crc & 0x8000 != 0 {
                        (crc << 1) ^ 0x1021
                    } else {
                        crc << 1
                    };
                }
            }
            crc
        };
        let data: Vec<u8> = (0..=255u8).chain((0..=255u8).rev()).collect();
        for n in [0, 1, 2, 7, 100, 512] {
            assert_eq!(crc16(&data[..n]), bitwise(&data[..n]));
        }
    }

    #[test]
    fn cobs_round_trips_zeros_and_long_runs() {
        let cases: Vec<Vec<u8>> = vec![
            vec![],
            vec![0],
            vec![0, 0],
            vec![1],
            vec![1, 0, 2],
            vec![0, 1, 0],
            (1..=253).collect(),
            (1..=254).map(|i| i as u8).collect(),
            (0..255).map(|i| (i % 255 + 1) as u8).collect(),
            (0..600).map(|i| if i % 300 == 0 { 0 } else { 7 }).collect(),
            {
                let mut v: Vec<u8> = vec![9; 254];
                v.push(0);
                v.push(5);
                v
            },
        ];
        for data in cases {
            let mut enc = vec![0u8; data.len() + data.len().div_ceil(254) + 1];
            let n = cobs_encode(&data, &mut enc).unwrap();
            assert!(n <= data.len() + data.len().div_ceil(254).max(1), "len {}", data.len());
            assert!(!enc[..n].contains(&0));
            let mut dec = vec![0u8; n];
            let m = cobs_decode(&enc[..n], &mut dec).unwrap();
            assert_eq!(&dec[..m], &data[..], "len {}", data.len());
            // Too small an output is refused, never a panic.
            assert_eq!(cobs_encode(&data, &mut enc[..n - 1]), None);
        }
        // Exactly 254 non-zero bytes: one 0xFF block and nothing else.
        let data = [3u8; 254];
        let mut enc = [0u8; 256];
        assert_eq!(cobs_encode(&data, &mut enc), Some(255));
        assert_eq!(enc[0], 0xFF);
        // A code byte pointing past the end is an error.
        assert_eq!(cobs_decode(&[5, 1, 2], &mut [0u8; 8]), None);
    }

    #[test]
    fn every_message_round_trips() {
        let msgs = [
            Message::Setpoints(sample_setpoints()),
            Message::Setpoints(Setpoints {
                mode: MotionMode::Stop,
                failsafe: true,
                legs: [LegSetpoint::default(); LEG_COUNT],
            }),
            Message::Heartbeat(Heartbeat {
                uptime_ms: u32::MAX,
                failsafe: true,
            }),
            Message::Heartbeat(Heartbeat::default()),
            Message::Status(sample_status()),
            Message::Status(Status::default()),
        ];
        for (k, msg) in msgs.iter().enumerate() {
            for seq in [0u32, 1, 0x0100_0000, u32::MAX] {
                let r = roundtrip(seq, msg);
                assert_eq!(r.seq, seq);
                assert_eq!(r.message, quantized(msg), "message {k}");
                // Decoding what was decoded is lossless.
                assert_eq!(roundtrip(seq, &r.message).message, r.message);
            }
        }
        // Fields come back within half a wire unit.
        let Message::Setpoints(s) = roundtrip(3, &msgs[0]).message else {
            panic!("type changed")
        };
        for (a, b) in s.legs.iter().zip(sample_setpoints().legs) {
            assert!((a.hip_yaw_rad - b.hip_yaw_rad).abs() <= 0.5e-4 + 1e-7);
            assert!((a.nozzle_pitch_rad - b.nozzle_pitch_rad).abs() <= 0.5e-4 + 1e-7);
            assert!((a.thrust_n - b.thrust_n).abs() <= 0.5e-3 + 1e-7);
        }
        assert_eq!(s.mode, MotionMode::Follow);
        let Message::Status(st) = roundtrip(4, &msgs[4]).message else {
            panic!("type changed")
        };
        assert_eq!((st.leak, st.faults, st.failsafe), (0b10, 0b110, true));
        assert_eq!(st.last_setpoint_seq, 0xDEAD_BEEF);
        assert!((st.battery_v - 14.812).abs() < 1e-6);
    }

    #[test]
    fn fixed_point_rounds_saturates_and_maps_nan_to_zero() {
        assert_eq!(angle_to_wire(0.00005), 1); // half away from zero
        assert_eq!(angle_to_wire(-0.00005), -1);
        assert_eq!(angle_to_wire(0.000049), 0);
        assert_eq!(angle_to_wire(10.0), i16::MAX);
        assert_eq!(angle_to_wire(-10.0), i16::MIN);
        assert_eq!(angle_to_wire(f32::NAN), 0);
        assert_eq!(angle_to_wire(std::f32::consts::PI), 31416);
        assert_eq!(thrust_to_wire(-1.0), 0);
        assert_eq!(thrust_to_wire(f32::NAN), 0);
        assert_eq!(thrust_to_wire(100.0), u16::MAX);
        assert_eq!(thrust_to_wire(1.2345), 1235);
        assert_eq!(volts_to_wire(16.8), 16800);
        for q in [i16::MIN, -12345, -1, 0, 1, 31416, i16::MAX] {
            assert_eq!(angle_to_wire(angle_from_wire(q)), q);
        }
        for q in [0u16, 1, 999, 1000, 65535] {
            assert_eq!(thrust_to_wire(thrust_from_wire(q)), q);
            assert_eq!(volts_to_wire(volts_from_wire(q)), q);
        }
    }

    /// Builds a frame from a hand-made body (bypassing `encode`'s checks).
    fn frame_from_body(body: &[u8], fix_crc: bool) -> Vec<u8> {
        let mut body = body.to_vec();
        if fix_crc {
            let n = body.len() - 2;
            let crc = crc16(&body[..n]);
            body[n..].copy_from_slice(&crc.to_le_bytes());
        }
        let mut out = vec![0u8; body.len() + 3];
        let n = frame_body(&body, &mut out).unwrap();
        out.truncate(n);
        out
    }

    fn decode_one(bytes: &[u8]) -> (Result<Received, DecodeError>, DecoderStats) {
        let mut dec = Decoder::new();
        let mut out = Vec::new();
        dec.feed(bytes, |r| out.push(r));
        assert_eq!(out.len(), 1, "{bytes:02x?}");
        (out[0], *dec.stats())
    }

    #[test]
    fn each_error_is_reported_and_counted() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(9, &Message::Heartbeat(Heartbeat::default()), &mut buf).unwrap();
        let mut body = [0u8; MAX_BODY_LEN];
        let blen = cobs_decode(&buf[..n - 1], &mut body).unwrap();
        let body = &body[..blen];

        // CRC: flip one payload bit.
        let mut bad = body.to_vec();
        bad[7] ^= 0x10;
        let (r, s) = decode_one(&frame_from_body(&bad, false));
        assert_eq!((r, s.crc), (Err(DecodeError::Crc), 1));
        // Version.
        let mut bad = body.to_vec();
        bad[0] = 2;
        let (r, s) = decode_one(&frame_from_body(&bad, true));
        assert_eq!((r, s.version), (Err(DecodeError::Version(2)), 1));
        // Unknown type.
        let mut bad = body.to_vec();
        bad[1] = 0x7E;
        let (r, s) = decode_one(&frame_from_body(&bad, true));
        assert_eq!((r, s.unknown_type), (Err(DecodeError::UnknownType(0x7E)), 1));
        // Payload one byte short / one byte long, with a valid CRC.
        let mut short = body[..blen - 3].to_vec();
        short.extend_from_slice(&[0, 0]);
        let (r, s) = decode_one(&frame_from_body(&short, true));
        assert_eq!((r, s.truncated), (Err(DecodeError::Truncated), 1));
        let mut long = body[..blen - 2].to_vec();
        long.extend_from_slice(&[1, 0, 0]);
        let (r, s) = decode_one(&frame_from_body(&long, true));
        assert_eq!((r, s.too_long), (Err(DecodeError::TooLong), 1));
        // Shorter than header + CRC.
        let (r, s) = decode_one(&[3, 1, 1, 0]);
        assert_eq!((r, s.truncated), (Err(DecodeError::Truncated), 1));
        // COBS code pointing past the end.
        let (r, s) = decode_one(&[9, 1, 1, 0]);
        assert_eq!((r, s.cobs), (Err(DecodeError::Cobs), 1));
        // Mode byte 4.
        let mut sp = [0u8; MAX_FRAME_LEN];
        let n = encode(1, &Message::Setpoints(sample_setpoints()), &mut sp).unwrap();
        let mut spb = [0u8; MAX_BODY_LEN];
        let m = cobs_decode(&sp[..n - 1], &mut spb).unwrap();
        spb[HEADER_LEN] = 4;
        let (r, s) = decode_one(&frame_from_body(&spb[..m], true));
        assert_eq!((r, s.invalid_field), (Err(DecodeError::InvalidField), 1));
        // Overlong, counted once, then the next frame decodes.
        let mut stream = vec![0x55u8; 3 * MAX_ENCODED_LEN];
        stream.push(0);
        stream.extend_from_slice(&buf[..n_heartbeat()]);
        let mut dec = Decoder::new();
        let mut out = Vec::new();
        for chunk in stream.chunks(7) {
            dec.feed(chunk, |r| out.push(r));
        }
        assert_eq!(out.len(), 2);
        assert_eq!(out[0], Err(DecodeError::Overlong));
        assert_eq!(out[1].unwrap().seq, 9);
        assert_eq!((dec.stats().overlong, dec.stats().frames), (1, 1));
        assert_eq!(dec.stats().bytes, stream.len() as u64);
    }

    fn n_heartbeat() -> usize {
        HEADER_LEN + HEARTBEAT_PAYLOAD_LEN + CRC_LEN + 2
    }

    #[test]
    fn empty_frames_and_split_frames() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(42, &Message::Status(sample_status()), &mut buf).unwrap();
        let mut stream = vec![0, 0];
        stream.extend_from_slice(&buf[..n]);
        stream.push(0);
        let mut dec = Decoder::new();
        let mut got = 0;
        // One byte at a time: the frame is split everywhere.
        for b in &stream {
            let mut input: &[u8] = std::slice::from_ref(b);
            while let Some(r) = dec.next_frame(&mut input) {
                assert_eq!(r.unwrap().seq, 42);
                got += 1;
            }
            assert!(input.is_empty());
        }
        assert_eq!(got, 1);
        assert_eq!(dec.stats().empty, 3);
        assert_eq!(dec.pending(), 0);
        // next_frame stops right after a frame and leaves the rest.
        let mut two = buf[..n].to_vec();
        two.extend_from_slice(&buf[..n]);
        let mut input: &[u8] = &two;
        assert!(dec.next_frame(&mut input).unwrap().is_ok());
        assert_eq!(input.len(), n);
    }

    #[test]
    fn encode_refuses_a_small_buffer() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let msg = Message::Setpoints(sample_setpoints());
        let n = encode(1, &msg, &mut buf).unwrap();
        for len in 0..n {
            assert!(encode(1, &msg, &mut buf[..len]).is_err(), "len {len}");
        }
        assert_eq!(n, MAX_FRAME_LEN, "setpoints are the longest frame");
    }

    /// The example frame of docs/leg-protocol.md.
    #[test]
    fn documented_example_frame() {
        let msg = Message::Heartbeat(Heartbeat {
            uptime_ms: 1000,
            failsafe: false,
        });
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(5, &msg, &mut buf).unwrap();
        let hex: Vec<String> = buf[..n].iter().map(|b| format!("{b:02X}")).collect();
        let body_crc = crc16(&[0x01, 0x02, 0x05, 0, 0, 0, 0xE8, 0x03, 0, 0, 0]);
        let [lo, hi] = body_crc.to_le_bytes();
        // Body 01 02 05 00 00 00 E8 03 00 00 00 lo hi; zeros at 3,4,5,8,9,10.
        // The CRC, 0x07FD, was also checked with an independent bitwise
        // CRC-16/CCITT-FALSE written in Python.
        let expect = [
            0x04, 0x01, 0x02, 0x05, 0x01, 0x01, 0x03, 0xE8, 0x03, 0x01, 0x01, 0x03, lo, hi, 0x00,
        ];
        assert_eq!(&buf[..n], &expect, "{}", hex.join(" "));
        assert_eq!(hex.join(" "), "04 01 02 05 01 01 03 E8 03 01 01 03 FD 07 00");
    }
}
