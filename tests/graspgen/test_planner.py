"""Planners against ray-cast views of primitives with known centroids and axes."""

from __future__ import annotations

import numpy as np
import pytest

import graspgen
from tests.graspgen.synthetic import lying, scene_points, standing, yaw_matrix

CROP = ((0.15, -0.3, -0.05), (0.75, 0.3, 0.5))
CONFIG = graspgen.GraspConfig(crop=CROP)


def _random_placement(rng: np.random.Generator) -> tuple[tuple[float, float], float]:
    xy = (float(rng.uniform(0.33, 0.57)), float(rng.uniform(-0.12, 0.12)))
    return xy, float(rng.uniform(-np.pi, np.pi))


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two lines (sign-free), degrees."""
    cos = abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(cos, 0.0, 1.0))))


LYING = [
    ("cylinder", (0.025, 0.10)),
    ("capsule", (0.02, 0.08)),
    ("box", (0.09, 0.03, 0.025)),
]
STANDING = [
    ("cylinder", (0.03, 0.10)),
    ("box", (0.045, 0.02, 0.10)),
    ("capsule", (0.025, 0.08)),
]
CASES = [
    (kind, size, seed, noise) for kind, size in LYING for seed in range(3) for noise in (None, 7)
]
STANDING_CASES = [
    (kind, size, seed, noise) for kind, size in STANDING for seed in range(3) for noise in (None, 7)
]


@pytest.mark.parametrize(("kind", "size", "seed", "noise"), CASES)
def test_lying_object_gets_top_grasp_across_its_length(kind, size, seed, noise):
    xy, yaw = _random_placement(np.random.default_rng(seed))
    shape = lying(kind, size, xy, yaw)
    grasp = graspgen.plan(scene_points([shape], noise_seed=noise), "denoun", CONFIG)

    assert grasp.kind == "top"
    np.testing.assert_allclose(grasp.approach, [0, 0, -1], atol=0.02)
    length_axis = shape.rotation[:, 0] if kind == "box" else shape.axis
    assert _angle_deg(grasp.closing, length_axis) > 85.0  # closes across the elongation
    assert np.linalg.norm(grasp.fingertip - shape.centre) < 0.01


@pytest.mark.parametrize(("kind", "size", "seed", "noise"), STANDING_CASES)
def test_standing_object_gets_side_grasp_at_mid_height(kind, size, seed, noise):
    xy, yaw = _random_placement(np.random.default_rng(100 + seed))
    shape = standing(kind, size, xy, yaw)
    grasp = graspgen.plan(scene_points([shape], noise_seed=noise), "denoun", CONFIG)

    assert grasp.kind == "side"
    assert abs(grasp.approach[2]) < 0.02 and abs(grasp.closing[2]) < 0.02
    assert grasp.fingertip[2] == pytest.approx(shape.centre[2], abs=0.01)  # mid-height
    assert np.linalg.norm(grasp.fingertip[:2] - shape.centre[:2]) < 0.01
    assert grasp.approach[:2] @ shape.centre[:2] > 0  # comes from the robot at the origin
    if kind == "box":  # fingers close across the thin side of the section
        assert _angle_deg(grasp.closing, shape.rotation[:, 1]) < 5.0
        assert grasp.width == pytest.approx(2 * size[1], abs=0.006)


@pytest.mark.parametrize(
    "shape",
    [
        lying("cylinder", (0.025, 0.10), (0.45, 0.05), 0.4),
        standing("cylinder", (0.03, 0.10), (0.40, -0.05), 0.0),
        standing("box", (0.045, 0.02, 0.10), (0.50, 0.10), 1.0),
    ],
)
def test_suzuki_always_grasps_from_the_top_at_the_plain_mean(shape):
    points = scene_points([shape])
    grasp = graspgen.plan(points, "suzuki", CONFIG)
    analysis = graspgen.analyse(points, CONFIG)

    assert grasp.kind == "top"
    assert [g.kind for g in graspgen.plan_candidates(points, "suzuki", CONFIG)] == ["top"]
    np.testing.assert_allclose(grasp.fingertip, analysis.segmentation.object_points.mean(axis=0))


def test_suzuki_centroid_sits_high_on_a_standing_object():
    shape = standing("cylinder", (0.03, 0.10), (0.45, 0.0), 0.0)
    points = scene_points([shape])
    suzuki = graspgen.plan(points, "suzuki", CONFIG)
    denoun = graspgen.plan(points, "denoun", CONFIG)
    assert suzuki.fingertip[2] > 0.18  # near the visible top face at 0.2 m
    assert denoun.fingertip[2] == pytest.approx(0.10, abs=0.005)


def test_literal_axis_rule_swaps_the_preferred_kind():
    literal = CONFIG.replace(axis_rule="literal")
    standing_view = scene_points([standing("cylinder", (0.03, 0.10), (0.45, 0.0), 0.0)])
    lying_view = scene_points([lying("cylinder", (0.025, 0.10), (0.45, 0.0), 0.3)])
    assert graspgen.plan_candidates(standing_view, "denoun", literal)[0].kind == "top"
    assert graspgen.plan_candidates(lying_view, "denoun", literal)[0].kind == "side"
    assert graspgen.plan_candidates(standing_view, "denoun", CONFIG)[0].kind == "side"


def test_centroid_correction_off_uses_the_plain_mean():
    points = scene_points([standing("cylinder", (0.03, 0.10), (0.45, 0.0), 0.0)])
    plain = graspgen.plan(points, "denoun", CONFIG.replace(centroid_correction=False))
    assert plain.fingertip[2] > 0.18


def test_too_wide_preferred_grasp_falls_back_to_the_other_kind():
    # Literal rule on a lying 20 cm tube: the preferred side grasp would close along its length.
    literal = CONFIG.replace(axis_rule="literal")
    points = scene_points([lying("cylinder", (0.025, 0.10), (0.45, 0.0), 0.3)])
    side, top = graspgen.plan_candidates(points, "denoun", literal)
    assert side.kind == "side" and not side.feasible and "gripper opens" in side.issues[0]
    assert side.width == pytest.approx(0.20, abs=0.01)
    assert top.feasible
    assert graspgen.plan(points, "denoun", literal).kind == "top"


def test_when_no_candidate_is_feasible_the_preferred_one_is_returned_with_its_issues():
    flat = lying("box", (0.06, 0.04, 0.006), (0.45, 0.0), 0.0)  # 1.2 cm thick
    config = CONFIG.replace(plane_threshold=0.004, max_opening=0.05)
    grasp = graspgen.plan(scene_points([flat]), "denoun", config)
    assert grasp.kind == "top" and not grasp.feasible
    assert any("min_fingertip_height" in issue for issue in grasp.issues)
    assert any("gripper opens" in issue for issue in grasp.issues)


def test_unreachable_preferred_grasp_falls_back():
    points = scene_points([standing("cylinder", (0.03, 0.10), (0.45, 0.0), 0.0)])
    grasp = graspgen.plan(points, "denoun", CONFIG, reachable=lambda g: g.kind == "top")
    assert grasp.kind == "top" and grasp.feasible


def test_reachability_is_asked_only_of_candidates_that_could_win():
    points = scene_points([standing("cylinder", (0.03, 0.10), (0.45, 0.0), 0.0)])
    candidates = graspgen.plan_candidates(points, "denoun", CONFIG)
    assert len(candidates) >= 2 and all(g.feasible for g in candidates[:2])
    asked: list[graspgen.Grasp] = []

    def answering(answer: bool):
        def reachable(grasp: graspgen.Grasp) -> bool:
            asked.append(grasp)
            return answer

        return reachable

    grasp = graspgen.plan(points, "denoun", CONFIG, reachable=answering(True))
    assert [g.to_dict() for g in (grasp, *asked)] == [candidates[0].to_dict()] * 2

    asked.clear()
    nothing = graspgen.plan(points, "denoun", CONFIG, reachable=answering(False))
    eager = graspgen.plan_candidates(points, "denoun", CONFIG, reachable=lambda g: False)
    assert nothing.to_dict() == eager[0].to_dict()
    assert "unreachable by the robot" in nothing.issues
    assert len(asked) == len(candidates) + 1  # each once, then the preferred one for its issues


def test_grasp_conventions_hold():
    points = scene_points([lying("cylinder", (0.025, 0.10), (0.45, 0.05), 0.7)])
    grasp = graspgen.plan(points, "denoun", CONFIG)
    r = grasp.rotation
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r[:, 1], np.cross(r[:, 2], r[:, 0]), atol=1e-9)
    np.testing.assert_allclose(grasp.fingertip, grasp.position + 0.115 * grasp.approach)
    np.testing.assert_allclose(grasp.fingertip, grasp.centroid)
    np.testing.assert_allclose(grasp.pregrasp, grasp.centroid - 0.25 * grasp.approach)
    np.testing.assert_allclose(graspgen.euler_to_rotation(*grasp.euler), r, atol=1e-9)
    assert grasp.euler[0] == pytest.approx(np.pi, abs=0.03) or grasp.euler[0] == pytest.approx(
        -np.pi, abs=0.03
    )  # approach straight down: a half turn about x


@pytest.mark.parametrize("seed", range(4))
def test_yaw_rotation_and_translation_move_the_grasp_with_the_scene(seed):
    rng = np.random.default_rng(seed)
    shape = standing("box", (0.04, 0.02, 0.09), (0.45, 0.02), float(rng.uniform(-np.pi, np.pi)))
    points = scene_points([shape], noise_seed=seed)
    yaw = yaw_matrix(float(rng.uniform(-np.pi, np.pi)))
    shift = rng.uniform(-1.0, 1.0, 3)
    config = graspgen.GraspConfig(robot_position=(0.0, 0.0, 0.0))
    moved_config = graspgen.GraspConfig(robot_position=tuple(shift))

    before = graspgen.plan(points, "denoun", config)
    after = graspgen.plan(points @ yaw.T + shift, "denoun", moved_config)
    assert after.kind == before.kind
    np.testing.assert_allclose(after.fingertip, yaw @ before.fingertip + shift, atol=1e-6)
    assert _angle_deg(after.closing, yaw @ before.closing) < 1e-3
    np.testing.assert_allclose(after.approach, yaw @ before.approach, atol=1e-6)
    assert after.width == pytest.approx(before.width, abs=1e-6)


def test_same_seed_same_grasp_and_float32_input_agrees():
    points = scene_points([lying("capsule", (0.02, 0.08), (0.5, -0.05), 1.2)], noise_seed=3)
    a = graspgen.plan(points, "denoun", CONFIG)
    b = graspgen.plan(points.copy(), "denoun", CONFIG)
    c = graspgen.plan(points.astype(np.float32), "denoun", CONFIG)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_allclose(a.position, c.position, atol=2e-3)


def test_two_objects_keep_the_larger_cluster():
    big = lying("cylinder", (0.03, 0.10), (0.50, 0.10), 0.0)
    small = standing("box", (0.01, 0.01, 0.02), (0.35, -0.15), 0.0)
    grasp = graspgen.plan(scene_points([big, small]), "denoun", CONFIG)
    assert np.linalg.norm(grasp.fingertip - big.centre) < 0.01


def test_planning_leaves_numpys_global_random_state_alone():
    state = np.random.get_state()[1].copy()
    graspgen.plan(scene_points([lying("box", (0.05, 0.03, 0.02), (0.45, 0.0), 0.0)]), config=CONFIG)
    np.testing.assert_array_equal(np.random.get_state()[1], state)


def test_the_methods_of_one_view_share_its_analysis_and_a_new_view_gets_its_own(monkeypatch):
    from graspgen import planner

    calls = []
    analyse = planner.analyse

    def counted(points, config=None):
        calls.append(len(points))
        return analyse(points, config)

    monkeypatch.setattr(planner, "analyse", counted)
    monkeypatch.setattr(planner, "_last_analysis", None)
    view = scene_points([lying("box", (0.06, 0.03, 0.02), (0.5, 0.05), 0.4)], noise_seed=1)
    other = scene_points([standing("cylinder", (0.025, 0.06), (0.45, -0.1), 0.0)], noise_seed=2)
    alone = {m: graspgen.plan(view.copy(), m, CONFIG) for m in ("denoun", "suzuki")}
    assert len(calls) == 1  # the second method's copy of the view: the first's analysis
    again = graspgen.plan(view.copy(), "suzuki", CONFIG.replace(seed=5))  # another RANSAC seed
    moved = view.copy()
    moved[0, 0] += 1e-6  # one coordinate of one point
    graspgen.plan(moved, "suzuki", CONFIG)
    standing_grasp = graspgen.plan(other, "denoun", CONFIG)
    assert len(calls) == 4
    assert standing_grasp.kind == "side"  # the other view's own analysis, not the box's
    # The shared analysis gives what each method finds on its own.
    monkeypatch.setattr(planner, "_last_analysis", None)
    fresh = graspgen.plan(view.copy(), "suzuki", CONFIG)
    np.testing.assert_array_equal(fresh.position, alone["suzuki"].position)
    np.testing.assert_array_equal(fresh.closing, alone["suzuki"].closing)
    assert again.kind == "top"


def test_the_analysis_reads_only_the_fields_it_is_shared_by():
    from graspgen import planner

    read = set()

    class Watched:  # the config, noting each field the analysis reads
        def __getattr__(self, name):
            read.add(name)
            return getattr(CONFIG, name)

    view = scene_points([lying("box", (0.06, 0.03, 0.02), (0.5, 0.05), 0.4)], noise_seed=1)
    graspgen.analyse(view, Watched())
    assert read == set(planner.ANALYSIS_FIELDS)


def test_configs_that_differ_in_h_or_the_rules_share_a_views_analysis(monkeypatch):
    from graspgen import planner

    calls = []
    analyse = planner.analyse

    def counted(points, config=None):
        calls.append(config)
        return analyse(points, config)

    monkeypatch.setattr(planner, "analyse", counted)
    monkeypatch.setattr(planner, "_last_analysis", None)
    view = scene_points([lying("box", (0.06, 0.03, 0.02), (0.5, 0.05), 0.4)], noise_seed=1)
    higher = CONFIG.replace(pregrasp_distance=0.3, axis_rule="literal", centroid_correction=False)
    graspgen.plan(view.copy(), "denoun", CONFIG)
    shared = graspgen.plan(view.copy(), "denoun", higher)
    assert len(calls) == 1  # the second config's plan: the first's analysis
    graspgen.plan(view.copy(), "denoun", CONFIG.replace(plane_threshold=0.012))
    assert len(calls) == 2  # a field the analysis reads: its own
    monkeypatch.setattr(planner, "_last_analysis", None)
    alone = graspgen.plan(view.copy(), "denoun", higher)  # as if it had planned first
    np.testing.assert_array_equal(shared.position, alone.position)
    np.testing.assert_array_equal(shared.closing, alone.closing)
    np.testing.assert_array_equal(shared.pregrasp, alone.pregrasp)
