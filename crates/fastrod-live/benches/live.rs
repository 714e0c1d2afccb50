//! Receipt of a frame → its published output, BR2 nn+lm, on one core: a JSON datagram
//! on loopback UDP is received, decoded, assembled, filtered, reconstructed (network + 2
//! Gauss–Newton steps), encoded as JSON and sent on; the engine's own clock times it from
//! the moment `recv` returns to the moment `send` returns. Criterion reports the mean;
//! the percentiles over 20 000 frames and a sustained 1 kHz stream (a sender thread paced
//! at 1 kHz, the log on) are printed after it; `json_output` times the JSON encoding of
//! one reconstructed frame alone. The same with the binary output
//! (`udp://…?format=binary`, `fastrod_live::binary`): `…/binary`, `binary_output`.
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
use fastrod_live::transport::{OutputFormat, Sink, UdpBinarySink, UdpJsonSink, UdpSource};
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

/// The UDP output of `format` to `to`.
fn sink(format: OutputFormat, to: std::net::SocketAddr) -> Box<dyn Sink> {
    match format {
        OutputFormat::Json => Box::new(UdpJsonSink::new(to).unwrap()),
        OutputFormat::Binary => Box::new(UdpBinarySink::new(to).unwrap()),
    }
}

/// A loop on loopback UDP: its input socket, the engine publishing to a socket of its
/// own in `format`, and that socket (non-blocking, drained after each frame).
struct Rig<'a> {
    source: UdpSource,
    engine: LiveEngine<'a>,
    out: UdpSocket,
}

fn rig<'a>(model: &Model, format: OutputFormat, busy_poll: bool) -> Rig<'a> {
    let names = MarkerNames::default_for(3);
    let source = UdpSource::bind(([127, 0, 0, 1], 0).into(), names)
        .unwrap()
        .with_busy_poll(busy_poll);
    let out = UdpSocket::bind("127.0.0.1:0").unwrap();
    out.set_nonblocking(true).unwrap();
    let sink = sink(format, out.local_addr().unwrap());
    let engine = LiveEngine::new(
        reconstructor(model),
        vec![sink],
        None,
        LiveOptions::default(),
    )
    .unwrap();
    Rig {
        source,
        engine,
        out,
    }
}

fn bench(c: &mut Criterion) {
    let s = setup();
    let arm = s.model.arm().clone();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut frame = 0i64;
    let mut events = |_e: fastrod_live::LiveEvent<'_>| {};
    let mut drain = vec![0u8; 1 << 16];
    let mut one = |rig: &mut Rig<'_>, frame: &mut i64| -> f64 {
        let d = renumber(&s.datagrams[*frame as usize % s.datagrams.len()], *frame);
        *frame += 1;
        tx.send_to(&d, rig.source.local_addr()).unwrap();
        while rig
            .engine
            .step(&mut rig.source, Duration::from_millis(100), &mut events)
            .unwrap()
            != Step::Served
        {}
        while rig.out.recv(&mut drain).is_ok() {}
        rig.engine.last_latency()
    };
    let mut rigs = [
        ("json", rig(&s.model, OutputFormat::Json, false)),
        ("binary", rig(&s.model, OutputFormat::Binary, false)),
        (
            "binary+busy_poll",
            rig(&s.model, OutputFormat::Binary, true),
        ),
    ];
    for (_, rig) in &mut rigs {
        for _ in 0..2000 {
            one(rig, &mut frame);
        }
    }
    let mut g = c.benchmark_group("live");
    for (format, rig) in &mut rigs {
        let name = if *format == "json" {
            "receipt_to_output/br2_nn+lm".to_string()
        } else {
            format!("receipt_to_output/br2_nn+lm/{format}")
        };
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = 0.0;
                for _ in 0..iters {
                    total += one(rig, &mut frame);
                }
                Duration::from_secs_f64(total)
            });
        });
    }
    // the output of one frame alone (101 nodes: positions, κ, ν; the coefficients)
    let result = rigs[0].1.engine.last_result().clone();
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
    let mut binary = fastrod_live::binary::BinaryEncoder::default();
    g.bench_function("binary_output/br2_nn+lm", |b| {
        b.iter(|| binary.encode(std::hint::black_box(&published)).len())
    });
    println!(
        "live/json_output/br2_nn+lm: {} bytes per frame; binary: {} bytes",
        encoder.encode(&published).len(),
        binary.encode(&published).len()
    );
    g.finish();
    // the percentiles, the rigs alternating in blocks of 1000 frames, so that a
    // slow spell of the machine falls on both
    let mut latencies = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..20 {
        for (k, (_, rig)) in rigs.iter_mut().enumerate() {
            latencies[k].extend((0..1000).map(|_| one(rig, &mut frame)));
        }
    }
    for ((format, rig), latencies) in rigs.iter().zip(&latencies) {
        let q = Quantiles::of(latencies);
        println!(
            "live/receipt_to_output/br2_nn+lm ({format}) over {} frames: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
            latencies.len(),
            q.p50 * 1e6,
            q.p99 * 1e6,
            q.max * 1e6
        );
        let st = rig.engine.stats();
        println!(
            "  (reconstruction alone: p50 {:.1} µs, p99 {:.1} µs; {} dropped)",
            st.solve_latency.p50 * 1e6,
            st.solve_latency.p99 * 1e6,
            st.dropped
        );
    }
    drop(rigs);
    for busy_poll in [false, true] {
        for format in [OutputFormat::Json, OutputFormat::Binary] {
            sustained(&s, &arm, format, busy_poll);
        }
    }
}

/// A sender thread at 1 kHz for 5 s, the loop with its log on, on the other core;
/// `busy_poll`: the loop polls its socket (`--busy-poll`) instead of sleeping in it.
fn sustained(s: &Setup, arm: &Arm, format: OutputFormat, busy_poll: bool) {
    let rec = reconstructor(&s.model);
    let names = MarkerNames::default_for(3);
    let mut source = UdpSource::bind(([127, 0, 0, 1], 0).into(), names.clone())
        .unwrap()
        .with_busy_poll(busy_poll);
    let to = source.local_addr();
    let out = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sinks = vec![sink(format, out.local_addr().unwrap())];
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
        "live/sustained_1khz/br2_nn+lm ({format:?} output{}): {frames} frames sent ({late} sent > 1 ms late), {} served, {} dropped, {} outputs received, {} logged; latency p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs (reconstruction alone p50 {:.1} µs, p99 {:.1} µs); {:.1} s",
        if busy_poll { ", busy poll" } else { "" },
        st.served,
        st.dropped,
        outputs,
        written.map_or(0, |w| w.frames),
        st.latency.p50 * 1e6,
        st.latency.p99 * 1e6,
        st.latency.max * 1e6,
        st.solve_latency.p50 * 1e6,
        st.solve_latency.p99 * 1e6,
        wall
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
