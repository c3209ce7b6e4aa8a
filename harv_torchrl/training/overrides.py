"""Checks of Hydra group overrides before composition, for one-line errors.

``net=400x300`` (any WIDTHxWIDTH... spec) is accepted by generating ``net/400x300.yaml`` in a
config directory added to Hydra's search path, so it works in sweeps and with every launcher.
"""

from __future__ import annotations

from pathlib import Path

from .builders import NET_SPEC

GROUPS: tuple[str, ...] = ("env", "reward", "net", "algo", "logger")


def options(conf_dir: Path, group: str) -> list[str]:
    return sorted(p.stem for p in (conf_dir / group).glob("*.yaml"))


def preprocess(argv: list[str], conf_dir: Path, generated_dir: Path) -> list[str]:
    """Validate ``group=a,b`` overrides; return argv with a search-path override if needed.

    Raises ``ValueError`` with a one-line message naming the bad value and the valid options.
    """
    out, generated = [], False
    for arg in argv:
        key, sep, value = arg.partition("=")
        group = key.lstrip("+~")
        if not sep or group not in GROUPS:
            out.append(arg)
            continue
        valid = options(conf_dir, group)
        for choice in value.split(","):
            if choice in valid:
                continue
            if group == "net" and NET_SPEC.match(choice):
                widths = ", ".join(choice.split("x"))
                path = generated_dir / "net" / f"{choice}.yaml"
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(
                    f"# generated from net={choice}\nhidden: [{widths}]\n"
                    "activation: tanh\ninit_log_std: -0.5\nscale_lb: 1.0e-4\n"
                    "loc_bound: null\n"
                )
                generated = True
                continue
            extra = " or a WIDTHxWIDTH... spec such as 400x300" if group == "net" else ""
            raise ValueError(
                f"unknown {group} {choice!r}; valid options: {', '.join(valid)}{extra}"
            )
        out.append(arg)
    if generated:
        out.append(f"hydra.searchpath=[file://{generated_dir.resolve()}]")
    return out
