//! The world → base transform from frames of the arm at rest: the live node's start-up
//! calibration.

use fastrod_core::{Arm, MarkerFrame, Mat3, Pose, Vec3, so3};

/// Accumulates frames of the arm at rest (every marker seen) and fits the pose of the
/// arm's base frame in the mocap world, `T = (R, p)`, from the rest marker poses
/// `(R°_m, p°_m)` in the base frame:
/// ```text
/// R = polar( Σ_f Σ_m R_{f,m} · R°_mᵀ )            (the chordal mean of the rotations)
/// p = (1/N_m) Σ_m ( p̄_m − R · p°_m ),  p̄_m = mean over frames of p_{f,m}
/// ```
/// The rotations carry the information the positions cannot: a straight arm's markers lie
/// on one line, so positions alone leave the roll about it free. (Hartley et al., "Rotation
/// averaging", IJCV 103, 2013, §5.3 for the chordal mean.)
pub struct RestCalibration {
    rest: Vec<Pose>,
    rotation_sum: Mat3,
    position_sum: Vec<Vec3>,
    frames: usize,
    samples: Vec<Vec<Vec3>>,
}

/// The fitted transform and how well the rest posture fits it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// The base frame's pose in the world (`world_from_base`).
    pub world_from_base: Pose,
    /// RMS distance of the measured marker positions to the rest posture placed by the
    /// fit \[m\]: large when the arm was not at rest.
    pub position_rms: f64,
    /// Frames used.
    pub frames: usize,
}

impl RestCalibration {
    /// A calibration against `arm`'s rest posture (its rest strain, integrated).
    #[must_use]
    pub fn new(arm: &Arm) -> RestCalibration {
        let rest = MarkerFrame::exact(arm, arm.rest_strain());
        let m = rest.len();
        RestCalibration {
            rest: (0..m)
                .map(|i| Pose {
                    lab_from_material: rest.lab_from_material[i],
                    position: rest.position[i],
                })
                .collect(),
            rotation_sum: Mat3::ZERO,
            position_sum: vec![Vec3::ZERO; m],
            frames: 0,
            samples: vec![Vec::new(); m],
        }
    }

    /// Frames taken so far.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Takes a frame of world poses; frames with an occluded marker are skipped
    /// (returns whether it was taken).
    pub fn add(&mut self, world: &[Option<Pose>]) -> bool {
        if world.len() != self.rest.len() || world.iter().any(Option::is_none) {
            return false;
        }
        for (m, p) in world.iter().flatten().enumerate() {
            self.rotation_sum += p.lab_from_material * self.rest[m].lab_from_material.transpose();
            self.position_sum[m] += p.position;
            self.samples[m].push(p.position);
        }
        self.frames += 1;
        true
    }

    /// The fit (see the type's documentation); `None` before the first frame.
    #[must_use]
    pub fn fit(&self) -> Option<Calibration> {
        if self.frames == 0 {
            return None;
        }
        let r = polar(&self.rotation_sum)?;
        let k = self.frames as f64;
        let m = self.rest.len() as f64;
        let mut p = Vec3::ZERO;
        for (sum, rest) in self.position_sum.iter().zip(&self.rest) {
            p += *sum * (1.0 / k) - r * rest.position;
        }
        p = p * (1.0 / m);
        let world_from_base = Pose {
            lab_from_material: r,
            position: p,
        };
        let mut sq = 0.0;
        let mut count = 0.0;
        for (samples, rest) in self.samples.iter().zip(&self.rest) {
            let placed = world_from_base.transform_point(rest.position);
            for x in samples {
                sq += (*x - placed).norm_squared();
                count += 1.0;
            }
        }
        Some(Calibration {
            world_from_base,
            position_rms: (sq / count).sqrt(),
            frames: self.frames,
        })
    }
}

/// The rotation nearest to `m` (its orthogonal polar factor) by the Newton iteration
/// `X ← (X + X⁻ᵀ)/2` (Higham, "Computing the polar decomposition", SIAM J. Sci. Stat.
/// Comput. 7(4), 1986); `None` when `det m ≤ 0`.
#[must_use]
pub fn polar(m: &Mat3) -> Option<Mat3> {
    if !(m.determinant() > 0.0) {
        return None;
    }
    let mut x = *m;
    for _ in 0..60 {
        let det = x.determinant();
        let inv_t = Mat3::from_rows(
            x.row(1).cross(x.row(2)),
            x.row(2).cross(x.row(0)),
            x.row(0).cross(x.row(1)),
        ) * (1.0 / det);
        let next = (x + inv_t) * 0.5;
        let change = (next - x).max_abs();
        x = next;
        if change < 1e-15 {
            break;
        }
    }
    Some(so3::orthonormalize(&x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_transform_from_noisy_rest_frames() {
        let arm = Arm::preset("br2").unwrap();
        let truth = Pose {
            lab_from_material: so3::exp(Vec3::new(0.3, -1.2, 2.0)),
            position: Vec3::new(1.0, -0.5, 1.4),
        };
        let rest = MarkerFrame::exact(&arm, arm.rest_strain());
        let mut c = RestCalibration::new(&arm);
        // exact frames: the fit is exact
        let frame: Vec<Option<Pose>> = (0..rest.len())
            .map(|i| {
                Some(truth.compose(&Pose {
                    lab_from_material: rest.lab_from_material[i],
                    position: rest.position[i],
                }))
            })
            .collect();
        assert!(c.add(&frame));
        let mut occluded = frame.clone();
        occluded[1] = None;
        assert!(!c.add(&occluded));
        let fit = c.fit().unwrap();
        assert!(
            (fit.world_from_base.lab_from_material - truth.lab_from_material).max_abs() < 1e-12
        );
        assert!((fit.world_from_base.position - truth.position).norm() < 1e-12);
        assert!(fit.position_rms < 1e-12);
        // noisy frames average out
        let mut c = RestCalibration::new(&arm);
        for f in 0..200 {
            let noisy: Vec<Option<Pose>> = frame
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let p = p.unwrap();
                    let s = (f * 7 + i * 3) as f64;
                    Some(Pose {
                        lab_from_material: p.lab_from_material
                            * so3::exp(Vec3::new(s.sin(), s.cos(), (2.0 * s).sin()) * 0.01),
                        position: p.position
                            + Vec3::new((3.0 * s).cos(), (5.0 * s).sin(), s.cos()) * 0.001,
                    })
                })
                .collect();
            c.add(&noisy);
        }
        let fit = c.fit().unwrap();
        assert!(
            so3::distance(
                &fit.world_from_base.lab_from_material,
                &truth.lab_from_material
            ) < 2e-3
        );
        assert!((fit.world_from_base.position - truth.position).norm() < 5e-4);
        assert!(
            fit.position_rms > 5e-4 && fit.position_rms < 3e-3,
            "{}",
            fit.position_rms
        );
    }
}
