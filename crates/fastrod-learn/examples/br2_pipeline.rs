//! The learning pipeline with its defaults on synthetic BR2 bend-and-twist data, timed:
//! `cargo run --release -p fastrod-learn --example br2_pipeline [samples] [epochs] [seeds]`.

use std::time::Instant;

use fastrod_core::Arm;
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{
    BasisOptions, ProgressEvent, SampleOptions, StrainBasis, TrainOptions, sample,
    train_with_progress,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arg = |i: usize, d: usize| {
        std::env::args()
            .nth(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (count, epochs, seeds) = (arg(1, 100_000), arg(2, 100), arg(3, 1));
    let arm = Arm::preset("br2")?;
    let dataset = br2_like(&arm, 24, 91, 1);
    let t = Instant::now();
    let basis = StrainBasis::fit_dataset(
        &dataset,
        &BasisOptions {
            frame_stride: 2,
            ..BasisOptions::for_arm(&arm)
        },
    )?;
    println!("reduce: {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let set = sample(
        &basis,
        &SampleOptions {
            count,
            ..SampleOptions::default()
        },
    )?;
    println!("sample {count}: {:.2} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    // progress as events: here one line per network and epoch
    let progress = |e: ProgressEvent| {
        if let ProgressEvent::Epoch {
            seed,
            epoch,
            validation_loss,
            noise_floor,
            ..
        } = e
        {
            eprintln!(
                "seed {seed} epoch {epoch}: validation/floor {:.4}",
                validation_loss / noise_floor
            );
        }
    };
    let out = train_with_progress(
        &set,
        &TrainOptions {
            epochs,
            seeds,
            ..TrainOptions::default()
        },
        Some(&progress),
    )?;
    let h = out.history();
    println!(
        "train {epochs} epochs × {seeds} seed(s) on {} threads: {:.1} s; validation J/(ηN_m) {:.4e}, noise floor {:.4e}, ratio {:.4} (epoch {})",
        rayon::current_num_threads(),
        t.elapsed().as_secs_f64(),
        h.best_validation_loss(),
        out.noise_floor,
        h.best_validation_loss() / out.noise_floor,
        h.best_epoch
    );
    Ok(())
}
