"""Brownian-motion data collection in the obstacle scene."""
import numpy as np
import pytest

from vae_encoder_node import dataset as ds
from vae_encoder_node.brownian import BrownianConfig, BrownianJointVelocity
from panda_common import panda_limits

pytestmark = pytest.mark.unit

SMALL = ds.CollectionConfig(n_images=40, seed=3, episode_duration=0.2, image_period=0.04)


@pytest.fixture(scope="module")
def small_dataset():
    return ds.collect(SMALL, progress=False)


def test_collection_is_reproducible_and_saved_with_its_manifest(small_dataset, tmp_path):
    again = ds.collect(SMALL, progress=False)
    assert np.array_equal(again.images, small_dataset.images)
    path = ds.save(small_dataset, tmp_path / "d.npz")
    loaded = ds.load(path)
    assert np.array_equal(loaded.images, small_dataset.images)
    assert loaded.manifest["collection"]["seed"] == 3 and loaded.manifest["images"] == 40
    assert loaded.manifest["collection"]["n_obstacles"] == [1, 3]
    assert loaded.images.shape == (40, 128, 128, 3) and loaded.images.dtype == np.uint8


def test_every_short_episode_re_samples_the_obstacles_and_alternates_their_number(small_dataset):
    per_episode = SMALL.images_per_episode
    assert len(np.unique(small_dataset.episode)) == 40 // per_episode
    firsts = np.arange(0, 40, per_episode)
    counts = (small_dataset.obstacle_kind[firsts] >= 0).sum(1)
    assert counts.tolist() == [1, 3] * (len(firsts) // 2)
    positions = small_dataset.obstacle_position[firsts, 0]
    assert len({tuple(p.round(4)) for p in positions}) == len(firsts)
    # Within an episode the obstacles stay put while the arm moves.
    ep = small_dataset.episode == 0
    assert np.ptp(small_dataset.obstacle_position[ep], axis=0).max() == 0.0
    assert np.abs(np.diff(small_dataset.q[ep], axis=0)).max() > 1e-3
    assert not np.array_equal(small_dataset.images[0], small_dataset.images[per_episode - 1])


def test_brownian_targets_respect_velocity_and_joint_limits():
    motion = BrownianJointVelocity(BrownianConfig(diffusion=20.0), np.random.default_rng(0))
    q = motion.start_posture()
    motion.reset(q)
    for _ in range(5000):
        tau = motion.torque(q, np.zeros(7), 0.001)
        assert np.all(np.abs(motion.qd_ref) <= motion.qd_max + 1e-12)
        assert np.all(motion.q_ref >= motion.q_low) and np.all(motion.q_ref <= motion.q_high)
        assert np.all(np.abs(tau) <= panda_limits.TAU_MAX)
        q = motion.q_ref.copy()


def test_split_keeps_whole_episodes_apart(small_dataset):
    train, held = small_dataset.split(0.25, seed=0)
    assert len(train) + len(held) == len(small_dataset) and len(held) > 0
    assert not set(train.episode.tolist()) & set(held.episode.tolist())


def test_invalid_collection_settings_are_rejected():
    with pytest.raises(ValueError):
        ds.CollectionConfig(n_obstacles=(4,))
    with pytest.raises(ValueError):
        ds.CollectionConfig(image_period=1.0, episode_duration=0.5)


def test_layouts_take_turns_after_the_counts_and_set_the_first_obstacles_size_range():
    from sim_bridge import obstacles as ob

    config = ds.CollectionConfig(n_images=40, seed=5, episode_duration=0.08, image_period=0.04,
                                 n_obstacles=(1,), layouts=("centred", "offset_large"))
    assert config.scenes() == [(1, "centred"), (1, "offset_large")]
    data = ds.collect(config, progress=False)
    assert data.manifest["collection"]["layouts"] == ("centred", "offset_large")
    ranges = {"cuboid": ob.CUBOID_HALF_RANGE, "sphere": ob.SPHERE_RADIUS_RANGE, "cylinder": ob.CYLINDER_RADIUS_RANGE}
    firsts = np.arange(0, 40, config.images_per_episode)
    for k, i in enumerate(firsts):
        lo, hi = ranges[ob.KINDS[data.obstacle_kind[i, 0]]]
        size = data.obstacle_size[i, 0, 0]  # half-extent or radius: doubled by offset_large
        assert (size >= 2 * lo) if k % 2 else (size <= hi), (k, ob.KINDS[data.obstacle_kind[i, 0]], size)
    with pytest.raises(ValueError, match="layout"):
        ds.CollectionConfig(layouts=("sideways",))
    with pytest.raises(ValueError, match="layout"):
        ds.CollectionConfig(layouts=())
