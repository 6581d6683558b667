"""The campaign: every (method, seed) run at once over one shared backend.

Each run of a campaign must hold exactly what running it alone gives; a campaign stopped at
any point and run again into the same directory resumes every run to that same end."""

from __future__ import annotations

import json
import random
import threading
import time

import pytest
from test_evolution_run import CFG, Stop, StopAtGeneration, individuals, quiet, run_once, trials

from tol_evolution.bag.reader import read_run
from tol_evolution.run.campaign import CAMPAIGN_FILE, Campaign, SharedBackend, run_name
from tol_evolution.run.config import load_config
from tol_evolution.run.evolution import RunError
from tol_evolution.run.scheduler import InProcessBackend
from tol_sim.trial import TrialRunner

pytestmark = pytest.mark.slow  # ./scripts/test fast leaves this file out

MODES = ["evolution_only", "evolution_learning"]


def campaign(out, backend=None, repetitions=2, modes=MODES, cfg=CFG, log=quiet) -> Campaign:
    return Campaign(cfg, modes, repetitions, out, backend or InProcessBackend(TrialRunner()),
                    log=log, progress_every=0.0)


@pytest.fixture(scope="module")
def alone(tmp_path_factory):
    """Each run of the campaign, run alone: {name: run dir}."""
    base = tmp_path_factory.mktemp("alone")
    out = {}
    for seed in (1, 2):
        for mode in MODES:
            out[run_name(mode, seed)] = base / run_name(mode, seed)
            run_once(out[run_name(mode, seed)], mode=mode, seed=seed)
    return out


def same_as_alone(out, alone) -> None:
    for name, ref in alone.items():
        got, want = read_run(out / name), read_run(ref)
        assert sorted(individuals(got)) == sorted(individuals(want)), name
        assert trials(got) == trials(want), name
        assert [(g.generation, tuple(g.population)) for g in got.generations] == \
            [(g.generation, tuple(g.population)) for g in want.generations], name


def test_every_run_of_a_campaign_holds_what_running_it_alone_gives(alone, tmp_path):
    lines: list[str] = []
    summary = campaign(tmp_path / "c", log=lines.append).run()
    assert [r["name"] for r in summary["runs"]] == [
        "evolution_only-seed1", "evolution_learning-seed1", "evolution_only-seed2",
        "evolution_learning-seed2"]
    same_as_alone(tmp_path / "c", alone)
    info = json.loads((tmp_path / "c" / CAMPAIGN_FILE).read_text())
    assert info["methods"] == MODES and info["repetitions"] == 2
    last = lines[-1]
    assert last.startswith("campaign: trials ") and "runs done 4/4" in last
    done, total = last.split("trials ")[1].split(" ")[0].split("/")
    assert int(done) == sum(r["trials"] for r in summary["runs"]) <= int(total)


def test_a_stopped_campaign_run_again_resumes_every_run_to_the_same_end(alone, tmp_path):
    out = tmp_path / "c"
    with pytest.raises(RunError) as err:
        campaign(out, StopAtGeneration(1)).run()
    assert all(name in str(err.value) for name in alone) and "Stop" in str(err.value)
    assert all(len(read_run(out / name).trials) > 0 for name in alone)
    summary = campaign(out).run()
    assert all(0 < r["trials_replayed"] < r["trials"] for r in summary["runs"])
    same_as_alone(out, alone)
    again = campaign(out).run()                       # finished: replays, runs nothing
    assert all(r["trials_replayed"] == r["trials"] for r in again["runs"])


def test_one_failing_run_does_not_stop_the_others(alone, tmp_path):
    class BreakSeed2(InProcessBackend):
        def submit(self, ticket, batch) -> None:
            if batch.robot_id >= 0 and threading.current_thread().name.endswith("seed2"):
                raise Stop
            super().submit(ticket, batch)

    out = tmp_path / "c"
    with pytest.raises(RunError) as err:
        campaign(out, BreakSeed2(TrialRunner())).run()
    assert "seed2" in str(err.value) and "seed1" not in str(err.value)
    same_as_alone(out, {k: v for k, v in alone.items() if k.endswith("seed1")})


def test_another_campaign_in_the_same_directory_is_refused(tmp_path):
    out = tmp_path / "c"
    campaign(out, repetitions=1, modes=["evolution_only"]).run()
    with pytest.raises(RunError, match="holds another campaign"):
        campaign(out, repetitions=2, modes=["evolution_only"]).run()
    other = load_config("quick", {"evolution": {"population": 4, "offspring": 2,
                                                "generations": 1},
                                  "trial": {"duration": 3.0}})
    with pytest.raises(RunError, match="holds another campaign"):
        campaign(out, repetitions=1, modes=["evolution_only"], cfg=other).run()
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "notes.txt").write_text("mine")
    with pytest.raises(RunError, match="holds other files"):
        campaign(tmp_path / "d").run()


@pytest.mark.parametrize("bad, message", [
    ({"modes": []}, "at least one method"),
    ({"modes": ["evolution_only", "evolution_only"]}, "listed twice"),
    ({"repetitions": 0}, "repetitions"),
    ({"modes": ["lamarck"]}, "unknown mode"),
])
def test_a_campaign_that_cannot_be_is_refused_naming_why(tmp_path, bad, message):
    args = {"modes": MODES, "repetitions": 1, **bad}
    with pytest.raises(Exception, match=message):
        Campaign(CFG, args["modes"], args["repetitions"], tmp_path, None)


class SlowWorkers:
    """A backend of ``n`` workers that answer after a random delay, from their own threads,
    with an empty outcome list per trial -- for the SharedBackend's bookkeeping only."""

    def __init__(self, n: int, seed: int = 0) -> None:
        self.n, self.rng = n, random.Random(seed)
        self.busy = 0
        self.max_busy = 0
        self.done: list = []
        self.lock = threading.Lock()

    def free(self) -> int:
        return self.n - self.busy

    def submit(self, ticket, batch) -> None:
        assert self.busy < self.n, "submitted with no free worker"
        self.busy += 1
        self.max_busy = max(self.max_busy, self.busy)
        delay = self.rng.uniform(0.0, 0.01)

        def answer() -> None:
            time.sleep(delay)
            with self.lock:
                self.done.append((ticket, [("outcome of", batch)], "w"))

        threading.Thread(target=answer, daemon=True).start()

    def poll(self, timeout: float):
        time.sleep(min(timeout, 0.001))
        with self.lock:
            done, self.done = self.done, []
        self.busy -= len(done)
        return done


def test_shared_backend_hands_each_answer_to_the_view_that_asked_and_fills_every_worker():
    backend = SlowWorkers(8)
    shared = SharedBackend(backend, poll_interval=0.001)
    got: dict[int, list] = {}

    def client(k: int) -> None:
        view = shared.view()
        sent, answers = 0, []
        while len(answers) < 50:
            while sent < 50 and view.free() > 0:
                view.submit(sent, (k, sent))
                sent += 1
            answers += view.poll(0.01)
        got[k] = answers

    threads = [threading.Thread(target=client, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
    shared.close()
    for k in range(6):
        assert sorted(t for t, _, _ in got[k]) == list(range(50))
        assert all(out == [("outcome of", (k, t))] for t, out, _ in got[k])
    assert backend.max_busy == 8
