//! Helpers shared by the integration tests: reading the PyElastica reference cases, and
//! the seeded random strains, marker frames and arms of the gradient and batched tests.
#![allow(dead_code)]

use std::path::PathBuf;

use fastrod_core::arm::{ArmSpec, BaseSpec, CrossSectionSpec, MarkersSpec, MaterialSpec};
use fastrod_core::{
    Arm, MarkerFrame, Mat3, Posture, Strain, StrainComponent, StrainMask, Vec3, so3,
};
use ndarray::{ArrayD, IxDyn};
use ndarray_npy::NpzReader;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

pub fn data_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name)
}

pub struct Case {
    npz: NpzReader<std::fs::File>,
}

impl Case {
    pub fn open(name: &str) -> Case {
        let f = std::fs::File::open(data_path(name)).expect("reference file");
        Case {
            npz: NpzReader::new(f).expect("npz"),
        }
    }

    pub fn array(&mut self, key: &str) -> ArrayD<f64> {
        self.npz
            .by_name(key)
            .unwrap_or_else(|e| panic!("{key}: {e}"))
    }

    pub fn scalar(&mut self, key: &str) -> f64 {
        let a = self.array(key);
        a[IxDyn(&[])]
    }

    /// PyElastica-layout posture: position (3, n+1), director (3, 3, n) (row form).
    pub fn posture(&mut self, prefix: &str) -> Posture {
        let x = self.array(&format!("{prefix}position"));
        let q = self.array(&format!("{prefix}director"));
        posture_from(&x, &q, &[])
    }

    /// Strains (kappa (3, n−1), nu = sigma + e3).
    pub fn strain(&mut self, prefix: &str) -> Strain {
        let k = self.array(&format!("{prefix}kappa"));
        let s = self.array(&format!("{prefix}sigma"));
        strain_from(&k, &s, &[])
    }
}

/// `a[lead…, idx…]`: entry `idx` of the frame that `lead` indexes.
fn at_frame(a: &ArrayD<f64>, lead: &[usize], idx: &[usize]) -> f64 {
    let mut full = lead.to_vec();
    full.extend_from_slice(idx);
    a[IxDyn(&full)]
}

/// Posture from PyElastica arrays; `lead` indexes leading axes (frames).
pub fn posture_from(x: &ArrayD<f64>, q: &ArrayD<f64>, lead: &[usize]) -> Posture {
    let at = |a: &ArrayD<f64>, idx: &[usize]| at_frame(a, lead, idx);
    let nn = x.shape()[lead.len() + 1];
    let n = nn - 1;
    let position = (0..nn)
        .map(|j| Vec3::new(at(x, &[0, j]), at(x, &[1, j]), at(x, &[2, j])))
        .collect();
    let lab_from_material = (0..n)
        .map(|k| {
            // director[i, :, k] = d_(i+1): R = [d1 d2 d3] has it as column i
            let mut r = Mat3::ZERO;
            for i in 0..3 {
                for a in 0..3 {
                    r.0[a][i] = at(q, &[i, a, k]);
                }
            }
            r
        })
        .collect();
    Posture {
        position,
        lab_from_material,
    }
}

pub fn strain_from(k: &ArrayD<f64>, s: &ArrayD<f64>, lead: &[usize]) -> Strain {
    let at = |a: &ArrayD<f64>, idx: &[usize]| at_frame(a, lead, idx);
    let n = s.shape()[lead.len() + 1];
    Strain {
        kappa: (0..n - 1)
            .map(|i| Vec3::new(at(k, &[0, i]), at(k, &[1, i]), at(k, &[2, i])))
            .collect(),
        nu: (0..n)
            .map(|i| Vec3::new(at(s, &[0, i]), at(s, &[1, i]), at(s, &[2, i]) + 1.0))
            .collect(),
    }
}

/// The "REF rod" of the reference cases with the given base pose.
pub fn ref_rod(base_position: Vec3, r0: Mat3) -> Arm {
    let spec = ArmSpec {
        name: "ref".into(),
        elements: 100,
        length: 0.2,
        rest_lengths: None,
        cross_section: CrossSectionSpec {
            radius: Some(0.005),
            ..Default::default()
        },
        material: MaterialSpec {
            youngs_modulus: 1e7,
            shear_modulus: 1e7 / 3.0,
            density: 1000.0,
            shear_factor: 27.0 / 28.0,
        },
        stiffness: None,
        rest_strain: None,
        base: BaseSpec {
            position: base_position,
            d1: r0.column(0),
            d3: r0.column(2),
        },
        markers: MarkersSpec {
            arc_lengths: vec![0.1, 0.2],
        },
        free_strains: StrainMask::ALL,
        reconstruction: Default::default(),
    };
    Arm::from_spec(spec).expect("valid REF rod")
}

/// An arm equal to `arm` but with the base pose of `posture` (node 0, element 0).
pub fn with_base_of(arm: &Arm, posture: &Posture) -> Arm {
    let mut spec = arm.spec().clone();
    let r0 = posture.lab_from_material[0];
    spec.base = BaseSpec {
        position: posture.position[0],
        d1: r0.column(0),
        d3: r0.column(2),
    };
    Arm::from_spec(spec).expect("valid arm")
}

/// Smooth, large, fully 3-D strains: `c0 + c1·sin(π s c2)` per component (curvatures up to
/// ~25 1/m, shears and stretch of a few per cent), as in `reference/adjoint/adjoint_check.py`.
pub fn random_strain(arm: &Arm, rng: &mut ChaCha8Rng, scale: f64) -> Strain {
    let n = arm.elements();
    let mut s = Strain::straight(n);
    for c in StrainComponent::ALL {
        let amp = if c.is_curvature() { 10.0 } else { 0.03 };
        let (a0, a1, w) = (
            rng.random_range(-amp..amp) * scale,
            rng.random_range(-amp..amp) * scale,
            rng.random_range(0.5..3.0),
        );
        for i in 0..c.grid_len(n) {
            let x = i as f64 / c.grid_len(n) as f64;
            *s.get_mut(c, i) += a0 + a1 * (std::f64::consts::PI * x * w).sin();
        }
    }
    s
}

/// Measured marker poses: those of a perturbed strain plus pose noise.
pub fn random_frame(arm: &Arm, strain: &Strain, rng: &mut ChaCha8Rng) -> MarkerFrame {
    let mut other = strain.clone();
    for v in other.kappa.iter_mut() {
        *v += Vec3::new(
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
        );
    }
    let mut f = MarkerFrame::exact(arm, &other);
    for (x, r) in f.position.iter_mut().zip(f.lab_from_material.iter_mut()) {
        *x += Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * 0.004;
        *r = *r
            * so3::exp(Vec3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            ));
    }
    f
}

/// The arms under test: each preset as it is, with markers moved inside elements (one
/// before the first element centre, others between centres and off the nodes), and with
/// all strains free.
pub fn arms() -> Vec<(String, Arm)> {
    let mut out = Vec::new();
    for name in ["br2", "octopus"] {
        let arm = Arm::preset(name).unwrap();
        let l = arm.length();
        let inside = arm
            .with_markers(vec![
                0.3 * arm.rest_lengths()[0],
                0.2345 * l,
                0.5 * l + 0.3 * arm.rest_lengths()[50],
                0.77 * l,
                0.9987 * l,
            ])
            .unwrap();
        let mut all_free = arm.spec().clone();
        all_free.free_strains = StrainMask::ALL;
        out.push((name.to_string(), arm.clone()));
        out.push((format!("{name} markers inside elements"), inside));
        out.push((
            format!("{name} all strains free"),
            Arm::from_spec(all_free).unwrap(),
        ));
    }
    out
}
