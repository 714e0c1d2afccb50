//! What a live run did: counts and latencies, printed on exit and stored in the log.

use std::fmt::Write as _;

use serde::Serialize;

/// p50, p99, max and mean of a latency \[s\].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Quantiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Quantiles {
    /// Of `values` (NaN when empty).
    #[must_use]
    pub fn of(values: &[f64]) -> Quantiles {
        if values.is_empty() {
            return Quantiles {
                p50: f64::NAN,
                p99: f64::NAN,
                max: f64::NAN,
                mean: f64::NAN,
            };
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        Quantiles {
            p50: fastrod_solve::quantile_sorted(&v, 0.5),
            p99: fastrod_solve::quantile_sorted(&v, 0.99),
            max: *v.last().expect("not empty"),
            mean: v.iter().sum::<f64>() / v.len() as f64,
        }
    }
}

/// The statistics of a live run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LiveStats {
    /// Messages received (datagrams, lines, ROS messages), well-formed or not.
    pub received: u64,
    /// Messages refused as malformed (bad JSON, wrong lengths, NaN, a bad quaternion).
    pub malformed: u64,
    /// Markers with names the layout does not know, and how often each came.
    pub unknown_names: Vec<(String, u64)>,
    /// Frames assembled from the messages.
    pub assembled: u64,
    /// Frames used to calibrate the world → base transform (not served).
    pub calibration_frames: u64,
    /// Frames reconstructed and published.
    pub served: u64,
    /// Frames dropped because a newer one was ready (the loop fell behind).
    pub dropped: u64,
    /// Messages of frames already served.
    pub duplicates: u64,
    /// Messages of frames older than the last served.
    pub out_of_order: u64,
    /// Sender restarts.
    pub restarts: u64,
    /// Frame numbers that never arrived.
    pub skipped: u64,
    /// Occluded markers over the served frames.
    pub occluded_markers: u64,
    /// Served frames flagged (nothing to reconstruct from).
    pub flagged: u64,
    /// Frames the reconstructor refused.
    pub failed: u64,
    /// Failed publications.
    pub publish_errors: u64,
    /// Receipt → published output \[s\].
    pub latency: Quantiles,
    /// The reconstruction alone \[s\].
    pub solve_latency: Quantiles,
    /// Wall time of the run \[s\].
    pub wall_s: f64,
}

fn us(s: f64) -> String {
    if s.is_nan() {
        "–".into()
    } else {
        format!("{:.1} µs", s * 1e6)
    }
}

impl LiveStats {
    /// A short report, one topic per line.
    #[must_use]
    pub fn report(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "frames: {} received messages, {} assembled, {} served, {} dropped (stale), {} malformed, {} duplicate, {} out of order, {} skipped, {} restart(s){}",
            self.received,
            self.assembled,
            self.served,
            self.dropped,
            self.malformed,
            self.duplicates,
            self.out_of_order,
            self.skipped,
            self.restarts,
            if self.calibration_frames > 0 {
                format!(", {} used to calibrate", self.calibration_frames)
            } else {
                String::new()
            }
        );
        let _ = writeln!(
            s,
            "markers: {} occluded over the served frames; {} frame(s) flagged, {} refused, {} failed publication(s)",
            self.occluded_markers, self.flagged, self.failed, self.publish_errors
        );
        if !self.unknown_names.is_empty() {
            let names: Vec<String> = self
                .unknown_names
                .iter()
                .map(|(n, k)| format!("`{n}` ×{k}"))
                .collect();
            let _ = writeln!(s, "unknown marker names (ignored): {}", names.join(", "));
        }
        let _ = write!(
            s,
            "latency receipt → output: p50 {}, p99 {}, max {} (reconstruction p50 {}, p99 {}, max {}) over {:.1} s",
            us(self.latency.p50),
            us(self.latency.p99),
            us(self.latency.max),
            us(self.solve_latency.p50),
            us(self.solve_latency.p99),
            us(self.solve_latency.max),
            self.wall_s
        );
        s
    }

    /// As JSON (for the log's `live`).
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("statistics serialise")
    }
}
