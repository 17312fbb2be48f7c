import pytest

from trailnav.config import ControllerConfig, NavigationConfig, from_dict, load_yaml, to_dict
from trailnav.errors import ConfigError


def test_roundtrip_resolved_config():
    cfg = NavigationConfig()
    assert from_dict(NavigationConfig, to_dict(cfg)) == cfg


def test_nested_values_fill_dataclasses():
    cfg = from_dict(
        NavigationConfig, {"controller": {"speed_m_s": 0.8}, "filter": {"kind": "paper"}}
    )
    assert cfg.controller.speed_m_s == 0.8 and cfg.filter.kind == "paper"


@pytest.mark.parametrize(
    "data, match",
    [
        ({"controler": {}}, "unknown key"),
        ({"controller": {"speed": 1.0}}, r"controller: unknown key\(s\) \['speed'\]"),
        ({"controller": {"speed_m_s": "fast"}}, "controller.speed_m_s: expected a number"),
        ({"filter": {"kind": "kalman"}}, "filter.kind"),
        ({"controller": {"speed_m_s": float("nan")}}, "finite"),
    ],
)
def test_exception_bad_values(data, match):
    with pytest.raises(ConfigError, match=match):
        from_dict(NavigationConfig, data)


def test_yaml_errors_name_the_file(tmp_path):
    p = tmp_path / "nav.yaml"
    p.write_text("controller:\n  speed_m_s: [1\n")
    with pytest.raises(ConfigError, match="nav.yaml"):
        load_yaml(NavigationConfig, p)
    with pytest.raises(ConfigError, match="missing.yaml"):
        load_yaml(NavigationConfig, tmp_path / "missing.yaml")
    p.write_text("speed_m_s: 0.4\n")
    assert load_yaml(ControllerConfig, p).speed_m_s == 0.4


@pytest.mark.parametrize(
    ("image_topic", "info_topic"),
    [
        ("/camera/color/image_raw", "/camera/color/camera_info"),
        ("/camera/color/image_raw/compressed", "/camera/color/camera_info"),
        ("/front/image_rect_color", "/front/camera_info"),
        ("image", "camera_info"),
    ],
)
def test_the_camera_info_topic_sits_beside_the_image_topic(image_topic, info_topic) -> None:
    from trailnav.ros.config import NodeConfig

    assert NodeConfig(image_topic=image_topic).resolved_camera_info_topic == info_topic
    assert (
        NodeConfig(image_topic=image_topic, camera_info_topic="none").resolved_camera_info_topic
        is None
    )
    assert NodeConfig(camera_info_topic="/cal/info").resolved_camera_info_topic == "/cal/info"


@pytest.mark.parametrize(
    ("field", "value"),
    [("odom_timeout_s", 0.0), ("no_frame_timeout_s", -1.0), ("base_height_m", 9.0)],
)
def test_node_settings_out_of_range_name_the_field(field, value) -> None:
    from trailnav.ros.config import NodeConfig

    with pytest.raises(ConfigError, match=f"^{field}: "):
        NodeConfig(**{field: value})
