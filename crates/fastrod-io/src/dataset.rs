//! The strain dataset (docs/conventions.md §6): the output of `simulate`, the input of `reduce`.

use std::path::Path;

use fastrod_core::{Arm, Posture, Strain, integrate, strain_of_posture};

use crate::IoError;
use crate::layout::{
    posture_at, push_directors, push_positions, push_vectors, strain_at, with_frame_axis,
};
use crate::npz::{NpzIn, NpzOut};

/// One recorded frame: its time, the run it belongs to, the posture and its exact strains.
#[derive(Clone, Debug, PartialEq)]
pub struct StrainFrame {
    /// Time since the start of its run \[s\].
    pub time: f64,
    /// Which simulation run the frame came from.
    pub run: i64,
    /// Strains of the posture (docs/conventions.md §2 inverted).
    pub strain: Strain,
    /// Node positions and element frames.
    pub posture: Posture,
}

/// Frames of strain trajectories on one arm.
#[derive(Clone, Debug, PartialEq)]
pub struct StrainDataset {
    /// The arm all frames belong to.
    pub arm: Arm,
    /// The frames, in file order.
    pub frames: Vec<StrainFrame>,
}

const ARM_HINT: &str =
    "; the file does not say which arm it is for: pass the arm (`StrainDataset::read_npz(arm)`)";

impl StrainDataset {
    /// An empty dataset for `arm`.
    #[must_use]
    pub fn new(arm: Arm) -> StrainDataset {
        StrainDataset {
            arm,
            frames: Vec::new(),
        }
    }

    /// Number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Appends a frame from a posture; its strains are computed exactly.
    pub fn push_posture(&mut self, time: f64, run: i64, posture: Posture) {
        let strain = strain_of_posture(&self.arm, &posture);
        self.frames.push(StrainFrame {
            time,
            run,
            strain,
            posture,
        });
    }

    /// Appends a frame from strains; its posture is integrated.
    pub fn push_strain(&mut self, time: f64, run: i64, strain: Strain) {
        let posture = integrate(&self.arm, &strain);
        self.frames.push(StrainFrame {
            time,
            run,
            strain,
            posture,
        });
    }

    /// The distinct run indices, in order of first appearance.
    #[must_use]
    pub fn runs(&self) -> Vec<i64> {
        let mut out: Vec<i64> = Vec::new();
        for f in &self.frames {
            if !out.contains(&f.run) {
                out.push(f.run);
            }
        }
        out
    }

    /// Writes the dataset as an uncompressed `.npz` (NumPy's `savez`).
    ///
    /// # Errors
    /// [`IoError::Io`] when the file cannot be written.
    pub fn write_npz(&self, path: &Path) -> Result<(), IoError> {
        self.write_npz_with(path, false)
    }

    /// Writes the dataset, deflate-compressed when `compress`.
    ///
    /// # Errors
    /// [`IoError::Io`] when the file cannot be written.
    pub fn write_npz_with(&self, path: &Path, compress: bool) -> Result<(), IoError> {
        self.write_npz_extra(path, compress, |_| Ok(()))
    }

    /// Writes the dataset and then the arrays `extra` adds (e.g. per-run metadata of a
    /// simulated protocol), deflate-compressed when `compress`.
    ///
    /// # Errors
    /// [`IoError::Io`] when the file cannot be written, or what `extra` returns.
    pub fn write_npz_extra(
        &self,
        path: &Path,
        compress: bool,
        extra: impl FnOnce(&mut NpzOut) -> Result<(), IoError>,
    ) -> Result<(), IoError> {
        let arm = &self.arm;
        let n = arm.elements();
        let t = self.frames.len();
        let mut out = NpzOut::create(path, compress)?;
        out.f64("time", &[t], self.frames.iter().map(|f| f.time).collect())?;
        out.i64("run", &[t], self.frames.iter().map(|f| f.run).collect())?;
        let mut buf = Vec::with_capacity(t * 3 * (n + 1));
        for f in &self.frames {
            push_positions(&mut buf, &f.posture);
        }
        out.f64("position", &[t, 3, n + 1], buf)?;
        let mut buf = Vec::with_capacity(t * 9 * n);
        for f in &self.frames {
            push_directors(&mut buf, &f.posture);
        }
        out.f64("director", &[t, 3, 3, n], buf)?;
        let mut buf = Vec::with_capacity(t * 3 * (n - 1));
        for f in &self.frames {
            push_vectors(&mut buf, &f.strain.kappa);
        }
        out.f64("kappa", &[t, 3, n - 1], buf)?;
        let mut buf = Vec::with_capacity(t * 3 * n);
        for f in &self.frames {
            push_vectors(&mut buf, &f.strain.nu);
        }
        out.f64("nu", &[t, 3, n], buf)?;
        write_rod(&mut out, arm)?;
        extra(&mut out)?;
        out.finish()
    }

    /// Reads a dataset. The arm comes from `arm` or from the file's embedded `arm`; when
    /// both are present they must describe the same rod. A file without `position` and
    /// `director` gets its postures integrated from its strains.
    ///
    /// # Errors
    /// [`IoError`] naming the array and the expected shape, a non-finite value's frame,
    /// or the difference between the arms.
    pub fn read_npz(path: &Path, arm: Option<&Arm>) -> Result<StrainDataset, IoError> {
        let npz = NpzIn::open(path)?;
        let arm = resolve_arm(&npz, arm)?;
        let n = arm.elements();
        let time = npz.f64_vector("time", "", "(T)")?;
        let t = time.len();
        let run = if npz.has("run") {
            let r = npz.i64("run", "")?;
            npz.expect_shape("run", &r, &[t], "(T)")?;
            r.iter().copied().collect()
        } else {
            vec![0; t]
        };
        let kappa = npz.f64("kappa", "")?;
        npz.expect_shape_finite("kappa", &kappa, &[t, 3, n - 1], "(T, 3, n−1)")?;
        let nu = npz.f64("nu", if npz.has("sigma") { "; this looks like PyElastica's layout (`sigma`): import it with `import_pyelastica`" } else { "" })?;
        npz.expect_shape_finite("nu", &nu, &[t, 3, n], "(T, 3, n)")?;
        let postures = match (npz.has("position"), npz.has("director")) {
            (true, true) => {
                let x = npz.f64("position", "")?;
                npz.expect_shape_finite("position", &x, &[t, 3, n + 1], "(T, 3, n+1)")?;
                let d = npz.f64("director", "")?;
                npz.expect_shape_finite("director", &d, &[t, 3, 3, n], "(T, 3, 3, n)")?;
                Some((x, d))
            }
            (false, false) => None,
            (has_x, _) => {
                return Err(IoError::MissingArray {
                    path: npz.path().into(),
                    array: if has_x {
                        "director".into()
                    } else {
                        "position".into()
                    },
                    hint: "; a dataset carries both `position` and `director` or neither".into(),
                });
            }
        };
        let mut frames = Vec::with_capacity(t);
        for i in 0..t {
            let strain = strain_at(&kappa, &nu, i);
            let posture = match &postures {
                Some((x, d)) => posture_at(x, d, i),
                None => integrate(&arm, &strain),
            };
            frames.push(StrainFrame {
                time: time[i],
                run: run[i],
                strain,
                posture,
            });
        }
        if postures.is_some() {
            check_consistent(&npz, &arm, &frames)?;
        }
        Ok(StrainDataset { arm, frames })
    }

    /// Imports PyElastica-layout frames: `position` `(T, 3, n+1)` or `(3, n+1)`, `director`
    /// `(T, 3, 3, n)` or `(3, 3, n)`, optional `time` (T) — e.g. a COBRA/COOMM callback file
    /// saved with `np.savez(**callback_params)`. The strains are computed exactly from each
    /// posture (`sigma`, `kappa` of a PyElastica callback belong to the last force
    /// evaluation, half a step earlier); a file with only `kappa` and `sigma` is integrated
    /// instead (`nu = sigma + e3`). All frames get run index `run`.
    ///
    /// # Errors
    /// [`IoError`] naming the array and the expected shape.
    pub fn import_pyelastica(path: &Path, arm: &Arm, run: i64) -> Result<StrainDataset, IoError> {
        let npz = NpzIn::open(path)?;
        let n = arm.elements();
        let lead = |a: ndarray::ArrayD<f64>, per_frame: usize| {
            if a.ndim() == per_frame {
                with_frame_axis(a)
            } else {
                a
            }
        };
        let mut ds = StrainDataset::new(arm.clone());
        if npz.has("position") && npz.has("director") {
            let x = lead(npz.f64("position", "")?, 2);
            let t = x.shape()[0];
            npz.expect_shape_finite("position", &x, &[t, 3, n + 1], "(T, 3, n+1)")?;
            let d = lead(npz.f64("director", "")?, 3);
            npz.expect_shape_finite("director", &d, &[t, 3, 3, n], "(T, 3, 3, n)")?;
            let time = import_time(&npz, t)?;
            for (i, &ti) in time.iter().enumerate() {
                ds.push_posture(ti, run, posture_at(&x, &d, i));
            }
        } else {
            let k = lead(
                npz.f64(
                    "kappa",
                    "; give `position` and `director`, or `kappa` and `sigma`",
                )?,
                2,
            );
            let t = k.shape()[0];
            npz.expect_shape_finite("kappa", &k, &[t, 3, n - 1], "(T, 3, n−1)")?;
            let mut s = lead(
                npz.f64(
                    "sigma",
                    "; give `position` and `director`, or `kappa` and `sigma`",
                )?,
                2,
            );
            npz.expect_shape_finite("sigma", &s, &[t, 3, n], "(T, 3, n)")?;
            s.index_axis_mut(ndarray::Axis(1), 2)
                .mapv_inplace(|v| v + 1.0);
            let time = import_time(&npz, t)?;
            for (i, &ti) in time.iter().enumerate() {
                ds.push_strain(ti, run, strain_at(&k, &s, i));
            }
        }
        Ok(ds)
    }
}

fn import_time(npz: &NpzIn, t: usize) -> Result<Vec<f64>, IoError> {
    if !npz.has("time") {
        return Ok((0..t).map(|i| i as f64).collect());
    }
    let time = npz.f64("time", "")?;
    let time = if time.ndim() == 0 {
        with_frame_axis(time)
    } else {
        time
    };
    npz.expect_shape("time", &time, &[t], "(T)")?;
    Ok(time.iter().copied().collect())
}

/// Writes the rod's constants: `rest_lengths`, `bend_matrix`, `shear_matrix`, `radius`, `arm`
/// (the members every dataset and reconstruction file carries, docs/conventions.md §6).
///
/// # Errors
/// [`IoError::Io`].
pub fn write_rod(out: &mut NpzOut, arm: &Arm) -> Result<(), IoError> {
    let n = arm.elements();
    out.f64("rest_lengths", &[n], arm.rest_lengths().to_vec())?;
    let diag = |v: &[fastrod_core::Vec3]| {
        let m = v.len();
        let mut d = vec![0.0; 9 * m];
        for (k, x) in v.iter().enumerate() {
            for a in 0..3 {
                d[(a * 3 + a) * m + k] = x[a];
            }
        }
        d
    };
    out.f64("bend_matrix", &[3, 3, n - 1], diag(arm.bend_stiffness()))?;
    out.f64("shear_matrix", &[3, 3, n], diag(arm.shear_stiffness()))?;
    out.f64("radius", &[n], arm.element_radius().to_vec())?;
    out.string("arm", &arm.to_json_string())
}

/// The arm of a file: the one given (checked against the embedded one) or the embedded one.
pub(crate) fn resolve_arm(npz: &NpzIn, given: Option<&Arm>) -> Result<Arm, IoError> {
    let embedded = if npz.has("arm") {
        let json = npz.string("arm", "")?;
        Some(Arm::from_json_str(&json).map_err(|source| IoError::Arm {
            path: npz.path().into(),
            source,
        })?)
    } else {
        None
    };
    match (given, embedded) {
        (Some(g), Some(e)) => match g.difference(&e) {
            None => Ok(g.clone()),
            Some(difference) => Err(IoError::ArmMismatch {
                path: npz.path().into(),
                arm: g.name().into(),
                difference: format!("{difference} (file: `{}`)", e.name()),
            }),
        },
        (Some(g), None) => Ok(g.clone()),
        (None, Some(e)) => Ok(e),
        (None, None) => Err(IoError::MissingArray {
            path: npz.path().into(),
            array: "arm".into(),
            hint: ARM_HINT.into(),
        }),
    }
}

/// The stored strains and postures must agree (to 1e-4 of the arm's length on the tip).
fn check_consistent(npz: &NpzIn, arm: &Arm, frames: &[StrainFrame]) -> Result<(), IoError> {
    let step = (frames.len() / 8).max(1);
    for (i, f) in frames.iter().enumerate().step_by(step) {
        let mut a = arm.spec().clone();
        let r0 = f.posture.lab_from_material[0];
        a.base = fastrod_core::arm::BaseSpec {
            position: f.posture.position[0],
            d1: r0.column(0),
            d3: r0.column(2),
        };
        let Ok(frame_arm) = Arm::from_spec(a) else {
            continue;
        };
        let p = integrate(&frame_arm, &f.strain);
        let gap = p.max_position_diff(&f.posture);
        if gap > 1e-4 * arm.length() {
            return Err(IoError::Invalid {
                path: npz.path().into(),
                message: format!(
                    "frame {i}: `kappa`/`nu` do not integrate to `position` (off by {gap:.3e} m); the strains are not those of the stored postures: recompute them from the postures (StrainDataset::import_pyelastica)"
                ),
            });
        }
    }
    Ok(())
}
