"""Topic and service names, message types, labelled layouts and QoS of the lgr2 graph.

This module is the contract a real arm driver and a RealSense driver meet; it imports no
ROS code so that the bag writer can record the same QoS profiles the nodes offer.
"""

from __future__ import annotations

from dataclasses import dataclass

# -- topics ------------------------------------------------------------------------------
INSTRUCTION = "/lgr2/instruction"
REWARD_PARAMS = "/lgr2/reward_params"
GOAL = "/lgr2/goal"
STATUS = "/lgr2/status"
SUBGOAL = "/lgr2/subgoal"
GRIPPER_CMD = "/lgr2/gripper_cmd"
EE_POSE = "/lgr2/ee_pose"
GRIPPER_STATE = "/lgr2/gripper_state"
OBJECT_POSE = "/lgr2/object_pose"
BIN_POSE = "/lgr2/bin_pose"
PERCEIVED_OBJECT_POSE = "/lgr2/perceived/object_pose"
PERCEIVED_BIN_POSE = "/lgr2/perceived/bin_pose"
# with the perception node's filter on: its raw detections of the block, and the filtered pose
# with its covariance (the filtered pose itself is on PERCEIVED_OBJECT_POSE)
PERCEIVED_OBJECT_DETECTION = "/lgr2/perceived/object_detection"
PERCEIVED_OBJECT_POSE_COV = "/lgr2/perceived/object_pose_cov"
MAZE_LAYOUT = "/lgr2/maze_layout"
EPISODE = "/lgr2/episode"
CAMERA_POSE = "/lgr2/camera_pose"
COLOR_IMAGE = "/camera/camera/color/image_raw"
DEPTH_IMAGE = "/camera/camera/aligned_depth_to_color/image_raw"
CAMERA_INFO = "/camera/camera/color/camera_info"
CLOCK = "/clock"
MARKERS = "/lgr2/markers"  # visualization_msgs/MarkerArray for rviz2 and Foxglove
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray, 1 Hz, the diagnostic_updater convention
# tf2_msgs/TFMessage with tf2_ros' broadcaster QoS: base -> tool every tick; world -> base and
# base -> camera optical frame latched (lgr2_ros.graph.tf_tree says what the frames are)
TF = "/tf"
TF_STATIC = "/tf_static"
# The kitchen's state, in joint space: the arm's joints on the standard /joint_states, the kitchen's
# one-joint devices (hinges and slides) as a JointState of their own, the kettle (a free body) as
# an Odometry, and the Cartesian target the arm's controller holds (commands offset it).
JOINT_STATES = "/joint_states"
EE_TARGET = "/lgr2/ee_target"
KITCHEN_DEVICES = "/lgr2/kitchen/devices"
KITCHEN_KETTLE = "/lgr2/kitchen/kettle"
# The standard arm command (controller parameter command_interface: servo): MoveIt Servo's
# twist input (its node servo_node, ~/delta_twist_cmds) and a ros2_control
# forward_command_controller's input for the gripper (a controller named gripper_controller).
SERVO_TWIST = "/servo_node/delta_twist_cmds"
GRIPPER_COMMANDS = "/gripper_controller/commands"

# The longest instruction the language node translates, in bytes of UTF-8; a longer one is
# rejected with the reason on /lgr2/status.
MAX_INSTRUCTION_BYTES = 4096

# -- services ----------------------------------------------------------------------------
RESET = "/lgr2/sim/reset"  # std_srvs/Trigger: reset with the bridge's `seed` parameter
PAUSE = "/lgr2/sim/pause"  # std_srvs/SetBool: true pauses physics and state ticks

# -- frames and labelled layouts ---------------------------------------------------------
WORLD_FRAME = "world"
OPTICAL_FRAME = "camera_color_optical_frame"
BASE_FRAME = "base_link"
TOOL_FRAME = "tool0"  # the grip point between the fingertips (ROS-Industrial's tool0)
# /lgr2/gripper_cmd is a sensor_msgs/JointState whose names label the four entries of the
# paper's action: Cartesian offset of the gripper target in units of 0.05 m, and the gripper.
COMMAND_LABELS = ("dx", "dy", "dz", "grip")
FINGER_LABELS = ("finger_left", "finger_right")
# /joint_states of the kitchen's Franka (the model's joint names without its "robot:" prefix) and
# /lgr2/kitchen/devices (FrankaKitchen-v1's object joints, in its qpos order). The kitchen's goal
# and subgoal points are joint values [microwave hinge rad, bottom knob rad, burner slide m], not
# places: their PointStamped carries KITCHEN_GOAL_FRAME, which no TF tree has.
KITCHEN_ARM_JOINTS = (
    *(f"panda0_joint{i}" for i in range(1, 8)),
    "panda0_finger_joint1",
    "panda0_finger_joint2",
)
KITCHEN_DEVICE_JOINTS = (
    "knob_Joint_1",
    "bottom_right_burner",
    "knob_Joint_2",
    "bottom_left_burner",
    "knob_Joint_3",
    "top_right_burner",
    "knob_Joint_4",
    "top_left_burner",
    "light_switch",
    "light_joint",
    "slide_cabinet",
    "left_hinge_cabinet",
    "right_hinge_cabinet",
    "microwave",
)
KITCHEN_GOAL_FRAME = "kitchen_goal"
KETTLE_FRAME = "kettle"
DEPTH_ENCODING = "16UC1"  # millimetres, as realsense2_camera publishes aligned depth
DEPTH_SCALE = 0.001
STATUS_EVENT_KEY = "event"
# Zero-motion commands of the controller's watchdog carry this header.frame_id: an arm obeys
# them at once, the lockstep bridge never takes one as the answer to a tick, and latency
# statistics leave them out (they answer no state).
WATCHDOG_FRAME = "watchdog"
# A twist must name a real frame (MoveIt Servo transforms it), so the watchdog's zero twists
# are marked by their stamp instead: 0, which answers no state tick (every tick is later).
# MoveIt Servo takes such a twist as stale and halts, the lockstep bridge never takes it as
# the answer to a tick, and latency statistics find no tick to pair it with.
WATCHDOG_STAMP_NS = 0


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile in words both rclpy and the rosbag2 metadata understand."""

    reliability: str  # "reliable" | "best_effort"
    durability: str  # "volatile" | "transient_local"
    depth: int


RELIABLE = QosSpec("reliable", "volatile", 10)
LATCHED = QosSpec("reliable", "transient_local", 1)
# Sensor streams stay reliable: lockstep must not lose a tick on a loaded machine; the
# RealSense driver's own best-effort images are matched by perception's best-effort reader.
SENSOR = QosSpec("reliable", "volatile", 5)
IMAGES = QosSpec("best_effort", "volatile", 2)
# The sim bridge's image writers: reliable, so a reliable reader (perception with
# image_reliability reliable, lockstep) gets every frame; a best-effort reader matches it too.
IMAGES_WRITER = QosSpec("reliable", "volatile", 2)
IMAGE_RELIABILITIES = ("best_effort", "reliable")
STATUS_QOS = QosSpec("reliable", "volatile", 50)
CLOCK_QOS = QosSpec("reliable", "volatile", 1)  # matches rclpy's best-effort /clock reader too
DIAGNOSTICS_QOS = QosSpec("reliable", "volatile", 10)  # diagnostic_updater's and the aggregator's
TF_QOS = QosSpec("reliable", "volatile", 100)  # tf2_ros' TransformBroadcaster and TransformListener
TF_STATIC_QOS = QosSpec("reliable", "transient_local", 1)  # tf2_ros' StaticTransformBroadcaster


@dataclass(frozen=True)
class TopicSpec:
    name: str
    type: str  # ROS 2 type name, package/msg/Type
    qos: QosSpec
    purpose: str


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(INSTRUCTION, "std_msgs/msg/String", RELIABLE, "user -> language: an instruction in words"),
    TopicSpec(
        REWARD_PARAMS,
        "std_msgs/msg/String",
        LATCHED,
        "language -> planner, evaluate: RewardParams JSON (field version)",
    ),
    TopicSpec(GOAL, "geometry_msgs/msg/PointStamped", LATCHED, "language -> planner: final goal g*"),
    TopicSpec(
        STATUS,
        "diagnostic_msgs/msg/DiagnosticArray",
        STATUS_QOS,
        "all -> user: events (accepted, rejected, success, watchdog, ...)",
    ),
    TopicSpec(
        SUBGOAL,
        "geometry_msgs/msg/PointStamped",
        RELIABLE,
        "planner -> controller: subgoal in force at the tick of its stamp",
    ),
    TopicSpec(
        GRIPPER_CMD,
        "sensor_msgs/msg/JointState",
        RELIABLE,
        "controller -> arm: names dx,dy,dz,grip; stamp = the state tick it answers",
    ),
    TopicSpec(
        SERVO_TWIST,
        "geometry_msgs/msg/TwistStamped",
        RELIABLE,
        "controller (servo) -> MoveIt Servo, sim_bridge: gripper velocity in m/s; stamp = the state tick",
    ),
    TopicSpec(
        GRIPPER_COMMANDS,
        "std_msgs/msg/Float64MultiArray",
        RELIABLE,
        "controller (servo) -> gripper forward_command_controller, sim_bridge: [grip], -1 closed .. +1 open",
    ),
    TopicSpec(EE_POSE, "geometry_msgs/msg/PoseStamped", SENSOR, "arm -> planner, controller: gripper pose"),
    TopicSpec(GRIPPER_STATE, "sensor_msgs/msg/JointState", SENSOR, "arm -> controller: finger openings (m)"),
    TopicSpec(
        JOINT_STATES,
        "sensor_msgs/msg/JointState",
        SENSOR,
        "arm -> planner, controller (kitchen): joint positions (rad, m) and velocities",
    ),
    TopicSpec(
        EE_TARGET,
        "geometry_msgs/msg/PointStamped",
        SENSOR,
        "arm -> planner, controller (kitchen): the Cartesian target the arm's controller holds",
    ),
    TopicSpec(
        KITCHEN_DEVICES,
        "sensor_msgs/msg/JointState",
        SENSOR,
        "kitchen -> planner, controller, evaluate: device joints (microwave, knobs, burners, ...)",
    ),
    TopicSpec(
        KITCHEN_KETTLE,
        "nav_msgs/msg/Odometry",
        SENSOR,
        "kitchen -> planner, controller: the kettle's pose and velocity",
    ),
    TopicSpec(
        OBJECT_POSE, "geometry_msgs/msg/PoseStamped", SENSOR, "sim (ground truth) -> planner, evaluate"
    ),
    TopicSpec(BIN_POSE, "geometry_msgs/msg/PoseStamped", SENSOR, "sim (ground truth) -> planner, evaluate"),
    TopicSpec(PERCEIVED_OBJECT_POSE, "geometry_msgs/msg/PoseStamped", SENSOR, "perception -> planner"),
    TopicSpec(PERCEIVED_BIN_POSE, "geometry_msgs/msg/PoseStamped", SENSOR, "perception -> planner"),
    TopicSpec(
        PERCEIVED_OBJECT_DETECTION,
        "geometry_msgs/msg/PoseStamped",
        SENSOR,
        "perception -> bags, monitors: raw block detections, image stamp",
    ),
    TopicSpec(
        PERCEIVED_OBJECT_POSE_COV,
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        SENSOR,
        "perception -> consumers of uncertainty: filtered block pose with its covariance",
    ),
    TopicSpec(MAZE_LAYOUT, "std_msgs/msg/String", LATCHED, "sim -> language, planner: MazeLayout JSON"),
    TopicSpec(EPISODE, "std_msgs/msg/String", LATCHED, "sim -> all: episode JSON after each reset"),
    TopicSpec(
        CAMERA_POSE,
        "geometry_msgs/msg/PoseStamped",
        LATCHED,
        "sim or calibration -> perception: optical frame in the world",
    ),
    TopicSpec(COLOR_IMAGE, "sensor_msgs/msg/Image", IMAGES, "RealSense or sim -> perception: rgb8"),
    TopicSpec(DEPTH_IMAGE, "sensor_msgs/msg/Image", IMAGES, "RealSense or sim -> perception: 16UC1 mm"),
    TopicSpec(CAMERA_INFO, "sensor_msgs/msg/CameraInfo", IMAGES, "RealSense or sim -> perception"),
    TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", CLOCK_QOS, "sim -> all (use_sim_time)"),
    TopicSpec(
        DIAGNOSTICS,
        "diagnostic_msgs/msg/DiagnosticArray",
        DIAGNOSTICS_QOS,
        "all -> user, diagnostic_aggregator: 1 Hz health, one status per part of each node",
    ),
    TopicSpec(
        MARKERS,
        "visualization_msgs/msg/MarkerArray",
        LATCHED,
        "sim, planner -> rviz2, Foxglove: scene, goal, subgoal, recent paths (world frame)",
    ),
    TopicSpec(
        TF,
        "tf2_msgs/msg/TFMessage",
        TF_QOS,
        "sim or arm driver -> planner, controller (pose_source tf), rviz2: base -> tool each tick",
    ),
    TopicSpec(
        TF_STATIC,
        "tf2_msgs/msg/TFMessage",
        TF_STATIC_QOS,
        "sim or calibration -> perception, planner, controller, rviz2: world -> base -> camera",
    ),
)
TOPIC_BY_NAME: dict[str, TopicSpec] = {t.name: t for t in TOPICS}
