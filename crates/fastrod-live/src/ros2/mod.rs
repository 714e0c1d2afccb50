//! ROS 2 without a ROS installation: DDS topics through `ros2-client` (RustDDS), wire
//! compatible with Humble (the `ros2` feature) or Jazzy (`ros2-jazzy`).
//!
//! In: one topic per marker, `geometry_msgs/PoseStamped` on `<prefix>/<marker>/pose`
//! (vrpn_mocap's layout) or the Vicon bridge's message on `/vicon/<subject>/<segment>`
//! (`vicon_receiver/msg/Position`: mm, float32, a frame number; the type name and a
//! leading `std_msgs/Header` are settings, since forks differ). Out, each stamped with
//! the input's stamp: `<prefix>/poses` (`geometry_msgs/PoseArray`: node `j`'s position
//! with the frame of element `min(j, n−1)`), `<prefix>/path` (`nav_msgs/Path`, the
//! centreline for RViz), `<prefix>/markers` (`visualization_msgs/MarkerArray`: the arm
//! as a line strip of its diameter, the measured markers as spheres), and
//! `std_msgs/Float64MultiArray`s `<prefix>/kappa` (3 × (n−1), component-major),
//! `<prefix>/nu` (3 × n) and `<prefix>/coefficients` (P), which have no header.
//!
//! The messages are serde structs in [`msgs`], so their CDR encoding ([`cdr`]) is what
//! goes on the wire; the tests compare it with an independent encoder (`rosbags`).

pub mod cdr;
pub mod msgs;
mod node;

pub use node::{
    FrameMessages, MarkerFormat, Qos, RosInput, RosNode, RosOutput, RosSender, RosSink, RosSource,
    frame_messages,
};
