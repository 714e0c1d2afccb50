//! The reconstruction (docs/conventions.md §6): the output of `reconstruct`.

use std::path::Path;

use fastrod_core::{Arm, Posture, Strain};

use crate::IoError;
use crate::dataset::write_rod;
use crate::layout::{posture_at, push_directors, push_positions, push_vectors, strain_at};
use crate::npz::{NpzIn, NpzOut};

/// One reconstructed frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ReconstructedFrame {
    /// Node positions and element frames.
    pub posture: Posture,
    /// Strains.
    pub strain: Strain,
    /// Basis coefficients (empty for solvers without a basis).
    pub coefficients: Vec<f64>,
    /// `J` at the answer.
    pub objective: f64,
    /// `e = Φ/N_m` over the valid markers.
    pub error: f64,
    /// The normalised loss `J/(η·N_m)` over the valid markers.
    pub normalized_loss: f64,
    /// Wall time of this frame \[s\].
    pub latency_s: f64,
    /// Solver iterations (0 for the network alone).
    pub iterations: u32,
    /// Whether the solver stopped by a convergence test rather than its iteration cap
    /// (always for `nn`, and for `nn+lm`, whose refinement takes its few steps by design;
    /// `false` for flagged frames).
    pub converged: bool,
    /// Per marker, whether the outlier test rejected it in this frame (empty: none
    /// rejected).
    pub rejected: Vec<bool>,
    /// Whether the frame could not be reconstructed as asked (e.g. occluded markers for the
    /// network alone, or no valid marker): its posture is then the rest posture and its
    /// `J`, `error` are NaN.
    pub flagged: bool,
    /// Whether `nn+map`'s answer lay beyond its prior's `χ²` threshold, so that `nn+lm`
    /// served the frame (a posture outside the training motions; `false` for the other
    /// solvers).
    pub beyond_prior: bool,
    /// Whether the smoother served the frame: asked for (`--temporal smoother`), or by
    /// `nn+map` in a recording, for every frame of a take that has a frame beyond the prior
    /// (docs/estimation.md).
    pub smoothed: bool,
}

/// A reconstructed trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Reconstruction {
    /// The arm.
    pub arm: Arm,
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// The frames.
    pub frames: Vec<ReconstructedFrame>,
    /// Which solver made it (`nn`, `nn+lm`, …).
    pub solver: String,
}

impl Reconstruction {
    /// Writes `time`, `position`, `director`, `kappa`, `nu`, `coefficients`, `J`, `error`,
    /// `latency_s`, and the extras `iterations`, `converged`, `flagged`, `beyond_prior`,
    /// `smoothed`, `rejected (T, M)`,
    /// `normalized_loss`, `solver`, plus the rod (`rest_lengths`, …, `arm`).
    ///
    /// # Errors
    /// [`IoError::Io`].
    pub fn write_npz(&self, path: &Path) -> Result<(), IoError> {
        let n = self.arm.elements();
        let t = self.frames.len();
        let p = self.frames.first().map_or(0, |f| f.coefficients.len());
        let mut out = NpzOut::create(path, false)?;
        out.f64("time", &[t], self.time.clone())?;
        let (mut x, mut d, mut k, mut nu) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut c = Vec::with_capacity(t * p);
        for f in &self.frames {
            push_positions(&mut x, &f.posture);
            push_directors(&mut d, &f.posture);
            push_vectors(&mut k, &f.strain.kappa);
            push_vectors(&mut nu, &f.strain.nu);
            assert_eq!(
                f.coefficients.len(),
                p,
                "every frame has the same number of coefficients"
            );
            c.extend_from_slice(&f.coefficients);
        }
        out.f64("position", &[t, 3, n + 1], x)?;
        out.f64("director", &[t, 3, 3, n], d)?;
        out.f64("kappa", &[t, 3, n - 1], k)?;
        out.f64("nu", &[t, 3, n], nu)?;
        out.f64("coefficients", &[t, p], c)?;
        out.f64("J", &[t], self.frames.iter().map(|f| f.objective).collect())?;
        out.f64("error", &[t], self.frames.iter().map(|f| f.error).collect())?;
        out.f64(
            "latency_s",
            &[t],
            self.frames.iter().map(|f| f.latency_s).collect(),
        )?;
        out.i64(
            "iterations",
            &[t],
            self.frames
                .iter()
                .map(|f| i64::from(f.iterations))
                .collect(),
        )?;
        out.bool(
            "converged",
            &[t],
            self.frames.iter().map(|f| f.converged).collect(),
        )?;
        out.bool(
            "flagged",
            &[t],
            self.frames.iter().map(|f| f.flagged).collect(),
        )?;
        out.bool(
            "beyond_prior",
            &[t],
            self.frames.iter().map(|f| f.beyond_prior).collect(),
        )?;
        out.bool(
            "smoothed",
            &[t],
            self.frames.iter().map(|f| f.smoothed).collect(),
        )?;
        let m = self.arm.marker_count();
        let mut rejected = Vec::with_capacity(t * m);
        for f in &self.frames {
            if f.rejected.len() == m {
                rejected.extend_from_slice(&f.rejected);
            } else {
                rejected.extend(std::iter::repeat_n(false, m));
            }
        }
        out.bool("rejected", &[t, m], rejected)?;
        out.f64(
            "normalized_loss",
            &[t],
            self.frames.iter().map(|f| f.normalized_loss).collect(),
        )?;
        out.string("solver", &self.solver)?;
        write_rod(&mut out, &self.arm)?;
        out.finish()
    }

    /// Reads a reconstruction written by [`write_npz`](Self::write_npz).
    ///
    /// # Errors
    /// [`IoError`] naming the array.
    pub fn read_npz(path: &Path) -> Result<Reconstruction, IoError> {
        let npz = NpzIn::open(path)?;
        let arm = crate::dataset::resolve_arm(&npz, None)?;
        let n = arm.elements();
        let time = npz.f64("time", "")?;
        let t = time.len();
        let x = npz.f64("position", "")?;
        npz.expect_shape("position", &x, &[t, 3, n + 1], "(T, 3, n+1)")?;
        let d = npz.f64("director", "")?;
        npz.expect_shape("director", &d, &[t, 3, 3, n], "(T, 3, 3, n)")?;
        let k = npz.f64("kappa", "")?;
        npz.expect_shape("kappa", &k, &[t, 3, n - 1], "(T, 3, n−1)")?;
        let nu = npz.f64("nu", "")?;
        npz.expect_shape("nu", &nu, &[t, 3, n], "(T, 3, n)")?;
        let c = npz.f64("coefficients", "")?;
        let p = c.shape().get(1).copied().unwrap_or(0);
        npz.expect_shape("coefficients", &c, &[t, p], "(T, P)")?;
        let j = npz.f64("J", "")?;
        let e = npz.f64("error", "")?;
        let l = npz.f64("latency_s", "")?;
        for (name, a) in [("J", &j), ("error", &e), ("latency_s", &l)] {
            npz.expect_shape(name, a, &[t], "(T)")?;
        }
        let it = if npz.has("iterations") {
            let a = npz.i64("iterations", "")?;
            npz.expect_shape("iterations", &a, &[t], "(T)")?;
            Some(a)
        } else {
            None
        };
        let m = arm.marker_count();
        let rej = if npz.has("rejected") {
            let r = npz.bool("rejected", "")?;
            npz.expect_shape("rejected", &r, &[t, m], "(T, M)")?;
            Some(r)
        } else {
            None
        };
        // the per-frame flags, absent in files of earlier versions
        let flags = |name: &str| -> Result<Option<ndarray::ArrayD<bool>>, IoError> {
            if !npz.has(name) {
                return Ok(None);
            }
            let a = npz.bool(name, "")?;
            npz.expect_shape(name, &a, &[t], "(T)")?;
            Ok(Some(a))
        };
        let conv = flags("converged")?;
        let fl = flags("flagged")?;
        let beyond = flags("beyond_prior")?;
        let smoothed = flags("smoothed")?;
        // files without the array: J over all markers (what it is when none is occluded)
        let all_markers = arm.eta() * arm.marker_count() as f64;
        let nl = if npz.has("normalized_loss") {
            Some(npz.f64("normalized_loss", "")?)
        } else {
            None
        };
        let solver = if npz.has("solver") {
            npz.string("solver", "")?
        } else {
            String::new()
        };
        let frames = (0..t)
            .map(|i| ReconstructedFrame {
                beyond_prior: beyond.as_ref().is_some_and(|a| a[i]),
                smoothed: smoothed.as_ref().is_some_and(|a| a[i]),
                posture: posture_at(&x, &d, i),
                strain: strain_at(&k, &nu, i),
                coefficients: (0..p).map(|q| c[[i, q]]).collect(),
                objective: j[i],
                error: e[i],
                normalized_loss: nl.as_ref().map_or(j[i] / all_markers, |a| a[i]),
                latency_s: l[i],
                iterations: it.as_ref().map_or(0, |a| u32::try_from(a[i]).unwrap_or(0)),
                flagged: fl.as_ref().is_some_and(|a| a[i]),
                converged: conv.as_ref().is_none_or(|a| a[i]),
                rejected: rej
                    .as_ref()
                    .map_or_else(|| vec![false; m], |r| (0..m).map(|j| r[[i, j]]).collect()),
            })
            .collect();
        Ok(Reconstruction {
            arm,
            time: time.iter().copied().collect(),
            frames,
            solver,
        })
    }
}
