"""`python -m agv.fleet --robots 3 --jobs 9`: a fleet in the simulated cell under a master control.

Starts one simulated cell with the robots (robot 0 at the source, the others at the map's other
dead ends, parking spurs first), the camera server, the edge server, a Mosquitto broker (or the
one named by --broker, every client's password from --broker-credentials or AGV_MQTT_PASSWORD)
and the master control, which asks the edge server for each drop point and sends the robots
VDA 5050 orders. Prints the broker's URL, a line per job as it ends and a table, and writes
report.json and fleet_paths.png in --out. With --dashboard the fleet dashboard is served on
127.0.0.1 while the jobs run.

Exit codes: 0 every job delivered, 1 a job was not, 2 nothing could start (a bad option, a map
with too few dead ends for the robots, an absent broker: one line on stderr).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import NoReturn

from agv.config import AgvConfig
from agv.fleet.cell import FleetSizeError, start_poses
from agv.fleet.report import fleet_report, table, write_fleet_report
from agv.fleet.session import FleetOptions, FleetRun, drive_jobs, fleet_run
from agv.map import CellMap, MapError, default_map_path, load_map, loop_map_path
from agv.sim.remote_render import encode_jpeg
from agv.vda5050.broker import BrokerError
from agv.vda5050.link import BrokerUrl, Credentials, LinkError
from agv.wiring.system import StartupError

MAPS = {"default": default_map_path, "loop": loop_map_path}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    parser = argparse.ArgumentParser(
        prog="python -m agv.fleet", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--robots", type=int, default=3, help="robots in the cell (default 3)")
    parser.add_argument("--jobs", type=int, default=9, help="deliveries to run (default 9)")
    parser.add_argument("--map", default="default", help="default, loop or a map file")
    parser.add_argument("--seed", type=int, default=0, help="drop areas and the sim (default 0)")
    parser.add_argument("--out", default="fleet-report", help="report folder")
    parser.add_argument("--dashboard", action="store_true", help="serve the fleet dashboard")
    parser.add_argument("--dashboard-port", type=int, default=0, help="its port (0: free one)")
    parser.add_argument("--broker", default="", help="mqtt://HOST[:PORT] or mqtts://...")
    parser.add_argument("--broker-credentials", default=None, help="password file (first line)")
    parser.add_argument("--timeout-s", type=float, default=0.0, help="wall seconds (0: auto)")
    return parser.parse_args(argv)


def fail(message: str) -> NoReturn:
    """One line on stderr, exit 2."""
    print(f"agv.fleet: {message}", file=sys.stderr)
    raise SystemExit(2)


def load_cell_map(name: str) -> CellMap:
    """default, loop or a file."""
    try:
        return load_map(MAPS[name]() if name in MAPS else name)
    except (MapError, OSError, ValueError) as err:
        fail(f"--map {name}: {err}")


def options_from(args: argparse.Namespace) -> FleetOptions:
    """Checked options; a bad one ends the program with one line and exit 2."""
    if args.robots < 1:
        fail(f"--robots {args.robots}: at least 1")
    if args.jobs < 1:
        fail(f"--jobs {args.jobs}: at least 1")
    cell_map = load_cell_map(args.map)
    try:
        start_poses(cell_map, args.robots)
    except FleetSizeError as err:
        fail(f"--robots: {err}")
    if args.broker:
        try:
            BrokerUrl.parse(args.broker)
            Credentials.load("master", args.broker_credentials)
        except ValueError as err:
            fail(f"--broker: {err}")
    return FleetOptions(
        args.robots, args.jobs, cell_map, args.seed, Path(args.out), args.broker,
        args.broker_credentials, args.timeout_s,
    )  # fmt: skip


def serve_dashboard(run: FleetRun, port: int) -> object:
    """The fleet dashboard over the running master, each robot's onboard camera in it."""
    from agv.fleet.dashboard import FleetDashboardContext, FleetDashboardServer

    handles = {r.serial: run.world.robot(r.index) for r in run.robots}

    def frames(serial: str) -> bytes | None:
        handle = handles.get(serial)
        return None if handle is None else encode_jpeg(handle.render_onboard(), 80)

    server = FleetDashboardServer(FleetDashboardContext(run.master, frames), port=port)
    run._stops.append(server.stop)
    return server


def log_to(path: Path) -> None:
    """The master's and the agents' decisions, with times, in a file of the report folder."""
    handler = logging.FileHandler(path, mode="w", encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(relativeCreated)9.0f ms %(name)s: %(message)s"))
    handler.setLevel(logging.INFO)
    console = logging.StreamHandler()
    console.setLevel(logging.WARNING)
    console.setFormatter(logging.Formatter("%(name)s: %(message)s"))
    for name in ("agv.fleet", "agv.vda5050"):
        logger = logging.getLogger(name)
        logger.setLevel(logging.INFO)
        logger.propagate = False
        logger.addHandler(handler)
        logger.addHandler(console)


def main(argv: list[str] | None = None) -> int:
    """Run the fleet; the exit code."""
    args = parse_args(argv)
    options = options_from(args)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    progress = print
    try:
        with fleet_run(options, AgvConfig(), lambda m: print(m, flush=True)) as run:
            print(f"broker: {run.broker_url}", flush=True)
            log_to(options.out_dir / "fleet.log")
            if args.dashboard:
                server = serve_dashboard(run, args.dashboard_port)
                print(f"dashboard: {server.url}", flush=True)  # type: ignore[attr-defined]
            done = drive_jobs(run, lambda m: print(m, flush=True))
            report = fleet_report(run)
            json_path, picture = write_fleet_report(run, report)
    except (StartupError, BrokerError, LinkError, OSError) as err:
        fail(str(err).splitlines()[0] if str(err) else type(err).__name__)
    progress(table(report))
    progress(f"report: {json_path}, picture: {picture}")
    delivered = all(j["status"] == "delivered" for j in report["jobs"])
    return 0 if done and delivered else 1


if __name__ == "__main__":
    sys.exit(main())
