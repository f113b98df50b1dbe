"""``brian physio ...``: tools of the physio service.

- ``brian physio scan``: list the Bluetooth LE heart-rate monitors in range.
- ``brian physio fit-arousal LOG... --out FILE``: fit deliberation's ``fitted`` arousal model on
  labelled logs (``python -m benchmarks.physio --arousal-log`` writes them from the simulator).
- ``brian physio record OUT``: run the physio service and record what its pipeline gets and
  publishes (the file ``replay`` plays back).
- ``brian physio replay FILE``: the arousal timeline of a recording, offline; ``--check``
  compares it with the timeline the recording holds.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table

from common.config import ConfigError, load_config

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Tools of the physio service.")
_out = Console()
_err = Console(stderr=True, soft_wrap=True)

ProfileOpt = Annotated[Optional[str], typer.Option("--profile", "-p", help="deploy/<profile>.yaml (default: local)")]


def _fail(message: str, code: int = 2) -> typer.Exit:
    _err.print(f"[red]error:[/red] {message}")
    return typer.Exit(code)


@app.command()
def scan(
    timeout: Annotated[float, typer.Option(help="Scan for this many seconds")] = 10.0,
    adapter: Annotated[Optional[str], typer.Option(help="Bluetooth adapter (Linux), e.g. hci0")] = None,
    name: Annotated[Optional[str], typer.Option(help="Only names containing this")] = None,
    api: Annotated[str, typer.Option(help="BLE stack: bleak, fake, or package.module:factory")] = "bleak",
) -> None:
    """List Bluetooth LE devices that advertise the Heart Rate service (0x180D)."""
    from services.physio.sources.ble import load_api
    from services.physio.sources.ble import scan as ble_scan

    try:
        found = ble_scan(load_api(api, {}), timeout, adapter)
    except ConfigError as exc:
        raise _fail(str(exc)) from None
    except Exception as exc:  # noqa: BLE001 - no adapter, no D-Bus, BlueZ down: say so plainly
        raise _fail(f"scanning failed: {type(exc).__name__}: {exc} (is Bluetooth on, and BlueZ running?)", 1) from None
    if name:
        found = [d for d in found if d.name and name.lower() in d.name.lower()]
    if not found:
        _out.print(f"no heart-rate monitor seen in {timeout:g} s (wear the strap: most only advertise with skin contact)")
        raise typer.Exit(1)
    table = Table("address", "name", "RSSI (dBm)")
    for d in found:
        table.add_row(d.address, d.name or "", "" if d.rssi is None else str(d.rssi))
    _out.print(table)
    typer.echo(f"use it with: BRIAN_PHYSIO__SOURCE=ble BRIAN_PHYSIO__BLE__ADDRESS={found[0].address} brian run physio")


@app.command()
def record(
    out: Annotated[Path, typer.Argument(help="JSON-lines file to write ({time} is replaced by the start time)")],
    source: Annotated[Optional[str], typer.Option(help="Heart-rate source (default: the profile's)")] = None,
    profile: ProfileOpt = None,
) -> None:
    """Run the physio service, recording every pipeline input and output to OUT (Ctrl-C stops)."""
    from common.service import run_service
    from services.physio.service import PhysioService

    # A CLI entry point: the service reads its config (profile + environment) as always.
    os.environ["BRIAN_PHYSIO__RECORD_TO"] = str(out)
    if source:
        os.environ["BRIAN_PHYSIO__SOURCE"] = source
    try:
        code = run_service(PhysioService, profile=profile)
    except ConfigError as exc:
        raise _fail(str(exc)) from None
    raise typer.Exit(code)


@app.command()
def replay(
    file: Annotated[Path, typer.Argument(help="A recording: JSON lines or CSV")],
    fmt: Annotated[str, typer.Option("--format", help="auto, csv or jsonl")] = "auto",
    session: Annotated[int, typer.Option(help="Which session of the file (1-based; -1 = last)")] = 1,
    pipeline: Annotated[str, typer.Option(help="recording: the header's settings; config: the profile's")] = "recording",
    games: Annotated[str, typer.Option(help="recording: the file's game starts (or one at its start); none")] = "recording",
    tail: Annotated[float, typer.Option(help="Seconds of grid after the last row")] = 10.0,
    check: Annotated[bool, typer.Option(help="Compare with the timeline stored in the recording")] = False,
    timeline: Annotated[bool, typer.Option(help="Print every output as CSV")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON")] = False,
    profile: ProfileOpt = None,
) -> None:
    """Run a recording through the pipeline offline and summarise its arousal timeline."""
    from services.physio.config import PhysioConfig
    from services.physio.recording import read_recording
    from services.physio.sources.replay import replay_offline
    from services.physio.timeline import SampleEntry, SensorEntry

    if fmt not in ("auto", "csv", "jsonl") or pipeline not in ("recording", "config") or games not in ("recording", "none"):
        raise _fail("--format is auto/csv/jsonl, --pipeline recording/config, --games recording/none")
    try:
        rec = read_recording(file, fmt, session)  # type: ignore[arg-type]
        cfg = load_config(PhysioConfig, "physio", profile=profile).physio.pipeline
    except ConfigError as exc:
        raise _fail(str(exc)) from None
    if pipeline == "recording" and rec.pipeline is not None:
        cfg = rec.pipeline
    entries = replay_offline(rec, cfg, games="recording" if games == "recording" else "bus", tail_s=tail)

    if timeline:
        typer.echo("t_s,kind,bpm,valid,reason,arousal,delta_bpm,baseline_bpm")
        for e in entries:
            if isinstance(e, SampleEntry):
                typer.echo(f"{e.t_ns / 1e9:.3f},sample,{_num(e.bpm)},{int(e.valid)},{e.reason or ''},{e.arousal},"
                           f"{_num(e.delta_bpm)},{_num(e.baseline_bpm)}")
            else:
                typer.echo(f"{e.t_ns / 1e9:.3f},{e.state},,,,,,{_num(e.baseline_bpm)}")

    samples = [e for e in entries if isinstance(e, SampleEntry)]
    known = [s for s in samples if s.arousal != "unknown"]
    onsets = sum(1 for a, b in zip(samples, samples[1:]) if b.arousal == "high" and a.arousal != "high")
    errors: dict[str, int] = {}
    for err in rec.errors:
        errors[err.reason] = errors.get(err.reason, 0) + 1
    summary = {
        "file": str(file),
        "readings": sum(1 for i in rec.items if i.kind == "reading"),
        "unusable_rows": errors,
        "samples": len(samples),
        "valid_fraction": round(sum(s.valid for s in samples) / len(samples), 4) if samples else 0.0,
        "baselines": [round(e.baseline_bpm, 2) for e in entries
                      if isinstance(e, SensorEntry) and e.state == "baseline_ready" and e.baseline_bpm is not None],
        "high_fraction": round(sum(s.arousal == "high" for s in known) / len(known), 4) if known else None,
        "high_onsets": onsets,
        "sensor_lost": sum(1 for e in entries if isinstance(e, SensorEntry) and e.state == "lost"),
        "sensor_recovered": sum(1 for e in entries if isinstance(e, SensorEntry) and e.state == "recovered"),
    }
    result = 0
    if check:
        if not rec.outputs:
            raise _fail(f"{file} holds no recorded timeline to check against (only record_to files do)")
        n = len(rec.outputs)
        mismatch = next((i for i, (a, b) in enumerate(zip(entries, rec.outputs)) if a != b), None)
        if mismatch is None and len(entries) < n:
            mismatch = len(entries)
        summary["check"] = "identical" if mismatch is None else f"differs at entry {mismatch}"
        summary["checked_entries"] = n
        if mismatch is not None:
            result = 1
            got = entries[mismatch] if mismatch < len(entries) else "(nothing)"
            _err.print(f"[red]timeline differs[/red] at entry {mismatch}: recorded {rec.outputs[mismatch]}, "
                       f"replayed {got}")
    for err in rec.errors[:5]:
        _err.print(f"[yellow]{file}:{err.line}[/yellow] {err.reason}: {err.message}")
    if as_json:
        typer.echo(json.dumps(summary))
    elif not timeline:
        table = Table("", "")
        for k, v in summary.items():
            table.add_row(k, str(v))
        _out.print(table)
    raise typer.Exit(result)


def _num(v: float | None) -> str:
    return "" if v is None else repr(v)


@app.command("fit-arousal")
def fit_arousal_cmd(
    logs: Annotated[list[Path], typer.Argument(help="Labelled logs (JSON lines: features, label, at)")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Parameter file to write (JSON)")],
    l2: Annotated[float, typer.Option(help="Ridge on the coefficients")] = 1.0,
    thresholds_on: Annotated[str, typer.Option(help="Rows that set the thresholds: both, grid or decisions")] = "both",
    design: Annotated[str, typer.Option(help="The model's inputs: binned (default) or compact")] = "binned",
) -> None:
    """Fit deliberation's "fitted" arousal model (P(high) from heart rate and game context) on
    labelled logs, as "python -m benchmarks.physio --arousal-log" writes them from the
    simulator; on a real robot, the labels are the person's self-reports."""
    from services.deliberation.arousal_fit import fit_arousal, read_log
    from services.deliberation.arousal_model import ArousalModelError, save_params

    if thresholds_on not in ("both", "grid", "decisions") or design not in ("binned", "compact"):
        raise _fail("--thresholds-on is both, grid or decisions; --design binned or compact")
    try:
        rows = [r for log in logs for r in read_log(log)]
        params = fit_arousal(rows, l2=l2, thresholds_on=thresholds_on,  # type: ignore[arg-type]
                             provenance={"logs": [str(p) for p in logs]}, design=design)  # type: ignore[arg-type]
        save_params(params, out)
    except ArousalModelError as exc:
        raise _fail(str(exc)) from None
    except OSError as exc:
        raise _fail(f"{out}: cannot be written: {exc}") from None
    if params.design == "compact":
        table = Table("input", "coefficient")
        for name, c in zip(params.features, params.coef):
            table.add_row(name, f"{c:+.4f}")
        _out.print(table)
    typer.echo(f"{out}: {params.design} design, {len(params.coef)} coefficients, fitted on "
               f"{params.provenance['grid_rows']} grid and {params.provenance['decision_rows']} decision "
               f"rows; thresholds after a match {params.threshold_matched:.2f}, otherwise "
               f"{params.threshold_unmatched:.2f} (use it with deliberation.arousal: {{model: fitted, "
               f"params_file: {out}}})")
