//! Where a marker sits on the staggered grid (docs/conventions.md §3).

/// Where the orientation of a marker comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OrientationSource {
    /// `s ≤ c_0`: the base frame `R_0`.
    Base,
    /// `c_i ≤ s < c_{i+1}`: `R(s) = R_i · Exp(h·κ_i)`, `h = s − c_i ∈ [0, D0_i)`.
    Between {
        /// Voronoi index `i` (frame `i` and curvature `κ_i`).
        voronoi: usize,
        /// Arc length past the centre of element `i` \[m\].
        h: f64,
    },
    /// `s ≥ c_{n−1}`: the last element's frame `R_{n−1}`.
    Tip,
}

/// A marker's place on the grid, computed once from its arc length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerLocation {
    /// Arc length `s_m` \[m\].
    pub arc_length: f64,
    /// Element `k` whose segment holds the marker: `s_node[k] < s_m ≤ s_node[k+1]`.
    pub element: usize,
    /// `a = s_m − s_node[k] ∈ (0, l0_k]`, so that `x(s_m) = x_k + a·R_k·ν_k` \[m\].
    pub offset: f64,
    /// Where its orientation comes from.
    pub orientation: OrientationSource,
}

impl MarkerLocation {
    /// Locates `s` on a grid with node arc lengths `s_node` (n + 1) and element centres
    /// `centre` (n). `s` must lie in `(0, L]`.
    #[must_use]
    pub fn locate(s: f64, s_node: &[f64], centre: &[f64]) -> MarkerLocation {
        let n = centre.len();
        // element k with s_node[k] < s <= s_node[k+1]
        let mut element = s_node[1..].partition_point(|&sn| sn < s);
        element = element.min(n - 1);
        let offset = s - s_node[element];
        let orientation = if s <= centre[0] {
            OrientationSource::Base
        } else if s >= centre[n - 1] {
            OrientationSource::Tip
        } else {
            // i with c_i <= s < c_{i+1}
            let i = centre.partition_point(|&c| c <= s) - 1;
            OrientationSource::Between {
                voronoi: i,
                h: s - centre[i],
            }
        };
        MarkerLocation {
            arc_length: s,
            element,
            offset,
            orientation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_nodes_centres_and_ends() {
        let s_node = [0.0, 1.0, 2.0, 3.0];
        let centre = [0.5, 1.5, 2.5];
        let m = MarkerLocation::locate(3.0, &s_node, &centre);
        assert_eq!(
            (m.element, m.offset, m.orientation),
            (2, 1.0, OrientationSource::Tip)
        );
        let m = MarkerLocation::locate(1.0, &s_node, &centre);
        assert_eq!(m.element, 0);
        assert_eq!(m.offset, 1.0);
        assert_eq!(
            m.orientation,
            OrientationSource::Between { voronoi: 0, h: 0.5 }
        );
        let m = MarkerLocation::locate(0.25, &s_node, &centre);
        assert_eq!((m.element, m.orientation), (0, OrientationSource::Base));
        let m = MarkerLocation::locate(1.5, &s_node, &centre);
        assert_eq!(
            m.orientation,
            OrientationSource::Between { voronoi: 1, h: 0.0 }
        );
        let m = MarkerLocation::locate(2.7, &s_node, &centre);
        assert_eq!((m.element, m.orientation), (2, OrientationSource::Tip));
    }
}
