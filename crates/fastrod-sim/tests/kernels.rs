//! One step and 1 000 steps from the states of `d1_free_3d.npz` (free 3-D rod) and
//! `d2_tapered_legacy_damping.npz` (tapered rod, clamped, legacy ν damping): every
//! intermediate quantity of the first force evaluation (`t0_*`) to 1e-12 relative, the
//! states after 1, 10, 100 and 1000 steps to round-off growth.

mod common;

use common::*;
use fastrod_sim::internal_forces::compute_internal_forces_and_torques;
use fastrod_sim::{Damping, Model, OneEndFixed, PerElement, Rod, Stepper, Trigonometry};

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

/// Compares the rod's fields (and the stepper's accelerations) with `{prefix}*`.
fn compare_fields(case: &mut Case, rod: &Rod, prefix: &str, tol: f64) -> f64 {
    let f = &rod.fields;
    let mut worst: f64 = 0.0;
    let mut check = |what: &str, e: f64| {
        println!("{prefix}{what}: {e:.2e}");
        assert!(e <= tol, "{prefix}{what}: relative error {e:e} > {tol:e}");
        worst = worst.max(e);
    };
    let vecs = [
        (
            "tangents",
            &f.tangents,
            case.vecs(&format!("{prefix}tangents"), &[]),
        ),
        ("sigma", &f.sigma, case.vecs(&format!("{prefix}sigma"), &[])),
        ("kappa", &f.kappa, case.vecs(&format!("{prefix}kappa"), &[])),
        (
            "internal_stress",
            &f.internal_stress,
            case.vecs(&format!("{prefix}internal_stress"), &[]),
        ),
        (
            "internal_couple",
            &f.internal_couple,
            case.vecs(&format!("{prefix}internal_couple"), &[]),
        ),
        (
            "internal_forces",
            &f.internal_forces,
            case.vecs(&format!("{prefix}internal_forces"), &[]),
        ),
        (
            "internal_torques",
            &f.internal_torques,
            case.vecs(&format!("{prefix}internal_torques"), &[]),
        ),
    ];
    for (what, ours, theirs) in &vecs {
        check(what, rel_err_vec(ours, theirs));
    }
    let lists = [
        (
            "lengths",
            &f.lengths,
            case.list(&format!("{prefix}lengths"), &[]),
        ),
        (
            "radius",
            &f.radius,
            case.list(&format!("{prefix}radius"), &[]),
        ),
        (
            "dilatation",
            &f.dilatation,
            case.list(&format!("{prefix}dilatation"), &[]),
        ),
        (
            "voronoi_dilatation",
            &f.voronoi_dilatation,
            case.list(&format!("{prefix}voronoi_dilatation"), &[]),
        ),
        (
            "dilatation_rate",
            &f.dilatation_rate,
            case.list(&format!("{prefix}dilatation_rate"), &[]),
        ),
    ];
    for (what, ours, theirs) in &lists {
        check(what, rel_err(ours, theirs));
    }
    worst
}

fn compare_state(case: &mut Case, rod: &Rod, stepper: &Stepper, step: usize, tol: f64) -> f64 {
    let p = format!("step{step}_");
    let mut worst: f64 = 0.0;
    let mut check = |what: &str, e: f64| {
        println!("step {step}: {what}: {e:.2e}");
        assert!(
            e <= tol,
            "after {step} steps: {what}: relative error {e:e} > {tol:e}"
        );
        worst = worst.max(e);
    };
    check(
        "position",
        rel_err_vec(&rod.position, &case.vecs(&format!("{p}position"), &[])),
    );
    check(
        "director",
        rel_err_mat(
            &rod.material_from_lab,
            &case.directors(&format!("{p}director"), &[]),
        ),
    );
    check(
        "velocity",
        rel_err_vec(&rod.velocity, &case.vecs(&format!("{p}velocity"), &[])),
    );
    check(
        "omega",
        rel_err_vec(&rod.omega, &case.vecs(&format!("{p}omega"), &[])),
    );
    check(
        "acceleration",
        rel_err_vec(
            stepper.acceleration(),
            &case.vecs(&format!("{p}acceleration"), &[]),
        ),
    );
    check(
        "alpha",
        rel_err_vec(stepper.alpha(), &case.vecs(&format!("{p}alpha"), &[])),
    );
    worst.max(compare_fields(case, rod, &p, tol))
}

/// Steps to 1, 10, 100, 1000 and compares with the given tolerances.
fn run_steps(case: &mut Case, rod: &mut Rod, model: &Model, trig: Trigonometry, tols: [f64; 4]) {
    let mut stepper = Stepper::new(rod, model, case.scalar("dt")).with_trigonometry(trig);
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

fn d1_setup(trig: Trigonometry) -> (Case, Rod, Model) {
    let mut case = Case::open("d1_free_3d.npz");
    let mut rod = Rod::new(&ref_arm());
    check_constants(&mut case, &rod);
    case.load_state(&mut rod, "t0_", &[]);
    compute_internal_forces_and_torques(&mut rod, trig);
    (case, rod, Model::default()) // free-free, no loads, no damping
}

fn d2_setup(trig: Trigonometry) -> (Case, Rod, Model) {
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

/// With libm's trigonometry the scheme is PyElastica's operation for operation: on the
/// machine that made the data the difference is exactly 0 after 1000 steps; 1e-14 leaves
/// room for another libm.
#[test]
fn d1_libm_reproduces_pyelastica_bit_for_bit() {
    let (mut case, mut rod, model) = d1_setup(Trigonometry::Libm);
    compare_fields(&mut case, &rod, "t0_", T0_TOL);
    run_steps(&mut case, &mut rod, &model, Trigonometry::Libm, [1e-14; 4]);
}

#[test]
fn d2_libm_reproduces_pyelastica_bit_for_bit() {
    let (mut case, mut rod, model) = d2_setup(Trigonometry::Libm);
    compare_fields(&mut case, &rod, "t0_", T0_TOL);
    run_steps(&mut case, &mut rod, &model, Trigonometry::Libm, [1e-14; 4]);
}

/// The fast series change the last bits of the drift rotations and the curvature. The t0
/// kernels stay within 1e-12; the clamped, damped d2 rod keeps the difference at round-off;
/// the free d1 rod amplifies it as it amplifies any round-off (see
/// `d1_amplifies_one_ulp_like_the_series`).
#[test]
fn d1_series_within_round_off_growth() {
    let (mut case, mut rod, model) = d1_setup(Trigonometry::Series);
    compare_fields(&mut case, &rod, "t0_", T0_TOL);
    run_steps(
        &mut case,
        &mut rod,
        &model,
        Trigonometry::Series,
        [1e-12, 1e-11, 1e-8, 1e-7],
    );
}

#[test]
fn d2_series_within_round_off() {
    let (mut case, mut rod, model) = d2_setup(Trigonometry::Series);
    compare_fields(&mut case, &rod, "t0_", T0_TOL);
    run_steps(
        &mut case,
        &mut rod,
        &model,
        Trigonometry::Series,
        [1e-12, 1e-12, 1e-11, 1e-10],
    );
}

/// What "round-off growth" means for d1: two bit-exact (libm) runs whose initial states
/// differ by one ulp in one node diverge as far as the series run does from PyElastica.
#[test]
fn d1_amplifies_one_ulp_like_the_series() {
    let (mut case, mut rod, model) = d1_setup(Trigonometry::Libm);
    let mut other = rod.clone();
    let x = &mut other.position[50][0];
    *x = f64::from_bits(x.to_bits() + 1);
    let mut s1 = Stepper::new(&rod, &model, 1e-5).with_trigonometry(Trigonometry::Libm);
    let mut s2 = Stepper::new(&other, &model, 1e-5).with_trigonometry(Trigonometry::Libm);
    let (mut t1, mut t2) = (0.0, 0.0);
    for _ in 0..1000 {
        t1 = s1.step(&mut rod, &model, &[], t1);
        t2 = s2.step(&mut other, &model, &[], t2);
    }
    let ulp_growth = rel_err(&other.fields.dilatation_rate, &rod.fields.dilatation_rate);
    let (_, mut sr, m) = d1_setup(Trigonometry::Series);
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
