"""Checks of ``train.py``'s command line before Hydra runs it, for one-line errors.

Group choices are checked against ``conf/<group>/`` (:func:`preprocess`), then the whole line is
composed once (:func:`check_composition`): a misspelt key (``env.num_env=4``, ``sed=1``), a
missing config group option (``hydra/launcher=nope``) or an override that does not parse is
one line naming it and what is allowed, instead of Hydra's multi-line report. The values are
checked later, once, by the schema (:mod:`.schema`), before any work.

``net=400x300`` (any WIDTHxWIDTH... spec that is not a file of ``conf/net/``) is shorthand for
``net.hidden=[400,300]`` on the default net; a sweep ``net=48x24,400x300`` becomes
``net.hidden=[48,24],[400,300]``. Nothing is written to disk, so it works in sweeps and with
every launcher.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

from ..policies.networks import NET_SPEC

GROUPS: tuple[str, ...] = ("env", "reward", "net", "algo", "logger")


def options(conf_dir: Path, group: str) -> list[str]:
    return sorted(p.stem for p in (conf_dir / group).glob("*.yaml"))


def _hidden(spec: str) -> str:
    return "[" + ",".join(spec.split("x")) + "]"


def preprocess(argv: list[str], conf_dir: Path) -> list[str]:
    """Validate ``group=a,b`` overrides and expand ``net=WIDTHxWIDTH`` specs (module
    docstring).

    Raises ``ValueError`` with a one-line message naming the bad value and the valid options.
    """
    out = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        group = key.lstrip("+~")
        if not sep or group not in GROUPS:
            out.append(arg)
            continue
        valid = options(conf_dir, group)
        choices = value.split(",")
        specs = [c for c in choices if c not in valid]
        for choice in specs:
            if group != "net" or not NET_SPEC.match(choice):
                extra = " or a WIDTHxWIDTH... spec such as 400x300" if group == "net" else ""
                raise ValueError(
                    f"unknown {group} {choice!r}; valid options: {', '.join(valid)}{extra}"
                )
        if not specs:
            out.append(arg)
            continue
        named = [c for c in choices if c in valid and not NET_SPEC.match(c)]
        if named:
            raise ValueError(
                f"net={value!r} mixes named nets ({', '.join(named)}) with WIDTHxWIDTH specs; "
                "sweep them in separate runs, or give every net as a spec"
            )
        out.append("net.hidden=" + ",".join(_hidden(c) for c in choices))
    return out


#: ``train.py``/Hydra flags that take the next argument as their value.
_FLAGS_WITH_VALUE = frozenset({"--cfg", "-c", "--package", "-p", "--experimental-rerun"})
#: Flags after which ``train.py`` is not composing its own config (or not running at all):
#: the check is left to Hydra.
_OWN_CONFIG = ("--config-name", "-cn", "--config-path", "-cp", "--config-dir", "-cd")
_NO_RUN = ("--help", "-h", "--hydra-help", "--version", "--shell-completion", "-sc", "--info")


def check_composition(argv: list[str], conf_dir: Path) -> None:
    """Compose ``conf_dir``'s ``config`` with the overrides of ``argv`` (the first value of a
    sweep; an Optuna ``interval(...)`` is left to its sweeper) and raise ``ValueError`` with
    one line for what Hydra would reject: an unknown key (naming the keys allowed there), a
    config group option that does not exist (naming the options), or an override that does
    not parse."""
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser

    if any(a.split("=", 1)[0] in _OWN_CONFIG + _NO_RUN for a in argv):
        return
    args, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a in _FLAGS_WITH_VALUE:
            skip = True
        elif not a.startswith("-"):
            args.append(a)
    parser = OverridesParser.create()
    for a in args:
        try:
            parser.parse_overrides([a])
        except Exception as err:  # OverrideParseException: Hydra's grammar
            raise ValueError(f"cannot parse the override {a!r}: {_first(err)}") from None
    parsed = parser.parse_overrides(args)
    lines = []
    for o in parsed:
        if not o.is_sweep_override():
            lines.append(o.input_line)
            continue
        try:
            lines.append(f"{o.get_key_element()}={next(iter(o.sweep_string_iterator()))}")
        except Exception:  # interval(...): the sweeper's own search space
            continue
    try:
        _compose(compose, initialize_config_dir, conf_dir, lines)
    except Exception as err:
        raise ValueError(_one_line(err, lines, conf_dir)) from None


def _compose(compose, initialize_config_dir, conf_dir: Path, lines: list[str]):
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        return compose(config_name="config", overrides=lines, return_hydra_config=True)


def _first(err: Exception) -> str:
    return (str(err).strip().splitlines() or [type(err).__name__])[0]


def _one_line(err: Exception, lines: list[str], conf_dir: Path) -> str:
    """Hydra's composition error as one line naming the bad key or option."""
    from hydra import compose, initialize_config_dir

    text = str(err)
    if text.startswith("Could not override '"):
        key = text.split("'", 2)[1]
        parent, _, leaf = key.rpartition(".")
        rest = [ln for ln in lines if ln.lstrip("+~").split("=", 1)[0] != key]
        try:
            cfg = _compose(compose, initialize_config_dir, conf_dir, rest)
            node = OmegaConf.select(cfg, parent) if parent else cfg
        except Exception:
            node = None
        where = parent or "the config"
        if OmegaConf.is_dict(node):
            names = sorted(k for k in node.keys() if parent or k != "hydra")
            return f"{key} is not a key of {where}; choose from {', '.join(names)}"
        return f"{key}: {where} has no such key (to add one, use +{key}=...)"
    if "Could not find '" in text:
        missing = text.split("Could not find '", 1)[1].split("'", 1)[0]
        group, _, choice = missing.rpartition("/")
        options = [
            ln.strip()
            for ln in text.split("Available options in", 1)[-1].splitlines()[1:]
            if ln.startswith("\t") and not ln.strip().startswith(("provider=", "Config search"))
        ]
        stop = next((i for i, o in enumerate(options) if "=" in o), len(options))
        valid = f"; valid options: {', '.join(options[:stop])}" if options[:stop] else ""
        return f"unknown {group} {choice!r}{valid}"
    return _first(err)
