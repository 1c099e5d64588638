"""`python -m agv --vda5050 URL`: the robot as a VDA 5050 AGV. Instead of running its own jobs it
connects to the broker and carries out the orders a master control sends, until it is stopped
(Ctrl-C or SIGTERM), when it says OFFLINE."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

from agv.config import AgvConfig, ConfigError
from agv.map import CellMap
from agv.mission.job import MissionRunner
from agv.sim.world import SimWorld
from agv.vda5050.agent import Agent
from agv.vda5050.factsheet import VehicleSpec
from agv.vda5050.link import BrokerUrl, Credentials, LinkError
from agv.vda5050.topics import TopicError, check_name, topic
from agv.wiring.run import build_sim_runner, jetank_runner
from agv.wiring.system import StartupError
from agv.wiring.vda5050_vehicle import MissionVehicle


@dataclass(frozen=True)
class Vda5050Options:
    """Where the broker is and who this robot is on it."""

    broker_url: str
    serial: str
    credentials_file: str | None = None

    def check(self) -> None:
        """ConfigError naming the option when the URL or the serial number is not usable."""
        try:
            BrokerUrl.parse(self.broker_url)
        except ValueError as err:
            raise ConfigError(f"--vda5050: {err}") from None
        try:
            check_name("serial number", self.serial)
        except TopicError as err:
            raise ConfigError(f"--serial: {err}") from None
        try:
            self.credentials()
        except ValueError as err:
            raise ConfigError(f"--broker-credentials: {err}") from None

    def credentials(self) -> Credentials:
        """The robot's broker credentials (its serial number and the password)."""
        return Credentials.load(self.serial, self.credentials_file)


def serve_sim(
    config: AgvConfig,
    world: SimWorld,
    edge_url: str,
    options: Vda5050Options,
    progress: Callable[[str], None],
    stop: threading.Event | None = None,
) -> int:
    """Serve orders with the simulated robot until stopped; 0 after an orderly stop."""
    runner = build_sim_runner(config, world, edge_url)
    start = world.cell_map.source
    return serve(runner, world.cell_map, start, config, options, progress, stop)


def serve_jetank(
    config: AgvConfig,
    edge_url: str,
    options: Vda5050Options,
    progress: Callable[[str], None],
    stop: threading.Event | None = None,
) -> int:
    """Serve orders with the JETANK until stopped (it must stand at the source at start)."""
    with jetank_runner(config, edge_url, progress) as runner:
        start = runner.cell_map.source
        return serve(runner, runner.cell_map, start, config, options, progress, stop)


def serve(
    runner: MissionRunner,
    cell_map: CellMap,
    start_node: str,
    config: AgvConfig,
    options: Vda5050Options,
    progress: Callable[[str], None],
    stop: threading.Event | None = None,
) -> int:
    """Connect the runner as a VDA 5050 AGV and serve until stop is set (or Ctrl-C)."""
    vehicle = MissionVehicle(runner, cell_map)
    spec = VehicleSpec(speed_max_m_s=config.control.cruise_speed_mm_s / 1000.0)
    agent = Agent(vehicle, cell_map, options.serial, start_node, spec)
    try:
        agent.connect(options.broker_url, options.credentials())
    except LinkError as err:
        raise StartupError(str(err)) from None
    progress(
        f"agv: VDA 5050 AGV {options.serial} on {options.broker_url}: orders on "
        f"{topic(options.serial, 'order')}, state on {topic(options.serial, 'state')}"
    )
    stop = stop or threading.Event()
    try:
        while not stop.wait(0.2):
            pass
    finally:
        agent.disconnect()
        progress(f"agv: {options.serial} OFFLINE")
    return 0
