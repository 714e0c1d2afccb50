//! The outlier test: a frame with one wild marker (1 m off, or 1e6 m) is reconstructed
//! from the other markers, exactly as if that marker were occluded, and the marker is
//! reported as rejected; noisy frames lose no marker; turned off, the wild marker wrecks
//! the frame.

mod common;

use std::sync::Arc;

use common::*;
use fastrod_core::{Arm, Vec3};
use fastrod_io::MarkerRecording;
use fastrod_solve::{
    Inputs, MarkerStatus, ReconstructOptions, Reconstructor, ReconstructorOptions, SolverKind,
    reconstruct,
};

fn with_wild_marker(rec: &MarkerRecording, t: usize, m: usize, offset: Vec3) -> MarkerRecording {
    let mut r = rec.clone();
    r.frames[t].position[m] += offset;
    r
}

#[test]
fn a_wild_marker_is_rejected_and_the_frame_solved_from_the_others() {
    let model = Arc::new(br2_model());
    let rec = br2_held_out(1, 20, 31);
    let wild = with_wild_marker(&rec, 7, 1, Vec3::new(1.0, 0.0, 0.0));
    let mut occluded = rec.clone();
    occluded.frames[7].valid[1] = false;
    let inputs = Inputs::with_guess(model);
    for solver in [SolverKind::NnLm, SolverKind::Lm, SolverKind::LmFull] {
        let options = ReconstructOptions::new(solver);
        let a = reconstruct(&inputs, &wild, &options).unwrap();
        let b = reconstruct(&inputs, &occluded, &options).unwrap();
        let (fa, fb) = (&a.reconstruction.frames, &b.reconstruction.frames);
        assert_eq!(fa[7].rejected, [false, true, false], "{solver}");
        assert!(!fa[7].flagged, "{solver}");
        for t in (0..20).filter(|&t| t != 7) {
            assert!(
                fa[t].rejected.iter().all(|r| !r),
                "{solver}: frame {t} lost a marker"
            );
        }
        // as if the marker were occluded, frame 7 and every frame after it
        for t in 0..20 {
            let d = fa[t]
                .posture
                .position
                .iter()
                .zip(&fb[t].posture.position)
                .map(|(x, y)| (*x - *y).norm())
                .fold(0.0, f64::max);
            assert!(
                d < 1e-12,
                "{solver} frame {t}: {d:e} m from the occluded answer"
            );
        }
        assert_eq!(a.summary.rejected_markers, 1);
        assert!(
            a.summary
                .report()
                .contains("outlier test: 1 markers rejected in 1 frames")
        );
        let truth = a.summary.truth.unwrap();
        assert!(
            truth.centreline.max < 0.02,
            "{solver}: {:?}",
            truth.centreline
        );
    }
}

#[test]
fn without_the_test_the_wild_marker_wrecks_the_frame() {
    let arm = Arm::preset("br2").unwrap();
    let rec = br2_held_out(1, 8, 32);
    let wild = with_wild_marker(&rec, 3, 2, Vec3::new(1e6, 0.0, 0.0));
    let options = ReconstructorOptions::new(SolverKind::LmFull);
    let mut on = Reconstructor::with_arm(arm.clone(), options.clone()).unwrap();
    let mut off = Reconstructor::with_arm(arm, options.with_outliers(None)).unwrap();
    let truth = wild.truth.as_ref().unwrap();
    for (t, f) in wild.frames.iter().enumerate() {
        let r = on.reconstruct(f).unwrap();
        let tip_on = (r.posture.tip() - truth[t].posture.tip()).norm();
        let kappa = r
            .strain
            .kappa
            .iter()
            .map(|k| k.max_abs())
            .fold(0.0, f64::max);
        assert!(kappa < 100.0, "frame {t}: κ up to {kappa:e} 1/m");
        if t == 3 {
            assert_eq!(r.rejected(), 1);
            assert_eq!(r.markers[2], MarkerStatus::Rejected);
            assert!(
                r.marker_misfit[2] > 1e12,
                "the rejected marker's misfit is reported"
            );
        } else {
            assert_eq!(r.rejected(), 0);
        }
        let r = off.reconstruct(f).unwrap();
        if t == 3 {
            let tip_off = (r.posture.tip() - truth[t].posture.tip()).norm();
            assert!(
                tip_off > 5.0 * tip_on && tip_off > 0.1,
                "the wild marker bends the arm away: tip error {tip_off} m without the test, {tip_on} m with it"
            );
        }
    }
}

#[test]
fn the_map_refinement_and_its_filter_reject_a_wild_marker_as_if_occluded() {
    let model = Arc::new(br2_model());
    let rec = br2_held_out(1, 20, 33);
    let wild = with_wild_marker(&rec, 7, 1, Vec3::new(1.0, 0.0, 0.0));
    let mut occluded = rec.clone();
    occluded.frames[7].valid[1] = false;
    let inputs = Inputs::with_guess(model);
    for filter in [false, true] {
        let temporal = if filter {
            fastrod_solve::Temporal::Filter
        } else {
            fastrod_solve::Temporal::None
        };
        let options = map_tracking_options(9, temporal);
        let a = reconstruct(&inputs, &wild, &options).unwrap();
        let b = reconstruct(&inputs, &occluded, &options).unwrap();
        let (fa, fb) = (&a.reconstruction.frames, &b.reconstruction.frames);
        assert_eq!(fa[7].rejected, [false, true, false], "filter {filter}");
        for t in (0..20).filter(|&t| t != 7) {
            assert!(
                fa[t].rejected.iter().all(|r| !r),
                "filter {filter}: frame {t} lost a marker"
            );
        }
        // as if the marker were occluded, frame 7 and every frame after it: the second
        // solve starts from the same memory and the filter is updated once
        for t in 0..20 {
            let d = fa[t]
                .coefficients
                .iter()
                .zip(&fb[t].coefficients)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(
                d < 1e-12,
                "filter {filter} frame {t}: coefficients {d:e} from the occluded answer"
            );
        }
        assert_eq!(a.summary.rejected_markers, 1);
        let truth = a.summary.truth.unwrap();
        assert!(
            truth.centreline.max < 0.02,
            "filter {filter}: {:?}",
            truth.centreline
        );
    }
}
