"""Fuzzy Q-learning (paper §2): greedy policy eq. 4, exploration, and the eq. 7 update of the rule consequents.

The learner is independent of how Q̃ is stored. Anything implementing the :class:`ValueFunction` protocol can be
learned: the full :class:`~fuzzy_q_ros.core.rule_base.RuleBase` (consequent tensor q) or an HOSVD-reduced rule base
(``fuzzy_q_ros.reduction.reduced_rule_base.ReducedRuleBase``). The protocol is

* ``n_actions`` (int, U) and ``action_value(u) -> float``, the continuous action of discrete action u;
* ``firing(state (N,)) -> firing``: an opaque object describing which rules fire at the state and how strongly
  (for the full rule base the flat indices and strengths ∏μ of the at most 2^N rules of non-zero strength);
  computed once per state and reused;
* ``q_values(firing) -> (U,)``: Q̃(s, A_u) for all u, eq. 6;
* ``td_update(firing, u, td_error, step)``: add α · ∏μ · μ_u(a) · td_error to every parameter the firing touches,
  eq. 7, with α from the :class:`StepSize` (the value function owns any per-parameter visit counts);
* ``visit(firing, u)``: count the visit of the firing rules with action u (for decaying step sizes);
* optionally ``td_update_and_visit(firing, u, td_error, step)``: the two above in one pass (same result), used
  when present;
* ``checkpoint_kind`` (str), ``checkpoint_arrays() -> dict[str, ndarray]``, ``checkpoint_meta() -> dict`` and a
  classmethod ``from_checkpoint(arrays, meta, path)``, used by :mod:`fuzzy_q_ros.core.checkpoint`.

Update (eq. 7) for a transition (s, u, g, s'):
``δ = g + γ · max_v Q̃(s', v) − Q̃(s, u)``; a *terminated* transition (goal, collision) is not bootstrapped
(``δ = g − Q̃(s, u)``) while a *truncated* one (time limit) is, since the state itself is not terminal.
Greedy ties (eq. 4) are broken deterministically towards the lowest action index.

Multi-step returns (``n_step`` n > 1, off by default): the update of (s_t, u_t) waits until s_{t+n} is known and
takes the n-step target ``G = Σ_{i<n} γ^i g_{t+i} + γ^n · max_v Q̃(s_{t+n}, v)`` in place of eq. 7's one-step one,
through the same update (``δ = G − Q̃(s_t, u_t)``, Q̃ as it is at the update, one visit counted per update). At the end
of an episode the window is emptied oldest first, each return truncated at the end: after a *terminated* step with
no bootstrap, after a *truncated* one bootstrapped from the last state with γ^k (k the steps left in the window).
The updates still waiting are dropped by :meth:`FuzzyQLearner.start_episode` when an episode starts without the
previous one having ended (an interrupted episode). n = 1 is eq. 7 bit for bit. Like the traces, the window is not
part of a checkpoint (it is empty at every episode end, where checkpoints are saved). Uncorrected n-step Q-learning:
the exploratory actions inside the window are not cut (Watkins) nor reweighted.

A training loop fires each state once: :meth:`FuzzyQLearner.evaluate` turns the new state s' into an
:class:`Evaluation` (its firing, and its Q̃ values until the next update), which ``learn`` bootstraps from, ``act``
chooses at, and the next step's ``learn`` updates from, so a step costs one firing, Q̃ at s' before and after the
update, and one update (Q̃(s, ·) is the one ``act`` computed, as nothing changed since).

Eligibility traces (optional, ``trace_decay`` λ > 0, off by default) are Watkins's Q(λ) with accumulating traces:
each step's firing enters the trace list with weight 1, every TD error is applied to all entries with their weight,
weights decay by γλ per step, entries whose weight falls below ``trace_cutoff`` are dropped, and the whole list is
cut when the action chosen by :meth:`FuzzyQLearner.act` is not greedy (its Q̃ is below the maximum) and at the end
of an episode. Traces are not part of a checkpoint: save at an episode boundary.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from fuzzy_q_ros.core.replay import ReplayBuffer, Transition
from fuzzy_q_ros.errors import FuzzyQError, check_choice, check_number

STEP_SIZE_SCHEDULES = ("constant", "visits", "steps")
MAX_REPLAY_RATIO = 1024
"""The most replays per learning step a configuration may ask for."""
MAX_REPLAY_CAPACITY = 10**7
"""The most transitions a replay buffer may hold (about 1.8 GB of float64 states at N = 11)."""
REPLAY_STREAM = 1
"""The replay sampler's generator is seeded ``[seed, REPLAY_STREAM]``: its own stream, so that replay leaves the
exploration draws of a run unchanged."""
MAX_N_STEP = 1000
"""The longest multi-step return a configuration may ask for (steps of lookahead)."""
EXPLORATIONS = ("epsilon", "boltzmann")


@dataclass(frozen=True, slots=True)
class StepSize:
    """Step size α of eq. 7: ``alpha`` when ``exponent`` is 0, else ``alpha / (1 + visits) ** exponent`` per rule."""

    alpha: float
    exponent: float

    def rates(self, visits: np.ndarray) -> np.ndarray:
        """α for each rule-action pair given its visit count before this update (same shape as ``visits``)."""
        rates = np.log1p(visits)
        rates *= -self.exponent
        np.exp(rates, out=rates)
        rates *= self.alpha
        return rates


class Evaluation:
    """A state with its firing and, until the learner's next update, its Q̃(s, ·): the hand-off between the calls
    of a training loop (module docstring), made by :meth:`FuzzyQLearner.evaluate`.

    Attributes
    ----------
    state : ndarray, shape (N,)
    firing : the value function's firing of ``state``
    value_function : the value function that fired it (another one fires the state again)
    """

    __slots__ = ("firing", "q", "state", "value_function", "version")

    def __init__(self, state: np.ndarray, firing: Any, value_function: Any) -> None:
        self.state, self.firing, self.value_function = state, firing, value_function
        self.q: np.ndarray | None = None
        self.version: object = None


class PendingUpdate(NamedTuple):
    """A step of the multi-step window whose update waits for its return: the state's :class:`Evaluation`, the
    action taken and the reward received."""

    current: Evaluation
    action: int
    reward: float


@runtime_checkable
class ValueFunction(Protocol):
    """A learnable representation of Q̃(s, a); see the module docstring for the contract."""

    checkpoint_kind: str

    @property
    def n_actions(self) -> int: ...

    def action_value(self, action: int) -> float: ...

    def firing(self, state: np.ndarray) -> Any: ...

    def q_values(self, firing: Any) -> np.ndarray: ...

    def visit(self, firing: Any, action: int) -> None: ...

    def td_update(self, firing: Any, action: int, td_error: float, step: StepSize) -> None: ...

    def checkpoint_arrays(self) -> dict[str, np.ndarray]: ...

    def checkpoint_meta(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class FQLConfig:
    """Hyper-parameters of fuzzy Q-learning, validated on construction (FuzzyQError naming the bad field).

    The field defaults are the one home of the learner's defaults: those of the full rule base on the navigation
    task (a per-rule step size decaying with the visits, α = 0.5 / (1 + n)^0.6, γ = 0.95, ε from 0.3 to 0.02 over the
    first half of the default 300k-step run; docs/decisions). The reduced forms' step sizes are their recipes
    (:data:`fuzzy_q_ros.navigation.designs.RECIPES`)."""

    discount: float = 0.95
    """γ of eq. 7, in [0, 1]."""
    step_size: float = 0.5
    """α of eq. 7 (its initial value under the ``visits`` schedule), in (0, 1]."""
    step_size_schedule: str = "visits"
    """``constant``: α everywhere; ``visits``: α / (1 + n)^exponent per rule-action, n its summed firing strength;
    ``steps``: α / (1 + t / step_size_horizon)^exponent for every rule at learning step t (a schedule that needs no
    per-rule counts, for learning in the reduced form)."""
    step_size_exponent: float = 0.6
    """Decay exponent of the ``visits`` and ``steps`` schedules, in (0, 1]; (0.5, 1] meets the Robbins-Monro
    conditions."""
    step_size_horizon: int = 50_000
    """Learning steps over which the ``steps`` schedule's α falls to α / 2^exponent, >= 1."""
    exploration: str = "epsilon"
    """``epsilon``: ε-greedy with the linear ε schedule below; ``boltzmann``: softmax of Q̃ / temperature."""
    epsilon_start: float = 0.3
    """ε at global step 0, in [0, 1]."""
    epsilon_end: float = 0.02
    """ε after ``epsilon_decay_steps`` learning steps and from then on, in [0, 1]."""
    epsilon_decay_steps: int = 150_000
    """Number of learning steps over which ε falls linearly from start to end; 0 means ``epsilon_end`` at once
    (the default: half of the default run, :func:`fuzzy_q_ros.navigation.defaults.learner_config`)."""
    temperature: float = 0.05
    """Boltzmann temperature τ (in units of Q̃), > 0."""
    trace_decay: float = 0.0
    """λ of Watkins's Q(λ), in [0, 1); 0 (the default) switches eligibility traces off: on the navigation task they
    cost more per step without raising the success rate."""
    trace_cutoff: float = 0.01
    """Trace entries whose weight (γλ)^age falls below this are dropped, in [0, 1)."""
    seed: int = 0
    """Seed of the learner's numpy Generator (exploration), >= 0."""
    replay_ratio: int = 0
    """K: transitions replayed from the :class:`~fuzzy_q_ros.core.replay.ReplayBuffer` after each learning step (0:
    no replay), >= 0. They apply eq. 7 with the current step sizes and count no visits."""
    replay_capacity: int = 100_000
    """Transitions the replay buffer holds (the newest), >= 1."""
    n_step: int = 1
    """n of the multi-step target (module docstring): the update of (s_t, u_t) bootstraps from max_v Q̃(s_{t+n}, v)
    with the n rewards between, truncated at the episode's end; 1 (the default) is eq. 7's one-step target, >= 1."""

    def __post_init__(self) -> None:
        field = "FQLConfig.{}".format
        check_number(field("discount"), self.discount, 0.0, 1.0)
        check_number(field("step_size"), self.step_size, 0.0, 1.0, low_open=True)
        check_choice(field("step_size_schedule"), self.step_size_schedule, STEP_SIZE_SCHEDULES)
        check_number(field("step_size_exponent"), self.step_size_exponent, 0.0, 1.0, low_open=True)
        check_number(field("step_size_horizon"), self.step_size_horizon, 1, integer=True)
        check_choice(field("exploration"), self.exploration, EXPLORATIONS)
        check_number(field("epsilon_start"), self.epsilon_start, 0.0, 1.0)
        check_number(field("epsilon_end"), self.epsilon_end, 0.0, 1.0)
        check_number(field("epsilon_decay_steps"), self.epsilon_decay_steps, 0, integer=True)
        check_number(field("seed"), self.seed, 0, integer=True)
        check_number(field("temperature"), self.temperature, 0.0, low_open=True)
        check_number(field("trace_decay"), self.trace_decay, 0.0, 1.0, high_open=True)
        check_number(field("trace_cutoff"), self.trace_cutoff, 0.0, 1.0, high_open=True)
        check_number(field("replay_ratio"), self.replay_ratio, 0, MAX_REPLAY_RATIO, integer=True)
        check_number(field("replay_capacity"), self.replay_capacity, 1, MAX_REPLAY_CAPACITY, integer=True)
        check_number(field("n_step"), self.n_step, 1, MAX_N_STEP, integer=True)
        if self.replay_ratio and self.trace_decay:
            raise FuzzyQError("FQLConfig.replay_ratio and trace_decay: replay applies one-step targets; use one or "
                              "the other")
        if self.n_step > 1 and (self.replay_ratio or self.trace_decay):
            other = "replay_ratio" if self.replay_ratio else "trace_decay"
            raise FuzzyQError(f"FQLConfig.n_step and {other}: multi-step targets are online only and replace the "
                              "traces; use one or the other")

    @property
    def step(self) -> StepSize:
        """The :class:`StepSize` this configuration describes (at learning step 0)."""
        return StepSize(self.step_size, self.step_size_exponent if self.step_size_schedule == "visits" else 0.0)

    def step_at(self, global_step: int) -> StepSize:
        """The :class:`StepSize` of learning step ``global_step``: :attr:`step`, decayed under ``steps``."""
        if self.step_size_schedule != "steps":
            return self.step
        decay = (1.0 + global_step / self.step_size_horizon) ** -self.step_size_exponent
        return StepSize(self.step_size * decay, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-able dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> FQLConfig:
        """Build from :meth:`to_dict` output; unknown keys are an error (never silently dropped)."""
        known = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise FuzzyQError(f"unknown FQLConfig field(s) {unknown}; known: {sorted(known)}")
        return cls(**values)


class FuzzyQLearner:
    """Fuzzy Q-learning of a :class:`ValueFunction` (paper eq. 4 and 7).

    Parameters
    ----------
    value_function : ValueFunction
        The representation learned in place (a ``RuleBase`` or a reduced rule base).
    config : FQLConfig
    rng : numpy.random.Generator, optional
        Exploration randomness; ``numpy.random.default_rng(config.seed)`` when omitted.
    """

    def __init__(self, value_function: ValueFunction, config: FQLConfig | None = None,
                 rng: np.random.Generator | None = None) -> None:
        if not isinstance(value_function, ValueFunction):
            raise FuzzyQError(f"{type(value_function).__name__} does not implement the ValueFunction protocol")
        self.value_function = value_function
        self.config = FQLConfig() if config is None else config
        self.rng = np.random.default_rng(self.config.seed) if rng is None else rng
        self.episode = 0
        self.global_step = 0
        self._step = self.config.step
        self._decaying = self.config.step_size_schedule == "steps"
        self._trace_factor = self.config.discount * self.config.trace_decay
        self._traces: list[list[Any]] = []
        self.pending: deque[PendingUpdate] = deque()
        """The steps whose multi-step update waits for its return (at most ``n_step`` − 1 between learning steps)."""
        self._version = object()
        self.replay_buffer: ReplayBuffer | None = None
        """The transitions replayed (``replay_ratio`` > 0), created at the first learning step."""
        self.replay_rng = np.random.default_rng([self.config.seed, REPLAY_STREAM])
        """The replay sampler's generator (its own stream: replay leaves exploration's draws unchanged)."""

    @property
    def n_actions(self) -> int:
        """U."""
        return self.value_function.n_actions

    @property
    def epsilon(self) -> float:
        """ε of the linear schedule at the current global step."""
        config = self.config
        if self.global_step >= config.epsilon_decay_steps:
            return config.epsilon_end
        fraction = self.global_step / config.epsilon_decay_steps
        return config.epsilon_start + fraction * (config.epsilon_end - config.epsilon_start)

    def evaluate(self, state: np.ndarray) -> Evaluation:
        """Fire ``state`` (N,) once, for :meth:`q_values`, :meth:`act`, :meth:`greedy_action` and :meth:`learn`."""
        vf = self.value_function
        return Evaluation(state, vf.firing(state), vf)

    def _evaluation(self, state: np.ndarray | Evaluation) -> Evaluation:
        if isinstance(state, Evaluation):
            return state if state.value_function is self.value_function else self.evaluate(state.state)
        return self.evaluate(state)

    def _values(self, evaluation: Evaluation) -> np.ndarray:
        """Q̃ of an evaluation, recomputed from its firing when an update came after it was last computed."""
        if evaluation.version is not self._version:
            evaluation.q = self.value_function.q_values(evaluation.firing)
            evaluation.version = self._version
        return evaluation.q

    def q_values(self, state: np.ndarray | Evaluation) -> np.ndarray:
        """Q̃(s, A_u) for all u, shape (U,), of a state (N,) or an :class:`Evaluation` (its array: read-only)."""
        return self._values(self._evaluation(state))

    def greedy_action(self, state: np.ndarray | Evaluation) -> int:
        """Eq. 4: argmax_u Q̃(s, A_u), ties to the lowest index."""
        return int(np.argmax(self.q_values(state)))

    def action_value(self, action: int) -> float:
        """The continuous action (core of A_u) that discrete action ``action`` stands for."""
        return self.value_function.action_value(action)

    def exploration_probabilities(self, q: np.ndarray) -> np.ndarray:
        """The behaviour policy's probability of each action given Q̃(s, ·) of shape (U,)."""
        if self.config.exploration == "boltzmann":
            weights = np.exp((q - q.max()) / self.config.temperature)
            return weights / weights.sum()
        probabilities = np.full(q.size, self.epsilon / q.size)
        probabilities[int(np.argmax(q))] += 1.0 - self.epsilon
        return probabilities

    def act(self, state: np.ndarray | Evaluation) -> int:
        """Choose the behaviour action at ``state`` (N,) or an :class:`Evaluation` with the configured exploration
        (seeded Generator).

        ε-greedy draws one uniform number, and a uniform action when it is below ε; Boltzmann samples the softmax.
        A non-greedy choice cuts the eligibility traces (Watkins).
        """
        q = self.q_values(state)
        greedy = int(np.argmax(q))
        if self.config.exploration == "boltzmann":
            cumulative = np.cumsum(np.exp((q - q[greedy]) / self.config.temperature))
            action = min(int(np.searchsorted(cumulative, self.rng.random() * cumulative[-1], side="right")),
                         q.size - 1)
        elif self.rng.random() < self.epsilon:
            action = int(self.rng.integers(q.size))
        else:
            action = greedy
        if q[action] < q[greedy]:
            self._traces.clear()
        return action

    def learn(self, state: np.ndarray | Evaluation, action: int, reward: float, next_state: np.ndarray | Evaluation,
              *, terminated: bool, truncated: bool = False) -> float:
        """Learn from the transition (s, u, g, s'): eq. 7, or with ``n_step`` n > 1 the update of the step n − 1
        back with its n-step target (module docstring); returns the TD error δ of the last update applied (0.0
        while the window of the first n-step return fills).

        s and s' are states (N,) or their :class:`Evaluation` (then neither is fired again, and Q̃(s, ·) is reused
        when no update came since it was computed). ``terminated``: s' is terminal, no bootstrap. ``truncated``: the
        episode stops at s' for a time limit, bootstrapped. Either ends the episode (counter, traces, the window's
        remaining updates). Cost: at most two firings, two Q̃ evaluations and one update of the (at most 2^N) firing
        rules (times the number of live trace entries when λ > 0, times the window's length at an episode end).
        """
        if not 0 <= action < self.value_function.n_actions:
            raise FuzzyQError(f"action {action!r} is not in 0..{self.value_function.n_actions - 1}")
        if not math.isfinite(reward):
            raise FuzzyQError(f"reward must be finite, got {reward!r}")
        current = self._evaluation(state)
        self.pending.append(PendingUpdate(current, action, reward))
        ended = terminated or truncated
        td_error = 0.0
        if ended or len(self.pending) == self.config.n_step:
            following = None if terminated else self._evaluation(next_state)
            if self._decaying:
                self._step = self.config.step_at(self.global_step)
            td_error = self._update_oldest(following)
            while ended and self.pending:
                td_error = self._update_oldest(following)
        self.global_step += 1
        if self.config.replay_ratio:
            self._replay_after(current.state, action, reward, self._evaluation(next_state).state, terminated)
        if ended:
            self.end_episode()
        return td_error

    def _update_oldest(self, following: Evaluation | None) -> float:
        """Update the oldest pending step with the return of the rewards in the window, bootstrapped from
        ``following`` (the newest s'; None: terminal) with γ^k, k the window's length; one visit counted."""
        oldest = self.pending.popleft()
        discount = self.config.discount
        rewards = [oldest.reward, *(step.reward for step in self.pending)]
        target = rewards[-1]
        for earlier in reversed(rewards[:-1]):
            target = earlier + discount * target
        if following is not None:
            target += discount ** (len(self.pending) + 1) * float(self._values(following).max())
        current = self._evaluation(oldest.current)
        action, firing = oldest.action, current.firing
        td_error = target - float(self._values(current)[action])
        self._version = object()
        vf = self.value_function
        update_and_visit = getattr(vf, "td_update_and_visit", None)
        if self._trace_factor:
            self._traces.append([firing, action, 1.0])
            for entry in self._traces:
                vf.td_update(entry[0], entry[1], td_error * entry[2], self._step)
                entry[2] *= self._trace_factor
            self._traces = [entry for entry in self._traces if entry[2] >= self.config.trace_cutoff]
            vf.visit(firing, action)
        elif update_and_visit is not None:
            update_and_visit(firing, action, td_error, self._step)
        else:
            vf.td_update(firing, action, td_error, self._step)
            vf.visit(firing, action)
        return td_error

    def _replay_after(self, state: np.ndarray, action: int, reward: float, next_state: np.ndarray,
                      terminated: bool) -> None:
        """Store the step's transition, then replay ``replay_ratio`` transitions drawn uniformly from the buffer
        (the step's own one among the candidates; combined replay: it was just applied online)."""
        if self.replay_buffer is None:
            self.replay_buffer = ReplayBuffer(self.config.replay_capacity, state.shape[0])
        buffer = self.replay_buffer
        buffer.add(state, action, reward, next_state, terminated)
        for index in buffer.sample(self.replay_rng, self.config.replay_ratio):
            self.replay(buffer[int(index)])

    def replay(self, transition: Transition) -> float:
        """Eq. 7 for a stored transition, fired on the value function as it is now: the same target as
        :meth:`learn` (no bootstrap from a terminal s'), the current step sizes, no visit counted, no step or
        episode counted. Returns δ."""
        vf = self.value_function
        current = self.evaluate(transition.state)
        target = transition.reward
        if not transition.terminated:
            target += self.config.discount * float(self._values(self.evaluate(transition.next_state)).max())
        td_error = target - float(self._values(current)[transition.action])
        self._version = object()
        vf.td_update(current.firing, transition.action, td_error, self._step)
        return td_error

    def end_episode(self) -> None:
        """Count a finished episode and clear the eligibility traces (called by :meth:`learn` at terminal steps)."""
        self.episode += 1
        self._traces.clear()

    def start_episode(self) -> None:
        """An episode starts: drop the multi-step updates still waiting from one that was interrupted before its end
        (:meth:`learn` empties the window at every end)."""
        self.pending.clear()
