//! Colours shared by the page and the snapshots.

use crate::scene::{LayerRole, Scene};

/// An sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// `#rrggbb`.
    #[must_use]
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }

    /// Mixed with white by `amount` ∈ [0, 1].
    #[must_use]
    pub fn lighter(self, amount: f64) -> Rgb {
        let mix = |c: u8| (f64::from(c) + (255.0 - f64::from(c)) * amount).round() as u8;
        Rgb(mix(self.0), mix(self.1), mix(self.2))
    }

    /// Scaled towards black by `amount` ∈ [0, 1].
    #[must_use]
    pub fn darker(self, amount: f64) -> Rgb {
        let mix = |c: u8| (f64::from(c) * (1.0 - amount)).round() as u8;
        Rgb(mix(self.0), mix(self.1), mix(self.2))
    }
}

/// Arms that are solved or simulated (Tableau 10: distinct on screen and in print).
const ARMS: [Rgb; 8] = [
    Rgb(31, 119, 180),
    Rgb(255, 127, 14),
    Rgb(44, 160, 44),
    Rgb(214, 39, 40),
    Rgb(148, 103, 189),
    Rgb(140, 86, 75),
    Rgb(227, 119, 194),
    Rgb(188, 189, 34),
];
/// Ground truth: greys.
const TRUTH: [Rgb; 3] = [Rgb(90, 90, 90), Rgb(130, 120, 100), Rgb(100, 120, 130)];
/// Measured markers: near-black.
const MARKERS: [Rgb; 3] = [Rgb(25, 25, 25), Rgb(90, 40, 20), Rgb(20, 60, 90)];

/// The colour of layer `index`: arms in palette order, truths grey, markers near-black;
/// a dataset shown as the reference of estimates is drawn as a truth.
#[must_use]
pub fn layer_color(scene: &Scene, index: usize) -> Rgb {
    let layers = scene.layers();
    let reference = scene.reference();
    let truth_like = |i: usize| layers[i].role == LayerRole::Truth || reference == Some(i);
    let rank = |pred: &dyn Fn(usize) -> bool| (0..index).filter(|&i| pred(i)).count();
    if layers[index].role == LayerRole::Markers {
        let k = rank(&|i| layers[i].role == LayerRole::Markers);
        return MARKERS[k % MARKERS.len()];
    }
    if truth_like(index) {
        return TRUTH[rank(&truth_like) % TRUTH.len()];
    }
    let k = rank(&|i| layers[i].role != LayerRole::Markers && !truth_like(i));
    ARMS[k % ARMS.len()]
}

/// Whether layer `index` is drawn as a truth (translucent, the reference style).
#[must_use]
pub fn is_truth_like(scene: &Scene, index: usize) -> bool {
    scene.layers()[index].role == LayerRole::Truth || scene.reference() == Some(index)
}
