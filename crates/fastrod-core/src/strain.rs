//! Strain fields on the staggered grid: curvature `κ` on the Voronoi points, shear/stretch
//! `ν` on the elements (docs/conventions.md §1).

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::linalg::Vec3;

/// One of the six strain components `ε = (κ1, κ2, κ3, ν1, ν2, ν3)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StrainComponent {
    /// Bending about `d1` [1/m].
    Kappa1,
    /// Bending about `d2` [1/m].
    Kappa2,
    /// Twist about `d3` [1/m].
    Kappa3,
    /// Shear along `d1` [-].
    Nu1,
    /// Shear along `d2` [-].
    Nu2,
    /// Stretch along `d3` [-] (1 at rest).
    Nu3,
}

impl StrainComponent {
    /// All six, in the order `κ1, κ2, κ3, ν1, ν2, ν3`.
    pub const ALL: [StrainComponent; 6] = [
        StrainComponent::Kappa1,
        StrainComponent::Kappa2,
        StrainComponent::Kappa3,
        StrainComponent::Nu1,
        StrainComponent::Nu2,
        StrainComponent::Nu3,
    ];

    /// Position in [`StrainComponent::ALL`].
    #[must_use]
    pub fn index(self) -> usize {
        self as usize
    }

    /// Whether this is a curvature (lives on the `n − 1` Voronoi points).
    #[must_use]
    pub fn is_curvature(self) -> bool {
        self.index() < 3
    }

    /// Which vector entry (0, 1, 2) of `κ` or `ν` this is.
    #[must_use]
    pub fn axis(self) -> usize {
        self.index() % 3
    }

    /// File and CLI name: `kappa1` … `nu3`.
    #[must_use]
    pub fn name(self) -> &'static str {
        ["kappa1", "kappa2", "kappa3", "nu1", "nu2", "nu3"][self.index()]
    }

    /// Parses a [`name`](Self::name).
    #[must_use]
    pub fn from_name(name: &str) -> Option<StrainComponent> {
        StrainComponent::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Number of grid points of this component on an `n`-element rod.
    #[must_use]
    pub fn grid_len(self, elements: usize) -> usize {
        if self.is_curvature() {
            elements - 1
        } else {
            elements
        }
    }
}

impl std::fmt::Display for StrainComponent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which strain components are free (reconstructed); the rest stay at their rest value.
/// Serialised as a list of component names, e.g. `["kappa1", "kappa2", "kappa3"]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct StrainMask(pub [bool; 6]);

impl StrainMask {
    /// All six components free.
    pub const ALL: StrainMask = StrainMask([true; 6]);
    /// Bend and twist only (an inextensible, unshearable arm: `ν = ν°`).
    pub const BEND_TWIST: StrainMask = StrainMask([true, true, true, false, false, false]);

    /// Whether `c` is free.
    #[must_use]
    pub fn contains(self, c: StrainComponent) -> bool {
        self.0[c.index()]
    }

    /// The free components in order.
    pub fn components(self) -> impl Iterator<Item = StrainComponent> {
        StrainComponent::ALL
            .into_iter()
            .filter(move |c| self.contains(*c))
    }

    /// Number of free components.
    #[must_use]
    pub fn count(self) -> usize {
        self.0.iter().filter(|b| **b).count()
    }

    /// Whether any `ν` component is free.
    #[must_use]
    pub fn any_nu(self) -> bool {
        self.0[3] || self.0[4] || self.0[5]
    }

    /// Whether any `κ` component is free.
    #[must_use]
    pub fn any_kappa(self) -> bool {
        self.0[0] || self.0[1] || self.0[2]
    }

    /// The mask as a 3-vector of 0/1 factors for `κ` (`nu = false`) or `ν` (`nu = true`).
    #[must_use]
    pub fn factors(self, nu: bool) -> Vec3 {
        let o = if nu { 3 } else { 0 };
        Vec3(core::array::from_fn(
            |i| if self.0[o + i] { 1.0 } else { 0.0 },
        ))
    }
}

impl Serialize for StrainMask {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let names: Vec<&str> = self.components().map(StrainComponent::name).collect();
        names.serialize(s)
    }
}

impl<'de> Deserialize<'de> for StrainMask {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let names = Vec::<String>::deserialize(d)?;
        let mut mask = [false; 6];
        for n in &names {
            let c = StrainComponent::from_name(n).ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "unknown strain component `{n}`: use kappa1, kappa2, kappa3, nu1, nu2, nu3"
                ))
            })?;
            mask[c.index()] = true;
        }
        Ok(StrainMask(mask))
    }
}

/// A strain field: `kappa` (n − 1 Voronoi points, per rest length, material frame) and
/// `nu` (n elements, material frame; `e3` at rest).
///
/// The same layout carries gradients `∂J/∂κ`, `∂J/∂ν` (see
/// [`Objective::value_and_gradient`](crate::Objective::value_and_gradient)).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Strain {
    /// Curvature and twist `κ_i`, `i = 0..n−1`.
    pub kappa: Vec<Vec3>,
    /// Shear and stretch `ν_k`, `k = 0..n`.
    pub nu: Vec<Vec3>,
}

impl Strain {
    /// The straight, unstretched rod: `κ = 0`, `ν = e3`.
    #[must_use]
    pub fn straight(elements: usize) -> Strain {
        Strain {
            kappa: vec![Vec3::ZERO; elements - 1],
            nu: vec![Vec3::Z; elements],
        }
    }

    /// All zeros (the layout of a gradient).
    #[must_use]
    pub fn zeros(elements: usize) -> Strain {
        Strain {
            kappa: vec![Vec3::ZERO; elements - 1],
            nu: vec![Vec3::ZERO; elements],
        }
    }

    /// Constant strains `κ`, `ν` along the whole rod.
    #[must_use]
    pub fn uniform(elements: usize, kappa: Vec3, nu: Vec3) -> Strain {
        Strain {
            kappa: vec![kappa; elements - 1],
            nu: vec![nu; elements],
        }
    }

    /// Number of elements `n`.
    #[must_use]
    pub fn elements(&self) -> usize {
        self.nu.len()
    }

    /// Value of component `c` at grid point `i`.
    #[must_use]
    pub fn get(&self, c: StrainComponent, i: usize) -> f64 {
        if c.is_curvature() {
            self.kappa[i][c.axis()]
        } else {
            self.nu[i][c.axis()]
        }
    }

    /// Mutable access to component `c` at grid point `i`.
    pub fn get_mut(&mut self, c: StrainComponent, i: usize) -> &mut f64 {
        if c.is_curvature() {
            &mut self.kappa[i][c.axis()]
        } else {
            &mut self.nu[i][c.axis()]
        }
    }

    /// Whether every entry is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.kappa.iter().chain(&self.nu).all(|v| v.is_finite())
    }

    /// Sets every entry to zero, keeping the layout.
    pub fn fill_zero(&mut self) {
        self.kappa.fill(Vec3::ZERO);
        self.nu.fill(Vec3::ZERO);
    }

    /// Largest absolute difference to `other` over all entries.
    #[must_use]
    pub fn max_abs_diff(&self, other: &Strain) -> f64 {
        self.kappa
            .iter()
            .zip(&other.kappa)
            .chain(self.nu.iter().zip(&other.nu))
            .map(|(a, b)| (*a - *b).max_abs())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_serialises_as_names() {
        let json = serde_json::to_string(&StrainMask::BEND_TWIST).unwrap();
        assert_eq!(json, r#"["kappa1","kappa2","kappa3"]"#);
        let back: StrainMask = serde_json::from_str(&json).unwrap();
        assert_eq!(back, StrainMask::BEND_TWIST);
        let err = serde_json::from_str::<StrainMask>(r#"["kappa4"]"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("kappa4") && err.contains("nu3"), "{err}");
    }

    #[test]
    fn components_index_their_grids() {
        let mut s = Strain::straight(5);
        assert_eq!(StrainComponent::Kappa2.grid_len(5), 4);
        assert_eq!(StrainComponent::Nu3.grid_len(5), 5);
        *s.get_mut(StrainComponent::Kappa3, 3) = 2.0;
        assert_eq!(s.kappa[3][2], 2.0);
        assert_eq!(s.get(StrainComponent::Nu3, 4), 1.0);
        assert_eq!(
            StrainComponent::from_name("nu2"),
            Some(StrainComponent::Nu2)
        );
    }
}
