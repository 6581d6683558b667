"""Unit tests for the CPG network (paper equations 1-3)."""

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from tol_controller.cpg import INITIAL_STATE, INTEGRATORS, CpgNetwork, system_matrix

DT = 0.125
DURATION = 50.0
STEPS = round(DURATION / DT)
CHAIN_PAIRS = [(0, 1), (1, 2), (2, 3), (0, 2)]


def random_network(seed: int) -> tuple[np.ndarray, list[tuple[int, int]], np.ndarray]:
    """A 4-joint network with weights uniform in [-1, 1] and neighbour coupling."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, 4), CHAIN_PAIRS, rng.uniform(-1, 1, len(CHAIN_PAIRS))


def run(net: CpgNetwork, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """States (steps x 2n) and outputs (steps x n) after each step."""
    states, outputs = [], []
    for _ in range(steps):
        outputs.append(net.step())
        states.append(net.state)
    return np.array(states), np.array(outputs)


def reference(internal, pairs, coupling, steps: int) -> np.ndarray:
    """Accurate solution of the ODE at t = dt, 2 dt, ... from scipy's DOP853."""
    m = system_matrix(internal, pairs, coupling)
    times = DT * np.arange(1, steps + 1)
    z0 = np.full(m.shape[0], INITIAL_STATE)
    sol = solve_ivp(
        lambda _t, z: m @ z,
        (0.0, times[-1]),
        z0,
        method="DOP853",
        t_eval=times,
        rtol=1e-12,
        atol=1e-12,
    )
    assert sol.success
    return sol.y.T


def test_rk4_tracks_accurate_ode_solution_over_50_s():
    internal, pairs, coupling = random_network(0)
    ref = reference(internal, pairs, coupling, STEPS)
    states, outputs = run(CpgNetwork(internal, pairs, coupling, DT, "rk4"), STEPS)
    # Measured 3.4e-4 for this network; up to 2.4e-3 over other random [-1, 1] networks.
    assert np.abs(states - ref).max() < 1e-3
    assert np.abs(outputs - np.tanh(ref[:, :4])).max() < 1e-3


@pytest.mark.parametrize("seed", range(10))
def test_rk4_error_within_phase_error_bound(seed):
    # M is normal (antisymmetric) and |R(ih lambda)| <= 1 for RK4 at these step sizes, so the
    # global error after N steps is at most N * max_k |R(ih lambda_k) - exp(ih lambda_k)| |z0|.
    internal, pairs, coupling = random_network(seed)
    eig = np.linalg.eigvals(system_matrix(internal, pairs, coupling)) * DT
    rk4_factor = 1 + eig + eig**2 / 2 + eig**3 / 6 + eig**4 / 24
    per_step = np.abs(rk4_factor - np.exp(eig)).max()
    z0_norm = math.sqrt(2 * len(internal)) * INITIAL_STATE
    ref = reference(internal, pairs, coupling, STEPS)
    states, _ = run(CpgNetwork(internal, pairs, coupling, DT, "rk4"), STEPS)
    error = np.linalg.norm(states - ref, axis=1).max()
    assert error <= 1.01 * STEPS * per_step * z0_norm + 1e-9


def test_euler_is_visibly_worse_than_rk4():
    internal, pairs, coupling = random_network(0)
    ref = reference(internal, pairs, coupling, STEPS)
    rk4, _ = run(CpgNetwork(internal, pairs, coupling, DT, "rk4"), STEPS)
    euler, _ = run(CpgNetwork(internal, pairs, coupling, DT, "euler"), STEPS)
    rk4_error = np.abs(rk4 - ref).max()
    euler_error = np.abs(euler - ref).max()
    assert euler_error > 0.1
    assert euler_error > 100 * rk4_error


def test_euler_grows_the_state_norm():
    internal, pairs, coupling = random_network(0)
    net = CpgNetwork(internal, pairs, coupling, DT, "euler")
    start = np.linalg.norm(net.state)
    run(net, STEPS)
    assert np.linalg.norm(net.state) > 1.1 * start


def test_exact_matches_solve_ivp():
    internal, pairs, coupling = random_network(1)
    ref = reference(internal, pairs, coupling, STEPS)
    states, _ = run(CpgNetwork(internal, pairs, coupling, DT, "exact"), STEPS)
    assert np.abs(states - ref).max() < 1e-8


def test_exact_matches_matrix_exponential_at_final_time():
    internal, pairs, coupling = random_network(2)
    m = system_matrix(internal, pairs, coupling)
    expected = scipy.linalg.expm(DURATION * m) @ np.full(8, INITIAL_STATE)
    net = CpgNetwork(internal, pairs, coupling, DT, "exact")
    run(net, STEPS)
    np.testing.assert_allclose(net.state, expected, atol=1e-10)


@pytest.mark.parametrize("w", [math.pi / 2, -math.pi / 2, 0.8])
def test_single_cpg_is_unit_amplitude_sine(w):
    net = CpgNetwork([w], [], [], DT, "exact")
    states, _ = run(net, STEPS)
    t = DT * np.arange(1, STEPS + 1)
    s = math.sqrt(2) / 2
    np.testing.assert_allclose(states[:, 0], s * (np.cos(w * t) + np.sin(w * t)), atol=1e-10)
    np.testing.assert_allclose(states[:, 1], s * (np.cos(w * t) - np.sin(w * t)), atol=1e-10)
    np.testing.assert_allclose(np.hypot(states[:, 0], states[:, 1]), 1.0, atol=1e-10)


def test_single_cpg_period_is_two_pi_over_w():
    w = -math.pi / 2  # period 4 s = 32 steps
    period_steps = round(2 * math.pi / abs(w) / DT)
    net = CpgNetwork([w], [], [], DT, "rk4")
    states, _ = run(net, 4 * period_steps)
    np.testing.assert_allclose(states[period_steps:], states[:-period_steps], atol=1e-4)
    assert states[:period_steps, 0].max() == pytest.approx(1.0, abs=1e-2)
    assert states[:period_steps, 0].min() == pytest.approx(-1.0, abs=1e-2)


def test_system_matrix_is_antisymmetric():
    internal, pairs, coupling = random_network(3)
    m = system_matrix(internal, pairs, coupling)
    assert m.shape == (8, 8)
    np.testing.assert_array_equal(m, -m.T)


def test_system_matrix_layout():
    m = system_matrix(np.array([0.3, -0.7]), [(0, 1)], np.array([0.5]))
    expected = np.array(
        [
            [0.0, -0.5, 0.3, 0.0],
            [0.5, 0.0, 0.0, -0.7],
            [-0.3, 0.0, 0.0, 0.0],
            [0.0, 0.7, 0.0, 0.0],
        ]
    )
    np.testing.assert_array_equal(m, expected)


def test_coupling_x_i_drives_x_j_positively_and_x_j_drives_x_i_negatively():
    m = system_matrix(np.zeros(3), [(0, 2)], np.array([0.4]))
    assert m[2, 0] == 0.4
    assert m[0, 2] == -0.4


def test_exact_conserves_state_norm():
    internal, pairs, coupling = random_network(4)
    net = CpgNetwork(internal, pairs, coupling, DT, "exact")
    start = np.linalg.norm(net.state)
    states, _ = run(net, STEPS)
    np.testing.assert_allclose(np.linalg.norm(states, axis=1), start, rtol=1e-12)


def test_initial_state_is_sqrt2_over_2():
    internal, pairs, coupling = random_network(5)
    net = CpgNetwork(internal, pairs, coupling, DT)
    assert INITIAL_STATE == pytest.approx(math.sqrt(2) / 2)
    np.testing.assert_array_equal(net.state, np.full(8, math.sqrt(2) / 2))
    np.testing.assert_allclose(net.output(), np.tanh(np.full(4, INITIAL_STATE)))


def test_reset_returns_to_initial_state():
    internal, pairs, coupling = random_network(5)
    net = CpgNetwork(internal, pairs, coupling, DT)
    first, _ = run(net, 10)
    net.reset()
    np.testing.assert_array_equal(net.state, np.full(8, INITIAL_STATE))
    again, _ = run(net, 10)
    np.testing.assert_array_equal(first, again)


def test_outputs_are_tanh_of_x_and_inside_unit_interval():
    rng = np.random.default_rng(6)
    internal, coupling = rng.uniform(-3, 3, 4), rng.uniform(-3, 3, len(CHAIN_PAIRS))
    net = CpgNetwork(internal, CHAIN_PAIRS, coupling, DT, "exact")
    for _ in range(STEPS):
        out = net.step()
        assert out.shape == (4,)
        assert np.all(np.abs(out) < 1)
        np.testing.assert_allclose(out, np.tanh(net.state[:4]))
        np.testing.assert_allclose(out, 2 / (1 + np.exp(-2 * net.state[:4])) - 1, atol=1e-12)
        np.testing.assert_array_equal(net.output(), out)


def test_step_output_and_state_are_independent_copies():
    internal, pairs, coupling = random_network(7)
    net = CpgNetwork(internal, pairs, coupling, DT)
    out = net.step()
    state = net.state
    out[:] = 99.0
    state[:] = 99.0
    assert np.all(net.state != 99.0)
    assert np.all(net.output() != 99.0)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_no_joints_gives_empty_arrays(integrator):
    net = CpgNetwork(np.array([]), [], np.array([]), DT, integrator)
    assert net.n == 0
    assert net.state.shape == (0,)
    assert net.step().shape == (0,)
    assert net.output().shape == (0,)
    net.reset()
    assert system_matrix(np.array([]), [], np.array([])).shape == (0, 0)


def test_properties_report_construction_values():
    internal, pairs, coupling = random_network(8)
    net = CpgNetwork(internal, pairs, coupling, 0.05, "euler")
    assert net.n == 4
    assert net.dt == 0.05
    assert net.integrator == "euler"


@pytest.mark.parametrize(
    ("internal", "pairs", "coupling", "dt", "integrator", "message"),
    [
        ([0.1, 0.2], [(0, 2)], [0.5], DT, "rk4", "out of range"),
        ([0.1, 0.2], [(-1, 1)], [0.5], DT, "rk4", "out of range"),
        ([0.1, 0.2], [(1, 0)], [0.5], DT, "rk4", "i < j"),
        ([0.1, 0.2], [(1, 1)], [0.5], DT, "rk4", "i < j"),
        ([0.1, 0.2, 0.3], [(0, 1), (0, 1)], [0.5, 0.5], DT, "rk4", "duplicate pair"),
        ([0.1, 0.2], [(0, 1)], [0.5, 0.6], DT, "rk4", "coupling length"),
        ([0.1, 0.2], [(0, 1)], [], DT, "rk4", "coupling length"),
        ([0.1, math.nan], [(0, 1)], [0.5], DT, "rk4", "internal\\[1\\]: must be finite, got nan"),
        ([0.1, 0.2], [(0, 1)], [math.inf], DT, "rk4", "coupling\\[0\\]: must be finite, got inf"),
        ([[0.1, 0.2]], [], [], DT, "rk4", "internal: must be a 1-D vector"),
        ([0.1, 0.2], [(0.0, 1.0)], [0.5], DT, "rk4", "integers"),
        ([0.1, 0.2], [(0, 1)], [0.5], 0.0, "rk4", "dt: must be a finite number > 0"),
        ([0.1, 0.2], [(0, 1)], [0.5], -0.1, "rk4", "dt: must be a finite number > 0"),
        ([0.1, 0.2], [(0, 1)], [0.5], math.nan, "rk4", "dt: must be a finite number > 0"),
        ([0.1, 0.2], [(0, 1)], [0.5], DT, "rk45",
         "integrator: must be one of rk4, euler, exact, got 'rk45'"),
    ],
)
def test_invalid_arguments_raise_value_error_naming_problem(
    internal, pairs, coupling, dt, integrator, message
):
    with pytest.raises(ValueError, match=message):
        CpgNetwork(internal, pairs, coupling, dt, integrator)
