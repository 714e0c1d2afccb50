//! The BR2 motion of the reference publication's live experiment (Testbed II): bend, add
//! twist, release the bend, release the twist, three times — the schedule the live demo
//! simulates and replays.

use crate::protocol::{Protocol, RunSpec};
use crate::schedule::Schedule;

/// Length of one cycle of [`br2_inference_schedule`] \[s\].
pub const BR2_INFERENCE_CYCLE: f64 = 8.0;

/// The instants within a cycle \[s\] of its three postures: pure bend (the bend held,
/// no twist yet), bend + twist (both held), pure twist (the bend released, the twist
/// held).
pub const BR2_INFERENCE_POSTURES: [(&str, f64); 3] = [
    ("pure bend", 1.9),
    ("bend + twist", 3.9),
    ("pure twist", 5.9),
];

/// The Testbed II inference motion of the BR2 arm, `cycles` times in a row. Per cycle of
/// [`BR2_INFERENCE_CYCLE`] = 8 s, in psi, each change a linear ramp over 1.5 s:
/// ```text
/// t ∈ [0, 1.5]    bend       0 → 30     (pure bend)
/// t ∈ [2, 3.5]    twist_cw   0 → 25     (bend + twist)
/// t ∈ [4, 5.5]    bend      30 → 0      (pure twist)
/// t ∈ [6, 7.5]    twist_cw  25 → 0      (rest until 8 s)
/// ```
/// The publication describes the sequence (bend, add twist, release the bend, release the
/// twist, three times); the pressures are the BR2 dataset's largest (30 psi bend, 25 psi
/// twist) and the timing leaves each posture held for half a second.
#[must_use]
pub fn br2_inference_schedule(cycles: usize) -> Schedule {
    let mut bend = vec![(0.0, 0.0)];
    let mut twist = vec![(0.0, 0.0)];
    for c in 0..cycles {
        let t0 = c as f64 * BR2_INFERENCE_CYCLE;
        if c > 0 {
            bend.push((t0, 0.0));
        }
        bend.extend([(t0 + 1.5, 30.0), (t0 + 4.0, 30.0), (t0 + 5.5, 0.0)]);
        twist.extend([
            (t0 + 2.0, 0.0),
            (t0 + 3.5, 25.0),
            (t0 + 6.0, 25.0),
            (t0 + 7.5, 0.0),
        ]);
    }
    Schedule::from_keyframes(&[("bend", bend), ("twist_cw", twist)])
}

/// [`br2_inference_schedule`] as a protocol of one run lasting `cycles` cycles.
#[must_use]
pub fn br2_inference_protocol(cycles: usize) -> Protocol {
    Protocol {
        name: "br2-inference".into(),
        runs: vec![RunSpec {
            name: format!("BR2 inference (Testbed II), {cycles} cycle(s)"),
            schedule: br2_inference_schedule(cycles),
            duration: cycles.max(1) as f64 * BR2_INFERENCE_CYCLE,
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_cycles_of_bend_twist_release() {
        let s = br2_inference_schedule(3);
        let bend = s.signal("bend").unwrap();
        let twist = s.signal("twist_cw").unwrap();
        for c in 0..3 {
            let t0 = c as f64 * BR2_INFERENCE_CYCLE;
            let at = |t: f64| (bend.value(t0 + t), twist.value(t0 + t));
            assert_eq!(at(0.0), (0.0, 0.0));
            assert_eq!(at(0.75), (15.0, 0.0));
            let [(_, bend_only), (_, both), (_, twist_only)] = BR2_INFERENCE_POSTURES;
            assert_eq!(at(bend_only), (30.0, 0.0));
            assert_eq!(at(both), (30.0, 25.0));
            assert_eq!(at(twist_only), (0.0, 25.0));
            assert_eq!(at(7.9), (0.0, 0.0));
        }
        let p = br2_inference_protocol(3);
        assert_eq!(p.runs.len(), 1);
        assert_eq!(p.simulated_seconds(), 24.0);
    }
}
