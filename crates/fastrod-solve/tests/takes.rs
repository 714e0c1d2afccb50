//! A recording made of several takes, its clock starting again at each: the temporal filter
//! and the smoother treat every take as its own track, so the concatenation gets the answers
//! each take gets alone (the octopus demo's recordings are made so, one reach after
//! another). Before, the clock going back was a motion of `Δt = 0` from the last frame of
//! the take before: it pulled the start of each take toward the end of the one before, and
//! the smoother pulled the end toward the next start.

mod common;

use std::sync::Arc;

use common::*;
use fastrod_io::MarkerRecording;
use fastrod_solve::{Inputs, Temporal, reconstruct};

/// Frames `range` of `rec`, as a recording of their own.
fn part(rec: &MarkerRecording, range: std::ops::Range<usize>) -> MarkerRecording {
    MarkerRecording {
        arm: rec.arm.clone(),
        time: rec.time[range.clone()].to_vec(),
        marker_s: rec.marker_s.clone(),
        frames: rec.frames[range.clone()].to_vec(),
        truth: rec.truth.as_ref().map(|t| t[range].to_vec()),
        input: rec.input.clone(),
    }
}

#[test]
fn a_clock_going_back_starts_a_new_track() {
    let model = Arc::new(br2_model());
    // two runs of 20 frames, each from its own rest posture; the second take's clock
    // starts again at the first take's start
    let rec = br2_held_out(2, 20, 41);
    assert_eq!(rec.len(), 40);
    let (a, b) = (part(&rec, 0..20), part(&rec, 20..40));
    let mut takes = rec.clone();
    takes.time = a.time.iter().chain(&a.time).copied().collect();
    let b = MarkerRecording {
        time: a.time.clone(),
        ..b
    };
    assert!(takes.time[20] < takes.time[19], "the clock goes back");
    let inputs = Inputs::with_guess(model);
    for temporal in [Temporal::Filter, Temporal::Smoother] {
        let options = map_tracking_options(9, temporal);
        let whole = reconstruct(&inputs, &takes, &options).unwrap();
        let alone: Vec<_> = [&a, &b]
            .map(|r| reconstruct(&inputs, r, &options).unwrap())
            .into_iter()
            .flat_map(|o| o.reconstruction.frames)
            .collect();
        let frames = &whole.reconstruction.frames;
        assert_eq!(frames.len(), alone.len());
        for (t, (w, s)) in frames.iter().zip(&alone).enumerate() {
            for (x, y) in w.coefficients.iter().zip(&s.coefficients) {
                assert!(
                    (x - y).abs() <= 1e-12 * (1.0 + y.abs()),
                    "{temporal:?}, frame {t}: {:?} in the recording of two takes, {:?} alone",
                    w.coefficients,
                    s.coefficients
                );
            }
        }
        // the start of the second take is not pulled toward the end of the first: its
        // answers differ from those of the same frames at a clock running on
        let mut running = takes.clone();
        running.time = (0..40)
            .map(|i| i as f64 * (a.time[1] - a.time[0]))
            .collect();
        let joined = reconstruct(&inputs, &running, &options).unwrap();
        let moved = (0..40)
            .map(|t| {
                let (x, y) = (
                    &joined.reconstruction.frames[t].coefficients,
                    &frames[t].coefficients,
                );
                x.iter()
                    .zip(y)
                    .map(|(u, v)| (u - v).abs())
                    .fold(0.0, f64::max)
            })
            .collect::<Vec<f64>>();
        assert!(
            moved[20] > 1e-3,
            "{temporal:?}: the second take's first frame is linked to the first take ({:e})",
            moved[20]
        );
    }
}
