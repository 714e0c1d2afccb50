//! The tables fastrod writes as CSV files (their schemas live here, next to the command
//! line, not in the algorithm crates).

use std::fmt::Write as _;
use std::path::Path;

use fastrod_io::IoError;
use fastrod_solve::BenchReport;

/// The solver comparison of `fastrod bench reconstruct` as CSV: one row per solver, times in
/// seconds, errors in metres.
#[must_use]
pub fn bench_csv(report: &BenchReport) -> String {
    let mut s = String::from(
        "solver,frames,flagged,time_median_s,time_p99_s,time_mean_s,iterations_median,time_per_iteration_s,loss_median,loss_p5,loss_p25,loss_p75,loss_p95,error_median,centreline_mean_m,centreline_mean_pct_L,tip_mean_m,kappa_rms,nu_rms\n",
    );
    for r in &report.rows {
        let m = &r.summary;
        let (c, cp, tip, k, nu) =
            m.truth
                .as_ref()
                .map_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN), |t| {
                    (
                        t.centreline.mean,
                        100.0 * t.centreline.mean / t.length,
                        t.tip.mean,
                        t.kappa_rms,
                        t.nu_rms,
                    )
                });
        let _ = writeln!(
            s,
            "{},{},{},{:e},{:e},{:e},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            r.solver.label(),
            m.frames,
            m.flagged,
            m.latency.median,
            m.latency.p99,
            m.latency.mean,
            m.iterations.median,
            m.time_per_iteration.unwrap_or(f64::NAN),
            m.normalized_loss.median,
            m.normalized_loss.p5,
            m.normalized_loss.p25,
            m.normalized_loss.p75,
            m.normalized_loss.p95,
            m.error.median,
            c,
            cp,
            tip,
            k,
            nu
        );
    }
    s
}

/// Writes [`bench_csv`] to `path` (atomically: the whole file or none).
///
/// # Errors
/// [`IoError::Io`] naming the file.
pub fn write_bench_csv(report: &BenchReport, path: &Path) -> Result<(), IoError> {
    fastrod_io::atomic::write_bytes(path, bench_csv(report).as_bytes())
}
