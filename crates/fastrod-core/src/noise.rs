//! Measurement noise on marker poses, as in the reference publication.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::linalg::Vec3;
use crate::objective::MarkerFrame;
use crate::so3;

/// Gaussian noise on marker poses:
/// ```text
/// x_m ← x_m + δx,   δx ~ N(0, (σ_p·L)²·I)        (per coordinate, σ_p a fraction of L)
/// R_m ← R_m·Exp(a), a  ~ N(0, σ_a²·I)             (body-frame rotation vector, rad)
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerNoise {
    /// `σ_p`, the position standard deviation as a fraction of the arm's length.
    pub position: f64,
    /// `σ_a`, the standard deviation of each rotation-vector component \[rad\].
    pub angle: f64,
}

impl MarkerNoise {
    /// No noise: exact markers.
    pub const NONE: MarkerNoise = MarkerNoise {
        position: 0.0,
        angle: 0.0,
    };
    /// The reference publication's noise: `σ_p = 0.02`, `σ_a = 0.02 rad`.
    pub const REFERENCE: MarkerNoise = MarkerNoise {
        position: 0.02,
        angle: 0.02,
    };

    /// Whether both levels are zero.
    #[must_use]
    pub fn is_none(&self) -> bool {
        self.position == 0.0 && self.angle == 0.0
    }

    /// Whether both levels are finite and non-negative.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.position.is_finite()
            && self.angle.is_finite()
            && self.position >= 0.0
            && self.angle >= 0.0
    }

    /// Adds noise to every marker of `frame` (arm length `length`).
    ///
    /// # Panics
    /// If the levels are negative or not finite (check with [`is_valid`](Self::is_valid)).
    pub fn apply<R: Rng + ?Sized>(&self, length: f64, frame: &mut MarkerFrame, rng: &mut R) {
        assert!(
            self.is_valid(),
            "noise levels must be finite and non-negative: {self:?}"
        );
        let pos = Normal::new(0.0, self.position * length).expect("valid σ");
        let ang = Normal::new(0.0, self.angle).expect("valid σ");
        for (x, r) in frame
            .position
            .iter_mut()
            .zip(frame.lab_from_material.iter_mut())
        {
            if self.position > 0.0 {
                *x += Vec3::new(pos.sample(rng), pos.sample(rng), pos.sample(rng));
            }
            if self.angle > 0.0 {
                *r = *r * so3::exp(Vec3::new(ang.sample(rng), ang.sample(rng), ang.sample(rng)));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Arm;
    use rand::SeedableRng;

    #[test]
    fn noise_has_the_documented_spread() {
        let arm = Arm::preset("octopus").unwrap();
        let exact = MarkerFrame::exact(&arm, arm.rest_strain());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let noise = MarkerNoise::REFERENCE;
        let (mut sx, mut sa, mut count) = (0.0, 0.0, 0.0);
        for _ in 0..2000 {
            let mut f = exact.clone();
            noise.apply(arm.length(), &mut f, &mut rng);
            for m in 0..f.len() {
                sx += (f.position[m] - exact.position[m]).norm_squared();
                sa += so3::log(&exact.lab_from_material[m].transpose_mul(&f.lab_from_material[m]))
                    .norm_squared();
                count += 3.0;
                assert!(f.lab_from_material[m].orthonormality_error() < 1e-14);
            }
        }
        let (std_x, std_a) = ((sx / count).sqrt(), (sa / count).sqrt());
        assert!(
            (std_x / (0.02 * 0.2) - 1.0).abs() < 0.03,
            "position σ {std_x}"
        );
        assert!((std_a / 0.02 - 1.0).abs() < 0.03, "angle σ {std_a}");
        let mut f = exact.clone();
        MarkerNoise::NONE.apply(arm.length(), &mut f, &mut rng);
        assert_eq!(f, exact);
    }
}
