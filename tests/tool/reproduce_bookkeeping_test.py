#!/usr/bin/python3
"""The bookkeeping of scripts/reproduce and scripts/figures without running apb: a unit's
state from a fake results tree (done / partial / missing / stale), the manifest's checks, the
grid's order and dependencies, the backbone provenance check, and the statistics (AUC and
intervals against hand computation, the bootstrap deterministic)."""
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
import types
import unittest
import unittest.mock

import h5py
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                                "scripts"))
from repro import (backbones, commands, committer, grid, grid_state, machine,  # noqa: E402
                   meta_dt, rates, report, results_io, run_lock, runner, stats, store)


def finished_unit(folder, record=None):
    store.write_unit(folder, {"curve.csv": "step,learner,return\n0,0,-1\n",
                              store.UNIT_JSON: json.dumps(record or {"unit": "x"})})


class StoreTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.results = os.path.join(self.tmp.name, "results", "e", "apb-param", "seed1")
        self.work = os.path.join(self.tmp.name, "work", "e", "apb-param", "seed1")

    def tearDown(self):
        self.tmp.cleanup()

    def state(self, check=None):
        return store.classify(self.results, self.work, check)

    def test_missing_then_done(self):
        self.assertEqual(self.state().state, "missing")
        finished_unit(self.results)
        self.assertEqual(self.state().state, "done")
        self.assertEqual(os.listdir(os.path.dirname(self.results)), ["seed1"])  # no tmp left

    def test_no_manifest_is_partial(self):
        os.makedirs(self.results)
        with open(os.path.join(self.results, "curve.csv"), "w") as f:
            f.write("step,learner,return\n")
        s = self.state()
        self.assertEqual(s.state, "partial")
        self.assertIn("no 'done' manifest", s.detail)

    def test_changed_missing_or_extra_file_is_partial(self):
        finished_unit(self.results)
        with open(os.path.join(self.results, "curve.csv"), "a") as f:
            f.write("1,0,2\n")
        self.assertIn("curve.csv does not match its checksum", self.state().detail)
        os.remove(os.path.join(self.results, "curve.csv"))
        self.assertIn("curve.csv is listed in 'done' but missing", self.state().detail)
        finished_unit(self.results)  # an unfinished folder is replaced
        with open(os.path.join(self.results, "extra.txt"), "w") as f:
            f.write("x")
        self.assertIn("files not in 'done': extra.txt", self.state().detail)

    def test_finished_unit_is_not_overwritten(self):
        finished_unit(self.results)
        with self.assertRaisesRegex(Exception, "already a finished unit"):
            finished_unit(self.results)

    def test_work_dir_is_partial_with_its_progress(self):
        os.makedirs(self.work)
        with open(os.path.join(self.work, "curve.csv"), "w") as f:
            f.write("step,learner,return\n0,0,-1\n2000,0,-1\n")
        with open(os.path.join(self.work, "config.toml"), "w") as f:
            f.write("family = \"x\"\nsteps = 8000\n")
        s = self.state()
        self.assertEqual((s.state, s.progress), ("partial", 0.25))
        self.assertIn("25% done", s.detail)

    def write_checkpoint(self, step):
        with h5py.File(os.path.join(self.work, "checkpoint.h5"), "w") as f:
            f["loop/step"] = np.array([step], dtype=np.int64)

    def test_a_checkpoint_past_the_curve_is_where_a_resume_starts(self):
        self.test_work_dir_is_partial_with_its_progress()
        self.write_checkpoint(4000)
        self.assertEqual(self.state().progress, 0.5)
        self.write_checkpoint(1000)  # the curve's last point is further on
        self.assertEqual(self.state().progress, 0.25)
        with open(os.path.join(self.work, "checkpoint.h5"), "wb") as f:
            f.write(b"not hdf5")  # unreadable: the curve alone
        self.assertEqual(self.state().progress, 0.25)

    def test_a_running_unit_is_where_its_log_says(self):
        self.test_work_dir_is_partial_with_its_progress()
        with open(self.work + ".log", "w") as f:
            f.write("# apb maml ...\n400/8000 (  5%)  1m elapsed\n6000/8000 ( 75%)  9m elapsed\n"
                    "final evaluation at step 8000\n")
        self.assertEqual(store.logged_progress(self.work), (6000, 8000))
        ctx = runner.Context([], None, self.tmp.name, os.path.join(self.tmp.name, "work"), "")
        unit = types.SimpleNamespace(kind="baseline", id="e/apb-param/seed1")
        s = grid_state.running_state(ctx, unit, self.state(), "2026-12-18T06:26:06Z")
        self.assertEqual((s.state, s.progress), ("running", 0.75))
        self.assertEqual(s.detail, "since 2026-12-18T06:26:06Z: step 6000 of 8000 (75%), "
                                   "no checkpoint yet")
        self.write_checkpoint(4000)
        self.assertIn("its checkpoint at step 4000",
                      grid_state.running_state(ctx, unit, self.state(), "t").detail)
        os.remove(self.work + ".log")
        s = grid_state.running_state(ctx, unit, self.state(), "t")
        self.assertEqual((s.progress, s.detail), (0.5, "since t: starting, its checkpoint at step 4000"))

    def test_the_lock_names_the_unit_its_run_is_running(self):
        work = self.tmp.name
        self.assertIsNone(run_lock.running(work))  # no lock file: no run
        fd = run_lock.take(work)
        self.assertEqual(run_lock.running(work), ("", ""))  # held, no unit started yet
        with self.assertRaisesRegex(machine.ReproError, "holds .*/lock"):
            run_lock.take(work)
        run_lock.mark(fd, "cheetah-vel/maml/seed2")
        run_lock.mark(fd, "a/b/c")  # the next unit replaces the last one whole
        unit, since = run_lock.running(work)
        self.assertEqual(unit, "a/b/c")
        self.assertRegex(since, r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$")
        os.close(fd)  # the run ended
        self.assertIsNone(run_lock.running(work))
        os.close(run_lock.take(work))  # and a new one may take it

    def test_interrupted_write_is_partial(self):
        os.makedirs(os.path.join(os.path.dirname(self.results), ".seed1.tmp-123"))
        self.assertIn("interrupted write", self.state().detail)

    def test_stale_when_the_check_objects(self):
        finished_unit(self.results, {"unit": "x", "backbone": {"sha256": "a"}})
        s = self.state(lambda record: "changed" if record["backbone"]["sha256"] != "b" else None)
        self.assertEqual((s.state, s.detail), ("stale", "changed"))


def by_id_of(units):
    return {u.id: u for u in units}


class GridTest(unittest.TestCase):
    def test_paper_grid_order_and_dependencies(self):
        experiments, settings, units = grid.build("paper")
        self.assertEqual([e.name for e in experiments], grid.PAPER)
        kinds = [u.kind for u in units]
        # 5 meta-trainings (cheetah-dir shares cheetah-vel's), 6 x 3 x 2 x 2 seed groups,
        # 6 x (expert, APB-BC, full), 6 x 5 baselines x 3 seeds; Meta-DT: one data unit per
        # training family (cheetah-dir's is cheetah-vel's) and 6 x 3 seeds; no slot left
        self.assertEqual((kinds.count("meta"), kinds.count("adapt"), kinds.count("expert"),
                          kinds.count("bc"), kinds.count("baseline"), kinds.count("meta-dt-data"),
                          kinds.count("meta-dt"), kinds.count("slot")),
                         (5, 72, 6, 12, 90, 5, 18, 0))
        ids = [u.id for u in units]
        self.assertEqual(ids[0], "meta-train/cheetah-vel")
        self.assertEqual(ids[1], "cheetah-vel/apb-param/seed1")
        self.assertLess(ids.index("cheetah-dir/scratch-action/seed2"),
                        ids.index("cheetah-vel/bc/expert"))
        self.assertLess(ids.index("cheetah-dir/bc/full"), ids.index("cheetah-vel/maml/seed1"))
        self.assertLess(ids.index("cheetah-dir/varibad/seed3"), ids.index("meta-train/ant-goal"))
        self.assertEqual(by_id_of(units)["ant-dir/varibad/seed1"].preset_file,
                         os.path.join(grid.ROOT, "data", "presets", "varibad", "ant-dir-ood.toml"))
        self.assertEqual(by_id_of(units)["ant-dir/meta-dt/seed1"].deps, ["meta-dt-data/ant-dir"])
        self.assertLess(ids.index("ant-dir/meta-dt/seed3"), ids.index("meta-train/hopper-rand-params"))
        self.assertEqual(by_id_of(units)["ant-dir/pearl/seed2"].preset_file,
                         os.path.join(grid.ROOT, "data", "presets", "pearl", "ant-dir-reduced.toml"))
        by_id = {u.id: u for u in units}
        self.assertEqual(by_id["cheetah-dir/apb-param/seed1"].deps, ["meta-train/cheetah-vel"])
        self.assertEqual(by_id["cheetah-dir/random-param/seed1"].deps, [])
        self.assertEqual(by_id["cheetah-vel/bc/apb"].deps,
                         ["cheetah-vel/bc/expert", "meta-train/cheetah-vel"])
        self.assertEqual(settings.seeds // settings.group_size, 2)
        # Meta-DT: after the cheetah pair's other baselines, cheetah-dir's on cheetah-vel's data
        self.assertLess(ids.index("cheetah-vel/varibad/seed3"),
                        ids.index("meta-dt-data/cheetah-vel"))
        self.assertLess(ids.index("meta-dt-data/cheetah-vel"),
                        ids.index("cheetah-vel/meta-dt/seed1"))
        self.assertLess(ids.index("cheetah-dir/meta-dt/seed3"), ids.index("meta-train/ant-goal"))
        for exp in ("cheetah-vel", "cheetah-dir"):
            u = by_id[f"{exp}/meta-dt/seed2"]
            self.assertEqual((u.deps, u.family, u.seed),
                             (["meta-dt-data/cheetah-vel"], "cheetah-vel", 2))
            self.assertEqual(u.preset_file, os.path.join(
                grid.ROOT, "data", "presets", "meta_dt", "cheetah-vel.toml"))
        self.assertFalse([i for i in ids if i.endswith("/baselines")])  # nothing left out
        self.assertEqual(by_id["walker-rand-params/meta-dt/seed3"].preset_file, os.path.join(
            grid.ROOT, "data", "presets", "meta_dt", "walker-rand-params.toml"))

    def test_meta_dt_commands_and_budget(self):
        _, settings, units = grid.build("paper")
        u = by_id_of(units)["cheetah-dir/meta-dt/seed3"]
        # 45 tasks x 100 episodes x 200 steps; the reduced budgets: 50 epochs of minibatches
        # of 128, 50 000 transformer updates
        self.assertEqual(commands.meta_dt_budget(u),
                         (100000, 45, 20000, -(-50 * 45 * 20000 // 128), 50000))
        test = commands.meta_dt_test(u, settings, "/w/wm.h5", "/w/policy.h5", "/w/t")
        self.assertEqual(test[test.index("--family") + 1:test.index("--family") + 4],
                         ["cheetah-dir", "--param", "-1.0"])
        self.assertEqual(test[test.index("--seed") + 1], "3")
        collect = commands.meta_dt_collect(by_id_of(units)["meta-dt-data/cheetah-vel"], settings,
                                           "/w")
        self.assertEqual(collect[:5], ["meta-dt", "collect", "--preset",
                                       "data/presets/meta_dt/cheetah-vel.toml", "--reduced"])
        for stage in ("world-model", "train"):  # at the preset's reduced budget too
            self.assertIn("--reduced", commands.meta_dt_stage(u, settings, stage, "/w/d",
                                                              "/w/wm.h5", "/w/s"))

    def test_meta_dt_minutes_less_its_done_stages(self):
        _, settings, units = grid.build("test")
        u = by_id_of(units)["test-cheetah-dir/meta-dt/seed1"]
        r = {"world-model": {"s_fixed": 6.0, "s_per_update": 0.2},
             "train": {"s_fixed": 30.0, "s_per_update": 0.03}, "test": {"s_per_episode": 4.0}}
        table = {"cheetah": {"meta_dt": {"test-cheetah-vel": r}}}
        # the test preset: 300 world-model updates, 1000 transformer updates, 3 test episodes
        whole = (6 + 300 * 0.2) + (30 + 1000 * 0.03) + 3 * 4
        self.assertEqual(rates.minutes(u, table, settings), math.ceil(whole / 6) / 10)
        left = (30 + 1000 * 0.03) / 2 + 3 * 4  # stage 1 done (shared), stage 2 half
        self.assertEqual(rates.minutes(u, table, settings, {"world-model": 1.0, "train": 0.5}),
                         math.ceil(left / 6) / 10)
        self.assertIsNone(rates.minutes(u, {"cheetah": {}}, settings))
        # the data unit: 2 SACs of 300 steps (200 updates, 4 evaluations of one episode), then
        # 2 datasets of 3 x 50 steps; with its SAC stage done (a kept medium.h5) the roll-out alone
        data = by_id_of(units)["meta-dt-data/test-cheetah-vel"]
        r["sac"] = {"updates_per_s": 100.0, "sim_steps_per_s": 600.0,
                    "eval_steps_per_s": 4 * 2 * rates.EPISODE_STEPS}
        r["data_transitions_per_s"] = 30.0
        self.assertEqual(rates.minutes(data, table, settings), math.ceil((4 + 1 + 1 + 10) / 6) / 10)
        self.assertEqual(rates.minutes(data, table, settings, {"sac": 1.0}), math.ceil(10 / 6) / 10)

    def test_nothing_left_out(self):
        experiments, _, _ = grid.build("test")
        self.assertEqual(grid.left_out(experiments, experiments[0]), "")
        self.assertEqual(report.not_in_grid(experiments[:1]),
                         "Every baseline is a unit of the grid on every experiment.")
        self.assertEqual("Not in the grid: VariBAD on `test-cheetah-dir` (no data/presets/"
                         "varibad/<experiment>-ood.toml).", report.not_in_grid(experiments))

    def test_a_shared_meta_training_is_tested_not_repeated(self):
        _, settings, units = grid.build("paper")
        by_id = by_id_of(units)
        for m in ("maml", "anil", "cavia", "pearl"):  # cheetah-dir: cheetah-vel's, seed by seed
            for seed in (1, 3):
                u, donor = by_id[f"cheetah-dir/{m}/seed{seed}"], f"cheetah-vel/{m}/seed{seed}"
                self.assertEqual((u.meta_trained_by, u.deps), (donor, [donor]))
            self.assertEqual(by_id[f"cheetah-vel/{m}/seed2"].meta_trained_by, "")
            self.assertEqual(by_id[f"ant-dir/{m}/seed1"].meta_trained_by, "")  # its own family
        self.assertEqual(by_id["cheetah-dir/varibad/seed1"].meta_trained_by, "")  # no --policy
        u = by_id["cheetah-dir/anil/seed2"]
        args = commands.baseline_test_only(u, "/tmp/w", "/tmp/r/cheetah-vel/anil/seed2/policy.h5")
        self.assertEqual(args, ["maml", "--variant", "anil", "--preset",
                                "data/presets/maml/cheetah-dir.toml", "--seed", "2", "--policy",
                                "/tmp/r/cheetah-vel/anil/seed2/policy.h5", "--out", "/tmp/w"])
        table = {"cheetah": {"baselines": {"anil": {"s_fixed": 60.0, "s_per_iteration": 30.0}}}}
        self.assertEqual(rates.minutes(u, table, settings), 1.0)  # the test alone
        self.assertEqual(rates.minutes(by_id["cheetah-vel/anil/seed2"], table, settings), 51.0)
        # a test alone does not cost what a whole run does (a unit that fell back to one)
        self.assertNotEqual(grid_state.cost_key(u),
                            grid_state.cost_key(by_id["cheetah-dir/anil/seed1"], False))

    def test_baseline_minutes_from_its_calibration(self):
        _, settings, units = grid.build("paper")
        pearl, maml = (by_id_of(units)[f"cheetah-vel/{m}/seed1"] for m in ("pearl", "maml"))
        table = {"cheetah": {"baselines": {"pearl": {"s_fixed": 60.0, "s_per_iteration": 30.0}}}}
        # the reduced PEARL preset runs 40 iterations
        self.assertEqual(rates.minutes(pearl, table, settings), (60 + 40 * 30) / 60)
        self.assertIsNone(rates.minutes(maml, table, settings))  # not calibrated

    def test_pearl_calibration_scales_its_updates(self):
        # walls made of 60 s fixed, 20 s of collection per iteration, 1 s per update
        w = lambda iterations, updates: 60 + iterations * (20 + updates)
        self.assertEqual(rates.pearl_rates(w(1, 20), w(1, 60), w(2, 20), (20, 60), 2000),
                         {"s_per_iteration": 2020.0, "s_fixed": 60.0})
        self.assertEqual(rates.iteration_rates(100.0, 140.0),
                         {"s_per_iteration": 40.0, "s_fixed": 60.0})
        self.assertAlmostEqual(rates.iteration_rates(100.0, 90.0)["s_fixed"], 100.0, places=4)  # noise

    def test_redo_forgets_the_named_kinds_only(self):
        _, _, units = grid.build("paper")
        cached = {"cheetah": {"meta": {"updates_per_s": 1.0},
                              "baselines": {"maml": {"s_per_iteration": 122.0}, "anil": {}},
                              "meta_dt": {"cheetah-vel": {}}}}
        rates.forget(cached, ["maml", "cheetah-vel"], units)
        self.assertEqual(cached, {"cheetah": {"meta": {"updates_per_s": 1.0},
                                              "baselines": {"anil": {}}, "meta_dt": {}}})
        with self.assertRaisesRegex(machine.ReproError, r"--redo mamll: not a calibrated kind.*maml"):
            rates.forget(cached, ["mamll"], units)

    def test_redo_measures_nothing_else(self):
        experiments, _, units = grid.build("paper")
        cached = {"cheetah": {"baselines": {"maml": {}, "anil": {}}}}  # the ant never measured
        robots, redo = rates.redo_only(cached, experiments, units, ["maml"])
        self.assertEqual({e.robot for e in robots}, {"cheetah"})
        self.assertEqual({(u.kind, u.method) for u in redo}, {("baseline", "maml")})
        self.assertEqual(cached, {"cheetah": {"baselines": {"anil": {}}}})
        # what calibrate then finds missing: MAML's units on the cheetah, not PEARL's or VariBAD's
        self.assertEqual({u.method for e in robots for u in rates.missing_baselines(cached, e, redo)},
                         {"maml"})

    def test_calibration_loads_are_each_measurements(self):
        robot = {"load_before": "0.5 1 1", "baselines_load_before": "1.5 1 1",
                 "baselines": {"maml": {}, "pearl": {"load_before": "3.25 2 2"}},
                 "meta_dt": {"cheetah-vel": {"load_before": "0.75 1 1"}}}
        self.assertEqual(rates.calibration_loads(robot), [0.5, 1.5, 3.25, 0.75])
        self.assertEqual(rates.calibration_loads({"load_before": "2 2 2"}), [2.0])

    def test_varibad_budget_counts_meta_episodes(self):
        _, settings, units = grid.build("paper")
        varibad = by_id_of(units)["cheetah-dir/varibad/seed2"]
        # 1 250 000 steps per task slot, one 400-step meta-episode per iteration
        self.assertEqual(commands.baseline_iterations(varibad), 3125)
        args = commands.baseline(varibad, settings, "/tmp/w", iterations=2)
        self.assertEqual(args[:3], ["varibad", "--preset", "data/presets/varibad/cheetah-dir-ood.toml"])
        self.assertEqual(args[args.index("--steps") + 1], "800")
        self.assertNotIn("--iterations", args)

    def test_blocked_until_its_meta_training_is_done(self):
        with tempfile.TemporaryDirectory() as tmp:
            experiments, settings, units = grid.build("test", os.path.join(tmp, "bb"))
            ctx = runner.Context(experiments, settings, os.path.join(tmp, "r"),
                                 os.path.join(tmp, "w"), os.path.join(tmp, "bb"))
            states = grid_state.unit_states(ctx, units)
            self.assertEqual(states["test-cheetah-dir/apb-param/seed1"].state, "blocked")
            self.assertEqual(states["test-cheetah-dir/random-param/seed1"].state, "missing")
            self.assertEqual(states["test-cheetah-dir/baselines"].state, "not implemented")
            self.assertEqual(states["meta-dt-data/test-cheetah-vel"].state, "missing")
            self.assertEqual(states["test-cheetah-vel/meta-dt/seed1"].detail,
                             "needs meta-dt-data/test-cheetah-vel (missing)")


class ResumeTest(unittest.TestCase):
    def test_same_run_reads_the_command_as_apb_records_it(self):
        with tempfile.TemporaryDirectory() as work:
            args = ["pearl", "--preset", "data/presets/pearl/cheetah-vel-reduced.toml", "--seed",
                    "1", "--param", "-2.0", "--out", work]
            preset = os.path.join(grid.ROOT, "data", "presets", "pearl", "cheetah-vel-reduced.toml")
            recorded = ["pearl", "--preset", preset, "--seed", "1", "--param", "-2.0"]
            with open(os.path.join(work, "binary.sha256"), "w") as f:
                f.write("b x\n")
            for lines, same in ((recorded + ["--out", work], True),  # apb's absolute paths
                                (recorded, True),  # after a resume: no --out
                                (recorded[:4] + ["2"] + recorded[5:], False)):
                with open(os.path.join(work, "command.txt"), "w") as f:
                    f.write("\n".join(lines) + "\n")
                self.assertEqual(runner.same_run(work, args, "b x"), same, lines)
            self.assertFalse(runner.same_run(work, args, "another binary"))


FAKE_APB = """#!/usr/bin/python3
import os, sys, time
group = "/proc/self/autogroup"
autogroup = open(group).read().split() if os.path.exists(group) else []
print(os.getpid(), os.getsid(0), os.nice(0), " ".join(autogroup), flush=True)
time.sleep(float(sys.argv[1]))
sys.exit(int(sys.argv[2]) if len(sys.argv) > 2 else 0)
"""


def alive(pid):
    """Whether `pid` runs (a zombie that no one has reaped yet counts as dead)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


class FakeApbCase(unittest.TestCase):
    """A fake apb that prints its pid, session, niceness and autogroup, sleeps ARGV[1] seconds
    and exits with ARGV[2]."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.fake = os.path.join(self.tmp.name, "apb")
        with open(self.fake, "w") as f:
            f.write(FAKE_APB)
        os.chmod(self.fake, 0o755)
        self.log = os.path.join(self.tmp.name, "log")

    def tearDown(self):
        self.tmp.cleanup()

    def assert_lowered(self, line, nice):
        """The fake's line says it ran as a session leader at `nice`, its autogroup too."""
        pid, sid, niceness, *autogroup = line.split()
        self.assertEqual(sid, pid)  # a session leader: an autogroup of its own
        self.assertNotEqual(sid, str(os.getsid(0)))
        self.assertEqual(int(niceness), min(os.nice(0) + nice, 19))  # 19: the kernel's most
        if autogroup and os.access("/proc/self/autogroup", os.W_OK):  # where the kernel has
            self.assertEqual(autogroup[1:], ["nice", str(nice)])  # them: "/autogroup-N nice K"

    def assert_ends(self, pid, message):
        """Fails (and kills `pid`) unless it ends within 5 s."""
        for _ in range(500):
            if not alive(pid):
                return
            time.sleep(0.01)
        os.kill(pid, signal.SIGKILL)
        self.fail(message)


class RunApbTest(FakeApbCase):
    """apb runs in a session of its own at the grid's niceness, and dies with its parent."""

    def test_own_session_and_niceness(self):
        ctx = types.SimpleNamespace(binary=types.SimpleNamespace(path=self.fake), nice=7,
                                    lock_fd=None)
        rc, _ = runner.run_apb(ctx, ["0"], self.log)
        self.assertEqual(rc, 0)
        with open(self.log) as f:
            self.assert_lowered(f.read().splitlines()[-1], 7)

    def log_lines(self):
        if not os.path.exists(self.log):
            return []
        with open(self.log) as f:
            return f.read().splitlines()

    def started_parent(self):
        """A process running a 60-s fake apb through run_apb, and the fake's pid."""
        parent = subprocess.Popen(
            [sys.executable, "-c",
             "import sys, types; sys.path.insert(0, sys.argv[1]); from repro import runner; "
             "ctx = types.SimpleNamespace(binary=types.SimpleNamespace(path=sys.argv[2]), "
             "nice=1, lock_fd=None)\n"
             "try: runner.run_apb(ctx, ['60'], sys.argv[3])\n"
             "except KeyboardInterrupt as e: print('interrupted:', e)",
             os.path.join(grid.ROOT, "scripts"), self.fake, self.log],
            stdout=subprocess.PIPE, text=True)
        for _ in range(1000):  # up to 10 s for the fake apb to report
            if len(self.log_lines()) == 2:
                break
            time.sleep(0.01)
        self.assertEqual(len(self.log_lines()), 2, "the fake apb did not start")
        return parent, int(self.log_lines()[1].split()[0])

    def test_dies_with_its_parent(self):
        parent, child = self.started_parent()
        parent.kill()
        parent.communicate()
        self.assert_ends(child, "apb outlived its killed parent")

    def test_term_stops_the_run_and_apb(self):
        parent, child = self.started_parent()
        parent.terminate()
        out, _ = parent.communicate(timeout=30)
        self.assertEqual(out, f"interrupted: signal {signal.SIGTERM}\n")
        self.assert_ends(child, "apb outlived the TERM sent to its run")


class LoweredCommandTest(FakeApbCase):
    """`python3 -m repro.lowered NICE CMD` (scripts/maml_in_distribution's apb): CMD in a
    session of its own at NICE, its exit status passed on, TERM forwarded to it."""

    def lowered(self, *args):
        env = dict(os.environ, PYTHONPATH=os.path.join(grid.ROOT, "scripts"))
        return subprocess.Popen([sys.executable, "-m", "repro.lowered", *args], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def test_session_niceness_and_status(self):
        p = self.lowered("4", self.fake, "0", "3")
        out, _ = p.communicate(timeout=30)
        self.assertEqual(p.returncode, 3)
        self.assert_lowered(out, 4)

    def test_term_reaches_the_command(self):
        p = self.lowered("0", self.fake, "60")
        child = int(p.stdout.readline().split()[0])
        p.terminate()
        p.communicate(timeout=30)
        self.assertEqual(p.returncode, 128 + signal.SIGTERM)
        self.assert_ends(child, "the command outlived the TERM sent to its launcher")

    def test_bad_arguments(self):
        for args in (("x", self.fake), ("3",), ("3", os.path.join(self.tmp.name, "none"))):
            p = self.lowered(*args)
            _, err = p.communicate(timeout=30)
            self.assertNotEqual(p.returncode, 0, args)
            self.assertTrue(err.strip(), args)


class MetaDtStateTest(unittest.TestCase):
    """The states of Meta-DT's units from fake files: a data unit whose datasets are gone, the
    units reading them blocked, a unit killed in stage 2 partial with its stages' progress."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        t = self.tmp.name
        experiments, settings, self.units = grid.build("test", os.path.join(t, "bb"))
        self.ctx = runner.Context(experiments, settings, os.path.join(t, "r"),
                                  os.path.join(t, "w"), os.path.join(t, "bb"))
        self.data = os.path.join(t, "w", "meta-dt-data", "test-cheetah-vel")
        os.makedirs(os.path.join(self.data, "data"))
        self.files = {}
        for k in range(2):
            path = os.path.join(self.data, "data", f"task-00{k}.h5")
            self.write_dataset(path, k)
            self.files[f"task-00{k}.h5"] = {"sha256": meta_dt.content_sha256(path, self.data),
                                           "bytes": os.path.getsize(path)}
        store.write_unit(os.path.join(t, "r", "meta-dt-data", "test-cheetah-vel"), {
            "medium.csv": "task\n", store.UNIT_JSON: json.dumps({
                "datasets": self.files, "datasets_sha256": meta_dt.datasets_digest(self.files),
                "preset_file": {"sha256": runner.sha256(
                    self.unit("meta-dt-data/test-cheetah-vel").preset_file)}})})

    def tearDown(self):
        self.tmp.cleanup()

    def write_dataset(self, path, value, source=None):
        with h5py.File(path, "w") as f:
            f["rewards"] = np.full(4, float(value), dtype=np.float32)
            f.attrs["policy_source"] = source or f"{self.data}/sac/policies/step-200.h5 (sac)"

    def unit(self, uid):
        return by_id_of(self.units)[uid]

    def states(self):
        return grid_state.unit_states(self.ctx, self.units)

    def test_content_sha256_ignores_when_and_where_it_was_made(self):
        a = os.path.join(self.tmp.name, "a.h5")
        self.write_dataset(a, 0, "/elsewhere/sac/policies/step-200.h5 (sac)")
        self.assertEqual(meta_dt.content_sha256(a, "/elsewhere"),
                         self.files["task-000.h5"]["sha256"])
        self.write_dataset(a, 2, "/elsewhere/sac/policies/step-200.h5 (sac)")
        self.assertNotEqual(meta_dt.content_sha256(a, "/elsewhere"),
                            self.files["task-000.h5"]["sha256"])

    def test_datasets_gone_blocks_its_units(self):
        self.assertEqual(self.states()["meta-dt-data/test-cheetah-vel"].state, "done")
        os.remove(os.path.join(self.data, "data", "task-001.h5"))
        s = self.states()
        self.assertEqual(s["meta-dt-data/test-cheetah-vel"].state, "datasets gone")
        self.assertIn("task-001.h5 is missing", s["meta-dt-data/test-cheetah-vel"].detail)
        self.assertEqual((s["test-cheetah-vel/meta-dt/seed1"].state,
                          s["test-cheetah-vel/meta-dt/seed1"].detail),
                         ("blocked", "needs meta-dt-data/test-cheetah-vel (datasets gone)"))

    def test_killed_in_stage_2_is_partial_with_its_stages(self):
        seed = os.path.join(self.data, "seed1")
        os.makedirs(os.path.join(seed, "world-model"))
        os.makedirs(os.path.join(seed, "train"))
        with open(os.path.join(seed, "world-model", runner.FINISHED), "w") as f:
            f.write("{}")
        with open(os.path.join(seed, "train", "curve.csv"), "w") as f:
            f.write("step,learner,loss\n100,0,1.0\n250,0,0.5\n")  # of the preset's 1000
        states = self.states()
        s = states["test-cheetah-vel/meta-dt/seed1"]
        self.assertEqual((s.state, s.stages), ("partial", {"world-model": 1.0, "train": 0.25}))
        self.assertIn("world-model 100%, train 25%", s.detail)
        # the family's second experiment: its estimate counts the test alone (the first trains)
        s = states["test-cheetah-dir/meta-dt/seed1"]
        self.assertEqual(s.stages, {"world-model": 1.0, "train": 1.0})
        self.assertIn("stages 1-2 come from test-cheetah-vel/meta-dt/seed1", s.detail)

    def test_stale_when_its_data_unit_made_other_datasets(self):
        uid = "test-cheetah-vel/meta-dt/seed1"
        record = {"datasets_sha256": "another", "preset_file": {"sha256": runner.sha256(
            self.unit(uid).preset_file)}}
        store.write_unit(os.path.join(self.ctx.results, uid),
                         {store.UNIT_JSON: json.dumps(record)})
        s = self.states()[uid]
        self.assertEqual(s.state, "stale")
        self.assertIn("other datasets than meta-dt-data/test-cheetah-vel's", s.detail)

    def test_figure5_reads_first_and_last_episode(self):
        folder = os.path.join(self.ctx.results, "test-cheetah-vel", "meta-dt", "seed1")
        curve = "episode,prompted,return\n0,0,-3\n1,1,-2\n2,1,-1.5\n"
        store.write_unit(folder, {"ood_curve.csv": curve,
                                  store.UNIT_JSON: json.dumps({"test": {"horizon": 200}})})
        b = results_io.baseline(self.ctx.results, "test-cheetah-vel", "meta-dt")
        self.assertEqual((list(b.before), list(b.after), b.ood_steps), ([-3.0], [-1.5], 600))
        self.assertEqual((list(b.steps), b.returns[:, 0].tolist()), ([0, 200, 400], [-3, -2, -1.5]))

    def test_a_test_only_unit_meta_trains_when_its_donor_kept_no_policy(self):
        donor, unit = "test-cheetah-vel/maml/seed1", "test-cheetah-dir/maml/seed1"
        self.assertEqual(self.states()[unit].detail, f"needs {donor} (missing)")
        record = json.dumps({"preset_file": {"sha256": runner.sha256(self.unit(donor).preset_file)}})
        store.write_unit(os.path.join(self.ctx.results, donor), {store.UNIT_JSON: record})
        s = self.states()[unit]
        self.assertEqual((s.state, s.full_run), ("missing", True))
        self.assertIn("meta-trains in full: test-cheetah-vel/maml/seed1 finished before", s.detail)
        table = {"cheetah": {"baselines": {"maml": {"s_fixed": 60.0, "s_per_iteration": 30.0}}}}
        u = {v.id: v for v in self.units}[unit]
        # the preset's 2 meta-iterations, not the test alone
        self.assertEqual(grid_state.remaining_minutes(u, s, table, self.ctx.settings), 2.0)
        store.write_unit(os.path.join(self.ctx.results, donor),
                         {store.UNIT_JSON: record, runner.KEPT_POLICY: b"h5"}, replace=True)
        s = self.states()[unit]
        self.assertFalse(s.full_run)
        self.assertEqual(grid_state.remaining_minutes(u, s, table, self.ctx.settings), 1.0)
        # done, then stale once the policy it tested is another
        policy = os.path.join(self.ctx.results, donor, runner.KEPT_POLICY)
        tested = {"preset_file": {"sha256": runner.sha256(u.preset_file)},
                  "meta_trained_by": donor, "policy": {"sha256": runner.sha256(policy)}}
        store.write_unit(os.path.join(self.ctx.results, unit), {store.UNIT_JSON: json.dumps(tested)})
        self.assertEqual(self.states()[unit].state, "done")
        store.write_unit(os.path.join(self.ctx.results, donor),
                         {store.UNIT_JSON: record, runner.KEPT_POLICY: b"other"}, replace=True)
        s = self.states()[unit]
        self.assertEqual(s.state, "stale")
        self.assertIn("made with another policy than the current", s.detail)

    def test_in_distribution_gain_by_hand(self):
        folder = os.path.join(self.ctx.results, "test-cheetah-vel", "maml")
        rows = "".join(f"{i + 1},{-10 - i},{-8 - 2 * i},0.01,1\n" for i in range(5))
        trained = {"meta_train.csv": "iteration,pre_return,post_return,kl,line_search_tries\n" +
                   rows, "config.toml": 'family = "cheetah-vel"\n', store.UNIT_JSON: "{}"}
        store.write_unit(os.path.join(folder, "seed1"), trained)
        store.write_unit(os.path.join(folder, "seed2"), {store.UNIT_JSON: "{}"})  # tested only
        # pre -10..-14, post -8, -10, ..., -16: first 2 iterations -10.5 -> -9, last 2 -13.5 -> -15
        gains = results_io.meta_train_gains(self.ctx.results, "test-cheetah-vel", "maml", 2)
        self.assertEqual(gains, [("cheetah-vel", 1, 2, (-10.5, -9.0), (-13.5, -15.0))])
        # a window past half the run: half of it (2 of 5)
        self.assertEqual(results_io.meta_train_gains(self.ctx.results, "test-cheetah-vel",
                                                     "maml", 3), gains)
        # a test unit of another experiment that meta-trained seed 1 again: counted once, under
        # the family it meta-trained on, not under its experiment
        again = os.path.join(self.ctx.results, "test-cheetah-dir", "maml", "seed1")
        store.write_unit(again, trained)
        datas = [report.ExperimentData(self.ctx.results, e) for e in self.ctx.experiments]
        table = [r for r in report.in_distribution_section(datas, self.ctx.results, 2)
                 if r.startswith("| `")]
        self.assertEqual(table, ["| `cheetah-vel` | MAML-TRPO | 1 | 2 | −10.5 → −9.0 (+1.5; "
                                 "seeds: +1.5) | −13.5 → −15.0 (−1.5; seeds: −1.5) |"])
        store.write_unit(again, {**trained, "config.toml": "steps = 5\n"}, replace=True)
        with self.assertRaisesRegex(ValueError, r"test-cheetah-dir/maml/seed1/config.toml: no "
                                    "meta-training family"):
            results_io.meta_train_gains(self.ctx.results, "test-cheetah-dir", "maml")
        store.write_unit(again, {**trained, "config.toml": "family = \n"}, replace=True)
        with self.assertRaisesRegex(machine.ReproError, r"unit config .*test-cheetah-dir/maml/seed1/"
                                    "config.toml"):
            results_io.meta_train_gains(self.ctx.results, "test-cheetah-dir", "maml")

    def test_figure5_curves_of_gradient_steps_and_of_episodes(self):
        # apb maml: two OOD tasks per gradient step, averaged; x = the batches spent before
        maml = os.path.join(self.ctx.results, "test-cheetah-vel", "maml", "seed1")
        store.write_unit(maml, {"ood_curve.csv": "param,gradient_steps,env_steps,mean_return\n"
                                "-2,0,0,-10\n-1,0,0,-20\n-2,1,4000,-4\n-1,1,4000,-6\n",
                                store.UNIT_JSON: "{}"})
        b = results_io.baseline(self.ctx.results, "test-cheetah-vel", "maml")
        self.assertEqual((list(b.steps), b.returns[:, 0].tolist(), b.ood_steps),
                         ([0, 4000], [-15, -5], 4000))
        # apb varibad / pearl: the last evaluation's episodes; x = the earlier episodes' steps
        varibad = os.path.join(self.ctx.results, "test-cheetah-vel", "varibad", "seed1")
        rows = "train_env_steps,test_param,episode,test_steps,return\n0,-2,1,200,-90\n" \
               "0,-2,2,400,-80\n800,-2,1,200,-9\n800,-2,2,400,-7\n"
        store.write_unit(varibad, {"adaptation.csv": rows, store.UNIT_JSON: "{}"})
        b = results_io.baseline(self.ctx.results, "test-cheetah-vel", "varibad")
        self.assertEqual((list(b.steps), b.returns[:, 0].tolist(), b.ood_steps),
                         ([0, 200], [-9, -7], 400))
        self.assertEqual((list(b.before), list(b.after)), ([-9.0], [-7.0]))


    def test_figure5_reads_each_baseline_at_apbs_budget(self):
        exp = next(e for e in self.ctx.experiments if e.name == "test-cheetah-vel")
        budget = int(exp.adapt["steps"])
        maml = os.path.join(self.ctx.results, "test-cheetah-vel", "maml", "seed1")
        rows = "param,gradient_steps,env_steps,mean_return\n" + "".join(
            f"-2,{k},{k * budget // 2},{-10 + k}\n" for k in range(5))  # 0, 1/2, 1, 3/2, 2 budgets
        store.write_unit(maml, {"ood_curve.csv": rows, store.UNIT_JSON: "{}"})
        figures = os.path.join(self.tmp.name, "figures")
        os.makedirs(figures)
        md = "\n".join(report.fig5_section([report.ExperimentData(self.ctx.results, exp)],
                                            self.ctx.results, figures))
        row = next(line for line in md.splitlines() if line.startswith("| MAML-TRPO |"))
        # the end: -6 after 2 budgets; at APB's budget: the point after 2 steps (-8, at budget);
        # one seed: no "± 0.0"
        self.assertIn(f"| −6.0 | −8.0 ({budget:,}) |", row)
        self.assertIn(f"at APB's {budget:,} OOD steps", md)


class MamlProtocolTest(unittest.TestCase):
    """The in-distribution checks filed by scripts/maml_in_distribution --keep, read back and
    tabled next to the original MAML's published means."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.results = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def check(self, family, variant, seed, curve, command):
        folder = os.path.join(self.results, "in-distribution", family, variant, f"seed{seed}")
        os.makedirs(folder)
        with open(os.path.join(folder, "ood_curve.csv"), "w") as f:
            f.write("param,gradient_steps,env_steps,mean_return\n" + curve)
        with open(os.path.join(folder, "command.txt"), "w") as f:
            f.write("\n".join(command) + "\n")
        return folder

    def test_tasks_by_step_and_the_iterations_behind_the_policy(self):
        # cheetah-dir: meta-trained by the check itself, its iterations on its command line
        self.check("cheetah-dir", "anil", 1, "-1,0,0,10\n-1,1,4000,30\n1,0,0,-20\n1,1,4000,0\n",
                   ["maml", "--variant", "anil", "--iterations", "50", "--out", "x"])
        # cheetah-vel: the grid unit's policy, its iterations in that unit's unit.json
        self.check("cheetah-vel", "cavia", 2, "0.5,0,0,-100\n0.5,1,4000,-90\n2.5,0,0,-300\n"
                   "2.5,1,4000,-250\n", ["maml", "--variant", "cavia", "--policy", "p.h5"])
        store.write_unit(os.path.join(self.results, "cheetah-vel", "cavia", "seed2"),
                         {store.UNIT_JSON: json.dumps({"iterations": 100})})
        os.makedirs(os.path.join(self.results, "in-distribution", "cheetah-vel", "cavia",
                                 "seed3.tmp"))  # being filed: not read
        a, b = results_io.in_distribution(self.results)
        self.assertEqual((a.family, a.variant, a.seed, a.iterations), ("cheetah-dir", "anil", 1, 50))
        self.assertEqual((a.params.tolist(), a.returns.tolist()), ([-1, 1], [[10, 30], [-20, 0]]))
        self.assertEqual((b.family, b.variant, b.seed, b.iterations), ("cheetah-vel", "cavia", 2, 100))
        md = "\n".join(report.maml_protocol_section(self.results))
        self.assertIn("| cheetah-dir, 40 random directions | original MAML (published) | −50.7 | "
                      "293.2 | 313.5 | 315.7 | +343.9 | +366.4 |", md)
        # means over the tasks: (10 - 20) / 2 = -5 -> (30 + 0) / 2 = 15; no third step
        self.assertIn("| cheetah-dir, all 2 tasks | ANIL seed 1 (50 meta-iterations) | −5.0 | 15.0 "
                      "| – | – | +20.0 | – |", md)
        self.assertIn("| cheetah-dir, its 1 tasks of direction −1 | ANIL seed 1 (50 "
                      "meta-iterations) | 10.0 | 30.0 | – | – | +20.0 | – |", md)
        self.assertIn("| cheetah-dir, its 1 tasks of direction +1 | ANIL seed 1 (50 "
                      "meta-iterations) | −20.0 | 0.0 | – | – | +20.0 | – |", md)
        self.assertIn("| cheetah-vel, its 1 goals below 2 | CAVIA seed 2 (100 meta-iterations) | "
                      "−100.0 | −90.0 | – | – | +10.0 | – |", md)
        self.assertLess(md.index("| cheetah-vel,"), md.index("| cheetah-dir,"))  # the grid's order

    def test_mean_over_seeds_and_a_curve_that_skips_a_step(self):
        for seed, r in ((1, (-10, -4)), (2, (-20, -8))):
            self.check("cheetah-vel", "maml", seed, f"1,0,0,{r[0]}\n1,1,4000,{r[1]}\n",
                       ["maml", "--policy", "p.h5"])
        md = "\n".join(report.maml_protocol_section(self.results))
        # per seed the gain +6 and +12: mean 9, std 3; levels -15 ± 5 and -6 ± 2
        self.assertIn("| cheetah-vel, all tasks | MAML-TRPO, 2 seeds (mean ± std) | −15.0 ± 5.0 | "
                      "−6.0 ± 2.0 | – | – | +9.0 ± 3.0 | – |", md)
        self.assertIn("meta-iterations ?", md)  # no grid unit behind the policy here
        self.check("cheetah-vel", "anil", 1, "1,0,0,-1\n1,2,8000,-2\n", ["maml"])
        with self.assertRaisesRegex(ValueError, "anil/seed1/ood_curve.csv: not the same tasks"):
            results_io.in_distribution(self.results)



class PearlInDistributionTest(unittest.TestCase):
    """The checks filed by scripts/pearl_in_distribution --keep, read back and tabled."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.seed1 = os.path.join(self.tmp.name, "in-distribution", "cheetah-vel", "pearl", "seed1")

    def tearDown(self):
        self.tmp.cleanup()

    def policy(self, steps, rows):
        folder = os.path.join(self.seed1, f"step{steps}")
        os.makedirs(folder)
        with open(os.path.join(folder, "adaptation.csv"), "w") as f:
            f.write("train_env_steps,test_param,episode,test_steps,return\n" + rows)

    def test_episode_means_by_policy_and_the_table(self):
        # two goals, three episodes; the later policy (more steps) filed first
        self.policy(4000, "0,0.5,1,200,-10\n0,0.5,2,400,-8\n0,0.5,3,600,-2\n"
                          "0,2.5,1,200,-30\n0,2.5,2,400,-28\n0,2.5,3,600,-6\n")
        self.policy(0, "0,0.5,1,200,-100\n0,0.5,2,400,-100\n0,0.5,3,600,-100\n"
                       "0,2.5,1,200,-300\n0,2.5,2,400,-300\n0,2.5,3,600,-301\n")
        os.makedirs(self.seed1.replace("seed1", "seed2.tmp"))  # being filed: not read
        (seed, steps, returns), = results_io.pearl_in_distribution(self.tmp.name)
        self.assertEqual((seed, steps.tolist()), (1, [0, 4000]))
        self.assertEqual(returns.tolist(), [[-200, -200, -200.5], [-20, -18, -4]])
        self.assertEqual(results_io.in_distribution(self.tmp.name), [])  # not a MAML check
        md = "\n".join(report.pearl_in_distribution_section(self.tmp.name))
        self.assertIn("| seed | meta-training env steps | episode 1 (prior z) | episode 2 (prior z) "
                      "| episode 3 (posterior) |", md)
        self.assertIn("| 1 | 0 | −200.0 | −200.0 | −200.5 |", md)
        self.assertIn("| 1 | 4,000 | −20.0 | −18.0 | −4.0 |", md)
        self.assertEqual(report.pearl_in_distribution_section(self.tmp.name + "/none"), [])

    def test_policies_that_met_other_tasks_are_refused(self):
        self.policy(0, "0,0.5,1,200,-1\n0,0.5,2,400,-1\n")
        self.policy(10, "0,1.5,1,200,-1\n0,1.5,2,400,-1\n")
        with self.assertRaisesRegex(ValueError, "adaptation.csv: not the same test tasks"):
            results_io.pearl_in_distribution(self.tmp.name)


class ProvenanceTest(unittest.TestCase):
    def test_check_names_the_differing_key(self):
        experiments, settings, _ = grid.build("test")
        exp = experiments[1]  # test-cheetah-dir: the same [meta_train] as test-cheetah-vel
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "b.h5")
            text = backbones.section_text(experiments[0].preset_path, "meta_train")
            with h5py.File(path, "w") as f:
                for k, v in {"meta_train": text, "steps": 400, "tasks": settings.meta_tasks,
                             "seed": settings.meta_seed, "preset": "test-cheetah-vel"}.items():
                    f.attrs["provenance_" + k] = v
            self.assertIsNone(backbones.check(path, exp, settings))
            with h5py.File(path, "r+") as f:
                f.attrs["provenance_meta_train"] = text.replace("eval_episodes = 1",
                                                                "eval_episodes = 2")
            reason = backbones.check(path, exp, settings)
            self.assertIn("eval_episodes = 2 in the backbone, 1 in the preset", reason)
            self.assertIn("b.h5", reason)
            with h5py.File(path, "w"):
                pass
            self.assertIn("has no provenance", backbones.check(path, exp, settings))


class CpuModelTest(unittest.TestCase):
    """The machine's name in records and calibration keys: /proc/cpuinfo's model name with the
    family and model, as src/common/cpu_info.h writes it."""

    def name(self, text):
        with tempfile.NamedTemporaryFile("w", suffix=".cpuinfo") as f:
            f.write(text)
            f.flush()
            return machine.cpu_model(f.name)

    def test_the_first_processor_with_family_and_model(self):
        two = ("processor\t: 0\ncpu family\t: 23\nmodel\t\t: 1\nmodel name\t: AMD EPYC\n\n"
               "processor\t: 1\ncpu family\t: 26\nmodel\t\t: 2\nmodel name\t: Other\n")
        self.assertEqual(self.name(two), "AMD EPYC (family 23, model 1)")

    def test_the_parts_that_are_there(self):
        self.assertEqual(self.name("model name\t: AMD EPYC\n"), "AMD EPYC")
        self.assertEqual(self.name("cpu family\t: 6\nmodel\t: 85\n"), "family 6, model 85")
        self.assertEqual(self.name("flags\t: fpu\n"), "unknown")
        self.assertEqual(self.name("model name\t:\nmodel\t: 7\n"), "model 7")


GIT_ENV = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@example.org",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@example.org"}


class CommitterTest(unittest.TestCase):
    """run --commit's git: the unit's paths alone, removals too, a held index waited for."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.repo = os.path.join(self.tmp.name, "repo")
        self.env = unittest.mock.patch.dict(os.environ, GIT_ENV)
        self.env.start()
        self.git("init", "-q", self.repo)
        self.write("results/a/curve.csv", "1\n")
        self.write("results/a/old.csv", "x\n")
        self.write("other.txt", "staged\n")
        self.git("-C", self.repo, "add", "results", "other.txt")
        self.git("-C", self.repo, "commit", "-q", "-m", "first", "--", "results")

    def tearDown(self):
        self.env.stop()
        self.tmp.cleanup()

    def git(self, *args):
        return subprocess.run(["git", *args], check=True, capture_output=True,
                              text=True).stdout

    def write(self, rel, text):
        path = os.path.join(self.repo, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)

    def test_the_paths_alone(self):
        self.write("results/a/curve.csv", "2\n")
        os.remove(os.path.join(self.repo, "results/a/old.csv"))
        self.write("results/b/curve.csv", "3\n")
        self.write("results/c/curve.csv", "4\n")  # another unit's: not committed
        paths = [os.path.join(self.repo, "results", u) for u in ("a", "b")]
        missing = os.path.join(self.repo, "results/calibration/none.json")  # none yet: skipped
        self.assertIsNone(committer.commit(self.repo, paths + [missing], "results: a"))
        head = self.git("-C", self.repo, "show", "--name-status", "--format=%s", "HEAD").split()
        self.assertEqual(head, ["results:", "a", "M", "results/a/curve.csv", "D",
                                "results/a/old.csv", "A", "results/b/curve.csv"])
        self.assertEqual(self.git("-C", self.repo, "diff", "--cached", "--name-only"),
                         "other.txt\n")  # what the user staged stays staged
        self.assertIsNone(committer.commit(self.repo, paths, "again"))  # nothing new
        self.assertEqual(self.git("-C", self.repo, "log", "-1", "--format=%s"), "results: a\n")

    def test_a_held_index(self):
        self.write("results/a/curve.csv", "2\n")
        lock = os.path.join(self.repo, ".git", committer.LOCKED)
        open(lock, "w").close()
        path = [os.path.join(self.repo, "results", "a")]
        why = committer.commit(self.repo, path, "m", tries=2, wait_s=0.01)
        self.assertIn(committer.LOCKED, why)
        os.remove(lock)
        self.assertIsNone(committer.commit(self.repo, path, "m", tries=2, wait_s=0.01))

    def test_refusals(self):
        outside = os.path.join(self.tmp.name, "plain")
        os.makedirs(outside)
        with self.assertRaisesRegex(machine.ReproError, f"{outside}.* not in a git work tree"):
            committer.repository([os.path.join(self.repo, "results"), outside])
        second = os.path.join(self.tmp.name, "second")
        self.git("init", "-q", second)
        with self.assertRaisesRegex(machine.ReproError, "different git work trees"):
            committer.repository([self.repo, second])
        later = os.path.join(self.repo, "not", "made", "yet")
        self.assertEqual(committer.repository([later]), os.path.realpath(self.repo))


class StatsTest(unittest.TestCase):
    def test_auc_by_hand(self):
        steps = [0, 1000, 3000]
        returns = np.array([[0.0, 1.0], [2.0, 1.0], [2.0, 4.0]])
        # seed 0: (0+2)/2*1000 + (2+2)/2*2000 = 5000 over 3000; seed 1: 1000 + 5000 = 6000
        np.testing.assert_allclose(stats.auc(steps, returns), [5000 / 3000, 6000 / 3000])

    def test_mean_ci95_by_hand(self):
        mean, half = stats.mean_ci95([1.0, 2.0, 3.0])
        self.assertAlmostEqual(mean, 2.0)
        self.assertAlmostEqual(half, 4.303 * 1.0 / np.sqrt(3))

    def test_bootstrap_is_deterministic_and_exact_without_spread(self):
        a, b = [3.0, 1.0, 2.0, 5.0], [0.0, 1.0, -1.0]
        self.assertEqual(stats.bootstrap_diff(a, b), stats.bootstrap_diff(a, b))
        d, lo, hi = stats.bootstrap_diff(a, b)
        self.assertAlmostEqual(d, 2.75)
        self.assertLess(lo, d)
        self.assertGreater(hi, d)
        self.assertEqual(stats.bootstrap_diff([2.0] * 5, [1.0] * 4), (1.0, 1.0, 1.0))

    def test_verdict_words(self):
        self.assertEqual(stats.verdict(0.5, 2.0), "resolved: APB ahead")
        self.assertEqual(stats.verdict(-3.0, -1.0), "resolved: TD3 ahead")
        self.assertIn("unresolved", stats.verdict(-1.0, 1.0))


if __name__ == "__main__":
    unittest.main()
