//! Bounded, validating datagram decode and encode.
//!
//! A datagram is rejected (never a panic) when it is empty, larger than [`MAX_DATAGRAM`], not
//! valid protobuf for the message, or lacks what the protocol requires (a header with a sequence
//! number and the right message type).

use crate::proto::egm::{EgmRobot, EgmSensor, egm_header::MessageType};
use crate::proto::sensor::SensorSample;
use prost::Message;
use thiserror::Error;

/// Largest datagram accepted, bytes. A fully populated `EgmRobot` is ≈ 1.1 KB.
pub const MAX_DATAGRAM: usize = 4096;

/// Receive buffer, bytes: larger than any accepted datagram, so an oversized one is seen whole
/// and refused instead of silently truncated by the socket.
pub const RECV_BUFFER: usize = 65_536;

/// Why a datagram was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// Zero bytes.
    #[error("empty datagram")]
    Empty,
    /// Larger than [`MAX_DATAGRAM`].
    #[error("datagram of {len} bytes exceeds the {max}-byte limit")]
    Oversized {
        /// Its length.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// Not valid protobuf for the expected message.
    #[error("not a valid {message}: {reason}")]
    Malformed {
        /// The message expected.
        message: &'static str,
        /// prost's description.
        reason: String,
    },
    /// Valid protobuf, but not what the protocol requires.
    #[error("invalid {message}: {reason}")]
    Invalid {
        /// The message expected.
        message: &'static str,
        /// What is missing or wrong.
        reason: String,
    },
}

fn bounded(bytes: &[u8]) -> Result<(), DecodeError> {
    match bytes.len() {
        0 => Err(DecodeError::Empty),
        len if len > MAX_DATAGRAM => Err(DecodeError::Oversized { len, max: MAX_DATAGRAM }),
        _ => Ok(()),
    }
}

fn decode<M: Message + Default>(bytes: &[u8], message: &'static str) -> Result<M, DecodeError> {
    bounded(bytes)?;
    M::decode(bytes).map_err(|e| DecodeError::Malformed {
        message,
        reason: e.to_string(),
    })
}

fn check_header(
    header: Option<&crate::proto::egm::EgmHeader>,
    message: &'static str,
    expected: MessageType,
) -> Result<(), DecodeError> {
    let invalid = |reason: String| DecodeError::Invalid { message, reason };
    let h = header.ok_or_else(|| invalid("no header".into()))?;
    if h.seqno.is_none() {
        return Err(invalid("header without a sequence number".into()));
    }
    let t = h.mtype();
    if t != expected {
        return Err(invalid(format!("message type {t:?}, expected {expected:?}")));
    }
    Ok(())
}

/// Decodes a controller → sensor datagram: an `EgmRobot` with a header, a sequence number and
/// message type DATA.
pub fn decode_robot(bytes: &[u8]) -> Result<EgmRobot, DecodeError> {
    let m: EgmRobot = decode(bytes, "EgmRobot")?;
    check_header(m.header.as_ref(), "EgmRobot", MessageType::MsgtypeData)?;
    Ok(m)
}

/// Decodes a sensor → controller datagram: an `EgmSensor` with a header, a sequence number and
/// message type CORRECTION.
pub fn decode_sensor(bytes: &[u8]) -> Result<EgmSensor, DecodeError> {
    let m: EgmSensor = decode(bytes, "EgmSensor")?;
    check_header(m.header.as_ref(), "EgmSensor", MessageType::MsgtypeCorrection)?;
    Ok(m)
}

/// Decodes an external sensor sample; its time must be finite.
pub fn decode_sample(bytes: &[u8]) -> Result<SensorSample, DecodeError> {
    let m: SensorSample = decode(bytes, "SensorSample")?;
    if !m.time_s.is_finite() {
        return Err(DecodeError::Invalid {
            message: "SensorSample",
            reason: format!("time stamp {}", m.time_s),
        });
    }
    Ok(m)
}

/// Encodes any message into a fresh buffer.
pub fn encode(message: &impl Message) -> Vec<u8> {
    message.encode_to_vec()
}
