//! PyElastica's two staggered-grid operators (`elastica/_calculus.py`; docs/models.md §3.3–3.4).

use fastrod_core::Vec3;

/// The difference `Δʰ` from m values to m + 1 points (`_two_point_difference`):
/// ```text
/// out_0 = in_0,   out_j = in_j − in_{j−1} (0 < j < m),   out_m = −in_{m−1}
/// ```
///
/// # Panics
/// If `out.len() != input.len() + 1`.
#[inline]
pub fn difference(input: &[Vec3], out: &mut [Vec3]) {
    let m = input.len();
    assert_eq!(out.len(), m + 1, "Δʰ maps m values to m + 1 points");
    out[0] = input[0];
    for j in 1..m {
        out[j] = input[j] - input[j - 1];
    }
    out[m] = -input[m - 1];
}

/// The trapezoid `Aʰ` from m values to m + 1 points (`_trapezoidal`):
/// ```text
/// out_0 = ½ in_0,   out_j = ½(in_j + in_{j−1}) (0 < j < m),   out_m = ½ in_{m−1}
/// ```
///
/// # Panics
/// If `out.len() != input.len() + 1`.
#[inline]
pub fn trapezoid(input: &[Vec3], out: &mut [Vec3]) {
    let m = input.len();
    assert_eq!(out.len(), m + 1, "Aʰ maps m values to m + 1 points");
    out[0] = input[0] * 0.5;
    for j in 1..m {
        out[j] = (input[j] + input[j - 1]) * 0.5;
    }
    out[m] = input[m - 1] * 0.5;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operators_on_three_values() {
        let a = [Vec3::X, Vec3::Y * 2.0, Vec3::Z * 3.0];
        let mut d = [Vec3::ZERO; 4];
        difference(&a, &mut d);
        assert_eq!(
            d,
            [
                Vec3::X,
                Vec3::Y * 2.0 - Vec3::X,
                Vec3::Z * 3.0 - Vec3::Y * 2.0,
                -(Vec3::Z * 3.0)
            ]
        );
        let mut t = [Vec3::ZERO; 4];
        trapezoid(&a, &mut t);
        assert_eq!(t[0], Vec3::X * 0.5);
        assert_eq!(t[3], Vec3::Z * 1.5);
        // Δʰ sums to zero: internal forces are balanced
        let s = d.iter().fold(Vec3::ZERO, |s, v| s + *v);
        assert_eq!(s, Vec3::ZERO);
    }
}
