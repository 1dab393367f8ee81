"""What each scenario key means, for the generated reference (docs/scenario-keys.md) and
the JSON Schema (docs/scenario.schema.json). Keyed by dotted path, ``N`` for an index into
an array of tables. A test checks that every key of the schema has a meaning here and
that nothing here names a key the schema does not have."""
from zswarm.protocol import attacks, laws
from zswarm.protocol.links import faults, models

LINK = faults.meanings()      # each fault module's own (zswarm.protocol.links.faults)

MEANINGS = {
    "name": "the scenario's name (in run ids, summaries and file names)",
    "description": "free text",
    "dt_s": "simulated time of one tick (the realtime clock's wall period too)",
    "max_time_s": "simulated time after which the run ends as timeout",
    "seed": "seed of every link-fault decision (--seed overrides it)",
    "clock": "lockstep (deterministic: a tick waits for every command) or realtime (wall rate 1/dt)",
    "target.position_m": "where the formation goes (its centroid; the leader for leader-follower laws)",
    "target.tolerance_m": "arrival: distance of the centroid (or leader) from the target",
    "obstacles": "discs the robots must avoid",
    "obstacles.N.center_m": "centre of obstacle N",
    "obstacles.N.radius_m": "radius of obstacle N",
    "robot.radius_m": "every robot's disc radius (collisions, clearances, lost robots as obstacles)",
    "robot.max_speed_mps": "speed limit |v|, applied by the world",
    "robot.max_omega_radps": "turn-rate limit |omega|, applied by the world",
    "robot.max_accel_mps2": "limit on |alpha|, the commanded translational acceleration",
    "robot.max_angular_accel_radps2": "limit on |beta|, the commanded angular acceleration",
    "robot.sensing_radius_m": ("range sensor: other robots within it are reported to a robot (0: off, and "
                               "with the safety filter on every robot then hears every pose); unset: "
                               "the filter's first-sight range (refused shorter), 2 m without the filter"),
    "robots": "the robots, one table each",
    "robots.N.id": "robot id (a positive integer, unique)",
    "robots.N.start_m": "start position",
    "robots.N.heading_rad": "start heading, counter-clockwise from +x",
    "robots.N.offset_m": "slot in the formation frame (formation.shape = \"offsets\")",
    "formation.law": ("control law: " + ", ".join(law.meaning for law in laws.declared().values())
                      + ", or package.module:function (ours: one file each in zswarm.agents.laws)"),
    "formation.shape": "desired shape: polygon, line, wedge, grid, offsets, or lphi (leader-follower slots)",
    "formation.side_m": "spacing of the shape (a polygon's side)",
    "formation.columns": "grid width (formation.shape = \"grid\"; default: about sqrt(N))",
    "formation.neighbours": "nearest slots each robot is bound to in formations of 5 or more (0: every pair)",
    "formation.leader": "the formation leader (leader-follower laws)",
    "formation.assign": ("optimal: each robot takes the slot of the assignment that minimises the sum of "
                         "squared start-to-slot distances (CAPT: straight paths do not cross), the slots "
                         "placed at the starts' centroid facing the target (a named shape's slots, or the "
                         "offsets given); ids: robot N takes slot N, each robot its own offset_m"),
    "formation.reflection": ("forbid: an area term on the graph's triangles makes the shape, not its mirror "
                             "image, the formation's rest (potential law); allow: distances only, as in "
                             "the paper"),
    "formation.followers": "leader-follower slots, one table per follower",
    "formation.followers.N.id": "the follower",
    "formation.followers.N.leader": "whom it follows (the formation leader or another follower)",
    "formation.followers.N.l_m": "desired distance l from its leader to its reference point (> lphi_d_m)",
    "formation.followers.N.phi_rad": "desired bearing phi at the leader, counter-clockwise from its heading",
    "gains.pair_k": "K_ij of the pair potential (eq. 6)",
    "gains.obstacle_swirl": "share of an obstacle's push turned along its surface, toward the side of "
                            "the obstacle-target line the robot is on (0: off; not a gradient)",
    "gains.occlusion_m": "an edge whose line of sight passes within this gap of an obstacle's "
                         "surface is weakened, to nothing where it cuts the obstacle (0: off)",
    "gains.lphi_min_speed_mps": "the slowest a follower is driven (0: it never reverses; "
                                "-robot.max_speed_mps or below: the paper's law, reversing allowed)",
    "gains.area_k": "K_a of the triangles' area term (formation.reflection = \"forbid\")",
    "gains.k1": "k1 of law (11): speed damping",
    "gains.k2": "k2 of law (11): heading-error stiffness",
    "gains.k3": "k3 of law (11): heading-rate damping",
    "gains.target_k": "K_t: the target's pull (bounded by it)",
    "gains.target_soft_m": "s: the target potential is a spring of stiffness K_t/s within s",
    "gains.obstacle_k": "K_o: an obstacle's push at contact",
    "gains.obstacle_influence_m": "rho0: surface gap beyond which an obstacle does not push",
    "gains.safety_k": "K_s: bounded robot-robot repulsion (0: off)",
    "gains.safety_distance_m": "distance within which the safety repulsion acts",
    "gains.force_dead_band": "|F| below which the heading is held (e means something only above it)",
    "gains.phi_ddot_max_radps2": "bound on phi'' in law (11)",
    "gains.phi_ddot_tau_s": "time constant of the filter on phi''",
    "gains.lphi_a1": "a1 of eq. (5): l' = a1 (l_d - l)",
    "gains.lphi_a2": "a2 of eq. (5): phi' = a2 (phi_d - phi)",
    "gains.lphi_d_m": "d: the follower's reference point ahead of its axle centre",
    "gains.lphi_inner_k_v": "inner loop alpha = k_v (v2 - v) tracking l-phi's v2",
    "gains.lphi_inner_k_omega": "inner loop beta = k_omega (omega2 - omega) tracking l-phi's omega2",
    "gains.blend_weight": "combined law: the potential law's weight deep inside an obstacle's region",
    "gains.blend_ramp_m": "combined law: depth over which the weight rises (smoothstep)",
    "arrival.speed_tolerance_mps": "arrival: every robot slower than this",
    "arrival.formation_tolerance_m": "arrival (potential law): largest edge error",
    "arrival.lphi_l_tolerance_m": "arrival (leader-follower): every |l - l_d|",
    "arrival.lphi_phi_tolerance_rad": "arrival (leader-follower): every |phi - phi_d|",
    "arrival.stall_s": ("end the run as stalled when neither the distance to the target nor the formation "
                        "error has fallen for this long (0: never)"),
    "safety.filter": ("barrier: each robot changes its law's command as little as possible to keep a "
                      "safety barrier with every robot it senses or hears and every obstacle (Wang, Ames "
                      "& Egerstedt 2017); off: the law's command as it is"),
    "safety.gamma_per_s": "the barrier's class-K gain: h' >= -gamma h",
    "safety.margin_m": "distance kept beyond contact by the barrier",
    "safety.point_m": ("the I/O linearisation point this far ahead of the axle is the barrier's double "
                       "integrator"),
    "safety.brake_share": ("in (0, 1]: share of the smaller of max_accel and point_m x max_angular_accel "
                           "each robot keeps for braking in any direction (the filter keeps it in the "
                           "states where its actuators can)"),
    "safety.trust": ("off; check: each robot cross-checks its neighbours' claimed poses against "
                     "the limits of motion and its range sensor, and drops one caught lying from "
                     "its formation and law (zswarm.agents.trust); resilient: check, and the "
                     "potential law also trims, on each axis, the trust_f largest and trust_f "
                     "smallest neighbour contributions (W-MSR) over a (2 trust_f + 1)-robust "
                     "formation graph (zswarm.agents.wmsr)"),
    "safety.trust_f": ("under trust = 'resilient': how many liars the trimming is built for, the "
                       "contributions it drops on each side of each axis (0: none, check alone)"),
    **{f"network.{k}": v + " (every link)" for k, v in LINK.items()},
    "network.links": "per-link overrides of the [network] faults",
    "network.links.N.from": "the link's sender",
    "network.links.N.to": "the link's receiver",
    **{f"network.links.N.{k}": v for k, v in LINK.items()},
    "network.partitions": "timed cuts between groups of robots",
    "network.partitions.N.groups": "two or more lists of robot ids; links between groups are cut",
    "network.partitions.N.start_s": "poses taken from this simulated time on are cut",
    "network.partitions.N.end_s": "... until this one (exclusive)",
    **models.meanings(),
    **attacks.MEANINGS,
    "params": "a free table for a user's law (setup.params)",
    "runtime.liveness_timeout_s": "a robot silent this long is declared lost",
    "runtime.robot_lease_ms": "Zenoh lease of a robot's session (a hung robot's token goes after it)",
    "runtime.world_lease_ms": ("Zenoh lease of the world's session: robots keep a stopped world "
                               "(SIGSTOP, a frozen VM) this long, then it is gone"),
    "runtime.ready_timeout_s": "how long every process may take to come up",
    "runtime.status_every_ticks": "the world's progress status rate",
    "runtime.flush_every_ticks": "files flushed and robots' reports sent every this many ticks",
    "runtime.trace": "keep timestamps along the tick (summary.json trace; zswarm bench --trace)",
}

_MODEL_UNITS = models.units()
UNITS = (("_radps2", "rad/s^2"), ("_mps2", "m/s^2"), ("_radps", "rad/s"), ("_mps", "m/s"),
         ("_rad", "rad"), ("_ms", "ms"), ("_m", "m"), ("_s", "s"))


def unit_of(key: str) -> str:
    """The unit a key's name carries ("" for none); a link model's keys, the unit it names."""
    if key in _MODEL_UNITS:
        return _MODEL_UNITS[key]
    for suffix, unit in UNITS:
        if key.endswith(suffix):
            return unit
    return ""
