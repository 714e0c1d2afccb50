//! Array layouts of docs/conventions.md §6: frames along axis 0, then PyElastica's per-frame layout
//! (`position (3, n+1)`, `director (3, 3, n)` in row form, `kappa (3, n−1)`, `nu (3, n)`).

use fastrod_core::{Mat3, Posture, Strain, Vec3};
use ndarray::ArrayD;

/// Appends `(3, n+1)` positions of one posture (component-major).
pub fn push_positions(out: &mut Vec<f64>, p: &Posture) {
    for a in 0..3 {
        out.extend(p.position.iter().map(|x| x[a]));
    }
}

/// Appends `(3, 3, n)` directors of one posture: `director[i, a, k]` = component `a` of
/// `d_(i+1)` of element `k` = `R_k[a][i]`.
pub fn push_directors(out: &mut Vec<f64>, p: &Posture) {
    for i in 0..3 {
        for a in 0..3 {
            out.extend(p.lab_from_material.iter().map(|r| r.0[a][i]));
        }
    }
}

/// Appends `(3, m)` components of a vector field (component-major).
pub fn push_vectors(out: &mut Vec<f64>, v: &[Vec3]) {
    for a in 0..3 {
        out.extend(v.iter().map(|x| x[a]));
    }
}

/// Appends `(3, 3)` row form `Q = Rᵀ` of one rotation (`[i, :]` = `d_(i+1)`).
pub fn push_row_form(out: &mut Vec<f64>, r: &Mat3) {
    for i in 0..3 {
        for a in 0..3 {
            out.push(r.0[a][i]);
        }
    }
}

/// Frame `t` of a `(T, 3, m)` array as vectors.
#[must_use]
pub fn vectors_at(a: &ArrayD<f64>, t: usize) -> Vec<Vec3> {
    let m = a.shape()[2];
    (0..m)
        .map(|j| Vec3::new(a[[t, 0, j]], a[[t, 1, j]], a[[t, 2, j]]))
        .collect()
}

/// Frame `t` of `(T, 3, n+1)` positions and `(T, 3, 3, n)` directors as a posture.
#[must_use]
pub fn posture_at(position: &ArrayD<f64>, director: &ArrayD<f64>, t: usize) -> Posture {
    let n = director.shape()[3];
    let lab_from_material = (0..n)
        .map(|k| {
            let mut r = Mat3::ZERO;
            for i in 0..3 {
                for a in 0..3 {
                    r.0[a][i] = director[[t, i, a, k]];
                }
            }
            r
        })
        .collect();
    Posture {
        position: vectors_at(position, t),
        lab_from_material,
    }
}

/// Frame `t` of `(T, 3, n−1)` curvatures and `(T, 3, n)` shears as a strain field.
#[must_use]
pub fn strain_at(kappa: &ArrayD<f64>, nu: &ArrayD<f64>, t: usize) -> Strain {
    Strain {
        kappa: vectors_at(kappa, t),
        nu: vectors_at(nu, t),
    }
}

/// Marker `m` of frame `t` of a `(T, M, 3, 3)` row-form director array as a rotation.
#[must_use]
pub fn rotation_at(director: &ArrayD<f64>, t: usize, m: usize) -> Mat3 {
    let mut r = Mat3::ZERO;
    for i in 0..3 {
        for a in 0..3 {
            r.0[a][i] = director[[t, m, i, a]];
        }
    }
    r
}

/// Adds a leading axis of one frame to a PyElastica single-state array
/// (`(3, n+1)` → `(1, 3, n+1)`).
#[must_use]
pub fn with_frame_axis(a: ArrayD<f64>) -> ArrayD<f64> {
    let mut shape = vec![1];
    shape.extend_from_slice(a.shape());
    a.into_shape_with_order(shape)
        .expect("same number of elements")
}
