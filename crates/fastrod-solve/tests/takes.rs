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

#[test]
fn a_clock_going_back_starts_a_new_track() {
    let model = Arc::new(br2_model());
    // two runs of 20 frames, each from its own rest posture; the second take's clock
    // starts again at the first take's start
    let rec = br2_held_out(2, 20, 41);
    assert_eq!(rec.len(), 40);
    let (a, b) = (rec.frames_in(0..20), rec.frames_in(20..40));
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

/// `nn+map` on a recording: a take with frames beyond the prior is served by the smoother
/// over that take (the default), with every frame flagged `smoothed`; frame by frame
/// (`smooth_beyond_prior: false`) those frames keep nn+lm's answers; with the model's own
/// prior no frame is beyond it and nothing is smoothed.
#[test]
fn takes_beyond_the_prior_are_served_by_the_smoother() {
    let model = Arc::new(br2_model());
    let rec = br2_held_out(2, 20, 43);
    let mut takes = rec.clone();
    takes.time = rec.time[..20]
        .iter()
        .chain(&rec.time[..20])
        .copied()
        .collect();
    let stored = model.prior().expect("the model's prior");
    let p = stored.mean.len();
    // the prior moved 10 standard deviations along every other coefficient: every
    // held-out frame lies beyond it
    let moved = moved_prior_mean(stored, 10.0);
    let inputs = Inputs::with_guess(model.clone());
    let with_prior = |mean: &[f64], temporal: Temporal| {
        let mut o = map_tracking_options(p, temporal);
        o.frame = o
            .frame
            .with_noise(Some(model.noise()))
            .with_prior(Some(Arc::new(
                fastrod_solve::CoefficientPrior::new(mean.to_vec(), stored.covariance.clone())
                    .unwrap(),
            )));
        // the process noise without the filter: what the smoother of the takes uses
        let tracked = map_tracking_options(p, Temporal::Filter);
        o.frame.filter = tracked.frame.filter;
        o
    };
    let served = reconstruct(&inputs, &takes, &with_prior(&moved, Temporal::None)).unwrap();
    let frames = &served.reconstruction.frames;
    assert_eq!(
        served.summary.beyond_prior, 40,
        "every frame beyond the moved prior"
    );
    assert_eq!(served.summary.smoothed, 40);
    assert!(frames.iter().all(|f| f.smoothed && f.beyond_prior));
    assert!(
        served.reconstruction.solver.contains("smoother"),
        "{}",
        served.reconstruction.solver
    );
    // each take as the smoother serves it alone
    for take in [0..20, 20..40] {
        let mut alone = takes.frames_in(take.clone());
        alone.time = rec.time[..20].to_vec();
        let s = reconstruct(&inputs, &alone, &with_prior(&moved, Temporal::Smoother)).unwrap();
        for (t, f) in take.zip(&s.reconstruction.frames) {
            assert!(
                frames[t].coefficients == f.coefficients && frames[t].posture == f.posture,
                "frame {t}: not the smoother's answer for the take alone"
            );
        }
    }
    // frame by frame: nn+lm's answers, nothing smoothed
    let mut by_frame = with_prior(&moved, Temporal::None);
    by_frame.recording.smooth_beyond_prior = false;
    let lm = reconstruct(&inputs, &takes, &by_frame).unwrap();
    assert_eq!(lm.summary.beyond_prior, 40);
    assert_eq!(lm.summary.smoothed, 0);
    let moved_by = |a: &[fastrod_io::ReconstructedFrame], b: &[fastrod_io::ReconstructedFrame]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x.posture.tip() - y.posture.tip()).norm())
            .fold(0.0, f64::max)
    };
    assert!(moved_by(frames, &lm.reconstruction.frames) > 1e-4);
    // the model's own prior: nothing beyond it, nothing smoothed
    let own = reconstruct(&inputs, &takes, &with_prior(&stored.mean, Temporal::None)).unwrap();
    assert_eq!((own.summary.beyond_prior, own.summary.smoothed), (0, 0));
    let mut own_by_frame = with_prior(&stored.mean, Temporal::None);
    own_by_frame.recording.smooth_beyond_prior = false;
    let own_lm = reconstruct(&inputs, &takes, &own_by_frame).unwrap();
    for (t, (a, b)) in own
        .reconstruction
        .frames
        .iter()
        .zip(&own_lm.reconstruction.frames)
        .enumerate()
    {
        assert!(
            a.coefficients == b.coefficients && a.posture == b.posture && !a.smoothed,
            "frame {t}: the own prior's answers change"
        );
    }
}
