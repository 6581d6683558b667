"""Unit tests for tol_evolution.run.fitness: equation 8 on hand-computed paths."""

import math

import numpy as np
import pytest

from tol_evolution.run.fitness import (
    TARGET_DIRECTIONS_DEG,
    TARGET_DIRECTIONS_RAD,
    TARGET_DISTANCE,
    FitnessParams,
    TargetScore,
    deviation_angle,
    displacement_velocity,
    mean_fitness,
    path_length,
    score_path,
    target_point,
    xy_from_samples,
)


def straight(direction_deg: float, distance: float, start=(0.0, 0.0), steps: int = 10):
    """A straight walk of ``distance`` metres in ``direction_deg``, ``steps`` + 1 samples."""
    angle = math.radians(direction_deg)
    s = np.linspace(0.0, distance, steps + 1)
    return np.column_stack([start[0] + s * math.cos(angle), start[1] + s * math.sin(angle)])


def test_defaults_match_the_paper():
    params = FitnessParams()
    assert params.omega == 0.01
    assert params.epsilon == 1e-10
    assert params.min_progress == 0.10
    assert TARGET_DIRECTIONS_DEG == (0.0, 120.0, 240.0)
    assert TARGET_DIRECTIONS_RAD == pytest.approx((0.0, 2 * math.pi / 3, 4 * math.pi / 3))
    assert TARGET_DISTANCE == 10.0


def test_target_points_lie_10_m_away_in_each_direction():
    # 120 deg: (10 cos 120, 10 sin 120) = (-5, 8.660...); 240 deg: (-5, -8.660...).
    half_sqrt3 = math.sqrt(3) / 2
    assert target_point(0.0) == pytest.approx((10.0, 0.0))
    assert target_point(math.radians(120)) == pytest.approx((-5.0, 10 * half_sqrt3))
    assert target_point(math.radians(240)) == pytest.approx((-5.0, -10 * half_sqrt3))
    assert target_point(math.pi / 2, distance=2.0) == pytest.approx((0.0, 2.0), abs=1e-12)


def test_straight_walk_along_target_scores_beta():
    # 2 m along TD = 0: gamma = 2, theta = 0, alpha = 0, beta = 2, L = 2,
    # F = 2 / (2 + eps) * (2 / 1 - 0) = 2 (the paper's "zero deviation: F = beta").
    score = score_path(straight(0.0, 2.0), 0.0)
    assert score.gamma == pytest.approx(2.0)
    assert score.theta == pytest.approx(0.0, abs=1e-12)
    assert score.alpha == pytest.approx(0.0, abs=1e-12)
    assert score.beta == pytest.approx(2.0)
    assert score.path_length == pytest.approx(2.0)
    assert score.fitness == pytest.approx(2.0)
    assert score.fitness == pytest.approx(score.beta)


@pytest.mark.parametrize("direction_deg", TARGET_DIRECTIONS_DEG)
def test_straight_walk_scores_beta_for_every_target(direction_deg):
    score = score_path(straight(direction_deg, 2.0), math.radians(direction_deg))
    assert score.theta == pytest.approx(0.0, abs=1e-12)
    assert score.fitness == pytest.approx(2.0)


def test_straight_walk_30_degrees_off_target():
    # 2 m toward 30 deg, TD = 0: gamma = 2, theta = pi/6 = 0.5235988,
    # beta = 2 cos 30 = sqrt(3) = 1.7320508, alpha = 2 sin 30 = 1, L = 2.
    # F = sqrt(3)/2 * (sqrt(3) / (1 + pi/6) - 0.01 * 1)
    #   = 0.8660254 * (1.1368156 - 0.01) = 0.8660254 * 1.1268156 = 0.9758509.
    score = score_path(straight(30.0, 2.0), 0.0)
    assert score.theta == pytest.approx(math.pi / 6)
    assert score.beta == pytest.approx(math.sqrt(3))
    assert score.alpha == pytest.approx(1.0)
    assert score.path_length == pytest.approx(2.0)
    expected = math.sqrt(3) / 2 * (math.sqrt(3) / (1 + math.pi / 6) - 0.01)
    assert score.fitness == pytest.approx(expected)
    assert score.fitness == pytest.approx(0.9758509073, abs=1e-9)


def test_deviation_to_either_side_scores_the_same():
    left = score_path(straight(30.0, 2.0), 0.0)
    right = score_path(straight(-30.0, 2.0), 0.0)
    assert right.as_dict() == pytest.approx(left.as_dict())


def test_zigzag_path_lowers_fitness_by_gamma_over_length():
    # (0,0) -> (1,1) -> (2,0), TD = 0: gamma = 2, theta = 0, beta = 2, alpha = 0,
    # L = 2 sqrt(2) = 2.828427; F = 2 / 2.828427 * 2 = sqrt(2) = beta * gamma / L.
    score = score_path(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]]), 0.0)
    assert score.gamma == pytest.approx(2.0)
    assert score.beta == pytest.approx(2.0)
    assert score.path_length == pytest.approx(2 * math.sqrt(2))
    assert score.fitness == pytest.approx(math.sqrt(2))
    assert score.fitness == pytest.approx(score.beta * score.gamma / score.path_length)


def test_walking_backwards_gives_negative_beta_and_zero_fitness():
    # 1 m toward 180 deg, TD = 0: theta = pi, beta = 1 * cos(pi) = -1 (the plain projection;
    # the paper's literal sign * gamma cos(theta) would give +1), F = 0.
    score = score_path(straight(180.0, 1.0), 0.0)
    assert score.theta == pytest.approx(math.pi)
    assert score.beta == pytest.approx(-1.0)
    assert score.alpha == pytest.approx(0.0, abs=1e-12)
    assert score.fitness == 0.0


def test_walking_away_at_an_angle_gives_zero_fitness():
    # 2 m toward 120 deg, TD = 0: theta = 2 pi / 3, beta = 2 cos 120 = -1, alpha = sqrt(3).
    score = score_path(straight(120.0, 2.0), 0.0)
    assert score.beta == pytest.approx(-1.0)
    assert score.alpha == pytest.approx(math.sqrt(3))
    assert score.fitness == 0.0


def test_progress_below_min_progress_scores_zero():
    # 0.09 m straight along TD: beta = 0.09 < 0.10, so F = 0 although the formula gives 0.09.
    assert score_path(straight(0.0, 0.09), 0.0).fitness == 0.0


def test_progress_just_above_min_progress_scores_positive():
    # 0.11 m straight along TD: beta = 0.11 >= 0.10, F = 0.11 / (0.11 + eps) * 0.11 = 0.11.
    score = score_path(straight(0.0, 0.11), 0.0)
    assert score.fitness > 0.0
    assert score.fitness == pytest.approx(0.11)


def test_progress_threshold_applies_to_beta_not_gamma():
    # 0.3 m at 75 deg off TD: gamma = 0.3, beta = 0.3 cos 75 = 0.0776 < 0.10, so F = 0.
    score = score_path(straight(75.0, 0.3), 0.0)
    assert score.beta == pytest.approx(0.3 * math.cos(math.radians(75)))
    assert score.beta < 0.10 < score.gamma
    assert score.fitness == 0.0


def test_min_progress_parameter_sets_the_threshold():
    # 0.05 m along TD: zero with the paper's 0.10, 0.05 with the authors' code value 0.01.
    path = straight(0.0, 0.05)
    assert score_path(path, 0.0).fitness == 0.0
    code = score_path(path, 0.0, FitnessParams(min_progress=0.01))
    assert code.fitness == pytest.approx(0.05)


def test_omega_parameter_scales_the_deviation_penalty():
    # 30 deg off: F = sqrt(3)/2 * (sqrt(3) / (1 + pi/6) - omega * 1); omega = 0 drops the term.
    path = straight(30.0, 2.0)
    no_penalty = score_path(path, 0.0, FitnessParams(omega=0.0))
    assert no_penalty.fitness == pytest.approx(1.5 / (1 + math.pi / 6))
    heavy = score_path(path, 0.0, FitnessParams(omega=0.5))
    assert heavy.fitness == pytest.approx(
        math.sqrt(3) / 2 * (math.sqrt(3) / (1 + math.pi / 6) - 0.5)
    )


def test_theta_wraps_target_240_deg_against_heading_minus_120_deg():
    # TD = 240 deg, walk toward -120 deg (the same direction): delta - TD = -360 deg, so the
    # paper's 2 pi - |delta - TD| = 0; F = beta = 2.
    score = score_path(straight(-120.0, 2.0), math.radians(240.0))
    assert score.theta == pytest.approx(0.0, abs=1e-9)
    assert score.beta == pytest.approx(2.0)
    assert score.fitness == pytest.approx(2.0)


def test_theta_wraps_target_240_deg_against_heading_minus_100_deg():
    # TD = 240 deg, delta = -100 deg: |delta - TD| = 340 deg > 180, theta = 360 - 340 = 20 deg.
    score = score_path(straight(-100.0, 2.0), math.radians(240.0))
    assert score.theta == pytest.approx(math.radians(20.0))
    assert score.beta == pytest.approx(2 * math.cos(math.radians(20.0)))
    assert score.alpha == pytest.approx(2 * math.sin(math.radians(20.0)))


@pytest.mark.parametrize("td_deg", [240.0, -120.0, 600.0, -480.0])
def test_target_direction_in_any_range_gives_the_same_score(td_deg):
    # 600 and -480 deg are 240 deg plus or minus whole turns; |delta - TD| can exceed 3 pi there,
    # where the paper's single-wrap formula would not land in [0, pi].
    reference = score_path(straight(-100.0, 2.0), math.radians(240.0))
    score = score_path(straight(-100.0, 2.0), math.radians(td_deg))
    assert score.as_dict() == pytest.approx(reference.as_dict())


@pytest.mark.parametrize(
    ("delta_deg", "td_deg", "theta_deg"),
    [
        (0, 0, 0),
        (10, 350, 20),
        (350, 10, 20),
        (-170, 170, 20),
        (180, 0, 180),
        (90, -90, 180),
        (45, 765, 0),
        (-720, 0, 0),
    ],
)
def test_deviation_angle_is_the_smallest_angle_between_directions(delta_deg, td_deg, theta_deg):
    theta = deviation_angle(math.radians(delta_deg), math.radians(td_deg))
    assert theta == pytest.approx(math.radians(theta_deg), abs=1e-12)
    assert 0.0 <= theta <= math.pi


def test_displacement_is_measured_from_the_first_sample_not_the_origin():
    # Start at (0.3, -0.2), walk 2 m along TD = 0: same as from the origin, F = 2. Measured from
    # (0, 0) instead, the end (2.3, -0.2) would give gamma = 2.309, theta = 4.97 deg.
    shifted = score_path(straight(0.0, 2.0, start=(0.3, -0.2)), 0.0)
    assert shifted.as_dict() == pytest.approx(score_path(straight(0.0, 2.0), 0.0).as_dict())
    assert shifted.theta == pytest.approx(0.0, abs=1e-12)
    assert shifted.fitness == pytest.approx(2.0)


def test_start_far_from_origin_does_not_change_the_score():
    path = straight(30.0, 2.0)
    moved = score_path(path + np.array([-4.0, 7.5]), 0.0)
    assert moved.as_dict() == pytest.approx(score_path(path, 0.0).as_dict())


def test_no_displacement_scores_zero_with_theta_defined_as_zero():
    # Every sample at (1, 1): gamma = 0, direction undefined -> theta = beta = alpha = 0, F = 0.
    score = score_path(np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]), 0.0)
    assert score == TargetScore(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_no_displacement_scores_zero_even_without_a_threshold():
    # min_progress = 0 would let beta = 0 through; gamma = 0 still gives F = 0.
    score = score_path(np.zeros((5, 2)), 1.0, FitnessParams(min_progress=0.0))
    assert score.fitness == 0.0
    assert math.isfinite(score.theta)


def test_loop_back_to_start_keeps_its_path_length_but_scores_zero():
    # (0,0) -> (1,0) -> (0,0): gamma = 0, L = 2, F = 0.
    score = score_path(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), 0.0)
    assert score.gamma == 0.0
    assert score.path_length == pytest.approx(2.0)
    assert score.fitness == 0.0


def test_fitness_is_mean_over_three_targets():
    # Each target: 2 m along it -> F = 2; 2 m at 30 deg off -> 0.9758509; walking away -> 0.
    # Mean = (2 + 0.9758509 + 0) / 3 = 0.9919503.
    td0, td120, td240 = TARGET_DIRECTIONS_RAD
    scores = [
        score_path(straight(0.0, 2.0), td0),
        score_path(straight(150.0, 2.0), td120),
        score_path(straight(60.0, 2.0), td240),
    ]
    assert scores[1].fitness == pytest.approx(0.9758509073, abs=1e-9)
    assert scores[2].fitness == 0.0
    assert mean_fitness(scores) == pytest.approx((2.0 + 0.9758509073) / 3, abs=1e-9)


def test_one_straight_walk_scored_against_all_three_targets():
    # 2 m along 0 deg: F = 2 for TD = 0; TD = 120 and 240 are 120 deg away, beta = -1 -> 0.
    path = straight(0.0, 2.0)
    scores = [score_path(path, td) for td in TARGET_DIRECTIONS_RAD]
    assert [s.beta for s in scores] == pytest.approx([2.0, -1.0, -1.0])
    assert mean_fitness(scores) == pytest.approx(2.0 / 3)


def test_mean_fitness_of_no_scores_raises():
    with pytest.raises(ValueError, match="at least one"):
        mean_fitness([])


def test_as_dict_holds_every_term():
    score = score_path(straight(30.0, 2.0), 0.0)
    assert score.as_dict() == {
        "beta": score.beta,
        "alpha": score.alpha,
        "theta": score.theta,
        "gamma": score.gamma,
        "path_length": score.path_length,
        "fitness": score.fitness,
    }


def test_score_is_frozen():
    score = score_path(straight(0.0, 2.0), 0.0)
    with pytest.raises(AttributeError):
        score.fitness = 3.0


def test_path_length_sums_segment_lengths():
    # 3-4-5 triangle legs: (0,0) -> (3,0) -> (3,4): L = 3 + 4 = 7.
    assert path_length([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]]) == pytest.approx(7.0)


def test_lists_of_pairs_are_accepted_as_paths():
    score = score_path([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)], 0.0)
    assert score.fitness == pytest.approx(2.0)


def test_xy_from_samples_takes_the_x_and_y_columns():
    # Rows (t, x, y, heading) every 0.2 s.
    samples = np.array([[0.0, 0.1, 0.2, 0.0], [0.2, 0.6, 0.2, 0.1], [0.4, 1.1, 0.2, 0.2]])
    np.testing.assert_array_equal(xy_from_samples(samples), samples[:, 1:3])
    assert score_path(xy_from_samples(samples), 0.0).beta == pytest.approx(1.0)


def test_xy_from_samples_rejects_other_layouts():
    with pytest.raises(ValueError, match="shape"):
        xy_from_samples(np.zeros((3, 2)))


def test_displacement_velocity_is_net_displacement_over_time():
    # (0,0) -> (1,1) -> (2,0) in 50 s: |(2, 0)| / 50 = 0.04 m/s, the zig-zag does not count.
    xy = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    assert displacement_velocity(xy, 50.0) == pytest.approx(0.04)
    assert displacement_velocity(straight(0.0, 3.0, start=(5.0, 5.0)), 1.5) == pytest.approx(2.0)


@pytest.mark.parametrize("duration", [0.0, -1.0, math.nan, math.inf])
def test_displacement_velocity_rejects_bad_duration(duration):
    with pytest.raises(ValueError, match="duration"):
        displacement_velocity(straight(0.0, 1.0), duration)


@pytest.mark.parametrize(
    ("xy", "message"),
    [
        (np.zeros((1, 2)), "at least 2 samples"),
        (np.zeros((0, 2)), "at least 2 samples"),
        (np.zeros((5, 3)), r"shape \(N, 2\)"),
        (np.zeros(4), r"shape \(N, 2\)"),
        (np.zeros((2, 2, 2)), r"shape \(N, 2\)"),
        (np.array([[0.0, 0.0], [math.nan, 1.0]]), "non-finite.*row 1"),
        (np.array([[0.0, 0.0], [1.0, 0.0], [1.0, math.inf]]), "non-finite.*row 2"),
    ],
)
def test_bad_paths_raise_naming_the_problem(xy, message):
    with pytest.raises(ValueError, match=message):
        score_path(xy, 0.0)
    with pytest.raises(ValueError, match=message):
        displacement_velocity(xy, 50.0)


@pytest.mark.parametrize("direction", [math.nan, math.inf, -math.inf, "north"])
def test_bad_target_direction_raises(direction):
    with pytest.raises(ValueError, match="target_direction"):
        score_path(straight(0.0, 1.0), direction)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"omega": -0.01}, "omega"),
        ({"omega": math.nan}, "omega"),
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": -1e-10}, "epsilon"),
        ({"epsilon": math.inf}, "epsilon"),
        ({"min_progress": math.nan}, "min_progress"),
        ({"min_progress": -math.inf}, "min_progress"),
    ],
)
def test_bad_params_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        FitnessParams(**kwargs)


def test_bad_target_point_inputs_raise():
    with pytest.raises(ValueError, match="direction_rad"):
        target_point(math.nan)
    with pytest.raises(ValueError, match="distance"):
        target_point(0.0, distance=math.inf)


def test_fitness_never_exceeds_beta_on_random_walks():
    # |beta| <= gamma <= L, so |beta| / L <= 1 and F <= beta / (theta + 1) <= beta.
    rng = np.random.default_rng(7)
    for _ in range(200):
        xy = np.cumsum(rng.normal(0.05, 0.1, size=(251, 2)), axis=0)
        score = score_path(xy, rng.uniform(-math.pi, 3 * math.pi))
        assert 0.0 <= score.theta <= math.pi
        assert score.alpha >= 0.0
        assert score.gamma <= score.path_length + 1e-12
        assert score.alpha**2 + score.beta**2 == pytest.approx(score.gamma**2)
        if score.fitness != 0.0:
            assert score.fitness <= score.beta / (score.theta + 1) + 1e-12
