//! Kinematics against closed forms (arc, helix), its convergence in n, and round trips
//! through PyElastica's postures and strains.

mod common;

use common::{Case, posture_from, ref_rod, with_base_of};
use fastrod_core::arm::{ArmSpec, MarkersSpec};
use fastrod_core::kinematics::{pose_at_arc_length, strain_of_posture_into};
use fastrod_core::{Arm, Mat3, Posture, Strain, Vec3, integrate, so3, strain_of_posture};

/// An arm of `n` elements over `L = 0.2 m`, based at `x0` with frame `r0`.
fn arm_with(n: usize, x0: Vec3, r0: Mat3) -> Arm {
    let mut spec: ArmSpec = Arm::preset("octopus").unwrap().spec().clone();
    spec.elements = n;
    spec.cross_section.node_radius = None;
    spec.cross_section.radius = Some(0.005);
    spec.base.position = x0;
    spec.base.d1 = r0.column(0);
    spec.base.d3 = r0.column(2);
    spec.markers = MarkersSpec {
        arc_lengths: vec![0.2],
    };
    Arm::from_spec(spec).unwrap()
}

/// Closed form of the pose reached from `(R, x)` after arc length `t` with constant
/// material curvature `k` and `ν = e3` (a helix; a circle when `k ⟂ e3`):
/// `R(t) = R·Exp(t k)`, `x(t) = x + R·∫₀ᵗ Exp(τk)e3 dτ` with
/// `∫₀ᵗ Exp(τk)e3 dτ = t(u·e3)u + sin(θ)/|k|·(e3 − (u·e3)u) + (1 − cos θ)/|k|·(u × e3)`,
/// `u = k/|k|`, `θ = |k|t`.
fn helix(r: Mat3, x: Vec3, k: Vec3, t: f64) -> (Mat3, Vec3) {
    let kn = k.norm();
    let u = k * (1.0 / kn);
    let th = kn * t;
    let e3 = Vec3::Z;
    let ue = u.dot(e3);
    let integral =
        u * (t * ue) + (e3 - u * ue) * (th.sin() / kn) + u.cross(e3) * ((1.0 - th.cos()) / kn);
    // Rodrigues in axis-angle form, independent of so3::exp's coefficients
    let h = so3::hat(u);
    let rot = Mat3::IDENTITY + h * th.sin() + (h * h) * (1.0 - th.cos());
    (r * rot, x + r * integral)
}

fn tilted_base() -> (Vec3, Mat3) {
    (
        Vec3::new(0.01, -0.02, 0.03),
        so3::exp(Vec3::new(0.4, -0.7, 0.2)),
    )
}

/// The discrete rod's frames are exact samples of the continuum frame field
/// `R(s) = R_0·Exp((s − c_0)κ)` (the clamp acts on element 0, docs/conventions.md §3).
#[test]
fn constant_curvature_frames_are_exact_at_any_arc_length() {
    let (x0, r0) = tilted_base();
    for k in [
        Vec3::new(7.0, 0.0, 0.0),
        Vec3::new(6.0, 0.0, 9.0),
        Vec3::new(-3.0, 4.0, 12.0),
    ] {
        let arm = arm_with(50, x0, r0);
        let strain = Strain::uniform(50, k, Vec3::Z);
        let posture = integrate(&arm, &strain);
        let c0 = arm.element_centres()[0];
        let c_last = arm.element_centres()[49];
        for s in [0.003, 0.0123, 0.05, 0.1, 0.137, 0.19, 0.1989, 0.2] {
            let pose = pose_at_arc_length(&arm, &strain, &posture, s);
            // before c_0 the base frame, past c_{n−1} the last element's frame
            let (r_exact, _) = helix(r0, x0, k, s.clamp(c0, c_last) - c0);
            let err = (pose.lab_from_material - r_exact).max_abs();
            assert!(err < 1e-13, "κ = {k:?}, s = {s}: frame error {err:e}");
        }
    }
}

/// Distance of the discrete marker positions to the continuum rod clamped at `c_0`
/// (straight with `R_0` on `[0, c_0]`, then the helix), the continuum the discrete clamp
/// approximates (docs/models.md §3.9).
fn position_error(n: usize, k: Vec3, s: &[f64]) -> f64 {
    let (x0, r0) = tilted_base();
    let arm = arm_with(n, x0, r0);
    let strain = Strain::uniform(n, k, Vec3::Z);
    let posture = integrate(&arm, &strain);
    let c0 = arm.element_centres()[0];
    let x_c0 = x0 + r0 * (Vec3::Z * c0);
    s.iter()
        .map(|&s| {
            let pose = pose_at_arc_length(&arm, &strain, &posture, s);
            let (_, x_exact) = helix(r0, x_c0, k, s - c0);
            (pose.position - x_exact).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn marker_positions_converge_at_second_order() {
    // markers on nodes of every grid of the sequence: the error constant is the same for all n
    let on_nodes = [0.028, 0.076, 0.124, 0.2];
    // markers anywhere: the linear interpolation inside an element adds an O(h²) term whose
    // constant depends on where the marker falls in its element
    let anywhere = [0.0251, 0.0777, 0.1309, 0.161];
    for k in [
        Vec3::new(10.0, 0.0, 0.0),
        Vec3::new(8.0, 0.0, 15.0),
        Vec3::new(-5.0, 6.0, -9.0),
    ] {
        let grids = [50, 100, 200, 400, 800];
        let errors: Vec<f64> = grids
            .iter()
            .map(|&n| position_error(n, k, &on_nodes))
            .collect();
        for w in errors.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(
                (1.95..2.05).contains(&order),
                "κ = {k:?}: errors {errors:?}, observed order {order}"
            );
        }
        assert!(errors[1] < 1e-4 * 0.2, "n = 100 error {} m", errors[1]);
        // anywhere: bounded by C/n² with one constant for all grids
        let scaled: Vec<f64> = grids
            .iter()
            .map(|&n| position_error(n, k, &anywhere) * (n * n) as f64)
            .collect();
        let (lo, hi) = scaled
            .iter()
            .fold((f64::MAX, 0.0_f64), |(a, b), v| (a.min(*v), b.max(*v)));
        assert!(
            hi < 3.0 * lo,
            "κ = {k:?}: error·n² = {scaled:?} is not O(1/n²)"
        );
    }
}

#[test]
fn rest_strain_hangs_straight_and_round_trips() {
    let arm = Arm::preset("br2").unwrap();
    let p = integrate(&arm, arm.rest_strain());
    for (j, x) in p.position.iter().enumerate() {
        let want = Vec3::new(0.0, 0.0, -arm.node_arc_lengths()[j]);
        assert!((*x - want).norm() < 1e-15);
    }
    let back = strain_of_posture(&arm, &p);
    assert!(back.max_abs_diff(arm.rest_strain()) < 1e-13);
}

fn max_frame_error(a: &Posture, b: &Posture) -> (f64, f64) {
    (a.max_position_diff(b), a.max_director_diff(b))
}

/// The position and director errors of the round trip posture → strains → posture
/// (`strain` is the buffer for the strains).
fn round_trip_error(arm: &Arm, theirs: &Posture, strain: &mut Strain) -> (f64, f64) {
    strain_of_posture_into(arm, theirs, strain);
    let ours = integrate(arm, strain);
    max_frame_error(&ours, theirs)
}

/// The larger of each error.
fn worse(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0.max(b.0), a.1.max(b.1))
}

/// PyElastica's own strains of a static state, integrated from its base pose, give back its
/// node positions and directors.
#[test]
fn pyelastica_strains_integrate_to_pyelastica_postures() {
    let cases: [(&str, &str); 5] = [
        ("a1_gravity.npz", ""),
        ("b1_bend.npz", ""),
        ("b2_twist.npz", ""),
        ("c1_release_undamped.npz", "init_"),
        ("d1_free_3d.npz", "t0_"),
    ];
    for (file, prefix) in cases {
        let mut case = Case::open(file);
        let theirs = case.posture(prefix);
        let strain = case.strain(prefix);
        let arm = ref_rod(theirs.position[0], theirs.lab_from_material[0]);
        let ours = integrate(&arm, &strain);
        let (ex, ed) = max_frame_error(&ours, &theirs);
        assert!(
            ex < 1e-9 && ed < 1e-9,
            "{file}: positions off by {ex:e} m, directors by {ed:e}"
        );
    }
}

/// Posture → strains → posture reproduces every frame of e1 (BR2) and every snapshot of c1.
#[test]
fn posture_strain_posture_round_trip_is_exact() {
    let mut case = Case::open("e1_br2_bend_twist.npz");
    let x = case.array("frame_position");
    let q = case.array("frame_director");
    let br2 = Arm::preset("br2").unwrap();
    let mut strain = Strain::zeros(100);
    let mut worst = (0.0_f64, 0.0_f64);
    for t in 0..x.shape()[0] {
        let mut theirs = posture_from(&x, &q, &[t]);
        // PyElastica's directors drift off SO(3) by up to 7e-12 over the 1.5 s run (the
        // integrator does not re-orthonormalise); an exact rotation chain can only reproduce
        // their projection onto SO(3).
        let defect = theirs
            .lab_from_material
            .iter()
            .map(|r| r.orthonormality_error())
            .fold(0.0, f64::max);
        assert!(
            defect < 1e-11,
            "frame {t}: PyElastica directors off SO(3) by {defect:e}"
        );
        for r in theirs.lab_from_material.iter_mut() {
            *r = so3::orthonormalize(r);
        }
        let arm = with_base_of(&br2, &theirs);
        worst = worse(worst, round_trip_error(&arm, &theirs, &mut strain));
    }
    assert!(
        worst.0 < 1e-12 && worst.1 < 1e-12,
        "e1 round trip: {worst:?}"
    );

    let mut case = Case::open("c1_release_undamped.npz");
    let x = case.array("snap_position");
    let q = case.array("snap_director");
    let mut worst = (0.0_f64, 0.0_f64);
    for t in 0..x.shape()[0] {
        let theirs = posture_from(&x, &q, &[t]);
        let arm = ref_rod(theirs.position[0], theirs.lab_from_material[0]);
        worst = worse(worst, round_trip_error(&arm, &theirs, &mut strain));
    }
    assert!(
        worst.0 < 1e-12 && worst.1 < 1e-12,
        "c1 round trip: {worst:?}"
    );
}
