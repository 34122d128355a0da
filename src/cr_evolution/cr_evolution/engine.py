"""The compiled colony step: K colonies x N robots, each robot an agent with two learners.

One call of :func:`run_colonies` advances every colony ``steps`` control steps of 200 ms.
Per colony and step, in this order (robots in index order at each stage):

1. the cells of robots and packs (``cr_sim.colony.build_grids``); every live robot looks
   (``cr_sim.colony.look``): the nearest live robot and the nearest pack in view;
2. each live agent's top-level selector picks its behaviour: *mate* when its energy is at
   least its gene ``mate_threshold``, else *forage*; a behaviour taken up again begins a new
   episode of its learner (``learner_begin_trial``);
3. the active learner (``cr_learner.sarsa``, the project's one Sarsa(lambda) with options)
   gets its potential-based shaping reward ``w (gamma Phi(s') - Phi(s))``, Phi = 1 - size
   of its target (the pack for forage, the robot's face or LED for mate; 0 when unseen),
   through ``learner_reward``, then steps on its state: forage sees the pack as the state type
   FACE (its angle and size; nothing: NONE), mate sees the robot as the mating task does;
4. matings: an agent whose mate learner attempted (the sender's rule of section III) mates
   with the robot it sees when the IR link works both ways (``cr_ir_link.geometry.
   mating_link``) and neither is within ``mating_refractory`` steps of its last mating. Both
   mate learners that are active get +1, terminal (``learner_mated``). Each partner receives
   the other's genome (the handshake's payload), checked against the genome's ranges
   (``cr_evolution.genome.genome_ok``): a refused one is counted and dropped. With embodied
   selection each parent then has an offspring with probability = its energy (or 1), genome
   ``mutate(crossover(own, received))``, which takes over a dead body (the lowest index) or
   else the oldest live agent other than the two parents; the parent pays ``mating_cost``;
5. the world drives one step (``cr_sim.world.drive_pairs`` over the pairs of a neighbour
   search); each live robot pays its energy (``cr_sim.colony.energy_drain``), captures the
   pack it saw if it touches it (+``capture_energy``; a foraging learner gets +1, terminal;
   the pack reappears elsewhere), and dies at zero energy. With centralized selection a dead
   agent is replaced at once by the offspring of two tournament winners among the living
   (fitness: captures + matings per hour of life).

Offspring start with zero weights and visit counts (Darwinian) or with their parent's
(``lamarckian``). Each robot carries one agent (no virtual agents time-sharing a body).

Random draws (``cr_common.seeding``, stream key (seed, colony)): placements (world's
PLACEMENT, trial 0), packs (BATTERY), the IR channel (IR_CHANNEL at (step, robot)), the
learners' own (owner :data:`LEARNER_OWNER` + 2 agent id + behaviour), and evolution's
(world's EVOLUTION at (event, j), one event counter per colony). A colony's history is
therefore the same alone or as one of K, in any process, and in any cut into calls.

The stages are functions of their own (:func:`observe`, :func:`decide`, :func:`matings`,
:func:`world_after`), and what an agent's learners do is apart from what the world does
(:func:`decide`, :func:`agent_mated`, :func:`agent_captured`, :func:`birth_learners`), so
that a colony's world and its agents can also run apart -- ``cr_evolution.world`` and
``cr_evolution.agent``, as the colony's graph runs them -- with the same code; each step
logs what happened to the agents, in order (:func:`new_events`).
"""
from __future__ import annotations

import math

from cr_common.jit import jit
from cr_common.robots import STEP_SECONDS
from cr_common.seeding import EVOLUTION, uniform, WORLD
from cr_ir_link.geometry import mating_link
from cr_learner.sarsa import learner_begin_trial, learner_mated, learner_reset, \
    learner_reward, learner_step
from cr_sim.colony import build_grids, capture, energy_drain, look, place_battery
from cr_sim.world import drive_pairs, neighbour_pairs
import numpy as np

from .genome import (ALPHA, BETA_MAX, C_BETA, crossover, GAMMA, genome_ok, HIGH, LAM, LOW,
                     MATE_THRESHOLD, mutate, N_GENES, W_FORAGE, W_MATE)

FORAGE, MATE = 0, 1
#: What a step's event log (:func:`new_events`) records, in order: a robot's mating (robot,
#: agent, partner robot), a birth (robot, agent, parent robot or -1), a capture (robot, agent).
EV_MATED, EV_BORN, EV_CAPTURED = 1, 2, 3
#: Learner owners: agent a's behaviour m draws as owner LEARNER_OWNER + 2 a + m.
LEARNER_OWNER = 256
#: The largest agent id whose draws are distinct (owners are 24 bits).
MAX_AGENT_ID = (2 ** 24 - LEARNER_OWNER) // 2 - 1
NONE, LED, FACE = 0, 1, 2

# robot floats (K, N, .)
ENERGY, POTENTIAL = range(2)
ROBOT_FLOATS = 2
# robot ints (K, N, .)
ALIVE, MODULE, REFRACTORY, AGENT, GENERATION, CAPTURES, MATINGS, BORN, ATTEMPT = range(9)
ROBOT_INTS = 9
# colony ints (K, .)
(STEP, BIRTHS, DEATHS, N_CAPTURES, N_MATINGS, REJECTED, NEXT_AGENT, EVENT, W_ALIVE_STEPS,
 W_CAPTURES, W_MATINGS, W_BIRTHS, W_DEATHS, W_REJECTED, W_FORAGE_STEPS, REPORTS,
 COLONY) = range(17)
COLONY_INTS = 17
# colony floats (K, .)
W_ENERGY = 0
COLONY_FLOATS = 1
#: The columns of a report row (one per colony and ``report_steps``), then the mean and the
#: standard deviation of each gene over the live agents.
REPORT_NAMES = ('step', 'population', 'energy', 'captures_per_robot_hour',
                'matings_per_robot_hour', 'births', 'deaths', 'rejected_genomes',
                'generation', 'forage_fraction')
# evolution settings (a float array, :data:`SETTINGS_NAMES`)
SETTINGS_NAMES = ('embodied', 'lamarckian', 'crossover_rate', 'mutation_rate',
                  'mutation_scale', 'energy_dependent', 'birth_energy', 'tournament_size',
                  'report_steps', 'payload_corruption')
(S_EMBODIED, S_LAMARCKIAN, S_CROSSOVER, S_MUTATION, S_SCALE, S_ENERGY_DEPENDENT,
 S_BIRTH_ENERGY, S_TOURNAMENT, S_REPORT, S_CORRUPTION) = range(len(SETTINGS_NAMES))


@jit
def new_events(n_robots):
    """An empty event log for one step of a colony of ``n_robots``: row 0 holds the count,
    rows 1.. (kind, robot, agent, other) (:data:`EV_MATED` ...). A step logs at most 6 N
    events (N matings of 2 mated and 2 births, N captures, N deaths' births).
    """
    return np.zeros((6 * n_robots + 9, 4), np.int64)


@jit
def _log(events, kind, robot, agent, other):
    n = events[0, 0]
    if n + 1 < events.shape[0]:
        events[n + 1, 0] = kind
        events[n + 1, 1] = robot
        events[n + 1, 2] = agent
        events[n + 1, 3] = other
        events[0, 0] = n + 1


@jit
def learner_index(k, i, m, n_robots):
    """The bank index of behaviour ``m`` of robot ``i`` of colony ``k``."""
    return (k * n_robots + i) * 2 + m


@jit
def set_genes(P, n, genes):
    """Learner ``n``'s meta-parameters from a genome."""
    P[n].alpha = genes[ALPHA]
    P[n].gamma = genes[GAMMA]
    P[n].lam = genes[LAM]
    P[n].c_beta = genes[C_BETA]
    P[n].beta_max = genes[BETA_MAX]


@jit
def birth_learners(k, slot, genes, parent, agent, bank, RF, RI, settings, n_robots):
    """The agent's side of a birth: the two learners of agent ``agent`` with ``genes`` in
    robot ``slot`` start afresh (zero weights and visit counts or, Lamarckian, those of robot
    ``parent``), with no behaviour taken up yet.
    """
    S, P, theta, traces, visits = bank[0], bank[1], bank[2], bank[3], bank[4]
    for m in range(2):
        n = learner_index(k, slot, m, n_robots)
        if settings[S_LAMARCKIAN] > 0.5 and parent >= 0:
            src = learner_index(k, parent, m, n_robots)
            theta[n] = theta[src]
            visits[n] = visits[src]
        else:
            theta[n] = 0.0
            visits[n] = 0
        s = S[n]
        s.n_steps = 0
        s.n_learning_steps = 0
        s.n_trials = 0
        s.n_choices = 0
        s.n_searches = 0
        learner_reset(S, traces, n)
        learner_begin_trial(S, traces, n)
        set_genes(P, n, genes)
        P[n].robot = LEARNER_OWNER + 2 * (agent % (MAX_AGENT_ID + 1)) + m
    RI[k, slot, MODULE] = -1
    RF[k, slot, POTENTIAL] = math.nan


@jit
def birth(k, slot, genes, parent, bank, RF, RI, CI, genomes, settings, n_robots, events):
    """An agent with ``genes`` takes over robot ``slot``; ``parent`` (or -1) for its
    generation and, when Lamarckian, its weights and visit counts.
    """
    agent = CI[k, NEXT_AGENT]
    CI[k, NEXT_AGENT] = agent + 1
    _log(events, EV_BORN, slot, agent, parent)
    birth_learners(k, slot, genes, parent, agent, bank, RF, RI, settings, n_robots)
    genomes[k, slot] = genes
    RI[k, slot, ALIVE] = 1
    RI[k, slot, AGENT] = agent
    RI[k, slot, GENERATION] = 0 if parent < 0 else RI[k, parent, GENERATION] + 1
    RI[k, slot, CAPTURES] = 0
    RI[k, slot, MATINGS] = 0
    RI[k, slot, BORN] = CI[k, STEP]
    RI[k, slot, ATTEMPT] = 0
    RF[k, slot, ENERGY] = settings[S_BIRTH_ENERGY] if parent >= 0 else RF[k, slot, ENERGY]
    RF[k, slot, POTENTIAL] = math.nan


@jit
def _slot(k, a, b, RI, n_robots):
    """Where an offspring goes: the lowest dead body, else the oldest live agent but a, b."""
    oldest = -1
    for i in range(n_robots):
        if RI[k, i, ALIVE] == 0:
            return i
        if i != a and i != b and (oldest < 0 or RI[k, i, BORN] < RI[k, oldest, BORN]):
            oldest = i
    return oldest


@jit
def _fitness(k, i, RI, step):
    hours = max(1, step - RI[k, i, BORN]) * STEP_SECONDS / 3600.0
    return (RI[k, i, CAPTURES] + RI[k, i, MATINGS]) / hours


@jit
def _tournament(k, RI, CI, n_robots, size, seed, event, j, step):
    """The fittest of ``size`` live agents drawn at (EVOLUTION, event, j..)."""
    live = 0
    for i in range(n_robots):
        live += RI[k, i, ALIVE]
    if live == 0:
        return -1
    best = -1
    best_f = -1.0
    for t in range(size):
        r = int(uniform(seed, CI[k, COLONY], WORLD, EVOLUTION, event, j + t) * live)
        for i in range(n_robots):
            if RI[k, i, ALIVE] == 1:
                if r == 0:
                    f = _fitness(k, i, RI, step)
                    if f > best_f:
                        best, best_f = i, f
                    break
                r -= 1
    return best


@jit
def _offspring(k, own, received, settings, seed, CI, child):
    """``mutate(crossover(own, received))`` into ``child``, with the colony's next event."""
    event = CI[k, EVENT]
    CI[k, EVENT] = event + 1
    crossover(own, received, settings[S_CROSSOVER], seed, CI[k, COLONY], WORLD, event, child)
    mutate(child, settings[S_MUTATION], settings[S_SCALE], LOW, HIGH, seed, CI[k, COLONY],
           WORLD, event)


@jit
def agent_mated(k, r, bank, RF, RI, n_robots):
    """The agent's side of a mating of robot ``r``: its mate learner, when active, gets its
    +1 and ends its episode (``learner_mated``).
    """
    if RI[k, r, MODULE] == MATE:
        S, P, theta, traces, phis = bank[0], bank[1], bank[2], bank[3], bank[5]
        learner_mated(S, P, theta, traces, phis, learner_index(k, r, MATE, n_robots))
        RF[k, r, POTENTIAL] = math.nan


@jit
def agent_captured(k, i, bank, RF, RI, n_robots):
    """The agent's side of a capture by robot ``i``: its forage learner, when active, gets
    its +1 and ends its episode.
    """
    if RI[k, i, MODULE] == FORAGE:
        S, P, theta, traces, phis = bank[0], bank[1], bank[2], bank[3], bank[5]
        learner_mated(S, P, theta, traces, phis, learner_index(k, i, FORAGE, n_robots))
        RF[k, i, POTENTIAL] = math.nan


@jit
def mate_begin(k, i, j, bank, RF, RI, CI, cp, n_robots, events):
    """A mating of robots i and j (the module doc, step 4), before the genomes: the counts,
    both refractory, both agents told (:data:`EV_MATED`) and their mate learners' +1.
    """
    CI[k, N_MATINGS] += 1
    CI[k, W_MATINGS] += 1
    step = CI[k, STEP]
    for r in (i, j):
        RI[k, r, MATINGS] += 1
        RI[k, r, REFRACTORY] = step + cp.mating_refractory
        _log(events, EV_MATED, r, RI[k, r, AGENT], j if r == i else i)
        agent_mated(k, r, bank, RF, RI, n_robots)


@jit
def mate_side(k, p, i, j, received, taken, bank, RF, RI, CI, genomes, settings, cp, seed,
              n_robots, child, events):
    """Partner ``p``'s side of the mating of i and j: the genome it ``received`` from the
    other over IR (``taken``: its link and learner accepted it), which the channel may
    corrupt (``payload_corruption``) and which is checked against the ranges: refused, it is
    counted and dropped; else, with embodied selection, ``p`` may have an offspring.
    """
    event = CI[k, EVENT]
    CI[k, EVENT] = event + 1
    cid = CI[k, COLONY]
    if settings[S_CORRUPTION] > 0.0 and \
            uniform(seed, cid, WORLD, EVOLUTION, event, 401) < settings[S_CORRUPTION]:
        g = min(received.shape[0] - 1,
                int(uniform(seed, cid, WORLD, EVOLUTION, event, 402) * received.shape[0]))
        received[g] = HIGH[g] + 1.0 + (HIGH[g] - LOW[g])
    if not taken or not genome_ok(received, LOW, HIGH):
        CI[k, REJECTED] += 1
        CI[k, W_REJECTED] += 1
        return
    if settings[S_EMBODIED] < 0.5 or RI[k, p, ALIVE] == 0:
        return
    chance = RF[k, p, ENERGY] if settings[S_ENERGY_DEPENDENT] > 0.5 else 1.0
    if uniform(seed, CI[k, COLONY], WORLD, EVOLUTION, event, 400) >= chance:
        return
    slot = _slot(k, i, j, RI, n_robots)
    if slot < 0:
        return
    _offspring(k, genomes[k, p], received, settings, seed, CI, child)
    if RI[k, slot, ALIVE] == 1:      # the oldest agent is replaced: it dies
        CI[k, DEATHS] += 1
        CI[k, W_DEATHS] += 1
    birth(k, slot, child, p, bank, RF, RI, CI, genomes, settings, n_robots, events)
    RF[k, p, ENERGY] = max(0.0, RF[k, p, ENERGY] - cp.mating_cost)
    CI[k, BIRTHS] += 1
    CI[k, W_BIRTHS] += 1


@jit
def _mate(k, i, j, bank, RF, RI, CI, genomes, settings, cp, seed, n_robots, scratch, events):
    """A mating of robots i and j (the module doc, step 4): each side receives the other's
    genome as it is (the engine's IR channel).
    """
    mate_begin(k, i, j, bank, RF, RI, CI, cp, n_robots, events)
    received = scratch[0]
    for side in range(2):
        p = i if side == 0 else j
        received[:] = genomes[k, j if side == 0 else i]
        mate_side(k, p, i, j, received, True, bank, RF, RI, CI, genomes, settings, cp, seed,
                  n_robots, scratch[1], events)


@jit
def _die(k, i, bank, RF, RI, CI, genomes, settings, seed, n_robots, scratch, events):
    RI[k, i, ALIVE] = 0
    RI[k, i, MODULE] = -1
    RF[k, i, ENERGY] = 0.0
    CI[k, DEATHS] += 1
    CI[k, W_DEATHS] += 1
    if settings[S_EMBODIED] > 0.5:
        return
    event = CI[k, EVENT]
    CI[k, EVENT] = event + 1
    size = int(settings[S_TOURNAMENT])
    a = _tournament(k, RI, CI, n_robots, size, seed, event, 500, CI[k, STEP])
    b = _tournament(k, RI, CI, n_robots, size, seed, event, 600, CI[k, STEP])
    if a < 0:
        return
    _offspring(k, genomes[k, a], genomes[k, b], settings, seed, CI, scratch[1])
    birth(k, i, scratch[1], a, bank, RF, RI, CI, genomes, settings, n_robots, events)
    CI[k, BIRTHS] += 1
    CI[k, W_BIRTHS] += 1


# -- the step -----------------------------------------------------------------------------------
@jit
def _potential(feature, size):
    """Phi of the shaping reward: 1 - size of the target seen, 0 when nothing is."""
    return 0.0 if feature == NONE else 1.0 - size


@jit
def _report(k, RI, CI, CF, genomes, reports, n_robots):
    """Close the report window of colony ``k``: one row of :data:`REPORT_NAMES` + genes."""
    row = CI[k, REPORTS]
    if row >= reports.shape[1]:
        return
    out = reports[k, row]
    hours = CI[k, W_ALIVE_STEPS] * STEP_SECONDS / 3600.0
    live = 0
    gen = 0.0
    for i in range(n_robots):
        if RI[k, i, ALIVE] == 1:
            live += 1
            gen += RI[k, i, GENERATION]
    out[0] = CI[k, STEP]
    out[1] = live
    out[2] = CF[k, W_ENERGY] / CI[k, W_ALIVE_STEPS] if CI[k, W_ALIVE_STEPS] else math.nan
    out[3] = CI[k, W_CAPTURES] / hours if hours > 0 else math.nan
    out[4] = CI[k, W_MATINGS] / hours if hours > 0 else math.nan
    out[5] = CI[k, W_BIRTHS]
    out[6] = CI[k, W_DEATHS]
    out[7] = CI[k, W_REJECTED]
    out[8] = gen / live if live else math.nan
    out[9] = CI[k, W_FORAGE_STEPS] / CI[k, W_ALIVE_STEPS] if CI[k, W_ALIVE_STEPS] else math.nan
    base = len(REPORT_NAMES)
    for g in range(genomes.shape[2]):
        m = 0.0
        for i in range(n_robots):
            if RI[k, i, ALIVE] == 1:
                m += genomes[k, i, g]
        m = m / live if live else math.nan
        v = 0.0
        for i in range(n_robots):
            if RI[k, i, ALIVE] == 1:
                v += (genomes[k, i, g] - m) ** 2
        out[base + g] = m
        out[base + genomes.shape[2] + g] = math.sqrt(v / live) if live else math.nan
    CI[k, REPORTS] = row + 1
    for c in (W_ALIVE_STEPS, W_CAPTURES, W_MATINGS, W_BIRTHS, W_DEATHS, W_REJECTED,
              W_FORAGE_STEPS):
        CI[k, c] = 0
    CF[k, W_ENERGY] = 0.0


@jit
def decide(k, i, bank, RF, RI, genomes, out, wheels, commands):
    """Stages 2 and 3 for live robot ``i`` of colony ``k``, what its agent does with what it
    sees (``out``, :func:`cr_sim.colony.look`'s): the behaviour its energy selects, begun
    afresh when taken up again; that learner's shaping reward and step; the robot's wheel
    command and attempt (``RI[k, i, ATTEMPT]``). Returns the behaviour.
    """
    S, P, theta, traces, visits, phis, q, rbf = bank
    n_robots = RI.shape[1]
    m = MATE if RF[k, i, ENERGY] >= genomes[k, i, MATE_THRESHOLD] else FORAGE
    n = learner_index(k, i, m, n_robots)
    if m != RI[k, i, MODULE]:
        RI[k, i, MODULE] = m
        learner_begin_trial(S, traces, n)
        RF[k, i, POTENTIAL] = math.nan
    if m == FORAGE:
        if out[4] >= 0.0:
            feature, angle, size = FACE, out[5], out[6]
        else:
            feature, angle, size = NONE, math.nan, math.nan
        w = genomes[k, i, W_FORAGE]
    else:
        feature, angle, size = int(out[1]), out[2], out[3]
        w = genomes[k, i, W_MATE]
    phi = _potential(feature, size)
    if w != 0.0 and not math.isnan(RF[k, i, POTENTIAL]):
        learner_reward(S, n, w * (P[n].gamma * phi - RF[k, i, POTENTIAL]))
    RF[k, i, POTENTIAL] = phi
    learner_step(S, P, theta, traces, visits, phis, q, rbf, n, feature, angle, size)
    a = S[n].action
    commands[k, i, 0] = wheels[a, 0]
    commands[k, i, 1] = wheels[a, 1]
    if S[n].attempt:
        RI[k, i, ATTEMPT] = 1
    return m


@jit
def observe(k, poses, commands, batteries, RI, seen, cp, cam, seed, CI, scratch):
    """Stage 1: the cells of robots and packs, and what every live robot sees (``seen``); a
    dead robot's command is a stop. Every attempt is cleared.
    """
    grids, boxes, blobs, features = scratch[0], scratch[3], scratch[4], scratch[5]
    x = poses[k]
    build_grids(x, batteries[k], cp, grids)
    for i in range(poses.shape[1]):
        RI[k, i, ATTEMPT] = 0
        if RI[k, i, ALIVE] == 0:
            commands[k, i, 0] = 0.0
            commands[k, i, 1] = 0.0
            continue
        look(x, RI[k, :, ALIVE], batteries[k], i, cp, cam, seed, CI[k, COLONY], CI[k, STEP],
             grids, boxes, blobs, features, seen[k, i])


@jit
def matings(k, bank, poses, RF, RI, CI, genomes, seen, settings, cp, irp, seed, scratch,
            events):
    """Stage 4: in robot order, each live robot that attempted mates with the live robot it
    sees when the IR link works both ways and neither is refractory (:func:`_mate`).
    """
    n_robots = poses.shape[1]
    for i in range(n_robots):
        j = mating_of(k, i, poses, RI, CI, seen, irp, seed)
        if j >= 0:
            _mate(k, i, j, bank, RF, RI, CI, genomes, settings, cp, seed, n_robots,
                  scratch[6], events)


@jit
def mating_of(k, i, poses, RI, CI, seen, irp, seed):
    """The robot that robot ``i`` mates with at this step (stage 4's rule), or -1."""
    step = CI[k, STEP]
    if RI[k, i, ATTEMPT] == 0 or RI[k, i, ALIVE] == 0 or step < RI[k, i, REFRACTORY]:
        return -1
    j = int(seen[k, i, 0])
    if j < 0 or RI[k, j, ALIVE] == 0 or step < RI[k, j, REFRACTORY]:
        return -1
    if mating_link(poses[k], i, j, irp, seed, CI[k, COLONY], step):
        return j
    return -1


@jit
def world_after(k, bank, poses, commands, batteries, placements, RF, RI, CI, CF, genomes,
                seen, reports, wp, cp, settings, seed, scratch, events):
    """Stage 5: the world drives one step; each live robot pays its energy, captures the pack
    it saw if it touches it, and dies at zero energy; the step ends (and a report window).
    """
    grids, pairs, work, genes, pair_cells = (scratch[0], scratch[1], scratch[2], scratch[6],
                                             scratch[7])
    n_robots = poses.shape[1]
    x = poses[k]
    step = CI[k, STEP]
    colony = CI[k, COLONY]
    reach = 2.0 * cp.body_radius + 2.0 * wp.max_wheel_speed * STEP_SECONDS
    m = neighbour_pairs(x, reach, grids[0], grids[1], pair_cells, pairs)
    drive_pairs(x, commands[k], STEP_SECONDS, wp, pairs, m, work)
    for i in range(n_robots):
        if RI[k, i, ALIVE] == 0:
            continue
        e = RF[k, i, ENERGY] - energy_drain(cp, commands[k, i, 0], commands[k, i, 1],
                                            STEP_SECONDS)
        b = int(seen[k, i, 4])
        if b >= 0 and capture(x, i, batteries[k, b, 0], batteries[k, b, 1], cp):
            e = min(1.0, e + cp.capture_energy)
            placements[k, b] += 1
            place_battery(batteries[k], b, cp, seed, colony, placements[k, b])
            seen[k, i, 4] = -1.0
            CI[k, N_CAPTURES] += 1
            CI[k, W_CAPTURES] += 1
            RI[k, i, CAPTURES] += 1
            _log(events, EV_CAPTURED, i, RI[k, i, AGENT], -1)
            agent_captured(k, i, bank, RF, RI, n_robots)
        RF[k, i, ENERGY] = e
        if e <= 0.0:
            _die(k, i, bank, RF, RI, CI, genomes, settings, seed, n_robots, genes, events)
        else:
            CI[k, W_ALIVE_STEPS] += 1
            CF[k, W_ENERGY] += e
    CI[k, STEP] = step + 1
    if (step + 1) % int(settings[S_REPORT]) == 0:
        _report(k, RI, CI, CF, genomes, reports, n_robots)


@jit
def colony_step(k, bank, poses, commands, batteries, placements, RF, RI, CI, CF, genomes,
                seen, reports, wp, cp, cam, irp, wheels, settings, seed, scratch, events):
    """One 200 ms control step of colony ``k`` (the module doc's five stages)."""
    events[0, 0] = 0
    observe(k, poses, commands, batteries, RI, seen, cp, cam, seed, CI, scratch)
    for i in range(poses.shape[1]):     # 2, 3: select, learn and decide
        if RI[k, i, ALIVE] == 1:
            if decide(k, i, bank, RF, RI, genomes, seen[k, i], wheels, commands) == FORAGE:
                CI[k, W_FORAGE_STEPS] += 1
    matings(k, bank, poses, RF, RI, CI, genomes, seen, settings, cp, irp, seed, scratch,
            events)
    world_after(k, bank, poses, commands, batteries, placements, RF, RI, CI, CF, genomes,
                seen, reports, wp, cp, settings, seed, scratch, events)


@jit
def new_scratch(n_robots, vision_cells, n_batteries, grid_cells):
    """The work arrays of a colony's step (``grid_cells``: the side, in cells, of the
    neighbour search's grid): (grids, pairs, work, boxes, blobs, features, genes, pair cells).
    """
    grids = (np.zeros(n_robots, np.int64), np.zeros(n_robots, np.int64),
             np.zeros(vision_cells * vision_cells + 1, np.int64),
             np.zeros(n_batteries, np.int64), np.zeros(n_batteries, np.int64),
             np.zeros(vision_cells * vision_cells + 1, np.int64))
    return (grids, np.zeros((8 * n_robots, 2), np.int64),
            np.empty((n_robots, 6)), np.zeros((3, 4)), np.zeros((2, 5)),
            np.zeros(2, np.int64), np.zeros((2, N_GENES)),
            np.zeros(grid_cells * grid_cells + 1, np.int64))


@jit
def run_colonies(bank, poses, commands, batteries, placements, RF, RI, CI, CF, genomes, seen,
                 reports, wp, cp, cam, irp, wheels, settings, seed, steps, grid_cells):
    """Advance every colony ``steps`` control steps (``grid_cells``: the side, in cells, of
    the neighbour search's grid).
    """
    n_robots = poses.shape[1]
    scratch = new_scratch(n_robots, cp.vision_cells, batteries.shape[1], grid_cells)
    events = new_events(n_robots)
    for k in range(poses.shape[0]):
        for _ in range(steps):
            colony_step(k, bank, poses, commands, batteries, placements, RF, RI, CI, CF,
                        genomes, seen, reports, wp, cp, cam, irp, wheels, settings, seed,
                        scratch, events)
