"""Partitioned conduction with a known answer (docs/verification.md V1).

A steel slab 0 <= x <= L takes a heat flux q0 at x = 0 and is insulated at
x = L. It is cut in two at x = L/2:

- Calor holds the left half [0, L/2]; its face x = L/2 is `coupled` and
  receives a heat flux (the Neumann side);
- a small finite-difference solver here holds the right half [L/2, L]
  (backward Euler, one column per interface face) and receives the
  interface temperature (the Dirichlet side).

Each coupling step is iterated with tentative Calor steps until the daemon
says the interface has converged: the interface is registered with the
daemon's Aitken relaxation (docs/coupling.md, "Acceleration"), so each
step answers the interface temperature to use next and the residual; the
example carries no coupling numerics of its own. Then both sides commit. The result is compared with the exact solution of
the whole slab and with a monolithic Calor run of the whole slab at the same
spacing and coupling step.

Run against a daemon:  python partitioned_slab.py --address 127.0.0.1:50051 [--check]
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from calor_client import Acceleration, Client

# Steel [SI].
K, RHO, CP = 20.0, 7800.0, 500.0
ALPHA = K / (RHO * CP)


def scene(x0: float, x1: float, width: float, dx: float, right: str, probes) -> str:
    """A slab [x0, x1] with flux Q0 at x-, and `right` on x+ ('coupled' or insulated)."""
    right_bc = "" if right == "insulated" else f"""
[[boundary]]
name = "interface"
body = "slab"
faces = ["x+"]
type = "coupled"
"""
    pts = ", ".join(f"[{x}, {width / 2}, {width / 2}]" for x in probes)
    return f"""
[numerics]
spacing = {dx}
backend = "cpu"
precision = "f64"

[[material]]
name = "steel"
density = {RHO}
specific_heat = {CP}
conductivity = {K}

[[body]]
name = "slab"
material = "steel"
shape = {{ type = "box", min = [{x0}, 0.0, 0.0], max = [{x1}, {width}, {width}] }}
initial_temperature = 300.0

[[boundary]]
name = "heated"
body = "slab"
faces = ["x-"]
type = "heat_flux"
heat_flux = {Q0}
{right_bc}
[[probe]]
name = "line"
points = [{pts}]
"""


Q0 = 1e5  # heat flux into x = 0 [W/m²]


def exact(x, t, length):
    """V1: T - T0 for flux Q0 into x = 0 of a slab of `length`, far end insulated."""
    fo = ALPHA * t / length**2
    xi = np.asarray(x) / length
    n = np.arange(1, 400)[:, None]
    s = (np.exp(-(n * math.pi) ** 2 * fo) * np.cos(n * math.pi * xi) / n**2).sum(axis=0)
    return Q0 * length / K * (fo + 1 / 3 - xi + xi**2 / 2 - 2 / math.pi**2 * s)


class FdColumns:
    """The right half [a, L] as independent 1-D columns (one per interface face)
    on a uniform grid, Dirichlet at x = a, insulated at x = L (mirror ghost),
    Crank–Nicolson in time (theta = 1/2; theta = 1 is backward Euler)."""

    def __init__(self, faces: int, a: float, length: float, cells: int, t0: float, theta: float = 0.5):
        self.h = (length - a) / cells
        self.x = a + self.h * np.arange(cells + 1)
        self.T = np.full((faces, cells + 1), t0)
        self.theta = theta

    def solve(self, t_gamma: np.ndarray, dt: float):
        """One step to interface temperature t_gamma (per face, at the new
        time): answers the new field (not stored) and the mean heat flux INTO
        this half through x = a over the step, per face [W/m²], from the
        discrete energy balance of the half cell at x = a, so that the coupled
        system conserves energy exactly."""
        th, old = self.theta, self.T
        r = ALPHA * dt / self.h**2
        m = old.shape[1] - 1  # unknowns: nodes 1..n
        # Explicit part of the right-hand side.
        lap = np.zeros_like(old[:, 1:])
        lap[:, :-1] = old[:, :-2] - 2 * old[:, 1:-1] + old[:, 2:]
        lap[:, -1] = 2 * (old[:, -2] - old[:, -1])  # mirror ghost at x = L
        rhs = old[:, 1:] + r * (1 - th) * lap
        rhs[:, 0] += r * th * t_gamma
        lower = np.full(m, -r * th)
        lower[-1] = -2 * r * th
        diag = np.full(m, 1 + 2 * r * th)
        upper = np.full(m, -r * th)
        # Thomas algorithm, vectorised over the columns.
        c = np.zeros(m)
        d = np.zeros_like(rhs)
        c[0] = upper[0] / diag[0]
        d[:, 0] = rhs[:, 0] / diag[0]
        for i in range(1, m):
            den = diag[i] - lower[i] * c[i - 1]
            c[i] = upper[i] / den
            d[:, i] = (rhs[:, i] - lower[i] * d[:, i - 1]) / den
        new = np.empty_like(old)
        new[:, 0] = t_gamma
        new[:, -1] = d[:, -1]
        for i in range(m - 2, -1, -1):
            new[:, i + 1] = d[:, i] - c[i] * new[:, i + 2]
        # Heat into the half through x = a over the step: storage of the half
        # cell at node 0 plus conduction from node 0 to node 1 (theta-weighted).
        cond = th * (new[:, 0] - new[:, 1]) + (1 - th) * (old[:, 0] - old[:, 1])
        q_in = RHO * CP * self.h / 2 * (new[:, 0] - old[:, 0]) / dt + K * cond / self.h
        return new, q_in

    def energy(self, t0: float) -> np.ndarray:
        """Σ ρ c (T − t0) dx per column [J/m²] (trapezoid weights, as the balance)."""
        w = np.full(self.T.shape[1], self.h)
        w[0] = w[-1] = self.h / 2
        return RHO * CP * ((self.T - t0) * w).sum(axis=1)


def run(address: str, token: str | None = None, steps: int = 200, dx: float = 1e-3, verbose: bool = True) -> dict:
    length, width = 0.04, 0.004
    a = length / 2
    t_end = 0.1 * length**2 / ALPHA  # Fo = 0.1
    dt = t_end / steps
    xs_left = [dx / 2 + i * a / 4 for i in range(4)]
    xs_right = [a + (i + 1) * a / 4 for i in range(4)]
    # The CFD side's faces: a 2 x 2 grid on the interface (coarser than Calor's 4 x 4 elements).
    ny = 2
    g = (np.arange(ny) + 0.5) * width / ny
    centres = np.array([[a, y, z] for z in g for y in g])
    areas = np.full(len(centres), (width / ny) ** 2)
    out = {}
    with Client(address, token=token) as calor:
        with calor.create_domain(scene(0.0, a, width, dx, "coupled", xs_left)) as left:
            # Converged when the interface temperature moves by less than
            # 1e-9 of the rise (2e-7 K).
            acceleration = Acceleration("aitken", relaxation=0.5, max_residual=1e-9 * Q0 * length / K)
            q = left.register_interface("interface", centres, areas, acceleration=acceleration)
            out["map"] = dict(max_distance=q.max_distance, area_mismatch=q.area_mismatch)
            fd = FdColumns(len(centres), a, length, 80, 300.0)
            t_gamma = np.full(len(centres), 300.0)
            iterations = []
            for n in range(steps):
                x = t_gamma.copy()
                for k in range(1, 51):
                    new, q_fd = fd.solve(x, dt)
                    # Heat that leaves Calor's half through x = a enters the FD half.
                    res = left.step(dt, flux={"interface": -q_fd}, tentative=True)
                    # The daemon's next iterate (the solid's own walls once converged).
                    x = res.temperatures["interface"]
                    if res.converged:
                        break
                else:
                    r = res.convergence["interface"].residual
                    raise RuntimeError(f"coupling step {n}: not converged in 50 iterations (|r| = {r:.3e} K)")
                left.commit()
                fd.T = new
                t_gamma = res.temperatures["interface"]
                iterations.append(k)
            _, t_left = left.probes()["line"]
            temp = left.temperature()
            info = left.refresh()
        t_right = np.array([np.interp(x, fd.x, fd.T.mean(axis=0)) for x in xs_right])
        # Energy of the coupled system against what entered at x = 0.
        cell = dx**3
        e_calor = RHO * CP * cell * float((temp - 300.0).sum())
        e_fd = float((fd.energy(300.0) * areas).sum())
        q_total = Q0 * width * width * t_end
        with calor.create_domain(scene(0.0, length, width, dx, "insulated", xs_left + xs_right)) as whole:
            for n in range(steps):
                whole.step(dt)
            _, t_mono = whole.probes()["line"]
    xs = np.array(xs_left + xs_right)
    t_part = np.concatenate([t_left, t_right])
    ref = 300.0 + exact(xs, t_end, length)
    rise = Q0 * length / K
    out.update(
        time=info.time,
        iterations_mean=float(np.mean(iterations)),
        iterations_max=int(max(iterations)),
        partitioned_error=float(np.abs(t_part - ref).max() / rise),
        monolithic_error=float(np.abs(t_mono - ref).max() / rise),
        partitioned_vs_monolithic=float(np.abs(t_part - t_mono).max() / rise),
        energy_error=abs(e_calor + e_fd - q_total) / q_total,
    )
    if verbose:
        print(f"slab L = {length} m cut at {a} m, Fo = 0.1 (t = {t_end:.2f} s), {steps} coupling steps of {dt:.4f} s")
        print(f"map: largest face distance {out['map']['max_distance']:.2e} m, area mismatch {out['map']['area_mismatch']:.2e}")
        print(f"iterations per step (the daemon's Aitken): mean {out['iterations_mean']:.2f}, max {out['iterations_max']}")
        print("   x [m]    exact [K]   partitioned   monolithic")
        for x, e, p, m in zip(xs, ref, t_part, t_mono):
            print(f"  {x:.4f}  {e:10.4f}  {p:12.4f}  {m:11.4f}")
        print(f"max error / (q L / k): partitioned {out['partitioned_error']:.3e}, monolithic {out['monolithic_error']:.3e}")
        print(f"energy of both halves vs heat in: {out['energy_error']:.2e}")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--address", default="127.0.0.1:50051")
    p.add_argument("--token", default=None)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--check", action="store_true", help="exit 1 unless the acceptance criteria hold")
    a = p.parse_args(argv)
    out = run(a.address, a.token, a.steps)
    if a.check:
        ok = check(out)
        print("check:", "passed" if ok else "FAILED")
        return 0 if ok else 1
    return 0


def check(out: dict) -> bool:
    """The acceptance criteria (see the README of the examples for the reasons)."""
    # The criterion: the partitioned run matches the exact solution
    # within the error of the monolithic run (no margin). Energy: both halves
    # together hold what entered at x = 0 up to the interface iterations'
    # tolerance (2e-7 K on a 200 K rise) and rounding, so 1e-9 relative.
    return (
        out["partitioned_error"] <= out["monolithic_error"]
        and out["energy_error"] < 1e-9
        and out["iterations_max"] <= 20
    )


if __name__ == "__main__":
    sys.exit(main())
