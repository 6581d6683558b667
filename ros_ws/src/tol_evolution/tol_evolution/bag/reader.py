"""Read a run back from its bag: config, trials, individuals, generations, events.

    from tol_evolution.bag.reader import read_run
    run = read_run("runs/2026-12-13/evolution_learning-seed1")   # a run dir or its bag dir
    run.individuals[0].learned_fitness, len(run.trials), run.config["evolution"]

Decoding uses mcap_ros2's decoder from the schema text stored in the bag, so it needs neither
rclpy nor the tol_msgs package: a bag copied to a laptop reads anywhere. Messages come back
as objects with the fields of their .msg definitions. A file cut short (a run killed before it
closed its bag) is read up to the cut, and ``partial`` says so.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tol_evolution.bag.recorder import BagError, bag_files, is_complete, read_records
from tol_evolution.bag.records import trial_key_of
from tol_evolution.run.assessment import TrialKey


@dataclass
class RunRecords:
    path: Path
    config: dict[str, Any] = field(default_factory=dict)
    trials: list[Any] = field(default_factory=list)
    individuals: list[Any] = field(default_factory=list)
    generations: list[Any] = field(default_factory=list)
    events: list[Any] = field(default_factory=list)
    partial: bool = False

    @staticmethod
    def trial_key(t: Any) -> TrialKey:
        """The key of one of ``trials`` (robot, phase, iteration, candidate, target)."""
        return trial_key_of(t)


def bag_dir_of(path: str | Path) -> Path:
    p = Path(path)
    if (p / "bag").is_dir():
        p = p / "bag"
    if not bag_files(p):
        raise BagError(f"no run bag in {path} (expected bag/bag_0.mcap or bag_0.mcap)")
    return p


def _messages(path: Path):
    """(topic, decoded message) of every message in a file, also one cut short."""
    factory = DecoderFactory()
    if is_complete(path):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[factory])
            for _, channel, _, decoded in reader.iter_decoded_messages(log_time_order=False):
                yield channel.topic, decoded
        return
    schemas, channels, messages = read_records(path)
    decoders: dict[int, Any] = {}
    for m in messages:
        channel = channels.get(m.channel_id)
        if channel is None or channel.schema_id not in schemas:
            continue
        dec = decoders.get(m.channel_id)
        if dec is None:
            dec = decoders[m.channel_id] = factory.decoder_for("cdr", schemas[channel.schema_id])
        yield channel.topic, dec(m.data)


def read_run(path: str | Path) -> RunRecords:
    """All records of a run, in the order they were written (file by file)."""
    bag = bag_dir_of(path)
    run = RunRecords(bag)
    for f in bag_files(bag):
        if not is_complete(f):
            run.partial = True
        for topic, msg in _messages(f):
            if topic == "/config":
                run.config = json.loads(msg.data)
            elif topic == "/trials":
                run.trials.append(msg)
            elif topic == "/individuals":
                run.individuals.append(msg)
            elif topic == "/generations":
                run.generations.append(msg)
            elif topic == "/events":
                run.events.append(msg)
    return run
