//! The two wire formats of ROS messages: ROS 1 serialization and ROS 2's CDR.
//!
//! ROS 1 packs fields little-endian with no padding; strings are a `u32` length and the bytes.
//! CDR (OMG XCDR1, as ROS 2 writes it) starts with a 4-byte encapsulation header
//! (`00 01` little-endian, `00 00` big-endian, then two option bytes) and aligns every
//! primitive to its own size, counted from the end of that header; strings are a `u32` length
//! that includes a terminating NUL. Sequences are a `u32` count and the elements in both.
//!
//! A reader never trusts a count: every length is checked against the bytes that remain, so a
//! corrupt message is an error, not a huge allocation or a panic.

use std::fmt;

/// Which wire format a message is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wire {
    /// ROS 1 serialization (`.bag` files, MCAP's `ros1` encoding).
    Ros1,
    /// ROS 2 CDR (MCAP's `cdr` encoding).
    Cdr,
}

/// A message that does not decode.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WireError(pub String);

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for WireError {}

/// Reads fields in order from one serialized message.
pub struct Decoder<'a> {
    bytes: &'a [u8],
    position: usize,
    /// CDR's alignment origin (after the encapsulation header); `None` for ROS 1.
    align_origin: Option<usize>,
    big_endian: bool,
    wire: Wire,
}

impl<'a> Decoder<'a> {
    /// A decoder of `bytes` in `wire` format (the CDR header is read here).
    pub fn new(bytes: &'a [u8], wire: Wire) -> Result<Self, WireError> {
        let mut decoder = Decoder {
            bytes,
            position: 0,
            align_origin: None,
            big_endian: false,
            wire,
        };
        if wire == Wire::Cdr {
            let header = decoder.take(4)?;
            // Plain CDR only: big-endian `00 00` or little-endian `00 01` (parameter lists,
            // PL_CDR, lay fields out otherwise).
            decoder.big_endian = match (header[0], header[1]) {
                (0, 0) => true,
                (0, 1) => false,
                (a, b) => {
                    return Err(WireError(format!(
                        "CDR encapsulation {a:02x} {b:02x} is not plain CDR"
                    )));
                }
            };
            decoder.align_origin = Some(4);
        }
        Ok(decoder)
    }

    /// The wire format.
    pub fn wire(&self) -> Wire {
        self.wire
    }

    fn take(&mut self, count: usize) -> Result<&'a [u8], WireError> {
        let end = self
            .position
            .checked_add(count)
            .filter(|&end| end <= self.bytes.len())
            .ok_or_else(|| {
                WireError(format!(
                    "message ends after {} bytes, {count} more needed at byte {}",
                    self.bytes.len(),
                    self.position
                ))
            })?;
        let slice = &self.bytes[self.position..end];
        self.position = end;
        Ok(slice)
    }

    fn align(&mut self, size: usize) -> Result<(), WireError> {
        if let Some(origin) = self.align_origin {
            let offset = (self.position - origin) % size;
            if offset != 0 {
                self.take(size - offset)?;
            }
        }
        Ok(())
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], WireError> {
        self.align(N)?;
        let mut bytes: [u8; N] = self.take(N)?.try_into().expect("take returns N bytes");
        if self.big_endian {
            bytes.reverse();
        }
        Ok(bytes)
    }

    /// One byte.
    pub fn u8(&mut self) -> Result<u8, WireError> {
        Ok(self.take(1)?[0])
    }

    /// A `bool` (one byte).
    pub fn bool(&mut self) -> Result<bool, WireError> {
        Ok(self.u8()? != 0)
    }

    /// A `uint32`.
    pub fn u32(&mut self) -> Result<u32, WireError> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    /// An `int32`.
    pub fn i32(&mut self) -> Result<i32, WireError> {
        Ok(i32::from_le_bytes(self.array()?))
    }

    /// A `float32`.
    pub fn f32(&mut self) -> Result<f32, WireError> {
        Ok(f32::from_le_bytes(self.array()?))
    }

    /// A `float64`.
    pub fn f64(&mut self) -> Result<f64, WireError> {
        Ok(f64::from_le_bytes(self.array()?))
    }

    /// A sequence length, checked against the bytes left for elements of `element_size`.
    pub fn count(&mut self, element_size: usize) -> Result<usize, WireError> {
        let count = self.u32()? as usize;
        let left = self.bytes.len() - self.position;
        if count.saturating_mul(element_size.max(1)) > left {
            return Err(WireError(format!(
                "a sequence of {count} elements does not fit in the {left} bytes left"
            )));
        }
        Ok(count)
    }

    /// A `string` (UTF-8; invalid bytes are replaced).
    pub fn string(&mut self) -> Result<String, WireError> {
        let length = self.count(1)?;
        let bytes = self.take(length)?;
        let bytes = match self.wire {
            Wire::Cdr => bytes.strip_suffix(&[0]).unwrap_or(bytes),
            Wire::Ros1 => bytes,
        };
        Ok(String::from_utf8_lossy(bytes).into_owned())
    }

    /// A `uint8[]` (or `byte[]`), borrowed.
    pub fn bytes(&mut self) -> Result<&'a [u8], WireError> {
        let length = self.count(1)?;
        self.take(length)
    }

    /// A `float32[]`.
    pub fn f32_sequence(&mut self) -> Result<Vec<f32>, WireError> {
        let count = self.count(4)?;
        (0..count).map(|_| self.f32()).collect()
    }

    /// Skips `count` fixed `float64`s (covariances).
    pub fn skip_f64(&mut self, count: usize) -> Result<(), WireError> {
        for _ in 0..count {
            self.f64()?;
        }
        Ok(())
    }

    /// A time stamp, nanoseconds: ROS 1 `time` (`uint32` sec, `uint32` nsec) or ROS 2
    /// `builtin_interfaces/Time` (`int32` sec, `uint32` nanosec).
    pub fn time_ns(&mut self) -> Result<i64, WireError> {
        let seconds = match self.wire {
            Wire::Ros1 => i64::from(self.u32()?),
            Wire::Cdr => i64::from(self.i32()?),
        };
        let nanoseconds = i64::from(self.u32()?);
        Ok(seconds * 1_000_000_000 + nanoseconds)
    }
}

/// Writes fields in order, in CDR little-endian (the encoding ROS 2 tools write).
pub struct Encoder {
    bytes: Vec<u8>,
}

impl Default for Encoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Encoder {
    /// A CDR little-endian message, its encapsulation header written.
    pub fn new() -> Self {
        Encoder {
            bytes: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, size: usize) {
        while !(self.bytes.len() - 4).is_multiple_of(size) {
            self.bytes.push(0);
        }
    }

    /// One byte.
    pub fn u8(&mut self, value: u8) {
        self.bytes.push(value);
    }

    /// A `uint32`.
    pub fn u32(&mut self, value: u32) {
        self.align(4);
        self.bytes.extend_from_slice(&value.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, value: i32) {
        self.align(4);
        self.bytes.extend_from_slice(&value.to_le_bytes());
    }

    /// A `float32`.
    pub fn f32(&mut self, value: f32) {
        self.align(4);
        self.bytes.extend_from_slice(&value.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, value: f64) {
        self.align(8);
        self.bytes.extend_from_slice(&value.to_le_bytes());
    }

    /// A `string`, NUL-terminated as CDR wants.
    pub fn string(&mut self, value: &str) {
        self.u32(value.len() as u32 + 1);
        self.bytes.extend_from_slice(value.as_bytes());
        self.bytes.push(0);
    }

    /// A `uint8[]`.
    pub fn bytes(&mut self, value: &[u8]) {
        self.u32(value.len() as u32);
        self.bytes.extend_from_slice(value);
    }

    /// A `float32[]`.
    pub fn f32_sequence(&mut self, values: &[f32]) {
        self.u32(values.len() as u32);
        for &value in values {
            self.f32(value);
        }
    }

    /// A `builtin_interfaces/Time` from nanoseconds.
    pub fn time_ns(&mut self, nanoseconds: i64) {
        self.i32(nanoseconds.div_euclid(1_000_000_000) as i32);
        self.u32(nanoseconds.rem_euclid(1_000_000_000) as u32);
    }

    /// The encoded message.
    pub fn finish(self) -> Vec<u8> {
        self.bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_round_trips_with_alignment() {
        let mut encoder = Encoder::new();
        encoder.u8(7);
        encoder.f64(1.5);
        encoder.string("laser");
        encoder.f32_sequence(&[1.0, 2.0]);
        encoder.time_ns(-1_500_000_000);
        let bytes = encoder.finish();
        // The f64 after one byte is padded to offset 8 of the body.
        assert_eq!(bytes.len() - 4, 8 + 8 + 4 + 6 + 2 + 4 + 8 + 8);
        let mut decoder = Decoder::new(&bytes, Wire::Cdr).unwrap();
        assert_eq!(decoder.u8().unwrap(), 7);
        assert_eq!(decoder.f64().unwrap(), 1.5);
        assert_eq!(decoder.string().unwrap(), "laser");
        assert_eq!(decoder.f32_sequence().unwrap(), vec![1.0, 2.0]);
        assert_eq!(decoder.time_ns().unwrap(), -1_500_000_000);
    }

    #[test]
    fn ros1_has_no_padding_and_counts_are_checked() {
        let mut bytes = vec![1u8];
        bytes.extend_from_slice(&3u32.to_le_bytes());
        bytes.extend_from_slice(b"abc");
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        let mut decoder = Decoder::new(&bytes, Wire::Ros1).unwrap();
        assert!(decoder.bool().unwrap());
        assert_eq!(decoder.string().unwrap(), "abc");
        assert!(decoder.f32_sequence().is_err());
        assert!(decoder.u8().is_err());
    }
}
