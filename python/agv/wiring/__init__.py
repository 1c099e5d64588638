"""The wiring: puts the parts together into a running system; nothing below imports it.

Holds the processes of a run on one machine (`system`: sim world, camera server thread, edge
server process), the assembly of a run (`run`: backend, pipeline, edge client, watchdog, mission
runner), the simulated session (`sim_session`: the simulated human, the ground truth per job)
and a job's report row from what the robot knows (`job_report`).
It may import every other part of agv (map, sim, hardware, runtime, mission, report, camera),
but not the dashboard (which the command line wires in) nor `agv.__main__`.
"""
