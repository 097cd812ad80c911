#!/usr/bin/python3
"""PyTorch CPU peer of bench_nn's BM_GruStep and BM_GruSequenceTrain (bench/nn_sequence.cc).

A GRU of input 64 and width 128 (VariBAD's encoder), float32:
  step   nn.GRUCell on (B x 64) and (B x 128), no grad (acting)
  train  nn.GRU over 50 steps of B sequences, forward then backward of sum(c * outputs)
         (input and weight gradients), gradients zeroed each pass
Prints the median microseconds per call over --reps repetitions of --seconds each, and GFLOP/s
by the same GEMM-flop count as bench_nn (2 B 384 (64 + 128) per step, x3 for training).

usage: gru_torch.py [--threads 1 2] [--batch 16 64 400] [--seconds 1] [--reps 3]
"""
import argparse
import statistics
import time

import torch

IN, H, STEPS = 64, 128, 50


def timed(fn, seconds):
    fn()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return (time.perf_counter() - t0) / n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--batch", type=int, nargs="+", default=[16, 64, 400])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    torch.manual_seed(0)
    cell, seq = torch.nn.GRUCell(IN, H), torch.nn.GRU(IN, H)
    for threads in args.threads:
        torch.set_num_threads(threads)
        for b in args.batch:
            x, h = torch.randn(b, IN), torch.randn(b, H)
            xs, h0 = torch.randn(STEPS, b, IN, requires_grad=True), torch.randn(1, b, H)
            c = torch.randn(STEPS, b, H)

            def step():
                with torch.no_grad():
                    cell(x, h)

            def train():
                seq.zero_grad(set_to_none=False)
                xs.grad = None
                out, _ = seq(xs, h0)
                (c * out).sum().backward()

            flops = 2.0 * b * 3 * H * (IN + H)
            for name, fn, f in (("step", step, flops), ("train", train, 3 * STEPS * flops)):
                sec = statistics.median(timed(fn, args.seconds) for _ in range(args.reps))
                print(f"torch_gru_{name} batch={b} threads={threads} us={sec * 1e6:.1f} "
                      f"GFLOP/s={f / sec * 1e-9:.2f}", flush=True)


if __name__ == "__main__":
    main()
