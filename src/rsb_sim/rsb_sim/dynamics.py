"""Barrel-robot plant of thesis section 4.4.1: LM18245 current drive (eq. 4-18), motor shaft (eq. 4-19, 4-20) and frame dynamics (eq. 4-21 ... 4-33).

Vectorized over N barrels. All quantities are on the wheel side of the drive chain, as in the
thesis after eq. 4-24: beta = beta_motor * k (torque and back-EMF constant), c = c_motor * k^2
(viscous), tau_c = tau_cmotor * k (Coulomb). Per step of dt (>= 1 kHz):

1. eq. 4-18: commanded current i = cmd * C_H with C_H = (V_ref/16) (4000/R_s), limited in
   magnitude by (Vcc - back-EMF)/R where the back-EMF is beta * omega in the driving direction;
2. wheel torques: beta i, the viscous c omega (implicit, below) and Coulomb friction, which
   opposes motion with tau_c and holds a wheel at rest while |beta i| <= tau_c (stick); a wheel
   whose rate would cross zero in a step sticks there instead of chattering (this keeps the
   integrator stable at the discontinuity);
3. eq. 4-31/4-32: wheel accelerations through the mixing matrix
   [[a+b, a-b], [a-b, a+b]] with a = 1/(m r^2), b = D^2/(4 J r^2); the viscous term is
   integrated implicitly (semi-implicit Euler), the rest explicitly;
4. pose: the ground displacement of each wheel (true radii, slip) over the step is turned into
   the exact constant-curvature arc (REP-103: yaw counter-clockwise, right wheel faster turns left).

The step loop is compiled with numba when it is installed (it is pinned in requirements.txt): at
1 kHz the per-step interpreter overhead, not the arithmetic, bounds small fleets.

Backlash (thesis 6.2.1 blames it for the right wheel's oscillation): the encoder sits on the
motor side of the chain; with the motor's inertia neglected (as the thesis does after eq. 4-19)
the motor side slams across the gap whenever the motor torque reverses, so the encoder reads the
wheel angle plus +-backlash/2 on the side of the last torque direction.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from rsb_common.scenario import RobotParams

H_BRIDGE_MAX = 15  # LM18245 4-bit DAC plus direction: integer inputs -15..15


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters; defaults identified against the thesis root locus (scripts/rsb experiment rootlocus)."""
    mass: float = 11.0                # kg, robot with barrel (thesis 2.3.1: under 12 kg)
    wheel_radius: float = 0.10        # m (thesis 2.3.2: 20 cm wheels)
    track_width: float = RobotParams.track_width   # m, D; not given in the thesis, chosen for a 0.5 m base
    yaw_inertia: float = 0.3934       # kg m^2, J about the wheel axle centre (identified)
    viscous: float = 2.304            # N m s/rad, c at the wheel (identified)
    torque_constant: float = 1.215    # N m/A = V s/rad, beta at the wheel (identified with C_H fixed)
    coulomb: float = 1.0              # N m, tau_c at the wheel
    vcc: float = 12.0                 # V, 12 V lead-acid battery (thesis 2.3.3)
    winding_resistance: float = 0.5   # ohm, R of eq. 4-18
    v_ref_dac: float = 5.0            # V, LM18245 DAC reference
    r_sense: float = 1105.0           # ohm, LM18245 current-sense resistor R_s
    backlash_left: float = 0.0        # rad, drive-chain play of the left wheel (0 = none)
    backlash_right: float = 0.0       # rad, of the right wheel (the thesis's oscillating one, 6.2.1)
    counts_per_revolution: int = 2000 # encoder counts per wheel revolution (on the motor side, see module doc)

    @property
    def amps_per_step(self) -> float:
        """C_H of eq. 4-40: current per unit of H-bridge input."""
        return (self.v_ref_dac / 16.0) * (4000.0 / self.r_sense)


@dataclass(frozen=True)
class OdometryErrors:
    """Physically meaningful sources of dead-reckoning error and of run-to-run spread: zero = ideal.

    The controller dead-reckons with the nominal wheel radius and track; the plant moves with
    these true values. radius_scale is the effective rolling radius under load against the
    nominal one (tyre deflection, tread); radius_scale_std its spread from one run or robot to
    the next (surface, tyre pressure), drawn once per barrel; radius_mismatch the left/right
    difference; track_error the effective contact track against the nominal; slip_per_metre a
    random walk of each wheel's ground travel. creep is longitudinal slip common to both wheels:
    the robot's centre travels (1 + creep) times its wheels' mean ground travel while the heading
    follows the wheels' difference (the robot skids along its path or drags, by surface); of all
    sources it is the one that moves the end point along the path. coulomb_std and vcc_std
    spread the friction per wheel and the battery voltage (state of charge) per run;
    coulomb_common_std spreads the friction of both wheels together per run (surface, temperature).
    """
    radius_scale: float = 0.0         # relative: true mean radius = r (1 + e)
    radius_scale_std: float = 0.0     # relative, 1 sigma, drawn per barrel at start
    radius_mismatch: float = 0.0      # relative: true r_L = r (1 + e/2), r_R = r (1 - e/2)
    track_error: float = 0.0          # relative: true D = D_nominal (1 + e)
    slip_per_metre: float = 0.0       # m per sqrt(m): random ground slip of each wheel, a random walk in distance
    coulomb_std: float = 0.0          # relative, 1 sigma, per wheel, drawn per barrel: spread of the Coulomb friction
    creep: float = 0.0                # relative: centre travel = (1 + creep) x the wheels' mean ground travel
    creep_std: float = 0.0            # relative, 1 sigma, drawn per barrel at start
    vcc_std: float = 0.0              # V, 1 sigma, drawn per barrel at start: battery state of charge
    coulomb_common_std: float = 0.0   # relative, 1 sigma, drawn per barrel, common to both wheels (surface, grease temperature)
    seed: int = 0


def param_defaults() -> dict:
    """ROS parameter names and defaults of the plant: 'plant.<field>' and 'odometry.<field>'."""
    out = {f"plant.{k}": v for k, v in asdict(PlantParams()).items()}
    out.update({f"odometry.{k}": v for k, v in asdict(OdometryErrors()).items() if k != "seed"})
    return out


def params_from_flat(flat: dict, seed: int = 0) -> tuple[PlantParams, OdometryErrors]:
    """PlantParams and OdometryErrors from 'plant.*' / 'odometry.*' entries (missing ones keep defaults)."""
    def pick(cls, prefix):
        names = {f.name: f.type for f in fields(cls)}
        return {k[len(prefix):]: (int(v) if names[k[len(prefix):]] == "int" else float(v))
                for k, v in flat.items() if k.startswith(prefix) and k[len(prefix):] in names}
    return PlantParams(**pick(PlantParams, "plant.")), OdometryErrors(**pick(OdometryErrors, "odometry."), seed=seed)


@dataclass
class _Faults:
    motor_off: np.ndarray          # (N,) bool: H-bridge power cut
    wheel_frozen: np.ndarray       # (N, 2) bool: wheel locked
    slip_extra: np.ndarray         # (N,) extra slip, m per sqrt(m) (burst)


def h_bridge_current(cmd: float, omega: float, amps_per_step: float, vcc: float, beta: float,
                     resistance: float) -> float:
    """eq. 4-18: commanded current of one wheel, limited by (Vcc - back-EMF)/R in the driving direction."""
    want = cmd * amps_per_step
    direction = (cmd > 0) - (cmd < 0)
    available = max(vcc - direction * beta * omega, 0.0) / resistance
    return direction * available if abs(want) > available else want


def _advance(n_steps, dt, pose, angle, rate, gap, cmd, motor_off, frozen, radius, track, mix, inv, consts,
             supply, coulombs, slip, normals, current, saturated):
    """n_steps of the plant for every barrel, in place. One loop, compiled by numba when available."""
    amps, beta, resistance, visc, backlash_l, backlash_r = consts
    n = pose.shape[0]
    drive = np.empty(2)
    applied = np.empty(2)          # torque on the wheel side before friction
    force = np.empty(2)
    new = np.empty(2)
    for s in range(n_steps):
        for b in range(n):
            for w in range(2):
                coulomb = coulombs[b, w]
                c = 0.0 if motor_off[b] else cmd[b, w]
                i = h_bridge_current(c, rate[b, w], amps, supply[b], beta, resistance)
                current[b, w] = i
                saturated[b, w] = abs(i) < abs(c) * amps - 1e-12
                drive[w] = beta * i
                applied[w] = drive[w]
                om = rate[b, w]
                # Coulomb friction opposes motion; at rest it cancels the drive up to tau_c (stick).
                if om != 0.0:
                    force[w] = applied[w] - coulomb * ((om > 0) - (om < 0))
                else:
                    force[w] = applied[w] - min(max(applied[w], -coulomb), coulomb)
            # eq. 4-31/4-32, viscous term implicit: (I + dt c M) w' = w + dt M (drive + friction)
            r0 = rate[b, 0] + dt * (mix[0, 0] * force[0] + mix[0, 1] * force[1])
            r1 = rate[b, 1] + dt * (mix[1, 0] * force[0] + mix[1, 1] * force[1])
            new[0] = inv[0, 0] * r0 + inv[0, 1] * r1
            new[1] = inv[1, 0] * r0 + inv[1, 1] * r1
            ds = 0.0
            dyaw = 0.0
            for w in range(2):
                om = rate[b, w]
                # a wheel whose rate would cross zero sticks there unless the drive breaks it away
                if om != 0.0 and (new[w] > 0) != (om > 0) and abs(applied[w]) <= coulombs[b, w]:
                    new[w] = 0.0
                # a wheel at rest stays there while static friction can hold it against its own drive
                # and the other wheel's force coupled through the frame (mixing matrix)
                if om == 0.0 and new[w] != 0.0:
                    need = applied[w] + mix[w, 1 - w] / mix[w, w] * force[1 - w]
                    if abs(need) <= coulombs[b, w]:
                        new[w] = 0.0
                if frozen[b, w]:
                    new[w] = 0.0
                dtheta = (om + new[w]) * 0.5 * dt            # trapezoidal angle increment
                rate[b, w] = new[w]
                angle[b, w] += dtheta
                if (backlash_r if w == 1 else backlash_l) > 0.0 and drive[w] != 0.0:
                    gap[b, w] = 1.0 if drive[w] > 0 else -1.0
                ground = radius[b, w] * dtheta               # wheel travel on the ground
                if slip[b, 0] > 0.0:
                    ground += normals[s, b, w] * slip[b, 0] * np.sqrt(abs(ground))
                ds += 0.5 * ground
                dyaw += (ground if w == 1 else -ground) / track
            ds *= 1.0 + slip[b, 1]                           # creep: common mode, the heading keeps
            # constant-curvature arc over the step: chord at the mid-step heading
            half = 0.5 * dyaw
            chord = ds * (np.sin(half) / half if abs(half) > 1e-12 else 1.0)
            heading = pose[b, 2] + half
            pose[b, 0] += chord * np.cos(heading)
            pose[b, 1] += chord * np.sin(heading)
            yaw = pose[b, 2] + dyaw
            pose[b, 2] = np.arctan2(np.sin(yaw), np.cos(yaw))


try:   # the per-step Python overhead dominates small fleets at 1 kHz: compile the loop
    from numba import njit
    h_bridge_current = njit(cache=True)(h_bridge_current)
    _advance = njit(cache=True)(_advance)
    JIT = True
except ImportError:  # same code, interpreted (slow but identical results)
    JIT = False


class BarrelPlant:
    """State per barrel: pose (x, y, yaw), wheel angles and rates (left, right), backlash side."""

    def __init__(self, poses, params: PlantParams = PlantParams(), errors: OdometryErrors = OdometryErrors()):
        self.p, self.errors = params, errors
        self.pose = np.array(poses, dtype=float).reshape(-1, 3)
        n = len(self.pose)
        self.wheel_angle = np.zeros((n, 2))
        self.wheel_rate = np.zeros((n, 2))
        self.command = np.zeros((n, 2))
        self.current = np.zeros((n, 2))
        self.gap_side = np.zeros((n, 2))        # -1, 0, +1: side of the backlash gap the motor is on
        self.saturated = np.zeros((n, 2), bool) # current limited by the back-EMF this step
        self.faults = _Faults(np.zeros(n, bool), np.zeros((n, 2), bool), np.zeros(n))
        r = params.wheel_radius
        self.rng = np.random.default_rng(errors.seed)
        scale = 1.0 + errors.radius_scale + errors.radius_scale_std * self.rng.standard_normal(n)
        self.true_radius = r * scale[:, None] * np.array([1 + errors.radius_mismatch / 2,
                                                          1 - errors.radius_mismatch / 2])
        self.true_track = params.track_width * (1 + errors.track_error)
        a = 1.0 / (params.mass * r * r)
        b = params.track_width ** 2 / (4.0 * params.yaw_inertia * r * r)
        self.mixing = np.array([[a + b, a - b], [a - b, a + b]])
        self._dt = None
        self._consts = np.array([params.amps_per_step, params.torque_constant,
                                 params.winding_resistance, params.viscous, params.backlash_left,
                                 params.backlash_right])
        self.coulomb = params.coulomb * np.maximum(1.0 + errors.coulomb_std * self.rng.standard_normal((n, 2)), 0.0)
        self._no_normals = np.zeros((1, n, 2))
        self.creep = errors.creep + errors.creep_std * self.rng.standard_normal(n)
        self.supply = params.vcc + errors.vcc_std * self.rng.standard_normal(n)
        if errors.coulomb_common_std > 0.0:      # drawn last and only when on, so the other draws keep their seeds
            common = np.maximum(1.0 + errors.coulomb_common_std * self.rng.standard_normal(n), 0.0)
            self.coulomb = self.coulomb * common[:, None]

    @property
    def n(self) -> int:
        return len(self.pose)

    def set_command(self, index: int, left: int, right: int) -> None:
        """Latch one barrel's H-bridge inputs (already checked integers; clipped to the driver's range)."""
        self.command[index] = np.clip((left, right), -H_BRIDGE_MAX, H_BRIDGE_MAX)

    def _implicit(self, dt: float) -> np.ndarray:
        if self._dt != dt:
            self._dt = dt
            self._inv = np.linalg.inv(np.eye(2) + dt * self.p.viscous * self.mixing)
        return self._inv

    def step(self, dt: float) -> None:
        """Advance every barrel by dt seconds."""
        self.advance(1, dt)

    def advance(self, n_steps: int, dt: float) -> None:
        """Advance every barrel by n_steps steps of dt with the commands held (one compiled call)."""
        if n_steps <= 0:
            return
        f = self.faults
        slip = np.column_stack([self.errors.slip_per_metre + f.slip_extra, self.creep])
        normals = (self.rng.normal(0.0, 1.0, (n_steps, self.n, 2)) if np.any(slip[:, 0] > 0)
                   else self._no_normals)
        _advance(int(n_steps), float(dt), self.pose, self.wheel_angle, self.wheel_rate, self.gap_side,
                 self.command, f.motor_off, f.wheel_frozen, self.true_radius, float(self.true_track), self.mixing,
                 self._implicit(dt), self._consts, self.supply, self.coulomb, slip, normals, self.current, self.saturated)

    def twist(self):
        """Forward speed (m/s) and yaw rate (rad/s) per barrel."""
        g = self.true_radius * self.wheel_rate
        return (g[:, 0] + g[:, 1]) / 2.0, (g[:, 1] - g[:, 0]) / self.true_track

    def encoder_angle(self) -> np.ndarray:
        """Angle the encoders see (N, 2): wheel angle plus the backlash offset."""
        return self.wheel_angle + self.gap_side * (np.array([self.p.backlash_left, self.p.backlash_right]) / 2.0)

    def encoder_counts(self) -> np.ndarray:
        """Cumulative encoder counts (N, 2), quantized toward minus infinity."""
        return np.floor(self.encoder_angle() / (2 * np.pi) * self.p.counts_per_revolution).astype(np.int64)

    def encoder_reading(self):
        """(counts, wheel angles the counts stand for) as a barrel receives them in WheelState."""
        counts = self.encoder_counts()
        return counts, counts * (2 * np.pi / self.p.counts_per_revolution)

    # -- fault injection ----------------------------------------------------------------------
    def displace(self, index: int, pose) -> None:
        """Move a barrel instantly (struck by a car); its wheels keep their angles."""
        self.pose[index] = pose
