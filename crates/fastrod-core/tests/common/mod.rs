//! Helpers shared by the integration tests: reading the PyElastica reference cases.
#![allow(dead_code)]

use std::path::PathBuf;

use fastrod_core::arm::{ArmSpec, BaseSpec, CrossSectionSpec, MarkersSpec, MaterialSpec};
use fastrod_core::{Arm, Mat3, Posture, Strain, StrainMask, Vec3};
use ndarray::{ArrayD, IxDyn};
use ndarray_npy::NpzReader;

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

/// Posture from PyElastica arrays; `lead` indexes leading axes (frames).
pub fn posture_from(x: &ArrayD<f64>, q: &ArrayD<f64>, lead: &[usize]) -> Posture {
    let at = |a: &ArrayD<f64>, idx: &[usize]| {
        let mut full = lead.to_vec();
        full.extend_from_slice(idx);
        a[IxDyn(&full)]
    };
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
    let at = |a: &ArrayD<f64>, idx: &[usize]| {
        let mut full = lead.to_vec();
        full.extend_from_slice(idx);
        a[IxDyn(&full)]
    };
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
