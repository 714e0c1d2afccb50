//! The muscles' loads (docs/models.md §2.2, [`Muscle`](crate::Muscle)) over whole arrays in
//! structure-of-arrays form: the kernel of the fast stepper and of the controller.
//!
//! The same equations as [`Muscle::for_each_load`](crate::Muscle::for_each_load), written
//! as three plain loops per muscle (positions, the Voronoi term `q_i`, the element loads)
//! over separate coordinate arrays, so that the compiler vectorises them (four elements
//! per instruction with AVX2; the loops are compiled for AVX2 + FMA when the CPU has them,
//! detected once). Divisions become multiplications by reciprocals formed once per step;
//! the results differ from the scalar path at round-off only (tested below).
//! Why by hand: 13 muscles × 100 elements per step dominate the octopus step (a scalar
//! version ran at 10 k steps/s).
//!
//! The loops are bound by the latency of the chain from `ν_m` to `f` more than by their
//! instruction count (measured on Zen 3: replacing the square root and division by
//! multiplications saved only 15 %), so the chain is kept short: the cubic of the
//! force–length curve in Estrin's form with fused multiply-adds, and the factors that do
//! not wait for the square root (`a σ_max A / e`) multiplied first. (An explicit-lane
//! version, one pass over the elements with every muscle summed in registers and `q` made
//! where it is used, was 10–15 % slower than these loops and was not kept.)
//!
//! The stepper evaluates muscles mirrored through the axis (`ρ_b = −ρ_a`: COOMM's muscles
//! at angles `θ` and `θ + π`) as pairs, in one loop that shares their `q` (see
//! [`pair_mirrored`]). Measured on Zen 3, alternating the builds: the all-muscles kernel
//! took 3.8–4.5 µs against 5.3–5.7 µs one muscle at a time (a temporary probe, best of 200
//! blocks of 1000 calls), and the whole step (`examples/octopus_steps`, fastest block)
//! 10.2–10.8 µs against 11.5–12.9 µs with every muscle active, 8.8–9.6 µs against 9.6–10.6 µs
//! with reach-like activations. Three other forms were measured in the probe and not kept:
//! a stencil on `ρ` shared by all muscles instead of each muscle's `q` loop (5.8–6.2 µs:
//! fewer instructions, but one chain too long for the out-of-order window), the same split
//! into three loops (5.8–6.0 µs), and `1/√x` by Newton steps from a bit-level guess instead
//! of the square root and the division (no gain one muscle at a time; 4.8–4.9 µs paired).
//! The controller keeps one muscle at a time and its results bit for bit (with pairs, its
//! iteration counts were the same, and its speed gain was lost in the machine's noise).

// index loops over several arrays of one length: the form the vectoriser takes
#![allow(clippy::needless_range_loop)]

use fastrod_core::Vec3;

use crate::actuators::{FORCE_LENGTH_COEFFICIENTS, MuscleGroup, MuscleKind};

/// One muscle's constants, split by coordinate.
#[derive(Clone, Debug)]
pub(crate) struct MuscleSoa {
    /// `ρ_m,k` per coordinate.
    ratio: [Vec<f64>; 3],
    /// Whether `ρ` is zero everywhere (the transverse muscle: no couple, `ν_m = ν`).
    centred: bool,
    /// Whether `ρ` lies in the cross-section plane (`ρ_3 = 0`, every COOMM muscle): the
    /// terms with `ρ_3` are exact zeros and are skipped (the same results bit for bit).
    planar: bool,
    kind: MuscleKind,
    /// `σ_max A_m,k`.
    stress_area: Vec<f64>,
    /// `a_k σ_max A_m,k` at the activations last set ([`MuscleSet::set_activation`]).
    tension: Vec<f64>,
    /// Whether the activation last set is non-zero somewhere (else the muscle adds exact
    /// zeros and is skipped).
    acting: bool,
    /// `1/l_rest,k`.
    inv_rest_length: Vec<f64>,
    /// Index of the muscle's group.
    pub(crate) group: usize,
    /// A later muscle of the same kind whose `ρ` is this one's mirrored through the axis,
    /// `ρ_b = −ρ_a` (to round-off), if mirrored pairs are evaluated together.
    mirror: Option<usize>,
    /// The earlier muscle whose `mirror` this one is.
    mirror_of: Option<usize>,
}

/// The muscles of some groups, and the scratch of their evaluation.
#[derive(Clone, Debug)]
pub(crate) struct MuscleSet {
    pub(crate) muscles: Vec<MuscleSoa>,
    n: usize,
    /// Scratch: `r_m,k` per coordinate (n), `q_i` shifted by one (n + 1, zeros at the ends).
    r: [Vec<f64>; 3],
    q: [Vec<f64>; 3],
}

/// The state the kernel reads, by coordinate.
pub(crate) struct SoaGeometry<'a> {
    /// `σ_k` (n each).
    pub(crate) sigma: [&'a [f64]; 3],
    /// `κ_i` (n − 1 each).
    pub(crate) kappa: [&'a [f64]; 3],
    /// Current radius `r_k` (n).
    pub(crate) radius: &'a [f64],
    /// `1/e_k` (n).
    pub(crate) inv_dilatation: &'a [f64],
    /// `1/(D0_i e_v,i)` (n − 1).
    pub(crate) inv_voronoi_scale: &'a [f64],
}

impl MuscleSet {
    /// The muscles of `groups`, in order; with `mirrored_pairs`, muscles mirrored through
    /// the axis are evaluated together (see [`pair_mirrored`]).
    pub(crate) fn new(groups: &[&MuscleGroup], n: usize, mirrored_pairs: bool) -> MuscleSet {
        let mut muscles = Vec::new();
        for (gi, g) in groups.iter().enumerate() {
            for m in &g.muscles {
                let ratio = core::array::from_fn(|a| m.ratio.iter().map(|r| r[a]).collect());
                muscles.push(MuscleSoa {
                    centred: m.ratio.iter().all(|r| *r == Vec3::ZERO),
                    planar: m.ratio.iter().all(|r| r[2] == 0.0),
                    ratio,
                    kind: m.kind,
                    stress_area: m.rest_area.iter().map(|a| m.max_stress * a).collect(),
                    tension: vec![0.0; n],
                    acting: false,
                    inv_rest_length: m.rest_length.iter().map(|l| 1.0 / l).collect(),
                    group: gi,
                    mirror: None,
                    mirror_of: None,
                });
            }
        }
        if mirrored_pairs {
            pair_mirrored(&mut muscles);
        }
        MuscleSet {
            muscles,
            n,
            r: core::array::from_fn(|_| vec![0.0; n]),
            q: core::array::from_fn(|_| vec![0.0; n + 1]),
        }
    }

    /// Sets the activation `a_k` (n) of the muscles of group `group` (idle, adding nothing,
    /// until set): their tensions `a_k σ_max A_k` are made here, once per change, and
    /// whether they act at all. (Testing the activations and multiplying `a σ_max A` in the
    /// kernel, every step, took 6 % of the all-muscles octopus step's instructions —
    /// callgrind, 3,000 steps: 246 M against 231 M — and 5–8 % of its time.)
    pub(crate) fn set_activation(&mut self, group: usize, activation: &[f64]) {
        let n = self.n;
        for m in self.muscles.iter_mut().filter(|m| m.group == group) {
            for ((t, a), sa) in m
                .tension
                .iter_mut()
                .zip(&activation[..n])
                .zip(&m.stress_area)
            {
                *t = a * sa;
            }
            // ±0 everywhere: exact zeros
            m.acting = activation[..n].iter().any(|a| *a != 0.0);
        }
    }

    /// Adds every muscle's force `f_k` and couple density `c_k = r_m,k × f_k` at the
    /// activations set ([`MuscleSet::set_activation`]) to `force` and `couple` (n each).
    pub(crate) fn add_loads(
        &mut self,
        geo: &SoaGeometry<'_>,
        force: [&mut [f64]; 3],
        couple: [&mut [f64]; 3],
    ) {
        self.add_loads_of(None, geo, force, couple);
    }

    /// [`add_loads`](MuscleSet::add_loads) of the muscles of group `group` only, or of all
    /// groups.
    pub(crate) fn add_loads_of(
        &mut self,
        group: Option<usize>,
        geo: &SoaGeometry<'_>,
        force: [&mut [f64]; 3],
        couple: [&mut [f64]; 3],
    ) {
        #[cfg(target_arch = "x86_64")]
        if super::has_avx2() {
            #[target_feature(enable = "avx2,fma")]
            unsafe fn avx2(
                s: &mut MuscleSet,
                group: Option<usize>,
                geo: &SoaGeometry<'_>,
                force: [&mut [f64]; 3],
                couple: [&mut [f64]; 3],
            ) {
                s.add_loads_body(group, geo, force, couple);
            }
            // SAFETY: the CPU has AVX2 and FMA.
            unsafe { avx2(self, group, geo, force, couple) };
            return;
        }
        self.add_loads_body(group, geo, force, couple);
    }

    #[inline(always)]
    pub(crate) fn add_loads_body(
        &mut self,
        group: Option<usize>,
        geo: &SoaGeometry<'_>,
        force: [&mut [f64]; 3],
        couple: [&mut [f64]; 3],
    ) {
        let n = self.n;
        let [sx, sy, sz] = geo.sigma.map(|s| &s[..n]);
        let [kx, ky, kz] = geo.kappa.map(|s| &s[..n - 1]);
        let rad = &geo.radius[..n];
        let ie = &geo.inv_dilatation[..n];
        let ivs = &geo.inv_voronoi_scale[..n - 1];
        let [fx, fy, fz] = force.map(|v| &mut v[..n]);
        let [cx, cy, cz] = couple.map(|v| &mut v[..n]);
        let [rx, ry, rz] = self.r.each_mut().map(|v| &mut v[..n]);
        let [qx, qy, qz] = self.q.each_mut().map(|v| &mut v[..n + 1]);
        let acts = |m: &MuscleSoa| m.acting && group.is_none_or(|g| g == m.group);
        for m in &self.muscles {
            // a mirror whose first muscle acts too was evaluated with it
            if !acts(m) || m.mirror_of.is_some_and(|a| acts(&self.muscles[a])) {
                continue;
            }
            // a σ_max A, made by set_activation (then × 1/e: the products in the order of the
            // scalar muscles)
            let t = &m.tension[..n];
            let irl = &m.inv_rest_length[..n];
            if m.centred {
                // q = 0, ν_m = ν, no couple
                let transverse = m.kind == MuscleKind::Transverse;
                for k in 0..n {
                    let (nx, ny, nz) = (sx[k], sy[k], sz[k] + 1.0);
                    let norm = (nx * nx + ny * ny + nz * nz).sqrt();
                    let inv = 1.0 / norm;
                    let length = if transverse { inv.sqrt() } else { norm };
                    let scale = force_scale(length * irl[k], t[k] * ie[k], inv);
                    fx[k] += scale * nx;
                    fy[k] += scale * ny;
                    fz[k] += scale * nz;
                }
                continue;
            }
            let [px, py, pz] = m.ratio.each_ref().map(|v| &v[..n]);
            let mirror = m.mirror.map(|b| &self.muscles[b]).filter(|mb| acts(mb));
            if m.planar {
                // r_3 = 0: κ × r̄ = (−κ3 r̄2, κ3 r̄1, κ1 r̄2 − κ2 r̄1), r × f = (r2 f3, −r1 f3, r1 f2 − r2 f1)
                for i in 0..n - 1 {
                    let (r0x, r0y) = (px[i] * rad[i], py[i] * rad[i]);
                    let (r1x, r1y) = (px[i + 1] * rad[i + 1], py[i + 1] * rad[i + 1]);
                    let (mx, my) = ((r0x + r1x) * 0.5, (r0y + r1y) * 0.5);
                    let s = ivs[i];
                    qx[i + 1] = -(kz[i] * my) + (r1x - r0x) * s;
                    qy[i + 1] = kz[i] * mx + (r1y - r0y) * s;
                    qz[i + 1] = kx[i] * my - ky[i] * mx;
                }
                qx[0] = 0.0;
                qy[0] = 0.0;
                qz[0] = 0.0;
                qx[n] = 0.0;
                qy[n] = 0.0;
                qz[n] = 0.0;
                macro_rules! planar_loads {
                    ($length:expr) => {
                        for k in 0..n {
                            let nx = sx[k] + (qx[k] + qx[k + 1]) * 0.5;
                            let ny = sy[k] + (qy[k] + qy[k + 1]) * 0.5;
                            let nz = (sz[k] + 1.0) + (qz[k] + qz[k + 1]) * 0.5;
                            let norm = (nx * nx + ny * ny + nz * nz).sqrt();
                            let inv = 1.0 / norm;
                            let length: f64 = $length(norm, inv);
                            let scale = force_scale(length * irl[k], t[k] * ie[k], inv);
                            let (f0, f1, f2) = (scale * nx, scale * ny, scale * nz);
                            fx[k] += f0;
                            fy[k] += f1;
                            fz[k] += f2;
                            let (rkx, rky) = (px[k] * rad[k], py[k] * rad[k]);
                            cx[k] += rky * f2;
                            cy[k] += -(rkx * f2);
                            cz[k] += rkx * f1 - rky * f0;
                        }
                    };
                }
                if let Some(b) = mirror {
                    // the mirrored muscle: its q is −q (q is linear in r), so
                    // ν_b = ν + e3 − ½(q_k + q_k+1), and r_b × f_b = −r × f_b
                    let (tb, irlb) = (&b.tension[..n], &b.inv_rest_length[..n]);
                    macro_rules! mirrored_loads {
                        ($length:expr) => {
                            for k in 0..n {
                                let dx = (qx[k] + qx[k + 1]) * 0.5;
                                let dy = (qy[k] + qy[k + 1]) * 0.5;
                                let dz = (qz[k] + qz[k + 1]) * 0.5;
                                let (ox, oy, oz) = (sx[k], sy[k], sz[k] + 1.0);
                                let (nx, ny, nz) = (ox + dx, oy + dy, oz + dz);
                                let norm = (nx * nx + ny * ny + nz * nz).sqrt();
                                let inv = 1.0 / norm;
                                let length: f64 = $length(norm, inv);
                                let scale = force_scale(length * irl[k], t[k] * ie[k], inv);
                                let (mx, my, mz) = (ox - dx, oy - dy, oz - dz);
                                let norm = (mx * mx + my * my + mz * mz).sqrt();
                                let inv = 1.0 / norm;
                                let length: f64 = $length(norm, inv);
                                let mirrored = force_scale(length * irlb[k], tb[k] * ie[k], inv);
                                let (f0, f1, f2) = (scale * nx, scale * ny, scale * nz);
                                let (g0, g1, g2) = (mirrored * mx, mirrored * my, mirrored * mz);
                                fx[k] += f0 + g0;
                                fy[k] += f1 + g1;
                                fz[k] += f2 + g2;
                                let (d0, d1, d2) = (f0 - g0, f1 - g1, f2 - g2);
                                let (rkx, rky) = (px[k] * rad[k], py[k] * rad[k]);
                                cx[k] += rky * d2;
                                cy[k] += -(rkx * d2);
                                cz[k] += rkx * d1 - rky * d0;
                            }
                        };
                    }
                    match m.kind {
                        MuscleKind::Longitudinal => mirrored_loads!(|norm: f64, _inv: f64| norm),
                        MuscleKind::Transverse => {
                            mirrored_loads!(|_norm: f64, inv: f64| inv.sqrt())
                        }
                    }
                    continue;
                }
                match m.kind {
                    MuscleKind::Longitudinal => planar_loads!(|norm: f64, _inv: f64| norm),
                    MuscleKind::Transverse => planar_loads!(|_norm: f64, inv: f64| inv.sqrt()),
                }
                continue;
            }
            for k in 0..n {
                rx[k] = px[k] * rad[k];
                ry[k] = py[k] * rad[k];
                rz[k] = pz[k] * rad[k];
            }
            for i in 0..n - 1 {
                let (mx, my, mz) = (
                    (rx[i] + rx[i + 1]) * 0.5,
                    (ry[i] + ry[i + 1]) * 0.5,
                    (rz[i] + rz[i + 1]) * 0.5,
                );
                let s = ivs[i];
                qx[i + 1] = (ky[i] * mz - kz[i] * my) + (rx[i + 1] - rx[i]) * s;
                qy[i + 1] = (kz[i] * mx - kx[i] * mz) + (ry[i + 1] - ry[i]) * s;
                qz[i + 1] = (kx[i] * my - ky[i] * mx) + (rz[i + 1] - rz[i]) * s;
            }
            qx[0] = 0.0;
            qy[0] = 0.0;
            qz[0] = 0.0;
            qx[n] = 0.0;
            qy[n] = 0.0;
            qz[n] = 0.0;
            // the element loads; the length's form is chosen outside the loop (one square
            // root per element for a longitudinal muscle)
            macro_rules! element_loads {
                ($length:expr) => {
                    for k in 0..n {
                        let nx = sx[k] + (qx[k] + qx[k + 1]) * 0.5;
                        let ny = sy[k] + (qy[k] + qy[k + 1]) * 0.5;
                        let nz = (sz[k] + 1.0) + (qz[k] + qz[k + 1]) * 0.5;
                        let norm = (nx * nx + ny * ny + nz * nz).sqrt();
                        let inv = 1.0 / norm;
                        let length: f64 = $length(norm, inv);
                        let scale = force_scale(length * irl[k], t[k] * ie[k], inv);
                        let (f0, f1, f2) = (scale * nx, scale * ny, scale * nz);
                        fx[k] += f0;
                        fy[k] += f1;
                        fz[k] += f2;
                        cx[k] += ry[k] * f2 - rz[k] * f1;
                        cy[k] += rz[k] * f0 - rx[k] * f2;
                        cz[k] += rx[k] * f1 - ry[k] * f0;
                    }
                };
            }
            match m.kind {
                MuscleKind::Longitudinal => element_loads!(|norm: f64, _inv: f64| norm),
                MuscleKind::Transverse => element_loads!(|_norm: f64, inv: f64| inv.sqrt()),
            }
        }
    }
}

/// Marks mirrored pairs: for each planar, off-axis muscle `a`, the first later muscle `b` of
/// the same kind, not yet paired, whose `ρ_b = −ρ_a` at every element to round-off
/// (`|ρ_a + ρ_b| ≤ 1e-12 |ρ_a|`; COOMM's muscles at angles `θ` and `θ + π` differ from an
/// exact mirror by one rounding of their cosine and sine).
///
/// Why: `q` is linear in `r`, so a pair needs one `q` loop and one pass over the elements
/// for both muscles, sharing `ν`, `q` and the accumulation of the loads (`f_a + f_b`,
/// `r_a × (f_a − f_b)`). COOMM's twelve off-axis muscles form six pairs, and the
/// all-muscles step needs about a quarter fewer instructions in the kernel. Using
/// `−ρ_a` for `ρ_b` changes `b`'s loads at the round-off of `ρ`.
fn pair_mirrored(muscles: &mut [MuscleSoa]) {
    let mut paired = vec![false; muscles.len()];
    for a in 0..muscles.len() {
        let ma = &muscles[a];
        if paired[a] || ma.centred || !ma.planar {
            continue;
        }
        let scale = ma.ratio[..2]
            .iter()
            .flatten()
            .fold(0.0f64, |m, x| m.max(x.abs()));
        let mirrors = |mb: &MuscleSoa| {
            mb.kind == ma.kind
                && mb.planar
                && (0..2).all(|c| {
                    ma.ratio[c]
                        .iter()
                        .zip(&mb.ratio[c])
                        .all(|(x, y)| (x + y).abs() <= 1e-12 * scale)
                })
        };
        if let Some(b) = (a + 1..muscles.len()).find(|&b| !paired[b] && mirrors(&muscles[b])) {
            muscles[a].mirror = Some(b);
            muscles[b].mirror_of = Some(a);
            paired[a] = true;
            paired[b] = true;
        }
    }
}

/// `f/ν_m = a σ_max A w(ℓ/ℓ_rest) / (e |ν_m|)` from `lt = ℓ/ℓ_rest`, `pre = a σ_max A / e`
/// and `inv = 1/|ν_m|`: the force–length curve of
/// [`force_length_weight`](crate::actuators::force_length_weight) (zero below 0 and past
/// `lt = 2`), its cubic in Estrin's form with fused multiply-adds, and `pre`, which does
/// not wait for the square root, multiplied first (the short chain of the module's note).
#[inline(always)]
fn force_scale(lt: f64, pre: f64, inv: f64) -> f64 {
    let c = FORCE_LENGTH_COEFFICIENTS;
    let w = c[1].mul_add(lt, c[0]) + (lt * lt) * c[3].mul_add(lt, c[2]);
    let w = if w < 0.0 || lt > 2.0 { 0.0 } else { w };
    pre * inv * w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuators::MuscleGeometry;
    use crate::{SimulationSetup, Stepper};

    /// The kernel against the scalar muscles on a bent, moving octopus arm, muscle by
    /// muscle and with mirrored pairs (six of COOMM's muscles are the mirrors of six
    /// others).
    #[test]
    fn kernel_matches_the_scalar_muscles() {
        // every group active; reach-like, where LM1's mirror LM3 and OM+ are idle
        let all: Vec<f64> = (0..7).map(|i| 0.3 + 0.1 * i as f64).collect();
        let reach = vec![0.9, 1.0, 1.0, 1.0, 0.0, 0.0, 0.35];
        for mirrored in [false, true] {
            for acting in [&all, &reach] {
                kernel_matches_the_scalar_muscles_with(mirrored, acting);
            }
        }
    }

    fn kernel_matches_the_scalar_muscles_with(mirrored: bool, acting: &[f64]) {
        let setup = SimulationSetup::preset("octopus").unwrap();
        let (mut rod, model) = setup.build();
        let inputs: Vec<f64> = (0..7).map(|i| 0.3 + 0.1 * i as f64).collect();
        let mut st = Stepper::new(&rod, &model, 1e-5);
        let mut t = 0.0;
        for _ in 0..3000 {
            t = st.step(&mut rod, &model, &inputs, t);
        }
        let groups = model.muscle_groups();
        let n = rod.elements();
        let mut set = MuscleSet::new(&groups, n, mirrored);
        // TM, LM0–LM3, four OM+ and four OM− (docs/models.md §2.2)
        assert_eq!(set.muscles.len(), 13);
        let pairs = set.muscles.iter().filter(|m| m.mirror.is_some()).count();
        assert_eq!(pairs, if mirrored { 6 } else { 0 });
        let f = &rod.fields;
        let split = |v: &[Vec3]| -> [Vec<f64>; 3] {
            core::array::from_fn(|a| v.iter().map(|x| x[a]).collect())
        };
        let (sigma, kappa) = (split(&f.sigma), split(&f.kappa));
        let ie: Vec<f64> = f.dilatation.iter().map(|e| 1.0 / e).collect();
        let ivs: Vec<f64> = (0..n - 1)
            .map(|i| 1.0 / (rod.rest_voronoi_lengths()[i] * f.voronoi_dilatation[i]))
            .collect();
        let geo = SoaGeometry {
            sigma: sigma.each_ref().map(|v| v.as_slice()),
            kappa: kappa.each_ref().map(|v| v.as_slice()),
            radius: &f.radius,
            inv_dilatation: &ie,
            inv_voronoi_scale: &ivs,
        };
        let acts: Vec<Vec<f64>> = groups
            .iter()
            .enumerate()
            .map(|(g, gr)| gr.activation.iter().map(|p| p * acting[g]).collect())
            .collect();
        let mut force: [Vec<f64>; 3] = core::array::from_fn(|_| vec![0.0; n]);
        let mut couple: [Vec<f64>; 3] = core::array::from_fn(|_| vec![0.0; n]);
        for (g, a) in acts.iter().enumerate() {
            set.set_activation(g, a);
        }
        set.add_loads(
            &geo,
            force.each_mut().map(|v| v.as_mut_slice()),
            couple.each_mut().map(|v| v.as_mut_slice()),
        );
        let mut want_f = vec![Vec3::ZERO; n];
        let mut want_c = vec![Vec3::ZERO; n];
        let mg = MuscleGeometry::of_rod(&rod);
        for (g, gr) in groups.iter().enumerate() {
            for m in &gr.muscles {
                m.for_each_load(
                    &mg,
                    |k| acts[g][k],
                    |k, fk, ck| {
                        want_f[k] += fk;
                        want_c[k] += ck;
                    },
                );
            }
        }
        let fs = want_f.iter().map(|v| v.max_abs()).fold(0.0, f64::max);
        let cs = want_c.iter().map(|v| v.max_abs()).fold(0.0, f64::max);
        assert!(fs > 1e-3 && cs > 1e-6, "loads {fs:e} {cs:e}");
        for k in 0..n {
            for a in 0..3 {
                assert!((force[a][k] - want_f[k][a]).abs() < 1e-13 * fs, "f {k} {a}");
                assert!(
                    (couple[a][k] - want_c[k][a]).abs() < 1e-13 * cs,
                    "c {k} {a}"
                );
            }
        }
    }
}
