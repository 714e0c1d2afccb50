//! Receipt of a frame → its published output, BR2 nn+lm, on one core: a JSON datagram
//! on loopback UDP is received, decoded, assembled, filtered, reconstructed (network + 2
//! Gauss–Newton steps), encoded as JSON and sent on; the engine's own clock times it from
//! the moment `recv` returns to the moment `send` returns. Criterion reports the mean;
//! the percentiles over 20 000 frames and a sustained 1 kHz stream (a sender thread paced
//! at 1 kHz, the log on) are printed after it; `json_output` times the JSON encoding of
//! one reconstructed frame alone.
//!
//! `cargo bench -p fastrod-live --bench live`

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use fastrod_core::{Arm, MarkerNoise, Pose};
use fastrod_io::MarkerRecording;
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{BasisOptions, Model, SampleOptions, StrainBasis, TrainOptions, sample, train};
use fastrod_live::json::encode_frame;
use fastrod_live::transport::{Sink, UdpJsonSink, UdpSource};
use fastrod_live::{LiveEngine, LiveLog, LiveOptions, LogHeader, MarkerNames, Quantiles, Step};
use fastrod_solve::{Reconstructor, ReconstructorOptions, SolverKind};

struct Setup {
    model: Model,
    datagrams: Vec<Vec<u8>>,
}

fn setup() -> Setup {
    let arm = Arm::preset("br2").unwrap();
    let ds = br2_like(&arm, 12, 20, 1);
    let basis = StrainBasis::fit_dataset(&ds, &BasisOptions::for_arm(&arm)).unwrap();
    let noise = MarkerNoise {
        position: 0.005,
        angle: 0.01,
    };
    let set = sample(
        &basis,
        &SampleOptions {
            count: 4000,
            seed: 1,
            noise,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    let model = train(
        &set,
        &TrainOptions {
            epochs: 8,
            learning_rate: 3e-3,
            ..TrainOptions::default()
        },
    )
    .unwrap()
    .model;
    let held = br2_like(&arm, 4, 1000, 42);
    let rec = MarkerRecording::from_dataset(&held, &noise, 3);
    let names = MarkerNames::default_for(3);
    let datagrams = rec
        .frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let poses: Vec<Option<Pose>> = (0..3)
                .map(|m| {
                    Some(Pose {
                        lab_from_material: f.lab_from_material[m],
                        position: f.position[m],
                    })
                })
                .collect();
            let mut b = Vec::new();
            encode_frame(
                Some(k as i64),
                k as f64 * 1e-3,
                &names,
                &poses,
                &[false; 3],
                &mut b,
            );
            b
        })
        .collect();
    Setup { model, datagrams }
}

/// `nn+lm` with the defaults (2 Gauss–Newton steps), as `fastrod live` runs it.
fn reconstructor(model: &Model) -> Reconstructor {
    Reconstructor::with_guess(
        Arc::new(model.clone()),
        ReconstructorOptions::new(SolverKind::NnLm),
    )
    .unwrap()
}

/// A datagram with the frame number replaced, so that frames keep increasing.
fn renumber(d: &[u8], frame: i64) -> Vec<u8> {
    let s = std::str::from_utf8(d).unwrap();
    let rest = &s[s.find(',').unwrap()..];
    format!("{{\"frame\":{frame}{rest}").into_bytes()
}

fn bench(c: &mut Criterion) {
    let s = setup();
    let arm = s.model.arm().clone();
    let rec = reconstructor(&s.model);
    let names = MarkerNames::default_for(3);
    let mut source = UdpSource::bind(([127, 0, 0, 1], 0).into(), names).unwrap();
    let to = source.local_addr();
    let out = UdpSocket::bind("127.0.0.1:0").unwrap();
    out.set_nonblocking(true).unwrap();
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(
        UdpJsonSink::new(out.local_addr().unwrap()).unwrap(),
    )];
    let mut engine = LiveEngine::new(rec, sinks, None, LiveOptions::default()).unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut frame = 0i64;
    let mut events = |_e: fastrod_live::LiveEvent<'_>| {};
    let mut drain = vec![0u8; 1 << 16];
    let mut one = |engine: &mut LiveEngine<'_>, frame: &mut i64| -> f64 {
        let d = renumber(&s.datagrams[*frame as usize % s.datagrams.len()], *frame);
        *frame += 1;
        tx.send_to(&d, to).unwrap();
        while engine
            .step(&mut source, Duration::from_millis(100), &mut events)
            .unwrap()
            != Step::Served
        {}
        while out.recv(&mut drain).is_ok() {}
        engine.last_latency()
    };
    for _ in 0..2000 {
        one(&mut engine, &mut frame);
    }
    let mut g = c.benchmark_group("live");
    g.bench_function("receipt_to_output/br2_nn+lm", |b| {
        b.iter_custom(|iters| {
            let mut total = 0.0;
            for _ in 0..iters {
                total += one(&mut engine, &mut frame);
            }
            Duration::from_secs_f64(total)
        });
    });
    // the JSON output of one frame alone (101 nodes: positions, κ, ν; the coefficients)
    let result = engine.last_result().clone();
    let markers = fastrod_core::MarkerFrame::exact(&arm, arm.rest_strain());
    let published = fastrod_live::transport::Published {
        frame: Some(12),
        time: 0.12,
        stamp: (0, 0),
        received: Instant::now(),
        result: &result,
        markers: &markers,
        dropped_before: 0,
    };
    let mut encoder = fastrod_live::json::OutputEncoder::default();
    g.bench_function("json_output/br2_nn+lm", |b| {
        b.iter(|| encoder.encode(std::hint::black_box(&published)).len())
    });
    println!(
        "live/json_output/br2_nn+lm: {} bytes per frame",
        encoder.encode(&published).len()
    );
    g.finish();
    let latencies: Vec<f64> = (0..20_000).map(|_| one(&mut engine, &mut frame)).collect();
    let q = Quantiles::of(&latencies);
    println!(
        "live/receipt_to_output/br2_nn+lm over {} frames: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        latencies.len(),
        q.p50 * 1e6,
        q.p99 * 1e6,
        q.max * 1e6
    );
    let st = engine.stats();
    println!(
        "  (reconstruction alone: p50 {:.1} µs, p99 {:.1} µs; {} dropped)",
        st.solve_latency.p50 * 1e6,
        st.solve_latency.p99 * 1e6,
        st.dropped
    );
    drop(engine);
    sustained(&s, &arm);
}

/// A sender thread at 1 kHz for 5 s, the loop with its log on, on the other core.
fn sustained(s: &Setup, arm: &Arm) {
    let rec = reconstructor(&s.model);
    let names = MarkerNames::default_for(3);
    let mut source = UdpSource::bind(([127, 0, 0, 1], 0).into(), names.clone()).unwrap();
    let to = source.local_addr();
    let out = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(
        UdpJsonSink::new(out.local_addr().unwrap()).unwrap(),
    )];
    let dir = tempfile::tempdir().unwrap();
    let header = LogHeader {
        arm: arm.to_json_string(),
        solver: "nn+lm".into(),
        parameters: rec.parameters(),
        marker_names: names.names().to_vec(),
        settings: serde_json::json!({}),
    };
    let log = LiveLog::create(&dir.path().join("bench.npz"), &header).unwrap();
    let options = LiveOptions {
        idle_exit: Some(Duration::from_millis(500)),
        ..LiveOptions::default()
    };
    let mut engine = LiveEngine::new(rec, sinks, Some(log), options).unwrap();
    let frames = 5000usize;
    let datagrams: Vec<Vec<u8>> = (0..frames)
        .map(|k| renumber(&s.datagrams[k % s.datagrams.len()], k as i64))
        .collect();
    let sender = std::thread::spawn(move || {
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let start = Instant::now() + Duration::from_millis(200);
        let mut late = 0;
        for (k, d) in datagrams.iter().enumerate() {
            let due = start + Duration::from_micros(1000 * k as u64);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            } else if now - due > Duration::from_millis(1) {
                late += 1;
            }
            tx.send_to(d, to).unwrap();
        }
        late
    });
    let drainer_stop = Arc::new(AtomicBool::new(false));
    let ds = Arc::clone(&drainer_stop);
    let drainer = std::thread::spawn(move || {
        out.set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let mut b = vec![0u8; 1 << 16];
        let mut n = 0u64;
        while !ds.load(Ordering::Relaxed) {
            if out.recv(&mut b).is_ok() {
                n += 1;
            }
        }
        n
    });
    let stop = AtomicBool::new(false);
    let mut events = |_e: fastrod_live::LiveEvent<'_>| {};
    let started = Instant::now();
    engine.run(&mut source, &stop, &mut events).unwrap();
    let wall = started.elapsed().as_secs_f64();
    let late = sender.join().unwrap();
    let (st, written) = engine.finish().unwrap();
    drainer_stop.store(true, Ordering::Relaxed);
    let outputs = drainer.join().unwrap();
    println!(
        "live/sustained_1khz/br2_nn+lm: {frames} frames sent ({late} sent > 1 ms late), {} served, {} dropped, {} outputs received, {} logged; latency p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; {:.1} s",
        st.served,
        st.dropped,
        outputs,
        written.map_or(0, |w| w.frames),
        st.latency.p50 * 1e6,
        st.latency.p99 * 1e6,
        st.latency.max * 1e6,
        wall
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
