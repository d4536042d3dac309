"""A hot-gas channel over a steel wall, coupled two ways.

The gas side is a one-dimensional channel model: air enters at T_in and
flows along x over the wall's hot face (z = top); the heat-transfer
coefficient comes from the Dittus–Boelter correlation (Nu = 0.023 Re^0.8
Pr^0.3, gas being cooled; Incropera, eq. 8.60) and the gas temperature
drops along x by the energy balance of each cell row (ṁ c_p ΔT = Σ q A).
The wall's other side is cooled by convection (scene boundary). Calor
holds the wall (backward Euler, large steps: a pseudo-transient march to
the steady state).

Two exchanges, same physics:
- Robin: the gas sends (h, T_gas) per face; Calor applies h (T_gas − T_wall)
  with its own wall temperature inside the step (implicit in the wall);
- flux: the gas sends q = h (T_gas − T_wall) computed from the wall
  temperature Calor returned the step before.

Both march to the same steady wall temperature; the example checks that they
converge and agree, and that at the end the gas's heat loss equals the heat
the coolant takes.

Run against a daemon:  python hot_gas_channel.py --address 127.0.0.1:50051 [--check]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from calor_client import Client

# Wall: steel plate [m], hot face z = THICK.
LX, WIDTH, THICK = 0.2, 0.02, 0.005
K_WALL, RHO_WALL, CP_WALL = 20.0, 7800.0, 500.0
# Coolant side (z = 0): h [W/(m² K)], T [K].
H_COOL, T_COOL = 1000.0, 300.0
# Gas: air near 1000 K, parallel-plate channel of height 2 * (D_h / 2).
T_IN = 1200.0  # inlet temperature [K]
MDOT = 0.01  # mass flow [kg/s]
CP_GAS, MU_GAS, K_GAS, PR_GAS = 1140.0, 4.2e-5, 0.067, 0.72
CHANNEL_H = 0.01  # channel height [m]
D_H = 2 * CHANNEL_H  # hydraulic diameter of a wide channel [m]


def scene(dx: float) -> str:
    return f"""
[numerics]
spacing = {dx}
backend = "cpu"
precision = "f64"
integrator = "implicit"
time_step = 5.0

[[material]]
name = "steel"
density = {RHO_WALL}
specific_heat = {CP_WALL}
conductivity = {K_WALL}

[[body]]
name = "wall"
material = "steel"
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [{LX}, {WIDTH}, {THICK}] }}
initial_temperature = 300.0

[[boundary]]
name = "gas"
body = "wall"
faces = ["z+"]
type = "coupled"

[[boundary]]
name = "coolant"
body = "wall"
faces = ["z-"]
type = "convection"
heat_transfer_coefficient = {H_COOL}
ambient_temperature = {T_COOL}
"""


def dittus_boelter_h() -> float:
    """Heat-transfer coefficient of the channel [W/(m² K)]."""
    area = CHANNEL_H * WIDTH
    re = MDOT * D_H / (area * MU_GAS)
    nu = 0.023 * re**0.8 * PR_GAS**0.3
    return nu * K_GAS / D_H


class Gas:
    """The channel on a grid of nx rows (along x) by ny faces (across)."""

    def __init__(self, nx: int, ny: int):
        self.nx, self.ny = nx, ny
        dxg, dyg = LX / nx, WIDTH / ny
        self.centres = np.array([[(i + 0.5) * dxg, (j + 0.5) * dyg, THICK] for i in range(nx) for j in range(ny)])
        self.areas = np.full(nx * ny, dxg * dyg)
        self.h = np.full(nx * ny, dittus_boelter_h())

    def march(self, t_wall: np.ndarray):
        """Gas temperature per face (the row's mean) and the heat lost [W],
        from each row's balance ṁ c_p (T_in − T_out) = Σ h A (T_mid − T_wall)."""
        t_gas = np.empty_like(t_wall)
        t = T_IN
        for i in range(self.nx):
            s = slice(i * self.ny, (i + 1) * self.ny)
            ha = float((self.h[s] * self.areas[s]).sum())
            haw = float((self.h[s] * self.areas[s] * t_wall[s]).sum())
            # Q = ha (T_in − Q / (2 ṁ c_p)) − haw  →  solved for Q.
            q = (ha * t - haw) / (1 + ha / (2 * MDOT * CP_GAS))
            t_gas[s] = t - q / (2 * MDOT * CP_GAS)
            t -= q / (MDOT * CP_GAS)
        return t_gas, MDOT * CP_GAS * (T_IN - t)


def couple(calor: Client, mode: str, dx: float, nx: int, ny: int, dt: float, max_steps: int, tol: float,
           verbose: bool) -> dict:
    gas = Gas(nx, ny)
    with calor.create_domain(scene(dx)) as wall:
        quality = wall.register_interface("gas", gas.centres, gas.areas)
        t_wall = np.full(len(gas.areas), 300.0)
        change = np.inf
        for n in range(1, max_steps + 1):
            t_gas, _ = gas.march(t_wall)
            if mode == "robin":
                r = wall.step(dt, robin={"gas": (gas.h, t_gas)})
            else:
                r = wall.step(dt, flux={"gas": gas.h * (t_gas - t_wall)})
            new = r.temperatures["gas"]
            change = float(np.abs(new - t_wall).max())
            t_wall = new
            if verbose and (n % 10 == 0 or change < tol):
                print(f"  {mode:5s} step {n:3d}: t = {r.time:6.1f} s, max wall change {change:.2e} K, "
                      f"wall {t_wall.min():.2f}..{t_wall.max():.2f} K")
            if change < tol:
                break
        t_gas, q_gas = gas.march(t_wall)
        # The power the wall took through the interface in the last step (flux exchange only:
        # Robin heat is computed inside the wall and reported as part of heat_in).
        q_wall = r.energy.interface_heat / dt if mode == "flux" else None
        energy = r.energy
    return dict(t_wall=t_wall, t_gas=t_gas, q_gas=q_gas, q_wall=q_wall, steps=n, change=change,
                energy_change=energy.energy_change, heat_in=energy.heat_in, quality=quality)


def run(address: str, token: str | None = None, dx: float = 1.25e-3, nx: int = 40, ny: int = 4, dt: float = 5.0,
        max_steps: int = 400, tol: float = 1e-4, verbose: bool = True) -> dict:
    h = dittus_boelter_h()
    if verbose:
        print(f"Dittus–Boelter h = {h:.1f} W/(m² K); inlet {T_IN} K, ṁ = {MDOT} kg/s; wall {LX} x {WIDTH} x {THICK} m")
    with Client(address, token=token) as calor:
        robin = couple(calor, "robin", dx, nx, ny, dt, max_steps, tol, verbose)
        flux = couple(calor, "flux", dx, nx, ny, dt, max_steps, tol, verbose)
    out = dict(
        h=h,
        robin_steps=robin["steps"],
        flux_steps=flux["steps"],
        robin_converged=robin["change"] < tol,
        flux_converged=flux["change"] < tol,
        max_difference=float(np.abs(robin["t_wall"] - flux["t_wall"]).max()),
        wall_rise=float(robin["t_wall"].max() - 300.0),
        gas_outlet_drop=robin["q_gas"] / (MDOT * CP_GAS),
        # Steady state: per step, the wall's energy change is tiny against what crosses it.
        robin_steady=abs(robin["energy_change"]) / max(abs(robin["q_gas"]) * dt, 1e-30),
        flux_steady=abs(flux["energy_change"]) / max(abs(flux["q_gas"]) * dt, 1e-30),
        # The flux the wall takes equals what the gas loses (same faces, conservative map).
        flux_balance=abs(flux["q_wall"] - flux["q_gas"]) / flux["q_gas"],
    )
    if verbose:
        print(f"robin: {out['robin_steps']} steps, flux: {out['flux_steps']} steps to a change < {tol} K")
        print(f"wall temperature rise up to {out['wall_rise']:.2f} K; gas cools by {out['gas_outlet_drop']:.2f} K")
        print(f"largest difference robin vs flux: {out['max_difference']:.3e} K")
        print(f"steady: |dE| / (Q dt) robin {out['robin_steady']:.1e}, flux {out['flux_steady']:.1e}; "
              f"gas heat loss vs wall intake (flux): {out['flux_balance']:.1e}")
    return out


def check(out: dict) -> bool:
    """Both exchanges reach a steady state and agree to 2e-5 of the wall's
    temperature rise (4e-3 K): each run stops when a step changes the wall by
    less than 1e-4 K, which with the march's contraction of about 0.78 per
    step leaves each about 5e-4 K from its steady state; the two exchanges
    evaluate the wall temperature at different places (face centres vs
    elements), a difference of the mapping's second order, far smaller here.
    The wall's intake equals the gas's loss to 1e-3 (the gas march uses the
    previous wall temperature: a difference of the last step's change)."""
    return (
        out["robin_converged"]
        and out["flux_converged"]
        and out["max_difference"] < 2e-5 * out["wall_rise"]
        and out["flux_balance"] < 1e-3
        and out["robin_steady"] < 1e-3
        and out["flux_steady"] < 1e-3
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--address", default="127.0.0.1:50051")
    p.add_argument("--token", default=None)
    p.add_argument("--check", action="store_true", help="exit 1 unless the acceptance criteria hold")
    a = p.parse_args(argv)
    out = run(a.address, a.token)
    if a.check:
        ok = check(out)
        print("check:", "passed" if ok else "FAILED")
        return 0 if ok else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
