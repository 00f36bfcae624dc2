"""Two cylindrical robots sharing a cell, with and without the Virtual Hindrance Robot.

Reproduces the simulation example of Borgolte 1994 (seed 001, §5, figs. 4-6) and runs
seeded random programmed paths. Pure core: no files, no printing; the CLI
(`kinect2hull twin-arms`) writes the outputs through `kinect2hull.exchange`.

Programmed paths are synchronous point-to-point moves with a cosine velocity profile
(all three axes of a robot start and stop together), sampled every cycle as the
desired vector w_j(t_n) and its rate. Each axis follows its desired value as a
velocity/acceleration-limited servo (`vhr.robot_step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import vhr
from ..vhr import CylindricalRobot, VhrParams

#: Goal tolerance for "the goal is reached": 1 mm (z, r) and 1 mrad (phi), about one
#: cycle of motion at the end of a cosine profile.
GOAL_TOL = (1e-3, 1e-3, 1e-3)

#: The safety distance of the seed's example (fig. 5), metres between wire models.
PAPER_SAFETY_DISTANCE_M = 0.2

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Program:
    """A point-to-point move of one robot: cosine profile from start to goal."""

    start: Vec3
    """(phi_rad, z_m, r_m) at t <= t_start_s."""
    goal: Vec3
    """(phi_rad, z_m, r_m) from t_start_s + duration_s on."""
    t_start_s: float = 0.0
    """Start of the move, seconds."""
    duration_s: float = 2.0
    """Duration of the move, seconds (> 0)."""

    @property
    def t_end_s(self) -> float:
        return self.t_start_s + self.duration_s

    def at(self, t: float) -> tuple[Vec3, Vec3]:
        """Desired vector and its rate at time t (seconds)."""
        tau = (t - self.t_start_s) / self.duration_s
        if tau <= 0.0:
            return self.start, (0.0, 0.0, 0.0)
        if tau >= 1.0:
            return self.goal, (0.0, 0.0, 0.0)
        s = 0.5 * (1.0 - math.cos(math.pi * tau))
        sd = 0.5 * math.pi * math.sin(math.pi * tau) / self.duration_s
        st, g = self.start, self.goal
        w = tuple(a + (b - a) * s for a, b in zip(st, g, strict=True))
        wd = tuple((b - a) * sd for a, b in zip(st, g, strict=True))
        return w, wd  # type: ignore[return-value]


def min_duration_s(robot: CylindricalRobot, start: Vec3, goal: Vec3) -> float:
    """Shortest cosine-profile duration within the robot's velocity and acceleration
    limits (peak rate pi/2 D/T, peak acceleration pi^2/2 D/T^2)."""
    t = 1e-3
    for ax in range(3):
        d = abs(goal[ax] - start[ax])
        t = max(t, 0.5 * math.pi * d / robot.v_max[ax])
        t = max(t, math.sqrt(0.5 * math.pi**2 * d / robot.a_max[ax]))
    return t


@dataclass(frozen=True)
class Scenario:
    """Robots, their programs, who avoids, and the run length."""

    name: str
    robots: tuple[CylindricalRobot, ...]
    programs: tuple[Program, ...]
    avoiding: tuple[bool, ...]
    """Which robots run the VHR strategy against the others."""
    params: VhrParams = field(default_factory=VhrParams)
    duration_s: float = 4.0
    """Simulated time, seconds."""
    safety_distance_m: float = PAPER_SAFETY_DISTANCE_M
    """Required distance between the wire models, metres."""


def paper_robots() -> tuple[CylindricalRobot, CylindricalRobot]:
    """Two robots 2 m apart on the x axis, facing each other (seed fig. 1, 4)."""
    r1 = CylindricalRobot(name="robot1", base_xy_m=(-1.0, 0.0), base_yaw_rad=0.0)
    r2 = CylindricalRobot(name="robot2", base_xy_m=(1.0, 0.0), base_yaw_rad=math.pi)
    return r1, r2


def paper_scenario(duration_s: float = 4.0) -> Scenario:
    """The seed's example (§5): robot 1's z stays at 1.0 m, robot 2's goes 0.5 -> 1.5 m.

    Reconstruction (the seed gives only the z values and figs. 4-6): both arms at
    r = 1.2 m sweep 120 deg in 2 s, mirror images about the y axis, so they must cross
    near the baseline a_kj (the x axis); only robot 2 avoids, with z only.
    """
    r1, r2 = paper_robots()
    a = math.radians(60.0)
    p1 = Program(start=(a, 1.0, 1.2), goal=(-a, 1.0, 1.2), duration_s=2.0)
    p2 = Program(start=(-a, 0.5, 1.2), goal=(a, 1.5, 1.2), duration_s=2.0)
    return Scenario(
        name="paper",
        robots=(r1, r2),
        programs=(p1, p2),
        avoiding=(False, True),
        params=VhrParams(plane_avoidance=False),
        duration_s=duration_s,
    )


def three_robot_scenario() -> Scenario:
    """Pairwise avoidance with more than two robots (seed §1, fig. 1): three robots on
    a circle of radius 1.1 m, every arm sweeping 120 deg through the centre, z
    0.6 -> 1.4, 1.4 -> 0.6 and 1.0 -> 1.0 m, starts 0.2 s apart; all three avoid."""
    robots, progs = [], []
    z_moves = ((0.6, 1.4), (1.4, 0.6), (1.0, 1.0))
    a60 = math.radians(60.0)
    for i, (z0, z1) in enumerate(z_moves):
        ang = 2.0 * math.pi * i / 3.0
        robots.append(
            CylindricalRobot(
                name=f"robot{i + 1}",
                base_xy_m=(1.1 * math.cos(ang), 1.1 * math.sin(ang)),
                base_yaw_rad=ang + math.pi,
            )
        )
        progs.append(
            Program(start=(a60, z0, 1.2), goal=(-a60, z1, 1.2), t_start_s=0.2 * i,
                    duration_s=2.2)
        )  # fmt: skip
    return Scenario(
        name="three",
        robots=tuple(robots),
        programs=tuple(progs),
        avoiding=(True, True, True),
        duration_s=6.0,
    )


def random_scenario(seed: int, index: int = 0, both_avoid: bool = True) -> Scenario:
    """A seeded random pair of programmed paths that make the arms meet.

    Each arm sweeps through the direction of the other robot (phi from one side of
    the baseline to the other, 25-80 deg each side), r and z random within 0.7-1.4 m
    and 0.4-1.6 m, start delays 0-0.6 s, durations 1-1.6 times the fastest allowed.
    Draws whose start or goal poses are closer than twice the safety distance are
    redrawn (a goal inside the safety distance can only be refused).
    rng = np.random.default_rng([seed, index]): the same (seed, index) gives the same
    scenario.
    """
    rng = np.random.default_rng([int(seed), int(index)])
    robots = paper_robots()
    clear = 2.0 * PAPER_SAFETY_DISTANCE_M
    while True:  # start and goal must themselves be safe, else no strategy can help
        programs = []
        for rob in robots:
            side = 1.0 if rng.random() < 0.5 else -1.0
            phi0 = side * math.radians(rng.uniform(25.0, 80.0))
            phi1 = -side * math.radians(rng.uniform(25.0, 80.0))
            start = (phi0, float(rng.uniform(0.4, 1.6)), float(rng.uniform(0.7, 1.4)))
            goal = (phi1, float(rng.uniform(0.4, 1.6)), float(rng.uniform(0.7, 1.4)))
            dur = min_duration_s(rob, start, goal) * float(rng.uniform(1.0, 1.6))
            programs.append(
                Program(start=start, goal=goal, t_start_s=float(rng.uniform(0.0, 0.6)),
                        duration_s=dur)
            )  # fmt: skip
        if (
            min(
                vhr.arm_distance(
                    robots[0], programs[0].start, robots[1], programs[1].start
                ),
                vhr.arm_distance(
                    robots[0], programs[0].goal, robots[1], programs[1].goal
                ),
            )
            >= clear
        ):
            break
    t_end = max(p.t_end_s for p in programs)
    return Scenario(
        name=f"random-{seed}-{index}",
        robots=robots,
        programs=tuple(programs),
        avoiding=(both_avoid, True),
        params=VhrParams(),
        duration_s=math.ceil((t_end + 3.0) * 10.0) / 10.0,
    )


#: Integer codes of the z rule of eq. 32 in a trajectory (-1: robot does not avoid).
RULE_CODES = {name: i for i, name in enumerate(vhr.Z_RULES)}


@dataclass(frozen=True)
class Trajectory:
    """Sampled run. n samples, R robots; angles rad, lengths m, robot-local joints."""

    t_s: np.ndarray
    """(n,) time."""
    q: np.ndarray
    """(n, R, 3) joint positions (phi, z, r)."""
    qd: np.ndarray
    """(n, R, 3) joint velocities."""
    w_prog: np.ndarray
    """(n, R, 3) programmed desired vector w_j(t_n)."""
    w_cmd: np.ndarray
    """(n, R, 3) desired vector sent to the axes (eq. 34 when modified)."""
    distance_m: np.ndarray
    """(n,) exact 3-D distance between the wire models (closest pair of robots)."""
    d_xy_m: np.ndarray
    """(n,) the same pair's distance projected on the (x, y) plane."""
    rule: np.ndarray
    """(n, R) int, z rule of eq. 32 (RULE_CODES) for robot j against the other; -1."""
    plane_hold: np.ndarray
    """(n, R) bool, the phi/r strategy overrode the program."""
    tcp_xy_m: np.ndarray
    """(n, R, 2) TCP position, world (x, y)."""


def _closest_pair(robots, q) -> tuple[float, float]:
    """(3-D, (x, y)) distance of the closest pair of wire models (the pair nearest in
    3-D; for two robots simply their distance)."""
    segs = [vhr.arm_segment_world(r, qq) for r, qq in zip(robots, q, strict=True)]
    best = (math.inf, math.inf)
    for a in range(len(segs)):
        for b in range(a + 1, len(segs)):
            (a0, a1), (b0, b1) = segs[a], segs[b]
            d = vhr.segment_distance_3d(a0, a1, b0, b1)[0]
            if d < best[0]:
                dxy = vhr.segment_distance_3d(
                    (a0[0], a0[1], 0.0), (a1[0], a1[1], 0.0),
                    (b0[0], b0[1], 0.0), (b1[0], b1[1], 0.0),
                )[0]  # fmt: skip
                best = (d, dxy)
    return best


def simulate(scenario: Scenario, use_vhr: bool = True) -> Trajectory:
    """Run the cell for scenario.duration_s; with use_vhr=False nobody avoids."""
    robots, programs = scenario.robots, scenario.programs
    nrob = len(robots)
    if nrob < 2:
        raise ValueError(f"scenario {scenario.name}: need at least 2 robots, got {nrob}")
    dt = scenario.params.dt_s
    n = int(round(scenario.duration_s / dt)) + 1
    avoiding = scenario.avoiding if use_vhr else tuple(False for _ in robots)
    q = [p.start for p in programs]
    qd = [(0.0, 0.0, 0.0) for _ in robots]
    state = vhr.CellState()
    out_q = np.zeros((n, nrob, 3))
    out_qd = np.zeros((n, nrob, 3))
    out_wp = np.zeros((n, nrob, 3))
    out_wc = np.zeros((n, nrob, 3))
    out_d = np.zeros(n)
    out_dxy = np.zeros(n)
    out_rule = np.full((n, nrob), -1, dtype=np.int64)
    out_hold = np.zeros((n, nrob), dtype=bool)
    out_tcp = np.zeros((n, nrob, 2))
    for i in range(n):
        t = i * dt
        wp = [p.at(t) for p in programs]
        w = tuple(x[0] for x in wp)
        wd = [x[1] for x in wp]
        if any(avoiding):
            cmd, outs, state = vhr.cell_step(
                scenario.params, robots, avoiding, state, tuple(q), tuple(qd), w
            )
        else:
            cmd, outs = w, {}
        # record the state at t_n together with the commands computed from it
        out_q[i] = q
        out_qd[i] = qd
        out_wp[i] = w
        out_wc[i] = cmd
        out_d[i], out_dxy[i] = _closest_pair(robots, q)
        for j in range(nrob):
            out_tcp[i, j] = vhr.arm_segment_world(robots[j], q[j])[1][:2]
            o = outs.get((j, 1 - j)) if nrob == 2 else None
            if o is not None:
                out_rule[i, j] = RULE_CODES[o.rule]
                out_hold[i, j] = o.plane_hold
        # advance: a modified axis servos to its new desired value without feed-forward
        for j in range(nrob):
            rate = tuple(wd[j][ax] if cmd[j][ax] == w[j][ax] else 0.0 for ax in range(3))
            q[j], qd[j] = vhr.robot_step(robots[j], q[j], qd[j], cmd[j], rate, dt)
    return Trajectory(
        t_s=np.arange(n) * dt,
        q=out_q,
        qd=out_qd,
        w_prog=out_wp,
        w_cmd=out_wc,
        distance_m=out_d,
        d_xy_m=out_dxy,
        rule=out_rule,
        plane_hold=out_hold,
        tcp_xy_m=out_tcp,
    )


# --------------------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------------------


def arrival_time_s(traj: Trajectory, j: int, goal: Vec3) -> float:
    """First time after which robot j stays within GOAL_TOL of goal; nan if never."""
    err = np.abs(traj.q[:, j, :] - np.asarray(goal)[None, :])
    inside = np.all(err <= np.asarray(GOAL_TOL)[None, :], axis=1)
    if not inside[-1]:
        return math.nan
    outside = np.flatnonzero(~inside)
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(traj.t_s[k])


def tcp_world(robot: CylindricalRobot, q: np.ndarray) -> np.ndarray:
    """(n, 3) TCP positions in the world for joint rows q (n, 3)."""
    ang = robot.base_yaw_rad + q[:, 0]
    return np.stack(
        [
            robot.base_xy_m[0] + q[:, 2] * np.cos(ang),
            robot.base_xy_m[1] + q[:, 2] * np.sin(ang),
            robot.base_z_m + q[:, 1],
        ],
        axis=1,
    )


def run_metrics(scenario: Scenario, traj: Trajectory) -> dict:
    """Distances, deviation from the programmed path, arrival of each robot."""
    i_min = int(np.argmin(traj.distance_m))
    radii = sum(r.arm_radius_m for r in scenario.robots[:2])
    robots = []
    for j, (rob, prog) in enumerate(zip(scenario.robots, scenario.programs, strict=True)):
        dev = np.abs(traj.q[:, j, :] - traj.w_prog[:, j, :])
        tcp_dev = np.linalg.norm(
            tcp_world(rob, traj.q[:, j, :]) - tcp_world(rob, traj.w_prog[:, j, :]), axis=1
        )
        arrival = arrival_time_s(traj, j, prog.goal)
        robots.append(
            {
                "name": rob.name,
                "max_deviation_phi_rad": float(dev[:, 0].max()),
                "max_deviation_z_m": float(dev[:, 1].max()),
                "max_deviation_r_m": float(dev[:, 2].max()),
                "max_tcp_deviation_m": float(tcp_dev.max()),
                "goal_reached": bool(math.isfinite(arrival)),
                "arrival_s": arrival,
                "programmed_end_s": prog.t_end_s,
                "z_rule_counts": {
                    name: int(np.count_nonzero(traj.rule[:, j] == code))
                    for name, code in RULE_CODES.items()
                },
                "plane_hold_cycles": int(np.count_nonzero(traj.plane_hold[:, j])),
            }
        )
    return {
        "min_distance_m": float(traj.distance_m[i_min]),
        "min_distance_t_s": float(traj.t_s[i_min]),
        "safety_distance_m": scenario.safety_distance_m,
        "below_safety": bool(traj.distance_m[i_min] < scenario.safety_distance_m),
        "capsule_contact": bool(traj.distance_m[i_min] < radii),
        "robots": robots,
    }


def crossing_interval_s(traj: Trajectory) -> tuple[float, float]:
    """First and last time the arms cross in the (x, y) projection (nan, nan if never)."""
    idx = np.flatnonzero(traj.d_xy_m <= 1e-12)
    if idx.size == 0:
        return math.nan, math.nan
    return float(traj.t_s[idx[0]]), float(traj.t_s[idx[-1]])


def first_time_at_least(t: np.ndarray, x: np.ndarray, level: float) -> float:
    """First time x >= level, nan if never."""
    idx = np.flatnonzero(x >= level)
    return float(t[idx[0]]) if idx.size else math.nan


def paper_delay_metrics(scenario: Scenario, with_vhr: Trajectory, without: Trajectory):
    """The seed's fig. 6 in numbers: when robot 2's z passes robot 1's arm height and
    reaches its goal, with and without the VHR, against the (x, y) crossing interval."""
    z1 = scenario.programs[0].goal[1]
    z2_goal = scenario.programs[1].goal[1]
    t = with_vhr.t_s
    cross = crossing_interval_s(with_vhr)
    pass_v = first_time_at_least(t, with_vhr.q[:, 1, 1], z1)
    pass_n = first_time_at_least(without.t_s, without.q[:, 1, 1], z1)
    arr_v = arrival_time_s(with_vhr, 1, scenario.programs[1].goal)
    arr_n = arrival_time_s(without, 1, scenario.programs[1].goal)
    below = with_vhr.q[:, 1, 1] < z1 - scenario.safety_distance_m + 1e-9
    held = np.flatnonzero(with_vhr.rule[:, 1] != RULE_CODES["program"])
    return {
        "z1_level_m": z1,
        "z2_goal_m": z2_goal,
        "xy_crossing_start_s": cross[0],
        "xy_crossing_end_s": cross[1],
        "z2_passes_z1_s_with_vhr": pass_v,
        "z2_passes_z1_s_without_vhr": pass_n,
        "z2_pass_delay_s": pass_v - pass_n,
        "z2_arrival_s_with_vhr": arr_v,
        "z2_arrival_s_without_vhr": arr_n,
        "z2_arrival_delay_s": arr_v - arr_n,
        "z2_below_z1_minus_safety_during_crossing": bool(
            np.all(below[(t >= cross[0]) & (t <= cross[1])]) if math.isfinite(cross[0])
            else True
        ),
        "z2_avoidance_active_s": (
            [float(t[held[0]]), float(t[held[-1]])] if held.size else [math.nan, math.nan]
        ),
    }  # fmt: skip


# --------------------------------------------------------------------------------------
# Independent validation: capsules around the wire models (python-fcl, own GJK)
# --------------------------------------------------------------------------------------


def _check_steps(traj: Trajectory, stride: int) -> np.ndarray:
    n = traj.t_s.size
    idx = set(range(0, n, max(1, int(stride))))
    idx.add(int(np.argmin(traj.distance_m)))
    return np.array(sorted(idx), dtype=np.int64)


def validate_fcl(scenario: Scenario, traj: Trajectory, stride: int = 1) -> dict:
    """Capsule-capsule distances with python-fcl at every `stride`-th sample (and at
    the minimum): `fcl.Capsule(radius, length)` along its local z, centred, placed on
    each wire model. Compares wire distance = capsule distance + both radii with our
    own segment distance."""
    try:
        import fcl
    except ImportError as exc:  # optional at use: the package depends on it anyway
        raise RuntimeError("python-fcl is missing: pip install python-fcl") from exc
    rob = scenario.robots[:2]
    req = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=True)
    steps = _check_steps(traj, stride)
    caps = [fcl.Capsule(r.arm_radius_m, r.arm_length_m) for r in rob]
    fcl_wire = np.zeros(steps.size)
    for n_i, i in enumerate(steps):
        objs = []
        for j in range(2):
            phi, z, r = traj.q[i, j]
            ang = rob[j].base_yaw_rad + phi
            c, s = math.cos(ang), math.sin(ang)
            mid_r = r - 0.5 * rob[j].arm_length_m
            centre = np.array(
                [rob[j].base_xy_m[0] + mid_r * c, rob[j].base_xy_m[1] + mid_r * s,
                 rob[j].base_z_m + z]
            )  # fmt: skip
            # rotation taking local z onto the horizontal arm direction (c, s, 0)
            rot = np.array([[0.0, -s, c], [0.0, c, s], [-1.0, 0.0, 0.0]])
            objs.append(fcl.CollisionObject(caps[j], fcl.Transform(rot, centre)))
        res = fcl.DistanceResult()
        d = fcl.distance(objs[0], objs[1], req, res)
        fcl_wire[n_i] = d + rob[0].arm_radius_m + rob[1].arm_radius_m
    own = traj.distance_m[steps]
    # fcl's capsule distance is meaningful only while the capsules are apart
    apart = fcl_wire - rob[0].arm_radius_m - rob[1].arm_radius_m > 0.0
    diff = np.abs(fcl_wire - own)[apart]
    return {
        "backend": "python-fcl capsules",
        "samples": int(steps.size),
        "min_wire_distance_m": float(fcl_wire.min()),
        "min_capsule_distance_m": float(
            fcl_wire.min() - sum(r.arm_radius_m for r in rob)
        ),
        "max_abs_diff_to_own_m": float(diff.max()) if diff.size else math.nan,
        "below_safety": bool(fcl_wire.min() < scenario.safety_distance_m),
    }


def validate_gjk(scenario: Scenario, traj: Trajectory, stride: int = 1) -> dict | None:
    """The same check with the project's own GJK (`kinect2hull.collision`), if present
    and usable; None otherwise."""
    try:
        from ..collision import Capsule, signed_distance
    except ImportError:
        return None
    rob = scenario.robots[:2]
    steps = _check_steps(traj, stride)
    wire = np.zeros(steps.size)
    for n_i, i in enumerate(steps):
        shapes = []
        for j in range(2):
            p0, p1 = vhr.arm_segment_world(rob[j], tuple(traj.q[i, j]))
            shapes.append(Capsule(np.array(p0), np.array(p1), rob[j].arm_radius_m))
        c = signed_distance(shapes[0], shapes[1], backend="gjk")
        wire[n_i] = c.distance + rob[0].arm_radius_m + rob[1].arm_radius_m
    own = traj.distance_m[steps]
    return {
        "backend": "kinect2hull.collision gjk capsules",
        "samples": int(steps.size),
        "min_wire_distance_m": float(wire.min()),
        "min_capsule_distance_m": float(wire.min() - sum(r.arm_radius_m for r in rob)),
        "max_abs_diff_to_own_m": float(np.abs(wire - own).max()),
        "below_safety": bool(wire.min() < scenario.safety_distance_m),
    }


# --------------------------------------------------------------------------------------
# Runs
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PaperResult:
    scenario: Scenario
    with_vhr: Trajectory
    without_vhr: Trajectory
    metrics: dict


def run_paper(validate_stride: int = 1) -> PaperResult:
    """The seed's example with and without the VHR, with metrics and validation."""
    sc = paper_scenario()
    tv = simulate(sc, use_vhr=True)
    tn = simulate(sc, use_vhr=False)
    m = {
        "scenario": "paper",
        "dt_s": sc.params.dt_s,
        "with_vhr": run_metrics(sc, tv),
        "without_vhr": run_metrics(sc, tn),
        "delay": paper_delay_metrics(sc, tv, tn),
        "validation": {"fcl": validate_fcl(sc, tv, validate_stride)},
    }
    g = validate_gjk(sc, tv, validate_stride)
    if g is not None:
        m["validation"]["gjk"] = g
    m["min_distance_m"] = m["with_vhr"]["min_distance_m"]
    m["safety_distance_m"] = sc.safety_distance_m
    return PaperResult(sc, tv, tn, m)


def random_matrix(
    n: int,
    seed: int,
    both_avoid: bool = True,
    validate_stride: int = 10,
    validate: bool = True,
) -> dict:
    """n seeded random scenarios, each with and without the VHR.

    Returns a summary (counts below the safety distance, capsule contacts, goals
    reached, delays, deviations) and one row per scenario.
    """  # noqa: D401
    rows = []
    for i in range(int(n)):
        sc = random_scenario(seed, i, both_avoid=both_avoid)
        tv = simulate(sc, use_vhr=True)
        tn = simulate(sc, use_vhr=False)
        mv, mn = run_metrics(sc, tv), run_metrics(sc, tn)
        row = {
            "index": i,
            "min_distance_m_with_vhr": mv["min_distance_m"],
            "min_distance_m_without_vhr": mn["min_distance_m"],
            "below_safety_with_vhr": mv["below_safety"],
            "below_safety_without_vhr": mn["below_safety"],
            "capsule_contact_without_vhr": mn["capsule_contact"],
            "goal_reached_with_vhr": all(r["goal_reached"] for r in mv["robots"]),
            "delay_s": max(
                rv["arrival_s"] - rn["arrival_s"]
                for rv, rn in zip(mv["robots"], mn["robots"], strict=True)
            ),
            "max_tcp_deviation_m": max(r["max_tcp_deviation_m"] for r in mv["robots"]),
            "max_deviation_z_m": max(r["max_deviation_z_m"] for r in mv["robots"]),
            "plane_hold_cycles": sum(r["plane_hold_cycles"] for r in mv["robots"]),
        }
        if validate:
            f = validate_fcl(sc, tv, validate_stride)
            row["fcl_min_wire_distance_m"] = f["min_wire_distance_m"]
            row["fcl_max_abs_diff_m"] = f["max_abs_diff_to_own_m"]
            g = validate_gjk(sc, tv, validate_stride)
            if g is not None:
                row["gjk_min_wire_distance_m"] = g["min_wire_distance_m"]
                row["gjk_max_abs_diff_m"] = g["max_abs_diff_to_own_m"]
        rows.append(row)
    return {"summary": summarise_matrix(rows, seed, both_avoid), "runs": rows}


def summarise_matrix(rows: list[dict], seed: int, both_avoid: bool) -> dict:
    """Counts and distributions of a random matrix."""

    def arr(key):
        return np.array([r[key] for r in rows], dtype=np.float64)

    delay = arr("delay_s")
    dev = arr("max_tcp_deviation_m")
    ok = np.isfinite(delay)
    s = {
        "n": len(rows),
        "seed": int(seed),
        "both_avoid": bool(both_avoid),
        "with_vhr": {
            "n_below_safety": int(sum(r["below_safety_with_vhr"] for r in rows)),
            "below_safety_indices": [
                r["index"] for r in rows if r["below_safety_with_vhr"]
            ],
            "min_distance_m": float(arr("min_distance_m_with_vhr").min()),
            "n_goal_reached": int(sum(r["goal_reached_with_vhr"] for r in rows)),
            "delay_s_median": float(np.median(delay[ok])) if ok.any() else math.nan,
            "delay_s_max": float(delay[ok].max()) if ok.any() else math.nan,
            "max_tcp_deviation_m_median": float(np.median(dev)),
            "max_tcp_deviation_m_max": float(dev.max()),
            "n_with_plane_hold": int(sum(r["plane_hold_cycles"] > 0 for r in rows)),
        },
        "without_vhr": {
            "n_below_safety": int(sum(r["below_safety_without_vhr"] for r in rows)),
            "n_capsule_contact": int(sum(r["capsule_contact_without_vhr"] for r in rows)),
            "min_distance_m": float(arr("min_distance_m_without_vhr").min()),
        },
    }
    if rows and "fcl_min_wire_distance_m" in rows[0]:
        s["with_vhr"]["fcl_min_wire_distance_m"] = float(
            arr("fcl_min_wire_distance_m").min()
        )
        s["with_vhr"]["fcl_max_abs_diff_m"] = float(np.nanmax(arr("fcl_max_abs_diff_m")))
    if rows and "gjk_min_wire_distance_m" in rows[0]:
        s["with_vhr"]["gjk_min_wire_distance_m"] = float(
            arr("gjk_min_wire_distance_m").min()
        )
        s["with_vhr"]["gjk_max_abs_diff_m"] = float(np.nanmax(arr("gjk_max_abs_diff_m")))
    return s
