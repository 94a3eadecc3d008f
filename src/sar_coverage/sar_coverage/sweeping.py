"""Prioritized sweeping: model-based Bellman backups that propagate a reward change through Q.

When the coverage agent's belief of a cell flips between covered and outage, the reward of
every move into that cell changes. Rather than rerunning Q-learning episodes, the agent
backs up the affected states with the known deterministic model::

    Q(s, a) <- reward[s, a] + gamma * (not terminal[s, a]) * max_b Q(next_state[s, a], b)

(Eq. 1 with alpha = 1 and the expectation taken exactly, which is exact for deterministic
moves; a terminal move, e.g. the arrival of a goal-conditioned table, does not bootstrap).
With gamma = 1 the backups are value iteration of a shortest-path problem, which converges
when every cycle of moves has a negative return (each move pays a step penalty).

Order. By default states are processed by their Bellman error, largest first, and when a
state's values move by more than ``tolerance`` its predecessors are queued with priority
``gamma * change`` (classic prioritized sweeping). With ``by_value`` (the goal tables, whose
values are minus a cost to go) the state with the highest value, i.e. the nearest to the goal
by cost, comes first, as in Dijkstra's algorithm: its successors on the way to the goal are
then mostly final already, so each state is backed up a few times instead of tens of times
(measured in docs/coverage.md). The order changes the work, not the fixed point. A state is
queued at most once at a time. The kernel stops after ``max_backups`` backups and leaves
the states still queued in ``queued``, so that the caller can resume in the next time slice.
"""

from __future__ import annotations

import heapq

import numba
import numpy as np
import numpy.typing as npt


def predecessor_index(
    next_state: npt.NDArray[np.int32], source_ok: npt.NDArray[np.bool_]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int32]]:
    """CSR of the moves into each state: ``pairs[ptr[t]:ptr[t+1]]`` are the flat (s * A + a)
    indices with ``next_state[s, a] == t`` and ``source_ok[s]`` (e.g. s is a free cell), in
    increasing order. A counting sort in two passes: no [S, A] int64 temporaries (an argsort
    of them peaked at about 0.5 GB at 25 km^2), and int32 pairs (S * A < 2**31)."""
    n_states, n_actions = next_state.shape
    if n_states * n_actions >= 2**31:
        raise ValueError(f"predecessor_index: {n_states} x {n_actions} moves do not fit int32 indices")
    return _counting_csr(np.ascontiguousarray(next_state), np.ascontiguousarray(source_ok))


@numba.njit(cache=True)
def _counting_csr(next_state, source_ok):
    n_states, n_actions = next_state.shape
    ptr = np.zeros(n_states + 1, dtype=np.int64)
    for s in range(n_states):
        if source_ok[s]:
            for a in range(n_actions):
                ptr[next_state[s, a] + 1] += 1
    for t in range(n_states):
        ptr[t + 1] += ptr[t]
    fill = ptr[:-1].copy()
    pairs = np.empty(ptr[n_states], dtype=np.int32)
    for s in range(n_states):
        if source_ok[s]:
            for a in range(n_actions):
                t = next_state[s, a]
                pairs[fill[t]] = s * n_actions + a
                fill[t] += 1
    return ptr, pairs


@numba.njit(cache=True)
def _backup_value(q, next_state, reward, terminal, gamma, s, a):
    if terminal[s, a]:
        return reward[s, a]
    t = next_state[s, a]
    best = q[t, 0]
    for b in range(1, q.shape[1]):
        if q[t, b] > best:
            best = q[t, b]
    return reward[s, a] + gamma * best


@numba.njit(cache=True)
def _bellman_error(q, next_state, reward, terminal, gamma, s):
    worst = 0.0
    for a in range(q.shape[1]):
        err = abs(_backup_value(q, next_state, reward, terminal, gamma, s, a) - q[s, a])
        if err > worst:
            worst = err
    return worst


@numba.njit(cache=True)
def _row_value(q, s):
    best = q[s, 0]
    for b in range(1, q.shape[1]):
        if q[s, b] > best:
            best = q[s, b]
    return best


@numba.njit(cache=True, nogil=True)   # runs on a worker thread beside the executor
def sweep(q, next_state, reward, terminal, gamma, tolerance, pred_ptr, pred_pair, queued, max_backups,
          by_value=False):
    """Run at most ``max_backups`` prioritized backups on ``q`` (float32 [S, A], in place).

    ``terminal`` (bool [S, A]) marks the moves that end an episode (no bootstrap);
    ``by_value`` selects the order (module docstring).
    ``queued`` (bool [S], in/out) holds the states to process on entry and those left on exit.
    Returns ``(backups, largest_change)``.
    """
    n_actions = q.shape[1]
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for s in np.flatnonzero(queued):
        if by_value:
            key = -_row_value(q, s)
        else:
            key = -_bellman_error(q, next_state, reward, terminal, gamma, s)
        heapq.heappush(heap, (np.float64(key), np.int64(s)))
    backups = 0
    largest = 0.0
    while len(heap) > 0 and backups < max_backups:
        _, s = heapq.heappop(heap)
        queued[s] = False
        backups += 1
        change = 0.0
        for a in range(n_actions):
            new = np.float32(_backup_value(q, next_state, reward, terminal, gamma, s, a))
            d = abs(new - q[s, a])
            if d > change:
                change = d
            q[s, a] = new
        if change > largest:
            largest = change
        if change > tolerance:
            for k in range(pred_ptr[s], pred_ptr[s + 1]):
                p = pred_pair[k] // n_actions
                if not queued[p]:
                    queued[p] = True
                    key = -_row_value(q, p) if by_value else -gamma * change
                    heapq.heappush(heap, (np.float64(key), p))
    return backups, largest
