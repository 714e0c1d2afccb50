//! The Kalman filter and the Rauch–Tung–Striebel smoother against the closed-form
//! posterior of a linear-Gaussian state-space model, and the filter's update through the
//! coefficients' posterior (the form the MAP refinement feeds it) against the textbook
//! update.

use fastrod_core::dense as cholesky;
use fastrod_solve::temporal::{KalmanFilter, RtsSmoother};
use fastrod_solve::{CoefficientPrior, MotionModel, ProcessNoise};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `A·B` (`n × k` by `k × m`).
fn mul(a: &[f64], b: &[f64], n: usize, k: usize, m: usize) -> Vec<f64> {
    let mut out = vec![0.0; n * m];
    for i in 0..n {
        for l in 0..k {
            for j in 0..m {
                out[i * m + j] += a[i * k + l] * b[l * m + j];
            }
        }
    }
    out
}

fn transpose(a: &[f64], n: usize, m: usize) -> Vec<f64> {
    let mut t = vec![0.0; n * m];
    for i in 0..n {
        for j in 0..m {
            t[j * n + i] = a[i * m + j];
        }
    }
    t
}

/// `A⁻¹` of an SPD matrix.
fn inverse(a: &[f64], n: usize) -> Vec<f64> {
    let mut l = a.to_vec();
    cholesky::factor_in_place(&mut l, n).expect("SPD");
    let mut inv = vec![0.0; n * n];
    let mut col = vec![0.0; n];
    cholesky::inverse_into(&l, n, &mut col, &mut inv);
    inv
}

/// A random SPD `n × n` matrix `BᵀB + s·I`.
fn spd(rng: &mut ChaCha8Rng, n: usize, s: f64) -> Vec<f64> {
    let b: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut a = mul(&transpose(&b, n, n), &b, n, n, n);
    for i in 0..n {
        a[i * n + i] += s;
    }
    a
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1.0);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what}[{i}]: {x} vs {y} (scale {scale})"
        );
    }
}

/// A linear-Gaussian model: `p` coefficients, measurements `z_k = G·c_k + v`.
struct Case {
    motion: MotionModel,
    p: usize,
    q_rw: Vec<f64>,
    q_a: Vec<f64>,
    prior: CoefficientPrior,
    frame_interval: f64,
    g: Vec<f64>,
    r: Vec<f64>,
    k: usize,
    dts: Vec<f64>,
    z: Vec<Vec<f64>>,
    /// Frames without a measurement.
    missing: Vec<usize>,
}

fn case(motion: MotionModel, seed: u64) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p = 3;
    let k = 2; // fewer measurements than coefficients: the motion model matters
    let q_rw = spd(&mut rng, p, 0.5);
    let q_a = spd(&mut rng, p, 0.5);
    let prior = CoefficientPrior::new(
        (0..p).map(|_| rng.random_range(-1.0..1.0)).collect(),
        spd(&mut rng, p, 1.0),
    )
    .unwrap();
    let g: Vec<f64> = (0..k * p).map(|_| rng.random_range(-1.0..1.0)).collect();
    let r = spd(&mut rng, k, 0.2);
    let t = 25;
    // irregular intervals, with a gap
    let dts: Vec<f64> = (0..t)
        .map(|i| {
            if i == 12 {
                0.5
            } else {
                0.05 + 0.05 * rng.random_range(0.0..1.0)
            }
        })
        .collect();
    let z = (0..t)
        .map(|i| {
            (0..k)
                .map(|a| (i as f64 * 0.3 + a as f64).sin() + 0.1 * rng.random_range(-1.0..1.0))
                .collect()
        })
        .collect();
    Case {
        motion,
        p,
        q_rw,
        q_a,
        prior,
        frame_interval: 0.05,
        g,
        r,
        k,
        dts,
        z,
        missing: vec![7, 8],
    }
}

impl Case {
    fn filter(&self) -> KalmanFilter {
        let process =
            ProcessNoise::new(self.q_rw.clone(), self.q_a.clone(), self.frame_interval).unwrap();
        KalmanFilter::new(self.motion, &process, 1.0, &self.prior).unwrap()
    }

    fn n(&self) -> usize {
        match self.motion {
            MotionModel::RandomWalk => self.p,
            MotionModel::ConstantVelocity => 2 * self.p,
        }
    }

    /// `G` over the whole state (`k × n`: zero on the rates).
    fn g_state(&self) -> Vec<f64> {
        let (n, p, k) = (self.n(), self.p, self.k);
        let mut g = vec![0.0; k * n];
        for a in 0..k {
            g[a * n..a * n + p].copy_from_slice(&self.g[a * p..(a + 1) * p]);
        }
        g
    }

    /// The update through the coefficients' posterior: the information form of the
    /// measurement on the predicted coefficients (what the MAP refinement computes for a
    /// linear measurement), then [`KalmanFilter::update_coefficients`].
    fn update_via_coefficients(&self, f: &mut KalmanFilter, z: &[f64]) {
        let (p, k) = (self.p, self.k);
        let mut pcc = vec![0.0; p * p];
        let mean = f.predicted_coefficients(&mut pcc).to_vec();
        let lambda = inverse(&pcc, p);
        let rinv = inverse(&self.r, k);
        let gt = transpose(&self.g, k, p);
        let gtr = mul(&gt, &rinv, p, k, k);
        let mut h = mul(&gtr, &self.g, p, k, p);
        for (a, b) in h.iter_mut().zip(&lambda) {
            *a += b;
        }
        let post_cov = inverse(&h, p);
        let mut rhs = mul(&lambda, &mean, p, p, 1);
        for (a, b) in rhs.iter_mut().zip(mul(&gtr, z, p, k, 1)) {
            *a += b;
        }
        let post_mean = mul(&post_cov, &rhs, p, p, 1);
        f.update_coefficients(&post_mean, &post_cov).unwrap();
    }

    /// The closed-form posterior of all states given every measurement: the information
    /// matrix of the joint Gaussian (prior, transitions, measurements) solved at once.
    /// Returns the means and the marginal covariances, per frame.
    fn batch(&self, upto: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
        let f0 = self.filter();
        let n = self.n();
        let t = upto;
        let big = n * t;
        let mut info = vec![0.0; big * big];
        let mut vec_ = vec![0.0; big];
        let add_block = |info: &mut Vec<f64>, i: usize, j: usize, m: &[f64]| {
            for a in 0..n {
                for b in 0..n {
                    info[(i * n + a) * big + j * n + b] += m[a * n + b];
                }
            }
        };
        // the prior of x_0 (the filter's initial state)
        let p0 = f0.covariance().to_vec();
        let x0 = f0.state().to_vec();
        let p0i = inverse(&p0, n);
        add_block(&mut info, 0, 0, &p0i);
        for (a, v) in mul(&p0i, &x0, n, n, 1).iter().enumerate() {
            vec_[a] += v;
        }
        // transitions x_{i} = F x_{i−1} + w, w ~ N(0, Q)
        for i in 1..t {
            let dt = self.dts[i];
            let f = f0.transition(dt);
            let qi = inverse(&f0.process_covariance(dt), n);
            let ft = transpose(&f, n, n);
            let ftqi = mul(&ft, &qi, n, n, n);
            add_block(&mut info, i - 1, i - 1, &mul(&ftqi, &f, n, n, n));
            let neg: Vec<f64> = ftqi.iter().map(|v| -v).collect();
            add_block(&mut info, i - 1, i, &neg);
            add_block(&mut info, i, i - 1, &transpose(&neg, n, n));
            add_block(&mut info, i, i, &qi);
        }
        // measurements
        let g = self.g_state();
        let gt = transpose(&g, self.k, n);
        let rinv = inverse(&self.r, self.k);
        let gtr = mul(&gt, &rinv, n, self.k, self.k);
        let gtrg = mul(&gtr, &g, n, self.k, n);
        for i in 0..t {
            if self.missing.contains(&i) {
                continue;
            }
            add_block(&mut info, i, i, &gtrg);
            for (a, v) in mul(&gtr, &self.z[i], n, self.k, 1).iter().enumerate() {
                vec_[i * n + a] += v;
            }
        }
        let cov = inverse(&info, big);
        let mean = mul(&cov, &vec_, big, big, 1);
        (0..t)
            .map(|i| {
                let m = mean[i * n..(i + 1) * n].to_vec();
                let mut c = vec![0.0; n * n];
                for a in 0..n {
                    for b in 0..n {
                        c[a * n + b] = cov[(i * n + a) * big + i * n + b];
                    }
                }
                (m, c)
            })
            .collect()
    }
}

#[test]
fn the_filter_and_the_smoother_are_the_closed_form_posterior() {
    for motion in [MotionModel::RandomWalk, MotionModel::ConstantVelocity] {
        let c = case(motion, 3);
        let t = c.dts.len();
        let mut via = c.filter();
        let mut textbook = c.filter();
        let mut smoother = RtsSmoother::new();
        let g = c.g_state();
        for i in 0..t {
            via.predict(c.dts[i]);
            textbook.predict(c.dts[i]);
            if c.missing.contains(&i) {
                via.skip_update();
                textbook.skip_update();
            } else {
                c.update_via_coefficients(&mut via, &c.z[i]);
                textbook.update_linear(&c.z[i], &g, &c.r).unwrap();
            }
            smoother.record(&via);
            close(via.state(), textbook.state(), 1e-10, "filtered state");
            close(
                via.covariance(),
                textbook.covariance(),
                1e-10,
                "filtered covariance",
            );
            // the filter at frame i is the posterior of x_i given the frames up to i
            if i % 6 == 5 || i == t - 1 {
                let batch = c.batch(i + 1);
                let (m, p) = &batch[i];
                close(
                    via.state(),
                    m,
                    1e-8,
                    &format!("{motion} filter mean at {i}"),
                );
                close(
                    via.covariance(),
                    p,
                    1e-8,
                    &format!("{motion} filter cov at {i}"),
                );
            }
        }
        let smoothed = smoother.smooth(&via).unwrap();
        let batch = c.batch(t);
        for (i, ((xs, ps), (m, p))) in smoothed.iter().zip(&batch).enumerate() {
            close(xs, m, 1e-8, &format!("{motion} smoothed mean at {i}"));
            close(ps, p, 1e-8, &format!("{motion} smoothed covariance at {i}"));
        }
    }
}

#[test]
fn the_process_model_is_the_white_noise_acceleration_model() {
    let c = case(MotionModel::ConstantVelocity, 9);
    let f = c.filter();
    let dt = 0.1;
    let q = f.process_covariance(dt);
    let n = 2 * c.p;
    // Q(Δt) = ∫₀^Δt e^{Aτ} B Q_a Bᵀ e^{Aᵀτ} dτ: blocks Δt³/3, Δt²/2, Δt times Q_a
    for i in 0..c.p {
        for j in 0..c.p {
            let a = c.q_a[i * c.p + j];
            assert!((q[i * n + j] - a * dt.powi(3) / 3.0).abs() < 1e-15);
            assert!((q[i * n + c.p + j] - a * dt * dt / 2.0).abs() < 1e-15);
            assert!((q[(c.p + i) * n + c.p + j] - a * dt).abs() < 1e-15);
        }
    }
    // a prediction over two half steps equals one over the whole step
    let mut one = c.filter();
    let mut two = c.filter();
    one.predict(0.0);
    two.predict(0.0);
    one.skip_update();
    two.skip_update();
    one.predict(dt);
    two.predict(dt / 2.0);
    two.skip_update();
    two.predict(dt / 2.0);
    close(one.predicted_state(), two.predicted_state(), 1e-14, "state");
    close(
        one.predicted_covariance(),
        two.predicted_covariance(),
        1e-13,
        "covariance",
    );
}
