"""Loss of control effectiveness: damage inside a block of the healthy model (pure).

The healthy model's blocks (11.2.5) re-fit any damage that stays inside one of them, so the
coupling rule of §11.3.2.3 cannot see GTM case 1 (rudder off) or case 5 (left elevator off): the
surface's servo still follows its command, only the force behind it is gone. What changes is the
surface's effectiveness on its own axis, the entry b of B in the row of the rate it drives
(elevator → q, rudder → r). Per watched surface this monitor estimates that entry by least squares
over a sliding window of that row of the fully coupled model (the damaged model's row, (11.2.6)),

    x_a(k+1) = Σ_j A_aj x_j(k) + Σ_i b_i u_i(k) + c,   every state j, every input i,

(the sampled model (7.1.5)'s row a; c absorbs the trim, every regressor is taken about its window
mean), and declares the effectiveness lost when b̂ / (b_nominal · baseline) stays below the surface's
ratio for the persistence time, cleared when it stays above `clear_ratio`. Every regressor, not the
block's only: a damage couples the blocks (the left elevator's loss rolls the aircraft), and a
coupling left out of the row biases the entries it correlates with (with the lateral block alone
the rudder's estimate fell to 0.04 of nominal for 40 s after the elevator loss; with the full row
to 0.17). The windows start after the
settling time (the start-up transient is not nominal flight); from half a window on the estimate
is tracked (for the onset), decisions wait for a full one. Onset estimate: the last refresh
at which the estimate was still above `clear_ratio` (the window starts to take in the damaged
flight at once, so the estimate leaves the nominal band within a few seconds of the onset).

Why least squares, not the healthy model's gradient estimate: the adaptive law's b̂ wandered in
nominal flight down to 0.18 of nominal for the elevator (8 and 1 false declarations of the aileron
and elevator in 900 s); the windowed least-squares estimate stayed within 0.18–0.42 × nominal at
the same time. Why a baseline: on the realistic GTM (5 Hz servos, 30 ms of delays, the sampled
model assumes a held command) b̂ of the elevator settles near 0.3 × the design entry in healthy
flight, the rudder's near 0.8; `ftc calibrate` measures the baseline (the mean of b̂ / b_nominal
over nominal flight). Ratios per surface: in nominal flight the elevator's fraction of its
baseline went down to 0.55, the rudder's to 0.86; a lost rudder reads 0.00, half the elevator
0.15–0.3, and the rudder's dip after the elevator loss 0.17 (detect_gtm.toml: 0.4 and 0.1). The aileron's estimate is
not usable (its spread in nominal flight includes 0: aileron and rudder move together in the loop's
coordinated turns).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

# each surface's own axis: the state whose rate it drives (dissertation order, messages.STATE_ORDER)
PRIMARY_AXIS = {"elevator_deg": 2, "aileron_deg": 6, "rudder_deg": 5}
SOLVE_EVERY_SAMPLES = 10          # the estimate is refreshed every 0.3 s at T = 0.03 s


@dataclass(frozen=True)
class EffectivenessSettings:
    """[detector.effectiveness]: the monitor, off without ratios."""
    ratio: tuple[float, ...] = ()          # one per watched input: lost below ratio × baseline × nominal
    clear_ratio: float = 0.8               # cleared above it
    window_s: float = 45.0
    persistence_s: float = 3.0
    inputs: tuple[str, ...] = ("elevator_deg", "rudder_deg")   # the surfaces watched
    baseline: tuple[float, ...] = ()       # b̂ / b_nominal in nominal flight (`ftc calibrate`); (): 1


class EffectivenessMonitor:
    def __init__(self, inputs: tuple[str, ...], nominal_B: np.ndarray, cfg):
        """inputs: the detector's input names; nominal_B: their columns of the design B; cfg: a
        DetectorConfig (its effectiveness table; the windows start after the damage detector's settle_s)."""
        settings = cfg.effectiveness
        watched = tuple(settings.inputs)
        unknown = set(watched) - set(PRIMARY_AXIS)
        if unknown:
            raise ValueError(f"effectiveness.inputs: {sorted(unknown)} have no primary axis; "
                             f"known {sorted(PRIMARY_AXIS)}")
        missing = set(watched) - set(inputs)
        if missing:
            raise ValueError(f"effectiveness.inputs: {sorted(missing)} are not among the detector's "
                             f"inputs {list(inputs)}")
        baseline = tuple(settings.baseline) or (1.0,) * len(watched)
        if len(baseline) != len(watched) or min(baseline) <= 0:
            raise ValueError(f"effectiveness.baseline needs {len(watched)} positive values (one per "
                             f"{list(watched)}), got {list(settings.baseline)}")
        ratios = tuple(settings.ratio)
        if len(ratios) != len(watched) or not all(0 < r < settings.clear_ratio for r in ratios):
            raise ValueError(f"effectiveness.ratio needs {len(watched)} values (one per {list(watched)}) with "
                             f"0 < ratio < clear_ratio = {settings.clear_ratio}, "
                             f"got {list(ratios)}")
        n = nominal_B.shape[0]
        self.entries = []       # (name, axis, column of the surface in [x, u], b_nominal · baseline, ratio)
        for name, base, ratio in zip(watched, baseline, ratios):
            j, axis = inputs.index(name), PRIMARY_AXIS[name]
            self.entries.append((name, axis, n + j, float(nominal_B[axis, j]) * base, float(ratio)))
        self.clear_ratio = settings.clear_ratio
        self.window = cfg.samples(settings.window_s)
        self.persistence = cfg.samples(settings.persistence_s)
        self.settle = cfg.settle_samples(cfg.damage.settle_s)
        self._rows: deque = deque(maxlen=self.window)              # [x(k), u(k), x(k+1)]
        self._count = {name: 0 for name, *_ in self.entries}     # samples the decision has held against the status
        self._in_band = {name: 0 for name, *_ in self.entries}   # last sample with the estimate above clear_ratio
        self.fraction = {name: float("nan") for name, *_ in self.entries}   # the latest estimate
        self.full = False                                           # ... from a full window
        self.lost: set[str] = set()
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self.k = 0
        self.rejected = 0

    def step(self, dx: np.ndarray, du: np.ndarray) -> list[tuple[str, bool, float, int]]:
        """Δx(k) and the Δu(k) that answers it (as DamageDetector.step); (surface, lost?, fraction,
        onset sample: counted like k, the samples given) for each change of a surface's status."""
        previous, self._previous = self._previous, (np.asarray(dx, float), np.asarray(du, float))
        if previous is None:
            return []
        x_prev, u_prev = previous
        self.k += 1                           # = the index of the sample given (the first is 0)
        if not (np.all(np.isfinite(x_prev)) and np.all(np.isfinite(u_prev)) and np.all(np.isfinite(dx))):
            self.rejected += 1                # pairs (x(k), x(k+1)) with a non-finite value: out of every window
            return []
        if self.k <= self.settle:             # the start-up transient stays out of every window
            return []
        self._rows.append(np.concatenate([x_prev, u_prev, dx]))
        if len(self._rows) < self.window // 2 or self.k % SOLVE_EVERY_SAMPLES:
            return []
        full = self.full = len(self._rows) == self.window
        data = np.array(self._rows)
        data -= data.mean(axis=0)
        n = len(dx)
        axes = [axis for _name, axis, *_ in self.entries]
        coef, *_ = np.linalg.lstsq(data[:, :-n], data[:, -n:][:, axes], rcond=None)   # one column per watched row
        changes = []
        for i, (name, _axis, col, b_reference, ratio) in enumerate(self.entries):
            fraction = float(coef[col, i] / b_reference)
            self.fraction[name] = fraction
            if fraction > self.clear_ratio:
                self._in_band[name] = self.k
            if not full:                      # half a window: tracked for the onset, not decided on
                continue
            lost = name in self.lost
            against = fraction > self.clear_ratio if lost else fraction < ratio
            self._count[name] = self._count[name] + SOLVE_EVERY_SAMPLES if against else 0
            if self._count[name] >= self.persistence:
                self._count[name] = 0
                (self.lost.discard if lost else self.lost.add)(name)
                # onset: the last refresh still in the nominal band, else the oldest sample in the window
                onset = self.k if lost else max(self._in_band[name], self.k - self.window)
                changes.append((name, not lost, fraction, onset))
        return changes
