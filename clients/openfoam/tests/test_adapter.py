"""calor-openfoam's error paths and restart, against the real daemon.

The error-path cases drive the adapter with ``fake_foam.py`` (OpenFOAM's side
of the handshake, without the flow solve) on a synthetic case; the cases
named ``*_openfoam`` run the real chtMultiRegionFoam on the tutorial's coarse
mesh and are skipped without OpenFOAM unless CALOR_REQUIRE_OPENFOAM=1.

    CALOR_BIN=target/release/calor python3 clients/openfoam/tests/test_adapter.py
"""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
from calor_openfoam import foam, results  # noqa: E402

CALOR = os.environ.get("CALOR_BIN", "calor")
FAKE = os.path.join(HERE, "fake_foam.py")
TUTORIAL = os.path.join(HERE, "..", "tutorials", "flow-over-heated-plate")
ADAPTER = [sys.executable, "-m", "calor_openfoam.cli"]
HAVE_FOAM = bool(shutil.which("chtMultiRegionFoam")) or bool(os.environ.get("WM_PROJECT_DIR"))
if os.environ.get("CALOR_REQUIRE_OPENFOAM") == "1" and not HAVE_FOAM:
    raise SystemExit("CALOR_REQUIRE_OPENFOAM=1 but OpenFOAM's environment is not sourced")

N_FACES = 12
SCENE = """
[numerics]
spacing = 0.025
precision = "f64"
backend = "cpu"
integrator = "implicit"
time_step = 0.01
[[material]]
name = "m"
density = 1.0
specific_heat = 100.0
conductivity = 100.0
[[body]]
name = "plate"
material = "m"
initial_temperature = 310.0
shape = { type = "box", min = [0.0, -0.25, 0.0], max = [1.0, 0.0, 0.05] }
[[boundary]]
name = "interface"
body = "plate"
faces = ["y+"]
type = "coupled"
[[boundary]]
name = "heated"
body = "plate"
faces = ["y-"]
type = "temperature"
temperature = 310.0
"""


def synthetic_case(root: str, *, iterations: int = 2, end_time: float = 0.03, time_out: int = 20,
                   calc: int = 1) -> str:
    """A case folder with what the adapter reads: controlDict, fvSolution and
    the patch geometry of a row of N_FACES quads on y = 0."""
    case = os.path.join(root, "case")
    os.makedirs(os.path.join(case, "system"))
    with open(os.path.join(case, "system", "controlDict"), "w") as f:
        f.write(f"""FoamFile {{ version 2.0; format ascii; class dictionary; object controlDict; }}
deltaT 0.01; startFrom startTime; startTime 0; endTime {end_time}; writeControl timeStep; writeInterval 1;
functions
{{
    externalCoupled
    {{
        type externalCoupled; libs (fieldFunctionObjects); commsDir "<case>/comms"; initByExternal false;
        waitInterval 1; timeOut {time_out}; calcFrequency {calc};
        regions {{ fluid {{ interface {{ readFields (T); writeFields (T); }} }} }}
    }}
}}
""")
    with open(os.path.join(case, "system", "fvSolution"), "w") as f:
        if iterations:
            f.write(f"PIMPLE {{ nOuterCorrectors 2; energyCoupling {{ iterations {iterations}; interval 1; "
                    "onLoop (externalCoupled); } }\n")
        else:
            f.write("PIMPLE { nOuterCorrectors 1; }\n")
    folder = os.path.join(case, "comms", "fluid", "interface")
    os.makedirs(folder)
    xs = np.linspace(0.0, 1.0, N_FACES + 1)
    pts = [(x, 0.0, z) for x in xs for z in (0.0, 0.05)]
    with open(os.path.join(folder, "patchPoints"), "w") as f:
        f.write(f"{len(pts)}\n(\n" + "".join(f"({x} {y} {z})\n" for x, y, z in pts) + ")\n")
    with open(os.path.join(folder, "patchFaces"), "w") as f:
        f.write(f"{N_FACES}\n(\n" + "".join(f"4({2 * k} {2 * k + 2} {2 * k + 3} {2 * k + 1})\n"
                                            for k in range(N_FACES)) + ")\n")
    with open(os.path.join(case, "solid.toml"), "w") as f:
        f.write(SCENE)
    return case


def lines(path: str) -> int:
    if not os.path.exists(path):
        return 0
    with open(path, encoding="utf-8") as f:
        return sum(1 for _ in f)


def read_json(path: str) -> dict:
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def write_json(path: str, rec: dict):
    with open(path, "w", encoding="utf-8") as f:
        json.dump(rec, f)


def zombie_or_gone(pid: str) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="utf-8") as f:
            return f.read().split()[2] == "Z"
    except OSError:
        return True


class Daemon:
    def __init__(self, state: str):
        self.proc = subprocess.Popen([CALOR, "serve", "--listen", "127.0.0.1:0", "--state-dir", state],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        self.addr = self.proc.stdout.readline().split()[-1]

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()


ADAPTER_ENV = dict(os.environ, PYTHONPATH=os.path.join(HERE, ".."))


def adapter_cmd(case, *args, solver=()):
    """calor-openfoam on ``case`` and its solid.toml; with ``solver``, started by it."""
    cmd = ADAPTER + ["--case", case, "--scene", os.path.join(case, "solid.toml"), "--calor", CALOR, *args]
    return cmd + (["--", *solver] if solver else [])


def fake(case, *fake_args):
    return [sys.executable, FAKE, case, *fake_args]


def wait_for_lines(path: str, n: int, limit: float, poll: float = 0.05):
    """Until ``path`` has ``n`` lines (the exchange log's header and n − 1 exchanges), at most ``limit`` s."""
    t0 = time.monotonic()
    while lines(path) < n and time.monotonic() - t0 < limit:
        time.sleep(poll)


def tutorial_env() -> dict:
    """The environment with calor (CALOR_BIN's folder) first on PATH, as the tutorial's scripts want it."""
    return dict(os.environ, PATH=os.path.dirname(os.path.abspath(CALOR)) + ":" + os.environ["PATH"])


def run_adapter(case, *args, timeout=120, fake_args=()):
    t0 = time.monotonic()
    p = subprocess.run(adapter_cmd(case, *args, solver=fake(case, *fake_args)), capture_output=True, text=True,
                       timeout=timeout, env=ADAPTER_ENV)
    return p.returncode, p.stdout + p.stderr, time.monotonic() - t0


class Parsing(unittest.TestCase):
    def test_face_centres_and_areas_of_polygons(self):
        # A unit square, and an L-shaped hexagon of area 3 whose centroid
        # (5/6, 5/6) is not its points' mean (1, 1): the area-weighted fan
        # of triangles, as OpenFOAM computes face centres.
        pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                        [2, 0, 0], [2, 1, 0], [1, 2, 0], [0, 2, 0]], dtype=float)
        c, a = foam.face_centres_areas(pts, [[0, 1, 2, 3], [0, 4, 5, 2, 6, 7]], "test")
        np.testing.assert_allclose(a, [1.0, 3.0], rtol=1e-14)
        np.testing.assert_allclose(c[0], [0.5, 0.5, 0.0], atol=1e-14)
        np.testing.assert_allclose(c[1], [5 / 6, 5 / 6, 0.0], atol=1e-14)

    def test_dictionaries_with_includes_comments_and_lists(self):
        with tempfile.TemporaryDirectory() as d:
            os.makedirs(os.path.join(d, "system"))
            with open(os.path.join(d, "system", "inc"), "w") as f:
                f.write("energyCoupling { iterations 6; /* six */ interval 1; onLoop (externalCoupled); }\n")
            with open(os.path.join(d, "system", "fvSolution"), "w") as f:
                f.write('// a comment\nPIMPLE\n{\n    nOuterCorrectors 2;\n    #include "inc"\n}\n')
            fv = foam.read_dict(os.path.join(d, "system", "fvSolution"))
            self.assertEqual(foam.scalar(fv, "PIMPLE/energyCoupling/iterations", "fv"), 6.0)
            self.assertEqual(foam.words(foam.lookup(fv, "PIMPLE/energyCoupling/onLoop", "fv")), ["externalCoupled"])
            with self.assertRaises(foam.FoamFormatError) as e:
                foam.scalar(fv, "PIMPLE/nCorrectors", "system/fvSolution")
            self.assertIn("`PIMPLE/nCorrectors` is missing", str(e.exception))


class ErrorPaths(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="calor-of-")
        self.case = synthetic_case(self.tmp)

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def test_a_clean_run_counts_its_exchanges_and_commits(self):
        rc, out, _ = run_adapter(self.case, fake_args=["--exchanges", "6"])
        self.assertEqual(rc, 0, out)
        self.assertIn("done at t = 0.03 s: 6 exchanges, 3 Calor steps committed", out)
        rec = read_json(os.path.join(self.case, "calor-openfoam.json"))
        self.assertEqual(sorted(rec["snapshots"], key=float), ["0.01", "0.02", "0.03"])

    def test_the_daemon_accelerates_the_sub_iterations(self):
        # With --acceleration the adapter registers the interface with the
        # daemon's IQN-ILS and sends the walls it answers; the exchange log's
        # residual is the daemon's (fake_foam's T.out is the same each
        # exchange, so the iterations converge).
        rc, out, _ = run_adapter(self.case, "--acceleration", "iqn-ils", "--relaxation", "0.5",
                                 fake_args=["--exchanges", "6"])
        self.assertEqual(rc, 0, out)
        self.assertIn("the daemon accelerates (iqn-ils)", out)
        self.assertIn("done at t = 0.03 s: 6 exchanges, 3 Calor steps committed", out)
        rows = list(csv.DictReader(open(os.path.join(self.case, "calor-exchanges.csv"), encoding="utf-8")))
        self.assertEqual(len(rows), 6)
        self.assertTrue(all(float(r["residual_K"]) >= 0 for r in rows), rows)
        rc, out, _ = run_adapter(self.case, "--acceleration", "iqn-ils", "--aitken", fake_args=["--exchanges", "6"])
        self.assertNotEqual(rc, 0)
        self.assertIn("--acceleration and --aitken", out)

    def test_explicit_coupling_follows_calc_frequency(self):
        # Without energyCoupling OpenFOAM exchanges after steps 1, 6, 11, 16
        # of 20 (calcFrequency 5); the solid takes 1, 5, 5, 5 steps and the
        # last 4 with the loads it had, so it ends at OpenFOAM's end time.
        shutil.rmtree(self.case)
        case = synthetic_case(os.path.join(self.tmp, "x"), iterations=0, end_time=0.2, calc=5)
        rc, out, _ = run_adapter(case, fake_args=["--exchanges", "4"])
        self.assertEqual(rc, 0, out)
        self.assertIn("explicit, every 5 time step(s)", out)
        self.assertIn("done at t = 0.2 s: 4 exchanges, 5 Calor steps committed", out)
        rows = list(csv.DictReader(open(os.path.join(case, "calor-exchanges.csv"), encoding="utf-8")))
        self.assertEqual([r["step"] for r in rows], ["1", "6", "11", "16"])

    def test_fewer_exchanges_than_the_settings_give_is_an_error(self):
        # The files carry no time: a case that ran differently from its
        # settings must not pass silently.
        rc, out, _ = run_adapter(self.case, fake_args=["--exchanges", "5"])
        self.assertEqual(rc, 1, out)
        self.assertIn("finished after 5 exchanges; its settings give 6", out)

    def test_a_face_count_that_disagrees_with_the_registered_interface(self):
        rc, out, dt = run_adapter(self.case, fake_args=["--exchanges", "6", "--extra-faces", "3"])
        self.assertEqual(rc, 1, out)
        self.assertIn(f"{N_FACES + 3} faces, but {N_FACES} are registered on `interface`", out)
        self.assertLess(dt, 30, "the adapter must stop at once, not wait")

    def test_nan_in_t_out_is_refused_with_its_line(self):
        rc, out, _ = run_adapter(self.case, fake_args=["--exchanges", "6", "--nan-at", "2"])
        self.assertEqual(rc, 1, out)
        self.assertIn("T.out:3 (face 1): qDot is nan", out)

    def test_a_stale_lock_from_an_earlier_run_is_removed(self):
        comms = os.path.join(self.case, "comms")
        with open(os.path.join(comms, "OpenFOAM.lock"), "w") as f:
            f.write("status=done\n")
        with open(os.path.join(comms, "fluid", "interface", "T.out"), "w") as f:
            f.write("1 2 3 4\n")  # an earlier run's data: answering it would be wrong
        rc, out, _ = run_adapter(self.case, fake_args=["--exchanges", "6"])
        self.assertEqual(rc, 0, out)
        self.assertIn("removed a stale exchange file from an earlier run", out)
        self.assertIn("OpenFOAM.lock (status=done)", out)

    def test_a_missing_patch_names_the_patches_there_are(self):
        rc, out, _ = run_adapter(self.case, "--patch", "wall", fake_args=["--exchanges", "6"])
        self.assertEqual(rc, 1, out)
        self.assertIn("has no coupled patch `wall` (it couples: interface)", out)

    def test_openfoam_exiting_mid_run_is_reported_at_once(self):
        rc, out, dt = run_adapter(self.case, fake_args=["--exchanges", "6", "--die-at", "3"])
        self.assertEqual(rc, 1, out)
        self.assertIn("OpenFOAM exited with status 3 in the middle of the coupled run", out)
        self.assertLess(dt, 30)

    def test_openfoam_silent_past_the_timeout(self):
        rc, out, dt = run_adapter(self.case, "--timeout", "2", fake_args=["--exchanges", "6", "--pause", "30"])
        self.assertEqual(rc, 1, out)
        self.assertIn("OpenFOAM sent nothing for 2 s", out)
        self.assertLess(dt, 20)

    def test_a_killed_daemon_stops_the_run_with_a_message(self):
        d = Daemon(os.path.join(self.tmp, "state"))
        try:
            cmd = adapter_cmd(self.case, "--daemon", d.addr,
                              solver=fake(self.case, "--exchanges", "200", "--pause", "0.1"))
            p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ADAPTER_ENV)
            t0 = time.monotonic()
            wait_for_lines(os.path.join(self.case, "calor-exchanges.csv"), 4, 30)
            d.proc.kill()
            out, _ = p.communicate(timeout=60)
            p.stdout.close()
            self.assertEqual(p.returncode, 1, out)
            self.assertIn("the Calor daemon is gone", out)
            self.assertLess(time.monotonic() - t0, 30)
        finally:
            d.stop()

    def test_a_killed_adapter_takes_its_daemon_and_solver_with_it(self):
        # The daemon the adapter started saves its domain on the SIGTERM that
        # the adapter's death sends it; nothing is left running.
        cmd = adapter_cmd(self.case, solver=fake(self.case, "--exchanges", "200", "--pause", "0.1"))
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ADAPTER_ENV)
        wait_for_lines(os.path.join(self.case, "calor-exchanges.csv"), 4, 30)
        children = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True).stdout.split()
        self.assertEqual(len(children), 2, "the daemon and the solver")
        p.kill()
        p.wait()
        deadline = time.monotonic() + 15
        alive = children
        while alive and time.monotonic() < deadline:
            alive = [c for c in children if not zombie_or_gone(c)]
            time.sleep(0.1)
        self.assertEqual(alive, [], "children left running after the adapter was killed")
        saved = os.listdir(os.path.join(self.case, "calor-state"))
        self.assertTrue(any(n.endswith(".h5") for n in saved), saved)


@unittest.skipUnless(HAVE_FOAM, "OpenFOAM is not installed (apt-get install openfoam) or not sourced")
class WithOpenFOAM(unittest.TestCase):
    """The tutorial's coarse case with the real chtMultiRegionFoam."""

    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="calor-of-")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def allrun(self, out, *args, script="Allrun"):
        # These tests are the externalCoupled adapter's (Allrun's default is the plug-in).
        if script == "Allrun":
            args = ("--adapter", "external", *args)
        p = subprocess.run([os.path.join(TUTORIAL, script), "--mesh", "coarse", "--out", out, *args],
                           capture_output=True, text=True, timeout=600, env=tutorial_env())
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        return p.stdout + p.stderr

    def plug_in(self, lib, out, *args):
        """Allrun on the compiled plug-in ``lib`` into ``out``: its output."""
        p = subprocess.run([os.path.join(TUTORIAL, "Allrun"), "--adapter", "native", "--lib", lib, "--out", out, *args],
                           capture_output=True, text=True, timeout=600, env=tutorial_env())
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        return p.stdout

    def compare(self, run, mono, max_dtheta="0.01"):
        """compare's bounds on ``run`` against ``mono``: max |dθ| ``max_dtheta``,
        mean 0.003, plate-gas heat 1e-3 (the tutorial's acceptance figures)."""
        c = subprocess.run([sys.executable, os.path.join(TUTORIAL, "compare"), "--partitioned", run,
                            "--monolithic", mono, "--png", os.path.join(self.tmp, "compare.png"),
                            "--max-dtheta", max_dtheta, "--mean-dtheta", "0.003", "--max-energy", "1e-3"],
                           capture_output=True, text=True, env=ADAPTER_ENV)
        print(c.stdout, file=sys.stderr)
        self.assertEqual(c.returncode, 0, c.stdout + c.stderr)

    def test_partitioned_matches_monolithic_on_the_coarse_mesh_openfoam(self):
        # The tutorial as Allrun runs it (robin exchange, 8 sub-iterations)
        # on the 42 x 8 mesh to t = 0.1 s, against chtMultiRegionFoam with
        # the plate as a solid region (24 sweeps). Bounds: the tutorial's own
        # acceptance figures (max |dθ| 0.01, mean 0.003, plate-gas heat 1e-3);
        # measured here 0.0072 (the first face, at the plate's leading
        # corner), 0.0006 and 1.6e-6.
        part, mono = os.path.join(self.tmp, "partitioned"), os.path.join(self.tmp, "monolithic")
        self.allrun(mono, "--end-time", "0.1", script="Allrun.monolithic")
        out = self.allrun(part, "--end-time", "0.1")
        self.assertIn("done at t = 0.1 s: 80 exchanges, 10 Calor steps committed", out)
        self.compare(part, mono)

    @unittest.skipUnless(os.environ.get("CALOR_OPENFOAM_LIB"), "the plug-in is not built (CALOR_OPENFOAM_LIB)")
    def test_the_plug_in_matches_monolithic_serial_and_on_two_ranks_openfoam(self):
        # The tutorial on the compiled plug-in (Allrun's default adapter),
        # 2 outer correctors and 20 energy sweeps per step (each a coupling
        # iteration), coarse mesh to t = 0.1 s, against the monolithic run
        # with the same sweeps: the tutorial's acceptance bounds (max |dθ|
        # 0.01, mean 0.003, heat 1e-3); measured 0.0097 (the leading
        # corner's first face), 0.0010, 7.2e-6. Decomposed on 2 ranks (each
        # couples its own faces, a partitioned interface) the same bounds,
        # and the serial run's wall temperatures to 1e-3 K: the gas's
        # intermediate solves stop at relTol 0.01 (p_rgh) and 0.1 (U), where
        # decomposed preconditioners stop elsewhere (measured 3.9e-5 K of a
        # 10 K range).
        lib = os.environ["CALOR_OPENFOAM_LIB"]
        mono = os.path.join(self.tmp, "monolithic")
        self.allrun(mono, "--end-time", "0.1", "--iterations", "20", script="Allrun.monolithic")
        runs = {}
        for np_ in ("1", "2"):
            run = os.path.join(self.tmp, f"native-{np_}")
            out = self.plug_in(lib, run, "--mesh", "coarse", "--end-time", "0.1", "--iterations", "20", "--np", np_)
            self.assertIn(f"native adapter, {np_} rank(s)", out)
            self.compare(run, mono)
            runs[np_] = results.read_interface_csv(os.path.join(run, "interface.csv"))
        for t, serial in runs["1"].items():
            decomposed = runs["2"][t]
            self.assertEqual(serial.shape, decomposed.shape)
            diff = float(np.abs(serial[:, 3] - decomposed[:, 3]).max())
            print(f"plug-in at t = {t}: 2 ranks against 1, max |dT| {diff:.2e} K", file=sys.stderr)
            self.assertLess(diff, 1e-3, f"t = {t}")
        # The daemon's exchange under its IQN-ILS (ω 1, residual 1e-3 K):
        # the same bounds in a fraction of the 22 exchanges a step of the
        # run above, each step's count and last residual in coupling.csv.
        # Measured: max 0.0040, mean 0.0003, heat 1.1e-4; 10, 7, 5
        # exchanges in the first three steps (the gas's conductance not yet
        # measured, the walls' first rise), then 2 or 3 (3.7 a step). Bound:
        # every step from the fourth on in at most 3, the goal of the
        # daemon's exchange (the fine mesh to 1 s: docs/openfoam.md).
        run = os.path.join(self.tmp, "native-iqn")
        self.plug_in(lib, run, "--mesh", "coarse", "--end-time", "0.1", "--iterations", "20", "--scheme", "daemon",
                     "--acceleration", "iqn-ils", "--relaxation", "1", "--tolerance", "1e-3")
        self.compare(run, mono)
        with open(os.path.join(run, "coupling.csv"), encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        self.assertEqual(len(rows), 10)
        mean = sum(int(r["iterations"]) for r in rows) / len(rows)
        print(f"plug-in, the daemon's exchange with IQN-ILS: {mean:.2f} exchanges per step", file=sys.stderr)
        self.assertTrue(all(int(r["iterations"]) <= 3 for r in rows[3:]), rows)
        # Every step converged within its sweeps.
        self.assertTrue(all(float(r["residual"]) <= 1e-3 for r in rows), rows)

    def test_the_plug_in_on_the_3d_duct_on_two_ranks_openfoam(self):
        # The 3D case (--mesh duct: no-slip side walls, 480 interface faces
        # over x and z), 20 energy sweeps, to t = 0.05 s, decomposed across
        # the depth so that each rank couples its own half of the plate,
        # against the monolithic run with the same sweeps. Bounds: max
        # |dθ| 0.02 and mean 0.003, the 1 s figures of the full run (0.0189
        # and 0.0028, docs/openfoam.md): what is left is Calor's uniform
        # 0.025 m lattice against the gas's cells graded fivefold towards
        # the leading edge, where the largest difference sits; the plate's
        # and the gas's heat agree to 1e-3 (the coupling converged).
        lib = os.environ["CALOR_OPENFOAM_LIB"]
        mono = os.path.join(self.tmp, "duct-monolithic")
        self.allrun(mono, "--mesh", "duct", "--end-time", "0.05", "--iterations", "20", script="Allrun.monolithic")
        run = os.path.join(self.tmp, "duct-2")
        out = self.plug_in(lib, run, "--mesh", "duct", "--end-time", "0.05", "--iterations", "20", "--np", "2")
        self.assertIn("native adapter, 2 rank(s)", out)
        log = open(os.path.join(run, "log.chtMultiRegionFoam"), encoding="utf-8").read()
        self.assertIn("(480 faces in 2 part(s)", log)
        self.compare(run, mono, max_dtheta="0.02")

    def test_stop_and_restart_continue_the_run_and_a_mismatched_pair_is_refused_openfoam(self):
        ref = os.path.join(self.tmp, "ref")
        self.allrun(ref, "--end-time", "0.06", "--iterations", "2")
        run = os.path.join(self.tmp, "run")
        # Stopped by SIGTERM part-way: OpenFOAM writes and stops at the end
        # of the time step, Calor snapshots the same time.
        env = tutorial_env()
        p = subprocess.Popen([os.path.join(TUTORIAL, "Allrun"), "--adapter", "external", "--mesh", "coarse", "--out",
                              run, "--end-time",
                              "0.06", "--iterations", "2"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, env=env, start_new_session=True)
        wait_for_lines(os.path.join(run, "calor-exchanges.csv"), 4, 120, poll=0.1)
        adapter = subprocess.run(["pgrep", "-f", f"calor_openfoam.cli --case {run}|calor-openfoam --case {run}"],
                                 capture_output=True, text=True).stdout.split()
        self.assertTrue(adapter, "the adapter's pid")
        os.kill(int(adapter[0]), signal.SIGTERM)
        out, _ = p.communicate(timeout=120)
        self.assertIn("OpenFOAM writes and stops at t =", out)
        rec = read_json(os.path.join(run, "calor-openfoam.json"))
        latest = foam.time_folders(run)[-1][0]
        self.assertGreater(latest, 0)
        self.assertLess(latest, 0.06)
        self.assertIn(f"{latest:.9g}", rec["snapshots"])
        # A mismatched pair: OpenFOAM's latest time without its snapshot.
        saved = dict(rec)
        rec["snapshots"] = {t: n for t, n in rec["snapshots"].items() if float(t) != latest}
        write_json(os.path.join(run, "calor-openfoam.json"), rec)
        r = subprocess.run([os.path.join(TUTORIAL, "Allrun"), "--adapter", "external", "--out", run, "--restart",
                            "--mesh", "coarse",
                            "--iterations", "2"], capture_output=True, text=True, env=env, timeout=120)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn(f"OpenFOAM restarts from t = {latest:.9g} s, but no Calor snapshot", r.stdout + r.stderr)
        write_json(os.path.join(run, "calor-openfoam.json"), saved)
        self.allrun(run, "--restart", "--iterations", "2")
        a = results.read_interface_csv(os.path.join(ref, "interface.csv"))
        b = results.read_interface_csv(os.path.join(run, "interface.csv"))
        t_end = max(a)
        self.assertIn(t_end, b)
        # Calor's state is restored bit for bit, but OpenFOAM's own restart is
        # not exact: the monolithic case restarted the same way (at 0.03 s of
        # 0.06 s, fields written with 17 digits) ends 6.6e-6 K from its
        # uninterrupted run (measured). Bound: 2e-5 K, 3 times that, 2e-6 of
        # the 10 K rise; the restart with the Robin model's slope lost ended
        # 7e-4 K off.
        dt_end = np.abs(a[t_end][:, 3] - b[t_end][:, 3]).max()
        print(f"restart: max |dT| at t = {t_end} s against the uninterrupted run: {dt_end:.3g} K", file=sys.stderr)
        self.assertLess(dt_end, 2e-5)

    def test_a_killed_adapter_makes_openfoam_stop_after_its_timeout_openfoam(self):
        # OpenFOAM started on its own (attach mode) waits at most timeOut for
        # the adapter, then stops with an error: nothing hangs.
        run = os.path.join(self.tmp, "attach")
        self.allrun(run, "--end-time", "0.01", "--iterations", "1")
        for t, name in foam.time_folders(run):
            if t > 0:
                shutil.rmtree(os.path.join(run, name))
        os.remove(os.path.join(run, "calor-openfoam.json"))
        subprocess.run(["sed", "-i", "s/timeOut .*/timeOut         3;/", os.path.join(run, "system", "coupling")],
                       check=True)
        subprocess.run(["sed", "-i", "s/^endTime .*/endTime 1;/", os.path.join(run, "system", "controlDict")],
                       check=True)
        d = Daemon(os.path.join(self.tmp, "state"))
        try:
            ad = subprocess.Popen(adapter_cmd(run, "--daemon", d.addr), stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, env=ADAPTER_ENV)
            time.sleep(1.0)
            of = subprocess.Popen(["chtMultiRegionFoam"], cwd=run, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
            wait_for_lines(os.path.join(run, "calor-exchanges.csv"), 3, 60)
            ad.kill()
            ad.wait()
            t_kill = time.monotonic()
            out, _ = of.communicate(timeout=60)
            waited = time.monotonic() - t_kill
            self.assertNotEqual(of.returncode, 0)
            self.assertIn("Wait time exceeded", out)
            # timeOut 3 s, plus the step in progress and waitInterval's 1 s.
            self.assertLess(waited, 15)
        finally:
            d.stop()


if __name__ == "__main__":
    unittest.main(verbosity=2)
