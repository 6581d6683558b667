"""rates: does the gait survive a finer physics step? The same brains at several physics rates.

Per robot: ``--brains`` random brains (uniform in today's gait scale) plus the shipped brain,
50 s toward each of the paper's three targets, at each rate given. Printed per rate: the wall
time per trial, the median displacement and path length, the median over brains of the
absolute difference to the same brain at the highest rate, the rank correlation of the fitness
with the highest rate, and the shipped brain's fitness; per robot the brain-to-brain spread
(IQR) at the highest rate, for scale.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.stats import spearmanr

from benchmarks.common import (
    DEFAULT_SCALE,
    add_robots_option,
    assess,
    example_robot,
    option,
    random_brains,
)
from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_evolution.genome.decode import DEFAULT_GAIT_SCALE
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings

NAME = "rates"
DURATION = "~10 min"
MEASURES = ("physics-rate fidelity: the same brains' displacement, path length and fitness "
            "at several physics rates (default 120-960 Hz) against the highest")

FIGURES = ("disp", "length", "fitness")


def at_rate(body: Body, brains: list[Brain], rate: float) -> dict:
    """Every brain's assessment at one physics rate: arrays of FIGURES, and ``wall`` (s per
    trial)."""
    runner = TrialRunner(PhysicsSettings(physics_rate=rate))
    t0 = time.perf_counter()
    rows = [assess(runner, body, b) for b in brains]
    wall = (time.perf_counter() - t0) / (3 * len(brains))
    runner.close()
    table = {k: np.array([r[k] for r in rows]) for k in FIGURES}
    table["wall"] = wall
    return table


def rate_line(rate: float, t: dict, fine: dict, ref: float) -> str:
    """One rate's figures against the reference (highest) rate's."""
    rho = spearmanr(t["fitness"], fine["fitness"])[0] if rate != ref else 1.0
    d_disp = np.nanmedian(np.abs(t["disp"] - fine["disp"]))
    d_len = np.nanmedian(np.abs(t["length"] - fine["length"]))
    return (f"    {rate:5g} Hz: {t['wall']:6.3f} s/trial  disp {np.nanmedian(t['disp']):.3f}"
            f"  L {np.nanmedian(t['length']):.3f}  median |diff| vs {ref:g} Hz: disp "
            f"{d_disp:.3f}, L {d_len:.3f}  fitness rank corr. {rho:.2f}  shipped fitness "
            f"{t['fitness'][-1]:.4f}")


def robot_lines(name: str, rates: list[float], brains: int):
    body, shipped = example_robot(name)
    chosen = [*random_brains(body, DEFAULT_SCALE, brains), shipped]
    table = {rate: at_rate(body, chosen, rate) for rate in rates}
    ref = max(rates)
    fine = table[ref]
    iqr = {k: np.subtract(*np.nanpercentile(fine[k], [75, 25])) for k in ("disp", "length")}
    yield (f"  {name}: brain-to-brain IQR at {ref:g} Hz: disp {iqr['disp']:.3f} m, L "
           f"{iqr['length']:.3f} m")
    for rate in rates:
        yield rate_line(rate, table[rate], fine, ref)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rates", type=float, nargs="*", default=[120.0, 240.0, 480.0, 960.0],
                        metavar="HZ", help="physics rates to compare; the highest is the "
                                           "reference")
    add_robots_option(parser)
    option(parser, "--brains", 20, "random brains per robot (and the shipped one)")


def run(args: argparse.Namespace) -> None:
    ref = max(args.rates)
    print(f"physics-rate check: {args.brains} random brains (gait scale {DEFAULT_GAIT_SCALE}) + "
          f"the shipped brain per robot, 50 s toward each of the three targets; medians over "
          f"brains (IQR = brain-to-brain spread at {ref:g} Hz); rank correlation of the fitness "
          f"vs {ref:g} Hz")
    for name in args.robots:
        for line in robot_lines(name, args.rates, args.brains):
            print(line, flush=True)
