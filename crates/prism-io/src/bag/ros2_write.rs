//! Frames written as a ROS 2 bag in MCAP (`convert`): standard messages in CDR with their
//! `ros2msg` schemas, so that `ros2 bag`, rosbags, Foxglove and this reader open it.
//!
//! Topics: `/scan` (`sensor_msgs/LaserScan`, frame `laser`) or `/points`
//! (`sensor_msgs/PointCloud2`, frame `base_link`), `/odom` (`nav_msgs/Odometry`,
//! `odom → base_link`), the same transform on `/tf`, `base_link → laser` on `/tf_static`, and,
//! when the frames carry a reference pose, `/ground_truth` (`nav_msgs/Odometry`,
//! `map → base_link`).

use super::mcap_write::McapWriter;
use super::messages::{Header, LaserScanMsg, PointCloudMsg, StampedTransform, Transform3};
use prism_topomap::{Frame, RangeData};
use std::io::{self, Seek, Write};

/// The separator between the definitions of a message and its dependencies.
const SEPARATOR: &str =
    "================================================================================\n";

const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE: &str =
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n";
const POSE_COV: &str =
    "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n";
const TWIST: &str =
    "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n";
const TWIST_COV: &str =
    "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n";
const TRANSFORM_STAMPED: &str = "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n";
const TRANSFORM: &str = "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n";
const POINT_FIELD: &str = "MSG: sensor_msgs/PointField\nuint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\nuint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n";

const LASER_SCAN: &str = "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n";
const POINT_CLOUD2: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n";
const ODOMETRY: &str = "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n";
const TF_MESSAGE: &str = "geometry_msgs/TransformStamped[] transforms\n";

/// A message definition followed by its dependencies, as `ros2 bag` stores it.
fn definition(main: &str, dependencies: &[&str]) -> String {
    let mut text = main.to_string();
    for dependency in dependencies {
        text.push_str(SEPARATOR);
        text.push_str(dependency);
    }
    text
}

/// The QoS `ros2 bag record` stores for a latched topic such as `/tf_static` (reliable,
/// transient local, keep last 1), so that `ros2 bag play` republishes it to late subscribers.
const TRANSIENT_LOCAL_QOS: &str = "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

/// The shortest range a converted scan claims, metres.
const RANGE_MIN: f32 = 0.01;

/// Writes frames as a ROS 2 MCAP bag.
pub struct Ros2BagWriter<W: Write + Seek> {
    writer: McapWriter<W>,
    scan: u16,
    points: u16,
    odometry: u16,
    tf: u16,
    tf_static: u16,
    reference: u16,
    mount_written: bool,
}

impl<W: Write + Seek> Ros2BagWriter<W> {
    /// Starts the bag.
    pub fn new(out: W) -> io::Result<Self> {
        let mut writer = McapWriter::new(out, "ros2")?;
        let scan_schema = writer.add_schema(
            "sensor_msgs/msg/LaserScan",
            "ros2msg",
            definition(LASER_SCAN, &[HEADER, TIME]).as_bytes(),
        );
        let cloud_schema = writer.add_schema(
            "sensor_msgs/msg/PointCloud2",
            "ros2msg",
            definition(POINT_CLOUD2, &[HEADER, TIME, POINT_FIELD]).as_bytes(),
        );
        let odometry_schema = writer.add_schema(
            "nav_msgs/msg/Odometry",
            "ros2msg",
            definition(
                ODOMETRY,
                &[
                    HEADER, TIME, POSE_COV, POSE, POINT, QUATERNION, TWIST_COV, TWIST, VECTOR3,
                ],
            )
            .as_bytes(),
        );
        let tf_schema = writer.add_schema(
            "tf2_msgs/msg/TFMessage",
            "ros2msg",
            definition(
                TF_MESSAGE,
                &[
                    TRANSFORM_STAMPED,
                    HEADER,
                    TIME,
                    TRANSFORM,
                    VECTOR3,
                    QUATERNION,
                ],
            )
            .as_bytes(),
        );
        Ok(Ros2BagWriter {
            scan: writer.add_channel(scan_schema, "/scan", "cdr"),
            points: writer.add_channel(cloud_schema, "/points", "cdr"),
            odometry: writer.add_channel(odometry_schema, "/odom", "cdr"),
            tf: writer.add_channel(tf_schema, "/tf", "cdr"),
            tf_static: writer.add_channel_with(
                tf_schema,
                "/tf_static",
                "cdr",
                &[("offered_qos_profiles", TRANSIENT_LOCAL_QOS)],
            ),
            reference: writer.add_channel(odometry_schema, "/ground_truth", "cdr"),
            writer,
            mount_written: false,
        })
    }

    /// Writes one frame at its stamp (stamps before 0 are written as 0).
    pub fn write(&mut self, frame: &Frame) -> io::Result<()> {
        let stamp_ns = (frame.stamp.max(0.0) * 1e9).round() as i64;
        let time = stamp_ns as u64;
        let header = |frame_id: &str| Header {
            stamp_ns,
            frame_id: frame_id.into(),
        };
        let odometry = StampedTransform {
            header: header("odom"),
            child_frame: "base_link".into(),
            transform: Transform3::from_pose2(frame.odom_from_base),
        };
        match &frame.range {
            RangeData::Scan(scan) => {
                if !self.mount_written {
                    let mount = StampedTransform {
                        header: header("base_link"),
                        child_frame: "laser".into(),
                        transform: Transform3::from_pose2(scan.base_from_laser),
                    };
                    self.writer.write(
                        self.tf_static,
                        time,
                        &StampedTransform::encode_tf(&[mount]),
                    )?;
                    self.mount_written = true;
                }
                let count = scan.ranges.len().max(1) as f64;
                let message = LaserScanMsg {
                    header: header("laser"),
                    angle_min: scan.angle_min as f32,
                    angle_max: (scan.angle_min + (count - 1.0) * scan.angle_increment) as f32,
                    angle_increment: scan.angle_increment as f32,
                    range_min: RANGE_MIN,
                    range_max: scan.range_max,
                    ranges: scan.ranges.clone(),
                };
                self.writer.write(self.scan, time, &message.encode())?;
            }
            RangeData::Cloud(cloud) => {
                let message = PointCloudMsg {
                    header: header("base_link"),
                    points: cloud.points.clone(),
                };
                self.writer.write(self.points, time, &message.encode())?;
            }
        }
        self.writer
            .write(self.odometry, time, &odometry.encode_odometry())?;
        self.writer
            .write(self.tf, time, &StampedTransform::encode_tf(&[odometry]))?;
        if let Some(truth) = frame.truth {
            let reference = StampedTransform {
                header: header("map"),
                child_frame: "base_link".into(),
                transform: Transform3::from_pose2(truth),
            };
            self.writer
                .write(self.reference, time, &reference.encode_odometry())?;
        }
        Ok(())
    }

    /// Writes the summary; returns the output.
    pub fn finish(self) -> io::Result<W> {
        self.writer.finish()
    }
}
