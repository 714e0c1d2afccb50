//! `cargo bench -p fastrod-learn --bench learn`: one training epoch (80 000 samples,
//! batch 128) for BR2 and octopus on one and two threads, and the per-frame latency of the
//! network + posture (batch 1, all 101 nodes), with the network and the strains-and-posture
//! part also alone.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use fastrod_core::objective::batched::LinearPosture;
use fastrod_core::{Arm, MarkerFrame, Posture, Strain};
use fastrod_learn::synthetic::{OCTOPUS_SCALE, br2_like, random_modes};
use fastrod_learn::{
    BasisOptions, Model, SampleOptions, Setup, StrainBasis, TrainOptions, Trainer, sample,
};

fn basis(name: &str) -> StrainBasis {
    let arm = Arm::preset(name).unwrap();
    let ds = if name == "br2" {
        br2_like(&arm, 24, 46, 1)
    } else {
        random_modes(&arm, 400, 4, OCTOPUS_SCALE, 1)
    };
    StrainBasis::fit_dataset(&ds, &BasisOptions::for_arm(&arm)).unwrap()
}

fn bench(c: &mut Criterion) {
    for name in ["br2", "octopus"] {
        let basis = basis(name);
        // 100 000 samples, 80 000 of them in the training split
        let set = sample(
            &basis,
            &SampleOptions {
                count: 100_000,
                ..SampleOptions::default()
            },
        )
        .unwrap();
        let opts = TrainOptions::default();
        let setup = Setup::new(&set, &opts).unwrap();
        assert_eq!(setup.train_samples(), 80_000);
        let mut g = c.benchmark_group(format!("epoch_80000_batch128/{name}"));
        g.sample_size(10);
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut t = Trainer::with_setup(&setup, &opts, 0, threads).unwrap();
            let mut losses = Vec::new();
            g.bench_function(format!("threads_{threads}"), |b| {
                b.iter(|| {
                    pool.install(|| {
                        losses.clear();
                        t.epoch(1, &mut losses, None).unwrap();
                        black_box(losses.len())
                    })
                })
            });
        }
        g.finish();

        let model = Model::new(basis.clone(), None, 0).unwrap();
        let frame: MarkerFrame = set.frames[7].clone();
        let mut scratch = model.scratch();
        let mut alpha = vec![0.0; model.parameters()];
        c.bench_function(&format!("network/{name}"), |b| {
            b.iter(|| {
                model.coefficients_into(black_box(&frame), &mut scratch, &mut alpha);
                black_box(alpha[0])
            })
        });
        // the strains-and-posture part alone (the basis map fused with the integration)
        let fused = LinearPosture::new(basis.arm(), basis.map());
        let mut fused_scratch = fused.scratch();
        let (mut strain, mut posture) = (
            Strain::zeros(basis.arm().elements()),
            Posture::new(basis.arm().elements()),
        );
        let coefficients = set.coefficients_of(7).to_vec();
        c.bench_function(&format!("posture/{name}"), |b| {
            b.iter(|| {
                fused.integrate_into(
                    black_box(&coefficients),
                    &mut strain,
                    &mut posture,
                    &mut fused_scratch,
                );
                black_box(posture.position[100])
            })
        });
        c.bench_function(&format!("reconstruct_frame/{name}"), |b| {
            b.iter(|| {
                model.reconstruct_into(black_box(&frame), &mut scratch);
                black_box(scratch.posture.position[100])
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
