//! The ROS 2 settings that `fastrod live` and `fastrod replay` share. The options exist in
//! every build; using them needs a build with the `ros2` feature.

use fastrod_core::Arm;
use fastrod_live::MarkerNames;
use fastrod_live::transport::{Sink, Source};

/// ROS 2 topics, message types and QoS.
#[derive(clap::Args, Clone, Debug)]
pub struct RosArgs {
    /// The marker messages: `json` (UDP and stdin/stdout), or for ROS 2 `posestamped`
    /// (geometry_msgs/PoseStamped on `<--ros-pose-prefix>/<marker>/pose`, as vrpn_mocap
    /// publishes) or `vicon` (vicon_receiver messages on
    /// `<--ros-vicon-prefix>/<--vicon-subject>/<marker>`, in mm). Default: `json`, and
    /// `posestamped` for ROS 2.
    #[arg(long, default_value = "auto")]
    pub format: String,
    /// PoseStamped topics' prefix.
    #[arg(long, default_value = "/vrpn_mocap")]
    pub ros_pose_prefix: String,
    /// Vicon topics' prefix.
    #[arg(long, default_value = "/vicon")]
    pub ros_vicon_prefix: String,
    /// The Vicon subject's name (the middle of `/vicon/<subject>/<segment>`).
    #[arg(long, default_value = "fastrod")]
    pub vicon_subject: String,
    /// The Vicon message's ROS type (forks rename it).
    #[arg(long, default_value = "vicon_receiver/msg/Position")]
    pub vicon_type: String,
    /// The Vicon messages start with a std_msgs/Header (some forks add one).
    #[arg(long)]
    pub vicon_header: bool,
    /// Output topics' prefix: `<prefix>/poses` (PoseArray), `/path` (nav_msgs/Path),
    /// `/markers` (MarkerArray), `/kappa`, `/nu`, `/coefficients` (Float64MultiArray).
    #[arg(long, default_value = "/fastrod")]
    pub ros_output_prefix: String,
    /// The frame id of the published messages (the arm's base frame).
    #[arg(long, default_value = "fastrod_base")]
    pub frame_id: String,
    /// QoS reliability of the marker topics: `best-effort` (matches every publisher;
    /// vrpn_mocap's) or `reliable`.
    #[arg(long, default_value = "best-effort")]
    pub ros_qos: String,
    /// The DDS domain (ROS_DOMAIN_ID).
    #[arg(long, default_value_t = 0)]
    pub ros_domain: u16,
}

#[cfg(feature = "ros2")]
mod with_ros {
    use super::*;
    use anyhow::{Context, bail};
    use fastrod_live::ros2::{
        MarkerFormat, Qos, RosInput, RosNode, RosOutput, RosSender, RosSink, RosSource,
    };

    /// A ROS 2 node.
    pub type Node = RosNode;

    impl RosArgs {
        fn input(&self) -> anyhow::Result<RosInput> {
            let format = match self.format.as_str() {
                "posestamped" | "auto" => MarkerFormat::PoseStamped {
                    prefix: self.ros_pose_prefix.clone(),
                },
                "vicon" => MarkerFormat::Vicon {
                    prefix: self.ros_vicon_prefix.clone(),
                    subject: self.vicon_subject.clone(),
                    type_name: self.vicon_type.clone(),
                    header: self.vicon_header,
                },
                f => bail!("--format `{f}` for ROS 2: use posestamped or vicon"),
            };
            let qos = match self.ros_qos.as_str() {
                "best-effort" => Qos::BestEffort,
                "reliable" => Qos::Reliable,
                q => bail!("--ros-qos `{q}`: use best-effort or reliable"),
            };
            Ok(RosInput {
                format,
                qos,
                frame_id: self.frame_id.clone(),
            })
        }

        /// A node named `name` on the domain.
        pub fn node(&self, name: &str) -> anyhow::Result<Node> {
            RosNode::new(name, self.ros_domain).context("cannot start the ROS 2 node")
        }

        /// Subscriptions to the marker topics.
        pub fn source(&self, node: &Node, names: &MarkerNames) -> anyhow::Result<Box<dyn Source>> {
            Ok(Box::new(
                RosSource::new(node, names, &self.input()?)
                    .context("cannot subscribe to the marker topics")?,
            ))
        }

        /// Publishers of the results.
        pub fn sink(&self, node: &Node, arm: &Arm) -> anyhow::Result<Box<dyn Sink>> {
            let out = RosOutput {
                prefix: self.ros_output_prefix.clone(),
                frame_id: self.frame_id.clone(),
            };
            Ok(Box::new(
                RosSink::new(node, arm, &out).context("cannot advertise the output topics")?,
            ))
        }

        /// Publishers of the marker topics (replay).
        pub fn sender<'n>(
            &self,
            node: &'n Node,
            names: &MarkerNames,
        ) -> anyhow::Result<RosSender<'n>> {
            RosSender::new(node, names, &self.input()?)
                .context("cannot advertise the marker topics")
        }
    }
}

#[cfg(not(feature = "ros2"))]
mod without_ros {
    use super::*;

    const NO_ROS: &str = "this fastrod was built without ROS 2; build it with `cargo install --path . --features ros2` (pure Rust, no ROS installation needed)";

    /// No ROS 2 in this build.
    pub struct Node;

    /// A stand-in with no topics.
    pub struct RosSender;

    impl fastrod_live::replay::MocapSender for RosSender {
        fn per_marker(&self) -> bool {
            true
        }
        fn send(
            &mut self,
            _: &fastrod_live::replay::Outgoing<'_>,
        ) -> Result<(), fastrod_live::transport::TransportError> {
            Err(fastrod_live::transport::TransportError::Ros(NO_ROS.into()))
        }
    }

    impl RosSender {
        /// Never called: there is no node.
        pub fn wait_for_subscribers(&self, _: std::time::Duration) -> bool {
            false
        }
    }

    impl RosArgs {
        /// Refuses: no ROS 2 in this build.
        pub fn node(&self, _name: &str) -> anyhow::Result<Node> {
            anyhow::bail!("{NO_ROS}")
        }
        /// Refuses: no ROS 2 in this build.
        pub fn source(&self, _: &Node, _: &MarkerNames) -> anyhow::Result<Box<dyn Source>> {
            anyhow::bail!("{NO_ROS}")
        }
        /// Refuses: no ROS 2 in this build.
        pub fn sink(&self, _: &Node, _: &Arm) -> anyhow::Result<Box<dyn Sink>> {
            anyhow::bail!("{NO_ROS}")
        }
        /// Refuses: no ROS 2 in this build.
        pub fn sender(&self, _: &Node, _: &MarkerNames) -> anyhow::Result<RosSender> {
            anyhow::bail!("{NO_ROS}")
        }
    }
}
