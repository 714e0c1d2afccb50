//! A BR2 trajectory for the viewer's tests: bending and twisting that change smoothly over
//! time, its noisy markers with ground truth, and an estimate that is off by a known strain
//! (its `J` and `e` evaluated exactly against the markers).
#![allow(dead_code)] // each test file uses its own part

use fastrod_core::{Arm, MarkerNoise, Objective, Strain, Vec3, Workspace, integrate};
use fastrod_io::{MarkerRecording, ReconstructedFrame, Reconstruction, StrainDataset};

/// The BR2 arm with `elements` elements.
pub fn br2(elements: usize) -> Arm {
    let mut spec = Arm::preset("br2").unwrap().spec().clone();
    spec.elements = elements;
    Arm::from_spec(spec).unwrap()
}

/// The true strains at time `t`: a bend that swings about two axes and a twist.
pub fn strain_at(arm: &Arm, t: f64) -> Strain {
    let mut s = arm.rest_strain().clone();
    let n = s.kappa.len() as f64;
    for (i, k) in s.kappa.iter_mut().enumerate() {
        let u = i as f64 / n;
        *k = Vec3::new(
            6.0 * (0.9 * t).sin() * (1.0 - 0.5 * u),
            9.0 * (0.5 * t).sin().powi(2) * (1.0 - u),
            3.0 * (0.7 * t).cos() * u,
        );
    }
    s
}

/// `frames` frames at `rate` Hz: the dataset, its recording (noise 1 % of L, 0.01 rad) and
/// an estimate whose `κ2` is `offset` too large everywhere.
pub fn trajectory(
    arm: &Arm,
    frames: usize,
    rate: f64,
    offset: f64,
) -> (StrainDataset, MarkerRecording, Reconstruction) {
    let mut ds = StrainDataset::new(arm.clone());
    for f in 0..frames {
        let t = f as f64 / rate;
        ds.push_strain(t, 0, strain_at(arm, t));
    }
    let noise = MarkerNoise {
        position: 0.01,
        angle: 0.01,
    };
    let rec = MarkerRecording::from_dataset(&ds, &noise, 7);
    let objective = Objective::new(arm);
    let mut ws = Workspace::new(arm);
    let est = ds
        .frames
        .iter()
        .zip(&rec.frames)
        .map(|(f, markers)| {
            let mut s = f.strain.clone();
            for k in &mut s.kappa {
                k[1] += offset;
            }
            let posture = integrate(arm, &s);
            let terms = objective.value_at_posture(arm, &s, &posture, markers, &mut ws);
            ReconstructedFrame {
                beyond_prior: false,
                smoothed: false,
                posture,
                strain: s,
                coefficients: vec![],
                objective: terms.value,
                error: terms.error(),
                normalized_loss: terms.normalized_loss(),
                latency_s: 1e-5,
                iterations: 0,
                flagged: false,
                converged: true,
                rejected: Vec::new(),
            }
        })
        .collect();
    let reconstruction = Reconstruction {
        arm: arm.clone(),
        time: ds.frames.iter().map(|f| f.time).collect(),
        frames: est,
        solver: "offset".into(),
    };
    (ds, rec, reconstruction)
}

/// Decodes a PNG into (width, height, RGBA8 pixels).
pub fn read_png(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    let rgba = match info.color_type {
        png::ColorType::Rgba => buf,
        png::ColorType::Rgb => buf
            .chunks(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect(),
        other => panic!("unexpected PNG colour type {other:?}"),
    };
    (info.width, info.height, rgba)
}

/// Pixels whose colour differs from the image's most common colour (the background) by more
/// than `tolerance` in some channel, and the number of distinct colours among them.
pub fn drawn_pixels(rgba: &[u8], tolerance: u8) -> (usize, usize) {
    let mut counts = std::collections::HashMap::new();
    for p in rgba.chunks(4) {
        *counts.entry([p[0], p[1], p[2]]).or_insert(0usize) += 1;
    }
    let background = counts
        .iter()
        .max_by_key(|(_, c)| **c)
        .map(|(k, _)| *k)
        .unwrap();
    let mut distinct = std::collections::HashSet::new();
    let drawn = rgba
        .chunks(4)
        .filter(|p| (0..3).any(|c| p[c].abs_diff(background[c]) > tolerance))
        .inspect(|p| {
            distinct.insert([p[0], p[1], p[2]]);
        })
        .count();
    (drawn, distinct.len())
}

/// Pixels that differ between two images of one size by more than `tolerance`.
pub fn changed_pixels(a: &[u8], b: &[u8], tolerance: u8) -> usize {
    assert_eq!(a.len(), b.len(), "images of one size");
    a.chunks(4)
        .zip(b.chunks(4))
        .filter(|(p, q)| (0..3).any(|c| p[c].abs_diff(q[c]) > tolerance))
        .count()
}
