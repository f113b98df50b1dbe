"""``brian train ...``: off-line (stage-1) training of the behaviour policy, and its data tools.

- ``brian train``: train MAXQ-Q on the simulated person (and flat Q-learning for comparison),
  with a progress bar; writes the policy, a learning-curve CSV and the Figure-5 PNG into
  ``--out`` (default ``<data_dir>/training/``).
- ``brian train fit-user-model LOG.jsonl --out FILE``: re-estimate the bi-gram user model from
  recorded interactions (JSON lines ``{"robot": <kind>, "person": <action>}``).
- ``brian train simulate-log OUT.jsonl``: such a log, from the simulated person (to try the
  fitter, or to compare a fit with the model that made the data).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

app = typer.Typer(add_completion=False, help="Off-line (stage-1) training of the behaviour policy.")
_out = Console()
_err = Console(stderr=True, soft_wrap=True)


def _fail(message: str, code: int = 2) -> typer.Exit:
    _err.print(f"[red]error:[/red] {message}")
    return typer.Exit(code)


def _default_out() -> Path:
    from common.config import ServiceConfig

    return ServiceConfig().common.data_dir / "training"


@app.callback(invoke_without_command=True)
def train(
    ctx: typer.Context,
    out: Annotated[Optional[Path], typer.Option(help="Output directory (default: <data_dir>/training)")] = None,
    seeds: Annotated[int, typer.Option(min=1, help="Training seeds (the curves' spread); the policy is the first's")] = 3,
    seed: Annotated[int, typer.Option(help="First training seed")] = 0,
    episodes: Annotated[int, typer.Option(min=1, help="MAXQ-Q training episodes (games) per seed")] = 2000,
    flat_episodes: Annotated[int, typer.Option(min=0, help="Flat Q-learning episodes per seed (0: no comparison)")] = 15000,
    eval_games: Annotated[int, typer.Option(min=1, help="Games per greedy evaluation")] = 20,
    eval_points: Annotated[int, typer.Option(min=2, help="Evaluations along each run")] = 30,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON")] = False,
) -> None:
    """Stage-1 training on the simulated person: the policy, a learning-curve CSV and Figure 5 (PNG)."""
    if ctx.invoked_subcommand is not None:
        return
    from services.deliberation.training import TrainOptions, train_stage1

    options = TrainOptions(
        out_dir=out or _default_out(),
        seeds=tuple(range(seed, seed + seeds)),
        maxq_episodes=episodes,
        flat_episodes=flat_episodes,
        maxq_eval_every=max(1, episodes // eval_points),
        flat_eval_every=max(1, flat_episodes // eval_points),
        eval_games=eval_games,
    )
    columns = (SpinnerColumn(), TextColumn("{task.description:<26}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("eval return {task.fields[ret]:>7}"), TimeElapsedColumn(), TimeRemainingColumn())
    total = seeds * (episodes + flat_episodes)
    with Progress(*columns, console=_err, transient=False, disable=as_json) as progress:
        overall = progress.add_task("all runs", total=total, ret="")
        current: dict[str, int] = {}

        def on_start(label: str, n: int) -> None:
            if "task" in current:
                progress.update(current["task"], visible=False)
            current["task"] = progress.add_task(label, total=n, ret="")

        def on_episode(done: int, latest: float | None) -> None:
            fields = {} if latest is None else {"ret": f"{latest:.1f}"}
            progress.update(current["task"], completed=done, **fields)
            progress.advance(overall)
            if latest is not None:
                progress.update(overall, ret=f"{latest:.1f}")

        result = train_stage1(options, on_start=on_start, on_episode=on_episode)
    summary = result.summary()
    if as_json:
        print(json.dumps({"policy": str(result.policy), "csv": str(result.csv), "plot": str(result.plot),
                          "rule_return": result.rule.mean_return, "seconds": round(result.seconds, 1),
                          **summary}))
        return
    table = Table("learner", "episodes to converge", "final return", "table entries", "training steps/s",
                  title=f"stage 1 on {len(options.seeds)} seed(s); rule policy: {result.rule.mean_return:.1f}")
    for algorithm, row in summary.items():
        conv = row["episodes_to_converge"]
        table.add_row(algorithm, "not converged" if conv is None else f"{conv:g}", f"{row['final_return']:.1f}",
                      f"{row['table_entries']:.0f}", f"{row['steps_per_s']:.0f}")
    _out.print(table)
    _out.print(f"policy  {result.policy}\ncurves  {result.csv}\nplot    {result.plot}\n"
               f"({result.seconds:.0f} s)")


@app.command("fit-user-model")
def fit_user_model(
    log: Annotated[Path, typer.Argument(exists=True, dir_okay=False, readable=True,
                                        help="Interaction log: JSON lines {\"robot\": kind, \"person\": action}")],
    out: Annotated[Path, typer.Option(help="The fitted user-model file to write")],
    prior: Annotated[Optional[Path], typer.Option(exists=True, dir_okay=False, readable=True,
                                                  help="Model whose other parameters (and rows without data) "
                                                       "are kept (default: the shipped one)")] = None,
    smoothing: Annotated[float, typer.Option(min=0.0, help="Additive smoothing per cell")] = 1.0,
) -> None:
    """Re-estimate the bi-gram P(person's action | robot's last action kind) from a recorded log."""
    from services.deliberation.task.models import fit_bigram, load_user_model, read_interaction_log, write_user_model

    try:
        base = load_user_model(prior) if prior else load_user_model()
        pairs = read_interaction_log(log)
        table = fit_bigram(pairs, prior=base, smoothing=smoothing)
        write_user_model(base, table, out)
    except ValueError as exc:
        raise _fail(str(exc)) from None
    except OSError as exc:
        raise _fail(f"{exc.filename}: {exc.strerror}") from None
    counts: dict[str, int] = {}
    for kind, _ in pairs:
        counts[kind] = counts.get(kind, 0) + 1
    shown = Table("robot action kind", "records", *table[next(iter(table))].keys(), title=f"fitted from {log}")
    for kind, row in table.items():
        shown.add_row(kind, str(counts.get(kind, 0)) + ("" if counts.get(kind) else " (prior)"),
                      *(f"{p:.3f}" for p in row.values()))
    _out.print(shown)
    _out.print(f"wrote {out}")


@app.command("simulate-log")
def simulate_log(
    out: Annotated[Path, typer.Argument(help="The JSON-lines log to write")],
    games: Annotated[int, typer.Option(min=1, help="Games to simulate")] = 50,
    seed: Annotated[int, typer.Option(help="Seed of the first game")] = 0,
    user_model: Annotated[Optional[Path], typer.Option(help="User-model file (default: the shipped one)")] = None,
) -> None:
    """Write an interaction log of the simulated person playing with a random robot."""
    from services.deliberation.task.models import load_user_model
    from services.deliberation.training import simulate_interaction_log

    try:
        model = load_user_model(user_model) if user_model else None
    except ValueError as exc:
        raise _fail(str(exc)) from None
    n = simulate_interaction_log(out, games=games, seed=seed, user_model=model)
    _out.print(f"wrote {n} interactions of {games} games to {out}")
