"""Where a campaign's orchestrator CPU goes, for the scheduler benchmark: the campaign run with
every run thread and the SharedBackend's pump under cProfile (each thread's CPU clock), and a
report of it by component (COMPONENTS) and by function.
"""

from __future__ import annotations

import cProfile
import pstats
import time
from collections.abc import Callable
from pathlib import Path

from tol_evolution.run import campaign as campaign_mod

FAKE = "benchmarks/fake_workers.py"

# Where the orchestrator's CPU goes: cumulative time of these (file, function) entry points,
# which do not call one another; the rest is the Scheduler, the SharedBackend, the task
# generators (Brain objects) and threads.
COMPONENTS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("BagWriter.write (CDR encode, MCAP, zstd, flush)", (("bag/recorder.py", "write"),)),
    ("trial_record (TrialScore -> dict, path rows)", (("bag/records.py", "trial_record"),)),
    ("answers deserialised + outcomes_from (ROS)", ((FAKE, "_decode"),)),
    ("EA + genome decoding + NEAT", (("optim/ea.py", "ask"), ("optim/ea.py", "tell"),
                                     ("run/evolution.py", "_phenotype"))),
    ("RevDEknn ask/tell (kNN)", (("optim/revde.py", "ask"), ("optim/revde.py", "tell"))),
    ("individual records + descriptors", (("bag/records.py", "individual_record"),
                                          ("run/descriptors.py", "describe"))),
    ("score_batch (equation 8)", (("run/assessment.py", "score_batch"),)),
    ("fake backend (submit, due answers)", ((FAKE, "submit"), (FAKE, "_due"))),
)


def profile_report(stats: pstats.Stats, trials: int, top: int) -> list[str]:
    """The orchestrator's CPU by component (COMPONENTS), then the top functions by own time."""
    total = stats.total_tt
    cum: dict[str, float] = {}
    for (file, _, name), (_, _, _, ct, _) in stats.stats.items():
        for label, points in COMPONENTS:
            if any(file.endswith(f) and name == n for f, n in points):
                cum[label] = cum.get(label, 0.0) + ct
    lines = [f"  CPU under cProfile (thread CPU clocks, every thread): {total:.1f} s for "
             f"{trials} trials; by component:"]
    rest = total - sum(cum.values())
    for label, t in [*sorted(cum.items(), key=lambda kv: -kv[1]),
                     ("the rest: Scheduler, SharedBackend, tasks, threads", rest)]:
        lines.append(f"    {t / total:5.1%} {1e3 * t / trials:6.3f} ms/trial  {label}")
    lines.append(f"  top {top} functions by own CPU time:")
    rows = sorted(((tt, ct, calls, file, line, name) for (file, line, name),
                   (_, calls, tt, ct, _) in stats.stats.items()), reverse=True)
    for tt, ct, calls, file, line, name in rows[:top]:
        where = "/".join(Path(file).parts[-2:]) + f":{line}" if file != "~" else ""
        lines.append(f"    {tt / total:5.1%} own, {ct / total:5.1%} cum, {calls:8d} calls  "
                     f"{where}({name})")
    return lines


def profiled_campaign(run_campaign: Callable[[type], None]) -> pstats.Stats:
    """``run_campaign(campaign_class)`` with every run thread of the campaign and the
    SharedBackend's pump under cProfile, timed by each thread's CPU clock (waits and the GIL
    cost nothing)."""

    profiles: list[cProfile.Profile] = []

    def profiled(fn):
        def run(*a, **kw):
            p = cProfile.Profile(time.thread_time)
            profiles.append(p)
            p.enable()
            try:
                return fn(*a, **kw)
            finally:
                p.disable()
        return run

    class Shared(campaign_mod.SharedBackend):
        _run_pump = profiled(campaign_mod.SharedBackend._run_pump)

    class Profiled(campaign_mod.Campaign):
        _thread = profiled(campaign_mod.Campaign._thread)

    original = campaign_mod.SharedBackend
    campaign_mod.SharedBackend = Shared
    try:
        run_campaign(Profiled)
    finally:
        campaign_mod.SharedBackend = original
    stats = pstats.Stats(profiles[0])
    for p in profiles[1:]:
        stats.add(p)
    return stats
