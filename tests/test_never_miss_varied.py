"""Never miss on varied tasks: random robots, families, limit sets and active bounds.

The other never-miss runs (``test_ipopt_random_tasks``, ``test_sqp_random_tasks``)
keep the paper's robot and velocity (+ acceleration) limits. Here every task draws:

- a **robot**: base and effector radii, arm lengths, joint range and, in a third of
  the tasks, arm azimuths off the symmetric 0/120/240 deg (``random_geometry``);
- a **square family** of 1 to 16 segments: all cubics but for +2 degrees on one
  segment (a quintic) or +1 on two (two quartics), anywhere up to 4 segments (3-5-3,
  3-4-4, 5-3-3-3, ...) and at the ends beyond (the paper's 4-3-...-3-4)
  (``random_degrees``);
- a **limit set**: velocity, with acceleration and/or jerk limits or neither;
- **key points** from a random walk of the joint angles inside the robot's range
  (each joint moves up to 35 % of the range per segment; in a third of the tasks the
  walk may come within 3 % of the range's ends);
- in a third of the tasks, the **joint range pulled in**: each end that the loose
  optimum's motion overshoots past every key point moves into that overshoot, so the
  range binds at the new optimum (or the task becomes infeasible);
- **time bounds** pulled onto the optimum of a loose box, as in the other runs (the
  upper bound cut below the largest optimal time, the lower one raised above the
  smallest, both, or neither).

A cut can leave a task infeasible; such a task counts as a miss only if the reference
certifies a point and a solver does not. The default and the slow run also assert that
every kind of constraint (joint range, each rate, each pulled time bound) binds at the
optimum of some of their tasks.

Both certified solvers, ``sqp`` and ``ipopt`` at their defaults, are judged against
one reference: the best total, each point checked by ``independent_violation``
(``conftest``: none of the package's spline, peak or range code), over both answers,
the improved PSO, the SQP from the PSO's answer, the upper bounds, 20 random starts and
the cheapest of 4,096 scaled shapes (another seed), and IPOPT from the PSO's answer,
the upper bounds, 6 random starts and the cheapest of 4,096 scaled shapes (a third
seed). A miss is a certified answer that fails the independent check, no certificate
on a task the reference solves, or a total more than ``RELATIVE`` above the reference
*and* above the same search held to the answer's own violation
(``test_sqp_random_tasks.matched_reference``) *and*, with both brought within 1e-12
of the limits, above it there (``floor_judgement``): near a degenerate or
ill-conditioned constraint the reference's 1e-9 of tolerance alone can be worth more
than 1e-7 of time.

``pytest -m slow -k varied_tasks_1000`` runs fifteen blocks of 1,000 tasks (seeds
30000-44999; ``-k "varied_tasks_1000 and 31000"`` one of them);
``-k cpu_tied_varied`` judges only each block's CPU-tied tasks (``CPU_TIE``: those whose
generation hangs on the CPU's rounding), to judge the blocks again on a new CPU;
``DELTA_OCP_TASK_SHARD=i/k``, ``DELTA_OCP_TASK_CLAIMS=dir`` and ``DELTA_OCP_TASK_LOG=path``
work as in ``test_ipopt_random_tasks``. The default run takes ``DEFAULT_TASKS`` of them.

**In 15,000 tasks IPOPT missed 7 and the SQP 24, both on two (37392 and 43089)** (each block
as the CPU that judged it builds it; the CPU-tied tasks of the first four judged again
on the sixth block's CPU add one SQP miss; on the fifteenth pass's CPU that task was
missed by both until IPOPT's fallback starts). The seventh block, 36000, had one SQP
miss, since fixed: in 7,000 tasks IPOPT 3, the SQP 6, never both on one task; the
eighth, 37000, added IPOPT 1 and the SQP 3, one task of them missed by both; the
ninth, 38000, the SQP 1; the tenth, 39000, IPOPT 1 (since fixed by its fallback
starts, ``IPOPT_FALLBACK_RUNS``) and the SQP 3, and on one of its tasks (39127,
``REFERENCE_BEATEN``) the reference itself is beaten; the eleventh, 40000, the SQP 1;
the twelfth, 41000, none; the thirteenth, 42000, IPOPT 1 and the SQP 4; the
fourteenth, 43000, IPOPT 2 and the SQP 6, one task of them (43089) missed by both; the
fifteenth, 44000, none (``benchmarks/never_miss_blocks.py`` tallies them block by
block). With ``segment_probes`` every known miss but the SQP's 39127 and 42402 is fixed.
History of the runs:

- First run (the loose solves then the SQP's, so a few tasks differ): 10 misses, the
  SQP 8 and IPOPT 4. 32 of its tasks had a key point on the joint range's end (within
  1e-9 of its width: the range pull puts it there when the motion does not overshoot
  the outermost key point), and 7 of the misses were among them. The SQP then left
  rows that no step can move out of its QP (``peak_sqp/local.py``, ``_steady_rows``).
- Second run: 9 misses, the SQP 3 and IPOPT 7, six of IPOPT's with a key point on the
  range's end (4.8e-7 to 1 % above). IPOPT's angle slots next to such a key point now
  take the neutral point (``knots_at_range_end`` in ``segment_nlp/build.py``).
- Third run, seeds 30000-30999 (seventh pass of issue 12; 43:18 and 45:30 min on two processes, and
  again as a passing test, 42:47 and 44:46 min): **2
  misses, both the SQP's**: a local optimum 17 % above that none of its five starts
  reaches (30065) and another 0.47 % above (30456). At 30456's point the three binding
  range extrema are not degenerate (|q''| there is 0.56-0.93 of its largest on the
  segment, eighth pass), and no step of at most 1e-4 s keeping the near-active rows to
  first order lowers the total by more than 1e-9 s (an LP on the SQP's gradients):
  IPOPT, started there, reaches the better point along a curved path (the straight
  one is infeasible in between: the checker's max_violation up to 5.1e-5).
  29 tasks have a key point within 1e-6 of the range's width from its end (28 of them
  to rounding); none missed. Above the reference by its tolerance only (not misses):
  30656 (SQP 1.9e-7, IPOPT 3.8e-7) and 30748 (both 1.2e-7). Binding at the SQP's
  answers, tasks per kind: joint range 301, velocity 720, acceleration 210, jerk 178,
  raised lower bound 384, cut upper bound 311.
- Fresh seeds 31000-31999 (eighth pass; 45:57 and about 51 min on two processes, with
  other work beside them), on the code before the next fix: 5 misses, IPOPT 3 and the
  SQP 2. Two of IPOPT's had key points on the range's end where the feasible set has
  no interior (31122: the last segment of joint 3 held on the bound between two such
  key points, every start stalled, 0.33 % above; 31750: 7.4e-4 above). Such tasks are
  now solved with IPOPT's bounds relaxed by 1e-10 (``RANGE_END_OPTIONS`` in
  ``segment_nlp/build.py``). The fix changes only tasks with a key point within 1e-6
  of the range's width from its end (their NLPs are built apart; a task without one
  was also generated without one), so only those were judged again on the fixed code:
  the 29 of the first block and the 40 of this one. None missed, but 31087 (the SQP,
  2.8e-7 above the search held to its own violation; its generation moved with the
  fix). Left, with the fix: IPOPT 31016 (a local optimum 5.2 % above from every start,
  also from 12 random starts, 4,096 scaled shapes, the rate shape, the lower bounds and
  the PSO's answer; started at the SQP's point, IPOPT stays there), the SQP 31036 (all
  four runs stop infeasible on a failed line search; IPOPT certifies one start) and
  31087. Above the reference by its tolerance only: 31106 (SQP 2.1e-7, IPOPT 2.4e-7),
  31490 (IPOPT 1.4e-7), 31649 (SQP 1.5e-7). Binding at the SQP's answers (the run
  before the fix): joint range 266, velocity 704, acceleration 222, jerk 179, raised
  lower bound 407, cut upper bound 302.
  The SQP now runs a run its line search stops outside once more from its least
  violating point with a fresh model (``peak_sqp/solve.py``, ``_restarts``): that
  certifies 31036 and lifts 30456 (its fourth run had stalled) onto the better
  optimum. The new end is one more candidate, so no SQP answer gets worse, and the
  SQP's other verdicts stand.
- Fresh seeds 32000-32999 (eighth pass, on 0acfd1d: IPOPT as now, the SQP before the
  restarts; 38:02 and 37:04 min on two processes): 4 misses. IPOPT 32793 (1.0e-6 above
  the search held to its own violation from every start, a key point 1.6e-5 of the
  range's width from its end: not marked, and marking it does not help). The SQP
  32392 (a local optimum 17 % above from all five starts), 32586 and 32808 (15 and 16
  segments; every run, and on the current code its restart too, stops outside on its
  line search). Above the reference by its tolerance only: 32521 (both 2.9e-7) and
  32775 (both 6.3e-7). Binding at the SQP's answers: joint range 259, velocity 707,
  acceleration 229, jerk 187, raised lower bound 376, cut upper bound 295.
- Ninth pass: IPOPT's 32793 and the SQP's 31087 are answers outside on a few rows,
  and the search held to their largest violation spreads it over all binding rows
  (32793: 1.1e-5 s of total per 1e-9 of violation). Both brought within 1e-12 of the
  limits (``floor_judgement``), IPOPT is 3.6e-9 above the search and the SQP 1.4e-13:
  not misses. The floor judgement runs only where the matched one finds a miss, so no
  other verdict of the three blocks moves (their other misses were judged again).
- Ninth pass: the SQP's 32586 and 32808 (15 and 16 segments) stopped 2.2e-3 to 1e-2
  outside from every run and restart, at totals 1.40-1.61 s below the optimum (2.01 s):
  the exact penalty, which follows the elastic QP's multipliers and so its slack price,
  was worth less than the time feasibility costs. A start whose restart stops outside
  too now runs again at ten times the price (``_repriced`` in ``peak_sqp/solve.py``),
  and both certify the optimum. That only adds candidates, so the SQP's other verdicts
  stand; the reference's own SQP searches gain them too, so block 32000 was run again
  on the fixed code (3dd49d4; 37:37 and 37:32 min on two processes, alone): 1 miss,
  the SQP's known 32392. Above the reference by its tolerance only: 32521 (SQP 2.8e-7,
  IPOPT 2.9e-7), 32775 (both 3.1e-6: the reference's repriced runs found a point
  2.5e-6 lower, within the tolerance) and 32793 (IPOPT 3.7e-6). Binding at the SQP's
  answers: joint range 261, velocity 709, acceleration 230, jerk 189, raised lower
  bound 378, cut upper bound 296.
  Block 31000 again on the fixed code (a4966c8; 43:55 and 48:02 min on two processes,
  with other work beside them): 1 miss, IPOPT's known 31016. Above the reference by its
  tolerance only: 31087 (SQP 8.5e-7, IPOPT 8.0e-7), 31106 (SQP 2.1e-7, IPOPT 2.4e-7),
  31490 (IPOPT 1.4e-7), 31649 (SQP 1.5e-7). Binding at the SQP's answers: joint range
  267, velocity 705, acceleration 223, jerk 179, raised lower bound 407, cut upper
  bound 302.
  Block 30000 again on a4966c8 (38:23 and 41:13 min on two processes): 1 miss, the
  SQP's known 30065. Above the reference by its tolerance only: 30249 (both 1.6e-7),
  30656 (SQP 1.9e-7, IPOPT 3.8e-7), 30748 (both 1.2e-7). So all three blocks ran on the
  final code.
- Tenth and eleventh passes: block 33000 on ebf9f4d (no solver changed since the ninth
  pass). The tenth pass judged 690 tasks (33000-33849 of shard 0, 33004-33527 of shard
  1) with no miss, on a machine about three times slower than before, and was stopped
  by the session's end; the eleventh judged the other 310 (a scratch loop over the same
  ``_miss``, on the same code) and found 3 misses, all local optima that the other
  solver's starts avoid. IPOPT 33952 (16 segments, velocity only, the upper bound cut):
  31 % above from all four starts (none of the 256 scaled shapes fits the cut box), and
  from 11 of 12 further random starts and the reference's own IPOPT search (the PSO's
  answer, 4,096 scaled shapes); the SQP reaches the optimum from one default start and
  8 of those 12.
  The SQP 33638 (0.58 % above) and 33996 (3.0 % above; 16 segments, all three rates
  limited) from all five starts, where IPOPT reaches the optimum from all five. In each
  the straight line between the two answers leaves the limits (the checker's
  max_violation along it up to 2.8e-2, 0.12 and 0.52).
  Binding at the SQP's answers of the 310: joint range 82, velocity 224, acceleration
  80, jerk 53, raised lower bound 116, cut upper bound 81. The block's end-of-run
  checks ran on neither part as a whole.
- Twelfth pass: block 34000 on a215d01 (the faster condensed spline solve of d5175b4
  gives the same bits), 52:49 min on each of two processes with other work beside
  them: 3 misses, each a local optimum that the other solver reaches. The
  SQP 34010 (15 segments, velocity and jerk limits): 5.7 % above from all five starts
  and from 8 of 12 further random ones; IPOPT reaches the optimum from all five. The
  SQP 34984 (15 segments, velocity and jerk limits): 0.051 % above from all five starts
  and 8 of 12 random ones; IPOPT from two of its five. IPOPT 34629 (11 segments, all
  three rates limited): 1.39 % above from all five starts and 10 of 12 random ones; the
  SQP from two of its five. Above the reference by its tolerance only: 34032 (SQP
  1.1e-7, IPOPT 1.3e-7), 34302 (SQP 5.6e-7, IPOPT 5.9e-7), 34841 (IPOPT 1.0e-7), 34941
  (SQP 1.1e-7, IPOPT 1.2e-7). Binding at the SQP's answers: joint range 267, velocity
  718, acceleration 226, jerk 176, raised lower bound 402, cut upper bound 298.
  This block ran on another CPU (an AMD EPYC) than the four before it, and the range
  pull rounds differently there for motions that stop on their outermost key point
  (``_pull_range``): three of the four tasks of ``KEY_POINT_ON_RANGE_END`` came out
  with a loose range, so those four are now built with the tie rule. Each block's
  tasks are as its CPU generates them.
- Thirteenth pass, on the twelfth pass's AMD EPYC. The CPU-tied tasks of blocks
  30000-33999 (a range pull within 1e-9 of the range's width of a tie: 442 tasks)
  judged as this CPU builds them, by a scratch loop with the selection and judgement
  of ``test_cpu_tied_varied_tasks`` (written after it), 55 min on two processes: one
  miss, the SQP on 33580 (9 segments, velocity and acceleration; its peak 1.1e-16
  beyond the outermost key point puts the range's end on it): 5.4e-4 above the
  reference and 8.1e-7 at the floor; IPOPT passes. It is kept in ``CPU_TIED_MISSES``.
  Then block 35000 on e69faaa, 49:50 and 49:11 min on two processes (other work beside
  them for a part): 2 misses, both the SQP's, and of a kind not seen before: no start
  certified. On 35641 (11 segments, velocity and acceleration) all four starts stop
  outside the limits in the line search, after a restart and a repricing each (the
  best 1.3e-5 above the reference); IPOPT certifies from one of its four. On 35878
  (12 segments, all three rates) all four stop outside 2.7e-8 below the optimum;
  IPOPT certifies from all four. ``sqp_ipopt`` reaches the reference on both (4.8e-9
  and 8.7e-9 above). Above the reference by its tolerance only: 35107 (SQP 1.7e-7,
  IPOPT 1.8e-7), 35687 (SQP 2.1e-7). Binding at the SQP's answers: joint range 235,
  velocity 714, acceleration 217, jerk 187, raised lower bound 414, cut upper bound 315.
- Fourteenth pass: the SQP's two misses of block 35000 fixed by a fallback
  (``RESTORED_RUNS``): when no point of any start passes the checker, each start's least
  violating end is brought inside by least-norm steps and run again. Both reach the
  reference; the fallback runs on no task where something certifies, so the other
  5,998 tasks' answers are as judged. The SQP: 6 misses in 6,000. Then block 36000 on
  4806ae0 (the AMD EPYC), two processes for 71 min with ``.ci/run`` beside them for
  most of it, stopped for time: 511 tasks judged (36000-36496 and 14 of
  36497-36525), **no miss**. The block's end-of-run checks did not run.
- Fifteenth pass, on a new CPU (``ZEN5``: an AMD EPYC of family 26). Block 36000
  continued by a scratch loop over ``_miss`` on 0696974: 309 tasks (36497-36808), one
  SQP miss, 36622 (every run stopped outside the joint range; IPOPT reaches the
  reference), fixed by a second fallback of eight random starts (``FALLBACK_RUNS``).
  Then the other 194 on 20bc9fc, no miss: **block 36000 judged whole, IPOPT 0 misses,
  the SQP 1, now fixed** (binding in the last 194: range 55, velocity 136,
  acceleration 52, jerk 28, lower bound 76, upper bound 57). So in 7,000 tasks IPOPT
  missed 3 and the SQP 6. The known misses judged again on this CPU: three outcomes
  move (``NOT_MISSED_ON``, ``MISSED_ONLY_ON``, ``CERTIFIED_UNRESTORED_ON``), one of
  them 33580 as its tie rule builds it, which both solvers miss here (IPOPT fails from
  every start).
- Sixteenth pass (ZEN5): IPOPT adds the eight fallback starts when a point is
  certified but none by a run it solved; 33580 then reaches the reference
  (``IPOPT_FALLBACK_RUNS``), so no task of the tables is missed by both solvers on
  either CPU. The fallback only adds candidates, so no answer judged before gets worse.
- Seventeenth pass, on an AMD EPYC of family 25 (Zen 3): block 37000 on 44ecf5e, two
  processes (a first try on d8dc71d, about 290 tasks, was lost with the machine but
  found 37154 and 37165 too). All 1,000 judged (1:46 and 1:38 h): IPOPT 1 miss, the
  SQP 3 (binding: range 287, velocity 722, acceleration 213, jerk 195, lower bound
  407, upper bound 301). The SQP's: 37154 (7 segments, 1.9e-7 above: its answer
  1.1e-9 inside every limit) and 37165 (15 segments, a local optimum 7.3 % above from
  all 5 starts; IPOPT reaches the optimum from 4 of 5). IPOPT's, 37392 (14 segments,
  velocity and jerk), the SQP misses too: from every default start both end 0.39 %
  above, and of the 16 fallback starts of both only one SQP run reaches the optimum,
  which makes the ninth segment short (0.021 against 0.114 s) and its neighbours
  longer. The first task missed by both solvers, so ``sqp_ipopt`` misses it too (a
  strict expected failure).
- Eighteenth pass, the same CPU: block 38000 on 89be63e, two processes, the first
  shard's last 108 tasks judged backwards by a third (a scratch loop over ``_miss``)
  to finish within the session. IPOPT no miss, the SQP 1: 38427 (14 segments,
  velocity and jerk), a local optimum 1.85 % above from all 5 starts; IPOPT reaches
  the optimum from 2 of 5, and its optimum, like 37392's, makes one segment short.
  With more starts (``MORE_STARTS``) both solvers reach it, and ``sqp_ipopt`` with
  them reaches the reference on every known-miss task.
- Nineteenth pass, the same CPU: block 39000 on de6e269 (the judged code; the pass
  changed none of it), two processes from a git worktree, each shard's last tasks
  judged backwards by a third and a fourth process (scratch loops over ``_miss``) to
  finish within the session. IPOPT 1 miss, the SQP 3: IPOPT's 39543 (8 segments, all
  three rates: every start, the old path's too, stops at the 300-iteration cap, so
  nothing is certified; the SQP reaches the reference, and IPOPT does with
  ``MORE_STARTS``); the SQP's 39127 (9 segments, velocity and jerk, 0.066 % above),
  39303 and 39373 (12 segments, all three rates, 0.75 % and 1.1 % above), local optima
  from every start, which IPOPT leaves from 1 or 2 of its starts (``MORE_STARTS`` does
  not help the SQP there). ``sqp_ipopt`` reaches the reference on all four. On 39127
  IPOPT's first-order exchange (``slot_correction=False``) certifies a point 3.8e-4
  below the reference from every start, a basin the default exchange, the SQP and the
  reference's searches all miss (``REFERENCE_BEATEN``).
- Twentieth pass, the same CPU: IPOPT's fallback starts now also run when nothing is
  certified and the verdict is not INFEASIBLE (``segment_nlp/solve.py``,
  ``_wants_fallback_starts``); on 39543, 2 of the 8 certify the reference's optimum, so
  it left ``KNOWN_MISSES`` for ``IPOPT_FALLBACK_RUNS``. The rule only adds candidates
  where the answer was not certified, so no other judged outcome of the blocks moves:
  such an answer was either a known miss (39543 alone) or on a task that no search
  solves. The reference audited with the first-order exchange
  (``benchmarks/bench_exchange_audit.py``) on 1,389 tasks spread over the ten blocks
  (every 5th of 30000-35859, every 10th to 35955, every 20th from 35860): it certified
  below both default solvers on one, 31820 (1.5e-7 below the reference, both solvers
  1.9e-7 above it by raw totals), above them on four. (Twenty-fifth pass: that point
  lies 5.6e-10 outside the joint range, theirs 2.5e-10, and judged as a miss is judged
  it makes no miss, ``TOLERANCE_BEATEN``.)
- Twenty-first pass, the same CPU: block 40000 on dd4d674, two processes from a git
  worktree (the pass's one solver change, no INFEASIBLE verdict when every judge
  raised, moves an answer only where every start of the old path raised). IPOPT no miss,
  the SQP 1: 40070 (13 segments, velocity and acceleration), local optima 1.7 % to
  9.1 % above from all four starts (none of the 256 scaled shapes certifies); IPOPT
  reaches the reference from all four, so ``sqp_ipopt`` does.
- Twenty-second pass, the same CPU: block 41000 on e455756, two processes from a git
  worktree, each shard's last tasks judged backwards by a scratch loop over
  ``_miss``: no miss of either solver.
- Twenty-third pass, the same CPU: segment probes (``segment_probes``: the solver again
  from its answer with each t_k in turn on its lower bound, the lower kept) fix every
  known miss but the SQP's 39127 and 42402 (``test_segment_probes_fix_the_known_misses``,
  ``PROBES_LEAVE``). Block 42000 on 7177af8 (tests only changed since), two processes
  from a git worktree sharing the tasks by ``DELTA_OCP_TASK_CLAIMS``: IPOPT's 42196 (10
  segments, v + a, 7.9 % above from all five starts, its optimum's t2 on the raised
  lower bound), the SQP's 42318 (16 segments, v + j, 6.7 % above), 42402 (3
  segments, velocity only, 0.54 % above its matched search; ``sqp_ipopt`` with
  ``MORE_STARTS`` misses it too, ``MORE_STARTS_LEAVE``), 42773 (7 segments, v + a,
  0.56 % above from all four starts) and 42910 (9 segments, v + j, 1.1 % above from all
  five starts); IPOPT reaches the reference on the SQP's four, the SQP on IPOPT's one,
  so ``sqp_ipopt`` misses none of them.
- Twenty-fourth pass, the same CPU: ``sqp_ipopt`` runs its SQP with the segment probes
  by default (``sqp_probes``). Block 43000 on 6413322 (the pass changed no code of
  ``ipopt`` or ``sqp``), two processes from a git worktree sharing the tasks: IPOPT 2
  misses, the SQP 6: 43089 (12 segments, all three rates) missed by both, 0.039 %
  above from every start of each, the second such task after 37392; IPOPT's 43042 (13
  segments, v + j, 0.48 %); the SQP's 43031, 43226, 43236, 43682 and 43937 (14, 14, 3,
  15 and 15 segments; 1.7-3.8 %). The probes fix all eight, so ``sqp_ipopt`` misses
  none of the block.
- Twenty-sixth pass, on ``ZEN5`` (AMD EPYC, family 26, model 2): block 44000 on d39abef
  (no solver code changed since the twenty-fourth pass), two processes from a git
  worktree sharing the tasks (1:44 h): no miss of either solver. Above the reference by
  its tolerance only: 44024 (SQP 3.1e-7), 44816 (IPOPT 1.1e-7). Binding at the SQP's
  answers: joint range 279, velocity 721, acceleration 225, jerk 175, raised lower bound
  395, cut upper bound 313.
- Twenty-seventh pass, on ``ZEN5``: the known misses of blocks 37000-43000 (judged on
  ``ZEN3``) as the twenty-sixth pass judged them there are tabled: the SQP's 37154,
  42402, 42773 and 43236 and both solvers' 43089 are reached there (``NOT_MISSED_ON``),
  IPOPT misses 43937 there only (``MISSED_ONLY_ON``), and 39127 builds another task
  there (``BUILT_OTHERWISE_ON``; the tie rule rebuilds the judged one). 42402, whose
  range pull is within 2.2e-16 of a tie too, builds the same task on both CPUs (IPOPT's
  answer is the Zen 3's, ``MORE_STARTS_LEAVE``), not another as the twenty-sixth pass
  took it to.
  The CPU-tied tasks of blocks 37000-43000 judged on ZEN5 (``-k "cpu_tied_varied and
  37000"`` and so on): the SQP misses 37984 (``CPU_TIED_MISSES``).

The slow test passes when both solvers miss exactly their known misses
(``KNOWN_MISSES``, all of them: a fixed one must leave the table);
``test_known_misses`` keeps them as strict expected failures: the three of the first
three blocks in the default run, the later ones (``SLOW_KNOWN_MISS_TASKS``) with
``pytest -m slow -k known_misses``, which runs them all.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import replace
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import pytest
from conftest import _extremes, independent_violation, reference_local_coefficients
from test_ipopt_random_tasks import (
    LONG,
    NOT_JUDGED,
    RELATIVE,
    SCALED_START_ONLY,
    _certified_independently,
    run_tasks,
)
from test_sqp_random_tasks import (
    MATCHED_FLOOR,
    floor_judgement,
    matched_reference,
    reference_total,
)

from delta_ocp import DeltaGeometry, KinematicLimits, forward_kinematics
from delta_ocp.errors import DeltaOCPError
from delta_ocp.problem import SegmentTimeProblem
from delta_ocp.solvers.registry import solve
from delta_ocp.solvers.segment_nlp.solve import solve_ipopt
from delta_ocp.solvers.swarm import solve_pso

LOOSE_BOUNDS_S = (0.01, 0.8)
MAX_SEGMENTS = 16
#: Paths up to this many segments get their extra degrees anywhere (``random_degrees``).
FREE_PLACEMENT = 4
#: Tasks of the default run (seeds 30000-30011): every family shape, limit set and robot
#: kind occurs in them (``test_the_default_tasks_vary``).
DEFAULT_TASKS = 12
DEFAULT_SEEDS = range(30_000, 30_000 + DEFAULT_TASKS)
#: Share of the range kept free at each end for the key points, and in the tasks that
#: crowd the range's ends.
ANGLE_MARGIN, EDGE_MARGIN = 0.1, 0.03
#: Largest move of a joint from one key point to the next, as a share of its range.
STEP = 0.35


def random_geometry(rng) -> DeltaGeometry:
    """A Delta robot of random size and joint range; a third with uneven arm azimuths."""
    while True:
        upper_arm = rng.uniform(150.0, 450.0)
        lower = math.radians(rng.uniform(-70.0, -20.0))
        upper = math.radians(rng.uniform(60.0, 110.0))
        azimuths = np.radians([0.0, 120.0, 240.0])
        if rng.random() < 1.0 / 3.0:
            azimuths = azimuths + np.radians(rng.uniform(-20.0, 20.0, size=3))
        try:
            return DeltaGeometry(
                base_radius_mm=rng.uniform(60.0, 250.0),
                effector_radius_mm=rng.uniform(15.0, 80.0),
                upper_arm_mm=upper_arm,
                lower_arm_mm=upper_arm * rng.uniform(1.4, 3.0),
                arm_angles_rad=tuple(float(a) for a in azimuths),
                joint_limits_rad=(lower, upper),
            )
        except DeltaOCPError:  # cannot close, or elbows on the axis: draw again
            continue


def random_degrees(rng) -> tuple[int, ...]:
    """A square family of 1 to 16 segments: cubics, plus 2 degrees on one or two of them.

    Up to ``FREE_PLACEMENT`` segments the extra degrees go anywhere (3-5-3, 4-4, 3-3-4-4,
    ...). Longer paths get them at the ends (4-3-...-3-4): elsewhere the cubics between
    them and an end are fixed one after another from that end, a recursion whose error
    grows with every segment (a 3-3-5-3-... path of 14 segments swings through thousands
    of joint ranges at uniform times).
    """
    n_segments = int(rng.integers(1, MAX_SEGMENTS + 1))
    degrees = np.full(n_segments, 3)
    if n_segments > FREE_PLACEMENT:
        degrees[[0, -1]] = 4
    elif n_segments == 1 or rng.random() < 0.3:
        degrees[rng.integers(n_segments)] += 2
    else:
        degrees[rng.choice(n_segments, size=2, replace=False)] += 1
    return tuple(int(d) for d in degrees)


def random_limits(rng, scale: float) -> KinematicLimits:
    """Velocity limits, and acceleration and jerk limits in 1/2 and 1/3 of the tasks.

    ``scale`` (the robot's arm length over the paper's) slows a big robot down, so that
    the loose box holds a feasible motion.
    """
    velocity = rng.uniform(3.0, 15.0, size=3) / scale
    acceleration = rng.uniform(100.0, 800.0, size=3) / scale if rng.random() < 0.5 else None
    jerk = rng.uniform(1e3, 3e4, size=3) / scale if rng.random() < 1.0 / 3.0 else None
    return KinematicLimits(velocity, acceleration, jerk)


def _key_angles(rng, geometry, n_points: int) -> np.ndarray:
    """Joint angles (n_points, 3) of a pick-and-place-like path: a random walk that moves
    each joint by up to ``STEP`` of the range per segment, inside the range's margins
    (crowding its ends in a third of the tasks, so that the joint range binds)."""
    low, high = geometry.joint_limits_rad
    margin = (EDGE_MARGIN if rng.random() < 1.0 / 3.0 else ANGLE_MARGIN) * (high - low)
    low, high = low + margin, high - margin
    steps = rng.uniform(-STEP, STEP, size=(n_points - 1, 3)) * (high - low)
    angles = [rng.uniform(low, high, size=3)]
    for step in steps:
        angles.append(np.clip(angles[-1] + step, low, high))
    return np.array(angles)


def _draw_loose(rng) -> SegmentTimeProblem:
    """A random reachable task on the loose box whose slowest motion is feasible.

    The family is drawn once, so that long paths (rejected more often) keep their share.
    """
    degrees = random_degrees(rng)
    while True:
        geometry = random_geometry(rng)
        angles = _key_angles(rng, geometry, len(degrees) + 1)
        limits = random_limits(rng, geometry.upper_arm_mm / 300.0)
        try:
            points = forward_kinematics(angles, geometry)
            problem = SegmentTimeProblem(
                points, limits, time_bounds_s=LOOSE_BOUNDS_S, degrees=degrees, geometry=geometry
            )
        except DeltaOCPError:  # unreachable, or IK lands outside the range: draw again
            continue
        slowest = np.full(problem.n_segments, LOOSE_BOUNDS_S[1])
        if problem.evaluate(slowest[None]).check.max_violation[0] <= 0.0:
            return problem


def _angle_extremes(problem: SegmentTimeProblem, times_s) -> tuple[float, float]:
    """(lowest, highest) joint angle of the motion, by the independent spline of conftest."""
    pieces = reference_local_coefficients(problem.knots_rad, times_s, problem.degrees)
    extremes = [
        _extremes(poly[:, joint], duration)
        for duration, poly in zip(times_s, pieces, strict=True)
        for joint in range(poly.shape[1])
    ]
    return min(low for low, _ in extremes), max(high for _, high in extremes)


#: With ``tie_of_range`` (``_pull_range``): an extreme of the motion within this fraction
#: of the range's width of the outermost key point counts as overshooting it by nothing.
TIE_OF_RANGE = 1e-12

#: A task whose range pull met an extreme within this fraction of the range's width of
#: the outermost key point is CPU-tied: another CPU's rounding may build it otherwise.
CPU_TIE = 1e-9
#: Per task seed generated, the smallest such gap its range pulls met (no entry: none).
TIE_GAPS: dict[int, float] = {}


def _range_tie_gap(problem: SegmentTimeProblem, extremes) -> float:
    """How far the motion's (lowest, highest) angle is from the outermost key points,
    in range widths."""
    lowest, highest = extremes
    knots = problem.knots_rad
    lower, upper = problem.geometry.joint_limits_rad
    return min(abs(highest - knots.max()), abs(knots.min() - lowest)) / (upper - lower)


def _pull_range(rng, problem: SegmentTimeProblem, extremes, tie_of_range: float = 0.0):
    """The task with its joint range cut into the motion's overshoot beyond the key points.

    ``extremes`` is the optimal motion's (lowest, highest) joint angle
    (:func:`_angle_extremes`).

    Each end of the range that the optimal motion overshoots past every key point moves
    to a random place between the outermost key point and the overshoot's peak, so that
    the range binds at the new optimum (or the task becomes infeasible).

    A motion that stops on its outermost key point peaks there, and whether it then
    overshoots by a rounding error depends on the CPU's BLAS kernels (31 of the tasks
    30000-30353 have such a peak within 1e-9 of the range). The runs keep that rule as
    it rounds on the CPU that judges them (``tie_of_range`` 0, the tasks as they were);
    with ``TIE_OF_RANGE`` such a peak counts as overshooting by nothing, so the end moves
    onto the key point and the draws that follow are the same on every CPU.
    """
    lowest, highest = extremes
    knots = problem.knots_rad
    lower, upper = problem.geometry.joint_limits_rad
    tie = tie_of_range * (upper - lower)
    if highest > knots.max() - tie:
        upper = knots.max() + max(highest - knots.max(), 0.0) * rng.uniform(0.2, 0.95)
    if lowest < knots.min() + tie:
        lower = knots.min() - max(knots.min() - lowest, 0.0) * rng.uniform(0.2, 0.95)
    geometry = replace(problem.geometry, joint_limits_rad=(float(lower), float(upper)))
    return replace(problem, geometry=geometry)


def _loose_optimum(rng, seed: int, tie_of_range: float = 0.0):
    """A loose task and its optimum, its range pulled in a third of the tasks.

    The loose solves are IPOPT's scaled start alone (``SCALED_START_ONLY``), not either
    solver under test at its default, so that the tasks do not move with their code.
    """
    while True:
        loose = _draw_loose(rng)
        first = solve_ipopt(loose, seed=seed, **SCALED_START_ONLY)
        if not first.success:
            continue
        if rng.random() >= 1.0 / 3.0:
            return loose, first.x
        extremes = _angle_extremes(loose, first.x)
        TIE_GAPS[seed] = min(TIE_GAPS.get(seed, np.inf), _range_tie_gap(loose, extremes))
        pulled = _pull_range(rng, loose, extremes, tie_of_range)
        again = solve_ipopt(pulled, seed=seed, **SCALED_START_ONLY)
        if again.success:
            return pulled, again.x


@lru_cache(maxsize=32)  # the default run's tests share tasks; each costs IPOPT solves
def varied_task(seed: int, tie_of_range: float = 0.0) -> SegmentTimeProblem:
    """Task ``seed``: a loose random task with its time bounds pulled onto the optimum."""
    rng = np.random.default_rng([20_261_215, seed])
    loose, times = _loose_optimum(rng, seed, tie_of_range)
    lower, upper = LOOSE_BOUNDS_S
    mode = rng.integers(4)  # 0: upper bound cut, 1: lower bound raised, 2: both, 3: neither
    if mode in (0, 2):
        upper = max(float(np.max(times)) * (1.0 - rng.uniform(0.002, 0.08)), 1.5 * lower)
    if mode in (1, 2):
        lower = min(float(np.min(times)) * (1.0 + rng.uniform(0.01, 0.4)), 0.9 * upper)
    return replace(loose, time_bounds_s=(lower, upper))


#: What binds at the SQP's certified answer, per task run (``binding``).
BINDING: dict[int, frozenset] = {}
#: A ratio within this of its limit (or a time of its bound) counts as binding.
BINDS = 1e-7


def binding(problem: SegmentTimeProblem, times_s) -> frozenset:
    """What is active at a certified point: "range", "v", "a", "j", "lower", "upper"."""
    check = problem.evaluate(np.asarray(times_s, dtype=float)[None]).check
    active = set()
    if check.joint_range_violation is not None and check.joint_range_violation[0] >= -BINDS:
        active.add("range")
    ratios = {"v": check.velocity_ratio, "a": check.acceleration_ratio, "j": check.jerk_ratio}
    active |= {name for name, ratio in ratios.items() if ratio[0] >= 1.0 - BINDS}
    lower, upper = problem.time_bounds_s
    if lower > LOOSE_BOUNDS_S[0] and np.any(np.isclose(times_s, lower, rtol=BINDS, atol=0.0)):
        active.add("lower")
    if upper < LOOSE_BOUNDS_S[1] and np.any(np.isclose(times_s, upper, rtol=BINDS, atol=0.0)):
        active.add("upper")
    return frozenset(active)


class Judged(NamedTuple):
    """A task, both default answers and what the reference searches found."""

    problem: SegmentTimeProblem
    results: dict
    reference: float
    seed: int
    searched: np.ndarray  # IPOPT's search's point
    swarm: object  # the improved PSO's result, the searches' shared start

    def matched(self, answer_s, extra=()) -> float:
        """:func:`matched_reference` of ``answer_s`` over both answers, the searches and
        the ``extra`` time vectors (another method's points taken into the reference)."""
        return matched_reference(
            self.problem, self.seed, answer_s, self._candidates(extra), self.swarm
        )

    def at_floor(self, answer_s, extra=()):
        """:func:`floor_judgement` of ``answer_s`` over the same points as :meth:`matched`."""
        return floor_judgement(
            self.problem, self.seed, answer_s, self._candidates(extra), self.swarm
        )

    def _candidates(self, extra) -> list:
        answers = [r.x for r in self.results.values() if r.success]
        return [*answers, self.searched, *extra]


@lru_cache(maxsize=8)  # both solvers' known misses of one task share it
def _judged(seed: int, tie_of_range: float = 0.0) -> Judged:
    """Task ``seed`` (``varied_task(seed, tie_of_range)``), both default answers and the
    reference total.

    The reference unites two searches: the SQP's (``test_sqp_random_tasks``: the PSO's
    answer, then 23 SQP starts from it) and IPOPT's (``test_ipopt_random_tasks`` at the
    long runs' effort: 9 starts from the PSO's answer, the upper bounds, 6 random ones
    and the cheapest of 4,096 scaled shapes), each point checked independently. The
    PSO runs once for both.
    """
    problem = varied_task(seed, tie_of_range)
    results = {name: solve(problem, name, seed=seed) for name in ("sqp", "ipopt")}
    candidates = [r.x for r in results.values() if r.success]
    swarm = solve_pso(problem, variant="improved", seed=seed)
    searched = _ipopt_search(problem, swarm, seed)
    reference = reference_total(problem, [*candidates, searched], seed, swarm=swarm)
    return Judged(problem, results, reference, seed, searched, swarm)


def _ipopt_search(problem, swarm, seed: int) -> np.ndarray:
    start = [swarm.x] if np.all(np.isfinite(swarm.x)) else None
    return solve_ipopt(
        problem,
        starts=start,
        n_random_starts=LONG.random_starts,
        include_upper_start=True,
        n_scaled_samples=LONG.scaled_samples,
        seed=seed + 200_000,
    ).x


#: Answers above the reference only by its tolerance (within RELATIVE of the matched
#: reference), by task: reported by the slow run, not counted as misses.
TOLERANCE_ONLY: dict[int, list[str]] = {}


def _solver_miss(seed: int, name: str, tie_of_range: float = 0.0) -> str | None:
    """What went wrong for solver ``name`` on task ``seed``, or None."""
    return _answer_miss(seed, name, _judged(seed, tie_of_range).results[name], tie_of_range)


def _answer_miss(seed: int, name: str, result, tie_of_range: float = 0.0) -> str | None:
    """What is wrong with ``result`` (solver ``name``'s on task ``seed``), or None."""
    judged = _judged(seed, tie_of_range)
    problem, reference = judged.problem, judged.reference
    if result.success and not _certified_independently(problem, result.x):
        return f"{name}: certified x={result.x} fails the independent check"
    if not np.isfinite(reference):  # no point passes: nothing to miss
        return None
    if not result.success:
        return f"{name}: {result.status.value} but reference {reference!r}"
    if result.fun <= reference * (1.0 + RELATIVE):
        return None
    matched = judged.matched(result.x)
    if result.fun > matched * (1.0 + RELATIVE):
        floor = judged.at_floor(result.x)
        if floor is None or floor[0] > floor[1] * (1.0 + RELATIVE):
            at = "" if floor is None else f"; at the floor {floor[0]!r} against {floor[1]!r}"
            return f"{name}: {result.fun!r} above reference {reference!r} ({matched!r} matched{at})"
    TOLERANCE_ONLY.setdefault(seed, []).append(f"{name} {result.fun / reference - 1:.1e}")
    return None


#: The known misses (``KNOWN_MISSES``) met by the tasks run, and the tasks run.
KNOWN_SEEN: set[tuple[int, str]] = set()
TASKS_RUN: set[int] = set()


def _miss(seed: int) -> str | None:
    """What went wrong on task ``seed`` for either solver, or None (known misses aside)."""
    problem, results = _judged(seed)[:2]
    TASKS_RUN.add(seed)
    _record_binding(seed, problem, results["sqp"])
    misses = []
    for name in results:
        miss = _solver_miss(seed, name)
        if miss is not None and (seed, name) in KNOWN_MISSES:
            KNOWN_SEEN.add((seed, name))
        elif miss is not None and (seed, name) not in CPU_TIED_MISSES:
            misses.append(miss)
    if not misses:
        return None
    family = "-".join(map(str, problem.degrees))
    return f"task {seed} ({family}, orders {problem.limits.active_orders}): " + "; ".join(misses)


def _record_binding(seed: int, problem, sqp_answer) -> None:
    """Note which kinds of constraint bind at the SQP's answer to task ``seed``."""
    if sqp_answer.success:
        BINDING[seed] = binding(problem, sqp_answer.x)


def _coverage(seeds) -> dict[str, int]:
    """How many of the tasks run had each kind of constraint binding at the optimum."""
    kinds = ("range", "v", "a", "j", "lower", "upper")
    return {kind: sum(kind in BINDING.get(seed, ()) for seed in seeds) for kind in kinds}


def test_the_default_tasks_vary():
    """The default run's tasks cover what the module says it varies (not a toy sample)."""
    tasks = [varied_task(seed) for seed in DEFAULT_SEEDS]
    paper_spacing = np.radians([0.0, 120.0, 240.0])
    assert len({t.geometry for t in tasks}) == DEFAULT_TASKS
    assert any(not np.allclose(t.geometry.arm_angles_rad, paper_spacing) for t in tasks)
    assert len({t.n_segments for t in tasks}) >= 6
    assert {5, 4} <= {max(t.degrees) for t in tasks}
    assert any(t.degrees[0] != t.degrees[-1] for t in tasks)  # placements other than 4-..-4
    assert len({t.limits.active_orders for t in tasks}) >= 3
    assert any(t.time_bounds_s[1] < LOOSE_BOUNDS_S[1] for t in tasks)
    assert any(t.time_bounds_s[0] > LOOSE_BOUNDS_S[0] for t in tasks)


# One test per task, so that `pytest -n auto` shares them out (together they take minutes).
@pytest.mark.parametrize("seed", DEFAULT_SEEDS)
def test_varied_tasks(seed):
    run_tasks([seed], _miss)


def test_every_kind_of_constraint_binds_in_the_default_tasks():
    """At the SQP's default answers: those the judged tasks above recorded, and the same
    call here for the tasks this process did not judge (``pytest -n auto`` shares them out)."""
    for seed in DEFAULT_SEEDS:
        if seed not in BINDING:
            task = varied_task(seed)
            _record_binding(seed, task, solve(task, "sqp", seed=seed))
    coverage = _coverage(DEFAULT_SEEDS)
    # Velocity binds everywhere; the other kinds each bind somewhere in these tasks.
    assert all(coverage[kind] >= 1 for kind in ("range", "a", "j", "lower", "upper")), coverage


#: First seeds of the slow run's blocks of 1,000 tasks: the seventh pass ran the first,
#: the eighth the second and third, the tenth and eleventh passes the fourth, the
#: twelfth the fifth, the thirteenth the sixth, the fourteenth the seventh, the
#: seventeenth the eighth, the eighteenth the ninth, the nineteenth the tenth, the
#: twenty-first the eleventh, the twenty-second the twelfth, the twenty-third the
#: thirteenth, the twenty-fourth the fourteenth, the twenty-sixth the fifteenth
#: (``-k "varied_tasks_1000 and 31000"`` runs one block alone).
SLOW_BLOCKS = tuple(range(30_000, 45_000, 1_000))


@pytest.mark.slow
@pytest.mark.parametrize("first_seed", SLOW_BLOCKS)
def test_varied_tasks_1000(first_seed):
    """Each solver misses only its known misses among the 1,000 tasks (and all of them:
    a fixed one must leave the table)."""
    seeds = range(first_seed, first_seed + 1_000)
    try:
        run_tasks(seeds, _miss)
    finally:  # the coverage of the tasks run, misses or not
        coverage = _coverage(seeds)
        log = os.environ.get("DELTA_OCP_TASK_LOG")
        if log:
            with open(log, "a") as stream:
                stream.write(f"binding at the SQP's answer, tasks per kind: {coverage}\n")
                stream.write(f"above the reference by its tolerance only: {TOLERANCE_ONLY}\n")
                stream.write(f"known misses met: {sorted(KNOWN_SEEN)}\n")
    assert all(coverage[kind] >= 10 for kind in coverage), coverage
    expected = {
        key
        for key in KNOWN_MISSES
        if key[0] in TASKS_RUN and _missed_here(key) and not _built_otherwise_here(key[0])
    }
    assert KNOWN_SEEN == expected, KNOWN_SEEN


def _miss_if_cpu_tied(seed: int):
    """:func:`_miss` for a CPU-tied task (``CPU_TIE``), else ``NOT_JUDGED``."""
    varied_task(seed)
    if TIE_GAPS.get(seed, np.inf) >= CPU_TIE:
        return NOT_JUDGED
    return _miss(seed)


@pytest.mark.slow
@pytest.mark.parametrize("first_seed", SLOW_BLOCKS)
def test_cpu_tied_varied_tasks(first_seed):
    """The block's CPU-tied tasks judged as this CPU builds them (``-k cpu_tied_varied``).

    Each block was judged on one CPU; on another, the tasks whose range pull hung on a
    rounding tie can come out otherwise (``_pull_range``). They are about 11 % of a
    block (442 of tasks 30000-33999), so this judges a block on a new CPU in about a
    quarter of the full run's time (every task is still generated).
    """
    run_tasks(range(first_seed, first_seed + 1_000), _miss_if_cpu_tied)


def test_a_cpu_tied_task_is_told_from_the_others():
    """30092's motion peaks exactly on its outermost key points (a gap of 0 on one CPU,
    of a rounding error on another: tied either way); 30000's range pull is 1.9 % of
    the width from a tie, and 30001's range is not pulled."""
    assert _miss_if_cpu_tied(30_000) is NOT_JUDGED
    assert TIE_GAPS[30_000] > 1e-3
    assert _miss_if_cpu_tied(30_001) is NOT_JUDGED
    assert 30_001 not in TIE_GAPS
    varied_task(30_092)
    assert TIE_GAPS[30_092] < CPU_TIE


#: The misses of the slow run's blocks (seventh to thirteenth passes of issue 12; 37154,
#: 37165 and 37392 from the seventeenth pass's block 37000 and 38427 from the eighteenth's
#: block 38000, on an AMD EPYC of family 25, and the later blocks' on theirs), kept
#: as strict expected failures (a fix turns them into passes, which fails the run until
#: this table is updated). Where another CPU's outcome differs, ``NOT_MISSED_ON`` and
#: ``MISSED_ONLY_ON`` say so (an entry of the latter is a miss there only).
KNOWN_MISSES = {
    (30_065, "sqp"): "a local optimum 17 % above from all 5 starts (8 random starts find it)",
    (31_016, "ipopt"): "a local optimum 5.2 % above from every start (and 12 random ones)",
    (32_392, "sqp"): "a local optimum 17 % above from all 5 starts",
    (33_638, "sqp"): "a local optimum 0.58 % above from all 5 starts (IPOPT: the better one)",
    (33_952, "ipopt"): "a local optimum 31 % above from all 4 starts (and 11 of 12 random ones)",
    (33_996, "sqp"): "a local optimum 3.0 % above from all 5 starts (IPOPT: the better one)",
    (34_010, "sqp"): "a local optimum 5.7 % above from all 5 starts (IPOPT: the better one)",
    (34_629, "ipopt"): "a local optimum 1.39 % above from all 5 starts (the SQP: from 2 of 5)",
    (34_984, "sqp"): "a local optimum 0.051 % above from all 5 starts (IPOPT: from 2 of 5)",
    (37_154, "sqp"): "1.9e-7 above, its answer 1.1e-9 inside every limit (IPOPT: 1.7e-13)",
    (37_165, "sqp"): "a local optimum 7.3 % above from all 5 starts (IPOPT: from 4 of 5)",
    (37_392, "sqp"): "a local optimum 0.39 % above from all 5 starts (1 of 8 random finds it)",
    (37_392, "ipopt"): "a local optimum 0.39 % above from all 5 starts (and 8 random ones)",
    (38_427, "sqp"): "a local optimum 1.8 % above from all 5 starts (IPOPT: from 2 of 5)",
    (39_127, "sqp"): "a local optimum 0.066 % above from all 4 starts (IPOPT: from 2)",
    (39_303, "sqp"): "a local optimum 0.75 % above from all 5 starts (IPOPT: from 1 of 5)",
    (39_373, "sqp"): "a local optimum 1.1 % above from all 5 starts (IPOPT: from 2 of 5)",
    (40_070, "sqp"): "local optima 1.7-9.1 % above from all 4 starts (IPOPT: from all 4)",
    (42_196, "ipopt"): "7.9 % above from all 5 starts; the optimum has t2 on its raised bound",
    (42_318, "sqp"): "local optima 6.7-11 % above from all 4 starts (IPOPT: from 2 of 4)",
    (42_402, "sqp"): "0.54 % above its matched search from all 5 starts (IPOPT: from 1)",
    (42_773, "sqp"): "local optima 0.56-8.3 % above from all 4 starts (IPOPT: from all 4)",
    (42_910, "sqp"): "a local optimum 1.1 % above from all 5 starts (IPOPT: from 3 of 5)",
    (43_031, "sqp"): "a local optimum 1.7 % above from all 5 starts (IPOPT: from 2 of 5)",
    (43_042, "ipopt"): "a local optimum 0.48 % above from all 5 starts (the SQP: from 1)",
    (43_089, "sqp"): "a local optimum 0.039 % above from all 5 starts (IPOPT's too)",
    (43_089, "ipopt"): "a local optimum 0.039 % above from every start (the SQP's too)",
    (43_226, "sqp"): "a local optimum 3.8 % above from all 5 starts (IPOPT: from 2 of 5)",
    (43_236, "sqp"): "local optima 2.2-7.9 % above from all 5 starts (IPOPT: from all 5)",
    (43_682, "sqp"): "a local optimum 2.9 % above from all 5 starts (IPOPT: from 3 of 5)",
    (43_937, "sqp"): "a local optimum 2.3 % above from all 5 starts (IPOPT: from 1 of 5)",
    (43_937, "ipopt"): "on ZEN5 only (MISSED_ONLY_ON): 2.35 % above, none of 5 starts lower",
}


def _cpu_name() -> str:
    """This CPU as ``/proc/cpuinfo`` names it, "vendor family model" ("" where unknown)."""
    fields = {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as stream:
            for line in stream:
                key, _, value = line.partition(":")
                if not line.strip():
                    break  # the first processor's block is enough
                fields[key.strip()] = value.strip()
    except OSError:
        return ""
    return " ".join(fields.get(key, "?") for key in ("vendor_id", "cpu family", "model"))


#: Outcomes on the edge of a rounding error differ between CPUs (OpenBLAS and MUMPS pick
#: their kernels, and with them where multiply and add are fused, by CPU). The tables
#: below hold the outcomes judged on one CPU only; elsewhere the blocks' own hold.
CPU = _cpu_name()
#: The fifteenth pass's CPU: an AMD EPYC of family 26 (Zen 5, AVX-512), on which the
#: known misses and the restored tasks were judged again (``-k "known_misses or
#: restored"``) and block 36000 from task 36497 on; the twenty-sixth judged block 44000
#: on one again.
ZEN5 = "AuthenticAMD 26 2"
#: The seventeenth to twenty-fifth passes' CPU, an AMD EPYC of family 25, model 1 (Zen 3),
#: on which blocks 37000 to 43000 were judged; their known misses hold its outcomes, and
#: the tables below where ZEN5's differ (``pytest -m slow -k known_misses`` there,
#: twenty-sixth and twenty-seventh passes).
ZEN3 = "AuthenticAMD 25 1"
#: Known misses that are not misses on some CPUs. On ZEN5 (twenty-seventh pass) IPOPT
#: reaches 34629's better optimum (4.3e-11 above); the SQP reaches the reference on
#: 37154 (2.4e-10), 42773 (0) and 43236 (6.3e-9), and both solvers on 43089 (3.2e-11,
#: 4.1e-11), the same tasks solved on other kernels (their range pulls far from a tie,
#: or none). 42402's pull is within 2.2e-16 of one, but both CPUs build the same task:
#: IPOPT's answer there, 0.405355 s at a violation of 1.9e-10, is the one recorded on
#: ZEN3 (``MORE_STARTS_LEAVE``). The SQP's answer there, 0.406924 s,
#: is 0.62 % above the reference by raw totals, but it lies 2.2e-13 from the limits and
#: the reference 9.7e-10 (a cusp, where the total falls as the tolerance is used):
#: held to the answer's violation, or brought within 1e-12 of the limits, no reference
#: point is lower (``Judged.matched``, ``Judged.at_floor``), so it is a hit by the rule
#: that judges every task; on ZEN3, where the block was judged, the search held to
#: the SQP's answer's violation was 0.54 % lower (``KNOWN_MISSES``).
NOT_MISSED_ON = {
    (34_629, "ipopt"): {ZEN5},
    (37_154, "sqp"): {ZEN5},
    (42_402, "sqp"): {ZEN5},
    (42_773, "sqp"): {ZEN5},
    (43_089, "sqp"): {ZEN5},
    (43_089, "ipopt"): {ZEN5},
    (43_236, "sqp"): {ZEN5},
}
#: Known misses on some CPUs only, not on the CPU that judged their block: IPOPT's
#: 43937 on ZEN5 (twenty-sixth pass; on ZEN3 it reached it from 1 of 5 starts), so
#: there both solvers miss it and ``sqp_ipopt`` reaches it by the SQP's probes alone.
#: (IPOPT's 33580 on ZEN5, the one there was, is solved from the fallback starts,
#: ``IPOPT_FALLBACK_RUNS``.)
MISSED_ONLY_ON = {(43_937, "ipopt"): {ZEN5}}
#: Known-miss seeds that some CPUs build into another task (CPU-tied: the range pull
#: met a peak within a rounding error of the outermost key point, ``_pull_range``, and
#: it rounds the other way there). There the tests build the judged task with the tie
#: rule (``TIE_OF_RANGE``), which reproduces it: 39127 on ZEN5, whose own task from
#: that seed is another (reference 0.578 s, not 0.934861 s; hit by both solvers), and
#: as the tie rule builds it the same reference, 0.934861 s, and the SQP's miss, 0.066 %
#: above. The block runs build the seed as their CPU does, so they expect no miss there.
BUILT_OTHERWISE_ON = {39_127: {ZEN5}}


def _missed_here(key: tuple[int, str]) -> bool:
    """Whether known miss ``key`` is expected on this CPU (the task as
    :func:`_judged_tie` builds it)."""
    if key in MISSED_ONLY_ON:
        return CPU in MISSED_ONLY_ON[key]
    return CPU not in NOT_MISSED_ON.get(key, ())


def _built_otherwise_here(seed: int) -> bool:
    """Whether this CPU builds seed ``seed`` into another task than its block's CPU."""
    return CPU in BUILT_OTHERWISE_ON.get(seed, ())


def _judged_tie(seed: int) -> float:
    """The ``tie_of_range`` that builds known-miss task ``seed`` as it was judged."""
    if _built_otherwise_here(seed) or seed in CPU_TIED_SEEDS:
        return TIE_OF_RANGE
    return 0.0


@pytest.mark.parametrize("cpu", [ZEN3, ZEN5, "GenuineIntel 6 85"])
def test_each_cpu_expects_its_own_outcomes(monkeypatch, cpu):
    """The per-CPU tables decide what a CPU expects: a miss listed for one CPU only is
    expected there alone, a miss another CPU reaches is expected everywhere else, and a
    seed built otherwise is built with the tie rule there (and the block runs, which
    build it as their CPU does, expect no miss of it there)."""
    monkeypatch.setattr(sys.modules[__name__], "CPU", cpu)
    for key, cpus in MISSED_ONLY_ON.items():
        assert key in KNOWN_MISSES and _missed_here(key) == (cpu in cpus)
    for key, cpus in NOT_MISSED_ON.items():
        assert key in KNOWN_MISSES and _missed_here(key) == (cpu not in cpus)
    for seed, cpus in BUILT_OTHERWISE_ON.items():
        assert _judged_tie(seed) == (TIE_OF_RANGE if cpu in cpus else 0.0)
    unlisted = set(KNOWN_MISSES) - set(MISSED_ONLY_ON) - set(NOT_MISSED_ON)
    assert all(_missed_here(key) for key in unlisted)
    assert all(_judged_tie(seed) == TIE_OF_RANGE for seed, _ in CPU_TIED_MISSES)


#: Misses on CPU-tied tasks found by ``test_cpu_tied_varied_tasks`` on another CPU than
#: the block's own (thirteenth pass, an AMD EPYC). The task is built with the tie rule
#: (``TIE_OF_RANGE``), which builds that CPU's task on every CPU, and kept as a strict
#: expected failure; the block runs leave it to that test, since on the block's own CPU
#: the seed builds another task. 33580 (9 segments, velocity and acceleration): its
#: range pull met a peak 1.1e-16 beyond the outermost key point, so the range's upper
#: end sits on that key point; the SQP's answer is 5.4e-4 above the reference and,
#: with both brought within 1e-12 of the limits, 8.1e-7 above it there (IPOPT passes).
#: 37984 (block 37000, judged on ZEN3; found on ZEN5 by ``-k "cpu_tied_varied and
#: 37000"``, twenty-seventh pass; 9 segments, all three rates, the joint range
#: binding): its range pull met a peak 9.8e-17 beyond the lowest key point, and on ZEN5
#: the seed and the tie rule build the same task; the SQP's answer, 0.614544 s, is
#: 1.1e-5 above the search held to its violation (5.4e-10) and 3.8e-4 above the
#: reference by raw totals, its segment probes keep its first answer, and IPOPT passes
#: (0.614413 s), so ``sqp_ipopt`` does. Not yet judged on another CPU.
CPU_TIED_MISSES = {
    (33_580, "sqp"): "5.4e-4 above, 8.1e-7 at the floor (a key point on the range's end)",
    (37_984, "sqp"): "1.1e-5 above the matched search (3.8e-4 raw; the range binds)",
}
CPU_TIED_SEEDS = frozenset(seed for seed, _ in CPU_TIED_MISSES)


#: Tasks of known misses judged in the slow run only (``pytest -m slow -k known_misses``
#: runs them all): each judgement costs 5 to 40 s, and with the nine of the first five
#: blocks in it the default run took 14:26 min (fourteenth pass, ``--durations``), 2:07
#: of it these six from block 33000 on. The default run keeps the three cheapest, one
#: from each of the first three blocks (30065, 31016 and 32392: 23 s with their
#: ``sqp_ipopt`` checks). The thirteenth pass's 35641 and 35878 are fixed
#: (``RESTORED_RUNS``), and so is the fifteenth pass's 36622 (``FALLBACK_RUNS``).
SLOW_KNOWN_MISS_TASKS = frozenset(
    {33_580, 33_638, 33_952, 33_996, 34_010, 34_629, 34_984, 37_154, 37_165, 37_392, 37_984}
    | {38_427}
    | {39_127, 39_303, 39_373, 40_070, 42_196, 42_318, 42_402, 42_773, 42_910}
    | {43_031, 43_042, 43_089, 43_226, 43_236, 43_682, 43_937}
)


def _slow_if_listed(seed: int) -> list:
    return [pytest.mark.slow] if seed in SLOW_KNOWN_MISS_TASKS else []


def _expected_miss(reason: str):
    """A strict expected failure: the miss must happen, so a fix fails the run until the
    table that lists it is updated."""
    return pytest.mark.xfail(strict=True, raises=AssertionError, reason=reason)


def _solver_task(seed: int, solver: str, expected_miss: str | None):
    """One known-miss task and solver as a test case, slow if listed, and a strict
    expected failure when ``expected_miss`` gives the reason."""
    marks = _slow_if_listed(seed)
    if expected_miss is not None:
        marks.append(_expected_miss(expected_miss))
    return pytest.param(seed, solver, marks=marks, id=f"{seed}-{solver}")


def _known_miss(seed: int, solver: str, why: str):
    """A strict expected failure where the miss is expected on this CPU, else a test that
    the solver reaches the reference."""
    return _solver_task(seed, solver, why if _missed_here((seed, solver)) else None)


@pytest.mark.parametrize(
    ("seed", "solver"), [_known_miss(*key, why) for key, why in KNOWN_MISSES.items()]
)
def test_known_misses(seed, solver):
    miss = _solver_miss(seed, solver, _judged_tie(seed))
    assert miss is None, miss


@pytest.mark.parametrize(
    ("seed", "solver"), [_known_miss(*key, why) for key, why in CPU_TIED_MISSES.items()]
)
def test_cpu_tied_known_misses(seed, solver):
    miss = _solver_miss(seed, solver, TIE_OF_RANGE)
    assert miss is None, miss


#: The tasks of the known misses and how each is built (the tie rule for a CPU-tied one
#: and for one this CPU builds otherwise, ``_judged_tie``).
KNOWN_MISS_TASKS = sorted(
    {(seed, _judged_tie(seed)) for seed, _ in [*KNOWN_MISSES, *CPU_TIED_MISSES]}
)


def _both_known(seed: int, tie_of_range: float, probes: bool):
    """A task of the known misses; without the SQP's probes a strict expected failure
    where both solvers miss it on this CPU (37392 of block 37000 and 43089 of block
    43000; 33580 as its tie rule builds it was one on ZEN5 until IPOPT's fallback
    starts)."""
    table = CPU_TIED_MISSES if seed in CPU_TIED_SEEDS else KNOWN_MISSES
    both = all(
        (seed, solver) in table and _missed_here((seed, solver)) for solver in ("sqp", "ipopt")
    )
    why = "both solvers miss it on this CPU"
    marks = [_expected_miss(why)] if both and not probes else []
    return pytest.param(
        seed,
        tie_of_range,
        probes,
        marks=[*marks, *_slow_if_listed(seed)],
        id=f"{seed}-{tie_of_range}-{'sqp_probes' if probes else 'no_probes'}",
    )


@pytest.mark.parametrize(
    ("seed", "tie_of_range", "probes"),
    [_both_known(*task, probes) for task in KNOWN_MISS_TASKS for probes in (True, False)],
)
def test_sqp_then_ipopt_misses_none_of_the_known_misses(seed, tie_of_range, probes):
    """``sqp_ipopt`` (both solvers, the lower answer kept) reaches the reference on
    every task where one of them misses (just judged, so cached); with the SQP's
    segment probes (its default) on the tasks both miss as well."""
    problem = _judged(seed, tie_of_range).problem
    result = solve(problem, "sqp_ipopt", seed=seed, options={"sqp_probes": probes})
    miss = _answer_miss(seed, "sqp_ipopt", result, tie_of_range)
    assert miss is None, miss


#: A start policy with more starts than the default's (the cheapest of 64 rate shapes
#: and eight random starts instead of three; ``benchmarks/bench_known_miss_starts.py``,
#: issue 12's eighteenth pass): on the known-miss tasks it fixes seven of the SQP's
#: eleven misses and two of IPOPT's four, 37392 among them, and never the same task's two;
#: of block 39000's four (nineteenth pass) IPOPT's 39543, none of the SQP's.
MORE_STARTS = {"n_rate_shapes": 64, "n_random_starts": 8}
#: Known-miss tasks that ``sqp_ipopt`` with ``MORE_STARTS`` still misses: on 42402 (block
#: 42000; 3 segments, velocity only, t2 on its raised lower bound) the SQP's answer from
#: the added starts, 0.404842 s, is kept below IPOPT's 0.405355 s; judged against the
#: search held to its own violation (6.9e-10) it is 1.9e-4 above (0.404767 s), where
#: IPOPT's answer (violation 1.9e-10) passes at the floor.
MORE_STARTS_LEAVE = {42_402: "1.9e-4 above the matched search (the SQP's answer kept)"}


def _more_starts_task(seed: int, tie_of_range: float):
    # left where the SQP misses it (its answer is the one kept); where the SQP's default
    # reaches the reference (``NOT_MISSED_ON``), nothing is left
    left = seed in MORE_STARTS_LEAVE and _missed_here((seed, "sqp"))
    marks = [_expected_miss(MORE_STARTS_LEAVE[seed])] if left else []
    return pytest.param(seed, tie_of_range, marks=marks)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("seed", "tie_of_range"), [_more_starts_task(*task) for task in KNOWN_MISS_TASKS]
)
def test_sqp_then_ipopt_with_more_starts_misses_none_of_the_known_misses(seed, tie_of_range):
    """With ``MORE_STARTS``, ``sqp_ipopt`` reaches the reference on every known-miss task
    but ``MORE_STARTS_LEAVE``, 37392 and 43089 included."""
    problem = _judged(seed, tie_of_range).problem
    # more starts alone, the other remedy: without the SQP's probes (the default since
    # the twenty-fourth pass), as this test ran before them
    options = {**MORE_STARTS, "sqp_probes": False}
    result = solve(problem, "sqp_ipopt", seed=seed, options=options)
    miss = _answer_miss(seed, "sqp_ipopt", result, tie_of_range)
    assert miss is None, miss


#: Task 39127 (block 39000, nineteenth pass; 9 segments, velocity and jerk): the
#: reference itself is beaten. IPOPT's first-order exchange (``slot_correction=False``)
#: certifies 0.934506 s from every default start, 3.8e-4 below the reference, which the
#: default IPOPT (corrected slots: two starts end at 0.934865 s, two report the
#: relaxation infeasible), the SQP (from all four starts above) and the reference's
#: searches (the same exchange) all miss: two local optima 3.6e-4 s apart, a thin
#: infeasible ridge between them (up to 5.9e-6 of the limits on the straight line).
#: So the judgement is only as good as the reference's search, which shares the
#: default's exchange; the block counts 39127 as the SQP's miss alone.
REFERENCE_BEATEN = 39_127


def _first_order(seed: int):
    """IPOPT with the first-order exchange (``slot_correction=False``) on task ``seed``
    (as its block's CPU built it, ``_judged_tie``)."""
    problem = _judged(seed, _judged_tie(seed)).problem
    return solve(problem, "ipopt", seed=seed, options={"slot_correction": False})


@pytest.mark.slow
def test_the_first_order_exchange_beats_the_reference_on_39127():
    judged = _judged(REFERENCE_BEATEN, _judged_tie(REFERENCE_BEATEN))
    problem = judged.problem
    first_order = _first_order(REFERENCE_BEATEN)
    assert first_order.success and _certified_independently(problem, first_order.x)
    assert first_order.fun < judged.reference * (1.0 - 1e-4)


@pytest.mark.slow
@_expected_miss("a basin 3.8e-4 above")
def test_the_default_ipopt_reaches_the_first_order_optimum_of_39127():
    best = _first_order(REFERENCE_BEATEN)
    default = _judged(REFERENCE_BEATEN, _judged_tie(REFERENCE_BEATEN)).results["ipopt"]
    assert default.success and default.fun <= best.fun * (1.0 + RELATIVE)


#: Task 31820 (block 31000; 7 segments, velocity and jerk, the joint range binding), the
#: one task of the reference's audit (``benchmarks/bench_exchange_audit.py``) where
#: IPOPT's first-order exchange certified more than ``RELATIVE`` below both defaults:
#: 1.9e-7 below ``sqp_ipopt``'s answer. It buys that with the certificate's tolerance:
#: it lies 5.6e-10 outside the joint range, the defaults' answer 2.5e-10 (and on the
#: straight line between the two the total falls in proportion to the range's
#: violation). Judged as the test judges a miss, with that point among the
#: reference's, the answer is a hit (issue 12, twenty-fifth pass: 4.1e-8 above the
#: search held to its own violation, 1.8e-10 at the floor).
TOLERANCE_BEATEN = 31_820


@pytest.mark.slow
def test_the_first_order_point_of_31820_is_lower_by_the_tolerance_only():
    judged = _judged(TOLERANCE_BEATEN)
    problem = judged.problem
    first_order = _first_order(TOLERANCE_BEATEN)
    answer = solve(problem, "sqp_ipopt", seed=TOLERANCE_BEATEN)
    assert first_order.success and _certified_independently(problem, first_order.x)
    assert first_order.fun < answer.fun * (1.0 - RELATIVE)  # below by raw totals
    assert independent_violation(problem, first_order.x) > independent_violation(problem, answer.x)
    assert all(r.success for r in judged.results.values())  # so both are in the reference
    assert answer.fun <= judged.matched(answer.x, extra=[first_order.x]) * (1.0 + RELATIVE)
    floor = judged.at_floor(answer.x, extra=[first_order.x])
    assert floor is not None and floor[0] <= floor[1] * (1.0 + RELATIVE)


#: Tasks IPOPT missed with a key point on the joint range's end, whose generation the
#: fixes did not move. 30425 and 30560 (0.99 % and 4.8e-7 above): their angle slots
#: next to that key point are now neutral (``knots_at_range_end`` in
#: ``segment_nlp/build.py``); with the old slots both miss again. 31122 (0.33 % above,
#: every start stalled; joint 3 on the range's end at the last two key points, so its
#: last segment is held on the bound) and 31750 (7.4e-4 above; joint 2 on the range's
#: end at the last three key points): their bounds are now relaxed by 1e-10
#: (``RANGE_END_OPTIONS``); with exact bounds both miss again. Their motions stop on
#: the outermost key point, which they overshot by a rounding error on the CPU that
#: found them; on an AMD EPYC three did not, and their ranges stayed loose. So they are
#: built with the tie rule (``TIE_OF_RANGE``), which pulls the range onto that key point
#: on every CPU.
KEY_POINT_ON_RANGE_END = (30_425, 30_560, 31_122, 31_750)


@pytest.mark.parametrize("seed", KEY_POINT_ON_RANGE_END)
def test_key_point_on_the_range_end(seed):
    problem, results, reference = _judged(seed, TIE_OF_RANGE)[:3]
    lower, upper = problem.geometry.joint_limits_rad
    gap = np.minimum(problem.knots_rad - lower, upper - problem.knots_rad).min()
    assert gap <= 1e-9 * (upper - lower)  # the kind of task this is about
    for name, result in results.items():
        assert result.success and _certified_independently(problem, result.x), name
        assert result.fun <= reference * (1.0 + RELATIVE), (name, result.fun, reference)


def test_a_reference_on_the_tolerance_is_judged_at_equal_violation():
    """Task 30656: the reference's point lies 6.4e-10 outside the range, within the
    certificate's 1e-9, and 3.8e-7 below IPOPT's (1.7e-16 outside): the range's large
    multiplier there turns the tolerance into time. Held to each answer's own violation
    the same search finds nothing more than 1e-7 below either solver."""
    judged = _judged(30_656)
    problem, results = judged.problem, judged.results
    matched = {}
    for name, result in results.items():
        assert result.success and _certified_independently(problem, result.x), name
        matched[name] = judged.matched(result.x)
        assert result.fun <= matched[name] * (1.0 + RELATIVE), (name, result.fun, matched)
    assert independent_violation(problem, results["ipopt"].x) <= MATCHED_FLOOR
    # The tolerance bought that much time:
    assert judged.reference < matched["ipopt"] * (1.0 - RELATIVE)


#: Answers judged at the floor (``floor_judgement``), by task and solver: both were
#: known misses under the matched judgement alone (32793: IPOPT 1.0e-6 above the search
#: held to its 6.2e-10 of violation; 31087: the SQP 2.8e-7 above it at 3.7e-10).
JUDGED_AT_THE_FLOOR = ((32_793, "ipopt"), (31_087, "sqp"))


@pytest.mark.parametrize(("seed", "solver"), JUDGED_AT_THE_FLOOR)
def test_an_answer_outside_on_a_few_rows_is_judged_at_the_floor(seed, solver):
    """The search held to the answer's largest violation spreads it over every binding
    row, which the answer does not: on these ill-conditioned tasks that alone is worth
    more than 1e-7 of time. Brought onto the floor, the answer is as good as the search."""
    judged = _judged(seed)
    answer = judged.results[solver]
    assert answer.success and _certified_independently(judged.problem, answer.x)
    assert answer.fun > judged.matched(answer.x) * (1.0 + RELATIVE)  # the matched judgement
    at_floor, reference = judged.at_floor(answer.x)
    assert at_floor <= reference * (1.0 + RELATIVE), (at_floor, reference)
    assert _solver_miss(seed, solver) is None


def test_the_floor_judgement_keeps_a_polish_that_moves_or_improves_off_the_table():
    """An answer the SQP's polish moves by more than FLOOR_STEP, or improves by more than
    RELATIVE, is not judged at the floor (the polish would hide a miss). IPOPT's answer
    on task 32793 lies outside the joint range (5e-11), which no scaling removes; every
    time stretched by 1e-3 (far from the optimum) or by 2e-5 (near it, but 2e-5 worse)."""
    judged = _judged(32_793)
    answer = np.asarray(judged.results["ipopt"].x)
    for stretch in (1e-3, 2e-5):
        assert judged.at_floor(answer * (1.0 + stretch)) is None, stretch


#: Tasks the SQP missed until a run stopped outside on its line search ran again.
#: 31036: every run stopped so (the least violating point 1.4e-6 outside), and the SQP
#: certified nothing. 30456: three runs ended on a local optimum 0.47 % above, and the
#: fourth stopped so; run again it reaches the better one.
STALLED_RUNS = (30_456, 31_036)


@pytest.mark.parametrize("seed", STALLED_RUNS)
def test_stalled_sqp_runs_restart(seed):
    """A run the line search stops outside runs again from its least violating point
    with a fresh model (``peak_sqp/solve.py``, ``_restarts``)."""
    judged = _judged(seed)
    assert judged.results["sqp"].info["restarts"], "no run was restarted"
    assert _solver_miss(seed, "sqp") is None


#: Tasks the SQP did not certify until a start whose restart stopped outside too ran
#: again at a higher slack price (``peak_sqp/solve.py``, ``_repriced``): 15 and 16
#: segments, every run and restart 2.2e-3 to 1e-2 outside at totals far below the
#: optimum, where the exact penalty was worth less than the time feasibility costs.
REPRICED_RUNS = (32_586, 32_808)


@pytest.mark.parametrize("seed", REPRICED_RUNS)
def test_starts_stopped_outside_twice_run_again_at_a_higher_price(seed):
    judged = _judged(seed)
    assert judged.results["sqp"].info["repriced"], "no start was run again"
    assert _solver_miss(seed, "sqp") is None


#: Tasks where no point of any SQP start passed the checker (block 35000, thirteenth
#: pass): every run, restart and repriced run stopped outside on its line search, the
#: closest 4.2e-6 (35641, 11 segments) and 4.1e-8 (35878, 12 segments, all three rates)
#: outside, with a time on its upper bound, so no scaling certified them. Each start's
#: least violating end is now brought inside by least-norm steps and run again
#: (``peak_sqp/solve.py``, ``_restored``): both reach the reference. Judged in the slow
#: run (up to a minute each); ``test_a_start_restored_reaches_ipopts_optimum`` checks
#: 35641 against IPOPT in the default run.
RESTORED_RUNS = (35_641, 35_878)


@pytest.mark.slow
@pytest.mark.parametrize("seed", RESTORED_RUNS)
def test_starts_that_end_outside_everywhere_are_restored(seed):
    judged = _judged(seed)
    restored = bool(judged.results["sqp"].info["restored"])
    assert restored == (CPU not in CERTIFIED_UNRESTORED_ON.get(seed, ())), restored
    assert _solver_miss(seed, "sqp") is None


#: Restored tasks on which a start certifies without the restoration on some CPUs.
CERTIFIED_UNRESTORED_ON = {35_878: {ZEN5}}


#: Block 36000's SQP miss, found on ZEN5 (fifteenth pass): every run of its four starts,
#: their restarts, repriced and restored runs stopped 3e-3 to 1.5e-2 outside the pulled
#: joint range, where no restoration step is consistent. The fallback's eight random
#: starts (``peak_sqp/solve.py``, ``FALLBACK_RANDOM_STARTS``) reach the reference from
#: three of them.
FALLBACK_RUNS = (36_622,)


@pytest.mark.slow
@pytest.mark.parametrize("seed", FALLBACK_RUNS)
def test_a_task_that_no_default_start_certifies_is_solved_from_the_fallback(seed):
    judged = _judged(seed)
    if CPU == ZEN5:  # where it was found (see test_the_fallback_starts_reach_ipopts_optimum)
        assert judged.results["sqp"].info["fallback_starts"] > 0
    assert _solver_miss(seed, "sqp") is None


#: 33580 as its tie rule builds it, on ZEN5 (fifteenth pass): every default IPOPT start
#: failed (restoration failed, a locally infeasible relaxation, the iteration cap on a
#: point 5.6 times the optimum), so IPOPT answered its certified scaled start, 171 %
#: above the reference, and both solvers missed. Since the sixteenth pass IPOPT adds
#: the fallback starts when a point is certified but none by a run it solved
#: (``segment_nlp/solve.py``); 2 of the 8 reach the reference. On the block's CPU a
#: default start solves, so they do not run there. 39543 (block 39000, ZEN3, nineteenth
#: pass): every start of both paths stopped at the iteration cap or reported its
#: relaxation infeasible, nothing was certified, and IPOPT answered NOT_CERTIFIED on a
#: feasible task; since the twentieth pass the fallback starts run there too (the
#: verdict was not INFEASIBLE), and 2 of the 8 certify the reference's optimum.
#: Each entry: seed, tie rule, the CPU on which the default starts fail.
IPOPT_FALLBACK_RUNS = ((33_580, TIE_OF_RANGE, ZEN5), (39_543, 0.0, ZEN3))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("seed", "tie_of_range", "found_on"),
    IPOPT_FALLBACK_RUNS,
    ids=[str(r[0]) for r in IPOPT_FALLBACK_RUNS],
)
def test_a_task_where_no_ipopt_run_solves_is_solved_from_the_fallback(seed, tie_of_range, found_on):
    judged = _judged(seed, tie_of_range)
    if CPU == found_on:  # where the default starts fail
        assert judged.results["ipopt"].info["fallback_starts"] > 0
    assert _solver_miss(seed, "ipopt", tie_of_range) is None


def test_the_fallback_starts_reach_ipopts_optimum():
    """36622 without the expensive reference: the SQP's total is within RELATIVE of
    IPOPT's certified one; on ZEN5, where it was found, only the fallback's starts
    certify (another CPU's rounding may let a default start certify, as on 35878)."""
    seed = FALLBACK_RUNS[0]
    problem = varied_task(seed)
    sqp = solve(problem, "sqp", seed=seed)
    if CPU == ZEN5:
        assert sqp.info["fallback_starts"] > 0, sqp.message
        n_default = sqp.info["n_starts"] - sqp.info["fallback_starts"]
        certified = np.isfinite(sqp.history["outcome_total_s"])
        assert not certified[:n_default].any() and certified[n_default:].any()
    assert sqp.success and _certified_independently(problem, sqp.x)
    ipopt = solve(problem, "ipopt", seed=seed)
    assert ipopt.success and _certified_independently(problem, ipopt.x)
    assert sqp.fun <= ipopt.fun * (1.0 + RELATIVE), (sqp.fun, ipopt.fun)


def test_a_start_restored_reaches_ipopts_optimum():
    """35641 without the expensive reference: the SQP certifies only through the
    restoration, and its total is within RELATIVE of IPOPT's certified one (IPOPT
    certifies from 1 of its 4 starts there)."""
    seed = RESTORED_RUNS[0]
    problem = varied_task(seed)
    sqp = solve(problem, "sqp", seed=seed)
    assert sqp.info["restored"], "no start was restored"
    assert sqp.success and _certified_independently(problem, sqp.x)
    ipopt = solve(problem, "ipopt", seed=seed)
    assert ipopt.success and _certified_independently(problem, ipopt.x)
    assert sqp.fun <= ipopt.fun * (1.0 + RELATIVE), (sqp.fun, ipopt.fun)


#: Known misses that the segment probes (``segment_probes = true``) leave: 39127's better
#: basin lies behind a thin infeasible ridge (``REFERENCE_BEATEN``), and the SQP's probes
#: stop 0.055 % above the reference there; on 42402 (3 segments, t2 on its raised lower
#: bound) the SQP's two probes end 0.54 % above the matched search.
PROBES_LEAVE = {
    (39_127, "sqp"): "0.055 % above: the better basin behind a thin ridge",
    (42_402, "sqp"): "0.54 % above: its two probes end where it did",
}


def _probed_task(seed: int, solver: str):
    """A known miss under the segment probes: a strict expected failure where the probes
    leave it on this CPU."""
    left = (seed, solver) in PROBES_LEAVE and _missed_here((seed, solver))
    return _solver_task(seed, solver, PROBES_LEAVE[seed, solver] if left else None)


@pytest.mark.parametrize(
    ("seed", "solver"), [_probed_task(seed, solver) for seed, solver in KNOWN_MISSES]
)
def test_segment_probes_fix_the_known_misses(seed, solver):
    """With ``segment_probes``, each solver reaches the reference on its known misses (but
    ``PROBES_LEAVE``): the better optimum makes a segment short, and the probe that puts
    that segment on its lower bound starts in its basin (issue 12, twenty-third pass).
    Where the default reaches it on this CPU (``NOT_MISSED_ON``), the probes need not
    be the ones kept; where it misses, a probe must be."""
    tie_of_range = _judged_tie(seed)
    problem = _judged(seed, tie_of_range).problem
    result = solve(problem, solver, seed=seed, options={"segment_probes": True})
    if _missed_here((seed, solver)) and (seed, solver) not in PROBES_LEAVE:
        assert result.info["segment_probes"]["kept"] == "probe"
    miss = _answer_miss(seed, solver, result, tie_of_range)
    assert miss is None, miss
