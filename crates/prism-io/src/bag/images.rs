//! Camera images from bags: `sensor_msgs/Image` (raw pixels) and
//! `sensor_msgs/CompressedImage` (PNG or JPEG), as the RGB images of a [`CameraImage`].

use super::wire::{Decoder, Wire, WireError};
use prism_topomap::CameraImage;

/// A raw image's pixels as RGB: `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`.
fn to_rgb(
    encoding: &str,
    width: usize,
    height: usize,
    step: usize,
    data: &[u8],
) -> Result<Vec<u8>, WireError> {
    let channels = match encoding {
        "rgb8" | "bgr8" => 3,
        "rgba8" | "bgra8" => 4,
        "mono8" | "8UC1" => 1,
        other => {
            return Err(WireError(format!(
                "image encoding {other:?} (rgb8, bgr8, rgba8, bgra8 or mono8 expected)"
            )));
        }
    };
    if width == 0
        || height == 0
        || step < width.saturating_mul(channels)
        || data.len() < step.saturating_mul(height)
    {
        return Err(WireError(format!(
            "{width}×{height} {encoding} pixels do not fit in {} bytes of step {step}",
            data.len()
        )));
    }
    let mut rgb = Vec::with_capacity(width * height * 3);
    for row in data.chunks_exact(step).take(height) {
        for pixel in row[..width * channels].chunks_exact(channels) {
            match (encoding, channels) {
                (_, 1) => rgb.extend_from_slice(&[pixel[0]; 3]),
                ("bgr8" | "bgra8", _) => rgb.extend_from_slice(&[pixel[2], pixel[1], pixel[0]]),
                _ => rgb.extend_from_slice(&pixel[..3]),
            }
        }
    }
    Ok(rgb)
}

/// Decodes a `sensor_msgs/Image`; returns its stamp (ns) and the image named `name`.
pub fn decode_raw(bytes: &[u8], wire: Wire, name: &str) -> Result<(i64, CameraImage), WireError> {
    let mut decoder = Decoder::new(bytes, wire)?;
    let (stamp_ns, _) = header(&mut decoder)?;
    let height = decoder.u32()? as usize;
    let width = decoder.u32()? as usize;
    let encoding = decoder.string()?;
    let _big_endian = decoder.u8()?;
    let step = decoder.u32()? as usize;
    let data = decoder.bytes()?;
    let rgb = to_rgb(&encoding, width, height, step, data)?;
    Ok((stamp_ns, image(name, width, height, rgb)))
}

/// Decodes a `sensor_msgs/CompressedImage` (PNG or JPEG, from its bytes).
pub fn decode_compressed(
    bytes: &[u8],
    wire: Wire,
    name: &str,
) -> Result<(i64, CameraImage), WireError> {
    let mut decoder = Decoder::new(bytes, wire)?;
    let (stamp_ns, _) = header(&mut decoder)?;
    let _format = decoder.string()?;
    let data = decoder.bytes()?;
    let decoded = image::load_from_memory(data)
        .map_err(|error| WireError(format!("compressed image: {error}")))?
        .to_rgb8();
    let (width, height) = (decoded.width() as usize, decoded.height() as usize);
    Ok((stamp_ns, image(name, width, height, decoded.into_raw())))
}

fn image(name: &str, width: usize, height: usize, rgb: Vec<u8>) -> CameraImage {
    CameraImage {
        name: name.to_string(),
        width: width as u32,
        height: height as u32,
        rgb,
    }
}

fn header(decoder: &mut Decoder) -> Result<(i64, String), WireError> {
    if decoder.wire() == Wire::Ros1 {
        decoder.u32()?;
    }
    Ok((decoder.time_ns()?, decoder.string()?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::wire::Encoder;

    #[test]
    fn raw_and_compressed_images_decode_to_rgb() {
        let mut encoder = Encoder::new();
        encoder.time_ns(5);
        encoder.string("camera");
        encoder.u32(1);
        encoder.u32(2);
        encoder.string("bgr8");
        encoder.u8(0);
        encoder.u32(6);
        encoder.bytes(&[1, 2, 3, 4, 5, 6]);
        let (stamp, raw) = decode_raw(&encoder.finish(), Wire::Cdr, "/front").unwrap();
        assert_eq!((stamp, raw.width, raw.height), (5, 2, 1));
        assert_eq!(raw.rgb, vec![3, 2, 1, 6, 5, 4]);

        let mut png = Vec::new();
        image::RgbImage::from_raw(2, 1, vec![9, 8, 7, 6, 5, 4])
            .unwrap()
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let mut encoder = Encoder::new();
        encoder.time_ns(7);
        encoder.string("camera");
        encoder.string("png");
        encoder.bytes(&png);
        let (_, compressed) = decode_compressed(&encoder.finish(), Wire::Cdr, "/back").unwrap();
        assert_eq!(compressed.rgb, vec![9, 8, 7, 6, 5, 4]);

        let mut encoder = Encoder::new();
        encoder.time_ns(5);
        encoder.string("camera");
        encoder.u32(100);
        encoder.u32(100);
        encoder.string("rgb8");
        encoder.u8(0);
        encoder.u32(300);
        encoder.bytes(&[0; 30]);
        assert!(decode_raw(&encoder.finish(), Wire::Cdr, "/x").is_err());

        // An image of no pixels with a zero step is refused, not a panic.
        let mut encoder = Encoder::new();
        encoder.time_ns(5);
        encoder.string("camera");
        encoder.u32(3);
        encoder.u32(0);
        encoder.string("rgb8");
        encoder.u8(0);
        encoder.u32(0);
        encoder.bytes(&[]);
        assert!(decode_raw(&encoder.finish(), Wire::Cdr, "/x").is_err());
    }
}
