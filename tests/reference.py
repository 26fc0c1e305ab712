"""An independent reference of the robot's arrival time t_r(s), for the tests.

It shares no code with ``models/``: the robot is loaded from its URDF with Pinocchio
(``pinocchio.buildModelFromUrdf``; the shipped robots' acceleration and jerk limits from their
JSON description), the belt and the object are the scenario's own numbers (the dict of the JSON
schema, or a :class:`Scenario`'s attributes read as numbers), and the model is written out here
from its definition (README, the docstrings of ``models/arrival.py`` and ``models/hold.py``):

* the grasp pose at belt coordinate ``s``: the tool at ``origin + s d + h z`` (``d`` the belt
  direction, normalised, ``h`` the grasp height), its z axis down, its x axis the belt direction
  turned by ``grasp_yaw`` about the vertical;
* every IK solution of that pose (:mod:`reference_ik`: Newton from many seeds and branch flips,
  refined to 1e-12 with Pinocchio's FK);
* per solution, each revolute joint's 2*pi representative within the URDF limits nearest to the
  start angle; a vertical base joint turning "ccw" (its angle growing about +z seen from above)
  or "cw" takes the nearest representative at or beyond the start angle that way; ``branch``
  "start" keeps the solutions with the start configuration's shoulder / elbow / wrist flags;
* the duration from the start state to that target: at rest, the synchronised trapezoid (closed
  form below) or Ruckig with the robot's jerk limits (the ``ruckig`` package called here);
  velocity-matched, Ruckig to the state ``qd = J^+ [v_belt; 0]`` (Pinocchio's Jacobian; with jerk
  limits also the tracking acceleration ``qdd``, the tool not accelerating), ``inf`` where that
  state breaks a velocity or acceleration limit or the motion leaves the position limits;
* t_r(s) = t_now + the smallest duration; the catch at ``s`` is admissible when t_r(s) <= t_o(s),
  and with a hold when some target reaching ``s`` in time keeps the tool on the object for the
  hold (tracked here: Newton on the moving grasp pose, ``qd`` and ``qdd`` at every sample).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import ruckig

from reference_ik import TWO_PI, PoseIK, wrap

ROBOTS = Path(__file__).resolve().parent.parent / "models" / "robots"
HOLD_STEP = 0.004  # [s]: spacing of the hold's samples (the README's figure)
LIMIT_TOL = 1e-12  # [rad]: a representative this close outside a limit still counts
SINGULAR_COND = 1e10  # a square Jacobian worse conditioned than this has no J^-1 v
DISCOVERY_STEP = 0.02  # [m]: a scan looks for branches it does not know at most this far apart


# ---------------------------------------------------------------------------------- robot
@dataclass
class RefRobot:
    """A robot as plain numbers: the Pinocchio model, the tool frame id, per-joint limits."""

    model: object
    fid: int
    lo: np.ndarray
    hi: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray | None
    base_sign: float  # +1: the base turns about +z, -1: about -z, 0: not vertical

    @property
    def pose_ik(self) -> PoseIK:
        """The IK of this robot's tool poses (built once: it measures the arm's geometry)."""
        ik = self.__dict__.get("_pose_ik")
        if ik is None:
            ik = self.__dict__["_pose_ik"] = PoseIK(self.model, self.fid)
        return ik

    @classmethod
    def build(cls, urdf: Path, tool: str, a, j=None, v=None, lo=None, hi=None) -> "RefRobot":
        model = pin.buildModelFromUrdf(str(urdf))
        return cls.of_model(model, tool, a, j, v, lo, hi)

    @classmethod
    def of_model(cls, model, tool: str, a, j=None, v=None, lo=None, hi=None) -> "RefRobot":
        n = model.nq

        def per_joint(x):
            return None if x is None else np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()

        data = model.createData()
        pin.computeJointJacobians(model, data, np.zeros(n))
        z = float(pin.getJointJacobian(model, data, 1, pin.ReferenceFrame.WORLD)[5, 0])
        return cls(model, model.getFrameId(tool),
                   per_joint(model.lowerPositionLimit if lo is None else lo),
                   per_joint(model.upperPositionLimit if hi is None else hi),
                   per_joint(model.velocityLimit if v is None else v), per_joint(a), per_joint(j),
                   (1.0 if z > 0 else -1.0) if abs(z) > 0.99 else 0.0)

    @classmethod
    def shipped(cls, name: str) -> "RefRobot":
        desc = json.loads((ROBOTS / f"{name}.json").read_text())
        return cls.build(ROBOTS / desc["urdf"], desc["tool_frame"], desc["acceleration_limits"], desc.get("jerk_limits"))

    @classmethod
    def from_spec(cls, spec, base_dir: Path | None = None) -> "RefRobot":
        """The robot of a scenario dict's ``robot`` value (a shipped name or a spec)."""
        if isinstance(spec, str):
            return cls.shipped(spec)
        urdf = spec["urdf"]
        if urdf.startswith("package://intercept/robots/"):
            path = ROBOTS / urdf.rsplit("/", 1)[1]
        else:
            path = Path(urdf) if Path(urdf).is_absolute() or base_dir is None else Path(base_dir) / urdf
        pl = spec.get("position_limits")
        return cls.build(path, spec["tool_frame"], spec["acceleration_limits"], spec.get("jerk_limits"),
                         spec.get("velocity_limits"), None if pl is None else pl[0], None if pl is None else pl[1])


# ---------------------------------------------------------------------------------- timing
def trapezoid_times(d, v, a) -> np.ndarray:
    """Rest-to-rest minimum time per joint: ``2 sqrt(d / a)`` below ``d = v^2 / a``, else
    ``d / v + v / a`` [s]."""
    d = np.abs(np.asarray(d, dtype=float))
    return np.where(d < v * v / a, 2.0 * np.sqrt(d / a), d / v + v / a)


def position_range(traj, n: int, lo=None, hi=None) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's lowest and highest position along a ``ruckig.Trajectory``: sampled, then
    (where a limit ``lo``/``hi`` is within reach of the samples) refined by golden section on
    the samples' neighbourhood (positions are C1 in time, so an extremum between two samples
    lies at most ``a_max dt^2 / 8`` beyond them)."""
    T = float(traj.duration)
    if T <= 0.0:
        p = np.array(traj.at_time(0.0)[0], dtype=float)
        return p, p
    ts = np.linspace(0.0, T, 65)
    P = np.array([traj.at_time(float(t))[0] for t in ts])
    A = np.array([traj.at_time(float(t))[2] for t in ts])
    lows, highs = P.min(axis=0), P.max(axis=0)
    reach = (np.abs(A).max(axis=0) + 1e-9) * (ts[1] - ts[0]) ** 2  # twice the a dt^2 / 8 bound
    g = (math.sqrt(5) - 1) / 2
    for j in range(n):
        for sign, arr, limit in ((1.0, highs, hi), (-1.0, lows, lo)):
            if limit is not None and sign * (limit[j] - arr[j]) > reach[j] * 50 + 1e-6:
                continue  # far from the limit: the samples decide
            k = int(np.argmax(sign * P[:, j]))
            a, b = ts[max(k - 1, 0)], ts[min(k + 1, len(ts) - 1)]

            def f(t):
                return sign * traj.at_time(float(t))[0][j]

            for _ in range(50):
                c, d = b - g * (b - a), a + g * (b - a)
                if f(c) > f(d):
                    b = d
                else:
                    a = c
            arr[j] = sign * max(f(a), f(b), sign * arr[j])
    return lows, highs


class Timing:
    """The scenario's timing law, from the start state (``q0``, ``v0``)."""

    def __init__(self, robot: RefRobot, name: str, q0, v0):
        self.robot, self.name = robot, name
        self.q0 = np.asarray(q0, dtype=float)
        self.v0 = np.zeros_like(self.q0) if v0 is None else np.asarray(v0, dtype=float)
        n = self.q0.size
        self.n = n
        jerk = robot.j if (name == "ruckig" and robot.j is not None) else np.full(n, np.inf)
        self.jerk = jerk
        self.otg = ruckig.Ruckig(n)

    def _ruckig(self, q, qd=None, qdd=None, jerk=None):
        inp = ruckig.InputParameter(self.n)
        inp.current_position = self.q0.tolist()
        inp.current_velocity = self.v0.tolist()
        inp.current_acceleration = [0.0] * self.n
        inp.target_position = np.asarray(q, dtype=float).tolist()
        inp.target_velocity = [0.0] * self.n if qd is None else np.asarray(qd, dtype=float).tolist()
        inp.target_acceleration = [0.0] * self.n if qdd is None else np.asarray(qdd, dtype=float).tolist()
        inp.max_velocity = self.robot.v.tolist()
        inp.max_acceleration = self.robot.a.tolist()
        inp.max_jerk = (self.jerk if jerk is None else jerk).tolist()
        traj = ruckig.Trajectory(self.n)
        try:
            res = self.otg.calculate(inp, traj)
        except (ruckig.RuckigError, RuntimeError, ValueError):  # a state Ruckig refuses: no motion
            return None
        return traj if res in (ruckig.Result.Working, ruckig.Result.Finished) else None

    def at_rest(self, q) -> float:
        """Duration [s] to ``q`` at rest."""
        if self.name == "trapezoid":
            return float(trapezoid_times(np.asarray(q) - self.q0, self.robot.v, self.robot.a).max())
        traj = self._ruckig(q)
        return math.inf if traj is None else float(traj.duration)

    def to_rest_from(self, q_from, v_from, q_to) -> float:
        """Duration [s] from ``(q_from, v_from)`` (None: at rest) to ``q_to`` at rest: at rest the
        law's own (the trapezoid's closed form, or Ruckig); from a moving state Ruckig (without
        a jerk limit for the trapezoid law), ``inf`` if the motion leaves the position limits."""
        saved = self.q0, self.v0
        try:
            self.q0 = np.asarray(q_from, dtype=float)
            moving = v_from is not None and np.any(np.asarray(v_from) != 0.0)
            self.v0 = np.asarray(v_from, dtype=float) if moving else np.zeros(self.n)
            if not moving:
                return self.at_rest(q_to)
            return self.to_state(q_to, np.zeros(self.n))
        finally:
            self.q0, self.v0 = saved

    def to_state(self, q, qd, qdd=None) -> float:
        """Duration [s] to the state ``(q, qd[, qdd])`` (the trapezoid law: Ruckig without a jerk
        limit, zero target acceleration), ``inf`` if the motion leaves the position limits."""
        if self.name == "trapezoid":
            traj = self._ruckig(q, qd, None, np.full(self.n, np.inf))
        else:
            traj = self._ruckig(q, qd, qdd)
        if traj is None:
            return math.inf
        lows, highs = position_range(traj, self.n, self.robot.lo, self.robot.hi)
        if np.any(lows < self.robot.lo - 1e-9) or np.any(highs > self.robot.hi + 1e-9):
            return math.inf
        return float(traj.duration)


# ---------------------------------------------------------------------------------- the reference
@dataclass(frozen=True)
class Target:
    """One admissible joint target at a belt point: its duration from the start [s], the
    configuration [rad], its branch label (-1: not computed, under ``branch="any"``) and the
    base's turning direction."""

    duration: float
    q: np.ndarray
    label: int
    direction: str


_IK_CACHE: dict = {}  # (robot, belt numbers) -> {s: solutions}: shared by every reference of one belt
_ROBOT_CACHE: dict = {}  # robot description -> RefRobot (its IK geometry measured once)


class Reference:
    """t_r, the admissible catches and the hold of one scenario, from its own numbers.

    Build it from the scenario dict (:meth:`from_dict`) or from a :class:`Scenario`'s attributes
    (:meth:`of`)."""

    def __init__(self, robot: RefRobot, *, q0, origin, direction, speed, window, grasp_height=0.0, grasp_yaw=0.0,
                 s_detect, t_detect=0.0, t_now=0.0, swivel="any", branch="any", timing="trapezoid", v0=None,
                 catch="at-rest", grasp_hold=0.0, offset=0.0, yaw=0.0, robot_key=None):
        self.robot = robot
        self.q0 = np.asarray(q0, dtype=float)
        d = np.asarray(direction, dtype=float)
        d = d / np.max(np.abs(d))
        self.d = d / np.linalg.norm(d)
        up = np.array([0.0, 0.0, 1.0])
        side = np.cross(up, self.d)
        self.origin = np.asarray(origin, dtype=float) + offset * side + grasp_height * up
        yaw_total = float(grasp_yaw) + float(yaw)
        x = math.cos(yaw_total) * self.d + math.sin(yaw_total) * side
        z = -up
        self.R = np.column_stack([x, np.cross(z, x), z])
        self.speed = float(speed)
        self.s_min, self.s_max = float(window[0]), float(window[1])
        self.s_detect, self.t_detect, self.t_now = float(s_detect), float(t_detect), float(t_now)
        self.swivel, self.branch, self.catch = swivel, branch, catch
        self.hold = float(grasp_hold)
        self.timing = Timing(robot, timing, self.q0, v0)
        self.ik = robot.pose_ik
        key = (robot_key or id(robot.model), tuple(self.origin.tolist()), tuple(self.R.ravel().tolist()), tuple(self.d.tolist()))
        self._ik_cache = _IK_CACHE.setdefault(key, {})
        self.start_labels = self.ik.labels_near(self.q0) if branch == "start" else None
        #: the other reading of a start configuration within a factor 2 of the singular tolerance
        #: (1e-6 of a flag's scale: a start angle 1e-6 rad from a stretched elbow is on the edge
        #: of it, where rounding decides), or None
        self.alt_start_labels = None
        if branch == "start":
            loose, strict = self.ik.labels_near(self.q0, 2e-6), self.ik.labels_near(self.q0, 0.5e-6)
            if loose != strict:
                self.alt_start_labels = strict if self.start_labels == loose else loose
        self._targets: dict = {}
        self._holds: dict = {}
        self._ends: dict = {}  # hold walks' end states, by the key of _holds

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, d: dict, base_dir=None) -> "Reference":
        conv, obj = d["conveyor"], d["object"]
        spec = d["robot"]
        key = json.dumps([spec, str(base_dir)], sort_keys=True)
        robot = _ROBOT_CACHE.get(key)
        if robot is None:
            robot = _ROBOT_CACHE[key] = RefRobot.from_spec(spec, base_dir)
        return cls(robot, q0=d["q0"], origin=conv["origin"], direction=conv["direction"],
                   speed=conv["speed"], window=conv["window"], grasp_height=conv.get("grasp_height", 0.0),
                   grasp_yaw=conv.get("grasp_yaw", 0.0), s_detect=obj["s_detect"], t_detect=obj.get("t_detect", 0.0),
                   offset=obj.get("offset", 0.0), yaw=obj.get("yaw", 0.0), t_now=d.get("t_now", 0.0),
                   swivel=d.get("swivel", "any"), branch=d.get("branch", "any"), timing=d.get("timing", "trapezoid"),
                   v0=d.get("start_velocity"), catch=d.get("catch", "at-rest"), grasp_hold=d.get("grasp_hold", 0.0),
                   robot_key=key)

    @classmethod
    def of(cls, sc) -> "Reference":
        """From a Scenario's attributes read as numbers; the robot from its URDF (a shipped robot
        from its description) unless it was built from a Pinocchio model in the test."""
        r = sc.robot
        preset = getattr(r, "preset_name", None)
        if preset is not None:
            robot, key = _shipped(preset), preset
        elif getattr(r, "urdf_path", None) is not None:
            key = (str(r.urdf_path), r.tool_frame, *(None if x is None else np.array(x).tobytes()
                                                     for x in (r.a_max, r.j_max, r.v_max, r.q_lower, r.q_upper)))
            robot = _ROBOT_CACHE.get(key)
            if robot is None:
                robot = _ROBOT_CACHE[key] = RefRobot.build(
                    r.urdf_path, r.tool_frame, np.array(r.a_max), None if r.j_max is None else np.array(r.j_max),
                    np.array(r.v_max), np.array(r.q_lower), np.array(r.q_upper))
        else:
            robot = RefRobot.of_model(r.model, r.tool_frame, np.array(r.a_max), None if r.j_max is None else np.array(r.j_max),
                                      np.array(r.v_max), np.array(r.q_lower), np.array(r.q_upper))
            key = None
        c, o = sc.conveyor, sc.obj
        return cls(robot, q0=np.array(sc.q0), origin=np.array(c.origin), direction=np.array(c.direction), speed=c.speed,
                   window=(c.s_min, c.s_max), grasp_height=c.grasp_height, grasp_yaw=c.grasp_yaw, s_detect=o.s_detect,
                   t_detect=o.t_detect, t_now=sc.t_now, swivel=sc.swivel, branch=sc.branch, timing=sc.timing,
                   v0=None if sc.v0 is None else np.array(sc.v0), catch=sc.catch, grasp_hold=sc.grasp_hold,
                   offset=getattr(o, "offset", 0.0), yaw=getattr(o, "yaw", 0.0), robot_key=key)

    # ------------------------------------------------------------------ belt and object
    def pose(self, s: float) -> pin.SE3:
        """The grasp pose at belt coordinate ``s`` [m]."""
        return pin.SE3(self.R, self.origin + float(s) * self.d)

    def object_time(self, s: float) -> float:
        """t_o(s) [s]."""
        return self.t_detect + (float(s) - self.s_detect) / self.speed

    def window(self) -> tuple[float, float] | None:
        """The searched window: the tracking window from where the object is at t_now."""
        lo = max(self.s_min, self.s_detect + self.speed * (self.t_now - self.t_detect))
        return (lo, self.s_max) if lo <= self.s_max else None

    # ------------------------------------------------------------------ IK
    def solutions(self, s: float) -> list:
        """Every IK solution of the grasp pose at ``s`` (wrapped to [-pi, pi))."""
        s = float(s)
        hit = self._ik_cache.get(s)
        if hit is None:
            near = min(self._ik_cache, key=lambda x: abs(x - s), default=None)
            if near is not None and abs(near - s) <= 0.5 * DISCOVERY_STEP:
                # a solved point close by: continued from its solutions (it looked for more)
                seeds = self._ik_cache[near]
                hit = self.ik.solve(self.pose(s), seeds=seeds, flip=False)
                if len(hit) < self.ik.max_solutions:  # near a reach edge: branches the neighbour has not
                    hit = self.ik.solve(self.pose(s), seeds=seeds, n_random=24)
            else:
                hit = self.ik.solve(self.pose(s), n_random=24)
            self._ik_cache[s] = hit
        return hit

    def scan(self, xs) -> None:
        """Solve the belt points ``xs`` in order, each seeded by its neighbour's solutions (then
        back again, so a branch found late is followed back to where it starts)."""
        xs = sorted({float(x) for x in xs} - set(self._ik_cache))
        if not xs:
            return
        prev: list = []
        got: dict = {}
        last_look = -math.inf
        for k, x in enumerate(xs):
            # looking for more branches (flips, random seeds): at the ends, at every point where
            # none is known (the belt coming back into reach), and every DISCOVERY_STEP along
            # the belt while fewer than the most a pose has are known
            look = k in (0, len(xs) - 1) or not prev or (len(prev) < self.ik.max_solutions
                                                          and x - last_look >= DISCOVERY_STEP)
            # (random seeds find what the flips of known solutions cannot)
            n_random = 24 if k in (0, len(xs) - 1) else (4 if prev else 6)
            got[x] = self.ik.solve(self.pose(x), seeds=prev, n_random=n_random, flip=look)
            if look:
                last_look = x
            prev = got[x]
        nxt: list = []
        for x in reversed(xs):
            have = got[x]
            # the next point's solutions with no neighbour here (a branch found only further on)
            new = [q for q in nxt if not _near(q, have, 0.3)]
            if new:
                got[x] = have + [q for q in self.ik.solve(self.pose(x), seeds=new, flip=False) if not _near(q, have, 1e-7)]
            nxt = got[x]
        self._ik_cache.update(got)

    # ------------------------------------------------------------------ targets
    def use_start_labels(self, labels) -> None:
        """Take ``labels`` as the start configuration's branches (forgets the targets)."""
        self.start_labels = frozenset(labels)
        self._targets.clear()

    def targets(self, s: float, swivel: str | None = None) -> list:
        """Every admissible joint target at ``s`` [m] with its duration (inf entries dropped)."""
        swivel = self.swivel if swivel is None else swivel
        key = (float(s), swivel)
        hit = self._targets.get(key)
        if hit is not None:
            return hit
        r, q0 = self.robot, self.q0
        out = []
        for raw in self.solutions(s):
            label = self.ik.label(raw) if self.start_labels is not None else -1
            if self.start_labels is not None and label not in self.start_labels:
                continue
            reps = []
            for jj in range(len(raw)):
                k = np.arange(math.ceil((r.lo[jj] - raw[jj]) / TWO_PI) - 1, math.floor((r.hi[jj] - raw[jj]) / TWO_PI) + 2)
                vals = raw[jj] + TWO_PI * k
                vals = vals[(vals >= r.lo[jj] - LIMIT_TOL) & (vals <= r.hi[jj] + LIMIT_TOL)]
                reps.append(vals)
            if any(v.size == 0 for v in reps):
                continue
            target = np.array([v[np.argmin(np.abs(v - q0[jj]))] for jj, v in enumerate(reps)])
            options = [("none", target[0])]
            if r.base_sign != 0.0:
                base = reps[0]
                up, down = base[base >= q0[0] - LIMIT_TOL], base[base <= q0[0] + LIMIT_TOL]
                ways = {"up": up.min() if up.size else None, "down": down.max() if down.size else None}
                ccw, cw = ("up", "down") if r.base_sign > 0 else ("down", "up")
                options = [(name, ways[w]) for name, w in (("ccw", ccw), ("cw", cw))
                           if ways[w] is not None and swivel in ("any", name)]
            for direction, b in options:
                t = target.copy()
                t[0] = b
                dur = self.duration(t)
                if math.isfinite(dur):
                    out.append(Target(dur, t, label, direction))
        self._targets[key] = out
        return out

    def duration(self, q) -> float:
        """The timing law's duration [s] from the start state to target ``q`` under the catch rule."""
        if self.catch != "velocity-matched":
            return self.timing.at_rest(q)
        state = self.belt_state(q, with_acceleration=self.timing.name == "ruckig")
        if state is None:
            return math.inf
        qd, qdd = state
        # a limit met within 1e-9 (relative) is met: the library locates such edges to 1e-9 m, and
        # Ruckig refuses a target beyond the limit by its rounding
        r = self.robot
        if np.any(np.abs(qd) > r.v * (1 + 1e-9)):
            return math.inf
        if qdd is not None and np.any(np.abs(qdd) > r.a * (1 + 1e-9)):
            return math.inf
        qd = np.clip(qd, -r.v, r.v)
        qdd = None if qdd is None else np.clip(qdd, -r.a, r.a)
        return self.timing.to_state(q, qd, qdd)

    def time(self, s: float, swivel: str | None = None) -> float:
        """t_r(s) [s] (inf where no target is admissible)."""
        ts = self.targets(s, swivel)
        return self.t_now + min(t.duration for t in ts) if ts else math.inf

    def times(self, xs, swivel: str | None = None) -> np.ndarray:
        self.scan(xs)
        return np.array([self.time(x, swivel) for x in np.asarray(xs, dtype=float).ravel()])

    # ------------------------------------------------------------------ moving with the belt
    def _jacobian(self, q):
        r = self.robot
        data = r.model.createData()
        return pin.computeFrameJacobian(r.model, data, np.asarray(q, dtype=float), r.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)

    def belt_velocity(self, q) -> np.ndarray | None:
        """``J(q)^+ [v_belt; 0]``, None where J is singular."""
        J = self._jacobian(q)
        twist = np.concatenate([self.speed * self.d, np.zeros(3)])
        if J.shape[0] == J.shape[1]:
            if np.linalg.cond(J) > SINGULAR_COND:
                return None
            return np.linalg.solve(J, twist)
        return np.linalg.pinv(J) @ twist

    def belt_state(self, q, with_acceleration: bool = True):
        """``(qd, qdd)`` at ``q`` moving the tool with the belt; ``qdd`` the derivative of
        ``qd(q)`` along ``qd`` (central differences: the tool does not accelerate), None if not
        asked for; None where J is singular."""
        qd = self.belt_velocity(q)
        if qd is None:
            return None
        if not with_acceleration:
            return qd, None
        h = 1e-5
        a, b = self.belt_velocity(q + h * qd), self.belt_velocity(q - h * qd)
        if a is None or b is None:
            return None
        return qd, (a - b) / (2.0 * h)

    def hold_violation(self, q_f, s: float, hold: float | None = None) -> str:
        """Why the tool cannot follow the object for ``hold`` seconds from the catch at ``s``
        with target ``q_f`` ("" if it can): the window's end, then at samples HOLD_STEP apart
        the tool on the moving grasp pose (Newton from ``q + h qd``), the joint limits, ``|qd|``
        and ``|qdd|`` (and the jerk between samples under the jerk-limited law)."""
        hold = self.hold if hold is None else float(hold)
        if hold <= 0.0:
            return ""
        key = (float(s), hold, np.asarray(q_f, dtype=float).tobytes())
        hit = self._holds.get(key)
        if hit is None:
            hit = self._holds[key] = self._hold_walk(q_f, float(s), hold)
        return hit

    def hold_end(self, q_f, s: float, hold: float | None = None):
        """``(q, qd)`` at the end of the hold from the catch at ``s`` with ``q_f`` (the tool on the
        object, moving with it), None where the hold is not clear."""
        hold = self.hold if hold is None else float(hold)
        if hold <= 0.0:
            return np.asarray(q_f, dtype=float), (self.belt_velocity(q_f) if self.catch == "velocity-matched" else None)
        if self.hold_violation(q_f, s, hold):
            return None
        return self._ends[(float(s), hold, np.asarray(q_f, dtype=float).tobytes())]

    def _hold_walk(self, q_f, s: float, hold: float) -> str:
        if s + self.speed * hold > self.s_max + 1e-12:
            return "past the window"
        r, tol = self.robot, 1e-6
        k = max(1, int(math.ceil(hold / HOLD_STEP - 1e-9)))
        taus = np.linspace(0.0, hold, k + 1)
        q = np.asarray(q_f, dtype=float)
        prev = None
        for i, tau in enumerate(taus):
            if i:
                h = tau - taus[i - 1]
                q_new = self.ik.newton(q + h * prev[1], self.pose(s + self.speed * tau), iters=20)
                if q_new is None or float(np.max(np.abs(q_new - q))) > 0.5:
                    return f"lost the pose at {tau:.4g} s"
                q = q_new
            st = self.belt_state(q)
            if st is None:
                return f"singular at {tau:.4g} s"
            qd, qdd = st
            if np.any(q < r.lo - tol) or np.any(q > r.hi + tol):
                return f"position limit at {tau:.4g} s"
            if np.any(np.abs(qd) > r.v * (1 + tol)) or np.any(np.abs(qdd) > r.a * (1 + tol)):
                return f"velocity or acceleration limit at {tau:.4g} s"
            if self.timing.name == "ruckig" and r.j is not None and prev is not None:
                if np.any(np.abs(qdd - prev[2]) / (tau - prev[0]) > r.j * (1 + tol)):
                    return f"jerk limit at {tau:.4g} s"
            prev = (tau, qd, qdd)
        self._ends[(float(s), hold, np.asarray(q_f, dtype=float).tobytes())] = (q, prev[1])
        return ""

    def admissible(self, s: float, slack: float = 0.0) -> bool:
        """Can the robot catch the object at ``s``: some target reached by t_o(s) + ``slack``
        (and, with a hold, one whose hold is clear)?"""
        t_o = self.object_time(s)
        for t in sorted(self.targets(s), key=lambda t: t.duration):
            if self.t_now + t.duration > t_o + slack:
                break
            if not self.hold_violation(t.q, s):
                return True
        return False

    def first_catch(self, n: int = 401, lo: float | None = None, hi: float | None = None) -> tuple:
        """``(first, xs, ok)``: the first admissible point of ``n`` evenly spaced points over the
        searched window (None if there is none), the points and which of them are admissible."""
        w = self.window()
        if w is None:
            return None, np.zeros(0), np.zeros(0, dtype=bool)
        lo = w[0] if lo is None else lo
        hi = w[1] if hi is None else hi
        xs = np.linspace(lo, hi, n)
        self.scan(xs)
        ok = np.zeros(n, dtype=bool)
        for i, x in enumerate(xs):
            ok[i] = self.admissible(float(x))
            if ok[i] and self.hold <= 0.0:
                ok[i + 1:] = [self.admissible(float(y)) for y in xs[i + 1:]]
                break
        first = float(xs[np.argmax(ok)]) if ok.any() else None
        return first, xs, ok


def _near(q, qs, tol: float) -> bool:
    """Is ``q`` within ``tol`` [rad] (each joint, modulo 2*pi) of one of ``qs``?"""
    return bool(qs) and float(np.min(np.max(np.abs(wrap(np.array(qs) - q)), axis=1))) < tol


_SHIPPED: dict = {}


def _shipped(name: str) -> RefRobot:
    if name not in _SHIPPED:
        _SHIPPED[name] = RefRobot.shipped(name)
    return _SHIPPED[name]


_REFS: dict = {}


def reference(sc) -> Reference:
    """The reference of a Scenario, kept per scenario definition (tests share its IK and targets)."""
    try:
        key = json.dumps(sc.to_dict(), sort_keys=True)
    except Exception:  # a robot built from a Pinocchio model in the test: not writable
        key = None
    if key is None:
        return Reference.of(sc)
    ref = _REFS.get(key)
    if ref is None:
        ref = _REFS[key] = Reference.of(sc)
    return ref


def supported(sc) -> bool:
    """Can the reference model this scenario's robot: six revolute joints in its URDF as
    Pinocchio reads it (the IK's flips and folds are those of a 6R arm; a URDF "continuous" joint
    is read as two coordinates)."""
    model = sc.robot.model
    path = getattr(sc.robot, "urdf_path", None)
    if getattr(sc.robot, "preset_name", None) is None and path is not None:
        key = ("supported", str(path))
        if key not in _ROBOT_CACHE:
            _ROBOT_CACHE[key] = pin.buildModelFromUrdf(str(path))
        model = _ROBOT_CACHE[key]
    kinds = [model.joints[j].shortname() for j in range(1, model.njoints)]
    return model.nq == model.nv == 6 and all(k.startswith("JointModelR") and "Unbounded" not in k for k in kinds)


def earliest_catch(ref: Reference, n: int = 401, xtol: float = 1e-10):
    """``(s, catch_time, t_r(s))`` of the first admissible belt point of the searched window
    (``n`` points scanned, the first admissible cell bisected on admissibility to ``xtol`` [m]:
    a crossing t_r = t_o, an edge where t_r becomes finite, or the window's start), or None."""
    w = ref.window()
    if w is None:
        return None
    xs = np.linspace(w[0], w[1], n)
    ref.scan(xs)
    k = next((i for i, x in enumerate(xs.tolist()) if ref.admissible(x)), None)
    if k is None:
        return None
    if k == 0:
        s = float(xs[0])
    else:
        a, b = float(xs[k - 1]), float(xs[k])
        while b - a > xtol:
            m = 0.5 * (a + b)
            if ref.admissible(m):
                b = m
            else:
                a = m
        s = b
    t_r = ref.time(s)
    return s, max(t_r, ref.object_time(s)), t_r
