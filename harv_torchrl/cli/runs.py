"""The commands on trained runs: ``harv summarize`` (a multirun's table), ``harv curves``
(training curves side by side), ``harv export`` (a policy as one self-contained file) and
``harv finetune`` (the plant's gradient, line-searched on the env's recoveries)."""

from __future__ import annotations

from ..outputs import check_output_file


def _cmd_summarize(args) -> int:
    from ..training.summarize import collect, write

    rows = collect(args.dir)
    csv_path, md_path, md = write(rows, args.dir)
    print(md, end="")
    print(f"wrote {csv_path} and {md_path}")
    return 0


def _cmd_export(args) -> int:
    from ..training.export import export

    path = export(args.policy, args.format, args.out)
    print(f"wrote {path}")
    return 0


def _cmd_finetune(args) -> int:
    from ..training.finetune import finetune

    hist = finetune(
        args.policy,
        args.out,
        steps=args.steps,
        aircraft=args.aircraft,
        window=args.window,
        dt=args.dt,
        seed=args.seed,
        confirm=not args.no_confirm,
        smoothness=args.smoothness,
        validate=not args.no_validate,
    )
    kept = sum(1 for h in hist if h["kept"])
    print(f"wrote {args.out}/policy.pt ({kept} of {len(hist)} steps kept) and finetune.json")
    return 0


def _cmd_curves(args) -> int:
    from ..training.curves import DEFAULT_TAGS, plot_curves

    runs = {}
    for item in args.runs:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"run {item!r} is not NAME=RUN_DIR")
        runs[name] = path
    tags = (
        tuple(t.strip() for t in args.tags.split(",") if t.strip()) if args.tags else DEFAULT_TAGS
    )
    if not tags:
        raise ValueError(f"--tags {args.tags!r} names no tag; give a comma list of scalar tags")
    check_output_file(args.out)
    png = plot_curves(runs, args.out, tags=tags, title=args.title)
    print(f"wrote {png}")
    return 0


def add_run_parsers(sub) -> None:
    """``harv summarize``, ``harv curves`` and ``harv export`` on the subparsers ``sub``."""
    summ = sub.add_parser("summarize", help="table of a Hydra multirun's runs and metrics")
    summ.add_argument("dir", help="multirun directory (or any folder of run directories)")
    summ.set_defaults(func=_cmd_summarize)

    cur = sub.add_parser("curves", help="training curves of runs side by side (PNG)")
    cur.add_argument("runs", nargs="+", help="NAME=RUN_DIR (its tb/ events)")
    cur.add_argument("--tags", default=None, help="comma list of scalar tags")
    cur.add_argument("--out", default="outputs/curves.png", help="PNG path")
    cur.add_argument("--title", default="", help="figure title")
    cur.set_defaults(func=_cmd_curves)

    exp = sub.add_parser(
        "export",
        help="a trained MLP policy as one torch.export, ONNX or TorchScript "
        "file (raw observation in, surface commands in rad out)",
    )
    exp.add_argument(
        "policy", help="run directory (its best_policy.pt, else policy.pt) or a policy file"
    )
    exp.add_argument(
        "--format",
        default="export",
        help="export (a torch.export program, .pt2; the default), onnx (from that program) or "
        "torchscript (deprecated by torch)",
    )
    exp.add_argument("--out", default=None, help="file (default: policy.pt2 beside the policy)")
    exp.set_defaults(func=_cmd_export)

    ft = sub.add_parser(
        "finetune",
        help="fine-tune a trained MLP policy by the plant's gradient on its training "
        "distribution, each step kept only if the env's recoveries lose less altitude",
    )
    ft.add_argument("policy", help="run directory (its best_policy.pt, else policy.pt) or a file")
    ft.add_argument("--out", required=True, help="directory for policy.pt and finetune.json")
    ft.add_argument("--steps", type=int, default=20, help="gradient steps (default 20)")
    ft.add_argument("--aircraft", type=int, default=64, help="fresh handovers a step")
    ft.add_argument(
        "--window",
        type=int,
        default=0,
        help="control steps differentiated before each recovery (0: the whole flight)",
    )
    ft.add_argument(
        "--dt",
        type=float,
        default=0.02,
        help="the plant's RK4 step, s (default 0.02; the env's is 0.01, and 0.1 misjudges "
        "steps: python -m harv_torchrl.bench.integration_step)",
    )
    ft.add_argument(
        "--smoothness",
        type=float,
        default=0.05,
        help="weight of the surfaces' total variation in the gradient's objective, "
        "1,000 ft a rad (default 0.05; 0: altitude alone)",
    )
    ft.add_argument("--seed", type=int, default=0, help="seed of the handovers")
    ft.add_argument(
        "--no-confirm",
        action="store_true",
        help="keep a step on its own handovers' word, without other handovers confirming it",
    )
    ft.add_argument(
        "--no-validate",
        action="store_true",
        help="keep a step without the source run's validation split agreeing (its "
        "config.yaml's eval.validation)",
    )
    ft.set_defaults(func=_cmd_finetune)
