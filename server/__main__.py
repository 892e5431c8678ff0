"""``python -m server``: the real-time simulation backend, served over Zenoh.

Examples::

    python -m server                       # real time, listening on tcp/127.0.0.1:7447
    python -m server --port 7500 --speed 2 # twice real time on another loopback port
    python -m server --free-run            # as fast as possible (tests)
    python -m server --record session.jsonl
    python -m server --record session.mcap  # MCAP with Foxglove's schemas (docs/recording.md)
    python -m server --foxglove-port 8765   # live view for Foxglove on ws://127.0.0.1:8765
    python -m server --heading-sensing     # 5-DOF localizer: closed-loop heading
    python -m server --replay session.jsonl   # or session.mcap
    python -m server --zenoh-config deploy.json5   # TLS, user/password, access control...
    python -m server --no-camera           # without the capsule camera's process
    python -m server --arm panda           # another arm of example-robot-data
    python -m server --arm-urdf my_arm.urdf --arm-tip flange   # any arm from its URDF

The capsule camera (``server/camera_node.py``) runs as a child process, connected to this
backend like a console; it stops with the backend.
    python -m server --w-threshold-min 5           # clients may not set the gate below 5
    python -m server --drill compass --trainee alice   # a training drill, recorded

Exit status: 0 after SIGINT/SIGTERM, 2 for bad arguments or files, 1 when Zenoh cannot start.
"""

from __future__ import annotations

import argparse
import logging
import os
import subprocess
import sys
import threading
from dataclasses import replace

from server.backend import Backend, open_announcing, run_replay
from server.foxglove_io.live import DEFAULT_HOST as DEFAULT_FOXGLOVE_HOST
from server.foxglove_io.mcap_file import is_mcap_path
from server.foxglove_io.setup import open_outputs, open_sink, run_metadata
from server.loop import Pacing
from server.process import configure_logging, stop_on_signals
from server.ratelimit import RateLimits
from server.recorder import Recorder
from server.zenoh_config import DEFAULT_PORT, backend_config, summary
from sim.arm.options import add_arm_arguments, check_arm_arguments, params_from_args
from sim.errors import MagcapError
from sim.gate import GateLimits
from sim.plant.fields import FieldModel
from sim.scene import Scene
from sim.training.drills import DrillName, drill_spec
from sim.training.records import check_trainee, default_db_path

log = logging.getLogger("server")

GIL_SWITCH_INTERVAL_S = 0.0005
"""Python's thread switch interval [s] (default 5 ms): a Zenoh callback waiting for the GIL
while the loop computes would add up to that to a command's round trip."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m server", description=__doc__.split("\n")[0])
    net = parser.add_argument_group("network")
    net.add_argument(
        "--zenoh-config", metavar="FILE", help="JSON5 Zenoh config (replaces --port's default)"
    )
    net.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help="listen on tcp/127.0.0.1:PORT (7447)"
    )
    run = parser.add_argument_group("timing")
    run.add_argument(
        "--speed", type=float, default=1.0, help="simulated seconds per wall second (1)"
    )
    run.add_argument("--free-run", action="store_true", help="as fast as possible (for tests)")
    run.add_argument(
        "--state-hz",
        type=float,
        default=Pacing.state_hz,
        help=f"state samples per wall-clock second ({Pacing.state_hz:g})",
    )
    sim = parser.add_argument_group("simulation")
    sim.add_argument("--seed", type=int, default=0, help="seed of every random stream (0)")
    sim.add_argument(
        "--scene",
        choices=[s.value for s in Scene],
        help="where the capsule swims: the stomach phantom or the paper's tank (tank, or the "
        "drill's)",
    )
    sim.add_argument(
        "--field", choices=[m.value for m in FieldModel], help="truth field model (sim's default)"
    )
    sim.add_argument("--localization-hz", type=float, help="localization rate [Hz] (90)")
    sim.add_argument("--noise-std-m", type=float, help="localization noise per axis [m] (0.0005)")
    sim.add_argument(
        "--heading-sensing",
        action="store_true",
        help="5-DOF localizer: measure heading too and close the heading loop on it",
    )
    sim.add_argument(
        "--heading-noise-std-rad",
        type=float,
        help="heading measurement noise per axis [rad] (0.01745 = 1°; 0 to 0.5236)",
    )
    sim.add_argument(
        "--outage",
        action="append",
        type=_window,
        default=[],
        metavar="START:END",
        help="a localization outage over simulated seconds [START, END) (repeatable)",
    )
    add_arm_arguments(parser)
    gate = parser.add_argument_group("gate")
    gate.add_argument(
        "--w-threshold-min",
        type=float,
        default=GateLimits.w_threshold_min,
        metavar="X",
        help=f"the lowest w threshold a client may set ({GateLimits.w_threshold_min:g}; > 0)",
    )
    gate.add_argument(
        "--allow-gate-off",
        action="store_true",
        help="let clients set the threshold to 0 (the gate off); never from a client",
    )
    gate.add_argument(
        "--w-threshold",
        type=float,
        default=GateLimits.w_threshold,
        help=f"the threshold at start ({GateLimits.w_threshold:g})",
    )
    safety = parser.add_argument_group("flood limiter")
    safety.add_argument(
        "--rate-limit", type=float, default=50.0, help="commands/s allowed per client (50)"
    )
    safety.add_argument("--burst", type=float, default=50.0, help="burst per client (50)")
    log_ = parser.add_argument_group("recording")
    log_.add_argument(
        "--record",
        metavar="FILE",
        help="write every state and event (JSON lines); FILE.mcap: an MCAP file with Foxglove's "
        "schemas, the camera and every command received too",
    )
    log_.add_argument(
        "--replay",
        metavar="FILE",
        help="publish a recording (JSON lines or MCAP) again, at its pace",
    )
    log_.add_argument(
        "--replay-now",
        action="store_true",
        help="start the replay at once (default: when a state subscriber is connected)",
    )
    fox = parser.add_argument_group("foxglove")
    fox.add_argument(
        "--foxglove-port",
        type=int,
        metavar="PORT",
        help="serve the recording's channels live to Foxglove (WebSocket) on PORT",
    )
    fox.add_argument(
        "--foxglove-host",
        default=DEFAULT_FOXGLOVE_HOST,
        help=f"address the live Foxglove server binds ({DEFAULT_FOXGLOVE_HOST})",
    )
    train = parser.add_argument_group("training (docs/training.md)")
    train.add_argument(
        "--drill",
        choices=[d.value for d in DrillName],
        help="run a training drill (its scene: the tank for compass, the stomach otherwise); "
        "its clock starts when a client takes the lease; the seed is --seed",
    )
    train.add_argument("--trainee", metavar="ID", help="the trainee's id (with --drill)")
    train.add_argument(
        "--training-db",
        metavar="FILE",
        help=f"the trainee records (SQLite), of --drill's attempt and those clients start "
        f"(magcap/cmd/drill); default {default_db_path()}",
    )
    cam = parser.add_argument_group("camera")
    cam.add_argument("--no-camera", action="store_true", help="do not start the camera process")
    cam.add_argument("--camera-hz", type=float, default=12.0, help="camera frames per second (12)")
    cam.add_argument(
        "--camera-scene",
        choices=[s.value for s in Scene],
        help="what the camera sees (default: the simulation's scene)",
    )
    cam.add_argument(
        "--camera-zenoh-config",
        metavar="FILE",
        help="the camera process's own client config (like a console's); required with "
        "--zenoh-config, whose file is the backend's (its listen endpoints, its credentials)",
    )
    parser.add_argument("--log-level", default="INFO", help="logging level (INFO)")
    args = parser.parse_args(argv)
    check_arm_arguments(parser, args)
    if args.record and args.replay:
        parser.error("--record and --replay exclude each other")
    _check_drill(parser, args)
    if args.foxglove_port is not None and args.replay:
        parser.error("--foxglove-port serves a live run: open a recording in Foxglove instead")
    if args.foxglove_port is not None and not 0 <= args.foxglove_port <= 65535:
        parser.error("--foxglove-port must be in [0, 65535]")
    if not args.speed > 0:
        parser.error("--speed must be > 0")
    if not 0 < args.state_hz < float("inf"):
        parser.error("--state-hz must be > 0")
    if not (args.w_threshold_min > 0 or args.allow_gate_off):
        parser.error("--w-threshold-min must be > 0 (a threshold of 0 takes --allow-gate-off)")
    if not 0 <= args.w_threshold_min <= args.w_threshold:
        parser.error("--w-threshold must lie at or above --w-threshold-min")
    return args


def _check_drill(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """The drill's options together, its scene, a valid trainee id; ``args.scene`` set."""
    if args.drill is None:
        if args.trainee is not None:
            parser.error("--trainee goes with --drill")
        args.scene = args.scene or Scene.TANK.value
        return
    if args.replay:
        parser.error("--drill runs a live simulation: not with --replay")
    scene = drill_spec(args.drill).scene
    if args.scene is not None and args.scene != scene:
        parser.error(f"the {args.drill} drill runs in the {scene}, not --scene {args.scene}")
    args.scene = scene.value
    if args.trainee is None:
        parser.error("--drill needs --trainee ID")
    try:
        check_trainee(args.trainee)
    except MagcapError as error:
        parser.error(f"--trainee: {error}")


def _window(text: str) -> tuple[float, float]:
    """``START:END`` [s] as a pair of floats (argparse type)."""
    try:
        start, end = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:END in seconds, got {text!r}") from None
    return start, end


def _arm(args: argparse.Namespace):
    """The arm the options chose, built (its URDF read, placed over the patient): a bad URDF,
    tip or an arm that cannot reach the hover raises :class:`sim.errors.ArmModelError`."""
    from sim.arm.model import ArmMagnet

    return ArmMagnet(params_from_args(args))


def _simulation(args: argparse.Namespace, arm):
    # Imported here: loading the arm model and the physics takes a second; --help should not.
    from sim.simulation import Simulation, SimulationConfig
    from sim.warmup import warm_up

    # The plant sees the moving magnet at least as often as state samples it (at speed 1 the
    # two coincide), so that each sample's magnet pose is the one the plant feels then.
    magnet_hz = max(SimulationConfig.magnet_update_hz, args.state_hz / args.speed)
    floor = 0.0 if args.allow_gate_off else args.w_threshold_min
    gate = replace(GateLimits(), w_threshold=args.w_threshold, w_threshold_min=floor)
    config = SimulationConfig(
        seed=args.seed, magnet_update_hz=magnet_hz, scene=Scene(args.scene), gate=gate
    )
    if args.field:
        config = replace(config, field_model=FieldModel(args.field))
    sensor = {}
    if args.localization_hz is not None:
        sensor["rate_hz"] = args.localization_hz
    if args.noise_std_m is not None:
        sensor["noise_std_m"] = args.noise_std_m
    if args.outage:
        sensor["outages"] = tuple(args.outage)
    if args.heading_sensing:
        sensor["heading_sensing"] = True
    if args.heading_noise_std_rad is not None:
        sensor["heading_noise_std_rad"] = args.heading_noise_std_rad
    if sensor:
        config = replace(config, sensor=replace(config.sensor, **sensor))
    sim = Simulation(params_from_args(args), config=config, arm=arm)
    # Compile or load the numba kernels now, not in the first ticks of the real-time loop.
    log.info("compiled kernels ready in %.1f s", warm_up(sim.params, sim.arm))
    return sim


def _drills(args: argparse.Namespace, sim):
    """The backend's drills: ``--drill``'s (its records file opened), then those clients
    start; the records in ``--training-db``."""
    from server.drill_control import DrillControl
    from server.drill_runner import DrillRunner

    path = args.training_db or default_db_path()
    settings = {"speed": None if args.free_run else args.speed, "free_run": args.free_run}
    recording = None if args.record is None else os.path.abspath(args.record)
    runner = None
    if args.drill is not None:
        runner = DrillRunner(
            sim, args.drill, args.trainee, args.seed, path, settings=settings, recording=recording
        )
        log.info("drill %s for trainee %r: records in %s", args.drill, args.trainee, path)
    return DrillControl(sim, path, runner=runner, settings=settings, recording=recording)


def _camera_scene(args: argparse.Namespace) -> str:
    """What the camera sees (and the Foxglove scene draws)."""
    return args.camera_scene or str(getattr(args, "scene", None) or "tank")


def _open_recordings(args: argparse.Namespace, argv: list[str] | None) -> tuple[list, list]:
    """The JSON-lines recorder (a list of sinks) and the Foxglove outputs (MCAP file, live
    server), opened from the options.

    Raises:
        RecordingError, FoxgloveServerError: A file cannot be written, a port is taken.
    """
    sinks: list = []
    mcap = args.record is not None and is_mcap_path(args.record)
    if args.record is not None and not mcap:
        sinks.append(Recorder(args.record))
    if not mcap and args.foxglove_port is None:
        return sinks, []
    settings = {k: v for k, v in vars(args).items() if k not in ("log_level",)}
    settings["argv"] = sys.argv[1:] if argv is None else argv
    try:
        outputs = open_outputs(
            record=args.record if mcap else None,
            port=args.foxglove_port,
            host=args.foxglove_host,
            metadata=run_metadata(settings),
        )
    except BaseException:
        _close_all(sinks, [])
        raise
    return sinks, outputs


def _close_all(sinks: list, outputs: list) -> None:
    for item in [*sinks, *outputs]:
        try:
            item.close()
        except Exception:
            log.warning("closing a recording failed", exc_info=True)


def start_camera(args: argparse.Namespace) -> subprocess.Popen | None:
    """The camera node as a child process connected to this backend (None with --no-camera)."""
    if args.no_camera or args.replay:
        return None
    if args.zenoh_config and not args.camera_zenoh_config:
        log.warning(
            "camera not started: with --zenoh-config, give the camera its own client config "
            "(--camera-zenoh-config FILE, like a console's; its account needs magcap/node/*)"
        )
        return None
    cmd = [sys.executable, "-m", "server.camera_node", "--parent-pid", str(os.getpid())]
    cmd += ["--rate-hz", str(args.camera_hz), "--log-level", args.log_level]
    cmd += ["--scene", _camera_scene(args)]
    if args.camera_zenoh_config:
        cmd += ["--zenoh-config", args.camera_zenoh_config]
    else:
        cmd += ["--port", str(args.port)]
    log.info("starting the camera process")
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL)


def stop_camera(proc: subprocess.Popen | None) -> None:
    """Terminate the camera process and wait for it."""
    if proc is None or proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    configure_logging(args.log_level)
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    backend: Backend | None = None

    def stop_backend() -> None:
        if backend is not None:
            backend.stop()

    stop = stop_on_signals(stop_backend)
    try:
        config = backend_config(args.port, args.zenoh_config)
        log.info("zenoh: %s", summary(config))
        if args.replay:
            run_replay(
                args.replay, config, args.speed, stop, wait_for_subscriber=not args.replay_now
            )
            return 0
        pacing = Pacing(speed=args.speed, free_run=args.free_run, state_hz=args.state_hz)
        limits = RateLimits(rate_hz=args.rate_limit, burst=args.burst)
        # Before the slow start: a bad path, arm or a taken port is said at once.
        arm = _arm(args)
        sinks, outputs = _open_recordings(args, argv)
    except MagcapError as error:
        log.error("%s", error)
        return 2
    try:
        # Consoles see "starting" during the slow part (the kernels' first compilation).
        session, starting = open_announcing(config)
    except Exception as error:  # zenoh.ZError: the port is taken, a TLS file is missing...
        log.error("cannot start Zenoh: %s", error)
        _close_all(sinks, outputs)
        return 1
    try:
        sim = _simulation(args, arm)
        if outputs:
            sinks.append(open_sink(sim, outputs, camera_scene=_camera_scene(args)))
            outputs = []  # the sink closes them now
        drills = _drills(args, sim)
        backend = Backend(
            sim, session, pacing, limits=limits, sinks=sinks, starting=starting, drills=drills
        )
    except MagcapError as error:
        log.error("%s", error)
        session.close()
        _close_all(sinks, outputs)
        return 2
    except BaseException:
        session.close()
        _close_all(sinks, outputs)
        raise
    camera: list[subprocess.Popen | None] = [None]

    def camera_when_running() -> None:
        # After the loop's first sample: the child's start-up (imports, the mesh, Embree) then
        # does not compete with the backend's own.
        while not stop.is_set() and backend.loop.stats.published == 0:
            stop.wait(0.05)
        if not stop.is_set():
            camera[0] = start_camera(args)

    starter = threading.Thread(target=camera_when_running, name="camera-start", daemon=True)
    starter.start()
    try:
        if not stop.is_set():
            backend.run()
    finally:
        stop.set()
        starter.join(timeout=2.0)
        stop_camera(camera[0])
        backend.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
