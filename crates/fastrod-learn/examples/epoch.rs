//! Times training epochs (80 000 samples, batch 128) of the bench's setup, for profilers:
//! `cargo run --release -p fastrod-learn --example epoch -- br2 1 3` (arm, threads, epochs, batch size).

use std::time::Instant;

use fastrod_core::Arm;
use fastrod_learn::synthetic::{OCTOPUS_SCALE, br2_like, random_modes};
use fastrod_learn::{
    BasisOptions, SampleOptions, Setup, StrainBasis, TrainOptions, Trainer, sample,
};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("br2", String::as_str);
    let threads: usize = args.get(2).map_or(1, |s| s.parse().expect("threads"));
    let epochs: usize = args.get(3).map_or(3, |s| s.parse().expect("epochs"));
    let arm = Arm::preset(name).expect("a preset");
    let ds = if name == "br2" {
        br2_like(&arm, 24, 46, 1)
    } else {
        random_modes(&arm, 400, 4, OCTOPUS_SCALE, 1)
    };
    let basis = StrainBasis::fit_dataset(&ds, &BasisOptions::for_arm(&arm)).expect("basis");
    let set = sample(
        &basis,
        &SampleOptions {
            count: 100_000,
            ..SampleOptions::default()
        },
    )
    .expect("samples");
    let batch_size: usize = args.get(4).map_or(128, |s| s.parse().expect("batch size"));
    let opts = TrainOptions {
        batch_size,
        ..TrainOptions::default()
    };
    let setup = Setup::new(&set, &opts).expect("setup");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let mut t = Trainer::with_setup(&setup, &opts, 0, threads).expect("trainer");
    let mut losses = Vec::new();
    pool.install(|| {
        for e in 1..=epochs {
            losses.clear();
            let start = Instant::now();
            let cpu0 = cpu_seconds();
            t.epoch(e, &mut losses, None).expect("epoch");
            let dt = start.elapsed().as_secs_f64();
            let cpu = cpu_seconds() - cpu0;
            let mean = losses.iter().sum::<f64>() / losses.len() as f64;
            let val = t.validation_loss();
            println!(
                "{name} threads {threads} epoch {e}: {dt:.3} s ({cpu:.2} s CPU), train {mean:.4e}, validation {val:.6e}"
            );
        }
    });
}

/// CPU time of the process so far (user + system, all threads), from `/proc/self/stat`
/// (clock ticks of 10 ms); 0 where that file does not exist.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // fields after the command name in parentheses: utime is the 12th, stime the 13th
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}
