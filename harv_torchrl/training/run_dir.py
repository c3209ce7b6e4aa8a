"""A training run's directory: checked before any work, locked while a run writes into it, and
never silently reused for another configuration.

- :func:`preflight` (``train.py``, before Hydra composes anything or writes ``.hydra/``): the run
  directory (``hydra.run.dir=...`` or the configured default's fixed prefix; ``hydra.sweep.dir``
  with ``-m``) can be created and written, none of :data:`RUN_FILES` in it is a symbolic link,
  no other process holds its lock, and a finished run there was given the same overrides
  (:func:`check_reused_overrides`, so Hydra does not rewrite a refused run's ``.hydra/``).
- :func:`prepare` (:func:`harv_torchrl.training.run`, before the trainer is built): the same
  checks on the directory Hydra made, the lock (held until the run ends), and the reuse rule: a
  directory whose ``config.yaml`` records a run with another config (plumbing keys
  :data:`PLUMBING` aside) is refused, unless ``resume=`` points at that directory or its
  checkpoint.

Every failure is an :class:`~harv_torchrl.outputs.OutputError` naming the directory: one line,
exit code 2.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from ..outputs import DirLock, OutputError, check_output_dir, refuse_links
from ..policies.checkpoint import BEST_POLICY_NAME, CHECKPOINT_NAME, POLICY_NAME
from .logging import flat_config

#: Files a run writes into its directory (``tb/`` holds TensorBoard's events).
RUN_FILES: tuple[str, ...] = (
    "config.yaml",
    "metrics.json",
    POLICY_NAME,
    BEST_POLICY_NAME,
    "best_metrics.json",
    CHECKPOINT_NAME,
    "eval_figure.png",
    "best_eval_figure.png",
    "tb",
    ".hydra",
    ".hydra/config.yaml",
    ".hydra/hydra.yaml",
    ".hydra/overrides.yaml",
    "train.log",
)
#: Config keys that do not change a run's result (as ``hydra.job.config.override_dirname``).
PLUMBING: frozenset[str] = frozenset({"resume", "progress", "threads"})


def _override(argv: list[str], key: str) -> str | None:
    value = None
    for arg in argv:
        k, sep, v = arg.partition("=")
        if sep and k.lstrip("+") == key:
            value = v
    return value


def _configured(conf_dir: Path, which: str) -> str | None:
    try:
        cfg = yaml.safe_load((conf_dir / "config.yaml").read_text()) or {}
        return str(cfg["hydra"][which]["dir"])
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None


def check_run_dir(run_dir: str | Path, option: str = "hydra.run.dir") -> Path:
    """The directory is creatable and writable and none of :data:`RUN_FILES` is a link."""
    path = check_output_dir(run_dir, option)
    refuse_links(path / name for name in RUN_FILES)
    return path


def preflight(argv: list[str], conf_dir: Path) -> DirLock | None:
    """``train.py``'s check of its output directory before ``main()`` (module docstring);
    returns the lock it took (kept for the process's life) or None for a sweep or a dated
    default directory (checked by its fixed prefix only)."""
    multirun = any(a in ("-m", "--multirun") for a in argv)
    which = "sweep" if multirun else "run"
    option = f"hydra.{which}.dir"
    value = _override(argv, option) or _configured(conf_dir, which)
    if not value:
        return None
    fixed = value.split("${", 1)[0]
    if multirun or fixed != value:  # interpolated (a date, a job number): its fixed prefix
        prefix = fixed if fixed.endswith("/") or not fixed else os.path.dirname(fixed)
        check_output_dir(prefix or ".", option)
        return None
    path = check_run_dir(value, option)
    lock = DirLock(path, "run directory").acquire()
    try:
        check_reused_overrides(argv, path)
    except BaseException:
        lock.release()
        raise
    return lock


def _result_overrides(items) -> list[str]:
    """The overrides that change a run's result: no ``hydra.*``, no :data:`PLUMBING`, no flag."""
    out = []
    for item in items:
        key = str(item).partition("=")[0].lstrip("+~")
        if str(item).startswith("-") or key.startswith("hydra.") or key in PLUMBING:
            continue
        out.append(str(item))
    return sorted(out)


def check_reused_overrides(argv: list[str], run_dir: Path) -> None:
    """Before Hydra rewrites ``.hydra/``: a directory holding a run (``config.yaml``) whose
    ``.hydra/overrides.yaml`` differs from ``argv``'s (plumbing aside) is refused unless
    ``resume=`` points at it (:func:`check_reuse` compares the whole config later)."""
    stored = run_dir / ".hydra" / "overrides.yaml"
    if not (run_dir / "config.yaml").is_file() or not stored.is_file():
        return
    if _resumes(_override(argv, "resume"), run_dir):
        return
    old = _read_yaml(stored)
    if not isinstance(old, list):
        return  # not Hydra's file: the config comparison in prepare() decides
    there, now = _result_overrides(old), _result_overrides(argv)
    if there != now:
        gone = [o for o in there if o not in now]
        new = [o for o in now if o not in there]
        raise OutputError(
            f"run directory {str(run_dir)!r} holds a run with other overrides (only there: "
            f"{' '.join(gone) or 'none'}; only now: {' '.join(new) or 'none'}); use a new "
            f"hydra.run.dir, or resume={str(run_dir)} to continue that run"
        )


def _resumes(resume, run_dir: Path) -> bool:
    """Whether ``resume=`` names ``run_dir`` or its checkpoint."""
    return bool(resume) and (
        _same_place(resume, run_dir) or _same_place(resume, run_dir / CHECKPOINT_NAME)
    )


def _read_yaml(path: Path):
    """``path``'s YAML, or None where it cannot be read or parsed."""
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None


def _same_place(a, b: Path) -> bool:
    try:
        return os.path.realpath(Path(str(a)).expanduser()) == os.path.realpath(b)
    except (TypeError, ValueError):
        return False


def config_diff(old, new) -> list[str]:
    """The keys (``algo.lr``, ...) whose values differ between two configs (nested mappings
    or OmegaConf), present in either, sorted; :data:`PLUMBING` keys do not count, and a key
    absent from one is the same as null there."""
    old_flat, new_flat = flat_config(old), flat_config(new)
    return sorted(
        k
        for k in set(old_flat) | set(new_flat)
        if k.split(".", 1)[0] not in PLUMBING and _unset(old_flat.get(k)) != _unset(new_flat.get(k))
    )


def _unset(value):
    """A key's flat value, with an absent key and a null one the same (a key added later, null
    by default, does not make an older run's config differ)."""
    return None if value in (None, "None") else value


def check_reuse(cfg_yaml: str, resume, run_dir: Path) -> None:
    """Refuse a directory holding a run of another config unless ``resume`` is that run."""
    stored = run_dir / "config.yaml"
    if not stored.is_file():
        return
    if _resumes(resume, run_dir):
        return
    old = _read_yaml(stored)
    if not isinstance(old, dict):
        raise OutputError(
            f"run directory {str(run_dir)!r} holds a config.yaml that is not a run config; "
            "use a new hydra.run.dir"
        )
    new = yaml.safe_load(cfg_yaml) or {}
    keys = config_diff(old, new)
    if keys:
        k = keys[0]
        old_flat, new_flat = flat_config(old), flat_config(new)
        raise OutputError(
            f"run directory {str(run_dir)!r} holds a run with another config ({k}: "
            f"{old_flat.get(k)} there, {new_flat.get(k)} now; {len(keys)} keys differ); "
            f"use a new hydra.run.dir, or resume={str(run_dir)} to continue that run"
        )


def prepare(cfg, run_dir: str | Path) -> DirLock:
    """Check, lock and vet ``run_dir`` for ``cfg`` (module docstring); returns the held lock
    (call ``release()`` when the run ends)."""
    from omegaconf import OmegaConf

    path = check_run_dir(run_dir)
    lock = DirLock(path, "run directory").acquire()
    try:
        check_reuse(OmegaConf.to_yaml(cfg), cfg.get("resume"), path)
    except BaseException:
        lock.release()
        raise
    return lock


__all__ = [
    "PLUMBING",
    "config_diff",
    "RUN_FILES",
    "check_reuse",
    "check_reused_overrides",
    "check_run_dir",
    "preflight",
    "prepare",
]
