"""Every config dataclass checks its own fields and names them in a ConfigError."""

from __future__ import annotations

import dataclasses
import pickle

import pytest

from trailnav.config import (
    CameraConfig,
    CompensationConfig,
    ControllerConfig,
    FilterConfig,
    GeometryConfig,
    ImprovedFilterConfig,
    NavigationConfig,
    PixelGeometryConfig,
    SegmenterConfig,
    from_dict,
    load_yaml,
    to_dict,
)
from trailnav.data.transforms import AugmentConfig
from trailnav.errors import ConfigError
from trailnav.ros.config import Node2Config, NodeConfig
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig, TrotConfig
from trailnav.sim.dataset import GenerateConfig
from trailnav.sim.faults import FaultConfig
from trailnav.sim.robot import RobotConfig
from trailnav.training.config import DataSourceConfig, TrainConfig

DEFAULTS = [
    CameraConfig,
    GeometryConfig,
    CompensationConfig,
    ImprovedFilterConfig,
    FilterConfig,
    ControllerConfig,
    NavigationConfig,
    PixelGeometryConfig,
    SegmenterConfig,
    TrailConfig,
    SceneConfig,
    TrotConfig,
    RenderConfig,
    RobotConfig,
    FaultConfig,
    GenerateConfig,
    NodeConfig,
    Node2Config,
    AugmentConfig,
    TrainConfig,
]


@pytest.mark.parametrize("cls", DEFAULTS, ids=lambda c: c.__name__)
def test_defaults_construct_and_survive_the_loader(cls) -> None:
    cfg = cls()
    assert from_dict(cls, to_dict(cfg)) == cfg


def test_a_data_source_with_its_required_fields_constructs() -> None:
    src = DataSourceConfig(kind="voc", root="images", annotations="xml")
    assert from_dict(DataSourceConfig, to_dict(src)) == src
    assert TrainConfig(data=(src,)).data == (src,)


# (class, constructor arguments, the path the error names)
BAD = [
    (CameraConfig, {"width_px": 1}, "width_px"),
    (CameraConfig, {"width_px": 640.0}, "width_px"),
    (CameraConfig, {"hfov_deg": 0.0}, "hfov_deg"),
    (CameraConfig, {"height_m": -0.1}, "height_m"),
    (CameraConfig, {"pitch_deg": 95.0}, "pitch_deg"),
    (CameraConfig, {"fx_px": -5.0}, "fx_px"),
    (GeometryConfig, {"row_step_px": 0}, "row_step_px"),
    (GeometryConfig, {"max_range_m": 0.0}, "max_range_m"),
    (GeometryConfig, {"border_weight": 1.5}, "border_weight"),
    (GeometryConfig, {"near_m": 3.0, "far_m": 2.0}, "far_m"),
    (GeometryConfig, {"min_trail_width_m": 3.0, "max_trail_width_m": 2.0}, "max_trail_width_m"),
    (GeometryConfig, {"min_pixel_confidence": 0.8}, "full_pixel_confidence"),
    (CompensationConfig, {"w_new": 1.2}, "w_new"),
    (CompensationConfig, {"history": 0}, "history"),
    (CompensationConfig, {"sigma_yaw_rad": float("nan")}, "sigma_yaw_rad"),
    (ImprovedFilterConfig, {"latency_s": -1.0}, "latency_s"),
    (ImprovedFilterConfig, {"gate_chi2": 0.0}, "gate_chi2"),
    (ImprovedFilterConfig, {"max_rejections": 2.5}, "max_rejections"),
    (ImprovedFilterConfig, {"use_confidence": "false"}, "use_confidence"),
    (FilterConfig, {"kind": "kalman"}, "kind"),
    (PixelGeometryConfig, {"sigma_offset_px": 0.0}, "sigma_offset_px"),
    (SegmenterConfig, {"threads": 300}, "threads"),
    (FilterConfig, {"improved": {"latency_s": 0.1}}, "improved"),
    (ControllerConfig, {"speed_m_s": -1}, "speed_m_s"),
    (ControllerConfig, {"speed_m_s": True}, "speed_m_s"),
    (ControllerConfig, {"max_yaw_rate_rad_s": float("inf")}, "max_yaw_rate_rad_s"),
    (ControllerConfig, {"min_confidence": -0.1}, "min_confidence"),
    (NavigationConfig, {"controller": ControllerConfig}, "controller"),
    (TrailConfig, {"length_m": -1.0}, "length_m"),
    (TrailConfig, {"min_width_m": 3.0, "max_width_m": 1.0}, "min_width_m"),
    (TrailConfig, {"max_curvature_1_m": 2.0}, "max_curvature_1_m"),
    (SceneConfig, {"domain": "moon"}, "domain"),
    (SceneConfig, {"resolution_m_px": 0.0}, "resolution_m_px"),
    (SceneConfig, {"shadow_strength": 2.0}, "shadow_strength"),
    (TrotConfig, {"frequency_hz": 0.0}, "frequency_hz"),
    (RenderConfig, {"width_px": 4}, "width_px"),
    (RenderConfig, {"exposure_jitter": -0.1}, "exposure_jitter"),
    (RobotConfig, {"lag_s": 0.0}, "lag_s"),
    (RobotConfig, {"noise_v_m_s": -0.01}, "noise_v_m_s"),
    (FaultConfig, {"blob_rate": 1.5}, "blob_rate"),
    (FaultConfig, {"wedge_duration_s": (1.0, 0.5)}, "wedge_duration_s"),
    (FaultConfig, {"blob_row_frac": (0.5, 1.5)}, "blob_row_frac"),
    (GenerateConfig, {"n": 0}, "n"),
    (GenerateConfig, {"box_format": "pascal"}, "box_format"),
    (GenerateConfig, {"min_box_fraction": 0.6, "max_box_fraction": 0.5}, "max_box_fraction"),
    (GenerateConfig, {"speeds_m_s": (0.5, -1.0)}, "speeds_m_s[1]"),
    (NodeConfig, {"no_frame_timeout_s": 0.0}, "no_frame_timeout_s"),
    (NodeConfig, {"base_height_m": 9.0}, "base_height_m"),
    (NodeConfig, {"image_topic": ""}, "image_topic"),
    (Node2Config, {"twist_stamped": 1}, "twist_stamped"),
    (AugmentConfig, {"hflip_p": 2.0}, "hflip_p"),
    (AugmentConfig, {"jpeg_quality": (95, 40)}, "jpeg_quality"),
    (AugmentConfig, {"scale_range": (0.5,)}, "scale_range"),
    (TrainConfig, {"input_width_px": 321}, "input_width_px"),
    (TrainConfig, {"batch_size": 0}, "batch_size"),
    (TrainConfig, {"lr": -1e-4}, "lr"),
    (TrainConfig, {"device": "tpu"}, "device"),
    (TrainConfig, {"data": ({"kind": "voc"},)}, "data[0]"),
]


@pytest.mark.parametrize(
    ("cls", "kwargs", "path"), BAD, ids=[f"{c.__name__}-{p}" for c, _, p in BAD]
)
def test_exception_bad_field_names_its_path(cls, kwargs, path) -> None:
    with pytest.raises(ConfigError) as info:
        cls(**kwargs)
    assert info.value.path == path
    assert str(info.value).startswith(f"{path}: ")


@pytest.mark.parametrize(
    ("kwargs", "path"),
    [
        ({"kind": "voc", "root": "images"}, "annotations"),
        ({"kind": "masks", "root": "images", "annotations": "masks"}, "mapping"),
        ({"kind": "coco", "root": "", "annotations": "a.json"}, "root"),
        ({"kind": "cityscapes", "root": "city", "weight": 0.0}, "weight"),
        ({"kind": "cityscapes", "root": "city", "use": "test"}, "use"),
    ],
)
def test_exception_bad_data_source_names_its_path(kwargs, path) -> None:
    with pytest.raises(ConfigError, match=f"^{path}: "):
        DataSourceConfig(**kwargs)


def test_the_message_says_what_was_expected_and_what_came() -> None:
    with pytest.raises(ConfigError) as info:
        ImprovedFilterConfig(latency_s=-1)
    assert str(info.value) == (
        "latency_s: expected a finite number in [0, 2] s, got -1 "
        "(the estimate is predicted this far ahead)"
    )
    with pytest.raises(ConfigError, match=r"^kind: 'kalman' is not one of \['none', 'paper'"):
        FilterConfig(kind="kalman")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"^history: expected an integer >= 1, got 0$"):
        CompensationConfig(history=0)
    with pytest.raises(ConfigError, match=r"^blob_duration_s: expected \(min, max\) with 0 <= "):
        FaultConfig(blob_duration_s=(1.0, 0.5))


@pytest.mark.parametrize(
    ("cls", "data", "path"),
    [
        (
            NavigationConfig,
            {"filter": {"improved": {"latency_s": -1}}},
            "filter.improved.latency_s",
        ),
        (NavigationConfig, {"filter": {"paper": {"history": 0}}}, "filter.paper.history"),
        (NavigationConfig, {"camera": {"pitch_deg": 95}}, "camera.pitch_deg"),
        (NavigationConfig, {"geometry": {"near_m": 3.0}}, "geometry.far_m"),
        (
            NodeConfig,
            {"navigation": {"controller": {"speed_m_s": 0}}},
            "navigation.controller.speed_m_s",
        ),
        (NodeConfig, {"no_frame_timeout_s": 0}, "no_frame_timeout_s"),
        (
            TrainConfig,
            {"data": [{"kind": "voc", "root": "images"}]},
            "data[0].annotations",
        ),
        (TrainConfig, {"augment": {"hflip_p": 2}}, "augment.hflip_p"),
    ],
)
def test_exception_loader_names_the_full_path(cls, data, path) -> None:
    with pytest.raises(ConfigError) as info:
        from_dict(cls, data)
    assert info.value.path == path
    assert str(info.value).startswith(f"{path}: ")


def test_exception_bad_value_in_a_yaml_file_names_the_file_and_the_full_path(tmp_path) -> None:
    p = tmp_path / "nav.yaml"
    p.write_text("controller:\n  speed_m_s: 0.8\nfilter:\n  improved:\n    latency_s: -1\n")
    with pytest.raises(ConfigError) as info:
        load_yaml(NavigationConfig, p)
    assert str(info.value) == (
        f"{p}: filter.improved.latency_s: expected a finite number in [0, 2] s, got -1.0 "
        "(the estimate is predicted this far ahead)"
    )
    assert (info.value.file, info.value.path) == (str(p), "filter.improved.latency_s")
    node = tmp_path / "node.yaml"
    node.write_text("navigation:\n  geometry:\n    min_rows: 0\n")
    with pytest.raises(ConfigError, match=r"node\.yaml: navigation\.geometry\.min_rows: "):
        load_yaml(NodeConfig, node)


def test_exception_missing_required_key_is_named() -> None:
    with pytest.raises(ConfigError, match=r"data\[0\]: missing key\(s\) \['kind'\]"):
        from_dict(TrainConfig, {"data": [{"root": "images"}]})


def test_checks_leave_values_as_given() -> None:
    cfg = ControllerConfig(speed_m_s=1, max_lateral_m_s=0.25)
    assert type(cfg.speed_m_s) is int and cfg.max_lateral_m_s == 0.25
    assert dataclasses.replace(NavigationConfig(), controller=cfg).controller is cfg


def test_exception_replace_is_checked_too() -> None:
    with pytest.raises(ConfigError, match="^speed_m_s: "):
        dataclasses.replace(ControllerConfig(), speed_m_s=0.0)


def test_a_config_error_crosses_process_boundaries_with_its_message() -> None:
    err = ConfigError("expected a finite number > 0, got 0", path="speed_m_s").within("controller")
    again = pickle.loads(pickle.dumps(err))
    assert isinstance(again, ConfigError) and str(again) == str(err)
