"""Run `experiment` or `campaign` so that it is killed (SIGKILL) right after recording N trials.

    python killed_after.py N experiment --preset tiny.yaml --mode ... --out DIR
    python killed_after.py N campaign --preset tiny.yaml ... --out DIR

The crash tests' kill point, the same in every test run: the command runs in this process as
its executable would (its ``main`` with the same arguments and environment), with each run's
bag writer replaced by KillingBagWriter, which counts the /trials records it writes and kills
the process after the N-th of one run -- with nothing flushed or closed, as kill -9 from
outside. The hook is the test's: the library has none.
"""

from __future__ import annotations

import os
import signal
import sys

from tol_evolution.bag.recorder import BagWriter
from tol_evolution.cli import campaign, experiment
from tol_evolution.run import evolution

COMMANDS = {"experiment": experiment.main, "campaign": campaign.main}


class KillingBagWriter(BagWriter):
    """A BagWriter that kills its process right after its ``kill_after``-th /trials record
    (one writer per run and session: N new trials of one run)."""

    kill_after = 0

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.trials_written = 0

    def write(self, topic, message, log_time_ns=None) -> None:
        super().write(topic, message, log_time_ns)
        if topic == "/trials":
            self.trials_written += 1
            if self.trials_written == self.kill_after:
                os.kill(os.getpid(), signal.SIGKILL)


def main(argv: list[str]) -> None:
    count, command, *args = argv
    KillingBagWriter.kill_after = int(count)
    evolution.BagWriter = KillingBagWriter      # what EvolutionRun opens its bag with
    COMMANDS[command](args)


if __name__ == "__main__":
    main(sys.argv[1:])
