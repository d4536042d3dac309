"""``calor-openfoam``: couples an OpenFOAM case to a Calor domain.

    calor-openfoam --case DIR --scene solid.toml [--daemon ADDR] [-- SOLVER ARGS...]

With a solver command after ``--`` the adapter starts OpenFOAM itself (in
DIR, its output in ``DIR/log.<solver>``), after clearing a stale lock, and
stops it cleanly on Ctrl-C or SIGTERM. Without one, start the adapter first
and OpenFOAM second. Without ``--daemon`` it starts ``calor serve`` on a
loopback port, with its state folder in ``DIR/calor-state``.

Exit status: 0 done (or stopped on request, with a snapshot to restart
from), 1 an error (the message says which and why), 2 bad arguments.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
from typing import List, Optional

import calor_client as cc

from .adapter import Adapter, AdapterError, Options
from .exchange import ExchangeError
from .foam import FoamFormatError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="calor-openfoam", description="Couples a patch of an OpenFOAM case to a "
                                "Calor domain through externalCoupled (docs/openfoam.md).",
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--case", required=True, help="the OpenFOAM case folder")
    p.add_argument("--scene", required=True, help="the solid's Calor scene (TOML) with a `coupled` boundary")
    p.add_argument("--daemon", help="address of a running `calor serve` (default: start one on loopback)")
    p.add_argument("--token-file", help="bearer token file of the daemon")
    p.add_argument("--calor", default="calor", help="the calor binary, to start a daemon (default: on PATH)")
    p.add_argument("--boundary", help="the scene's coupled boundary (default: its only one)")
    p.add_argument("--patch", help="the coupled patch (group) (default: the function object's only one)")
    p.add_argument("--function", help="the externalCoupled function object's name (default: the only one)")
    p.add_argument("--scheme", choices=("robin", "flux", "daemon"), default="robin",
                   help="what Calor takes from the fluid: its linearised flux h (T_cell − T_w) (robin, default), "
                        "its heat flux (flux: Dirichlet–Neumann) or its heat flux answered with the daemon's "
                        "Robin coefficient (daemon)")
    p.add_argument("--robin-h", choices=("secant", "cell"), default="secant",
                   help="the Robin exchange's h: the fluid's response estimated from the exchanges (secant, "
                        "default) or T.out's htc (cell)")
    p.add_argument("--relaxation", type=float, default=1.0,
                   help="ω of the wall temperature sent, (0, 1] (default 1; the first ω with --aitken)")
    p.add_argument("--aitken", action="store_true", help="Aitken's dynamic ω across sub-iterations")
    p.add_argument("--acceleration", choices=("constant", "aitken", "iqn-ils"),
                   help="the daemon accelerates the sub-iterations (ω --relaxation; docs/coupling.md, "
                        "\"Acceleration\") instead of the adapter's relaxation")
    p.add_argument("--residual", type=float, default=1e-4,
                   help="with --acceleration: the interface residual [K] the daemon calls converged (default 1e-4)")
    p.add_argument("--timeout", type=float, help="longest wait for one exchange [s] (default: timeOut + 10)")
    p.add_argument("--tolerance", type=float, help="face-to-surface distance tolerance [m] (default: h)")
    p.add_argument("--snapshot-prefix", help="snapshot names' prefix (default: the case folder's name)")
    p.add_argument("--log", help="OpenFOAM's log, checked for the time of each step (default with a solver "
                                 "command: its own log)")
    p.add_argument("--keep", action="store_true", help="leave the domain on the daemon at the end")
    p.add_argument("solver", nargs=argparse.REMAINDER, help="-- SOLVER ARGS: start OpenFOAM with this command")
    return p


def _with_parent_death(cmd: List[str], cwd: Optional[str] = None) -> List[str]:
    """``cmd`` started so that it gets SIGTERM when the adapter dies (Linux's
    PR_SET_PDEATHSIG), so a killed adapter leaves no daemon or solver behind:
    the daemon saves its domains on that SIGTERM. util-linux's ``setpriv
    --pdeathsig TERM`` sets it between fork and exec; Python code there (a
    ``preexec_fn``) is unsafe beside the gRPC client's threads (a solver
    started that way was once found dead of SIGABRT before its first
    exchange). Without setpriv
    the child is started plainly and outlives a killed adapter. The command
    is resolved first (on PATH, or relative to ``cwd`` where it names a
    path), so that a missing one is an OSError here as before."""
    if os.sep in cmd[0]:
        path = os.path.join(cwd or ".", cmd[0])
        exe = os.path.abspath(path) if os.access(path, os.X_OK) else None
    else:
        exe = shutil.which(cmd[0])
    if exe is None:
        raise FileNotFoundError(2, os.strerror(2), cmd[0])
    setpriv = shutil.which("setpriv")
    return [setpriv, "--pdeathsig", "TERM", "--", exe, *cmd[1:]] if setpriv else [exe, *cmd[1:]]


class _Daemon:
    """A `calor serve` on a loopback port, for the length of the run."""

    def __init__(self, calor: str, state: str):
        exe = shutil.which(calor) or calor
        os.makedirs(state, exist_ok=True)
        try:
            self.proc = subprocess.Popen(_with_parent_death([exe, "serve", "--listen", "127.0.0.1:0",
                                                             "--state-dir", state]),
                                         stdout=subprocess.PIPE, stderr=None, text=True, start_new_session=True)
        except OSError as e:
            raise AdapterError(f"cannot start the daemon `{calor} serve` ({e.strerror}); put calor on PATH, "
                               "give --calor, or --daemon ADDR") from None
        line = self.proc.stdout.readline()
        if "listening on" not in line:
            self.proc.wait(timeout=10)
            raise AdapterError(f"`{calor} serve` did not start (exit {self.proc.returncode}): {line.strip()}")
        self.address = line.rsplit(" ", 1)[-1].strip()

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def main(argv: Optional[List[str]] = None) -> int:
    a = _parser().parse_args(argv)
    solver_cmd = a.solver[1:] if a.solver[:1] == ["--"] else a.solver
    case = os.path.abspath(a.case)
    if not os.path.isdir(os.path.join(case, "system")):
        print(f"calor-openfoam: --case {a.case}: not an OpenFOAM case (no system/ folder)", file=sys.stderr)
        return 2
    daemon = solver = None
    adapter = None
    signals = {"n": 0}

    def on_signal(signum, _frame):
        signals["n"] += 1
        if adapter is not None:
            adapter.stop_requested = True
        if signals["n"] == 1:
            print(f"calor-openfoam: {signal.Signals(signum).name}: OpenFOAM writes and stops at the end of this "
                  "time step (again to abort)", file=sys.stderr, flush=True)
        else:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    client = None
    try:
        if a.daemon:
            address = a.daemon
        else:
            daemon = _Daemon(a.calor, os.path.join(case, "calor-state"))
            address = daemon.address
        token = open(a.token_file, encoding="utf-8").read().strip() if a.token_file else None
        client = cc.Client(address, token=token, timeout=600.0)
        log = a.log
        if solver_cmd and not log:
            log = os.path.join(case, "log." + os.path.basename(solver_cmd[0]))
        opts = Options(case=case, scene=a.scene, boundary=a.boundary, patch=a.patch, function=a.function,
                       scheme=a.scheme, relaxation=a.relaxation, aitken=a.aitken, timeout=a.timeout,
                       snapshot_prefix=a.snapshot_prefix, log=log, tolerance=a.tolerance,
                       robin_h=a.robin_h, acceleration=a.acceleration, residual=a.residual)
        adapter = Adapter(client, opts)
        for p in adapter.hand.clear_stale() if solver_cmd else []:
            print(f"calor-openfoam: removed a stale exchange file from an earlier run: {p}", file=sys.stderr)
        if not solver_cmd:
            state = adapter.hand.lock_state()
            if state is not None and "status=done" in state:
                os.remove(adapter.s.lock)
                print(f"calor-openfoam: removed a stale lock from an earlier run: {adapter.s.lock} "
                      f"({state.strip()})", file=sys.stderr)
        adapter.start()
        if solver_cmd:
            logf = open(log, "w", encoding="utf-8")
            try:
                solver = subprocess.Popen(_with_parent_death(solver_cmd, case), cwd=case, stdout=logf,
                                          stderr=subprocess.STDOUT, start_new_session=True)
            except OSError as e:
                raise AdapterError(f"cannot start `{' '.join(solver_cmd)}` ({e.strerror})") from None
            adapter.hand.solver = solver
        rc = adapter.run()
        if solver is not None:
            code = solver.wait()
            if code != 0:
                print(f"calor-openfoam: OpenFOAM exited with status {code} (see {log})", file=sys.stderr)
                rc = 1
        return rc
    except KeyboardInterrupt:
        print("calor-openfoam: aborted; the last snapshot of the case is the restart point", file=sys.stderr)
        return 1
    except (AdapterError, ExchangeError, FoamFormatError) as e:
        print(f"calor-openfoam: {e}", file=sys.stderr)
        return 1
    except cc.Unavailable as e:
        print(f"calor-openfoam: the Calor daemon is gone ({e}); the case's last snapshot is the restart point",
              file=sys.stderr)
        return 1
    except cc.CalorError as e:
        print(f"calor-openfoam: Calor refused: {e}", file=sys.stderr)
        return 1
    finally:
        if adapter is not None and adapter.domain is not None and not a.keep:
            # Done or failed, the case's snapshots are the restart points.
            try:
                adapter.domain.delete()
            except (cc.CalorError, ValueError):
                pass
        if solver is not None and solver.poll() is None:
            # An error on our side: OpenFOAM would wait its timeOut for the lock.
            solver.send_signal(signal.SIGTERM)
            try:
                solver.wait(timeout=20)
            except subprocess.TimeoutExpired:
                solver.kill()
        if client is not None:
            client.close()
        if daemon is not None:
            daemon.stop()


if __name__ == "__main__":
    sys.exit(main())
