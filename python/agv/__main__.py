"""`python -m agv`: the robot loop that carries out delivery jobs (sim by default, or a JETANK).

With no arguments it starts the simulated cell, the camera server and the edge server on
loopback ports, runs 4 jobs (one to each destination), prints a table and writes a report.
With --dashboard it also serves the operator's page on 127.0.0.1 (see agv.dashboard.live):
the run waits for Start (--dashboard-start: at once), the sim runs at --dashboard-speed x the
wall clock, and the page stays up after the jobs until Ctrl-C (or --dashboard-linger S).
A Stop from the page ends the run with exit code 1, its reason in the table.

Exit codes: 0 every job delivered, 1 a job failed (or the operator stopped the run), 2 nothing
could start (a bad option or configuration value, a missing map, a busy port: one line on
stderr naming the key, the value and what is allowed), 130 on Ctrl-C and 143 on SIGTERM (the
edge server that the run started ends with it, also when this process is killed).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

from agv.config import AgvConfig, ConfigError, apply_overrides, load_config, update_from_dict

# the dedicated options and the configuration keys they set
OPTION_KEYS = {
    "jobs": "--jobs",
    "seed": "--seed",
    "robot": "--robot",
    "edge_url": "--edge",
    "camera_url": "--camera",
    "out_dir": "--out",
    "map_path": "--map",
}


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line on stderr (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        """One line naming the problem, and where the options are listed."""
        self.exit(2, f"{self.prog}: {message} (see --help)\n")


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: unwind like Ctrl-C, so that every started server is stopped."""


def on_sigterm(_signum: int, _frame: FrameType | None) -> None:
    """Unwind the run (a second SIGTERM during the clean-up is ignored)."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Terminated


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    p = OneLineParser(
        prog="python -m agv",
        description=__doc__.splitlines()[0],
        epilog="exit codes: 0 every job delivered, 1 a job failed, 2 nothing could start (one "
        "line on stderr says why), 130 Ctrl-C, 143 SIGTERM",
    )
    p.add_argument("--jobs", type=int, help="delivery jobs to run (default 4)")
    p.add_argument("--seed", type=int, help="seed of the simulated cell and human (default 0)")
    p.add_argument("--realtime", action="store_true", help="sim follows the wall clock")
    p.add_argument("--robot", choices=("sim", "jetank"), help="backend (default sim)")
    p.add_argument("--edge", metavar="URL", help="use this edge server instead of starting one")
    p.add_argument("--camera", metavar="URL", help="remote camera for the started edge server")
    p.add_argument("--config", metavar="FILE", help="YAML or TOML configuration file")
    p.add_argument("--out", metavar="DIR", help="report folder (default agv-report)")
    p.add_argument("--map", metavar="FILE", help="cell map (default: the shipped default map)")
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override one config value, e.g. --set control.kp=1.2 (repeatable)",
    )
    p.add_argument("--verbose", action="store_true", help="log every state change")
    add_vda5050_args(p)
    add_dashboard_args(p)
    return p.parse_args(argv)  # fmt: skip


def add_vda5050_args(p: argparse.ArgumentParser) -> None:
    """The --vda5050 options: serve a master control's orders instead of running jobs."""
    g = p.add_argument_group("VDA 5050 (a master control sends the orders; see docs/fleet.md)")
    g.add_argument(
        "--vda5050",
        metavar="URL",
        help="connect to this MQTT broker (mqtt://HOST:PORT or "
        "mqtts://HOST:PORT) and carry out its orders until Ctrl-C or SIGTERM",
    )
    g.add_argument(
        "--serial",
        metavar="NAME",
        default="agv-1",
        help="this robot's serial number and broker user (default agv-1)",
    )
    g.add_argument("--broker-credentials", metavar="FILE",
                   help="file whose first line is the broker password (default: the "
                   "AGV_MQTT_PASSWORD environment variable)")  # fmt: skip


def vda5050_options(args: argparse.Namespace) -> Any:
    """The VDA 5050 options, checked (ConfigError naming the option); None without --vda5050."""
    if args.vda5050 is None:
        return None
    from agv.wiring.vda5050_run import Vda5050Options

    options = Vda5050Options(args.vda5050, args.serial, args.broker_credentials)
    options.check()
    return options


def add_dashboard_args(p: argparse.ArgumentParser) -> None:
    """The --dashboard options."""
    g = p.add_argument_group("dashboard")
    g.add_argument("--dashboard", action="store_true", help="serve the operator's page")
    g.add_argument(
        "--dashboard-port",
        type=int,
        default=8088,
        metavar="N",
        help="its port on 127.0.0.1 (default 8088; 0: a free one)",
    )
    g.add_argument(
        "--dashboard-start",
        action="store_true",
        help="start the jobs at once instead of waiting for the Start button",
    )
    g.add_argument(
        "--dashboard-linger",
        type=float,
        metavar="S",
        help="serve S seconds after the jobs end (default: until Ctrl-C)",
    )
    g.add_argument(
        "--dashboard-speed",
        type=float,
        default=1.0,
        metavar="X",
        help="sim seconds per wall second with the dashboard (default 1; 0: flat out); "
        "it replaces --realtime",
    )


def dashboard_options(args: argparse.Namespace) -> Any:
    """The DashboardOptions of the command line, or None without --dashboard."""
    if not args.dashboard:
        return None
    from agv.dashboard.live import DashboardOptions

    checks = (
        ("--dashboard-port", args.dashboard_port, 0 <= args.dashboard_port <= 65535, "in 0..65535"),
        ("--dashboard-speed", args.dashboard_speed, 0 <= args.dashboard_speed < math.inf, ">= 0"),
        ("--dashboard-linger", args.dashboard_linger,
         args.dashboard_linger is None or 0 <= args.dashboard_linger < math.inf, ">= 0 (seconds)"),
    )  # fmt: skip
    for option, value, ok, allowed in checks:
        if not ok:
            raise ConfigError(f"{option} {value}: must be {allowed}")
    return DashboardOptions(
        port=args.dashboard_port,
        start_at_once=args.dashboard_start,
        linger_s=args.dashboard_linger,
        speed=args.dashboard_speed,
        config_path=Path(args.config) if args.config else None,
    )


def build_config(args: argparse.Namespace) -> AgvConfig:
    """File, then --set overrides, then the dedicated options (an error names the option)."""
    config = load_config(args.config) if args.config else AgvConfig()
    config = apply_overrides(config, args.set)
    values = {
        "jobs": args.jobs,
        "seed": args.seed,
        "robot": args.robot,
        "edge_url": args.edge,
        "camera_url": args.camera,
        "out_dir": args.out,
        "map_path": args.map,
    }
    if args.realtime:
        values["realtime"] = True
    for key, value in values.items():
        if value is None:
            continue
        try:
            config = update_from_dict(config, {"run": {key: value}})
        except ConfigError as error:
            raise ConfigError(f"{OPTION_KEYS.get(key, '--' + key)} {value}: {error}") from None
    return config


def preflight(config: AgvConfig, dashboard: Any) -> None:
    """What must hold before anything starts: the report folder, the map, the dashboard's
    port, the JETANK's devices (ConfigError naming the option)."""
    from agv.wiring.preflight import (
        check_jetank_devices,
        check_out_dir,
        check_port_free,
        load_run_map,
    )

    if config.run.robot == "jetank":
        check_jetank_devices(config)
    check_out_dir(config.run.out_dir)
    load_run_map(config.run.map_path)
    if dashboard is not None:
        check_port_free(dashboard.port)


def main(argv: list[str] | None = None) -> int:
    """Run the jobs; 0 when all were delivered, 1 when one failed, 2 when nothing could run."""
    args = parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="  %(message)s",
        stream=sys.stdout,
    )
    try:
        config = build_config(args)
        dashboard = dashboard_options(args)
        vda5050 = vda5050_options(args)
        if vda5050 is not None and dashboard is not None:
            raise ConfigError("--vda5050 and --dashboard: choose one (the master shows the fleet)")
        preflight(config, dashboard)
    except ConfigError as error:
        return refuse(str(error))
    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        return run_from_config(config, dashboard, vda5050)
    finally:
        signal.signal(signal.SIGTERM, previous)


def refuse(message: str) -> int:
    """One line on stderr; exit code 2 (nothing could start)."""
    print(f"agv: {' '.join(message.split())}", file=sys.stderr, flush=True)
    return 2


def say(message: str) -> None:
    """Progress on stdout, as it happens."""
    print(message, flush=True)


def run_from_config(config: AgvConfig, dashboard: Any = None, vda5050: Any = None) -> int:
    """Start what is needed, run the jobs, print the table and write the report (with a
    dashboard: serve it, wire it in, and keep serving afterwards)."""
    from agv.hardware.interface import HardwareError
    from agv.wiring.layout import LayoutError
    from agv.wiring.run import out_path, run_jetank, run_sim, sim_config_for
    from agv.wiring.system import StartupError, start_system

    out_dir = out_path(config)
    if dashboard is not None:  # the dashboard paces the sim itself (and holds it at a pause)
        config = dataclasses.replace(config, run=dataclasses.replace(config.run, realtime=False))
    try:
        if config.run.edge_url:
            check_named_edge(config)
        elif config.run.camera_url and config.run.robot == "sim":
            say(
                f"agv: note: the edge server photographs with the camera at "
                f"{config.run.camera_url}, not the simulated one: its answers are about the "
                "cell that camera sees"
            )
        if config.run.robot == "jetank":
            if not config.run.edge_url:
                return refuse("--robot jetank needs --edge URL (the edge server on the network)")
            if vda5050 is not None:
                from agv.wiring.vda5050_run import serve_jetank

                return serve_jetank(config, config.run.edge_url, vda5050, say)
            live = start_live(config, None, config.run.edge_url, dashboard)
            try:  # whatever the run raises, the dashboard stops serving
                outcome = run_jetank(config, config.run.edge_url, say, live and live.attach)
                return finish_live(config, outcome, out_dir, live)
            finally:
                close_live(live)
        else:
            config = sim_config_for(config)
            say(f"agv: starting the simulated cell (seed {config.run.seed}) ...")
            with start_system(
                config.run.map_path or None, config.run.seed, config.sim, out_dir,
                config.run.camera_url, config.run.edge_url,
            ) as system:  # fmt: skip
                say(f"agv: camera server {system.camera_url}, edge server {system.edge_url}")
                assert system.world is not None
                if vda5050 is not None:
                    from agv.wiring.vda5050_run import serve_sim

                    return serve_sim(config, system.world, system.edge_url, vda5050, say)
                live = start_live(config, system.world.cell_map, system.edge_url, dashboard)
                try:  # whatever the run raises, the dashboard stops serving
                    attach = live and live.attach
                    outcome = run_sim(config, system.world, system.edge_url, say, attach)
                    return finish_live(config, outcome, out_dir, live)
                finally:
                    close_live(live)
    except (StartupError, HardwareError, LayoutError) as error:
        return refuse(f"cannot start: {error}")
    except Terminated:
        say("agv: terminated (SIGTERM); the servers it started are stopped")
        return 143
    except KeyboardInterrupt:
        say("agv: interrupted")
        return 130


def check_named_edge(config: AgvConfig) -> None:
    """The edge server named with --edge must assume the map's layout (LayoutError naming
    both values); in the sim, say that its camera is its own, not the simulated one."""
    from agv.wiring.layout import check_edge_layout
    from agv.wiring.preflight import load_run_map

    url = config.run.edge_url
    unchecked = check_edge_layout(url, load_run_map(config.run.map_path))
    if unchecked is not None:
        say(f"agv: note: the cell layout of the edge server at {url} is not checked: {unchecked}")
    if config.run.robot == "sim":
        say(
            f"agv: note: the edge server at {url} photographs with its own camera, not the "
            "simulated one: its answers are about the cell that camera sees"
        )


def start_live(config: AgvConfig, cell_map: Any, edge_url: str, options: Any) -> Any:
    """The dashboard served (its address printed), or None without --dashboard."""
    if options is None:
        return None
    from agv.dashboard.live import LiveDashboard
    from agv.map import default_map_path, load_map

    if cell_map is None:
        cell_map = load_map(config.run.map_path or default_map_path())
    from agv.wiring.system import StartupError

    live = LiveDashboard(config, cell_map, edge_url, options)
    try:
        url = live.start()
    except OSError as error:
        raise StartupError(f"dashboard on 127.0.0.1:{options.port}: {error.strerror}") from error
    waiting = "press Start on the page" if not options.start_at_once else "starting at once"
    say(f"agv: dashboard at {url} ({waiting})")
    return live


def finish_live(config: AgvConfig, outcome: object, out_dir: Path, live: Any) -> int:
    """finish(), then with a dashboard keep serving until Ctrl-C or the linger time."""
    if live is not None:
        live.jobs_over()  # from here on the page refuses commands, while the report is written
    code = finish(config, outcome, out_dir)
    if live is not None:
        live.finished(f"run over: exit code {code}")
        until = "Ctrl-C" if live.options.linger_s is None else f"{live.options.linger_s:g} s"
        say(f"agv: the dashboard stays at {live.server.url} until {until}")
        live.linger()
    return code


def close_live(live: Any) -> None:
    """Stop serving the dashboard (nothing without one)."""
    if live is not None:
        live.close()


def finish(config: AgvConfig, outcome: object, out_dir: Path) -> int:
    """Print the table and the totals, write the report; the exit code says if all delivered."""
    from agv.report import job_table, summary, write_report
    from agv.wiring.run import RunOutcome

    assert isinstance(outcome, RunOutcome)
    loop = outcome.loop_summary()
    totals = summary(outcome.jobs, loop)
    totals["sim_time_s"] = outcome.sim_time_s
    totals["wall_time_s"] = outcome.wall_time_s
    totals["realtime_factor"] = outcome.sim_time_s / max(outcome.wall_time_s, 1e-9)
    say("")
    say(job_table(outcome.jobs))
    say("")
    say(
        f"delivered {totals['delivered']}/{totals['jobs']}; control loop "
        f"{config.control.rate_hz:.0f} Hz, latency p50 {loop['loop_latency_ms_p50']:.2f} ms, p99 "
        f"{loop['loop_latency_ms_p99']:.2f} ms, {loop['loop_missed_deadlines']:.0f} missed "
        f"deadlines; {outcome.sim_time_s:.0f} s simulated in {outcome.wall_time_s:.1f} s "
        f"({totals['realtime_factor']:.0f}x real time)"
    )
    run = {"robot": config.run.robot, "seed": config.run.seed, "jobs": config.run.jobs, **totals}
    files = write_report(
        out_dir, outcome.jobs, outcome.cell_map, run, outcome.runner.log.transitions
    )
    say(f"report: {', '.join(str(f) for f in files)}")
    return 0 if totals["delivered"] == totals["jobs"] and totals["jobs"] > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
