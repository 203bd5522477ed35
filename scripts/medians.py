"""Medians of the interleaved benchmark runs that scripts/speed-vs-plain.sh and scripts/update-vs-pytorch.sh
record: one `KEY VALUE` line per measurement (`load` lines carry the load average at the start of a round)."""
import statistics


def read_runs(path):
    """Every value per key, in the order recorded, and the median per key."""
    runs = {}
    with open(path) as f:
        for line in f:
            key, value = line.split()
            runs.setdefault(key, []).append(float(value))
    return runs, {k: statistics.median(v) for k, v in runs.items()}
