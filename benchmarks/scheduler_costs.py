"""Parts of the orchestrator's cost per trial measured alone, for the scheduler benchmark: the
bag writer's and reader's throughput on /trials records (with the scoring and record building
of the same trials apart), and the ROS conversion RosWorkers adds in the orchestrator's
process. Each returns its printed lines and the seconds per trial of its parts, so the
benchmark can say how much of a campaign's CPU per trial they explain.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.fake_workers import FakeWorkers, example_batch, ros_answer
from tol_evolution.bag.reader import read_run
from tol_evolution.bag.recorder import BagWriter, encode_with_path
from tol_evolution.bag.records import trial_record
from tol_evolution.run.assessment import score_batch
from tol_evolution.run.fitness import FitnessParams


def recorder_costs(records: int, duration: float) -> tuple[list[str], dict[str, float]]:
    """The bag writer's and reader's raw throughput on /trials records with full paths; the
    scoring and record building of the same trials apart. (Lines, s per trial of each.)"""
    batch = example_batch(duration, brains=1)
    fake = FakeWorkers(1, 0.0)
    fitness = FitnessParams()
    answers = [fake.outcomes(batch, np.zeros(batch.size), "/fake_0")
               for _ in range(-(-records // batch.size))]
    records = len(answers) * batch.size
    t0 = time.perf_counter()
    scores = [s for outs in answers for s in score_batch(batch, outs, fitness)]
    t_score = time.perf_counter() - t0
    t0 = time.perf_counter()
    dicts = [trial_record(s) for s in scores]
    t_dict = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        writer = BagWriter(bag)
        writer.write("/trials", dicts[0])      # schema, channel and encoder built once
        cdr = len(encode_with_path(writer._topic("/trials").encode, dicts[0]))
        t0 = time.perf_counter()
        for d in dicts[1:]:
            writer.write("/trials", d)
        writer.close()
        t_write = time.perf_counter() - t0
        size = (bag / "bag_0.mcap").stat().st_size
        t0 = time.perf_counter()
        run = read_run(bag)
        t_read = time.perf_counter() - t0
        if len(run.trials) != records:
            raise RuntimeError(f"{len(run.trials)} records read back of {records}")
    n = records
    parts = {"BagWriter.write": t_write / (n - 1), "trial_record": t_dict / n,
             "score_batch": t_score / n}
    return [
        f"recorder: {n} /trials records, {len(answers[0][0].path)}-sample paths "
        f"({cdr / 1000:.1f} KB CDR each, {size / n / 1000:.2f} KB in the bag with zstd chunks)",
        f"  score_batch  {1e3 * t_score / n:6.3f} ms/trial",
        f"  trial_record {1e3 * t_dict / n:6.3f} ms/trial (TrialScore -> dict)",
        f"  BagWriter    {1e3 * t_write / (n - 1):6.3f} ms/record: {(n - 1) / t_write:5.0f} "
        f"records/s, {size / t_write / 1e6:5.2f} MB/s to disk, "
        f"{cdr * (n - 1) / t_write / 1e6:5.2f} MB/s of CDR (encode, zstd, flush)",
        f"  read_run     {1e3 * t_read / n:6.3f} ms/record: {n / t_read:5.0f} records/s "
        f"(every CRC checked, decoded)"], parts


def ros_conversion(duration: float, reps: int = 200) -> tuple[str, float]:
    """What RosWorkers adds per trial in the orchestrator's process and the fake does not: the
    request built and serialised, the answer deserialised and turned into outcomes. (The
    line, s per trial of both.)"""
    from rclpy.serialization import deserialize_message, serialize_message
    from tol_msgs.srv import RunTrials

    from tol_evolution.ros.workers import batch_request, outcomes_from

    batch = example_batch(duration)
    fake = FakeWorkers(1, 0.0)
    data = ros_answer(fake.outcomes(batch, np.zeros(batch.size), "/fake_0"))
    t0 = time.perf_counter()
    for _ in range(reps):
        serialize_message(batch_request(batch))
    t_req = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(reps):
        outcomes_from(batch, deserialize_message(data, RunTrials.Response))
    t_resp = time.perf_counter() - t0
    n = reps * batch.size
    return (f"ROS conversion in the orchestrator (RosWorkers): request built + serialised "
            f"{1e3 * t_req / n:.3f} ms/trial; answer ({len(data) / 1000:.1f} KB for "
            f"{batch.size} trials) deserialised + outcomes_from {1e3 * t_resp / n:.3f} "
            f"ms/trial"), (t_req + t_resp) / n
