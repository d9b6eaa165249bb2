"""What the figure scripts of cml share (plot_results.py, plot_study.py, plot_compare.py):
matplotlib on its display-less backend and atomic saves. Their exit codes: 0 done, 2 bad
input, 3 matplotlib (or numpy) missing."""
import os
import sys


def pyplot(script):
    """matplotlib.pyplot on the Agg backend, or None after saying on stderr why not."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:
        print(f"{script}: {error}", file=sys.stderr)
        return None
    return plt


def save(fig, folder, name):
    """Writes the figure atomically (temporary file, then rename)."""
    path = os.path.join(folder, name)
    tmp = os.path.join(folder, "." + name + ".tmp.png")
    fig.savefig(tmp, dpi=90)
    os.replace(tmp, path)
