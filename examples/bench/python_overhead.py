#!/usr/bin/python3
"""What the Python package adds to a fit's wall time (a benchmark, not a test).

    PYTHONPATH=build/python /usr/bin/python3 examples/bench/python_overhead.py \
        [--data ../shared/data] [--repeats 7] [--program build/bin/egk_python_overhead] [--markdown]

Fits the Blunt Fin with the default options through the C API (egk_python_overhead: egk_read_file once,
then egk_fit timed, in its own long-lived process) and through Python (egk.read once, then egk.fit timed;
and egk.fit plus reading every kernel into numpy arrays, Ensemble.kernels), in rounds that alternate the
sides so that the machine's load drifts over both alike; each side fits once untimed first. Prints each median and the ratios Python / C (reading the files is excluded on both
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


def c_fit_seconds(process):
    """One fit in the C process: a line to its standard input, its time and count back."""
    process.stdin.write("fit\n")
    process.stdin.flush()
    seconds, count = process.stdout.readline().split()
    return float(seconds), int(count)


def main():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default=os.path.join(root, "..", "shared", "data"))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--program", default=os.path.join(root, "build", "bin", "egk_python_overhead"))
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    xyz, q = os.path.join(args.data, "bluntfinxyz.bin"), os.path.join(args.data, "bluntfinq.bin")

    # Both sides read the files once and fit once untimed (the library's pages, the allocator's arenas).
    process = subprocess.Popen([args.program, xyz, q], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    dataset = egk.read(xyz, q=q)
    egk.fit(dataset)
    c_times, py_times, py_array_times = [], [], []
    outside_c, array_seconds = [], []  # what the binding adds around egk_fit's own clock; the arrays

    def python_fit():
        start = time.perf_counter()
        ensemble = egk.fit(dataset)
        py_times.append(time.perf_counter() - start)
        outside_c.append(py_times[-1] - ensemble.stats["seconds_total"])
        return len(ensemble)

    def python_fit_and_arrays():
        start = time.perf_counter()
        ensemble = egk.fit(dataset)
        fitted = time.perf_counter()
        kernels = ensemble.kernels
        py_array_times.append(time.perf_counter() - start)
        array_seconds.append(py_array_times[-1] - (fitted - start))
        return len(kernels)

    def c_fit():
        seconds, count = c_fit_seconds(process)
        c_times.append(seconds)
        return count

    for round_index in range(args.repeats):
        sides = [c_fit, python_fit, python_fit_and_arrays]
        if round_index % 2:  # every other round in the reverse order: no side always runs first
            sides.reverse()
        counts = {side() for side in sides}
        assert len(counts) == 1, counts

    process.stdin.close()
    if process.wait() != 0:
        raise SystemExit("%s failed" % args.program)
    c, py, arrays = (statistics.median(t) for t in (c_times, py_times, py_array_times))
    load = os.getloadavg()
    outside, reading = statistics.median(outside_c), statistics.median(array_seconds)
    if args.markdown:
        print("| Blunt Fin, default fit, %d rounds | %.3f | %.3f (%.3fx) | %.3f (%.3fx) | %.1f ms (%.2f %%) | "
              "%.0f ms | %.2f %.2f %.2f |" % (args.repeats, c, py, py / c, arrays, arrays / c, 1e3 * outside,
                                             100 * outside / c, 1e3 * reading, *load))
        return 0
    print("egk %s (%s), Python %s, numpy %s, nproc %d, load %.2f %.2f %.2f" %
          (egk.version, egk.library_path, platform.python_version(), egk._core.np.__version__, os.cpu_count(),
           *load))
    print("C egk_fit           median %.3f s (min %.3f, max %.3f)" % (c, min(c_times), max(c_times)))
    print("Python egk.fit      median %.3f s (min %.3f, max %.3f)  ratio %.3f" %
          (py, min(py_times), max(py_times), py / c))
    print("  + kernel arrays   median %.3f s (min %.3f, max %.3f)  ratio %.3f" %
          (arrays, min(py_array_times), max(py_array_times), arrays / c))
    print("egk.fit's wall time outside egk_fit's own clock (stats seconds_total): median %.1f ms = %.2f %% "
          "of the C median" % (1e3 * outside, 100 * outside / c))
    print("reading the %d kernels into numpy (Ensemble.kernels): median %.0f ms = %.1f %% of the C median" %
          (len(dataset), 1e3 * reading, 100 * reading / c))
    return 0


if __name__ == "__main__":
    sys.exit(main())
