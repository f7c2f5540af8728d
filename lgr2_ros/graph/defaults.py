"""Every node's parameter defaults, and the graph-level choices that set the nodes' parameters.

One table for the nodes (each declares exactly its row), ``lgr2 bringup`` (its option
defaults) and launch/lgr2.launch.py (its launch arguments): ``NODE_DEFAULTS``. A launcher
fills a ``GraphChoices`` and ``graph_params`` turns it into each node's parameters, the
lockstep rule included: lockstep runs the controller without a watchdog (nothing moves
without a command anyway) pairing each tick with the subgoal of the same stamp; realtime
keeps the watchdog and answers with the latest subgoal; a lockstep perception node reads every
frame and, with perceived poses, each camera tick waits for its own frame's pose (realtime: the
newest). Pure Python: no rclpy, no torch,
so the launch file can import it under ``ros2 launch``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from lgr2_msgs_py import names
from lgr2_ros.control.servo import COMMAND_INTERFACES
from lgr2_ros.envs.limits import LimitConfig
from lgr2_ros.world import workspace as ws
from lgr2_ros.world.tasks import TASKS as TASK_SPECS

EXECUTORS = ("events", "single_threaded")  # the ``executor`` parameter's choices (nodes/_common.py)
_SPIN: dict[str, Any] = {"executor": EXECUTORS[0]}  # every node that spins (main_of) declares it

# how planner and controller read the state (nodes/_state_inputs.py): the same for both
_STATE_INPUTS: dict[str, Any] = {
    "policy": "expert",
    "poses": "ground_truth",
    "pose_source": "topic",
    "tool_frame": names.TOOL_FRAME,
    "perception_sync": "latest",
    "camera_rate_hz": 0.0,
    "use_fixed_velocity": False,
    "fixed_velocity": 0.0,
}

NODE_DEFAULTS: dict[str, dict[str, Any]] = {
    "sim_bridge": {
        "task": "pick_place",
        "seed": 0,
        "mode": "realtime",
        "rate_hz": 1.0 / ws.CONTROL_DT,
        "camera_rate_hz": 0.0,
        "width": 640,
        "height": 480,
        "cmd_timeout": 0.1,
        "lockstep_resend": 0.5,
        "start_paused": False,
        "stats_period": 1.0,
        "rt_priority": 0,
        "base_frame": names.BASE_FRAME,
        "tool_frame": names.TOOL_FRAME,
        "command_interface": "lgr2",
        "servo_twist_topic": names.SERVO_TWIST,
        "gripper_command_topic": names.GRIPPER_COMMANDS,
        "servo_frame": names.BASE_FRAME,
        "lifecycle": False,
        **_SPIN,
    },
    "perception": {
        "task": "pick_place",
        "extrinsics": [0.0],
        "extrinsics_source": "tf",
        "min_pixels": 12,
        "measure_error": True,
        "report_every": 10,
        "filter": "none",  # docs/perception.md: the tracker's smaller error bought no successes
        "filter_lead": ws.CONTROL_DT,
        "image_reliability": "best_effort",  # a RealSense driver's; lockstep: reliable
        "perception_sync": "latest",  # lockstep: stamp (a pose for every frame)
        **_SPIN,
    },
    "language": {"task": "pick_place", "backend": "rules", **_SPIN},
    "planner": {
        "task": "pick_place",
        "k": 0,
        **_STATE_INPUTS,
        **_SPIN,
    },
    "controller": {
        "task": "pick_place",
        **_STATE_INPUTS,
        "max_speed": LimitConfig.max_speed,
        "max_accel": LimitConfig.max_accel,
        "watchdog_timeout": 0.1,
        "rt_priority": 0,
        "watchdog_period": 0.02,
        "subgoal_sync": "latest",
        "command_interface": "lgr2",
        "servo_twist_topic": names.SERVO_TWIST,
        "gripper_command_topic": names.GRIPPER_COMMANDS,
        "servo_frame": names.BASE_FRAME,
        "lifecycle": False,
        **_SPIN,
    },
    "evaluate": {
        "task": "pick_place",
        "policy": "expert",  # what planner and controller run, for the summary and the bag
        "episodes": 3,
        "seed": 0,
        "bag": "",
        "summary": "",
        "max_ticks": 0,
        "graph_timeout": 60.0,
        "ack_timeout": 30.0,
        "episode_timeout": 120.0,
        "record_images": True,
        "fault_log": "",
    },
}


@dataclass(frozen=True)
class ParamInfo:
    """What ``ros2 param describe`` shows of a parameter: its descriptor, as pure data.

    ``lo``/``hi``: the inclusive range of an integer or floating-point parameter (None: no
    range). ``read_only``: the node reads it once at start-up, so a change needs a restart and
    a set is refused. ``choices``: the text values the node accepts (its additional constraints).
    """

    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = True
    choices: tuple[str, ...] = ()


_INT_MAX = 2**63 - 2  # int64, less one: each reset sets the seed + 1
_TASK = ParamInfo("the task: " + ", ".join(t.name for t in TASK_SPECS.values()), choices=tuple(TASK_SPECS))
_POLICY = ParamInfo("'expert' (the scripted experts) or an exported policy folder for the task")
_POSES_INFO = ParamInfo(
    "where the object poses come from: the simulator's ground truth or the perception node",
    choices=("ground_truth", "perceived"),
)
_RT = ParamInfo("SCHED_FIFO priority of every thread of the process (0: normal scheduling)", 0, 99)
_POSE_SOURCE = ParamInfo(
    "where the gripper pose comes from: topic (/lgr2/ee_pose) or tf (world -> tool_frame from /tf)",
    choices=("topic", "tf"),
)
_TOOL_FRAME = ParamInfo("the gripper's TF frame: the grip point between the fingertips")
_TWIST_TOPIC = ParamInfo(
    "command_interface servo: the geometry_msgs/TwistStamped topic (MoveIt Servo's input)"
)
_GRIPPER_TOPIC = ParamInfo(
    "command_interface servo: the std_msgs/Float64MultiArray gripper topic (a forward_command_controller's)"
)
_SERVO_FRAME = ParamInfo(
    "command_interface servo: the twist's header.frame_id (axes parallel to the world frame)"
)
_PERCEPTION_SYNC = ParamInfo(
    "with perceived poses: latest (the newest joins each tick) or stamp (a tick with a camera frame "
    "waits for the pose of its own stamp; lockstep)",
    choices=("latest", "stamp"),
)
_CAMERA_RATE = ParamInfo(
    "with perception_sync stamp: the bridge's camera_rate_hz, which says which ticks have a frame",
    0.0,
    100.0,
)
_USE_FIXED_VELOCITY = ParamInfo(
    "replace the observation's velocities by fixed_velocity (set it on planner and controller alike)"
)
_FIXED_VELOCITY = ParamInfo("the velocity (m/s) the observation gets with use_fixed_velocity", -10.0, 10.0)
_EXECUTOR = ParamInfo(
    "the process's executor: events (rclpy's EventsExecutor: lower latency) or single_threaded "
    "(rclpy's default)",
    choices=EXECUTORS,
)
_LIFECYCLE = ParamInfo(
    "a managed (lifecycle) node: starts unconfigured, runs only while active (ros2 lifecycle set)"
)

# One ParamInfo per entry of NODE_DEFAULTS (tests/test_graph_defaults.py checks they match).
PARAM_INFO: dict[str, dict[str, ParamInfo]] = {
    "sim_bridge": {
        "task": _TASK,
        "seed": ParamInfo(
            "the seed of the next reset (/lgr2/sim/reset); each reset sets it to its seed + 1",
            0,
            _INT_MAX,
            read_only=False,
        ),
        "mode": ParamInfo(
            "realtime: a wall timer steps at rate_hz; lockstep: one step per command answering the tick",
            choices=("realtime", "lockstep"),
        ),
        "rate_hz": ParamInfo("realtime: state ticks per second (wall clock)", 1.0, 1000.0),
        "camera_rate_hz": ParamInfo("camera frames per second (0: no images)", 0.0, 100.0),
        "width": ParamInfo("camera image width in pixels", 1, 4096),
        "height": ParamInfo("camera image height in pixels", 1, 4096),
        "cmd_timeout": ParamInfo(
            "realtime: seconds without a command before zero motion (gripper held)",
            0.0,
            10.0,
            read_only=False,
        ),
        "lockstep_resend": ParamInfo("lockstep: seconds before an unanswered tick is sent again", 0.01, 60.0),
        "start_paused": ParamInfo("start with physics and ticks paused (/lgr2/sim/pause resumes)"),
        "stats_period": ParamInfo(
            "seconds between 'stats' reports (tick rate, latency) on /lgr2/status", 0.05, 3600.0
        ),
        "rt_priority": _RT,
        "base_frame": ParamInfo("the arm's base frame on /tf_static (its parent: world)"),
        "tool_frame": ParamInfo("the gripper's frame on /tf, child of base_frame, at every tick"),
        "command_interface": ParamInfo(
            "the command it obeys: lgr2 (/lgr2/gripper_cmd) or servo (the twist and gripper topics)",
            choices=COMMAND_INTERFACES,
        ),
        "servo_twist_topic": _TWIST_TOPIC,
        "gripper_command_topic": _GRIPPER_TOPIC,
        "servo_frame": _SERVO_FRAME,
        "lifecycle": _LIFECYCLE,
        "executor": _EXECUTOR,
    },
    "perception": {
        "task": _TASK,
        "extrinsics": ParamInfo("optical frame in the world as [x, y, z, qx, qy, qz, qw]; [0.0]: none"),
        "extrinsics_source": ParamInfo(
            "the camera pose: tf (world -> the image's frame; until known, then /lgr2/camera_pose, "
            "then extrinsics), topic (/lgr2/camera_pose, until then extrinsics) or param (extrinsics)",
            choices=("tf", "topic", "param"),
        ),
        "min_pixels": ParamInfo("fewest segmented pixels that make a detection", 1, 10_000_000),
        "measure_error": ParamInfo("in sim, report the error against the ground-truth poses"),
        "report_every": ParamInfo(
            "frames between error reports on /lgr2/status", 1, 1_000_000, read_only=False
        ),
        "filter": ParamInfo(
            "the block pose: kalman (tracked at every state tick, carried while held) or none (raw)",
            choices=("none", "kalman"),
        ),
        "filter_lead": ParamInfo("with filter kalman: how far ahead (s) each tick's estimate is", 0.0, 1.0),
        "image_reliability": ParamInfo(
            "the image readers' QoS: best_effort (a RealSense driver's stream) or reliable (every frame "
            "of the sim bridge: lockstep)",
            choices=names.IMAGE_RELIABILITIES,
        ),
        "perception_sync": ParamInfo(
            "stamp: a pose stamped with every frame processed (not detected: the episode's newest "
            "pose, held), for consumers that wait for it (lockstep); latest: detections only",
            choices=("latest", "stamp"),
        ),
        "executor": _EXECUTOR,
    },
    "language": {
        "task": _TASK,
        "backend": ParamInfo("translator backend: rules, openai, llama_cpp, ..."),
        "executor": _EXECUTOR,
    },
    "planner": {
        "task": _TASK,
        "k": ParamInfo("ticks between new subgoals (0: the policy's own k, else the task's)", 0, 100_000),
        "policy": _POLICY,
        "poses": _POSES_INFO,
        "pose_source": _POSE_SOURCE,
        "tool_frame": _TOOL_FRAME,
        "perception_sync": _PERCEPTION_SYNC,
        "camera_rate_hz": _CAMERA_RATE,
        "use_fixed_velocity": _USE_FIXED_VELOCITY,
        "fixed_velocity": _FIXED_VELOCITY,
        "executor": _EXECUTOR,
    },
    "controller": {
        "task": _TASK,
        "policy": _POLICY,
        "poses": _POSES_INFO,
        "pose_source": _POSE_SOURCE,
        "tool_frame": _TOOL_FRAME,
        "perception_sync": _PERCEPTION_SYNC,
        "camera_rate_hz": _CAMERA_RATE,
        "max_speed": ParamInfo(
            "speed limit of the commanded gripper velocity in m/s (live: the next tick obeys it)",
            0.001,
            10.0,
            read_only=False,
        ),
        "max_accel": ParamInfo(
            "limit of the change of commanded velocity in m/s^2 (live: the next tick obeys it)",
            0.001,
            1000.0,
            read_only=False,
        ),
        "watchdog_timeout": ParamInfo(
            "seconds without a fresh state or subgoal before zero motion (0: no watchdog; live)",
            0.0,
            10.0,
            read_only=False,
        ),
        "rt_priority": _RT,
        "watchdog_period": ParamInfo("seconds between watchdog checks (wall clock)", 0.001, 1.0),
        "subgoal_sync": ParamInfo(
            "stamp: wait for the subgoal of the tick's stamp (lockstep); latest: the newest subgoal",
            choices=("latest", "stamp"),
        ),
        "use_fixed_velocity": _USE_FIXED_VELOCITY,
        "fixed_velocity": _FIXED_VELOCITY,
        "command_interface": ParamInfo(
            "the arm command: lgr2 (/lgr2/gripper_cmd only) or servo (also a MoveIt Servo twist and a "
            "gripper command)",
            choices=COMMAND_INTERFACES,
        ),
        "servo_twist_topic": _TWIST_TOPIC,
        "gripper_command_topic": _GRIPPER_TOPIC,
        "servo_frame": _SERVO_FRAME,
        "lifecycle": _LIFECYCLE,
        "executor": _EXECUTOR,
    },
    "evaluate": {
        "task": _TASK,
        "policy": ParamInfo("what planner and controller run, for the summary and the bag"),
        "episodes": ParamInfo("episodes to run, then exit", 0, 1_000_000),
        "seed": ParamInfo("the simulator's seed of episode 0 (episode i: seed + i)", 0, _INT_MAX),
        "bag": ParamInfo("the bag directory to record (empty: no bag)"),
        "summary": ParamInfo("where the summary JSON goes (empty: BAG/summary.json)"),
        "max_ticks": ParamInfo("ticks an episode may take (0: k x n of the task)", 0, 100_000_000),
        "graph_timeout": ParamInfo("seconds to wait for the graph to come up", 0.0, 86400.0),
        "ack_timeout": ParamInfo("seconds to wait for the planner to take an instruction", 0.0, 86400.0),
        "episode_timeout": ParamInfo("wall-clock seconds an episode may take", 0.0, 86400.0),
        "record_images": ParamInfo("record the camera topics in the bag"),
        "fault_log": ParamInfo(
            "a file of the supervisor's node deaths and respawns, one JSON line each, followed to "
            "mark faulted episodes (lgr2 bringup: /dev/stdin; empty: none)"
        ),
    },
}


def check_value(node: str, name: str, value: object) -> str | None:
    """Why ``value`` cannot be ``node``'s parameter ``name`` (undeclared, wrong type, out of range),
    or None when it can. The same rules rclpy applies to a declared parameter's descriptor."""
    if name not in NODE_DEFAULTS.get(node, {}):
        return f"{node} has no parameter {name!r}"
    default, info = NODE_DEFAULTS[node][name], PARAM_INFO[node][name]
    kind = type(default)
    if kind is list:
        ok = isinstance(value, list) and all(type(v) is float for v in value) and bool(value)
    else:
        ok = type(value) is kind
    if not ok:
        return f"{node}.{name}: {value!r} is not of type {kind.__name__}"
    if info.lo is not None and not (info.lo <= value <= info.hi):  # type: ignore[operator]
        return f"{node}.{name}: {value!r} is out of range [{info.lo:g}, {info.hi:g}]"
    if info.choices and value not in info.choices:
        return f"{node}.{name}: {value!r} is not one of {', '.join(info.choices)}"
    return None


# What a bringup can run: tasks the graph runs that an instruction can start (the language stage's).
TASKS = tuple(t.name for t in TASK_SPECS.values() if t.on_graph and t.language)
MODES = ("realtime", "lockstep")
POSES = ("ground_truth", "perceived")

# The camera rate the perception node gets when it is started without one (it needs images).
PERCEPTION_CAMERA_RATE_HZ = 5.0

_BRIDGE, _CONTROLLER = NODE_DEFAULTS["sim_bridge"], NODE_DEFAULTS["controller"]


@dataclass(frozen=True)
class GraphChoices:
    """What a launcher decides for the whole graph; each default is the nodes' own.

    ``evaluate``: episodes for the evaluate node (0: no evaluate node; the bridge then runs
    at once instead of waiting paused for the evaluator). ``sim``: a sim_bridge publishes
    /clock and the other nodes use it (false: an arm driver and wall time).
    ``command_interface``: the controller's and the bridge's (given to them only when it is
    not the default, so a parameter file can choose it too).
    ``respawn``, ``respawn_delay``: the launcher starts a node that died again after that many
    seconds (the evaluate node excepted); no node parameter.
    ``lifecycle``: the bridge and the controller start as managed nodes (``lifecycle:=true``,
    given only then) and the launcher drives them to active (configure, then activate).
    ``executor``: every spinning node's (given only when not the default, as command_interface).
    """

    task: str = _BRIDGE["task"]
    mode: str = _BRIDGE["mode"]
    policy: str = _CONTROLLER["policy"]
    backend: str = NODE_DEFAULTS["language"]["backend"]
    seed: int = _BRIDGE["seed"]
    poses: str = _CONTROLLER["poses"]
    perception: bool = False
    camera_rate_hz: float = _BRIDGE["camera_rate_hz"]
    width: int = _BRIDGE["width"]
    height: int = _BRIDGE["height"]
    watchdog_timeout: float = _CONTROLLER["watchdog_timeout"]
    rt_priority: int = _BRIDGE["rt_priority"]
    evaluate: int = 0
    bag: str = NODE_DEFAULTS["evaluate"]["bag"]
    sim: bool = True
    command_interface: str = _CONTROLLER["command_interface"]
    respawn: bool = True
    respawn_delay: float = 1.0
    lifecycle: bool = False
    executor: str = _SPIN["executor"]


# A realtime watchdog waits at least this many of the task's ticks: a timeout shorter than the
# tick period would stop every tick of a slower task (the kitchen ticks at 12.5 Hz).
WATCHDOG_MIN_TICKS = 2


def controller_sync(mode: str, watchdog_timeout: float, tick_s: float = ws.CONTROL_DT) -> dict[str, Any]:
    """The lockstep rule: the controller's watchdog and subgoal pairing for a bridge ``mode``
    (a realtime watchdog of at least ``WATCHDOG_MIN_TICKS`` ticks of ``tick_s``; 0 stays off)."""
    lockstep = mode == "lockstep"
    timeout = float(watchdog_timeout)
    if timeout > 0:
        timeout = max(timeout, WATCHDOG_MIN_TICKS * tick_s)
    return {
        "watchdog_timeout": 0.0 if lockstep else timeout,
        "subgoal_sync": "stamp" if lockstep else "latest",
    }


def perception_sync(c: GraphChoices, camera_rate_hz: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """The lockstep rule for perception: (the perception node's, each consumer's parameters).

    On a lockstep sim graph the perception node reads the bridge's reliable images reliably (no
    frame lost); with perceived poses it also publishes a pose for every frame, and planner and
    controller wait on each camera tick for the pose of their own stamp (docs/perception.md).
    Realtime and hardware keep the defaults: best-effort images, the newest pose.
    """
    if not (c.perception and c.sim and c.mode == "lockstep"):
        return {}, {}
    node: dict[str, Any] = {"image_reliability": "reliable"}
    if c.poses != "perceived":
        return node, {}
    node["perception_sync"] = "stamp"
    return node, {"perception_sync": "stamp", "camera_rate_hz": float(camera_rate_hz)}


def graph_params(c: GraphChoices) -> dict[str, dict[str, Any]]:
    """Node name -> parameters, in start order (evaluate, when there is one, last)."""
    sim_time = {"use_sim_time": c.sim}
    camera = c.camera_rate_hz
    if c.perception and camera <= 0:
        camera = PERCEPTION_CAMERA_RATE_HZ
    nodes: dict[str, dict[str, Any]] = {}
    interface = {"command_interface": c.command_interface} if c.command_interface != "lgr2" else {}
    managed = {"lifecycle": True} if c.lifecycle else {}
    spin = {"executor": c.executor} if c.executor != _SPIN["executor"] else {}
    perceiving, consuming = perception_sync(c, camera)
    if c.sim:
        nodes["sim_bridge"] = {
            "task": c.task,
            "seed": c.seed,
            "mode": c.mode,
            "camera_rate_hz": float(camera),
            "width": c.width,
            "height": c.height,
            "start_paused": c.evaluate > 0,
            "rt_priority": c.rt_priority,
            **interface,
            **managed,
            **spin,
        }
    nodes["language"] = {"task": c.task, "backend": c.backend, **spin}
    nodes["planner"] = {"task": c.task, "policy": c.policy, "poses": c.poses, **consuming, **sim_time, **spin}
    nodes["controller"] = {
        "task": c.task,
        "policy": c.policy,
        "poses": c.poses,
        **consuming,
        **controller_sync(c.mode, c.watchdog_timeout, TASK_SPECS[c.task].control_dt),
        "rt_priority": c.rt_priority,
        **interface,
        **managed,
        **sim_time,
        **spin,
    }
    if c.perception:
        nodes["perception"] = {"task": c.task, **perceiving, **sim_time, **spin}
    if c.evaluate > 0:
        nodes["evaluate"] = {
            "task": c.task,
            # the policy it records; the expert is the node's default, so it is not passed
            **({"policy": c.policy} if c.policy != NODE_DEFAULTS["evaluate"]["policy"] else {}),
            "episodes": c.evaluate,
            "seed": c.seed,
            "bag": c.bag,
            **sim_time,
        }
    return nodes


def _launch_text(value: object) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


def launch_arguments() -> dict[str, str]:
    """The launch file's arguments: every graph choice, with its default as launch text."""
    return {f.name: _launch_text(f.default) for f in fields(GraphChoices)}


_EXPECTED = {bool: "true or false", int: "an integer", float: "a number", str: "text"}


def choices_from_strings(values: Mapping[str, str]) -> GraphChoices:
    """A ``GraphChoices`` from launch-configuration text (missing names keep their defaults)."""
    kw: dict[str, Any] = {}
    for f in fields(GraphChoices):
        if f.name not in values:
            continue
        text = str(values[f.name]).strip()
        kind = type(f.default)
        try:
            if kind is bool:
                if text.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                kw[f.name] = text.lower() in ("true", "1")
            else:
                kw[f.name] = kind(text)
        except ValueError:
            raise ValueError(f"{f.name}:={text!r}: expected {_EXPECTED[kind]}") from None
    checked = (
        ("task", TASKS),
        ("mode", MODES),
        ("poses", POSES),
        ("command_interface", COMMAND_INTERFACES),
        ("executor", EXECUTORS),
    )
    for name, allowed in checked:
        if name in kw and kw[name] not in allowed:
            raise ValueError(f"{name}:={kw[name]!r}: one of {', '.join(allowed)}")
    return GraphChoices(**kw)
