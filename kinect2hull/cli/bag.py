"""ROS bag options of `scan-to-hulls BAG` and `batch BAG` (shared by both commands).

Imported by cli/scan.py and cli/batch.py; rosbags itself is imported only when a bag
is read, so `--help` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from ..errors import ConfigError

_KEYS = ("bag_topic", "bag_info_topic", "bag_color_topic", "bag_world_frame",
         "bag_sync_tol_s", "bag_index", "bag_time_s")  # fmt: skip


def bag_options(with_selector: bool):
    """click options for reading a bag; `with_selector` adds --index/--time."""

    def deco(f):
        opts = [
            click.option("--topic", "bag_topic", default=None, metavar="TOPIC",
                         help="Bag input: depth image topic (sensor_msgs/Image 16UC1 or "
                         "32FC1, or CompressedImage compressedDepth)."),
            click.option("--info-topic", "bag_info_topic", default=None,
                         help="Bag input: CameraInfo topic (default: camera_info beside "
                         "--topic)."),
            click.option("--color-topic", "bag_color_topic", default=None,
                         help="Bag input: colour image topic (registered to depth)."),
            click.option("--world-frame", "bag_world_frame", default=None,
                         help="Bag input: TF frame of the hulls (default: the root of "
                         "the image frame's TF tree)."),
            click.option("--sync-tol-s", "bag_sync_tol_s", type=float, default=None,
                         help="Bag input: largest stamp difference image <-> CameraInfo "
                         "/ colour (default 0.001 s)."),
        ]  # fmt: skip
        if with_selector:
            opts += [
                click.option("--index", "bag_index", type=click.IntRange(0), default=None,
                             help="Bag input: which depth message (0-based; default 0)."),
                click.option("--time", "bag_time_s", type=float, default=None,
                             metavar="T", help="Bag input: the first depth message at or "
                             "after T seconds from the start of the bag."),
            ]  # fmt: skip
        for o in reversed(opts):
            f = o(f)
        return f

    return deco


def pop_bag_options(path: Path | None, kwargs: dict[str, Any]):
    """(BagSelection, index, time_s) when `path` is a bag, else None; pops the options
    either way and refuses bag options for other inputs."""
    from ..exchange.rosbag import SYNC_TOL_S, BagSelection, is_bag

    vals = {k: kwargs.pop(k, None) for k in _KEYS}
    if path is None or not is_bag(path):
        given = [k for k, v in vals.items() if v is not None]
        if given:
            opt = "--" + given[0][4:].replace("_", "-").replace("time-s", "time")
            raise ConfigError(
                f"{opt}: only for ROS bag input (.bag, .mcap, .db3, bag folder)"
            )
        return None
    if not vals["bag_topic"]:
        raise ConfigError(f"{path}: a ROS bag needs --topic (the depth image topic)")
    if vals["bag_index"] is not None and vals["bag_time_s"] is not None:
        raise ConfigError("--index/--time: give one of them")
    tol = vals["bag_sync_tol_s"]
    if tol is not None and not tol >= 0:
        raise ConfigError(f"--sync-tol-s: must be >= 0, got {tol}")
    sel = BagSelection(
        topic=vals["bag_topic"],
        info_topic=vals["bag_info_topic"],
        color_topic=vals["bag_color_topic"],
        world_frame=vals["bag_world_frame"],
        sync_tol_s=SYNC_TOL_S if tol is None else tol,
    )
    return sel, vals["bag_index"], vals["bag_time_s"]
