//! The JSON output of the plain transports (docs/live.md), written by hand for speed, is
//! serde_json's to the byte: a reconstructed frame, a flagged one (every marker occluded:
//! `J` is NaN, written `null`), one without a frame number, extreme values; and it parses
//! back to the same numbers.

mod common;

use std::time::Instant;

use common::cosine_curvature_basis;
use fastrod_core::{Arm, MarkerFrame, Vec3};
use fastrod_live::json::OutputEncoder;
use fastrod_live::transport::Published;
use fastrod_solve::{Basis, FrameResult, Reconstructor, ReconstructorOptions, SolverKind};
use serde::Serialize;

/// The schema of docs/live.md as serde_json writes it.
#[derive(Serialize)]
struct Reference<'a> {
    frame: Option<i64>,
    time: f64,
    latency_s: f64,
    solve_latency_s: f64,
    flagged: bool,
    beyond_prior: bool,
    #[serde(rename = "J")]
    objective: f64,
    error: f64,
    iterations: u32,
    dropped_before: u64,
    valid: &'a [bool],
    position: &'a [Vec3],
    kappa: &'a [Vec3],
    nu: &'a [Vec3],
    coefficients: &'a [f64],
}

fn reference(p: &Published<'_>, latency: f64) -> String {
    let r = p.result;
    serde_json::to_string(&Reference {
        frame: p.frame,
        time: p.time,
        latency_s: latency,
        solve_latency_s: r.latency.as_secs_f64(),
        flagged: r.flagged(),
        beyond_prior: r.beyond_prior,
        objective: r.objective(),
        error: r.error(),
        iterations: r.iterations,
        dropped_before: p.dropped_before,
        valid: &p.markers.valid,
        position: &r.posture.position,
        kappa: &r.strain.kappa,
        nu: &r.strain.nu,
        coefficients: &r.coefficients,
    })
    .unwrap()
}

/// The BR2 arm, an `lm` reconstructor in a two-function curvature basis, and the exact
/// markers of a bent posture.
fn bent_br2() -> (Arm, Reconstructor, MarkerFrame) {
    let arm = Arm::preset("br2").unwrap();
    let map = cosine_curvature_basis(&arm, 2);
    let r = Reconstructor::with_basis(
        Basis::new(&arm, &map).unwrap(),
        ReconstructorOptions::new(SolverKind::Lm),
    )
    .unwrap();
    let mut bent = arm.rest_strain().clone();
    for (i, k) in bent.kappa.iter_mut().enumerate() {
        *k = Vec3::new(3.0 + 0.01 * i as f64, -1.0 / 3.0, 0.0);
    }
    let frame = MarkerFrame::exact(&arm, &bent);
    (arm, r, frame)
}

/// `result` of `markers` as the live loop hands it to its sinks, received now.
fn published<'a>(
    result: &'a FrameResult,
    markers: &'a MarkerFrame,
    frame: Option<i64>,
    time: f64,
    dropped_before: u64,
) -> Published<'a> {
    Published {
        frame,
        time,
        stamp: (0, 0),
        received: Instant::now(),
        result,
        markers,
        dropped_before,
    }
}

#[test]
fn the_output_is_serde_jsons_to_the_byte() {
    let (arm, mut r, frame) = bent_br2();
    let n = arm.elements();
    let mut occluded = frame.clone();
    occluded.valid.fill(false);
    let mut encoder = OutputEncoder::default();
    let mut flagged = 0;
    for (markers, number, time, dropped) in [
        (&frame, Some(12), 0.12, 0),
        (&frame, None, 1e-300, u64::MAX),
        (&occluded, Some(-7), 123_456.789, 3),
    ] {
        let mut result = r.reconstruct(markers).unwrap().clone();
        // as `nn+map` flags a frame beyond its prior (the frame without a number here)
        result.beyond_prior = number.is_none();
        let p = published(&result, markers, number, time, dropped);
        let ours = String::from_utf8(encoder.encode(&p).to_vec()).unwrap();
        let v: serde_json::Value = serde_json::from_str(&ours).unwrap();
        // the latency is the encoder's own clock: the reference takes the value it wrote
        let latency = v["latency_s"].as_f64().unwrap();
        assert!(latency >= 0.0);
        assert_eq!(ours, reference(&p, latency));
        assert_eq!(v["flagged"], result.flagged());
        assert_eq!(v["beyond_prior"], result.beyond_prior);
        // numbers read back exactly, NaN as null
        let back = |x: f64| x.is_finite().then_some(x);
        assert_eq!(
            v["position"][n][2].as_f64(),
            back(result.posture.position[n][2])
        );
        assert_eq!(v["coefficients"][3].as_f64(), back(result.coefficients[3]));
        if result.flagged() {
            flagged += 1;
            assert!(v["J"].is_null());
        }
    }
    assert_eq!(flagged, 1, "the occluded frame is flagged");
    // the line form: the document and one newline
    let result = r.reconstruct(&frame).unwrap().clone();
    let p = published(&result, &frame, Some(1), 0.0, 0);
    let line = encoder.encode_line(&p).to_vec();
    assert_eq!(line.last(), Some(&b'\n'));
    assert_eq!(line.iter().filter(|b| **b == b'\n').count(), 1);
    serde_json::from_slice::<serde_json::Value>(&line).unwrap();
}

/// The binary output (`?format=binary`, docs/live.md §7.2) carries what the JSON line
/// carries, every number bit for bit (NaN included); every cut of
/// it is refused.
#[test]
fn the_binary_output_holds_the_json_outputs_numbers_bit_for_bit() {
    use fastrod_live::binary::{BinaryEncoder, decode_output};
    let (arm, mut r, frame) = bent_br2();
    let mut occluded = frame.clone();
    occluded.valid.fill(false);
    let mut partly = frame.clone();
    partly.valid[1] = false;
    let mut json = OutputEncoder::default();
    let mut binary = BinaryEncoder::default();
    let bits = |v: &[Vec3]| -> Vec<u64> { v.iter().flat_map(|x| x.0.map(f64::to_bits)).collect() };
    for (markers, number, time, dropped) in [
        (&frame, Some(12), 0.12, 0),
        (&partly, None, 1e-300, u64::MAX),
        (&occluded, Some(-7), 123_456.789, 3),
    ] {
        let mut result = r.reconstruct(markers).unwrap().clone();
        // as `nn+map` flags a frame beyond its prior (the frame without a number here)
        result.beyond_prior = number.is_none();
        let p = published(&result, markers, number, time, dropped);
        let bytes = binary.encode(&p).to_vec();
        let o = decode_output(&bytes).unwrap();
        let v: serde_json::Value = serde_json::from_slice(json.encode(&p)).unwrap();
        assert_eq!(o.frame, number);
        assert_eq!(v["frame"].as_i64(), number);
        assert_eq!(o.time.to_bits(), time.to_bits());
        assert_eq!(o.dropped_before, dropped);
        assert_eq!(o.flagged, result.flagged());
        assert_eq!(o.beyond_prior, result.beyond_prior);
        assert_eq!(v["beyond_prior"], o.beyond_prior);
        assert_eq!(o.iterations, result.iterations);
        assert_eq!(o.objective.to_bits(), result.objective().to_bits());
        assert_eq!(o.error.to_bits(), result.error().to_bits());
        assert_eq!(
            o.solve_latency_s.to_bits(),
            result.latency.as_secs_f64().to_bits()
        );
        assert!(o.latency_s >= 0.0);
        assert_eq!(o.valid, markers.valid);
        assert_eq!(bits(&o.position), bits(&result.posture.position));
        assert_eq!(bits(&o.kappa), bits(&result.strain.kappa));
        assert_eq!(bits(&o.nu), bits(&result.strain.nu));
        let c: Vec<u64> = o.coefficients.iter().map(|c| c.to_bits()).collect();
        let want: Vec<u64> = result.coefficients.iter().map(|c| c.to_bits()).collect();
        assert_eq!(c, want);
        // the JSON line's numbers are the same (NaN as null)
        let back = |x: f64| x.is_finite().then_some(x);
        for (j, x) in o.position.iter().enumerate() {
            assert_eq!(v["position"][j][1].as_f64(), back(x[1]));
        }
        assert_eq!(v["J"].as_f64(), back(o.objective));
        // 96 header bytes, 3 marker flags padded to 8, the arrays
        let n = arm.elements();
        let floats = 3 * ((n + 1) + (n - 1) + n) + result.coefficients.len();
        assert_eq!(bytes.len(), 96 + 8 + 8 * floats);
        for cut in [0, 4, 50, 95, 96, 103, 104, bytes.len() - 1] {
            assert!(decode_output(&bytes[..cut]).is_err(), "cut at {cut}");
        }
    }
}
