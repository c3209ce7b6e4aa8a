"""Configuration nodes as plain dicts: every builder takes a Hydra node or a plain dict."""

from __future__ import annotations

from typing import Any


def _plain(node: Any) -> dict:
    if node is None:
        return {}
    try:
        from omegaconf import OmegaConf

        if OmegaConf.is_config(node):
            return OmegaConf.to_container(node, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return dict(node)
