//! The forward (tangent) sweep of the marker Jacobian through a linear strain map, chunk
//! by chunk of columns (the recursion in the [parent module](super)'s documentation).

use crate::arm::{Arm, OrientationSource};
use crate::linalg::Vec3;
use crate::linalg::fused::{self, madd};
use crate::linear_map::LinearStrainMap;
use crate::objective::mismatch::Workspace;
use std::ops::Range;

use crate::strain::StrainComponent;

use super::{MarkerJacobian, hull};

/// Doubles per element in the sweep's scratch: `W_k` (9), `N_k` (9), `Δx_k` (3).
const PER_ELEMENT: usize = 21;

crate::dispatch_fma!(
    prepare_elements,
    prepare_elements_body,
    (arm: &Arm, kappa_active: bool, nu_active: bool, ws: &mut Workspace) -> ()
);

/// The per-element matrices of the tangent sweep, once for all chunks of columns:
/// ```text
/// W_k = D0_k·R_{k+1}·Jr(D0_k κ_k)      (δκ_k → spatial rotation of frames k+1…)
/// N_k = l0_k·R_k                        (δν_k → displacement of nodes k+1…)
/// Δx_k = x_{k+1} − x_k
/// ```
#[inline(always)]
fn prepare_elements_body<const F: bool>(
    arm: &Arm,
    kappa_active: bool,
    nu_active: bool,
    ws: &mut Workspace,
) {
    let n = arm.elements();
    let l0 = arm.rest_lengths();
    let d0 = arm.rest_voronoi_lengths();
    ws.tangent.resize(n * PER_ELEMENT, 0.0);
    let posture = &ws.posture;
    for (k, e) in ws.tangent.chunks_exact_mut(PER_ELEMENT).enumerate() {
        if kappa_active && k + 1 < n {
            let w = fused::mat_mul::<F>(&posture.lab_from_material[k + 1], &ws.step_jacobian[k])
                * d0[k];
            e[..9].copy_from_slice(w.0.as_flattened());
        }
        if nu_active {
            let m = posture.lab_from_material[k] * l0[k];
            e[9..18].copy_from_slice(m.0.as_flattened());
        }
        e[18..].copy_from_slice(&(posture.position[k + 1] - posture.position[k]).0);
    }
}

/// The forward (tangent) sweep, chunk by chunk of at most [`CHUNK`] columns: the running
/// tangents `δφ`, `δx` of a chunk stay in registers over the whole arm.
pub(super) fn tangent_sweep(
    arm: &Arm,
    map: &LinearStrainMap,
    ws: &mut Workspace,
    jac: &mut MarkerJacobian,
) {
    let p = map.parameters();
    assert_eq!(
        jac.parameters, p,
        "Jacobian buffer for {} parameters, map has {p}",
        jac.parameters
    );
    assert_eq!(
        jac.position.len(),
        arm.marker_count() * 3 * p,
        "Jacobian buffer for another marker count"
    );
    let (kappa_active, nu_active) = map.changes();
    let kappa_spans = [0, 1, 2].map(|a| map.span(StrainComponent::ALL[a]));
    let nu_spans = [3, 4, 5].map(|a| map.span(StrainComponent::ALL[a]));
    // only the κ columns rotate frames (δφ is zero outside `rotating`); only the ν columns
    // stretch and shear
    let rotating = if kappa_active {
        hull(&kappa_spans)
    } else {
        0..0
    };
    let stretching = if nu_active { hull(&nu_spans) } else { 0..0 };
    prepare_elements(arm, kappa_active, nu_active, ws);
    jac.position.fill(0.0);
    jac.rotation.fill(0.0);
    let overlap = rotating.start < stretching.end && stretching.start < rotating.end;
    let segments = if overlap {
        [
            rotating.start.min(stretching.start)..rotating.end.max(stretching.end),
            0..0,
        ]
    } else {
        [rotating, stretching]
    };
    let fma = crate::cpu::has_avx2_fma();
    let ws = &*ws;
    for seg in segments {
        let mut j0 = seg.start;
        while j0 < seg.end {
            let width = (seg.end - j0).min(CHUNK);
            let cols = j0..j0 + width;
            let touches = |spans: &[Range<usize>; 3]| {
                spans
                    .clone()
                    .map(|s| s.start < cols.end && cols.start < s.end)
            };
            let chunk = Chunk {
                start: j0,
                kappa_axes: if kappa_active {
                    touches(&kappa_spans)
                } else {
                    [false; 3]
                },
                nu_axes: if nu_active {
                    touches(&nu_spans)
                } else {
                    [false; 3]
                },
            };
            match width {
                8 => sweep_chunk_dispatch::<8>(fma, arm, map, ws, &chunk, jac),
                7 => sweep_chunk_dispatch::<7>(fma, arm, map, ws, &chunk, jac),
                6 => sweep_chunk_dispatch::<6>(fma, arm, map, ws, &chunk, jac),
                5 => sweep_chunk_dispatch::<5>(fma, arm, map, ws, &chunk, jac),
                4 => sweep_chunk_dispatch::<4>(fma, arm, map, ws, &chunk, jac),
                3 => sweep_chunk_dispatch::<3>(fma, arm, map, ws, &chunk, jac),
                2 => sweep_chunk_dispatch::<2>(fma, arm, map, ws, &chunk, jac),
                _ => sweep_chunk_dispatch::<1>(fma, arm, map, ws, &chunk, jac),
            }
            j0 += width;
        }
    }
}

/// [`sweep_chunk`] compiled for AVX2 + FMA when `fma`, each chunk width in its own function
/// (the vectoriser handles one width at a time well).
#[inline]
fn sweep_chunk_dispatch<const W: usize>(
    fma: bool,
    arm: &Arm,
    map: &LinearStrainMap,
    ws: &Workspace,
    chunk: &Chunk,
    jac: &mut MarkerJacobian,
) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn fused<const W: usize>(
            arm: &Arm,
            map: &LinearStrainMap,
            ws: &Workspace,
            chunk: &Chunk,
            jac: &mut MarkerJacobian,
        ) {
            sweep_chunk::<true, W>(arm, map, ws, chunk, jac);
        }
        if fma {
            // SAFETY: `fma` says the CPU has the features `fused` is compiled for.
            return unsafe { fused::<W>(arm, map, ws, chunk, jac) };
        }
    }
    let _ = fma;
    sweep_chunk::<false, W>(arm, map, ws, chunk, jac);
}

/// Columns per chunk of the sweep (two AVX registers per row).
const CHUNK: usize = 8;

/// A chunk of columns `start..start + W` and the strain axes its columns change.
struct Chunk {
    start: usize,
    kappa_axes: [bool; 3],
    nu_axes: [bool; 3],
}

/// Rows `b` of a `3 × p` map block at the chunk's columns.
#[inline(always)]
fn block_rows<const W: usize>(block: &[f64], p: usize, j0: usize) -> [&[f64; W]; 3] {
    [0, 1, 2].map(|b| {
        block[b * p + j0..b * p + j0 + W]
            .try_into()
            .expect("chunk inside the row")
    })
}

/// `acc[a] += Σ_b M[a][b]·rows[b]` over the axes `b` the chunk has.
#[inline(always)]
fn add_mat_rows<const F: bool, const W: usize>(
    acc: &mut [[f64; W]; 3],
    m: &[f64],
    rows: [&[f64; W]; 3],
    axes: &[usize],
) {
    for &b in axes {
        let r = rows[b];
        for a in 0..3 {
            let f = m[3 * a + b];
            for i in 0..W {
                acc[a][i] = madd::<F>(f, r[i], acc[a][i]);
            }
        }
    }
}

/// `acc += t × v` column by column.
#[inline(always)]
fn add_cross_rows<const F: bool, const W: usize>(
    acc: &mut [[f64; W]; 3],
    t: &[[f64; W]; 3],
    v: Vec3,
) {
    let [v0, v1, v2] = v.0;
    for i in 0..W {
        acc[0][i] = madd::<F>(t[1][i], v2, madd::<F>(-t[2][i], v1, acc[0][i]));
        acc[1][i] = madd::<F>(t[2][i], v0, madd::<F>(-t[0][i], v2, acc[1][i]));
        acc[2][i] = madd::<F>(t[0][i], v1, madd::<F>(-t[1][i], v0, acc[2][i]));
    }
}

/// Writes a chunk of the three rows of a marker block.
#[inline(always)]
fn store_rows<const W: usize>(out: &mut [f64], p: usize, j0: usize, rows: &[[f64; W]; 3]) {
    for (a, r) in rows.iter().enumerate() {
        out[a * p + j0..a * p + j0 + W].copy_from_slice(r);
    }
}

/// The running tangents of a chunk: `δφ_k`, `δx_k` at the current element.
struct Tangents<const W: usize> {
    dphi: [[f64; W]; 3],
    dx: [[f64; W]; 3],
}

/// The axes of `flags` that are set, as a list.
fn active_axes(flags: [bool; 3]) -> ([usize; 3], usize) {
    let mut out = [0; 3];
    let mut count = 0;
    for (a, f) in flags.iter().enumerate() {
        if *f {
            out[count] = a;
            count += 1;
        }
    }
    (out, count)
}

#[inline(always)]
fn sweep_chunk<const F: bool, const W: usize>(
    arm: &Arm,
    map: &LinearStrainMap,
    ws: &Workspace,
    chunk: &Chunk,
    jac: &mut MarkerJacobian,
) {
    let rotates = chunk.kappa_axes.contains(&true);
    let stretches = chunk.nu_axes.contains(&true);
    match (rotates, stretches) {
        (true, false) => sweep_chunk_kind::<F, W, true, false>(arm, map, ws, chunk, jac),
        (false, true) => sweep_chunk_kind::<F, W, false, true>(arm, map, ws, chunk, jac),
        (true, true) => sweep_chunk_kind::<F, W, true, true>(arm, map, ws, chunk, jac),
        // columns that change nothing have a zero Jacobian (already filled)
        (false, false) => {}
    }
}

/// The element where marker `m`'s orientation attaches (its span, or the tip frame).
fn orientation_element(arm: &Arm, m: usize) -> usize {
    match arm.markers()[m].orientation {
        OrientationSource::Between { voronoi, .. } => voronoi,
        OrientationSource::Tip | OrientationSource::Base => arm.elements() - 1,
    }
}

/// One chunk over the whole arm: tight, branch-free runs of elements between the marker
/// events (`ROT`: the chunk has κ columns, `STR`: ν columns).
#[inline(always)]
fn sweep_chunk_kind<const F: bool, const W: usize, const ROT: bool, const STR: bool>(
    arm: &Arm,
    map: &LinearStrainMap,
    ws: &Workspace,
    chunk: &Chunk,
    jac: &mut MarkerJacobian,
) {
    let n = arm.elements();
    let p = map.parameters();
    let j0 = chunk.start;
    let (kappa_list, kappa_count) = active_axes(chunk.kappa_axes);
    let (nu_list, nu_count) = active_axes(chunk.nu_axes);
    let (kappa_axes, nu_axes) = (&kappa_list[..kappa_count], &nu_list[..nu_count]);
    let markers = arm.markers();
    let posture = &ws.posture;
    let mut t = Tangents::<W> {
        dphi: [[0.0; W]; 3],
        dx: [[0.0; W]; 3],
    };
    let mut pos_cursor = 0;
    // markers that see the fixed base frame keep a zero rotation Jacobian
    let mut rot_cursor = markers
        .iter()
        .take_while(|m| m.orientation == OrientationSource::Base)
        .count();
    let mut k = 0;
    loop {
        let next_pos = markers.get(pos_cursor).map_or(n, |m| m.element);
        let next_rot = if rot_cursor < markers.len() {
            orientation_element(arm, rot_cursor)
        } else {
            n
        };
        let event = next_pos.min(next_rot);
        advance::<F, W, ROT, STR>(&mut t, map, ws, j0, k..event, kappa_axes, nu_axes);
        if event == n {
            break;
        }
        k = event;
        // position markers in element k: δx(s) = δx_k + δφ_k × (x(s) − x_k) + a·R_k·δν_k
        while pos_cursor < markers.len() && markers[pos_cursor].element == k {
            let m = pos_cursor;
            pos_cursor += 1;
            let mut out = t.dx;
            if ROT {
                let lever = ws.marker_pose[m].position - posture.position[k];
                add_cross_rows::<F, W>(&mut out, &t.dphi, lever);
            }
            if STR {
                let rk = posture.lab_from_material[k] * markers[m].offset;
                let rows = block_rows::<W>(map.nu_block(k), p, j0);
                add_mat_rows::<F, W>(&mut out, rk.0.as_flattened(), rows, nu_axes);
            }
            store_rows(&mut jac.position[m * 3 * p..(m + 1) * 3 * p], p, j0, &out);
        }
        // orientation markers on frame k: δφ(s) = δφ_k + R(s)·Jr(h κ_k)·h·δκ_k between
        // centres, δφ_{n−1} past the last one
        while rot_cursor < markers.len() && orientation_element(arm, rot_cursor) == k {
            let m = rot_cursor;
            rot_cursor += 1;
            let mut out = t.dphi;
            if let OrientationSource::Between { h, .. } = markers[m].orientation
                && ROT
            {
                let w = ws.marker_pose[m].lab_from_material * ws.marker_step[m].1 * h;
                let rows = block_rows::<W>(map.kappa_block(k), p, j0);
                add_mat_rows::<F, W>(&mut out, w.0.as_flattened(), rows, kappa_axes);
            }
            store_rows(&mut jac.rotation[m * 3 * p..(m + 1) * 3 * p], p, j0, &out);
        }
    }
}

/// Advances a chunk's tangents over the elements `ks`:
/// `δx_{k+1} = δx_k + δφ_k × Δx_k + N_k·δν_k`, `δφ_{k+1} = δφ_k + W_k·δκ_k`.
#[inline(always)]
fn advance<const F: bool, const W: usize, const ROT: bool, const STR: bool>(
    t: &mut Tangents<W>,
    map: &LinearStrainMap,
    ws: &Workspace,
    j0: usize,
    ks: Range<usize>,
    kappa_axes: &[usize],
    nu_axes: &[usize],
) {
    let p = map.parameters();
    let last = ws.posture.elements() - 1;
    let (mut dphi, mut dx) = (t.dphi, t.dx);
    for k in ks {
        let e = &ws.tangent[k * PER_ELEMENT..(k + 1) * PER_ELEMENT];
        if ROT {
            add_cross_rows::<F, W>(&mut dx, &dphi, Vec3::new(e[18], e[19], e[20]));
        }
        if STR {
            let rows = block_rows::<W>(map.nu_block(k), p, j0);
            add_mat_rows::<F, W>(&mut dx, &e[9..18], rows, nu_axes);
        }
        if ROT && k < last {
            let rows = block_rows::<W>(map.kappa_block(k), p, j0);
            add_mat_rows::<F, W>(&mut dphi, &e[..9], rows, kappa_axes);
        }
    }
    (t.dphi, t.dx) = (dphi, dx);
}
