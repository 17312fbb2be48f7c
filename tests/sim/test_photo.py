"""The photographic look: real ground photographs and panorama skies, with exact labels."""

import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.errors import SimError
from trailnav.sim import Trail, TrailConfig, build_scene
from trailnav.sim import photo as ph
from trailnav.sim.config import RenderConfig, SceneConfig
from trailnav.sim.renderer import Renderer
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE


def _render(seed, look, rgb, pitch_deg=5.0):
    trail = Trail(TrailConfig(length_m=20.0), seed=seed)
    scene = build_scene(trail, SceneConfig(look=look), seed=seed, rgb=rgb)
    cam = Camera.from_config(CameraConfig(pitch_deg=pitch_deg, height_m=0.6))
    r = Renderer(scene, cam, RenderConfig(width_px=160, height_px=120))
    return scene, r.render(trail.start_pose(), t_s=0.0, speed_m_s=0.0, rgb=rgb)


def test_assets_are_shipped():
    assert len(ph.panorama_names()) >= 8
    assert len(ph.ground_names("grass")) >= 10 and len(ph.ground_names("trail")) >= 10
    pano = ph.panorama(ph.panorama_names()[0])
    assert pano.rgb.shape[:2] == pano.sky.shape and pano.sky.any()
    with pytest.raises(SimError, match="unknown panorama 'mars'"):
        ph.panorama("mars")


@pytest.mark.parametrize("seed", [0, 3])
def test_labels_are_exact_with_and_without_rgb(seed):
    scene, with_rgb = _render(seed, "photo", rgb=True)
    _, labels_only = _render(seed, "photo", rgb=False)
    assert scene.panorama in ph.panorama_names() and scene.backdrop is None
    assert np.array_equal(with_rgb.labels, labels_only.labels)
    # the ground labels are the trail's, whatever the look
    _, proc = _render(seed, "procedural", rgb=False)
    bottom = slice(80, 120)
    assert np.array_equal(with_rgb.labels[bottom], proc.labels[bottom])
    assert (with_rgb.labels[bottom] == TRAVERSABLE).any()


def test_sky_and_distant_scenery_come_from_the_panorama():
    """Above the horizon, the panorama's sky mask decides sky against untraversable scenery."""
    found = False
    for seed in range(8):
        scene, fr = _render(seed, "photo", rgb=True, pitch_deg=-5.0)
        top = fr.labels[:40]
        if (top == SKY).mean() > 0.2 and (top == UNTRAVERSABLE).any():
            found = True
            sky = fr.image[:40][top == SKY].mean()
            assert np.isfinite(sky) and sky > 60  # a real sky is bright
    assert found


def test_photo_ground_differs_from_the_procedural_one():
    _, photo = _render(1, "photo", rgb=True)
    _, proc = _render(1, "procedural", rgb=True)
    diff = np.abs(photo.image[80:].astype(int) - proc.image[80:].astype(int)).mean()
    assert diff > 10
