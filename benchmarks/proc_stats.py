"""What Linux says of a process (``/proc``): its CPU time and its resident memory, for the
benchmarks that watch a node from outside."""
import os


def cpu_seconds(pid):
    """User plus system CPU time of process `pid` so far [s]."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mib(pid):
    """Resident memory of process `pid` [MiB] (nan if /proc does not say)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024.0
    return float("nan")
