"""Files of the UR5 comparison experiment: results.json, results.md, trials.json, plots.

- OUT/results.json : {"controllers": {name: aggregate}, "config": ..., "task": ...,
  "runtime_s": ...} (sim.experiment.run_experiment's summary).
- OUT/trials.json : every trial's figures, per controller.
- OUT/results.md : the summary as a Markdown table.
- OUT/completion_times.png : box plot of completion times (incomplete trials drawn
  at the time limit, counted in the label).
- OUT/paths.png : example tool paths (trial 0 of each controller): top view and
  side view with the obstacles and targets.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from .atomic import write_bytes_atomic, write_json_atomic, write_text_atomic

COLUMNS = (
    ("completed", "done", "{}"),
    ("completion_time_s_median", "t median (s)", "{:.2f}"),
    ("completion_time_s_iqr", "t IQR (s)", "{}"),
    ("collisions", "collisions", "{}"),
    ("min_clearance_m", "min clear (m)", "{:.3f}"),
    ("joint_limit_violations", "joint-limit viol.", "{}"),
    ("singularity_entries", "singular entries", "{}"),
    ("stalls", "stalls", "{}"),
    ("oscillation_per_s_median", "osc/s median", "{:.2f}"),
    ("path_length_m_median", "path (m) median", "{:.2f}"),
)


def _fmt(key: str, fmt: str, value: Any, trials: int) -> str:
    if value is None:
        return "-"
    if key == "completed":
        return f"{value}/{trials}"
    if key == "completion_time_s_iqr":
        return f"{value[0]:.2f}-{value[1]:.2f}"
    return fmt.format(value)


def results_markdown(summary: dict[str, Any]) -> str:
    """The results table (one row per controller) with a short legend."""
    cfg = summary["config"]
    head = "| controller | " + " | ".join(c[1] for c in COLUMNS) + " |"
    sep = "|---" * (len(COLUMNS) + 1) + "|"
    rows = []
    for name, agg in summary["controllers"].items():
        cells = [_fmt(k, f, agg.get(k), agg["trials"]) for k, _, f in COLUMNS]
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    task_names = ", ".join(t["name"] for t in summary["task"]["targets"])
    lines = [
        "# UR5 comparison experiment (simulated operators)",
        "",
        f"{cfg['trials']} seeded trials per controller (root seed {cfg['seed']}, paired "
        f"across controllers), control period {cfg['dt_s']} s, time limit "
        f"{cfg['time_limit_s']} s. Task: {task_names}.",
        "",
        head,
        sep,
        *rows,
        "",
        "t median / IQR over completed trials; collisions = entries into signed "
        "distance < 0 (links vs hulls and table); singular entries = a family's "
        "|measure| below half its d_min; stalls = > 2 s without 1 cm / 0.05 rad of "
        "progress; osc/s = sign changes of the nearest-distance rate near contact.",
    ]
    if "runtime_s" in summary:
        lines.append("")
        lines.append(f"Runtime: {summary['runtime_s']:.1f} s.")
    return "\n".join(lines) + "\n"


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(
        buf, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None}
    )
    return buf.getvalue()


def write_completion_boxplot(path: str | Path, result, time_limit_s: float) -> Path:
    """Box plot of completion times per controller (incomplete at the limit)."""
    plt = _mpl()
    names = list(result.trials)
    data, labels = [], []
    for n in names:
        ts = result.trials[n]
        data.append([t.completion_time_s if t.completed else time_limit_s for t in ts])
        labels.append(f"{n}\n{sum(t.completed for t in ts)}/{len(ts)} done")
    fig, ax = plt.subplots(figsize=(1.9 * len(names) + 1, 4.2))
    ax.boxplot(data)
    ax.set_xticks(range(1, len(labels) + 1), labels)
    ax.axhline(time_limit_s, color="0.6", ls="--", lw=0.8)
    ax.set_ylabel("completion time (s)")
    ax.set_title("UR5 task, simulated operators (incomplete trials at the limit)")
    fig.tight_layout()
    data_png = _png(fig)
    plt.close(fig)
    return write_bytes_atomic(path, data_png)


def write_paths_png(path: str | Path, result) -> Path:
    """Top (xy) and side (xz) views of trial 0's tool path per controller."""
    plt = _mpl()
    from scipy.spatial import ConvexHull

    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, (i, j, lab) in zip(axes, ((0, 1, "y"), (0, 2, "z")), strict=True):
        for h in result.task.hulls:
            xy = h.vertices[:, [i, j]]
            v = ConvexHull(xy).vertices
            ax.fill(xy[v, 0], xy[v, 1], color="0.85", ec="0.4")
        for name, ts in result.trials.items():
            tr = next((t for t in ts if t.path is not None), None)
            if tr is not None:
                ax.plot(tr.path[:, i], tr.path[:, j], lw=1.1, label=name)
        for k, t in enumerate(result.task.targets):
            ax.plot(t.position[i], t.position[j], "k*", ms=10)
            ax.annotate(
                f"{k + 1} {t.name}",
                (t.position[i], t.position[j]),
                fontsize=8,
                xytext=(4, 4),
                textcoords="offset points",
            )
        ax.plot([0], [0], "k^")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel(f"{lab} (m)")
    axes[0].set_title("top view: tool paths (trial 0)")
    axes[1].set_title("side view")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    data_png = _png(fig)
    plt.close(fig)
    return write_bytes_atomic(path, data_png)


def write_experiment(out_dir: str | Path, result, plots: bool = True) -> dict[str, Path]:
    """Write every output of `result` (sim.experiment.ExperimentResult) to out_dir."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "results.json": write_json_atomic(out / "results.json", result.summary),
        "trials.json": write_json_atomic(
            out / "trials.json",
            {n: [t.as_dict() for t in ts] for n, ts in result.trials.items()},
        ),
        "results.md": write_text_atomic(
            out / "results.md", results_markdown(result.summary)
        ),
    }
    if plots:
        limit = float(result.summary["config"]["time_limit_s"])
        paths["completion_times.png"] = write_completion_boxplot(
            out / "completion_times.png", result, limit
        )
        paths["paths.png"] = write_paths_png(out / "paths.png", result)
    return paths


__all__ = [
    "results_markdown",
    "write_completion_boxplot",
    "write_experiment",
    "write_paths_png",
]
