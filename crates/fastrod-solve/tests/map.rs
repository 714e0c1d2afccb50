//! The MAP refinement: its gradient, Gauss–Newton matrix and residual Jacobian against
//! finite differences, `V = ½|r|²`, and on held-out BR2 frames at the reference noise the
//! refined answer no worse on average than the network's; bad settings refused.

mod common;

use common::*;
use fastrod_core::{Arm, MarkerNoise, Workspace};
use fastrod_solve::{
    Basis, CoefficientPrior, Inputs, MapNormalEquations, MapObjective, Reconstructor,
    ReconstructorOptions, SolverKind,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// A BR2 frame with noise, a cosine basis (p = 9), a point `c` and an SPD prior.
struct Case {
    objective: MapObjective,
    frame: fastrod_core::MarkerFrame,
    c: Vec<f64>,
    prior: CoefficientPrior,
    ws: Workspace,
}

fn case(seed: u64) -> Case {
    let arm = Arm::preset("br2").unwrap();
    let map = cosine_basis(&arm, 3);
    let basis = Basis::new(&arm, &map).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let truth = basis_coefficients(&map, &mut rng, 1.0);
    let strain = {
        let mut s = arm.rest_strain().clone();
        map.apply_into(&truth, &mut s);
        s
    };
    let frame = noisy_frame(&arm, &strain, (0.02, 0.02), &mut rng);
    let p = map.parameters();
    let c: Vec<f64> = truth
        .iter()
        .map(|v| v + 0.1 * rng.random::<f64>())
        .collect();
    // an SPD covariance A Aᵀ + I/2
    let a: Vec<f64> = (0..p * p).map(|_| rng.random::<f64>() - 0.5).collect();
    let mut cov = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..p {
            cov[i * p + j] = (0..p).map(|k| a[i * p + k] * a[j * p + k]).sum::<f64>()
                + if i == j { 0.5 } else { 0.0 };
        }
    }
    let mean: Vec<f64> = (0..p).map(|_| rng.random::<f64>() - 0.5).collect();
    let prior = CoefficientPrior::new(mean, cov).unwrap();
    let objective = MapObjective::new(
        &basis,
        MarkerNoise {
            position: 0.02,
            angle: 0.02,
        },
    )
    .unwrap();
    Case {
        objective,
        frame,
        c,
        prior,
        ws: Workspace::new(&arm),
    }
}

impl Case {
    fn v(&mut self, c: &[f64]) -> f64 {
        let (mu, lam) = (self.prior.mean().to_vec(), self.prior.precision().to_vec());
        self.objective
            .value(c, &mu, &lam, &self.frame, &mut self.ws)
            .1
    }

    fn residuals(&mut self, c: &[f64]) -> Vec<f64> {
        let mut r = Vec::new();
        let (mu, l) = (
            self.prior.mean().to_vec(),
            self.prior.precision_factor().to_vec(),
        );
        self.objective
            .residuals(c, &mu, &l, &self.frame, &mut self.ws, &mut r);
        r
    }
}

#[test]
fn gradient_and_jacobian_match_finite_differences() {
    for seed in 0..3 {
        let mut k = case(seed);
        let c = k.c.clone();
        let p = c.len();
        let v = k.v(&c);
        let mut ne = MapNormalEquations::new(3, p);
        let (mu, lam) = (k.prior.mean().to_vec(), k.prior.precision().to_vec());
        k.objective
            .linearise(&c, &mu, &lam, &k.frame, &mut k.ws, &mut ne);
        // V = ½|r|²
        let r = k.residuals(&c);
        let half: f64 = 0.5 * r.iter().map(|x| x * x).sum::<f64>();
        assert!((half / v - 1.0).abs() < 1e-12, "V {v} vs ½|r|² {half}");
        // the gradient against central differences of V
        let h = 1e-6;
        for j in 0..p {
            let (mut a, mut b) = (c.clone(), c.clone());
            a[j] += h;
            b[j] -= h;
            let fd = (k.v(&a) - k.v(&b)) / (2.0 * h);
            let g = ne.gradient[j];
            assert!(
                (fd - g).abs() <= 1e-6 * g.abs().max(1.0) + 1e-5 * v.max(1.0) * h.sqrt(),
                "seed {seed}: ∂V/∂c_{j} = {g}, finite difference {fd}"
            );
        }
        // the residual Jacobian against central differences of the residuals
        let jac =
            k.objective
                .residual_jacobian(&c, k.prior.precision_factor(), &k.frame, &mut k.ws);
        let n = r.len();
        assert_eq!(jac.len(), n * p);
        let scale = jac.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for j in 0..p {
            let (mut a, mut b) = (c.clone(), c.clone());
            a[j] += h;
            b[j] -= h;
            let (ra, rb) = (k.residuals(&a), k.residuals(&b));
            for i in 0..n {
                let fd = (ra[i] - rb[i]) / (2.0 * h);
                assert!(
                    (fd - jac[i * p + j]).abs() <= 1e-6 * scale,
                    "seed {seed}: ∂r_{i}/∂c_{j} = {}, finite difference {fd}",
                    jac[i * p + j]
                );
            }
        }
        // the gradient is Jᵀr and the Gauss–Newton matrix JᵀJ
        for j in 0..p {
            let g: f64 = (0..n).map(|i| jac[i * p + j] * r[i]).sum();
            assert!(
                (g - ne.gradient[j]).abs() <= 1e-9 * g.abs().max(1.0),
                "seed {seed}: Jᵀr_{j} = {g}, gradient {}",
                ne.gradient[j]
            );
            for l in 0..p {
                let hjl: f64 = (0..n).map(|i| jac[i * p + j] * jac[i * p + l]).sum();
                let got = ne.hessian[j * p + l];
                assert!(
                    (hjl - got).abs() <= 1e-9 * hjl.abs().max(1.0),
                    "seed {seed}: (JᵀJ)_{j}{l} = {hjl}, H = {got}"
                );
                let lik = got - lam[j * p + l];
                assert!(
                    (lik - ne.likelihood_information[j * p + l]).abs() <= 1e-9 * got.abs().max(1.0)
                );
            }
        }
    }
}

#[test]
fn the_map_refinement_is_no_worse_than_the_network_at_the_reference_noise() {
    let model = br2_model();
    let rec = br2_held_out(6, 30, 91);
    let truth = rec.truth.as_ref().expect("ground truth");
    let arm = model.arm().clone();
    let basis = Basis::new(&arm, model.basis().map()).unwrap();
    let prior = model
        .prior()
        .expect("a model trained by this fastrod stores its prior");
    let prior =
        Arc::new(CoefficientPrior::new(prior.mean.clone(), prior.covariance.clone()).unwrap());
    let guess: Arc<dyn fastrod_core::InitialGuess> = Arc::new(model.clone());
    let inputs = Inputs {
        arm: arm.clone(),
        basis: Some(basis),
        guess: Some(guess),
    };
    let error = |solver: SolverKind| {
        let options = ReconstructorOptions::new(solver)
            .with_noise(Some(model.noise()))
            .with_prior(Some(prior.clone()));
        let mut r = Reconstructor::new(inputs.clone(), options).unwrap();
        let mut sum = 0.0;
        for (f, t) in rec.frames.iter().zip(truth) {
            r.reset();
            let out = r.reconstruct(f).unwrap();
            let (x, xt) = (&out.posture.position, &t.posture.position);
            let d: f64 = x.iter().zip(xt).map(|(a, b)| (*a - *b).norm()).sum();
            sum += d / x.len() as f64 / arm.length();
        }
        sum / rec.frames.len() as f64
    };
    let (nn, map) = (error(SolverKind::Nn), error(SolverKind::NnMap));
    eprintln!(
        "mean centreline error: nn {:.3} % L, nn+map {:.3} % L",
        100.0 * nn,
        100.0 * map
    );
    assert!(map <= nn, "nn+map {map} worse than nn {nn}");
}

/// A network that answers far outside the prior in some coefficients (as the octopus
/// network does in its shears): the model's answer with the last coefficients moved
/// `offset` prior standard deviations out.
struct Wild {
    model: Arc<fastrod_learn::Model>,
    shift: Vec<f64>,
}

struct WildSession {
    inner: Box<dyn fastrod_core::GuessSession>,
    shift: Vec<f64>,
}

impl fastrod_core::InitialGuess for Wild {
    fn arm(&self) -> &Arm {
        self.model.arm()
    }
    fn map(&self) -> &fastrod_core::LinearStrainMap {
        self.model.basis().map()
    }
    fn session(self: Arc<Self>) -> Box<dyn fastrod_core::GuessSession> {
        Box::new(WildSession {
            inner: Arc::clone(&self.model).session(),
            shift: self.shift.clone(),
        })
    }
}

impl fastrod_core::GuessSession for WildSession {
    fn coefficients_into(&mut self, frame: &fastrod_core::MarkerFrame, out: &mut [f64]) {
        self.inner.coefficients_into(frame, out);
        for (o, s) in out.iter_mut().zip(&self.shift) {
            *o += s;
        }
    }
}

/// The refinement starts in the prior's box: from a guess 200 prior standard deviations
/// out in three coefficients (about 10 cm off on average), nn+map iterated to convergence
/// lands where it lands from the network's own answer (to a fraction of a millimetre on
/// average).
#[test]
fn the_map_refinement_starts_inside_the_prior_box() {
    let model = Arc::new(br2_model());
    let rec = br2_held_out(2, 20, 17);
    let truth = rec.truth.as_ref().expect("ground truth");
    let arm = model.arm().clone();
    let prior = model
        .prior()
        .expect("a model trained by this fastrod stores its prior");
    let p = prior.mean.len();
    let shift: Vec<f64> = (0..p)
        .map(|j| {
            if j + 3 >= p {
                200.0 * prior.covariance[j * p + j].sqrt()
            } else {
                0.0
            }
        })
        .collect();
    let prior =
        Arc::new(CoefficientPrior::new(prior.mean.clone(), prior.covariance.clone()).unwrap());
    let run = |guess: Arc<dyn fastrod_core::InitialGuess>, solver: SolverKind| {
        let inputs = Inputs {
            arm: arm.clone(),
            basis: Some(Basis::new(&arm, model.basis().map()).unwrap()),
            guess: Some(guess),
        };
        let options = ReconstructorOptions::new(solver)
            .with_noise(Some(model.noise()))
            .with_prior(Some(prior.clone()))
            .with_refine(fastrod_solve::LmOptions {
                max_iterations: 30,
                ..fastrod_solve::LmOptions::refinement()
            });
        let mut r = Reconstructor::new(inputs, options).unwrap();
        rec.frames
            .iter()
            .zip(truth)
            .map(|(f, t)| {
                r.reset();
                let out = r.reconstruct(f).unwrap();
                let (x, xt) = (&out.posture.position, &t.posture.position);
                x.iter().zip(xt).map(|(a, b)| (*a - *b).norm()).sum::<f64>() / x.len() as f64
            })
            .collect::<Vec<f64>>()
    };
    let wild: Arc<dyn fastrod_core::InitialGuess> = Arc::new(Wild {
        model: model.clone(),
        shift,
    });
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let clean = run(model.clone(), SolverKind::NnMap);
    let rescued = run(wild.clone(), SolverKind::NnMap);
    let guessed = run(wild, SolverKind::Nn);
    eprintln!(
        "mean centreline error: nn+map {:.3} mm, from the wild guess {:.3} mm (the guess {:.1} mm)",
        1e3 * mean(&clean),
        1e3 * mean(&rescued),
        1e3 * mean(&guessed)
    );
    assert!(
        mean(&guessed) > 20.0 * mean(&clean),
        "the guess is not wild"
    );
    assert!(
        mean(&rescued) < mean(&clean) + 5e-4,
        "from the wild guess {} m, from the network {} m",
        mean(&rescued),
        mean(&clean)
    );
}

/// Where the prior does not hold: with the model's prior moved 10 standard deviations
/// along every other coefficient, the held-out postures lie far outside it. Trusted, the
/// prior pulls the MAP answers toward its wrong mean; checked (the default), every frame's
/// answer lies beyond its χ² threshold, is flagged `beyond_prior` and is served by nn+lm,
/// whose answers it then equals. With the model's own prior no frame is beyond it and
/// the check changes nothing.
#[test]
fn answers_beyond_the_prior_are_served_by_the_refinement() {
    let model = Arc::new(br2_model());
    let rec = br2_held_out(2, 20, 23);
    let truth = rec.truth.as_ref().expect("ground truth");
    let arm = model.arm().clone();
    let stored = model.prior().expect("the model's prior");
    let moved = moved_prior_mean(stored, 10.0);
    let inputs = || Inputs {
        arm: arm.clone(),
        basis: Some(Basis::new(&arm, model.basis().map()).unwrap()),
        guess: Some(model.clone() as Arc<dyn fastrod_core::InitialGuess>),
    };
    // (mean centreline error, frames beyond the prior, answers)
    let run = |options: ReconstructorOptions, with_prior: bool| {
        let mut r = Reconstructor::new(inputs(), options).unwrap();
        let mut beyond = 0;
        let mut answers = Vec::new();
        let errors: Vec<f64> = rec
            .frames
            .iter()
            .zip(truth)
            .map(|(f, t)| {
                let out = r.reconstruct(f).unwrap();
                beyond += usize::from(out.beyond_prior);
                assert_eq!(
                    out.prior_distance.is_finite(),
                    with_prior,
                    "d² only for nn+map"
                );
                answers.push(out.coefficients.clone());
                let (x, xt) = (&out.posture.position, &t.posture.position);
                x.iter().zip(xt).map(|(a, b)| (*a - *b).norm()).sum::<f64>() / x.len() as f64
            })
            .collect();
        (
            errors.iter().sum::<f64>() / errors.len() as f64,
            beyond,
            answers,
        )
    };
    let map = |mean: &[f64], trust: bool| {
        let prior =
            Arc::new(CoefficientPrior::new(mean.to_vec(), stored.covariance.clone()).unwrap());
        ReconstructorOptions::new(SolverKind::NnMap)
            .with_noise(Some(model.noise()))
            .with_prior(Some(prior))
            .with_trust_prior(trust)
    };
    let (own_checked, own_beyond, own_answers) = run(map(&stored.mean, false), true);
    let (own_trusted, _, own_trusted_answers) = run(map(&stored.mean, true), true);
    let (moved_checked, moved_beyond, moved_answers) = run(map(&moved, false), true);
    let (moved_trusted, _, _) = run(map(&moved, true), true);
    let (lm, _, lm_answers) = run(ReconstructorOptions::new(SolverKind::NnLm), false);
    eprintln!(
        "mean centreline error [mm]: own prior {:.3} (trusted {:.3}, {own_beyond} frames beyond); moved prior checked {:.3} ({moved_beyond} of {} beyond), trusted {:.3}; nn+lm {:.3}",
        1e3 * own_checked,
        1e3 * own_trusted,
        1e3 * moved_checked,
        rec.frames.len(),
        1e3 * moved_trusted,
        1e3 * lm
    );
    assert_eq!(
        own_beyond, 0,
        "the held-out frames lie inside the model's own prior"
    );
    assert_eq!(
        own_answers, own_trusted_answers,
        "inside the prior the check changes nothing"
    );
    assert_eq!(
        moved_beyond,
        rec.frames.len(),
        "every frame lies beyond the moved prior"
    );
    assert_eq!(
        moved_answers, lm_answers,
        "beyond the prior nn+lm serves the frame"
    );
    assert!(
        moved_trusted > 3.0 * moved_checked,
        "the trusted moved prior misleads the MAP answer ({moved_trusted} vs {moved_checked} m)"
    );
}

#[test]
fn bad_estimation_settings_are_refused_with_the_fix() {
    let arm = Arm::preset("br2").unwrap();
    let map = cosine_basis(&arm, 3);
    let guess: Arc<dyn fastrod_core::InitialGuess> = Arc::new(LinearGuess::fit(&arm, &map, 200, 1));
    let inputs = Inputs {
        arm: arm.clone(),
        basis: Some(Basis::new(&arm, &map).unwrap()),
        guess: Some(guess),
    };
    // no prior: nn+map names the fix
    let e = refused(Reconstructor::new(
        inputs.clone(),
        ReconstructorOptions::new(SolverKind::NnMap),
    ));
    assert!(e.to_string().contains("retrain"), "{e}");
    // stated noise ≤ 0 or NaN
    for noise in [0.0, -0.01, f64::NAN] {
        let o = with_map_prior(ReconstructorOptions::new(SolverKind::NnMap), 9).with_noise(Some(
            MarkerNoise {
                position: noise,
                angle: 0.02,
            },
        ));
        let e = refused(Reconstructor::new(inputs.clone(), o));
        assert!(e.to_string().contains("MapOptions::noise.position"), "{e}");
    }
    // a smoother on a stream
    let o = with_map_prior(ReconstructorOptions::new(SolverKind::NnMap), 9)
        .with_temporal(fastrod_solve::Temporal::Smoother);
    let e = refused(Reconstructor::new(inputs.clone(), o));
    assert!(e.to_string().contains("whole recording"), "{e}");
    // the filter without a process noise
    let o = with_map_prior(ReconstructorOptions::new(SolverKind::NnMap), 9)
        .with_temporal(fastrod_solve::Temporal::Filter);
    let e = refused(Reconstructor::new(inputs.clone(), o));
    assert!(e.to_string().contains("FilterOptions::process"), "{e}");
    // the filter on nn+lm
    let o =
        ReconstructorOptions::new(SolverKind::NnLm).with_temporal(fastrod_solve::Temporal::Filter);
    let e = refused(Reconstructor::new(inputs, o));
    assert!(e.to_string().contains("nn+map"), "{e}");
}

/// The error of a construction that must fail.
fn refused(r: Result<Reconstructor, fastrod_solve::SolveError>) -> fastrod_solve::SolveError {
    match r {
        Ok(_) => panic!("accepted"),
        Err(e) => e,
    }
}
