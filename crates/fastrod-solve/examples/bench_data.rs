//! Writes the inputs of `fastrod bench reconstruct` for both presets from
//! `fastrod-learn`'s synthetic families: a training dataset (for `fastrod reduce`) and a
//! held-out recording with ground truth and noisy markers, into a folder.
//!
//! ```sh
//! cargo run --release -p fastrod-solve --example bench_data -- bench-data
//! fastrod reduce bench-data/br2_dataset.npz --every 2 --out bench-data/br2_basis.npz
//! fastrod sample bench-data/br2_basis.npz --count 20000 --out bench-data/br2_training.npz
//! fastrod train bench-data/br2_training.npz --epochs 40 --out bench-data/br2.fastrod
//! fastrod bench reconstruct bench-data/br2_recording.npz --model bench-data/br2.fastrod
//! ```
//!
//! BR2: 24 training runs of the bend-and-twist family; held out, 4 runs of 50 frames
//! (ramp, then hold). Octopus: 400 random 4-mode frames; held out, a slow motion of 200
//! frames through three random shapes. Marker noise 0.5 % of `L` and 0.01 rad.

use std::path::PathBuf;

use fastrod_core::{Arm, MarkerNoise};
use fastrod_io::{MarkerRecording, StrainDataset};
use fastrod_learn::synthetic::{OCTOPUS_SCALE, br2_like, random_modes};

fn slow_motion(arm: &Arm, frames: usize, seed: u64) -> StrainDataset {
    let keys = random_modes(arm, 3, 4, OCTOPUS_SCALE, seed);
    let mut ds = StrainDataset::new(arm.clone());
    for t in 0..frames {
        let x = 2.0 * t as f64 / (frames - 1) as f64;
        let j = (x.floor() as usize).min(1);
        let a = x - j as f64;
        let (k0, k1) = (&keys.frames[j].strain, &keys.frames[j + 1].strain);
        let mut s = k0.clone();
        for (v, w) in s.kappa.iter_mut().zip(&k1.kappa) {
            *v = *v * (1.0 - a) + *w * a;
        }
        for (v, w) in s.nu.iter_mut().zip(&k1.nu) {
            *v = *v * (1.0 - a) + *w * a;
        }
        ds.push_strain(t as f64 / 100.0, 0, s);
    }
    ds
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "bench-data".into()),
    );
    std::fs::create_dir_all(&dir)?;
    let noise = MarkerNoise {
        position: 0.005,
        angle: 0.01,
    };
    let br2 = Arm::preset("br2")?;
    br2_like(&br2, 24, 46, 1).write_npz(&dir.join("br2_dataset.npz"))?;
    MarkerRecording::from_dataset(&br2_like(&br2, 4, 50, 99), &noise, 7)
        .write_npz(&dir.join("br2_recording.npz"))?;
    let octopus = Arm::preset("octopus")?;
    random_modes(&octopus, 400, 4, OCTOPUS_SCALE, 1).write_npz(&dir.join("octopus_dataset.npz"))?;
    MarkerRecording::from_dataset(&slow_motion(&octopus, 200, 98), &noise, 8)
        .write_npz(&dir.join("octopus_recording.npz"))?;
    eprintln!(
        "wrote the datasets and recordings of br2 and octopus to {}",
        dir.display()
    );
    Ok(())
}
