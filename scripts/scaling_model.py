#!/usr/bin/python3
"""The scaling model of docs/distributed.md: projected meta-training lockstep steps per second
for N nodes of C cores, one MPI rank per node (oneTBB threads inside it), every core holding
`tasks_per_core` tasks (weak scaling: T = N * C * tasks_per_core).

  scripts/scaling_model.py --task-ms MS [--part-us US] [--backbone-floats P] [--tasks-per-core K]

MS: one task's compute per lockstep step on one core, measured (scripts/bench_mpi: the
1 rank x 1 thread wall time / (tasks * steps)). Per step each rank computes its tasks; every
second step (TD3's policy delay) the backbone gradient goes up the fixed tree and back down
(2 * ceil(log2 N) messages of P floats on the critical path), after each node has added its own
tasks' partial gradients (US per task's part on 2 threads, measured by bench/dist_tree_sum_bench;
taken to scale with the node's cores). Networks: per-message latency alpha and bandwidth B as
listed; intra-node thread scaling is taken as perfect (an upper bound).
"""
import argparse
import math

NETWORKS = [("10 GbE", 20e-6, 1.25e9), ("100 Gb InfiniBand", 2e-6, 12.5e9)]


def step_seconds(task_s, part_s, tasks_per_core, nodes, cores, alpha, bandwidth, floats):
    compute = task_s * tasks_per_core  # every core runs its tasks in parallel with the others
    rounds = 2 * math.ceil(math.log2(nodes)) if nodes > 1 else 0
    # the node's cores * tasks_per_core parts, measured on 2 threads, spread over its cores
    local_sum = part_s * (cores * tasks_per_core) / (cores / 2.0)
    reduce = local_sum + rounds * (alpha + 4.0 * floats / bandwidth)
    return compute + 0.5 * reduce, compute


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--task-ms", type=float, required=True)
    p.add_argument("--part-us", type=float, default=7.0)
    p.add_argument("--backbone-floats", type=int, default=71942)  # 17 -> 256 -> 256 -> 6
    p.add_argument("--tasks-per-core", type=int, default=1)
    a = p.parse_args()
    task_s = a.task_ms / 1e3
    print(f"one task's step {a.task_ms:.3f} ms on one core, {a.part_us:.1f} us per part of the "
          f"local sum, backbone {a.backbone_floats} floats, {a.tasks_per_core} task(s) per core")
    print("| network | nodes x cores | tasks | steps/s | parallel efficiency |")
    print("|---|---|---|---|---|")
    for name, alpha, bandwidth in NETWORKS:
        for cores in (16, 128):
            for nodes in (2, 8, 64):
                t, compute = step_seconds(task_s, a.part_us / 1e6, a.tasks_per_core, nodes,
                                          cores, alpha, bandwidth, a.backbone_floats)
                tasks = nodes * cores * a.tasks_per_core
                print(f"| {name} | {nodes} x {cores} | {tasks} | {1 / t:.0f} | "
                      f"{compute / t:.2f} |")


if __name__ == "__main__":
    main()
