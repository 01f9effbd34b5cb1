"""Camera faults of the simulator, each measured on its frames against what was asked for."""

import numpy as np
import pytest

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.sim.faults import OCCLUDER_GREY, Faults, motion_blur
from qvs_nav.sim.simulator import Simulator

START = pose_from_vector([-0.3, -0.4, -0.8, 0, 0, 0])


def _sim(scenes, **faults):
    return Simulator(scenes["planar"], "arm6", START, 0.05, faults=Faults(**faults))


def test_without_faults_the_frames_are_the_renderer_s(scenes, renderers):
    sim = _sim(scenes)
    frames = [sim.frame()] + [sim.step() for _ in range(3)]
    for f in frames:
        np.testing.assert_array_equal(f.image, renderers["planar"].render(f.pose))
        assert not f.dropped


def test_the_gain_follows_its_sinusoid(scenes, renderers):
    faults = Faults(gain_range=(0.7, 1.3), gain_period=2.0)
    sim = Simulator(scenes["planar"], "arm6", START, 0.5, faults=faults)  # t = 0, 0.5, 1.0, 1.5
    base = renderers["planar"].render(START).astype(float)
    lit = base > 20  # away from black, where the 8-bit rounding dominates, and from clipping
    lit &= base < 190
    frames = [sim.frame()] + [sim.step() for _ in range(3)]
    for f, expected in zip(frames, (1.0, 1.3, 1.0, 0.7)):
        assert faults.gain(f.stamp) == pytest.approx(expected)
        assert np.median(f.image[lit] / base[lit]) == pytest.approx(expected, abs=0.01)


def test_the_occluder_covers_its_share_and_sweeps_across(scenes):
    sim = _sim(
        scenes,
        occluder_share=0.3,
        occluder_start=0.1,
        occluder_duration=1.0,
        occluder_speed_px=200.0,
    )
    frames = [sim.frame()] + [sim.step() for _ in range(30)]
    bands = []
    for f in frames:
        dark = np.all(f.image == OCCLUDER_GREY, axis=0)
        if 0.1 <= f.stamp < 1.1:
            assert dark.sum() == round(0.3 * 640)  # whole columns, 30 % of the width
            bands.append(np.flatnonzero(dark)[0])
        else:
            assert dark.sum() < 10
    assert np.diff(bands)[:5] == pytest.approx([10] * 5)  # 200 px/s x 0.05 s


def test_dropped_frames_come_at_the_asked_rate_and_repeat_with_the_seed(scenes):
    def drops(seed):
        sim = Simulator(
            scenes["planar"], "arm6", START, 0.05, faults=Faults(drop_share=0.2, seed=seed)
        )
        return [sim.frame().dropped] + [sim.step().dropped for _ in range(399)]

    first = drops(5)
    assert abs(np.mean(first) - 0.2) < 3 * np.sqrt(0.2 * 0.8 / 400)  # binomial, 3 sigma
    assert drops(5) == first and drops(6) != first


def test_a_frozen_camera_repeats_its_last_image(scenes):
    sim = _sim(scenes, freeze_start=0.2, freeze_duration=0.2)
    sim.command([0.1, 0, 0, 0, 0, 0])
    frames = [sim.frame()] + [sim.step() for _ in range(10)]
    before = next(f for f in frames if f.stamp == pytest.approx(0.15))
    for f in frames:
        if 0.2 - 1e-9 <= f.stamp < 0.4 - 1e-9:
            np.testing.assert_array_equal(f.image, before.image)
    assert not np.array_equal(frames[-1].image, before.image)  # moving again after the burst
    assert frames[6].pose[0, 3] > before.pose[0, 3]  # the robot kept moving meanwhile


def test_motion_blur_smears_an_edge_over_its_length_along_its_direction_only():
    edge = np.zeros((40, 40), np.uint8)
    edge[:, 20:] = 200  # a vertical edge
    across = motion_blur(edge, 9, (1.0, 0.0))
    ramp = np.flatnonzero((across[20] > 0) & (across[20] < 200))
    assert (
        len(ramp) == 8 and ramp[0] == 16
    )  # a 9-pixel box: 8 intermediate values, centred on the edge
    np.testing.assert_array_equal(
        motion_blur(edge, 9, (0.0, 1.0)), edge
    )  # along the edge: unchanged
    assert abs(across.astype(float).mean() - edge.astype(float).mean()) < 0.5
