//! The batched objective against the scalar one, lane by lane: `J`, its parts and
//! `∂J/∂α` for both presets, markers inside elements, all strains free, a dense map, a
//! masked marker (holding NaN) and rotation steps beyond the series range; `f64` lanes to
//! round-off, `f32` lanes to single precision.

use fastrod_core::objective::batched::{
    BatchedObjective, BatchedTerms, F32x8, F64x4, LaneScalar, Lanes, LinearPosture,
};
use fastrod_core::{
    Arm, LinearStrainMap, MarkerFrame, Objective, Strain, StrainComponent, Vec3, Workspace,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

use common::{arms, random_frame, random_strain};

/// Columns per free component in the tests' maps: 3 when three strains are free (BR2),
/// else 4.
fn modes_per_component(arm: &Arm) -> usize {
    if arm.free_strains().count() == 3 {
        3
    } else {
        4
    }
}

/// A PCA-like map (every column changes one free component) or a dense one (every column
/// changes every free component).
fn random_map(
    arm: &Arm,
    per_component: usize,
    dense: bool,
    rng: &mut ChaCha8Rng,
) -> LinearStrainMap {
    let n = arm.elements();
    let offset = random_strain(arm, rng, 0.3);
    let free: Vec<StrainComponent> = arm.free_strains().components().collect();
    let profile = |c: StrainComponent, j: usize, rng: &mut ChaCha8Rng| -> Vec<f64> {
        let len = c.grid_len(n);
        let amp = if c.is_curvature() { 5.0 } else { 0.02 };
        let phase = rng.random_range(0.0..0.1);
        (0..len)
            .map(|i| {
                let x = 2.0 * i as f64 / (len - 1) as f64 - 1.0;
                amp * (x * (j as f64 + 1.0) * 1.3 + phase).cos()
            })
            .collect()
    };
    if !dense {
        let mut cols = Vec::new();
        for &c in &free {
            for j in 0..per_component {
                cols.push((c, profile(c, j, rng)));
            }
        }
        return LinearStrainMap::from_component_profiles(offset, &cols).unwrap();
    }
    let cols: Vec<Strain> = (0..per_component * free.len())
        .map(|j| {
            let mut s = Strain::zeros(n);
            for &c in &free {
                for (i, v) in profile(c, j % 5, rng).into_iter().enumerate() {
                    *s.get_mut(c, i) = v * 0.5;
                }
            }
            s
        })
        .collect();
    LinearStrainMap::new(offset, &cols).unwrap()
}

struct Case {
    coefficients: Vec<f64>,
    frame: MarkerFrame,
}

fn cases(arm: &Arm, map: &LinearStrainMap, lanes: usize, rng: &mut ChaCha8Rng) -> Vec<Case> {
    (0..lanes)
        .map(|l| {
            let c: Vec<f64> = (0..map.parameters())
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let mut frame = random_frame(arm, &map.apply(&c), rng);
            // lane 1: a masked marker holding garbage; lane 2: another masked marker
            if l == 1 {
                frame.valid[1] = false;
                frame.position[1] = Vec3::new(f64::NAN, 1e9, 0.0);
                frame.lab_from_material[1].0[0][0] = f64::INFINITY;
            }
            if l == 2 {
                let last = frame.len() - 1;
                frame.valid[last] = false;
            }
            Case {
                coefficients: c,
                frame,
            }
        })
        .collect()
}

/// Largest relative differences (value, energy, mismatch; gradient relative to its largest
/// entry) between the batched lanes and the scalar path.
fn compare<V: Lanes>(
    arm: &Arm,
    map: &LinearStrainMap,
    cases: &[Case],
    portable: bool,
) -> (f64, f64) {
    let obj = Objective::new(arm);
    let batched = BatchedObjective::<V>::new(&obj, arm, map);
    let mut scratch = batched.scratch();
    for (l, c) in cases.iter().enumerate() {
        scratch.set_coefficients(l, &c.coefficients);
        scratch.set_frame(l, &c.frame);
    }
    let terms: BatchedTerms<V> = if portable {
        batched.value_and_gradient_portable(&mut scratch)
    } else {
        batched.value_and_gradient(&mut scratch)
    };
    let gradient = scratch.gradient.clone();
    let value_only = batched.value(&mut scratch);
    let mut ws = Workspace::new(arm);
    let p = map.parameters();
    let mut g = vec![0.0; p];
    let (mut worst_value, mut worst_gradient) = (0.0_f64, 0.0_f64);
    for (l, c) in cases.iter().enumerate() {
        let want = obj.value_and_gradient_coefficients(
            arm,
            map,
            &c.coefficients,
            &c.frame,
            &mut ws,
            &mut g,
        );
        assert!(want.value > 1.0, "a trivial problem");
        let lane = |v: V| v.lane(l).to_f64();
        if !portable {
            // the value-only sweep is the same forward pass
            assert_eq!(lane(value_only.value), lane(terms.value));
        }
        for (got, want) in [
            (lane(terms.value), want.value),
            (lane(terms.energy), want.energy),
            (lane(terms.mismatch), want.mismatch),
        ] {
            worst_value = worst_value.max((got - want).abs() / want.abs());
        }
        let gmax = g.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for (j, want) in g.iter().enumerate() {
            let got = gradient[j].lane(l).to_f64();
            worst_gradient = worst_gradient.max((got - want).abs() / gmax);
        }
    }
    (worst_value, worst_gradient)
}

#[test]
fn batched_lanes_agree_with_the_scalar_objective() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for (name, arm) in arms() {
        for dense in [false, true] {
            let map = random_map(&arm, modes_per_component(&arm), dense, &mut rng);
            let c64 = cases(&arm, &map, 4, &mut rng);
            let c32 = cases(&arm, &map, 8, &mut rng);
            for portable in [false, true] {
                let (v64, g64) = compare::<F64x4>(&arm, &map, &c64, portable);
                let (v32, g32) = compare::<F32x8>(&arm, &map, &c32, portable);
                eprintln!(
                    "{name} (dense {dense}, portable {portable}): f64 J {v64:.1e}, ∂J/∂α {g64:.1e}; f32 J {v32:.1e}, ∂J/∂α {g32:.1e}"
                );
                assert!(
                    v64 < 1e-12 && g64 < 1e-12,
                    "{name}: f64 lanes {v64:e} {g64:e}"
                );
                assert!(
                    v32 < 1e-5 && g32 < 1e-4,
                    "{name}: f32 lanes {v32:e} {g32:e}"
                );
            }
        }
    }
}

/// A lane whose rotation steps exceed θ = 1/2 takes the libm coefficients, lane by lane;
/// the other lanes are unaffected.
#[test]
fn large_rotation_steps_take_the_libm_path() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let arm = Arm::preset("br2").unwrap();
    let map = random_map(&arm, 3, false, &mut rng);
    let mut c = cases(&arm, &map, 4, &mut rng);
    // θ = D0·|κ| ≈ 0.0029·|κ|: coefficients of ±60 make |κ| ≈ 300 1/m in places
    for a in c[3].coefficients.iter_mut() {
        *a *= 60.0;
    }
    let strain = map.apply(&c[3].coefficients);
    let d0 = arm.rest_voronoi_lengths()[0];
    let max_theta = strain
        .kappa
        .iter()
        .map(|k| k.norm() * d0)
        .fold(0.0, f64::max);
    assert!(max_theta > 0.5, "θ reaches only {max_theta}");
    for portable in [false, true] {
        let (v, g) = compare::<F64x4>(&arm, &map, &c, portable);
        eprintln!("libm path (portable {portable}): J {v:.1e}, ∂J/∂α {g:.1e}");
        assert!(v < 1e-12 && g < 1e-12, "{v:e} {g:e}");
    }
}

/// The fused strains-and-posture pass against `apply_into` + `integrate_into`.
#[test]
fn linear_posture_matches_apply_and_integrate() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for (name, arm) in arms() {
        for dense in [false, true] {
            let map = random_map(&arm, modes_per_component(&arm), dense, &mut rng);
            let fused = LinearPosture::new(&arm, &map);
            let mut scratch = fused.scratch();
            let n = arm.elements();
            let (mut strain, mut posture) = (Strain::zeros(n), fastrod_core::Posture::new(n));
            for scale in [1.0, 40.0] {
                let c: Vec<f64> = (0..map.parameters())
                    .map(|_| rng.random_range(-scale..scale))
                    .collect();
                fused.integrate_into(&c, &mut strain, &mut posture, &mut scratch);
                let want_strain = map.apply(&c);
                let want = fastrod_core::integrate(&arm, &want_strain);
                let ds = strain.max_abs_diff(&want_strain);
                let dx = posture.max_position_diff(&want) / arm.length();
                let dr = posture.max_director_diff(&want);
                eprintln!(
                    "{name} (dense {dense}, scale {scale}): strain {ds:.1e}, x/L {dx:.1e}, R {dr:.1e}"
                );
                assert!(
                    ds < 1e-12 && dx < 1e-13 && dr < 1e-13,
                    "{name}: {ds:e} {dx:e} {dr:e}"
                );
            }
        }
    }
}
