"""The lock-file handshake of OpenFOAM's ``externalCoupled`` function object.

1. OpenFOAM writes ``T.out`` and deletes ``<commsDir>/OpenFOAM.lock``: the
   adapter's turn.
2. The adapter reads ``T.out`` (``area Twall qDot htc`` per face), writes
   ``T.in`` (``refValue refGradient valueFraction`` per face) and creates
   the lock again, empty or with ``action=writeNow`` (OpenFOAM writes and
   stops at the end of the time step).
3. At its end OpenFOAM writes ``status=done`` into the lock.

Files are written to a temporary name and renamed, so OpenFOAM never reads a
half-written ``T.in`` or lock.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import time
from typing import Optional

import numpy as np


class ExchangeError(RuntimeError):
    """The exchange cannot go on; the message says why and what to do."""


@dataclasses.dataclass
class FluidData:
    """One ``T.out``: per face, in patch order."""

    area: np.ndarray  #: face area, with the depth of a 2D case [m²]
    t_wall: np.ndarray  #: wall temperature [K]
    q_dot: np.ndarray  #: heat flux into the fluid [W/m²]
    htc: np.ndarray  #: heat-transfer coefficient [W/(m² K)] (κ·deltaCoeff with htcRefTemperature cell)


def read_t_out(path: str) -> FluidData:
    """Parses ``T.out``; every value must be finite (the message names the line)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            lines = f.readlines()
    except OSError as e:
        raise ExchangeError(f"{path}: cannot read ({e.strerror})") from None
    rows = []
    for no, line in enumerate(lines, 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != 4:
            raise ExchangeError(f"{path}:{no}: {len(parts)} columns, expected 4 (area Twall qDot htc)")
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            raise ExchangeError(f"{path}:{no}: not a number: {s!r}") from None
        for name, v in zip(("area", "Twall", "qDot", "htc"), vals):
            if not math.isfinite(v):
                raise ExchangeError(f"{path}:{no} (face {len(rows)}): {name} is {v}: the flow solution is "
                                    "not finite; nothing was sent to Calor")
        rows.append(vals)
    if not rows:
        raise ExchangeError(f"{path}: no faces")
    a = np.array(rows, dtype=np.float64)
    return FluidData(a[:, 0], a[:, 1], a[:, 2], a[:, 3])


def _replace(path: str, text: str):
    tmp = path + ".calor-tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


class Handshake:
    """Waits for OpenFOAM's turn and answers it.

    ``solver``: the OpenFOAM process when the adapter started it (its exit
    ends a wait at once); ``time_out``: the longest wait for one exchange
    [s]."""

    def __init__(self, folder: str, lock: str, *, time_out: float, solver: Optional[subprocess.Popen] = None,
                 poll: float = 0.01):
        self.folder, self.lock, self.time_out, self.solver, self.poll = folder, lock, time_out, solver, poll
        self.t_out = os.path.join(folder, "T.out")
        self.t_in = os.path.join(folder, "T.in")
        self.waited = 0.0  #: seconds spent waiting for OpenFOAM, all exchanges [s]

    def clear_stale(self) -> list:
        """Removes a lock and exchange files left by an earlier run (call
        before OpenFOAM starts); answers what was removed."""
        removed = []
        for p in (self.lock, self.t_out, self.t_in, self.lock + ".calor-tmp", self.t_in + ".calor-tmp"):
            if os.path.exists(p):
                try:
                    state = open(p, encoding="utf-8", errors="replace").read().strip() if p == self.lock else ""
                except OSError:
                    state = ""
                os.remove(p)
                removed.append(f"{p}" + (f" ({state})" if state else ""))
        return removed

    def lock_state(self) -> Optional[str]:
        try:
            with open(self.lock, encoding="utf-8", errors="replace") as f:
                return f.read()
        except FileNotFoundError:
            return None

    def wait(self) -> Optional[FluidData]:
        """The next ``T.out``, or None when OpenFOAM has finished (``status=done``)."""
        t0 = time.monotonic()
        try:
            while True:
                state = self.lock_state()
                if state is not None and "status=done" in state:
                    return None
                if state is None and os.path.exists(self.t_out):
                    return read_t_out(self.t_out)
                if self.solver is not None and self.solver.poll() is not None:
                    # One more look: it may have finished between the two checks.
                    state = self.lock_state()
                    if state is not None and "status=done" in state:
                        return None
                    raise ExchangeError(f"OpenFOAM exited with status {self.solver.returncode} in the middle of "
                                        "the coupled run (see its log)")
                waited = time.monotonic() - t0
                if waited > self.time_out:
                    raise ExchangeError(f"OpenFOAM sent nothing for {waited:.0f} s (the adapter's --timeout): "
                                        f"no {self.t_out} with the lock {self.lock} removed")
                time.sleep(self.poll)
        finally:
            self.waited += time.monotonic() - t0

    def answer(self, t_wall: np.ndarray, *, write_now: bool = False):
        """Writes ``T.in`` (a fixed wall temperature per face: ``T 0 1``) and
        hands the turn back to OpenFOAM."""
        _replace(self.t_in, "".join(f"{t:.12g} 0 1\n" for t in t_wall))
        _replace(self.lock, "action=writeNow\n" if write_now else "\n")
