//! One step and 1 000 steps from the states of `d1_free_3d.npz` (free 3-D rod) and
//! `d2_tapered_legacy_damping.npz` (tapered rod, clamped, legacy ν damping): every
//! intermediate quantity of the first force evaluation (`t0_*`) to 1e-12 relative, the
//! states after 1, 10, 100 and 1000 steps to round-off growth, in both arithmetic modes
//! ([`Fidelity::Exact`]: bit for bit; [`Fidelity::Fast`]: round-off).

mod common;

use common::*;
use fastrod_core::Vec3;
use fastrod_sim::internal_forces::compute_internal_forces_and_torques;
use fastrod_sim::{Damping, Fidelity, Model, OneEndFixed, PerElement, Rod, Stepper};

const T0_TOL: f64 = 1e-12;

fn check_constants(case: &mut Case, rod: &Rod) {
    let pairs: [(&str, f64); 4] = [
        (
            "rest_lengths",
            rel_err(rod.rest_lengths(), &case.list("param_rest_lengths", &[])),
        ),
        (
            "rest_voronoi_lengths",
            rel_err(
                rod.rest_voronoi_lengths(),
                &case.list("param_rest_voronoi_lengths", &[]),
            ),
        ),
        ("mass", rel_err(rod.mass(), &case.list("param_mass", &[]))),
        (
            "volume",
            rel_err(rod.volume(), &case.list("param_volume", &[])),
        ),
    ];
    for (what, e) in pairs {
        assert!(e < 1e-14, "{}: {what} off by {e:e}", case.name);
    }
    let pairs = [
        (
            "shear_matrix",
            rel_err_vec(rod.shear_matrix(), &case.diagonals("param_shear_matrix")),
        ),
        (
            "bend_matrix",
            rel_err_vec(rod.bend_matrix(), &case.diagonals("param_bend_matrix")),
        ),
        (
            "J",
            rel_err_vec(
                rod.mass_second_moment(),
                &case.diagonals("param_mass_second_moment_of_inertia"),
            ),
        ),
        (
            "J⁻¹",
            rel_err_vec(
                rod.inv_mass_second_moment(),
                &case.diagonals("param_inv_mass_second_moment_of_inertia"),
            ),
        ),
    ];
    for (what, e) in pairs {
        assert!(e < 1e-14, "{}: {what} off by {e:e}", case.name);
    }
}

/// `max |a − b| / max(max |b|, floor)`: relative to the field, or to its natural size where
/// the field itself is at round-off level (σ of an unstretched rod against ν ≈ 1, stresses
/// against S, rates against the rates the run reaches).
fn err_vec(a: &[Vec3], b: &[Vec3], floor: f64) -> f64 {
    let s = b.iter().map(|v| v.max_abs()).fold(floor, f64::max);
    let d = abs_err_vec(a, b);
    if s > 0.0 { d / s } else { d }
}

fn err_list(a: &[f64], b: &[f64], floor: f64) -> f64 {
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let s = b.iter().map(|y| y.abs()).fold(floor, f64::max);
    if s > 0.0 { d / s } else { d }
}

fn report(label: &str, what: &str, e: f64, tol: f64) {
    println!("{label}{what}: {e:.2e}");
    if std::env::var_os("KERNELS_REPORT").is_none() {
        assert!(e <= tol, "{label}{what}: relative error {e:e} > {tol:e}");
    }
}

/// Compares the rod's fields with `{prefix}*`.
fn compare_fields(case: &mut Case, rod: &Rod, prefix: &str, tol: f64) {
    let f = &rod.fields;
    let s_max = rod
        .shear_matrix()
        .iter()
        .map(|s| s.max_abs())
        .fold(0.0, f64::max);
    // ė cancels terms of size |x||v|/(l l0): the scale of its round-off
    let x = case.vecs(&format!("{prefix}position"), &[]);
    let v = case.vecs(&format!("{prefix}velocity"), &[]);
    let l0 = rod.rest_lengths();
    let edot_scale = (0..rod.elements())
        .map(|k| x[k].norm() * v[k].norm() / (l0[k] * l0[k]))
        .fold(0.0, f64::max);
    let vec_fields: [(&str, &[Vec3], f64); 7] = [
        ("tangents", &f.tangents, 0.0),
        ("sigma", &f.sigma, 1.0),
        ("kappa", &f.kappa, 0.0),
        ("internal_stress", &f.internal_stress, s_max),
        ("internal_couple", &f.internal_couple, 0.0),
        ("internal_forces", &f.internal_forces, s_max),
        ("internal_torques", &f.internal_torques, 0.0),
    ];
    for (what, ours, floor) in vec_fields {
        let theirs = case.vecs(&format!("{prefix}{what}"), &[]);
        report(prefix, what, err_vec(ours, &theirs, floor), tol);
    }
    let list_fields: [(&str, &[f64], f64); 5] = [
        ("lengths", &f.lengths, 0.0),
        ("radius", &f.radius, 0.0),
        ("dilatation", &f.dilatation, 0.0),
        ("voronoi_dilatation", &f.voronoi_dilatation, 0.0),
        ("dilatation_rate", &f.dilatation_rate, edot_scale),
    ];
    for (what, ours, floor) in list_fields {
        let theirs = case.list(&format!("{prefix}{what}"), &[]);
        report(prefix, what, err_list(ours, &theirs, floor), tol);
    }
}

/// Compares the state after `step` steps (and that step's force evaluation).
fn compare_state(case: &mut Case, rod: &Rod, stepper: &Stepper, step: usize, tol: f64) {
    let p = format!("step{step}_");
    let scale = |case: &mut Case, what: &str| {
        case.vecs(&format!("step1000_{what}"), &[])
            .iter()
            .map(|v| v.max_abs())
            .fold(0.0, f64::max)
    };
    let x = case.vecs(&format!("{p}position"), &[]);
    report(&p, "position", err_vec(&rod.position, &x, 0.0), tol);
    let q = case.directors(&format!("{p}director"), &[]);
    report(&p, "director", rel_err_mat(&rod.material_from_lab, &q), tol);
    let rates: [(&str, &[Vec3]); 4] = [
        ("velocity", &rod.velocity),
        ("omega", &rod.omega),
        ("acceleration", stepper.acceleration()),
        ("alpha", stepper.alpha()),
    ];
    for (what, ours) in rates {
        let floor = scale(case, what);
        let theirs = case.vecs(&format!("{p}{what}"), &[]);
        report(&p, what, err_vec(ours, &theirs, floor), tol);
    }
    compare_fields(case, rod, &p, tol);
}

/// Steps to 1, 10, 100, 1000 and compares with the given tolerances.
fn run_steps(case: &mut Case, rod: &mut Rod, model: &Model, trig: Fidelity, tols: [f64; 4]) {
    let mut stepper = Stepper::new(rod, model, case.scalar("dt")).with_fidelity(trig);
    let mut t = 0.0;
    let mut done = 0;
    for (target, tol) in [1, 10, 100, 1000].into_iter().zip(tols) {
        while done < target {
            t = stepper.step(rod, model, &[], t);
            done += 1;
        }
        assert_eq!(
            t,
            case.scalar(&format!("step{target}_time")),
            "accumulated time"
        );
        compare_state(case, rod, &stepper, target, tol);
    }
}

fn d1_setup(trig: Fidelity) -> (Case, Rod, Model) {
    let mut case = Case::open("d1_free_3d.npz");
    let mut rod = Rod::new(&ref_arm());
    check_constants(&mut case, &rod);
    case.load_state(&mut rod, "t0_", &[]);
    compute_internal_forces_and_torques(&mut rod, trig);
    (case, rod, Model::default()) // free-free, no loads, no damping
}

fn d2_setup(trig: Fidelity) -> (Case, Rod, Model) {
    let mut case = Case::open("d2_tapered_legacy_damping.npz");
    let arm = tapered_arm(case.list("node_radius", &[]));
    let mut rod = Rod::new(&arm);
    check_constants(&mut case, &rod);
    case.load_state(&mut rod, "t0_", &[]);
    compute_internal_forces_and_torques(&mut rod, trig);
    let model = Model {
        boundary: Some(OneEndFixed::at_base_of(&rod)),
        dampers: vec![Damping::LegacyNu {
            nu: PerElement::Each(case.list("nu", &[])),
            nu_for_torques: PerElement::Each(case.list("nu_for_torques", &[])),
            reference_radius: None,
        }],
        ..Model::default()
    };
    (case, rod, model)
}

/// With libm's fidelity the scheme is PyElastica's operation for operation: on the
/// machine that made the data the difference is exactly 0 after 1000 steps; 1e-14 leaves
/// room for another libm.
#[test]
fn d1_libm_reproduces_pyelastica_bit_for_bit() {
    let (mut case, mut rod, model) = d1_setup(Fidelity::Exact);
    compare_fields(&mut case, &rod, "t0_", T0_TOL);
    run_steps(&mut case, &mut rod, &model, Fidelity::Exact, [1e-14; 4]);
}

#[test]
fn d2_libm_reproduces_pyelastica_bit_for_bit() {
    let (mut case, mut rod, model) = d2_setup(Fidelity::Exact);
    compare_fields(&mut case, &rod, "t0_", T0_TOL);
    run_steps(&mut case, &mut rod, &model, Fidelity::Exact, [1e-14; 4]);
}

/// The fast arithmetic (series, reciprocals, fused multiply-adds) changes the last bits. The
/// t0 kernels stay within 1e-12 (measured 2.7e-15 for d1, 5.5e-16 for d2); the clamped,
/// damped d2 rod keeps the difference at round-off (6e-11 after 1000 steps); the free d1
/// rod amplifies it (1.2e-13, 1.9e-11, 2.8e-10, 7.5e-10 after 1, 10, 100, 1000 steps) as it
/// amplifies any round-off (see `d1_amplifies_one_ulp_like_the_fast_arithmetic`). (Largest
/// field error per step, AVX2 and AVX-512 alike.)
#[test]
fn d1_series_within_round_off_growth() {
    let (mut case, mut rod, model) = d1_setup(Fidelity::Fast);
    compare_fields(&mut case, &rod, "t0_", T0_TOL);
    run_steps(
        &mut case,
        &mut rod,
        &model,
        Fidelity::Fast,
        [1e-12, 1e-10, 1e-8, 1e-8],
    );
}

#[test]
fn d2_series_within_round_off() {
    let (mut case, mut rod, model) = d2_setup(Fidelity::Fast);
    compare_fields(&mut case, &rod, "t0_", T0_TOL);
    run_steps(
        &mut case,
        &mut rod,
        &model,
        Fidelity::Fast,
        [1e-12, 1e-12, 1e-12, 1e-10],
    );
}

/// What "round-off growth" means for d1: two bit-exact (libm) runs whose initial states
/// differ by one ulp in one node diverge as far as the series run does from PyElastica.
#[test]
fn d1_amplifies_one_ulp_like_the_fast_arithmetic() {
    let (mut case, mut rod, model) = d1_setup(Fidelity::Exact);
    let mut other = rod.clone();
    let x = &mut other.position[50][0];
    *x = f64::from_bits(x.to_bits() + 1);
    let mut s1 = Stepper::new(&rod, &model, 1e-5).with_fidelity(Fidelity::Exact);
    let mut s2 = Stepper::new(&other, &model, 1e-5).with_fidelity(Fidelity::Exact);
    let (mut t1, mut t2) = (0.0, 0.0);
    for _ in 0..1000 {
        t1 = s1.step(&mut rod, &model, &[], t1);
        t2 = s2.step(&mut other, &model, &[], t2);
    }
    let ulp_growth = rel_err(&other.fields.dilatation_rate, &rod.fields.dilatation_rate);
    let (_, mut sr, m) = d1_setup(Fidelity::Fast);
    let mut s3 = Stepper::new(&sr, &m, 1e-5);
    let mut t3 = 0.0;
    for _ in 0..1000 {
        t3 = s3.step(&mut sr, &m, &[], t3);
    }
    let series_err = rel_err(
        &sr.fields.dilatation_rate,
        &case.list("step1000_dilatation_rate", &[]),
    );
    println!(
        "1000 steps, dilatation rate: one-ulp perturbation {ulp_growth:.2e}, series {series_err:.2e}"
    );
    assert!(ulp_growth > 1e-12, "a one-ulp change grows: {ulp_growth:e}");
    assert!(
        series_err < 100.0 * ulp_growth,
        "series {series_err:e} vs one ulp {ulp_growth:e}"
    );
}
