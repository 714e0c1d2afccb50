//! The DDS node, the marker subscriptions (a [`Source`]), the result publishers (a
//! [`Sink`]) and the replay's marker publishers (a [`MocapSender`]).

use std::sync::Mutex;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use fastrod_core::{Arm, Pose};
use futures::StreamExt;
use ros2_client::dds::{Context, ContextOptions, Node, Publisher, Subscription};
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile, qos};
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::msgs;
use crate::json::pose_of;
use crate::message::{DecodeError, MarkerNames, Message, Reading};
use crate::quaternion::quaternion_from_rotation;
use crate::replay::{MocapSender, Outgoing};
use crate::transport::{Published, Receipt, Sink, Source, TransportError, seconds_of, stamp_of};

fn ros(what: &str, e: impl std::fmt::Display) -> TransportError {
    TransportError::Ros(format!("{what}: {e}"))
}

/// Work for the node's thread: spawn a task on its executor.
type Job = Box<dyn FnOnce(&smol::LocalExecutor<'static>) + Send>;

/// A ROS 2 node with its thread, whose executor runs the node's spinner (discovery) and
/// the subscriptions' tasks (their streams are not `Send`, so they live on one thread).
pub struct RosNode {
    node: Mutex<Node>,
    jobs: Option<smol::channel::Sender<Job>>,
    thread: Option<JoinHandle<()>>,
    _context: Context,
}

impl RosNode {
    /// A node `/name` on DDS domain `domain`.
    ///
    /// # Errors
    /// [`TransportError::Ros`] when DDS cannot start (no network interface, a bad name).
    pub fn new(name: &str, domain: u16) -> Result<RosNode, TransportError> {
        let context = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|e| ros("starting DDS", e))?;
        let node_name = NodeName::new("/", &format!("{name}_{}", std::process::id()))
            .map_err(|e| ros("the node's name", format!("{e:?}")))?;
        let mut node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false))
            .map_err(|e| ros("creating the node", format!("{e:?}")))?;
        let spinner = node.spinner().map_err(|e| ros("the node's spinner", e))?;
        let (jobs, incoming) = smol::channel::unbounded::<Job>();
        let thread = std::thread::Builder::new()
            .name("fastrod-ros2".into())
            .spawn(move || {
                let local = smol::LocalExecutor::new();
                local.spawn(spinner.spin()).detach();
                // run the tasks until the node is dropped (its job channel closes)
                smol::block_on(local.run(async {
                    while let Ok(job) = incoming.recv().await {
                        job(&local);
                    }
                }));
            })
            .map_err(|e| ros("starting the ROS 2 thread", e))?;
        Ok(RosNode {
            node: Mutex::new(node),
            jobs: Some(jobs),
            thread: Some(thread),
            _context: context,
        })
    }

    fn run(&self, job: Job) {
        if let Some(j) = &self.jobs {
            let _ = j.try_send(job);
        }
    }

    fn topic(
        &self,
        name: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, TransportError> {
        let (package, ty) = split_type(type_name)?;
        let topic_name = Name::parse(name)
            .map_err(|e| ros(&format!("the topic name `{name}`"), format!("{e:?}")))?;
        self.node
            .lock()
            .expect("the node is not poisoned")
            .create_topic(&topic_name, MessageTypeName::new(package, ty), qos)
            .map_err(|e| ros(&format!("topic `{name}`"), e))
    }

    fn publisher<M: Serialize>(
        &self,
        name: &str,
        type_name: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>, TransportError> {
        let topic = self.topic(name, type_name, &qos)?;
        self.node
            .lock()
            .expect("the node is not poisoned")
            .create_publisher::<M>(&topic, Some(qos))
            .map_err(|e| ros(&format!("publishing `{name}`"), e))
    }

    fn subscription<M: 'static>(
        &self,
        name: &str,
        type_name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, TransportError> {
        let topic = self.topic(name, type_name, &qos)?;
        self.node
            .lock()
            .expect("the node is not poisoned")
            .create_subscription::<M>(&topic, Some(qos))
            .map_err(|e| ros(&format!("subscribing to `{name}`"), e))
    }
}

impl RosNode {
    /// Subscribes to `topic` (of ROS type `type_name`, e.g. `geometry_msgs/msg/PoseArray`)
    /// and hands every message, with its receipt time, to the returned channel: a
    /// listener for tests, tools and examples.
    ///
    /// # Errors
    /// [`TransportError`] when the topic cannot be subscribed to.
    pub fn listen<M: DeserializeOwned + Send + 'static>(
        &self,
        topic: &str,
        type_name: &str,
        qos: Qos,
    ) -> Result<Receiver<(M, Instant)>, TransportError> {
        let subscription = self.subscription::<M>(topic, type_name, qos.profile(64))?;
        let (tx, rx) = channel();
        self.run(Box::new(move |local: &smol::LocalExecutor<'static>| {
            local
                .spawn(async move {
                    let stream = subscription.async_stream();
                    futures::pin_mut!(stream);
                    while let Some(r) = stream.next().await {
                        if let Ok((m, _)) = r
                            && tx.send((m, Instant::now())).is_err()
                        {
                            break;
                        }
                    }
                })
                .detach();
        }));
        Ok(rx)
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        // closing the job channel ends the thread's executor
        drop(self.jobs.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `pkg/msg/Type` (or `pkg/Type`) → (`pkg`, `Type`).
fn split_type(type_name: &str) -> Result<(&str, &str), TransportError> {
    let parts: Vec<&str> = type_name.split('/').collect();
    match parts.as_slice() {
        [p, "msg", t] | [p, t] if !p.is_empty() && !t.is_empty() => Ok((p, t)),
        _ => Err(TransportError::Invalid(format!(
            "the message type `{type_name}`: write package/msg/Type (e.g. vicon_receiver/msg/Position)"
        ))),
    }
}

/// The marker topics' message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MarkerFormat {
    /// `geometry_msgs/PoseStamped` on `<prefix>/<marker>/pose`, metres.
    PoseStamped {
        /// Topic prefix (`/vrpn_mocap`).
        prefix: String,
    },
    /// A vicon_receiver message on `<prefix>/<subject>/<marker>`, millimetres.
    Vicon {
        /// Topic prefix (`/vicon`).
        prefix: String,
        /// The Vicon subject.
        subject: String,
        /// The ROS type (`vicon_receiver/msg/Position`).
        type_name: String,
        /// Whether a `std_msgs/Header` comes first.
        header: bool,
    },
}

impl MarkerFormat {
    fn topic(&self, marker: &str) -> String {
        match self {
            MarkerFormat::PoseStamped { prefix } => {
                format!("{}/{marker}/pose", prefix.trim_end_matches('/'))
            }
            MarkerFormat::Vicon {
                prefix, subject, ..
            } => format!("{}/{subject}/{marker}", prefix.trim_end_matches('/')),
        }
    }

    fn type_name(&self) -> &str {
        match self {
            MarkerFormat::PoseStamped { .. } => "geometry_msgs/msg/PoseStamped",
            MarkerFormat::Vicon { type_name, .. } => type_name,
        }
    }
}

/// QoS reliability of the marker topics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Qos {
    /// Best effort: matches every publisher (vrpn_mocap publishes best effort).
    BestEffort,
    /// Reliable: only reliable publishers match.
    Reliable,
}

impl Qos {
    fn profile(self, depth: i32) -> QosProfile {
        let base = QosProfile::subscription_default().history(qos::History::KeepLast {
            depth: depth as usize,
        });
        match self {
            Qos::BestEffort => base,
            Qos::Reliable => base.reliability_reliable(qos::WhenFull::DEFAULT),
        }
    }
}

/// The marker topics: their message and QoS.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RosInput {
    /// The message and topic layout.
    pub format: MarkerFormat,
    /// Reliability.
    pub qos: Qos,
    /// The frame id the replay stamps its messages with.
    pub frame_id: String,
}

/// What a subscription task hands the loop.
struct Sample {
    marker: usize,
    at: Instant,
    body: Result<Converted, DecodeError>,
}

struct Converted {
    frame: Option<i64>,
    stamp: Option<(i32, u32)>,
    pose: Option<Pose>,
}

fn stamp(t: &msgs::Time) -> (i32, u32) {
    (t.sec, t.nanosec)
}

fn from_pose_stamped(m: msgs::PoseStamped) -> Result<Converted, DecodeError> {
    let p = m.pose;
    let pose = pose_of(
        [p.position.x, p.position.y, p.position.z],
        [
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
            p.orientation.w,
        ],
        "pose",
    )?;
    if m.header.stamp.nanosec >= 1_000_000_000 {
        return Err(DecodeError::field(
            "header.stamp.nanosec",
            "must be below 1e9",
        ));
    }
    Ok(Converted {
        frame: None,
        stamp: Some(stamp(&m.header.stamp)),
        pose: Some(pose),
    })
}

fn from_vicon(
    header: Option<msgs::Header>,
    m: msgs::ViconPosition,
) -> Result<Converted, DecodeError> {
    let p = [m.x_trans, m.y_trans, m.z_trans].map(|v| f64::from(v) * 1e-3);
    let q = [m.x_rot, m.y_rot, m.z_rot, m.w].map(f64::from);
    // the Vicon SDK reports an occluded segment as zeros
    let pose = if p.iter().chain(&q).all(|v| *v == 0.0) {
        None
    } else {
        Some(pose_of(p, q, "position")?)
    };
    Ok(Converted {
        frame: Some(i64::from(m.frame_number)),
        stamp: header.map(|h| stamp(&h.stamp)),
        pose,
    })
}

/// Subscriptions to the marker topics, one per marker.
pub struct RosSource {
    samples: Receiver<Sample>,
    what: String,
}

impl RosSource {
    /// Subscribes to every marker's topic on `node`.
    ///
    /// # Errors
    /// [`TransportError`] when a topic cannot be subscribed to.
    pub fn new(
        node: &RosNode,
        names: &MarkerNames,
        input: &RosInput,
    ) -> Result<RosSource, TransportError> {
        let (tx, rx) = channel::<Sample>();
        // a history deep enough that a reader thread descheduled by a busy machine loses
        // nothing (256 messages per marker: 2.5 s at 100 Hz, 0.26 s at 1 kHz); staleness is
        // the live loop's business (it drops stale frames and counts them), not the DDS
        // reader's
        let qos = input.qos.profile(256);
        let mut topics = Vec::new();
        for (marker, name) in names.names().iter().enumerate() {
            let topic = input.format.topic(name);
            let type_name = input.format.type_name();
            match &input.format {
                MarkerFormat::PoseStamped { .. } => {
                    let s =
                        node.subscription::<msgs::PoseStamped>(&topic, type_name, qos.clone())?;
                    spawn(node, s, marker, tx.clone(), from_pose_stamped);
                }
                MarkerFormat::Vicon { header: false, .. } => {
                    let s =
                        node.subscription::<msgs::ViconPosition>(&topic, type_name, qos.clone())?;
                    spawn(node, s, marker, tx.clone(), |m| from_vicon(None, m));
                }
                MarkerFormat::Vicon { header: true, .. } => {
                    let s = node.subscription::<msgs::ViconPositionStamped>(
                        &topic,
                        type_name,
                        qos.clone(),
                    )?;
                    spawn(node, s, marker, tx.clone(), |m| {
                        let (h, v) = m.without_header();
                        from_vicon(Some(h), v)
                    });
                }
            }
            topics.push(topic);
        }
        Ok(RosSource {
            samples: rx,
            what: format!("ROS 2 {} ({})", topics.join(", "), input.format.type_name()),
        })
    }
}

fn spawn<M: DeserializeOwned + Send + 'static>(
    node: &RosNode,
    subscription: Subscription<M>,
    marker: usize,
    tx: Sender<Sample>,
    convert: fn(M) -> Result<Converted, DecodeError>,
) {
    node.run(Box::new(move |local: &smol::LocalExecutor<'static>| {
        local
            .spawn(async move {
                let stream = subscription.async_stream();
                futures::pin_mut!(stream);
                while let Some(r) = stream.next().await {
                    let at = Instant::now();
                    let body = match r {
                        Ok((m, _info)) => convert(m),
                        Err(e) => Err(DecodeError::Cdr {
                            type_name: std::any::type_name::<M>()
                                .rsplit("::")
                                .next()
                                .unwrap_or("")
                                .into(),
                            reason: e.to_string(),
                        }),
                    };
                    if tx.send(Sample { marker, at, body }).is_err() {
                        break;
                    }
                }
            })
            .detach();
    }));
}

impl Source for RosSource {
    fn receive(
        &mut self,
        timeout: Duration,
        into: &mut Message,
    ) -> Result<Receipt, TransportError> {
        let sample = if timeout.is_zero() {
            match self.samples.try_recv() {
                Ok(s) => s,
                Err(TryRecvError::Empty) => return Ok(Receipt::Timeout),
                Err(TryRecvError::Disconnected) => return Ok(Receipt::Closed),
            }
        } else {
            match self.samples.recv_timeout(timeout) {
                Ok(s) => s,
                Err(RecvTimeoutError::Timeout) => return Ok(Receipt::Timeout),
                Err(RecvTimeoutError::Disconnected) => return Ok(Receipt::Closed),
            }
        };
        into.clear();
        match sample.body {
            Ok(c) => {
                into.frame = c.frame;
                into.stamp = c.stamp;
                into.time = c.stamp.map(seconds_of);
                into.whole_frame = false;
                into.readings.push(Reading {
                    marker: sample.marker,
                    pose: c.pose,
                });
                Ok(Receipt::Message(sample.at))
            }
            Err(e) => Ok(Receipt::Malformed(sample.at, e)),
        }
    }

    fn describe(&self) -> String {
        self.what.clone()
    }
}

/// The output topics.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RosOutput {
    /// Topic prefix (`/fastrod`).
    pub prefix: String,
    /// The frame id (the arm's base frame).
    pub frame_id: String,
}

/// Publishes each reconstructed frame (see the [module documentation](super)).
pub struct RosSink {
    poses: Publisher<msgs::PoseArray>,
    path: Publisher<msgs::Path>,
    markers: Publisher<msgs::MarkerArray>,
    kappa: Publisher<msgs::Float64MultiArray>,
    nu: Publisher<msgs::Float64MultiArray>,
    coefficients: Publisher<msgs::Float64MultiArray>,
    frame_id: String,
    diameter: f64,
    what: String,
}

impl RosSink {
    /// Advertises the output topics on `node` for `arm`.
    ///
    /// # Errors
    /// [`TransportError`] when a topic cannot be advertised.
    pub fn new(node: &RosNode, arm: &Arm, out: &RosOutput) -> Result<RosSink, TransportError> {
        let p = out.prefix.trim_end_matches('/');
        let qos = QosProfile::publisher_default().history(qos::History::KeepLast { depth: 8 });
        let radius = arm.element_radius();
        Ok(RosSink {
            poses: node.publisher(
                &format!("{p}/poses"),
                "geometry_msgs/msg/PoseArray",
                qos.clone(),
            )?,
            path: node.publisher(&format!("{p}/path"), "nav_msgs/msg/Path", qos.clone())?,
            markers: node.publisher(
                &format!("{p}/markers"),
                "visualization_msgs/msg/MarkerArray",
                qos.clone(),
            )?,
            kappa: node.publisher(
                &format!("{p}/kappa"),
                "std_msgs/msg/Float64MultiArray",
                qos.clone(),
            )?,
            nu: node.publisher(
                &format!("{p}/nu"),
                "std_msgs/msg/Float64MultiArray",
                qos.clone(),
            )?,
            coefficients: node.publisher(
                &format!("{p}/coefficients"),
                "std_msgs/msg/Float64MultiArray",
                qos,
            )?,
            frame_id: out.frame_id.clone(),
            diameter: 2.0 * radius.iter().sum::<f64>() / radius.len() as f64,
            what: format!("ROS 2 {p}/{{poses,path,markers,kappa,nu,coefficients}}"),
        })
    }
}

/// The messages of one frame (what [`RosSink`] publishes).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameMessages {
    /// Node poses.
    pub poses: msgs::PoseArray,
    /// The centreline.
    pub path: msgs::Path,
    /// The arm and the markers.
    pub markers: msgs::MarkerArray,
    /// κ, 3 × (n−1).
    pub kappa: msgs::Float64MultiArray,
    /// ν, 3 × n.
    pub nu: msgs::Float64MultiArray,
    /// The coefficients.
    pub coefficients: msgs::Float64MultiArray,
}

fn ros_pose(p: &Pose) -> msgs::Pose {
    let [x, y, z, w] = quaternion_from_rotation(&p.lab_from_material);
    msgs::Pose {
        position: msgs::Point {
            x: p.position[0],
            y: p.position[1],
            z: p.position[2],
        },
        orientation: msgs::Quaternion { x, y, z, w },
    }
}

fn multiarray(labels: &[(&str, usize)], data: Vec<f64>) -> msgs::Float64MultiArray {
    let mut stride = data.len();
    let dim = labels
        .iter()
        .map(|(label, size)| {
            let d = msgs::MultiArrayDimension {
                label: (*label).to_string(),
                size: *size as u32,
                stride: stride as u32,
            };
            stride /= (*size).max(1);
            d
        })
        .collect();
    msgs::Float64MultiArray {
        layout: msgs::MultiArrayLayout {
            dim,
            data_offset: 0,
        },
        data,
    }
}

/// The messages of one published frame, stamped `stamp` in frame `frame_id`, for an arm
/// drawn `diameter` wide.
#[must_use]
pub fn frame_messages(p: &Published<'_>, frame_id: &str, diameter: f64) -> FrameMessages {
    let header = msgs::Header {
        stamp: msgs::Time {
            sec: p.stamp.0,
            nanosec: p.stamp.1,
        },
        frame_id: frame_id.to_string(),
    };
    let posture = &p.result.posture;
    let n = posture.lab_from_material.len();
    let poses: Vec<msgs::Pose> = posture
        .position
        .iter()
        .enumerate()
        .map(|(j, x)| {
            ros_pose(&Pose {
                lab_from_material: posture.lab_from_material[j.min(n - 1)],
                position: *x,
            })
        })
        .collect();
    let point = |x: &fastrod_core::Vec3| msgs::Point {
        x: x[0],
        y: x[1],
        z: x[2],
    };
    let marker =
        |id: i32, type_: i32, scale: f64, color: msgs::ColorRGBA, points: Vec<msgs::Point>| {
            msgs::Marker {
                header: header.clone(),
                ns: "fastrod".into(),
                id,
                type_,
                action: msgs::Marker::ADD,
                pose: msgs::Pose::default(),
                scale: msgs::Vector3 {
                    x: scale,
                    y: scale,
                    z: scale,
                },
                color,
                points,
                ..msgs::Marker::default()
            }
        };
    let arm = marker(
        0,
        msgs::Marker::LINE_STRIP,
        diameter,
        msgs::ColorRGBA {
            r: 1.0,
            g: 0.55,
            b: 0.1,
            a: 1.0,
        },
        posture.position.iter().map(point).collect(),
    );
    let measured = marker(
        1,
        msgs::Marker::SPHERE_LIST,
        2.5 * diameter,
        msgs::ColorRGBA {
            r: 0.1,
            g: 0.45,
            b: 1.0,
            a: 1.0,
        },
        p.markers
            .position
            .iter()
            .zip(&p.markers.valid)
            .filter(|(_, v)| **v)
            .map(|(x, _)| point(x))
            .collect(),
    );
    let comp = |v: &[fastrod_core::Vec3]| -> Vec<f64> {
        (0..3).flat_map(|a| v.iter().map(move |x| x[a])).collect()
    };
    let s = &p.result.strain;
    FrameMessages {
        path: msgs::Path {
            header: header.clone(),
            poses: poses
                .iter()
                .map(|pose| msgs::PoseStamped {
                    header: header.clone(),
                    pose: *pose,
                })
                .collect(),
        },
        poses: msgs::PoseArray {
            header: header.clone(),
            poses,
        },
        markers: msgs::MarkerArray {
            markers: vec![arm, measured],
        },
        kappa: multiarray(
            &[("component", 3), ("voronoi_point", s.kappa.len())],
            comp(&s.kappa),
        ),
        nu: multiarray(&[("component", 3), ("element", s.nu.len())], comp(&s.nu)),
        coefficients: multiarray(
            &[("coefficient", p.result.coefficients.len())],
            p.result.coefficients.clone(),
        ),
    }
}

impl Sink for RosSink {
    fn publish(&mut self, frame: &Published<'_>) -> Result<(), TransportError> {
        let m = frame_messages(frame, &self.frame_id, self.diameter);
        let w = |e: String| TransportError::Ros(format!("publishing: {e}"));
        self.poses.publish(m.poses).map_err(|e| w(e.to_string()))?;
        self.path.publish(m.path).map_err(|e| w(e.to_string()))?;
        self.markers
            .publish(m.markers)
            .map_err(|e| w(e.to_string()))?;
        self.kappa.publish(m.kappa).map_err(|e| w(e.to_string()))?;
        self.nu.publish(m.nu).map_err(|e| w(e.to_string()))?;
        self.coefficients
            .publish(m.coefficients)
            .map_err(|e| w(e.to_string()))?;
        Ok(())
    }

    fn describe(&self) -> String {
        self.what.clone()
    }
}

enum MarkerPublishers {
    PoseStamped(Vec<Publisher<msgs::PoseStamped>>),
    Vicon(Vec<Publisher<msgs::ViconPosition>>),
    ViconStamped(Vec<Publisher<msgs::ViconPositionStamped>>),
}

/// Publishes marker poses as a mocap bridge would: one message per marker and frame
/// (the replay's ROS 2 side).
pub struct RosSender<'n> {
    node: &'n RosNode,
    publishers: MarkerPublishers,
    names: MarkerNames,
    subject: String,
    frame_id: String,
}

impl<'n> RosSender<'n> {
    /// Advertises every marker's topic on `node`.
    ///
    /// # Errors
    /// [`TransportError`] when a topic cannot be advertised.
    pub fn new(
        node: &'n RosNode,
        names: &MarkerNames,
        input: &RosInput,
    ) -> Result<RosSender<'n>, TransportError> {
        let qos = QosProfile::publisher_default().history(qos::History::KeepLast { depth: 64 });
        let qos = match input.qos {
            Qos::BestEffort => qos.reliability_best_effort(),
            Qos::Reliable => qos,
        };
        let ty = input.format.type_name();
        let topics: Vec<String> = names
            .names()
            .iter()
            .map(|n| input.format.topic(n))
            .collect();
        let publishers = match &input.format {
            MarkerFormat::PoseStamped { .. } => MarkerPublishers::PoseStamped(
                topics
                    .iter()
                    .map(|t| node.publisher(t, ty, qos.clone()))
                    .collect::<Result<_, _>>()?,
            ),
            MarkerFormat::Vicon { header: false, .. } => MarkerPublishers::Vicon(
                topics
                    .iter()
                    .map(|t| node.publisher(t, ty, qos.clone()))
                    .collect::<Result<_, _>>()?,
            ),
            MarkerFormat::Vicon { header: true, .. } => MarkerPublishers::ViconStamped(
                topics
                    .iter()
                    .map(|t| node.publisher(t, ty, qos.clone()))
                    .collect::<Result<_, _>>()?,
            ),
        };
        let subject = match &input.format {
            MarkerFormat::Vicon { subject, .. } => subject.clone(),
            MarkerFormat::PoseStamped { .. } => String::new(),
        };
        Ok(RosSender {
            node,
            publishers,
            names: names.clone(),
            subject,
            frame_id: input.frame_id.clone(),
        })
    }

    /// Waits until every marker topic has a subscriber (DDS discovery), at most
    /// `timeout`; whether they all have.
    #[must_use]
    pub fn wait_for_subscribers(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            let all = {
                let node = self.node.node.lock().expect("the node is not poisoned");
                match &self.publishers {
                    MarkerPublishers::PoseStamped(p) => {
                        p.iter().all(|p| p.get_subscription_count(&node) > 0)
                    }
                    MarkerPublishers::Vicon(p) => {
                        p.iter().all(|p| p.get_subscription_count(&node) > 0)
                    }
                    MarkerPublishers::ViconStamped(p) => {
                        p.iter().all(|p| p.get_subscription_count(&node) > 0)
                    }
                }
            };
            if all {
                // let the subscriber's side of the match settle too: a volatile reader drops
                // what a writer it has not matched yet sends, and on a busy machine that side
                // has been seen to lag the writer's by more than 200 ms (2 of 900 messages
                // lost)
                std::thread::sleep(Duration::from_millis(1000));
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The message of marker `m` of `out` (PoseStamped), for tests.
    #[must_use]
    pub fn pose_stamped(out: &Outgoing<'_>, m: usize, frame_id: &str) -> Option<msgs::PoseStamped> {
        let p = out.poses[m]?;
        let (sec, nanosec) = stamp_of(out.time);
        Some(msgs::PoseStamped {
            header: msgs::Header {
                stamp: msgs::Time { sec, nanosec },
                frame_id: frame_id.to_string(),
            },
            pose: ros_pose(&p),
        })
    }

    fn vicon(&self, out: &Outgoing<'_>, m: usize) -> Option<msgs::ViconPosition> {
        let p = out.poses[m]?;
        let [x, y, z, w] = quaternion_from_rotation(&p.lab_from_material);
        Some(msgs::ViconPosition {
            x_trans: (p.position[0] * 1e3) as f32,
            y_trans: (p.position[1] * 1e3) as f32,
            z_trans: (p.position[2] * 1e3) as f32,
            x_rot: x as f32,
            y_rot: y as f32,
            z_rot: z as f32,
            w: w as f32,
            segment_name: self.names.names()[m].clone(),
            subject_name: self.subject.clone(),
            frame_number: i32::try_from(out.frame).unwrap_or(i32::MAX),
            translation_type: "Global".into(),
        })
    }
}

impl MocapSender for RosSender<'_> {
    fn per_marker(&self) -> bool {
        true
    }

    fn send(&mut self, out: &Outgoing<'_>) -> Result<(), TransportError> {
        let Some(m) = out.marker else {
            return Err(TransportError::Invalid(
                "ROS 2 sends one message per marker".into(),
            ));
        };
        let w = |e: String| TransportError::Ros(format!("publishing marker {m}: {e}"));
        match &self.publishers {
            MarkerPublishers::PoseStamped(p) => {
                if let Some(msg) = RosSender::pose_stamped(out, m, &self.frame_id) {
                    p[m].publish(msg).map_err(|e| w(e.to_string()))?;
                }
            }
            MarkerPublishers::Vicon(p) => {
                if let Some(msg) = self.vicon(out, m) {
                    p[m].publish(msg).map_err(|e| w(e.to_string()))?;
                }
            }
            MarkerPublishers::ViconStamped(p) => {
                if let Some(msg) = self.vicon(out, m) {
                    let (sec, nanosec) = stamp_of(out.time);
                    let header = msgs::Header {
                        stamp: msgs::Time { sec, nanosec },
                        frame_id: self.frame_id.clone(),
                    };
                    p[m].publish(msgs::ViconPositionStamped::with_header(header, msg))
                        .map_err(|e| w(e.to_string()))?;
                }
            }
        }
        Ok(())
    }
}
