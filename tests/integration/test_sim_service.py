"""The sim node's run_trials service, called from another process (this test)."""

from __future__ import annotations

import numpy as np
import pytest
from rosproc import client, nodes, trials_request
from tol_msgs.msg import Module, TrialResult
from tol_msgs.srv import RunTrials

from tol_controller.body import load_body, resolve_robot_file
from tol_sim.trial import TrialRunner

pytestmark = pytest.mark.ros


request = trials_request


def test_service_runs_a_batch_like_the_in_process_trial_and_survives_bad_requests(ros_domain):
    from support import random_brain

    body = load_body(resolve_robot_file("spider"))
    brains = [random_brain(body, seed) for seed in (1, 2)]
    targets = [(10.0, 0.0), (-5.0, 8.66)]
    with nodes(ros_domain, ("tol_sim", "sim_node", "--ros-args", "-r", "__ns:=/worker7",
                            "-p", "live:=false")) as (sim,), client(ros_domain) as c:
        cli = c.node.create_client(RunTrials, "/worker7/run_trials")
        first = resp = c.call(cli, request(body, brains, targets))
        assert resp.ok, resp.error
        assert len(resp.results) == 4
        runner = TrialRunner()
        for k, r in enumerate(resp.results):
            brain_index, target = divmod(k, len(targets))
            assert r.brain_index == brain_index
            assert (r.target.x, r.target.y) == targets[target]
            assert r.status == TrialResult.STATUS_OK
            assert r.worker == "/worker7/sim_node"
            assert r.sample_period == pytest.approx(0.2)
            path = np.array([(s.t, s.x, s.y, s.heading) for s in r.path])
            assert path.shape == (11, 4) and path[0, 0] == 0.0
            local = runner.run(body, brains[brain_index], targets[target], 2.0)
            assert np.array_equal(path, local.path), "service and in-process trials differ"
            assert r.path_length == pytest.approx(local.path_length)
        runner.close()

        # Malformed requests are refused with a reason; the node keeps serving.
        bad_type = request(body, brains[:1], targets[:1])
        bad_type.request.body.modules[1].type = "wheel"
        bad_parent = request(body, brains[:1], targets[:1])
        bad_parent.request.body.modules[2].parent = 7
        no_core = request(body, brains[:1], targets[:1])
        no_core.request.body.modules = [Module(parent=-1, type="brick")]
        wrong_brain = request(body, brains[:1], targets[:1])
        wrong_brain.request.brains[0].joints = ["joint_front", "joint_back"]
        nan_brain = request(body, brains[:1], targets[:1])
        nan_brain.request.brains[0].internal[0] = float("nan")
        no_targets = request(body, brains[:1], [])
        bad_duration = request(body, brains[:1], targets[:1], duration=-1.0)
        nan_target = request(body, brains[:1], [(float("nan"), 0.0)])
        # Requests that used to kill the worker or hold it for days (issue: hardening).
        overflow = request(body, brains[:1], targets[:1], duration=7.5e305)
        days = request(body, brains[:1], targets[:1], duration=1e9)
        too_much = request(body, brains * 50, targets, duration=3000.0)   # 600,000 s
        many_brains = request(body, brains * 501, targets[:1])
        many_hinges = request(body, brains[:1], targets[:1])
        many_hinges.request.body.modules = [Module(parent=-1, type="core")] + [
            Module(parent=k, face="front", type="hinge") for k in range(128)]
        deep = request(body, brains[:1], targets[:1])
        deep.request.body.modules = [Module(parent=-1, type="core")] + [
            Module(parent=k, face="front", type="brick") for k in range(600)]
        for req, words in [(bad_type, "wheel"), (bad_parent, "modules[2].parent"),
                           (no_core, "core"), (wrong_brain, "brains[0]"),
                           (nan_brain, "finite"), (no_targets, "no targets"),
                           (bad_duration, "duration: must be a finite number > 0"),
                           (nan_target, "targets[0]: must be finite"),
                           (overflow, "more than max_duration (3600 s)"),
                           (days, "more than max_duration (3600 s)"),
                           (too_much, "more than max_request_seconds (36000)"),
                           (many_brains, "1002 brains: more than max_brains (1000)"),
                           (many_hinges, "more than 127 hinges"),
                           (deep, "more than 200 modules")]:
            resp = c.call(cli, req)
            assert not resp.ok and words in resp.error, (words, resp.error)
            assert list(resp.results) == []
            assert sim.alive(), sim.output()

        # ... and it still answers the first good request bit for bit.
        again = c.call(cli, request(body, brains, targets))
        assert again.ok and [list(r.path) for r in again.results] == [
            list(r.path) for r in first.results]
        assert sim.alive(), sim.output()


def test_two_workers_in_namespaces_serve_side_by_side(ros_domain):
    from support import random_brain

    body = load_body(resolve_robot_file("gecko"))
    brain = random_brain(body, 3)
    with nodes(ros_domain,
               *[("tol_sim", "sim_node", "--ros-args", "-r", f"__ns:=/w{k}", "-p", "live:=false")
                 for k in (1, 2)]) as workers, client(ros_domain) as c:
        clients = [c.node.create_client(RunTrials, f"/w{k}/run_trials") for k in (1, 2)]
        for cli in clients:
            c.wait_for_service(cli)
        # Both requests in flight at once, one per worker.
        futures = [cli.call_async(request(body, [brain], [(0.0, 10.0)], rid=f"r{k}"))
                   for k, cli in enumerate(clients)]
        c.spin_until(lambda: all(f.done() for f in futures), 60.0, "both workers")
        results = [f.result() for f in futures]
        assert all(r.ok for r in results)
        assert [r.results[0].worker for r in results] == ["/w1/sim_node", "/w2/sim_node"]
        paths = [[(s.x, s.y) for s in r.results[0].path] for r in results]
        assert paths[0] == paths[1], "two workers disagree on the same trial"
        assert all(w.alive() for w in workers)
