"""Checks of Hydra group overrides before composition, for one-line errors.

``net=400x300`` (any WIDTHxWIDTH... spec that is not a file of ``conf/net/``) is shorthand for
``net.hidden=[400,300]`` on the default net; a sweep ``net=48x24,400x300`` becomes
``net.hidden=[48,24],[400,300]``. Nothing is written to disk, so it works in sweeps and with
every launcher.
"""

from __future__ import annotations

from pathlib import Path

from .builders import NET_SPEC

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
