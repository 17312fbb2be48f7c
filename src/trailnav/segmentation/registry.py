"""Model registry: ``register_model``, ``create_model``, ``list_models``.

This module does not import torch: the entrypoints live in :mod:`trailnav.segmentation.models`,
which is imported (and so torch with it) the first time a model is listed or created.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, TypeVar

from trailnav.segmentation.errors import ModelError

__all__ = ["create_model", "list_models", "register_model"]

F = TypeVar("F", bound=Callable[..., Any])

_REGISTRY: dict[str, Callable[..., Any]] = {}
_ENTRYPOINT_MODULES = ("trailnav.segmentation.models", "trailnav.segmentation.efficientnet")


def register_model(fn: F) -> F:
    """Register a model entrypoint under its function name (use as a decorator).

    Args:
        fn: a function ``name(num_classes=..., **kwargs) -> torch.nn.Module``.

    Returns:
        ``fn`` unchanged.

    Raises:
        ModelError: when a different function is already registered under that name.
    """
    name = fn.__name__
    if name in _REGISTRY and _REGISTRY[name] is not fn:
        raise ModelError(f"model {name!r} is registered twice")
    _REGISTRY[name] = fn
    return fn


def _load_entrypoints() -> None:
    for module in _ENTRYPOINT_MODULES:
        importlib.import_module(module)


def list_models() -> list[str]:
    """Names of all registered models, sorted.

    Example:
        >>> "erfnet" in list_models()
        True
    """
    _load_entrypoints()
    return sorted(_REGISTRY)


def create_model(name: str, **kwargs: Any) -> Any:
    """Build a registered model by name; the only public constructor.

    Args:
        name: a name from :func:`list_models` (``"erfnet"``, ``"erfnet_pegasus"``, ...).
        **kwargs: passed to the entrypoint (``num_classes``, ``input_size``, block counts...).

    Returns:
        The model (a ``torch.nn.Module``), in training mode.

    Raises:
        ModelError: unknown name (the message lists the valid ones) or invalid arguments.
    """
    _load_entrypoints()
    if name not in _REGISTRY:
        raise ModelError(f"unknown model {name!r}; valid models are {sorted(_REGISTRY)}")
    try:
        return _REGISTRY[name](**kwargs)
    except TypeError as err:
        raise ModelError(f"model {name!r}: invalid arguments {sorted(kwargs)}: {err}") from err
