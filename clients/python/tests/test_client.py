"""Tests of the Python client against a running daemon (address in
CALOR_ADDRESS; started by the Rust test tests/python_client.rs)."""

import os
import pathlib
import sys
import unittest

import numpy as np

import calor_client
from calor_client import Cancelled, Client, FailedPrecondition, InvalidArgument, NotFound, SolverDiverged, Unauthenticated, pb

ADDRESS = os.environ.get("CALOR_ADDRESS", "127.0.0.1:50051")
TOKEN = os.environ.get("CALOR_TOKEN")
EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"
sys.path.insert(0, str(EXAMPLES))

SCENE = """
[numerics]
spacing = 0.005
backend = "cpu"
precision = "f64"
[[material]]
name = "steel"
density = 7800.0
specific_heat = 500.0
conductivity = 20.0
[[body]]
name = "wall"
material = "steel"
shape = { type = "box", min = [0.0, 0.0, 0.0], max = [0.05, 0.02, 0.02] }
initial_temperature = 300.0
[[boundary]]
name = "wet"
body = "wall"
faces = ["x+"]
type = "coupled"
[[probe]]
name = "centre"
points = [[0.025, 0.01, 0.01]]
"""


class ClientTest(unittest.TestCase):
    def setUp(self):
        self.calor = Client(ADDRESS, token=TOKEN)

    def tearDown(self):
        self.calor.close()

    def test_radiation_as_a_net_flux_or_an_irradiation(self):
        # A net radiative flux is a flux of q + q_radiative, bit for bit; an
        # irradiation heats a wall with an emissivity by what the wall absorbs
        # less what it emits, reported as radiative heat, in the balance.
        hot = SCENE.replace('type = "coupled"', 'type = "coupled"\nemissivity = 0.8')
        with self.calor.create_domain(hot) as d, self.calor.create_domain(SCENE) as plain:
            for x in (d, plain):
                wet = x.boundaries["wet"]
                x.register_interface("wet", wet.points, wet.areas)
            n, zero, t_ref = 16, np.zeros(16), np.full(16, 300.0)
            a = d.step(1.0, radiative_flux={"wet": (np.full(n, 1e4), zero, t_ref, np.full(n, 5e3))}, tentative=True)
            b = plain.step(1.0, flux={"wet": np.full(n, 1.5e4)})
            np.testing.assert_array_equal(a.temperatures["wet"], b.temperatures["wet"])
            self.assertAlmostEqual(a.energy.radiative_heat, 5e3 * 0.02 * 0.02, delta=1e-12)
            g = 5.670374419e-8 * 1500.0 ** 4
            r = d.step(1.0, irradiation={"wet": (zero, zero, t_ref, np.full(n, g))}, tentative=True)
            # 0.8 σ (1500⁴ − T⁴) on 4 cm² for 1 s, T between 300 and 400 K.
            area = 0.02 * 0.02
            lo, hi = 0.8 * (g - 5.670374419e-8 * 400.0 ** 4) * area, 0.8 * (g - 5.670374419e-8 * 300.0 ** 4) * area
            self.assertTrue(lo < r.energy.radiative_heat < hi, (lo, r.energy.radiative_heat, hi))
            self.assertLess(r.energy.step_error, 1e-10)
            with self.assertRaises(InvalidArgument) as e:
                plain.step(1.0, irradiation={"wet": (zero, zero, t_ref, np.full(n, g))})
            self.assertEqual(e.exception.field, "loads[0].irradiation")

    def test_step_commit_rollback_with_numpy(self):
        with self.calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            self.assertEqual(wet.points.shape, (16, 3))
            self.assertAlmostEqual(wet.areas.sum(), 0.02 * 0.02, places=15)
            q = d.register_interface("wet", wet.points, wet.areas)
            self.assertEqual(q.unmatched, 0)
            a = d.step(1.0, flux={"wet": np.full(16, 2e4)}, tentative=True)
            b = d.step(1.0, flux={"wet": np.full(16, 2e4)}, tentative=True)
            np.testing.assert_array_equal(a.temperatures["wet"], b.temperatures["wet"])
            self.assertGreater(a.temperatures["wet"].min(), 300.0)
            self.assertLess(a.energy.step_error, 1e-10)
            self.assertGreaterEqual(a.server_seconds, a.compute_seconds)
            with self.assertRaises(FailedPrecondition):
                d.step(1.0, flux={"wet": np.full(16, 2e4)})
            # Per face flux or convection: with h = 0 everywhere it is the flux step, bit for bit.
            m = d.step(1.0, mixed={"wet": (np.full(16, 2e4), np.zeros(16), np.full(16, 300.0))}, tentative=True)
            np.testing.assert_array_equal(m.temperatures["wet"], a.temperatures["wet"])
            self.assertEqual(m.energy.interface_heat, a.energy.interface_heat)
            # The solid's response of a Robin step: h_s per face, the step
            # itself unchanged, and the wall's answer to 37 W/m² more.
            h, t_ref = np.full(16, 500.0), np.full(16, 350.0)
            r = d.step(1.0, robin={"wet": (h, t_ref)}, tentative=True, response=True)
            self.assertEqual(r.h_solid["wet"].shape, (16,))
            self.assertTrue((r.h_solid["wet"] > 0).all() and np.isfinite(r.h_solid["wet"]).all())
            plain = d.step(1.0, robin={"wet": (h, t_ref)}, tentative=True)
            np.testing.assert_array_equal(plain.temperatures["wet"], r.temperatures["wet"])
            self.assertEqual(plain.h_solid, {})
            more = d.step(1.0, mixed={"wet": (np.full(16, 37.0), h, t_ref)}, tentative=True)
            # Exact but for round-off of walls near 300 K (docs/coupling.md).
            np.testing.assert_allclose(37.0 / (more.temperatures["wet"] - r.temperatures["wet"]), r.h_solid["wet"],
                                       rtol=1e-6)
            self.assertEqual(d.rollback().time, 0.0)
            d.step(1.0, flux={"wet": np.full(16, 2e4)}, tentative=True)
            self.assertEqual(d.commit().time, 1.0)
            t = d.temperature()
            self.assertEqual(t.shape, (d.info.particles,))
            x = d.positions()
            self.assertEqual(x.shape, (len(t), 3))
            self.assertEqual(d.set_temperature(300.0 + 10 * x[:, 0], chunk_values=100), len(t))
            pts, vals = d.probes()["centre"]
            self.assertAlmostEqual(vals[0], 300.25, places=9)
            domain_id = d.id
        # The context manager deleted it.
        self.assertNotIn(domain_id, [i.domain_id for i in self.calor.domains()])

    def test_the_daemon_accelerates_a_stiff_flow_codes_iterations(self):
        """A flow code ten times stiffer than the wall (q = h_f (T_gas − T_w)
        at the walls answered): the plain exchange diverges, IQN-ILS in the
        daemon converges in a few iterations per step, each answer carrying
        the residual; bad settings are refused by field."""
        h_f, t_gas = 2e5, 600.0

        def iterate(acceleration, steps=2, limit=30, exchange=None):
            with self.calor.create_domain(SCENE) as d:
                wet = d.boundaries["wet"]
                d.register_interface("wet", wet.points, wet.areas, acceleration=acceleration, exchange=exchange)
                x, counts = np.full(16, 300.0), []
                for _ in range(steps):
                    for k in range(1, limit + 1):
                        r = d.step(1.0, flux={"wet": h_f * (t_gas - x)}, tentative=True)
                        c = r.convergence["wet"]
                        self.assertEqual(c.iteration, k)
                        x = r.temperatures["wet"]
                        if r.converged or c.residual > 1e5:
                            break
                    if not r.converged:
                        return None
                    counts.append(c.iteration)
                    d.commit()
                return counts

        plain = calor_client.Acceleration("constant", relaxation=1.0, max_residual=1e-6)
        self.assertIsNone(iterate(plain), "the plain exchange should diverge")
        counts = iterate(calor_client.Acceleration("iqn-ils", relaxation=0.1, max_residual=1e-6))
        self.assertIsNotNone(counts)
        self.assertLessEqual(max(counts), 6, counts)
        # The daemon's exchange converges without an acceleration of its own
        # (ω 1: only the residual check): its first iteration relaxes with
        # the registered overestimate 2 h_f, then it has measured h_f (3 and
        # 2 iterations, measured; the fewest a residual check allows is 2).
        counts = iterate(plain, exchange=calor_client.Exchange(fluid_h=2 * h_f))
        self.assertIsNotNone(counts, "the daemon's exchange should converge")
        self.assertLessEqual(max(counts), 3, counts)
        with self.calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            with self.assertRaises(InvalidArgument) as e:
                d.register_interface("wet", wet.points, wet.areas,
                                     acceleration=calor_client.Acceleration(relaxation=1.5, max_residual=1e-6))
            self.assertEqual(e.exception.field, "acceleration.relaxation")
            with self.assertRaises(InvalidArgument):
                d.register_interface("wet", wet.points, wet.areas, acceleration=calor_client.Acceleration("newton"))
            with self.assertRaises(InvalidArgument) as e:
                d.register_interface("wet", wet.points, wet.areas, exchange=calor_client.Exchange(fluid_h=-1.0))
            self.assertEqual(e.exception.field, "exchange.fluid_h")
            # A plain step with a registered fluid_h answers it as the coefficient.
            d.register_interface("wet", wet.points, wet.areas, exchange=calor_client.Exchange(fluid_h=h_f))
            r = d.step(1.0, flux={"wet": np.full(16, 1e3)})
            np.testing.assert_array_equal(r.exchange_h["wet"], np.full(16, h_f))
        # The solid's response on request: the step's own, nothing applied.
        with self.calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            d.register_interface("wet", wet.points, wet.areas)
            d.step(1.0, flux={"wet": np.full(16, 1e3)})
            time0 = d.wall_temperatures()["wet"]
            asked = d.response(1.0)["wet"]
            np.testing.assert_array_equal(d.wall_temperatures()["wet"], time0)
            r = d.step(1.0, flux={"wet": np.full(16, 1e3)}, tentative=True, response=True)
            d.rollback()
            np.testing.assert_allclose(asked, r.h_solid["wet"], rtol=1e-9)
            with self.assertRaises(InvalidArgument) as e:
                d.response(-1.0)
            self.assertEqual(e.exception.field, "response_dt")

    def test_sub_cycled_steps_keep_the_heat_for_the_solid(self):
        """Steps of 0.5 s into a window of 2 s: the heat waits in the window
        and the solid takes all of it when the window closes."""
        with self.calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            d.register_interface("wet", wet.points, wet.areas)
            q = np.linspace(1e4, 2e4, 16)
            sent, waiting = 0.0, []
            for k in range(4):
                r = d.step(0.5, flux={"wet": q}, solid_dt=2.0)
                sent += r.energy.interface_heat
                waiting.append(r.energy.window_heat)
                self.assertAlmostEqual(r.time, 0.5 * (k + 1), places=12)
            self.assertEqual(waiting[3], 0.0)
            np.testing.assert_allclose(waiting[:3], [sent / 4, sent / 2, 3 * sent / 4], rtol=1e-12)
            self.assertAlmostEqual(r.energy.heat_in / sent, 1.0, places=12)
            with self.assertRaises(InvalidArgument) as e:
                d.step(0.5, robin={"wet": (np.full(16, 10.0), np.full(16, 400.0))}, solid_dt=2.0)
            self.assertEqual(e.exception.field, "loads")

    def test_ranks_couple_their_own_faces_as_parts(self):
        """Three ranks (threads, each its own connection), one holding no face:
        the collective steps give the whole interface's temperatures bit for bit."""
        import threading
        with self.calor.create_domain(SCENE) as whole, self.calor.create_domain(SCENE) as split:
            wet = whole.boundaries["wet"]
            n = len(wet.areas)
            q = lambda k: 2e4 + 917.3 * np.sin(0.71 * np.arange(n)) - 3e3 * k
            whole.register_interface("wet", wet.points, wet.areas)
            for k in range(3):
                ref = whole.step(0.5, flux={"wet": q(k)}, tentative=k == 2).temperatures["wet"]
            whole.commit()
            mine = [np.arange(n)[1::2], np.arange(n)[0::2], np.arange(0)]
            got, errors = np.full(n, np.nan), []

            def rank(i):
                try:
                    with Client(ADDRESS, token=TOKEN) as c:
                        d = c.domain(split.id)
                        d.set_part(i, 3)
                        qa = d.register_interface("wet", wet.points[mine[i]], wet.areas[mine[i]])
                        assert (qa.faces, qa.parts, qa.part_faces) == (n, 3, len(mine[i])), qa
                        for k in range(3):
                            r = d.step(0.5, flux={"wet": q(k)[mine[i]]}, tentative=k == 2)
                        d.commit()
                        got[mine[i]] = r.temperatures["wet"]
                except Exception as e:  # reported by the main thread
                    errors.append(e)

            threads = [threading.Thread(target=rank, args=(i,)) for i in range(3)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            self.assertEqual(errors, [])
            np.testing.assert_array_equal(got, ref)
            self.assertEqual(split.refresh().committed_time, 1.5)

    def test_wall_temperatures_without_a_step_and_keep(self):
        with self.calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            d.register_interface("wet", wet.points, wet.areas)
            # The initial state, 300 K up to the read-out's round-off.
            np.testing.assert_allclose(d.wall_temperatures()["wet"], np.full(16, 300.0), rtol=0, atol=1e-9)
            a = d.step(1.0, flux={"wet": np.full(16, 2e4)})
            for _ in range(2):
                np.testing.assert_array_equal(d.wall_temperatures(["wet"])["wet"], a.temperatures["wet"])
            self.assertEqual(d.refresh().time, 1.0)
            # KEEP: the loads it had, as when the interface is left out.
            k = d.step(1.0, keep=["wet"], tentative=True)
            d.rollback()
            o = d.step(1.0, tentative=True)
            np.testing.assert_array_equal(k.temperatures["wet"], o.temperatures["wet"])
            np.testing.assert_array_equal(d.wall_temperatures()["wet"], o.temperatures["wet"])
            d.rollback()
            with self.assertRaises(NotFound):
                d.wall_temperatures(["dry"])
            with self.assertRaises(InvalidArgument) as e:
                d.wall_temperatures(["wet", "wet"])
            self.assertEqual(e.exception.field, "interfaces[1]")

    def test_a_held_domain_is_reattached_by_id(self):
        # A client that reconnected (or a daemon restarted from its state
        # folder) takes up a domain by its id and carries on stepping it.
        with self.calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            d.register_interface("wet", wet.points, wet.areas)
            d.step(1.0, flux={"wet": np.full(16, 2e4)})
            again = self.calor.domain(d.id, boundaries=["wet"])
            self.assertTrue(again.keep)
            np.testing.assert_array_equal(again.boundaries["wet"].points, wet.points)
            np.testing.assert_array_equal(again.boundaries["wet"].areas, wet.areas)
            self.assertEqual(list(again.info.interfaces), ["wet"])
            r = again.step(1.0, flux={"wet": np.full(16, 2e4)})
            self.assertEqual(r.time, 2.0)
            np.testing.assert_array_equal(again.temperature(), d.temperature())
        with self.assertRaises(calor_client.NotFound) as e:
            self.calor.domain("no-such-domain")
        self.assertEqual(e.exception.resource, ("domain", "no-such-domain"))

    def test_steps_are_retry_safe(self):
        # The same request id is applied once; a stale expected_time applies nothing.
        with self.calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            d.register_interface("wet", wet.points, wet.areas)
            q = {"wet": np.full(16, 2e4)}
            a = d.step(1.0, flux=q, request_id="first")
            b = d.step(1.0, flux=q, request_id="first")
            self.assertEqual((a.replayed, b.replayed), (False, True))
            np.testing.assert_array_equal(a.temperatures["wet"], b.temperatures["wet"])
            self.assertEqual((b.time, b.committed_time, d.refresh().time), (1.0, 1.0, 1.0))
            with self.assertRaises(calor_client.Aborted) as e:
                d.step(1.0, flux=q, expected_time=0.0)
            self.assertEqual(e.exception.reason, "STALE_STATE")
            self.assertEqual(float(e.exception.metadata["committed_time"]), 1.0)
            self.assertEqual(d.step(1.0, flux=q, expected_time=1.0).committed_time, 2.0)

    def test_typed_errors_name_the_field(self):
        with self.calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            d.register_interface("wet", wet.points, wet.areas)
            bad = np.full(16, 1e4)
            bad[5] = np.nan
            with self.assertRaises(InvalidArgument) as e:
                d.step(1.0, flux={"wet": bad})
            self.assertIn("loads[0].flux.q[5]", str(e.exception))
            # The same, machine-readably, from the google.rpc details.
            self.assertEqual((e.exception.reason, e.exception.field), ("INVALID_ARGUMENT", "loads[0].flux.q[5]"))
            with self.assertRaises(InvalidArgument) as e:
                d.step(0.0, flux={"wet": np.full(16, 1.0)})
            self.assertIn("dt", str(e.exception))
            with self.assertRaises(NotFound) as e:
                d.step(1.0, flux={"dry": np.full(16, 1.0)})
            self.assertEqual(e.exception.resource, ("interface", "dry"))
            with self.assertRaises(InvalidArgument):
                d.register_interface("wet", np.zeros((3, 2)), np.ones(3))
        with self.assertRaises(InvalidArgument) as e:
            self.calor.create_domain(SCENE.replace("density = 7800.0", "density = -1.0"))
        self.assertIn("density", str(e.exception))
        with self.assertRaises(InvalidArgument):
            self.calor.create_domain(SCENE, backend="tpu")
        # A solve that cannot converge: its own class, the residual in the details.
        implicit = SCENE.replace('precision = "f64"', 'precision = "f64"\nintegrator = "implicit"\n'
                                 'solver_max_iterations = 1\nsolver_tolerance = 1e-14')
        with self.calor.create_domain(implicit) as d:
            wet = d.boundaries["wet"]
            d.register_interface("wet", wet.points, wet.areas)
            with self.assertRaises(SolverDiverged) as e:
                d.step(5.0, flux={"wet": np.full(16, 5e4)})
            self.assertIsInstance(e.exception, FailedPrecondition)
            self.assertGreater(float(e.exception.metadata["residual"]), 1e-14)
            self.assertEqual(d.refresh().time, 0.0)

    def test_large_boundaries_are_streamed(self):
        big = SCENE.replace("spacing = 0.005", "spacing = 0.0002")
        big = big.replace("max = [0.05, 0.02, 0.02]", "max = [0.0006, 0.02, 0.02]").replace("[0.025, 0.01", "[0.0003, 0.01")
        with self.calor.create_domain(big) as d:
            wet = d.boundaries["wet"]
            # The daemon of tests/python_client.rs has a 256 KiB message limit: 560 kB of arrays stream.
            self.assertTrue(d.surfaces_streamed)
            self.assertEqual(wet.points.shape, (10000, 3))
            self.assertAlmostEqual(wet.areas.sum(), 4e-4, places=15)
            np.testing.assert_array_equal(wet.normals[:, 0], 1.0)

    @unittest.skipUnless(TOKEN, "the daemon runs without a token")
    def test_a_wrong_token_is_refused(self):
        with Client(ADDRESS, token="wrong") as c:
            with self.assertRaises(Unauthenticated):
                c.domains()
        with Client(ADDRESS) as c:
            with self.assertRaises(Unauthenticated):
                c.domains()

    def test_batch(self):
        scene = SCENE.replace('type = "coupled"', 'type = "heat_flux"\nheat_flux = 1e4') + "\n[run]\nend_time = 2.0\noutput_times = [2.0]\n"
        seen = []
        path = self.calor.run_batch(scene, f"py-{os.getpid()}", progress=seen.append)
        self.assertTrue(path.endswith("result.h5"))
        self.assertTrue(pathlib.Path(path).is_file())
        self.assertTrue(seen and seen[-1].end_time == 2.0)
        with self.assertRaises(FailedPrecondition):
            self.calor.run_batch(scene, f"py-{os.getpid()}")
        self.assertEqual(self.calor.batch(f"py-{os.getpid()}").state, pb.BATCH_RUN_STATE_SUCCEEDED)

    def test_a_batch_run_outlives_its_client_and_is_cancelled(self):
        scene = SCENE.replace('type = "coupled"', 'type = "heat_flux"\nheat_flux = 1e4') + "\n[run]\nend_time = 1e6\noutput_times = [1e6]\n"
        name = f"py-long-{os.getpid()}"
        with Client(ADDRESS, token=TOKEN) as other:
            self.assertEqual(other.start_batch(scene, name).state, pb.BATCH_RUN_STATE_RUNNING)
        # Its client is gone; the run goes on until cancelled.
        for run in self.calor.watch_batch(name):
            if run.progress.steps > 0:
                break
        self.assertEqual(self.calor.batch(name).state, pb.BATCH_RUN_STATE_RUNNING)
        self.calor.cancel_batch(name)
        final = list(self.calor.watch_batch(name))[-1]
        self.assertEqual(final.state, pb.BATCH_RUN_STATE_CANCELLED)
        self.assertLess(final.progress.time, 1e6)
        with self.assertRaises(Cancelled):
            self.calor.run_batch(scene, name + "-b", progress=lambda p: False)

    def test_examples_converge(self):
        import hot_gas_channel
        import partitioned_slab

        out = partitioned_slab.run(ADDRESS, TOKEN, verbose=False)
        self.assertTrue(partitioned_slab.check(out), out)
        out = hot_gas_channel.run(ADDRESS, TOKEN, verbose=False)
        self.assertTrue(hot_gas_channel.check(out), out)


if __name__ == "__main__":
    print("calor_client from", calor_client.__file__)
    unittest.main(verbosity=2)
