"""The Scenario: every physical constant and modelling choice of one UAV NOMA-mmWave network."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from ..errors import as_float, check_count

DISTANCE_METRICS = ("euclidean", "reference_code")
LOS_MODELS = ("always", "al_hourani")
PAIRINGS = ("index", "near_far")
TIMINGS = ("post_move", "pre_move")
REWARDS = ("paper", "reference_code")
OBSERVATIONS = ("paper", "reference_code")
#: The observation layouts that read path gains (an obs_state 'current' one then needs the next position's).
GAIN_OBSERVATIONS = ("paper",)
OBS_STATES = ("rates", "current")
#: Transmit powers the simulator accepts, dBm: the EE sweep's -20..80 with margin.
POWER_DBM_RANGE = (-100.0, 100.0)
#: Most a link's SNR may reach at 1 m, dB (P_T + antenna gain + gain_const - noise and noise figure):
#: float32 overflows at 385 dB, and the env's rates turned to inf and NaN from 387 dB on
#: (reference_code with noise_dbm lowered in 10 dB steps, ad hoc); the presets give 53-58 dB at 20 dBm.
MAX_SNR_DB = 300.0
#: Most users a scenario takes: 8 clusters, 2,048 actions. `prosky evaluate oracle --scenario
#: random_layout --num-users N` took 10.7 s and 0.68 GB here at N = 16, 19.6 s and 1.35 GB at 17 (one
#: more cluster); 40 users would need 8 * 2^20 actions.
MAX_USERS = 16
#: Largest reward weight (w_r, w_s, w_u): the trainer sums 300 steps' rewards in float32, which a weight
#: of about 6e34 overflows; 1e6 leaves room for any number of users.
MAX_REWARD_WEIGHT = 1e6


@dataclass(frozen=True)
class Scenario:
    """One network: area, users, UAV limits, radio constants, reward and observation choices.

    Positions are metres; the area is the square [area_min, area_max]^2 in x and y. Construct through
    `prosky.sim.presets` or directly; every field is validated and a bad value raises ValueError
    naming the field and the rule.
    """

    name: str = "custom"
    """Label used in logs and run folders."""
    users: tuple[tuple[float, float], ...] = ((4.0, 15.0), (-44.0, -49.0), (-5.0, 21.0), (47.0, 49.0))
    """Ground-user (x, y) positions in metres."""
    area_min: float = -50.0
    """Lowest x and y the UAV may take, metres."""
    area_max: float = 50.0
    """Highest x and y the UAV may take, metres."""
    start: tuple[float, float, float] = (0.0, 0.0, 50.0)
    """UAV start position (x, y, h) in metres."""
    h_min: float = 10.0
    """Lowest UAV altitude h0, metres (> 0)."""
    h_max: float = math.inf
    """Highest UAV altitude, metres (inf: unbounded, as in the paper and the published code)."""
    step_xy: float = 1.0
    """Move per step on x and on y, metres (every step moves +-step_xy on both)."""
    step_h: float = 1.0
    """Move per step on h, metres (every step moves +-step_h)."""
    alpha_init: float = 0.5
    """Initial power share of each two-user cluster's first user (dimensionless, in [0, 1])."""
    alpha_step: float = 0.01
    """Change of each cluster's share per step (dimensionless)."""
    power_dbm: float = 20.0
    """Transmit power P_T per cluster resource, dBm."""
    noise_dbm: float = -84.0
    """Thermal noise power sigma^2 over the band, dBm."""
    noise_figure_db: float = 0.0
    """Receiver noise figure added to the thermal noise, dB (the published code uses 5 dB)."""
    gain_const: float = 10.0**-6.4
    """LoS path-gain constant C in g = C d^-a (linear, at 1 m; 10^-6.4 at 28 GHz)."""
    path_loss_exp: float = 2.0
    """LoS path-loss exponent a (dimensionless)."""
    nlos_gain_const: float = 10.0**-7.2
    """NLoS path-gain constant (linear, at 1 m), used only with los_model='al_hourani'."""
    nlos_path_loss_exp: float = 2.92
    """NLoS path-loss exponent, used only with los_model='al_hourani'."""
    los_model: str = "always"
    """'always' (every link LoS) or 'al_hourani' (urban LoS probability, drawn per link and step)."""
    al_hourani_a: float = 9.6117
    """Al-Hourani environment constant a (dimensionless, urban)."""
    al_hourani_b: float = 0.1581
    """Al-Hourani environment constant b (per degree of elevation, urban)."""
    n_uav_antennas: int = 8
    """UAV antenna elements N_uav (MIMO gain G = N_uav * N_ue)."""
    n_ue_antennas: int = 8
    """User antenna elements N_ue."""
    bandwidth_hz: float = 2e9
    """Channel bandwidth W, Hz."""
    carrier_ghz: float = 28.0
    """Carrier frequency f_c, GHz (documentary: the gain constant already holds it)."""
    distance: str = "euclidean"
    """'euclidean' 3D distance or 'reference_code' (|dx| + |dy| + h, as the published code computes)."""
    pairing: str = "index"
    """'index' (users (0,1), (2,3), ...) or 'near_far' (nearest to the start paired with the farthest)."""
    timing: str = "post_move"
    """'post_move': rates at the position after the step's move (paper); 'pre_move': gains at the position
    before the move with the new shares, and the pre-move observation returned (published code)."""
    reward: str = "paper"
    """'paper' (unsatisfied users' SE term only) or 'reference_code' (every user's SE added)."""
    observation: str = "paper"
    """Observation layout: 'paper' (4 U + 1, scaled to O(1)) or 'reference_code' (2 U + K + 1, raw)."""
    obs_state: str = "rates"
    """Which state the observation shows: 'rates', the state the step's rates used (under 'pre_move' the
    one before the move, as the published code returns it, so a policy sees where the UAV was one move
    ago), or 'current', the state after the step's move, which the next action starts from. The two are
    the same under 'post_move'."""
    rmin: float = 0.0
    """Minimum spectral efficiency R_min / W per user, bit/s/Hz (>= 0)."""
    w_r: float = 10.0
    """Reward weight on the sum SE when every user meets rmin."""
    w_s: float = 100.0
    """Reward per user that meets rmin."""
    w_u: float = 1.0
    """Reward weight on the SE of unsatisfied users ('paper') or of all users ('reference_code')."""
    num_steps: int = 300
    """Steps per episode."""
    circuit_power_w: float = 10.0
    """Constant UAV power added to P_T in energy efficiency, W."""
    extra: dict = field(default_factory=dict, compare=False, hash=False, repr=False)
    """Free-form metadata (not used by the physics)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "users", tuple(_numbers(u, "users", "each user's (x, y)")
                                                for u in _as_pairs(self.users)))
        object.__setattr__(self, "start", _start(self.start))
        _validate(self)

    # ---- derived quantities -------------------------------------------------------------------
    @property
    def num_users(self) -> int:
        """Number of ground users U."""
        return len(self.users)

    @property
    def num_pairs(self) -> int:
        """Number K of two-user clusters (an odd user count adds one single-user cluster)."""
        return len(self.users) // 2

    @property
    def num_actions(self) -> int:
        """Size of the discrete action set, 8 * 2**K."""
        return 8 * 2**self.num_pairs

    @property
    def observes_before_move(self) -> bool:
        """Whether a step's observation shows the state before that step's move ('pre_move' timing with
        obs_state 'rates', as the published code), rather than the state after it."""
        return self.timing == "pre_move" and self.obs_state == "rates"

    @property
    def power_w(self) -> float:
        """P_T in watts."""
        return 10.0 ** ((self.power_dbm - 30.0) / 10.0)

    @property
    def noise_w(self) -> float:
        """Noise power including the noise figure, watts."""
        return 10.0 ** ((self.noise_dbm + self.noise_figure_db - 30.0) / 10.0)

    @property
    def mimo_gain(self) -> float:
        """G = N_uav * N_ue."""
        return float(self.n_uav_antennas * self.n_ue_antennas)

    @property
    def snr_scale(self) -> float:
        """P_T G / sigma^2: multiply a path gain by this to get the full-power SNR."""
        return self.power_w * self.mimo_gain / self.noise_w

    @property
    def reward_settings(self) -> dict:
        """The reward's form and weights, as the JSON results report them."""
        return {"kind": self.reward, "w_r": self.w_r, "w_s": self.w_s, "w_u": self.w_u}

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"Scenario has no field(s) {sorted(unknown)}")
        return replace(self, **changes)

    def differences(self, other: Scenario) -> list[str]:
        """``"field: mine -> theirs"`` for every field whose value differs from ``other``'s."""
        def short(v) -> str:
            text = repr(v)
            return text if len(text) <= 60 else text[:57] + "..."

        return [f"{f.name}: {short(getattr(self, f.name))} -> {short(getattr(other, f.name))}"
                for f in fields(self) if getattr(self, f.name) != getattr(other, f.name)]

    def to_dict(self) -> dict:
        """Plain JSON-able dict of the fields (inf written as None)."""
        out = {}
        for f in fields(self):
            if f.name == "extra":
                continue
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                v = [list(u) if isinstance(u, tuple) else u for u in v]
            if isinstance(v, float) and math.isinf(v):
                v = None
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Scenario:
        """Inverse of `to_dict`."""
        data = dict(data)
        if data.get("h_max", 0.0) is None:
            data["h_max"] = math.inf
        return cls(**data)


def check_scenario(value: object, name: str = "scenario") -> None:
    """A TypeError naming ``name`` unless ``value`` is a Scenario (a preset's name is the usual mistake)."""
    if not isinstance(value, Scenario):
        raise TypeError(f"{name}: expected a prosky.sim.Scenario (presets.get(name) makes one), got "
                        f"{type(value).__name__}")


def _as_pairs(users) -> list:
    try:
        pairs = [tuple(u) for u in users]
    except TypeError as e:
        raise ValueError("users: must be a sequence of (x, y) pairs") from e
    for u in pairs:
        if len(u) != 2:
            raise ValueError(f"users: each user must be an (x, y) pair, got {u!r}")
    return pairs


def _numbers(values: tuple, name: str, what: str) -> tuple[float, ...]:
    """`values` as floats (numbers, numpy or 0-d torch scalars); a ValueError naming `name` for a string,
    a bool or anything else float() does not take."""
    try:
        if any(isinstance(v, (str, bytes, bool)) for v in values):
            raise TypeError
        return tuple(float(v) for v in values)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: {what} must be numbers, got {values!r}") from e


def _start(start) -> tuple[float, ...]:
    """The start as floats: a sequence of numbers (a string would read as its characters)."""
    if isinstance(start, (str, bytes)):
        raise ValueError(f"start: must be an (x, y, h) triple of numbers, got {start!r}")
    try:
        values = tuple(start)
    except TypeError as e:
        raise ValueError(f"start: must be an (x, y, h) triple of numbers, got {start!r}") from e
    return _numbers(values, "start", "the (x, y, h)")


def _finite(s: Scenario, name: str) -> None:
    v = getattr(s, name)
    f = as_float(v)
    if f is None or not math.isfinite(f):
        raise ValueError(f"{name}: must be a finite number, got {v!r}")
    if type(v) not in (int, float):  # a numpy scalar (np.float64 too, a float subclass) stored as a float
        object.__setattr__(s, name, float(v))


def _positive(s: Scenario, name: str) -> None:
    _finite(s, name)
    if getattr(s, name) <= 0:
        raise ValueError(f"{name}: must be > 0, got {getattr(s, name)!r}")


def _choice(s: Scenario, name: str, options: tuple[str, ...]) -> None:
    if getattr(s, name) not in options:
        raise ValueError(f"{name}: must be one of {options}, got {getattr(s, name)!r}")


def _validate(s: Scenario) -> None:
    for name in ("area_min", "area_max", "power_dbm", "noise_dbm", "noise_figure_db", "rmin",
                 "w_r", "w_s", "w_u", "alpha_init", "alpha_step", "circuit_power_w"):
        _finite(s, name)
    for name in ("h_min", "step_xy", "step_h", "gain_const", "path_loss_exp", "nlos_gain_const",
                 "nlos_path_loss_exp", "al_hourani_a", "al_hourani_b", "bandwidth_hz", "carrier_ghz"):
        _positive(s, name)
    h_max = as_float(s.h_max)
    if h_max is None or not h_max > s.h_min:
        raise ValueError(f"h_max: must be a number > h_min ({s.h_min}; inf: no ceiling), got {s.h_max!r}")
    object.__setattr__(s, "h_max", h_max)
    if s.area_max <= s.area_min:
        raise ValueError(f"area_max: must be > area_min ({s.area_min}), got {s.area_max}")
    if s.rmin < 0:
        raise ValueError(f"rmin: must be >= 0 bit/s/Hz, got {s.rmin}")
    for name in ("w_r", "w_s", "w_u"):  # a negative weight would reward missing R_min or a lower sum rate
        if not 0 <= getattr(s, name) <= MAX_REWARD_WEIGHT:
            raise ValueError(f"{name}: a reward weight must lie in [0, {MAX_REWARD_WEIGHT:g}], "
                             f"got {getattr(s, name)}")
    if not POWER_DBM_RANGE[0] <= s.power_dbm <= POWER_DBM_RANGE[1]:
        raise ValueError(f"power_dbm: must lie in [{POWER_DBM_RANGE[0]}, {POWER_DBM_RANGE[1]}] dBm "
                         f"(beyond it float32 rates overflow), got {s.power_dbm}")
    if not 0.0 <= s.alpha_init <= 1.0:
        raise ValueError(f"alpha_init: must lie in [0, 1], got {s.alpha_init}")
    if s.alpha_step < 0:
        raise ValueError(f"alpha_step: must be >= 0, got {s.alpha_step}")
    if s.circuit_power_w < 0:
        raise ValueError(f"circuit_power_w: must be >= 0 W, got {s.circuit_power_w}")
    for name in ("n_uav_antennas", "n_ue_antennas", "num_steps"):
        check_count(name, getattr(s, name))
        object.__setattr__(s, name, int(getattr(s, name)))  # a numpy integer stored as an int (to_dict: JSON)
    snr_db = (s.power_dbm + 10 * math.log10(s.mimo_gain) + 10 * math.log10(s.gain_const)
              - s.noise_dbm - s.noise_figure_db)
    if snr_db > MAX_SNR_DB:
        raise ValueError(f"noise_dbm: with noise_figure_db {s.noise_figure_db}, power_dbm {s.power_dbm}, "
                         f"the antennas and gain_const {s.gain_const} a link's SNR at 1 m reaches "
                         f"{snr_db:.1f} dB, above {MAX_SNR_DB} (float32 rates overflow near 385 dB), got "
                         f"noise_dbm {s.noise_dbm}")
    if len(s.users) < 1:
        raise ValueError("users: need at least one user")
    if len(s.users) > MAX_USERS:
        k = MAX_USERS // 2
        raise ValueError(f"users: at most {MAX_USERS} ({k} clusters, {8 * 2**k} actions; the action set and "
                         f"the oracle's search grow as 2^clusters), got {len(s.users)}")
    for i, (x, y) in enumerate(s.users):
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"users: user {i} has a non-finite position ({x}, {y})")
        if not (s.area_min <= x <= s.area_max and s.area_min <= y <= s.area_max):
            raise ValueError(
                f"users: user {i} at ({x}, {y}) lies outside the area [{s.area_min}, {s.area_max}]^2")
    if len(s.start) != 3 or not all(math.isfinite(v) for v in s.start):
        raise ValueError(f"start: must be a finite (x, y, h) triple, got {s.start!r}")
    x0, y0, h0 = s.start
    if not (s.area_min <= x0 <= s.area_max and s.area_min <= y0 <= s.area_max):
        raise ValueError(f"start: ({x0}, {y0}) lies outside the area [{s.area_min}, {s.area_max}]^2")
    if not s.h_min <= h0 <= s.h_max:
        raise ValueError(f"start: altitude {h0} must lie in [h_min, h_max] = [{s.h_min}, {s.h_max}]")
    _choice(s, "distance", DISTANCE_METRICS)
    _choice(s, "los_model", LOS_MODELS)
    _choice(s, "pairing", PAIRINGS)
    _choice(s, "timing", TIMINGS)
    _choice(s, "reward", REWARDS)
    _choice(s, "observation", OBSERVATIONS)
    _choice(s, "obs_state", OBS_STATES)
    if (s.obs_state == "current" and s.timing == "pre_move" and s.observation in GAIN_OBSERVATIONS
            and s.los_model != "always"):
        raise ValueError(f"obs_state: 'current' with timing 'pre_move', observation {s.observation!r} and a "
                         f"random LoS model ({s.los_model!r}) would show a gain at a position whose LoS "
                         "is drawn only at the next step; use los_model 'always' or observation "
                         "'reference_code'")
