//! The ROS messages the mapper reads, decoded from either wire format, and the ones `convert`
//! writes (CDR).
//!
//! Only the fields the mapper uses are kept; the others are read past. Field order follows the
//! message definitions of `std_msgs`, `sensor_msgs`, `nav_msgs`, `geometry_msgs` and
//! `tf2_msgs` (ROS 1 Noetic, ROS 2 Humble and later: the same fields, except ROS 1's `Header`
//! carries a `seq`).

use super::wire::{Decoder, Encoder, Wire, WireError};
use prism_topomap::Pose2;

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// Stamp, nanoseconds.
    pub stamp_ns: i64,
    /// Frame of the data.
    pub frame_id: String,
}

impl Header {
    /// The header that opens a serialized message.
    pub fn decode_bytes(bytes: &[u8], wire: Wire) -> Result<Header, WireError> {
        Header::decode(&mut Decoder::new(bytes, wire)?)
    }

    fn decode(decoder: &mut Decoder) -> Result<Header, WireError> {
        if decoder.wire() == Wire::Ros1 {
            decoder.u32()?; // seq
        }
        Ok(Header {
            stamp_ns: decoder.time_ns()?,
            frame_id: frame_name(decoder.string()?),
        })
    }

    fn encode(&self, encoder: &mut Encoder) {
        encoder.time_ns(self.stamp_ns);
        encoder.string(&self.frame_id);
    }
}

/// A frame id without the leading `/` of ROS 1's tf (`/base_link` is `base_link`).
fn frame_name(frame: String) -> String {
    match frame.strip_prefix('/') {
        Some(stripped) => stripped.to_string(),
        None => frame,
    }
}

/// A rigid transform in 3D: translation, then rotation as a unit quaternion `[x, y, z, w]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform3 {
    /// Translation, metres.
    pub translation: [f64; 3],
    /// Rotation quaternion `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

impl Default for Transform3 {
    fn default() -> Self {
        Transform3 {
            translation: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

impl Transform3 {
    /// The planar part: x, y and the yaw `atan2(2(wz + xy), 1 − 2(y² + z²))`.
    pub fn to_pose2(&self) -> Pose2 {
        let [x, y, z, w] = self.rotation;
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        Pose2::new(self.translation[0], self.translation[1], yaw)
    }

    /// A planar pose as a transform at height 0.
    pub fn from_pose2(pose: Pose2) -> Transform3 {
        let (sin, cos) = (pose.theta / 2.0).sin_cos();
        Transform3 {
            translation: [pose.x, pose.y, 0.0],
            rotation: [0.0, 0.0, sin, cos],
        }
    }

    /// Maps a point: `R·p + t`, the quaternion normalised first.
    pub fn transform_point(&self, point: [f64; 3]) -> [f64; 3] {
        let [qx, qy, qz, qw] = self.rotation;
        let norm = (qx * qx + qy * qy + qz * qz + qw * qw).sqrt();
        let (x, y, z, w) = if norm > 0.0 && norm.is_finite() {
            (qx / norm, qy / norm, qz / norm, qw / norm)
        } else {
            (0.0, 0.0, 0.0, 1.0)
        };
        let [px, py, pz] = point;
        let rotated = [
            (1.0 - 2.0 * (y * y + z * z)) * px
                + 2.0 * (x * y - w * z) * py
                + 2.0 * (x * z + w * y) * pz,
            2.0 * (x * y + w * z) * px
                + (1.0 - 2.0 * (x * x + z * z)) * py
                + 2.0 * (y * z - w * x) * pz,
            2.0 * (x * z - w * y) * px
                + 2.0 * (y * z + w * x) * py
                + (1.0 - 2.0 * (x * x + y * y)) * pz,
        ];
        [
            rotated[0] + self.translation[0],
            rotated[1] + self.translation[1],
            rotated[2] + self.translation[2],
        ]
    }

    /// `a_from_c = a_from_b ∘ b_from_c` (`self` is `a_from_b`): `t = R_ab·t_bc + t_ab`,
    /// `q = q_ab ⊗ q_bc`.
    pub fn compose(&self, b_from_c: &Transform3) -> Transform3 {
        let [x1, y1, z1, w1] = self.rotation;
        let [x2, y2, z2, w2] = b_from_c.rotation;
        Transform3 {
            translation: self.transform_point(b_from_c.translation),
            rotation: [
                w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            ],
        }
    }

    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.translation
            .iter()
            .chain(&self.rotation)
            .all(|v| v.is_finite())
    }

    fn decode(decoder: &mut Decoder) -> Result<Transform3, WireError> {
        let translation = [decoder.f64()?, decoder.f64()?, decoder.f64()?];
        let rotation = [
            decoder.f64()?,
            decoder.f64()?,
            decoder.f64()?,
            decoder.f64()?,
        ];
        Ok(Transform3 {
            translation,
            rotation,
        })
    }

    fn encode(&self, encoder: &mut Encoder) {
        for &value in self.translation.iter().chain(&self.rotation) {
            encoder.f64(value);
        }
    }
}

/// `sensor_msgs/LaserScan`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LaserScanMsg {
    /// Header (stamp of the first beam, laser frame).
    pub header: Header,
    /// Angle of the first beam, radians.
    pub angle_min: f32,
    /// Angle of the last beam, radians.
    pub angle_max: f32,
    /// Angle between beams, radians.
    pub angle_increment: f32,
    /// Shortest valid range, metres.
    pub range_min: f32,
    /// Longest valid range, metres.
    pub range_max: f32,
    /// Ranges, metres.
    pub ranges: Vec<f32>,
}

impl LaserScanMsg {
    /// Decodes one message.
    pub fn decode(bytes: &[u8], wire: Wire) -> Result<Self, WireError> {
        let mut decoder = Decoder::new(bytes, wire)?;
        let header = Header::decode(&mut decoder)?;
        let angle_min = decoder.f32()?;
        let angle_max = decoder.f32()?;
        let angle_increment = decoder.f32()?;
        let _time_increment = decoder.f32()?;
        let _scan_time = decoder.f32()?;
        let range_min = decoder.f32()?;
        let range_max = decoder.f32()?;
        let ranges = decoder.f32_sequence()?;
        Ok(LaserScanMsg {
            header,
            angle_min,
            angle_max,
            angle_increment,
            range_min,
            range_max,
            ranges,
        })
    }

    /// Encodes as CDR (no intensities).
    pub fn encode(&self) -> Vec<u8> {
        let mut encoder = Encoder::new();
        self.header.encode(&mut encoder);
        for value in [
            self.angle_min,
            self.angle_max,
            self.angle_increment,
            0.0,
            0.0,
            self.range_min,
            self.range_max,
        ] {
            encoder.f32(value);
        }
        encoder.f32_sequence(&self.ranges);
        encoder.f32_sequence(&[]);
        encoder.finish()
    }
}

/// `sensor_msgs/PointCloud2`, reduced to its `x`, `y`, `z` fields.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloudMsg {
    /// Header (sensor frame).
    pub header: Header,
    /// The points, in the sensor frame; points with a non-finite coordinate are kept as read.
    pub points: Vec<[f32; 3]>,
}

/// `sensor_msgs/PointField` datatypes.
const FLOAT32: u8 = 7;
const FLOAT64: u8 = 8;

/// The `PointField`s of packed `float32` `x`, `y`, `z` (12 bytes a point).
fn encode_xyz_fields(encoder: &mut Encoder) {
    encoder.u32(3);
    for (index, name) in ["x", "y", "z"].iter().enumerate() {
        encoder.string(name);
        encoder.u32(4 * index as u32);
        encoder.u8(FLOAT32);
        encoder.u32(1);
    }
}

/// The `(offset, size)` of the `x`, `y` and `z` fields among a cloud's `PointField`s.
fn xyz_fields(decoder: &mut Decoder) -> Result<[(usize, usize); 3], WireError> {
    let field_count = decoder.count(9)?;
    let mut fields: [Option<(usize, usize)>; 3] = [None; 3];
    for _ in 0..field_count {
        let name = decoder.string()?;
        let offset = decoder.u32()? as usize;
        let datatype = decoder.u8()?;
        let _count = decoder.u32()?;
        let Some(axis) = ["x", "y", "z"].iter().position(|axis| *axis == name) else {
            continue;
        };
        let size = match datatype {
            FLOAT32 => 4,
            FLOAT64 => 8,
            other => {
                return Err(WireError(format!(
                    "point cloud coordinates of datatype {other} (float32 or float64 expected)"
                )));
            }
        };
        fields[axis] = Some((offset, size));
    }
    match fields {
        [Some(x), Some(y), Some(z)] => Ok([x, y, z]),
        _ => Err(WireError("the point cloud has no x, y and z fields".into())),
    }
}

impl PointCloudMsg {
    /// Decodes one message; the `x`, `y`, `z` fields must be `float32` or `float64`.
    pub fn decode(bytes: &[u8], wire: Wire) -> Result<Self, WireError> {
        let mut decoder = Decoder::new(bytes, wire)?;
        let header = Header::decode(&mut decoder)?;
        let height = decoder.u32()? as usize;
        let width = decoder.u32()? as usize;
        let fields = xyz_fields(&mut decoder)?;
        let big_endian = decoder.bool()?;
        let point_step = decoder.u32()? as usize;
        let row_step = decoder.u32()? as usize;
        let data = decoder.bytes()?;
        if fields
            .iter()
            .any(|&(offset, size)| offset + size > point_step)
        {
            return Err(WireError("a point field lies outside point_step".into()));
        }
        if height == 0 || width == 0 {
            return Ok(PointCloudMsg {
                header,
                points: Vec::new(),
            });
        }
        // Rows may be padded: `row_step ≥ width · point_step`.
        if point_step == 0
            || width.saturating_mul(point_step) > row_step
            || height.saturating_mul(row_step) > data.len()
        {
            return Err(WireError(format!(
                "{height} rows of {width} points ({point_step} bytes each, rows of {row_step}) do not fit in {} bytes of data",
                data.len()
            )));
        }
        let read = |point: &[u8], (offset, size): (usize, usize)| -> f32 {
            let field = &point[offset..offset + size];
            match (size, big_endian) {
                (4, false) => f32::from_le_bytes(field.try_into().expect("4 bytes")),
                (4, true) => f32::from_be_bytes(field.try_into().expect("4 bytes")),
                (_, false) => f64::from_le_bytes(field.try_into().expect("8 bytes")) as f32,
                (_, true) => f64::from_be_bytes(field.try_into().expect("8 bytes")) as f32,
            }
        };
        let points = data
            .chunks_exact(row_step)
            .take(height)
            .flat_map(|row| row.chunks_exact(point_step).take(width))
            .map(|point| fields.map(|field| read(point, field)))
            .collect();
        Ok(PointCloudMsg { header, points })
    }

    /// Encodes as CDR: an unorganised cloud of `float32` `x`, `y`, `z`.
    pub fn encode(&self) -> Vec<u8> {
        let mut encoder = Encoder::new();
        self.header.encode(&mut encoder);
        encoder.u32(1);
        encoder.u32(self.points.len() as u32);
        encode_xyz_fields(&mut encoder);
        encoder.u8(0);
        encoder.u32(12);
        encoder.u32(12 * self.points.len() as u32);
        let data: Vec<u8> = self
            .points
            .iter()
            .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
            .collect();
        encoder.bytes(&data);
        encoder.u8(1);
        encoder.finish()
    }
}

/// A pose of `child_frame` in `header.frame_id`: `nav_msgs/Odometry` (its pose part),
/// `geometry_msgs/PoseStamped` or one `geometry_msgs/TransformStamped` of a `/tf` message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StampedTransform {
    /// Header: the parent frame and the stamp.
    pub header: Header,
    /// The child frame (empty for `PoseStamped`).
    pub child_frame: String,
    /// `parent_from_child`.
    pub transform: Transform3,
}

impl StampedTransform {
    /// Header, child frame and pose: the layout of `geometry_msgs/TransformStamped`, and the
    /// start of `nav_msgs/Odometry`.
    fn decode_with_child(decoder: &mut Decoder) -> Result<Self, WireError> {
        Ok(StampedTransform {
            header: Header::decode(decoder)?,
            child_frame: frame_name(decoder.string()?),
            transform: Transform3::decode(decoder)?,
        })
    }

    /// Decodes a `nav_msgs/Odometry`.
    pub fn decode_odometry(bytes: &[u8], wire: Wire) -> Result<Self, WireError> {
        Self::decode_with_child(&mut Decoder::new(bytes, wire)?)
    }

    /// Decodes a `geometry_msgs/PoseStamped`.
    pub fn decode_pose_stamped(bytes: &[u8], wire: Wire) -> Result<Self, WireError> {
        let mut decoder = Decoder::new(bytes, wire)?;
        let header = Header::decode(&mut decoder)?;
        let transform = Transform3::decode(&mut decoder)?;
        Ok(StampedTransform {
            header,
            child_frame: String::new(),
            transform,
        })
    }

    /// Decodes a `tf2_msgs/TFMessage` (or ROS 1 `tf/tfMessage`): its transforms.
    pub fn decode_tf(bytes: &[u8], wire: Wire) -> Result<Vec<Self>, WireError> {
        let mut decoder = Decoder::new(bytes, wire)?;
        let count = decoder.count(60)?;
        (0..count)
            .map(|_| Self::decode_with_child(&mut decoder))
            .collect()
    }

    /// Encodes as a CDR `nav_msgs/Odometry` (zero covariances and twist).
    pub fn encode_odometry(&self) -> Vec<u8> {
        let mut encoder = Encoder::new();
        self.header.encode(&mut encoder);
        encoder.string(&self.child_frame);
        self.transform.encode(&mut encoder);
        // Pose covariance, twist (linear, angular) and twist covariance.
        for _ in 0..(36 + 6 + 36) {
            encoder.f64(0.0);
        }
        encoder.finish()
    }

    /// Encodes transforms as a CDR `tf2_msgs/TFMessage`.
    pub fn encode_tf(transforms: &[StampedTransform]) -> Vec<u8> {
        let mut encoder = Encoder::new();
        encoder.u32(transforms.len() as u32);
        for transform in transforms {
            transform.header.encode(&mut encoder);
            encoder.string(&transform.child_frame);
            transform.transform.encode(&mut encoder);
        }
        encoder.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_round_trip_through_cdr() {
        let header = Header {
            stamp_ns: 1_234_567_890_123,
            frame_id: "laser".into(),
        };
        let scan = LaserScanMsg {
            header: header.clone(),
            angle_min: -1.5,
            angle_max: 1.5,
            angle_increment: 0.5,
            range_min: 0.1,
            range_max: 30.0,
            ranges: vec![1.0, 2.0, f32::INFINITY, 4.0, 5.0, 6.0, 7.0],
        };
        assert_eq!(
            LaserScanMsg::decode(&scan.encode(), Wire::Cdr).unwrap(),
            scan
        );
        let cloud = PointCloudMsg {
            header: header.clone(),
            points: vec![[1.0, 2.0, 3.0], [-1.0, 0.5, f32::NAN]],
        };
        let decoded = PointCloudMsg::decode(&cloud.encode(), Wire::Cdr).unwrap();
        assert_eq!(decoded.points[0], cloud.points[0]);
        assert!(decoded.points[1][2].is_nan());
        let pose = Pose2::new(3.0, -2.0, 2.5);
        let odometry = StampedTransform {
            header,
            child_frame: "base_link".into(),
            transform: Transform3::from_pose2(pose),
        };
        let decoded =
            StampedTransform::decode_odometry(&odometry.encode_odometry(), Wire::Cdr).unwrap();
        assert_eq!(decoded.child_frame, "base_link");
        let back = decoded.transform.to_pose2();
        assert!(back.distance_to(&pose) < 1e-12 && back.angle_to(&pose) < 1e-12);
        let tf = StampedTransform::decode_tf(
            &StampedTransform::encode_tf(&[odometry.clone(), odometry.clone()]),
            Wire::Cdr,
        )
        .unwrap();
        assert_eq!(tf, vec![odometry.clone(), odometry]);
    }

    #[test]
    fn padded_cloud_rows_are_read_row_by_row() {
        // Two rows of one float32 point each, rows padded to 16 bytes.
        let mut encoder = Encoder::new();
        Header::default().encode(&mut encoder);
        encoder.u32(2);
        encoder.u32(1);
        encode_xyz_fields(&mut encoder);
        encoder.u8(0);
        encoder.u32(12);
        encoder.u32(16);
        let data: Vec<u8> = [[1.0f32, 2.0, 3.0, 9.0], [4.0, 5.0, 6.0, 9.0]]
            .iter()
            .flat_map(|row| row.iter().flat_map(|v| v.to_le_bytes()))
            .collect();
        encoder.bytes(&data);
        encoder.u8(1);
        let cloud = PointCloudMsg::decode(&encoder.finish(), Wire::Cdr).unwrap();
        assert_eq!(cloud.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    }

    #[test]
    fn a_rotation_about_z_maps_points_as_the_planar_pose_does() {
        let pose = Pose2::new(1.0, 2.0, 0.7);
        let transform = Transform3::from_pose2(pose);
        let [x, y, z] = transform.transform_point([0.5, -1.0, 2.0]);
        let [px, py] = pose.transform_point([0.5, -1.0]);
        assert!((x - px).abs() < 1e-12 && (y - py).abs() < 1e-12 && (z - 2.0).abs() < 1e-12);
    }
}
