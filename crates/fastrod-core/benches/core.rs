//! Criterion benchmark `core`: one frame's integrate, J, and J + gradient, and the
//! Gauss–Newton system in a 24-coefficient basis, for both presets (n = 100).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use fastrod_core::{
    Arm, LinearStrainMap, MarkerFrame, NormalEquations, Objective, Posture, Strain,
    StrainComponent, Vec3, Workspace, integrate_into, so3,
};

/// A smooth, large, 3-D strain (seeded, deterministic).
fn strain(arm: &Arm) -> Strain {
    let n = arm.elements();
    let mut s = Strain::straight(n);
    for (ci, c) in StrainComponent::ALL.into_iter().enumerate() {
        if !arm.free_strains().contains(c) {
            continue;
        }
        let amp = if c.is_curvature() { 12.0 } else { 0.02 };
        for i in 0..c.grid_len(n) {
            let x = i as f64 / n as f64;
            *s.get_mut(c, i) += amp * (1.7 * x + ci as f64).sin();
        }
    }
    s
}

fn frame(arm: &Arm, s: &Strain) -> MarkerFrame {
    let mut f = MarkerFrame::exact(arm, s);
    for (m, (x, r)) in f
        .position
        .iter_mut()
        .zip(f.lab_from_material.iter_mut())
        .enumerate()
    {
        *x += Vec3::new(0.002, -0.001, 0.0015) * (m as f64 + 1.0).sin();
        *r = *r * so3::exp(Vec3::new(0.01, -0.02, 0.015));
    }
    f
}

fn basis(arm: &Arm, per: usize) -> LinearStrainMap {
    let n = arm.elements();
    let cols: Vec<_> = arm
        .free_strains()
        .components()
        .flat_map(|c| {
            (0..per).map(move |j| {
                let len = c.grid_len(n);
                (
                    c,
                    (0..len)
                        .map(|i| ((j + 1) as f64 * i as f64 / len as f64).cos())
                        .collect(),
                )
            })
        })
        .collect();
    LinearStrainMap::from_component_profiles(arm.rest_strain().clone(), &cols).unwrap()
}

fn bench(c: &mut Criterion) {
    for (name, per) in [("br2", 3), ("octopus", 4)] {
        let arm = Arm::preset(name).unwrap();
        let s = strain(&arm);
        let f = frame(&arm, &s);
        let obj = Objective::new(&arm);
        let mut ws = Workspace::new(&arm);
        let mut posture = Posture::new(arm.elements());
        let mut grad = Strain::zeros(arm.elements());
        let tag = format!("{name}_100");
        c.bench_function(&format!("{}/{tag}", "integrate"), |b| {
            b.iter(|| integrate_into(&arm, black_box(&s), &mut posture))
        });
        c.bench_function(&format!("{}/{tag}", "objective"), |b| {
            b.iter(|| obj.value(&arm, black_box(&s), &f, &mut ws).value)
        });
        c.bench_function(&format!("{}/{tag}", "objective_gradient"), |b| {
            b.iter(|| {
                obj.value_and_gradient(&arm, black_box(&s), &f, &mut ws, &mut grad)
                    .value
            })
        });
        let map = basis(&arm, per);
        let p = map.parameters();
        let quad = map.energy_quadratic(&arm);
        let coeffs = vec![0.3; p];
        let mut g = vec![0.0; p];
        let mut ne = NormalEquations::new(arm.marker_count(), p);
        c.bench_function(&format!("gradient_coefficients_p{p}/{tag}"), |b| {
            b.iter(|| {
                obj.value_and_gradient_coefficients(
                    &arm,
                    &map,
                    black_box(&coeffs),
                    &f,
                    &mut ws,
                    &mut g,
                )
                .value
            })
        });
        c.bench_function(&format!("normal_equations_p{p}/{tag}"), |b| {
            b.iter(|| {
                obj.normal_equations(&arm, &map, &quad, black_box(&coeffs), &f, &mut ws, &mut ne)
                    .value
            })
        });
    }
    // the p × p SPD inverse the temporal filter takes twice per frame (BR2's default model:
    // p = 13; the octopus: 24), from its Cholesky factor
    for p in [13usize, 24] {
        let mut a = vec![0.0; p * p];
        for i in 0..p {
            for j in 0..p {
                a[i * p + j] =
                    1.0 / (1.0 + (i as f64 - j as f64).abs()) + if i == j { 1.0 } else { 0.0 };
            }
        }
        let mut l = a.clone();
        fastrod_core::dense::factor_in_place(&mut l, p).unwrap();
        let (mut column, mut inverse) = (vec![0.0; p], vec![0.0; p * p]);
        c.bench_function(&format!("spd_inverse_p{p}"), |b| {
            b.iter(|| {
                fastrod_core::dense::inverse_into(black_box(&l), p, &mut column, &mut inverse);
                inverse[0]
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
