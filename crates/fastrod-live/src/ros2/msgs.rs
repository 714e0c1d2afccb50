//! The ROS 2 messages fastrod reads and writes, field for field in the order of their
//! `.msg` definitions (Humble and Jazzy define them alike), so that serde's CDR encoding
//! is the wire format. Names follow the ROS fields.
#![allow(missing_docs)] // the fields are the ROS messages' own

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Quaternion {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// `geometry_msgs/msg/PoseArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseArray {
    pub header: Header,
    pub poses: Vec<Pose>,
}

/// `nav_msgs/msg/Path`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    pub header: Header,
    pub poses: Vec<PoseStamped>,
}

/// `std_msgs/msg/ColorRGBA`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRGBA {
    pub r: f32,
    pub g: f32,
    pub b: f32,
    pub a: f32,
}

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UVCoordinate {
    pub u: f32,
    pub v: f32,
}

/// `visualization_msgs/msg/MeshFile`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    pub filename: String,
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker` (Humble and later: with the texture and mesh fields).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    pub header: Header,
    pub ns: String,
    pub id: i32,
    #[serde(rename = "type")]
    pub type_: i32,
    pub action: i32,
    pub pose: Pose,
    pub scale: Vector3,
    pub color: ColorRGBA,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub points: Vec<Point>,
    pub colors: Vec<ColorRGBA>,
    pub texture_resource: String,
    pub texture: CompressedImage,
    pub uv_coordinates: Vec<UVCoordinate>,
    pub text: String,
    pub mesh_resource: String,
    pub mesh_file: MeshFile,
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// `LINE_STRIP`.
    pub const LINE_STRIP: i32 = 4;
    /// `SPHERE_LIST`.
    pub const SPHERE_LIST: i32 = 7;
    /// `ADD`.
    pub const ADD: i32 = 0;
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    pub markers: Vec<Marker>,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}

/// `vicon_receiver/msg/Position` (the reference's Vicon bridge): translation in mm,
/// the rotation as a quaternion, no header.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ViconPosition {
    pub x_trans: f32,
    pub y_trans: f32,
    pub z_trans: f32,
    pub x_rot: f32,
    pub y_rot: f32,
    pub z_rot: f32,
    pub w: f32,
    pub segment_name: String,
    pub subject_name: String,
    pub frame_number: i32,
    pub translation_type: String,
}

/// The forks' variant of [`ViconPosition`] with a `std_msgs/Header` first.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ViconPositionStamped {
    pub header: Header,
    pub x_trans: f32,
    pub y_trans: f32,
    pub z_trans: f32,
    pub x_rot: f32,
    pub y_rot: f32,
    pub z_rot: f32,
    pub w: f32,
    pub segment_name: String,
    pub subject_name: String,
    pub frame_number: i32,
    pub translation_type: String,
}

impl ViconPositionStamped {
    /// The message without its header.
    #[must_use]
    pub fn without_header(self) -> (Header, ViconPosition) {
        (
            self.header,
            ViconPosition {
                x_trans: self.x_trans,
                y_trans: self.y_trans,
                z_trans: self.z_trans,
                x_rot: self.x_rot,
                y_rot: self.y_rot,
                z_rot: self.z_rot,
                w: self.w,
                segment_name: self.segment_name,
                subject_name: self.subject_name,
                frame_number: self.frame_number,
                translation_type: self.translation_type,
            },
        )
    }

    /// `v` with `header` in front.
    #[must_use]
    pub fn with_header(header: Header, v: ViconPosition) -> ViconPositionStamped {
        ViconPositionStamped {
            header,
            x_trans: v.x_trans,
            y_trans: v.y_trans,
            z_trans: v.z_trans,
            x_rot: v.x_rot,
            y_rot: v.y_rot,
            z_rot: v.z_rot,
            w: v.w,
            segment_name: v.segment_name,
            subject_name: v.subject_name,
            frame_number: v.frame_number,
            translation_type: v.translation_type,
        }
    }
}
