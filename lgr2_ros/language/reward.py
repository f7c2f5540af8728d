"""r_phi: the language reward as a vectorised numpy function over batches of achieved goals.

    r_phi(ag, g, s) = -1{d(ag, g) > eps} - w_d * d(ag, g) - w_p * togo(ag, path(g)) - w_r * route(ag, g | s)

and, with a subgoal reach set, an ``ag`` out of reach of ``s`` scores as the gripper of ``s``
itself, minus 1.

- ``d`` is the task's goal distance: the Euclidean norm for the xyz tasks; for the kitchen
  the largest of the per-sub-task norms (microwave, knob), so d <= eps means every
  sub-task is done, as FrankaKitchen-v1 scores them. 0 on success, -1 otherwise.
- ``togo`` is the distance still to travel along the path waypoints[0] -> ... -> g: the
  distance from ``ag`` to the nearest point of the polyline plus the path length left from
  there. It grows away from the path and shrinks towards the goal, so it densifies the
  reward along the instructed route; with no waypoints it is the distance to ``g``.
- maze only, both read the walls from the observation ``s`` the transition starts from
  (``maze_route``): ``route`` is the length of the shortest route from ``ag`` to ``g``
  through the maze's gates; "out of reach" (with ``subgoal_reach`` R set) means farther
  than R from the gripper in ``s`` or behind a wall from it. Scoring such a point as the
  gripper's own position minus 1 ranks it below staying put, which ranks below any
  reachable point closer to the goal, whatever the weights: passing a far g* through as the
  subgoal never pays. For the higher level ``ag`` is its subgoal g_t and ``s`` is s_t, so
  this is the paper's r^H(s_t, g*, g_t): it asks for subgoals the lower level can walk to in
  a straight line that shorten the route, and it still never looks at what a lower policy
  did.
- ``w_d``, ``w_p`` and ``w_r`` default to 0 and R to None, so the default r_phi is exactly
  the task's sparse reward.

The reward depends only on achieved goals, goals and the observed layout, never on the
policy, so relabelled higher-level transitions stay stationary. For HER the goal argument
replaces g* per sample; the waypoints, tolerance and weights stay those of the instruction.
"""

from __future__ import annotations

import numpy as np

from lgr2_ros.language.params import RewardParams
from lgr2_ros.world.maze_route import Mazes
from lgr2_ros.world.tasks import language_spec as spec


class RewardFunction:
    """``f(achieved[, goal][, obs=])``: (N, G) [, (N, G) or (G,)] [, (N, obs_dim)] -> (N,) float32.

    A single (G,) achieved goal gives a 0-d result. ``obs`` is needed (and only read) when a
    term uses the maze's walls (``needs_obs``). Built from validated ``RewardParams``.
    """

    def __init__(self, params: RewardParams) -> None:
        task = spec(params.task)
        self.params = params
        self.tolerance = float(params.tolerance)
        self.distance_weight = float(params.distance_weight)
        self.waypoint_weight = float(params.waypoint_weight)
        self.route_weight = float(params.route_weight)
        self.subgoal_reach = None if params.subgoal_reach is None else float(params.subgoal_reach)
        self.needs_obs = bool(self.route_weight) or self.subgoal_reach is not None
        self.goal_dim = task.goal_dim
        self._groups = [np.asarray(g) for g in task.groups]
        self._goal = None if params.goal_source == "env" else np.asarray(params.goal, dtype=np.float64)
        self._waypoints = np.asarray(params.waypoints, dtype=np.float64).reshape(-1, task.goal_dim)

    def _goal_for(self, achieved: np.ndarray, goal: np.ndarray | None) -> np.ndarray:
        if goal is None:
            if self._goal is None:
                raise ValueError("the goal comes from the environment (random bin): pass goal=desired_goal")
            return self._goal
        return self._achieved(goal, "goal")

    def _achieved(self, x: np.ndarray, what: str = "achieved goal") -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        if a.ndim == 0 or a.shape[-1] != self.goal_dim:
            raise ValueError(f"{what} has shape {a.shape}; a {self.params.task} goal has {self.goal_dim}")
        return a

    def distance(self, achieved: np.ndarray, goal: np.ndarray | None = None) -> np.ndarray:
        """The task distance d (see the module docstring), shape achieved.shape[:-1]."""
        a = self._achieved(achieved)
        diff = a - self._goal_for(a, goal)
        if len(self._groups) == 1:
            return np.sqrt(np.einsum("...i,...i->...", diff, diff))
        return np.max(np.stack([np.linalg.norm(diff[..., g], axis=-1) for g in self._groups]), axis=0)

    def success(self, achieved: np.ndarray, goal: np.ndarray | None = None) -> np.ndarray:
        return self.distance(achieved, goal) <= self.tolerance

    def togo(self, achieved: np.ndarray, goal: np.ndarray | None = None) -> np.ndarray:
        """Distance left along waypoints -> goal (see the module docstring), vectorised over segments."""
        a = self._achieved(achieved)
        g = np.broadcast_to(self._goal_for(a, goal), a.shape)
        if len(self._waypoints) == 0:
            return np.linalg.norm(a - g, axis=-1)
        # Path points (..., P, G): the fixed waypoints then the (per-sample) goal.
        wps = np.broadcast_to(self._waypoints, (*a.shape[:-1], *self._waypoints.shape))
        pts = np.concatenate([wps, g[..., None, :]], axis=-2)
        start, end = pts[..., :-1, :], pts[..., 1:, :]
        seg = end - start
        seg_len = np.linalg.norm(seg, axis=-1)
        rel = a[..., None, :] - start
        t = np.clip(np.einsum("...si,...si->...s", rel, seg) / np.maximum(seg_len**2, 1e-12), 0.0, 1.0)
        off = np.linalg.norm(rel - t[..., None] * seg, axis=-1)
        # Length left after each segment: reversed cumulative sum of the later segments.
        after = np.cumsum(seg_len[..., ::-1], axis=-1)[..., ::-1] - seg_len
        return np.min(off + (1.0 - t) * seg_len + after, axis=-1)

    def __call__(
        self, achieved: np.ndarray, goal: np.ndarray | None = None, obs: np.ndarray | None = None
    ) -> np.ndarray:
        a = self._achieved(achieved)
        penalty = 0.0
        if self.needs_obs:
            if obs is None:
                raise ValueError(
                    "this r_phi reads the maze's walls from the observation "
                    "(route_weight or subgoal_reach): pass obs="
                )
            o = np.asarray(obs, dtype=np.float64)
            o = np.broadcast_to(o, (*a.shape[:-1], o.shape[-1])).reshape(-1, o.shape[-1])
            mazes = Mazes.from_obs(o)
            if self.subgoal_reach is not None:
                flat, grip = a.reshape(-1, self.goal_dim), o[:, :3]
                far = np.linalg.norm(flat - grip, axis=-1) > self.subgoal_reach
                out = (far | ~mazes.line_of_sight(grip, flat)).reshape(a.shape[:-1])
                a = np.where(out[..., None], grip.reshape(a.shape), a)
                penalty = out.astype(np.float64)
        d = self.distance(a, goal)
        r = -(d > self.tolerance).astype(np.float64) - penalty
        if self.distance_weight:
            r = r - self.distance_weight * d
        if self.waypoint_weight:
            r = r - self.waypoint_weight * self.togo(a, goal)
        if self.route_weight:
            g = np.broadcast_to(self._goal_for(a, goal), a.shape).reshape(-1, self.goal_dim)
            route = mazes.route_distance(a.reshape(-1, self.goal_dim), g)
            r = r - self.route_weight * route.reshape(a.shape[:-1])
        return r.astype(np.float32)
