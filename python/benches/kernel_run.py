"""Python overhead of the table kernel: Kernel.run and Kernel.step per step on
the paper table (V = 20 m/s, two loads 1.8 m apart, accuracy 1e-2), to set
against the Rust bench `cargo bench -p railgreen-precompute --bench paper_kernel`.

    python python/benches/kernel_run.py [STEPS]
"""

import sys
import time

import numpy as np

import railgreen


def best(f, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 200_000
    track = railgreen.Track.preset("paper")
    table = railgreen.precompute(track, 20.0, [0.0, 1.8], accuracy=1e-2, progress=False)
    print(table)
    rng = np.random.default_rng(1)
    loads = 75e3 + 5e3 * rng.standard_normal((steps, 2))
    kernel = railgreen.Kernel(table)
    run_s = best(lambda: kernel.run(loads))
    few = loads[: steps // 10]
    step_s = best(lambda: [kernel.step(p) for p in few]) / len(few) * steps
    print(f"Kernel.run : {run_s / steps * 1e6:.3f} us/step over {steps} steps (best of 5)")
    print(f"Kernel.step: {step_s / steps * 1e6:.3f} us/step (a Python loop of {len(few)} calls)")


if __name__ == "__main__":
    main()
