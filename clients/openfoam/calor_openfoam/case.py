"""The case settings the exchange depends on, read from ``system/``.

The files OpenFOAM exchanges carry no time and no iteration number, so the
adapter derives both from the settings and counts exchanges:

- with ``PIMPLE { energyCoupling { iterations K; onLoop (<fo>); } }`` in
  ``system/fvSolution`` (chtMultiRegionFoam), OpenFOAM exchanges K times
  per time step, once before each energy-only sweep, and not again at the
  end of the step (measured with v1912: K = 1, 2 and 4 give exactly K per
  step);
- without it, once at the end of the time steps n ≡ 1 (mod
  ``calcFrequency``): steps 1, 6, 11, 16 of 20 at calcFrequency 5
  (measured).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Optional

from . import foam
from .foam import FoamFormatError


@dataclasses.dataclass
class Settings:
    case: str
    comms: str  #: the exchange folder (``commsDir``)
    region: str  #: the fluid region (``region0`` for a single-region case)
    group: str  #: the coupled patch (or patch group) name
    dt: float  #: deltaT [s]
    start_time: float  #: the time OpenFOAM starts from [s]
    end_time: float  #: endTime [s]
    iterations: int  #: exchanges per exchanging step (K; 1 without energyCoupling)
    period: int  #: time steps per exchanging step (calcFrequency without energyCoupling; 1 with)
    sub_iterations: bool  #: K exchanges inside each step (energyCoupling onLoop)
    time_out: float  #: the function object's timeOut [s]
    write_every_steps: Optional[int]  #: writeControl timeStep: writeInterval; else None
    write_interval: Optional[float]  #: writeControl runTime/adjustable: writeInterval [s]; else None

    @property
    def folder(self) -> str:
        """Where T.out and T.in are: ``<comms>/<region>/<group>`` (no
        region level for ``region0``)."""
        if self.region == "region0":
            return os.path.join(self.comms, self.group)
        return os.path.join(self.comms, self.region, self.group)

    @property
    def lock(self) -> str:
        return os.path.join(self.comms, "OpenFOAM.lock")

    def is_write_step(self, step: int) -> bool:
        """Whether OpenFOAM writes at the end of time step ``step`` (counted from t = 0)."""
        if self.write_every_steps:
            return step % self.write_every_steps == 0
        if self.write_interval:
            t = step * self.dt
            k = round(t / self.write_interval)
            return abs(t - k * self.write_interval) < 1e-6 * self.dt
        return False


def _find_external_coupled(functions: dict, name: Optional[str]):
    found = [(k, v) for k, v in functions.items()
             if isinstance(v, dict) and foam.word(v, "type", "", default="") == "externalCoupled"]
    if name is not None:
        found = [(k, v) for k, v in found if k == name]
    return found


def read(case: str, *, patch: Optional[str] = None, function: Optional[str] = None) -> Settings:
    """Reads ``system/controlDict`` and ``system/fvSolution`` of ``case``.

    ``patch``: the coupled patch (group); needed only when the function
    object couples more than one. ``function``: the function object's name
    when the case has more than one of type ``externalCoupled``."""
    cd_path = os.path.join(case, "system", "controlDict")
    cd = foam.read_dict(cd_path)
    fos = foam.lookup(cd, "functions", cd_path, default={})
    found = _find_external_coupled(fos if isinstance(fos, dict) else {}, function)
    if not found:
        raise FoamFormatError(f"{cd_path}: no function object of type externalCoupled"
                              + (f" named `{function}`" if function else "")
                              + " (see docs/openfoam.md for the entry to add)")
    if len(found) > 1:
        raise FoamFormatError(f"{cd_path}: {len(found)} externalCoupled function objects "
                              f"({', '.join(k for k, _ in found)}); choose one with --function")
    fo_name, fo = found[0]
    where = f"{cd_path}: functions/{fo_name}"
    comms = foam.word(fo, "commsDir", where).replace("<case>", case).replace("$FOAM_CASE", case)
    if not os.path.isabs(comms):
        comms = os.path.join(case, comms)
    regions = foam.lookup(fo, "regions", where)
    if not isinstance(regions, dict) or not regions:
        raise FoamFormatError(f"{where}: `regions` is missing or empty")
    if len(regions) != 1:
        raise FoamFormatError(f"{where}: couples {len(regions)} regions; the adapter couples one")
    region, groups = next(iter(regions.items()))
    if any(ch in region for ch in "()|*.") or not isinstance(groups, dict):
        raise FoamFormatError(f"{where}: region `{region}`: give the region's name, not a pattern")
    if patch is None:
        if len(groups) != 1:
            raise FoamFormatError(f"{where}: region `{region}` couples {', '.join(groups)}; choose one with --patch")
        patch = next(iter(groups))
    elif patch not in groups:
        raise FoamFormatError(f"{where}: region `{region}` has no coupled patch `{patch}` "
                              f"(it couples: {', '.join(groups) or 'none'})")
    fields = foam.words(foam.lookup(groups[patch], "readFields", where)) if isinstance(groups[patch], dict) else []
    if "T" not in fields:
        raise FoamFormatError(f"{where}: regions/{region}/{patch}: readFields must list T")
    init_ext = foam.word(fo, "initByExternal", where, default="false")
    if init_ext in ("true", "yes", "on"):
        raise FoamFormatError(f"{where}: initByExternal true: set it false (OpenFOAM starts the exchange)")

    if foam.word(cd, "adjustTimeStep", cd_path, default="no") in ("yes", "true", "on"):
        raise FoamFormatError(f"{cd_path}: adjustTimeStep yes: the exchange files carry no time, so the "
                              "adapter needs a fixed deltaT")
    dt = foam.scalar(cd, "deltaT", cd_path)
    if not dt > 0:
        raise FoamFormatError(f"{cd_path}: deltaT is {dt}, not positive")
    end_time = foam.scalar(cd, "endTime", cd_path)
    start_from = foam.word(cd, "startFrom", cd_path, default="startTime")
    if start_from == "latestTime":
        times = foam.time_folders(case)
        start_time = times[-1][0] if times else 0.0
    elif start_from == "startTime":
        start_time = foam.scalar(cd, "startTime", cd_path, default=0.0)
    else:
        raise FoamFormatError(f"{cd_path}: startFrom {start_from}: use startTime or latestTime")
    calc = int(foam.scalar(fo, "calcFrequency", where, default=1.0))
    if calc < 1:
        raise FoamFormatError(f"{where}: calcFrequency {calc}: must be ≥ 1")
    time_out = foam.scalar(fo, "timeOut", where, default=100.0)

    wc = foam.word(cd, "writeControl", cd_path, default="timeStep")
    wi = foam.scalar(cd, "writeInterval", cd_path, default=0.0)
    write_steps = int(round(wi)) if wc == "timeStep" and wi >= 1 else None
    write_interval = wi if wc in ("runTime", "adjustableRunTime", "adjustable") and wi > 0 else None

    fv_path = os.path.join(case, "system", "fvSolution")
    iterations, sub = 1, False
    if os.path.exists(fv_path):
        fv = foam.read_dict(fv_path)
        ec = foam.lookup(fv, "PIMPLE/energyCoupling", fv_path)
        if isinstance(ec, dict) and fo_name in foam.words(foam.lookup(ec, "onLoop", fv_path, default=[])):
            iterations = int(foam.scalar(ec, "iterations", fv_path + ": PIMPLE/energyCoupling"))
            interval = int(foam.scalar(ec, "interval", fv_path + ": PIMPLE/energyCoupling", default=1.0))
            if iterations < 1:
                raise FoamFormatError(f"{fv_path}: PIMPLE/energyCoupling/iterations {iterations}: must be ≥ 1")
            if interval not in (0, 1):
                raise FoamFormatError(f"{fv_path}: PIMPLE/energyCoupling/interval {interval}: the adapter "
                                      "needs the loop on every time step (interval 1)")
            if foam.lookup(ec, "convergence", fv_path) is not None:
                raise FoamFormatError(f"{fv_path}: PIMPLE/energyCoupling/convergence: a loop that may stop "
                                      "early gives a varying number of exchanges; remove it")
            sub = True
            calc = 1
    return Settings(case=case, comms=comms, region=region, group=patch, dt=dt, start_time=start_time,
                    end_time=end_time, iterations=iterations, period=calc, sub_iterations=sub,
                    time_out=time_out, write_every_steps=write_steps,
                    write_interval=write_interval)
