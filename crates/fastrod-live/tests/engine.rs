//! The live loop in one process, fed by a source of prepared messages: the marker map's
//! registrations (given, a tracked base body) and the calibration from the first frames at
//! rest put the markers exactly where the arm's base frame has them.

use std::collections::VecDeque;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

mod common;

use common::cosine_curvature_basis;
use fastrod_core::{Arm, MarkerFrame, Pose, Vec3, so3};
use fastrod_io::{MarkerMap, Registration};
use fastrod_live::transport::{Published, Receipt, Sink, Source, TransportError};
use fastrod_live::{LiveEngine, LiveOptions, Message, Reading, stream_names};
use fastrod_solve::{Basis, Reconstructor, ReconstructorOptions, SolverKind};

/// Messages handed out one by one, then the end of the stream.
struct Prepared(VecDeque<Message>);

impl Source for Prepared {
    fn receive(&mut self, _: Duration, into: &mut Message) -> Result<Receipt, TransportError> {
        match self.0.pop_front() {
            Some(m) => {
                *into = m;
                Ok(Receipt::Message(Instant::now()))
            }
            None => Ok(Receipt::Closed),
        }
    }
    fn describe(&self) -> String {
        "prepared messages".into()
    }
}

/// Keeps the marker poses of every published frame.
struct Keep(std::rc::Rc<std::cell::RefCell<Vec<MarkerFrame>>>);

impl Sink for Keep {
    fn publish(&mut self, p: &Published<'_>) -> Result<(), TransportError> {
        self.0.borrow_mut().push(p.markers.clone());
        Ok(())
    }
    fn describe(&self) -> String {
        "memory".into()
    }
}

fn reconstructor(arm: &Arm) -> Reconstructor {
    let map = cosine_curvature_basis(arm, 2);
    Reconstructor::with_basis(
        Basis::new(arm, &map).unwrap(),
        ReconstructorOptions::new(SolverKind::Lm),
    )
    .unwrap()
}

/// Base-frame marker frames: `rest` at rest, then bent ones.
fn frames(arm: &Arm, rest: usize, bent: usize) -> Vec<MarkerFrame> {
    let mut out = vec![MarkerFrame::exact(arm, arm.rest_strain()); rest];
    for k in 0..bent {
        let mut s = arm.rest_strain().clone();
        for x in &mut s.kappa {
            *x = Vec3::new(0.2 * k as f64, 3.0, -1.0);
        }
        out.push(MarkerFrame::exact(arm, &s));
    }
    out
}

/// Whole-frame messages of `frames` seen in the world, plus `body` as an extra marker.
fn messages(
    frames: &[MarkerFrame],
    world_from_base: &Pose,
    body: Option<&Pose>,
) -> VecDeque<Message> {
    frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let mut readings: Vec<Reading> = (0..f.len())
                .map(|m| Reading {
                    marker: m,
                    pose: Some(world_from_base.compose(&Pose {
                        lab_from_material: f.lab_from_material[m],
                        position: f.position[m],
                    })),
                })
                .collect();
            if let Some(b) = body {
                readings.push(Reading {
                    marker: f.len(),
                    pose: Some(*b),
                });
            }
            Message {
                frame: Some(k as i64),
                time: Some(k as f64 * 0.01),
                stamp: None,
                whole_frame: true,
                readings,
                unknown: vec![],
            }
        })
        .collect()
}

fn run(
    arm: &Arm,
    mut options: LiveOptions,
    input: VecDeque<Message>,
) -> (Vec<MarkerFrame>, MarkerMap) {
    // the messages come all at once: serve every frame
    options.assembly.max_lag = Duration::from_secs(60);
    let kept = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
    let mut engine = LiveEngine::new(
        reconstructor(arm),
        vec![Box::new(Keep(kept.clone()))],
        None,
        options,
    )
    .unwrap();
    let stop = AtomicBool::new(false);
    engine
        .run(&mut Prepared(input), &stop, &mut |_| {})
        .unwrap();
    let map = engine.map().clone();
    let (stats, _) = engine.finish().unwrap();
    assert_eq!(stats.failed, 0);
    let out = kept.borrow().clone();
    (out, map)
}

fn assert_close(got: &[MarkerFrame], want: &[MarkerFrame], tol: f64) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        for m in 0..g.len() {
            assert!(g.valid[m]);
            assert!(
                (g.position[m] - w.position[m]).norm() < tol,
                "{:e}",
                (g.position[m] - w.position[m]).norm()
            );
            assert!((g.lab_from_material[m] - w.lab_from_material[m]).max_abs() < tol);
        }
    }
}

fn world() -> Pose {
    Pose {
        lab_from_material: so3::exp(Vec3::new(0.4, -1.1, 2.2)),
        position: Vec3::new(1.2, -0.4, 0.9),
    }
}

#[test]
fn a_given_registration_and_a_tracked_base_body() {
    let arm = Arm::preset("br2").unwrap();
    let names: Vec<String> = ["ring1", "ring2", "tip"].map(String::from).to_vec();
    let f = frames(&arm, 0, 20);
    // given
    let map = MarkerMap::for_arm(&arm, &names, world().inverse());
    let options = LiveOptions {
        filter: None,
        map: Some(map),
        ..LiveOptions::default()
    };
    let (got, _) = run(&arm, options, messages(&f, &world(), None));
    assert_close(&got, &f, 1e-12);
    // a tracked base body, mounted 5 cm off the base
    let body_from_base = Pose {
        lab_from_material: so3::exp(Vec3::new(0.0, 0.0, 0.7)),
        position: Vec3::new(0.0, 0.0, 0.05),
    };
    let mut map = MarkerMap::for_arm(&arm, &names, Pose::IDENTITY);
    map.registration = Registration::RigidBody {
        name: "base".into(),
        body_from_base,
    };
    assert_eq!(
        stream_names(&map).names(),
        ["ring1", "ring2", "tip", "base"]
    );
    let world_from_body = world().compose(&body_from_base.inverse());
    let options = LiveOptions {
        filter: None,
        map: Some(map),
        ..LiveOptions::default()
    };
    let (got, _) = run(
        &arm,
        options,
        messages(&f, &world(), Some(&world_from_body)),
    );
    assert_close(&got, &f, 1e-12);
}

#[test]
fn calibration_from_the_first_frames_at_rest() {
    let arm = Arm::preset("br2").unwrap();
    let f = frames(&arm, 30, 20);
    // no map: the registration and the offsets come from the first 25 frames
    let options = LiveOptions {
        filter: None,
        calibrate_rest: 25,
        ..LiveOptions::default()
    };
    let (got, map) = run(&arm, options, messages(&f, &world(), None));
    assert_close(&got, &f[25..], 1e-9);
    let Registration::Given { base_from_world } = map.registration else {
        panic!("calibrated");
    };
    let w = base_from_world.inverse();
    assert!((w.position - world().position).norm() < 1e-9);
    assert!(so3::distance(&w.lab_from_material, &world().lab_from_material) < 1e-9);
    let c = map.calibration.unwrap();
    assert_eq!(c.frames, 25);
    assert!(c.fitted_world && c.position_rms_m < 1e-9);
    // a map whose [world] awaits calibration is refused without --calibrate-rest
    let mut rest = MarkerMap::for_arm(&arm, &MarkerMap::default_names(3), Pose::IDENTITY);
    rest.registration = Registration::Rest;
    let options = LiveOptions {
        map: Some(rest),
        ..LiveOptions::default()
    };
    let err = LiveEngine::new(reconstructor(&arm), vec![], None, options)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("--calibrate-rest"), "{err}");
}
