#!/usr/bin/python3
"""What the Python package adds to a fit's wall time (a benchmark, not a test).

    PYTHONPATH=build/python /usr/bin/python3 examples/bench/python_overhead.py \
        [--data ../shared/data] [--repeats 7] [--program build/bin/egk_python_overhead] [--markdown]

Fits the Blunt Fin with the default options through the C API (egk_python_overhead: egk_read_file, then
egk_fit timed) and through Python (egk.read, then egk.fit timed; and egk.fit plus reading every kernel
into numpy arrays, Ensemble.kernels), in rounds that alternate the two so that the machine's load drifts
over both alike. Prints each median and the ratios Python / C (reading the files is excluded on both
sides). --markdown prints the docs/benchmarks.md row.
"""

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time

import egk


def c_fit_seconds(program, xyz, q):
    out = subprocess.run([program, xyz, q, "1"], check=True, capture_output=True, text=True).stdout.split()
    return float(out[0]), int(out[1])


def main():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default=os.path.join(root, "..", "shared", "data"))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--program", default=os.path.join(root, "build", "bin", "egk_python_overhead"))
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    xyz, q = os.path.join(args.data, "bluntfinxyz.bin"), os.path.join(args.data, "bluntfinq.bin")

    dataset = egk.read(xyz, q=q)
    egk.fit(dataset)  # warm-up: the library's pages, the allocator's arenas
    c_times, py_times, py_array_times = [], [], []
    for _ in range(args.repeats):
        seconds, count = c_fit_seconds(args.program, xyz, q)
        c_times.append(seconds)
        start = time.perf_counter()
        ensemble = egk.fit(dataset)
        py_times.append(time.perf_counter() - start)
        assert len(ensemble) == count
        del ensemble
        start = time.perf_counter()
        ensemble = egk.fit(dataset)
        kernels = ensemble.kernels
        py_array_times.append(time.perf_counter() - start)
        assert len(kernels) == count
        del ensemble, kernels

    c, py, arrays = (statistics.median(t) for t in (c_times, py_times, py_array_times))
    load = os.getloadavg()
    if args.markdown:
        print("| Blunt Fin, default fit, %d rounds | %.3f | %.3f (%.3fx) | %.3f (%.3fx) | %.2f %.2f %.2f |" %
              (args.repeats, c, py, py / c, arrays, arrays / c, *load))
        return
    print("egk %s (%s), Python %s, numpy %s, nproc %d, load %.2f %.2f %.2f" %
          (egk.version, egk.library_path, platform.python_version(), egk._core.np.__version__, os.cpu_count(),
           *load))
    print("C egk_fit           median %.3f s (min %.3f, max %.3f)" % (c, min(c_times), max(c_times)))
    print("Python egk.fit      median %.3f s (min %.3f, max %.3f)  ratio %.3f" %
          (py, min(py_times), max(py_times), py / c))
    print("  + kernel arrays   median %.3f s (min %.3f, max %.3f)  ratio %.3f" %
          (arrays, min(py_array_times), max(py_array_times), arrays / c))
    return 0


if __name__ == "__main__":
    sys.exit(main())
