"""``--initial-states FILE``: a user's own set of initial conditions, read as body states for
``harv evaluate`` and ``harv optimal`` (:func:`load_initial_states`) and written from body states
(:func:`save_initial_states`).

A file holds one aircraft a row, the wind-axis columns :data:`STATE_COLUMNS` (heading 0), as
``.csv`` (an optional header), ``.npy`` or ``.pt``.
"""

from __future__ import annotations

from pathlib import Path

import torch

from ..dynamics import wind_to_body
from ..dynamics.frames import flight_outputs
from ..envs.terms import Envelope

#: Columns of an ``--initial-states`` file: wind-axis states, ft/s, rad, rad/s, ft.
STATE_COLUMNS: tuple[str, ...] = ("V", "alpha", "beta", "p", "q", "r", "mu", "gamma", "h")
#: Most rows a file may hold by default (``harv evaluate -n``'s cap).
MAX_ROWS: int = 20_000


def _too_many(p: Path, rows: int, max_rows: int) -> ValueError:
    return ValueError(
        f"--initial-states {str(p)!r} holds {rows:,} rows; at most {max_rows:,} aircraft "
        "(split the file)"
    )


def load_initial_states(path: str | Path, *, max_rows: int = MAX_ROWS) -> torch.Tensor:
    """Body states ``(n, 13)`` float64 from a file of wind-axis rows :data:`STATE_COLUMNS`
    ``[V ft/s, alpha, beta rad, p, q, r rad/s, mu, gamma rad, h ft]`` (heading 0).

    Formats: ``.csv`` (an optional header naming exactly those columns), ``.npy``, ``.pt`` (a
    tensor, read with ``weights_only=True``). Raises ``ValueError`` naming the file and the bad
    column or row: wrong column count, non-finite values, V outside [60, 1,500] ft/s, alpha
    outside the data [-14, 90] deg, altitude outside [0, 60,000] ft, more than ``max_rows``
    rows (counted before the numbers are parsed), a CSV that is not UTF-8 text, a ``.npy`` of
    Python objects or a non-numeric dtype.
    """
    import numpy as np

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"--initial-states {str(p)!r} does not exist")
    suffix = p.suffix.lower()
    try:
        if suffix == ".csv":
            try:
                text = p.read_text(encoding="utf-8")
            except UnicodeDecodeError as err:
                raise ValueError(
                    f"--initial-states {str(p)!r} is not UTF-8 text (byte {err.start}); "
                    "give a CSV of numbers"
                ) from None
            lines = [ln for ln in text.splitlines() if ln.strip()]
            if len(lines) > max_rows + 1:
                raise _too_many(p, len(lines) - 1, max_rows)
            if lines and not _is_number(lines[0].split(",")[0]):
                header = tuple(c.strip() for c in lines[0].split(","))
                if header != STATE_COLUMNS:
                    raise ValueError(
                        f"--initial-states {str(p)!r}: header {list(header)} is not "
                        f"{list(STATE_COLUMNS)}"
                    )
                lines = lines[1:]
            if len(lines) > max_rows:
                raise _too_many(p, len(lines), max_rows)
            rows = []
            for i, ln in enumerate(lines):
                cells = ln.split(",")
                try:
                    rows.append([float(c) for c in cells])
                except ValueError:
                    raise ValueError(
                        f"--initial-states {str(p)!r}: row {i} has a cell that is "
                        f"not a number: {ln!r}"
                    ) from None
                if len(cells) != len(STATE_COLUMNS):
                    raise ValueError(
                        f"--initial-states {str(p)!r}: row {i} has {len(cells)} "
                        f"columns, expected {len(STATE_COLUMNS)} "
                        f"({', '.join(STATE_COLUMNS)})"
                    )
            data = torch.tensor(rows, dtype=torch.float64).reshape(-1, len(STATE_COLUMNS))
        elif suffix == ".npy":
            try:
                arr = np.load(p, allow_pickle=False, mmap_mode="r")
            except ValueError as err:  # object arrays need pickle, which is refused
                raise ValueError(
                    f"--initial-states {str(p)!r} is not a plain numeric array ({err}); "
                    "save it with a float dtype"
                ) from None
            if arr.dtype.kind not in "fiu":
                raise ValueError(
                    f"--initial-states {str(p)!r} has dtype {arr.dtype}, not a number type"
                )
            if arr.ndim >= 1 and arr.shape[0] > max_rows:
                raise _too_many(p, arr.shape[0], max_rows)
            data = torch.from_numpy(np.array(arr, dtype=np.float64))
        elif suffix == ".pt":
            data = torch.load(p, map_location="cpu", weights_only=True, mmap=True)
            if not isinstance(data, torch.Tensor):
                raise ValueError(
                    f"--initial-states {str(p)!r} holds a {type(data).__name__}, not a tensor"
                )
            if data.dim() >= 1 and data.shape[0] > max_rows:
                raise _too_many(p, data.shape[0], max_rows)
            if not (data.is_floating_point() or data.dtype in _INTEGER_DTYPES):
                raise ValueError(
                    f"--initial-states {str(p)!r} has dtype {data.dtype}, not a number type"
                )
            data = data.double()
        else:
            raise ValueError(
                f"--initial-states {str(p)!r}: unknown format {suffix!r}; use .csv, .npy or .pt"
            )
    except ValueError:
        raise
    except Exception as err:  # unreadable file
        raise ValueError(
            f"--initial-states {str(p)!r} could not be read: {type(err).__name__}: {err}"
        ) from None
    if data.dim() != 2 or data.shape[1] != len(STATE_COLUMNS) or data.shape[0] == 0:
        raise ValueError(
            f"--initial-states {str(p)!r}: shape {tuple(data.shape)}, expected "
            f"(n >= 1, {len(STATE_COLUMNS)}) columns {', '.join(STATE_COLUMNS)}"
        )
    if data.shape[0] > max_rows:
        raise _too_many(p, data.shape[0], max_rows)
    env = Envelope()
    checks = (("V", 60.0, 1_500.0), ("alpha", env.alpha_min, env.alpha_max), ("h", 0.0, 60_000.0))
    bad = ~torch.isfinite(data)
    if bad.any():
        i, j = (int(v) for v in bad.nonzero()[0])
        raise ValueError(
            f"--initial-states {str(p)!r}: row {i} column {STATE_COLUMNS[j]} is "
            f"{float(data[i, j])}, not finite"
        )
    for col, lo, hi in checks:
        j = STATE_COLUMNS.index(col)
        out = (data[:, j] < lo) | (data[:, j] > hi)
        if out.any():
            i = int(out.nonzero()[0])
            raise ValueError(
                f"--initial-states {str(p)!r}: row {i} column {col} = "
                f"{float(data[i, j]):g} is outside [{lo:g}, {hi:g}]"
                + (" rad" if col == "alpha" else "")
            )
    xw = torch.cat((data[:, :8], torch.zeros_like(data[:, :1]), data[:, 8:]), -1)
    return wind_to_body(xw)


def save_initial_states(states: torch.Tensor, path: str | Path) -> Path:
    """Write body states ``(n, 13)`` as an ``--initial-states`` file (by suffix: csv/npy/pt)."""
    import numpy as np

    y = flight_outputs(states.double())
    cols = [0, 1, 2, 3, 4, 5, 6, 7, 12]
    data = y[:, cols]
    p = Path(path)
    if p.suffix == ".csv":
        lines = [",".join(STATE_COLUMNS)] + [
            ",".join(repr(float(v)) for v in row) for row in data.tolist()
        ]
        p.write_text("\n".join(lines) + "\n")
    elif p.suffix == ".npy":
        np.save(p, data.numpy())
    elif p.suffix == ".pt":
        torch.save(data, p)
    else:
        raise ValueError(f"unknown initial-states format {p.suffix!r}; use .csv, .npy or .pt")
    return p


_INTEGER_DTYPES = (torch.int8, torch.int16, torch.int32, torch.int64, torch.uint8)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


__all__ = ["MAX_ROWS", "STATE_COLUMNS", "load_initial_states", "save_initial_states"]
