//! Fixtures of the live crate's integration tests.
#![allow(dead_code)] // each test crate uses its part

use fastrod_core::{Arm, LinearStrainMap, StrainComponent};

/// A small smooth basis of the curvatures: per component κ1, κ2, κ3 the profiles
/// `cos(j·i/n)`, `j = 0 … per_component − 1`, over the `n − 1` curvature points.
pub fn cosine_curvature_basis(arm: &Arm, per_component: usize) -> LinearStrainMap {
    let n = arm.elements();
    let columns: Vec<_> = [
        StrainComponent::Kappa1,
        StrainComponent::Kappa2,
        StrainComponent::Kappa3,
    ]
    .into_iter()
    .flat_map(|c| {
        (0..per_component).map(move |j| {
            (
                c,
                (0..n - 1)
                    .map(|i| (j as f64 * i as f64 / n as f64).cos())
                    .collect(),
            )
        })
    })
    .collect();
    LinearStrainMap::from_component_profiles(arm.rest_strain().clone(), &columns).unwrap()
}
