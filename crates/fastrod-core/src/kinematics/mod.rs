//! Kinematics of the discrete rod: strains ⇄ posture, poses along the arm.

mod integrate;
mod inverse;
mod pose;

pub use integrate::{Posture, integrate, integrate_batch, integrate_into};
pub use inverse::{strain_of_posture, strain_of_posture_into};
pub use pose::{marker_features_into, marker_poses_into, pose_at, pose_at_arc_length};
