//! CDR (little-endian, plain, as ROS 2's DDS middlewares write it) with the 4-byte
//! encapsulation header `00 01 00 00` in front, as the bytes appear in a DDS sample and
//! in a rosbag.

use ros2_client::dds::rustdds::serialization::{from_bytes, to_vec};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::message::DecodeError;

/// The encapsulation header of little-endian plain CDR.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A message's bytes: header, then its CDR encoding.
#[must_use]
pub fn encode<T: Serialize>(message: &T) -> Vec<u8> {
    let body = to_vec::<T, byteorder::LittleEndian>(message).expect("ROS messages serialise");
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    out
}

/// A message from its bytes (header, then CDR; big-endian CDR is taken too).
///
/// # Errors
/// [`DecodeError::Cdr`] naming `type_name` when the bytes are not such a message.
pub fn decode<T: DeserializeOwned>(bytes: &[u8], type_name: &str) -> Result<T, DecodeError> {
    let err = |reason: String| DecodeError::Cdr {
        type_name: type_name.to_string(),
        reason,
    };
    if bytes.len() < 4 {
        return Err(err(format!(
            "{} bytes, shorter than the encapsulation header",
            bytes.len()
        )));
    }
    let body = &bytes[4..];
    let decoded = match bytes[..2] {
        [0x00, 0x01] => from_bytes::<T, byteorder::LittleEndian>(body),
        [0x00, 0x00] => from_bytes::<T, byteorder::BigEndian>(body),
        [a, b] => {
            return Err(err(format!(
                "encapsulation {a:#04x}{b:02x} is not plain CDR"
            )));
        }
        _ => unreachable!("two bytes"),
    };
    let (message, used) = decoded.map_err(|e| err(e.to_string()))?;
    // CDR pads the end to 4 bytes at most; more is not this type
    if body.len() > used + 3 {
        return Err(err(format!(
            "{} bytes left over after the message",
            body.len() - used
        )));
    }
    Ok(message)
}
