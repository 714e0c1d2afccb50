//! Library errors in command-line terms: the libraries name a setting as their API spells
//! it (`` `TrainOptions::epochs` ``, `` `ReconstructorOptions::lm.max_iterations` ``), the
//! command line as its user types it (`` `--epochs` ``, `` `--lm-iterations` ``).

/// Each library setting (as error messages write it, in backticks) and the flag that sets
/// it.
const FLAGS: &[(&str, &str)] = &[
    // fastrod-learn: reduce, sample, train
    ("BasisOptions::components", "--components"),
    ("BasisOptions::frame_stride", "--every"),
    ("SampleOptions::count", "--count"),
    ("SampleOptions::noise", "--noise-position/--noise-angle"),
    ("TrainOptions::hidden", "--hidden"),
    ("TrainOptions::epochs", "--epochs"),
    ("TrainOptions::batch_size", "--batch-size"),
    ("TrainOptions::learning_rate", "--lr"),
    ("TrainOptions::validation_fraction", "--validation"),
    ("TrainOptions::eta", "--eta"),
    ("TrainOptions::seeds", "--seeds"),
    // fastrod-solve: reconstruct, bench reconstruct
    ("Inputs::guess", "--model model.fastrod"),
    ("Inputs::basis", "--basis basis.npz"),
    ("ReconstructorOptions::lm.max_iterations", "--lm-iterations"),
    ("ReconstructorOptions::lm.tolerance", "--lm-tolerance"),
    (
        "ReconstructorOptions::lm.gradient_tolerance",
        "--lm-gradient-tolerance",
    ),
    (
        "ReconstructorOptions::lm.step_tolerance",
        "--lm-step-tolerance",
    ),
    ("ReconstructorOptions::lm.damping", "--lm-damping"),
    ("ReconstructorOptions::lm.huber", "--huber"),
    (
        "ReconstructorOptions::refine.max_iterations",
        "--refine-iterations",
    ),
    (
        "ReconstructorOptions::refine.tolerance",
        "--refine-tolerance",
    ),
    ("ReconstructorOptions::refine.huber", "--huber"),
    ("ReconstructorOptions::fb.step", "--fb-step"),
    ("ReconstructorOptions::fb.tolerance", "--fb-tolerance"),
    ("ReconstructorOptions::fb.max_iterations", "--fb-iterations"),
    ("BenchOptions::lm.max_iterations", "--lm-iterations"),
    ("BenchOptions::lm.tolerance", "--lm-tolerance"),
    (
        "BenchOptions::lm.gradient_tolerance",
        "--lm-gradient-tolerance",
    ),
    ("BenchOptions::lm.step_tolerance", "--lm-step-tolerance"),
    ("BenchOptions::lm.damping", "--lm-damping"),
    ("BenchOptions::lm.huber", "--huber"),
    ("BenchOptions::refine.max_iterations", "--refine-iterations"),
    ("BenchOptions::refine.tolerance", "--refine-tolerance"),
    ("BenchOptions::refine.huber", "--huber"),
    ("BenchOptions::fb.step", "--fb-step"),
    ("BenchOptions::fb.tolerance", "--fb-tolerance"),
    ("BenchOptions::fb.max_iterations", "--fb-iterations"),
    ("BenchOptions::fb_cold_frames", "--fb-cold-frames"),
    ("BenchOptions::fb_warm_frames", "--fb-warm-frames"),
    ("BenchOptions::max_frames", "--frames"),
    ("FbOptions::step", "--fb-step"),
    // fastrod-io
    ("StrainDataset::read_npz(arm)", "--arm <preset|file>"),
    // fastrod-sim: simulate
    ("Protocol::from_path(duration)", "--duration"),
    ("Protocol::from_path(path)", "--schedule"),
    ("RunOptions::dt", "--dt"),
    ("RunOptions::fps", "--fps"),
];

/// `message` with every library setting it names (in backticks) replaced by its
/// command-line flag.
pub fn in_cli_terms(message: &str) -> String {
    let mut out = message.to_string();
    for (setting, flag) in FLAGS {
        let quoted = format!("`{setting}`");
        if out.contains(&quoted) {
            out = out.replace(&quoted, &format!("`{flag}`"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_become_flags_and_the_rest_stays() {
        assert_eq!(
            in_cli_terms("option `TrainOptions::epochs` is 0; train for at least one epoch"),
            "option `--epochs` is 0; train for at least one epoch"
        );
        assert_eq!(
            in_cli_terms(
                "cannot reconstruct `r.npz`: `ReconstructorOptions::refine.tolerance` = 2 is out of range"
            ),
            "cannot reconstruct `r.npz`: `--refine-tolerance` = 2 is out of range"
        );
        // unquoted names and unknown settings are left alone
        let plain = "TrainOptions::epochs and `Unknown::field`";
        assert_eq!(in_cli_terms(plain), plain);
    }

    #[test]
    fn every_setting_has_one_flag() {
        let mut seen = std::collections::HashSet::new();
        for (setting, flag) in FLAGS {
            assert!(seen.insert(*setting), "{setting} twice");
            assert!(flag.starts_with("--"), "{setting}: {flag}");
        }
    }
}
