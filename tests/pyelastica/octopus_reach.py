"""A dynamic reach of COOMM's octopus arm in PyElastica, for fastrod's cross-check test.

Reads an .npz written by the Rust test (`activation` (7, n): the controller's activations
per group TM, LM0..LM3, OM_pos, OM_neg; `duration`, `dt`, `ramp_time`, `activation_every`,
`record_every`), simulates the arm with PyElastica 1.0 (the public API) plus this file's
own numba kernels for the COOMM muscle model, water drag and PyElastica-0.2 rod-internal
damping (equations of fastrod's docs/reference: muscle strain nu_m = nu + A(kappa x r_mean +
dr/(D0 e_v)), force-length curve, internal stresses mapped to loads; drag
-c (r l) |v| v per element; damping -nu v l, -nu_t omega l), and writes the node positions
of every recorded frame (`frame_position` (T, 3, n+1), `frame_time` (T)).

Usage: python octopus_reach.py input.npz output.npz
"""
import sys

import numpy as np
import numba
import elastica as ea

N, L = 100, 0.2
R_BASE, R_TIP = 0.012, 0.0012
RHO, E = 1050.0, 1.0e4
G = E / 3.0
ALPHA_C = 0.964
RHO_W = 1022.0
POLY = np.array([-6.44, 18.01, -13.64, 3.06])


@numba.njit(cache=True)
def add_muscle(ratio, area, stress, transverse, rest_len, act, rod_radius, sigma, kappa, d0,
               ev, e, q_dir, l0, ext_f, ext_t):
    n = sigma.shape[1]
    r = np.empty((3, n))
    for k in range(n):
        for a in range(3):
            r[a, k] = ratio[a, k] * rod_radius[k]
    nu = np.empty((3, n))
    num = np.empty((3, n))
    for k in range(n):
        for a in range(3):
            nu[a, k] = sigma[a, k] + (1.0 if a == 2 else 0.0)
            num[a, k] = nu[a, k]
    for i in range(n - 1):
        m = 0.5 * (r[:, i] + r[:, i + 1])
        d = (r[:, i + 1] - r[:, i]) / (d0[i] * ev[i])
        q = np.array([kappa[1, i] * m[2] - kappa[2, i] * m[1],
                      kappa[2, i] * m[0] - kappa[0, i] * m[2],
                      kappa[0, i] * m[1] - kappa[1, i] * m[0]]) + d
        num[:, i] += 0.5 * q
        num[:, i + 1] += 0.5 * q
    f = np.zeros((3, n))
    c = np.zeros((3, n))
    for k in range(n):
        norm = np.sqrt(num[0, k] ** 2 + num[1, k] ** 2 + num[2, k] ** 2)
        length = 1.0 / np.sqrt(norm) if transverse else norm
        lt = length / rest_len[k]
        w = POLY[0] + lt * (POLY[1] + lt * (POLY[2] + lt * POLY[3]))
        if w < 0.0 or lt > 2.0:
            w = 0.0
        force = act[k] * stress * w * area[k] / e[k]
        for a in range(3):
            f[a, k] = force * num[a, k] / norm
        c[0, k] = r[1, k] * f[2, k] - r[2, k] * f[1, k]
        c[1, k] = r[2, k] * f[0, k] - r[0, k] * f[2, k]
        c[2, k] = r[0, k] * f[1, k] - r[1, k] * f[0, k]
    # internal stress (f per element, C per Voronoi point) -> loads
    for k in range(n):
        fl = np.zeros(3)
        for a in range(3):
            for b in range(3):
                fl[a] += q_dir[b, a, k] * f[b, k]
        ext_f[:, k] += fl
        ext_f[:, k + 1] -= fl
        t = np.array([nu[1, k] * f[2, k] - nu[2, k] * f[1, k],
                      nu[2, k] * f[0, k] - nu[0, k] * f[2, k],
                      nu[0, k] * f[1, k] - nu[1, k] * f[0, k]]) * l0[k]
        ext_t[:, k] += t
    for i in range(n - 1):
        cv = 0.5 * (c[:, i] + c[:, i + 1])
        ext_t[:, i] += cv
        ext_t[:, i + 1] -= cv
        h = 0.5 * d0[i] * np.array([kappa[1, i] * cv[2] - kappa[2, i] * cv[1],
                                    kappa[2, i] * cv[0] - kappa[0, i] * cv[2],
                                    kappa[0, i] * cv[1] - kappa[1, i] * cv[0]])
        ext_t[:, i] += h
        ext_t[:, i + 1] += h


@numba.njit(cache=True)
def add_fluid(c_per, c_tan, nu, nu_t, radius, lengths, q_dir, v, omega, ext_f, ext_t):
    n = lengths.shape[0]
    for k in range(n):
        vbar = 0.5 * (v[:, k] + v[:, k + 1])
        vm = np.zeros(3)
        for a in range(3):
            for b in range(3):
                vm[a] += q_dir[a, b, k] * vbar[b]
        pa = 2.0 * radius[k] * lengths[k]
        fm = np.array([-c_per * pa * abs(vm[0]) * vm[0],
                       -c_per * pa * abs(vm[1]) * vm[1],
                       -c_tan * np.pi * pa * abs(vm[2]) * vm[2]])
        fl = -nu[k] * vbar * lengths[k]
        for a in range(3):
            for b in range(3):
                fl[a] += q_dir[b, a, k] * fm[b]
        ext_f[:, k] += 0.5 * fl
        ext_f[:, k + 1] += 0.5 * fl
        ext_t[:, k] -= nu_t[k] * omega[:, k] * lengths[k]


class Muscles(ea.NoForces):
    def __init__(self, muscles, activation):
        super().__init__()
        self.muscles = muscles          # (group, ratio, area, stress, transverse, rest_len)
        self.activation = activation    # (7, n), updated by the loop

    def apply_torques(self, system, time=np.float64(0.0)):
        rod = system
        for g, ratio, area, stress, transverse, rest in self.muscles:
            add_muscle(ratio, area, stress, transverse, rest, self.activation[g], rod.radius,
                       rod.sigma, rod.kappa, rod.rest_voronoi_lengths, rod.voronoi_dilatation,
                       rod.dilatation, rod.director_collection, rod.rest_lengths,
                       rod.external_forces, rod.external_torques)


class Fluid(ea.NoForces):
    def __init__(self, c_per, c_tan, nu, nu_t):
        super().__init__()
        self.c_per, self.c_tan, self.nu, self.nu_t = c_per, c_tan, nu, nu_t

    def apply_torques(self, system, time=np.float64(0.0)):
        rod = system
        add_fluid(self.c_per, self.c_tan, self.nu, self.nu_t, rod.radius, rod.lengths,
                  rod.director_collection, rod.velocity_collection, rod.omega_collection,
                  rod.external_forces, rod.external_torques)


def muscle_strain_length(ratio, transverse, rod):
    n = rod.n_elems
    r = ratio * rod.radius
    num = rod.sigma + np.array([[0.0], [0.0], [1.0]])
    for i in range(n - 1):
        m = 0.5 * (r[:, i] + r[:, i + 1])
        q = np.cross(rod.kappa[:, i], m) + (r[:, i + 1] - r[:, i]) / (
            rod.rest_voronoi_lengths[i] * rod.voronoi_dilatation[i])
        num[:, i] += 0.5 * q
        num[:, i + 1] += 0.5 * q
    norm = np.linalg.norm(num, axis=0)
    return 1.0 / np.sqrt(norm) if transverse else norm


class Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing):
    pass


def main(inp, out):
    d = np.load(inp)
    act_star = d["activation"]
    dt, duration = float(d["dt"]), float(d["duration"])
    ramp, every, rec = float(d["ramp_time"]), int(d["activation_every"]), int(d["record_every"])
    sim = Sim()
    rn = np.linspace(R_BASE, R_TIP, N + 1)
    re = 0.5 * (rn[1:] + rn[:-1])
    rod = ea.CosseratRod.straight_rod(N, np.zeros(3), np.array([1.0, 0.0, 0.0]),
                                      np.array([0.0, 0.0, -1.0]), L, re.copy(), RHO,
                                      youngs_modulus=E, shear_modulus=G)
    area = np.pi * re ** 2
    rod.shear_matrix[0, 0, :] = ALPHA_C * G * area
    rod.shear_matrix[1, 1, :] = ALPHA_C * G * area
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,),
                             constrained_director_idx=(0,))
    centres = 0.5 * (np.linspace(0, 1, N + 1)[1:] + np.linspace(0, 1, N + 1)[:-1])
    muscles = []
    tm_area = area * ((0.0045 / R_BASE) ** 2 - (0.002 / R_BASE) ** 2)
    muscles.append((0, np.zeros((3, N)), tm_area, -15000.0, True))
    for j in range(4):
        a = 0.5 * np.pi * j
        ratio = (0.0075 / R_BASE) * np.tile([[np.cos(a)], [np.sin(a)], [0.0]], (1, N))
        muscles.append((1 + j, ratio, area * (0.003 / R_BASE) ** 2, 10000.0, False))
    for g, turns in ((5, 6.0), (6, -6.0)):
        for j in range(4):
            ph = 0.5 * np.pi * j + 2 * np.pi * turns * centres
            ratio = (0.01125 / R_BASE) * np.vstack([np.cos(ph), np.sin(ph), np.zeros(N)])
            muscles.append((g, ratio, area * (0.00075 / R_BASE) ** 2, 100000.0, False))
    full = [(g, ratio, a, s, t, muscle_strain_length(ratio, t, rod)) for g, ratio, a, s, t in muscles]
    activation = np.zeros_like(act_star)
    sim.add_forcing_to(rod).using(Muscles, muscles=full, activation=activation)
    r_bar, dl = 0.5 * (R_BASE + R_TIP), L / N
    c_per = 0.5 * RHO_W * (0.41 / RHO_W / r_bar / dl)
    c_tan = 0.5 * RHO_W * (0.033 / RHO_W / np.pi / r_bar / dl)
    sim.add_forcing_to(rod).using(Fluid, c_per=c_per, c_tan=c_tan,
                                  nu=0.05 * (re / R_BASE) ** 2, nu_t=0.05 * (re / R_BASE) ** 4)
    sim.finalize()
    stepper = ea.PositionVerlet()
    steps = int(round(duration / dt))
    t = np.float64(0.0)
    times, frames = [], []
    for step in range(steps + 1):
        if step % every == 0:
            activation[:] = min(1.0, float(t) / ramp) * act_star
        if step % rec == 0:
            times.append(float(t))
            frames.append(rod.position_collection.copy())
        if step == steps:
            break
        t = stepper.step(sim, t, np.float64(dt))
    np.savez(out, frame_time=np.array(times), frame_position=np.array(frames))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
