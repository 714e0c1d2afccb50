//! Helpers shared by the integration tests: reading the PyElastica reference cases
//! (`tests/data/*.npz`, PyElastica's `(3, n)` layout) and comparing arrays.
#![allow(dead_code)]

use std::path::PathBuf;

use fastrod_core::arm::{ArmSpec, BaseSpec, CrossSectionSpec, MarkersSpec, MaterialSpec};
use fastrod_core::{Arm, Mat3, Posture, StrainMask, Vec3};
use fastrod_sim::Rod;
use ndarray::{ArrayD, IxDyn};
use ndarray_npy::NpzReader;

pub fn data_path(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/")).join(name)
}

pub struct Case {
    npz: NpzReader<std::fs::File>,
    pub name: String,
}

impl Case {
    pub fn open(name: &str) -> Case {
        let f = std::fs::File::open(data_path(name)).expect("reference file");
        Case {
            npz: NpzReader::new(f).expect("npz"),
            name: name.into(),
        }
    }

    pub fn array(&mut self, key: &str) -> ArrayD<f64> {
        self.npz
            .by_name(key)
            .unwrap_or_else(|e| panic!("{}: {key}: {e}", self.name))
    }

    pub fn scalar(&mut self, key: &str) -> f64 {
        let a = self.array(key);
        a[IxDyn(&[])]
    }

    /// `(3, m)` → m vectors (`lead` indexes leading frame axes).
    pub fn vecs(&mut self, key: &str, lead: &[usize]) -> Vec<Vec3> {
        vecs_of(&self.array(key), lead)
    }

    /// `(m,)` → m numbers.
    pub fn list(&mut self, key: &str, lead: &[usize]) -> Vec<f64> {
        let a = self.array(key);
        let m = a.shape()[lead.len()];
        (0..m)
            .map(|j| {
                let mut idx = lead.to_vec();
                idx.push(j);
                a[IxDyn(&idx)]
            })
            .collect()
    }

    /// `(3, 3, n)` directors → row-form matrices `Q_k` (`Q_k.0[i]` = d_(i+1)).
    pub fn directors(&mut self, key: &str, lead: &[usize]) -> Vec<Mat3> {
        let a = self.array(key);
        let n = a.shape()[lead.len() + 2];
        (0..n)
            .map(|k| {
                let mut q = Mat3::ZERO;
                for i in 0..3 {
                    for j in 0..3 {
                        let mut idx = lead.to_vec();
                        idx.extend_from_slice(&[i, j, k]);
                        q.0[i][j] = a[IxDyn(&idx)];
                    }
                }
                q
            })
            .collect()
    }

    /// Diagonals of a `(3, 3, m)` array.
    pub fn diagonals(&mut self, key: &str) -> Vec<Vec3> {
        let a = self.array(key);
        let m = a.shape()[2];
        (0..m)
            .map(|k| Vec3::new(a[[0, 0, k]], a[[1, 1, k]], a[[2, 2, k]]))
            .collect()
    }

    /// Sets `rod`'s state from `{prefix}position`, `director`, `velocity`, `omega`.
    pub fn load_state(&mut self, rod: &mut Rod, prefix: &str, lead: &[usize]) {
        let x = self.vecs(&format!("{prefix}position"), lead);
        let q = self.directors(&format!("{prefix}director"), lead);
        let v = self.vecs(&format!("{prefix}velocity"), lead);
        let w = self.vecs(&format!("{prefix}omega"), lead);
        let posture = Posture {
            position: x,
            lab_from_material: q.iter().map(Mat3::transpose).collect(),
        };
        rod.set_state(&posture, &v, &w);
    }
}

pub fn vecs_of(a: &ArrayD<f64>, lead: &[usize]) -> Vec<Vec3> {
    let m = a.shape()[lead.len() + 1];
    (0..m)
        .map(|j| {
            let at = |i: usize| {
                let mut idx = lead.to_vec();
                idx.extend_from_slice(&[i, j]);
                a[IxDyn(&idx)]
            };
            Vec3::new(at(0), at(1), at(2))
        })
        .collect()
}

/// `max |a − b| / max |b|` over all entries.
pub fn rel_err_vec(a: &[Vec3], b: &[Vec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).max_abs())
        .fold(0.0, f64::max);
    let s = b.iter().map(|y| y.max_abs()).fold(0.0, f64::max);
    if s == 0.0 { d } else { d / s }
}

pub fn abs_err_vec(a: &[Vec3], b: &[Vec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).max_abs())
        .fold(0.0, f64::max)
}

pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let s = b.iter().map(|y| y.abs()).fold(0.0, f64::max);
    if s == 0.0 { d } else { d / s }
}

pub fn rel_err_mat(a: &[Mat3], b: &[Mat3]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).max_abs())
        .fold(0.0, f64::max);
    let s = b.iter().map(Mat3::max_abs).fold(0.0, f64::max);
    d / s
}

/// Largest node distance [m].
pub fn max_dist(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).norm())
        .fold(0.0, f64::max)
}

fn arm_of(
    length: f64,
    cross_section: CrossSectionSpec,
    e: f64,
    rho: f64,
    d1: Vec3,
    d3: Vec3,
) -> Arm {
    let spec = ArmSpec {
        name: "ref".into(),
        elements: 100,
        length,
        rest_lengths: None,
        cross_section,
        material: MaterialSpec {
            youngs_modulus: e,
            shear_modulus: e / 3.0,
            density: rho,
            shear_factor: 27.0 / 28.0,
        },
        stiffness: None,
        rest_strain: None,
        base: BaseSpec {
            position: Vec3::ZERO,
            d1,
            d3,
        },
        markers: MarkersSpec {
            arc_lengths: vec![length],
        },
        free_strains: StrainMask::ALL,
        reconstruction: Default::default(),
    };
    Arm::from_spec(spec).expect("valid arm")
}

/// The "REF rod" of cases a–d1: n = 100, L = 0.2 m, r = 5 mm, ρ = 1000, E = 1e7, G = E/3,
/// along +x with d1 = +y.
pub fn ref_arm() -> Arm {
    arm_of(
        0.2,
        CrossSectionSpec {
            radius: Some(0.005),
            ..Default::default()
        },
        1e7,
        1000.0,
        Vec3::Y,
        Vec3::X,
    )
}

/// The tapered rod of d2: node radius 12 → 1.2 mm, ρ = 1050, E = 1e4, along +x, d1 = −z.
pub fn tapered_arm(node_radius: Vec<f64>) -> Arm {
    arm_of(
        0.2,
        CrossSectionSpec {
            node_radius: Some(node_radius),
            ..Default::default()
        },
        1e4,
        1050.0,
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::X,
    )
}
