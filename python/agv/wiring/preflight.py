"""Checks of a run's command line that need the file system or the network, made before anything
starts: the report folder, the map, the dashboard's port, the JETANK's buses. Each failure is a
ConfigError naming the option, the value and what is wrong."""

from __future__ import annotations

import errno
import os
import socket
import tempfile
from pathlib import Path

from agv.config import AgvConfig, ConfigError
from agv.map import CellMap, MapError, default_map_path, load_map


def check_out_dir(out_dir: str) -> Path:
    """The report folder, created and written to once; ConfigError naming --out otherwise."""
    path = Path(out_dir)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        reason = error.strerror or str(error)
        raise ConfigError(
            f"--out {out_dir}: cannot write the report there ({reason}); "
            "name a folder that can be created and written"
        ) from None
    return path


def load_run_map(map_path: str) -> CellMap:
    """The run's map (the shipped default when empty); ConfigError naming --map otherwise."""
    try:
        return load_map(map_path or default_map_path())
    except MapError as error:
        problems = "; ".join(p.reason if p.place == "<file>" else str(p) for p in error.problems)
        raise ConfigError(f"--map {map_path}: {problems}") from None


def check_port_free(port: int, option: str = "--dashboard-port") -> None:
    """ConfigError naming the option when 127.0.0.1:port is taken (0: any free one, no check)."""
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds it
        try:
            s.bind(("127.0.0.1", port))
        except OSError as error:
            why = "in use" if error.errno == errno.EADDRINUSE else (error.strerror or str(error))
            raise ConfigError(
                f"{option} {port}: 127.0.0.1:{port} is {why} (another dashboard?); choose "
                f"another port with {option} N, or {option} 0 for a free one"
            ) from None


def check_jetank_devices(config: AgvConfig) -> None:
    """ConfigError unless the JETANK's I2C bus and servo port exist (and --edge is given)."""
    if not config.run.edge_url:
        raise ConfigError("--robot jetank needs --edge URL (the edge server on the network)")
    jetank = config.jetank
    missing = [
        f"{device} ({key})"
        for device, key in (
            (f"/dev/i2c-{jetank.i2c_bus}", f"jetank.i2c_bus={jetank.i2c_bus}"),
            (jetank.servo_port, f"jetank.servo_port={jetank.servo_port}"),
        )
        if not os.path.exists(device)
    ]
    if missing:
        raise ConfigError(
            f"--robot jetank: no {' and no '.join(missing)} on this machine; is this the "
            "JETANK? (--robot sim runs the simulated cell)"
        )
