//! Synthetic strain datasets with known structure, for tests, benchmarks and development
//! (until simulated datasets are at hand).

use fastrod_core::{Arm, Strain, StrainComponent};
use fastrod_io::StrainDataset;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Uniform};

/// BR2-like bend-and-twist trajectories: `runs` runs of `frames_per_run` frames, each
/// ramping (over the first half of the run, then holding) to a bend `b ∈ [0, 18] 1/m` and a
/// twist `w ∈ [−14, 0] 1/m`, with a gravity-like sag that depends on the run's bending
/// plane. With `x = s/L`:
/// ```text
/// κ1(s) = g·sin θ·(1 − x)²
/// κ2(s) = r(t)·b·(1 − 0.3x) + g·cos θ·(1 − x)²
/// κ3(s) = r(t)·w·(1 − 0.2x²)
/// ```
/// (`g = 1.5 1/m`, `θ` uniform per run). Every component is a combination of at most three
/// fixed profiles, so a 3-function PCA basis reproduces the dataset exactly.
#[must_use]
pub fn br2_like(arm: &Arm, runs: usize, frames_per_run: usize, seed: u64) -> StrainDataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bend = Uniform::new(0.0, 18.0).expect("range");
    let twist = Uniform::new(-14.0, 0.0).expect("range");
    let angle = Uniform::new(0.0, std::f64::consts::TAU).expect("range");
    let g = 1.5;
    let mut ds = StrainDataset::new(arm.clone());
    let length = arm.length();
    let s_node = arm.node_arc_lengths();
    for run in 0..runs {
        let (b, w, th) = (
            bend.sample(&mut rng),
            twist.sample(&mut rng),
            angle.sample(&mut rng),
        );
        for f in 0..frames_per_run {
            let t = f as f64 / (frames_per_run.max(2) - 1) as f64;
            let r = (2.0 * t).min(1.0);
            let mut s = arm.rest_strain().clone();
            for (i, k) in s.kappa.iter_mut().enumerate() {
                let x = s_node[i + 1] / length;
                let sag = g * (1.0 - x) * (1.0 - x);
                k.0[0] = sag * th.sin();
                k.0[1] = r * b * (1.0 - 0.3 * x) + sag * th.cos();
                k.0[2] = r * w * (1.0 - 0.2 * x * x);
            }
            ds.push_strain(t, run as i64, s);
        }
    }
    ds
}

/// The `j`-th smooth profile `cos(jπx)` on `x ∈ [0, 1]`.
#[must_use]
pub fn mode(j: usize, x: f64) -> f64 {
    (j as f64 * std::f64::consts::PI * x).cos()
}

/// Independent random frames whose every free component is its rest value plus
/// `modes` smooth profiles with Gaussian amplitudes:
/// ```text
/// ε_c(s) = ε°_c(s) + Σ_{j<modes} a_cj·cos(jπ s/L),   a_cj ~ N(0, (scale_c/(j+1))²)
/// ```
/// `scale` is per component `κ1, κ2, κ3, ν1, ν2, ν3` (1/m for κ, 1 for ν). A `modes`-function
/// PCA basis reproduces the dataset exactly.
#[must_use]
pub fn random_modes(
    arm: &Arm,
    frames: usize,
    modes: usize,
    scale: [f64; 6],
    seed: u64,
) -> StrainDataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).expect("σ = 1");
    let n = arm.elements();
    let length = arm.length();
    let mut ds = StrainDataset::new(arm.clone());
    let free: Vec<StrainComponent> = arm.free_strains().components().collect();
    for t in 0..frames {
        let mut s: Strain = arm.rest_strain().clone();
        for c in &free {
            let amps: Vec<f64> = (0..modes)
                .map(|j| unit.sample(&mut rng) * scale[c.index()] / (j + 1) as f64)
                .collect();
            for i in 0..c.grid_len(n) {
                let sv = if c.is_curvature() {
                    arm.node_arc_lengths()[i + 1]
                } else {
                    arm.element_centres()[i]
                };
                let x = sv / length;
                let v: f64 = amps.iter().enumerate().map(|(j, a)| a * mode(j, x)).sum();
                *s.get_mut(*c, i) += v;
            }
        }
        ds.push_strain(t as f64, 0, s);
    }
    ds
}

/// The octopus-like scales of [`random_modes`]: bend 4 1/m, twist 2 1/m, shear 0.015,
/// stretch 0.025 (the leading mode; mode `j` has `1/(j+1)` of it).
pub const OCTOPUS_SCALE: [f64; 6] = [4.0, 4.0, 2.0, 0.015, 0.015, 0.025];
